"""Cutting lists: what the workshop cuts, marks and splices.

For every bar: its id (family, index, layer), its length on its layer, the positions of its connectors
measured from its start end, the bar it crosses at each, its end conditions (support or free). A bar
longer than the stock tube is made of pieces joined by splice sleeves; a sleeve is kept at least
``clearance`` from every connector and from the bar's ends (a coupler cannot clamp over a sleeve).

Splices: the fewest pieces (greedy: each splice as far as the stock allows, which is optimal for the
count), then the splices are moved to the allowed positions nearest to an even division of the bar,
when that keeps every piece within the stock.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gscad._files import write_json, write_text
from gscad.errors import GeometryError, InputError
from gscad.fabrication.layers import LayeredGrid, check_trimmed, layered
from gscad.materials import Material, Section, Tube, section_from_dict

__all__ = ["CutBar", "CuttingList", "cutting_list", "place_splices", "DEFAULT_CLEARANCE", "DEFAULT_STOCK"]

DEFAULT_STOCK = 12.0  #: stock tube length, m (GFRP tubes of the Navier gridshells)
DEFAULT_CLEARANCE = 0.25  #: sleeve centre to connector axis (half a sleeve plus half a coupler plus margin), m


def _positive(name: str, value: float, unit: str = "m") -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} {value!r} {unit} must be a finite number > 0")
    return value


def _allowed(length: float, connectors: np.ndarray, clearance: float) -> list[tuple[float, float]]:
    """Closed intervals of [0, length] at least ``clearance`` from every connector and from both ends."""
    bad = [(-math.inf, clearance), (length - clearance, math.inf)]
    bad += [(c - clearance, c + clearance) for c in np.sort(connectors)]
    bad.sort()
    out, merged = [], []
    for a, b in bad:
        if merged and a < merged[-1][1] - 1e-12:  # open intervals that just touch leave their common point
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    for (a0, b0), (a1, _) in zip(merged[:-1], merged[1:]):
        lo, hi = max(b0, 0.0), min(a1, length)
        if hi >= lo - 1e-12:  # a window of one point (clearances that just meet) survives rounding
            out.append((lo, max(hi, lo)))
    return out


def place_splices(length: float, connectors: np.ndarray, stock: float, clearance: float,
                  name: str = "bar") -> np.ndarray:
    """Splice positions along a bar, m from its start: (s,) float, sorted; empty when length <= stock.

    Every piece is <= stock; every splice is >= clearance from each connector and from both ends.
    Raises GeometryError when no such splicing exists.
    """
    length = float(length)
    if length <= stock + 1e-12:
        return np.zeros(0)
    allowed = _allowed(length, np.asarray(connectors, float), clearance)
    # greedy: farthest allowed position within reach of the previous splice
    greedy, p = [], 0.0
    while length - p > stock + 1e-12:
        reach = p + stock
        best = None
        for lo, hi in allowed:
            if lo > reach:
                break
            cand = min(hi, reach)
            if cand > p + 1e-9:
                best = cand
        if best is None:
            raise GeometryError(
                f"{name} ({length:.3f} m) cannot be spliced: no point within {stock:g} m of {p:.3f} m is "
                f"{clearance:g} m clear of every connector; use longer stock or a smaller clearance")
        greedy.append(best)
        p = best
    n = len(greedy) + 1
    # balanced: nearest allowed point to an even division, if all pieces stay within the stock
    bal = []
    for k in range(1, n):
        t = length * k / n
        bal.append(min((min(max(t, lo), hi) for lo, hi in allowed), key=lambda x: abs(x - t)))
    edges = np.concatenate([[0.0], bal, [length]])
    pieces = np.diff(edges)
    if np.all(pieces > 1e-9) and np.all(pieces <= stock + 1e-12):
        return np.asarray(bal, float)
    return np.asarray(greedy, float)


@dataclass
class CutBar:
    """One line of the cutting list.

    name, family (0, 1; 2 for bracing), index, layer. length: m, on the bar's layer; length_zero: m, at
    zero layer offset. connectors: (c,) float, m from the start end. crossings: the name of the bar
    crossed at each connector. connector_nodes: (c, 2) int grid nodes. start_kind / end_kind: "support"
    or "free". splices: (s,) float, sleeve positions from the start end, m. pieces: (s + 1,) float, m.
    """

    name: str
    family: int
    index: int
    layer: int
    length: float
    length_zero: float
    connectors: np.ndarray
    crossings: list[str]
    connector_nodes: np.ndarray
    start_kind: str
    end_kind: str
    splices: np.ndarray
    pieces: np.ndarray

    @property
    def start_extension(self) -> float:
        """From the start end to the first connector, m (the whole length without connectors)."""
        return float(self.connectors[0]) if len(self.connectors) else self.length

    @property
    def end_extension(self) -> float:
        """From the last connector to the end, m."""
        return float(self.length - self.connectors[-1]) if len(self.connectors) else self.length

    @property
    def sort_key(self) -> tuple:
        return (self.layer, self.family, self.index, self.name)

    def to_dict(self) -> dict:
        return {"name": self.name, "family": self.family, "index": self.index, "layer": self.layer,
                "length": self.length, "length_zero": self.length_zero, "connectors": self.connectors.tolist(),
                "crossings": list(self.crossings), "connector_nodes": self.connector_nodes.tolist(),
                "start_kind": self.start_kind, "end_kind": self.end_kind, "splices": self.splices.tolist(),
                "pieces": self.pieces.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "CutBar":
        return cls(d["name"], int(d["family"]), int(d["index"]), int(d["layer"]), float(d["length"]),
                   float(d["length_zero"]), np.array(d["connectors"], float), list(d["crossings"]),
                   np.array(d["connector_nodes"], int).reshape(-1, 2), d["start_kind"], d["end_kind"],
                   np.array(d["splices"], float), np.array(d["pieces"], float))


def _fmt(values: Any, digits: int = 4) -> str:
    return ";".join(f"{float(x):.{digits}f}" for x in values)


@dataclass
class CuttingList:
    """The cutting list of a set of bars (the grid's, or the bracing's).

    bars: CutBars sorted by (layer, family, index, name). stock, clearance, layer_offset: m. section,
    material: for the mass. connector_mass: kg per connector. kind: "grid" or "bracing".
    """

    bars: list[CutBar]
    stock: float
    clearance: float
    layer_offset: float
    section: Section
    material: Material
    connector_mass: float = 0.0
    kind: str = "grid"
    info: dict = field(default_factory=dict)

    def totals(self) -> dict:
        """Totals: bars, total length (m), pieces, connectors (each crossing once), splices, supports
        (support ends), mass (kg: tubes + connectors), longest piece (m), length change from the layer
        offset (m), short support ends (nearest connector closer than the clearance)."""
        length = float(sum(b.length for b in self.bars))
        n_conn = sum(len(b.connectors) for b in self.bars)
        if self.kind == "grid":  # each connector joins two bars of the list: count it once
            n_conn = sum(len(b.connectors) for b in self.bars if b.family == 0)
        tube_mass = length * self.section.mass_per_length(self.material)
        return {
            "bars": len(self.bars),
            "total_length": length,
            "total_length_zero": float(sum(b.length_zero for b in self.bars)),
            "offset_change": float(sum(b.length - b.length_zero for b in self.bars)),
            "pieces": int(sum(len(b.pieces) for b in self.bars)),
            "connectors": int(n_conn),
            "splices": int(sum(len(b.splices) for b in self.bars)),
            "supports": int(sum((b.start_kind == "support") + (b.end_kind == "support") for b in self.bars)),
            "tube_mass": tube_mass,
            "connector_mass": n_conn * self.connector_mass,
            "mass": tube_mass + n_conn * self.connector_mass,
            "longest_piece": float(max((p for b in self.bars for p in b.pieces), default=0.0)),
            # support ends whose nearest connector is closer than the clearance: no room for the anchor's fitting
            "short_support_ends": int(sum((b.start_kind == "support" and b.start_extension < self.clearance)
                                          + (b.end_kind == "support" and b.end_extension < self.clearance)
                                          for b in self.bars)),
        }

    def bar(self, name: str) -> CutBar:
        for b in self.bars:
            if b.name == name:
                return b
        raise InputError(f"no bar named {name!r} in the cutting list")

    # ------------------------------------------------------------------ tables
    HEADER = ["name", "family", "index", "layer", "length_m", "length_zero_m", "start", "end", "start_ext_m",
              "end_ext_m", "n_connectors", "connectors_m", "crossings", "n_splices", "splices_m", "pieces_m"]

    def rows(self) -> list[list[str]]:
        """One row per bar, strings, in HEADER order (lengths in m to 0.1 mm). start_ext / end_ext: from
        each end to the nearest connector."""
        return [[b.name, str(b.family), str(b.index), str(b.layer), f"{b.length:.4f}", f"{b.length_zero:.4f}",
                 b.start_kind, b.end_kind, f"{b.start_extension:.4f}", f"{b.end_extension:.4f}",
                 str(len(b.connectors)), _fmt(b.connectors), ";".join(b.crossings),
                 str(len(b.splices)), _fmt(b.splices), _fmt(b.pieces)] for b in self.bars]

    PIECE_HEADER = ["bar", "piece", "layer", "length_m", "from_m", "to_m", "start", "end", "marks_m"]

    def piece_rows(self) -> list[list[str]]:
        """One row per piece of tube to cut: its bar, number, length, span along the bar, ends ("support",
        "free" or "sleeve") and the connector marks measured from the piece's own start."""
        rows = []
        for b in self.bars:
            edges = np.concatenate([[0.0], b.splices, [b.length]])
            for k in range(len(edges) - 1):
                a, z = edges[k], edges[k + 1]
                marks = [c - a for c in b.connectors if a - 1e-9 <= c <= z + 1e-9]
                rows.append([b.name, str(k + 1), str(b.layer), f"{z - a:.4f}", f"{a:.4f}", f"{z:.4f}",
                             b.start_kind if k == 0 else "sleeve",
                             b.end_kind if k == len(edges) - 2 else "sleeve", _fmt(marks)])
        return rows

    def to_csv(self, pieces: bool = False) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.PIECE_HEADER if pieces else self.HEADER)
        w.writerows(self.piece_rows() if pieces else self.rows())
        return buf.getvalue()

    def save_csv(self, path: str | Path, pieces: bool = False) -> Path:
        """Write the bar table (or the piece table) as CSV, atomically."""
        return write_text(path, self.to_csv(pieces))

    def to_dict(self) -> dict:
        return {"format": "gscad.cutting_list/1", "kind": self.kind, "stock": self.stock,
                "clearance": self.clearance, "layer_offset": self.layer_offset, "section": self.section.to_dict(),
                "material": self.material.to_dict(), "connector_mass": self.connector_mass,
                "totals": self.totals(), "bars": [b.to_dict() for b in self.bars], "info": self.info}

    @classmethod
    def from_dict(cls, d: dict, *, where: str = "") -> "CuttingList":
        """From ``to_dict()`` output, validated against ``gscad._schema.CUTTING_LIST`` (InputError naming
        ``where``, the file, and the field)."""
        from gscad import _schema

        where = where or "cutting list"
        _schema.check(d, _schema.CUTTING_LIST, where)
        section = _schema.built(where, "section", lambda: section_from_dict(d["section"]))
        material = _schema.built(where, "material", lambda: Material.from_dict(d["material"]))
        return cls([CutBar.from_dict(b) for b in d["bars"]], float(d["stock"]), float(d["clearance"]),
                   float(d["layer_offset"]), section, material,
                   float(d["connector_mass"]), d["kind"], dict(d.get("info") or {}))

    def save_json(self, path: str | Path) -> Path:
        """Write to_dict() as JSON, atomically."""
        return write_json(path, self.to_dict())

    def __repr__(self) -> str:
        t = self.totals()
        return (f"<CuttingList {self.kind}: {t['bars']} bars, {t['total_length']:.2f} m, {t['pieces']} pieces, "
                f"{t['splices']} splices, {t['connectors']} connectors>")


def check_stock(stock: float, clearance: float, pitch: float) -> tuple[float, float]:
    stock = _positive("stock length", stock)
    clearance = float(clearance)
    if not math.isfinite(clearance) or clearance < 0:
        raise InputError(f"clearance {clearance!r} m must be a finite number >= 0")
    pitch = float(pitch)
    if not math.isfinite(pitch) or pitch <= 0:
        raise InputError(f"pitch {pitch:g} m: pitch must be > 0 (the distance between connectors along a bar)")
    if stock < pitch:
        raise InputError(f"stock length {stock:g} m is shorter than the pitch {pitch:g} m: a piece could not "
                         "span two connectors; give a longer stock length")
    if 2 * clearance >= pitch:
        raise InputError(f"clearance {clearance:g} m leaves no room for a sleeve between connectors "
                         f"{pitch:g} m apart: give a clearance < {pitch / 2:g} m")
    return stock, clearance


def cutting_list(trimmed: Any, stock: float = DEFAULT_STOCK, layer_offset: float = 0.0,
                 clearance: float = DEFAULT_CLEARANCE, *, section: Section | None = None,
                 material: Material | None = None, connector_mass: float = 0.0, layers: tuple[int, int] = (0, 1),
                 normal_sign: Any = "up", ends: str = "normal", measured: LayeredGrid | None = None) -> CuttingList:
    """The cutting list of a trimmed grid's bars, measured on their layers.

    Args:
        trimmed: a gscad.compass.TrimmedGrid.
        stock: stock tube length, m; longer bars are spliced.
        layer_offset: e, distance between the two layers' tube axes, m (0.068 at Créteil).
        clearance: least distance from a sleeve's centre to a connector or a bar end, m.
        section, material: for the mass (default Ø 41.7 x 3.5 mm GFRP tube).
        connector_mass: kg per connector (1.16 for the Créteil swivel couplers), added to the mass.
        layers, normal_sign, ends: see gscad.fabrication.layers.layered.
        measured: a LayeredGrid of ``trimmed`` already computed (its layer offset is used).

    Returns:
        CuttingList (kind "grid").
    """
    check_trimmed(trimmed)
    stock, clearance = check_stock(stock, clearance, float(trimmed.pitch))
    if connector_mass < 0 or not math.isfinite(connector_mass):
        raise InputError(f"connector mass {connector_mass!r} kg must be >= 0")
    if measured is None:
        measured = layered(trimmed, layer_offset, layers=layers, normal_sign=normal_sign, ends=ends)
    section = section if section is not None else Tube(0.0417, 0.0035)
    material = material if material is not None else Material.gfrp()
    # which bar holds node (i, j) in each family
    owner: dict[tuple[int, int, int], str] = {}
    for b in measured.bars:
        for i, j in b.nodes:
            owner[(b.family, int(i), int(j))] = b.name
    bars = []
    for b in measured.bars:
        st = b.node_stations
        conn, cross, cnodes = [], [], []
        for s, (i, j) in zip(st, b.nodes):
            other = owner.get((1 - b.family, int(i), int(j)))
            if other is not None:
                conn.append(float(s)), cross.append(other), cnodes.append((int(i), int(j)))
        conn_a = np.array(conn, float)
        spl = place_splices(b.length, conn_a, stock, clearance, b.name)
        pieces = np.diff(np.concatenate([[0.0], spl, [b.length]]))
        bars.append(CutBar(b.name, b.family, b.index, b.layer, b.length, b.length_zero, conn_a, cross,
                           np.array(cnodes, int).reshape(-1, 2), b.start_kind, b.end_kind, spl, pieces))
    bars.sort(key=lambda c: c.sort_key)
    return CuttingList(bars, stock, clearance, measured.layer_offset, section, material, float(connector_mass),
                       "grid", {"pitch": float(trimmed.pitch)})
