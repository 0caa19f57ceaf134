"""The ``gscad`` command. Each stage adds its sub-commands from its own module in this package.

Errors of gscad end the command with exit code 2 and a one-line reason; nothing else is printed
unless ``--verbose`` is given. Ctrl-C ends it with exit code 130 ("gscad: interrupted…", with what was
written when the guide search was stopped); SIGTERM and SIGHUP end it with 128 + the signal number,
after the temporary files of the writes under way are removed (gscad._files.handle_signals).
"""

from __future__ import annotations

import logging
import sys

import typer

from gscad import __version__
from gscad.errors import GscadError

# --help of a group not given: False, not typer's None, which it would check with pydantic (0.3 s of start-up)
_UNSET_HELP = {"help": False, "surface": {"help": False}}
app = typer.Typer(name="gscad", help="From freeform shape to elastic gridshell.", no_args_is_help=True,
                  add_completion=False, pretty_exceptions_enable=False,
                  context_settings={"default_map": _UNSET_HELP})


def _version(value: bool) -> None:
    if value:
        typer.echo(f"gscad {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Log what each stage does."),
) -> None:
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(message)s")


def _register() -> None:
    """Attach the stages' sub-commands, in the order of the flow (each module defines ``register(app)``)."""
    from gscad.cli import analyse, demo, fabricate, mesh, search, surface

    for stage in (demo, surface, mesh, search, fabricate, analyse):
        stage.register(app)


_register()


@app.command("warm-up")
def _warm_up() -> None:
    """Compile the numba kernels once after an install; later runs load them from the cache."""
    import time

    from gscad._kernels import warm_up

    start = time.perf_counter()
    for kernel, (folder, hits, misses) in warm_up().items():
        typer.echo(f"{kernel}: {misses} compiled, {hits} loaded from the cache; cache folder {folder}")
    typer.echo(f"kernels ready in {time.perf_counter() - start:.1f} s")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    from gscad._files import Terminated, handle_signals

    try:
        with handle_signals():
            rc = app(args=argv, standalone_mode=False)
    except GscadError as exc:
        typer.echo(f"gscad: error: {exc}", err=True)
        return 2
    except Terminated as exc:  # SIGTERM/SIGHUP: the finally blocks have removed the temporary files
        typer.echo(f"gscad: terminated by {exc.signal}", err=True)
        return exc.code
    except typer.Exit as exc:
        return exc.exit_code
    except (typer.Abort, KeyboardInterrupt) as exc:  # click turns Ctrl-C into Abort (from the interrupt)
        cause = exc if isinstance(exc, KeyboardInterrupt) else (exc.__cause__ or exc.__context__)
        text = (str(cause) or "interrupted") if isinstance(cause, KeyboardInterrupt) else "aborted"
        typer.echo(f"gscad: {text}", err=True)
        return 130
    except Exception as exc:
        show = getattr(exc, "show", None)
        if callable(show) and isinstance(getattr(exc, "exit_code", None), int):  # usage errors (click)
            show()
            return exc.exit_code
        raise
    if rc == 130:  # typer turns a KeyboardInterrupt (Ctrl-C) into a silent exit code 130
        typer.echo("gscad: interrupted", err=True)
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
