"""The stages of gscad.stages on their own: a CAD face is cut by its own trim by default, the design
file's plane replaces it, and the declared results chain (each stage takes the previous one's)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
from OCP.BRepGProp import BRepGProp
from OCP.BRepLib import BRepLib
from OCP.Geom2d import Geom2d_Ellipse
from OCP.gp import gp_Ax2d, gp_Dir2d, gp_Pnt2d
from OCP.GProp import GProp_GProps

from gscad import stages
from gscad.config import CutSpec, DesignConfig
from gscad.errors import InputError
from gscad.surfaces import Plane, Surface


@pytest.fixture(scope="module")
def trimmed_face():
    """A dome z = 6 - 0.04 (x² + 1.3 y²) over 20 x 20 m with an elliptic trim in its (u, v), as CAD
    programs make them, and the trimmed face's area from OpenCascade (BRepGProp)."""
    x = np.linspace(-10.0, 10.0, 7)
    X, Y = np.meshgrid(x, x, indexing="ij")
    srf = Surface.from_points(np.stack([X, Y, 6.0 - 0.04 * (X ** 2 + 1.3 * Y ** 2)], -1))
    u0, u1, v0, v1 = srf.bounds
    occ = srf.occ
    ell = Geom2d_Ellipse(gp_Ax2d(gp_Pnt2d(0.5 * (u0 + u1), 0.5 * (v0 + v1)), gp_Dir2d(1.0, 0.0)),
                         0.4 * (u1 - u0), 0.3 * (v1 - v0))
    face = BRepBuilderAPI_MakeFace(occ, BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(ell, occ).Edge()).Wire(),
                                   True).Face()
    BRepLib.BuildCurves3d_s(face)
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face, props, 1e-9)
    return Surface.from_face(face, unit="m"), abs(props.Mass())


def _config(**tables) -> DesignConfig:
    data = {"surface": {"source": "face.step"}, "domain": {"extend": 1.0}, "mesh": {"pitch": 1.5},
            "guides": {"mode": "given"}}
    for k, v in tables.items():
        data.setdefault(k, {}).update(v)
    return DesignConfig.from_dict(data)


def test_a_face_is_cut_by_its_own_trim_by_default(trimmed_face):
    surface, area = trimmed_face
    assert surface.boundary is not None
    cfg = _config()
    shaped = stages.shape(cfg, surface)
    assert shaped.boundary is surface.boundary and shaped.target is surface and shaped.fairing is None
    dom = stages.domain(cfg, shaped)
    assert dom.spec == CutSpec("face")
    # the kept part is the trimmed face: its area is OpenCascade's (to the cut's quadrature)
    assert dom.cut.area == pytest.approx(area, rel=1e-4)
    meshed = stages.mesh(cfg, dom)
    sup = np.asarray(meshed.trimmed.supports)
    assert len(sup) > 10
    # every support is on the trim: signed distance 0 (the bars are cut exactly on it)
    assert np.abs(shaped.boundary.signed_distance(sup)).max() < 1e-6


def test_the_design_files_plane_replaces_the_trim(trimmed_face):
    surface, _ = trimmed_face
    cfg = _config(domain={"cut": "z=4"})
    dom = stages.domain(cfg, stages.shape(cfg, surface))
    assert dom.cutting == Plane(z=4.0)
    meshed = stages.mesh(cfg, dom)
    assert np.abs(np.asarray(meshed.trimmed.supports)[:, 2] - 4.0).max() < 1e-6
    # a face without a trim has no boundary to cut by: the error says what to give
    bare = Surface.from_points(surface.poles)
    with pytest.raises(InputError, match="domain.cut = 'z=HEIGHT'"):
        stages.domain(_config(), stages.shape(_config(), bare))


def test_the_stages_chain_and_the_span_is_between_supports(trimmed_face):
    surface, _ = trimmed_face
    cfg = _config(domain={"cut": "z=4"}, fabrication={"bracing": "quad-x"}, analysis={"nonlinear_factors": []},
                  loads={"connector_mass": 2.0})
    meshed = stages.mesh(cfg, stages.domain(cfg, stages.shape(cfg, surface)))
    built = stages.fabricate(cfg, meshed.trimmed)
    assert built.fabrication.bracing is built.bracing and built.bracing.pattern == "quad-x"
    assert built.connector_mass == 2.0 and built.layer_offset == cfg.fabrication.layer_offset
    result = stages.analyse(cfg, meshed.trimmed, built)
    # the plane z = 4 cuts the dome z = 6 - 0.04 (x² + 1.3 y²) on the ellipse x² + 1.3 y² = 50: the two
    # farthest supports are about 2 sqrt(50) = 14.1 m apart in plan (on the long axis; the bars reach it
    # only at their cut points, so a little less)
    assert result.span == pytest.approx(2 * math.sqrt(50.0), rel=0.03)
    assert result.deflection_limit == pytest.approx(result.span / 200.0, rel=1e-12)
    assert result.checks is not None and result.checks.deflection_limit == result.deflection_limit
    braces = [k for k in result.model.kinds if k == "brace"]
    assert len(braces) == len(built.bracing.members) and result.braces_not_analysed == []


def test_the_structural_choice_keeps_the_largest_margin(trimmed_face):
    # the search's best feasible trials are built and checked in full; the one whose worst check has the
    # largest margin is kept, with its own net, fabrication and analysis (the nonlinear path only for it)
    surface, _ = trimmed_face
    cfg = _config(domain={"cut": "z=4"}, guides={"mode": "search"}, mesh={"pitch": 2.0},
                  search={"trials": 6, "workers": 1, "structural": 2}, analysis={"nonlinear_factors": [0.5]})
    dom = stages.domain(cfg, stages.shape(cfg, surface))
    searched = stages.mesh(cfg, dom)
    choice = stages.choose_guides(cfg, dom, searched)
    checked = [t for t in choice.table if t.get("margin") is not None]
    assert 1 <= len(choice.table) <= 2 and checked[0] is choice.table[0]
    assert choice.table[0]["margin"] == max(t["margin"] for t in checked)
    assert stages.check_margin(choice.analysis) == choice.table[0]["margin"]
    assert choice.mesh.search is searched.search and choice.fabrication.fabrication.trimmed is choice.mesh.trimmed
    assert len(choice.analysis.nonlinear) == (1 if choice.analysis.checks.buckling_factor is not None else 0)


def test_the_rejected_candidates_could_not_have_been_kept(trimmed_face, monkeypatch):
    # choose_guides rejects a candidate when the bound of its margin known after the erection (erection
    # stress, deviation: erection_margin) does not beat the best so far. Every bound must be >= the
    # candidate's full margin; and with the tightest bound (the full margin itself, so that the later,
    # worse candidates are rejected) the kept candidate is the one checking every candidate in full keeps
    from types import SimpleNamespace

    from gscad.compass._search_trials import exact_guides
    from gscad.stages import structure
    from gscad.stages.geometry import mesh_guides

    surface, _ = trimmed_face
    cfg = _config(domain={"cut": "z=4"}, guides={"mode": "search"}, mesh={"pitch": 2.0},
                  search={"trials": 12, "workers": 1, "structural": 4}, analysis={"nonlinear_factors": []})
    dom = stages.domain(cfg, stages.shape(cfg, surface))
    searched = stages.mesh(cfg, dom)
    feasible = sorted((r for r in searched.search.rows() if r["feasible"]), key=lambda r: (r["score"], r["trial"]))
    full = []
    for r in feasible[:cfg.search.structural]:
        meshed = mesh_guides(cfg, dom, exact_guides(dom.domain, r["u"], r["v"], r["angle"], r["crossing"],
                                                    r["kind"]))
        analysed = stages.analyse(cfg, meshed.trimmed, stages.fabricate(cfg, meshed.trimmed), nonlinear=False)
        margin = stages.check_margin(analysed)
        assert structure.erection_margin(cfg, analysed) >= margin - 1e-12
        full.append((int(r["trial"]), margin))
    kept = max(enumerate(full), key=lambda km: (round(km[1][1] / structure.MARGIN_RESOLUTION), -km[0]))[1]

    def tight(cfg, result, design_surface=None):
        checks = structure._checks(cfg, result.model, result.erected, result.loads, result.span, design_surface)
        return stages.check_margin(SimpleNamespace(erected=result.erected, checks=checks))

    monkeypatch.setattr(structure, "erection_margin", tight)
    choice = stages.choose_guides(cfg, dom, searched)
    assert choice.table[0]["trial"] == kept[0] and choice.table[0]["margin"] == pytest.approx(kept[1], rel=1e-9)
    rejected = [t for t in choice.table if "rejected" in t]
    assert rejected  # the later, worse candidates
    margins = dict(full)
    for t in rejected:
        assert t["margin"] is None and t["margin_at_most"] == pytest.approx(margins[t["trial"]], rel=1e-9)
        assert round(t["margin_at_most"] / structure.MARGIN_RESOLUTION) <= round(kept[1] / structure.MARGIN_RESOLUTION)
