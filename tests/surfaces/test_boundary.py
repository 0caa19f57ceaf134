"""FaceBoundary: a CAD face's trim as the cutting outline, checked against OpenCascade's own face
classifier (BRepClass_FaceClassifier), its area (BRepGProp) and a brute-force distance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
from OCP.BRepClass import BRepClass_FaceClassifier
from OCP.BRepGProp import BRepGProp
from OCP.BRepLib import BRepLib
from OCP.Geom2d import Geom2d_Circle, Geom2d_Ellipse
from OCP.gp import gp_Ax2d, gp_Dir2d, gp_Pnt2d
from OCP.GProp import GProp_GProps
from OCP.TopAbs import TopAbs_IN, TopAbs_OUT
from OCP.TopoDS import TopoDS

import gscad
from gscad.compass import GuideCurves, compass_mesh
from gscad.compass.search import evaluate_guides
from gscad.errors import InputError
from gscad.surfaces import FaceBoundary, cut, extend
from gscad.surfaces.cutting import cutting_from_dict
from gscad.surfaces.domain import Cut


def _dome() -> gscad.Surface:
    x = np.linspace(-10.0, 10.0, 7)
    X, Y = np.meshgrid(x, x, indexing="ij")
    Z = 6.0 - 0.04 * (X ** 2 + 1.3 * Y ** 2) + 0.3 * np.sin(X / 3.0)
    return gscad.Surface.from_points(np.stack([X, Y, Z], -1))


def _trimmed_face(srf, centre=(0.5, 0.5), axes=(0.4, 0.3), angle=0.3, hole=0.08):
    """An elliptic trim (and a round hole) in the (u, v) of ``srf``, as CAD programs make them."""
    u0, u1, v0, v1 = srf.bounds
    occ = srf.occ  # one handle: OCC finds an edge's pcurve by its surface handle
    c = gp_Pnt2d(u0 + centre[0] * (u1 - u0), v0 + centre[1] * (v1 - v0))
    ell = Geom2d_Ellipse(gp_Ax2d(c, gp_Dir2d(math.cos(angle), math.sin(angle))), axes[0] * (u1 - u0),
                         axes[1] * (v1 - v0))
    wire = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(ell, occ).Edge()).Wire()
    maker = BRepBuilderAPI_MakeFace(occ, wire, True)
    if hole:
        h = Geom2d_Circle(gp_Ax2d(gp_Pnt2d(c.X() + 0.1 * (u1 - u0), c.Y()), gp_Dir2d(1.0, 0.0)), hole * (u1 - u0))
        hw = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(h, occ).Edge()).Wire()
        maker.Add(TopoDS.Wire(hw.Reversed()))  # holes run clockwise
    face = maker.Face()
    BRepLib.BuildCurves3d_s(face)
    return face


def _area(face) -> float:
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face, props, 1e-9)
    return abs(props.Mass())


def _states(face, uv: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    cls = BRepClass_FaceClassifier()
    out = []
    for u, v in uv:
        cls.Perform(face, gp_Pnt2d(float(u), float(v)), tol)
        out.append(cls.State())
    return np.array(out)


@pytest.fixture(scope="module")
def case():
    srf = _dome()
    face = _trimmed_face(srf)
    return srf, face, FaceBoundary.from_face(face, srf)


def test_side_agrees_with_occ_classifier(case):
    srf, face, b = case
    uu, vv = srf.sample_grid(41, 41)
    sd = b.signed_distance(srf.evaluate(uu, vv)).ravel()
    states = _states(face, np.column_stack([uu.ravel(), vv.ravel()]))
    far = np.abs(sd) > 1e-6
    assert far.sum() > 1500
    np.testing.assert_array_equal((states == TopAbs_IN)[far], sd[far] > 0)
    assert 0.25 < np.mean(sd > 0) < 0.45  # the ellipse minus the hole: pi (0.12 - 0.0064) = 0.357 of the box


def test_distance_is_the_3d_distance_to_the_trim(case):
    """Against an independent minimisation: the nearest of 20,001 samples per curve, polished by
    scipy's bounded scalar minimiser over the neighbouring sample interval."""
    from scipy.optimize import minimize_scalar
    from scipy.spatial import cKDTree

    srf, _, b = case
    s = np.linspace(0, 1, 20001)
    dense = np.vstack([srf.evaluate(*c.evaluate(s)[0].T) for c in b.curves])
    which = np.repeat(np.arange(len(b.curves)), len(s))
    uu, vv = srf.sample_grid(23, 23)
    p = srf.evaluate(uu, vv).reshape(-1, 3)
    _, idx = cKDTree(dense).query(p)
    near = np.flatnonzero(np.linalg.norm(dense[idx] - p, axis=1) < 2.0)  # m: where the cut points are found
    assert near.size > 40
    sd = b.signed_distance(p[near])
    for k, i in enumerate(near):
        curve, s0 = b.curves[which[idx[i]]], s[idx[i] % len(s)]
        f = lambda t: float(np.linalg.norm(srf.evaluate(*curve.evaluate(np.array([t]))[0].T)[0] - p[i]))  # noqa: E731
        ref = minimize_scalar(f, bounds=(max(s0 - 1e-4, 0.0), min(s0 + 1e-4, 1.0)), method="bounded",
                              options={"xatol": 1e-12}).fun
        assert abs(sd[k]) == pytest.approx(ref, rel=0, abs=1e-9)


def test_cut_by_boundary_area_and_outline(case):
    srf, face, b = case
    domain = extend(srf, 3.0)
    c = cut(domain, b)
    assert isinstance(c.cutting, FaceBoundary) and c.cutting.surface is domain
    assert c.area == pytest.approx(_area(face), rel=1e-6)
    assert np.abs(c.cutting.signed_distance(c.outline_points)).max() < 1e-9
    assert c.outline_closed.tolist() == [True]
    assert np.all(b.is_support(c.outline_points))  # the outline is the outer loop: the hole is not in it
    back = Cut.from_dict(c.to_dict())
    assert back.area == pytest.approx(c.area, rel=1e-12)
    again = cutting_from_dict(b.to_dict())
    uu, vv = srf.sample_grid(9, 9)
    np.testing.assert_allclose(again.signed_distance(srf.evaluate(uu, vv)),
                               b.signed_distance(srf.evaluate(uu, vv)), rtol=0, atol=1e-12)


def test_trimmed_net_lies_in_the_face_and_covers_it(case):
    srf, face, b = case
    domain = extend(srf, 3.0)
    c = cut(domain, b)
    u0, u1, v0, v1 = domain.bounds
    guides = GuideCurves.geodesic(domain, (0.5 * (u0 + u1), 0.5 * (v0 + v1)), 0.3, math.pi / 2)
    pitch = 0.6
    grid, metrics = evaluate_guides(domain, c, pitch, gscad.Tube(0.0417, 0.0035), gscad.Material.gfrp(), guides)
    assert metrics["coverage"] >= 0.999
    trimmed = grid.trim(c)
    on_domain = c.face.wrapped  # the kept face on the domain: same (u, v) as the design surface
    assert np.all(_states(on_domain, trimmed.grid.uv[trimmed.valid]) != TopAbs_OUT)
    assert np.all(_states(on_domain, trimmed.support_uv) != TopAbs_OUT)
    assert np.abs(c.cutting.signed_distance(trimmed.supports)).max() < 1e-9
    assert np.all(b.is_support(trimmed.supports))  # no support on the hole
    # bars that ran into the hole stop free at their last node: free ends next to the hole
    free_ends = [bar.points[k] for bar in trimmed.bars for k, kind in ((0, bar.start_kind), (-1, bar.end_kind))
                 if kind == "free"]
    assert free_ends and np.all(~b.is_support(np.array(free_ends)))
    for bar in trimmed.bars:  # a valid net: every edge between two nodes = pitch, every end segment shorter
        xyz = trimmed.grid.nodes[bar.nodes[:, 0], bar.nodes[:, 1]]
        np.testing.assert_allclose(np.linalg.norm(np.diff(xyz, axis=0), axis=1), pitch, rtol=1e-9)
        assert bar.start_extra <= pitch + 1e-9 and bar.end_extra <= pitch + 1e-9


def test_from_face_keeps_the_trim_in_mm():
    import build123d as bd

    srf = _dome()
    face = bd.Face(_trimmed_face(srf, hole=0.0)).scale(1000.0)  # the same face drawn in millimetres
    s = gscad.Surface.from_face(face)
    assert s.boundary is not None and len(s.boundary.loops) == 1
    uu, vv = s.sample_grid(9, 9)
    np.testing.assert_allclose(s.evaluate(uu, vv), srf.evaluate(uu, vv), rtol=0, atol=1e-9)
    ref = FaceBoundary.from_face(_trimmed_face(srf, hole=0.0), srf)
    p = srf.evaluate(uu, vv)
    np.testing.assert_allclose(s.boundary.signed_distance(p), ref.signed_distance(p), rtol=0, atol=1e-9)


def test_analytic_faces_become_exact_nurbs_with_their_trim():
    import build123d as bd

    vault = next(f for f in bd.Solid.make_cylinder(8000, 20000, bd.Plane.XZ).faces()
                 if f.geom_type.name == "CYLINDER")
    s = gscad.Surface.from_face(vault)
    p = s.evaluate(*s.sample_grid(9, 9))
    np.testing.assert_allclose(np.hypot(p[..., 0], p[..., 2]), 8.0, rtol=0, atol=1e-12)
    assert s.boundary is not None
    assert np.abs(s.boundary.signed_distance(p[[0, -1]].reshape(-1, 3))).max() < 1e-9  # the box edges are the trim


def test_boundary_on_another_surface_is_refused(case):
    srf, _, b = case
    other = gscad.Surface.from_points(_dome().poles + np.array([0.0, 0.0, 1.0]))
    with pytest.raises(InputError, match="another surface"):
        cut(extend(other, 2.0), b)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cx=st.floats(0.35, 0.65), cy=st.floats(0.35, 0.65), a=st.floats(0.15, 0.3), b=st.floats(0.12, 0.3),
       angle=st.floats(0.0, math.pi))
def test_random_trims_give_a_net_inside_the_face(cx, cy, a, b, angle):
    srf = _dome()
    face = _trimmed_face(srf, (cx, cy), (max(a, b), min(a, b)), angle, hole=0.0)  # major axis first
    domain = extend(srf, 2.0)
    c = cut(domain, FaceBoundary.from_face(face, srf))
    u0, u1, v0, v1 = domain.bounds
    grid = compass_mesh(domain, GuideCurves.geodesic(domain, (0.5 * (u0 + u1), 0.5 * (v0 + v1)), angle, 1.4), 1.0)
    trimmed = grid.trim(c)
    assert len(trimmed.supports) > 0
    assert np.all(_states(c.face.wrapped, trimmed.grid.uv[trimmed.valid]) != TopAbs_OUT)
    assert np.abs(c.cutting.signed_distance(trimmed.supports)).max() < 1e-9


def test_trim_by_the_boundary_itself_equals_trim_by_its_cut(case):
    """Grid.trim(boundary) binds the loops to the grid's domain: the same supports as through cut()."""
    srf, _, b = case
    domain = extend(srf, 3.0)
    u0, u1, v0, v1 = domain.bounds
    grid = compass_mesh(domain, GuideCurves.geodesic(domain, (0.5 * (u0 + u1), 0.5 * (v0 + v1)), 0.2, 1.5), 1.0)
    direct, via_cut = grid.trim(b), grid.trim(cut(domain, b))
    np.testing.assert_array_equal(direct.valid, via_cut.valid)
    np.testing.assert_allclose(np.sort(direct.supports, axis=0), np.sort(via_cut.supports, axis=0), rtol=0, atol=1e-9)


def test_a_reversed_face_gives_the_same_trim():
    srf = _dome()
    face = srf.to_topods()  # four edges: a reversed face must keep them in loop order
    b = FaceBoundary.from_face(face, srf)
    flipped = FaceBoundary.from_face(TopoDS.Face(face.Reversed()), srf)
    uu, vv = srf.sample_grid(21, 21)
    p = srf.evaluate(uu, vv)
    np.testing.assert_allclose(flipped.signed_distance(p), b.signed_distance(p), rtol=0, atol=1e-12)
    assert flipped._polygon.is_valid and flipped._polygon.area == pytest.approx(b._polygon.area, rel=1e-12)
