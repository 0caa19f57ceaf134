"""The trim of a CAD face as the cutting outline: ``FaceBoundary``.

A designer's trimmed face (Rhino, Alias, CATIA) is an underlying NURBS surface and loops of curves in
its (u, v): the outer loop is the outline the gridshell stands on, inner loops are holes (free edges).
``FaceBoundary`` keeps those loops as exact 2D (rational) B-splines and acts as a cutting surface: its
``signed_distance(xyz)`` is the 3D distance of a surface point to the nearest boundary curve, > 0
inside the face, so ``cut(domain, boundary)`` and ``Grid.trim`` cut the net exactly on the trim.

The loops live in the (u, v) of the design surface, so they carry over unchanged to any surface with
the same parameterisation: the domain ``extend`` makes (points beyond the design surface's edge get
(u, v) outside it) and the faired surface (``fair`` moves poles only): ``boundary.on(surface)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.interpolate import BSpline

from gscad import _occ
from gscad.errors import GeometryError, InputError
from gscad.surfaces.surface import Surface

__all__ = ["FaceBoundary", "BoundaryCurve"]

_SAMPLES = 96  # samples per boundary curve for the nearest-curve search and the inside polygons
_REFINE = 12  # Gauss-Newton steps of the projection onto the nearest curve


@dataclass(frozen=True, eq=False)
class BoundaryCurve:
    """One edge of a trim loop: a 2D (rational) B-spline in the surface's (u, v), run from t0 to t1.

    Attributes:
        knots: (n + degree + 1,) float, flat knot vector. degree: int.
        poles: (n, 2) float, (u, v) control points. weights: (n,) float or None (non-rational).
        t0, t1: the parameter range used; the loop runs from t0 to t1 (t0 > t1 runs it backwards).
    """

    knots: np.ndarray
    degree: int
    poles: np.ndarray
    weights: np.ndarray | None
    t0: float
    t1: float

    @cached_property
    def _spline(self) -> BSpline:
        """The curve in homogeneous coordinates (u w, v w, w)."""
        w = np.ones(len(self.poles)) if self.weights is None else self.weights
        return BSpline(self.knots, np.column_stack([self.poles * w[:, None], w]), self.degree, extrapolate=False)

    def evaluate(self, s: np.ndarray, second: bool = False):
        """Points and derivatives at loop fractions s in [0, 1]: (uv (n, 2), d uv / ds (n, 2)), and
        d² uv / ds² (n, 2) with ``second``."""
        s = np.clip(np.asarray(s, float), 0.0, 1.0)
        t = self.t0 + (self.t1 - self.t0) * s
        lo, hi = sorted((self.knots[self.degree], self.knots[-self.degree - 1]))
        t = np.clip(t, lo, hi)
        c = self._spline
        h, dh = c(t), c(t, 1)
        uv = h[:, :2] / h[:, 2:]
        duv = (dh[:, :2] - uv * dh[:, 2:]) / h[:, 2:]
        k = self.t1 - self.t0
        if not second:
            return uv, duv * k
        ddh = c(t, 2) if self.degree >= 2 else np.zeros_like(h)
        dduv = (ddh[:, :2] - 2.0 * duv * dh[:, 2:] - uv * ddh[:, 2:]) / h[:, 2:]
        return uv, duv * k, dduv * k * k

    def reversed(self) -> "BoundaryCurve":
        return BoundaryCurve(self.knots, self.degree, self.poles, self.weights, self.t1, self.t0)

    def to_dict(self) -> dict:
        return {"knots": self.knots.tolist(), "degree": self.degree, "poles": self.poles.tolist(),
                "weights": None if self.weights is None else self.weights.tolist(),
                "t0": self.t0, "t1": self.t1}

    @classmethod
    def from_dict(cls, d: dict) -> "BoundaryCurve":
        w = d.get("weights")
        return cls(np.asarray(d["knots"], float), int(d["degree"]), np.asarray(d["poles"], float).reshape(-1, 2),
                   None if w is None else np.asarray(w, float), float(d["t0"]), float(d["t1"]))

    @classmethod
    def from_geom2d(cls, curve, t0: float, t1: float) -> "BoundaryCurve":
        """From an OCC Geom2d curve on [t0, t1] (converted exactly to a B-spline where OCC can)."""
        from OCP.Geom2d import Geom2d_BSplineCurve, Geom2d_TrimmedCurve
        from OCP.Geom2dConvert import Geom2dConvert, Geom2dConvert_ApproxCurve
        from OCP.GeomAbs import GeomAbs_C2

        lo, hi = min(t0, t1), max(t0, t1)
        try:
            bs = Geom2dConvert.CurveToBSplineCurve_s(Geom2d_TrimmedCurve(curve, lo, hi))
        except Exception:  # an offset or other curve OCC cannot convert exactly: approximate it
            approx = Geom2dConvert_ApproxCurve(Geom2d_TrimmedCurve(curve, lo, hi), 1e-10, GeomAbs_C2, 64, 9)
            if not approx.HasResult():
                raise GeometryError("a trim curve of the face could not be converted to a B-spline")
            bs = approx.Curve()
        if not isinstance(bs, Geom2d_BSplineCurve):  # pragma: no cover - the converters return B-splines
            raise GeometryError("a trim curve of the face could not be converted to a B-spline")
        if bs.IsPeriodic():
            bs = Geom2d_BSplineCurve.DownCast(bs.Copy())
            bs.SetNotPeriodic()
        n = bs.NbPoles()
        poles = np.array([bs.Pole(i).Coord() for i in range(1, n + 1)], float)
        weights = np.array([bs.Weight(i) for i in range(1, n + 1)], float) if bs.IsRational() else None
        knots = np.repeat([bs.Knot(i) for i in range(1, bs.NbKnots() + 1)],
                          [bs.Multiplicity(i) for i in range(1, bs.NbKnots() + 1)]).astype(float)
        a, b = bs.FirstParameter(), bs.LastParameter()
        return cls(knots, int(bs.Degree()), poles, weights, *((a, b) if t0 <= t1 else (b, a)))


def _polyline_distance(points: np.ndarray, poly: np.ndarray) -> float:
    """Largest distance of points (n, 3) to the polyline poly (m, 3), m."""
    a, ab = poly[:-1], np.diff(poly, axis=0)
    t = np.clip(np.einsum("nmi,mi->nm", points[:, None] - a[None], ab) / np.maximum(np.einsum("mi,mi->m", ab, ab),
                                                                                    1e-300), 0.0, 1.0)
    d = np.linalg.norm(points[:, None] - (a[None] + t[..., None] * ab[None]), axis=-1)
    return float(d.min(axis=1).max())


def _has_pcurves(face) -> bool:
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    ex = TopExp_Explorer(face, TopAbs_EDGE)
    while ex.More():
        if BRep_Tool.CurveOnSurface_s(TopoDS.Edge(ex.Current()), face, 0.0, 0.0) is None:
            return False
        ex.Next()
    return True


def _signed_area(uv: np.ndarray) -> float:
    return 0.5 * float(np.sum(uv[:, 0] * np.roll(uv[:, 1], -1) - np.roll(uv[:, 0], -1) * uv[:, 1]))


class FaceBoundary:
    """The trim loops of a face on a surface: outer loop (supports) first, then holes (free edges).

    Loops are normalised so that the face lies on their left in (u, v): the outer loop runs
    counter-clockwise, holes clockwise.

    Attributes:
        surface: the Surface the loops are evaluated on (design surface, domain or faired surface:
            any surface with the loops' (u, v) parameterisation).
        loops: list of loops, each a list of BoundaryCurve in order; loops[0] is the outer loop.
    """

    def __init__(self, surface: Surface, loops: list[list[BoundaryCurve]]) -> None:
        if not isinstance(surface, Surface):
            raise InputError(f"FaceBoundary takes a gscad Surface, not {type(surface).__name__}")
        if not loops or not all(loops):
            raise InputError("a face boundary needs an outer loop of at least one curve")
        fixed = []
        for k, loop in enumerate(loops):
            uv = np.vstack([c.evaluate(np.linspace(0, 1, 17)[:-1])[0] for c in loop])
            if (_signed_area(uv) > 0) != (k == 0):
                loop = [c.reversed() for c in reversed(loop)]
            fixed.append(list(loop))
        self.surface = surface
        self.loops = fixed

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_face(cls, face: Any, surface: Surface, *, scale: float = 1.0,
                  tol: float | None = None) -> "FaceBoundary":
        """The wires of a ``TopoDS_Face`` (or build123d/cadquery Face) lying on ``surface``.

        ``surface`` must have the face's (u, v) and be the face's surface scaled by ``scale`` (metres
        per unit of the face), as ``Surface.from_face`` makes it. Raises GeometryError when the trim
        curves on it lie off the edges' 3D curves by more than the edges' tolerance plus ``tol`` (m;
        default 1e-4 x the surface's size): a face on another surface, or a broken file.
        """
        from OCP.BRep import BRep_Tool
        from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d
        from OCP.BRepTools import BRepTools, BRepTools_WireExplorer
        from OCP.TopAbs import TopAbs_REVERSED, TopAbs_WIRE
        from OCP.TopExp import TopExp_Explorer
        from OCP.TopoDS import TopoDS

        shape = getattr(face, "wrapped", face)
        f = _occ.as_face(shape)
        if not _has_pcurves(f):  # e.g. edges made on another handle of the surface: project them onto it
            from OCP.ShapeFix import ShapeFix_Face

            fix = ShapeFix_Face(f)
            with _occ.quiet():
                fix.Perform()
            f = fix.Face()
            if not _has_pcurves(f):
                raise GeometryError("an edge of the face has no curve on its surface (pcurve) and OpenCascade "
                                    "could not project it: re-export the face from the CAD program")
        outer = BRepTools.OuterWire_s(f)
        wires, ex = [], TopExp_Explorer(f, TopAbs_WIRE)
        while ex.More():
            w = TopoDS.Wire(ex.Current())
            if not w.IsSame(outer):
                wires.append(w)
            ex.Next()
        loops, worst = [], 0.0
        for w in [outer] + wires:
            loop, we = [], BRepTools_WireExplorer(w, f)
            while we.More():
                edge = we.Current()
                try:
                    adaptor = BRepAdaptor_Curve2d(edge, f)
                    pc, first, last = adaptor.Curve(), adaptor.FirstParameter(), adaptor.LastParameter()
                except Exception as exc:
                    raise GeometryError("an edge of the face has no curve on its surface (pcurve): "
                                        "re-export the face from the CAD program") from exc
                rev = edge.Orientation() == TopAbs_REVERSED  # loop order; the constructor orients the loops
                curve = BoundaryCurve.from_geom2d(pc, *((last, first) if rev else (first, last)))
                loop.append(curve)
                if not BRep_Tool.Degenerated_s(edge):  # the trim on the surface vs the edge's own 3D curve
                    c3 = BRepAdaptor_Curve(edge)
                    t3 = np.linspace(c3.FirstParameter(), c3.LastParameter(), 257)
                    poly = scale * np.array([c3.Value(float(t)).Coord() for t in t3])
                    on = surface.evaluate(*curve.evaluate(np.linspace(0.0, 1.0, 9))[0].T)
                    worst = max(worst, _polyline_distance(on, poly) - scale * BRep_Tool.Tolerance_s(edge))
                we.Next()
            if loop:
                loops.append(loop)
        if not loops:
            raise GeometryError("the face has no boundary wire: it cannot give a cutting outline")
        limit = 1e-4 * max(surface.size, 1e-3) if tol is None else float(tol)
        if worst > limit:
            raise GeometryError(f"the face's trim curves lie up to {worst:.3g} m off its edges (beyond the edges' "
                                f"tolerance; {limit:.3g} m allowed): the face is not on the surface given (convert "
                                "both with Surface.from_face) or its file is inconsistent (repair the face in CAD)")
        return cls(surface, loops)

    # ------------------------------------------------------------------ geometry
    def on(self, surface: Surface) -> "FaceBoundary":
        """The same loops on another surface with the same (u, v): the domain or the faired surface."""
        if not isinstance(surface, Surface):
            raise InputError(f"FaceBoundary.on takes a gscad Surface, not {type(surface).__name__}")
        return FaceBoundary(surface, self.loops)

    def on_domain(self, domain: Surface) -> "FaceBoundary":
        """The loops on ``domain``, a surface that reproduces this boundary's surface on its (u, v) box (as
        ``extend`` makes it): InputError when it does not."""
        if domain is self.surface:
            return self
        uu, vv = self.surface.sample_grid(9, 9)
        gap = float(np.max(np.linalg.norm(domain.evaluate(uu, vv) - self.surface.evaluate(uu, vv), axis=-1)))
        if gap > 1e-6 * max(domain.size, 1e-3):
            raise InputError(f"the face's boundary lies on another surface than the domain ({gap:.3g} m apart): "
                             "make the domain with extend(surface, d) from the surface the face was read as")
        return self.on(domain)

    def loop_points(self, k: int, n: int = _SAMPLES) -> np.ndarray:
        """(u, v) samples of loop k, n per curve, in order, the loop's start not repeated: (m, 2)."""
        return np.vstack([c.evaluate(np.linspace(0, 1, n + 1)[:-1])[0] for c in self.loops[k]])

    def loop_samples(self, k: int, spacing: float) -> np.ndarray:
        """(u, v) points exactly on loop k, about ``spacing`` m apart along it in 3D, in order, the loop's
        start not repeated: (m, 2), m >= 8."""
        n = 512
        frac = np.linspace(0.0, 1.0, n + 1)
        uv = np.vstack([c.evaluate(frac)[0] for c in self.loops[k]])
        xyz = self.surface.evaluate(uv[:, 0], uv[:, 1])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
        key = np.concatenate([j + frac for j in range(len(self.loops[k]))])  # curve number + fraction
        m = max(int(np.ceil(arc[-1] / spacing)), 8)
        at = np.interp(np.linspace(0.0, arc[-1], m + 1)[:-1], arc, key)
        j = np.minimum(at.astype(int), len(self.loops[k]) - 1)
        out = np.empty((m, 2))
        for c in np.unique(j):
            out[j == c] = self.loops[k][c].evaluate(at[j == c] - c)[0]
        return out

    @cached_property
    def _samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
        """Dense samples of every curve: (xyz (m, 3), curve number (m,), fraction s (m,), k-d tree)."""
        from scipy.spatial import cKDTree

        s = np.linspace(0.0, 1.0, _SAMPLES + 1)
        uv = np.vstack([c.evaluate(s)[0] for c in self.curves])
        xyz = self.surface.evaluate(uv[:, 0], uv[:, 1])
        cid = np.repeat(np.arange(len(self.curves)), len(s))
        return xyz, cid, np.tile(s, len(self.curves)), cKDTree(xyz)

    @cached_property
    def curves(self) -> list[BoundaryCurve]:
        """Every curve of every loop, loop by loop."""
        return [c for loop in self.loops for c in loop]

    @cached_property
    def _loop_of(self) -> np.ndarray:
        return np.concatenate([np.full(len(loop), k) for k, loop in enumerate(self.loops)])

    @cached_property
    def _polygon(self):
        import shapely

        return shapely.Polygon(self.loop_points(0), [self.loop_points(k) for k in range(1, len(self.loops))])

    def _project(self, p: np.ndarray, cid: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                           np.ndarray]:
        """Newton (Gauss-Newton where the curvature term is not positive, with backtracking) from fractions
        s on curves cid to the nearest curve point of each point p (n, 3): (s (n,), distance (n,), uv (n, 2))."""

        def at(idx: np.ndarray, s: np.ndarray):
            uv, d1, d2 = np.empty((len(idx), 2)), np.empty((len(idx), 2)), np.empty((len(idx), 2))
            for c in np.unique(cid[idx]):
                m = cid[idx] == c
                uv[m], d1[m], d2[m] = self.curves[c].evaluate(s[m], second=True)
            d = self.surface.derivatives(uv[:, 0], uv[:, 1], 2)
            su, sv = d[:, 1, 0], d[:, 0, 1]
            r = d[:, 0, 0] - p[idx]
            dp = su * d1[:, :1] + sv * d1[:, 1:]
            ddp = (d[:, 2, 0] * d1[:, :1] ** 2 + 2.0 * d[:, 1, 1] * d1[:, :1] * d1[:, 1:] + d[:, 0, 2] * d1[:, 1:] ** 2
                   + su * d2[:, :1] + sv * d2[:, 1:])
            gn = np.einsum("ij,ij->i", dp, dp)
            h = gn + np.einsum("ij,ij->i", r, ddp)
            h = np.where(h > 1e-3 * gn, h, gn)
            step = np.where(h > 0, np.einsum("ij,ij->i", r, dp) / np.where(h > 0, h, 1.0), 0.0)
            return uv, step, np.einsum("ij,ij->i", r, r)

        s = s.copy()
        everyone = np.arange(len(p))
        uv, step, f = at(everyone, s)
        active = everyone
        for _ in range(_REFINE):
            active = active[np.abs(step[active]) > 1e-14]
            if active.size == 0:
                break
            todo, st = active, step[active].copy()
            for _halving in range(10):  # far from a tightly curved edge a full step can overshoot: backtrack
                trial = np.clip(s[todo] - st, 0.0, 1.0)
                uv_t, step_t, f_t = at(todo, trial)
                ok = f_t <= f[todo]
                k = todo[ok]
                s[k], uv[k], step[k], f[k] = trial[ok], uv_t[ok], step_t[ok], f_t[ok]
                todo, st = todo[~ok], 0.5 * st[~ok]
                if todo.size == 0:
                    break
            step[todo] = 0.0  # no descent left: a minimum to rounding
        return s, np.sqrt(f), uv

    def _distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Nearest boundary point of points p (n, 3): (distance (n,), curve (n,), s (n,), uv (n, 2))."""
        xyz, cid, s, tree = self._samples
        _, idx = tree.query(p)
        c0 = cid[idx]
        s_, d_, uv_ = self._project(p, c0, s[idx])
        # where the nearest point is a curve's end, the neighbouring curve of the loop may be nearer
        starts = np.concatenate([[0], np.cumsum([len(loop) for loop in self.loops])])
        for shift, end in ((-1, 0.0), (1, 1.0)):
            at_end = np.flatnonzero(s_ == end)
            if at_end.size == 0:
                continue
            lp = self._loop_of[c0[at_end]]
            first, size = starts[lp], starts[lp + 1] - starts[lp]
            c = first + (c0[at_end] - first + shift) % size
            ss, dd, uv = self._project(p[at_end], c, np.full(at_end.size, 1.0 - end))
            better = dd < d_[at_end]
            k = at_end[better]
            c0, s_ = c0.copy(), s_.copy()
            c0[k], s_[k], d_[k], uv_[k] = c[better], ss[better], dd[better], uv[better]
        return d_, c0, s_, uv_

    def signed_distance(self, xyz: Any, uv: Any = None) -> np.ndarray:
        """Signed distance of surface points to the trim, m: > 0 inside the face, 0 on its boundary.

        The distance is in 3D to the nearest boundary curve (on ``surface``); the side is that of the
        point's (u, v) on ``surface`` (nearest point): left of the nearest curve's tangent when the
        nearest boundary point is inside a curve, inside the loops' polygon otherwise.

        Args:
            xyz: (..., 3) float, m: points on (or very near) ``surface``.
            uv: (..., 2) float: their (u, v) on ``surface`` when known (a net's nodes): saves the
                nearest-point search.

        Returns:
            (...,) float, m.
        """
        import shapely

        p = _occ.check_finite("points", xyz)
        shape = p.shape[:-1]
        p = p.reshape(-1, 3)
        if len(p) == 0:
            return np.zeros(shape)
        uv_p = self.surface.closest_point(p)[0] if uv is None else np.asarray(uv, float).reshape(-1, 2)
        dist, cid, s, uv_c = self._distance(p)
        tang = np.empty((len(p), 2))
        for c in np.unique(cid):
            m = cid == c
            tang[m] = self.curves[c].evaluate(s[m])[1]
        rel = uv_p - uv_c
        cross = tang[:, 0] * rel[:, 1] - tang[:, 1] * rel[:, 0]
        interior = (s > 1e-9) & (s < 1 - 1e-9) & (np.abs(cross) > 1e-14 * np.linalg.norm(tang, axis=1))
        inside = np.where(interior, cross > 0, False)
        rest = ~interior
        if rest.any():
            inside[rest] = shapely.contains_xy(self._polygon, uv_p[rest, 0], uv_p[rest, 1])
        return np.where(inside, dist, -dist).reshape(shape)

    def is_support(self, xyz: Any) -> np.ndarray:
        """True where the nearest boundary curve is on the outer loop (a support), False at holes. (...,)"""
        p = _occ.check_finite("points", xyz)
        shape = p.shape[:-1]
        p = p.reshape(-1, 3)
        if len(p) == 0:
            return np.zeros(shape, bool)
        return (self._loop_of[self._distance(p)[1]] == 0).reshape(shape)

    def inside_uv(self, u: Any, v: Any) -> np.ndarray:
        """True where (u, v) is inside the trim loops' polygon (sampled, 96 points per curve). (...,) bool"""
        import shapely

        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        return shapely.contains_xy(self._polygon, u.ravel(), v.ravel()).reshape(u.shape)

    def to_topods(self, surface: Surface | None = None):
        """The trimmed face on ``surface`` (default: this boundary's) as a ``TopoDS_Face``, in metres."""
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
        from OCP.BRepLib import BRepLib
        from OCP.Geom2d import Geom2d_BSplineCurve
        from OCP.TopoDS import TopoDS

        srf = (surface or self.surface).occ
        face_maker = None
        for loop in self.loops:
            wire = BRepBuilderAPI_MakeWire()
            for c in loop:
                poles = _occ.arr1_pnt2d(c.poles)
                knots, mults = np.unique(c.knots, return_counts=True)
                args = [poles] + ([_occ.arr1_real(c.weights)] if c.weights is not None else [])
                g = Geom2d_BSplineCurve(*args, _occ.arr1_real(knots), _occ.arr1_int(mults), c.degree)
                a, b = min(c.t0, c.t1), max(c.t0, c.t1)
                em = BRepBuilderAPI_MakeEdge(g, srf, a, b)
                if not em.IsDone():
                    raise GeometryError("OpenCascade could not rebuild a trim edge on the surface")
                edge = em.Edge()
                wire.Add(TopoDS.Edge(edge.Reversed()) if c.t0 > c.t1 else edge)
            if not wire.IsDone():
                raise GeometryError("OpenCascade could not rebuild a trim loop on the surface (gaps)")
            w = wire.Wire()
            if face_maker is None:
                face_maker = BRepBuilderAPI_MakeFace(srf, w, True)
            else:
                face_maker.Add(w)
        face = face_maker.Face()
        BRepLib.BuildCurves3d_s(face)
        return face

    # ------------------------------------------------------------------ data
    def describe(self) -> str:
        holes = len(self.loops) - 1
        return (f"the face's own boundary ({len(self.loops[0])} outer edge(s)"
                + (f", {holes} hole(s)" if holes else "") + ")")

    def flipped(self):  # pragma: no cover - a face boundary has one kept side
        raise InputError("a face boundary keeps the inside of the face: it cannot be flipped")

    def to_dict(self) -> dict:
        return {"type": "face_boundary", "surface": self.surface.to_dict(),
                "loops": [[c.to_dict() for c in loop] for loop in self.loops]}

    @classmethod
    def from_dict(cls, data: dict) -> "FaceBoundary":
        if data.get("type") != "face_boundary":
            raise InputError("a face-boundary dict must have type 'face_boundary'")
        return cls(Surface.from_dict(data["surface"]),
                   [[BoundaryCurve.from_dict(c) for c in loop] for loop in data["loops"]])

    def __repr__(self) -> str:
        return f"<FaceBoundary: {len(self.loops)} loop(s), {len(self.curves)} curve(s) on {self.surface!r}>"
