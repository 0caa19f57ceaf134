"""Fabrication data from the trimmed compass net: flat grid, tube layers, cutting lists, bracing, exports.

    fab = fabricate(trimmed, stock=12.0, layer_offset=0.068, bracing="quad-alternate")
    fab.cutting.totals(); fab.flat.plot(); fab.export("out/")
    show(fab.to_build123d())                       # ocp_vscode (drawn in mm, build123d's convention)
    build123d.export_step(fab.to_build123d(), "gridshell.step")   # right size with build123d's default unit
"""

from __future__ import annotations

from gscad.fabrication.bracing import PATTERNS, BraceMember, Bracing, bracing
from gscad.fabrication.cutting_list import CutBar, CuttingList, cutting_list, place_splices
from gscad.fabrication.dxf import export_dxf_3d, export_dxf_flat
from gscad.fabrication.flat import FlatBar, FlatGrid, flat_grid
from gscad.fabrication.gltf import export_gltf
from gscad.fabrication.layers import LayerBar, LayeredGrid, layered
from gscad.fabrication.model import Fabrication, fabricate
from gscad.fabrication.step import export_step, export_step_flat, to_build123d, to_cadquery

__all__ = ["FlatBar", "FlatGrid", "flat_grid", "LayerBar", "LayeredGrid", "layered", "CutBar", "CuttingList",
           "cutting_list", "place_splices", "BraceMember", "Bracing", "bracing", "PATTERNS", "Fabrication",
           "fabricate", "export_step", "export_step_flat", "to_build123d", "to_cadquery", "export_dxf_flat",
           "export_dxf_3d", "export_gltf"]
