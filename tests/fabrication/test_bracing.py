"""Tests of gscad.fabrication.bracing: diagonal members measured on the erected geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabrication_helpers import R, W, make_plane_grid
from gscad.errors import InputError
from gscad.fabrication.bracing import PATTERNS, Bracing, bracing


def _quads(tg) -> int:
    v = tg.valid
    return int((v[:-1, :-1] & v[1:, :-1] & v[1:, 1:] & v[:-1, 1:]).sum())


@pytest.mark.parametrize("direction", ["a", "b"])
def test_cylinder_diagonals_are_helices(cylinder_grid, direction):
    # the diagonal of the unrolled square grid is a helix; unrolled it is straight: w sqrt(2) per quad at
    # radius R, w sqrt((1 + d/R)^2 + 1) on the cylinder of radius R + d. The member follows a cubic spline
    # in the NURBS parameters, which are not proportional to the angle: 1e-4 relative is that modelling error.
    for e in (0.0, 0.068):
        br = bracing(cylinder_grid, direction, layer_offset=e)
        d = 1.5 * e
        for m in br.members:
            k = len(m.nodes) - 1
            assert m.length == pytest.approx(k * W * math.sqrt((1 + d / R) ** 2 + 1), rel=1e-4)
            assert m.length_zero == pytest.approx(k * W * math.sqrt(2), rel=1e-4)
            np.testing.assert_allclose(np.diff(m.stations), W * math.sqrt((1 + d / R) ** 2 + 1), rtol=1e-4)


def test_counts_per_pattern(cylinder_grid):
    q = _quads(cylinder_grid)
    elements = {p: len(bracing(cylinder_grid, p).node_pairs()) for p in PATTERNS}
    # each quad gets one diagonal per direction braced
    assert elements["a"] == elements["b"] == elements["quad-a"] == elements["quad-b"] == q
    assert elements["both"] == elements["quad-x"] == 2 * q
    assert elements["quad-alternate"] == q
    v = cylinder_grid.valid
    ok = v[:-1, :-1] & v[1:, :-1] & v[1:, 1:] & v[:-1, 1:]
    I, J = np.nonzero(ok)
    assert elements["quad-checker"] == 2 * int(((I + J) % 2 == 0).sum())
    assert len(bracing(cylinder_grid, "quad-a").members) == q


def test_node_pairs_are_diagonal_neighbours_and_polylines_the_nodes(cylinder_grid):
    br = bracing(cylinder_grid, "both")
    pairs = br.node_pairs()
    d = pairs[:, 1] - pairs[:, 0]
    assert np.all(np.abs(d) == 1)
    assert np.all(cylinder_grid.valid[pairs[..., 0], pairs[..., 1]])
    flat = br.node_pairs(flat=True)
    nj = cylinder_grid.grid.shape[1]
    np.testing.assert_array_equal(flat, pairs[..., 0] * nj + pairs[..., 1])
    for m, pl in zip(br.members, br.polylines()):
        np.testing.assert_array_equal(pl, cylinder_grid.nodes[m.nodes[:, 0], m.nodes[:, 1]])
    assert len({m.name for m in br.members}) == len(br.members)


def test_plane_quad_diagonals_are_straight():
    tg = make_plane_grid(alpha=math.radians(70))
    br = bracing(tg, "quad-x", layer_offset=0.1)
    for m in br.members:  # on a plane the offset changes nothing: the chord of the rhombus' diagonal
        assert m.length == pytest.approx(np.linalg.norm(m.points[1] - m.points[0]), rel=1e-12)
    lengths = sorted({round(m.length, 9) for m in br.members})
    # rhombus of side w, angle 70 deg: diagonals 2 w sin(35 deg) and 2 w cos(35 deg)
    assert lengths == pytest.approx([2 * W * math.sin(math.radians(35)), 2 * W * math.cos(math.radians(35))])


def test_cutting_list_of_the_bracing(cylinder_grid):
    br = bracing(cylinder_grid, "both", layer_offset=0.068)
    cl = br.cutting_list(stock=4.0, clearance=0.2)
    t = cl.totals()
    assert t["bars"] == len(br.members)
    assert t["total_length"] == pytest.approx(br.total_length, rel=1e-12)
    assert t["connectors"] == sum(len(m.nodes) for m in br.members)
    for b in cl.bars:
        assert np.all(b.pieces <= 4.0 + 1e-9)
        for s in b.splices:
            assert np.min(np.abs(b.connectors - s)) >= 0.2 - 1e-12


def test_round_trip(cylinder_grid):
    br = bracing(cylinder_grid, "quad-alternate")
    back = Bracing.from_dict(br.to_dict())
    assert [m.to_dict() for m in back.members] == [m.to_dict() for m in br.members]


def test_bad_input(cylinder_grid):
    with pytest.raises(InputError, match="pattern"):
        bracing(cylinder_grid, "zigzag")
    with pytest.raises(InputError, match="where"):
        bracing(cylinder_grid, "a", where=np.ones((2, 2), bool))
    q = cylinder_grid.valid
    with pytest.raises(InputError, match="no complete quad"):
        bracing(cylinder_grid, "a", where=np.zeros((q.shape[0] - 1, q.shape[1] - 1), bool))
    with pytest.raises(InputError, match="offset"):
        bracing(cylinder_grid, "a", layer_offset=-1.0)
