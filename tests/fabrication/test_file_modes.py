"""Every output of ``gscad fabricate`` has the same mode: the one ``open()`` gives under the umask
(0o666 & ~umask), whichever writer made it (CSV/JSON, ezdxf, matplotlib, OCC's STEP and glTF writers).
A writer that kept ``mkstemp``'s 0600 or set a fixed mode would differ (issue 16)."""

from __future__ import annotations

import os

import pytest

from gscad.cli import main


@pytest.fixture
def umask_002():
    old = os.umask(0o002)  # not the usual 022: a hard-coded 0644 would show
    try:
        yield 0o664
    finally:
        os.umask(old)


def test_every_fabricate_output_has_the_umask_mode(cylinder_grid, tmp_path, umask_002):
    grid = cylinder_grid.save_json(tmp_path / "grid.json")
    out = tmp_path / "fab"
    assert main(["fabricate", str(grid), "--out", str(out), "--stock", "6", "--bracing", "quad-alternate"]) == 0
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert {"gridshell.step", "flat_grid.dxf", "flat_grid.png", "gridshell.glb", "cutting_list.csv"} <= set(modes)
    assert {name: oct(m) for name, m in modes.items() if m != umask_002} == {}
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temporary file left
