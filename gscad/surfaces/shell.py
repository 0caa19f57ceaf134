"""One NURBS surface through a polysurface (a shell of several faces): :func:`from_shell`.

A roof drawn as several faces (a Rhino polysurface, a STEP shell) becomes one B-spline surface the
compass method can mesh. The faces are sewn and checked to form one open, manifold, orientable sheet,
then refitted as a height field over the sheet's mean plane (P0, e1, e2, n from a PCA of samples):

    S(u, v) = P0 + u e1 + v e2 + h(u, v) n,

(u, v) the plane coordinates in metres and h a tensor B-spline fitted by least squares to dense samples
of the faces, with a weak thin-plate penalty that carries it smoothly past the sheet's outline (where
there is no data). Its poles are exactly P0 + g_i e1 + g_j e2 + c_ij n (g: Greville abscissae, c: the
coefficients of h), so a point's (u, v) is its projection onto the plane: the sheet's free boundary,
projected, is exactly its trim in (u, v) (edges are B-splines; projection maps their poles).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_FORWARD, TopAbs_REVERSED
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS_Shape

from gscad import _occ
from gscad.errors import GeometryError, InputError
from gscad.surfaces.boundary import BoundaryCurve, FaceBoundary
from gscad.surfaces.surface import Surface
from gscad.units import Unit, check_size, input_unit, scale_shape, unit_scale

__all__ = ["from_shell", "ShellFit"]

_STEEPEST = 80.0  # degrees: the steepest normal a height field over the mean plane may have
_SAMPLES = 256  # samples of the faces along their bounding-box diagonal
_SMOOTH = 1e-3  # weight of the thin-plate penalty on h, relative to the data term
_ADVICE = "refit it as one surface in your CAD program, or choose one face with --face"


@dataclass(frozen=True, eq=False)
class ShellFit:
    """How :func:`from_shell` fitted the faces (on ``srf.fit``).

    Attributes:
        max_deviation, rms_deviation: m, largest and RMS distance of the faces' samples to the surface.
        tolerance: m, the tolerance asked for. faces: number of faces. samples: number of samples.
        spans: (nu, nv) knot spans of the fit.
        origin: (3,) float, P0 (m); axes: (3, 3) float, rows e1, e2, n (unit, right-handed):
            S(u, v) = origin + u e1 + v e2 + h(u, v) n.
    """

    max_deviation: float
    rms_deviation: float
    tolerance: float
    faces: int
    samples: int
    spans: tuple[int, int]
    origin: np.ndarray
    axes: np.ndarray

    def to_dict(self) -> dict:
        return {"max_deviation": self.max_deviation, "rms_deviation": self.rms_deviation,
                "tolerance": self.tolerance, "faces": self.faces, "samples": self.samples,
                "spans": list(self.spans), "origin": self.origin.tolist(), "axes": self.axes.tolist()}


def from_shell(faces: Any, *, tolerance: float = 1e-3, unit: Unit | None = None, degree: int = 3,
               max_spans: int = 64, warn_size: bool = True) -> Surface:
    """One B-spline surface through several faces that form one sheet, with their joint outline.

    Args:
        faces: a list of faces (``TopoDS_Face``, build123d or cadquery Faces), or one shape holding them
            (a TopoDS shell or compound, a build123d Shell or Compound).
        tolerance: m, the largest distance allowed between the faces and the fitted surface; the faces
            are sewn with min(tolerance, their size / 1000) (edges closer than that are joined).
        unit: the faces' length unit (as :meth:`Surface.from_face`: default 'mm' for build123d/cadquery
            objects, 'm' for raw TopoDS ones; decided by the first item).
        degree: of the fitted surface in u and v.
        max_spans: the most knot spans along the sheet's longer side; knots are doubled from 4 until
            the samples lie within ``tolerance``.
        warn_size: warn when the sheet is implausibly small or large (see :func:`gscad.units.check_size`).

    Returns:
        The Surface over the mean plane's (u, v) (m), a little larger than the sheet; ``boundary`` is the
        sheet's free boundary (outer loop = supports, the others holes), ``fit`` a :class:`ShellFit`.

    Raises:
        InputError: the faces do not form one open, manifold, orientable sheet that is a height field
            over its mean plane (the message says which and what to do; faces are numbered in the
            order given, a shell's in its own order).
        GeometryError: the samples stay farther than ``tolerance`` from the surface with ``max_spans``
            spans: an error rather than a warning, since the tolerance is the promise the outline and
            every later stage rely on; pass a larger ``tolerance`` or ``max_spans``.
    """
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"tolerance {tolerance} m must be > 0")
    if not 1 <= int(degree) <= 9 or int(max_spans) < 1:
        raise InputError(f"degree {degree} must be 1 to 9 and max_spans {max_spans} at least 1")
    unit, topo = _input_faces(faces, unit)
    size = _size(topo)
    sew = min(tolerance, 1e-3 * size)  # m: edges closer than this are joined
    sewn, drawn = _sew(topo, sew)
    free = _check_sheet(sewn)
    patches = [_patch(k, f) for k, f in enumerate(drawn)]
    xyz, normals = _samples(sewn, patches, size / _SAMPLES)
    origin, axes = _mean_plane(xyz, normals)
    loops = [_plan_loop(chain, origin, axes) for chain in _chains(free, 10 * sew)]
    loops.sort(key=lambda loop: -abs(_area(_loop_uv(loop))))
    _check_height_field(normals @ axes[2], loops, len(sewn))
    plan = (xyz - origin) @ axes[:2].T
    srf, spans = _fit(plan, (xyz - origin) @ axes[2], origin, axes, tolerance, int(degree), int(max_spans))
    d = np.linalg.norm(srf.closest_point(xyz)[1] - xyz, axis=1)
    if d.max() > tolerance:
        at = ", ".join(f"{x:.3f}" for x in xyz[np.argmax(d)])
        raise GeometryError(f"{_sheet(len(sewn))} lies up to {d.max():.3g} m from the best fit (at ({at}) m) "
                            f"with {spans[0]} x {spans[1]} spans (tolerance {tolerance:g} m): "
                            f"{_crease(sewn, patches)}pass a larger tolerance or max_spans, or {_ADVICE}")
    srf.boundary = FaceBoundary(srf, loops)
    srf.fit = ShellFit(float(d.max()), float(np.sqrt(np.mean(d * d))), float(tolerance), len(sewn), len(xyz),
                       spans, origin, axes)
    if warn_size:
        check_size(srf.size, unit, "the faces")
    return srf


# ------------------------------------------------------------------------------------------ topology
def _sheet(n: int) -> str:
    return "the face" if n == 1 else f"the sheet of {n} faces"


def _patch(k: int, face: Any) -> Surface:
    """The Surface and trim of face k as drawn (sewing moves edges a little off the surfaces); taken the
    FORWARD way (the side up is the sewn face's, see _samples): FaceBoundary.from_face reads the trim of a
    REVERSED face as a crossed loop."""
    try:
        return Surface.from_face(_occ.as_face(face.Oriented(TopAbs_FORWARD)), unit="m", warn_size=False)
    except (InputError, GeometryError) as exc:
        raise type(exc)(f"face {k} of the sheet: {exc}") from exc


def _input_faces(faces: Any, unit: Unit | None) -> tuple[Unit, list]:
    """The faces in metres, in the order given, and the unit they were read in."""
    single = hasattr(faces, "wrapped") or isinstance(faces, TopoDS_Shape)
    items = [faces] if single else list(faces)
    if not items:
        raise InputError("from_shell needs at least one face")
    unit = input_unit(items[0], unit)
    out = []
    for item in items:
        shape = getattr(item, "wrapped", item)
        if not isinstance(shape, TopoDS_Shape) or shape.IsNull():
            raise InputError("from_shell takes faces, a shell or a compound of faces, "
                             f"not {type(item).__name__}")
        ex = TopExp_Explorer(scale_shape(shape, unit_scale(unit)), TopAbs_FACE)
        while ex.More():
            out.append(_occ.as_face(ex.Current()))
            ex.Next()
    if not out:
        raise InputError("from_shell found no face in what it was given: give the faces of the roof")
    return unit, out


def _size(faces: list) -> float:
    """The diagonal of the faces' bounding box, m."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    for f in faces:
        BRepBndLib.Add_s(f, box)
    lo, hi = _occ.box_corners(box)
    return float(np.linalg.norm(hi - lo))


def _sew(faces: list, tol: float) -> tuple[list, list]:
    """The faces sewn together (shared edges merged, orientations made consistent), in the given order,
    and the face given for each (its trim as drawn, on the same surface)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing

    sewing = BRepBuilderAPI_Sewing(tol)
    sewing.SetNonManifoldMode(True)  # sew an edge of three faces as one, for _check_sheet to refuse it
    for f in faces:
        sewing.Add(f)
    with _occ.quiet():
        sewing.Perform()
    sewn, ex = [], TopExp_Explorer(sewing.SewedShape(), TopAbs_FACE)
    while ex.More():
        sewn.append(_occ.as_face(ex.Current()))
        ex.Next()
    order = [sewing.Modified(f) if sewing.IsModified(f) else f for f in faces]
    n = len(faces)
    rank = [next((k for k, g in enumerate(order) if g.IsSame(f)), n + i) for i, f in enumerate(sewn)]
    keep = np.argsort(rank)
    return [sewn[i] for i in keep], [faces[rank[i]] if rank[i] < n else sewn[i] for i in keep]


def _edge_uses(faces: list) -> list[tuple[Any, list[tuple[int, Any]]]]:
    """Every non-degenerate edge with its uses: [(edge, [(face index, orientation in that face), ...])]."""
    buckets: dict[int, list] = {}
    for k, f in enumerate(faces):
        ex = TopExp_Explorer(f, TopAbs_EDGE)
        while ex.More():
            e = _occ.as_edge(ex.Current())
            if not BRep_Tool.Degenerated_s(e):
                bucket = buckets.setdefault(hash(e.Oriented(TopAbs_FORWARD)), [])
                entry = next((b for b in bucket if b[0].IsSame(e)), None)
                if entry is None:
                    bucket.append((e, [(k, e.Orientation())]))
                else:
                    entry[1].append((k, e.Orientation()))
            ex.Next()
    return [entry for bucket in buckets.values() for entry in bucket]


def _check_sheet(faces: list) -> list:
    """InputError unless the sewn faces form one connected, manifold, orientable, open sheet; returns
    its free edges (used by one face once)."""
    uses = _edge_uses(faces)
    parent = list(range(len(faces)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for _, use in uses:
        if len(use) > 2:
            raise InputError(f"an edge is shared by {len(use)} faces (a non-manifold shell): give the "
                             f"faces of one sheet, or {_ADVICE}")
        if len(use) == 2:
            (a, oa), (b, ob) = use
            if oa == ob:
                raise InputError(f"faces {a} and {b} meet with opposite sides up along an edge and no "
                                 f"reorienting fixes it: the faces form no orientable sheet; {_ADVICE}")
            parent[root(a)] = root(b)
    pieces: dict[int, list[int]] = {}
    for k in range(len(faces)):
        pieces.setdefault(root(k), []).append(k)
    if len(pieces) > 1:
        listed = " | ".join(_numbers(p) for p in list(pieces.values())[:6])
        listed += " | ..." if len(pieces) > 6 else ""
        raise InputError(f"the {len(faces)} faces form {len(pieces)} separate pieces ({listed}): give the "
                         "faces of one roof")
    free = [_occ.as_edge(e.Oriented(use[0][1])) for e, use in uses if len(use) == 1]
    if not free:
        raise InputError(f"the {len(faces)} faces form a closed shell (a solid's skin, with no edge to stand "
                         "on): a gridshell is an open sheet; give the faces of the roof only")
    return free


def _numbers(faces: list[int]) -> str:
    """'face 3' or 'faces 0-5, 8, 9' (runs of three or more consecutive numbers as ranges)."""
    runs: list[list[int]] = []
    for k in faces:
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    text = ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 2 else ", ".join(map(str, r)) for r in runs)
    return ("faces " if len(faces) > 1 else "face ") + text


def _chains(edges: list, gap: float) -> list[list]:
    """The free edges chained end to start into closed loops (edge list per loop, each edge oriented)."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    def ends(e):
        c = BRepAdaptor_Curve(e)
        a, b = (np.array(c.Value(t).Coord()) for t in (c.FirstParameter(), c.LastParameter()))
        return (b, a) if e.Orientation() == TopAbs_REVERSED else (a, b)

    todo = [(e, *ends(e)) for e in edges]
    loops = []
    while todo:
        e, start, end = todo.pop(0)
        loop = [e]
        while np.linalg.norm(end - start) > gap:
            dist = [min(np.linalg.norm(s - end), np.linalg.norm(t - end)) for _, s, t in todo]
            if not todo or min(dist) > gap:
                gap_m = np.linalg.norm(end - start)
                raise GeometryError(f"the free boundary of the faces does not close (a gap of {gap_m:.3g} m "
                                    f"or more): sew the faces in the CAD program, or {_ADVICE}")
            nxt, s, t = todo.pop(int(np.argmin(dist)))
            if np.linalg.norm(s - end) > np.linalg.norm(t - end):
                nxt, s, t = nxt.Reversed(), t, s
            loop.append(_occ.as_edge(nxt))
            end = t
        loops.append(loop)
    return loops


def _plan_loop(edges: list, origin: np.ndarray, axes: np.ndarray) -> list[BoundaryCurve]:
    """A loop of 3D edges projected onto the plane (origin, axes[:2]): exact, as each edge is a (rational)
    B-spline and the projection an affine map of its poles."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepLib import BRepLib
    from OCP.Geom import Geom_BSplineCurve, Geom_TrimmedCurve
    from OCP.GeomConvert import GeomConvert

    out = []
    for e in edges:
        if BRep_Tool.Curve_s(e, 0.0, 0.0) is None:  # an edge known by its pcurves only
            BRepLib.BuildCurves3d_s(e)
        adaptor = BRepAdaptor_Curve(e)
        curve = BRep_Tool.Curve_s(e, 0.0, 0.0)
        bs = GeomConvert.CurveToBSplineCurve_s(Geom_TrimmedCurve(curve, adaptor.FirstParameter(),
                                                                 adaptor.LastParameter()))
        if bs.IsPeriodic():
            bs = Geom_BSplineCurve.DownCast(bs.Copy())
            bs.SetNotPeriodic()
        n = bs.NbPoles()
        poles = np.array([bs.Pole(i).Coord() for i in range(1, n + 1)])
        weights = np.array([bs.Weight(i) for i in range(1, n + 1)]) if bs.IsRational() else None
        knots = np.repeat([bs.Knot(i) for i in range(1, bs.NbKnots() + 1)],
                          [bs.Multiplicity(i) for i in range(1, bs.NbKnots() + 1)]).astype(float)
        t0, t1 = bs.FirstParameter(), bs.LastParameter()
        if e.Orientation() == TopAbs_REVERSED:
            t0, t1 = t1, t0
        out.append(BoundaryCurve(knots, int(bs.Degree()), (poles - origin) @ axes[:2].T, weights, t0, t1))
    return out


def _loop_uv(loop: list[BoundaryCurve], n: int = 96) -> np.ndarray:
    """(m, 2) points along a loop, n per curve, the start not repeated."""
    return np.vstack([c.evaluate(np.linspace(0.0, 1.0, n + 1)[:-1])[0] for c in loop])


def _area(uv: np.ndarray) -> float:
    """Signed area of a closed polygon (m, 2), > 0 counter-clockwise."""
    return 0.5 * float(np.sum(uv[:, 0] * np.roll(uv[:, 1], -1) - np.roll(uv[:, 0], -1) * uv[:, 1]))


# ------------------------------------------------------------------------------------------ geometry
def _samples(faces: list, patches: list[Surface], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points of the faces inside and on their trims, about ``spacing`` (m) apart, and the faces' unit
    normals there (the side the sewn faces face): (m, 3) each."""
    import shapely

    xyz, normals = [], []
    for f, patch in zip(faces, patches):
        rings = [patch.boundary.loop_points(k) for k in range(len(patch.boundary.loops))]
        grid = patch.evaluate(*patch.sample_grid(9, 9))
        lengths = [np.linalg.norm(np.diff(grid, axis=a), axis=-1).sum(a).max() for a in (0, 1)]  # m
        uu, vv = patch.sample_grid(*(int(np.clip(np.ceil(x / spacing) + 1, 4, 400)) for x in lengths))
        inside = shapely.contains_xy(shapely.Polygon(rings[0], rings[1:]), uu.ravel(), vv.ravel())
        uv = np.vstack([np.column_stack([uu.ravel()[inside], vv.ravel()[inside]])] + rings)
        n = patch.normal(uv[:, 0], uv[:, 1]) * _side(f)
        ok = np.all(np.isfinite(n), axis=1)  # not at a collapsed edge (a pole of the surface)
        xyz.append(patch.evaluate(uv[ok, 0], uv[ok, 1]))
        normals.append(n[ok])
    return np.vstack(xyz), np.vstack(normals)


def _side(face: Any) -> float:
    """+1 where the face's normal is its surface's Su x Sv, -1 where the face is REVERSED."""
    return -1.0 if face.Orientation() == TopAbs_REVERSED else 1.0


def _crease(faces: list, patches: list[Surface]) -> str:
    """'faces a and b meet at a c-degree crease, ...' for the sharpest crease between two sewn faces, if
    sharper than 5 degrees; else ''."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    sharpest, pair = 5.0, None
    for e, use in _edge_uses(faces):
        if len(use) != 2 or use[0][0] == use[1][0]:
            continue
        c = BRepAdaptor_Curve(e)
        xyz = np.array([c.Value(t).Coord() for t in np.linspace(c.FirstParameter(), c.LastParameter(), 5)])
        na, nb = (_side(faces[k]) * patches[k].normal(*np.moveaxis(patches[k].closest_point(xyz)[0], -1, 0))
                  for k in (use[0][0], use[1][0]))
        angle = float(np.degrees(np.arccos(np.clip(np.min(np.sum(na * nb, axis=1)), -1.0, 1.0))))
        if angle > sharpest:
            sharpest, pair = angle, (use[0][0], use[1][0])
    if pair is None:
        return ""
    return (f"faces {pair[0]} and {pair[1]} meet at a {sharpest:.0f}-degree crease, which no smooth surface "
            "follows; ")


def _mean_plane(xyz: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The best-fit plane of points (m, 3) by PCA: (origin (3,), axes (3, 3) rows e1, e2, n), n on the side
    the normals (m, 3) point to, e1 along the largest spread with its largest component positive."""
    origin = xyz.mean(axis=0)
    vt = np.linalg.svd(xyz - origin, full_matrices=False)[2]
    e1, n = vt[0], vt[2]
    n = -n if normals.sum(axis=0) @ n < 0 else n
    e1 = -e1 if e1[np.argmax(np.abs(e1))] < 0 else e1
    return origin, np.array([e1, np.cross(n, e1), n])


def _check_height_field(cosines: np.ndarray, loops: list[list[BoundaryCurve]], faces: int) -> None:
    """InputError unless the sheet is a height field over the plane: no normal steeper than _STEEPEST to
    its normal (cosines (m,)), an outline (loops in plane coordinates) that does not cross itself (a sheet
    winding over itself). An overlap that passes both (rare: a fold turns the normal over) fails the fit's
    tolerance instead."""
    import shapely

    steepest = float(np.degrees(np.arccos(np.clip(cosines.min(), -1.0, 1.0))))
    if steepest > _STEEPEST:
        raise InputError(f"{_sheet(faces)} is not a height field over its mean plane: its normal "
                         f"turns up to {steepest:.0f} degrees from the plane's (at most {_STEEPEST:.0f}): "
                         f"{_ADVICE}")
    outline = shapely.Polygon(_loop_uv(loops[0]), [_loop_uv(loop) for loop in loops[1:]])
    if not outline.is_valid:
        raise InputError(f"the outline of {_sheet(faces)} crosses itself seen across its mean plane: "
                         f"the sheet folds over and is no height field: {_ADVICE}")


def _fit(plan: np.ndarray, h: np.ndarray, origin: np.ndarray, axes: np.ndarray, tolerance: float, k: int,
         max_spans: int) -> tuple[Surface, tuple[int, int]]:
    """The height field through samples at plane coordinates plan (m, 2) with heights h (m,), knots doubled
    from 4 spans along the longer side until every |residual| <= tolerance or max_spans: (Surface, spans)."""
    lo, hi = plan.min(axis=0), plan.max(axis=0)
    pad = 0.02 * (hi - lo).max()  # the surface runs a little past the outline
    lo, hi = lo - pad, hi + pad
    n = min(4, max_spans)
    while True:
        spans = tuple(max(2, int(round(n * s / (hi - lo).max()))) for s in hi - lo)
        knots = [np.concatenate([[a] * k, np.linspace(a, b, m + 1), [b] * k])
                 for a, b, m in zip(lo, hi, spans)]
        coef, residual = _least_squares(plan, h, knots, k)
        if residual <= tolerance or n >= max_spans:
            break
        n = min(2 * n, max_spans)
    g = [_greville(t, k) for t in knots]
    poles = (origin + g[0][:, None, None] * axes[0] + g[1][None, :, None] * axes[1]
             + coef[..., None] * axes[2])
    return Surface.from_poles(poles, None, knots[0], knots[1], k, k), spans


def _least_squares(plan: np.ndarray, h: np.ndarray, knots: list[np.ndarray],
                   k: int) -> tuple[np.ndarray, float]:
    """Coefficients (nu, nv) of the tensor B-spline of degree k on ``knots`` nearest to the heights h (m,)
    at plan (m, 2), with a weak thin-plate penalty (it alone shapes h where there is no data), and the
    largest |residual|, m."""
    from scipy import sparse
    from scipy.interpolate import BSpline
    from scipy.sparse.linalg import spsolve

    m = len(h)
    bu, bv = (BSpline.design_matrix(plan[:, a], knots[a], k).tocsr() for a in (0, 1))
    nu, nv = bu.shape[1], bv.shape[1]
    if not (np.all(np.diff(bu.indptr) == k + 1) and np.all(np.diff(bv.indptr) == k + 1)):  # pragma: no cover
        raise GeometryError("scipy's B-spline design matrix has an unexpected layout")
    data = (bu.data.reshape(m, k + 1, 1) * bv.data.reshape(m, 1, k + 1)).ravel()
    cols = (bu.indices.reshape(m, k + 1, 1) * nv + bv.indices.reshape(m, 1, k + 1)).ravel()
    a = sparse.csr_matrix((data, (np.repeat(np.arange(m), (k + 1) ** 2), cols)), shape=(m, nu * nv))
    (d1u, d2u), (d1v, d2v) = (_derivatives(_greville(t, k)) for t in knots)
    eye_u, eye_v = sparse.identity(nu), sparse.identity(nv)
    p = sparse.vstack([sparse.kron(d2u, eye_v), sparse.kron(eye_u, d2v),
                       np.sqrt(2.0) * sparse.kron(d1u, d1v)])  # h_uu, h_vv, h_uv: the thin-plate energy
    normal, penalty = (a.T @ a).tocsc(), (p.T @ p).tocsc()
    weight = _SMOOTH * normal.diagonal().sum() / penalty.diagonal().sum()
    coef = spsolve(normal + weight * penalty, a.T @ h)
    return coef.reshape(nu, nv), float(np.abs(a @ coef - h).max())


def _greville(knots: np.ndarray, k: int) -> np.ndarray:
    """The Greville abscissae (n,) of a flat knot vector of degree k: u = sum g_i B_i(u)."""
    return np.array([knots[i + 1:i + k + 1].mean() for i in range(len(knots) - k - 1)])


def _derivatives(g: np.ndarray):
    """First and second divided differences at the Greville abscissae g (n,), sparse (n - 1, n) and
    (n - 2, n): zero on the coefficients of a linear function (c = g), so the penalty leaves planes be."""
    from scipy import sparse

    def step(x: np.ndarray):
        n = len(x)
        return sparse.diags(1.0 / np.diff(x)) @ sparse.diags([-1.0, 1.0], [0, 1], shape=(n - 1, n))

    d1 = step(g)
    return d1, step(0.5 * (g[1:] + g[:-1])) @ d1
