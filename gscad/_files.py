"""Atomic file writes: every output goes to a temporary file in the target folder, then is renamed.

A failed or interrupted write leaves the earlier file as it was and no temporary file behind. Files
get the permissions ``open()`` would give them (``0o666 & ~umask``; ``mkstemp`` alone makes them 0600),
the same for every output. Write errors (``OSError`` such as ENOSPC, EFBIG, EACCES, and the writers'
own failures: build123d's ``RuntimeError("Failed to write STEP file")``, OpenCascade's exceptions)
become ``ExportError`` naming the file and the reason.

Output folders are checked before any computation (:func:`check_writable_dir`,
:func:`check_writable_file`): a folder that is a file, that cannot be written in, or whose missing
parents cannot be created gives an ``ExportError`` naming the option.

Signals. The temporary file is removed by a ``finally`` block, so it goes on every exception,
KeyboardInterrupt (Ctrl-C) included. SIGTERM (and SIGHUP) kill Python without running ``finally``
blocks, so the command line installs :func:`handle_signals`: it turns them into ``SystemExit(128 +
signal)``, which unwinds the stack like any exception (the finally blocks remove the temporary files,
the exit code is the shell's usual 143 for SIGTERM). The temporary file is created and recorded with
SIGINT/SIGTERM/SIGHUP blocked, so a signal cannot fall between the two.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterator

from gscad.errors import ExportError

__all__ = ["atomic_path", "write_text", "write_bytes", "write_json", "save_figure", "check_writable_dir",
           "check_writable_file", "ensure_dir", "handle_signals"]

_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def _is_write_error(exc: BaseException) -> bool:
    """An error of the writer (disk, permissions, the CAD kernel), not a bug of the caller."""
    return isinstance(exc, (OSError, RuntimeError)) or type(exc).__module__.split(".")[0] == "OCP"


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """Hold SIGINT/SIGTERM/SIGHUP back (POSIX, main thread) until the block ends; then they are delivered."""
    block = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS) if block else None
    try:
        yield
    finally:
        if block:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_writable_dir(path: str | os.PathLike, option: str = "folder") -> Path:
    """Raise ExportError unless ``path`` is (or can be made as) a folder gscad can write files in.

    Checks, without creating anything: ``path`` (or the first of its parents that exists) is not a
    file, and a file can be created in it (a real probe, so read-only mounts and ACLs count too).
    ``option`` names what the user gave (e.g. ``"--out"``) in the message. Returns ``Path(path)``.
    """
    path = Path(path)
    base = _existing_ancestor(path if str(path) else Path("."))
    if base.exists() and not base.is_dir():
        if base == path:
            raise ExportError(f"{option} '{path}' is a file: give a folder")
        raise ExportError(f"{option} '{path}': '{base}' is a file, so the folder cannot be created: "
                          "give another folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".gscad-check.", dir=base)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        where = "cannot write in it" if base == path else f"cannot create it in '{base}'"
        raise ExportError(f"{option} '{path}': {where}: {_reason(exc)}; give a folder you can write to") from exc
    return path


def check_writable_file(path: str | os.PathLike, option: str = "file") -> Path:
    """Raise ExportError unless the file ``path`` can be written: not a folder, its folder writable
    (see :func:`check_writable_dir`). Returns ``Path(path)``."""
    path = Path(path)
    if path.is_dir():
        raise ExportError(f"{option} '{path}' is a folder: give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    base = _existing_ancestor(parent)
    if not base.is_dir():
        raise ExportError(f"{option} '{path}': '{base}' is a file, so the file's folder cannot be created: "
                          "give another path")
    check_writable_dir(parent, f"{option} '{path}': its folder")
    return path


def ensure_dir(path: str | os.PathLike) -> Path:
    """Create folder ``path`` (and its parents) if missing; ExportError if it cannot be."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise ExportError(f"cannot write into '{path}': it is a file, give a folder") from exc
    except OSError as exc:
        raise ExportError(f"cannot create the folder '{path}': {_reason(exc)}") from exc
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` (same suffix); on success it replaces ``path``.

    For writers that want a file name (OCC's STEP writer, matplotlib, ezdxf). The temporary file is
    removed whatever happens (see the module's note on signals).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    tmp: Path | None = None
    try:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with _signals_blocked():
                fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp",
                                                dir=folder)
                tmp = Path(tmp_name)
                os.close(fd)
        except OSError as exc:
            raise ExportError(f"cannot write {path}: {_reason(exc)}; check the folder") from exc
        try:
            yield tmp
            os.chmod(tmp, _file_mode())
            os.replace(tmp, path)
        except ExportError:
            raise
        except Exception as exc:
            if not _is_write_error(exc):
                raise
            raise ExportError(f"cannot write {path}: {_reason(exc)}; check the folder and free space") from exc
    finally:
        if tmp is not None and tmp.exists():
            tmp.unlink()


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 text with ``\\n`` line ends (the same bytes on every platform)."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, data: Any, *, indent: int | None = None) -> Path:
    """Deterministic JSON (sorted keys, no NaN: use None for missing numbers)."""
    try:
        text = json.dumps(data, indent=indent, sort_keys=True, allow_nan=False,
                          separators=(",", ":") if indent is None else (",", ": "))
    except ValueError as exc:
        raise ExportError(f"cannot write {path}: {exc}") from exc
    return write_text(path, text + "\n")


def save_figure(fig: Any, path: str | os.PathLike, dpi: float | str | None = 120, *,
                bbox_inches: str | None = "tight") -> Path:
    """Save a matplotlib Figure atomically (format from the suffix, e.g. .png, .svg, .pdf).

    ``bbox_inches=None`` keeps the figure's own size (matplotlib's default) instead of cropping it.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", bbox_inches=bbox_inches)
    return path


class Terminated(SystemExit):
    """SIGTERM or SIGHUP arrived (see :func:`handle_signals`); ``code`` is 128 + the signal number."""

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signal = signal.Signals(signum).name


def _terminate(signum: int, frame: Any) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """While the block runs (main thread only), SIGTERM and SIGHUP raise ``SystemExit(128 + signal)``
    so that ``finally`` blocks run and remove temporary files; the previous handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None:
            old[sig] = signal.signal(sig, _terminate)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
