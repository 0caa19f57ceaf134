"""Dynamic relaxation with bending against closed forms (REFERENCES.md; research/analysis.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape, relax, self_weight_forces
from gscad.errors import InputError
from gscad.materials import Material, Tube

# A slender tube: EA L²/EI ≈ 4e5 at L = 2 m, so the axial strain (≈ 3e-5) is far below the 0.1 %
# budget of the comparisons with the inextensible closed forms.
TUBE = Tube(0.010, 0.001)
MAT = Material.gfrp()
EI = MAT.E * TUBE.I
L = 2.0


def _straight(n):
    x = np.linspace(0.0, L, n + 1)
    return np.c_[x, 0 * x, 0 * x]


def test_pinned_elastica_d07():
    # Euler elastica, pinned ends brought to d = 0.7 L: P L²/EI = 11.653, rise w/L = 0.31431
    # (analysis.md §4.1; P = 4 K(k)² EI/L², w/L = k/K(k)).
    n = 80  # the thrust converges as 1/n² (0.16 % at 40 elements, 0.04 % at 80)
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports="ends",
                                         support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
    s = np.linspace(0.0, 1.0, n + 1)
    start = np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)]  # a first guess above the chord
    r = relax(model, start=start)
    assert r.converged, r.message
    assert r.nodes[:, 2].max() / L == pytest.approx(0.31431, rel=1e-3)
    thrust = abs(r.reactions[0, 0])
    assert thrust * L**2 / EI == pytest.approx(11.653, rel=1e-3)
    # bending moment at midspan = P w (statics of the half elastica)
    mid = n // 2
    assert r.moment[mid, 0] == pytest.approx(thrust * r.nodes[mid, 2], rel=1e-3)


def test_pinned_elastica_by_dynamic_relaxation_alone():
    # same closed form, pure kinetic-damping DR (no Newton polish), 20 elements (w/L = 0.31431)
    n = 20
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports="ends",
                                         support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
    s = np.linspace(0.0, 1.0, n + 1)
    r = relax(model, start=np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)], newton=False, rtol=1e-8)
    assert r.converged and r.newton_iterations == 0 and r.resets > 0
    assert r.nodes[:, 2].max() / L == pytest.approx(0.31431, rel=2e-3)


def test_large_deflection_cantilever():
    # Bisshopp & Drucker 1945, dead tip load P L²/EI = 1: v/L = 0.30172, u/L = 0.05643,
    # root moment M L/EI = 0.94357 (analysis.md §4.2).
    n = 40
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports=[[0, 0, 0]], support_kind="clamped")
    F = np.zeros((n + 1, 3))
    F[-1, 2] = -EI / L**2
    r = relax(model, loads=F)
    assert r.converged, r.message
    tip = r.nodes[-1]
    assert -tip[2] / L == pytest.approx(0.30172, rel=1e-3)
    assert 1 - tip[0] / L == pytest.approx(0.05643, rel=1e-3)
    assert r.reactions[0, 2] == pytest.approx(EI / L**2, rel=1e-9)  # vertical equilibrium
    # the clamp's half-segment curvature sits l/3 from the root: first-order, 1 %
    assert r.moment[0, 0] * L / EI == pytest.approx(0.94357, rel=1e-2)


def test_strip_closed_into_ring():
    # a straight strip of length L closed into a ring: R = L / 2π, M = EI/R, sigma = E v / R
    # (analysis.md §4.3). Start from an ellipse of the same perimeter; the ring is the equilibrium.
    n = 120
    t = np.linspace(0, 2 * np.pi, n + 1)
    R = L / (2 * np.pi)
    pts = np.c_[1.25 * R * np.cos(t), 0.8 * R * np.sin(t), 0 * t]
    pts[-1] = pts[0]
    model = StructuralModel.from_members([pts], TUBE, MAT, supports=None,
                                         rest_lengths=[np.full(n, L / n)])
    assert model.closed(0)
    r = relax(model, newton=False, rtol=1e-6)
    assert r.converged, r.message
    c = r.nodes.mean(axis=0)
    radius = np.linalg.norm(r.nodes - c, axis=1)
    assert radius == pytest.approx(np.full(n, R), rel=1e-3)
    # discrete curvature of the regular n-gon: 2 tan(π/n)/l, exact ring value to (π/n)²/3
    assert r.moment.mean() == pytest.approx(EI / R, rel=1e-3)
    assert r.stress.max() == pytest.approx(MAT.E * TUBE.v / R, rel=1e-3)
    assert np.abs(r.axial_force).max() < 1e-3 * EI / R**2


def _von_mises(P_factor):
    b, h = 1.0, 0.05
    sec = Tube(0.02, 0.002)
    EA = MAT.E * sec.A
    L0 = math.hypot(b, h)
    # the apex is held in y: on two pins alone the truss could turn about the line through them
    model = StructuralModel.from_members([np.array([[-b, 0, 0], [0, 0, h]]), np.array([[b, 0, 0], [0, 0, h]])],
                                         sec, MAT, supports=np.array([[-b, 0, 0], [b, 0, 0], [0, 0, h]]),
                                         support_kind="y")
    model.support_kinds = ["y" if np.allclose(model.nodes[i], [0, 0, h]) else "pinned" for i in model.supports]
    # exact (not shallow) limit load: max over the apex drop w of P(w) = 2 N (h - w)/L
    def P(w):
        Lw = math.hypot(b, h - w)
        return 2 * EA * (L0 - Lw) / L0 * (h - w) / Lw
    w_lim = minimize_scalar(lambda w: -P(w), bounds=(0, h), method="bounded", options={"xatol": 1e-12}).x
    Pmax = P(w_lim)
    F = np.zeros((3, 3))
    F[1, 2] = -P_factor * Pmax
    return model, F, Pmax, EA, h, L0


def test_von_mises_truss_limit_load():
    # shallow closed form P_max = 2 EA h³ / (3√3 L0³) (analysis.md §4.6) vs the exact truss limit
    model, F, Pmax, EA, h, L0 = _von_mises(0.99)
    assert 2 * EA * h**3 / (3 * math.sqrt(3) * L0**3) == pytest.approx(Pmax, rel=5e-3)
    below = relax(model, loads=F)
    assert below.converged
    assert below.nodes[1, 2] > 0  # still above the supports: the pre-limit branch
    model, F, *_ = _von_mises(1.01)
    above = relax(model, loads=F)
    assert above.converged
    assert above.nodes[1, 2] < -0.9 * h  # snapped through to the inverted branch


def test_bad_input_typed_errors():
    model = StructuralModel.from_members([_straight(4)], TUBE, MAT, supports=None)
    with pytest.raises(InputError, match="no support"):
        relax(model, loads=np.ones((5, 3)))
    with pytest.raises(InputError):
        relax(model, steps=0)
    with pytest.raises(InputError):
        StructuralModel.from_members([np.zeros((2, 3))], TUBE, MAT)
    with pytest.raises(InputError):
        StructuralModel.from_members([_straight(4)], TUBE, MAT, supports=[[5.0, 5.0, 5.0]])


def test_self_weight_total_and_round_trip():
    model = StructuralModel.from_members([_straight(10)], TUBE, MAT, supports="ends")
    f = self_weight_forces(model)
    assert -f[:, 2].sum() == pytest.approx(TUBE.A * MAT.density * 9.80665 * L, rel=1e-12)
    r = relax(model, self_weight=True)
    assert r.converged
    # equilibrium: the reactions carry the weight up to the out-of-balance left on the free nodes
    assert abs(r.reactions[:, 2].sum() + f[:, 2].sum()) <= 11 * r.residual
    back = ErectedShape.from_dict(r.to_dict())
    np.testing.assert_array_equal(back.nodes, r.nodes)
    np.testing.assert_array_equal(back.moment, r.moment)
    assert back.converged == r.converged


def test_erection_from_flat_is_path_independent():
    # a flat 5 x 5 net (1 m pitch) whose border anchors are pulled 10 % towards the centre in 4 steps
    # buckles upwards into a dome; started instead from a pre-bent guess it reaches the same equilibrium
    n = 5
    s = np.linspace(-2, 2, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 0 * X], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    model = StructuralModel.from_members(lines, Tube(0.0417, 0.0035), MAT, supports=border,
                                         support_targets=border * [0.9, 0.9, 0.0])
    bump = np.c_[model.nodes[:, :2], 0.05 * np.cos(model.nodes[:, 0] * np.pi / 4) * np.cos(model.nodes[:, 1] * np.pi / 4)]
    a = relax(model, start=bump, steps=4)
    guess = np.c_[0.9 * model.nodes[:, :2], 0.6 * np.cos(model.nodes[:, 0] * np.pi / 4.4) * np.cos(model.nodes[:, 1] * np.pi / 4.4)]
    b = relax(model, start=guess)
    assert a.converged and b.converged
    centre = int(np.argmin(np.linalg.norm(model.nodes, axis=1)))
    assert a.nodes[centre, 2] > 0.3  # buckled up into a dome
    np.testing.assert_allclose(a.nodes, b.nodes, atol=1e-6)


def test_progress_and_failure_reporting():
    from gscad.errors import ConvergenceError
    from gscad.materials import Rectangle

    n = 20
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports="ends",
                                         support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
    s = np.linspace(0.0, 1.0, n + 1)
    start = np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)]
    seen = []
    r = relax(model, start=start, newton=False, rtol=1e-9, progress=lambda it, res: seen.append((it, res)))
    assert seen and all(it % 1000 == 0 for it, _ in seen) and r.converged
    short = relax(model, start=start, newton=False, max_iterations=10)
    assert not short.converged and short.residual > short.tolerance and "above the tolerance" in short.message
    with pytest.raises(ConvergenceError):
        relax(model, start=start, newton=False, max_iterations=10, raise_on_failure=True)
    lath = StructuralModel.from_members([_straight(4)], Rectangle(0.05, 0.01), MAT, supports="ends")
    # the 3-DOF rods forced on a lath warn (the default, torsion=None, takes the 4-DOF rods for it)
    with pytest.warns(UserWarning, match="isotropic"):
        relax(lath, torsion=False)
