"""Plots of run results, from the result files alone."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from postprocess.metrics import ONSET_THRESHOLD  # noqa: E402


def plot_midpoint_deflection(
    columns: dict, path: Path, title: str = "", onset: dict | None = None
) -> Path:
    """Ym against Omega (left) and against t (right), with the onset marked if any.

    A buckling onset is a star; a transient first crossing (``onset = "transient"`` in the
    summary, ``postprocess.metrics.classify_onset``) is a red cross, with the star at the run's
    buckling onset, if it has one (as in the figure scripts).
    """
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    a.plot(columns["Omega"], columns["Ym"], lw=1.2)
    a.set_xlabel(r"$\Omega$ [rad/s]")
    a.set_ylabel(r"$Y_\mathrm{m} = y(L/2)/L$")
    b.plot(columns["t"], columns["Ym"], lw=1.2)
    b.set_xlabel("t [s]")
    for ax in (a, b):
        ax.axhline(ONSET_THRESHOLD, color="0.6", lw=0.6, ls=":")
        ax.axhline(-ONSET_THRESHOLD, color="0.6", lw=0.6, ls=":")
        ax.grid(alpha=0.3)
    if onset and onset.get("Omega_c") is not None:
        transient = onset.get("onset") == "transient"
        y = onset["direction"] * ONSET_THRESHOLD
        style = dict(marker="x", ms=8, mew=1.6) if transient else dict(marker="*", ms=10)
        a.plot(
            onset["Omega_c"],
            y,
            ls="none",
            color="C3",
            label="transient crossing" if transient else "onset",
            **style,
        )
        b.plot(onset["t_c"], y, ls="none", color="C3", **style)
        if transient and onset.get("Omega_c_buckling") is not None:
            yb = onset["direction_buckling"] * ONSET_THRESHOLD
            a.plot(onset["Omega_c_buckling"], yb, "*", ms=10, color="C3", label="buckling onset")
            b.plot(onset["t_c_buckling"], yb, "*", ms=10, color="C3")
        a.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


_QUANTITY_LABELS = {"Ym": r"$Y_\mathrm{m}$", "tip": "tip position", "N": "clamp force"}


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
    plainly (no 10^x for 4, 8, 16) and no minor labels, so labels never crowd.

    Args:
        x: element counts or time steps [s] of the levels with an error.
        err: their errors [unit].
        fitted_order: the least-squares order p (nan: no fit line or guide).
        spatial: element ladder (True) or time-step ladder.
        quantity: "Ym", "tip" or "N" (axis label).
        unit: the error's unit ("1" for dimensionless).
        out: path without suffix.
        note: a caveat printed under the title (the Richardson reference's circular orders).
        title: the title.

    Returns:
        {"files": [png, pdf], "legend": the legend texts, "xticklabels", "yticklabels": the
        labelled tick texts, "overlap": True if two tick labels' boxes overlap}.
    """
    import numpy as np
    from matplotlib.ticker import FixedLocator, LogLocator, NullFormatter, NullLocator

    x, err = np.asarray(x, float), np.asarray(err, float)
    fig, ax = plt.subplots(figsize=(5.0, 3.8), constrained_layout=True)
    ax.loglog(x, err, "o", color="C0", label="max error over the run")
    ys = err  # every plotted error value, for the decades of the axis
    if np.isfinite(fitted_order) and x.size >= 2:
        h = 1.0 / x if spatial else x
        c = np.exp(np.mean(np.log(err) - fitted_order * np.log(h)))
        xs = np.geomspace(x.min(), x.max(), 50)
        ax.loglog(
            xs,
            c * (1.0 / xs if spatial else xs) ** fitted_order,
            "--",
            color="C0",
            lw=1.0,
            label=f"least-squares fit: order p = {fitted_order:.2f}",
        )
        # the slope guide: a right triangle of slope p spanning a factor 2 at the fine end,
        # a factor 3 below the fit; its vertical leg is labelled p, its horizontal one 1
        xa, xb = (x.max() / 2.0, x.max()) if spatial else (x.min(), 2.0 * x.min())
        ya, yb = (c * (1.0 / v if spatial else v) ** fitted_order / 3.0 for v in (xa, xb))
        corner = (xa, yb) if spatial else (xb, ya)
        ax.plot([xa, xb, corner[0], xa], [ya, yb, corner[1], ya], color="0.3", lw=0.8)
        # the vertical leg: left of the hypotenuse (elements), right of it (time steps)
        ax.text(
            corner[0] / 1.04 if spatial else corner[0] * 1.04,
            np.sqrt(ya * yb),
            f"{fitted_order:.2f}",
            ha="right" if spatial else "left",
            va="center",
            fontsize=8,
            color="0.2",
        )
        ys = np.concatenate([ys, [ya, yb]])
        ax.text(
            np.sqrt(xa * xb),
            min(ya, yb) / 1.15,
            "1",
            ha="center",
            va="top",
            fontsize=8,
            color="0.2",
        )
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
    pad = 1.25
    ax.set_xlim(x.min() / pad, x.max() * pad)
    ax.set_xlabel("elements N" if spatial else r"time step $\Delta t$ [s]")
    what = _QUANTITY_LABELS.get(quantity, quantity)
    ax.set_ylabel(f"max error in {what} " + ("(dimensionless)" if unit == "1" else f"[{unit}]"))
    ax.grid(alpha=0.35, which="major")
    ax.grid(alpha=0.12, which="minor")
    ax.legend(fontsize=8, loc="upper right" if spatial else "upper left")
    if title or note:
        import textwrap

        ax.set_title(
            "\n".join([title] + (textwrap.wrap(f"note: {note}", 70) if note else [])), fontsize=8
        )
    paths = [Path(f"{out}.png"), Path(f"{out}.pdf")]
    fig.savefig(paths[0], dpi=150)
    fig.savefig(paths[1])
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    labels = [t for t in ax.get_xticklabels() + ax.get_yticklabels() if t.get_text()]
    boxes = [t.get_window_extent(r) for t in labels]
    overlap = any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
    shown = {
        "files": paths,
        "legend": [t.get_text() for t in ax.get_legend().get_texts()],
        "xticklabels": [t.get_text() for t in ax.get_xticklabels() if t.get_text()],
        "yticklabels": [t.get_text() for t in ax.get_yticklabels() if t.get_text()],
        "overlap": overlap,
        "title": ax.get_title(),
    }
    plt.close(fig)
    return shown
