"""DXF drawings (ezdxf): the flat layout for the workshop and the erected grid in 3D.

Flat layout layers: FAMILY_0, FAMILY_1 (bars), BRACING (bracing layer 2 at +3e/2, outline members included),
BRACING_3 (the b-diagonals of pattern "both", layer 3 at +5e/2), CONNECTORS (a circle per node of the regular grid),
MARKS (with a cutting list: a tick across each tube at its own connector positions, measured from its start
end on its layer; they depart from the regular grid by the layer offset's effect), SUPPORTS (support ends),
SPLICES (a tick across the bar at each sleeve), LABELS (bar id and length). 3D drawing: LAYER_0,
LAYER_1 (tube axes as 3D polylines), BRACING, BRACING_3, SUPPORTS (points). Drawing units mm by default ($INSUNITS set).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from gscad.errors import InputError, MissingExtraError
from gscad.fabrication.flat import FlatGrid
from gscad.fabrication.layers import LayeredGrid
from gscad.fabrication.step import as_layered, write_with_temp

__all__ = ["flat_dxf", "grid3d_dxf", "export_dxf_flat", "export_dxf_3d", "audit_errors"]

_LAYERS_FLAT = {"FAMILY_0": 1, "FAMILY_1": 5, "BRACING": 3, "BRACING_3": 94, "CONNECTORS": 7, "MARKS": 4, "SUPPORTS": 6,
                "SPLICES": 2, "LABELS": 8}
_LAYERS_3D = {"LAYER_0": 1, "LAYER_1": 5, "BRACING": 3, "BRACING_3": 94, "SUPPORTS": 6, "LABELS": 8}
_UNITS = {"mm": (1000.0, 4), "m": (1.0, 6)}  # scale, ezdxf.units code


def _ezdxf():
    try:
        import ezdxf
    except ImportError as exc:  # pragma: no cover - ezdxf is a dependency
        raise MissingExtraError("ezdxf", "dxf", "DXF export") from exc
    return ezdxf


@contextmanager
def _fixed_metadata():
    """ezdxf stamps creation/update dates and random GUIDs into a file unless its fixed-metadata option is
    on: with it, the same design gives the same bytes (the user's own setting is restored)."""
    options = _ezdxf().options
    before = options.write_fixed_meta_data_for_testing
    options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        options.write_fixed_meta_data_for_testing = before


def _new_doc(layers: dict[str, int], unit: str):
    ezdxf = _ezdxf()
    if unit not in _UNITS:
        raise InputError(f"unit {unit!r} must be 'mm' or 'm'")
    with _fixed_metadata():
        doc = ezdxf.new("R2010", setup=True)
    doc.units = _UNITS[unit][1]
    doc.header["$MEASUREMENT"] = 1
    for name, colour in layers.items():
        lay = doc.layers.add(name, color=colour)
        if name.startswith("BRACING"):
            lay.dxf.linetype = "DASHED"
    return doc, _UNITS[unit][0]


def _brace_layer(member: Any) -> str:
    """DXF layer of a bracing member: BRACING (bracing layer 2, +3e/2), BRACING_3 (layer 3, +5e/2)."""
    layer = int(getattr(member, "layer", 2))
    return "BRACING" if layer == 2 else f"BRACING_{layer}"


def _text(msp, text: str, xy, height: float, angle: float, layer: str) -> None:
    from ezdxf.enums import TextEntityAlignment

    t = msp.add_text(text, height=height, rotation=angle, dxfattribs={"layer": layer})
    t.set_placement(tuple(map(float, xy)), align=TextEntityAlignment.BOTTOM_LEFT)


def flat_dxf(flat: FlatGrid, *, cutting: Any = None, bracing: Any = None, bracing_cutting: Any = None,
             unit: str = "mm", text_height: float | None = None):
    """The flat layout as an ezdxf document (see the module docstring for the layers).

    Args:
        flat: the FlatGrid.
        cutting: the grid's CuttingList (labels get its lengths, splices are drawn); flat lengths otherwise.
        bracing: a Bracing, drawn between its nodes' flat positions.
        bracing_cutting: its CuttingList (labels).
        unit: "mm" or "m".
        text_height: label height, m (default pitch / 12).
    """
    doc, k = _new_doc(_LAYERS_FLAT, unit)
    msp = doc.modelspace()
    h = (flat.pitch / 12 if text_height is None else float(text_height)) * k
    r = flat.pitch / 40 * k
    cut = {b.name: b for b in cutting.bars} if cutting is not None else {}
    for b in sorted(flat.bars, key=lambda b: (b.family, b.index, b.name)):
        layer = f"FAMILY_{b.family}"
        p0, p1 = b.start * k, b.end * k
        msp.add_line(tuple(p0), tuple(p1), dxfattribs={"layer": layer})
        d = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-12)
        nrm = np.array([-d[1], d[0]])
        angle = math.degrees(math.atan2(d[1], d[0]))
        cb = cut.get(b.name)
        length = cb.length if cb is not None else b.length
        _text(msp, f"{b.name.removeprefix('bar_')} L={length:.3f}", p0 + 0.3 * h * nrm + 0.2 * h * d, h, angle,
              "LABELS")
        if cb is not None:
            for c in cb.connectors:
                m = p0 + c * k * d
                msp.add_line(tuple(m - r * nrm), tuple(m + r * nrm), dxfattribs={"layer": "MARKS"})
        if cb is not None and len(cb.splices):
            # map the layer stations to the flat bar piecewise linearly between connectors
            src = np.concatenate([[0.0], cb.connectors, [cb.length]])
            dst = np.concatenate([[0.0], b.connectors[:len(cb.connectors)] if len(cb.connectors) == len(b.connectors)
                                  else cb.connectors * b.length / cb.length, [b.length]])
            for s in np.interp(cb.splices, src, dst):
                c = p0 + s * k * d
                msp.add_line(tuple(c - 2 * r * nrm), tuple(c + 2 * r * nrm), dxfattribs={"layer": "SPLICES"})
        for end, kind in ((p0, b.start_kind), (p1, b.end_kind)):
            if kind == "support":
                msp.add_circle(tuple(end), 1.5 * r, dxfattribs={"layer": "SUPPORTS"})
                msp.add_line(tuple(end - 1.5 * r * d), tuple(end + 1.5 * r * d), dxfattribs={"layer": "SUPPORTS"})
    v = np.isfinite(flat.nodes[..., 0])
    for p in flat.nodes[v] * k:
        msp.add_circle(tuple(map(float, p)), r, dxfattribs={"layer": "CONNECTORS"})
    if bracing is not None:
        bc = {b.name: b for b in bracing_cutting.bars} if bracing_cutting is not None else {}
        for m in bracing.members:
            xy = flat.brace_xy(m) * k
            msp.add_lwpolyline([tuple(map(float, p)) for p in xy], dxfattribs={"layer": _brace_layer(m)})
            d = xy[-1] - xy[0]
            length = bc[m.name].length if m.name in bc else m.length
            _text(msp, f"{m.name.removeprefix('brace_')} L={length:.3f}", 0.5 * (xy[0] + xy[1]), 0.7 * h,
                  math.degrees(math.atan2(d[1], d[0])), "LABELS")
    return doc


def grid3d_dxf(model: Any, *, bracing: Any = None, unit: str = "mm", labels: bool = True,
               text_height: float | None = None, layer_offset: float = 0.0):
    """The erected grid in 3D as an ezdxf document: tube axes as 3D polylines on LAYER_0 / LAYER_1, bracing,
    support points. ``model``: a LayeredGrid or a TrimmedGrid."""
    lg: LayeredGrid = as_layered(model, layer_offset)
    doc, k = _new_doc(_LAYERS_3D, unit)
    msp = doc.modelspace()
    h = (lg.pitch / 12 if text_height is None else float(text_height)) * k
    for b in sorted(lg.bars, key=lambda b: (b.family, b.index, b.name)):
        layer = f"LAYER_{b.layer}"
        msp.add_polyline3d([tuple(map(float, p)) for p in b.axis * k], dxfattribs={"layer": layer})
        if labels:
            _text(msp, b.name.removeprefix("bar_"), b.axis[0] * k, h, 0.0, "LABELS")
    if bracing is not None:
        for m in bracing.members:
            msp.add_polyline3d([tuple(map(float, p)) for p in m.axis * k], dxfattribs={"layer": _brace_layer(m)})
    for p in lg.supports * k:
        msp.add_point(tuple(map(float, p)), dxfattribs={"layer": "SUPPORTS"})
    return doc


def _fixed_class_order(doc) -> None:
    """Register the document's CLASS records in a fixed order before it is saved.

    On saving, ezdxf adds a CLASS for each entity type in use, iterating a ``set`` of type names
    (``EntityDB.dxf_types_in_use``): their order (e.g. LAYOUT and ACDBPLACEHOLDER) followed
    PYTHONHASHSEED. Here the classes ezdxf requires for the version keep ezdxf's order, the others
    follow by name; the save then finds them all registered and adds none.
    """
    if doc.dxfversion <= "AC1009":  # R12 has no CLASSES section
        return
    from ezdxf.sections import classes as classes_mod

    section = doc.classes
    section.add_required_classes(doc.dxfversion)
    required = getattr(classes_mod, "REQUIRED_CLASSES", {})
    default = getattr(classes_mod, "REQ_R2004", [])
    rank = {name: k for k, name in enumerate(required.get(doc.dxfversion, default))}
    ordered = sorted(section.classes.items(), key=lambda kv: (rank.get(kv[0][0], len(rank)), kv[0]))
    section.classes.clear()
    section.classes.update(ordered)


def _save(doc, path: str | Path) -> Path:
    """Write atomically, with fixed header dates and GUIDs (see _fixed_metadata) and the CLASS records
    in a fixed order (see _fixed_class_order): the same drawing gives the same bytes."""
    def write(tmp):
        with _fixed_metadata():
            _fixed_class_order(doc)
            doc.saveas(tmp)

    return write_with_temp(path, write)


def export_dxf_flat(flat: FlatGrid, path: str | Path, **kwargs: Any) -> Path:
    """Write flat_dxf(flat, **kwargs) to ``path`` atomically."""
    return _save(flat_dxf(flat, **kwargs), path)


def export_dxf_3d(model: Any, path: str | Path, **kwargs: Any) -> Path:
    """Write grid3d_dxf(model, **kwargs) to ``path`` atomically."""
    return _save(grid3d_dxf(model, **kwargs), path)


def audit_errors(path: str | Path) -> list[str]:
    """Re-read a DXF with ezdxf and return the messages of its audit's errors (empty when clean)."""
    ezdxf = _ezdxf()
    doc = ezdxf.readfile(str(path))
    auditor = doc.audit()
    return [str(e.message) for e in auditor.errors]
