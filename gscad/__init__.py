"""gscad: from a freeform shape to a buildable elastic gridshell.

The stages, in the order of the flow: ``gscad.surfaces`` (shape, curvature check, fairing, domain and
cut), ``gscad.compass`` (compass-method meshing, metrics, trimming, guide search),
``gscad.fabrication`` (flat grid, cutting lists, bracing, STEP/DXF/glTF) and ``gscad.analysis``
(structural model, erection, loads, checks, GSA files); ``gscad.Design`` runs the whole chain.
The stage packages (and OCP, build123d, numba, scipy, matplotlib behind them) are imported on first use
of a name of this table, so ``import gscad`` and ``gscad --help`` stay quick (tests/test_startup.py).
"""

from __future__ import annotations

import importlib
from typing import Any

from gscad._kernels import configure_cache
from gscad.errors import (ConvergenceError, ExportError, GeometryError, GscadError, InputError,
                          MeshingError, MissingExtraError)

configure_cache()  # before numba is imported: where the compiled kernels are cached (gscad._kernels)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "Surface", "Material", "Tube", "Rectangle",
    "surfaces", "compass", "fabrication", "analysis",
    "Design", "DesignConfig",
    "Grid", "TrimmedGrid", "GuideCurves", "compass_mesh", "search_guides", "fabricate",
    "StructuralModel", "relax",
    "GscadError", "InputError", "GeometryError", "MeshingError", "ConvergenceError", "ExportError",
    "MissingExtraError",
]

_LAZY = {
    "Surface": ("gscad.surfaces.surface", "Surface"),
    "Material": ("gscad.materials", "Material"),
    "Tube": ("gscad.materials", "Tube"),
    "Rectangle": ("gscad.materials", "Rectangle"),
    "surfaces": ("gscad.surfaces", None),
    "compass": ("gscad.compass", None),
    "fabrication": ("gscad.fabrication", None),
    "analysis": ("gscad.analysis", None),
    "Design": ("gscad.pipeline", "Design"),
    "Grid": ("gscad.compass", "Grid"),
    "TrimmedGrid": ("gscad.compass", "TrimmedGrid"),
    "GuideCurves": ("gscad.compass", "GuideCurves"),
    "compass_mesh": ("gscad.compass", "compass_mesh"),
    "search_guides": ("gscad.compass", "search_guides"),
    "fabricate": ("gscad.fabrication", "fabricate"),
    "StructuralModel": ("gscad.analysis", "StructuralModel"),
    "relax": ("gscad.analysis", "relax"),
    "DesignConfig": ("gscad.config", "DesignConfig"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module_name, attr = _LAZY[name]
        module = importlib.import_module(module_name)
        value = module if attr is None else getattr(module, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gscad' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
