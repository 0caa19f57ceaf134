"""Every output of ``gscad analyse`` has the same mode, 0o666 & ~umask: model.gwa, model.json and the
analysis JSON used to be written 0600 by hand-made temporary files, the rest 0644 (issue 16); and a
failed GSA write leaves no temporary file."""

from __future__ import annotations

import errno
import os

import pytest
from analysis_helpers import write_bump_grid

from gscad.errors import ExportError


@pytest.fixture(scope="module")
def trimmed_json(tmp_path_factory):
    return write_bump_grid(tmp_path_factory.mktemp("grid"))[0]


def test_every_analyse_output_has_the_umask_mode(trimmed_json, tmp_path):
    from gscad.cli import main

    old = os.umask(0o002)  # not the usual 022: a hard-coded 0644 would show
    try:
        out = tmp_path / "out"
        assert main(["analyse", str(trimmed_json), "--out", str(out), "--no-buckling", "--bracing", "none"]) == 0
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert {"model.gwa", "model.json", "erected.json", "loads.json", "deviation.png", "summary.txt"} <= set(modes)
    assert {name: oct(m) for name, m in modes.items() if m != 0o664} == {}
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_a_failed_gsa_write_leaves_no_temporary_file(trimmed_json, tmp_path, monkeypatch):
    from gscad.analysis import gsa
    from gscad.analysis.model import StructuralModel
    from gscad.compass.grid import TrimmedGrid
    from gscad.materials import Material, Tube

    model = StructuralModel.from_grid(TrimmedGrid.load_json(trimmed_json), Tube(0.0417, 0.0035), Material.gfrp())
    target = tmp_path / "model.gwa"
    target.write_text("old\n")

    def disk_full(src, dst):  # the last step of any atomic write (the data is flushed on close / rename)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "replace", disk_full)
    with pytest.raises(ExportError, match="model.gwa: No space left on device"):
        gsa.write(model, target)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.gwa"]
