"""Error bars at a fraction of the run's cost: cheaper companion schemes, checked like the estimate.

    python -m runs.studies.cheap_estimate [--specimen NAME ...] [--accuracy 1e-3 ...]
                                          [--scheme NAME ...] [--integrator radau5]
                                          [--out results/cheap_estimate]

Today a run's estimate reruns its companions as separate runs (``runs.runner.companion_step``):
each builds its own solver (forms, JIT lookup, rest state) and produces full outputs at every
row (the RodState of every node, the runner's SI row), and generalized-alpha's companions are
at 2 dt and at (2 dt, N / 2). This study runs the same mathematics (``runs.estimate``'s
combination of companions with known error factors) under cheaper schemes and measures what
each costs against the run's own solve and whether it still meets the standard of
``runs.studies.estimate_check`` (every estimate / true error within [1/3, 3], the true error
against a reference 2 N, dt / 8):

- companions that keep the run's mesh reuse the run's solver (``FESolver.solve`` again with
  another ``time_step``: no set-up, no JIT, no forms); the others build one solver each;
- companions compute Ym at the output times only (:class:`YmSolver`: the integrator's dense
  output of the midpoint's dofs, not the full RodState and SI row);
- the schemes (:data:`SCHEMES`), each a list of companions (time factor k: the step k dt;
  mesh factor: N or N / 2), combined by :func:`runs.estimate.estimate` with the error factors
  a_time = k^p and a_space = (N / N_c)^q of ``runs.estimate``: generalized-alpha's coarse pair
  at 2 dt (today's mathematics) and at 4 dt, a hybrid (2 dt; 4 dt and N / 2), the space part on
  the run's own time grid (2 dt; dt and N / 2); Radau IIA's finer scheme of today (dt / 2;
  N / 2; the order check at 2 dt), its coarse pair at 2 dt, and the coarse pair with the order
  observed from a third companion at 4 dt (max |Y_4dt - Y| / max |Y_2dt - Y| = 2^p + 1);
  ``today``: ``runs.runner.companion_step`` itself, separate runs with full outputs.

Cost: the CPU time of the companions (``time.process_time``, what a loaded machine blurs
least) over the CPU time of the run's solve as ``run_scene`` makes it without files (set-up,
steps, rows). The run's own set-up is counted once (its companions on the same mesh share it).
The standard (issue): at most 0.3.

``--concurrent``: the wall time of the run alone, of the run followed by its companions
(``pair_2dt``, lean) and of the run with the companions computed meanwhile in a second process
(started before the run, :func:`concurrent_companions`): what the estimate adds to the wall
when a second core is free. On a loaded machine there is none.

Specimens: the cantilevers of ``runs.studies.estimate_check`` and, with ``--specimen``, any of
them or of :data:`OWN` (others of h, L, R, kappa0, alpha).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fem.fe import FESolver
from fem.problem import SolverError
from postprocess.io import write_csv
from postprocess.metrics import classify_onset, onset
from runs import estimate as est_
from runs.runner import output_schedule, run_scene
from runs.studies import estimate_check as ec

OWN = [
    ec.Specimen(
        "own_short_L30_h1.6",
        "cantilever_straight",
        ["geometry.length=0.03", "geometry.thickness=0.0016", "geometry.radius=0.4"],
    ),
    ec.Specimen(
        "own_curved_kappa2_alpha3",
        "cantilever_straight",
        ["geometry.natural_curvature=2.0", "loading.alpha=3.0", "geometry.radius=0.6"],
    ),
    ec.Specimen(
        "own_L70_h2.1_alpha12",
        "cantilever_straight",
        [
            "geometry.length=0.07",
            "geometry.thickness=0.0021",
            "geometry.radius=0.55",
            "loading.omega_0=2.0",
            "loading.omega_e=8.0",
            "loading.alpha=12.0",
        ],
    ),
]
"""Specimens of my own (held out from the estimate's and the cost model's calibration)."""

BY_NAME = {**ec.BY_NAME, **{s.name: s for s in OWN}}

DEFAULT_SPECIMENS = [
    "straight",
    "curved_plus",
    "tapered",
    "long_L60_h2_R500",
    "large_L80_h2.3_R700_kappa-2",
    "fast_alpha20_transient",
    *[s.name for s in OWN],
]


@dataclass(frozen=True)
class Comp:
    """A companion: the step k dt, the mesh N / mesh_div; ``check``: the order check only."""

    k: float
    mesh_div: int = 1
    check: bool = False


SCHEMES = {
    # generalized-alpha (order 2)
    "pair_2dt": [Comp(2.0), Comp(2.0, 2)],
    "pair_4dt": [Comp(4.0), Comp(4.0, 2)],
    "hybrid_2dt_4dt": [Comp(2.0), Comp(4.0, 2)],
    "same_grid_space": [Comp(2.0), Comp(1.0, 2)],
    # Radau IIA: the finer scheme of today (dt / 2, N / 2 at dt, the order check at 2 dt) and
    # the coarse pair
    "radau_finer": [Comp(0.5), Comp(1.0, 2), Comp(2.0, check=True)],
    "radau_pair_2dt": [Comp(2.0), Comp(2.0, 2)],
    # the coarse pair with the observed order from a third companion at 4 dt
    "radau_coarse_check": [Comp(2.0), Comp(2.0, 2), Comp(4.0, check=True)],
    # runs.runner.companion_step itself (the scheme of the scene's integrator)
    "today": [],
}
"""Companion schemes (module docstring); the default ones depend on the integrator."""

DEFAULT_SCHEMES = {
    "generalized-alpha": ["today", "pair_2dt", "pair_4dt", "hybrid_2dt_4dt", "same_grid_space"],
    "radau5": ["today", "radau_finer", "radau_pair_2dt", "radau_coarse_check"],
    "radau3": ["today", "radau_finer", "radau_pair_2dt", "radau_coarse_check"],
}


class YmSolver(FESolver):
    """FESolver that can run for Ym alone (:meth:`ym_at`), recording the midpoint per step.

    The time loop is FESolver's own (same steps); Ym at the output times is evaluated at the
    end, vectorized, by the integrator's own dense output restricted to the midpoint's Y dof
    (S = 1/2 is a node of every P2 mesh): the cubic Hermite interpolant of generalized-alpha,
    the collocation polynomial of Radau IIA. :func:`check_ym` compares it with the full
    outputs.
    """

    _record = None

    def _mid_dof(self) -> int:
        d = self.disc
        xr = d.V_r.tabulate_dof_coordinates()[:, 0]
        j = int(np.argmin(np.abs(xr[d.order_r] - 0.5)))
        if abs(xr[d.order_r][j] - 0.5) > 1e-12:
            raise ValueError("S = 1/2 is not a node of this mesh")
        return 2 * int(d.order_r[j]) + 1

    def _accepted(self, h, T_new):
        super()._accepted(h, T_new)
        if self._record is None:
            return
        st, i = self.stepper, self._dof
        if hasattr(st, "_stage_hist"):  # Radau IIA: the step's polynomial in x = (T - t_n) / h
            tp, hp, rp, Rp, *_ = st._stage_hist
            coef = st._vander_inv[0] @ np.array([rp[i], *[R[i] for R in Rp]])
            self._record.append((tp, hp, coef))
        else:
            e = st._ends[-1]
            self._record.append((e.t, float(e.r[i]), float(e.v[i])))

    def ym_at(self, T_out, dt: float) -> np.ndarray:
        """Ym at the dimensionless times T_out of the run at the step dt (T_out[0] = 0)."""
        keep = self.time_step
        self._dof = self._mid_dof()
        self._record = []
        self.time_step = dt
        try:
            outs = list(self.solve([0.0, float(T_out[-1])]))
        finally:
            self.time_step = keep
        rec, self._record = self._record, None
        ym0 = outs[0][2].midpoint_deflection()
        T = np.asarray(T_out, float)
        if isinstance(rec[0][2], np.ndarray):  # Radau
            starts = np.array([r[0] for r in rec])
            j = np.clip(np.searchsorted(starts, T, side="right") - 1, 0, len(rec) - 1)
            hp = np.array([r[1] for r in rec])[j]
            x = (T - starts[j]) / hp
            coef = np.array([r[2] for r in rec])[j]  # (outputs, s + 1), lowest first
            y = np.zeros_like(T)
            for k in range(coef.shape[1] - 1, -1, -1):
                y = y * x + coef[:, k]
        else:  # cubic Hermite between step ends (the rest state at T = 0)
            v0 = 0.0
            t = np.array([0.0, *[r[0] for r in rec]])
            r_ = np.array([ym0, *[r[1] for r in rec]])
            v = np.array([v0, *[r[2] for r in rec]])
            j = np.clip(np.searchsorted(t, T, side="right") - 1, 0, t.size - 2)
            h = t[j + 1] - t[j]
            s_ = (T - t[j]) / h
            s2, s3 = s_ * s_, s_ * s_ * s_
            y = (
                (2 * s3 - 3 * s2 + 1) * r_[j]
                + (s3 - 2 * s2 + s_) * h * v[j]
                + (3 * s2 - 2 * s3) * r_[j + 1]
                + (s3 - s2) * h * v[j + 1]
            )
        y[T <= 0.0] = ym0
        return y


def check_ym(solver: YmSolver, T_out, dt: float) -> float:
    """The largest |Ym| difference between :meth:`YmSolver.ym_at` and the solver's full outputs."""
    keep = solver.time_step
    solver.time_step = dt
    try:
        full = np.array([s.midpoint_deflection() for _, _, s in solver.solve(T_out)])
    finally:
        solver.time_step = keep
    return float(np.max(np.abs(full - solver.ym_at(T_out, dt))))


def _solver(scene) -> YmSolver:
    """The scene's FE solver (``runs.runner.make_solver``'s arguments, fixed steps)."""
    from runs.petsc_options import check_scene_options
    from runs.scene import check_solver_limits

    check_solver_limits(scene, "fe")
    d = scene.discretization
    return YmSolver(
        scene.rod_problem(),
        elements=d.elements,
        time_step=d.time_step / scene.groups().t_star,
        rho_inf=d.rho_inf,
        petsc_options=check_scene_options(scene.solver.petsc),
        integrator=d.integrator,
        max_steps=d.max_steps,
    )


def _factors(scene, comp: Comp) -> tuple[float, float]:
    d = scene.discretization
    p = est_.TIME_ORDER[d.integrator]
    q = est_.space_order(d.elements, "fe")
    n_c = est_._like(d.elements / comp.mesh_div, d.elements) if comp.mesh_div > 1 else d.elements
    return comp.k**p, (d.elements / n_c) ** q, n_c


def run_scheme(scene, columns: dict, summary: dict, comps: list[Comp], shared: YmSolver) -> dict:
    """The estimate of one scheme: {"estimate": ..., "cpu": companions' CPU [s]}."""
    g = scene.groups()
    t_out, _ = output_schedule(scene)
    T = t_out / g.t_star
    dt = scene.discretization.time_step / g.t_star
    companions, runs_, cpu = [], [], 0.0
    solvers = {1: shared}
    for c in comps:
        a_t, a_s, n_c = _factors(scene, c)
        c0 = time.process_time()
        if c.mesh_div not in solvers:
            sc = replace(scene, discretization=replace(scene.discretization, elements=n_c))
            solvers[c.mesh_div] = _solver(sc)
        what = f"dt x {c.k:g}" + (f", N {n_c}" if c.mesh_div > 1 else "")
        try:
            ym = solvers[c.mesh_div].ym_at(T, c.k * dt)
        except SolverError as exc:  # (as runs.runner._companion_run: the estimate is unresolved)
            cpu += time.process_time() - c0
            runs_.append({"error": f"{what}: {exc}"})
        else:
            cpu += time.process_time() - c0
            cols = {**columns, "Ym": ym}
            scal = onset(cols)
            scal["onset"] = classify_onset(cols)["onset"]
            runs_.append({"columns": cols, "summary": scal})
        companions.append(
            est_.Companion({}, a_t, a_s if c.mesh_div > 1 else 1.0, what, order_check=c.check)
        )
    finer = any(c.k < 1 for c in comps)
    # (a check coarser than the coarse pair's 2 dt; the finer scheme's check at 2 dt is the
    # estimate's own, runs.estimate.time_order_check)
    coarse_check = [i for i, c in enumerate(comps) if c.check and c.k > 2.0]
    extra = {}
    if coarse_check and not any("error" in r for r in runs_):
        # the order from dt, 2 dt, 4 dt: max |Y_4 - Y| / max |Y_2 - Y| = 2^p + 1 in range
        (i4,) = coarse_check
        p = est_.TIME_ORDER[scene.discretization.integrator]
        y = np.asarray(columns["Ym"])
        i2 = next(i for i, c in enumerate(comps) if c.k == 2.0 and c.mesh_div == 1)
        num = float(np.max(np.abs(runs_[i4]["columns"]["Ym"] - y)))
        den = float(np.max(np.abs(runs_[i2]["columns"]["Ym"] - y)))
        p_obs = math.log2(max(num / den - 1.0, 1e-12)) if den > 0 else float(p)
        p_eff = min(max(p_obs, p - est_.ORDER_SLACK), p)
        extra = {"time_order_observed": p_obs, "time_in_range": p_obs >= p - est_.ORDER_SLACK}
        companions = [
            replace(c, a_time=2.0**p_eff if comps[i].k == 2.0 else c.a_time)
            for i, c in enumerate(companions)
            if i != i4
        ]
        runs_ = [r for i, r in enumerate(runs_) if i != i4]
    e = est_.estimate(scene, "fe", columns, summary, companions, runs_, finer=finer)
    e.update(extra)
    return {"estimate": e, "cpu": cpu}


def run_today(scene, columns: dict, summary: dict) -> dict:
    """Today's estimate: ``runs.runner.companion_step`` (separate runs, full outputs)."""
    from runs.runner import companion_step

    sc = replace(scene, discretization=replace(scene.discretization, error_estimate=True))
    c0 = time.process_time()
    add = companion_step(sc, "fe", columns, summary)
    return {"estimate": add["estimate"], "cpu": time.process_time() - c0}


def check(sp, accuracy: float, schemes: list[str], integrator: str | None) -> list[dict]:
    """Every scheme's estimate of one specimen at one target against the fine reference."""
    ec.INTEGRATOR["integrator"] = integrator
    scene = ec._scene(sp, accuracy, ["discretization.error_estimate=false"])
    scene = est_.initial_choice(scene, "fe")
    res = run_scene(scene, "fe", out_dir=None, quiet=True)
    s = res.summary
    # the run's solve in CPU time, as the runner makes it (set-up, steps, rows; no files)
    from runs.runner import solve_columns

    c0 = time.process_time()
    solve_columns(scene, "fe")
    cpu_solve = time.process_time() - c0
    shared = _solver(scene)  # (the run's own solver in the wiring: its set-up is not counted)
    ref = ec.reference_columns(scene, s["discretization"])
    y, t = res.columns["Ym"], res.columns["t"]
    true_dy = float(np.max(np.abs(y - np.interp(t, ref["t"], ref["Ym"]))))
    ref_on = onset(ref)
    rows = []
    for name in schemes:
        if name == "today":
            r = run_today(scene, res.columns, s)
        else:
            r = run_scheme(scene, res.columns, s, SCHEMES[name], shared)
        e = r["estimate"]
        samp = e.get("sampling") or {}
        items = [("max_dYm", e.get("max_dYm"), true_dy)]
        for key in ("C_c", "t_c"):
            if s.get(key) is None or ref_on.get(key) is None or e.get(key) is None:
                continue
            items.append((key, e[key] - samp.get(key, 0.0), abs(s[key] - ref_on[key])))
        for q, est, true in items:
            rows.append(
                {
                    "specimen": sp.name,
                    "accuracy": accuracy,
                    "integrator": scene.discretization.integrator,
                    "elements": scene.discretization.elements,
                    "time_step": scene.discretization.time_step,
                    "scheme": name,
                    "quantity": q,
                    "estimate": est,
                    "true_error": true,
                    "ratio": ec._ratio(est, true),
                    "cpu_companions": r["cpu"],
                    "cpu_solve": cpu_solve,
                    "cost_ratio": r["cpu"] / cpu_solve,
                    "resolved": e.get("resolved"),
                    "time_in_range": e.get("time_in_range"),
                }
            )
    return rows


PROTOTYPE_SCHEMES = {
    "generalized-alpha": "pair_2dt",
    "radau3": "radau_finer",
    "radau5": "radau_finer",
}
"""The scheme :func:`prototype_estimate` runs for each fixed-step integrator."""


@contextlib.contextmanager
def prototype_estimate(schemes: dict | None = None):
    """``runs.runner.companion_step`` with lean companions (the wiring this study proposes).

    Fixed-step FE runs of a cantilever get their estimate from :func:`run_scheme` (companions
    that compute Ym only, the run's mesh on one solver) with the scheme of
    :data:`PROTOTYPE_SCHEMES`; everything else (adaptive steps, arches, the MoL) keeps
    today's companions. The returned estimate has the same keys, and its ``wall_time``.
    """
    import runs.runner as rr

    schemes = {**PROTOTYPE_SCHEMES, **(schemes or {})}
    orig = rr.companion_step

    def companion_step(scene, kind, columns, summary, petsc_options=None):
        d = scene.discretization
        name = schemes.get(d.integrator)
        if (
            kind != "fe"
            or d.adaptive
            or not d.error_estimate
            or scene.support.kind != "cantilever"
            or name is None
            or columns["t"].size < 2
        ):
            return orig(scene, kind, columns, summary, petsc_options)
        t0 = time.perf_counter()
        r = run_scheme(scene, columns, summary, SCHEMES[name], _solver(scene))
        r["estimate"]["wall_time"] = time.perf_counter() - t0
        return {"estimate": r["estimate"]}

    rr.companion_step = companion_step
    try:
        yield
    finally:
        rr.companion_step = orig


_WORKER = """
import sys, numpy as np
from runs.studies import cheap_estimate as ce
sp, acc, integ, path = sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4]
np.savez(path, **ce.companions_only(sp, acc, integ))
"""


def _resolved(sp, accuracy: float, integrator: str | None):
    ec.INTEGRATOR["integrator"] = integrator
    scene = ec._scene(sp, accuracy, ["discretization.error_estimate=false"])
    return est_.initial_choice(scene, "fe")


def companions_only(name: str, accuracy: float, integrator: str) -> dict:
    """The ``pair_2dt`` companions' Ym of a specimen (what the second process computes)."""
    scene = _resolved(BY_NAME[name], accuracy, integrator)
    g = scene.groups()
    T = output_schedule(scene)[0] / g.t_star
    dt = scene.discretization.time_step / g.t_star
    n_c = _factors(scene, Comp(2.0, 2))[2]
    coarse = replace(scene, discretization=replace(scene.discretization, elements=n_c))
    return {"y1": _solver(scene).ym_at(T, 2 * dt), "y2": _solver(coarse).ym_at(T, 2 * dt)}


def concurrent_companions(name: str, accuracy: float, integrator: str, repeats: int) -> dict:
    """Wall [s]: the run alone, run + companions in turn, run with companions alongside."""
    import os
    import subprocess
    import sys
    import tempfile

    sp = BY_NAME[name]
    scene = _resolved(sp, accuracy, integrator)
    run_scene(scene, "fe", out_dir=None, quiet=True)  # (imports, JIT)
    out = {"alone": [], "in_turn": [], "alongside": []}
    root = Path(__file__).resolve().parents[2]
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_scene(scene, "fe", out_dir=None, quiet=True)
        out["alone"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        res = run_scene(scene, "fe", out_dir=None, quiet=True)
        companions_only(name, accuracy, integrator)
        out["in_turn"].append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "c.npz")
            t0 = time.perf_counter()
            p = subprocess.Popen(
                [sys.executable, "-c", _WORKER, name, str(accuracy), integrator, path], cwd=root
            )
            res = run_scene(scene, "fe", out_dir=None, quiet=True)
            if p.wait() != 0:
                raise RuntimeError("the companions' process failed")
            with np.load(path) as f:
                ys = [f["y1"], f["y2"]]
            out["alongside"].append(time.perf_counter() - t0)
        assert np.all(np.isfinite(ys[0])) and res.columns["t"].size == ys[0].size
    return out


def main(argv=None):
    """Run the study (module docstring); returns the rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--specimen", action="append", choices=sorted(BY_NAME))
    ap.add_argument("--accuracy", type=float, action="append")
    ap.add_argument("--scheme", action="append", choices=sorted(SCHEMES))
    ap.add_argument("--integrator", default="generalized-alpha")
    ap.add_argument("--out", default="results/cheap_estimate")
    ap.add_argument("--concurrent", action="store_true", help="wall: companions alongside")
    ap.add_argument("--repeats", type=int, default=3, help="(--concurrent)")
    args = ap.parse_args(argv)
    if args.concurrent:
        import os
        import statistics

        for name in args.specimen or ["straight"]:
            for acc in args.accuracy or [1e-3]:
                load = os.getloadavg()[0]
                r = concurrent_companions(name, acc, args.integrator, args.repeats)
                med = {k: statistics.median(v) for k, v in r.items()}
                print(
                    f"{name} {acc:g} (load {load:.1f}): run alone {med['alone']:.3f} s, "
                    f"companions in turn +{med['in_turn'] - med['alone']:.3f} s, alongside in "
                    f"a second process +{med['alongside'] - med['alone']:.3f} s"
                )
        return None
    schemes = args.scheme or DEFAULT_SCHEMES[args.integrator]
    rows = []
    print(
        f"{'specimen':28s} {'target':>7s} {'N':>3s} {'dt[ms]':>7s} {'scheme':>16s} "
        f"{'quantity':>8s} {'estimate':>9s} {'true':>9s} {'ratio':>6s} {'cost':>6s}"
    )
    for name in args.specimen or DEFAULT_SPECIMENS:
        for acc in args.accuracy or [1e-3, 1e-4]:
            for r in check(BY_NAME[name], acc, schemes, args.integrator):
                rows.append(r)
                f = lambda v: "-" if v is None else f"{v:9.3g}"  # noqa: E731
                print(
                    f"{r['specimen']:28s} {acc:7.0e} {r['elements']:3d} "
                    f"{1e3 * r['time_step']:7.3f} {r['scheme']:>16s} {r['quantity']:>8s} "
                    f"{f(r['estimate'])} {f(r['true_error'])} {r['ratio']:6.2f} "
                    f"{r['cost_ratio']:6.2f}",
                    flush=True,
                )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "cheap_estimate.csv", list(rows[0]), rows)
    print("scheme: within [1/3, 3] / checked, cost ratio median (max)")
    for name in schemes:
        rs = [r for r in rows if r["scheme"] == name and r["true_error"] is not None]
        ok = [r for r in rs if 1 / 3 <= r["ratio"] <= 3]
        costs = sorted({(r["specimen"], r["accuracy"]): r["cost_ratio"] for r in rs}.values())
        med = costs[len(costs) // 2] if costs else math.nan
        print(f"  {name:16s} {len(ok)} / {len(rs)}, cost {med:.2f} ({max(costs, default=0):.2f})")
    return rows


if __name__ == "__main__":
    main()
