"""Main-text Fig. 2(d): critical centrifugal number C_c vs Euler number E, three models.

    python -m runs.figures.fig2d [--out results/figures] [--quick]

Runs: the ``cantilever_straight`` scene (FE, 16 P2 elements, 2 ms; protocol Omega_0 = 5 ->
Omega_e = 15 rad/s) at alpha in ALPHAS = {0.5, 1, 1.5, 2.5, 5, 7.5, 10, 15, 20} rad/s^2
(E = k alpha, k = C/Omega^2 = 0.0789 s^2: E = 0.039 ... 1.58), for

(i)   the full dynamic model;
(ii)  quasi-static with the Euler force: ``physics.inertia = false`` (no inertia, Coriolis or
      damping) following the same Omega(t) program, so E enters through dOmega/dt;
(iii) dynamic without the Euler force: ``physics.euler = false``. The straight beam then has
      no imperfection at all (y = 0 is an exact solution and the run stays at |Ym| ~ 1e-3), so
      a tiny seed curvature kappa0 = 0.0025 1/m (kappa0_hat = 1e-4, about 1/100 of the
      smallest Euler "imperfection" c1 E here) is added, and Omega_e is raised to 20 rad/s
      (C_e = 31.6) so that the delayed onset happens within the ramp; the ramp below
      Omega = 15 is the same program as in (i), (ii).

C_c is where |Ym| first reaches 0.15 (the run's ``C_c``, the paper's rule) when that crossing
is a buckling onset. When it is a transient swing (``onset = "transient"``: |Ym| falls back
below 0.15 while C still grows, ``postprocess.metrics.classify_onset``) the curve goes through
the run's buckling onset instead (its lasting crossing, ``C_c_buckling``) and the transient
crossing is drawn apart as a red cross, joined to it by a thin line: it is a property of
the model with the 0.15 rule, not an onset. The dotted line is C*(delta) of the
weakly-nonlinear analysis at the scene's delta (``fem.weakly_nonlinear``). ``--quick``: 8
elements, 4 ms, 0.5 s hold, 3 alpha values. These runs (model (i)) are shared with Figs. 2(b)
and 2(c) through the point store.

Writes ``fig2d.png/.pdf`` and ``fig2d.csv`` (model, alpha, E, C_c: the first crossing, onset:
buckling or transient, C_c_buckling: the buckling onset plotted, C_c_quasistatic: the
quasi-static onset under the same Omega(t) of a transient run, Omega_c, direction, complete,
error).

Paper's figure: full (squares) and quasi-static (triangles) simulations agree with the
experiments, C_c decreasing with E; the simulations without the Euler force (circles) deviate
significantly (inset), i.e. the Euler-force imperfection, not the unsteadiness, sets the onset.
"""

from __future__ import annotations

import sys
from pathlib import Path

from runs.figures import _common as common

SCENE = "cantilever_straight"
ALPHAS = (0.5, 1.0, 1.5, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0)
QUICK_ALPHAS = (1.5, 5.0, 10.0)
SEED_KAPPA0 = 0.0025
MODELS = {
    "full": ((), "full dynamic model"),
    "quasistatic": (("physics.inertia=false",), "quasi-static, with Euler force"),
    "no_euler": (
        (
            "physics.euler=false",
            f"geometry.natural_curvature={SEED_KAPPA0}",
            "loading.omega_e=20.0",
        ),
        r"dynamic, Euler force omitted ($\hat\kappa_0$ = 1e-4 seed)",
    ),
}


def compute(out: Path, quick: bool = False, workers: int = 2, alphas=None):
    alphas = alphas or (QUICK_ALPHAS if quick else ALPHAS)
    base = common.CANTILEVER_QUICK_SETS if quick else common.CANTILEVER_SETS
    grid = ["loading.alpha=" + ",".join(f"{a}" for a in alphas)]
    recs = {
        m: common.sweep_points(SCENE, grid, list(base) + list(extra), out, workers)
        for m, (extra, _) in MODELS.items()
    }
    k = common.groups(SCENE, base).centrifugal_per_omega2
    delta = common.groups(SCENE, base).delta
    return recs, k, delta


def c_star(delta: float) -> float | None:
    try:
        from fem.weakly_nonlinear import weakly_nonlinear_constants

        return float(weakly_nonlinear_constants(delta)["C_star"])
    except Exception as exc:  # noqa: BLE001 - the guide line is optional
        print(f"fig2d: no C*(delta) line: {exc}", file=sys.stderr)
        return None


COLUMNS = [
    "model",
    "alpha",
    "E",
    "C_c",
    "C_c_error",
    "onset",
    "C_c_buckling",
    "C_c_quasistatic",
    "Omega_c",
    "direction",
    "complete",
    "error",
]
MARKS = {"full": ("s", "C0"), "quasistatic": ("^", "C1"), "no_euler": ("o", "C2")}
"""Marker and colour of each model's curve."""


def onset_rows(recs, k) -> list[dict]:
    """One row of ``fig2d.csv`` per run of every model, in the records' order."""
    rows = []
    for m, rs in recs.items():
        for rec in rs:
            a = float(rec["overrides"]["loading.alpha"])
            res = rec.get("result") or {}
            rows.append(
                {
                    "model": m,
                    "alpha": a,
                    "E": k * a,
                    "C_c": res.get("C_c"),
                    "C_c_error": common.estimated(res, "C_c"),
                    "onset": res.get("onset"),
                    "C_c_buckling": res.get("C_c_buckling"),
                    "C_c_quasistatic": res.get("C_c_quasistatic"),
                    "Omega_c": res.get("Omega_c"),
                    "direction": res.get("direction"),
                    "complete": res.get("complete"),
                    "error": res.get("error") or rec.get("error"),
                }
            )
    return rows


def plot_model(ax, m: str, label: str, rows: list[dict]) -> None:
    """A model's buckling onsets C_c(E) as a curve, its transient first crossings apart."""
    mine = [r for r in rows if r["model"] == m]
    pts = [(r["E"], r["C_c_buckling"]) for r in mine if r["C_c_buckling"] is not None]
    mk, col = MARKS[m]
    if pts:
        e, c = zip(*pts, strict=True)
        ax.plot(
            e, c, mk + "-", color=col, mfc="none" if m == "no_euler" else col, label=label, lw=0.8
        )
    for r in mine:  # the transient first crossings, apart from the curve
        if r["onset"] != "transient":
            continue
        if r["C_c_buckling"] is not None:
            ax.plot([r["E"], r["E"]], [r["C_c"], r["C_c_buckling"]], color="C3", lw=0.5, ls=":")
        common.mark_transient(ax, r["E"], r["C_c"], ms=7)


def write(recs, k, delta, out: Path, cs: float | None = None) -> list[dict]:
    """Draw ``fig2d.png/.pdf`` from the three models' records and write ``fig2d.csv``.

    ``cs`` is the C*(delta) guide line's value; None: computed from ``delta`` (a continuation
    of a few seconds).

    Returns:
        The rows of ``fig2d.csv``.
    """
    rows = onset_rows(recs, k)
    cs = c_star(delta) if cs is None else cs
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 5.0), layout="constrained")
    for m, (_, lab) in MODELS.items():
        plot_model(ax, m, lab, rows)
    if cs is not None:
        ax.axhline(
            cs,
            color="k",
            ls=":",
            lw=0.8,
            label=rf"$\mathcal{{C}}^\star(\delta={delta:.3f})$ = {cs:.2f}",
        )
    ax.set_xlabel(r"$\mathcal{E}$")
    ax.set_ylabel(r"$\mathcal{C}_c$ (buckling onset, $|Y_\mathrm{m}|$ = 0.15)")
    ax.set_title("Fig. 2(d): straight cantilever, FE simulations", fontsize=9)
    fig.legend(fontsize=6.5, loc="outside lower center")
    common.save(fig, out, "fig2d")
    plt.close(fig)
    common.write_csv(out / "fig2d.csv", COLUMNS, rows)
    return rows


def main(argv=None) -> int:
    args = common.parser(__doc__).parse_args(argv)
    out = Path(args.out)
    tm = common.Timer()
    recs, k, delta = compute(out, args.quick, args.workers)
    for r in write(recs, k, delta, out):
        cc = common.pm(r["C_c"], r["C_c_error"])
        tr = (
            f" (transient; buckling onset {r['C_c_buckling']:.4g}, "
            f"quasi-static {r['C_c_quasistatic']:.4g})"
            if r["onset"] == "transient"
            else ""
        )
        err = f"  [{r['error']}]" if r["error"] else ""
        print(
            f"fig2d: {r['model']:12s} alpha = {r['alpha']:5g} E = {r['E']:.3f} C_c = {cc}{tr}{err}"
        )
    print(f"fig2d: wrote {out}/fig2d.png/.pdf/.csv in {tm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
