"""Everything the workshop and the site need from one trimmed grid, and the files that carry it."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gscad.errors import InputError
from gscad.fabrication.bracing import Bracing, bracing as make_bracing
from gscad.fabrication.cutting_list import DEFAULT_CLEARANCE, DEFAULT_STOCK, CuttingList, cutting_list
from gscad.fabrication.flat import FlatGrid, flat_grid
from gscad.fabrication.layers import LayeredGrid, layered
from gscad.materials import Material, Section, Tube

__all__ = ["Fabrication", "fabricate", "OUTPUTS"]

#: files written by Fabrication.export (name: what it is)
OUTPUTS = {
    "cutting_list.csv": "one row per bar: length, connectors, crossings, ends, splices, pieces",
    "pieces.csv": "one row per tube piece to cut, with its connector marks",
    "cutting_list.json": "the cutting list with its totals",
    "bracing_cutting_list.csv": "bracing members (when bracing is asked for)",
    "bracing_pieces.csv": "bracing pieces (when bracing is asked for)",
    "bracing.json": "bracing members: nodes, polylines, lengths",
    "flat_grid.json": "the flat layout",
    "flat_grid.dxf": "the workshop sheet: flat layout, labels, connector numbers, dimensions, title block",
    "flat_grid.pdf": "the same sheet as a one-page PDF, at its scale on its paper (for people without CAD)",
    "flat_grid.png": "plot of the flat layout with bar ids",
    "flat_grid.step": "the flat grid as tubes",
    "gridshell.step": "the erected gridshell as named tubes",
    "gridshell_axes.step": "the erected gridshell's centre lines",
    "gridshell_3d.dxf": "the erected tube axes as 3D polylines",
    "gridshell.glb": "glTF for web viewers",
    "anchors.csv": "support points on the surface and where each layer's tube ends (the anchors)",
    "summary.json": "totals and the layer-offset length change",
}


@dataclass
class Fabrication:
    """Fabrication data of a trimmed grid: layered bars, cutting list, flat grid, bracing (optional)."""

    trimmed: Any
    layered: LayeredGrid
    cutting: CuttingList
    flat: FlatGrid
    bracing: Bracing | None
    bracing_cutting: CuttingList | None
    section: Section

    def summary(self) -> dict:
        """Totals of the grid (and bracing) cutting lists and the layer offset's effect on lengths."""
        diff = self.layered.length_differences()
        out = {"grid": self.cutting.totals(), "layer_offset": self.layered.layer_offset,
               "offset_length_change": {"total": diff["total"], "per_family": diff["per_family"],
                                        "max_bar": diff["max_abs"], "max_node_shift": diff["max_abs_node"]},
               "arc_excess": {"total": diff["arc_excess_total"], "max_bar": diff["arc_excess_max"]},
               "flat_total_length": self.flat.total_length}
        if self.bracing_cutting is not None:
            out["bracing"] = self.bracing_cutting.totals()
            out["bracing_pattern"] = self.bracing.pattern if self.bracing is not None else None
            if self.bracing is not None:
                out["bracing_layers"] = {str(k): float(v) for k, v in self.bracing.info.get("layer_offsets", {}).items()}
                out["bracing_outline_members"] = sum(m.direction == "o" for m in self.bracing.members)
        return out

    def anchors_csv(self) -> str:
        """CSV: one row per support: its bar, end, layer, the point on the surface and the layer's anchor, m
        (with supports moved, see :meth:`moved_supports`, a last column ``note`` says so)."""
        lg, tg = self.layered, self.trimmed
        note = lg.info.get("supports_note")
        lines = ["support,bar,end,layer,x,y,z,anchor_x,anchor_y,anchor_z" + (",note" if note else "")]
        anchors = lg.anchors if lg.anchors is not None else lg.supports
        for k, (bi, end) in enumerate(zip(tg.support_bar, tg.support_end)):
            b = lg.bars[int(bi)]
            p, a = lg.supports[k], anchors[k]
            lines.append(f"{k},{b.name},{'end' if int(end) else 'start'},{b.layer},"
                         + ",".join(f"{x:.4f}" for x in (*p, *a)) + (f",{note}" if note else ""))
        return "\n".join(lines) + "\n"

    def moved_supports(self, points: Any, note: str = "moved by match_shape") -> "Fabrication":
        """A copy whose supports are at ``points`` ((s, 3) float, m, TrimmedGrid.supports' order) and the
        layers' anchors moved with them: the support markers of gridshell_3d.dxf (layer SUPPORTS, its
        description ``anchors <note>``), gridshell(_axes).step (group ``supports_<note>``), the glTF and
        anchors.csv (column ``note``). The bars, cutting list and flat grid are those of the design."""
        import copy

        lg = self.layered
        pts = np.asarray(points, dtype=float)
        if pts.shape != lg.supports.shape or not np.all(np.isfinite(pts)):
            raise InputError(f"points must be a finite {lg.supports.shape} array, one per support, m")
        moved = copy.copy(lg)
        moved.supports = pts.copy()
        moved.anchors = None if lg.anchors is None else lg.anchors + (pts - lg.supports)
        moved.info = {**lg.info, "supports_note": str(note)}
        return dataclasses.replace(self, layered=moved)

    def to_build123d(self, solids: bool = True, flat: bool = False, unit: Any = "mm"):
        """The erected gridshell (or with ``flat=True`` the flat grid) as a build123d Compound (show it
        with ocp_vscode, export it with build123d), drawn in ``unit``: 'mm' by default, build123d's
        convention, so ``build123d.export_step(fab.to_build123d(), path)`` has the right size."""
        from gscad.fabrication.step import flat_to_build123d, to_build123d

        if flat:
            return flat_to_build123d(self.flat, layer_offset=self.layered.layer_offset, section=self.section,
                                     solids=solids, unit=unit)
        return to_build123d(self.layered, bracing=self.bracing, section=self.section, solids=solids,
                            unit=unit)

    def to_cadquery(self, solids: bool = True, unit: Any = "mm"):
        """The erected gridshell as a cadquery Assembly drawn in ``unit`` (default 'mm', cadquery's
        convention; needs the cadquery extra)."""
        from gscad.fabrication.step import to_cadquery

        return to_cadquery(self.layered, bracing=self.bracing, section=self.section, solids=solids, unit=unit)

    def export(self, out: str | Path, *, step: bool = True, gltf: bool = True, dxf: bool = True,
               plot: bool = True, pdf: bool = True, title: Any = None, progress: Any = None,
               notes: Any = None) -> dict[str, Path]:
        """Write the files of OUTPUTS into folder ``out``; returns {name: path}. ``title``: the flat sheet's
        gscad.fabrication.sheet.SheetTitle (design name, date, paper; see sheet_title); ``pdf``: also
        draw that sheet as flat_grid.pdf (with ``dxf``); ``progress``: callable(done, total) after each
        bar of the gridshell's STEP solids; ``notes``: callable(text) told the name of each file before it
        is written (the long ones take seconds)."""
        from gscad._files import ensure_dir, write_bytes, write_json, write_text
        from gscad.fabrication import dxf as dxf_mod
        from gscad.fabrication import gltf as gltf_mod
        from gscad.fabrication import step as step_mod

        out = ensure_dir(Path(out))  # ExportError if it is a file or cannot be made
        note = notes or (lambda text: None)
        files: dict[str, Path] = {}
        files["cutting_list.csv"] = self.cutting.save_csv(out / "cutting_list.csv")
        files["pieces.csv"] = self.cutting.save_csv(out / "pieces.csv", pieces=True)
        files["cutting_list.json"] = self.cutting.save_json(out / "cutting_list.json")
        if self.bracing is not None and self.bracing_cutting is not None:
            files["bracing_cutting_list.csv"] = self.bracing_cutting.save_csv(out / "bracing_cutting_list.csv")
            files["bracing_pieces.csv"] = self.bracing_cutting.save_csv(out / "bracing_pieces.csv", pieces=True)
            files["bracing.json"] = write_json(out / "bracing.json", self.bracing.to_dict())
        files["flat_grid.json"] = write_json(out / "flat_grid.json", self.flat.to_dict())
        if dxf:
            from gscad.fabrication.sheet import export_flat_pdf

            note("flat_grid.dxf (the workshop sheet)")
            sheet = dxf_mod.flat_dxf(self.flat, cutting=self.cutting, bracing=self.bracing,
                                     bracing_cutting=self.bracing_cutting, title=title, section=self.section)
            files["flat_grid.dxf"] = dxf_mod.save_dxf(sheet, out / "flat_grid.dxf")
            if pdf:
                note("flat_grid.pdf")
                files["flat_grid.pdf"] = export_flat_pdf(sheet, out / "flat_grid.pdf")
            note("gridshell_3d.dxf")
            files["gridshell_3d.dxf"] = dxf_mod.export_dxf_3d(self.layered, out / "gridshell_3d.dxf",
                                                              bracing=self.bracing)
        if plot:
            import io

            note("flat_grid.png")
            fig = self.flat.plot(bracing=self.bracing)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=150)
            files["flat_grid.png"] = write_bytes(out / "flat_grid.png", buf.getvalue())
        if step:
            note("gridshell.step (tube solids)")
            step_notes = (lambda text: note(f"gridshell.step, {text}")) if notes else None
            files["gridshell.step"] = step_mod.export_step(self.layered, out / "gridshell.step", bracing=self.bracing,
                                                           section=self.section, progress=progress, notes=step_notes)
            note("gridshell_axes.step")
            files["gridshell_axes.step"] = step_mod.export_step(self.layered, out / "gridshell_axes.step",
                                                                bracing=self.bracing, section=self.section,
                                                                solids=False)
            note("flat_grid.step")
            files["flat_grid.step"] = step_mod.export_step_flat(self.flat, out / "flat_grid.step",
                                                                layer_offset=self.layered.layer_offset,
                                                                section=self.section)
        if gltf:
            note("gridshell.glb")
            files["gridshell.glb"] = gltf_mod.export_gltf(self.layered, out / "gridshell.glb", bracing=self.bracing,
                                                          section=self.section)
        import json

        files["anchors.csv"] = write_text(out / "anchors.csv", self.anchors_csv())
        files["summary.json"] = write_text(out / "summary.json",
                                           json.dumps(self.summary(), indent=2, sort_keys=True) + "\n")
        return files


def fabricate(trimmed: Any, *, stock: float = DEFAULT_STOCK, layer_offset: float = 0.0,
              clearance: float = DEFAULT_CLEARANCE, bracing: str | None = None, section: Section | None = None,
              material: Material | None = None, connector_mass: float = 0.0, layers: tuple[int, int] = (0, 1),
              normal_sign: Any = "up", ends: str = "normal", angle: float = math.pi / 2,
              outline_bracing: bool = False, snap: float = 0.0) -> Fabrication:
    """All fabrication data of a TrimmedGrid.

    Args:
        trimmed: a gscad.compass.TrimmedGrid.
        stock: stock tube length, m. layer_offset: e between tube layers, m. clearance: sleeve to
            connector, m. bracing: a pattern of gscad.fabrication.PATTERNS or None.
        section, material: tube (default Ø 41.7 x 3.5 mm GFRP). connector_mass: kg per connector.
        layers, normal_sign, ends: see layered(). angle: the flat grid's angle between families, rad.
        outline_bracing: with a bracing pattern, also triangulate the cut cells along the support outline
            (members from grid nodes to the anchors, see gscad.fabrication.outline). snap: m, support ends
            shorter than this count as anchored at their last node for those members (the structural
            model's ``snap``, see bracing()).

    Returns:
        Fabrication.
    """
    section = section if section is not None else Tube(0.0417, 0.0035)
    lg = layered(trimmed, layer_offset, layers=layers, normal_sign=normal_sign, ends=ends)
    zero = lg if lg.layer_offset == 0 and ends == "normal" else None
    cl = cutting_list(trimmed, stock, layer_offset, clearance, section=section, material=material,
                      connector_mass=connector_mass, measured=lg)
    fg = flat_grid(trimmed, angle=angle, layers=layers, measured=zero)
    br = bcl = None
    if bracing:
        if bracing != "none":
            br = make_bracing(trimmed, bracing, layer_offset=layer_offset, normal_sign=normal_sign,
                              outline=outline_bracing, snap=snap)
            bcl = br.cutting_list(stock, clearance, pitch=float(trimmed.pitch), section=section, material=material,
                                  connector_mass=0.0)
    return Fabrication(trimmed, lg, cl, fg, br, bcl, section)
