"""S.M. Fig. 1: the buckling mode and the weakly-nonlinear constants.

The mode phi0(S) for several delta (left) and C*(delta), c1, c2, c3 versus delta (right), shooting
(``fem.weakly_nonlinear``, lines) and FE (``fem.stability``, markers: the SLEPc eigenmode of the FE
linearization about the straight state).

    python -m runs.figures.sm_fig1 [--out results/figures] [--elements 32] [--quick]

``--quick``: 16 elements and 6 values of delta.

Writes sm_fig1.png, sm_fig1.pdf, sm_fig1_modes.csv (S, phi0 per delta, shooting and FE) and
sm_fig1_constants.csv (delta, C*, c1, c2, c3 by shooting and FE, FE relative error of C*).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from runs.figures import _common as common

MODE_DELTAS = (0.0, 0.5, 1.0, 2.0, 3.0, 5.0)


def compute(elements: int = 32, n_delta: int = 26):
    from fem.stability import fe_weakly_nonlinear_constants, linear_buckling
    from fem.static import StaticSystem, straight_cantilever
    from fem.weakly_nonlinear import leading_order, weakly_nonlinear_constants

    sysm = StaticSystem(straight_cantilever(0.0), elements)
    S = np.linspace(0.0, 1.0, 201)
    modes = {"S": S}
    for d in MODE_DELTAS:
        lo = leading_order(d)
        modes[f"shooting_delta{d:g}"] = lo.phi(S)
        res = linear_buckling(d, system=sysm)
        modes[f"fe_delta{d:g}"] = np.interp(S, res.S, res.phi)
        modes.setdefault("_fe_nodes", {})[d] = (res.S, res.phi)
    rows = []
    for d in np.linspace(0.0, 5.0, n_delta):
        ref = weakly_nonlinear_constants(float(d))
        res = linear_buckling(float(d), system=sysm)
        fe = fe_weakly_nonlinear_constants(res)
        rows.append(
            {
                "delta": float(d),
                "C_star_shooting": ref["C_star"],
                "C_star_fe": res.C_star,
                "c1_shooting": ref["c1"],
                "c1_fe": fe["c1"],
                "c2_shooting": ref["c2"],
                "c2_fe": fe["c2"],
                "c3_shooting": ref["c3"],
                "c3_fe": fe["c3"],
                "C_star_rel_error": abs(res.C_star - ref["C_star"]) / ref["C_star"],
                "elements": elements,
            }
        )
    return modes, rows


def plot(modes, rows, stem: Path):
    from matplotlib.lines import Line2D

    from postprocess.plots import panel_letters

    plt = common.pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.6))
    S = modes["S"]
    for i, d in enumerate(MODE_DELTAS):
        a.plot(S, modes[f"shooting_delta{d:g}"], color=f"C{i}", label=rf"$\delta={d:g}$")
        Sn, ph = modes["_fe_nodes"][d]
        step = max(1, len(Sn) // 16)
        a.plot(Sn[::step], ph[::step], "o", color=f"C{i}", ms=3.5, mfc="none")
    a.set_xlabel("S")
    a.set_ylabel(r"$\phi^{(0)}(S)$")
    dl = np.array([r["delta"] for r in rows])
    b2 = b.twinx()
    b.plot(dl, [r["C_star_shooting"] for r in rows], "k-", label=r"$C^\star$ (left axis)")
    b.plot(dl, [r["C_star_fe"] for r in rows], "ko", ms=3.5, mfc="none")
    for j, key in enumerate(("c1", "c2", "c3")):
        col = f"C{j + 1}"
        b2.plot(dl, [r[f"{key}_shooting"] for r in rows], "-", color=col, label=rf"$c_{j + 1}$")
        b2.plot(dl, [r[f"{key}_fe"] for r in rows], "s", color=col, ms=3, mfc="none")
    b2.axhline(0.0, color="0.7", lw=0.5)
    b.set_xlabel(r"$\delta = L/R$")
    b.set_ylabel(r"$C^\star$")
    b2.set_ylabel(r"$c_1, c_2, c_3$ (right axis)")
    # the legends below the panels, clear of the curves; each says what lines and markers are
    how = [
        Line2D([], [], color="0.3", label="shooting (lines)"),
        Line2D([], [], color="0.3", marker="o", ls="none", mfc="none", label="FE (markers)"),
    ]
    h1, _ = a.get_legend_handles_labels()
    a.legend(handles=h1 + how, fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    h2 = b.get_legend_handles_labels()[0] + b2.get_legend_handles_labels()[0]
    b.legend(handles=h2 + how, fontsize=8, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    panel_letters((a, b))
    fig.tight_layout()
    common.save(fig, stem.parent, stem.name)
    plt.close(fig)


def write(modes, rows, out: Path):
    out.mkdir(parents=True, exist_ok=True)
    keys = [k for k in modes if not k.startswith("_")]
    write_csv(
        out / "sm_fig1_modes.csv",
        keys,
        [{k: modes[k][i] for k in keys} for i in range(len(modes["S"]))],
    )
    write_csv(out / "sm_fig1_constants.csv", list(rows[0]), rows)
    plot(modes, rows, out / "sm_fig1")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/figures")
    ap.add_argument("--elements", type=int, default=None, help="default 32 (--quick: 16)")
    ap.add_argument("--quick", action="store_true", help="16 elements, 6 delta values (tests)")
    args = ap.parse_args(argv)
    args.elements = args.elements or (16 if args.quick else 32)
    tm = common.Timer()
    modes, rows = compute(args.elements, 6 if args.quick else 26)
    write(modes, rows, Path(args.out))
    worst = max(r["C_star_rel_error"] for r in rows)
    print(
        f"-> {args.out}/sm_fig1.png/.pdf, sm_fig1_modes.csv, sm_fig1_constants.csv "
        f"(max FE rel. error of C*: {worst:.2e} at {args.elements} elements) in {tm}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
