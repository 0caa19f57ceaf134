"""Reading and writing design surfaces: STEP, IGES, BREP and Rhino .3dm.

STEP and IGES are read through an XCAF document, so the names a CAD program gives its objects (STEP
product names, IGES entity names) are available to choose a face. Lengths are converted to metres
from the unit the file declares (a STEP file in millimetres gives a surface in metres); BREP files
have no unit and are taken as metres. Rhino files (.3dm) need the ``rhino`` extra (rhino3dm).

Writing: STEP (in millimetres, as CAD programs expect; converted back to metres on reading) and BREP
(the native OpenCascade format, exact). Files are written atomically: a temporary file in the same
folder replaced into place, so a failed write never leaves half a file.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from OCP.BRep import BRep_Builder
from OCP.BRepTools import BRepTools
from OCP.IFSelect import IFSelect_ReturnStatus
from OCP.STEPCAFControl import STEPCAFControl_Reader, STEPCAFControl_Writer
from OCP.STEPControl import STEPControl_StepModelType
from OCP.TCollection import TCollection_ExtendedString
from OCP.TDataStd import TDataStd_Name
from OCP.TDF import TDF_Label
from OCP.TDocStd import TDocStd_Document
from OCP.TopAbs import TopAbs_FACE, TopAbs_FORWARD
from OCP.TopExp import TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS_Shape
from OCP.XCAFApp import XCAFApp_Application
from OCP.XCAFDoc import XCAFDoc_DocumentTool

from gscad import _files, _occ
from gscad.errors import ExportError, GscadError, InputError, MissingExtraError
from gscad.surfaces.surface import Surface

__all__ = ["read_surface", "write_surface", "list_faces", "FaceInfo", "READ_SUFFIXES", "WRITE_SUFFIXES"]

READ_SUFFIXES = (".step", ".stp", ".iges", ".igs", ".brep", ".3dm")
WRITE_SUFFIXES = (".step", ".stp", ".brep")

# metres per unit of a Rhino model (rhino3dm.UnitSystem names)
_RHINO_UNITS = {
    "Angstroms": 1e-10, "Nanometers": 1e-9, "Microns": 1e-6, "Millimeters": 1e-3, "Centimeters": 1e-2,
    "Decimeters": 0.1, "Meters": 1.0, "Dekameters": 10.0, "Hectometers": 100.0, "Kilometers": 1e3,
    "Microinches": 2.54e-8, "Mils": 2.54e-5, "Inches": 0.0254, "Feet": 0.3048, "Yards": 0.9144,
    "Miles": 1609.344, "None": 1.0, "Unset": 1.0,
}


@dataclass(frozen=True)
class FaceInfo:
    """One face found in a file: its position, its name (may be empty) and how to make its Surface."""

    index: int
    name: str
    _make: Any  # () -> Surface

    def surface(self) -> Surface:
        return self._make()


# ------------------------------------------------------------------------------------------ checks
def _file_path(path: str | Path, suffixes: tuple[str, ...], verb: str, hint: str) -> Path:
    """``path`` as a Path whose extension is one of ``suffixes``; InputError saying what to give if not."""
    try:
        p = Path(path).expanduser()
    except TypeError as exc:
        raise InputError(f"a file path is needed, not {type(path).__name__}") from exc
    if p.suffix.lower() not in suffixes:
        raise InputError(f"cannot {verb} '{p.name}': unknown extension '{p.suffix}'. {hint}")
    return p


def _check_readable(path: str | Path) -> Path:
    p = _file_path(path, READ_SUFFIXES, "read", f"Give a {', '.join(READ_SUFFIXES)} file "
                   "(export the surface as STEP from your CAD program)")
    suffix = p.suffix.lower()
    if not p.exists():
        raise InputError(f"file '{p}' does not exist: check the path")
    if not p.is_file():
        raise InputError(f"'{p}' is not a file: give the path of a {suffix} file")
    if p.stat().st_size == 0:
        raise InputError(f"file '{p}' is empty (0 bytes): export the surface again")
    return p


def _not_readable(p: Path, kind: str) -> InputError:
    return InputError(f"'{p}' is not a readable {kind} file: check that it was exported as {kind} "
                      "(not renamed from another format) and is complete; export it again if needed")


# ------------------------------------------------------------------------------------- XCAF (STEP, IGES)
def _new_doc() -> TDocStd_Document:
    doc = TDocStd_Document(TCollection_ExtendedString("XmlOcaf"))
    XCAFApp_Application.GetApplication_s().NewDocument(TCollection_ExtendedString("MDTV-XCAF"), doc)
    XCAFDoc_DocumentTool.SetLengthUnit_s(doc, 1.0)  # the document is in metres: readers convert into it
    return doc


def _label_name(label: TDF_Label) -> str:
    # FindAttribute on a label without a name crashes OCP 8.0 on XCAF sub-shape labels: ask first
    if label.IsNull() or not label.IsAttribute(TDataStd_Name.GetID_s()):
        return ""
    attr = TDataStd_Name()
    if label.FindAttribute(TDataStd_Name.GetID_s(), attr):
        return attr.Get().ToExtString().strip()
    return ""


class _FaceNames:
    """Names of faces keyed by their TShape: every located instance of a face finds the same name.

    OCP hashes a shape by its TShape and location but compares Python wrappers by identity, so the
    lookup hashes the unlocated face and confirms with ``IsPartner``.
    """

    def __init__(self) -> None:
        self._buckets: dict[int, list[tuple[TopoDS_Shape, str]]] = {}

    @staticmethod
    def _hash(face: TopoDS_Shape) -> int:
        return hash(face.Located(TopLoc_Location()).Oriented(TopAbs_FORWARD))

    def set(self, face: TopoDS_Shape, name: str, overwrite: bool = True) -> None:
        bucket = self._buckets.setdefault(self._hash(face), [])
        for k, (f, _) in enumerate(bucket):
            if f.IsPartner(face):
                if overwrite:
                    bucket[k] = (f, name)
                return
        bucket.append((face, name))

    def get(self, face: TopoDS_Shape) -> str:
        for f, name in self._buckets.get(self._hash(face), ()):
            if f.IsPartner(face):
                return name
        return ""


def _faces(shape: TopoDS_Shape) -> list[TopoDS_Shape]:
    out = []
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        out.append(explorer.Current())
        explorer.Next()
    return out


def _xcaf_faces(doc: TDocStd_Document) -> list[tuple[TopoDS_Shape, str]]:
    """Every face of the document with the name of its product (or sub-shape label)."""
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    names = _FaceNames()

    def visit(label: TDF_Label, inherited: str) -> None:
        name = _label_name(label) or inherited
        if tool.IsAssembly_s(label):
            comps = _occ.label_sequence()
            tool.GetComponents_s(label, comps)
            for i in range(1, comps.Length() + 1):
                visit(comps.Value(i), name)
        elif tool.IsReference_s(label):
            ref = TDF_Label()
            tool.GetReferredShape_s(label, ref)
            visit(ref, _label_name(label) or name)
        else:
            for f in _faces(tool.GetShape_s(label)):
                names.set(f, name, overwrite=False)
            subs = _occ.label_sequence()
            tool.GetSubShapes_s(label, subs)
            for i in range(1, subs.Length() + 1):
                sub_name = _label_name(subs.Value(i))
                if sub_name:
                    for f in _faces(tool.GetShape_s(subs.Value(i))):
                        names.set(f, sub_name)

    free = _occ.label_sequence()
    tool.GetFreeShapes(free)
    out = []
    for i in range(1, free.Length() + 1):
        label = free.Value(i)
        visit(label, "")
        for f in _faces(tool.GetShape_s(label)):  # located faces, in file order
            out.append((f, names.get(f)))
    return out


def _read_xcaf(p: Path, kind: str) -> list[tuple[TopoDS_Shape, str]]:
    if kind == "STEP":
        reader = STEPCAFControl_Reader()
    else:
        from OCP.IGESCAFControl import IGESCAFControl_Reader

        reader = IGESCAFControl_Reader()
    reader.SetNameMode(True)
    doc = _new_doc()
    try:
        with _occ.quiet():
            status = reader.ReadFile(str(p))
            ok = status == IFSelect_ReturnStatus.IFSelect_RetDone and reader.Transfer(doc)
    except Exception as exc:  # Standard_Failure while parsing or transferring
        raise _not_readable(p, kind) from exc
    if not ok:
        raise _not_readable(p, kind)
    return _xcaf_faces(doc)


def _read_brep(p: Path) -> list[tuple[TopoDS_Shape, str]]:
    shape = TopoDS_Shape()
    try:
        with _occ.quiet():
            ok = BRepTools.Read_s(shape, str(p), BRep_Builder())
    except Exception as exc:
        raise _not_readable(p, "BREP") from exc
    if not ok or shape.IsNull():
        raise _not_readable(p, "BREP")
    return [(f, "") for f in _faces(shape)]


# ------------------------------------------------------------------------------------------ Rhino
def _rhino_nurbs(srf, scale: float) -> Surface:
    """rhino3dm NurbsSurface → Surface (Rhino stores weighted control points and drops end knots)."""
    from gscad.surfaces.builders import from_poles

    nu, nv = srf.Points.CountU, srf.Points.CountV
    hom = np.array([[(lambda q: (q.X, q.Y, q.Z, q.W))(srf.Points[i, j]) for j in range(nv)]
                    for i in range(nu)], dtype=float)
    weights = hom[..., 3]
    poles = hom[..., :3] / weights[..., None] * scale
    ku = [srf.KnotsU[k] for k in range(len(srf.KnotsU))]
    kv = [srf.KnotsV[k] for k in range(len(srf.KnotsV))]
    uknots = np.array([ku[0], *ku, ku[-1]])
    vknots = np.array([kv[0], *kv, kv[-1]])
    w = weights if srf.IsRational else None
    return from_poles(poles, w, uknots, vknots, srf.OrderU - 1, srf.OrderV - 1)


def _rhino_faces(p: Path) -> list[FaceInfo]:
    try:
        import rhino3dm
    except ImportError as exc:
        raise MissingExtraError("rhino3dm", "rhino", "Reading .3dm files") from exc
    model = rhino3dm.File3dm.Read(str(p))
    if model is None:
        raise _not_readable(p, "Rhino .3dm")
    unit = getattr(model.Settings.ModelUnitSystem, "name", "Meters")
    scale = _RHINO_UNITS.get(unit, 1.0)
    found: list[tuple[str, Any]] = []
    for obj in model.Objects:
        geom, name = obj.Geometry, (obj.Attributes.Name or "").strip()
        if isinstance(geom, rhino3dm.Extrusion):
            geom = geom.ToBrep(False)
        if isinstance(geom, rhino3dm.Brep):
            faces = [geom.Faces[k] for k in range(len(geom.Faces))]
            for k, face in enumerate(faces):
                label = name if len(faces) == 1 or not name else f"{name}[{k}]"
                found.append((label, face.UnderlyingSurface()))
        elif isinstance(geom, rhino3dm.Surface):
            found.append((name, geom))
    out = []
    for k, (label, srf) in enumerate(found):
        def make(srf=srf):
            nurbs = srf.ToNurbsSurface() if not isinstance(srf, rhino3dm.NurbsSurface) else srf
            if nurbs is None:
                raise InputError(f"a surface of '{p.name}' has no NURBS form")
            return _rhino_nurbs(nurbs, scale)
        out.append(FaceInfo(k, label, make))
    return out


# ----------------------------------------------------------------------------------------- public
def _display_names(raw: list[str]) -> list[str]:
    """Names shared by several faces become ``name[0]``, ``name[1]``…; unnamed faces stay ''."""
    counts: dict[str, int] = {}
    for n in raw:
        counts[n] = counts.get(n, 0) + 1
    seen: dict[str, int] = {}
    out = []
    for n in raw:
        if n and counts[n] > 1:
            out.append(f"{n}[{seen.get(n, 0)}]")
            seen[n] = seen.get(n, 0) + 1
        else:
            out.append(n)
    return out


def list_faces(path: str | Path) -> list[FaceInfo]:
    """The faces a file holds, in file order, with their names ('' when unnamed).

    Names come from STEP product names / sub-shape labels, IGES entity names or Rhino object
    names; a name shared by several faces (a solid's faces) becomes ``name[k]``.
    """
    p = _check_readable(path)
    suffix = p.suffix.lower()
    if suffix == ".3dm":
        return _rhino_faces(p)
    if suffix in (".step", ".stp"):
        found = _read_xcaf(p, "STEP")
    elif suffix in (".iges", ".igs"):
        found = _read_xcaf(p, "IGES")
    else:
        found = _read_brep(p)
    names = _display_names([n for _, n in found])
    return [FaceInfo(k, names[k], (lambda f=f: Surface.from_face(f, unit="m", warn_size=False))) for k, (f, _) in enumerate(found)]


def _listing(faces: list[FaceInfo], limit: int = 20) -> str:
    items = [f"{f.index}: '{f.name}'" if f.name else f"{f.index}: (unnamed)" for f in faces[:limit]]
    more = f", … ({len(faces) - limit} more)" if len(faces) > limit else ""
    return ", ".join(items) + more


def _choose(faces: list[FaceInfo], face: int | str | None, p: Path) -> FaceInfo:
    if not faces:
        raise InputError(f"'{p.name}' holds no face (only points, curves or an empty model): "
                         "export the design surface itself")
    if face is None:
        if len(faces) == 1:
            return faces[0]
        raise InputError(f"'{p.name}' holds {len(faces)} faces ({_listing(faces)}): "
                         "pass face=<index> or face='<name>' to choose one")
    if isinstance(face, (bool, np.bool_)) or not isinstance(face, (int, np.integer, str)):
        raise InputError(f"face must be an index (int) or a name (str), not {face!r}")
    if isinstance(face, str):
        exact = [f for f in faces if f.name == face]
        if len(exact) == 1:
            return exact[0]
        shared = [f for f in faces if f.name.startswith(face + "[")]
        if shared:
            raise InputError(f"the name '{face}' labels {len(shared)} faces in '{p.name}' "
                             f"({_listing(shared)}): pass one of those names or an index")
        raise InputError(f"no face named '{face}' in '{p.name}'; it holds {_listing(faces)}: "
                         "pass one of these names or an index")
    k = int(face)
    if not -len(faces) <= k < len(faces):
        raise InputError(f"face index {k} is out of range: '{p.name}' holds {len(faces)} faces "
                         f"({_listing(faces)})")
    return faces[k]


def read_surface(path: str | Path, face: int | str | None = None) -> Surface:
    """Read a design surface from a .step/.stp, .iges/.igs, .brep or .3dm file.

    Args:
        path: the file. Lengths are converted to metres from the unit the file declares.
        face: which face when the file holds several: its index in file order (int) or its name
            (str: STEP product name, IGES entity name, Rhino object name; see :func:`list_faces`).
            With several faces and ``face=None`` an InputError lists them.

    Returns:
        The face's surface as a Surface, trimmed to the face's parameter bounds (STEP, IGES, BREP) or
        the untrimmed NURBS surface (.3dm). Rational surfaces stay exact (a sphere stays a sphere).

    Raises:
        InputError: missing, empty or unreadable file, unknown extension, no face, bad ``face``.
        MissingExtraError: a .3dm file without rhino3dm installed (``pip install 'gscad[rhino]'``).
    """
    faces = list_faces(path)
    chosen = _choose(faces, face, Path(path))
    try:
        srf = chosen.surface()
    except GscadError:
        raise
    except Exception as exc:
        raise InputError(f"face {chosen.index} of '{Path(path).name}' could not be converted to a "
                         f"B-spline surface ({exc}); export it as a NURBS surface") from exc
    if srf.size < 0.05:
        warnings.warn(f"the surface read from '{Path(path).name}' is only {srf.size:.3g} m across: if the "
                      "model was drawn in metres but the file says millimetres, scale it (gscad works in m)",
                      stacklevel=2)
    return srf


def _atomic(path: Path, write) -> Path:
    """Run ``write(tmp)`` (an OCC writer taking a file name) on a temporary file, then move it to ``path``."""
    with _files.atomic_path(path) as tmp:
        write(str(tmp))
        if os.path.getsize(tmp) == 0:
            raise ExportError(f"OpenCascade wrote an empty file for '{path}'")
    return path


def write_surface(surface: Surface, path: str | Path, *, name: str = "surface") -> Path:
    """Write ``surface`` as a STEP (.step/.stp, AP214, millimetres) or BREP (.brep) file, atomically.

    Args:
        surface: the Surface to write (one untrimmed face).
        path: the file to write; missing folders are created; an existing file is replaced.
        name: the STEP product name (what :func:`read_surface` ``face=`` and CAD programs show).

    Returns:
        The path written (a Path).
    """
    if not isinstance(surface, Surface):
        raise InputError(f"write_surface takes a gscad Surface, not {type(surface).__name__}")
    p = _file_path(path, WRITE_SUFFIXES, "write", f"Use one of {', '.join(WRITE_SUFFIXES)}")
    suffix = p.suffix.lower()
    face = surface.to_topods()

    def write_brep(tmp: str) -> None:
        with _occ.quiet():
            ok = BRepTools.Write_s(face, tmp)
        if not ok:
            raise ExportError(f"OpenCascade could not write the BREP file '{p}'")

    def write_step(tmp: str) -> None:
        doc = _new_doc()
        tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
        label = tool.AddShape(face, False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(str(name)))
        writer = STEPCAFControl_Writer()
        writer.SetNameMode(True)
        with _occ.quiet():
            ok = writer.Transfer(doc, STEPControl_StepModelType.STEPControl_AsIs)
            status = writer.Write(tmp) if ok else None
        if status != IFSelect_ReturnStatus.IFSelect_RetDone:
            raise ExportError(f"OpenCascade could not write the STEP file '{p}'")

    try:
        return _atomic(p, write_brep if suffix == ".brep" else write_step)
    except GscadError:
        raise
    except OSError as exc:
        raise ExportError(f"cannot write '{p}' ({exc}): check that the folder is writable") from exc
