"""Reading and writing surfaces: STEP, IGES, BREP, .3dm; face choice; errors; atomic writes."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from OCP.Geom import Geom_SphericalSurface
from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

from gscad.errors import InputError, MissingExtraError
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
    with pytest.raises(RuntimeError):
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
