"""Resource guards of gscad/surfaces: an extension distance beyond 10 x the surface's size (or 10 km) and a
curvature map beyond 2,000 x 2,000 samples are refused before any work."""

from __future__ import annotations

import pytest

from gscad.cli import main
from gscad.data import demo
from gscad.errors import InputError
from gscad.materials import Material, Tube
from gscad.surfaces import curvature_report, extend
from gscad.surfaces.curvature import MAX_SAMPLES, parse_samples
from gscad.surfaces.domain import EXTEND_FACTOR, MAX_EXTEND


@pytest.fixture(scope="module")
def target():
    return demo.target_surface()


def test_an_absurd_extension_is_refused(target):
    with pytest.raises(InputError, match=r"1e\+09 m is more than .*10 x the surface's size"):
        extend(target, 1e9)
    limit = min(EXTEND_FACTOR * target.size, MAX_EXTEND)
    with pytest.raises(InputError, match="largest extension"):
        extend(target, 1.01 * limit)
    assert extend(target, 2.0).size > target.size  # a plausible band is still accepted


def test_a_huge_curvature_map_is_refused(target):
    with pytest.raises(InputError, match=r"at most 2000 samples.*74.5 GiB"):  # 8 B x 1e10 = 74.5 GiB
        curvature_report(target, Tube(0.0417, 0.0035), Material.gfrp(), samples=100000)
    with pytest.raises(InputError, match="at most 2000"):
        parse_samples((10, MAX_SAMPLES + 1))
    assert parse_samples(MAX_SAMPLES) == (MAX_SAMPLES, MAX_SAMPLES)


def test_cli_curvature_samples_100000_exits_2(capsys):
    assert main(["surface", "curvature", "demo", "--samples", "100000"]) == 2
    err = capsys.readouterr().err.strip()
    assert "at most 2000 samples" in err and "\n" not in err


def test_cli_extend_1e9_exits_2(capsys):
    assert main(["mesh", "demo", "--extend", "1e9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "domain.extend" in err and "\n" not in err
