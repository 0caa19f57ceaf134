"""``gscad analyse GRID.json``: erection by dynamic relaxation, Eurocode loads, checks, GSA file.

The ``analyse`` stage of ``gscad run`` (gscad.stages.analyse) with the design file's defaults. What is
analysed is what is built: the bracing, connector masses and layer offset are those of the
fabrication folder ``--fabrication DIR`` (written by ``gscad fabricate`` or the fabrication/ folder of
``gscad run``), or without it those the ``fabricate`` stage makes of the grid with the same options.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gscad.cli._options import CONFIG_OPTION, apply, floats, help_for, load_config, pairs, progress
from gscad.errors import InputError

_BUILT = ("--bracing", "--outline-bracing", "--layer-offset", "--connector-mass")


def _snow(text: str, current):
    from gscad.config import SnowConfig

    if text.strip().lower() == "none":
        return None
    d = pairs(text, "--snow")
    base = current if current is not None else SnowConfig()
    try:
        return SnowConfig(**{"sk": base.sk, "exposure": base.exposure, "thermal": base.thermal,
                             **{k: float(v) for k, v in d.items()}})
    except TypeError:
        raise InputError(f"--snow {text!r}: keys are sk (kN/m²), exposure, thermal") from None
    except ValueError:
        raise InputError(f"--snow {text!r}: values must be numbers") from None


def _wind(text: str, current):
    from gscad.config import WindConfig

    if text.strip().lower() == "none":
        return None
    d = pairs(text, "--wind")
    base = current if current is not None else WindConfig()
    if set(d) - {"vb", "terrain"}:
        raise InputError(f"--wind {text!r}: keys are vb (m/s) and terrain (0, I, II, III, IV)")
    try:
        vb = float(d["vb"]) if "vb" in d else base.vb
    except ValueError:
        raise InputError(f"--wind: vb={d['vb']!r} is not a number") from None
    return WindConfig(vb=vb, terrain=d.get("terrain", base.terrain).upper())


def register(app: typer.Typer) -> None:
    @app.command("analyse")
    def analyse(
        grid: Path = typer.Argument(..., help="Trimmed grid JSON (mesh/grid.json of 'gscad run', 'gscad mesh --out')."),
        out: Path = typer.Option(..., "--out", help="Folder for model.json, erected.json, checks.json, figures."),
        config: Optional[Path] = CONFIG_OPTION(),
        fabrication: Optional[Path] = typer.Option(
            None, "--fabrication", help="Fabrication folder (of 'gscad fabricate' or 'gscad run'): analyse its "
                                        "bracing members, connector mass and layer offset."),
        tube: Optional[str] = typer.Option(None, "--tube", help=help_for("Tube DIAMETERxWALL, mm.", "section.tube")),
        bracing_tube: Optional[str] = typer.Option(None, "--bracing-tube", help=help_for(
            "Tube of the bracing members, mm ('' = the bars' tube).", "section.bracing")),
        material: Optional[str] = typer.Option(None, "--material", help=help_for(
            "Tube material: gfrp or timber (custom: in the design file).", "material.name")),
        bracing: Optional[str] = typer.Option(None, "--bracing", help=help_for(
            "Bracing pattern (without --fabrication): none, a, b, both, quad-a, quad-b, quad-x, quad-alternate, "
            "quad-checker.", "fabrication.bracing")),
        outline_bracing: Optional[bool] = typer.Option(None, "--outline-bracing/--no-outline-bracing", help=help_for(
            "Brace the cut cells along the outline (without --fabrication).", "fabrication.outline_bracing")),
        layer_offset: Optional[float] = typer.Option(None, "--layer-offset", "--eccentricity", help=help_for(
            "Layer axis distance at the couplers, m (without --fabrication).", "fabrication.layer_offset")),
        connector_mass: Optional[float] = typer.Option(None, "--connector-mass", help=help_for(
            "kg per coupler (without --fabrication).", "loads.connector_mass")),
        cladding: Optional[float] = typer.Option(None, "--cladding", help=help_for("Cladding, kg/m².",
                                                                                 "loads.cladding")),
        snow: Optional[str] = typer.Option(None, "--snow", help="Snow (EN 1991-1-3): sk=kN/m²[,exposure=,thermal=] "
                                                                 "or none (design file: loads.snow; default sk=0.45)."),
        wind: Optional[str] = typer.Option(None, "--wind", help="Wind (EN 1991-1-4): vb=m/s[,terrain=0|I|II|III|IV] "
                                                                 "or none (design file: loads.wind; default vb=26, "
                                                                 "terrain=III)."),
        deflection_limit: Optional[float] = typer.Option(None, "--deflection-limit", help=help_for(
            "SLS deflection limit span / this (span: largest distance between two supports).",
            "analysis.deflection_limit")),
        buckling_min: Optional[float] = typer.Option(None, "--buckling-min", help=help_for(
            "Smallest acceptable buckling factor.", "analysis.buckling_min")),
        deviation_limit: Optional[float] = typer.Option(None, "--deviation-limit", help=help_for(
            "Largest deviation of the erected shape from the design surface: span / this.",
            "analysis.deviation_limit")),
        buckling: Optional[bool] = typer.Option(None, "--buckling/--no-buckling", help=help_for(
            "Linear buckling per ULS combination.", "analysis.buckling")),
        snap: Optional[float] = typer.Option(None, "--snap", help=help_for(
            "Support stubs shorter than this fraction of the pitch are anchored at their last node.", "analysis.snap")),
        supports: Optional[str] = typer.Option(None, "--supports", help=help_for(
            "Anchor kind: pinned or clamped.", "analysis.supports")),
        subdivide: Optional[int] = typer.Option(None, "--subdivide", help=help_for(
            "Elements per grid segment.", "analysis.subdivide")),
        prune: Optional[bool] = typer.Option(None, "--prune/--no-prune", help=help_for(
            "Drop bar ends beyond their last crossing/support (free cantilevers) and corner knees.", "analysis.prune")),
        nonlinear: Optional[str] = typer.Option(None, "--nonlinear-factors", help=help_for(
            "Factors of the governing buckling combination solved nonlinearly, e.g. 1,1.5, or none.",
            "analysis.nonlinear_factors")),
        design_surface: Optional[str] = typer.Option(
            None, "--design-surface", help="The surface built (e.g. shape/target.step of 'gscad run'), for the "
                                           "deviation of the erected shape (default: with --config, the surface "
                                           "its shape stage builds; without, the grid's own geometry)."),
        gwa: Optional[Path] = typer.Option(None, "--gwa",
                                           help="GSA .gwa file of the erected model (default OUT/model.gwa)."),
    ) -> None:
        """Erect the grid (dynamic relaxation), load it (Eurocodes) and check stress, deflection, buckling."""
        import json

        from gscad import stages
        from gscad._files import check_writable_dir, check_writable_file, save_figure, write_text
        from gscad._progress import stage
        from gscad.analysis.plots import deviation_figure
        from gscad.compass.grid import TrimmedGrid
        from gscad.pipeline_outputs import write_analysis

        check_writable_dir(out, "--out")  # before any computation
        if gwa is not None:
            check_writable_file(gwa, "--gwa")
        cfg = load_config(config)
        if snow is not None:
            cfg.loads.snow = _snow(snow, cfg.loads.snow)
        if wind is not None:
            cfg.loads.wind = _wind(wind, cfg.loads.wind)
        factors = None
        if nonlinear is not None:
            factors = [] if nonlinear.strip().lower() == "none" else floats(nonlinear, "--nonlinear-factors")
        built_options = {"fabrication.bracing": ("--bracing", bracing),
                         "fabrication.outline_bracing": ("--outline-bracing", outline_bracing),
                         "fabrication.layer_offset": ("--layer-offset", layer_offset),
                         "loads.connector_mass": ("--connector-mass", connector_mass)}
        if fabrication is not None:
            given = [opt for opt, v in built_options.values() if v is not None]
            if given:
                raise InputError(f"{given[0]} comes from the fabrication folder {fabrication}: leave it out, "
                                 "or analyse without --fabrication")
        cfg = apply(cfg, {
            **built_options, "section.tube": ("--tube", tube), "section.bracing": ("--bracing-tube", bracing_tube),
            "material.name": ("--material", material), "loads.cladding": ("--cladding", cladding),
            "analysis.deflection_limit": ("--deflection-limit", deflection_limit),
            "analysis.deviation_limit": ("--deviation-limit", deviation_limit),
            "analysis.buckling_min": ("--buckling-min", buckling_min), "analysis.buckling": ("--buckling", buckling),
            "analysis.snap": ("--snap", snap), "analysis.supports": ("--supports", supports),
            "analysis.subdivide": ("--subdivide", subdivide), "analysis.prune": ("--prune", prune),
            "analysis.nonlinear_factors": ("--nonlinear-factors", factors)})
        if not grid.exists():
            raise InputError(f"grid file {grid} does not exist")
        trimmed = TrimmedGrid.load_json(grid)  # bad input: one line, before any progress
        built = None if fabrication is None else stages.FabricationResult.load(fabrication)
        with progress() as reporter:
            if built is None:
                with stage(reporter, "fabrication"):
                    built = stages.fabricate(cfg, trimmed)
            surface = None
            if design_surface is not None:
                from gscad.cli.surface import load_surface

                surface = load_surface(design_surface)
            elif config is not None:  # the design file's surface as its shape stage builds it (faired)
                with stage(reporter, "shape"):
                    surface = stages.shape(cfg, progress=reporter).target
            with stage(reporter, "structural analysis"):
                result = stages.analyse(cfg, trimmed, built, design_surface=surface, progress=reporter)
            with stage(reporter, "files"):
                files = write_analysis(result, out, gwa=gwa)
                save_figure(deviation_figure(result.erected), out / "deviation.png", dpi=120, bbox_inches=None)
                if result.checks is not None and result.checks.buckling_factor is not None:
                    _mode_figure(result, out / "buckling_mode.png")
        model, erected, material_ = result.model, result.erected, cfg.material.material
        typer.echo(f"model: {model.n_nodes} nodes, {model.n_elements} elements, {len(model.supports)} supports, "
                   f"{len(model.crossings)} crossings; bracing: "
                   f"{0 if built.bracing is None else len(built.bracing.members)} members"
                   + (f" from {fabrication}" if fabrication is not None else f" ({cfg.fabrication.bracing})"))
        typer.echo(f"erection: {'converged' if erected.converged else 'NOT converged'} in {erected.iterations} DR + "
                   f"{erected.newton_iterations} Newton iterations, residual {erected.residual:.2g} N")
        typer.echo(f"erection stress max: {erected.stress_max / 1e6:.1f} MPa "
                   f"(allowable long term {material_.allowable('long') / 1e6:.0f} MPa)")
        typer.echo(f"deviation from the compass mesh: max {erected.deviation_max * 1e3:.0f} mm, "
                   f"mean {erected.deviation_mean * 1e3:.0f} mm")
        ch = result.checks
        if ch is not None:
            g = ch.governing()
            typer.echo(f"combinations: {len(ch.combinations)}; governing stress {g.max_stress / 1e6:.1f} MPa "
                       f"({g.name}); deflection limit {ch.deflection_limit * 1e3:.0f} mm (span {result.span:.2f} m "
                       f"/ {cfg.analysis.deflection_limit:g})")
            if ch.buckling_factor is not None:
                typer.echo(f"buckling factor: {ch.buckling_factor:.3g} (minimum {ch.min_buckling_factor:g})")
            if ch.stiffness_ratio is not None:
                typer.echo(f"stiffness ratio braced/unbraced: {ch.stiffness_ratio:.3g} (max displacement), "
                           f"{ch.compliance_ratio:.3g} (compliance)")
            for row in result.nonlinear:
                typer.echo(f"nonlinear {row['factor']:g} x {row['combination']}: " + (
                    f"{row['max_displacement'] * 1e3:.0f} mm (linear {row['linear_displacement'] * 1e3:.0f} mm)"
                    if row["converged"] else "no equilibrium found"))
            typer.echo(f"checks: {'PASS' if ch.passed else 'FAIL'}")
        typer.echo(f"GSA file: {files['model.gwa']}")
        write_text(out / "summary.txt", json.dumps({"erection_stress_max": erected.stress_max,
                                                    "deviation_max": erected.deviation_max,
                                                    "deviation_mean": erected.deviation_mean}, sort_keys=True))


def _mode_figure(result, path: Path) -> None:
    """The buckling mode of the governing combination, drawn on the erected shape."""
    from gscad._files import save_figure
    from gscad.analysis import frame as fr
    from gscad.analysis.checks import erected_n_axes
    from gscad.analysis.plots import mode_figure

    ch, erected, model = result.checks, result.erected, result.model
    worst = ch.governing("buckling_factor")
    frm = fr.build_frame(model, erected.nodes, directors=erected_n_axes(model, erected))
    bk = fr.buckling(frm, result.loads.forces(worst.name) - erected.external_loads,
                     prestress=erected.axial_force, k=1)
    save_figure(mode_figure(erected.nodes, model.elements, bk.modes[0], bk.critical,
                            amplitude=0.05 * model.span()), path, dpi=120, bbox_inches=None)
