"""Main-text Fig. 2(b): equilibrium branches Ym(Omega) of the ``cantilever_straight`` scene.

Quasi-static FE branches (``runs.branch`` / ``fem.continuation``; inertia, damping and Coriolis
not assembled): the perfect problem (alpha = 0: the straight branch, its pitchfork, both
bifurcated branches) and the imperfect ones with the Euler number E = k alpha of a ramp at
alpha = 1.5, 5, 10 rad/s^2 held (C = k Omega^2). Stable solid, unstable dashed, the
bifurcation marked x. Optional dynamic overlay: ``--dynamic DIR`` (repeatable) plots Omega, Ym of
DIR/timeseries.csv written by ``gyrorod run``.

    python -m runs.figures.fig2b_branch [--out results/figures] [--elements 64]
                                        [--dynamic results/cantilever_straight-fe]

Writes fig2b_branch.png, fig2b_branch.pdf and fig2b_branch.csv (alpha, branch, Omega, C, E, Ym,
stable, lambda_min).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from postprocess.io import read_timeseries, write_csv
from runs.equilibrium.branch import branch_scene, plot_branches
from runs.scene import load_scene, resolve_scene_path

ALPHAS = (1.5, 5.0, 10.0)


def compute(elements: int = 64, omega_end: float = 15.0):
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


def write(scene, result, out: Path, dynamic=()):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    write_csv(
        out / "fig2b_branch.csv",
        ["alpha", "branch", "Omega", "C", "E", "Ym", "stable", "lam_min"],
        [
            {
                "alpha": a,
                "branch": lab,
                "Omega": pt.p,
                "C": pt.C,
                "E": pt.E,
                "Ym": pt.Ym,
                "stable": int(bool(pt.stable)),
                "lam_min": pt.lam_min,
            }
            for a, brs in result.items()
            for lab, b in brs.items()
            for pt in b.points
        ],
    )
    fig, ax = plt.subplots(figsize=(6, 4.2))
    plot_branches(result[0.0], None, "Omega", ax=ax, color="k", label_prefix="alpha=0 ")
    for i, a in enumerate(ALPHAS):
        plot_branches(result[a], None, "Omega", ax=ax, color=f"C{i}", label_prefix=f"alpha={a:g} ")
    for j, d in enumerate(dynamic):
        cols = read_timeseries(Path(d) / "timeseries.csv")
        col = f"C{j + 4}"
        try:  # same colour as the quasi-static branch of the run's alpha
            import tomllib

            a = float(tomllib.load(open(Path(d) / "scene.toml", "rb"))["loading"]["alpha"])
            if a in ALPHAS:
                col = f"C{ALPHAS.index(a)}"
        except (OSError, KeyError, ValueError):
            a = None
        lab = f"dynamic, alpha={a:g}" if a is not None else f"dynamic: {Path(d).name}"
        ax.plot(cols["Omega"], cols["Ym"], ":", color=col, label=lab)
    ax.set_xlim(5.0, 15.0)
    ax.set_title(
        f"{scene.name}: quasi-static equilibria (FE); stable solid, unstable dashed", fontsize=8
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig2b_branch.png", dpi=150)
    fig.savefig(out / "fig2b_branch.pdf")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/figures")
    ap.add_argument("--elements", type=int, default=64)
    ap.add_argument(
        "--dynamic",
        action="append",
        default=[],
        help="a gyrorod run output directory (timeseries.csv) to overlay",
    )
    args = ap.parse_args(argv)
    scene, result = compute(args.elements)
    write(scene, result, Path(args.out), args.dynamic)
    ev = [e for e in result[0.0]["main"].events if e.kind == "bifurcation"]
    if ev:
        print(f"perfect beam: pitchfork at Omega = {ev[0].p:.6g} rad/s")
    print(f"-> {args.out}/fig2b_branch.png/.pdf/.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
