"""Vectorised NURBS evaluation (The NURBS Book, algorithms A2.1, A2.3 and A4.4).

Written by hand because OCC evaluates one point per Python call (about 1 µs of work behind 3-4 µs of
call overhead); here a whole array of parameters is evaluated in one call, which is what the compass
solver's Newton iterations and the curvature maps need. The surface is first rewritten span by span
in the power basis (numpy, once per Surface); a small numba kernel then evaluates points. Pure numpy
batched small-matrix products measured 2.5x slower than this kernel. Results equal OCC's ``D2`` to
1e-12 (relative).
"""

from __future__ import annotations

from math import factorial

import numpy as np
from numba import njit

__all__ = ["find_span", "basis_derivatives", "domain_breaks", "PowerForm"]


def find_span(knots: np.ndarray, degree: int, n_poles: int, t: np.ndarray) -> np.ndarray:
    """Knot span index of each parameter; outside the range the end spans extrapolate (as OCC does).

    knots: (n_poles + degree + 1,) flat knot vector. t: (N,). Returns (N,) int in [degree, n_poles - 1].
    """
    span = np.searchsorted(knots, t, side="right") - 1
    return np.clip(span, degree, n_poles - 1)


def basis_derivatives(knots: np.ndarray, degree: int, span: np.ndarray, t: np.ndarray, order: int):
    """Non-zero basis functions and their derivatives (A2.3, vectorised over points).

    Returns (N, order + 1, degree + 1): ``out[:, k, r]`` is the k-th derivative of N_{span-degree+r}.
    """
    p = degree
    n_pts = t.shape[0]
    ndu = np.zeros((n_pts, p + 1, p + 1))
    ndu[:, 0, 0] = 1.0
    left = np.zeros((n_pts, p + 1))
    right = np.zeros((n_pts, p + 1))
    for j in range(1, p + 1):
        left[:, j] = t - knots[span + 1 - j]
        right[:, j] = knots[span + j] - t
        saved = np.zeros(n_pts)
        for r in range(j):
            ndu[:, j, r] = right[:, r + 1] + left[:, j - r]  # lower triangle: knot differences
            temp = ndu[:, r, j - 1] / ndu[:, j, r]
            ndu[:, r, j] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        ndu[:, j, j] = saved
    order_eff = min(order, p)
    ders = np.zeros((n_pts, order + 1, p + 1))
    ders[:, 0, :] = ndu[:, :, p]
    a = np.zeros((n_pts, 2, p + 1))
    for r in range(p + 1):
        s1, s2 = 0, 1
        a[:, 0, :] = 0.0
        a[:, 0, 0] = 1.0
        for k in range(1, order_eff + 1):
            d = np.zeros(n_pts)
            rk, pk = r - k, p - k
            if r >= k:
                a[:, s2, 0] = a[:, s1, 0] / ndu[:, pk + 1, rk]
                d = a[:, s2, 0] * ndu[:, rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[:, s2, j] = (a[:, s1, j] - a[:, s1, j - 1]) / ndu[:, pk + 1, rk + j]
                d = d + a[:, s2, j] * ndu[:, rk + j, pk]
            if r <= pk:
                a[:, s2, k] = -a[:, s1, k - 1] / ndu[:, pk + 1, r]
                d = d + a[:, s2, k] * ndu[:, r, pk]
            ders[:, k, r] = d
            s1, s2 = s2, s1
    factor = float(p)
    for k in range(1, order_eff + 1):
        ders[:, k, :] *= factor
        factor *= p - k
    return ders


def domain_breaks(knots: np.ndarray, degree: int) -> np.ndarray:
    """Distinct knots inside the parameter domain [knots[p], knots[-p-1]]: the span boundaries."""
    return np.unique(knots[degree:knots.size - degree])


def _taylor_matrices(knots: np.ndarray, degree: int, n_poles: int):
    """Per span, the power-basis coefficients of the non-zero basis functions.

    Returns (breaks (m+1,), first_pole (m,) int, M (m, p+1, p+1)) with
    N_{first_pole+i}(u) = sum_a M[span, a, i] s^a on the span, s = (u - breaks[span]) / h[span].
    """
    breaks = domain_breaks(knots, degree)
    left, h = breaks[:-1], np.diff(breaks)
    span = find_span(knots, degree, n_poles, left)
    ders = basis_derivatives(knots, degree, span, left, degree)  # (m, p+1 orders, p+1 functions)
    scale = np.array([1.0 / factorial(k) for k in range(degree + 1)])
    m = ders * (scale[None, :] * h[:, None] ** np.arange(degree + 1)[None, :])[:, :, None]
    return breaks, span - degree, m


class PowerForm:
    """A (rational) B-spline surface rewritten span by span in the power basis.

    ``coefficients``: (mu * mv, p+1, q+1, 4) homogeneous components (w x, w y, w z, w) in the local
    span coordinates s, t in [0, 1]. Evaluating a
    point then costs a span lookup and (p+1)(q+1) multiply-adds per component and derivative, done
    by the compiled kernel below.
    """

    def __init__(self, homogeneous: np.ndarray, uknots: np.ndarray, vknots: np.ndarray,
                 udegree: int, vdegree: int, rational: bool) -> None:
        nu, nv = homogeneous.shape[:2]
        self.p, self.q = udegree, vdegree
        self.rational = rational
        self.ubreaks, u_first, mu = _taylor_matrices(uknots, udegree, nu)
        self.vbreaks, v_first, mv = _taylor_matrices(vknots, vdegree, nv)
        iu = u_first[:, None] + np.arange(udegree + 1)  # (mu_spans, p+1)
        iv = v_first[:, None] + np.arange(vdegree + 1)
        block = homogeneous[iu[:, None, :, None], iv[None, :, None, :]]
        coef = np.einsum("xai,ybj,xyijc->xyabc", mu, mv, block)  # (su, sv, p+1, q+1, c)
        self.n_vspans = mv.shape[0]
        self.coefficients = np.ascontiguousarray(coef.reshape(-1, udegree + 1, vdegree + 1, 4))
        self.u_inv_h = np.ascontiguousarray(1.0 / np.diff(self.ubreaks))
        self.v_inv_h = np.ascontiguousarray(1.0 / np.diff(self.vbreaks))

    def derivatives(self, u: np.ndarray, v: np.ndarray, order: int) -> np.ndarray:
        """(N, order+1, order+1, 3): ∂^(k+l)S/∂u^k ∂v^l for k + l <= order, zero elsewhere."""
        out = np.empty((u.size, order + 1, order + 1, 3))
        _power_kernel(self.coefficients, self.n_vspans, self.ubreaks, self.u_inv_h,
                      self.vbreaks, self.v_inv_h, np.ascontiguousarray(u, dtype=np.float64),
                      np.ascontiguousarray(v, dtype=np.float64), order, self.rational, out)
        return out

    def points(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(N, 3) points S(u, v) (the order-0 case of ``derivatives``, by Horner's rule: ~2x faster)."""
        out = np.empty((u.size, 3))
        _point_kernel(self.coefficients, self.n_vspans, self.ubreaks, self.u_inv_h, self.vbreaks,
                      self.v_inv_h, np.ascontiguousarray(u, dtype=np.float64),
                      np.ascontiguousarray(v, dtype=np.float64), self.rational, out)
        return out


@njit(cache=True, nogil=True, inline="always")
def _locate(breaks, inv_h, t):  # pragma: no cover - compiled
    """Span index of t and the local coordinate s (the end spans extrapolate).

    Guess from the first span's width, then walk to the right span: no step on uniform knots, where a
    binary search takes log2(spans) unpredictable branches; a walk of a few spans on graded knots.
    """
    last = breaks.shape[0] - 2
    g = 0
    if t > breaks[0]:  # the first span's width is the mean width on uniform knots
        x = (t - breaks[0]) * inv_h[0]
        g = last if x >= last else int(x)
    while g > 0 and t < breaks[g]:
        g -= 1
    while g < last and t >= breaks[g + 1]:
        g += 1
    return g, (t - breaks[g]) * inv_h[g]


@njit(cache=True, nogil=True)
def _point_kernel(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, u, v, rational,
                  out):  # pragma: no cover - compiled
    """Fill out (N, 3) with the points: nested Horner in the span coordinates (s, t)."""
    p, q = coef.shape[1] - 1, coef.shape[2] - 1
    for n in range(u.shape[0]):
        iu, s = _locate(ubreaks, u_inv_h, u[n])
        iv, t = _locate(vbreaks, v_inv_h, v[n])
        cell = iu * n_vspans + iv
        x0 = x1 = x2 = x3 = 0.0
        for a in range(p, -1, -1):
            r0 = r1 = r2 = r3 = 0.0
            for b in range(q, -1, -1):
                r0 = r0 * t + coef[cell, a, b, 0]
                r1 = r1 * t + coef[cell, a, b, 1]
                r2 = r2 * t + coef[cell, a, b, 2]
                r3 = r3 * t + coef[cell, a, b, 3]
            x0 = x0 * s + r0
            x1 = x1 * s + r1
            x2 = x2 * s + r2
            x3 = x3 * s + r3
        if rational:
            out[n, 0] = x0 / x3
            out[n, 1] = x1 / x3
            out[n, 2] = x2 / x3
        else:
            out[n, 0] = x0
            out[n, 1] = x1
            out[n, 2] = x2


@njit(cache=True, nogil=True)
def _power_basis(breaks, inv_h, degree, t, order, powers, out):  # pragma: no cover - compiled
    """Span index of t, and out[k, a] = d^k (s^a) / dt^k with s the span's local coordinate."""
    span, s = _locate(breaks, inv_h, t)
    ih = inv_h[span]
    powers[0] = 1.0
    for a in range(1, degree + 1):
        powers[a] = powers[a - 1] * s
    scale = 1.0
    for k in range(order + 1):
        for a in range(degree + 1):
            if a < k:
                out[k, a] = 0.0
            else:
                falling = 1.0
                for m in range(k):
                    falling *= a - m
                out[k, a] = falling * powers[a - k] * scale
        scale *= ih
    return span


@njit(cache=True, nogil=True)
def _scratch(p, q, order):  # pragma: no cover - compiled
    """The scratch arrays of :func:`_derivatives_at` for degrees (p, q) up to ``order``: (bu (order+1, p+1),
    bv (order+1, q+1), pu (p+1,), pv (q+1,), row (order+1, q+1, 4), aw (order+1, order+1, 4)), and
    d (order+1, order+1, 3), zero, for its derivatives."""
    return (np.empty((order + 1, p + 1)), np.empty((order + 1, q + 1)), np.empty(p + 1), np.empty(q + 1),
            np.empty((order + 1, q + 1, 4)), np.zeros((order + 1, order + 1, 4)),
            np.zeros((order + 1, order + 1, 3)))


@njit(cache=True, nogil=True)
def _derivatives_at(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, u, v, order, bu, bv, pu, pv,
                    row, aw, out):  # pragma: no cover - compiled
    """out[k, l] = ∂^(k+l)S/∂u^k ∂v^l at one point (u, v) for k + l <= order (the other entries untouched),
    by the power form (A4.4 quotient rule if rational); the caller's scratch bu, bv, pu, pv, row, aw come
    from :func:`_scratch` (of an order >= ``order``)."""
    p, q = coef.shape[1] - 1, coef.shape[2] - 1
    iu = _power_basis(ubreaks, u_inv_h, p, u, order, pu, bu)
    iv = _power_basis(vbreaks, v_inv_h, q, v, order, pv, bv)
    cell = iu * n_vspans + iv
    for k in range(order + 1):
        for b in range(q + 1):
            a0 = a1 = a2 = a3 = 0.0
            for a in range(p + 1):
                f = bu[k, a]
                a0 += f * coef[cell, a, b, 0]
                a1 += f * coef[cell, a, b, 1]
                a2 += f * coef[cell, a, b, 2]
                a3 += f * coef[cell, a, b, 3]
            row[k, b, 0] = a0
            row[k, b, 1] = a1
            row[k, b, 2] = a2
            row[k, b, 3] = a3
    for k in range(order + 1):
        for l in range(order + 1 - k):
            a0 = a1 = a2 = a3 = 0.0
            for b in range(q + 1):
                f = bv[l, b]
                a0 += f * row[k, b, 0]
                a1 += f * row[k, b, 1]
                a2 += f * row[k, b, 2]
                a3 += f * row[k, b, 3]
            aw[k, l, 0] = a0
            aw[k, l, 1] = a1
            aw[k, l, 2] = a2
            aw[k, l, 3] = a3
    if not rational:
        for k in range(order + 1):
            for l in range(order + 1 - k):
                for c in range(3):
                    out[k, l, c] = aw[k, l, c]
        return
    for k in range(order + 1):  # S = A / w and its derivatives (The NURBS Book, A4.4)
        for l in range(order + 1 - k):
            for c in range(3):
                val = aw[k, l, c]
                for j in range(1, l + 1):
                    val -= _binomial(l, j) * aw[0, j, 3] * out[k, l - j, c]
                for i in range(1, k + 1):
                    val -= _binomial(k, i) * aw[i, 0, 3] * out[k - i, l, c]
                    for j in range(1, l + 1):
                        val -= _binomial(k, i) * _binomial(l, j) * aw[i, j, 3] * out[k - i, l - j, c]
                out[k, l, c] = val / aw[0, 0, 3]


#: the same kernel inlined into _power_kernel's loop (numba IR inlining, so no cache of its own): the call
#: per point cost _power_kernel 30 % (order 1, one process, interleaved: 4.0 against 5.8 M points/s before
#: the kernel was shared), inlined 21 % (4.6); the compass kernels, which do more per point, keep the call
_derivatives_inlined = njit(nogil=True, inline="always")(_derivatives_at.py_func)


@njit(cache=True, nogil=True)
def _power_kernel(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, u, v, order,
                  rational, out):  # pragma: no cover - compiled
    """Fill out (N, order+1, order+1, 3) with the surface derivatives (zero where k + l > order)."""
    p, q = coef.shape[1] - 1, coef.shape[2] - 1
    bu, bv, pu, pv, row, aw, _ = _scratch(p, q, order)
    for n in range(u.shape[0]):
        for k in range(order + 1):
            for l in range(order + 1 - k, order + 1):
                for c in range(3):
                    out[n, k, l, c] = 0.0
        _derivatives_inlined(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, u[n], v[n], order, bu,
                             bv, pu, pv, row, aw, out[n])


@njit(cache=True, inline="always")
def _binomial(n, k):  # pragma: no cover - compiled
    r = 1.0
    for i in range(k):
        r = r * (n - i) / (i + 1)
    return r
