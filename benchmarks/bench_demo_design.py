"""The demo's structural design study: which of the paper's levers make the demo pass its checks, with margin.

Each variant runs the whole chain (Design.demo() with one or more choices of gscad.data.demo.DESIGN changed,
or another search seed) and prints ``name: value unit`` lines: the guide trial used (and the search's best),
the utilisation of every check (erection stress / long-term allowable, ULS stress / short-term allowable,
SLS deflection / limit, buckling minimum / factor, deviation of the erected nodes from the design surface /
(span / 100), measured here with Surface.closest_point), the largest of them, the margins of the
structural candidates, passed, wall time; then ``ratio: x`` = largest utilisation of the demo design over
that of the previous demo design (anchors at z = 0.3, tube 41.7 x 3.5, pitch 1.0, which failed at 1.19),
measured in the same run. The demo design is chosen so that every utilisation is <= demo.MAX_UTILISATION
(0.90) for the default seed and for the other seeds and nearby variants below.

About 1 min per variant on a quiet 2-core machine (2-4 min when the cores are shared). ``--quick`` runs
only the previous and the chosen design; ``--seeds`` only the chosen design with seeds 0, 1, 2.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from gscad.data import demo
from gscad.pipeline import Design

PREVIOUS = {"cut": "z=0.3", "tube": "41.7x3.5", "pitch": 1.0}
VARIANTS = [
    ("previous demo (z=0.3, 41.7x3.5, pitch 1.0)", PREVIOUS),
    ("z=0.3, 41.7x5, pitch 1.0", {"cut": "z=0.3", "tube": "41.7x5", "pitch": 1.0}),
    ("z=0.5, 41.7x3.5, pitch 1.0", {"cut": "z=0.5", "tube": "41.7x3.5", "pitch": 1.0}),
    ("z=0.5, 41.7x5, pitch 1.0", {"cut": "z=0.5", "tube": "41.7x5", "pitch": 1.0}),
    ("z=0.3, 41.7x5, pitch 0.9", {"cut": "z=0.3", "tube": "41.7x5", "pitch": 0.9}),
    ("z=0.5, 40x5, pitch 1.0", {"cut": "z=0.5", "tube": "40x5", "pitch": 1.0}),
    ("z=0.4, 40x6, pitch 1.0", {"cut": "z=0.4", "tube": "40x6", "pitch": 1.0}),
    ("demo design, one diagonal per cell, no outline diagonals",
     {"bracing": "quad-alternate", "outline_bracing": False}),
    ("demo design, quad-x bracing", {"bracing": "quad-x"}),
    ("demo design, pitch 1.0", {"pitch": 1.0}),
    ("demo design, anchors at z=0.4", {"cut": "z=0.4"}),
    ("demo design, seed 1", {"seed": 1}),
    ("demo design, seed 2", {"seed": 2}),
    ("demo design", {}),
]
CHOSEN = VARIANTS[-1][0]


def run(changes: dict) -> tuple[Design, float]:
    saved = demo.DESIGN
    demo.DESIGN = {**saved, **{k: v for k, v in changes.items() if k in saved}}
    try:
        d = Design.demo()
    finally:
        demo.DESIGN = saved
    if "seed" in changes:
        d.config.search.seed = int(changes["seed"])
    t = time.perf_counter()
    d.run()
    return d, time.perf_counter() - t


def utilisations(d: Design) -> dict[str, float]:
    """Utilisation of every check of a run design (the deviation measured here, limit span / 100)."""
    ch, e = d.checks, d.erected
    _, closest = d.target.closest_point(e.nodes)
    dev = float(np.linalg.norm(e.nodes - closest, axis=1).max())
    return {"erection": e.stress_max / ch.erection_allowable,
            "uls": ch.governing("max_stress").max_stress / ch.load_allowable,
            "sls": ch.governing("max_displacement").max_displacement / ch.deflection_limit,
            "buckling": ch.min_buckling_factor / ch.buckling_factor,
            "deviation": dev / (d.model.span() / 100.0)}


def main(argv: list[str]) -> None:
    if "--quick" in argv:
        chosen = [VARIANTS[0], VARIANTS[-1]]
    elif "--seeds" in argv:
        chosen = [v for v in VARIANTS if v[0].startswith("demo design")]
    else:
        chosen = VARIANTS
    worst = {}
    for name, changes in chosen:
        d, wall = run(changes)
        ch, e = d.checks, d.erected
        u = utilisations(d)
        tag = name.replace(" ", "_").replace(",", "").replace("(", "").replace(")", "").replace("=", "")
        sc = d.structural_choice
        print(f"{tag}.guide_trial: {sc[0]['trial'] if sc else d.search.x['trial']} "
              f"(search's best {d.search.x['trial']})")
        print(f"{tag}.erection_stress_max: {e.stress_max / 1e6:.1f} MPa (utilisation {u['erection']:.3f})")
        print(f"{tag}.uls_stress_max: {ch.governing('max_stress').max_stress / 1e6:.1f} MPa "
              f"(utilisation {u['uls']:.3f})")
        print(f"{tag}.sls_deflection_max: {ch.governing('max_displacement').max_displacement * 1e3:.1f} mm "
              f"(limit {ch.deflection_limit * 1e3:.0f} mm, utilisation {u['sls']:.3f})")
        print(f"{tag}.buckling_factor: {ch.buckling_factor:.3f} ({ch.governing('buckling_factor').name}; "
              f"utilisation {u['buckling']:.3f})")
        print(f"{tag}.deviation_from_surface_max: {u['deviation'] * d.model.span() * 10:.0f} mm "
              f"(limit span/100 = {d.model.span() * 10:.0f} mm, utilisation {u['deviation']:.3f})")
        print(f"{tag}.utilisation_max: {max(u.values()):.3f} ({max(u, key=u.get)})")
        margins = ", ".join(f"{t['trial']}: {t['margin']:.3f}" if t.get("margin") is not None else f"{t['trial']}: -"
                            for t in sc)
        print(f"{tag}.candidate_margins: {margins}")
        print(f"{tag}.passed: {ch.passed}")
        print(f"{tag}.wall_time: {wall:.1f} s", flush=True)
        worst[name] = max(u.values())
    if VARIANTS[0][0] in worst and CHOSEN in worst:
        print(f"ratio: {worst[CHOSEN] / worst[VARIANTS[0][0]]:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
