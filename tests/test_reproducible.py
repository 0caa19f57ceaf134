"""Byte-identical outputs: the same design, run in two processes under two PYTHONHASHSEEDs, gives the
same bytes in every file it writes (STEP, DXF, glTF, CSV, JSON, GWA, PNG, report.md/.html), except
timings.json (the stages' wall times, kept out of the report for that reason)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# the small dome of tests/dome_design.py (shared with test_pipeline.py), from its own STEP file (so write_surface is compared too)
SCRIPT = r'''
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[2])
from dome_design import write_dome_design
from gscad.pipeline import Design

folder = Path(sys.argv[1])
Design.from_toml(write_dome_design(folder)).run(folder / "out")
'''

# wall times: the one output that may differ between two runs of the same design
NOT_COMPARED = {"out/timings.json"}


def _run(folder: Path, seed: str) -> None:
    env = dict(os.environ, PYTHONHASHSEED=seed, MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    env.pop("SOURCE_DATE_EPOCH", None)
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(folder), str(Path(__file__).parent)], env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    a, b = tmp_path_factory.mktemp("run_a"), tmp_path_factory.mktemp("run_b")
    _run(a, "1")
    _run(b, "4")  # 1 and 4 put ezdxf's LAYOUT / ACDBPLACEHOLDER classes in different orders
    return _files(a), _files(b)


def test_every_output_of_a_design_is_the_same_bytes_under_another_hash_seed(two_runs):
    a, b = two_runs
    assert sorted(a) == sorted(b)
    kinds = {Path(name).suffix for name in a}
    # every kind of output the run writes is part of the comparison
    assert {".step", ".dxf", ".csv", ".json", ".gwa", ".png", ".md", ".html"} <= kinds
    assert kinds & {".gltf", ".glb"}
    differ = [name for name in sorted(a) if name not in NOT_COMPARED and a[name] != b[name]]
    assert not differ, f"not byte-identical: {differ}"


def test_the_wall_times_are_kept_out_of_the_report(two_runs):
    a, _ = two_runs
    assert "out/timings.json" in a
    report = a["out/report.md"].decode()
    assert "timings.json" in report and " s\n" not in report


def test_step_files_are_the_same_bytes_within_a_process_and_carry_the_fixed_time_stamp(tmp_path, monkeypatch):
    # the colour blocks came in the order of a map hashed by shape addresses: two writes of the same
    # model in one process differed too
    sys.path.insert(0, str(Path(__file__).parent / "fabrication"))
    from fabrication_helpers import make_cylinder_grid

    from gscad._stepfile import STEP_TIMESTAMP
    from gscad.fabrication import bracing, layered
    from gscad.fabrication.step import export_step

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    tg = make_cylinder_grid(ni_half=3, nj=3)
    lg, br = layered(tg, 0.068), bracing(tg, "a", layer_offset=0.068)
    one = export_step(lg, tmp_path / "one.step", bracing=br, solids=False).read_bytes()
    two = export_step(lg, tmp_path / "two.step", bracing=br, solids=False).read_bytes()
    assert one == two
    assert f"'{STEP_TIMESTAMP}'".encode() in one.split(b"ENDSEC;")[0]
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "86400")  # the reproducible-builds convention
    three = export_step(lg, tmp_path / "three.step", bracing=br, solids=False).read_bytes()
    assert b"'1970-01-02T00:00:00'" in three.split(b"ENDSEC;")[0]


def test_dxf_classes_in_a_fixed_order():
    import ezdxf

    from gscad.fabrication.dxf import _fixed_class_order

    doc = ezdxf.new("R2010", setup=True)
    _fixed_class_order(doc)
    names = [key[0] for key in doc.classes.classes]
    assert names[0] == "ACDBDICTIONARYWDFLT"  # ezdxf's required classes first, in ezdxf's order
    rest = names[names.index("RASTERVARIABLES") + 1:]
    assert rest == sorted(rest) and {"LAYOUT", "ACDBPLACEHOLDER"} <= set(rest)


def test_products_opencascade_names_itself_do_not_depend_on_earlier_writes(tmp_path):
    # OpenCascade names the product of the free support points of the centre lines "Open CASCADE STEP
    # translator <version> <serial>", the serial counting the files written before in the process
    import re

    sys.path.insert(0, str(Path(__file__).parent / "fabrication"))
    from fabrication_helpers import make_cylinder_grid

    from gscad.fabrication import layered
    from gscad.fabrication.step import export_step

    lg = layered(make_cylinder_grid(ni_half=6, nj=3, h=3.0), 0.068)  # cut low enough to have supports
    assert len(lg.supports)
    one = export_step(lg, tmp_path / "one.step", solids=False).read_bytes()
    export_step(lg, tmp_path / "solids.step")
    two = export_step(lg, tmp_path / "two.step", solids=False).read_bytes()
    assert one == two
    names = re.findall(rb"PRODUCT\('(Open CASCADE STEP translator [^']*)'", one)
    assert all(name.endswith(b" 1") for name in names)
