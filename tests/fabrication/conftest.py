"""Fixtures of the fabrication tests (the grids are built in fabrication_helpers.py)."""

from __future__ import annotations

import pytest
from fabrication_helpers import make_cylinder_grid, make_plane_grid

from gscad.compass.grid import TrimmedGrid


@pytest.fixture(scope="session")
def cylinder_grid() -> TrimmedGrid:
    return make_cylinder_grid()


@pytest.fixture(scope="session")
def plane_grid() -> TrimmedGrid:
    return make_plane_grid()
