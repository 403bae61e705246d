"""Main-text Fig. 2(b): Ym vs Omega of the straight cantilever at alpha = 1.5, 5, 10 rad/s^2.

    python -m runs.figures.fig2b [--out results/figures] [--quick] [--branch auto|none]

Runs: the ``cantilever_straight`` scene (VPS32, L = 40 mm, h = 1.85 mm, R = 350 mm; protocol
Omega_0 = 5 -> Omega_e = 15 rad/s, 2 s hold, t_j = 0.1 s) with the FE solver (16 P2 elements,
time step 2 ms; see ``runs.figures._common``) at the paper's three ramp accelerations
alpha = 1.5, 5, 10 rad/s^2 (E = 0.118, 0.395, 0.789). Stars: the onset |Ym| = 0.15 (the
run's ``Omega_c``). ``--quick``: 8 elements, 4 ms, a 0.5 s hold.

Equilibrium overlay (the paper's dashed curve): with ``--branch auto`` (default) the perfect
(alpha = 0) quasi-static branches of the sibling script ``runs.figures.fig2b_branch``, read from
its CSV ``<out>/fig2b_branch.csv`` and computed first (and written, with its own figure) when
that is missing or was computed at other elements (``--quick``: computed at 16 elements, not
written); ``--branch none``: no overlay. Stable solid, unstable dashed, as in every figure.

Writes ``fig2b.png``, ``fig2b.pdf``, ``fig2b.csv`` (alpha, E, t, Omega, C, Ym: the series) and
``fig2b_onset.csv`` (alpha, E, Omega_c, C_c, direction).

Paper's figure: experiments (symbols) at the three alpha; a higher alpha lowers the onset and
smooths the pitchfork; the beam buckles towards -y (the Euler force); the dashed equilibrium
branch agrees with the experiments at small alpha.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from runs.figures import _common as common

ALPHAS = (1.5, 5.0, 10.0)
SCENE = "cantilever_straight"


def compute(out: Path, quick: bool = False, workers: int = 2):
    sets = common.CANTILEVER_QUICK_SETS if quick else common.CANTILEVER_SETS
    recs = common.sweep_points(
        SCENE, ["loading.alpha=" + ",".join(f"{a}" for a in ALPHAS)], sets, out, workers
    )
    k = common.groups(SCENE, sets).centrifugal_per_omega2
    return recs, k


def equilibrium_overlay(out: Path, mode: str = "auto", quick: bool = False):
    """The equilibrium branch to overlay: [(label, Omega[], Ym[], stable[])] or [].

    The perfect problem's (alpha = 0) branches of ``runs.figures.fig2b_branch`` (columns alpha,
    branch, Omega, C, E, Ym, stable, lam_min, elements), from ``<out>/fig2b_branch.csv`` or
    computed (module docstring).
    """
    from runs.figures import fig2b_branch

    if mode == "none":
        return []
    n = fig2b_branch.QUICK_ELEMENTS if quick else fig2b_branch.ELEMENTS
    p = Path(out) / "fig2b_branch.csv"
    rows = list(csv.DictReader(open(p))) if p.exists() and not quick else []
    if not rows or any(int(r.get("elements") or 0) != n for r in rows):
        print(f"fig2b: computing the equilibrium branches ({n} elements)", file=sys.stderr)
        scene, result = fig2b_branch.compute(n)
        rows = fig2b_branch.rows(result, n)
        if not quick:
            fig2b_branch.write(scene, result, Path(out), elements=n)
    curves: dict[str, list] = {}
    for r in rows:
        if float(r["alpha"]) == 0.0:
            curves.setdefault(r["branch"], []).append(
                (float(r["Omega"]), float(r["Ym"]), int(r["stable"]))
            )
    return [
        (lab, [v[0] for v in pts], [v[1] for v in pts], [v[2] for v in pts])
        for lab, pts in curves.items()
    ]


SERIES_COLUMNS = ["alpha", "E", "t", "Omega", "C", "Ym"]
ONSET_COLUMNS = [
    "alpha",
    "E",
    "Omega_c",
    "Omega_c_error",
    "C_c",
    "C_c_error",
    "direction",
    "onset",
    "C_c_buckling",
    "Ym_final",
]


def onset_row(a: float, k: float, res: dict) -> dict:
    """A run's onset (``fig2b_onset.csv``): Omega_c and C_c with their error bars."""
    return {
        "alpha": a,
        "E": k * a,
        "Omega_c": res.get("Omega_c"),
        "Omega_c_error": common.estimated(res, "Omega_c"),
        "C_c": res.get("C_c"),
        "C_c_error": common.estimated(res, "C_c"),
        "direction": res.get("direction"),
        "onset": res.get("onset"),
        "C_c_buckling": res.get("C_c_buckling"),
        "Ym_final": res.get("Ym_final"),
    }


def plot_run(ax, a: float, k: float, s: dict, res: dict, color: str) -> None:
    """One alpha's Ym(Omega) and its onset star."""
    ax.plot(
        s["Omega"],
        s["Ym"],
        color=color,
        label=rf"$\alpha$ = {a:g} rad/s$^2$ ($\mathcal{{E}}$ = {k * a:.3f})",
    )
    common.mark_onsets(ax, res, "Omega", lambda d: 0.15 * d, color, ms=12, mec="k", zorder=5)


def plot_equilibrium(ax, eq) -> None:
    """The perfect beam's equilibrium branches, stable solid, unstable dashed."""
    from postprocess.plots import plot_stability

    for n, (_, om, ym, st) in enumerate(eq):
        labels = (r"equilibrium, perfect beam ($\alpha$ = 0): stable", "equilibrium: unstable")
        plot_stability(ax, om, ym, st, labels if n == 0 else (None, None), color="k", lw=1)


def style(ax) -> None:
    """The onset threshold |Ym| = 0.15, labels, limits, legend."""
    ax.axhline(0.15, color="0.8", lw=0.6, ls=":")
    ax.axhline(-0.15, color="0.8", lw=0.6, ls=":")
    ax.set_xlabel(r"$\Omega$ [rad/s]")
    ax.set_ylabel(r"$Y_\mathrm{m} = y_\mathrm{m}/L$")
    ax.set_xlim(5, 15)
    ax.set_title("Fig. 2(b): straight cantilever, FE simulation", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper left")
    ax.set_ylim(-0.5, 0.5)


def write(recs, k, out: Path, branch_mode="auto", quick: bool = False) -> dict:
    """Draw ``fig2b.png/.pdf`` from the runs' records, write ``fig2b.csv``, ``fig2b_onset.csv``.

    Returns:
        ``{"onset": the onset rows, "equilibrium_overlaid": bool}``.
    """
    rows, onset = [], []
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    for i, rec in enumerate(recs):
        a = float(rec["overrides"]["loading.alpha"])
        s = common.series(rec)
        res = rec.get("result") or {}
        if not s:
            print(f"fig2b: alpha = {a}: run {rec['status']}: {rec.get('error')}", file=sys.stderr)
            continue
        rows += common.series_rows(s, alpha=a, E=k * a)
        onset.append(onset_row(a, k, res))
        plot_run(ax, a, k, s, res, f"C{i}")
    eq = equilibrium_overlay(out, branch_mode, quick)
    plot_equilibrium(ax, eq)
    style(ax)
    fig.tight_layout()
    common.save(fig, out, "fig2b")
    plt.close(fig)
    common.write_csv(out / "fig2b.csv", SERIES_COLUMNS, rows)
    common.write_csv(out / "fig2b_onset.csv", ONSET_COLUMNS, onset)
    return {"onset": onset, "equilibrium_overlaid": bool(eq)}


def main(argv=None) -> int:
    ap = common.parser(__doc__)
    ap.add_argument("--branch", choices=("auto", "none"), default="auto")
    args = ap.parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    recs, k = compute(out, args.quick, args.workers)
    info = write(recs, k, out, args.branch, args.quick)
    for o in info["onset"]:
        print(
            f"fig2b: alpha = {o['alpha']:g}: E = {o['E']:.3f}, "
            f"Omega_c = {common.pm(o['Omega_c'], o['Omega_c_error'], 'rad/s')}, "
            f"C_c = {common.pm(o['C_c'], o['C_c_error'])}, direction = {o['direction']}"
        )
    if not info["equilibrium_overlaid"]:
        print("fig2b: equilibrium branch not overlaid (--branch none)")
    print(f"fig2b: wrote {out}/fig2b.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
