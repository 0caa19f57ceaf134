"""DXF drawings (ezdxf): the flat layout as a workshop sheet and the erected grid in 3D.

Flat sheet layers: FAMILY_0, FAMILY_1 (bars), CONNECTORS (a circle per node of the regular grid),
CONNECTOR_NUMBERS (its number, nodes in (i, j) order from 1), MARKS (with a cutting list: a tick across each
tube at its own connector positions, measured from its start end on its layer; they depart from the regular
grid by the layer offset's effect), SUPPORTS (support ends), SPLICES (a long tick across the bar at each
sleeve), LABELS (bar id and cut length, placed without overlap: gscad.fabrication.sheet), DIMENSIONS (overall
sizes and the pitch of both families, dimension style GSCAD), SHEET (frame and title block), and, turned off
because the bracing belongs to the erected state, BRACING (bracing layer 2 at +3e/2, outline members
included), BRACING_3 (the b-diagonals of pattern "both", layer 3 at +5e/2) and their *_LABELS. $EXTMIN/$EXTMAX
are the sheet's frame. 3D drawing: LAYER_0, LAYER_1 (tube axes as 3D polylines), BRACING, BRACING_3,
SUPPORTS (points; when the layered grid's ``info["supports_note"]`` says they were moved, e.g. by
gscad.analysis.match_shape, the layer's description says so). Drawing units mm by default ($INSUNITS set).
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
from gscad.fabrication.sheet import SheetTitle
from gscad.fabrication.step import as_layered, write_with_temp

__all__ = ["flat_dxf", "flat_sheet", "save_dxf", "grid3d_dxf", "export_dxf_flat", "export_dxf_3d", "audit_errors"]

_LAYERS_FLAT = {"FAMILY_0": 1, "FAMILY_1": 5, "BRACING": 3, "BRACING_3": 94, "BRACING_LABELS": 3,
                "BRACING_3_LABELS": 94, "CONNECTORS": 7, "CONNECTOR_NUMBERS": 8, "MARKS": 4, "SUPPORTS": 6,
                "SPLICES": 30, "LABELS": 8, "DIMENSIONS": 7, "SHEET": 7}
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
        if name.startswith("BRACING") and not name.endswith("LABELS"):
            lay.dxf.linetype = "DASHED"
    return doc, _UNITS[unit][0]


#: where along a bar its label is wanted, by bar index: neighbouring bars' labels do not line up across
#: the crossing family
_STAGGER = (0.5, 0.3, 0.7)


def _brace_layer(member: Any) -> str:
    """DXF layer of a bracing member: BRACING (bracing layer 2, +3e/2), BRACING_3 (layer 3, +5e/2)."""
    layer = int(getattr(member, "layer", 2))
    return "BRACING" if layer == 2 else f"BRACING_{layer}"


def _text(msp, text: str, xy, height: float, angle: float, layer: str) -> None:
    """A TEXT whose baseline starts at ``xy`` (ezdxf's default alignment LEFT)."""
    msp.add_text(text, height=height, rotation=angle,
                 dxfattribs={"layer": layer, "insert": tuple(map(float, xy))})


def flat_dxf(flat: FlatGrid, *, cutting: Any = None, bracing: Any = None, bracing_cutting: Any = None,
             unit: str = "mm", text_height: float | None = None, title: SheetTitle | None = None,
             section: Any = None):
    """The flat layout as a workshop sheet, an ezdxf document (see the module docstring for the layers
    and gscad.fabrication.sheet for the labels and the layout; ``flat_sheet`` also says how the labels
    were placed).

    Args:
        flat: the FlatGrid.
        cutting: the grid's CuttingList (labels get its lengths, splices are drawn); flat lengths otherwise.
        bracing: a Bracing, drawn between its nodes' flat positions on the BRACING layers (off).
        bracing_cutting: its CuttingList (labels).
        unit: "mm" or "m".
        text_height: bar label height, m (default pitch / 14: a label of 17 characters fits between two
            connectors).
        title: the SheetTitle (design name, date, paper); default SheetTitle().
        section: the bars' tube for the title block (default: the cutting list's).
    """
    return flat_sheet(flat, cutting=cutting, bracing=bracing, bracing_cutting=bracing_cutting, unit=unit,
                      text_height=text_height, title=title, section=section)[0]


def flat_sheet(flat: FlatGrid, *, cutting: Any = None, bracing: Any = None, bracing_cutting: Any = None,
               unit: str = "mm", text_height: float | None = None, title: SheetTitle | None = None,
               section: Any = None) -> tuple[Any, dict]:
    """flat_dxf's document and what its sheet holds: {"scale": n of 1:n, "paper", "labels" (bar labels),
    "thinned" (labels shortened or made smaller to fit), "overlaps" (labels that found no free place),
    "connectors", "dimensions"}."""
    from gscad.fabrication import sheet

    title = SheetTitle() if title is None else title
    doc, k = _new_doc(_LAYERS_FLAT, unit)
    for name in _LAYERS_FLAT:
        if name.startswith("BRACING"):
            doc.layers.get(name).off()  # the bracing belongs to the erected state, not to the ground
    msp = doc.modelspace()
    font = sheet._Font(doc)
    h = (flat.pitch / 14 if text_height is None else float(text_height)) * k
    if not math.isfinite(h) or h <= 0:
        raise InputError(f"text height {text_height!r} m must be a finite number > 0")
    r = flat.pitch / 40 * k
    placer = sheet.LabelPlacer(pad=0.15 * h)
    cut = {b.name: b for b in cutting.bars} if cutting is not None else {}
    info = {"labels": 0, "thinned": 0, "overlaps": 0, "connectors": 0}
    # connectors and their numbers first: (i, j) order, numbered from 1
    v = np.isfinite(flat.nodes[..., 0])
    hn = 0.6 * h
    for number, (i, j) in enumerate(np.argwhere(v), start=1):
        p = flat.nodes[i, j] * k
        msp.add_circle(tuple(map(float, p)), r, dxfattribs={"layer": "CONNECTORS"})
        insert, ok = sheet.place_point_label(placer, font, str(number), p, 1.3 * r, hn)
        _text(msp, str(number), insert, hn, 0.0, "CONNECTOR_NUMBERS")
        info["connectors"] += 1
        info["overlaps"] += not ok
    for b in sorted(flat.bars, key=lambda b: (b.family, b.index, b.name)):
        layer = f"FAMILY_{b.family}"
        p0, p1 = b.start * k, b.end * k
        msp.add_line(tuple(p0), tuple(p1), dxfattribs={"layer": layer})
        d = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-12)
        nrm = np.array([-d[1], d[0]])
        cb = cut.get(b.name)
        length = cb.length if cb is not None else b.length
        short = b.name.removeprefix("bar_")
        stations = np.concatenate([[0.0], b.connectors, [b.length]]) * k
        insert, angle, text, th, ok = sheet.place_bar_label(placer, font, [f"{short} L={length:.3f}", short], p0,
                                                            p1, stations, h, _STAGGER[b.index % 3])
        _text(msp, text, insert, th, angle, "LABELS")
        info["labels"] += 1
        info["thinned"] += text != f"{short} L={length:.3f}" or th != h
        info["overlaps"] += not ok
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
    if bracing is not None:
        bc = {b.name: b for b in bracing_cutting.bars} if bracing_cutting is not None else {}
        brace_placer = sheet.LabelPlacer(pad=0.1 * h)
        for m in bracing.members:
            xy = flat.brace_xy(m) * k
            msp.add_lwpolyline([tuple(map(float, p)) for p in xy], dxfattribs={"layer": _brace_layer(m)})
            length = bc[m.name].length if m.name in bc else m.length
            steps = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
            insert, angle, text, th, _ = sheet.place_bar_label(
                brace_placer, font, [f"{m.name.removeprefix('brace_')} L={length:.3f}"], xy[0], xy[-1],
                steps * np.linalg.norm(xy[-1] - xy[0]) / max(steps[-1], 1e-300), 0.7 * h)
            _text(msp, text, insert, th, angle, f"{_brace_layer(m)}_LABELS")
    sec = section if section is not None else getattr(cutting, "section", None)
    info.update(sheet.frame_sheet(doc, flat, k, unit, title, placer, font, sec, cutting))
    return doc, info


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
    note = lg.info.get("supports_note")
    if note:  # the supports are not the design's (e.g. moved by gscad.analysis.match_shape): the layer says so
        doc.layers.get("SUPPORTS").description = f"anchors {note}"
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


def save_dxf(doc: Any, path: str | Path) -> Path:
    """Write an ezdxf document (flat_dxf, grid3d_dxf) to ``path`` atomically, the same drawing as the
    same bytes (see _save)."""
    return _save(doc, path)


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
