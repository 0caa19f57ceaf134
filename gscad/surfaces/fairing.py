"""Fairing: move control points so that the surface satisfies Eq. 2 while staying close to the original.

The paper smooths "areas that are initially too curved" by hand in Rhino (Fig. 11). :func:`fair` does
it by optimisation: each free pole moves along the surface normal at its Greville point by d_ij, and
L-BFGS-B (scipy) minimises, on a sample grid that includes every knot line,

    f(d) = [sum_s a_s |delta_s|² + L⁴ sum_s a_s |grad² delta_s|²] / l²
           + lam sum_s a_s max(0, R_min kappa_s - t + mu_s / lam)²

where delta = S(u, v; d) - S(u, v; 0) is the displacement, a_s the area weights (the surface's own
metric), kappa_s the largest principal |k| (smoothed at umbilics), t < 1 a safety margin and mu_s the
multipliers of an augmented Lagrangian (updated each round; lam grows 10x when a round does not cut
the excess by 4). The thin-plate term (length L, default R_min) spreads the correction smoothly
instead of folding the surface around the bad spot. The gradient is exact (reverse mode through the
fundamental forms, the rational quotient rule and the tensor-product basis). With ``max_deviation``
the pole moves are bounded, which bounds the surface displacement too: a NURBS point is a convex
combination of its poles (positive weights).
"""

from __future__ import annotations

import contextlib
import logging
import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from gscad.errors import InputError
from gscad.materials import Material, Section, Term
from gscad.surfaces import _bspline
from gscad.surfaces.curvature import CurvatureReport, curvature_report, parse_samples

if TYPE_CHECKING:  # pragma: no cover
    from gscad.surfaces.surface import Surface

__all__ = ["FairingReport", "fair"]

log = logging.getLogger(__name__)

_KL = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))


@dataclass
class FairingReport:
    """What :func:`fair` did.

    Attributes:
        max_deviation: largest distance from the original surface's sample points to the new surface, m.
        mean_deviation: area-weighted mean of that distance, m.
        max_pole_move: largest control-point move, m.
        worst_radius_before: smallest principal radius of the original surface, m.
        worst_radius_after: smallest principal radius of the faired surface, m.
        required_radius: R_min of Eq. 2, m.
        violated_fraction_before, violated_fraction_after: area fractions failing Eq. 2.
        iterations: L-BFGS-B iterations, all rounds.
        rounds: penalty rounds (the penalty weight grows 10x per round).
        success: True when the faired surface satisfies Eq. 2 on the check grid.
        message: what happened, in words.
    """

    max_deviation: float
    mean_deviation: float
    max_pole_move: float
    worst_radius_before: float
    worst_radius_after: float
    required_radius: float
    violated_fraction_before: float
    violated_fraction_after: float
    iterations: int
    rounds: int
    success: bool
    message: str

    @property
    def improved(self) -> bool:
        return self.worst_radius_after > self.worst_radius_before

    def summary(self) -> str:
        return (
            f"fairing: smallest radius {self.worst_radius_before:.3f} m -> {self.worst_radius_after:.3f} m "
            f"(R_min {self.required_radius:.3f} m), violated area "
            f"{100 * self.violated_fraction_before:.1f} % "
            f"-> {100 * self.violated_fraction_after:.1f} %, deviation max {self.max_deviation:.4f} m, "
            f"mean {self.mean_deviation:.4f} m, {self.iterations} iterations: {self.message}"
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        for k, x in d.items():
            if isinstance(x, float) and not math.isfinite(x):
                d[k] = None  # strict JSON (an infinite radius: a flat surface)
        return {"type": "fairing_report", **d}

    @classmethod
    def from_dict(cls, data: dict) -> "FairingReport":
        if data.get("type") != "fairing_report":
            raise InputError("a fairing report dict must have type 'fairing_report'")
        d = {k: v for k, v in data.items() if k != "type"}
        for k in ("worst_radius_before", "worst_radius_after"):
            if d.get(k) is None:
                d[k] = math.inf
        return cls(**d)


# ---------------------------------------------------------------------- the model
def _basis(knots: np.ndarray, degree: int, n_poles: int,
           t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """B-spline basis functions and their first two derivatives at t (N,): (first (N,) int index of the
    non-zero ones, their values (N, 3, p+1), the dense (N, 3, n_poles))."""
    span = _bspline.find_span(knots, degree, n_poles, t)
    ders = _bspline.basis_derivatives(knots, degree, span, t, 2)  # (N, 3, p+1)
    out = np.zeros((t.size, 3, n_poles))
    cols = span[:, None] - degree + np.arange(degree + 1)
    rows = np.arange(t.size)[:, None]
    for k in range(3):
        out[rows, k, cols] = ders[:, k, :]
    return np.ascontiguousarray(span - degree), np.ascontiguousarray(ders), out


class _Model:
    """Surface derivatives on a tensor sample grid as a function of normal pole moves d, and the adjoint.

    ``objective`` (what L-BFGS-B calls) is the compiled kernel of gscad.surfaces._fairing_kernel;
    ``reference_objective`` the same function by numpy array operations (its test reference)."""

    def __init__(self, surface: "Surface", free: np.ndarray, su: np.ndarray, sv: np.ndarray, r_min: float,
                 target: float, length: float, smoothing: float = 0.0) -> None:
        nu, nv = surface.poles.shape[:2]
        p, q = surface.degrees
        self.su, self.sv = np.asarray(su, dtype=float), np.asarray(sv, dtype=float)
        self.iu0, self.bu_nz, self.bu = _basis(surface.uknots, p, nu, self.su)
        self.iv0, self.bv_nz, self.bv = _basis(surface.vknots, q, nv, self.sv)
        self.w = np.asarray(surface.weights, dtype=float)
        self.rational = surface.is_rational
        self.p0 = np.asarray(surface.poles, dtype=float)
        self.free = free  # (m, 2) int pole indices
        self.dirs = _pole_normals(surface, free)  # (m, 3)
        self.W = {kl: self._tensor(self.w, kl) for kl in _KL}
        self.r_min, self.target, self.length = r_min, target, length
        self.eps = 1e-3 / r_min
        d0 = self.derivatives(np.zeros(len(free)))
        self.s0 = d0[(0, 0)]
        density = np.linalg.norm(np.cross(d0[(1, 0)], d0[(0, 1)]), axis=-1)
        a = density * _trapezoid(self.su)[:, None] * _trapezoid(self.sv)[None, :]
        a[density <= 1e-4 * density.max()] = 0.0  # singular points: no reliable curvature
        self.a = a / a.sum()
        self.valid = self.a > 0
        # thin-plate weights of the displacement's second derivatives, made physical by the metric
        E = np.einsum("abc,abc->ab", d0[(1, 0)], d0[(1, 0)])
        G = np.einsum("abc,abc->ab", d0[(0, 1)], d0[(0, 1)])
        with np.errstate(divide="ignore", invalid="ignore"):
            c = smoothing**4 / length**2 * self.a
            self.bend = {
                (2, 0): np.where(self.valid, c / E**2, 0.0),
                (1, 1): np.where(self.valid, 2 * c / (E * G), 0.0),
                (0, 2): np.where(self.valid, c / G**2, 0.0),
            }
        self.d0 = d0
        self.mu = np.zeros(self.a.shape)
        # the compiled objective's constant arrays (gscad.surfaces._fairing_kernel)
        if self.rational:
            self._W = np.ascontiguousarray(np.stack([self.W[kl] for kl in _KL]))
        else:  # the exact weights of a polynomial surface: the quotient rule is then the identity
            self._W = np.zeros((6,) + self.a.shape)
            self._W[0] = 1.0
        self._d0b = np.ascontiguousarray(np.stack([d0[kl] for kl in ((2, 0), (1, 1), (0, 2))]))
        self._bend = np.ascontiguousarray(np.stack([self.bend[kl] for kl in ((2, 0), (1, 1), (0, 2))]))
        self._dirs_w = np.ascontiguousarray(self.dirs * self.w[free[:, 0], free[:, 1]][:, None])
        self._free = np.ascontiguousarray(free, dtype=np.int64)
        self._p0w = np.ascontiguousarray(self.p0 * self.w[..., None])

    def update_multipliers(self, d: np.ndarray, lam: float) -> None:
        """mu <- max(0, mu + lam g): the first-order multiplier update of the augmented Lagrangian."""
        kap, _ = self.kappa(self.derivatives(d))
        g = self.r_min * kap - self.target
        self.mu = np.where(self.valid, np.maximum(0.0, self.mu + lam * g), 0.0)

    def _tensor(self, f: np.ndarray, kl: tuple[int, int]) -> np.ndarray:
        """sum_ij Bu_k(u_a) Bv_l(v_b) f_ij for f (nu, nv) → (Nu, Nv)."""
        k, l = kl
        return self.bu[:, k] @ f @ self.bv[:, l].T

    def _tensor3(self, f: np.ndarray) -> dict:
        """The six sums of ``_tensor`` for f (nu, nv, 3) → {(k, l): (Nu, Nv, 3)}, by matrix products."""
        nu, nv = f.shape[:2]
        out = {}
        for k in range(3):
            t = (self.bu[:, k] @ f.reshape(nu, -1)).reshape(-1, nv, 3)  # (Nu, nv, 3)
            for l in range(3 - k):
                out[(k, l)] = np.matmul(self.bv[:, l], t)  # (Nv, nv) @ (Nu, nv, 3) → (Nu, Nv, 3)
        return out

    def _tensor3_adjoint(self, g: dict) -> np.ndarray:
        """Transpose of ``_tensor3``: {(k, l): (Nu, Nv, 3)} → (nu, nv, 3)."""
        nu, nv = self.p0.shape[:2]
        out = np.zeros((nu, nv * 3))
        for k in range(3):
            t = sum(np.matmul(self.bv[:, l].T, g[(k, l)]) for l in range(3 - k))  # (Nu, nv, 3)
            out += self.bu[:, k].T @ t.reshape(t.shape[0], -1)
        return out.reshape(nu, nv, 3)

    def poles(self, d: np.ndarray) -> np.ndarray:
        P = self.p0.copy()
        P[self.free[:, 0], self.free[:, 1]] += d[:, None] * self.dirs
        return P

    def derivatives(self, d: np.ndarray) -> dict:
        if not self.rational:  # weights 1: the sums are the derivatives
            return self._tensor3(self.poles(d))
        A = self._tensor3(self.poles(d) * self.w[..., None])
        W = {kl: x[..., None] for kl, x in self.W.items()}
        w = W[(0, 0)]
        S = {(0, 0): A[(0, 0)] / w}
        S[(1, 0)] = (A[(1, 0)] - W[(1, 0)] * S[(0, 0)]) / w
        S[(0, 1)] = (A[(0, 1)] - W[(0, 1)] * S[(0, 0)]) / w
        S[(2, 0)] = (A[(2, 0)] - 2 * W[(1, 0)] * S[(1, 0)] - W[(2, 0)] * S[(0, 0)]) / w
        S[(1, 1)] = (A[(1, 1)] - W[(1, 0)] * S[(0, 1)] - W[(0, 1)] * S[(1, 0)] - W[(1, 1)] * S[(0, 0)]) / w
        S[(0, 2)] = (A[(0, 2)] - 2 * W[(0, 1)] * S[(0, 1)] - W[(0, 2)] * S[(0, 0)]) / w
        return S

    def adjoint(self, gS: dict) -> np.ndarray:
        """Gradient with respect to d from gradients with respect to the sampled derivatives."""
        if not self.rational:
            g = {kl: gS.get(kl, 0.0) + np.zeros_like(self.s0) for kl in _KL}
            gP = self._tensor3_adjoint(g)
            return np.einsum("mc,mc->m", gP[self.free[:, 0], self.free[:, 1]], self.dirs)
        W = {kl: x[..., None] for kl, x in self.W.items()}
        w = W[(0, 0)]
        g = {kl: gS.get(kl, 0.0) + np.zeros_like(self.s0) for kl in _KL}
        gA = {}
        gA[(0, 2)] = g[(0, 2)] / w
        g[(0, 1)] = g[(0, 1)] - 2 * W[(0, 1)] * gA[(0, 2)]
        g[(0, 0)] = g[(0, 0)] - W[(0, 2)] * gA[(0, 2)]
        gA[(1, 1)] = g[(1, 1)] / w
        g[(0, 1)] = g[(0, 1)] - W[(1, 0)] * gA[(1, 1)]
        g[(1, 0)] = g[(1, 0)] - W[(0, 1)] * gA[(1, 1)]
        g[(0, 0)] = g[(0, 0)] - W[(1, 1)] * gA[(1, 1)]
        gA[(2, 0)] = g[(2, 0)] / w
        g[(1, 0)] = g[(1, 0)] - 2 * W[(1, 0)] * gA[(2, 0)]
        g[(0, 0)] = g[(0, 0)] - W[(2, 0)] * gA[(2, 0)]
        gA[(0, 1)] = g[(0, 1)] / w
        g[(0, 0)] = g[(0, 0)] - W[(0, 1)] * gA[(0, 1)]
        gA[(1, 0)] = g[(1, 0)] / w
        g[(0, 0)] = g[(0, 0)] - W[(1, 0)] * gA[(1, 0)]
        gA[(0, 0)] = g[(0, 0)] / w
        gP = self._tensor3_adjoint(gA) * self.w[..., None]
        return np.einsum("mc,mc->m", gP[self.free[:, 0], self.free[:, 1]], self.dirs)

    # ------------------------------------------------------------------ objective pieces
    def kappa(self, S: dict, grad: bool = False):
        """Smoothed max principal |k| (N...,) and, with grad, its gradient w.r.t. the derivatives."""
        a, b, c, dd, e = S[(1, 0)], S[(0, 1)], S[(2, 0)], S[(1, 1)], S[(0, 2)]
        dot = lambda x, y: np.einsum("...i,...i->...", x, y)  # noqa: E731
        m = np.cross(a, b)
        W2 = np.where(self.valid, dot(m, m), 1.0)
        E, F, G = dot(a, a), dot(a, b), dot(b, b)
        Lt, Mt, Nt = dot(c, m), dot(dd, m), dot(e, m)
        numH = E * Nt - 2 * F * Mt + G * Lt
        numK = Lt * Nt - Mt * Mt
        H = numH / (2 * W2**1.5)
        K = numK / W2**2
        eps2 = self.eps**2
        r1 = np.sqrt(H * H + eps2)
        r2 = np.sqrt(np.maximum(H * H - K, 0.0) + eps2)
        kap = r1 + r2
        if not grad:
            return kap, None
        return kap, (H, K, r1, r2, a, b, c, dd, e, m, W2, E, F, G, Lt, Mt, Nt, numH, numK)

    def kappa_backward(self, gk: np.ndarray, cache) -> dict:
        H, K, r1, r2, a, b, c, dd, e, m, W2, E, F, G, Lt, Mt, Nt, numH, numK = cache
        gH = gk * (H / r1 + H / r2)
        gK = gk * (-0.5 / r2) * (H * H - K > 0)
        g_numH = gH / (2 * W2**1.5)
        g_numK = gK / W2**2
        gW2 = gH * numH * (-0.75) / W2**2.5 - 2 * gK * numK / W2**3
        gE, gF, gG = g_numH * Nt, -2 * g_numH * Mt, g_numH * Lt
        gLt = g_numH * G + g_numK * Nt
        gMt = -2 * g_numH * F - 2 * g_numK * Mt
        gNt = g_numH * E + g_numK * Lt
        x = lambda s: s[..., None]  # noqa: E731
        gm = x(gLt) * c + x(gMt) * dd + x(gNt) * e + 2 * x(gW2) * m
        ga = 2 * x(gE) * a + x(gF) * b + np.cross(b, gm)
        gb = 2 * x(gG) * b + x(gF) * a + np.cross(gm, a)
        return {(1, 0): ga, (0, 1): gb, (2, 0): x(gLt) * m, (1, 1): x(gMt) * m, (0, 2): x(gNt) * m}

    def max_utilisation(self, d: np.ndarray) -> float:
        """Largest R_min kappa over the valid samples."""
        kap, _ = self.kappa(self.derivatives(d))
        return float(self.r_min * np.max(np.where(self.valid, kap, 0.0)))

    def objective(self, d: np.ndarray, lam: float) -> tuple[float, np.ndarray]:
        """(f(d), grad f (m,)) of the module docstring for the penalty weight lam, by the compiled kernel
        (gscad.surfaces._fairing_kernel; :meth:`reference_objective` is the same in numpy)."""
        from gscad.surfaces._fairing_kernel import objective

        grad = np.empty(len(self.free))
        f = objective(np.ascontiguousarray(d, dtype=float), self._p0w, self.iu0, self.bu_nz, self.iv0,
                      self.bv_nz, self._W, self.s0, self._d0b, self.a, self.valid, self._bend, self.mu,
                      float(lam), float(self.r_min), float(self.target), float(self.eps),
                      1.0 / self.length**2, self._free, self._dirs_w, grad)
        return f, grad

    def reference_objective(self, d: np.ndarray, lam: float) -> tuple[float, np.ndarray]:
        """:meth:`objective` by numpy array operations over the sample grid (the kernel's reference)."""
        S = self.derivatives(d)
        diff = S[(0, 0)] - self.s0
        dev = float(np.einsum("ab,abc,abc->", self.a, diff, diff)) / self.length**2
        kap, cache = self.kappa(S, grad=True)
        # augmented Lagrangian of the inequalities g_s = R_min kappa_s - target <= 0 (multipliers mu)
        excess = np.where(self.valid, np.maximum(self.r_min * kap - self.target + self.mu / lam, 0.0), 0.0)
        viol = float(np.sum(self.a * excess**2))
        gS = self.kappa_backward(lam * 2 * self.a * excess * self.r_min, cache)
        gS[(0, 0)] = 2 * self.a[..., None] * diff / self.length**2
        bend = 0.0
        for kl, c in self.bend.items():
            dk = S[kl] - self.d0[kl]
            bend += float(np.einsum("ab,abc,abc->", c, dk, dk))
            gS[kl] = gS[kl] + 2 * c[..., None] * dk
        return dev + bend + lam * viol, self.adjoint(gS)


def _trapezoid(t: np.ndarray) -> np.ndarray:
    """Trapezoidal-rule weights of sorted abscissae t (n,)."""
    h = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += h / 2
    w[1:] += h / 2
    return w


def _span_samples(knots: np.ndarray, degree: int, per_span: int) -> np.ndarray:
    """Parameters with ``per_span`` intervals in every knot span, knots included (curvature peaks that
    the optimiser pushes onto knot lines are then seen)."""
    breaks = _bspline.domain_breaks(knots, degree)
    s = np.linspace(0.0, 1.0, per_span + 1)[:-1]
    return np.append((breaks[:-1, None] + np.diff(breaks)[:, None] * s).ravel(), breaks[-1])


def _pole_normals(surface: "Surface", free: np.ndarray) -> np.ndarray:
    """Unit surface normals at the Greville points of the given poles (pole-net normal as a fallback)."""
    p, q = surface.degrees
    uk, vk = surface.uknots, surface.vknots
    gu = np.array([uk[i + 1 : i + p + 1].mean() for i in free[:, 0]])
    gv = np.array([vk[j + 1 : j + q + 1].mean() for j in free[:, 1]])
    n = surface.normal(gu, gv)
    bad = ~np.all(np.isfinite(n), axis=-1)
    if bad.any():
        P = surface.poles
        nu, nv = P.shape[:2]
        for k in np.flatnonzero(bad):
            i, j = free[k]
            du = P[min(i + 1, nu - 1), j] - P[max(i - 1, 0), j]
            dv = P[i, min(j + 1, nv - 1)] - P[i, max(j - 1, 0)]
            c = np.cross(du, dv)
            nrm = np.linalg.norm(c)
            n[k] = c / nrm if nrm > 0 else (0.0, 0.0, 1.0)
    return n


def _deviation(old: "Surface", new: "Surface", samples: tuple[int, int]) -> tuple[float, float]:
    """(max, area-weighted mean) distance from the old surface's sample points to the new surface, m."""
    uu, vv = old.sample_grid(*samples)
    d = old.derivatives(uu, vv, 1)
    pts = d[..., 0, 0, :]
    w = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1)
    _, near = new.closest_point(pts)
    dist = np.linalg.norm(near - pts, axis=-1)
    return float(dist.max()), float(np.sum(w * dist) / np.sum(w)) if np.sum(w) > 0 else float(dist.mean())


def _make_report(old: "Surface", new: "Surface", before: CurvatureReport, after: CurvatureReport,
                 check_samples: tuple[int, int], iterations: int, rounds: int, message: str,
                 pole_move: float) -> FairingReport:
    dmax, dmean = (0.0, 0.0) if new is old else _deviation(old, new, check_samples)
    return FairingReport(dmax, dmean, pole_move, before.worst_radius, after.worst_radius,
                         before.required_radius, before.violated_fraction, after.violated_fraction,
                         iterations, rounds, after.ok, message)


def _single_thread_blas():
    """Many tiny BLAS calls: threads only add contention (numpy and scipy each bring an OpenBLAS pool:
    9 s instead of 2.2 s for a 10 x 10 net on a busy 2-core machine). threadpoolctl is optional."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - then BLAS keeps its threads
        return contextlib.nullcontext()
    return threadpool_limits(1)


def _free_poles(surface: "Surface", fixed_boundary: bool) -> np.ndarray:
    """(m, 2) int indices of the poles that may move."""
    nu, nv = surface.poles.shape[:2]
    mask = np.ones((nu, nv), bool)
    if fixed_boundary:
        mask[[0, -1], :] = False
        mask[:, [0, -1]] = False
    return np.argwhere(mask)


def _sample_parameters(surface: "Surface", samples: Any) -> tuple[np.ndarray, np.ndarray]:
    """The optimisation grid: ``samples`` intervals per knot span (int or pair), or by default as many
    as make about 30 to 80 samples per direction."""
    p, q = surface.degrees
    spans = [_bspline.domain_breaks(k, deg).size - 1 for k, deg in ((surface.uknots, p), (surface.vknots, q))]
    if samples is None:
        per = [int(np.clip(np.ceil(30 / n), 3, 8)) if n * 3 <= 80 else max(2, 80 // n) for n in spans]
    else:
        per = list(parse_samples(samples, "samples", minimum=1))
    return (_span_samples(surface.uknots, p, per[0]), _span_samples(surface.vknots, q, per[1]))


def fair(
    surface: "Surface",
    section: Section,
    material: Material,
    *,
    fixed_boundary: bool = True,
    max_deviation: float | None = None,
    term: Term = "long",
    maxiter: int = 300,
    samples: Any = None,
    check_samples: Any = (80, 80),
    target: float = 0.97,
    rounds: int = 6,
    smoothing: float | None = None,
    progress: bool | Callable[[int, float, float], None] = False,
) -> tuple["Surface", FairingReport]:
    """Smooth curvature concentrations until Eq. 2 holds (R >= R_min everywhere), moving poles little.

    Each free pole moves along the surface normal at its Greville point (tangential moves would mostly
    re-parametrise the surface); weights, knots and degrees are kept.

    Args:
        surface: the design surface.
        section, material: the bar, giving R_min = E v / sigma_allow.
        fixed_boundary: keep the boundary rows and columns of poles, hence the boundary curves, fixed.
        max_deviation: bound on every pole move, m. The surface then moves at most this much (convex
            hull property); None: unbounded, deviation only penalised.
        term: "long" or "short" allowable stress.
        maxiter: L-BFGS-B iterations per penalty round.
        samples: sample intervals per knot span of the optimisation grid, int or (nu, nv); knot lines
            are always sampled (default: 3 to 8 per span, about 30 to 80 samples per direction).
        check_samples: grid of the curvature reports before and after (as :func:`curvature_report`).
        target: the optimiser aims at utilisation <= target (< 1: a margin for between-sample peaks).
        rounds: penalty rounds; the violation weight grows 10x each round until the check passes.
        smoothing: length L, m, of the thin-plate term L⁴ ∫|∇²δ|² dA / l² added to the deviation
            ∫|δ|² dA / l², which spreads the correction δ over about L instead of folding the surface
            locally (default: R_min; 0 turns it off).
        progress: True logs each round (logger ``gscad.surfaces.fairing``, INFO); a callable gets
            (round, penalty weight, worst utilisation).

    Returns:
        (faired surface, :class:`FairingReport`). An already compliant surface comes back unchanged
        (the same object, zero deviation). When Eq. 2 cannot be met, the best surface found is
        returned with ``success=False`` and a message saying how close it got.

    Raises:
        InputError: bad section, material, term, samples, target, maxiter, rounds or max_deviation.
    """
    from gscad.surfaces.surface import Surface

    if not isinstance(surface, Surface):
        raise InputError(f"fair takes a gscad Surface, not {type(surface).__name__}")
    if max_deviation is not None and not (
        isinstance(max_deviation, (int, float)) and math.isfinite(max_deviation) and max_deviation > 0
    ):
        raise InputError(f"max_deviation {max_deviation!r} m must be a number > 0 (or None for no bound)")
    if not 0.5 <= float(target) <= 1.0:
        raise InputError(f"target utilisation {target:g} must be between 0.5 and 1")
    if int(maxiter) < 1 or int(rounds) < 1:
        raise InputError(f"maxiter {maxiter} and rounds {rounds} must both be >= 1")
    if smoothing is not None and not (
        isinstance(smoothing, (int, float)) and math.isfinite(smoothing) and smoothing >= 0
    ):
        raise InputError(f"smoothing {smoothing!r} m must be a number >= 0 (or None for R_min)")
    check = parse_samples(check_samples, "check_samples")
    grid = _sample_parameters(surface, samples)
    before = curvature_report(surface, section, material, check, term)
    if before.ok:
        return surface, _make_report(surface, surface, before, before, check, 0, 0, _UNCHANGED, 0.0)
    free = _free_poles(surface, fixed_boundary)
    if len(free) == 0:
        return surface, _make_report(surface, surface, before, before, check, 0, 0, _NO_INTERIOR, 0.0)
    job = _Job(section, material, term, check, max_deviation, int(maxiter), float(target), int(rounds),
               smoothing, progress)
    with _single_thread_blas():
        return _optimise(surface, before, free, grid, job)


_UNCHANGED = "already satisfies Eq. 2: unchanged"
_NO_INTERIOR = ("no free poles to move: the control net has no interior; use fixed_boundary=False or refine "
                "the surface")


@dataclass(frozen=True)
class _Job:
    """The settings of one :func:`fair` call."""

    section: Section
    material: Material
    term: Term
    check: tuple[int, int]
    max_deviation: float | None
    maxiter: int
    target: float
    rounds: int
    smoothing: float | None
    progress: bool | Callable[[int, float, float], None]


def _optimise(surface: "Surface", before: CurvatureReport, free: np.ndarray,
              grid: tuple[np.ndarray, np.ndarray], job: _Job) -> tuple["Surface", FairingReport]:
    """The penalty rounds of :func:`fair` (L-BFGS-B, warm-started, weight x10 per round)."""
    from scipy.optimize import minimize

    r_min, max_dev, progress = before.required_radius, job.max_deviation, job.progress
    smoothing = r_min if job.smoothing is None else float(job.smoothing)
    length = max_dev if max_dev is not None else 0.01 * max(surface.size, r_min)
    model = _Model(surface, free, grid[0], grid[1], r_min, job.target, length, smoothing)
    bounds = None if max_dev is None else [(-max_dev, max_dev)] * len(free)
    d = np.zeros(len(free))
    lam, iterations, n_rounds = 10.0, 0, 0
    best_util, best_d, best_after = before.worst_utilisation, d.copy(), before
    message = ""
    last_excess = before.worst_utilisation - job.target
    options = {"maxiter": job.maxiter, "ftol": 1e-15, "gtol": 1e-12}
    for n_rounds in range(1, job.rounds + 1):
        res = minimize(model.objective, d, args=(lam,), jac=True, method="L-BFGS-B", bounds=bounds,
                       options=options)
        iterations += int(res.nit)
        d = np.asarray(res.x, dtype=float)
        after = curvature_report(surface.with_poles(model.poles(d)), job.section, job.material, job.check,
                                 job.term)
        grid_util = model.max_utilisation(d)
        if after.worst_utilisation < best_util:
            best_util, best_d, best_after = after.worst_utilisation, d.copy(), after
        if callable(progress):
            progress(n_rounds, lam, after.worst_utilisation)
        elif progress:
            log.info("fairing round %d: penalty %.0e, target %.3f, %d iterations, worst utilisation %.3f "
                     "(%.3f on the optimisation grid)", n_rounds, lam, model.target, res.nit,
                     after.worst_utilisation, grid_util)
        if after.ok:
            message = f"Eq. 2 holds after {n_rounds} penalty round(s)"
            break
        if grid_util <= model.target + 0.01:  # the samples meet the target: the peaks are between them
            model.target = max(0.5, model.target - (after.worst_utilisation - grid_util) - 0.01)
        model.update_multipliers(d, lam)
        if grid_util - model.target > 0.25 * last_excess:
            lam *= 10.0  # not enough progress: stiffen the penalty
        last_excess = grid_util - model.target
    else:
        bound = "" if max_dev is None else f" with pole moves bounded by {max_dev:g} m"
        message = (f"Eq. 2 still fails{bound}: worst utilisation {before.worst_utilisation:.3f} -> "
                   f"{best_util:.3f}; allow a larger deviation, free the boundary or change the shape")
    if not np.any(best_d):
        message += " (no move improved it)"
        return surface, _make_report(surface, surface, before, before, job.check, iterations, n_rounds,
                                     message, 0.0)
    new = surface.with_poles(model.poles(best_d))
    return new, _make_report(surface, new, before, best_after, job.check, iterations, n_rounds, message,
                             float(np.abs(best_d).max()))
