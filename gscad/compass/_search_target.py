"""Target of the guide search: area-weighted samples of what must be covered and the inside test of nodes.

The target is a (u, v) box, the target Surface (the domain being its extension), a cutting surface (its
kept side) or a ``gscad.surfaces.domain.Cut`` (its kept piece(s) only: the samples are classified by
``Cut.inside``, and the workers test nodes against the (u, v) outlines of the pieces the Cut dropped,
plain picklable data). Internal to :mod:`gscad.compass.search` and :mod:`gscad.compass._search_trials`.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from gscad.errors import InputError

__all__: list[str] = []  # internal: _range, _target_payload, _inside_fn, _is_cut


# ---------------------------------------------------------------------------------------------- ranges
def _range(name: str, value: Any) -> tuple[float, float]:
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number or a (low, high) pair, got {value!r}") from exc
    if a.size == 1:
        a = np.array([a[0], a[0]])
    if a.size != 2 or not np.all(np.isfinite(a)) or a[0] > a[1]:
        raise InputError(f"{name} must be a finite (low, high) pair with low <= high, got {value!r}")
    return float(a[0]), float(a[1])


# ---------------------------------------------------------------------------------------------- target
def _target_payload(domain, target, n_samples: int) -> dict:
    """Samples of the target on the domain: uv (n, 2), xyz (n, 3), weights (n,) m², and an inside test."""
    from gscad.surfaces.surface import Surface

    if isinstance(target, (tuple, list, np.ndarray)) and np.size(target) == 4:
        tb = np.asarray(target, float)
        box = _range("target u range", tb[:2]) + _range("target v range", tb[2:])
        test: dict = {"type": "uvbox", "bounds": list(box)}
    elif isinstance(target, Surface):
        # the domain must reproduce the target on the target's (u, v) box (as gscad.surfaces.extend does)
        tu, tv = target.sample_grid(9, 9)
        gap = np.max(np.linalg.norm(domain.evaluate(tu, tv) - target.evaluate(tu, tv), axis=-1))
        if gap > 1e-6 * domain.size:
            raise InputError("the target surface is not the domain's restriction to the target's (u, v) "
                             "range: pass a Cut (gscad.surfaces.domain.cut(domain, cutting)) or the "
                             "cutting surface")
        test = {"type": "uvbox", "bounds": list(target.bounds)}
        box = target.bounds
    else:
        cutting = getattr(target, "cutting", target)  # a Cut, or a cutting surface itself
        if not (hasattr(cutting, "signed_distance") and hasattr(cutting, "to_dict")):
            raise InputError(f"target must be a Cut, a cutting surface (Plane, SurfaceCut) or the target "
                             f"Surface, not {type(target).__name__}")
        test = {"type": "cutting", "cutting": cutting.to_dict()}
        box = domain.bounds
        if _is_cut(target):
            if target.domain is not domain and not _same_surface(target.domain, domain):
                raise InputError("the Cut was made on another surface than the search domain: cut the "
                                 "domain you search on (gscad.surfaces.domain.cut(domain, cutting, ...))")
            # the Cut's kept piece(s) only: the pieces it dropped (keep="largest" or (u, v)) are not
            # to be covered; the workers test nodes against their (u, v) outlines
            test = {"type": "cut", "cutting": cutting.to_dict(), "dropped_uv": _dropped_uv(target)}
    inside = _inside_fn(test)
    exact = target.inside if test["type"] == "cut" else None  # the Cut's own classifier for the samples
    u0, u1, v0, v1 = box

    def grid(nu: int, nv: int):
        uu = u0 + (u1 - u0) * (np.arange(nu) + 0.5) / nu
        vv = v0 + (v1 - v0) * (np.arange(nv) + 0.5) / nv
        uu, vv = np.meshgrid(uu, vv, indexing="ij")
        d = domain.derivatives(uu, vv, 1)
        cell = (u1 - u0) * (v1 - v0) / (nu * nv)
        da = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1) * cell
        uv = np.stack([uu, vv], -1).reshape(-1, 2)
        xyz = d[..., 0, 0, :].reshape(-1, 3)
        keep = (np.asarray(exact(uv[:, 0], uv[:, 1]), bool) if exact is not None
                else inside(xyz, uv) >= 0)
        return uv[keep], xyz[keep], da.reshape(-1)[keep], keep.mean()

    # extent along u and v (m) to make the sample cells about square
    def polyline(uu, vv) -> float:
        return float(np.linalg.norm(np.diff(domain.evaluate(uu, vv), axis=0), axis=1).sum())

    lu = polyline(np.linspace(u0, u1, 33), np.full(33, 0.5 * (v0 + v1)))
    lv = polyline(np.full(33, 0.5 * (u0 + u1)), np.linspace(v0, v1, 33))
    frac = grid(48, 48)[3]
    if frac == 0:
        raise InputError("the target does not meet the domain: no part of the domain is on the kept side")
    cells = n_samples / frac
    nu = max(8, int(round(math.sqrt(cells * lu / max(lv, 1e-12)))))
    nv = max(8, int(round(cells / nu)))
    uv, xyz, wts, _ = grid(nu, nv)
    return {"test": test, "uv": uv, "xyz": xyz, "weights": wts, "area": float(wts.sum())}


def _is_cut(target: Any) -> bool:
    """A gscad.surfaces.domain.Cut (or alike): domain, cutting surface, inside(u, v) and dropped pieces."""
    return all(hasattr(target, a) for a in ("domain", "cutting", "inside", "dropped"))


def _same_surface(a, b) -> bool:
    from gscad.compass.propagate import _same_surface as same

    return same(a, b)


def _dropped_uv(cut: Any, per_edge: int = 64) -> list[list]:
    """The (u, v) boundary loops of the pieces a Cut dropped: per piece, a list of loops (outer wire
    first, then holes), each (m, 2) as nested lists (picklable), sampled ``per_edge`` points per edge
    along the edges' pcurves on the piece, in wire order."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve2d
    from OCP.BRepTools import BRepTools_WireExplorer
    from OCP.TopAbs import TopAbs_REVERSED

    from gscad import _occ

    pieces = []
    for face in getattr(cut, "dropped", []) or []:  # build123d Faces
        f = _occ.as_face(face.wrapped)
        wires = [face.outer_wire().wrapped] + [w.wrapped for w in face.inner_wires()]
        loops = []
        for w in wires:
            pts = []
            we = BRepTools_WireExplorer(w, f)
            while we.More():
                e = we.Current()
                c2 = BRepAdaptor_Curve2d(e, f)
                t = np.linspace(c2.FirstParameter(), c2.LastParameter(), per_edge)
                if e.Orientation() == TopAbs_REVERSED:
                    t = t[::-1]
                pts.extend(c2.Value(float(x)).Coord() for x in t[:-1])
                we.Next()
            if len(pts) >= 3:
                loops.append(np.asarray(pts, float).tolist())
        if loops:
            pieces.append(loops)
    return pieces


def _inside_fn(test: dict) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Signed inside measure of points (xyz (n, 3), uv (n, 2)) -> (n,), >= 0 inside the target."""
    if test["type"] == "uvbox":
        u0, u1, v0, v1 = test["bounds"]
        return lambda xyz, uv: np.minimum(np.minimum(uv[:, 0] - u0, u1 - uv[:, 0]) / (u1 - u0),
                                          np.minimum(uv[:, 1] - v0, v1 - uv[:, 1]) / (v1 - v0))
    from gscad.surfaces.cutting import cutting_from_dict

    cutting = cutting_from_dict(test["cutting"])
    if test["type"] == "cut" and test["cutting"]["type"] == "face_boundary":  # on the domain: nodes' uv are its
        return lambda xyz, uv: cutting.signed_distance(xyz, uv=uv)
    if test["type"] != "cut" or not test.get("dropped_uv"):
        return lambda xyz, uv: cutting.signed_distance(xyz)
    import shapely

    dropped = [shapely.Polygon(loops[0], loops[1:]) for loops in test["dropped_uv"]]

    def inside(xyz: np.ndarray, uv: np.ndarray) -> np.ndarray:
        sd = np.array(cutting.signed_distance(xyz), float)
        up = np.flatnonzero(sd >= 0)
        if up.size:
            gone = np.zeros(up.size, bool)
            for poly in dropped:
                gone |= shapely.contains_xy(poly, uv[up, 0], uv[up, 1])
            # in a dropped piece: outside, by as much as the point is above the cutting surface
            sd[up[gone]] = -np.maximum(sd[up[gone]], 1e-300)
        return sd

    return inside
