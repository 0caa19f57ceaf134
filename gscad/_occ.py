"""The one module that knows OpenCascade (OCP) versions.

gscad runs on OCP 7.9 (cadquery 2.8 + build123d 0.12) and OCP 8.0 (build123d 0.13). Everything
version-specific lives here: the collection classes (``TColgp_*`` on 7.9, ``OCP.collections`` on 8.0),
renamed calls, and the guard against the stale-curvature bug of OCP 8.0.1.1 (``IsCurvatureDefined``
must be called before ``MaxCurvature``). Other modules import plain, version-stable OCP names only.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from typing import Iterable, Iterator, Sequence

import numpy as np
import OCP
from OCP.Geom import Geom_BSplineSurface, Geom_RectangularTrimmedSurface, Geom_Surface
from OCP.GeomConvert import GeomConvert
from OCP.gp import gp_Pnt
from OCP.TopoDS import TopoDS, TopoDS_Face, TopoDS_Shape

from gscad.errors import GeometryError, InputError

try:  # OCP >= 8.0
    from OCP.collections import Array1_double as _Array1OfReal
    from OCP.collections import Array1_gp_Pnt as _Array1OfPnt
    from OCP.collections import Array1_gp_Pnt2d as _Array1OfPnt2d
    from OCP.collections import Array1_int as _Array1OfInteger
    from OCP.collections import Array2_double as _Array2OfReal
    from OCP.collections import Array2_gp_Pnt as _Array2OfPnt
    from OCP.collections import List_TopoDS_Shape as _ListOfShape

    OCP8 = True
except ImportError:  # OCP 7.x
    from OCP.TColgp import TColgp_Array1OfPnt as _Array1OfPnt
    from OCP.TColgp import TColgp_Array1OfPnt2d as _Array1OfPnt2d
    from OCP.TColgp import TColgp_Array2OfPnt as _Array2OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger as _Array1OfInteger
    from OCP.TColStd import TColStd_Array1OfReal as _Array1OfReal
    from OCP.TColStd import TColStd_Array2OfReal as _Array2OfReal
    from OCP.TopTools import TopTools_ListOfShape as _ListOfShape

    OCP8 = False

OCP_VERSION: str = getattr(OCP, "__version__", "8" if OCP8 else "7")

__all__ = [
    "OCP8",
    "OCP_VERSION",
    "arr1_pnt",
    "arr1_pnt2d",
    "arr2_pnt",
    "arr1_real",
    "arr2_real",
    "arr1_int",
    "list_of_shapes",
    "as_face",
    "as_edge",
    "bspline_surface",
    "nurbs_face",
    "bspline_arrays",
    "curvatures_at",
    "box_corners",
    "quiet",
]


def arr1_pnt(points: Sequence[Sequence[float]]):
    """(n, 3) → 1-based array of gp_Pnt."""
    a = _Array1OfPnt(1, len(points))
    for i, p in enumerate(points):
        a.SetValue(i + 1, gp_Pnt(*map(float, p)))
    return a


def arr1_pnt2d(points: Sequence[Sequence[float]]):
    """(n, 2) → 1-based array of gp_Pnt2d."""
    from OCP.gp import gp_Pnt2d

    a = _Array1OfPnt2d(1, len(points))
    for i, p in enumerate(points):
        a.SetValue(i + 1, gp_Pnt2d(*map(float, p)))
    return a


def arr2_pnt(grid: np.ndarray):
    """(n, m, 3) → 1-based Array2 of gp_Pnt, grid[i, j] at (i + 1, j + 1); i runs along U."""
    grid = np.asarray(grid, dtype=float)
    a = _Array2OfPnt(1, grid.shape[0], 1, grid.shape[1])
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            a.SetValue(i + 1, j + 1, gp_Pnt(*grid[i, j]))
    return a


def arr1_real(values: Iterable[float]):
    values = [float(x) for x in values]
    a = _Array1OfReal(1, len(values))
    for i, x in enumerate(values):
        a.SetValue(i + 1, x)
    return a


def arr2_real(values: np.ndarray):
    values = np.asarray(values, dtype=float)
    a = _Array2OfReal(1, values.shape[0], 1, values.shape[1])
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            a.SetValue(i + 1, j + 1, float(values[i, j]))
    return a


def arr1_int(values: Iterable[int]):
    values = [int(x) for x in values]
    a = _Array1OfInteger(1, len(values))
    for i, x in enumerate(values):
        a.SetValue(i + 1, x)
    return a


def list_of_shapes(shapes: Iterable[TopoDS_Shape]):
    out = _ListOfShape()
    for s in shapes:
        out.Append(s)
    return out


def as_face(shape: TopoDS_Shape) -> TopoDS_Face:
    """Downcast a shape to a face (``TopoDS.Face``; ``Face_s`` is gone on 8.0)."""
    return TopoDS.Face(shape)


def as_edge(shape: TopoDS_Shape):
    """Downcast a shape to an edge (``TopoDS.Edge``; ``Edge_s`` is gone on 8.0)."""
    return TopoDS.Edge(shape)


def box_corners(box) -> tuple[np.ndarray, np.ndarray]:
    """Bnd_Box → (min (3,), max (3,)). ``Bnd_Box.Get`` is broken on 8.0."""
    return np.array(box.CornerMin().Coord()), np.array(box.CornerMax().Coord())


def _clamp_bounds(b: tuple[float, ...], own: tuple[float, ...], uper: bool, vper: bool,
                  rtol: float = 1e-6) -> tuple[float, ...]:
    """(u0, u1, v0, v1) pulled back onto a non-periodic surface's own range when they exceed it by
    at most ``rtol`` of the span (CAD faces whose pcurves overshoot their surface by round-off)."""
    out = list(b)
    for k, periodic in ((0, uper), (2, vper)):
        lo, hi = own[k], own[k + 1]
        if periodic or not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        tol = rtol * max(hi - lo, 1e-12)
        if lo - tol <= out[k] < lo:
            out[k] = lo
        if hi < out[k + 1] <= hi + tol:
            out[k + 1] = hi
    return tuple(out)


def bspline_surface(surface: Geom_Surface, bounds: tuple[float, float, float, float] | None = None):
    """Any Geom_Surface → an equivalent, non-periodic Geom_BSplineSurface (a copy; rational stays exact).

    ``bounds`` (u0, u1, v0, v1) trims first; needed for infinite surfaces (planes) and trimmed faces.
    """
    if surface is None:
        raise GeometryError("the face has no underlying surface")
    s = surface
    if bounds is not None:
        own = s.Bounds()
        b = _clamp_bounds(tuple(float(x) for x in bounds), own, s.IsUPeriodic(), s.IsVPeriodic())
        if not all(np.isclose(b, own, rtol=0, atol=1e-12)):
            s = Geom_RectangularTrimmedSurface(s, b[0], b[1], b[2], b[3])
    if isinstance(s, Geom_BSplineSurface):
        s = s.Copy()
    else:
        try:
            s = GeomConvert.SurfaceToBSplineSurface_s(s)
        except Exception as exc:  # OCC raises Standard_DomainError for infinite surfaces
            raise GeometryError(
                f"cannot convert a {s.DynamicType().Name()} to a B-spline surface ({exc}); "
                "trim it to finite bounds first"
            ) from exc
    if not isinstance(s, Geom_BSplineSurface):  # pragma: no cover - conversion contract
        raise GeometryError("OpenCascade did not return a B-spline surface")
    if s.IsUPeriodic():
        s.SetUNotPeriodic()
    if s.IsVPeriodic():
        s.SetVNotPeriodic()
    return s


def nurbs_face(face: TopoDS_Face) -> TopoDS_Face:
    """``face`` itself when its surface is a B-spline; else the face converted exactly to a (rational)
    B-spline face, its trim curves re-expressed in the new surface's (u, v) (BRepBuilderAPI_NurbsConvert)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    if isinstance(BRep_Tool.Surface_s(face), Geom_BSplineSurface):
        return face
    try:
        with quiet():
            converted = BRepBuilderAPI_NurbsConvert(face, True).Shape()
    except Exception as exc:  # Standard_Failure on surfaces OCC cannot convert
        raise GeometryError(f"OpenCascade could not convert the face to a NURBS face ({exc})") from exc
    if converted.IsNull() or converted.ShapeType() != face.ShapeType():
        raise GeometryError("OpenCascade could not convert the face to a NURBS face")
    return as_face(converted)


def bspline_arrays(s: Geom_BSplineSurface) -> dict:
    """The numbers of a B-spline surface as numpy arrays.

    Returns a dict with ``poles`` (nu, nv, 3), ``weights`` (nu, nv) or None, ``uknots`` and ``vknots``
    (flat knot vectors with repeated knots), ``udegree``, ``vdegree``.
    """
    nu, nv = s.NbUPoles(), s.NbVPoles()
    poles = np.empty((nu, nv, 3))
    for i in range(nu):
        for j in range(nv):
            poles[i, j] = s.Pole(i + 1, j + 1).Coord()
    weights = None
    if s.IsURational() or s.IsVRational():
        weights = np.array([[s.Weight(i + 1, j + 1) for j in range(nv)] for i in range(nu)])

    def flat(nb, knot, mult):
        return np.repeat([knot(k) for k in range(1, nb + 1)], [mult(k) for k in range(1, nb + 1)])

    return {
        "poles": poles,
        "weights": weights,
        "uknots": flat(s.NbUKnots(), s.UKnot, s.UMultiplicity).astype(float),
        "vknots": flat(s.NbVKnots(), s.VKnot, s.VMultiplicity).astype(float),
        "udegree": s.UDegree(),
        "vdegree": s.VDegree(),
    }


def curvatures_at(surface: Geom_Surface, uv: np.ndarray) -> np.ndarray:
    """OCC's own principal curvatures at (n, 2) parameters → (n, 2) [kmax, kmin], NaN where undefined.

    ``IsCurvatureDefined`` is called first: on OCP 8.0.1.1 the first ``MaxCurvature`` after
    ``SetParameters`` is stale otherwise. Used as an independent reference in tests.
    """
    from OCP.GeomLProp import GeomLProp_SLProps

    props = GeomLProp_SLProps(surface, 2, 1e-9)
    out = np.full((len(uv), 2), np.nan)
    for k, (u, v) in enumerate(np.asarray(uv, dtype=float)):
        props.SetParameters(float(u), float(v))
        if props.IsCurvatureDefined():
            out[k] = props.MaxCurvature(), props.MinCurvature()
    return out


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence OCC's messenger and anything its C++ writes to stdout (STEP writers print statistics)."""
    from OCP.Message import Message, Message_Gravity

    printers = Message.DefaultMessenger_s().Printers()
    levels = []
    try:
        for p in printers:
            levels.append((p, p.GetTraceLevel()))
            p.SetTraceLevel(Message_Gravity.Message_Fail)
    except TypeError:  # the collection is not iterable on every binding
        pass
    saved = os.dup(1)
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 1)
            try:
                yield
            finally:
                os.dup2(saved, 1)
    finally:
        os.close(saved)
        for p, level in levels:
            p.SetTraceLevel(level)


def check_finite(name: str, array: np.ndarray) -> np.ndarray:
    """Raise InputError when ``array`` holds NaN or inf."""
    array = np.asarray(array, dtype=float)
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise InputError(f"{name} holds {bad} NaN or infinite values: give finite coordinates")
    return array


def harr1_pnt(points: Sequence[Sequence[float]]):
    """(n, 3) → 1-based *handle* array of gp_Pnt (``TColgp_HArray1OfPnt`` / ``HArray1_gp_Pnt``),
    as GeomAPI_Interpolate wants."""
    try:  # OCP >= 8.0
        from OCP.collections import HArray1_gp_Pnt as _HArray1OfPnt
    except ImportError:  # OCP 7.x
        from OCP.TColgp import TColgp_HArray1OfPnt as _HArray1OfPnt
    a = _HArray1OfPnt(1, len(points))
    for i, p in enumerate(points):
        a.SetValue(i + 1, gp_Pnt(*map(float, p)))
    return a


def label_sequence():
    """An empty sequence of TDF labels (``TDF_LabelSequence`` / ``Sequence_TDF_Label``) for XCAF queries."""
    try:  # OCP >= 8.0
        from OCP.collections import Sequence_TDF_Label as _LabelSequence
    except ImportError:  # OCP 7.x
        from OCP.TDF import TDF_LabelSequence as _LabelSequence
    return _LabelSequence()
