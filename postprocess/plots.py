"""Plots of run results, from the result files alone, in the form a journal accepts.

:func:`pyplot` is matplotlib with TrueType (Type 42) fonts in PDF and PostScript (many journals
refuse Type 3); :data:`STABLE` and :data:`UNSTABLE` are the one line style of equilibria in
every figure (stable solid, unstable dashed); :func:`panel_letters` labels the panels;
:func:`layout_problems` reports texts that overlap, legends that cover data and texts cut off
by the figure's edge (the figure tests hold every figure to it).
"""

from __future__ import annotations

import io
import itertools
import math
from pathlib import Path

import numpy as np

from postprocess.io import atomic_write_bytes
from postprocess.metrics import ONSET_THRESHOLD

STABLE = {"ls": "-"}
UNSTABLE = {"ls": "--"}
"""Line styles of stable and unstable equilibria (every figure and ``gyrorod branch``)."""

RC = {"pdf.fonttype": 42, "ps.fonttype": 42, "savefig.dpi": 150}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, with TrueType fonts in PDF and PS."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(RC)
    return plt


def plot_stability(ax, x, y, stable, labels=(None, None), **kw) -> None:
    """A branch as contiguous runs of equal stability, sharing their end points.

    Stable runs :data:`STABLE`, unstable :data:`UNSTABLE`; ``labels``: (stable, unstable)
    legend labels, each given to its first run; ``kw``: colour, width, ...
    """
    x, y, st = np.asarray(x, float), np.asarray(y, float), np.asarray(stable, bool)
    start, seen = 0, set()
    for j in range(1, len(x) + 1):
        if j == len(x) or st[j] != st[start]:
            sl = slice(start, min(j + 1, len(x)))
            which = bool(st[start])
            label = labels[0 if which else 1] if which not in seen else None
            ax.plot(x[sl], y[sl], **(STABLE if which else UNSTABLE), label=label, **kw)
            seen.add(which)
            start = j


def save(fig, stem) -> list[Path]:
    """Write ``stem``.png (150 dpi) and ``stem``.pdf; returns the paths."""
    paths = [Path(f"{stem}.png"), Path(f"{stem}.pdf")]
    paths[0].parent.mkdir(parents=True, exist_ok=True)
    for p in paths:
        fig.savefig(p)
    return paths


def panel_letters(axes, letters: str = "abcdefgh", **kw) -> None:
    """'(a)', '(b)', ... at the top left of each axes, outside the plotting area."""
    for ax, letter in zip(axes, letters, strict=False):
        ax.annotate(
            f"({letter})",
            xy=(0, 1),
            xycoords="axes fraction",
            xytext=(-4, 6),
            textcoords="offset points",
            ha="right",
            va="bottom",
            fontweight="bold",
            **kw,
        )


def _undrawn_tick_labels(fig) -> set[int]:
    """Tick labels of ticks outside their axis' view (matplotlib keeps but does not draw them)."""
    out = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            eps = 1e-9 * max(abs(lo), abs(hi), 1e-300)
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - eps <= tick.get_loc() <= hi + eps:
                    out |= {id(tick.label1), id(tick.label2)}
    return out


def _texts(fig):
    """The visible, non-empty, drawn texts of ``fig`` that are not inside a legend."""
    from matplotlib.legend import Legend
    from matplotlib.text import Text

    skip = {id(t) for leg in fig.findobj(Legend) for t in leg.findobj(Text)}
    skip |= _undrawn_tick_labels(fig)
    return [
        t
        for t in fig.findobj(Text)
        if t.get_visible() and t.get_text().strip() and id(t) not in skip
    ]


def text_boxes(fig) -> list[tuple[str, object]]:
    """(what, display box) of every text and legend of ``fig``, after a draw."""
    from matplotlib.legend import Legend

    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [(repr(t.get_text())[:40], t.get_window_extent(r)) for t in _texts(fig)]
    legends = [leg for leg in fig.findobj(Legend) if leg.get_visible()]
    return boxes + [(f"legend {i}", leg.get_window_extent(r)) for i, leg in enumerate(legends)]


def _crosses(box, xy: np.ndarray) -> bool:
    """Whether the polyline ``xy`` (display coordinates) enters ``box``."""
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) == 0:
        return False
    # points along each segment, at most 1 px apart
    seg = np.diff(xy, axis=0)
    n = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1])).astype(int), 1)
    pts = np.vstack(
        [xy[:1]] + [xy[i] + seg[i] * np.linspace(0, 1, k + 1)[1:, None] for i, k in enumerate(n)]
    )
    inside = (pts[:, 0] > box.x0) & (pts[:, 0] < box.x1) & (pts[:, 1] > box.y0)
    return bool(np.any(inside & (pts[:, 1] < box.y1)))


def _data_paths(ax):
    """(name, display xy, drawn as a line) of every line, error bar and scatter of ``ax``."""
    from matplotlib.collections import LineCollection, PathCollection

    for line in ax.get_lines():
        if line.get_visible() and not _is_guide(line):
            xy = ax.transData.transform(np.column_stack(line.get_data()).astype(float))
            if line.get_linestyle() not in ("None", "none", ""):
                yield line.get_label(), xy, True
            if line.get_marker() not in (None, "None", "none", ""):
                yield line.get_label(), xy, False
    for c in ax.collections:
        if not c.get_visible() or c.get_transform() is not ax.transData:
            continue
        if isinstance(c, LineCollection):  # error bars
            for seg in c.get_segments():
                yield (
                    c.get_label(),
                    ax.transData.transform(np.asarray(seg, float).reshape(-1, 2)),
                    True,
                )
        elif isinstance(c, PathCollection):  # scatter
            yield c.get_label(), ax.transData.transform(np.asarray(c.get_offsets(), float)), False


def legend_crossings(fig) -> list[str]:
    """The lines, error bars and markers of ``fig`` that a legend covers."""
    from matplotlib.legend import Legend

    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    out = []
    for i, leg in enumerate(x for x in fig.findobj(Legend) if x.get_visible()):
        box = leg.get_window_extent(r)
        for ax in fig.axes:
            for name, xy, as_line in _data_paths(ax):
                if _crosses(box, xy) if as_line else _marks_in(box, xy):
                    out.append(f"legend {i} covers {name!r}")
    return sorted(set(out))


def _is_guide(line) -> bool:
    """Reference lines (axhline, axvline: not in data coordinates) may pass a legend."""
    return line.get_transform() is not line.axes.transData


def _marks_in(box, xy: np.ndarray) -> bool:
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    return bool(
        np.any(
            (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
        )
    )


def layout_problems(fig) -> list[str]:
    """What is wrong with a figure's layout, in words ([] if nothing).

    Two texts (tick labels, axis labels, titles, annotations; a legend counts as one box)
    that overlap, a text outside the figure, and a legend that covers a data line or marker.
    """
    boxes = text_boxes(fig)
    fw, fh = fig.canvas.get_width_height()
    out = [
        f"{a} overlaps {b}"
        for (a, ba), (b, bb) in itertools.combinations(boxes, 2)
        if ba.overlaps(bb) and ba.width > 0 and bb.width > 0
    ]
    out += [
        f"{a} is cut off by the figure's edge"
        for a, b in boxes
        if b.x0 < -0.5 or b.y0 < -0.5 or b.x1 > fw + 0.5 or b.y1 > fh + 0.5
    ]
    return out + legend_crossings(fig)


def value_with_error(value, error, unit: str = "") -> str:
    """'8.26 ± 0.01': the error rounded up to one significant digit, the value to match.

    Two significant digits when the error starts with 1 or 2.

    Without an error (None or not finite), four significant digits and '(no error estimate)'.
    """
    u = f" {unit}" if unit else ""
    if value is None:
        return "none"
    if error is None or not math.isfinite(error) or error <= 0:
        return f"{value:.4g}{u} (no error estimate)"
    lead = math.floor(math.log10(error))
    digits = 2 if f"{error:e}"[0] in "12" else 1
    decimals = max(0, -(lead - digits + 1))
    scale = 10.0**decimals
    error = math.ceil(error * scale * (1 - 1e-12)) / scale
    return f"{value:.{decimals}f} ± {error:.{decimals}f}{u}"


def plot_midpoint_deflection(
    columns: dict, path: Path, title: str = "", onset: dict | None = None
) -> Path:
    """Write ``path`` (a PNG): :func:`midpoint_deflection_figure` of the run.

    Rendered in memory and written atomically: a link planted at ``path`` in a run directory
    is replaced, never written through.
    """
    plt = pyplot()
    fig = midpoint_deflection_figure(columns, title, onset)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=120, format="png")
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def midpoint_deflection_figure(columns: dict, title: str = "", onset: dict | None = None):
    """Ym against Omega (a) and against t (b), the run's events marked.

    ``onset`` is the run's summary. A cantilever (a summary with ``C_c``): the onset threshold
    |Ym| = 0.15 dotted; a buckling onset is a star; a transient first crossing
    (``onset = "transient"``, ``postprocess.metrics.classify_onset``) is a red cross, with the
    star at the run's buckling onset, if it has one (as in the figure scripts). An arch (a
    summary with ``t_snap`` or ``snapped``): no threshold; the snap time, if it snapped, a
    dashed line.
    """
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    a.plot(columns["Omega"], columns["Ym"], lw=1.2)
    a.set_xlabel(r"$\Omega$ [rad/s]")
    a.set_ylabel(r"$Y_\mathrm{m} = y(L/2)/L$")
    b.plot(columns["t"], columns["Ym"], lw=1.2)
    b.set_xlabel("t [s]")
    s = onset or {}
    arch = "t_snap" in s or "snapped" in s
    for ax in (a, b):
        ax.grid(alpha=0.3)
        if not arch:
            ax.axhline(ONSET_THRESHOLD, color="0.6", lw=0.6, ls=":")
            ax.axhline(-ONSET_THRESHOLD, color="0.6", lw=0.6, ls=":")
    if arch:
        _mark_snap(a, b, columns, s)
    else:
        _mark_onset(a, b, s)
    panel_letters((a, b))
    if title:
        fig.suptitle(title)
    return fig


def _mark_onset(a, b, s: dict) -> None:
    if s.get("Omega_c") is None:
        return
    transient = s.get("onset") == "transient"
    y = s["direction"] * ONSET_THRESHOLD
    style = dict(marker="x", ms=8, mew=1.6) if transient else dict(marker="*", ms=10)
    label = "transient crossing" if transient else "onset"
    a.plot(s["Omega_c"], y, ls="none", color="C3", label=label, **style)
    b.plot(s["t_c"], y, ls="none", color="C3", **style)
    if transient and s.get("Omega_c_buckling") is not None:
        yb = s["direction_buckling"] * ONSET_THRESHOLD
        a.plot(s["Omega_c_buckling"], yb, "*", ms=10, color="C3", label="buckling onset")
        b.plot(s["t_c_buckling"], yb, "*", ms=10, color="C3")
    a.legend(fontsize=7)


def _mark_snap(a, b, columns: dict, s: dict) -> None:
    if s.get("t_snap") is None:
        b.text(0.02, 0.04, "no snap", transform=b.transAxes, fontsize=7, color="0.4")
        return
    t = float(s["t_snap"])
    om = float(np.interp(t, columns["t"], columns["Omega"]))
    b.axvline(t, color="C3", lw=0.9, ls="--", label=f"snap, t = {t:.3f} s")
    a.axvline(om, color="C3", lw=0.9, ls="--", label=rf"snap, $\Omega$ = {om:.2f} rad/s")
    for ax in (a, b):
        ax.legend(fontsize=7, loc="best")


_QUANTITY_LABELS = {"Ym": r"$Y_\mathrm{m}$", "tip": "tip position", "N": "clamp force"}
_SCALAR_LABELS = {
    "C_c": r"$C_c$",
    "Omega_c": r"$\Omega_c$",
    "t_c": r"$t_c$",
    "t_snap": r"$t_\mathrm{snap}$",
}
"""Convergence of a headline scalar: its error is a difference, not a max over the run."""


def plot_convergence(
    x,
    err,
    fitted_order: float,
    spatial: bool,
    quantity: str,
    unit: str,
    out: Path,
    note: str = "",
    title: str = "",
) -> dict:
    """The log-log plot of a convergence study, as ``out``.png and ``out``.pdf.

    Errors against the element count N (an element ladder; slope -p) or the time step in s
    (slope p), the least-squares fit through them (its order p in the legend) and a slope guide:
    a triangle of slope p under the data with p written on it. The error axis spans whole
    decades with a labelled tick at each; the ladder axis has a tick at each level, labelled
    plainly (no 10^x for 4, 8, 16) and no minor labels, so labels never crowd. The title
    (``title``, then ``note``, a short caveat) is at most two lines, shrunk to fit the width.

    Args:
        x: element counts or time steps [s] of the levels with an error.
        err: their errors [unit].
        fitted_order: the least-squares order p (nan: no fit line or guide).
        spatial: element ladder (True) or time-step ladder.
        quantity: "Ym", "tip", "N" or a headline scalar ("C_c", ...; axis label).
        unit: the error's unit ("1" for dimensionless).
        out: path without suffix.
        note: a caveat on the title's second line (the Richardson reference's circular orders).
        title: the title's first line (what converges, what is held, the reference).

    Returns:
        {"files": [png, pdf], "legend": the legend texts, "xticklabels", "yticklabels": the
        labelled tick texts, "overlap": True if two tick labels' boxes overlap, "title",
        "layout": :func:`layout_problems` of the figure}.
    """
    plt = pyplot()
    x, err = np.asarray(x, float), np.asarray(err, float)
    fig, ax = plt.subplots(figsize=(5.0, 3.8), constrained_layout=True)
    label = "error" if quantity in _SCALAR_LABELS else "max error over the run"
    ax.loglog(x, err, "o", color="C0", label=label)
    ys = err  # every plotted error value, for the decades of the axis
    if np.isfinite(fitted_order) and x.size >= 2:
        ys = np.concatenate([ys, _fit_and_guide(ax, x, err, fitted_order, spatial)])
    _convergence_axes(ax, x, ys, spatial, quantity, unit)
    ax.legend(fontsize=8, loc="upper right" if spatial else "upper left")
    _fitted_title(fig, ax, [line for line in (title, note) if line])
    shown = {"files": save(fig, out), **_shown_texts(fig, ax)}
    plt.close(fig)
    return shown


def _shown_texts(fig, ax) -> dict:
    """What a convergence plot shows in text: legend, tick labels, their overlap, title, layout."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    labels = [t for t in ax.get_xticklabels() + ax.get_yticklabels() if t.get_text()]
    boxes = [t.get_window_extent(r) for t in labels]
    return {
        "legend": [t.get_text() for t in ax.get_legend().get_texts()],
        "xticklabels": [t.get_text() for t in ax.get_xticklabels() if t.get_text()],
        "yticklabels": [t.get_text() for t in ax.get_yticklabels() if t.get_text()],
        "overlap": any(a.overlaps(b) for a, b in itertools.combinations(boxes, 2)),
        "title": fig.get_suptitle(),
        "layout": layout_problems(fig),
    }


def _fit_and_guide(ax, x, err, p: float, spatial: bool) -> np.ndarray:
    """The least-squares line of order p and its slope triangle; the triangle's errors."""
    h = 1.0 / x if spatial else x
    c = np.exp(np.mean(np.log(err) - p * np.log(h)))
    xs = np.geomspace(x.min(), x.max(), 50)
    fit = c * (1.0 / xs if spatial else xs) ** p
    ax.loglog(xs, fit, "--", color="C0", lw=1.0, label=f"least-squares fit: order p = {p:.2f}")
    # the slope guide: a right triangle of slope p spanning a factor 2 at the fine end, a
    # factor 3 below the fit; its vertical leg is labelled p, its horizontal one 1
    xa, xb = (x.max() / 2.0, x.max()) if spatial else (x.min(), 2.0 * x.min())
    ya, yb = (c * (1.0 / v if spatial else v) ** p / 3.0 for v in (xa, xb))
    corner = (xa, yb) if spatial else (xb, ya)
    ax.plot([xa, xb, corner[0], xa], [ya, yb, corner[1], ya], color="0.3", lw=0.8)
    # the vertical leg: left of the hypotenuse (elements), right of it (time steps)
    ax.text(
        corner[0] / 1.04 if spatial else corner[0] * 1.04,
        np.sqrt(ya * yb),
        f"{p:.2f}",
        ha="right" if spatial else "left",
        va="center",
        fontsize=8,
        color="0.2",
    )
    ax.text(np.sqrt(xa * xb), min(ya, yb) / 1.15, "1", ha="center", va="top", fontsize=8)
    return np.array([ya, yb])


def _convergence_axes(ax, x, ys, spatial: bool, quantity: str, unit: str) -> None:
    from matplotlib.ticker import FixedLocator, LogLocator, NullFormatter, NullLocator

    # decades on the error axis, at least one full decade
    lo, hi = np.floor(np.log10(ys.min() / 1.1)), np.ceil(np.log10(ys.max() * 1.2))
    if hi - lo < 1:
        hi = lo + 1
    ax.set_ylim(10.0**lo, 10.0**hi)
    ax.yaxis.set_major_locator(LogLocator(base=10.0, numticks=12))
    ax.yaxis.set_minor_formatter(NullFormatter())
    # one tick per level on the ladder axis, plain labels
    ax.xaxis.set_major_locator(FixedLocator(sorted(x)))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xticklabels([f"{v:g}" for v in sorted(x)])
    ax.set_xlim(x.min() / 1.25, x.max() * 1.25)
    ax.set_xlabel("elements N" if spatial else r"time step $\Delta t$ [s]")
    what = _QUANTITY_LABELS.get(quantity) or _SCALAR_LABELS.get(quantity, quantity)
    err = "error" if quantity in _SCALAR_LABELS else "max error"
    ax.set_ylabel(f"{err} in {what} " + ("(dimensionless)" if unit == "1" else f"[{unit}]"))
    ax.grid(alpha=0.35, which="major")
    ax.grid(alpha=0.12, which="minor")


def _fitted_title(fig, ax, lines: list[str], size: float = 8.0) -> None:
    """A figure title of these lines, its font shrunk (to 5.5 pt at least) to fit the width."""
    if not lines:
        return
    while True:
        t = fig.suptitle("\n".join(lines), fontsize=size)
        fig.canvas.draw()
        b = t.get_window_extent(fig.canvas.get_renderer())
        if (b.x0 >= 2 and b.x1 <= fig.canvas.get_width_height()[0] - 2) or size <= 5.5:
            return
        size -= 0.5
