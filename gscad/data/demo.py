"""The built-in demo: a Solidays-like blob (the paper's case study, Figs. 7-10).

A shell of about 300 m² standing on a 19.6 x 12.1 m footprint, 5.5 m high, drawn as a designer would:
a wireframe of the outline on the ground (four curves meeting at four corners) and a few sections
(three transverse arches and two longitudinal ones), turned into one NURBS patch by a Gordon
surface (:func:`gscad.surfaces.builders.from_wireframe`). The sections come from a smooth analytic
sketch (:func:`sketch`), so the wireframe is reproducible to the last digit.

Its curvature mostly satisfies the paper's Eq. 2 for the GFRP tube Ø 41.7 x 3.5 mm
(R_min >= E v / σ_allow = 25e9 · 0.02085 / 133.3e6 ≈ 3.9 m). About 5 % of the area is too curved, as
in the paper's Fig. 11: the four corners, where the roof meets the ground along two directions at
once (radius down to 1.8 m), and two spots on the ridge (3.5 m), which leaves the fairing stage
something to do (``fair`` with the boundary fixed passes in a few seconds, moving the surface < 0.5 m).

At each corner two ground curves cross, so the tangent plane there is horizontal and the surface is
locally a saddle z ≈ c·σ·τ (σ, τ the distances to the two sides). Any smooth extension therefore
rises above the ground again beyond a corner: cutting :func:`domain_surface` by :func:`cutting` gives
the target plus four small corner pieces (about 4 m² each for the default 2 m), touching it at the
corners only; the part to keep is the one containing the target.

Every function is cached: Surfaces are immutable, so sharing them is safe.
"""

from __future__ import annotations

import functools

import numpy as np

from gscad.materials import Material, Tube
from gscad.surfaces.surface import Surface

__all__ = ["wireframe", "sketch", "target_surface", "domain_surface", "cutting", "tube", "material",
           "PROFILE_S", "GUIDE_T", "DESIGN", "MAX_UTILISATION"]

# sketch parameters: half-length and half-width (m), side bulge and its exponent, height (m), top
# flattening, corner twist factor, tilt of one end. Tuned so that the shell is ~300 m² and the curvature
# violations of Eq. 2 are small (worst radius ~1.8 m, ~5 % of the area), mild enough for ``fair`` to
# remove them with the boundary fixed.
_A, _B, _BULGE, _BULGE_POWER, _H, _FLAT, _CORNER, _TILT = 8.9, 5.4, 0.1, 1.5, 5.5, 0.3, 0.3, 0.1

#: Structural choices of the demo design (``gscad.pipeline.Design.demo``), picked by the measured study of
#: benchmarks/bench_demo_design.py so that every check passes under the default loads (snow sk = 0.45
#: kN/m², wind vb = 26 m/s terrain III) with every utilisation <= :data:`MAX_UTILISATION` (erection stress /
#: long-term allowable, ULS stress / short-term allowable, SLS deflection / limit, buckling minimum /
#: factor, deviation of the erected shape from the design surface / (span / 100)), for the default seed
#: of the guide search and for other seeds. tests/test_demo_verdict.py runs it and asserts that; the
#: figures of a run are in its report (no figure is quoted here, so none can drift). The previous
#: design (anchors at z = 0.3, tube 41.7 x 3.5, pitch 1.0) was on a knife-edge: its erection stress and
#: buckling factor moved across their limits from one guide trial to the next.
#:
#: - ``cut``: the anchors on a plane 0.5 m above the ground (a curb or sill): cutting the bottom half
#:   metre off removes the corners where the bars meet the ground with the largest geodesic curvature;
#: - ``pitch``: 0.9 m (the paper's 1.0 m on the Solidays shell): more bars across the flat windward long
#:   wall, which raises the buckling factor and keeps the erected shape closer to the design surface;
#: - ``bracing``: continuous diagonal tubes in both directions ("both", two bracing layers), also
#:   triangulating the cut cells along the outline (``outline_bracing``): with one diagonal per cell the
#:   windward long wall, the flattest part of the shell, buckles locally under the Eurocode vault
#:   pressure (A zone, cpe +0.74);
#: - ``tube``: Ø 40 x 6 mm, a little slimmer than the Solidays tube (41.7 x 3.5) and with a thicker wall:
#:   the erection stress E v / R falls with the diameter (v = 20 mm instead of 20.85 mm) while the
#:   bending stiffness grows (I = 9.55 cm⁴ instead of 7.73 cm⁴), which the buckling factor needs;
#: - ``structural``: the 6 best guide trials of the search are erected and checked, the one whose worst
#:   check has the largest margin is kept (gscad.stages.check_margin: every check of the verdict). The
#:   erection stress, the buckling factor and the deviation vary widely between trials of similar Eq. 3
#:   stress, so one trial is a gamble; the best of six, with this pitch, tube and cut, has kept a margin
#:   for every seed tried (bench_demo_design.py --seeds).
DESIGN = {"cut": "z=0.5", "tube": "40x6", "bracing_tube": "", "bracing": "both", "guides": "geodesic",
          "pitch": 0.9, "snap": 0.2, "outline_bracing": True, "structural": 6}
#: the largest utilisation of any check the demo design is chosen for (tests/test_demo_verdict.py)
MAX_UTILISATION = 0.90

#: sketch parameter s of the transverse sections (profiles); s = ±1 are outline curves
PROFILE_S = (-1.0, -0.5, 0.0, 0.5, 1.0)
#: sketch parameter t of the longitudinal sections (guides); t = ±1 are outline curves
GUIDE_T = (1.0, 0.4, -0.4, -1.0)


def sketch(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The analytic sketch the wireframe is drawn from: (s, t) in [-1, 1]² → (..., 3) points, m.

    Plan: a rectangle 2A x 2B whose sides bulge out by 10 % (as (1 - t²)^1.5, so the corners stay
    near 90°), one end (s = +1) 10 % wider and higher.
    Height: H (1 - s²)(1 - t²)(1 + k (s² + t²) - m s² t²), zero on the outline, the top flattened by
    k, and m chosen so that the twist at the corners is 30 % of the plain product's.
    """
    s, t = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(t, dtype=float))
    m = 2 * _FLAT + 1 - _CORNER
    x = _A * s * (1 + _BULGE * np.clip(1 - t**2, 0, None) ** _BULGE_POWER)
    y = _B * (1 + _TILT * s) * t * (1 + _BULGE * np.clip(1 - s**2, 0, None) ** _BULGE_POWER)
    z = _H * (1 + _TILT * s) * (1 - s**2) * (1 - t**2) * (1 + _FLAT * (s**2 + t**2) - m * s**2 * t**2)
    return np.stack([x, y, z], axis=-1)


@functools.lru_cache(maxsize=None)
def _wireframe() -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    fine = np.linspace(-1.0, 1.0, 9)
    # each curve passes through its crossings with the other family, so the network meets exactly
    t_on_profiles = np.unique(np.concatenate([fine, GUIDE_T]))[::-1]
    s_on_guides = np.unique(np.concatenate([fine, PROFILE_S]))
    profiles = tuple(sketch(s, t_on_profiles) for s in PROFILE_S)
    guides = tuple(sketch(s_on_guides, t) for t in GUIDE_T)
    for a in profiles + guides:
        a.setflags(write=False)
    return profiles, guides


def wireframe() -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The demo wireframe: (profiles, guides), lists of (n, 3) float point arrays, m.

    profiles: 5 transverse curves (along y), the first and last being the short sides of the outline
    (z = 0); guides: 4 longitudinal curves (along x), the first and last being the long sides of the
    outline. Pass them to ``Surface.from_wireframe(profiles, guides)``.
    """
    profiles, guides = _wireframe()
    return [p.copy() for p in profiles], [g.copy() for g in guides]


@functools.lru_cache(maxsize=None)
def target_surface() -> Surface:
    """The shape to build (gsSrf): the Gordon surface of :func:`wireframe`. Its boundary is the
    outline at z = 0; u runs along the profiles (transverse), v along the guides; normal points up."""
    from gscad.surfaces.builders import from_wireframe

    profiles, guides = _wireframe()
    return from_wireframe(list(profiles), list(guides))


@functools.lru_cache(maxsize=None)
def domain_surface(distance: float = 2.0) -> Surface:
    """The meshing domain: :func:`target_surface` extended by ``distance`` m on all four sides."""
    from gscad.surfaces.domain import extend

    return extend(target_surface(), distance)


@functools.lru_cache(maxsize=None)
def cutting():
    """The cutting surface: the ground plane z = 0 (the part above is kept)."""
    from gscad.surfaces.domain import Plane

    return Plane(z=0.0)


@functools.lru_cache(maxsize=None)
def tube() -> Tube:
    """The GFRP tube of the Solidays gridshell: Ø 41.7 x 3.5 mm."""
    return Tube(0.0417, 0.0035)


@functools.lru_cache(maxsize=None)
def material() -> Material:
    """GFRP: E = 25 GPa, 133 MPa long-term allowable stress (``Material.gfrp()``)."""
    return Material.gfrp()
