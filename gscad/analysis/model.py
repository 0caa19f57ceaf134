"""The structural model of a gridshell: nodes, continuous members, pinned crossings, supports.

A member is an ordered chain of node indices (a bar of the grid, a bracing member). Its elements are
the consecutive node pairs. Two members that share a node are *pinned* there (the swivel coupler):
each member keeps its own bending continuity, no moment passes from one member to the other. A member
whose first and last node are the same is a closed ring.

Units are SI: m, N, Pa. Array shapes are given in the docstrings (n nodes, e elements, m members,
s supports).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from gscad.analysis._free import FreePart
from gscad.analysis._util import merge_points, nearest_nodes, write_json_atomic
from gscad.errors import InputError
from gscad.materials import Material, Section, section_from_dict

__all__ = ["StructuralModel", "Support", "FreePart", "SUPPORT_KINDS", "restraint_code"]

SUPPORT_KINDS = ("pinned", "clamped")
_DOF_NAMES = ("x", "y", "z", "xx", "yy", "zz")


def restraint_code(kind: str) -> tuple[bool, bool, bool, bool, bool, bool]:
    """Restrained degrees of freedom (x, y, z, xx, yy, zz) of a support kind.

    ``kind`` is ``"pinned"`` (x y z), ``"clamped"`` (all six) or a GSA-style code made of
    ``x y z xx yy zz`` (e.g. ``"xyz"``, ``"xyzxx"``, ``"z"``), global axes.
    """
    if kind == "pinned":
        return (True, True, True, False, False, False)
    if kind in ("clamped", "fix"):
        return (True,) * 6
    text = kind.replace(" ", "")
    flags = [False] * 6
    pos = 0
    while pos < len(text):
        for k, name in ((3, "xx"), (4, "yy"), (5, "zz"), (0, "x"), (1, "y"), (2, "z")):
            if text.startswith(name, pos):
                flags[k] = True
                pos += len(name)
                break
        else:
            raise InputError(f"support kind {kind!r} must be 'pinned', 'clamped' or a code of x y z xx yy zz")
    return tuple(flags)  # type: ignore[return-value]


def _vec3(name: str, value, default=None) -> np.ndarray | None:
    if value is None:
        return default
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{name} must be 3 finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class Support:
    """A support as built: where it is and what it holds.

    Attributes:
        at: the supported node: its index in the model, or a point (3,) m (the nearest node, within
            1 mm; in ``from_members``, the polylines' points).
        holds: ``"pinned"`` (x y z), ``"clamped"`` (all six) or a restraint code (see restraint_code),
            global axes.
        target: (3,) m — where the support is moved to by the erection (default: where it is).
        tangent: (3,) — the bar direction held by a clamp, pointing along the bar away from the support
            (default: the direction of the first segment).
        normal: (3,) — the section's n axis held by a clamp (⟂ tangent; default: the net's normal, as the
            twisting rods start, turned onto the tangent). Only the twisting rods use it.
        rotations: (3,) rad — rotations imposed on the clamp frame (tangent t, normal n, g = t × n), as a
            tilt by the rotation vector r_n n + r_g g (which turns the tangent, at once), then a turn r_t
            about the tilted tangent (applied in the erection's steps, twisting rods only).
        springs: (3,) N/m — translational springs along global x y z. A spring > 0 holds its direction
            elastically (the energy k/2 (x - target)², anchored at the target, whatever ``holds`` says);
            0: rigid if ``holds`` holds it, else free.
        rotational_springs: (3,) N·m/rad — springs (k_t, k_n, k_g) about the clamp frame's (t, n, g) axes,
            in series with the bar (a clamp only: ``holds`` must hold the three rotations); 0: rigid. The
            3-DOF rods take k_n = k_g (they are isotropic) and ignore k_t; unequal bending springs need
            the twisting rods (``relax(torsion=None)`` picks them).

    The erection (both rod models), the GSA file and the linear frame take the restraints and the
    translational springs; the linear frame (gscad.analysis.frame) holds a clamp's three rotations rigidly,
    without its rotational springs.
    """

    at: int | Sequence[float]
    holds: str = "pinned"
    target: Sequence[float] | None = None
    tangent: Sequence[float] | None = None
    normal: Sequence[float] | None = None
    rotations: Sequence[float] = (0.0, 0.0, 0.0)
    springs: Sequence[float] = (0.0, 0.0, 0.0)
    rotational_springs: Sequence[float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        code = restraint_code(self.holds)
        if isinstance(self.at, (int, np.integer)):
            if int(self.at) < 0:
                raise InputError(f"Support.at {self.at} must be a node index >= 0 or a point")
            object.__setattr__(self, "at", int(self.at))
        else:
            object.__setattr__(self, "at", tuple(_vec3("Support.at", self.at).tolist()))
        for name in ("target", "tangent", "normal", "rotations", "springs", "rotational_springs"):
            v = _vec3(f"Support.{name}", getattr(self, name))
            if v is not None and name in ("springs", "rotational_springs") and np.any(v < 0):
                raise InputError(f"Support.{name} {v.tolist()} must be >= 0 (0: no spring)")
            if v is not None and name in ("tangent", "normal"):
                if not np.linalg.norm(v) > 0:
                    raise InputError(f"Support.{name} must not be the zero vector")
                v = v / np.linalg.norm(v)
            object.__setattr__(self, name, None if v is None else tuple(v.tolist()))
        clamp_only = (self.normal is not None or any(self.rotations) or any(self.rotational_springs))
        if clamp_only and not all(code[3:]):
            raise InputError(f"a support with a section normal, imposed rotations or rotational springs must "
                             f"hold the three rotations: give holds='clamped' (not {self.holds!r})")


def _array(name: str, value, shape_tail: tuple[int, ...], dtype=float) -> np.ndarray:
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim != 1 + len(shape_tail) or tuple(arr.shape[1:]) != shape_tail:
        raise InputError(f"{name} must have shape (k, {', '.join(map(str, shape_tail))}), got {arr.shape}")
    if dtype is float and not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or infinite values: remove them")
    return arr


@dataclass
class StructuralModel:
    """Bars, bracing, crossings and supports of a gridshell.

    Attributes:
        nodes: (n, 3) float, m — the geometry the model was built from (the compass mesh).
        members: list of (k,) int node chains, one per member (k >= 2).
        kinds: list of ``"bar"`` | ``"brace"``, one per member.
        families: (m,) int — grid family 0/1 of each bar, -1 for bracing and other members.
        section: cross-section of the bars.
        material: material of every member.
        supports: (s,) int — supported nodes.
        support_kinds: list of s kinds (``"pinned"``, ``"clamped"`` or a code, see restraint_code).
        support_targets: (s, 3) float, m — where the supports are held (the anchor points).
        support_tangents: (s, 3) float — bar direction imposed at a clamped support (NaN if pinned),
            pointing along the bar away from the support.
        rest_lengths: (e,) float, m — stress-free element lengths (from the flat grid), element order.
        reference: (n, 3) float, m — geometry to measure the erected shape against (defaults to nodes).
        crossings: (c,) int — nodes shared by two or more members (pins).
        eccentricity: distance between the axes of the two layers at a crossing, m (0 = same axis).
        brace_section: section of the bracing members (defaults to ``section``).
        panels: (p, 4) int — quadrilateral cells of the net (corner nodes in order), used to spread
            surface loads (snow, wind, cladding); empty when unknown. A triangle (the kept parts of the
            cells cut by the outline, between the last nodes and the supports) repeats its last
            corner: ``(a, b, c, c)``.
        names: one name per member (e.g. the grid's ``bar_i012_003``); None: ``member <k>``.
        support_normals: (s, 3) float — section n axis held at a clamp (⟂ its tangent; NaN: the default,
            the net's normal turned onto the tangent).
        support_rotations: (s, 3) float, rad — rotations imposed on the clamp frames about (t, n, g), see
            Support.rotations (default 0).
        support_springs: (s, 6) float — springs kx ky kz (N/m, global axes) and k_t k_n k_g (N·m/rad, the
            clamp frame), see Support (0: none; default 0).

    ``supports`` may also be given as a list of :class:`Support` (then leave support_kinds,
    support_targets, support_tangents and the three arrays above out, or None): they fill the arrays.
    """

    nodes: np.ndarray
    members: list[np.ndarray]
    kinds: list[str]
    families: np.ndarray
    section: Section
    material: Material
    supports: np.ndarray
    support_kinds: list[str] | None
    support_targets: np.ndarray | None
    support_tangents: np.ndarray | None
    rest_lengths: np.ndarray
    reference: np.ndarray
    crossings: np.ndarray
    eccentricity: float = 0.0
    brace_section: Section | None = None
    panels: np.ndarray | None = None
    names: list[str] | None = None
    support_normals: np.ndarray | None = None
    support_rotations: np.ndarray | None = None
    support_springs: np.ndarray | None = None
    elements: np.ndarray = field(init=False, repr=False)
    element_member: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.nodes = _array("nodes", self.nodes, (3,))
        n = len(self.nodes)
        self.members = [np.asarray(mb, dtype=np.int64) for mb in self.members]
        if not self.members:
            raise InputError("the model has no member: give at least one polyline")
        for k, mb in enumerate(self.members):
            if mb.ndim != 1 or len(mb) < 2:
                raise InputError(f"member {k} must chain at least 2 nodes")
            if mb.min() < 0 or mb.max() >= n:
                raise InputError(f"member {k} refers to a node outside 0..{n - 1}")
        if len(self.kinds) != len(self.members):
            raise InputError("kinds must give one kind per member")
        for kind in self.kinds:
            if kind not in ("bar", "brace"):
                raise InputError(f"member kind {kind!r} must be 'bar' or 'brace'")
        self.kinds = list(self.kinds)
        self.families = np.asarray(self.families, dtype=np.int64).reshape(len(self.members))
        if not isinstance(self.section, Section):
            raise InputError("section must be a gscad Tube or Rectangle")
        if self.brace_section is not None and not isinstance(self.brace_section, Section):
            raise InputError("brace_section must be a gscad Tube or Rectangle")
        if not isinstance(self.material, Material):
            raise InputError("material must be a gscad Material")
        if len(self.supports) and all(isinstance(sp, Support) for sp in self.supports):
            self._from_specs(list(self.supports))
        self.supports = np.asarray(self.supports, dtype=np.int64).reshape(-1)
        s = len(self.supports)
        if s and (self.supports.min() < 0 or self.supports.max() >= n):
            raise InputError("a support refers to a node that does not exist")
        if len(np.unique(self.supports)) != s:
            raise InputError("a node is supported twice: give each support once")
        if len(self.support_kinds) != s:
            raise InputError("support_kinds must give one kind per support")
        self.support_kinds = list(self.support_kinds)
        for kind in self.support_kinds:
            restraint_code(kind)
        self.support_targets = np.asarray(self.support_targets, dtype=float).reshape(s, 3)
        if not np.all(np.isfinite(self.support_targets)):
            raise InputError("support_targets contains NaN: give a point for every support")
        self.support_tangents = np.asarray(self.support_tangents, dtype=float).reshape(s, 3)
        self._check_support_frames()
        self.reference = _array("reference", self.reference, (3,))
        if self.reference.shape != self.nodes.shape:
            raise InputError("reference must have the same shape as nodes")
        self.crossings = np.asarray(self.crossings, dtype=np.int64).reshape(-1)
        self.eccentricity = float(self.eccentricity)
        if not math.isfinite(self.eccentricity) or self.eccentricity < 0:
            raise InputError(f"eccentricity {self.eccentricity:g} m must be >= 0")
        self.panels = (np.zeros((0, 4), dtype=np.int64) if self.panels is None
                       else np.asarray(self.panels, dtype=np.int64).reshape(-1, 4))
        if len(self.panels) and (self.panels.min() < 0 or self.panels.max() >= n):
            raise InputError("a panel refers to a node that does not exist")
        if self.names is not None:
            self.names = [str(nm) for nm in self.names]
            if len(self.names) != len(self.members):
                raise InputError(f"names must give one name per member ({len(self.members)})")
        p = np.concatenate([mb[:-1] for mb in self.members])
        q = np.concatenate([mb[1:] for mb in self.members])
        self.elements = np.stack([p, q], axis=1)
        self.element_member = np.concatenate(
            [np.full(len(mb) - 1, k, dtype=np.int64) for k, mb in enumerate(self.members)])
        self.rest_lengths = np.asarray(self.rest_lengths, dtype=float).reshape(-1)
        if len(self.rest_lengths) != len(self.elements):
            raise InputError(f"rest_lengths must give one length per element ({len(self.elements)})")
        if np.any(p == q):
            raise InputError("an element joins a node to itself: remove repeated points from the polylines")
        if not np.all(np.isfinite(self.rest_lengths)) or np.any(self.rest_lengths <= 0):
            raise InputError("every rest length must be > 0: remove zero-length segments from the polylines")

    def _from_specs(self, specs: list[Support]) -> None:
        """Fill supports and the support arrays from Support objects."""
        if any(getattr(self, nm) is not None for nm in ("support_kinds", "support_targets", "support_tangents",
                                                         "support_normals", "support_rotations", "support_springs")):
            raise InputError("give supports as a list of Support or as arrays (support_kinds, support_targets, "
                             "...), not both")
        nodes = np.asarray(self.nodes, dtype=float).reshape(-1, 3)
        idx = []
        for sp in specs:
            if isinstance(sp.at, (int, np.integer)):
                idx.append(int(sp.at))
            else:
                idx.append(int(nearest_nodes(nodes, np.asarray(sp.at).reshape(1, 3), 1e-3, "support")[0]))
        nan = np.full(3, np.nan)
        self.supports = np.array(idx, dtype=np.int64)
        self.support_kinds = [sp.holds for sp in specs]
        self.support_targets = np.array([nodes[i] if sp.target is None else sp.target for i, sp in zip(idx, specs)],
                                        dtype=float).reshape(-1, 3)
        self.support_tangents = np.array([nan if sp.tangent is None else sp.tangent for sp in specs]).reshape(-1, 3)
        self.support_normals = np.array([nan if sp.normal is None else sp.normal for sp in specs]).reshape(-1, 3)
        self.support_rotations = np.array([sp.rotations for sp in specs], dtype=float).reshape(-1, 3)
        self.support_springs = np.array([np.r_[sp.springs, sp.rotational_springs] for sp in specs],
                                        dtype=float).reshape(-1, 6)

    def _check_support_frames(self) -> None:
        """Validate support_normals / support_rotations / support_springs (defaults where None)."""
        s = len(self.supports)
        self.support_normals = (np.full((s, 3), np.nan) if self.support_normals is None
                                else np.asarray(self.support_normals, dtype=float).reshape(s, 3))
        self.support_rotations = (np.zeros((s, 3)) if self.support_rotations is None
                                  else np.asarray(self.support_rotations, dtype=float).reshape(s, 3))
        self.support_springs = (np.zeros((s, 6)) if self.support_springs is None
                                else np.asarray(self.support_springs, dtype=float).reshape(s, 6))
        if not (np.all(np.isfinite(self.support_rotations)) and np.all(np.isfinite(self.support_springs))):
            raise InputError("support_rotations and support_springs must be finite")
        if np.any(self.support_springs < 0):
            raise InputError("support_springs must be >= 0 (0: no spring)")
        has_n = np.all(np.isfinite(self.support_normals), axis=1)
        framed = has_n | np.any(self.support_rotations != 0, axis=1) | np.any(self.support_springs[:, 3:] > 0, axis=1)
        for k in np.flatnonzero(framed):
            where = f"support {k} (node {int(self.supports[k])})"
            if not all(restraint_code(self.support_kinds[k])[3:]):
                raise InputError(f"{where}: a section normal, imposed rotations or rotational springs need a "
                                 f"clamp: give kind 'clamped' (not {self.support_kinds[k]!r})")
            t = self.support_tangents[k]
            if has_n[k] and np.all(np.isfinite(t)):
                nv = self.support_normals[k]
                if abs(float(nv @ t)) > 1e-6 * np.linalg.norm(nv) * np.linalg.norm(t):
                    raise InputError(f"{where}: the section normal {nv.round(6).tolist()} is not perpendicular to "
                                     f"the tangent {t.round(6).tolist()}: give a normal ⟂ the tangent")

    def support_spec(self, s: int) -> Support:
        """Support s as a :class:`Support` (node index, what it holds, its frame and springs)."""
        def opt(v):
            return tuple(v.tolist()) if np.all(np.isfinite(v)) else None

        return Support(at=int(self.supports[s]), holds=self.support_kinds[s],
                       target=tuple(self.support_targets[s].tolist()), tangent=opt(self.support_tangents[s]),
                       normal=opt(self.support_normals[s]), rotations=tuple(self.support_rotations[s].tolist()),
                       springs=tuple(self.support_springs[s, :3].tolist()),
                       rotational_springs=tuple(self.support_springs[s, 3:].tolist()))

    # ------------------------------------------------------------------ derived data
    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_elements(self) -> int:
        return len(self.elements)

    def member_section(self, k: int) -> Section:
        """Section of member k."""
        if self.kinds[k] == "brace" and self.brace_section is not None:
            return self.brace_section
        return self.section

    def element_sections(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per element (e,) arrays: A (m²), I (m⁴, smaller moment), J (m⁴), v (m), member index."""
        secs = [self.member_section(k) for k in range(len(self.members))]
        em = self.element_member
        A = np.array([s.A for s in secs])[em]
        inertia = np.array([s.I for s in secs])[em]
        J = np.array([s.J for s in secs])[em]
        v = np.array([max(s.v_n, s.v_g) for s in secs])[em]
        return A, inertia, J, v, em

    def closed(self, k: int) -> bool:
        """True if member k is a closed ring (its first and last node are the same)."""
        mb = self.members[k]
        return len(mb) > 2 and mb[0] == mb[-1]

    def restraints(self) -> np.ndarray:
        """(n, 6) bool held degrees of freedom (x, y, z, xx, yy, zz) of every node, rigidly (the support's
        code) or by a spring (support_springs)."""
        out = self.rigid_restraints()
        out[self.supports, :3] |= self.support_springs[:, :3] > 0
        return out

    def rigid_restraints(self) -> np.ndarray:
        """(n, 6) bool rigidly held degrees of freedom: the support codes, less the translations held by a
        spring. (A rotational spring acts in series with a clamp's held rotations: see Support.)"""
        self._sync_support_arrays()
        out = np.zeros((self.n_nodes, 6), dtype=bool)
        for node, kind in zip(self.supports, self.support_kinds):
            out[node] = restraint_code(kind)
        out[self.supports, :3] &= ~(self.support_springs[:, :3] > 0)
        return out

    def _sync_support_arrays(self) -> None:
        """After ``supports`` was changed in place: support_normals / rotations / springs back to one row
        per support (their defaults), or InputError if they held values for the old supports."""
        s = len(self.supports)
        for name, cols, default in (("support_normals", 3, np.nan), ("support_rotations", 3, 0.0),
                                    ("support_springs", 6, 0.0)):
            arr = getattr(self, name)
            if arr is not None and arr.shape == (s, cols):
                continue
            if arr is not None and not (np.all(np.isnan(arr)) if default != default else not np.any(arr)):
                raise InputError(f"{name} has {len(arr)} rows for {s} supports: set it again after changing "
                                 "the supports")
            setattr(self, name, np.full((s, cols), default))

    def span(self) -> float:
        """Largest horizontal extent of the nodes, m."""
        xy = self.nodes[:, :2]
        return float(np.max(xy.max(axis=0) - xy.min(axis=0)))

    def require_supports(self) -> None:
        """Raise InputError if the model cannot carry loads (no support)."""
        if len(self.supports) == 0:
            raise InputError("the model has no support: give supports (points or 'ends') before applying loads")

    def member_name(self, k: int) -> str:
        """Name of member k (``names[k]``, or ``member <k>``)."""
        return self.names[k] if self.names is not None else f"member {k}"

    def free_parts(self, include_bracing: bool = False) -> list[FreePart]:
        """The parts that the supports do not hold, before any erection: connected parts (members linked
        through shared nodes) with no support or with supports that leave them a rigid-body motion that
        moves their nodes (one pin: they swing; pins on one line: they turn about it), and parts hanging
        from the rest at a single ball-joint node (:mod:`gscad.analysis._free`), from the model geometry
        and the supports' restraint codes. ``include_bracing``: link the parts through the bracing too
        (False: the erection, where the bracing is not fitted yet). A model without any support: [].
        """
        from gscad.analysis._free import free_parts

        return free_parts(self, include_bracing)

    def require_held(self, include_bracing: bool = False) -> None:
        """Raise InputError naming the parts the supports do not hold (see free_parts)."""
        parts = self.free_parts(include_bracing)
        if parts:
            more = f"; and {len(parts) - 3} more part(s)" if len(parts) > 3 else ""
            raise InputError("; ".join(p.describe() for p in parts[:3]) + more + ": connect them to a support "
                             "or prune them (model.pruned(free=True)) before the erection")

    def pruned(self, corners: bool = False, free: bool = False) -> "StructuralModel":
        """Copy without the dangling parts: bar ends beyond their last crossing or support (free cantilevers)
        and members held by fewer than two such nodes, repeated until nothing changes.

        A compass grid trimmed by a cutting surface keeps bar ends that stop at a missing node ("free"
        ends); they carry nothing but make floppy corners that govern deflection and buckling.
        ``corners=True`` also drops the L corners: a crossing where every member ends (and that is not
        a support) holds no member, so the end segments that meet there go (a pinned knee of two bar
        ends is a near-mechanism at the edge of a trimmed grid). ``free=True`` first drops the parts the
        supports do not hold during the erection (free_parts(), bracing not fitted), with a warning that
        says how many members and where.
        """
        from gscad.analysis._util import prune_model

        return prune_model(self, corners=corners, free=free)

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_members(
        cls,
        polylines: Sequence[np.ndarray],
        section: Section,
        material: Material,
        supports: str | np.ndarray | Sequence[Support] | None = "ends",
        crossings: str | np.ndarray | None = "auto",
        *,
        support_kind: str = "pinned",
        support_targets: np.ndarray | None = None,
        rest_lengths: Sequence[np.ndarray] | None = None,
        kinds: Sequence[str] | None = None,
        families: Sequence[int] | None = None,
        subdivide: int = 1,
        tol: float = 1e-6,
        eccentricity: float = 0.0,
        brace_section: Section | None = None,
    ) -> "StructuralModel":
        """Model of any network of bars given as polylines.

        Args:
            polylines: list of (k, 3) float point chains, m. Points shared by two polylines (within
                ``tol``) become one node: a pinned crossing. A polyline that ends where it starts is a ring.
            section, material: the bars' cross-section and material.
            supports: ``"ends"`` (every polyline end that no other polyline touches), an (s, 3) array of
                points (each must be a node, within ``max(tol, 1e-3 m)``), a list of :class:`Support` (``at``
                a point; ``support_kind`` and ``support_targets`` are then theirs), or None (no support).
                A clamp without a given tangent takes its first segment's direction.
            crossings: ``"auto"`` (shared points) or an (c, 3) array of points that must all be shared nodes.
            support_kind: ``"pinned"`` (default), ``"clamped"`` or a restraint code (see restraint_code).
            support_targets: (s, 3) float, where the supports are moved to (default: where they are).
            rest_lengths: per polyline (k-1,) stress-free segment lengths (default: the polyline's own).
            kinds: per polyline ``"bar"`` | ``"brace"`` (default bars).
            families: per polyline grid family (default -1).
            subdivide: number of elements per polyline segment (>= 1), nodes added on the chord.
            tol: distance under which two points are the same node, m.
            eccentricity: axis-to-axis distance of the layers at crossings, m (frame and GSA models).
            brace_section: section of the bracing members.
        """
        if len(polylines) == 0:
            raise InputError("polylines is empty: give at least one (k, 3) polyline")
        subdivide = int(subdivide)
        if subdivide < 1:
            raise InputError(f"subdivide {subdivide} must be >= 1")
        tol = float(tol)
        if not tol > 0:
            raise InputError(f"tol {tol:g} m must be > 0")
        chains, lengths = [], []
        for k, pl in enumerate(polylines):
            pts = _array(f"polyline {k}", pl, (3,))
            if len(pts) < 2:
                raise InputError(f"polyline {k} has {len(pts)} point(s): a member needs at least 2")
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            if np.any(seg <= tol):
                raise InputError(f"polyline {k} has a zero-length segment: remove repeated points")
            rl = seg if rest_lengths is None else np.asarray(rest_lengths[k], dtype=float).reshape(-1)
            if len(rl) != len(seg):
                raise InputError(f"rest_lengths[{k}] must give {len(seg)} lengths")
            if subdivide > 1:
                t = np.arange(subdivide) / subdivide
                fine = pts[:-1, None, :] + t[None, :, None] * np.diff(pts, axis=0)[:, None, :]
                pts = np.vstack([fine.reshape(-1, 3), pts[-1:]])
                rl = np.repeat(rl / subdivide, subdivide)
            chains.append(pts)
            lengths.append(rl)
        allpts = np.vstack(chains)
        node_of = merge_points(allpts, tol)
        uniq, inverse = np.unique(node_of, return_inverse=True)
        first = np.zeros(len(uniq), dtype=np.int64)
        first[inverse[::-1]] = np.arange(len(allpts))[::-1]
        nodes = allpts[first]
        members, start = [], 0
        for pts in chains:
            members.append(inverse[start:start + len(pts)].astype(np.int64))
            start += len(pts)
        # which members touch each node
        touch = np.zeros(len(nodes), dtype=np.int64)
        for mb in members:
            touch[np.unique(mb)] += 1
        for k, mb in enumerate(members):
            inner = mb[1:-1] if mb[0] != mb[-1] else mb[1:]
            if len(np.unique(inner)) != len(inner) or (mb[0] == mb[-1] and len(mb) < 4):
                raise InputError(f"polyline {k} passes twice through the same point: split it in two members")
        cross_nodes = np.flatnonzero(touch >= 2)
        if crossings is not None and not isinstance(crossings, str):
            cp = _array("crossings", crossings, (3,))
            idx = nearest_nodes(nodes, cp, max(tol, 1e-3), "crossing")
            missing = [i for i in idx if touch[i] < 2]
            if missing:
                raise InputError(f"crossing point {nodes[missing[0]].round(4).tolist()} is on one member only")
        elif crossings not in ("auto", None):
            raise InputError(f"crossings {crossings!r} must be 'auto' or an array of points")
        specs = None
        if isinstance(supports, str):
            if supports != "ends":
                raise InputError(f"supports {supports!r} must be 'ends', an (s, 3) array of points, a list of "
                                 "Support or None")
            ends = []
            for mb in members:
                if mb[0] == mb[-1]:
                    continue
                ends += [e for e in (mb[0], mb[-1]) if touch[e] == 1]
            sup = np.array(sorted(set(ends)), dtype=np.int64)
        elif supports is None:
            sup = np.zeros(0, dtype=np.int64)
        elif len(supports) and all(isinstance(spec, Support) for spec in supports):
            specs = list(supports)
            if support_targets is not None:
                raise InputError("give the targets in the Support objects (Support.target), not support_targets")
            if any(isinstance(spec.at, (int, np.integer)) for spec in specs):
                raise InputError("from_members: give Support.at as a point (3,) on a polyline, not a node index")
            sup = nearest_nodes(nodes, np.array([spec.at for spec in specs]), max(tol, 1e-3), "support")
        else:
            sp = _array("supports", supports, (3,))
            sup = nearest_nodes(nodes, sp, max(tol, 1e-3), "support")
            if support_targets is None:
                sup = np.unique(sup)  # two bar ends may share an anchor
        if specs is not None:
            kinds_s = [spec.holds for spec in specs]
            targets = np.array([nodes[i] if spec.target is None else spec.target for i, spec in zip(sup, specs)],
                               dtype=float).reshape(-1, 3)
        else:
            restraint_code(support_kind)
            kinds_s = [support_kind] * len(sup)
            targets = (nodes[sup].copy() if support_targets is None
                       else _array("support_targets", support_targets, (3,)))
        if len(targets) != len(sup):
            raise InputError(f"support_targets must give {len(sup)} points, one per support")
        tangents = np.full((len(sup), 3), np.nan)
        for s, node in enumerate(sup):
            if specs is not None and specs[s].tangent is not None:
                tangents[s] = specs[s].tangent
                continue
            if kinds_s[s] == "pinned":
                continue
            for mb in members:
                if mb[0] == node and mb[-1] != node:
                    d = nodes[mb[1]] - nodes[mb[0]]
                elif mb[-1] == node and mb[0] != node:
                    d = nodes[mb[-2]] - nodes[mb[-1]]
                else:
                    continue
                tangents[s] = d / np.linalg.norm(d)
                break
        frames = {}
        if specs is not None:
            frames = dict(
                support_normals=np.array([np.full(3, np.nan) if sp_.normal is None else sp_.normal
                                          for sp_ in specs]).reshape(-1, 3),
                support_rotations=np.array([sp_.rotations for sp_ in specs], dtype=float).reshape(-1, 3),
                support_springs=np.array([np.r_[sp_.springs, sp_.rotational_springs] for sp_ in specs],
                                         dtype=float).reshape(-1, 6))
        nm = len(members)
        kinds = ["bar"] * nm if kinds is None else list(kinds)
        fam = np.full(nm, -1) if families is None else np.asarray(families)
        return cls(nodes=nodes, members=members, kinds=kinds, families=fam, section=section, material=material,
                   supports=sup, support_kinds=kinds_s, support_targets=targets,
                   support_tangents=tangents, rest_lengths=np.concatenate(lengths), reference=nodes.copy(),
                   crossings=cross_nodes, eccentricity=eccentricity, brace_section=brace_section, **frames)

    @classmethod
    def from_grid(
        cls,
        trimmed,
        section: Section,
        material: Material,
        bracing: Sequence[np.ndarray] | None = None,
        eccentricity: float = 0.0,
        *,
        support_kind: str = "pinned",
        subdivide: int = 1,
        brace_section: Section | None = None,
        tol: float = 1e-6,
        cut_cells: bool = True,
        snap: float = 0.0,
    ) -> "StructuralModel":
        """Model of a trimmed compass grid (gscad.compass.TrimmedGrid).

        Every bar becomes a member (its ``points`` polyline, exact cut ends included); bar ends of kind
        ``"support"`` are supported; crossings are the nodes shared by the two families. The rest
        lengths are the segment lengths of the bars (for a compass net they equal the flat grid's).

        Args:
            trimmed: a TrimmedGrid (anything with ``bars`` whose items have ``points`` (m, 3),
                ``family``, ``start_kind`` and ``end_kind``).
            bracing: list of (k, 3) polylines between grid nodes (members of kind ``"brace"``).
            eccentricity: layer axis-to-axis distance at the couplers, m.
            cut_cells: also cover the cut cells between the last kept nodes and the supports with
                panels (triangles), so that surface loads reach the whole kept surface up to the
                support outline (see ``panels``).
            snap: cut end segments shorter than this (m) are dropped and the bar is supported at its
                last kept node instead (e.g. 0.1 x pitch): a few-centimetre stub between a crossing and
                its anchor locks the crossing to the ground and takes huge axial forces at erection.
        """
        bars = list(getattr(trimmed, "bars", []))
        if not bars:
            raise InputError("the trimmed grid has no bar: trim a grid that covers the cutting outline")
        polylines, fams, kinds, sup_pts, names = [], [], [], [], []
        for bar in bars:
            pts = np.asarray(bar.points, dtype=float).reshape(-1, 3)
            if len(pts) > 1:  # a cut that falls on a kept node repeats it: drop the zero-length segment
                pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > tol]]
            start_sup = getattr(bar, "start_kind", "free") == "support"
            end_sup = getattr(bar, "end_kind", "free") == "support"
            if snap > 0 and len(pts) > 2 and start_sup and np.linalg.norm(pts[1] - pts[0]) < snap:
                pts = pts[1:]
            if snap > 0 and len(pts) > 2 and end_sup and np.linalg.norm(pts[-1] - pts[-2]) < snap:
                pts = pts[:-1]
            if len(pts) < 2:
                continue  # a single-node stub carries nothing
            polylines.append(pts)
            fams.append(int(bar.family))
            kinds.append("bar")
            names.append(str(getattr(bar, "name", f"bar {len(names)}")))
            if start_sup:
                sup_pts.append(pts[0])
            if end_sup:
                sup_pts.append(pts[-1])
        for k, br in enumerate(bracing or []):
            polylines.append(np.asarray(br, dtype=float))
            fams.append(-1)
            kinds.append("brace")
            names.append(f"brace {k}")
        supports = np.array(sup_pts).reshape(-1, 3) if sup_pts else None
        model = cls.from_members(polylines, section, material, supports=supports, crossings="auto",
                                 support_kind=support_kind, kinds=kinds, families=fams, subdivide=subdivide,
                                 tol=tol, eccentricity=eccentricity, brace_section=brace_section)
        model.names = names
        grid_nodes = np.asarray(getattr(trimmed, "nodes", np.zeros((0, 0, 3))), dtype=float)
        if grid_nodes.ndim == 3 and grid_nodes.size:
            v = np.isfinite(grid_nodes[..., 0])
            ok = v[:-1, :-1] & v[1:, :-1] & v[1:, 1:] & v[:-1, 1:]
            i, j = np.nonzero(ok)
            if len(i):
                from scipy.spatial import cKDTree

                corners = np.stack([grid_nodes[i, j], grid_nodes[i + 1, j], grid_nodes[i + 1, j + 1],
                                    grid_nodes[i, j + 1]], axis=1)
                dist, idx = cKDTree(model.nodes).query(corners.reshape(-1, 3))
                idx = idx.reshape(-1, 4)
                good = (dist.reshape(-1, 4) <= max(tol, 1e-6)).all(axis=1)
                model.panels = idx[good].astype(np.int64)
            if cut_cells:
                from gscad.analysis._util import partial_cells

                tri = partial_cells(trimmed, model.nodes, max(tol, 1e-6))
                model.panels = np.vstack([model.panels.reshape(-1, 4), tri]).astype(np.int64)
        return model

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict:
        return {
            "format": "gscad.structural_model/1",
            "type": "StructuralModel",
            "nodes": self.nodes.tolist(),
            "members": [mb.tolist() for mb in self.members],
            "kinds": list(self.kinds),
            "families": self.families.tolist(),
            "section": self.section.to_dict(),
            "brace_section": None if self.brace_section is None else self.brace_section.to_dict(),
            "material": self.material.to_dict(),
            "supports": self.supports.tolist(),
            "support_kinds": list(self.support_kinds),
            "support_targets": self.support_targets.tolist(),
            "support_tangents": [[None if not math.isfinite(c) else c for c in row]
                                 for row in self.support_tangents.tolist()],
            "support_normals": [[None if not math.isfinite(c) else c for c in row]
                                for row in self.support_normals.tolist()],
            "support_rotations": self.support_rotations.tolist(),
            "support_springs": self.support_springs.tolist(),
            "rest_lengths": self.rest_lengths.tolist(),
            "reference": self.reference.tolist(),
            "crossings": self.crossings.tolist(),
            "eccentricity": self.eccentricity,
            "panels": self.panels.tolist(),
            "names": self.names,
        }

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "") -> "StructuralModel":
        """From ``to_dict()`` output, validated against ``gscad._schema.STRUCTURAL_MODEL`` (InputError naming
        ``where``, the file, and the field; dicts written before the ``format`` key load too)."""
        from gscad import _schema

        where = where or "structural model"
        _schema.check(data, _schema.STRUCTURAL_MODEL, where)
        try:
            tang = np.array([[np.nan if c is None else c for c in row] for row in data["support_tangents"]],
                            dtype=float).reshape(-1, 3)
            normals = data.get("support_normals")
            if normals is not None:
                normals = np.array([[np.nan if c is None else c for c in row] for row in normals],
                                   dtype=float).reshape(-1, 3)
            rots, springs = data.get("support_rotations"), data.get("support_springs")
            bs = data.get("brace_section")
            return cls(
                nodes=np.array(data["nodes"], dtype=float).reshape(-1, 3),
                members=[np.array(mb, dtype=np.int64) for mb in data["members"]],
                kinds=data["kinds"], families=np.array(data["families"], dtype=np.int64),
                section=section_from_dict(data["section"]), material=Material.from_dict(data["material"]),
                supports=np.array(data["supports"], dtype=np.int64), support_kinds=data["support_kinds"],
                support_targets=np.array(data["support_targets"], dtype=float).reshape(-1, 3),
                support_tangents=tang, rest_lengths=np.array(data["rest_lengths"], dtype=float),
                reference=np.array(data["reference"], dtype=float).reshape(-1, 3),
                crossings=np.array(data["crossings"], dtype=np.int64),
                eccentricity=float(data.get("eccentricity", 0.0)),
                brace_section=None if bs is None else section_from_dict(bs),
                panels=np.array(data.get("panels", []), dtype=np.int64).reshape(-1, 4),
                names=data.get("names"), support_normals=normals,
                support_rotations=None if rots is None else np.array(rots, dtype=float).reshape(-1, 3),
                support_springs=None if springs is None else np.array(springs, dtype=float).reshape(-1, 6),
            )
        except InputError as exc:
            raise _schema.fail(where, str(exc)) from None
        except (KeyError, TypeError, ValueError) as exc:
            raise _schema.fail(where, f"not a StructuralModel ({type(exc).__name__}: {exc})") from None

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON (atomically)."""
        return write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> "StructuralModel":
        """Read a model written by ``save`` (InputError naming the file and the field if it is not one)."""
        from gscad import _schema

        data, where = _schema.read(path)
        return cls.from_dict(data, where=where)
