"""Benchmarks of gscad.analysis: erection Newton-first vs dynamic-relaxation-first (issue 13), linear frame +
buckling vs PyNiteFEA.

Prints ``name: value unit`` lines, ``ratio: x`` against PyNite and, for every erection case, both
``relax(method="dr")`` (DR first, Newton polish) and ``relax(method="newton")`` (Newton-first continuation):
iterations, time and the largest node distance between the two results, in the same run, with the load of
the machine (os.getloadavg) next to the times.
Run: python benchmarks/bench_analysis.py [--quick] (--quick: small frame, no 10,000 / 16,000-node erection)

Issue 13 item 3 against the tree of the time the issue was filed (``ISSUE13_TREE``, 5fffe99: DR first,
Newton polish; ``git archive``, run in its own process before this tree, same run):

    python benchmarks/bench_analysis.py --erection [--baseline 5fffe99] [--quick]

prints, per tree and case (cantilever80, elastica20/80, at the default tolerance and at rtol = atol = 1e-10;
without --quick the ~10,000-node demo grid at the default tolerance and at 1e-9), DR + Newton iterations,
wall with the load, residual and tolerance; then per case the iterations of this tree as a fraction of the
baseline's, both walls and the largest node difference between the two trees' results.

The demo's structural choice of the guides (gscad.stages.choose_guides, issue 13: <= 5 s on the quiet
machine), this tree against the tree of a baseline commit (``git archive``, run in its own process), each
process timing it ``--repeats`` times after the demo's shape, domain and search:

    python benchmarks/bench_analysis.py --structural [--baseline a6932b8] [--repeats 2]

prints, per tree and ``search.workers`` (the demo's 2, and 1), wall and CPU (this process and its
children) with the load, and the kept trial with its erection and ULS stress, buckling factor and deflection.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gscad.analysis import frame as fr
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import relax
from gscad.materials import Material, Tube

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()


def dome_grid(n: int, span: float = 15.0, rise: float = 3.0) -> StructuralModel:
    R = (span**2 / 2 + rise**2) / (2 * rise)
    s = np.linspace(-span / 2, span / 2, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, np.sqrt(R**2 - X**2 - Y**2) - (R - rise)], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    return StructuralModel.from_members(lines, TUBE, MAT, supports=border)


def _load() -> str:
    return "load " + " ".join(f"{v:.2f}" for v in os.getloadavg())


def compare_erection(name: str, model: StructuralModel, **kw) -> None:
    """Erect ``model`` with both methods (same arguments) and print iterations, times and the difference."""
    out = {}
    for method in ("dr", "newton"):
        t = time.perf_counter()
        r = relax(model, method=method, **kw)
        dt = time.perf_counter() - t
        out[method] = r
        tag = f"erection_{name}_{method}_first"
        print(f"{tag}: {r.iterations} DR + {r.newton_iterations} Newton iterations, {dt:.2f} s ({_load()}), "
              f"residual {r.residual:.3g} N (tolerance {r.tolerance:.3g}), converged {r.converged}, "
              f"stable {r.stable}, stress max {r.stress_max / 1e6:.1f} MPa")
    old, new = out["dr"], out["newton"]
    ratio = (new.iterations + new.newton_iterations) / max(old.iterations + old.newton_iterations, 1)
    print(f"erection_{name}_nodes: {model.n_nodes}")
    print(f"erection_{name}_max_node_difference: {np.abs(new.nodes - old.nodes).max():.2e} m "
          f"(iterations newton/dr: {ratio:.4f})")


def bench_closed_forms(tight: float = 1e-10):
    """The large-deflection cantilever (80 elements, P L²/EI = 1) and the pinned elastica (d = 0.7 L, 20 and
    80 elements) of tests/analysis/test_relax.py: at the default tolerance and at rtol = atol = ``tight``
    (where both end on Newton's round-off, so their difference is the methods', not the tolerance's)."""
    tube, mat, L = Tube(0.010, 0.001), Material.gfrp(), 2.0
    EI = mat.E * tube.I

    def straight(n):
        x = np.linspace(0.0, L, n + 1)
        return np.c_[x, 0 * x, 0 * x]

    n = 80
    cant = StructuralModel.from_members([straight(n)], tube, mat, supports=[[0, 0, 0]], support_kind="clamped")
    F = np.zeros((n + 1, 3))
    F[-1, 2] = -EI / L**2
    compare_erection("cantilever80", cant, loads=F)
    compare_erection("cantilever80_tight", cant, loads=F, rtol=tight, atol=tight)
    for n in (20, 80):
        ela = StructuralModel.from_members([straight(n)], tube, mat, supports="ends",
                                           support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
        s = np.linspace(0.0, 1.0, n + 1)
        start = np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)]
        compare_erection(f"elastica{n}", ela, start=start)
        compare_erection(f"elastica{n}_tight", ela, start=start, rtol=tight, atol=tight)


def _demo_model(pitch: float, subdivide: int = 1) -> StructuralModel:
    from gscad.compass import GuideCurves, compass_mesh
    from gscad.data import demo

    dom = demo.domain_surface()
    u0, u1, v0, v1 = dom.bounds
    guides = GuideCurves.geodesic(dom, origin=((u0 + u1) / 2, (v0 + v1) / 2), angle=0.0)
    trimmed = compass_mesh(dom, guides, pitch=pitch).trim(demo.cutting())
    return StructuralModel.from_grid(trimmed, demo.tube(), demo.material(), subdivide=subdivide)


def bench_demo_erection(tight: float = 1e-10):
    """The demo grid (1.0 and 0.5 m pitch), self-weight, both methods, at the default tolerance and at
    rtol = atol = ``tight``; newton=False: DR alone."""
    for pitch in (1.0, 0.5):
        model = _demo_model(pitch)
        compare_erection(f"demo_{pitch:g}m", model, self_weight=True, max_iterations=400_000)
        compare_erection(f"demo_{pitch:g}m_tight", model, self_weight=True, max_iterations=400_000, rtol=tight,
                         atol=tight)
        t = time.perf_counter()
        r = relax(model, self_weight=True, newton=False, max_iterations=400_000)
        print(f"erection_demo_{pitch:g}m_dr_only: {r.iterations} DR iterations, {time.perf_counter() - t:.2f} s "
              f"({_load()}), converged {r.converged}")


def bench_large_erection():
    """The demo grid at 0.18 m pitch (about 10,000 nodes; target <= 10 s Newton-first, issue 13) and at
    0.25 m with two elements per segment (about 16,000 nodes), at the default tolerance (``--erection``: the
    10,000 nodes at rtol = atol = 1e-9 too, against the tree of the time issue 13 was filed)."""
    for pitch, subdivide in ((0.18, 1), (0.25, 2)):
        model = _demo_model(pitch, subdivide)
        compare_erection(f"{model.n_nodes}_nodes", model, self_weight=True, max_iterations=400_000)


def _pynite(model: StructuralModel, guess: float):
    from Pynite import FEModel3D
    from scipy.sparse.linalg import eigsh

    t = time.perf_counter()
    m = FEModel3D()
    m.add_material("gfrp", MAT.E, MAT.G, 0.3, MAT.density)
    m.add_section("tube", TUBE.A, TUBE.I_n, TUBE.I_g, TUBE.J)
    for i, p in enumerate(model.nodes):
        m.add_node(f"N{i}", *p)
    for e, (p, q) in enumerate(model.elements):
        m.add_member(f"M{e}", f"N{p}", f"N{q}", "gfrp", "tube")
    for node in model.supports:
        m.def_support(f"N{node}", True, True, True, False, False, False)
    for i in range(model.n_nodes):
        m.add_node_load(f"N{i}", "FZ", -100.0, "D")
    m.add_load_combo("C1", {"D": 1.0})
    m.analyze_linear(check_stability=False, check_statics=False)
    p_lin = time.perf_counter() - t
    t = time.perf_counter()
    K = m.Ke("C1", sparse=True, check_stability=False).tocsr()
    Kg = m.Kg("C1", sparse=True, first_step=False).tocsr()
    free = [nd.ID * 6 + k for nd in m.nodes.values() for k, f in enumerate(
        (nd.support_DX, nd.support_DY, nd.support_DZ, nd.support_RX, nd.support_RY, nd.support_RZ)) if not f]
    lam = eigsh(K[free][:, free], k=2, M=-Kg[free][:, free], sigma=0.9 * guess, mode="buckling",
                return_eigenvectors=False)
    p_bk = time.perf_counter() - t
    return m, lam, p_lin, p_bk


def bench_frame_vs_pynite(n: int = 51, repeats: int = 5, pynite_repeats: int = 2):
    """Linear + buckling of a dome grid, gscad vs PyNiteFEA; best of ``repeats`` (shared machine)."""
    model = dome_grid(n)
    loads = np.zeros((model.n_nodes, 3))
    loads[:, 2] = -100.0
    print(f"frame_members: {model.n_elements}")
    t_lin = t_bk = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        frame = fr.build_frame(model, crossings="rigid")
        lin = fr.linear(frame, loads)
        t_lin = min(t_lin, time.perf_counter() - t)
        t = time.perf_counter()
        bk = fr.buckling(frame, loads, k=1)
        t_bk = min(t_bk, time.perf_counter() - t)
    print(f"gscad_linear: {t_lin:.3f} s (best of {repeats})")
    print(f"gscad_buckling: {t_bk:.3f} s (lambda1 = {bk.critical:.6g})")
    try:
        import Pynite  # noqa: F401
    except ImportError:
        print("pynite: not installed")
        return
    p_lin = p_bk = np.inf
    for _ in range(pynite_repeats):
        m, lam, a, b = _pynite(model, bk.critical)
        p_lin, p_bk = min(p_lin, a), min(p_bk, b)
    lam_p = np.sort(lam[lam > 0])[0]
    disp = np.array([m.nodes[f"N{i}"].DZ["C1"] for i in range(model.n_nodes)])
    err = np.abs(lin.displacement[:, 2] - disp).max() / np.abs(disp).max()
    print(f"pynite_linear: {p_lin:.3f} s (model building included; best of {pynite_repeats})")
    print(f"pynite_buckling: {p_bk:.3f} s (lambda1 = {lam_p:.6g}; Ke/Kg assembly + eigsh)")
    print(f"linear_displacement_rel_difference: {err:.2e}")
    print(f"buckling_rel_difference: {abs(bk.critical - lam_p) / lam_p:.2e}")
    print(f"ratio: {(p_lin + p_bk) / (t_lin + t_bk):.1f} (PyNite time / gscad time, linear + buckling)")


def bench_geometric_stiffness(n: int = 51, repeats: int = 20):
    """K_G of a dome grid's frame per buckling combination: assembled from the element matrices each
    call (the route before issue 13: local K_G, condensation, rotation, COO) against the cached
    unit-force entries scaled by N (Frame.geometric_stiffness), same frame, same N."""
    frame = fr.build_frame(dome_grid(n))
    N = np.random.default_rng(0).standard_normal(len(frame.elements)) * 1e3
    L, R = frame._geometry()
    frame._condensed_stiffness()

    def per_element():
        _, g = frame._condense(None, frame.local_geometric(L, N))
        return frame._assemble(g, R, True)

    frame.geometric_stiffness(N, free_only=True)  # the cache, built once per frame
    times = {}
    for name, fn in (("per_element", per_element), ("cached", lambda: frame.geometric_stiffness(N, True))):
        t = time.perf_counter()
        for _ in range(repeats):
            K = fn()
        times[name] = (time.perf_counter() - t) / repeats
        print(f"geometric_stiffness_{name}: {1e3 * times[name]:.2f} ms per call ({len(frame.elements)} elements)")
    diff = abs(per_element() - K).max() / abs(K).max()
    print(f"geometric_stiffness_rel_difference: {diff:.1e}")
    print(f"ratio: {times['per_element'] / times['cached']:.1f} (per-element assembly / cached, {_load()})")


def _cpu() -> float:
    """CPU seconds of this process and its waited-for children (the second process of choose_guides)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def time_structural_choice(tag: str, workers: int, repeats: int) -> None:
    """The demo up to its guide search, then choose_guides ``repeats`` times with ``search.workers`` =
    ``workers``: one line per run (wall, CPU, load) and the kept candidate."""
    from dataclasses import replace

    from gscad import stages
    from gscad.pipeline import Design

    design = Design.demo()
    cfg = design.config.check()
    design.shape_result = stages.shape(cfg)
    dom = stages.domain(cfg, design.shape_result)
    searched = stages.mesh(cfg, dom)
    cfg = replace(cfg, search=replace(cfg.search, workers=workers))
    for k in range(repeats):
        load0, t, c = os.getloadavg()[0], time.perf_counter(), _cpu()
        choice = stages.choose_guides(cfg, dom, searched, design_surface=design.target)
        wall, cpu = time.perf_counter() - t, _cpu() - c
        print(f"structural_choice_{tag}_workers{workers}_run{k + 1}: {wall:.2f} s wall, {cpu:.2f} s CPU "
              f"(load {load0:.2f} before, {_load()} after)", flush=True)
    ch, e = choice.analysis.checks, choice.analysis.erected
    checked = sum(t.get("margin") is not None for t in choice.table)
    print(f"structural_choice_{tag}_workers{workers}_kept: trial {choice.table[0]['trial']}, erection "
          f"{e.stress_max / 1e6:.1f} MPa, ULS {ch.governing('max_stress').max_stress / 1e6:.1f} MPa, buckling "
          f"{ch.buckling_factor:.3f}, deflection {1e3 * ch.governing('max_displacement').max_displacement:.3f} "
          f"mm; {checked} of {len(choice.table)} candidates checked in full", flush=True)


def bench_structural_choice(baseline: str, repeats: int) -> None:
    """choose_guides of the demo, the baseline commit's tree then this tree (each in its own process)."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as old:
        archive = subprocess.run(["git", "-C", str(root), "archive", baseline, "gscad"], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", old], input=archive, check=True)
        for tag, tree, workers in (("baseline", old, 2), ("now", str(root), 2), ("now", str(root), 1)):
            env = dict(os.environ, PYTHONPATH=tree)
            subprocess.run([sys.executable, __file__, "--time-choice", tag, str(workers), str(repeats)], env=env,
                           check=True, cwd=tree)


#: the main of the time issue 13 was filed (stop 18's submitted tree: DR-first, Newton polish only)
ISSUE13_TREE = "5fffe99"


def _erection_cases(large: bool):
    """(name, model, relax keywords) of the issue's erection targets: the cantilever (80 elements) and the
    elastica (20, 80) of bench_closed_forms at the default tolerance and at rtol = atol = 1e-10, and, with
    ``large``, the demo grid at 0.18 m pitch (about 10,000 nodes) at the default tolerance and at
    rtol = atol = 1e-9 (1e-10 not tried on it)."""
    tube, mat, L = Tube(0.010, 0.001), Material.gfrp(), 2.0
    x = np.linspace(0.0, L, 81)
    cant = StructuralModel.from_members([np.c_[x, 0 * x, 0 * x]], tube, mat, supports=[[0, 0, 0]],
                                        support_kind="clamped")
    F = np.zeros((81, 3))
    F[-1, 2] = -mat.E * tube.I / L**2
    tight = dict(rtol=1e-10, atol=1e-10)
    yield "cantilever80", cant, dict(loads=F)
    yield "cantilever80_tight", cant, dict(loads=F, **tight)
    for n in (20, 80):
        s = np.linspace(0.0, 1.0, n + 1)
        ela = StructuralModel.from_members([np.c_[L * s, 0 * s, 0 * s]], tube, mat, supports="ends",
                                           support_targets=[[0, 0, 0], [0.7 * L, 0, 0]])
        start = np.c_[0.7 * L * s, 0 * s, 0.3 * L * np.sin(np.pi * s)]
        yield f"elastica{n}", ela, dict(start=start)
        yield f"elastica{n}_tight", ela, dict(start=start, **tight)
    if large:
        model = _demo_model(0.18)
        yield f"{model.n_nodes}_nodes", model, dict(self_weight=True, max_iterations=400_000)
        yield f"{model.n_nodes}_nodes_tight", model, dict(self_weight=True, max_iterations=400_000, rtol=1e-9,
                                                          atol=1e-9)


def run_erections(tag: str, out: str, large: bool) -> None:
    """Every case of _erection_cases with this tree's default relax (its own method), after a warm-up that
    compiles the kernels: one line per case, and the nodes in ``out``/<case>.npz."""
    x = np.linspace(0.0, 1.0, 11)
    relax(StructuralModel.from_members([np.c_[x, 0 * x, 0 * x]], Tube(0.010, 0.001), Material.gfrp(),
                                       supports="ends", support_targets=[[0, 0, 0], [0.7, 0, 0]]),
          start=np.c_[0.7 * x, 0 * x, 0.3 * np.sin(np.pi * x)])
    for name, model, kw in _erection_cases(large):
        load0, t = os.getloadavg()[0], time.perf_counter()
        r = relax(model, **kw)
        wall = time.perf_counter() - t
        np.savez(Path(out) / f"{name}.npz", nodes=r.nodes, start=model.nodes, wall=wall,
                 iterations=[r.iterations, r.newton_iterations])
        print(f"erection_{name}_{tag}: {r.iterations} DR + {r.newton_iterations} Newton iterations, "
              f"{wall:.2f} s (load {load0:.2f} before, {_load()} after), residual {r.residual:.3g} N (tolerance "
              f"{r.tolerance:.3g}), converged {r.converged}", flush=True)


def bench_erection_baseline(baseline: str, large: bool) -> None:
    """Issue 13 item 3: the erection cases on the baseline commit's tree (git archive; the tree of the time
    the issue was filed) and on this tree, each in its own process, one after the other in the same run; then
    per case the iterations of this tree as a fraction of the baseline's, and the largest node difference."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "tree"
        old.mkdir()
        archive = subprocess.run(["git", "-C", str(root), "archive", baseline, "gscad"], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        for tag, tree in (("baseline", old), ("now", root)):
            (Path(tmp) / tag).mkdir()
            subprocess.run([sys.executable, __file__, "--run-erections", tag, str(Path(tmp) / tag),
                            "1" if large else "0"], env=dict(os.environ, PYTHONPATH=str(tree)), check=True,
                           cwd=str(tree))
        for path in sorted((Path(tmp) / "now").glob("*.npz")):
            a, b = np.load(Path(tmp) / "baseline" / path.name), np.load(path)
            if not np.array_equal(a["start"], b["start"]):
                print(f"erection_{path.stem}: the trees build different models")
                continue
            ratio = b["iterations"].sum() / max(a["iterations"].sum(), 1)
            print(f"erection_{path.stem}: iterations now/baseline "
                  f"{b['iterations'].sum()}/{a['iterations'].sum()} = {ratio:.4f}, wall {b['wall']:.2f} s / "
                  f"{a['wall']:.2f} s, largest node difference {np.abs(a['nodes'] - b['nodes']).max():.2e} m")


if __name__ == "__main__":
    if "--run-erections" in sys.argv:
        i = sys.argv.index("--run-erections")
        run_erections(sys.argv[i + 1], sys.argv[i + 2], sys.argv[i + 3] == "1")
        sys.exit()
    if "--erection" in sys.argv:
        args = sys.argv[1:]
        base = args[args.index("--baseline") + 1] if "--baseline" in args else ISSUE13_TREE
        print(f"baseline: {base} ({_load()})")
        bench_erection_baseline(base, "--quick" not in args)
        sys.exit()
    if "--time-choice" in sys.argv:
        i = sys.argv.index("--time-choice")
        time_structural_choice(sys.argv[i + 1], int(sys.argv[i + 2]), int(sys.argv[i + 3]))
        sys.exit()
    if "--structural" in sys.argv:
        args = sys.argv[1:]
        bench_structural_choice(args[args.index("--baseline") + 1] if "--baseline" in args else "a6932b8",
                                int(args[args.index("--repeats") + 1]) if "--repeats" in args else 2)
        sys.exit()
    quick = "--quick" in sys.argv
    bench_geometric_stiffness(21 if quick else 51)
    bench_frame_vs_pynite(21 if quick else 51)
    bench_closed_forms()
    bench_demo_erection()
    if not quick:
        bench_large_erection()
