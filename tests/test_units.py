"""Units at the boundaries (gscad/units.py and the unit= of from_face, as_cutting, cut, to_build123d,
to_face, to_cadquery, export_step).

The reference figures are the drawn dimensions themselves: a face drawn 20,000 mm wide is 20 m wide,
1 in = 25.4 mm and 1 ft = 304.8 mm exactly (the international inch and foot, 1959), and OCC's own
evaluation of the surface as drawn, divided by the size of the unit.
"""

from __future__ import annotations

import math
import warnings

import build123d as bd
import numpy as np
import pytest
from OCP.Bnd import Bnd_Box
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
from OCP.BRepGProp import BRepGProp
from OCP.Geom import Geom_BSplineSurface
from OCP.GProp import GProp_GProps
from OCP.Interface import Interface_Static
from OCP.STEPControl import STEPControl_Reader

import gscad
from gscad import _occ
from gscad.errors import InputError
from gscad.units import UNITS, check_size, input_unit, unit_scale

# ------------------------------------------------------------------------------------------ helpers


def _bspline_mm() -> tuple[Geom_BSplineSurface, np.ndarray]:
    """A rational bicubic patch drawn in millimetres (about 18 x 14 m, 4 m high), poles (4, 4, 3) mm."""
    x, y = np.meshgrid(np.linspace(-9000.0, 9000.0, 4), np.linspace(-7000.0, 7000.0, 4), indexing="ij")
    z = 4000.0 - 30e-6 * x * x - 40e-6 * y * y + 300.0 * np.sin(x / 3000.0)
    poles = np.stack([x, y, z], -1)
    weights = np.ones((4, 4))
    weights[1, 2], weights[2, 1] = 1.3, 0.8
    knots = _occ.arr1_real([0.0, 1.0])
    mults = _occ.arr1_int([4, 4])
    srf = Geom_BSplineSurface(_occ.arr2_pnt(poles), _occ.arr2_real(weights), knots, knots, mults, mults, 3, 3)
    return srf, poles


def _face(geom) -> bd.Face:
    return bd.Face(BRepBuilderAPI_MakeFace(geom, 1e-6).Face())


def _occ_points(geom, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.array([geom.Value(float(a), float(b)).Coord() for a, b in zip(u, v)])


def _read_step_m(path) -> tuple[np.ndarray, np.ndarray, float, float]:
    """OCC's STEP reader converting to metres: (box min, box max, volume m³, edge length m)."""
    before = Interface_Static.CVal_s("xstep.cascade.unit")  # a global of OCC: build123d's reader uses it too
    try:
        Interface_Static.SetCVal_s("xstep.cascade.unit", "M")
        reader = STEPControl_Reader()
        assert reader.ReadFile(str(path)) == 1
        reader.TransferRoots()
        shape = reader.OneShape()
    finally:
        Interface_Static.SetCVal_s("xstep.cascade.unit", before)
    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    lo, hi = _occ.box_corners(box)
    vol, lin = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, vol)
    BRepGProp.LinearProperties_s(shape, lin)
    return np.asarray(lo), np.asarray(hi), vol.Mass(), lin.Mass()


@pytest.fixture(scope="module")
def trimmed():
    """A small compass net on a 14 x 12 m dome (z from 4 m down to 0.24 m), trimmed at z = 2.5 m."""
    from gscad.compass import GuideCurves, compass_mesh

    x, y = np.meshgrid(np.linspace(-7, 7, 5), np.linspace(-6, 6, 5), indexing="ij")
    srf = gscad.Surface.from_points(np.stack([x, y, 4.0 - 0.04 * x * x - 0.05 * y * y], -1))
    u0, u1, v0, v1 = srf.bounds
    grid = compass_mesh(srf, GuideCurves.geodesic(srf, ((u0 + u1) / 2, (v0 + v1) / 2), angle=0.0), pitch=1.5)
    tg = grid.trim(gscad.surfaces.Plane(z=2.5))
    assert len(tg.supports) > 10
    return tg


# --------------------------------------------------------------------------------------- the table
def test_unit_scale_names_and_numbers():
    assert unit_scale("mm") == 1e-3 and unit_scale("cm") == 1e-2 and unit_scale("m") == 1.0
    assert unit_scale("in") == 0.0254 and unit_scale("ft") == 0.3048  # exact by definition (1959)
    assert unit_scale(" MM ") == 1e-3
    assert unit_scale(0.5) == 0.5 and unit_scale(2) == 2.0
    assert set(UNITS) == {"mm", "cm", "m", "in", "ft"}


@pytest.mark.parametrize("bad", ["furlong", "", "meters", 0.0, -1.0, math.nan, math.inf, True, None, [1.0]])
def test_bad_units_are_refused_with_the_valid_names(bad):
    with pytest.raises(InputError) as info:
        unit_scale(bad)
    for name in UNITS:
        assert repr(name) in str(info.value)


def test_bad_unit_refused_everywhere_a_unit_is_taken(trimmed):
    face = bd.Face.make_rect(20000, 10000)
    srf = gscad.Surface.from_face(face)
    with pytest.raises(InputError, match="unknown length unit 'yd'"):
        gscad.Surface.from_face(face, unit="yd")
    with pytest.raises(InputError, match="'mm'"):
        srf.to_face(unit="yd")
    with pytest.raises(InputError, match="'mm'"):
        trimmed.to_build123d(unit="yd")
    with pytest.raises(InputError, match="'mm'"):
        gscad.surfaces.cutting.as_cutting(face, unit="yd")
    with pytest.raises(InputError, match="'mm'"):
        gscad.surfaces.cut(srf, gscad.surfaces.Plane(z=0.0), unit="yd")
    # build123d writes STEP in its own units only: a number that is none of them is refused at once
    from gscad.fabrication.step import export_step

    with pytest.raises(InputError, match="build123d writes files in"):
        export_step(trimmed, "never-written.step", unit=0.5)


def test_input_unit_default_follows_the_kind_of_shape():
    face = bd.Face.make_rect(1, 1)
    assert input_unit(face) == "mm"  # a build123d (or cadquery) shape: their convention
    assert input_unit(face.wrapped) == "m"  # a raw TopoDS_Face: gscad's own geometry (to_topods)
    assert input_unit(face.wrapped, "in") == "in"


# ----------------------------------------------------------------------------------------- faces in
def test_face_drawn_in_mm_gives_a_surface_in_metres():
    # a 20,000 mm square is a 20 m square
    srf = gscad.Surface.from_face(bd.Face.make_rect(20000, 20000))
    u0, u1, v0, v1 = srf.bounds
    corners = srf.evaluate(np.array([u0, u1, u0, u1]), np.array([v0, v0, v1, v1]))
    np.testing.assert_allclose(np.sort(np.abs(corners[:, :2]).ravel()), 10.0, rtol=1e-12)
    assert srf.size == pytest.approx(20.0 * math.sqrt(2.0), rel=1e-12)
    assert srf.area() == pytest.approx(400.0, rel=1e-9)

    geom, poles_mm = _bspline_mm()
    srf = gscad.Surface.from_face(_face(geom))
    # poles scaled, weights and knots kept: the (u, v) parameterisation is that of the drawn surface
    np.testing.assert_allclose(srf.poles, poles_mm / 1000.0, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(srf.uknots, [0, 0, 0, 0, 1, 1, 1, 1])
    assert srf.weights[1, 2] == 1.3 and srf.weights[2, 1] == 0.8
    rng = np.random.default_rng(3)
    u, v = rng.random(50), rng.random(50)
    expected = _occ_points(geom, u, v) / 1000.0  # OCC on the surface as drawn, mm → m
    np.testing.assert_allclose(srf.evaluate(u, v), expected, rtol=0, atol=1e-9 * srf.size)


@pytest.mark.parametrize("unit, per_unit",
                         [("cm", 0.01), ("m", 1.0), ("in", 0.0254), ("ft", 0.3048), (0.1, 0.1)])
def test_face_in_other_units(unit, per_unit):
    geom, poles = _bspline_mm()  # the numbers, read in another unit
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 18,000 ft across is implausible, and says so (tested below)
        srf = gscad.Surface.from_face(_face(geom), unit=unit)
    np.testing.assert_allclose(srf.poles, poles * per_unit, rtol=1e-15, atol=1e-12)


def test_raw_topods_face_is_read_in_metres():
    geom, _ = _bspline_mm()
    srf = gscad.Surface.from_face(_face(geom))
    back = gscad.Surface.from_face(srf.to_topods())  # no conversion either way
    np.testing.assert_array_equal(back.poles, srf.poles)


# ----------------------------------------------------------------------------------- round trips out
def test_round_trip_through_build123d_in_mm():
    geom, poles_mm = _bspline_mm()
    srf = gscad.Surface.from_face(_face(geom))
    face = srf.to_build123d()
    assert isinstance(face, bd.Face)
    # the face is drawn in millimetres: its box is the drawn one
    box = face.bounding_box()
    # (boxes are widened by the face's tolerance, 1e-7 m = 1e-4 mm)
    assert box.size.X == pytest.approx(18000.0, abs=1e-3) and box.size.Y == pytest.approx(14000.0, abs=1e-3)
    back = gscad.Surface.from_face(face)
    np.testing.assert_allclose(back.poles, srf.poles, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(back.weights, srf.weights)
    np.testing.assert_array_equal(back.uknots, srf.uknots)
    u, v = np.linspace(0, 1, 7), np.linspace(1, 0, 7)
    np.testing.assert_allclose(back.evaluate(u, v), srf.evaluate(u, v), rtol=0, atol=1e-12 * srf.size)
    # in metres on request, and to_face is the same face
    box_m = srf.to_face(unit="m").bounding_box()
    assert box_m.size.X == pytest.approx(18.0, abs=1e-6)
    in_inches = gscad.Surface.from_face(srf.to_face(unit="in"), unit="in")
    np.testing.assert_allclose(in_inches.poles, srf.poles, rtol=1e-12, atol=0)


def test_export_step_of_build123d_shapes_with_builds123d_default_unit(tmp_path, trimmed):
    geom, _ = _bspline_mm()
    srf = gscad.Surface.from_face(_face(geom))
    # a surface: build123d's export_step (default unit mm) → gscad's reader → the same surface in metres
    bd.export_step(srf.to_build123d(), str(tmp_path / "surface.step"))
    back = gscad.Surface.read(tmp_path / "surface.step")
    assert back.size == pytest.approx(srf.size, rel=1e-9)
    u, v = np.linspace(0, 1, 5), np.linspace(0, 1, 5)
    np.testing.assert_allclose(back.evaluate(u, v), srf.evaluate(u, v), rtol=0, atol=1e-9 * srf.size)

    # a grid: the bars read back by OCC in metres span the trimmed nodes and supports
    bd.export_step(trimmed.to_build123d(), str(tmp_path / "bars.step"))
    lo, hi, _, length = _read_step_m(tmp_path / "bars.step")
    pts = np.vstack([trimmed.nodes[trimmed.valid], trimmed.supports])
    np.testing.assert_allclose(lo, pts.min(axis=0), atol=1e-6)
    np.testing.assert_allclose(hi, pts.max(axis=0), atol=1e-6)
    assert length == pytest.approx(trimmed.total_length, rel=1e-9)  # polylines: the sum of the chords


def test_fabrication_shapes_in_mm_and_gscads_own_step_in_metres(tmp_path, trimmed):
    from gscad.fabrication import export_step, fabricate

    fab = fabricate(trimmed, stock=12.0, layer_offset=0.068)
    axes = fab.to_build123d(solids=False)
    lengths_mm = sum(e.length for e in axes.edges())
    axes_m = fab.to_build123d(solids=False, unit="m")
    assert lengths_mm == pytest.approx(1000.0 * sum(e.length for e in axes_m.edges()), rel=1e-12)
    # build123d's default unit, gscad's export_step of the same shape (mm by default), gscad's own
    # export_step of the layered grid (metres): the same geometry read back in metres
    bd.export_step(axes, str(tmp_path / "bd.step"))
    export_step(axes, tmp_path / "shape.step")
    export_step(fab.layered, tmp_path / "own.step", solids=False)
    ref = _read_step_m(tmp_path / "own.step")
    assert ref[1][0] - ref[0][0] > 10.0  # metres: the 14 m dome, not 14 mm
    for name in ("bd.step", "shape.step"):
        got = _read_step_m(tmp_path / name)
        np.testing.assert_allclose(got[0], ref[0], atol=1e-6)
        np.testing.assert_allclose(got[1], ref[1], atol=1e-6)
        assert got[3] == pytest.approx(ref[3], rel=1e-9)


def test_cutting_faces_in_mm(trimmed):
    from gscad.surfaces.cutting import SurfaceCut, as_cutting

    # a horizontal face drawn 1000 mm above the ground: the kept side starts 1 m up
    ground = bd.Face.make_rect(40000, 40000).moved(bd.Location((0, 0, 1000)))
    cutting = as_cutting(ground)
    assert isinstance(cutting, SurfaceCut)
    assert cutting.signed_distance([0.0, 0.0, 3.0]) == pytest.approx(2.0, rel=1e-12)
    with pytest.warns(UserWarning, match="read as m"):  # 56 km across, read as metres on request
        assert as_cutting(ground, unit="m").signed_distance([0.0, 0.0, 3000.0]) == pytest.approx(2000.0)
    # and out again in mm
    box = cutting.to_face().bounding_box()
    assert box.min.Z == pytest.approx(1000.0, abs=1e-3) and box.size.X == pytest.approx(40000.0, abs=1e-3)
    # cut(): the same face, read as mm, cuts the dome at z = 1 m
    dome = trimmed.grid.surface
    c = gscad.surfaces.cut(dome, ground)
    np.testing.assert_allclose(c.outline_points[:, 2], 1.0, atol=1e-9)
    shape = c.to_build123d()
    assert shape.children[0].children[0].area == pytest.approx(1e6 * c.area, rel=1e-6)


# -------------------------------------------------------------------------------------- plausibility
def test_implausible_size_warns_with_the_unit_and_the_fix():
    face = bd.Face.make_rect(20, 10)  # 22.4 mm across: a gridshell drawn in metres, read as mm
    with pytest.warns(UserWarning,
                      match=r"0\.0224 m across \(read as mm\).*pass unit='m' if it was drawn in metres"):
        gscad.Surface.from_face(face)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gscad.Surface.from_face(face, unit="m")  # 22 m: plausible, silent
        gscad.Surface.from_face(bd.Face.make_rect(20000, 10000))
    with pytest.warns(UserWarning, match=r"2\.24e\+04 m across \(read as m\).*large.*unit='mm'"):
        gscad.Surface.from_face(bd.Face.make_rect(20000, 10000), unit="m")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gscad.Surface.from_face(face, unit="m", warn_size=False)


def test_check_size_bounds_and_file_hint():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_size(1.0, "m")
        check_size(1000.0, "m")  # the bounds are plausible
    with pytest.warns(UserWarning, match=r"0\.999 m across \(read as m\).*small"):
        check_size(0.999, "m")
    # 1500 m read as inches is 59,055 units: millimetres would make it 59 m, the first plausible guess
    with pytest.warns(UserWarning, match=r"read as in\).*pass units='mm' \(--units mm\)"):
        check_size(1500.0, "in", "the surface read from 'a.step'",
                   hint="pass units={other!r} (--units {other})")


def test_cadquery_faces_in_and_out_in_mm():
    cq = pytest.importorskip("cadquery")
    geom, poles_mm = _bspline_mm()
    face = cq.Face(BRepBuilderAPI_MakeFace(geom, 1e-6).Face())
    srf = gscad.Surface.from_face(face)
    np.testing.assert_allclose(srf.poles, poles_mm / 1000.0, rtol=1e-15, atol=1e-15)
    out = srf.to_cadquery()
    bb = out.BoundingBox()
    assert bb.xlen == pytest.approx(18000.0, rel=1e-9)
    back = gscad.Surface.from_face(out)
    np.testing.assert_allclose(back.poles, srf.poles, rtol=1e-12, atol=0)


def test_gltf_of_a_build123d_shape_in_mm_is_in_metres(tmp_path):
    import json
    import struct

    from gscad.fabrication import export_gltf

    def extent(path):  # glTF is metres, Y up: the POSITION accessors' bounds
        blob = path.read_bytes()
        (n,) = struct.unpack("<I", blob[12:16])
        doc = json.loads(blob[20:20 + n])
        acc = [a for a in doc["accessors"] if a.get("type") == "VEC3" and "min" in a]
        return np.max([a["max"] for a in acc], 0) - np.min([a["min"] for a in acc], 0)

    box = bd.Box(1000, 2000, 3000)  # mm: 1 x 2 x 3 m
    got = extent(export_gltf(box, tmp_path / "mm.glb", mesher="occ"))
    np.testing.assert_allclose(np.sort(got), [1.0, 2.0, 3.0], rtol=1e-6)
    got = extent(export_gltf(bd.Box(1, 2, 3), tmp_path / "m.glb", mesher="occ", unit="m"))
    np.testing.assert_allclose(np.sort(got), [1.0, 2.0, 3.0], rtol=1e-6)
