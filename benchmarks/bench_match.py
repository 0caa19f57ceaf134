"""Benchmark of gscad.analysis.match_shape on the demo's erected net (issue 17).

Runs the demo design (no output folder; the structural stage builds and erects its model, see
gscad/stages/structure.py), then moves the anchors of that model towards the design surface
(``Design.target``) with the defaults of ``[analysis] match_shape = true`` (controls along / across the
outline and height, frames from the support outline, bound 0.3 m, stress held at the erection's largest)
and, in the same run, with the bar ends' lengths beyond their last crossing as controls too (bound
``--length-bound``, default 0.1 m) and, with ``--no-limit``, without the stress limit. Baseline in the same run: the erection of the model from its start geometry (relax, as the
stage does). Prints ``name: value unit`` lines: deviation max / mean before and after (mm, distance of the
erected nodes to the design surface), anchor moves, erection stress before / after, iterations, erections,
wall time, and the machine's load average next to the times.

Run: python benchmarks/bench_match.py [--iterations N] [--length-bound M] [--no-limit]
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def _load() -> str:
    return "load average: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def report(name: str, r) -> None:
    moves = np.linalg.norm(r.targets - r.targets_before, axis=1)
    print(f"{name}_deviation_max: {r.deviation_max_before * 1e3:.1f} -> {r.deviation_max_after * 1e3:.1f} mm")
    print(f"{name}_deviation_mean: {r.deviation_mean_before * 1e3:.1f} -> "
          f"{r.deviation_mean_after * 1e3:.1f} mm")
    print(f"{name}_anchor_moves: max {moves.max() * 1e3:.1f} mm, mean {moves.mean() * 1e3:.1f} mm, "
          f"{int(r.at_bound.any(axis=1).sum())} of {len(moves)} anchors on the bound")
    for j, c in enumerate(r.controls):
        print(f"{name}_moves_{c}: max |move| {np.abs(r.moves[:, j]).max() * 1e3:.1f} mm")
    print(f"{name}_stress_max: {r.stress_max_before / 1e6:.1f} -> {r.stress_max_after / 1e6:.1f} MPa "
          f"(stable after: {r.after.stable})")
    print(f"{name}_optimiser: {r.iterations} iterations, {r.evaluations} erections, "
          f"{r.newton_iterations} Newton steps, {r.message}")
    if "length" in r.controls:
        rows = r.bar_lengths()
        dl = r.length_changes()
        print(f"{name}_bar_lengths: {len(rows)} bars changed, end lengths max |change| {np.abs(dl).max() * 1e3:.1f} "
              f"mm, mean |change| {np.abs(dl).mean() * 1e3:.1f} mm, total bar length "
              f"{sum(x['change'] for x in rows) * 1e3:+.1f} mm")
    print(f"{name}_wall_time: {r.wall_time:.1f} s ({_load()})")
    print(f"{name}_remaining: {r.summary().splitlines()[1]}")
    for label, value in r.report_rows()[-2:]:  # the report's rows: where the deviation remains, and why
        print(f"{name}_report: {label}: {value}")


def main(argv: list[str]) -> None:
    from gscad.analysis import match_shape, relax
    from gscad.analysis.match import outline_frames
    from gscad.pipeline import Design

    iterations = int(argv[argv.index("--iterations") + 1]) if "--iterations" in argv else 100
    length = float(argv[argv.index("--length-bound") + 1]) if "--length-bound" in argv else 0.1
    t = time.perf_counter()
    d = Design.demo().run()
    print(f"demo_run: {time.perf_counter() - t:.1f} s ({_load()})")
    model = d.model
    print(f"demo_model: {model.n_nodes} nodes, {model.n_elements} elements, {len(model.supports)} anchors")
    t = time.perf_counter()
    e = relax(model, self_weight=True)
    print(f"baseline_erection: {time.perf_counter() - t:.2f} s, {e.newton_iterations} Newton steps "
          f"({_load()})")
    frames = outline_frames(model, d.trimmed)
    r = match_shape(model, d.target, erected=d.erected, max_iterations=iterations, frames=frames)
    report("match_stress_held", r)
    r = match_shape(model, d.target, ("along", "across", "height", "length"), erected=d.erected,
                    max_iterations=iterations, frames=frames, bound={"length": length})
    report("match_with_lengths", r)
    if "--no-limit" in argv:
        r = match_shape(model, d.target, erected=d.erected, max_iterations=iterations, stress_limit=None,
                        frames=frames)
        report("match_no_stress_limit", r)


if __name__ == "__main__":
    main(sys.argv[1:])
