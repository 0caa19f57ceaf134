"""Compiled kernels of the compass net and the guide search: the diagonal sweep of
:func:`gscad.compass.propagate.compass_mesh`, the division of cubic Hermite guides, the search's RK4 of
the fast guides and its coverage test (``cells_cover``).

The same arithmetic as the numpy path of ``compass_mesh`` / ``solve_nodes``, point by point (the batched
Newton treats every point on its own, so its iterates do not depend on the batch): the surface derivatives
of :func:`gscad.surfaces._bspline._derivatives_at` (the per-point body of ``_power_kernel``, with the scratch
of ``_scratch``), the dot products in the order numpy's ``einsum("ij,ij->i")`` sums three terms,
((x0 y0 + x2 y2) + x1 y1), and ``np.linalg.norm``'s ((x0² + x1²) + x2²). No fast-math: the nodes are those
of the numpy path to the last bit (tests/compass/test_propagate.py and test_search.py compare both).
Internal to :mod:`gscad.compass.propagate`, :mod:`gscad.compass.division` and
:mod:`gscad.compass._search_trials`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gscad.surfaces._bspline import _derivatives_at, _scratch

__all__: list[str] = []  # internal: sweep, divide_hermite, rk4_halves, cells_cover


@njit(cache=True, nogil=True, inline="always")
def _dot(a0, a1, a2, b0, b1, b2):  # pragma: no cover - compiled
    """a . b summed as numpy's einsum("ij,ij->i") sums three terms."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@njit(cache=True, nogil=True, error_model="numpy")
def sweep(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, k_from, k_to, D, A, B, C, SG,
          starts, nodes, uv, status, valid, dev, w, lim, cap2, far, near, bounds, orient, lock, max_iter,
          codes):  # pragma: no cover - compiled
    """Solve the diagonals k_from <= k < k_to of the net in place (see compass_mesh's loop).

    nodes (nn, 3), uv (nn, 2), status (nn,) int8, valid (nn,) bool, dev (nn, 2): the flat grid arrays;
    D, A, B, C, SG, starts: from _diagonal_order; lim = tolerance on |S - P|² - w²; cap2 = (w/2)²;
    far = 4 w² (parents farther apart: the circles miss); near = (1e-6 w)² (closer to C: the wrong root);
    bounds (u_lo, u_hi, v_lo, v_hi); codes: NodeStatus (OK, NEWTON_FAILED, OUTSIDE_DOMAIN, WRONG_ROOT,
    LOCKED_SHEAR, CIRCLE_MISSES)."""
    ok_, failed_, outside_, wrong_, locked_, misses_ = codes[0], codes[1], codes[2], codes[3], codes[4], codes[5]
    p, q = coef.shape[1] - 1, coef.shape[2] - 1
    bu, bv, pu, pv, row, aw, d = _scratch(p, q, 1)
    w2 = w * w
    u_lo, u_hi, v_lo, v_hi = bounds[0], bounds[1], bounds[2], bounds[3]
    half_pi = math.pi / 2
    for k in range(k_from, k_to):
        for e in range(starts[k], starts[k + 1]):
            nd, na, nb, nc = D[e], A[e], B[e], C[e]
            if not (valid[na] and valid[nb]):
                continue
            pa0, pa1, pa2 = nodes[na, 0], nodes[na, 1], nodes[na, 2]
            pb0, pb1, pb2 = nodes[nb, 0], nodes[nb, 1], nodes[nb, 2]
            ab0, ab1, ab2 = pa0 - pb0, pa1 - pb1, pa2 - pb2
            if _dot(ab0, ab1, ab2, ab0, ab1, ab2) >= far:
                status[nd] = misses_
                continue
            g0 = uv[na, 0] + uv[nb, 0] - uv[nc, 0] + 0.5 * (dev[na, 0] + dev[nb, 0])
            g1 = uv[na, 1] + uv[nb, 1] - uv[nc, 1] + 0.5 * (dev[na, 1] + dev[nb, 1])
            # ---- solve_nodes for this point
            u, v = g0, g1
            conv = False
            s0 = s1 = s2 = n0 = n1 = n2 = 0.0
            for _ in range(max_iter):
                _derivatives_at(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, u, v, 1, bu, bv,
                                pu, pv, row, aw, d)
                s0, s1, s2 = d[0, 0, 0], d[0, 0, 1], d[0, 0, 2]
                su0, su1, su2 = d[1, 0, 0], d[1, 0, 1], d[1, 0, 2]
                sv0, sv1, sv2 = d[0, 1, 0], d[0, 1, 1], d[0, 1, 2]
                ra0, ra1, ra2 = s0 - pa0, s1 - pa1, s2 - pa2
                rb0, rb1, rb2 = s0 - pb0, s1 - pb1, s2 - pb2
                fa = _dot(ra0, ra1, ra2, ra0, ra1, ra2) - w2
                fb = _dot(rb0, rb1, rb2, rb0, rb1, rb2) - w2
                if abs(fa) <= lim and abs(fb) <= lim:
                    conv = True
                    n0 = su1 * sv2 - su2 * sv1
                    n1 = su2 * sv0 - su0 * sv2
                    n2 = su0 * sv1 - su1 * sv0
                    break
                j11 = _dot(ra0, ra1, ra2, su0, su1, su2)
                j12 = _dot(ra0, ra1, ra2, sv0, sv1, sv2)
                j21 = _dot(rb0, rb1, rb2, su0, su1, su2)
                j22 = _dot(rb0, rb1, rb2, sv0, sv1, sv2)
                det = j11 * j22 - j12 * j21  # 0: a non-finite step (numpy's error model), the point fails
                du = 0.5 * (fa * j22 - fb * j12) / det
                dv = 0.5 * (fb * j11 - fa * j21) / det
                st0, st1, st2 = su0 * du + sv0 * dv, su1 * du + sv1 * dv, su2 * du + sv2 * dv
                ss = _dot(st0, st1, st2, st0, st1, st2)
                scale = math.sqrt(cap2 / ss) if ss > cap2 else 1.0
                u = u - scale * du
                v = v - scale * dv
                if not (math.isfinite(u) and math.isfinite(v)):
                    break
            if not conv:
                status[nd] = failed_
                continue
            if not (u >= u_lo and u <= u_hi and v >= v_lo and v <= v_hi):
                status[nd] = outside_
                continue
            rc0, rc1, rc2 = s0 - nodes[nc, 0], s1 - nodes[nc, 1], s2 - nodes[nc, 2]
            if _dot(rc0, rc1, rc2, rc0, rc1, rc2) < near:
                status[nd] = wrong_
                continue
            ea0, ea1, ea2 = pa0 - s0, pa1 - s1, pa2 - s2
            eb0, eb1, eb2 = pb0 - s0, pb1 - s1, pb2 - s2
            c0 = ea1 * eb2 - ea2 * eb1
            c1 = ea2 * eb0 - ea0 * eb2
            c2 = ea0 * eb1 - ea1 * eb0
            nrm = math.sqrt((n0 * n0 + n1 * n1) + n2 * n2)
            sin_s = (orient * SG[e]) * _dot(c0, c1, c2, n0, n1, n2) / nrm
            ang = math.atan2(sin_s, _dot(ea0, ea1, ea2, eb0, eb1, eb2))
            if not (abs(ang - half_pi) <= lock):
                status[nd] = locked_
                continue
            status[nd] = ok_
            nodes[nd, 0], nodes[nd, 1], nodes[nd, 2] = s0, s1, s2
            uv[nd, 0], uv[nd, 1] = u, v
            dev[nd, 0] = u - g0 + 0.5 * (dev[na, 0] + dev[nb, 0])
            dev[nd, 1] = v - g1 + 0.5 * (dev[na, 1] + dev[nb, 1])
            valid[nd] = True


@njit(cache=True, nogil=True, error_model="numpy")
def divide_hermite(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, knots, pieces, t_end, p0, dt,
                   w2, lim, limit, max_iter):  # pragma: no cover - compiled
    """The compass division of one half guide given by cubic Hermite pieces (divide_halves' arithmetic,
    one half at a time: the batched loop treats every half on its own).

    knots (n,): the pieces' parameters; pieces (n-1, 8): (a0, a1, b0, b1, c0, c1, d0, d1) of
    uv(s) = a + b s + c s² + d s³, s = (t - knots[k]) / (knots[k+1] - knots[k]); p0 (3,): the node at O;
    dt: the first guess of the parameter step; lim: tolerance on |S - P|² - w²; limit: most steps (-1: no
    limit). Returns (uv (m, 2), xyz (m, 3), t (m,)) of the nodes after O and whether the last step
    converged nowhere before the end of the curve (True: no convergence, to be reported)."""
    p, q = coef.shape[1] - 1, coef.shape[2] - 1
    bu, bv, pu, pv, row, aw, d = _scratch(p, q, 1)
    cap = 64
    out_uv = np.empty((cap, 2))
    out_xyz = np.empty((cap, 3))
    out_t = np.empty(cap)
    m = 0
    last = knots.shape[0] - 2
    tk = 0.0
    pk0, pk1, pk2 = p0[0], p0[1], p0[2]
    failed = False
    alive = t_end > 0 and limit != 0
    while alive:
        lo = tk
        hi = np.inf
        t = min(tk + dt, t_end)
        done = False
        stop = False
        ru = rv = x0 = x1 = x2 = 0.0
        for _ in range(max_iter):
            # uv and duv at t: the piece of bisect_right(knots, t) - 1, clipped to the pieces
            k = np.searchsorted(knots, t, side="right") - 1
            k = min(max(k, 0), last)
            h = knots[k + 1] - knots[k]
            s = (t - knots[k]) / h
            u = pieces[k, 0] + s * (pieces[k, 2] + s * (pieces[k, 4] + s * pieces[k, 6]))
            v = pieces[k, 1] + s * (pieces[k, 3] + s * (pieces[k, 5] + s * pieces[k, 7]))
            du = (pieces[k, 2] + s * (2 * pieces[k, 4] + 3 * s * pieces[k, 6])) / h
            dv = (pieces[k, 3] + s * (2 * pieces[k, 5] + 3 * s * pieces[k, 7])) / h
            _derivatives_at(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, u, v, 1, bu, bv, pu,
                            pv, row, aw, d)
            r0, r1, r2 = d[0, 0, 0] - pk0, d[0, 0, 1] - pk1, d[0, 0, 2] - pk2
            g = _dot(r0, r1, r2, r0, r1, r2) - w2
            c0 = d[1, 0, 0] * du + d[0, 1, 0] * dv
            c1 = d[1, 0, 1] * du + d[0, 1, 1] * dv
            c2 = d[1, 0, 2] * du + d[0, 1, 2] * dv
            dg = 2.0 * _dot(r0, r1, r2, c0, c1, c2)
            if abs(g) <= lim and t > tk:
                done = True
                ru, rv, x0, x1, x2 = u, v, d[0, 0, 0], d[0, 0, 1], d[0, 0, 2]
                break
            if g < 0 or t <= tk:
                lo = max(lo, t)
                if t >= t_end:  # the curve leaves the surface before reaching w
                    stop = True
                    break
            else:
                hi = min(hi, t)
            tn = t - g / dg if dg > 0 else np.nan  # Newton step, kept inside the bracket
            upper = min(hi, t_end)
            if not (lo < tn < upper):
                if np.isfinite(hi):
                    tn = 0.5 * (lo + hi)
                else:  # no upper bound yet: march forward
                    tn = min(lo + 2.0 * max(lo - tk, dt, 1e-12), t_end)
            t = tn
        if not done:
            failed = not stop
            break
        if m == cap:
            cap *= 2
            grown_uv, grown_xyz, grown_t = np.empty((cap, 2)), np.empty((cap, 3)), np.empty(cap)
            grown_uv[:m] = out_uv[:m]
            grown_xyz[:m] = out_xyz[:m]
            grown_t[:m] = out_t[:m]
            out_uv, out_xyz, out_t = grown_uv, grown_xyz, grown_t
        out_uv[m, 0], out_uv[m, 1] = ru, rv
        out_xyz[m, 0], out_xyz[m, 1], out_xyz[m, 2] = x0, x1, x2
        out_t[m] = t
        m += 1
        dt = t - tk
        tk = t
        pk0, pk1, pk2 = x0, x1, x2
        if limit >= 0 and m >= limit:
            alive = False
    return out_uv[:m].copy(), out_xyz[:m].copy(), out_t[:m].copy(), failed


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _to_uv(su0, su1, su2, sv0, sv1, sv2, x0, x1, x2):  # pragma: no cover - compiled
    """(du, dv) with Su du + Sv dv = the tangential part of x (_rk4_halves' to_uv, numpy's sum order)."""
    e = (su0 * su0 + su1 * su1) + su2 * su2
    f = (su0 * sv0 + su1 * sv1) + su2 * sv2
    g = (sv0 * sv0 + sv1 * sv1) + sv2 * sv2
    a = (su0 * x0 + su1 * x1) + su2 * x2
    b = (sv0 * x0 + sv1 * x1) + sv2 * x2
    det = e * g - f * f
    return (g * a - f * b) / det, (e * b - f * a) / det


@njit(cache=True, nogil=True, error_model="numpy")
def _rhs(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, y0, y1, y2, y3, geo, pl0, pl1, pl2,
         sign, o0, o1, o2, h, bu, bv, pu, pv, row, aw, d):  # pragma: no cover - compiled
    """dy/dt of one half guide (_rk4_halves' rhs): a geodesic, or a plane section (normal pl, through o)."""
    _derivatives_at(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, y0, y1, 2 if geo else 1, bu,
                    bv, pu, pv, row, aw, d)
    su0, su1, su2 = d[1, 0, 0], d[1, 0, 1], d[1, 0, 2]
    sv0, sv1, sv2 = d[0, 1, 0], d[0, 1, 1], d[0, 1, 2]
    if geo:  # S'' = Suu u'² + 2 Suv u'v' + Svv v'² + Su u'' + Sv v'' is normal
        aa, ab, bb = y2 * y2, 2 * y2 * y3, y3 * y3
        h0 = d[2, 0, 0] * aa + d[1, 1, 0] * ab + d[0, 2, 0] * bb
        h1 = d[2, 0, 1] * aa + d[1, 1, 1] * ab + d[0, 2, 1] * bb
        h2 = d[2, 0, 2] * aa + d[1, 1, 2] * ab + d[0, 2, 2] * bb
        f2, f3 = _to_uv(su0, su1, su2, sv0, sv1, sv2, -h0, -h1, -h2)
        return y2, y3, f2, f3
    n0 = su1 * sv2 - su2 * sv1
    n1 = su2 * sv0 - su0 * sv2
    n2 = su0 * sv1 - su1 * sv0
    t0 = sign * (pl1 * n2 - pl2 * n1)
    t1 = sign * (pl2 * n0 - pl0 * n2)
    t2 = sign * (pl0 * n1 - pl1 * n0)
    nrm = math.sqrt((t0 * t0 + t1 * t1) + t2 * t2)
    if nrm < 1e-300:  # np.maximum(nrm, 1e-300), NaN kept
        nrm = 1e-300
    t0, t1, t2 = t0 / nrm, t1 / nrm, t2 / nrm
    off = (0.5 / h) * (((d[0, 0, 0] - o0) * pl0 + (d[0, 0, 1] - o1) * pl1) + (d[0, 0, 2] - o2) * pl2)
    t0, t1, t2 = t0 - off * pl0, t1 - off * pl1, t2 - off * pl2
    f0, f1 = _to_uv(su0, su1, su2, sv0, sv1, sv2, t0, t1, t2)
    return f0, f1, 0.0, 0.0


@njit(cache=True, nogil=True, inline="always")
def _nmin(a, b):  # pragma: no cover - compiled
    """np.minimum of two floats (NaN if either is)."""
    if a != a or b != b:
        return np.nan
    return a if a < b else b


@njit(cache=True, nogil=True, inline="always")
def _margin(u, v, u_lo, u_hi, v_lo, v_hi):  # pragma: no cover - compiled
    return _nmin(_nmin(u - u_lo, u_hi - u), _nmin(v - v_lo, v_hi - v))


@njit(cache=True, nogil=True, error_model="numpy")
def rk4_halves(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, y_start, geo, planes, sign, o_xyz,
               h, nsteps, bounds):  # pragma: no cover - compiled
    """The fixed-step RK4 of m half guides in (u, v) (_rk4_halves' arithmetic, half by half).

    y_start (m, 4): (u, v, u', v') at O; geo (m,) bool: geodesic, else the plane section of normal
    planes (m, 3) through o_xyz (m, 3) with the orientation sign (m,). Returns (steps s, Y (nsteps+1, m, 4),
    DY (nsteps+1, m, 4), t_end (m,)): rows 0..s of Y and DY are the states and their derivatives at
    t = 0, h, ..., s h (a half frozen after it left the bounds), t_end where each half leaves them."""
    m = y_start.shape[0]
    p, q = coef.shape[1] - 1, coef.shape[2] - 1
    bu, bv, pu, pv, row, aw, d = _scratch(p, q, 2)
    u_lo, u_hi, v_lo, v_hi = bounds[0], bounds[1], bounds[2], bounds[3]
    Y = np.empty((nsteps + 1, m, 4))
    DY = np.empty((nsteps + 1, m, 4))
    t_end = np.full(m, np.nan)
    alive = np.ones(m, np.bool_)
    n_alive = m
    Y[0] = y_start
    for j in range(m):
        f = _rhs(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, Y[0, j, 0], Y[0, j, 1], Y[0, j, 2],
                 Y[0, j, 3], geo[j], planes[j, 0], planes[j, 1], planes[j, 2], sign[j], o_xyz[j, 0], o_xyz[j, 1],
                 o_xyz[j, 2], h, bu, bv, pu, pv, row, aw, d)
        for c in range(4):
            DY[0, j, c] = f[c]
    hh = 0.5 * h
    h6 = h / 6.0
    steps = 0
    y = np.empty(4)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    yin = np.empty(4)
    for step in range(1, nsteps + 1):
        steps = step
        for j in range(m):
            if not alive[j]:  # frozen: the row of the step before (rhs of the same state)
                for c in range(4):
                    Y[step, j, c] = Y[step - 1, j, c]
                    DY[step, j, c] = DY[step - 1, j, c]
                continue
            for c in range(4):
                y[c] = Y[step - 1, j, c]
                k1[c] = DY[step - 1, j, c]
            for st in range(4):  # k2, k3, k4, then the new state's derivative (one call site: compile time)
                for c in range(4):
                    if st == 0:
                        yin[c] = y[c] + hh * k1[c]
                    elif st == 1:
                        yin[c] = y[c] + hh * k2[c]
                    elif st == 2:
                        yin[c] = y[c] + h * k3[c]
                    else:
                        yin[c] = y[c] + h6 * (k1[c] + 2 * k2[c] + 2 * k3[c] + k4[c])
                        Y[step, j, c] = yin[c]
                f = _rhs(coef, n_vspans, ubreaks, u_inv_h, vbreaks, v_inv_h, rational, yin[0], yin[1], yin[2], yin[3],
                         geo[j], planes[j, 0], planes[j, 1], planes[j, 2], sign[j], o_xyz[j, 0], o_xyz[j, 1],
                         o_xyz[j, 2], h, bu, bv, pu, pv, row, aw, d)
                for c in range(4):
                    if st == 0:
                        k2[c] = f[c]
                    elif st == 1:
                        k3[c] = f[c]
                    elif st == 2:
                        k4[c] = f[c]
                    else:
                        DY[step, j, c] = f[c]
            m_old = _margin(y[0], y[1], u_lo, u_hi, v_lo, v_hi)
            m_new = _margin(Y[step, j, 0], Y[step, j, 1], u_lo, u_hi, v_lo, v_hi)
            if m_new < 0 or not math.isfinite(m_new):
                frac = m_old / (m_old - m_new)
                if frac < 0.0:
                    frac = 0.0
                elif frac > 1.0:
                    frac = 1.0
                if frac != frac:
                    frac = 0.0
                t_end[j] = (step - 1 + frac) * h
                alive[j] = False
                n_alive -= 1
        if n_alive == 0:
            break
    for j in range(m):
        if t_end[j] != t_end[j]:
            t_end[j] = (steps + 1) * h - h
    return steps, Y, DY, t_end


@njit(cache=True, nogil=True, inline="always")
def _in_triangle(px, py, ax, ay, bx, by, cx, cy):  # pragma: no cover - compiled
    """p inside the triangle abc (either orientation, edges included): no edge function of both signs."""
    d1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    d2 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
    d3 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
    neg = d1 < 0 or d2 < 0 or d3 < 0
    pos = d1 > 0 or d2 > 0 or d3 > 0
    return not (neg and pos)


@njit(cache=True, nogil=True)
def cells_cover(Q, UV, p, nodes, nj):  # pragma: no cover - compiled
    """Whether points p (n, 2) (uv) lie in a complete cell (Q (ni-1, nj-1)) around one of their candidate
    nodes (n, k) (flat indices), in one of its triangles (c00, c10, c11), (c00, c11, c01). -> (n,) bool."""
    ni1, nj1 = Q.shape
    n, k = nodes.shape
    covered = np.zeros(n, np.bool_)
    for i in range(n):
        px, py = p[i, 0], p[i, 1]
        for c in range(k):
            ci, cj = nodes[i, c] // nj, nodes[i, c] % nj
            for di in (-1, 0):
                for dj in (-1, 0):
                    a, b = ci + di, cj + dj
                    if a < 0 or b < 0 or a >= ni1 or b >= nj1 or not Q[a, b]:
                        continue
                    x00, y00 = UV[a, b, 0], UV[a, b, 1]
                    x10, y10 = UV[a + 1, b, 0], UV[a + 1, b, 1]
                    x11, y11 = UV[a + 1, b + 1, 0], UV[a + 1, b + 1, 1]
                    x01, y01 = UV[a, b + 1, 0], UV[a, b + 1, 1]
                    if (_in_triangle(px, py, x00, y00, x10, y10, x11, y11)
                            or _in_triangle(px, py, x00, y00, x11, y11, x01, y01)):
                        covered[i] = True
                        break
                if covered[i]:
                    break
            if covered[i]:
                break
    return covered
