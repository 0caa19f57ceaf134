"""Ctrl-C during the guide search (``gscad search``, ``gscad run``): exit code 130, a message saying how
many trials ran and where the best so far is written (issue 16; it used to say "the search found no
feasible guides: interrupted…" and exit 2)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from gscad._files import write_json
from gscad.cli import main
from gscad.surfaces.builders import from_points


@pytest.fixture(scope="module")
def dome_json(tmp_path_factory):
    # the dome of test_search.py: z = 3 - r²/12 over 14 m x 14 m; cut at z = 0.5 it is covered at pitch 1 m
    x = np.linspace(-7.0, 7.0, 15)
    X, Y = np.meshgrid(x, x, indexing="ij")
    path = tmp_path_factory.mktemp("dome") / "dome.json"
    srf = from_points(np.stack([X, Y, 3.0 - (X**2 + Y**2) / 12.0], -1))
    write_json(path, srf.to_dict())
    srf.write(path.with_suffix(".step"))  # a design file's surface.source is a CAD file
    return path


@pytest.fixture
def ctrl_c_in_third_batch(monkeypatch):
    """Ctrl-C inside the trial loop: the in-process evaluation of the third batch of 16 trials raises."""
    import gscad.compass._search_engine as engine

    real, calls = engine._evaluate, []

    def evaluate(problem, batch):
        calls.append(len(batch))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(problem, batch)

    monkeypatch.setattr(engine, "_evaluate", evaluate)
    return calls


def test_ctrl_c_in_gscad_search_exits_130_and_writes_the_best_so_far(dome_json, tmp_path, capsys,
                                                                    ctrl_c_in_third_batch):
    out = tmp_path / "best.json"
    rc = main(["search", str(dome_json), "--cut", "z=0.5", "--extend", "1", "--pitch", "1.0", "--trials", "64",
               "--workers", "1", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 130
    assert len(ctrl_c_in_third_batch) == 3  # two batches of 16 ran, the third was interrupted
    with open(tmp_path / "best_trials.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 32
    feasible = sum(r["feasible"] == "True" for r in rows)
    assert feasible > 0
    assert err[-1] == (f"gscad: interrupted after 32 trials; best so far written to {out} ({feasible} feasible; "
                       f"trial table {tmp_path / 'best_trials.csv'})")
    assert "no feasible guides" not in "\n".join(err)
    from gscad.compass.grid import TrimmedGrid

    assert TrimmedGrid.load_json(out).total_length > 0


def test_ctrl_c_in_gscad_run_exits_130_and_writes_the_best_so_far(dome_json, tmp_path, capsys,
                                                                 ctrl_c_in_third_batch):
    toml = tmp_path / "design.toml"
    toml.write_text(f'[surface]\nsource = "{dome_json.with_suffix(".step")}"\n[domain]\nextend = 1.0\ncut = "z=0.5"\n'
                    '[search]\ntrials = 64\nworkers = 1\n')
    out = tmp_path / "out"
    rc = main(["run", str(toml), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 130
    best, table = out / "mesh" / "search_best.json", out / "mesh" / "search_trials.csv"
    assert err[-1].startswith(f"gscad: interrupted after 32 trials; best so far written to {best} (")
    assert err[-1].endswith(f"trial table {table})")
    assert len(table.read_text().splitlines()) == 1 + 32
    assert best.stat().st_size > 0
    assert not (out / "fabrication").exists()  # nothing after the search ran


def test_ctrl_c_elsewhere_exits_130_with_a_word(monkeypatch, capsys, tmp_path):
    from gscad import stages

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(stages, "fabricate", interrupted)
    grid = tmp_path / "grid.json"
    monkeypatch.setattr("gscad.compass.grid.TrimmedGrid.load_json", lambda path: None)
    grid.write_text("{}")
    assert main(["fabricate", str(grid), "--out", str(tmp_path / "fab")]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "gscad: interrupted"
