"""Energy, forces and tangent stiffness of a network of elastic rods (3 DOF per node).

Energy (Bergou et al. 2008, discrete elastic rods, isotropic and straight at rest):

    E = sum_edges EA/2 (l - l0)² / l0  +  sum_vertices EI |kb|² / W  -  F·x
    kb = 2 e0 × e1 / (|e0| |e1| + e0·e1)         (|kb| = 2 tan(phi/2), phi the turning angle)

with W = l0_prev + l0_next at an interior vertex of a member. A clamped member end adds a vertex
whose incoming edge is the imposed tangent t0 and W = l0 of the first element (the half segment it
represents). A bending spring k at a clamp (the same about both section axes: the model is isotropic)
acts in series with that half segment: the clamp weight is k_eff/2, 1/k_eff = W/(2EI) + 1/k (rigid,
k = inf: EI/W). A translational spring at a support adds k/2 (x - target)² per axis. The bending
moment at a vertex is M = 2 EI |kb| / W. The forces are the exact gradient
(written with +, ×, ÷ and sqrt only, so that the complex-step derivative of the gradient gives the
exact Hessian, Martins et al. 2003). For an isotropic bar straight at rest whose twist nothing holds at
two places (ball-joint crossings, pinned or free ends, at most one clamp) the torque is zero at
equilibrium (see gscad.analysis.relax), so this 3-DOF model is exact there; the 4-DOF rods with twist
are in :mod:`gscad.analysis._twist`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from gscad.errors import InputError
from gscad.analysis.model import StructuralModel

__all__ = ["RodSystem"]

GRAVITY = 9.80665


def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def axial_grad(xp, xq, l0, EA):
    """(m,3) gradients on p and q, axial force N (tension +)."""
    d = xq - xp
    ln = np.sqrt(_dot(d, d))
    N = EA * (ln - l0) / l0
    f = (N / ln)[:, None] * d
    return -f, f, N


def axial_energy(xp, xq, l0, EA):
    d = xq - xp
    ln = np.sqrt(_dot(d, d))
    return 0.5 * EA * (ln - l0) ** 2 / l0


def bend_terms(e0, e1, w):
    """dE/de0, dE/de1 of E = w |kb|² with kb = 2 e0×e1/(|e0||e1| + e0·e1); also kb."""
    n0 = np.sqrt(_dot(e0, e0))
    n1 = np.sqrt(_dot(e1, e1))
    c = _cross(e0, e1)
    D = n0 * n1 + _dot(e0, e1)
    cc = _dot(c, c)
    a = (8.0 * w / D**2)[:, None]
    b = (cc / D)[:, None]
    dE0 = a * (_cross(e1, c) - b * ((n1 / n0)[:, None] * e0 + e1))
    dE1 = a * (_cross(c, e0) - b * ((n0 / n1)[:, None] * e1 + e0))
    kb = 2.0 * c / D[:, None]
    return dE0, dE1, kb


def bend_energy(e0, e1, w):
    n0 = np.sqrt(_dot(e0, e0))
    n1 = np.sqrt(_dot(e1, e1))
    c = _cross(e0, e1)
    D = n0 * n1 + _dot(e0, e1)
    return 4.0 * w * _dot(c, c) / D**2


@dataclass
class RodSystem:
    """Vectorised stencils of a StructuralModel for dynamic relaxation and Newton.

    Built once per model; ``active`` selects the members taking part (bracing is left out of the
    erection). Indices refer to the model's nodes.
    """

    n: int
    ep: np.ndarray  # (e,) element start node
    eq: np.ndarray  # (e,) element end node
    elem: np.ndarray  # (e,) model element index
    l0: np.ndarray
    EA: np.ndarray
    th: np.ndarray  # (t,) triplets h i j
    ti: np.ndarray
    tj: np.ndarray
    tw: np.ndarray  # EI / W
    tEI: np.ndarray
    tW: np.ndarray
    cn0: np.ndarray  # (c,) clamp: support node
    cn1: np.ndarray  # (c,) its neighbour
    ct: np.ndarray  # (c,3) imposed tangent, away from the support
    cw: np.ndarray  # (c,) weight of the clamp term (EI / W when rigid, less with a bending spring)
    cEI: np.ndarray
    cW: np.ndarray
    fixed: np.ndarray  # (n,3) bool
    scatter: sp.csr_matrix  # (n, 2e + 3t + 2c)
    elem_vertex: np.ndarray  # (E_model, 2) moment slot of each model element end (-1 none)
    kn: np.ndarray | None = None  # (p,) node of each translational spring
    kd: np.ndarray | None = None  # (p,) its axis 0..2
    kk: np.ndarray | None = None  # (p,) its stiffness, N/m
    ka: np.ndarray | None = None  # (p,) its anchor coordinate (the support target), m

    @classmethod
    def build(cls, model: StructuralModel, include_bracing: bool = False) -> "RodSystem":
        A, inertia, _, _, em = model.element_sections()
        E = model.material.E
        if any(abs(model.member_section(k).I_n - model.member_section(k).I_g) > 1e-12 * model.member_section(k).I
               for k in range(len(model.members))):
            warnings.warn("the 3-DOF rod model is isotropic: rectangular laths bend with their smaller second "
                          "moment in both directions (no bending-torsion coupling): use relax(torsion=None or True) "
                          "for the 4-DOF rods", stacklevel=3)
        n = model.n_nodes
        active_m = [k for k in range(len(model.members)) if include_bracing or model.kinds[k] != "brace"]
        if not active_m:
            raise InputError("the model has no bar to relax (only bracing): add bars")
        starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
        ep, eq, elem, th, ti, tj, tW, tEI = [], [], [], [], [], [], [], []
        E_model = model.n_elements
        vert_of_elem = -np.ones((E_model, 2), dtype=np.int64)
        for k in active_m:
            mb = model.members[k]
            s0 = starts[k]
            ids = np.arange(s0, s0 + len(mb) - 1)
            ep.append(mb[:-1]); eq.append(mb[1:]); elem.append(ids)
            EI = E * model.member_section(k).I
            l0 = model.rest_lengths[ids]
            closed = model.closed(k)
            ne = len(ids)
            if closed:
                inner = range(ne)  # vertex at node mb[j], between element j-1 and j (cyclic)
                for j in inner:
                    a, b = (j - 1) % ne, j
                    th.append(mb[a]); ti.append(mb[j]); tj.append(mb[b + 1])
                    tW.append(l0[a] + l0[b]); tEI.append(EI)
            else:
                for j in range(1, ne):
                    th.append(mb[j - 1]); ti.append(mb[j]); tj.append(mb[j + 1])
                    tW.append(l0[j - 1] + l0[j]); tEI.append(EI)
        nt_base = len(th)
        # vertex slot index per model element end
        t_counter = 0
        for k in active_m:
            mb = model.members[k]
            s0 = starts[k]
            ne = len(mb) - 1
            if model.closed(k):
                for j in range(ne):
                    vert_of_elem[s0 + j, 0] = t_counter + j
                    vert_of_elem[s0 + j, 1] = t_counter + (j + 1) % ne
                t_counter += ne
            else:
                for j in range(1, ne):
                    vert_of_elem[s0 + j - 1, 1] = t_counter + j - 1
                    vert_of_elem[s0 + j, 0] = t_counter + j - 1
                t_counter += ne - 1
        assert t_counter == nt_base
        # clamped ends
        cn0, cn1, ct, cW, cEI, cs = [], [], [], [], [], []
        restr = model.rigid_restraints()
        for s, (node, kind) in enumerate(zip(model.supports, model.support_kinds)):
            if not restr[node, 3:].all():
                continue
            t = model.support_tangents[s]
            for k in active_m:
                mb = model.members[k]
                if model.closed(k):
                    continue
                for end in (0, -1):
                    if mb[end] != node:
                        continue
                    j = starts[k] if end == 0 else starts[k] + len(mb) - 2
                    nb = mb[1] if end == 0 else mb[-2]
                    if not np.all(np.isfinite(t)):
                        d = model.nodes[nb] - model.nodes[node]
                        t = d / np.linalg.norm(d)
                    cn0.append(node); cn1.append(nb); ct.append(t / np.linalg.norm(t))
                    cW.append(model.rest_lengths[j]); cEI.append(E * model.member_section(k).I)
                    cs.append((s, j))
                    vert_of_elem[j, 0 if end == 0 else 1] = nt_base + len(cn0) - 1
        ep = np.concatenate(ep); eq = np.concatenate(eq); elem = np.concatenate(elem)
        th, ti, tj = (np.asarray(a, dtype=np.int64) for a in (th, ti, tj))
        tW = np.asarray(tW, dtype=float); tEI = np.asarray(tEI, dtype=float)
        cn0 = np.asarray(cn0, dtype=np.int64); cn1 = np.asarray(cn1, dtype=np.int64)
        ct = np.asarray(ct, dtype=float).reshape(-1, 3)
        cW = np.asarray(cW, dtype=float); cEI = np.asarray(cEI, dtype=float)
        fixed = np.zeros((n, 3), dtype=bool)
        fixed[:] = restr[:, :3]
        rows = np.concatenate([ep, eq, th, ti, tj, cn0, cn1])
        scatter = sp.csr_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))), shape=(n, len(rows)))
        cw = cEI / cW if len(cW) else cW
        rot = model.support_rotations
        ksp = model.support_springs
        sc = np.array([s for s, _ in cs], dtype=np.int64)
        turned = [s for s in sc if rot[s, 0] != 0]
        if turned:
            raise InputError(f"support {turned[0]} has an imposed rotation about its tangent: the 3-DOF rods have "
                             "no twist; relax with torsion=True (or None)")
        uneven = [s for s in sc if ksp[s, 4] != ksp[s, 5]]
        if uneven:
            raise InputError(f"support {uneven[0]} has bending springs of unequal stiffness (k_n != k_g): the 3-DOF "
                             "rods are isotropic; relax with torsion=True (or None)")
        if len(sc) and np.any(rot[sc, 1:] != 0):  # a tilted clamp: the clamp frame of the twisting rods
            from gscad.analysis._twist import clamp_frames

            ct = clamp_frames(model, sc, np.array([j for _, j in cs]), ct, ep, eq, elem)[:, 0]
        if len(sc) and np.any(ksp[sc, 4] > 0):  # bending springs in series with the half segment
            k = ksp[sc, 4]
            with np.errstate(divide="ignore"):
                cw = np.where(k > 0, 0.5 / (0.5 / cw + 1.0 / np.where(k > 0, k, 1.0)), cw)
        kn, kd = np.nonzero(ksp[:, :3] > 0)
        spring = {}
        if len(kn):
            spring = dict(kn=model.supports[kn], kd=kd, kk=ksp[kn, kd], ka=model.support_targets[kn, kd])
        return cls(n=n, ep=ep, eq=eq, elem=elem, l0=model.rest_lengths[elem], EA=E * A[elem],
                   th=th, ti=ti, tj=tj, tw=tEI / tW, tEI=tEI, tW=tW, cn0=cn0, cn1=cn1, ct=ct,
                   cw=cw, cEI=cEI, cW=cW, fixed=fixed, scatter=scatter,
                   elem_vertex=vert_of_elem, **spring)

    # ------------------------------------------------------------------ evaluation
    def gradient(self, x: np.ndarray):
        """dE/dx (n,3) (without external loads), axial forces (e,), curvature binormals (t+c, 3)."""
        gp, gq, N = axial_grad(x[self.ep], x[self.eq], self.l0, self.EA)
        dE0, dE1, kb = bend_terms(x[self.ti] - x[self.th], x[self.tj] - x[self.ti], self.tw)
        parts = [gp, gq, -dE0, dE0 - dE1, dE1]
        kbs = [kb]
        if len(self.cn0):
            c1, kc = self._clamp(x[self.cn1] - x[self.cn0])
            parts += [-c1, c1]
            kbs.append(kc)
        g = self.scatter @ np.concatenate(parts)
        if self.kn is not None:
            g[self.kn, self.kd] += self.kk * (x[self.kn, self.kd] - self.ka)
        return g, N, np.concatenate(kbs)

    def _clamp(self, e1):
        """dE/de1 (c, 3) of the clamp terms at the first edges e1 (c, 3) (complex-safe), and their curvature
        binormals kb (c, 3)."""
        _, c1, kc = bend_terms(np.broadcast_to(self.ct, e1.shape).astype(e1.dtype), e1, self.cw)
        return c1, kc

    def spring_reactions(self, x: np.ndarray) -> np.ndarray:
        """(n, 3) forces of the translational springs on the structure, -k (x - target), N."""
        out = np.zeros((self.n, 3))
        if self.kn is not None:
            out[self.kn, self.kd] = -self.kk * (x[self.kn, self.kd] - self.ka)
        return out

    def energy(self, x: np.ndarray) -> float:
        e = axial_energy(x[self.ep], x[self.eq], self.l0, self.EA).sum()
        e += bend_energy(x[self.ti] - x[self.th], x[self.tj] - x[self.ti], self.tw).sum()
        if len(self.cn0):
            e += bend_energy(self.ct, x[self.cn1] - x[self.cn0], self.cw).sum()
        if self.kn is not None:
            e += 0.5 * (self.kk * (x[self.kn, self.kd] - self.ka) ** 2).sum()
        return float(e)

    def vertex_moments(self, kb: np.ndarray) -> np.ndarray:
        """Bending moment magnitude (t+c,) at every vertex, N·m: M = 2 EI |kb| / W."""
        EI = np.concatenate([self.tEI, self.cEI])
        W = np.concatenate([self.tW, self.cW])
        M = 2.0 * EI * np.sqrt(np.sum(kb * kb, axis=1)) / W
        if len(self.cw):  # a clamp on a bending spring: M = 2 w |kb| with its weight w < EI / W
            soft = self.cw < self.cEI / self.cW
            kc = kb[len(self.tEI):]
            M[len(self.tEI):][soft] = 2.0 * self.cw[soft] * np.sqrt(np.sum(kc[soft] ** 2, axis=1))
        return M

    def masses(self, x: np.ndarray, N: np.ndarray, safety: float = 2.0) -> np.ndarray:
        """Fictitious nodal masses (n,) for a unit time step (Barnes, with the bending term 4EI/l³)."""
        d = x[self.eq] - x[self.ep]
        ln = np.sqrt(_dot(d, d))
        EI_e = np.zeros(len(ln))
        # bending stiffness of the member an element belongs to (same EI along a member)
        if len(self.tEI):
            EI_e[:] = np.max(self.tEI)
        k = self.EA / self.l0 + np.abs(N) / ln + 4.0 * EI_e / ln**3
        m = np.bincount(self.ep, k, self.n) + np.bincount(self.eq, k, self.n)
        if self.kn is not None:
            m += np.bincount(self.kn, self.kk, self.n)
        m = safety * 0.5 * m
        m[m == 0] = 1.0
        return m

    def hessian(self, x: np.ndarray) -> sp.csr_matrix:
        """Tangent stiffness d²E/dx² (3n, 3n), exact by complex-step differentiation of the gradient.

        Each stencil's block is symmetrised ((H + Hᵀ)/2: round-off) and the blocks are summed into a CSR
        pattern computed at the first call (the stencils do not change): one bincount instead of a COO ->
        CSR conversion and K + Kᵀ at every Newton step. On the 10,087-node demo grid: 0.17 s a call instead
        of 0.27 s, 0.63 s for the first (machine loaded by a test run)."""
        h = 1e-30
        dofs, vals = [], []

        def stencil(nodes_idx, grad_fn):
            # nodes_idx: (m, k) node indices; grad_fn(X complex (m,k,3)) -> (m,k,3)
            m, k = nodes_idx.shape
            X = x[nodes_idx].astype(complex)
            H = np.empty((m, 3 * k, 3 * k))
            for c in range(3 * k):
                Xc = X.copy()
                Xc[:, c // 3, c % 3] += 1j * h
                H[:, :, c] = grad_fn(Xc).reshape(m, 3 * k).imag / h
            dofs.append((3 * nodes_idx[:, :, None] + np.arange(3)).reshape(m, 3 * k))
            vals.append((0.5 * (H + H.transpose(0, 2, 1))).ravel())  # each block holds (r, c) and (c, r)

        def g_axial(X):
            gp, gq, _ = axial_grad(X[:, 0], X[:, 1], self.l0, self.EA)
            return np.stack([gp, gq], axis=1)

        def g_bend(X):
            dE0, dE1, _ = bend_terms(X[:, 1] - X[:, 0], X[:, 2] - X[:, 1], self.tw)
            return np.stack([-dE0, dE0 - dE1, dE1], axis=1)

        stencil(np.stack([self.ep, self.eq], axis=1), g_axial)
        if len(self.th):
            stencil(np.stack([self.th, self.ti, self.tj], axis=1), g_bend)
        if len(self.cn0):
            def g_clamp(X):
                c1, _ = self._clamp(X[:, 1] - X[:, 0])
                return np.stack([-c1, c1], axis=1)
            stencil(np.stack([self.cn0, self.cn1], axis=1), g_clamp)
        if self.kn is not None:
            dofs.append((3 * self.kn + self.kd)[:, None])
            vals.append(np.asarray(self.kk, dtype=float))
        size = 3 * self.n
        if getattr(self, "_pattern", None) is None:
            r = np.concatenate([np.repeat(d, d.shape[1], axis=1).ravel() for d in dofs])
            c = np.concatenate([np.tile(d, (1, d.shape[1])).ravel() for d in dofs])
            uniq, where = np.unique(r * size + c, return_inverse=True)
            indptr = np.r_[0, np.cumsum(np.bincount(uniq // size, minlength=size))]
            self._pattern = (where, uniq % size, indptr)
        where, indices, indptr = self._pattern
        data = np.bincount(where, weights=np.concatenate(vals), minlength=len(indices))
        return sp.csr_matrix((data, indices, indptr), shape=(size, size))
