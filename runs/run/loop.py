"""One run of a scene: solve, write each output as it comes, record how the run ended.

The solver yields ``(k, T, RodState)`` at the output times; each state becomes an SI row and,
at frame times, a frame (``runs.run.outputs``), and the solver's state is checkpointed at a
frame every ``output.checkpoint_interval`` s of wall and at a stop request
(``runs.run.checkpoint``). The summary is first written as unfinished; when the solve
ends, for whatever reason, the run records its end: its headline numbers, then (if it
completed) its companion runs, then plots, the complete summary and, last, the checkpoint's
removal. A kill at any moment therefore leaves a run that is either resumable (checkpoint,
summary incomplete) or complete.
"""

from __future__ import annotations

import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from fem.problem import RodState, SolverError
from postprocess.background import Cadence
from postprocess.io import atomic_write_text, write_summary
from postprocess.safe_io import DamagedFileError, UnsafePathError
from runs.errors import SceneError
from runs.run.accuracy import AccuracyTarget, accuracy_summary, pending_summary
from runs.run.certify import OutcomeCertifier, certifiable
from runs.run.checkpoint import (
    CHECKPOINT,
    RunCheckpoint,
    checkpoint_bound,
    scene_digest,
    write_checkpoint,
)
from runs.run.companion_runs import Solvers, companion_step
from runs.run.outcome_levels import finest_outcome
from runs.run.outputs import (
    LoadingRows,
    RunFiles,
    check_kept,
    output_row,
    output_schedule,
    timeseries_columns,
)
from runs.run.progress import run_progress
from runs.run.resume import resume_state, resumed_columns
from runs.run.sanity import check_finite
from runs.run.stop import StopState
from runs.run.strain import StrainGauge
from runs.run.summary import RunSummary, groups_summary, headline, stats_after
from runs.scene.model import Scene


@dataclass
class RunResult:
    """What a run computed: the time-series columns, frames and the summary (summary.json)."""

    columns: dict[str, np.ndarray]
    frames: list[RodState]
    summary: dict
    out_dir: Path | None = None
    error: Exception | None = field(default=None, repr=False)
    record: RunSummary | None = field(default=None, repr=False)


@dataclass(frozen=True)
class RunPlan:
    """What one run is: its scene and solver, where it writes, when it outputs.

    Attributes:
        scene, kind: the resolved scene, "fe" or "mol".
        out: the locked staging directory written into, or None (nothing is written).
        fields: the outputs written (empty without ``out``).
        t_out, is_frame: output times [s] and which of them are frames.
        scene_text: the resolved scene.toml; resumed: the checkpoint continued from.
        solver_state: the solver's own checkpoint (None: a fresh start).
    """

    scene: Scene
    kind: str
    out: Path | None
    fields: frozenset
    t_out: np.ndarray
    is_frame: np.ndarray
    scene_text: str
    resumed: RunCheckpoint | None = None
    solver_state: dict | None = None

    @property
    def k_done(self) -> int:
        """The last output already on disk (-1 for a fresh run)."""
        return self.resumed.k if self.resumed is not None else -1

    @property
    def t_done(self) -> float | None:
        """Its time [s] (None for a fresh run)."""
        return float(self.t_out[self.k_done]) if self.resumed is not None else None


@dataclass
class LoopState:
    """The run's progress while it solves.

    Attributes:
        k: the last output written.
        rows: the time-series columns so far (float64 arrays: 8 bytes a value).
        frames: the frames kept in memory (only when nothing is written).
        solver: the solver object (None until built).
        certifier: an arch's outcome certificate (``runs.run.certify``; None: no hold).
        certified_stop: the run ended at its certificate (``stop_at_certificate``).
        error: what ended the run early (None: it completed).
        wall0: ``time.perf_counter()`` when the solve started.
    """

    k: int
    rows: dict[str, array]
    frames: list = field(default_factory=list)
    solver: Any = None
    certifier: OutcomeCertifier | None = None
    certified_stop: bool = False
    error: BaseException | None = None
    wall0: float = field(default_factory=time.perf_counter)

    def columns(self) -> dict[str, np.ndarray]:
        """The rows so far as arrays (views of the rows: no more rows may be added)."""
        return {c: np.asarray(v, float) for c, v in self.rows.items()}

    def copies(self) -> dict[str, np.ndarray]:
        """The rows so far as arrays of their own (the run goes on adding rows)."""
        return {c: np.array(v, float) for c, v in self.rows.items()}


def run_once(
    scene: Scene,
    kind: str,
    out: Path | None,
    quiet: bool,
    solvers: Solvers,
    resume: bool,
    acc: AccuracyTarget | None = None,
) -> RunResult:
    """The run itself, writing into ``out`` (the locked staging directory) or nowhere.

    Then its companion runs (``runs.run.companion_runs.companion_step``) and, with ``acc``
    (the accuracy target, the keys chosen for it, the attempts so far), the summary's
    ``accuracy`` and ``discretization``.

    Raises:
        The error that ended the run (after its files and summary say so).
    """
    plan = _plan(scene, kind, out, resume, acc)
    record = _start_summary(plan, acc)
    try:
        files = RunFiles(scene, out, set(plan.fields), plan.k_done, plan.t_done)
        if plan.resumed is not None:
            files.expect = {
                "csv_sha256": plan.resumed.csv_sha256,
                "centreline_sha256": plan.resumed.centreline_sha256,
            }
            check_kept(files.ts, files.expect["csv_sha256"])
    except (UnsafePathError, DamagedFileError) as exc:
        raise classify_error(exc, resume, out) from None
    loop = LoopState(plan.k_done, _rows_so_far(plan, files.columns))
    _solve(plan, files, loop, record, solvers, quiet)
    try:
        files.close()
    except OSError as exc:
        loop.error = loop.error or exc
    columns = loop.columns()
    _record_end(plan, record, loop, columns, solvers, acc)
    if out is not None:
        _write_end(plan, record, loop, columns)
    error = loop.error
    result = RunResult(
        columns,
        loop.frames,
        record.to_dict(),
        out,
        error if isinstance(error, Exception) else None,
        record,
    )
    if error is not None:
        raise error
    return result


def _plan(scene: Scene, kind: str, out: Path | None, resume: bool, acc) -> RunPlan:
    """The run's plan; a fresh run writes its resolved scene.toml, a resumed one is checked."""
    fields_ = frozenset(scene.output.fields) if out is not None else frozenset()
    scene_text = tomli_w.dumps(scene.to_dict())
    t_out, is_frame = output_schedule(scene)
    solver_ck, ck = None, None
    if resume:
        assert out is not None, "a resumed run has its directory"
        columns = timeseries_columns(scene)
        bound = checkpoint_bound(scene.discretization.elements or 0, t_out.size, len(columns))
        t_star = scene.groups().t_star
        solver_ck, ck = resume_state(out, scene_text, kind, t_out, columns, bound, t_star)
    elif out is not None:
        note = ""
        if acc and acc.chosen:
            note = (
                f"; {', '.join(acc.chosen)} chosen for discretization.accuracy = "
                f"{acc.target:g} (run {len(acc.attempts) + 1})"
            )
        atomic_write_text(
            out / "scene.toml",
            f"# resolved scene {scene.name!r}, solver {kind}{note}\n" + scene_text,
        )
    return RunPlan(scene, kind, out, fields_, t_out, is_frame, scene_text, ck, solver_ck)


def _start_summary(plan: RunPlan, acc: AccuracyTarget | None = None) -> RunSummary:
    """The run's summary, written as unfinished until the run records its end.

    That is all a SIGKILL leaves ("error": null would read as "no error"); with the accuracy
    target (``acc``), so that a resumed run keeps it.
    """
    record = RunSummary(
        scene=plan.scene.name,
        solver=plan.kind,
        groups=groups_summary(plan.scene),
        outputs=sorted(plan.fields | {"summary"}),
    )
    if plan.resumed is not None:
        record.resumed_from = [*plan.resumed.resumed_from, plan.t_done]
    if acc is not None:
        record.accuracy = pending_summary(acc)
    if plan.out is not None:
        write_summary(plan.out / "summary.json", record.to_dict())
    record.error = None
    return record


def _rows_so_far(plan: RunPlan, columns: tuple[str, ...]) -> dict[str, array]:
    """Empty columns, or on resume the rows up to the checkpoint (for the summary)."""
    rows: dict[str, array] = {c: array("d") for c in columns}
    if plan.resumed is None:
        return rows
    assert plan.out is not None
    before = (
        resumed_columns(plan.out, plan.k_done, plan.t_out)
        if "timeseries" in plan.fields
        else {c: plan.resumed.columns[c] for c in columns}
    )
    for c in columns:
        rows[c] = array("d", np.atleast_1d(before[c])[: plan.k_done + 1])
    return rows


def _solve(plan, files: RunFiles, loop: LoopState, record, solvers: Solvers, quiet: bool):
    """Solve and write every output; whatever ends the solve early goes to ``loop.error``."""
    scene, stop = plan.scene, solvers.stop
    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    gauge = StrainGauge.of(scene)
    loading = LoadingRows.of(g, prog, plan.t_out)
    bar = run_progress(float(plan.t_out[-1]), quiet, initial=plan.t_done)
    stop.reset()
    loop.wall0 = time.perf_counter()
    due = Cadence(scene.output.checkpoint_interval)
    checkpoints = "checkpoint" in plan.fields
    last = plan.t_out.size - 1
    cert = loop.certifier = (
        OutcomeCertifier(scene, plan.kind) if certifiable(scene, plan.kind) else None
    )
    try:
        built = cert.solver_scene() if cert is not None else scene
        loop.solver = solvers.factory(built, plan.kind, solvers.petsc_options)
        for k, T, state in loop.solver.solve(plan.t_out / g.t_star, resume=plan.solver_state):
            loop.k = k
            t = float(plan.t_out[k])
            check_finite(state, k, float(T), loading.force_bound[k])
            row = output_row(g, prog, L, R, t, T, state, gauge, loading.at(k))
            row = {c: v for c, v in row.items() if c in loop.rows}  # (energy: if written)
            for c, v in row.items():
                loop.rows[c].append(v)
            loop.certified_stop = cert is not None and cert.observe(float(T), state)
            # (the run's last output is a frame: the final shape)
            frame = bool(plan.is_frame[k]) or loop.certified_stop
            files.write(row, state, frame, loop.frames)
            if loop.certified_stop:
                break
            if checkpoints and k < last and (stop.requested or (plan.is_frame[k] and due.due())):
                with stop.deferred():  # (a second signal: right after the checkpoint)
                    files.flush()  # (what the checkpoint says is on disk is, and is listed)
                    _checkpoint(plan, files, loop, record, t)
                due.done()
            if bar is not None:
                bar.update(t)
            if stop.requested:
                raise KeyboardInterrupt
    except BaseException as exc:  # noqa: B036 - recorded in the summary, raised again below
        loop.error = _stopped_error(plan, loop, exc, stop)
    finally:
        # from here a second Ctrl-C / SIGTERM no longer cuts the run short: the summary must
        # be written to say how it ended (the CLI's handler reads this flag)
        stop.finishing = True
        if bar is not None:
            bar.close()


def _stopped_error(plan: RunPlan, loop: LoopState, exc: BaseException, stop: StopState):
    """The error the run ends with (:func:`classify_error`).

    After a stop request, an error that a library made of a second signal's KeyboardInterrupt
    is the interruption.
    """
    # (on resume the centreline file is first read at the first frame after the cut)
    error = classify_error(
        exc,
        plan.resumed is not None
        and (loop.k == plan.k_done or isinstance(exc, (UnsafePathError, DamagedFileError))),
        plan.out,
    )
    if stop.requested and not isinstance(
        error, (KeyboardInterrupt, SolverError, SceneError, OSError)
    ):
        # (VTK's lazy importer, for one, turns it into an ImportError)
        error = KeyboardInterrupt(f"stopped by a second signal ({type(exc).__name__}: {exc})")
    return error


def _checkpoint(plan: RunPlan, files: RunFiles, loop: LoopState, record, t: float) -> None:
    """checkpoint.npz at output ``loop.k``: the solver's state and the run's bookkeeping."""
    assert plan.out is not None
    before = plan.resumed or RunCheckpoint(0, 0.0, "", "")
    write_checkpoint(
        plan.out / CHECKPOINT,
        loop.solver.checkpoint(),
        RunCheckpoint(
            k=loop.k,
            t=t,
            scene_sha256=scene_digest(plan.scene_text),
            solver=plan.kind,
            wall_time=float(before.wall_time) + time.perf_counter() - loop.wall0,
            stats=stats_after(before.stats, dict(loop.solver.stats), True),
            resumed_from=record.resumed_from or [],
            csv_sha256=files.ts.digest() if files.ts is not None else "",
            centreline_sha256=files.cl.digest() if files.cl is not None else "",
            # copies: a view would hold the rows' buffers, which the next output appends to
            columns={} if "timeseries" in plan.fields else loop.copies(),
        ),
    )


def _record_end(plan, record: RunSummary, loop: LoopState, columns, solvers: Solvers, acc):
    """Record the run's end in its summary.

    Wall time, statistics, headline numbers and error; then, if the run completed, its
    companions; and the accuracy target's section.
    """
    before = plan.resumed or RunCheckpoint(0, 0.0, "", "")
    stats = dict(getattr(loop.solver, "stats", {}) or {})
    record.finish(
        columns,
        stats_after(before.stats, stats, plan.resumed is not None),
        float(before.wall_time) + (time.perf_counter() - loop.wall0),
        loop.error,
        headline(
            plan.scene,
            columns,
            solvers.factory,
            loop.certifier,
            loop.certified_stop,
            solvers.stop,
        ),
    )
    if loop.error is None:  # (the summary on disk says "unfinished" until they are done too)
        record.companions = companion_step(
            plan.scene,
            plan.kind,
            columns,
            record.metrics,
            solvers,
            loop.solver,
            certifier=loop.certifier,
            stopped=loop.certified_stop,
        )
        record.metrics.update(finest_outcome(record.metrics, record.companions.outcome_check))
    if acc is not None:
        est = record.companions.estimate if record.companions is not None else None
        record.accuracy = accuracy_summary(est, record.wall_time, plan.scene, plan.kind, acc)


def _write_end(plan: RunPlan, record: RunSummary, loop: LoopState, columns) -> None:
    """Plots, the summary (complete), then the checkpoint goes.

    In this order, so that a kill at any moment leaves a run that is resumable or complete.
    """
    out = plan.out
    assert out is not None
    try:
        if "plots" in plan.fields and columns["t"].size > 1:
            from postprocess.plots import plot_midpoint_deflection

            title = f"{plan.scene.name} ({plan.kind})"
            plot_midpoint_deflection(columns, out / "Ym.png", title, record.to_dict())
        write_summary(out / "summary.json", record.to_dict())
        if loop.error is None:
            (out / CHECKPOINT).unlink(missing_ok=True)
    except OSError as exc:
        if loop.error is None:
            loop.error = exc
            before = plan.resumed or RunCheckpoint(0, 0.0, "", "")
            record.finish(
                columns,
                stats_after(before.stats, {}, plan.resumed is not None),
                float(before.wall_time) + 0.0,
                exc,
                record.metrics,
            )
            try:
                write_summary(out / "summary.json", record.to_dict())
            except OSError:
                pass  # the summary on disk still says the run is unfinished


def classify_error(exc: BaseException, before_first_output: bool, out) -> BaseException:
    """The error a run ends with, as the CLI reports it.

    PETSc's own errors become a SolverError; on resume, a checkpoint the solver cannot take
    (before its first output) or a damaged result file becomes a SceneError.
    """
    if type(exc).__module__.startswith("petsc4py"):
        code = exc.args[0] if exc.args else "?"
        return SolverError("PETSc error", reason=f"PETSC_ERROR_{code}")
    if isinstance(exc, (UnsafePathError, DamagedFileError)) and before_first_output:
        return SceneError(
            f"--resume {str(out)!r}: its files cannot be continued ({exc}); run it again"
        )
    if before_first_output and isinstance(exc, (ValueError, KeyError, IndexError, TypeError)):
        return SceneError(
            f"--resume {str(out)!r}: its checkpoint.npz does not fit this scene "
            f"and solver ({type(exc).__name__}: {exc}); run it again"
        )
    return exc
