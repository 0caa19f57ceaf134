"""Tests of ``gscad fabricate`` and gscad.fabrication.model.fabricate."""

from __future__ import annotations

import csv
import json

import pytest

from gscad.cli import main
from gscad.fabrication.model import OUTPUTS, fabricate


def test_cli_writes_the_files(cylinder_grid, tmp_path):
    grid = cylinder_grid.save_json(tmp_path / "grid.json")
    out = tmp_path / "out"
    code = main(["fabricate", str(grid), "--out", str(out), "--stock", "6", "--layer-offset", "0.068",
                 "--bracing", "quad-alternate", "--no-step", "--no-gltf"])
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert names == set(OUTPUTS) - {"flat_grid.step", "gridshell.step", "gridshell_axes.step", "gridshell.glb"}
    rows = list(csv.DictReader((out / "cutting_list.csv").open()))
    assert len(rows) == len(cylinder_grid.bars)
    summary = json.loads((out / "summary.json").read_text())
    # same numbers as the library call with the design file's defaults (gscad.config.DesignConfig: outline
    # bracing on, snap 0.2 x pitch, 1.16 kg connectors), which the options left out take
    fab = fabricate(cylinder_grid, stock=6, layer_offset=0.068, bracing="quad-alternate", outline_bracing=True,
                    snap=0.2 * cylinder_grid.pitch, connector_mass=1.16)
    assert summary["grid"]["total_length"] == pytest.approx(fab.cutting.totals()["total_length"], rel=1e-12)
    assert summary["grid"]["mass"] == pytest.approx(fab.cutting.totals()["mass"], rel=1e-12)
    assert summary["bracing"]["bars"] == len(fab.bracing.members)
    assert summary["bracing_outline_members"] == sum(m.direction == "o" for m in fab.bracing.members) > 0
    # --no-outline-bracing: the diagonals of the full cells only
    assert main(["fabricate", str(grid), "--out", str(tmp_path / "plain"), "--stock", "6", "--bracing",
                 "quad-alternate", "--no-outline-bracing", "--no-step", "--no-gltf"]) == 0
    plain = json.loads((tmp_path / "plain" / "summary.json").read_text())
    bare = fabricate(cylinder_grid, stock=6, layer_offset=0.068, bracing="quad-alternate")
    assert plain["bracing"]["bars"] == len(bare.bracing.members) == len(fab.bracing.members) - \
        summary["bracing_outline_members"]
    assert sum(float(r["length_m"]) for r in rows) == pytest.approx(summary["grid"]["total_length"], abs=1e-3)


def test_cli_bad_input_exits_2(cylinder_grid, tmp_path, capsys):
    grid = cylinder_grid.save_json(tmp_path / "grid.json")
    assert main(["fabricate", str(grid), "--out", str(tmp_path / "o"), "--layer-offset", "-0.1"]) == 2
    assert "offset" in capsys.readouterr().err
    assert main(["fabricate", str(grid), "--out", str(tmp_path / "o"), "--stock", "0.5"]) == 2
    assert main(["fabricate", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")]) == 2
