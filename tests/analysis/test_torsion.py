"""4-DOF rods with twist (gscad.analysis._twist via relax(torsion=...)) against closed forms and a
published benchmark (research/analysis.md §1.7b, §4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from analysis_helpers import UnitSquare, bend45
import scipy.linalg as sla

from gscad.analysis._twist import TwistSystem, needs_torsion, torsion_modulus
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape, relax
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube

TUBE = Tube(0.010, 0.001)
MAT = Material.gfrp()
EI = MAT.E * TUBE.I
GJ = MAT.G * TUBE.J
L = 2.0


def _straight(n, length=L):
    x = np.linspace(0.0, length, n + 1)
    return np.c_[x, 0 * x, 0 * x]


@pytest.mark.parametrize("section,code", [(TUBE, "clamped"), (Rectangle(0.03, 0.006), "clamped"),
                                          (TUBE, "xyzxx")])
def test_pure_twist_uniform_torque(section, code):
    # Saint-Venant torsion of a straight bar held in twist at both ends, one end frame turned by phi:
    # uniform torque T = GJ phi / L, no bending, no displacement; the stress is the von Mises
    # sqrt(3) tau with tau = T / W_t (tube: T r / J at the outer fibre). "xyzxx" on a bar along x holds
    # the twist but not the bending rotations (gscad.analysis._twist.end_restraints).
    n, phi = 10, 0.3
    model = StructuralModel.from_members([_straight(n)], section, MAT, supports="ends", support_kind=code)
    r = relax(model, support_rotations=[0.0, phi])  # auto: a support rotation turns torsion on
    assert r.converged and r.torsion
    gj = MAT.G * section.J
    # the far support's tangent points back along the bar (-x): phi about -x is -phi about the member
    np.testing.assert_allclose(r.torque, -gj * phi / L, rtol=1e-6)
    assert np.abs(r.moment).max() < 1e-9 * gj * phi / L
    np.testing.assert_allclose(r.nodes, model.nodes, atol=1e-12)
    np.testing.assert_allclose(r.stress, math.sqrt(3) * gj * phi / L / torsion_modulus(section), rtol=1e-6)
    if section is TUBE:
        assert torsion_modulus(TUBE) == pytest.approx(TUBE.J / (TUBE.diameter / 2), rel=1e-15)
    # a support that frees the rotation about the bar axis leaves the twist free: no torque
    free = StructuralModel.from_members([_straight(n)], section, MAT, supports="ends", support_kind="xyzyyzz")
    r2 = relax(free, support_rotations=[0.0, phi], torsion=True)
    assert r2.converged and np.abs(r2.torque).max() < 1e-9 * gj * phi / L


def test_square_torsion_modulus_roark():
    # Roark Table 10.1 case 4: a square of side a has tau_max = T / (0.208 a³), J = 0.1406 a⁴
    sq = Rectangle(0.02, 0.02)
    assert torsion_modulus(sq) == pytest.approx(0.208 * 0.02**3, rel=2e-3)
    assert sq.J == pytest.approx(0.1406 * 0.02**4, rel=2e-3)


def test_lateral_torsional_buckling_of_cantilever_strip():
    # Prandtl 1899 / Timoshenko & Gere §6.2: a cantilever strip, tip load at the centroid,
    # P_cr = 4.0126 sqrt(EI_z GJ) / L² (EI_z the weak axis). Depth/width = 20: the pre-buckling
    # in-plane deflection raises it by 1/sqrt((1 - EI_z/EI_y)(1 - GJ/EI_y)) - 1 = 0.2 % (Trahair), well
    # inside the ±3 % bracket. The in-plane equilibrium is stable (free-DOF Hessian positive definite)
    # below P_cr and unstable above (relax with no push along the unstable mode stops there and says so);
    # relax pushes it along that mode. ErectedShape.min_eigenvalue is the
    # smallest eigenvalue of M^-1/2 K M^-1/2 (lumped masses), here recomputed densely from the same Hessian.
    sec = Rectangle(0.005, 0.1)  # the lath's depth (n axis) follows +z for a lone polyline
    n = 20
    model = StructuralModel.from_members([_straight(n)], sec, MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    P_cr = 4.0126 * math.sqrt(MAT.E * sec.I_g * MAT.G * sec.J) / L**2
    from gscad.analysis._twist_relax import _twist_inertia
    from gscad.analysis.relax import _node_masses

    lowest = []
    for factor in (0.97, 1.03):
        F = np.zeros((n + 1, 3))
        F[-1, 2] = -factor * P_cr
        r = relax(model, loads=F, pushes=0)
        assert r.converged and r.torsion and np.abs(r.nodes[:, 1]).max() < 1e-9  # in plane
        sysm = TwistSystem.build(model, model.nodes)
        K = sysm.hessian(sysm.state_from(r.nodes, r.directors)).toarray()
        free = np.r_[~sysm.fixed.ravel(), np.ones(sysm.e, dtype=bool)]
        lowest.append(sla.eigvalsh(K[np.ix_(free, free)])[0])
        mass = np.r_[np.repeat(_node_masses(model, sysm.ep, sysm.eq, sysm.elem, sysm.l0), 3),
                     _twist_inertia(model, sysm)][free]
        s = 1 / np.sqrt(mass)
        dense = sla.eigvalsh(s[:, None] * K[np.ix_(free, free)] * s[None, :])[0]
        assert r.min_eigenvalue == pytest.approx(dense, rel=1e-6)
        assert r.stable is (factor < 1)
    assert lowest[0] > 0 > lowest[1]
    # pushed off the in-plane state, it is never reported as a stable in-plane equilibrium: either the
    # buckled, stable shape (out of plane) or a failure that says so (1.03 P_cr: the buckled state is
    # nearly neutral, hard to converge on)
    pushed = relax(model, loads=F)
    assert pushed.success == (pushed.converged and pushed.stable is True)
    assert not pushed.success or np.abs(pushed.nodes[:, 1]).max() > 1e-3
    assert pushed.success or "unstable" in pushed.message or "neutral" in pushed.message


def test_45_degree_bend_benchmark():
    # Bathe & Bolourchi 1979 (IJNME 14:961), Simo & Vu-Quoc 1986 (CMAME 58:79), Cardona & Géradin 1988:
    # a 45° arc of radius 100 (here from (0, 0, 0) tangent to +x, centre (0, 100, 0)), unit square
    # section A = 1, I = 1/12, J = 1/6, E = 1e7, G = E/2, clamped at the start, a dead tip load 600
    # out of its plane. Simo & Vu-Quoc (8 elements): tip (47.23, 15.79, 53.37); Bathe & Bolourchi:
    # displacement (-23.5, -13.4, 53.4) = tip (47.2, 15.9, 53.4); a converged spectral element (kynema
    # docs) gives (47.06, 15.57, 53.58). 1 % on each component.
    model, F = bend45()
    r = relax(model, loads=F, rest_shape="start")
    assert r.converged and r.torsion
    np.testing.assert_allclose(r.nodes[-1], [47.23, 15.79, 53.37], rtol=1e-2)
    # unloaded, the pre-curved arc is its own stress-free equilibrium
    r0 = relax(model, rest_shape="start", newton=False)
    np.testing.assert_allclose(r0.nodes, model.nodes, atol=1e-9)


def _net(n=3, pitch=1.0):
    s = (np.arange(n) - (n - 1) / 2) * pitch
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 0 * X], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    return lines, border


def test_isotropic_pinned_matches_3dof_and_carries_no_torque():
    # Kirchhoff: for an isotropic rod the torque is constant along it (d(M·t)/ds = 0) and zero at a
    # pinned or free end, or at a ball-joint crossing: torsion=True must give the 3-DOF equilibrium.
    tight = dict(rtol=1e-9, atol=1e-9)
    # a pinned elastica (d/L = 0.7; planar: out of plane it could turn freely about its chord) ...
    n = 20
    ela = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports="ends",
                                       support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
    s = np.linspace(0.0, 1.0, n + 1)
    start = np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)]
    cases = [(ela, dict(start=start))]
    # ... a cantilever bent out of its plane by a tip load (clamped, but the free end carries no torque) ...
    cant = StructuralModel.from_members([_straight(10)], TUBE, MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    F = np.zeros((11, 3))
    F[-1] = [0.0, 0.3 * EI / L**2, -EI / L**2]
    cases.append((cant, dict(loads=F)))
    # ... and a pinned 4 x 4 net pushed into a dome under self-weight (crossings = ball joints)
    lines, border = _net(4)
    grid = StructuralModel.from_members(lines, Tube(0.0417, 0.0035), MAT, supports=border,
                                        support_targets=border * [0.9, 0.9, 0.0])
    X, Y = grid.nodes[:, 0], grid.nodes[:, 1]
    bump = np.c_[X, Y, 0.3 * np.cos(X * np.pi / 3.4) * np.cos(Y * np.pi / 3.4)]
    cases.append((grid, dict(start=bump, self_weight=True)))
    for model, kw in cases:
        a = relax(model, torsion=False, **kw, **tight)
        b = relax(model, torsion=True, **kw, **tight)
        assert a.converged and b.converged and b.torsion and not a.torsion
        np.testing.assert_allclose(b.nodes, a.nodes, atol=1e-8)
        np.testing.assert_allclose(b.moment, a.moment, rtol=1e-6, atol=1e-9 * a.moment.max())
        assert np.abs(b.torque).max() < 1e-8 * max(a.moment.max(), 1e-300)
    # auto: pinned tubes and a tube clamped at one end take the exact 3-DOF path; a tube clamped at both
    # ends can carry a torque (e.g. bent out of plane), so it takes the 4-DOF rods
    assert not needs_torsion(grid) and not needs_torsion(cant) and not relax(grid, start=bump).torsion
    both = StructuralModel.from_members([_straight(6)], TUBE, MAT, supports="ends", support_kind="clamped",
                                        support_targets=[[0, 0, 0], [0.9 * L, 0.1 * L, 0.1 * L]])
    assert "both ends" in needs_torsion(both) and relax(both).torsion


def test_gradient_is_exact_and_hessian_symmetric():
    # the forces are the exact gradient of the energy (complex-step derivative of the energy, Martins et
    # al. 2003, at a random twisted state with anisotropic sections, natural curvature and a turned clamp)
    rng = np.random.default_rng(3)
    n = 7
    s = np.linspace(0, 1, n + 1)
    pts = np.c_[s, 0.3 * np.sin(3 * s), 0.2 * s**2]
    model = StructuralModel.from_members([pts], Rectangle(0.02, 0.005), MAT, supports="ends",
                                         support_kind="clamped")
    sysm = TwistSystem.build(model, model.nodes, rest_shape="start", support_rotations=np.array([0.2, -0.4]))
    sysm.set_step(1.0)
    st = sysm.initial_state(model.nodes)
    st.x = st.x + 0.02 * rng.standard_normal(st.x.shape)
    st.theta = 0.5 * rng.standard_normal(sysm.e)
    gx, gth, _, _ = sysm.gradient(st)
    g = np.r_[gx.ravel(), gth]
    num = np.zeros_like(g)
    h = 1e-30
    for c in range(len(g)):
        x = st.x.astype(complex)
        th = st.theta.astype(complex)
        if c < 3 * sysm.n:
            x[c // 3, c % 3] += 1j * h
        else:
            th[c - 3 * sysm.n] += 1j * h
        num[c] = _complex_energy(sysm, st, x, th).imag / h
    assert np.abs(g - num).max() <= 1e-7 * np.abs(num).max()
    # the complex-step Hessian: symmetric before symmetrisation, equal to central differences of g
    K = sysm.hessian(st, symmetrize=False).toarray()
    assert np.abs(K - K.T).max() <= 1e-8 * np.abs(K).max()
    eps = 1e-6
    for c in rng.choice(len(g), 8, replace=False):
        sp_, sm = st.copy(), st.copy()
        if c < 3 * sysm.n:
            sp_.x[c // 3, c % 3] += eps
            sm.x[c // 3, c % 3] -= eps
        else:
            sp_.theta[c - 3 * sysm.n] += eps
            sm.theta[c - 3 * sysm.n] -= eps
        col = (np.r_[sysm.gradient(sp_)[0].ravel(), sysm.gradient(sp_)[1]]
               - np.r_[sysm.gradient(sm)[0].ravel(), sysm.gradient(sm)[1]]) / (2 * eps)
        assert np.abs(col - K[:, c]).max() <= 1e-5 * np.abs(K).max()


def _complex_energy(sysm, st, x, th):
    from gscad.analysis._rod import axial_energy

    Fth = sysm._edge_frames(st, x, th)
    ev, _ = sysm._vertices(Fth, st, grad=False)
    return axial_energy(x[sysm.ep], x[sysm.eq], sysm.l0, sysm.EA).sum() + ev.sum()


def test_end_moment_bends_into_circle_and_end_torque():
    # pure bending (analysis.md §4.3): a cantilever with an end couple M L / EI = π/2 closes into a quarter
    # circle, tip (0.63662, 0.63662) L; an end torque T twists it with no displacement, T in every element.
    n = 20
    model = StructuralModel.from_members([_straight(n)], TUBE, MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    M = np.zeros((n + 1, 3))
    M[-1, 1] = -np.pi / 2 * EI / L  # about -y: the tip turns up towards +z
    r = relax(model, moments=M)
    assert r.converged and r.torsion
    np.testing.assert_allclose(r.nodes[-1] / L, [0.63662, 0.0, 0.63662], atol=2e-3)
    M = np.zeros((n + 1, 3))
    M[-1, 0] = 3.0
    r = relax(model, moments=M)
    np.testing.assert_allclose(r.torque, 3.0, rtol=1e-6)
    np.testing.assert_allclose(r.nodes, model.nodes, atol=1e-12)


def test_result_round_trip_and_old_dicts():
    model = StructuralModel.from_members([_straight(6)], TUBE, MAT, supports="ends", support_kind="clamped")
    r = relax(model, support_rotations=[0.1, 0.0])
    back = ErectedShape.from_dict(r.to_dict())
    np.testing.assert_array_equal(back.torque, r.torque)
    np.testing.assert_array_equal(back.directors, r.directors)
    old = r.to_dict()
    del old["torque"], old["directors"]  # saved before torsion existed
    legacy = ErectedShape.from_dict(old)
    assert legacy.torque.shape == (6,) and not legacy.torque.any() and not legacy.torsion


def test_bad_input_typed_errors():
    model = StructuralModel.from_members([_straight(4)], TUBE, MAT, supports="ends")
    with pytest.raises(InputError, match="moments"):
        relax(model, moments=np.zeros((4, 3)))
    bad = np.zeros((5, 3))
    bad[2, 1] = np.nan
    with pytest.raises(InputError, match="moments"):
        relax(model, moments=bad)
    with pytest.raises(InputError, match="torsion=True"):
        relax(model, moments=np.ones((5, 3)), torsion=False)
    with pytest.raises(InputError, match="rest_shape"):
        relax(model, rest_shape="curved")
    with pytest.raises(InputError, match="support_rotations"):
        relax(model, support_rotations=[0.1])

    @dataclass(frozen=True)
    class NoTorsion(UnitSquare):
        J: float = 0.0

    flat = StructuralModel.from_members([_straight(4)], NoTorsion(), MAT, supports="ends")
    with pytest.raises(InputError, match="torsion constant"):
        relax(flat, torsion=True)


def test_initial_directors_follow_the_net_normal():
    # a net on a sphere (radius 5): the section's n axis starts along the surface normal, from the
    # crossings (cross product of the two families' tangents) or from the panels; a lone polyline takes
    # the direction closest to +z. Chord-based normals on a 0.5 m net of a 5 m sphere are within a few
    # 0.1° of the exact normal (|d1·n| > 0.995), with one sign along each member.
    R, k = 5.0, 7
    s = np.linspace(-1.5, 1.5, k)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, np.sqrt(R**2 - X**2 - Y**2)], axis=-1)
    lines = [P[i] for i in range(k)] + [P[:, j] for j in range(k)]
    model = StructuralModel.from_members(lines, Rectangle(0.05, 0.01), MAT, supports="ends", subdivide=2)
    for panels in (None, "quads"):
        if panels:
            idx = {tuple(np.round(p, 9)): i for i, p in enumerate(model.nodes)}
            ids = np.array([[idx[tuple(np.round(p, 9))] for p in row] for row in P])
            quads = np.stack([ids[:-1, :-1], ids[1:, :-1], ids[1:, 1:], ids[:-1, 1:]], axis=-1)
            model.panels = quads.reshape(-1, 4)
        sysm = TwistSystem.build(model, model.nodes)
        mid = 0.5 * (model.nodes[sysm.ep] + model.nodes[sysm.eq])
        normal = mid / np.linalg.norm(mid, axis=1)[:, None]
        d1 = sysm.d1_start
        assert np.all(np.abs(np.sum(d1 * normal, axis=1)) > 0.995)
        em = model.element_member[sysm.elem]
        for m in range(len(model.members)):
            assert np.all(np.sum(d1[em == m][1:] * d1[em == m][:-1], axis=1) > 0)
    lone = TwistSystem.build(StructuralModel.from_members([np.array([[0, 0, 0], [1.0, 0, 1.0]])], TUBE, MAT),
                             np.array([[0, 0, 0], [1.0, 0, 1.0]]))
    np.testing.assert_allclose(lone.d1_start[0], [-1 / math.sqrt(2), 0, 1 / math.sqrt(2)], atol=1e-12)


def test_continue_from_an_equilibrium_with_its_directors():
    # a lath cantilever bent and twisted by an oblique tip load; restarting from its nodes and material
    # directors is already the equilibrium (no iteration, same torque), as checks.nonlinear_response does
    sec = Rectangle(0.005, 0.05)
    n = 10
    model = StructuralModel.from_members([_straight(n)], sec, MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    F = np.zeros((n + 1, 3))
    F[-1] = [0.0, 0.5, -5.0]
    a = relax(model, loads=F)
    assert a.converged and np.abs(a.torque).max() > 1e-3
    b = relax(model, loads=F, start=a.nodes, directors=a.directors)
    assert b.iterations == 0 and b.newton_iterations == 0
    np.testing.assert_allclose(b.nodes, a.nodes, atol=1e-12)
    np.testing.assert_allclose(b.torque, a.torque, rtol=1e-6, atol=1e-9)
    with pytest.raises(InputError, match="directors"):
        relax(model, loads=F, directors=np.zeros((3, 3)))


def test_bar_clamped_at_both_ends_out_of_plane_carries_uniform_torque():
    # Kirchhoff: an isotropic rod carries the same torque everywhere (d(M·t)/ds = 0 for EI_n = EI_g); a
    # bar clamped at both ends whose end tangents and chord are not coplanar is twisted, so it is not 0
    x = np.linspace(0, L, 13)
    model = StructuralModel.from_members([np.c_[x, 0 * x, 0 * x]], TUBE, MAT, supports="ends",
                                         support_kind="clamped",
                                         support_targets=[[0, 0, 0], [0.9 * L, 0.1 * L, 0.1 * L]])
    model.support_tangents[1] = [0.0, -1.0, 0.0]  # the bar arrives along +y, the chord rises along z
    r = relax(model, steps=2)
    assert r.converged and r.torsion
    T = r.torque
    assert abs(T.mean()) > 1e-3 * r.moment.max()
    np.testing.assert_allclose(T, T.mean(), rtol=1e-8)


@pytest.mark.parametrize("section", [TUBE, Rectangle(0.03, 0.006)])
def test_combined_bending_and_torsion_stress(section):
    # a cantilever with a small end couple M about y (bending the n axis, E·I_n) and an end torque T:
    # uniform M and T (linear range: rotations 1e-3 rad, second-order terms 1e-3 relative), so the stress
    # is sqrt(σ² + 3τ²) with σ = M v_n / I_n and τ = T / W_t (tube: T r / J)
    n = 10
    model = StructuralModel.from_members([_straight(n)], section, MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    M = 1e-3 * MAT.E * section.I_n / L
    T = 1e-3 * MAT.G * section.J / L
    C = np.zeros((n + 1, 3))
    C[-1] = [T, -M, 0.0]
    r = relax(model, moments=C, dr_rtol=0.5)  # linear range: hand over to Newton early
    assert r.converged
    np.testing.assert_allclose(r.torque, T, rtol=5e-3)
    sigma, tau = M * section.v_n / section.I_n, T / torsion_modulus(section)
    assert r.stress.max() == pytest.approx(math.hypot(sigma, math.sqrt(3) * tau), rel=5e-3)
