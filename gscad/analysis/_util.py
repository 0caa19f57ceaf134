"""Helpers of gscad.analysis.model: point merging, node lookup, atomic JSON, pruning."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gscad.errors import InputError

__all__ = ["write_json_atomic", "merge_points", "nearest_nodes", "prune_model", "partial_cells"]


def write_json_atomic(path: str | Path, data: dict) -> Path:
    """Write ``data`` as sorted JSON through gscad._files (atomic, the usual file mode, ExportError on
    failure, no temporary file left)."""
    from gscad._files import write_text

    return write_text(path, json.dumps(data, sort_keys=True, indent=1))


def merge_points(pts: np.ndarray, tol: float) -> np.ndarray:
    """Cluster label (index of a representative point) of every point; points closer than tol merge."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    n = len(pts)
    if len(pairs) == 0:
        return np.arange(n)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    # representative = smallest point index of the cluster, keeps the node order stable
    rep = np.full(labels.max() + 1, n)
    np.minimum.at(rep, labels, np.arange(n))
    return rep[labels]


def nearest_nodes(nodes: np.ndarray, pts: np.ndarray, tol: float, what: str) -> np.ndarray:
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(nodes).query(pts)
    bad = np.flatnonzero(dist > tol)
    if len(bad):
        p = pts[bad[0]]
        raise InputError(f"{what} point {p.round(4).tolist()} is {dist[bad[0]]:.3g} m from the nearest node: "
                         f"give points on the bars (within {tol:g} m)")
    return idx.astype(np.int64)


def prune_model(model, corners: bool = False, free: bool = False):
    """Body of StructuralModel.pruned (see there)."""
    import warnings

    from gscad.analysis.model import StructuralModel

    keep = [mb.copy() for mb in model.members]
    alive = [True] * len(keep)
    if free:
        parts = model.free_parts()
        for part in parts:
            for k in part.members:
                alive[int(k)] = False
        if parts:
            warnings.warn(f"pruned {len(parts)} part(s) the supports do not hold: "
                          + "; ".join(p.describe() for p in parts), stacklevel=3)
    sup = set(int(s) for s in model.supports)
    starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
    span = [(0, len(mb) - 1) for mb in model.members]
    changed = True
    while changed:
        changed = False
        touch = np.zeros(model.n_nodes, dtype=np.int64)
        through = np.zeros(model.n_nodes, dtype=np.int64)  # members that pass through (do not end at) a node
        for k, mb in enumerate(model.members):
            if alive[k]:
                a, b = span[k]
                touch[np.unique(mb[a:b + 1])] += 1
                through[np.unique(mb[a + 1:b] if not model.closed(k) else mb)] += 1
        hold = touch >= 2
        if corners:  # a pin where every member ends (an L corner, not a support) holds nothing
            hold &= through > 0
        for k, mb in enumerate(model.members):
            if not alive[k] or model.closed(k):
                continue
            a, b = span[k]
            anchored = [i for i in range(a, b + 1) if hold[mb[i]] or int(mb[i]) in sup]
            if len(anchored) < 2:
                alive[k] = False
                changed = True
            elif (anchored[0], anchored[-1]) != (a, b):
                span[k] = (anchored[0], anchored[-1])
                changed = True
    members, kinds, fams, rest = [], [], [], []
    for k, mb in enumerate(model.members):
        if alive[k]:
            a, b = span[k]
            members.append(mb[a:b + 1])
            kinds.append(model.kinds[k])
            fams.append(int(model.families[k]))
            rest.append(model.rest_lengths[starts[k] + a:starts[k] + b])
    if not members:
        raise InputError("pruning removed every member: the grid has no member held at two points")
    used = np.zeros(model.n_nodes, dtype=bool)
    for mb in members:
        used[mb] = True
    new = -np.ones(model.n_nodes, dtype=np.int64)
    new[used] = np.arange(int(used.sum()))
    keep_s = [i for i, s in enumerate(model.supports) if used[s]]
    touch = np.zeros(model.n_nodes, dtype=np.int64)
    for mb in members:
        touch[np.unique(mb)] += 1
    panels = model.panels[used[model.panels].all(axis=1)] if len(model.panels) else model.panels
    return StructuralModel(
        nodes=model.nodes[used], members=[new[mb] for mb in members], kinds=kinds, families=np.array(fams),
        section=model.section, material=model.material, supports=new[model.supports[keep_s]],
        support_kinds=[model.support_kinds[i] for i in keep_s], support_targets=model.support_targets[keep_s],
        support_tangents=model.support_tangents[keep_s], support_normals=model.support_normals[keep_s],
        support_rotations=model.support_rotations[keep_s], support_springs=model.support_springs[keep_s],
        rest_lengths=np.concatenate(rest),
        reference=model.reference[used], crossings=new[np.flatnonzero(touch >= 2)],
        eccentricity=model.eccentricity, brace_section=model.brace_section, panels=new[panels],
        names=None if model.names is None else [model.names[k] for k, a in enumerate(alive) if a])


def partial_cells(trimmed, nodes: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Triangles covering the cut cells of a trimmed grid (cells with 1 to 3 kept corners).

    The kept part of such a cell is the polygon of its kept corners and of the cut points (support
    points) on its edges from a kept to a dropped corner, in the cell's cyclic order; it is split
    into a fan of triangles. Each triangle is returned as a degenerate quad ``(a, b, c, c)`` of node
    indices into ``nodes`` (the model's). Vertices that are not model nodes (within ``tol``) are
    skipped. Returns (t, 4) int; empty if the grid has no ``nodes`` (ni, nj, 3) or bar indices.
    """
    from scipy.spatial import cKDTree

    grid = np.asarray(getattr(trimmed, "nodes", np.zeros((0, 0, 3))), dtype=float)
    empty = np.zeros((0, 4), dtype=np.int64)
    if grid.ndim != 3 or not grid.size:
        return empty
    valid = np.isfinite(grid[..., 0])
    cut: dict[frozenset, np.ndarray] = {}
    for bar in getattr(trimmed, "bars", []):
        idx = np.asarray(getattr(bar, "nodes", np.zeros((0, 2))), dtype=np.int64).reshape(-1, 2)
        pts = np.asarray(bar.points, dtype=float).reshape(-1, 3)
        if not len(idx):
            return empty
        step = idx[1] - idx[0] if len(idx) > 1 else np.array([1, 0] if int(bar.family) == 0 else [0, 1])
        if getattr(bar, "start_kind", "free") == "support":
            cut[frozenset((tuple(idx[0]), tuple(idx[0] - step)))] = pts[0]
        if getattr(bar, "end_kind", "free") == "support":
            cut[frozenset((tuple(idx[-1]), tuple(idx[-1] + step)))] = pts[-1]
    ni, nj = valid.shape
    pad = np.zeros((ni + 1, nj + 1), dtype=bool)
    pad[:ni, :nj] = valid
    count = pad[:-1, :-1].astype(int) + pad[1:, :-1] + pad[1:, 1:] + pad[:-1, 1:]
    polys = []
    for i, j in zip(*np.nonzero((count >= 1) & (count <= 3))):
        corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
        poly = []
        for k, c in enumerate(corners):
            d = corners[(k + 1) % 4]
            ok_c, ok_d = pad[c], pad[d]
            if ok_c:
                poly.append(grid[c])
            if ok_c != ok_d:
                p = cut.get(frozenset((c, d)))
                if p is not None:
                    poly.append(p)
        if len(poly) >= 3:
            polys.append(np.array(poly))
    if not polys:
        return empty
    tree = cKDTree(nodes)
    out = []
    for poly in polys:
        dist, idx = tree.query(poly)
        ids = [int(v) for v, dd in zip(idx, dist) if dd <= tol]
        ids = [v for k, v in enumerate(ids) if v != ids[k - 1]] if len(ids) > 1 else ids
        for k in range(1, len(ids) - 1):
            if len({ids[0], ids[k], ids[k + 1]}) == 3:
                out.append((ids[0], ids[k], ids[k + 1], ids[k + 1]))
    return np.array(out, dtype=np.int64).reshape(-1, 4)
