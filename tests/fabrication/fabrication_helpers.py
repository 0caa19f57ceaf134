"""Test grids in closed form for the fabrication tests (imported by the tests and by conftest.py).

The compass stage is not needed: on a developable surface the compass net is the image of a square
(or rhombic) lattice under the unrolling (REFERENCES.md), so the nodes are known exactly.

* ``plane_grid``: a rhombic lattice of pitch w and angle alpha on a tilted plane, cut by an oblique
  plane. Every bar is straight; lengths are chords.
* ``cylinder_grid``: the unrolled square grid on a cylinder of radius R whose axis is the y axis
  (barrel vault, x = R sin(theta), z = R cos(theta)): node (i, j) at arc length (i - i0) w around
  the circle and (j - j0) w along the generator; cut by the plane z = h, so family-0 bars (around)
  end at theta = ±arccos(h / R), exactly.

``mini_trim`` is a stand-in for gscad.compass.trim: it cuts each bar segment that crosses the cutting
surface by bisection on the straight uv segment between its two nodes (on both surfaces above a bar
segment is an iso-line or a straight line of the parameters, so the cut point is exact).
"""

from __future__ import annotations

import math

import numpy as np
from OCP.Geom import Geom_CylindricalSurface, Geom_RectangularTrimmedSurface
from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

from gscad.compass.grid import Grid, NodeStatus, TrimmedBar, TrimmedGrid
from gscad.surfaces import Surface
from gscad.surfaces.domain import Plane

R = 5.0  # cylinder radius, m
H = 1.0  # cutting plane z = H
W = 1.0  # pitch, m


class HalfSpace:
    """Tiny cutting object: keeps n . (x - p) > 0."""

    def __init__(self, point, normal):
        self.point = np.asarray(point, float)
        n = np.asarray(normal, float)
        self.normal = n / np.linalg.norm(n)

    def signed_distance(self, xyz):
        return (np.asarray(xyz, float) - self.point) @ self.normal

    def to_dict(self):
        return {"type": "plane", "point": self.point.tolist(), "normal": self.normal.tolist()}


def mini_trim(grid: Grid, cutting) -> TrimmedGrid:
    valid = grid.valid
    sd = np.full(grid.shape, -1.0)
    sd[valid] = cutting.signed_distance(grid.nodes[valid])
    kept = valid & (sd > 0)
    status = grid.status.copy()
    status[valid & ~kept] = NodeStatus.TRIMMED
    nodes = grid.nodes.copy()
    nodes[~kept] = np.nan

    def cross(a, b):  # a kept, b cut away: bisection on the uv segment
        ua, ub = grid.uv[tuple(a)], grid.uv[tuple(b)]
        lo, hi = 0.0, 1.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            uv = ua + mid * (ub - ua)
            if cutting.signed_distance(grid.surface.evaluate(uv[0], uv[1])) > 0:
                lo = mid
            else:
                hi = mid
        uv = ua + lo * (ub - ua)
        return uv, grid.surface.evaluate(uv[0], uv[1])

    bars, sup, sup_uv, sup_bar, sup_end = [], [], [], [], []
    for bar in grid.bars():
        k = kept[bar.nodes[:, 0], bar.nodes[:, 1]]
        v = np.concatenate([[False], k, [False]]).astype(np.int8)
        d = np.diff(v)
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
            s_cut = a > 0 and valid[tuple(bar.nodes[a - 1])]
            e_cut = b < len(bar.nodes) and valid[tuple(bar.nodes[b])]
            if b - a < 2 and not (s_cut or e_cut):
                continue
            idx = bar.nodes[a:b]
            pts = list(grid.nodes[idx[:, 0], idx[:, 1]])
            uvs = list(grid.uv[idx[:, 0], idx[:, 1]])
            sk = ek = "free"
            se = ee = 0.0
            bid = len(bars)
            if s_cut:
                uv, p = cross(bar.nodes[a], bar.nodes[a - 1])
                pts.insert(0, p), uvs.insert(0, uv)
                sk, se = "support", float(np.linalg.norm(p - pts[1]))
                sup.append(p), sup_uv.append(uv), sup_bar.append(bid), sup_end.append(0)
            if e_cut:
                uv, p = cross(bar.nodes[b - 1], bar.nodes[b])
                pts.append(p), uvs.append(uv)
                ek, ee = "support", float(np.linalg.norm(p - pts[-2]))
                sup.append(p), sup_uv.append(uv), sup_bar.append(bid), sup_end.append(1)
            bars.append(TrimmedBar(bar.family, bar.index, idx, np.array(pts), np.array(uvs), sk, ek, se, ee))
    return TrimmedGrid(grid, cutting, nodes, status, bars, np.array(sup).reshape(-1, 3),
                       np.array(sup_uv).reshape(-1, 2), np.array(sup_bar, int), np.array(sup_end, int))


def cylinder_surface(radius: float = R, half_angle: float = 1.9, half_length: float = 8.0) -> Surface:
    # main direction +y, x-direction +z: S(u, v) = (R sin u, v, R cos u)
    cyl = Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 1, 0), gp_Dir(0, 0, 1)), radius)
    return Surface(Geom_RectangularTrimmedSurface(cyl, -half_angle, half_angle, -half_length, half_length))


def make_cylinder_grid(ni_half: int = 8, nj: int = 7, radius: float = R, h: float = H, w: float = W,
                       cutting=None) -> TrimmedGrid:
    surface = cylinder_surface(radius)
    i = np.arange(2 * ni_half + 1)
    j = np.arange(nj)
    i0, j0 = ni_half, nj // 2
    th = (i - i0) * w / radius
    y = (j - j0) * w
    T, Y = np.meshgrid(th, y, indexing="ij")
    nodes = np.stack([radius * np.sin(T), Y, radius * np.cos(T)], -1)
    uv, _ = surface.closest_point(nodes)
    status = np.zeros(T.shape, np.int8)
    grid = Grid(nodes, uv, status, (i0, j0), w, surface)
    return mini_trim(grid, Plane(z=h) if cutting is None else cutting)


def make_plane_grid(ni: int = 9, nj: int = 8, w: float = W, alpha: float = math.pi / 2,
                    cutting=None) -> TrimmedGrid:
    """Rhombic lattice on the tilted plane through C spanned by e1, e2 (angle alpha)."""
    c = np.array([0.3, -0.2, 2.0])
    t1 = np.array([1.0, 0.0, 0.3]) / math.hypot(1.0, 0.3)
    t2 = np.cross(np.array([0.2, -0.3, 1.0]), t1)
    t2 /= np.linalg.norm(t2)
    e1 = t1
    e2 = math.cos(alpha) * t1 + math.sin(alpha) * t2
    size = 20.0
    poles = np.array([[c - size * t1 - size * t2, c - size * t1 + size * t2],
                      [c + size * t1 - size * t2, c + size * t1 + size * t2]])
    surface = Surface.from_poles(poles, None, [0, 0, 1, 1], [0, 0, 1, 1], 1, 1)
    i0, j0 = ni // 2, nj // 2
    I, J = np.meshgrid(np.arange(ni) - i0, np.arange(nj) - j0, indexing="ij")
    nodes = c + w * (I[..., None] * e1 + J[..., None] * e2)
    rel = nodes - (c - size * t1 - size * t2)
    uv = np.stack([rel @ t1 / (2 * size), rel @ t2 / (2 * size)], -1)
    grid = Grid(nodes, uv, np.zeros(I.shape, np.int8), (i0, j0), w, surface)
    if cutting is None:
        cutting = HalfSpace(c + np.array([0.0, 0.0, -0.35]) + 3.3 * t1, [-0.6, 0.25, 0.8])
    return mini_trim(grid, cutting)
