"""Reading and writing design surfaces: STEP, IGES, BREP and Rhino .3dm.

STEP and IGES are read through an XCAF document, so the names a CAD program gives its objects (STEP
product names, IGES entity names) are available to choose a face. Lengths are converted to metres
from the unit the file declares (a STEP file in millimetres gives a surface in metres); BREP files
have no unit and are taken as metres; ``units=`` replaces the declared unit. Rhino files (.3dm) need
the ``rhino`` extra (rhino3dm); their faces keep their trims (outer loop and holes).

Every face is listed (:func:`list_faces`) with its kind, trimmed area and unit; one that cannot be
used is refused when it is read, with a one-line InputError saying why.

Writing: STEP (in millimetres, as CAD programs expect; converted back to metres on reading) and BREP
(the native OpenCascade format, exact). Files are written atomically: a temporary file in the same
folder replaced into place, so a failed write never leaves half a file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve2d, BRepAdaptor_Surface
from OCP.BRepGProp import BRepGProp
from OCP.BRepTools import BRepTools
from OCP.GeomAbs import GeomAbs_SurfaceType
from OCP.GProp import GProp_GProps
from OCP.STEPCAFControl import STEPCAFControl_Writer  # noqa: F401 - gscad._stepfile writes with it
from OCP.TCollection import TCollection_ExtendedString
from OCP.TDataStd import TDataStd_Name
from OCP.TopAbs import TopAbs_EDGE, TopAbs_WIRE
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS_Face
from OCP.XCAFDoc import XCAFDoc_DocumentTool

from gscad import _files, _occ, _stepfile
from gscad.errors import ExportError, GscadError, InputError
from gscad.surfaces._io_xcaf import new_doc, read_brep, read_xcaf
from gscad.surfaces.surface import Surface
from gscad.units import UNITS, check_size, scale_shape, unit_name, unit_scale

__all__ = ["read_surface", "write_surface", "list_faces", "FaceInfo", "READ_SUFFIXES", "WRITE_SUFFIXES"]

READ_SUFFIXES = (".step", ".stp", ".iges", ".igs", ".brep", ".3dm")
WRITE_SUFFIXES = (".step", ".stp", ".brep")

_KINDS = {
    GeomAbs_SurfaceType.GeomAbs_Plane: "plane", GeomAbs_SurfaceType.GeomAbs_Cylinder: "cylinder",
    GeomAbs_SurfaceType.GeomAbs_Cone: "cone", GeomAbs_SurfaceType.GeomAbs_Sphere: "sphere",
    GeomAbs_SurfaceType.GeomAbs_Torus: "torus", GeomAbs_SurfaceType.GeomAbs_BezierSurface: "bezier",
    GeomAbs_SurfaceType.GeomAbs_BSplineSurface: "bspline",
    GeomAbs_SurfaceType.GeomAbs_SurfaceOfRevolution: "revolution",
    GeomAbs_SurfaceType.GeomAbs_SurfaceOfExtrusion: "extrusion",
    GeomAbs_SurfaceType.GeomAbs_OffsetSurface: "offset",
}


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


@dataclass(frozen=True)
class FaceInfo:
    """One face found in a file.

    Attributes:
        index: position in file order.
        name: '' when unnamed; ``name[k]`` when several faces share a name.
        kind: its surface: 'bspline', 'bezier', 'plane', 'cylinder', 'cone', 'sphere', 'torus',
            'revolution', 'extrusion', 'offset', 'other', or 'none' (a face without a surface).
        area: m², of the trimmed face (NaN when it cannot be measured).
        trimmed: the face's boundary is not just the four sides of its (u, v) box (holes, a curved
            outline): the Surface is the whole box, :meth:`topods` keeps the trim.
        unit: the unit the file's numbers were read in ('mm', 'in', …; the declared one or ``units=``;
            'mm+in' when a STEP file mixes units).
        scale: metres per ``unit`` (NaN when mixed).
        declared: the unit the file declares ('' for BREP or a .3dm without unit).
    """

    index: int
    name: str
    kind: str
    area: float
    trimmed: bool
    unit: str
    scale: float
    declared: str
    _face: TopoDS_Face | None = field(default=None, repr=False, compare=False)
    _problem: str = field(default="", repr=False, compare=False)

    def topods(self) -> TopoDS_Face:
        """The trimmed face in metres on a B-spline surface: an analytic face converted exactly, so its
        (u, v) are those of :meth:`surface` (InputError if unusable)."""
        return self._convert(_occ.nurbs_face)

    def surface(self) -> Surface:
        """The face's surface in metres, restricted to the face's (u, v) box, with the face's trim as
        ``boundary`` (InputError if unusable)."""
        return self._convert(lambda face: Surface.from_face(face, unit="m", warn_size=False))

    def _convert(self, convert):
        if self._face is None:
            raise InputError(self._problem)
        try:
            return convert(self._face)
        except InputError:
            raise
        except GscadError as exc:  # converted, but its trim or surface is unusable (GeometryError)
            raise InputError(f"face {self.index} ({self.kind}) cannot be used: {_one_line(exc)}; export "
                             "it again or choose another face") from exc
        except Exception as exc:  # OCC's Standard_Failure on odd data
            raise InputError(f"face {self.index} ({self.kind}) could not be converted to a B-spline "
                             f"surface ({_one_line(exc)}): export it as a NURBS surface") from exc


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


def _unit_label(scale: float) -> str:
    """'mm' for 0.001 m, … ; '<x> m' for a unit without a short name."""
    return next((k for k, v in UNITS.items() if math.isclose(v, scale, rel_tol=1e-9)), f"{scale:g} m")


# ---------------------------------------------------------------------------------- face properties
def _is_trimmed(face: TopoDS_Face) -> bool:
    """True unless the face is bounded by one wire lying on the sides of its (u, v) box."""
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    tu, tv = 1e-6 * max(u1 - u0, 1e-12), 1e-6 * max(v1 - v0, 1e-12)
    wires = TopExp_Explorer(face, TopAbs_WIRE)
    count = 0
    while wires.More():
        count += 1
        wires.Next()
    if count != 1:
        return count > 1
    edges = TopExp_Explorer(face, TopAbs_EDGE)
    while edges.More():
        edge = edges.Current()
        edges.Next()
        edge = _occ.as_edge(edge)
        if BRep_Tool.Degenerated_s(edge):  # a pole of the surface
            continue
        curve = BRepAdaptor_Curve2d(edge, face)
        uv = np.array([curve.Value(t).Coord()
                       for t in np.linspace(curve.FirstParameter(), curve.LastParameter(), 7)])
        u, v = uv[:, 0], uv[:, 1]
        if not (np.all(abs(u - u0) < tu) or np.all(abs(u - u1) < tu)
                or np.all(abs(v - v0) < tv) or np.all(abs(v - v1) < tv)):
            return True
    return False


def _face_info(index: int, name: str, face: TopoDS_Face | None, problem: str, unit: str, scale: float,
               declared: str) -> FaceInfo:
    """Measure ``face`` (metres); a face OCC cannot measure is listed, with its problem kept for reading."""
    kind, area, trimmed = "other", math.nan, False
    if face is not None:
        try:
            if BRep_Tool.Surface_s(face) is None:
                kind, face = "none", None
                problem = (f"face {index} has no surface (only its boundary curves): "
                           "export the face with its surface")
            else:
                kind = _KINDS.get(BRepAdaptor_Surface(face, False).GetType(), "other")
                props = GProp_GProps()
                BRepGProp.SurfaceProperties_s(face, props, 1e-6)  # adaptive, relative error 1e-6
                area = abs(props.Mass())
                trimmed = _is_trimmed(face)
        except Exception as exc:  # broken topology: listed, refused when read
            face, problem = None, f"face {index} ({kind}) is broken ({_one_line(exc)}): repair or export it again"
    return FaceInfo(index, name, kind, area, trimmed, unit, scale, declared, face, problem)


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


def _override(units: str | float | None) -> float | None:
    if units is None:
        return None
    try:
        return unit_scale(units)
    except InputError as exc:
        raise InputError(f"units: {exc}") from exc


def _faces_3dm(p: Path, override: float | None, units) -> list[tuple[str, TopoDS_Face | None, str, str, float, str]]:
    from gscad.surfaces._io_rhino import read_3dm

    entries, declared, declared_scale = read_3dm(p)
    scale = declared_scale if override is None else override
    unit = (declared or "m") if override is None else unit_name(units)
    out = []
    for k, (name, make) in enumerate(entries):
        try:
            face, problem = make(scale), ""
        except GscadError as exc:
            face, problem = None, f"face {k}: {_one_line(exc)}"
        except Exception as exc:  # OCC could not rebuild the trims
            face, problem = None, (f"face {k}: its trim loops could not be rebuilt "
                                   f"({_one_line(exc)}): untrim or rebuild the face in Rhino")
        out.append((name, face, problem, unit, scale, declared))
    return out


def _faces_occ(p: Path, override: float | None, units) -> list[tuple[str, TopoDS_Face | None, str, str, float, str]]:
    suffix = p.suffix.lower()
    if suffix == ".brep":  # no unit: metres, or what units= says
        found, declared, factor = read_brep(p), "", 1.0 if override is None else override
        unit, scale = ("m", 1.0) if override is None else (unit_name(units), override)
    else:
        kind = "STEP" if suffix in (".step", ".stp") else "IGES"
        found, declared_scales = read_xcaf(p, kind)
        declared_scales = declared_scales or [1e-3]  # no unit context: OCC reads millimetres
        declared = "+".join(_unit_label(s) for s in declared_scales)
        if override is None:
            factor, unit = 1.0, declared
            scale = declared_scales[0] if len(declared_scales) == 1 else math.nan
        elif len(declared_scales) > 1:
            raise InputError(f"'{p.name}' declares several length units ({declared}): units= cannot "
                             "replace them all; omit units= (each part is converted from its own unit)")
        else:
            factor, unit, scale = override / declared_scales[0], unit_name(units), override
    out = []
    for k, (f, name) in enumerate(found):
        face: TopoDS_Face | None = None
        try:
            face, problem = _occ.as_face(scale_shape(f, factor)), ""
        except Exception as exc:
            problem = f"face {k} could not be scaled to metres ({_one_line(exc)})"
        out.append((name, face, problem, unit, scale, declared))
    return out


def list_faces(path: str | Path, units: str | float | None = None) -> list[FaceInfo]:
    """The faces a file holds, in file order: name, kind, trimmed area (m²), unit.

    Args:
        path: a .step/.stp, .iges/.igs, .brep or .3dm file.
        units: the unit of the numbers in the file: 'mm', 'cm', 'm', 'in', 'ft' (or metres per
            unit); None (default): the unit the file declares (metres for BREP).

    Names come from STEP product names / sub-shape labels, IGES entity names or Rhino object
    names; a name shared by several faces (a solid's faces) becomes ``name[k]``.

    Raises:
        InputError: missing, empty or unreadable file, unknown extension, bad ``units``.
        MissingExtraError: a .3dm file without rhino3dm installed (``pip install 'gscad[rhino]'``).
    """
    override = _override(units)
    p = _check_readable(path)
    rows = _faces_3dm(p, override, units) if p.suffix.lower() == ".3dm" else _faces_occ(p, override, units)
    names = _display_names([r[0] for r in rows])
    return [_face_info(k, names[k], *row[1:]) for k, row in enumerate(rows)]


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
                         "pass face=<index> or face='<name>' (--face on the command line) to choose one, "
                         "or face='all' to refit the faces as one sheet")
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


def read_surface(path: str | Path, face: int | str | None = None,
                 units: str | float | None = None) -> Surface:
    """Read a design surface from a .step/.stp, .iges/.igs, .brep or .3dm file.

    Args:
        path: the file. Lengths are converted to metres from the unit the file declares.
        face: which face when the file holds several: its index in file order (int) or its name
            (str: STEP product name, IGES entity name, Rhino object name; see :func:`list_faces`).
            With several faces and ``face=None`` an InputError lists them. ``face="all"``: every face
            of the file refitted as one NURBS sheet (:func:`gscad.surfaces.shell.from_shell`, 1 mm
            tolerance; its deviation on ``Surface.fit``, the union of the trims as ``boundary``), or
            an InputError saying why the faces are not one sheet.
        units: the unit of the numbers in the file ('mm', 'cm', 'm', 'in', 'ft'), replacing the
            declared one; None: the file's unit (metres for BREP).

    Returns:
        The face's surface in metres, restricted to the face's (u, v) box, with the face's trim as
        ``boundary`` (a :class:`~gscad.surfaces.FaceBoundary`: the default cutting outline).
        Analytic surfaces (planes, cylinders, spheres, …) are converted exactly to rational
        B-splines (a sphere stays a sphere), their trim curves with them.

    Raises:
        InputError: missing, empty or unreadable file, unknown extension, no face, bad ``face`` or
            ``units``, a face that cannot be converted (the message says why).
        MissingExtraError: a .3dm file without rhino3dm installed (``pip install 'gscad[rhino]'``).

    Warns:
        UserWarning: the surface is smaller than 1 m or larger than 1 km across (a unit mix-up?).
    """
    p = Path(path)
    faces = list_faces(path, units)
    if isinstance(face, str) and face.strip().lower() == "all":
        from gscad.surfaces.shell import from_shell

        if not faces:
            raise InputError(f"'{p.name}' holds no face: export the design surface itself")
        try:
            srf = from_shell([f.topods() for f in faces], unit="m", warn_size=False)
        except GscadError as exc:
            raise type(exc)(f"'{p.name}' (all {len(faces)} faces as one sheet): {exc}") from exc
        chosen = faces[0]
    else:
        chosen = _choose(faces, face, p)
        try:
            srf = chosen.surface()
        except InputError as exc:
            raise InputError(f"'{p.name}': {exc}") from exc
    check_size(srf.size, chosen.scale if math.isfinite(chosen.scale) else 1.0,
               f"the surface read from '{p.name}'",
               hint="pass units='{other}' (--units {other}) if it was drawn in {drawn}")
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
        surface: the Surface to write: one face, trimmed by ``surface.boundary`` when it has one (a face
            read from CAD keeps its trim), else its whole (u, v) box.
        path: the file to write; missing folders are created; an existing file is replaced.
        name: the STEP product name (what :func:`read_surface` ``face=`` and CAD programs show).

    Returns:
        The path written (a Path).
    """
    if not isinstance(surface, Surface):
        raise InputError(f"write_surface takes a gscad Surface, not {type(surface).__name__}")
    p = _file_path(path, WRITE_SUFFIXES, "write", f"Use one of {', '.join(WRITE_SUFFIXES)}")
    suffix = p.suffix.lower()
    face = surface.to_topods() if surface.boundary is None else surface.boundary.on(surface).to_topods()

    def write_brep(tmp: str) -> None:
        with _occ.quiet():
            ok = BRepTools.Write_s(face, tmp)
        if not ok:
            raise ExportError(f"OpenCascade could not write the BREP file '{p}'")

    def write_step(tmp: str) -> None:
        doc = new_doc()
        tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
        label = tool.AddShape(face, False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(str(name)))
        # a fixed header time stamp: the same surface gives the same bytes (gscad._stepfile)
        if not _stepfile.write_document(doc, tmp):
            raise ExportError(f"OpenCascade could not write the STEP file '{p}'")

    try:
        return _atomic(p, write_brep if suffix == ".brep" else write_step)
    except GscadError:
        raise
    except OSError as exc:
        raise ExportError(f"cannot write '{p}' ({exc}): check that the folder is writable") from exc
