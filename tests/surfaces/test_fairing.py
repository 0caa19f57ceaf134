"""Fairing (shape optimisation towards Eq. 2): exact model and gradient, compliance, bounds, boundary."""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest
from OCP.Geom import Geom_RectangularTrimmedSurface, Geom_SphericalSurface
from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

from gscad import _occ
from gscad.errors import InputError
from gscad.materials import Material, Tube
from gscad.surfaces.curvature import curvature_report
from gscad.surfaces.fairing import FairingReport, _Model, fair
from gscad.surfaces.surface import Surface

TUBE = Tube.parse("41.7x3.5")
GFRP = Material.gfrp()
R_MIN = 25e9 * 0.02085 / (400e6 / 3)  # Eq. 2, 3.909 m


def bump_surface() -> Surface:
    """A 10 x 10 cubic dome of 20 x 12 m with one pole pulled up 1.5 m: a sharp bump (R ≈ 0.8 m)."""
    x, y = np.linspace(-10, 10, 10), np.linspace(-6, 6, 10)
    X, Y = np.meshgrid(x, y, indexing="ij")
    Z = 5 * (1 - (X / 12) ** 2 - (Y / 8) ** 2)
    Z[4, 5] += 1.5
    return Surface.from_poles(np.stack([X, Y, Z], -1))


def trimmed_sphere(radius: float) -> Surface:
    ax = gp_Ax3(gp_Pnt(0.0, 0.0, 0.0), gp_Dir(0.0, 0.0, 1.0))
    return Surface(
        Geom_RectangularTrimmedSurface(Geom_SphericalSurface(ax, float(radius)), 0.0, 4.0, -1.0, 1.2)
    )


def interior(srf: Surface) -> np.ndarray:
    nu, nv = srf.poles.shape[:2]
    return np.argwhere(np.pad(np.ones((nu - 2, nv - 2), bool), 1))


@pytest.fixture(scope="module")
def faired():
    srf = bump_surface()
    new, rep = fair(srf, TUBE, GFRP)
    return srf, new, rep


@pytest.mark.parametrize("kind", ["freeform", "rational"])
def test_model_derivatives_equal_surface_derivatives(kind):
    # the tensor-product model with moved poles must reproduce Surface.derivatives of the moved surface
    srf = bump_surface() if kind == "freeform" else trimmed_sphere(3.0)
    free = interior(srf)
    u0, u1, v0, v1 = srf.bounds
    model = _Model(
        srf, free, np.linspace(u0, u1, 17), np.linspace(v0, v1, 13), R_MIN, 0.97, 0.1, smoothing=2.0
    )
    d = np.random.default_rng(1).normal(scale=0.05, size=len(free))
    S = model.derivatives(d)
    new = srf.with_poles(model.poles(d))
    uu, vv = np.meshgrid(model.su, model.sv, indexing="ij")
    ref = new.derivatives(uu, vv, 2)
    for k, l in S:
        scale = np.abs(ref[..., k, l, :]).max()
        np.testing.assert_allclose(S[(k, l)], ref[..., k, l, :], atol=1e-12 * scale)
    kappa, _ = model.kappa(S)
    c = new.principal_curvatures(uu, vv)
    # smoothed max |k| is within 2 eps (eps = 1e-3 / R_min) of the exact one
    np.testing.assert_allclose(
        kappa[model.valid], np.maximum(abs(c.kmax), abs(c.kmin))[model.valid], atol=2.1e-3 / R_MIN
    )


@pytest.mark.parametrize("kind", ["freeform", "rational"])
def test_gradient_equals_finite_differences(kind):
    srf = bump_surface() if kind == "freeform" else trimmed_sphere(3.0)
    free = interior(srf)
    u0, u1, v0, v1 = srf.bounds
    model = _Model(
        srf, free, np.linspace(u0, u1, 21), np.linspace(v0, v1, 19), R_MIN, 0.9, 0.2, smoothing=3.0
    )
    model.mu = np.random.default_rng(3).uniform(0, 5, model.a.shape)  # augmented-Lagrangian multipliers
    d = np.random.default_rng(2).normal(scale=0.05, size=len(free))
    f, g = model.objective(d, 50.0)
    h = 1e-6
    fd = np.array(
        [
            (model.objective(d + h * e, 50.0)[0] - model.objective(d - h * e, 50.0)[0]) / (2 * h)
            for e in np.eye(len(d))
        ]
    )
    np.testing.assert_allclose(g, fd, atol=1e-6 * np.abs(g).max())


@pytest.mark.parametrize("kind", ["freeform", "rational"])
def test_compiled_objective_equals_numpy_reference(kind):
    # the compiled kernel (one loop over the samples) against the numpy formulation of the same
    # objective (tensor-product matrix products, fundamental forms by array operations), with the
    # target at the median excess: half the samples penalised (gradient active), half not
    srf = bump_surface() if kind == "freeform" else trimmed_sphere(3.0)
    free = interior(srf)
    u0, u1, v0, v1 = srf.bounds
    model = _Model(
        srf, free, np.linspace(u0, u1, 23), np.linspace(v0, v1, 17), R_MIN, 0.9, 0.2, smoothing=3.0
    )
    model.mu = np.random.default_rng(5).uniform(0, 5, model.a.shape)
    d = np.random.default_rng(6).normal(scale=0.05, size=len(free))
    for lam in (10.0, 1e4):
        kap, _ = model.kappa(model.derivatives(d))
        model.target = float(np.median((R_MIN * kap + model.mu / lam)[model.valid]))
        excess = R_MIN * kap - model.target + model.mu / lam
        assert np.any(excess[model.valid] > 0) and np.any(excess[model.valid] < 0)
        f, g = model.objective(d, lam)
        f_ref, g_ref = model.reference_objective(d, lam)
        assert f == pytest.approx(f_ref, rel=1e-12)
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-10 * np.abs(g_ref).max())


def test_bump_becomes_compliant(faired):
    srf, new, rep = faired
    before = curvature_report(srf, TUBE, GFRP)
    assert not before.ok and before.worst_radius < 1.0
    assert rep.success, rep.message
    assert rep.worst_radius_before == pytest.approx(before.worst_radius, rel=1e-12)
    assert rep.worst_radius_after >= R_MIN
    assert rep.violated_fraction_after == 0.0 and rep.violated_fraction_before > 0.0
    # independent check with OCC's own curvature on another grid (GeomLProp_SLProps)
    uu, vv = new.sample_grid(57, 61)
    occ = _occ.curvatures_at(new.occ, np.stack([uu.ravel(), vv.ravel()], -1))
    assert np.nanmax(np.abs(occ)) <= 1.0 / R_MIN


def test_fairing_stays_close(faired):
    srf, new, rep = faired
    # the bump is about 1 m high on the surface; the fix moves the surface much less on average
    assert rep.mean_deviation < 0.05
    assert rep.max_deviation < 0.5
    # the report's deviation is the distance from the old points to the new surface: at most the
    # point-to-point distance at the same parameters, and at least its normal part
    uu, vv = srf.sample_grid(80, 80)
    old_pts, new_pts = srf.evaluate(uu, vv), new.evaluate(uu, vv)
    assert rep.max_deviation <= np.linalg.norm(new_pts - old_pts, axis=-1).max() + 1e-9
    assert rep.max_pole_move == pytest.approx(np.linalg.norm(new.poles - srf.poles, axis=-1).max(), rel=1e-12)


def test_boundary_poles_and_curves_unchanged(faired):
    srf, new, _ = faired
    for edge in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        np.testing.assert_array_equal(new.poles[edge], srf.poles[edge])
    t = np.linspace(0, 1, 33)
    for u, v in ((t, 0 * t), (t, 0 * t + 1), (0 * t, t), (0 * t + 1, t)):
        np.testing.assert_allclose(new.evaluate(u, v), srf.evaluate(u, v), atol=1e-12)
    np.testing.assert_array_equal(new.uknots, srf.uknots)
    assert new.degrees == srf.degrees


def test_compliant_surface_comes_back_unchanged():
    srf = trimmed_sphere(5.0)  # R 5 m > R_min 3.9 m
    new, rep = fair(srf, TUBE, GFRP)
    assert new is srf
    assert rep.success and rep.max_deviation == 0.0 and rep.mean_deviation == 0.0
    assert rep.iterations == 0 and rep.max_pole_move == 0.0
    assert rep.worst_radius_after == rep.worst_radius_before == pytest.approx(5.0, rel=1e-9)


def test_bounded_moves_bound_the_deviation():
    # pole moves <= 0.3 m cannot flatten a 1.5 m pole bump: the report says so, the shape still
    # improves strictly and no surface point moves more than 0.3 m (convex hull property)
    srf = bump_surface()
    new, rep = fair(srf, TUBE, GFRP, max_deviation=0.3, maxiter=60, rounds=3)
    assert not rep.success
    assert "still fails" in rep.message and "0.3" in rep.message
    assert rep.improved and rep.worst_radius_after > 1.5 * rep.worst_radius_before
    assert np.linalg.norm(new.poles - srf.poles, axis=-1).max() <= 0.3 + 1e-12
    uu, vv = srf.sample_grid(60, 60)
    moved = np.linalg.norm(new.evaluate(uu, vv) - srf.evaluate(uu, vv), axis=-1)
    assert moved.max() <= 0.3 + 1e-9
    assert rep.max_deviation <= 0.3 + 1e-9


def test_rational_bump_is_faired_and_keeps_its_weights():
    srf0 = bump_surface()
    i, j = np.meshgrid(np.arange(10), np.arange(10), indexing="ij")
    weights = 1.0 + 0.3 * np.sin(i) * np.cos(j) ** 2  # positive, non-uniform: a true NURBS
    srf = srf0.with_poles(srf0.poles, weights)
    assert srf.is_rational
    new, rep = fair(srf, TUBE, GFRP)
    assert rep.success, rep.message
    assert new.is_rational
    np.testing.assert_array_equal(new.weights, srf.weights)
    uu, vv = new.sample_grid(50, 50)
    occ = _occ.curvatures_at(new.occ, np.stack([uu.ravel(), vv.ravel()], -1))
    assert np.nanmax(np.abs(occ)) <= 1.0 / R_MIN


def test_impossible_case_reports_how_close_it_got():
    # a 3 m sphere (R_min 3.9 m) with its boundary fixed and 5 cm moves: the worst point is on the
    # boundary, nothing can fix it; the result is never worse than the input
    srf = trimmed_sphere(3.0)
    new, rep = fair(srf, TUBE, GFRP, max_deviation=0.05, maxiter=30, rounds=2, check_samples=(30, 30))
    assert not rep.success
    assert "still fails" in rep.message and "1.303" in rep.message  # R_min / R = 3.909 / 3
    assert rep.worst_radius_after >= rep.worst_radius_before
    assert rep.max_deviation <= 0.05 + 1e-9


def test_report_json_round_trip(faired):
    _, _, rep = faired
    back = FairingReport.from_dict(json.loads(json.dumps(rep.to_dict(), allow_nan=False)))
    assert back == rep
    assert "fairing" in rep.summary() and f"{rep.worst_radius_after:.3f}" in rep.summary()
    flat = FairingReport(0, 0, 0, math.inf, math.inf, R_MIN, 0, 0, 0, 0, True, "flat")
    assert FairingReport.from_dict(json.loads(json.dumps(flat.to_dict(), allow_nan=False))) == flat
    with pytest.raises(InputError, match="fairing_report"):
        FairingReport.from_dict({"type": "x"})


def test_progress_true_logs_each_round(caplog):
    with caplog.at_level(logging.INFO, logger="gscad.surfaces.fairing"):
        fair(bump_surface(), TUBE, GFRP, maxiter=5, rounds=2, progress=True)
    rounds = [r.getMessage() for r in caplog.records if "fairing round" in r.getMessage()]
    assert len(rounds) == 2 and "worst utilisation" in rounds[0]


def test_progress_callback_and_no_interior():
    calls = []
    srf = bump_surface()
    fair(srf, TUBE, GFRP, maxiter=5, rounds=2, progress=lambda *a: calls.append(a))
    assert [c[0] for c in calls] == [1, 2] and calls[1][1] == 10 * calls[0][1]
    # a 2 x 2 bilinear patch has no interior pole; a bent one has a curvature to fix
    poles = np.array([[[0, 0, 0], [0, 1, 1]], [[1, 0, 1], [1, 1, 0]]], float) * 0.5
    hypar = Surface.from_poles(poles, udegree=1, vdegree=1)
    new, rep = fair(hypar, TUBE, GFRP)
    assert new is hypar and not rep.success and "no free poles" in rep.message


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"max_deviation": 0.0}, "max_deviation"),
        ({"max_deviation": -1.0}, "max_deviation"),
        ({"max_deviation": float("nan")}, "max_deviation"),
        ({"target": 1.5}, "target"),
        ({"maxiter": 0}, "maxiter"),
        ({"samples": (0, 4)}, "samples"),
        ({"smoothing": -1.0}, "smoothing"),
        ({"check_samples": 1}, "check_samples"),
        ({"term": "forever"}, "term"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        fair(bump_surface(), TUBE, GFRP, **kwargs)
    with pytest.raises(InputError, match="Surface"):
        fair(np.zeros((3, 3, 3)), TUBE, GFRP)  # type: ignore[arg-type]


def test_free_boundary_lets_a_small_sphere_patch_flatten():
    # a 3 m sphere patch (3 x 3 rational poles, R_min 3.9 m): with its boundary fixed the only interior
    # pole cannot lower the curvature at the boundary; freed, the whole patch flattens to R >= R_min
    ax = gp_Ax3(gp_Pnt(0.0, 0.0, 0.0), gp_Dir(0.0, 0.0, 1.0))
    cap = Surface(Geom_RectangularTrimmedSurface(Geom_SphericalSurface(ax, 3.0), 0.0, 1.0, 0.2, 1.0))
    assert cap.poles.shape[:2] == (3, 3)
    same, fixed = fair(cap, TUBE, GFRP, check_samples=(40, 40))
    assert not fixed.success and fixed.worst_radius_after == pytest.approx(3.0, rel=1e-6)
    new, rep = fair(cap, TUBE, GFRP, fixed_boundary=False, check_samples=(40, 40))
    assert rep.success, rep.message
    assert np.linalg.norm(new.poles[0] - cap.poles[0], axis=-1).max() > 0.01  # boundary poles moved
    uu, vv = new.sample_grid(31, 37)
    occ = _occ.curvatures_at(new.occ, np.stack([uu.ravel(), vv.ravel()], -1))
    assert np.nanmax(np.abs(occ)) <= 1.0 / R_MIN
    np.testing.assert_array_equal(new.weights, cap.weights)
