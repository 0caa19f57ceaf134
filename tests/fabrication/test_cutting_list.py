"""Tests of gscad.fabrication.cutting_list: lengths, connectors, crossings, splices, totals, files."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fabrication_helpers import H, R, make_plane_grid
from gscad.compass.grid import TrimmedGrid
from gscad.errors import GeometryError, InputError
from gscad.fabrication.cutting_list import CuttingList, cutting_list, place_splices
from gscad.fabrication.flat import flat_grid
from gscad.materials import Material, Tube

THC = math.acos(H / R)


@pytest.mark.parametrize("which", ["cylinder", "plane"])
def test_connector_positions_match_the_flat_grid(cylinder_grid, which):
    tg = cylinder_grid if which == "cylinder" else make_plane_grid()
    cl = cutting_list(tg)
    fg = {b.name: b for b in flat_grid(tg).bars}
    for b in cl.bars:
        f = fg[b.name]
        # the flat bar's connector at node (i, j) is where the cutting list says, from the same start end
        pos = {tuple(n): c for n, c in zip(f.nodes.tolist(), f.connectors)}
        np.testing.assert_allclose(b.connectors, [pos[tuple(n)] for n in b.connector_nodes.tolist()], atol=1e-8)
        assert b.length == pytest.approx(f.length, abs=1e-8)


def test_crossings_are_the_bars_through_the_same_node(cylinder_grid):
    cl = cutting_list(cylinder_grid)
    nodes = {b.name: {tuple(n) for n in b.connector_nodes.tolist()} for b in cl.bars}
    fam = {b.name: b.family for b in cl.bars}
    for b in cl.bars:
        for other, node in zip(b.crossings, b.connector_nodes.tolist()):
            assert fam[other] == 1 - b.family
            assert tuple(node) in nodes[other]


def test_layer_offset_moves_the_connectors_of_the_curved_family(cylinder_grid):
    e = 0.068
    cl = cutting_list(cylinder_grid, layer_offset=e)
    i0 = cylinder_grid.grid.origin[0]
    for b in cl.bars:
        if b.family == 0:  # on the radius R - e/2 cylinder, node i at (R - e/2)(theta_i + theta_c)
            theta = (b.connector_nodes[:, 0] - i0) / R
            np.testing.assert_allclose(b.connectors, (R - e / 2) * (theta + THC), atol=1e-8)
            assert b.length - b.length_zero == pytest.approx(-e * THC, rel=1e-7)


@pytest.mark.parametrize("stock,clearance", [(4.0, 0.25), (6.0, 0.3), (12.0, 0.1), (2.5, 0.2)])
def test_splices_keep_clear_of_connectors_and_pieces_fit_the_stock(cylinder_grid, stock, clearance):
    cl = cutting_list(cylinder_grid, stock=stock, layer_offset=0.068, clearance=clearance)
    for b in cl.bars:
        assert np.all(b.pieces <= stock + 1e-9)
        assert b.pieces.sum() == pytest.approx(b.length, abs=1e-9)
        assert len(b.pieces) >= math.ceil(b.length / stock - 1e-12)  # no fewer than the stock allows
        for s in b.splices:
            if len(b.connectors):
                assert np.min(np.abs(b.connectors - s)) >= clearance - 1e-12
            assert clearance - 1e-12 <= s <= b.length - clearance + 1e-12
        assert np.all(np.diff(b.splices) > 0)


@settings(max_examples=40, deadline=None)
@given(start=st.floats(0.0, 0.99), n=st.integers(2, 40), stock=st.floats(1.0, 12.0), clr=st.floats(0.0, 0.33),
       tail=st.floats(0.0, 0.99))
def test_place_splices_hypothesis(start, n, stock, clr, tail):
    # connectors at the pitch 1 m: consecutive allowed points are at most 2 clr apart, the first is at most
    # 3 clr from the start and the last at most 3 clr from the end; with clr <= 1/3 <= stock / 3 a splicing
    # always exists
    conn = start + np.arange(n, dtype=float)
    length = conn[-1] + tail
    s = place_splices(length, conn, stock, clr)
    edges = np.concatenate([[0.0], s, [length]])
    assert np.all(np.diff(edges) <= stock + 1e-9)
    for x in s:
        assert np.min(np.abs(conn - x)) >= clr - 1e-12 and clr - 1e-12 <= x <= length - clr + 1e-12
    # greedy is optimal; a lower bound is ceil(L / stock); an upper bound: each piece but the last >= stock - 1
    assert math.ceil(length / stock - 1e-12) <= len(s) + 1
    if stock > 1.0:
        assert len(s) + 1 <= math.ceil(length / (stock - 1.0)) + 1


def test_place_splices_impossible_near_the_end():
    # connectors at 0 and 1 m of a 1.75 m bar, clearance 0.4375: the only allowed window is [0.4375, 0.5625]
    # (the end zone (1.3125, 1.75] merges with the connector's (0.5625, 1.4375)); from 0.5625 the rest,
    # 1.1875 m, exceeds a 1 m stock: no splicing exists
    with pytest.raises(GeometryError, match="cannot be spliced"):
        place_splices(1.75, np.array([0.0, 1.0]), 1.0, 0.4375)
    # touching clearances leave their common point: here 1.375 = 1 + 0.375 = 1.75 - 0.375
    np.testing.assert_allclose(place_splices(1.75, np.array([0.0, 1.0]), 1.0, 0.375)[-1], 1.375)


def test_place_splices_impossible():
    conn = np.arange(0.0, 10.0, 0.1)  # a connector every 0.1 m, 0.06 m clearance: nowhere to splice
    with pytest.raises(GeometryError, match="cannot be spliced"):
        place_splices(9.9, conn, 5.0, 0.06)


def test_totals_add_up(cylinder_grid):
    tube, mat = Tube(0.0417, 0.0035), Material.gfrp()
    cl = cutting_list(cylinder_grid, stock=5.0, layer_offset=0.068, section=tube, material=mat, connector_mass=1.16)
    t = cl.totals()
    assert t["bars"] == len(cylinder_grid.bars)
    assert t["total_length"] == pytest.approx(sum(b.length for b in cl.bars), rel=1e-12)
    assert t["total_length"] == pytest.approx(sum(b.pieces.sum() for b in cl.bars), rel=1e-12)
    assert t["pieces"] == t["bars"] + t["splices"]
    # connectors: nodes where a bar of each family passes (counted independently from the trimmed grid)
    fam0 = {tuple(n) for b in cylinder_grid.bars if b.family == 0 for n in b.nodes.tolist()}
    fam1 = {tuple(n) for b in cylinder_grid.bars if b.family == 1 for n in b.nodes.tolist()}
    assert t["connectors"] == len(fam0 & fam1)
    assert t["supports"] == len(cylinder_grid.supports)
    # mass: A rho L (A = pi/4 (D^2 - d^2)) plus 1.16 kg per connector
    area = math.pi / 4 * (0.0417**2 - 0.0347**2)
    assert t["mass"] == pytest.approx(area * mat.density * t["total_length"] + 1.16 * t["connectors"], rel=1e-12)
    assert t["offset_change"] == pytest.approx(t["total_length"] - t["total_length_zero"], abs=1e-9)
    # the cylinder's cut ends are R theta_c - w floor(R theta_c / w) (x (R - e/2)/R on layer 0) from a connector
    ext = (R * THC - math.floor(R * THC)) * (R - 0.034) / R
    for b in cl.bars:
        if b.family == 0:
            assert b.start_extension == pytest.approx(ext, abs=1e-8)
            assert b.end_extension == pytest.approx(ext, abs=1e-8)
    assert ext > cl.clearance and t["short_support_ends"] == 0
    # cut 1 mm under the nodes at theta = 6 w / R: every support end is ~3 mm from its connector
    from fabrication_helpers import make_cylinder_grid

    short = cutting_list(make_cylinder_grid(h=R * math.cos(6 / R) - 0.001)).totals()
    assert short["short_support_ends"] == short["supports"] > 0


def test_tables_are_sorted_and_deterministic(cylinder_grid, tmp_path):
    a = cutting_list(cylinder_grid, stock=5.0, layer_offset=0.068)
    b = cutting_list(cylinder_grid, stock=5.0, layer_offset=0.068)
    assert a.to_csv() == b.to_csv() and a.to_csv(True) == b.to_csv(True)
    rows = list(csv.reader(io.StringIO(a.to_csv())))
    assert rows[0] == CuttingList.HEADER and len(rows) == len(a.bars) + 1
    keys = [(int(r[3]), int(r[1]), int(r[2]), r[0]) for r in rows[1:]]
    assert keys == sorted(keys)
    pieces = list(csv.reader(io.StringIO(a.to_csv(True))))[1:]
    assert len(pieces) == a.totals()["pieces"]
    assert sum(float(p[3]) for p in pieces) == pytest.approx(a.totals()["total_length"], abs=1e-3)
    p = a.save_json(tmp_path / "cl.json")
    a.save_csv(tmp_path / "cl.csv")
    back = CuttingList.from_dict(json.loads(p.read_text()))
    assert back.totals() == a.totals()
    assert (tmp_path / "cl.csv").read_text() == a.to_csv()
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temporary file left


def test_bad_input(cylinder_grid):
    with pytest.raises(InputError, match="shorter than the pitch"):
        cutting_list(cylinder_grid, stock=0.5)
    with pytest.raises(InputError, match="stock"):
        cutting_list(cylinder_grid, stock=-1.0)
    with pytest.raises(InputError, match="offset"):
        cutting_list(cylinder_grid, layer_offset=-0.068)
    with pytest.raises(InputError, match="clearance"):
        cutting_list(cylinder_grid, clearance=0.5)
    empty = TrimmedGrid(cylinder_grid.grid, None, cylinder_grid.nodes, cylinder_grid.status, [],
                        np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int))
    with pytest.raises(InputError, match="no bars"):
        cutting_list(empty)
