"""Supports as built (gscad.analysis.model.Support): clamp tangent, section orientation, imposed
rotations and springs, honoured by both rod models, against Euler-Bernoulli closed forms (small
deflections; the discrete rods converge as O(h) to O(h²), the tolerances say which)."""

from __future__ import annotations

import numpy as np
import pytest

from gscad.analysis._rod import RodSystem
from gscad.analysis._twist import TwistSystem
from gscad.analysis.model import StructuralModel, Support
from gscad.analysis.relax import relax
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube

TUBE = Tube(0.04, 0.003)
MAT = Material.gfrp()
EI = MAT.E * TUBE.I
GJ = MAT.G * TUBE.J
L = 2.0
N = 40  # elements


def _bar(n=N, length=L):
    x = np.linspace(0.0, length, n + 1)
    return np.c_[x, 0 * x, 0 * x]


@pytest.mark.parametrize("torsion", [False, True])
def test_cantilever_clamped_at_a_given_tangent(torsion):
    # a straight bar clamped at 0.3 rad above the horizontal (Support.tangent): it turns stress-free onto
    # the tangent; a tip load P ⟂ the tangent adds δ = P L³ / 3 EI along the load (Euler-Bernoulli); the
    # discrete rod's error is O(h²): 3.1e-4 at 40 elements, 7.7e-5 at 80
    a = 0.3
    t = np.array([np.cos(a), 0.0, np.sin(a)])
    perp = np.array([-np.sin(a), 0.0, np.cos(a)])
    model = StructuralModel.from_members([_bar()], TUBE, MAT, supports=[Support((0, 0, 0), "clamped", tangent=t)])
    np.testing.assert_allclose(model.support_tangents[0], t, rtol=1e-15)
    P = 1e-3 * 3 * EI / L**2  # δ = 1e-3 L: geometric non-linearity (δ/L)² negligible
    f = np.zeros((model.n_nodes, 3))
    f[-1] = -P * perp
    r = relax(model, f, torsion=torsion, stability=False)
    assert r.converged and r.torsion == torsion
    d = r.nodes[-1] - L * t
    assert d @ -perp == pytest.approx(P * L**3 / (3 * EI), rel=5e-4)
    assert abs(d @ np.cross(t, perp)) < 1e-12  # in the plane of the load
    # the clamp's reaction carries the load and the moment P L
    np.testing.assert_allclose(r.reactions[0], P * perp, atol=1e-9 * P)


@pytest.mark.parametrize("torsion", [False, True])
@pytest.mark.parametrize("axis", [1, 2])
def test_clamped_clamped_imposed_end_rotation(torsion, axis):
    # a clamped-clamped bar whose first clamp is turned by θ about a section axis (n or g): end moments
    # 4 EI θ / L at the turned end, 2 EI θ / L at the other, shear 6 EI θ / L², mid-span deflection θ L / 8
    # (slope-deflection equations); the discrete clamp moment converges as O(h): 0.09 % and 0.19 % at 40
    th = 1e-3
    rot = [0.0, 0.0, 0.0]
    rot[axis] = th
    model = StructuralModel.from_members([_bar()], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", rotations=rot), Support((L, 0, 0), "clamped")])
    r = relax(model, torsion=torsion, stability=False)
    assert r.converged and r.torsion == torsion
    assert r.moment[0, 0] == pytest.approx(4 * EI * th / L, rel=2e-3)
    assert r.moment[-1, 1] == pytest.approx(2 * EI * th / L, rel=4e-3)
    # n = +z (a lone polyline's default section normal), g = t × n = -y: θ about n moves the bar to +y,
    # θ about g to +z
    side = np.array([0.0, 1.0, 0.0]) if axis == 1 else np.array([0.0, 0.0, 1.0])
    assert r.nodes[N // 2] @ side == pytest.approx(th * L / 8, rel=1e-3)
    assert r.reactions[0] @ side == pytest.approx(6 * EI * th / L**2, rel=3e-3)


@pytest.mark.parametrize("torsion", [False, True])
def test_bar_on_a_translational_spring(torsion):
    # a simply supported bar (pin, and a roller free along the bar) whose roller stands on a vertical
    # spring k: a mid-span load P gives the reaction P/2 there (statics), carried by the spring: the support
    # sinks by P / 2k; the erected shape reports the spring's force as the reaction
    k = 2.0e4
    P = 10.0
    model = StructuralModel.from_members([_bar()], TUBE, MAT, supports=[
        Support((0, 0, 0), "pinned"), Support((L, 0, 0), "y", springs=(0.0, 0.0, k))])
    assert model.restraints()[-1].tolist() == [False, True, True] + [False] * 3
    assert model.rigid_restraints()[-1].tolist() == [False, True] + [False] * 4
    f = np.zeros((model.n_nodes, 3))
    f[N // 2, 2] = -P
    r = relax(model, f, torsion=torsion, stability=False)
    assert r.converged
    assert r.nodes[-1, 2] == pytest.approx(-P / (2 * k), rel=1e-6)
    assert r.reactions[-1, 2] == pytest.approx(P / 2, rel=1e-6)
    assert r.reactions[0, 2] == pytest.approx(P / 2, rel=1e-6)


@pytest.mark.parametrize("torsion,axes", [(False, (4, 5)), (True, (4, 5)), (None, (4,)), (None, (5,))])
def test_rotational_spring_at_cantilever_root(torsion, axes):
    # a cantilever whose clamp turns on a rotational spring k_r, tip load P: tip rotation P L² / 2EI + P L / k_r
    # (the spring turns the bar rigidly by M / k_r, M = P L at the root). Springs about n and g alike (both
    # rod models), or about one axis only (the twisting rods: unequal bending springs are anisotropic), the
    # load ⟂ that axis (n = +z, g = -y for a lone bar along x). The last chord's slope is the slope at
    # L - h/2: error (h/L)² / 4 = 1.6e-4 of the bending part.
    kr = 2 * EI / L  # the spring and the bar's bending share the rotation equally
    springs = np.zeros(3)
    springs[[a - 3 for a in axes]] = kr
    model = StructuralModel.from_members([_bar()], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", rotational_springs=springs)])
    P = 1e-4 * EI / L**2
    f = np.zeros((model.n_nodes, 3))
    side = np.array([0.0, 1.0, 0.0]) if axes[0] == 4 else np.array([0.0, 0.0, 1.0])  # ⟂ the spring's axis
    f[-1] = P * side
    r = relax(model, f, torsion=torsion, stability=False)
    assert r.converged and r.torsion == (torsion is not False)
    last = r.nodes[-1] - r.nodes[-2]
    turn = np.arctan2(last @ side, last[0])
    assert turn == pytest.approx(P * L**2 / (2 * EI) + P * L / kr, rel=5e-4)
    # the clamp moment is P L (equilibrium), whatever the spring
    assert r.moment[0, 0] == pytest.approx(P * L, rel=1e-3)
    assert r.reactions[0] @ side == pytest.approx(-P, rel=1e-6)


def test_unequal_bending_springs_need_the_twisting_rods():
    model = StructuralModel.from_members([_bar(4)], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", rotational_springs=(0.0, 5.0, 0.0))])
    with pytest.raises(InputError, match="unequal stiffness"):
        relax(model, torsion=False)


def test_torsional_spring_at_clamp():
    # a tube clamped on a torsional spring k_t, an end torque T: twist T x / GJ + T / k_t at x (springs in
    # series), the torque T in every element; an element's twist angle is its mid-point's, x = L - h/2
    kt = GJ / L
    model = StructuralModel.from_members([_bar(10)], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", rotational_springs=(kt, 0.0, 0.0))])
    T = 1e-3 * GJ / L
    M = np.zeros((model.n_nodes, 3))
    M[-1, 0] = T
    r = relax(model, moments=M)
    assert r.converged and r.torsion
    np.testing.assert_allclose(r.torque, T, rtol=1e-4)
    d1 = r.directors[-1]
    twist = -np.arctan2(d1[1], d1[2])  # the n axis starts along +z; a turn about +x moves it towards -y
    assert twist == pytest.approx(T * (L - L / 20) / GJ + T / kt, rel=1e-4)


def test_lath_clamped_on_edge_or_flat():
    # a lath (Rectangle, width b in the surface, depth h along n) cantilevered with a vertical tip load:
    # clamped flat (section normal n = +z) it bends with E I_n = E b h³ / 12, clamped on edge (n = +y) with
    # E I_g = E h b³ / 12: the tip deflections are in the ratio (b / h)² (Euler-Bernoulli)
    lath = Rectangle(0.03, 0.006)
    P = 1e-3
    tips = {}
    for name, nrm in (("flat", (0, 0, 1)), ("edge", (0, 1, 0))):
        model = StructuralModel.from_members([_bar()], lath, MAT, supports=[
            Support((0, 0, 0), "clamped", normal=nrm)])
        f = np.zeros((model.n_nodes, 3))
        f[-1, 2] = -P
        r = relax(model, f, stability=False)
        assert r.converged and r.torsion  # an anisotropic section: the twisting rods
        tips[name] = -r.nodes[-1, 2]
        # the sections follow the clamp: every director is the clamp's normal
        np.testing.assert_allclose(np.abs(r.directors @ np.asarray(nrm, float)), 1.0, atol=1e-6)
    EIn, EIg = MAT.E * lath.I_n, MAT.E * lath.I_g
    assert tips["flat"] == pytest.approx(P * L**3 / (3 * EIn), rel=5e-4)
    assert tips["edge"] == pytest.approx(P * L**3 / (3 * EIg), rel=5e-4)
    assert tips["flat"] / tips["edge"] == pytest.approx((lath.width / lath.depth) ** 2, rel=1e-4)


def _hessian_fd_check(K, grad, x0, rng, eps=1e-6, cols=10):
    for c in rng.choice(len(x0), cols, replace=False):
        xp, xm = x0.copy(), x0.copy()
        xp[c] += eps
        xm[c] -= eps
        col = (grad(xp) - grad(xm)) / (2 * eps)
        assert np.abs(col - K[:, c]).max() <= 1e-6 * np.abs(K).max()


def test_spring_and_clamp_hessians_match_finite_differences():
    # the Newton path's exact Hessians (complex step) with translational springs, a tilted clamp and
    # rotational springs, against central differences of the gradient, at a perturbed state; and the
    # 3-DOF gradient against central differences of the energy
    rng = np.random.default_rng(5)
    s = np.linspace(0, 1, 8)
    pts = np.c_[s, 0.3 * np.sin(3 * s), 0.2 * s**2]
    sup = [Support(tuple(pts[0]), "clamped", rotations=(0.0, 0.2, -0.15), springs=(3e3, 0.0, 5e3),
                   rotational_springs=(0.0, 40.0, 40.0)),
           Support(tuple(pts[-1]), "clamped", rotational_springs=(7.0, 0.0, 0.0))]
    model = StructuralModel.from_members([pts], TUBE, MAT, supports=sup)
    rods = RodSystem.build(model)
    assert rods.kn is not None and rods.cw[0] < rods.cEI[0] / rods.cW[0]
    x = model.nodes + 0.01 * rng.standard_normal(model.nodes.shape)
    K = rods.hessian(x).toarray()
    _hessian_fd_check(K, lambda v: rods.gradient(v.reshape(-1, 3))[0].ravel(), x.ravel(), rng)
    g = rods.gradient(x)[0].ravel()
    for c in rng.choice(g.size, 6, replace=False):
        xp, xm = x.ravel().copy(), x.ravel().copy()
        xp[c] += 1e-6
        xm[c] -= 1e-6
        num = (rods.energy(xp.reshape(-1, 3)) - rods.energy(xm.reshape(-1, 3))) / 2e-6
        assert num == pytest.approx(g[c], abs=1e-6 * np.abs(g).max())
    # the twisting rods with a turn about the tangent and unequal bending springs
    sup[0] = Support(tuple(pts[0]), "clamped", rotations=(0.1, 0.2, -0.15), springs=(3e3, 0.0, 5e3),
                     rotational_springs=(0.0, 40.0, 90.0))
    model = StructuralModel.from_members([pts], TUBE, MAT, supports=sup)
    tw = TwistSystem.build(model, model.nodes)
    tw.set_step(1.0)
    st = tw.initial_state(model.nodes)
    st.x = x
    st.theta = 0.1 * rng.standard_normal(tw.e)
    K = tw.hessian(st, symmetrize=False).toarray()
    n3 = 3 * tw.n

    def grad(v):
        s2 = st.copy()
        s2.x = v[:n3].reshape(-1, 3)
        s2.theta = v[n3:]
        gx, gth, _, _ = tw.gradient(s2)
        return np.r_[gx.ravel(), gth]

    _hessian_fd_check(K, grad, np.r_[x.ravel(), st.theta], rng)
    assert np.abs(K - K.T).max() <= 1e-8 * np.abs(K).max()


def test_defaults_unchanged_and_round_trip():
    # supports given as arrays keep today's meaning (no normal, rotation or spring); the Support form of
    # the same supports gives the same model; to_dict / from_dict carry the new fields
    pts = _bar(4)
    old = StructuralModel.from_members([pts], TUBE, MAT, supports="ends", support_kind="clamped")
    assert np.isnan(old.support_normals).all() and not old.support_rotations.any() and not old.support_springs.any()
    new = StructuralModel.from_members([pts], TUBE, MAT, supports=[Support((0, 0, 0), "clamped"),
                                                                   Support((L, 0, 0), "clamped")])
    for name in ("supports", "support_targets", "support_tangents"):
        np.testing.assert_array_equal(getattr(old, name), getattr(new, name))
    spec = Support((0, 0, 0), "clamped", target=(0.1, 0, 0), tangent=(1, 0, 1), normal=(-1, 0, 1),
                   rotations=(0.1, 0.0, 0.2), springs=(1e4, 0, 0), rotational_springs=(0, 5.0, 0))
    m = StructuralModel.from_members([pts], TUBE, MAT, supports=[spec])
    back = StructuralModel.from_dict(m.to_dict())
    assert back.support_spec(0) == m.support_spec(0)
    assert back.support_spec(0).normal == pytest.approx((-2**-0.5, 0.0, 2**-0.5))
    # Supports given to the constructor by node index
    direct = StructuralModel(nodes=m.nodes, members=m.members, kinds=m.kinds, families=m.families,
                             section=TUBE, material=MAT, supports=[spec.__class__(0, "pinned")],
                             support_kinds=None, support_targets=None, support_tangents=None,
                             rest_lengths=m.rest_lengths, reference=m.nodes, crossings=[])
    assert direct.support_kinds == ["pinned"] and np.isnan(direct.support_tangents).all()


def test_bad_supports_say_what_to_change():
    with pytest.raises(InputError, match="hold the three rotations"):
        Support((0, 0, 0), "pinned", normal=(0, 0, 1))
    with pytest.raises(InputError, match=">= 0"):
        Support((0, 0, 0), "pinned", springs=(-1.0, 0, 0))
    with pytest.raises(InputError, match="not perpendicular"):
        StructuralModel.from_members([_bar(4)], TUBE, MAT, supports=[
            Support((0, 0, 0), "clamped", tangent=(1, 0, 0), normal=(1, 0, 1))])
    with pytest.raises(InputError, match="as a point"):
        StructuralModel.from_members([_bar(4)], TUBE, MAT, supports=[Support(0, "clamped")])
    turned = StructuralModel.from_members([_bar(4)], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", rotations=(0.1, 0, 0))])
    with pytest.raises(InputError, match="torsion=True"):
        relax(turned, torsion=False)
    with pytest.raises(InputError, match="set it again"):
        turned.supports = np.array([0, 4])
        turned.support_kinds = ["clamped", "pinned"]
        turned.restraints()


def _supported_bar():
    # a clamp on edge with rotational springs about t and g, a pin on a vertical spring
    return StructuralModel.from_members([_bar(4)], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", normal=(0, 1, 0), rotations=(0.2, 0.0, 0.0),
                rotational_springs=(10.0, 0.0, 20.0)),
        Support((L, 0, 0), "pinned", springs=(0.0, 0.0, 1e4))])


def test_gsa_writes_restraints_springs_and_axes(tmp_path):
    from gscad.analysis import gsa

    model = _supported_bar()
    path = gsa.write(model, tmp_path / "s.gwa")
    g = gsa.read(path)
    # the clamp: its own axis (x = tangent, y = the section normal turned by 0.2 rad about x), the rotations
    # about x and z on springs (free in the restraint), yy rigid; the pin: z on the spring, x y rigid
    assert g.nodes[1][1] == "xyzyy" and g.node_axes[1] == 1
    ax = g.axes[1]
    np.testing.assert_allclose(ax["x"], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(ax["xy"], [0, np.cos(0.2), np.sin(0.2)], atol=1e-15)
    np.testing.assert_array_equal(g.springs[g.node_springs[1]], [0, 0, 0, 10.0, 0, 20.0])
    last = len(g.nodes)
    assert g.nodes[last][1] == "xy" and last not in g.node_axes
    np.testing.assert_array_equal(g.springs[g.node_springs[last]], [0, 0, 1e4, 0, 0, 0])
    assert g.lists[1]["items"] == [1, last]
    # every line is the table's (the reader's values re-formatted give the same line)
    for ln, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if line and not line.startswith("!"):
            f = line.split("\t")
            assert gsa._line(f[0], **gsa._parse(f[0], f[1:], ln)) == line


@pytest.mark.parametrize("old,new,match", [
    ("AXIS.1", "AXIS.1\t1\ts\tCART\t0\t0\t0\t1\t0\t0\t2\t0\t0", "parallel"),
    ("PROP_SPR.4\t1", "PROP_SPR.4\t1\ts\tNO_RGB\tGENERAL" + "\t0\t0" * 6 + "\t0", "at least one stiffness"),
    ("PROP_SPR.4\t1", "PROP_SPR.4\t1\ts\tNO_RGB\tGENERAL" + "\t0\t-5" * 6 + "\t0", "outside"),
    ("NODE.3\t1\t", "NODE.3\t1\t\tNO_RGB\t0\t0\t0\tfix\tLOCAL", "GLOBAL or an AXIS.1 number"),
])
def test_gsa_reader_refuses_bad_support_records(tmp_path, old, new, match):
    from gscad.analysis import gsa

    lines = gsa.gwa_text(_supported_bar()).splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(old))
    lines[i] = new
    (tmp_path / "bad.gwa").write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InputError, match=f"line {i + 1}: .*{match}"):
        gsa.read(tmp_path / "bad.gwa")
    # a node that names a spring property the file does not define
    lines = gsa.gwa_text(_supported_bar()).splitlines()
    lines = [ln for ln in lines if not ln.startswith("PROP_SPR.4\t2")]
    (tmp_path / "bad2.gwa").write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InputError, match="spring property 2, which the file does not define"):
        gsa.read(tmp_path / "bad2.gwa")


def test_gsa_refuses_a_framed_clamp_with_unequal_translations():
    from gscad.analysis import gsa
    from gscad.errors import ExportError

    model = StructuralModel.from_members([_bar(4)], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped", normal=(0, 1, 0), springs=(0.0, 0.0, 1e4))])
    with pytest.raises(ExportError, match="hold x, y and z alike"):
        gsa.gwa_text(model)


def test_linear_frame_spring_support():
    # the linear frame (gscad.analysis.frame) takes the same translational spring: a cantilever whose tip
    # stands on a vertical spring k, loaded there by P: the tip's bending stiffness 3 EI / L³ and k in
    # parallel; the spring carries P k / (k + 3 EI / L³), reported as the reaction
    from gscad.analysis.frame import build_frame, linear

    k, P = 2.0e4, 10.0
    model = StructuralModel.from_members([_bar()], TUBE, MAT, supports=[
        Support((0, 0, 0), "clamped"), Support((L, 0, 0), "y", springs=(0.0, 0.0, k))])
    f = np.zeros((model.n_nodes, 3))
    f[-1, 2] = -P
    res = linear(build_frame(model, model.nodes), f)
    kb = 3 * EI / L**3
    assert res.reactions[-1, 2] == pytest.approx(P * k / (k + kb), rel=1e-9)
    assert res.displacement[-1, 2] == pytest.approx(-P / (k + kb), rel=1e-9)
