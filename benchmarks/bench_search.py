"""Benchmark of the guide-curve search on the built-in demo (gscad.data.demo).

1,000 trials (a trial = guides + compass net + coverage + stress) at 1.0 m and 0.5 m pitch, serially
and with a 2-process pool. Prints ``name: value unit`` lines and ``ratio:`` lines (pool vs serial, the
baseline measured in the same run). Target: <= 20 s for 1,000 trials at 1.0 m. The trial chosen is
printed for each run: serial and pooled runs must choose the same one (the search compares values at
SIGNIFICANT_DIGITS significant digits, ties broken by trial number).

    python benchmarks/bench_search.py [--trials 1000] [--pitches 1.0,0.5] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the pool's workers once joined)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--pitches", default="1.0,0.5")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    from gscad.compass.search import SearchSpace, search_guides
    from gscad.data import demo

    t = time.perf_counter()
    domain, target, cutting = demo.domain_surface(), demo.target_surface(), demo.cutting()
    print(f"demo_setup: {time.perf_counter() - t:.2f} s")
    print(f"machine_cores: {os.cpu_count()}")
    from gscad.compass._search_trials import SIGNIFICANT_DIGITS, quantise

    print(f"search_resolution: {SIGNIFICANT_DIGITS} significant digits")
    t = time.perf_counter()
    for k in range(100_000):
        quantise(0.123456789 + k)
    print(f"quantise_cost: {(time.perf_counter() - t) * 10:.2f} µs per value (a trial quantises 3-4)")
    print(f"load_average_1min: {os.getloadavg()[0]:.2f} processes (other users share the cores)")
    space = SearchSpace(crossing=(math.radians(70), math.radians(110)), kinds=("geodesic", "planar"))
    for pitch in (float(p) for p in args.pitches.split(",")):
        times = {}
        for workers in (1, args.workers):
            t, c = time.perf_counter(), _cpu()
            res = search_guides(domain, target, pitch, demo.tube(), demo.material(), space=space,
                                trials=args.trials, seed=0, max_workers=workers, cutting=cutting)
            dt, dc = time.perf_counter() - t, _cpu() - c
            times[workers] = dt
            tag = f"pitch_{pitch:g}m_workers_{workers}"
            print(f"{tag}_wall: {dt:.2f} s")
            print(f"{tag}_trials: {res.nfev} trials")
            print(f"{tag}_rate: {res.nfev / dt:.1f} trials/s")
            print(f"{tag}_cpu: {dc:.2f} s")
            print(f"{tag}_cpu_per_trial: {1e3 * dc / max(res.nfev, 1):.2f} ms")
            print(f"{tag}_feasible: {res.n_feasible} trials")
            print(f"{tag}_best_coverage: {100 * float(res.table['coverage'].max()):.3f} %")
            if res.best is not None:
                print(f"{tag}_best_utilisation: {res.best['max_utilisation']:.3f}")
                print(f"{tag}_chosen_trial: {res.x['trial']}")
        ratio = times[1] / times[args.workers]
        print(f"ratio: {ratio:.2f} (pitch {pitch:g} m, serial wall / {args.workers}-worker wall)")


if __name__ == "__main__":
    main()
