"""Stage 1: the design surface, its curvature check and fairing, the domain and the cutting surface."""

from gscad.surfaces.boundary import BoundaryCurve, FaceBoundary
from gscad.surfaces.builders import from_boundary, from_points, from_poles, from_wireframe
from gscad.surfaces.curvature import CurvatureReport, curvature_report
from gscad.surfaces.cutting import CuttingSurface, Plane, SurfaceCut, cutting_from_dict
from gscad.surfaces.domain import Cut, cut, extend
from gscad.surfaces.fairing import FairingReport, fair
from gscad.surfaces.io import list_faces, read_surface, write_surface
from gscad.surfaces.shell import ShellFit, from_shell
from gscad.surfaces.surface import Curvatures, Surface

__all__ = [
    "Surface", "Curvatures",
    "from_points", "from_poles", "from_wireframe", "from_boundary", "from_shell", "ShellFit",
    "read_surface", "write_surface", "list_faces",
    "curvature_report", "CurvatureReport", "fair", "FairingReport",
    "extend", "cut", "Cut", "FaceBoundary", "BoundaryCurve", "Plane", "SurfaceCut", "CuttingSurface", "cutting_from_dict",
]
