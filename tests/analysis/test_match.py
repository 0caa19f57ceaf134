"""match_shape: the anchors that bring the erected grid to a target (issue 17)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from analysis_helpers import spherical_cap

from gscad.analysis import match_shape, relax
from gscad.analysis.match import ShapeMatch, anchor_frames, end_segments, fabrication_supports, support_map
from gscad.analysis.match_plots import match_figure, write_anchors_csv, write_bar_lengths_csv
from gscad.analysis.model import StructuralModel
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube
from gscad.surfaces.surface import Surface

TUBE = Tube(0.030, 0.003)
MAT = Material.gfrp()


def _dome(n=5, span=4.0, rise=0.8, section=TUBE):
    """A spherical-cap grid of n x n nodes, bars straight at rest laid on it, border pinned; also the
    (n, n) node index of every grid point."""
    model, P = spherical_cap(section, MAT, n, span, rise)
    index = np.argmin(np.linalg.norm(P.reshape(-1, 1, 3) - model.nodes[None], axis=2), axis=1).reshape(n, n)
    return model, index


def test_adjoint_gradient_matches_finite_differences():
    # target: a surface through the erected grid raised by 3 cm, stress limit active (the penalty's
    # gradient is checked too); 4th-order central differences along random directions
    model, index = _dome()
    e = relax(model, self_weight=True, rtol=1e-11, atol=1e-9)
    assert e.converged
    srf = Surface.from_points(e.nodes[index] + [0.0, 0.0, 0.03])
    pb = ShapeMatch(model, srf, rtol=1e-11, atol=1e-9, start=e.nodes, stress_limit=0.95 * e.stress_max)
    rng = np.random.default_rng(3)
    u = 0.004 * rng.standard_normal(pb.size)
    F, g = pb.value_and_gradient(u)
    assert pb.stress_penalty(pb._last[1])[0] > 0  # the penalty takes part
    h = 1e-4
    for _ in range(3):
        d = rng.standard_normal(pb.size)
        d /= np.linalg.norm(d)
        f = [pb.value_and_gradient(u + k * h * d)[0] for k in (-2, -1, 1, 2)]
        fd = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)
        assert abs(fd - g @ d) < 1e-5 * np.linalg.norm(g)
    # one component alone, plain central differences
    j = int(np.argmax(np.abs(g)))
    step = np.zeros(pb.size)
    step[j] = 1e-5
    fd = (pb.value_and_gradient(u + step)[0] - pb.value_and_gradient(u - step)[0]) / 2e-5
    assert fd == pytest.approx(g[j], rel=1e-5)


def _ends_dome(n=5, span=4.0, rise=0.8, subdivide=2):
    """A spherical-cap grid whose (n - 2) x (n - 2) crossings carry bars that go one pitch beyond the last
    crossing to a pinned end (no corner bars): every support is a bar end beyond its last crossing. Also
    the (n, n, 3) grid points."""
    R = (span**2 / 2 + rise**2) / (2 * rise)
    s = np.linspace(-span / 2, span / 2, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, np.sqrt(R**2 - X**2 - Y**2) - (R - rise)], axis=-1)
    lines = [P[i] for i in range(1, n - 1)] + [P[:, j] for j in range(1, n - 1)]
    ends = np.vstack([P[1:-1, 0], P[1:-1, -1], P[0, 1:-1], P[-1, 1:-1]])
    return StructuralModel.from_members(lines, TUBE, MAT, supports=ends, subdivide=subdivide), P


def test_end_segments_and_their_rest_lengths():
    # the bar end beyond its last crossing: from the support to the grid point next to it (one straight
    # segment of the cap, two elements); the rod system's weights W follow the changed rest lengths as a
    # system built from the changed model has them
    from gscad.analysis._rod import RodSystem

    model, P = _ends_dome()
    segs = end_segments(model)
    assert len(segs) == len(model.supports) == 12
    inner = P[1:-1, 1:-1].reshape(-1, 3)
    for node, (k, end, ids) in zip(model.supports, segs):
        assert len(ids) == 2 and model.kinds[k] == "bar"
        first = model.nodes[model.members[k][-1 if end else 0]]
        assert np.allclose(first, model.nodes[node])
        near = inner[np.argmin(np.linalg.norm(inner - first, axis=1))]
        assert model.rest_lengths[ids].sum() == pytest.approx(np.linalg.norm(near - first), rel=1e-12)
    pb = ShapeMatch(model, model.nodes, controls=("height", "length"))
    u = np.zeros(pb.size)
    u[1::2] = np.linspace(-0.05, 0.05, len(model.supports))
    pb._set_rest(u)
    built = RodSystem.build(pb.moved(u))
    assert np.allclose(pb.sysm.tW, built.tW, rtol=1e-14) and np.allclose(pb.sysm.l0, built.l0, rtol=1e-14)
    grown = pb.moved(u).rest_lengths
    for j, (_, _, ids) in enumerate(segs):
        assert grown[ids].sum() - model.rest_lengths[ids].sum() == pytest.approx(u[2 * j + 1], abs=1e-12)


def test_length_control_gradient_matches_finite_differences():
    # anchors and the rest lengths beyond the last crossing together, the stress limit active (its rest-
    # length terms checked too); 4th-order central differences, along random directions and along the
    # length controls alone
    model, P = _ends_dome()
    e = relax(model, self_weight=True, rtol=1e-11, atol=1e-9)
    assert e.converged
    pb = ShapeMatch(model, e.nodes + [0.0, 0.0, 0.03], controls=("across", "height", "length"), rtol=1e-11,
                    atol=1e-9, start=e.nodes, stress_limit=0.95 * e.stress_max)
    rng = np.random.default_rng(5)
    u = 0.004 * rng.standard_normal(pb.size)
    F, g = pb.value_and_gradient(u)
    assert pb.stress_penalty(pb._last[1])[0] > 0 and np.abs(pb._penalty_l0).max() > 0
    h = 1e-4
    only = np.zeros(pb.size)
    only[2::3] = rng.standard_normal(len(model.supports))
    for d in [rng.standard_normal(pb.size) for _ in range(2)] + [only]:
        d /= np.linalg.norm(d)
        f = [pb.value_and_gradient(u + k * h * d)[0] for k in (-2, -1, 1, 2)]
        fd = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)
        assert abs(fd - g @ d) < 1e-5 * np.linalg.norm(g)
    assert np.linalg.norm(g[2::3]) > 0.1 * np.linalg.norm(g)  # the lengths matter here


def test_recovers_perturbed_lengths_of_an_equilibrium_target(tmp_path):
    # the bar ends beyond the last crossing cut 1-3 cm off from those of an equilibrium: the length control
    # finds the lengths again (the anchors held), the deviation goes to about 0; the bars' length changes
    # are the ends' and the CSV files carry them
    model, _ = _ends_dome()
    e = relax(model, self_weight=True)
    segs = end_segments(model)
    rng = np.random.default_rng(2)
    off = rng.choice([-1.0, 1.0], len(segs)) * rng.uniform(0.01, 0.03, len(segs))
    cut = copy.copy(model)
    cut.rest_lengths = model.rest_lengths.copy()
    for (_, _, ids), d in zip(segs, off):
        cut.rest_lengths[ids] *= 1 + d / model.rest_lengths[ids].sum()
    r = match_shape(cut, e.nodes, controls=("length",), bound=0.05, stress_limit=None, power=2,
                    max_iterations=200)
    assert r.deviation_max_before > 0.005
    assert r.deviation_max_after < 1e-4
    assert np.allclose(r.length_changes(), -off, atol=1e-4)
    assert np.allclose(r.model.rest_lengths, model.rest_lengths, atol=1e-4)
    assert np.allclose(r.targets, model.support_targets)
    rows = r.bar_lengths()
    starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
    for row in rows:
        k = model.names.index(row["bar"]) if model.names else int(row["bar"].split()[-1])
        ends = [j for j, (m, _, _) in enumerate(segs) if m == k]
        assert row["change"] == pytest.approx(r.length_changes()[ends].sum(), abs=1e-12)
        assert row["length_before"] == pytest.approx(cut.rest_lengths[starts[k]:starts[k + 1]].sum())
    assert len(rows) == len({m for m, _, _ in segs})
    write_anchors_csv(r, tmp_path / "anchors.csv")
    table = np.genfromtxt(tmp_path / "anchors.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert np.allclose(table["end_length"] - table["end_length_before"], r.length_changes(), atol=2e-6)
    write_bar_lengths_csv(r, tmp_path / "bar_lengths.csv")
    bars = np.genfromtxt(tmp_path / "bar_lengths.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert np.allclose(bars["change"], [row["change"] for row in rows], atol=1e-6)
    assert "bar ends beyond the last crossing changed" in r.summary()


def test_recovers_perturbed_anchors_of_an_equilibrium_target():
    model, _ = _dome()
    e = relax(model, self_weight=True)
    rng = np.random.default_rng(1)
    moved = copy.copy(model)
    moved.support_targets = model.support_targets + rng.uniform(-0.02, 0.02, model.support_targets.shape)
    r = match_shape(moved, e.nodes, bound=0.1, stress_limit=None, power=2, max_iterations=200)
    assert r.deviation_max_before > 0.02
    assert r.deviation_max_after < 1e-4
    assert np.abs(r.targets - model.support_targets).max() < 1e-4
    assert np.allclose(r.model.support_targets, r.targets)
    # the anchors' moves are the frames' combination of the controls
    assert np.allclose(r.targets - r.targets_before, np.einsum("sm,smd->sd", r.moves, r.frames))
    assert r.after.stable and r.after.stress_max == pytest.approx(e.stress_max, rel=1e-3)


def test_target_that_is_not_an_equilibrium(tmp_path):
    # a cap 30 % higher, with a checkerboard of +-3 cm on it that no anchor move can make: moving the
    # anchors lowers the deviation (the rise), not to zero (the checkerboard)
    model, _ = _dome()
    x, y = model.nodes[:, 0], model.nodes[:, 1]
    target = model.nodes * [1.0, 1.0, 1.3]
    target[:, 2] += 0.03 * np.cos(np.pi * x) * np.cos(np.pi * y)
    r = match_shape(model, target, bound=0.2, stress_limit=None, max_iterations=40)
    assert r.deviation_max_after < 0.9 * r.deviation_max_before
    assert r.deviation_max_after > 0.015
    # where the deviation remains: the same node and value as an independent erection with the new anchors
    again = relax(r.model, self_weight=True)
    d = np.linalg.norm(again.nodes - target, axis=1)
    where = r.remaining()
    assert where["node"] == int(np.argmax(d))
    assert where["max"] == pytest.approx(d.max(), rel=1e-6)
    assert np.allclose(where["at"], again.nodes[where["node"]], atol=1e-6)
    assert "largest remaining deviation" in r.summary()
    # the report's section: the figures of the result, where the deviation sits (nodes nearer the anchors
    # than the median distance against the others) and why it is not reached
    rows = dict(r.report_rows())
    assert rows["deviation from the design surface, max"] == (f"{r.deviation_max_before * 1e3:.1f} -> "
                                                              f"{r.deviation_max_after * 1e3:.1f} mm")
    near = np.linalg.norm(again.nodes[:, None, :2] - r.targets[None, :, :2], axis=2).min(axis=1)
    far = near > np.median(near)
    assert f"{d[far].mean() * 1e3:.1f} mm on the farther half" in rows["where the deviation remains"]
    assert f"{d[~far].mean() * 1e3:.1f} mm on the half of the nodes nearer" in rows["where the deviation remains"]
    assert rows["largest erection stress"].endswith(f"({100 * (r.stress_max_after / r.stress_max_before - 1):+.1f} %)")
    assert "not an equilibrium shape of this grid" in rows["why it is not reached"]
    # anchors.csv gives the new anchors; the figure's colour scale is the deviation in mm
    write_anchors_csv(r, tmp_path / "anchors.csv")
    table = np.genfromtxt(tmp_path / "anchors.csv", delimiter=",", names=True)
    assert np.allclose(np.c_[table["x"], table["y"], table["z"]], r.targets, atol=1e-6)
    assert np.allclose(table["move_height"], r.moves[:, 2], atol=1e-6)
    fig = match_figure(r)
    bar = fig.axes[-1]
    assert "(mm)" in bar.get_ylabel()
    assert bar.get_ylim()[1] == pytest.approx(1e3 * r.deviation_max_before)
    # the default limit holds the erection stress where it was (a penalty: within a few per cent)
    held = match_shape(model, target, bound=0.2, max_iterations=15)
    assert held.stress_max_after <= 1.03 * held.stress_max_before
    assert held.deviation_max_after < held.deviation_max_before


def test_frames_are_orthonormal_and_across_points_inside():
    model, _ = _dome()
    f = anchor_frames(model)
    assert np.allclose(np.einsum("sij,skj->sik", f, f), np.eye(3)[None], atol=1e-12)
    assert np.allclose(np.cross(f[:, 0], f[:, 1]), f[:, 2])
    inward = model.nodes[:, :2].mean(axis=0) - model.support_targets[:, :2]
    assert np.all(np.einsum("ij,ij->i", f[:, 1, :2], inward) > 0)
    # on the side x = -2 of the square the outline runs along y
    side = np.isclose(model.support_targets[:, 0], -2.0) & (np.abs(model.support_targets[:, 1]) < 1.5)
    assert np.allclose(np.abs(f[side, 0, 1]), 1.0)


def test_bad_input_is_refused():
    model, _ = _dome()
    with pytest.raises(InputError, match="target must be"):
        match_shape(model, np.zeros((3, 3)))
    with pytest.raises(InputError, match="controls"):
        match_shape(model, model.nodes, controls=("sideways",))
    with pytest.raises(InputError, match="bound"):
        match_shape(model, model.nodes, bound=-0.1)
    lath, _ = _dome(section=Rectangle(0.05, 0.01))
    with pytest.raises(InputError, match="twisting rods"):
        match_shape(lath, lath.nodes)


def test_the_structural_stage_moves_the_anchors_when_asked(tmp_path, monkeypatch):
    # [analysis] match_shape = true: the stage's model, erection, loads and checks are those of the moved
    # anchors, and the analysis files add anchors.csv and match.png; off by default
    import functools

    from gscad import stages
    from gscad.analysis import match as match_module
    from gscad.config import DesignConfig
    from gscad.pipeline_outputs import write_analysis

    x = np.linspace(-10.0, 10.0, 7)
    X, Y = np.meshgrid(x, x, indexing="ij")
    srf = Surface.from_points(np.stack([X, Y, 6.0 - 0.04 * (X ** 2 + 1.3 * Y ** 2)], -1))
    data = {"surface": {"source": "face.step"}, "domain": {"extend": 1.0, "cut": "z=4"},
            "mesh": {"pitch": 1.5}, "guides": {"mode": "given"},
            "analysis": {"nonlinear_factors": [], "buckling": False}}
    assert DesignConfig.from_dict(data).analysis.match_shape is False
    data["analysis"]["match_shape"] = True
    data["analysis"]["match_length"] = 0.05  # the bar ends' lengths beyond the last crossing too
    cfg = DesignConfig.from_dict(data)
    quick = functools.partial(match_module.match_shape, max_iterations=4)
    monkeypatch.setattr(match_module, "match_shape", quick)
    shaped = stages.shape(cfg, srf)
    meshed = stages.mesh(cfg, stages.domain(cfg, shaped))
    built = stages.fabricate(cfg, meshed.trimmed)
    result = stages.analyse(cfg, meshed.trimmed, built, design_surface=shaped.target)
    m = result.match
    assert m is not None and result.erected is m.after and result.model is m.model
    assert np.allclose(result.model.support_targets, m.targets)
    assert m.deviation_max_after < m.deviation_max_before
    # the deviation check of the stage is measured on the new shape
    item = next(i for i in result.checks.items if i.name == "deviation")
    assert item.value == pytest.approx(m.deviation_after[m.measured].max(), rel=1e-6)
    assert m.controls == ("along", "across", "height", "length") and np.all(m.bound == [0.3, 0.3, 0.3, 0.05])
    assert np.abs(m.length_changes()).max() > 0 and np.abs(m.length_changes()).max() <= 0.05
    files = write_analysis(result, tmp_path)
    assert files["anchors.csv"].is_file() and files["match.png"].is_file() and files["bar_lengths.csv"].is_file()
    with pytest.raises(InputError, match="match_length"):
        DesignConfig.from_dict({**data, "analysis": {**data["analysis"], "match_length": -0.1}})
    _check_outline_frames(m, meshed.trimmed)
    _check_moved_supports(m, built.fabrication, meshed.trimmed, tmp_path / "fabrication")


def _check_outline_frames(m, trimmed):
    # the cut z = 4 of a height field z = f(x, y): the outline is the level line f = 4, its plan tangent
    # perpendicular to grad f = -(n_x, n_y) / n_z (the surface's normal at the cut point), the kept side
    # (higher) along grad f
    which = support_map(m.model, trimmed)
    n = trimmed.surface.normal(trimmed.support_uv[:, 0], trimmed.support_uv[:, 1])
    grad = -n[:, :2] / n[:, 2:3]
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    first = [int(np.flatnonzero(which == j)[0]) for j in range(len(m.model.supports)) if (which == j).any()]
    assert len(first) == len(m.model.supports)
    f = m.frames[which[first]]
    assert np.allclose(np.einsum("ij,ij->i", f[:, 0, :2], grad[first]), 0.0, atol=1e-6)
    assert np.allclose(np.einsum("ij,ij->i", f[:, 1, :2], grad[first]), 1.0, atol=1e-6)
    assert np.allclose(np.einsum("sij,skj->sik", m.frames, m.frames), np.eye(3)[None], atol=1e-12)


def _check_moved_supports(m, fabrication, trimmed, out):
    # the fabrication's 3D DXF and STEP carry the supports at the moved anchors and say so; the expected
    # points found here by the nearest model anchor (within the snap) rather than by the bars' names
    import build123d as bd
    import ezdxf

    from gscad.fabrication.step import named_shapes

    moves = m.targets - m.targets_before
    near = np.linalg.norm(trimmed.supports[:, None] - m.targets_before[None], axis=2)
    expected = trimmed.supports + np.where(near.min(axis=1)[:, None] < 0.35, moves[near.argmin(axis=1)], 0.0)
    assert np.linalg.norm(expected - trimmed.supports, axis=1).max() > 1e-3
    moved = fabrication.moved_supports(fabrication_supports(m, trimmed))
    files = moved.export(out, gltf=False, plot=False, pdf=False)
    doc = ezdxf.readfile(files["gridshell_3d.dxf"])
    assert doc.layers.get("SUPPORTS").description == "anchors moved by match_shape"
    pts = np.array([p.dxf.location for p in doc.modelspace().query('POINT[layer=="SUPPORTS"]')]) / 1e3
    assert np.allclose(pts, expected, atol=1e-6)
    tree = bd.import_step(str(files["gridshell.step"]))
    group = next(c for c in tree.children if c.label == "supports_moved_by_match_shape")
    got = {label: np.array(tuple(s.center())) / 1e3 for label, s in named_shapes(group)}  # sphere centres
    assert np.allclose([got[f"support_{k:03d}"] for k in range(len(expected))], expected, atol=1e-6)
    assert files["anchors.csv"].read_text().splitlines()[1].endswith(",moved by match_shape")
