"""Driver of the 4-DOF rods with twist for :func:`gscad.analysis.relax.relax` (``torsion`` on).

Same procedures as the 3-DOF driver: the Newton-first continuation in the support displacements and
rotations (:func:`gscad.analysis.relax._continuation`, Newton with the exact complex-step Hessian over the
3n + e DOFs), dynamic relaxation where Newton cannot follow; or (``method="dr"``) support steps each relaxed
by dynamic relaxation (leap-frog, kinetic damping on the total translational + rotational kinetic energy,
fictitious masses from Gershgorin bounds, :meth:`TwistSystem.masses`), then a Newton polish. The reference frames are moved in time by parallel transport
(:meth:`TwistSystem.refresh`) after every DR step; Newton works in one chart (frames frozen) and
refreshes it on large turns, with dead couples and to confirm convergence.

Dead couples (``moments``) act on the cross-sections: a couple M on an element rotates with its material
frame, whose rotation is t × δt + δθ t (time-parallel frames), so its generalised forces are
(M × t)/l on the edge vector and M·t on θ; they are not conservative in 3D (their load stiffness, by
complex step, is not symmetric), and the Newton line search takes their work by the rotation of each
element's frame over the step (exact in a plane).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from gscad.analysis._twist import TwistState, TwistSystem, torsion_modulus
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import (
    NEWTON_PATIENCE, PUSH_RTOL, ErectedShape, _Solver, _continuation, _floor, _node_masses, _outcome, _progress,
    _push, _stability_message,
)
from gscad.analysis.stability import Stability, tangent_stability
from gscad.errors import ConvergenceError, InputError

__all__ = ["relax_twist"]


def relax_twist(model: StructuralModel, fext: np.ndarray, x0: np.ndarray, *, include_bracing=False,
                steps=1, rtol=1e-7, atol=1e-6, max_iterations=200_000, newton=True, dr_rtol=1e-2,
                mass_safety=2.0, term="short", progress=None, raise_on_failure=False, moments=None,
                rest_shape="straight", support_rotations=None, directors=None, stability=True,
                pushes=3, method="newton") -> ErectedShape:
    """``relax`` with the 4-DOF rods (positions + one twist angle per element); the arguments that
    ``relax`` checked: external nodal forces fext (n, 3), N, self-weight included; start geometry x0 (n, 3), m."""
    n = model.n_nodes
    sysm = TwistSystem.build(model, x0, include_bracing=include_bracing, rest_shape=rest_shape,
                             support_rotations=support_rotations, directors=directors)
    mom = np.zeros((n, 3)) if moments is None else moments
    if np.any(fext != 0) or np.any(mom != 0):
        model.require_supports()
        if not np.any(sysm.fixed):
            raise InputError("the model has no support: loads cannot be carried")
    used = np.zeros(n, dtype=bool)
    used[sysm.ep] = True
    used[sysm.eq] = True
    fixed = sysm.fixed | ~used[:, None]
    cnt = np.bincount(np.r_[sysm.ep, sysm.eq], minlength=n).astype(float)
    mshare = mom / np.maximum(cnt, 1.0)[:, None]
    medge = mshare[sysm.ep] + mshare[sysm.eq] if np.any(mom != 0) else None
    st = sysm.initial_state(x0)
    sup0 = x0[model.supports].copy()
    cb = _progress(progress)
    steps = int(steps)
    solver = _Solver()

    def dr_first(total_it):
        """The DR-first path: (state, DR iterations so far, resets, Newton steps, residual, tolerance,
        message)."""
        st = sysm.initial_state(x0)
        resets = 0
        res, tol, message, step_rtol = math.inf, atol, "", rtol
        for step in range(1, steps + 1):
            st.x = st.x.copy()
            st.x[model.supports] = sup0 + (model.support_targets - sup0) * step / steps
            sysm.set_step(step / steps)
            sysm.refresh(st)
            last = step == steps
            step_rtol = rtol if (last and not newton) else max(rtol, dr_rtol if newton else rtol * 100)
            st, it, rs, res, tol, ok = _dr_twist(sysm, st, fext, medge, fixed, step_rtol, atol,
                                                 max_iterations - total_it, mass_safety, cb, total_it)
            total_it += it
            resets += rs
            if not ok and not last:
                message = f"support step {step}/{steps} did not reach equilibrium"
        nit = 0
        if newton:
            tol = max(rtol / step_rtol * tol, atol)
            st, nit, res = _polish(sysm, st, fext, medge, fixed, tol, res)
            if res > tol:
                st, it, rs, res, tol2, ok = _dr_twist(sysm, st, fext, medge, fixed, rtol, atol,
                                                      max_iterations - total_it, mass_safety, cb, total_it)
                total_it += it
                resets += rs
                st, nit2, res = _newton_twist(sysm, st, fext, medge, fixed, tol, res)
                nit += nit2
            # the tolerance of the equilibrium reached, as the Newton-first path (relax.py's dr_first)
            _, _, N, info, _ = _twist_residual(sysm, st, fext, medge, fixed)
            end = max(rtol * _twist_scale(sysm, fext, medge, N, info), atol)
            if res > end:
                st, nit2, res = _newton_twist(sysm, st, fext, medge, fixed, end, res)
                nit += nit2
            tol = end
        return st, total_it, resets, nit, res, tol, message

    assess = stability and medge is None and np.any(fixed[used] & sysm.fixed[used])
    free = np.r_[~fixed.ravel(), ~_spin_free(sysm)]
    mx = np.repeat(_node_masses(model, sysm.ep, sysm.eq, sysm.elem, sysm.l0), 3)
    mass = np.r_[mx, _twist_inertia(model, sysm)][free]

    def assessed(st, res):
        sysm.refresh(st)
        K = sysm.hessian(st)
        return tangent_stability(K[free][:, free], mass, floor=_floor(res, sysm.l0, mx[~fixed.ravel()]))

    stab = None
    if newton and method == "newton":
        path = _TwistPath(sysm, fext, medge, fixed, model.supports, sup0, model.support_targets, rtol, atol,
                          max_iterations, mass_safety, dr_rtol, cb, solver)
        st, total_it, resets, nit, res, tol, message = _continuation(path, st, steps)
        if assess and res <= tol:
            stab = assessed(st, res)
            if stab.min_eigenvalue < -stab.tolerance:  # unstable: erect the DR-first way (see relax)
                st, total_it, rs, nit2, res, tol, message = dr_first(total_it)
                resets += rs
                nit += nit2
                stab = None
    else:
        st, total_it, resets, nit, res, tol, message = dr_first(0)
    converged, message = _outcome(res, tol, total_it, message, raise_on_failure)
    if assess:
        tries = 0
        while True:
            if stab is None:
                stab = assessed(st, res)
            if not converged or stab.stable or stab.min_eigenvalue > -stab.tolerance or tries >= pushes:
                break
            tries += 1  # an unstable equilibrium: push along the unstable mode and relax again
            step = np.zeros(3 * n + sysm.e)
            step[free] = stab.mode
            amp = _push(st.x[used])
            st.x = st.x + amp * step[:3 * n].reshape(-1, 3)
            st.theta = st.theta + amp * step[3 * n:]
            sysm.refresh(st)
            push_rtol = max(rtol, PUSH_RTOL) if newton else rtol
            st, it, rs, res, tol, ok = _dr_twist(sysm, st, fext, medge, fixed, push_rtol, atol,
                                                 max(max_iterations - total_it, 1), mass_safety, cb, total_it)
            total_it += it
            resets += rs
            if newton:
                tol = max(rtol / push_rtol * tol, atol)
                st, nit2, res = _newton_twist(sysm, st, fext, medge, fixed, tol, res)
                nit += nit2
            converged, message = _outcome(res, tol, total_it, "", raise_on_failure)
            stab = None
        step = np.zeros(3 * n + sysm.e)
        step[free] = stab.mode
        stab, message = _stability_message(stab, step[:3 * n].reshape(-1, 3), st.x, converged, message, tries,
                                           raise_on_failure)
    return _result_twist(model, sysm, st, fext, medge, fixed, converged, message, total_it, res, tol, resets,
                         nit, term, stab)


def _polish(sysm, st, fext, medge, fixed, tol, res):
    """Newton from a DR state; if it fails (e.g. large rotations under couples), the Newton homotopy from
    that state. Returns (state, Newton iterations, residual)."""
    st_dr = st.copy()
    st, nit, res = _newton_twist(sysm, st, fext, medge, fixed, tol, res)
    if res > tol:
        st2, nit2, res2 = _newton_continuation(sysm, st_dr, fext, medge, fixed, tol)
        nit += nit2
        if res2 < res:
            st, res = st2, res2
    return st, nit, res


def _twist_inertia(model: StructuralModel, sysm: TwistSystem) -> np.ndarray:
    """(e,) rotary inertia of each edge about its axis, ρ (I_n + I_g) l0, kg·m²."""
    secs = [model.member_section(k) for k in range(len(model.members))]
    ip = np.array([s.I_n + s.I_g for s in secs])
    return model.material.density * ip[model.element_member[sysm.elem]] * sysm.l0


def _spin_free(sysm: TwistSystem) -> np.ndarray:
    """(e,) bool — one twist angle per chain of edges that can spin freely (a zero-energy rotation of its
    sections about the bar: isotropic, no natural curvature, twist held nowhere), to be held for the
    stability test; its other eigenvalues are those of the rod (the spin is an exact null vector)."""
    from scipy.sparse.csgraph import connected_components

    e, ng = sysm.e, len(sysm.tg)
    g = sp.coo_matrix((np.ones(len(sysm.v0)), (sysm.v0, sysm.v1)), shape=(e + ng, e + ng))
    _, label = connected_components(g, directed=False)
    ghost = (sysm.v0 >= e) | (sysm.v1 >= e)
    held_v = ((ghost & (sysm.GJ > 0)) | (np.abs(sysm.B1 - sysm.B2) > 1e-12 * np.maximum(sysm.B1, sysm.B2))
              | np.any(sysm.wbar != 0, axis=1))
    held = np.zeros(label.max() + 1, dtype=bool)
    held[label[sysm.v0[held_v]]] = True
    out = np.zeros(e, dtype=bool)
    lab = label[:e]
    first = np.unique(lab, return_index=True)[1]
    out[first[~held[lab[first]]]] = True
    return out


def _moment_forces(sysm: TwistSystem, st: TwistState, medge):
    """Generalised forces of dead couples medge (e, 3) on the edges: (n, 3) on the nodes, (e,) on θ."""
    d = st.x[sysm.eq] - st.x[sysm.ep]
    ln = np.sqrt(np.sum(d * d, axis=1))
    t = d / ln[:, None]
    fd = np.cross(medge, t) / ln[:, None]
    return sysm.inc @ fd, np.sum(medge * t, axis=1)


def _moment_stiffness(sysm: TwistSystem, st: TwistState, medge):
    """d(generalised moment forces)/d(x, θ) ((3n + e) square, not symmetric: dead couples are not
    conservative in 3D), by complex step over each edge's end nodes."""
    n, e = sysm.n, sysm.e
    X = np.stack([st.x[sysm.ep], st.x[sysm.eq]], axis=1).astype(complex)
    H = np.empty((e, 7, 6))
    for c in range(6):
        Xc = X.copy()
        Xc[:, c // 3, c % 3] += 1e-30j
        d = Xc[:, 1] - Xc[:, 0]
        ln = np.sqrt(np.sum(d * d, axis=1))
        t = d / ln[:, None]
        fd = np.cross(medge, t) / ln[:, None]
        H[:, :, c] = np.hstack([-fd, fd, np.sum(medge * t, axis=1)[:, None]]).imag / 1e-30
    rdof = np.hstack([3 * sysm.ep[:, None] + np.arange(3), 3 * sysm.eq[:, None] + np.arange(3),
                      3 * n + np.arange(e)[:, None]])
    cdof = rdof[:, :6]
    r = np.repeat(rdof, 6, axis=1).ravel()
    c = np.tile(cdof, (1, 7)).ravel()
    return sp.coo_matrix((H.ravel(), (r, c)), shape=(3 * n + e, 3 * n + e)).tocsr()


def _moment_work(sysm, st, trial, medge) -> float:
    """Work of the dead couples from state st to trial (0 without couples): each element's frame turns by
    the minimal rotation of its tangent (axis t0 × t1, angle atan2(|t0 × t1|, t0·t1)) and by Δθ about
    the mean tangent (exact for a plane problem, second order in 3D)."""
    if medge is None:
        return 0.0

    def tangents(s):
        d = s.x[sysm.eq] - s.x[sysm.ep]
        return d / np.linalg.norm(d, axis=1)[:, None]

    t0, t1 = tangents(st), tangents(trial)
    c = np.cross(t0, t1)
    sn = np.linalg.norm(c, axis=1)
    ang = np.arctan2(sn, np.sum(t0 * t1, axis=1))
    rotv = c * np.where(sn > 1e-300, ang / np.maximum(sn, 1e-300), 1.0)[:, None]
    tm = t0 + t1
    tm /= np.maximum(np.linalg.norm(tm, axis=1), 1e-300)[:, None]
    rotv += (trial.theta - st.theta)[:, None] * tm
    return float(np.sum(medge * rotv))


def _twist_residual(sysm, st, fext, medge, fixed, shift=None):
    """Out-of-balance forces (n, 3) and torques (e,), N, vertex info and max(|R|, |T|/l0); ``shift``
    (forces, torques) is subtracted (the Newton homotopy)."""
    gx, gth, N, info = sysm.gradient(st)
    R = fext - gx
    Rt = -gth
    if medge is not None:
        fx, ft = _moment_forces(sysm, st, medge)
        R += fx
        Rt += ft
    if shift is not None:
        R = R - shift[0]
        Rt = Rt - shift[1]
    R[fixed] = 0.0
    res = max(float(np.abs(R).max()), float(np.max(np.abs(Rt) / sysm.l0)) if len(Rt) else 0.0)
    return R, Rt, N, info, res


def _twist_scale(sysm, fext, medge, N, info) -> float:
    s = max(float(np.abs(fext).max()), float(np.abs(N).max()))
    if len(sysm.W):
        kb = np.sqrt(np.sum(info[0] ** 2, axis=1))
        s = max(s, float(np.max(2 * np.maximum(sysm.B1, sysm.B2) * kb / sysm.W**2)),
                float(np.max(np.abs(sysm.vertex_torque(info)) / sysm.W)))
    if medge is not None:
        s = max(s, float(np.max(np.linalg.norm(medge, axis=1) / sysm.l0)))
    return s


def _dr_twist(sysm, st, fext, medge, fixed, rtol, atol, max_it, safety, cb, it0):
    def from_rest(st):  # at the start and at every kinetic-energy peak: new tolerance, masses, half steps
        R, Rt, N, info, res = _twist_residual(sysm, st, fext, medge, fixed)
        tol = max(rtol * _twist_scale(sysm, fext, medge, N, info), atol)
        m, mt = sysm.masses(st, N, info, safety)
        m = m[:, None]
        return R, Rt, res, tol, m, mt, 0.5 * R / m, 0.5 * Rt / mt

    R, Rt, res, tol, m, mt, v, w = from_rest(st)
    ke0 = 0.0
    it = resets = 0
    while res > tol and it < max_it:
        it += 1
        st.x = st.x + v
        st.theta = st.theta + w
        sysm.refresh(st)
        R, Rt, N, info, res = _twist_residual(sysm, st, fext, medge, fixed)
        if not math.isfinite(res):
            raise ConvergenceError("dynamic relaxation diverged (non-finite forces): check for zero-length "
                                   "elements and raise mass_safety")
        if cb is not None and (it0 + it) % 1000 == 0:
            cb(it0 + it, res)
        vn, wn = v + R / m, w + Rt / mt
        ke = float(np.sum(m * vn * vn) + np.sum(mt * wn * wn))
        if ke < ke0:
            st.x = st.x - 0.5 * vn + 0.5 * R / m
            st.theta = st.theta - 0.5 * wn + 0.5 * Rt / mt
            sysm.refresh(st)
            R, Rt, res, tol, m, mt, v, w = from_rest(st)
            ke0 = 0.0
            resets += 1
        else:
            v, w, ke0 = vn, wn, ke
    return st, it, resets, res, tol, res <= tol


def _newton_continuation(sysm, st, fext, medge, fixed, tol, min_step: float = 1 / 64):
    """Newton homotopy from a state far from equilibrium: solve R(q) = (1 - λ) R(q0) for λ = 0 → 1,
    doubling the increment after a success and dividing it by 4 after a failure."""
    R0, Rt0, _, _, res0 = _twist_residual(sysm, st, fext, medge, fixed)
    lam, dlam, total = 0.0, 0.25, 0
    res = res0
    while lam < 1.0 and dlam >= min_step:
        target = min(1.0, lam + dlam)
        k = 1.0 - target
        goal = tol if target == 1.0 else max(tol, 1e-3 * res0)
        trial, nit, res = _newton_twist(sysm, st.copy(), fext, medge, fixed, goal, math.inf, max_it=30,
                                        shift=(k * R0, k * Rt0) if k else None)
        total += nit
        if res <= goal:
            lam, st, dlam = target, trial, 2 * dlam
        else:
            dlam *= 0.25
    if lam < 1.0:
        res = _twist_residual(sysm, st, fext, medge, fixed)[-1]
    return st, total, res


def _newton_twist(sysm, st, fext, medge, fixed, tol, res0, max_it: int = 30, shift=None, solver=None, cb=None,
                  it0=0, patience=None):
    """Newton's method over the 3n + e DOFs (as :func:`gscad.analysis.relax._newton`: line search on the
    potential or the residual, watchdog, ``patience``); ``shift`` (forces, torques) is subtracted from the
    out-of-balance. Returns (state, Newton steps, residual)."""
    n, e = sysm.n, sysm.e
    free = np.r_[~fixed.ravel(), np.ones(e, dtype=bool)]
    groups = np.r_[np.arange(3 * n) // 3, n + np.arange(e)][free]  # nodes, then one group per twist angle
    solver = _Solver() if solver is None else solver
    best, best_res = st, res0

    def potential(s):
        p = sysm.energy(s) - float(np.sum(fext * s.x))
        if shift is not None:
            p += float(np.sum(shift[0] * s.x) + np.sum(shift[1] * s.theta))
        return p

    def rechart(s):  # time-parallel refresh of the frames, and the true residual there
        sysm.refresh(s)
        return _twist_residual(sysm, s, fext, medge, fixed, shift)

    def direction(s, R, Rt):
        K = sysm.hessian(s)
        if medge is not None:
            K = K - _moment_stiffness(sysm, s, medge)
        K = K[free][:, free]
        diag = np.abs(K.diagonal())
        reg = 1e-12 * (diag.max() if diag.size else 1.0)
        try:
            dq = solver.solve(K + reg * sp.identity(K.shape[0]), np.r_[R.ravel(), Rt][free], groups=groups)
        except RuntimeError:
            return None
        if not np.all(np.isfinite(dq)):
            return None
        step = np.zeros(3 * n + e)
        step[free] = dq
        return step

    def move(s, step, alpha):
        trial = s.copy()
        trial.x = s.x + alpha * step[:3 * n].reshape(-1, 3)
        trial.theta = s.theta + alpha * step[3 * n:]
        d = trial.x[sysm.eq] - trial.x[sysm.ep]
        turned = np.min(np.sum(d * trial.th, axis=1) / np.linalg.norm(d, axis=1)) < 0.9
        if medge is not None or turned:
            Rn, Rtn, _, _, rt = rechart(trial)
        else:
            Rn, Rtn, _, _, rt = _twist_residual(sysm, trial, fext, medge, fixed, shift)
        return trial, Rn, Rtn, rt

    def accept(trial, rt, p0):
        # merit: the potential minus the dead couples' work along the step, or the residual
        work = _moment_work(sysm, st, trial, medge)
        return math.isfinite(rt) and (rt < res or potential(trial) - work <= p0 + 1e-12 * abs(p0))

    # Newton runs in one chart (frames frozen at the start, reference directors transported from them):
    # its equilibria are the rod's, and its exact Hessian gives quadratic convergence; the chart is
    # refreshed when a tangent has turned by more than ~25°, with dead couples (whose generalised
    # forces are written in the refreshed chart), and to confirm convergence
    R, Rt, _, _, res = _twist_residual(sysm, st, fext, medge, fixed, shift)
    it = 0
    halved = [(1, math.inf)]  # (step, residual) each time the residual halved, from the first step's
    while it < max_it:
        if res <= tol:
            R, Rt, _, _, res = rechart(st)
            if res <= tol:
                return st, it, res
        if patience is not None and it - halved[-1][0] >= patience:
            break
        step = direction(st, R, Rt)
        if step is None:
            break
        it += 1
        p0 = potential(st)
        trial, Rn, Rtn, rt = move(st, step, 1.0)
        ok = accept(trial, rt, p0)
        if not ok and math.isfinite(rt) and it < max_it:  # watchdog: two full steps together
            step2 = direction(trial, Rn, Rtn)
            if step2 is not None:
                t2, R2, Rt2, r2 = move(trial, step2, 1.0)
                if accept(t2, r2, p0):
                    it += 1
                    trial, Rn, Rtn, rt, ok = t2, R2, Rt2, r2, True
        alpha = 1.0
        while not ok and alpha > 2.0**-30:
            alpha *= 0.5
            trial, Rn, Rtn, rt = move(st, step, alpha)
            ok = accept(trial, rt, p0)
        if not ok:
            break
        st, R, Rt, res = trial, Rn, Rtn, rt
        if cb is not None:
            cb(it0 + it, res)
        if res < best_res:
            best, best_res = st, res
        if res <= 0.5 * halved[-1][1] or it == 1:
            halved.append((it, res))
    if res > best_res:
        st = best
    _, _, _, _, res = rechart(st)
    return st, it, res


class _TwistPath:
    """The 4-DOF rods as seen by :func:`gscad.analysis.relax._continuation` (states: TwistState). The
    support rotations are stepped with the displacements; they live in the system (``set_step``), so the
    other methods act at the support step of the last state placed."""

    def __init__(self, sysm, fext, medge, fixed, supports, sup0, targets, rtol, atol, max_iterations, safety,
                 dr_rtol, cb, solver):
        self.sysm, self.fext, self.medge, self.fixed = sysm, fext, medge, fixed
        self.supports, self.sup0, self.targets = supports, sup0, targets
        self.rtol, self.atol, self.max_iterations, self.safety = rtol, atol, max_iterations, safety
        self.dr_rtol, self.cb, self.solver = max(rtol, dr_rtol), cb, solver

    def place(self, st, fraction):
        st = st.copy()
        st.x[self.supports] = self.sup0 + (self.targets - self.sup0) * fraction
        self.sysm.set_step(fraction)
        self.sysm.refresh(st)
        return st

    def residual(self, st, shift=None):
        R, Rt, _, _, res = _twist_residual(self.sysm, st, self.fext, self.medge, self.fixed, shift)
        return (R, Rt), res

    def tolerance(self, st):
        _, _, N, info, _ = _twist_residual(self.sysm, st, self.fext, self.medge, self.fixed)
        return max(self.rtol * _twist_scale(self.sysm, self.fext, self.medge, N, info), self.atol)

    def newton(self, st, tol, res0, shift, max_it, it0):
        return _newton_twist(self.sysm, st, self.fext, self.medge, self.fixed, tol, res0, max_it=max_it,
                             shift=shift, solver=self.solver, cb=self.cb, it0=it0, patience=NEWTON_PATIENCE)

    def dr(self, st, rtol, it0):
        return _dr_twist(self.sysm, st, self.fext, self.medge, self.fixed, rtol, self.atol,
                         max(self.max_iterations - it0, 1), self.safety, self.cb, it0)


def _result_twist(model, sysm, st, fext, medge, fixed, converged, message, iterations, res, tol, resets, nit,
                  term, stab: Stability | None) -> ErectedShape:
    from gscad.analysis.section_frame import resolve, section_axes, twist_resultants

    E_el = model.n_elements
    gx, gth, N, info = sysm.gradient(st)
    F, _ = sysm._edge_frames(st)
    el = sysm.elem
    directors = np.zeros((E_el, 3))
    directors[el] = F[4][: sysm.e]
    sf = np.zeros((E_el, 2, 6))
    sf[el] = resolve(section_axes(model, st.x, directors)[el], *twist_resultants(sysm, st))
    T_e = sf[el, :, 3].mean(axis=1)
    M_e = sf[el][:, :, 4:6]  # (M2, M3): the bending about y (E I_n, fibre v_n), about z = n (E I_g, v_g)
    secs = [model.member_section(int(k)) for k in model.element_member[el]]
    uniq = {id(s): s for s in secs}
    prop = {k: np.array([[s.A, s.I_n, s.I_g, s.v_n, s.v_g, torsion_modulus(s), s.kind == "tube"]])
            for k, s in uniq.items()}
    P = np.vstack([prop[id(s)] for s in secs]) if secs else np.zeros((0, 7))
    A, In, Ig, vn, vg, Wt, tube = P.T
    Mn, Mg = M_e[:, :, 0], M_e[:, :, 1]
    bend = np.where(tube[:, None] > 0, np.hypot(Mn, Mg) * vn[:, None] / In[:, None],
                    np.abs(Mn) * vn[:, None] / In[:, None] + np.abs(Mg) * vg[:, None] / Ig[:, None])
    sigma = np.abs(N) / A + bend.max(axis=1)
    tau = np.abs(T_e) / Wt
    axial = np.zeros(E_el)
    axial[el] = N
    moment = np.zeros((E_el, 2))
    moment[el] = np.hypot(Mn, Mg)
    stress = np.zeros(E_el)
    stress[el] = np.sqrt(sigma**2 + 3 * tau**2)
    torque = np.zeros(E_el)
    torque[el] = T_e
    active = np.zeros(E_el, dtype=bool)
    active[el] = True
    allowable = model.material.allowable(term)  # type: ignore[arg-type]
    fm = _moment_forces(sysm, st, medge)[0] if medge is not None else 0.0
    reactions = np.where(fixed, gx - fext - fm, 0.0) + sysm.spring_reactions(st.x)
    x = st.x
    return ErectedShape(nodes=x.copy(), converged=bool(converged), message=message,
                        iterations=int(iterations), residual=float(res), tolerance=float(tol),
                        resets=int(resets), newton_iterations=int(nit),
                        deviation=np.linalg.norm(x - model.reference, axis=1), axial_force=axial, moment=moment,
                        stress=stress, allowable=float(allowable), utilisation=stress / allowable,
                        elements=model.elements.copy(), element_member=model.element_member.copy(),
                        active=active,
                        reactions=reactions, external_loads=fext.copy(), torque=torque, directors=directors,
                        section_forces=sf,
                        stable=None if stab is None else stab.stable,
                        min_eigenvalue=None if stab is None else stab.min_eigenvalue,
                        eigenvalue_tolerance=None if stab is None else stab.tolerance)
