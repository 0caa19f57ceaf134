"""Every output file of a ``Design`` run, and the report that points to them.

Layout of the output folder::

    report.html  report.md  summary.json     the designer's summary (HTML with embedded figures)
    timings.json                              the stages' wall times (the only file that changes run to run)
    shape/       target.step, curvature.png/.json (+ faired), fairing.json
    mesh/        grid.json (the trimmed net), mesh_3d.png, mesh_uv.png, search_trials.csv/.png, search.json
    fabrication/ cutting lists (CSV/JSON), flat grid (DXF/PNG/STEP), gridshell STEP/DXF/glTF, anchors
    analysis/    model.json, erected.json, loads.json, checks.json, stress.png, model.gwa
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from gscad import _files
from gscad._files import write_json
from gscad._progress import say
from gscad.report import Report, Row

if TYPE_CHECKING:  # pragma: no cover
    from gscad.pipeline import Design
    from gscad.stages import AnalysisResult

__all__ = ["write_outputs", "write_analysis", "build_report", "report_figures", "failing_checks", "write_timings",
           "governing_element_rows", "FIGURE_CAPTIONS"]


FIGURE_DPI = 120
PNG_COMPRESSION = 3  # zlib level: ~15 % less CPU to write than the default (6), files within +-10 %


def save_figure(fig, path: Path) -> Path:
    """A figure of the run as a PNG (atomically), at FIGURE_DPI and its own size (the figures lay
    themselves out, nothing off the canvas: tests/test_figures.py), compressed at PNG_COMPRESSION."""
    with _files.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=FIGURE_DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESSION})
    return Path(path)


def _finite(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_outputs(design: "Design", out: Path) -> dict[str, Path]:
    """Write every file of the run into ``out``; returns {relative name: path} (also on design.files)."""
    files: dict[str, Path] = {}
    progress = design.progress

    def put(name: str, path: Path) -> None:
        files[name] = path

    shape, mesh, fab, ana = out / "shape", out / "mesh", out / "fabrication", out / "analysis"
    say(progress, "outputs: shape (STEP, curvature maps)")
    put("shape/target.step", design.target.write(shape / "target.step"))
    say(progress, "outputs: shape, curvature maps")
    put("shape/curvature.png", save_figure(design.curvature.plot(), shape / "curvature.png"))
    put("shape/curvature.json", write_json(shape / "curvature.json", design.curvature.to_dict()))
    if design.fairing is not None:
        put("shape/fairing.json", write_json(shape / "fairing.json", design.fairing.to_dict()))
        put("shape/curvature_faired.png",
            save_figure(design.curvature_faired.plot(), shape / "curvature_faired.png"))

    from gscad.compass.plots import plot_mesh_3d, plot_mesh_uv

    say(progress, "outputs: mesh (net, figures, search table)")
    put("mesh/grid.json", design.trimmed.save_json(mesh / "grid.json"))
    put("mesh/mesh_3d.png", save_figure(plot_mesh_3d(design.trimmed), mesh / "mesh_3d.png"))
    put("mesh/mesh_uv.png", save_figure(plot_mesh_uv(design.grid), mesh / "mesh_uv.png"))
    if design.search is not None:
        from gscad.compass.search_plots import plot_trials, structural_marks

        design.search.table_csv(mesh / "search_trials.csv")
        put("mesh/search_trials.csv", mesh / "search_trials.csv")
        marks = structural_marks(design.structural_choice)
        put("mesh/search_trials.png", save_figure(plot_trials(design.search, **marks), mesh / "search_trials.png"))
        put("mesh/search.json", design.search.save_json(mesh / "search.json"))

    say(progress, "outputs: fabrication (cutting lists, flat grid, DXF, STEP, glTF)")
    bars = _every_tenth(progress, "outputs: gridshell STEP, tube solids")
    from gscad.fabrication.sheet import sheet_title

    notes = (lambda text: say(progress, f"outputs: fabrication, {text}")) if progress else None
    fabrication, match = design.fabrication, getattr(design.analysis_result, "match", None)
    if match is not None:  # analysis.match_shape: the supports at the moved anchors, and the files say so
        from gscad.analysis.match import fabrication_supports

        fabrication = fabrication.moved_supports(
            fabrication_supports(match, design.trimmed, fabrication.layered.supports))
    for name, path in fabrication.export(fab, progress=bars, notes=notes,
                                         title=sheet_title(design.config)).items():
        put(f"fabrication/{name}", path)

    if design.analysis_result is not None:
        say(progress, "outputs: analysis (model, checks, stress diagram, GSA)")
        for name, path in write_analysis(design.analysis_result, ana).items():
            put(f"analysis/{name}", path)

    say(progress, "outputs: summary and report")
    summary = {k: _finite(v) for k, v in design.summary().items()}
    put("summary.json", write_json(out / "summary.json", summary, indent=2))
    put("timings.json", write_timings(design, out / "timings.json"))
    md, page = build_report(design, files).write(out)
    put("report.md", md)
    put("report.html", page)
    design.files = files
    return files


def _every_tenth(progress, text: str):
    """A ``progress(done, total)`` callback that says ``text: done/total`` at every tenth (None if quiet)."""
    if not progress:
        return None

    def report(done: int, total: int) -> None:
        if done == total or done % max(total // 10, 1) == 0:
            say(progress, f"{text} {done}/{total} bars" + ("; writing the file" if done == total else ""))

    return report


def write_analysis(result: "AnalysisResult", folder: Path, gwa: Path | None = None) -> dict[str, Path]:
    """The files of an analysis (``gscad run``'s analysis/ folder, ``gscad analyse --out``): model.json,
    erected.json, loads.json, stress.png, checks.json (when the erection converged) and the GSA file
    (``gwa``, default folder/model.gwa). Returns {name: path}."""
    from gscad._files import ensure_dir
    from gscad.analysis import gsa

    ensure_dir(folder)
    gwa = folder / "model.gwa" if gwa is None else gwa
    files = {"model.json": result.model.save(folder / "model.json"),
             "erected.json": write_json(folder / "erected.json", result.erected.to_dict()),
             "loads.json": write_json(folder / "loads.json", result.loads.to_dict()),
             "stress.png": save_figure(result.erected.figure(allowable=result.model.material.allowable("long")),
                                       folder / "stress.png")}
    if result.checks is not None:
        files["checks.json"] = write_json(folder / "checks.json", result.checks.to_dict())
        limit = getattr(result, "limit_point", None)
        files["nonlinear.json"] = write_json(folder / "nonlinear.json", {
            "format": "gscad.nonlinear/1", "factors": result.nonlinear,
            "limit_point": None if limit is None else limit.to_dict()})
    files["model.gwa"] = gsa.write(result.model, gwa, erected=result.erected, loads=result.loads)
    if getattr(result, "match", None) is not None:  # analysis.match_shape: the anchors moved (engineer G)
        from gscad.analysis.match_plots import match_figure, write_anchors_csv, write_bar_lengths_csv

        files["anchors.csv"] = write_anchors_csv(result.match, folder / "anchors.csv")
        if "length" in result.match.controls:  # analysis.match_length: the bars cut to new lengths
            files["bar_lengths.csv"] = write_bar_lengths_csv(result.match, folder / "bar_lengths.csv")
        files["match.png"] = save_figure(match_figure(result.match), folder / "match.png")
    return files


def failing_checks(design: "Design") -> list[tuple[str, str]]:
    """(check, explanation in plain words) for every structural check that fails; empty if all pass."""
    out: list[tuple[str, str]] = []
    e = design.erected
    if e is None:
        return out
    mat, sec = design.material, design.section
    allow_long = mat.allowable("long")
    if e.stress_max > allow_long:
        i = int(e.stress.argmax())
        p = e.nodes[e.elements[i]].mean(axis=0)
        out.append(("erection stress", (
            f"bending the bars into the shape stresses them to {e.stress_max / 1e6:.0f} MPa near "
            f"({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) m, more than the {allow_long / 1e6:.0f} MPa the tube may "
            f"carry for good (Eq. 1: a radius of {mat.E * sec.v / e.stress_max:.2f} m where "
            f"{mat.E * sec.v / allow_long:.2f} m is needed). A smaller tube diameter, a flatter shape or "
            "other guide curves there, or anchors that leave that corner out, would lower it.")))
    ch = design.checks
    if ch is None:
        return out
    if not ch.stress_ok:
        g = ch.governing("max_stress")
        out.append(("stress under load", (
            f"under {g.name} the bent bars reach {g.max_stress / 1e6:.0f} MPa (erection + load"
            + (", von Mises of the section forces" if g.section_forces is not None else
               ", moments added by size: an upper bound")
            + f"), above the {ch.load_allowable / 1e6:.0f} MPa short-term allowable.")))
    if not ch.deflection_ok:
        g = ch.governing("max_displacement")
        out.append(("deflection", (
            f"under {g.name} a node moves {g.max_displacement * 1e3:.0f} mm, more than the "
            f"{ch.deflection_limit * 1e3:.0f} mm limit: the grid is too flexible there (finer pitch, a stiffer "
            "tube or denser bracing).")))
    if not ch.buckling_ok:
        g = ch.governing("buckling_factor")
        where = ""
        if 0 <= g.buckling_node < len(e.nodes):
            where = " around ({:.1f}, {:.1f}, {:.1f}) m".format(*e.nodes[g.buckling_node])
        out.append(("buckling", (
            f"under {g.name} the shell would buckle{where} at {g.buckling_factor:.2f} times the design load; "
            f"{ch.min_buckling_factor:g} is required. A lattice shell buckles where it is flattest and the "
            "pressure is highest: a stiffer grid there (thicker tube wall, finer pitch, both diagonals in "
            "every cell) or more curvature in the shape raises the factor.")))
    return out


#: (label, unit) of the section forces N, V2, V3, T, M2, M3 in the governing-element table
_SECTION_FORCES = (("N, axial force (tension +)", "N"), ("V2, shear force along y", "N"),
                   ("V3, shear force along z (the n axis)", "N"), ("T, torsion about x", "N·m"),
                   ("M2, bending about y (in the plane of x and n)", "N·m"),
                   ("M3, bending about z (in the surface)", "N·m"))


def governing_element_rows(checks, erected) -> list[Row]:
    """The report's governing-element table: the element of the largest ULS stress utilisation
    (``checks.governing()``), where it is, and its section forces N, V2, V3, T, M2, M3 (erection + load,
    ``CombinationResult.section_forces``) at its start and end node, in N and N·m, in its section frame."""
    g = checks.governing()
    k = g.worst_element
    if not 0 <= k < len(erected.elements):
        return []
    p, q = (int(i) for i in erected.elements[k])
    xp, xq = erected.nodes[p], erected.nodes[q]
    rows = [Row("element", f"{k} (member {int(erected.element_member[k])}), node {p} ({xp[0]:.2f}, {xp[1]:.2f}, "
                f"{xp[2]:.2f}) m to node {q} ({xq[0]:.2f}, {xq[1]:.2f}, {xq[2]:.2f}) m; {g.name}, "
                f"{g.max_stress / 1e6:.0f} MPa")]
    if g.section_forces is None:
        return rows + [Row("section forces", "not kept by this erection (a file written before they were): the "
                           "stress is the former bound, moments added by size")]
    rows.append(Row("section frame", "x from the start to the end node, z the section's n axis (the surface "
                    "normal side), y = z × x; forces of the part beyond the section on the part before it"))
    f = g.section_forces
    for i, (label, unit) in enumerate(_SECTION_FORCES):
        rows.append(Row(f"{label}, start / end", f"{f[0][i]:.1f} / {f[1][i]:.1f} {unit}"))
    return rows


def _limit_point_row(lp) -> Row:
    """The report's row of the first limit point of the imperfect structure (a LimitPoint), beside the linear
    buckling factor: report only, not in the verdict (it comes from the rod model, which has no layer
    eccentricity and is softer than the frame the buckling check uses); marked "warning" when below 1 (the
    design load not reached in that model)."""
    what = (f"{lp.amplitude * 1e3:.0f} mm imperfection in the {'+' if lp.sign > 0 else '-'} critical mode of "
            f"the rod model (its λ_cr {lp.mode_factor:.2f})" if lp.amplitude > 0 else "no imperfection")
    value = (f"{lp.factor:.2f} x {lp.combination}" if lp.factor is not None
             else f"no limit point below {lp.cap:.2f} x {lp.combination}")
    return Row("first limit point, imperfect structure (nonlinear, report only)", f"{value} ({what})",
               "warning" if lp.factor is not None and lp.factor < 1 else "ok")


def _verdict(ok: bool | None) -> str:
    return "" if ok is None else ("ok" if ok else "FAIL")


def build_report(design: "Design", files: dict[str, Path]) -> Report:
    """The summary a designer wants, with the figures of the run."""
    s = design.summary()
    c = design.curvature
    shape = [
        Row("shell area (kept part of the domain)", f"{s['shell_area_m2']:.1f} m²"),
        Row("required smallest radius (Eq. 2)", f"{c.required_radius:.2f} m"),
        Row("smallest principal radius of the shape", f"{c.worst_radius:.2f} m", _verdict(c.ok)),
    ]
    if design.fairing is not None:
        f = design.fairing
        shape += [Row("after fairing", f"{f.worst_radius_after:.2f} m", _verdict(f.success)),
                  Row("fairing deviation max / mean", f"{f.max_deviation * 1e3:.0f} / {f.mean_deviation * 1e3:.0f} mm")]
    m = design.metrics or {}
    mesh = [Row("pitch", f"{design.config.mesh.pitch:g} m"),
            Row("coverage of the target", f"{100 * m.get('coverage', float('nan')):.2f} %",
                _verdict(m.get("coverage", 0) >= design.config.search.coverage)),
            Row("largest bar stress from the mesh (Eq. 3)", f"{m.get('max_stress', float('nan')) / 1e6:.0f} MPa "
                f"(utilisation {m.get('max_utilisation', float('nan')):.2f})",
                _verdict(m.get("max_utilisation", 2.0) <= 1.0))]
    if design.search is not None:
        mesh.append(Row("guide search", f"{design.search.nfev} trials, {design.search.n_feasible} feasible"))
    choice = design.structural_choice
    if choice:
        k = choice[0]
        mesh.append(Row("guides chosen by the structural checks",
                        f"trial {k['trial']} of the {len(choice)} best by the search objective "
                        f"(smallest check margin {k['margin']:.2f})", _verdict(k["margin"] >= 1.0)))
    t = design.fabrication.summary()["grid"]
    fab = [Row("bars", f"{t['bars']}"), Row("total bar length", f"{t['total_length']:.1f} m"),
           Row("pieces (stock {:g} m)".format(design.config.fabrication.stock), f"{t['pieces']}"),
           Row("connectors", f"{t['connectors']}"), Row("splices", f"{t['splices']}"),
           Row("supports", f"{t['supports']}"), Row("mass (tubes + connectors)", f"{t['mass']:.0f} kg")]
    br = design.fabrication.bracing
    if br is not None:
        n_o = sum(m.direction == "o" for m in br.members)
        offs = ", ".join(f"layer {k} at {1e3 * v:.0f} mm" for k, v in br.info.get("layer_offsets", {}).items())
        fab.append(Row(f"bracing ({br.pattern})", f"{len(br.members)} members ({n_o} along the outline), "
                       f"{br.total_length:.1f} m; {offs} along the normal"))
        an = design.analysis_result
        if an is not None:
            missing = an.braces_not_analysed
            fab.append(Row("bracing members in the structural model", f"{len(br.members) - len(missing)} of "
                           f"{len(br.members)}", _verdict(not missing and not an.unbraced)))
    sections = [("Shape", shape), ("Compass net", mesh), ("Fabrication", fab)]
    if design.analysis_result is not None:
        e = design.erected
        allow_long = design.material.allowable("long")
        ana = [Row("erection (dynamic relaxation)", "converged" if e.converged else "NOT converged",
                   _verdict(e.converged)),
               Row("largest erection stress", f"{e.stress_max / 1e6:.0f} MPa (long-term allowable "
                   f"{allow_long / 1e6:.0f} MPa)", _verdict(e.stress_max <= allow_long)),
               Row("deviation from the compass mesh max / mean",
                   f"{e.deviation_max * 1e3:.0f} / {e.deviation_mean * 1e3:.0f} mm")]
        if getattr(design.analysis_result, "match", None) is not None:
            ana.append(Row("anchors moved to fit the design surface (analysis.match_shape; anchors.csv)",
                           design.analysis_result.match.summary(timing=False).splitlines()[0]))
        ch = design.checks
        if ch is not None:
            if ch.buckling_factor is not None:
                b = ch.governing("buckling_factor")
                where = ""
                if 0 <= b.buckling_node < len(e.nodes):
                    where = ", mode largest at ({:.1f}, {:.1f}, {:.1f}) m".format(*e.nodes[b.buckling_node])
                ana.append(Row("critical buckling factor", f"{ch.buckling_factor:.2f} (minimum "
                               f"{ch.min_buckling_factor:g}; {b.name}{where})", _verdict(ch.buckling_ok)))
                lp = getattr(design.analysis_result, "limit_point", None)
                if lp is not None:
                    ana.append(_limit_point_row(lp))
            if ch.compliance_ratio is not None:
                ana.append(Row("stiffness braced / unbraced (work of the loads)", f"{ch.compliance_ratio:.1f}"))
            d = ch.governing("max_displacement")
            ana.append(Row("largest deflection (SLS)", f"{d.max_displacement * 1e3:.0f} mm ({d.name}; limit "
                           f"{ch.deflection_limit * 1e3:.0f} mm)", _verdict(ch.deflection_ok)))
            g = ch.governing()
            ana.append(Row("governing combination stress", f"{g.max_stress / 1e6:.0f} MPa ({g.name})",
                           _verdict(ch.stress_ok)))
            for row in design.nonlinear:
                value = (f"{row['max_displacement'] * 1e3:.0f} mm (linear {row['linear_displacement'] * 1e3:.0f} mm)"
                         if row["converged"] else "no equilibrium found")
                ana.append(Row(f"nonlinear response, {row['factor']:g} x {row['combination']}", value))
            ana.append(Row("all checks", "", _verdict(ch.passed)))
        elif not e.converged:
            ana.append(Row("load checks", "not run: the erection did not converge", "FAIL"))
        loads = design.analysis_result.loads
        for case in [] if loads is None else loads.cases:  # where each wind case's cpe come from
            if case.kind == "W":
                ana.append(Row(f"wind case {case.name}", f"{case.description}; cpe: {case.cpe_source}"))
        sections.append(("Structure", ana))
        match = getattr(design.analysis_result, "match", None)
        if match is not None:  # analysis.match_shape: before / after, the moves, where the deviation remains
            sections.append(("Erected to the design surface (analysis.match_shape)",
                             [Row(k, v) for k, v in match.report_rows()]))
        if ch is not None and any(c.limit_state == "ULS" for c in ch.combinations):
            sections.append(("Governing element (erection + load, ULS stress)", governing_element_rows(ch, e)))
        why = failing_checks(design)
        if why:
            sections.append(("Why a check fails", [Row(k, v, "FAIL") for k, v in why]))
    figures = report_figures(files)
    # the wall times change from run to run: they go to timings.json, so the report is the same bytes for
    # the same design
    notes = ["Wall times of the stages: timings.json (beside this report)."] if design.timings else []
    from gscad.report_view import view_data

    return Report("gscad design report", sections, figures, notes, view=view_data(design))


# the report's captions of the figures, in the report's order
FIGURE_CAPTIONS = {
    "shape/curvature.png": "Smallest principal radius (Eq. 2), as designed",
    "shape/curvature_faired.png": "… after fairing",
    "mesh/search_trials.png": "Guide search: coverage against largest stress",
    "mesh/mesh_uv.png": "Compass net before the cut, in the parameter plane, with the reasons nodes are missing",
    "mesh/mesh_3d.png": "Trimmed compass net on the surface",
    "fabrication/flat_grid.png": "Flat grid on the ground",
    "analysis/stress.png": "Erection stresses (long-term allowable marked)",
    "analysis/match.png": "Distance of the erected nodes to the design surface, before / after the anchors moved",
}


def report_figures(files: dict[str, Path]) -> list[tuple[str, Path]]:
    """(caption, path relative to the report) of every PNG among ``files`` ({name: path}, with
    "summary.json" beside the report): those of FIGURE_CAPTIONS in its order, any other after them
    captioned with its name, so that every figure of the run is in the report."""
    base = files["summary.json"].parent
    pngs = [name for name in files if name.endswith(".png")]
    order = [n for n in FIGURE_CAPTIONS if n in pngs] + sorted(n for n in pngs if n not in FIGURE_CAPTIONS)
    return [(FIGURE_CAPTIONS.get(n, n), files[n].relative_to(base)) for n in order]


def write_timings(design: "Design", path: Path) -> Path:
    """The stages' wall times (seconds, in the order they ran) as JSON: the one output of a run that is
    not the same bytes for the same design, so it is kept out of the report."""
    stages = [{"stage": t.name, "seconds": round(float(t.seconds), 3)} for t in design.timings]
    return write_json(path, {"stages": stages, "total_seconds": round(sum(r["seconds"] for r in stages), 3)},
                      indent=2)
