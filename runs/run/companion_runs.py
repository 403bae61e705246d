"""Running a finished run's companions: its error estimate and an arch's outcome check.

With ``discretization.error_estimate`` the companions of ``runs.run.companions.companions``
(FE: 2 dt, then 2 dt and N / 2; Radau IIA: dt / 2, then N / 2; MoL: N / 2) are run for their
time series only (:func:`solve_columns`) and combined by ``runs.run.estimate.estimate``. The
companions of a fixed-step FE cantilever compute Ym alone (:class:`LeanCompanions`: the run's
own solver again where the mesh is the run's, ``fem.midpoint``), the same numbers to round-off
at the cost of their steps only. Arches
with ``discretization.outcome_check`` are rerun one level coarser in time, which decides
whether the snap outcome is resolved (``runs.run.outcome.outcome_resolved``); for the FE that
rerun is the estimate's first companion, run once. A companion that fails leaves the outcome
unresolved and the estimate empty; an interrupted one (Ctrl-C) is reported as such, and the
run itself stays complete.
"""

from __future__ import annotations

import time
from array import array
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem.callbacks import SolverCallback, StepInfo
from fem.problem import SolverError
from postprocess import metrics
from postprocess.io import TIMESERIES_COLUMNS
from runs.errors import SceneError
from runs.run.certify import OutcomeCertifier
from runs.run.companions import (
    Companion,
    companion_scene,
    companions,
    decision_companion,
    finer_in_time,
    refined_scene,
    refinement,
)
from runs.run.estimate import CompanionRun, Estimate, estimate, interrupted
from runs.run.outcome import outcome_resolved, snap_summary
from runs.run.outcome_levels import Level, level_runner, refine
from runs.run.outputs import LoadingRows, output_row, output_schedule
from runs.run.progress import Progress, run_progress
from runs.run.sanity import check_finite
from runs.run.solver import SolverFactory, make_solver
from runs.run.stop import StopState
from runs.scene.model import Scene
from runs.scene.validate import check_solver_limits


@dataclass
class CompanionReport:
    """What a finished run's companion runs add to its summary.

    Attributes:
        outcome_check: arches: the coarser rerun's readings and the decision time (or its
            error); None without an outcome check.
        outcome_resolved: whether that rerun confirms the outcome (None: interrupted).
        estimate: the error estimate (None without ``discretization.error_estimate``).
    """

    outcome_check: dict | None = None
    outcome_resolved: bool | None = None
    estimate: Estimate | None = None

    def entries(self) -> dict:
        """The summary keys: ``outcome_resolved``, ``outcome_check``, ``estimate``."""
        out: dict = {}
        if self.outcome_check is not None:
            out.update(outcome_resolved=self.outcome_resolved, outcome_check=self.outcome_check)
        if self.estimate is not None:
            out["estimate"] = self.estimate.to_dict()
        return out


@dataclass(frozen=True)
class Solvers:
    """How a run's companions are solved: the run's factory, options and stop request.

    ``quiet``: no progress display of the companions (``runs.run.progress``).
    """

    factory: SolverFactory = make_solver
    petsc_options: dict | None = None
    stop: StopState = field(default_factory=StopState)
    quiet: bool = True


def solve_columns(
    scene: Scene,
    kind: str,
    petsc_options: dict | None = None,
    t_end: float | None = None,
    *,
    solver_factory: SolverFactory = make_solver,
    stop: StopState | None = None,
    progress: Progress | None = None,
    certifier: OutcomeCertifier | None = None,
) -> dict:
    """Run a scene for its time series only (no files, no summary, no companions of its own).

    ``t_end`` [s]: stop after the first output at or after it (default: the whole protocol).
    A request on ``stop`` (Ctrl-C, SIGTERM) ends it with KeyboardInterrupt after the current
    output. ``progress`` is told each output time (and closed at the end). ``certifier``
    (``runs.run.certify``) watches the outputs and ends the run where it says so.
    """
    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    t_out, _ = output_schedule(scene)
    if t_end is not None:
        t_out = t_out[: max(int(np.searchsorted(t_out, t_end)) + 1, 2)]
    rows: dict[str, array] = {c: array("d") for c in TIMESERIES_COLUMNS}
    loading = LoadingRows.of(g, prog, t_out)
    try:
        built = certifier.solver_scene() if certifier is not None else scene
        solver = solver_factory(built, kind, petsc_options)
        for k, T, state in solver.solve(t_out / g.t_star):
            t = float(t_out[k])
            check_finite(state, k, float(T), loading.force_bound[k])
            for c, v in output_row(g, prog, L, R, t, T, state, None, loading.at(k)).items():
                if c in rows:
                    rows[c].append(v)
            if progress is not None:
                progress.update(t)
            if stop is not None and stop.requested:
                raise KeyboardInterrupt
            if certifier is not None and certifier.observe(float(T), state):
                break
    finally:
        if progress is not None:
            progress.close()
    return {c: np.asarray(v, float) for c, v in rows.items()}


LOADING_COLUMNS = ("t", "T", "Omega", "dOmega", "C", "E", "phi")
"""The time-series columns that depend on the output time alone (the same in every companion)."""


class _StopCheck(SolverCallback):
    """Shows a companion's progress; ends its solve (KeyboardInterrupt) once a stop is requested.

    ``t_star``: the scene's time scale [s] (the progress counts simulated seconds).
    """

    def __init__(self, stop: StopState, progress: Progress | None = None, t_star: float = 1.0):
        self.stop, self.progress, self.t_star = stop, progress, t_star

    def on_step(self, info: StepInfo) -> None:
        """Raise at the first step after the request."""
        if self.stop.requested:
            raise KeyboardInterrupt
        if self.progress is not None:
            self.progress.update(info.T * self.t_star)


@dataclass
class LeanCompanions:
    """Companions that compute Ym alone: a fixed-step FE cantilever's (:func:`lean_companions`).

    A companion on the run's mesh reruns the run's solver (no set-up: its forms, JIT modules and
    matrices are the run's) at its own step; one on another mesh builds a solver once. Both
    evaluate Ym at the run's output times from the steps' dense output (``fem.midpoint``); the
    columns of the loading (:data:`LOADING_COLUMNS`) are the run's.

    Attributes:
        columns: the run's time series.
        solver: the run's solver (finished).
        solvers: the run's factory, options and stop request.
        meshes: the solvers built so far, by elements.
    """

    columns: dict
    solver: Any
    solvers: Solvers
    meshes: dict = field(default_factory=dict)

    def __post_init__(self):
        if getattr(self.solver, "energy", None) is None:  # (an energy meter would slow it)
            self.meshes[self.solver.elements] = self.solver

    def run(self, scene: Scene, progress: Progress | None = None) -> dict:
        """The companion ``scene``'s columns (the loading's and Ym).

        ``progress`` is told each step's time and closed at the end.
        """
        from fem.midpoint import midpoint_deflections

        check_solver_limits(scene, "fe")
        d = scene.discretization
        solver = self.meshes.get(d.elements)
        if solver is None:
            solver = self.solvers.factory(scene, "fe", self.solvers.petsc_options)
            self.meshes[d.elements] = solver
        g = scene.groups()
        assert d.time_step is not None
        T = np.asarray(self.columns["t"], float) / g.t_star
        check = _StopCheck(self.solvers.stop, progress, g.t_star)
        try:
            ym = midpoint_deflections(
                solver, T, time_step=d.time_step / g.t_star, callbacks=[check]
            )
        finally:
            if progress is not None:
                progress.close()
        out = {c: np.asarray(self.columns[c], float) for c in LOADING_COLUMNS if c in self.columns}
        out["Ym"] = ym
        return out


def lean_companions(scene: Scene, kind: str, columns: dict, solver, solvers: Solvers):
    """The :class:`LeanCompanions` of a run, or None where its companions run in full.

    Lean: FE cantilevers with inertia at fixed steps, whose solver has a dynamic stepper with a
    step polynomial (``fem.steppers.base.Stepper.step_polynomial``). Arches, adaptive steps, the
    MoL and solvers of another kind (a factory's own) run their companions in full.
    """
    d = scene.discretization
    stepper = getattr(solver, "stepper", None)
    if (
        kind != "fe"
        or scene.support.kind != "cantilever"
        or d.adaptive
        or not scene.physics.inertia
        or not hasattr(stepper, "step_polynomial")
        or not hasattr(solver, "elements")
    ):
        return None
    return LeanCompanions(columns, solver, solvers)


def _scalars(scene: Scene, columns: dict) -> dict:
    """The headline scalars of a companion's time series (what the estimate compares)."""
    if scene.support.kind == "arch":
        return snap_summary(scene, columns)
    out = metrics.onset(columns)
    out["onset"] = metrics.classify_onset(columns)["onset"]
    return out


def _companion_run(
    scene: Scene,
    kind: str,
    what: str,
    solvers: Solvers,
    label: str = "companion",
    lean: LeanCompanions | None = None,
    t_end: float | None = None,
    certifier: OutcomeCertifier | None = None,
) -> CompanionRun:
    """A companion's columns, or why its solver or scene failed.

    (E.g. N / 2 below the MoL's minimum.) An interrupt propagates. ``label``: what its
    progress display calls it; ``t_end``, ``certifier``: as for :func:`solve_columns`.
    """
    progress = run_progress(float(scene.program().duration), solvers.quiet, f"{label} ({what})")
    try:
        if lean is not None:
            return CompanionRun(columns=lean.run(scene, progress))
        return CompanionRun(
            columns=solve_columns(
                scene,
                kind,
                solvers.petsc_options,
                t_end,
                solver_factory=solvers.factory,
                stop=solvers.stop,
                progress=progress,
                certifier=certifier,
            )
        )
    except (SolverError, SceneError) as exc:
        return CompanionRun(error=f"{what}: {exc}")


def companion_step(
    scene: Scene,
    kind: str,
    columns: dict,
    scalars: dict,
    solvers: Solvers | None = None,
    run_solver=None,
    *,
    certifier: OutcomeCertifier | None = None,
    stopped: bool = False,
) -> CompanionReport:
    """The companion runs of a finished run: its error estimate and (arches) outcome check.

    Args:
        scene: the run's scene.
        kind: "fe" or "mol".
        columns: the run's time series.
        scalars: its headline numbers (its summary's keys).
        solvers: how the companions are solved (the run's solver factory, PETSc options and
            stop request).
        run_solver: the run's finished solver: its companions may reuse it
            (:func:`lean_companions`; None: every companion builds its own and runs in full).
        certifier: the run's outcome certificate (``runs.run.certify``): the outcome check's
            companion is certified against its barrier (its mesh is the run's).
        stopped: the run ended at its certificate: the estimate's companions stop there.
    """
    solvers, d = solvers or Solvers(), scene.discretization
    check = scene.support.kind == "arch" and d.outcome_check
    if not (d.error_estimate or check) or columns["t"].size < 2:
        return CompanionReport()
    comps = companions(scene, kind) if d.error_estimate else []
    jobs, i_check = _jobs(scene, kind, comps, check)
    labels = _labels(scene, kind, len(jobs), len(comps), i_check)
    lean = lean_companions(scene, kind, columns, run_solver, solvers) if run_solver else None
    t_end = float(columns["t"][-1]) if stopped else None  # (else: the whole protocol)
    watch = _check_certifier(certifier, jobs, i_check, kind, t_end)
    t0 = time.perf_counter()
    try:
        results = _run_jobs(jobs, i_check, kind, solvers, labels, lean, t_end, watch)
    except KeyboardInterrupt:  # (the run itself is complete and stays so)
        return _interrupted(jobs, i_check, comps, d.error_estimate)
    wall, report = time.perf_counter() - t0, CompanionReport()
    window, checked = None, None
    if i_check is not None:
        checked = (jobs[i_check][0], results[i_check], jobs[i_check][1])
        wells = (certifier.well if certifier else None, watch.well if watch else None)
        window = _outcome(report, scene, columns, checked[1], jobs[i_check][1], wall, wells)
        if watch is not None and report.outcome_check is not None:
            report.outcome_check["outcome_certified"] = watch.summary()
    if d.error_estimate:
        runs = results[len(results) - len(comps) :]
        e = _estimate(
            scene, kind, columns, scalars, comps, runs, window, solvers, labels[-1], checked
        )
        e.wall_time = (e.wall_time or 0.0) + wall
        report.estimate = e
    if checked is not None:  # (a sensitive outcome: finer levels, up to the budget)
        first = Level(checked[2], checked[1], watch.well if watch else None, wall)
        refine(report, scene, kind, first, level_runner(kind, solvers, certifier, _companion_run))
    return report


def _interrupted(jobs, i_check, comps, estimated: bool) -> CompanionReport:
    """The report of companions that a stop request cut short."""
    return CompanionReport(
        outcome_check=(
            {"companion": jobs[i_check][1], "error": "interrupted"} if i_check is not None else None
        ),
        estimate=interrupted(comps) if estimated else None,
    )


def _run_jobs(jobs, i_check, kind, solvers: Solvers, labels, lean, t_end, watch) -> list:
    """Every companion's run; the estimate's stop at ``t_end``, the outcome check's does not."""
    return [
        _companion_run(
            sc,
            kind,
            what,
            solvers,
            labels[i],
            lean,
            None if i == i_check else t_end,
            watch if i == i_check else None,
        )
        for i, (sc, what) in enumerate(jobs)
    ]


def _check_certifier(certifier, jobs, i_check: int | None, kind: str, t_end: float | None):
    """The outcome check companion's certifier: the run's barrier, stopping at its certificate.

    None without an outcome check (``i_check``, the index of its job in ``jobs``, is None).

    Not before the run's own end (``t_end``, when the run stopped at its certificate), so that
    the estimate, which may read the companion, sees it over the whole run.
    """
    if i_check is None or certifier is None or certifier.barrier is None:
        return None
    scene = jobs[i_check][0]
    w = OutcomeCertifier(scene, kind, barrier=certifier.barrier)
    w.stop = bool(scene.discretization.stop_at_certificate)
    if t_end is not None:
        w.not_before = t_end / scene.groups().t_star
    return w


def _jobs(scene: Scene, kind: str, comps: list, check: bool) -> tuple[list, int | None]:
    """([(scene, what)] of the companion runs, the index of the outcome check's or None).

    The outcome check's companion is one level finer in time (``refinement``): an estimate's
    companion where it is one (a finer temporal companion), else a job of its own, first.
    """
    jobs = [(companion_scene(scene, c), c.what) for c in comps]
    if not check:
        return jobs, None
    sets = refinement(scene, kind, 1)
    i_check = next((i for i, c in enumerate(comps) if c.sets == sets), None)
    if i_check is None:
        jobs.insert(0, refined_scene(scene, kind, 1))
        i_check = 0
    return jobs, i_check


def _labels(scene: Scene, kind: str, n_jobs: int, n_comps: int, i_check) -> list[str]:
    """What the progress display calls each companion run (and the decision companion last).

    ``estimate: companion 1/3``, with ``, outcome check`` on the one that is both; a check that
    is no companion of the estimate (the MoL's, or without an estimate) is ``outcome check``.
    """
    extra = n_jobs - n_comps  # (0, or 1: the check inserted first)
    n_est = n_comps + (n_comps > 0 and decision_companion(scene, kind) is not None)
    out = []
    for i in range(n_jobs):
        if i < extra:
            out.append("outcome check")
            continue
        label = f"estimate: companion {i - extra + 1}/{n_est}"
        out.append(label + (", outcome check" if i == i_check else ""))
    out.append(f"estimate: companion {n_est}/{n_est}, to the snap")
    return out


def _outcome(report: CompanionReport, scene, columns, run: CompanionRun, what: str, wall, wells):
    """The outcome check from the refined rerun into ``report``; returns the decision time.

    ``wells``: the certified wells of the run and of the rerun (None: not certified).
    """
    if run.error is not None:
        report.outcome_resolved = False
        report.outcome_check = {"companion": what, "error": run.error, "wall_time": wall}
        return None
    assert run.columns is not None
    res = outcome_resolved(scene, columns, run.columns, wells)
    res["outcome_check"].update(companion=what, wall_time=wall)
    report.outcome_resolved, report.outcome_check = res["outcome_resolved"], res["outcome_check"]
    return res["outcome_check"]["t_decision"]


def _estimate(
    scene,
    kind,
    columns,
    scalars,
    comps: list[Companion],
    runs,
    window,
    solvers: Solvers,
    label,
    checked=None,
) -> Estimate:
    """The estimate from the companions' runs.

    For an adaptive FE arch the decision companion is run here too (``label``: what its
    progress display calls it), unless it is the outcome check's rerun (``checked``: its scene
    and run); the estimate's ``wall_time`` is its wall time.
    """
    for r in runs:
        if r.columns is not None:
            r.scalars = _scalars(scene, r.columns)
    decision = None
    fine = decision_companion(scene, kind) if window is not None else None
    t1 = time.perf_counter()
    if fine is not None and checked is not None and _same(checked[0], scene, fine):
        decision, fine = (fine, checked[1]), None  # (the outcome check's rerun: run once)
        if checked[1].columns is not None:
            checked[1].scalars = _scalars(scene, checked[1].columns)
    if fine is not None:
        try:
            run = _companion_run(companion_scene(scene, fine), kind, fine.what, solvers, label)
            if run.columns is not None:
                run.scalars = _scalars(scene, run.columns)
        except KeyboardInterrupt:
            run = CompanionRun(error=f"{fine.what}: interrupted")
        decision = (fine, run)
    e = estimate(
        scene,
        kind,
        columns,
        scalars,
        comps,
        runs,
        window=window,
        decision=decision,
        finer=finer_in_time(scene, kind),
    )
    e.wall_time = time.perf_counter() - t1 if fine is not None else 0.0
    return e


def _same(companion_scene_: Scene, scene: Scene, comp: Companion) -> bool:
    """Whether a companion's scene is the run's ``scene`` with ``comp``'s overrides."""
    d, c = companion_scene_.discretization, scene.discretization
    return (
        all(getattr(d, k.split(".", 1)[1]) == v for k, v in comp.sets.items())
        and d.elements == c.elements
    )
