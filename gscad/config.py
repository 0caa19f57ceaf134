"""The design file: one TOML file (or the same dataclasses in Python) that drives the whole chain.

Every section and key is checked: an unknown key, a wrong type or a value out of range raises
``InputError`` naming the key and what it accepts. A config is data only; it never executes code.
Units are SI (m, Pa, kg) except where a key's name or comment says otherwise (angles in degrees,
snow and wind characteristic values as Eurocodes print them).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, ClassVar, Optional, Union, get_args, get_origin, get_type_hints

from gscad.errors import InputError
from gscad.materials import Material, Tube

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "CutSpec", "BracingPattern", "tube_text", "SurfaceConfig", "DomainConfig", "MeshConfig", "GuidesConfig",
    "SearchConfig", "SectionConfig", "MaterialConfig", "FabricationConfig", "SnowConfig", "WindConfig", "LoadsConfig",
    "AnalysisConfig", "OutputConfig", "DesignConfig", "load_config", "scheduler_address", "imperfection_spec",
]


# ------------------------------------------------------------------------------------ typed values
@dataclass(frozen=True)
class CutSpec:
    """How the domain is cut (``domain.cut``), parsed once from its design-file text.

    ``"face"``: the CAD face's own boundary (its trim: outer loop = supports, holes = free edges);
    ``"z=H"``: the horizontal plane at height H m, keeping what is above; ``"plane:px,py,pz,nx,ny,nz"``:
    any plane, keeping the side its normal points to.

    Attributes:
        kind: "face" or "plane".
        point, normal: (3,) floats of the plane, m and unit-free (None for "face").
    """

    kind: str
    point: Optional[tuple] = None
    normal: Optional[tuple] = None

    @classmethod
    def parse(cls, text: Any, where: str = "domain.cut") -> "CutSpec":
        if isinstance(text, CutSpec):
            return text
        hint = (f"{where} = {text!r} must read z=HEIGHT (e.g. 'z=0'), plane:px,py,pz,nx,ny,nz or face "
                "(the CAD face's own boundary)")
        if not isinstance(text, str):
            raise InputError(hint)
        t = text.strip().replace(" ", "").lower()
        try:
            if t == "face":
                return cls("face")
            if t.startswith("z="):
                return cls.plane_z(float(t[2:]))
            if t.startswith("plane:"):
                vals = [float(x) for x in t[6:].split(",")]
                if len(vals) == 6 and all(math.isfinite(v) for v in vals) and any(vals[3:]):
                    return cls("plane", tuple(vals[:3]), tuple(vals[3:]))
        except ValueError:
            pass
        raise InputError(hint)

    @classmethod
    def plane_z(cls, height: float) -> "CutSpec":
        if not math.isfinite(height):
            raise InputError(f"domain.cut height {height!r} m must be finite")
        return cls("plane", (0.0, 0.0, float(height)), (0.0, 0.0, 1.0))

    @property
    def is_horizontal(self) -> bool:
        return self.kind == "plane" and tuple(self.normal) == (0.0, 0.0, 1.0) and self.point[:2] == (0.0, 0.0)

    def cutting(self, boundary: Any = None, source: str = "the surface"):
        """The cutting object of gscad.surfaces.cut: a Plane, or ``boundary`` (the face's trim) for
        "face" (InputError when the surface has none)."""
        if self.kind == "face":
            if boundary is None:
                raise InputError(f"domain.cut = 'face', but {source} has no trimmed face boundary: give "
                                 "domain.cut = 'z=HEIGHT' (or --cut z=HEIGHT), the plane the gridshell stands on")
            return boundary
        from gscad.surfaces.cutting import Plane

        if self.is_horizontal:
            return Plane(z=self.point[2])
        return Plane(point=self.point, normal=self.normal)

    def __str__(self) -> str:
        if self.kind == "face":
            return "face"
        if self.is_horizontal:
            return f"z={self.point[2]:g}"
        return "plane:" + ",".join(f"{v:g}" for v in (*self.point, *self.normal))


class BracingPattern(str, enum.Enum):
    """``fabrication.bracing``: the diagonal members of the cells (see gscad.fabrication.PATTERNS);
    compares equal to its design-file name."""

    NONE = "none"
    A = "a"
    B = "b"
    BOTH = "both"
    QUAD_A = "quad-a"
    QUAD_B = "quad-b"
    QUAD_X = "quad-x"
    QUAD_ALTERNATE = "quad-alternate"
    QUAD_CHECKER = "quad-checker"

    @classmethod
    def parse(cls, text: Any, where: str = "fabrication.bracing") -> "BracingPattern":
        if isinstance(text, cls):
            return text
        try:
            return cls(text.strip().lower() if isinstance(text, str) else text)
        except ValueError:
            raise InputError(f"{where} = {text!r} must be one of {', '.join(p.value for p in cls)}") from None

    @property
    def pattern(self) -> Optional[str]:
        """The pattern name gscad.fabrication.fabricate takes (None for "none")."""
        return None if self is BracingPattern.NONE else self.value

    def __str__(self) -> str:
        return self.value


def _tube(text: Any, where: str) -> Tube:
    if isinstance(text, Tube):
        return text
    if not isinstance(text, str):
        raise InputError(f"{where} must be a string DIAMETERxWALL in mm, e.g. '41.7x3.5', got {text!r}")
    try:
        return Tube.parse(text)
    except (InputError, ValueError, TypeError) as exc:
        raise InputError(f"{where} = {text!r} must read DIAMETERxWALL in mm, e.g. '41.7x3.5' ({exc})") from None


def _optional_tube(text: Any, where: str) -> Optional[Tube]:
    return None if text is None or (isinstance(text, str) and not text.strip()) else _tube(text, where)


def tube_text(tube: Optional[Tube]) -> str:
    """A Tube as the design file writes it, "41.7x3.5" (mm); "" for None."""
    if tube is None:
        return ""
    return f"{round(tube.diameter * 1e3, 9):g}x{round(tube.thickness * 1e3, 9):g}"


class _Section:
    """A table of the design file. Its typed keys (``_parse``: key -> parser(value, 'table.key')) are
    parsed when set, by the constructor or later in Python: ``cfg.section.tube = "41.7x5"`` stores a Tube."""

    _table: ClassVar[str] = ""
    _parse: ClassVar[dict] = {}

    def __setattr__(self, name: str, value: Any) -> None:
        parser = self._parse.get(name)
        if parser is not None:
            value = parser(value, f"{self._table}.{name}")
        object.__setattr__(self, name, value)


@dataclass
class SurfaceConfig(_Section):
    source: str = "demo"  #: "demo" or a path to .step/.stp/.iges/.igs/.brep/.3dm (relative to the file)
    face: Union[int, str, None] = None  #: which face when the file holds several (index or name)
    #: length unit of the file ("mm", "m", ... or metres per unit; default: the unit the file declares)
    units: Union[str, float, None] = None
    fair: bool = False  #: smooth curvature concentrations before meshing (Eq. 2)


@dataclass
class DomainConfig(_Section):
    _table: ClassVar[str] = "domain"
    _parse: ClassVar[dict] = {"cut": lambda v, w: None if v is None else CutSpec.parse(v, w)}

    #: m the target surface is extended by on every side to make the domain; (0, 10000] m, and at most 10 x
    #: the surface's size (gscad.surfaces.extend)
    extend: float = 2.0
    #: the cutting outline: "face" (the CAD face's own boundary), "z=H" (horizontal plane, keeps what is
    #: above) or "plane:px,py,pz,nx,ny,nz"; unset: "face" for a file, "z=0" for the demo (DesignConfig.cutting)
    cut: Optional[CutSpec] = None


@dataclass
class MeshConfig(_Section):
    pitch: float = 1.0  #: m between connectors along every bar; [0.001, 100] m
    shear_limit_deg: float = 70.0  #: largest shear angle (change of the 90° bar angle) before the net locks, degrees


@dataclass
class GuidesConfig(_Section):
    mode: str = "search"  #: "search" (find them) or "given" (use the values below)
    kind: str = "geodesic"  #: "geodesic", "planar", "vertical" (planes through the z axis) or "iso"
    origin: list = field(default_factory=lambda: [0.5, 0.5])  #: crossing point O, domain (u, v) normalised to [0, 1]
    angle_deg: float = 0.0  #: direction of the first guide from the u direction, degrees; [-360, 360]
    crossing_deg: float = 90.0  #: angle between the two guides at O, degrees


@dataclass
class SearchConfig(_Section):
    trials: int = 200  #: [1, 1000000]
    #: processes evaluating the trials; [1, 1024], capped at the machine's CPUs (with a warning) unless the
    #: environment variable GSCAD_FORCE_WORKERS=1 is set (gscad.compass.search)
    workers: int = 2
    seed: int = 0
    coverage: float = 0.999  #: fraction of the target's area the net must cover
    objective: str = "max_utilisation"  #: "max_utilisation", "total_length", "bar_count", "connector_count"
    structural: int = 0  #: re-rank the N best feasible trials by the structural checks (0 = keep the search's best)
    #: Dask scheduler that runs the trials, "tcp://host:8786" (needs pip install 'gscad[dask]'); "" = this
    #: machine, with ``workers`` processes. The table is the same either way.
    scheduler: str = ""


@dataclass
class SectionConfig(_Section):
    _table: ClassVar[str] = "section"
    _parse: ClassVar[dict] = {"tube": _tube, "bracing": _optional_tube}

    tube: Tube = field(default_factory=lambda: Tube.parse("41.7x3.5"))  #: "DxT", mm, outer diameter x wall
    bracing: Optional[Tube] = None  #: "DxT", mm, tube of the bracing layer ("" = the same as ``tube``)


_MATERIALS = ("gfrp", "timber", "custom")


@dataclass
class MaterialConfig(_Section):
    """``name`` "gfrp" or "timber" (the values below are then those of Material.gfrp() / .timber()), or
    "custom" with the values below. ``material`` is the Material they make (built when a key is set)."""

    name: str = "gfrp"  #: "gfrp", "timber", or "custom" with the values below
    E: float = 25e9  #: Pa, Young's modulus; [1e5, 2e12] (gscad.materials.LIMITS)
    G: float = 3.5e9  #: Pa, shear modulus; [1e5, 2e12]
    density: float = 1850.0  #: kg/m³; [1e-3, 3e4]
    strength: float = 400e6  #: Pa, characteristic strength; [1e4, 1e11]
    gamma_long: float = 3.0  #: partial factor, permanent stresses; [1, 10]
    gamma_short: float = 2.0  #: partial factor, short-term stresses; [1, 10]
    material: Material = field(init=False, repr=False, compare=False, metadata={"internal": True})

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        if name != "material" and "gamma_short" in self.__dict__:
            object.__setattr__(self, "material", self._make())

    def _make(self) -> Material:
        if self.name not in _MATERIALS:
            raise InputError(f"material.name = {self.name!r} must be one of {', '.join(_MATERIALS)}")
        if self.name == "gfrp":
            return Material.gfrp()
        if self.name == "timber":
            return Material.timber()
        for key in ("E", "G", "density", "strength", "gamma_long", "gamma_short"):
            _in_range(f"material.{key}", getattr(self, key))
        try:
            return Material("custom", E=self.E, G=self.G, density=self.density, strength=self.strength,
                            gamma_long=self.gamma_long, gamma_short=self.gamma_short)
        except InputError as exc:
            raise InputError(f"[material] (custom): {exc}") from None


@dataclass
class FabricationConfig(_Section):
    _table: ClassVar[str] = "fabrication"
    _parse: ClassVar[dict] = {"bracing": BracingPattern.parse}

    stock: float = 12.0  #: m, longest tube that can be bought/shipped; [0.1, 100] m
    layer_offset: float = 0.068  #: m between the axes of the two tube layers; [0, 2] m
    #: a, b, both, quad-a, quad-b, quad-x, quad-alternate, quad-checker or none
    bracing: BracingPattern = BracingPattern.QUAD_ALTERNATE
    #: with a bracing pattern, also brace the cut cells along the support outline (members from the last grid
    #: nodes to the anchors); they are built (cutting list, drawings) and the structural model has them
    outline_bracing: bool = True
    clearance: float = 0.25  #: m, least distance from a sleeve to a connector; [0, 10] m
    ends: str = "normal"  #: layer tube ends at supports: "normal" (moved along the normal) or "cutting" (to the cut)


@dataclass
class SnowConfig(_Section):
    sk: float = 0.45  #: kN/m², characteristic ground snow load; [0, 50] kN/m²
    exposure: float = 1.0  #: Ce, exposure coefficient (EN 1991-1-3 Table 5.1: 0.8 .. 1.2); [0.5, 2]
    thermal: float = 1.0  #: Ct, thermal coefficient (EN 1991-1-3 5.2(8): 1.0, less for heated glass); [0.1, 1]


@dataclass
class WindConfig(_Section):
    vb: float = 26.0  #: m/s, basic wind velocity; [1, 100] m/s
    terrain: str = "III"  #: terrain category 0, I, II, III or IV
    #: [A, B, C] cpe,10 of the vault/dome zones read from EN 1991-1-4 Fig. 7.11/7.12 (or the national annex);
    #: [] = gscad's indicative defaults (not the published curves; the report says so)
    cpe: list = field(default_factory=list)


@dataclass
class LoadsConfig(_Section):
    cladding: float = 1.0  #: kg/m² of membrane or cladding carried by the grid; [0, 1000] kg/m²
    connector_mass: float = 1.16  #: kg per connector (scaffold swivel coupler); [0, 100] kg
    snow: Union[SnowConfig, None] = field(default_factory=SnowConfig)
    wind: Union[WindConfig, None] = field(default_factory=WindConfig)


@dataclass
class AnalysisConfig(_Section):
    run: bool = True  #: erect the grid and check it under load
    #: span / this (span: the largest plan distance between two supports); [1, 10000]
    deflection_limit: float = 200.0
    buckling_min: float = 3.0  #: smallest acceptable critical load factor; [1, 100]
    #: span / this: largest distance of an erected node from the design surface; [1, 100000]
    deviation_limit: float = 100.0
    buckling: bool = True  #: compute the linear buckling factor of every ULS combination
    #: amplitude of the buckling-mode imperfection of the limit-point search (gscad.analysis.imperfection):
    #: "span/N" (N > 0), a length in m, or 0 (no limit point searched)
    imperfection: Union[str, float] = "span/300"
    snap: float = 0.2  #: cut end stubs shorter than this fraction of the pitch are dropped (anchor at the last crossing)
    supports: str = "pinned"  #: anchors "pinned" or "clamped"
    subdivide: int = 1  #: finite elements per grid segment; [1, 100]
    prune: bool = True  #: drop the dangling parts (bar ends beyond their last crossing, corner knees, parts not held)
    #: move the anchors (within 0.3 m, erection stress held) so that the erected grid fits the design surface
    #: (gscad.analysis.match_shape: anchors.csv, match.png; minutes on a large net)
    match_shape: bool = False
    #: m: with match_shape, also change the length of each bar end beyond its last crossing by up to this
    #: (the bar cut longer or shorter; analysis/bar_lengths.csv); 0: the bar lengths stay; [0, 2]
    match_length: float = 0.0
    #: factors of the governing buckling combination solved geometrically nonlinearly (report only; [] = none);
    #: each in (0, 100]
    nonlinear_factors: list = field(default_factory=lambda: [1.0, 1.5])


@dataclass
class OutputConfig(_Section):
    dir: str = "gscad-out"


@dataclass
class DesignConfig:
    """The whole design. ``DesignConfig.from_toml(path)`` or build it in Python.

    The typed keys are parsed once, when set: ``section.tube`` and ``section.bracing`` are Tubes (None:
    the bars' tube), ``material.material`` the Material, ``domain.cut`` a CutSpec (None: by the source,
    see :attr:`cutting`), ``fabrication.bracing`` a BracingPattern. ``to_dict()`` writes them back as
    the design file spells them.
    """

    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    domain: DomainConfig = field(default_factory=DomainConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)
    guides: GuidesConfig = field(default_factory=GuidesConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    section: SectionConfig = field(default_factory=SectionConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    fabrication: FabricationConfig = field(default_factory=FabricationConfig)
    loads: LoadsConfig = field(default_factory=LoadsConfig)
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    base_dir: Path = field(default=Path("."), metadata={"internal": True})

    def __post_init__(self) -> None:
        _check_values(self)

    def check(self) -> "DesignConfig":
        """Check every value again (after changes made in Python); returns self."""
        _check_values(self)
        return self

    @property
    def cutting(self) -> CutSpec:
        """``domain.cut``, or when unset the source's default: "face" for a file, "z=0" for the demo."""
        if self.domain.cut is not None:
            return self.domain.cut
        return CutSpec.plane_z(0.0) if self.surface.source == "demo" else CutSpec("face")

    @property
    def tube(self) -> Tube:
        """The bars' tube (``section.tube``)."""
        return self.section.tube

    @property
    def brace_tube(self) -> Optional[Tube]:
        """The bracing's tube (``section.bracing``; None: the bars')."""
        return self.section.bracing

    @classmethod
    def from_dict(cls, data: dict, base_dir: str | Path = ".") -> "DesignConfig":
        cfg = _build(cls, data, "")
        cfg.base_dir = Path(base_dir)
        return cfg

    @classmethod
    def from_toml(cls, path: str | Path) -> "DesignConfig":
        path = Path(path)
        if not path.is_file():
            raise InputError(f"design file {path} does not exist")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"design file {path} is not valid TOML: {exc}") from exc
        return cls.from_dict(data, base_dir=path.parent)

    def to_dict(self) -> dict:
        """The design file's tables and keys, as it spells them (unset keys left out)."""
        return _plain(self)

    def resolve(self, relative: str) -> Path:
        """A path of the design file, relative to the file's folder."""
        p = Path(relative)
        return p if p.is_absolute() else self.base_dir / p


def load_config(path: str | Path) -> DesignConfig:
    return DesignConfig.from_toml(path)


def _plain(obj: Any) -> Any:
    """A config dataclass as design-file data: tables as dicts, typed values as their text."""
    if isinstance(obj, Tube):
        return tube_text(obj)
    if isinstance(obj, (CutSpec, BracingPattern)):
        return str(obj)
    if dataclasses.is_dataclass(obj):
        out = {}
        for f in dataclasses.fields(obj):
            if f.metadata.get("internal"):
                continue
            value = getattr(obj, f.name)
            if value is None and f.name in ("cut", "units", "face"):
                continue  # unset: TOML has no null
            if value is None and f.name == "bracing":
                value = ""
            out[f.name] = _plain(value)
        return out
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    return obj


# ------------------------------------------------------------------------------------ checking
def _describe(tp: Any) -> str:
    args = [a for a in get_args(tp) if a is not type(None)]
    if get_origin(tp) is Union:
        return " or ".join(_describe(a) for a in args)
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, where: str) -> Any:
    if tp in (Tube, CutSpec, BracingPattern):  # parsed by their table (_Section._parse)
        return value
    origin = get_origin(tp)
    if origin is Union:
        if value is None and type(None) in get_args(tp):
            return None
        for option in get_args(tp):
            if option is type(None):
                continue
            try:
                return _coerce(value, option, where)
            except InputError:
                continue
        raise InputError(f"{where} must be {_describe(tp)}, got {value!r}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise InputError(f"[{where}] must be a table of keys, got {value!r}")
        return _build(tp, value, where)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where} must be a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where} must be a whole number, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"{where} must be a string, got {value!r}")
        return value
    if tp is list or origin is list:
        if not isinstance(value, list):
            raise InputError(f"{where} must be a list, got {value!r}")
        return value
    return value


def _build(cls: type, data: dict, prefix: str) -> Any:
    hints = get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if not f.metadata.get("internal")]
    unknown = sorted(set(data) - set(names))
    if unknown:
        where = f"[{prefix}]" if prefix else "the design file"
        raise InputError(f"unknown key {unknown[0]!r} in {where}; allowed: {', '.join(names)}")
    kwargs = {k: _coerce(v, hints[k], f"{prefix}.{k}" if prefix else k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except InputError:
        raise
    except TypeError as exc:  # pragma: no cover - guarded by the key check above
        raise InputError(str(exc)) from exc


def _positive(where: str, value: float) -> None:
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{where} = {value:g} must be > 0")


#: Plausibility ranges of the physical keys: key -> (low, high, low excluded, unit, what the value means).
#: A value outside (or NaN/inf) is refused with the key, the range and the meaning: such a value is a typo
#: or a unit slip, and would otherwise run (or print 300-digit numbers) without making sense.
RANGES: dict[str, tuple[float, float, bool, str, str]] = {
    "domain.extend": (0.0, 1e4, True, "m", "the band added around the surface to make the domain, e.g. 2.0"),
    "mesh.pitch": (1e-3, 100.0, False, "m", "the distance between connectors along a bar, e.g. 1.0; pitch must be > 0"),
    "guides.angle_deg": (-360.0, 360.0, False, "degrees", "the direction of guide 0 from the u direction"),
    "search.trials": (1, 1_000_000, False, "", "the number of guide pairs tried"),
    "search.workers": (1, 1024, False, "", "the processes evaluating the trials (capped at the CPUs)"),
    "material.E": (1e5, 2e12, False, "Pa", "Young's modulus in Pa: GFRP 2.5e10, steel 2.1e11"),
    "material.G": (1e5, 2e12, False, "Pa", "the shear modulus in Pa: GFRP 3.5e9"),
    "material.density": (1e-3, 3e4, False, "kg/m³", "GFRP 1850, steel 7850"),
    "material.strength": (1e4, 1e11, False, "Pa", "the characteristic strength in Pa: GFRP 4e8"),
    "material.gamma_long": (1.0, 10.0, False, "", "a partial (safety) factor >= 1, e.g. 3.0"),
    "material.gamma_short": (1.0, 10.0, False, "", "a partial (safety) factor >= 1, e.g. 2.0"),
    "fabrication.stock": (0.1, 100.0, False, "m", "the longest tube that can be bought or shipped, e.g. 12"),
    "fabrication.layer_offset": (0.0, 2.0, False, "m", "the distance between the axes of the two layers, e.g. 0.068"),
    "fabrication.clearance": (0.0, 10.0, False, "m", "the least distance from a sleeve to a connector, e.g. 0.25"),
    "loads.cladding": (0.0, 1000.0, False, "kg/m²", "the mass of membrane or cladding per m², e.g. 1.0"),
    "loads.connector_mass": (0.0, 100.0, False, "kg", "the mass of one connector, e.g. 1.16"),
    "loads.snow.sk": (0.0, 50.0, False, "kN/m²", "the characteristic ground snow load in kN/m², e.g. 0.45"),
    "loads.snow.exposure": (0.5, 2.0, False, "", "the exposure coefficient Ce (EN 1991-1-3: 0.8 .. 1.2)"),
    "loads.snow.thermal": (0.1, 1.0, False, "", "the thermal coefficient Ct (EN 1991-1-3: 1.0, less for heated glass)"),
    "loads.wind.vb": (1.0, 100.0, False, "m/s", "the basic wind velocity in m/s, e.g. 26"),
    "analysis.deflection_limit": (1.0, 1e4, False, "", "the deflection limit is span / this, e.g. 200"),
    "analysis.buckling_min": (1.0, 100.0, False, "", "the smallest acceptable critical load factor, e.g. 3"),
    "analysis.deviation_limit": (1.0, 1e5, False, "", "the largest deviation is span / this, e.g. 100"),
    "analysis.subdivide": (1, 100, False, "", "finite elements per grid segment"),
    "analysis.match_length": (0.0, 2.0, False, "m", "the largest change of a bar end's length beyond its last "
                              "crossing that match_shape may make, e.g. 0.1 (0: lengths stay)"),
}


def _in_range(where: str, value: Any) -> None:
    lo, hi, lo_open, unit, meaning = RANGES[where]
    u = f" {unit}" if unit else ""
    low = f"> {lo:g}" if lo_open else f">= {lo:g}"
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise InputError(f"{where} = {value!r}{u} must be a finite number in the range {low} and <= {hi:g}{u} "
                         f"({meaning})")
    if (value <= lo if lo_open else value < lo) or value > hi:
        raise InputError(f"{where} = {value:.6g}{u} is outside the plausible range {low} and <= {hi:g}{u} "
                         f"({meaning}): check the value and its unit")


def _range_value(cfg: "DesignConfig", where: str) -> Any:
    obj: Any = cfg
    for part in where.split("."):
        obj = getattr(obj, part)
        if obj is None:
            return None
    return obj


def _one_of(where: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise InputError(f"{where} = {value!r} must be one of {', '.join(allowed)}")


_SCHEDULER = re.compile(r"^(?:(?:tcp|tls|ucx|ws|wss|inproc)://\S+|[A-Za-z0-9_.\-]+:\d+)$")


def scheduler_address(value: Any, where: str = "search.scheduler") -> str:
    """A Dask scheduler address, "tcp://host:8786" (also tls://, ucx://, ws://, wss://, inproc://, or
    host:port), stripped; InputError naming ``where`` for anything else."""
    text = value.strip() if isinstance(value, str) else None
    if not text or not _SCHEDULER.match(text):
        raise InputError(f"{where} = {value!r} must be a Dask scheduler address such as 'tcp://host:8786' "
                         "(the address 'dask scheduler' prints), or unset to run the search on this machine")
    return text


def imperfection_spec(value: Any, where: str = "analysis.imperfection") -> tuple[str, float]:
    """``[analysis] imperfection`` read: ("span", N) for "span/N" (N > 0), ("m", length) for a length in m
    (>= 0; 0: none). InputError that says what to write for anything else."""
    hint = (f"{where} = {value!r} must be \"span/N\" with N > 0 (e.g. \"span/300\": the amplitude of the "
            "buckling-mode imperfection over the supports' span), a length in m (e.g. 0.05) or 0 (none)")
    if isinstance(value, str):
        found = re.fullmatch(r"\s*span\s*/\s*(\S+)\s*", value)
        try:
            n = float(found.group(1)) if found else math.nan
        except ValueError:
            n = math.nan
        if math.isfinite(n) and n > 0:
            return "span", n
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0:
        return "m", float(value)
    raise InputError(hint)


def _check_values(cfg: DesignConfig) -> None:
    if cfg.mesh.pitch <= 0:
        raise InputError(f"mesh.pitch = {cfg.mesh.pitch:g} must be > 0 (pitch: the distance in m between "
                         "connectors along a bar, e.g. 1.0; plausible range 0.001 .. 100 m)")
    for where in RANGES:
        value = _range_value(cfg, where)
        if value is not None:
            _in_range(where, value)
    if not 0 < cfg.mesh.shear_limit_deg < 90:
        raise InputError(f"mesh.shear_limit_deg = {cfg.mesh.shear_limit_deg:g} must be between 0 and 90")
    _one_of("guides.mode", cfg.guides.mode, ("search", "given"))
    _one_of("guides.kind", cfg.guides.kind, ("geodesic", "planar", "vertical", "iso"))
    if len(cfg.guides.origin) != 2 or not all(isinstance(x, (int, float)) and 0 <= x <= 1
                                              for x in cfg.guides.origin):
        raise InputError(f"guides.origin = {cfg.guides.origin!r} must be two numbers in [0, 1] "
                         "(normalised u, v of the crossing)")
    if not 0 < cfg.guides.crossing_deg < 180:
        raise InputError(f"guides.crossing_deg = {cfg.guides.crossing_deg:g} must be between 0 and 180")
    if cfg.search.trials < 1 or cfg.search.workers < 1:
        raise InputError("search.trials and search.workers must be >= 1")
    if cfg.search.structural < 0:
        raise InputError(f"search.structural = {cfg.search.structural} must be >= 0 (0 = no structural re-ranking)")
    if cfg.search.scheduler != "":
        scheduler_address(cfg.search.scheduler)
    if not 0 < cfg.search.coverage <= 1:
        raise InputError(f"search.coverage = {cfg.search.coverage:g} must be in (0, 1]")
    _one_of("search.objective", cfg.search.objective,
            ("max_utilisation", "total_length", "bar_count", "connector_count"))
    _one_of("material.name", cfg.material.name, _MATERIALS)
    _positive("fabrication.stock", cfg.fabrication.stock)
    if not (math.isfinite(cfg.fabrication.clearance) and cfg.fabrication.clearance >= 0):
        raise InputError(f"fabrication.clearance = {cfg.fabrication.clearance:g} m must be >= 0")
    _one_of("fabrication.ends", cfg.fabrication.ends, ("normal", "cutting"))
    _one_of("analysis.supports", cfg.analysis.supports, ("pinned", "clamped"))
    if cfg.analysis.subdivide < 1:
        raise InputError(f"analysis.subdivide = {cfg.analysis.subdivide} must be >= 1 (elements per grid segment)")
    if cfg.fabrication.layer_offset < 0:
        raise InputError(f"fabrication.layer_offset = {cfg.fabrication.layer_offset:g} m must be >= 0")
    if cfg.loads.cladding < 0 or cfg.loads.connector_mass < 0:
        raise InputError("loads.cladding and loads.connector_mass must be >= 0")
    if cfg.loads.snow is not None:
        if cfg.loads.snow.sk < 0:
            raise InputError(f"loads.snow.sk = {cfg.loads.snow.sk:g} kN/m² must be >= 0")
    if cfg.loads.wind is not None:
        _positive("loads.wind.vb (m/s)", cfg.loads.wind.vb)
        _one_of("loads.wind.terrain", cfg.loads.wind.terrain, ("0", "I", "II", "III", "IV"))
        cpe = cfg.loads.wind.cpe
        if cpe and not (len(cpe) == 3 and all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                              and math.isfinite(c) and -3 <= c <= 3 for c in cpe)):
            raise InputError(f"loads.wind.cpe = {cpe!r} must be [] or three numbers [A, B, C] in [-3, 3] (the zones "
                             "of EN 1991-1-4 Fig. 7.11/7.12), e.g. [0.4, -1.0, -0.4]")
    _positive("analysis.deflection_limit", cfg.analysis.deflection_limit)
    _positive("analysis.buckling_min", cfg.analysis.buckling_min)
    _positive("analysis.deviation_limit", cfg.analysis.deviation_limit)
    if not all(isinstance(f, (int, float)) and not isinstance(f, bool) and math.isfinite(f) and 0 < f <= 100
               for f in cfg.analysis.nonlinear_factors):
        raise InputError(f"analysis.nonlinear_factors = {cfg.analysis.nonlinear_factors!r} must be a list of numbers in (0, 100] "
                         "(load factors of the governing buckling combination)")
    imperfection_spec(cfg.analysis.imperfection)
    if not 0 <= cfg.analysis.snap < 1:
        raise InputError(f"analysis.snap = {cfg.analysis.snap:g} must be in [0, 1) (a fraction of the pitch)")
