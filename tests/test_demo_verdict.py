"""The demo's verdict (issue 12): the built-in design passes every check with margin, on any machine.

The demo design (gscad.data.demo.DESIGN) is run once per session (about a minute on a 2-core machine) and
its figures are checked against the limits the checks use, with a margin: every utilisation <= 0.90, so
that round-off, another BLAS or a nearby guide trial cannot tip it over (the old demo passed on one
machine and failed on another at 1.03). No figure of the design is typed here: the limits come from the
code (Material allowables, Checks limits), the values from the run.

The deviation of the erected shape from the design surface is measured independently of the analysis
package: the distance of every erected node to its closest point on the (faired) target surface
(Surface.closest_point), against span / 100 (span: the largest horizontal extent of the model's nodes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gscad.data import demo

MAX_UTILISATION = 0.90  # demo.MAX_UTILISATION: the margin the demo design is chosen for
DEVIATION_SPAN_FRACTION = 1 / 100  # the default limit of the deviation check


@pytest.fixture(scope="session")
def design():
    from gscad.pipeline import Design

    return Design.demo().run()


@pytest.fixture(scope="session")
def deviation(design):
    """(largest distance of an erected node to the design surface, m; limit span / 100, m)."""
    nodes = design.erected.nodes
    _, closest = design.target.closest_point(nodes)
    return float(np.linalg.norm(nodes - closest, axis=1).max()), DEVIATION_SPAN_FRACTION * design.model.span()


def utilisations(design, deviation) -> dict[str, float]:
    ch, e = design.checks, design.erected
    dev, dev_limit = deviation
    return {
        "erection stress / long-term allowable": e.stress_max / ch.erection_allowable,
        "ULS stress / short-term allowable": ch.governing("max_stress").max_stress / ch.load_allowable,
        "SLS deflection / limit": ch.governing("max_displacement").max_displacement / ch.deflection_limit,
        "buckling minimum / factor": ch.min_buckling_factor / ch.buckling_factor,
        "deviation from the design surface / (span / 100)": dev / dev_limit,
    }


def test_the_demo_margin_is_the_documented_one():
    assert demo.MAX_UTILISATION == MAX_UTILISATION


def test_every_check_passes(design):
    assert design.erected.converged
    assert design.checks is not None and design.checks.passed, design.checks
    # every boolean check the design reports (the new ones too) is True
    s = design.summary()
    assert s["checks_passed"] is True
    assert all(v is True for k, v in s.items() if k.endswith("_ok")), {k: v for k, v in s.items() if k.endswith("_ok")}


def test_every_utilisation_is_at_most_0_90(design, deviation):
    u = utilisations(design, deviation)
    assert all(math.isfinite(v) and v > 0 for v in u.values()), u
    over = {k: round(v, 3) for k, v in u.items() if v > MAX_UTILISATION}
    assert not over, f"utilisation above {MAX_UTILISATION}: {over} (all: { {k: round(v, 3) for k, v in u.items()} })"


def test_every_item_of_the_verdict_has_the_margin(design):
    # the checks' own list (gscad.analysis.Checks.items: erection stress, stress, deflection, buckling,
    # deviation, stability, and any check added later), each utilisation <= 1 when it passes
    items = design.checks.items
    assert {"erection stress", "stress", "deflection", "buckling", "deviation"} <= {i.name for i in items}
    over = {i.name: round(i.utilisation, 3) for i in items if not (i.passed and i.utilisation <= MAX_UTILISATION)}
    assert not over, f"utilisation above {MAX_UTILISATION} or failed: {over}"


def test_the_limits_are_the_documented_ones(design):
    # the allowables of the paper's GFRP (REFERENCES.md): 400 MPa / 3 long term, 400 MPa / 2 short term;
    # buckling factor >= 3 and deflection <= span / 200, span = the largest plan distance between two
    # supports (the design file's defaults), recomputed here from the supports
    ch = design.checks
    assert ch.erection_allowable == pytest.approx(400e6 / 3)
    assert ch.load_allowable == pytest.approx(400e6 / 2)
    assert ch.min_buckling_factor == 3.0
    xy = np.asarray(design.trimmed.supports, float)[:, :2]
    span = float(np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(-1)).max())
    assert ch.deflection_limit == pytest.approx(span / 200)
    # the deviation limit this test applies (span / 100 over the nodes' plan extent) is not looser
    assert design.model.span() <= span + 1e-9


def test_the_design_uses_the_documented_choices(design):
    d = demo.DESIGN
    c = design.config
    assert c.mesh.pitch == d["pitch"]
    assert c.search.structural == d["structural"]
    assert len(design.structural_choice) == d["structural"]
    kept = design.structural_choice[0]
    assert kept["margin"] == max(t["margin"] for t in design.structural_choice if t.get("margin") is not None)
    # the kept candidate's margin is the smallest of allowable / value over the design's own checks
    assert kept["margin"] >= 1 / MAX_UTILISATION - 1e-9
