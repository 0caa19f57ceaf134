"""Figures of a guide search: the trials (coverage against largest stress, like the paper's Fig. 21)
and the best net with its guides (plan view). matplotlib ``Figure`` objects, no pyplot state."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gscad.errors import InputError

__all__ = ["plot_trials", "plot_best", "save_figure", "structural_marks"]


def _figure(ax, size=(7.0, 5.0)):
    if ax is not None:
        return ax.figure, ax
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def plot_trials(result, ax: Any = None, *, allowable: float | None = None, used: int | None = None,
                why: str | None = None, candidates: Sequence[int] = ()):
    """Every trial as a point: coverage of the target (%) against the largest bar stress (MPa).

    Feasible trials (coverage >= coverage_min and shear within the locking limit) are filled, the
    others hollow; the search's best trial is starred. The vertical line is coverage_min; the horizontal
    one the allowable stress (``allowable`` Pa, default from the search's material and term).

    used: the trial whose guides the design uses, when it is not the search's best (e.g. after the
    structural re-ranking of ``search.structural``): marked apart, with ``why`` in the legend and the
    title ("used: trial 218 (largest structural margin of the 6 best)"). candidates: the trials that
    were compared to choose it (outlined squares). Returns the matplotlib Figure.
    """
    t = result.table
    if result.nfev == 0:
        raise InputError("the search has no trials to plot")
    fig, ax = _figure(ax)
    cov = 100.0 * np.asarray(t["coverage"], float)
    sig = np.asarray(t["max_stress"], float) / 1e6
    feas = np.asarray(t["feasible"], bool)
    err = np.array([s.startswith("error") for s in t["status"]])
    ok = ~err
    ax.scatter(cov[ok & ~feas], sig[ok & ~feas], s=14, facecolors="none", edgecolors="0.45", linewidths=0.7,
               label=f"infeasible ({int((ok & ~feas).sum())})")
    if feas.any():
        ax.scatter(cov[feas], sig[feas], s=18, c="tab:green", edgecolors="darkgreen", linewidths=0.5,
                   label=f"feasible ({int(feas.sum())})")
    best = None if result.x is None else int(result.x["trial"])
    marked = used is not None  # a caller that says which trial it uses
    used = best if used is None else int(used)
    for k in (used, *candidates):
        if k is not None and not 0 <= int(k) < result.nfev:
            raise InputError(f"trial {k} is not in the search's table (trials 0 to {result.nfev - 1})")
    cand = sorted({int(k) for k in candidates} - {best, used})
    if cand:
        ax.scatter(cov[cand], sig[cand], s=70, marker="s", facecolors="none", edgecolors="tab:purple",
                   linewidths=1.0, zorder=4, label=f"also checked ({len(cand)})")
    reason = f" ({why})" if why else ""
    if best is not None:
        obj = result.settings.get("objective")
        lowest = f": lowest {obj}" if isinstance(obj, str) else ""
        label = (f"best (trial {best}{lowest})" if not marked else
                 f"search's best and used (trial {best}){reason}" if used == best else
                 f"search's best (trial {best}{lowest})")
        ax.scatter([cov[best]], [sig[best]], s=160, marker="*", c="tab:red", edgecolors="k", linewidths=0.6,
                   zorder=5, label=label)
    if used is not None and used != best:
        ax.scatter([cov[used]], [sig[used]], s=120, marker="D", c="tab:blue", edgecolors="k", linewidths=0.6,
                   zorder=6, label=f"used: trial {used}{reason}")
    cmin = result.settings.get("coverage_min")
    if cmin is not None:
        ax.axvline(100.0 * cmin, color="tab:blue", lw=0.8, ls="--", label=f"coverage {100 * cmin:.1f} %")
    if allowable is None:
        try:
            from gscad.materials import Material

            mat = Material.from_dict(result.settings["material"])
            allowable = mat.allowable(result.settings.get("term", "long"))
        except (KeyError, TypeError, ValueError):
            allowable = None
    if allowable:
        ax.axhline(allowable / 1e6, color="tab:orange", lw=0.8, ls="--",
                   label=f"allowable {allowable / 1e6:.0f} MPa")
    ax.set_xlabel("coverage of the target (%)")
    ax.set_ylabel("largest bar stress (MPa)")
    title = f"guide search: {result.nfev} trials (Fig. 21)"
    if used is not None and used != best:
        title += f"\nthe design uses trial {used}, not the search's best {best}" + (f": {why}" if why else "")
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def structural_marks(choice: Sequence[dict] | None) -> dict:
    """plot_trials keywords (used, why, candidates) from a design's structural re-ranking
    (``Design.structural_choice``: the kept candidate first, each a dict with "trial"); {} without one.

        plot_trials(design.search, **structural_marks(design.structural_choice))
    """
    if not choice:
        return {}
    trials = [int(c["trial"]) for c in choice]
    n = len(trials)
    why = "largest structural margin of the best" if n == 1 else f"largest structural margin of the {n} best"
    return {"used": trials[0], "why": why, "candidates": trials}


def plot_best(result, ax: Any = None, *, samples: int = 120, view: str = "plan"):
    """The best net in plan (x, y): bars of both families (the trimmed bars over the grey net when the
    result has a TrimmedGrid, with its supports), the guides in red, the origin O, the target samples
    left uncovered.

    view: "plan" (this module's top view) or "3d" (``gscad.compass.plots.plot_mesh_3d`` of the trimmed
    net, or of the net). Returns the matplotlib Figure."""
    grid = result.grid
    if grid is None:
        raise InputError("the search result has no grid to plot")
    if view not in ("plan", "3d"):
        raise InputError(f"view {view!r} must be 'plan' or '3d'")
    if view == "3d":
        from gscad.compass import plots

        obj = result.trimmed if getattr(result, "trimmed", None) is not None else grid
        b = result.best or {}
        title = "best net" if b.get("coverage") is None else \
            f"best net: coverage {100 * b['coverage']:.2f} %, max utilisation {b['max_utilisation']:.2f}"
        return plots.plot_mesh_3d(obj, ax=ax, title=title)
    fig, ax = _figure(ax, (7.0, 6.0))
    X = grid.nodes
    V = grid.valid
    trimmed = getattr(result, "trimmed", None)
    for fam, color in ((0, "tab:blue"), (1, "tab:green")):
        Xa, Va = (X, V) if fam == 0 else (X.transpose(1, 0, 2), V.T)
        for line, ok in zip(Xa.transpose(1, 0, 2), Va.T):
            p = np.where(ok[:, None], line, np.nan)
            ax.plot(p[:, 0], p[:, 1], color="0.8" if trimmed is not None else color, lw=0.5)
        if trimmed is not None:  # the kept bars over the whole (grey) net
            for bar in trimmed.bars:
                if bar.family == fam and len(bar.points) >= 2:
                    ax.plot(bar.points[:, 0], bar.points[:, 1], color=color, lw=0.7)
    unc = np.asarray(getattr(result, "uncovered", np.zeros((0, 3))), float).reshape(-1, 3)
    if len(unc):
        ax.plot(unc[:, 0], unc[:, 1], "x", color="tab:purple", ms=3, mew=0.6,
                label=f"not covered ({len(unc)} samples)")
    if trimmed is not None and len(getattr(trimmed, "supports", ())):
        s = np.asarray(trimmed.supports)
        ax.plot(s[:, 0], s[:, 1], ".", color="k", ms=3, label="supports")
    if grid.guides is not None and grid.surface is not None:
        for k, uv in enumerate(grid.guides.sample(samples)):
            p = grid.surface.evaluate(uv[:, 0], uv[:, 1])
            ax.plot(p[:, 0], p[:, 1], color="tab:red", lw=1.6, label="guides" if k == 0 else None)
        o = grid.nodes[grid.origin]
        ax.plot([o[0]], [o[1]], "o", color="tab:red", ms=6, label="O")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    b = result.best or {}
    cov = b.get("coverage")
    util = b.get("max_utilisation")
    title = "best net"
    if cov is not None and util is not None:
        title += f": coverage {100 * cov:.2f} %, max utilisation {util:.2f}"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="best")
    return fig


def save_figure(fig, path: str | Path, dpi: int = 150) -> Path:
    """Write a Figure to a PNG/SVG/PDF file atomically (temporary file, then rename)."""
    from gscad import _files

    return _files.save_figure(fig, path, dpi, bbox_inches=None)
