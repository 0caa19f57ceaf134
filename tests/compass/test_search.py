"""Tests of the guide-curve search (gscad.compass.search).

Surfaces: a paraboloid dome of revolution z = 3 - r²/12 (apex curvature radius 6 m) interpolated on a
symmetric 15 x 15 grid over [-7, 7]², cut by the plane z = 3 - 25/12 (the kept part is the disk r <= 5 m),
and the exact cylinder of compass_helpers (radius 3 m).
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from compass_helpers import CYL_R, make_cylinder

from gscad.compass import metrics, search
from gscad.compass.guides import GuideCurves
from gscad.compass.search import (
    TABLE_COLUMNS,
    SearchResult,
    SearchSpace,
    _fast_guides,
    evaluate_guides,
    exact_guides,
    search_guides,
)
from gscad.errors import InputError
from gscad.materials import Material, Tube
from gscad.surfaces.builders import from_points
from gscad.surfaces.cutting import Plane

R_DISK = 5.0
Z0 = 3.0 - R_DISK**2 / 12.0
TUBE = Tube(0.0417, 0.0035)
GFRP = Material.gfrp()


@pytest.fixture(scope="module")
def dome():
    x = np.linspace(-7.0, 7.0, 15)
    X, Y = np.meshgrid(x, x, indexing="ij")
    return from_points(np.stack([X, Y, 3.0 - (X**2 + Y**2) / 12.0], -1))


@pytest.fixture(scope="module")
def ground():
    return Plane(z=Z0)


class _DiskCut:
    """The kept part z >= Z0 of the dome, as metrics.coverage wants a cut (.domain, .inside)."""

    def __init__(self, domain):
        self.domain = domain

    def inside(self, u, v):
        return self.domain.evaluate(u, v)[..., 2] >= Z0


def _table_equal(a: dict, b: dict) -> bool:
    for c in TABLE_COLUMNS:
        x, y = a[c], b[c]
        if isinstance(x, list):
            if x != y:
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


# ---------------------------------------------------------------------------------------------- pieces
@pytest.mark.parametrize("kind", ["geodesic", "planar", "vertical"])
def test_fast_guides_match_the_exact_guides(dome, kind):
    # the search's batched RK4 guides against GuideCurves' DOP853 (rtol 1e-11): on a smooth surface
    # RK4 with step w/4 = 0.25 m and radius of curvature >= 6 m errs by ~(h/R)^4 R ~ 2e-5 m per metre
    trial = (0.45, 0.55, 0.3, 1.4, kind)
    fast = _fast_guides(dome, [trial], 0.25, 2 * dome.size)[0]
    exact = exact_guides(dome, *trial)
    a, b = fast.divide(1.0), exact.divide(1.0)
    assert a.counts == b.counts
    err = max(float(np.abs(p - q).max()) for p, q in zip(a.xyz, b.xyz))
    assert err < 2e-4


def test_compiled_rk4_of_the_fast_guides_is_the_numpy_one_to_the_last_bit(dome):
    # the compiled RK4 steps each half as the batched numpy RK4 does (geodesics and plane sections mixed
    # in one batch, halves leaving the surface at different steps): the same Hermite pieces and ends
    trials = [(0.45, 0.55, 0.3, 1.4, "geodesic"), (0.3, 0.62, 1.1, 1.9, "planar"), (0.5, 0.5, 0.0, 1.57, "vertical"),
              (0.2, 0.8, 2.5, 1.2, "geodesic"), (0.6, 0.4, 0.7, 1.6, "planar")]
    fast = _fast_guides(dome, trials, 0.25, 2 * dome.size)
    ref = _fast_guides(dome, trials, 0.25, 2 * dome.size, compiled=False)
    ends = set()
    for a, b in zip(fast, ref):
        for ha, hb in zip(a.halves, b.halves):
            assert ha.t_end == hb.t_end > 0
            ends.add(ha.t_end)
            assert all(np.array_equal(x, y) for x, y in zip(ha.pieces, hb.pieces))
    assert len(ends) >= 10  # the halves leave the surface at different parameters


@pytest.mark.parametrize("steps", [None, (3, None, 0, 5)])
def test_compiled_division_of_the_fast_guides_is_the_generic_one_to_the_last_bit(dome, steps):
    # the fast guides' Hermite pieces are divided by a compiled kernel; the generic loop (through
    # HalfGuide.at) must give the same nodes, parameters and counts, bit for bit, with and without limits
    import dataclasses

    from gscad.compass.division import divide_halves

    trials = [(0.45, 0.55, 0.3, 1.4, "geodesic"), (0.3, 0.62, 1.1, 1.9, "planar"), (0.5, 0.5, 0.0, 1.57, "vertical")]
    for g in _fast_guides(dome, trials, 0.25, 2 * dome.size):
        assert all(h.pieces is not None for h in g.halves)
        fast = divide_halves(dome, g.halves, 0.9, steps)
        ref = divide_halves(dome, [dataclasses.replace(h, pieces=None) for h in g.halves], 0.9, steps)
        assert min(fast.counts) >= 0 and sum(fast.counts) > 10
        assert fast.counts == ref.counts
        for a, b in zip(fast.uv + fast.xyz + fast.t, ref.uv + ref.xyz + ref.t):
            assert np.array_equal(a, b)
        if steps is not None:
            assert fast.counts[0] == 3 and fast.counts[2] == 0 and fast.counts[3] <= 5


def _cells_cover_numpy(Q, UV, p, nodes, nj):
    """The coverage test vectorised in numpy (the search's former code): p (n, 2) in a complete cell
    around one of its candidate nodes (n, k), in triangle (c00, c10, c11) or (c00, c11, c01)."""
    def in_tri(p, a, b, c):
        def cross(o, x, y):
            return (x[..., 0] - o[..., 0]) * (y[..., 1] - o[..., 1]) - (x[..., 1] - o[..., 1]) * (y[..., 0] - o[..., 0])
        d = [cross(a, b, p), cross(b, c, p), cross(c, a, p)]
        return ~(((d[0] < 0) | (d[1] < 0) | (d[2] < 0)) & ((d[0] > 0) | (d[1] > 0) | (d[2] > 0)))

    ci, cj = np.divmod(nodes, nj)
    covered = np.zeros(len(p), bool)
    for di in (-1, 0):
        for dj in (-1, 0):
            a, b = ci + di, cj + dj
            ok = (a >= 0) & (b >= 0) & (a < Q.shape[0]) & (b < Q.shape[1])
            a, b = np.where(ok, a, 0), np.where(ok, b, 0)
            ok &= Q[a, b]
            c00, c10, c11, c01 = UV[a, b], UV[a + 1, b], UV[a + 1, b + 1], UV[a, b + 1]
            hit = in_tri(p[:, None], c00, c10, c11) | in_tri(p[:, None], c00, c11, c01)
            covered |= (hit & ok).any(axis=1)
    return covered


def test_compiled_coverage_test_agrees_with_numpy(dome):
    # the compiled cells_cover against the vectorised numpy test on a real net: random samples, the nodes
    # and cell edge midpoints themselves (edges count as inside), candidates anywhere in the grid
    from gscad.compass._search_trials import _cells_cover
    from gscad.compass.propagate import compass_mesh

    g = exact_guides(dome, 0.45, 0.55, 0.3, 1.4, "geodesic")
    grid = compass_mesh(dome, g, 0.8)
    V, UV = grid.valid, grid.uv
    Q = V[:-1, :-1] & V[1:, :-1] & V[1:, 1:] & V[:-1, 1:]
    flat = np.flatnonzero(V.ravel())
    rng = np.random.default_rng(3)
    u0, u1, v0, v1 = dome.bounds
    pts = np.vstack([np.column_stack([rng.uniform(u0, u1, 3000), rng.uniform(v0, v1, 3000)]),
                     UV.reshape(-1, 2)[flat], 0.5 * (UV[:-1, :][V[:-1] & V[1:]] + UV[1:, :][V[:-1] & V[1:]])])
    for k in (1, 6):
        cand = flat[rng.integers(0, flat.size, (len(pts), k))]
        fast = _cells_cover(Q, UV, pts, cand, V.shape[1])
        ref = _cells_cover_numpy(Q, UV, pts, cand, V.shape[1])
        assert np.array_equal(fast, ref)
        assert 0 < fast.sum() < len(pts)


def test_metrics_agree_with_the_compass_metrics_module(dome, ground):
    # an independent computation: gscad.compass.metrics (shapely quads, Gauss samples, circumcircles)
    for uv in [(0.5, 0.5), (0.3, 0.35)]:
        g = GuideCurves.geodesic(dome, uv, 0.2)
        grid, m = evaluate_guides(dome, ground, 1.0, TUBE, GFRP, g)
        inside = grid.valid & (grid.nodes[..., 2] >= Z0)
        bc = metrics.bar_curvature(grid, TUBE, GFRP)
        kappa = np.nanmax(np.where(inside[None], bc.kappa, np.nan))
        assert m["max_curvature"] == pytest.approx(kappa, rel=1e-9)
        # Eq. 1 for a round tube: sigma = E v kappa; utilisation = sigma / 133.3 MPa
        assert m["max_stress"] == pytest.approx(GFRP.E * TUBE.v * kappa, rel=1e-9)
        assert m["max_utilisation"] == pytest.approx(m["max_stress"] / GFRP.allowable("long"), rel=1e-12)
        assert m["connector_count"] == int(inside.sum())
        cov = metrics.coverage(grid, _DiskCut(dome), samples=60).fraction
        # both are sample estimates of the same area fraction; 4000 midpoint samples of ~0.023 m² each
        assert abs(m["coverage"] - cov) < 2e-3


def test_cylinder_closed_forms():
    # iso guides on a cylinder of radius R: circles (kappa = 1/R exactly: the circle through three nodes
    # is the cylinder's section) and straight rulings (kappa = 0); the net is orthogonal (shear 0).
    # Nodes along the circle every d_theta = 2 asin(w / 2R) of angle, along the rulings every w.
    domain = make_cylinder()  # parameter u in [0, 4] (OCC's rational form: angle(u) is not u), v = height
    box = (0.5, 3.5, -4.5, 4.5)  # the target: this box of (u, v)
    w = 1.0
    grid, m = evaluate_guides(domain, box, w, TUBE, GFRP, GuideCurves.iso(domain, (2.0, 0.0)))
    c = domain.evaluate(2.0, 0.0)[:2]

    def theta(u):  # angle of S(u, 0) from S(2, 0) about the axis
        p = domain.evaluate(u, 0.0)[:2]
        return math.atan2(c[0] * p[1] - c[1] * p[0], c @ p)

    dth = 2 * math.asin(w / (2 * CYL_R))
    span = theta(3.5) - theta(0.5)
    assert -theta(0.5) == pytest.approx(span / 2, rel=1e-9)  # the parametrisation is symmetric about u = 2
    n_u = 2 * math.floor(span / 2 / dth) + 1  # nodes on the circle inside the box, around u = 2
    n_v = 2 * math.floor(4.5 / w) + 1  # nodes on a ruling with |v| <= 4.5
    assert m["connector_count"] == n_u * n_v
    assert m["bar_count"] == n_u + n_v
    assert m["max_curvature"] == pytest.approx(1.0 / CYL_R, rel=1e-9)
    assert max(abs(m["min_shear"]), abs(m["max_shear"])) < 1e-9
    assert m["coverage"] == 1.0
    # kept length: rulings 9 m each (exact: v is the height); circles: chords of w over the angle span,
    # the two end chords of each circle prorated linearly in u rather than in angle. The rational
    # parametrisation's speed varies by about 10 % over one chord (u steps 0.31 to 0.37), so each end may
    # be off by up to 0.1 w frac (1 - frac) <= 0.025 m
    expected = n_u * 9.0 + n_v * w * span / dth
    assert abs(m["total_length"] - expected) <= 2 * n_v * 0.025


# ---------------------------------------------------------------------------------------------- search
def test_symmetric_dome_search_finds_the_apex(dome, ground):
    # Geometry: with orthogonal geodesic guides the shear at net node (a, b) is the integral of K over the
    # net rectangle from O to it (Hazzidakis; the angles stay pi/2 along geodesic guides). With a locking
    # limit of 0.15 rad (below the 0.28 rad the apex net reaches at the disk's diagonal corners) no net
    # covers the whole disk r <= 5 m, and the search returns the net of largest coverage. On a dome of
    # revolution cut to a disk centred on the apex, moving O away from the apex lengthens the rectangles
    # that reach the far side, so more of the disk locks: the coverage is largest with O at the apex
    # (checked below: 0.79 at the apex, falling steadily with the offset). The coverage of a discrete net
    # jumps as cells enter or leave the disk when the net shifts, so the optimum is defined to about one
    # pitch: we ask for O within one pitch (1 m) of the apex, in a search region of +/- 3.5 m.
    lock = 0.15
    res = search_guides(dome, ground, 1.0, TUBE, GFRP, space=SearchSpace(u=(0.25, 0.75), v=(0.25, 0.75)),
                        locking_angle=lock, trials=60, seed=2, max_workers=1)
    assert not res.success and "no trial covers" in res.message
    o = dome.evaluate(res.x["u"], res.x["v"])
    assert np.hypot(o[0], o[1]) <= 1.0
    apex = evaluate_guides(dome, ground, 1.0, TUBE, GFRP, GuideCurves.geodesic(dome, (0.5, 0.5), 0.0),
                           locking_angle=lock)[1]["coverage"]
    off = evaluate_guides(dome, ground, 1.0, TUBE, GFRP, GuideCurves.geodesic(dome, (0.6, 0.55), 0.0),
                          locking_angle=lock)[1]["coverage"]  # O 1.6 m from the apex
    assert off < apex - 0.05
    assert res.best["coverage"] >= apex - 0.02


def test_returned_best_satisfies_the_coverage_constraint(dome, ground):
    res = search_guides(dome, ground, 1.0, TUBE, GFRP, trials=24, seed=1, max_workers=1, coverage_min=0.999,
                        space=SearchSpace(u=(0.35, 0.65), v=(0.35, 0.65)))
    assert res.success
    assert res.best["coverage"] >= 0.999
    assert res.best["feasible"]
    # independent check with the metrics module's Gauss sampling (different samples: allow the sampling
    # error of one boundary band, 2e-3)
    assert metrics.coverage(res.grid, _DiskCut(dome), samples=60).fraction >= 0.999 - 2e-3
    feas = res.table["feasible"]
    assert np.all(res.table["coverage"][feas] >= 0.999)
    # the best is the lowest objective among feasible trials
    assert res.table["objective"][res.x["trial"]] == pytest.approx(np.min(res.table["objective"][feas]))
    assert res.trimmed is not None and len(res.trimmed.bars) > 0


def test_same_seed_same_table_serial_and_process_pool(dome, ground):
    space = SearchSpace(u=(0.3, 0.7), v=(0.3, 0.7), crossing=(1.3, 1.8), kinds=("geodesic", "planar"))
    kw = dict(space=space, trials=20, seed=11)
    serial = search_guides(dome, ground, 1.0, TUBE, GFRP, max_workers=1, **kw)
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = search_guides(dome, ground, 1.0, TUBE, GFRP, executor=pool, **kw)
    owned = search_guides(dome, ground, 1.0, TUBE, GFRP, max_workers=2, **kw)  # the default pool
    assert serial.nfev == pooled.nfev == owned.nfev == 20
    assert _table_equal(serial.table, pooled.table)
    assert _table_equal(serial.table, owned.table)
    assert serial.x == pooled.x == owned.x
    other = search_guides(dome, ground, 1.0, TUBE, GFRP, max_workers=1, **(kw | {"seed": 12}))
    assert not _table_equal(serial.table, other.table)


def test_the_best_rebuilt_ahead_is_the_one_rebuilt_after(dome, ground, monkeypatch):
    # with workers, this process rebuilds the best so far on the exact guides while the workers run the
    # last generations (search._Ahead); the final best is always queued (after the last generation), and
    # the result is the serial one: the same metrics, nodes and message, on the caller's surface
    space = SearchSpace(u=(0.35, 0.65), v=(0.35, 0.65), crossing=(1.3, 1.83), kinds=("geodesic", "planar"))
    kw = dict(space=space, trials=100, seed=5)  # a scan of 36, then 2 generations of 32
    serial = search_guides(dome, ground, 1.0, TUBE, GFRP, max_workers=1, **kw)
    taken, real = [], search._Ahead.take

    def take(self, r):
        taken.append((r["trial"], r["trial"] in self.jobs))
        return real(self, r)

    monkeypatch.setattr(search._Ahead, "take", take)
    pooled = search_guides(dome, ground, 1.0, TUBE, GFRP, max_workers=2, **kw)
    assert serial.success and "2 generations" in serial.message
    assert taken[0] == (serial.x["trial"], True)
    assert pooled.x == serial.x and pooled.best == serial.best and pooled.message == serial.message
    assert np.array_equal(pooled.grid.nodes, serial.grid.nodes, equal_nan=True)
    assert np.array_equal(pooled.uncovered, serial.uncovered)
    assert pooled.grid.guides.surface is dome and serial.grid.guides.surface is dome


def test_a_rebuild_queued_ahead_is_skipped_once_a_better_trial_came(dome, ground, monkeypatch):
    from types import SimpleNamespace

    from gscad.compass._search_trials import _blank_row, _Problem, _score, _target_payload

    payload = {"domain": dome.to_dict(), "target": _target_payload(dome, ground, 500), "pitch": 1.0,
               "section": TUBE.to_dict(), "material": GFRP.to_dict(), "term": "long", "locking_angle": 0.6,
               "coverage_min": 0.999, "objective": "max_utilisation"}
    problem = _Problem(payload)
    r = _blank_row((0.5, 0.5, 0.3, 1.57, "geodesic")) | {"trial": 7}
    threads, real = [], search._rebuild

    def spy(*a):
        import threading

        threads.append(threading.current_thread().name)
        return real(*a)

    monkeypatch.setattr(search, "_rebuild", spy)
    eng = SimpleNamespace(best={"trial": 8})  # a better trial than r came before r's rebuild ran
    ahead = search._Ahead(dome, problem, eng)
    ahead.start(r)
    g, grid, m, mask = ahead.take(r)
    ahead.close(wait=True)
    assert threads == ["MainThread"]  # skipped in the thread, rebuilt here
    eng.best = r  # still the best: rebuilt in the thread, the same numbers
    ahead = search._Ahead(dome, problem, eng)
    ahead.start(r)
    g2, grid2, m2, mask2 = ahead.take(r)
    ahead.close(wait=True)
    assert threads[1].startswith("gscad-search-rebuild")
    assert m2 == m and np.array_equal(grid2.nodes, grid.nodes, equal_nan=True)
    assert np.array_equal(mask2[0], mask[0]) and 0.9 < m["coverage"] <= 1.0
    exact = _blank_row((0.5, 0.5, 0.3, 1.57, "geodesic"))
    exact.update(search.grid_metrics(problem, search.compass_mesh(dome, exact_guides(dome, 0.5, 0.5, 0.3, 1.57,
                                                                                     "geodesic"), 1.0,
                                                                  locking_angle=0.6)))
    _score(problem, exact)
    assert exact == m


def test_no_covering_trial_says_so(dome, ground):
    # O confined near a corner of the domain, 6+ m from the disk's centre: the net locks/leaves the
    # domain before it covers the far side of the disk
    res = search_guides(dome, ground, 1.0, TUBE, GFRP, space=SearchSpace(u=(0.02, 0.06), v=(0.02, 0.06)),
                        trials=12, seed=0, max_workers=1, locking_angle=math.radians(30))
    assert not res.success
    best_cov = float(np.max(res.table["coverage"]))
    assert best_cov < 0.999
    assert "no trial covers the target" in res.message
    assert f"best coverage {100 * best_cov:.3f} %" in res.message
    assert res.table["coverage"][res.x["trial"]] == best_cov


def test_keyboard_interrupt_returns_the_best_so_far(dome, ground):
    seen = []

    def cb(state):  # called after each batch of 16 trials
        seen.append(state["evaluations"])
        if state["evaluations"] >= 16:
            raise KeyboardInterrupt

    res = search_guides(dome, ground, 1.0, TUBE, GFRP, trials=40, seed=2, max_workers=1, callback=cb,
                        space=SearchSpace(u=(0.35, 0.65), v=(0.35, 0.65)))
    assert res.interrupted and not res.success
    assert "interrupted" in res.message
    assert res.nfev == 16 == seen[-1]
    feas = res.table["feasible"]
    assert feas.any()
    k = int(np.argmin(np.where(feas, res.table["score"], np.inf)))
    assert res.x["trial"] == k
    assert res.grid is not None


def test_result_json_and_csv_round_trip(dome, ground, tmp_path):
    import csv

    res = search_guides(dome, ground, 1.0, TUBE, GFRP, trials=10, seed=0, max_workers=1,
                        space=SearchSpace(u=(0.4, 0.6), v=(0.4, 0.6)))
    text = json.dumps(res.to_dict(), allow_nan=False)
    back = SearchResult.from_dict(json.loads(text))
    assert back.x == res.x and back.nfev == res.nfev and back.success == res.success
    assert _table_equal(back.table, res.table)
    assert back.grid.shape == res.grid.shape
    path = res.table_csv(tmp_path / "t.csv")
    rows = list(csv.DictReader(path.open() if hasattr(path, "open") else open(tmp_path / "t.csv")))
    assert len(rows) == res.nfev
    assert [float(r["coverage"]) for r in rows] == res.table["coverage"].tolist()


def test_figures(dome, ground, tmp_path):
    from gscad.compass.search_plots import plot_best, plot_trials, save_figure

    res = search_guides(dome, ground, 1.0, TUBE, GFRP, trials=8, seed=0, max_workers=1,
                        space=SearchSpace(u=(0.4, 0.6), v=(0.4, 0.6)))
    figs = ((plot_trials(res), "trials.png"), (plot_best(res), "best.png"), (plot_best(res, view="3d"), "3d.png"))
    for fig, name in figs:
        p = save_figure(fig, tmp_path / name)
        assert p.stat().st_size > 1000


def test_trials_figure_marks_the_trial_the_design_uses(dome, ground):
    # after a structural re-ranking the design may use another trial than the search's best: the figure
    # marks both and says why, in the legend and the title
    from gscad.compass.search_plots import plot_trials, structural_marks

    res = search_guides(dome, ground, 1.0, TUBE, GFRP, trials=8, seed=0, max_workers=1,
                        space=SearchSpace(u=(0.4, 0.6), v=(0.4, 0.6)))
    best = res.x["trial"]
    other = next(k for k in range(res.nfev) if k != best and res.table["feasible"][k])
    choice = [{"trial": other, "margin": 1.2}, {"trial": best, "margin": 1.1}, {"trial": 7, "margin": 0.9}]
    marks = structural_marks(choice)
    assert marks == {"used": other, "why": "largest structural margin of the 3 best", "candidates": [other, best, 7]}
    ax = plot_trials(res, **marks).axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert f"used: trial {other} (largest structural margin of the 3 best)" in labels
    assert any(lb.startswith(f"search's best (trial {best}") for lb in labels)
    assert "also checked (1)" in labels
    assert f"the design uses trial {other}, not the search's best {best}" in ax.get_title()
    # the same trial: one mark that says both
    labels = plot_trials(res, used=best, why="w").axes[0].get_legend_handles_labels()[1]
    assert f"search's best and used (trial {best}) (w)" in labels
    assert structural_marks([]) == {} and structural_marks(None) == {}
    with pytest.raises(InputError):
        plot_trials(res, used=res.nfev)


def test_quiet_by_default_progress_when_asked(dome, ground, capsys):
    kw = dict(trials=8, seed=0, max_workers=1, space=SearchSpace(u=(0.45, 0.55), v=(0.45, 0.55)))
    search_guides(dome, ground, 1.0, TUBE, GFRP, **kw)
    quiet = capsys.readouterr()
    assert quiet.out == "" and quiet.err == ""
    search_guides(dome, ground, 1.0, TUBE, GFRP, progress=True, **kw)
    loud = capsys.readouterr()
    assert loud.out == "" and "8" in loud.err
    # the target sampling and the trials' runner are said before the first result
    assert "guide search: sampling the target (4000 samples)" in loud.err
    assert "trials on this process" in loud.err and loud.err.index("sampling") < loud.err.index("trials on")


def test_callback_can_stop_the_search(dome, ground):
    res = search_guides(dome, ground, 1.0, TUBE, GFRP, trials=40, seed=0, max_workers=1,
                        space=SearchSpace(u=(0.4, 0.6), v=(0.4, 0.6)),
                        callback=lambda st: st["evaluations"] >= 8)
    # the callback runs after each batch of 16 trials (search._BATCH)
    assert res.nfev == 16 and "stopped by the callback" in res.message
    assert res.success and not res.interrupted


def test_bad_input(dome, ground):
    with pytest.raises(InputError, match="objective"):
        search_guides(dome, ground, 1.0, TUBE, GFRP, objective="beauty", trials=2)
    with pytest.raises(InputError, match="crossing"):
        SearchSpace(crossing=(0.0, 1.0))
    with pytest.raises(InputError, match="kinds"):
        SearchSpace(kinds=("spiral",))
    with pytest.raises(InputError, match="coverage_min"):
        search_guides(dome, ground, 1.0, TUBE, GFRP, coverage_min=1.5, trials=2)
    with pytest.raises(InputError, match="target"):
        search_guides(dome, "ground", 1.0, TUBE, GFRP, trials=2)
    with pytest.raises(InputError, match="leaves the domain"):
        search_guides(dome, ground, 1.0, TUBE, GFRP, space=SearchSpace(u=(0.5, 1.5)), trials=2)


def test_cli_search_writes_grid_table_and_figures(tmp_path):
    from gscad.cli import main

    out = tmp_path / "best.json"
    rc = main(["search", "demo", "--pitch", "2.0", "--trials", "8", "--workers", "1", "--out", str(out),
               "--no-progress"])
    assert rc in (0, 2)  # 2: no feasible guides at this coarse pitch (the files are written anyway)
    for name in ("best_trials.csv", "best_trials.png", "best_mesh.png", "best_mesh3d.png"):
        assert (tmp_path / name).exists(), name
    for p in (out,):
        assert p.exists(), p
    assert len((tmp_path / "best_trials.csv").read_text().splitlines()) == 9


@pytest.fixture(scope="module")
def demo_cut():
    from gscad.data import demo
    from gscad.surfaces.domain import cut

    domain = demo.domain_surface()
    return domain, cut(domain, Plane(z=0.0), keep="largest")  # the corner "ears" are dropped


def test_a_cut_target_is_its_kept_piece_only(demo_cut):
    from gscad.compass._search_trials import _inside_fn, _target_payload

    domain, c = demo_cut
    assert len(c.dropped) >= 1
    tgt = _target_payload(domain, c, 4000)
    # c.area is OCC's surface integral over the kept face; the uv-midpoint samples give it to ~1 %
    # (the plane alone would also count the dropped ears, some 14 m² more)
    assert abs(tgt["area"] - c.area) <= 0.01 * c.area
    assert tgt["area"] < _target_payload(domain, Plane(z=0.0), 4000)["area"] - 5.0
    assert np.all(c.inside(tgt["uv"][:, 0], tgt["uv"][:, 1]))
    # the workers' node test (uv outlines of the dropped pieces) agrees with the Cut's own classifier
    rng = np.random.default_rng(1)
    u0, u1, v0, v1 = domain.bounds
    uv = np.stack([rng.uniform(u0, u1, 4000), rng.uniform(v0, v1, 4000)], 1)
    mine = _inside_fn(tgt["test"])(domain.evaluate(uv[:, 0], uv[:, 1]), uv) >= 0
    assert np.array_equal(mine, c.inside(uv[:, 0], uv[:, 1]))


def test_search_on_a_cut_with_dropped_pieces_is_feasible(demo_cut):
    from gscad.data import demo

    domain, c = demo_cut
    res = search_guides(domain, c, 1.0, demo.tube(), GFRP, trials=16, max_workers=1, seed=0)
    assert res.success and res.n_feasible >= 1
    assert res.best["coverage"] >= 0.999
    # the best grid is trimmed by the Cut: every kept node is in the kept piece (OCC's classifier)
    kept = res.trimmed.valid
    assert kept.sum() > 100
    assert np.all(c.inside(res.grid.uv[kept][:, 0], res.grid.uv[kept][:, 1]))


# ---------------------------------------------------------------------------------------------- round-off
def _ranking(res) -> list[int]:
    """Trial numbers by (score, trial): the order every comparison of the search uses."""
    t = res.table
    return sorted(range(res.nfev), key=lambda k: (float(t["score"][k]), int(t["trial"][k])))


def _perturb_metrics(monkeypatch, rel: float, seed: int) -> None:
    """Multiply every number grid_metrics returns by (1 + rel * N(0, 1)): the round-off another CPU, BLAS
    kernel or numpy build could add (both the trials' and the exact rebuild's metrics)."""
    from gscad.compass import _search_trials, search

    real = _search_trials.grid_metrics
    rng = np.random.default_rng(seed)

    def noisy(problem, grid, covered_mask=None):
        m = real(problem, grid, covered_mask)
        return {k: float(v) * (1.0 + rel * rng.standard_normal()) if isinstance(v, (int, float)) else v
                for k, v in m.items()}

    monkeypatch.setattr(_search_trials, "grid_metrics", noisy)
    monkeypatch.setattr(search, "grid_metrics", noisy)


@pytest.mark.parametrize("objective", ["max_utilisation", "bar_count"])
def test_round_off_noise_does_not_change_the_search(dome, ground, monkeypatch, objective):
    # 1e-12 relative noise on every metric is 1000x below the search's resolution (quantise: 10
    # significant digits): the same trials are evaluated (differential evolution follows the same path),
    # in the same ranking, and the same guides are chosen. bar_count is the hard case: integer counts tie
    # between many trials, and the ties must be broken by the trial number, not by the noise.
    space = SearchSpace(u=(0.35, 0.65), v=(0.35, 0.65))
    kw = dict(space=space, trials=40, seed=3, max_workers=1, objective=objective)
    clean = search_guides(dome, ground, 1.0, TUBE, GFRP, **kw)
    assert clean.success and clean.n_feasible >= 5
    for seed in (1, 2):
        with monkeypatch.context() as mp:
            _perturb_metrics(mp, 1e-12, seed)
            noisy = search_guides(dome, ground, 1.0, TUBE, GFRP, **kw)
        assert noisy.x == clean.x
        for c in ("u", "v", "angle", "crossing"):  # the same trials, in the same order
            assert np.array_equal(noisy.table[c], clean.table[c])
        assert _ranking(noisy) == _ranking(clean)
        assert np.array_equal(noisy.table["objective"], clean.table["objective"])
        assert np.array_equal(noisy.table["feasible"], clean.table["feasible"])
    if objective == "bar_count":  # the test has teeth: the counts do tie
        feas = clean.table["feasible"]
        assert len(set(clean.table["objective"][feas].tolist())) < int(feas.sum())


def test_quantise_resolution():
    from gscad.compass._search_trials import SIGNIFICANT_DIGITS, quantise

    assert SIGNIFICANT_DIGITS == 10
    assert quantise(0.9266246159713944) == 0.926624616
    assert quantise(42.0 * (1 + 1e-12)) == 42.0
    assert quantise(581.0564980312764) == 581.056498
    assert quantise(0.0) == 0.0 and quantise(math.inf) == math.inf
    # values 1e-12 apart are equal once quantised (unless a rounding boundary falls between them,
    # which happens with probability ~1e-12 / 1e-10 per value)
    x = 0.123456789012345
    assert quantise(x) == quantise(x * (1 + 1e-12))
