"""The built-in demo: a Solidays-like blob from a wireframe (issue 2, item 9)."""

from __future__ import annotations

import numpy as np
import pytest

from gscad.data import demo
from gscad.surfaces import Surface


@pytest.fixture(scope="module")
def target() -> Surface:
    return demo.target_surface()


@pytest.fixture(scope="module")
def samples(target):
    uu, vv = target.sample_grid(121, 121)
    return uu, vv, target.evaluate(uu, vv)


def test_size_like_the_solidays_gridshell(target, samples):
    # the paper: "This structure of 300 m²"; the brief: footprint ~25 x 15 m (or a bit smaller so that
    # the shell, not the footprint, is ~300 m²), 5-7 m high
    area = target.area()
    assert 250.0 <= area <= 350.0
    # independent check of the quadrature: the area of a fine triangulation (converges from below)
    _, _, P = samples
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    tri = 0.5 * (np.linalg.norm(np.cross(b - a, c - a), axis=-1)
                 + np.linalg.norm(np.cross(c - a, d - a), axis=-1))
    assert tri.sum() == pytest.approx(area, rel=2e-3) and tri.sum() < area
    lo, hi = P.reshape(-1, 3).min(axis=0), P.reshape(-1, 3).max(axis=0)
    assert 18.0 <= hi[0] - lo[0] <= 26.0  # length
    assert 11.0 <= hi[1] - lo[1] <= 16.0  # width
    assert 5.0 <= hi[2] <= 7.0  # height
    assert lo[2] > -1e-6  # nothing below the ground


def test_outline_lies_on_the_ground(target):
    # the four boundary iso-curves are the outline curves of the wireframe, at z = 0
    u0, u1, v0, v1 = target.bounds
    t = np.linspace(0.0, 1.0, 401)
    for u, v in ((u0 + 0 * t, v0 + t * (v1 - v0)), (u1 + 0 * t, v0 + t * (v1 - v0)),
                 (u0 + t * (u1 - u0), v0 + 0 * t), (u0 + t * (u1 - u0), v1 + 0 * t)):
        assert np.abs(target.evaluate(u, v)[:, 2]).max() < 1e-6
    uu, vv = target.sample_grid(41, 41)
    assert target.evaluate(uu, vv)[1:-1, 1:-1, 2].min() > 0.0  # the interior stands above it


def test_meshable_no_folds_no_degenerate_corners(target):
    uu, vv = target.sample_grid(81, 81)
    d = target.derivatives(uu, vv, 1)
    su, sv = d[..., 1, 0, :], d[..., 0, 1, :]
    n = target.normal(uu, vv)
    assert np.all(n[..., 2] > 0.05)  # a graph over the footprint, normal up: no fold, no overhang
    cos = np.einsum("...i,...i->...", su, sv) / (np.linalg.norm(su, axis=-1) * np.linalg.norm(sv, axis=-1))
    angle = np.degrees(np.arccos(np.abs(cos)))
    assert angle.min() > 30.0  # iso-curves never nearly tangent (corners included)
    for i, j in ((0, 0), (0, -1), (-1, 0), (-1, -1)):
        assert angle[i, j] > 45.0  # interior angle between 45° and 135°: a real corner


def test_curvature_mostly_within_eq2(target):
    # Eq. 2: R_min >= E v / sigma_allow = 25e9 * 0.02085 / (400e6 / 3) = 3.909 m for the GFRP tube
    r_req = demo.tube().min_radius(demo.material())
    assert r_req == pytest.approx(25e9 * 0.02085 / (400e6 / 3))
    uu, vv = target.sample_grid(121, 121)
    d = target.derivatives(uu, vv, 1)
    da = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1)
    r = target.principal_curvatures(uu, vv).min_radius
    bad = float(np.sum(da * (r < r_req)) / np.sum(da))
    assert 0.01 < bad < 0.08  # mostly satisfied; a small area (corners, two ridge spots) left for fairing
    assert np.nanmin(r) > 0.4 * r_req  # and mildly: no kink or near-crease anywhere
    # the middle of the shell (the central half in both directions, around the ridge) is within 20 %
    mid = slice(30, 91)
    assert np.nanmin(r[mid, mid]) > 0.8 * r_req


def test_wireframe_is_on_the_surface(target):
    profiles, guides = demo.wireframe()
    assert len(profiles) == 5 and len(guides) == 4
    for curve in profiles + guides:
        assert curve.ndim == 2 and curve.shape[1] == 3
        _, near = target.closest_point(curve)
        assert np.linalg.norm(near - curve, axis=-1).max() < 3e-4  # the Gordon tolerance
    # outline curves (first and last of each family) are on the ground
    for curve in (profiles[0], profiles[-1], guides[0], guides[-1]):
        assert np.abs(curve[:, 2]).max() < 1e-12
    # rebuilding from the wireframe gives the same surface (deterministic)
    again = Surface.from_wireframe(profiles, guides)
    assert np.abs(again.poles - target.poles).max() == 0.0


def test_cached_and_the_other_demo_parts(target):
    assert demo.target_surface() is target
    assert demo.tube().diameter == 0.0417 and demo.tube().thickness == 0.0035
    assert demo.material().E == 25e9
    plane = demo.cutting()
    assert plane.point == (0.0, 0.0, 0.0) and plane.normal == (0.0, 0.0, 1.0)
    dom = demo.domain_surface()
    assert dom is demo.domain_surface()
    u0, u1, v0, v1 = target.bounds
    d0, d1, e0, e1 = dom.bounds
    assert d0 < u0 and d1 > u1 and e0 < v0 and e1 > v1
    uu, vv = target.sample_grid(9, 9)
    assert np.abs(dom.evaluate(uu, vv) - target.evaluate(uu, vv)).max() < 1e-7  # extension keeps gsSrf


def test_the_shape_stage_reports_every_fairing_round():
    # the demo's shape stage fairs the surface; with progress it says each penalty round, with the worst
    # utilisation of the surface after it
    from gscad import stages
    from gscad.pipeline import Design

    lines: list[str] = []
    shaped = stages.shape(Design.demo().config, progress=lines.append)
    rounds = [line for line in lines if line.startswith("shape: fairing round ")]
    assert len(rounds) == shaped.fairing.rounds
    assert rounds[0].startswith("shape: fairing round 1, worst utilisation ")
