"""How the adaptive arch's error scales with the tolerance through a snap.

The error estimate of adaptive runs (``runs.run.estimate``) assumes the global error grows like
tolerance^(2/3): its companion at 8 x the tolerance has 4 times the run's error. This study
measures that factor on the estimate check's snapping arches (``runs.studies.estimate_check``),
32 elements, each at tolerance tol / 8, tol and 8 tol (tol the arch scene's 1e-5) against a run
at tol / 512 on the same mesh (so only the time error is measured), as max |dYm| before the
snap (up to the first time Ym changes sign), up to 0.2 s after it (about the snap decision)
and over the whole run (through the final hold's ringing after the arrest):

    python -m runs.studies.arch_tolerance [--specimen arch_snap --specimen archB_chi0.07_snap
                                           --specimen archC_chi0.05_alpha50]

prints the errors and the ratios err(8 tol) / err(tol) (what the estimate assumes is 4) and
err(tol) / err(tol / 8). About 3 minutes per specimen.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from runs.run import solve_columns
from runs.studies.estimate_check import BY_NAME, _scene

FACTORS = (0.125, 1.0, 8.0)
REFERENCE_FACTOR = 1.0 / 512
AFTER_SNAP = 0.2  # s: the window past the first sign change of Ym (about the snap decision)


def errors(name: str) -> dict:
    """The max |dYm| of each tolerance factor: before the snap, to 0.2 s after it, overall."""
    base = _scene(BY_NAME[name], 1e-3)
    tol = base.discretization.tolerance

    def run(f: float) -> dict:
        d = replace(
            base.discretization, tolerance=tol * f, error_estimate=False, outcome_check=False
        )
        return solve_columns(replace(base, discretization=d), "fe")

    ref = run(REFERENCE_FACTOR)
    runs = {f: run(f) for f in FACTORS}
    t = runs[1.0]["t"]
    y = runs[1.0]["Ym"]
    cross = np.flatnonzero(np.sign(y) != np.sign(y[0]))
    t_cross = float(t[cross[0]]) if cross.size else float(t[-1])
    yr = np.interp(t, ref["t"], ref["Ym"])
    out = {"specimen": name, "tolerance": tol, "t_cross": t_cross}
    for f, c in runs.items():
        e = np.abs(np.interp(t, c["t"], c["Ym"]) - yr)
        out[f] = {
            "before": float(np.max(e[t <= t_cross])),
            "to_decision": float(np.max(e[t <= t_cross + AFTER_SNAP])),
            "whole": float(np.max(e)),
        }
    return out


def main(argv=None) -> int:
    """Run the specimens and print the table."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.arch_tolerance", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument(
        "--specimen",
        action="append",
        choices=sorted(n for n in BY_NAME if n.startswith("arch")),
        help="estimate-check arch specimen (repeatable; default the three snapping ones)",
    )
    args = ap.parse_args(argv)
    names = args.specimen or ["arch_snap", "archB_chi0.07_snap", "archC_chi0.05_alpha50"]
    print(
        "| specimen | window | err(tol/8) | err(tol) | err(8 tol) | err(8 tol) / err(tol) "
        "| err(tol) / err(tol/8) |\n|---|---|---|---|---|---|---|"
    )
    for name in names:
        r = errors(name)
        for w, label in (
            ("before", "before the snap"),
            ("to_decision", "to 0.2 s after it"),
            ("whole", "the whole run"),
        ):
            a, b, c = (r[f][w] for f in FACTORS)
            print(
                f"| {name} | {label} | {a:.2e} | {b:.2e} | {c:.2e} | {c / b:.2f} | {b / a:.2f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
