"""Error bars at a fraction of the run's cost: companion schemes, checked like the estimate.

    python -m runs.studies.cheap_estimate [--specimen NAME ...] [--accuracy 1e-3 ...]
                                          [--integrator auto|radau5|...] [--scheme NAME ...]
                                          [--out results/cheap_estimate]

Each specimen runs as a user runs it (``run_scene`` without files, the discretization chosen
for the target; ``--integrator``: that one instead of the cost model's pick), then every
companion that a scheme of :data:`SCHEMES` needs is computed once, lean (``fem.midpoint``:
Ym alone; the run's own solver where the mesh is the run's, a solver of its own for N / 2),
and each scheme's estimate is formed by ``runs.run.estimate.estimate`` from its companions and
their error factors. Every estimate is compared with the true error against the fine reference
of ``runs.studies.estimate_check`` (2 N, dt / 8, the run's integrator): max |dYm|, C_c and t_c,
within [1/3, 3] passes. Cost: each scheme's companions' CPU time over the run's (set-up, steps,
an SI row per output, no files: ``solve_columns``); the issue's target is 0.3.

Schemes (companions: step k dt, mesh N / d):

- ``library``: what ``discretization.error_estimate`` computes for the run
  (``runs.run.companion_runs.companion_step``: generalized-alpha's coarser pair, Radau's finer
  scheme), which the lean companions must reproduce to round-off;
- ``pair_2dt``: (2 dt), (2 dt, N / 2) with the nominal order p (generalized-alpha's library
  scheme);
- ``pair_2dt_fitted``: the same with the order fitted by the cost model
  (``runs.scene.cost_model``, 2.73 for radau5): where the run is in the asymptotic range the
  estimate is then pessimistic by (2^p - 1) / (2^p_fit - 1) (2.7 for radau5), and where the
  order at 2 dt is lower it stays within a factor 3 down to p = 1.6;
- ``finer``: (dt / 2), (dt, N / 2) and the order check at 2 dt (Radau's library scheme).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from postprocess.metrics import classify_onset, onset
from runs.run import make_solver, run_scene, solve_columns
from runs.run.companion_runs import LOADING_COLUMNS, Solvers, companion_step
from runs.run.companions import Companion, _like, space_order
from runs.run.estimate import CompanionRun, estimate
from runs.scene import cost_model
from runs.scene.choice import TIME_ORDER
from runs.studies import estimate_check as ec

SCHEMES = {
    "pair_2dt": [(2.0, 1, False), (2.0, 2, False)],
    "pair_2dt_fitted": [(2.0, 1, False), (2.0, 2, False)],
    "finer": [(0.5, 1, False), (1.0, 2, False), (2.0, 1, True)],
}
"""Each scheme's companions: (step factor k, mesh divisor d, order check only)."""

DEFAULT_SPECIMENS = [
    "straight",
    "curved_minus",
    "tapered",
    "long_L60_h2_R500",
    "large_L80_h2.3_R700_kappa-2",
    "fast_alpha20_transient",
    "own_short_L30_h1.6",
    "own_curved_kappa2_alpha3",
    "own_L70_h2.1_alpha12",
    "own_tapered_jerk0.04_kappa-1",
]


def _companion_ym(scene, cols, solvers: dict, k: float, d: int) -> tuple[np.ndarray, float]:
    """Ym of the companion (k dt, N / d) at the run's outputs, and its CPU time."""
    from fem.midpoint import midpoint_deflections

    disc = scene.discretization
    n = disc.elements if d == 1 else _like(disc.elements / d, disc.elements)
    c0 = time.process_time()
    if n not in solvers:
        sc = replace(scene, discretization=replace(disc, elements=n))
        solvers[n] = make_solver(sc, "fe")
    g = scene.groups()
    ym = midpoint_deflections(solvers[n], cols["t"] / g.t_star, k * disc.time_step / g.t_star)
    return ym, time.process_time() - c0


def scheme_estimate(name: str, scene, cols, scalars, ys: dict) -> dict:
    """A scheme's estimate (the summary's ``estimate``) from the companions' Ym ``ys``."""
    disc = scene.discretization
    p = TIME_ORDER[disc.integrator]
    if name == "pair_2dt_fitted":
        fam = cost_model.family(disc.integrator)
        p = fam.p if fam is not None else p
    n = disc.elements
    comps, runs_ = [], []
    for k, d, check in SCHEMES[name]:
        nc = n if d == 1 else _like(n / d, n)
        a_t = k**p if not check else 2.0 ** TIME_ORDER[disc.integrator]
        what = f"dt x {k:g}" + (f", N {nc}" if d > 1 else "")
        comps.append(Companion({}, a_t, (n / nc) ** space_order(n, "fe"), what, order_check=check))
        c = {**{x: cols[x] for x in LOADING_COLUMNS if x in cols}, "Ym": ys[(k, d)]}
        runs_.append(
            CompanionRun(columns=c, scalars={**onset(c), "onset": classify_onset(c)["onset"]})
        )
    finer = any(k < 1 for k, _, _ in SCHEMES[name])
    return estimate(scene, "fe", cols, scalars, comps, runs_, finer=finer).to_dict()


def check(sp, accuracy: float, schemes: list[str], integrator: str | None) -> list[dict]:
    """Every scheme's estimate of one specimen at one target against the fine reference."""
    ec.INTEGRATOR["integrator"] = integrator
    base = ec._scene(sp, accuracy, ["discretization.error_estimate=false"])
    res = run_scene(base, "fe", out_dir=None, quiet=True)
    d = res.summary["discretization"]
    chosen = {k: d[k] for k in ("elements", "time_step", "integrator")}
    disc = replace(base.discretization, **chosen, error_estimate=True)
    scene = replace(base, discretization=disc)
    cols, s = res.columns, res.summary
    c0 = time.process_time()
    solver = make_solver(scene, "fe")
    solve_columns(scene, "fe", solver_factory=lambda *a: solver)
    cpu_run = time.process_time() - c0
    solvers: dict = {scene.discretization.elements: solver}
    ys, cpu = {}, {}
    for name in schemes:
        for k, dv, _ in SCHEMES.get(name, []):
            if (k, dv) not in ys:
                ys[(k, dv)], cpu[(k, dv)] = _companion_ym(scene, cols, solvers, k, dv)
    ref = ec.reference_columns(scene, d)
    true = {
        "max_dYm": float(np.max(np.abs(cols["Ym"] - np.interp(cols["t"], ref["t"], ref["Ym"]))))
    }
    ref_on = onset(ref)
    for key in ("C_c", "t_c"):
        if s.get(key) is not None and ref_on.get(key) is not None:
            true[key] = abs(s[key] - ref_on[key])
    rows = []
    for name in schemes:
        if name == "library":
            c1 = time.process_time()
            e = companion_step(scene, "fe", cols, s, Solvers(), make_solver(scene, "fe")).estimate
            e, cost = e.to_dict(), time.process_time() - c1
        else:
            e = scheme_estimate(name, scene, cols, s, ys)
            cost = sum(cpu[(k, dv)] for k, dv, _ in SCHEMES[name])
        samp = e.get("sampling") or {}
        for q, t in true.items():
            est = e.get(q)
            est = None if est is None else est - samp.get(q, 0.0)
            rows.append(dict(specimen=sp.name, accuracy=accuracy, integrator=d["integrator"],
                             elements=d["elements"], time_step=d["time_step"], scheme=name,
                             quantity=q, estimate=est, true_error=t, ratio=ec._ratio(est, t),
                             cost=cost / cpu_run,
                             time_in_range=e.get("time_in_range")))  # fmt: skip
    return rows


def main(argv=None):
    """Run the study (module docstring); returns the rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--specimen", action="append", choices=sorted(ec.BY_NAME))
    ap.add_argument("--accuracy", type=float, action="append")
    ap.add_argument("--scheme", action="append", choices=["library", *SCHEMES])
    ap.add_argument("--integrator", default=None, help="default: the cost model's pick")
    ap.add_argument("--out", default="results/cheap_estimate")
    args = ap.parse_args(argv)
    schemes = args.scheme or ["library", *SCHEMES]
    rows = []
    for name in args.specimen or DEFAULT_SPECIMENS:
        for acc in args.accuracy or [1e-3, 1e-4]:
            for r in check(ec.BY_NAME[name], acc, schemes, args.integrator):
                rows.append(r)
                est = "-" if r["estimate"] is None else f"{r['estimate']:9.3g}"
                print(f"{r['specimen']:28s} {acc:7.0e} {r['integrator']:9s} N={r['elements']:3d} "
                      f"{r['scheme']:16s} {r['quantity']:8s} {est:>9s} {r['true_error']:9.3g} "
                      f"{r['ratio']:6.2f} cost {r['cost']:5.2f}", flush=True)  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "cheap_estimate.csv", list(rows[0]), rows)
    print("scheme: within [1/3, 3] / checked; cost over the run's: median (max)")
    for name in schemes:
        rs = [r for r in rows if r["scheme"] == name]
        ok = [r for r in rs if 1 / 3 <= r["ratio"] <= 3]
        costs = sorted({(r["specimen"], r["accuracy"]): r["cost"] for r in rs}.values())
        med = costs[len(costs) // 2] if costs else math.nan
        print(f"  {name:16s} {len(ok)} / {len(rs)}, cost {med:.2f} ({max(costs, default=0):.2f})")
    return rows


if __name__ == "__main__":
    main()
