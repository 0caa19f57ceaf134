"""The section frame of every element: the axes its section forces are resolved in.

Convention (shared by ``ErectedShape.section_forces`` and the load results' ``section_forces``):

- axis 1 = x: along the element, from its start node to its end node (unit);
- axis 3 = z: the section's n axis (the axis the GSA file's EL orientation angle puts GSA's local z on):
  the material director d1 at equilibrium for the twisting-rod model (``ErectedShape.directors``); for the
  3-DOF rod model and the linear frame, the net's normal projected perpendicular to the element (the recipe
  of :func:`gscad.analysis._twist.initial_directors` on the geometry in question), sign continuous along
  each member;
- axis 2 = y = z × x (right-handed x, y, z: GSA's local y).
"""

from __future__ import annotations

import numpy as np

from gscad.analysis._twist import initial_directors
from gscad.analysis.model import StructuralModel
from gscad.errors import InputError

__all__ = ["section_axes"]


def section_axes(model: StructuralModel, nodes: np.ndarray, directors: np.ndarray | None = None) -> np.ndarray:
    """(e, 3, 3) rows = the unit axes (x, y, z) of every model element at the positions ``nodes`` (n, 3), m.

    directors: (e, 3) the section's n axis of each element (e.g. ``ErectedShape.directors``), projected
    perpendicular to the element; zero rows (or None: all) take the net's normal (``initial_directors``).
    """
    x = np.asarray(nodes, dtype=float).reshape(-1, 3)
    if len(x) != model.n_nodes:
        raise InputError(f"nodes must give one position per model node ({model.n_nodes}), not {len(x)}")
    ep, eq = model.elements[:, 0], model.elements[:, 1]
    t = x[eq] - x[ep]
    ln = np.linalg.norm(t, axis=1)
    if not np.all(ln > 0):
        raise InputError(f"element {int(np.argmin(ln))} has zero length at these positions: move its nodes apart")
    t /= ln[:, None]
    elem = np.arange(model.n_elements)
    if directors is None:
        z = initial_directors(model, x, ep, eq, elem)
    else:
        z = np.asarray(directors, dtype=float).reshape(model.n_elements, 3).copy()
        z -= t * np.sum(z * t, axis=1)[:, None]
        unknown = np.linalg.norm(z, axis=1) <= 1e-9
        if unknown.any():
            z[unknown] = initial_directors(model, x, ep, eq, elem)[unknown]
        z /= np.linalg.norm(z, axis=1)[:, None]
    y = np.cross(z, t)
    return np.stack([t, y, z], axis=1)
