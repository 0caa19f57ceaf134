"""Trimming a compass net by a cutting surface (gscad/compass/trim.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from compass_helpers import SPHERE_R, middle

from gscad.compass import GuideCurves, NodeStatus, TrimmedGrid, compass_mesh
from gscad.errors import InputError
from gscad.surfaces.cutting import Plane

X_CUT = 2.0


@pytest.fixture(scope="module")
def sphere_cut(sphere):
    grid = compass_mesh(sphere, GuideCurves.geodesic(sphere, middle(sphere), 0.3), 0.5)
    return grid, grid.trim(Plane(point=(X_CUT, 0.0, 0.0), normal=(1.0, 0.0, 0.0)))


def test_supports_lie_on_the_circle(sphere_cut):
    grid, tg = sphere_cut
    sp = tg.supports
    assert len(sp) > 40
    # the plane x = 2 meets the sphere |P| = R in the circle of radius sqrt(R² - 4) about (2, 0, 0)
    assert np.max(np.abs(sp[:, 0] - X_CUT)) < 1e-9
    assert np.max(np.abs(np.linalg.norm(sp, axis=1) - SPHERE_R)) < 1e-9
    assert np.max(np.abs(np.hypot(sp[:, 1], sp[:, 2]) - math.sqrt(SPHERE_R**2 - X_CUT**2))) < 1e-9
    # on the domain: each support is S(its uv)
    assert np.max(np.abs(grid.surface.evaluate(*tg.support_uv.T) - sp)) < 1e-12
    # ordered along the outline: the angle about the x axis turns one way round, once
    ang = np.unwrap(np.arctan2(sp[:, 2], sp[:, 1]))
    steps = np.diff(ang)
    assert np.all(steps > 0) or np.all(steps < 0)
    assert abs(ang[-1] - ang[0]) < 2 * math.pi


def test_kept_nodes_and_bars(sphere_cut):
    grid, tg = sphere_cut
    v = grid.valid
    side = grid.nodes[..., 0] > X_CUT
    assert np.array_equal(tg.valid, v & side)
    assert np.all(tg.status[v & ~side] == NodeStatus.TRIMMED)
    assert np.all(np.isnan(tg.nodes[~tg.valid]))
    # one support per grid edge from a kept node to a cut-away node (counted on the grid itself)
    crossings = 0
    for axis in (0, 1):
        a = np.moveaxis(v & side, axis, 0)
        b = np.moveaxis(v & ~side, axis, 0)
        crossings += int((a[:-1] & b[1:]).sum() + (b[:-1] & a[1:]).sum())
    assert len(tg.supports) == crossings
    w = grid.pitch
    for bar in tg.bars:
        k, m = len(bar.nodes), len(bar.points)
        n_sup = (bar.start_kind == "support") + (bar.end_kind == "support")
        assert m == k + n_sup
        seg = np.linalg.norm(np.diff(bar.points, axis=0), axis=1)
        inner = seg[1 if bar.start_kind == "support" else 0: len(seg) - (1 if bar.end_kind == "support" else 0)]
        assert np.allclose(inner, w, rtol=1e-9)
        assert bar.length == pytest.approx((k - 1) * w + bar.start_extra + bar.end_extra, rel=1e-12)
        for kind, extra in ((bar.start_kind, bar.start_extra), (bar.end_kind, bar.end_extra)):
            assert (extra > 0) == (kind == "support")
            assert extra < 1.01 * w
        assert np.array_equal(bar.points[1 if bar.start_kind == "support" else 0][None],
                              grid.nodes[bar.nodes[0][0], bar.nodes[0][1]][None])
    # the cap x > 2 lies inside the net, so every bar end is on the outline
    assert {b.start_kind for b in tg.bars} | {b.end_kind for b in tg.bars} == {"support"}


def test_a_plane_missing_the_net_keeps_every_bar_free(sphere_cut):
    grid, _ = sphere_cut
    tg = grid.trim(Plane(point=(-10.0, 0.0, 0.0), normal=(1.0, 0.0, 0.0)))
    assert len(tg.supports) == 0
    bars = grid.bars()
    assert len(tg.bars) == len(bars)
    for a, b in zip(tg.bars, bars):
        assert a.start_kind == a.end_kind == "free" and a.start_extra == a.end_extra == 0.0
        assert np.array_equal(a.points, b.points) and np.array_equal(a.nodes, b.nodes)


def test_round_trip_and_build123d(tmp_path, sphere_cut):
    _, tg = sphere_cut
    back = TrimmedGrid.load_json(tg.save_json(tmp_path / "t.json"))
    assert isinstance(back.cutting, Plane) and back.cutting == tg.cutting
    assert np.array_equal(back.supports, tg.supports)
    assert np.array_equal(back.nodes, tg.nodes, equal_nan=True)
    assert [b.to_dict() for b in back.bars] == [b.to_dict() for b in tg.bars]
    comp = tg.to_build123d()
    labels = [c.label for c in comp.children]
    assert labels == ["family_0", "family_1", "supports"]
    assert len(list(comp.children[2].children)) == len(tg.supports)
    # the supports are drawn in millimetres (build123d's convention): 1000 x their metres
    drawn = np.array([tuple(v.center()) for v in comp.children[2].children])
    np.testing.assert_allclose(drawn, 1000.0 * tg.supports, rtol=1e-12, atol=1e-9)


def test_trim_by_a_cut_orders_along_its_outline(sphere):
    from gscad.surfaces.domain import cut

    plane = Plane(point=(3.0, 0.0, 0.0), normal=(1.0, 0.0, 0.0))
    grid = compass_mesh(sphere, GuideCurves.iso(sphere, middle(sphere)), 0.6)
    c = cut(sphere, plane)
    by_cut, by_plane = grid.trim(c), grid.trim(plane)
    assert np.allclose(np.sort(by_cut.supports, axis=0), np.sort(by_plane.supports, axis=0))
    # the outline is a circle: both orders are the same cyclic order (possibly reversed)
    a = np.arctan2(by_cut.supports[:, 2], by_cut.supports[:, 1])
    b = np.arctan2(by_plane.supports[:, 2], by_plane.supports[:, 1])
    start = int(np.argmin(np.abs(b - a[0])))
    rolled = np.roll(b, -start)
    assert np.allclose(rolled, a) or np.allclose(np.roll(rolled[::-1], 1), a)


def test_bad_cutting(sphere_cut):
    grid, _ = sphere_cut
    with pytest.raises(InputError, match="signed_distance"):
        grid.trim("z=0")


class _Stripes:
    """A cutting 'surface' keeping the stripes sin(x) > 0 (three of them across the plane patch)."""

    def signed_distance(self, xyz):
        return np.sin(np.asarray(xyz)[..., 0] * 1.5)


def test_islands_are_dropped_unless_asked(plane):
    grid = compass_mesh(plane, GuideCurves.iso(plane, middle(plane)), 0.4)
    sd = _Stripes().signed_distance(grid.nodes)
    from scipy import ndimage

    labels, n = ndimage.label(grid.valid & (sd > 0))
    assert n >= 3
    sizes = np.bincount(labels.ravel())[1:]
    one, all_ = grid.trim(_Stripes()), grid.trim(_Stripes(), islands=True)
    assert int(one.valid.sum()) == sizes.max()
    assert int(all_.valid.sum()) == sizes.sum()
    for tg in (one, all_):  # every support on the stripes' edges sin(1.5 x) = 0, up to 1e-12
        assert np.max(np.abs(np.sin(1.5 * tg.supports[:, 0]))) < 1e-11
    assert len(all_.supports) > len(one.supports)


def _polyline_distance(p: np.ndarray, cut_) -> np.ndarray:
    """Distance of points p (n, 3) to the Cut's outline polyline (its loops closed), (n,) m."""
    best = np.full(len(p), np.inf)
    for k, closed in enumerate(cut_.outline_closed):
        q = cut_.outline_points[cut_.outline_part == k]
        if closed:
            q = np.vstack([q, q[:1]])
        a, ab = q[:-1], np.diff(q, axis=0)
        t = np.clip(np.einsum("sij,ij->si", p[:, None] - a[None], ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        foot = a[None] + t[..., None] * ab[None]
        best = np.minimum(best, np.linalg.norm(p[:, None] - foot, axis=-1).min(1))
    return best


@pytest.fixture(scope="module")
def demo_cut():
    from gscad.data import demo
    from gscad.surfaces.domain import cut

    domain = demo.domain_surface()
    c = cut(domain, Plane(z=0.0), keep="largest")  # drops the four corner "ears" above z = 0
    u0, u1, v0, v1 = domain.bounds
    grid = compass_mesh(domain, GuideCurves.geodesic(domain, ((u0 + u1) / 2, (v0 + v1) / 2), 0.0), 1.0)
    return domain, c, grid


def test_trim_by_a_cut_drops_the_pieces_the_cut_dropped(demo_cut):
    domain, c, grid = demo_cut
    assert len(c.dropped) >= 1
    by_plane, by_cut = grid.trim(Plane(z=0.0)), grid.trim(c)
    # the plane alone keeps ear nodes that touch the main piece (the bug this guards against): the
    # Cut's own classifier (OCC's IntTools_FClass2d on the dropped faces) says they are outside
    pv = by_plane.valid
    assert not np.all(c.inside(grid.uv[pv][:, 0], grid.uv[pv][:, 1]))
    kept = by_cut.valid
    assert kept.sum() > 100
    assert np.all(c.inside(grid.uv[kept][:, 0], grid.uv[kept][:, 1]))
    # nodes on the kept piece that the plane trim keeps are all still there
    both = np.zeros_like(pv)
    both[pv] = c.inside(grid.uv[pv][:, 0], grid.uv[pv][:, 1])
    assert np.array_equal(kept, both)
    assert np.all(by_cut.status[pv & ~kept] == NodeStatus.TRIMMED)
    # supports: on the plane z = 0 and on the Cut's outline (a polyline through points 0.14 m apart
    # on the exact section curve, radius > 1 m there: chord sag s²/8R < 3 mm), ordered along it
    assert len(by_cut.supports) > 20
    assert np.max(np.abs(by_cut.supports[:, 2])) < 1e-9
    assert np.max(_polyline_distance(by_cut.supports, c)) < 3e-3
    # the plane trim's supports on the ears are far from that outline
    assert np.max(_polyline_distance(by_plane.supports, c)) > 0.1
    for bar in by_cut.bars:  # support ends are the exact crossings, at most one pitch from the last node
        if bar.start_kind == "support":
            assert 0.0 <= bar.start_extra <= grid.pitch * (1 + 1e-9)
        if bar.end_kind == "support":
            assert 0.0 <= bar.end_extra <= grid.pitch * (1 + 1e-9)


def test_trim_by_a_cut_of_one_piece_equals_the_plane_trim(sphere_cut):
    # keep="all" with a single piece: Cut.inside is the side test, so the nodes are the plane's
    from gscad.surfaces.domain import cut

    grid, by_plane = sphere_cut
    by_cut = grid.trim(cut(grid.surface, Plane(point=(X_CUT, 0.0, 0.0), normal=(1.0, 0.0, 0.0))))
    assert np.array_equal(by_cut.valid, by_plane.valid)
    assert np.allclose(np.sort(by_cut.supports, axis=0), np.sort(by_plane.supports, axis=0), atol=1e-12)


class _StripesCut:
    """A Cut-like object on the plane patch: the cutting 'surface' is the stripes sin(1.5 x) > 0, and the
    kept piece is the part with x < X_DROP (the rest of the stripe x in (4pi/3, 2pi) is 'dropped', as
    the corner ears of the demo are: on the kept side but not in the kept piece)."""

    X_DROP = 5.2  # inside the stripe 4pi/3 = 4.19 < x < 2pi = 6.28

    def __init__(self, domain):
        self.domain, self.cutting = domain, _Stripes()
        self.outline_points, self.outline_part = np.zeros((0, 3)), np.zeros(0, int)

    def inside(self, u, v):
        p = self.domain.evaluate(u, v)
        return (self.cutting.signed_distance(p) >= 0) & (p[..., 0] < self.X_DROP)


def test_bars_into_a_dropped_piece_end_free_unless_they_cross(plane):
    grid = compass_mesh(plane, GuideCurves.iso(plane, middle(plane)), 0.4)
    c = _StripesCut(plane)
    tg = grid.trim(c, islands=True)
    v = grid.valid
    x = grid.nodes[..., 0]
    sd = np.sin(1.5 * x)
    expect = v & (sd > 0) & (x < c.X_DROP)
    assert np.array_equal(tg.valid, expect)
    n_free = n_support = 0
    for bar in tg.bars:
        for end, kind, extra in ((0, bar.start_kind, bar.start_extra), (-1, bar.end_kind, bar.end_extra)):
            i, j = bar.nodes[end]
            step = (-1 if end == 0 else 1) * np.eye(2, dtype=int)[bar.family]
            a, b = i + step[0], j + step[1]
            if not (0 <= a < grid.shape[0] and 0 <= b < grid.shape[1] and v[a, b]):
                assert kind == "free"  # the net itself stops there
            elif sd[a, b] <= 0:  # the next node is below the stripes: a support on sin(1.5 x) = 0
                assert kind == "support" and 0 < extra <= grid.pitch * (1 + 1e-9)
                n_support += 1
            else:  # the next node is in the dropped part of the stripe, never below it: a free end
                assert x[a, b] >= c.X_DROP and kind == "free" and extra == 0.0
                n_free += 1
    assert n_free > 3 and n_support > 10
    assert np.max(np.abs(np.sin(1.5 * tg.supports[:, 0]))) < 1e-11
    # no support in the dropped part: they are all on the zeros x = k 2pi/3 below X_DROP
    assert np.max(tg.supports[:, 0]) < c.X_DROP
