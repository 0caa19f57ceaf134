"""Tests of the flat-grid workshop sheet (gscad.fabrication.dxf.flat_dxf + gscad.fabrication.sheet), all by
re-reading the written DXF with ezdxf: audit, extents, label boxes (from ezdxf's font metrics, intersected with
shapely), dimensions, layers, title block; and of its PDF."""

from __future__ import annotations

import math
import re

import ezdxf
import numpy as np
import pytest
from ezdxf import bbox
from ezdxf.tools.text_size import text_size
from shapely.geometry import Polygon

from fabrication_helpers import make_plane_grid
from gscad.config import DesignConfig
from gscad.errors import InputError
from gscad.fabrication import bracing, cutting_list, flat_grid, layered
from gscad.fabrication.dxf import audit_errors, export_dxf_flat, flat_sheet
from gscad.fabrication.sheet import PAPERS, SheetTitle, export_flat_pdf, render_sheet, sheet_title
from gscad.materials import Tube

TUBE = Tube(0.0417, 0.0035)
TITLE = SheetTitle(name="barrel vault", date="2026-03-14")


@pytest.fixture(scope="module")
def sheet(cylinder_grid, tmp_path_factory):
    lg = layered(cylinder_grid, 0.068)
    br = bracing(cylinder_grid, "quad-alternate", layer_offset=0.068)
    cl = cutting_list(cylinder_grid, stock=5.0, layer_offset=0.068, measured=lg, section=TUBE)
    fg = flat_grid(cylinder_grid)
    path = tmp_path_factory.mktemp("sheet") / "flat.dxf"
    export_dxf_flat(fg, path, cutting=cl, bracing=br, bracing_cutting=br.cutting_list(), title=TITLE)
    return fg, cl, br, path, ezdxf.readfile(str(path))


def _box(t) -> Polygon:
    """The TEXT's box from its insert (baseline start), rotation, and ezdxf's measured width, cap height
    and descender (total height - cap height) for its style's font."""
    size = text_size(t)
    a = math.radians(t.dxf.rotation)
    d = np.array([math.cos(a), math.sin(a)])
    n = np.array([-d[1], d[0]])
    p = np.array(t.dxf.insert)[:2]
    lo, hi = -(size.total_height - size.cap_height), size.cap_height
    return Polygon([p + lo * n, p + size.width * d + lo * n, p + size.width * d + hi * n, p + hi * n])


def _overlaps(texts) -> list[tuple[str, str]]:
    boxes = [(t.dxf.text, _box(t)) for t in texts]
    return [(a, b) for k, (a, pa) in enumerate(boxes) for b, pb in boxes[k + 1:] if pa.intersection(pb).area > 0]


def test_sheet_audits_clean_and_its_extents_are_the_frame_around_every_entity(sheet):
    fg, cl, br, path, doc = sheet
    assert audit_errors(path) == []
    lo, hi = np.array(doc.header["$EXTMIN"]), np.array(doc.header["$EXTMAX"])
    assert np.all(np.abs(np.concatenate([lo, hi])) < 1e9)  # not the +-1e20 of "no extents"
    # every entity, on every layer (the bracing too), lies inside; the frame is one of them: the extents are tight
    box = bbox.extents(doc.modelspace(), fast=False)
    np.testing.assert_allclose(np.array(box.extmin)[:2], lo[:2], atol=1e-6)
    np.testing.assert_allclose(np.array(box.extmax)[:2], hi[:2], atol=1e-6)
    # the grid is inside the drawing, 10 mm of paper (at least) away from the frame
    scale = int(re.search(r"scale 1:(\d+) on A1", " ".join(t.dxf.text for t in doc.modelspace().query("TEXT")))[1])
    pts = 1000 * np.concatenate([b.points for b in fg.bars])
    assert np.all(pts.min(axis=0) >= lo[:2] + 10 * scale) and np.all(pts.max(axis=0) <= hi[:2] - 10 * scale)
    # the frame is the A1 sheet at that scale (mm drawing), and the largest standard scale that holds the grid
    np.testing.assert_allclose((hi - lo)[:2] / scale, PAPERS["A1"], rtol=1e-9)
    assert scale == 20  # 16.7 x 6.4 m with dimensions and title: 1:10 would need 1.7 m of paper
    np.testing.assert_allclose(doc.header["$LIMMAX"], hi[:2])
    vport = doc.viewports.get("*Active")[0]
    np.testing.assert_allclose(np.array(vport.dxf.center)[:2], 0.5 * (lo + hi)[:2])
    assert vport.dxf.height >= (hi - lo)[1]


def test_one_label_per_bar_next_to_it_and_no_two_texts_overlap(sheet):
    fg, cl, br, path, doc = sheet
    msp = doc.modelspace()
    labels = msp.query('TEXT[layer=="LABELS"]')
    by_id = {t.dxf.text.split(" ")[0]: t for t in labels}
    assert len(labels) == len(by_id) == len(fg.bars)
    cut = {b.name: b for b in cl.bars}
    for b in fg.bars:
        t = by_id[b.name.removeprefix("bar_")]
        assert t.dxf.text == f"{b.name.removeprefix('bar_')} L={cut[b.name].length:.3f}"  # none thinned here
        # parallel to its bar, and its box within two text heights of the bar's line, inside its ends
        d = b.end - b.start
        assert math.sin(math.radians(t.dxf.rotation) - math.atan2(d[1], d[0])) == pytest.approx(0, abs=1e-12)
        c = np.array(_box(t).centroid.coords[0]) / 1000
        u = d / np.linalg.norm(d)
        v = c - b.start
        along, across = v @ u, abs(u[0] * v[1] - u[1] * v[0])
        assert 0 <= along <= b.length and across <= 2 * t.dxf.height / 1000
    visible = list(labels) + list(msp.query('TEXT[layer=="CONNECTOR_NUMBERS"]'))
    assert _overlaps(visible) == []


def test_labels_do_not_overlap_on_a_rhombic_layout_either(plane_grid):
    # flat angle 60 deg: the family-1 labels are rotated, their boxes are not axis-aligned
    fg = flat_grid(plane_grid, angle=math.radians(60))
    doc, info = flat_sheet(fg, cutting=cutting_list(plane_grid))
    msp = doc.modelspace()
    texts = list(msp.query('TEXT[layer=="LABELS"]')) + list(msp.query('TEXT[layer=="CONNECTOR_NUMBERS"]'))
    assert {round(t.dxf.rotation) for t in msp.query('TEXT[layer=="LABELS"]')} == {0, 60}
    assert len(msp.query('TEXT[layer=="LABELS"]')) == len(fg.bars) == info["labels"]
    assert info["overlaps"] == 0 and _overlaps(texts) == []


def test_crowded_labels_are_thinned_not_overlapped(cylinder_grid):
    # text four times the default height (0.3 m for a 1 m pitch): the labels no longer fit between the
    # connectors; they are moved, shortened (id only) or made smaller, and still none overlaps
    fg = flat_grid(cylinder_grid)
    doc, info = flat_sheet(fg, text_height=0.3)
    msp = doc.modelspace()
    labels = msp.query('TEXT[layer=="LABELS"]')
    assert len(labels) == len(fg.bars)
    thinned = sum("L=" not in t.dxf.text or t.dxf.height < 300 - 1e-9 for t in labels)
    assert thinned == info["thinned"] > 0
    assert info["overlaps"] == 0
    assert _overlaps(list(labels) + list(msp.query('TEXT[layer=="CONNECTOR_NUMBERS"]'))) == []


def test_connector_numbers_one_per_node_in_grid_order(sheet, cylinder_grid):
    fg, cl, br, path, doc = sheet
    msp = doc.modelspace()
    numbers = msp.query('TEXT[layer=="CONNECTOR_NUMBERS"]')
    circles = msp.query('CIRCLE[layer=="CONNECTORS"]')
    valid = np.argwhere(cylinder_grid.valid)
    assert len(circles) == len(numbers) == len(valid)
    assert sorted(int(t.dxf.text) for t in numbers) == list(range(1, len(valid) + 1))
    for t in numbers:  # number k sits next to the k-th node in (i, j) order
        i, j = valid[int(t.dxf.text) - 1]
        node = 1000 * fg.nodes[i, j]
        c = np.array(_box(t).centroid.coords[0])
        assert np.linalg.norm(c - node) < 0.5 * 1000 * fg.pitch


def test_dimensions_give_the_overall_sizes_and_the_pitch(sheet):
    fg, cl, br, path, doc = sheet
    dims = doc.modelspace().query('DIMENSION[layer=="DIMENSIONS"]')
    assert "GSCAD" in doc.dimstyles and all(d.dxf.dimstyle == "GSCAD" for d in dims)
    values = sorted(round(d.get_measurement(), 6) for d in dims)
    lo, hi = fg.extent
    # the pitch along both families (1 m) and the layout's overall width and height, mm
    np.testing.assert_allclose(values, sorted([1000.0, 1000.0, 1000 * (hi - lo)[0], 1000 * (hi - lo)[1]]),
                               atol=1e-6)
    assert all(d.get_geometry_block() is not None for d in dims)  # rendered: CAD shows them as drawn


def test_bracing_is_on_its_own_layers_turned_off(sheet):
    fg, cl, br, path, doc = sheet
    for name in ("BRACING", "BRACING_3", "BRACING_LABELS", "BRACING_3_LABELS"):
        assert doc.layers.get(name).is_off()
    for name in ("FAMILY_0", "FAMILY_1", "LABELS", "CONNECTORS", "CONNECTOR_NUMBERS", "MARKS", "SPLICES",
                 "SUPPORTS", "DIMENSIONS", "SHEET"):
        assert doc.layers.get(name).is_on()
    msp = doc.modelspace()
    assert len(msp.query('LWPOLYLINE[layer=="BRACING"]')) == len(br.members)
    assert len(msp.query('TEXT[layer=="BRACING_LABELS"]')) == len(br.members)
    assert not [t for t in msp.query("TEXT") if t.dxf.text.startswith(br.members[0].name.removeprefix("brace_"))
                and t.dxf.layer == "LABELS"]


def test_title_block_says_design_pitch_tube_counts_scale_and_the_given_date(sheet):
    fg, cl, br, path, doc = sheet
    text = "\n".join(t.dxf.text for t in doc.modelspace().query('TEXT[layer=="SHEET"]'))
    t = cl.totals()
    assert "barrel vault" in text and "date 2026-03-14" in text
    assert "pitch 1.000 m, angle 90 deg" in text and "tube 41.7 x 3.5 mm" in text
    assert f"{len(fg.bars)} bars, {fg.total_length:.2f} m" in text
    nodes = int(np.isfinite(fg.nodes[..., 0]).sum())
    assert f"{t['pieces']} pieces, {t['splices']} splices, {nodes} connectors" in text
    assert re.search(r"scale 1:\d+ on A1; drawing unit mm", text)


def test_sheet_title_from_the_design_never_today(monkeypatch):
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    cfg = DesignConfig()
    assert sheet_title(cfg) == SheetTitle("gscad demo", "", "A1")
    cfg.surface.source = "shapes/pavilion.step"
    assert sheet_title(cfg).name == "pavilion"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", str(86400 * 365))  # 1971-01-01 UTC
    assert sheet_title(cfg).date == "1971-01-01"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "soon")
    assert sheet_title(cfg).date == ""
    with pytest.raises(InputError, match="paper"):
        SheetTitle(paper="letter")


def test_pdf_is_one_page_of_the_paper_size_and_the_same_bytes_twice(sheet, tmp_path):
    fg, cl, br, path, doc = sheet
    a = export_flat_pdf(doc, tmp_path / "a.pdf").read_bytes()
    b = export_flat_pdf(ezdxf.readfile(str(path)), tmp_path / "b.pdf").read_bytes()
    assert a.startswith(b"%PDF-") and a.rstrip().endswith(b"%%EOF")
    assert len(re.findall(rb"/Type\s*/Page\b(?!s)", a)) == 1
    box = [float(x) for x in re.search(rb"/MediaBox\s*\[\s*([\d.\s]+)\]", a)[1].split()]
    np.testing.assert_allclose(box[2:], np.array(PAPERS["A1"]) / 25.4 * 72, rtol=1e-3)  # points
    assert a == b  # no creation date: the same sheet gives the same bytes


def test_png_render_draws_the_visible_layers_only(sheet, tmp_path):
    # the sheet rendered: the bars' red (family 0, ACI 1) is there, the bracing's green (ACI 3) is not,
    # its layer being off; with the layer turned on the green appears (the check can see it)
    from matplotlib.image import imread

    fg, cl, br, path, doc = sheet

    def colours(d, name):
        img = imread(render_sheet(d, tmp_path / name, dpi=60))[..., :3]
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        return img, int(((r - np.maximum(g, b)) > 0.25).sum()), int(((g - np.maximum(r, b)) > 0.25).sum())

    img, red, green = colours(doc, "off.png")
    np.testing.assert_allclose(img.shape[:2], np.array(PAPERS["A1"][::-1]) / 25.4 * 60, atol=1)
    assert red > 1000 and green == 0
    on = ezdxf.readfile(str(path))
    on.layers.get("BRACING").on()
    assert colours(on, "on.png")[2] > 1000
    with pytest.raises(InputError, match="pdf, png or svg"):
        render_sheet(doc, tmp_path / "s.jpg")


def test_export_writes_the_pdf_next_to_the_dxf(cylinder_grid, tmp_path):
    from gscad.fabrication import fabricate

    fab = fabricate(make_plane_grid(ni=5, nj=4), section=TUBE)
    files = fab.export(tmp_path, step=False, gltf=False, plot=False, title=TITLE)
    assert files["flat_grid.pdf"].parent == files["flat_grid.dxf"].parent
    assert files["flat_grid.pdf"].read_bytes().startswith(b"%PDF-")
    assert "flat_grid.pdf" not in fab.export(tmp_path / "no_pdf", step=False, gltf=False, plot=False, pdf=False)


def test_sheet_of_a_real_compass_net_every_label_placed_apart(tmp_path):
    # the dome of test_on_compass_net (compass net, cut ends of every length along a round outline):
    # one full label per bar, no two texts overlapping, extents tight around everything, audit clean
    from gscad.compass import GuideCurves, compass_mesh
    from gscad.surfaces import Surface
    from gscad.surfaces.domain import Plane

    c = 6.0  # the quadratic Bezier of x^2 on [-c, c] has control values (c^2, -c^2, c^2)
    xs = np.array([-c, 0.0, c])
    fx = np.array([c * c, -c * c, c * c])
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = 3.0 - (fx[:, None] + fx[None, :]) / 16.0
    srf = Surface.from_poles(np.stack([X, Y, Z], -1), None, [0, 0, 0, 1, 1, 1], [0, 0, 0, 1, 1, 1], 2, 2)
    net = compass_mesh(srf, GuideCurves.geodesic(srf, origin=(0.5, 0.5), angle=0.0), pitch=1.0).trim(Plane(z=0.5))
    cl = cutting_list(net, stock=6.0)
    fg = flat_grid(net)
    path = export_dxf_flat(fg, tmp_path / "dome.dxf", cutting=cl, title=TITLE)
    assert audit_errors(path) == []
    doc = ezdxf.readfile(str(path))
    msp = doc.modelspace()
    labels = msp.query('TEXT[layer=="LABELS"]')
    assert sorted(t.dxf.text for t in labels) == sorted(
        f"{b.name.removeprefix('bar_')} L={b.length:.3f}" for b in cl.bars)
    assert _overlaps(list(labels) + list(msp.query('TEXT[layer=="CONNECTOR_NUMBERS"]'))) == []
    box = bbox.extents(msp, fast=False)
    np.testing.assert_allclose(np.array(box.extmin)[:2], np.array(doc.header["$EXTMIN"])[:2], atol=1e-6)
    np.testing.assert_allclose(np.array(box.extmax)[:2], np.array(doc.header["$EXTMAX"])[:2], atol=1e-6)
