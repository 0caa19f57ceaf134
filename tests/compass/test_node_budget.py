"""Resource guards of the compass stage (gscad/compass/propagate.py, division.py, search.py): the node
count a pitch implies is refused before any division, the search's before any trial, and the worker
processes are capped at the CPUs."""

from __future__ import annotations

import math
import warnings

import pytest

import gscad.compass.propagate as propagate
import gscad.compass.search as search
from gscad.compass import GuideCurves, compass_mesh
from gscad.compass.division import MAX_NODES, estimate_counts
from gscad.data import demo
from gscad.errors import InputError, MeshingError
from gscad.materials import Material, Tube
from gscad.surfaces import extend


@pytest.fixture(scope="module")
def demo_domain():
    target = demo.target_surface()
    dom = extend(target, 2.0)
    u0, u1, v0, v1 = dom.bounds
    return target, dom, GuideCurves.geodesic(dom, (0.5 * (u0 + u1), 0.5 * (v0 + v1)), angle=0.3)


def _no_division(*args, **kwargs):
    raise AssertionError("the guides were divided before the node budget was checked")


def test_tiny_pitch_is_refused_before_the_guides_are_divided(demo_domain, monkeypatch):
    _, dom, guides = demo_domain
    monkeypatch.setattr(propagate, "divide_halves", _no_division)
    # the demo's guides are about 20 m long: 20 / 1e-6 = 2e7 steps per guide, 4e14 positions >> 5e6
    with pytest.raises(MeshingError, match=r"max_nodes = 5,000,000.*raise max_nodes"):
        compass_mesh(dom, guides, 1e-6)


def test_max_nodes_is_checked_on_the_estimate(demo_domain, monkeypatch):
    _, dom, guides = demo_domain
    grid = compass_mesh(dom, guides, 1.0)
    positions = grid.shape[0] * grid.shape[1]
    monkeypatch.setattr(propagate, "divide_halves", _no_division)
    with pytest.raises(MeshingError, match="max_nodes"):
        compass_mesh(dom, guides, 1.0, max_nodes=positions // 2)


def test_estimate_matches_the_division(demo_domain):
    # a chord of w spans at least w of arc: a half guide of arc length L takes at most L / w steps, and
    # on a gently curved surface close to it (the last step is cut by the boundary: within one)
    _, dom, guides = demo_domain
    counts = guides.divide(1.0).counts
    est = estimate_counts(dom, guides.halves, 1.0)
    assert all(abs(e - c) <= 1 for e, c in zip(est, counts)), (est, counts)
    assert estimate_counts(dom, guides.halves, 1.0, [2, None, 3, 0])[::2] == (2, 3)


def test_search_refuses_a_tiny_pitch_before_any_trial(demo_domain, monkeypatch):
    target, dom, _ = demo_domain

    def no_target(*args, **kwargs):
        raise AssertionError("the search started before the node budget was checked")

    monkeypatch.setattr(search, "_target_payload", no_target)
    # demo domain area about 500 m² / (1e-3 m)² = 5e8 positions > MAX_NODES
    assert dom.area() / 1e-6 > MAX_NODES
    with pytest.raises(MeshingError, match="max_nodes"):
        search.search_guides(dom, target, 1e-3, Tube(0.0417, 0.0035), Material.gfrp(), trials=1, max_workers=1)


def test_workers_are_capped_at_the_cpus(monkeypatch):
    monkeypatch.setattr(search.os, "cpu_count", lambda: 2)
    monkeypatch.delenv(search.FORCE_WORKERS_ENV, raising=False)
    with pytest.warns(UserWarning, match=r"64 workers asked for.*2 CPUs.*GSCAD_FORCE_WORKERS=1"):
        assert search.worker_count(64) == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert search.worker_count(2) == 2
        assert search.worker_count(None) == 2
        monkeypatch.setenv(search.FORCE_WORKERS_ENV, "1")
        assert search.worker_count(64) == 64
    with pytest.raises(InputError, match=">= 1"):
        search.worker_count(0)


def test_search_starts_no_more_processes_than_cpus(demo_domain, monkeypatch):
    target, dom, _ = demo_domain
    started = []

    class Pool:
        def __init__(self, max_workers, **kwargs):
            started.append(max_workers)
            raise KeyboardInterrupt  # stop here: the count is what this test is about

    monkeypatch.setattr(search.os, "cpu_count", lambda: 2)
    monkeypatch.delenv(search.FORCE_WORKERS_ENV, raising=False)
    monkeypatch.setattr(search, "ProcessPoolExecutor", Pool)
    with pytest.warns(UserWarning, match="64 workers"), pytest.raises(KeyboardInterrupt):
        search.search_guides(dom, target, 1.0, Tube(0.0417, 0.0035), Material.gfrp(), trials=4,
                             max_workers=64, samples=200)
    assert started == [2]
    assert math.isfinite(dom.area())
