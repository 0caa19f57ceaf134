"""Benchmark of the limit-point search of the imperfect structure (gscad.analysis.imperfection) on the demo.

The demo design is run once (``Design.demo().run()``, no outputs); then, on its kept candidate, the nonlinear
part of the structural stage is timed the way the stage runs it (a forked second process, one BLAS thread in
each, as gscad.stages.structure._second_process), alternately:

- baseline: ``nonlinear_path(result, [1.0, 1.5], pool)`` (the nonlinear factors alone, the stage before the
  limit point);
- this tree: ``nonlinear_checks(result, [1.0, 1.5], "span/300", pool)`` (the same factors and the limit point,
  both signs of the mode, the second sign in the second process).

    python benchmarks/bench_imperfection.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    from gscad.pipeline import Design
    from gscad.stages.structure import _one_blas_thread, nonlinear_checks, nonlinear_path

    print(f"machine_cores: {os.cpu_count()}")
    design = Design.demo().run()
    result = design.analysis_result
    factors = design.config.analysis.nonlinear_factors
    print(f"load_average_1min: {os.getloadavg()[0]:.2f} (other users share the cores)")
    with threadpool_limits(1), ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("fork"),
                                                   initializer=_one_blas_thread) as pool:
        pool.submit(int, 0).result()  # the process started before the timings
        base, new, limit = [], [], None
        for _ in range(args.repeat):
            t = time.perf_counter()
            nonlinear_path(result, factors, pool)
            base.append(time.perf_counter() - t)
            t = time.perf_counter()
            _, limit = nonlinear_checks(result, factors, design.config.analysis.imperfection, pool)
            new.append(time.perf_counter() - t)
    print(f"load_average_1min: {os.getloadavg()[0]:.2f}")
    print(f"nonlinear_factors_only: {' '.join(f'{t:.2f}' for t in base)} s (min {min(base):.2f})")
    print(f"with_limit_point: {' '.join(f'{t:.2f}' for t in new)} s (min {min(new):.2f})")
    print(f"added_by_the_limit_point: {min(new) - min(base):.2f} s (min against min)")
    print(f"limit_point: {limit.message}; sign {limit.sign:+d}, amplitude {limit.amplitude * 1e3:.1f} mm, "
          f"rod-model λ_cr {limit.mode_factor:.3f}, linear (frame) factor {limit.linear_factor:.3f}, "
          f"{limit.steps} steps, {limit.newton} factorisations, {limit.chords} chord steps")


if __name__ == "__main__":
    main()
