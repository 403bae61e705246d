"""Calibrate and check the cost model that picks a cantilever's integrator, mesh and step.

    python -m runs.studies.cost_model --calibrate [--specimen NAME ...] [--out DIR]
    python -m runs.studies.cost_model --fit DIR/calibration.csv [...] [--estimate-factor ga=1.0]
    python -m runs.studies.cost_model --holdout [--accuracy 1e-3 ...] [--out DIR]
    python -m runs.studies.cost_model --choose 1e-4 [--scene cantilever_straight] [--set ...]

The model itself is ``runs.scene.cost_model`` (its docstring: the error and cost terms, the
choice); what ``discretization.integrator = "auto"`` runs is its pick.

``--calibrate``: on each calibration specimen (:data:`CALIBRATION`: cantilevers of
``runs.studies.estimate_check`` and :data:`CALIBRATION_OWN`, of other jerk times), a reference
(radau5, 48 elements, at min(0.05 t*, 5 ms); its own convergence against 32 elements at 1.5
times the step is printed), each family's step ladder at 32 elements (:data:`LADDERS`), a mesh
ladder (radau5 at 0.05 t*) and, on the first specimen, a cost ladder in N (4 to 64) of every
family; every run as the runner makes it without files (set-up, steps, an SI row per output),
its CPU time split into set-up and solve, appended to ``DIR/calibration.csv``. ``--fit`` fits
the constants (``runs.studies.cost_fit``) and prints them as ``runs.scene.cost_model`` declares
them. ``--holdout``: on specimens held out of the calibration (:data:`HOLDOUT`), each family's
choice and the pick run as the default path runs them (the run and its lean error estimate,
each CPU-timed), against each specimen's reference: whether the pick meets the target on the
first try and is the cheapest family that meets it; the estimate against the true error too.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from runs.scene import cost_model as cm

CALIBRATION = [
    "straight",
    "curved_plus",
    "curved_minus",
    "tapered",
    "long_L60_h2_R500",
    "straight_alpha1.5",
]
"""Specimens of ``runs.studies.estimate_check`` the constants are fitted on."""

CALIBRATION_OWN = {
    "cal_straight_jerk0.03": ("cantilever_straight", ["loading.jerk_time=0.03"]),
    "cal_straight_jerk0.3": ("cantilever_straight", ["loading.jerk_time=0.3"]),
    "cal_long_jerk0.05": ("cantilever_straight", ["LONG", "loading.jerk_time=0.05"]),
}
"""Calibration specimens of other jerk times (r = t* / t_j from 0.32 to 4; LONG:
``runs.studies.estimate_check.LONG``)."""

HOLDOUT = [
    "own_short_L30_h1.6",
    "own_curved_kappa2_alpha3",
    "own_L70_h2.1_alpha12",
    "large_L80_h2.3_R700_kappa-2",
    "curved_kappa3_alpha8",
    "fast_alpha20_transient",
]
"""Specimens held out of the calibration (of ``runs.studies.estimate_check``)."""

LADDERS = {
    "ga": ("generalized-alpha", (0.1, 0.07, 0.05, 0.035, 0.025, 0.0125)),
    "radau3": ("radau3", (0.4, 0.28, 0.2, 0.14, 0.1, 0.05)),
    "radau5": ("radau5", (1.0, 0.8, 0.6, 0.45, 0.35, 0.25, 0.15)),
}
"""Each family's integrator and step ladder in t*."""

REFERENCE = (48, 0.05, 5e-3)
"""The reference: radau5, 48 elements, the step min(0.05 t*, 5 ms)."""
REFERENCE_CHECK = (32, 1.5)
"""Its check: 32 elements, 1.5 times the reference's step."""
LADDER_ELEMENTS = 32
MESH_LADDER = (4, 8, 12, 16, 24)
MESH_LADDER_STEP = 0.05
COST_LADDER = (4, 8, 16, 32, 64)
FIELDS = ["specimen", "kind", "family", "elements", "h", "error", "setup_cpu", "solve_cpu",
          "steps", "rows", "t_star", "duration", "excitation"]  # fmt: skip


def scene_of(specimen: str, sets: list[str]):
    """The specimen's scene with ``sets``, writing the time series only, no estimate."""
    from runs.studies import estimate_check as ec

    if specimen in CALIBRATION_OWN:
        name, own = CALIBRATION_OWN[specimen]
        base = [*(ec.LONG if "LONG" in own else []), *(s for s in own if s != "LONG")]
    else:
        name, base = ec.BY_NAME[specimen].scene, ec.BY_NAME[specimen].sets
    return ec.load_scene(
        ec.SCENES_DIR / f"{name}.toml",
        [*base, *sets, "output.fields=['timeseries']", "discretization.error_estimate=false"],
    )


def sets_of(integrator: str, n: int, h: float) -> list[str]:
    """The overrides of a fixed-step run: integrator, elements, step [s]."""
    return [
        f"discretization.integrator='{integrator}'",
        f"discretization.elements={n}",
        f"discretization.time_step={h}",
    ]


def timed_run(scene) -> dict:
    """One run as the runner makes it without files: Ym, CPU of set-up and solve, counts."""
    from runs.run import make_solver, output_schedule
    from runs.run.outputs import output_row
    from runs.run.sanity import check_finite, force_bound

    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    t_out, _ = output_schedule(scene)
    c0 = time.process_time()
    solver = make_solver(scene, "fe")
    c1 = time.process_time()
    ym = []
    for k, T, state in solver.solve(t_out / g.t_star):
        t = float(t_out[k])
        check_finite(state, k, float(T), force_bound(g, prog, t))
        ym.append(output_row(g, prog, L, R, t, T, state)["Ym"])
    return {
        "t": t_out,
        "Ym": np.asarray(ym),
        "setup_cpu": c1 - c0,
        "solve_cpu": time.process_time() - c1,
        "steps": solver.stats["steps"],
        "rows": t_out.size,
        "solver": solver,
    }


def max_error(run: dict, ref: dict) -> float:
    """The largest |Ym - Ym_ref| at the run's outputs."""
    return float(np.max(np.abs(run["Ym"] - np.interp(run["t"], ref["t"], ref["Ym"]))))


def reference_runs(sp: str) -> tuple[dict, dict]:
    """(the specimen's reference, its check)."""
    base = scene_of(sp, [])
    t_star = base.groups().t_star
    n, x, cap = REFERENCE
    h = min(x * t_star, cap)
    ref = timed_run(scene_of(sp, sets_of("radau5", n, h)))
    chk = timed_run(scene_of(sp, sets_of("radau5", REFERENCE_CHECK[0], REFERENCE_CHECK[1] * h)))
    return ref, chk


def _ladder(sp: str, first: bool):
    """(kind, family, N, h [s]) of a specimen's calibration runs."""
    t_star = scene_of(sp, []).groups().t_star
    for fam, (integ, xs) in LADDERS.items():
        for x in xs:
            yield "time", fam, integ, LADDER_ELEMENTS, x * t_star
    for n in MESH_LADDER:
        yield "space", "radau5", "radau5", n, MESH_LADDER_STEP * t_star
    if first:
        for fam, (integ, xs) in LADDERS.items():
            for n in COST_LADDER:
                yield "cost", fam, integ, n, xs[len(xs) // 2] * t_star


def calibrate(specimens: list[str], out: Path) -> list[dict]:
    """The calibration runs (module docstring), appended to ``out/calibration.csv``."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "calibration.csv"
    new = not path.exists()
    rows = []
    with open(path, "a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        if new:
            w.writeheader()
        for i, sp in enumerate(specimens):
            base = scene_of(sp, [])
            t_star, dur = base.groups().t_star, base.program().duration
            common = dict(specimen=sp, t_star=t_star, duration=dur,
                          excitation=cm.excitation(t_star, base.loading))  # fmt: skip
            ref, chk = reference_runs(sp)
            print(f"{sp}: reference within {max_error(chk, ref):.2g} of its check", flush=True)
            for kind, fam, integ, n, h in _ladder(sp, i == 0):
                run = timed_run(scene_of(sp, sets_of(integ, n, h)))
                row = dict(common, kind=kind, family=fam, elements=n, h=h,
                           error=max_error(run, ref), setup_cpu=run["setup_cpu"],
                           solve_cpu=run["solve_cpu"], steps=run["steps"],
                           rows=run["rows"])  # fmt: skip
                w.writerow(row)
                fh.flush()
                rows.append(row)
                print(
                    f"  {kind:6s} {fam:7s} N={n:3d} h={h / t_star:<7.4g}t* error "
                    f"{row['error']:9.3g} setup {run['setup_cpu']:.3f} solve "
                    f"{run['solve_cpu']:.3f} steps {run['steps']}",
                    flush=True,
                )
    return rows


def run_and_estimate(scene) -> dict:
    """The run as the default path makes it (no files) and its error estimate, CPU-timed.

    The estimate: ``runs.run.companion_runs.companion_step`` with the run's solver (its lean
    companions).
    """
    from dataclasses import replace

    from postprocess.metrics import classify_onset, onset
    from runs.run.companion_runs import Solvers, companion_step

    run = timed_run(scene)
    cols = {"t": run["t"], "Ym": run["Ym"], **_loading_columns(scene, run["t"])}
    scalars = {**onset(cols), "onset": classify_onset(cols)["onset"]}
    on = replace(scene, discretization=replace(scene.discretization, error_estimate=True))
    c0 = time.process_time()
    rep = companion_step(on, "fe", cols, scalars, Solvers(), run["solver"])
    run["estimate_cpu"] = time.process_time() - c0
    run["estimate"] = rep.estimate.to_dict() if rep.estimate is not None else {}
    return run


def _loading_columns(scene, t) -> dict:
    g, prog = scene.groups(), scene.program()
    om = np.array([prog.omega(x) for x in t])
    return {"Omega": om, "C": np.array([g.centrifugal_number(w) for w in om])}


def holdout(specimens: list[str], accuracies: list[float], out: Path) -> list[dict]:
    """Each family's choice and the pick on held-out specimens, against their references."""
    from postprocess.io import write_csv

    rows = []
    for sp in specimens:
        base = scene_of(sp, [])
        g = base.groups()
        ref, chk = reference_runs(sp)
        r = cm.excitation(g.t_star, base.loading)
        n_rows = int(base.program().duration / base.output.interval) + 2
        print(f"{sp}: t* = {g.t_star:.4g} s, r = {r:.3g}; reference within "
              f"{max_error(chk, ref):.2g} of its check")  # fmt: skip
        for acc in accuracies:
            mine = [_holdout_family(sp, acc, f, ref, base, n_rows, r) for f in cm.FAMILIES]
            mine = [m for m in mine if m is not None]
            rows += mine
            pick = min(mine, key=lambda m: m["predicted_cost"])
            met = [m for m in mine if m["met"]]
            cheapest = min(met, key=lambda m: m["cost"])["family"] if met else None
            ok = "met" if pick["met"] else "MISSED"
            print(f"  -> pick {pick['family']}: {ok} on the first try; the cheapest family "
                  f"that met it: {cheapest}", flush=True)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "holdout.csv", list(rows[0]), rows)
    return rows


def _holdout_family(sp, acc, fam, ref, base, n_rows, r) -> dict | None:
    g = base.groups()
    c = cm.family_choice(fam, acc, g.t_star, base.program().duration, n_rows, r)
    if c is None:
        return None
    run = run_and_estimate(scene_of(sp, sets_of(fam.integrator, c.elements, c.time_step)))
    err = max_error(run, ref)
    est = run["estimate"].get("max_dYm")
    cost = run["setup_cpu"] + run["solve_cpu"] + run["estimate_cpu"]
    row = dict(specimen=sp, accuracy=acc, family=fam.name, elements=c.elements,
               h_over_tstar=c.time_step / g.t_star, predicted_error=c.predicted_error,
               error=err, met=err <= acc, predicted_cost=c.predicted_cost, cost=cost,
               estimate_cpu=run["estimate_cpu"], estimated_error=est)  # fmt: skip
    ratio = f"{est / err:5.2f}" if est is not None and err > 0 else "  -  "
    print(f"  {acc:7.0e} {fam.name:7s} N={c.elements:3d} h={row['h_over_tstar']:7.4f} t* error "
          f"{err:9.3g} (pred {c.predicted_error:9.3g}, est/true {ratio}) "
          f"{'met' if row['met'] else 'MISSED':6s} cost {cost:6.3f} (pred "
          f"{c.predicted_cost:6.3f}; estimate {run['estimate_cpu']:.3f})", flush=True)  # fmt: skip
    return row


def main(argv=None):
    """Run the calibration, the fit, the held-out check or a choice (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibrate", action="store_true")
    ap.add_argument("--fit", type=Path, nargs="+", help="calibration.csv files: fit the constants")
    ap.add_argument("--holdout", action="store_true")
    ap.add_argument("--choose", type=float, help="a target: print the choice for --scene")
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--specimen", action="append")
    ap.add_argument("--accuracy", type=float, action="append")
    ap.add_argument("--estimate-factor", action="append", default=[], metavar="FAMILY=X",
                    help="companions' steps over the run's, e.g. ga=1.0")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("results/cost_model"))
    args = ap.parse_args(argv)
    if args.calibrate:
        calibrate(args.specimen or [*CALIBRATION, *CALIBRATION_OWN], args.out)
    if args.fit is not None:
        from runs.studies.cost_fit import fit, read

        factors = {f.name: f.estimate_factor for f in cm.FAMILIES}
        factors.update({k: float(v) for k, v in (s.split("=") for s in args.estimate_factor)})
        space, families = fit(read(args.fit), LADDERS, factors)
        print(f"B_SPACE = {space!r}\nFAMILIES = (")
        for f in families:
            print(f"    {f!r},")
        print(")")
    if args.holdout:
        holdout(args.specimen or HOLDOUT, args.accuracy or [1e-3, 1e-4], args.out)
    if args.choose is not None:
        from runs.scene import load_scene, resolve_scene_path
        from runs.scene.choice import initial_choice

        sets = [*args.set, f"discretization.accuracy={args.choose}"]
        scene = load_scene(resolve_scene_path(args.scene), sets)
        d = initial_choice(scene, "fe").discretization
        print(f"{args.scene} at {args.choose:g}: {d.integrator}, {d.elements} elements, "
              f"time step {d.time_step:.4g} s")  # fmt: skip


if __name__ == "__main__":
    main()
