"""The declared results of the stages (gscad.stages): what each stage hands to the next.

Each is a plain dataclass of the objects the stage made; nothing in them is computed on access.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Union

from gscad.config import CutSpec
from gscad.errors import InputError
from gscad.materials import Material, Section

if TYPE_CHECKING:  # pragma: no cover - the annotations only; a stage result never imports a later stage
    from gscad.analysis.checks import Checks
    from gscad.analysis.loads import LoadSet
    from gscad.analysis.model import StructuralModel
    from gscad.analysis.relax import ErectedShape
    from gscad.compass.grid import Grid, TrimmedGrid
    from gscad.compass.guides import GuideCurves
    from gscad.compass.metrics import NetReport
    from gscad.compass.search import SearchResult
    from gscad.fabrication.bracing import Bracing
    from gscad.fabrication.model import Fabrication
    from gscad.surfaces.boundary import FaceBoundary
    from gscad.surfaces.curvature import CurvatureReport
    from gscad.surfaces.cutting import Plane
    from gscad.surfaces.domain import Cut
    from gscad.surfaces.fairing import FairingReport
    from gscad.surfaces.surface import Surface

__all__ = ["ShapeResult", "DomainResult", "MeshResult", "FabricationResult", "AnalysisResult",
           "StructuralChoice", "ReportResult"]


@dataclass
class ShapeResult:
    """Stage ``shape``: the surface as given and as built.

    original: the Surface read (or the demo's). target: the surface built (``original`` or, with
    ``surface.fair``, the faired one). curvature: CurvatureReport of ``original`` (Eq. 2). fairing:
    FairingReport or None. curvature_faired: CurvatureReport of the faired surface or None. boundary:
    the CAD face's trim (its cutting outline) or None when the face has none (the demo).
    """

    original: Surface
    target: Surface
    curvature: CurvatureReport
    fairing: Optional[FairingReport] = None
    curvature_faired: Optional[CurvatureReport] = None
    boundary: Optional[FaceBoundary] = None


@dataclass
class DomainResult:
    """Stage ``domain``: the meshing domain and the kept part.

    domain: the target extended by ``domain.extend`` (a Surface). spec: the cutting spec used
    (``DesignConfig.cutting``). cutting: the Plane or face boundary it made. cut: gscad.surfaces.Cut,
    the kept (largest) part of the domain.
    """

    domain: Surface
    spec: CutSpec
    cutting: Union[Plane, FaceBoundary]
    cut: Cut


@dataclass
class MeshResult:
    """Stage ``mesh``: the guides and the compass net.

    search: SearchResult (guides.mode "search") or None (given guides). guides: GuideCurves. grid: the
    compass Grid on the domain. metrics: the search's measures of it (dict: coverage, max_stress,
    max_utilisation, feasible, ...). trimmed: TrimmedGrid, cut by the domain's cutting. net: NetReport
    of the compass net.
    """

    search: Optional[SearchResult]
    guides: GuideCurves
    grid: Grid
    metrics: dict
    trimmed: TrimmedGrid
    net: NetReport


@dataclass
class FabricationResult:
    """Stage ``fabricate``: what is built, as the analysis needs it.

    fabrication: gscad.fabrication.Fabrication (None when read back from a folder: its files are there).
    bracing: the built Bracing (members, outline members included) or None. connector_mass: kg per
    connector. layer_offset: m between the tube layers' axes (the couplers' eccentricity). section,
    material: of the bars' cutting list. folder: where it was read from (None when made in memory).
    """

    fabrication: Optional[Fabrication]
    bracing: Optional[Bracing]
    connector_mass: float
    layer_offset: float
    section: Section
    material: Material
    folder: Optional[Path] = None

    @classmethod
    def load(cls, folder: str | Path) -> "FabricationResult":
        """Read the folder written by ``gscad fabricate`` (or the ``fabrication/`` folder of ``gscad run``):
        ``cutting_list.json`` (connector mass, layer offset, tube, material) and ``bracing.json`` (the
        members, when the pattern is not "none")."""
        from gscad.fabrication.bracing import Bracing
        from gscad.fabrication.cutting_list import CuttingList

        folder = Path(folder)
        path = folder / "cutting_list.json"
        if not path.is_file():
            raise InputError(f"{folder} is not a fabrication folder (no cutting_list.json): give the folder "
                             "written by 'gscad fabricate' or the fabrication/ folder of 'gscad run'")
        from gscad import _schema

        data, where = _schema.read(path)
        cl = CuttingList.from_dict(data, where=where)
        br_path = folder / "bracing.json"
        bracing = None
        if br_path.is_file():
            data, where = _schema.read(br_path)
            bracing = Bracing.from_dict(data, where=where)
        return cls(None, bracing, float(cl.connector_mass), float(cl.layer_offset), cl.section, cl.material, folder)

    def check_against(self, section: Section, material: Material, snap: float) -> None:
        """Warn when the analysis is given another tube or material than the one built, or snaps the
        support stubs (``snap``, m) otherwise than the outline members were made for."""
        where = "" if self.folder is None else f" in {self.folder}"
        if self.section != section or self.material != material:
            warnings.warn(f"the fabrication{where} was made for {self.section} in {self.material.name}, the "
                          f"analysis uses {section} in {material.name}: give the same tube and material "
                          "(--config or --tube/--material)", stacklevel=3)
        made = (self.bracing.info.get("outline") or {}).get("snap") if self.bracing is not None else None
        if made is not None and abs(float(made) - snap) > 1e-9:
            warnings.warn(f"the outline members of the fabrication{where} were made for support stubs snapped "
                          f"below {made:g} m, the analysis snaps below {snap:g} m: give the same analysis.snap "
                          "(--snap) to both", stacklevel=3)


@dataclass
class AnalysisResult:
    """Stage ``analyse``: the structure that is built, erected and checked.

    model: StructuralModel (the fabrication's bracing as its braces). erected: ErectedShape (dynamic
    relaxation). loads: LoadSet (Eurocodes, on the erected nodes). checks: Checks, None when the
    erection did not converge. nonlinear: rows of nonlinear_path ([] when not asked). unbraced: (2, 3)
    sides of the cut cells left unbraced (unbraced_cut_cells). braces_not_analysed: names of built
    members the model lost. outline_braces: the outline members as (k, 3) polylines. span: the largest
    plan distance between two supports, m. deflection_limit: span / analysis.deflection_limit, m.
    """

    model: StructuralModel
    erected: ErectedShape
    loads: LoadSet
    checks: Optional[Checks]
    nonlinear: list = field(default_factory=list)
    unbraced: list = field(default_factory=list)
    braces_not_analysed: list = field(default_factory=list)
    outline_braces: list = field(default_factory=list)
    span: float = float("nan")
    deflection_limit: float = float("nan")
    match: Optional[Any] = None  #: MatchResult of ``analysis.match_shape`` (anchors moved), None when off
    #: gscad.analysis.imperfection.LimitPoint of the imperfect structure (``analysis.imperfection``), None: not run
    limit_point: Optional[Any] = None


@dataclass
class StructuralChoice:
    """The structural re-ranking of the best guide trials (choose_guides): the kept trial's stage
    results and the table of the candidates (kept one first: trial, objective, margin, passed,
    erection_stress_max_Pa, buckling_factor; or error)."""

    mesh: MeshResult
    fabrication: FabricationResult
    analysis: AnalysisResult
    table: list


@dataclass
class ReportResult:
    """Stage ``report``: every file written, {relative name: path}."""

    files: dict
