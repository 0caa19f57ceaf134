"""Stages ``fabricate`` and ``analyse``, and the structural re-ranking of guide trials (choose_guides).

What is analysed is what is built: the model's braces are the fabrication's members (outline
members included), its couplers sit at the fabrication's layer offset and carry its connector mass.
"""

from __future__ import annotations

import math
import warnings
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence

from gscad._progress import Progress, prefixed as _prefixed, relax_progress, say
from gscad.config import DesignConfig
from gscad.errors import GscadError, InputError, MeshingError
from gscad.stages.results import AnalysisResult, DomainResult, FabricationResult, MeshResult, StructuralChoice

if TYPE_CHECKING:  # pragma: no cover
    from gscad.analysis.model import StructuralModel
    from gscad.compass.grid import TrimmedGrid
    from gscad.fabrication.bracing import Bracing
    from gscad.surfaces.surface import Surface

__all__ = ["fabricate", "analyse", "choose_guides", "check_margin", "erection_margin", "nonlinear_path",
           "nonlinear_checks",
           "unbraced_cut_cells", "trimmed_span"]


def fabricate(cfg: DesignConfig, trimmed: "TrimmedGrid") -> FabricationResult:
    """Cutting lists, flat grid, layers and bracing of the trimmed net, from ``[fabrication]``,
    ``[section]``, ``[material]`` and ``loads.connector_mass``.

    The outline members treat the stubs the structural model snaps (``analysis.snap``) as anchored
    at their last node, so that the model's cut-cell triangles are exactly the ones they brace.
    """
    from gscad.fabrication import fabricate as make

    f = cfg.fabrication
    fab = make(trimmed, stock=f.stock, layer_offset=f.layer_offset, clearance=f.clearance,
               bracing=f.bracing.pattern, section=cfg.tube, material=cfg.material.material,
               connector_mass=cfg.loads.connector_mass, outline_bracing=f.outline_bracing,
               snap=cfg.analysis.snap * float(trimmed.pitch), ends=f.ends)
    return FabricationResult(fab, fab.bracing, float(cfg.loads.connector_mass), float(fab.layered.layer_offset),
                             fab.section, cfg.material.material)


def trimmed_span(trimmed: "TrimmedGrid") -> float:
    """The span of the deflection check: the largest plan (x, y) distance between two supports of the
    trimmed net (its cut points, where the bars meet the cutting outline), m."""
    import numpy as np

    pts = np.asarray(trimmed.supports, dtype=float)
    if len(pts) < 2:
        raise InputError("the trimmed net has fewer than two supports: check the cutting plane")
    d = pts[:, None, :2] - pts[None, :, :2]
    return float(np.sqrt((d ** 2).sum(-1)).max())


def _checks(cfg: DesignConfig, model: "StructuralModel", erected: Any, loads: Any, span: float,
            design_surface: Optional["Surface"] = None, progress: Progress = False,
            executor: Any = None) -> Any:
    """The one call of gscad.analysis.check of the chain (Design, ``gscad run`` and ``gscad analyse``):
    every limit comes from ``[analysis]``, the deflection and deviation limits from ``span`` (the
    supports' span, :func:`trimmed_span`).

    ``design_surface``: the surface built (ShapeResult.target): the deviation of the erected shape is
    measured from it (None, when the analysis has no design surface: from the model's reference
    geometry, the compass net). ``executor``: where part of the buckling solves run (check's).
    """
    from gscad.analysis import check

    a = cfg.analysis
    return check(model, erected, loads, deflection_limit=span / a.deflection_limit, min_buckling_factor=a.buckling_min,
                 buckling=a.buckling, design_surface=design_surface, deviation_limit=span / a.deviation_limit,
                 span=span, progress=(lambda text: say(progress, f"checks: {text}")) if progress else None,
                 executor=executor)


def analyse(cfg: DesignConfig, trimmed: "TrimmedGrid", built: FabricationResult, *,
            design_surface: Optional["Surface"] = None, nonlinear: bool = True,
            progress: Progress = False) -> AnalysisResult:
    """The structural model of what is built, its erection (dynamic relaxation), the Eurocode loads
    and the checks (``[analysis]``, ``[loads]``, ``[section]``, ``[material]``).

    Swivel couplers at the layers' eccentricity (``built.layer_offset``; with e = 0 a bar could spin
    about the line through its two pins), anchors ``analysis.supports``, end stubs shorter than
    ``analysis.snap`` x pitch anchored at their last node, and (``analysis.prune``) dangling parts, parts
    the supports do not hold (a warning names them and where) and corner knees of two bars dropped;
    without it, a part hanging free is refused before the erection. The two bracing layers of "both" are not modelled apart: every
    member is a chain of the grid nodes it joins, pinned there with the bars.
    The deflection limit is ``trimmed_span(trimmed) / analysis.deflection_limit``, the deviation limit
    (of the erected nodes from ``design_surface``, the surface built) ``... / analysis.deviation_limit``.
    ``progress``: True (lines on stderr) or a callable taking each line (see :mod:`gscad._progress`).
    """
    result = _erect(cfg, trimmed, built, progress, match_to=design_surface)
    if result.erected.converged:
        say(progress, "structural checks (every load combination, buckling)")
        result.checks = _checks(cfg, result.model, result.erected, result.loads, result.span, design_surface,
                                progress)
        if nonlinear:
            say(progress, "nonlinear response of the governing buckling combination")
            result.nonlinear, result.limit_point = nonlinear_checks(result, cfg.analysis.nonlinear_factors,
                                                                    cfg.analysis.imperfection, progress=progress)
    return result


def _erect(cfg: DesignConfig, trimmed: "TrimmedGrid", built: FabricationResult,
           progress: Progress = False, match_to: Optional["Surface"] = None) -> AnalysisResult:
    """The first half of :func:`analyse`: the model, its erection and the loads (no checks yet); with
    ``analysis.match_shape`` and a ``match_to`` surface, the anchors moved to fit it (match_shape)."""
    from gscad.analysis import StructuralModel, eurocode_loads, relax
    from gscad.analysis.loads import design_cpe

    a, material = cfg.analysis, cfg.material.material
    built.check_against(cfg.tube, material, a.snap * float(trimmed.pitch))
    bracing = built.bracing
    braces = [] if bracing is None else bracing.polylines()
    model = StructuralModel.from_grid(
        trimmed, cfg.tube, material, bracing=braces or None, eccentricity=built.layer_offset,
        support_kind=a.supports, subdivide=a.subdivide, snap=a.snap * float(trimmed.pitch),
        brace_section=cfg.brace_tube)
    if a.prune:  # parts not held by the supports are dropped too, with a warning that says where
        model = model.pruned(corners=True, free=True)
    outline = [] if bracing is None else [m.points.copy() for m in bracing.members if m.direction == "o"]
    # with outline bracing, every side of every cut-cell triangle must be a bar, ground or a built member
    unbraced = unbraced_cut_cells(model) if braces and "outline" in bracing.info else []
    missing = [] if bracing is None else _missing_braces(model, bracing)
    if unbraced or missing:
        warnings.warn(f"the structural model differs from the built bracing: {len(unbraced)} side(s) of the "
                      f"cut cells along the outline unbraced, {len(missing)} built member(s) not analysed "
                      f"({', '.join(missing[:4])}: they end at a free corner the model prunes)", stacklevel=3)
    say(progress, f"erection of {model.n_nodes} nodes, {model.n_elements} elements")
    erected = relax(model, self_weight=True, progress=relax_progress(progress))
    match = None
    if a.match_shape and match_to is not None and erected.converged:
        from gscad.analysis.match import match_shape, outline_frames

        say(progress, "moving the anchors so that the erected grid fits the design surface (match_shape)")
        lengths = {"controls": ("along", "across", "height", "length"),
                   "bound": {"length": a.match_length}} if a.match_length > 0 else {}
        match = match_shape(model, match_to, erected=erected, frames=outline_frames(model, trimmed), **lengths)
        model, erected = match.model, match.after
    snow, wind = cfg.loads.snow, cfg.loads.wind
    cpe, cpe_source = design_cpe([] if wind is None else wind.cpe)  # the design file's, else the defaults
    loads = eurocode_loads(
        model, sk=None if snow is None else snow.sk * 1e3 * snow.exposure * snow.thermal,
        vb=None if wind is None else wind.vb, terrain="III" if wind is None else wind.terrain,
        connector_mass=built.connector_mass, cladding=cfg.loads.cladding, nodes=erected.nodes,
        cpe=cpe, cpe_source=cpe_source)
    span = trimmed_span(trimmed)
    return AnalysisResult(model, erected, loads, None, [], unbraced, missing, outline, span,
                          span / a.deflection_limit, match=match)


#: resolution at which choose_guides compares the candidates' margins: round-off, BLAS kernels or solver
#: paths of another machine move an erected design's margin by orders of magnitude less
MARGIN_RESOLUTION = 1e-3


def choose_guides(cfg: DesignConfig, dom: DomainResult, searched: MeshResult, *,
                  design_surface: Optional["Surface"] = None, progress: Progress = False) -> StructuralChoice:
    """Analyse the ``search.structural`` best feasible trials of the search (by its objective) and keep
    the one whose worst check has the largest margin (see :func:`check_margin`), the margins compared at
    :data:`MARGIN_RESOLUTION` (ties: the trial the search ranked first).

    The compass search ranks guides by a geometric objective (Eq. 3 stress, length, ...); the buckling
    of a lattice shell depends on how its bars cross the flattest, most loaded parts, which that
    objective does not see, so a few candidates are checked in full. A candidate that cannot be built
    or erected is listed with its error and skipped.

    Every candidate is first built and erected (with ``search.workers`` >= 2 on Linux, the second half
    of them in a forked second process while this one does the first half: the same arithmetic on the
    same data, so the same results). Clear losers are then rejected before the full checks: once erected,
    a candidate's margin is at most that of its erection stress and of its deviation from the design
    (:func:`erection_margin`, two of the terms of :func:`check_margin`). The first half's candidate with
    the largest bound is checked in full first (while the second process builds the second half), then
    every other one in the order of its bound (largest first); one whose bound does not beat the best
    margin so far (at the resolution; a tie beats it when the search ranked it first) cannot be kept: its
    row gives ``margin_at_most`` instead of a margin (one process or two: the same rows). The kept
    candidate is the one a full check of every candidate would keep. The table lists the candidates in
    the search's order, the kept one first.
    """
    rows = sorted((r for r in searched.search.rows() if r["feasible"]), key=lambda r: (r["score"], r["trial"]))
    cands, seen = [], set()
    for r in rows:
        key = (round(r["u"], 6), round(r["v"], 6), round(r["angle"], 6), round(r["crossing"], 6), r["kind"])
        if key not in seen:
            seen.add(key)
            cands.append(r)
    wanted = cfg.search.structural
    n = min(wanted, len(cands))
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # one BLAS thread per process (two processes on two cores; same arithmetic)
        return _choose(cfg, dom, searched, cands, wanted, n, design_surface, progress)


def _choose(cfg: DesignConfig, dom: DomainResult, searched: MeshResult, cands: list, wanted: int, n: int,
            design_surface: Optional["Surface"], progress: Progress) -> StructuralChoice:
    """choose_guides on its candidates ``cands`` (trial rows, search order), the first ``n`` of them at
    most shared with a second process."""
    pool, futures = _second_process(cfg, n), {}
    try:
        if pool is not None:
            _FORKED["args"] = (cfg, dom, searched, cands)
            try:
                futures = {k: pool.submit(_build_forked, k) for k in range((n + 1) // 2, n)}
            except (OSError, RuntimeError, AssertionError):  # no process can be started here (a daemon): one
                pool.shutdown(wait=False, cancel_futures=True)
                pool, futures = None, {}
            else:
                say(progress, f"structural choice: candidates {(n + 1) // 2 + 1}-{n} built and erected in a "
                              "second process")
        ranking = _Ranking(cfg, design_surface, progress, pool)
        entries = _built_and_erected(cfg, dom, searched, cands, wanted, progress, ranking.first_round, futures)
        ranking.consider(entries)
        best = ranking.best
        done = [c for c in entries if c.analysed is not None]
        for c in done:  # an erection that did not converge: no checks, margin -inf
            if c.analysed is not None and not c.analysed.erected.converged:
                c.margin = check_margin(c.analysed)
                c.row.update(margin=c.margin)
        if best is None:  # no candidate could be checked: the first one erected (its erection did not converge)
            best = next((c for c in done if c.analysed is not None), None)
        if best is None:
            raise MeshingError("none of the best guide trials could be erected and checked: raise "
                               "search.structural or check the supports")
        if best.meshed is None:  # erected in the second process: its net and fabrication made again here
            say(progress, f"{best.head}: the net and fabrication of the kept candidate")
            best.meshed, best.built, _ = _build(cfg, dom, searched, best.source, erect=False)
        analysed = best.analysed
        if cfg.analysis.match_shape and design_surface is not None and analysed.checks is not None:
            analysed = _erect(cfg, best.meshed.trimmed, best.built, progress, match_to=design_surface)
            analysed.checks = _checks(cfg, analysed.model, analysed.erected, analysed.loads, analysed.span,
                                      design_surface, progress)
        if analysed.checks is not None:
            say(progress, "structural choice: nonlinear response of the kept candidate")
            analysed.nonlinear, analysed.limit_point = nonlinear_checks(
                analysed, cfg.analysis.nonlinear_factors, cfg.analysis.imperfection, pool, progress)
        table = [best.row] + [c.row for c in entries if c is not best]
        return StructuralChoice(best.meshed, best.built, analysed, table)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        _FORKED.clear()


class _Ranking:
    """The full checks of choose_guides: candidates checked in the order of their erection bound of the
    margin, those whose bound cannot beat the best so far rejected; ``best``: the kept candidate so far."""

    def __init__(self, cfg: DesignConfig, design_surface: Optional["Surface"], progress: Progress,
                 executor: Any = None) -> None:
        self.cfg, self.design_surface, self.progress, self.executor = cfg, design_surface, progress, executor
        self.best: Optional[_Candidate] = None
        self.seen: set = set()

    def first_round(self, entries: list) -> None:
        """Check the candidate of ``entries`` (the first half, built in this process) with the best bound
        first, while the second process builds the others."""
        erected = [c for c in entries if c.converged]
        if erected:
            self.consider([max(erected, key=lambda c: (_level(self.bound(c)), -c.rank))])

    def bound(self, c: "_Candidate") -> float:
        if c.bound is None:
            c.bound = erection_margin(self.cfg, c.analysed, self.design_surface)
        return c.bound

    def consider(self, candidates: list) -> None:
        """Check in full, in the order of their bound (largest first; a tie: the search's order), the
        erected ``candidates`` not considered yet; reject those whose bound does not beat the best."""
        fresh = [c for c in candidates if c.converged and c.rank not in self.seen]
        self.seen.update(c.rank for c in fresh)
        progress = self.progress
        for c in sorted(fresh, key=lambda c: (-_level(self.bound(c)), c.rank)):
            best = self.best
            if best is not None and (_level(c.bound), -c.rank) < (_level(best.margin), -best.rank):
                say(progress, f"{c.head}: rejected, margin at most {c.bound:.3f} (best {best.margin:.3f})")
                c.row |= {"margin_at_most": c.bound,
                          "rejected": f"margin at most {c.bound:.4g} from the erection stress and the "
                                      f"deviation, not above the best {best.margin:.4g}"}
                continue
            say(progress, f"{c.head}: structural checks")
            a = c.analysed
            try:
                a.checks = _checks(self.cfg, a.model, a.erected, a.loads, a.span, self.design_surface,
                                   _prefixed(progress, c.head), self.executor)
            except GscadError as exc:
                c.row, c.analysed = c.base | {"error": str(exc)}, None
                continue
            c.margin = check_margin(a)
            c.row.update(margin=c.margin, passed=bool(a.checks.passed),
                         buckling_factor=a.checks.buckling_factor)
            # margins compared at MARGIN_RESOLUTION (an erection converged on another machine differs far
            # below it); equal margins keep the trial the search ranked first
            if best is None or (_level(c.margin), -c.rank) > (_level(best.margin), -best.rank):
                self.best = c


class _Candidate:
    """A candidate of choose_guides: its trial row ``source``, search rank, table row, stage results
    (meshed and built None when it was erected in the second process) and margins."""

    def __init__(self, source: dict, rank: int, head: str) -> None:
        self.source, self.rank, self.head = source, rank, head
        self.base = {"trial": int(source["trial"]), "objective": float(source["objective"]), "margin": None}
        self.row: dict = dict(self.base)
        self.meshed: Any = None
        self.built: Any = None
        self.analysed: Optional[AnalysisResult] = None
        self.bound: Optional[float] = None
        self.margin = -math.inf

    @property
    def converged(self) -> bool:
        return self.analysed is not None and self.analysed.erected.converged

    def erected(self, analysed: AnalysisResult) -> None:
        self.analysed = analysed
        self.row = self.base | {"passed": False, "erection_stress_max_Pa": analysed.erected.stress_max,
                                "buckling_factor": None}


def _build(cfg: DesignConfig, dom: DomainResult, searched: MeshResult, r: dict, progress: Progress = False,
           erect: bool = True) -> Optional[tuple]:
    """(meshed, built, analysed or None) of the trial row ``r`` (its exact guides, net, fabrication and,
    with ``erect``, the erection); None when its net is not feasible."""
    from gscad.compass._search_trials import exact_guides
    from gscad.stages.geometry import mesh_guides

    if r["trial"] == (searched.search.x or {}).get("trial") and searched.guides is not None:
        guides = searched.guides  # the search rebuilt this trial's exact guides already
    else:
        guides = exact_guides(dom.domain, r["u"], r["v"], r["angle"], r["crossing"], r["kind"])
    meshed = mesh_guides(cfg, dom, guides, search=searched.search)
    if not meshed.metrics.get("feasible"):
        return None
    built = fabricate(cfg, meshed.trimmed)
    return meshed, built, _erect(cfg, meshed.trimmed, built, progress) if erect else None


#: what the forked second process of choose_guides reads (set before it is forked, cleared after)
_FORKED: dict = {}


def _build_forked(k: int) -> tuple:
    """Candidate ``k`` of _FORKED's list, built and erected in the second process: ("ok", AnalysisResult),
    ("skip", None) or ("error", message), with the warnings raised [(text, category)]."""
    cfg, dom, searched, cands = _FORKED["args"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = _build(cfg, dom, searched, cands[k])
            status = ("skip", None) if out is None else ("ok", out[2])
        except GscadError as exc:
            status = ("error", str(exc))
    return status + ([(str(w.message), w.category) for w in caught],)


def _second_process(cfg: DesignConfig, n: int):
    """A one-process pool forked from this one (ProcessPoolExecutor), or None: fewer than 2 candidates or
    ``search.workers``, one CPU, or not Linux (fork is the only start that shares the domain for free)."""
    import multiprocessing as mp
    import os
    import sys

    if n < 2 or cfg.search.workers < 2 or (os.cpu_count() or 1) < 2 or not sys.platform.startswith("linux"):
        return None
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("fork"), initializer=_one_blas_thread)


def _one_blas_thread() -> None:
    """The second process's start: one BLAS thread, as in choose_guides' own process."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _built_and_erected(cfg: DesignConfig, dom: DomainResult, searched: MeshResult, cands: list, wanted: int,
                       progress: Progress, first_round: Callable[[list], None], futures: dict) -> list:
    """The first ``wanted`` candidates of ``cands`` (trial rows, search order) whose net is feasible, built
    and erected (an error: the candidate's row says it): [_Candidate]. ``futures`` {index in cands: Future
    of _build_forked}: those the second process builds, while this one builds the others; ``first_round``
    is called with the candidates so far at the first half (with one process or two: the same calls)."""
    n = min(wanted, len(cands))
    entries: list[_Candidate] = []
    k = 0
    while len(entries) < wanted and k < len(cands):
        if k == (n + 1) // 2:
            first_round(list(entries))
        c = _Candidate(cands[k], k, f"structural choice: candidate {len(entries) + 1}/{wanted} "
                                    f"(trial {int(cands[k]['trial'])})")
        status = None
        if k in futures:
            try:
                status, value, caught = futures[k].result()
            except BrokenProcessPool:  # the second process died: this candidate is done here
                status = None
            else:
                for text, category in caught:
                    warnings.warn(text, category, stacklevel=3)
                if status == "ok":
                    c.erected(value)
                elif status == "error":
                    c.row = c.base | {"error": value}
        if status is None:
            say(progress, f"{c.head}: guides, net, fabrication")
            try:
                out = _build(cfg, dom, searched, cands[k], _prefixed(progress, c.head))
                status = "skip" if out is None else "ok"
            except GscadError as exc:
                c.row, status = c.base | {"error": str(exc)}, "error"
            if status == "ok":
                c.meshed, c.built = out[0], out[1]
                c.erected(out[2])
        k += 1
        if status != "skip":
            entries.append(c)
    return entries


def _level(margin: float) -> float:
    """``margin`` at :data:`MARGIN_RESOLUTION` (a whole number; -inf stays -inf)."""
    return round(margin / MARGIN_RESOLUTION) if math.isfinite(margin) else -math.inf


def erection_margin(cfg: DesignConfig, result: AnalysisResult, design_surface: Optional["Surface"] = None) -> float:
    """An upper bound of :func:`check_margin` known once the design is erected, before its load cases:
    the smaller of allowable (long term) / erection stress and deviation limit / largest deviation of
    the erected nodes from ``design_surface`` (the two items of gscad.analysis.check, computed the same
    way). -inf when the erection did not converge."""
    import numpy as np

    from gscad.analysis.checks import design_deviation

    e, model = result.erected, result.model
    if not e.converged:
        return -math.inf
    used = np.zeros(model.n_nodes, dtype=bool)
    used[model.elements[e.active].ravel()] = True
    deviation = float(design_deviation(model, e, design_surface)[used].max())
    limit = result.span / cfg.analysis.deviation_limit
    return float(min(model.material.allowable("long") / max(e.stress_max, 1e-300),
                     limit / max(deviation, 1e-300)))


def nonlinear_path(result: Any, factors: Sequence[float], executor: Any = None) -> list[dict]:
    """Geometrically nonlinear response of the governing buckling combination (the rod model of the
    erection, bracing fitted stress-free) at ``factors`` of its load increment: [{"combination",
    "factor", "converged", "max_displacement" (m), "linear_displacement" (m)}]. ``result``: anything
    with ``checks``, ``erected``, ``loads`` and ``model`` (an AnalysisResult, a Design).

    The linear buckling factor assumes small displacements before buckling; a lattice shell may
    instead snap locally at a fraction of it (a jump of the displacement between two factors). Each
    factor is solved from the erected state (no path following), so a jump locates a limit point
    between two factors only roughly (:func:`nonlinear_checks` follows the path to it). ``executor`` (a
    concurrent.futures process pool): the factors after the first are solved there while this process
    solves the first (the same solves).
    """
    return nonlinear_checks(result, factors, 0.0, executor)[0]


def nonlinear_checks(result: Any, factors: Sequence[float], imperfection: Any = 0.0,
                     executor: Any = None, progress: Progress = False) -> tuple[list[dict], Any]:
    """(rows of :func:`nonlinear_path`, LimitPoint or None) of the governing buckling combination: with an
    ``imperfection`` (``[analysis] imperfection``: "span/N" of ``result.span``, a length in m; 0: none), the
    first limit point of the rod model with the critical mode of that amplitude as imperfection, up to the
    linear buckling factor (gscad.analysis.imperfection.imperfect_limit; None for an erection with torsion,
    whose 4-DOF rods it does not follow). ``executor``: the factors after the first, then the negative sign
    of the mode, are solved there while this process solves the first factor and the positive sign.
    ``progress``: a line before the limit-point search.
    """
    import numpy as np

    from gscad.analysis import frame as fr
    from gscad.analysis.checks import erected_n_axes, nonlinear_response
    from gscad.analysis.imperfection import imperfect_limit, imperfection_amplitude

    ch, e = result.checks, result.erected
    if ch is None or ch.buckling_factor is None:
        return [], None
    amplitude = imperfection_amplitude(imperfection, float(getattr(result, "span", math.nan)))
    g = ch.governing("buckling_factor")
    G = e.external_loads
    inc = result.loads.forces(g.name) - G
    elsewhere = ([] if executor is None else
                 [executor.submit(nonlinear_response, result.model, e, G + float(f) * inc) for f in factors[1:]])
    lin = (fr.linear(fr.build_frame(result.model, e.nodes, directors=erected_n_axes(result.model, e)),
                     inc).max_displacement if factors else 0.0)

    def row(f: float, r: Any) -> dict:
        d = float(np.linalg.norm(r.nodes - e.nodes, axis=1).max())
        return {"combination": g.name, "factor": float(f), "converged": bool(r.converged), "max_displacement": d,
                "linear_displacement": float(f) * lin}

    out = [row(f, nonlinear_response(result.model, e, G + float(f) * inc)) for f in factors[:1 if elsewhere else None]]
    limit = None
    if amplitude > 0 and not e.torsion:  # while the other process solves the later factors
        say(progress, f"first limit point with a {amplitude * 1e3:.0f} mm imperfection in the critical mode "
                      "(both signs)")
        try:
            limit = imperfect_limit(result.model, e, G, inc, amplitude, cap=g.buckling_factor, executor=executor,
                                    name=g.name, linear_factor=g.buckling_factor)
        except GscadError as exc:  # no stable start or no mode in the rod model: said, the rows still come
            warnings.warn(f"no limit point of the imperfect structure: {exc}", stacklevel=2)
    for f, future in zip(factors[1:], elsewhere):
        try:
            r = future.result()
        except BrokenProcessPool:  # the other process died: solved here
            r = nonlinear_response(result.model, e, G + float(f) * inc)
        out.append(row(f, r))
    return out, limit


def check_margin(result: Any) -> float:
    """The smallest margin of the structural checks of ``result`` (an AnalysisResult or anything with
    ``erected`` and ``checks``; >= 1 when every check passes): the minimum of allowable / stress
    (erection, long term; load, short term), limit / deflection and buckling factor / minimum, and
    1 / utilisation of every item of ``checks.items`` when it has them (the deviation from the design
    surface, ...). -inf when the erection did not converge (no checks)."""
    e, ch = result.erected, result.checks
    if ch is None or not e.converged:
        return -math.inf
    g_s, g_d = ch.governing("max_stress"), ch.governing("max_displacement")
    terms = [ch.erection_allowable / max(e.stress_max, 1e-300), ch.load_allowable / max(g_s.max_stress, 1e-300),
             ch.deflection_limit / max(g_d.max_displacement, 1e-300)]
    if ch.buckling_factor is not None:
        terms.append(ch.buckling_factor / ch.min_buckling_factor)
    # every check of the verdict when the checks list them (deviation from the design, stability, ...)
    terms += [1.0 / max(i.utilisation, 1e-300) for i in getattr(ch, "items", None) or []]
    return float(min(terms))


def unbraced_cut_cells(model: "StructuralModel") -> list:
    """The check that the outline bracing is complete: the sides of the cut cells' triangles along the
    support outline (``model.panels`` rows ``(a, b, c, c)``, see StructuralModel.panels) that are
    neither an element of the model nor a stretch of ground between two anchors (supports).

    Returns a list of (2, 3) float end points, m (empty when every cut cell is triangulated up to its
    anchors). The members that close them are made by the fabrication (gscad.fabrication.bracing with
    ``outline=True``, the rule of gscad.fabrication.outline), so that they are built.
    """
    import numpy as np

    edges = {frozenset((int(a), int(b))) for a, b in model.elements}
    sup = {int(s) for s in model.supports}
    out = []
    panels = np.asarray(model.panels, dtype=np.int64).reshape(-1, 4)
    for p in panels[panels[:, 3] == panels[:, 2]]:
        a, b, c = (int(t) for t in p[:3])
        for pair in ((a, b), (b, c), (c, a)):
            key = frozenset(pair)
            if len(key) < 2 or key in edges or (pair[0] in sup and pair[1] in sup):
                continue
            edges.add(key)
            out.append(model.nodes[list(pair)].copy())
    return out


def _missing_braces(model: "StructuralModel", bracing: "Bracing") -> list[str]:
    """Names of the bracing members that are not brace members of the model (same end points)."""
    import numpy as np
    from scipy.spatial import cKDTree

    tree = cKDTree(model.nodes)
    have = {tuple(sorted((int(mb[0]), int(mb[-1])))) for mb, k in zip(model.members, model.kinds) if k == "brace"}
    out = []
    for m in bracing.members:
        d, i = tree.query(m.points[[0, -1]])
        if np.any(d > 1e-6) or tuple(sorted(map(int, i))) not in have:
            out.append(m.name)
    return out
