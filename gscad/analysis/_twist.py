"""Discrete elastic rods with twist: 4 DOF (node positions + one twist angle per element).

Bergou et al. 2008 ("Discrete elastic rods"), Lefevre et al. 2017, du Peloux 2017; research note
analysis.md §1.7b. Each element e carries a reference director a_e ⟂ t_e, moved in time by parallel
transport when its tangent changes (a = â - (t·â)/(1 + t̂·t) (t̂ + t), the minimal rotation taking the
frozen tangent t̂ to t), and a twist angle θ_e; the material frame is

    d1 = cos θ a + sin θ (t × a),   d2 = t × d1      (d1 = the section's "n" axis, see materials.py).

At a vertex between elements 0 and 1 (Voronoi weight W = l̄0 + l̄1, Bergou's convention):

    κb = 2 t0 × t1 / (1 + t0·t1),   ω^j = (κb·d2_j, -κb·d1_j)              (material curvatures, j = 0, 1)
    ψ  = angle about t1 from P_{t0→t1}(a0) to a1                          (reference twist)
    m  = θ1 - θ0 + ψ - m̄                                                  (twist, wrapped to (-π, π])
    E  = Σ_j [EI_n (ω1^j - ω̄1^j)² + EI_g (ω2^j - ω̄2^j)²] / (2W) + GJ m² / W

ω1 is the curvature towards d1 (bending in the (t, n) plane, stiffness E·I_n), ω2 towards d2 (E·I_g).
For EI_n = EI_g and ω̄ = 0 the bending term is EI |κb|²/W, the 3-DOF energy of :mod:`._rod`.

A clamped (or torsion-restrained) member end adds a vertex between the end element and a *ghost* edge
of fixed tangent and fixed frame (the support's), with W = l̄ of the end element (a half segment).

The gradient is written by hand (reverse mode through the transport, the frames and the vertex terms)
and is the exact gradient of the energy with the reference frames transported from frozen ones, for
any positions: complex-step differentiation of it (Martins et al. 2003) gives the exact Hessian over
the 3n + e DOFs. Lengths are sqrt(d·d); the reference-twist angle uses atan2 on the real part and its
exact derivative (c ds - s dc)/(c² + s²) on the imaginary part, so the complex step stays exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from gscad.analysis._rod import axial_energy, axial_grad
from gscad.analysis.model import StructuralModel
from gscad.errors import InputError

__all__ = ["TwistSystem", "TwistState", "torsion_modulus", "needs_torsion", "end_restraints"]

TWO_PI = 2.0 * np.pi
_H = 1e-30  # complex step


def _cross(a, b):
    """Row-wise cross product of (m, 3) arrays (1.5x faster than a stack of the components)."""
    a0, a1, a2 = a.T
    b0, b1, b2 = b.T
    out = np.empty((max(len(a), len(b)), 3), dtype=np.result_type(a, b))
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


def _dot(a, b):
    """Row-wise dot product of (m, 3) arrays (einsum: 2-3x faster than sum(a*b) here; complex-safe)."""
    return np.einsum("ij,ij->i", a, b)


def _col(a):
    return a[:, None]


def _wrap(a):
    """Shift the real part into (-π, π] (a constant shift: derivatives are kept)."""
    r = a.real if np.iscomplexobj(a) else a
    return a - TWO_PI * np.round(r / TWO_PI)


def _angle(s, c):
    """atan2(s, c), complex-step exact: the imaginary part is the derivative (c ds - s dc)/(c² + s²)."""
    if np.iscomplexobj(s) or np.iscomplexobj(c):
        sr, cr = s.real, c.real
        return np.arctan2(sr, cr) + 1j * (cr * s.imag - sr * c.imag) / (cr * cr + sr * sr)
    return np.arctan2(s, c)


def transport(v, t_from, t_to):
    """Parallel transport (minimal rotation) of v ⟂ t_from to the plane ⟂ t_to; (m, 3) arrays."""
    q = 1.0 + _dot(t_from, t_to)
    return v - _col(_dot(t_to, v) / q) * (t_from + t_to)


def frames(d, theta, th, ah):
    """Material frames of edges d (m, 3) with twist theta (m,), frozen tangents th and directors ah."""
    ln = np.sqrt(_dot(d, d))
    t = d / _col(ln)
    q = 1.0 + _dot(th, t)
    mu = _dot(t, ah) / q
    a = ah - _col(mu) * (th + t)
    b = _cross(t, a)
    c = _col(np.cos(theta))
    s = _col(np.sin(theta))
    d1 = c * a + s * b
    d2 = c * b - s * a
    return ln, t, a, b, d1, d2, q, mu, c, s


def frames_back(F, th, ah, gt, ga, gd1, gd2):
    """Reverse mode of ``frames``: adjoints of (t, a, d1, d2) -> gradient on d (m, 3) and theta (m,)."""
    ln, t, a, b, d1, d2, q, mu, c, s = F
    ga = ga + c * gd1 - s * gd2
    gb = s * gd1 + c * gd2
    gth = _dot(gd1, d2) - _dot(gd2, d1)
    gt = gt + _cross(a, gb)
    ga = ga + _cross(gb, t)
    gt = gt - _col(mu) * ga
    gmu = -_dot(ga, th + t)
    gt = gt + _col(gmu / q) * ah - _col(gmu * mu / q) * th
    gd = (gt - t * _col(_dot(t, gt))) / _col(ln)
    return gd, gth


def vertex(F0, F1, th0, th1, W, B1, B2, GJ, wbar, mbar, grad=True):
    """Energy (and adjoints) of the vertices between edges with frames F0 and F1.

    wbar: (v, 4) rest material curvatures (ω1^0, ω2^0, ω1^1, ω2^1); mbar: (v,) rest twist.
    Returns energy (v,), (kb, e (v, 4) curvature minus rest, m) and, with grad, the adjoints
    (gt0, ga0, gd1_0, gd2_0, gth0), (gt1, ga1, gd1_1, gd2_1, gth1).
    """
    t0, a0, d10, d20 = F0[1], F0[2], F0[4], F0[5]
    t1, a1, d11, d21 = F1[1], F1[2], F1[4], F1[5]
    q = 1.0 + _dot(t0, t1)
    w = _cross(t0, t1)
    kb = 2.0 * w / _col(q)
    e10 = _dot(kb, d20) - wbar[:, 0]
    e20 = -_dot(kb, d10) - wbar[:, 1]
    e11 = _dot(kb, d21) - wbar[:, 2]
    e21 = -_dot(kb, d11) - wbar[:, 3]
    lam = _dot(t1, a0) / q
    tt = t0 + t1
    u = a0 - _col(lam) * tt
    ua = _cross(u, a1)
    sn = _dot(t1, ua)
    cs = _dot(u, a1)
    m = _wrap(th1 - th0 + _angle(sn, cs) - mbar)
    energy = (B1 * (e10 * e10 + e11 * e11) + B2 * (e20 * e20 + e21 * e21)) / (2.0 * W) + GJ * m * m / W
    info = (kb, np.stack([e10, e20, e11, e21], axis=1), m)
    if not grad:
        return energy, info
    g10, g20, g11, g21 = B1 * e10 / W, B2 * e20 / W, B1 * e11 / W, B2 * e21 / W
    gkb = _col(g10) * d20 - _col(g20) * d10 + _col(g11) * d21 - _col(g21) * d11
    gd20, gd10, gd21, gd11 = _col(g10) * kb, -_col(g20) * kb, _col(g11) * kb, -_col(g21) * kb
    gm = 2.0 * GJ * m / W
    r2 = cs * cs + sn * sn
    gs = _col(gm * cs / r2)
    gc = _col(-gm * sn / r2)
    gt1 = gs * ua
    gu = gs * _cross(a1, t1) + gc * a1
    ga1 = gs * _cross(t1, u) + gc * u
    ga0 = gu
    glam = -_dot(gu, tt)
    gt0 = -_col(lam) * gu
    gt1 = gt1 - _col(lam) * gu
    gp = glam / q
    gq = -glam * lam / q
    gt1 = gt1 + _col(gp) * a0
    ga0 = ga0 + _col(gp) * t1
    gw = 2.0 * gkb / _col(q)
    gq = gq - _dot(gkb, kb) / q
    gt0 = gt0 + _col(gq) * t1 + _cross(t1, gw)
    gt1 = gt1 + _col(gq) * t0 + _cross(gw, t0)
    return energy, info, (gt0, ga0, gd10, gd20, -gm), (gt1, ga1, gd11, gd21, gm)


def torsion_modulus(section) -> float:
    """Torsional section modulus W_t (m³): the largest shear stress is τ = T / W_t.

    Tube: J / r at the outer fibre r = D/2 (exact, thin or thick wall). Rectangle (sides a >= b):
    W_t = a b² / (3 (1 + 0.6095 r + 0.8865 r² - 1.8023 r³ + 0.9100 r⁴)), r = b/a (Roark, Table 10.1
    case 4; τ at the middle of the long side; 4.81 T/a³ for a square). Other sections: J / max(v_n, v_g).
    """
    kind = getattr(section, "kind", "")
    if kind == "tube":
        return section.J / (section.diameter / 2)
    if kind == "rectangle":
        a, b = max(section.width, section.depth), min(section.width, section.depth)
        r = b / a
        return a * b * b / (3.0 * (1 + 0.6095 * r + 0.8865 * r**2 - 1.8023 * r**3 + 0.9100 * r**4))
    return section.J / max(section.v_n, section.v_g)


def end_restraints(code, tangent) -> tuple[bool, bool]:
    """(bending clamped, twist restrained) of a bar end with restraint code (6,) and unit tangent (3,).

    The end is clamped in bending when all three rotations are fixed (as in the 3-DOF model); its twist
    is restrained when every free rotation axis is perpendicular to the bar (e.g. ``"clamped"``, or
    ``"xyzxx"`` on a bar along x: twist held, bending free). ``"xyzyyzz"`` on a bar along x frees the
    rotation about the bar axis: the twist is free.
    """
    free = [np.eye(3)[k] for k in range(3) if not code[3 + k]]
    bend = bool(np.all(code[3:]))
    twist = all(abs(float(f @ tangent)) < 1e-6 for f in free)
    return bend, twist


def _rotate(v, axis, angle):
    """Rodrigues rotation of the rows of v (c, 3) about unit axes (c, 3) by angles (c,), rad."""
    c, sn = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return v * c + _cross(axis, v) * sn + axis * (_dot(axis, v)[:, None] * (1.0 - c))


def tilt_frames(t, nrm, rot):
    """Clamp frames (t, n) (c, 3) tilted by the rotation vector r_n n + r_g g (g = t × n), rot (c, 3) =
    (r_t, r_n, r_g) rad (r_t, the turn about the tangent, is applied by the erection's steps)."""
    g = _cross(t, nrm)
    rv = rot[:, 1:2] * nrm + rot[:, 2:3] * g
    ang = np.sqrt(_dot(rv, rv))
    tilt = ang > 0
    if not tilt.any():
        return t, nrm
    ax = np.where(tilt[:, None], rv / np.where(tilt, ang, 1.0)[:, None], 0.0)
    return _rotate(t, ax, ang), _rotate(nrm, ax, ang)


def clamp_frames(model: StructuralModel, sup: np.ndarray, el: np.ndarray, ct: np.ndarray, ep, eq, elem):
    """(c, 2, 3) tilted clamp frames (t, n) of clamps at supports ``sup`` (c,) on model elements ``el`` (c,),
    tangents ``ct`` (c, 3) away from the support; the 3-DOF rods' edges ``ep, eq, elem``. n: the support's
    section normal, else the element's start director at the model's geometry (initial_directors) turned
    onto the clamp tangent, as the twisting rods do."""
    nrm = model.support_normals[sup].copy()
    missing = ~np.all(np.isfinite(nrm), axis=1)
    if missing.any():
        x = model.nodes
        d1 = initial_directors(model, x, ep, eq, elem)
        pos = np.searchsorted(elem, el[missing])  # the edges are in model element order
        te = x[eq[pos]] - x[ep[pos]]
        te /= np.linalg.norm(te, axis=1)[:, None]
        tg = ct[missing] * np.sign(_dot(te, ct[missing]))[:, None]
        nrm[missing] = transport(d1[pos], te, tg)
    nrm -= ct * _dot(nrm, ct)[:, None]
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    t2, n2 = tilt_frames(ct, nrm, model.support_rotations[sup])
    return np.stack([t2, n2], axis=1)


def _series(stiff, W, k):
    """Vertex weight (v,) in series with rotational springs k (v,) (0: rigid): the vertex's rotational
    stiffness 2 B / W and the spring k add as compliances."""
    with np.errstate(divide="ignore"):
        return np.where(k > 0, 0.5 * W / (0.5 * W / np.where(stiff > 0, stiff, 1.0) + 1.0 / np.where(k > 0, k, 1.0)),
                        stiff) * (stiff > 0)


def _support_frames(model, ghosts, tg, dg, d1s, t_s, elem, align):
    """The ghosts' tangents and directors (g, 3) with the supports' given section normals and tilts; with
    ``align``, the start directors (e, 3) of a member clamped with a given normal turned about the
    elements' tangents so that its section starts in the clamp's orientation (its first such clamp)."""
    sg = np.array([gh[8] for gh in ghosts], dtype=np.int64)
    sgn = np.array([1.0 if gh[1] == 0 else -1.0 for gh in ghosts])[:, None]
    given = np.all(np.isfinite(model.support_normals[sg]), axis=1)
    tilted = np.any(model.support_rotations[sg, 1:] != 0, axis=1)
    if not (given.any() or tilted.any()):
        return tg, dg, d1s
    dg = dg.copy()
    nv = model.support_normals[sg[given]]
    nv = nv - tg[given] * _dot(nv, tg[given])[:, None]
    dg[given] = nv / np.linalg.norm(nv, axis=1)[:, None]
    t2, n2 = tilt_frames(sgn * tg, dg, model.support_rotations[sg])
    tg, dg = sgn * t2, n2
    if align and given.any():
        d1s = d1s.copy()
        em = model.element_member[elem]
        done = set()
        for g in np.flatnonzero(given):
            edge = ghosts[g][0]
            if em[edge] in done:
                continue
            done.add(em[edge])
            t = t_s[edge:edge + 1]
            want = transport(dg[g:g + 1], tg[g:g + 1], t)
            ang = _angle(_dot(_cross(d1s[edge:edge + 1], want), t), _dot(d1s[edge:edge + 1], want))
            idx = np.flatnonzero(em == em[edge])
            d1s[idx] = _rotate(d1s[idx], t_s[idx], np.full(len(idx), ang[0]))
    return tg, dg, d1s


def _end_tangent(model, node, nb, s, x):
    t = model.support_tangents[s]
    if not np.all(np.isfinite(t)):
        t = x[nb] - x[node]
    return t / np.linalg.norm(t)


def needs_torsion(model: StructuralModel, include_bracing: bool = False) -> str:
    """Why the model needs the 4-DOF rods ('' if the 3-DOF model is exact): an anisotropic section, or a
    bar whose twist is restrained at both ends (only then can an isotropic bar carry a torque: it is
    constant along the bar and zero at an end free in twist, see gscad.analysis.relax). Closed rings
    stay on the 3-DOF path (a non-planar ring would carry the torque of its writhe: force torsion=True)."""
    active = [k for k in range(len(model.members)) if include_bracing or model.kinds[k] != "brace"]
    for k in active:
        sec = model.member_section(k)
        if abs(sec.I_n - sec.I_g) > 1e-12 * sec.I:
            return f"member {k} has an anisotropic section (I_n != I_g)"
    restr = model.restraints()
    turned = np.flatnonzero(model.support_rotations[:, 0] != 0)
    if len(turned):
        return f"support {int(turned[0])} has an imposed rotation about its tangent"
    uneven = np.flatnonzero(model.support_springs[:, 4] != model.support_springs[:, 5])
    if len(uneven):
        return f"support {int(uneven[0])} has bending springs of unequal stiffness (k_n != k_g)"
    sup = {int(nd): s for s, nd in enumerate(model.supports)}
    for k in active:
        mb = model.members[k]
        if model.closed(k):
            continue
        held = 0
        for end, nb in ((0, 1), (-1, -2)):
            s = sup.get(int(mb[end]))
            if s is not None and restr[mb[end], 3:].any():
                t = _end_tangent(model, mb[end], mb[nb], s, model.nodes)
                held += end_restraints(restr[mb[end]], t)[1]
        if held == 2:
            return f"member {k} has its twist restrained at both ends"
    return ""


@dataclass
class TwistState:
    """Positions x (n, 3), twist angles theta (e,), frozen tangents th (e, 3) and directors ah (e, 3)."""

    x: np.ndarray
    theta: np.ndarray
    th: np.ndarray
    ah: np.ndarray

    def copy(self) -> "TwistState":
        return TwistState(self.x.copy(), self.theta.copy(), self.th.copy(), self.ah.copy())


@dataclass
class TwistSystem:
    """Vectorised 4-DOF stencils of a StructuralModel (edges = active elements, + ghost edges at clamps)."""

    n: int
    ep: np.ndarray  # (e,) edge start node
    eq: np.ndarray
    elem: np.ndarray  # (e,) model element of each edge
    l0: np.ndarray
    EA: np.ndarray
    EImax: np.ndarray  # (e,) max(EI_n, EI_g)
    tg: np.ndarray  # (g, 3) ghost tangents
    dg: np.ndarray  # (g, 3) ghost directors
    theta_g: np.ndarray  # (g,) imposed ghost rotation (support rotation), rad
    ghost_rot: np.ndarray  # (g,) full support rotation of each ghost (for stepping), rad
    v0: np.ndarray  # (v,) first edge of each vertex (>= e: ghost e + k)
    v1: np.ndarray
    vh: np.ndarray  # (v,) nodes h i j (n = no node, beside a ghost)
    vi: np.ndarray
    vj: np.ndarray
    W: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    GJ: np.ndarray
    wbar: np.ndarray  # (v, 4)
    mbar: np.ndarray  # (v,)
    fixed: np.ndarray  # (n, 3) bool
    elem_vertex: np.ndarray  # (E_model, 2) vertex at the start / end of each model element (-1 none)
    inc: sp.csr_matrix  # (n, e) +1 at eq, -1 at ep
    vscatter: sp.csr_matrix  # (e + g, 2v) vertex side -> edge
    d1_start: np.ndarray  # (e, 3) initial material directors
    kn: np.ndarray | None = None  # (p,) node of each translational support spring (see RodSystem)
    kd: np.ndarray | None = None  # (p,) its axis 0..2
    kk: np.ndarray | None = None  # (p,) its stiffness, N/m
    ka: np.ndarray | None = None  # (p,) its anchor coordinate, m

    @property
    def e(self) -> int:
        return len(self.ep)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(cls, model: StructuralModel, x0: np.ndarray, include_bracing: bool = False,
              rest_shape: str = "straight", support_rotations: np.ndarray | None = None,
              directors: np.ndarray | None = None) -> "TwistSystem":
        E, G = model.material.E, model.material.G
        n = model.n_nodes
        active = [k for k in range(len(model.members)) if include_bracing or model.kinds[k] != "brace"]
        if not active:
            raise InputError("the model has no bar to relax (only bracing): add bars")
        starts = np.concatenate([[0], np.cumsum([len(mb) - 1 for mb in model.members])])
        restr = model.rigid_restraints()
        sup = {int(nd): s for s, nd in enumerate(model.supports)}
        rot = model.support_rotations[:, 0] + (0.0 if support_rotations is None else support_rotations)
        ep, eq, elem, B1e, B2e, GJe, EAe = [], [], [], [], [], [], []
        V = {k: [] for k in ("v0", "v1", "h", "i", "j", "B1", "B2", "GJ")}
        ghosts = []  # (edge, end, tangent, bend, twist, rotation)
        ne_tot = 0
        for k in active:
            mb = model.members[k]
            ne = len(mb) - 1
            sec = model.member_section(k)
            if not (sec.J > 0 and np.isfinite(sec.J)):
                raise InputError(f"member {k}: the section's torsion constant J = {sec.J:g} m⁴ must be > 0")
            ids = ne_tot + np.arange(ne)
            ep.append(mb[:-1]); eq.append(mb[1:]); elem.append(starts[k] + np.arange(ne))
            b1, b2, gj = E * sec.I_n, E * sec.I_g, G * sec.J
            B1e.append(np.full(ne, b1)); B2e.append(np.full(ne, b2)); GJe.append(np.full(ne, gj))
            EAe.append(np.full(ne, E * sec.A))
            if model.closed(k):
                js = range(ne)
            else:
                js = range(1, ne)
            for j in js:
                V["v0"].append(ids[(j - 1) % ne]); V["v1"].append(ids[j])
                V["h"].append(mb[(j - 1) % ne]); V["i"].append(mb[j]); V["j"].append(mb[j + 1])
                V["B1"].append(b1); V["B2"].append(b2); V["GJ"].append(gj)
            if not model.closed(k):
                for end, nb in ((0, 1), (-1, -2)):
                    node = int(mb[end])
                    s = sup.get(node)
                    if s is None or not restr[node, 3:].any():
                        continue
                    ct = _end_tangent(model, node, int(mb[nb]), s, model.nodes)
                    bend, twist = end_restraints(restr[node], ct)
                    if bend or twist:
                        ghosts.append((ids[0] if end == 0 else ids[-1], end, ct if end == 0 else -ct,
                                       b1 if bend else 0.0, b2 if bend else 0.0, gj if twist else 0.0,
                                       float(rot[s]) if end == 0 else -float(rot[s]), int(mb[nb]), s))
            ne_tot += ne
        ep = np.concatenate(ep); eq = np.concatenate(eq); elem = np.concatenate(elem)
        e = len(ep)
        straight = rest_shape != "start"
        l0 = model.rest_lengths[elem] if straight else np.linalg.norm(x0[eq] - x0[ep], axis=1)
        # ghost vertices
        for g, (edge, end, tgv, b1, b2, gj, _r, nb, _s) in enumerate(ghosts):
            if end == 0:
                V["v0"].append(e + g); V["v1"].append(edge); V["h"].append(n); V["i"].append(ep[edge])
                V["j"].append(eq[edge])
            else:
                V["v0"].append(edge); V["v1"].append(e + g); V["h"].append(ep[edge]); V["i"].append(eq[edge])
                V["j"].append(n)
            V["B1"].append(b1); V["B2"].append(b2); V["GJ"].append(gj)
        v0 = np.asarray(V["v0"], dtype=np.int64); v1 = np.asarray(V["v1"], dtype=np.int64)
        nv = len(v0)
        ng = len(ghosts)
        lext = np.concatenate([l0, np.zeros(ng)])
        W = (np.where(v0 >= e, 0.0, lext[np.minimum(v0, e - 1)])
             + np.where(v1 >= e, 0.0, lext[np.minimum(v1, e - 1)]))
        t_s = (x0[eq] - x0[ep]) / np.linalg.norm(x0[eq] - x0[ep], axis=1)[:, None]
        if directors is None:
            d1s = initial_directors(model, x0, ep, eq, elem)
        else:  # continue from a previous run (ErectedShape.directors, model element order)
            d1s = np.asarray(directors, dtype=float).reshape(-1, 3)[elem].copy()
            unknown = ~np.any(d1s, axis=1)  # zero rows: elements the previous run left out (bracing)
            if unknown.any():
                d1s[unknown] = initial_directors(model, x0, ep, eq, elem)[unknown]
            d1s = d1s - t_s * np.sum(d1s * t_s, axis=1)[:, None]
            nd = np.linalg.norm(d1s, axis=1)
            if not np.all(nd > 1e-9):
                raise InputError("directors must give, for every element, a direction not along the element")
            d1s = d1s / nd[:, None]
        tg = np.array([gh[2] for gh in ghosts], dtype=float).reshape(-1, 3)
        dg = np.zeros((ng, 3))
        if ng:  # the support frames: the end elements' frames at the model's geometry, turned to the clamp
            eg = np.array([gh[0] for gh in ghosts], dtype=np.int64)
            xm = model.nodes
            same = directors is None and np.array_equal(x0, xm)
            d1m = d1s if same else initial_directors(model, xm, ep, eq, elem)
            tm = (xm[eq] - xm[ep]) / np.linalg.norm(xm[eq] - xm[ep], axis=1)[:, None]
            dg = transport(d1m[eg], tm[eg], tg)
            dg /= np.linalg.norm(dg, axis=1)[:, None]
            tg, dg, d1s = _support_frames(model, ghosts, tg, dg, d1s, t_s, elem, directors is None)
            gv = np.flatnonzero((v0 >= e) | (v1 >= e))  # the ghost vertices, in ghost order
            kr = model.support_springs[[gh[8] for gh in ghosts]]
            B1, B2, GJ = (np.asarray(V[k], dtype=float) for k in ("B1", "B2", "GJ"))
            B1[gv] = _series(B1[gv], W[gv], kr[:, 5])  # E I_n: bending in the (t, n) plane, about g
            B2[gv] = _series(B2[gv], W[gv], kr[:, 4])
            GJ[gv] = _series(GJ[gv], W[gv], kr[:, 3])
            V["B1"], V["B2"], V["GJ"] = B1, B2, GJ
        ghost_rot = np.array([gh[6] for gh in ghosts], dtype=float)
        fixed = restr[:, :3].copy()
        ar = np.arange(e)
        inc = sp.csr_matrix((np.r_[np.ones(e), -np.ones(e)], (np.r_[eq, ep], np.r_[ar, ar])), shape=(n, e))
        cols = np.arange(2 * nv)
        vscatter = sp.csr_matrix((np.ones(2 * nv), (np.r_[v0, v1], cols)), shape=(e + ng, 2 * nv))
        evert = -np.ones((model.n_elements, 2), dtype=np.int64)
        real0 = v0 < e
        real1 = v1 < e
        evert[elem[v0[real0]], 1] = np.flatnonzero(real0)
        evert[elem[v1[real1]], 0] = np.flatnonzero(real1)
        EImax = np.maximum(np.concatenate(B1e), np.concatenate(B2e))
        sysm = cls(n=n, ep=ep, eq=eq, elem=elem, l0=l0, EA=np.concatenate(EAe), EImax=EImax, tg=tg, dg=dg,
                   theta_g=np.zeros(ng), ghost_rot=ghost_rot, v0=v0, v1=v1,
                   vh=np.asarray(V["h"], dtype=np.int64), vi=np.asarray(V["i"], dtype=np.int64),
                   vj=np.asarray(V["j"], dtype=np.int64), W=W, B1=np.asarray(V["B1"], dtype=float),
                   B2=np.asarray(V["B2"], dtype=float), GJ=np.asarray(V["GJ"], dtype=float),
                   wbar=np.zeros((nv, 4)), mbar=np.zeros(nv), fixed=fixed, elem_vertex=evert, inc=inc,
                   vscatter=vscatter, d1_start=d1s)
        kn, kd = np.nonzero(model.support_springs[:, :3] > 0)
        if len(kn):
            sysm.kn, sysm.kd = model.supports[kn], kd
            sysm.kk, sysm.ka = model.support_springs[kn, kd], model.support_targets[kn, kd]
        if not straight:  # the start geometry is stress-free: its curvatures and twists are the rest values
            st = sysm.initial_state(x0)
            _, info = sysm._vertices(sysm._edge_frames(st), st, grad=False)
            sysm.wbar = info[1].copy()
            sysm.mbar = info[2].copy()
        return sysm

    def initial_state(self, x: np.ndarray) -> TwistState:
        d = x[self.eq] - x[self.ep]
        t = d / np.linalg.norm(d, axis=1)[:, None]
        return TwistState(x.copy(), np.zeros(self.e), t, self.d1_start.copy())

    def set_step(self, fraction: float) -> None:
        """Apply ``fraction`` of the imposed support rotations."""
        self.theta_g = self.ghost_rot * float(fraction)

    def state_from(self, x: np.ndarray, directors: np.ndarray) -> TwistState:
        """State with material directors (e, 3) (theta = 0, frames frozen there)."""
        d = x[self.eq] - x[self.ep]
        t = d / np.linalg.norm(d, axis=1)[:, None]
        a = directors - t * np.sum(directors * t, axis=1)[:, None]
        return TwistState(x.copy(), np.zeros(self.e), t, a / np.linalg.norm(a, axis=1)[:, None])

    # ------------------------------------------------------------------ evaluation
    def _edge_frames(self, st: TwistState, x=None, theta=None):
        x = st.x if x is None else x
        theta = st.theta if theta is None else theta
        d = np.concatenate([x[self.eq] - x[self.ep], self.tg.astype(x.dtype)])
        th = np.concatenate([theta, self.theta_g.astype(theta.dtype)])
        return frames(d, th, np.concatenate([st.th, self.tg]), np.concatenate([st.ah, self.dg])), th

    def _vertices(self, Fth, st, grad=True):
        F, th = Fth
        F0 = (None, F[1][self.v0], F[2][self.v0], None, F[4][self.v0], F[5][self.v0])  # t, a, d1, d2
        F1 = (None, F[1][self.v1], F[2][self.v1], None, F[4][self.v1], F[5][self.v1])
        return vertex(F0, F1, th[self.v0], th[self.v1], self.W, self.B1, self.B2, self.GJ, self.wbar,
                      self.mbar, grad=grad)

    def refresh(self, st: TwistState) -> None:
        """Time-parallel transport: freeze the frames at the current positions."""
        d = st.x[self.eq] - st.x[self.ep]
        t = d / np.sqrt(_dot(d, d))[:, None]
        a = transport(st.ah, st.th, t)
        st.ah = a / np.sqrt(_dot(a, a))[:, None]
        st.th = t

    def gradient(self, st: TwistState):
        """dE/dx (n, 3), dE/dθ (e,), axial forces N (e,), vertex info (kb, e, m)."""
        Fth = self._edge_frames(st)
        F = Fth[0]
        energy, info, A0, A1 = self._vertices(Fth, st)
        G = np.hstack([np.vstack([A0[k], A1[k]]) for k in range(4)] + [np.r_[A0[4], A1[4]][:, None]])
        Ge = self.vscatter @ G
        e = self.e
        gd, gth = frames_back(tuple(f[:e] for f in F), st.th, st.ah, Ge[:e, 0:3], Ge[:e, 3:6], Ge[:e, 6:9],
                              Ge[:e, 9:12])
        gth = gth + Ge[:e, 12]
        ln, t = F[0][:e], F[1][:e]
        N = self.EA * (ln - self.l0) / self.l0
        gd = gd + _col(N) * t
        gx = self.inc @ gd
        if self.kn is not None:
            gx[self.kn, self.kd] += self.kk * (st.x[self.kn, self.kd] - self.ka)
        return gx, gth, N, info

    def spring_reactions(self, x: np.ndarray) -> np.ndarray:
        """(n, 3) forces of the translational support springs on the structure, -k (x - target), N."""
        out = np.zeros((self.n, 3))
        if self.kn is not None:
            out[self.kn, self.kd] = -self.kk * (x[self.kn, self.kd] - self.ka)
        return out

    def energy(self, st: TwistState, x=None, theta=None) -> float:
        x = st.x if x is None else x
        Fth = self._edge_frames(st, x, theta)
        ev, _ = self._vertices(Fth, st, grad=False)
        e = axial_energy(x[self.ep], x[self.eq], self.l0, self.EA).sum() + ev.sum()
        if self.kn is not None:
            e += 0.5 * (self.kk * (x[self.kn, self.kd] - self.ka) ** 2).sum()
        return float(e)

    def masses(self, st: TwistState, N: np.ndarray, info, safety: float = 2.0):
        """Fictitious masses for a unit time step: (n,) translational, (e,) rotational (Gershgorin bounds)."""
        d = st.x[self.eq] - st.x[self.ep]
        ln = np.sqrt(_dot(d, d))
        kb = np.sqrt(_dot(info[0], info[0]))
        wb = np.sqrt(np.sum(self.wbar**2, axis=1))
        dB = np.abs(self.B1 - self.B2)
        Bm = np.maximum(self.B1, self.B2)
        # θ-θ: twist stencil 2GJ/W (1, -1) and the frame dependence of the anisotropic bending
        kt = 4.0 * self.GJ / self.W + 2.0 * (dB * kb * kb + Bm * wb * kb) / self.W
        # θ-x coupling (reference twist and material curvatures), split between the two rows
        kx = (self.GJ * kb + 2.0 * dB * kb + 2.0 * Bm * wb) / self.W
        lv = np.concatenate([ln, np.ones(len(self.tg))])
        lmin = np.minimum(lv[self.v0], lv[self.v1])
        rows = np.r_[self.v0, self.v1]
        kt_e = np.bincount(rows, np.r_[kt + 3 * kx, kt + 3 * kx], len(lv))[: self.e]
        k = self.EA / self.l0 + np.abs(N) / ln + 4.0 * self.EImax / ln**3
        m = np.bincount(self.ep, k, self.n) + np.bincount(self.eq, k, self.n)
        if self.kn is not None:
            m += np.bincount(self.kn, self.kk, self.n)
        kxn = kx / lmin**2
        for nodes in (self.vh, self.vi, self.vj):
            m += np.bincount(nodes, kxn, self.n + 1)[: self.n]
        m = safety * 0.5 * m
        m[m == 0] = 1.0
        mt = safety * 0.25 * kt_e
        mt[mt == 0] = 1.0
        return m, mt

    def hessian(self, st: TwistState, symmetrize: bool = True) -> sp.csr_matrix:
        """d²E/d(x, θ)² ((3n + e) square), frames frozen at ``st``, exact by complex step (``symmetrize``:
        return (K + Kᵀ)/2, which only removes round-off)."""
        n, e = self.n, self.e
        rows, cols, vals = [], [], []

        def add(dof, H):
            m, k = dof.shape
            r = np.repeat(dof, k, axis=1).ravel()
            c = np.tile(dof, (1, k)).ravel()
            v = H.ravel()
            ok = (r >= 0) & (c >= 0)
            rows.append(r[ok]); cols.append(c[ok]); vals.append(v[ok])

        # axial stencils
        X = np.stack([st.x[self.ep], st.x[self.eq]], axis=1).astype(complex)
        H = np.empty((e, 6, 6))
        for c in range(6):
            Xc = X.copy()
            Xc[:, c // 3, c % 3] += 1j * _H
            gp, gq, _ = axial_grad(Xc[:, 0], Xc[:, 1], self.l0, self.EA)
            H[:, :, c] = np.hstack([gp, gq]).imag / _H
        add(np.hstack([3 * self.ep[:, None] + np.arange(3), 3 * self.eq[:, None] + np.arange(3)]), H)
        # vertex stencils: x_h, x_i, x_j, θ0, θ1
        nv = len(self.v0)
        if nv:
            g0 = self.v0 >= e
            g1 = self.v1 >= e
            xe = np.vstack([st.x, np.zeros((1, 3))])
            X = np.stack([xe[self.vh], xe[self.vi], xe[self.vj]], axis=1).astype(complex)
            thx = np.concatenate([st.theta, self.theta_g])
            T = np.stack([thx[self.v0], thx[self.v1]], axis=1).astype(complex)
            thf = np.concatenate([st.th, self.tg])
            ahf = np.concatenate([st.ah, self.dg])
            tg0 = thf[self.v0]
            tg1 = thf[self.v1]
            H = np.empty((nv, 11, 11))
            for c in range(11):
                Xc, Tc = X.copy(), T.copy()
                if c < 9:
                    Xc[:, c // 3, c % 3] += 1j * _H
                else:
                    Tc[:, c - 9] += 1j * _H
                d0 = np.where(g0[:, None], tg0, Xc[:, 1] - Xc[:, 0])
                d1 = np.where(g1[:, None], tg1, Xc[:, 2] - Xc[:, 1])
                F0 = frames(d0, Tc[:, 0], tg0, ahf[self.v0])
                F1 = frames(d1, Tc[:, 1], tg1, ahf[self.v1])
                _, _, A0, A1 = vertex(F0, F1, Tc[:, 0], Tc[:, 1], self.W, self.B1, self.B2, self.GJ,
                                      self.wbar, self.mbar)
                gd0, gt0 = frames_back(F0, tg0, ahf[self.v0], *A0[:4])
                gd1, gt1 = frames_back(F1, tg1, ahf[self.v1], *A1[:4])
                gd0 = np.where(g0[:, None], 0.0, gd0)
                gd1 = np.where(g1[:, None], 0.0, gd1)
                G = np.hstack([-gd0, gd0 - gd1, gd1, (gt0 + A0[4])[:, None], (gt1 + A1[4])[:, None]])
                H[:, :, c] = G.imag / _H
            nd = np.stack([self.vh, self.vi, self.vj], axis=1)
            ndof = np.where(nd[:, :, None] < n, 3 * nd[:, :, None] + np.arange(3), -1).reshape(nv, 9)
            tdof = np.stack([np.where(g0, -1, 3 * n + self.v0), np.where(g1, -1, 3 * n + self.v1)], axis=1)
            add(np.hstack([ndof, tdof]), H)
        if self.kn is not None:
            add((3 * self.kn + self.kd)[:, None], np.asarray(self.kk, dtype=float))
        r = np.concatenate(rows); c = np.concatenate(cols); v = np.concatenate(vals)
        K = sp.coo_matrix((v, (r, c)), shape=(3 * n + e, 3 * n + e)).tocsr()
        return 0.5 * (K + K.T) if symmetrize else K

    # ------------------------------------------------------------------ results
    def vertex_torque(self, info) -> np.ndarray:
        """Twisting moment (v,) at every vertex, N·m, about the member direction: 2 GJ m / W."""
        return 2.0 * self.GJ * info[2] / self.W


def initial_directors(model: StructuralModel, x: np.ndarray, ep, eq, elem) -> np.ndarray:
    """(e, 3) unit directors ⟂ the edges: the net's normal at the start geometry, else +z.

    Node normals come from the model's panels (sum of the cells' diagonal cross products), else from
    the crossings (cross product of the crossing members' tangents); an element takes the mean of its
    end nodes, an element without any takes the nearest one along its member, and a member without any
    (a lone polyline) the direction closest to +z (+x for a vertical element) projected ⟂ t. The signs
    are then made continuous along each member.
    """
    n = len(x)
    t = x[eq] - x[ep]
    t /= np.linalg.norm(t, axis=1)[:, None]
    nn = np.zeros((n, 3))
    panels = model.panels if model.panels is not None else np.zeros((0, 4), dtype=np.int64)
    if len(panels):
        P = x[panels]
        pn = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
        ref = pn.sum(axis=0)
        pn *= np.where(pn @ ref < 0, -1.0, 1.0)[:, None]
        for c in range(4):
            np.add.at(nn, panels[:, c], pn)
    else:  # crossings: the cross product of the tangents of the two families
        tn = np.zeros((n, 3))
        em = model.element_member[elem]
        seen: dict[int, int] = {}
        for idx in range(len(ep)):
            for node in (int(ep[idx]), int(eq[idx])):
                prev = seen.setdefault(node, idx)
                if em[prev] != em[idx] and not np.any(tn[node]):
                    tn[node] = np.cross(t[prev], t[idx])
        ref = tn.sum(axis=0)
        if np.linalg.norm(ref) == 0:
            ref = np.array([0.0, 0.0, 1.0])
        tn *= np.where(tn @ ref < 0, -1.0, 1.0)[:, None]
        nn = tn
    ne = nn[ep] + nn[eq]
    ne -= t * np.sum(ne * t, axis=1)[:, None]
    good = np.linalg.norm(ne, axis=1) > 1e-9
    z = np.where(np.abs(t[:, 2:3]) < 1 - 1e-9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    fallback = z - t * np.sum(z * t, axis=1)[:, None]
    d = np.where(good[:, None], ne, 0.0)
    em = model.element_member[elem]
    for k in np.unique(em):
        idx = np.flatnonzero(em == k)
        gi = idx[good[idx]]
        if len(gi) == 0:
            d[idx] = fallback[idx]
        elif len(gi) < len(idx):
            pos = np.searchsorted(idx, gi)
            near = gi[np.abs(np.arange(len(idx))[:, None] - pos[None, :]).argmin(axis=1)]
            bad = idx[~good[idx]]
            d[bad] = transport(d[near[~good[idx]]] / np.linalg.norm(d[near[~good[idx]]], axis=1)[:, None],
                               t[near[~good[idx]]], t[bad])
        d[idx] /= np.linalg.norm(d[idx], axis=1)[:, None]
        # continuity of the sign along the member
        if len(idx) > 1:
            s = np.sign(np.sum(d[idx[1:]] * d[idx[:-1]], axis=1))
            s[s == 0] = 1.0
            d[idx[1:]] *= np.cumprod(s)[:, None]
    d -= t * np.sum(d * t, axis=1)[:, None]
    return d / np.linalg.norm(d, axis=1)[:, None]
