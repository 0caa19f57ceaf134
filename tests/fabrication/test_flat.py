"""Tests of gscad.fabrication.flat: the flat grid of regular pitch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from fabrication_helpers import H, R, W, make_plane_grid
from gscad.errors import InputError
from gscad.fabrication.flat import FlatGrid, flat_grid

THC = math.acos(H / R)


def _points(tg, fg):
    """Corresponding 3D and flat points: every node and every bar end."""
    v = tg.valid
    p3 = [tg.nodes[v]]
    p2 = [fg.nodes[v]]
    for t, f in zip(tg.bars, fg.bars):
        p3.append(t.points[[0, -1]])
        p2.append(f.points[[0, -1]])
    return np.concatenate(p3), np.concatenate(p2)


def test_plane_square_grid_is_the_3d_grid_up_to_a_rigid_motion():
    tg = make_plane_grid(alpha=math.pi / 2)
    fg = flat_grid(tg)
    p3, p2 = _points(tg, fg)
    # congruent point sets <=> equal pairwise distances (an isometry of the plane into space is rigid)
    np.testing.assert_allclose(pdist(p3), pdist(p2), rtol=0, atol=1e-9)


def test_plane_rhombic_grid_with_its_angle_is_congruent_and_with_a_square_only_along_bars():
    alpha = math.radians(70)
    tg = make_plane_grid(alpha=alpha)
    p3, p2 = _points(tg, flat_grid(tg, angle=alpha))
    np.testing.assert_allclose(pdist(p3), pdist(p2), rtol=0, atol=1e-9)
    sq = flat_grid(tg)  # square: not congruent, but every bar keeps its length and node spacing
    p3, p2 = _points(tg, sq)
    assert np.max(np.abs(pdist(p3) - pdist(p2))) > 0.1
    for t, f in zip(tg.bars, sq.bars):
        assert f.length == pytest.approx(np.linalg.norm(np.diff(t.points, axis=0), axis=1).sum(), abs=1e-9)


def test_cylinder_flat_grid_nodes_at_the_pitch_and_ends_at_the_arc_lengths(cylinder_grid):
    fg = flat_grid(cylinder_grid)
    i0, j0 = cylinder_grid.grid.origin
    v = cylinder_grid.valid
    I, J = np.nonzero(v)
    np.testing.assert_allclose(fg.nodes[v], np.stack([(I - i0) * W, (J - j0) * W], -1), atol=1e-15)
    for f in fg.bars:
        if f.family == 0:  # unrolled circle: the bar runs from -R theta_c to +R theta_c
            np.testing.assert_allclose(f.start, [-R * THC, (f.index - j0) * W], atol=1e-8)
            np.testing.assert_allclose(f.end, [R * THC, (f.index - j0) * W], atol=1e-8)
            assert f.length == pytest.approx(2 * R * THC, rel=1e-9)
        np.testing.assert_allclose(np.diff(f.connectors), W, atol=1e-12)
    assert len(fg.supports) == len(cylinder_grid.supports)
    assert np.all(np.abs(np.abs(fg.supports[:, 0]) - R * THC) < 1e-8)  # every support at a cut end


def test_plot_labels_every_bar(cylinder_grid):
    fg = flat_grid(cylinder_grid)
    fig = fg.plot()
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert sorted(texts) == sorted(b.name.removeprefix("bar_") for b in fg.bars)


def test_round_trip(cylinder_grid):
    fg = flat_grid(cylinder_grid)
    back = FlatGrid.from_dict(fg.to_dict())
    np.testing.assert_array_equal(back.nodes, fg.nodes)
    assert [b.to_dict() for b in back.bars] == [b.to_dict() for b in fg.bars]


def test_bad_angle(cylinder_grid):
    with pytest.raises(InputError, match="angle"):
        flat_grid(cylinder_grid, angle=0.0)
