"""The imperfection and the limit-point search (gscad.analysis.imperfection) against closed forms.

- a pin-ended column of 3-DOF rods with an initial sine imperfection w0: its midspan deflection under an axial
  load P is w0 / (1 - P/Pcr) (Perry/Ayrton), Pcr = π² EI / L²; its critical factor is Pcr and its mode the sine;
- the von Mises two-bar truss: its limit load is the maximum of P(w) = 2 N (h - w) / L (the exact truss,
  research/analysis.md §4.6), within the search's bracket;
- the scaled mode's largest node displacement is exactly span / 300; bad ``imperfection`` values are refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from analysis_helpers import braced_cap
from scipy.optimize import minimize_scalar

from gscad.analysis import StructuralModel, relax
from gscad.analysis.imperfection import (
    LimitPoint, critical_mode, imperfect_limit, imperfection_amplitude, imperfection_loads, limit_point, scaled_mode,
)
from gscad.config import DesignConfig
from gscad.errors import InputError
from gscad.materials import Material, Tube

MAT = Material.gfrp()
TUBE = Tube(0.010, 0.001)  # slender: EA L² / EI ≈ 4e5 at L = 2 m, axial shortening negligible
L, N_EL = 2.0, 40


def _column():
    """A pin-ended column along x (pinned at x = 0, held in y and z at x = L), its erection (straight, no
    load) and its Euler load π² EI / L², N."""
    x = np.linspace(0.0, L, N_EL + 1)
    pts = np.c_[x, 0 * x, 0 * x]
    model = StructuralModel.from_members([pts], TUBE, MAT, supports=pts[[0, -1]])
    model.support_kinds = ["pinned", "yz"]
    erected = relax(model)
    assert erected.converged and erected.stable
    return model, erected, math.pi ** 2 * MAT.E * TUBE.I / L ** 2


def test_column_midspan_amplification_is_perry():
    model, erected, pcr = _column()
    x = model.nodes[:, 0]
    a = L / 2000  # small: the elastica's own stiffening stays below 1e-4 at 5 x amplification
    w0 = np.zeros_like(model.nodes)
    w0[:, 2] = a * np.sin(math.pi * x / L)
    G = np.zeros_like(w0)
    inc = np.zeros_like(w0)
    inc[-1, 0] = -pcr  # λ = P / Pcr
    b = imperfection_loads(model, erected, G, inc, w0)
    factors = [0.2, 0.4, 0.6, 0.8]
    r = limit_point(model, erected, G, inc + b, cap=0.85, factors=factors)
    assert r.factor is None and "no limit point" in r.message  # below Pcr: no limit point
    mid = N_EL // 2
    for lam in factors:
        total = r.states[lam][mid, 2] - erected.nodes[mid, 2] + a  # the imperfection + the displacement
        assert total == pytest.approx(a / (1 - lam), rel=5e-3), lam
        assert abs(r.states[lam][mid, 1]) < 1e-12  # no sideways deflection: the load stays in the plane


def test_column_critical_mode_is_euler():
    model, erected, pcr = _column()
    inc = np.zeros_like(model.nodes)
    inc[-1, 0] = -pcr
    lam, mode, _ = critical_mode(model, erected, np.zeros_like(inc), inc)
    assert lam == pytest.approx(1.0, rel=2e-3)  # discrete rod of 40 elements: 1 - O(1/n²)
    sine = np.sin(math.pi * model.nodes[:, 0] / L)
    assert np.linalg.norm(mode, axis=1) == pytest.approx(sine, abs=2e-3)


def _von_mises():
    """The truss of tests/analysis/test_relax.py: (model, erected, exact limit load P_max, N)."""
    b, h = 1.0, 0.05
    sec = Tube(0.02, 0.002)
    EA = MAT.E * sec.A
    L0 = math.hypot(b, h)
    model = StructuralModel.from_members([np.array([[-b, 0, 0], [0, 0, h]]), np.array([[b, 0, 0], [0, 0, h]])],
                                         sec, MAT, supports=np.array([[-b, 0, 0], [b, 0, 0], [0, 0, h]]))
    model.support_kinds = ["y" if np.allclose(model.nodes[i], [0, 0, h]) else "pinned" for i in model.supports]

    def P(w):
        Lw = math.hypot(b, h - w)
        return 2 * EA * (L0 - Lw) / L0 * (h - w) / Lw

    w = minimize_scalar(lambda w: -P(w), bounds=(0, h), method="bounded", options={"xatol": 1e-12}).x
    return model, relax(model), P(w)


def test_von_mises_truss_limit_point():
    model, erected, pmax = _von_mises()
    inc = np.zeros((3, 3))
    apex = int(np.argmax(model.nodes[:, 2]))
    inc[apex, 2] = -pmax  # λ = P / P_max
    rtol = 1e-3
    r = limit_point(model, erected, np.zeros((3, 3)), inc, cap=1.7, rtol=rtol)
    assert r.factor is not None and r.beyond is not None
    assert r.factor <= 1.0 + 1e-9 <= r.beyond + 2e-9  # the exact limit load inside the bracket
    assert r.beyond - r.factor <= 2 * rtol * r.factor
    # and imperfect_limit with amplitude 0 is the same search of the perfect structure
    again = imperfect_limit(model, erected, np.zeros((3, 3)), inc, 0.0, cap=1.7, rtol=rtol)
    assert again.factor == r.factor and again.amplitude == 0.0


def test_scaled_mode_amplitude_is_span_over_300():
    model, erected, pcr = _column()
    inc = np.zeros_like(model.nodes)
    inc[-1, 0] = -pcr
    _, mode, _ = critical_mode(model, erected, np.zeros_like(inc), inc)
    span = 18.66
    amp = imperfection_amplitude("span/300", span)
    assert amp == span / 300
    w0 = scaled_mode(7.3 * mode, amp)
    assert np.linalg.norm(w0, axis=1).max() == pytest.approx(span / 300, rel=1e-15)
    assert imperfection_amplitude(0.05, span) == 0.05 and imperfection_amplitude(0, span) == 0.0
    assert imperfection_amplitude(" span / 250 ", 10.0) == 0.04


@pytest.mark.parametrize("bad", ["L/300", "span/0", "span/-300", "span/abc", "300", -0.01, math.nan, math.inf])
def test_bad_imperfection_values(bad):
    with pytest.raises(InputError, match=r"analysis.imperfection .*span/N"):
        imperfection_amplitude(bad, 10.0)
    with pytest.raises(InputError, match=r"analysis.imperfection"):
        DesignConfig.from_dict({"analysis": {"imperfection": bad}})


@pytest.mark.parametrize("bad", [True, [1.0]])
def test_imperfection_of_another_type(bad):
    with pytest.raises(InputError, match=r"analysis.imperfection"):
        DesignConfig.from_dict({"analysis": {"imperfection": bad}})


def test_default_and_off():
    assert DesignConfig().analysis.imperfection == "span/300"
    assert DesignConfig.from_dict({"analysis": {"imperfection": 0}}).analysis.imperfection == 0.0


def test_small_dome_limit_point_in_the_analysis_json(tmp_path):
    # the stage's nonlinear checks on a small braced dome: the factor rows are nonlinear_path's, the limit
    # point of the imperfect structure (span/300) is at most the perfect one's and below the linear factor
    # (cap), and analysis/nonlinear.json holds both in its schema
    import json
    from types import SimpleNamespace

    from gscad import _schema
    from gscad.analysis.checks import check
    from gscad.analysis.loads import Combination, LoadCase, LoadSet
    from gscad.pipeline_outputs import write_analysis
    from gscad.stages.structure import nonlinear_checks, nonlinear_path

    m = braced_cap(Tube(0.0417, 0.0035), MAT)
    er = relax(m, self_weight=True)
    F = np.zeros((m.n_nodes, 3))
    F[:, 2] = -2000.0
    loads = LoadSet([LoadCase("G", "G", er.external_loads), LoadCase("S", "S", F)],
                    [Combination("ULS S", "ULS", {"G": 1.0, "S": 1.5})])
    ch = check(m, er, loads, deflection_limit=1.0)
    span = 4.0
    result = SimpleNamespace(checks=ch, erected=er, loads=loads, model=m, span=span, nonlinear=[], limit_point=None,
                             match=None)
    rows, limit = nonlinear_checks(result, [0.5], "span/300")
    assert rows == nonlinear_path(result, [0.5])
    perfect = nonlinear_checks(result, [], 0.0)[1]
    assert perfect is None  # imperfection 0: no search
    assert limit.amplitude == span / 300 and limit.combination == "ULS S"
    assert limit.linear_factor == ch.buckling_factor == limit.cap
    G, inc = er.external_loads, loads.forces("ULS S") - er.external_loads
    exact = limit_point(m, er, G, inc, cap=limit.cap)
    bound = exact.factor if exact.factor is not None else limit.cap
    assert limit.factor is not None and 0 < limit.factor <= bound * (1 + 2 * limit.rtol)
    # the lower of the two signs of the mode, each solved alone
    lam_cr, mode, b = critical_mode(m, er, G, inc)
    assert limit.mode_factor == lam_cr and np.linalg.norm(mode, axis=1).max() == pytest.approx(1.0, rel=1e-15)
    signs = {sign: limit_point(m, er, G, inc + sign * limit.amplitude * b, cap=limit.cap) for sign in (1, -1)}
    assert limit.factor == signs[limit.sign].factor == min(r.factor if r.factor is not None else math.inf
                                                           for r in signs.values())
    result.nonlinear, result.limit_point = rows, limit
    files = write_analysis(result, tmp_path)
    data = json.loads(files["nonlinear.json"].read_text())
    _schema.check(data, _schema.NONLINEAR, "nonlinear.json")
    assert data["limit_point"]["factor"] == limit.factor and data["factors"] == rows


def test_the_report_marks_a_limit_point_below_the_design_load_as_a_warning_not_a_verdict():
    from gscad.pipeline_outputs import _limit_point_row

    def lp(factor):
        return LimitPoint(factor=factor, cap=4.0, beyond=None if factor is None else factor * 1.02, amplitude=0.05,
                          sign=-1, max_displacement=0.08, node=3, steps=8, newton=20, chords=70, rtol=0.02,
                          message="", combination="ULS W", linear_factor=4.0, mode_factor=1.5)

    assert _limit_point_row(lp(0.98)).verdict == "warning"  # below 1: the design load not reached in the rod model
    assert _limit_point_row(lp(1.3)).verdict == "ok"
    row = _limit_point_row(lp(None))
    assert row.verdict == "ok" and "no limit point below 4.00 x ULS W" in row.value
