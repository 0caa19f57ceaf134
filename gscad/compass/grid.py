"""The compass net as data: ``Grid`` (the net on the domain surface) and ``TrimmedGrid`` (after the cut).

Index convention. Node ``(i, j)`` of a grid of shape ``(ni, nj)``; ``origin = (i0, j0)`` is the crossing
O of the two guides. Guide 0 runs along i (j = j0), guide 1 along j (i = i0).

Bar families. Family 0 = bars along i (j fixed, ``index = j``); family 1 = bars along j (i fixed,
``index = i``). A bar is a maximal run of at least two consecutive valid nodes; it stops at a missing
node.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from gscad import _schema
from gscad._files import write_json
from gscad.errors import InputError
from gscad.units import Unit, unit_scale

if TYPE_CHECKING:  # pragma: no cover
    from gscad.compass.guides import GuideCurves
    from gscad.surfaces.surface import Surface

__all__ = ["NodeStatus", "Bar", "Grid", "TrimmedBar", "TrimmedGrid"]

FORMAT = "gscad.grid/1"
TRIMMED_FORMAT = "gscad.trimmed_grid/1"


class NodeStatus(enum.IntEnum):
    """Why a node of the grid is (or is not) there. Codes <= GUIDE are valid nodes."""

    OK = 0  #: node built by the compass in a quadrant
    GUIDE = 1  #: node of a guide curve (the origin included)
    OUTSIDE_DOMAIN = 2  #: the solution (u, v) lies outside the domain surface's bounds
    CIRCLE_MISSES = 3  #: |A - B| >= 2 w: the two spheres' circle does not exist
    LOCKED_SHEAR = 4  #: the shear angle passes the locking limit
    NEWTON_FAILED = 5  #: Newton did not converge (the circle misses the surface)
    NOT_REACHED = 6  #: a parent node is missing, so this node cannot be built
    TRIMMED = 7  #: removed by the cutting surface (TrimmedGrid only)
    WRONG_ROOT = 8  #: Newton converged to the old node P(i-1, j-1) (degenerate cell)


VALID_MAX = int(NodeStatus.GUIDE)


# ---------------------------------------------------------------------------------------------- io
def _nan_list(a: np.ndarray) -> Any:
    """Nested lists with None for NaN (JSON has no NaN)."""
    a = np.asarray(a, dtype=float)
    obj = a.astype(object)
    obj[np.isnan(a)] = None
    return obj.tolist()


def _from_nan_list(data: Any, shape_tail: tuple[int, ...] = ()) -> np.ndarray:
    a = np.array(data, dtype=float)
    if a.size == 0 and shape_tail:
        a = a.reshape((0,) + shape_tail)
    return a


def read_json(path: str | Path, fmt: str) -> dict:
    """The decoded JSON object of ``path`` (InputError naming the file on any read or decoding failure);
    ``fmt`` is the format the caller expects, checked by its schema (gscad._schema)."""
    return _schema.read(path)[0]


def _surface_from_dict(data: dict | None, where: str = ""):
    if data is None:
        return None
    from gscad.surfaces.surface import Surface

    return Surface.from_dict(data, where=where, field="surface")


def _cutting_to_dict(cutting: Any) -> dict | None:
    if cutting is None:
        return None
    if hasattr(cutting, "to_dict"):
        return cutting.to_dict()
    if hasattr(cutting, "point") and hasattr(cutting, "normal"):
        return {"type": "plane", "point": np.asarray(cutting.point, float).tolist(),
                "normal": np.asarray(cutting.normal, float).tolist()}
    return {"type": type(cutting).__name__}


def _cutting_from_dict(data: dict | None) -> Any:
    """Rebuild a cutting object from its dict (gscad.surfaces.cutting); the dict itself if unknown."""
    if data is None:
        return None
    try:
        from gscad.surfaces.cutting import cutting_from_dict
    except ImportError:  # pragma: no cover - the surfaces stage is always there in a release
        return data
    try:
        return cutting_from_dict(data)
    except Exception:  # noqa: BLE001 - an unknown kind stays a plain dict
        return data


def _check_grid_fields(f: dict, where: str, prefix: str = "") -> None:
    """The checks of a grid the schema cannot state: the origin inside the grid, and nodes/uv finite at
    every valid node (status <= GUIDE; a removed node's coordinates are null and ignored)."""
    ni, nj = (int(n) for n in f["shape"])
    i0, j0 = (int(n) for n in f["origin"])
    if not (i0 < ni and j0 < nj):
        raise _schema.fail(where, f"field '{prefix}origin' {[i0, j0]} must be inside the grid's shape {[ni, nj]}")
    valid = f["status"] <= VALID_MAX
    for name in ("nodes", "uv"):
        bad = valid & ~np.isfinite(f[name]).all(axis=-1)
        if bad.any():
            i, j = (int(x) for x in np.argwhere(bad)[0])
            raise _schema.fail(where, f"field '{prefix}{name}' must be finite numbers at node ({i}, {j}): its "
                                      f"status {int(f['status'][i, j])} says the node exists (null only where the "
                                      f"status is > {VALID_MAX})")


# ---------------------------------------------------------------------------------------------- bars
@dataclass
class Bar:
    """A continuous run of grid nodes.

    family: 0 (along i, j fixed) or 1 (along j, i fixed); index: the fixed j (family 0) or i (family 1).
    nodes: (k, 2) int, the (i, j) of its nodes in order. points: (k, 3) float, m.
    """

    family: int
    index: int
    nodes: np.ndarray
    points: np.ndarray

    @property
    def length(self) -> float:
        """Polyline length, m."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())

    @property
    def name(self) -> str:
        return f"bar_{'ij'[self.family]}{self.index:03d}_{int(self.nodes[0, self.family]):03d}"

    def to_dict(self) -> dict:
        return {"family": int(self.family), "index": int(self.index), "nodes": self.nodes.tolist(),
                "points": self.points.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Bar":
        return cls(int(d["family"]), int(d["index"]), np.array(d["nodes"], dtype=int).reshape(-1, 2),
                   np.array(d["points"], dtype=float).reshape(-1, 3))


def runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D mask as (start, stop) half-open, only runs of length >= 2."""
    v = np.concatenate([[False], np.asarray(valid, bool), [False]])
    d = np.diff(v.astype(np.int8))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops) if b - a >= 2]


def _edge(points: np.ndarray, kind: str):
    import build123d as bd

    pts = [tuple(map(float, p)) for p in points]
    if kind == "polyline" or len(pts) == 2:
        return bd.Wire.make_polygon(pts, close=False) if len(pts) > 2 else bd.Edge.make_line(*pts)
    return bd.Edge.make_spline(pts)


def _family_compounds(bars: list, kind: str, scale: float = 1.0) -> list:
    """The bars (with at least two points) as named edges, one build123d Compound per family
    (labels ``family_0``, ``family_1``), lengths divided by ``scale`` (metres per unit)."""
    import build123d as bd

    fams = []
    for fam in (0, 1):
        children = []
        for bar in bars:
            if bar.family != fam or len(bar.points) < 2:
                continue
            e = _edge(np.asarray(bar.points, float) / scale, kind)
            e.label = bar.name
            children.append(e)
        fams.append(bd.Compound(children=children, label=f"family_{fam}"))
    return fams


# ---------------------------------------------------------------------------------------------- Grid
@dataclass
class Grid:
    """A compass (Chebyshev) net on a domain surface.

    nodes: (ni, nj, 3) float, m, NaN where there is no node. uv: (ni, nj, 2) float, NaN likewise.
    status: (ni, nj) int8, ``NodeStatus`` codes. origin: (i0, j0), the guides' crossing. pitch: w, m.
    surface: the domain Surface. guides: the GuideCurves used (optional). locking_angle: the shear
    limit used, rad.
    """

    nodes: np.ndarray
    uv: np.ndarray
    status: np.ndarray
    origin: tuple[int, int]
    pitch: float
    surface: "Surface | None" = None
    guides: "GuideCurves | None" = None
    locking_angle: float | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.nodes = np.asarray(self.nodes, dtype=float)
        self.uv = np.asarray(self.uv, dtype=float)
        self.status = np.asarray(self.status, dtype=np.int8)
        self.origin = (int(self.origin[0]), int(self.origin[1]))
        self.pitch = float(self.pitch)
        ni, nj = self.status.shape
        if self.nodes.shape != (ni, nj, 3) or self.uv.shape != (ni, nj, 2):
            raise InputError(f"grid arrays disagree: nodes {self.nodes.shape}, uv {self.uv.shape}, "
                             f"status {self.status.shape}")

    # -------------------------------------------------------------- basic views
    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.status.shape)  # type: ignore[return-value]

    @property
    def valid(self) -> np.ndarray:
        """(ni, nj) bool: where a node exists."""
        return (self.status <= VALID_MAX) & np.isfinite(self.nodes[..., 0])

    @property
    def n_nodes(self) -> int:
        return int(self.valid.sum())

    def status_counts(self) -> dict[str, int]:
        """How many grid positions have each status (names of ``NodeStatus``)."""
        out = {}
        for s in NodeStatus:
            n = int((self.status == s).sum())
            if n:
                out[s.name] = n
        return out

    def bars(self) -> list[Bar]:
        """The bars of both families (family 0 first, then family 1), each a maximal run of valid nodes."""
        valid = self.valid
        ni, nj = valid.shape
        out: list[Bar] = []
        for j in range(nj):
            for a, b in runs(valid[:, j]):
                idx = np.stack([np.arange(a, b), np.full(b - a, j)], axis=1)
                out.append(Bar(0, j, idx, self.nodes[a:b, j].copy()))
        for i in range(ni):
            for a, b in runs(valid[i, :]):
                idx = np.stack([np.full(b - a, i), np.arange(a, b)], axis=1)
                out.append(Bar(1, i, idx, self.nodes[i, a:b].copy()))
        return out

    def quads(self) -> np.ndarray:
        """Cells whose four corners exist: (q, 4, 2) int, corners (i,j), (i+1,j), (i+1,j+1), (i,j+1)."""
        v = self.valid
        ok = v[:-1, :-1] & v[1:, :-1] & v[1:, 1:] & v[:-1, 1:]
        i, j = np.nonzero(ok)
        corners = np.stack([np.stack([i, j], -1), np.stack([i + 1, j], -1),
                            np.stack([i + 1, j + 1], -1), np.stack([i, j + 1], -1)], axis=1)
        return corners.astype(np.int64).reshape(-1, 4, 2)

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Edges between existing neighbours: (ea (e, 2, 2) int along i, eb (e', 2, 2) int along j)."""
        v = self.valid
        i, j = np.nonzero(v[:-1, :] & v[1:, :])
        ea = np.stack([np.stack([i, j], -1), np.stack([i + 1, j], -1)], axis=1)
        i, j = np.nonzero(v[:, :-1] & v[:, 1:])
        eb = np.stack([np.stack([i, j], -1), np.stack([i, j + 1], -1)], axis=1)
        return ea.reshape(-1, 2, 2), eb.reshape(-1, 2, 2)

    def trim(self, cutting: Any, **kwargs: Any) -> "TrimmedGrid":
        """Cut the net by a cutting surface (``signed_distance(xyz) > 0`` is kept) or by a
        ``gscad.surfaces.domain.Cut`` (only nodes where ``Cut.inside`` stay, so the pieces the Cut
        dropped go too; supports ordered along its outline). ``islands=True`` keeps pieces not
        connected to the main one. See ``gscad.compass.trim.trim_grid``."""
        from gscad.compass.trim import trim_grid

        return trim_grid(self, cutting, **kwargs)

    # -------------------------------------------------------------- serialisation
    def to_dict(self) -> dict:
        """JSON-ready dict; the surface is stored with Surface.to_dict, NaN as null."""
        return {
            "format": FORMAT,
            "shape": list(self.shape),
            "origin": list(self.origin),
            "pitch": self.pitch,
            "locking_angle": self.locking_angle,
            "nodes": _nan_list(self.nodes),
            "uv": _nan_list(self.uv),
            "status": self.status.astype(int).tolist(),
            "surface": None if self.surface is None else self.surface.to_dict(),
            "guides": None if self.guides is None else self.guides.to_dict(),
            "info": self.info,
        }

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "") -> "Grid":
        """From ``to_dict()`` output, validated against ``gscad._schema.GRID`` (InputError naming ``where``,
        the file, and the field). Nodes and uv may be null (NaN) only where the status says there is no
        node (a code > GUIDE)."""
        where = where or "grid"
        f = _schema.check(data, _schema.GRID, where)
        _check_grid_fields(f, where)
        surface = _surface_from_dict(data.get("surface"), where)
        guides = None
        if data.get("guides") is not None and surface is not None:
            from gscad.compass.guides import GuideCurves

            guides = _schema.built(where, "guides", lambda: GuideCurves.from_dict(data["guides"], surface))
        return cls(nodes=f["nodes"], uv=f["uv"], status=f["status"], origin=tuple(f["origin"]),
                   pitch=float(f["pitch"]), surface=surface, guides=guides,
                   locking_angle=data.get("locking_angle"), info=dict(data.get("info") or {}))

    def save_json(self, path: str | Path) -> Path:
        """Write the grid as JSON, atomically. Returns the path."""
        return write_json(path, self.to_dict())

    @classmethod
    def load_json(cls, path: str | Path) -> "Grid":
        """Read a grid written by ``save_json`` (InputError naming the file and the field if it is not one)."""
        data, where = _schema.read(path)
        return cls.from_dict(data, where=where)

    def to_build123d(self, kind: Literal["spline", "polyline"] = "spline", unit: Unit = "mm"):
        """The bars as a build123d Compound of named edges (labels ``bar_i012_003``) for ocp_vscode.

        Drawn in ``unit`` (default 'mm', build123d's convention, so ``build123d.export_step`` with its
        default unit writes the right size; 'm' for gscad's metres; see :mod:`gscad.units`).
        """
        import build123d as bd

        fams = _family_compounds(self.bars(), kind, unit_scale(unit))
        return bd.Compound(children=fams, label="compass_grid")

    def __repr__(self) -> str:
        return (f"<Grid {self.shape[0]}x{self.shape[1]}, {self.n_nodes} nodes, pitch {self.pitch:g} m, "
                f"origin {self.origin}>")


# ---------------------------------------------------------------------------------------------- trimmed
EndKind = Literal["support", "free"]


@dataclass
class TrimmedBar:
    """A bar of the trimmed net.

    nodes: (k, 2) int, kept grid nodes in order. points: (m, 3) float, m — the polyline the bar follows,
    including the exact cut points on the outline at ends that were cut (m = k, k + 1 or k + 2).
    uv: (m, 2) float. start_kind / end_kind: "support" (cut by the cutting surface) or "free" (stops
    at a missing node). start_extra / end_extra: length of the partial end segment (last kept node →
    cut point), m, 0 when not cut.
    """

    family: int
    index: int
    nodes: np.ndarray
    points: np.ndarray
    uv: np.ndarray
    start_kind: EndKind = "free"
    end_kind: EndKind = "free"
    start_extra: float = 0.0
    end_extra: float = 0.0

    @property
    def length(self) -> float:
        """Sum of the polyline's chords, m (interior segments are exactly the pitch)."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())

    @property
    def name(self) -> str:
        first = int(self.nodes[0, self.family]) if len(self.nodes) else 0
        return f"bar_{'ij'[self.family]}{self.index:03d}_{first:03d}"

    def to_dict(self) -> dict:
        return {"family": int(self.family), "index": int(self.index), "nodes": self.nodes.tolist(),
                "points": self.points.tolist(), "uv": self.uv.tolist(), "start_kind": self.start_kind,
                "end_kind": self.end_kind, "start_extra": float(self.start_extra),
                "end_extra": float(self.end_extra)}

    @classmethod
    def from_dict(cls, d: dict) -> "TrimmedBar":
        return cls(int(d["family"]), int(d["index"]), np.array(d["nodes"], dtype=int).reshape(-1, 2),
                   np.array(d["points"], dtype=float).reshape(-1, 3),
                   np.array(d["uv"], dtype=float).reshape(-1, 2), d["start_kind"], d["end_kind"],
                   float(d["start_extra"]), float(d["end_extra"]))


@dataclass
class TrimmedGrid:
    """The net after trimming by a cutting surface.

    grid: the untrimmed Grid. cutting: the cutting object (``signed_distance(xyz) > 0`` kept).
    nodes: (ni, nj, 3) float, NaN beyond the cut; status: (ni, nj) int8 (TRIMMED where cut away).
    bars: the TrimmedBars. supports: (s, 3) float, the cut points ordered along the outline;
    support_uv: (s, 2); support_bar: (s,) int, index into ``bars``; support_end: (s,) int, 0 = the
    bar's start, 1 = its end.
    """

    grid: Grid
    cutting: Any
    nodes: np.ndarray
    status: np.ndarray
    bars: list[TrimmedBar]
    supports: np.ndarray
    support_uv: np.ndarray
    support_bar: np.ndarray
    support_end: np.ndarray

    @property
    def pitch(self) -> float:
        return self.grid.pitch

    @property
    def surface(self):
        return self.grid.surface

    @property
    def valid(self) -> np.ndarray:
        return (self.status <= VALID_MAX) & np.isfinite(self.nodes[..., 0])

    @property
    def total_length(self) -> float:
        return float(sum(b.length for b in self.bars))

    def to_dict(self) -> dict:
        return {
            "format": TRIMMED_FORMAT,
            "grid": self.grid.to_dict(),
            "cutting": _cutting_to_dict(self.cutting),
            "status": self.status.astype(int).tolist(),
            "bars": [b.to_dict() for b in self.bars],
            "supports": self.supports.tolist(),
            "support_uv": self.support_uv.tolist(),
            "support_bar": self.support_bar.astype(int).tolist(),
            "support_end": self.support_end.astype(int).tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "") -> "TrimmedGrid":
        """From ``to_dict()`` output, validated against ``gscad._schema.TRIMMED_GRID`` (InputError naming
        ``where``, the file, and the field): every bar point and support finite, indices in range."""
        where = where or "trimmed grid"
        f = _schema.check(data, _schema.TRIMMED_GRID, where)
        _check_grid_fields(f["grid"], where, "grid.")
        ni, nj = (int(n) for n in f["grid"]["shape"])
        for k, b in enumerate(f["bars"]):
            idx = b["nodes"]
            if len(idx) and (idx[:, 0].max() >= ni or idx[:, 1].max() >= nj):
                raise _schema.fail(where, f"field 'bars[{k}].nodes' must be grid indices below ({ni}, {nj}), "
                                          f"got {idx.max(axis=0).tolist()}")
        kept = (f["status"] <= VALID_MAX) & ~(f["grid"]["status"] <= VALID_MAX)
        if kept.any():
            i, j = (int(x) for x in np.argwhere(kept)[0])
            raise _schema.fail(where, f"field 'status' keeps node ({i}, {j}) (code {int(f['status'][i, j])}) that "
                                      f"the grid does not have (grid.status {int(f['grid']['status'][i, j])})")
        grid = Grid.from_dict(data["grid"], where=where)
        status = f["status"].astype(np.int8)
        nodes = grid.nodes.copy()
        nodes[status > VALID_MAX] = np.nan
        bars = [TrimmedBar(int(b["family"]), int(b["index"]), b["nodes"], b["points"], b["uv"], b["start_kind"],
                           b["end_kind"], float(b["start_extra"]), float(b["end_extra"])) for b in f["bars"]]
        cut = data.get("cutting")
        if isinstance(cut, dict) and cut.get("type") in ("plane", "surface_cut", "face_boundary"):
            from gscad.surfaces.cutting import cutting_from_dict

            cutting = _schema.built(where, "cutting", lambda: cutting_from_dict(cut))
        else:  # a cutting object gscad does not know is kept as its dict (as written by _cutting_to_dict)
            cutting = _cutting_from_dict(cut)
        return cls(grid=grid, cutting=cutting, nodes=nodes, status=status,
                   bars=bars, supports=f["supports"], support_uv=f["support_uv"], support_bar=f["support_bar"],
                   support_end=f["support_end"])

    def save_json(self, path: str | Path) -> Path:
        return write_json(path, self.to_dict())

    @classmethod
    def load_json(cls, path: str | Path) -> "TrimmedGrid":
        """Read a trimmed grid written by ``save_json`` (InputError naming the file and the field if it is
        not one: gscad fabricate and gscad analyse read their grid.json here)."""
        data, where = _schema.read(path)
        return cls.from_dict(data, where=where)

    def to_build123d(self, kind: Literal["spline", "polyline"] = "polyline", unit: Unit = "mm"):
        """Bars as named edges/wires (families as sub-compounds) plus the support points as vertices.

        Drawn in ``unit`` (default 'mm', build123d's convention, so ``build123d.export_step`` with its
        default unit writes the right size; 'm' for gscad's metres; see :mod:`gscad.units`).
        """
        import build123d as bd

        scale = unit_scale(unit)
        fams = _family_compounds(self.bars, kind, scale)
        verts = [bd.Vertex(*map(float, np.asarray(p, float) / scale)) for p in self.supports]
        for k, vx in enumerate(verts):
            vx.label = f"support_{k:03d}"
        fams.append(bd.Compound(children=verts, label="supports"))
        return bd.Compound(children=fams, label="trimmed_grid")

    def __repr__(self) -> str:
        return (f"<TrimmedGrid {len(self.bars)} bars, {int(self.valid.sum())} nodes, "
                f"{len(self.supports)} supports, {self.total_length:.2f} m of bar>")
