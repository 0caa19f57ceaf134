"""``gscad search FILE|demo``: search the guide curves whose compass net covers the target best."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional

import typer

from gscad.cli._options import DEFAULTS, apply, load_config
from gscad.errors import InputError

__all__ = ["register", "parse_range"]


def parse_range(text: str | None, name: str, default: tuple[float, float]) -> tuple[float, float]:
    """'A' or 'A,B' in degrees → (a, b) in radians; None → default (radians)."""
    if text is None:
        return default
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [math.radians(float(p)) for p in parts]
        if len(vals) not in (1, 2):
            raise ValueError
    except ValueError as exc:
        raise InputError(f"{name} {text!r} must be one angle or LOW,HIGH in degrees (e.g. {name} 0,90)") \
            from exc
    return (vals[0], vals[-1])


def _uv_range(text: str | None, name: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        vals = [float(p) for p in text.split(",")]
        if len(vals) not in (1, 2):
            raise ValueError
    except ValueError as exc:
        raise InputError(f"{name} {text!r} must be LOW,HIGH in the domain's parameter "
                         f"(e.g. {name} 0.3,0.7)") from exc
    return (vals[0], vals[-1])


_HELP = {
    "cut": "Cutting outline face, z=H or plane:px,py,pz,nx,ny,nz; its kept side must be covered (demo default: "
           "the target surface, trimmed at z=0).",
    "extend": "FILE is the target surface: mesh its extension by this many metres.",
    "objective": "max_utilisation, total_length, bar_count, connector_count or max_shear.",
    "angle": "Range of guide 0's direction, degrees LOW,HIGH (default 0,90).",
    "crossing": "Range of the angle between the guides, degrees LOW,HIGH (default 90).",
    "guides": "Guide kinds, comma separated: geodesic, planar, vertical, iso.",
    "progress": "Progress bar (default: when stderr is a terminal).",
    "workers": "Worker processes (default: all cores).",
    "u": "Range of O's u, LOW,HIGH (default: the middle half of the target).",
    "tube": "Tube DxT in mm, e.g. 41.7x3.5 (default: the demo's).",
    "out": "Best grid JSON; the trial table (CSV) and figures (PNG) go next to it.",
}


def register(app: typer.Typer) -> None:
    @app.command("search")
    def search(
        file: str = typer.Argument(..., help="Domain surface file (.step .iges .brep .3dm) or 'demo'."),
        pitch: float = typer.Option(DEFAULTS.mesh.pitch, "--pitch", help="Compass opening w (node spacing), m "
                                                                         "(design file: mesh.pitch)."),
        cut: Optional[str] = typer.Option(None, "--cut", help=_HELP["cut"]),
        extend: Optional[float] = typer.Option(None, "--extend", help=_HELP["extend"]),
        trials: int = typer.Option(DEFAULTS.search.trials, "--trials",
                                   help="Number of trials (scan + differential evolution) "
                                        "(design file: search.trials)."),
        workers: Optional[int] = typer.Option(None, "--workers", help=_HELP["workers"]),
        seed: int = typer.Option(DEFAULTS.search.seed, "--seed",
                                 help="Seed (same seed, same result) (design file: search.seed)."),
        objective: str = typer.Option(DEFAULTS.search.objective, "--objective", help=_HELP["objective"]),
        coverage: float = typer.Option(100 * DEFAULTS.search.coverage, "--coverage",
                                       help="Smallest covered share of the target, % "
                                            "(design file: search.coverage, as a fraction)."),
        locking: float = typer.Option(DEFAULTS.mesh.shear_limit_deg, "--shear-limit", "--locking",
                                      help="Largest shear angle before locking, degrees "
                                           "(design file: mesh.shear_limit_deg)."),
        angle: Optional[str] = typer.Option(None, "--angle", help=_HELP["angle"]),
        crossing: Optional[str] = typer.Option(None, "--crossing", help=_HELP["crossing"]),
        u: Optional[str] = typer.Option(None, "--u", help=_HELP["u"]),
        v: Optional[str] = typer.Option(None, "--v", help="Range of O's v, LOW,HIGH."),
        guides: str = typer.Option("geodesic", "--guides", help=_HELP["guides"]),
        tube: Optional[str] = typer.Option(None, "--tube", help=_HELP["tube"]),
        material: str = typer.Option(DEFAULTS.material.name, "--material",
                                     help="Tube material: gfrp or timber (design file: material.name)."),
        progress: Optional[bool] = typer.Option(None, "--progress/--no-progress", help=_HELP["progress"]),
        out: Path = typer.Option(Path("best.json"), "--out", help=_HELP["out"]),
    ) -> None:
        """Search guide curves: every trial meshes the domain and is checked for coverage and stress."""
        from gscad.cli.mesh import parse_cut
        from gscad.compass.search import SearchSpace, search_guides
        from gscad.compass.search_plots import plot_best, plot_trials, save_figure
        from gscad.data import demo
        from gscad.materials import Tube

        spec = parse_cut(cut)
        if file == "demo":  # cover the kept piece of the demo's domain above --cut (default z = 0)
            from gscad.surfaces.domain import cut as cut_domain

            cutting = None if spec is None else spec.cutting(None, "the demo surface")
            domain = demo.domain_surface() if extend is None else demo.domain_surface(float(extend))
            target = trim = cut_domain(domain, cutting if cutting is not None else demo.cutting(), keep="largest")
        else:
            from gscad.cli.surface import load_surface

            srf = load_surface(file)
            cutting = None if spec is None else spec.cutting(getattr(srf, "boundary", None), file)
            trim = cutting
            if extend is not None:
                from gscad.surfaces.domain import extend as extend_surface

                domain = extend_surface(srf, float(extend))
                target = cutting if cutting is not None else srf
            else:
                domain = srf
                if cutting is None:
                    raise InputError("give --cut (the kept side is the target) or --extend (FILE is the "
                                     "target and its extension the domain)")
                target = cutting
        section = demo.tube() if tube is None else Tube.parse(tube)
        mat = apply(load_config(None), {"material.name": ("--material", material)}).material.material
        space = SearchSpace(u=_uv_range(u, "--u"), v=_uv_range(v, "--v"),
                            angle=parse_range(angle, "--angle", (0.0, math.pi / 2)),
                            crossing=parse_range(crossing, "--crossing", (math.pi / 2, math.pi / 2)),
                            kinds=tuple(k.strip().lower() for k in guides.split(",") if k.strip()))
        show = sys.stderr.isatty() if progress is None else progress
        res = search_guides(domain, target, pitch, section, mat, space=space,
                            coverage_min=coverage / 100.0, locking_angle=math.radians(locking),
                            objective=objective, trials=trials, seed=seed, max_workers=workers, progress=show,
                            cutting=trim)
        typer.echo(f"surface: {file}")
        typer.echo(f"trials: {res.nfev} ({res.n_feasible} feasible) in {res.elapsed:.1f} s")
        typer.echo(res.message)
        if res.x is not None:
            x = res.x
            typer.echo(f"best: trial {x['trial']}, {x['kind']} guides, O = ({x['u']:.6g}, {x['v']:.6g}), "
                       f"angle {math.degrees(x['angle']):.3f} deg, "
                       f"crossing {math.degrees(x['crossing']):.3f} deg")
        if res.best is not None:
            b = res.best
            typer.echo(f"coverage: {100 * b['coverage']:.3f} %   "
                       f"max stress: {b['max_stress'] / 1e6:.1f} MPa   "
                       f"utilisation: {b['max_utilisation']:.3f}   "
                       f"shear: [{math.degrees(b['min_shear']):.1f}, {math.degrees(b['max_shear']):.1f}] deg")
            typer.echo(f"bars: {b['bar_count']}   connectors: {b['connector_count']}   "
                       f"length: {b['total_length']:.1f} m")
        stem = out.with_suffix("")
        written = []
        if res.grid is not None:
            (res.trimmed if res.trimmed is not None else res.grid).save_json(out)
            written.append(out)
        csv_path = Path(f"{stem}_trials.csv")
        res.table_csv(csv_path)
        written.append(csv_path)
        if res.nfev:
            written.append(save_figure(plot_trials(res), Path(f"{stem}_trials.png")))
        if res.grid is not None:
            written.append(save_figure(plot_best(res), Path(f"{stem}_mesh.png")))
            written.append(save_figure(plot_best(res, view="3d"), Path(f"{stem}_mesh3d.png")))
        for p in written:
            typer.echo(f"wrote: {p}")
        if not res.success:  # the files above are written all the same (the best trial found)
            from gscad.errors import MeshingError

            raise MeshingError(f"the search found no feasible guides: {res.message}")
