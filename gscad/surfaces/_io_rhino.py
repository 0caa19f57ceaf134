"""Rhino .3dm files (rhino3dm): surfaces and Brep faces as trimmed OCC faces, and the model's unit.

rhino3dm exposes a Brep's loops, trims and 3D edges but not the trims' 2D curves, so a face is
rebuilt in OCC from its NURBS surface and its loops' 3D edge curves (in trim order, reversed where
Rhino says so), projected onto the surface as pcurves (GeomProjLib); ShapeFix then joins the loops
within the model's tolerance and adds what is missing (seams, poles).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any, Callable

import numpy as np
from OCP.BRep import BRep_Builder
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace
from OCP.Geom import Geom_BSplineCurve, Geom_BSplineSurface
from OCP.GeomProjLib import GeomProjLib
from OCP.ShapeExtend import ShapeExtend_WireData
from OCP.ShapeFix import ShapeFix_Face
from OCP.TopoDS import TopoDS_Face

from gscad import _occ
from gscad.errors import InputError, MissingExtraError
from gscad.units import UNITS

__all__ = ["read_3dm"]

_PCURVE_TOL = 1e-8  # m: how closely a projected trim curve follows its 3D edge (exact on planes)

# metres per unit of a Rhino model (rhino3dm.UnitSystem names)
_RHINO_UNITS = {
    "Angstroms": 1e-10, "Nanometers": 1e-9, "Microns": 1e-6, "Millimeters": 1e-3, "Centimeters": 1e-2,
    "Decimeters": 0.1, "Meters": 1.0, "Dekameters": 10.0, "Hectometers": 100.0, "Kilometers": 1e3,
    "Microinches": 2.54e-8, "Mils": 2.54e-5, "Inches": 0.0254, "Feet": 0.3048, "Yards": 0.9144,
    "Miles": 1609.344,
}


def _homogeneous(points, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Rhino control points (weighted X, Y, Z, W) → (poles (n, 3), weights (n,))."""
    hom = np.array([(q.X, q.Y, q.Z, q.W) for q in (points[i] for i in range(count))], dtype=float)
    return hom[:, :3] / hom[:, 3:], hom[:, 3]


def _full_knots(knots) -> np.ndarray:
    """Rhino drops the two end knots of the usual flat knot vector: put them back."""
    k = [knots[i] for i in range(len(knots))]
    return np.array([k[0], *k, k[-1]], dtype=float)


def rhino_nurbs(srf, scale: float) -> Geom_BSplineSurface:
    """rhino3dm NurbsSurface → Geom_BSplineSurface in metres (same (u, v) as Rhino's NURBS form)."""
    nu, nv = srf.Points.CountU, srf.Points.CountV
    hom = np.array([[(lambda q: (q.X, q.Y, q.Z, q.W))(srf.Points[i, j]) for j in range(nv)]
                    for i in range(nu)], dtype=float)
    weights = hom[..., 3]
    poles = hom[..., :3] / weights[..., None] * scale
    uval, umult = np.unique(_full_knots(srf.KnotsU), return_counts=True)
    vval, vmult = np.unique(_full_knots(srf.KnotsV), return_counts=True)
    args = [_occ.arr2_pnt(poles)] + ([_occ.arr2_real(weights)] if srf.IsRational else [])
    return Geom_BSplineSurface(*args, _occ.arr1_real(uval), _occ.arr1_real(vval), _occ.arr1_int(umult),
                               _occ.arr1_int(vmult), srf.OrderU - 1, srf.OrderV - 1)


def _rhino_curve(curve, scale: float) -> Geom_BSplineCurve:
    """rhino3dm curve (an edge) → Geom_BSplineCurve in metres."""
    nurbs = curve.ToNurbsCurve()
    if nurbs is None:
        raise InputError("an edge has no NURBS form")
    poles, weights = _homogeneous(nurbs.Points, len(nurbs.Points))
    val, mult = np.unique(_full_knots(nurbs.Knots), return_counts=True)
    args = [_occ.arr1_pnt(poles * scale)] + ([_occ.arr1_real(weights)] if nurbs.IsRational else [])
    return Geom_BSplineCurve(*args, _occ.arr1_real(val), _occ.arr1_int(mult), nurbs.Order - 1)


def _surface_nurbs(rhino3dm, srf):
    nurbs = srf if isinstance(srf, rhino3dm.NurbsSurface) else srf.ToNurbsSurface()
    if nurbs is None:
        raise InputError("the surface has no NURBS form")
    return nurbs


def _untrimmed_face(geom: Geom_BSplineSurface) -> TopoDS_Face:
    return BRepBuilderAPI_MakeFace(geom, 1e-7).Face()


def _trimmed_face(rhino3dm, brep, face, scale: float, tol: float) -> TopoDS_Face:
    """The Brep face as an OCC face on its NURBS surface, bounded by its outer and inner loops."""
    geom = rhino_nurbs(_surface_nurbs(rhino3dm, face.UnderlyingSurface()), scale)
    kinds = (rhino3dm.BrepLoopType.Outer, rhino3dm.BrepLoopType.Inner, rhino3dm.BrepLoopType.Slit)
    builder = BRep_Builder()
    occ_face = TopoDS_Face()
    builder.MakeFace(occ_face, geom, tol)
    uses = Counter(t.EdgeIndex for loop in face.Loops for t in loop.Trims)
    wires = 0
    for loop in face.Loops:
        if loop.LoopType not in kinds:  # curves or points on the surface bound nothing
            continue
        data = ShapeExtend_WireData()
        for trim in loop.Trims:
            if trim.EdgeIndex < 0:  # a singular trim (a pole of the surface): ShapeFix adds it back
                continue
            curve = _rhino_curve(brep.Edges[trim.EdgeIndex], scale)
            edge = BRepBuilderAPI_MakeEdge(curve).Edge()
            if uses[trim.EdgeIndex] == 1:  # a seam (used twice) gets its two pcurves from ShapeFix
                pcurve = GeomProjLib.Curve2d_s(curve, curve.FirstParameter(), curve.LastParameter(), geom,
                                               _PCURVE_TOL)
                if pcurve is not None:
                    builder.UpdateEdge(edge, pcurve, occ_face, tol)
            data.Add(edge.Reversed() if trim.IsReversed else edge)
        if data.NbEdges():
            builder.Add(occ_face, data.Wire())
            wires += 1
    if wires == 0:
        occ_face = _untrimmed_face(geom)
    else:
        fix = ShapeFix_Face(occ_face)
        fix.SetPrecision(tol)
        fix.SetMaxTolerance(max(100 * tol, 1e-6))
        fix.Perform()
        occ_face = _occ.as_face(fix.Face())
    if face.OrientationIsReversed:
        occ_face = _occ.as_face(occ_face.Reversed())
    return occ_face


def read_3dm(p: Path) -> tuple[list[tuple[str, Callable[[float], TopoDS_Face]]], str, float]:
    """(faces as (name, make(scale metres per unit) → TopoDS_Face), unit name, metres per unit).

    The unit name is a key of :data:`gscad.units.UNITS` when there is one ('mm'), else Rhino's name;
    a model without unit ('None', 'Unset', custom) reads as metres, named ''.
    """
    try:
        import rhino3dm
    except ImportError as exc:
        raise MissingExtraError("rhino3dm", "rhino", "Reading .3dm files") from exc
    try:
        model = rhino3dm.File3dm.Read(str(p))
    except Exception:  # a corrupt archive
        model = None
    if model is None:
        raise InputError(f"'{p}' is not a readable Rhino .3dm file: check that it is complete; "
                         "save it again from Rhino if needed")
    system = getattr(model.Settings.ModelUnitSystem, "name", "None")
    scale = _RHINO_UNITS.get(system, 1.0)
    unit = next((k for k, v in UNITS.items() if v == scale), system.lower()) if system in _RHINO_UNITS else ""
    tol_file = float(model.Settings.ModelAbsoluteTolerance or 0.0)
    found: list[tuple[str, Callable[[float], TopoDS_Face]]] = []
    for obj in model.Objects:
        geom, name = obj.Geometry, (obj.Attributes.Name or "").strip()
        if isinstance(geom, rhino3dm.Extrusion):
            geom = geom.ToBrep(False)
        if isinstance(geom, rhino3dm.Brep):
            faces = [geom.Faces[k] for k in range(len(geom.Faces))]
            for k, face in enumerate(faces):
                label = name if len(faces) == 1 or not name else f"{name}[{k}]"

                def make(s: float, brep: Any = geom, face: Any = face) -> TopoDS_Face:
                    tol = tol_file * s if tol_file > 0 else 1e-7
                    return _trimmed_face(rhino3dm, brep, face, s, tol)

                found.append((label, make))
        elif isinstance(geom, rhino3dm.Surface):
            found.append((name, lambda s, srf=geom: _untrimmed_face(rhino_nurbs(_surface_nurbs(rhino3dm, srf), s))))
    return found, unit, scale
