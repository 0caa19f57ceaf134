"""The stages of the chain, as functions over declared results (DESIGN.md, "the flow").

    shape(cfg) -> ShapeResult                      domain(cfg, shaped) -> DomainResult
    mesh(cfg, dom) -> MeshResult                   fabricate(cfg, trimmed) -> FabricationResult
    analyse(cfg, trimmed, built) -> AnalysisResult report(design, out) -> ReportResult
    choose_guides(cfg, dom, searched) -> StructuralChoice   (structural re-ranking of guide trials)

``Design`` runs them from one DesignConfig; every CLI command builds a DesignConfig from its options
(defaults: the config's) and calls the same function.
"""

from gscad.stages.geometry import domain, given_guides, mesh, mesh_guides, shape
from gscad.stages.output import report
from gscad.stages.results import (
    AnalysisResult,
    DomainResult,
    FabricationResult,
    MeshResult,
    ReportResult,
    ShapeResult,
    StructuralChoice,
)
from gscad.stages.structure import (
    analyse,
    check_margin,
    choose_guides,
    fabricate,
    nonlinear_path,
    trimmed_span,
    unbraced_cut_cells,
)

__all__ = [
    "ShapeResult", "DomainResult", "MeshResult", "FabricationResult", "AnalysisResult", "StructuralChoice",
    "ReportResult", "shape", "domain", "mesh", "mesh_guides", "given_guides", "fabricate", "analyse",
    "choose_guides", "report", "check_margin", "nonlinear_path", "unbraced_cut_cells", "trimmed_span",
]
