"""Main-text Fig. 3(c): post-buckled deflection Ym(C = 15) vs E for five natural curvatures.

    python -m runs.figures.fig3c [--out results/figures] [--quick]

Runs: the ``cantilever_curved_plus`` beam (VPS32, L = 40 mm, h = 1.85 mm, R = 350 mm; protocol
Omega_0 = 5 -> Omega_e = 15 rad/s) with kappa0_hat = kappa0 L in {0.06, 0.08, 0.1, 0.13, 0.2}
(kappa0 = kappa0_hat / 0.04 m = 1.5, 2, 2.5, 3.25, 5 1/m) and alpha = 1, 2, ..., 15 rad/s^2
(E = k alpha = 0.079 ... 1.18, k = 0.0789 s^2): 75 FE runs (16 P2 elements, 2 ms).
C = 15 is reached at Omega = 13.8 rad/s, inside the constant-alpha part of every ramp (the
final jerk interval starts at Omega >= 15 - alpha t_j / 2 = 14.25 rad/s at alpha = 15).
Ym(C = 15) is interpolated linearly in the stored time series (10 ms spacing) at the first
time C reaches 15. ``--quick``: 8 elements, 4 ms, 0.5 s hold, kappa0_hat = 0.06, 0.2 and
alpha = 1, 8, 15. The alpha grid is the bracketing scan of Fig. 3(d) (same store points).

Writes ``fig3c.png/.pdf`` and ``fig3c.csv`` (kappa0_hat, kappa0, alpha, E, Ym_C15, C_c,
direction, complete), and ``fig3c_crossings.csv``: per kappa0_hat the E where Ym(C = 15)
changes sign (linear interpolation between grid neighbours; a cross-check of Fig. 3(d)).

Paper's figure: Ym(C = 15) goes from + (with the curvature, towards +y) at small E to -
(towards -y, the Euler force) at large E; the transition moves to larger E as kappa0_hat grows
(experiments: symbols, simulations: curves).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from postprocess.metrics import value_at
from runs.figures import _common as common

SCENE = "cantilever_curved_plus"
KHATS = (0.06, 0.08, 0.1, 0.13, 0.2)
ALPHA_LO, ALPHA_HI, ALPHA_N = 1.0, 15.0, 15
QUICK_KHATS = (0.06, 0.2)
QUICK_ALPHA_N = 3


def kappa0(khat: float) -> float:
    return float(f"{khat / common.L_STRAIGHT:.12g}")


def alpha_grid(quick: bool = False) -> list[float]:
    n = QUICK_ALPHA_N if quick else ALPHA_N
    return [float(f"{a:.12g}") for a in np.linspace(ALPHA_LO, ALPHA_HI, n)]


def sets(quick: bool = False) -> list[str]:
    return list(common.CANTILEVER_QUICK_SETS if quick else common.CANTILEVER_SETS)


def compute(out: Path, quick: bool = False, workers: int = 2):
    khats = QUICK_KHATS if quick else KHATS
    grid = [
        "geometry.natural_curvature=" + ",".join(repr(kappa0(k)) for k in khats),
        "loading.alpha=" + ",".join(repr(a) for a in alpha_grid(quick)),
    ]
    recs = common.sweep_points(SCENE, grid, sets(quick), out, workers)
    k = common.groups(SCENE, sets(quick)).centrifugal_per_omega2
    rows = []
    for rec in recs:
        k0 = float(rec["overrides"]["geometry.natural_curvature"])
        a = float(rec["overrides"]["loading.alpha"])
        s = common.series(rec)
        res = rec.get("result") or {}
        ym = value_at(s["C"], s["Ym"], 15.0) if s else math.nan
        rows.append(
            {
                "kappa0_hat": round(k0 * common.L_STRAIGHT, 10),
                "kappa0": k0,
                "alpha": a,
                "E": k * a,
                "Ym_C15": ym,
                "C_c": res.get("C_c"),
                "direction": res.get("direction"),
                "complete": res.get("complete"),
                "error": res.get("error") or rec.get("error"),
            }
        )
    return rows, k


def crossings(rows) -> list[dict]:
    """Per kappa0_hat: the E where Ym(C=15) first changes sign (from the small-E end)."""
    out = []
    for kh in sorted({r["kappa0_hat"] for r in rows}):
        rs = sorted(
            (r for r in rows if r["kappa0_hat"] == kh and not math.isnan(r["Ym_C15"])),
            key=lambda r: r["E"],
        )
        e_x, half, n = None, None, 0
        for r0, r1 in zip(rs, rs[1:], strict=False):
            if np.sign(r0["Ym_C15"]) != np.sign(r1["Ym_C15"]):
                n += 1
                if e_x is None:
                    w = r0["Ym_C15"] / (r0["Ym_C15"] - r1["Ym_C15"])
                    e_x = r0["E"] + w * (r1["E"] - r0["E"])
                    half = 0.5 * (r1["E"] - r0["E"])  # the grid bracket's half width
        out.append({"kappa0_hat": kh, "E_cross": e_x, "E_bracket": half, "sign_changes": n})
    return out


def write(rows, out: Path) -> list[dict]:
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    for i, kh in enumerate(sorted({r["kappa0_hat"] for r in rows})):
        rs = sorted((r for r in rows if r["kappa0_hat"] == kh), key=lambda r: r["E"])
        ax.plot(
            [r["E"] for r in rs],
            [r["Ym_C15"] for r in rs],
            "o-",
            ms=3,
            color=f"C{i}",
            label=rf"$\hat\kappa_0$ = {kh:g}",
        )
    ax.axhline(0, color="0.8", lw=0.6)
    ax.set_xlabel(r"$\mathcal{E}$")
    ax.set_ylabel(r"$Y_\mathrm{m}(\mathcal{C} = 15)$")
    ax.set_title("Fig. 3(c): curved cantilevers, FE simulations", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    common.save(fig, out, "fig3c")
    plt.close(fig)
    common.write_csv(
        out / "fig3c.csv",
        ["kappa0_hat", "kappa0", "alpha", "E", "Ym_C15", "C_c", "direction", "complete", "error"],
        rows,
    )
    cx = crossings(rows)
    common.write_csv(
        out / "fig3c_crossings.csv", ["kappa0_hat", "E_cross", "E_bracket", "sign_changes"], cx
    )
    return cx


def main(argv=None) -> int:
    args = common.parser(__doc__).parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    rows, _ = compute(out, args.quick, args.workers)
    for c in write(rows, out):
        print(
            f"fig3c: kappa0_hat = {c['kappa0_hat']:g}: Ym(C=15) changes sign at "
            f"E = {common.pm(c['E_cross'], c['E_bracket'])} (grid bracket; "
            f"{c['sign_changes']} sign changes)"
        )
    bad = [r for r in rows if r["error"]]
    for r in bad:
        print(f"fig3c: kappa0_hat = {r['kappa0_hat']:g} alpha = {r['alpha']:g}: {r['error']}")
    print(f"fig3c: wrote {out}/fig3c.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
