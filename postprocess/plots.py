"""Plots of run results, from the result files alone."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from postprocess.metrics import ONSET_THRESHOLD  # noqa: E402


def plot_midpoint_deflection(columns: dict, path: Path, title: str = "",
                             onset: dict | None = None) -> Path:
    """Ym against Omega (left) and against t (right), with the onset marked if any."""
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
        a.plot(onset["Omega_c"], onset["direction"] * ONSET_THRESHOLD, "*", ms=10, color="C3")
        b.plot(onset["t_c"], onset["direction"] * ONSET_THRESHOLD, "*", ms=10, color="C3")
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
