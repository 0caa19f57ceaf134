"""Linear 3D frame analysis and linear buckling of the gridshell (12-DOF Euler–Bernoulli beams).

Each element has 6 DOF per end (x, y, z, rx, ry, rz; global axes). Pinned crossings: the members
meeting at a crossing share the translations but each keeps its own rotations (no moment passes from
one family to the other), exactly like the dynamic-relaxation model. ``crossings="rigid"`` joins them
(a welded node, as in PyNite or any frame program). Bracing members are pinned at their ends (bending
released at both ends, torsion at one, as GSA's ``RLS FFFRRR FFFFRR``). With a model eccentricity
e > 0 the two layers get their own node (± e/2 along the crossing normal) joined by a stiff connector
element released in torsion about its axis: the swivel coupler.

Buckling: (K_E + K_G(N0)) φ = −λ (K_G(N) + K_L) φ, with N0 a fixed prestress (the erection forces),
N the axial forces of the linear solution under the load and K_L the load stiffness of follower
loads (pressure). K_G is the standard (McGuire et al. 2000, also PyNite's) beam geometric stiffness.
Without K_L the loads keep their direction ("dead" loads).

Element local axes = the section frame (:mod:`gscad.analysis.section_frame`): x along the element from
its start node to its end node, z the section's n axis (the erected material directors when given, else
the net's normal projected perpendicular to the element), y = z × x, so that Iy (bending in the x-z
plane, about y) is the section's I_n and Iz its I_g, as on GSA's local axes. Connectors of eccentric
crossings take any z perpendicular to them (their section is round in effect: a stiff link).

Section forces (``FrameResult.section_forces``, (e, 2, 6)): at the start node (index 0) and the end node
(index 1) of every model element the stress resultants (N, V2, V3, T, M2, M3), N and N·m, in the section
frame: N along x (tension +), V2 along y, V3 along z, T about x, M2 about y, M3 about z — the action of
the part of the member beyond the section (towards the end node) on the part before it (the face whose
outward normal is +x). The end forces on the element (``element_end_forces``) are these resultants at
the end node and their negatives at the start node. With nodal loads only, N, V2, V3 and T are the same at
both ends of an element and dM2/ds = +V3, dM3/ds = -V2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gscad.analysis._beam import local_geometric, local_stiffness
from gscad.analysis.loads import line_pressure  # noqa: F401  (re-exported: follower loads for buckling)
from gscad.analysis.model import StructuralModel
from gscad.analysis.section_frame import section_axes
from gscad.errors import ConvergenceError, InputError

__all__ = ["Frame", "FrameResult", "BucklingResult", "build_frame", "linear", "buckling", "line_pressure"]

_RELEASE_BRACE_START = np.array([0, 0, 0, 0, 1, 1] + [0] * 6, dtype=bool)  # keep torsion at the start
_RELEASE_BRACE = np.array([0, 0, 0, 0, 1, 1, 0, 0, 0, 1, 1, 1], dtype=bool)
_RELEASE_SWIVEL = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0], dtype=bool)


def _rotate_to_global(k: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(E, 12, 12) element matrices T^T k T with T = diag(R, R, R, R), R (E, 3, 3) rows-as-local-axes.

    Done block by block (3 x 3 rotations of the 4 x 4 blocks): 4x fewer flops than with the full T.
    """
    e = len(R)
    left = np.matmul(R.transpose(0, 2, 1)[:, None], k.reshape(e, 4, 3, 12))  # R^T k_a. per row block
    return np.matmul(left.reshape(e, 12, 4, 3), R[:, None]).reshape(e, 12, 12)  # (.) R per column block


@dataclass
class Frame:
    """Assembled frame data (build with build_frame).

    Attributes:
        x: (N, 3) frame node positions, m (the model's nodes first, then the layer nodes of
            eccentric crossings).
        node_of: (N,) model node each frame node stands for.
        elements: (E, 2) frame node pairs. ``model_element``: (E,) model element (-1 for connectors).
        A, Iy, Iz, J: (E,) section constants (Iy for bending in the local x-z plane).
        E, G: moduli, Pa. ref: (E, 3) the local z axis of every element (the section's n axis of the
            model elements, section_frame.section_axes; projected perpendicular to the frame element).
        releases: (E, 12) bool released end DOFs. dofs: (E, 12) global DOF numbers (-1 = released).
        ndof: number of DOFs. fixed: (ndof,) bool restrained DOFs.
        member_of: (e,) int — the model member of each model element.
        springs: (ndof,) float — support spring stiffness added on the diagonal (the translational
            springs of the supports, global axes, N/m), or None.
    """

    x: np.ndarray
    node_of: np.ndarray
    elements: np.ndarray
    model_element: np.ndarray
    A: np.ndarray
    Iy: np.ndarray
    Iz: np.ndarray
    J: np.ndarray
    E: float
    G: float
    ref: np.ndarray
    releases: np.ndarray
    dofs: np.ndarray
    ndof: int
    fixed: np.ndarray
    n_model: int
    n_model_elements: int
    member_of: np.ndarray | None = None
    springs: np.ndarray | None = None

    @property
    def free(self) -> np.ndarray:
        return ~self.fixed

    def translation_dofs(self, node: np.ndarray) -> np.ndarray:
        """(k, 3) DOF numbers of the translations of frame nodes ``node``."""
        return 3 * np.asarray(node)[:, None] + np.arange(3)

    def _geometry(self):
        cache = self.__dict__.get("_geometry_cache")
        if cache is not None:  # the frame's geometry never changes: compute L, R once
            return cache
        d = self.x[self.elements[:, 1]] - self.x[self.elements[:, 0]]
        L = np.linalg.norm(d, axis=1)
        ex = d / L[:, None]
        ey = np.cross(self.ref, ex)
        ny = np.linalg.norm(ey, axis=1)
        bad = ny < 1e-6
        if np.any(bad):  # reference parallel to the element: use global X (or Y)
            alt = np.where(np.abs(ex[bad, 0:1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
            ey[bad] = np.cross(alt, ex[bad])
            ny[bad] = np.linalg.norm(ey[bad], axis=1)
        ey /= ny[:, None]
        ez = np.cross(ex, ey)
        R = np.stack([ex, ey, ez], axis=1)  # rows = local axes
        self.__dict__["_geometry_cache"] = (L, R)
        return L, R

    def _condensed_stiffness(self) -> np.ndarray:
        """(E, 12, 12) local elastic stiffness after condensation of the releases (cached)."""
        k = self.__dict__.get("_local_cache")
        if k is None:
            k, _ = self._condense(self.local_stiffness(self._geometry()[0]))  # also caches the maps
            self.__dict__["_local_cache"] = k
        return k

    def local_stiffness(self, L: np.ndarray) -> np.ndarray:
        """(E, 12, 12) local elastic stiffness (before releases)."""
        return local_stiffness(L, self.E, self.G, self.A, self.Iy, self.Iz, self.J)

    def local_geometric(self, L: np.ndarray, N: np.ndarray) -> np.ndarray:
        """(E, 12, 12) local geometric stiffness for axial forces N (tension +), McGuire/PyNite form."""
        return local_geometric(L, N, self.A, self.Iy, self.Iz)

    def _condense(self, k: np.ndarray, kg: np.ndarray | None = None):
        """Static condensation of the released DOFs (per release pattern); kg uses the same map.

        The maps depend only on the elastic ``k`` of the frame: pass ``k=None`` to reuse the ones of the
        frame's elastic stiffness (cached) for a geometric stiffness ``kg``.
        """
        maps = self.__dict__.get("_condense_maps") if k is None else None
        if maps is None:
            if k is None:
                k = self.local_stiffness(self._geometry()[0])
            patterns, inv = np.unique(self.releases, axis=0, return_inverse=True)
            inv = np.asarray(inv).reshape(-1)
            maps = []
            for p_idx, pat in enumerate(patterns):
                if not pat.any():
                    continue
                sel = np.flatnonzero(inv == p_idx)
                r = np.flatnonzero(pat)
                a = np.flatnonzero(~pat)
                kk = k[sel]
                X = -np.linalg.solve(kk[:, r][:, :, r], kk[:, r][:, :, a])  # (m, nr, na): released = X @ kept
                T = np.zeros((len(sel), 12, len(a)))
                T[:, a, np.arange(len(a))] = 1.0
                T[:, r, :] = X
                maps.append((sel, a, T))
            self.__dict__["_condense_maps"] = maps
        out_k = None if k is None else k.copy()
        out_g = None if kg is None else kg.copy()
        for sel, a, T in maps:
            ix = np.ix_(np.arange(len(sel)), a, a)
            for src, out in ((k, out_k), (kg, out_g)):
                if src is None:
                    continue
                full = np.zeros((len(sel), 12, 12))
                full[ix] = np.einsum("mia,mij,mjb->mab", T, src[sel], T)
                out[sel] = full
        return out_k, out_g

    def _element_dofs(self, free_only: bool) -> tuple[np.ndarray, int]:
        """(E, 12) DOF numbers of the element ends (-1 = released) and the matrix size: the global
        numbering, or with ``free_only`` the numbering of the free DOFs (-1 also for fixed ones)."""
        if not free_only:
            return self.dofs, self.ndof
        index = -np.ones(self.ndof, dtype=np.int64)
        index[self.free] = np.arange(int(self.free.sum()))
        return np.where(self.dofs >= 0, index[np.maximum(self.dofs, 0)], -1), int(self.free.sum())

    def _assemble(self, ke_local: np.ndarray, R: np.ndarray, free_only: bool = False) -> sp.spmatrix:
        """Global matrix (ndof, ndof) CSR, or with ``free_only`` the (nf, nf) CSC block of the free DOFs."""
        kg = _rotate_to_global(ke_local, R)
        d, n = self._element_dofs(free_only)
        keep = d >= 0
        rows = np.broadcast_to(d[:, :, None], kg.shape)
        cols = np.broadcast_to(d[:, None, :], kg.shape)
        mask = keep[:, :, None] & keep[:, None, :]
        coo = sp.coo_matrix((kg[mask], (rows[mask], cols[mask])), shape=(n, n))
        return coo.tocsc() if free_only else coo.tocsr()

    def stiffness(self) -> sp.csr_matrix:
        L, R = self._geometry()
        K = self._assemble(self._condensed_stiffness(), R)
        return K if self.springs is None else (K + sp.diags(self.springs)).tocsr()

    def geometric_stiffness(self, N: np.ndarray, free_only: bool = False) -> sp.spmatrix:
        """Geometric stiffness of axial forces N (E,), N tension +: (ndof, ndof) CSR, or the free block CSC.

        K_G is linear in N (the condensation maps come from the elastic stiffness), so the global entries
        of every element's K_G per unit force are assembled once per frame (:meth:`_unit_geometric`) and
        each call only scales and sums them: one bincount instead of the 12 x 12 condensation, rotation
        and COO assembly of every element (a buckling check calls this once per combination).
        """
        N = np.asarray(N, dtype=float)
        if N.shape != (len(self.elements),):
            raise InputError(f"N must give one axial force per frame element ({len(self.elements)})")
        values, slot, element, indices, indptr, n = self._unit_geometric(free_only)
        data = np.bincount(slot, weights=values * N[element], minlength=len(indices))
        K = sp.csc_matrix((data, indices, indptr), shape=(n, n))
        return K if free_only else K.tocsr()

    def _unit_geometric(self, free_only: bool):
        """The global K_G entries per unit axial force (cached per frame and ``free_only``): (values (m,),
        their slot in the CSC data (m,), their element (m,), CSC indices, indptr, size)."""
        key = "_unit_geometric_free" if free_only else "_unit_geometric_all"
        cache = self.__dict__.get(key)
        if cache is not None:
            return cache
        L, R = self._geometry()
        if "_condense_maps" not in self.__dict__:
            self._condensed_stiffness()
        _, g = self._condense(None, self.local_geometric(L, np.ones(len(L))))
        g = _rotate_to_global(g, R)
        d, n = self._element_dofs(free_only)
        keep = d >= 0
        mask = keep[:, :, None] & keep[:, None, :]
        rows = np.broadcast_to(d[:, :, None], g.shape)[mask]
        cols = np.broadcast_to(d[:, None, :], g.shape)[mask]
        element = np.broadcast_to(np.arange(len(g))[:, None, None], g.shape)[mask]
        # CSC order: by column, then row; the slot of each entry is its (column, row) pair's rank
        pairs, slot = np.unique(cols.astype(np.int64) * n + rows, return_inverse=True)
        indices = (pairs % n).astype(np.int32)
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(pairs // n, minlength=n), out=indptr[1:])
        cache = (g[mask], np.asarray(slot).reshape(-1), element, indices, indptr.astype(np.int32), n)
        self.__dict__[key] = cache
        return cache

    def element_end_forces(self, u: np.ndarray) -> np.ndarray:
        """(E, 12) local end forces of displacement vector u (ndof,)."""
        L, R = self._geometry()
        k = self._condensed_stiffness()
        ue = np.where(self.dofs >= 0, u[np.maximum(self.dofs, 0)], 0.0)
        ul = np.matmul(R[:, None], ue.reshape(-1, 4, 3, 1)).reshape(-1, 12)  # T u, T = diag(R, R, R, R)
        return np.matmul(k, ul[:, :, None])[:, :, 0]


def build_frame(
    model: StructuralModel,
    nodes: np.ndarray | None = None,
    *,
    crossings: str = "pinned",
    include_bracing: bool = True,
    directors: np.ndarray | None = None,
    connector_stiffness: float = 100.0,
) -> Frame:
    """Frame of a StructuralModel in the geometry ``nodes`` (n, 3) (default: the model's nodes).

    Args:
        crossings: ``"pinned"`` (each member keeps its rotations at a crossing) or ``"rigid"``.
        include_bracing: add the bracing members (pinned at their ends).
        directors: (e, 3) the section's n axis of every model element (``ErectedShape.directors`` of a run
            with torsion); None or zero rows: the net's normal at ``nodes`` (section_frame.section_axes).
            The elements' local z axes.
        connector_stiffness: connector section = bar section × this factor (eccentric crossings). The two
            layers of an eccentric crossing lie on either side along the crossing's normal turned upwards
            (+z).
    """
    if crossings not in ("pinned", "rigid"):
        raise InputError(f"crossings {crossings!r} must be 'pinned' or 'rigid'")
    x = model.nodes if nodes is None else np.asarray(nodes, dtype=float)
    if x.shape != model.nodes.shape or not np.all(np.isfinite(x)):
        raise InputError(f"nodes must be a finite {model.nodes.shape} array")
    if directors is not None and np.shape(directors) != (model.n_elements, 3):
        raise InputError(f"directors must be one n axis per model element, a ({model.n_elements}, 3) array, "
                         f"not {np.shape(directors)}")
    n = model.n_nodes
    A, _, J, _, em = model.element_sections()
    secs = [model.member_section(k) for k in range(len(model.members))]
    Iy_m = np.array([s.I_n for s in secs])
    Iz_m = np.array([s.I_g for s in secs])
    up = np.array([0.0, 0.0, 1.0])
    active = np.array([include_bracing or model.kinds[k] != "brace" for k in em])
    touch = [set() for _ in range(n)]
    for k, mb in enumerate(model.members):
        if include_bracing or model.kinds[k] != "brace":
            for node in mb:
                touch[node].add(k)
    bars_at = [sorted(k for k in t if model.kinds[k] == "bar") for t in touch]
    xs = [x]
    node_of = list(range(n))
    # eccentric crossings: family-1 bars (and braces) move to a second node +e/2 along the normal
    layer_node = {}
    conn = []
    e = model.eccentricity
    if e > 0:
        for c in model.crossings:
            fams = {int(model.families[k]) for k in bars_at[c]}
            if len(fams) < 2:
                continue
            t = []
            for fam in sorted(fams)[:2]:
                k = next(kk for kk in bars_at[c] if model.families[kk] == fam)
                mb = model.members[k]
                j = int(np.flatnonzero(mb == c)[0])
                a, b = mb[max(j - 1, 0)], mb[min(j + 1, len(mb) - 1)]
                d = x[b] - x[a]
                t.append(d / np.linalg.norm(d))
            nrm = np.cross(t[0], t[1])
            nn = np.linalg.norm(nrm)
            nrm = up if nn < 1e-9 else nrm / nn
            if nrm @ up < 0:
                nrm = -nrm
            new = n + len(layer_node)
            layer_node[int(c)] = new
            xs.append((x[c] + 0.5 * e * nrm)[None])
            node_of.append(int(c))
            conn.append((int(c), new, nrm))
        xs[0] = x.copy()
        for c, new, nrm in conn:
            xs[0][c] = x[c] - 0.5 * e * nrm
    X = np.vstack(xs)
    NN = len(X)
    # element end nodes in the frame
    fam_e = model.families[em]
    kind_e = np.array([model.kinds[k] for k in em])
    ends = model.elements.copy()
    if layer_node:
        for side in (0, 1):
            for i, node in enumerate(ends[:, side]):
                if int(node) in layer_node and (fam_e[i] == 1 or kind_e[i] == "brace"):
                    ends[i, side] = layer_node[int(node)]
    # rotation groups: key = node * M1 (+ member + 1 at a pinned crossing, where each bar keeps its own)
    M1 = len(model.members) + 1
    node_of_arr = np.array(node_of)
    nbars = np.array([len(bars_at[node_of[i]]) if i < n else 1 for i in range(NN)])
    firstbar = np.array([bars_at[i][0] if (i < n and bars_at[i]) else -1 for i in range(NN)])
    pin = np.zeros(NN, dtype=bool)
    if crossings == "pinned":
        pin[:n] = nbars[:n] >= 2
        for c in layer_node:
            pin[c] = False
    is_brace_m = np.array([kd == "brace" for kd in model.kinds])
    sel = np.flatnonzero(active)
    elements = ends[sel]
    ksel = em[sel]
    is_brace = is_brace_m[ksel]
    starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
    loc = sel - starts[ksel]
    last_loc = np.array([len(mb) - 2 for mb in model.members])[ksel]
    first, last = is_brace & (loc == 0), is_brace & (loc == last_loc)
    rel = np.zeros((len(sel), 12), dtype=bool)
    rel[first, 4:6] = True
    rel[last, 10:12] = True
    rel[first & last, 9] = True  # a one-element brace keeps its torsion at the start only

    def keys(nodes):
        member = np.where(is_brace, firstbar[nodes], ksel)
        return nodes.astype(np.int64) * M1 + np.where(pin[nodes], member + 1, 0)

    key_p, key_q = keys(elements[:, 0]), keys(elements[:, 1])
    A_f, J_f = A[sel], J[sel]
    Iy_f, Iz_f = Iy_m[ksel], Iz_m[ksel]
    ref = section_axes(model, x, directors)[sel, 2]
    model_element = sel.copy()
    if conn:
        big = connector_stiffness
        s0 = model.section
        ce = np.array([(c, new) for c, new, _ in conn], dtype=np.int64)
        cref = []
        for c, new, _ in conn:
            t = X[new] - X[c]
            cref.append([1.0, 0, 0] if abs(t[0]) < 0.9 * np.linalg.norm(t) else [0, 1.0, 0])
        m = len(ce)
        elements = np.vstack([elements, ce])
        key_p = np.concatenate([key_p, ce[:, 0] * M1])
        key_q = np.concatenate([key_q, ce[:, 1] * M1])
        rel = np.vstack([rel, np.tile(_RELEASE_SWIVEL, (m, 1))])
        A_f = np.concatenate([A_f, np.full(m, s0.A * big)])
        J_f = np.concatenate([J_f, np.full(m, s0.J * big)])
        Iy_f = np.concatenate([Iy_f, np.full(m, s0.I_n * big)])
        Iz_f = np.concatenate([Iz_f, np.full(m, s0.I_g * big)])
        ref = np.vstack([ref, np.array(cref)])
        model_element = np.concatenate([model_element, np.full(m, -1)])
    uniq, inv = np.unique(np.concatenate([key_p, key_q]), return_inverse=True)
    g = 3 * NN + 3 * np.asarray(inv).reshape(2, -1)
    p, q = elements[:, 0], elements[:, 1]
    dofs = np.stack([3 * p, 3 * p + 1, 3 * p + 2, g[0], g[0] + 1, g[0] + 2,
                     3 * q, 3 * q + 1, 3 * q + 2, g[1], g[1] + 1, g[1] + 2], axis=1)
    dofs[rel] = -1
    ndof = 3 * NN + 3 * len(uniq)
    fixed = np.zeros(ndof, dtype=bool)
    restr = model.rigid_restraints()  # a translation on a spring is free, with the spring's stiffness
    springs = None
    if np.any(model.support_springs[:, :3] > 0):
        springs = np.zeros(ndof)
        si, sd = np.nonzero(model.support_springs[:, :3] > 0)
        springs[3 * model.supports[si] + sd] = model.support_springs[si, sd]
    group_node = uniq // M1
    for node in model.supports:
        for fn in [int(node)] + ([layer_node[int(node)]] if int(node) in layer_node else []):
            fixed[3 * fn:3 * fn + 3] = restr[node, :3]
            for g0 in np.flatnonzero(group_node == fn):
                fixed[3 * NN + 3 * g0:3 * NN + 3 * g0 + 3] = restr[node, 3:]
    used = np.zeros(ndof, dtype=bool)
    used[dofs[dofs >= 0]] = True
    fixed |= ~used  # DOFs no element touches
    return Frame(x=X, node_of=node_of_arr, elements=elements, model_element=model_element, A=A_f, Iy=Iy_f,
                 Iz=Iz_f, J=J_f, E=model.material.E, G=model.material.G, ref=ref, releases=rel, dofs=dofs,
                 ndof=ndof, fixed=fixed, n_model=n, n_model_elements=model.n_elements,
                 member_of=model.element_member.copy(), springs=springs)


@dataclass
class FrameResult:
    """Linear static solution.

    Attributes:
        displacement: (n, 3) float, m — at the model nodes (eccentric crossings: the family-0 layer).
        axial_force: (e,) float, N, tension + (model elements; 0 for members left out).
        moment: (e, 2) float, N·m — bending moment magnitude at both element ends (hypot(M2, M3)).
        section_forces: (e, 2, 6) float — (N, V2, V3, T, M2, M3), N and N·m, at the start (0) and end (1)
            node of every model element, in its section frame (module docstring; 0 for members left out).
        end_forces: (E, 12) float — local end forces on every frame element (connectors included).
        reactions: (n, 3) float, N.
        u: (ndof,) the full displacement vector.
    """

    displacement: np.ndarray
    axial_force: np.ndarray
    moment: np.ndarray
    end_forces: np.ndarray
    reactions: np.ndarray
    u: np.ndarray
    section_forces: np.ndarray

    @property
    def max_displacement(self) -> float:
        return float(np.linalg.norm(self.displacement, axis=1).max())

    def to_dict(self) -> dict:
        return {k: v.tolist() for k, v in self.__dict__.items()} | {"type": "FrameResult"}


def _factor(K: sp.csr_matrix, what: str, frame: "Frame | None" = None):
    """Sparse LU of a symmetric stiffness (symmetric ordering: several times faster than COLAMD); a
    singular one raises InputError saying where the mechanism is (with ``frame``, the free-DOF frame)."""
    try:
        lu = spla.splu(K.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:
        raise InputError(mechanism_message(frame, K, what)) from None
    return lu


def mechanism_message(frame: "Frame | None", Kff: sp.spmatrix, what: str = "model") -> str:
    """"the model is a mechanism ...: it moves most at node 12 (x, y, z) m (members ...)": the (up to 3)
    nodes where the null vector of the free-DOF stiffness ``Kff`` (the eigenvector of its smallest
    eigenvalue) moves most (its translations; its rotations if it does not translate), with the members
    attached."""
    head = f"the {what} is a mechanism (singular stiffness)"
    advice = ": add supports, fix the free rotations of straight bars or brace the grid"
    if frame is None or Kff.shape[0] < 2:
        return head + advice
    from gscad.analysis.stability import tangent_stability

    mode = np.zeros(frame.ndof)
    mode[frame.free] = np.abs(tangent_stability(Kff, np.ones(Kff.shape[0])).mode)
    # the frame node of every DOF: translations 3 i..3 i + 2, rotation groups through the element ends
    node = np.repeat(np.arange(len(frame.x)), 3)
    node = np.r_[node, np.zeros(frame.ndof - len(node), dtype=np.int64)]
    for end in (0, 1):
        d = frame.dofs[:, 6 * end + 3:6 * end + 6]
        ok = d >= 0
        node[d[ok]] = np.repeat(frame.elements[:, end], 3).reshape(-1, 3)[ok]
    # translations first (a swinging part); the rotations when nothing translates (a bar spinning on its axis)
    nt = 3 * len(frame.x)
    part = slice(0, nt) if mode[:nt].max() > 1e-6 * mode.max() else slice(nt, None)
    motion = np.zeros(frame.n_model)
    np.maximum.at(motion, frame.node_of[node[part]], mode[part])
    worst = np.flatnonzero(motion >= 0.5 * motion.max())
    worst = worst[np.argsort(-motion[worst])][:3]
    at = []
    for i in worst:
        el = np.flatnonzero((frame.node_of[frame.elements] == i).any(axis=1) & (frame.model_element >= 0))
        members = (sorted({int(m) for m in frame.member_of[frame.model_element[el]]})
                   if len(el) and frame.member_of is not None else [])
        at.append(f"node {int(i)} ({', '.join(f'{c:.2f}' for c in frame.x[i])}) m"
                  + (f" (members {', '.join(map(str, members[:4]))})" if members else ""))
    return f"{head}: it moves most at {'; '.join(at)}{advice}"


def _load_vector(frame: Frame, loads: np.ndarray) -> np.ndarray:
    loads = np.asarray(loads, dtype=float)
    if loads.shape != (frame.n_model, 3) or not np.all(np.isfinite(loads)):
        raise InputError(f"loads must be a finite ({frame.n_model}, 3) array of nodal forces, N")
    f = np.zeros(frame.ndof)
    f[:3 * frame.n_model] = loads.ravel()
    return f


def linear(frame: Frame, loads: np.ndarray) -> FrameResult:
    """Linear static analysis under nodal forces ``loads`` (n, 3), N."""
    out = _linear(frame, loads)
    # kept for a buckling analysis of the same loads that follows (its axial forces give K_G)
    frame.__dict__["_last_linear"] = (np.array(loads, dtype=float), out[0].axial_force.copy(),
                                      out[0].end_forces.copy())
    return out[0]


def _linear(frame: Frame, loads: np.ndarray):
    if not frame.fixed[:3 * len(frame.x)].any():
        raise InputError("the model has no support: loads cannot be carried")
    f = _load_vector(frame, loads)
    free = frame.free
    cache = frame.__dict__.get("_stiffness_cache")
    if cache is None:  # the elastic stiffness does not depend on the loads: factor it once per frame
        K = frame.stiffness()
        Kff = K[free][:, free].tocsc()
        cache = (K, Kff, _factor(Kff, "model", frame))
        frame.__dict__["_stiffness_cache"] = cache
    K, Kff, lu = cache
    u = np.zeros(frame.ndof)
    u[free] = lu.solve(f[free])
    res = Kff @ u[free] - f[free]
    scale = max(np.abs(f[free]).max(), 1e-300)
    if not np.all(np.isfinite(u)) or np.abs(res).max() > 1e-6 * scale:
        raise InputError(mechanism_message(frame, Kff, "model"))
    return _result(frame, K, u, f), K, Kff, lu


def _result(frame: Frame, K, u, f) -> FrameResult:
    ef = frame.element_end_forces(u)
    n = frame.n_model
    sel = frame.model_element >= 0
    nel = frame.n_model_elements
    # stress resultants: the end forces on the element at its end node, their negatives at its start node
    sf = np.zeros((nel, 2, 6))
    sf[frame.model_element[sel], 0] = -ef[sel, :6]
    sf[frame.model_element[sel], 1] = ef[sel, 6:]
    r = K @ u - f
    reactions = np.where(frame.fixed[:3 * n].reshape(n, 3), r[:3 * n].reshape(n, 3), 0.0)
    if frame.springs is not None:  # the springs' forces on the structure
        reactions = reactions - (frame.springs * u)[:3 * n].reshape(n, 3)
    return FrameResult(displacement=u[:3 * n].reshape(n, 3).copy(), axial_force=sf[:, 1, 0].copy(),
                       moment=np.hypot(sf[..., 4], sf[..., 5]), end_forces=ef, reactions=reactions, u=u,
                       section_forces=sf)


@dataclass
class BucklingResult:
    """Linear buckling: load factors (k,) ascending (> 0) and modes (k, n, 3) at the model nodes."""

    factors: np.ndarray
    modes: np.ndarray

    @property
    def critical(self) -> float:
        return float(self.factors[0]) if len(self.factors) else float("inf")

    def to_dict(self) -> dict:
        return {"type": "BucklingResult", "factors": self.factors.tolist(), "modes": self.modes.tolist()}


def buckling(
    frame: Frame,
    loads: np.ndarray,
    *,
    prestress: np.ndarray | None = None,
    load_stiffness: sp.spmatrix | None = None,
    k: int = 4,
) -> BucklingResult:
    """Critical load factors of ``loads`` (n, 3) about the state prestressed by ``prestress``.

    Args:
        frame: the frame (build_frame).
        loads: (n, 3) nodal forces, N — the reference load; the factors multiply it.
        prestress: (e,) axial forces of the model elements kept constant (e.g. ErectedShape.axial_force).
        load_stiffness: (3n, 3n) load stiffness of follower loads on the model translations (line_pressure).
        k: number of factors wanted.
    """
    last = frame.__dict__.get("_last_linear")
    cache = frame.__dict__.get("_stiffness_cache")
    if last is not None and cache is not None and np.array_equal(last[0], np.asarray(loads, dtype=float)):
        axial, end_forces = last[1], last[2]  # linear() of the same loads just ran on this frame
        _, Kff, lu = cache
    else:
        lin, _, Kff, lu = _linear(frame, loads)
        axial, end_forces = lin.axial_force, lin.end_forces
    N = np.zeros(len(frame.elements))
    sel = frame.model_element >= 0
    N[sel] = axial[frame.model_element[sel]]
    N[~sel] = end_forces[~sel, 6]
    free = frame.free
    A = Kff
    if prestress is not None:
        p = np.asarray(prestress, dtype=float)
        if p.shape != axial.shape:
            raise InputError(f"prestress must give one axial force per model element ({axial.shape[0]})")
        pre = frame.__dict__.get("_prestress_cache")
        if pre is not None and np.array_equal(pre[0], p):  # same prestress (e.g. every combination of a check)
            A, lu = pre[1], pre[2]
        else:
            N0 = np.zeros(len(frame.elements))
            N0[sel] = p[frame.model_element[sel]]
            A = (Kff + frame.geometric_stiffness(N0, free_only=True)).tocsc()
            lu = _factor(A, "prestressed model", frame)
            frame.__dict__["_prestress_cache"] = (p.copy(), A, lu)
    if load_stiffness is None:
        B = -frame.geometric_stiffness(N, free_only=True)
    else:
        KG = frame.geometric_stiffness(N)
        n3 = 3 * frame.n_model
        KL = sp.coo_matrix(load_stiffness)
        if KL.shape != (n3, n3):
            raise InputError(f"load_stiffness must be ({n3}, {n3})")
        KG = KG + sp.coo_matrix((KL.data, (KL.row, KL.col)), shape=KG.shape).tocsr()
        B = (-KG[free][:, free]).tocsc()
    nf = A.shape[0]
    kk = min(k, nf - 2)
    if kk < 1:
        raise InputError("the model has too few free degrees of freedom for a buckling analysis")
    op = spla.LinearOperator((nf, nf), matvec=lambda v: lu.solve(B @ v), dtype=float)
    # eigenvalues mu of A^-1 B: mu = 1/lambda; the largest positive mu is the critical load factor
    # a random (seeded) start vector: a symmetric one such as ones(n) spans only the modes of its own
    # symmetry class on a symmetric grid, and the critical mode can then be missed or found late
    v0 = np.random.default_rng(0).standard_normal(nf)
    try:
        mu, vec = spla.eigs(op, k=kk, which="LR", tol=1e-10, maxiter=20 * nf, v0=v0,
                            ncv=min(max(2 * kk + 1, 20), nf - 1))  # fewer restarts than ARPACK's 2 k + 1
    except spla.ArpackNoConvergence as exc:
        raise ConvergenceError(f"buckling eigen-solver did not converge ({exc}); ask for fewer factors") from None
    mu = mu.real
    keep = mu > 1e-12 * max(np.abs(mu).max(), 1e-300)
    order = np.argsort(-mu[keep])[:kk]
    lam = 1.0 / mu[keep][order]
    vecs = vec[:, keep][:, order].real
    n = frame.n_model
    modes = np.zeros((len(lam), n, 3))
    full = np.zeros((frame.ndof, len(lam)))
    full[free] = vecs
    for i in range(len(lam)):
        m = full[:3 * n, i].reshape(n, 3)
        s = np.abs(m).max()
        modes[i] = m / s if s > 0 else m
    return BucklingResult(factors=lam, modes=modes)

