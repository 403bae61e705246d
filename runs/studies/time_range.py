"""Where a specimen's asymptotic range in time starts: max |dYm| against the step.

    python -m runs.studies.time_range [--specimen large_L80_h2.3_R700_kappa-2]
                                      [--integrator radau5] [--elements 12]
                                      [--step 0.0824 --step 0.0412 ...] [--reference-step 0.0026]

A specimen of the estimate check (``runs.studies.estimate_check``) at fixed steps on one mesh,
each against a reference on the same mesh at ``--reference-step`` (so only the time error is
measured): max |dYm| over the run, and the observed order between neighbouring steps. The
error estimate's companions assume the order holds from the run's step to the companion's
(README, Error bars); this says from which step on it does. Defaults: the large specimen with
radau5 at 12 elements, 82 / 41 / 21 / 10 ms against 2.6 ms (about 1 minute).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from fem.steppers.registry import SCENE_INTEGRATORS
from runs.run import solve_columns
from runs.studies.estimate_check import BY_NAME, _scene

STEPS = (0.0823603, 0.0411802, 0.0205901, 0.0102950)
"""The default steps [s]: the large specimen's radau5 step at 1e-3 after one refinement,
halved three times."""


def errors(name: str, integrator: str, elements: int, steps, reference_step: float) -> list:
    """[(step [s], max |dYm| against the reference)] for one specimen."""
    base = _scene(
        BY_NAME[name],
        1e-3,
        [
            f"discretization.integrator='{integrator}'",
            f"discretization.elements={elements}",
            "discretization.error_estimate=false",
        ],
    )

    def run(dt: float) -> dict:
        return solve_columns(
            replace(base, discretization=replace(base.discretization, time_step=dt)), "fe"
        )

    ref = run(reference_step)
    out = []
    for dt in steps:
        c = run(dt)
        out.append((dt, float(np.max(np.abs(c["Ym"] - np.interp(c["t"], ref["t"], ref["Ym"]))))))
    return out


def main(argv=None) -> int:
    """Run one specimen and print the table."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.time_range", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument(
        "--specimen",
        default="large_L80_h2.3_R700_kappa-2",
        choices=sorted(BY_NAME),
        help="estimate-check specimen (default the large curved beam)",
    )
    ap.add_argument(
        "--integrator",
        default="radau5",
        choices=SCENE_INTEGRATORS,
        help="FE integrator (default radau5)",
    )
    ap.add_argument("--elements", type=int, default=12, help="elements (default 12)")
    ap.add_argument(
        "--step",
        type=float,
        action="append",
        help="time step [s] (repeatable; default 82, 41, 21 and 10 ms)",
    )
    ap.add_argument(
        "--reference-step",
        type=float,
        default=0.0025738,
        help="the reference's time step [s] (default 2.6 ms, 1/32 of 82 ms)",
    )
    args = ap.parse_args(argv)
    rows = errors(
        args.specimen, args.integrator, args.elements, args.step or STEPS, args.reference_step
    )
    print(
        f"{args.specimen}, {args.integrator}, {args.elements} elements, against "
        f"{1e3 * args.reference_step:.2f} ms\n\n| dt [ms] | max \\|dYm\\| | error ratio to "
        "the next step | observed order |\n|---|---|---|---|"
    )
    for i, (dt, e) in enumerate(rows):
        if i + 1 < len(rows):
            dt2, e2 = rows[i + 1]
            ratio = e / e2
            tail = f"{ratio:.2f} | {math.log(ratio) / math.log(dt / dt2):.2f}"
        else:
            tail = "- | -"
        print(f"| {1e3 * dt:.2f} | {e:.2e} | {tail} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
