"""Typed errors of gscad.

Every error a user can meet derives from :class:`GscadError`; its message says what to change.
"""

from __future__ import annotations

__all__ = [
    "GscadError",
    "InputError",
    "GeometryError",
    "MeshingError",
    "ConvergenceError",
    "ExportError",
    "MissingExtraError",
    "Interrupted",
]


class GscadError(Exception):
    """Base class of every error raised on purpose by gscad."""


class InputError(GscadError, ValueError):
    """A value, array, file or option given by the user is not usable as it is."""


class GeometryError(GscadError):
    """A geometric construction has no valid answer (surfaces that do not meet, degenerate shapes)."""


class MeshingError(GscadError):
    """The compass method cannot build the requested net (guides that do not cross, bad pitch)."""


class ConvergenceError(GscadError):
    """An iterative solver (Newton, dynamic relaxation, optimisation) did not converge."""


class ExportError(GscadError):
    """An output file could not be written; earlier files are left as they were."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped a long computation (the guide search) after it had found something.

    A KeyboardInterrupt (so code that stops on Ctrl-C stops on it too) whose message says what was done
    and written (``gscad`` prints it and exits with 130); ``result`` is what was found so far (a
    SearchResult), or None.
    """

    def __init__(self, message: str, result: object = None) -> None:
        super().__init__(message)
        self.result = result


class MissingExtraError(GscadError, ImportError):
    """An optional dependency is not installed; the message names the extra to install."""

    def __init__(self, package: str, extra: str, purpose: str) -> None:
        super().__init__(
            f"{purpose} needs the optional package '{package}': "
            f"install it with  pip install 'gscad[{extra}]'"
        )
        self.package = package
        self.extra = extra
