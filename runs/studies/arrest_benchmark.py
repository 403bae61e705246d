"""Work-precision through the arrest: an arch's outcome and post-snap Ym against wall time.

The specimen of the snap-through issue (verification case ``archC_alpha50``: VPS22, h = 1.93
mm, L = 93.7 mm, R = 608 mm, chi = 0.05, Omega 5 -> 12 rad/s at alpha = 50 rad/s^2, 2 s hold,
0.5 s final hold), where the outcome is decided by an excursion ~0.17 s after the snap and
fixed FE steps down to 0.25 ms got it wrong. What a user reads, and what is measured for every
run, side by side in one process:

- the outcome, in both readings (first passage; settled: the final hold's mean Ym in the other
  well), and whether the run called it resolved (FE: its outcome check);
- its wall time and its process CPU time (one thread: on a quiet machine the two agree; on a
  loaded one the CPU time is the fairer ratio);
- the snap time and the final hold's mean Ym, against the reference: the stored MoL run of
  the case (N = 100, rtol 1e-7; ``python -m runs.verification.reference --case archC_alpha50``) if
  the source checkout has it, else the finest MoL run of this script.

Families: FE at the arch scene's own settings (adaptive, 32 elements, rho_inf = 0.8, outcome
check and error estimate on: its time includes their companion runs) at tolerances 1e-4, 1e-5
(the scene's), 1e-6, and at 1e-5 without the error estimate; FE at fixed 0.5 ms and 0.125 ms
(the issue's settings, check on); MoL at N = 100, rtol 1e-5 and 1e-6 (the issue's), without an
outcome check or an estimate (the run the issue timed).

    python -m runs.studies.arrest_benchmark [--quick] [--only LABEL ...] [--out DIR]

prints the table and the ratio of the MoL's wall time at rtol 1e-6 to the FE's at the arch
scene's settings, and writes ``arrest.csv``. Long: ~15 minutes (the MoL runs dominate).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from postprocess.io import write_csv
from runs.run import run_scene
from runs.verification.reference import ARCH_RUN_OUTPUT, case_scene, read_reference, source_data_dir

CASE = "archC_alpha50"


def families(quick: bool) -> list[tuple[str, str, str, list[str]]]:
    """(family, label, solver, overrides) of every run."""
    fe = [
        ("FE adaptive", f"tol {tol:g}", "fe", [f"discretization.tolerance={tol}"])
        for tol in ((1e-5,) if quick else (1e-4, 1e-5, 1e-6))
    ]
    # the scene's settings without the error estimate's companions (the outcome check stays)
    fe.append(
        (
            "FE adaptive",
            "tol 1e-05, no estimate",
            "fe",
            ["discretization.tolerance=1e-5", "discretization.error_estimate=false"],
        )
    )
    # and without the outcome check too: the FE as the MoL rows run (no companion at all)
    fe.append(
        (
            "FE adaptive",
            "tol 1e-05, no companions",
            "fe",
            [
                "discretization.tolerance=1e-5",
                "discretization.error_estimate=false",
                "discretization.outcome_check=false",
            ],
        )
    )
    fixed = [
        (
            "FE fixed",
            f"dt {dt * 1e3:g} ms",
            "fe",
            ["discretization.adaptive=false", f"discretization.time_step={dt}"],
        )
        for dt in ((5e-4,) if quick else (5e-4, 1.25e-4))
    ]
    mol = [
        (
            "MoL",
            f"N 100, rtol {rtol:g}",
            "mol",
            [
                "discretization.elements=100",
                f"discretization.rtol={rtol}",
                "discretization.atol=1e-8",
                "discretization.outcome_check=false",
                "discretization.error_estimate=false",
            ],
        )
        for rtol in ((1e-5,) if quick else (1e-5, 1e-6))
    ]
    return [*fe, *fixed, *mol]


def measure(solver: str, sets: list[str]) -> dict:
    """One run of the specimen: outcome, snap time, final-hold mean, wall time (check incl.)."""
    # (the whole final hold: its mean is compared, and its steps are what this measures)
    whole = "discretization.stop_at_certificate=false"
    sc = case_scene(CASE, [*ARCH_RUN_OUTPUT, whole, *sets])
    cpu = time.process_time()
    res = run_scene(sc, solver=solver, out_dir=None, quiet=True)
    cpu = time.process_time() - cpu
    s = res.summary
    check = s.get("outcome_check") or {}
    return {
        "first_passage": s["snapped_first_passage"],
        "snapped": s["snapped"],
        "t_snap": s["t_snap"],
        "post_mean": s["Ym_post_mean"],
        "resolved": s.get("outcome_resolved"),
        "steps": (s.get("solver_stats") or {}).get("steps"),
        "wall_time": s["wall_time"] + check.get("wall_time", 0.0),
        "cpu_time": cpu,
    }


def reference_outcome(rows: list[dict]) -> tuple[dict, str]:
    """The stored MoL reference's outcome, or the finest MoL run's here."""
    directory = source_data_dir()
    if directory is not None and (directory / f"{CASE}.json").exists():
        o = read_reference(CASE, directory)[1]["outcome"]
        return (
            {
                "first_passage": o["first_passage"],
                "snapped": o["snapped"],
                "t_snap": o["t_snap"],
                "post_mean": o["Ym_post_mean"],
            },
            "stored MoL reference (N = 100, rtol 1e-7)",
        )
    mol = [r for r in rows if r["family"] == "MoL"]
    return mol[-1], f"MoL {mol[-1]['label']} (this run)"


def main(argv=None) -> int:
    """Run the families, print the table and the wall-time ratio, write ``arrest.csv``."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.arrest_benchmark", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--out", default="results/arrest_benchmark", help="output directory")
    ap.add_argument("--quick", action="store_true", help="one run per family (a smoke run)")
    ap.add_argument(
        "--only",
        nargs="+",
        metavar="LABEL",
        default=None,
        help="run only the rows with these settings labels, e.g. 'tol 1e-05' 'N 100, rtol 1e-06'",
    )
    args = ap.parse_args(argv)
    chosen = families(args.quick)
    if args.only:
        unknown = set(args.only) - {label for _, label, _, _ in chosen}
        if unknown:
            ap.error(
                f"--only: no row labelled {sorted(unknown)}; the labels are "
                + ", ".join(repr(label) for _, label, _, _ in chosen)
            )
        chosen = [f for f in chosen if f[1] in args.only]
    rows = []
    for family, label, solver, sets in chosen:
        r = {"family": family, "label": label, **measure(solver, sets)}
        rows.append(r)
        print(f"  {family:12s} {label:20s} wall {r['wall_time']:7.1f} s", flush=True)
    _print_table(rows)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cols = (
        "family",
        "label",
        "first_passage",
        "snapped",
        "t_snap",
        "post_mean",
        "post_mean_error",
        "resolved",
        "steps",
        "wall_time",
        "cpu_time",
    )
    write_csv(out / "arrest.csv", cols, rows)
    return 0


_YN = {True: "yes", False: "no", None: "-"}


def _print_table(rows: list[dict]) -> None:
    """Print each row against the reference outcome, then the MoL / FE wall-time ratios.

    Adds each row's ``post_mean_error``.
    """
    ref, ref_label = reference_outcome(rows)
    yn = _YN
    print(
        f"\nThe issue's specimen ({CASE}); reference: {ref_label}: first passage "
        f"{yn[ref['first_passage']]}, settled {yn[ref['snapped']]}, t_snap "
        f"{ref['t_snap']:.4f} s, final-hold mean Ym {ref['post_mean']:+.4f}.\n"
    )
    print(
        "| family | settings | outcome right (first passage / settled) | t_snap error [ms] "
        "| final-hold mean Ym (error) | resolved | steps | wall [s] | CPU [s] |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    for r in rows:
        right = (
            f"{yn[r['first_passage'] == ref['first_passage']]} / "
            f"{yn[r['snapped'] == ref['snapped']]}"
        )
        dts = (
            "-"
            if r["t_snap"] is None or ref["t_snap"] is None
            else f"{abs(r['t_snap'] - ref['t_snap']) * 1e3:.2f}"
        )
        r["post_mean_error"] = abs(r["post_mean"] - ref["post_mean"])
        print(
            f"| {r['family']} | {r['label']} | {right} | {dts} | {r['post_mean']:+.3f} "
            f"({r['post_mean_error']:.3f}) | {yn[r['resolved']]} | {r['steps'] or '-'} | "
            f"{r['wall_time']:.1f} | {r['cpu_time']:.1f} |"
        )
    mol = ([r for r in rows if r["family"] == "MoL"] or [None])[-1]
    for label, what in (
        ("tol 1e-05", "check and estimate included"),
        ("tol 1e-05, no estimate", "check included"),
        ("tol 1e-05, no companions", "no companions, as the MoL runs"),
    ):
        fe = next((r for r in rows if r["label"] == label), None)
        if fe is not None and mol is not None:
            print(
                f"MoL ({mol['label']}) / FE (arch scene's settings, {what}): wall time "
                f"{mol['wall_time'] / fe['wall_time']:.1f}, CPU time "
                f"{mol['cpu_time'] / fe['cpu_time']:.1f}"
            )


if __name__ == "__main__":
    raise SystemExit(main())
