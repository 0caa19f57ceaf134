"""Tests of gscad.fabrication.layers: tube lengths on their layers, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fabrication_helpers import H, R, W, make_plane_grid
from gscad.compass.grid import TrimmedGrid
from gscad.errors import InputError
from gscad.fabrication.layers import LayeredGrid, layer_offsets, layered

THC = math.acos(H / R)  # the plane z = H cuts the circle of radius R at theta = ±acos(H / R)


def test_cylinder_lengths_are_the_closed_form_arcs(cylinder_grid):
    lg = layered(cylinder_grid)
    nj = cylinder_grid.grid.shape[1]
    i0 = cylinder_grid.grid.origin[0]
    for b in lg.bars:
        if b.family == 0:  # around the circle, cut at both ends: arc R * 2 theta_c
            assert b.start_kind == b.end_kind == "support"
            assert b.length == pytest.approx(2 * R * THC, rel=1e-9)
            # node i sits at arc length R (theta_i + theta_c) from the start end, theta_i = (i - i0) w / R
            theta = (b.nodes[:, 0] - i0) * W / R
            np.testing.assert_allclose(b.node_stations, R * (theta + THC), rtol=0, atol=1e-8)
        else:  # along the generator, straight, free ends: (nj - 1) w
            assert b.length == pytest.approx((nj - 1) * W, rel=1e-12)


@pytest.mark.parametrize("layers", [(0, 1), (1, 0)])
def test_cylinder_with_layer_offset_gives_the_offset_cylinders_arcs(cylinder_grid, layers):
    e = 0.068
    lg = layered(cylinder_grid, e, layers=layers)
    for b in lg.bars:
        # layer k lies on the cylinder of radius R + (k - 1/2) e (the "up" normal points outwards at the top)
        d = (layers[b.family] - 0.5) * e
        assert b.offset == pytest.approx(d)
        if b.family == 0:
            assert b.length == pytest.approx(2 * (R + d) * THC, rel=1e-9)
            assert b.length_zero == pytest.approx(2 * R * THC, rel=1e-9)
        else:  # a generator of the offset cylinder is as long as the generator itself
            assert b.length == pytest.approx(b.length_zero, rel=1e-12)
    diff = lg.length_differences()
    n0 = sum(b.family == 0 for b in lg.bars)
    # each family-0 bar changes by 2 d theta_c; family 1 does not change
    d0 = (layers[0] - 0.5) * e
    assert diff["per_family"][0] == pytest.approx(n0 * 2 * d0 * THC, rel=1e-7)
    assert diff["per_family"][1] == pytest.approx(0.0, abs=1e-9)
    assert diff["total"] == pytest.approx(lg.total_length - lg.total_length_zero, abs=1e-9)
    assert diff["max_abs"] == pytest.approx(abs(2 * d0 * THC), rel=1e-7)


def test_reversed_normal_swaps_the_sides(cylinder_grid):
    e = 0.1
    up = layered(cylinder_grid, e)
    down = layered(cylinder_grid, e, normal_sign=-up.sign)  # the normal pointing into the vault
    b_up = next(b for b in up.bars if b.family == 0)
    b_dn = next(b for b in down.bars if b.family == 0)
    assert b_up.length == pytest.approx(2 * (R - e / 2) * THC, rel=1e-9)  # layer 0 inside: radius R - e/2
    assert b_dn.length == pytest.approx(2 * (R + e / 2) * THC, rel=1e-9)  # now outside: R + e/2


@settings(max_examples=8, deadline=None)
@given(e=st.floats(0.0, 0.3))
def test_offset_arcs_hypothesis(cylinder_grid, e):
    lg = layered(cylinder_grid, e)
    for b in lg.bars:
        if b.family == 0:
            assert b.length == pytest.approx(2 * (R - e / 2) * THC, rel=1e-9)
            # connector spacing on the offset layer: (R - e/2) w / R between neighbouring nodes
            np.testing.assert_allclose(np.diff(b.node_stations), (R - e / 2) * W / R, rtol=1e-9)


def test_plane_offset_changes_nothing():
    tg = make_plane_grid()
    a, b = layered(tg, 0.0), layered(tg, 0.2)
    for x, y, t in zip(a.bars, b.bars, tg.bars):
        chords = np.linalg.norm(np.diff(t.points, axis=0), axis=1).sum()  # straight bars: the chord sum
        assert x.length == pytest.approx(chords, rel=1e-12)
        assert y.length == pytest.approx(chords, rel=1e-12)
        # the offset plane is parallel: every point moved by 0.1 (layer 1) or -0.1 (layer 0) along the normal
        np.testing.assert_allclose(np.linalg.norm(y.points - t.points, axis=1), 0.1, rtol=1e-12)


def test_layer_offsets_values():
    np.testing.assert_allclose(layer_offsets(0.068), [-0.034, 0.034, 0.102])  # -e/2, +e/2, +3e/2 (Créteil)


def test_layered_round_trip(cylinder_grid):
    lg = layered(cylinder_grid, 0.068)
    back = LayeredGrid.from_dict(lg.to_dict())
    assert [b.length for b in back.bars] == [b.length for b in lg.bars]
    np.testing.assert_array_equal(back.bars[3].axis, lg.bars[3].axis)


def test_bad_input(cylinder_grid):
    with pytest.raises(InputError, match="offset"):
        layered(cylinder_grid, -0.01)
    with pytest.raises(InputError, match="offset"):
        layered(cylinder_grid, float("nan"))
    with pytest.raises(InputError, match="layers"):
        layered(cylinder_grid, 0.0, layers=(0, 0))
    with pytest.raises(InputError, match="TrimmedGrid"):
        layered("grid.json")
    empty = TrimmedGrid(cylinder_grid.grid, None, cylinder_grid.nodes, cylinder_grid.status, [],
                        np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int))
    with pytest.raises(InputError, match="no bars"):
        layered(empty)


def test_no_surface_uses_3d_splines_and_refuses_offsets():
    tg = make_plane_grid()
    tg.grid.surface = None
    try:
        lg = layered(tg)
        for x, t in zip(lg.bars, tg.bars):  # straight bars: the 3D spline is the straight line
            assert x.length == pytest.approx(np.linalg.norm(np.diff(t.points, axis=0), axis=1).sum(), rel=1e-12)
        with pytest.raises(InputError, match="surface"):
            layered(tg, 0.05)
    finally:
        tg.grid.surface = make_plane_grid().grid.surface


def test_ends_on_the_cutting_plane_closed_form(cylinder_grid):
    # layer at radius r = R + d continued to the plane z = H: it ends at angle acos(H / r), so a family-0
    # bar is 2 r acos(H / r) long, and its anchors are at height H, at x = ±sqrt(r² - H²)
    e = 0.2
    lg = layered(cylinder_grid, e, ends="cutting")
    for b in lg.bars:
        if b.family == 0:
            r = R + b.offset
            assert b.length == pytest.approx(2 * r * math.acos(H / r), rel=1e-9)
            np.testing.assert_allclose(b.points[[0, -1], 2], H, atol=1e-9)
    np.testing.assert_allclose(lg.anchors[:, 2], H, atol=1e-9)
    r0 = R - e / 2  # every support is on a family-0 bar (layer 0)
    np.testing.assert_allclose(np.abs(lg.anchors[:, 0]), math.sqrt(r0**2 - H**2), atol=1e-9)
    normal = layered(cylinder_grid, e)  # anchors along the normal: at radius r0 on the support's ray
    np.testing.assert_allclose(np.linalg.norm(normal.anchors[:, [0, 2]], axis=1), r0, atol=1e-9)
    with pytest.raises(InputError, match="ends"):
        layered(cylinder_grid, e, ends="ground")


def test_cut_point_on_a_node_gives_a_zero_end_segment(cylinder_grid):
    # a bar whose cut point coincides with its first node: measured as if the point were not there
    from gscad.compass.grid import TrimmedBar

    b = next(b for b in cylinder_grid.bars if b.family == 0)
    pts, uv = b.points.copy(), b.uv.copy()
    pts[0], uv[0] = pts[1], uv[1]
    tb = TrimmedBar(b.family, b.index, b.nodes, pts, uv, "support", b.end_kind, 0.0, b.end_extra)
    tg = TrimmedGrid(cylinder_grid.grid, cylinder_grid.cutting, cylinder_grid.nodes, cylinder_grid.status, [tb],
                     np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int))
    lb = layered(tg, 0.068).bars[0]
    assert lb.stations[0] == lb.stations[1] == 0.0
    # from the first node (theta_0) to the cut at +theta_c on the radius R - e/2
    theta0 = (b.nodes[0, 0] - cylinder_grid.grid.origin[0]) / R
    assert lb.length == pytest.approx((R - 0.034) * (THC - theta0), rel=1e-9)


def test_ends_cutting_falls_back_with_a_warning_when_the_last_node_is_under_the_ground():
    # the node at theta = 6 w / R sits 1 mm above the cut; layer 0 (-e/2 along the outward normal) passes it
    # 0.034 cos(theta) = 12 mm lower, under the plane: that end keeps the normal offset, with a warning
    from fabrication_helpers import make_cylinder_grid

    h = R * math.cos(6 * W / R) - 0.001
    tg = make_cylinder_grid(h=h)
    with pytest.warns(UserWarning, match="keep the normal offset"):
        lg = layered(tg, 0.068, ends="cutting")
    normal = layered(tg, 0.068)
    for a, b in zip(lg.bars, normal.bars):
        assert a.length == pytest.approx(b.length, rel=1e-12)


def test_warns_when_the_nodes_are_not_at_the_pitch(cylinder_grid):
    import copy

    tg = copy.copy(cylinder_grid)
    tg.grid = copy.copy(cylinder_grid.grid)
    tg.grid.pitch = 0.9  # the nodes are 1 m apart: 11 % off
    with pytest.warns(UserWarning, match="off the pitch"):
        layered(tg)
