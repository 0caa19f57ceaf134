"""The guide search on a Dask cluster (issue 13): ``search_guides(scheduler=...)``, ``[search] scheduler``,
``gscad search --scheduler``.

A ``distributed.LocalCluster`` of 2 worker processes (one thread each) must give exactly the table of the
in-process run: the trials of a phase are split into the same fixed groups of 16 whatever runs them, and a
row depends only on its group. The trials run in one actor per worker (called directly by the client); a
call that fails runs again as a task. dask is in the ``test`` extra, so CI runs these tests; they are skipped
only where dask.distributed is not installed and CI is not set.

Surface: the paraboloid dome z = 3 - r²/12 of test_search.py, cut at z = 3 - 25/12 (the disk r <= 5 m).
"""

from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest

from gscad.compass import _search_engine, search
from gscad.compass._search_target import _target_payload
from gscad.compass.search import TABLE_COLUMNS, SearchSpace, connect_scheduler, search_guides
from gscad.config import DesignConfig
from gscad.errors import InputError, MissingExtraError
from gscad.materials import Material, Tube
from gscad.surfaces.builders import from_points
from gscad.surfaces.cutting import Plane

try:
    import distributed
except ImportError:  # pragma: no cover - dask is in the test extra
    distributed = None

needs_dask = pytest.mark.skipif(distributed is None and not os.environ.get("CI"),
                                reason="dask.distributed is not installed (pip install 'gscad[dask]')")

TUBE = Tube(0.0417, 0.0035)
GFRP = Material.gfrp()
GROUND = Plane(z=3.0 - 25.0 / 12.0)
#: O near the apex, every angle, crossings 75..105 degrees, two guide kinds: 5 free parameters, so the
#: refinement's population is 32 trials (two groups of 16) per generation
SPACE = SearchSpace(u=(0.35, 0.65), v=(0.35, 0.65), crossing=(1.3, 1.83), kinds=("geodesic", "planar"))
TRIALS = 100  # a scan of 36 trials (3 groups), then 2 generations of 32


@pytest.fixture(scope="module")
def dome():
    x = np.linspace(-7.0, 7.0, 15)
    X, Y = np.meshgrid(x, x, indexing="ij")
    return from_points(np.stack([X, Y, 3.0 - (X**2 + Y**2) / 12.0], -1))


@pytest.fixture(scope="module")
def serial(dome):
    return search_guides(dome, GROUND, 1.0, TUBE, GFRP, space=SPACE, trials=TRIALS, seed=5, max_workers=1)


@pytest.fixture(scope="module")
def cluster():
    if distributed is None:  # pragma: no cover - CI installs it (test extra): fail there, skip elsewhere
        pytest.fail("dask.distributed is not installed but CI is set: the test extra installs it")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
                                  silence_logs=40) as lc, distributed.Client(lc) as client:
        yield lc, client


def _same_table(a: dict, b: dict) -> None:
    for c in TABLE_COLUMNS:
        x, y = a[c], b[c]
        if isinstance(x, list):
            assert x == y, c
        else:
            assert np.array_equal(np.asarray(x), np.asarray(y)), c


@needs_dask
def test_local_cluster_gives_the_serial_table(dome, serial, cluster):
    lc, client = cluster
    assert 90 <= serial.nfev <= TRIALS and serial.success  # a trial met twice is evaluated once
    assert serial.table["phase"].count("scan") == 36 and "refine" in serial.table["phase"]
    by_address = search_guides(dome, GROUND, 1.0, TUBE, GFRP, space=SPACE, trials=TRIALS, seed=5,
                               scheduler=lc.scheduler_address)
    _same_table(serial.table, by_address.table)
    assert by_address.x == serial.x and by_address.message == serial.message
    # the Client given as it is (left open), and the groups packed several per task: the packing is a
    # scheduling detail, the rows are the same; no trial runs in this process (its _evaluate refuses):
    # the workers' actors evaluate them
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_search_engine, "_TASKS_PER_WORKER", 1)  # a scan of 3 groups: tasks of 2 and 1 groups
        mp.setattr(_search_engine, "_evaluate", _refuse)
        packed = search_guides(dome, GROUND, 1.0, TUBE, GFRP, space=SPACE, trials=TRIALS, seed=5, scheduler=client)
    _same_table(serial.table, packed.table)
    assert packed.best == serial.best
    assert client.status == "running"
    # the search's actors are released from the workers afterwards
    for _ in range(100):
        left = client.run(lambda dask_worker: len(dask_worker.state.actors))
        if not any(left.values()):
            break
        time.sleep(0.1)
    assert left == {a: 0 for a in client.nthreads()}
    # and no call fell back to a task (the task path keeps its problem in the worker's _WORKER)
    assert client.run(lambda: len(_search_engine._WORKER)) == {a: 0 for a in client.nthreads()}


def _refuse(problem, trials):
    raise AssertionError("a trial was evaluated in the client's process")


class _LostActor:
    """An actor whose worker is gone: each call's result raises as distributed does then."""

    def run(self, groups):
        return self

    def result(self):
        raise OSError("Timed out trying to connect to tcp://10.0.0.9:40000")


@needs_dask
def test_a_failed_actor_call_runs_again_as_a_task(dome, serial, cluster):
    lc, client = cluster
    rows = serial.rows()
    trials = [(r["u"], r["v"], r["angle"], r["crossing"], r["kind"]) for r in rows[:20]]
    groups = [trials[:16], trials[16:]]
    tgt = _target_payload(dome, GROUND, 4000)  # the payload as search_guides makes it (4000 samples)
    pay = {"domain": dome.to_dict(), "target": tgt, "pitch": 1.0, "section": TUBE.to_dict(),
           "material": GFRP.to_dict(), "term": "long", "locking_angle": serial.settings["locking_angle"],
           "coverage_min": 0.999, "objective": "max_utilisation"}
    out = list(_search_engine._run_actors(client, [_LostActor()], "lost-actor-test", pay, groups))
    assert [len(g) for g in out] == [16, 4]
    got = [r for g in out for r in g]
    for r, want in zip(got, rows[:20]):
        assert {c: r[c] for c in ("coverage", "max_utilisation", "bar_count", "score", "status")} == \
            {c: want[c] for c in ("coverage", "max_utilisation", "bar_count", "score", "status")}


def test_tasks_pack_consecutive_groups():
    groups = [[(k,)] for k in range(21)]
    assert _search_engine._tasks(groups, 2) == [groups[k:k + 2] for k in range(0, 21, 2)]  # 21 > 8 x 2
    assert _search_engine._tasks(groups[:16], 2) == [[g] for g in groups[:16]]  # one group per task
    assert _search_engine._tasks(groups, 1) == [groups[0:3], groups[3:6], groups[6:9], groups[9:12],
                                                groups[12:15], groups[15:18], groups[18:21]]
    assert _search_engine._tasks([], 2) == []


def test_process_pool_with_packed_tasks_gives_the_serial_table(dome, serial, monkeypatch):
    monkeypatch.setattr(_search_engine, "_TASKS_PER_WORKER", 1)
    pooled = search_guides(dome, GROUND, 1.0, TUBE, GFRP, space=SPACE, trials=TRIALS, seed=5, max_workers=2)
    _same_table(serial.table, pooled.table)


def _closed_port() -> int:
    with socket.socket() as s:  # a port nothing listens on (bound, then released)
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@needs_dask
def test_unreachable_scheduler_is_an_input_error_naming_the_address(dome, monkeypatch):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with pytest.raises(InputError, match="did not answer within 1 s") as err:
        connect_scheduler(address, timeout=1.0)
    assert address in str(err.value) and "--scheduler" in str(err.value)
    monkeypatch.setattr(search, "SCHEDULER_TIMEOUT", 1.0)
    with pytest.raises(InputError, match=address):
        search_guides(dome, GROUND, 1.0, TUBE, GFRP, space=SPACE, trials=4, scheduler=address)


def test_missing_dask_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(MissingExtraError, match=r"pip install 'gscad\[dask\]'"):
        connect_scheduler("tcp://127.0.0.1:8786")


def test_scheduler_and_executor_together_are_refused(dome):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex, pytest.raises(InputError, match="either executor or scheduler"):
        search_guides(dome, GROUND, 1.0, TUBE, GFRP, space=SPACE, trials=4, executor=ex,
                      scheduler="tcp://127.0.0.1:8786")


def test_config_scheduler_key():
    assert DesignConfig().search.scheduler == ""
    cfg = DesignConfig.from_dict({"search": {"scheduler": "tcp://10.0.0.5:8786"}})
    assert cfg.search.scheduler == "tcp://10.0.0.5:8786"
    assert cfg.to_dict()["search"]["scheduler"] == "tcp://10.0.0.5:8786"
    assert DesignConfig.from_dict({"search": {"scheduler": "head-node:8786"}}).search.scheduler == "head-node:8786"
    for bad in ("head node", "http://x:8786", "tcp://", 8786):
        with pytest.raises(InputError, match="search.scheduler"):
            DesignConfig.from_dict({"search": {"scheduler": bad}})


@pytest.fixture
def spy(monkeypatch):
    """search_guides records its scheduler argument, then runs as it is (on that scheduler)."""
    seen = []
    real = search.search_guides

    def spying(*args, **kwargs):
        seen.append(kwargs.get("scheduler"))
        return real(*args, **kwargs)

    monkeypatch.setattr(search, "search_guides", spying)
    return seen


@needs_dask
def test_cli_scheduler_option_runs_on_the_cluster(tmp_path, cluster, spy):
    from gscad.cli import main

    lc, _ = cluster
    args = ["search", "demo", "--pitch", "2.0", "--trials", "8", "--no-progress", "--seed", "1"]
    rc = main(args + ["--scheduler", lc.scheduler_address, "--out", str(tmp_path / "a" / "best.json")])
    assert rc in (0, 2)  # 2: no feasible guides at this coarse pitch (the files are written anyway)
    assert spy == [lc.scheduler_address]
    rc_serial = main(args + ["--workers", "1", "--out", str(tmp_path / "b" / "best.json")])
    assert rc_serial == rc and spy[-1] is None
    a, b = (tmp_path / d / "best_trials.csv" for d in "ab")
    assert a.read_text() == b.read_text() and len(a.read_text().splitlines()) == 9
    # the design file's key reaches it too
    design = tmp_path / "design.toml"
    design.write_text(f'[search]\nscheduler = "{lc.scheduler_address}"\n')
    rc = main(args + ["--config", str(design), "--out", str(tmp_path / "c" / "best.json")])
    assert spy[-1] == lc.scheduler_address
    assert (tmp_path / "c" / "best_trials.csv").read_text() == b.read_text()


def test_gscad_run_passes_the_design_file_scheduler(tmp_path, monkeypatch):
    # the chain (stages.mesh, as gscad run and Design call it) hands search.scheduler to search_guides
    from gscad.cli import main
    from gscad.errors import MeshingError

    seen = []

    def spying(*args, **kwargs):
        seen.append(kwargs.get("scheduler"))
        raise MeshingError("spy: stopped before the search")

    monkeypatch.setattr(search, "search_guides", spying)
    design = tmp_path / "design.toml"
    design.write_text('[mesh]\npitch = 2.0\n[search]\ntrials = 4\nscheduler = "tcp://10.1.2.3:8786"\n')
    rc = main(["run", str(design), "--out", str(tmp_path / "out"), "--quiet"])
    assert rc != 0
    assert seen == ["tcp://10.1.2.3:8786"]
