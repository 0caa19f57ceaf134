"""Reading and writing surfaces: STEP, IGES, BREP, .3dm; face choice; errors; atomic writes."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from OCP.Geom import Geom_SphericalSurface
from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

from gscad.errors import ExportError, InputError, MissingExtraError
from gscad.surfaces import Surface
from gscad.surfaces import io as sio
from gscad.surfaces.builders import from_poles


@pytest.fixture(scope="module")
def patch() -> Surface:
    """A bicubic patch, 6 x 4 m, with interior knots (non-uniform) so the round trip has something to lose."""
    X, Y = np.meshgrid(np.linspace(0, 6, 6), np.linspace(0, 4, 5), indexing="ij")
    Z = 0.3 * np.sin(X) * np.cos(Y) + 1.0
    uk = [0, 0, 0, 0, 0.3, 0.55, 1, 1, 1, 1]
    vk = [0, 0, 0, 0, 0.4, 1, 1, 1, 1]
    return from_poles(np.stack([X, Y, Z], -1), uknots=uk, vknots=vk)


def _sphere(radius: float = 2.5, centre=(1.0, -2.0, 3.0)) -> Surface:
    return Surface(Geom_SphericalSurface(gp_Ax3(gp_Pnt(*centre), gp_Dir(0, 0, 1)), radius))


def _random_uv(srf: Surface, n: int = 200, seed: int = 0):
    rng = np.random.default_rng(seed)
    u0, u1, v0, v1 = srf.bounds
    return rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)


# ------------------------------------------------------------------------------------ round trips
@pytest.mark.parametrize("suffix", [".step", ".stp", ".brep"])
def test_round_trip_keeps_poles_knots_and_points(tmp_path, patch, suffix):
    path = sio.write_surface(patch, tmp_path / f"patch{suffix}")
    assert path == tmp_path / f"patch{suffix}" and path.stat().st_size > 0
    back = sio.read_surface(path)
    assert back.degrees == patch.degrees and back.poles.shape == patch.poles.shape
    assert np.abs(back.poles - patch.poles).max() < 1e-9
    assert np.abs(back.uknots - patch.uknots).max() < 1e-12
    assert np.abs(back.vknots - patch.vknots).max() < 1e-12
    u, v = _random_uv(patch)
    assert np.abs(back.evaluate(u, v) - patch.evaluate(u, v)).max() < 1e-9
    # the Surface methods delegate here
    again = Surface.read(patch.write(tmp_path / f"again{suffix}"))
    assert np.abs(again.evaluate(u, v) - patch.evaluate(u, v)).max() < 1e-9


def test_sphere_stays_a_sphere_through_step(tmp_path):
    # a sphere converts to a rational B-spline; written and read back it must stay rational and every
    # point must stay at distance R from the centre (closed form)
    R, c = 2.5, np.array([1.0, -2.0, 3.0])
    sphere = _sphere(R, c)
    assert sphere.is_rational
    back = sio.read_surface(sio.write_surface(sphere, tmp_path / "sphere.step"))
    assert back.is_rational
    u, v = _random_uv(back)
    assert np.abs(np.linalg.norm(back.evaluate(u, v) - c, axis=-1) - R).max() < 1e-9
    assert np.abs(back.weights - sphere.weights).max() < 1e-12


def test_analytic_sphere_face_from_build123d_step(tmp_path):
    # build123d writes a SPHERICAL_SURFACE (analytic) in metres; reading converts it exactly
    import build123d as bd

    path = tmp_path / "ball.step"
    bd.export_step(bd.Solid.make_sphere(1.5), str(path), unit=bd.Unit.M)
    srf = sio.read_surface(path)
    assert srf.is_rational
    u, v = _random_uv(srf)
    assert np.abs(np.linalg.norm(srf.evaluate(u, v), axis=-1) - 1.5).max() < 1e-9


def test_step_is_written_in_millimetres(tmp_path, patch):
    # CAD programs expect mm: build123d's reader (which works in mm) sees coordinates x 1000
    import build123d as bd

    path = sio.write_surface(patch, tmp_path / "mm.step")
    assert "SI_UNIT(.MILLI.,.METRE.)" in path.read_text()
    box = bd.import_step(str(path)).bounding_box()
    pts = patch.evaluate(*patch.sample_grid(41, 41)).reshape(-1, 3)
    assert box.max.X == pytest.approx(1000 * pts[:, 0].max(), abs=1e-3)
    assert box.max.Z == pytest.approx(1000 * pts[:, 2].max(), abs=0.5)  # box of the face, not of samples


def test_iges_units_are_converted_to_metres(tmp_path, patch):
    # OCC's IGES writer takes the shape in mm (its default unit): a 6 m patch becomes 6 mm = 0.006 m
    from OCP.IGESControl import IGESControl_Writer

    path = tmp_path / "patch.igs"
    writer = IGESControl_Writer("MM", 0)
    writer.AddShape(patch.to_topods())
    writer.ComputeModel()
    assert writer.Write(str(path))
    with pytest.warns(UserWarning, match=r"0.00724 m across \(read as mm\).*units='m' \(--units m\)"):
        back = sio.read_surface(path)
    u, v = _random_uv(patch)
    assert np.abs(back.evaluate(u, v) - patch.evaluate(u, v) / 1000).max() < 1e-12
    info = sio.list_faces(path)[0]
    assert (info.unit, info.scale, info.declared) == ("mm", 1e-3, "mm")
    # units='m' replaces the declared unit: the numbers 6 x 4 are metres again, no warning
    exact = sio.read_surface(path, units="m")
    assert np.abs(exact.evaluate(u, v) - patch.evaluate(u, v)).max() < 1e-9


def test_write_is_quiet_and_atomic(tmp_path, patch, capfd, monkeypatch):
    path = sio.write_surface(patch, tmp_path / "sub" / "quiet.step")  # missing folders are created
    out, _ = capfd.readouterr()
    assert out == ""  # OCC's transfer statistics are silenced
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # the usual mode, not mkstemp's private 0600
    before = path.read_bytes()

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(sio.STEPCAFControl_Writer, "Write", broken)
    with pytest.raises(ExportError, match="quiet.step: disk full"):  # the writer's failure, typed (issue 16)
        sio.write_surface(patch, path)
    assert path.read_bytes() == before  # the old file is untouched
    assert sorted(p.name for p in path.parent.iterdir()) == ["quiet.step"]  # no temporary left behind


# ------------------------------------------------------------------------------------ face choice
@pytest.fixture(scope="module")
def multi(tmp_path_factory, patch) -> Path:
    """A STEP file (metres) with a named patch 'roof', a named plane 'wall' and a box of 6 faces."""
    import build123d as bd

    roof = bd.Face(patch.to_topods())
    roof.label = "roof"
    wall = bd.Face.make_rect(2, 3)
    wall.label = "wall"
    box = bd.Box(1, 1, 1)
    box.label = "box"
    path = tmp_path_factory.mktemp("multi") / "multi.step"
    bd.export_step(bd.Compound(label="model", children=[roof, wall, box]), str(path), unit=bd.Unit.M)
    return path


def test_faces_are_listed_with_names(multi):
    names = [f.name for f in sio.list_faces(multi)]
    assert names == ["roof", "wall"] + [f"box[{k}]" for k in range(6)]


def test_choose_face_by_name_and_index(multi, patch):
    u, v = _random_uv(patch)
    roof = sio.read_surface(multi, face="roof")
    assert np.abs(roof.evaluate(u, v) - patch.evaluate(u, v)).max() < 1e-9
    by_index = sio.read_surface(multi, face=0)
    assert np.abs(by_index.poles - roof.poles).max() == 0
    wall = sio.read_surface(multi, face="wall")
    assert np.ptp(wall.poles[..., 2]) < 1e-12  # the plane z = 0
    last = sio.read_surface(multi, face=-1)
    assert np.abs(last.poles - sio.read_surface(multi, face="box[5]").poles).max() == 0


def test_face_choice_errors_list_the_faces(multi):
    with pytest.raises(InputError, match=r"holds 8 faces \(0: 'roof', 1: 'wall', 2: 'box\[0\]'.*pass face="):
        sio.read_surface(multi)
    with pytest.raises(InputError, match=r"'box' labels 6 faces"):
        sio.read_surface(multi, face="box")
    with pytest.raises(InputError, match="no face named 'door'.*'roof'"):
        sio.read_surface(multi, face="door")
    with pytest.raises(InputError, match="index 8 is out of range.*8 faces"):
        sio.read_surface(multi, face=8)
    with pytest.raises(InputError, match="index .int. or a name"):
        sio.read_surface(multi, face=True)


# ------------------------------------------------------------------------------------------ errors
def test_missing_empty_and_garbage_files(tmp_path):
    with pytest.raises(InputError, match="does not exist: check the path"):
        sio.read_surface(tmp_path / "nothere.step")
    (tmp_path / "empty.step").write_bytes(b"")
    with pytest.raises(InputError, match="is empty"):
        sio.read_surface(tmp_path / "empty.step")
    for name in ("garbage.step", "garbage.igs", "garbage.brep"):
        (tmp_path / name).write_text("this is not a CAD file\n" * 20)
        with pytest.raises(InputError, match="not a readable .*export it again"):
            sio.read_surface(tmp_path / name)
    (tmp_path / "folder.step").mkdir()
    with pytest.raises(InputError, match="is not a file"):
        sio.read_surface(tmp_path / "folder.step")


def test_unknown_extensions(tmp_path, patch):
    (tmp_path / "shape.obj").write_text("v 0 0 0\n")
    with pytest.raises(InputError, match=r"unknown extension '.obj'.*\.step"):
        sio.read_surface(tmp_path / "shape.obj")
    with pytest.raises(InputError, match=r"unknown extension '.igs'.*\.step, \.stp, \.brep"):
        sio.write_surface(patch, tmp_path / "out.igs")
    assert not (tmp_path / "out.igs").exists()
    with pytest.raises(InputError, match="gscad Surface"):
        sio.write_surface("not a surface", tmp_path / "out.step")


def test_step_without_a_face(tmp_path):
    import build123d as bd

    path = tmp_path / "edge.step"
    bd.export_step(bd.Edge.make_line((0, 0, 0), (1, 1, 1)), str(path))
    with pytest.raises(InputError, match="holds no face.*export the design surface"):
        sio.read_surface(path)


# ------------------------------------------------------------------------------------------- Rhino
def test_3dm_without_rhino3dm_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "model.3dm"
    path.write_bytes(b"3D Geometry File Format")
    monkeypatch.setitem(sys.modules, "rhino3dm", None)  # import rhino3dm now raises ImportError
    with pytest.raises(MissingExtraError, match=r"pip install 'gscad\[rhino\]'"):
        sio.read_surface(path)


def test_3dm_sphere_by_name_in_millimetres(tmp_path):
    rhino3dm = pytest.importorskip("rhino3dm")
    model = rhino3dm.File3dm()
    model.Settings.ModelUnitSystem = rhino3dm.UnitSystem.Millimeters
    R, c = 2500.0, (1000.0, -2000.0, 3000.0)  # mm
    sphere = rhino3dm.NurbsSurface.CreateFromSphere(rhino3dm.Sphere(rhino3dm.Point3d(*c), R))
    attrs = rhino3dm.ObjectAttributes()
    attrs.Name = "dome"
    model.Objects.AddSurface(sphere, attrs)
    plane = rhino3dm.NurbsSurface.Create(3, False, 2, 2, 2, 2)
    attrs2 = rhino3dm.ObjectAttributes()
    attrs2.Name = "floor"
    model.Objects.AddSurface(plane, attrs2)
    path = tmp_path / "model.3dm"
    assert model.Write(str(path), 7)
    assert [f.name for f in sio.list_faces(path)] == ["dome", "floor"]
    with pytest.raises(InputError, match="holds 2 faces"):
        sio.read_surface(path)
    dome = sio.read_surface(path, face="dome")
    assert dome.is_rational
    u, v = _random_uv(dome, 100)
    pts = dome.evaluate(u, v)
    assert np.abs(np.linalg.norm(pts - np.array(c) / 1000, axis=-1) - R / 1000).max() < 1e-12
    # Rhino's own evaluation agrees (same parameters: knots are copied, only the end knots added)
    rh = np.array([[p.X, p.Y, p.Z] for p in (sphere.PointAt(float(a), float(b)) for a, b in zip(u, v))])
    assert np.abs(pts - rh / 1000).max() < 1e-12


# ------------------------------------------------------------------------------ listing and units
def test_faces_are_described(tmp_path):
    # a 4 x 3 m plate with a hole of radius 0.5 m, a 2 x 3 m rectangle, written in mm by build123d
    import build123d as bd

    plate = (bd.Rectangle(4000, 3000) - bd.Circle(500)).face()
    plate.label = "plate"
    wall = bd.Face.make_rect(2000, 3000)
    wall.label = "wall"
    path = tmp_path / "plates.step"
    bd.export_step(bd.Compound(children=[plate, wall]), str(path))
    faces = sio.list_faces(path)
    assert [(f.name, f.kind, f.trimmed) for f in faces] == [("plate", "plane", True), ("wall", "plane", False)]
    assert faces[0].area == pytest.approx(12.0 - np.pi * 0.25, rel=1e-9)  # closed form, m²
    assert faces[1].area == pytest.approx(6.0, rel=1e-12)
    assert {(f.unit, f.scale, f.declared) for f in faces} == {("mm", 1e-3, "mm")}
    # the Surface is the face's (u, v) box (4 x 3 m), its trim is on topods()
    assert faces[0].surface().area() == pytest.approx(12.0, rel=1e-9)


def test_step_units_are_read_and_can_be_replaced(tmp_path, patch):
    import build123d as bd

    path = tmp_path / "mm.step"
    bd.export_step(patch.to_face(), str(path))  # build123d writes millimetres: the numbers are 6000 x 4000
    assert "SI_UNIT(.MILLI.,.METRE.)" in path.read_text()
    u, v = _random_uv(patch)
    assert np.abs(sio.read_surface(path).evaluate(u, v) - patch.evaluate(u, v)).max() < 1e-9
    # units= says what the numbers are: inches make each of the 6000 x 4000 numbers 25.4 mm
    inch = sio.read_surface(path, units="in")
    assert np.abs(inch.evaluate(u, v) - patch.evaluate(u, v) * 25.4).max() < 1e-9
    info = sio.list_faces(path, units="in")[0]
    assert (info.unit, info.scale, info.declared) == ("in", 0.0254, "mm")
    assert info.area == pytest.approx(25.4**2 * sio.list_faces(path)[0].area, rel=1e-9)
    with pytest.raises(InputError, match=r"unknown length unit 'furlong'.*'mm', 'cm', 'm', 'in', 'ft'"):
        sio.read_surface(path, units="furlong")


def test_brep_is_metres_unless_told(tmp_path, patch):
    path = sio.write_surface(patch, tmp_path / "p.brep")
    info = sio.list_faces(path)[0]
    assert (info.unit, info.scale, info.declared) == ("m", 1.0, "")
    u, v = _random_uv(patch)
    with pytest.warns(UserWarning, match=r"0.0724 m across \(read as cm\), implausibly small"):
        cm = sio.read_surface(path, units="cm")
    assert np.abs(cm.evaluate(u, v) - patch.evaluate(u, v) * 0.01).max() < 1e-12


def test_implausible_sizes_warn_with_the_unit_and_the_override(tmp_path, patch):
    import warnings

    small = sio.write_surface(patch.with_poles(patch.poles * 1e-3), tmp_path / "small.step")  # 7 mm
    large = sio.write_surface(patch.with_poles(patch.poles * 500.0), tmp_path / "large.step")  # 3.6 km
    with pytest.warns(UserWarning, match=r"'small.step' is 0.00724 m across \(read as mm\), implausibly "
                                         r"small.*pass units='m' \(--units m\)"):
        sio.read_surface(small)
    with pytest.warns(UserWarning, match=r"'large.step' is 3.62e\+03 m across \(read as mm\), implausibly large"):
        sio.read_surface(large)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sio.read_surface(small, units="m")  # 7.24 m: plausible, no warning
        sio.read_surface(sio.write_surface(patch, tmp_path / "ok.step"))  # 7.24 m


# ------------------------------------------------------------------------------ analytic and clamp
def _on_every_face(path, kind):
    return [f for f in sio.list_faces(path) if f.kind == kind]


def test_barrel_vault_and_dome_are_converted_exactly(tmp_path):
    # a half cylinder R = 1.5 m, L = 3 m and a hemisphere R = 10 m, in mm as build123d writes them
    import build123d as bd
    from OCP.BRep import BRep_Tool

    vault = tmp_path / "vault.step"
    bd.export_step(bd.Solid.make_cylinder(1500, 3000, angle=180), str(vault))
    dome = tmp_path / "dome.step"
    bd.export_step(bd.Solid.make_sphere(10000, angle1=0, angle2=90), str(dome))
    (cyl,) = _on_every_face(vault, "cylinder")
    (sph,) = _on_every_face(dome, "sphere")
    assert not cyl.trimmed and not sph.trimmed  # bounded by iso-lines, seams and poles only
    assert [f.trimmed for f in _on_every_face(dome, "plane")] == [True]  # a disc on its square
    assert cyl.area == pytest.approx(np.pi * 1.5 * 3.0, rel=1e-6)  # half of 2 pi R L
    assert sph.area == pytest.approx(2 * np.pi * 100.0, rel=1e-6)  # half of 4 pi R²
    for info, check in ((cyl, lambda p: np.hypot(p[:, 0], p[:, 1]) - 1.5),
                        (sph, lambda p: np.linalg.norm(p, axis=-1) - 10.0)):
        srf = info.surface()
        assert srf.is_rational
        u, v = _random_uv(srf)
        pts = srf.evaluate(u, v)
        assert np.abs(check(pts)).max() < 1e-9  # on the cylinder / sphere: exact conversion
        # topods() is the same face on the same (u, v): the lead attaches its trim to this Surface
        occ = BRep_Tool.Surface_s(info.topods())
        ref = np.array([occ.Value(float(a), float(b)).Coord() for a, b in zip(u, v)])
        assert np.abs(ref - pts).max() < 1e-12
    pts = cyl.surface().evaluate(*cyl.surface().sample_grid(9, 9)).reshape(-1, 3)
    assert pts[:, 2].min() == pytest.approx(0.0, abs=1e-12) and pts[:, 2].max() == pytest.approx(3.0, rel=1e-12)


def _overshooting_face(excess: float):
    """A BREP face whose (u, v) box exceeds its B-spline's [0, 1] range by ``excess`` at u0 and v1."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace

    X, Y = np.meshgrid(np.linspace(0, 6, 4), np.linspace(0, 4, 4), indexing="ij")
    srf = from_poles(np.stack([X, Y, 0.1 * X * Y], -1))
    return srf, BRepBuilderAPI_MakeFace(srf.occ, -excess, 1.0, 0.0, 1.0 + excess, 1e-7).Face()


def test_a_uv_box_overshooting_its_surface_by_round_off_is_clamped(tmp_path):
    from OCP.BRepTools import BRepTools

    srf, face = _overshooting_face(1e-9)
    path = tmp_path / "over.brep"
    assert BRepTools.Write_s(face, str(path))
    back = sio.read_surface(path)
    assert back.bounds == (0.0, 1.0, 0.0, 1.0)
    u, v = _random_uv(srf)
    assert np.abs(back.evaluate(u, v) - srf.evaluate(u, v)).max() < 1e-12
    _, far = _overshooting_face(1e-3)  # a real overshoot is refused, in one line
    assert BRepTools.Write_s(far, str(path))
    with pytest.raises(InputError, match=r"^'over.brep': face 0 \(bspline\) could not be converted[^\n]*out "
                                         r"of range[^\n]*$"):
        sio.read_surface(path)


# ------------------------------------------------------------------------------- Rhino trims
def _rhino_disc(tmp_path, units="Feet", radius=10.0):
    """A .3dm plane trimmed by a circle of ``radius`` model units, centred at the origin."""
    rhino3dm = pytest.importorskip("rhino3dm")
    model = rhino3dm.File3dm()
    model.Settings.ModelUnitSystem = getattr(rhino3dm.UnitSystem, units)
    circle = rhino3dm.NurbsCurve.CreateFromCircle(rhino3dm.Circle(rhino3dm.Point3d(0, 0, 0), radius))
    attrs = rhino3dm.ObjectAttributes()
    attrs.Name = "disc"
    model.Objects.AddBrep(rhino3dm.Brep.CreateTrimmedPlane(rhino3dm.Plane.WorldXY(), circle), attrs)
    path = tmp_path / "disc.3dm"
    assert model.Write(str(path), 7)
    return path


def test_3dm_trimmed_face_keeps_its_trim_in_model_units(tmp_path):
    from OCP.BRepClass import BRepClass_FaceClassifier
    from OCP.gp import gp_Pnt2d
    from OCP.TopAbs import TopAbs_IN, TopAbs_OUT

    path = _rhino_disc(tmp_path)
    (info,) = sio.list_faces(path)
    R = 10 * 0.3048  # 10 ft, m
    assert (info.name, info.kind, info.trimmed, info.unit, info.scale, info.declared) == (
        "disc", "bspline", True, "ft", 0.3048, "ft")
    assert info.area == pytest.approx(np.pi * R**2, rel=1e-6)  # the disc, not its 2R x 2R square
    srf = info.surface()
    assert srf.area() == pytest.approx(4 * R**2, rel=1e-9)
    # OCC classifies the (u, v) of the centre IN and of a corner of the square OUT
    face = info.topods()
    u0, u1, v0, v1 = srf.bounds
    centre = srf.closest_point(np.zeros(3))[0]
    assert BRepClass_FaceClassifier(face, gp_Pnt2d(*centre), 1e-9).State() == TopAbs_IN
    assert BRepClass_FaceClassifier(face, gp_Pnt2d(u0 + 1e-3 * (u1 - u0), v0 + 1e-3 * (v1 - v0)),
                                    1e-9).State() == TopAbs_OUT
    assert sio.list_faces(path, units="m")[0].area == pytest.approx(np.pi * 100.0, rel=1e-6)


CORPUS = Path(__file__).resolve().parents[2].parent / "shared" / "corpus" / "cad"


@pytest.mark.parametrize("name", ["v7_my_trimmed_surface.3dm", "v3_Terrain.3dm"])
def test_3dm_trims_match_rhinos_own_edges(name):
    # independent of OCC's pcurves: Rhino's 3D edges mapped to (u, v) by closest point give a polygon;
    # the area inside it (midpoint quadrature) and the points OCC classifies IN must agree with it
    rhino3dm = pytest.importorskip("rhino3dm")
    from matplotlib.path import Path as Polygon
    from OCP.BRepClass import BRepClass_FaceClassifier
    from OCP.gp import gp_Pnt2d
    from OCP.TopAbs import TopAbs_IN

    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"no {path}")
    (info,) = sio.list_faces(path)
    brep = next(o.Geometry for o in rhino3dm.File3dm.Read(str(path)).Objects
                if isinstance(o.Geometry, rhino3dm.Brep))
    srf = info.surface()
    loops = []
    for loop in brep.Faces[0].Loops:
        pts = []
        for trim in loop.Trims:
            edge = brep.Edges[trim.EdgeIndex]
            ts = np.linspace(edge.Domain.T0, edge.Domain.T1, 200)[::-1 if trim.IsReversed else 1]
            pts += [(lambda q: (q.X, q.Y, q.Z))(edge.PointAt(float(t))) for t in ts]
        loops.append(Polygon(srf.closest_point(np.array(pts) * info.scale)[0]))

    def inside(q):
        out = loops[0].contains_points(q)
        for hole in loops[1:]:
            out &= ~hole.contains_points(q)
        return out

    u0, u1, v0, v1 = srf.bounds
    n = 300
    uu, vv = np.meshgrid(u0 + (np.arange(n) + 0.5) * (u1 - u0) / n, v0 + (np.arange(n) + 0.5) * (v1 - v0) / n,
                         indexing="ij")
    d = srf.derivatives(uu, vv, 1)
    da = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1).ravel()
    reference = float((da * inside(np.stack([uu.ravel(), vv.ravel()], -1))).sum() * (u1 - u0) * (v1 - v0) / n**2)
    assert info.trimmed and info.area < 0.99 * srf.area()
    assert info.area == pytest.approx(reference, rel=0.01)  # quadrature of a 300 x 300 grid
    rng = np.random.default_rng(1)
    q = np.stack([rng.uniform(u0, u1, 300), rng.uniform(v0, v1, 300)], -1)
    occ_in = np.array([BRepClass_FaceClassifier(info.topods(), gp_Pnt2d(*p), 1e-9).State() == TopAbs_IN
                       for p in q])
    assert occ_in.any() and np.array_equal(occ_in, inside(q))


def test_3dm_polysurface_lists_every_face():
    pytest.importorskip("rhino3dm")
    path = CORPUS / "v7_my_brep.3dm"
    if not path.is_file():
        pytest.skip(f"no {path}")
    faces = sio.list_faces(path)
    assert [f.name for f in faces] == [f"Twisted b-rep[{k}]" for k in range(6)]
    assert {f.unit for f in faces} == {"mm"}
    assert all(f.area > 0 for f in faces)


# ------------------------------------------------------------------------------------------- CLI
def test_cli_info_lists_the_faces_and_shows_one(multi, capsys):
    from gscad.cli import main

    assert main(["surface", "info", str(multi)]) == 0
    out = capsys.readouterr().out
    assert "unit: mm (declared by the file)" in out and "faces: 8" in out  # build123d writes mm
    assert any(line.split()[:5] == ["1", "wall", "plane", "6", "no"] for line in out.splitlines())
    assert "degrees:" not in out and "--face" in out
    with pytest.warns(UserWarning, match="implausibly large"):  # 2 x 3 km
        assert main(["surface", "info", str(multi), "--face", "wall", "--units", "m"]) == 0
    out = capsys.readouterr().out
    assert "unit: m (--units; the file declares mm)" in out and "degrees: 1 x 1" in out
    assert main(["surface", "curvature", str(multi), "--samples", "5"]) == 2
    err = capsys.readouterr().err
    assert "pass face=<index> or face='<name>' (--face on the command line)" in err and err.count("\n") == 1
    assert main(["surface", "curvature", str(multi), "--face", "1", "--samples", "5"]) == 0
    assert "smallest radius inf m" in capsys.readouterr().out  # the plane z = 0 has no curvature


def test_truncated_files_are_refused_in_one_line(tmp_path, patch):
    full = sio.write_surface(patch, tmp_path / "full.step").read_bytes()
    cut = tmp_path / "cut.step"
    cut.write_bytes(full[: len(full) // 2])
    with pytest.raises(InputError, match=r"^'[^\n]*cut.step' is not a readable STEP file[^\n]*export it again"):
        sio.read_surface(cut)
    rhino3dm = pytest.importorskip("rhino3dm")
    model = rhino3dm.File3dm()
    model.Objects.AddSurface(rhino3dm.NurbsSurface.Create(3, False, 2, 2, 2, 2))
    assert model.Write(str(tmp_path / "full.3dm"), 7)
    data = (tmp_path / "full.3dm").read_bytes()
    (tmp_path / "cut.3dm").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"not a readable Rhino .3dm file[^\n]*save it again"):
        sio.read_surface(tmp_path / "cut.3dm")


def test_load_surface_takes_face_and_units_for_cad_files_only(multi):
    from gscad.cli.surface import load_surface

    wall = load_surface(str(multi), "1")  # a string of digits is an index, as --face gives it
    assert np.abs(wall.poles - sio.read_surface(multi, face="wall").poles).max() == 0
    with pytest.raises(InputError, match="--face applies to CAD files .* not to the demo"):
        load_surface("demo", face="0")
    with pytest.raises(InputError, match=r"--units applies to CAD files .* not to a .json surface"):
        load_surface("surface.json", units="mm")
