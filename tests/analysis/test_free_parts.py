"""Parts of the net the supports do not hold, found before the erection; where a frame mechanism is."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from gscad.analysis import frame as fr
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import relax
from gscad.errors import InputError
from gscad.materials import Material, Tube

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()


def _grid(extra=(), extra_supports=()):
    """4 x 4 bars on a shallow cap, border pinned, plus ``extra`` polylines (and their support points)."""
    s = np.linspace(0, 3, 4)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 1.0 - 0.1 * ((X - 1.5) ** 2 + (Y - 1.5) ** 2)], axis=-1)
    lines = [P[i] for i in range(4)] + [P[:, j] for j in range(4)] + list(extra)
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1], *extra_supports])
    names = [f"bar_{k}" for k in range(len(lines))]
    m = StructuralModel.from_members(lines, TUBE, MAT, supports=border)
    m.names = names
    return m


def test_a_floating_part_and_a_part_on_one_pin_are_found_with_where_they_are():
    floating = np.array([[6.0, 0, 1], [7, 0, 1], [8, 0, 1]]), np.array([[7.0, -1, 1], [7, 0, 1], [7, 1, 1]])
    pendulum = np.array([[10.0, 0, 0], [10, 0, 1], [10, 0, 2]])
    m = _grid(extra=[*floating, pendulum], extra_supports=[pendulum[:1]])
    parts = m.free_parts()
    assert len(parts) == 2
    a, b = sorted(parts, key=lambda p: p.centroid[0])
    # the cross of two bars: 5 nodes, no support, centroid = the mean of its nodes
    assert sorted(a.names) == ["bar_8", "bar_9"] and len(a.supports) == 0
    assert np.allclose(a.centroid, np.vstack(floating)[[0, 1, 2, 3, 5]].mean(axis=0))
    assert "hang free" in a.describe() and "(7.00, 0.00, 1.00) m" in a.describe()
    # the bar on one pin swings about it
    assert b.names == ["bar_10"] and len(b.supports) == 1 and "rigid body" in b.describe()
    with pytest.raises(InputError, match=re.escape("2 member(s) (bar_8, bar_9) near (7.00, 0.00, 1.00) m hang free")):
        relax(m)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        pr = m.pruned(free=True)
    assert any("pruned 2 part(s)" in str(x.message) and "(10.00, 0.00, 1.00) m" in str(x.message) for x in w)
    assert pr.names == [f"bar_{k}" for k in range(8)] and pr.free_parts() == []
    assert relax(pr, self_weight=True).converged


def test_held_parts_are_not_free():
    # a straight bar on two pins turns only about its own axis, which moves none of its nodes;
    # three pins not on a line hold a rigid body; a clamp alone holds it too
    bar = np.c_[np.linspace(0, 2, 5), np.zeros(5), np.zeros(5)]
    assert StructuralModel.from_members([bar], TUBE, MAT, supports="ends").free_parts() == []
    assert _grid().free_parts() == []
    cant = StructuralModel.from_members([bar], TUBE, MAT, supports=bar[:1], support_kind="clamped")
    assert cant.free_parts() == []
    # a bent bar on two pins can turn about the line through them
    bent = np.c_[np.linspace(0, 2, 5), np.zeros(5), [0, 0.3, 0.4, 0.3, 0]]
    (p,) = StructuralModel.from_members([bent], TUBE, MAT, supports="ends").free_parts()
    assert len(p.supports) == 2


def test_the_mechanism_message_says_where():
    # a stub pinned at one crossing of a held grid swings about it: the frame is singular, and the
    # message names the stub's free end (the node of the null vector that moves most) and its member
    s = np.linspace(0, 3, 4)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 1.0 - 0.1 * ((X - 1.5) ** 2 + (Y - 1.5) ** 2)], axis=-1)
    tip = P[1, 1] + [0.2, 0.3, 0.0]
    lines = [P[i] for i in range(4)] + [P[:, j] for j in range(4)] + [np.array([P[1, 1], tip])]
    braces = [np.array([P[i, j], P[i + 1, j + 1]]) for i in range(3) for j in range(3)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    m = StructuralModel.from_members(lines + braces, TUBE, MAT, supports=border,
                                     kinds=["bar"] * 9 + ["brace"] * 9)
    # found before any analysis: the stub hangs from the rest at one ball joint (a cut vertex of the
    # member-node graph), the crossing P[1, 1]
    (part,) = m.free_parts(include_bracing=True)
    pin = int(np.argmin(np.linalg.norm(m.nodes - P[1, 1], axis=1)))
    assert part.pin == pin and part.members.tolist() == [8] and np.allclose(part.centroid, tip)
    assert "single pinned node" in part.describe() and "(1.00, 1.00, 0.95) m" in part.describe()
    # the frame (which does not look for free parts) says where its mechanism is
    F = np.zeros((m.n_nodes, 3))
    F[:, 2] = -100.0
    with pytest.raises(InputError, match="mechanism") as exc:
        fr.linear(fr.build_frame(m), F)
    node = int(np.argmin(np.linalg.norm(m.nodes - tip, axis=1)))
    where = f"node {node} ({tip[0]:.2f}, {tip[1]:.2f}, {tip[2]:.2f}) m (members 8)"
    assert str(exc.value).split(": it moves most at ")[1].startswith(where)
