"""Oasys GSA 10.x text files (.gwa): writer of the (erected) model and a strict reader.

Every record the writer emits and the reader accepts is described once, in :data:`RECORDS` (keyword ->
field list with the type and range of each field): :func:`gwa_text` formats its lines through the
table (a value out of its range raises ExportError before a file is written) and :func:`read` parses
and checks every line against the same table, so the two cannot drift.

Layouts (research/gsa_eurocode.md part A, from GSA-written files and GSA's own writers/parsers):
TITLE.1, UNIT_DATA.1, MAT_ANAL.1 (MAT_ELAS_ISO, 6 parameters; MAT_ELAS_ORTHO, 14 parameters:
``Ex Ey Ez nuxy nuyz nuzx rho alphax alphay alphaz Gxy Gyz Gzx damp`` then the two zeros GSA 10.1
writes, as in Speckle's GSA 10.1 parser ``specklesystems/speckle-sharp``
``ConnectorGSA/GSAProxy/GwaParsers/Materials/Advanced/GsaMatAnalParser.cs`` and BHoM
``GSA_Toolkit`` ``GSA_Adapter/Convert/ToGsa/Properties/Material.cs``), PROP_SEC.3, NODE.3, EL.4,
LIST.1, LOAD_TITLE.2, LOAD_GRAVITY.3, LOAD_NODE.2, TASK.2, ANAL.1, COMBINATION.1, END, and for the
supports AXIS.1 (``num name CART Ox Oy Oz Xx Xy Xz XYx XYy XYz``) and PROP_SPR.4 (``num name colour GENERAL``
then ``curve stiffness`` for x y z xx yy zz, then the damping ratio), with NODE.3's optional ``axis
mesh_size spring`` fields after the restraint (the layouts of Speckle's ``GsaAxisParser.cs``,
``GsaPropSprParser.cs`` and ``GsaNodeParser.cs``, same repository ``ConnectorGSA/GSAProxy/GwaParsers``). Values in SI
units (N, m, kg, Pa; a .gwa file is always SI, UNIT_DATA only sets GSA's display units, written SI
too), tab separated, one record a line, numbers written as Python's shortest round-trip repr, so a
file reads back bit for bit and the same model always gives the same bytes. Written atomically.

Materials: an isotropic record when nu = E/2G - 1 lies in [0, 0.5) (steel), else (GFRP: 25 GPa /
3.5 GPa gives nu = 2.57, timber) the transversely isotropic orthotropic record with the element x
axis (the fibres, along the bar) as the axis of symmetry: Ex = E, Gxy = Gzx = G (the moduli a beam
element uses for bending, shear and torsion), Ey = Ez = E_T, nuxy = nu_LT (strain y / strain x under
stress x), nuyz = nu_TT, nuzx = nu_LT E_T / E (strain x / strain z under stress z, the reciprocal
relation), Gyz = E_T / (2 (1 + nu_TT)). The transverse values do not enter a beam element's
stiffness; they make the record a complete, positive-definite material: by default
:data:`TRANSVERSE` (E_T = E/3, nu 0.3, the order of pultruded GFRP), ``transverse=`` for the
project's. The reader checks 0 <= nu < 0.5 and G = E / (2 (1 + nu)) of an isotropic record, and an
orthotropic compliance positive definite whichever way GSA reads nuzx (above, or as nuxz).

Element local axes (GSA 10 "1D element axes"): x from the first node to the second; by default z in
the vertical plane through a non-vertical element, pointing up (y = z × x), and y = global Y for a
vertical one; the orientation angle (degrees) turns y and z about x (right hand). The writer gives
every bar the angle that puts its local z on the section's n axis (the surface normal side, depth of
a rectangle ``STD R d b``: GSA's Iyy = b d³/12 is the normal bending I_n): the erected shape's
material directors when the run had torsion, else the surface normal of the nodes (the tributary
area vectors of :func:`gscad.analysis.loads.tributary`). An element counts as vertical when its plan
length is under :data:`VERTICAL_TOL` of its length [unverified against GSA's own tolerance setting].

Supports (gscad.analysis.model.Support): a node's restraint holds the DOFs the support holds rigidly; a
spring frees its DOF and puts a PROP_SPR.4 stiffness on it (GSA applies node springs and restraints in
the node's axis). A clamp with a given frame (a section normal, a tilt or rotational springs) gets its
own AXIS.1: x along the clamp tangent (away from the support, tilted, in the model's geometry), y on
the section's n axis (turned by the imposed rotation about the tangent), z = x × y; its rotational
springs (k_t, k_n, k_g) are then the xx, yy, zz stiffnesses. Other supports are written in global axes.

The GSA model is the frame of gscad.analysis.frame: with an eccentricity e > 0 each crossing is two
nodes joined by a connector element released in torsion (the swivel coupler); bracing members are
released in bending at both ends and in torsion at one (``RLS FFFFRR FFFRRR``), the releases of the
frame as built. With e = 0 GSA has no way to let two members rotate independently at a shared node
without extra records this writer does not emit, so the crossings are written rigid (a comment in
the file says so).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gscad._files import write_text
from gscad.analysis import frame as fr
from gscad.analysis.loads import LoadSet, tributary
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape, self_weight_forces
from gscad.errors import ExportError, InputError
from gscad.materials import Material, Section

__all__ = ["write", "read", "GwaFile", "validate_section_description", "gwa_text", "RECORDS", "TRANSVERSE",
           "material_values", "gsa_default_axes", "VERTICAL_TOL"]

log = logging.getLogger(__name__)

_SECTION_RE = re.compile(r"STD (CHS|R|RHS)(\((mm|cm|m)\))?((?: [0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?)+)")
_TASK = ("TASK.2\t1\tStatic\t0\tGSS\tSTATIC\t1\t0\t128\tSELF\tnone\tnone\tDRCMEFNSBUT*\tNONE\tFATAL\tNONE\tNONE\t"
         "RAFT_LO\tRESID_NO\t0\t1\t0\t1000000")
_DOFS = ("x", "y", "z", "xx", "yy", "zz")
#: transverse values of the orthotropic record: E_T / E, nu_LT, nu_TT (see the module notes)
TRANSVERSE = (1.0 / 3.0, 0.3, 0.3)
#: an element whose plan length is under this fraction of its length is vertical (GSA default axes)
VERTICAL_TOL = 1e-3
#: SI display units written to UNIT_DATA.1, and the other units the reader knows: quantity -> {unit: factor from SI}
_UNITS = {"FORCE": {"N": 1.0, "kN": 1e-3}, "LENGTH": {"m": 1.0, "mm": 1e3}, "DISP": {"m": 1.0, "mm": 1e3},
          "SECTION": {"m": 1.0, "cm": 1e2, "mm": 1e3}, "MASS": {"kg": 1.0, "t": 1e-3}, "TIME": {"s": 1.0},
          "TEMP": {"°C": 1.0}, "STRESS": {"Pa": 1.0, "N/mm²": 1e-6}, "ACCEL": {"m/s²": 1.0}}
_SI = {"FORCE": "N", "LENGTH": "m", "DISP": "m", "SECTION": "m", "MASS": "kg", "TIME": "s", "TEMP": "°C",
       "STRESS": "Pa", "ACCEL": "m/s²"}
_LOAD_TYPES = ("LC_PERM_SELF", "LC_PERM_SOIL", "LC_PERM_EQUIV", "LC_PRESTRESS", "LC_VAR_IMP", "LC_VAR_ROOF",
               "LC_VAR_WIND", "LC_VAR_SNOW", "LC_VAR_RAIN", "LC_VAR_TEMP", "LC_VAR_EQUIV", "LC_ACCIDENTAL",
               "LC_EQE_ACC", "LC_UNDEF")


def validate_section_description(desc: str) -> str:
    """Check a GSA section string (``STD CHS D t``, ``STD R d b``, ``STD RHS d b tw tf``, mm by default).

    GSA silently accepts a bad string (and analyses a section with no properties), so a string that
    does not parse, has the wrong number of dimensions or impossible ones raises ExportError.
    """
    m = _SECTION_RE.fullmatch(desc)
    if not m:
        raise ExportError(f"section description {desc!r} is not a GSA 'STD CHS|R|RHS' string")
    shape = m.group(1)
    dims = [float(v) for v in m.group(4).split()]
    need = {"CHS": 2, "R": 2, "RHS": 4}[shape]
    if len(dims) != need or any(not (d > 0 and math.isfinite(d)) for d in dims):
        raise ExportError(f"section description {desc!r} needs {need} positive dimensions")
    if shape == "CHS" and not dims[1] < dims[0] / 2:
        raise ExportError(f"section description {desc!r}: the wall must be thinner than the radius")
    return desc


def _num(v: float) -> str:
    v = float(v)
    if not math.isfinite(v):
        raise ExportError("a non-finite number cannot be written to a GWA file")
    if v == 0:
        return "0"
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


# ------------------------------------------------------------------------------------ the record table
class _Field:
    """One field of a record: ``value`` checks a Python value and returns it typed (ValueError saying
    what is wrong), ``text`` writes a typed value, ``parse`` reads the file's text (the same check)."""

    def __init__(self, name: str):
        self.name = name

    def value(self, v: Any) -> Any:
        return self.parse(str(v))

    def text(self, v: Any) -> str:
        return str(v)

    def parse(self, text: str) -> Any:
        raise NotImplementedError


class _Int(_Field):
    def __init__(self, name: str, lo: int = 1):
        super().__init__(name)
        self.lo = lo

    def value(self, v: Any) -> int:
        if isinstance(v, bool) or int(v) != v:
            raise ValueError(f"{self.name} {v!r} is not an integer")
        v = int(v)
        if v < self.lo:
            raise ValueError(f"{self.name} {v} must be >= {self.lo}")
        return v

    def parse(self, text: str) -> int:
        if not re.fullmatch(r"-?[0-9]+", text):
            raise ValueError(f"{self.name} {text!r} is not an integer")
        return self.value(int(text))


_NUMBER = re.compile(r"-?[0-9]+(?:\.[0-9]*)?(?:e[-+]?[0-9]+)?")


class _Num(_Field):
    """A finite number in [lo, hi] (``lo_open`` / ``hi_open``: the end excluded)."""

    def __init__(self, name: str, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
                 hi_open: bool = False):
        super().__init__(name)
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open

    def value(self, v: Any) -> float:
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"{self.name} {v!r} is not finite")
        if (v <= self.lo if self.lo_open else v < self.lo) or (v >= self.hi if self.hi_open else v > self.hi):
            lo = "(" if self.lo_open else "["
            hi = ")" if self.hi_open else "]"
            raise ValueError(f"{self.name} = {v:g} is outside {lo}{self.lo:g}, {self.hi:g}{hi}")
        return v

    def text(self, v: float) -> str:
        return _num(v)

    def parse(self, text: str) -> float:
        if not _NUMBER.fullmatch(text):
            raise ValueError(f"{self.name} {text!r} is not a number")
        return self.value(float(text))


class _Text(_Field):
    def parse(self, text: str) -> str:
        if "\t" in text or "\n" in text or "\r" in text or "!" in text:
            raise ValueError(f"{self.name} {text!r} must not hold a tab, a line break or '!'")
        return text


class _Const(_Field):
    def __init__(self, name: str, value: str):
        super().__init__(name)
        self.const = value

    def parse(self, text: str) -> str:
        if text != self.const:
            raise ValueError(f"{self.name} must be {self.const!r}, not {text!r}")
        return text


class _Enum(_Field):
    def __init__(self, name: str, *choices: str):
        super().__init__(name)
        self.choices = choices

    def parse(self, text: str) -> str:
        if text not in self.choices:
            raise ValueError(f"{self.name} {text!r} must be one of {', '.join(self.choices)}")
        return text


class _Pattern(_Field):
    def __init__(self, name: str, pattern: str, what: str):
        super().__init__(name)
        self.re, self.what = re.compile(pattern), what

    def parse(self, text: str) -> str:
        if not self.re.fullmatch(text):
            raise ValueError(f"{self.name} {text!r} is not {self.what}")
        return text


class _SectionDesc(_Field):
    def parse(self, text: str) -> str:
        try:
            return validate_section_description(text)
        except ExportError as exc:
            raise ValueError(str(exc)) from None


_LIST = r"all|none|[0-9]+(?: to [0-9]+)?(?: [0-9]+(?: to [0-9]+)?)*"


@dataclass(frozen=True)
class _Record:
    """A record layout: its fields after the keyword, how many trailing ones may be left out, and a
    check of the parsed values together (returns a message or None)."""

    fields: tuple
    optional: int = 0
    check: Callable[[dict], str | None] | None = None


@dataclass(frozen=True)
class _Variants:
    """A keyword with several layouts chosen by the value of field ``at`` (1-based like the file)."""

    at: int
    records: dict


def _check_iso(v: dict) -> str | None:
    g = v["E"] / (2.0 * (1.0 + v["nu"]))
    if abs(g - v["G"]) > 1e-9 * v["G"]:
        return (f"isotropic material: G = {v['G']:g} Pa is not E / (2 (1 + nu)) = {g:g} Pa; write an "
                "orthotropic record (MAT_ELAS_ORTHO) for independent E and G")
    return None


def _compliance_pd(E: tuple, nu_xy: float, nu_yz: float, S_zx: float) -> bool:
    Ex, Ey, Ez = E
    S = np.array([[1 / Ex, -nu_xy / Ex, S_zx], [-nu_xy / Ex, 1 / Ey, -nu_yz / Ey], [S_zx, -nu_yz / Ey, 1 / Ez]])
    return bool(np.all(np.linalg.eigvalsh(S) > 0))


def _check_ortho(v: dict) -> str | None:
    E = (v["Ex"], v["Ey"], v["Ez"])
    # nuzx read as strain x / strain z under stress z (S_xz = -nuzx / Ez), or as nuxz (S_xz = -nuzx / Ex)
    if not (_compliance_pd(E, v["nuxy"], v["nuyz"], -v["nuzx"] / v["Ez"])
            and _compliance_pd(E, v["nuxy"], v["nuyz"], -v["nuzx"] / v["Ex"])):
        return (f"orthotropic material: the Poisson ratios {v['nuxy']:g}, {v['nuyz']:g}, {v['nuzx']:g} with "
                f"E = {E} Pa give a compliance that is not positive definite")
    return None


def _check_units(v: dict) -> str | None:
    units = _UNITS[v["quantity"]]
    if v["unit"] not in units:
        return f"{v['quantity']} unit {v['unit']!r} must be one of {', '.join(units)}"
    if abs(v["factor"] - units[v["unit"]]) > 1e-12 * units[v["unit"]]:
        return f"{v['quantity']} in {v['unit']}: the factor from SI is {units[v['unit']]:g}, not {v['factor']:g}"
    return None


def _check_releases(v: dict) -> str | None:
    for d in range(4):  # axial, both shears, torsion: released at both ends = a mechanism
        if v["rls_1"][d] == "R" and v["rls_2"][d] == "R":
            return f"DOF {('x', 'y', 'z', 'xx')[d]} released at both ends (a mechanism)"
    return None


def _check_axis(v: dict) -> str | None:
    x = np.array([v["x_x"], v["x_y"], v["x_z"]])
    xy = np.array([v["xy_x"], v["xy_y"], v["xy_z"]])
    if not np.linalg.norm(np.cross(x, xy)) > 1e-9 * np.linalg.norm(x) * np.linalg.norm(xy):
        return "the x direction and the xy-plane direction are zero or parallel: they must span a plane"
    return None


def _check_spring(v: dict) -> str | None:
    if not any(v[f"k_{d}"] > 0 for d in _DOFS):
        return "a spring property needs at least one stiffness > 0"
    return None


def _check_anal(v: dict) -> str | None:
    for t in v["desc"].split(" + "):
        if not re.fullmatch(r"(-?[0-9.]+(?:e[-+]?[0-9]+)?)?L[0-9]+", t):
            return f"bad analysis description term {t!r}"
    return None


_COMMON_EL = (_Int("num"), _Text("name"), _Const("colour", "NO_RGB"), _Enum("type", "BEAM"), _Int("prop"),
              _Int("group", 0), _Int("node_1"), _Int("node_2"), _Const("orient_node", "0"),
              _Num("orient_angle", -180.0, 180.0))
_OFFSETS = (_Const("off_x1", "0"), _Const("off_x2", "0"), _Const("off_y", "0"), _Const("off_z", "0"))
_MAT_HEAD = (_Int("num"),)
_MAT_TAIL = (_Num("damp", 0.0, 1.0, hi_open=True), _Const("u1", "0"), _Const("u2", "0"))

#: every record the writer emits and the reader accepts: keyword -> layout (the fields after the keyword)
RECORDS: dict[str, _Record | _Variants] = {
    "TITLE.1": _Record((_Text("title"), _Text("subtitle"), _Text("calc"), _Text("job"), _Text("initials")),
                       optional=4),
    "UNIT_DATA.1": _Record((_Enum("quantity", *_UNITS), _Text("unit"), _Num("factor", 0.0, lo_open=True)),
                           check=_check_units),
    "MAT_ANAL.1": _Variants(2, {
        "MAT_ELAS_ISO": _Record(_MAT_HEAD + (
            _Const("model", "MAT_ELAS_ISO"), _Text("name"), _Const("colour", "NO_RGB"), _Const("params", "6"),
            _Num("E", 0.0, lo_open=True), _Num("nu", 0.0, 0.5, hi_open=True), _Num("rho", 0.0, lo_open=True),
            _Num("alpha", 0.0), _Num("G", 0.0, lo_open=True)) + _MAT_TAIL, check=_check_iso),
        "MAT_ELAS_ORTHO": _Record(_MAT_HEAD + (
            _Const("model", "MAT_ELAS_ORTHO"), _Text("name"), _Const("colour", "NO_RGB"), _Const("params", "14"),
            _Num("Ex", 0.0, lo_open=True), _Num("Ey", 0.0, lo_open=True), _Num("Ez", 0.0, lo_open=True),
            _Num("nuxy", -1.0, 1.0, True, True), _Num("nuyz", -1.0, 1.0, True, True),
            _Num("nuzx", -1.0, 1.0, True, True), _Num("rho", 0.0, lo_open=True),
            _Num("alphax", 0.0), _Num("alphay", 0.0), _Num("alphaz", 0.0),
            _Num("Gxy", 0.0, lo_open=True), _Num("Gyz", 0.0, lo_open=True), _Num("Gzx", 0.0, lo_open=True))
            + _MAT_TAIL, check=_check_ortho),
    }),
    "PROP_SEC.3": _Record((_Int("num"), _Text("name"), _Const("colour", "NO_RGB"), _Const("mat", "GENERIC"),
                           _Const("grade", "0"), _Int("anal"), _SectionDesc("desc"), _Const("cost", "0"),
                           _Const("ref_point", "CENTROID"), _Const("off_y", "0"), _Const("off_z", "0"))),
    "NODE.3": _Record((_Int("num"), _Text("name"), _Const("colour", "NO_RGB"), _Num("x"), _Num("y"), _Num("z"),
                       _Pattern("restraint", r"free|fix|(?=.)x?y?z?(xx)?(yy)?(zz)?", "a restraint code "
                                "(free, fix or x y z xx yy zz in that order, e.g. xyz)"),
                       _Pattern("axis", r"GLOBAL|[1-9][0-9]*", "GLOBAL or an AXIS.1 number"),
                       _Const("mesh_size", "0"), _Int("spring")), optional=4),
    "AXIS.1": _Record((_Int("num"), _Text("name"), _Const("type", "CART"), _Num("ox"), _Num("oy"), _Num("oz"),
                       _Num("x_x"), _Num("x_y"), _Num("x_z"), _Num("xy_x"), _Num("xy_y"), _Num("xy_z")),
                      check=_check_axis),
    "PROP_SPR.4": _Record((_Int("num"), _Text("name"), _Const("colour", "NO_RGB"), _Const("type", "GENERAL"))
                          + tuple(f for d in _DOFS for f in (_Const(f"curve_{d}", "0"), _Num(f"k_{d}", 0.0)))
                          + (_Num("damping", 0.0, 1.0),), check=_check_spring),
    "EL.4": _Variants(11, {
        "NO_RLS": _Record(_COMMON_EL + (_Const("releases", "NO_RLS"),) + _OFFSETS),
        "RLS": _Record(_COMMON_EL + (_Const("releases", "RLS"), _Pattern("rls_1", "[FR]{6}", "6 of F|R"),
                                     _Pattern("rls_2", "[FR]{6}", "6 of F|R")) + _OFFSETS, check=_check_releases),
    }),
    "LIST.1": _Record((_Int("num"), _Text("name"), _Enum("type", "NODE", "ELEMENT"),
                       _Pattern("list", _LIST, "a GSA list (numbers, 'a to b', all, none)"))),
    "LOAD_TITLE.2": _Record((_Int("case"), _Text("title"), _Enum("type", *_LOAD_TYPES), _Const("source", "1"),
                             _Const("category", "~"), _Const("dir", "NONE"), _Const("include", "INC_BOTH"),
                             _Text("bridge")), optional=1),
    "LOAD_GRAVITY.3": _Record((_Text("name"), _Pattern("elements", _LIST, "a GSA list"),
                               _Pattern("nodes", _LIST, "a GSA list"), _Int("case"), _Num("gx"), _Num("gy"),
                               _Num("gz"))),
    "LOAD_NODE.2": _Record((_Text("name"), _Pattern("nodes", _LIST, "a GSA list"), _Int("case"),
                            _Const("axis", "GLOBAL"), _Enum("dir", "X", "Y", "Z"), _Num("value"))),
    "TASK.2": _Record((_Int("num"),) + tuple(_Const(f"field_{i}", v) for i, v in enumerate(_TASK.split("\t")[2:],
                                                                                          start=2))),
    "ANAL.1": _Record((_Int("case"), _Text("name"), _Int("task"), _Text("desc")), check=_check_anal),
    "COMBINATION.1": _Record((_Int("case"), _Text("name"),
                              _Pattern("desc", r"A[0-9]+(?: or A[0-9]+)*", "an envelope 'A1 or A2 ...'"),
                              _Text("bridge"), _Text("note")), optional=2),
    "END": _Record(()),
}


def _layout(key: str, values: dict) -> _Record:
    spec = RECORDS[key]
    if isinstance(spec, _Variants):
        disc = spec.records[next(iter(spec.records))].fields[spec.at - 1].name
        spec = spec.records[values[disc]]
    return spec


def _line(key: str, **values: Any) -> str:
    """One record: the values by field name (constants may be left out), checked against RECORDS."""
    spec = _layout(key, values)
    out, typed = [key], {}
    n_req = len(spec.fields) - spec.optional
    for i, f in enumerate(spec.fields):
        v = values.pop(f.name, None)
        if v is None:
            if f.__class__ is _Const:
                typed[f.name] = f.const
                out.append(f.const)
                continue
            if i >= n_req:
                break
            raise ExportError(f"{key} needs {f.name}")
        try:
            typed[f.name] = t = f.value(v)
        except ValueError as exc:
            raise ExportError(f"{key}: {exc}") from None
        out.append(f.text(t))
    if values:
        raise ExportError(f"{key} has no field(s) {', '.join(values)}")
    msg = spec.check(typed) if spec.check is not None and len(typed) == len(spec.fields) else None
    if msg:
        raise ExportError(f"{key}: {msg}")
    return "\t".join(out)


def _parse(key: str, f: list[str], ln: int) -> dict:
    """The typed values of one line's fields ``f`` (after the keyword), checked against RECORDS."""
    spec = RECORDS.get(key)
    if spec is None:
        raise InputError(f"line {ln}: unknown or unsupported record {key!r}")
    if isinstance(spec, _Variants):
        disc = f[spec.at - 1] if len(f) >= spec.at else ""
        if disc not in spec.records:
            raise InputError(f"line {ln}: {key} field {spec.at} {disc!r} must be one of {', '.join(spec.records)}")
        spec = spec.records[disc]
    lo, hi = len(spec.fields) - spec.optional, len(spec.fields)
    if not lo <= len(f) <= hi:
        raise InputError(f"line {ln}: {key} has {len(f)} fields after the keyword, expected {lo}"
                         + (f"..{hi}" if hi != lo else ""))
    out = {}
    for fld, text in zip(spec.fields, f):
        try:
            out[fld.name] = fld.parse(text)
        except ValueError as exc:
            raise InputError(f"line {ln}: {key}: {exc}") from None
    msg = spec.check(out) if spec.check is not None and len(out) == len(spec.fields) else None
    if msg:
        raise InputError(f"line {ln}: {key}: {msg}")
    return out


# ------------------------------------------------------------------------------------------- writer
def material_values(mat: Material, transverse: tuple[float, float, float] = TRANSVERSE) -> dict:
    """The MAT_ANAL.1 fields of ``mat``: isotropic when nu = E/2G - 1 is in [0, 0.5), else the
    transversely isotropic orthotropic record (module notes); ``transverse`` = (E_T / E, nu_LT, nu_TT)."""
    nu = mat.E / (2.0 * mat.G) - 1.0
    head = {"name": _clean(mat.name), "rho": mat.density, "damp": 0.0}
    if 0.0 <= nu < 0.5:
        return {**head, "model": "MAT_ELAS_ISO", "E": mat.E, "nu": nu, "alpha": 0.0, "G": mat.G}
    ratio, nu_lt, nu_tt = (float(t) for t in transverse)
    if not (ratio > 0 and -1 < nu_lt < 1 and -1 < nu_tt < 1):
        raise InputError(f"transverse = {transverse!r} must be (E_T / E > 0, nu_LT, nu_TT in (-1, 1))")
    ET = ratio * mat.E
    return {**head, "model": "MAT_ELAS_ORTHO", "Ex": mat.E, "Ey": ET, "Ez": ET, "nuxy": nu_lt, "nuyz": nu_tt,
            "nuzx": nu_lt * ET / mat.E, "alphax": 0.0, "alphay": 0.0, "alphaz": 0.0, "Gxy": mat.G,
            "Gyz": ET / (2.0 * (1.0 + nu_tt)), "Gzx": mat.G}


def gsa_default_axes(ex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GSA's default local y and z axes (each (m, 3)) of elements along the unit vectors ``ex`` (m, 3)."""
    ex = np.atleast_2d(np.asarray(ex, dtype=float))
    vertical = np.hypot(ex[:, 0], ex[:, 1]) < VERTICAL_TOL
    Z = np.array([0.0, 0.0, 1.0])
    ez = Z - ex[:, 2:3] * ex
    ez[vertical] = 1.0  # placeholder, replaced below
    ez /= np.linalg.norm(ez, axis=1)[:, None]
    ey = np.cross(ez, ex)
    ey[vertical] = [0.0, 1.0, 0.0]
    ez[vertical] = np.cross(ex[vertical], ey[vertical])
    return ey, ez


def _orientation(x: np.ndarray, elements: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(E,) orientation angles, degrees, that turn GSA's default local z of each element towards
    ``target`` (E, 3) (0 where the target is missing or along the element)."""
    d = x[elements[:, 1]] - x[elements[:, 0]]
    ex = d / np.linalg.norm(d, axis=1)[:, None]
    ey0, ez0 = gsa_default_axes(ex)
    ez = target - np.einsum("ij,ij->i", target, ex)[:, None] * ex
    nz = np.linalg.norm(ez, axis=1)
    ok = nz > 1e-9 * np.maximum(np.linalg.norm(target, axis=1), 1e-300)
    ez[ok] /= nz[ok, None]
    ey = np.cross(ez, ex)
    ang = np.degrees(np.arctan2(np.einsum("ij,ij->i", ey, ez0), np.einsum("ij,ij->i", ey, ey0)))
    return np.where(ok, ang, 0.0)


def _section_axes(model: StructuralModel, nodes: np.ndarray, erected: ErectedShape | None) -> np.ndarray:
    """(e, 3) the n axis of every model element's section: the erected directors (torsion run), else
    the mean surface normal of its end nodes."""
    av, _ = tributary(model, nodes)
    nrm = av / np.maximum(np.linalg.norm(av, axis=1), 1e-300)[:, None]
    n_axis = nrm[model.elements[:, 0]] + nrm[model.elements[:, 1]]
    if erected is not None and erected.torsion and erected.directors.shape == n_axis.shape:
        have = np.linalg.norm(erected.directors, axis=1) > 0
        n_axis[have] = erected.directors[have]
    return n_axis


def _support_records(model: StructuralModel, n_frame: int, node_of: np.ndarray):
    """The supports as GSA records: (n_frame, 6) restraint flags in each node's axis, {frame node: AXIS
    number}, {frame node: PROP_SPR number}, the axes [(origin, x, xy) (3,) each], the spring stiffnesses
    [(6,) in the node's axis]. A split crossing's second node (eccentricity) shares its support's
    restraint and axis; the spring goes on the model node only."""
    from gscad.analysis._twist import _rotate, clamp_frames

    restr = model.rigid_restraints()
    flags = np.zeros((n_frame, 6), dtype=bool)
    axis_of: dict[int, int] = {}
    spring_of: dict[int, int] = {}
    axes: list = []
    springs: list = []
    ksp = model.support_springs
    framed = [s for s in range(len(model.supports))
              if np.all(np.isfinite(model.support_normals[s])) or np.any(model.support_rotations[s] != 0)
              or np.any(ksp[s, 3:] > 0)]
    frm = {}
    if framed:
        el, ct = [], []
        for s in framed:
            node = model.supports[s]
            j = int(np.flatnonzero((model.elements == node).any(axis=1))[0])
            t = model.support_tangents[s]
            if not np.all(np.isfinite(t)):
                other = model.elements[j, 1] if model.elements[j, 0] == node else model.elements[j, 0]
                t = model.nodes[other] - model.nodes[node]
            el.append(j)
            ct.append(t / np.linalg.norm(t))
        E = model.n_elements
        F = clamp_frames(model, np.array(framed), np.array(el), np.array(ct), model.elements[:, 0],
                         model.elements[:, 1], np.arange(E))
        for k, s in enumerate(framed):
            t, nv = F[k, 0], F[k, 1]
            nv = _rotate(nv[None], t[None], np.array([model.support_rotations[s, 0]]))[0]
            frm[s] = (t, nv)
    for s, node in enumerate(model.supports):
        code = restr[node].copy()
        stiff = np.zeros(6)
        stiff[:3] = ksp[s, :3]
        if s in frm:
            where = f"support {s} (node {int(node)})"
            if len(set(code[:3].tolist())) > 1 or len(set(ksp[s, :3].tolist())) > 1:
                raise ExportError(f"{where}: GSA applies node restraints and springs in the node's axis; a clamp "
                                  "with its own frame must hold x, y and z alike (all rigid, or one spring "
                                  "stiffness on all three)")
            stiff[3:] = ksp[s, 3:]
            code[3:] &= ~(stiff[3:] > 0)
            t, nv = frm[s]
            axes.append((model.nodes[node], t, nv))
            for i in np.r_[node, np.flatnonzero(node_of == node)]:
                axis_of[int(i)] = len(axes)
        for i in np.r_[node, np.flatnonzero(node_of == node)]:
            flags[i] = code
        if np.any(stiff > 0):
            key = tuple(stiff.tolist())
            if key not in springs:
                springs.append(key)
            spring_of[int(node)] = springs.index(key) + 1
    return flags, axis_of, spring_of, axes, springs


def _clean(name: str) -> str:
    return re.sub(r"[\t\r\n!]", " ", str(name))


def _restraint(flags) -> str:
    if all(flags):
        return "fix"
    if not any(flags):
        return "free"
    return "".join(n for n, f in zip(_DOFS, flags) if f)


def _ranges(ids) -> str:
    ids = sorted(set(int(i) for i in ids))
    if not ids:
        return "none"
    out, start, prev = [], ids[0], ids[0]
    for i in ids[1:] + [None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        out.append(str(start) if start == prev else f"{start} to {prev}")
        if i is not None:
            start = prev = i
    return " ".join(out)


def gwa_text(model: StructuralModel, erected: ErectedShape | None = None, loads: LoadSet | None = None, *,
             crossings: str = "pinned", title: str = "gscad gridshell",
             transverse: tuple[float, float, float] = TRANSVERSE) -> str:
    """The GWA text of the model (in the erected geometry if given) with its load cases and combinations.

    ``transverse``: (E_T / E, nu_LT, nu_TT) of an orthotropic material record (module notes).
    """
    nodes = model.nodes if erected is None else erected.nodes
    if erected is not None and erected.nodes.shape != model.nodes.shape:
        raise InputError("the erected shape does not belong to this model (node count differs)")
    secs: list[Section] = [model.section]
    if model.brace_section is not None and "brace" in model.kinds:
        secs.append(model.brace_section)
    for s in secs:
        validate_section_description(s.gsa_description())
    rigid = crossings == "rigid" or model.eccentricity == 0
    frame = fr.build_frame(model, nodes, crossings="rigid" if rigid else "pinned")
    lines = ["! written by gscad; all values in SI units (N, m, kg, Pa); tab separated",
             f"! crossings: {'rigid (e = 0: GSA cannot pin a shared node)' if rigid else 'swivel connectors'}",
             "! local axes: z on the section's n axis (surface normal side) by the orientation angle",
             _line("TITLE.1", title=_clean(title), subtitle="", calc="", job="", initials="")]
    lines += [_line("UNIT_DATA.1", quantity=q, unit=u, factor=1.0) for q, u in _SI.items()]
    lines.append(_line("MAT_ANAL.1", num=1, **material_values(model.material, transverse)))
    names = ["bars", "bracing"]
    for k, s in enumerate(secs):
        lines.append(_line("PROP_SEC.3", num=k + 1, name=names[k], anal=1, desc=s.gsa_description()))
    conn_prop = None
    if (frame.model_element < 0).any():
        conn_prop = len(secs) + 1
        lines.append(_line("PROP_SEC.3", num=conn_prop, name="connectors", anal=1,
                           desc=model.section.gsa_description()))
    node_flags, axis_of, spring_of, axes, springs = _support_records(model, len(frame.x), frame.node_of)
    for k, (o, ex, ey) in enumerate(axes, start=1):
        lines.append(_line("AXIS.1", num=k, name=f"support {k}", ox=o[0], oy=o[1], oz=o[2], x_x=ex[0], x_y=ex[1],
                           x_z=ex[2], xy_x=ey[0], xy_y=ey[1], xy_z=ey[2]))
    for k, stiff in enumerate(springs, start=1):
        lines.append(_line("PROP_SPR.4", num=k, name=f"support spring {k}", damping=0.0,
                           **{f"k_{d}": float(v) for d, v in zip(_DOFS, stiff)}))
    for i, p in enumerate(frame.x):
        code = _restraint(node_flags[i])
        extra = {}
        if i in axis_of or i in spring_of:
            extra = {"axis": str(axis_of.get(i, "GLOBAL")), "spring": spring_of.get(i)}
        lines.append(_line("NODE.3", num=i + 1, name="", x=p[0], y=p[1], z=p[2],
                           restraint=None if code == "free" and not extra else code, **extra))
    me = frame.model_element
    target = np.zeros((len(frame.elements), 3))
    target[me >= 0] = _section_axes(model, nodes, erected)[me[me >= 0]]
    angle = _orientation(frame.x, frame.elements, target)
    for e, (p, q) in enumerate(frame.elements):
        if me[e] < 0:
            prop, group = conn_prop, 0
        else:
            k = model.element_member[me[e]]
            prop = 2 if (model.kinds[k] == "brace" and len(secs) > 1) else 1
            group = int(k) + 1
        rel = frame.releases[e]
        rls = ({"releases": "RLS", "rls_1": "".join("R" if r else "F" for r in rel[:6]),
                "rls_2": "".join("R" if r else "F" for r in rel[6:])} if rel.any() else {"releases": "NO_RLS"})
        lines.append(_line("EL.4", num=e + 1, name="", type="BEAM", prop=prop, group=group, node_1=int(p) + 1,
                           node_2=int(q) + 1, orient_angle=float(angle[e]), **rls))
    lines.append(_line("LIST.1", num=1, name="supports", type="NODE",
                       list=_ranges([i + 1 for i in range(len(frame.x)) if node_flags[i].any() or i in spring_of])))
    cases = loads.cases if loads is not None else []
    sw = self_weight_forces(model)
    gravity = {"name": "", "elements": "all", "nodes": "all", "gx": 0.0, "gy": 0.0, "gz": -1.0}
    if not any(c.kind == "G" for c in cases):
        lines.append(_line("LOAD_TITLE.2", case=1, title="G self weight", type="LC_PERM_SELF"))
        lines.append(_line("LOAD_GRAVITY.3", case=1, **gravity))
    g_done = False
    for c_idx, case in enumerate(cases, start=1):
        lines.append(_line("LOAD_TITLE.2", case=c_idx, title=_clean(case.name), type=case.gsa_type))
        f = case.forces.copy()
        if case.kind == "G" and not g_done:
            lines.append(_line("LOAD_GRAVITY.3", case=c_idx, **gravity))
            f = f - sw  # GSA computes the members' weight from the density
            g_done = True
        small = 1e-9 * max(float(np.abs(case.forces).max(initial=0.0)), 1e-300)
        for i, d in zip(*np.nonzero(np.abs(f) > small)):
            lines.append(_line("LOAD_NODE.2", name="", nodes=str(int(i) + 1), case=c_idx, dir="XYZ"[d],
                               value=float(f[i, d])))
    lines.append(_line("TASK.2", num=1))
    combos = loads.combinations if loads is not None else []
    case_no = {c.name: i for i, c in enumerate(cases, start=1)}
    anal = {}
    for a_idx, combo in enumerate(combos, start=1):
        desc = " + ".join(f"{_num(fct)}L{case_no[name]}" for name, fct in combo.factors.items())
        lines.append(_line("ANAL.1", case=a_idx, name=_clean(combo.name), task=1, desc=desc))
        anal.setdefault(combo.limit_state, []).append(a_idx)
    if not combos:
        lines.append(_line("ANAL.1", case=1, name="G", task=1, desc="1L1"))
    for c_idx, (ls, ids) in enumerate(sorted(anal.items()), start=1):
        lines.append(_line("COMBINATION.1", case=c_idx, name=f"{ls} envelope", desc=" or ".join(f"A{i}" for i in ids),
                           bridge="", note=""))
    lines.append(_line("END"))
    if rigid and model.eccentricity == 0 and crossings == "pinned" and len(model.crossings):
        log.warning("GSA file: crossings written rigid (eccentricity 0); give the model an eccentricity to "
                    "write swivel connectors")
    return "\n".join(lines) + "\n"


def write(model: StructuralModel, path: str | Path, erected: ErectedShape | None = None,
          loads: LoadSet | None = None, **kw) -> Path:
    """Write the model (erected geometry if given, every load case and combination) as a .gwa file."""
    path = Path(path)
    text = gwa_text(model, erected, loads, **kw)
    return write_text(path, text)  # atomic (gscad._files): ExportError naming the file, no temporary file left


# ---------------------------------------------------------------------------------------------- reader
@dataclass
class GwaFile:
    """Contents of a GWA file as read by :func:`read` (1-based record numbers as in the file).

    ``materials[num]``: the MAT_ANAL.1 fields by name (``model`` MAT_ELAS_ISO: E, nu, G, rho, ...;
    MAT_ELAS_ORTHO: Ex, Ey, Ez, nuxy, nuyz, nuzx, Gxy, Gyz, Gzx, rho, ...). ``units``: quantity ->
    (unit, factor from SI). ``elements[num]``: type, prop, group, topo, releases, orient_angle (deg).
    ``node_axes[node]`` / ``node_springs[node]``: the AXIS.1 / PROP_SPR.4 number of a node that has one;
    ``axes[num]``: origin, x, xy (3,) each; ``springs[num]``: (6,) stiffnesses x y z (N/m) xx yy zz
    (N·m/rad) in the node's axis.
    """

    title: str = ""
    units: dict[str, tuple[str, float]] = field(default_factory=dict)
    materials: dict[int, dict] = field(default_factory=dict)
    sections: dict[int, dict] = field(default_factory=dict)
    nodes: dict[int, tuple[np.ndarray, str]] = field(default_factory=dict)
    node_axes: dict[int, int] = field(default_factory=dict)
    node_springs: dict[int, int] = field(default_factory=dict)
    axes: dict[int, dict] = field(default_factory=dict)
    springs: dict[int, np.ndarray] = field(default_factory=dict)
    elements: dict[int, dict] = field(default_factory=dict)
    lists: dict[int, dict] = field(default_factory=dict)
    load_titles: dict[int, dict] = field(default_factory=dict)
    gravity: list[dict] = field(default_factory=list)
    node_loads: list[dict] = field(default_factory=list)
    tasks: dict[int, list[str]] = field(default_factory=dict)
    analyses: dict[int, dict] = field(default_factory=dict)
    combinations: dict[int, dict] = field(default_factory=dict)

    def node_array(self) -> np.ndarray:
        """(n, 3) node coordinates in record order."""
        return np.array([self.nodes[k][0] for k in sorted(self.nodes)])

    def case_forces(self, case: int, n: int) -> np.ndarray:
        """(n, 3) nodal forces of load case ``case`` from its LOAD_NODE records."""
        f = np.zeros((n, 3))
        for ld in self.node_loads:
            if ld["case"] == case:
                for node in ld["nodes"]:
                    f[node - 1, "XYZ".index(ld["dir"])] += ld["value"]
        return f

    def local_axes(self, num: int) -> np.ndarray:
        """(3, 3) rows = local x, y, z of element ``num`` as GSA builds them (default axes turned by
        the orientation angle about x)."""
        el = self.elements[num]
        a, b = (self.nodes[t][0] for t in el["topo"])
        ex = (b - a) / np.linalg.norm(b - a)
        ey0, ez0 = (v[0] for v in gsa_default_axes(ex))
        t = math.radians(el["orient_angle"])
        return np.array([ex, math.cos(t) * ey0 + math.sin(t) * ez0, -math.sin(t) * ey0 + math.cos(t) * ez0])


def _expand(text: str) -> list[int]:
    if text in ("all", "none"):
        return []
    out = []
    tok = text.split()
    i = 0
    while i < len(tok):
        if i + 2 < len(tok) and tok[i + 1] == "to":
            out += list(range(int(tok[i]), int(tok[i + 2]) + 1))
            i += 3
        else:
            out.append(int(tok[i]))
            i += 1
    return out


def read(path: str | Path) -> GwaFile:
    """Strict reader: every line checked against :data:`RECORDS` (fields, types, ranges, the material
    and release rules), then the cross references; anything else raises InputError with the line."""
    text = Path(path).read_text(encoding="utf-8")
    g = GwaFile()
    ended = False
    for ln, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("!", 1)[0]
        if not line.strip():
            continue
        if ended:
            raise InputError(f"line {ln}: text after END")
        f = line.split("\t")
        key = f[0]
        v = _parse(key, f[1:], ln)
        if key == "END":
            ended = True
        elif key == "TITLE.1":
            g.title = v["title"]
        elif key == "UNIT_DATA.1":
            g.units[v["quantity"]] = (v["unit"], v["factor"])
        elif key == "MAT_ANAL.1":
            g.materials[v["num"]] = v
        elif key == "PROP_SEC.3":
            g.sections[v["num"]] = {"name": v["name"], "material": v["mat"], "anal": v["anal"], "desc": v["desc"]}
        elif key == "NODE.3":
            g.nodes[v["num"]] = (np.array([v["x"], v["y"], v["z"]]), v.get("restraint", "free"))
            if v.get("axis", "GLOBAL") != "GLOBAL":
                g.node_axes[v["num"]] = int(v["axis"])
            if "spring" in v:
                g.node_springs[v["num"]] = v["spring"]
        elif key == "AXIS.1":
            g.axes[v["num"]] = {"origin": np.array([v["ox"], v["oy"], v["oz"]]),
                                "x": np.array([v["x_x"], v["x_y"], v["x_z"]]),
                                "xy": np.array([v["xy_x"], v["xy_y"], v["xy_z"]])}
        elif key == "PROP_SPR.4":
            g.springs[v["num"]] = np.array([v[f"k_{d}"] for d in _DOFS])
        elif key == "EL.4":
            rls = (v["rls_1"], v["rls_2"]) if v["releases"] == "RLS" else ("FFFFFF", "FFFFFF")
            g.elements[v["num"]] = {"type": v["type"], "prop": v["prop"], "group": v["group"],
                                    "topo": (v["node_1"], v["node_2"]), "releases": rls,
                                    "orient_angle": v["orient_angle"]}
        elif key == "LIST.1":
            g.lists[v["num"]] = {"name": v["name"], "type": v["type"], "items": _expand(v["list"])}
        elif key == "LOAD_TITLE.2":
            g.load_titles[v["case"]] = {"title": v["title"], "type": v["type"]}
        elif key == "LOAD_GRAVITY.3":
            g.gravity.append({"elements": v["elements"], "nodes": v["nodes"], "case": v["case"],
                              "g": (v["gx"], v["gy"], v["gz"])})
        elif key == "LOAD_NODE.2":
            g.node_loads.append({"nodes": _expand(v["nodes"]), "case": v["case"], "dir": v["dir"],
                                 "value": v["value"]})
        elif key == "TASK.2":
            g.tasks[v["num"]] = f[2:]
        elif key == "ANAL.1":
            terms = []
            for t in v["desc"].split(" + "):
                m = re.fullmatch(r"(-?[0-9.]+(?:e[-+]?[0-9]+)?)?L([0-9]+)", t)
                terms.append((float(m.group(1) or 1.0), int(m.group(2))))
            g.analyses[v["case"]] = {"name": v["name"], "task": v["task"], "terms": terms}
        elif key == "COMBINATION.1":
            g.combinations[v["case"]] = {"name": v["name"], "desc": v["desc"]}
    if not ended:
        raise InputError("the GWA file does not end with END (truncated?)")
    if set(g.units) != set(_UNITS):
        raise InputError(f"the GWA file gives UNIT_DATA.1 for {sorted(g.units)}, not for every quantity "
                         f"({', '.join(_UNITS)})")
    for num, sec in g.sections.items():
        if sec["anal"] not in g.materials:
            raise InputError(f"section {num} refers to material {sec['anal']}, which the file does not define")
    for nd, ax in g.node_axes.items():
        if ax not in g.axes:
            raise InputError(f"node {nd} refers to axis {ax}, which the file does not define (AXIS.1)")
    for nd, sp_ in g.node_springs.items():
        if sp_ not in g.springs:
            raise InputError(f"node {nd} refers to spring property {sp_}, which the file does not define "
                             "(PROP_SPR.4)")
    for num, el in g.elements.items():
        for nd in el["topo"]:
            if nd not in g.nodes:
                raise InputError(f"element {num} refers to node {nd}, which the file does not define")
        if el["prop"] not in g.sections:
            raise InputError(f"element {num} refers to section {el['prop']}, which the file does not define")
    for ld in g.node_loads + g.gravity:
        if ld["case"] not in g.load_titles:
            raise InputError(f"a load refers to load case {ld['case']}, which has no LOAD_TITLE.2")
    for a in g.analyses.values():
        if a["task"] not in g.tasks:
            raise InputError(f"analysis {a['name']!r} refers to task {a['task']}, which is not defined")
        for _, case in a["terms"]:
            if case not in g.load_titles:
                raise InputError(f"analysis {a['name']!r} refers to load case L{case}, which is not defined")
    return g
