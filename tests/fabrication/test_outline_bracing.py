"""Outline bracing members (gscad.fabrication.outline, bracing(outline=True)) and the two bracing layers
of pattern "both": what is built is what the structural model analyses."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fabrication_helpers import R, HalfSpace, make_cylinder_grid, make_plane_grid
from gscad.analysis.model import StructuralModel
from gscad.fabrication import bracing, fabricate
from gscad.fabrication.bracing import Bracing, BraceMember
from gscad.fabrication.outline import snapped_supports
from gscad.materials import Material, Tube
from gscad.pipeline import unbraced_cut_cells

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()
E = 0.068


def _key(points) -> frozenset:
    return frozenset(tuple(np.round(p, 9)) for p in points)


def _model(tg, br, snap, pruned=True):
    # the pipeline's model: bars, the fabrication's members, stubs < snap anchored at their node, pruned
    model = StructuralModel.from_grid(tg, TUBE, MAT, bracing=br.polylines(), eccentricity=E, snap=snap,
                                      cut_cells=True)
    return model.pruned(corners=True) if pruned else model


def _oblique_cylinder():
    # the barrel vault cut by an oblique plane: end stubs of many lengths (0.13 to 0.91 m), both families cut
    return make_cylinder_grid(cutting=HalfSpace([0.0, 0.0, 1.2], [0.15, 0.25, 1.0]))


# the plane grid is anchored on one side only: pruning would fold it up entirely, its model is not pruned
@pytest.mark.parametrize("make, snap, prune", [(make_cylinder_grid, 0.0, True), (_oblique_cylinder, 0.0, True),
                                               (_oblique_cylinder, 0.3, True), (make_plane_grid, 0.0, False),
                                               (make_plane_grid, 0.3, False)])
def test_every_cut_cell_triangle_is_closed_by_built_members(make, snap, prune):
    tg = make()
    if snap:  # the case must exercise the snapped stubs
        assert snapped_supports(tg, snap).any()
    plain = bracing(tg, "a", layer_offset=E)
    full = bracing(tg, "a", layer_offset=E, outline=True, snap=snap)
    outline = [m for m in full.members if m.direction == "o"]
    assert outline and len(full.members) == len(plain.members) + len(outline)
    # without the outline members the model's cut-cell triangles have open sides: exactly those members
    # (before pruning, which drops the free corners of the bare grid; the members hold some of them)
    open_sides = unbraced_cut_cells(_model(tg, plain, snap, pruned=False))
    assert {_key(s) for s in open_sides} == {_key(m.points) for m in outline}
    model = _model(tg, full, snap, prune)
    tri = model.panels[model.panels[:, 3] == model.panels[:, 2]]
    assert len(tri)
    edges = {frozenset(map(int, e)) for e in model.elements}
    sup = set(model.supports.tolist())
    for a, b, c, _ in tri:  # each side: an element (bar or built member) or ground between two anchors
        for p, q in ((a, b), (b, c), (c, a)):
            assert frozenset((int(p), int(q))) in edges or (p in sup and q in sup)
    assert unbraced_cut_cells(model) == []
    # every built member is in the model with its end points, except those that end at a node the model
    # prunes (a free corner of the grid: StructuralModel.pruned(corners=True)); the pipeline warns of them
    braces = {_key(model.nodes[mb]) for mb, k in zip(model.members, model.kinds) if k == "brace"}
    assert len(braces) == sum(k == "brace" for k in model.kinds)
    kept = {tuple(np.round(p, 9)) for p in model.nodes}
    for m in full.members:
        assert _key(m.points) in braces or not all(tuple(np.round(p, 9)) in kept for p in m.points), m.name
    for m in outline:  # anchors are exact cut points; names carry the node and the support
        np.testing.assert_array_equal(m.points[m.anchored], tg.supports[m.supports[m.anchored]])
        assert m.name.startswith("brace_o_") and m.layer == 2
        assert not np.any(snapped_supports(tg, snap)[m.supports[m.anchored]])
    assert len({m.name for m in full.members}) == len(full.members)


def _dense_length(surface, uv0, uv1, d, sign, k=20000):
    # independent measure: the straight uv segment sampled densely, moved by d along the normal, chord sum
    t = np.linspace(0.0, 1.0, k + 1)[:, None]
    uv = uv0 + t * (uv1 - uv0)
    x = surface.evaluate(uv[:, 0], uv[:, 1]) + d * sign * surface.normal(uv[:, 0], uv[:, 1])
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum()), x[0], x[-1]


def test_outline_lengths_are_the_measured_axis_between_their_end_points(cylinder_grid):
    tg = cylinder_grid
    br = bracing(tg, "b", layer_offset=E, outline=True)
    d, sign = 1.5 * E, br.info["sign"]
    outline = [m for m in br.members if m.direction == "o"]
    assert outline
    for m in outline:
        uv = np.array([tg.grid.uv[tuple(n)] if s < 0 else tg.support_uv[s] for n, s in zip(m.nodes, m.supports)])
        length, a, b = _dense_length(tg.surface, uv[0], uv[1], d, sign)
        # Richardson-extrapolated chord sums (O(h^4)) against a 20000-chord sum (O(h^2), ~1e-9 relative)
        assert m.length == pytest.approx(length, rel=1e-7)
        np.testing.assert_allclose(m.axis[[0, -1]], [a, b], atol=1e-9)  # the axis ends on the layer
        # closed form: on the cylinder the member is near a helix on radius R + d (the NURBS u is not
        # exactly the angle: 1e-3)
        th = np.arctan2(m.points[:, 0], m.points[:, 2])
        helix = math.hypot((R + d) * (th[1] - th[0]), m.points[1, 1] - m.points[0, 1])
        assert m.length == pytest.approx(helix, rel=1e-3)
        assert m.stations[0] == 0 and m.stations[-1] == m.length
    # the cutting list: connectors at the grid nodes only, the anchor ends are support ends
    cl = br.cutting_list()
    for m in outline:
        c = cl.bar(m.name)
        assert len(c.connectors) == int((~m.anchored).sum())
        assert (c.start_kind, c.end_kind) == tuple("support" if a else "free" for a in m.anchored[[0, -1]])
        assert c.length == m.length


def test_plane_outline_members_are_chords():
    tg = make_plane_grid()
    br = bracing(tg, "quad-x", layer_offset=0.1, outline=True)
    for m in br.members:  # on a plane the offset changes no length: the chord between the end points
        if m.direction == "o":
            assert m.length == pytest.approx(float(np.linalg.norm(m.points[1] - m.points[0])), rel=1e-12)


def test_round_trip_and_old_dicts(cylinder_grid):
    br = bracing(cylinder_grid, "both", layer_offset=E, outline=True)
    back = Bracing.from_dict(br.to_dict())
    assert [m.to_dict() for m in back.members] == [m.to_dict() for m in br.members]
    assert back.layers == [2, 3] and back.info == br.info
    o = next(m for m in back.members if m.direction == "o" and m.anchored.any())
    assert o.supports.dtype.kind == "i" and o.nodes[o.anchored].tolist() == [[-1, -1]] * int(o.anchored.sum())
    # a dict written before outline members and bracing layers: grid nodes only, layer 2, the Bracing's offset
    old = {k: v for k, v in br.members[0].to_dict().items() if k not in ("supports", "layer", "offset")}
    m = BraceMember.from_dict(old)
    assert m.layer == 2 and m.offset is None and np.all(m.supports == -1)
    assert br.member_offset(m) == br.offset


def test_both_puts_the_directions_on_two_layers(cylinder_grid):
    # the b-diagonals are e above the a-diagonals: on the cylinder the offset surface of d is the cylinder
    # of radius R + d, so the axis' distance to the axis of the cylinder is R + 3e/2 (a) or R + 5e/2 (b)
    br = bracing(cylinder_grid, "both", layer_offset=E, outline=True)
    for m in br.members:
        r = np.hypot(m.axis[:, 0], m.axis[:, 2])
        want = R + (2.5 if m.direction == "b" else 1.5) * E
        np.testing.assert_allclose(r, want, atol=1e-9)
        assert m.layer == (3 if m.direction == "b" else 2)
        assert br.member_offset(m) == pytest.approx(want - R, rel=1e-12)
    assert br.layers == [2, 3]
    cl = br.cutting_list()
    assert {b.layer for b in cl.bars if b.name.startswith("brace_b")} == {3}
    assert {b.layer for b in cl.bars if not b.name.startswith("brace_b")} == {2}
    # the a- and b-diagonals of a cell cross at its centre: their axes pass e apart there
    a = next(m for m in br.members if m.direction == "a" and len(m.nodes) > 2)
    i, j = a.nodes[1]
    b = next(m for m in br.members if m.direction == "b"
             and any((n == [i + 1, j]).all() for n in m.nodes) and any((n == [i, j + 1]).all() for n in m.nodes))
    gap = np.min(np.linalg.norm(a.axis[:, None] - b.axis[None], axis=-1))
    assert gap == pytest.approx(E, rel=0.05)  # the sampled axes: nearest samples ~ e apart


def test_layers_in_the_drawings(cylinder_grid, tmp_path):
    from gscad.fabrication.step import to_build123d

    fab = fabricate(cylinder_grid, layer_offset=E, bracing="both", outline_bracing=True)
    br = fab.bracing
    files = fab.export(tmp_path, step=False, gltf=False, plot=False)
    import ezdxf

    n_b = sum(m.direction == "b" for m in br.members)
    for name in ("flat_grid.dxf", "gridshell_3d.dxf"):
        msp = ezdxf.readfile(files[name]).modelspace()
        kind = "LWPOLYLINE" if name.startswith("flat") else "POLYLINE"
        assert len(msp.query(f'{kind}[layer=="BRACING_3"]')) == n_b
        assert len(msp.query(f'{kind}[layer=="BRACING"]')) == len(br.members) - n_b
    from gscad.fabrication.gltf import export_gltf

    glb = export_gltf(fab.layered, tmp_path / "g.glb", bracing=br).read_bytes()
    (jlen,) = np.frombuffer(glb[12:16], np.uint32)
    doc = json.loads(glb[20:20 + int(jlen)])
    nodes = {n["name"]: n for n in doc["nodes"]}
    assert len(nodes["bracing_layer_3"]["children"]) == n_b
    assert len(nodes["bracing"]["children"]) == len(br.members) - n_b
    assert all(m.name in nodes for m in br.members)
    tree = to_build123d(fab.layered, bracing=br, solids=False)
    labels = {c.label: len(c.children) for c in tree.children}
    assert labels["bracing_layer_3"] == n_b and labels["bracing"] == len(br.members) - n_b
    s = fab.summary()
    assert s["bracing_layers"] == {"2": pytest.approx(1.5 * E), "3": pytest.approx(2.5 * E)}
    assert s["bracing_outline_members"] == sum(m.direction == "o" for m in br.members) > 0
