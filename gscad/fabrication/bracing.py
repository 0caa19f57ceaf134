"""Bracing: the third layer of diagonal members that turns the quad net into a shell (paper Fig. 22).

Bracing is fitted after shaping, so its lengths are measured on the erected geometry: a member is the
smooth curve on the surface through its nodes (as the bars, see gscad.fabrication.layers), offset to
its bracing layer along the normal: layer 2 at +3e/2 (Créteil offset its three layers -e/2, +e/2,
+3e/2), and with pattern ``"both"`` the b-diagonals on a fourth layer 3 at +5e/2, so that the a- and
b-diagonals, which cross at every cell centre, pass one over the other (the built references had a
single bracing layer, one diagonal per cell; "both" needs the second one).

Diagonals of quad (i, j) (corners (i, j), (i+1, j), (i+1, j+1), (i, j+1)): "a" joins (i, j)-(i+1, j+1),
"b" joins (i+1, j)-(i, j+1). Patterns:

* continuous members through consecutive quads' diagonals: ``"a"``, ``"b"``, ``"both"``;
* one element per quad: ``"quad-a"``, ``"quad-b"``, ``"quad-x"`` (both diagonals), ``"quad-alternate"``
  (a where i + j is even, b where odd: a herringbone), ``"quad-checker"`` (both diagonals in the
  quads where i + j is even).

``outline=True`` adds the outline members (direction ``"o"``, names ``brace_o_...``, layer 2): the sides
of the triangles of the cut cells along the support outline from a grid node to an anchor (the cut
point of a bar's support end) or between two grid nodes, see gscad.fabrication.outline. Their anchor
ends have node (-1, -1) and the support number in ``supports``; the point is the exact cut point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gscad.errors import InputError
from gscad.fabrication.cutting_list import (DEFAULT_CLEARANCE, DEFAULT_STOCK, CutBar, CuttingList, check_stock,
                                            place_splices)
from gscad.fabrication.layers import _check_offset, check_trimmed, measure_curves, normal_sign_for
from gscad.fabrication.outline import outline_sides
from gscad.materials import Material, Section, Tube

__all__ = ["BraceMember", "Bracing", "bracing", "PATTERNS"]

PATTERNS = ("a", "b", "both", "quad-a", "quad-b", "quad-x", "quad-alternate", "quad-checker")


@dataclass
class BraceMember:
    """A bracing member.

    name: ``brace_a+03_005`` (direction, diagonal line, first node's j), or for an outline member
    ``brace_o_012_003_s041`` (its grid node (i, j) and support 41) / ``brace_o_012_003_013_004`` (two
    grid nodes). direction: "a", "b" or "o" (outline). nodes: (k, 2) int, the grid nodes it connects,
    in order, (-1, -1) at an anchor. points: (k, 3) float, m, those nodes (and anchors: the exact cut
    points) on the erected surface. axis: (q, 3) float, m, its axis on its bracing layer. stations:
    (k,) float, m, arc length from its start to each point along the axis. length_zero: its length at
    zero offset, m. supports: (k,) int, the support number (into TrimmedGrid.supports) of each point,
    -1 at a grid node (None: all grid nodes). layer: 2 or 3. offset: the layer's offset along the
    normal, m (None: the Bracing's ``offset``).
    """

    name: str
    direction: str
    nodes: np.ndarray
    points: np.ndarray
    axis: np.ndarray
    stations: np.ndarray
    length_zero: float = 0.0
    supports: np.ndarray | None = None
    layer: int = 2
    offset: float | None = None

    def __post_init__(self) -> None:
        if self.supports is None:
            self.supports = np.full(len(self.nodes), -1, int)
        self.supports = np.asarray(self.supports, int).reshape(-1)

    @property
    def anchored(self) -> np.ndarray:
        """(k,) bool: the points that are anchors (support ends of bars), not grid nodes."""
        return self.supports >= 0

    @property
    def length(self) -> float:
        return float(self.stations[-1])

    def to_dict(self) -> dict:
        return {"name": self.name, "direction": self.direction, "nodes": self.nodes.tolist(),
                "points": self.points.tolist(), "axis": self.axis.tolist(), "stations": self.stations.tolist(),
                "length_zero": self.length_zero, "supports": self.supports.tolist(), "layer": int(self.layer),
                "offset": None if self.offset is None else float(self.offset)}

    @classmethod
    def from_dict(cls, d: dict) -> "BraceMember":
        """From to_dict(); dicts written before outline members and bracing layers load too (grid nodes
        only, layer 2)."""
        nodes = np.array(d["nodes"], int).reshape(-1, 2)
        sup = d.get("supports")
        off = d.get("offset")
        return cls(d["name"], d["direction"], nodes,
                   np.array(d["points"], float).reshape(-1, 3), np.array(d["axis"], float).reshape(-1, 3),
                   np.array(d["stations"], float), float(d.get("length_zero", 0.0)),
                   None if sup is None else np.array(sup, int), int(d.get("layer", 2)),
                   None if off is None else float(off))


@dataclass
class Bracing:
    """The bracing members of a grid. pattern: one of PATTERNS. offset: the layer's offset along the
    normal, m. shape: the grid's (ni, nj)."""

    members: list[BraceMember]
    pattern: str
    offset: float
    shape: tuple[int, int]
    info: dict = field(default_factory=dict)

    @property
    def total_length(self) -> float:
        return float(sum(m.length for m in self.members))

    def polylines(self) -> list[np.ndarray]:
        """Each member as the (k, 3) array of its nodes on the erected surface, m (for the analysis)."""
        return [m.points.copy() for m in self.members]

    def node_pairs(self, flat: bool = False) -> np.ndarray:
        """The elements between consecutive points of every member.

        Returns (e, 2, 2) int grid nodes ((i, j) of both ends, (-1, -1) at an anchor), or with
        ``flat=True`` (e, 2) int node numbers i * nj + j (-1 at an anchor).
        """
        pairs = [np.stack([m.nodes[:-1], m.nodes[1:]], axis=1) for m in self.members]
        p = np.concatenate(pairs) if pairs else np.zeros((0, 2, 2), int)
        if flat:
            return np.where(p[..., 0] >= 0, p[..., 0] * self.shape[1] + p[..., 1], -1)
        return p

    def member_offset(self, m: BraceMember) -> float:
        """Offset of member m's layer along the normal, m."""
        return float(self.offset if m.offset is None else m.offset)

    @property
    def layers(self) -> list[int]:
        """The bracing layers used, sorted (2; 2 and 3 with pattern "both")."""
        return sorted({int(m.layer) for m in self.members})

    def cutting_list(self, stock: float = DEFAULT_STOCK, clearance: float = DEFAULT_CLEARANCE, *,
                     pitch: float | None = None, section: Section | None = None, material: Material | None = None,
                     connector_mass: float = 0.0) -> CuttingList:
        """Cutting list of the members (family 2, their layer 2 or 3): a connector at each grid node, an
        anchor end ("support") at each anchor, splices if > stock."""
        w = float(self.info.get("pitch", 1.0) if pitch is None else pitch)
        stock, clearance = check_stock(stock, clearance, min(w, stock))
        bars = []
        for k, m in enumerate(self.members):
            at_node = ~m.anchored
            conn = m.stations[at_node]
            spl = place_splices(m.length, conn, stock, clearance, m.name)
            pieces = np.diff(np.concatenate([[0.0], spl, [m.length]]))
            cross = [f"node_{int(i):03d}_{int(j):03d}" for i, j in m.nodes[at_node]]
            ends = ["support" if a else "free" for a in (m.anchored[0], m.anchored[-1])]
            bars.append(CutBar(m.name, 2, k, int(m.layer), m.length, m.length_zero, conn.copy(), cross,
                               m.nodes[at_node].copy(), ends[0], ends[1], spl, pieces))
        bars.sort(key=lambda c: c.name)
        return CuttingList(bars, stock, clearance, float(self.info.get("layer_offset", 0.0)),
                           section if section is not None else Tube(0.0417, 0.0035),
                           material if material is not None else Material.gfrp(), float(connector_mass),
                           "bracing", {"pattern": self.pattern, "layers": self.layers})

    def to_dict(self) -> dict:
        return {"format": "gscad.bracing/1", "members": [m.to_dict() for m in self.members],
                "pattern": self.pattern, "offset": self.offset, "shape": list(self.shape), "info": self.info}

    @classmethod
    def from_dict(cls, d: dict, *, where: str = "") -> "Bracing":
        """From ``to_dict()`` output, validated against ``gscad._schema.BRACING`` (InputError naming
        ``where``, the file, and the field)."""
        from gscad import _schema

        _schema.check(d, _schema.BRACING, where or "bracing")
        return cls([BraceMember.from_dict(m) for m in d["members"]], d["pattern"], float(d["offset"]),
                   tuple(d["shape"]), dict(d.get("info") or {}))

    def __repr__(self) -> str:
        n_o = sum(m.direction == "o" for m in self.members)
        extra = f" ({n_o} on the outline)" if n_o else ""
        return f"<Bracing {self.pattern}: {len(self.members)} members{extra}, {self.total_length:.2f} m>"


def _quad_mask(valid: np.ndarray) -> np.ndarray:
    return valid[:-1, :-1] & valid[1:, :-1] & valid[1:, 1:] & valid[:-1, 1:]


def _chains(q: np.ndarray, direction: str) -> list[np.ndarray]:
    """Node chains (k, 2) of continuous members through consecutive braced quads along a diagonal."""
    nq_i, nq_j = q.shape
    out = []
    if direction == "a":  # quad (i, j) -> (i+1, j+1); lines i - j = const
        for d in range(-(nq_j - 1), nq_i):
            i = np.arange(max(d, 0), min(nq_i, nq_j + d))
            j = i - d
            out += [np.concatenate([np.stack([i[a:b], j[a:b]], -1), [[i[b - 1] + 1, j[b - 1] + 1]]])
                    for a, b in _runs(q[i, j])]
    else:  # quad (i, j) -> nodes (i+1, j), (i, j+1); lines i + j = const, walked with j increasing
        for s in range(nq_i + nq_j - 1):
            j = np.arange(max(0, s - nq_i + 1), min(nq_j, s + 1))
            i = s - j
            out += [np.concatenate([np.stack([i[a:b] + 1, j[a:b]], -1), [[i[b - 1], j[b - 1] + 1]]])
                    for a, b in _runs(q[i, j])]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    v = np.concatenate([[False], np.asarray(mask, bool), [False]]).astype(np.int8)
    d = np.diff(v)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def bracing(trimmed: Any, pattern: str = "both", *, layer_offset: float = 0.0, offset: float | None = None,
            where: np.ndarray | None = None, normal_sign: Any = "up", n: int = 16,
            axis_samples: int = 4, outline: bool = False, snap: float = 0.0) -> Bracing:
    """Bracing members of a trimmed grid, measured on the erected geometry.

    Args:
        trimmed: a gscad.compass.TrimmedGrid.
        pattern: one of PATTERNS (see the module docstring).
        layer_offset: e, distance between tube layers, m; the bracing layer 2 sits at +3e/2 (and with
            ``"both"`` the b-diagonals' layer 3 at +5e/2).
        offset: layer 2's offset along the normal, m (overrides 1.5 * layer_offset; layer 3 is e above).
        where: optional (ni - 1, nj - 1) bool mask of the quads to brace (all complete quads by default).
        normal_sign: see gscad.fabrication.layers.layered.
        outline: also triangulate the cut cells along the support outline (members ``brace_o_...`` from
            grid nodes to anchors, on layer 2; see gscad.fabrication.outline).
        snap: with ``outline``, support ends whose cut segment is shorter than this (m) count as anchored
            at their last node, as in StructuralModel.from_grid(snap=...): give the analysis' value.

    Returns:
        Bracing.
    """
    check_trimmed(trimmed)
    e = _check_offset(layer_offset)
    if pattern not in PATTERNS:
        raise InputError(f"bracing pattern {pattern!r} must be one of {', '.join(PATTERNS)}")
    d = 1.5 * e if offset is None else float(offset)
    if not math.isfinite(d):
        raise InputError("the bracing offset must be finite")
    snap = float(snap)
    if not math.isfinite(snap) or snap < 0:
        raise InputError(f"snap {snap!r} m must be a finite number >= 0")
    valid = trimmed.valid
    q = _quad_mask(valid)
    if where is not None:
        where = np.asarray(where, bool)
        if where.shape != q.shape:
            raise InputError(f"where has shape {where.shape}; it must be the quads' {q.shape}")
        q = q & where
    if not q.any():
        raise InputError("the grid has no complete quad to brace (four neighbouring nodes)")
    I, J = np.meshgrid(np.arange(q.shape[0]), np.arange(q.shape[1]), indexing="ij")
    even = (I + J) % 2 == 0
    chains: list[tuple[str, np.ndarray]] = []
    if pattern in ("a", "b", "both"):
        for dr in ("a", "b") if pattern == "both" else (pattern,):
            chains += [(dr, c) for c in _chains(q, dr)]
    else:
        sel = {"quad-a": (q, None), "quad-b": (None, q), "quad-x": (q, q),
               "quad-alternate": (q & even, q & ~even), "quad-checker": (q & even, q & even)}[pattern]
        for dr, m in zip(("a", "b"), sel):
            if m is None:
                continue
            for i, j in zip(*np.nonzero(m)):
                c = [[i, j], [i + 1, j + 1]] if dr == "a" else [[i + 1, j], [i, j + 1]]
                chains.append((dr, np.array(c, int)))
    i0, j0 = trimmed.grid.origin
    surface = trimmed.surface
    # "both": the b-diagonals on their own layer, e above the a-diagonals (they cross at the cell centres)
    layer_b = 3 if pattern == "both" else 2
    d_b = d + e if layer_b == 3 else d
    if surface is None and (d != 0 or d_b != 0):
        raise InputError("a bracing offset needs the grid's surface; use layer_offset=0 and offset=0")
    uv_grid, xyz = trimmed.grid.uv, trimmed.nodes
    uvs = [uv_grid[c[:, 0], c[:, 1]] for _, c in chains]
    pts = [xyz[c[:, 0], c[:, 1]] for _, c in chains]
    offs = [d_b if dr == "b" else d for dr, _ in chains]
    specs = []  # (name, direction, nodes, supports, layer)
    for dr, c in chains:
        line = (c[0, 0] - i0) - (c[0, 1] - j0) if dr == "a" else (c[0, 0] - i0) + (c[0, 1] - j0)
        specs.append((f"brace_{dr}{line:+03d}_{int(c[0, 1]):03d}", dr, c, None, layer_b if dr == "b" else 2))
    if outline:
        sup_xyz = np.asarray(trimmed.supports, float).reshape(-1, 3)
        sup_uv = np.asarray(trimmed.support_uv, float).reshape(-1, 2)
        for ends in outline_sides(trimmed, snap):
            nodes = np.array([e_[1] if e_[0] == "node" else (-1, -1) for e_ in ends], int)
            sups = np.array([e_[1] if e_[0] == "support" else -1 for e_ in ends], int)
            p = np.array([xyz[tuple(e_[1])] if e_[0] == "node" else sup_xyz[e_[1]] for e_ in ends])
            u = np.array([uv_grid[tuple(e_[1])] if e_[0] == "node" else sup_uv[e_[1]] for e_ in ends])
            tags = [f"{e_[1][0]:03d}_{e_[1][1]:03d}" if e_[0] == "node" else f"s{e_[1]:03d}" for e_ in ends]
            pts.append(p)
            uvs.append(u)
            offs.append(d)
            specs.append((f"brace_o_{tags[0]}_{tags[1]}", "o", nodes, sups, 2))
    all_uv = np.concatenate(uvs)
    sign = normal_sign_for(surface, all_uv, normal_sign)
    res = measure_curves(surface, pts, uvs, offs, n=n, axis_samples=axis_samples, sign=sign)
    members = []
    for (name, dr, c, sups, layer), p, r, off in zip(specs, pts, res, offs):
        members.append(BraceMember(name, dr, c, p, r["axis"], r["stations"], float(r["stations_zero"][-1]),
                                   sups, layer, None if off == d else off))
    members.sort(key=lambda m: m.name)
    info = {"pitch": float(trimmed.pitch), "layer_offset": e, "sign": sign,
            "layer_offsets": {str(k): v for k, v in sorted({2: d, layer_b: d_b}.items())}}
    if outline:
        info["outline"] = {"members": sum(m.direction == "o" for m in members), "snap": snap}
    return Bracing(members, pattern, d, tuple(trimmed.grid.shape), info)
