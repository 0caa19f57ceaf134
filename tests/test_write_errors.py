"""Output folders checked before computing, every write error typed, no temporary file left (issue 16).

The permission cases simulate the refusal (a path under a file, or the folder probe / the rename
raising PermissionError) so that they also hold when the suite runs as root, where chmod does not
stop writes; one chmod case runs only as a normal user.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from gscad import _files
from gscad._files import (
    atomic_path,
    check_writable_dir,
    check_writable_file,
    write_bytes,
    write_json,
    write_text,
)
from gscad.cli import main
from gscad.errors import ExportError


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*"))


# ------------------------------------------------------------------------------ the checks themselves
def test_check_writable_dir_refuses_a_file_and_a_folder_under_a_file(tmp_path):
    blocker = tmp_path / "x"
    blocker.write_text("")
    with pytest.raises(ExportError, match=r"--out '.*x' is a file: give a folder"):
        check_writable_dir(blocker, "--out")
    with pytest.raises(ExportError, match=r"--out '.*x/sub/deeper'.*'.*x' is a file"):
        check_writable_dir(blocker / "sub" / "deeper", "--out")
    # a missing folder whose parent is writable is fine, and is not created by the check
    assert check_writable_dir(tmp_path / "new" / "deeper", "--out") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()
    assert _leftovers(tmp_path) == []  # the probe file is gone


def test_check_writable_file_refuses_a_folder_and_a_file_under_a_file(tmp_path):
    with pytest.raises(ExportError, match="--gwa '.*' is a folder: give a file name"):
        check_writable_file(tmp_path, "--gwa")
    (tmp_path / "f").write_text("")
    with pytest.raises(ExportError, match="--png '.*f/a.png'.*'.*f' is a file"):
        check_writable_file(tmp_path / "f" / "a.png", "--png")
    assert check_writable_file(tmp_path / "sub" / "a.png", "--png") == tmp_path / "sub" / "a.png"


def test_a_folder_without_write_permission_is_refused_by_the_check(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(_files.tempfile, "mkstemp", refuse)
    with pytest.raises(ExportError, match=r"--out '.*ro': cannot create it in '.*': Permission denied"):
        check_writable_dir(tmp_path / "ro", "--out")
    with pytest.raises(ExportError, match=r"--out '.*': cannot write in it: Permission denied"):
        check_writable_dir(tmp_path, "--out")
    with pytest.raises(ExportError, match=r"--gwa '.*m.gwa': its folder '.*': cannot write in it: Permission"):
        check_writable_file(tmp_path / "m.gwa", "--gwa")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes into a 0o500 folder")
def test_a_real_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ExportError, match="Permission denied"):
            check_writable_dir(ro, "--out")
        with pytest.raises(ExportError, match="x.csv"):
            write_text(ro / "x.csv", "a\n")
    finally:
        ro.chmod(0o700)


# ------------------------------------------------------------------------------ write errors
def test_a_read_only_folder_gives_an_export_error_naming_the_file(tmp_path, monkeypatch):
    target = write_text(tmp_path / "cuts.csv", "old\n")

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(_files.os, "replace", refuse)  # the rename into the folder is refused
    with pytest.raises(ExportError, match=r"cuts.csv: Permission denied"):
        write_text(target, "new\n")
    assert target.read_text() == "old\n"
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("code, reason", [(errno.ENOSPC, "No space left on device"),
                                          (errno.EFBIG, "File too large")])
def test_disk_full_keeps_the_earlier_file_and_no_temporary(tmp_path, monkeypatch, code, reason):
    target = write_text(tmp_path / "flat_grid.json", "old\n")
    real = Path.write_bytes

    def half_then_full(self, data):
        real(self, data[:3])
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(Path, "write_bytes", half_then_full)
    with pytest.raises(ExportError, match=f"flat_grid.json: {reason}"):
        write_json(target, {"a": 1})
    assert target.read_text() == "old\n"
    assert _leftovers(tmp_path) == []


def test_a_cad_writer_failure_is_an_export_error(tmp_path):
    """The STEP and DXF files are written by a writer taking a file name (fabrication.step.write_with_temp);
    build123d's export_step raises RuntimeError("Failed to write STEP file") when OCC's writer fails."""
    from gscad.fabrication import step

    target = write_text(tmp_path / "gridshell.step", "old\n")

    def fail(tmp):
        Path(tmp).write_text("half")
        raise RuntimeError("Failed to write STEP file")

    with pytest.raises(ExportError, match="gridshell.step: Failed to write STEP file"):
        step.write_with_temp(target, fail)
    assert target.read_text() == "old\n"
    assert _leftovers(tmp_path) == []


def test_a_bug_in_the_writer_is_not_disguised(tmp_path):
    with pytest.raises(TypeError):
        with atomic_path(tmp_path / "a.txt"):
            raise TypeError("a programming error stays what it is")
    assert list(tmp_path.iterdir()) == []


def test_model_json_goes_through_the_one_writer(tmp_path, monkeypatch):
    """StructuralModel.save (analysis/_util.py) used to write by hand: raw OSError, temp file left, 0600."""
    from gscad.analysis._util import write_json_atomic

    path = write_json_atomic(tmp_path / "model.json", {"b": [1.5], "a": 1})
    assert path.read_text() == '{\n "a": 1,\n "b": [\n  1.5\n ]\n}'  # json.dumps(sort_keys, indent=1)
    assert path.stat().st_mode & 0o777 == _files._file_mode()

    def full(self, data):
        raise OSError(errno.EFBIG, "File too large")

    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(ExportError, match="model.json: File too large"):
        write_json_atomic(path, {"a": 2})
    assert _leftovers(tmp_path) == []


# ------------------------------------------------------------------------------ signals
_SLOW_WRITER = textwrap.dedent("""
    import sys, time
    from gscad import _files
    with _files.handle_signals():
        with _files.atomic_path(sys.argv[1]) as tmp:
            tmp.write_text("partial")
            print("writing", flush=True)
            time.sleep(60)
""")


@pytest.mark.skipif(not hasattr(signal, "SIGTERM") or sys.platform == "win32", reason="POSIX signals")
def test_sigterm_during_a_write_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "flat_grid.dxf"
    target.write_text("old\n")
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        assert len(_leftovers(tmp_path)) == 1  # the temporary file exists while writing
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 128 + signal.SIGTERM
    assert _leftovers(tmp_path) == []
    assert target.read_text() == "old\n"


def test_the_command_line_turns_sigterm_into_an_exception(monkeypatch):
    seen = {}

    def app(args=None, standalone_mode=False):
        seen["handler"] = signal.getsignal(signal.SIGTERM)
        return 0

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr("gscad.cli.app", app)
    assert main([]) == 0
    assert seen["handler"] is _files._terminate
    assert signal.getsignal(signal.SIGTERM) is before  # restored after the command


# ------------------------------------------------------------------------------ fail before computing
@pytest.fixture
def no_computation(monkeypatch):
    """Every stage fails loudly if it is called: a refused output folder must stop the command first."""
    from gscad import stages

    def called(*args, **kwargs):
        raise AssertionError("a stage ran before the output folder was checked")

    for name in ("shape", "domain", "mesh", "fabricate", "analyse", "report"):
        monkeypatch.setattr(stages, name, called)
    monkeypatch.setattr("gscad.compass.grid.TrimmedGrid.load_json", called)


@pytest.mark.parametrize("argv, option", [
    (["fabricate", "{grid}", "--out", "{file}"], "--out"),
    (["analyse", "{grid}", "--out", "{file}"], "--out"),
    (["analyse", "{grid}", "--out", "{dir}/ok", "--gwa", "{file}/model.gwa"], "--gwa"),
    (["demo", "--out", "{file}"], "--out"),
    (["run", "{toml}", "--out", "{file}"], "--out"),
    (["run", "{toml}"], "[output] dir"),
    (["mesh", "demo", "--out", "{file}/grid.json"], "--out"),
    (["mesh", "demo", "--png", "{file}/net.png"], "--png"),
    (["search", "demo", "--out", "{file}/best.json"], "--out"),
    (["surface", "curvature", "demo", "--json", "{file}/r.json"], "--json"),
    (["surface", "fair", "demo", "--out", "{file}/f.json"], "--out"),
])
def test_an_output_under_a_file_stops_the_command_before_computing(tmp_path, capsys, no_computation, argv,
                                                                   option):
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me\n")
    grid = tmp_path / "grid.json"
    grid.write_text("{}")
    toml = tmp_path / "design.toml"
    toml.write_text('[surface]\nsource = "demo"\n[output]\ndir = "a_file"\n')
    args = [a.format(grid=grid, file=blocker, dir=tmp_path, toml=toml) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"gscad: error: {option}") and "is a file" in err[0], err
    assert blocker.read_text() == "keep me\n"


def test_design_run_checks_out_before_the_first_stage(tmp_path, no_computation):
    from gscad.pipeline import Design

    blocker = tmp_path / "out"
    blocker.write_text("")
    with pytest.raises(ExportError, match="out '.*out' is a file: give a folder"):
        Design.demo().run(out=blocker)


def test_fabrication_export_into_a_file_is_an_export_error(tmp_path):
    from gscad.fabrication.model import Fabrication

    blocker = tmp_path / "fab"
    blocker.write_text("")
    fab = Fabrication.__new__(Fabrication)  # the folder is made before anything is computed or written
    with pytest.raises(ExportError, match="fab"):
        fab.export(blocker)


def test_write_bytes_into_a_missing_folder_makes_it(tmp_path):
    path = write_bytes(tmp_path / "a" / "b" / "c.bin", b"x")
    assert path.read_bytes() == b"x"
    assert path.stat().st_mode & 0o777 == _files._file_mode()


def test_sigterm_ends_the_command_with_143_and_a_word(monkeypatch, capsys):
    def app(args=None, standalone_mode=False):
        _files._terminate(signal.SIGTERM, None)  # what the handler does when SIGTERM arrives

    monkeypatch.setattr("gscad.cli.app", app)
    assert main([]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.strip() == "gscad: terminated by SIGTERM"
