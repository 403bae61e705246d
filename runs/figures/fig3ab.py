"""Main-text Fig. 3(a, b): Ym vs C for naturally curved cantilevers, kappa0 = +-1.5 1/m.

    python -m runs.figures.fig3ab [--out results/figures] [--quick]

Runs: the ``cantilever_curved_plus`` scene (the straight scene's beam with kappa0 = +1.5 1/m,
kappa0_hat = 0.06; protocol Omega_0 = 5 -> Omega_e = 15 rad/s) and the same beam with
kappa0 = -1.5 1/m, at alpha = 10 rad/s^2 (panel a; E = 0.789) and alpha = 2 rad/s^2
(panel b; E = 0.158): 4 FE runs (16 P2 elements, 2 ms). ``--quick``: 8 elements, 4 ms,
0.5 s hold. The paper's caption quotes E = 0.3 (a) and 0.1 (b) for alpha = 10 and 2: its
specimen has a smaller C/Omega^2 = E/alpha than the shipped beam (0.0789 s^2), which the paper
does not specify; the alpha values of the text are used here.

Writes ``fig3ab.png/.pdf``, ``fig3ab.csv`` (panel, alpha, kappa0, E, t, Omega, C, Ym) and
``fig3ab_summary.csv`` (panel, alpha, kappa0, E, C_c, direction, onset, Ym_final, Ym_C15;
onset: buckling or transient, ``runs.onset``; a transient first crossing is a red cross).

Paper's figure: at alpha = 10 the two beams are nearly identical (both buckle towards -y, the
Euler force); at alpha = 2 they buckle in opposite directions (each with its own curvature).
"""

from __future__ import annotations

import sys
from pathlib import Path

from postprocess.metrics import value_at
from runs.figures import _common as common

SCENE = "cantilever_curved_plus"
PANELS = (("a", 10.0), ("b", 2.0))
KAPPAS = (1.5, -1.5)


def compute(out: Path, quick: bool = False, workers: int = 2):
    sets = common.CANTILEVER_QUICK_SETS if quick else common.CANTILEVER_SETS
    grid = [
        "loading.alpha=" + ",".join(f"{a}" for _, a in PANELS),
        "geometry.natural_curvature=" + ",".join(f"{k}" for k in KAPPAS),
    ]
    recs = common.sweep_points(SCENE, grid, sets, out, workers)
    k = common.groups(SCENE, sets).centrifugal_per_omega2
    return recs, k


SERIES_COLUMNS = ["panel", "alpha", "kappa0", "E", "t", "Omega", "C", "Ym"]
SUMMARY_COLUMNS = [
    "panel",
    "alpha",
    "kappa0",
    "E",
    "C_c",
    "C_c_error",
    "direction",
    "onset",
    "Ym_final",
    "Ym_C15",
    "Ym_error",
]


def summary_row(p: str, a: float, k0: float, k: float, s: dict, res: dict) -> dict:
    """A run's onset and its Ym at C = 15 (``fig3ab_summary.csv``), with error bars."""
    return {
        "panel": p,
        "alpha": a,
        "kappa0": k0,
        "E": k * a,
        "C_c": res.get("C_c"),
        "C_c_error": common.estimated(res, "C_c"),
        "direction": res.get("direction"),
        "onset": res.get("onset"),
        "Ym_final": res.get("Ym_final"),
        "Ym_C15": value_at(s["C"], s["Ym"], 15.0),
        "Ym_error": common.estimated(res, "max_dYm"),
    }


def plot_run(ax, p: str, a: float, k0: float, k: float, s: dict, res: dict) -> None:
    """One beam's Ym(C) and its onset in its panel (the panel titled by its alpha)."""
    col = "C4" if k0 > 0 else "C0"
    ax.plot(s["C"], s["Ym"], color=col, label=rf"$\kappa_0$ = {k0:+g} m$^{{-1}}$")
    common.mark_onsets(ax, res, "C", lambda d: 0.15 * d, col, ms=11, mec="k")
    ax.set_title(rf"({p}) $\alpha$ = {a:g} rad/s$^2$, $\mathcal{{E}}$ = {k * a:.3f}", fontsize=9)


def style(axs, k: float) -> None:
    """Both panels' zero line, labels, left limit (C at Omega = 5 rad/s) and legends."""
    for ax in axs:
        ax.axhline(0, color="0.85", lw=0.6)
        ax.set_xlabel(r"$\mathcal{C}$")
        ax.set_xlim(left=k * 25.0)
        ax.legend(fontsize=7)
    axs[0].set_ylabel(r"$Y_\mathrm{m}$")


def write(recs, k, out: Path) -> list[dict]:
    """Draw ``fig3ab.png/.pdf`` from the runs' records, write ``fig3ab.csv`` and the summary.

    Returns:
        The rows of ``fig3ab_summary.csv``.
    """
    plt = common.pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(8, 3.4), sharey=True)
    rows, summ = [], []
    panel_of = {a: (p, i) for i, (p, a) in enumerate(PANELS)}
    for rec in recs:
        a = float(rec["overrides"]["loading.alpha"])
        k0 = float(rec["overrides"]["geometry.natural_curvature"])
        p, i = panel_of[a]
        s = common.series(rec)
        res = rec.get("result") or {}
        if not s:
            print(
                f"fig3ab: alpha={a}, kappa0={k0}: {rec['status']} {rec.get('error')}",
                file=sys.stderr,
            )
            continue
        rows += common.series_rows(s, panel=p, alpha=a, kappa0=k0, E=k * a)
        summ.append(summary_row(p, a, k0, k, s, res))
        plot_run(axs[i], p, a, k0, k, s, res)
    style(axs, k)
    fig.tight_layout()
    common.save(fig, out, "fig3ab")
    plt.close(fig)
    common.write_csv(out / "fig3ab.csv", SERIES_COLUMNS, rows)
    common.write_csv(out / "fig3ab_summary.csv", SUMMARY_COLUMNS, summ)
    return summ


def main(argv=None) -> int:
    args = common.parser(__doc__).parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    recs, k = compute(out, args.quick, args.workers)
    for r in write(recs, k, out):
        print(
            f"fig3ab: ({r['panel']}) alpha = {r['alpha']:g}, kappa0 = {r['kappa0']:+g}: "
            f"C_c = {common.pm(r['C_c'], r['C_c_error'])}, direction = {r['direction']}, "
            f"Ym(C=15) = {common.pm(r['Ym_C15'], r['Ym_error'])}"
        )
    print(f"fig3ab: wrote {out}/fig3ab.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
