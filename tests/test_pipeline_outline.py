"""The check of the outline bracing on the analysis model (gscad.pipeline.unbraced_cut_cells) and the
report's plain-words explanations of failing checks (gscad.pipeline_outputs.failing_checks)."""

from __future__ import annotations

import numpy as np
import pytest

from gscad.analysis.model import StructuralModel
from gscad.materials import Material, Tube
from gscad.pipeline import unbraced_cut_cells

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()


def _cut_flat_grid(n=11, c=8.3):
    """A flat 11 x 11 grid of pitch 1 m keeping the nodes with x + 0.7 y < c, the bars cut (and
    anchored) on that line, one diagonal brace in every full cell (as the fabrication bracing)."""
    s = np.linspace(0.0, n - 1.0, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 0 * X], axis=-1)
    keep = X + 0.7 * Y < c
    P[~keep] = np.nan

    class Bar:
        def __init__(self, fam, idx, pts, start_kind, end_kind):
            self.family, self.nodes, self.points = fam, np.array(idx), np.array(pts)
            self.start_kind, self.end_kind = start_kind, end_kind

    class Trimmed:
        nodes = P
        bars = []

    for fam in (0, 1):
        for k in range(n):
            idx = [(i, k) if fam == 0 else (k, i) for i in range(n) if keep[(i, k) if fam == 0 else (k, i)]]
            if len(idx) < 1:
                continue
            pts = [P[ij] for ij in idx]
            a = P[idx[-1]]
            d = np.array([1.0, 0.0, 0.0]) if fam == 0 else np.array([0.0, 1.0, 0.0])
            pts.append(a + (c - a[0] - 0.7 * a[1]) / (d[0] + 0.7 * d[1]) * d)
            Trimmed.bars.append(Bar(fam, idx, pts, "support", "support"))
    full = keep[:-1, :-1] & keep[1:, :-1] & keep[1:, 1:] & keep[:-1, 1:]
    braces = [np.array([P[i, j], P[i + 1, j + 1]]) for i, j in zip(*np.nonzero(full))]
    return StructuralModel.from_grid(Trimmed, TUBE, MAT, bracing=braces), Trimmed, braces


def _mechanisms(model: StructuralModel) -> int:
    """In-plane mechanisms of the pin-jointed framework of every element (Maxwell-Calladine:
    2 j - rank of the compatibility matrix, j = free joints; the net's bars have no shear stiffness)."""
    free = np.setdiff1d(np.arange(model.n_nodes), model.supports)
    col = -np.ones(model.n_nodes, dtype=int)
    col[free] = np.arange(len(free))
    C = np.zeros((model.n_elements, 2 * len(free)))
    for r, (a, b) in enumerate(model.elements):
        e = model.nodes[b, :2] - model.nodes[a, :2]
        e /= np.linalg.norm(e)
        for node, sign in ((a, -1.0), (b, 1.0)):
            if col[node] >= 0:
                C[r, 2 * col[node]:2 * col[node] + 2] = sign * e
    return 2 * len(free) - np.linalg.matrix_rank(C)


def test_the_unbraced_sides_close_every_cut_cell():
    model, trimmed, braces = _cut_flat_grid()
    extra = unbraced_cut_cells(model)
    assert extra and all(b.shape == (2, 3) for b in extra)
    braced = StructuralModel.from_grid(trimmed, TUBE, MAT, bracing=braces + extra)
    edges = {frozenset(map(int, e)) for e in braced.elements}
    sup = set(braced.supports.tolist())
    tri = braced.panels[braced.panels[:, 3] == braced.panels[:, 2]]
    assert len(tri)
    for a, b, c, _ in tri:  # every side of every cut-cell triangle is a member or ground between anchors
        for p, q in ((a, b), (b, c), (c, a)):
            assert frozenset((int(p), int(q))) in edges or (p in sup and q in sup)
    assert unbraced_cut_cells(braced) == []  # nothing left to add
    # a pin-jointed framework triangulated up to its anchors is rigid (Maxwell-Calladine: no mechanism);
    # the cut strip of the fabrication bracing alone is already held in plane by the stubs to the
    # anchors (no mechanism either): the outline diagonals add shear stiffness, they do not remove a
    # mechanism (on the demo: buckling factor +4 %, SLS deflection -7 %)
    assert _mechanisms(braced) == 0
    assert _mechanisms(model) == 0
    assert braced.n_elements == model.n_elements + len(extra)


def test_failing_checks_say_why_in_plain_words():
    # a report of a design whose checks fail: each failing check gets one sentence with its numbers
    from types import SimpleNamespace

    from gscad.analysis.checks import Checks, CombinationResult
    from gscad.pipeline_outputs import failing_checks

    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, -5.0, 1.5]])
    erected = SimpleNamespace(stress=np.array([150e6, 10e6]), stress_max=150e6, elements=np.array([[0, 1], [1, 2]]),
                              nodes=nodes)
    combos = [CombinationResult("ULS W 90", "ULS", 0.02, 210e6, 1.05, 0.9, 0, None, 2),
              CombinationResult("SLS W 90", "SLS", 0.2, 150e6, 0.75)]
    checks = Checks(150e6, MAT.allowable("long"), MAT.allowable("short"), 0.1, 3.0, combos)
    design = SimpleNamespace(erected=erected, checks=checks, material=MAT, section=TUBE)
    why = dict(failing_checks(design))
    assert set(why) == {"erection stress", "stress under load", "deflection", "buckling"}
    # Eq. 1: the radius the stress implies, R = E v / sigma = 25e9 x 0.02085 / 150e6 = 3.475 m
    assert "3.48 m" in why["erection stress"] and "(0.5, 0.0, 0.0)" in why["erection stress"]
    assert "0.90 times" in why["buckling"] and "(2.0, -5.0, 1.5)" in why["buckling"]
    assert "200 mm" in why["deflection"] and "100 mm limit" in why["deflection"]
    ok = Checks(100e6, MAT.allowable("long"), MAT.allowable("short"), 0.1, 3.0,
                [CombinationResult("ULS", "ULS", 0.01, 150e6, 0.75, 3.5)])
    erected_ok = SimpleNamespace(**{**erected.__dict__, "stress_max": 100e6})
    assert failing_checks(SimpleNamespace(erected=erected_ok, checks=ok, material=MAT, section=TUBE)) == []


def test_check_margin_is_the_worst_ratio_of_the_checks():
    # margins of a hand-made set of results: erection 133.3/100 = 1.333, ULS stress 200/160 = 1.25,
    # deflection 0.1/0.02 = 5, buckling 2.7/3 = 0.9 -> the design's margin is the buckling one, 0.9
    from types import SimpleNamespace

    from gscad.analysis.checks import Checks, CombinationResult
    from gscad.pipeline import check_margin

    combos = [CombinationResult("ULS W", "ULS", 0.03, 160e6, 0.8, 2.7), CombinationResult("SLS W", "SLS", 0.02, 120e6, 0.6)]
    ch = Checks(100e6, MAT.allowable("long"), MAT.allowable("short"), 0.1, 3.0, combos)
    design = SimpleNamespace(erected=SimpleNamespace(converged=True, stress_max=100e6), checks=ch)
    assert check_margin(design) == pytest.approx(0.9, rel=1e-12)
    combos[0].buckling_factor = 6.0
    assert check_margin(design) == pytest.approx(1.25, rel=1e-12)  # now the ULS stress governs
    design.checks = None
    assert check_margin(design) == -np.inf


def test_nonlinear_path_is_linear_for_small_factors():
    # the governing buckling combination solved nonlinearly at small factors of its increment: the
    # response is the linear frame's to within the difference of the two models (the rod model ignores
    # the layer eccentricity and torsion: a few %), and doubling the factor doubles it (to 2 %)
    from types import SimpleNamespace

    from gscad.analysis.checks import check
    from gscad.analysis.loads import Combination, LoadCase, LoadSet
    from gscad.analysis.relax import relax
    from gscad.pipeline import nonlinear_path

    n = 5
    s = np.linspace(0, 4, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 1.5 - 0.09 * ((X - 2) ** 2 + (Y - 2) ** 2)], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    braces = [np.array([P[i, j], P[i + 1, j + 1]]) for i in range(n - 1) for j in range(n - 1)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    m = StructuralModel.from_members(lines + braces, TUBE, MAT, supports=border,
                                     kinds=["bar"] * (2 * n) + ["brace"] * len(braces))
    er = relax(m, self_weight=True)
    F = np.zeros((m.n_nodes, 3))
    F[:, 2] = -50.0
    loads = LoadSet([LoadCase("G", "G", er.external_loads), LoadCase("S", "S", F)],
                    [Combination("ULS S", "ULS", {"G": 1.0, "S": 1.5})])
    ch = check(m, er, loads, deflection_limit=1.0)
    design = SimpleNamespace(checks=ch, erected=er, loads=loads, model=m,
                             config=SimpleNamespace(analysis=SimpleNamespace(nonlinear_factors=[0.01, 0.02])))
    a, b = nonlinear_path(design, design.config.analysis.nonlinear_factors)
    assert a["combination"] == "ULS S" and a["converged"] and b["converged"]
    assert b["linear_displacement"] == pytest.approx(2 * a["linear_displacement"], rel=1e-12)
    assert a["max_displacement"] == pytest.approx(a["linear_displacement"], rel=0.1)
    assert b["max_displacement"] == pytest.approx(2 * a["max_displacement"], rel=0.02)
