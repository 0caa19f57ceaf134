"""Tests of gscad.fabrication.step: STEP files re-read by OpenCascade, build123d and cadquery trees."""

from __future__ import annotations

import math

import build123d as bd
import pytest

from fabrication_helpers import make_cylinder_grid
from gscad.errors import MissingExtraError
from gscad.fabrication import bracing, cutting_list, flat_grid, layered
from gscad.fabrication.step import export_step, export_step_flat, named_shapes, to_build123d, to_cadquery
from gscad.materials import Tube

TUBE = Tube(0.0417, 0.0035)


@pytest.fixture(scope="module")
def small():
    tg = make_cylinder_grid(ni_half=8, nj=3)
    lg = layered(tg, 0.068)
    return tg, lg, bracing(tg, "a", layer_offset=0.068), cutting_list(tg, layer_offset=0.068, measured=lg)


def _leaves(path):
    shape = bd.import_step(str(path))  # OCC's STEPCAFControl_Reader, labels from the PRODUCT names
    return {label: s for label, s in named_shapes(shape)}


def test_step_round_trip_solids_and_lengths(small, tmp_path):
    tg, lg, br, cl = small
    path = export_step(lg, tmp_path / "grid.step", bracing=br, section=TUBE)
    leaves = _leaves(path)
    solids = {k: v for k, v in leaves.items() if isinstance(v, bd.Solid)}
    expected = len(cl.bars) + len(br.members) + len(tg.supports)
    assert len(solids) == expected
    area_mm2 = TUBE.A * 1e6  # the reader converts to mm
    for b in cl.bars:
        # a tube swept along its axis has volume A * L (Pappus); OCC approximates the swept surfaces: 1e-6
        # relative on plane curves, ~1e-6 on the helical bracing (twisted axes): 1e-5 = 0.1 mm in 10 m
        assert solids[b.name].volume / area_mm2 / 1000 == pytest.approx(b.length, rel=1e-6)
    for m in br.members:
        assert solids[m.name].volume / area_mm2 / 1000 == pytest.approx(m.length, rel=1e-5)
    # support markers: spheres of radius D
    r = TUBE.diameter * 1000
    assert solids["support_000"].volume == pytest.approx(4 / 3 * math.pi * r**3, rel=1e-6)


def test_step_tubes_are_closed_valid_solids(small, tmp_path):
    # OpenCascade's own checks on the solids read back: BRepCheck_Analyzer valid, one closed shell
    # without free edges (end caps present), and the volume by GProp against the annulus times the
    # cutting-list length (the reader gives mm)
    from OCP.BRep import BRep_Tool
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.ShapeAnalysis import ShapeAnalysis_FreeBounds
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer

    tg, lg, br, cl = small
    solids = {k: v for k, v in _leaves(export_step(lg, tmp_path / "grid.step", section=TUBE)).items()
              if isinstance(v, bd.Solid)}
    ro, ri = TUBE.diameter / 2 * 1000, (TUBE.diameter / 2 - TUBE.thickness) * 1000
    for b in cl.bars:
        shape = solids[b.name].wrapped
        assert BRepCheck_Analyzer(shape).IsValid(), b.name
        shells = TopExp_Explorer(shape, TopAbs_SHELL)
        count = 0
        while shells.More():
            assert BRep_Tool.IsClosed_s(shells.Current()), b.name
            count += 1
            shells.Next()
        assert count == 1
        free = ShapeAnalysis_FreeBounds(shape)
        assert free.GetOpenWires().IsNull() and free.GetClosedWires().IsNull(), b.name
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(shape, props)
        assert props.Mass() == pytest.approx(math.pi * (ro**2 - ri**2) * b.length * 1000, rel=1e-6), b.name


def test_step_centre_lines_have_the_cutting_list_lengths(small, tmp_path):
    tg, lg, br, cl = small
    leaves = _leaves(export_step(lg, tmp_path / "axes.step", bracing=br, solids=False))
    for b in cl.bars:
        # the B-spline through the axis samples against the Richardson-extrapolated on-surface length
        assert sum(e.length for e in leaves[b.name].edges()) / 1000 == pytest.approx(b.length, rel=1e-7)
    assert not [s for s in leaves.values() if isinstance(s, bd.Solid)]


def test_flat_step_has_straight_tubes_of_the_flat_lengths(small, tmp_path):
    tg, lg, br, cl = small
    fg = flat_grid(tg)
    solids = {k: v for k, v in _leaves(export_step_flat(fg, tmp_path / "flat.step", layer_offset=0.068)).items()
              if k.startswith("bar_")}
    assert len(solids) == len(fg.bars)
    for b in fg.bars:
        s = solids[b.name]
        assert s.volume / (TUBE.A * 1e6) / 1000 == pytest.approx(b.length, rel=1e-6)
        # layer k at z = (k - 1/2) e: the tube's centre height, mm
        assert s.center().Z == pytest.approx((b.layer - 0.5) * 68.0, abs=1e-6)


def test_build123d_tree_labels_and_colours(small):
    tg, lg, br, cl = small
    tree = to_build123d(lg, bracing=br, solids=False)
    assert [c.label for c in tree.children] == ["family_0", "family_1", "bracing", "supports"]
    labels = [label for label, _ in named_shapes(tree)]
    assert sorted(labels) == sorted([b.name for b in cl.bars] + [m.name for m in br.members]
                                    + [f"support_{k:03d}" for k in range(len(tg.supports))])
    c0 = tree.children[0].children[0].color
    c1 = tree.children[1].children[0].color
    assert tuple(c0) != tuple(c1)


def test_to_cadquery(small):
    tg, lg, br, cl = small
    try:
        import cadquery  # noqa: F401
    except ImportError:
        with pytest.raises(MissingExtraError, match="cadquery"):
            to_cadquery(lg)
        return
    assy = to_cadquery(lg, bracing=br, solids=False)
    names = {a.name for a in assy.children}
    assert names == {"family_0", "family_1", "bracing", "supports"}
    fam0 = next(a for a in assy.children if a.name == "family_0")
    assert sorted(a.name for a in fam0.children) == sorted(b.name for b in cl.bars if b.family == 0)
