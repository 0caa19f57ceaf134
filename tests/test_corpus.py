"""Real CAD files written by other programs (../shared/corpus/cad): read, or refused with a reason.

Each file is listed and up to three of its faces (first, middle, last) are read in a subprocess, so
that a segfault or a hang in OpenCascade fails the test instead of killing pytest. A read either
gives a Surface whose points are finite, or raises a GscadError; nothing else is allowed.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus" / "cad"
BATCH = 16  # files per subprocess (each one starts OCC and numba: ~3 s)
TIMEOUT = 240.0  # s per batch; the whole corpus takes about a minute


def _faces_to_read(n: int) -> list[int]:
    return sorted({0, n // 2, n - 1}) if n else []


def _read(path: str) -> list[dict]:
    """Run in the worker: one record per face read (or one for the file when it is refused)."""
    import numpy as np

    from gscad.errors import GscadError
    from gscad.surfaces.io import list_faces

    name = Path(path).name
    try:
        faces = list_faces(path)
    except GscadError as exc:
        return [{"file": name, "face": None, "status": "refused", "message": str(exc)}]
    except Exception as exc:  # noqa: BLE001 - what the test is looking for
        return [{"file": name, "face": None, "status": "error", "message": f"{type(exc).__name__}: {exc}"}]
    out = [{"file": name, "face": None, "status": "listed", "message": f"{len(faces)} faces",
            "unit": faces[0].unit if faces else ""}]
    for k in _faces_to_read(len(faces)):
        record = {"file": name, "face": k, "kind": faces[k].kind}
        try:
            srf = faces[k].surface()
            pts = srf.evaluate(*srf.sample_grid(7, 7))
            ok = bool(np.all(np.isfinite(pts)))
            record.update(status="ok" if ok else "error", message="" if ok else "non-finite points")
        except GscadError as exc:
            record.update(status="refused", message=str(exc))
        except Exception as exc:  # noqa: BLE001
            record.update(status="error", message=f"{type(exc).__name__}: {exc}")
        out.append(record)
    return out


def _run_batch(files: list[Path]) -> tuple[list[dict], str]:
    """(records, problem): problem is '' or why the worker died (signal, timeout, garbage)."""
    try:
        done = subprocess.run([sys.executable, __file__, *map(str, files)], capture_output=True,
                              text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return [], f"timed out after {TIMEOUT:g} s"
    records = [json.loads(line[len("RECORD "):]) for line in done.stdout.splitlines()
               if line.startswith("RECORD ")]
    if done.returncode != 0:
        last = records[-1]["file"] if records else "(none)"
        return records, f"worker exited with code {done.returncode} after {last}: {done.stderr[-2000:]}"
    return records, ""


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"no CAD corpus at {CORPUS}")
def test_every_corpus_file_is_read_or_refused_never_crashes():
    files = sorted(p for p in CORPUS.iterdir() if p.suffix.lower() in (".step", ".stp", ".iges", ".igs",
                                                                      ".brep", ".3dm"))
    if any(p.suffix.lower() == ".3dm" for p in files):
        try:
            import rhino3dm  # noqa: F401
        except ImportError:
            files = [p for p in files if p.suffix.lower() != ".3dm"]
    assert files
    records, problems = [], []
    for i in range(0, len(files), BATCH):
        got, problem = _run_batch(files[i:i + BATCH])
        records += got
        if problem:
            problems.append(problem)
    assert not problems, problems
    errors = [r for r in records if r["status"] == "error"]
    assert not errors, errors
    assert {r["file"] for r in records} == {p.name for p in files}
    for r in records:
        if r["status"] == "refused":  # one line, and it says what to do
            assert "\n" not in r["message"] and ":" in r["message"], r
    read = {r["file"] for r in records if r["status"] == "ok"}
    # the files that crashed the interpreter before (issue 11) and every Rhino file read
    for name in ("bug25013_25013face.stp", "tr8_ha1_ct.stp", "trj1_io1-tc.stp", *(
            p.name for p in files if p.suffix.lower() == ".3dm")):
        assert name in read or not (CORPUS / name).is_file(), name
    assert len(read) >= 0.9 * len(files)
    units = {r["file"]: r["unit"] for r in records if r["status"] == "listed"}
    for name, unit in DECLARED.items():
        assert units.get(name, unit) == unit, (name, units.get(name))


# the length units these files declare, read from their text: SI_UNIT(.CENTI.,.METRE.), FOOT, INCH,
# SI_UNIT($,.METRE.), CONVERSION_BASED_UNIT('UNKNOWN') = 10 mm, and one file mixing mm and INCH parts
DECLARED = {"OCC22459-TEST2.stp": "cm", "trj3_s1-ac-214.stp": "ft", "tr9_bv1-tc.stp": "in",
            "bug24746_ENI.stp": "m", "trj2_f1-db-214.stp": "cm", "trj3_d1-pe-214.stp": "mm+in",
            "bug25013_25013face.stp": "mm", "v3_Terrain.3dm": "mm"}


if __name__ == "__main__":  # the worker: python tests/test_corpus.py FILE...
    warnings.simplefilter("ignore")
    for arg in sys.argv[1:]:
        for rec in _read(arg):
            print("RECORD " + json.dumps(rec), flush=True)
