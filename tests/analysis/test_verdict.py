"""The verdict of the checks: items (value, limit, utilisation, verdict), deviation from the design, stability."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from gscad.analysis.checks import CheckItem, Checks, check, design_deviation
from gscad.analysis.loads import Combination, LoadCase, LoadSet
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import relax
from gscad.materials import Material, Tube
from gscad.surfaces import Surface

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()


def _cap(x, y, lift=0.0):
    return 1.5 - 0.09 * ((x - 2) ** 2 + (y - 2) ** 2) + lift


def _braced_grid(n=5):
    """n x n bars on the shallow cap z = _cap(x, y) over [0, 4]², one diagonal brace per cell, border pinned."""
    s = np.linspace(0, 4, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, _cap(X, Y)], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    braces = [np.array([P[i, j], P[i + 1, j + 1]]) for i in range(n - 1) for j in range(n - 1)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    return StructuralModel.from_members(lines + braces, TUBE, MAT, supports=border,
                                        kinds=["bar"] * (2 * n) + ["brace"] * len(braces))


def _surface(lift=0.0):
    """The cap as a B-spline through a 41 x 41 grid over [-1, 5]² (wider than the net)."""
    s = np.linspace(-1, 5, 41)
    X, Y = np.meshgrid(s, s, indexing="ij")
    return Surface.from_points(np.stack([X, Y, _cap(X, Y, lift)], axis=-1))


def _distance_to_cap(p, lift):
    """Distance of point p to the analytic cap z = _cap(x, y) + lift: the best of a 1 cm grid search over
    p ± 1 m in plan, polished by BFGS (independent of the B-spline and of its closest-point solver)."""
    f = lambda q: float(np.sum((np.array([q[0], q[1], _cap(q[0], q[1], lift)]) - p) ** 2))
    s = np.linspace(-1, 1, 201)
    X, Y = np.meshgrid(p[0] + s, p[1] + s, indexing="ij")
    d2 = (X - p[0]) ** 2 + (Y - p[1]) ** 2 + (_cap(X, Y, lift) - p[2]) ** 2
    k = np.unravel_index(np.argmin(d2), d2.shape)
    return math.sqrt(minimize(f, [X[k], Y[k]], method="BFGS", options={"gtol": 1e-12}).fun)


def _loads(m, er):
    F = np.zeros((m.n_nodes, 3))
    F[:, 2] = -100.0
    return LoadSet([LoadCase("G", "G", er.external_loads), LoadCase("S", "S", F)],
                   [Combination("ULS S", "ULS", {"G": 1.35, "S": 1.5}),
                    Combination("SLS S", "SLS", {"G": 1.0, "S": 1.0})])


@pytest.fixture(scope="module")
def erected():
    m = _braced_grid()
    er = relax(m, self_weight=True)
    assert er.converged and er.stable, er.message
    return m, er


def test_deviation_from_the_design_surface(erected):
    m, er = erected
    used = np.unique(m.elements[er.active])
    for lift, passes in ((0.0, True), (0.5, False)):
        ch = check(m, er, _loads(m, er), design_surface=_surface(lift), buckling=False)
        exact = np.array([_distance_to_cap(p, lift) for p in er.nodes[used]])
        assert ch.deviation_max == pytest.approx(exact.max(), rel=1e-4, abs=1e-6)
        assert ch.deviation_rms == pytest.approx(math.sqrt(np.mean(exact ** 2)), rel=1e-4, abs=1e-6)
        # default limit: span / 100, the span the largest plan distance between supports (the diagonal)
        assert ch.deviation_limit == pytest.approx(4 * math.sqrt(2) / 100)
        item = next(i for i in ch.items if i.name == "deviation")
        assert item.passed is passes and ch.deviation_ok is passes and ch.passed is (passes and ch.passed)
        assert item.utilisation == pytest.approx(ch.deviation_max / ch.deviation_limit)
        assert "design surface" in item.detail
    assert not ch.passed  # the 0.5 m lift fails the design whatever the rest says
    # a user limit in m: 1 m passes the 0.5 m lift
    assert check(m, er, _loads(m, er), design_surface=_surface(0.5), deviation_limit=1.0, buckling=False).deviation_ok
    # without a surface: the distance to the model's reference geometry (ErectedShape.deviation)
    assert np.allclose(design_deviation(m, er), er.deviation)


def test_items_carry_value_limit_utilisation_and_verdict(erected):
    m, er = erected
    ch = check(m, er, _loads(m, er), deflection_limit=1e-6)
    names = [i.name for i in ch.items]
    assert names == ["erection stress", "stress", "deflection", "buckling", "deviation", "stability"]
    by = {i.name: i for i in ch.items}
    uls, sls = ch.combinations
    assert by["stress"].value == uls.max_stress and by["stress"].limit == ch.load_allowable
    assert by["deflection"].value == sls.max_displacement and by["deflection"].limit == 1e-6
    assert not by["deflection"].passed and not ch.passed and not ch.deflection_ok
    assert by["buckling"].utilisation == pytest.approx(ch.min_buckling_factor / uls.buckling_factor)
    # stability: the first natural frequency against that of the positive-definiteness threshold
    assert by["stability"].value == pytest.approx(math.sqrt(er.min_eigenvalue) / (2 * math.pi))
    assert by["stability"].utilisation == pytest.approx(math.sqrt(er.eigenvalue_tolerance / er.min_eigenvalue))
    assert by["stability"].passed
    for i in ch.items:
        assert i.passed == (i.utilisation <= 1)
    assert ch.worst.name == "deflection" and ch.worst.utilisation == max(i.utilisation for i in ch.items)
    d = ch.to_dict()
    assert [(i["name"], i["verdict"]) for i in d["items"]] == [(i.name, "PASS" if i.passed else "FAIL")
                                                                for i in ch.items]
    back = Checks.from_dict(d)
    assert [i.to_dict() for i in back.items] == d["items"] and back.passed == ch.passed


def test_an_unstable_erection_fails_the_stability_check(erected):
    m, er = erected
    from dataclasses import replace

    bad = replace(er, stable=False, min_eigenvalue=-4.0)
    ch = check(m, bad, _loads(m, er), buckling=False)
    item = next(i for i in ch.items if i.name == "stability")
    assert not item.passed and math.isinf(item.utilisation) and not ch.passed and not ch.stability_ok
    assert item.value == pytest.approx(-2.0 / (2 * math.pi)) and "unstable" in item.detail


def test_check_item_utilisation():
    assert CheckItem.upper("stress", 150.0, 200.0, "Pa").utilisation == 0.75
    assert CheckItem.lower("buckling", 6.0, 3.0, "").utilisation == 0.5
    assert not CheckItem.lower("buckling", -1.0, 3.0, "").passed
