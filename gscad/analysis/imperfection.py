"""Imperfections in the nonlinear check: the critical buckling mode as an initial imperfection, and the load
factor at the first limit point of the imperfect structure.

What is solved (EN 1993-1-1 5.3.2(11): the elastic critical mode as the shape of the imperfection, as GSA
users do; amplitude span/300 by default, research/analysis.md §6), all in the rod model of the nonlinear
response (3-DOF rods, bracing fitted as in gscad.analysis.checks.nonlinear_response, supports at the erected
positions), from its equilibrium x0 under the erected state's loads G:

- the critical mode (:func:`critical_mode`): the linearised buckling of the rod model about x0 under the
  combination's increment ΔF, (K_T + λ dK) φ = 0, K_T the exact Hessian at x0 and dK = d K_T / dλ along the
  linear path (u = K_T⁻¹ ΔF; dK by central differences of two exact Hessians at x0 ± h u). The rod model's
  own mode, not the frame's (gscad.analysis.frame.buckling): the frame's crossings sit on two eccentric
  layers and its braces are pinned, so its mode put onto the rods' shared nodes stretches bars (strains of
  2e-4 per mm of amplitude on the demo), which as an imperfection would be a load, not a shape. The frame's
  factor is the one of the checks; this one is reported beside it;
- the imperfection w0 (n, 3), m: that mode scaled so that its largest node displacement is the amplitude
  (:func:`scaled_mode`);
- it enters as **equivalent imperfection loads** proportional to the load factor, λ b with b = -dK w0: the
  forces of the increment's axial forces and moments acting on the imperfect geometry (the geometric
  stiffness of ΔF times w0: EN 1993-1-1 5.3.2(7) and Fig. 5.4 replace a bow imperfection e0 by the forces
  8 N e0 / L² of its axial force N in the same way). The imperfect structure is then the erected one (same geometry and erection stresses at λ = 0: the
  imperfection is stress-free, as a built one is) loaded by G + λ (ΔF + b) (:func:`imperfection_loads`).
  To first order this is the stress-free imperfect geometry: (K_T + λ dK) u = -λ dK w0 gives the total
  displacement w0 + u = w0 / (1 - λ/λ_cr) along a mode-shaped w0 (Perry/Ayrton; tests/analysis/
  test_imperfection.py checks it on a pin-ended column). A geometry-holding load g(x0 + w0) - g(x0) instead
  would press the imperfection in at λ = 0 (on the demo, 30 mm of the frame's mode held so has no stable
  equilibrium before any load);
  a stress-free curved bar needs the natural curvature of the 4-DOF rods, which (rest_shape="start") would
  drop the erection prestress. The sign of a shell's mode matters (inward and outward dimples differ), so
  both signs are solved and the lower limit is kept (:func:`imperfect_limit`; the pipeline solves them in its
  two processes);
- the first limit point (:func:`limit_point`): load control from x0, a tangent predictor on the last
  factorisation, chord corrector steps while they contract, Newton steps with the exact Hessian otherwise; an
  equilibrium is accepted when its tangent stiffness is positive definite (no negative pivot in its LDLᵀ
  factors, the test of gscad.analysis.stability). A step that finds no stable equilibrium is halved; when it
  is below ``rtol`` λ the limit point is bracketed and ``factor`` is its stable end (a lower bound within
  rtol: an unstable equilibrium found before the fold counts as beyond it, on the safe side). The steps
  double after a success and, once the tangent softens, stay below 0.6 of the distance to where the square
  of its smallest eigenvalue (inverse iteration on the factors) extrapolates to zero: next to a fold it goes
  as λ_limit - λ, so the path closes in on the fold with few refused steps. Up to ``cap``
  (the linear factor of the checks): none below it is reported as such. Load control cannot tell a fold from
  a path that turns very steep without one (an imperfect column close to its Euler load, which the elastica
  carries past it): such a path ends the search too, at a limit below the true one (the safe side).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape
from gscad.errors import ConvergenceError, InputError

__all__ = ["LimitPoint", "imperfection_amplitude", "scaled_mode", "critical_mode", "imperfection_loads",
           "limit_point", "imperfect_limit"]

#: residual tolerance of an equilibrium: max(RTOL x the largest nodal force, ATOL), as relax
RTOL, ATOL = 1e-7, 1e-6
#: corrector budget per load step: chord steps (the last factorisation) and Newton steps (a new Hessian)
CHORDS, NEWTONS = 25, 3
#: a chord step is kept while it divides the residual by at least this; a Newton step that multiplies it by
#: more than GROWTH ends the corrector (no equilibrium near)
CONTRACTION, GROWTH = 0.5, 4.0
#: a load step is refused when its corrector moves the nodes further than this times its predictor did
JUMP = 1.0
#: next to a fold the smallest eigenvalue μ of the tangent goes as √(λ_limit - λ): the step is at most this
#: share of the distance to where μ² extrapolates to zero (from the last two stable states)
FOLD_SHARE = 0.6
#: inverse-iteration solves per estimate of μ (from the previous state's vector)
INVERSE_STEPS = 6

def imperfection_amplitude(spec, span: float, where: str = "analysis.imperfection") -> float:
    """The amplitude, m, of ``spec`` (``[analysis] imperfection``): "span/N" (N > 0) of ``span`` (m), a length
    in m (>= 0), or 0 (none). InputError that says what to write for anything else (gscad.config.imperfection_spec)."""
    from gscad.config import imperfection_spec

    kind, value = imperfection_spec(spec, where)
    if kind == "m":
        return value
    if not (math.isfinite(span) and span > 0):
        raise InputError(f"{where} = {spec!r}: the span {span!r} m must be > 0")
    return float(span) / value


def scaled_mode(mode: np.ndarray, amplitude: float) -> np.ndarray:
    """(n, 3) the mode (n, 3) scaled so that its largest node displacement |w0_i| is ``amplitude``, m."""
    mode = np.asarray(mode, dtype=float)
    big = float(np.linalg.norm(mode, axis=1).max()) if mode.size else 0.0
    if not big > 0:
        raise InputError("the buckling mode is zero: no imperfection can be scaled from it")
    return mode * (float(amplitude) / big)


@dataclass
class LimitPoint:
    """The first limit point of the imperfect structure under G + λ ΔF (:func:`limit_point`).

    Attributes:
        factor: λ at the first limit point (the stable end of its bracket, within ``rtol``); None when there
            is none below ``cap``.
        cap: the largest λ followed (the linear buckling factor in the pipeline).
        beyond: λ of the bracket's other end (no stable equilibrium found there); None with no limit point.
        amplitude: m, largest node displacement of the imperfection (0: the perfect structure); sign: +1 or
            -1, the sign of the mode.
        max_displacement: m, largest node displacement from the erected state at the last stable equilibrium
            (λ = factor, or cap; the imperfection itself not included); node: where.
        steps: load steps accepted; newton: Hessians factorised; chords: chord steps.
        combination: the combination's name and linear_factor its linear buckling factor of the checks (the
            frame's), set by imperfect_limit; mode_factor: the rod model's λ_cr of the mode (critical_mode).
        states: {λ: (n, 3) nodes} at the ``factors`` asked for (not in to_dict).
        message: what was found, in words.
    """

    factor: float | None
    cap: float
    beyond: float | None
    amplitude: float
    sign: int
    max_displacement: float
    node: int
    steps: int
    newton: int
    chords: int
    rtol: float
    message: str
    combination: str = ""
    linear_factor: float | None = None
    mode_factor: float | None = None
    states: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("states")
        return d


class _Path:
    """The 3-DOF rods of nonlinear_response under G + λ ΔF: residual, Hessian and its factorisation."""

    def __init__(self, model: StructuralModel, erected: ErectedShape, loads: np.ndarray, increment: np.ndarray):
        from gscad.analysis._rod import RodSystem
        from gscad.analysis.checks import fitted_model

        self.sysm = s = RodSystem.build(fitted_model(model, erected), include_bracing=True)
        used = np.zeros(s.n, dtype=bool)
        used[s.ep] = used[s.eq] = True
        self.fixed = s.fixed | ~used[:, None]
        self.free = ~self.fixed.ravel()
        self.base = np.asarray(loads, dtype=float)
        self.inc = np.where(self.fixed, 0.0, np.asarray(increment, dtype=float))
        self.order = None
        self.lu = None
        self.hessians = self.chords = 0

    def residual(self, x, lam):
        R = self.base + lam * self.inc - self.sysm.gradient(x)[0]
        R[self.fixed] = 0.0
        return R

    def tolerance(self, x, lam) -> float:
        _, N, _ = self.sysm.gradient(x)
        scale = max(float(np.abs(self.base + lam * self.inc).max()), float(np.abs(N).max()) if len(N) else 0.0)
        return max(RTOL * scale, ATOL)

    def factor(self, x) -> int | None:
        """Factorise the tangent at x (kept for the next solves); its number of negative pivots (None: the
        factorisation had to pivot, or K is singular, and says nothing)."""
        K = self.sysm.hessian(x)[self.free][:, self.free].tocsc()
        self.hessians += 1
        if self.order is None:
            lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
            self.order = np.argsort(lu.perm_c)  # K[order][:, order] is the ordered matrix (as relax._Solver)
        p = self.order
        try:
            self.lu = spla.splu(K[p][:, p].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                                options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular
            self.lu = None
            return None
        d = self.lu.U.diagonal()
        if not np.array_equal(self.lu.perm_r, np.arange(len(d))) or not np.all(np.isfinite(d)):
            return None
        return int(np.sum(d < 0))

    def smallest(self, v: np.ndarray | None) -> tuple[float, np.ndarray]:
        """(smallest eigenvalue μ of the factorised tangent, N/m, its vector (m,)) by inverse iteration from v
        (the previous vector; None: a seeded random one): a few solves on the factors."""
        p = self.order
        v = np.random.default_rng(0).standard_normal(len(p)) if v is None else v
        v = v / np.linalg.norm(v)
        for _ in range(INVERSE_STEPS):
            w = np.empty_like(v)
            w[p] = self.lu.solve(v[p])
            size = float(np.linalg.norm(w))
            v = w / size
        return 1.0 / size, v

    def solve(self, b: np.ndarray) -> np.ndarray:
        """(n, 3) K⁻¹ b of the last factorisation (b (n, 3), its fixed DOFs ignored)."""
        p = self.order
        y = np.zeros(len(p))
        y[p] = self.lu.solve(b.ravel()[self.free][p])
        out = np.zeros(self.fixed.size)
        out[self.free] = y
        return out.reshape(-1, 3)

    def correct(self, x, lam) -> tuple[np.ndarray, bool, int | None]:
        """Equilibrium at λ from x: chord steps on the last factorisation while they contract, then Newton
        steps (each a new factorisation). Returns (x, converged, negative pivots of the last Newton step's
        factors: None when it took none)."""
        tol = self.tolerance(x, lam)
        R = self.residual(x, lam)
        res = float(np.abs(R).max())
        newton = 0
        chords = 0
        neg = None
        while res > tol:
            if self.lu is None:
                return x, False, None
            xt = x + self.solve(R)
            Rt = self.residual(xt, lam)
            rt = float(np.abs(Rt).max())
            if math.isfinite(rt) and rt < CONTRACTION * res and chords < CHORDS:
                chords += 1
                self.chords += 1
                x, R, res = xt, Rt, rt
                continue
            if newton >= NEWTONS:
                return x, False, None
            newton += 1
            neg = self.factor(x)
            if neg is None:
                return x, False, None
            xt = x + self.solve(R)
            Rt = self.residual(xt, lam)
            rt = float(np.abs(Rt).max())
            if not (math.isfinite(rt) and rt < GROWTH * res):  # Newton diverges from here: no equilibrium near
                return x, False, None
            x, R, res = xt, Rt, rt
        return x, True, neg


def limit_point(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, increment: np.ndarray, *,
                cap: float, rtol: float = 2e-2, factors=(), first_step: float | None = None) -> LimitPoint:
    """The first limit point of g(x) = ``loads`` + λ ``increment`` for λ in [0, cap] (see the module
    docstring), from the equilibrium under ``loads`` next to the erected state.

    Args:
        model, erected: the model and its erection (3-DOF rods; InputError for an erection with torsion).
        loads: (n, 3) the loads the erected state carries, N (ErectedShape.external_loads).
        increment: (n, 3) the load increment λ multiplies, N (combination - loads, + imperfection_loads).
        cap: largest λ followed (> 0).
        rtol: the bracket of the limit point, relative to λ (and to cap near λ = 0).
        factors: λ at which the equilibrium is kept in ``states`` (the path stops at each).
        first_step: the first load step (default cap / 16).
    """
    if not (math.isfinite(cap) and cap > 0):
        raise InputError(f"cap {cap!r} must be a finite load factor > 0")
    if not 0 < rtol < 1:
        raise InputError(f"rtol {rtol!r} must be in (0, 1)")
    path = _start(model, erected, loads, increment)
    return _follow(path, path.x0, cap, rtol, factors, first_step, erected.nodes)


def _start(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, increment: np.ndarray) -> _Path:
    """The path of the rods under loads + λ increment, with its equilibrium x0 at λ = 0 (None: none found,
    or not stable) factorised."""
    if erected.torsion:
        raise InputError("the limit point is computed with the 3-DOF rods: this erection has torsion (4-DOF rods)")
    n = model.n_nodes
    for name, a in (("loads", loads), ("increment", increment)):
        if np.shape(a) != (n, 3) or not np.all(np.isfinite(a)):
            raise InputError(f"{name} must be a finite ({n}, 3) array of nodal forces in N")
    path = _Path(model, erected, loads, increment)
    x = erected.nodes
    ok = path.factor(x) is not None
    if ok:
        x, ok, _ = path.correct(x, 0.0)
    path.x0 = x if ok and path.factor(x) == 0 else None
    return path


def _follow(path: _Path, x, cap, rtol, factors, first_step, origin) -> LimitPoint:
    """Load control from the stable equilibrium x (factorised) at λ = 0 up to cap (limit_point)."""
    wanted = sorted(float(f) for f in factors if 0 <= f <= cap)
    lam, step, steps = 0.0, (cap / 16 if first_step is None else float(first_step)), 0
    states, beyond = {}, None
    if x is None:
        message, beyond, x = "no stable equilibrium under the erection's own loads", 0.0, origin
    else:
        if wanted and wanted[0] == 0.0:
            states[0.0] = x.copy()
        lowest = path.smallest(None)
        last = (0.0, lowest[0])  # (λ, smallest eigenvalue of the tangent) at the last stable state
        while lam < cap:
            target = min(lam + step, cap)
            nxt = next((f for f in wanted if lam < f), None)
            if nxt is not None and nxt <= target:
                target = nxt
            lu, x_prev = path.lu, x
            dx = (target - lam) * path.solve(path.inc)
            xt, ok, neg = path.correct(x + dx, target)
            # a corrector that moves further than the predictor has left the path (a jump over a fold to
            # another branch): the step is cut as when no equilibrium is found
            ok = ok and float(np.abs(xt - x - dx).max()) <= JUMP * float(np.abs(dx).max())
            # the stability test on the corrector's last Newton factors (a corrector step away), else on new ones
            if ok and (neg if neg is not None else path.factor(xt)) == 0:
                x, lam, steps = xt, target, steps + 1
                if target in wanted:
                    states[target] = x.copy()
                step *= 2.0
                lowest = path.smallest(lowest[1])
                if lowest[0] < last[1]:  # the tangent softens: not past the fold μ² extrapolates to 0
                    fold = lam + lowest[0] ** 2 * (lam - last[0]) / (last[1] ** 2 - lowest[0] ** 2)
                    step = min(step, max(FOLD_SHARE * (fold - lam), rtol * lam))
                last = (lam, lowest[0])
                continue
            path.lu, x = lu, x_prev  # back to the last stable state and its factorisation
            step = 0.5 * (target - lam)
            if step < rtol * max(lam, rtol * cap):
                beyond = target
                break
        message = (f"first limit point at λ = {lam:.4g} (no stable equilibrium at {beyond:.4g})"
                   if beyond is not None else f"no limit point below λ = {cap:.4g}")
    d = np.linalg.norm(x - origin, axis=1)
    return LimitPoint(factor=lam if beyond is not None else None, cap=float(cap), beyond=beyond, amplitude=0.0,
                      sign=1, max_displacement=float(d.max()), node=int(d.argmax()), steps=steps,
                      newton=path.hessians, chords=path.chords, rtol=float(rtol), message=message, states=states)


def _load_derivative(path: _Path) -> sp.csc_matrix:
    """dK = d K_T / dλ at x0 along the linear path u = K_T⁻¹ ΔF (free DOFs): central differences of two
    exact Hessians at x0 ± h u, h u at most 1e-5 m (the Hessian is smooth: the error is O(h²))."""
    u = path.solve(path.inc)
    h = 1e-5 / max(float(np.abs(u).max()), 1e-300)
    H = path.sysm.hessian
    f = path.free
    return ((H(path.x0 + h * u) - H(path.x0 - h * u)) / (2 * h))[f][:, f].tocsc()


def critical_mode(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, increment: np.ndarray,
                  path: _Path | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """(critical factor λ_cr, mode (n, 3) with largest node displacement 1, imperfection loads per unit mode
    (n, 3), N/m: -dK φ) of the linearised buckling of the rod model about its equilibrium under ``loads``
    (n, 3), N, for the increment ``increment`` (n, 3), N (see the module docstring).

    InputError when there is no stable equilibrium under ``loads`` or no positive factor."""
    path = _start(model, erected, loads, increment) if path is None else path
    if path.x0 is None:
        raise InputError("the rod model has no stable equilibrium under the erection's own loads: no buckling mode")
    dK = _load_derivative(path)
    p = path.order
    nf = dK.shape[0]

    def matvec(v):  # K_T⁻¹ (-dK) v: its largest positive eigenvalue is 1 / λ_cr
        y = np.zeros(nf)
        y[p] = path.lu.solve((-(dK @ v))[p])
        return y

    if nf < 5:
        raise InputError(f"the rod model has {nf} free degrees of freedom: too few for a buckling mode")
    op = spla.LinearOperator((nf, nf), matvec=matvec, dtype=float)
    v0 = np.random.default_rng(0).standard_normal(nf)  # seeded: the same mode every run
    try:
        mu, vec = spla.eigs(op, k=min(3, nf - 2), which="LR", tol=1e-10, v0=v0, ncv=min(20, nf - 1))
    except spla.ArpackNoConvergence as exc:
        raise ConvergenceError(f"the rod model's buckling eigen-solver did not converge ({exc})") from None
    k = int(np.argmax(mu.real))
    if not mu.real[k] > 0:
        raise InputError("the increment has no positive buckling factor in the rod model: no mode to imperfect with")
    phi = np.zeros(path.free.size)
    phi[path.free] = vec[:, k].real
    b = np.zeros(path.free.size)
    b[path.free] = -(dK @ vec[:, k].real)
    big = float(np.linalg.norm(phi.reshape(-1, 3), axis=1).max())
    return 1.0 / float(mu.real[k]), phi.reshape(-1, 3) / big, b.reshape(-1, 3) / big


def imperfection_loads(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, increment: np.ndarray,
                       w0: np.ndarray) -> np.ndarray:
    """(n, 3) b = -dK w0, N: the equivalent imperfection loads per unit load factor of the imperfection w0
    (n, 3), m (see the module docstring): the imperfect structure is loaded by ``loads`` + λ (``increment`` + b)."""
    path = _start(model, erected, loads, increment)
    if path.x0 is None:
        raise InputError("the rod model has no stable equilibrium under the erection's own loads")
    w = np.asarray(w0, dtype=float)
    if w.shape != (model.n_nodes, 3) or not np.all(np.isfinite(w)):
        raise InputError(f"w0 must be a finite ({model.n_nodes}, 3) array of node displacements in m")
    out = np.zeros(path.free.size)
    out[path.free] = -(_load_derivative(path) @ w.ravel()[path.free])
    return out.reshape(-1, 3)


def imperfect_limit(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, increment: np.ndarray,
                    amplitude: float, *, cap: float, rtol: float = 2e-2, executor=None, name: str = "",
                    linear_factor: float | None = None) -> LimitPoint:
    """The lower first limit point of the two signs of the rod model's critical mode scaled to ``amplitude``
    (m) (both signs: see the module docstring), up to ``cap`` (the linear factor of the checks).

    ``executor``: a concurrent.futures process pool: the negative sign is solved there while this process
    solves the positive one (the same solves). ``amplitude`` 0: the perfect structure, once. ``name`` and
    ``linear_factor`` (the combination and its linear factor of the checks) are kept on the result.
    """
    from concurrent.futures.process import BrokenProcessPool

    if not (math.isfinite(amplitude) and amplitude >= 0):
        raise InputError(f"amplitude {amplitude!r} m must be >= 0")
    path = _start(model, erected, loads, increment)
    if path.x0 is None or amplitude == 0:
        out = _follow(path, path.x0, cap, rtol, (), None, erected.nodes)
        out.combination, out.linear_factor = name, linear_factor
        return out
    lam_cr, _, b = critical_mode(model, erected, loads, increment, path=path)
    b = amplitude * b
    inc = path.inc.copy()
    other = None if executor is None else executor.submit(limit_point, model, erected, loads, inc - b, cap=cap,
                                                          rtol=rtol)
    path.inc = inc + b
    results = [_follow(path, path.x0, cap, rtol, (), None, erected.nodes)]
    try:
        results.append(other.result() if other is not None else None)
    except BrokenProcessPool:  # the other process died: solved here
        results.append(None)
    if results[1] is None:
        results[1] = limit_point(model, erected, loads, inc - b, cap=cap, rtol=rtol)
    results[1].sign = -1
    out = min(results, key=lambda r: (r.factor if r.factor is not None else math.inf, -r.sign))
    out.combination, out.linear_factor, out.amplitude, out.mode_factor = name, linear_factor, amplitude, lam_cr
    return out
