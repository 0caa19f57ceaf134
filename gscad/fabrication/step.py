"""3D models of the gridshell for CAD (STEP), viewers (ocp_vscode) and cadquery.

Each bar is a tube solid (the section's annulus swept along the bar's axis on its layer, a smooth
B-spline through the measured axis samples), named after the bar and coloured per family; bracing
members likewise (group "bracing" for bracing layer 2, "bracing_layer_3" for the b-diagonals of pattern
"both"); supports are small spheres (group "supports", or "supports_moved_by_match_shape" when the layered
grid's ``info["supports_note"]`` says they were moved). ``solids=False`` writes the centre lines only (named
edges).

Units (see :mod:`gscad.units`): the shapes are built in metres; ``to_build123d``, ``flat_to_build123d``
and ``to_cadquery`` hand them out in ``unit`` (default 'mm', the build123d/cadquery convention, so
``build123d.export_step(to_build123d(model), path)`` with build123d's default unit has the right
size). gscad's own ``export_step`` / ``export_step_flat`` write metres and the file says so (CAD
programs convert on reading).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from gscad import _files, _occ
from gscad.errors import ExportError, GeometryError, InputError, MissingExtraError
from gscad.fabrication.flat import BRACING_COLOUR, FAMILY_COLOURS, FlatGrid
from gscad.fabrication.layers import LayeredGrid, layered
from gscad.materials import Section, Tube
from gscad.units import Unit, build123d_unit, scale_shape, unit_scale

__all__ = ["bracing_groups", "tube_solid", "centre_line", "to_build123d", "flat_to_build123d", "export_step", "export_step_flat",
           "to_cadquery", "as_layered"]

SUPPORT_COLOUR = "#404040"


def _rgb(hex_colour: str) -> tuple[float, float, float]:
    h = hex_colour.lstrip("#")
    return tuple(int(h[k:k + 2], 16) / 255.0 for k in (0, 2, 4))  # type: ignore[return-value]


def as_layered(model: Any, layer_offset: float = 0.0) -> LayeredGrid:
    """A LayeredGrid as it is, or a TrimmedGrid put on its layers."""
    if isinstance(model, LayeredGrid):
        return model
    if hasattr(model, "bars") and hasattr(model, "grid"):
        return layered(model, layer_offset)
    raise InputError(f"expected a LayeredGrid or a TrimmedGrid, not {type(model).__name__}")


def _spine_curve(points: np.ndarray):
    """A B-spline through (q, 3) points (a straight segment for 2 points or collinear ones)."""
    from OCP.GC import GC_MakeSegment
    from OCP.GeomAPI import GeomAPI_Interpolate
    from OCP.gp import gp_Pnt

    pts = np.asarray(points, float)
    if len(pts) < 2:
        raise GeometryError("a tube axis needs at least two points")
    if len(pts) == 2:
        return GC_MakeSegment(gp_Pnt(*pts[0]), gp_Pnt(*pts[1])).Value()
    it = GeomAPI_Interpolate(_occ.harr1_pnt(pts), False, 1e-9)
    it.Perform()
    if not it.IsDone():
        raise GeometryError("OpenCascade could not interpolate a tube axis (coincident points?)")
    return it.Curve()


def centre_line(points: np.ndarray):
    """The smooth axis through (q, 3) points as a TopoDS_Edge."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge

    return BRepBuilderAPI_MakeEdge(_spine_curve(points)).Edge()


def tube_solid(points: np.ndarray, section: Section, name: str = "bar"):
    """A tube solid (TopoDS_Shape) swept along the smooth axis through (q, 3) points.

    A Tube section gives an annulus, any other section a full circle of its outer-fibre diameter.
    """
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
    from OCP.BRepOffsetAPI import BRepOffsetAPI_MakePipe
    from OCP.GeomFill import GeomFill_Trihedron
    from OCP.gp import gp_Ax2, gp_Circ, gp_Dir, gp_Pnt, gp_Vec

    curve = _spine_curve(points)
    spine = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(curve).Edge()).Wire()
    p, v = gp_Pnt(), gp_Vec()
    curve.D1(curve.FirstParameter(), p, v)
    if v.Magnitude() < 1e-12:
        raise GeometryError(f"{name}: the tube axis has no tangent at its start")
    ax = gp_Ax2(p, gp_Dir(v))
    if isinstance(section, Tube):
        r_out, r_in = section.diameter / 2, section.diameter / 2 - section.thickness
    else:
        r_out, r_in = section.v_n, 0.0
    outer = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(gp_Circ(ax, r_out)).Edge()).Wire()
    mf = BRepBuilderAPI_MakeFace(outer, True)
    if r_in > 0:
        inner = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(gp_Circ(ax, r_in)).Edge()).Wire()
        inner.Reverse()
        mf.Add(inner)
    try:
        # the discrete trihedron: exact volume on straight and curved axes (corrected Frenet twists the
        # profile on straight B-spline axes, Frenet crashes on them) and ~15x faster
        pipe = BRepOffsetAPI_MakePipe(spine, mf.Face(), GeomFill_Trihedron.GeomFill_IsDiscreteTrihedron, False)
        pipe.Build()
        ok = pipe.IsDone()
    except Exception as exc:  # noqa: BLE001 - OCC raises Standard_Failure subclasses
        raise GeometryError(f"{name}: OpenCascade could not sweep the tube ({exc})") from exc
    if not ok:
        raise GeometryError(f"{name}: OpenCascade could not sweep the tube")
    return pipe.Shape()


def _sphere(centre: np.ndarray, radius: float):
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Pnt

    return BRepPrimAPI_MakeSphere(gp_Pnt(*map(float, centre)), float(radius)).Shape()


def _labelled(shape, label: str, colour: str | None):
    import build123d as bd

    obj = bd.Shape.cast(shape) if hasattr(bd.Shape, "cast") else bd.Solid(shape)
    obj.label = label
    if colour is not None:
        obj.color = bd.Color(*_rgb(colour))
    return obj


def bracing_groups(bracing: Any) -> list[tuple[str, list]]:
    """The bracing members by layer: [("bracing", layer-2 members), ("bracing_layer_3", layer-3 members)],
    only the layers that have members (pattern "both" puts its b-diagonals on layer 3)."""
    if bracing is None:
        return []
    by_layer: dict[int, list] = {}
    for m in bracing.members:
        by_layer.setdefault(int(getattr(m, "layer", 2)), []).append(m)
    return [("bracing" if k == 2 else f"bracing_layer_{k}", by_layer[k]) for k in sorted(by_layer)]


def _items(layered_grid: LayeredGrid, bracing: Any, section: Section, solids: bool, supports: bool,
           progress: Any = None) -> list[tuple[str, list[tuple[str, Any, str]]]]:
    """(group name, [(label, TopoDS shape, colour)]) for the families, bracing and supports."""
    groups: list[tuple[str, list]] = [("family_0", []), ("family_1", [])]
    bars = sorted(layered_grid.bars, key=lambda b: (b.family, b.index, b.name))
    for k, b in enumerate(bars):
        shape = tube_solid(b.axis, section, b.name) if solids else centre_line(b.axis)
        groups[b.family][1].append((b.name, shape, FAMILY_COLOURS[b.family]))
        if progress is not None:
            progress(k + 1, len(bars))
    for group, members in bracing_groups(bracing):
        items = [(m.name, tube_solid(m.axis, section, m.name) if solids else centre_line(m.axis), BRACING_COLOUR)
                 for m in members]
        groups.append((group, items))
    if supports and len(layered_grid.supports):
        r = float(getattr(section, "diameter", 2 * section.v_n))
        items = []
        for k, p in enumerate(layered_grid.supports):
            if solids:
                shape = _sphere(p, r)
            else:
                from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
                from OCP.gp import gp_Pnt

                shape = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex()
            items.append((f"support_{k:03d}", shape, SUPPORT_COLOUR))
        note = layered_grid.info.get("supports_note")  # e.g. "moved by match_shape": the group's name says so
        groups.append(("supports" if not note else "supports " + note.replace(" ", "_"), items))
    return groups


def to_build123d(model: Any, *, bracing: Any = None, section: Section | None = None, solids: bool = True,
                 supports: bool = True, layer_offset: float = 0.0, label: str = "gridshell", progress: Any = None,
                 unit: Unit = "mm"):
    """The erected gridshell as a build123d Compound tree (for ocp_vscode ``show`` and ``export_step``).

    Args:
        model: a LayeredGrid (or a TrimmedGrid, put on its layers with ``layer_offset``).
        bracing: an optional Bracing.
        section: the tube section (default Ø 41.7 x 3.5 mm).
        solids: tube solids (True) or centre lines only (False).
        supports: add the support markers.
        progress: optional callable(done, total) called after each bar.
        unit: the unit the shapes are drawn in: 'mm' (default, build123d's convention), 'cm', 'm',
            'in', 'ft' or metres per unit. Other lengths (layer_offset, section) stay in metres.

    Returns:
        build123d Compound ``label`` with children family_0, family_1[, bracing][, supports], each a
        Compound of labelled, coloured shapes.
    """
    import build123d as bd

    k = 1.0 / unit_scale(unit)
    lg = as_layered(model, layer_offset)
    section = section if section is not None else Tube(0.0417, 0.0035)
    groups = _items(lg, bracing, section, solids, supports, progress)
    children = [bd.Compound(children=[_labelled(scale_shape(s, k), n, c) for n, s, c in items], label=g)
                for g, items in groups]
    return bd.Compound(children=children, label=label)


def flat_to_build123d(flat: FlatGrid, *, layer_offset: float = 0.0, section: Section | None = None,
                      solids: bool = True, supports: bool = True, label: str = "flat_grid",
                      unit: Unit = "mm"):
    """The flat grid as a build123d Compound: straight tubes on the ground, layer k at z = (k - 1/2) e.

    Drawn in ``unit`` (default 'mm', build123d's convention; see :func:`to_build123d`).
    """
    import build123d as bd

    k = 1.0 / unit_scale(unit)
    section = section if section is not None else Tube(0.0417, 0.0035)
    e = float(layer_offset)
    if e < 0:
        raise InputError(f"layer offset {e!r} m must be >= 0")
    groups: list[tuple[str, list]] = [("family_0", []), ("family_1", [])]
    for b in sorted(flat.bars, key=lambda b: (b.family, b.index, b.name)):
        z = (b.layer - 0.5) * e
        pts = np.array([[*b.start, z], [*b.end, z]])
        shape = tube_solid(pts, section, b.name) if solids else centre_line(pts)
        groups[b.family][1].append((b.name, shape, FAMILY_COLOURS[b.family]))
    if supports and len(flat.supports):
        r = float(getattr(section, "diameter", 2 * section.v_n))
        items = [(f"support_{k:03d}", _sphere(np.array([*p, 0.0]), r), SUPPORT_COLOUR)
                 for k, p in enumerate(flat.supports)]
        if solids:
            groups.append(("supports", items))
    children = [bd.Compound(children=[_labelled(scale_shape(s, k), n, c) for n, s, c in items], label=g)
                for g, items in groups]
    return bd.Compound(children=children, label=label)


def write_with_temp(path: str | Path, writer: Any) -> Path:
    """Run ``writer(tmp_name)`` on a temporary file in the target folder, then move it in place.

    For writers that want a file name (OCC, ezdxf); ``writer`` returning False or writing nothing is an
    ExportError and the earlier file stays.
    """
    path = Path(path)
    with _files.atomic_path(path) as tmp:
        ok = writer(str(tmp))
        if ok is False or not os.path.getsize(tmp):
            raise ExportError(f"could not write {path}")
    return path


def export_step(model: Any, path: str | Path, *, bracing: Any = None, section: Section | None = None,
                solids: bool = True, supports: bool = True, layer_offset: float = 0.0, progress: Any = None,
                unit: Unit | None = None, notes: Any = None) -> Path:
    """Write the erected gridshell (named, coloured tubes or centre lines) as STEP (AP214).

    See to_build123d for the arguments; a build123d Shape is also accepted as ``model``. ``notes``: a
    callable(text) told each step of the writing (the document, OpenCascade's transfer, the file). ``unit`` is
    the unit of the file, declared in it (CAD programs convert on reading) and, for a build123d Shape,
    the unit the shape is drawn in. Default: metres for a LayeredGrid or TrimmedGrid, 'mm' for a
    build123d Shape (as :func:`to_build123d` gives it). Returns the path.

    The same model gives the same bytes: the header's time stamp is fixed
    (:data:`gscad._stepfile.STEP_TIMESTAMP`, or SOURCE_DATE_EPOCH) and the colours are written in the
    order of the parts (see :mod:`gscad._stepfile`).
    """
    import build123d as bd

    from gscad import _stepfile

    is_shape = isinstance(model, bd.Shape)
    unit = ("mm" if is_shape else "m") if unit is None else unit
    build123d_unit(unit)  # before building: a unit build123d cannot write fails at once
    shape = model if is_shape else to_build123d(
        model, bracing=bracing, section=section, solids=solids, supports=supports, layer_offset=layer_offset,
        progress=progress, unit=unit)

    def write(tmp: str) -> bool:
        # build123d's export_step, written so that the same model gives the same bytes (gscad._stepfile:
        # a fixed header time stamp, the colour blocks in the order of the parts)
        doc = _stepfile.build123d_document(shape, unit_scale(unit))
        return _stepfile.write_document(doc, tmp, name=getattr(shape, "label", None) or None, notes=notes)

    return write_with_temp(path, write)


def export_step_flat(flat: FlatGrid, path: str | Path, *, layer_offset: float = 0.0, section: Section | None = None,
                     solids: bool = True) -> Path:
    """Write the flat grid (straight tubes on the ground, one z per layer) as STEP (metres). Returns the path."""
    shape = flat_to_build123d(flat, layer_offset=layer_offset, section=section, solids=solids, unit="m")
    return export_step(shape, path, unit="m")


def to_cadquery(model: Any, *, bracing: Any = None, section: Section | None = None, solids: bool = True,
                supports: bool = True, layer_offset: float = 0.0, name: str = "gridshell", unit: Unit = "mm"):
    """The erected gridshell as a cadquery Assembly (sub-assemblies per family, named coloured parts).

    Drawn in ``unit`` (default 'mm', cadquery's convention: ``assy.export("g.step")`` with cadquery's
    default unit has the right size; see :func:`to_build123d`).
    Raises MissingExtraError when cadquery is not installed (it needs OCP 7.9, so not with build123d 0.13).
    """
    try:
        import cadquery as cq
    except ImportError as exc:
        raise MissingExtraError("cadquery", "cadquery", "to_cadquery (a cadquery Assembly)") from exc
    k = 1.0 / unit_scale(unit)
    lg = as_layered(model, layer_offset)
    section = section if section is not None else Tube(0.0417, 0.0035)
    assy = cq.Assembly(name=name)
    for group, items in _items(lg, bracing, section, solids, supports):
        sub = cq.Assembly(name=group)
        for label, shape, colour in items:
            sub.add(cq.Shape.cast(scale_shape(shape, k)), name=label, color=cq.Color(*_rgb(colour)))
        assy.add(sub)
    return assy


def named_shapes(compound: Any) -> Iterable[tuple[str, Any]]:
    """(label, shape) of the leaves of a build123d Compound tree (as written to STEP)."""
    kids = list(getattr(compound, "children", []) or [])
    if not kids:
        yield getattr(compound, "label", ""), compound
        return
    for c in kids:
        yield from named_shapes(c)
