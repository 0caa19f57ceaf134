"""Automatic guide-curve search: the guides whose compass net covers the target with the least stress.

The paper picks guide curves by trial (Figs. 14, 17, 21: "different sets of guide-curves are chosen and
the resulting meshes are compared"). :func:`search_guides` does it for you: it scans a parameter space
(the crossing point O = (u, v) in a region of the domain, the rotation angle of the first guide, the
crossing angle between the two guides, the guide kind) with a deterministic quasi-random (Halton)
design, then refines with ``scipy.optimize.differential_evolution``. Every trial builds the guides, the
compass net (:func:`gscad.compass.propagate.compass_mesh`) and measures

* coverage: the fraction of the target's area inside complete net cells (area-weighted samples of the
  target, precomputed once per search);
* bar curvature at every node inside the target, kappa = |P(k+1) - 2 P(k) + P(k-1)| / w² (exact for
  the circle through three nodes at chord w), split into normal and geodesic parts, the stress of
  Eq. 1 (``section.bending_stress``) and the utilisation sigma / sigma_allow (Eq. 3 is utilisation <= 1);
* the shear gamma = pi/2 - (angle between the bars) at every node inside the target;
* the bars, connectors (nodes) and bar length of the part inside the target.

Constraints: coverage >= ``coverage_min`` and |gamma| <= ``locking_angle``. The objective is minimised
among feasible trials; infeasible trials are ranked after every feasible one, by their coverage deficit
(so the optimiser is pulled towards covering nets).

Parallel evaluation: the trials of each phase are split into fixed groups of 16 (the unit of
arithmetic: a row depends only on its group), and the groups of a phase are sent at once to the workers,
several groups per task when the phase is long (:mod:`gscad.compass._search_engine`). The groups do not
depend on the executor, so the table is identical serially, with a process pool (the default), with any
``concurrent.futures.Executor`` and on a Dask cluster (``pip install 'gscad[dask]'``)::

    res = search_guides(domain, cut, 1.0, tube, gfrp, trials=5000, scheduler="tcp://scheduler:8786")

(``scheduler`` also takes a ``distributed.Client``; the design file's ``[search] scheduler`` and
``gscad search --scheduler`` reach it.) On a cluster the problem is held by one actor per worker, which
the client calls directly: a generation of the refinement waits for one message each way, not for a
task's trip through the scheduler (~13 ms on a LocalCluster, and the ~22 generations wait for one each);
a call that fails (a worker lost) runs again as a task. Workers that join during a search are used by
the next one. The workers need gscad installed, the same version. Start them
with :data:`DASK_WORKER_CONFIG` (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False`` and no
``MALLOC_TRIM_THRESHOLD_`` in ``distributed.nanny.pre-spawn-environ``): with dask's defaults a worker
spends about a fifth more CPU per trial than a process-pool worker (measured, benchmarks/bench_search.py):
the statistical profiler samples the trial thread's stack every 10 ms, and the trim threshold that the
nanny sets fixes glibc's mmap threshold at 128 kB, so every larger temporary array is mapped and
page-faulted anew.

Speed. Each trial traces its guides with a fixed-step RK4 in (u, v) (step min(w/4, size/100)) and
interpolates them by cubic Hermite pieces; the RK4, the compass division of those pieces, the diagonal
sweep of the net and the coverage test are compiled kernels (gscad.compass._propagate_kernel, ~8 ms of
CPU per trial of the demo at 1 m, about 6x less than the numpy code they replace, with the same
numbers to the last bit); the best
guides are then built again with the exact :class:`~gscad.compass.guides.GuideCurves` constructors
and measured again (``SearchResult.best``; the next best feasible trial is taken if that one is no
longer feasible). When the trials run elsewhere (workers, an executor, a cluster), that rebuild starts
ahead, in a thread of the caller's process, for the best trial so far once ``AHEAD_GENERATIONS``
generations are left; the search then ends with it done or under way (it was 5-8 % of a serial
search's wall, the serial part that capped the speed-up of 2 workers). The target samples and the
domain are sent to each worker once (a pool made here, or scattered on a Dask cluster and held by the
workers' actors) or with each task (an executor you pass), never per trial.

Guide kinds: "geodesic", "planar" (normal sections through O), "vertical" (sections by vertical planes
through O) and "iso" (the iso-parametric lines through O; no angles). The kind is one more search
variable when several are given.

Code layout: this module is the public API (SearchSpace, SearchResult, search_guides, evaluate_guides,
exact_guides); :mod:`gscad.compass._search_target` samples the target (a Cut: its kept piece only),
:mod:`gscad.compass._search_trials` traces and measures the trials (fast guides, grid_metrics, scores)
and :mod:`gscad.compass._search_engine` runs them in batches through the executor (progress, budget,
callback, workers).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import sys
import time
import uuid
import warnings
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gscad._files import write_json, write_text
from gscad.compass._search_engine import (
    _BATCH,
    _Engine,
    _Actor,
    _Progress,
    _run_actors,
    _run_executor,
    _run_here,
    _Stop,
    _worker_init,
)
from gscad.compass._search_trials import (  # noqa: F401 - _fast_guides is re-exported for the tests
    _blank_row,
    _fast_guides,
    _is_cut,
    _Problem,
    _range,
    _score,
    _target_payload,
    exact_guides,
    grid_metrics,
)
from gscad.compass.grid import Grid
from gscad.compass.guides import GuideCurves
from gscad.compass.propagate import DEFAULT_LOCKING_ANGLE, compass_mesh
from gscad.errors import GscadError, InputError, MissingExtraError

__all__ = ["SearchSpace", "SearchResult", "search_guides", "evaluate_guides", "exact_guides", "OBJECTIVES",
           "KINDS", "TABLE_COLUMNS", "worker_count", "FORCE_WORKERS_ENV", "connect_scheduler",
           "SCHEDULER_TIMEOUT", "DASK_WORKER_CONFIG", "AHEAD_GENERATIONS"]

log = logging.getLogger(__name__)

#: guide kinds: geodesics, normal sections (planes through the surface normal at O), vertical plane
#: sections (planes through the z axis at O), iso-parametric lines (no angle)
KINDS = ("geodesic", "planar", "vertical", "iso")
#: metrics that may be minimised (or mixed with a weights dict)
OBJECTIVES = ("max_utilisation", "total_length", "bar_count", "connector_count", "max_shear")
TABLE_COLUMNS = ("trial", "phase", "u", "v", "angle", "crossing", "kind", "coverage", "max_curvature",
                 "max_stress", "max_utilisation", "min_shear", "max_shear", "bar_count", "connector_count",
                 "total_length", "feasible", "objective", "score", "status")


# ---------------------------------------------------------------------------------------------- space
@dataclass
class SearchSpace:
    """Where to look. Each range is (low, high); low == high fixes the parameter.

    u, v: range of the crossing point O in the domain's (u, v); None = the middle half of the target's
    (u, v) box. angle: rotation of guide 0 from the u direction, rad (a net with crossing pi/2 repeats
    every pi/2, so (0, pi/2) is enough then). crossing: angle between guide 0 and guide 1 at O, rad.
    kinds: guide kinds among ``KINDS``.
    """

    u: tuple[float, float] | None = None
    v: tuple[float, float] | None = None
    angle: tuple[float, float] = (0.0, math.pi / 2)
    crossing: tuple[float, float] = (math.pi / 2, math.pi / 2)
    kinds: tuple[str, ...] = ("geodesic",)

    def __post_init__(self) -> None:
        if self.u is not None:
            self.u = _range("SearchSpace.u", self.u)
        if self.v is not None:
            self.v = _range("SearchSpace.v", self.v)
        self.angle = _range("SearchSpace.angle", self.angle)
        self.crossing = _range("SearchSpace.crossing", self.crossing)
        lo, hi = self.crossing
        if min(abs(math.sin(lo)), abs(math.sin(hi))) < 1e-3 or lo <= 0 or hi >= math.pi:
            raise InputError(f"SearchSpace.crossing {self.crossing} must lie inside (0, pi): guides at 0 or "
                             "pi are parallel and do not cross")
        kinds = (self.kinds,) if isinstance(self.kinds, str) else tuple(self.kinds)
        bad = [k for k in kinds if k not in KINDS]
        if bad or not kinds:
            raise InputError(f"SearchSpace.kinds {kinds!r}: choose one or more of {KINDS}")
        self.kinds = kinds

    def to_dict(self) -> dict:
        return {"u": None if self.u is None else list(self.u), "v": None if self.v is None else list(self.v),
                "angle": list(self.angle), "crossing": list(self.crossing), "kinds": list(self.kinds)}

    @classmethod
    def from_dict(cls, d: dict) -> "SearchSpace":
        return cls(d.get("u"), d.get("v"), tuple(d["angle"]), tuple(d["crossing"]), tuple(d["kinds"]))


# ---------------------------------------------------------------------------------------------- result
@dataclass
class SearchResult:
    """Outcome of :func:`search_guides` (in the spirit of scipy's ``OptimizeResult``).

    success: a feasible set of guides was found (and the search was not interrupted). message: why it
    stopped, in words. nfev: trials evaluated. x: the best trial's parameters {u, v, angle, crossing,
    kind} (the feasible trial with the lowest objective, else the trial with the highest coverage).
    fun: its objective. best: its metrics measured again on the exact guides. guides, grid: the exact
    GuideCurves and their compass Grid; trimmed: the TrimmedGrid when the target has a cutting surface
    and gscad.compass.trim is available, else None. uncovered: (k, 3) float, m, the target samples the
    best grid does not cover. table: every trial, a dict of columns
    (``TABLE_COLUMNS``; numbers as numpy arrays, kind/phase/status as lists of str). elapsed: wall
    time, s (not written by ``to_dict``: the same search gives the same JSON bytes).
    """

    success: bool
    message: str
    nfev: int
    x: dict | None
    fun: float
    best: dict | None
    guides: GuideCurves | None
    grid: Grid | None
    trimmed: Any
    table: dict
    settings: dict = field(default_factory=dict)
    interrupted: bool = False
    elapsed: float = 0.0
    uncovered: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def evaluations(self) -> int:
        return self.nfev

    @property
    def n_feasible(self) -> int:
        return int(np.sum(self.table["feasible"])) if self.nfev else 0

    def rows(self) -> list[dict]:
        """The table as a list of row dicts."""
        return [{c: (self.table[c][k].item() if hasattr(self.table[c][k], "item") else self.table[c][k])
                 for c in TABLE_COLUMNS} for k in range(self.nfev)]

    def table_csv(self, path: str | Path | None = None) -> str:
        """The trial table as CSV text (written atomically to ``path`` if given)."""
        buf = io.StringIO()
        wr = csv.writer(buf, lineterminator="\n")
        wr.writerow(TABLE_COLUMNS)
        for r in self.rows():
            wr.writerow([repr(r[c]) if isinstance(r[c], float) else r[c] for c in TABLE_COLUMNS])
        text = buf.getvalue()
        if path is not None:
            write_text(path, text)
        return text

    def to_dict(self) -> dict:
        """JSON-ready dict (the grid with Grid.to_dict; non-finite numbers as None)."""
        return {"format": "gscad.search/1", "success": self.success, "message": self.message,
                "nfev": self.nfev,
                "x": self.x, "fun": _finite(self.fun), "best": _finite_dict(self.best),
                "grid": None if self.grid is None else self.grid.to_dict(),
                "table": {c: [_finite(v) for v in (self.table[c].tolist() if hasattr(self.table[c], "tolist")
                                                   else self.table[c])] for c in TABLE_COLUMNS},
                "settings": self.settings, "interrupted": self.interrupted,
                "uncovered": self.uncovered.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "SearchResult":
        grid = None if d.get("grid") is None else Grid.from_dict(d["grid"])
        return cls(success=bool(d["success"]), message=d["message"], nfev=int(d["nfev"]), x=d["x"],
                   fun=math.inf if d["fun"] is None else float(d["fun"]), best=d["best"],
                   guides=None if grid is None else grid.guides, grid=grid, trimmed=None,
                   table=_columns(_table_rows(d["table"])), settings=d.get("settings", {}),
                   interrupted=bool(d.get("interrupted", False)),
                   uncovered=np.array(d.get("uncovered") or [], float).reshape(-1, 3))

    def save_json(self, path: str | Path) -> Path:
        return write_json(path, self.to_dict())

    def __repr__(self) -> str:
        return (f"<SearchResult success={self.success} nfev={self.nfev} feasible={self.n_feasible} "
                f"fun={self.fun:.6g} x={self.x}: {self.message}>")


def _finite(x: Any) -> Any:
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.generic):
        return x.item()
    return x


def _finite_dict(d: dict | None) -> dict | None:
    return None if d is None else {k: _finite(v) for k, v in d.items()}


def _table_rows(table: dict) -> list[dict]:
    n = len(table["trial"])
    return [{c: table[c][k] for c in TABLE_COLUMNS} for k in range(n)]


def _columns(rows: list[dict]) -> dict:
    out: dict = {}
    for c in TABLE_COLUMNS:
        vals = [r[c] for r in rows]
        if c in ("kind", "phase", "status"):
            out[c] = [str(v) for v in vals]
        elif c in ("trial", "bar_count", "connector_count"):
            out[c] = np.array(vals, dtype=np.int64)
        elif c == "feasible":
            out[c] = np.array(vals, dtype=bool)
        else:
            out[c] = np.array([math.inf if v is None else v for v in vals], dtype=float)
    return out


# ---------------------------------------------------------------------------------------------- search
def _decode(space: SearchSpace, free: list[str], fixed: dict, x: np.ndarray) -> tuple:
    vals = dict(fixed)
    for name, xi in zip(free, x):
        vals[name] = float(xi)
    # the kind is a continuous variable on [0, n_kinds): each kind owns an interval of equal width
    k = min(max(int(math.floor(vals.pop("kind"))), 0), len(space.kinds) - 1) if "kind" in vals else 0
    kind = space.kinds[k]
    if kind == "iso":  # iso-parametric guides have no angles: one trial per (u, v)
        vals["angle"], vals["crossing"] = 0.0, math.pi / 2
    # round to 1e-12 of the range so that equal trials hash equal whatever the arithmetic path
    return (round(vals["u"], 12), round(vals["v"], 12), round(vals["angle"], 12), round(vals["crossing"], 12),
            kind)


#: Set this environment variable to 1 to start more worker processes than the machine has CPUs.
FORCE_WORKERS_ENV = "GSCAD_FORCE_WORKERS"


def worker_count(max_workers: int | None) -> int:
    """The worker processes a search starts: ``max_workers`` (default os.cpu_count()), capped at
    os.cpu_count() with a warning (more processes than CPUs only add memory: each holds the domain),
    unless the environment variable GSCAD_FORCE_WORKERS is 1."""
    cpus = os.cpu_count() or 1
    if max_workers is None:
        return cpus
    try:
        nw = int(max_workers)
    except (TypeError, ValueError) as exc:
        raise InputError(f"max_workers {max_workers!r} must be a whole number >= 1") from exc
    if nw < 1:
        raise InputError(f"max_workers {nw} must be >= 1 (1 = evaluate in this process)")
    if nw > cpus and os.environ.get(FORCE_WORKERS_ENV, "").strip().lower() not in ("1", "true", "yes"):
        warnings.warn(f"{nw} workers asked for, but this machine has {cpus} CPUs: starting {cpus} (set "
                      f"{FORCE_WORKERS_ENV}=1 to start {nw})", stacklevel=3)
        nw = cpus
    return nw


#: dask config for the workers of a search cluster (``dask.config.set(DASK_WORKER_CONFIG)`` before
#: ``LocalCluster``, or the same keys in the workers' dask config / ``DASK_...`` environment): no statistical
#: profiler, and the nanny's environment without ``MALLOC_TRIM_THRESHOLD_`` (one thread per BLAS/OpenMP
#: library, as dask's default)
DASK_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                      "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                                              "OPENBLAS_NUM_THREADS": 1}}

#: s to wait for a Dask scheduler to answer (and to have a worker) before giving up
SCHEDULER_TIMEOUT = 10.0


def connect_scheduler(scheduler: Any, timeout: float | None = None) -> tuple[Any, bool]:
    """A ``distributed.Client`` for ``scheduler`` (an address "tcp://host:8786", or a Client, returned as
    it is) and whether it was connected here (then the caller closes it).

    Raises MissingExtraError without dask.distributed, InputError for a malformed address, a scheduler
    that does not answer within ``timeout`` s (default ``SCHEDULER_TIMEOUT``) or one without workers."""
    from gscad.config import scheduler_address

    timeout = SCHEDULER_TIMEOUT if timeout is None else float(timeout)
    try:
        import distributed
    except ImportError as exc:
        raise MissingExtraError("distributed", "dask", "the guide search on a Dask cluster (scheduler)") from exc
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    address = scheduler_address(scheduler, "scheduler")
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"the Dask scheduler {address} did not answer within {timeout:g} s ({exc}): start "
                         f"it (dask scheduler) and its workers (dask worker {address}), check the host and "
                         "port, or leave the scheduler unset (search.scheduler, --scheduler) to run the "
                         "search on this machine") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError):
        client.close()
        raise InputError(f"the Dask scheduler {address} has no worker after {timeout:g} s: start some "
                         f"(dask worker {address}, with gscad installed), or leave the scheduler unset "
                         "(search.scheduler, --scheduler) to run the search on this machine") from None
    return client, True


def search_guides(domain, target, pitch: float, section, material, *, space: SearchSpace | None = None,
                  coverage_min: float = 0.999, locking_angle: float = DEFAULT_LOCKING_ANGLE,
                  objective: str | Mapping[str, float] = "max_utilisation", trials: int = 200,
                  seed: int | None = 0, executor: Executor | None = None, max_workers: int | None = None,
                  samples: int = 4000, scan_fraction: float = 0.3, term: str = "long",
                  progress: bool = False, callback: Callable[[dict], Any] | None = None,
                  cutting: Any = None, scheduler: Any = None) -> SearchResult:
    """Search the guide curves whose compass net covers the target with the best objective.

    Args:
        domain: the domain Surface (the net is grown on it).
        target: what must be covered: a Cut (``gscad.surfaces.domain.cut(domain, cutting)``: its kept
            piece(s) only, by ``Cut.inside``, so pieces dropped with ``keep="largest"`` or
            ``keep=(u, v)`` need no cover), a cutting
            surface (Plane, SurfaceCut: the kept side of the domain), the target Surface when the
            domain is its extension (``gscad.surfaces.domain.extend``), or a (u0, u1, v0, v1) box of
            the domain's parameters.
        pitch: compass opening w, m.
        section, material: the bar section (e.g. ``Tube``) and ``Material``; stress = Eq. 1.
        space: the SearchSpace (default: O in the middle half of the target, angle in [0, pi/2],
            crossing pi/2, geodesic guides).
        coverage_min: smallest covered fraction of the target's area for a feasible net (0.999).
        locking_angle: largest shear |pi/2 - angle between bars|, rad (nodes beyond are not built).
        objective: one of ``OBJECTIVES`` or a dict {metric: weight} minimised as the weighted sum.
        trials: budget of trial evaluations (scan + differential evolution).
        seed: seed of the Halton scan and of differential evolution; the same seed gives the same
            table whatever the executor.
        executor: any ``concurrent.futures.Executor`` (e.g. dask's ``Client.get_executor()``); None =
            a ProcessPoolExecutor with ``max_workers`` (default os.cpu_count(); capped at it with a
            warning unless GSCAD_FORCE_WORKERS=1, see :func:`worker_count`), or in-process
            evaluation when max_workers == 1 (or the machine has one CPU).
        samples: about how many area-weighted target samples measure the coverage (midpoints of a uv
            grid, computed once per search); 4000 resolves it to about 0.03 % of the target's area.
        scan_fraction: share of the budget spent on the quasi-random scan before the refinement.
        term: "long" or "short": which allowable stress the utilisation uses.
        progress: show a progress bar on stderr (tqdm if installed).
        callback: called after every batch with {"evaluations", "best", "phase"}; return True to stop.
            A KeyboardInterrupt (Ctrl-C, or raised by the callback) stops the search too.
        cutting: the cutting surface (or Cut) that trims the best grid (``SearchResult.trimmed``);
            default: a Cut given as target (trimmed to its kept piece), or a cutting surface given as
            target; None with a Surface target.
        scheduler: run the trials on a Dask cluster: the scheduler's address ("tcp://host:8786";
            connected for this search, within ``SCHEDULER_TIMEOUT`` s, and closed after) or a
            ``distributed.Client``; None or "" = this machine (``executor`` / ``max_workers``). Needs
            ``pip install 'gscad[dask]'``; not together with ``executor``.

    Returns:
        SearchResult. success is False when no trial is feasible (the message gives the best coverage
        found) or when the search was interrupted (the best result so far is returned).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    from gscad.compass.division import MAX_NODES, check_node_budget
    from gscad.compass.guides import check_pitch

    t_start = time.monotonic()
    space = SearchSpace() if space is None else space
    if not isinstance(space, SearchSpace):
        raise InputError("space must be a SearchSpace")
    w = check_pitch(pitch, domain)
    # before any guide is built: a net of pitch w covering the domain has about area / w² positions
    # (a cell is w² sin(angle) <= w²), the bound every trial's compass_mesh would refuse
    check_node_budget(domain.area() / (w * w), MAX_NODES,
                      f"a compass net of pitch {w:g} m on the domain (area {domain.area():.4g} m²)")
    if not 0 < float(coverage_min) <= 1:
        raise InputError(f"coverage_min {coverage_min} must be in (0, 1], e.g. 0.999")
    if not 0 < float(locking_angle) <= math.pi / 2:
        raise InputError(f"locking_angle {locking_angle} rad must be in (0, pi/2]")
    if isinstance(objective, str):
        if objective not in OBJECTIVES:
            raise InputError(f"objective {objective!r}: choose one of {OBJECTIVES} or a dict of weights")
    else:
        objective = {str(k): float(v) for k, v in dict(objective).items()}
        bad = [k for k in objective if k not in OBJECTIVES]
        if bad or not objective:
            raise InputError(f"objective weights {bad or objective}: keys must be among {OBJECTIVES}")
    trials = int(trials)
    if trials < 1:
        raise InputError(f"trials {trials} must be >= 1")
    if term not in ("long", "short"):
        raise InputError(f"term {term!r} must be 'long' or 'short'")
    if progress:  # the target's samples and the workers' start come before the first trial's result
        sys.stderr.write(f"guide search: sampling the target ({int(samples)} samples)\n")
    tgt = _target_payload(domain, target, int(samples))
    # the default region of O: the middle half of the target's (u, v) box
    lo, hi = tgt["uv"].min(axis=0), tgt["uv"].max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.25 * (hi - lo)
    u_rng = space.u if space.u is not None else (float(mid[0] - half[0]), float(mid[0] + half[0]))
    v_rng = space.v if space.v is not None else (float(mid[1] - half[1]), float(mid[1] + half[1]))
    b = domain.bounds
    if not (b[0] <= u_rng[0] and u_rng[1] <= b[1] and b[2] <= v_rng[0] and v_rng[1] <= b[3]):
        raise InputError(f"the search region u {u_rng}, v {v_rng} leaves the domain's bounds {b}")
    ranges = {"u": u_rng, "v": v_rng, "angle": space.angle, "crossing": space.crossing,
              "kind": (0.0, float(len(space.kinds)) if len(space.kinds) > 1 else 0.0)}
    if space.kinds == ("iso",):
        ranges["angle"] = (0.0, 0.0)
        ranges["crossing"] = (math.pi / 2, math.pi / 2)
    free = [k for k, r in ranges.items() if r[1] > r[0]]
    fixed = {k: r[0] for k, r in ranges.items() if r[1] <= r[0]}
    settings = {"pitch": w, "coverage_min": float(coverage_min), "locking_angle": float(locking_angle),
                "objective": objective, "trials": trials, "seed": seed, "samples": int(samples),
                "space": space.to_dict(), "ranges": {k: list(r) for k, r in ranges.items()},
                "target_area": tgt["area"], "n_samples": int(len(tgt["uv"])), "term": term,
                "section": section.to_dict(), "material": material.to_dict()}
    payload = {"domain": domain.to_dict(), "target": tgt, "pitch": w, "section": section.to_dict(),
               "material": material.to_dict(), "term": term, "locking_angle": float(locking_angle),
               "coverage_min": float(coverage_min), "objective": objective}
    problem = _Problem(payload)
    # trials are evaluated on the domain rebuilt from its dict, in this process as in the workers, so that
    # serial and parallel runs do the same arithmetic; the best is rebuilt on the caller's domain
    token = uuid.uuid4().hex
    owned = client = None
    client_owned = False
    if scheduler is not None and scheduler != "":
        if executor is not None:
            raise InputError("give either executor or scheduler, not both (scheduler runs the trials on a "
                             "Dask cluster, executor on the concurrent.futures Executor you pass)")
        client, client_owned = connect_scheduler(scheduler)
        threads = client.nthreads()
        shared = client.scatter(payload, broadcast=True)  # sent to every worker once
        # one actor per worker holds the problem; the client calls it directly (no scheduler round trip)
        actor_jobs = [client.submit(_Actor, shared, actor=True, workers=[a], allow_other_workers=False,
                                    pure=False) for a in threads]
        actors = client.gather(actor_jobs)
        slots = [actor for actor, n in zip(actors, threads.values()) for _ in range(max(int(n), 1))]
        runner = partial(_run_actors, client, slots, token, shared)
    elif executor is not None:
        runner = partial(_run_executor, executor, token, payload, getattr(executor, "_max_workers", None)
                         or os.cpu_count() or 1)
    else:
        nw = worker_count(max_workers)
        if nw > 1:
            owned = ProcessPoolExecutor(max_workers=nw, initializer=_worker_init, initargs=(token, payload))
            runner = partial(_run_executor, owned, token, None, nw)
        else:
            runner = partial(_run_here, problem)
    if progress:
        where = ("the Dask cluster" if client is not None else "the executor" if executor is not None
                 else f"{nw} worker processes" if owned is not None else "this process")
        sys.stderr.write(f"guide search: {len(tgt['uv'])} target samples; {trials} trials on {where}\n")
    progress_bar = _Progress(trials, progress)
    eng = _Engine(problem, runner, trials, progress_bar, callback)
    # the trials run elsewhere (workers, an executor, a cluster): this process rebuilds the best ahead
    ahead = None if runner.func is _run_here else _Ahead(domain, problem, eng)
    message, interrupted = "", False
    try:
        if not free:
            eng.evaluate([_decode(space, free, fixed, np.zeros(0))])
            message = "every parameter is fixed: one trial"
        else:
            d = len(free)
            pop = int(min(max(_BATCH * round(6 * d / _BATCH), _BATCH), 48))  # whole batches per generation
            n_scan = max(1, int(round(scan_fraction * trials)))
            gens = max(0, (trials - n_scan) // pop)
            n_scan = trials - gens * pop if gens > 0 else trials
            lows = np.array([ranges[k][0] for k in free])
            highs = np.array([ranges[k][1] for k in free])
            sampler = qmc.Halton(d, scramble=True, seed=np.random.default_rng(seed))
            pts = qmc.scale(sampler.random(n_scan), lows, highs)
            rows = eng.evaluate([_decode(space, free, fixed, p) for p in pts])
            message = f"scan of {n_scan} trials"
            if gens > 0:
                eng.phase = "refine"
                order = sorted(range(len(rows)), key=lambda k: (rows[k]["score"], k))
                init = pts[order[:pop]]
                if len(init) < pop:  # pragma: no cover - tiny scans
                    init = np.vstack([init, pts[:pop - len(init)]])

                def f(xs: np.ndarray) -> np.ndarray:
                    xs = np.atleast_2d(xs.T)
                    rs = eng.evaluate([_decode(space, free, fixed, x) for x in xs])
                    best = eng.best
                    if (ahead is not None and best is not None and best["feasible"]
                            and trials - len(eng.rows) <= AHEAD_GENERATIONS * pop):
                        ahead.start(best)
                    return np.array([r["score"] for r in rs])

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    de = differential_evolution(f, list(zip(lows, highs)), maxiter=gens, popsize=pop, tol=0.0,
                                                atol=0.0, rng=np.random.default_rng(seed), polish=False,
                                                init=init, updating="deferred", vectorized=True)
                plural = "s" if de.nit != 1 else ""
                message = (f"scan of {n_scan} trials, then {de.nit} generation{plural} of {pop} by "
                           "differential evolution"
                           + ("" if de.nit >= gens else f" (stopped early: {de.message})"))
    except _Stop as exc:
        message = str(exc)
    except KeyboardInterrupt:
        interrupted = True
        message = f"interrupted after {len(eng.rows)} trials: the best result so far is returned"
    finally:
        progress_bar.close()
        if owned is not None:
            owned.shutdown(wait=not interrupted, cancel_futures=True)
        if client_owned:
            client.close()
        elif client is not None:  # the caller's Client: drop the payload and the actors from its workers
            client.cancel(actor_jobs + [shared])
    if cutting is None:  # a Cut trims by its kept piece(s); a cutting surface by its kept side
        cand = target if _is_cut(target) else getattr(target, "cutting", target)
        cutting = cand if hasattr(cand, "signed_distance") else None
    try:
        return _finish(eng, problem, domain, cutting, settings, message, interrupted, t_start, ahead)
    finally:
        if ahead is not None:
            ahead.close(wait=False)


def _rebuild(domain, problem: _Problem, r: dict) -> tuple[GuideCurves, Grid, dict, list]:
    """A trial rebuilt on the exact guides: (guides, grid, its metrics row scored, [covered mask (n,)])."""
    g = exact_guides(domain, r["u"], r["v"], r["angle"], r["crossing"], r["kind"])
    gr = compass_mesh(domain, g, problem.pitch, locking_angle=problem.lock)
    m = _blank_row((r["u"], r["v"], r["angle"], r["crossing"], r["kind"]))
    mask: list = []
    m.update(grid_metrics(problem, gr, mask))
    _score(problem, m)
    return g, gr, m, mask


#: the exact rebuild of the best trial starts ahead, in a thread of the caller's process, once this many
#: generations of the refinement are left (the workers run them meanwhile; the caller is idle)
AHEAD_GENERATIONS = 3


class _Ahead:
    """Exact rebuilds (:func:`_rebuild`) of the best trial so far, started in one background thread while
    the workers evaluate the last generations, so that the rebuild of the final best is done, or under
    way, when the search ends (the same function on the same objects: the same result as after).

    start(row): queue the rebuild of ``row`` (skipped when it runs, if a better trial came meanwhile);
    take(row): its (guides, grid, metrics, mask), or the exception it raised; rebuilt here if it was not
    queued or was skipped."""

    def __init__(self, domain, problem: _Problem, eng: _Engine) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self.domain, self.problem, self.eng = domain, problem, eng
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="gscad-search-rebuild")
        self.jobs: dict[int, Any] = {}

    def _job(self, r: dict):
        if self.eng.best is not r:  # a better trial came while this one waited
            return None
        return _rebuild(self.domain, self.problem, r)

    def start(self, r: dict) -> None:
        if r["trial"] not in self.jobs:
            self.jobs[r["trial"]] = self.pool.submit(self._job, r)

    def take(self, r: dict) -> tuple[GuideCurves, Grid, dict, list]:
        job = self.jobs.pop(r["trial"], None)
        out = None if job is None else job.result()
        return _rebuild(self.domain, self.problem, r) if out is None else out

    def close(self, wait: bool) -> None:
        self.pool.shutdown(wait=wait, cancel_futures=True)


def _finish(eng: _Engine, problem: _Problem, domain, cutting, settings: dict, message: str,
            interrupted: bool, t_start: float, ahead: "_Ahead | None" = None) -> SearchResult:
    rows = eng.rows
    table = _columns(rows)
    feasible = sorted((r for r in rows if r["feasible"]), key=lambda r: (r["score"], r["trial"]))
    guides = grid = trimmed = best = x = None
    uncovered = np.zeros((0, 3))
    fun = math.inf
    note = ""
    # rebuild the best with the exact guides; fall back to the next trial if that one is not feasible
    for r in feasible[:5]:
        try:
            g, gr, m, mask = ahead.take(r) if ahead is not None else _rebuild(domain, problem, r)
        except GscadError as exc:  # pragma: no cover - the fast guides worked, so this is unusual
            note += f"; trial {r['trial']} failed on exact guides ({exc})"
            continue
        if m["feasible"]:
            guides, grid, best, fun = g, gr, m, m["objective"]
            uncovered = problem.s_xyz[~mask[0]] if mask else problem.s_xyz
            x = {k: r[k] for k in ("u", "v", "angle", "crossing", "kind")} | {"trial": r["trial"]}
            break
        note += f"; trial {r['trial']} is not feasible on exact guides (coverage {m['coverage']:.5f})"
    success = best is not None and not interrupted
    cov_min = problem.coverage_min
    if best is None and rows:
        top = max(rows, key=lambda r: (r["coverage"], -r["trial"]))
        x = {k: top[k] for k in ("u", "v", "angle", "crossing", "kind")} | {"trial": top["trial"]}
        try:
            guides = exact_guides(domain, top["u"], top["v"], top["angle"], top["crossing"], top["kind"])
            grid = compass_mesh(domain, guides, problem.pitch, locking_angle=problem.lock)
            best = _blank_row((top["u"], top["v"], top["angle"], top["crossing"], top["kind"]))
            mask = []
            best.update(grid_metrics(problem, grid, mask))
            uncovered = problem.s_xyz[~mask[0]] if mask else problem.s_xyz
            _score(problem, best)
        except GscadError:
            guides = grid = best = None
        if not interrupted:
            message = (f"no trial covers the target: best coverage {100 * top['coverage']:.3f} % of "
                       f"{problem.area:.4g} m² (needed {100 * cov_min:.3f} %) at trial {top['trial']}; "
                       f"{message}. Widen the search space, extend the domain surface, raise the locking "
                       f"angle or use a smaller pitch")
    elif success:
        message = (f"found {len(feasible)} feasible trials out of {len(rows)}; best "
                   f"{settings['objective']} = {fun:.6g} at trial {x['trial']}; {message}")
    message += note
    if grid is not None and cutting is not None:
        try:
            trimmed = grid.trim(cutting)
        except (ImportError, AttributeError, GscadError) as exc:
            log.info("search: the best grid was not trimmed (%s)", exc)
    return SearchResult(success=success, message=message, nfev=len(rows), x=x, fun=fun, best=best,
                        guides=guides, grid=grid, trimmed=trimmed, table=table, settings=settings,
                        interrupted=interrupted, elapsed=time.monotonic() - t_start,
                        uncovered=np.asarray(uncovered, float).reshape(-1, 3))


def evaluate_guides(domain, target, pitch: float, section, material, guides: GuideCurves, *,
                    coverage_min: float = 0.999, locking_angle: float = DEFAULT_LOCKING_ANGLE,
                    samples: int = 4000, term: str = "long") -> tuple[Grid, dict]:
    """Mesh one set of guides and measure it as the search does: (Grid, metrics dict)."""
    tgt = _target_payload(domain, target, int(samples))
    payload = {"domain": domain.to_dict(), "target": tgt, "pitch": float(pitch), "section": section.to_dict(),
               "material": material.to_dict(), "term": term, "locking_angle": float(locking_angle),
               "coverage_min": float(coverage_min), "objective": "max_utilisation"}
    prob = _Problem(payload)
    prob.domain = domain
    grid = compass_mesh(domain, guides, float(pitch), locking_angle=locking_angle)
    m = grid_metrics(prob, grid)
    shear = max(abs(m["min_shear"]), abs(m["max_shear"]))
    m["feasible"] = bool(m["coverage"] >= coverage_min and shear <= locking_angle)
    return grid, m
