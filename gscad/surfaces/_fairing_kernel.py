"""Compiled objective and gradient of the fairing model (gscad.surfaces.fairing._Model).

One call evaluates, for normal pole moves d, the sampled surface derivatives (tensor-product sums over
the p+1 and q+1 non-zero basis functions of each sample, then the rational quotient rule), the
deviation, thin-plate and augmented-Lagrangian terms of ``fair``'s objective, and its exact gradient
by the reverse sweep of the same steps. It replaces some fifty numpy calls per evaluation (3.7 ms on
the demo's 23 x 22 net and 81 x 77 samples) by one loop over the samples. ``_Model.reference_objective``
is the numpy formulation it is tested against (tests/surfaces/test_fairing.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["objective"]


@njit(cache=True, nogil=True)
def objective(d, p0w, iu0, bu, iv0, bv, W, s0, d0b, a, valid, bend, mu, lam, r_min, target, eps,
              inv_l2, free, dirs_w, grad):  # pragma: no cover - compiled
    """Value of the fairing objective; its gradient w.r.t. d goes into ``grad`` (m,).

    d: (m,) pole moves, m, along dirs_w / w; p0w: (nu, nv, 3) homogeneous poles w P of the surface
    (d = 0). iu0: (Nu,) int first non-zero basis
    function of each u sample; bu: (Nu, 3, p+1) its values and first two derivatives (iv0, bv: v).
    W: (6, Nu, Nv) the weight sums of the derivatives (0,0), (1,0), (0,1), (2,0), (1,1), (0,2) (1, 0, ...
    for a non-rational surface). s0: (Nu, Nv, 3) the original points; d0b: (3, Nu, Nv, 3) the original
    second derivatives (2,0), (1,1), (0,2); a: (Nu, Nv) area weights; valid: (Nu, Nv) bool; bend:
    (3, Nu, Nv) thin-plate weights; mu: (Nu, Nv) multipliers; inv_l2 = 1 / l². free: (m, 2) int;
    dirs_w: (m, 3) the pole directions times the pole weights.
    """
    nu, nv = p0w.shape[0], p0w.shape[1]
    Pw = p0w.copy()  # the moved poles
    for m in range(free.shape[0]):
        for c in range(3):
            Pw[free[m, 0], free[m, 1], c] += d[m] * dirs_w[m, c]
    Nu, Nv = iu0.shape[0], iv0.shape[0]
    p1, q1 = bu.shape[2], bv.shape[2]
    # forward, first sum: T[a, k, j, c] = sum_r Bu_k(u_a)_r Pw[iu0_a + r, j, c]
    T = np.zeros((Nu, 3, nv, 3))
    for ia in range(Nu):
        i0 = iu0[ia]
        for k in range(3):
            for r in range(p1):
                f = bu[ia, k, r]
                for j in range(nv):
                    for c in range(3):
                        T[ia, k, j, c] += f * Pw[i0 + r, j, c]
    GT = np.zeros((Nu, 3, nv, 3))
    A = np.empty((3, 3, 3))  # A[k, l, c], k + l <= 2
    S = np.empty((6, 3))
    g = np.empty((6, 3))
    gA = np.empty((6, 3))
    dev = 0.0
    bnd = 0.0
    viol = 0.0
    eps2 = eps * eps
    for ia in range(Nu):
        for ib in range(Nv):
            j0 = iv0[ib]
            for k in range(3):  # second sum: A_kl = sum_s Bv_l(v_b)_s T[a, k, j0 + s]
                for l in range(3 - k):
                    x0 = x1 = x2 = 0.0
                    for s in range(q1):
                        f = bv[ib, l, s]
                        x0 += f * T[ia, k, j0 + s, 0]
                        x1 += f * T[ia, k, j0 + s, 1]
                        x2 += f * T[ia, k, j0 + s, 2]
                    A[k, l, 0] = x0
                    A[k, l, 1] = x1
                    A[k, l, 2] = x2
            w, w10, w01 = W[0, ia, ib], W[1, ia, ib], W[2, ia, ib]
            w20, w11, w02 = W[3, ia, ib], W[4, ia, ib], W[5, ia, ib]
            for c in range(3):  # S = A / w and its derivatives (quotient rule)
                S[0, c] = A[0, 0, c] / w
                S[1, c] = (A[1, 0, c] - w10 * S[0, c]) / w
                S[2, c] = (A[0, 1, c] - w01 * S[0, c]) / w
                S[3, c] = (A[2, 0, c] - 2 * w10 * S[1, c] - w20 * S[0, c]) / w
                S[4, c] = (A[1, 1, c] - w10 * S[2, c] - w01 * S[1, c] - w11 * S[0, c]) / w
                S[5, c] = (A[0, 2, c] - 2 * w01 * S[2, c] - w02 * S[0, c]) / w
            aw = a[ia, ib]
            for c in range(3):  # deviation and thin-plate terms
                df = S[0, c] - s0[ia, ib, c]
                dev += aw * df * df
                g[0, c] = 2 * aw * df * inv_l2
                g[1, c] = 0.0
                g[2, c] = 0.0
                for n in range(3):
                    dk = S[3 + n, c] - d0b[n, ia, ib, c]
                    cb = bend[n, ia, ib]
                    bnd += cb * dk * dk
                    g[3 + n, c] = 2 * cb * dk
            if valid[ia, ib]:  # the curvature excess (elsewhere a = 0: no term, no gradient)
                ax, ay, az = S[1, 0], S[1, 1], S[1, 2]
                bx, by, bz = S[2, 0], S[2, 1], S[2, 2]
                mx, my, mz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
                W2 = mx * mx + my * my + mz * mz
                E = ax * ax + ay * ay + az * az
                F = ax * bx + ay * by + az * bz
                G = bx * bx + by * by + bz * bz
                Lt = S[3, 0] * mx + S[3, 1] * my + S[3, 2] * mz
                Mt = S[4, 0] * mx + S[4, 1] * my + S[4, 2] * mz
                Nt = S[5, 0] * mx + S[5, 1] * my + S[5, 2] * mz
                numH = E * Nt - 2 * F * Mt + G * Lt
                numK = Lt * Nt - Mt * Mt
                sq = math.sqrt(W2)
                W15 = W2 * sq
                H = numH / (2 * W15)
                K = numK / (W2 * W2)
                r1 = math.sqrt(H * H + eps2)
                r2 = math.sqrt(max(H * H - K, 0.0) + eps2)
                ex = max(r_min * (r1 + r2) - target + mu[ia, ib] / lam, 0.0)
                viol += aw * ex * ex
                gk = lam * 2 * aw * ex * r_min
                if gk != 0.0:
                    gH = gk * (H / r1 + H / r2)
                    gK = gk * (-0.5 / r2) if H * H - K > 0 else 0.0
                    g_numH = gH / (2 * W15)
                    g_numK = gK / (W2 * W2)
                    gW2 = gH * numH * (-0.75) / (W2 * W2 * sq) - 2 * gK * numK / (W2 * W2 * W2)
                    gE, gF, gG = g_numH * Nt, -2 * g_numH * Mt, g_numH * Lt
                    gLt = g_numH * G + g_numK * Nt
                    gMt = -2 * g_numH * F - 2 * g_numK * Mt
                    gNt = g_numH * E + g_numK * Lt
                    gmx = gLt * S[3, 0] + gMt * S[4, 0] + gNt * S[5, 0] + 2 * gW2 * mx
                    gmy = gLt * S[3, 1] + gMt * S[4, 1] + gNt * S[5, 1] + 2 * gW2 * my
                    gmz = gLt * S[3, 2] + gMt * S[4, 2] + gNt * S[5, 2] + 2 * gW2 * mz
                    g[1, 0] = 2 * gE * ax + gF * bx + (by * gmz - bz * gmy)
                    g[1, 1] = 2 * gE * ay + gF * by + (bz * gmx - bx * gmz)
                    g[1, 2] = 2 * gE * az + gF * bz + (bx * gmy - by * gmx)
                    g[2, 0] = 2 * gG * bx + gF * ax + (gmy * az - gmz * ay)
                    g[2, 1] = 2 * gG * by + gF * ay + (gmz * ax - gmx * az)
                    g[2, 2] = 2 * gG * bz + gF * az + (gmx * ay - gmy * ax)
                    g[3, 0] += gLt * mx
                    g[3, 1] += gLt * my
                    g[3, 2] += gLt * mz
                    g[4, 0] += gMt * mx
                    g[4, 1] += gMt * my
                    g[4, 2] += gMt * mz
                    g[5, 0] += gNt * mx
                    g[5, 1] += gNt * my
                    g[5, 2] += gNt * mz
            for c in range(3):  # reverse of the quotient rule: gradients w.r.t. A
                gA[5, c] = g[5, c] / w
                g[2, c] -= 2 * w01 * gA[5, c]
                g[0, c] -= w02 * gA[5, c]
                gA[4, c] = g[4, c] / w
                g[2, c] -= w10 * gA[4, c]
                g[1, c] -= w01 * gA[4, c]
                g[0, c] -= w11 * gA[4, c]
                gA[3, c] = g[3, c] / w
                g[1, c] -= 2 * w10 * gA[3, c]
                g[0, c] -= w20 * gA[3, c]
                gA[2, c] = g[2, c] / w
                g[0, c] -= w01 * gA[2, c]
                gA[1, c] = g[1, c] / w
                g[0, c] -= w10 * gA[1, c]
                gA[0, c] = g[0, c] / w
                A[0, 0, c] = gA[0, c]  # A now holds the gradients w.r.t. A, as A[k, l, c]
                A[1, 0, c] = gA[1, c]
                A[0, 1, c] = gA[2, c]
                A[2, 0, c] = gA[3, c]
                A[1, 1, c] = gA[4, c]
                A[0, 2, c] = gA[5, c]
            for k in range(3):  # reverse of the second sum
                for l in range(3 - k):
                    y0, y1, y2 = A[k, l, 0], A[k, l, 1], A[k, l, 2]
                    for s in range(q1):
                        f = bv[ib, l, s]
                        GT[ia, k, j0 + s, 0] += f * y0
                        GT[ia, k, j0 + s, 1] += f * y1
                        GT[ia, k, j0 + s, 2] += f * y2
    gP = np.zeros((nu, nv, 3))  # reverse of the first sum
    for ia in range(Nu):
        i0 = iu0[ia]
        for k in range(3):
            for r in range(p1):
                f = bu[ia, k, r]
                for j in range(nv):
                    for c in range(3):
                        gP[i0 + r, j, c] += f * GT[ia, k, j, c]
    for m in range(free.shape[0]):
        i, j = free[m, 0], free[m, 1]
        grad[m] = gP[i, j, 0] * dirs_w[m, 0] + gP[i, j, 1] * dirs_w[m, 1] + gP[i, j, 2] * dirs_w[m, 2]
    return dev * inv_l2 + bnd + lam * viol
