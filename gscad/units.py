"""Length units at gscad's boundaries: the one table of names and the size-plausibility check.

gscad works in metres inside. What comes in or goes out carries its own unit:

- build123d and cadquery shapes are in millimetres by convention (build123d's ``export_step`` writes
  millimetres unless told otherwise), so ``Surface.from_face``, ``as_cutting`` and every
  ``to_build123d`` / ``to_cadquery`` / ``to_face`` take ``unit="mm"`` by default;
- files carry their declared unit (STEP, IGES, 3DM); ``units=`` / ``--units`` override it;
- raw OpenCascade objects (``TopoDS_Shape``, ``Geom_*``: ``to_topods()``, ``Surface.occ``, a
  ``TopoDS_Face`` given to ``from_face``) carry no convention of their own: they are gscad's
  geometry, in metres, both ways.

So ``unit=None`` (the default of the functions that take shapes in) means 'mm' for a build123d or
cadquery object and 'm' for a raw OCC one (:func:`input_unit`); the functions that give shapes out
default to ``unit="mm"``. Round trips need no argument: ``Surface.from_face(srf.to_face())`` and
``Surface.from_face(srf.to_topods())`` are ``srf``.

``unit`` is a name of :data:`UNITS` ('mm', 'cm', 'm', 'in', 'ft') or a positive float, the number of
metres per unit (0.001 for millimetres).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Union

from gscad.errors import InputError

__all__ = ["UNITS", "Unit", "unit_scale", "unit_name", "input_unit", "check_size", "scale_shape",
           "build123d_unit", "PLAUSIBLE_SIZE"]

#: metres per unit, by name
UNITS: dict[str, float] = {
    "mm": 1e-3,
    "cm": 1e-2,
    "m": 1.0,
    "in": 0.0254,
    "ft": 0.3048,
}

#: a unit argument: a name of UNITS or metres per unit
Unit = Union[str, float]

#: the range of sizes (m, bounding-box diagonal) plausible for a gridshell; outside it a warning
PLAUSIBLE_SIZE: tuple[float, float] = (1.0, 1000.0)


def unit_scale(unit: Any) -> float:
    """Metres per ``unit``: ``unit_scale("mm") == 0.001``; a positive float is returned as it is.

    Raises:
        InputError: an unknown name (the message lists the valid ones), or a number that is not a
            finite positive float.
    """
    if isinstance(unit, str):
        key = unit.strip()
        if key in UNITS:
            return UNITS[key]
        if key.lower() in UNITS:
            return UNITS[key.lower()]
        raise InputError(f"unknown length unit {unit!r}: use one of {', '.join(repr(k) for k in UNITS)} "
                         "or a number of metres per unit (e.g. 0.001 for millimetres)")
    if isinstance(unit, bool) or not isinstance(unit, (int, float)):
        raise InputError(f"unit must be one of {', '.join(repr(k) for k in UNITS)} or a number of metres "
                         f"per unit, not {type(unit).__name__}")
    scale = float(unit)
    if not (math.isfinite(scale) and scale > 0.0):
        raise InputError(f"unit {unit!r} metres per unit must be a finite number > 0; "
                         f"or use one of {', '.join(repr(k) for k in UNITS)}")
    return scale


def unit_name(unit: Any) -> str:
    """How to say ``unit`` in a message: its name ('mm') or '<x> m per unit'."""
    scale = unit_scale(unit)
    for k, v in UNITS.items():
        if v == scale:
            return k
    return f"{scale:g} m per unit"


def input_unit(shape: Any, unit: Any = None) -> Any:
    """The unit a shape given to gscad is read in: ``unit`` when given, else the shape's convention.

    ``unit=None``: 'mm' for a build123d or cadquery object (they wrap their OCC shape on
    ``.wrapped``), 'm' for anything else: raw OCC objects (``TopoDS_Shape``, ``Geom_*``: gscad's own
    geometry, as ``to_topods()`` gives it) and numpy arrays. A given ``unit`` is checked (InputError
    if bad).
    """
    if unit is not None:
        unit_scale(unit)
        return unit
    return "mm" if hasattr(shape, "wrapped") else "m"


def check_size(size: float, unit: Any, what: str = "the shape", *, hint: str | None = None,
               stacklevel: int = 3) -> None:
    """Warn when ``size`` (m, after conversion from ``unit``) is implausible for a gridshell.

    Below 1 m or above 1 km across, a ``UserWarning`` names the unit assumed and how to change it,
    e.g. "the face is 0.019 m across (read as mm): pass unit='m' if it was drawn in metres".

    Args:
        size: the size in metres (e.g. the diagonal of the bounding box).
        unit: the unit the source was read as.
        what: what is measured, for the message ("the face", "the surface read from 'a.step'").
        hint: how to change the unit (default: "pass unit='<other>'" for functions taking ``unit=``;
            a file reader says "pass units='m' (--units m)").
        stacklevel: for ``warnings.warn``; the default points at the caller of the caller.
    """
    lo, hi = PLAUSIBLE_SIZE
    if not math.isfinite(size) or lo <= size <= hi:
        return
    name = unit_name(unit)
    scale = unit_scale(unit)
    # the first unit (metres, then millimetres, ...) that would have made the size plausible
    guesses = [k for k in ("m", "mm", "cm", "in", "ft") if lo <= size / scale * UNITS[k] <= hi]
    other = guesses[0] if guesses else ("m" if name != "m" else "mm")
    drawn = {"mm": "millimetres", "cm": "centimetres", "m": "metres", "in": "inches", "ft": "feet"}[other]
    if hint is None:
        hint = f"pass unit={other!r} if it was drawn in {drawn}"
    else:
        hint = hint.format(other=other, drawn=drawn)
    kind = "small" if size < lo else "large"
    warnings.warn(f"{what} is {size:.3g} m across (read as {name}), implausibly {kind} for a gridshell "
                  f"(expected {lo:g} m to {hi:g} m): {hint}", UserWarning, stacklevel=stacklevel)


def scale_shape(shape: Any, factor: float) -> Any:
    """A copy of the ``TopoDS_Shape`` scaled by ``factor`` about the origin (geometry, not a location).

    The copy is exact for B-splines (poles scaled, weights and knots kept); faces and edges come back
    as ``TopoDS_Face`` / ``TopoDS_Edge``; ``factor == 1`` returns ``shape`` itself.
    """
    if factor == 1.0:
        return shape
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Pnt, gp_Trsf

    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE

    from gscad import _occ

    trsf = gp_Trsf()
    trsf.SetScale(gp_Pnt(0.0, 0.0, 0.0), float(factor))
    out = BRepBuilderAPI_Transform(shape, trsf, True).Shape()
    kind = out.ShapeType()  # keep the type a face or an edge came in with (build123d wants TopoDS_Face...)
    if kind == TopAbs_FACE:
        return _occ.as_face(out)
    if kind == TopAbs_EDGE:
        return _occ.as_edge(out)
    return out


def build123d_unit(unit: Any) -> Any:
    """The ``build123d.Unit`` of ``unit`` (for ``export_step`` / ``export_gltf``): MM, CM, M, IN or FT.

    Raises:
        InputError: a unit build123d has no name for (a number other than those of :data:`UNITS`).
    """
    import build123d as bd

    name = unit_name(unit)
    members = {"mm": "MM", "cm": "CM", "m": "M", "in": "IN", "ft": "FT"}
    if name not in members:
        raise InputError(f"build123d writes files in {', '.join(repr(k) for k in UNITS)} only, not "
                         f"{name}: give the shape in one of those units")
    return getattr(bd.Unit, members[name])
