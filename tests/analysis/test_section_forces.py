"""Section forces of the erection (ErectedShape.section_forces, gscad.analysis.section_frame) against a
continuous Kirchhoff rod solved here with scipy, the statics of the 45° bend benchmark and of a cantilever,
and the relations along an element (issue 15, item 2)."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import bend45
from scipy.integrate import solve_ivp
from scipy.optimize import root

from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape, relax
from gscad.analysis.section_frame import section_axes
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube

MAT = Material.gfrp()
TUBE = Tube(0.010, 0.001)
LATH = Rectangle(0.03, 0.006)
L = 2.0


def _straight(n, length=L):
    x = np.linspace(0.0, length, n + 1)
    return np.c_[x, 0 * x, 0 * x]


def _global(r: ErectedShape, model: StructuralModel):
    """Force (e, 2, 3) and moments (e, 2, 3) of the section forces back in global axes."""
    A = section_axes(model, r.nodes, r.directors if r.torsion else None)
    return (np.einsum("eij,eki->ekj", A, r.section_forces[:, :, :3]),
            np.einsum("eij,eki->ekj", A, r.section_forces[:, :, 3:]))


def _skew(u):
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def _kirchhoff(section, end, tangent, length, F0, m0):
    """Continuous Kirchhoff rod (extensible, unshearable), straight at rest along x with its n axis on z,
    clamped at the origin in the frame I and at ``end`` with the arriving ``tangent`` in the frame that the
    minimal rotation x -> tangent takes I to (the model's default clamp frame). Shooting on the start force
    F (global, constant) and moment m(0): r' = (1 + N/EA) R e1, R' = R [u]x, m' = -r' x F, with R = (x, y, z)
    the section axes as columns and R^T m = (GJ u1, EI_n u2, EI_g u3). Returns F and the dense solution."""
    EA, GJ = MAT.E * section.A, MAT.G * section.J
    B = np.array([GJ, MAT.E * section.I_n, MAT.E * section.I_g])
    t1 = np.asarray(tangent, float) / np.linalg.norm(tangent)
    ex, ez = np.eye(3)[0], np.eye(3)[2]
    z1 = ez - (t1 @ ez) / (1 + ex @ t1) * (ex + t1)
    R1 = np.column_stack([t1, np.cross(z1, t1), z1])

    def rhs(s, y, F):
        R = y[3:12].reshape(3, 3)
        m = y[12:]
        u = R.T @ m / B
        dr = (1 + (R.T @ F)[0] / EA) * R[:, 0]
        return np.r_[dr, (R @ _skew(u)).ravel(), -np.cross(dr, F)]

    def shoot(p):
        sol = solve_ivp(rhs, (0, length), np.r_[np.zeros(3), np.eye(3).ravel(), p[3:]], args=(p[:3],),
                        method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
        return sol

    def residual(p):
        y = shoot(p).y[:, -1]
        D = R1.T @ y[3:12].reshape(3, 3)
        return np.r_[y[:3] - end, 0.5 * np.array([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
                     * np.abs(p[3:]).max()]

    out = root(residual, np.r_[F0, m0], method="hybr", options={"xtol": 1e-12})
    res = residual(out.x)  # at the integration's noise floor hybr may stop with "not making good progress"
    assert np.abs(res[:3]).max() < 1e-9 * length and np.abs(res[3:]).max() < 1e-9 * np.abs(out.x[3:]).max(), res
    return out.x[:3], shoot(out.x)


@pytest.fixture(scope="module")
def lath():
    """A lath clamped at both ends, the far end moved out of the plane and turned: it bends about both
    axes and twists (48 elements, 4-DOF rods)."""
    n = 48
    end, tangent = np.array([0.8 * L, 0.15 * L, 0.3 * L]), np.array([0.5, 0.4, -0.6])
    model = StructuralModel.from_members([_straight(n)], LATH, MAT, supports="ends", support_kind="clamped",
                                         support_targets=[[0, 0, 0], end])
    model.support_tangents[1] = -tangent / np.linalg.norm(tangent)  # away from the support, into the bar
    r = relax(model, steps=4, rtol=1e-10, atol=1e-9)
    assert r.converged and r.torsion and r.stable
    return model, r, end, tangent


def test_lath_clamped_out_of_plane_against_kirchhoff_rod(lath):
    # every component within 1 % of the largest force / moment of the continuous rod; the element's
    # moments at its end nodes, all resolved in the continuous rod's section axes at the element's middle
    model, r, end, tangent = lath
    n = model.n_elements
    Fg, Mg = _global(r, model)
    F, sol = _kirchhoff(LATH, end, tangent, L, Fg[0, 0], Mg[0, 0])
    s = np.linspace(0, L, n + 1)
    mid = sol.sol(0.5 * (s[:-1] + s[1:]))
    R = mid[3:12].T.reshape(n, 3, 3)
    ref = np.empty((n, 2, 6))
    ref[:, :, :3] = np.einsum("eji,j->ei", R, F)[:, None]
    ref[:, 0, 3:] = np.einsum("eji,je->ei", R, sol.sol(s[:-1])[12:])
    ref[:, 1, 3:] = np.einsum("eji,je->ei", R, sol.sol(s[1:])[12:])
    fmax, mmax = np.abs(ref[:, :, :3]).max(), np.abs(ref[:, :, 3:]).max()
    err_f = np.abs(r.section_forces[:, :, :3] - ref[:, :, :3]).max(axis=(0, 1)) / fmax
    err_m = np.abs(r.section_forces[:, :, 3:] - ref[:, :, 3:]).max(axis=(0, 1)) / mmax
    print("N V2 V3", err_f, "T M2 M3", err_m, "fmax", fmax, "mmax", mmax)
    assert err_f.max() < 0.01 and err_m.max() < 0.01
    # the case does exercise every component (each above 10 % of the largest of its kind)
    assert np.all(np.abs(ref[:, :, :3]).max(axis=(0, 1)) > 0.1 * fmax)
    assert np.all(np.abs(ref[:, :, 3:]).max(axis=(0, 1)) > 0.1 * mmax)
    # moment and torque are the same numbers
    np.testing.assert_allclose(r.moment, np.hypot(r.section_forces[:, :, 4], r.section_forces[:, :, 5]))
    np.testing.assert_allclose(r.torque, r.section_forces[:, :, 3].mean(axis=1))


def _statics(model, r, P):
    """Largest deviation of the force from the tip load P and of the moments from (x_tip - x) x P,
    relative to |P| and |P| x the largest arm."""
    Fg, Mg = _global(r, model)
    x = r.nodes
    arm = x[-1] - x[model.elements]  # (e, 2, 3)
    Mref = np.cross(arm, P)
    return (np.abs(Fg - P).max() / np.linalg.norm(P),
            np.abs(Mg - Mref).max() / (np.linalg.norm(P) * np.linalg.norm(arm, axis=2).max()))


def test_45_degree_bend_statics():
    # Bathe & Bolourchi 1979: the 45° arc of radius 100 clamped at its start, a dead tip load 600 out of its
    # plane (as in test_torsion). Every element carries the tip load and its moment about the element ends.
    model, F = bend45()
    r = relax(model, loads=F, rest_shape="start", rtol=1e-10, atol=1e-8)
    assert r.converged and r.torsion
    ef, em = _statics(model, r, F[-1])
    assert ef < 1e-9 and em < 1e-9
    # the tip load is out of the plane: shear and torsion at the root; free tip: no moment at its end
    sf = r.section_forces
    assert abs(sf[0, 0, 3]) > 0.1 * np.abs(sf[0, 0, 3:]).max()
    np.testing.assert_allclose(sf[-1, 1, 3:], 0.0, atol=1e-9 * np.abs(sf[:, :, 3:]).max())


@pytest.mark.parametrize("section,torsion", [(TUBE, False), (TUBE, True), (LATH, True)])
def test_cantilever_statics_both_rod_models(section, torsion):
    # a straight cantilever under an oblique tip load: F = P and M = (x_tip - x) x P in every element
    n = 20
    model = StructuralModel.from_members([_straight(n)], section, MAT, supports=[[0, 0, 0]],
                                         support_kind="clamped")
    P = np.zeros((n + 1, 3))
    P[-1] = [0.3, 2.0, -5.0] if section is TUBE else [3.0, 4.0, -10.0]
    r = relax(model, loads=P, torsion=torsion, rtol=1e-10, atol=1e-9)
    assert r.converged and r.torsion == torsion
    ef, em = _statics(model, r, P[-1])
    assert ef < 1e-8 and em < 1e-9
    # the reaction: the root element's force balances the support's
    np.testing.assert_allclose(_global(r, model)[0][0, 0], -r.reactions[0], rtol=1e-9)


def test_relations_along_elements(lath):
    # N, V2, V3, T equal at both ends of an element (no load between its nodes) and M' + x × F = 0 along
    # it: dM2/ds = V3, dM3/ds = -V2 over the element's length (exact: the discrete element is straight);
    # across a node the moment and force vectors are continuous (no couple there)
    model, r, _, _ = lath
    sf = r.section_forces
    fmax, mmax = np.abs(sf[:, :, :3]).max(), np.abs(sf[:, :, 3:]).max()
    np.testing.assert_allclose(sf[:, 0, :4], sf[:, 1, :4], rtol=0, atol=1e-12 * max(fmax, mmax))
    x = r.nodes
    le = np.linalg.norm(x[model.elements[:, 1]] - x[model.elements[:, 0]], axis=1)
    dM = (sf[:, 1, 4:] - sf[:, 0, 4:]) / le[:, None]
    np.testing.assert_allclose(dM[:, 0], sf[:, 0, 2], atol=1e-9 * fmax)
    np.testing.assert_allclose(dM[:, 1], -sf[:, 0, 1], atol=1e-9 * fmax)
    Fg, Mg = _global(r, model)
    np.testing.assert_allclose(Fg[1:, 0], Fg[:-1, 1], atol=1e-9 * fmax)
    np.testing.assert_allclose(Mg[1:, 0], Mg[:-1, 1], atol=1e-9 * mmax)


def test_round_trip_and_old_dicts(lath):
    _, r, _, _ = lath
    back = ErectedShape.from_dict(r.to_dict())
    np.testing.assert_array_equal(back.section_forces, r.section_forces)
    old = r.to_dict()
    del old["section_forces"]  # a result saved before section forces existed
    np.testing.assert_array_equal(ErectedShape.from_dict(old).section_forces, 0.0)


def test_section_axes_convention_and_errors():
    # x along the element, z the director projected ⟂ x, y = z × x; zero director rows take the net's normal
    model = StructuralModel.from_members([_straight(4)], TUBE, MAT, supports="ends")
    d = np.tile([0.3, 0.0, 1.0], (4, 1))
    d[2] = 0.0
    A = section_axes(model, model.nodes, d)
    np.testing.assert_allclose(A[:, 0], np.tile([1.0, 0, 0], (4, 1)))
    np.testing.assert_allclose(A[:, 2], np.tile([0.0, 0, 1.0], (4, 1)))
    np.testing.assert_allclose(A[:, 1], np.tile([0.0, 1.0, 0], (4, 1)))
    with pytest.raises(InputError, match="one position per model node"):
        section_axes(model, model.nodes[:-1])
    x = model.nodes.copy()
    x[1] = x[0]
    with pytest.raises(InputError, match="zero length"):
        section_axes(model, x)
