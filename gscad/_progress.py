"""Progress lines of the long stages: the library says nothing unless asked.

A stage takes ``progress``: False / None (quiet), True (one line per step on stderr, ``gscad: <text>``)
or a callable that receives each line (a GUI, a log, a test). ``say`` is the one place that prints.
"""

from __future__ import annotations

import sys
from typing import Callable, Union

__all__ = ["Progress", "say", "prefixed", "relax_progress"]

#: what a stage's ``progress`` argument may be
Progress = Union[bool, None, Callable[[str], None]]


def say(progress: Progress, text: str) -> None:
    """Report ``text`` as ``progress`` asks (nothing when it is False or None)."""
    if callable(progress):
        progress(text)
    elif progress:
        print(f"gscad: {text}", file=sys.stderr, flush=True)


def prefixed(progress: Progress, head: str) -> Progress:
    """``progress`` with every line starting ``head: `` (False stays False)."""
    if not progress:
        return progress
    return lambda text: say(progress, f"{head}: {text}")


def relax_progress(progress: Progress) -> Callable[[int, float], None] | None:
    """The ``progress(iteration, residual)`` callback of gscad.analysis.relax that reports through
    ``progress`` (None when quiet)."""
    if not progress:
        return None
    return lambda iteration, residual: say(progress, f"erection: iteration {iteration}, residual {residual:.3g} N")
