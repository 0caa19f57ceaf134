"""Surface builders: point grids, control nets, curve networks, boundaries."""

from __future__ import annotations

from typing import Any

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve
from OCP.BRepTools import BRepTools_WireExplorer
from OCP.Geom import Geom_BoundedCurve, Geom_BSplineCurve, Geom_BSplineSurface, Geom_Curve, Geom_TrimmedCurve
from OCP.GeomAbs import GeomAbs_C2
from OCP.GeomAPI import GeomAPI_ExtremaCurveCurve, GeomAPI_Interpolate, GeomAPI_PointsToBSplineSurface
from OCP.GeomConvert import GeomConvert, GeomConvert_CompCurveToBSplineCurve
from OCP.GeomFill import GeomFill_BSplineCurves, GeomFill_FillingStyle
from OCP.gp import gp_Pnt
from OCP.TopAbs import TopAbs_EDGE, TopAbs_REVERSED, TopAbs_WIRE
from OCP.TopoDS import TopoDS, TopoDS_Shape

from gscad import _occ
from gscad.errors import GeometryError, InputError
from gscad.surfaces.surface import Surface
from gscad.units import check_size, input_unit, unit_scale

__all__ = ["from_points", "from_poles", "from_wireframe", "from_boundary", "to_bspline_curve",
           "clamped_knots"]


def _point_grid(xyz: Any, name: str = "points") -> np.ndarray:
    try:
        grid = np.asarray(xyz, dtype=float)
    except (TypeError, ValueError) as exc:  # ragged lists or non-numbers
        raise InputError(f"{name} must be an (n, m, 3) array of numbers (every row the same length)") from exc
    if grid.ndim != 3 or grid.shape[2] != 3:
        raise InputError(f"{name} must have shape (n, m, 3), got {grid.shape}")
    if grid.shape[0] < 2 or grid.shape[1] < 2:
        raise InputError(f"{name} needs at least 2 x 2 points, got {grid.shape[0]} x {grid.shape[1]}")
    return _occ.check_finite(name, grid)


def _check_distinct(grid: np.ndarray) -> None:
    """Consecutive points along either direction must differ (no repeated rows or columns)."""
    scale = float(np.ptp(grid.reshape(-1, 3), axis=0).max()) or 1.0
    for axis, label in ((0, "row"), (1, "column")):
        step = np.linalg.norm(np.diff(grid, axis=axis), axis=-1)
        if step.size == 0:
            continue
        # a whole repeated row/column (every point coincides with its neighbour) is degenerate
        flat = np.all(step <= 1e-9 * scale, axis=1 - axis)
        if np.any(flat):
            k = int(np.argmax(flat))
            raise InputError(
                f"points {label}s {k} and {k + 1} coincide: remove repeated {label}s from the grid")
        if np.any(step <= 1e-9 * scale):
            i, j = np.argwhere(step <= 1e-9 * scale)[0]
            raise InputError(f"points ({i}, {j}) and their neighbour along axis {axis} coincide: "
                             "a grid needs distinct consecutive points")


def from_points(xyz: Any, *, approximate: bool = False, tolerance: float = 1e-3, degree: int = 3) -> Surface:
    """B-spline surface through a grid of points (``approximate=False``) or within ``tolerance`` of it.

    xyz: (n, m, 3) float, i along u and j along v. Chord-length parameters (OCC's default), so the
    grid points are not at uniform (u, v).
    """
    grid = _point_grid(xyz)
    _check_distinct(grid)
    if not 1 <= degree <= 8:
        raise InputError(f"degree {degree} must be between 1 and 8")
    try:
        if approximate:
            if tolerance <= 0:
                raise InputError(f"approximation tolerance {tolerance:g} m must be > 0")
            deg_max = max(degree, 6 if _occ.OCP8 else 5)
            api = GeomAPI_PointsToBSplineSurface(_occ.arr2_pnt(grid), min(degree, 3), deg_max,
                                                 GeomAbs_C2, float(tolerance))
        else:
            api = GeomAPI_PointsToBSplineSurface()
            api.Interpolate(_occ.arr2_pnt(grid))
    except InputError:
        raise
    except Exception as exc:  # Standard_Failure from the approximation
        raise GeometryError(f"OpenCascade could not fit a surface to the points ({exc}); "
                            "check that the grid is regular and not folded") from exc
    if not api.IsDone():
        raise GeometryError("OpenCascade could not fit a surface to the points; "
                            "check that the grid is regular and not folded")
    return Surface(api.Surface())


def clamped_knots(n_poles: int, degree: int) -> np.ndarray:
    """Uniform clamped knot vector on [0, 1], (n_poles + degree + 1,)."""
    inner = np.linspace(0.0, 1.0, n_poles - degree + 1)
    return np.concatenate([np.zeros(degree), inner, np.ones(degree)])


def _distinct_knots(flat: np.ndarray, n_poles: int, degree: int, name: str) -> tuple[list, list]:
    flat = _occ.check_finite(name, flat).ravel()
    if flat.size != n_poles + degree + 1:
        raise InputError(f"{name} has {flat.size} values; {n_poles} poles of degree {degree} "
                         f"need {n_poles + degree + 1}")
    if np.any(np.diff(flat) < 0):
        raise InputError(f"{name} must be non-decreasing")
    values, counts = np.unique(flat, return_counts=True)
    if np.any(counts > degree + 1):
        raise InputError(f"{name}: no knot may repeat more than degree + 1 = {degree + 1} times")
    return values.tolist(), counts.tolist()


def from_poles(poles: Any, weights: Any = None, uknots: Any = None, vknots: Any = None,
               udegree: int = 3, vdegree: int = 3) -> Surface:
    """Surface from a control net.

    poles: (nu, nv, 3); weights: (nu, nv) > 0 or None; uknots, vknots: flat knot vectors of length
    nu + udegree + 1 and nv + vdegree + 1 (default: uniform, clamped on [0, 1]).
    """
    net = _point_grid(poles, "poles")
    nu, nv = net.shape[:2]
    for name, deg, n in (("udegree", udegree, nu), ("vdegree", vdegree, nv)):
        if not 1 <= int(deg) <= 25:
            raise InputError(f"{name} {deg} must be between 1 and 25")
        if n < int(deg) + 1:
            raise InputError(f"{n} poles are too few for {name} {deg}: give at least {int(deg) + 1}")
    uk = clamped_knots(nu, udegree) if uknots is None else np.asarray(uknots, dtype=float)
    vk = clamped_knots(nv, vdegree) if vknots is None else np.asarray(vknots, dtype=float)
    uval, umult = _distinct_knots(uk, nu, udegree, "uknots")
    vval, vmult = _distinct_knots(vk, nv, vdegree, "vknots")
    args = [_occ.arr2_pnt(net)]
    if weights is not None:
        w = _occ.check_finite("weights", weights)
        if w.shape != (nu, nv):
            raise InputError(f"weights must have shape {(nu, nv)}, got {w.shape}")
        if np.any(w <= 0):
            raise InputError("weights must all be > 0")
        args.append(_occ.arr2_real(w))
    try:
        s = Geom_BSplineSurface(*args, _occ.arr1_real(uval), _occ.arr1_real(vval),
                                _occ.arr1_int(umult), _occ.arr1_int(vmult), int(udegree), int(vdegree))
    except Exception as exc:
        raise InputError(f"OpenCascade refused the control net ({exc}); check knots and degrees") from exc
    return Surface(s)


# ---------------------------------------------------------------------------------------------- curves
def _sample(curve: Geom_Curve, n: int) -> np.ndarray:
    t0, t1 = curve.FirstParameter(), curve.LastParameter()
    return np.array([curve.Value(float(t)).Coord() for t in np.linspace(t0, t1, n)])


def _interpolate_points(points: Any, name: str) -> Geom_BSplineCurve:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an (n, 3) array of points, an Edge/Wire or an OCC curve") from exc
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{name} must be an (n, 3) array of points, got shape {pts.shape}")
    if len(pts) < 2:
        raise InputError(f"{name} needs at least 2 points, got {len(pts)}")
    _occ.check_finite(name, pts)
    scale = float(np.ptp(pts, axis=0).max())
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if scale == 0 or np.any(step <= 1e-9 * scale):
        k = int(np.argmin(step))
        raise InputError(f"{name}: points {k} and {k + 1} coincide; remove repeated points")
    try:
        api = GeomAPI_Interpolate(_occ.harr1_pnt(pts), False, 1e-9 * scale)
        api.Perform()
        ok = api.IsDone()
    except Exception as exc:  # Standard_ConstructionError
        raise InputError(f"{name}: OpenCascade could not interpolate the points ({exc}); "
                         "check that they are distinct and ordered along the curve") from exc
    if not ok:
        raise InputError(f"{name}: OpenCascade could not interpolate the points; "
                         "check that they are distinct and ordered along the curve")
    return api.Curve()


def _edge_curve(edge, name: str) -> Geom_BSplineCurve:
    edge = TopoDS.Edge(edge)
    adaptor = BRepAdaptor_Curve(edge)
    curve = BRep_Tool.Curve_s(edge, 0.0, 1.0)  # carries the edge's location
    if curve is None:
        raise InputError(f"{name} is an edge without a 3D curve")
    t0, t1 = adaptor.FirstParameter(), adaptor.LastParameter()
    bs = _geom_curve(Geom_TrimmedCurve(curve, t0, t1), name)
    if edge.Orientation() == TopAbs_REVERSED:
        bs.Reverse()
    return bs


def _geom_curve(curve: Geom_Curve, name: str) -> Geom_BSplineCurve:
    if isinstance(curve, Geom_BSplineCurve):
        out = curve.Copy()
    elif isinstance(curve, Geom_BoundedCurve):
        out = GeomConvert.CurveToBSplineCurve_s(curve)
    else:
        t0, t1 = curve.FirstParameter(), curve.LastParameter()
        if not (np.isfinite(t0) and np.isfinite(t1)) or max(abs(t0), abs(t1)) > 1e50:
            raise InputError(f"{name} is an unbounded {curve.DynamicType().Name()}: "
                             "trim it first (Geom_TrimmedCurve or a build123d Edge)")
        out = GeomConvert.CurveToBSplineCurve_s(Geom_TrimmedCurve(curve, t0, t1))
    if out.IsPeriodic():
        out.SetNotPeriodic()
    return out


def to_bspline_curve(curve: Any, name: str = "curve", unit: Any = None) -> Geom_BSplineCurve:
    """Any curve description → a new, non-periodic ``Geom_BSplineCurve``, in metres.

    curve: (n, 3) float points (interpolated by a C2 cubic B-spline through every point, chord-length
    parameters); a build123d/cadquery ``Edge`` or ``Wire`` (a wire's edges are joined in order); a
    ``TopoDS_Edge``/``TopoDS_Wire``; or any bounded OCC ``Geom_Curve``.
    unit: the curve's length unit ('mm', 'cm', 'm', 'in', 'ft' or metres per unit; see
    :mod:`gscad.units`). Default: 'mm' for a build123d/cadquery Edge or Wire (their convention),
    metres for arrays and raw OCC objects. The curve is scaled to metres (poles only).
    """
    scale = unit_scale(input_unit(curve, unit))
    out = _bspline_curve(curve, name)
    if scale != 1.0:
        out.Scale(gp_Pnt(0.0, 0.0, 0.0), scale)
    return out


def _bspline_curve(curve: Any, name: str) -> Geom_BSplineCurve:
    if isinstance(curve, Geom_Curve):
        return _geom_curve(curve, name)
    shape = getattr(curve, "wrapped", curve)
    if isinstance(shape, TopoDS_Shape):
        if shape.IsNull():
            raise InputError(f"{name} is an empty shape")
        if shape.ShapeType() == TopAbs_EDGE:
            return _edge_curve(shape, name)
        if shape.ShapeType() == TopAbs_WIRE:
            joined = None
            explorer = BRepTools_WireExplorer(TopoDS.Wire(shape))
            while explorer.More():
                piece = _edge_curve(explorer.Current(), name)
                if joined is None:
                    joined = GeomConvert_CompCurveToBSplineCurve(piece)
                elif not joined.Add(piece, 1e-6, True):
                    raise InputError(f"{name}: the edges of the wire do not join end to end")
                explorer.Next()
            if joined is None:
                raise InputError(f"{name} is a wire without edges")
            return _geom_curve(joined.BSplineCurve(), name)
        raise InputError(f"{name} must be an edge or a wire, got a {shape.ShapeType().name}")
    return _interpolate_points(curve, name)


def _curve_list(curves: Any, label: str, minimum: int, unit: Any = None) -> list[Geom_BSplineCurve]:
    if isinstance(curves, np.ndarray) and curves.ndim == 3:
        curves = list(curves)
    if isinstance(curves, (str, bytes)) or not hasattr(curves, "__iter__"):
        raise InputError(f"{label}s must be a list of curves")
    out = [to_bspline_curve(c, f"{label} {k}", unit) for k, c in enumerate(curves)]
    if len(out) < minimum:
        raise InputError(f"give at least {minimum} {label}s, got {len(out)}")
    return out


def _curve_distance(a: Geom_BSplineCurve, b: Geom_BSplineCurve, sa: np.ndarray, sb: np.ndarray) -> float:
    """Smallest distance between two curves: dense samples, refined by OCC's curve-curve extrema."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(sb).query(sa)
    best = float(d.min())
    try:
        ext = GeomAPI_ExtremaCurveCurve(a, b)
        if ext.NbExtrema() > 0:
            best = min(best, float(ext.LowerDistance()))
    except Exception:  # extrema may fail on (near) parallel curves; the samples stand
        pass
    return best


def _point_curve_distance(p: np.ndarray, samples: np.ndarray, curve: Geom_BSplineCurve) -> float:
    from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve

    best = float(np.linalg.norm(samples - p, axis=1).min())
    try:
        proj = GeomAPI_ProjectPointOnCurve(gp_Pnt(*p), curve)
        if proj.NbPoints() > 0:
            best = min(best, float(proj.LowerDistance()))
    except Exception:
        pass
    return best


def _check_network(profiles: list, guides: list, tolerance: float) -> None:
    n = 200
    ps = [_sample(c, n) for c in profiles]
    gs = [_sample(c, n) for c in guides]
    for i, (pc, psamp) in enumerate(zip(profiles, ps)):
        for j, (gc, gsamp) in enumerate(zip(guides, gs)):
            d = _curve_distance(pc, gc, psamp, gsamp)
            if d > tolerance:
                raise GeometryError(
                    f"profile {i} and guide {j} do not meet: they pass {d:.4g} m apart "
                    f"(tolerance {tolerance:g} m). Every profile must cross every guide: move the "
                    "curves so they intersect, or raise the tolerance")
    for label, family, samples, other, other_samples, olabel in (
            ("profile", profiles, ps, guides, gs, "guide"), ("guide", guides, gs, profiles, ps, "profile")):
        for i, s in enumerate(samples):
            for end, p in (("start", s[0]), ("end", s[-1])):
                d = min(_point_curve_distance(p, os_, oc) for oc, os_ in zip(other, other_samples))
                if d > tolerance:
                    raise GeometryError(
                        f"the {end} of {label} {i} lies {d:.4g} m from every {olabel} (tolerance "
                        f"{tolerance:g} m): both ends of each {label} must lie on a {olabel}; "
                        f"trim or extend it to the outermost {olabel}s")


def _check_drawn_size(srf: Surface, curves: list, unit: Any, what: str) -> None:
    """The size warning of :func:`gscad.units.check_size` when some curve came in a unit (an explicit
    ``unit`` or a build123d/cadquery shape, read as mm): arrays and OCC curves are gscad's metres."""
    if unit is not None or any(hasattr(c, "wrapped") for c in curves):
        check_size(srf.size, "mm" if unit is None else unit, what, stacklevel=4)


def from_wireframe(profiles: Any, guides: Any, tolerance: float = 3e-4, unit: Any = None) -> Surface:
    """Gordon surface through a curve network: the outline and sections of the paper's Figs. 9-10.

    profiles, guides: two families of curves (each at least 2), every profile crossing every guide,
    the ends of each curve lying on the outermost curves of the other family (so the outline is the
    first and last profile and the first and last guide). Each curve is an (n, 3) float array of
    points (interpolated), a build123d/cadquery Edge or Wire, or an OCC Geom curve.
    tolerance: m, how far apart crossing curves may pass (after conversion to metres).
    unit: the curves' length unit (see :func:`to_bspline_curve`): by default build123d/cadquery
    Edges and Wires are read in mm, arrays and OCC curves in metres; a given unit applies to all.

    The surface runs along the profiles in u and along the guides in v (``ocp_gordon``, the Gordon
    construction build123d's ``Face.make_gordon_surface`` uses). The network is checked first:
    curves that do not meet raise a GeometryError naming them.
    """
    if not tolerance > 0:
        raise InputError(f"tolerance {tolerance:g} m must be > 0")
    pro = _curve_list(profiles, "profile", 2, unit)
    gui = _curve_list(guides, "guide", 2, unit)
    _check_network(pro, gui, float(tolerance))
    from ocp_gordon import interpolate_curve_network

    try:
        with _occ.quiet():
            srf = interpolate_curve_network(pro, gui, tolerance=float(tolerance))
    except Exception as exc:  # ocp_gordon's own errors and OCC's Standard_Failure
        raise GeometryError(
            f"the Gordon surface could not be built from the curve network ({type(exc).__name__}: {exc}); "
            "check that profiles and guides cross once each and do not overlap") from exc
    out = Surface(srf)
    _check_drawn_size(out, [*profiles, *guides], unit, "the wireframe's surface")
    return out


# --------------------------------------------------------------------------------------- boundary
def _arrange_loop(curves: list[Geom_BSplineCurve], tol: float) -> list[Geom_BSplineCurve]:
    """Order and orient four curves into a loop c0 → c1 → c2 → c3 → c0; snap ends within tol."""
    def ends(c):
        return np.array(c.StartPoint().Coord()), np.array(c.EndPoint().Coord())

    loop = [curves[0]]
    rest = list(range(1, len(curves)))
    while rest:
        tail = ends(loop[-1])[1]
        best = None
        for k in rest:
            a, b = ends(curves[k])
            for rev, p in ((False, a), (True, b)):
                d = float(np.linalg.norm(p - tail))
                if best is None or d < best[0]:
                    best = (d, k, rev)
        d, k, rev = best
        if d > tol:
            raise GeometryError(
                f"the boundary curves do not form a closed loop: the end of curve {len(loop) - 1} of the "
                f"loop is {d:.4g} m from the nearest free curve end (tolerance {tol:g} m); "
                "make consecutive curves share their end points")
        c = curves[k].Copy()
        if rev:
            c.Reverse()
        loop.append(c)
        rest.remove(k)
    gap = float(np.linalg.norm(ends(loop[-1])[1] - ends(loop[0])[0]))
    if gap > tol:
        raise GeometryError(f"the boundary curves do not close: the last end is {gap:.4g} m from the first "
                            f"start (tolerance {tol:g} m); make the four curves form a closed loop")
    # snap: every shared corner becomes the mean of the two ends (first/last poles of clamped curves)
    for k in range(4):
        a, b = loop[k], loop[(k + 1) % 4]
        p = 0.5 * (ends(a)[1] + ends(b)[0])
        a.SetPole(a.NbPoles(), gp_Pnt(*p))
        b.SetPole(1, gp_Pnt(*p))
    return loop


def from_boundary(curves: Any, tolerance: float = 1e-6, unit: Any = None) -> Surface:
    """Coons surface bounded by four curves forming a closed loop.

    curves: four curves (any order and orientation: they are arranged into a loop), each an (n, 3)
    float array of points, a build123d Edge/Wire or an OCC Geom curve. Consecutive curves must
    share their end points within ``tolerance`` m (the ends are snapped together). unit: the curves'
    length unit, as in :func:`from_wireframe` (build123d/cadquery shapes mm, arrays and OCC curves m).
    The boundary is reproduced exactly: u runs along the first curve, v from its start along the
    side that closes the loop. GeomFill's Coons style blends the sides with cubic (Hermite) functions,
    so four straight sides give S = a C1 + ... with weights 3t² - 2t³, not the bilinear patch.
    """
    try:
        curves = list(curves)
    except TypeError as exc:
        raise InputError("from_boundary takes a list of 4 curves") from exc
    if len(curves) != 4:
        raise InputError(f"from_boundary takes exactly 4 curves forming a closed loop, got {len(curves)}; "
                         "split or join boundary curves so there are four sides")
    bs = [to_bspline_curve(c, f"boundary curve {k}", unit) for k, c in enumerate(curves)]
    for k, c in enumerate(bs):
        if c.StartPoint().Distance(c.EndPoint()) <= tolerance:
            raise InputError(f"boundary curve {k} is closed or has zero length: give four open sides")
        if c.Degree() < 3:  # GeomFill's Coons style needs at least 4 poles per curve
            c.IncreaseDegree(3)
    loop = _arrange_loop(bs, float(tolerance))
    try:
        fill = GeomFill_BSplineCurves(loop[0], loop[1], loop[2], loop[3],
                                      GeomFill_FillingStyle.GeomFill_CoonsStyle)
        srf = fill.Surface()
    except Exception as exc:
        raise GeometryError(f"OpenCascade could not fill the boundary ({exc}); check that the four "
                            "curves form a simple closed loop") from exc
    out = Surface(srf)
    _check_drawn_size(out, curves, unit, "the boundary's surface")
    return out
