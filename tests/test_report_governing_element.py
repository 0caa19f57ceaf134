"""The report's governing-element table (gscad.pipeline_outputs.governing_element_rows)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from gscad.analysis.checks import Checks, CombinationResult
from gscad.materials import Material
from gscad.report import Report

MAT = Material.gfrp()


def _design(forces):
    nodes = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, -5.0, 1.5]])
    erected = SimpleNamespace(elements=np.array([[0, 1], [1, 2]]), nodes=nodes, element_member=np.array([3, 4]))
    combos = [CombinationResult("ULS S", "ULS", 0.01, 90e6, 0.5, None, 0, section_forces=None),
              CombinationResult("ULS W 90", "ULS", 0.02, 120e6, 0.7, None, 1, section_forces=forces),
              CombinationResult("SLS W 90", "SLS", 0.02, 150e6, 0.8)]
    return Checks(100e6, MAT.allowable("long"), MAT.allowable("short"), 0.1, 3.0, combos), erected


def test_the_governing_element_rows_give_every_component_at_both_ends_with_units():
    from gscad.pipeline_outputs import governing_element_rows

    forces = [[1234.25, -20.0, 35.0, 4.2, -612.0, 88.0], [1234.25, -20.0, 35.0, 4.2, -577.04, 108.0]]
    checks, erected = _design(forces)
    rows = {r.label: r.value for r in governing_element_rows(checks, erected)}
    # the ULS combination of the largest utilisation (0.7, not the SLS one), its element 1: nodes 1 -> 2
    assert rows["element"].startswith("1 (member 4), node 1 (1.00, 0.00, 0.00) m to node 2 (2.00, -5.00, 1.50) m")
    assert "ULS W 90, 120 MPa" in rows["element"]
    assert rows["N, axial force (tension +), start / end"] == "1234.2 / 1234.2 N"  # to 0.1 N (1234.25 is exact in binary: to even)
    assert rows["V2, shear force along y, start / end"] == "-20.0 / -20.0 N"
    assert rows["V3, shear force along z (the n axis), start / end"] == "35.0 / 35.0 N"
    assert rows["T, torsion about x, start / end"] == "4.2 / 4.2 N·m"
    assert rows["M2, bending about y (in the plane of x and n), start / end"] == "-612.0 / -577.0 N·m"
    assert rows["M3, bending about z (in the surface), start / end"] == "88.0 / 108.0 N·m"
    assert "n axis" in rows["section frame"]
    # the Markdown report carries the rows
    md = Report("r", [("Governing element", governing_element_rows(checks, erected))]).to_markdown()
    assert "| M2, bending about y (in the plane of x and n), start / end | -612.0 / -577.0 N·m |  |" in md


def test_an_erection_without_section_forces_says_so():
    from gscad.pipeline_outputs import governing_element_rows

    checks, erected = _design(None)
    rows = {r.label: r.value for r in governing_element_rows(checks, erected)}
    assert set(rows) == {"element", "section forces"}
    assert "moments added by size" in rows["section forces"]
