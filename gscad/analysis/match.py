"""Erect to the designer's shape: the anchor positions that bring the erected grid closest to the design.

The bars are erected by moving their supports to anchor points (``model.support_targets``); the erected
shape then deviates from the design surface (sag, the bars' own bending). ``match_shape`` moves the anchors
— along and across the outline and up or down, each within ``bound`` of where they are — so that the
equilibrium lies as close as it can to the target:

    minimise   F(u) = ( mean_i s_i^k )^(1/k),  s_i = dist(x_i, target)²,  k = power / 2
    subject to R(x_free; p(u)) = grad_free E(x) - f_ext = 0   (the 3-DOF rods, gscad.analysis._rod)
               |u_j| <= bound,   p(u) = p0 + frames · u       (the anchors' fixed coordinates)

F is a smooth norm of the distances between the RMS (power 2) and the largest (power -> inf), squared so
that it is smooth where the deviation vanishes. Its gradient is the adjoint of the equilibrium: with the
exact tangent stiffness H (RodSystem.hessian) split into the free (F) and anchor (S) coordinates,

    H_FF λ = ∂F/∂x_F,      dF/dx_S = ∂F/∂x_S - H_SF λ,      dF/du = framesᵀ dF/dx_S

(one sparse solve per evaluation; ∂s_i/∂x_i = 2 (x_i - c_i), c_i the foot point on the surface, i.e. along
its normal). With the ``"length"`` control (the rest length of each anchor's bar end beyond its last
crossing, its elements scaled alike: the bar cut longer or shorter there) the same λ gives
dF/dl0 = ∂P/∂l0 - λᵀ ∂R/∂l0 (the axial forces, the bending weights W and the self-weight depend on l0). scipy's L-BFGS-B with the bounds drives it; each evaluation erects again with
:func:`gscad.analysis.relax` from the accepted equilibrium moved along its tangent (a small anchor move
then takes a few Newton steps). A penalty keeps the erection stress at most ``stress_limit`` (default: the
largest before the match). Only stable equilibria count: a trial whose tangent stiffness is not positive
definite (the pivots of the adjoint's factorisation) is refused and the line search steps back, so the
match stops at a limit point of the grid rather than pass it.

Only the 3-DOF rods (isotropic bars straight at rest, see gscad.analysis.relax): a model that needs the
twisting rods is refused (InputError). Units: m, N, Pa.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import scipy.sparse as sp

from gscad.analysis._rod import GRAVITY, RodSystem, bend_terms
from gscad.analysis._twist import needs_torsion
from gscad.analysis.model import StructuralModel, restraint_code
from gscad.analysis.relax import ErectedShape, _Solver, relax
from gscad.analysis.stability import tangent_stability
from gscad.errors import ConvergenceError, InputError

__all__ = ["MatchResult", "ShapeMatch", "match_shape", "CONTROLS", "LENGTH", "anchor_frames", "end_segments",
           "outline_frames",
           "support_map", "fabrication_supports"]

#: the anchor moves a builder can set, in the anchor's frame: along the outline (horizontal), across it
#: (horizontal, towards the inside) and the height (+z) (the default controls)
CONTROLS = ("along", "across", "height")
#: the other control: the change of the rest length of the bar end beyond its last crossing, m (the bar cut
#: longer or shorter there; see :func:`end_segments`)
LENGTH = "length"
#: m, the optimiser's unit of the anchor moves (its first step is about that long: a step to the bound at
#: once would ask the erection to follow a 0.3 m move)
STEP = 0.01


def anchor_frames(model: StructuralModel, neighbours: int = 2) -> np.ndarray:
    """(s, 3, 3) float: per support, the unit vectors (rows) along the outline, across it and up.

    The outline direction at an anchor is the main direction (in plan) of it and its ``neighbours``
    nearest anchors; across is horizontal, perpendicular to it, towards the middle of the net; up is +z.
    """
    P = np.asarray(model.support_targets, dtype=float)[:, :2]
    s = len(P)
    out = np.zeros((s, 3, 3))
    out[:, 2, 2] = 1.0
    centre = model.nodes[:, :2].mean(axis=0)
    for i in range(s):
        d = np.linalg.norm(P - P[i], axis=1)
        near = np.argsort(d)[: min(neighbours + 1, s)]
        Q = P[near] - P[near].mean(axis=0)
        if len(near) >= 2 and np.linalg.norm(Q) > 1e-9:
            t = np.linalg.svd(Q, full_matrices=False)[2][0]
        else:  # a lone anchor: across points to the middle
            c = centre - P[i]
            t = np.array([-c[1], c[0]]) if np.linalg.norm(c) > 1e-12 else np.array([1.0, 0.0])
            t = t / np.linalg.norm(t)
        a = np.array([-t[1], t[0]])
        if np.dot(a, centre - P[i]) < 0:
            a = -a
        out[i, 0, :2] = t if t[0] * a[1] - t[1] * a[0] > 0 else -t  # along x across = +z (right-handed frame)
        out[i, 1, :2] = a
    return out


def end_segments(model: StructuralModel) -> list[tuple[int, int, np.ndarray]]:
    """Per support: (member, end 0/1, (k,) int model elements) — the bar end beyond its last crossing: the
    elements of the first bar member that ends at the support, from the support to its first crossing
    node (none when the support is a crossing itself, e.g. a stub dropped by ``snap``)."""
    starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
    cross = set(int(c) for c in model.crossings)
    out = []
    for node in model.supports:
        seg = (-1, 0, np.zeros(0, dtype=np.int64))
        for k, mb in enumerate(model.members):
            if model.kinds[k] != "bar" or model.closed(k) or int(node) not in (int(mb[0]), int(mb[-1])):
                continue
            end = int(int(mb[0]) != int(node))
            walk = mb if end == 0 else mb[::-1]
            stop = next((i for i in range(len(walk)) if int(walk[i]) in cross), len(walk) - 1)
            idx = np.arange(stop) if end == 0 else len(mb) - 2 - np.arange(stop)
            seg = (k, end, (starts[k] + idx).astype(np.int64))
            break
        out.append(seg)
    return out


def support_map(model: StructuralModel, trimmed: Any) -> np.ndarray:
    """(s_t,) int: for each support of the trimmed grid (``trimmed.supports``' order), the index of the
    model's support that holds that bar end (into ``model.supports``), -1 if none (a part pruned away).

    The model's bar members carry the grid bars' names (StructuralModel.from_grid); a bar end of kind
    "support" is the member's first or last node (its last kept node, with ``snap``)."""
    names = model.names or []
    member = {nm: k for k, nm in enumerate(names) if model.kinds[k] == "bar"}
    where = {int(node): j for j, node in enumerate(model.supports)}
    out = np.full(len(trimmed.supports), -1, dtype=np.int64)
    for k, (bi, end) in enumerate(zip(trimmed.support_bar, trimmed.support_end)):
        m = member.get(str(trimmed.bars[int(bi)].name))
        if m is not None:
            out[k] = where.get(int(model.members[m][-1 if int(end) else 0]), -1)
    return out


def outline_frames(model: StructuralModel, trimmed: Any, h: float = 1e-4) -> np.ndarray:
    """(s, 3, 3) float: per model support, along / across / up (rows) from the support outline itself.

    The outline is the curve where the cutting's signed distance d (``trimmed.cutting``) vanishes on the
    grid's surface S(u, v); at a support's (u, v) (``trimmed.support_uv``) its tangent is
    S_u (-d_v) + S_v d_u (d_u, d_v: central differences of d(S(u, v)) with steps ``h`` x the domain's
    size). Along is its plan direction; across is horizontal, perpendicular to it, towards the kept side
    (where d grows); up is +z. A support that no cut point gives (or where the outline is vertical) keeps
    the frame of :func:`anchor_frames` (the fit through neighbouring anchors)."""
    out = anchor_frames(model)
    cutting, surface = getattr(trimmed, "cutting", None), getattr(trimmed, "surface", None)
    if not callable(getattr(cutting, "signed_distance", None)) or surface is None:
        return out
    uv = np.asarray(trimmed.support_uv, dtype=float).reshape(-1, 2)
    which = support_map(model, trimmed)
    u0, u1, v0, v1 = surface.bounds
    du, dv = h * (u1 - u0), h * (v1 - v0)

    def d(a, b):
        return np.asarray(cutting.signed_distance(surface.evaluate(a, b)), dtype=float)

    gu = (d(uv[:, 0] + du, uv[:, 1]) - d(uv[:, 0] - du, uv[:, 1])) / (2 * du)
    gv = (d(uv[:, 0], uv[:, 1] + dv) - d(uv[:, 0], uv[:, 1] - dv)) / (2 * dv)
    D = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    su, sv = D[:, 1, 0], D[:, 0, 1]
    tangent = su * -gv[:, None] + sv * gu[:, None]
    inward = (su * gu[:, None] + sv * gv[:, None])[:, :2]
    done = np.zeros(len(model.supports), dtype=bool)
    for k, j in enumerate(which):
        size = np.linalg.norm(tangent[k, :2])
        if j < 0 or done[j] or not size > 1e-3 * np.linalg.norm(tangent[k]):
            continue
        t = tangent[k, :2] / size
        a = np.array([-t[1], t[0]])
        if np.dot(a, inward[k]) < 0:
            a = -a
        out[j, 0, :2] = t if t[0] * a[1] - t[1] * a[0] > 0 else -t  # along x across = +z
        out[j, 1, :2] = a
        done[j] = True
    return out


def fabrication_supports(result: "MatchResult", trimmed: Any, points: np.ndarray | None = None) -> np.ndarray:
    """(s_t, 3) float, m: the trimmed grid's supports (``points``, default ``trimmed.supports``) moved as
    the matched anchors of the model that hold them (:func:`support_map`); a support no anchor holds
    stays."""
    p = np.asarray(trimmed.supports if points is None else points, dtype=float).reshape(-1, 3).copy()
    which = support_map(result.model, trimmed)
    ok = which >= 0
    p[ok] += (result.targets - result.targets_before)[which[ok]]
    return p


def _distances(target, x: np.ndarray, used: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r (n, 3) x - foot point, s (n,) squared distances), zero at the nodes not ``used``."""
    if isinstance(target, np.ndarray):
        r = x - target
    else:
        _, foot = target.closest_point(x)
        r = x - np.asarray(foot, dtype=float).reshape(x.shape)
    r = np.where(used[:, None], r, 0.0)
    return r, np.einsum("ij,ij->i", r, r)


def _positive_definite(last, K) -> bool:
    """True if the factorisation ``last`` of K (the _Solver's (LU, ordering)) has only positive pivots, i.e.
    K is positive definite (Sylvester's law of inertia; SuperLU took the diagonal pivots of a symmetric
    permutation); when it pivoted off the diagonal, from K's smallest eigenvalue (tangent_stability)."""
    lu = last[0]
    if np.array_equal(lu.perm_r, lu.perm_c):
        return bool(np.all(lu.U.diagonal() > 0))
    return tangent_stability(K, np.ones(K.shape[0])).stable


def _check_target(target, n: int):
    if callable(getattr(target, "closest_point", None)):
        return target
    try:
        t = np.asarray(target, dtype=float)
    except (TypeError, ValueError):
        t = None
    if t is None or t.shape != (n, 3) or not np.all(np.isfinite(t)):
        raise InputError(f"target must be a gscad Surface (with closest_point) or a finite ({n}, 3) array of "
                         f"points, one per model node, not {type(target).__name__}"
                         + ("" if t is None else f" of shape {t.shape}"))
    return t


class ShapeMatch:
    """The shape-matching problem of one model: the objective F(u) of the anchor moves u and its adjoint
    gradient (see the module docstring). ``u`` is (s * len(controls),) float, m, support-major.

    Args:
        model: the structural model (3-DOF rods only).
        target: a Surface, or (n, 3) float target points, m, one per node.
        controls: the anchor moves allowed, a subset of :data:`CONTROLS` and :data:`LENGTH` (the rest length
            of the bar end beyond its last crossing, :func:`end_segments`, changed by u m, its elements
            scaled alike).
        frames: (s, 3, 3) float rows along / across / up per support (default :func:`anchor_frames`).
        self_weight, loads, include_bracing: as for :func:`gscad.analysis.relax`.
        power: even exponent of the norm of the distances (2: RMS; larger: closer to the largest).
        rtol, atol: equilibrium tolerances of each erection (relax's, tighter than its defaults so that F
            is smooth to the optimiser).
        start: (n, 3) float, m — an equilibrium of ``model`` to start from (default: erected here).
        term: the allowable stress of the erections' utilisation (relax's ``term``).
        stress_limit: Pa — the stress (relax's, |N|/A + M v/I at each element end) the anchors' moves should
            not raise any element above: the penalty :meth:`stress_penalty` (``stress_weight`` x the squared
            excess ratio) is added to F / F_before; None: no limit.
    """

    def __init__(self, model: StructuralModel, target: Any, *, controls: Sequence[str] = CONTROLS,
                 frames: np.ndarray | None = None, self_weight: bool = True, loads: np.ndarray | None = None,
                 include_bracing: bool = False, power: float = 8.0, rtol: float = 1e-10, atol: float = 1e-8,
                 start: np.ndarray | None = None, term: str = "short", stress_limit: float | None = None,
                 stress_weight: float = 10.0):
        if not isinstance(model, StructuralModel):
            raise InputError(f"model must be a gscad StructuralModel, not {type(model).__name__}")
        why = needs_torsion(model, include_bracing)
        if why:
            raise InputError(f"match_shape works on the 3-DOF rods (isotropic bars straight at rest, twist "
                             f"free at one end at least) and this model needs the twisting rods: {why}; use "
                             "a tube section and pinned supports (analysis.supports = 'pinned')")
        if len(model.supports) == 0:
            raise InputError("the model has no support: match_shape moves the anchors, give supports")
        controls = tuple(controls)
        bad = [c for c in controls if c not in CONTROLS + (LENGTH,)]
        if bad or not controls or len(set(controls)) != len(controls):
            raise InputError(f"controls {controls!r} must be distinct names among {CONTROLS + (LENGTH,)}")
        if not (float(power) >= 2 and math.isfinite(power)):
            raise InputError(f"power {power!r} must be a finite number >= 2 (2: RMS)")
        self.model = model
        n, s = model.n_nodes, len(model.supports)
        self.target = _check_target(target, n)
        self.controls = controls
        self.frames = anchor_frames(model) if frames is None else np.asarray(frames, dtype=float)
        if self.frames.shape != (s, 3, 3) or not np.all(np.isfinite(self.frames)):
            raise InputError(f"frames must be a finite ({s}, 3, 3) array: along, across, up per support")
        self.k = 0.5 * float(power)
        self.self_weight, self.include_bracing = bool(self_weight), bool(include_bracing)
        self.loads = None if loads is None else np.asarray(loads, dtype=float)
        self.rtol, self.atol, self.term = float(rtol), float(atol), term
        self.sysm = RodSystem.build(model, include_bracing=include_bracing)
        used = np.zeros(n, dtype=bool)
        used[self.sysm.ep] = True
        used[self.sysm.eq] = True
        self.used = used
        fixed = self.sysm.fixed | ~used[:, None]
        self.free = ~fixed.ravel()
        # the anchors' restrained coordinates: the controls move these
        self.held = np.zeros((n, 3), dtype=bool)
        for node, kind in zip(model.supports, model.support_kinds):
            self.held[node] = restraint_code(kind)[:3]
        self.held &= used[:, None]
        nc = len(controls)
        # B: (3n, s * nc) — anchor coordinates moved by the controls (only the held ones)
        rows, cc, vals = [], [], []
        for j, node in enumerate(model.supports):
            for m, name in enumerate(controls):
                if name == LENGTH:
                    continue
                c = CONTROLS.index(name)
                for d in range(3):
                    if self.held[node, d] and self.frames[j, c, d] != 0:
                        rows.append(3 * node + d)
                        cc.append(j * nc + m)
                        vals.append(self.frames[j, c, d])
        self.B = sp.csr_matrix((vals, (rows, cc)), shape=(3 * n, s * nc))
        # L: (E, s * nc) — rest lengths of the model's elements changed by the length controls
        self.l0 = np.asarray(model.rest_lengths, dtype=float).copy()
        rows, cc, vals = [], [], []
        self.segments = end_segments(model) if LENGTH in controls else []
        for j, (_, _, ids) in enumerate(self.segments):
            if len(ids) and LENGTH in controls:
                rows += ids.tolist()
                cc += [j * nc + controls.index(LENGTH)] * len(ids)
                vals += (self.l0[ids] / self.l0[ids].sum()).tolist()
        self.L = sp.csr_matrix((vals, (rows, cc)), shape=(len(self.l0), s * nc))
        self.lengthless = np.zeros(s * nc, dtype=bool)  # length controls of supports with no end segment
        if LENGTH in controls:
            self.lengthless[controls.index(LENGTH)::nc] = [len(ids) == 0 for _, _, ids in self.segments]
        self._rest = None
        self.p0 = np.asarray(model.support_targets, dtype=float).copy()
        self.solver = _Solver()
        self.evaluations = 0
        self.newton_iterations = 0
        self._x = None if start is None else np.asarray(start, dtype=float).copy()
        self._last = None
        self._tangent = None
        if stress_limit is not None and not (math.isfinite(stress_limit) and stress_limit > 0):
            raise InputError(f"stress_limit {stress_limit!r} must be > 0 Pa (or None: no limit)")
        self.stress_limit = None if stress_limit is None else float(stress_limit)
        self.stress_weight = float(stress_weight)
        A, _, _, _, em = model.element_sections()
        keep = np.array([include_bracing or model.kinds[k] != "brace" for k in em])
        # ∂(self-weight at each end of an element)/∂l0, N/m (relax's self_weight_forces)
        self._weight = 0.5 * A * model.material.density * GRAVITY * keep * float(self.self_weight)
        self._set_rest(np.zeros(self.size))
        self._cache: dict = {}
        self.scale = 1.0

    @property
    def size(self) -> int:
        """Number of control variables."""
        return self.B.shape[1]

    def targets(self, u: np.ndarray) -> np.ndarray:
        """(s, 3) float anchor points for the moves u, m."""
        u = np.asarray(u, dtype=float).reshape(len(self.model.supports), len(self.controls))
        geo = [m for m, c in enumerate(self.controls) if c != LENGTH]
        cols = [CONTROLS.index(self.controls[m]) for m in geo]
        return self.p0 + np.einsum("sm,smd->sd", u[:, geo], self.frames[:, cols, :])

    def rest_lengths(self, u: np.ndarray) -> np.ndarray:
        """(E,) float, m: the model's element rest lengths with the length controls of u."""
        return self.l0 + self.L @ np.asarray(u, dtype=float).ravel()

    def moved(self, u: np.ndarray) -> StructuralModel:
        """A copy of the model with its anchors at :meth:`targets` (u) (and its rest lengths
        :meth:`rest_lengths` (u) with the length control)."""
        m = copy.copy(self.model)
        m.support_targets = self.targets(u)
        if LENGTH in self.controls:
            m.rest_lengths = self.rest_lengths(u)
        return m

    def _set_rest(self, u: np.ndarray) -> None:
        """The rod system's rest lengths, bending weights W (the sum of the rest lengths of the elements
        at a vertex, that of the first element at a clamp) and stress factors for the length controls of u."""
        l0 = self.rest_lengths(u)
        if self._rest is not None and np.array_equal(self._rest, l0):
            return
        self.sysm = self._system(l0)
        self._rest = l0
        self._stress_setup()

    def _system(self, l0: np.ndarray) -> RodSystem:
        """The rod system with the model's element rest lengths l0 (E,) (a shallow copy)."""
        sysm = copy.copy(self.sysm)
        ev = sysm.elem_vertex
        ok = ev >= 0
        W = np.bincount(ev[ok], np.broadcast_to(l0[:, None], ev.shape)[ok], len(sysm.th) + len(sysm.cn0))
        nt = len(sysm.th)
        sysm.l0 = l0[sysm.elem]
        sysm.tW, sysm.cW = W[:nt], W[nt:]
        sysm.tw = sysm.tEI / sysm.tW
        if len(sysm.cn0):
            sysm.cw = sysm.cEI / sysm.cW
        return sysm

    def erect(self, u: np.ndarray, *, stability: bool = False,
              start: np.ndarray | None = None) -> ErectedShape:
        """The equilibrium for the moves u, from ``start`` (default: the last equilibrium reached)."""
        self._set_rest(u)
        x0 = self._predict(u) if start is None else start
        e = relax(self.moved(u), self.loads, self_weight=self.self_weight, start=x0,
                  include_bracing=self.include_bracing, rtol=self.rtol, atol=self.atol, stability=stability,
                  torsion=False, term=self.term)
        if not e.converged and x0 is not None:  # from the model's own geometry, in a few support steps
            e = relax(self.moved(u), self.loads, self_weight=self.self_weight,
                      include_bracing=self.include_bracing, steps=4, rtol=self.rtol, atol=self.atol,
                      stability=stability, torsion=False, term=self.term)
        self.evaluations += 1
        self.newton_iterations += e.newton_iterations
        if e.converged:
            self._last = (np.asarray(u, dtype=float).ravel().copy(), e.nodes, None)
        return e

    def _predict(self, u: np.ndarray) -> np.ndarray | None:
        """The start of the erection at u: the accepted equilibrium moved by the tangent
        dx_F = -H_FF⁻¹ (H_FS dx_S + ΔR_F) of the anchors' move (and ΔR, the change of the residual there
        with the rest lengths), with the factorisation of its adjoint solve, when that is at hand. The rod
        system is that of u (:meth:`_set_rest`)."""
        t = self._tangent
        if t is None or self._x is None:
            return self._x
        du = np.asarray(u, dtype=float).ravel() - t[0]
        dxs = self.B @ du
        lu, inv = t[3]
        b = -(t[2] @ dxs)
        dl = self.L @ du
        if np.any(dl):
            x = t[1]
            dR = self.sysm.gradient(x)[0] - self._system(self._rest - dl).gradient(x)[0]
            el, w = self.model.elements, self._weight * dl  # the self-weight: ½ ρ g A Δl0 at both ends
            dR[:, 2] += np.bincount(el[:, 0], w, len(x)) + np.bincount(el[:, 1], w, len(x))
            b -= dR.ravel()[self.free]
        if inv is None:
            dxf = lu.solve(b)
        else:
            dxf = np.empty_like(b)
            dxf[inv] = lu.solve(b[inv])
        dx = dxs.copy()
        dx[self.free] = dxf
        return self._x + dx.reshape(-1, 3)

    def accept(self, u: np.ndarray) -> None:
        """Make the equilibrium at u (the last one erected there) the start of the next erections."""
        u = np.asarray(u, dtype=float).ravel()
        if self._last is not None and np.array_equal(self._last[0], u):
            self._x, self._tangent = self._last[1], self._last[2]

    def deviation(self, x: np.ndarray) -> np.ndarray:
        """(n,) float, m — distance of every node to the target (0 at nodes no bar touches)."""
        return np.sqrt(_distances(self.target, x, self.used)[1])

    def norm(self, s: np.ndarray) -> float:
        """F of the squared distances s (n,), m² (before the scaling)."""
        ref = max(float(s.max()), 1e-300)
        return ref * float(np.mean((s[self.used] / ref) ** self.k)) ** (1.0 / self.k)

    def _stress_setup(self) -> None:
        """Per rod element: E/l0 (axial stress per unit of stretch) and the two end vertex slots; per slot
        2 E v / W (bending stress per unit of |kb|)."""
        sysm, model = self.sysm, self.model
        _, _, _, v, _ = model.element_sections()
        E = model.material.E
        self._ends = sysm.elem_vertex[sysm.elem]  # (e, 2) slot of each end, -1: no moment there
        nslot = len(sysm.th) + len(sysm.cn0)
        slot_v = np.zeros(nslot)
        for r, e in enumerate(sysm.elem):
            for sl in self._ends[r]:
                if sl >= 0:
                    slot_v[sl] = v[e]
        self._kb_stress = 2.0 * E * slot_v / np.concatenate([sysm.tW, sysm.cW])
        self._ax_stress = E / sysm.l0

    def stress_penalty(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """P = weight Σ_ends max(0, σ / limit - 1)² over both ends of every element and its gradient
        (n, 3), σ = |N| / A + M v / I the stress of relax's result (0 without ``stress_limit``)."""
        self._penalty_l0 = np.zeros(len(self.l0))  # ∂P/∂(rest lengths) (E,), for the length controls
        if self.stress_limit is None:
            return 0.0, np.zeros_like(x)
        sysm, lim = self.sysm, self.stress_limit
        d = x[sysm.eq] - x[sysm.ep]
        ln = np.sqrt(np.einsum("ij,ij->i", d, d))
        sa = self._ax_stress * (ln - sysm.l0)  # signed axial stress
        parts = [(x[sysm.ti] - x[sysm.th], x[sysm.tj] - x[sysm.ti])]
        if len(sysm.cn0):
            e1 = x[sysm.cn1] - x[sysm.cn0]
            parts.append((np.broadcast_to(sysm.ct, e1.shape), e1))
        grads = [bend_terms(e0, e1, np.ones(len(e0))) for e0, e1 in parts]  # d|kb|²/de0, /de1, kb
        kb2 = np.concatenate([np.einsum("ij,ij->i", g[2], g[2]) for g in grads])
        kbn = np.sqrt(kb2)
        sb = np.where(self._ends >= 0, (self._kb_stress * kbn)[np.maximum(self._ends, 0)], 0.0)  # (e, 2)
        sig = np.abs(sa)[:, None] + sb
        h = np.maximum(sig / lim - 1.0, 0.0)
        P = self.stress_weight * float(np.sum(h * h))
        g = np.zeros_like(x)
        if P == 0.0:
            return P, g
        c = 2.0 * self.stress_weight * h / lim  # dP/dσ per element end
        ca = c.sum(axis=1) * np.sign(sa) * self._ax_stress  # dP/dl per element
        fa = (ca / ln)[:, None] * d
        np.add.at(g, sysm.eq, fa)
        np.add.at(g, sysm.ep, -fa)
        cb = np.zeros(len(kbn))
        np.add.at(cb, self._ends[self._ends >= 0], c[self._ends >= 0])
        cb = np.where(kbn > 0, cb * self._kb_stress / (2.0 * np.maximum(kbn, 1e-300)), 0.0)  # dP/d|kb|²
        nt = len(sysm.th)
        dE0, dE1, _ = grads[0]
        w = cb[:nt, None]
        np.add.at(g, sysm.th, -w * dE0)
        np.add.at(g, sysm.ti, w * (dE0 - dE1))
        np.add.at(g, sysm.tj, w * dE1)
        if len(sysm.cn0):
            w = cb[nt:, None]
            np.add.at(g, sysm.cn1, w * grads[1][1])
            np.add.at(g, sysm.cn0, -w * grads[1][1])
        if LENGTH in self.controls:  # σ_a = E (l / l0 - 1), σ_b = 2 E v |kb| / W: ∂/∂l0 and ∂/∂W = -σ_b / W
            E = self.model.material.E
            np.add.at(self._penalty_l0, sysm.elem, c.sum(axis=1) * np.sign(sa) * (-E * ln / sysm.l0 ** 2))
            W = np.concatenate([sysm.tW, sysm.cW])
            dW = np.zeros(len(W))
            at = self._ends >= 0
            np.add.at(dW, self._ends[at], -(c * sb)[at] / W[self._ends[at]])
            self._penalty_l0 += self._slots_to_elements(dW)
        return P, g

    def _slots_to_elements(self, dW: np.ndarray) -> np.ndarray:
        """(E,) float: a derivative by the vertices' weights W (t + c,) carried to the model elements' rest
        lengths (each W is the sum of the rest lengths of the elements at its vertex)."""
        ev = self.sysm.elem_vertex
        return np.where(ev >= 0, dW[np.maximum(ev, 0)], 0.0).sum(axis=1)

    def _rest_gradient(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """(E,) float: dF/d(rest lengths) = ∂P/∂l0 - λᵀ ∂R/∂l0 (the adjoint λ (n, 3), zero at the fixed
        coordinates), R = ∇E - f: the axial force N = EA (l - l0) / l0 (∂N/∂l0 = -EA l / l0²), the bending
        terms (∝ 1 / W), the self-weight (½ ρ g A l0 at both ends of an element)."""
        sysm = self.sysm
        d = x[sysm.eq] - x[sysm.ep]
        ln = np.sqrt(np.einsum("ij,ij->i", d, d))
        dN = -sysm.EA * ln / sysm.l0 ** 2
        out = np.zeros(len(self.l0))
        np.add.at(out, sysm.elem, dN * np.einsum("ij,ij->i", lam[sysm.eq] - lam[sysm.ep], d) / ln)
        dE0, dE1, _ = bend_terms(x[sysm.ti] - x[sysm.th], x[sysm.tj] - x[sysm.ti], sysm.tw)
        Gt = (np.einsum("ij,ij->i", lam[sysm.th], -dE0) + np.einsum("ij,ij->i", lam[sysm.ti], dE0 - dE1)
              + np.einsum("ij,ij->i", lam[sysm.tj], dE1))
        dW = [-Gt / sysm.tW]
        if len(sysm.cn0):
            e1 = x[sysm.cn1] - x[sysm.cn0]
            _, c1, _ = bend_terms(np.broadcast_to(sysm.ct, e1.shape), e1, sysm.cw)
            dW.append(-np.einsum("ij,ij->i", lam[sysm.cn1] - lam[sysm.cn0], c1) / sysm.cW)
        out += self._slots_to_elements(np.concatenate(dW))
        el = self.model.elements
        out += self._weight * (lam[el[:, 0], 2] + lam[el[:, 1], 2])
        return self._penalty_l0 - out

    def value_and_gradient(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """F(u) / scale + stress_penalty and its gradient (adjoint of the equilibrium); ConvergenceError if
        the grid cannot be erected at u or its equilibrium there is not stable (the tangent stiffness not
        positive definite: the grid would not stay in that shape)."""
        u = np.asarray(u, dtype=float).ravel()
        key = u.tobytes()
        if key in self._cache:
            return self._cache[key]
        self._set_rest(u)
        e = self.erect(u)
        if not e.converged:
            raise ConvergenceError(f"the grid could not be erected with the anchors moved by up to "
                                   f"{np.abs(u).max():.3f} m ({e.message}): lower the bound")
        x = e.nodes
        r, s = _distances(self.target, x, self.used)
        ref = max(float(s.max()), 1e-300)
        q = s[self.used] / ref
        M = float(np.mean(q ** self.k))
        F = ref * M ** (1.0 / self.k)
        # dF/ds_i = (1/n) q_i^(k-1) M^(1/k - 1); ds_i/dx_i = 2 r_i
        dFds = np.zeros(len(s))
        dFds[self.used] = q ** (self.k - 1.0) * M ** (1.0 / self.k - 1.0) / self.used.sum() if M > 0 else 0.0
        P, dPdx = self.stress_penalty(x)
        F = F / self.scale + P
        dFdx = (2.0 * dFds[:, None] * r / self.scale + dPdx).ravel()
        H = self.sysm.hessian(x)
        free = self.free
        Hf = H[free]
        try:
            groups = (np.arange(3 * self.model.n_nodes) // 3)[free]
            lam = self.solver.solve(Hf[:, free], dFdx[free], groups=groups)
        except RuntimeError:
            raise ConvergenceError("the tangent stiffness of the erected grid is singular (a mechanism): "
                                   "hold or prune the loose parts before matching the shape") from None
        if not _positive_definite(self.solver.last, Hf[:, free]):
            raise ConvergenceError(f"the equilibrium with the anchors moved by up to {np.abs(u).max():.3f} m "
                                   "is not stable")
        if self._last is not None and self._last[1] is x:
            self._last = (self._last[0], x, (u.copy(), x, Hf, self.solver.last))
        grad_x = dFdx.copy()
        grad_x[free] = 0.0
        grad_x -= Hf.T @ lam  # H_SF λ (and H_FF λ on the free rows, dropped next by B)
        grad = self.B.T @ grad_x
        if LENGTH in self.controls:
            full = np.zeros(3 * self.model.n_nodes)
            full[free] = lam
            grad = grad + self.L.T @ self._rest_gradient(x, full.reshape(-1, 3))
        out = (F, grad)
        self._cache = {key: out}
        return out


@dataclass
class MatchResult:
    """Outcome of :func:`match_shape`.

    Attributes:
        model: the model with its anchors moved (``support_targets`` = ``targets``).
        targets_before, targets: (s, 3) float, m — anchor points before and after.
        controls: the control names; moves: (s, len(controls)) float, m — the move of each anchor along
            them; frames: (s, 3, 3) rows along / across / up per anchor; at_bound: (s, len(controls)) bool —
            moves that ended on the bound (the shape wanted more).
        bound: (len(controls),) float, m — the largest move allowed per control.
        before, after: ErectedShape — the erection with the anchors before and after.
        deviation_before, deviation_after: (n,) float, m — distance of each node to the target (0 at
            nodes no bar touches; ``measured`` marks the nodes that count).
        measured: (n,) bool.
        iterations: optimiser iterations; evaluations: erections (each one adjoint solve);
        newton_iterations: Newton steps of all the erections; wall_time: s.
        success: the optimiser stopped on its tolerance (not on the iteration limit); message: its words.
        rest_lengths_before, rest_lengths: (E,) float, m — the elements' rest lengths before and after
            (they differ with the :data:`LENGTH` control only); segments: per anchor, :func:`end_segments`
            (empty without that control).
    """

    model: StructuralModel
    targets_before: np.ndarray
    targets: np.ndarray
    controls: tuple
    moves: np.ndarray
    frames: np.ndarray
    at_bound: np.ndarray
    bound: np.ndarray
    before: ErectedShape
    after: ErectedShape
    deviation_before: np.ndarray
    deviation_after: np.ndarray
    measured: np.ndarray
    iterations: int
    evaluations: int
    newton_iterations: int
    wall_time: float
    success: bool
    message: str
    rest_lengths_before: np.ndarray | None = None
    rest_lengths: np.ndarray | None = None
    segments: list | None = None

    @property
    def deviation_max_before(self) -> float:
        return float(self.deviation_before[self.measured].max())

    @property
    def deviation_max_after(self) -> float:
        return float(self.deviation_after[self.measured].max())

    @property
    def deviation_mean_before(self) -> float:
        return float(self.deviation_before[self.measured].mean())

    @property
    def deviation_mean_after(self) -> float:
        return float(self.deviation_after[self.measured].mean())

    @property
    def stress_max_before(self) -> float:
        return self.before.stress_max

    @property
    def stress_max_after(self) -> float:
        return self.after.stress_max

    @property
    def move_max(self) -> float:
        """Largest anchor displacement, m."""
        return float(np.linalg.norm(self.targets - self.targets_before, axis=1).max())

    def length_changes(self) -> np.ndarray:
        """(s,) float, m: the change of each anchor's bar end beyond its last crossing (0 without the
        :data:`LENGTH` control)."""
        if LENGTH not in self.controls:
            return np.zeros(len(self.targets))
        return self.moves[:, self.controls.index(LENGTH)].copy()

    def bar_lengths(self) -> list[dict]:
        """One row per bar whose length changed (the :data:`LENGTH` control): its name, its rest length
        before and after and the change, m (the cutting list's length of that bar changes by as much)."""
        if not self.segments or self.rest_lengths is None:
            return []
        model = self.model
        starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
        rows = []
        for k in sorted({seg[0] for seg in self.segments if len(seg[2])}):
            ids = np.arange(starts[k], starts[k + 1])
            before, after = float(self.rest_lengths_before[ids].sum()), float(self.rest_lengths[ids].sum())
            if after != before:
                name = model.names[k] if model.names else f"member {k}"
                rows.append({"bar": name, "length_before": before, "length": after, "change": after - before})
        return rows

    def remaining(self, fraction: float = 0.5) -> dict:
        """Where the deviation that remains sits: the worst node ``node``, its position ``at`` (3,) m and
        deviation ``max`` m; ``nodes``: the nodes whose deviation is above ``fraction`` of the largest,
        ``share``: their fraction of the measured nodes; ``anchors_at_bound``: anchors with a move on its
        bound (the shape asks for more than the bound allows there)."""
        d = np.where(self.measured, self.deviation_after, -1.0)
        worst = int(np.argmax(d))
        hot = np.nonzero(d > fraction * d[worst])[0]
        return {"node": worst, "at": self.after.nodes[worst].copy(), "max": float(d[worst]), "nodes": hot,
                "share": len(hot) / max(int(self.measured.sum()), 1),
                "anchors_at_bound": np.nonzero(self.at_bound.any(axis=1))[0]}

    def summary(self, timing: bool = True) -> str:
        """Two lines: deviation from the target, moves, stress, iterations (and the time with ``timing``), and
        where the deviation that remains sits."""
        r = self.remaining()
        mm = 1e3
        line = (f"deviation from the target max {self.deviation_max_before * mm:.1f} -> "
                f"{self.deviation_max_after * mm:.1f} mm, mean {self.deviation_mean_before * mm:.1f} -> "
                f"{self.deviation_mean_after * mm:.1f} mm; anchors "
                f"moved by up to {self.move_max * 1e3:.0f} mm ({len(r['anchors_at_bound'])} of "
                f"{len(self.targets)} on the bound); erection stress max {self.stress_max_before / 1e6:.1f} "
                f"-> "
                f"{self.stress_max_after / 1e6:.1f} MPa; {self.iterations} iterations, {self.evaluations} "
                f"erections" + (f", {self.wall_time:.1f} s" if timing else ""))
        dl = self.length_changes()
        if LENGTH in self.controls:
            rows = self.bar_lengths()
            line += (f"; bar ends beyond the last crossing changed by up to {np.abs(dl).max() * 1e3:.0f} mm "
                     f"({len(rows)} bars, total length {sum(r['change'] for r in rows) * 1e3:+.0f} mm)")
        where = (f"the largest remaining deviation, {r['max'] * 1e3:.1f} mm, is at node {r['node']} "
                 f"({', '.join(f'{c:.2f}' for c in r['at'])}) m; {100 * r['share']:.1f} % of the nodes are "
                 f"above "
                 f"half of it")
        return line + "\n" + where

    def report_rows(self) -> list[tuple[str, str]]:
        """(quantity, value) rows of the report's section: the deviation before / after (max, mean), the
        control moves, the bar length changes, the erection stress change, the optimiser's work (no time:
        the report is the same bytes for the same design) and where the deviation remains and why it is
        not reached there."""
        mm, r = 1e3, self.remaining()
        m = self.measured
        rows = [("deviation from the design surface, max", f"{self.deviation_max_before * mm:.1f} -> "
                 f"{self.deviation_max_after * mm:.1f} mm"),
                ("deviation from the design surface, mean", f"{self.deviation_mean_before * mm:.1f} -> "
                 f"{self.deviation_mean_after * mm:.1f} mm")]
        move = np.linalg.norm(self.targets - self.targets_before, axis=1)
        per = ", ".join(f"{c} max {np.abs(self.moves[:, j]).max() * mm:.0f} mm" for j, c in enumerate(self.controls)
                        if c != LENGTH)
        rows.append(("anchor moves (anchors.csv)", f"max {move.max() * mm:.0f} mm, mean {move.mean() * mm:.0f} mm "
                     f"({per}); {len(r['anchors_at_bound'])} of {len(move)} anchors on the bound"))
        if LENGTH in self.controls:
            dl, bars = self.length_changes(), self.bar_lengths()
            rows.append(("bar ends beyond the last crossing (bar_lengths.csv)",
                         f"changed by up to {np.abs(dl).max() * mm:.0f} mm (mean {np.abs(dl).mean() * mm:.0f} mm); "
                         f"{len(bars)} bars cut to new lengths, total {sum(b['change'] for b in bars) * mm:+.0f} mm"))
        b, a = self.stress_max_before, self.stress_max_after
        rows.append(("largest erection stress", f"{b / 1e6:.1f} -> {a / 1e6:.1f} MPa ({100 * (a / b - 1):+.1f} %)"))
        rows.append(("optimiser", f"{self.iterations} iterations, {self.evaluations} erections; "
                     + ("converged" if self.success else f"stopped: {self.message}")))
        # where it remains: the nodes nearer the anchors than the median distance against the farther half
        near = np.linalg.norm(self.after.nodes[:, None, :2] - self.targets[None, :, :2], axis=2).min(axis=1)
        cut = float(np.median(near[m]))
        inner, outer = m & (near > cut), m & (near <= cut)
        rows.append(("where the deviation remains",
                     f"largest {r['max'] * mm:.1f} mm at node {r['node']} ({', '.join(f'{c:.2f}' for c in r['at'])}) "
                     f"m, {near[r['node']]:.2f} m from the nearest anchor; mean {self.deviation_after[outer].mean() * mm:.1f} "
                     f"mm on the half of the nodes nearer the anchors than {cut:.2f} m, "
                     f"{self.deviation_after[inner].mean() * mm:.1f} mm on the farther half"))
        why = []
        if len(r["anchors_at_bound"]):
            why.append(f"{len(r['anchors_at_bound'])} anchors want more than the bound")
        if a >= 0.99 * b:
            why.append("the erection stress limit (held at its value before) holds the moves back")
        if not self.success:
            why.append("the optimiser stopped on its iteration limit")
        rows.append(("why it is not reached",
                     "the design surface is not an equilibrium shape of this grid with its anchors within the "
                     "bounds" + (": " + "; ".join(why) if why else "") + "; the anchors reach the interior only "
                     "through the bars' bending"))
        return rows

    def anchors_table(self) -> list[dict]:
        """One row per anchor: node, x y z before and after (m), the moves along the controls (m)."""
        rows = []
        for j, node in enumerate(self.model.supports):
            row = {"anchor": j, "node": int(node)}
            row |= {f"{c}_before": float(v) for c, v in zip("xyz", self.targets_before[j])}
            row |= {c: float(v) for c, v in zip("xyz", self.targets[j])}
            row |= {f"move_{c}": float(v) for c, v in zip(self.controls, self.moves[j])}
            if self.segments:
                k, end, ids = self.segments[j]
                row["bar"] = (self.model.names[k] if self.model.names else f"member {k}") if k >= 0 else ""
                row["bar_end"] = ("end" if end else "start") if k >= 0 else ""
                row["end_length_before"] = float(self.rest_lengths_before[ids].sum())
                row["end_length"] = float(self.rest_lengths[ids].sum())
            row["at_bound"] = bool(self.at_bound[j].any())
            rows.append(row)
        return rows


def _bounds(bound, controls) -> np.ndarray:
    if isinstance(bound, Mapping):
        extra = set(bound) - set(controls)
        if extra:
            raise InputError(f"bound names {sorted(extra)} that are not among the controls {controls}")
        b = np.array([float(bound.get(c, 0.3)) for c in controls])
    else:
        b = np.broadcast_to(np.asarray(bound, dtype=float), (len(controls),)).copy()
    if not np.all(np.isfinite(b)) or np.any(b <= 0):
        raise InputError(f"bound {bound!r} must be > 0 m (the largest move of an anchor per control)")
    return b


def match_shape(model: StructuralModel, target: Any, controls: Sequence[str] = CONTROLS, *,
                bound: float | Mapping[str, float] = 0.3, erected: ErectedShape | None = None,
                self_weight: bool = True, loads: np.ndarray | None = None, include_bracing: bool = False,
                power: float = 8.0, max_iterations: int = 100, tol: float = 1e-10, rtol: float = 1e-10,
                frames: np.ndarray | None = None, term: str = "short",
                stress_limit: float | str | None = "before", stress_weight: float = 10.0,
                progress: Callable[[int, float], None] | None = None) -> MatchResult:
    """Move the anchors (within ``bound``) so that the erected grid lies closest to ``target``.

    Args:
        model: the structural model (its ``support_targets`` are the anchors to start from).
        target: the design Surface (distance = to the closest point), or (n, 3) float target points, m.
        controls: the anchor moves allowed, a subset of ``("along", "across", "height", "length")``: along
            the outline, across it (horizontal), the height, and the rest length of the bar end beyond its
            last crossing (:func:`end_segments`; the bar is cut that much longer there).
        bound: the largest move per control, m: a number, or {control: m} (missing ones 0.3 m).
        erected: the erection of ``model`` with these loads, if already computed (saves one erection).
        self_weight, loads, include_bracing: as for relax (the erection the match is made for).
        power: the norm of the distances (2: RMS; 8: between RMS and the largest).
        max_iterations: L-BFGS-B iterations; tol: its relative tolerance on the objective.
        rtol: equilibrium tolerance of every erection.
        frames: (s, 3, 3) along / across / up per anchor (default :func:`anchor_frames`).
        term: the allowable stress of the utilisations (relax's ``term``).
        stress_limit: Pa, the largest stress the moves may bring an element to (a penalty, see
            ShapeMatch.stress_penalty): ``"before"`` (default): the largest erection stress before the match,
            so that it does not rise; None: no limit.
        stress_weight: weight of that penalty against the deviation (F / F_before).
        progress: callable(iteration, objective) after every optimiser iteration (objective: F / F_before).

    Returns:
        MatchResult (before/after shapes and deviations, anchors, moves, stresses, time).
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    problem = ShapeMatch(model, target, controls=controls, frames=frames, self_weight=self_weight,
                         loads=loads, include_bracing=include_bracing, power=power, rtol=rtol, term=term,
                         start=None if erected is None else erected.nodes, stress_weight=stress_weight)
    b = _bounds(bound, problem.controls)
    if int(max_iterations) < 1:
        raise InputError(f"max_iterations {max_iterations} must be >= 1")
    s = len(model.supports)
    before = erected
    if before is None or not before.converged:
        before = relax(model, loads, self_weight=self_weight, include_bracing=include_bracing, term=term,
                       torsion=False)
        if not before.converged:
            raise ConvergenceError(f"the grid could not be erected before matching: {before.message}")
    problem._x = before.nodes
    if isinstance(stress_limit, str):
        if stress_limit != "before":
            raise InputError(f"stress_limit {stress_limit!r} must be a stress in Pa, 'before' or None")
        stress_limit = before.stress_max
    if stress_limit is not None and not (math.isfinite(stress_limit) and stress_limit > 0):
        raise InputError(f"stress_limit {stress_limit!r} must be > 0 Pa, 'before' or None")
    problem.stress_limit = None if stress_limit is None else float(stress_limit)
    lim = np.tile(b, s) / STEP  # the optimiser works on v = u / STEP
    lim[problem.lengthless] = 0.0  # a support with no bar end beyond a crossing: no length to change
    problem.scale = max(problem.norm(_distances(problem.target, before.nodes, problem.used)[1]), 1e-300)
    u0 = np.zeros(problem.size)
    try:
        F0, _ = problem.value_and_gradient(u0)
    except ConvergenceError as exc:
        raise ConvergenceError(f"the erected grid cannot be matched: {exc} before any move (check the "
                               "erection and the supports)") from None
    problem.accept(u0)
    best, values, iters = {"u": u0, "F": F0}, {u0.tobytes(): F0}, [0]

    def fun(v):
        u = v * STEP
        try:
            F, g = problem.value_and_gradient(u)
        except ConvergenceError:  # no stable equilibrium there: a wall that leads back to the accepted moves
            d = (u - best["u"]) / STEP
            return 10.0 * max(best["F"], 1.0) + float(d @ d), 2.0 * d
        values[u.tobytes()] = F
        return F, g * STEP

    def callback(vk):
        iters[0] += 1
        u = vk * STEP
        F = values.get(u.tobytes())
        if F is not None and F <= best["F"]:
            best.update(u=u.copy(), F=F)
            problem.accept(u)
        if progress is not None:
            progress(iters[0], best["F"])

    res = minimize(fun, u0, jac=True, method="L-BFGS-B", bounds=list(zip(-lim, lim)), callback=callback,
                   options={"maxiter": int(max_iterations), "ftol": tol, "gtol": tol})
    u, message = best["u"], str(res.message)
    problem.accept(u)
    start = problem._x
    after = problem.erect(u, stability=True)
    size = float(np.ptp(start, axis=0).max())
    if not (after.converged and after.stable is not False
            and np.abs(after.nodes - start).max() <= 1e-6 * size):
        # relax found that equilibrium neutral or moved off it: keep the anchors where they were
        message += "; the matched equilibrium did not hold (relax's stability check): anchors not moved"
        u, after = u0, before
    moves = u.reshape(s, len(problem.controls))
    return MatchResult(
        model=problem.moved(u), targets_before=problem.p0.copy(), targets=problem.targets(u),
        controls=problem.controls, moves=moves, frames=problem.frames,
        at_bound=np.abs(moves) >= b[None, :] * (1 - 1e-6), bound=b, before=before, after=after,
        deviation_before=problem.deviation(before.nodes), deviation_after=problem.deviation(after.nodes),
        measured=problem.used, iterations=int(res.nit), evaluations=problem.evaluations,
        newton_iterations=problem.newton_iterations, wall_time=time.perf_counter() - t0,
        success=bool(res.success) and "ITERATIONS" not in str(res.message).upper(), message=message,
        rest_lengths_before=problem.l0.copy(), rest_lengths=problem.rest_lengths(u),
        segments=problem.segments or None)

