"""Stability of the erected equilibrium: the smallest eigenvalue of the tangent stiffness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gscad.analysis._rod import RodSystem
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import _node_masses, relax
from gscad.analysis.stability import tangent_stability
from gscad.errors import ConvergenceError
from gscad.materials import Material, Tube

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()
EI = MAT.E * TUBE.I
EA = MAT.E * TUBE.A
L = 2.0
P_CR = 4 * math.pi**2 * EI / L**2  # Euler, clamped-clamped


def _column(load_ratio: float, n: int = 24, crown: bool = True) -> StructuralModel:
    """Straight clamped-clamped column along x whose supports are brought together so that the straight
    state carries N = -load_ratio P_cr (end shortening d = N L / EA); ``crown``: the middle node is held
    in y (the column can only buckle in the x-z plane: no rotation of the buckled shape about its chord,
    a zero-energy motion of an isotropic rod)."""
    pts = np.c_[np.linspace(0, L, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    m = StructuralModel.from_members([pts], TUBE, MAT, supports="ends", support_kind="clamped")
    d = load_ratio * P_CR * L / EA
    targets = np.array([[d / 2, 0, 0], [L - d / 2, 0, 0]])
    if crown:
        mid = n // 2
        return StructuralModel(
            nodes=m.nodes, members=m.members, kinds=m.kinds, families=m.families, section=TUBE, material=MAT,
            supports=np.r_[m.supports, mid], support_kinds=m.support_kinds + ["y"],
            support_targets=np.vstack([targets, m.nodes[mid]]),
            support_tangents=np.vstack([m.support_tangents, np.full(3, np.nan)]), rest_lengths=m.rest_lengths,
            reference=m.reference, crossings=m.crossings)
    m.support_targets = targets
    return m


def _dense_min_eigenvalue(model: StructuralModel, x: np.ndarray) -> float:
    """Smallest eigenvalue of M^-½ K M^-½ by numpy's dense eigvalsh of the same 3-DOF Hessian."""
    sysm = RodSystem.build(model)
    free = ~sysm.fixed.ravel()
    K = sysm.hessian(x).toarray()[np.ix_(free, free)]
    m = np.repeat(_node_masses(model, sysm.ep, sysm.eq, sysm.elem, sysm.l0), 3)[free]
    s = 1 / np.sqrt(m)
    return float(np.linalg.eigvalsh(s[:, None] * K * s[None, :])[0])


def test_straight_column_is_stable_below_euler_and_matches_the_dense_eigenvalue():
    m = _column(0.5)
    r = relax(m, torsion=False)
    # below P_cr the straight state is the only equilibrium: it stays straight, with N = -0.5 P_cr
    assert np.abs(r.nodes[:, 1:]).max() < 1e-9
    assert r.axial_force[0] == pytest.approx(-0.5 * P_CR, rel=1e-6)
    assert r.stable is True and r.success
    assert r.min_eigenvalue == pytest.approx(_dense_min_eigenvalue(m, r.nodes), rel=1e-8)
    assert r.frequency == pytest.approx(math.sqrt(r.min_eigenvalue) / (2 * math.pi))


def test_tangent_stability_finds_the_most_negative_eigenvalue():
    # indefinite diagonal + coupling: the smallest eigenvalue by eigsh + inertia vs numpy's dense one
    rng = np.random.default_rng(3)
    B = rng.standard_normal((60, 60)) * 0.01
    K = np.diag(np.r_[-5.0, -0.3, np.linspace(1, 100, 58)]) + B + B.T
    mass = rng.uniform(0.5, 2.0, 60)
    s = 1 / np.sqrt(mass)
    exact = np.linalg.eigvalsh(s[:, None] * K * s[None, :])[0]
    import scipy.sparse as sp

    st = tangent_stability(sp.csr_matrix(K), mass)
    assert st.min_eigenvalue == pytest.approx(exact, rel=1e-9) and not st.stable


@pytest.mark.parametrize("torsion", [False, None])
def test_straight_column_beyond_euler_is_never_reported_stable(torsion):
    m = _column(2.0)
    # the straight state is an equilibrium (it is where the relaxation from the straight start stops)...
    flat = relax(m, torsion=torsion, stability=False)
    assert flat.converged and np.abs(flat.nodes[:, 1:]).max() < 1e-9
    assert flat.axial_force[0] == pytest.approx(-2.0 * P_CR, rel=1e-6)
    # ... but unstable beyond P_cr: relax leaves it along the unstable mode for the buckled elastica
    r = relax(m, torsion=torsion)
    assert r.converged and r.stable is True, r.message
    # first-order post-buckling of the clamped column, w = a/2 (1 - cos 2πx/L): the shortening beyond
    # P_cr L/EA is a² π² / 4L, so a = (2/π) sqrt(L (d - P_cr L / EA)) = 4 r_g for d = 2 P_cr L / EA
    a = 4 * math.sqrt(TUBE.I / TUBE.A)
    assert np.abs(r.nodes[:, 2]).max() == pytest.approx(a, rel=0.02)
    assert np.abs(r.nodes[:, 1]).max() < 1e-9
    assert r.min_eigenvalue > 0
    # with no push allowed, the straight state is reported as what it is
    stuck = relax(m, torsion=torsion, pushes=0)
    assert stuck.converged and stuck.stable is False and not stuck.success
    assert stuck.min_eigenvalue < -stuck.eigenvalue_tolerance and "unstable equilibrium" in stuck.message
    with pytest.raises(ConvergenceError, match="unstable equilibrium"):
        relax(m, torsion=torsion, pushes=0, raise_on_failure=True)


def test_rotation_of_a_clamped_elastica_about_its_chord_is_neutral():
    # without the crown support the buckled isotropic column can turn about its chord at no energy cost
    r = relax(_column(2.0, crown=False), torsion=False)
    assert r.converged and r.stable is False and "neutral equilibrium" in r.message
    assert abs(r.min_eigenvalue) <= r.eigenvalue_tolerance


def test_twisting_rods_of_an_isotropic_pinned_net_have_the_3dof_spectrum_bottom():
    # isotropic bars with ball-joint crossings: minimised over the twist angles (each member's free spin
    # held), the 4-DOF energy is the 3-DOF one (the twists cancel the reference twist), so the Schur
    # complement of the twist block of the 4-DOF Hessian is the 3-DOF Hessian; the smallest eigenvalue
    # of the whole is at most that of the Schur complement (Rayleigh quotient of (u, -C⁻¹Bᵀu)) and only
    # just below it, the twist modes being far stiffer
    s = np.arange(4) - 1.5
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 0 * X], axis=-1)
    lines = [P[i] for i in range(4)] + [P[:, j] for j in range(4)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    net = StructuralModel.from_members(lines, TUBE, MAT, supports=border, support_targets=border * [0.9, 0.9, 0.0])
    bump = np.c_[net.nodes[:, :2], 0.3 * np.cos(net.nodes[:, 0] * np.pi / 3.4) * np.cos(net.nodes[:, 1] * np.pi / 3.4)]
    a = relax(net, torsion=False, start=bump, self_weight=True, rtol=1e-10, atol=1e-10)
    b = relax(net, torsion=True, start=bump, self_weight=True, rtol=1e-10, atol=1e-10)
    assert a.stable and b.stable and b.torsion
    assert a.min_eigenvalue == pytest.approx(_dense_min_eigenvalue(net, a.nodes), rel=1e-8)
    assert a.min_eigenvalue * (1 - 1e-4) < b.min_eigenvalue <= a.min_eigenvalue * (1 + 1e-9)
