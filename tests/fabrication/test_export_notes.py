"""Fabrication.export(notes=...) names each file before it is written (the long ones take seconds), so that
a run's progress is never silent for the whole fabrication output."""

from __future__ import annotations

from fabrication_helpers import make_plane_grid
from gscad.fabrication import fabricate
from gscad.materials import Tube


def test_each_long_file_is_named_before_it_is_written(tmp_path):
    fab = fabricate(make_plane_grid(ni=5, nj=4), section=Tube(0.0417, 0.0035))
    told = []

    def note(text):  # the file named must not exist yet when it is named
        name = text.split(" ")[0].rstrip(",")
        told.append((name, text, (tmp_path / name).exists()))

    files = fab.export(tmp_path, notes=note)
    names = [name for name, _, _ in told]
    long_ones = ["flat_grid.dxf", "flat_grid.pdf", "gridshell_3d.dxf", "flat_grid.png", "gridshell.step",
                 "gridshell_axes.step", "flat_grid.step", "gridshell.glb"]
    assert [n for n in dict.fromkeys(names)] == long_ones
    assert all(name in files and files[name].is_file() for name in names)
    assert not any(existed for _, _, existed in told)
    # the gridshell's STEP: its document, then OpenCascade's transfer, then the file, in that order
    step = [text for name, text, _ in told if name == "gridshell.step"]
    assert step == ["gridshell.step (tube solids)", "gridshell.step, STEP transfer", "gridshell.step, STEP file"]
