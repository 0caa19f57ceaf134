"""Oasys GSA 10.x text files (.gwa): writer of the (erected) model and a strict reader.

Records (layouts from GSA-written files, research/gsa_eurocode.md part A): TITLE.1, MAT_ANAL.1,
PROP_SEC.3, NODE.3, EL.4, LIST.1, LOAD_TITLE.2, LOAD_GRAVITY.3, LOAD_NODE.2, TASK.2, ANAL.1,
COMBINATION.1, END. SI units (N, m, kg, Pa), tab separated, one record a line, numbers written as
Python's shortest round-trip repr, so a file reads back bit for bit and the same model always gives
the same bytes. The file is written atomically.

The GSA model is the frame of gscad.analysis.frame: with an eccentricity e > 0 each crossing is two
nodes joined by a connector element released in torsion (the swivel coupler); bracing members are
released in bending at both ends and in torsion at one (``RLS FFFFRR FFFRRR``). With e = 0 GSA has no
way to let two members rotate independently at a shared node without extra records this writer does
not emit, so the crossings are written rigid (a comment in the file says so).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gscad._files import write_text
from gscad.analysis import frame as fr
from gscad.analysis.loads import LoadSet
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape, self_weight_forces
from gscad.errors import ExportError, InputError
from gscad.materials import Section

__all__ = ["write", "read", "GwaFile", "validate_section_description", "gwa_text"]

log = logging.getLogger(__name__)

_SECTION_RE = re.compile(r"STD (CHS|R|RHS)(\((mm|cm|m)\))?((?: [0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?)+)")
_TASK = ("TASK.2\t1\tStatic\t0\tGSS\tSTATIC\t1\t0\t128\tSELF\tnone\tnone\tDRCMEFNSBUT*\tNONE\tFATAL\tNONE\tNONE\t"
         "RAFT_LO\tRESID_NO\t0\t1\t0\t1000000")
_DOFS = ("x", "y", "z", "xx", "yy", "zz")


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
             crossings: str = "pinned", title: str = "gscad gridshell") -> str:
    """The GWA text of the model (in the erected geometry if given) with its load cases and combinations."""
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
    mat = model.material
    nu = mat.E / (2 * mat.G) - 1
    lines = ["! written by gscad; all values in SI units (N, m, kg, Pa); tab separated",
             f"! crossings: {'rigid (e = 0: GSA cannot pin a shared node)' if rigid else 'swivel connectors'}"]
    lines.append("\t".join(["TITLE.1", title.replace("\t", " "), "", "", "", ""]))
    lines.append("\t".join(["MAT_ANAL.1", "1", "MAT_ELAS_ISO", mat.name.replace("\t", " "), "NO_RGB", "6",
                            _num(mat.E), _num(nu), _num(mat.density), "0", _num(mat.G), "0", "0", "0"]))
    names = ["bars", "bracing"]
    for k, s in enumerate(secs):
        lines.append("\t".join(["PROP_SEC.3", str(k + 1), names[k], "NO_RGB", "GENERIC", "0", "1",
                                s.gsa_description(), "0", "CENTROID", "0", "0"]))
    conn_prop = None
    if (frame.model_element < 0).any():
        conn_prop = len(secs) + 1
        lines.append("\t".join(["PROP_SEC.3", str(conn_prop), "connectors", "NO_RGB", "GENERIC", "0", "1",
                                model.section.gsa_description(), "0", "CENTROID", "0", "0"]))
    restr = model.restraints()
    node_flags = np.zeros((len(frame.x), 6), dtype=bool)
    for s in model.supports:
        node_flags[s] = restr[s]
        node_flags[frame.node_of == s] = restr[s]
    for i, p in enumerate(frame.x):
        rec = ["NODE.3", str(i + 1), "", "NO_RGB", _num(p[0]), _num(p[1]), _num(p[2])]
        code = _restraint(node_flags[i])
        if code != "free":
            rec.append(code)
        lines.append("\t".join(rec))
    for e, (p, q) in enumerate(frame.elements):
        me = frame.model_element[e]
        if me < 0:
            prop, group = conn_prop, 0
        else:
            k = model.element_member[me]
            prop = 2 if (model.kinds[k] == "brace" and len(secs) > 1) else 1
            group = int(k) + 1
        rel = frame.releases[e]
        if rel.any():
            rs = ["RLS", "".join("R" if r else "F" for r in rel[:6]), "".join("R" if r else "F" for r in rel[6:])]
        else:
            rs = ["NO_RLS"]
        lines.append("\t".join(["EL.4", str(e + 1), "", "NO_RGB", "BEAM", str(prop), str(group), str(p + 1),
                                str(q + 1), "0", "0", *rs, "0", "0", "0", "0"]))
    lines.append("\t".join(["LIST.1", "1", "supports", "NODE",
                            _ranges([i + 1 for i in range(len(frame.x)) if node_flags[i].any()])]))
    cases = loads.cases if loads is not None else []
    sw = self_weight_forces(model)
    if not any(c.kind == "G" for c in cases):
        lines.append("\t".join(["LOAD_TITLE.2", "1", "G self weight", "LC_PERM_SELF", "1", "~", "NONE", "INC_BOTH"]))
        lines.append("\t".join(["LOAD_GRAVITY.3", "", "all", "all", "1", "0", "0", "-1"]))
    g_done = False
    for c_idx, case in enumerate(cases, start=1):
        lines.append("\t".join(["LOAD_TITLE.2", str(c_idx), case.name.replace("\t", " "), case.gsa_type, "1", "~",
                                "NONE", "INC_BOTH"]))
        f = case.forces.copy()
        if case.kind == "G" and not g_done:
            lines.append("\t".join(["LOAD_GRAVITY.3", "", "all", "all", str(c_idx), "0", "0", "-1"]))
            f = f - sw  # GSA computes the members' weight from the density
            g_done = True
        for i in np.flatnonzero(np.abs(f).max(axis=1) > 0):
            for d in range(3):
                if abs(f[i, d]) > 1e-9 * max(np.abs(case.forces).max(), 1e-300):
                    lines.append("\t".join(["LOAD_NODE.2", "", str(int(i) + 1), str(c_idx), "GLOBAL", "XYZ"[d],
                                            _num(f[i, d])]))
    lines.append(_TASK)
    combos = loads.combinations if loads is not None else []
    case_no = {c.name: i for i, c in enumerate(cases, start=1)}
    anal = {}
    for a_idx, combo in enumerate(combos, start=1):
        desc = " + ".join(f"{_num(fct)}L{case_no[name]}" for name, fct in combo.factors.items())
        lines.append("\t".join(["ANAL.1", str(a_idx), combo.name.replace("\t", " "), "1", desc]))
        anal.setdefault(combo.limit_state, []).append(a_idx)
    if not combos:
        lines.append("\t".join(["ANAL.1", "1", "G", "1", "1L1"]))
    for c_idx, (ls, ids) in enumerate(sorted(anal.items()), start=1):
        lines.append("\t".join(["COMBINATION.1", str(c_idx), f"{ls} envelope", " or ".join(f"A{i}" for i in ids),
                                "", ""]))
    lines.append("END")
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
    """Contents of a GWA file as read by :func:`read` (1-based record numbers as in the file)."""

    title: str = ""
    materials: dict[int, dict] = field(default_factory=dict)
    sections: dict[int, dict] = field(default_factory=dict)
    nodes: dict[int, tuple[np.ndarray, str]] = field(default_factory=dict)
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


def _expand(text: str) -> list[int]:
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
    """Strict reader of the records :func:`write` emits; anything else raises InputError with the line."""
    text = Path(path).read_text(encoding="utf-8")
    g = GwaFile()
    ended = False
    for ln, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("!", 1)[0].rstrip("\n")
        if not line.strip():
            continue
        if ended:
            raise InputError(f"line {ln}: text after END")
        f = line.split("\t")
        key = f[0]

        def need(count: int, at_most: int | None = None):
            if len(f) < count or (at_most is not None and len(f) > at_most):
                raise InputError(f"line {ln}: {key} has {len(f)} fields, expected {count}"
                                 + (f"..{at_most}" if at_most and at_most != count else ""))

        try:
            if key == "END":
                ended = True
            elif key == "TITLE.1":
                need(2, 6)
                g.title = f[1]
            elif key == "MAT_ANAL.1":
                need(14, 14)
                if f[2] != "MAT_ELAS_ISO" or f[5] != "6":
                    raise InputError(f"line {ln}: only isotropic MAT_ANAL.1 (MAT_ELAS_ISO, 6) is read")
                g.materials[int(f[1])] = {"name": f[3], "E": float(f[6]), "nu": float(f[7]), "rho": float(f[8]),
                                          "alpha": float(f[9]), "G": float(f[10])}
            elif key == "PROP_SEC.3":
                need(12, 12)
                validate_section_description(f[7])
                g.sections[int(f[1])] = {"name": f[2], "material": f[4], "grade": int(f[5]), "anal": int(f[6]),
                                         "desc": f[7]}
            elif key == "NODE.3":
                need(7, 8)
                code = f[7] if len(f) == 8 else "free"
                if code not in ("free", "fix") and not re.fullmatch(r"x?y?z?(xx)?(yy)?(zz)?", code):
                    raise InputError(f"line {ln}: bad restraint code {code!r}")
                g.nodes[int(f[1])] = (np.array([float(f[4]), float(f[5]), float(f[6])]), code)
            elif key == "EL.4":
                need(16, 18)
                if f[11] == "NO_RLS":
                    rls = ("FFFFFF", "FFFFFF")
                    offs = f[12:16]
                elif f[11] == "RLS":
                    need(18, 18)
                    rls = (f[12], f[13])
                    if not all(re.fullmatch(r"[FR]{6}", r) for r in rls):
                        raise InputError(f"line {ln}: bad release string")
                    offs = f[14:18]
                else:
                    raise InputError(f"line {ln}: release field {f[11]!r} must be NO_RLS or RLS")
                if len(offs) != 4 or any(float(o) != 0 for o in offs):
                    raise InputError(f"line {ln}: element offsets are not read (must be 0)")
                g.elements[int(f[1])] = {"type": f[4], "prop": int(f[5]), "group": int(f[6]),
                                         "topo": (int(f[7]), int(f[8])), "releases": rls}
            elif key == "LIST.1":
                need(5, 5)
                g.lists[int(f[1])] = {"name": f[2], "type": f[3], "items": [] if f[4] == "none" else _expand(f[4])}
            elif key == "LOAD_TITLE.2":
                need(8, 9)
                g.load_titles[int(f[1])] = {"title": f[2], "type": f[3]}
            elif key == "LOAD_GRAVITY.3":
                need(8, 8)
                g.gravity.append({"elements": f[2], "nodes": f[3], "case": int(f[4]),
                                  "g": (float(f[5]), float(f[6]), float(f[7]))})
            elif key == "LOAD_NODE.2":
                need(7, 7)
                if f[4] != "GLOBAL" or f[5] not in ("X", "Y", "Z"):
                    raise InputError(f"line {ln}: LOAD_NODE.2 must be GLOBAL X|Y|Z")
                g.node_loads.append({"nodes": _expand(f[2]), "case": int(f[3]), "dir": f[5], "value": float(f[6])})
            elif key == "TASK.2":
                need(23, 23)
                g.tasks[int(f[1])] = f[2:]
            elif key == "ANAL.1":
                need(5, 5)
                terms = []
                for t in f[4].split(" + "):
                    m = re.fullmatch(r"(-?[0-9.e+-]*)L([0-9]+)", t.strip())
                    if not m:
                        raise InputError(f"line {ln}: bad analysis description term {t!r}")
                    terms.append((float(m.group(1) or 1.0), int(m.group(2))))
                g.analyses[int(f[1])] = {"name": f[2], "task": int(f[3]), "terms": terms}
            elif key == "COMBINATION.1":
                need(4, 6)
                g.combinations[int(f[1])] = {"name": f[2], "desc": f[3]}
            else:
                raise InputError(f"line {ln}: unknown or unsupported record {key!r}")
        except ValueError as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"line {ln}: bad number in {key}: {exc}") from None
    if not ended:
        raise InputError("the GWA file does not end with END (truncated?)")
    for num, el in g.elements.items():
        for nd in el["topo"]:
            if nd not in g.nodes:
                raise InputError(f"element {num} refers to node {nd}, which the file does not define")
        if el["prop"] not in g.sections:
            raise InputError(f"element {num} refers to section {el['prop']}, which the file does not define")
    for a in g.analyses.values():
        for _, case in a["terms"]:
            if case not in g.load_titles:
                raise InputError(f"analysis {a['name']!r} refers to load case L{case}, which is not defined")
    return g
