"""Parts of a StructuralModel that its supports do not hold (body of StructuralModel.free_parts).

Two kinds, found on the member-node graph B (a vertex per node and per member, an edge where a member
passes through or ends at a node; members meet at nodes as ball joints):

- a connected part whose supports leave it a rigid-body motion that moves its nodes: no support (it
  hangs free), one pin (it swings), pins on one line (it turns about it);
- a part attached to the rest at a single node p, an articulation vertex of B (no member passes through
  p from the part into the rest, so p is a ball joint): held by that pin and its own supports, it is
  tested as above with p as a pin.

The rigid-body test: the motions (a, w) of the part, node x moving by a + w × (x - c), left free by the
restrained DOFs of its supports (null space of their rows), and whether one of them moves a node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FreePart", "free_parts"]


@dataclass
class FreePart:
    """A connected part of the model that its supports do not hold (found by StructuralModel.free_parts).

    Attributes:
        nodes: (k,) int — its nodes.
        members: (j,) int — its members.
        centroid: (3,) float, m — the mean of its nodes.
        supports: (s,) int — indices (into model.supports) of the supports on it (empty: none).
        names: the names of its members.
        pin: the node it hangs from (a ball joint with the rest of the model), -1 if it is a separate part.
        pin_point: (3,) float, m — that node's position (None without pin).
    """

    nodes: np.ndarray
    members: np.ndarray
    centroid: np.ndarray
    supports: np.ndarray
    names: list[str]
    pin: int = -1
    pin_point: np.ndarray | None = None

    def describe(self) -> str:
        """"3 member(s) (bar_i012_003, ...) near (x, y, z) m hang free: ..." (one sentence, no advice)."""
        shown = ", ".join(self.names[:4]) + (", ..." if len(self.names) > 4 else "")
        where = ", ".join(f"{c:.2f}" for c in self.centroid)
        if self.pin >= 0:
            at = ", ".join(f"{c:.2f}" for c in self.pin_point)
            why = (f"hang from the rest of the model at a single pinned node {self.pin} ({at}) m"
                   + (f" and {len(self.supports)} support(s)" if len(self.supports) else "")
                   + ": they can swing about it")
        elif not len(self.supports):
            why = "hang free: they are not connected to a support"
        else:
            why = (f"can move as a rigid body: their {len(self.supports)} support(s) leave them a mechanism "
                   "(a single pin, or pins on one line)")
        return f"{len(self.members)} member(s) ({shown}) near ({where}) m {why}"


def _moves(x: np.ndarray, held: list[tuple[np.ndarray, np.ndarray]]) -> bool:
    """True if a rigid motion of the points x (k, 3) that the restraints ``held`` — (point (3,), code (6,)
    bool x y z xx yy zz) — leave free moves one of them."""
    from scipy.linalg import null_space

    centre = x.mean(axis=0)
    size = max(float(np.linalg.norm(x - centre, axis=1).max()), 1e-12)
    eye = np.eye(3)
    rows = []
    for p, code in held:  # positions scaled by the part's size: the rows are dimensionless
        r = (p - centre) / size
        rows += [np.r_[eye[d], np.cross(r, eye[d])] for d in range(3) if code[d]]
        rows += [np.r_[np.zeros(3), eye[d]] for d in range(3) if code[3 + d]]
    free = null_space(np.array(rows)) if rows else np.eye(6)
    if not free.shape[1]:
        return False
    r = (x - centre) / size
    cross = np.zeros((len(x), 3, 3))  # w × r = -[r]× w
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = r[:, 2], -r[:, 1], r[:, 0]
    cross[:, 1, 0], cross[:, 2, 0], cross[:, 2, 1] = -r[:, 2], r[:, 1], -r[:, 0]
    motion = np.concatenate([np.broadcast_to(eye, cross.shape), cross], axis=2).reshape(-1, 6) @ free
    return bool(np.linalg.norm(motion, 2) > 1e-8)  # e.g. a straight bar turning about its own axis: 0


def _articulation_points(indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(v,) bool — cut vertices of an undirected graph in CSR form (Tarjan's lowpoints, iterative DFS)."""
    nv = len(indptr) - 1
    disc = -np.ones(nv, dtype=np.int64)
    low = np.zeros(nv, dtype=np.int64)
    parent = -np.ones(nv, dtype=np.int64)
    cut = np.zeros(nv, dtype=bool)
    t = 0
    for root in range(nv):
        if disc[root] >= 0:
            continue
        disc[root] = low[root] = t
        t += 1
        children = 0
        stack = [[root, indptr[root]]]
        while stack:
            top = stack[-1]
            v, i = top
            if i < indptr[v + 1]:
                top[1] += 1
                w = indices[i]
                if disc[w] < 0:
                    parent[w] = v
                    disc[w] = low[w] = t
                    t += 1
                    children += v == root
                    stack.append([w, indptr[w]])
                elif w != parent[v]:
                    low[v] = min(low[v], disc[w])
            else:
                stack.pop()
                if stack:
                    u = stack[-1][0]
                    low[u] = min(low[u], low[v])
                    if u != root and low[v] >= disc[u]:
                        cut[u] = True
        cut[root] = children > 1
    return cut


def free_parts(model, include_bracing: bool = False) -> list[FreePart]:
    """Body of StructuralModel.free_parts (see there and the module docstring)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not len(model.supports):
        return []
    n, nm = model.n_nodes, len(model.members)
    act_m = [k for k in range(nm) if include_bracing or model.kinds[k] != "brace"]
    pairs = np.unique(np.array([(int(v), k) for k in act_m for v in model.members[k]], dtype=np.int64), axis=0)
    used = np.zeros(n, dtype=bool)
    used[pairs[:, 0]] = True
    rows = np.r_[pairs[:, 0], n + pairs[:, 1]]
    cols = np.r_[n + pairs[:, 1], pairs[:, 0]]
    B = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + nm, n + nm)).tocsr()
    restr = model.restraints()
    sup_of = {int(nd): s for s, nd in enumerate(model.supports)}

    def part(vertices: np.ndarray, pin: int = -1) -> FreePart | None:
        nodes = vertices[(vertices < n)]
        nodes = nodes[used[nodes]]
        sups = np.array([sup_of[int(v)] for v in nodes if int(v) in sup_of], dtype=np.int64)
        held = [(model.nodes[model.supports[s]], restr[model.supports[s]]) for s in sups]
        pts = model.nodes[nodes]
        if pin >= 0:
            held.append((model.nodes[pin], np.array([True, True, True, False, False, False])))
            pts = np.vstack([pts, model.nodes[pin]])
        if not _moves(pts, held):
            return None
        members = vertices[vertices >= n] - n
        return FreePart(nodes=nodes, members=members, centroid=model.nodes[nodes].mean(axis=0), supports=sups,
                        names=[model.member_name(int(k)) for k in members], pin=pin,
                        pin_point=None if pin < 0 else model.nodes[pin].copy())

    _, lab = connected_components(B, directed=False)
    out, covered = [], np.zeros(n + nm, dtype=bool)
    alive = np.r_[used, np.isin(np.arange(nm), act_m)]
    for c in np.unique(lab[alive]):
        p = part(np.flatnonzero((lab == c) & alive))
        if p is not None:
            out.append(p)
            covered[lab == c] = True
    # parts hanging from a single ball joint: the node cut vertices of B
    cut = _articulation_points(B.indptr, B.indices)
    for p in np.flatnonzero(cut[:n] & ~covered[:n]):
        keep = np.ones(n + nm, dtype=bool)
        keep[p] = False
        Bp = B[keep][:, keep]
        _, labp = connected_components(Bp, directed=False)
        verts = np.flatnonzero(keep)
        for c in np.unique(labp[alive[keep]]):
            vs = verts[(labp == c) & alive[keep]]
            if covered[vs].any():
                continue
            fp = part(vs, pin=int(p))
            if fp is not None:
                out.append(fp)
                covered[vs] = True
    return out
