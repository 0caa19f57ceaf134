"""Structural analysis of the gridshell: model, erection by dynamic relaxation, loads, checks, GSA.

    model = StructuralModel.from_grid(trimmed, tube, gfrp, bracing=None)
    erected = relax(model, self_weight=True)           # ErectedShape: nodes, stress, deviation, ...
    loads = eurocode_loads(model, sk=450, vb=26, nodes=erected.nodes)
    report = check(model, erected, loads, design_surface=srf)   # stress, deflection, buckling, deviation,
                                                        # stability; report.items: CheckItem per check
    gsa.write(model, "model.gwa", erected=erected, loads=loads)
    matched = match_shape(model, srf, erected=erected)   # anchors moved (within 0.3 m) towards srf
"""

from __future__ import annotations

from gscad.analysis import gsa
from gscad.analysis.checks import (
    CheckItem, Checks, CombinationResult, check, design_deviation, nonlinear_response, stiffness_ratio, support_span,
)
from gscad.analysis.frame import BucklingResult, Frame, FrameResult, build_frame, buckling, line_pressure, linear
from gscad.analysis.loads import (
    Combination, LoadCase, LoadSet, combinations, eurocode_loads, mu1, peak_velocity_pressure, self_weight_case,
    snow_cases, tributary, wind_cases,
)
from gscad.analysis.imperfection import LimitPoint, imperfect_limit, imperfection_amplitude, limit_point
from gscad.analysis.match import MatchResult, ShapeMatch, match_shape
from gscad.analysis.model import FreePart, StructuralModel, Support, restraint_code
from gscad.analysis.relax import ErectedShape, relax, self_weight_forces
from gscad.analysis.stability import Stability, tangent_stability

__all__ = [
    "StructuralModel", "Support", "FreePart", "restraint_code",
    "ErectedShape", "relax", "self_weight_forces", "Stability", "tangent_stability",
    "Frame", "FrameResult", "BucklingResult", "build_frame", "linear", "buckling", "line_pressure",
    "LoadCase", "Combination", "LoadSet", "eurocode_loads", "self_weight_case", "snow_cases", "wind_cases",
    "combinations", "mu1", "peak_velocity_pressure", "tributary",
    "CheckItem", "Checks", "CombinationResult", "check", "design_deviation", "support_span", "stiffness_ratio",
    "nonlinear_response",
    "match_shape", "MatchResult", "ShapeMatch",
    "LimitPoint", "limit_point", "imperfect_limit", "imperfection_amplitude",
    "gsa",
]
