"""Tests of gscad.fabrication.gltf: a valid glTF 2.0 container, named meshes, tubes of the right radius."""

from __future__ import annotations

import base64
import json
import math
import struct

import numpy as np
import pytest
import trimesh

from gscad.errors import InputError
from gscad.fabrication import bracing, layered
from gscad.fabrication.gltf import export_gltf, sphere_mesh, tube_mesh


def _read_glb(path):
    data = path.read_bytes()
    magic, version, total = struct.unpack("<III", data[:12])
    assert (magic, version, total) == (0x46546C67, 2, len(data))  # "glTF", version 2, whole length
    jlen, jtype = struct.unpack("<II", data[12:20])
    assert jtype == 0x4E4F534A  # JSON chunk
    doc = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack("<II", data[20 + jlen:28 + jlen])
    assert btype == 0x004E4942 and blen == doc["buffers"][0]["byteLength"]
    return doc, data[28 + jlen:28 + jlen + blen]


def _accessor(doc, blob, k):
    acc = doc["accessors"][k]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5125: np.uint32}[acc["componentType"]]
    width = {"VEC3": 3, "SCALAR": 1}[acc["type"]]
    a = np.frombuffer(blob, dtype, acc["count"] * width, view["byteOffset"])
    return a.reshape(acc["count"], width) if width > 1 else a


def test_glb_structure_names_and_geometry(cylinder_grid, tmp_path):
    lg = layered(cylinder_grid, 0.068)
    br = bracing(cylinder_grid, "a", layer_offset=0.068)
    doc, blob = _read_glb(export_gltf(lg, tmp_path / "g.glb", bracing=br))
    names = [n["name"] for n in doc["nodes"]]
    assert names[:2] == ["gridshell", "family_0"]
    for b in lg.bars:
        assert b.name in names
    for m in br.members:
        assert m.name in names
    # every vertex of a bar's mesh is one tube radius from its axis (Y-up: (x, y, z) -> (x, z, -y))
    b = sorted(lg.bars, key=lambda b: (b.family, b.index, b.name))[0]
    mesh = next(m for m in doc["meshes"] if m["name"] == b.name)
    prim = mesh["primitives"][0]
    v = _accessor(doc, blob, prim["attributes"]["POSITION"]).astype(float)
    xyz = np.stack([v[:, 0], -v[:, 2], v[:, 1]], -1)
    sides, q = 12, len(b.axis)
    centres = np.repeat(b.axis, sides, axis=0)
    assert len(xyz) == 2 * q * sides  # the outer and the inner wall; the caps share their rims
    np.testing.assert_allclose(np.linalg.norm(xyz[:q * sides] - centres, axis=1), 0.0417 / 2, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(xyz[q * sides:] - centres, axis=1), 0.0417 / 2 - 0.0035, atol=1e-6)
    idx = _accessor(doc, blob, prim["indices"])
    assert idx.max() < len(v) and len(idx) % 3 == 0
    acc = doc["accessors"][prim["attributes"]["POSITION"]]
    np.testing.assert_allclose(acc["min"], v.min(axis=0), atol=0)


def test_gltf_json_embeds_the_buffer(cylinder_grid, tmp_path):
    path = export_gltf(layered(cylinder_grid), tmp_path / "g.gltf", supports=False)
    doc = json.loads(path.read_text())
    uri = doc["buffers"][0]["uri"]
    assert uri.startswith("data:application/octet-stream;base64,")
    assert len(base64.b64decode(uri.split(",", 1)[1])) == doc["buffers"][0]["byteLength"]
    assert "supports" not in [n["name"] for n in doc["nodes"]]


def _signed_volume(v, t):
    """Volume enclosed by a closed triangle mesh (divergence theorem), > 0 when it faces outwards."""
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


def _edges_paired(t):
    """Every directed edge of the triangles appears once and its reverse once (closed, consistently wound)."""
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    fwd = {tuple(x) for x in e.tolist()}
    return len(fwd) == len(e) and all((b, a) in fwd for a, b in fwd)


def test_meshes_closed_forms():
    axis = np.stack([np.linspace(0, 2, 5), np.zeros(5), np.zeros(5)], -1)
    v, n, t = tube_mesh(axis, 0.5, sides=8, caps=False)
    assert v.shape == (40, 3) and t.shape == (2 * 8 * 4, 3)
    np.testing.assert_allclose(np.hypot(v[:, 1], v[:, 2]), 0.5)  # on the cylinder of radius 0.5 about x
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    # closed tube: two walls and two annular caps; the volume of the octagonal annulus times the length
    v, n, t = tube_mesh(axis, 0.5, sides=8, inner=0.3)
    assert v.shape == (80, 3) and t.shape == (2 * (2 * 8 * 4) + 2 * 2 * 8, 3)
    assert _edges_paired(t)
    octagon = 8 / 2 * math.sin(2 * math.pi / 8)  # area of the regular octagon of circumradius 1
    assert _signed_volume(v, t) == pytest.approx(octagon * (0.5**2 - 0.3**2) * 2.0, rel=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    # solid rod: discs with a centre vertex each
    v, n, t = tube_mesh(axis, 0.5, sides=8)
    assert v.shape == (42, 3) and _edges_paired(t)
    assert _signed_volume(v, t) == pytest.approx(octagon * 0.5**2 * 2.0, rel=1e-12)
    v, n, t = sphere_mesh(np.array([1.0, 2.0, 3.0]), 2.0)
    np.testing.assert_allclose(np.linalg.norm(v - [1, 2, 3], axis=1), 2.0)
    assert _edges_paired(t) and _signed_volume(v, t) > 0
    with pytest.raises(InputError, match="inner"):
        tube_mesh(axis, 0.5, inner=0.5)


def test_glb_tubes_are_watertight_solids_of_the_tube_volume(cylinder_grid, tmp_path):
    # an independent reader (trimesh): every bar and bracing member is a closed, consistently wound mesh
    # whose volume is the 12-gon annulus times the axis polyline's length: pi (ro^2 - ri^2) L times the
    # tessellation's area ratio sin(2 pi / 12) / (2 pi / 12) = 0.955, up to the bends of the axis: each
    # ring is square to the tangent at its sample, tilted by half the turning angle t between two
    # segments from the segment's own square section, a relative change of ~t^2 / 8 (3e-4 here):
    # allowed t_max^2 / 4, plus the float32 rounding of the file's vertices across the wall
    # (2 eps |x|max / (ro - ri))
    from gscad.materials import Tube

    lg = layered(cylinder_grid, 0.068)
    br = bracing(cylinder_grid, "a", layer_offset=0.068)
    tube = Tube(0.0417, 0.0035)
    scene = trimesh.load(export_gltf(lg, tmp_path / "g.glb", bracing=br, section=tube))
    ro, ri = tube.diameter / 2, tube.diameter / 2 - tube.thickness
    ratio = math.sin(2 * math.pi / 12) / (2 * math.pi / 12)
    axes = {b.name: b.axis for b in lg.bars} | {m.name: m.axis for m in br.members}
    checked = 0
    for name, mesh in scene.geometry.items():
        if name.startswith("support"):
            assert mesh.is_watertight
            continue
        axis = axes[name] @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]).T  # glTF is Y up
        seg = np.diff(axis, axis=0)
        length = float(np.linalg.norm(seg, axis=1).sum())
        u = seg / np.linalg.norm(seg, axis=1, keepdims=True)
        turn = float(np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1, 1)).max(initial=0.0))
        tol = turn**2 / 4 + 2 * float(np.finfo(np.float32).eps) * float(np.abs(axis).max() + ro) / (ro - ri)
        assert mesh.is_watertight and mesh.is_winding_consistent, name
        assert mesh.volume == pytest.approx(math.pi * (ro**2 - ri**2) * length * ratio, rel=tol), name
        assert mesh.volume == pytest.approx(math.pi * (ro**2 - ri**2) * length, rel=1 - ratio + tol), name
        checked += 1
    assert checked == len(axes)
    # any section other than a Tube is drawn as a solid rod of its outer-fibre radius (a 60 x 40 mm lath:
    # v_n = 0.02 m): discs at the ends, volume pi r^2 L (tessellated)
    from gscad.materials import Rectangle

    lath = Rectangle(0.06, 0.04)
    scene = trimesh.load(export_gltf(lg, tmp_path / "rod.glb", section=lath, supports=False))
    b = lg.bars[0]
    mesh = scene.geometry[b.name]
    length = float(np.linalg.norm(np.diff(b.axis, axis=0), axis=1).sum())
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(math.pi * 0.02**2 * length * ratio, rel=2e-3)  # t_max = 0.05 rad


def test_bad_suffix(cylinder_grid, tmp_path):
    with pytest.raises(InputError, match="glb"):
        export_gltf(layered(cylinder_grid), tmp_path / "g.obj")


def test_occ_reads_the_glb_back_with_the_names(tmp_path):
    # an independent reader: OpenCascade's RWGltf_CafReader into an XCAF document
    from OCP.Message import Message_ProgressRange
    from OCP.RWGltf import RWGltf_CafReader
    from OCP.TCollection import TCollection_AsciiString, TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    from fabrication_helpers import make_cylinder_grid
    from gscad import _occ

    lg = layered(make_cylinder_grid(ni_half=8, nj=3), 0.068)
    path = export_gltf(lg, tmp_path / "small.glb")
    doc = TDocStd_Document(TCollection_ExtendedString("XmlOcaf"))
    XCAFApp_Application.GetApplication_s().NewDocument(TCollection_ExtendedString("MDTV-XCAF"), doc)
    reader = RWGltf_CafReader()
    reader.SetDocument(doc)
    with _occ.quiet():
        assert reader.Perform(TCollection_AsciiString(str(path)), Message_ProgressRange())
    seq = _occ.label_sequence()
    XCAFDoc_DocumentTool.ShapeTool_s(doc.Main()).GetShapes(seq)
    names = set()
    for i in range(1, seq.Length() + 1):
        attr = TDataStd_Name()
        if seq.Value(i).FindAttribute(TDataStd_Name.GetID_s(), attr):
            names.add(attr.Get().ToExtString())
    assert {b.name for b in lg.bars} <= names
