"""Where an FE time step spends its time, and whether a run's memory stays flat.

    python -m runs.studies.profile_step [--elements 100] [--steps 1500] [--memory-steps 20000]

Profile (the straight-cantilever alpha = 10 protocol, its first ``--steps`` steps of 1 ms, so
the beam goes through the buckling onset), per Newton iteration, for PETSc's LU (the default)
and MUMPS side by side:

- LU: PETSc's own log (events MatLUFactorSym, MatLUFactorNum, MatSolve) of the run;
- assembly: DOLFINx's assemble calls as the lean SNES callbacks make them (``fem.newton``;
  Jacobian: zero, assemble_matrix, finalise; residual: zero, assemble_vector and the clamp
  rows in one local view of the vector), timed on their own, repeated at the final state (the
  compiled kernels and their thin Python wrappers), times the number of Jacobian and residual
  evaluations; the residual callback as SNES calls it is timed alone too;
- callbacks (Python): the time PETSc logs for the residual and Jacobian callbacks
  (SNESFunctionEval, SNESJacobianEval) minus the assembly: DOLFINx's callback glue (copying
  the iterate into the Function, ghost updates) and gyrorod's timers;
- SNES rest: SNESSolve minus the callbacks and the LU (Newton loop, line search, norms);
- stepping (Python): the wall time outside SNESSolve (loads, generalized-alpha history,
  predictor, the generator).

Target of the performance issue: Python below half of the iteration's time at N = 100.

Memory: a long constant-Omega run writing every output (timeseries, centreline, VTU, checkpoint)
to a temporary directory; the resident set size is read from /proc at 10 %, 50 % and 100 % of
the outputs (by an output callback of the solver, ``fem.callbacks``); the growth per 1000 steps
after the first 10 % is printed (flat: well below 1 MB).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from fem.petsc_init import PETSc

from fem.callbacks import SolverCallback
from runs.run import make_solver, output_schedule, run_scene
from runs.scene import SCENES_DIR, load_scene
from runs.verification.reference import case_scene

PETSc.Log.begin()

LU = {"petsc": {}, "mumps": {"pc_factor_mat_solver_type": "mumps"}}


def _solver(elements: int, steps: int, lu: str):
    scene = case_scene(
        "straight_alpha10", [f"discretization.elements={elements}", "discretization.time_step=1e-3"]
    )
    solver = make_solver(scene, "fe", petsc_options=LU[lu])
    T_end = steps * 1e-3 / scene.groups().t_star
    return solver, [T_end * k / 10 for k in range(11)]


def _run(solver, times) -> float:
    t0 = time.perf_counter()
    for _ in solver.solve(times):
        pass
    return time.perf_counter() - t0


def _kernel_times(solver, repeat: int = 200) -> tuple[float, float, float]:
    """Per call: (Jacobian assembly, residual assembly, the residual callback as SNES calls it).

    The assemblies as the lean SNES callbacks make them (``fem.newton.lean_callbacks``); the
    callback is the stepper's SNES function itself (its Python glue included), so that the
    study run by path against an older tree times that tree's callback.
    """
    from dolfinx.fem import assemble_vector
    from dolfinx.fem.petsc import assemble_matrix

    prob, bcs = solver.stepper.problem, solver.disc.bcs
    A, b, x = prob.A, prob.b, prob.x
    snes = prob.solver
    _, (callback, _, _) = snes.getFunction()

    def jacobian():
        A.zeroEntries()
        assemble_matrix(A, prob.J, bcs=bcs, diag=1.0)
        A.assemble()

    def residual():
        xa = x.getArray(readonly=True)
        with b.localForm() as loc:
            a = loc.array_w
            a[:] = 0.0
            assemble_vector(a, prob.F)
            for bc in bcs:
                bc.set(a, xa, -1.0)

    out = []
    for f in (jacobian, residual, lambda: callback(snes, x, b)):
        f()
        t0 = time.perf_counter()
        for _ in range(repeat):
            f()
        out.append((time.perf_counter() - t0) / repeat)
    return out[0], out[1], out[2]


EVENTS = ("MatLUFactorSym", "MatLUFactorNum", "MatSolve")


EVENTS = (
    "MatLUFactorSym",
    "MatLUFactorNum",
    "MatSolve",
    "SNESSolve",
    "SNESFunctionEval",
    "SNESJacobianEval",
)


def _log() -> dict[str, tuple[float, int]]:
    out = {}
    for n in EVENTS:
        info = PETSc.Log.Event(n).getPerfInfo()
        out[n] = (info["time"], info["count"])
    return out


def profile(elements: int, steps: int) -> list[dict]:
    """The time per Newton iteration, split (all in s).

    Assembly calls, LU, the callbacks' Python glue, the rest of SNES, and gyrorod's stepping
    outside SNES.
    """
    rows = []
    for lu in LU:
        solver, times = _solver(elements, steps, lu)
        _run(solver, times[:2])  # warm up (first solves, JIT caches)
        e0 = _log()
        wall = _run(solver, times)
        e1 = _log()
        d = {n: e1[n][0] - e0[n][0] for n in EVENTS}
        cnt = {n: e1[n][1] - e0[n][1] for n in EVENTS}
        its = solver.stats["newton_iterations"]
        t_jac, t_res, t_callback = _kernel_times(solver)
        assembly = cnt["SNESJacobianEval"] * t_jac + cnt["SNESFunctionEval"] * t_res
        lu_time = d["MatLUFactorSym"] + d["MatLUFactorNum"] + d["MatSolve"]
        callbacks = d["SNESFunctionEval"] + d["SNESJacobianEval"]
        glue = max(0.0, callbacks - assembly)
        snes_other = max(0.0, d["SNESSolve"] - callbacks - lu_time)
        stepping = max(0.0, wall - d["SNESSolve"])
        python = glue + stepping
        rows.append(
            {
                "lu": lu,
                "steps": solver.stats["steps"],
                "iterations": its,
                "per_iteration_ms": 1e3 * wall / its,
                "assembly_ms": 1e3 * assembly / its,
                "factorisation_ms": 1e3 * lu_time / its,
                "callback_python_ms": 1e3 * glue / its,
                "snes_other_ms": 1e3 * snes_other / its,
                "stepping_python_ms": 1e3 * stepping / its,
                "python_share": python / wall,
                "residuals_per_iteration": cnt["SNESFunctionEval"] / its,
                "jacobians_per_iteration": cnt["SNESJacobianEval"] / its,
                "residual_callback_us": 1e6 * t_callback,
            }
        )
    return rows


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    return float("nan")


class _Memory(SolverCallback):
    """The resident set size when 10 %, 50 % and 100 % of the outputs are done."""

    def __init__(self, n_out: int):
        self.n_out = n_out
        self.marks: dict[float, float] = {}

    def on_output(self, k, T, state):
        frac = (k + 1) / self.n_out
        for m in (0.1, 0.5, 1.0):
            if m not in self.marks and frac >= m:
                self.marks[m] = rss_mb()


def memory(elements: int, steps: int) -> dict:
    """RSS along a long run that writes everything (see the module docstring)."""
    scene = load_scene(
        SCENES_DIR / "cantilever_straight.toml",
        [
            "loading.kind='constant'",
            "loading.omega=11.0",
            "geometry.natural_curvature=1.5",
            f"discretization.elements={elements}",
            "discretization.time_step=1e-3",
            f"loading.duration={steps * 1e-3}",
            "output.interval=0.002",
            "output.frame_interval=0.02",
        ],
    )
    watch = _Memory(output_schedule(scene)[0].size)

    def factory(sc, kind, petsc_options=None):
        return make_solver(sc, kind, petsc_options, callbacks=[watch])

    with tempfile.TemporaryDirectory() as d:
        res = run_scene(scene, "fe", Path(d) / "run", quiet=True, solver_factory=factory)
    marks = watch.marks
    steps_done = res.summary["solver_stats"]["steps"]
    growth = (marks[1.0] - marks[0.1]) / (0.9 * steps_done / 1000.0)
    return {
        "steps": steps_done,
        "rss_10": marks[0.1],
        "rss_50": marks[0.5],
        "rss_100": marks[1.0],
        "growth_mb_per_1000_steps": growth,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=100)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--memory-steps", type=int, default=20000)
    args = ap.parse_args(argv)
    rows = profile(args.elements, args.steps)
    print(
        f"FE step profile, {args.elements} P2 elements, straight_alpha10, "
        f"{rows[0]['steps']} steps of 1 ms, per Newton iteration "
        f"({rows[0]['residuals_per_iteration']:.2f} residuals, "
        f"{rows[0]['jacobians_per_iteration']:.2f} Jacobians):"
    )
    cols = (
        "per_iteration_ms",
        "assembly_ms",
        "factorisation_ms",
        "callback_python_ms",
        "snes_other_ms",
        "stepping_python_ms",
    )
    heads = ("total", "assembly", "LU", "callbacks", "SNES rest", "stepping")
    print(
        f"{'LU':6s} {'iterations':>10s} " + " ".join(f"{h:>10s}" for h in heads) + "  Python share"
    )
    for r in rows:
        print(
            f"{r['lu']:6s} {r['iterations']:10d} "
            + " ".join(f"{r[c]:7.3f} ms" for c in cols)
            + f"  {r['python_share']:.2f}"
        )
    print(
        "(assembly: DOLFINx's assemble calls; callbacks: the rest of the SNES residual and "
        "Jacobian callbacks, Python; SNES rest: PETSc's Newton loop and line search; "
        "stepping: gyrorod outside SNES, Python. Python share = (callbacks + stepping) / total)"
    )
    a, b = rows[0], rows[1]
    print(f"one residual callback as SNES calls it: {a['residual_callback_us']:.1f} us")
    print(
        f"MUMPS / PETSc LU time per iteration: {b['per_iteration_ms'] / a['per_iteration_ms']:.2f}"
    )
    if args.memory_steps:
        m = memory(min(args.elements, 32), args.memory_steps)
        print(
            f"memory, {m['steps']} steps writing all outputs: RSS {m['rss_10']:.1f} / "
            f"{m['rss_50']:.1f} / {m['rss_100']:.1f} MB at 10 / 50 / 100 %; growth "
            f"{m['growth_mb_per_1000_steps']:.3f} MB per 1000 steps"
        )
    return rows


if __name__ == "__main__":
    main()
