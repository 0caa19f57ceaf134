"""Checks on the erected state: nonlinear response, stiffness ratio, limits."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import braced_cap

from gscad.analysis import frame as fr
from gscad.analysis.checks import Checks, check, nonlinear_response, stiffness_ratio
from gscad.analysis.loads import Combination, LoadCase, LoadSet
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import relax
from gscad.errors import InputError
from gscad.materials import Material, Rectangle, Tube

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()
EI = MAT.E * TUBE.I


def _beam(n=20, L=4.0):
    pts = np.c_[np.linspace(0, L, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    m = StructuralModel.from_members([pts], TUBE, MAT, supports="ends")
    m.support_kinds = ["xyzxx", "xyz"]  # torsion held at one end (no spinning mechanism)
    return m, L


def test_nonlinear_response_small_load_is_linear():
    # simply supported beam, midspan load: w = P L³ / 48 EI (linear theory), P small
    m, L = _beam()
    er = relax(m)
    P = 1e-3 * EI / L**2
    F = np.zeros((m.n_nodes, 3))
    F[10, 2] = -P
    nl = nonlinear_response(m, er, F)
    w_exact = P * L**3 / (48 * EI)
    # 3-DOF rod model, 20 elements: the moment kink under the load costs 0.5 %
    assert -nl.nodes[10, 2] == pytest.approx(w_exact, rel=1e-2)
    lin = fr.linear(fr.build_frame(m, er.nodes), F)
    assert -lin.displacement[10, 2] == pytest.approx(w_exact, rel=1e-9)


def _braced_grid(n=5, extra_bar=None):
    return braced_cap(TUBE, MAT, n, extra_bar)


def test_checks_and_stiffness_ratio():
    m = _braced_grid()
    er = relax(m, self_weight=True)
    F = np.zeros((m.n_nodes, 3))
    F[:, 0] = 50.0  # lateral load: the unbraced quad net shears, the braced one works as a shell
    F[:, 2] = -100.0
    ratio = stiffness_ratio(m, er, F)
    assert ratio > 1.5
    # compliance ratio = (f·u unbraced) / (f·u braced), recomputed from two linear analyses
    ub = fr.linear(fr.build_frame(m, er.nodes, include_bracing=False), F).displacement
    b = fr.linear(fr.build_frame(m, er.nodes), F).displacement
    assert stiffness_ratio(m, er, F, measure="compliance") == pytest.approx(np.sum(F * ub) / np.sum(F * b), rel=1e-12)
    loads = LoadSet([LoadCase("G", "G", np.zeros_like(F)), LoadCase("W", "W", F)],
                    [Combination("ULS W", "ULS", {"G": 1.35, "W": 1.5}), Combination("SLS W", "SLS", {"G": 1.0, "W": 1.0})])
    res = check(m, er, loads, deflection_limit=1e-6)
    # independent recomputation of the SLS displacement and of the ULS buckling factor: the frame
    # carries the increment from the erected equilibrium (which already holds the bars' weight)
    frame = fr.build_frame(m, er.nodes)
    sls = res.combinations[1]
    w = er.external_loads
    assert np.abs(w[:, 2]).sum() > 0 and np.abs(w[:, :2]).max() == 0
    assert sls.max_displacement == pytest.approx(fr.linear(frame, F - w).max_displacement, rel=1e-9)
    bf = fr.buckling(frame, 1.5 * F - w, prestress=er.axial_force, k=1).critical
    assert res.combinations[0].buckling_factor == pytest.approx(bf, rel=1e-8)
    assert res.stiffness_ratio == pytest.approx(stiffness_ratio(m, er, F - w), rel=1e-12)
    assert not res.deflection_ok and not res.passed  # 1 µm limit cannot hold
    # deflection is an SLS check, stress and buckling ULS ones: the ULS combination (factored 1.5 W)
    # deflects more than the SLS one but must not govern the deflection check
    assert res.combinations[0].max_displacement > sls.max_displacement
    assert res.governing("max_displacement").name == "SLS W"
    assert res.governing("utilisation").name == "ULS W"
    assert res.governing("buckling_factor").name == "ULS W"
    loose = check(m, er, loads, deflection_limit=10.0, min_buckling_factor=0.0, nonlinear=True)
    assert loose.deflection_ok
    # nonlinear SLS response: the same order as the linear frame (which ignores the erection prestress
    # and treats the bars as stress-free curved beams, with torsion), and linear in the load when small
    nl = loose.combinations[1].nonlinear_displacement
    assert 0.5 * sls.max_displacement < nl < 1.5 * sls.max_displacement
    d1 = nonlinear_response(m, er, w + 0.02 * F).nodes - er.nodes
    d2 = nonlinear_response(m, er, w + 0.04 * F).nodes - er.nodes
    assert np.abs(d2).max() / np.abs(d1).max() == pytest.approx(2.0, rel=2e-2)
    assert Checks.from_dict(loose.to_dict()).to_dict() == loose.to_dict()


def test_check_refuses_unconverged_or_foreign_shapes():
    m = _braced_grid()
    er = relax(m, max_iterations=1, newton=False)
    loads = LoadSet([LoadCase("G", "G", np.zeros((m.n_nodes, 3)))], [Combination("ULS G", "ULS", {"G": 1.35})])
    with pytest.raises(InputError, match="converge"):
        check(m, er, loads)


def test_governing_picks_from_the_limit_state_of_the_check():
    # hand-made results: an SLS combination with the largest stress and a ULS one with the largest
    # displacement; stress governs among ULS, deflection among SLS, buckling = smallest ULS factor
    from gscad.analysis.checks import CombinationResult

    combos = [CombinationResult("ULS a", "ULS", 0.09, 90e6, 0.45, 5.0),
              CombinationResult("ULS b", "ULS", 0.02, 110e6, 0.55, 3.0),
              CombinationResult("SLS a", "SLS", 0.06, 150e6, 0.75),
              CombinationResult("SLS b", "SLS", 0.01, 60e6, 0.30)]
    ch = Checks(erection_stress_max=1.0, erection_allowable=2.0, load_allowable=200e6, deflection_limit=0.1,
                min_buckling_factor=3.0, combinations=combos)
    assert ch.governing().name == "ULS b"
    assert ch.governing("max_stress").name == "ULS b"
    assert ch.governing("max_displacement").name == "SLS a"
    assert ch.governing("buckling_factor").name == "ULS b"
    assert ch.governing("utilisation", limit_state="SLS").name == "SLS a"
    with pytest.raises(InputError, match="what"):
        ch.governing("colour")
    with pytest.raises(InputError, match="SLS combination"):
        ch.governing("buckling_factor", limit_state="SLS")


def test_a_dangling_stub_is_pruned_and_leaves_no_spurious_buckling_mode():
    # a short member hanging from one crossing (a bar end beyond its last crossing): pinned there, it
    # can swing freely, so the unpruned frame is a mechanism (typed error, not a near-zero buckling
    # factor); pruned() drops it and the checks equal those of the grid without it to round-off
    base = _braced_grid()
    with_stub = _braced_grid(extra_bar=lambda P: np.array([P[2, 2], P[2, 2] + [0.1, 0.25, 0.0]]))
    assert with_stub.n_nodes == base.n_nodes + 1
    F = np.zeros((with_stub.n_nodes, 3))
    F[:, 2] = -200.0
    with pytest.raises(InputError, match="mechanism"):
        fr.linear(fr.build_frame(with_stub), F)
    pruned = with_stub.pruned()
    assert pruned.n_nodes == base.n_nodes and pruned.n_elements == base.n_elements
    assert np.allclose(pruned.nodes, base.nodes)
    res = []
    for m in (base, pruned):
        er = relax(m, self_weight=True)
        G = np.zeros((m.n_nodes, 3))
        G[:, 2] = -200.0
        loads = LoadSet([LoadCase("G", "G", er.external_loads), LoadCase("S", "S", G)],
                        [Combination("ULS S", "ULS", {"G": 1.35, "S": 1.5}), Combination("SLS S", "SLS", {"G": 1.0, "S": 1.0})])
        res.append(check(m, er, loads, deflection_limit=1.0))
    a, b = res
    assert b.buckling_factor == pytest.approx(a.buckling_factor, rel=1e-9)
    assert b.combinations[1].max_displacement == pytest.approx(a.combinations[1].max_displacement, rel=1e-9)
    # the mode is the grid's own, not a local one: it moves many nodes (participation > 3 of 25)
    er = relax(pruned, self_weight=True)
    G = np.zeros((pruned.n_nodes, 3))
    G[:, 2] = -300.0
    mode = fr.buckling(fr.build_frame(pruned, er.nodes), G, prestress=er.axial_force, k=1).modes[0]
    amp = np.linalg.norm(mode, axis=1)
    assert (amp ** 2).sum() ** 2 / (amp ** 4).sum() > 3
    assert a.combinations[0].buckling_node == b.combinations[0].buckling_node >= 0


def test_combined_stress_adds_the_moments_of_the_same_element_end():
    # an erection without section forces (a file written before they were kept): the ULS stress of a
    # combination, recomputed element by element and end by end from the erected moments and an
    # independent linear solve of the increment: max over ends of |N_e + N_l| / A + (M_e + M_l) v / I;
    # never above the old bound (larger end + larger end). Such a file reads as None or as zeros.
    m = _braced_grid()
    er = relax(m, self_weight=True)
    er.section_forces = np.zeros((m.n_elements, 2, 6))
    F = np.zeros((m.n_nodes, 3))
    F[:, 0] = 50.0
    F[:, 2] = -100.0
    loads = LoadSet([LoadCase("G", "G", er.external_loads), LoadCase("W", "W", F)],
                    [Combination("ULS W", "ULS", {"G": 1.0, "W": 1.5})])
    res = check(m, er, loads, buckling=False)
    er.section_forces = None
    assert check(m, er, loads, buckling=False).combinations[0].max_stress == res.combinations[0].max_stress
    assert res.combinations[0].section_forces is None
    lin = fr.linear(fr.build_frame(m, er.nodes), 1.5 * F)
    A, inertia, _, v, _ = m.element_sections()
    best = 0.0
    for i in range(m.n_elements):
        for end in (0, 1):
            s = (abs(er.axial_force[i] + lin.axial_force[i]) / A[i]
                 + (er.moment[i, end] + lin.moment[i, end]) * v[i] / inertia[i])
            best = max(best, s)
    assert res.combinations[0].max_stress == pytest.approx(best, rel=1e-9)
    old = (np.abs(er.axial_force + lin.axial_force) / A
           + (er.moment.max(axis=1) + lin.moment.max(axis=1)) * v / inertia).max()
    assert best <= old * (1 + 1e-12)


def test_stress_adds_the_section_forces_of_erection_and_load_component_wise():
    # erection section forces S_e (here those of another load on the same frame: any set in the section
    # frame) + the load's S_l of an independent linear solve, end by end; the stress of the sum
    # (section_stress), its largest element, and the governing element's forces in the result
    from gscad.analysis.checks import section_stress

    for section in (TUBE, Rectangle(0.05, 0.02)):
        m = _braced_grid()
        m.section = section
        er = relax(m, self_weight=True)
        side = np.zeros((m.n_nodes, 3))
        side[:, 1] = 30.0
        S_e = fr.linear(fr.build_frame(m, er.nodes), side).section_forces
        er.section_forces = S_e
        F = np.zeros((m.n_nodes, 3))
        F[:, 0] = 50.0
        F[:, 2] = -100.0
        loads = LoadSet([LoadCase("G", "G", er.external_loads), LoadCase("W", "W", F)],
                        [Combination("ULS W", "ULS", {"G": 1.0, "W": 1.5})])
        res = check(m, er, loads, buckling=False).combinations[0]
        S_l = fr.linear(fr.build_frame(m, er.nodes, directors=er.directors if er.torsion else None),
                        1.5 * F).section_forces
        sigma = section_stress(m, S_e + S_l).max(axis=1)
        assert res.max_stress == pytest.approx(sigma.max(), rel=1e-9)
        assert res.worst_element == int(np.argmax(sigma))
        np.testing.assert_allclose(res.section_forces, (S_e + S_l)[res.worst_element], rtol=1e-9,
                                   atol=1e-9 * np.abs(S_e + S_l).max())
        # the components partly cancel: the stress of the sum is below the sum of the stresses
        assert sigma.max() < (section_stress(m, S_e) + section_stress(m, S_l)).max(axis=1).max()


def test_nonlinear_response_of_a_lath_grid_continues_from_the_erected_frames():
    # laths (anisotropic: the 4-DOF rods) on a small cap, braced after erection: the response continues
    # from the erected material frames (the bracing, left out of the erection, takes the net-normal ones)
    # and, under the erection's own loads, the braced grid is already in equilibrium: it must not move
    n, span, rise = 5, 4.0, 0.6
    R = (span**2 / 2 + rise**2) / (2 * rise)
    s = np.linspace(-span / 2, span / 2, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, np.sqrt(R**2 - X**2 - Y**2) - (R - rise)], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    braces = [np.array([P[i, i], P[i + 1, i + 1]]) for i in range(n - 1)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    lath = Rectangle(0.04, 0.012)
    m = StructuralModel.from_members(lines + braces, lath, MAT, supports=border,
                                     kinds=["bar"] * len(lines) + ["brace"] * len(braces))
    er = relax(m, self_weight=True)
    assert er.torsion and er.converged
    nl = nonlinear_response(m, er, er.external_loads + 0.0)
    assert nl.converged
    assert np.abs(nl.nodes - er.nodes).max() < 1e-8


def test_buckling_solves_sent_to_an_executor_give_the_same_factors():
    # check(executor=...) solves the buckling of the last third of the ULS combinations in the executor's
    # process: the same frame and solves there, so the same factors and mode nodes as all in one process
    from concurrent.futures import ProcessPoolExecutor

    from gscad.analysis.checks import SHARED_BUCKLING

    m = _braced_grid()
    er = relax(m, self_weight=True)
    F = np.zeros((m.n_nodes, 3))
    F[:, 2] = -100.0
    F[: m.n_nodes // 2, 0] = 40.0  # a lateral load on half the grid: each combination its own mode
    loads = LoadSet([LoadCase("G", "G", np.zeros_like(F)), LoadCase("W", "W", F)],
                    [Combination(f"ULS {k}", "ULS", {"G": 1.35, "W": 0.5 * k}) for k in range(1, 7)]
                    + [Combination("SLS W", "SLS", {"G": 1.0, "W": 1.0})])
    here = check(m, er, loads)
    with ProcessPoolExecutor(max_workers=1) as pool:
        shared = check(m, er, loads, executor=pool)
    elsewhere = int(SHARED_BUCKLING * 6)
    assert elsewhere >= 1
    factors = [(c.buckling_factor, c.buckling_node) for c in here.combinations]
    assert [(c.buckling_factor, c.buckling_node) for c in shared.combinations] == factors
    # six ULS combinations, six different factors (each a solve of its own); no buckling in the SLS one
    assert len({f for f, _ in factors[:6]}) == 6 and factors[6] == (None, -1)
    assert shared.to_dict() == here.to_dict()
