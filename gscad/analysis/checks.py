"""Checks of the erected gridshell under the load combinations: stress, deflection, buckling, stiffness.

From the erected (prestressed) state, with the bracing fitted stress-free in the erected geometry:

- linear frame analysis per combination (gscad.analysis.frame) of the load increment from the erected
  equilibrium (combination − the loads the erection already carries, e.g. the bars' self-weight);
  optionally the geometrically nonlinear response by relaxation from the erected state;
- stress: erection + load, from the section forces (N, V2, V3, T, M2, M3) of both added component by
  component at each element end (both in the element's section frame, gscad.analysis.section_frame), the
  section's stress (:func:`section_stress`: normal stress of the axial force and the bending about both
  axes, shear of both shear forces and the torsion, von Mises), against the short-term allowable; the
  erection stress alone against the long-term allowable (it is permanent);
- deflection of the SLS combinations against a limit (span/200 by default);
- linear buckling factor of the ULS combinations about the erection prestress, against a minimum;
- stiffness ratio braced / unbraced: max displacement of the unbraced grid over that of the braced
  one under the same load;
- deviation of the erected shape from the design (the design surface, or the model's reference
  geometry), max against a limit (span/100 by default), RMS reported;
- stability of the erected equilibrium: its tangent stiffness must be positive definite
  (ErectedShape.stable, gscad.analysis.stability).

Each check of the verdict is a :class:`CheckItem` (``Checks.items``) whose utilisation is <= 1 when it
passes: value / limit for a quantity bounded above (stresses, deflection, deviation), limit / value for
one bounded below (the buckling factor; the first natural frequency of the erected state against the
frequency of the positive-definiteness threshold).
"""

from __future__ import annotations

import math
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gscad.analysis import frame as fr
from gscad.analysis.loads import LoadSet
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import ErectedShape, relax
from gscad.analysis.section_frame import section_axes
from gscad.analysis.stability import frequency
from gscad.errors import InputError

if TYPE_CHECKING:
    from concurrent.futures import Executor
    from typing import Callable

    from gscad.surfaces import Surface

__all__ = ["CheckItem", "CombinationResult", "Checks", "check", "combined_stress", "section_stress",
           "design_deviation", "stiffness_ratio", "nonlinear_response", "support_span", "erected_n_axes"]


@dataclass
class CheckItem:
    """One check of the verdict: ``passed`` when ``utilisation`` <= 1.

    Attributes:
        name: "erection stress", "stress", "deflection", "buckling", "deviation" or "stability".
        value: the figure checked, in ``unit``.
        limit: its limit, in ``unit``.
        utilisation: value / limit (upper bounds) or limit / value (lower bounds; inf when value <= 0).
        passed: the verdict.
        unit: "Pa", "m", "Hz" or "" (a factor).
        detail: where / what governs (combination, node and its coordinates, ...).
    """

    name: str
    value: float
    limit: float
    utilisation: float
    passed: bool
    unit: str
    detail: str = ""

    @classmethod
    def upper(cls, name: str, value: float, limit: float, unit: str, detail: str = "") -> "CheckItem":
        """A value that must stay <= limit (> 0): utilisation value / limit."""
        u = value / limit
        return cls(name, float(value), float(limit), float(u), bool(u <= 1.0), unit, detail)

    @classmethod
    def lower(cls, name: str, value: float, limit: float, unit: str, detail: str = "") -> "CheckItem":
        """A value that must stay >= limit (> 0): utilisation limit / value (inf when value <= 0)."""
        u = limit / value if value > 0 else math.inf
        return cls(name, float(value), float(limit), float(u), bool(u <= 1.0), unit, detail)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["verdict"] = "PASS" if self.passed else "FAIL"
        return d


@dataclass
class CombinationResult:
    """Results of one combination. Stresses in Pa, displacements in m."""

    name: str
    limit_state: str
    max_displacement: float
    max_stress: float
    utilisation: float
    buckling_factor: float | None = None
    worst_element: int = -1
    nonlinear_displacement: float | None = None
    #: model node where the critical buckling mode is largest (-1 if not computed)
    buckling_node: int = -1
    #: (2, 6) the section forces (N, V2, V3, T, M2, M3), N and N·m, erection + load, at the start and end node
    #: of ``worst_element`` in its section frame (FrameResult.section_forces); None when the erection has none
    section_forces: list[list[float]] | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Checks:
    """All checks of a design; ``passed`` is True when every check holds."""

    erection_stress_max: float
    erection_allowable: float
    load_allowable: float
    deflection_limit: float
    min_buckling_factor: float
    combinations: list[CombinationResult]
    stiffness_ratio: float | None = None
    compliance_ratio: float | None = None
    messages: list[str] = field(default_factory=list)
    #: m — largest / RMS distance of the erected nodes to the design (None: not checked)
    deviation_max: float | None = None
    deviation_rms: float | None = None
    deviation_limit: float | None = None
    #: model node of the largest deviation, and what the deviation is measured against
    deviation_node: int = -1
    deviation_point: list[float] | None = None
    deviation_reference: str = ""
    #: stability of the erected equilibrium (ErectedShape.stable, .min_eigenvalue, .eigenvalue_tolerance, 1/s²)
    erection_stable: bool | None = None
    erection_min_eigenvalue: float | None = None
    erection_eigenvalue_tolerance: float | None = None

    @property
    def erection_ok(self) -> bool:
        return self.erection_stress_max <= self.erection_allowable

    @property
    def stress_ok(self) -> bool:
        return all(c.max_stress <= self.load_allowable for c in self.combinations if c.limit_state == "ULS")

    @property
    def deflection_ok(self) -> bool:
        return all(c.max_displacement <= self.deflection_limit for c in self.combinations if c.limit_state == "SLS")

    @property
    def buckling_ok(self) -> bool:
        return all(c.buckling_factor is None or c.buckling_factor >= self.min_buckling_factor
                   for c in self.combinations)

    @property
    def deviation_ok(self) -> bool:
        return self.deviation_max is None or self.deviation_max <= self.deviation_limit

    @property
    def stability_ok(self) -> bool:
        return self.erection_stable is not False

    @property
    def passed(self) -> bool:
        """Every item passes."""
        return all(item.passed for item in self.items)

    @property
    def worst(self) -> CheckItem:
        """The item with the largest utilisation (the margin of the design is 1 - its utilisation)."""
        return max(self.items, key=lambda i: i.utilisation)

    @property
    def items(self) -> list[CheckItem]:
        """The checks of the verdict, in this order: erection stress, stress (ULS), deflection (SLS),
        buckling (ULS, when computed), deviation (when checked), stability (when assessed)."""
        out = [CheckItem.upper("erection stress", self.erection_stress_max, self.erection_allowable, "Pa",
                               "erection alone (permanent) against the long-term allowable")]
        uls = [c for c in self.combinations if c.limit_state == "ULS"]
        sls = [c for c in self.combinations if c.limit_state == "SLS"]
        if uls:
            g = max(uls, key=lambda c: c.max_stress)
            out.append(CheckItem.upper("stress", g.max_stress, self.load_allowable, "Pa",
                                       f"{g.name}, element {g.worst_element}, erection + load "
                                       + ("section forces, von Mises" if g.section_forces is not None else
                                          "(moments added by size)") + ", short-term allowable"))
        if sls:
            g = max(sls, key=lambda c: c.max_displacement)
            out.append(CheckItem.upper("deflection", g.max_displacement, self.deflection_limit, "m", g.name))
        bf = [c for c in self.combinations if c.buckling_factor is not None]
        if bf:
            g = min(bf, key=lambda c: c.buckling_factor)
            out.append(CheckItem.lower("buckling", g.buckling_factor, self.min_buckling_factor, "",
                                       f"{g.name}, mode largest at node {g.buckling_node}"))
        if self.deviation_max is not None:
            where = ("" if self.deviation_point is None
                     else " (" + ", ".join(f"{c:.3f}" for c in self.deviation_point) + ") m")
            out.append(CheckItem.upper("deviation", self.deviation_max, self.deviation_limit, "m",
                                       f"from the {self.deviation_reference}, RMS {self.deviation_rms:.4g} m, "
                                       f"largest at node {self.deviation_node}{where}"))
        if self.erection_stable is not None:
            lam, tol = self.erection_min_eigenvalue, self.erection_eigenvalue_tolerance
            item = CheckItem.lower("stability", frequency(lam), frequency(tol), "Hz",
                                   f"first natural frequency of the erected state (ω² = {lam:.4g} 1/s²); "
                                   + ("tangent stiffness positive definite" if self.erection_stable else
                                      "tangent stiffness NOT positive definite: the erected equilibrium is "
                                      + ("unstable" if lam < -tol else "neutral (a mechanism)")))
            item.passed = bool(self.erection_stable)
            out.append(item)
        return out

    @property
    def buckling_factor(self) -> float | None:
        f = [c.buckling_factor for c in self.combinations if c.buckling_factor is not None]
        return min(f) if f else None

    #: quantity -> (limit state it is checked in, True if the largest value governs)
    GOVERNING = {"utilisation": ("ULS", True), "max_stress": ("ULS", True), "buckling_factor": ("ULS", False),
                 "max_displacement": ("SLS", True), "nonlinear_displacement": ("SLS", True)}

    def governing(self, what: str = "utilisation", limit_state: str | None = None) -> CombinationResult:
        """The combination that governs a check, taken from the family that check belongs to.

        ``what``: "utilisation" / "max_stress" (largest among the ULS combinations), "buckling_factor"
        (smallest among the ULS ones), "max_displacement" / "nonlinear_displacement" (largest among the
        SLS ones). ``limit_state`` ("ULS" | "SLS") overrides the family. Combinations where the
        quantity was not computed (None) are skipped.
        """
        if what not in self.GOVERNING:
            raise InputError(f"what {what!r} must be one of {', '.join(self.GOVERNING)}")
        family, largest = self.GOVERNING[what]
        family = family if limit_state is None else limit_state
        if family not in ("ULS", "SLS"):
            raise InputError(f"limit_state {limit_state!r} must be 'ULS' or 'SLS'")
        pool = [c for c in self.combinations if c.limit_state == family and getattr(c, what) is not None]
        if not pool:
            raise InputError(f"no {family} combination with a {what} result: add {family} combinations"
                             + (" and run with buckling=True" if what == "buckling_factor" else ""))
        key = (lambda c: getattr(c, what)) if largest else (lambda c: -getattr(c, what))
        return max(pool, key=key)

    def to_dict(self) -> dict:
        """The fields, the verdicts and ``items``: each check's value, limit, utilisation and verdict."""
        d = {k: v for k, v in self.__dict__.items() if k != "combinations"}
        d["combinations"] = [c.to_dict() for c in self.combinations]
        d.update(type="Checks", passed=self.passed, erection_ok=self.erection_ok, stress_ok=self.stress_ok,
                 deflection_ok=self.deflection_ok, buckling_ok=self.buckling_ok, deviation_ok=self.deviation_ok,
                 stability_ok=self.stability_ok, items=[i.to_dict() for i in self.items])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Checks":
        keys = ("erection_stress_max", "erection_allowable", "load_allowable", "deflection_limit",
                "min_buckling_factor", "stiffness_ratio", "compliance_ratio", "messages")
        optional = ("deviation_max", "deviation_rms", "deviation_limit", "deviation_node", "deviation_point",
                    "deviation_reference", "erection_stable", "erection_min_eigenvalue",
                    "erection_eigenvalue_tolerance")
        return cls(combinations=[CombinationResult(**c) for c in d["combinations"]], **{k: d[k] for k in keys},
                   **{k: d[k] for k in optional if k in d})


def check(
    model: StructuralModel,
    erected: ErectedShape,
    loads: LoadSet,
    *,
    deflection_limit: float | None = None,
    min_buckling_factor: float = 3.0,
    buckling: bool = True,
    crossings: str = "pinned",
    braced: bool = True,
    ratio_combination: str | None = None,
    nonlinear: bool = False,
    design_surface: "Surface | None" = None,
    deviation_limit: float | None = None,
    span: float | None = None,
    progress: "Callable[[str], None] | None" = None,
    executor: "Executor | None" = None,
) -> Checks:
    """Run every combination of ``loads`` on the erected model and check it.

    Args:
        deflection_limit: largest SLS displacement, m (default span/200).
        min_buckling_factor: smallest acceptable linear buckling factor of a ULS combination.
        buckling: compute buckling factors (one eigen-solve per ULS combination).
        crossings: "pinned" or "rigid" connectors in the frame.
        braced: include the bracing members (False: check the grid as erected, before bracing).
        ratio_combination: combination used for the braced/unbraced stiffness ratio (default: the
            first SLS combination); None and no bracing in the model: no ratio.
        nonlinear: also solve each combination geometrically nonlinearly from the erected state
            (nonlinear_response) and report its largest displacement in ``nonlinear_displacement``.
        design_surface: the design surface (a gscad Surface, anything with a vectorised
            ``closest_point(xyz) -> (uv, points)``): the deviation is the distance of each erected node to
            it; None: to the model's reference geometry (the compass mesh, ``ErectedShape.deviation``).
        deviation_limit: largest deviation of an erected node from the design, m (default span/100).
        span: m, for the default limits (default :func:`support_span`, the largest plan distance
            between two supports).
        progress: called with a line per combination (e.g. "combination 3/25 ULS-snow: buckling").
        executor: a concurrent.futures Executor (a process pool) where the buckling solves of the last
            :data:`SHARED_BUCKLING` of the ULS combinations run while this process does the others (the
            model, the erected state and the load increments are sent; the same frame and solves there,
            so the same factors).

    The model must hold every part (see StructuralModel.free_parts): InputError otherwise. The stability
    item comes from ``erected.stable`` (absent when the erection did not assess it).
    """
    model.require_supports()
    if erected.nodes.shape != model.nodes.shape:
        raise InputError("the erected shape does not belong to this model (node count differs)")
    if not erected.converged:
        raise InputError(f"the erection did not converge ({erected.message}): relax further before checking")
    model.require_held(include_bracing=braced)
    if span is None and (deflection_limit is None or deviation_limit is None):
        span = support_span(model)
    limit = span / 200.0 if deflection_limit is None else float(deflection_limit)
    if not limit > 0:
        raise InputError(f"deflection_limit {limit:g} m must be > 0")
    dev_limit = span / 100.0 if deviation_limit is None else float(deviation_limit)
    if not dev_limit > 0:
        raise InputError(f"deviation_limit {dev_limit:g} m must be > 0")
    dev = design_deviation(model, erected, design_surface)
    used = np.zeros(model.n_nodes, dtype=bool)
    used[model.elements[erected.active].ravel()] = True
    worst_node = int(np.flatnonzero(used)[np.argmax(dev[used])])
    directors = erected_n_axes(model, erected)
    frame = fr.build_frame(model, erected.nodes, crossings=crossings, include_bracing=braced,
                           directors=directors)
    K = frame.stiffness()
    free = frame.free
    lu = fr._factor(K[free][:, free], "model", frame)
    results = []
    mat = model.material
    uls = [k for k, c in enumerate(loads.combinations) if c.limit_state == "ULS"] if buckling else []
    elsewhere = uls[len(uls) - int(SHARED_BUCKLING * len(uls)):] if executor is not None else []
    shared = None
    if elsewhere:
        increments = [loads.forces(loads.combinations[k]) - erected.external_loads for k in elsewhere]
        shared = executor.submit(_buckling_factors, model, erected.nodes, erected.axial_force, increments,
                                 crossings, braced, directors)
    for k, combo in enumerate(loads.combinations, 1):
        if progress is not None:
            here = buckling and combo.limit_state == "ULS" and k - 1 not in elsewhere
            progress(f"combination {k}/{len(loads.combinations)} {combo.name}" + (": buckling" if here else ""))
        # linear increment from the erected equilibrium, which already carries erected.external_loads
        increment = loads.forces(combo) - erected.external_loads
        f = fr._load_vector(frame, increment)
        u = np.zeros(frame.ndof)
        u[free] = lu.solve(f[free])
        if not np.all(np.isfinite(u)):
            raise InputError(fr.mechanism_message(frame, K[free][:, free], "model"))
        res = fr._result(frame, K, u, f)
        sigma = combined_stress(model, erected, res)
        worst = int(np.argmax(sigma))
        own = _erection_section_forces(erected)
        forces = None if own is None else (own[worst] + res.section_forces[worst]).tolist()
        bf = None
        bnode = -1
        if buckling and combo.limit_state == "ULS" and k - 1 not in elsewhere:
            # reference load = the increment about the erected, prestressed state (the erection forces
            # stay in K_G(N0), so the bars' own weight is not counted twice)
            bf, bnode = _critical(fr.buckling(frame, increment, prestress=erected.axial_force, k=1))
        nl = None
        if nonlinear:
            nr = nonlinear_response(model, erected, loads.forces(combo))
            nl = float(np.linalg.norm(nr.nodes - erected.nodes, axis=1).max()) if nr.converged else math.inf
        results.append(CombinationResult(combo.name, combo.limit_state, res.max_displacement, float(sigma[worst]),
                                         float(sigma[worst] / mat.allowable("short")), bf, worst, nl, bnode,
                                         forces))
    if shared is not None:
        try:
            factors = shared.result()
        except BrokenProcessPool:  # the other process died: the solves are done here
            factors = _buckling_factors(model, erected.nodes, erected.axial_force,
                                        [loads.forces(loads.combinations[k]) - erected.external_loads
                                         for k in elsewhere], crossings, braced, directors)
        for k, (bf, bnode) in zip(elsewhere, factors):
            results[k].buckling_factor, results[k].buckling_node = bf, bnode
    ratio = cratio = None
    if braced and "brace" in model.kinds:
        sls = [c for c in loads.combinations if c.limit_state == "SLS"]
        name = ratio_combination or (sls[0].name if sls else loads.combinations[0].name)
        inc = loads.forces(name) - erected.external_loads
        f = fr._load_vector(frame, inc)
        u = np.zeros(frame.ndof)
        u[free] = lu.solve(f[free])  # the braced frame of the checks, factored above
        ratio, cratio = _stiffness_ratios(model, erected, inc, fr._result(frame, K, u, f), crossings, directors)
    return Checks(erection_stress_max=erected.stress_max, erection_allowable=mat.allowable("long"),
                  load_allowable=mat.allowable("short"), deflection_limit=limit,
                  min_buckling_factor=float(min_buckling_factor), combinations=results, stiffness_ratio=ratio,
                  compliance_ratio=cratio, deviation_max=float(dev[used].max()),
                  deviation_rms=float(np.sqrt(np.mean(dev[used] ** 2))), deviation_limit=dev_limit,
                  deviation_node=worst_node, deviation_point=erected.nodes[worst_node].tolist(),
                  deviation_reference="compass mesh" if design_surface is None else "design surface",
                  erection_stable=erected.stable, erection_min_eigenvalue=erected.min_eigenvalue,
                  erection_eigenvalue_tolerance=erected.eigenvalue_tolerance)


#: share of the ULS combinations whose buckling solves check(executor=...) sends to the executor (its process
#: is still busy when the checks start in gscad.stages.choose_guides: a third balances the two there)
SHARED_BUCKLING = 1 / 3


def _critical(br: fr.BucklingResult) -> tuple[float, int]:
    """(critical factor, model node where its mode is largest; -1 without a mode) of a buckling result."""
    node = int(np.argmax(np.linalg.norm(br.modes[0], axis=1))) if len(br.modes) else -1
    return br.critical, node


def _buckling_factors(model: StructuralModel, nodes: np.ndarray, prestress: np.ndarray, increments: list,
                      crossings: str, braced: bool, directors: np.ndarray) -> list[tuple[float, int]]:
    """[(critical factor, node)] of each load increment (n, 3) about the erected state ``nodes`` prestressed
    by ``prestress``: the frame (section axes on ``directors``, (e, 3)) and solves of check (run by check's
    executor)."""
    frame = fr.build_frame(model, nodes, crossings=crossings, include_bracing=braced, directors=directors)
    return [_critical(fr.buckling(frame, inc, prestress=prestress, k=1)) for inc in increments]


def support_span(model: StructuralModel) -> float:
    """The largest plan (x, y) distance between two support targets, m (the model's plan extent when it
    has fewer than two supports)."""
    pts = model.support_targets[:, :2]
    if len(pts) < 2:
        return model.span()
    d = pts[:, None, :] - pts[None, :, :]
    return float(np.sqrt((d ** 2).sum(-1)).max())


def design_deviation(model: StructuralModel, erected: ErectedShape,
                     design_surface: "Surface | None" = None) -> np.ndarray:
    """(n,) float, m — distance of each erected node to the design surface (its closest point, within the
    surface's bounds), or to the model's reference geometry when ``design_surface`` is None."""
    x = erected.nodes
    if design_surface is None:
        return np.linalg.norm(x - model.reference, axis=1)
    if not callable(getattr(design_surface, "closest_point", None)):
        raise InputError(f"design_surface must be a gscad Surface (with closest_point), not "
                         f"{type(design_surface).__name__}")
    _, pts = design_surface.closest_point(x)
    return np.linalg.norm(x - np.asarray(pts, dtype=float).reshape(x.shape), axis=1)


def erected_n_axes(model: StructuralModel, erected: ErectedShape) -> np.ndarray:
    """(e, 3) the section's n axis of every element in the erected state (section_frame.section_axes): the
    material directors of a run with torsion, else the net's normal; the section frame the erection's section
    forces are resolved in (computed once for the frames of a check)."""
    return section_axes(model, erected.nodes, erected.directors if erected.torsion else None)[:, 2]


def section_stress(model: StructuralModel, forces: np.ndarray) -> np.ndarray:
    """(e, 2) stress, Pa, of the section forces ``forces`` (e, 2, 6) = (N, V2, V3, T, M2, M3) (N, N·m; at
    both ends of every model element, in its section frame: FrameResult.section_forces) in the element's
    section: the von Mises equivalent sqrt(σ² + 3 τ²) of

    - σ = |N| / A + the bending stress: tube sqrt(M2² + M3²) r / I (it bends about the resultant axis);
      rectangle (and any other section) the corner |M2| / W2 + |M3| / W3, W2 = I_n / v_n (width depth² / 6,
      M2 bends in the plane of the element and the n axis), W3 = I_g / v_g (depth width² / 6);
    - τ = |T| / W_t (``_twist.torsion_modulus``) + the shear: tube 2 sqrt(V2² + V3²) / A, rectangle
      1.5 (|V2| + |V3|) / A (the largest shear stress of each direction, at the neutral axes).

    Conservative, as the erection's stress: the largest shear stresses (mid side) are added to the largest
    normal stress (outer fibre, corner), where they do not occur together.
    """
    from gscad.analysis._twist import torsion_modulus

    forces = np.asarray(forces, dtype=float)
    if forces.shape != (model.n_elements, 2, 6):
        raise InputError(f"forces must be (N, V2, V3, T, M2, M3) at both ends of every model element, a "
                         f"({model.n_elements}, 2, 6) array, not {forces.shape}")
    secs = [model.member_section(k) for k in range(len(model.members))]
    em = model.element_member
    A = np.array([s.A for s in secs])[em, None]
    W2 = np.array([s.I_n / s.v_n for s in secs])[em, None]
    W3 = np.array([s.I_g / s.v_g for s in secs])[em, None]
    Wt = np.array([torsion_modulus(s) for s in secs])[em, None]
    tube = np.array([s.kind == "tube" for s in secs])[em, None]
    N, V2, V3, T, M2, M3 = np.moveaxis(np.abs(forces), -1, 0)
    sigma = N / A + np.where(tube, np.hypot(M2, M3) / W2, M2 / W2 + M3 / W3)
    tau = T / Wt + np.where(tube, 2.0 * np.hypot(V2, V3), 1.5 * (V2 + V3)) / A
    return np.sqrt(sigma ** 2 + 3.0 * tau ** 2)


def _erection_section_forces(erected: ErectedShape) -> np.ndarray | None:
    """(e, 2, 6) the erection's section forces, or None when it has none: an erected state read from a file
    written before they were kept (None, or zeros where the axial forces or moments are not)."""
    own = getattr(erected, "section_forces", None)
    if own is None or (not np.any(own) and (np.any(erected.axial_force) or np.any(erected.moment))):
        return None
    return own


def combined_stress(model: StructuralModel, erected: ErectedShape, result: fr.FrameResult) -> np.ndarray:
    """(e,) stress of erection + load, Pa, the larger of the two ends of every element.

    The section forces of the erection (``ErectedShape.section_forces``) and of the load (``result``, a frame
    built on the erection's section axes) are added component by component at the same element end, then
    :func:`section_stress`. An erection without section forces (read from a file written before they were
    kept: None or all zeros with forces in ``axial_force`` or ``moment``) gives the former bound |N_e + N_l| / A + (|M_e| + |M_l|) v / I (moments added by size).
    """
    own = _erection_section_forces(erected)
    if own is not None:
        return section_stress(model, own + result.section_forces).max(axis=1)
    A, inertia, _, v, _ = model.element_sections()
    m = erected.moment + result.moment  # (e, 2): same element ends in both models
    return np.abs(erected.axial_force + result.axial_force) / A + m.max(axis=1) * v / inertia


def stiffness_ratio(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, *,
                    crossings: str = "pinned", measure: str = "max") -> float:
    """Stiffness of the braced grid over that of the unbraced one under the same loads (n, 3).

    ``measure="max"``: ratio of the largest nodal displacements (unbraced / braced);
    ``"compliance"``: ratio of the works of the loads f·u (a global measure, less sensitive to one
    floppy corner).
    """
    if "brace" not in model.kinds:
        raise InputError("the model has no bracing member: add bracing to compare")
    if measure not in ("max", "compliance"):
        raise InputError(f"measure {measure!r} must be 'max' or 'compliance'")
    f = np.asarray(loads, dtype=float)
    directors = erected_n_axes(model, erected)
    braced = fr.linear(fr.build_frame(model, erected.nodes, crossings=crossings, directors=directors), f)
    ratios = _stiffness_ratios(model, erected, f, braced, crossings, directors)
    return ratios[0] if measure == "max" else ratios[1]


def _stiffness_ratios(model: StructuralModel, erected: ErectedShape, loads: np.ndarray,
                      braced: fr.FrameResult, crossings: str, directors: np.ndarray) -> tuple[float, float]:
    """(max-displacement ratio, compliance ratio) of :func:`stiffness_ratio`, from the braced frame's
    solution ``braced`` under ``loads`` (n, 3); the unbraced frame (section axes on ``directors``, (e, 3)) is
    built and solved here."""
    b = braced
    u = fr.linear(fr.build_frame(model, erected.nodes, crossings=crossings, include_bracing=False,
                                 directors=directors), loads)
    out = []
    for num, den in ((u.max_displacement, b.max_displacement),
                     (float(np.sum(loads * u.displacement)), float(np.sum(loads * b.displacement)))):
        out.append(num / den if den > 0 else math.inf)
    return out[0], out[1]


def nonlinear_response(model: StructuralModel, erected: ErectedShape, loads: np.ndarray, **kw) -> ErectedShape:
    """Geometrically nonlinear static equilibrium under the total loads ``loads`` (n, 3) (self-weight
    included: the erected state's own ``external_loads`` are replaced, not added), from the erected state.

    The bars keep their rest lengths (they stay bent); the bracing is fitted stress-free: its rest
    lengths are its lengths in the erected geometry. Solved by dynamic relaxation + Newton (relax); an
    erection with torsion continues from its material frames (the bracing takes the net-normal ones).
    Keyword arguments go to relax.
    """
    m2 = fitted_model(model, erected)
    x = erected.nodes
    if erected.torsion and "directors" not in kw:  # continue the twisting rods from their erected frames
        kw["directors"] = erected.directors
    return relax(m2, loads=loads, start=x, include_bracing=True, **kw)


def fitted_model(model: StructuralModel, erected: ErectedShape) -> StructuralModel:
    """A copy of ``model`` whose bracing is fitted stress-free in the erected geometry (its rest lengths are
    its lengths there) and whose supports hold the erected positions: the model of nonlinear_response."""
    m2 = StructuralModel.from_dict(model.to_dict())
    x = erected.nodes
    brace = np.array([model.kinds[k] == "brace" for k in model.element_member])
    if brace.any():
        e = model.elements[brace]
        m2.rest_lengths[brace] = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    m2.support_targets = x[model.supports].copy()
    m2.reference = x.copy()
    return m2
