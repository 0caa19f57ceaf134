"""Vectorised surface evaluation against a Python loop of OCC calls, on 10,000 random points; and the
demo's "shape" and "domain and cut" stages (issue 13).

Prints `name: value unit` lines; the baselines are measured in the same run: the OCC loop for the
evaluation, and for the stages the numpy formulation of the fairing objective
(``_Model.reference_objective``, the objective of the fairing before the compiled kernel) and the
``import build123d`` the domain stage paid before its Cut made build123d objects on first use.
Run: python benchmarks/bench_surface.py [evaluation | stages] (default: both)
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time

import numpy as np
from OCP.Geom import Geom_SphericalSurface
from OCP.GeomLProp import GeomLProp_SLProps
from OCP.gp import gp_Ax3, gp_Pnt, gp_Vec

from gscad import _occ
from gscad.surfaces import Surface

N = 10_000
REPEAT = 20


def best_of(fn, repeat: int = REPEAT) -> float:
    """Best wall time of ``repeat`` runs, s (the least disturbed by other work on the machine)."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def occ_value_loop(s, u, v) -> np.ndarray:
    return np.array([s.Value(a, b).Coord() for a, b in zip(u.tolist(), v.tolist())])


def occ_d2_loop(s, u, v) -> np.ndarray:
    p, d = gp_Pnt(), [gp_Vec() for _ in range(5)]
    out = np.empty((u.size, 6, 3))
    for k, (a, b) in enumerate(zip(u.tolist(), v.tolist())):
        s.D2(a, b, p, *d)
        out[k, 0] = p.Coord()
        for m in range(5):
            out[k, m + 1] = d[m].Coord()
    return out  # P, Su, Sv, Suu, Svv, Suv


def occ_curvature_loop(s, u, v) -> np.ndarray:
    props = GeomLProp_SLProps(s, 2, 1e-9)
    out = np.empty((u.size, 2))
    for k, (a, b) in enumerate(zip(u.tolist(), v.tolist())):
        props.SetParameters(a, b)
        props.IsCurvatureDefined()  # required first on OCP 8.0.1.1
        out[k] = props.MaxCurvature(), props.MinCurvature()
    return out


def run(name: str, srf: Surface, rng: np.random.Generator) -> None:
    u0, u1, v0, v1 = srf.bounds
    u, v = rng.uniform(u0, u1, N), rng.uniform(v0, v1, N)
    occ = srf.occ

    t_occ = best_of(lambda: occ_value_loop(occ, u, v))
    t_np = best_of(lambda: srf.evaluate(u, v))
    print(f"{name} evaluate occ loop: {N / t_occ:,.0f} points/s")
    print(f"{name} evaluate gscad: {N / t_np:,.0f} points/s")
    print(f"{name} evaluate ratio: {t_occ / t_np:.1f}")

    t_occ = best_of(lambda: occ_d2_loop(occ, u, v))
    t_np = best_of(lambda: srf.derivatives(u, v, 2))
    ref = occ_d2_loop(occ, u, v)
    d = srf.derivatives(u, v, 2)
    mine = np.stack([d[:, 0, 0], d[:, 1, 0], d[:, 0, 1], d[:, 2, 0], d[:, 0, 2], d[:, 1, 1]], 1)
    rel = np.abs(mine - ref).max(axis=(0, 2)) / np.abs(ref).max(axis=(0, 2))
    print(f"{name} D2 occ loop: {N / t_occ:,.0f} points/s")
    print(f"{name} D2 gscad: {N / t_np:,.0f} points/s")
    print(f"{name} D2 ratio: {t_occ / t_np:.1f}")
    print(f"{name} D2 max relative difference: {rel.max():.2e}")

    t_occ = best_of(lambda: occ_curvature_loop(occ, u, v))
    t_np = best_of(lambda: srf.principal_curvatures(u, v))
    print(f"{name} curvature occ loop: {N / t_occ:,.0f} points/s")
    print(f"{name} curvature gscad: {N / t_np:,.0f} points/s")
    print(f"{name} curvature ratio: {t_occ / t_np:.1f}")


def load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


_DOMAIN_STAGE = """
import sys, time
from gscad import stages
from gscad.pipeline import Design
cfg = Design.demo().config
shaped = stages.shape(cfg)
t = time.perf_counter()
stages.domain(cfg, shaped)
t_domain = time.perf_counter() - t
imported = "build123d" in sys.modules
t = time.perf_counter()
import build123d
print(t_domain, imported, time.perf_counter() - t)
"""


def stages_section() -> None:
    """The demo's shape stage with the compiled fairing objective and with its numpy reference (same
    run), the cost of one objective + gradient evaluation both ways, and the domain stage as the demo
    runs it (a fresh process: its first call)."""
    from gscad import stages
    from gscad.pipeline import Design
    from gscad.surfaces import fairing

    cfg = Design.demo().config
    stages.shape(cfg)  # compiles the kernels (or loads them from numba's cache)
    calls = {"n": 0}
    kernel, reference = fairing._Model.objective, fairing._Model.reference_objective

    def counted(fn):
        def objective(self, d, lam):
            calls["n"] += 1
            return fn(self, d, lam)
        return objective

    out = {}
    for name, fn in (("numpy reference", reference), ("compiled kernel", kernel)):
        fairing._Model.objective = counted(fn)
        calls["n"] = 0
        print(f"# {load()}")
        t = time.perf_counter()
        shaped = stages.shape(cfg)
        out[name] = (time.perf_counter() - t, calls["n"], shaped)
    fairing._Model.objective = kernel
    for name, (t, n, shaped) in out.items():
        f = shaped.fairing
        print(f"shape stage, {name}: {t:.2f} s ({n} objective evaluations)")
        print(f"shape stage, {name}: worst radius after fairing {f.worst_radius_after:.6f} m, max deviation "
              f"{f.max_deviation:.6f} m, {f.iterations} iterations")
    a, b = (out[k][2].target.poles for k in ("numpy reference", "compiled kernel"))
    print(f"shape stage: largest pole difference between the two: {np.abs(a - b).max():.3e} m (the L-BFGS-B "
          "rounds end at maxiter, so round-off differences change the path)")
    print(f"shape stage ratio: {out['numpy reference'][0] / out['compiled kernel'][0]:.1f}")

    srf = out["compiled kernel"][2].original
    free = fairing._free_poles(srf, True)
    grid = fairing._sample_parameters(srf, None)
    model = fairing._Model(srf, free, grid[0], grid[1], 3.75, 0.97, 0.01 * max(srf.size, 3.75), 3.75)
    d = np.random.default_rng(1).normal(scale=0.05, size=len(free))
    with fairing._single_thread_blas():
        t_ref = best_of(lambda: model.reference_objective(d, 10.0), 50)
        t_ker = best_of(lambda: model.objective(d, 10.0), 50)
    print(f"fairing objective + gradient ({len(free)} poles, {model.a.size} samples), numpy reference: "
          f"{1e3 * t_ref:.3f} ms")
    print(f"fairing objective + gradient, compiled kernel: {1e3 * t_ker:.3f} ms")
    print(f"fairing objective + gradient ratio: {t_ref / t_ker:.1f}")

    print(f"# {load()}")
    res = subprocess.run([sys.executable, "-c", _DOMAIN_STAGE], capture_output=True, text=True, check=True)
    t_domain, imported, t_import = res.stdout.split()
    print(f"domain stage (first call, as in the demo): {float(t_domain):.2f} s, build123d imported: {imported}")
    print(f"import build123d afterwards (what the stage paid before): {float(t_import):.2f} s")
    print(f"# {load()}")


def evaluation_section() -> None:
    rng = np.random.default_rng(1)
    x, y = np.meshgrid(np.linspace(0, 24, 12), np.linspace(0, 15, 10), indexing="ij")
    z = 6 * np.sin(np.pi * x / 24) * np.sin(np.pi * y / 15) + rng.normal(0, 0.3, x.shape)
    freeform = Surface.from_poles(np.stack([x, y, z], -1))
    run("freeform bicubic 12x10 poles", freeform, rng)
    run("rational sphere", Surface(Geom_SphericalSurface(gp_Ax3(), 5.0)), rng)


def main() -> None:
    print(f"machine: {platform.machine()}, {platform.python_version()}, OCP {_occ.OCP_VERSION}; {load()}")
    which = sys.argv[1:] or ["evaluation", "stages"]
    if "evaluation" in which:
        evaluation_section()
    if "stages" in which:
        stages_section()


if __name__ == "__main__":
    main()
