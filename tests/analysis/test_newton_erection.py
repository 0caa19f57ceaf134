"""Newton-first erection (relax(method="newton"), issue 13) against the dynamic-relaxation-first path."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import relax
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube

TUBE = Tube(0.010, 0.001)
MAT = Material.gfrp()
EI = MAT.E * TUBE.I
L = 2.0
TIGHT = dict(rtol=1e-10, atol=1e-10)  # both paths end with Newton: the results then agree to round-off


def _straight(n):
    x = np.linspace(0.0, L, n + 1)
    return np.c_[x, 0 * x, 0 * x]


def _cantilever(n=40):
    # Bisshopp & Drucker 1945, dead tip load P L²/EI = 1: tip v/L = 0.30172 (as test_relax)
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports=[[0, 0, 0]], support_kind="clamped")
    F = np.zeros((n + 1, 3))
    F[-1, 2] = -EI / L**2
    return model, dict(loads=F)


def _elastica(n=20):
    # pinned ends brought to d = 0.7 L from a sine above the chord: w/L = 0.31431 (as test_relax)
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports="ends",
                                         support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
    s = np.linspace(0.0, 1.0, n + 1)
    return model, dict(start=np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)])


def _net():
    # a flat 5 x 5 net (1 m pitch) with a small bump, border pulled 10 % in: buckles up into a dome
    n = 5
    s = np.linspace(-2, 2, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 0 * X], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    model = StructuralModel.from_members(lines, Tube(0.0417, 0.0035), MAT, supports=border,
                                         support_targets=border * [0.9, 0.9, 0.0])
    x, y = model.nodes[:, 0], model.nodes[:, 1]
    bump = np.c_[x, y, 0.05 * np.cos(x * np.pi / 4) * np.cos(y * np.pi / 4)]
    return model, dict(start=bump, steps=4, self_weight=True)


@pytest.mark.parametrize("case", ["cantilever", "elastica", "net"])
def test_newton_first_equals_dr_first(case):
    model, kw = {"cantilever": _cantilever, "elastica": _elastica, "net": _net}[case]()
    old = relax(model, method="dr", **kw, **TIGHT)
    new = relax(model, **kw, **TIGHT)  # method="newton" is the default
    assert old.converged and new.converged
    np.testing.assert_allclose(new.nodes, old.nodes, rtol=0, atol=1e-8)
    assert new.stable == old.stable
    if case == "net":  # at the last step Newton reaches an unstable equilibrium (z = 0.63 m at the centre):
        # the stability check finds it and the net is erected the DR-first way, to its stable dome
        assert new.stable is True and new.iterations > 0
    else:
        assert new.iterations == 0  # Newton followed every step: no dynamic relaxation
    if case == "cantilever":
        assert -new.nodes[-1, 2] / L == pytest.approx(0.30172, rel=1e-3)
    if case == "elastica":
        assert new.nodes[:, 2].max() / L == pytest.approx(0.31431, rel=2e-3)
    if case == "net":
        assert new.nodes[np.argmin(np.linalg.norm(model.nodes, axis=1)), 2] > 0.3  # the dome, up
    if case in ("cantilever", "elastica"):  # issue 13: <= 1/10 of the DR-first iterations (DR + Newton)
        assert new.iterations + new.newton_iterations <= (old.iterations + old.newton_iterations) / 10


def test_newton_failure_falls_back_to_dynamic_relaxation(monkeypatch):
    # a solver that always fails: every Newton step is refused, dynamic relaxation erects alone and the
    # result is the Newton one to the DR tolerance (residual / stiffness)
    model, kw = _elastica()
    ref = relax(model, **kw)
    relax_mod = sys.modules["gscad.analysis.relax"]

    def broken(self, K, b, groups=None):
        raise RuntimeError("singular tangent stiffness")

    monkeypatch.setattr(relax_mod._Solver, "solve", broken)
    r = relax(model, **kw)
    assert r.converged and r.iterations > 0 and r.newton_iterations == 0
    assert r.residual <= r.tolerance
    np.testing.assert_allclose(r.nodes, ref.nodes, atol=1e-5)


def test_limit_point_is_passed_by_dynamic_relaxation():
    # von Mises truss (test_relax): below the limit load Newton follows alone; above it no equilibrium is
    # near the start, Newton fails in every increment and dynamic relaxation snaps the truss through
    b, h = 1.0, 0.05
    sec = Tube(0.02, 0.002)
    model = StructuralModel.from_members([np.array([[-b, 0, 0], [0, 0, h]]), np.array([[b, 0, 0], [0, 0, h]])],
                                         sec, MAT, supports=np.array([[-b, 0, 0], [b, 0, 0], [0, 0, h]]),
                                         support_kind="y")
    model.support_kinds = ["y" if np.allclose(model.nodes[i], [0, 0, h]) else "pinned" for i in model.supports]
    EA, L0 = MAT.E * sec.A, math.hypot(b, h)
    P_shallow = 2 * EA * h**3 / (3 * math.sqrt(3) * L0**3)  # 0.5 % above the exact limit load
    F = np.zeros((3, 3))
    F[1, 2] = -0.9 * P_shallow
    below = relax(model, loads=F)
    assert below.converged and below.iterations == 0 and below.nodes[1, 2] > 0
    F[1, 2] = -1.02 * P_shallow
    above = relax(model, loads=F)
    assert above.converged and above.iterations > 0 and above.nodes[1, 2] < -0.9 * h


def _lath_cantilever():
    # a lath (4-DOF rods: anisotropic) bent and twisted by an oblique tip load
    n = 10
    model = StructuralModel.from_members([_straight(n)], Rectangle(0.005, 0.05), MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    F = np.zeros((n + 1, 3))
    F[-1] = [0.0, 0.5, -5.0]
    return model, dict(loads=F)


def _twisted_bar():
    # a tube clamped at both ends, the far end moved out of plane and turned: bending + uniform torque
    x = np.linspace(0, L, 13)
    model = StructuralModel.from_members([np.c_[x, 0 * x, 0 * x]], TUBE, MAT, supports="ends",
                                         support_kind="clamped",
                                         support_targets=[[0, 0, 0], [0.9 * L, 0.1 * L, 0.1 * L]])
    model.support_tangents[1] = [0.0, -1.0, 0.0]
    return model, dict(steps=2, support_rotations=[0.0, 0.3])


@pytest.mark.parametrize("case", ["lath", "twisted"])
def test_torsion_newton_first_equals_dr_first(case):
    model, kw = {"lath": _lath_cantilever, "twisted": _twisted_bar}[case]()
    old = relax(model, method="dr", **kw, **TIGHT)
    new = relax(model, **kw, **TIGHT)
    assert old.converged and new.converged and new.torsion and old.torsion
    np.testing.assert_allclose(new.nodes, old.nodes, rtol=0, atol=1e-8)
    np.testing.assert_allclose(new.torque, old.torque, rtol=1e-6, atol=1e-9 * np.abs(old.torque).max())
    assert new.iterations == 0 and new.newton_iterations < (old.iterations + old.newton_iterations) / 10


def test_method_is_checked():
    model, kw = _cantilever(4)
    with pytest.raises(InputError, match="method"):
        relax(model, method="newton-raphson", **kw)


class _FloorPath:
    """A continuation path whose Newton ends on a round-off floor of 1.8e-7 N at the equilibrium (state 1.0),
    where the tolerance (rtol x the forces of the state) is 3.6e-7 N; at the start (state 0.0) it is 1.0e-7 N
    (the demo grid at rtol = atol = 1e-10 before the fix: the step went to dynamic relaxation)."""

    dr_rtol, rtol = 1e-2, 1e-10

    def __init__(self):
        self.dr_calls = 0

    def place(self, x, fraction):
        return x

    def residual(self, x, shift=None):
        return np.zeros(1), 2e4 if x == 0.0 else 1.8e-7

    def tolerance(self, x):
        return 1.0e-7 if x == 0.0 else 3.6e-7

    def newton(self, x, tol, res0, shift, max_it, it0):
        return 1.0, 5, 1.8e-7

    def dr(self, x, rtol, it0):
        self.dr_calls += 1
        return 1.0, 100, 0, 1.8e-7, 3.6e-7, True


def test_continuation_ends_on_the_tolerance_of_the_equilibrium_reached():
    relax_mod = sys.modules["gscad.analysis.relax"]
    path = _FloorPath()
    x, dr_it, resets, nit, res, tol, message = relax_mod._continuation(path, 0.0, 1)
    assert (x, dr_it, nit, res, tol, message) == (1.0, 0, 5, 1.8e-7, 3.6e-7, "")
    assert path.dr_calls == 0
