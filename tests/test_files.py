"""Atomic writes: nothing a user already had is lost when a write fails."""

import json
import os

import pytest

from gscad._files import atomic_path, write_json, write_text
from gscad.errors import ExportError


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "cuts.csv"
    write_text(target, "old\n")
    # a writer's own failure (build123d raises RuntimeError("Failed to write STEP file")) is an ExportError
    with pytest.raises(ExportError, match="cuts.csv: writer crashed"):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("writer crashed")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["cuts.csv"]


def test_json_is_deterministic_and_refuses_nan(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    write_json(a, {"b": 1, "a": [1.5, None]})
    write_json(b, {"a": [1.5, None], "b": 1})
    assert a.read_bytes() == b.read_bytes()
    assert json.loads(a.read_text()) == {"a": [1.5, None], "b": 1}
    with pytest.raises(ExportError, match="c.json"):
        write_json(tmp_path / "c.json", {"x": float("nan")})
    assert not (tmp_path / "c.json").exists()


def test_files_get_the_usual_permissions(tmp_path):
    path = write_text(tmp_path / "r.md", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_unwritable_folder_gives_an_export_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ExportError, match="cannot write"):
        write_text(blocker / "sub" / "x.txt", "x")
