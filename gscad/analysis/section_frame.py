"""The section frame of every element: the axes its section forces are resolved in.

Convention (shared by ``ErectedShape.section_forces`` and the load results' ``section_forces``):

- axis 1 = x: along the element, from its start node to its end node (unit);
- axis 3 = z: the section's n axis (the axis the GSA file's EL orientation angle puts GSA's local z on):
  the material director d1 at equilibrium for the twisting-rod model (``ErectedShape.directors``); for the
  3-DOF rod model and the linear frame, the net's normal projected perpendicular to the element (the recipe
  of :func:`gscad.analysis._twist.initial_directors` on the geometry in question), sign continuous along
  each member;
- axis 2 = y = z × x (right-handed x, y, z: GSA's local y).

The stress resultants (N, V2, V3, T, M2, M3) of an element end are the force and moment that the part of
the member beyond the section (towards the element's end node) exerts on the part before it, in these
axes: N along x (tension +), V2, V3 along y, z; T about x, M2 about y (the bending in the plane of x and n),
M3 about z (the in-plane, "geodesic" bending). M' + x × F = 0 along an element: dM2/ds = V3, dM3/ds = -V2.

The erection's resultants (:func:`rod_resultants`, :func:`twist_resultants`) are those of the discrete
model by the method of sections, exact at its equilibrium: the cut through element k (nodes p -> q) is
crossed by the member's own energy terms that involve DOFs on both sides (the element's axial term and
the bending/twist vertices at p and at q, or the clamp's ghost vertex); the force and the moment that the
part before the cut exerts on the part beyond are minus the gradients of these terms on the beyond side's
DOFs (nodes after p, edges from k on: the twist angle θ_k is a rotation about t_k, the rotation of every
material frame by δω being δx_i = δω × x_i, δθ_e = δω·t_e with the frames refreshed), so the section's
resultants are these gradients. Terms wholly on one side exert no net force or moment on it (translation
and rotation invariance), so at equilibrium F is the sum of the loads beyond the cut (a cantilever's tip
load) and M their moment about the section's node: statics hold to the residual. An element ending at a
clamp takes its moment from the part before the cut instead (the clamp's fixed frame is beyond it, not a
DOF). The moment is taken about q, and about p by M_p = M_q + (x_q - x_p) × F (no load between the nodes:
F is one value per element). These moments are the vertex moments dE/dφ conjugate to the turning angle φ
(2 B |κb| / (W cos²(φ/2)) for an isotropic rod), not B κ = 2 B |κb| / W: they agree to O(φ²). A dead
couple on an element (``relax(moments=...)``) counts as beyond the sections at both its ends (before them
for an element ending at a clamp, whose moments are taken from the part before the cut).
"""

from __future__ import annotations

import numpy as np

from gscad.analysis._rod import RodSystem, axial_grad, bend_terms
from gscad.analysis._twist import TwistState, TwistSystem, frames_back, initial_directors
from gscad.analysis.model import StructuralModel
from gscad.errors import InputError

__all__ = ["section_axes", "resolve", "rod_resultants", "twist_resultants"]


def section_axes(model: StructuralModel, nodes: np.ndarray, directors: np.ndarray | None = None) -> np.ndarray:
    """(e, 3, 3) rows = the unit axes (x, y, z) of every model element at the positions ``nodes`` (n, 3), m.

    directors: (e, 3) the section's n axis of each element (e.g. ``ErectedShape.directors``), projected
    perpendicular to the element; zero rows (or None: all) take the net's normal (``initial_directors``).
    """
    x = np.asarray(nodes, dtype=float).reshape(-1, 3)
    if len(x) != model.n_nodes:
        raise InputError(f"nodes must give one position per model node ({model.n_nodes}), not {len(x)}")
    ep, eq = model.elements[:, 0], model.elements[:, 1]
    t = x[eq] - x[ep]
    ln = np.linalg.norm(t, axis=1)
    if not np.all(ln > 0):
        raise InputError(f"element {int(np.argmin(ln))} has zero length at these positions: move its nodes apart")
    t /= ln[:, None]
    elem = np.arange(model.n_elements)
    if directors is None:
        z = initial_directors(model, x, ep, eq, elem)
    else:
        z = np.asarray(directors, dtype=float).reshape(model.n_elements, 3).copy()
        z -= t * np.sum(z * t, axis=1)[:, None]
        unknown = np.linalg.norm(z, axis=1) <= 1e-9
        if unknown.any():
            z[unknown] = initial_directors(model, x, ep, eq, elem)[unknown]
        z /= np.linalg.norm(z, axis=1)[:, None]
    y = np.cross(z, t)
    return np.stack([t, y, z], axis=1)


def resolve(axes: np.ndarray, F: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(e, 2, 6) section forces (N, V2, V3, T, M2, M3) from the section axes (e, 3, 3), the force (e, 3), N,
    and the moments at the start and end node (e, 2, 3), N·m, all in global axes."""
    out = np.empty((len(F), 2, 6))
    out[:, :, :3] = np.einsum("eij,ej->ei", axes, F)[:, None, :]
    out[:, :, 3:] = np.einsum("eij,ekj->eki", axes, M)
    return out


def rod_resultants(sysm: RodSystem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force (e, 3), N, and moments at the start and end node (e, 2, 3), N·m, in global axes, transmitted
    through every edge of the 3-DOF rods at the positions x (n, 3) (method of sections, module docstring)."""
    ep, eq = sysm.ep, sysm.eq
    _, F, _ = axial_grad(x[ep], x[eq], sysm.l0, sysm.EA)  # d(axial)/dx_q = N t
    F = F.copy()
    Mq = np.zeros_like(F)
    nt = len(sysm.th)
    dE0, dE1, _ = bend_terms(x[sysm.ti] - x[sysm.th], x[sysm.tj] - x[sysm.ti], sysm.tw)
    c1 = sysm._clamp(x[sysm.cn1] - x[sysm.cn0])[0] if len(sysm.cn0) else np.zeros((0, 3))
    slot = sysm.elem_vertex[sysm.elem]
    sv, ev = slot[:, 0], slot[:, 1]
    # the vertex at p (this edge is its second edge: its end node q is beyond the cut), or a clamp at p
    i = np.flatnonzero((sv >= 0) & (sv < nt))
    F[i] += dE1[sv[i]]
    i = np.flatnonzero(sv >= nt)
    F[i] += c1[sv[i] - nt]  # clamp energy of x_q - x_p
    # the vertex at q (this edge is its first edge: q and the next node are beyond), or a clamp at q
    i = np.flatnonzero((ev >= 0) & (ev < nt))
    F[i] += dE0[ev[i]]
    Mq[i] += np.cross(x[sysm.tj[ev[i]]] - x[eq[i]], dE1[ev[i]])
    i = np.flatnonzero(ev >= nt)
    F[i] -= c1[ev[i] - nt]  # clamp energy of x_p - x_q
    # an element ending at a clamp: its support is beyond the cut, so the moment comes from the part before
    # (nodes up to p): the clamp's and the vertex at p's gradients on them
    arm = x[ep[i]] - x[eq[i]]
    Mq[i] = -np.cross(arm, c1[ev[i] - nt])
    k = sv[i]
    r = (k >= 0) & (k < nt)
    i, k, arm = i[r], k[r], arm[r]
    Mq[i] -= np.cross(x[sysm.th[k]] - x[eq[i]], -dE0[k]) + np.cross(arm, dE0[k] - dE1[k])
    M = np.empty((len(ep), 2, 3))
    M[:, 1] = Mq
    M[:, 0] = Mq + np.cross(x[eq] - x[ep], F)
    return F, M


def twist_resultants(sysm: TwistSystem, st: TwistState) -> tuple[np.ndarray, np.ndarray]:
    """Force (e, 3), N, and moments at the start and end node (e, 2, 3), N·m, in global axes, transmitted
    through every edge of the 4-DOF rods in the state st (method of sections, module docstring)."""
    st = st.copy()
    sysm.refresh(st)  # th = t: θ is the spin of the frame about t (the material frames do not change)
    e, x = sysm.e, st.x
    Fth = sysm._edge_frames(st)
    Fr = Fth[0]
    _, _, A0, A1 = sysm._vertices(Fth, st)
    thf = np.concatenate([st.th, sysm.tg])
    ahf = np.concatenate([st.ah, sysm.dg])
    v0, v1 = sysm.v0, sysm.v1
    gd0, gt0 = frames_back(tuple(f[v0] for f in Fr), thf[v0], ahf[v0], *A0[:4])
    gd1, gt1 = frames_back(tuple(f[v1] for f in Fr), thf[v1], ahf[v1], *A1[:4])
    gt0 = gt0 + A0[4]
    gt1 = gt1 + A1[4]
    real1 = v1 < e
    gd1 = np.where(real1[:, None], gd1, 0.0)  # a ghost edge (the support's) has no DOF
    gd0 = np.where((v0 < e)[:, None], gd0, 0.0)
    t = Fr[1][:e]
    ln = Fr[0][:e]
    F = (sysm.EA * (ln - sysm.l0) / sysm.l0)[:, None] * t
    Mq = np.zeros_like(F)
    slot = sysm.elem_vertex[sysm.elem]
    sv, ev = slot[:, 0], slot[:, 1]
    i = np.flatnonzero(sv >= 0)  # vertex at p: this edge is its second edge (beyond the cut with q)
    F[i] += gd1[sv[i]]
    Mq[i] += t[i] * gt1[sv[i], None]
    i = np.flatnonzero(ev >= 0)  # vertex at q: this edge is its first edge
    k = ev[i]
    F[i] += gd0[k]
    Mq[i] += t[i] * gt0[k, None]
    r = real1[k]
    Mq[i[r]] += np.cross(x[sysm.vj[k[r]]] - x[sysm.eq[i[r]]], gd1[k[r]]) + t[v1[k[r]]] * gt1[k[r], None]
    # an element ending at a clamp (a ghost edge beyond it): its support is beyond the cut, so the moment
    # comes from the part before (nodes up to p, edges up to this one): the ghost's and the vertex at p's
    # gradients on them
    i, k = i[~r], k[~r]
    arm = x[sysm.ep[i]] - x[sysm.eq[i]]
    Mq[i] = np.cross(arm, gd0[k]) - t[i] * gt0[k, None]
    k = sv[i]
    r = (k >= 0) & (v0[np.maximum(k, 0)] < e)
    i, k, arm = i[r], k[r], arm[r]
    Mq[i] -= (np.cross(x[sysm.vh[k]] - x[sysm.eq[i]], -gd0[k]) + np.cross(arm, gd0[k] - gd1[k])
              + t[v0[k]] * gt0[k, None] + t[i] * gt1[k, None])
    M = np.empty((e, 2, 3))
    M[:, 1] = Mq
    M[:, 0] = Mq + np.cross(x[sysm.eq] - x[sysm.ep], F)
    return F, M
