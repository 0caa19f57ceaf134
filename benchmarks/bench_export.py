"""Benchmark: STEP export of a ~1,000-bar gridshell with tube solids (target <= 60 s).

The grid: the unrolled square grid (pitch 1 m) on a barrel vault of radius 30 m, 68 x 68 nodes, with one
node missing in every ten along each line (a diagonal pattern), so every grid line breaks into bars of
8 m: 1,006 bars, 7.3 km of tube, with a 68 mm layer offset. Timed: layering (length measurement),
cutting list, building the tube solids, writing STEP; the baseline, in the same run, is the STEP of the
centre lines only (same assembly tree and writer, no sweeps).

Run: python benchmarks/bench_export.py [--n 68]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def barrel_grid(n: int = 68, radius: float = 30.0, w: float = 1.0):
    from OCP.Geom import Geom_CylindricalSurface, Geom_RectangularTrimmedSurface
    from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

    from gscad.compass.grid import Grid, NodeStatus, TrimmedBar, TrimmedGrid
    from gscad.surfaces import Surface

    half = (n // 2 + 1) * w / radius
    cyl = Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 1, 0), gp_Dir(0, 0, 1)), radius)
    surface = Surface(Geom_RectangularTrimmedSurface(cyl, -half, half, -(n // 2 + 1) * w, (n // 2 + 1) * w))
    i0 = j0 = n // 2
    I, J = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    th, y = (I - i0) * w / radius, (J - j0) * w
    nodes = np.stack([radius * np.sin(th), y, radius * np.cos(th)], -1)
    uv, _ = surface.closest_point(nodes)
    status = np.zeros((n, n), np.int8)
    status[(I + 3 * J) % 10 == 9] = NodeStatus.NOT_REACHED
    nodes[status > 1] = np.nan
    uv[status > 1] = np.nan
    grid = Grid(nodes, uv, status, (i0, j0), w, surface)
    bars = [TrimmedBar(b.family, b.index, b.nodes, b.points, grid.uv[b.nodes[:, 0], b.nodes[:, 1]])
            for b in grid.bars()]
    return TrimmedGrid(grid, None, grid.nodes.copy(), grid.status.copy(), bars, np.zeros((0, 3)),
                       np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=68)
    args = ap.parse_args()

    from gscad import _occ
    from gscad.fabrication.cutting_list import cutting_list
    from gscad.fabrication.layers import layered
    from gscad.fabrication.step import export_step, to_build123d

    tg = barrel_grid(args.n)
    t0 = time.perf_counter()
    lg = layered(tg, 0.068)
    t1 = time.perf_counter()
    cl = cutting_list(tg, layer_offset=0.068, measured=lg)
    t2 = time.perf_counter()
    print(f"bars: {len(lg.bars)} count")
    print(f"tube length: {cl.totals()['total_length']:.0f} m")
    print(f"layered (measure {len(lg.bars)} bars): {t1 - t0:.3f} s")
    print(f"cutting list: {t2 - t1:.3f} s")
    with tempfile.TemporaryDirectory() as tmp:
        t3 = time.perf_counter()
        export_step(lg, os.path.join(tmp, "axes.step"), solids=False)
        t4 = time.perf_counter()
        tree = to_build123d(lg, unit="m")  # metres, as export_step builds it: the sweeps alone
        t5 = time.perf_counter()
        export_step(tree, os.path.join(tmp, "grid.step"), unit="m")
        t6 = time.perf_counter()
        size = os.path.getsize(os.path.join(tmp, "grid.step"))
    del _occ
    solids_total = t6 - t4
    print(f"step centre lines (baseline): {t4 - t3:.2f} s")
    print(f"tube solids (sweeps): {t5 - t4:.2f} s")
    print(f"step write of solids: {t6 - t5:.2f} s")
    print(f"step with solids: {solids_total:.2f} s")
    print(f"step file: {size / 1e6:.1f} MB")
    print(f"ratio: {solids_total / (t4 - t3):.1f}")


if __name__ == "__main__":
    main()
