"""Domain surface and cut: the paper's domainSrf, cuttingSrf, gsSrf and support outline (Figs. 15-20).

The compass method cannot mesh a whole surface, so the mesh is grown on a larger *domain* surface
(``extend``) and trimmed by a *cutting* surface (:class:`Plane` or :class:`SurfaceCut`). ``cut`` gives
the part kept (the target gridshell surface gsSrf, a trimmed face) and the support outline, the
exact section of the domain by the cutting surface.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.BRepAlgoAPI import BRepAlgoAPI_Splitter
from OCP.BRepLib import BRepLib
from OCP.BRepTools import BRepTools
from OCP.gp import gp_Pnt2d
from OCP.IntTools import IntTools_FClass2d
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_IN, TopAbs_ON, TopAbs_OUT
from OCP.TopoDS import TopoDS, TopoDS_Face

from gscad import _occ
from gscad.errors import GeometryError, InputError
from gscad.surfaces.cutting import (CuttingSurface, Plane, SurfaceCut, _area, _chain, _outline_edges,
                                    _piece_side, _sample_edge, _shapes, as_cutting, cutting_from_dict)
from gscad.surfaces.boundary import FaceBoundary
from gscad.surfaces.surface import Surface

__all__ = ["extend", "cut", "Cut", "Plane", "SurfaceCut", "CuttingSurface", "SIDES", "EXTEND_FACTOR", "MAX_EXTEND"]

SIDES = ("umin", "umax", "vmin", "vmax")


# ---------------------------------------------------------------------------------------- extend
def _parse_sides(sides: str | Iterable[str]) -> tuple[str, ...]:
    if isinstance(sides, str):
        sides = (sides,)
    try:
        names = tuple(str(s).lower() for s in sides)
    except TypeError as exc:
        raise InputError(f"sides must be a subset of {SIDES}, got {sides!r}") from exc
    bad = [s for s in names if s not in SIDES]
    if bad:
        raise InputError(f"unknown side(s) {bad}: choose among {SIDES}")
    if not names:
        raise InputError(f"sides is empty: choose at least one of {SIDES}")
    return tuple(s for s in SIDES if s in names)


def _boundary_problems(surface: Surface) -> dict[str, str]:
    """Sides that cannot be extended: closed directions (edges that coincide) and collapsed edges."""
    u0, u1, v0, v1 = surface.bounds
    t = np.linspace(0.0, 1.0, 33)
    us, vs = u0 + (u1 - u0) * t, v0 + (v1 - v0) * t
    edge = {
        "umin": surface.evaluate(np.full_like(vs, u0), vs),
        "umax": surface.evaluate(np.full_like(vs, u1), vs),
        "vmin": surface.evaluate(us, np.full_like(us, v0)),
        "vmax": surface.evaluate(us, np.full_like(us, v1)),
    }
    tol = 1e-7 * max(surface.size, 1e-3)
    out: dict[str, str] = {}
    for a, b, d in (("umin", "umax", "u"), ("vmin", "vmax", "v")):
        if np.max(np.linalg.norm(edge[a] - edge[b], axis=-1)) <= tol:
            out[a] = out[b] = (f"the surface is closed in {d} (its {a} and {d}max edges coincide): "
                               "extending there would make it overlap itself")
    for side, pts in edge.items():
        if side not in out and np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=-1)) <= tol:
            out[side] = f"the {side} edge collapses to a point (a pole): it has no length to extend"
    return out


#: Largest extension distance accepted by :func:`extend`: this many times the surface's size (the diagonal
#: of its poles' box), and never more than MAX_EXTEND m.
EXTEND_FACTOR = 10.0
MAX_EXTEND = 10_000.0


def extend(surface: Surface, distance: float, sides: str | Iterable[str] = SIDES, *,
           on_closed: str = "raise") -> Surface:
    """The domain surface: ``surface`` extended by ``distance`` beyond the chosen edges.

    Uses OpenCascade's ``BRepLib::ExtendFace`` (``GeomLib::ExtendSurfByLength`` underneath, with C1
    continuity): each row of control points is continued by ``distance`` along its end tangent. The
    result is a B-spline that equals ``surface`` on the original parameter range (same (u, v), to
    rounding) and joins it with continuous tangent planes (G1). The band added is ``distance`` wide
    (along the iso-curves) where the end tangents of neighbouring control rows are nearly parallel,
    e.g. within 1e-5 on a gently curved 8 x 7-pole patch; it is narrower where they fan out on a
    coarse, strongly curved net (about 15 % at mid-edge on a 3 x 3-pole dome): ask for a little more
    there, or refine the net first.

    Args:
        surface: the design surface (gsSrf before trimming).
        distance: extension length, m, > 0 and at most min(EXTEND_FACTOR x surface.size, MAX_EXTEND)
            (10 x the surface's size, 10 km).
        sides: the edges to extend, a subset of ("umin", "umax", "vmin", "vmax") (default all).
        on_closed: what to do with a side that cannot be extended, i.e. a closed (periodic)
            direction, whose two edges coincide, or an edge collapsed to a pole: "raise"
            (InputError, the default) or "skip" (leave that side as it is, with a warning).

    Returns:
        The extended Surface (non-periodic B-spline; rational if ``surface`` is).

    Raises:
        InputError: distance <= 0 or beyond the limit above, unknown sides, or a closed/collapsed side with on_closed="raise".
        GeometryError: OpenCascade could not extend the face.
    """
    if not isinstance(surface, Surface):
        raise InputError(f"extend takes a gscad Surface, not {type(surface).__name__}")
    try:
        d = float(distance)
    except (TypeError, ValueError) as exc:
        raise InputError(f"extension distance {distance!r} must be a number of metres > 0") from exc
    if not np.isfinite(d) or d <= 0:
        raise InputError(f"extension distance {distance} m must be > 0 (and finite): "
                         "give the width of the band to add around the surface, e.g. 2.0")
    limit = min(MAX_EXTEND, EXTEND_FACTOR * surface.size)
    if d > limit:
        raise InputError(f"extension distance {d:.6g} m is more than {limit:.6g} m, the largest extension "
                         f"accepted ({EXTEND_FACTOR:g} x the surface's size {surface.size:.4g} m, and at most "
                         f"{MAX_EXTEND:g} m): a domain that large is a unit slip or a typo, and its B-spline "
                         "overflows; give a band of a few metres, e.g. 2.0")
    names = _parse_sides(sides)
    if on_closed not in ("raise", "skip"):
        raise InputError(f"on_closed={on_closed!r} must be 'raise' or 'skip'")
    problems = {s: r for s, r in _boundary_problems(surface).items() if s in names}
    if problems:
        if on_closed == "raise":
            keep = tuple(s for s in names if s not in problems)
            raise InputError("; ".join(f"{s}: {r}" for s, r in problems.items())
                             + f". Leave those sides out, e.g. sides={keep or ('vmin', 'vmax')}, "
                             "or pass on_closed='skip'")
        warnings.warn("extend: not extending " + "; ".join(f"{s} ({r})" for s, r in problems.items()),
                      stacklevel=2)
        names = tuple(s for s in names if s not in problems)
        if not names:
            raise InputError("no side of this surface can be extended (all are closed or collapsed)")
    flags = [s in names for s in SIDES]
    out = TopoDS_Face()
    try:
        BRepLib.ExtendFace_s(surface.to_topods(), d, *flags, out)
    except Exception as exc:  # OCC raises Standard_Failure subclasses
        raise GeometryError(f"OpenCascade could not extend the surface by {d} m ({exc}); "
                            "try a smaller distance") from exc
    if out.IsNull():
        raise GeometryError(f"OpenCascade could not extend the surface by {d} m; try a smaller distance")
    bounds = BRepTools.UVBounds_s(out)
    result = Surface(_occ.bspline_surface(BRep_Tool.Surface_s(out), bounds))
    old, new = surface.bounds, result.bounds
    for k, s in enumerate(SIDES):
        grew = (new[k] < old[k]) if k % 2 == 0 else (new[k] > old[k])
        if (s in names) != grew:
            raise GeometryError(f"OpenCascade did not extend the {s} side as asked "
                                f"(bounds {old} became {new}); try a smaller distance")
    return result


# ---------------------------------------------------------------------------------------- cut
@dataclass(repr=False, eq=False)
class Cut:
    """The domain cut by the cutting surface.

    Attributes:
        domain: the domain Surface (domainSrf).
        cutting: the Plane or SurfaceCut (cuttingSrf).
        face_shapes: the kept pieces of the domain (gsSrf), list of trimmed TopoDS_Faces.
        edge_shapes: the section curves (support outline), list of TopoDS_Edges in chain order.
            They are OCC's approximations of the exact intersection (tolerance in
            ``outline_tolerance``); ``outline_points`` are exact.
        outline_points: (n, 3) float, m: points along the outline, in order, spaced about
            ``spacing``; each lies on the domain and on the cutting surface to rounding.
        outline_uv: (n, 2) float: their (u, v) on the domain.
        outline_part: (n,) int: which outline curve (chain of edges) each point belongs to, from 0.
        outline_closed: (k,) bool: whether outline curve k is a closed loop (its last point is then
            not repeated). Closed loops of a plane run counter-clockwise about the plane normal.
        area: area of the kept part, m².
        outline_tolerance: largest OCC tolerance of the outline edges, m.
        spacing: the outline point spacing used, m.
        keep: the ``keep`` option of :func:`cut`.
        dropped_shapes: the pieces on the kept side that ``keep`` left out (TopoDS_Faces).

    The same as build123d objects, made on first use (importing build123d takes seconds): ``face``,
    ``faces``, ``outline_edges``, ``dropped``. They are gscad's own data, in metres;
    :meth:`to_build123d` gives the kept part and its outline in millimetres (build123d's convention)
    or any ``unit``.
    """

    domain: Surface
    cutting: Plane | SurfaceCut
    face_shapes: list
    edge_shapes: list
    outline_points: np.ndarray
    outline_uv: np.ndarray
    outline_part: np.ndarray
    outline_closed: np.ndarray
    area: float
    outline_tolerance: float = 0.0
    spacing: float | None = None
    keep: Any = "all"
    dropped_shapes: list = field(default_factory=list)

    @functools.cached_property
    def faces(self) -> list:
        """The kept pieces, list of build123d Faces."""
        import build123d

        return [build123d.Face(f) for f in self.face_shapes]

    @functools.cached_property
    def face(self) -> Any:
        """The kept part (gsSrf) as a trimmed build123d Face; a build123d Compound of faces when the
        kept part has several pieces (then see ``faces``)."""
        import build123d

        return self.faces[0] if len(self.faces) == 1 else build123d.Compound(self.faces)

    @functools.cached_property
    def outline_edges(self) -> list:
        """The support outline as build123d Edges, in chain order (see ``edge_shapes``)."""
        import build123d

        return [build123d.Edge(e) for e in self.edge_shapes]

    @functools.cached_property
    def dropped(self) -> list:
        """The pieces that ``keep`` left out, build123d Faces."""
        import build123d

        return [build123d.Face(f) for f in self.dropped_shapes]

    @property
    def target(self):
        """The kept face (gsSrf); same as ``face``."""
        return self.face

    def to_build123d(self, unit: Any = "mm"):
        """The kept part and the support outline as a build123d Compound drawn in ``unit`` (default
        'mm'), children labelled ``target`` (the kept faces) and ``outline`` (the section edges)."""
        import build123d as bd

        from gscad.units import scale_shape, unit_scale

        k = 1.0 / unit_scale(unit)
        faces = [bd.Face(scale_shape(f, k)) for f in self.face_shapes]
        edges = [bd.Edge(scale_shape(e, k)) for e in self.edge_shapes]
        return bd.Compound(children=[bd.Compound(children=faces, label="target"),
                                     bd.Compound(children=edges, label="outline")], label="cut")

    @property
    def reaches_domain_boundary(self) -> bool:
        """True when some outline curve is open, i.e. ends on the domain's edge: the kept part then
        touches the edge of the domain there (extend the domain further to close the outline)."""
        return not bool(np.all(self.outline_closed))

    def __repr__(self) -> str:
        loops = ", ".join("closed" if c else "open" for c in self.outline_closed)
        return (f"<Cut by {self.cutting.describe()}: kept area {self.area:.6g} m² in {len(self.faces)} "
                f"piece(s), outline {self.outline_length:.6g} m in {len(self.outline_closed)} curve(s) "
                f"({loops}), {len(self.outline_points)} points>")

    @property
    def outline_length(self) -> float:
        """Length of the support outline, m (polyline through ``outline_points``, closing the loops)."""
        total = 0.0
        for k, closed in enumerate(self.outline_closed):
            p = self.outline_points[self.outline_part == k]
            if closed:
                p = np.vstack([p, p[:1]])
            total += float(np.linalg.norm(np.diff(p, axis=0), axis=-1).sum())
        return total

    def signed_distance(self, u: Any, v: Any) -> np.ndarray:
        """Signed distance of S(u, v) to the cutting surface, m, (...,): > 0 on the kept side."""
        if isinstance(self.cutting, FaceBoundary):  # its loops are in the domain's (u, v)
            u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
            return self.cutting.signed_distance(self.domain.evaluate(u, v), uv=np.stack([u, v], -1))
        return self.cutting.signed_distance(self.domain.evaluate(u, v))

    def inside(self, u: Any, v: Any) -> np.ndarray:
        """True where the domain point S(u, v) is kept. (...,) bool.

        This is the side test ``signed_distance(u, v) >= 0`` (vectorised), except inside the
        ``dropped`` pieces (``keep`` other than "all"): points on the kept side within their (u, v)
        boxes are classified by OCC's 2D classifier (a few µs per point) and are outside when in or
        on a dropped piece.
        """
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        out = self.signed_distance(u, v) >= 0.0
        if not self.dropped_shapes or not out.any():
            return out
        uf, vf, flat = u.reshape(-1), v.reshape(-1), out.reshape(-1).copy()
        for piece in self.dropped_shapes:
            u0, u1, v0, v1 = BRepTools.UVBounds_s(piece)
            idx = np.flatnonzero(flat & (uf >= u0) & (uf <= u1) & (vf >= v0) & (vf <= v1))
            if idx.size:
                classifier = IntTools_FClass2d(piece, 1e-9)
                for i in idx:
                    if classifier.Perform(gp_Pnt2d(float(uf[i]), float(vf[i]))) != TopAbs_OUT:
                        flat[i] = False
        return flat.reshape(out.shape)

    def crossing(self, uv0: Any, uv1: Any, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where straight (u, v) segments cross the cutting surface (e.g. a bar leaving the gsSrf).

        Solves signed_distance(S(uv0 + t (uv1 − uv0))) = 0 for t in [0, 1] (Illinois regula falsi,
        vectorised, to |signed distance| <= tol · domain size).

        Args:
            uv0, uv1: (..., 2) segment ends on the domain.

        Returns:
            (t (...,), uv (..., 2), xyz (..., 3)); NaN where both ends are strictly on the same side.
        """
        a0 = _occ.check_finite("uv0", uv0)
        a1 = _occ.check_finite("uv1", uv1)
        if a0.shape[-1:] != (2,) or a1.shape[-1:] != (2,):
            raise InputError(f"uv0 and uv1 must have shape (..., 2), got {a0.shape} and {a1.shape}")
        a0, a1 = np.broadcast_arrays(a0, a1)
        shape = a0.shape[:-1]
        p0, p1 = a0.reshape(-1, 2), a1.reshape(-1, 2)

        def f(t: np.ndarray, idx: np.ndarray) -> np.ndarray:  # signed distance on segments idx at t
            q = p0[idx] + t[:, None] * (p1[idx] - p0[idx])
            return self.signed_distance(q[:, 0], q[:, 1])

        every = np.arange(len(p0))
        lo, hi = np.zeros(len(p0)), np.ones(len(p0))
        flo, fhi = f(lo, every), f(hi, every)
        ok = flo * fhi <= 0
        stop = tol * max(self.domain.size, 1e-3)
        t = np.where(np.abs(flo) <= np.abs(fhi), lo, hi)
        ft = np.where(np.abs(flo) <= np.abs(fhi), flo, fhi)
        for _ in range(100):
            todo = ok & (np.abs(ft) > stop) & (np.abs(hi - lo) > 1e-15)
            if not todo.any():
                break
            den = fhi - flo
            c = np.where(den != 0, hi - fhi * (hi - lo) / np.where(den != 0, den, 1.0), 0.5 * (lo + hi))
            fc = ft.copy()
            fc[todo] = f(c[todo], every[todo])
            swap = todo & (fc * fhi < 0)
            halve = todo & ~swap
            lo, flo = np.where(swap, hi, lo), np.where(swap, fhi, np.where(halve, 0.5 * flo, flo))
            hi, fhi = np.where(todo, c, hi), np.where(todo, fc, fhi)
            t, ft = np.where(todo, c, t), np.where(todo, fc, ft)
        t = np.where(ok, t, np.nan)
        uv = p0 + t[:, None] * (p1 - p0)
        xyz = self.domain.evaluate(uv[:, 0], uv[:, 1])
        return t.reshape(shape), uv.reshape(shape + (2,)), xyz.reshape(shape + (3,))

    def to_dict(self) -> dict:
        """JSON-ready data (the faces and edges are rebuilt by ``from_dict``, which re-runs ``cut``)."""
        return {
            "type": "cut",
            "domain": self.domain.to_dict(),
            "cutting": self.cutting.to_dict(),
            "spacing": self.spacing,
            "keep": list(self.keep) if isinstance(self.keep, tuple) else self.keep,
            "area": self.area,
            "outline_points": self.outline_points.tolist(),
            "outline_uv": self.outline_uv.tolist(),
            "outline_part": self.outline_part.tolist(),
            "outline_closed": [bool(c) for c in self.outline_closed],
        }

    @classmethod
    def from_dict(cls, data: dict) -> "Cut":
        if data.get("type") != "cut":
            raise InputError("a cut dict must have type 'cut'")
        keep = data.get("keep", "all")
        return cut(Surface.from_dict(data["domain"]), cutting_from_dict(data["cutting"]),
                   spacing=data.get("spacing"), keep=tuple(keep) if isinstance(keep, list) else keep)


def _tool_face(domain: Surface, cutting: Plane | SurfaceCut):
    if isinstance(cutting, Plane):
        poles = domain.poles.reshape(-1, 3)
        centre = 0.5 * (poles.min(axis=0) + poles.max(axis=0))
        return cutting.to_topods(size=1.5 * domain.size + 1.0, center=centre)
    return cutting.to_topods()


def _miss_message(domain: Surface, cutting: Plane | SurfaceCut, pts: np.ndarray, sd: np.ndarray) -> str:
    kept = float(np.mean(sd > 0)) > 0.5
    what = ("the whole surface is on the kept side: nothing is cut away" if kept
            else "the whole surface is on the removed side: nothing is kept")
    tol = 1e-7 * max(domain.size, 1e-3)
    if (sd.min() > -tol) if kept else (sd.max() > -tol):  # the nearest point is on the plane
        what += "; it only touches the surface, along an edge or at a point"
    extend_hint = ", or extend the surface (gscad.surfaces.extend) so that it crosses the cutting surface"
    name = cutting.describe()
    if isinstance(cutting, Plane) and cutting.is_horizontal:
        z = pts[..., 2]
        return (f"{name} misses the surface ({what}): the surface lies between z = {z.min():.6g} and "
                f"z = {z.max():.6g} m; choose a plane height in that range{extend_hint}")
    hint = ("move the plane" if isinstance(cutting, Plane)
            else "move the cutting surface, or flip it (SurfaceCut(..., flip=True))")
    return (f"{name} misses the surface ({what}): the signed distances of the surface to it range "
            f"from {sd.min():.6g} to {sd.max():.6g} m; {hint}{extend_hint}")


def _refine(domain: Surface, cutting: Plane | SurfaceCut, uv: np.ndarray, max_iter: int = 30) -> np.ndarray:
    """Newton (minimum-norm steps in (u, v)) onto signed_distance(S(u, v)) = 0. uv: (n, 2)."""
    u, v = uv[:, 0].copy(), uv[:, 1].copy()
    u0, u1, v0, v1 = domain.bounds
    scale = max(domain.size, 1e-3)
    for _ in range(max_iter):
        d = domain.derivatives(u, v, 1)
        p, su, sv = d[:, 0, 0], d[:, 1, 0], d[:, 0, 1]
        if isinstance(cutting, Plane):
            n = np.broadcast_to(np.asarray(cutting.normal), p.shape)
            g = cutting.signed_distance(p)
        else:
            _, foot, n = cutting.closest(p)
            g = np.einsum("ij,ij->i", p - foot, n)
        gu, gv = np.einsum("ij,ij->i", su, n), np.einsum("ij,ij->i", sv, n)
        den = gu * gu + gv * gv
        ok = den > 0
        step = np.where(ok, -g / np.where(ok, den, 1.0), 0.0)
        u, v = np.clip(u + step * gu, u0, u1), np.clip(v + step * gv, v0, v1)
        if np.max(np.abs(g)) <= 1e-14 * scale:
            break
    return np.stack([u, v], -1)


def _select(pieces: list, areas: list[float], keep: Any) -> list[int]:
    if keep == "all":
        return list(range(len(pieces)))
    if keep == "largest":
        return [int(np.argmax(areas))]
    u, v = keep
    hits = [k for k, p in enumerate(pieces)
            if IntTools_FClass2d(p, 1e-9).Perform(gp_Pnt2d(float(u), float(v))) in (TopAbs_IN, TopAbs_ON)]
    if not hits:
        raise GeometryError(f"keep=({u:g}, {v:g}): that domain point is not in any kept piece "
                            "(it is on the removed side or outside the domain); pick (u, v) inside "
                            "the part to keep")
    return hits


def _cut_by_boundary(domain: Surface, boundary: FaceBoundary, spacing: float | None) -> Cut:
    """The domain cut by a CAD face's own trim: the kept part is the face (on the domain), the support
    outline its outer loop; holes are free edges (they are not in the outline)."""
    boundary = boundary.on_domain(domain)
    scale = max(domain.size, 1e-3)
    spacing = scale / 200.0 if spacing is None else float(spacing)
    if not (np.isfinite(spacing) and spacing > 0):
        raise InputError(f"outline spacing {spacing} m must be > 0")
    face = boundary.to_topods()
    uv = boundary.loop_samples(0, spacing)
    edges = [TopoDS.Edge(e) for e in _shapes(BRepTools.OuterWire_s(face), TopAbs_EDGE)]
    return Cut(domain=domain, cutting=boundary, face_shapes=[face], edge_shapes=edges,
               outline_points=domain.evaluate(uv[:, 0], uv[:, 1]), outline_uv=uv,
               outline_part=np.zeros(len(uv), int), outline_closed=np.array([True]),
               area=float(_area(face, domain)),
               outline_tolerance=max(BRep_Tool.Tolerance_s(e) for e in edges),
               spacing=spacing, keep="all", dropped_shapes=[])


def cut(domain: Surface, cutting: Any, *, spacing: float | None = None, keep: Any = "all",
        unit: Any = None) -> Cut:
    """Cut the domain surface by the cutting surface: the kept part (gsSrf) and the support outline.

    Args:
        domain: the domain Surface (usually ``extend(surface, d)``).
        cutting: a Plane, a SurfaceCut, or a Surface/face (wrapped as SurfaceCut: kept side along its
            normal Su × Sv).
        spacing: distance between outline points, m (default: domain size / 200).
        keep: which pieces on the kept side to keep: "all" (default), "largest" (by area; drops
            stray pieces such as the corner "ears" an extension can lift above the ground), or a
            domain parameter (u, v): the piece(s) containing it.
        unit: the length unit of a ``cutting`` face (default 'mm' for a build123d/cadquery face,
            'm' for a TopoDS_Face; see :func:`gscad.surfaces.cutting.as_cutting`).

    Returns:
        A :class:`Cut`. Its outline is made of the edges of the kept pieces that lie on the cutting
        surface, so with ``keep="largest"`` it is the support outline of that piece only.

    Raises:
        GeometryError: the cutting surface misses the domain (nothing kept or nothing cut); the
            message says where the surface lies.
    """
    if not isinstance(domain, Surface):
        raise InputError(f"cut takes a gscad Surface as domain, not {type(domain).__name__}")
    cutting = as_cutting(cutting, unit)
    if isinstance(cutting, FaceBoundary):
        return _cut_by_boundary(domain, cutting, spacing)
    if isinstance(keep, list):
        keep = tuple(keep)
    if not (keep in ("all", "largest") or (isinstance(keep, tuple) and len(keep) == 2
                                           and all(np.isfinite(float(x)) for x in keep))):
        raise InputError(f"keep={keep!r} must be 'all', 'largest' or a domain parameter (u, v)")
    scale = max(domain.size, 1e-3)
    if spacing is None:
        spacing = scale / 200.0
    spacing = float(spacing)
    if not (np.isfinite(spacing) and spacing > 0):
        raise InputError(f"outline spacing {spacing} m must be > 0")

    nu = max(4 * (domain.poles.shape[0] + domain.degrees[0]), 33)
    nv = max(4 * (domain.poles.shape[1] + domain.degrees[1]), 33)
    uu, vv = domain.sample_grid(nu, nv)
    pts = domain.evaluate(uu, vv)
    sd = cutting.signed_distance(pts)

    face, tool = domain.to_topods(), _tool_face(domain, cutting)
    try:
        splitter = BRepAlgoAPI_Splitter()
        splitter.SetArguments(_occ.list_of_shapes([face]))
        splitter.SetTools(_occ.list_of_shapes([tool]))
        splitter.Build()
        ok = splitter.IsDone()
    except Exception as exc:
        raise GeometryError(f"OpenCascade could not split the domain with {cutting.describe()} "
                            f"({exc})") from exc
    if not ok:
        raise GeometryError(f"OpenCascade could not split the domain with {cutting.describe()}")
    pieces = [_occ.as_face(f) for f in _shapes(splitter.Shape(), TopAbs_FACE)]
    sides = [_piece_side(p, domain, cutting) for p in pieces]
    kept = [p for p, side in zip(pieces, sides) if side > 0]
    if not kept or len(kept) == len(pieces):
        raise GeometryError(_miss_message(domain, cutting, pts, sd))
    areas = [_area(p, domain) for p in kept]
    chosen = _select(kept, areas, keep)
    dropped = [p for k, p in enumerate(kept) if k not in chosen]
    kept, areas = [kept[k] for k in chosen], [areas[k] for k in chosen]

    edges = _outline_edges(kept, domain, cutting, scale)
    if not edges:  # pragma: no cover - a split piece always has a cut edge
        raise GeometryError(_miss_message(domain, cutting, pts, sd))
    tolerance = max(BRep_Tool.Tolerance_s(e) for e, _ in edges)
    segments = [_sample_edge(e, piece, spacing) for e, piece in edges]
    chains = _chain(segments, tol=max(1e-6 * scale, 4.0 * tolerance))
    points, uvs, part, closed, ordered = [], [], [], [], []
    for k, (order, p, is_closed) in enumerate(chains):
        uv = p[:, 3:].copy()
        lost = ~np.all(np.isfinite(uv), axis=1)
        if lost.any():
            uv[lost] = domain.closest_point(p[lost, :3])[0]
        uv = _refine(domain, cutting, uv)
        q = domain.evaluate(uv[:, 0], uv[:, 1])
        if is_closed:
            if isinstance(cutting, Plane):
                axis = np.asarray(cutting.normal)
            else:
                axis = cutting.closest(q)[2].mean(axis=0)
            c = q - q.mean(axis=0)
            if np.cross(c, np.roll(c, -1, axis=0)).sum(axis=0) @ axis < 0:
                q, uv = q[::-1], uv[::-1]
                order = order[::-1]
        points.append(q), uvs.append(uv), part.append(np.full(len(q), k)), closed.append(is_closed)
        ordered.extend(order)
    return Cut(
        domain=domain, cutting=cutting, face_shapes=kept, edge_shapes=[edges[i][0] for i in ordered],
        outline_points=np.vstack(points), outline_uv=np.vstack(uvs),
        outline_part=np.concatenate(part).astype(int), outline_closed=np.array(closed, dtype=bool),
        area=float(sum(areas)), outline_tolerance=float(tolerance), spacing=spacing, keep=keep,
        dropped_shapes=dropped,
    )
