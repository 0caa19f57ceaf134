"""Make the small figures the README shows, from a run of the built-in demo.

    python docs/make_figures.py            # writes docs/*.png (about a minute)
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from gscad._files import save_figure  # noqa: E402
from gscad.compass.plots import plot_mesh_3d  # noqa: E402
from gscad.compass.search_plots import plot_trials, structural_marks  # noqa: E402
from gscad.pipeline import Design  # noqa: E402

DPI = 60


def main(folder: Path) -> None:
    design = Design.demo().run()
    figures = {
        "curvature.png": design.curvature.plot(view="plan"),
        "search.png": plot_trials(design.search, **structural_marks(design.structural_choice)),
        "mesh.png": plot_mesh_3d(design.trimmed),
        "flat_grid.png": design.fabrication.flat.plot(labels=False),
        "stress.png": design.erected.figure(),
    }
    if design.curvature_faired is not None:
        figures["curvature_faired.png"] = design.curvature_faired.plot(view="plan")
    for name, fig in figures.items():
        print(save_figure(fig, folder / name, dpi=DPI))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
