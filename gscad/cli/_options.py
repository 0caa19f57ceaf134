"""The design file behind the stage commands: every option of ``gscad mesh``, ``fabricate`` and
``analyse`` is a key of the design file (gscad.config), its default the config's, and the command
calls the same stage function as ``gscad run``.

An option left out takes the value of ``--config FILE`` when given, else the DesignConfig default
(shown in the help); an option given overrides it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from gscad.config import DesignConfig
from gscad.errors import InputError

__all__ = ["DEFAULTS", "CONFIG_OPTION", "default", "load_config", "apply", "pairs", "floats", "face_and_units",
           "Stopped"]


class Stopped(Exception):
    """Ctrl-C stopped a command after it wrote what it had found (``gscad.errors.Interrupted``): exit code
    130 and the message on stderr. Not a KeyboardInterrupt, which typer would turn into a silent 130;
    ``gscad.cli.main`` treats it like a usage error (``show()`` then ``exit_code``)."""

    exit_code = 130

    def show(self) -> None:
        typer.echo(f"gscad: {self}", err=True)

#: the design file's defaults: the defaults of every option
DEFAULTS = DesignConfig()


def default(key: str) -> Any:
    """The design-file default of ``table.key`` as the design file writes it (for the help texts)."""
    table, name = key.split(".", 1)
    value = DEFAULTS.to_dict()[table].get(name)
    return "unset" if value is None else value


def help_for(text: str, key: str) -> str:
    """An option's help: ``text`` and where its default comes from."""
    return f"{text} (design file: {key}; default {default(key)})"


def CONFIG_OPTION() -> Any:  # noqa: N802 - used like a constant in the signatures
    return typer.Option(None, "--config", "-c", help="Design file (TOML) whose values replace the defaults; "
                                                     "the options given replace its values.")


def face_and_units(face: Optional[str], units: Optional[str]) -> tuple[Any, Any]:
    """``--face`` and ``--units`` as the design file takes them: a face index (a string of digits) or
    name ('all': every face as one sheet), a unit name or a number of metres per unit."""
    face_value = None if face is None else (int(face) if face.strip().lstrip("-").isdigit() else face)
    try:
        units_value = None if units is None else float(units)
    except ValueError:
        units_value = units
    return face_value, units_value


def load_config(path: Optional[Path]) -> DesignConfig:
    """``--config FILE`` or the defaults."""
    return DesignConfig() if path is None else DesignConfig.from_toml(path)


def apply(cfg: DesignConfig, values: dict[str, tuple[str, Any]]) -> DesignConfig:
    """Set ``{"table.key": ("--option", value)}`` on ``cfg`` where value is not None, then check every
    value; an error names the option as well as the key."""
    given = {key: (opt, v) for key, (opt, v) in values.items() if v is not None}
    try:
        for key, (_, value) in given.items():
            table, name = key.split(".", 1)
            setattr(getattr(cfg, table), name, value)
        cfg.check()
    except InputError as exc:
        text = str(exc)
        opts = [opt for key, (opt, _) in given.items() if key in text]
        raise InputError(text + (f" (option {opts[0]})" if opts else "")) from None
    return cfg


def pairs(text: str, option: str) -> dict[str, str]:
    """``key=value[,key=value]`` → dict (keys lower case)."""
    out = {}
    for item in text.split(","):
        if "=" not in item:
            raise InputError(f"{option} {text!r} must read key=value[,key=value], e.g. {option} sk=0.45 "
                             f"(or {option} none)")
        k, v = item.split("=", 1)
        out[k.strip().lower()] = v.strip()
    return out


def floats(text: str, option: str, count: int | None = None) -> list[float]:
    """``"a,b,..."`` → floats (``count`` of them when given)."""
    try:
        vals = [float(p) for p in text.split(",") if p.strip()]
        if count is not None and len(vals) != count:
            raise ValueError
    except ValueError:
        what = f"{count} numbers" if count else "numbers"
        raise InputError(f"{option} {text!r} must be {what} separated by commas") from None
    return vals
