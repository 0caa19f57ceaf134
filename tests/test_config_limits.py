"""Plausibility limits of the design file (gscad/config.py RANGES) and of the Material/Tube constructors
(gscad/materials.py LIMITS): NaN, inf and values outside the documented ranges are refused with the key,
the range and what the value means."""

from __future__ import annotations

import math

import pytest

from gscad.config import RANGES, DesignConfig
from gscad.errors import InputError
from gscad.fabrication.cutting_list import check_stock
from gscad.materials import Material, Tube

_INTS = {"search.trials", "search.workers", "analysis.subdivide"}


def _data(key: str, value) -> dict:
    *tables, name = key.split(".")
    data: dict = {name: value}
    for t in reversed(tables):
        data = {t: data}
    if tables == ["material"]:
        data["material"]["name"] = "custom"
    return data


def _cases():
    for key, (lo, hi, lo_open, _, _) in RANGES.items():
        if key in _INTS:
            yield key, lo - 1
            yield key, hi + 1
            continue
        yield key, math.nan
        yield key, math.inf
        yield key, -math.inf
        yield key, (lo if lo_open else lo - max(1.0, abs(lo)) if lo <= 0 else lo / 2)
        yield key, hi * 10 if hi > 0 else hi + 1


@pytest.mark.parametrize("key, value", list(_cases()))
def test_implausible_values_are_refused_with_the_key_and_range(key, value):
    with pytest.raises(InputError) as info:
        DesignConfig.from_dict(_data(key, value))
    msg = str(info.value)
    assert key in msg and "\n" not in msg
    lo, hi = RANGES[key][:2]
    assert f"{hi:g}" in msg  # the range is given


@pytest.mark.parametrize("key", list(RANGES))
def test_the_defaults_and_the_range_ends_are_accepted(key):
    lo, hi, lo_open, _, _ = RANGES[key]
    DesignConfig.from_dict(_data(key, hi))
    if not lo_open:
        DesignConfig.from_dict(_data(key, lo))


def test_a_huge_modulus_prints_no_300_digit_number():
    with pytest.raises(InputError, match=r"material.E = 1e\+300 Pa is outside the plausible range") as info:
        DesignConfig.from_dict({"material": {"name": "custom", "E": 1e300}})
    assert len(str(info.value)) < 300
    with pytest.raises(InputError, match="material.E"):  # checked whatever the material's name
        DesignConfig.from_dict({"material": {"E": math.nan}})


def test_negative_pitch_says_pitch_must_be_positive():
    with pytest.raises(InputError, match=r"mesh.pitch = -1 must be > 0"):
        DesignConfig.from_dict({"mesh": {"pitch": -1.0}})
    with pytest.raises(InputError, match="pitch must be > 0") as info:
        check_stock(12.0, 0.25, -1.0)
    assert "clearance" not in str(info.value)


def test_nonlinear_factors_must_be_finite():
    with pytest.raises(InputError, match="analysis.nonlinear_factors"):
        DesignConfig.from_dict({"analysis": {"nonlinear_factors": [1.0, math.nan]}})


@pytest.mark.parametrize("make, words", [
    (lambda: Material("x", E=1e300, G=3.5e9, density=1850.0, strength=4e8), "Young's modulus E 1e\\+300"),
    (lambda: Material("x", E=25e9, G=1e13, density=1850.0, strength=4e8), "shear modulus G"),
    (lambda: Material("x", E=25e9, G=3.5e9, density=1e6, strength=4e8), "density"),
    (lambda: Material("x", E=25e9, G=3.5e9, density=1850.0, strength=1e12), "strength"),
    (lambda: Material("x", E=25e9, G=3.5e9, density=1850.0, strength=4e8, gamma_long=0.5), "gamma_long"),
    (lambda: Material("x", E=math.nan, G=3.5e9, density=1850.0, strength=4e8), "finite"),
    (lambda: Tube(5.0, 0.01), "tube diameter 5 m"),
    (lambda: Tube(0.04, -0.001), "wall thickness"),
    (lambda: Tube(0.04, math.inf), "wall thickness"),
])
def test_material_and_tube_refuse_absurd_values(make, words):
    with pytest.raises(InputError, match=words):
        make()
