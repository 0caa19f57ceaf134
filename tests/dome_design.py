"""The small dome design of the whole-chain tests (test_pipeline.py, test_reproducible.py): a shallow dome
z = 3 - (x² + y²) / 12 over a 10 x 10 m square, written as a user's STEP file, and its design file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

DESIGN_TOML = ('[surface]\nsource = "dome.step"\n'
               '[domain]\nextend = 1.0\ncut = "z=1.5"\n'
               '[mesh]\npitch = 1.0\n'
               '[guides]\nmode = "given"\norigin = [0.5, 0.5]\nangle_deg = 45\n'
               '[fabrication]\nbracing = "quad-alternate"\n'
               '[analysis]\nbuckling_min = 1.0\n')


def write_dome_design(folder: Path) -> Path:
    """Write ``folder/dome.step`` and ``folder/design.toml``; returns the design file's path."""
    from gscad.surfaces import Surface

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    x, y = np.meshgrid(np.linspace(-5, 5, 7), np.linspace(-5, 5, 7), indexing="ij")
    Surface.from_points(np.stack([x, y, 3 - (x**2 + y**2) / 12], -1)).write(folder / "dome.step")
    (folder / "design.toml").write_text(DESIGN_TOML)
    return folder / "design.toml"
