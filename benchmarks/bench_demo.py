"""Benchmark of the whole demo (``gscad demo``): the wall time a user waits, each stage's time, the share
of it spent in compiled kernels, and the longest silence of the progress lines.

Three runs, same process tree, same machine:

1. ``gscad demo --quiet`` in a subprocess: the wall time a user waits (interpreter start, imports,
   numba cache loads included) — the issue's target is <= 30 s on a quiet machine;
2. ``Design.demo(progress=True).run(out)`` in this process with stderr captured line by line: each
   stage's time and the longest gap between two progress writes (target: <= 2 s in every stage);
3. the same run under cProfile, one profile per stage: the share of each stage spent in compiled code
   (calls into C/C++/Fortran: OpenCascade, SuperLU, ARPACK, numpy; plus the numba kernels of
   gscad.surfaces._bspline and _fairing_kernel), and the share the parent waits for the search's
   worker processes (whose own split is not profiled). The profiler slows the Python parts, so the
   shares are lower bounds of what the unprofiled run spends in kernels.

    python benchmarks/bench_demo.py [--skip-profile]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

KERNEL_MODULES = ("_bspline.py", "_fairing_kernel.py")  # numba kernels (their calls are not C calls)


class _Stamped:
    """A stderr replacement that records (time, text) of every write."""

    def __init__(self) -> None:
        self.writes: list[tuple[float, str]] = []

    def write(self, text: str) -> int:
        if text:
            self.writes.append((time.perf_counter(), text))
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def _shares(profile: cProfile.Profile, total: float) -> tuple[float, float]:
    """(share in compiled kernels, share waiting for other processes: the search's workers) of a stage."""
    stats = pstats.Stats(profile)
    kernel = waiting = 0.0
    for (filename, _line, name), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():
        if filename == "~" and "acquire" in name and "lock" in name:
            waiting += tottime  # the parent waiting for the pool's results: the work is in the workers
        elif filename == "~" or filename.endswith(KERNEL_MODULES):
            kernel += tottime
    return (kernel / total, waiting / total) if total > 0 else (0.0, 0.0)


def _wall_of_the_command() -> float:
    gscad = Path(sys.executable).with_name("gscad")
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run([str(gscad), "demo", "--quiet", "--out", out], check=True)
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-profile", action="store_true", help="skip the profiled run (3)")
    args = ap.parse_args()
    print(f"machine_cores: {os.cpu_count()}")
    print(f"load_average_1min: {os.getloadavg()[0]:.2f} (other users share the cores)")

    wall = _wall_of_the_command()
    print(f"demo_command_wall: {wall:.1f} s (gscad demo --quiet, imports included; target <= 30 s)")

    from gscad.pipeline import Design

    stamped, real = _Stamped(), sys.stderr
    with tempfile.TemporaryDirectory() as out:
        design = Design.demo(progress=True)
        marks: list[tuple[str, float, float]] = []
        stage = Design._stage

        def timed(self, name, fn):
            t0 = time.perf_counter()
            try:
                return stage(self, name, fn)
            finally:
                marks.append((name, t0, time.perf_counter()))

        Design._stage = timed
        sys.stderr = stamped
        try:
            design.run(out)
        finally:
            sys.stderr, Design._stage = real, stage
    print(f"demo_in_process: {sum(b - a for _, a, b in marks):.1f} s over {len(marks)} stages")
    longest = 0.0
    for name, a, b in marks:
        times = [a] + [t for t, _ in stamped.writes if a <= t <= b] + [b]
        gap = max(y - x for x, y in zip(times, times[1:]))
        longest = max(longest, gap)
        print(f"stage_{name.replace(' ', '_')}: {b - a:.2f} s, longest silence {gap:.2f} s "
              f"({len(times) - 2} progress writes)")
    print(f"longest_silence: {longest:.2f} s (target <= 2 s)")

    if args.skip_profile:
        return
    shares = []

    def profiled(self, name, fn):
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        try:
            return stage(self, name, fn)
        finally:
            prof.disable()
            shares.append((name, time.perf_counter() - t0, prof))

    Design._stage = profiled
    try:
        with tempfile.TemporaryDirectory() as out:
            Design.demo().run(out)
    finally:
        Design._stage = stage
    for name, seconds, prof in shares:
        kernel, waiting = _shares(prof, seconds)
        print(f"kernel_share_{name.replace(' ', '_')}: {100 * kernel:.0f} % of {seconds:.2f} s (profiled)"
              + (f"; {100 * waiting:.0f} % waiting for the worker processes" if waiting > 0.01 else ""))


if __name__ == "__main__":
    main()
