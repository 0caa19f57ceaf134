"""Small inputs shared by the analysis tests (imported by the test modules; pytest puts this folder on the path)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gscad.analysis.model import StructuralModel
from gscad.materials import Material, Section


@dataclass(frozen=True)
class UnitSquare(Section):
    """The 45° bend benchmark's section: A = 1, I = 1/12, J = 1/6 (GJ = 8.333e5 with G = E/2)."""

    A: float = 1.0
    I_n: float = 1.0 / 12
    I_g: float = 1.0 / 12
    J: float = 1.0 / 6
    v_n: float = 0.5
    v_g: float = 0.5
    kind = "benchmark"


def bend45(n: int = 16):
    """Bathe & Bolourchi's 45° bend: the arc of radius 100 from (0, 0, 0) tangent to +x (centre (0, 100, 0)),
    n elements, UnitSquare, E = 1e7, G = E/2, clamped at its start. Returns (model, F) with F (n + 1, 3) the
    dead tip load 600 out of the arc's plane."""
    phi = np.linspace(0.0, np.pi / 4, n + 1)
    pts = np.c_[100 * np.sin(phi), 100 * (1 - np.cos(phi)), 0 * phi]
    mat = Material("benchmark", E=1e7, G=0.5e7, density=1.0, strength=1e9)
    model = StructuralModel.from_members([pts], UnitSquare(), mat, supports=[[0, 0, 0]], support_kind="clamped")
    F = np.zeros((n + 1, 3))
    F[-1, 2] = 600.0
    return model, F


def braced_cap(section: Section, material: Material, n: int = 5, extra_bar=None) -> StructuralModel:
    """n x n bars on a shallow cap (4 x 4 m, 1.5 m high), one diagonal brace per cell, border pinned;
    ``extra_bar(P)`` returns a further bar polyline from the (n, n, 3) grid points P."""
    s = np.linspace(0, 4, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 1.5 - 0.09 * ((X - 2) ** 2 + (Y - 2) ** 2)], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    braces = [np.array([P[i, j], P[i + 1, j + 1]]) for i in range(n - 1) for j in range(n - 1)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    extra = [] if extra_bar is None else [extra_bar(P)]
    return StructuralModel.from_members(lines + braces + extra, section, material, supports=border,
                                        kinds=["bar"] * (2 * n) + ["brace"] * len(braces) + ["bar"] * len(extra))


def spherical_cap(section: Section, material: Material, n: int, span: float, rise: float, **kw):
    """A spherical-cap grid of n x n nodes over a span x span square, bars straight at rest laid on it,
    border pinned (``kw`` to from_members). Returns (model, P) with P (n, n, 3) the grid points, m."""
    R = (span**2 / 2 + rise**2) / (2 * rise)
    s = np.linspace(-span / 2, span / 2, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, np.sqrt(R**2 - X**2 - Y**2) - (R - rise)], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    return StructuralModel.from_members(lines, section, material, supports=border, **kw), P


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
