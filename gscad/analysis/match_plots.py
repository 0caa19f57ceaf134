"""Figures of :func:`gscad.analysis.match_shape` (matplotlib ``Figure``, no pyplot state: safe headless).

match_figure: the erected nodes in plan before and after the anchors moved, coloured by their distance to
the design surface (mm, one colour bar for both), the anchors' moves as arrows; the bars in grey.
"""

from __future__ import annotations

import numpy as np

__all__ = ["match_figure", "write_anchors_csv", "write_bar_lengths_csv"]


def match_figure(result, *, title: str | None = None, cmap: str = "viridis", arrow_scale: float | None = None):
    """Before / after plan of the erected grid, nodes coloured by the deviation (mm), anchors' moves drawn
    ``arrow_scale`` times larger (plan component; default: the largest plan move 8 % of the plan's size) and the
    worst node of each marked by a +.

    Args:
        result: a MatchResult.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 5.5), layout="constrained")
    axes = [fig.add_subplot(1, 2, k + 1) for k in range(2)]
    m = result.measured
    vmax = max(float(result.deviation_before[m].max()), float(result.deviation_after[m].max()), 1e-9) * 1e3
    el = result.before.elements[result.before.active]
    sc = None
    for ax, shape, dev, name in ((axes[0], result.before, result.deviation_before, "before"),
                                 (axes[1], result.after, result.deviation_after, "after")):
        xy = shape.nodes[:, :2]
        ax.add_collection(LineCollection(xy[el], colors="0.75", linewidths=0.8, zorder=1))
        d = dev[m] * 1e3
        sc = ax.scatter(xy[m, 0], xy[m, 1], c=d, cmap=cmap, vmin=0.0, vmax=vmax, s=14, zorder=2)
        k = int(np.argmax(d))
        ax.plot([xy[m][k, 0]], [xy[m][k, 1]], "r+", ms=14, mew=2, zorder=3)
        ax.set_aspect("equal")
        ax.autoscale()
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{name}: max {d.max():.1f} mm (+), mean {d.mean():.1f} mm", fontsize=10)
    move = result.targets - result.targets_before
    a = result.targets_before
    if arrow_scale is None:
        size = float(np.ptp(result.before.nodes[:, :2], axis=0).max())
        plan = float(np.linalg.norm(move[:, :2], axis=1).max())
        arrow_scale = float(f"{0.08 * size / max(plan, 1e-9):.1g}")
    axes[1].quiver(a[:, 0], a[:, 1], move[:, 0] * arrow_scale, move[:, 1] * arrow_scale, angles="xy",
                   scale_units="xy", scale=1.0, color="C3", width=0.003, zorder=4)
    axes[1].text(0.01, 0.01, f"red arrows: anchor moves in plan x {arrow_scale:g} (largest "
                 f"{result.move_max * 1e3:.0f} mm, height included)", transform=axes[1].transAxes, fontsize=8)
    fig.colorbar(sc, ax=axes, label="distance to the design surface (mm)", shrink=0.8)
    fig.suptitle(title or f"Erected shape against the design: anchors moved (max {result.move_max * 1e3:.0f} "
                 f"mm), erection stress max {result.stress_max_before / 1e6:.1f} -> "
                 f"{result.stress_max_after / 1e6:.1f} MPa")
    return fig


def write_anchors_csv(result, path):
    """The anchors before and after (m) and their moves along the controls (m), one row per anchor (with the
    length control also the bar end's name and its rest length beyond the last crossing before and after),
    written atomically; returns the Path."""
    return _write_rows(result.anchors_table(), path)


def write_bar_lengths_csv(result, path):
    """The bars whose length the length control changed: name, rest length before and after and the change
    (m; the cutting list's length changes by as much), written atomically; returns the Path."""
    return _write_rows(result.bar_lengths(), path, ["bar", "length_before", "length", "change"])


def _write_rows(rows, path, fields=None):
    import csv
    import io

    from gscad._files import write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields or list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in r.items()})
    return write_text(path, buf.getvalue())
