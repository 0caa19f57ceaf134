"""Materials and cross-sections of the bars.

All values are SI: pascal, metre, kilogram. The allowable curvature of a bar is the paper's Eq. 2/3:
``1 / R_min = sigma_allow / (E * v)`` with ``v`` the outer-fibre distance.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Literal

from gscad.errors import InputError

if TYPE_CHECKING:  # numpy is imported where the stresses are computed: the design file does not need it
    import numpy as np

__all__ = ["Material", "Section", "Tube", "Rectangle", "section_from_dict"]

Term = Literal["long", "short"]


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} {value:g} {unit} must be a finite number > 0")
    return value


#: Plausible ranges of the material and section values (outside them the value is a typo or a unit slip):
#: E and G 1e5 Pa (soft foam) .. 2e12 Pa (above diamond, 1.05e12); density 1e-3 .. 3e4 kg/m³ (osmium:
#: 22,590); strength 1e4 .. 1e11 Pa (above any fibre); partial factors 1 .. 10; tube diameter
#: 1 mm .. 2 m, wall 0.01 mm .. the radius.
LIMITS = {"E": (1e5, 2e12, "Pa"), "G": (1e5, 2e12, "Pa"), "density": (1e-3, 3e4, "kg/m³"),
          "strength": (1e4, 1e11, "Pa"), "gamma": (1.0, 10.0, ""), "diameter": (1e-3, 2.0, "m"),
          "thickness": (1e-5, 1.0, "m")}


def _within(name: str, value: float, key: str, meaning: str) -> float:
    """``value`` as a float, finite and inside LIMITS[key]; InputError naming the range otherwise."""
    value = _positive(name, value, LIMITS[key][2])
    lo, hi, unit = LIMITS[key]
    if not lo <= value <= hi:
        raise InputError(f"{name} {value:.6g} {unit} is outside the plausible range {lo:g} .. {hi:g} {unit} "
                         f"({meaning}): check the value and its unit")
    return value


@dataclass(frozen=True)
class Material:
    """A linear elastic bar material.

    Attributes:
        name: label used in reports and GSA files.
        E: Young's modulus in bending, Pa.
        G: shear modulus, Pa.
        density: kg/m³.
        strength: characteristic strength, Pa.
        gamma_long: partial factor for permanent (erection) stresses.
        gamma_short: partial factor for short-term stresses (erection stage, wind).
    """

    name: str
    E: float
    G: float
    density: float
    strength: float
    gamma_long: float = 3.0
    gamma_short: float = 2.0

    def __post_init__(self) -> None:
        for name, value, unit in (("Young's modulus E", self.E, "Pa"), ("shear modulus G", self.G, "Pa"),
                                  ("density", self.density, "kg/m³"), ("strength", self.strength, "Pa"),
                                  ("partial factor gamma_long", self.gamma_long, ""),
                                  ("partial factor gamma_short", self.gamma_short, "")):
            _positive(name, value, unit)  # every value a finite number > 0 first, then the plausible ranges
        _within("Young's modulus E", self.E, "E", "E is in Pa: GFRP 2.5e10, steel 2.1e11")
        _within("shear modulus G", self.G, "G", "G is in Pa: GFRP 3.5e9, steel 8.1e10")
        _within("density", self.density, "density", "kg/m³: GFRP 1850, steel 7850")
        _within("strength", self.strength, "strength", "characteristic strength in Pa: GFRP 4e8")
        _within("partial factor gamma_long", self.gamma_long, "gamma", "a safety factor >= 1, e.g. 3.0")
        _within("partial factor gamma_short", self.gamma_short, "gamma", "a safety factor >= 1, e.g. 2.0")

    @classmethod
    def gfrp(cls) -> "Material":
        """Pultruded GFRP of the Navier gridshells: E 25 GPa (flexural), 400 MPa, γ 3 long / 2 short."""
        return cls("GFRP", E=25e9, G=3.5e9, density=1850.0, strength=400e6)

    @classmethod
    def timber(cls) -> "Material":
        """Larch-like softwood laths (C24-ish): E 11 GPa, 24 MPa bending, γ 1.3 × k_mod for the long term."""
        return cls("Timber", E=11e9, G=0.69e9, density=450.0, strength=24e6, gamma_long=2.2, gamma_short=1.3)

    def allowable(self, term: Term = "long") -> float:
        """Allowable stress, Pa: strength / gamma for the load duration ``term``."""
        if term == "long":
            return self.strength / self.gamma_long
        if term == "short":
            return self.strength / self.gamma_short
        raise InputError(f"term {term!r} must be 'long' or 'short'")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Material":
        return cls(**data)


class Section:
    """A bar cross-section. ``n`` is the axis of bending out of the surface, ``g`` within it."""

    kind: str
    A: float
    I_n: float  # second moment for bending normal to the surface (normal curvature), m⁴
    I_g: float  # second moment for bending in the surface plane (geodesic curvature), m⁴
    J: float  # torsion constant, m⁴
    v_n: float  # outer-fibre distance for normal bending, m
    v_g: float  # outer-fibre distance for geodesic bending, m

    @property
    def I(self) -> float:  # noqa: E743 - the engineering name
        """The smaller second moment, m⁴ (both are equal for a tube)."""
        return min(self.I_n, self.I_g)

    @property
    def v(self) -> float:
        """Outer-fibre distance of the governing (normal) bending, m."""
        return self.v_n

    def mass_per_length(self, material: Material) -> float:
        """kg/m."""
        return self.A * material.density

    def min_radius(self, material: Material, term: Term = "long") -> float:
        """Eq. 2 of the paper: smallest radius a bar may be bent to, R_min = E v / sigma_allow, m."""
        return material.E * self.v_n / material.allowable(term)

    def allowable_curvature(self, material: Material, term: Term = "long") -> float:
        """1 / R_min, 1/m."""
        return 1.0 / self.min_radius(material, term)

    def bending_stress(self, kn: np.ndarray, kg: np.ndarray, material: Material) -> np.ndarray:
        """Eq. 1: outer-fibre stress of a bar bent to normal and geodesic curvatures kn, kg (1/m), Pa."""
        raise NotImplementedError  # pragma: no cover - every section overrides it

    def to_dict(self) -> dict:
        raise NotImplementedError  # pragma: no cover


@dataclass(frozen=True)
class Tube(Section):
    """Circular hollow section. ``diameter`` outer, ``thickness`` wall, m."""

    diameter: float
    thickness: float
    kind = "tube"

    def __post_init__(self) -> None:
        _within("tube diameter", self.diameter, "diameter", "the outer diameter in m, e.g. 0.0417")
        _within("tube wall thickness", self.thickness, "thickness", "the wall in m, e.g. 0.0035")
        if self.thickness > self.diameter / 2:
            raise InputError(
                f"tube wall {self.thickness:g} m is thicker than the radius {self.diameter / 2:g} m: "
                "give the wall thickness, not the inner diameter"
            )

    @classmethod
    def parse(cls, text: str) -> "Tube":
        """``"41.7x3.5"`` (mm, diameter x wall) → Tube."""
        m = re.fullmatch(r"\s*([0-9.]+)\s*[xX×]\s*([0-9.]+)\s*", text)
        if not m:
            raise InputError(f"tube {text!r} must read DIAMETERxWALL in mm, e.g. 41.7x3.5")
        return cls(float(m.group(1)) / 1000.0, float(m.group(2)) / 1000.0)

    @property
    def inner_diameter(self) -> float:
        return self.diameter - 2 * self.thickness

    @property
    def A(self) -> float:  # type: ignore[override]
        return math.pi / 4 * (self.diameter**2 - self.inner_diameter**2)

    @property
    def I_n(self) -> float:  # type: ignore[override]
        return math.pi / 64 * (self.diameter**4 - self.inner_diameter**4)

    @property
    def I_g(self) -> float:  # type: ignore[override]
        return self.I_n

    @property
    def J(self) -> float:  # type: ignore[override]
        return 2 * self.I_n

    @property
    def v_n(self) -> float:  # type: ignore[override]
        return self.diameter / 2

    @property
    def v_g(self) -> float:  # type: ignore[override]
        return self.diameter / 2

    def bending_stress(self, kn, kg, material):
        """A round tube bends about the resultant axis: sigma = E v sqrt(kn² + kg²)."""
        import numpy as np

        return material.E * self.v_n * np.hypot(kn, kg)

    def gsa_description(self) -> str:
        """GSA catalogue string, mm: ``STD CHS 41.7 3.5``."""
        return f"STD CHS {self.diameter * 1000:.6g} {self.thickness * 1000:.6g}"

    def to_dict(self) -> dict:
        return {"kind": "tube", "diameter": self.diameter, "thickness": self.thickness}


@dataclass(frozen=True)
class Rectangle(Section):
    """Solid rectangular lath lying flat on the surface: ``width`` in the surface, ``depth`` along its normal, m."""

    width: float
    depth: float
    kind = "rectangle"

    def __post_init__(self) -> None:
        _positive("lath width", self.width, "m")
        _positive("lath depth", self.depth, "m")

    @property
    def A(self) -> float:  # type: ignore[override]
        return self.width * self.depth

    @property
    def I_n(self) -> float:  # type: ignore[override]
        return self.width * self.depth**3 / 12

    @property
    def I_g(self) -> float:  # type: ignore[override]
        return self.depth * self.width**3 / 12

    @property
    def J(self) -> float:  # type: ignore[override]
        """Saint-Venant torsion constant (Roark's series approximation), m⁴."""
        a, b = max(self.width, self.depth), min(self.width, self.depth)
        return a * b**3 * (1 / 3 - 0.21 * (b / a) * (1 - b**4 / (12 * a**4)))

    @property
    def v_n(self) -> float:  # type: ignore[override]
        return self.depth / 2

    @property
    def v_g(self) -> float:  # type: ignore[override]
        return self.width / 2

    def bending_stress(self, kn, kg, material):
        """Biaxial bending of a rectangle: the corner fibre sees E (|kn| v_n + |kg| v_g)."""
        import numpy as np

        return material.E * (np.abs(kn) * self.v_n + np.abs(kg) * self.v_g)

    def gsa_description(self) -> str:
        """GSA catalogue string, mm: ``STD R 50 20`` (depth then width)."""
        return f"STD R {self.depth * 1000:.6g} {self.width * 1000:.6g}"

    def to_dict(self) -> dict:
        return {"kind": "rectangle", "width": self.width, "depth": self.depth}


def section_from_dict(data: dict) -> Section:
    """Inverse of ``Section.to_dict``."""
    data = dict(data)
    kind = data.pop("kind", None)
    if kind == "tube":
        return Tube(**data)
    if kind == "rectangle":
        return Rectangle(**data)
    raise InputError(f"section kind {kind!r} must be 'tube' or 'rectangle'")
