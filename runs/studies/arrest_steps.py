"""Where the adaptive steps go after an arch's arrest, and what changes their number.

The issue's specimen (verification case ``archC_alpha50``, the arrest benchmark's) at the arch
scene's settings (adaptive, tolerance 1e-5 per step, 32 elements, rho_inf = 0.8), without the
outcome check's and the error estimate's companion runs, so that each row is one run:

- the steps per phase of the run (before and after the snap, in the final hold) and their median
  length: where the cost is;
- in the final hold, the share of the controlled error norm that comes from the positions and
  from the angles, and the frequency of the angles' ringing implied by their step-to-step
  increments (|d2 theta| / |d theta| per step = omega h for a resolved oscillation);
- variants, each against the reference's outcome (the stored MoL run, N = 100, rtol 1e-7):

  ``scene``  the arch scene's settings (chord Newton within a step, the angles' estimate in
      their acoustic branch: ``fem.steppers.control``);
  ``every mode``  the angles' estimate in every mode of their space
      (``discretization.error_modes = "all"``, the arch scene's before the acoustic
      filter);
  ``full Newton``  the Newton matrix assembled at every iteration
      (``NewtonPolicy(chord=False)``);
  ``positions only``  the error estimate of the positions alone, without the angles' (a
      study-only variant: the shipped estimate keeps both);
  ``largest step 2 ms``  the steps capped at 2 ms (``FESolver(max_step=...)``, no scene key),
      on this case and on ``--cap-cases`` (the cap changes the path before the snap, and so
      the ringing after it);
  ``angles' lowest K``  the angles' error estimate projected onto their K lowest sine modes
      (sin k pi S, k <= K: the arch's angles vanish at both clamps) before its norm, so that
      the ringing of the highest modes does not set the step (a study variant, on
      ``--lowpass-cases``, each against its stored MoL outcome; it replaces the angles'
      estimate, acoustic or not).

    python -m runs.studies.arrest_steps [--cap-cases archB_alpha30.5 archA_alpha17.5 ...]
        [--lowpass 8 24] [--lowpass-cases archC_alpha50 archA_alpha37] [--lowpass-only]

prints the tables (README, "Time integration and snap-through"). About 5 minutes, plus one
minute per cap case.

Each variant is a run of the scene through ``runs.run_scene`` with a solver factory that
gives the FE solver its seams: a step callback records the steps, an error norm of the study's
own (built from ``fem.steppers.control.ErrorNorm``'s parts) measures and, in the study-only
variants, replaces the shipped one, ``NewtonPolicy`` and ``max_step`` are keywords.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fem.callbacks import SolverCallback
from fem.newton import NewtonPolicy
from fem.steppers.control import ErrorNorm
from runs.run import make_solver, run_scene
from runs.verification.reference import ARCH_RUN_OUTPUT, case_scene, read_reference, source_data_dir

CASE = "archC_alpha50"
LEAN = [
    *ARCH_RUN_OUTPUT,
    "discretization.outcome_check=false",
    "discretization.error_estimate=false",
    "discretization.stop_at_certificate=false",  # (the steps of the whole final hold)
]


class _Record(SolverCallback):
    """Per accepted step: (t [s], h [s]); the error norm of each attempt, and its shares.

    The norm of a run (``FESolver(error_norm=...)``): the shipped one, or the positions' alone,
    or the angles' cut to their ``lowpass`` lowest sine modes. In the final hold it records
    (e_r norm, e_theta norm, omega h, h [s]) of each attempted step.
    """

    def __init__(
        self, t_star: float, hold_start: float, positions_only: bool, lowpass: int | None = None
    ):
        self.t_star, self.hold_start, self.positions_only = t_star, hold_start, positions_only
        self.lowpass, self._projector = lowpass, None
        self.shipped = ErrorNorm()
        self.steps: list[tuple[float, float]] = []
        self.shares: list[tuple[float, float, float, float]] = []

    def on_step(self, info):
        self.steps.append((info.T * self.t_star, info.h * self.t_star))

    def low_modes(self, stepper, e_theta):
        """e_theta projected (least squares) onto sin(k pi S), k = 1 ... lowpass (arches)."""
        if self._projector is None:
            S = stepper.disc.V_t.tabulate_dof_coordinates()[:, 0]
            B = np.stack([np.sin(k * np.pi * S) for k in range(1, self.lowpass + 1)], axis=1)
            self._projector = B @ np.linalg.pinv(B)
        return self._projector @ e_theta

    def __call__(self, stepper, err, tol) -> float:
        full = self.shipped(stepper, err, tol)
        if err.theta is None:  # (the first steps: the positions' estimate only)
            return full
        ends = stepper.ends
        norm_r = self.shipped.positions(err, tol)
        if ends[-1].t * self.t_star > self.hold_start:
            norm_t = self.shipped.angles(err, tol, stepper.angle_filter)
            d1 = ends[-1].theta - ends[-2].theta
            d2 = d1 - (ends[-2].theta - ends[-3].theta)
            wh = float(np.linalg.norm(d2) / max(np.linalg.norm(d1), 1e-300))
            self.shares.append((norm_r, norm_t, wh, err.h * self.t_star))
        if self.lowpass is not None:
            return max(norm_r, self.shipped.angles(err, tol, lambda e: self.low_modes(stepper, e)))
        return norm_r if self.positions_only else full


def run(case: str, variant: str) -> dict:
    """One run of ``case`` in ``variant``; the outcome, the cost and the step record."""
    sc = case_scene(
        case, [*LEAN, *(["discretization.error_modes=all"] if variant == "every mode" else [])]
    )
    prog = sc.program()
    hold_start = prog.duration - sc.loading.final_hold
    lowpass = int(variant.split()[-1]) if variant.startswith("angles' lowest") else None
    rec = _Record(sc.groups().t_star, hold_start, variant == "positions only", lowpass)
    seams = {"callbacks": [rec], "error_norm": rec}
    if variant == "full Newton":
        seams["newton"] = NewtonPolicy(chord=False)
    if variant == "largest step 2 ms":
        seams["max_step"] = 2e-3 / sc.groups().t_star

    def factory(scene, kind, petsc_options=None):
        return make_solver(scene, kind, petsc_options, **seams)

    cpu = time.process_time()
    res = run_scene(sc, solver="fe", out_dir=None, quiet=True, solver_factory=factory)
    cpu = time.process_time() - cpu
    s, st = res.summary, res.summary.get("solver_stats") or {}
    return {
        "case": case,
        "variant": variant,
        "snapped": s["snapped"],
        "first_passage": s["snapped_first_passage"],
        "t_snap": s["t_snap"],
        "post_mean": s["Ym_post_mean"],
        "steps": st.get("steps"),
        "newton": st.get("newton_iterations"),
        "rejected": st.get("rejected_error"),
        "cpu": cpu,
        "record": rec,
        "hold_start": hold_start,
    }


def phases(r: dict) -> list[tuple[str, int, float]]:
    """(phase, steps, median step [ms]) before the snap, to the final hold, in it."""
    a = np.array(r["record"].steps)
    t_snap = r["t_snap"] if r["t_snap"] is not None else r["hold_start"]
    cuts = [
        ("before the snap", 0.0, t_snap),
        ("snap to the final hold", t_snap, r["hold_start"]),
        ("final hold", r["hold_start"], np.inf),
    ]
    out = []
    for name, lo, hi in cuts:
        m = (a[:, 0] > lo) & (a[:, 0] <= hi)
        out.append((name, int(m.sum()), float(np.median(a[m, 1])) * 1e3 if m.any() else np.nan))
    return out


def lowpass_table(ks, cases, directory, yn) -> None:
    """The estimate with the angles' error cut to low modes, against the stored MoL outcome."""
    print(
        "| case | variant | settled snap (MoL) | final-hold mean Ym (MoL) | steps | CPU [s] |\n"
        "|---|---|---|---|---|---|"
    )
    for case in cases:
        ref = read_reference(case, directory)[1]["outcome"] if directory is not None else {}
        for v in ["scene", "every mode", *(f"angles' lowest {k}" for k in ks)]:
            r = run(case, v)
            print(
                f"| {case} | {v} | {yn[r['snapped']]} ({yn[ref.get('snapped')]}) | "
                f"{r['post_mean']:+.4f} ({ref.get('Ym_post_mean', float('nan')):+.4f}) | "
                f"{r['steps']} | {r['cpu']:.1f} |",
                flush=True,
            )
    print()


def _arguments(argv):
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.arrest_steps", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument(
        "--cap-cases",
        nargs="*",
        default=["archB_alpha30.5", "archA_alpha17.5", "archA_alpha37", "archB_alpha64"],
        help="verification cases also run with the 2 ms cap (and without it)",
    )
    ap.add_argument(
        "--lowpass",
        nargs="*",
        type=int,
        default=[8, 24],
        metavar="K",
        help="also run the estimate with the angles' error cut to their K lowest "
        "sine modes (a study variant), on --lowpass-cases",
    )
    ap.add_argument(
        "--lowpass-cases",
        nargs="*",
        default=[CASE, "archA_alpha37"],
        help="verification cases of the low-pass variant",
    )
    ap.add_argument("--lowpass-only", action="store_true", help="run only the low-pass table")
    return ap.parse_args(argv)


def variants_table(rows, ref, yn) -> None:
    """The variants of the case: outcome and cost, then where the steps go, then the shares."""
    if ref is not None:
        print(
            f"Reference ({CASE}, stored MoL): settled snap {yn[ref['snapped']]}, final-hold "
            f"mean Ym {ref['Ym_post_mean']:+.4f}\n"
        )
    print(
        "| variant | settled snap | final-hold mean Ym | steps | Newton / step | CPU [s] |\n"
        "|---|---|---|---|---|---|"
    )
    for r in rows:
        print(
            f"| {r['variant']} | {yn[r['snapped']]} | {r['post_mean']:+.4f} | {r['steps']} | "
            f"{r['newton'] / r['steps']:.2f} | {r['cpu']:.1f} |"
        )
    print(
        "\n| variant | "
        + " | ".join(f"{p[0]}: steps (median step, ms)" for p in phases(rows[0]))
        + " |\n|---|---|---|---|"
    )
    for r in rows:
        print(f"| {r['variant']} | " + " | ".join(f"{n} ({h:.4f})" for _, n, h in phases(r)) + " |")
    sh = np.array(rows[0]["record"].shares)
    if sh.size:
        f = np.median(sh[:, 2] / sh[:, 3])  # omega [rad/s]
        print(
            f"\nFinal hold, scene settings: median error norm of the positions "
            f"{np.median(sh[:, 0]):.3g}, of the angles {np.median(sh[:, 1]):.3g} (the "
            f"controller keeps the larger <= 1); the angles ring at omega h = "
            f"{np.median(sh[:, 2]):.3g} per step, i.e. at {f / (2 * np.pi):.0f} Hz."
        )


def cap_table(rows, cases, yn) -> None:
    """Steps and CPU with and without the 2 ms cap: this case's rows, then ``cases``."""
    print(
        "\n| case | steps, no cap / 2 ms cap | CPU [s], no cap / 2 ms cap | settled snap "
        "(both) |\n|---|---|---|---|"
    )
    cap_rows = [(rows[0], rows[4])] + [  # (rows[4]: the case's largest step 2 ms)
        (run(c, "scene"), run(c, "largest step 2 ms")) for c in cases
    ]
    for a, b in cap_rows:
        same = "same" if a["snapped"] == b["snapped"] else "DIFFERS"
        change = b["steps"] / a["steps"] - 1
        print(
            f"| {a['case']} | {a['steps']} / {b['steps']} ({change:+.0%}) | "
            f"{a['cpu']:.1f} / {b['cpu']:.1f} | {yn[a['snapped']]} ({same}) |"
        )


def main(argv=None) -> int:
    """Run the variants and print the tables."""
    args = _arguments(argv)
    directory = source_data_dir()
    yn = {True: "yes", False: "no", None: "-"}
    if args.lowpass:
        lowpass_table(args.lowpass, args.lowpass_cases, directory, yn)
    if args.lowpass_only:
        return 0
    ref = read_reference(CASE, directory)[1]["outcome"] if directory is not None else None
    rows = [
        run(CASE, v)
        for v in ("scene", "every mode", "full Newton", "positions only", "largest step 2 ms")
    ]
    variants_table(rows, ref, yn)
    if args.cap_cases:
        cap_table(rows, args.cap_cases, yn)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
