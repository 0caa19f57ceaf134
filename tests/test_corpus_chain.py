"""The freeform faces of the corpus of real CAD files (../shared/corpus/cad/, written by Rhino, Alias,
openNURBS) through the whole chain: read with their trim → domain → compass net cut on the face's own
outline → fabrication → erection and checks, with the same stage functions as ``gscad run``.

Every node and every cut point of the trimmed net is inside the face by OpenCascade's own face classifier
(tolerance 1e-7 m), every support lies on the face's outline. The faces are small in the units their
files declare (the terrain is 69 mm across), so each is read with the scale a gridshell would have.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from OCP.BRepClass import BRepClass_FaceClassifier
from OCP.gp import gp_Pnt2d
from OCP.TopAbs import TopAbs_OUT

import gscad
from gscad import stages
from gscad.config import DesignConfig

CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus" / "cad"

# file: (face, units, pitch m); units give each face a gridshell's size
CASES = {
    "OCC22459-TEST2.stp": (0, 0.1, 1.0),  # a Rhino export of 8 faces, declared cm (1.7 m): 0.1 m per unit, 17 m
    "OCC26308-Face.stp": (0, "m", 0.8),  # declared mm, 88 mm long: read as m
    "v3_Terrain.3dm": (0, "m", 2.5),  # openNURBS terrain, trimmed, declared mm, 69 mm across
    "v7_my_trimmed_surface.3dm": (0, 10.0, 0.8),  # a trimmed plane, 1 mm across: 10 m per unit
}


def _outside(face, uv: np.ndarray) -> int:
    cls = BRepClass_FaceClassifier()
    n = 0
    for u, v in uv:
        cls.Perform(face, gp_Pnt2d(float(u), float(v)), 1e-7)
        n += cls.State() == TopAbs_OUT
    return n


@pytest.mark.parametrize("name", sorted(CASES))
def test_corpus_face_through_the_chain(name):
    path = CORPUS / name
    if not path.exists():
        pytest.skip(f"corpus file {path} not found (../shared/corpus beside the repository)")
    if path.suffix == ".3dm":
        pytest.importorskip("rhino3dm")
    face, units, pitch = CASES[name]
    srf = gscad.Surface.read(path, face=face, units=units)
    assert srf.boundary is not None
    cfg = DesignConfig.from_dict({"surface": {"source": str(path)}, "mesh": {"pitch": pitch},
                                  "guides": {"mode": "given"}, "analysis": {"nonlinear_factors": []}})
    assert cfg.cutting.kind == "face"  # a file's design is cut by its own outline unless told otherwise
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the erection may warn about pruned free ends
        shaped = stages.shape(cfg, srf)
        dom = stages.domain(cfg, shaped)
        meshed = stages.mesh(cfg, dom)
        trimmed = meshed.trimmed
        assert trimmed.valid.sum() >= 10 and len(trimmed.supports) >= 3
        kept = dom.cut.face.wrapped
        assert _outside(kept, trimmed.grid.uv[trimmed.valid]) == 0
        assert _outside(kept, trimmed.support_uv) == 0
        assert np.abs(dom.cut.cutting.signed_distance(trimmed.supports)).max() < 1e-9 * max(srf.size, 1.0)
        built = stages.fabricate(cfg, trimmed)
        assert built.fabrication.cutting.totals()["bars"] == len(trimmed.bars)
        analysed = stages.analyse(cfg, trimmed, built, design_surface=shaped.target)
    assert analysed.erected is not None and np.all(np.isfinite(analysed.erected.nodes))
    if analysed.checks is not None:
        assert {item.name for item in analysed.checks.items} >= {"deviation", "stability"}
