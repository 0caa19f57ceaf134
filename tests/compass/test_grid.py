"""Grid, Bar and their serialisation (gscad/compass/grid.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from compass_helpers import middle

from gscad.compass import Grid, GuideCurves, NodeStatus, compass_mesh
from gscad.errors import InputError


def _toy_grid():
    # 4 x 5 positions, one hole at (1, 2) and a missing corner at (3, 4)
    ni, nj = 4, 5
    ii, jj = np.meshgrid(np.arange(ni), np.arange(nj), indexing="ij")
    nodes = np.stack([ii * 1.0, jj * 1.0, np.zeros((ni, nj))], -1)
    status = np.zeros((ni, nj), np.int8)
    for i, j in ((1, 2), (3, 4)):
        status[i, j] = NodeStatus.NOT_REACHED
        nodes[i, j] = np.nan
    return Grid(nodes, nodes[..., :2].copy(), status, (0, 0), 1.0)


def test_bars_stop_at_missing_nodes():
    g = _toy_grid()
    bars = g.bars()
    f0 = {(b.index, tuple(map(tuple, b.nodes))) for b in bars if b.family == 0}
    f1 = {(b.index, tuple(map(tuple, b.nodes))) for b in bars if b.family == 1}
    # family 0 (along i, j fixed): j = 2 is split by the hole into [0] (no bar) and [2, 3]
    assert (2, ((2, 2), (3, 2))) in f0
    assert (4, ((0, 4), (1, 4), (2, 4))) in f0
    assert len(f0) == 5
    # family 1 (along j, i fixed): i = 1 split into [0, 1] and [3, 4]; i = 3 loses its end
    assert (1, ((1, 0), (1, 1))) in f1 and (1, ((1, 3), (1, 4))) in f1
    assert (3, ((3, 0), (3, 1), (3, 2), (3, 3))) in f1
    assert len(f1) == 5
    for b in bars:
        assert np.array_equal(b.points, g.nodes[b.nodes[:, 0], b.nodes[:, 1]])
        assert b.length == pytest.approx(len(b.nodes) - 1)  # unit spacing


def test_quads_and_edges():
    g = _toy_grid()
    q = g.quads()
    # 3 x 4 = 12 cells; the hole removes the 4 cells around (1, 2), the corner 1 more
    assert q.shape == (7, 4, 2)
    assert np.all(g.valid[q[..., 0], q[..., 1]])
    ea, eb = g.edges()
    # 15 edges along i and 16 along j; the hole takes 2 of each, the corner 1 of each
    assert len(ea) == 15 - 2 - 1 and len(eb) == 16 - 2 - 1


def test_json_round_trip(tmp_path, freeform):
    gd = GuideCurves.geodesic(freeform, middle(freeform), 0.3)
    grid = compass_mesh(freeform, gd, 1.0)
    path = grid.save_json(tmp_path / "grid.json")
    back = Grid.load_json(path)
    assert np.array_equal(back.nodes, grid.nodes, equal_nan=True)
    assert np.array_equal(back.uv, grid.uv, equal_nan=True)
    assert np.array_equal(back.status, grid.status)
    assert back.origin == grid.origin and back.pitch == grid.pitch
    assert np.array_equal(back.surface.poles, freeform.poles)
    assert back.guides.kind == "geodesic" and back.guides.params == gd.params
    # deterministic bytes; NaN stored as null (strict JSON)
    assert path.read_bytes() == back.save_json(tmp_path / "again.json").read_bytes()
    json.loads(path.read_text())
    with pytest.raises(InputError):
        Grid.load_json(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(InputError, match="not a gscad.grid"):
        Grid.load_json(tmp_path / "bad.json")


def test_shape_mismatch_is_an_input_error():
    with pytest.raises(InputError):
        Grid(np.zeros((2, 2, 3)), np.zeros((2, 3, 2)), np.zeros((2, 2)), (0, 0), 1.0)


def test_to_build123d_named_edges(freeform):
    grid = compass_mesh(freeform, GuideCurves.iso(freeform, middle(freeform)), 2.0)
    comp = grid.to_build123d(kind="polyline")
    bars = grid.bars()
    fams = list(comp.children)
    assert [f.label for f in fams] == ["family_0", "family_1"]
    edges = [e for f in fams for e in f.children]
    assert len(edges) == len(bars)
    assert sorted(e.label for e in edges) == sorted(b.name for b in bars)
    by_name = {b.name: b for b in bars}
    for e in edges:  # drawn in millimetres by default (build123d's convention): 1000 x the metres
        assert e.length == pytest.approx(1000.0 * by_name[e.label].length, rel=1e-9)
    in_m = grid.to_build123d(kind="polyline", unit="m")
    for e in (e for f in in_m.children for e in f.children):
        assert e.length == pytest.approx(by_name[e.label].length, rel=1e-9)
