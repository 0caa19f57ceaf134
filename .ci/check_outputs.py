"""Check every output of `gscad demo`: STEP files re-read with OCC, DXF passes ezdxf's audit, the GWA
passes the strict reader, JSON files load, PNGs are PNGs, the report embeds its figures; and the demo's
verdict: every structural check passed (summary.json ``checks_passed`` and every ``*_ok``, and
analysis/checks.json ``passed`` and every ``*_ok``, so that checks added later count too).

    python .ci/check_outputs.py gscad-demo
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def check_step(path: Path) -> str:
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    from gscad._occ import quiet

    with quiet():
        reader = STEPControl_Reader()
        if reader.ReadFile(str(path)) != IFSelect_ReturnStatus.IFSelect_RetDone:
            raise AssertionError("OCC cannot read it")
        reader.TransferRoots()
        shape = reader.OneShape()
    counts = {}
    for kind, name in ((TopAbs_SOLID, "solids"), (TopAbs_EDGE, "edges")):
        exp, n = TopExp_Explorer(shape, kind), 0
        while exp.More():
            n += 1
            exp.Next()
        counts[name] = n
    if not any(counts.values()):
        raise AssertionError("no solids and no edges")
    return f"{counts['solids']} solids, {counts['edges']} edges"


def check_dxf(path: Path) -> str:
    import ezdxf

    doc = ezdxf.readfile(path)
    audit = doc.audit()
    if audit.has_errors:
        raise AssertionError(f"{len(audit.errors)} audit errors")
    if path.name == "flat_grid.dxf":  # the workshop sheet: extents set around what it draws, bracing off
        from ezdxf import bbox

        box = bbox.extents(doc.modelspace(), fast=True)
        lo, hi = doc.header["$EXTMIN"], doc.header["$EXTMAX"]
        if not all(abs(v) < 1e9 for v in (*lo, *hi)):
            raise AssertionError(f"$EXTMIN/$EXTMAX not set: {lo} {hi}")
        if any(b < a - 1e-6 for a, b in zip(lo[:2], (box.extmin.x, box.extmin.y))) or \
                any(b > a + 1e-6 for a, b in zip(hi[:2], (box.extmax.x, box.extmax.y))):
            raise AssertionError(f"entities outside $EXTMIN/$EXTMAX: {box.extmin} {box.extmax}")
        if "BRACING" in doc.layers and doc.layers.get("BRACING").is_on():
            raise AssertionError("the bracing layer is on in the flat plan")
    return f"{len(doc.modelspace())} entities, audit clean"


def check_gwa(path: Path) -> str:
    from gscad.analysis import gsa

    model = gsa.read(path)
    return f"read by the strict reader ({type(model).__name__})"


def check_json(path: Path) -> str:
    from gscad import _schema

    data = json.loads(path.read_text(encoding="utf-8"))
    schema = {"erected.json": _schema.ERECTED_SHAPE, "nonlinear.json": _schema.NONLINEAR}.get(path.name)
    if schema is None:
        return "loads"
    _schema.check(data, schema, path.name)
    if path.name == "erected.json":
        f = data["section_forces"]
        if len(f) != len(data["elements"]) or any(len(end) != 6 for e in f for end in e):
            raise AssertionError("section_forces is not (e, 2, 6)")
    return f"matches the schema ({schema.name})"


def check_png(path: Path) -> str:
    if path.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
        raise AssertionError("not a PNG")
    return f"{path.stat().st_size // 1024} kB"


def check_glb(path: Path) -> str:
    data = path.read_bytes()
    if data[:4] != b"glTF":
        raise AssertionError("not a binary glTF")
    return f"{len(data) // 1024} kB"


def check_pdf(path: Path) -> str:
    data = path.read_bytes()
    if data[:5] != b"%PDF-" or b"%%EOF" not in data[-64:]:
        raise AssertionError("not a whole PDF")
    pages = data.count(b"/Type /Page") - data.count(b"/Type /Pages")
    if pages != 1:
        raise AssertionError(f"{pages} pages, not one sheet")
    return f"one page, {len(data) // 1024} kB"


def check_html(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    n = text.count("data:image/png;base64,")
    if n == 0 or "<table>" not in text:
        raise AssertionError("no embedded figures or no tables")
    if path.name == "report.html" and "gscad-view-data" not in text:
        raise AssertionError("no 3D view")
    return f"{n} embedded figures" + (", 3D view" if "gscad-view-data" in text else "")


CHECKS = {".step": check_step, ".dxf": check_dxf, ".gwa": check_gwa, ".json": check_json, ".png": check_png,
          ".glb": check_glb, ".html": check_html, ".pdf": check_pdf}
REQUIRED = ["report.html", "report.md", "summary.json", "shape/target.step", "shape/curvature.png",
            "mesh/grid.json", "mesh/mesh_3d.png", "mesh/search_trials.csv", "mesh/search_trials.png",
            "fabrication/cutting_list.csv", "fabrication/flat_grid.dxf", "fabrication/flat_grid.pdf",
            "fabrication/flat_grid.png",
            "fabrication/gridshell.step", "fabrication/flat_grid.step", "fabrication/gridshell.glb",
            "analysis/model.gwa", "analysis/erected.json", "analysis/nonlinear.json", "analysis/stress.png"]


def check_verdict(folder: Path) -> list[str]:
    """Why the demo's design fails its checks (empty when every check passed); prints the figures."""
    why = []
    for name, key in (("summary.json", "checks_passed"), ("analysis/checks.json", "passed")):
        path = folder / name
        if not path.is_file():
            why.append(f"{name} is missing")
            continue
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get(key) is not True:
            why.append(f"{name}: {key} = {data.get(key)!r}")
        why += [f"{name}: {k} = {v!r}" for k, v in sorted(data.items()) if k.endswith("_ok") and v is not True]
    summary = folder / "summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text(encoding="utf-8"))
        figures = [("erection stress", s.get("erection_stress_max_Pa"), 1e-6, "MPa"),
                   ("ULS stress", s.get("stress_max_uls_Pa"), 1e-6, "MPa"),
                   ("SLS deflection", s.get("deflection_max_m"), 1e3, "mm"),
                   ("buckling factor", s.get("buckling_factor"), 1.0, "")]
        print("verdict: " + ", ".join(f"{n} {v * f:.3g} {u}".rstrip() for n, v, f, u in figures if v is not None)
              + f", guide trial {s.get('guide_trial')}")
    return why


def main(folder: Path) -> int:
    failures = 0
    missing = [name for name in REQUIRED if not (folder / name).is_file()]
    for name in missing:
        print(f"MISSING {name}")
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        check = CHECKS.get(path.suffix.lower())
        if check is None:
            continue
        try:
            print(f"ok   {path.relative_to(folder)}: {check(path)}")
        except Exception as exc:  # report every bad file, then fail
            failures += 1
            print(f"FAIL {path.relative_to(folder)}: {exc}")
    why = check_verdict(folder)
    for line in why:
        print(f"FAIL verdict: {line}")
    print(f"{len(missing)} missing, {failures} bad, " + ("every check passed" if not why else "checks FAILED"))
    return 1 if missing or failures or why else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "gscad-demo")))
