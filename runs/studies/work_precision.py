"""The work-precision bookkeeping shared by the benchmark and its PyElastica peer.

The benchmark cases (``straight_alpha10``, the cantilever protocol; ``arch_snap``, the arch
snap-through to the arrest), one run of a solver on them (:func:`run`) and their references; the
error measure and the wall time at equal error along a family's Pareto front are
``postprocess.work_precision``'s. ``runs.studies.benchmark`` and
``runs.studies.pyelastica_peer`` both use this module; neither imports the other's helpers.
"""

from __future__ import annotations

import time

import numpy as np

from runs.run import make_solver, output_schedule
from runs.verification.reference import case_scene, source_data_dir

CASE = "straight_alpha10"
OUTPUT = ["output.interval=0.01", "output.frame_interval=0.01"]
FE_ELEMENTS = 32
ARCH_CASE = "arch_snap"
ARCH_OUTPUT = ["output.interval=0.005", "output.frame_interval=0.005"]
ARCH_WINDOW = 1.60  # s: through the snap to the arrest
TARGETS = {"cantilever": 1e-3, "arch": 1e-3}
CANTILEVER_TARGETS = (1e-3, 1e-4)
"""The cantilever's wall-time ratios are reported at both (the issue's 100x PyElastica at 1e-3,
10x the MoL at 1e-4)."""


def scene(extra, case=CASE):
    """The benchmark scene of ``case`` (its output interval) with the overrides ``extra``."""
    return case_scene(case, [*(OUTPUT if case == CASE else ARCH_OUTPUT), *extra])


def run(extra, solver, case=CASE, t_end=None):
    """One run of ``solver`` on the case with overrides ``extra``.

    Outputs up to t_end (s) only, and the solvers integrate no further than the last output.

    Returns:
        (t [s], Ym, wall time with set-up [s], solver stats).
    """
    sc = scene(extra, case)
    g = sc.groups()
    t_out, _ = output_schedule(sc)
    if t_end is not None:
        t_out = t_out[t_out <= t_end + 1e-12]
    wall0 = time.perf_counter()
    s = make_solver(sc, solver)
    ym = np.array([st.midpoint_deflection() for _, _, st in s.solve(t_out / g.t_star)])
    return t_out, ym, time.perf_counter() - wall0, dict(s.stats)


def run_default(accuracy, case=CASE):
    """The default path on the case: ``run_scene`` as ``gyrorod run`` runs it, without files.

    The discretization left to ``discretization.accuracy`` (the first choice, the error
    estimate's companions, a refined run where the estimate misses the target); the wall time
    is all of it, the time series the last run's.

    Returns:
        (t [s], Ym, wall time with set-up and estimate [s], the last run's solver stats).
    """
    from runs.run import run_scene

    sets = [
        f"discretization.accuracy={accuracy}",
        "discretization.elements='auto'",
        "discretization.time_step='auto'",
        "output.fields=['timeseries']",
    ]
    wall0 = time.perf_counter()
    res = run_scene(scene(sets, case), out_dir=None, quiet=True)
    wall = time.perf_counter() - wall0
    return res.columns["t"], res.columns["Ym"], wall, dict(res.summary.get("solver_stats", {}))


def reference(kind: str, which: str = "cantilever"):
    """The reference (t, Ym) of a benchmark scene.

    Args:
        kind: cantilever reference: "mol" (the stored MoL run of the source checkout's
            ``tests/data/reference``, N = 100: its own error is ~6e-5, second order in N) or
            "fe" (FE, 32 elements, generalized-alpha at dt = 1.25e-4 s).
        which: "cantilever" or "arch" (always FE, 64 elements, dt = 2.5e-5 s, rho_inf 0.5).
    """
    if which == "arch":
        t, ym, _, _ = run(
            [
                "discretization.elements=64",
                "discretization.time_step=2.5e-5",
                "discretization.rho_inf=0.5",
            ],
            "fe",
            ARCH_CASE,
            ARCH_WINDOW,
        )
        return t, ym
    if kind == "mol":
        d = source_data_dir()
        if d is None:
            raise FileNotFoundError(
                "the stored MoL reference is in tests/data/reference of a "
                "source checkout; use kind='fe' elsewhere"
            )
        data = np.genfromtxt(d / f"{CASE}.csv", delimiter=",", names=True)
        return data["t"], data["Ym"]
    t, ym, _, _ = run(
        [f"discretization.elements={FE_ELEMENTS}", "discretization.time_step=1.25e-4"], "fe"
    )
    return t, ym


def fe_sets(elements, dt, rho_inf=None, adaptive_tol=None, integrator=None):
    """The overrides of an FE run.

    Elements, time step [s], rho_inf, adaptive tolerance and integrator (default: the scene's).
    """
    sets = [f"discretization.elements={elements}", f"discretization.time_step={dt}"]
    if integrator is not None:
        sets.append(f"discretization.integrator='{integrator}'")
    if rho_inf is not None:
        sets.append(f"discretization.rho_inf={rho_inf}")
    # fixed steps unless a tolerance is given: the arch scene itself steps adaptively
    sets += (
        ["discretization.adaptive=true", f"discretization.tolerance={adaptive_tol}"]
        if adaptive_tol is not None
        else ["discretization.adaptive=false"]
    )
    return sets


def mol_sets(n, rtol):
    """The overrides of a MoL run: N and rtol (atol = rtol / 100)."""
    return [
        f"discretization.elements={n}",
        f"discretization.rtol={rtol}",
        f"discretization.atol={rtol * 1e-2}",
    ]
