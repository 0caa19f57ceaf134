"""The design file: strict validation with errors that say what to change."""

import pytest

from gscad.config import DesignConfig
from gscad.errors import InputError


def test_defaults_and_partial_file(tmp_path):
    path = tmp_path / "design.toml"
    path.write_text('[mesh]\npitch = 0.5\n[loads.snow]\nsk = 0.6\n[surface]\nsource = "shape.step"\n')
    cfg = DesignConfig.from_toml(path)
    assert cfg.mesh.pitch == 0.5 and cfg.mesh.shear_limit_deg == 70.0
    assert cfg.loads.snow.sk == 0.6 and cfg.loads.wind.vb == 26.0
    assert cfg.resolve(cfg.surface.source) == tmp_path / "shape.step"
    assert DesignConfig.from_dict(cfg.to_dict()).to_dict() == cfg.to_dict()


@pytest.mark.parametrize("data, words", [
    ({"mesh": {"pich": 1.0}}, "unknown key 'pich' in \\[mesh\\]; allowed: pitch"),
    ({"meshing": {}}, "unknown key 'meshing' in the design file"),
    ({"mesh": {"pitch": "1 m"}}, "mesh.pitch must be a number"),
    ({"mesh": {"pitch": 0}}, "mesh.pitch = 0 must be > 0"),
    ({"mesh": {"pitch": True}}, "mesh.pitch must be a number"),
    ({"search": {"trials": 2.5}}, "search.trials must be a whole number"),
    ({"guides": {"origin": [0.5, 2.0]}}, "guides.origin"),
    ({"guides": {"mode": "magic"}}, "guides.mode = 'magic' must be one of search, given"),
    ({"loads": {"wind": {"terrain": "V"}}}, "terrain"),
    ({"fabrication": {"layer_offset": -0.1}}, "layer_offset"),
    ({"fabrication": {"bracing": "cross"}}, "fabrication.bracing"),
    ({"domain": {"cut": "y=2"}}, "z=HEIGHT"),
    ({"surface": "demo"}, "\\[surface\\] must be a table"),
])
def test_bad_values_are_refused_with_the_key_named(data, words):
    with pytest.raises(InputError, match=words):
        DesignConfig.from_dict(data)


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        DesignConfig.from_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[mesh\npitch = 1")
    with pytest.raises(InputError, match="not valid TOML"):
        DesignConfig.from_toml(bad)


def test_typed_values_are_parsed_once():
    from gscad.config import BracingPattern, CutSpec
    from gscad.materials import Material, Tube

    cfg = DesignConfig.from_dict({"section": {"tube": "41.7x5", "bracing": "30x3"}, "domain": {"cut": "z=0.3"},
                                  "fabrication": {"bracing": "both"}, "material": {"name": "timber"}})
    assert cfg.section.tube == Tube(0.0417, 0.005) and cfg.section.bracing == Tube(0.030, 0.003)
    assert cfg.domain.cut == CutSpec("plane", (0.0, 0.0, 0.3), (0.0, 0.0, 1.0))
    assert cfg.fabrication.bracing is BracingPattern.BOTH and cfg.fabrication.bracing == "both"
    assert cfg.material.material == Material.timber()
    # the file's spelling comes back (and reads back to the same values)
    d = cfg.to_dict()
    assert d["section"] == {"tube": "41.7x5", "bracing": "30x3"} and d["domain"]["cut"] == "z=0.3"
    assert d["fabrication"]["bracing"] == "both" and d["material"]["name"] == "timber"
    assert DesignConfig.from_dict(d) == cfg
    # set in Python: parsed when set, refused with the key named
    cfg.section.tube = "50x4"
    assert cfg.tube == Tube(0.05, 0.004)
    cfg.section.bracing = ""
    assert cfg.brace_tube is None
    cfg.material.name, cfg.material.E = "custom", 30e9
    assert cfg.material.material.E == 30e9 and cfg.material.material.name == "custom"
    with pytest.raises(InputError, match="section.tube = '50'"):
        cfg.section.tube = "50"
    with pytest.raises(InputError, match="fabrication.bracing = 'cross'"):
        cfg.fabrication.bracing = "cross"
    with pytest.raises(InputError, match="material"):
        cfg.material.E = -1.0


def test_the_cut_defaults_to_the_face_for_a_file_and_z0_for_the_demo():
    from gscad.config import CutSpec
    from gscad.surfaces import Plane

    assert DesignConfig().cutting == CutSpec.plane_z(0.0)
    cfg = DesignConfig.from_dict({"surface": {"source": "shape.step"}})
    assert cfg.domain.cut is None and cfg.cutting == CutSpec("face") and "cut" not in cfg.to_dict()["domain"]
    boundary = object()  # the face's trim, as Surface.read gives it (FaceBoundary)
    assert cfg.cutting.cutting(boundary) is boundary
    with pytest.raises(InputError, match="no trimmed face boundary"):
        cfg.cutting.cutting(None, "shape.step")
    assert CutSpec.parse("z=1.5").cutting() == Plane(z=1.5)
    tilted = CutSpec.parse("plane:0,0,1,0,1,1")
    assert tilted.cutting() == Plane(point=(0, 0, 1), normal=(0, 1, 1)) and str(tilted) == "plane:0,0,1,0,1,1"
    assert DesignConfig.from_dict({"domain": {"cut": "face"}}).cutting == CutSpec("face")


@pytest.mark.parametrize("data, words", [
    ({"fabrication": {"ends": "up"}}, "fabrication.ends"),
    ({"fabrication": {"clearance": -1.0}}, "fabrication.clearance"),
    ({"analysis": {"supports": "fixed"}}, "analysis.supports"),
    ({"analysis": {"subdivide": 0}}, "analysis.subdivide"),
    ({"section": {"tube": 41.7}}, "section.tube"),
    ({"domain": {"cut": "plane:0,0,0"}}, "domain.cut"),
    ({"material": {"name": "steel"}}, "material.name = 'steel'"),
])
def test_new_keys_are_checked_too(data, words):
    with pytest.raises(InputError, match=words):
        DesignConfig.from_dict(data)
