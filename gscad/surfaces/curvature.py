"""The curvature check of a design surface: Eq. 2 of the paper.

A bar bent to a radius R carries the outer-fibre stress sigma = E v / R (Eq. 1), so a bar lying on the
surface is safe in normal bending only where every principal radius satisfies R >= R_min = E v / sigma
(Eq. 2). :func:`curvature_report` samples the principal curvatures of a :class:`~gscad.surfaces.Surface`
on a uniform (u, v) grid, compares the smallest principal radius with R_min and measures where and by how
much the check fails (area fraction with the surface's own metric, worst point, utilisation R_min / R).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from gscad.errors import GeometryError, InputError
from gscad.materials import Material, Section, Term, section_from_dict

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from gscad.surfaces.surface import Surface

__all__ = ["CurvatureReport", "curvature_report", "parse_samples", "MAX_SAMPLES"]

_SUB = 8  # strips per grid cell for the violated-area integral
# |Su x Sv| below this fraction of its maximum: singular point (sphere pole), curvature undefined. Near
# such a point the rounding error of the curvature grows like eps / density²: 4e-9 relative at 1e-4.
_DEGENERATE = 1e-4
_REFINE_DENSITY = 1e-2  # the worst-point search ignores points below this fraction (noise ~1e-12 there)


#: Largest sample count of a curvature map in each direction (2,000 x 2,000 = 4 million points, about
#: 2 GB of working arrays); beyond it the map is refused before any allocation.
MAX_SAMPLES = 2000


def parse_samples(samples: Any, name: str = "samples", minimum: int = 2,
                  maximum: int = MAX_SAMPLES) -> tuple[int, int]:
    """``n`` or ``(nu, nv)`` → (nu, nv) ints in [``minimum``, ``maximum``]; InputError otherwise."""
    try:
        pair = (samples, samples) if np.ndim(samples) == 0 else tuple(samples)
    except TypeError as exc:
        raise InputError(f"{name} must be an int or a pair (nu, nv), got {samples!r}") from exc
    if len(pair) != 2:
        raise InputError(f"{name} must be an int or a pair (nu, nv), got {samples!r}")
    out = []
    for x in pair:
        try:
            whole = not isinstance(x, bool) and float(x).is_integer()
        except (TypeError, ValueError):
            whole = False
        if not whole:
            raise InputError(f"{name} {samples!r} must be whole numbers of samples")
        if int(x) < minimum:
            raise InputError(f"{name} {samples!r}: give at least {minimum} samples in each direction")
        if int(x) > maximum:
            raise InputError(f"{name} {samples!r}: at most {maximum} samples in each direction ({maximum} x "
                             f"{maximum} = {maximum * maximum:,} points; {int(x)} x {int(x)} would take "
                             f"{8 * int(x) ** 2 / 2 ** 30:.3g} GiB for each array of the map): give fewer "
                             "samples, e.g. 200")
        out.append(int(x))
    return out[0], out[1]


@dataclass
class CurvatureReport:
    """Principal curvatures of a surface sampled on a uniform (u, v) grid, checked against Eq. 2.

    Curvatures are signed: positive where the surface bends towards its normal Su x Sv (OCC's
    convention; a sphere with its outward normal has -1/R). Radii derived from them keep the sign
    (``radii``) or not (``min_radius``). NaN marks samples where the curvature is undefined
    (singular points such as the poles of a sphere).

    Attributes:
        u: (nu,) float, u parameters of the grid rows.
        v: (nv,) float, v parameters of the grid columns.
        points: (nu, nv, 3) float, m, surface points of the grid.
        kmax: (nu, nv) float, 1/m, the algebraically larger principal curvature.
        kmin: (nu, nv) float, 1/m, the algebraically smaller principal curvature.
        area_density: (nu, nv) float, m² per unit (u, v) area: |Su x Sv|.
        required_radius: R_min = E v / sigma_allow of Eq. 2, m.
        allowable_stress: sigma_allow, Pa.
        term: load duration of sigma_allow, "long" or "short".
        section, material: the bar checked.
        area: surface area by the sampled metric, m².
        violated_area: area where the smallest principal radius is below R_min, m².
        worst_uv: (2,) float, parameters of the smallest radius (refined between samples).
        worst_point: (3,) float, m.
        worst_radius: smallest principal radius found, m.
    """

    u: np.ndarray
    v: np.ndarray
    points: np.ndarray
    kmax: np.ndarray
    kmin: np.ndarray
    area_density: np.ndarray
    required_radius: float
    allowable_stress: float
    term: str
    section: Section
    material: Material
    area: float
    violated_area: float
    worst_uv: np.ndarray
    worst_point: np.ndarray
    worst_radius: float

    # ------------------------------------------------------------------ derived maps
    @property
    def samples(self) -> tuple[int, int]:
        return self.u.size, self.v.size

    @property
    def uv(self) -> np.ndarray:
        """(nu, nv, 2) float, the sampled parameters."""
        uu, vv = np.meshgrid(self.u, self.v, indexing="ij")
        return np.stack([uu, vv], -1)

    @property
    def radii(self) -> np.ndarray:
        """(nu, nv, 2) float, m: signed principal radii [1 / kmax, 1 / kmin] (±inf where flat)."""
        with np.errstate(divide="ignore"):
            return np.stack([1.0 / self.kmax, 1.0 / self.kmin], -1)

    @property
    def max_abs_curvature(self) -> np.ndarray:
        """(nu, nv) float, 1/m: max(|kmax|, |kmin|)."""
        return np.maximum(np.abs(self.kmax), np.abs(self.kmin))

    @property
    def min_radius(self) -> np.ndarray:
        """(nu, nv) float, m: the smallest principal radius 1 / max |k| (inf where flat, NaN undefined)."""
        with np.errstate(divide="ignore"):
            return 1.0 / self.max_abs_curvature

    @property
    def utilisation(self) -> np.ndarray:
        """(nu, nv) float: R_min / R = sigma / sigma_allow for the smallest radius (> 1: fails)."""
        return self.required_radius * self.max_abs_curvature

    @property
    def violated(self) -> np.ndarray:
        """(nu, nv) bool: samples where Eq. 2 fails."""
        with np.errstate(invalid="ignore"):
            return self.utilisation > 1.0

    @property
    def undefined(self) -> int:
        """Number of samples where the curvature is undefined (singular points)."""
        return int(np.count_nonzero(~np.isfinite(self.kmax)))

    @property
    def worst_utilisation(self) -> float:
        return self.required_radius / self.worst_radius

    @property
    def violated_fraction(self) -> float:
        """Violated area / total area (0 … 1)."""
        return self.violated_area / self.area if self.area > 0 else 0.0

    @property
    def ok(self) -> bool:
        """True when every sampled principal radius is at least R_min."""
        return bool(self.worst_radius >= self.required_radius)

    # ------------------------------------------------------------------ text, figures, JSON
    def summary(self) -> str:
        """One line: the required radius, the worst point, the utilisation and the violated area."""
        x, y, z = self.worst_point
        verdict = "OK" if self.ok else "FAIL"
        return (
            f"curvature check (Eq. 2, {self.term} term): R_min = E v / sigma = {self.required_radius:.3f} m; "
            f"smallest radius {self.worst_radius:.3f} m at ({x:.2f}, {y:.2f}, {z:.2f}) m, "
            f"utilisation {self.worst_utilisation:.3f}; violated on {self.violated_area:.2f} m² "
            f"({100 * self.violated_fraction:.1f} % of {self.area:.1f} m²) — {verdict}"
        )

    def plot(self, vmin: float = 3.0, vmax: float = 10.0, **kwargs: Any) -> "Figure":
        """Map of the smallest principal radius like the paper's Fig. 11; see :func:`plots.plot_curvature`."""
        from gscad.surfaces.plots import plot_curvature

        return plot_curvature(self, vmin=vmin, vmax=vmax, **kwargs)

    def to_dict(self) -> dict:
        """JSON-ready dict (strict JSON: undefined curvatures become null)."""

        def arr(a: np.ndarray) -> Any:
            a = np.asarray(a, dtype=float)
            return np.where(np.isfinite(a), a, None).tolist() if not np.all(np.isfinite(a)) else a.tolist()

        return {
            "type": "curvature_report",
            "u": arr(self.u),
            "v": arr(self.v),
            "points": arr(self.points),
            "kmax": arr(self.kmax),
            "kmin": arr(self.kmin),
            "area_density": arr(self.area_density),
            "required_radius": self.required_radius,
            "allowable_stress": self.allowable_stress,
            "term": self.term,
            "section": self.section.to_dict(),
            "material": self.material.to_dict(),
            "area": self.area,
            "violated_area": self.violated_area,
            "worst_uv": arr(self.worst_uv),
            "worst_point": arr(self.worst_point),
            "worst_radius": self.worst_radius if math.isfinite(self.worst_radius) else None,
            "ok": self.ok,
            "worst_utilisation": self.worst_utilisation,
            "violated_fraction": self.violated_fraction,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "CurvatureReport":
        if data.get("type") != "curvature_report":
            raise InputError("a curvature report dict must have type 'curvature_report'")

        def arr(x: Any) -> np.ndarray:
            return np.array(x, dtype=float)  # None → nan

        worst = data["worst_radius"]
        return cls(
            u=arr(data["u"]),
            v=arr(data["v"]),
            points=arr(data["points"]),
            kmax=arr(data["kmax"]),
            kmin=arr(data["kmin"]),
            area_density=arr(data["area_density"]),
            required_radius=float(data["required_radius"]),
            allowable_stress=float(data["allowable_stress"]),
            term=data["term"],
            section=section_from_dict(data["section"]),
            material=Material.from_dict(data["material"]),
            area=float(data["area"]),
            violated_area=float(data["violated_area"]),
            worst_uv=arr(data["worst_uv"]),
            worst_point=arr(data["worst_point"]),
            worst_radius=math.inf if worst is None else float(worst),
        )


# ---------------------------------------------------------------------- computation
def _max_abs_curvature(surface: "Surface", u: np.ndarray, v: np.ndarray):
    """(kmax, kmin, |Su x Sv|, points) with NaN curvatures at singular points."""
    with np.errstate(invalid="ignore", divide="ignore"):  # singular points come back as NaN
        c = surface.principal_curvatures(u, v)
    d = surface.derivatives(u, v, 1)
    density = np.linalg.norm(np.cross(d[..., 1, 0, :], d[..., 0, 1, :]), axis=-1)
    return c.kmax, c.kmin, density, d[..., 0, 0, :]


def _fill_undefined(g: np.ndarray) -> np.ndarray:
    """Replace NaN by the mean of defined 4-neighbours (a few passes), then by -1 (not violated)."""
    g = g.copy()
    for _ in range(4):
        bad = ~np.isfinite(g)
        if not bad.any():
            break
        pad = np.pad(g, 1, constant_values=np.nan)
        nb = np.stack([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]])
        cnt = np.isfinite(nb).sum(0)
        with np.errstate(invalid="ignore"):
            mean = np.where(cnt > 0, np.nansum(nb, 0) / np.maximum(cnt, 1), np.nan)
        g[bad] = mean[bad]
    g[~np.isfinite(g)] = -1.0
    return g


def _strips(g: np.ndarray, density: np.ndarray) -> np.ndarray:
    """Per cell (n-1, m-1): the integral over the unit cell of the density where g > 0.

    The cell is cut into ``_SUB`` strips across the second axis; on each strip's mid-line g and the
    density are linear along the first axis, so the part where g > 0 is an interval integrated exactly.
    """
    t = ((np.arange(_SUB) + 0.5) / _SUB)[None, None, :]

    def edge(f: np.ndarray, i: slice) -> np.ndarray:  # values on the cells' first-axis edge i, (.., .., SUB)
        return f[i, :-1, None] * (1 - t) + f[i, 1:, None] * t

    ga, gc = edge(g, np.s_[:-1]), edge(g, np.s_[1:])
    da, dc = edge(density, np.s_[:-1]), edge(density, np.s_[1:])
    with np.errstate(invalid="ignore", divide="ignore"):
        cross = np.clip(ga / (ga - gc), 0.0, 1.0)
    s0 = np.where(ga > 0, 0.0, np.where(gc > 0, cross, 1.0))
    s1 = np.where(ga > 0, np.where(gc > 0, 1.0, cross), 1.0)
    return np.sum(da * (s1 - s0) + (dc - da) * (s1**2 - s0**2) / 2, axis=-1) / _SUB


def _violated_area(g: np.ndarray, density: np.ndarray, du: float, dv: float) -> tuple[float, float]:
    """Integrals of the area and of the area where g > 0, with g and the density bilinear in each cell.

    g, density: (nu, nv) on a uniform grid of steps du, dv. In each cell the strips of :func:`_strips`
    run across the direction in which g varies most, so a straight g = 0 line through the cell is
    integrated exactly (its intercept is linear along the strips and the midpoint rule is exact for
    it): the error is O(h²), from the bilinear interpolation of g. The area is the trapezoidal rule.
    """
    total = float(np.sum(density[:-1, :-1] + density[1:, :-1] + density[:-1, 1:] + density[1:, 1:]) / 4)
    violated = 0.0
    rows = max(1, 2_000_000 // (_SUB * max(g.shape[1] - 1, 1)))  # bounds the temporaries to ~16 MB
    for r in range(0, g.shape[0] - 1, rows):
        gb, db = g[r : r + rows + 1], density[r : r + rows + 1]
        along_u = _strips(gb, db)  # exact along u
        along_v = _strips(gb.T, db.T).T  # exact along v
        du_g = np.abs(gb[1:, :-1] - gb[:-1, :-1]) + np.abs(gb[1:, 1:] - gb[:-1, 1:])
        dv_g = np.abs(gb[:-1, 1:] - gb[:-1, :-1]) + np.abs(gb[1:, 1:] - gb[1:, :-1])
        violated += float(np.sum(np.where(du_g >= dv_g, along_u, along_v)))
    return total * du * dv, violated * du * dv


def _refine_worst(
    surface: "Surface",
    uv0: np.ndarray,
    u_step: float,
    v_step: float,
    min_density: float,
    passes: int = 8,
    n: int = 9,
) -> tuple[np.ndarray, float]:
    """Local maximum of max |k| near the best sample: zooming vectorised grid search in uv.

    Each pass samples an n x n patch of half-width (hu, hv) around the best point so far, then shrinks
    the patch 4 times: after 8 passes the point is within ~1e-5 of a grid step.
    """
    u0, u1, v0, v1 = surface.bounds
    best = np.asarray(uv0, dtype=float)
    kmax, kmin, density, _ = _max_abs_curvature(surface, best[0], best[1])
    k_best = float(max(abs(kmax), abs(kmin)))
    hu, hv = u_step, v_step
    t = np.linspace(-1.0, 1.0, n)
    for _ in range(passes):
        uu, vv = np.meshgrid(
            np.clip(best[0] + hu * t, u0, u1), np.clip(best[1] + hv * t, v0, v1), indexing="ij"
        )
        kmax, kmin, density, _ = _max_abs_curvature(surface, uu, vv)
        k = np.where(density > min_density, np.maximum(np.abs(kmax), np.abs(kmin)), -np.inf)
        k = np.where(np.isfinite(k), k, -np.inf)
        idx = np.unravel_index(int(np.argmax(k)), k.shape)
        if k[idx] > k_best:
            k_best, best = float(k[idx]), np.array([uu[idx], vv[idx]])
        hu, hv = hu / 4.0, hv / 4.0
    return best, k_best


def curvature_report(
    surface: "Surface",
    section: Section,
    material: Material,
    samples: Any = (80, 80),
    term: Term = "long",
    refine: bool = True,
    boundary: Any = "surface",
) -> CurvatureReport:
    """Check Eq. 2 of the paper on a surface: every principal radius R >= R_min = E v / sigma_allow.

    Args:
        surface: the design surface.
        section: the bar section (its ``v_n`` is the outer-fibre distance of normal bending).
        material: the bar material (E and the allowable stress for ``term``).
        samples: ``(nu, nv)`` grid points (or one int for both), uniform in the parameters, bounds
            included; at least 2 and at most MAX_SAMPLES (2,000) each.
        term: "long" (permanent erection stress, default) or "short".
        refine: polish the worst point between samples with a local maximisation of the curvature.
        boundary: the trim to check inside (a :class:`~gscad.surfaces.FaceBoundary`): samples outside
            it are NaN and count for no area. Default: the surface's own ``boundary`` (a face read
            from a CAD file brings its trim); None checks the whole (u, v) box.

    Returns:
        A :class:`CurvatureReport`.

    Raises:
        InputError: bad samples, section, material or term.
        GeometryError: the curvature is undefined at every sample.
    """
    from gscad.surfaces.surface import Surface

    if not isinstance(surface, Surface):
        raise InputError(
            f"curvature_report takes a gscad Surface, not {type(surface).__name__}; "
            "wrap OCC surfaces with Surface(...) or faces with Surface.from_face(...)"
        )
    if not isinstance(section, Section):
        raise InputError(f"section must be a Tube or Rectangle, not {type(section).__name__}")
    if not isinstance(material, Material):
        raise InputError(f"material must be a gscad Material, not {type(material).__name__}")
    nu, nv = parse_samples(samples)
    sigma = material.allowable(term)  # validates term
    r_min = section.min_radius(material, term)
    uu, vv = surface.sample_grid(nu, nv)
    kmax, kmin, density, points = _max_abs_curvature(surface, uu, vv)
    min_density = _DEGENERATE * float(np.nanmax(density)) if np.any(density > 0) else math.inf
    singular = ~(density > min_density)
    kmax = np.where(singular, np.nan, kmax)
    kmin = np.where(singular, np.nan, kmin)
    if boundary == "surface":
        boundary = getattr(surface, "boundary", None)
    if boundary is not None:  # only the trimmed face is built: the rest of the (u, v) box is not checked
        outside = ~boundary.inside_uv(uu, vv)
        kmax, kmin = np.where(outside, np.nan, kmax), np.where(outside, np.nan, kmin)
        density = np.where(outside, 0.0, density)
    kabs = np.maximum(np.abs(kmax), np.abs(kmin))
    if not np.any(np.isfinite(kabs)):
        raise GeometryError(
            "the curvature is undefined at every sample: the surface is degenerate "
            "(zero-area patch); check its control points"
        )
    u0, u1, v0, v1 = surface.bounds
    du, dv = (u1 - u0) / (nu - 1), (v1 - v0) / (nv - 1)
    g = _fill_undefined(r_min * kabs - 1.0)
    area, violated_area = _violated_area(g, np.where(np.isfinite(density), density, 0.0), du, dv)
    i, j = np.unravel_index(int(np.nanargmax(kabs)), kabs.shape)
    worst_uv = np.array([uu[i, j], vv[i, j]])
    k_worst = float(kabs[i, j])
    if refine and k_worst > 0:
        # between samples, stay clear of singular points, whose rounding noise would look like a peak
        refined, k_refined = _refine_worst(
            surface, worst_uv, du, dv, _REFINE_DENSITY / _DEGENERATE * min_density
        )
        if boundary is None or bool(boundary.inside_uv(*refined)):
            worst_uv, k_worst = refined, k_refined
    worst_point = surface.evaluate(worst_uv[0], worst_uv[1])
    return CurvatureReport(
        u=uu[:, 0].copy(),
        v=vv[0].copy(),
        points=points,
        kmax=kmax,
        kmin=kmin,
        area_density=density,
        required_radius=float(r_min),
        allowable_stress=float(sigma),
        term=term,
        section=section,
        material=material,
        area=area,
        violated_area=min(violated_area, area),
        worst_uv=worst_uv,
        worst_point=np.asarray(worst_point, dtype=float),
        worst_radius=1.0 / k_worst if k_worst > 0 else math.inf,
    )
