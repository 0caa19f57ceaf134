"""The Surface class against OpenCascade's own routines (D2, SLProps, ProjectPointOnSurf) and closed forms."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from OCP.BRepGProp import BRepGProp
from OCP.Geom import (
    Geom_CylindricalSurface,
    Geom_Plane,
    Geom_RectangularTrimmedSurface,
    Geom_SphericalSurface,
    Geom_ToroidalSurface,
)
from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
from OCP.GeomLProp import GeomLProp_SLProps
from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt, gp_Vec
from OCP.GProp import GProp_GProps

from gscad import _occ
from gscad.errors import GeometryError, InputError
from gscad.surfaces.surface import Surface

AX = gp_Ax3(gp_Pnt(0.0, 0.0, 0.0), gp_Dir(0.0, 0.0, 1.0))


def freeform() -> Surface:
    """Degree 3 x 2, non-uniform knots with a double knot (C1 line), random wavy poles, 8 x 6."""
    rng = np.random.default_rng(7)
    x, y = np.meshgrid(np.linspace(0, 14, 8), np.linspace(0, 9, 6), indexing="ij")
    z = 2 * np.sin(x / 4) * np.cos(y / 3) + rng.normal(scale=0.3, size=x.shape)
    poles = np.stack([x + rng.normal(scale=0.2, size=x.shape), y, z], -1)
    uk = [0, 0, 0, 0, 0.2, 0.5, 0.5, 0.8, 1, 1, 1, 1]
    vk = [0, 0, 0, 0.1, 0.45, 0.7, 1, 1, 1]
    return Surface.from_poles(poles, None, uk, vk, 3, 2)


def nurbs() -> Surface:
    """The freeform net with non-uniform positive weights: a rational surface."""
    f = freeform()
    w = np.random.default_rng(8).uniform(0.5, 2.0, size=f.poles.shape[:2])
    return f.with_poles(f.poles, w)


def torus() -> Surface:
    return Surface(Geom_ToroidalSurface(AX, 5.0, 1.5))


SURFACES = {"freeform": freeform, "nurbs": nurbs, "torus": torus}


def random_uv(srf: Surface, n: int, seed: int = 0, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    u0, u1, v0, v1 = srf.bounds
    rng = np.random.default_rng(seed)
    du, dv = margin * (u1 - u0), margin * (v1 - v0)
    return rng.uniform(u0 - du, u1 + du, n), rng.uniform(v0 - dv, v1 + dv, n)


def occ_d2(srf: Surface, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """OCC's D2 at each point: (n, 6, 3) = P, Su, Sv, Suu, Svv, Suv."""
    s = srf.occ
    out = np.empty((len(u), 6, 3))
    for k, (a, b) in enumerate(zip(u, v)):
        p, du, dv, duu, dvv, duv = gp_Pnt(), gp_Vec(), gp_Vec(), gp_Vec(), gp_Vec(), gp_Vec()
        s.D2(float(a), float(b), p, du, dv, duu, dvv, duv)
        out[k] = [p.Coord(), du.Coord(), dv.Coord(), duu.Coord(), dvv.Coord(), duv.Coord()]
    return out


@pytest.mark.parametrize("name", list(SURFACES))
def test_evaluation_equals_occ_d2(name):
    srf = SURFACES[name]()
    u, v = random_uv(srf, 400, seed=1)
    ref = occ_d2(srf, u, v)
    d = srf.derivatives(u, v, 2)
    ours = np.stack([d[:, 0, 0], d[:, 1, 0], d[:, 0, 1], d[:, 2, 0], d[:, 0, 2], d[:, 1, 1]], 1)
    for k, label in enumerate(["P", "Su", "Sv", "Suu", "Svv", "Suv"]):
        scale = np.abs(ref[:, k]).max()
        err = np.abs(ours[:, k] - ref[:, k]).max() / scale
        assert err <= 1e-12, f"{label}: relative error {err:.2e}"
    # terms with k + l > order are zero, and lower orders agree with the order-2 evaluation
    assert not d[:, 1, 2].any() and not d[:, 2, 1].any() and not d[:, 2, 2].any()
    # evaluate (Horner's rule, its own kernel) gives OCC's points too
    pts = srf.evaluate(u, v)
    assert np.abs(pts - ref[:, 0]).max() <= 1e-12 * np.abs(ref[:, 0]).max()
    assert srf.evaluate(u.reshape(20, 20), v.reshape(20, 20)).shape == (20, 20, 3)
    np.testing.assert_allclose(
        srf.derivatives(u, v, 1)[:, 1, 0], d[:, 1, 0], rtol=0, atol=1e-13 * np.abs(d[:, 1, 0]).max()
    )


@pytest.mark.parametrize("name", ["freeform", "nurbs"])
def test_extrapolation_outside_the_bounds_follows_occ(name):
    srf = SURFACES[name]()
    u, v = random_uv(srf, 60, seed=2, margin=0.1)
    ref = occ_d2(srf, u, v)
    ours = srf.derivatives(u, v, 1)
    scale = np.abs(ref[:, 0]).max()
    np.testing.assert_allclose(ours[:, 0, 0], ref[:, 0], atol=1e-12 * scale)
    np.testing.assert_allclose(srf.evaluate(u, v), ref[:, 0], atol=1e-12 * scale)
    assert (~srf.contains(u, v)).sum() > 10  # really outside
    # exactly on the knots (span boundaries of the graded knot vectors, double knot included)
    ku, kv = np.meshgrid(np.unique(srf.uknots), np.unique(srf.vknots), indexing="ij")
    ref = occ_d2(srf, ku.ravel(), kv.ravel())
    np.testing.assert_allclose(srf.evaluate(ku.ravel(), kv.ravel()), ref[:, 0], atol=1e-12 * scale)
    np.testing.assert_allclose(srf.derivatives(ku.ravel(), kv.ravel(), 2)[:, 2, 0], ref[:, 3],
                               atol=1e-11 * np.abs(ref[:, 3]).max())


def test_shapes_broadcast():
    srf = freeform()
    uu, vv = srf.sample_grid(7, 5)
    assert uu.shape == (7, 5) and uu[0, 0] == 0.0 and vv[-1, -1] == 1.0
    assert srf.evaluate(uu, vv).shape == (7, 5, 3)
    assert srf.derivatives(uu, 0.3, 2).shape == (7, 5, 3, 3, 3)
    assert srf.evaluate(0.2, 0.3).shape == (3,)
    assert srf.normal(uu[:, :1], vv[:1, :]).shape == (7, 5, 3)


@pytest.mark.parametrize("name", list(SURFACES))
def test_normal_equals_occ(name):
    srf = SURFACES[name]()
    u, v = random_uv(srf, 100, seed=3)
    s = srf.occ
    ref = []
    for a, b in zip(u, v):
        props = GeomLProp_SLProps(s, float(a), float(b), 1, 1e-9)
        assert props.IsNormalDefined()
        ref.append(props.Normal().Coord())
    np.testing.assert_allclose(srf.normal(u, v), np.array(ref), atol=1e-12)


@pytest.mark.parametrize("name", list(SURFACES))
def test_principal_curvatures_equal_occ(name):
    srf = SURFACES[name]()
    u, v = random_uv(srf, 150, seed=4)
    c = srf.principal_curvatures(u, v)
    ref = _occ.curvatures_at(srf.occ, np.stack([u, v], -1))
    scale = np.abs(ref).max()
    np.testing.assert_allclose(c.kmax, ref[:, 0], atol=1e-10 * scale)
    np.testing.assert_allclose(c.kmin, ref[:, 1], atol=1e-10 * scale)
    # directions: unit, tangent, orthogonal, and OCC's up to sign where the curvatures differ
    s = srf.occ
    for k in range(0, 150, 10):
        props = GeomLProp_SLProps(s, float(u[k]), float(v[k]), 2, 1e-9)
        assert props.IsCurvatureDefined()
        dmax, dmin = gp_Dir(), gp_Dir()
        props.CurvatureDirections(dmax, dmin)
        if c.kmax[k] - c.kmin[k] > 1e-6 * scale:
            assert abs(np.dot(c.dmax[k], dmax.Coord())) == pytest.approx(1.0, abs=1e-8)
            assert abs(np.dot(c.dmin[k], dmin.Coord())) == pytest.approx(1.0, abs=1e-8)
    np.testing.assert_allclose(np.linalg.norm(c.dmax, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", c.dmax, c.dmin), 0.0, atol=1e-10)
    np.testing.assert_allclose(np.einsum("ij,ij->i", c.dmax, c.normal), 0.0, atol=1e-12)
    np.testing.assert_allclose(c.gaussian, ref[:, 0] * ref[:, 1], atol=1e-10 * scale**2)


def test_curvature_properties_on_a_sphere():
    srf = Surface(Geom_SphericalSurface(AX, 4.0))
    c = srf.principal_curvatures(np.array([0.3, 2.0]), np.array([0.2, -0.9]))
    np.testing.assert_allclose(c.gaussian, 1 / 16, rtol=1e-12)
    np.testing.assert_allclose(c.mean, -1 / 4, rtol=1e-12)  # outward normal: bends away
    np.testing.assert_allclose(c.min_radius, 4.0, rtol=1e-12)


def test_area_converges_to_occ_on_a_nurbs():
    srf = nurbs()
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(srf.to_topods(), props, 1e-10)
    converged = srf.area(samples_per_span=32)
    assert srf.area(samples_per_span=16) == pytest.approx(converged, rel=1e-12)
    assert converged == pytest.approx(props.Mass(), rel=5e-7)  # OCC's own integral is good to ~1e-7
    assert srf.area() == pytest.approx(converged, rel=2e-6)  # default 8 Gauss points a span


def test_area_closed_forms():
    sphere = Surface(Geom_SphericalSurface(AX, 4.0))
    assert sphere.area() == pytest.approx(4 * math.pi * 16, rel=1e-8)  # Gauss, 8 points a span
    cyl = Surface(
        Geom_RectangularTrimmedSurface(Geom_CylindricalSurface(AX, 2.0), 0.0, 2 * math.pi, 0.0, 3.0)
    )
    assert cyl.area() == pytest.approx(2 * math.pi * 2.0 * 3.0, rel=1e-8)
    tor = torus()
    assert tor.area() == pytest.approx(4 * math.pi**2 * 5.0 * 1.5, rel=1e-8)
    rect = Surface.from_poles(
        np.array([[[0, 0, 0], [0, 3, 0]], [[2, 0, 0], [2, 3, 0]]], float), udegree=1, vdegree=1
    )
    assert rect.area() == pytest.approx(6.0, rel=1e-14)


@pytest.mark.parametrize("name", ["freeform", "nurbs", "torus"])
def test_closest_point_equals_occ_projection(name):
    srf = SURFACES[name]()
    u, v = random_uv(srf, 40, seed=5)
    u0, u1, v0, v1 = srf.bounds
    keep = (
        (u > u0 + 0.05 * (u1 - u0))
        & (u < u1 - 0.05 * (u1 - u0))
        & (v > v0 + 0.05 * (v1 - v0))
        & (v < v1 - 0.05 * (v1 - v0))
    )
    u, v = u[keep], v[keep]
    # points off the surface along the normal, less than the radii of curvature: a unique foot
    offset = np.random.default_rng(6).uniform(-0.3, 0.3, len(u))
    pts = srf.evaluate(u, v) + offset[:, None] * srf.normal(u, v)
    uv, near = srf.closest_point(pts)
    s = srf.occ
    for k, p in enumerate(pts):
        proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*p), s)
        assert proj.NbPoints() >= 1
        dist = np.linalg.norm(near[k] - p)
        assert dist == pytest.approx(proj.LowerDistance(), abs=1e-9)
        assert dist == pytest.approx(abs(offset[k]), abs=1e-9)
        np.testing.assert_allclose(uv[k], proj.LowerDistanceParameters(), atol=1e-7)
    np.testing.assert_allclose(srf.evaluate(uv[:, 0], uv[:, 1]), near, atol=1e-12)


def test_closest_point_clamps_to_the_bounds():
    srf = freeform()
    corner = srf.evaluate(1.0, 1.0)
    uv, near = srf.closest_point(corner + np.array([5.0, 5.0, 0.0]))
    np.testing.assert_allclose(uv, [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(near, corner, atol=1e-12)
    uv, near = srf.closest_point(np.zeros((2, 3, 3)))
    assert uv.shape == (2, 3, 2) and near.shape == (2, 3, 3)


def test_with_pole_sculpts_like_occ_set_pole():
    srf = nurbs()
    delta = np.array([0.1, -0.2, 0.7])
    i, j = 3, 2
    new = srf.with_pole(i, j, srf.poles[i, j] + delta)
    assert new is not srf
    assert not np.array_equal(new.poles, srf.poles)
    assert np.array_equal(
        np.delete(new.poles.reshape(-1, 3), i * 6 + j, 0), np.delete(srf.poles.reshape(-1, 3), i * 6 + j, 0)
    )
    ref = srf.occ
    ref.SetPole(i + 1, j + 1, gp_Pnt(*(srf.poles[i, j] + delta)))
    u, v = random_uv(srf, 50, seed=9)
    pts = np.array([ref.Value(float(a), float(b)).Coord() for a, b in zip(u, v)])
    np.testing.assert_allclose(new.evaluate(u, v), pts, atol=1e-12 * srf.size)
    # a clamped corner pole is the corner point
    moved = srf.with_pole(-1, -1, [20.0, 10.0, 1.0])
    np.testing.assert_allclose(moved.evaluate(1.0, 1.0), [20.0, 10.0, 1.0], atol=1e-12)
    # weights can be set too
    heavy = freeform().with_pole(2, 2, freeform().poles[2, 2], weight=3.0)
    assert heavy.is_rational and heavy.weights[2, 2] == 3.0 and heavy.weights[0, 0] == 1.0
    assert srf.poles.flags.writeable is False


def test_with_pole_errors():
    srf = freeform()
    with pytest.raises(InputError, match="outside"):
        srf.with_pole(8, 0, [0, 0, 0])
    with pytest.raises(InputError, match="NaN"):
        srf.with_pole(1, 1, [0, np.nan, 0])
    with pytest.raises(InputError, match="shape"):
        srf.with_poles(np.zeros((3, 3, 3)))


def test_to_face_keeps_the_geometry():
    import build123d

    srf = nurbs()
    face = srf.to_face(unit="m")  # this test is about the geometry: no unit conversion
    assert isinstance(face, build123d.Face)
    # OCC's surface integral with a tight tolerance (build123d's Face.area uses a loose one: 6e-4 off here)
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face.wrapped, props, 1e-10)
    assert props.Mass() == pytest.approx(srf.area(samples_per_span=32), rel=5e-7)
    assert face.area == pytest.approx(srf.area(), rel=2e-3)
    back = Surface.from_face(face, unit="m")
    u, v = random_uv(srf, 30, seed=10)
    np.testing.assert_allclose(back.evaluate(u, v), srf.evaluate(u, v), atol=1e-12 * srf.size)
    assert Surface.from_face(srf.to_topods(), unit="m").is_rational


@pytest.mark.parametrize("name", list(SURFACES))
def test_json_round_trip(name):
    srf = SURFACES[name]()
    back = Surface.from_dict(json.loads(json.dumps(srf.to_dict(), allow_nan=False)))
    np.testing.assert_array_equal(back.poles, srf.poles)
    np.testing.assert_array_equal(back.weights, srf.weights)
    np.testing.assert_array_equal(back.uknots, srf.uknots)
    np.testing.assert_array_equal(back.vknots, srf.vknots)
    assert back.degrees == srf.degrees and back.is_rational == srf.is_rational
    u, v = random_uv(srf, 20, seed=11)
    np.testing.assert_array_equal(back.evaluate(u, v), srf.evaluate(u, v))


def test_data_properties():
    srf = freeform()
    assert srf.degrees == (3, 2) and srf.poles.shape == (8, 6, 3)
    assert srf.bounds == (0.0, 1.0, 0.0, 1.0)
    assert srf.uknots.size == 8 + 3 + 1 and not srf.is_rational
    np.testing.assert_array_equal(srf.weights, 1.0)
    box = srf.poles.reshape(-1, 3)
    assert srf.size == pytest.approx(np.linalg.norm(box.max(0) - box.min(0)), rel=1e-15)
    assert srf.contains(0.5, 0.5) and not srf.contains(1.1, 0.5) and srf.contains(1.05, 0.5, tol=0.1)
    assert "degree 3x2, 8x6 poles" in repr(srf) and "rational" in repr(nurbs())
    occ = srf.occ
    occ.SetPole(1, 1, gp_Pnt(99.0, 0.0, 0.0))  # a copy: the Surface stays immutable
    assert srf.poles[0, 0, 0] != 99.0


def test_errors():
    with pytest.raises(InputError, match="Geom_Surface"):
        Surface(42)  # type: ignore[arg-type]
    with pytest.raises(GeometryError, match="trim"):
        Surface(Geom_Plane(AX))  # infinite
    srf = freeform()
    with pytest.raises(InputError, match="order"):
        srf.derivatives(0.5, 0.5, 3)
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        srf.closest_point(np.zeros((4, 2)))
    with pytest.raises(InputError, match="NaN"):
        srf.closest_point([0.0, np.inf, 0.0])
    with pytest.raises(InputError, match="bspline_surface"):
        Surface.from_dict({"type": "mesh"})
    with pytest.raises(InputError, match="face"):
        Surface.from_face("not a face")
