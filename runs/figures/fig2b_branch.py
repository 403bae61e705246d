"""Main-text Fig. 2(b): equilibrium branches Ym(Omega) of the ``cantilever_straight`` scene.

Quasi-static FE branches (``runs.branch`` / ``fem.continuation``; inertia, damping and Coriolis
not assembled): the perfect problem (alpha = 0: the straight branch, its pitchfork, both
bifurcated branches, each named by the sign of Ym it ends at) and the imperfect ones with the
Euler number E = k alpha of a ramp at alpha = 1.5, 5, 10 rad/s^2 held (C = k Omega^2). Stable
solid, unstable dashed, the bifurcation marked x. Optional dynamic overlay: ``--dynamic DIR``
(repeatable) plots Omega, Ym of DIR/timeseries.csv written by ``gyrorod run``. ``fig2b`` overlays
the perfect branches (and computes them if this script has not run).

    python -m runs.figures.fig2b_branch [--out results/figures] [--elements 64] [--quick]
                                        [--dynamic results/cantilever_straight-fe]

``--quick``: 16 elements. Writes fig2b_branch.png, fig2b_branch.pdf and fig2b_branch.csv
(alpha, branch, Omega, C, E, Ym, stable, lam_min, elements).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from postprocess.io import read_timeseries, write_csv
from postprocess.plots import STABLE, UNSTABLE
from runs.equilibrium.branch import branch_scene, plot_branches
from runs.figures import _common as common
from runs.scene import load_scene, resolve_scene_path

ALPHAS = (1.5, 5.0, 10.0)
ELEMENTS, QUICK_ELEMENTS = 64, 16
COLUMNS = ["alpha", "branch", "Omega", "C", "E", "Ym", "stable", "lam_min", "elements"]


def compute(elements: int = ELEMENTS, omega_end: float = 15.0):
    scene = load_scene(resolve_scene_path("cantilever_straight"))
    out = {}
    br, _, _ = branch_scene(
        scene, "Omega", omega_end, 0.0, alpha=0.0, elements=elements, switch=True, ds_max=0.02
    )
    out[0.0] = br
    for a in ALPHAS:
        br, _, _ = branch_scene(
            scene, "Omega", omega_end, 0.0, alpha=a, elements=elements, ds_max=0.02
        )
        out[a] = br
    return scene, out


def rows(result, elements: int) -> list[dict]:
    """The CSV's rows: every point of every branch."""
    return [
        {
            "alpha": a,
            "branch": lab,
            "Omega": pt.p,
            "C": pt.C,
            "E": pt.E,
            "Ym": pt.Ym,
            "stable": int(bool(pt.stable)),
            "lam_min": pt.lam_min,
            "elements": elements,
        }
        for a, brs in result.items()
        for lab, b in brs.items()
        for pt in b.points
    ]


def _overlay_dynamic(ax, d: Path, j: int):
    """A run's Omega, Ym (dotted), in its alpha's colour; its legend handle."""
    import tomllib

    cols = read_timeseries(Path(d) / "timeseries.csv")
    col = f"C{j + 4}"
    try:  # same colour as the quasi-static branch of the run's alpha
        a = float(tomllib.load(open(Path(d) / "scene.toml", "rb"))["loading"]["alpha"])
        if a in ALPHAS:
            col = f"C{ALPHAS.index(a)}"
    except (OSError, KeyError, ValueError):
        a = None
    lab = rf"dynamic run, $\alpha$ = {a:g} rad/s$^2$" if a is not None else f"dynamic: {d}"
    return ax.plot(cols["Omega"], cols["Ym"], ":", color=col, label=lab)[0]


def write(scene, result, out: Path, dynamic=(), elements: int = ELEMENTS):
    from matplotlib.lines import Line2D

    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "fig2b_branch.csv", COLUMNS, rows(result, elements))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    k = scene.groups().centrifugal_per_omega2
    handles = [Line2D([], [], color="k", label=r"$\alpha$ = 0 (perfect beam)")]
    plot_branches(result[0.0], None, "Omega", ax=ax, color="k")
    for i, a in enumerate(ALPHAS):
        plot_branches(result[a], None, "Omega", ax=ax, color=f"C{i}")
        lab = rf"$\alpha$ = {a:g} rad/s$^2$ held ($\mathcal{{E}}$ = {k * a:.3f})"
        handles.append(Line2D([], [], color=f"C{i}", label=lab))
    handles += [_overlay_dynamic(ax, d, j) for j, d in enumerate(dynamic)]
    handles += [
        Line2D([], [], color="0.3", **STABLE, label="stable"),
        Line2D([], [], color="0.3", **UNSTABLE, label="unstable"),
        Line2D([], [], color="k", marker="x", ls="none", label="pitchfork"),
    ]
    ax.set_xlim(5.0, 15.0)
    ax.set_title(f"{scene.name}: quasi-static equilibria (FE, {elements} elements)", fontsize=9)
    ax.legend(handles=handles, fontsize=7, loc="upper left")
    fig.tight_layout()
    common.save(fig, out, "fig2b_branch")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/figures")
    ap.add_argument("--elements", type=int, default=None, help=f"default {ELEMENTS}")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_ELEMENTS} elements (tests)")
    ap.add_argument(
        "--dynamic",
        action="append",
        default=[],
        help="a gyrorod run output directory (timeseries.csv) to overlay",
    )
    args = ap.parse_args(argv)
    n = args.elements or (QUICK_ELEMENTS if args.quick else ELEMENTS)
    tm = common.Timer()
    scene, result = compute(n)
    write(scene, result, Path(args.out), args.dynamic, elements=n)
    ev = [e for e in result[0.0]["main"].events if e.kind == "bifurcation"]
    if ev:
        print(
            f"fig2b_branch: perfect beam: pitchfork at Omega = {ev[0].p:.5g} rad/s ({n} elements)"
        )
    print(f"fig2b_branch: wrote {args.out}/fig2b_branch.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
