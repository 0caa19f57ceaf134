"""``Surface``: the NURBS surface a gridshell is designed from.

A thin, immutable wrapper around an OpenCascade ``Geom_BSplineSurface`` with vectorised numpy
evaluation (``gscad.surfaces._bspline``). Parameters (u, v) are those of the B-spline; arrays of any
shape broadcast together and results keep that shape with a trailing axis.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
from OCP.BRepTools import BRepTools
from OCP.Geom import Geom_BSplineSurface, Geom_Surface
from OCP.TopAbs import TopAbs_FACE
from OCP.TopoDS import TopoDS_Shape
from OCP.gp import gp_Pnt

from gscad import _occ
from gscad.errors import GeometryError, InputError
from gscad.surfaces import _bspline
from gscad.units import Unit, check_size, input_unit, unit_scale

if TYPE_CHECKING:  # pragma: no cover
    import build123d

__all__ = ["Surface", "Curvatures"]



class Curvatures(NamedTuple):
    """Principal curvatures at some parameters; sign positive where the surface bends towards ``normal``.

    kmax, kmin: (...,) 1/m with kmax >= kmin. dmax, dmin: (..., 3) unit principal directions.
    normal: (..., 3) unit normal Su × Sv.
    """

    kmax: np.ndarray
    kmin: np.ndarray
    dmax: np.ndarray
    dmin: np.ndarray
    normal: np.ndarray

    @property
    def gaussian(self) -> np.ndarray:
        return self.kmax * self.kmin

    @property
    def mean(self) -> np.ndarray:
        return 0.5 * (self.kmax + self.kmin)

    @property
    def min_radius(self) -> np.ndarray:
        """Smallest principal radius 1 / max(|kmax|, |kmin|), m (inf where flat)."""
        with np.errstate(divide="ignore"):
            return 1.0 / np.maximum(np.abs(self.kmax), np.abs(self.kmin))


class Surface:
    """A B-spline (NURBS) surface.

    Build one with the ``from_*`` class methods or ``Surface.read``; ``Surface(geom_surface)`` wraps
    any OCC ``Geom_Surface`` (converted exactly to a non-periodic B-spline).

    Lengths are metres. build123d/cadquery faces come in and go out in millimetres by default
    (``from_face``, ``to_face``, ``to_build123d``, ``to_cadquery``: ``unit=``); raw OCC objects
    (``Surface(geom)``, ``occ``, ``to_topods``, a ``TopoDS_Face`` given to ``from_face``) are metres.
    """

    def __init__(self, occ: Geom_Surface) -> None:
        if not isinstance(occ, Geom_Surface):
            raise InputError(f"Surface() takes an OCC Geom_Surface, not {type(occ).__name__}; "
                             "use Surface.from_face for faces and Surface.from_points for arrays")
        self._occ: Geom_BSplineSurface = _occ.bspline_surface(occ)
        data = _occ.bspline_arrays(self._occ)
        self._poles: np.ndarray = data["poles"]
        self._weights: np.ndarray | None = data["weights"]
        self._uknots: np.ndarray = data["uknots"]
        self._vknots: np.ndarray = data["vknots"]
        self._udegree: int = data["udegree"]
        self._vdegree: int = data["vdegree"]
        w = np.ones(self._poles.shape[:2]) if self._weights is None else self._weights
        self._homogeneous = np.concatenate([self._poles * w[..., None], w[..., None]], axis=-1)
        for a in (self._poles, self._uknots, self._vknots, self._homogeneous):
            a.setflags(write=False)
        self._power = _bspline.PowerForm(self._homogeneous, self._uknots, self._vknots,
                                         self._udegree, self._vdegree, self._weights is not None)
        #: the trim of the CAD face this surface was read from (a FaceBoundary in this surface's (u, v)),
        #: None for a surface made otherwise; surfaces derived from this one (extend, fair) do not carry it
        self.boundary = None
        #: how from_shell refitted several faces into this surface (a ShellFit: deviation, tolerance), else None
        self.fit = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_points(cls, xyz: Any, *, approximate: bool = False, tolerance: float = 1e-3,
                    degree: int = 3) -> "Surface":
        """B-spline through (or near) a grid of points. xyz: (n, m, 3); i runs along u, j along v."""
        from gscad.surfaces.builders import from_points

        return from_points(xyz, approximate=approximate, tolerance=tolerance, degree=degree)

    @classmethod
    def from_poles(cls, poles: Any, weights: Any = None, uknots: Any = None, vknots: Any = None,
                   udegree: int = 3, vdegree: int = 3) -> "Surface":
        """Surface from control points (nu, nv, 3), optional weights (nu, nv) and flat knot vectors."""
        from gscad.surfaces.builders import from_poles

        return from_poles(poles, weights, uknots, vknots, udegree, vdegree)

    @classmethod
    def from_wireframe(cls, profiles: Any, guides: Any, tolerance: float = 3e-4,
                       unit: Unit | None = None) -> "Surface":
        """Gordon surface through a curve network (the paper's wireframe, Figs. 9-10).

        ``unit``: the curves' length unit; by default build123d/cadquery Edges and Wires are read in
        mm, (n, 3) arrays and OCC curves in metres (see :func:`gscad.surfaces.builders.from_wireframe`).
        """
        from gscad.surfaces.builders import from_wireframe

        return from_wireframe(profiles, guides, tolerance=tolerance, unit=unit)

    @classmethod
    def from_boundary(cls, curves: Any, unit: Unit | None = None) -> "Surface":
        """Coons surface bounded by four curves forming a closed loop (``unit`` as in from_wireframe)."""
        from gscad.surfaces.builders import from_boundary

        return from_boundary(curves, unit=unit)

    @classmethod
    def from_face(cls, face: Any, unit: Unit | None = None, *, warn_size: bool = True) -> "Surface":
        """Surface of a build123d ``Face``, cadquery ``Face`` or ``TopoDS_Face``, with the face's trim.

        The surface is the face's underlying surface restricted to the face's UV box (an analytic
        surface, e.g. a cylinder or a sphere, converted exactly to a rational B-spline with its trim
        curves); ``boundary`` is the face's trim (:class:`~gscad.surfaces.FaceBoundary`: outer loop =
        supports, holes = free edges), the default cutting outline of a design read from CAD.

        Args:
            face: the face.
            unit: the length unit of the face's coordinates: 'mm', 'cm', 'm', 'in', 'ft', or a number
                of metres per unit. Default (None): 'mm' for a build123d or cadquery Face (their
                convention), 'm' for a raw ``TopoDS_Face`` (gscad's own geometry, as
                :meth:`to_topods` gives it). The surface is scaled to metres: its poles are multiplied
                by the unit's size, weights and knots are kept, so (u, v) are exactly the parameters
                of the face's surface.
            warn_size: warn when the surface is implausibly small or large (below); a file reader
                that makes its own check (naming the file and ``units=``) passes False.

        A surface smaller than 1 m or larger than 1 km across after conversion gets a warning naming
        the unit assumed (see :func:`gscad.units.check_size`).

        Raises:
            InputError: not a face, or an unknown ``unit`` (the message lists the valid names).
        """
        unit = input_unit(face, unit)
        scale = unit_scale(unit)
        shape = getattr(face, "wrapped", face)
        if not isinstance(shape, TopoDS_Shape) or shape.IsNull():
            raise InputError(f"from_face takes a build123d/cadquery Face or a TopoDS_Face, "
                             f"not {type(face).__name__}")
        if shape.ShapeType() != TopAbs_FACE:
            raise InputError(f"from_face takes a face, got a {shape.ShapeType().name}; "
                             "pick one face of the shape first (e.g. shape.faces()[0])")
        topo_face = _occ.nurbs_face(_occ.as_face(shape))
        geom = BRep_Tool.Surface_s(topo_face)
        u0, u1, v0, v1 = BRepTools.UVBounds_s(topo_face)
        bspline = _occ.bspline_surface(geom, (u0, u1, v0, v1))  # a copy: scaling it leaves the face alone
        if scale != 1.0:
            bspline.Scale(gp_Pnt(0.0, 0.0, 0.0), scale)
        srf = cls(bspline)
        from gscad.surfaces.boundary import FaceBoundary

        srf.boundary = FaceBoundary.from_face(topo_face, srf, scale=scale)
        if warn_size:
            check_size(srf.size, unit, "the face")
        return srf

    @classmethod
    def from_shell(cls, faces: Any, *, tolerance: float = 1e-3, unit: Unit | None = None, degree: int = 3,
                   max_spans: int = 64, warn_size: bool = True) -> "Surface":
        """One B-spline refitted through several faces forming one sheet (a polysurface or shell), to
        ``tolerance`` (m), with their joint outline as ``boundary`` and the deviation on ``fit``; InputError
        when the faces form no single open sheet that is a height field over its mean plane (see
        :func:`gscad.surfaces.shell.from_shell`)."""
        from gscad.surfaces.shell import from_shell

        return from_shell(faces, tolerance=tolerance, unit=unit, degree=degree, max_spans=max_spans,
                          warn_size=warn_size)

    @classmethod
    def read(cls, path: str | Path, face: int | str | None = None, units: str | float | None = None) -> "Surface":
        """Read a surface from .step/.stp/.iges/.igs/.brep/.3dm; ``face`` picks one by index or name,
        ``units`` overrides the unit the file declares; the face's trim comes as ``boundary``."""
        from gscad.surfaces.io import read_surface

        return read_surface(path, face=face, units=units)

    def write(self, path: str | Path) -> Path:
        """Write the surface as STEP or BREP (atomically). Returns the path written."""
        from gscad.surfaces.io import write_surface

        return write_surface(self, path)

    # ------------------------------------------------------------------ data
    @property
    def occ(self) -> Geom_BSplineSurface:
        """The OCC surface (a copy each time: the Surface stays immutable)."""
        return self._occ.Copy()

    @property
    def poles(self) -> np.ndarray:
        """Control points, (nu, nv, 3) float, read-only."""
        return self._poles

    @property
    def weights(self) -> np.ndarray:
        """Weights, (nu, nv) float (all ones for a non-rational surface)."""
        return self._homogeneous[..., 3]

    @property
    def is_rational(self) -> bool:
        return self._weights is not None

    @property
    def uknots(self) -> np.ndarray:
        """Flat u knot vector with repeated knots, (nu + udegree + 1,)."""
        return self._uknots

    @property
    def vknots(self) -> np.ndarray:
        return self._vknots

    @property
    def degrees(self) -> tuple[int, int]:
        return self._udegree, self._vdegree

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Parameter bounds (u0, u1, v0, v1)."""
        p, q = self._udegree, self._vdegree
        return (float(self._uknots[p]), float(self._uknots[-p - 1]),
                float(self._vknots[q]), float(self._vknots[-q - 1]))

    @property
    def size(self) -> float:
        """Diagonal of the poles' bounding box, m: the scale for relative tolerances."""
        pts = self._poles.reshape(-1, 3)
        return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))

    def contains(self, u: Any, v: Any, tol: float = 0.0) -> np.ndarray:
        """True where (u, v) lies inside the parameter bounds (widened by ``tol``)."""
        u0, u1, v0, v1 = self.bounds
        u, v = np.asarray(u, float), np.asarray(v, float)
        return (u >= u0 - tol) & (u <= u1 + tol) & (v >= v0 - tol) & (v <= v1 + tol)

    # ------------------------------------------------------------------ evaluation
    def derivatives(self, u: Any, v: Any, order: int = 1) -> np.ndarray:
        """Point and partial derivatives.

        Returns (..., order + 1, order + 1, 3): ``[..., k, l, :]`` = ∂^(k+l)S / ∂u^k ∂v^l for
        k + l <= order (zero elsewhere). ``[..., 0, 0]`` is the point. Outside the bounds the end
        spans are extrapolated, as OCC does.
        """
        if order not in (0, 1, 2):
            raise InputError(f"derivative order {order} must be 0, 1 or 2")
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        shape = u.shape
        uf, vf = u.reshape(-1), v.reshape(-1)
        out = self._power.derivatives(uf, vf, order)
        return out.reshape(shape + (order + 1, order + 1, 3))

    def evaluate(self, u: Any, v: Any) -> np.ndarray:
        """Points S(u, v), (..., 3)."""
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        return self._power.points(u.reshape(-1), v.reshape(-1)).reshape(u.shape + (3,))

    def normal(self, u: Any, v: Any) -> np.ndarray:
        """Unit normals Su × Sv / |Su × Sv|, (..., 3)."""
        d = self.derivatives(u, v, 1)
        n = np.cross(d[..., 1, 0, :], d[..., 0, 1, :])
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return n / length

    def fundamental_forms(self, u: Any, v: Any):
        """First and second fundamental forms: (E, F, G, L, M, N, normal, Su, Sv), each (...,) or (..., 3)."""
        d = self.derivatives(u, v, 2)
        su, sv = d[..., 1, 0, :], d[..., 0, 1, :]
        suu, suv, svv = d[..., 2, 0, :], d[..., 1, 1, :], d[..., 0, 2, :]
        n = np.cross(su, sv)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        dot = lambda a, b: np.einsum("...i,...i->...", a, b)  # noqa: E731
        return (dot(su, su), dot(su, sv), dot(sv, sv), dot(suu, n), dot(suv, n), dot(svv, n), n, su, sv)

    def principal_curvatures(self, u: Any, v: Any) -> Curvatures:
        """Principal curvatures and directions (same signs as OCC's GeomLProp_SLProps)."""
        E, F, G, L, M, N, n, su, sv = self.fundamental_forms(u, v)
        # orthonormal tangent frame e1 = Su/|Su|, e2 = n × e1, written in the (Su, Sv) basis
        len_su = np.sqrt(E)
        det = E * G - F * F
        with np.errstate(invalid="ignore", divide="ignore"):
            a1 = 1.0 / len_su
            # e2 = (−F Su + E Sv) / (|Su| sqrt(det))
            a2, b2 = -F / (len_su * np.sqrt(det)), E / (len_su * np.sqrt(det))
        s11 = L * a1 * a1  # the shape operator in the frame (b1 = 0)
        s12 = L * a1 * a2 + M * a1 * b2
        s22 = L * a2 * a2 + 2 * M * a2 * b2 + N * b2 * b2
        ok = np.isfinite(s11) & np.isfinite(s12) & np.isfinite(s22)
        s11, s12, s22 = (np.where(ok, x, 0.0) for x in (s11, s12, s22))
        # eigen-pairs of the symmetric 2 x 2 matrix in closed form (numpy's batched eigh is 5x slower)
        mean, radius = 0.5 * (s11 + s22), np.hypot(0.5 * (s11 - s22), s12)
        theta = 0.5 * np.arctan2(2 * s12, s11 - s22)  # direction of kmax from e1 (0 at umbilics)
        c, s_ = np.cos(theta)[..., None], np.sin(theta)[..., None]
        e1 = su * a1[..., None]
        e2 = su * a2[..., None] + sv * b2[..., None]
        dmax = c * e1 + s_ * e2
        dmin = c * e2 - s_ * e1
        nan = np.where(ok, 0.0, np.nan)
        return Curvatures(mean + radius + nan, mean - radius + nan, dmax + nan[..., None],
                          dmin + nan[..., None], n)

    def area(self, samples_per_span: int = 8) -> float:
        """Surface area, m², by Gauss-Legendre quadrature on every knot span."""
        gu, wu = self._quadrature(self._uknots, self._udegree, samples_per_span)
        gv, wv = self._quadrature(self._vknots, self._vdegree, samples_per_span)
        uu, vv = np.meshgrid(gu, gv, indexing="ij")
        d = self.derivatives(uu, vv, 1)
        da = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1)
        return float(np.einsum("i,j,ij->", wu, wv, da))

    @staticmethod
    def _quadrature(knots: np.ndarray, degree: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        x, w = np.polynomial.legendre.leggauss(n)
        breaks = _bspline.domain_breaks(knots, degree)
        a, b = breaks[:-1, None], breaks[1:, None]
        return ((a + b) / 2 + (b - a) / 2 * x).ravel(), ((b - a) / 2 * w).ravel()

    def sample_grid(self, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """Uniform parameter grid: (uu, vv) each (nu, nv)."""
        u0, u1, v0, v1 = self.bounds
        return np.meshgrid(np.linspace(u0, u1, nu), np.linspace(v0, v1, nv), indexing="ij")

    def closest_point(self, xyz: Any, tol: float = 1e-12, max_iter: int = 30) -> tuple[np.ndarray, np.ndarray]:
        """Nearest points of the surface (within its bounds) to (..., 3) points.

        Returns ``(uv (..., 2), points (..., 3))``. Seeded from a dense sample (k-d tree), then Newton
        on the squared distance, clamped to the bounds.
        """
        from scipy.spatial import cKDTree

        xyz = _occ.check_finite("points", xyz)
        if xyz.shape[-1] != 3:
            raise InputError(f"points must have shape (..., 3), got {xyz.shape}")
        shape = xyz.shape[:-1]
        p = xyz.reshape(-1, 3)
        nu = max(4 * (self._poles.shape[0] + self._udegree), 64)
        nv = max(4 * (self._poles.shape[1] + self._vdegree), 64)
        uu, vv = self.sample_grid(nu, nv)
        pts = self.evaluate(uu, vv).reshape(-1, 3)
        _, idx = cKDTree(pts).query(p)
        u, v = uu.ravel()[idx], vv.ravel()[idx]
        u0, u1, v0, v1 = self.bounds
        for _ in range(max_iter):
            d = self.derivatives(u, v, 2)
            r = d[:, 0, 0] - p
            su, sv = d[:, 1, 0], d[:, 0, 1]
            g = np.stack([np.einsum("ij,ij->i", r, su), np.einsum("ij,ij->i", r, sv)], -1)
            h11 = np.einsum("ij,ij->i", su, su) + np.einsum("ij,ij->i", r, d[:, 2, 0])
            h12 = np.einsum("ij,ij->i", su, sv) + np.einsum("ij,ij->i", r, d[:, 1, 1])
            h22 = np.einsum("ij,ij->i", sv, sv) + np.einsum("ij,ij->i", r, d[:, 0, 2])
            det = h11 * h22 - h12 * h12
            good = (det > 0) & (h11 > 0)
            # Newton where the Hessian is positive definite, a Gauss-Newton step elsewhere
            g11 = np.einsum("ij,ij->i", su, su)
            g12 = np.einsum("ij,ij->i", su, sv)
            g22 = np.einsum("ij,ij->i", sv, sv)
            h11, h12, h22 = np.where(good, h11, g11), np.where(good, h12, g12), np.where(good, h22, g22)
            det = h11 * h22 - h12 * h12
            du = -(h22 * g[:, 0] - h12 * g[:, 1]) / det
            dv = -(h11 * g[:, 1] - h12 * g[:, 0]) / det
            un, vn = np.clip(u + du, u0, u1), np.clip(v + dv, v0, v1)
            step = np.maximum(np.abs(un - u) / (u1 - u0), np.abs(vn - v) / (v1 - v0))
            u, v = un, vn
            if np.all(step < tol):
                break
        uv = np.stack([u, v], -1)
        return uv.reshape(shape + (2,)), self.evaluate(u, v).reshape(shape + (3,))

    # ------------------------------------------------------------------ editing and export
    def with_poles(self, poles: Any, weights: Any = None) -> "Surface":
        """A new Surface with the same knots and degrees and new control points (nu, nv, 3)."""
        poles = _occ.check_finite("poles", poles)
        if poles.shape != self._poles.shape:
            raise InputError(f"poles must keep the shape {self._poles.shape}, got {poles.shape}")
        w = self._weights if weights is None else np.asarray(weights, dtype=float)
        return Surface.from_poles(poles, w, self._uknots, self._vknots, self._udegree, self._vdegree)

    def with_pole(self, i: int, j: int, xyz: Any, weight: float | None = None) -> "Surface":
        """A new Surface with pole (i, j) (0-based) moved to ``xyz``: sculpting by control points."""
        nu, nv = self._poles.shape[:2]
        if not (-nu <= i < nu and -nv <= j < nv):
            raise InputError(f"pole index ({i}, {j}) is outside the {nu} x {nv} control net")
        poles = self._poles.copy()
        poles[i, j] = _occ.check_finite("pole", np.asarray(xyz, dtype=float).reshape(3))
        w = None if self._weights is None else self._weights.copy()
        if weight is not None:
            if w is None:
                w = np.ones(poles.shape[:2])
            w[i, j] = float(weight)
        return self.with_poles(poles, w)

    def to_face(self, unit: Unit = "mm") -> "build123d.Face":
        """The surface as a build123d Face (untrimmed), in ``unit`` (default 'mm', build123d's convention).

        ``unit`` as in :meth:`from_face`: the poles are divided by the unit's size (weights, knots and
        so (u, v) unchanged), so ``Surface.from_face(srf.to_face())`` is ``srf`` again and
        ``build123d.export_step(srf.to_face(), path)`` with build123d's default (mm) has the right size.
        """
        import build123d

        return build123d.Face(self._face(unit_scale(unit)))

    def to_build123d(self, unit: Unit = "mm") -> "build123d.Face":
        """Same as :meth:`to_face`: the surface as a build123d Face in ``unit`` (default 'mm')."""
        return self.to_face(unit)

    def to_cadquery(self, unit: Unit = "mm") -> Any:
        """The surface as a cadquery Face (untrimmed) in ``unit`` (default 'mm', cadquery's convention).

        Needs the ``cadquery`` extra.
        """
        try:
            import cadquery as cq
        except ImportError as exc:
            from gscad.errors import MissingExtraError

            raise MissingExtraError("cadquery", "cadquery", "Surface.to_cadquery") from exc
        return cq.Face(self._face(unit_scale(unit)))

    def to_topods(self):
        """The surface as a ``TopoDS_Face`` in metres: the raw OCC handle of gscad's own geometry.

        Unlike :meth:`to_face` there is no unit conversion: raw OCC shapes handed around inside gscad
        (and to OCC algorithms) are in metres, as :attr:`occ` is, and :meth:`from_face` reads a raw
        ``TopoDS_Face`` in metres too (``Surface.from_face(srf.to_topods())`` is ``srf``).
        """
        return self._face(1.0)

    def _face(self, scale: float):
        """A ``TopoDS_Face`` of the surface with lengths divided by ``scale`` (metres per unit)."""
        geom = self._occ
        if scale != 1.0:
            geom = self._occ.Copy()
            geom.Scale(gp_Pnt(0.0, 0.0, 0.0), 1.0 / scale)
        maker = BRepBuilderAPI_MakeFace(geom, 1e-7 / scale)
        if not maker.IsDone():  # pragma: no cover - a valid B-spline always makes a face
            raise GeometryError("OpenCascade could not make a face of the surface")
        return maker.Face()

    def to_dict(self) -> dict:
        """JSON-ready description (poles, weights, knots, degrees)."""
        return {
            "type": "bspline_surface",
            "degrees": [self._udegree, self._vdegree],
            "uknots": self._uknots.tolist(),
            "vknots": self._vknots.tolist(),
            "poles": self._poles.tolist(),
            "weights": None if self._weights is None else self._weights.tolist(),
            "version": 1,
        }

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "", field: str = "") -> "Surface":
        """From ``to_dict()`` output, validated against ``gscad._schema.SURFACE_FILE`` (every number finite;
        dicts written before the ``version`` key load too). ``where`` (a file name) and ``field`` (the key
        holding the surface in that file) start the InputError's message."""
        from gscad import _schema

        where = where or "surface"
        if field:
            if not isinstance(data, dict):
                raise _schema.fail(where, f"field '{field}' must be a surface object, got {type(data).__name__}")
            f = _schema.check({field: data}, _schema.Schema("surface", {field: _schema.F(
                "object", schema=_schema.SURFACE_FILE)}), where)[field]
        else:
            f = _schema.check(data, _schema.SURFACE_FILE, where)
        p, q = (int(d) for d in f["degrees"])
        try:
            return cls.from_poles(f["poles"], f.get("weights"), f["uknots"], f["vknots"], p, q)
        except InputError as exc:
            raise _schema.fail(where, f"field '{field or 'poles'}' is not a valid B-spline surface ({exc})") from None

    def __repr__(self) -> str:
        nu, nv = self._poles.shape[:2]
        kind = "rational " if self.is_rational else ""
        return (f"<Surface {kind}degree {self._udegree}x{self._vdegree}, {nu}x{nv} poles, "
                f"bounds {tuple(round(b, 6) for b in self.bounds)}>")
