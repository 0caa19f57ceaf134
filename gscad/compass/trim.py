"""Trimming a compass net by a cutting surface (the paper's domainSrf → gsSrf, Figs. 18-20).

Nodes where the cutting surface's signed distance is <= 0 are removed. Every bar segment that runs
from a kept node to a removed one is cut at its exact crossing: the root of the signed distance along
the segment drawn straight in the domain's (u, v), found by a vectorised Illinois (regula falsi)
iteration to |signed distance| <= 1e-12 m, so each cut point lies on the domain (it is S(u, v)) and on
the cutting surface. The cut points are the supports, ordered along the outline.

Trimming by a ``gscad.surfaces.domain.Cut`` (``cut(domain, cutting, keep=...)``) keeps a node only where
``Cut.inside(u, v)`` is True, so nodes in the pieces the Cut dropped (e.g. the corner "ears" an
extension lifts above the ground) go even when they are on the kept side. A bar segment from a kept
node to a removed one ends at a support where the segment first crosses the cutting surface (the
signed distance is sampled at 16 steps along the segment and the first sign change is refined), i.e.
where it leaves the kept piece through the support outline. A segment to a node of a dropped piece
that never goes below the cutting surface (it passes where two pieces touch) ends *free* at the last
kept node: there is no support outline to end on.

Trimming by a CAD face's own boundary (``gscad.surfaces.FaceBoundary``, or the Cut it makes) cuts the
bars exactly on the face's outer loop (supports); a bar that runs into a hole of the face ends free at
its last node before the hole (a hole is a free edge, not a support).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gscad.compass.grid import Grid, NodeStatus, TrimmedBar, TrimmedGrid
from gscad.errors import ConvergenceError, InputError

__all__ = ["trim_grid", "segment_crossings", "order_supports"]


def _runs1(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True (length >= 1) as (start, stop) half-open."""
    v = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(v.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _signed(cutting, xyz: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Signed distance of domain points (xyz (..., 3), their uv (..., 2)) to the cutting surface; a face
    boundary (its loops in the domain's (u, v)) takes the uv and skips its nearest-point search."""
    if hasattr(cutting, "on_domain"):
        return np.asarray(cutting.signed_distance(xyz, uv=uv), float)
    return np.asarray(cutting.signed_distance(xyz), float)


def segment_crossings(surface, cutting, uv_in: np.ndarray, uv_out: np.ndarray, *, tol: float = 1e-12,
                      max_iter: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the uv segments uv_in → uv_out (signed distance > 0 at uv_in, <= 0 at uv_out) cross the
    cutting surface. uv_in, uv_out: (n, 2). Returns (s (n,) in [0, 1], uv (n, 2), xyz (n, 3))."""
    n = len(uv_in)
    if n == 0:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 3))
    duv = uv_out - uv_in

    def f(s: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        uv = uv_in[idx] + s[:, None] * duv[idx]
        xyz = surface.evaluate(uv[:, 0], uv[:, 1])
        return _signed(cutting, xyz, uv), xyz

    all_idx = np.arange(n)
    lo, hi = np.zeros(n), np.ones(n)
    flo, _ = f(lo, all_idx)
    fhi, _ = f(hi, all_idx)
    if np.any(flo <= 0) or np.any(fhi > 0):
        raise InputError("segment_crossings needs segments from the kept side (> 0) to the cut side (<= 0)")
    best_s, best_f = hi.copy(), fhi.copy()
    side = np.zeros(n, np.int8)
    active = np.flatnonzero(np.abs(fhi) > tol)
    for _ in range(max_iter):
        if active.size == 0:
            break
        a = active
        den = fhi[a] - flo[a]
        s = hi[a] - fhi[a] * (hi[a] - lo[a]) / den
        bad = ~np.isfinite(s) | (s <= lo[a]) | (s >= hi[a])
        s[bad] = 0.5 * (lo[a][bad] + hi[a][bad])
        fs, _ = f(s, a)
        better = np.abs(fs) < np.abs(best_f[a])
        best_s[a[better]], best_f[a[better]] = s[better], fs[better]
        pos = fs > 0
        # Illinois: halve the retained end's value when the same side is kept twice
        ap, an = a[pos], a[~pos]
        fhi[ap[side[ap] == 1]] *= 0.5
        lo[ap], flo[ap], side[ap] = s[pos], fs[pos], 1
        flo[an[side[an] == -1]] *= 0.5
        hi[an], fhi[an], side[an] = s[~pos], fs[~pos], -1
        done = (np.abs(fs) <= tol) | (hi[a] - lo[a] <= 4e-16)
        active = a[~done]
    if active.size:  # pragma: no cover - regula falsi with Illinois always brackets the root
        raise ConvergenceError(f"{active.size} bar/cut crossings did not converge")
    uv = uv_in + best_s[:, None] * duv
    return best_s, uv, surface.evaluate(uv[:, 0], uv[:, 1])


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - (helper @ n) * n
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def order_supports(points: np.ndarray, cutting: Any = None, outline: Any = None) -> np.ndarray:
    """Order of support points along the outline: (s,) int permutation.

    With ``outline`` (a Cut with ``outline_points``/``outline_part``, or an ordered (n, 3) polyline):
    by position along it (nearest segment). Otherwise by angle about their centroid in the cutting
    plane (counter-clockwise about its normal), or in plan (xy) for other cutting surfaces.
    """
    p = np.asarray(points, float).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros(0, int)
    if outline is not None:
        pts = np.asarray(getattr(outline, "outline_points", outline), float).reshape(-1, 3)
        part = np.asarray(getattr(outline, "outline_part", np.zeros(len(pts), int)))
        if len(pts) >= 2:
            key = np.empty(len(p))
            best = np.full(len(p), np.inf)
            offset = 0.0
            for k in np.unique(part):
                q = pts[part == k]
                if len(q) < 2:
                    continue
                a, b = q[:-1], q[1:]
                ab = b - a
                cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(ab, axis=1))])
                t = np.clip(np.einsum("sij,ij->si", p[:, None] - a[None], ab) /
                            np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
                foot = a[None] + t[..., None] * ab[None]
                dist = np.linalg.norm(p[:, None] - foot, axis=-1)
                m = np.argmin(dist, axis=1)
                dm = dist[np.arange(len(p)), m]
                arc = offset + cum[m] + t[np.arange(len(p)), m] * np.linalg.norm(ab[m], axis=1)
                upd = dm < best
                key[upd], best[upd] = arc[upd], dm[upd]
                offset += cum[-1] + 1.0
            return np.argsort(key, kind="stable")
    normal = np.asarray(getattr(cutting, "normal", (0.0, 0.0, 1.0)), float)
    e1, e2 = _plane_basis(normal)
    c = p.mean(axis=0)
    ang = np.arctan2((p - c) @ e2, (p - c) @ e1)
    return np.argsort(ang, kind="stable")


_SCAN = 16  # steps along a segment at which the signed distance is sampled to find its first crossing


def _first_crossings(surface, cutting, uv_in: np.ndarray, uv_out: np.ndarray,
                     tol: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """First crossings of the uv segments uv_in → uv_out (n, 2) with the cutting surface, from uv_in
    (a kept node, signed distance > 0): {segment number: (uv (2,), xyz (3,))}, only for the segments
    whose signed distance becomes <= 0 at one of ``_SCAN`` equal steps (the end included)."""
    t = np.arange(1, _SCAN + 1) / _SCAN  # (s,)
    q = uv_in[:, None] + t[None, :, None] * (uv_out - uv_in)[:, None]  # (n, s, 2)
    sd = _signed(cutting, surface.evaluate(q[..., 0], q[..., 1]), q)
    below = sd <= 0
    hit = np.flatnonzero(below.any(axis=1))
    if hit.size == 0:
        return {}
    k = np.argmax(below[hit], axis=1)  # first step at or below the cutting surface
    lo = np.where(k > 0, t[np.maximum(k - 1, 0)], 0.0)
    a = uv_in[hit] + lo[:, None] * (uv_out[hit] - uv_in[hit])
    _, cuv, cxyz = segment_crossings(surface, cutting, a, q[hit, k], tol=tol)
    return {int(n): (cuv[m], cxyz[m]) for m, n in enumerate(hit)}


def trim_grid(grid: Grid, cutting: Any, *, islands: bool = False, tol: float = 1e-12) -> TrimmedGrid:
    """Trim ``grid`` by ``cutting``: an object with ``signed_distance(xyz (..., 3)) -> (...,)`` (> 0 kept),
    e.g. ``gscad.surfaces.Plane(z=0.0)``, or a ``gscad.surfaces.domain.Cut``: then a node is kept only
    where ``Cut.inside(u, v)`` (nodes in the pieces the Cut dropped go), a bar ends at a support where
    its segment first crosses the cutting surface and free at its last kept node when the segment
    runs into a dropped piece without crossing it; the supports are ordered along the Cut's outline.
    ``TrimmedGrid.cutting`` is the cutting surface (``Cut.cutting``) either way.

    Returns a TrimmedGrid: kept nodes, TrimmedBars (exact cut points at support ends, ``start_extra``/
    ``end_extra`` partial lengths), supports in order along the outline. With ``islands=False`` only
    the largest connected piece of kept nodes stays (pieces of the extended domain that poke above the
    cutting surface elsewhere, e.g. at its corners, are trimmed too).
    """
    outline = None
    if hasattr(cutting, "domain") and hasattr(cutting, "cutting") and hasattr(cutting, "outline_points"):
        outline, cutting = cutting, cutting.cutting
    if not hasattr(cutting, "signed_distance"):
        raise InputError(f"the cutting surface must have signed_distance(xyz) (e.g. gscad.surfaces.Plane), "
                         f"not {type(cutting).__name__}")
    if grid.surface is None:
        raise InputError("trimming needs the grid's domain surface (grid.surface is None)")
    if hasattr(cutting, "on_domain"):  # a face boundary: its loops on the grid's domain
        cutting = cutting.on_domain(grid.surface)
    valid = grid.valid
    sd = np.full(grid.shape, np.nan)
    if valid.any():
        sd[valid] = _signed(cutting, grid.nodes[valid], grid.uv[valid])
    kept = valid & (sd > 0)
    if outline is not None and hasattr(outline, "inside") and kept.any():
        # only the Cut's kept piece(s): Cut.inside excludes the dropped pieces on the kept side
        ins = np.zeros(grid.shape, bool)
        ins[kept] = np.asarray(outline.inside(grid.uv[kept][:, 0], grid.uv[kept][:, 1]), bool)
        kept &= ins
    if not islands and kept.any():
        from scipy import ndimage

        labels, n = ndimage.label(kept)  # 4-connected: pieces joined by bars
        if n > 1:
            sizes = np.bincount(labels.ravel())[1:]
            kept = labels == (1 + int(np.argmax(sizes)))
    status = grid.status.copy()
    status[valid & ~kept] = NodeStatus.TRIMMED
    nodes = grid.nodes.copy()
    nodes[~kept] = np.nan

    # every kept run of every bar of the untrimmed net, with the segments to cut at its ends
    pending = []  # (family, index, node idx (k, 2), start_seg, end_seg), seg = (inside (i,j), outside (i,j))
    for bar in grid.bars():
        k = kept[bar.nodes[:, 0], bar.nodes[:, 1]]
        for a, b in _runs1(k):
            s_seg = (bar.nodes[a], bar.nodes[a - 1]) if a > 0 else None
            e_seg = (bar.nodes[b - 1], bar.nodes[b]) if b < len(bar.nodes) else None
            if b - a == 1 and s_seg is None and e_seg is None:
                continue
            pending.append((bar.family, bar.index, bar.nodes[a:b], s_seg, e_seg))
    segs = [s for p in pending for s in (p[3], p[4]) if s is not None]
    cut_at: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # segment number -> (uv, xyz) of its cut point
    if segs:
        ins = np.array([s[0] for s in segs])
        outs = np.array([s[1] for s in segs])
        uv_in, uv_out = grid.uv[ins[:, 0], ins[:, 1]], grid.uv[outs[:, 0], outs[:, 1]]
        if outline is None:
            cuv, cxyz = segment_crossings(grid.surface, cutting, uv_in, uv_out, tol=tol)[1:]
            cut_at = {n: (cuv[n], cxyz[n]) for n in range(len(segs))}
        else:
            cut_at = _first_crossings(grid.surface, cutting, uv_in, uv_out, tol)
        if hasattr(cutting, "is_support") and cut_at:  # a face boundary: bars stop free at its holes
            keys = sorted(cut_at)
            held = np.asarray(cutting.is_support(np.array([cut_at[n][1] for n in keys])), bool)
            cut_at = {n: cut_at[n] for n, h in zip(keys, held) if h}

    bars: list[TrimmedBar] = []
    sup_pts, sup_uv, sup_bar, sup_end = [], [], [], []
    c = 0
    for fam, index, idx, s_seg, e_seg in pending:
        pts = [grid.nodes[idx[:, 0], idx[:, 1]]]
        uvs = [grid.uv[idx[:, 0], idx[:, 1]]]
        start_kind = end_kind = "free"
        start_extra = end_extra = 0.0
        bid = len(bars)
        s_cut = e_cut = None
        if s_seg is not None:
            s_cut = cut_at.get(c)
            c += 1
        if e_seg is not None:
            e_cut = cut_at.get(c)
            c += 1
        if len(idx) == 1 and s_cut is None and e_cut is None:
            continue  # a lone kept node whose segments end in dropped pieces without crossing: no bar
        if s_cut is not None:
            pts.insert(0, s_cut[1][None])
            uvs.insert(0, s_cut[0][None])
            start_kind, start_extra = "support", float(np.linalg.norm(s_cut[1] - pts[1][0]))
            sup_pts.append(s_cut[1]), sup_uv.append(s_cut[0]), sup_bar.append(bid), sup_end.append(0)
        if e_cut is not None:
            pts.append(e_cut[1][None])
            uvs.append(e_cut[0][None])
            end_kind, end_extra = "support", float(np.linalg.norm(e_cut[1] - pts[-2][-1]))
            sup_pts.append(e_cut[1]), sup_uv.append(e_cut[0]), sup_bar.append(bid), sup_end.append(1)
        bars.append(TrimmedBar(fam, index, np.asarray(idx, int).reshape(-1, 2), np.concatenate(pts),
                               np.concatenate(uvs), start_kind, end_kind, start_extra, end_extra))
    sp = np.array(sup_pts, float).reshape(-1, 3)
    order = order_supports(sp, cutting, outline)
    return TrimmedGrid(grid=grid, cutting=cutting, nodes=nodes,
                       status=status, bars=bars, supports=sp[order],
                       support_uv=np.array(sup_uv, float).reshape(-1, 2)[order],
                       support_bar=np.array(sup_bar, int)[order], support_end=np.array(sup_end, int)[order])

