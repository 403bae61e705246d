"""Main-text Fig. 3(d): critical Euler number E_c of the buckling-direction switch vs kappa0_hat.

    python -m runs.figures.fig3d [--out results/figures] [--quick] [--tol 0.05]

Runs: the Fig. 3(c) beams (``cantilever_curved_plus`` with kappa0_hat = 0.06, 0.08, 0.1, 0.13,
0.2; FE, 16 P2 elements, 2 ms). For each kappa0_hat, ``runs.critical`` brackets and bisects
``loading.alpha`` for the switch of the buckling ``direction`` (the sign of Ym where |Ym|
first reaches 0.15): the scan is Fig. 3(c)'s alpha grid 1, 2, ..., 15 rad/s^2 (read back from
the shared point store), then bisection to a bracket of width ``--tol`` in alpha (default
0.05 rad/s^2, i.e. 0.004 in E). E_c = k alpha_c (bracket midpoint, k = C/Omega^2 =
0.0789 s^2); error bars are the final bracket. Bisections at different kappa0_hat run in
parallel (``runs.sweep``).

Weakly-nonlinear lines: E_c = kappa0_hat / c1(delta) from
``fem.weakly_nonlinear.weakly_nonlinear_constants`` at the scene's delta = L/R = 0.114
(solid grey) and at delta = 0 (dashed, 3.59 kappa0_hat, the paper's line). Also shown: the E
where Ym(C = 15) changes sign in Fig. 3(c) (crosses). ``--quick``: 8 elements, 4 ms, 0.5 s hold,
kappa0_hat = 0.06, 0.2, scan alpha = 1, 8, 15, tol 1 rad/s^2.

Writes ``fig3d.png/.pdf`` and ``fig3d.csv`` (kappa0_hat, E_c, E_lo, E_hi, alpha_c, status,
n_runs, changes, E_cross_C15, E_wnl_delta, E_wnl_0, ratio_to_wnl_delta, ratio_to_wnl_0).

Paper's figure: experiments, simulations (solid curve) and the weakly-nonlinear boundary
E ~ 3.59 kappa0_hat (dashed) agree: below the line the beam buckles with its curvature, above
it towards the Euler force.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from runs.figures import _common as common
from runs.figures import fig3c


def compute(out: Path, quick: bool = False, workers: int = 2, tol: float | None = None):
    from runs.sweep import run_sweep

    rows3c, k = fig3c.compute(out, quick, workers)  # fills the scan points
    cross = {c["kappa0_hat"]: c["E_cross"] for c in fig3c.crossings(rows3c)}
    khats = fig3c.QUICK_KHATS if quick else fig3c.KHATS
    alphas = fig3c.alpha_grid(quick)
    tol = tol if tol is not None else (1.0 if quick else 0.05)
    res = run_sweep(
        fig3c.SCENE,
        ["geometry.natural_curvature=" + ",".join(repr(fig3c.kappa0(x)) for x in khats)],
        fig3c.sets(quick),
        solver="fe",
        workers=workers,
        out=common.store_dir(out),
        bisect=f"loading.alpha={alphas[0]!r}:{alphas[-1]!r}:{tol!r}",
        criterion="direction",
        scan=len(alphas),
        evaluate=common.EVALUATOR,
        quiet=True,
    )
    g = common.groups(fig3c.SCENE, fig3c.sets(quick))
    from fem.weakly_nonlinear import weakly_nonlinear_constants

    c1_d = float(weakly_nonlinear_constants(g.delta)["c1"])
    c1_0 = float(weakly_nonlinear_constants(0.0)["c1"])
    rows = []
    for c in res.critical:
        kh = round(float(c["geometry.natural_curvature"]) * common.L_STRAIGHT, 10)
        lo, hi, est = c.get("lo"), c.get("hi"), c.get("estimate")
        ok = c.get("status") == "ok"
        e_c = k * est if ok else None
        rows.append(
            {
                "kappa0_hat": kh,
                "E_c": e_c,
                "E_lo": k * lo if ok else None,
                "E_hi": k * hi if ok else None,
                "alpha_c": est if ok else None,
                "status": c.get("status"),
                "n_runs": c.get("n_runs"),
                "changes": c.get("changes"),
                "E_cross_C15": cross.get(kh),
                "E_wnl_delta": kh / c1_d,
                "E_wnl_0": kh / c1_0,
                "ratio_to_wnl_delta": e_c / (kh / c1_d) if ok else None,
                "ratio_to_wnl_0": e_c / (kh / c1_0) if ok else None,
                "error": c.get("error"),
            }
        )
    rows.sort(key=lambda r: r["kappa0_hat"])
    return rows, {"delta": g.delta, "c1_delta": c1_d, "c1_0": c1_0, "k": k}


COLUMNS = [
    "kappa0_hat",
    "E_c",
    "E_lo",
    "E_hi",
    "alpha_c",
    "status",
    "n_runs",
    "changes",
    "E_cross_C15",
    "E_wnl_delta",
    "E_wnl_0",
    "ratio_to_wnl_delta",
    "ratio_to_wnl_0",
    "error",
]


def plot_simulation(ax, rows: list[dict]) -> None:
    """The bisected E_c with their brackets, and Fig. 3(c)'s sign changes of Ym(C = 15)."""
    ok = [r for r in rows if r["E_c"] is not None]
    if ok:
        kh = np.array([r["kappa0_hat"] for r in ok])
        ec = np.array([r["E_c"] for r in ok])
        err = np.array([[r["E_c"] - r["E_lo"] for r in ok], [r["E_hi"] - r["E_c"] for r in ok]])
        ax.errorbar(
            kh,
            ec,
            yerr=err,
            fmt="o-",
            color="C0",
            ms=4,
            label="FE simulation (bisection, direction at onset)",
        )
    cx = [(r["kappa0_hat"], r["E_cross_C15"]) for r in rows if r["E_cross_C15"] is not None]
    if cx:
        ax.plot(
            *zip(*cx, strict=True),
            "x",
            color="C3",
            label=r"sign change of $Y_\mathrm{m}(\mathcal{C}=15)$",
        )


def plot_weakly_nonlinear(ax, info: dict) -> None:
    """The weakly-nonlinear boundaries E_c = kappa0_hat / c1 at the scene's delta and at 0."""
    x = np.linspace(0, 0.22, 50)
    ax.plot(
        x,
        x / info["c1_delta"],
        "-",
        color="0.5",
        lw=1,
        label=rf"weakly nonlinear, $\delta$ = {info['delta']:.3f}: "
        rf"{1 / info['c1_delta']:.2f} $\hat\kappa_0$",
    )
    ax.plot(
        x,
        x / info["c1_0"],
        "k--",
        lw=1,
        label=rf"weakly nonlinear, $\delta$ = 0: {1 / info['c1_0']:.2f} $\hat\kappa_0$",
    )


def style(ax) -> None:
    """Limits, labels, the two regions' names and the legend."""
    ax.set_xlim(0, 0.22)
    ax.set_ylim(bottom=0)
    ax.set_xlabel(r"$\hat\kappa_0 = \kappa_0 L$")
    ax.set_ylabel(r"$\mathcal{E}_c$")
    ax.text(
        0.03,
        0.9,
        r"buckles towards $-\mathbf{e}_y$ (Euler force)",
        transform=ax.transAxes,
        fontsize=7,
    )
    ax.text(0.55, 0.08, "buckles with its curvature", transform=ax.transAxes, fontsize=7)
    ax.set_title("Fig. 3(d): direction-switch boundary", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(0.0, 0.88))


def write(rows, info, out: Path):
    """Draw ``fig3d.png/.pdf`` from the bisection rows and write them to ``fig3d.csv``."""
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    plot_simulation(ax, rows)
    plot_weakly_nonlinear(ax, info)
    style(ax)
    fig.tight_layout()
    common.save(fig, out, "fig3d")
    plt.close(fig)
    common.write_csv(out / "fig3d.csv", COLUMNS, rows)


def _g(v) -> str:
    return "none" if v is None else f"{v:.3g}"


def main(argv=None) -> int:
    ap = common.parser(__doc__)
    ap.add_argument("--tol", type=float, default=None, help="bisection tolerance in alpha")
    args = ap.parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    rows, info = compute(out, args.quick, args.workers, args.tol)
    write(rows, info, out)
    print(
        f"fig3d: delta = {info['delta']:.4f}: 1/c1 = {1 / info['c1_delta']:.3f} "
        f"(delta = 0: {1 / info['c1_0']:.3f})"
    )
    for r in rows:
        ec = common.bracketed(r["E_c"], r["E_lo"], r["E_hi"])
        print(
            f"fig3d: kappa0_hat = {r['kappa0_hat']:g}: E_c = {ec} [{r['status']}, "
            f"{r['n_runs']} runs, {r['changes']} changes]; E_c/E_wnl(delta) = "
            f"{_g(r['ratio_to_wnl_delta'])}, E_c/(3.59 k) = {_g(r['ratio_to_wnl_0'])}; "
            f"Ym(C=15) sign change at E = {_g(r['E_cross_C15'])}"
        )
    print(f"fig3d: wrote {out}/fig3d.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
