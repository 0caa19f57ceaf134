"""Tests of gscad.surfaces.domain / cutting: extend, Plane, SurfaceCut, cut (paper Figs. 15-20)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from OCP.Geom import Geom_CylindricalSurface, Geom_RectangularTrimmedSurface, Geom_SphericalSurface
from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt, gp_Pnt2d
from OCP.IntTools import IntTools_FClass2d
from OCP.TopAbs import TopAbs_IN, TopAbs_OUT

from gscad.errors import GeometryError, InputError
from gscad.surfaces import Surface
from gscad.surfaces.domain import Cut, Plane, SurfaceCut, cut, extend
from gscad.surfaces.cutting import cutting_from_dict

R = 5.0  # sphere radius used throughout, m


def sphere(radius: float = R, centre=(0.0, 0.0, 0.0)) -> Surface:
    return Surface(Geom_SphericalSurface(gp_Ax3(gp_Pnt(*centre), gp_Dir(0, 0, 1)), radius))


def bump() -> Surface:
    """A doubly curved 10 x 6 m patch, non-rational, interpolated from a grid."""
    x, y = np.linspace(0, 10, 6), np.linspace(0, 6, 5)
    X, Y = np.meshgrid(x, y, indexing="ij")
    return Surface.from_points(np.stack([X, Y, 0.05 * X**2 - 0.03 * Y**2 + 0.01 * X * Y], -1))


def saddle(a: float = 4.0, c: float = 3.0) -> Surface:
    """z = (x² − y²) / (2a) over [−c, c]², exactly, as a biquadratic Bézier patch.

    The quadratic Bézier of x² on [−c, c] has control values (c², −c², c²); a sum f(x) + g(y) has
    tensor control values f_i + g_j (partition of unity). x = −c + 2c·u, y = −c + 2c·v.
    """
    xs = np.array([-c, 0.0, c])
    fx = np.array([c * c, -c * c, c * c])
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = (fx[:, None] - fx[None, :]) / (2 * a)
    return Surface.from_poles(np.stack([X, Y, Z], -1), None, [0, 0, 0, 1, 1, 1], [0, 0, 0, 1, 1, 1], 2, 2)


# ------------------------------------------------------------------------------------ Plane
def test_plane_signed_distance_hand_values():
    p = Plane(z=2.0)
    # heights above/below z = 2, by hand
    assert p.signed_distance([1.0, 2.0, 5.0]) == pytest.approx(3.0, abs=1e-15)
    np.testing.assert_allclose(p.signed_distance([[0, 0, -1], [7, -3, 2]]), [-3.0, 0.0], atol=1e-15)
    q = Plane(point=(1.0, 0.0, 0.0), normal=(1.0, 1.0, 0.0))
    # (3,0,0) − (1,0,0) = (2,0,0); · (1,1,0)/√2 = √2 ; (0,1,0): (−1,1,0)·n = 0 ; (0,0,9): −1/√2
    np.testing.assert_allclose(q.signed_distance([[3, 0, 0], [0, 1, 0], [0, 0, 9]]),
                               [math.sqrt(2), 0.0, -1 / math.sqrt(2)], atol=1e-15)
    below = Plane(z=1.0, normal=(0, 0, -1))  # keeps the side below
    assert below.signed_distance([0, 0, 0]) == pytest.approx(1.0)
    # shapes: (..., 3) -> (...)
    assert p.signed_distance(np.zeros((4, 5, 3))).shape == (4, 5)


def test_plane_canonical_form_and_json():
    assert Plane(z=1.0) == Plane(point=(5.0, -2.0, 1.0)) == Plane(point=(0, 0, 1), normal=(0, 0, 7))
    assert Plane(z=1.0).z == 1.0 and Plane(point=(0, 0, 1), normal=(1, 0, 1)).z is None
    assert Plane().normal == (0.0, 0.0, 1.0) and Plane().point == (0.0, 0.0, 0.0)
    p = Plane(point=(1.0, 2.0, 3.0), normal=(0.2, -0.4, 1.0))
    assert cutting_from_dict(json.loads(json.dumps(p.to_dict()))) == p
    assert p.flipped().flipped() == p
    x = np.array([0.3, 7.0, -2.0])
    assert p.flipped().signed_distance(x) == pytest.approx(-p.signed_distance(x), abs=1e-14)


def test_plane_bad_input():
    with pytest.raises(InputError, match="normal"):
        Plane(point=(0, 0, 0), normal=(0, 0, 0))
    with pytest.raises(InputError, match="either"):
        Plane(z=1.0, point=(0, 0, 1))
    with pytest.raises(InputError):
        Plane(z=float("nan"))
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        Plane(z=0).signed_distance([[1.0, 2.0]])


def test_plane_face_is_on_the_plane_and_faces_the_kept_side():
    p = Plane(point=(1.0, 2.0, 3.0), normal=(0.0, 1.0, 1.0))
    face = p.to_face(size=4.0, center=(10.0, 0.0, 0.0), unit="m")
    centre = np.array(tuple(face.center()))
    assert p.signed_distance(centre) == pytest.approx(0.0, abs=1e-12)
    n = np.array(tuple(face.normal_at(face.center())))
    np.testing.assert_allclose(n, p.normal, atol=1e-12)
    assert face.area == pytest.approx(64.0, rel=1e-12)  # square of side 2 * 4 m
    # by default the face is drawn in millimetres (build123d's convention): same square, x 1000
    mm = p.to_face(size=4.0, center=(10.0, 0.0, 0.0))
    np.testing.assert_allclose(np.array(tuple(mm.center())), 1000.0 * centre, rtol=1e-12)
    assert mm.area == pytest.approx(64.0e6, rel=1e-12)  # (8000 mm)²


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=6, max_size=6), st.floats(-5, 5))
def test_plane_distance_is_affine_along_the_normal(xs, t):
    # d(x + t n) = d(x) + t for a unit normal n: the definition of a signed distance to a plane
    n = np.array(xs[:3])
    if np.linalg.norm(n) < 1e-3:
        n = np.array([0.0, 0.0, 1.0])
    p = Plane(point=(1.0, -1.0, 0.5), normal=n)
    x = np.array(xs[3:])
    moved = x + t * np.asarray(p.normal)
    assert p.signed_distance(moved) == pytest.approx(p.signed_distance(x) + t, abs=1e-12)


# ------------------------------------------------------------------------------------ extend
def _iso_arc(srf, a, b, v, along="u", n=400):
    t = np.linspace(a, b, n)
    pts = srf.evaluate(t, np.full_like(t, v)) if along == "u" else srf.evaluate(np.full_like(t, v), t)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=-1).sum())


def test_extend_keeps_the_original_and_joins_it_g1():
    s, d = bump(), 1.5
    e = extend(s, d)
    u0, u1, v0, v1 = s.bounds
    E0, E1, F0, F1 = e.bounds
    assert E0 < u0 and E1 > u1 and F0 < v0 and F1 > v1
    # 1. every point of the original lies on the extension (independent closest-point search) ...
    uu, vv = s.sample_grid(17, 13)
    pts = s.evaluate(uu, vv)
    _, near = e.closest_point(pts)
    assert np.max(np.linalg.norm(near - pts, axis=-1)) < 1e-7
    # ... and at the same parameters (ExtendFace keeps the original parametrisation)
    assert np.max(np.abs(e.evaluate(uu, vv) - pts)) < 1e-9
    # 2. G1 across each old edge: normals one-sided at ± δ agree to O(δ); a crease would give O(1)
    delta = 1e-8
    t = np.linspace(0.02, 0.98, 9)
    for fixed, inward in ((u0, +1), (u1, -1)):
        vs = v0 + (v1 - v0) * t
        n_in = e.normal(np.full_like(vs, fixed + inward * delta), vs)
        n_out = e.normal(np.full_like(vs, fixed - inward * delta), vs)
        assert np.max(np.linalg.norm(n_in - n_out, axis=-1)) < 1e-6
        # and the old surface's own normal on its edge
        uf = np.full_like(vs, fixed)
        np.testing.assert_allclose(e.normal(uf, vs), s.normal(uf, vs), atol=1e-9)
    for fixed, inward in ((v0, +1), (v1, -1)):
        us = u0 + (u1 - u0) * t
        n_in = e.normal(us, np.full_like(us, fixed + inward * delta))
        n_out = e.normal(us, np.full_like(us, fixed - inward * delta))
        assert np.max(np.linalg.norm(n_in - n_out, axis=-1)) < 1e-6
    # 3. the band added is `distance` wide: arc length of the iso-curves beyond each old edge
    #    (ExtendSurfByLength's definition: the extension's chord length is the asked length)
    for v in v0 + (v1 - v0) * t:
        assert _iso_arc(e, u1, E1, v) == pytest.approx(d, rel=1e-3)
        assert _iso_arc(e, E0, u0, v) == pytest.approx(d, rel=1e-3)
    for u in u0 + (u1 - u0) * t:
        assert _iso_arc(e, v1, F1, u, along="v") == pytest.approx(d, rel=1e-3)
        assert _iso_arc(e, F0, v0, u, along="v") == pytest.approx(d, rel=1e-3)


def test_extend_only_the_chosen_sides():
    s = bump()
    e = extend(s, 2.0, sides=("umax", "vmin"))
    (u0, u1, v0, v1), (E0, E1, F0, F1) = s.bounds, e.bounds
    assert E0 == pytest.approx(u0, abs=1e-12) and F1 == pytest.approx(v1, abs=1e-12)
    assert E1 > u1 and F0 < v0
    e1 = extend(s, 2.0, sides="vmax")
    assert e1.bounds[:3] == pytest.approx(s.bounds[:3], abs=1e-12) and e1.bounds[3] > v1


def test_extend_rational_spherical_patch():
    # a rational patch of a sphere stays exact on its original range; the band leaves the sphere
    # tangentially (G1), so points just beyond the edge are at distance R + O(h²) from the centre
    patch = Surface(Geom_RectangularTrimmedSurface(
        Geom_SphericalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), R), 0.3, 2.0, 0.1, 1.2))
    e = extend(patch, 1.0)
    assert e.is_rational
    uu, vv = patch.sample_grid(11, 11)
    _, near = e.closest_point(patch.evaluate(uu, vv))
    assert np.max(np.abs(np.linalg.norm(near, axis=-1) - R)) < 1e-7
    u0, u1, v0, v1 = patch.bounds
    vs = np.linspace(v0 + 0.1, v1 - 0.1, 5)
    delta = 1e-8
    n_in = e.normal(np.full_like(vs, u1 - delta), vs)
    n_out = e.normal(np.full_like(vs, u1 + delta), vs)
    assert np.max(np.linalg.norm(n_in - n_out, axis=-1)) < 1e-6


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "two"])
def test_extend_distance_must_be_positive(bad):
    with pytest.raises(InputError, match="must be"):
        extend(bump(), bad)


def test_extend_bad_sides():
    with pytest.raises(InputError, match="unknown side"):
        extend(bump(), 1.0, sides=("top",))
    with pytest.raises(InputError, match="empty"):
        extend(bump(), 1.0, sides=())
    with pytest.raises(InputError):
        extend("not a surface", 1.0)


def test_extend_closed_direction():
    # a cylinder of radius 2 over the full turn: closed in u, so only v can be extended
    cyl = Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 2.0)
    s = Surface(Geom_RectangularTrimmedSurface(cyl, 0.0, 2 * math.pi, 0.0, 3.0))
    with pytest.raises(InputError, match="closed in u"):
        extend(s, 1.0)
    with pytest.warns(UserWarning, match="closed in u"):
        e = extend(s, 1.0, on_closed="skip")
    assert e.bounds[0] == pytest.approx(0.0) and e.bounds[1] == pytest.approx(2 * math.pi)
    # a straight ruling extends straight: the band stays on the cylinder, z from −1 to 4
    uu, vv = e.sample_grid(25, 25)
    p = e.evaluate(uu, vv)
    assert np.max(np.abs(np.hypot(p[..., 0], p[..., 1]) - 2.0)) < 1e-9
    assert p[..., 2].min() == pytest.approx(-1.0, abs=1e-9)
    assert p[..., 2].max() == pytest.approx(4.0, abs=1e-9)
    e2 = extend(s, 1.0, sides=("vmin",))
    assert e2.evaluate(0.0, e2.bounds[2])[2] == pytest.approx(-1.0, abs=1e-9)
    # a whole sphere: u closed and both v edges are poles
    with pytest.raises(InputError, match="pole"):
        extend(sphere(), 1.0, sides=("vmax",))
    with pytest.warns(UserWarning), pytest.raises(InputError, match="no side"):
        extend(sphere(), 1.0, on_closed="skip")


# ------------------------------------------------------------------------------------ cut
@pytest.mark.parametrize("h", [-3.5, 1.3, 4.2])
def test_sphere_cut_by_horizontal_plane(h):
    s = sphere()
    c = cut(s, Plane(z=h))
    assert isinstance(c, Cut)
    r = math.sqrt(R * R - h * h)
    p = c.outline_points
    # the section of a sphere by z = h is the circle of radius √(R² − h²) at height h
    assert len(p) > 50
    assert np.max(np.abs(np.hypot(p[:, 0], p[:, 1]) - r)) < 1e-7
    assert np.max(np.abs(p[:, 2] - h)) < 1e-7
    # outline_uv are the points' parameters on the domain
    assert np.max(np.abs(s.evaluate(c.outline_uv[:, 0], c.outline_uv[:, 1]) - p)) < 1e-9
    # one closed loop, run counter-clockwise about +z, its points in order around the circle
    assert c.outline_closed.tolist() == [True] and set(c.outline_part.tolist()) == {0}
    assert not c.reaches_domain_boundary and "closed" in repr(c)
    angle = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    assert np.all(np.diff(angle) > 0) and angle[-1] - angle[0] == pytest.approx(2 * math.pi, abs=0.1)
    assert c.outline_length == pytest.approx(2 * math.pi * r, rel=1e-3)
    # the OCC section edges lie on the same circle (to their tolerance)
    pts = np.array([tuple(e.position_at(t)) for e in c.outline_edges for t in np.linspace(0, 1, 21)])
    assert np.max(np.abs(np.hypot(pts[:, 0], pts[:, 1]) - r)) < max(c.outline_tolerance, 1e-7)
    # the area of a spherical cap of height R − h is 2πR(R − h) (Archimedes)
    cap = 2 * math.pi * R * (R - h)
    assert c.area == pytest.approx(cap, rel=1e-8)
    # build123d's Face.area integrates with OCC's default (coarse) precision: ~2e-4 here
    assert c.face.area == pytest.approx(cap, rel=1e-3)
    # the other side keeps the rest of the sphere
    assert cut(s, Plane(z=h, normal=(0, 0, -1))).area == pytest.approx(4 * math.pi * R * R - cap, rel=1e-8)


def test_inside_matches_occ_face_classification():
    # independent check of the vectorised side test: OCC's 2D classifier on the kept trimmed face
    s, h = sphere(), 1.3
    c = cut(s, Plane(z=h))
    u0, u1, v0, v1 = s.bounds
    uu, vv = np.meshgrid(np.linspace(u0 + 0.01, u1 - 0.01, 23), np.linspace(v0 + 0.01, v1 - 0.01, 31),
                         indexing="ij")
    inside = c.inside(uu, vv)
    assert inside.shape == uu.shape and inside.any() and not inside.all()
    classifier = IntTools_FClass2d(c.face.wrapped, 1e-9)
    sd = c.signed_distance(uu, vv)
    for a, b, ins, dist in zip(uu.ravel(), vv.ravel(), inside.ravel(), sd.ravel()):
        if abs(dist) < 1e-6:
            continue
        state = classifier.Perform(gp_Pnt2d(float(a), float(b)))
        assert state == (TopAbs_IN if ins else TopAbs_OUT)


def test_surface_cut_agrees_with_plane():
    # a planar B-spline on z = 1 + 0.3x − 0.2y, larger than the sphere: its normal Su × Sv is
    # (−0.3, 0.2, 1)/|·| since u runs along x and v along y
    xs = np.linspace(-9, 9, 4)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    flat = Surface.from_points(np.stack([X, Y, 1 + 0.3 * X - 0.2 * Y], -1))
    plane = Plane(point=(0, 0, 1), normal=(-0.3, 0.2, 1.0))
    sc = SurfaceCut(flat)
    rng = np.random.default_rng(7)
    pts = rng.uniform(-12, 12, (200, 3))  # some beyond the patch: tangent-plane continuation
    np.testing.assert_allclose(sc.signed_distance(pts), plane.signed_distance(pts), atol=1e-9)
    np.testing.assert_allclose(sc.flipped().signed_distance(pts), -plane.signed_distance(pts), atol=1e-9)
    s = sphere()
    a, b = cut(s, sc), cut(s, plane)
    assert a.area == pytest.approx(b.area, rel=1e-7)
    # the section of a sphere by a plane at distance d from its centre: circle of radius √(R² − d²)
    d = plane.signed_distance([0, 0, 0])
    for c in (a, b):
        p = c.outline_points
        assert np.max(np.abs(np.linalg.norm(p, axis=-1) - R)) < 1e-7
        assert np.max(np.abs(plane.signed_distance(p))) < 1e-7
        centre = -d * np.asarray(plane.normal)
        assert np.max(np.abs(np.linalg.norm(p - centre, axis=-1) - math.sqrt(R * R - d * d))) < 1e-7
    # the cap area 2πR(R + d) (d < 0: the centre is below the plane, at distance |d|)
    assert a.area == pytest.approx(2 * math.pi * R * (R + d), rel=1e-8)
    flipped = cut(s, SurfaceCut(flat, flip=True))
    assert flipped.area + a.area == pytest.approx(4 * math.pi * R * R, rel=1e-8)
    # a Surface passed directly is a SurfaceCut keeping the side of its normal
    assert cut(s, flat).area == pytest.approx(a.area, rel=1e-9)
    assert cutting_from_dict(json.loads(json.dumps(sc.to_dict()))).signed_distance(pts[:5]) == \
        pytest.approx(sc.signed_distance(pts[:5]), abs=1e-12)


def test_saddle_cut_keeps_two_pieces():
    # z = (x² − y²)/(2a) ≥ h on [−3, 3]²: two lobes around ±x, bounded by the hyperbola
    # x² − y² = 2ah
    a, c, h = 4.0, 3.0, 0.5
    s = saddle(a, c)
    res = cut(s, Plane(z=h))
    assert len(res.faces) == 2 and len(res.face.faces()) == 2  # a Compound of the two lobes
    assert res.outline_closed.tolist() == [False, False] and res.reaches_domain_boundary
    # each open branch of the hyperbola ends on the square's edge |x| = c, at |y| = √(c² − 2ah)
    for k in (0, 1):
        q = res.outline_points[res.outline_part == k][[0, -1]]
        np.testing.assert_allclose(np.abs(q[:, 0]), c, atol=1e-9)
        np.testing.assert_allclose(np.abs(q[:, 1]), math.sqrt(c * c - 2 * a * h), atol=1e-9)
        assert q[0, 1] * q[1, 1] < 0  # from one side of the axis to the other
    p, uv = res.outline_points, res.outline_uv
    assert np.max(np.abs(p[:, 0] ** 2 - p[:, 1] ** 2 - 2 * a * h)) < 1e-7
    assert np.max(np.abs(p[:, 2] - h)) < 1e-7
    # the Bézier parametrisation is x = −c + 2c u, y = −c + 2c v
    np.testing.assert_allclose(p[:, 0], -c + 2 * c * uv[:, 0], atol=1e-9)
    np.testing.assert_allclose(p[:, 1], -c + 2 * c * uv[:, 1], atol=1e-9)
    # area by an independent quadrature: ∫∫ √(1 + (x/a)² + (y/a)²) over the lobes (scipy)
    from scipy.integrate import quad

    def strip(x):
        ymax = min(c, math.sqrt(max(x * x - 2 * a * h, 0.0)))
        return quad(lambda y: math.sqrt(1 + (x / a) ** 2 + (y / a) ** 2), -ymax, ymax, epsabs=1e-12)[0]

    x0 = math.sqrt(2 * a * h)
    lobe = quad(strip, x0, c, epsabs=1e-11, limit=200)[0]
    assert res.area == pytest.approx(2 * lobe, rel=1e-8)
    assert sum(f.area for f in res.faces) == pytest.approx(2 * lobe, rel=1e-3)  # coarse OCC default


def test_crossing_of_uv_segments():
    # on the saddle, the segment v = const from u = 0.5 to 1 crosses z = h at x = √(2ah + y²):
    # u = (x + c) / (2c) (the Bézier parametrisation)
    a, c, h = 4.0, 3.0, 0.5
    res = cut(saddle(a, c), Plane(z=h))
    y = np.linspace(-2.0, 2.0, 7)
    v = (y + c) / (2 * c)
    uv0 = np.stack([np.full_like(v, 0.5), v], -1)
    uv1 = np.stack([np.ones_like(v), v], -1)
    t, uv, xyz = res.crossing(uv0, uv1)
    assert t.shape == (7,) and uv.shape == (7, 2) and xyz.shape == (7, 3)
    np.testing.assert_allclose(uv[:, 0], (np.sqrt(2 * a * h + y * y) + c) / (2 * c), atol=1e-11)
    np.testing.assert_allclose(xyz[:, 2], h, atol=1e-10)
    np.testing.assert_allclose(t, (uv[:, 0] - 0.5) / 0.5, atol=1e-14)
    # segments that stay on one side have no crossing
    assert np.all(np.isnan(res.crossing(uv0, uv0 + [0.1, 0.0])[0]))
    with pytest.raises(InputError, match=r"\(\.\.\., 2\)"):
        res.crossing(np.zeros(3), np.ones(3))


def dome(a: float = 6.0, b: float = 4.0, H: float = 3.0) -> Surface:
    """z = H (1 − x²/a²)(1 − y²/b²) over [−a, a] × [−b, b], exactly, as a biquadratic Bézier patch.

    Its whole boundary lies on z = 0. The Bézier of 1 − x²/a² on [−a, a] has control values (0, 2, 0).
    """
    f = np.array([0.0, 2.0, 0.0])
    X, Y = np.meshgrid([-a, 0.0, a], [-b, 0.0, b], indexing="ij")
    return Surface.from_poles(np.stack([X, Y, H * f[:, None] * f[None, :]], -1), None,
                              [0, 0, 0, 1, 1, 1], [0, 0, 0, 1, 1, 1], 2, 2)


def test_dome_on_the_ground_keep_largest():
    # Extending a surface whose boundary lies on the ground lifts its corners above it: near the
    # corner (a + s, b + t) z ≈ 4H s t / (ab) > 0. cut keeps those four "ears" with keep="all" and
    # only the dome with keep="largest" (or with a (u, v) seed inside it).
    a, b, H = 6.0, 4.0, 3.0
    s = dome(a, b, H)
    d = extend(s, 1.5)
    every = cut(d, Plane(z=0.0))
    assert len(every.faces) == 5 and every.reaches_domain_boundary
    from scipy.integrate import dblquad

    def da(y, x):  # area element √(1 + z_x² + z_y²) of the dome
        zx = H * (-2 * x / a**2) * (1 - y * y / b**2)
        zy = H * (1 - x * x / a**2) * (-2 * y / b**2)
        return math.sqrt(1 + zx * zx + zy * zy)

    area = dblquad(da, -a, a, -b, b, epsabs=1e-10)[0]  # independent quadrature of the dome
    corner = (d.bounds[0] + 0.01, d.bounds[2] + 0.01)  # in the (u, v) corner of the extension
    assert every.inside(*corner) and every.area > area + 4 * 1.0
    for keep in ("largest", (0.5, 0.5)):
        c = cut(d, Plane(z=0.0), keep=keep)
        assert len(c.faces) == 1 and c.area == pytest.approx(area, rel=1e-8)
        # the support outline is the rectangle |x| = a or |y| = b: one closed loop of length 4(a + b)
        assert c.outline_closed.tolist() == [True] and not c.reaches_domain_boundary
        p = c.outline_points
        off = np.minimum(np.abs(np.abs(p[:, 0]) - a), np.abs(np.abs(p[:, 1]) - b))
        assert np.max(off) < 1e-6  # the two branches cross at the corners: ~1e-7 there, 0 elsewhere
        assert np.max(np.abs(p[:, 2])) < 1e-9
        assert c.outline_length == pytest.approx(4 * (a + b), rel=1e-6)
        # inside() now excludes the ears, though they are on the kept side of the plane
        assert c.signed_distance(*corner) > 0 and not c.inside(*corner) and c.inside(0.5, 0.5)
        np.testing.assert_array_equal(c.inside(np.array([0.5, corner[0]]), np.array([0.5, corner[1]])),
                                      [True, False])
        assert len(c.dropped) == 4
        # on a grid over the whole domain, inside() agrees with OCC's classifier on the kept face
        uu, vv = np.meshgrid(np.linspace(*d.bounds[:2], 41), np.linspace(*d.bounds[2:], 37), indexing="ij")
        inside, sd = c.inside(uu, vv), c.signed_distance(uu, vv)
        classifier = IntTools_FClass2d(c.face.wrapped, 1e-9)
        for uvw, ins in zip(np.stack([uu, vv, sd], -1).reshape(-1, 3), inside.ravel()):
            if abs(uvw[2]) > 1e-6:
                state = classifier.Perform(gp_Pnt2d(float(uvw[0]), float(uvw[1])))
                assert (state == TopAbs_IN) == ins
    with pytest.raises(GeometryError, match="not in any kept piece"):
        cut(d, Plane(z=0.0), keep=(0.5, -0.05))  # below the ground, between two ears
    with pytest.raises(InputError, match="keep"):
        cut(d, Plane(z=0.0), keep="biggest")
    back = Cut.from_dict(json.loads(json.dumps(cut(d, Plane(z=0.0), keep=(0.5, 0.5)).to_dict())))
    assert back.keep == (0.5, 0.5) and back.area == pytest.approx(area, rel=1e-8)


_CUT_WITHOUT_BUILD123D = """
import sys
import numpy as np
from gscad.surfaces import Plane, Surface, cut, extend
x, y = np.meshgrid(np.linspace(-6, 6, 7), np.linspace(-4, 4, 6), indexing="ij")
srf = Surface.from_points(np.stack([x, y, 3 * (1 - (x / 6) ** 2) * (1 - (y / 4) ** 2)], -1))
c = cut(extend(srf, 1.5), Plane(z=0.0), keep="largest")
print(len(c.face_shapes), len(c.dropped_shapes), "build123d" in sys.modules)
"""


def test_cut_builds_build123d_objects_only_when_asked():
    # the domain stage does not pay build123d's import (seconds): in a fresh interpreter a cut
    # leaves it unimported; its build123d Faces and Edges wrap the very OCC shapes the Cut keeps
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _CUT_WITHOUT_BUILD123D], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["1", "4", "False"]  # the dome kept, its four corner ears dropped
    d = extend(dome(6.0, 4.0, 3.0), 1.5)
    c = cut(d, Plane(z=0.0), keep="largest")
    assert c.face is c.faces[0] and c.face.wrapped.IsSame(c.face_shapes[0])
    assert len(c.outline_edges) == len(c.edge_shapes) >= 1
    assert all(e.wrapped.IsSame(s) for e, s in zip(c.outline_edges, c.edge_shapes))
    assert len(c.dropped) == len(c.dropped_shapes) == 4
    assert all(f.wrapped.IsSame(s) for f, s in zip(c.dropped, c.dropped_shapes))
    assert c.face.area == pytest.approx(c.area, rel=1e-3)  # build123d's own (coarse) area of the kept face


def test_dome_cut_by_a_vertical_cylinder():
    # kept: the part of the dome inside the cylinder x² + y² = r² (its normal Su × Sv points
    # outwards, so flip=True). The cylinder's seam is at the angle 0.3, where Surface.closest_point
    # clamps at the bounds: SurfaceCut continues the search across the seam.
    a, b, H, r, seam = 6.0, 4.0, 3.0, 3.0, 0.3
    axes = gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1), gp_Dir(math.cos(seam), math.sin(seam), 0))
    cyl = Surface(Geom_RectangularTrimmedSurface(Geom_CylindricalSurface(axes, r),
                                                 0.0, 2 * math.pi, -1.0, 5.0))  # floats: see OCC overloads
    sc = SurfaceCut(cyl, flip=True)
    # signed distance to a cylinder: r − ρ, on both sides of the seam too
    angles = np.array([0.0, 1.0, seam - 1e-4, seam, seam + 1e-4, 4.0])
    for rho in (0.5, 2.5, 3.5, 7.0):
        pts = np.stack([rho * np.cos(angles), rho * np.sin(angles), np.linspace(0.0, 4.0, 6)], -1)
        np.testing.assert_allclose(sc.signed_distance(pts), r - rho, atol=1e-9)
    c = cut(dome(a, b, H), sc)
    p = c.outline_points
    assert c.outline_closed.tolist() == [True]
    assert np.max(np.abs(np.hypot(p[:, 0], p[:, 1]) - r)) < 1e-7
    assert np.max(np.abs(p[:, 2] - H * (1 - p[:, 0] ** 2 / a**2) * (1 - p[:, 1] ** 2 / b**2))) < 1e-9
    from scipy.integrate import dblquad

    def da(rho, th):  # polar area element of the dome
        x, y = rho * math.cos(th), rho * math.sin(th)
        zx, zy = H * (-2 * x / a**2) * (1 - y * y / b**2), H * (1 - x * x / a**2) * (-2 * y / b**2)
        return rho * math.sqrt(1 + zx * zx + zy * zy)

    assert c.area == pytest.approx(dblquad(da, 0, 2 * math.pi, 0, r, epsabs=1e-11)[0], rel=1e-7)


def test_cut_json_round_trip():
    c = cut(bump(), Plane(z=1.0))
    back = Cut.from_dict(json.loads(json.dumps(c.to_dict())))
    assert back.area == pytest.approx(c.area, rel=1e-12)
    np.testing.assert_allclose(back.outline_points, c.outline_points, atol=1e-12)


def test_plane_that_misses_the_surface():
    s = sphere()
    with pytest.raises(GeometryError, match=r"misses the surface.*nothing is kept.*z = -5 and z = 5") as missed:
        cut(s, Plane(z=6.0))
    assert "touches" not in str(missed.value)  # 1 m above the sphere: it does not touch it
    with pytest.raises(GeometryError, match=r"nothing is cut away.*z = -5 and z = 5"):
        cut(s, Plane(z=-6.0))
    with pytest.raises(GeometryError, match=r"signed distances .* range from"):
        cut(s, Plane(point=(10, 0, 0), normal=(1, 1, 0)))
    # a plane through the edge of an unextended surface only touches it
    with pytest.raises(GeometryError, match=r"only touches the surface.*z = 0 and z = 3 m.*extend"):
        cut(dome(), Plane(z=0.0))
    # a cutting surface that does not reach the domain
    xs = np.linspace(-2, 2, 4)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    high = Surface.from_points(np.stack([X, Y, np.full_like(X, 8.0)], -1))
    with pytest.raises(GeometryError, match="misses"):
        cut(s, high)
    with pytest.raises(InputError):
        cut(s, "z = 0")
    with pytest.raises(InputError, match="spacing"):
        cut(s, Plane(z=0.0), spacing=0.0)
