"""Main-text Fig. 2(c): heatmap of Ym over (Omega, alpha) for the straight cantilever.

    python -m runs.figures.fig2c [--out results/figures] [--quick]

Runs: the ``cantilever_straight`` scene (FE, 16 P2 elements, 2 ms; protocol Omega_0 = 5 ->
Omega_e = 15 rad/s) at the 9 ramp accelerations of Fig. 2(d), alpha = 0.5, 1, 1.5, 2.5, 5,
7.5, 10, 15, 20 rad/s^2 (the same store points as Fig. 2(d)'s full model and Fig. 2(b)).
Each run's Ym during the ramp (from the last sample at Omega_0 on) is interpolated onto a
uniform Omega grid (5 ... 15 rad/s, 201 values); each alpha is one row of the map (rows
centred on their alpha, the axis is logarithmic). Stars: the buckling onset Omega_c
(|Ym| = 0.15 reached for good); where the first crossing was a transient swing
(``runs.onset``), a red cross marks it and the star is at the lasting crossing.
``--quick``: 8 elements, 4 ms, 0.5 s hold, alpha = 1.5, 5, 10.

Writes ``fig2c.png/.pdf`` and ``fig2c.csv`` (alpha, E, Omega, Ym: the gridded map) and
``fig2c_onset.csv`` (alpha, E, Omega_c, C_c: the first crossing; onset: buckling or
transient; Omega_c_buckling, C_c_buckling: the lasting crossing).

Paper's figure: the experimental map; the onset (stars) moves to lower Omega as alpha grows
and the transition is smoother at high alpha; the deflection is negative (towards -y).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from runs.figures import _common as common
from runs.figures import fig2d

SCENE = "cantilever_straight"
OMEGA = np.linspace(5.0, 15.0, 201)


def compute(out: Path, quick: bool = False, workers: int = 2):
    alphas = fig2d.QUICK_ALPHAS if quick else fig2d.ALPHAS
    sets = common.CANTILEVER_QUICK_SETS if quick else common.CANTILEVER_SETS
    recs = common.sweep_points(
        SCENE, ["loading.alpha=" + ",".join(f"{a}" for a in alphas)], sets, out, workers
    )
    k = common.groups(SCENE, sets).centrifugal_per_omega2
    alph, maps, onset = [], [], []
    for rec in recs:
        a = float(rec["overrides"]["loading.alpha"])
        s = common.series(rec)
        res = rec.get("result") or {}
        if not s:
            print(f"fig2c: alpha = {a}: {rec['status']} {rec.get('error')}", file=sys.stderr)
            continue
        om0 = float(s["Omega"][np.argmax(s["Omega"] >= 5.0 - 1e-9)])
        i0 = int(np.flatnonzero(s["Omega"] <= om0 + 1e-9)[-1])
        om, ym = s["Omega"][i0:], s["Ym"][i0:]
        y = np.interp(OMEGA, om, ym, right=np.nan)
        alph.append(a)
        maps.append(y)
        onset.append(
            {
                "alpha": a,
                "E": k * a,
                "Omega_c": res.get("Omega_c"),
                "Omega_c_error": common.estimated(res, "Omega_c"),
                "C_c": res.get("C_c"),
                "onset": res.get("onset"),
                "Omega_c_buckling": res.get("Omega_c_buckling"),
                "C_c_buckling": res.get("C_c_buckling"),
                "direction": res.get("direction"),
                "direction_buckling": res.get("direction_buckling"),
            }
        )
    return np.array(alph), np.array(maps), onset, k


def write(alph, maps, onset, k, out: Path):
    plt = common.pyplot()
    transient = any(o["onset"] == "transient" for o in onset)
    fig, ax = plt.subplots(figsize=(5.4, 4.1 if transient else 3.8), layout="constrained")
    la = np.log(alph)
    edges = (
        np.r_[la[0] - (la[1] - la[0]) / 2, (la[1:] + la[:-1]) / 2, la[-1] + (la[-1] - la[-2]) / 2]
        if alph.size > 1
        else np.r_[la - 0.5, la + 0.5]
    )
    dO = OMEGA[1] - OMEGA[0]
    oe = np.r_[OMEGA - dO / 2, OMEGA[-1] + dO / 2]
    lim = np.nanmax(np.abs(maps))
    pc = ax.pcolormesh(oe, np.exp(edges), maps, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="flat")
    ax.set_yscale("log")
    ax.set_yticks(alph)
    ax.set_yticklabels([f"{a:g}" for a in alph])
    ax.minorticks_off()
    for o in onset:
        common.mark_onsets(ax, o, "Omega", o["alpha"], "gold", mec="k")
    if transient:
        fig.legend(fontsize=6.5, loc="outside lower center")
    fig.colorbar(pc, ax=ax, label=r"$Y_\mathrm{m}$")
    ax.set_xlabel(r"$\Omega$ [rad/s]")
    ax.set_ylabel(r"$\alpha$ [rad/s$^2$]")
    ax.set_title("Fig. 2(c): straight cantilever, FE simulations", fontsize=9)
    common.save(fig, out, "fig2c")
    plt.close(fig)
    rows = [
        {"alpha": a, "E": k * a, "Omega": float(o), "Ym": float(y)}
        for a, m in zip(alph, maps, strict=True)
        for o, y in zip(OMEGA, m, strict=True)
    ]
    common.write_csv(out / "fig2c.csv", ["alpha", "E", "Omega", "Ym"], rows)
    common.write_csv(
        out / "fig2c_onset.csv",
        ["alpha", "E", "Omega_c", "C_c", "onset", "Omega_c_buckling", "C_c_buckling"],
        onset,
    )


def main(argv=None) -> int:
    args = common.parser(__doc__).parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    alph, maps, onset, k = compute(out, args.quick, args.workers)
    write(alph, maps, onset, k, out)
    for o in onset:
        print(
            f"fig2c: alpha = {o['alpha']:g}: first crossing Omega_c = "
            f"{common.pm(o['Omega_c'], o['Omega_c_error'], 'rad/s')} ({o['onset']})"
        )
    print(f"fig2c: wrote {out}/fig2c.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
