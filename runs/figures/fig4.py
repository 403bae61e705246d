"""Main-text Fig. 4(a, c): snap-through of the pre-arched beam.

The phase diagram in (E, chi) at C_e = 373, and profiles at rest and rotating at
Omega = 15 rad/s.

    python -m runs.figures.fig4 [--out results/figures] [--quick]

(a) Runs: the ``arch`` scene (VPS22, h = 2 mm, R = 700 mm, L = 96.35 mm; protocol Omega_0 = 5
-> Omega_e = 12 rad/s, so C_e = 373; 1 s final hold) with the FE solver at the arch scene's
own settings (adaptive, 32 P2 elements, rho_inf = 0.8) and a 0.3 s hold at Omega_0
(``runs.figures._common``), for chi in {0.02, 0.035, 0.05, 0.07, 0.09}. Per chi,
``runs.sweep`` + ``runs.critical`` scan alpha = 3, 11, 19, 27 rad/s^2 (E = k alpha, k = 2.59
s^2: E = 7.8 ... 70) and bisect the first change of ``snapped`` (the settled reading: the final
hold's mean Ym in the other well; unresolved outcomes refined) from the low end to a
bracket of 2.5 rad/s^2 (6.5 in E). With Omega_0, Omega_e fixed the Euler impulse (alpha x ramp time
= 7 rad/s) is the same for every alpha, so at large alpha the push may be too short to snap (a
second change, reported as ``changes``). Every evaluated run is a point of the phase diagram
(filled: snapped in the settled reading; half filled: snapped and came back, i.e. the first
passage only; open: no snap); E_c (bracket midpoint) is joined by a line. Guide: a
chi^(1/2) law E = A chi^(1/2) with A fitted (least squares) to the E_c found -- the paper's
dashed curve, whose prefactor it does not give.

(c) Profiles: for chi = 0.035 and 0.050, the shape at rest (t = 0, the buckled arch) and after a
slow ramp to Omega = 15 rad/s (alpha = 2 rad/s^2, E = 5.2, below every E_c found; 1 s hold),
from the runs' centreline frames (X, Y in units of L, rotating frame; the inner clamp is at
X = chi, the outer one at X = 1).

``--quick``: 16 elements, 1e-3 s, chi = 0.035, 0.05, scan alpha = 4, 22, 40, tol 18; profiles
with the same coarse numerics.

Writes ``fig4.png/.pdf``, ``fig4a.csv`` (chi, alpha, E, snapped, snapped_first_passage,
outcome_resolved, Ym_final, status, error),
``fig4a_critical.csv`` (chi, E_c, E_lo, E_hi, status, n_runs, A_fit) and ``fig4c.csv``
(chi, state, Omega, S, X, Y).

Paper's figure: (a) snapping above a boundary consistent with E ~ chi^(1/2); (c) the arch at
rest is symmetric, rotating at Omega = 15 rad/s it becomes asymmetric (centrifugal force).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from runs.figures import _common as common

SCENE = "arch"
CHIS = (0.02, 0.035, 0.05, 0.07, 0.09)
QUICK_CHIS = (0.035, 0.05)
SCAN = (3.0, 27.0, 4)
QUICK_SCAN = (4.0, 40.0, 3)
TOL, QUICK_TOL = 2.5, 18.0
PROFILE_CHIS = (0.035, 0.05)
PROFILE_ALPHA = 2.0


def sets(quick: bool) -> list[str]:
    return list(common.ARCH_QUICK_SETS if quick else common.ARCH_SETS)


def compute_a(out: Path, quick: bool = False, workers: int = 2):
    from runs.sweep import run_sweep

    chis = QUICK_CHIS if quick else CHIS
    lo, hi, n = QUICK_SCAN if quick else SCAN
    tol = QUICK_TOL if quick else TOL
    res = run_sweep(
        SCENE,
        ["support.end_shortening=" + ",".join(repr(c) for c in chis)],
        sets(quick),
        solver="fe",
        workers=workers,
        out=common.store_dir(out),
        bisect=f"loading.alpha={lo!r}:{hi!r}:{tol!r}",
        criterion="snapped",
        scan=n,
        evaluate=common.EVALUATOR,
        quiet=True,
    )
    k = common.groups(SCENE, sets(quick)).centrifugal_per_omega2
    pts = []
    for r in res.rows:
        pts.append(
            {
                "chi": float(r["support.end_shortening"]),
                "alpha": float(r["loading.alpha"]),
                "E": k * float(r["loading.alpha"]),
                "snapped": r.get("snapped"),
                "snapped_first_passage": r.get("snapped_first_passage"),
                "outcome_resolved": r.get("outcome_resolved"),
                "refined": r.get("refined") or "",
                "Ym_final": r.get("Ym_final"),
                "status": r.get("status"),
                "error": r.get("error"),
            }
        )
    crit = []
    for c in res.critical:
        ok = c.get("status") == "ok"
        crit.append(
            {
                "chi": float(c["support.end_shortening"]),
                "E_c": k * c["estimate"] if ok else None,
                "E_lo": k * c["lo"] if ok else None,
                "E_hi": k * c["hi"] if ok else None,
                "status": c.get("status"),
                "n_runs": c.get("n_runs"),
                "error": c.get("error"),
            }
        )
    good = [c for c in crit if c["E_c"] is not None]
    A = None
    if good:
        s = np.sqrt([c["chi"] for c in good])
        e = np.array([c["E_c"] for c in good])
        A = float(s @ e / (s @ s))
    for c in crit:
        c["A_fit"] = A
    return pts, sorted(crit, key=lambda c: c["chi"]), A


def compute_c(quick: bool = False):
    from postprocess.io import read_centreline
    from runs.run import run_scene
    from runs.scene import load_scene, resolve_scene_path

    prof = []
    for chi in PROFILE_CHIS:
        sc = load_scene(
            resolve_scene_path(SCENE),
            sets(quick)
            + [
                f"support.end_shortening={chi}",
                "loading.omega_e=15.0",
                f"loading.alpha={PROFILE_ALPHA}",
                "output.fields=['timeseries', 'centreline']",
                "output.frame_interval=0.1",
            ],
        )
        with tempfile.TemporaryDirectory() as d:
            r = run_scene(sc, solver="fe", out_dir=Path(d) / "run", quiet=True)
            cl = read_centreline(Path(d) / "run" / "centreline.npz")
        om = r.columns["Omega"]
        for state, i in (("rest", 0), ("Omega=15", -1)):
            prof.append(
                {
                    "chi": chi,
                    "state": state,
                    "Omega": float(om[0 if i == 0 else -1]),
                    "S": cl["S"],
                    "X": cl["X"][i],
                    "Y": cl["Y"][i],
                    "snapped": r.summary.get("snapped"),
                }
            )
    return prof


def final_points(pts: list[dict]) -> list[dict]:
    """One point per (chi, alpha), the finest run of it.

    Where an unresolved outcome was rerun finer, the finest run's label is the one the
    bisection took; the CSV keeps every level.
    """

    def level(q):
        tol = [
            float(x.split("=")[1])
            for x in q.get("refined", "").split(";")
            if "tolerance" in x or "time_step" in x or "rtol" in x
        ]
        return -tol[0] if tol else -np.inf

    best: dict = {}
    for q in pts:
        key = (q["chi"], q["alpha"])
        if key not in best or level(q) > level(best[key]):
            best[key] = q
    return list(best.values())


OUTCOMES = (
    ("snapped (settled)", lambda q: q["snapped"] is True, "full"),
    (
        "snapped, came back",
        lambda q: q["snapped"] is False and q.get("snapped_first_passage") is True,
        "left",
    ),
    (
        "no snap",
        lambda q: q["snapped"] is False and q.get("snapped_first_passage") is not True,
        "none",
    ),
)
"""Panel (a)'s markers: (label, which points, fill style). The settled reading decides filled
or open; a snap that came back (first passage only) is half filled, so both readings show."""
POINT_COLUMNS = [
    "chi",
    "alpha",
    "E",
    "snapped",
    "snapped_first_passage",
    "outcome_resolved",
    "refined",
    "Ym_final",
    "status",
    "error",
]
CRITICAL_COLUMNS = ["chi", "E_c", "E_lo", "E_hi", "status", "n_runs", "A_fit", "error"]
PROFILE_COLUMNS = ["chi", "state", "Omega", "S", "X", "Y"]


def plot_outcomes(ax, pts: list[dict]) -> None:
    """Every evaluated (E, chi) by its outcome, and the failed runs."""
    for label, which, fill in OUTCOMES:
        p = [(q["E"], q["chi"]) for q in final_points(pts) if which(q)]
        if p:
            ax.plot(
                *zip(*p, strict=True), "o", color="C3", fillstyle=fill, ms=5, ls="none", label=label
            )
    f = [(q["E"], q["chi"]) for q in pts if q["snapped"] is None]
    if f:
        ax.plot(*zip(*f, strict=True), "kx", label="run failed")


def plot_boundary(ax, crit: list[dict], A) -> None:
    """The bisected E_c(chi) with their brackets, and the fitted E = A chi^(1/2)."""
    g = [c for c in crit if c["E_c"] is not None]
    if g:
        ax.errorbar(
            [c["E_c"] for c in g],
            [c["chi"] for c in g],
            xerr=[[c["E_c"] - c["E_lo"] for c in g], [c["E_hi"] - c["E_c"] for c in g]],
            fmt="-",
            color="0.3",
            lw=1,
            label=r"$\mathcal{E}_c$ (bisection)",
        )
    if A is not None:
        chi = np.linspace(0.01, 0.1, 100)
        ax.plot(
            A * np.sqrt(chi),
            chi,
            "k--",
            lw=1,
            label=rf"$\mathcal{{E}} = {A:.0f}\,\chi^{{1/2}}$ (fit)",
        )


def plot_phase_diagram(ax, pts: list[dict], crit: list[dict], A) -> None:
    """Panel (a): the snapping phase diagram in (E, chi)."""
    plot_outcomes(ax, pts)
    plot_boundary(ax, crit, A)
    ax.set_xlabel(r"$\mathcal{E}$")
    ax.set_ylabel(r"$\chi$")
    ax.set_title(r"(a) snapping, $\mathcal{C}_e$ = 373", fontsize=9)
    ax.set_ylim(0.005, 0.14)  # room above the largest chi for the legend
    ax.legend(fontsize=6.5, loc="upper left", ncol=2)


def plot_profiles(ax, prof: list[dict], chi: float, title: str) -> None:
    """A panel (c): one chi's centreline at rest and rotating."""
    for p in prof:
        if p["chi"] != chi:
            continue
        rest = p["state"] == "rest"
        ax.plot(
            p["X"],
            p["Y"],
            color="0.25" if rest else "0.65",
            lw=2,
            label="at rest"
            if rest
            else rf"$\Omega$ = {p['Omega']:.0f} rad/s" + (" (snapped)" if p["snapped"] else ""),
        )
    ax.set_ylim(-0.01, 0.2)  # y exaggerated ~3x against x
    ax.set_xlabel(r"$X$ = x/L (rotating frame, outer clamp at 1)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left")


def write_csvs(pts: list[dict], crit: list[dict], prof: list[dict], out: Path) -> None:
    """``fig4a.csv`` (every run), ``fig4a_critical.csv``, ``fig4c.csv`` (one row per node)."""
    common.write_csv(out / "fig4a.csv", POINT_COLUMNS, pts)
    common.write_csv(out / "fig4a_critical.csv", CRITICAL_COLUMNS, crit)
    rows = [
        {
            "chi": p["chi"],
            "state": p["state"],
            "Omega": p["Omega"],
            "S": float(s),
            "X": float(x),
            "Y": float(y),
        }
        for p in prof
        for s, x, y in zip(p["S"], p["X"], p["Y"], strict=True)
    ]
    common.write_csv(out / "fig4c.csv", PROFILE_COLUMNS, rows)


def write(pts, crit, A, prof, out: Path):
    """Draw ``fig4.png/.pdf`` (panels a, c1, c2) and write its three CSVs."""
    plt = common.pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.6), gridspec_kw={"width_ratios": [1.3, 1, 1]})
    plot_phase_diagram(axs[0], pts, crit, A)
    for j, chi in enumerate(PROFILE_CHIS):
        plot_profiles(axs[1 + j], prof, chi, rf"(c{j + 1}) $\chi$ = {chi:.3f}")
    axs[1].set_ylabel(r"$Y$ = y/L (scale exaggerated)")
    fig.tight_layout()
    common.save(fig, out, "fig4")
    plt.close(fig)
    write_csvs(pts, crit, prof, out)


def main(argv=None) -> int:
    ap = common.parser(__doc__)
    ap.add_argument("--skip-profiles", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    pts, crit, A = compute_a(out, args.quick, args.workers)
    prof = [] if args.skip_profiles else compute_c(args.quick)
    write(pts, crit, A, prof, out)
    for c in crit:
        print(
            f"fig4: chi = {c['chi']:g}: E_c = {common.bracketed(c['E_c'], c['E_lo'], c['E_hi'])} "
            f"({c['status']}, {c['n_runs']} runs)"
        )
    print("fig4: E = A chi^(1/2) fit: A = " + ("none" if A is None else f"{A:.3g}"))
    good = [c for c in crit if c["E_c"] is not None]
    if len(good) >= 2:
        slope = np.polyfit(np.log([c["chi"] for c in good]), np.log([c["E_c"] for c in good]), 1)
        print(f"fig4: log-log slope of E_c against chi (least squares): {slope[0]:.3f}")
    for p in prof:
        print(
            f"fig4: chi = {p['chi']}: {p['state']}: Omega = {p['Omega']:.2f}, "
            f"max|Y| = {np.abs(p['Y']).max():.4f}, snapped = {p['snapped']}"
        )
    print(f"fig4: wrote {out}/fig4.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
