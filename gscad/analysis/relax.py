"""Erection of the grid by Newton's method with bending (3-DOF "spline" rods, or 4-DOF rods with twist).

The bars start straight (stress-free lengths = the model's rest lengths), the crossings are pins
(shared nodes, no moment between the families), the supports are moved to their anchor points and
the structure is brought to static equilibrium:

- ``method="newton"`` (default): continuation in the support displacement with Newton's method on the
  energy (exact Hessian by complex step): the supports move in ``steps`` steps; within a step the out-of-
  balance forces of the state it starts from (at the first step: the start geometry's own forces, e.g. the
  bending of bars laid straight-at-rest on a curved surface, or the loads of a straight cantilever) are
  released with the support displacement, and Newton follows that path with an adaptive increment (line
  search on the potential, a watchdog step that keeps two full steps when together they descend, chord
  steps on the last factorisation while they contract; see :func:`_continuation`). Where Newton cannot
  follow a step even in 1/16 of it (e.g. past a limit point: the von Mises truss that snaps through), dynamic
  relaxation takes that step and Newton polishes;
- ``method="dr"``: dynamic relaxation first, leap-frog with kinetic damping (Cundall; Barnes 1999: at each
  kinetic-energy peak the geometry is moved back to the peak and the velocities are reset) and fictitious
  masses m_i = s/2 Σ (EA/l0 + |N|/l + 4 EI/l³) (Barnes; Douthe 2007's bending term) for a unit time step,
  in each support step, down to ``dr_rtol``; then Newton's method polishes (``newton=True``). ``newton=False``
  is dynamic relaxation alone with either method;
- stops when the largest out-of-balance nodal force is below ``max(rtol * scale, atol)``;
- checks that the equilibrium reached is stable (positive definite tangent stiffness,
  :mod:`gscad.analysis.stability`); an unstable one is pushed along its unstable mode and relaxed again
  (dynamic relaxation, then Newton: from next to an unstable equilibrium Newton alone could go back to it).
  A Newton step from a flat or straight start under end shortening stays on the symmetric, unstable branch,
  as dynamic relaxation does: this check finds it and the push leaves it.

Both methods reach the same equilibrium (at rtol = atol = 1e-10: within 6e-13 m on the cantilever and the
elastica, 3e-10 m on the demo erection, ``benchmarks/bench_analysis.py``; at the default tolerance they
differ by what it allows, up to 1e-6 m on the cantilever); the Newton-first one in a few tens of Newton
steps where dynamic relaxation needs 10³-10⁴ iterations (a large-deflection cantilever of 80 elements: 6-17
Newton steps, as round-off moves the watchdog's choices, against 29,764 DR iterations + 4 Newton steps; the demo grid of 10,087 nodes: 7 Newton steps,
6.6 s, against 1,392 DR iterations + 5 Newton steps, 20.3 s). A Newton-first run that ends at an unstable
equilibrium is erected again the DR-first way before the pushes below (a push, of either sign, could reach
another equilibrium than the one dynamic relaxation finds). The 80-element elastica from its sine start is
not DR-bound either way: dynamic relaxation hands over to Newton after 27 iterations (27 DR + 14 Newton
against 17 Newton steps), the start being close to the equilibrium; its first Newton steps cross a plateau
of the residual (the sine's bars, 4.8 % short, are 800 x the equilibrium's forces).

The rod energy and forces are in :mod:`gscad.analysis._rod`.

Two rod models share this driver:

- 3-DOF rods (:mod:`gscad.analysis._rod`): positions only, isotropic, straight at rest, no twist;
- 4-DOF rods (:mod:`gscad.analysis._twist`): + one twist angle per element (discrete elastic rods,
  Bergou 2008 / Lefevre 2017): torsion GJ, anisotropic bending (EI_n about the section's n axis, which
  starts along the net's normal, EI_g), natural curvature and twist (``rest_shape="start"``), clamped
  twist, imposed support rotations, applied couples; the torque and a von Mises stress come out.

``relax(torsion=None)`` picks the 3-DOF rods when they are exact, i.e. when the torque is zero at
equilibrium: for an isotropic rod the material frame enters the energy only through the twist, so the
twist equilibrium dE/dθ_e = 0 makes the torque 2GJ m_i/W_i the same at every vertex of a bar (the
discrete form of Kirchhoff's d(M·t)/ds = 0 for EI_n = EI_g); an end where nothing restrains the twist
(pinned, free, or a ball-joint crossing, where the families share a node and pass no moment nor torque)
makes that constant zero, and the bending energy is then the 3-DOF one. The torque can only be non-zero
when the twist is held at two places (a bar clamped at both ends, or clamped and twisted), with an
anisotropic section, natural twist/curvature or applied couples: ``torsion=None`` turns the 4-DOF rods
on in exactly these cases. A hinge about the connector axis at a crossing (passing the torque about it)
is not modelled. The layer eccentricity of the model is not used here (the two families share the
crossing node); the frame and GSA models use it.

The residual of the 4-DOF rods is max(|R_x|, |T_θ| / l0): the out-of-balance torques are turned into
forces by the element lengths.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gscad.analysis._rod import GRAVITY, RodSystem
from gscad.analysis._twist import needs_torsion
from gscad.analysis.model import StructuralModel
from gscad.analysis.stability import Stability, frequency, tangent_stability
from gscad.errors import ConvergenceError, InputError

__all__ = ["ErectedShape", "relax", "self_weight_forces"]

log = logging.getLogger(__name__)


@dataclass
class ErectedShape:
    """Equilibrium of the bent grid (like scipy's OptimizeResult).

    Attributes:
        nodes: (n, 3) float, m — equilibrium positions.
        converged: True if the residual criterion was met.
        message: what happened.
        iterations: dynamic-relaxation iterations (0 when Newton followed every step of the Newton-first
            continuation; + Newton steps in ``newton_iterations``).
        residual: largest out-of-balance force on a free node, N.
        tolerance: the residual the run aimed for, N.
        resets: kinetic-energy peaks (restarts from rest).
        newton_iterations: Newton steps (the continuation's, the polish after dynamic relaxation and after
            the pushes; a chord step on the last factorisation counts as one).
        deviation: (n,) float, m — distance of each node to the reference geometry.
        axial_force: (e,) float, N, tension + (0 for members left out).
        moment: (e, 2) float, N·m — bending moment at the start and end node of each element: the norm of
            (M2, M3) of ``section_forces``.
        stress: (e,) float, Pa — the stress compared with the allowable. 3-DOF rods: the largest fibre
            stress |N/A| + |M| v / I over both ends. With torsion: the von Mises equivalent
            sqrt(σ² + 3τ²) with σ = |N|/A + the bending stress (tube: |M| r / I; rectangle: the corner,
            |M_n| v_n / I_n + |M_g| v_g / I_g) and τ = |T| / W_t (tube: T r / J at the outer fibre r = D/2,
            where σ peaks too; rectangle: Roark's τ at the middle of the long side, where the bending
            stress is lower, so the sum is conservative; see ``_twist.torsion_modulus``).
        allowable: Pa — allowable stress the utilisation refers to.
        utilisation: (e,) float — stress / allowable.
        elements: (e, 2) int — element end nodes.
        element_member: (e,) int — member of each element.
        active: (e,) bool — elements that took part (bracing is left out of the erection).
        reactions: (n, 3) float, N — support reactions (force the supports exert), 0 on free nodes.
        external_loads: (n, 3) float, N — the external nodal loads of this equilibrium (self-weight included
            when asked for).
        torque: (e,) float, N·m — twisting moment of each element about the member direction (right-hand
            rule): T of ``section_forces`` (the mean of its two ends), zeros when the run had no torsion
            (``torsion`` off).
        directors: (e, 3) float — the material director d1 (the section's ``n`` axis) of each element at
            equilibrium, zeros when the run had no torsion.
        section_forces: (e, 2, 6) float, N and N·m — at the start node (index 0) and the end node (index 1)
            of every element, the stress resultants (N, V2, V3, T, M2, M3) in the element's section frame
            (:func:`gscad.analysis.section_frame.section_axes`): x along the element from its start node to
            its end node, z the section's n axis (with torsion ``directors``, else the net's normal at the
            erected nodes projected ⟂ x, sign continuous along each member), y = z × x (GSA's local y);
            N along x (tension +), V2 along y, V3 along z, T about x, M2 about y (bending in the plane of x
            and n), M3 about z (in-plane bending): the action of the part of the member beyond the section
            (towards the end node) on the part before it. N, V2, V3, T are the same at both ends of an
            element and dM2/ds = V3, dM3/ds = -V2 along it. By the method of sections on the discrete
            rods, exact at their equilibrium (see :mod:`gscad.analysis.section_frame`); zeros for the
            members left out.
        stable: True if the tangent stiffness at the equilibrium is positive definite, False if not (an
            unstable or neutral equilibrium), None if not assessed (no support, applied couples, a run
            that did not converge, or ``stability=False``).
        min_eigenvalue: 1/s² — smallest eigenvalue ω² of the mass-normalised tangent stiffness
            M^-½ K M^-½ (see :mod:`gscad.analysis.stability`); None if not assessed.
        eigenvalue_tolerance: 1/s² — ω² under which the stiffness counts as not positive definite.
    """

    nodes: np.ndarray
    converged: bool
    message: str
    iterations: int
    residual: float
    tolerance: float
    resets: int
    newton_iterations: int
    deviation: np.ndarray
    axial_force: np.ndarray
    moment: np.ndarray
    stress: np.ndarray
    allowable: float
    utilisation: np.ndarray
    elements: np.ndarray
    element_member: np.ndarray
    active: np.ndarray
    reactions: np.ndarray
    external_loads: np.ndarray
    torque: np.ndarray | None = None
    directors: np.ndarray | None = None
    stable: bool | None = None
    min_eigenvalue: float | None = None
    eigenvalue_tolerance: float | None = None
    section_forces: np.ndarray | None = None

    def __post_init__(self) -> None:
        e = len(self.elements)
        self.section_forces = (np.zeros((e, 2, 6)) if self.section_forces is None
                               else np.asarray(self.section_forces, dtype=float).reshape(e, 2, 6))
        self.torque = np.zeros(e) if self.torque is None else np.asarray(self.torque, dtype=float).reshape(e)
        self.directors = (np.zeros((e, 3)) if self.directors is None
                          else np.asarray(self.directors, dtype=float).reshape(e, 3))

    @property
    def torsion(self) -> bool:
        """True if the equilibrium was computed with the 4-DOF (twisting) rods."""
        return bool(np.any(self.directors))

    @property
    def success(self) -> bool:
        """Converged to an equilibrium not known to be unstable."""
        return self.converged and self.stable is not False

    @property
    def frequency(self) -> float | None:
        """First natural frequency about the equilibrium, Hz, sign(ω²) √|ω²| / 2π (negative: unstable)."""
        return None if self.min_eigenvalue is None else frequency(self.min_eigenvalue)

    @property
    def deviation_max(self) -> float:
        return float(self.deviation.max()) if len(self.deviation) else 0.0

    @property
    def deviation_mean(self) -> float:
        return float(self.deviation.mean()) if len(self.deviation) else 0.0

    @property
    def stress_max(self) -> float:
        return float(self.stress.max()) if len(self.stress) else 0.0

    @property
    def utilisation_max(self) -> float:
        return float(self.utilisation.max()) if len(self.utilisation) else 0.0

    def to_dict(self) -> dict:
        out = {}
        for k, v in self.__dict__.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        out["type"] = "ErectedShape"
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "ErectedShape":
        data = {k: v for k, v in data.items() if k != "type"}
        arrays = {"nodes": float, "deviation": float, "axial_force": float, "moment": float, "stress": float,
                  "utilisation": float, "elements": np.int64, "element_member": np.int64, "active": bool,
                  "reactions": float, "external_loads": float}
        for k, dt in arrays.items():
            data[k] = np.asarray(data[k], dtype=dt)
        data["nodes"] = data["nodes"].reshape(-1, 3)
        data["reactions"] = data["reactions"].reshape(-1, 3)
        data["external_loads"] = data["external_loads"].reshape(-1, 3)
        data["moment"] = data["moment"].reshape(-1, 2)
        data["elements"] = data["elements"].reshape(-1, 2)
        for k in ("torque", "directors", "section_forces"):  # absent from results saved before they existed
            data[k] = None if data.get(k) is None else np.asarray(data[k], dtype=float)
        return cls(**data)

    def figure(self, model: StructuralModel | None = None, **kw):
        """Stress diagram (matplotlib Figure) like Fig. 23 of the paper; see plots.stress_figure."""
        from gscad.analysis.plots import stress_figure

        return stress_figure(self, **kw)


def self_weight_forces(model: StructuralModel, include_bracing: bool = True) -> np.ndarray:
    """(n, 3) nodal self-weight of the members, N (half of each element's weight to each end)."""
    A, _, _, _, em = model.element_sections()
    keep = np.array([include_bracing or model.kinds[k] != "brace" for k in em])
    w = A * model.material.density * GRAVITY * model.rest_lengths * keep
    f = np.zeros((model.n_nodes, 3))
    f[:, 2] -= 0.5 * (np.bincount(model.elements[:, 0], w, model.n_nodes)
                      + np.bincount(model.elements[:, 1], w, model.n_nodes))
    return f


def relax(
    model: StructuralModel,
    loads: np.ndarray | None = None,
    *,
    self_weight: bool = False,
    start: np.ndarray | None = None,
    include_bracing: bool = False,
    steps: int = 1,
    rtol: float = 1e-7,
    atol: float = 1e-6,
    max_iterations: int = 200_000,
    newton: bool = True,
    dr_rtol: float = 1e-2,
    mass_safety: float = 2.0,
    term: str = "short",
    progress: Callable[[int, float], None] | bool | None = None,
    raise_on_failure: bool = False,
    torsion: bool | None = None,
    moments: np.ndarray | None = None,
    rest_shape: str = "straight",
    support_rotations: np.ndarray | None = None,
    directors: np.ndarray | None = None,
    stability: bool = True,
    pushes: int = 3,
    method: str = "newton",
) -> ErectedShape:
    """Bend the grid into equilibrium.

    Args:
        model: the structural model (rest lengths, supports, support targets).
        loads: (n, 3) float external nodal forces, N (e.g. a load case on the erected grid).
        self_weight: add the members' own weight.
        start: (n, 3) float starting geometry, m (default: the model's nodes). The supports are moved
            from their start position to ``model.support_targets`` in ``steps`` equal increments.
        include_bracing: let the bracing members take part (False for the erection: bracing is fitted after).
        steps: number of support-displacement steps, each brought to equilibrium (with ``method="newton"``
            Newton follows each in adaptive increments).
        rtol, atol: the run stops when max |R| < max(rtol * scale, atol), scale = the largest nodal
            force of the problem (external, or internal when there is none), N.
        max_iterations: dynamic-relaxation iterations allowed in total.
        newton: use Newton's method on the same energy (exact Hessian): the continuation
            (``method="newton"``) or the polish after dynamic relaxation (``method="dr"``); False: dynamic
            relaxation alone.
        dr_rtol: relative residual at which dynamic relaxation hands over to Newton (``method="dr"``, and a
            step the Newton-first continuation could not follow).
        mass_safety: factor s of the fictitious masses (>= 1; 2 is safe).
        term: ``"short"`` or ``"long"``: the allowable stress used for the utilisation.
        progress: callable(iteration, residual) called every 1000 DR iterations and after every Newton step
            (iteration = DR iterations + Newton steps so far), or True to log them.
        raise_on_failure: raise ConvergenceError instead of returning ``converged=False``.
        torsion: ``None`` (auto): the 4-DOF rods with twist (:mod:`gscad.analysis._twist`) when the model
            needs them — an anisotropic section (I_n != I_g), a bar whose twist is restrained at both
            ends (clamped at both ends), ``moments``, ``rest_shape="start"`` or ``support_rotations`` —
            else the 3-DOF rods, which are exact (and 2-2.5x faster) for isotropic bars straight at rest
            with ball-joint crossings and at most one end held in twist: there the torque vanishes (see the
            module docstring). ``True`` / ``False`` force one model.
        moments: (n, 3) float applied nodal couples, N·m, dead (fixed direction), acting on the cross-section
            at the node: shared equally by the elements that meet there (an end node: its end element).
            Needs the torsion model.
        rest_shape: ``"straight"``: bars straight and untwisted at rest with ``model.rest_lengths``
            (torsion model: the sections start with their n axis along the net's normal, from the
            model's panels or crossings; a lone polyline along the direction closest to +z);
            ``"start"``: the start geometry (``start`` or model.nodes) is the stress-free shape — its
            element lengths, curvatures and twists (pre-curved members; turns torsion on).
        support_rotations: (s,) float, rad — rotation imposed on the frame of each clamped support about
            the bar tangent pointing away from the support (right-hand rule; added to the model's
            ``support_rotations[:, 0]``), applied in the ``steps``
            like the support displacements (turns torsion on; ignored at supports free in twist).
        directors: (e, 3) float — start material directors of the elements (the sections' n axes), e.g.
            ``ErectedShape.directors`` to continue a torsion run from its equilibrium (``start`` = its
            nodes); default: along the net's normal (see ``rest_shape``). Zero rows (elements the previous
            run left out, e.g. the bracing) take that default. Torsion model only.
        stability: assess the equilibrium reached: the smallest eigenvalue of the tangent stiffness
            (:mod:`gscad.analysis.stability`). If it is negative (an unstable equilibrium, e.g. a
            straight arch under end shortening), the shape is pushed along the unstable mode (1 % of the
            model's size) and relaxed again, up to ``pushes`` times; an equilibrium still unstable (or neutral:
            a mechanism) is reported in ``message`` and ``stable=False`` (ConvergenceError with
            ``raise_on_failure``). Not assessed for a model without support, nor under applied
            ``moments`` (dead couples are not conservative: the energy test does not apply).

        method: ``"newton"``: Newton-first continuation, dynamic relaxation only where Newton cannot follow;
            ``"dr"``: dynamic relaxation first, then the Newton polish (the procedure before issue 13, kept
            to compare: ``benchmarks/bench_analysis.py``).

    Returns:
        ErectedShape (with ``torque`` and ``directors`` when torsion is on).

    Crossings are ball joints in both models: the families share a node, a force passes but no moment
    and no torque (a hinge about the connector axis, which would pass the torque about it, is not
    modelled). A clamped support fixes the end element's tangent (``model.support_tangents``) and, in the
    torsion model, its material frame: the support's section normal (``model.support_normals``), else the
    end element's frame at the model's geometry (model.nodes, n axis along the net's normal) turned onto
    the support tangent; tilted by ``model.support_rotations`` about the section axes (both models, at
    once), then turned about the tangent by ``model.support_rotations`` and ``support_rotations`` (in the
    steps). Support springs (``model.support_springs``, :class:`gscad.analysis.model.Support`) enter the
    energy of both models; a spring's force is its support's reaction. A support code that frees the
    rotation about the bar axis leaves the twist free; one that holds it but frees a bending rotation
    holds only the twist (:func:`gscad.analysis._twist.end_restraints`).
    """
    if int(steps) < 1:
        raise InputError(f"steps {steps} must be >= 1")
    if method not in ("newton", "dr"):
        raise InputError(f"method {method!r} must be 'newton' (Newton-first continuation) or 'dr' (dynamic "
                         "relaxation first, Newton polish)")
    if not (rtol > 0 and atol > 0):
        raise InputError("rtol and atol must be > 0")
    if mass_safety < 1:
        raise InputError(f"mass_safety {mass_safety:g} must be >= 1 (the stability limit of the time step)")
    if rest_shape not in ("straight", "start"):
        raise InputError(f"rest_shape {rest_shape!r} must be 'straight' or 'start'")
    n = model.n_nodes
    mom = None
    if moments is not None:
        mom = np.asarray(moments, dtype=float)
        if mom.shape != (n, 3) or not np.all(np.isfinite(mom)):
            raise InputError(f"moments must be a finite ({n}, 3) array of nodal couples in N·m")
        if torsion is False:
            raise InputError("applied moments need the twisting rods: pass torsion=True (or None)")
    rot = None
    if support_rotations is not None:
        rot = np.asarray(support_rotations, dtype=float).reshape(-1)
        if rot.shape != (len(model.supports),) or not np.all(np.isfinite(rot)):
            raise InputError(f"support_rotations must give one finite angle (rad) per support "
                             f"({len(model.supports)})")
        if torsion is False and np.any(rot != 0):
            raise InputError("support_rotations need the twisting rods: pass torsion=True (or None)")
    if directors is not None:
        directors = np.asarray(directors, dtype=float)
        if directors.shape != (model.n_elements, 3) or not np.all(np.isfinite(directors)):
            raise InputError(f"directors must be a finite ({model.n_elements}, 3) array, one per element")
        if torsion is False:
            raise InputError("directors need the twisting rods: pass torsion=True (or None)")
        if not np.any(directors):
            directors = None  # the zeros of a run without torsion
    if torsion is False and rest_shape == "start":
        raise InputError("rest_shape='start' needs the twisting rods: pass torsion=True (or None)")
    model.require_held(include_bracing)
    if torsion is None:
        torsion = bool(mom is not None or rest_shape == "start" or (rot is not None and np.any(rot != 0))
                       or needs_torsion(model, include_bracing))
    fext = np.zeros((n, 3))
    if loads is not None:
        fl = np.asarray(loads, dtype=float)
        if fl.shape != (n, 3) or not np.all(np.isfinite(fl)):
            raise InputError(f"loads must be a finite ({n}, 3) array of nodal forces in N")
        fext += fl
    if self_weight:
        fext += self_weight_forces(model, include_bracing=include_bracing)
    x0 = model.nodes.copy() if start is None else np.asarray(start, dtype=float).copy()
    if x0.shape != (n, 3) or not np.all(np.isfinite(x0)):
        raise InputError(f"start must be a finite ({n}, 3) array")
    if torsion:
        from gscad.analysis._twist_relax import relax_twist

        return relax_twist(model, fext, x0, include_bracing=include_bracing, steps=steps, rtol=rtol, atol=atol,
                           max_iterations=max_iterations, newton=newton, dr_rtol=dr_rtol,
                           mass_safety=mass_safety, term=term, progress=progress,
                           raise_on_failure=raise_on_failure, moments=mom, rest_shape=rest_shape,
                           support_rotations=rot, directors=directors, stability=stability,
                           pushes=int(pushes), method=method)
    sysm = RodSystem.build(model, include_bracing=include_bracing)
    if np.any(fext != 0):
        model.require_supports()
    if not np.any(sysm.fixed):
        if np.any(fext != 0):
            raise InputError("the model has no support: loads cannot be carried")
    # nodes that no active element touches keep their place
    used = np.zeros(n, dtype=bool)
    used[sysm.ep] = True
    used[sysm.eq] = True
    fixed = sysm.fixed | ~used[:, None]
    sup0 = x0[model.supports].copy()
    cb = _progress(progress)
    steps = int(steps)
    solver = _Solver()
    def dr_first(total_it):
        """The DR-first path: (x, DR iterations so far, resets, Newton steps, residual, tolerance, message)."""
        resets = 0
        x = x0
        res = math.inf
        tol = atol
        message = ""
        for step in range(1, steps + 1):
            x = x.copy()
            x[model.supports] = sup0 + (model.support_targets - sup0) * step / steps
            last = step == steps
            step_rtol = rtol if (last and not newton) else max(rtol, dr_rtol if newton else rtol * 100)
            x, it, rs, res, tol, ok = _dynamic_relaxation(
                sysm, x, fext, fixed, step_rtol, atol, max_iterations - total_it, mass_safety, cb, total_it)
            total_it += it
            resets += rs
            if not ok and not last:
                message = f"support step {step}/{steps} did not reach equilibrium"
        nit = 0
        if newton:
            tol = max(rtol / step_rtol * tol, atol)
            x, nit, res = _newton(sysm, x, fext, fixed, tol, res, solver=solver)
            if res > tol:  # Newton did not finish: back to dynamic relaxation, then polish again
                x, it, rs, res, tol, ok = _dynamic_relaxation(
                    sysm, x, fext, fixed, rtol, atol, max_iterations - total_it, mass_safety, cb, total_it)
                total_it += it
                resets += rs
                x, nit2, res = _newton(sysm, x, fext, fixed, tol, res, solver=solver)
                nit += nit2
            # the tolerance of the equilibrium reached, as the Newton-first path: the one above comes from the
            # forces of dynamic relaxation's states, which far from it can be much larger (the stretched bars
            # of a start shape: 800 x on the elastica of benchmarks/bench_analysis.py)
            _, N, kb = sysm.gradient(x)
            end = max(rtol * _scale(sysm, x, fext, N, kb), atol)
            if res > end:
                x, nit2, res = _newton(sysm, x, fext, fixed, end, res, solver=solver)
                nit += nit2
            tol = end
        return x, total_it, resets, nit, res, tol, message

    assess = stability and np.any(fixed[used] & sysm.fixed[used])
    free = ~fixed.ravel()
    mass = np.repeat(_node_masses(model, sysm.ep, sysm.eq, sysm.elem, sysm.l0), 3)[free]
    stab = None
    if newton and method == "newton":
        path = _RodPath(sysm, fext, fixed, model.supports, sup0, model.support_targets, rtol, atol,
                        max_iterations, mass_safety, dr_rtol, cb, solver)
        x, total_it, resets, nit, res, tol, message = _continuation(path, x0, steps)
        if assess and res <= tol:
            stab = tangent_stability(sysm.hessian(x)[free][:, free], mass, floor=_floor(res, sysm.l0, mass))
            if stab.min_eigenvalue < -stab.tolerance:
                # Newton reached an unstable equilibrium, where dynamic relaxation may not go (a push along
                # its mode, of either sign, could then reach another one): erect the DR-first way instead
                x, total_it, rs, nit2, res, tol, message = dr_first(total_it)
                resets += rs
                nit += nit2
                stab = None
    else:
        x, total_it, resets, nit, res, tol, message = dr_first(0)
    converged, message = _outcome(res, tol, total_it, message, raise_on_failure)
    if assess:
        tries = 0
        while True:
            if stab is None:
                stab = tangent_stability(sysm.hessian(x)[free][:, free], mass, floor=_floor(res, sysm.l0, mass))
            if not converged or stab.stable or stab.min_eigenvalue > -stab.tolerance or tries >= pushes:
                break
            tries += 1  # an unstable equilibrium: push along the unstable mode and relax again
            step = np.zeros(3 * n)
            step[free] = stab.mode
            x = x + _push(x[used]) * step.reshape(-1, 3)
            push_rtol = max(rtol, PUSH_RTOL) if newton else rtol
            x, it, rs, res, tol, ok = _dynamic_relaxation(sysm, x, fext, fixed, push_rtol, atol,
                                                          max(max_iterations - total_it, 1), mass_safety, cb,
                                                          total_it)
            total_it += it
            resets += rs
            if newton:
                tol = max(rtol / push_rtol * tol, atol)
                x, nit2, res = _newton(sysm, x, fext, fixed, tol, res, solver=solver)
                nit += nit2
            converged, message = _outcome(res, tol, total_it, "", raise_on_failure)
            stab = None
        step = np.zeros(3 * n)
        step[free] = stab.mode
        stab, message = _stability_message(stab, step.reshape(-1, 3), x, converged, message, tries,
                                           raise_on_failure)
    return _result(model, sysm, x, fext, fixed, converged, message, total_it, res, tol, resets, nit, term, stab)


#: relative residual to which dynamic relaxation follows a push along an unstable mode before Newton
#: polishes (from dr_rtol, Newton could go back to the unstable equilibrium next to it)
PUSH_RTOL = 1e-4


def _push(x: np.ndarray) -> float:
    """Amplitude of a push along an unstable mode (largest entry 1): 1 % of the diagonal of x's box, m."""
    return 0.01 * max(float(np.linalg.norm(x.max(axis=0) - x.min(axis=0))), 1e-9)


def _floor(res: float, l0: np.ndarray, mass: np.ndarray) -> float:
    """ω² (1/s²) that a residual ``res`` (N) can fake: res / (l0_min m_median) (gscad.analysis.stability)."""
    return float(res / (l0.min() * np.median(mass))) if len(mass) else 0.0


def _node_masses(model: StructuralModel, ep: np.ndarray, eq: np.ndarray, elem: np.ndarray,
                 l0: np.ndarray) -> np.ndarray:
    """(n,) lumped nodal masses of the active elements (model elements ``elem``, ends ep/eq), kg."""
    A = model.element_sections()[0][elem]
    w = 0.5 * model.material.density * A * l0
    return np.bincount(ep, w, model.n_nodes) + np.bincount(eq, w, model.n_nodes)


def _stability_message(stab: Stability, mode: np.ndarray, x: np.ndarray, converged: bool, message: str,
                       tries: int, raise_on_failure: bool) -> tuple[Stability | None, str]:
    """(stability, message) of the run: the verdict of an equilibrium that is not stable (mode (n, 3) at the
    nodes x) added to the message; no stability for a run that did not converge (out of balance)."""
    if not converged:
        return None, message + (f" (after {tries} push(es) off an unstable equilibrium)" if tries else "")
    if stab.stable:
        return stab, message
    node = int(np.argmax(np.linalg.norm(mode, axis=1)))
    where = f"its mode is largest at node {node} ({', '.join(f'{c:.3f}' for c in x[node])}) m"
    if stab.min_eigenvalue < -stab.tolerance:
        text = (f"unstable equilibrium: the tangent stiffness has a negative eigenvalue (ω² = "
                f"{stab.min_eigenvalue:.3g} 1/s², frequency {stab.frequency:.3g} Hz), {where}"
                + (f"; {tries} push(es) along it did not reach a stable one" if tries else "")
                + ": start from a perturbed or buckled shape (start=...) or add supports")
    else:
        text = (f"neutral equilibrium (a mechanism): the tangent stiffness is singular (ω² = "
                f"{stab.min_eigenvalue:.3g} 1/s², below {stab.tolerance:.3g}), {where}: hold that part "
                "(supports, bracing) or prune it (StructuralModel.free_parts, pruned(free=True))")
    text = ("an " if text[0] == "u" else "a ") + text
    if raise_on_failure:
        raise ConvergenceError(f"relaxation reached {text}")
    return stab, f"{message}, but to {text}"


def _outcome(res: float, tol: float, iterations: int, message: str, raise_on_failure: bool) -> tuple[bool, str]:
    """(converged, message) of a run that ended at residual ``res``; ConvergenceError if asked to raise."""
    converged = res <= tol
    if not message:
        message = ("converged" if converged else
                   f"residual {res:.3g} N above the tolerance {tol:.3g} N after {iterations} iterations")
    if not converged and raise_on_failure:
        raise ConvergenceError(f"dynamic relaxation did not converge: {message}; "
                               "raise max_iterations, add support steps or check the supports")
    return converged, message


def _progress(progress):
    if progress is True:
        return lambda it, r: log.info("relax: iteration %d, residual %.3g N", it, r)
    if callable(progress):
        return progress
    return None


def _scale(sysm: RodSystem, x: np.ndarray, fext: np.ndarray, N: np.ndarray, kb: np.ndarray) -> float:
    s = float(np.abs(fext).max()) if fext.size else 0.0
    s = max(s, float(np.abs(N).max()) if len(N) else 0.0)
    if len(kb):
        M = sysm.vertex_moments(kb)
        W = np.concatenate([sysm.tW, sysm.cW])
        s = max(s, float(np.max(M / W)))
    return s


def _dynamic_relaxation(sysm, x, fext, fixed, rtol, atol, max_it, safety, cb, it0):
    def residual(xx):
        g, N, kb = sysm.gradient(xx)
        R = fext - g
        R[fixed] = 0.0
        return R, N, kb, float(np.abs(R).max())

    def from_rest(xx):  # at the start and at every kinetic-energy peak: new tolerance, masses, half step
        R, N, kb, res = residual(xx)
        tol = max(rtol * _scale(sysm, xx, fext, N, kb), atol)
        m = sysm.masses(xx, N, safety)[:, None]
        return R, res, tol, m, 0.5 * R / m

    R, res, tol, m, v = from_rest(x)
    ke0 = 0.0
    it = resets = 0
    while res > tol and it < max_it:
        it += 1
        x = x + v
        R, _, _, res = residual(x)
        if not math.isfinite(res):
            raise ConvergenceError("dynamic relaxation diverged (non-finite forces): check for zero-length "
                                   "elements and raise mass_safety")
        if cb is not None and (it0 + it) % 1000 == 0:
            cb(it0 + it, res)
        vn = v + R / m
        ke = float(np.sum(m * vn * vn))
        if ke < ke0:
            x = x - 0.5 * vn + 0.5 * R / m
            R, res, tol, m, v = from_rest(x)
            ke0 = 0.0
            resets += 1
        else:
            v, ke0 = vn, ke
    return x, it, resets, res, tol, res <= tol


def _newton(sysm, x, fext, fixed, tol, res0, max_it: int = 30, shift=None, solver=None, cb=None, it0=0,
            patience: int | None = None, chords: bool = False):
    """Newton's method on the potential (exact Hessian), line search on the potential or the residual;
    ``shift`` (n, 3), N, is subtracted from the out-of-balance forces (the continuation's homotopy);
    ``patience``: give up when the residual has not halved in that many steps (from the first step's: a
    first step far from the start may raise it).
    Returns (x, Newton steps, residual) — the best iterate if it did not reach ``tol``."""
    free = ~fixed.ravel()
    nodes = (np.arange(3 * sysm.n) // 3)[free]
    solver = _Solver() if solver is None else solver
    best_x, best_res = x, res0

    def residual(xx):
        g, _, _ = sysm.gradient(xx)
        R = fext - g if shift is None else fext - g - shift
        R[fixed] = 0.0
        return R

    def potential(xx):
        p = sysm.energy(xx) - float(np.sum(fext * xx))
        return p if shift is None else p + float(np.sum(shift[~fixed] * xx[~fixed]))

    def direction(xx, RR):
        K = sysm.hessian(xx)[free][:, free]
        diag = np.abs(K.diagonal())
        reg = 1e-12 * (diag.max() if diag.size else 1.0)
        try:
            dx = solver.solve(K + reg * sp.identity(K.shape[0]), RR.ravel()[free], groups=nodes)
        except RuntimeError:
            return None
        if not np.all(np.isfinite(dx)):
            return None
        step = np.zeros(3 * sysm.n)
        step[free] = dx
        return step.reshape(-1, 3)

    def chord(RR):
        step = np.zeros(3 * sysm.n)
        step[free] = solver.resolve(RR.ravel()[free])
        return step.reshape(-1, 3)

    R = residual(x)
    res = float(np.abs(R).max())
    it = 0
    halved = [(1, math.inf)]  # (step, residual) each time the residual halved, from the first step's
    while it < max_it:
        if res <= tol:
            return x, it, res
        if patience is not None and it - halved[-1][0] >= patience:
            break
        step = direction(x, R)
        if step is None:
            break
        it += 1
        p0 = potential(x)
        xt = x + step
        Rt = residual(xt)
        rt = float(np.abs(Rt).max())
        ok = math.isfinite(rt) and (rt < res or potential(xt) <= p0 + 1e-12 * abs(p0))
        if not ok and math.isfinite(rt) and it < max_it:
            # watchdog (Chamberlain et al. 1982): a full step that rotates bars stretches them (the
            # potential goes up) and the next full step takes the stretch out; keep both if together
            # they lower the potential or the residual, else go back and search along the first
            step2 = direction(xt, Rt)
            if step2 is not None:
                x2 = xt + step2
                R2 = residual(x2)
                r2 = float(np.abs(R2).max())
                if math.isfinite(r2) and (r2 < res or potential(x2) <= p0 + 1e-12 * abs(p0)):
                    it += 1
                    xt, Rt, rt, ok = x2, R2, r2, True
        alpha = 1.0
        while not ok and alpha > 2.0**-30:
            alpha *= 0.5
            xt = x + alpha * step
            Rt = residual(xt)
            rt = float(np.abs(Rt).max())
            ok = math.isfinite(rt) and (potential(xt) <= p0 + 1e-12 * abs(p0) or rt < res)
        if not ok:
            break
        x, R, res = xt, Rt, rt
        while chords and res > tol and it < max_it:  # chord steps: the last factorisation, while it contracts
            xt = x + chord(R)
            Rt = residual(xt)
            rt = float(np.abs(Rt).max())
            if not rt < CHORD_CONTRACTION * res:
                break
            it += 1
            x, R, res = xt, Rt, rt
        if cb is not None:
            cb(it0 + it, res)
        if res < best_res:
            best_x, best_res = x, res
        if res <= 0.5 * halved[-1][1] or it == 1:
            halved.append((it, res))
    if res > best_res:
        return best_x, it, best_res
    return x, it, res


class _Solver:
    """Sparse solves K x = b of one relaxation for a symmetric K (the free-DOF tangent stiffness).

    SuperLU without pivoting (fine for a positive definite tangent) on a fill-reducing ordering computed at
    the first factorisation and reused while the size does not change (the Hessian's pattern is the same at
    every Newton step: 20 % of a factorisation saved); partial pivoting with a fresh ordering is the
    fallback for an indefinite K. The ordering is SuperLU's COLAMD or minimum degree on K + Kᵀ, whichever
    fills less the factors of the node-level pattern (one scalar per node: 1/9 of the size). Measured on
    the demo grid: 10,087 nodes (28,893 DOFs) COLAMD 17.7 M factor entries, MMD 10.2 M (2x faster); the
    15,907-node grid with two elements per segment (46,641 DOFs) COLAMD 18.1 M and 3.0 s, MMD 63.3 M and
    40.9 s; the node-level factors rank them the same (1.83 M / 1.15 M and 1.87 M / 7.27 M).
    """

    def __init__(self):
        self.inv = None
        self.last = None  # the last factorisation: (LU, ordering or None)

    def resolve(self, b):
        """Solve with the last factorised K (a chord step)."""
        lu, inv = self.last
        if inv is None:
            return lu.solve(b)
        x = np.empty_like(b)
        x[inv] = lu.solve(b[inv])
        return x

    def solve(self, K, b, groups: np.ndarray | None = None):
        """x with K x = b (RuntimeError if K is singular); ``groups`` (m,) int: the node of each DOF, for the
        choice of the ordering."""
        K = sp.csc_matrix(K)
        m = K.shape[0]
        opts = {"SymmetricMode": True}
        if self.inv is not None and len(self.inv) == m:
            inv = self.inv
            try:
                lu = spla.splu(K[inv][:, inv].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options=opts)
                y = lu.solve(b[inv])
                x = np.empty_like(y)
                x[inv] = y
                if _solved(K, x, b):
                    self.last = (lu, inv)
                    return x
            except RuntimeError:
                pass
        spec = _ordering(K, groups)
        for thresh in (0.0, 1.0):
            try:
                lu = spla.splu(K, permc_spec=spec, diag_pivot_thresh=thresh, options=opts)
            except RuntimeError:
                continue
            x = lu.solve(b)
            if _solved(K, x, b):
                self.last = (lu, None)
                if thresh == 0.0:
                    inv = np.empty_like(lu.perm_c)
                    inv[lu.perm_c] = np.arange(m)
                    self.inv = inv
                return x
        raise RuntimeError("singular tangent stiffness")


def _ordering(K, groups) -> str:
    """SuperLU's ordering (COLAMD or MMD_AT_PLUS_A) that fills less the factors of K's node-level pattern."""
    if groups is None or K.shape[0] < 300:
        return "MMD_AT_PLUS_A"
    _, g = np.unique(groups, return_inverse=True)
    C = sp.csr_matrix((np.ones(len(g)), (g, np.arange(len(g)))))
    P = (C @ (abs(K) > 0).astype(float) @ C.T).tocsr()
    P.data[:] = -1.0
    P = (P + sp.diags(np.asarray(-P.sum(axis=1)).ravel() + 1.0)).tocsc()  # diagonally dominant
    fill = {}
    for spec in ("COLAMD", "MMD_AT_PLUS_A"):
        lu = spla.splu(P, permc_spec=spec, diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        fill[spec] = lu.L.nnz + lu.U.nnz
    return min(fill, key=fill.get)


def _solved(K, x, b) -> bool:
    return bool(np.all(np.isfinite(x)) and np.abs(K @ x - b).max() <= 1e-8 * max(np.abs(b).max(), 1e-300))


#: Newton steps allowed per increment of the Newton-first continuation, and steps without the residual
#: halving after which the increment is cut
NEWTON_STEPS = 30
NEWTON_PATIENCE = 5
#: a chord step (the last factorisation reused) is kept when it divides the residual by at least this
CHORD_CONTRACTION = 0.5
#: smallest fraction of a support step the continuation asks Newton to follow; below it, dynamic
#: relaxation takes that step from its start
MIN_INCREMENT = 1 / 16


def _continuation(path, x, steps: int):
    """Newton-first erection: the support displacement in ``steps`` steps, each followed by Newton.

    Within a step the supports move by a fraction μ of it while the out-of-balance forces R0 of the
    state at the step's start (zero after an equilibrium; the start geometry's own forces at the first
    step) are released as (1 - μ) R0: H(x, μ) = R(x; supports(μ)) - (1 - μ) R0 = 0 holds at μ = 0, and
    at μ = 1 it is the equilibrium of the step. Newton (``NEWTON_STEPS`` at most, line search) follows μ
    with an increment doubled after a success and divided by 4 after a failure; below
    ``MIN_INCREMENT``, dynamic relaxation takes the step from its start and Newton polishes (the DR-first
    procedure for that step). Intermediate increments are converged to 1e-3 of their initial residual.

    Returns (state, DR iterations, resets, Newton steps, residual, tolerance, message).
    """
    dr_it = resets = nit = 0
    message = ""
    res, tol = math.inf, 0.0
    for step in range(1, steps + 1):
        x_start = x
        R0, _ = path.residual(path.place(x, (step - 1) / steps))
        mu, dmu = 0.0, 1.0
        while mu < 1.0:
            m = min(1.0, mu + dmu)
            trial = path.place(x, (step - 1 + m) / steps)
            shift = None if m == 1.0 else _scaled(R0, 1.0 - m)
            _, r0 = path.residual(trial, shift)
            tol = path.tolerance(trial)
            goal = tol if m == 1.0 else max(tol, 1e-3 * r0)
            trial, k, res = path.newton(trial, goal, r0, shift, NEWTON_STEPS, dr_it + nit)
            nit += k
            if m == 1.0:  # the tolerance of the equilibrium reached, whether or not the start's was met
                # (the start's forces can be smaller than the equilibrium's: on the demo grid at
                # rtol = atol = 1e-10 Newton ends at 1.8e-7 N, under the equilibrium's 3.5e-7 N but not the
                # start's 1.0e-7 N, and the step went to dynamic relaxation)
                tol = path.tolerance(trial)
                if tol < res <= goal:
                    trial, k, res = path.newton(trial, tol, res, None, NEWTON_STEPS, dr_it + nit)
                    nit += k
                goal = tol
            if res <= goal:
                x, mu, dmu = trial, m, 2.0 * dmu
                continue
            dmu *= 0.25
            if dmu >= MIN_INCREMENT:
                continue
            # Newton cannot follow this step: dynamic relaxation takes it from its start, as in the
            # DR-first path (the increments Newton followed may lead elsewhere, e.g. a dome turned down), and
            # Newton polishes
            trial = path.place(x_start, step / steps)
            trial, it, rs, res, tol_dr, ok = path.dr(trial, path.dr_rtol, dr_it)
            dr_it += it
            resets += rs
            tol = path.tolerance(trial)
            trial, k, res = path.newton(trial, tol, res, None, 30, dr_it + nit)
            nit += k
            if res > tol:  # as the DR-first path: relax to the full tolerance, polish again
                trial, it, rs, res, tol_dr, ok = path.dr(trial, path.rtol, dr_it)
                dr_it += it
                resets += rs
                trial, k, res = path.newton(trial, tol, res, None, 30, dr_it + nit)
                nit += k
            if res > tol and step < steps:
                message = f"support step {step}/{steps} did not reach equilibrium"
            x, mu = trial, 1.0
    return x, dr_it, resets, nit, res, tol, message


def _scaled(R, k: float):
    """k R for the out-of-balance forces of either rod model ((n, 3) array, or a tuple of arrays)."""
    return tuple(k * r for r in R) if isinstance(R, tuple) else k * R


class _RodPath:
    """The 3-DOF rods as seen by :func:`_continuation` (states: (n, 3) positions)."""

    def __init__(self, sysm, fext, fixed, supports, sup0, targets, rtol, atol, max_iterations, safety, dr_rtol,
                 cb, solver):
        self.sysm, self.fext, self.fixed = sysm, fext, fixed
        self.supports, self.sup0, self.targets = supports, sup0, targets
        self.rtol, self.atol, self.max_iterations, self.safety = rtol, atol, max_iterations, safety
        self.dr_rtol, self.cb, self.solver = max(rtol, dr_rtol), cb, solver

    def place(self, x, fraction):
        x = x.copy()
        x[self.supports] = self.sup0 + (self.targets - self.sup0) * fraction
        return x

    def residual(self, x, shift=None):
        g, _, _ = self.sysm.gradient(x)
        R = self.fext - g if shift is None else self.fext - g - shift
        R[self.fixed] = 0.0
        return R, float(np.abs(R).max())

    def tolerance(self, x):
        _, N, kb = self.sysm.gradient(x)
        return max(self.rtol * _scale(self.sysm, x, self.fext, N, kb), self.atol)

    def newton(self, x, tol, res0, shift, max_it, it0):
        return _newton(self.sysm, x, self.fext, self.fixed, tol, res0, max_it=max_it, shift=shift,
                       solver=self.solver, cb=self.cb, it0=it0, patience=NEWTON_PATIENCE, chords=True)

    def dr(self, x, rtol, it0):
        return _dynamic_relaxation(self.sysm, x, self.fext, self.fixed, rtol, self.atol,
                                   max(self.max_iterations - it0, 1), self.safety, self.cb, it0)


def _result(model, sysm, x, fext, fixed, converged, message, iterations, res, tol, resets, nit, term,
            stab: Stability | None) -> ErectedShape:
    from gscad.analysis.section_frame import resolve, rod_resultants, section_axes

    E_el = model.n_elements
    g, N, kb = sysm.gradient(x)
    axial = np.zeros(E_el)
    axial[sysm.elem] = N
    sf = np.zeros((E_el, 2, 6))
    sf[sysm.elem] = resolve(section_axes(model, x)[sysm.elem], *rod_resultants(sysm, x))
    moment = np.hypot(sf[:, :, 4], sf[:, :, 5])
    A, inertia, _, v, _ = model.element_sections()
    stress = np.abs(axial) / A + moment.max(axis=1) * v / inertia
    active = np.zeros(E_el, dtype=bool)
    active[sysm.elem] = True
    allowable = model.material.allowable(term)  # type: ignore[arg-type]
    dev = np.linalg.norm(x - model.reference, axis=1)
    reactions = np.where(fixed, g - fext, 0.0) + sysm.spring_reactions(x)
    return ErectedShape(nodes=x, converged=bool(converged), message=message, iterations=int(iterations),
                        residual=float(res), tolerance=float(tol), resets=int(resets), newton_iterations=int(nit),
                        deviation=dev, axial_force=axial, moment=moment, stress=stress, allowable=float(allowable),
                        utilisation=stress / allowable, elements=model.elements.copy(),
                        element_member=model.element_member.copy(), active=active,
                        reactions=reactions, external_loads=fext.copy(), section_forces=sf,
                        stable=None if stab is None else stab.stable,
                        min_eigenvalue=None if stab is None else stab.min_eigenvalue,
                        eigenvalue_tolerance=None if stab is None else stab.tolerance)

