"""The figure of a sweep (``sweep.png`` and ``sweep.pdf``): its result drawn with its error bars.

A grid with one axis (of more than one value) is the metric against the axis, with each
point's error bar; a grid with two is a map of the metric over both (the largest error bar in
the title). A bisection is the critical value against the grid axis, its bracket as the bar
(one bisection alone: that value and its bracket). The metric is the first of
:data:`PLOT_METRICS` that the points have; a cantilever's points are coloured by the direction
they buckled in. A grid of three axes or more, or one without numbers, is not drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from postprocess.plots import layout_problems, pyplot, save

PLOT_METRICS = {
    "C_c": "critical centrifugal number $C_c$",
    "t_snap": r"snap time $t_\mathrm{snap}$ [s]",
    "Ym_final": r"final $Y_\mathrm{m}$",
}
"""What a sweep's figure shows, in order of preference, and its axis label."""

DIRECTIONS = {1: ("C3", "buckled towards +y"), -1: ("C0", "buckled towards −y")}


def _number(v) -> float:
    """A cell as a float (nan: empty, not a number)."""
    if isinstance(v, bool) or v is None:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _axes_drawn(axes) -> list:
    """The grid axes with more than one value, all numeric (else none can be drawn)."""
    drawn = [a for a in axes if len(a.values) > 1]
    if any(not np.all(np.isfinite([_number(v) for v in a.values])) for a in drawn):
        return []
    return drawn


def plot_sweep(res, bisect, out: Path | None = None) -> dict | None:
    """Draw the sweep's result into ``out``/sweep.png and .pdf (default ``res.out``).

    Returns:
        {"files", "metric", "title", "layout": ``postprocess.plots.layout_problems``}, or None
        when there is nothing to draw (no numeric metric, three axes or more).
    """
    out = Path(out) if out is not None else res.out
    drawn = _axes_drawn(res.axes)
    if len(drawn) > 2 or (len(drawn) != sum(len(a.values) > 1 for a in res.axes)):
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.6), constrained_layout=True)
    try:
        if bisect is not None:
            shown = _critical(ax, fig, res, bisect, drawn)
        elif len(drawn) == 1:
            shown = _line(ax, res.rows, drawn[0])
        elif len(drawn) == 2:
            shown = _map(ax, fig, res.rows, drawn)
        else:
            shown = None
        if shown is None:
            return None
        held = [f"{a.key} = {a.values[0]}" for a in res.axes if len(a.values) == 1]
        title = shown["title"] + (f" ({', '.join(held)})" if held else "")
        ax.set_title(title, fontsize=8)
        shown.update(title=title, files=save(fig, out / "sweep"), layout=layout_problems(fig))
        return shown
    finally:
        plt.close(fig)


def _metric(rows) -> str | None:
    """The first of :data:`PLOT_METRICS` that some point has a value of."""
    ok = [r for r in rows if r.get("status") == "ok"]
    return next(
        (m for m in PLOT_METRICS if any(math.isfinite(_number(r.get(m))) for r in ok)), None
    )


def _line(ax, rows, axis) -> dict | None:
    """One axis: the metric against it, each point with its error bar."""
    metric = _metric(rows)
    if metric is None:
        return None
    ok = [r for r in rows if r.get("status") == "ok" and math.isfinite(_number(r.get(metric)))]
    x = np.array([_number(r[axis.key]) for r in ok])
    y = np.array([_number(r[metric]) for r in ok])
    err = np.array([_number(r.get(f"{metric}_error")) for r in ok])
    direction = np.array([_number(r.get("direction")) for r in ok])
    bars = np.where(np.isfinite(err), np.abs(err), 0.0)
    groups = [(d, *DIRECTIONS[d]) for d in DIRECTIONS if np.any(direction == d)]
    if not groups:
        groups = [(None, "C0", None)]
    for d, colour, label in groups:
        sel = np.ones(x.size, bool) if d is None else direction == d
        ax.errorbar(
            x[sel], y[sel], yerr=bars[sel], fmt="o", ms=4, capsize=3, color=colour, label=label
        )
    if len(groups) > 1 or groups[0][2] is not None:
        ax.legend(fontsize=7, loc="best")
    ax.set_xlabel(axis.key)
    ax.set_ylabel(PLOT_METRICS[metric])
    ax.grid(alpha=0.3)
    failed = len(rows) - len(ok)
    with_bars = int(np.sum(np.isfinite(err)))
    title = (
        f"{metric} over {axis.key}: error bars from each run's estimate ({with_bars} of "
        f"{len(ok)} points)" + (f"; {failed} points without a value" if failed else "")
    )
    return {"metric": metric, "title": title, "points": len(ok), "with_error_bars": with_bars}


def _map(ax, fig, rows, axes) -> dict | None:
    """Two axes: a map of the metric over both (cells without a value left blank)."""
    metric = _metric(rows)
    if metric is None:
        return None
    a, b = axes
    xs, ys = sorted(_number(v) for v in a.values), sorted(_number(v) for v in b.values)
    z = np.full((len(ys), len(xs)), np.nan)
    worst = 0.0
    for r in rows:
        v = _number(r.get(metric)) if r.get("status") == "ok" else math.nan
        i, j = ys.index(_number(r[b.key])), xs.index(_number(r[a.key]))
        z[i, j] = v
        e = _number(r.get(f"{metric}_error"))
        worst = max(worst, abs(e)) if math.isfinite(e) else worst
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), z, shading="flat", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=PLOT_METRICS[metric])
    ax.set_xlabel(a.key)
    ax.set_ylabel(b.key)
    bar = f"largest error bar ± {worst:.2g}" if worst > 0 else "no error estimates"
    return {"metric": metric, "title": f"{metric} over {a.key} and {b.key} ({bar})"}


def _edges(values) -> np.ndarray:
    """Cell edges around sorted centre values (midpoints; the ends mirrored)."""
    v = np.asarray(values, float)
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _critical(ax, fig, res, bisect, drawn) -> dict | None:
    """Bisections: the critical value against the grid axis, its bracket as the bar."""
    found = [c for c in res.critical if c.get("lo") is not None and c.get("hi") is not None]
    if not found or len(drawn) > 1:
        return None
    lo = np.array([_number(c["lo"]) for c in found])
    hi = np.array([_number(c["hi"]) for c in found])
    est = np.array([_number(c.get("estimate")) for c in found])
    est = np.where(np.isfinite(est), est, 0.5 * (lo + hi))
    x = np.array([_number(c[drawn[0].key]) for c in found]) if drawn else np.zeros(len(found))
    ax.errorbar(x, est, yerr=[est - lo, hi - est], fmt="o", ms=4, capsize=3, color="C0")
    ax.set_ylabel(f"critical {bisect.key}")
    if drawn:
        ax.set_xlabel(drawn[0].key)
    else:
        ax.set_xticks([])
    ax.grid(alpha=0.3)
    title = f"critical {bisect.key} ({bisect.criterion}), bracketed to {bisect.tol:g}"
    return {"metric": bisect.key, "title": title, "points": len(found)}
