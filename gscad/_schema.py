"""The schemas of the JSON files gscad reads, and the one function that reads them.

A schema is a declarative table, field name → :class:`F` (kind, shape, dtype, finiteness, required).
:func:`load` reads a file (bytes → UTF-8 → JSON → schema) and :func:`check` validates a dict; every
failure is an :class:`~gscad.errors.InputError` that names the file and the field
(``grid.json: field 'nodes' must be (29, 27, 3) numbers, got 2268 values``), never a KeyError,
IndexError, UnicodeDecodeError or a NaN that travels on.

Rules, for every format:

- ``format`` (``"gscad.grid/1"``, ...) is written by the writers. A reader accepts the file without it
  (files written before the key existed) and refuses another format or a newer version.
- Unknown keys are refused (a misspelt key would otherwise be silently ignored), missing required keys
  are named.
- Arrays: the nested lists must be numbers of the declared shape; named dimensions (``"n"``) are bound
  by the first field that has them and checked against every later one. ``int`` arrays take JSON
  integers only. Values must be finite unless the field says ``nan=True``; there ``null`` (and a NaN the
  JSON parser let in) is read as NaN, and the reader checks that the NaNs are where they belong (e.g.
  a grid's nodes are NaN exactly where the status code says there is no node).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gscad.errors import GscadError, InputError

__all__ = ["F", "Schema", "load", "read", "check", "parse", "fail", "built"]


@dataclass(frozen=True)
class F:
    """One field. kind: 'array', 'number', 'int', 'str', 'bool', 'dict' (any object), 'record' (an object
    of strings and finite numbers), 'object' (nested ``schema``), 'list' (of ``item``), 'any'.

    shape: array dimensions, ints (fixed), names (bound on first use) or None (free). dtype: 'float' or
    'int'. nan: NaN/null allowed (float arrays). lo, hi: inclusive bound of numbers (hi may be a
    dimension name: exclusive upper bound, for indices). choices: allowed values. nullable: null
    accepted. required: the key must be there. bind: for an int array of fixed length, the dimension
    names its values bind (a grid's 'shape'). length: for a list, its required length (a name or int).
    """

    kind: str
    shape: tuple = ()
    dtype: str = "float"
    nan: bool = False
    lo: float | None = None
    hi: Any = None
    choices: tuple | None = None
    nullable: bool = False
    required: bool = True
    bind: tuple = ()
    schema: "Schema | None" = None
    item: "F | None" = None
    length: Any = None


@dataclass(frozen=True)
class Schema:
    """A JSON object: its ``fields``; ``format`` its tag (None: the object is untagged), ``version``."""

    name: str
    fields: dict
    format: str | None = None
    tag: tuple = ()  # (key, value) of a legacy type tag that must hold when present ("type", "...")
    extra: tuple = field(default_factory=tuple)  # keys tolerated and ignored (e.g. derived totals)


# ---------------------------------------------------------------------------------------------- errors
def fail(where: str, msg: str) -> InputError:
    return InputError(f"{where}: {msg}")


def _field(path: str, name: str | int) -> str:
    if isinstance(name, int):
        return f"{path}[{name}]"
    return f"{path}.{name}" if path else name


# ---------------------------------------------------------------------------------------------- checks
def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _dims(spec: tuple, scope: dict) -> tuple:
    return tuple(scope.get(d, d) if isinstance(d, str) else d for d in spec)


def _shape_text(dims: tuple) -> str:
    parts = ["k" if d is None else str(d) for d in dims]
    return "(" + ", ".join(parts) + (",)" if len(parts) == 1 else ")")


def _array(where: str, name: str, value: Any, f: F, scope: dict) -> np.ndarray:
    want = _dims(f.shape, scope)
    what = "integers" if f.dtype == "int" else "numbers"
    expect = f"field '{name}' must be {_shape_text(want)} {what}"
    if not isinstance(value, list):
        raise fail(where, f"{expect}, got {type(value).__name__}")
    try:
        obj = np.array(value, dtype=object)  # ragged lists give an array of lists, caught below
    except (ValueError, TypeError):
        raise fail(where, f"{expect}, got nested lists of unequal lengths") from None
    flat = obj.ravel()
    types = set(map(type, flat))
    if not types <= {int, float, type(None)}:  # bool is not a number here (numpy would read True as 1.0)
        x = next(x for x in flat if type(x) not in (int, float, type(None)))
        if isinstance(x, list):
            raise fail(where, f"{expect}, got nested lists of unequal lengths")
        raise fail(where, f"{expect}, got {type(x).__name__} {str(x)[:30]!r}")
    if type(None) in types:
        if not f.nan or f.dtype == "int":
            k = [int(i) for i in np.argwhere(obj == None)[0]]  # noqa: E711 - elementwise
            raise fail(where, f"{expect}, got null (a missing number) at {k}")
        obj = obj.copy()
        obj[obj == None] = math.nan  # noqa: E711 - elementwise
    if f.dtype == "int":
        if float in types:
            raise fail(where, f"{expect}, got non-integer values")
        try:
            a = obj.astype(np.int64)
        except OverflowError:
            raise fail(where, f"{expect}, got an integer too large") from None
    else:
        try:
            a = obj.astype(float)
        except OverflowError:
            raise fail(where, f"{expect}, got a number too large") from None
    if a.size == 0 and len(want) > 1 and a.ndim == 1:  # [] for an empty (0, 3) array
        shape = tuple(0 if d is None or isinstance(d, str) else d for d in want)
        if math.prod(shape[1:]) and all(isinstance(d, int) for d in want[1:]):
            a = a.reshape((0,) + shape[1:])
    ok = a.ndim == len(want) and all(d is None or isinstance(d, str) or d == n for d, n in zip(want, a.shape))
    if not ok:
        got = f"{a.size} values" if a.ndim != len(want) else f"shape {_shape_text(a.shape)}"
        raise fail(where, f"{expect}, got {got}")
    for d, n in zip(want, a.shape):
        if isinstance(d, str):
            scope[d] = n
    if f.dtype == "float" and a.size:
        bad = ~np.isfinite(a) if not f.nan else np.isinf(a)
        if bad.any():
            k = tuple(int(x) for x in np.argwhere(bad)[0])
            kind = "NaN/null" if np.isnan(a[k]) else "infinite"
            raise fail(where, f"field '{name}' must be finite numbers, got a {kind} value at {list(k)}")
    _bounds(where, name, a, f, scope)
    if f.bind:
        for d, n in zip(f.bind, a.tolist()):
            scope[d] = int(n)
    return a


def _bounds(where: str, name: str, a: Any, f: F, scope: dict) -> None:
    arr = np.asarray(a, dtype=float)
    vals = arr[np.isfinite(arr)]
    if not vals.size:
        return
    if f.lo is not None and vals.min() < f.lo:
        raise fail(where, f"field '{name}' must be >= {f.lo:g}, got {vals.min():g}")
    if f.hi is not None:
        hi = scope.get(f.hi) if isinstance(f.hi, str) else f.hi
        if hi is not None and (vals.max() >= hi if isinstance(f.hi, str) else vals.max() > hi):
            what = f"< {hi} (the number of {f.hi})" if isinstance(f.hi, str) else f"<= {hi:g}"
            raise fail(where, f"field '{name}' must be {what}, got {vals.max():g}")
    if f.choices is not None and not set(np.unique(vals).tolist()) <= set(f.choices):
        extra = sorted(set(np.unique(vals).tolist()) - set(f.choices))
        raise fail(where, f"field '{name}' values must be among {list(f.choices)}, got {extra[0]:g}")


def _finite_tree(where: str, name: str, value: Any) -> None:
    """Refuse a NaN or infinite number anywhere inside a free-form object or list."""
    if isinstance(value, float) and not math.isfinite(value):
        raise fail(where, f"field '{name}' must be a finite number, got {value}")
    if isinstance(value, dict):
        for key, v in value.items():
            _finite_tree(where, f"{name}.{key}", v)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _finite_tree(where, f"{name}[{i}]", v)


def _value(where: str, name: str, value: Any, f: F, scope: dict) -> Any:
    if value is None:
        if f.nullable:
            return None
        raise fail(where, f"field '{name}' must not be null")
    k = f.kind
    if k == "any":
        return value
    if k == "array":
        return _array(where, name, value, f, scope)
    if k in ("number", "int"):
        if not _number(value) or (k == "int" and not isinstance(value, int)):
            raise fail(where, f"field '{name}' must be {'an integer' if k == 'int' else 'a number'}, "
                              f"got {type(value).__name__} {str(value)[:30]!r}")
        if not math.isfinite(value):
            raise fail(where, f"field '{name}' must be a finite number, got {value}")
        _bounds(where, name, value, f, scope)
        return value
    if k == "str":
        if not isinstance(value, str):
            raise fail(where, f"field '{name}' must be a string, got {type(value).__name__}")
        if f.choices is not None and value not in f.choices:
            raise fail(where, f"field '{name}' must be one of {list(f.choices)}, got {value!r}")
        return value
    if k == "bool":
        if not isinstance(value, bool):
            raise fail(where, f"field '{name}' must be true or false, got {type(value).__name__}")
        return value
    if k in ("dict", "record"):
        if not isinstance(value, dict):
            raise fail(where, f"field '{name}' must be an object, got {type(value).__name__}")
        _finite_tree(where, name, value)  # gscad writes no NaN/inf (JSON has none): one in a free object is damage
        if k == "record":
            for key, v in value.items():
                if not (isinstance(v, str) or (_number(v) and math.isfinite(v))):
                    raise fail(where, f"field '{name}.{key}' must be a finite number or a string, got {v!r}")
        return value
    if k == "object":
        sub = dict(scope)
        out = _object(where, name, value, f.schema, sub)
        scope.update(sub)  # a nested object's dimensions (a trimmed grid's grid shape) are the parent's too
        return out
    if k == "list":
        if not isinstance(value, list):
            raise fail(where, f"field '{name}' must be a list, got {type(value).__name__}")
        if f.length is not None:
            n = scope.get(f.length) if isinstance(f.length, str) else f.length
            if n is not None and len(value) != n:
                raise fail(where, f"field '{name}' must have {n} entries (one per {f.length}), got {len(value)}")
            if isinstance(f.length, str) and n is None:
                scope[f.length] = len(value)
        return [_value(where, f"{name}[{i}]", v, f.item, dict(scope)) for i, v in enumerate(value)]
    raise AssertionError(k)  # pragma: no cover - a schema typo


def _object(where: str, name: str, data: Any, schema: Schema, scope: dict) -> dict:
    label = f"field '{name}'" if name else "the file"
    if not isinstance(data, dict):
        raise fail(where, f"{label} must be a JSON object ({schema.name}), got {type(data).__name__}")
    if schema.format is not None and "format" in data:
        _format(where, data["format"], schema)
    if schema.tag and schema.tag[0] in data and data[schema.tag[0]] != schema.tag[1]:
        raise fail(where, f"{label} must have {schema.tag[0]} {schema.tag[1]!r} ({schema.name}), "
                          f"got {data[schema.tag[0]]!r}")
    known = set(schema.fields) | set(schema.extra) | ({"format"} if schema.format else set()) | set(schema.tag[:1])
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise fail(where, f"unknown key{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(repr(k) for k in unknown)} in {label} ({schema.name}); "
                          f"known keys: {', '.join(sorted(schema.fields))}")
    missing = [k for k, f in schema.fields.items() if f.required and k not in data]
    if missing:
        raise fail(where, f"missing key{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(repr(k) for k in missing)} in {label} ({schema.name})")
    out = {}
    for key, f in schema.fields.items():
        if key in data:
            out[key] = _value(where, _field(name, key), data[key], f, scope)
    return out


def _format(where: str, found: Any, schema: Schema) -> None:
    want = schema.format
    base, _, version = want.rpartition("/")
    if isinstance(found, str) and found.rpartition("/")[0] == base:
        v = found.rpartition("/")[2]
        if v != version:
            raise fail(where, f"format {found!r} is a version this gscad does not read (it reads {want!r}): "
                              "use the gscad that wrote it, or write the file again")
        return
    raise fail(where, f"is not a {schema.name} file (format {found!r}, expected {want!r})")


# ---------------------------------------------------------------------------------------------- entry points
def check(data: Any, schema: Schema, where: str = "") -> dict:
    """Validate a decoded JSON value against ``schema``; the converted fields (arrays as numpy) as a dict.
    ``where`` (the file name) starts every message."""
    return _object(where or schema.name, "", data, schema, {})


def parse(text: bytes | str, where: str) -> Any:
    """Bytes (UTF-8) or text → JSON value; InputError naming ``where`` on any decoding failure."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise fail(where, f"is not UTF-8 text (byte {exc.start}): give the JSON file gscad wrote") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise fail(where, f"is not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}): the file is "
                          "damaged or truncated, write it again") from None
    except RecursionError:
        raise fail(where, "is not valid JSON (nested too deep)") from None


def read(path: str | Path) -> tuple[Any, str]:
    """The decoded JSON of ``path`` and its name for messages."""
    path = Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise fail(where, "does not exist") from None
    except IsADirectoryError:
        raise fail(where, "is a folder, give a JSON file") from None
    except OSError as exc:
        raise fail(where, f"cannot be read ({exc.strerror or exc})") from None
    return parse(raw, where), where


def load(path: str | Path, schema: Schema, build: Callable[[dict], Any] | None = None) -> Any:
    """Read ``path`` and validate it against ``schema``. With ``build`` (raw dict → object) the built
    object is returned, and its InputErrors are prefixed with the file name; else the raw dict."""
    data, where = read(path)
    check(data, schema, where)
    if build is None:
        return data
    try:
        return build(data)
    except InputError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None


# ---------------------------------------------------------------------------------------------- the formats
# Per field: where NaN is allowed and why.
#   grid nodes/uv: NaN (null) where there is no node; the reader checks every node whose status is a
#     valid code (OK, GUIDE) is finite. Everything else (bars, supports, models, cutting lists): finite.
#   model support_tangents: null where the support is pinned (no imposed direction).
#   model support_normals: null where the clamp's section normal is not given (the default frame).
_FIN = dict(kind="number")
_IDX = dict(kind="array", dtype="int")
N_STATUS = 9  # NodeStatus codes 0..8 (gscad.compass.grid)
BRACING_PATTERNS = ("none", "a", "b", "both", "quad-a", "quad-b", "quad-x", "quad-alternate", "quad-checker")

SURFACE = Schema("surface (Surface.to_dict)", {
    "degrees": F("array", (2,), "int", lo=1, hi=25),
    "uknots": F("array", ("nuk",)),
    "vknots": F("array", ("nvk",)),
    "poles": F("array", ("nu", "nv", 3)),
    "weights": F("array", ("nu", "nv"), nullable=True, required=False),
    "version": F("int", choices=(1,), required=False),
}, tag=("type", "bspline_surface"))
# a surface file read by a command (load_surface): the same object, "type" required
SURFACE_FILE = Schema(SURFACE.name, {**SURFACE.fields, "type": F("str", choices=("bspline_surface",))},
                      tag=SURFACE.tag)

GUIDES = Schema("guide curves (GuideCurves.to_dict)", {
    "kind": F("str"), "params": F("dict"), "origin_uv": F("array", (2,)),
})

GRID = Schema("gscad.grid", {
    "shape": F("array", (2,), "int", lo=1, bind=("ni", "nj")),
    "origin": F("array", (2,), "int", lo=0),
    "pitch": F("number", lo=1e-12),
    "locking_angle": F("number", nullable=True, required=False),
    "nodes": F("array", ("ni", "nj", 3), nan=True),
    "uv": F("array", ("ni", "nj", 2), nan=True),
    "status": F("array", ("ni", "nj"), "int", lo=0, hi=N_STATUS - 1),
    "surface": F("object", schema=SURFACE, nullable=True, required=False),
    "guides": F("object", schema=GUIDES, nullable=True, required=False),
    "info": F("dict", nullable=True, required=False),
}, format="gscad.grid/1")

TRIMMED_BAR = Schema("trimmed bar", {
    "family": F("int", choices=(0, 1)),
    "index": F("int", lo=0),
    "nodes": F("array", ("k", 2), "int", lo=0),
    "points": F("array", ("m", 3)),
    "uv": F("array", ("m", 2)),
    "start_kind": F("str", choices=("support", "free")),
    "end_kind": F("str", choices=("support", "free")),
    "start_extra": F("number", lo=0),
    "end_extra": F("number", lo=0),
})

TRIMMED_GRID = Schema("gscad.trimmed_grid", {
    "grid": F("object", schema=GRID),
    "cutting": F("dict", nullable=True, required=False),
    "status": F("array", ("ni", "nj"), "int", lo=0, hi=N_STATUS - 1),
    "bars": F("list", item=F("object", schema=TRIMMED_BAR), length="bars"),
    "supports": F("array", ("s", 3)),
    "support_uv": F("array", ("s", 2)),
    "support_bar": F("array", ("s",), "int", lo=0, hi="bars"),
    "support_end": F("array", ("s",), "int", choices=(0, 1)),
}, format="gscad.trimmed_grid/1")

SECTION = F("record")
MATERIAL = F("record")

CUT_BAR = Schema("cutting-list bar", {
    "name": F("str"), "family": F("int"), "index": F("int"), "layer": F("int"),
    "length": F("number", lo=0), "length_zero": F("number", lo=0),
    "connectors": F("array", ("c",)),
    "crossings": F("list", item=F("any", nullable=True)),
    "connector_nodes": F("array", ("c", 2), "int"),
    "start_kind": F("str", choices=("support", "free")), "end_kind": F("str", choices=("support", "free")),
    "splices": F("array", (None,)), "pieces": F("array", (None,), lo=0),
})

CUTTING_LIST = Schema("gscad.cutting_list", {
    "kind": F("str", choices=("grid", "bracing")),
    "stock": F("number", lo=1e-12), "clearance": F("number", lo=0), "layer_offset": F("number"),
    "section": SECTION, "material": MATERIAL, "connector_mass": F("number", lo=0),
    "bars": F("list", item=F("object", schema=CUT_BAR)),
    "info": F("dict", nullable=True, required=False),
    "totals": F("dict", required=False),
}, format="gscad.cutting_list/1")

BRACE_MEMBER = Schema("bracing member", {
    "name": F("str"), "direction": F("str", choices=("a", "b", "o")),
    "nodes": F("array", (None, 2), "int"),
    "points": F("array", ("m", 3)),
    "axis": F("array", (None, 3)),
    "stations": F("array", (None,)),
    "length_zero": F("number", lo=0, required=False),
    "supports": F("array", (None,), "int", nullable=True, required=False),
    "layer": F("int", required=False),
    "offset": F("number", nullable=True, required=False),
})

BRACING = Schema("gscad.bracing", {
    "members": F("list", item=F("object", schema=BRACE_MEMBER)),
    "pattern": F("str", choices=BRACING_PATTERNS), "offset": F("number"),
    "shape": F("array", (2,), "int", lo=0),
    "info": F("dict", nullable=True, required=False),
}, format="gscad.bracing/1")

STRUCTURAL_MODEL = Schema("gscad.structural_model", {
    "nodes": F("array", ("n", 3)),
    "members": F("list", item=F("array", (None,), "int", lo=0, hi="n"), length="members"),
    "kinds": F("list", item=F("str", choices=("bar", "brace")), length="members"),
    "families": F("array", ("members",), "int", lo=-1),
    "section": SECTION, "brace_section": F("record", nullable=True, required=False), "material": MATERIAL,
    "supports": F("array", ("s",), "int", lo=0, hi="n"),
    "support_kinds": F("list", item=F("str"), length="s"),
    "support_targets": F("array", ("s", 3)),
    "support_tangents": F("array", ("s", 3), nan=True),
    "support_normals": F("array", ("s", 3), nan=True, required=False),
    "support_rotations": F("array", ("s", 3), required=False),
    "support_springs": F("array", ("s", 6), lo=0, required=False),
    "rest_lengths": F("array", (None,), lo=1e-15),
    "reference": F("array", ("n", 3)),
    "crossings": F("array", (None,), "int", lo=0, hi="n"),
    "eccentricity": F("number", required=False),
    "panels": F("array", (None, 4), "int", lo=0, hi="n", required=False),
    "names": F("list", item=F("str"), length="members", nullable=True, required=False),
}, format="gscad.structural_model/1", tag=("type", "StructuralModel"))


NONLINEAR_ROW = Schema("nonlinear response row (gscad.stages.nonlinear_path)", {
    "combination": F("str"), "factor": F("number", lo=0), "converged": F("bool"),
    "max_displacement": F("number", lo=0), "linear_displacement": F("number", lo=0),
})

LIMIT_POINT = Schema("limit point of the imperfect structure (gscad.analysis.imperfection.LimitPoint)", {
    "factor": F("number", lo=0, nullable=True), "cap": F("number", lo=1e-300),
    "beyond": F("number", lo=0, nullable=True), "amplitude": F("number", lo=0), "sign": F("int", choices=(-1, 1)),
    "max_displacement": F("number", lo=0), "node": F("int", lo=0), "steps": F("int", lo=0),
    "newton": F("int", lo=0), "chords": F("int", lo=0), "rtol": F("number", lo=1e-300), "message": F("str"),
    "combination": F("str"), "linear_factor": F("number", nullable=True),
    "mode_factor": F("number", nullable=True),
})

# analysis/nonlinear.json: the nonlinear response of the governing buckling combination at the factors of
# [analysis] nonlinear_factors, and the first limit point with the [analysis] imperfection (null: not run)
NONLINEAR = Schema("gscad.nonlinear", {
    "factors": F("list", item=F("object", schema=NONLINEAR_ROW)),
    "limit_point": F("object", schema=LIMIT_POINT, nullable=True),
}, format="gscad.nonlinear/1")

# the erection (ErectedShape.to_dict: analysis/erected.json); section_forces (e, 2, 6): N, V2, V3, T, M2, M3 at
# the start and end node of every element in its section frame (gscad.analysis.section_frame), N and N·m
ERECTED_SHAPE = Schema("erected shape (ErectedShape.to_dict)", {
    "nodes": F("array", ("n", 3)),
    "elements": F("array", ("e", 2), "int", lo=0, hi="n"),
    "element_member": F("array", ("e",), "int", lo=0),
    "converged": F("bool"), "message": F("str"), "iterations": F("int", lo=0), "residual": F("number", lo=0),
    "tolerance": F("number", lo=0), "resets": F("int", lo=0), "newton_iterations": F("int", lo=0),
    "deviation": F("array", ("n",), lo=0),
    "axial_force": F("array", ("e",)),
    "moment": F("array", ("e", 2), lo=0),
    "stress": F("array", ("e",), lo=0),
    "allowable": F("number", lo=0),
    "utilisation": F("array", ("e",), lo=0),
    "active": F("list", item=F("bool"), length="e"),
    "reactions": F("array", ("n", 3)),
    "external_loads": F("array", ("n", 3)),
    "torque": F("array", ("e",), nullable=True, required=False),
    "directors": F("array", ("e", 3), nullable=True, required=False),
    "section_forces": F("array", ("e", 2, 6), nullable=True, required=False),
    "stable": F("bool", nullable=True, required=False),
    "min_eigenvalue": F("number", nullable=True, required=False),
    "eigenvalue_tolerance": F("number", nullable=True, required=False),
}, tag=("type", "ErectedShape"))


def built(where: str, name: str, make: Callable[[], Any]) -> Any:
    """``make()``; its failure (a value the schema let through but the constructor refuses: a guide
    that does not fit its surface, a tube thicker than its radius) an InputError naming the file and
    the field."""
    try:
        return make()
    except GscadError as exc:  # InputError, or a GeometryError of data that do not fit together
        raise fail(where, f"field '{name}': {exc}") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise fail(where, f"field '{name}' is not usable ({type(exc).__name__}: {exc})") from None
