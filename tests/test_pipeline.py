"""The whole chain on a small dome from a design file: every stage's result is kept, the figures
of the summary agree with the stages they come from, and every file is written."""

import json
import math

import numpy as np
import pytest
from dome_design import write_dome_design

from gscad.errors import InputError
from gscad.pipeline import Design


PROGRESS: list[str] = []  # the lines the dome's run reported (Design(progress=callable))


@pytest.fixture(scope="module")
def dome_design(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design")
    write_dome_design(folder)
    design = Design.from_toml(folder / "design.toml", progress=PROGRESS.append)
    design.run(folder / "out")
    return design, folder / "out"


def test_every_stage_reports_its_steps(dome_design):
    # progress=callable gets every line: each stage, and the steps inside the long ones
    design, _ = dome_design
    for stage in ("shape ...", "domain and cut ...", "guides and compass net ...", "fabrication ...",
                  "structural analysis ...", "outputs ..."):
        assert stage in PROGRESS
    for step in ("shape: principal curvatures", "domain: cut by", "mesh: the given guides",
                 "erection of", "structural checks", "checks: combination 1/", "nonlinear response",
                 "outputs: fabrication",
                 "outputs: gridshell STEP, tube solids", "outputs: summary and report"):
        assert any(line.startswith(step) for line in PROGRESS), step
    erection = next(line for line in PROGRESS if line.startswith("erection of"))
    assert erection == f"erection of {design.model.n_nodes} nodes, {design.model.n_elements} elements"


def test_every_stage_is_kept_and_the_summary_agrees_with_it(dome_design):
    design, _ = dome_design
    s = design.summary()
    assert s["bars"] == len(design.trimmed.bars)
    assert s["connectors"] == design.fabrication.cutting.totals()["connectors"]
    assert s["total_length_m"] == pytest.approx(design.fabrication.summary()["grid"]["total_length"])
    # the kept part of the paraboloid z = 3 - r²/12 above z = 1.5 is the cap r <= R = sqrt(18), inside
    # the original 10 x 10 m patch: A = 24 pi ((1 + R²/36)^1.5 - 1) = 63.11 m² (the interpolating
    # B-spline is within ~1e-3 of the paraboloid)
    assert s["shell_area_m2"] == pytest.approx(24 * math.pi * (1.5**1.5 - 1), rel=1e-2)
    assert design.erected.converged
    assert s["erection_stress_max_Pa"] == pytest.approx(float(np.max(design.erected.stress)))


def test_every_output_file_is_written_and_readable(dome_design):
    design, out = dome_design
    for name, path in design.files.items():
        assert path.is_file() and path.stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bars"] == design.summary()["bars"]
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 4
    assert "critical buckling factor" in page or "NOT converged" in page


def test_the_report_says_where_each_wind_case_cpe_come_from(dome_design):
    # the defaults are indicative fits of EN 1991-1-4 (loads.CPE_SOURCE): said next to every wind case
    design, out = dome_design
    wind = [c for c in design.analysis_result.loads.cases if c.kind == "W"]
    assert wind and all(c.cpe_source for c in wind)
    md = (out / "report.md").read_text()
    for case in wind:
        row = next(line for line in md.splitlines() if f"wind case {case.name}" in line)
        assert case.cpe_source.split(":")[0] in row and "indicative" in row


def test_a_missing_surface_file_is_an_input_error(tmp_path):
    (tmp_path / "design.toml").write_text('[surface]\nsource = "nothing.step"\n')
    with pytest.raises(InputError, match="nothing.step"):
        Design.from_toml(tmp_path / "design.toml").run()


def test_the_model_analyses_the_built_bracing(dome_design):
    # single source of truth: the structural model's braces are the fabrication's members (the outline
    # members of fabrication.outline_bracing, on by default, included), end point for end point
    design, out = dome_design
    br, model = design.fabrication.bracing, design.model
    outline = [m for m in br.members if m.direction == "o"]
    assert outline and all(m.anchored.any() or (m.supports == -1).all() for m in outline)
    braces = [model.nodes[mb[[0, -1]]] for mb, k in zip(model.members, model.kinds) if k == "brace"]
    assert len(braces) == len(br.members)
    key = lambda pts: frozenset(tuple(np.round(p, 9)) for p in pts)  # noqa: E731
    assert {key(b) for b in braces} == {key(m.points[[0, -1]]) for m in br.members}
    assert design.unbraced == [] and design.braces_not_analysed == []
    s = design.summary()
    assert s["bracing_members"] == len(br.members) and s["bracing_outline_members"] == len(outline)
    assert s["bracing_members_not_analysed"] == 0
    # the outline members are in the files the workshop gets
    text = (out / "fabrication" / "bracing_cutting_list.csv").read_text()
    assert all(m.name in text for m in outline)
    page = (out / "report.md").read_text()
    assert f"{len(br.members)} members ({len(outline)} along the outline)" in page


def test_outline_bracing_is_a_fabrication_key(tmp_path):
    from gscad.config import DesignConfig

    assert DesignConfig().fabrication.outline_bracing is True
    cfg = DesignConfig.from_dict({"fabrication": {"outline_bracing": False}})
    assert cfg.fabrication.outline_bracing is False
    assert DesignConfig.from_dict(cfg.to_dict()).to_dict() == cfg.to_dict()
    with pytest.raises(InputError, match="outline_bracing"):  # an unknown key is refused, with its name
        DesignConfig.from_dict({"analysis": {"outline_bracing": False}})


def _same_numbers(a, b, where="", rel=1e-9):
    """Every number of the JSON data ``a`` equals b's to ``rel`` (same keys, lists, strings, flags)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), where
        for k in a:
            _same_numbers(a[k], b[k], f"{where}.{k}", rel)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _same_numbers(x, y, f"{where}[{k}]", rel)
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=rel, abs=1e-300), where
    else:
        assert a == b, where


def test_the_stage_commands_reproduce_the_run(dome_design, tmp_path):
    # one chain: `gscad mesh`, `gscad fabricate` and `gscad analyse --fabrication` with the same design
    # file call the stages `gscad run` calls, so they rebuild its grid, its bracing and its checks (the
    # same computation twice: equal to rounding, 1e-9 relative)
    from gscad.cli import main

    design, out = dome_design
    toml = design.config.base_dir / "design.toml"
    grid = tmp_path / "grid.json"
    assert main(["mesh", str(design.config.base_dir / "dome.step"), "--config", str(toml), "--out", str(grid)]) == 0
    _same_numbers(json.loads((out / "mesh" / "grid.json").read_text()), json.loads(grid.read_text()), "grid")
    assert main(["fabricate", str(grid), "--config", str(toml), "--out", str(tmp_path / "fab"), "--no-step",
                 "--no-gltf"]) == 0
    for name in ("bracing.json", "cutting_list.json"):
        _same_numbers(json.loads((out / "fabrication" / name).read_text()),
                      json.loads((tmp_path / "fab" / name).read_text()), name)
    # the analysis of the run's own files: its grid and its fabrication folder
    assert main(["analyse", str(out / "mesh" / "grid.json"), "--fabrication", str(out / "fabrication"),
                 "--config", str(toml), "--out", str(tmp_path / "ana")]) == 0
    run_checks = json.loads((out / "analysis" / "checks.json").read_text())
    cli_checks = json.loads((tmp_path / "ana" / "checks.json").read_text())
    _same_numbers(run_checks, cli_checks, "checks")
    assert run_checks["combinations"] and run_checks["deflection_limit"] > 0
    # the deviation is measured from the design surface in both (the CLI's from its --config's shape stage)
    assert run_checks["deviation_reference"] == "design surface" and run_checks["deviation_max"] is not None
    # the deflection limit is the distance between the two farthest supports (in plan) / 200
    sup = np.asarray(design.trimmed.supports)[:, :2]
    span = max(np.linalg.norm(p - q) for p in sup for q in sup)
    assert cli_checks["deflection_limit"] == pytest.approx(span / 200.0, rel=1e-12)
    assert cli_checks["deviation_limit"] == pytest.approx(span / 100.0, rel=1e-12)
    # the built members and connector masses are what is analysed: a fabrication without outline
    # members or without connector mass gives other checks
    assert main(["analyse", str(out / "mesh" / "grid.json"), "--config", str(toml), "--out",
                 str(tmp_path / "light"), "--connector-mass", "0"]) == 0
    light = json.loads((tmp_path / "light" / "checks.json").read_text())
    assert light["combinations"][0]["max_displacement"] != pytest.approx(
        run_checks["combinations"][0]["max_displacement"], rel=1e-6)
    # options of the built members are refused next to a fabrication folder (they come from it)
    assert main(["analyse", str(out / "mesh" / "grid.json"), "--fabrication", str(out / "fabrication"),
                 "--out", str(tmp_path / "x"), "--bracing", "none"]) == 2


def test_the_design_keeps_one_declared_field_per_stage(dome_design):
    from gscad import stages

    design, _ = dome_design
    assert isinstance(design.shape_result, stages.ShapeResult) and isinstance(design.domain_result, stages.DomainResult)
    assert isinstance(design.mesh_result, stages.MeshResult)
    assert isinstance(design.fabrication_result, stages.FabricationResult)
    assert isinstance(design.analysis_result, stages.AnalysisResult)
    assert isinstance(design.report_result, stages.ReportResult) and design.files == design.report_result.files
    assert design.structural is None and design.structural_choice == []  # guides given: nothing re-ranked
    # the short names read the stage results
    assert design.trimmed is design.mesh_result.trimmed and design.checks is design.analysis_result.checks
    assert design.fabrication is design.fabrication_result.fabrication
    assert design.fabrication.bracing is design.fabrication_result.bracing
    # the materials and sections come from the config, parsed once
    assert design.material is design.config.material.material and design.section is design.config.section.tube
    # before run: every stage result None, an empty summary
    fresh = Design(design.config)
    assert fresh.shape_result is None and fresh.trimmed is None and fresh.checks is None and fresh.summary() == {}
