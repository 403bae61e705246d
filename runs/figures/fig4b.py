"""Main-text Fig. 4(b): critical Euler number for snapping E_c vs chi, for several C_e.

    python -m runs.figures.fig4b [--out results/figures] [--quick] [--workers K]
        [--protocol paper|from-rest|same-increment] [--chis 0.035,0.07] [--c-e 151,373,605]

``--protocol`` picks a reading of the arches' protocol the paper leaves open (:data:`PROTOCOLS`);
``--chis`` and ``--c-e`` run a part of the grid. Every E_c is also given as E read from the
ramp's mean dOmega/dt instead of its plateau alpha (columns ``*_mean``, the figure's right panel).

Runs: the ``arch`` scene with the arch numerics of ``runs.figures._common`` (FE at the arch
scene's own adaptive settings, 0.3 s hold), Omega_e = (C_e / k)^(1/2) for the paper's
C_e in {151, 198, 250, 309, 373, 445, 522, 605} (k = C/Omega^2 = 2.59 s^2), and chi in
{0.02, 0.035, 0.05, 0.07} (~220 runs). Per point, ``runs.critical`` scans alpha = 3, 11, 19,
27 rad/s^2 and bisects the first change of ``snapped`` to a bracket of 1 rad/s^2 (2.6 in E),
sharing the point store with ``fig4``. At C_e = 151 the ramp from Omega_0 = 5 rad/s is too
short for alpha > 26.35 rad/s^2 (the jerk intervals would overlap), so that column scans
alpha = 3 ... 26.

Writes ``fig4b.png/.pdf`` and ``fig4b.csv`` (protocol, C_e, Omega_e, Omega_0, chi, E_c, E_lo,
E_hi, their ``_mean`` readings, status, n_runs); other readings ``fig4b_<protocol>.*``.

Paper's figure: E_c falls modestly as C_e grows, most at the larger chi.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from runs.figures import _common as common
from runs.figures.fig4 import SCENE, sets
from runs.scene import load_scene, resolve_scene_path

C_E = (151, 198, 250, 309, 373, 445, 522, 605)
QUICK_C_E = (151, 605)
CHIS = (0.02, 0.035, 0.05, 0.07)
SCAN, TOL = (3.0, 27.0, 4), 1.0
SHORT_RAMP_C_E, SHORT_RAMP_SCAN = (151,), (3.0, 26.0, 4)  # alpha <= 26.35 there
QUICK_SCAN, QUICK_TOL = (4.0, 40.0, 3), 18.0


PROTOCOLS = ("paper", "from-rest", "same-increment")
"""Readings of the arches' protocol, which the paper leaves open (it gives no Omega_0 for them):

``paper``: the scene's, Omega_0 = 5 rad/s for every C_e (pre-load at 5 rad/s^2, hold), then the
    ramp to Omega_e at alpha;
``from-rest``: Omega_0 = 0, a ramp from rest to Omega_e at alpha (its duration Omega_e / alpha
    + t_j grows with C_e);
``same-increment``: Omega_0 = Omega_e - 7 rad/s (the Fig. 4a increment, 5 -> 12 rad/s) for
    every C_e: at a given alpha the ramp, its duration and its Euler impulse are the same for
    every C_e, and only the centrifugal load differs.
"""
INCREMENT = 7.0  # rad/s: Omega_e - Omega_0 of Fig. 4(a), the same-increment reading's


def omega_0(protocol: str, omega_e: float, scene_omega_0: float) -> float:
    """Omega_0 [rad/s] of a reading (module docstring) at Omega_e."""
    if protocol == "paper":
        return scene_omega_0
    if protocol == "from-rest":
        return 0.0
    if protocol == "same-increment":
        return omega_e - INCREMENT
    raise ValueError(f"protocol: {protocol!r} is not one of {', '.join(PROTOCOLS)}")


def ramp_mean_factor(alpha: float, omega_0_: float, omega_e: float, t_j: float) -> float:
    """The ramp's mean dOmega/dt over alpha.

    (Omega_e - Omega_0) / (alpha Delta t), with Delta t = (Omega_e - Omega_0) / alpha + t_j the
    ramp's duration (SM, loading stage).
    """
    inc = omega_e - omega_0_
    return inc / (alpha * (inc / alpha + t_j))


def compute(
    out: Path, quick: bool = False, workers: int = 2, protocol: str = "paper", chis=None, ces=None
) -> list[dict]:
    from runs.sweep import run_sweep

    g = common.groups(SCENE, sets(quick))
    k = g.centrifugal_per_omega2
    base = load_scene(resolve_scene_path(SCENE), list(sets(quick))).loading
    ces = tuple(ces or (QUICK_C_E if quick else C_E))
    chis = tuple(chis or (CHIS[1::2] if quick else CHIS))
    critical = []
    for ce in ces:
        w = round((ce / k) ** 0.5, 6)
        w0 = omega_0(protocol, w, base.omega_0)
        if protocol == "paper" and ce in SHORT_RAMP_C_E:
            lo, hi, n = SHORT_RAMP_SCAN
        else:
            lo, hi, n = QUICK_SCAN if quick else SCAN
        res = run_sweep(
            SCENE,
            ["support.end_shortening=" + ",".join(repr(c) for c in chis)],
            [*sets(quick), f"loading.omega_e={w!r}", f"loading.omega_0={w0!r}"],
            solver="fe",
            workers=workers,
            out=common.store_dir(out),
            bisect=f"loading.alpha={lo!r}:{hi!r}:{QUICK_TOL if quick else TOL!r}",
            criterion="snapped",
            scan=n,
            evaluate=common.EVALUATOR,
            quiet=True,
        )
        for c in res.critical:
            critical.append((ce, w, w0, c))
    rows = []
    for ce, w, w0, c in critical:
        ok = c.get("status") == "ok"
        row = {
            "protocol": protocol,
            "C_e": ce,
            "Omega_e": w,
            "Omega_0": w0,
            "chi": float(c["support.end_shortening"]),
            "E_c": k * c["estimate"] if ok else None,
            "E_lo": k * c["lo"] if ok else None,
            "E_hi": k * c["hi"] if ok else None,
            "status": c.get("status"),
            "n_runs": c.get("n_runs"),
        }
        # the reading of E from the ramp's mean dOmega/dt instead of its plateau alpha
        for key in ("E_c", "E_lo", "E_hi"):
            a = None if row[key] is None else row[key] / k
            row[key + "_mean"] = (
                None if a is None else row[key] * ramp_mean_factor(a, w0, w, base.jerk_time)
            )
        rows.append(row)
    return sorted(rows, key=lambda r: (r["chi"], r["C_e"]))


def name(protocol: str) -> str:
    """The output files' stem of a reading."""
    return "fig4b" if protocol == "paper" else f"fig4b_{protocol}"


COLUMNS = [
    "protocol",
    "C_e",
    "Omega_e",
    "Omega_0",
    "chi",
    "E_c",
    "E_lo",
    "E_hi",
    "E_c_mean",
    "E_lo_mean",
    "E_hi_mean",
    "status",
    "n_runs",
]
PANELS = (
    ("", r"(b1) $\mathcal{E} = k\,\alpha$ (ramp plateau)"),
    ("_mean", r"(b2) $\mathcal{E} = k\,\overline{\dot\Omega}$ (ramp mean)"),
)
"""The two readings of E: (column suffix, panel title)."""


def plot_panel(ax, rows: list[dict], suffix: str, title: str, cmap) -> None:
    """One reading's E_c(chi), a line per C_e coloured by C_e, with the brackets as error bars."""
    ces = sorted({r["C_e"] for r in rows})
    for i, ce in enumerate(ces):
        # every chi of the C_e, NaN where no threshold was found: the line breaks there
        g = sorted((r for r in rows if r["C_e"] == ce), key=lambda r: r["chi"])
        if not any(r["E_c" + suffix] is not None for r in g):
            continue
        col = {
            k: np.array([np.nan if r[k + suffix] is None else r[k + suffix] for r in g])
            for k in ("E_c", "E_lo", "E_hi")
        }
        ec = col["E_c"]
        ax.errorbar(
            [r["chi"] for r in g],
            ec,
            yerr=[ec - col["E_lo"], col["E_hi"] - ec],
            fmt="o-",
            ms=4,
            capsize=2,
            color=cmap(i / max(len(ces) - 1, 1)),
            label=rf"$\mathcal{{C}}_e$ = {ce:.0f}",
        )
    ax.set_xlabel(r"$\chi$")
    ax.set_title(title, fontsize=9)


def write(rows: list[dict], out: Path, protocol: str = "paper") -> None:
    """Draw ``<stem>.png/.pdf`` (both readings of E) and write ``<stem>.csv`` (:func:`name`)."""
    plt = common.pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(8.4, 3.6), sharey=True)
    for ax, (suffix, title) in zip(axs, PANELS, strict=True):
        plot_panel(ax, rows, suffix, title, plt.get_cmap("viridis"))
    axs[0].set_ylabel(r"$\mathcal{E}_c$ (snapping, settled reading)")
    axs[0].legend(fontsize=6.5, ncol=2)
    fig.suptitle(
        f"Fig. 4(b): critical Euler number for snapping; protocol '{protocol}' "
        "(a gap: no threshold in the scanned range)",
        fontsize=9,
    )
    fig.tight_layout()
    stem = name(protocol)
    common.save(fig, out, stem)
    plt.close(fig)
    common.write_csv(out / f"{stem}.csv", COLUMNS, rows)


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(","))


def main(argv=None) -> int:
    ap = common.parser(__doc__)
    ap.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="paper",
        help="reading of the protocol (module docstring): the scene's Omega_0 = 5 "
        "rad/s, a ramp from rest, or the same increment Omega_e - Omega_0 = "
        "7 rad/s for every C_e",
    )
    ap.add_argument(
        "--chis",
        type=_floats,
        default=None,
        help="comma-separated chi values (default: all of the figure's)",
    )
    ap.add_argument(
        "--c-e",
        type=_floats,
        default=None,
        help="comma-separated C_e values (default: all of the figure's)",
    )
    args = ap.parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    rows = compute(out, args.quick, args.workers, args.protocol, args.chis, args.c_e)
    write(rows, out, args.protocol)
    for r in rows:
        print(
            f"fig4b[{r['protocol']}]: C_e = {r['C_e']:.0f}, chi = {r['chi']:g}: "
            f"E_c = {common.bracketed(r['E_c'], r['E_lo'], r['E_hi'])}, from the ramp mean "
            f"{common.bracketed(r['E_c_mean'], r['E_lo_mean'], r['E_hi_mean'])} "
            f"({r['status']}, {r['n_runs']} runs)"
        )
    print(f"fig4b: wrote {out}/{name(args.protocol)}.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
