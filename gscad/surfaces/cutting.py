"""Cutting surfaces (the paper's cuttingSrf): a plane or any surface, with a vectorised side test.

A cutting surface splits space in two: the *kept* side, where ``signed_distance > 0``, and the
removed side. The gridshell (gsSrf) is the part of the domain surface on the kept side; the support
outline is where the domain crosses the cutting surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d
from OCP.BRepTools import BRepTools
from OCP.GCPnts import GCPnts_AbscissaPoint, GCPnts_UniformAbscissa
from OCP.gp import gp_Pnt2d, gp_Vec2d
from OCP.IntTools import IntTools_FClass2d
from OCP.TopAbs import TopAbs_EDGE, TopAbs_IN
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS

from gscad import _occ
from gscad.errors import InputError
from gscad.surfaces.boundary import FaceBoundary
from gscad.surfaces.surface import Surface
from gscad.units import Unit, scale_shape, unit_scale

if TYPE_CHECKING:  # pragma: no cover
    import build123d

__all__ = ["Plane", "SurfaceCut", "CuttingSurface", "cutting_from_dict", "as_cutting"]


def _points(xyz: Any) -> np.ndarray:
    try:
        p = np.asarray(xyz, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError("points must be an (..., 3) array of numbers") from exc
    if p.ndim == 0 or p.shape[-1] != 3:
        raise InputError(f"points must have shape (..., 3), got {p.shape}")
    return _occ.check_finite("points", p)


def _vector3(name: str, value: Any) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be three numbers (x, y, z)") from exc
    if a.shape != (3,):
        raise InputError(f"{name} must be three numbers (x, y, z), got {a.size}")
    return _occ.check_finite(name, a)


@dataclass(frozen=True, init=False)
class Plane:
    """A cutting plane; the kept side is the side its normal points to.

    ``Plane(z=0.0)`` is the horizontal ground plane keeping everything above it (the gridshell stands
    on the ground); ``Plane(point=(x, y, z), normal=(nx, ny, nz))`` is any plane. The normal is stored
    as a unit vector and ``point`` as the point of the plane nearest the origin, so equal planes
    compare equal.

    Attributes:
        point: (3,) tuple, m: the foot of the origin on the plane.
        normal: (3,) tuple, unit: points to the kept side.
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]

    def __init__(self, z: float | None = None, *, point: Any = None, normal: Any = (0.0, 0.0, 1.0)) -> None:
        n = _vector3("normal", normal)
        length = float(np.linalg.norm(n))
        if length < 1e-12:
            raise InputError("the plane normal (0, 0, 0) has no direction: give e.g. normal=(0, 0, 1)")
        n = n / length
        if z is not None and point is not None:
            raise InputError("give either z= (a horizontal plane) or point= and normal=, not both")
        if z is not None:
            zz = _occ.check_finite("z", np.asarray(float(z)))
            p = np.array([0.0, 0.0, float(zz)])
        elif point is not None:
            p = _vector3("point", point)
        else:
            p = np.zeros(3)
        foot = float(p @ n) * n
        object.__setattr__(self, "point", tuple(float(x) + 0.0 for x in foot))  # + 0.0: no -0.0
        object.__setattr__(self, "normal", tuple(float(x) + 0.0 for x in n))

    @property
    def offset(self) -> float:
        """Signed distance of the plane from the origin along the normal, m (point = offset · normal)."""
        return float(np.dot(self.point, self.normal))

    @property
    def is_horizontal(self) -> bool:
        """True when the normal is ±z."""
        return abs(abs(self.normal[2]) - 1.0) < 1e-12

    @property
    def z(self) -> float | None:
        """Height of a horizontal plane, m; None for an inclined plane."""
        return self.point[2] if self.is_horizontal else None

    def signed_distance(self, xyz: Any) -> np.ndarray:
        """Signed distance of points to the plane, m: > 0 on the kept side (exact).

        Args:
            xyz: (..., 3) float, m.

        Returns:
            (...,) float, m.
        """
        p = _points(xyz)
        return (p - np.asarray(self.point)) @ np.asarray(self.normal)

    def flipped(self) -> "Plane":
        """The same plane keeping the other side."""
        return Plane._raw(self.point, tuple(-x for x in self.normal))

    def describe(self) -> str:
        if self.is_horizontal:
            side = "above" if self.normal[2] > 0 else "below"
            return f"the plane z = {self.point[2]:g} m (keeping the side {side})"
        p, n = self.point, self.normal
        return (f"the plane through ({p[0]:g}, {p[1]:g}, {p[2]:g}) with normal "
                f"({n[0]:.4g}, {n[1]:.4g}, {n[2]:.4g})")

    def to_topods(self, size: float = 100.0, center: Any = None):
        """A square ``TopoDS_Face`` of the plane, side 2·size m, centred at the foot of ``center``, in metres
        (the raw OCC face gscad works with; :meth:`to_face` converts to a unit)."""
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
        from OCP.gp import gp_Ax3, gp_Dir, gp_Pln, gp_Pnt

        if not (np.isfinite(size) and size > 0):
            raise InputError(f"plane face size {size} must be > 0")
        c = np.asarray(self.point) if center is None else _vector3("center", center)
        n = np.asarray(self.normal)
        c = c - float((c - np.asarray(self.point)) @ n) * n
        pln = gp_Pln(gp_Ax3(gp_Pnt(*c), gp_Dir(*n)))
        return BRepBuilderAPI_MakeFace(pln, -size, size, -size, size).Face()

    def to_face(self, size: float = 100.0, center: Any = None, unit: Unit = "mm") -> "build123d.Face":
        """A finite square build123d Face of the plane, its normal towards the kept side.

        ``size`` (half the side) and ``center`` are in metres, as everything in gscad; the face is drawn
        in ``unit`` (default 'mm', build123d's convention; see :mod:`gscad.units`).
        """
        import build123d

        return build123d.Face(scale_shape(self.to_topods(size, center), 1.0 / unit_scale(unit)))

    def to_dict(self) -> dict:
        return {"type": "plane", "point": list(self.point), "normal": list(self.normal)}

    @classmethod
    def from_dict(cls, data: dict) -> "Plane":
        if data.get("type") != "plane":
            raise InputError("a plane dict must have type 'plane'")
        plane = cls(point=data["point"], normal=data["normal"])
        point, normal = _vector3("point", data["point"]), _vector3("normal", data["normal"])
        if np.allclose(point, plane.point, rtol=0, atol=1e-12) and np.allclose(normal, plane.normal,
                                                                                rtol=0, atol=1e-15):
            return cls._raw(point, normal)  # already canonical: bit for bit (exact JSON round trip)
        return plane

    @classmethod
    def _raw(cls, point: Any, normal: Any) -> "Plane":
        plane = cls.__new__(cls)
        object.__setattr__(plane, "point", tuple(float(x) + 0.0 for x in point))
        object.__setattr__(plane, "normal", tuple(float(x) + 0.0 for x in normal))
        return plane


@dataclass(frozen=True, eq=False)
class SurfaceCut:
    """Any surface used as the cutting surface.

    The kept side is the side the surface normal Su × Sv points to (``flip=True`` keeps the other
    side). The signed distance of a point is measured to its nearest point on the cutting surface
    (``Surface.closest_point``): (x − p) · n(p). Inside the cutting surface's extent this is the exact
    signed distance; where the nearest point is on its boundary it is the offset along the boundary's
    normal, as if the surface were continued by its tangent plane. Make the cutting surface cover the
    domain (``extend`` it if needed) so the outline lies inside it. On a closed cutting surface (a
    full cylinder, say) the nearest-point search continues across the seam.

    Attributes:
        surface: the cutting Surface.
        flip: keep the side opposite the normal.
    """

    surface: Surface
    flip: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.surface, Surface):
            raise InputError(f"SurfaceCut takes a gscad Surface, not {type(self.surface).__name__}; "
                             "convert faces with Surface.from_face")

    @cached_property
    def _closed(self) -> tuple[bool, bool]:
        """Whether the cutting surface is closed in u and in v (its opposite edges coincide)."""
        s = self.surface
        u0, u1, v0, v1 = s.bounds
        t = np.linspace(0.0, 1.0, 17)
        us, vs = u0 + (u1 - u0) * t, v0 + (v1 - v0) * t
        tol = 1e-9 * max(s.size, 1e-3)
        gap_u = s.evaluate(np.full_like(vs, u0), vs) - s.evaluate(np.full_like(vs, u1), vs)
        gap_v = s.evaluate(us, np.full_like(us, v0)) - s.evaluate(us, np.full_like(us, v1))
        return (bool(np.linalg.norm(gap_u, axis=-1).max() <= tol),
                bool(np.linalg.norm(gap_v, axis=-1).max() <= tol))

    def _across_seams(self, p: np.ndarray, uv: np.ndarray, iterations: int = 12) -> np.ndarray:
        """Newton on |S(u, v) − p|² that wraps around closed directions instead of stopping at the
        seam (``Surface.closest_point`` clamps to the bounds). p: (n, 3), uv: (n, 2)."""
        s = self.surface
        u0, u1, v0, v1 = s.bounds
        closed_u, closed_v = self._closed
        u, v = uv[:, 0].copy(), uv[:, 1].copy()
        dot = lambda a, b: np.einsum("ij,ij->i", a, b)  # noqa: E731
        for _ in range(iterations):
            d = s.derivatives(u, v, 2)
            r, su, sv = d[:, 0, 0] - p, d[:, 1, 0], d[:, 0, 1]
            g1, g2 = dot(r, su), dot(r, sv)
            a11, a12, a22 = dot(su, su), dot(su, sv), dot(sv, sv)
            h11, h12, h22 = a11 + dot(r, d[:, 2, 0]), a12 + dot(r, d[:, 1, 1]), a22 + dot(r, d[:, 0, 2])
            good = (h11 > 0) & (h11 * h22 - h12 * h12 > 0)
            h11, h12, h22 = np.where(good, h11, a11), np.where(good, h12, a12), np.where(good, h22, a22)
            det = h11 * h22 - h12 * h12
            u = u - (h22 * g1 - h12 * g2) / det
            v = v - (h11 * g2 - h12 * g1) / det
            u = u0 + np.mod(u - u0, u1 - u0) if closed_u else np.clip(u, u0, u1)
            v = v0 + np.mod(v - v0, v1 - v0) if closed_v else np.clip(v, v0, v1)
        return np.stack([u, v], -1)

    def closest(self, xyz: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest points and kept-side normals: (uv (..., 2), points (..., 3), normals (..., 3))."""
        p = _points(xyz)
        uv, foot = self.surface.closest_point(p)
        closed_u, closed_v = self._closed
        if closed_u or closed_v:  # feet stuck on a seam: continue the search across it
            u0, u1, v0, v1 = self.surface.bounds
            eps_u, eps_v = 1e-9 * (u1 - u0), 1e-9 * (v1 - v0)
            on = np.zeros(uv.shape[:-1], dtype=bool)
            if closed_u:
                on |= (uv[..., 0] <= u0 + eps_u) | (uv[..., 0] >= u1 - eps_u)
            if closed_v:
                on |= (uv[..., 1] <= v0 + eps_v) | (uv[..., 1] >= v1 - eps_v)
            if on.any():
                uv = uv.copy()
                uv[on] = self._across_seams(p[on], uv[on])
                foot = self.surface.evaluate(uv[..., 0], uv[..., 1])
        n = self.surface.normal(uv[..., 0], uv[..., 1])
        return uv, foot, (-n if self.flip else n)

    def signed_distance(self, xyz: Any) -> np.ndarray:
        """Signed distance of points to the cutting surface, m: > 0 on the kept side.

        Args:
            xyz: (..., 3) float, m.

        Returns:
            (...,) float, m.
        """
        p = _points(xyz)
        _, foot, n = self.closest(p)
        return np.einsum("...i,...i->...", p - foot, n)

    def flipped(self) -> "SurfaceCut":
        return SurfaceCut(self.surface, not self.flip)

    def describe(self) -> str:
        side = "flipped: kept side against Su x Sv" if self.flip else "kept side along Su x Sv"
        return f"the cutting surface ({self.surface!r}, {side})"

    def to_topods(self):
        """The cutting surface as a ``TopoDS_Face`` in metres, its normal towards the kept side."""
        face = self.surface.to_topods()
        return _occ.as_face(face.Reversed()) if self.flip else face

    def to_face(self, unit: Unit = "mm") -> "build123d.Face":
        """The cutting surface as a build123d Face in ``unit`` (default 'mm'), normal towards the kept side."""
        import build123d

        face = self.surface.to_face(unit).wrapped
        return build123d.Face(_occ.as_face(face.Reversed()) if self.flip else face)

    def to_dict(self) -> dict:
        return {"type": "surface_cut", "surface": self.surface.to_dict(), "flip": bool(self.flip)}

    @classmethod
    def from_dict(cls, data: dict) -> "SurfaceCut":
        if data.get("type") != "surface_cut":
            raise InputError("a surface-cut dict must have type 'surface_cut'")
        return cls(Surface.from_dict(data["surface"]), bool(data.get("flip", False)))


CuttingSurface = SurfaceCut
"""Alias of :class:`SurfaceCut`."""


def cutting_from_dict(data: dict) -> Plane | SurfaceCut | FaceBoundary:
    """Plane, SurfaceCut or FaceBoundary from its ``to_dict()``."""
    kind = data.get("type") if isinstance(data, dict) else None
    if kind == "plane":
        return Plane.from_dict(data)
    if kind == "surface_cut":
        return SurfaceCut.from_dict(data)
    if kind == "face_boundary":
        return FaceBoundary.from_dict(data)
    raise InputError(f"unknown cutting-surface type {kind!r}: expected 'plane', 'surface_cut' or 'face_boundary'")


def as_cutting(cutting: Any, unit: Unit | None = None) -> Plane | SurfaceCut | FaceBoundary:
    """Plane, SurfaceCut or FaceBoundary from one of those, a Surface or a face (build123d/cadquery/TopoDS).

    ``unit`` is the length unit of a face (as in :meth:`Surface.from_face`: default 'mm' for a
    build123d/cadquery face, 'm' for a raw ``TopoDS_Face``); Planes, SurfaceCuts and Surfaces are
    gscad objects, in metres, and ignore it.
    """
    if unit is not None:
        unit_scale(unit)  # a bad unit is refused whatever the cutting surface
    if isinstance(cutting, (Plane, SurfaceCut, FaceBoundary)):
        return cutting
    if isinstance(cutting, Surface):
        return SurfaceCut(cutting)
    if hasattr(cutting, "wrapped") or type(cutting).__name__.startswith("TopoDS"):
        return SurfaceCut(Surface.from_face(cutting, unit))
    raise InputError(f"the cutting surface must be a Plane, a SurfaceCut, a FaceBoundary, a Surface or a face, "
                     f"not {type(cutting).__name__}")


# ------------------------------------------------------------------------------------------------
# Geometry of a domain split by a cutting surface: OCC helpers of gscad.surfaces.domain.cut
# (private; kept here so that domain.py stays small).


def _shapes(shape, kind) -> list:
    out, ex = [], TopExp_Explorer(shape, kind)
    while ex.More():
        out.append(ex.Current())
        ex.Next()
    return out


def _piece_side(piece, domain: Surface, cutting: Plane | SurfaceCut) -> float:
    """Signed distance at the inner sample of a split piece farthest from the cutting surface."""
    u0, u1, v0, v1 = BRepTools.UVBounds_s(piece)
    classifier = IntTools_FClass2d(piece, 1e-9)
    for n in (9, 41):
        uu, vv = np.meshgrid(np.linspace(u0, u1, n + 2)[1:-1], np.linspace(v0, v1, n + 2)[1:-1],
                             indexing="ij")
        uu, vv = uu.ravel(), vv.ravel()
        inside = np.array([classifier.Perform(gp_Pnt2d(float(a), float(b))) == TopAbs_IN
                           for a, b in zip(uu, vv)])
        if inside.any():
            sd = cutting.signed_distance(domain.evaluate(uu[inside], vv[inside]))
            return float(sd[np.argmax(np.abs(sd))])
    return 0.0  # a sliver too thin to sample: treated as neither side


def _knot_crossings(c2, t0: float, t1: float, ubreaks: np.ndarray, vbreaks: np.ndarray) -> np.ndarray:
    """Parameters where a pcurve crosses the domain's knot lines (where the integrand has kinks)."""
    ts = np.linspace(t0, t1, 129)
    uv = np.array([c2.Value(float(t)).Coord() for t in ts])
    out = []
    for col, knots in ((0, ubreaks[1:-1]), (1, vbreaks[1:-1])):
        for k in knots:
            f = uv[:, col] - k
            for i in np.flatnonzero(f[:-1] * f[1:] < 0):
                a, b, fa = ts[i], ts[i + 1], f[i]
                for _ in range(40):  # bisection: the pcurve is smooth, the crossing simple
                    m = 0.5 * (a + b)
                    fm = c2.Value(float(m)).Coord()[col] - k
                    if fm * fa > 0:
                        a, fa = m, fm
                    else:
                        b = m
                out.append(0.5 * (a + b))
    return np.array(out)


def _area(piece, domain: Surface, gauss: int = 8) -> float:
    """Area of a trimmed piece of the domain, m², by Green's theorem in (u, v).

    area = ∮ F(u, v) dv over the piece's boundary (pcurves, material on the left), with
    F(u, v) = ∫ J(s, v) ds from the domain's u0 to u and J = |Su × Sv|; both integrals by
    Gauss-Legendre on every knot span / pcurve interval. (OCC's BRepGProp is only ~1e-5 accurate
    on these faces even with a tight eps.)
    """
    from OCP.GeomAbs import GeomAbs_C2
    from OCP.TopAbs import TopAbs_FORWARD, TopAbs_REVERSED

    x, w = np.polynomial.legendre.leggauss(gauss)
    breaks = np.unique(domain.uknots[domain.degrees[0]:domain.uknots.size - domain.degrees[0]])
    vbreaks = np.unique(domain.vknots[domain.degrees[1]:domain.vknots.size - domain.degrees[1]])
    if breaks.size < 17:  # at least 16 quadrature intervals along u
        per = int(np.ceil(16 / (breaks.size - 1))) + 1
        fine = [np.linspace(a, b, per) for a, b in zip(breaks[:-1], breaks[1:])]
        breaks = np.unique(np.concatenate(fine))
    ua, ub = breaks[:-1], breaks[1:]
    u_ref = max(float(BRepTools.UVBounds_s(piece)[0]), float(breaks[0]))
    total = 0.0
    for e in _shapes(piece, TopAbs_EDGE):
        edge = TopoDS.Edge(e)
        c2 = BRepAdaptor_Curve2d(edge, piece)
        t0, t1 = c2.FirstParameter(), c2.LastParameter()
        n = c2.NbIntervals(GeomAbs_C2)
        arr = _occ.arr1_real([0.0] * (n + 1))
        c2.Intervals(arr, GeomAbs_C2)
        ts = np.array([arr.Value(i) for i in range(1, n + 2)])
        ts = np.unique(np.concatenate([ts, np.linspace(t0, t1, 17),
                                       _knot_crossings(c2, t0, t1, breaks, vbreaks)]))
        ts = ts[(ts >= t0) & (ts <= t1)]
        a, b = ts[:-1, None], ts[1:, None]
        tt, wt = ((a + b) / 2 + (b - a) / 2 * x).ravel(), ((b - a) / 2 * w).ravel()
        pnt, vec = gp_Pnt2d(), gp_Vec2d()
        uv, duv = np.empty((tt.size, 2)), np.empty((tt.size, 2))
        for k, t in enumerate(tt):
            c2.D1(float(t), pnt, vec)
            uv[k], duv[k] = pnt.Coord(), vec.Coord()
        if np.all(np.abs(duv[:, 1]) < 1e-300):
            continue  # an iso-v edge adds nothing
        u = np.clip(uv[:, 0], breaks[0], breaks[-1])
        # F(u, v) = ∫ J ds from u_ref to u: any u_ref constant on the piece gives the same loop
        # integral, so start at the piece's smallest u and evaluate only the spans in between
        lo = np.maximum(ua, u_ref)[None, :]
        hi = np.minimum(ub[None, :], u[:, None])  # (m, spans)
        im, ik = np.nonzero(hi > lo)
        lo, hi = lo[0, ik], hi[im, ik]
        su = ((lo + hi) / 2)[:, None] + ((hi - lo) / 2)[:, None] * x  # (pairs, gauss)
        sw = ((hi - lo) / 2)[:, None] * w
        d = domain.derivatives(su, np.broadcast_to(uv[im, 1, None], su.shape), 1)
        jac = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1)
        F = np.bincount(im, weights=np.einsum("pg,pg->p", jac, sw), minlength=u.size)
        orientation = edge.Orientation()
        sign = 1.0 if orientation == TopAbs_FORWARD else -1.0 if orientation == TopAbs_REVERSED else 0.0
        total += sign * float(np.sum(F * duv[:, 1] * wt))
    return abs(total)


def _sample_edge(edge, face, spacing: float) -> np.ndarray:
    """Points along an edge, equally spaced by arc length: (m, 5) = xyz and the pcurve's (u, v) on
    ``face`` (NaN when the edge has no pcurve there)."""
    curve = BRepAdaptor_Curve(edge)
    t0, t1 = curve.FirstParameter(), curve.LastParameter()
    length = GCPnts_AbscissaPoint.Length_s(curve)
    n = max(int(np.ceil(length / spacing)) + 1, 5)
    ua = GCPnts_UniformAbscissa(curve, int(n), 1e-9)
    if ua.IsDone() and ua.NbPoints() >= 2:
        ts = np.array([ua.Parameter(i) for i in range(1, ua.NbPoints() + 1)])
    else:  # pragma: no cover - fall back to uniform parameters
        ts = np.linspace(t0, t1, n)
    xyz = np.array([curve.Value(float(t)).Coord() for t in ts])
    uv = np.full((len(ts), 2), np.nan)
    try:
        pcurve = BRepAdaptor_Curve2d(edge, face)
        uv = np.array([pcurve.Value(float(t)).Coord() for t in ts])
    except Exception:  # no pcurve on the face: the caller falls back to closest_point
        pass
    return np.hstack([xyz, uv])


def _chain(segments: list[np.ndarray], tol: float) -> list[tuple[list[int], np.ndarray, bool]]:
    """Join sampled edges end to end: [(edge indices, samples (m, k), closed)]; xyz in columns 0:3."""
    remaining = list(range(len(segments)))
    chains = []
    while remaining:
        first = remaining.pop(0)
        order, parts = [first], [segments[first]]
        grown = True
        while grown:
            grown = False
            head, tail = parts[0][0, :3], parts[-1][-1, :3]
            for k in remaining:
                a, b = segments[k][0, :3], segments[k][-1, :3]
                if np.linalg.norm(a - tail) <= tol:
                    order.append(k), parts.append(segments[k])
                elif np.linalg.norm(b - tail) <= tol:
                    order.append(k), parts.append(segments[k][::-1])
                elif np.linalg.norm(b - head) <= tol:
                    order.insert(0, k), parts.insert(0, segments[k])
                elif np.linalg.norm(a - head) <= tol:
                    order.insert(0, k), parts.insert(0, segments[k][::-1])
                else:
                    continue
                remaining.remove(k)
                grown = True
                break
        pts = np.vstack([parts[0]] + [p[1:] for p in parts[1:]])
        closed = len(pts) > 3 and np.linalg.norm(pts[0, :3] - pts[-1, :3]) <= tol
        chains.append((order, pts[:-1] if closed else pts, bool(closed)))
    return chains


def _outline_edges(kept: list, domain: Surface, cutting: Plane | SurfaceCut, scale: float) -> list:
    """The edges of the kept pieces that lie on the cutting surface: [(edge, piece)]."""
    candidates = []
    for piece in kept:
        for e in _shapes(piece, TopAbs_EDGE):
            edge = TopoDS.Edge(e)
            if BRep_Tool.Degenerated_s(edge) or any(edge.IsSame(c) for c, _ in candidates):
                continue
            candidates.append((edge, piece))
    if not candidates:
        return []
    samples = []
    for edge, _ in candidates:
        curve = BRepAdaptor_Curve(edge)
        ts = np.linspace(curve.FirstParameter(), curve.LastParameter(), 7)
        samples.append([curve.Value(float(t)).Coord() for t in ts])
    sd = np.abs(cutting.signed_distance(np.array(samples)))
    tol = np.array([max(1e-7 * scale, 2.0 * BRep_Tool.Tolerance_s(e)) for e, _ in candidates])
    return [c for c, d, t in zip(candidates, sd, tol) if np.all(d <= t)]
