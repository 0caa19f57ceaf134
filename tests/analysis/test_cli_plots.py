"""The analyse command end to end on a small compass grid, and the figures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from analysis_helpers import write_bump_grid

from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import relax
from gscad.materials import Material, Tube


@pytest.fixture(scope="module")
def trimmed_json(tmp_path_factory):
    return write_bump_grid(tmp_path_factory.mktemp("grid"))


def test_analyse_command(trimmed_json, tmp_path):
    from gscad.analysis import gsa
    from gscad.cli import main

    path, trimmed = trimmed_json
    out = tmp_path / "out"
    code = main(["analyse", str(path), "--out", str(out), "--snow", "sk=0.45", "--wind", "vb=26,terrain=III",
                 "--gwa", str(tmp_path / "m.gwa"), "--bracing", "quad-alternate", "--no-buckling",
                 "--layer-offset", "0"])
    assert code == 0
    erected = json.loads((out / "erected.json").read_text())
    assert erected["converged"]
    # equilibrium of the erected grid: the vertical reactions carry the self-weight of the bars
    model = StructuralModel.load(out / "model.json")
    tube, mat = Tube.parse("41.7x3.5"), Material.gfrp()
    bars = np.array([model.kinds[k] == "bar" for k in model.element_member])
    weight = tube.A * mat.density * 9.80665 * model.rest_lengths[bars].sum()
    assert np.array(erected["reactions"])[:, 2].sum() == pytest.approx(weight, rel=1e-6)
    checks = json.loads((out / "checks.json").read_text())
    assert checks["stiffness_ratio"] > 1.0  # bracing stiffens
    g = gsa.read(tmp_path / "m.gwa")
    assert len(g.nodes) == model.n_nodes and len(g.elements) == model.n_elements
    assert (out / "stress.png").stat().st_size > 10_000


def test_bad_cli_input_exit_code(trimmed_json, tmp_path):
    from gscad.cli import main

    path, _ = trimmed_json
    assert main(["analyse", str(path), "--out", str(tmp_path), "--snow", "0.45"]) == 2
    assert main(["analyse", str(tmp_path / "missing.json"), "--out", str(tmp_path)]) == 2


def test_stress_figure_colours_follow_stress():
    from gscad.analysis.plots import stress_figure

    n = 20
    t = np.linspace(0, 2 * math.pi, n + 1)
    pts = np.c_[np.cos(t), np.sin(t), 0 * t]
    pts[-1] = pts[0]
    model = StructuralModel.from_members([pts], Tube(0.01, 0.001), Material.gfrp(), supports=None)
    r = relax(model, newton=False)
    fig = stress_figure(r)
    ax2 = fig.axes[1]
    coll = ax2.collections[0]
    np.testing.assert_allclose(coll.get_array(), r.stress * 1e-6)
