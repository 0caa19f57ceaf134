"""Small inputs shared by the analysis tests (imported by the test modules; pytest puts this folder on the path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_bump_grid(folder: Path):
    """A dome-like bump (paraboloid patch 12 x 12 m, 3 m high) meshed at 1 m pitch, cut by the plane z = 0,
    written as ``folder/grid.json``. Returns (path, TrimmedGrid)."""
    from gscad.compass import GuideCurves, compass_mesh
    from gscad.surfaces import Surface
    from gscad.surfaces.domain import Plane

    s = np.linspace(-6, 6, 7)
    X, Y = np.meshgrid(s, s, indexing="ij")
    srf = Surface.from_points(np.stack([X, Y, 3.0 - 0.05 * (X**2 + Y**2)], axis=-1))
    u0, u1, v0, v1 = srf.bounds
    guides = GuideCurves.geodesic(srf, origin=((u0 + u1) / 2, (v0 + v1) / 2), angle=0.0)
    trimmed = compass_mesh(srf, guides, pitch=1.0).trim(Plane(z=0.0))
    path = Path(folder) / "grid.json"
    trimmed.save_json(path)
    return path, trimmed
