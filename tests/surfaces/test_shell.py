"""from_shell: one NURBS through a sheet of faces, checked against the surface the faces were cut from
(closest-point distances, its area, its edges), OpenCascade's face areas (BRepGProp), and refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps

import gscad
from gscad.compass import GuideCurves, compass_mesh
from gscad.errors import GeometryError, InputError
from gscad.surfaces import cut, extend, from_shell

TOL = 1e-3  # m, the fit tolerance asked for
CORPUS = Path(__file__).resolve().parents[2].parent / "shared" / "corpus" / "cad"


def _roof() -> gscad.Surface:
    """A smooth 20 m x 14 m roof, 3 m to 5 m high."""
    x, y = np.meshgrid(np.linspace(0.0, 20.0, 6), np.linspace(0.0, 14.0, 5), indexing="ij")
    z = 3.0 + 2.0 * np.sin(x / 20.0 * np.pi) * np.cos((y - 7.0) / 7.0) - 0.002 * x * y
    return gscad.Surface.from_points(np.stack([x, y, z], -1))


def _split(srf: gscad.Surface, n: int, skip: tuple[int, int] | None = None) -> list:
    """The faces of srf on an n x n split of its (u, v) box (without cell ``skip``)."""
    u0, u1, v0, v1 = srf.bounds
    us, vs = np.linspace(u0, u1, n + 1), np.linspace(v0, v1, n + 1)
    return [BRepBuilderAPI_MakeFace(srf.occ, us[i], us[i + 1], vs[j], vs[j + 1], 1e-7).Face()
            for i in range(n) for j in range(n) if (i, j) != skip]


def _area(face) -> float:
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face, props, 1e-9)
    return abs(props.Mass())


def _distance(srf: gscad.Surface, xyz: np.ndarray) -> np.ndarray:
    return np.linalg.norm(srf.closest_point(xyz)[1] - xyz, axis=-1)


@pytest.fixture(scope="module")
def roof_fit():
    srf = _roof()
    return srf, from_shell(_split(srf, 2), tolerance=TOL)


def test_four_faces_give_the_roof_within_the_tolerance(roof_fit):
    srf, fit = roof_fit
    assert fit.fit.faces == 4 and fit.fit.max_deviation <= TOL
    assert fit.fit.rms_deviation <= fit.fit.max_deviation
    assert json.loads(json.dumps(fit.fit.to_dict()))["spans"] == list(fit.fit.spans)
    p = srf.evaluate(*srf.sample_grid(61, 61)).reshape(-1, 3)  # an independent sample of the original
    assert _distance(fit, p).max() <= TOL
    # the height-field form: a point's (u, v) is its projection onto the plane (poles at the Greville points)
    uu, vv = fit.sample_grid(23, 17)
    xyz = fit.evaluate(uu, vv)
    e1, e2, n = fit.fit.axes
    np.testing.assert_allclose((xyz - fit.fit.origin) @ e1, uu, rtol=0, atol=1e-9)
    np.testing.assert_allclose((xyz - fit.fit.origin) @ e2, vv, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.fit.axes @ fit.fit.axes.T, np.eye(3), rtol=0, atol=1e-12)
    assert n @ np.mean(srf.normal(uu, vv), axis=(0, 1)) > 0  # the faces' side up


def test_the_outline_is_the_roof_edge_and_encloses_its_area(roof_fit):
    srf, fit = roof_fit
    b = fit.boundary
    assert len(b.loops) == 1 and len(b.loops[0]) == 8  # 4 sides, each split in two by the 2 x 2 faces
    s = np.linspace(0.0, 1.0, 41)
    edges = srf.evaluate(np.r_[s, s, 0 * s, 0 * s + 1], np.r_[0 * s, 0 * s + 1, s, s])  # the roof's 4 sides
    plan = (edges - fit.fit.origin) @ fit.fit.axes[:2].T
    above = fit.evaluate(plan[:, 0], plan[:, 1])  # the fit over the sides' plan: on the outline, exactly
    assert np.abs(b.signed_distance(above)).max() < 1e-9
    uv = b.loop_points(0)
    assert _distance(srf, fit.evaluate(uv[:, 0], uv[:, 1])).max() <= TOL
    # outline exact, surfaces within TOL: the area differs by at most perimeter x TOL (a band TOL wide)
    perimeter = 2 * (20.0 + 14.0) * 1.1
    c = cut(extend(fit, 1.0), b)
    assert abs(c.area - srf.area()) <= perimeter * TOL
    assert abs(c.area - srf.area()) / srf.area() < 3e-4


def test_a_compass_net_trimmed_by_the_outline_lies_on_the_roof(roof_fit):
    srf, fit = roof_fit
    domain = extend(fit, 1.0)
    u0, u1, v0, v1 = domain.bounds
    guides = GuideCurves.geodesic(domain, (0.5 * (u0 + u1), 0.5 * (v0 + v1)), 0.3, math.pi / 2)
    trimmed = compass_mesh(domain, guides, 1.0).trim(fit.boundary)
    nodes = trimmed.grid.nodes[trimmed.valid]
    assert len(nodes) > 200  # the roof is 20 m x 14 m at a 1 m pitch
    # inside the roof: on the original surface (its closest point stops at its edge), not beyond it
    assert _distance(srf, nodes).max() <= TOL + 1e-9
    assert _distance(srf, trimmed.supports).max() <= TOL + 1e-9


def test_faces_in_millimetres_and_a_shell_give_the_same_surface_in_metres(roof_fit):
    import build123d as bd

    srf, fit = roof_fit
    mm = [bd.Face(f).scale(1000.0) for f in _split(srf, 2)]  # the same faces drawn in millimetres
    again = gscad.Surface.from_shell(bd.Shell(mm), tolerance=TOL)
    uu, vv = fit.sample_grid(9, 9)
    assert _distance(again, fit.evaluate(uu, vv)).max() <= 2 * TOL
    assert again.fit.max_deviation <= TOL


def test_faces_meeting_at_a_t_junction_sew_into_one_sheet():
    srf = _roof()
    occ = srf.occ
    faces = [BRepBuilderAPI_MakeFace(occ, *box, 1e-7).Face()  # one left half against two right quarters
             for box in ((0.0, 0.5, 0.0, 1.0), (0.5, 1.0, 0.0, 0.4), (0.5, 1.0, 0.4, 1.0))]
    fit = from_shell(faces, tolerance=TOL)
    assert fit.fit.max_deviation <= TOL
    assert [len(loop) for loop in fit.boundary.loops] == [7]  # 3 sides of the left face, 2 + 2 of the others
    assert abs(cut(extend(fit, 1.0), fit.boundary).area - srf.area()) <= 2 * (20.0 + 14.0) * 1.1 * TOL


def test_a_ring_of_faces_gives_the_hole_as_a_second_loop():
    srf = _roof()
    faces = _split(srf, 3, skip=(1, 1))  # 8 faces around the middle ninth
    fit = from_shell(faces, tolerance=TOL)
    assert len(fit.boundary.loops) == 2 and len(fit.boundary.loops[1]) == 4
    hole = _split(srf, 3)[4]
    c = cut(extend(fit, 1.0), fit.boundary)
    expected = sum(_area(f) for f in faces)  # OCC's areas of the faces; perimeter 2 x 34 m + 2 x 11.3 m
    assert abs(c.area - expected) <= 100.0 * TOL
    assert abs(c.area - (srf.area() - _area(hole))) <= 100.0 * TOL
    u0, u1, v0, v1 = srf.bounds
    middle, ring = srf.evaluate([0.5 * (u0 + u1), 0.5 * (u0 + u1)], [0.5 * (v0 + v1), v0 + 0.1 * (v1 - v0)])
    middle, ring = fit.closest_point(np.array([middle, ring]))[1]  # the hole's centre, a point on a face
    assert fit.boundary.signed_distance(middle[None])[0] < 0 < fit.boundary.signed_distance(ring[None])[0]
    assert not fit.boundary.is_support(middle[None])[0]  # the nearest edge is the hole's: a free edge


def test_a_round_face_continues_smoothly_beyond_its_outline():
    """Past the outline there is no data: the thin-plate penalty alone shapes the surface there."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeWire
    from OCP.BRepLib import BRepLib
    from OCP.Geom2d import Geom2d_Ellipse
    from OCP.gp import gp_Ax2d, gp_Dir2d, gp_Pnt2d

    srf = _roof()
    occ = srf.occ  # one handle for the face and its edge's pcurve
    ellipse = Geom2d_Ellipse(gp_Ax2d(gp_Pnt2d(0.5, 0.5), gp_Dir2d(1.0, 0.0)), 0.45, 0.4)  # (u, v) in [0, 1]
    wire = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(ellipse, occ).Edge()).Wire()
    face = BRepBuilderAPI_MakeFace(occ, wire, True).Face()
    BRepLib.BuildCurves3d_s(face)
    fit = from_shell([face], tolerance=TOL)
    assert fit.fit.max_deviation <= TOL and len(fit.boundary.loops) == 1
    perimeter = 1.1 * 2 * math.pi * 9.0  # > the trim's (semi-axes 0.45 x 20 m, 0.4 x 14 m, slopes < 1.1)
    assert abs(cut(extend(fit, 1.0), fit.boundary).area - _area(face)) <= perimeter * TOL
    uu, vv = fit.sample_grid(80, 80)
    d = fit.boundary.signed_distance(fit.evaluate(uu, vv))
    k = fit.principal_curvatures(uu, vv)
    bend = np.maximum(np.abs(k.kmax), np.abs(k.kmin))
    ref = srf.principal_curvatures(*srf.sample_grid(80, 80))
    roof = np.nanmax(np.maximum(np.abs(ref.kmax), np.abs(ref.kmin)))  # the roof's own bending
    assert np.nanmax(bend[(d < 0) & (d > -2.0)]) <= 1.25 * roof  # no wrinkle in a band 2 m wide outside


def test_two_separate_faces_are_refused():
    srf = _roof()
    faces = _split(srf, 3)
    with pytest.raises(InputError, match=r"2 faces form 2 separate pieces \(face 0 \| face 1\)"):
        from_shell([faces[0], faces[8]])
    with pytest.raises(InputError, match=r"5 faces form 2 separate pieces \(faces 0-2 \| faces 3, 4\)"):
        from_shell([faces[0], faces[1], faces[2], faces[6], faces[7]])  # the first column, two of the last


def test_a_closed_box_is_refused():
    import build123d as bd

    with pytest.raises(InputError, match="closed shell"):
        from_shell(bd.Box(4000, 3000, 2000))
    with pytest.raises(InputError, match="closed shell"):
        from_shell(list(bd.Box(4000, 3000, 2000).faces()))


def test_an_edge_of_three_faces_is_refused():
    import build123d as bd

    fin = bd.Face.make_rect(4000, 2000, bd.Plane.XZ).moved(bd.Location((0, 0, 1000)))  # stands on the seam
    roof = [bd.Face.make_rect(4000, 4000).moved(bd.Location((0, y, 0))) for y in (-2000, 2000)]
    with pytest.raises(InputError, match="shared by 3 faces"):
        from_shell(roof + [fin])


def test_a_face_drawn_upside_down_is_turned_over(roof_fit):
    from OCP.TopoDS import TopoDS

    srf, fit = roof_fit
    faces = _split(srf, 2)
    faces[1] = TopoDS.Face(faces[1].Reversed())  # its normal points down: sewing orients it as the others
    again = from_shell(faces, tolerance=TOL)
    np.testing.assert_allclose(again.fit.axes, fit.fit.axes, rtol=0, atol=1e-9)
    assert again.fit.max_deviation <= TOL


def test_a_moebius_strip_is_refused_as_not_orientable():
    def third(k: int):
        t, w = np.meshgrid(np.linspace(2 * math.pi * k / 3, 2 * math.pi * (k + 1) / 3, 9), [-1.0, 0.0, 1.0],
                           indexing="ij")
        r = 5.0 + w * np.cos(t / 2)  # the strip's half-width turns by pi over one lap: its ends meet flipped
        band = gscad.Surface.from_points(np.stack([r * np.cos(t), r * np.sin(t), w * np.sin(t / 2)], -1))
        return BRepBuilderAPI_MakeFace(band.occ, 1e-7).Face()

    with pytest.raises(InputError, match="no orientable sheet"):
        from_shell([third(k) for k in range(3)])


def test_a_vertical_wall_is_no_height_field():
    t, z = np.meshgrid(np.linspace(0.0, math.pi, 9), np.linspace(0.0, 4.0, 4), indexing="ij")
    wall = gscad.Surface.from_points(np.stack([5.0 * np.cos(t), 5.0 * np.sin(t), z], -1))  # r 5 m, 4 m high
    with pytest.raises(InputError, match="not a height field over its mean plane.*90 degrees.*--face"):
        from_shell(_split(wall, 2))


def test_a_ramp_winding_over_itself_is_refused():
    t, r = np.meshgrid(np.linspace(0.0, 2.4 * math.pi, 25), np.linspace(3.0, 6.0, 4), indexing="ij")
    xyz = np.stack([r * np.cos(t), r * np.sin(t), t / (2 * math.pi)], -1)  # 1.2 turns rising 1 m a turn
    ramp = gscad.Surface.from_points(xyz)  # its normal is at most atan(1 / (2 pi 3)) = 3 degrees from z
    with pytest.raises(InputError, match="folds over"):
        from_shell(_split(ramp, 2))


def test_a_tolerance_out_of_reach_is_an_error_with_the_deviation():
    srf = _roof()
    with pytest.raises(GeometryError, match=r"lies up to .* m from the best fit \(at .*\) with 4 x 3 spans") as err:
        from_shell(_split(srf, 2), tolerance=1e-6, max_spans=4)
    assert "crease" not in str(err.value)  # the faces of one smooth surface meet tangentially
    with pytest.raises(InputError, match="tolerance"):
        from_shell(_split(srf, 2), tolerance=0.0)
    with pytest.raises(InputError, match="not str"):
        from_shell(["a face"])


def test_a_ridge_is_a_crease_no_smooth_surface_follows():
    import build123d as bd

    slope = math.radians(15.0)  # two roof planes 15 degrees each side of horizontal: a 30-degree crease
    rise = 5.0 * math.tan(slope)
    left = bd.Face(bd.Wire.make_polygon([(-5, -4, 0), (0, -4, rise), (0, 4, rise), (-5, 4, 0)], close=True))
    right = bd.Face(bd.Wire.make_polygon([(0, -4, rise), (5, -4, 0), (5, 4, 0), (0, 4, rise)], close=True))
    with pytest.raises(GeometryError, match="faces 0 and 1 meet at a 30-degree crease"):
        from_shell([left, right], unit="m", max_spans=16)


def test_the_corpus_polysurface_is_refused_as_a_closed_solid():
    pytest.importorskip("rhino3dm")
    from gscad.surfaces import list_faces

    path = CORPUS / "v7_my_brep.3dm"
    if not path.is_file():
        pytest.skip(f"no CAD corpus at {CORPUS}")
    faces = list_faces(path)  # 'Twisted b-rep': a solid's 6 faces
    assert len(faces) == 6
    with pytest.raises(InputError, match="the 6 faces form a closed shell"):
        from_shell([f.topods() for f in faces], unit="m")


def test_read_face_all_refits_the_file_as_one_sheet(tmp_path):
    """``Surface.read(path, face="all")`` (``--face all``): a BREP of four quarter faces of one patch is
    refitted within the 1 mm tolerance; a single face is still asked for by index without it."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepTools import BRepTools
    from OCP.TopoDS import TopoDS_Compound

    x = np.linspace(-10.0, 10.0, 7)
    X, Y = np.meshgrid(x, x, indexing="ij")
    patch = gscad.Surface.from_points(np.stack([X, Y, 6.0 - 0.04 * (X ** 2 + 1.3 * Y ** 2)], -1))
    occ, builder, comp = patch.occ, BRep_Builder(), TopoDS_Compound()
    builder.MakeCompound(comp)
    for u0, u1 in ((0.0, 0.5), (0.5, 1.0)):
        for v0, v1 in ((0.0, 0.5), (0.5, 1.0)):
            builder.Add(comp, BRepBuilderAPI_MakeFace(occ, u0, u1, v0, v1, 1e-7).Face())
    path = tmp_path / "quarters.brep"
    BRepTools.Write_s(comp, str(path))
    with pytest.raises(gscad.InputError, match="face='all'"):
        gscad.Surface.read(path)
    srf = gscad.Surface.read(path, face="all")
    assert srf.fit.faces == 4 and srf.fit.max_deviation <= 1e-3
    uu, vv = patch.sample_grid(25, 25)
    _, foot = srf.closest_point(patch.evaluate(uu, vv))
    assert np.linalg.norm(foot - patch.evaluate(uu, vv), axis=-1).max() <= 1e-3
    assert srf.boundary is not None and len(srf.boundary.loops) == 1
