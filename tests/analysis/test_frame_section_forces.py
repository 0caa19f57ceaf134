"""Section forces of the linear frame (FrameResult.section_forces) and the stress from them: closed forms.

Convention (gscad.analysis.section_frame): (N, V2, V3, T, M2, M3) at the start and end node of every
element, in its section frame (x along the element, z the section's n axis, y = z × x), the action of the
part beyond the section on the part before it. A lone straight polyline has z = +Z projected ⟂ the bar.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from analysis_helpers import spherical_cap

from gscad.analysis import frame as fr
from gscad.analysis.checks import section_stress
from gscad.analysis.model import StructuralModel
from gscad.analysis.section_frame import section_axes
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube

TUBE = Tube(0.0417, 0.0035)
LATH = Rectangle(0.05, 0.02)  # 50 mm wide in the surface, 20 mm deep along its normal
MAT = Material.gfrp()
N_, V2, V3, T_, M2, M3 = range(6)


def cantilever(section=TUBE, n=8, L=2.0):
    """A bar along +x clamped at x = 0, n elements."""
    pts = np.c_[np.linspace(0, L, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    return StructuralModel.from_members([pts], section, MAT, supports=pts[:1], support_kind="clamped"), L


def test_cantilever_tip_load_at_an_angle():
    # tip load P (0, cos a, sin a): V2 = P cos a, V3 = P sin a all along; at a section s from the root the
    # load's moment about it is (L - s) x × P = (L - s) P (-sin a y + cos a z)
    model, L = cantilever()
    P, a = 1200.0, math.radians(35.0)
    F = np.zeros((model.n_nodes, 3))
    F[-1] = P * np.array([0.0, math.cos(a), math.sin(a)])
    sf = fr.linear(fr.build_frame(model), F).section_forces
    assert sf.shape == (model.n_elements, 2, 6)
    scale = P * L
    np.testing.assert_allclose(sf[..., V2], P * math.cos(a), rtol=1e-9)
    np.testing.assert_allclose(sf[..., V3], P * math.sin(a), rtol=1e-9)
    np.testing.assert_allclose(sf[..., [N_, T_]], 0.0, atol=1e-9 * scale)
    s = np.linalg.norm(model.nodes[model.elements] - model.nodes[0], axis=-1)  # (e, 2) distance from the root
    np.testing.assert_allclose(sf[..., M2], -(L - s) * P * math.sin(a), atol=1e-9 * scale)
    np.testing.assert_allclose(sf[..., M3], (L - s) * P * math.cos(a), atol=1e-9 * scale)
    root = sf[0, 0]
    assert root[M2] == pytest.approx(-P * L * math.sin(a), rel=1e-9)
    assert root[M3] == pytest.approx(P * L * math.cos(a), rel=1e-9)


def test_cantilever_axial_load_and_tip_couple():
    # a tip pull P along the bar: N = P; a couple C about the bar's axis is carried as T = C
    model, L = cantilever()
    P, C = 800.0, 35.0
    F = np.zeros((model.n_nodes, 3))
    F[-1, 0] = P
    pulled = fr.linear(fr.build_frame(model), F).section_forces
    np.testing.assert_allclose(pulled[..., N_], P, rtol=1e-9)
    # the couple: the frame's loads are nodal forces, so the tip couple is the pair (0, ±C/d, 0) on the ends
    # of a stiff lever across the tip (a second member along z, clamped to the bar: rigid crossing)
    d = 0.2
    tip = model.nodes[-1]
    lever = np.array([tip + [0, 0, -d / 2], tip, tip + [0, 0, d / 2]])
    bar = model.nodes.copy()
    two = StructuralModel.from_members([bar, lever], TUBE, MAT, supports=bar[:1], support_kind="clamped")
    F = np.zeros((two.n_nodes, 3))
    top = int(np.argmin(np.linalg.norm(two.nodes - lever[2], axis=1)))
    bottom = int(np.argmin(np.linalg.norm(two.nodes - lever[0], axis=1)))
    F[top, 1], F[bottom, 1] = -C / d, C / d  # the couple (d z) × (-C/d y) = +C x
    sf = fr.linear(fr.build_frame(two, crossings="rigid"), F).section_forces
    on_bar = two.element_member == 0
    np.testing.assert_allclose(sf[on_bar][..., T_], C, rtol=1e-9)
    np.testing.assert_allclose(sf[on_bar][..., [N_, V2, V3, M2, M3]], 0.0, atol=1e-9 * C)


@pytest.mark.parametrize("axis", ["normal", "in-plane"])
def test_lath_bending_about_each_axis_uses_its_modulus(axis):
    # a lath lying flat (n = +Z): a tip load along Z bends it about y (M2, W2 = width depth² / 6, stiffness
    # I_n), a load along Y about z (M3, W3 = depth width² / 6, stiffness I_g)
    model, L = cantilever(LATH)
    P = 50.0
    F = np.zeros((model.n_nodes, 3))
    k = 2 if axis == "normal" else 1
    F[-1, k] = P
    res = fr.linear(fr.build_frame(model), F)
    b, h = LATH.width, LATH.depth
    W, inertia = (b * h**2 / 6, b * h**3 / 12) if axis == "normal" else (h * b**2 / 6, h * b**3 / 12)
    assert res.displacement[-1, k] == pytest.approx(P * L**3 / (3 * MAT.E * inertia), rel=1e-9)
    sigma = section_stress(model, res.section_forces)
    shear = 1.5 * P / (b * h)  # at the neutral axis, added in von Mises (conservative)
    assert sigma[0, 0] == pytest.approx(math.sqrt((P * L / W) ** 2 + 3 * shear**2), rel=1e-9)
    # the bending stress alone: the same stress without the shear force (an end couple's share)
    no_shear = res.section_forces.copy()
    no_shear[..., [V2, V3]] = 0.0
    assert section_stress(model, no_shear)[0, 0] == pytest.approx(P * L / W, rel=1e-9)


def test_lath_on_edge_takes_the_given_directors():
    # the same lath with its n axis along +Y (on edge): a load along Y now bends it about its strong axis
    model, L = cantilever(LATH)
    P = 50.0
    F = np.zeros((model.n_nodes, 3))
    F[-1, 1] = P
    on_edge = np.tile([0.0, 1.0, 0.0], (model.n_elements, 1))
    res = fr.linear(fr.build_frame(model, directors=on_edge), F)
    assert res.displacement[-1, 1] == pytest.approx(P * L**3 / (3 * MAT.E * LATH.I_n), rel=1e-9)
    # z = +Y: the load is V3 = P; y = z × x = -Z
    np.testing.assert_allclose(res.section_forces[..., V3], P, rtol=1e-9)
    assert res.section_forces[0, 0, M2] == pytest.approx(-P * L, rel=1e-9)
    with pytest.raises(InputError, match="directors"):
        fr.build_frame(model, directors=on_edge[:-1])


def test_simply_supported_beam_under_uniform_load():
    # q on a simply supported span as nodal loads q L / n: the moments at the nodes are the parabola
    # M = q s (L - s) / 2 (statically determinate); at mid-span q L² / 8 (sagging: M2 = -q L² / 8)
    n, L, q = 10, 4.0, 300.0
    pts = np.c_[np.linspace(0, L, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    model = StructuralModel.from_members([pts], TUBE, MAT, supports="ends")
    model.support_kinds = ["xyzxx", "xyz"]
    F = np.zeros((model.n_nodes, 3))
    F[1:-1, 2] = -q * L / n
    sf = fr.linear(fr.build_frame(model), F).section_forces
    mid = n // 2
    assert sf[mid - 1, 1, M2] == pytest.approx(-q * L**2 / 8, rel=1e-9)
    assert sf[mid, 0, M2] == pytest.approx(-q * L**2 / 8, rel=1e-9)
    s = model.nodes[model.elements, 0]
    np.testing.assert_allclose(sf[..., M2], -q * s * (L - s) / 2, atol=1e-9 * q * L**2)
    # the shear: V3 = the force beyond the section, the far reaction (half of the n - 1 loads P = q L / n,
    # upwards) and the loads P on the n - 1 - k nodes beyond element k
    P = q * L / n
    np.testing.assert_allclose(sf[:, 0, V3], (n - 1) * P / 2 - P * (n - 1 - np.arange(n)), atol=1e-9 * q * L)


def dome(section=TUBE, n=7, span=6.0, rise=1.2, eccentricity=0.0):
    return spherical_cap(section, MAT, n, span, rise, families=[0] * n + [1] * n, eccentricity=eccentricity)[0]


@pytest.mark.parametrize("eccentricity", [0.0, 0.03])
def test_an_unloaded_element_carries_the_same_forces_at_both_ends(eccentricity):
    # nodal loads only: N, V2, V3, T the same at both ends, and M' + x × F = 0 across each element:
    # M2(end) - M2(start) = L V3, M3(end) - M3(start) = -L V2
    model = dome(LATH, eccentricity=eccentricity)
    rng = np.random.default_rng(3)
    F = rng.normal(0.0, 100.0, (model.n_nodes, 3))
    frame = fr.build_frame(model, crossings="rigid" if eccentricity == 0 else "pinned")
    sf = fr.linear(frame, F).section_forces
    scale = np.abs(sf).max()
    np.testing.assert_allclose(sf[:, 0, :4], sf[:, 1, :4], atol=1e-9 * scale)
    mine = frame.model_element >= 0
    L = frame._geometry()[0][mine][np.argsort(frame.model_element[mine])]
    np.testing.assert_allclose(sf[:, 1, M2] - sf[:, 0, M2], L * sf[:, 0, V3], atol=1e-9 * scale)
    np.testing.assert_allclose(sf[:, 1, M3] - sf[:, 0, M3], -L * sf[:, 0, V2], atol=1e-9 * scale)


def test_the_frame_axes_are_the_section_frame():
    # on a dome the net's normal leaves the vertical: the frame's local axes are section_axes, not global Z
    model = dome(LATH)
    R = fr.build_frame(model)._geometry()[1]
    axes = section_axes(model, model.nodes)
    np.testing.assert_allclose(R, axes, atol=1e-12)
    tilt = np.degrees(np.arccos(np.clip(np.abs(axes[:, 2, 2]), 0, 1)))
    assert tilt.max() > 15  # the test means something: some n axes are far from +Z


def test_tube_results_do_not_depend_on_the_section_axes():
    # a round section has no preferred axis: any directors give the same displacements and |M|
    model = dome(TUBE)
    rng = np.random.default_rng(5)
    F = rng.normal(0.0, 100.0, (model.n_nodes, 3))
    a = fr.linear(fr.build_frame(model), F)
    b = fr.linear(fr.build_frame(model, directors=rng.normal(size=(model.n_elements, 3))), F)
    np.testing.assert_allclose(b.displacement, a.displacement, rtol=0, atol=1e-10 * np.abs(a.displacement).max())
    np.testing.assert_allclose(b.moment, a.moment, rtol=0, atol=1e-9 * a.moment.max())
    np.testing.assert_allclose(b.section_forces[..., [N_, T_]], a.section_forces[..., [N_, T_]], rtol=0,
                               atol=1e-9 * np.abs(a.section_forces).max())
    assert fr.buckling(fr.build_frame(model), -np.abs(F), k=1).critical == pytest.approx(
        fr.buckling(fr.build_frame(model, directors=rng.normal(size=(model.n_elements, 3))), -np.abs(F),
                    k=1).critical, rel=1e-8)


def test_tube_stress_of_the_section_forces():
    # tube: σ = |N|/A + sqrt(M2² + M3²) r/I, τ = |T| r/J + 2 sqrt(V2² + V3²)/A, von Mises
    model, _ = cantilever(TUBE, n=1)
    f = np.array([[[300.0, 40.0, -30.0, 12.0, 80.0, -60.0]] * 2])
    r = TUBE.diameter / 2
    sigma = 300.0 / TUBE.A + 100.0 * r / TUBE.I
    tau = 12.0 * r / TUBE.J + 2 * 50.0 / TUBE.A
    np.testing.assert_allclose(section_stress(model, f), math.sqrt(sigma**2 + 3 * tau**2), rtol=1e-12)
    with pytest.raises(InputError, match="forces"):
        section_stress(model, f[:, 0])


@pytest.mark.parametrize("section", [TUBE, LATH], ids=["tube (3-DOF rods)", "lath (twisting rods)"])
def test_erection_and_frame_give_the_same_section_forces_under_a_small_load(section):
    # the erection's section forces (ErectedShape.section_forces) and the frame's share the convention and
    # the axes (the check adds them component by component): a straight cantilever erected under a small
    # tip load at an angle (geometrically linear, P L² / EI = 1e-4) gives the frame's forces, every
    # component at both ends (the lath's directors, from the twisting rods, give the frame's axes)
    from gscad.analysis.relax import relax

    model, L = cantilever(section, n=24)
    P = 1e-4 * MAT.E * section.I / L**2
    F = np.zeros((model.n_nodes, 3))
    F[-1] = P * np.array([0.3, 0.6, 0.8])
    er = relax(model, loads=F)
    assert er.converged and er.torsion == (section is LATH)
    lin = fr.linear(fr.build_frame(model, er.nodes, directors=er.directors if er.torsion else None), F)
    scale = np.abs(lin.section_forces).max()
    # |M| at the root (the frame stands on the erected, slightly deflected nodes)
    assert np.hypot(*lin.section_forces[0, 0, 4:]) == pytest.approx(P * L, rel=1e-3)
    np.testing.assert_allclose(er.section_forces, lin.section_forces, rtol=0, atol=1e-3 * scale)
