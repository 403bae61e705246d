"""Run a scene with one solver and write the common result files: ``run_scene``, ``resume_run``.

The files go into ``DIR.partial`` under the lock ``DIR.lock`` and become ``DIR`` when the run is
complete (``runs.run.rundir``), so a failure never touches the previous result in ``DIR``; an
interrupted run leaves valid files up to its last good step there, and ``gyrorod run --resume
DIR`` continues it from its checkpoint (written every ``output.checkpoint_interval`` while
``checkpoint`` is among ``output.fields``), appending to its files. Keys of
``[discretization]`` left auto (and an "auto" integrator) are first chosen for
``discretization.accuracy`` (``runs.scene.choice.initial_choice``); after the run its companion
runs give the error estimate and, if it misses the target, the run is repeated with a finer
choice (``runs.run.accuracy.refine_choice``, at most ``MAX_ATTEMPTS`` runs). scene.toml holds
the discretization actually used, so a rerun of it repeats the last run. A run that writes
streams its frames to centreline.npz and the VTU frames, so its memory does not grow with its
length.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from runs.errors import SceneError
from runs.run.accuracy import MAX_ATTEMPTS, AccuracyTarget, refine_choice, resumed_target
from runs.run.companion_runs import Solvers
from runs.run.loop import RunResult, run_once
from runs.run.rundir import RunDirectory, read_state
from runs.run.solver import SolverFactory, make_solver
from runs.run.stop import StopState
from runs.scene.choice import auto_keys, initial_choice
from runs.scene.files import load_scene
from runs.scene.limits import check_dense_preconditioner, check_disk
from runs.scene.model import Scene
from runs.scene.petsc_command_line import check_command_line_options
from runs.scene.sections import SOLVER_KINDS
from runs.scene.validate import check_scene, check_solver_limits


def partial_dir(out_dir: str | Path) -> Path:
    """Where a run into ``out_dir`` writes as it goes and leaves its files if it fails.

    That is ``out_dir`` + ``.partial`` (see ``runs.run.rundir``); also where an interrupted run
    waits for ``--resume``.
    """
    return RunDirectory(out_dir, flag="--resume").partial  # (DIR.partial itself: the same)


def run_scene(
    scene: Scene,
    solver: str | None = None,
    out_dir: str | Path | None = None,
    quiet: bool = False,
    petsc_options: dict | None = None,
    resume: bool = False,
    overwrite: bool = False,
    wait: bool = False,
    *,
    solver_factory: SolverFactory = make_solver,
    stop: StopState | None = None,
) -> RunResult:
    """Run ``scene`` and write its outputs to ``out_dir`` (nothing is written if None).

    Keys left auto are chosen for ``discretization.accuracy`` and the run is repeated finer
    while its estimate misses the target (the last run's files stay; the summary's
    ``accuracy`` says what was chosen). Frames are kept in memory (``RunResult.frames``) only
    when nothing is written. The files go into ``out_dir.partial`` under the lock
    ``out_dir.lock`` and replace ``out_dir`` when the run completes (``runs.run.rundir``).

    Args:
        scene: the scene (SI units).
        solver: "fe" or "mol" (default the scene's ``[solver] kind``).
        out_dir: the run directory, or None to write nothing.
        quiet: no progress display (``runs.run.progress``: the run's and its companions').
        petsc_options: FE options (without the ``rod_`` prefix) over the scene's.
        resume: continue the interrupted run of ``out_dir``.
        overwrite: replace whatever ``out_dir`` holds, and discard an interrupted run in
            ``out_dir.partial`` (without it, both are refused with a SceneError).
        wait: wait for another process writing ``out_dir`` instead of refusing.
        solver_factory: ``factory(scene, kind, petsc_options)`` builds the run's solvers, its
            companions' and its onset's (default ``runs.run.solver.make_solver``).
        stop: set by the caller's signal handlers: the run stops after the output being
            computed (None: only an exception stops it).

    Returns:
        The time-series columns (SI), the frames (only without ``out_dir``) and the summary.

    Raises:
        SceneError: before anything is written (a scene beyond the solver's limits, bad PETSc
            options, a busy or foreign ``out_dir``; on resume, a damaged run directory).
        SolverError: after writing everything up to the last good step into
            ``out_dir.partial`` (the summary marked incomplete, naming the error); OSError
            (e.g. a full disk) and KeyboardInterrupt (a stop request) the same way.
    """
    scene = check_scene(scene)  # (a scene edited in Python is checked like a scene file)
    kind = solver or scene.solver.kind
    stop = stop if stop is not None else StopState()
    solvers = Solvers(solver_factory, petsc_options, stop, quiet)
    auto = () if resume else auto_keys(scene, kind)
    first = scene if resume else initial_choice(scene, kind)  # (also an "auto" integrator)
    # before anything is written: the solver's limits and the run's size, the options
    _check_before_writing(first, kind, petsc_options, out_dir is not None)
    acc = AccuracyTarget(scene.discretization.accuracy, tuple(auto))
    if out_dir is None:
        if resume:
            raise SceneError("resume: needs the output directory of the interrupted run")
        return _attempts(first, kind, None, quiet, solvers, False, acc)
    return _in_directory(out_dir, first, kind, quiet, solvers, resume, overwrite, wait, acc)


def _check_before_writing(scene: Scene, kind: str, petsc_options, writes: bool = True) -> None:
    """The solver's limits and the run's size, the command line's PETSc options (SceneError)."""
    check_solver_limits(scene, kind, writes=writes)
    check_command_line_options(petsc_options, kind, scene.solver.petsc)
    check_dense_preconditioner(scene, kind, petsc_options or {}, "-rod_pc_type")


def _in_directory(out_dir, scene, kind, quiet, solvers, resume, overwrite, wait, acc):
    """The run's attempts in the locked staging directory of ``out_dir``, then promoted."""
    flag = "--resume" if resume else "--out"
    stop = solvers.stop
    with RunDirectory(out_dir, wait=wait, should_stop=lambda: stop.requested, flag=flag) as rd:
        if not resume:
            check_disk(scene, kind, rd.target.parent)
        work = rd.resume() if resume else rd.fresh(overwrite)
        res = _attempts(
            scene, kind, work, quiet, solvers, resume, acc, fresh=lambda: rd.fresh(True)
        )
        rd.promote()
    res.out_dir = rd.target
    return res


def _attempts(
    scene: Scene,
    kind: str,
    out: Path | None,
    quiet: bool,
    solvers: Solvers,
    resume: bool,
    acc: AccuracyTarget,
    fresh=None,
) -> RunResult:
    """The run, repeated finer (into an emptied ``out``, ``fresh()``) while it misses its target.

    Only keys left auto are refined (``acc.chosen``); without any, one run.
    """
    auto = acc.chosen
    current = scene
    for attempt in range(MAX_ATTEMPTS if auto else 1):
        if attempt and out is not None:
            out = fresh()
        res = run_once(current, kind, out, quiet, solvers, resume, acc)
        s = res.summary
        if not (
            auto
            and s["accuracy"]["met"] is False
            and attempt + 1 < MAX_ATTEMPTS
            and not solvers.stop.requested
        ):
            break
        companions = res.record.companions if res.record is not None else None
        nxt = refine_choice(current, kind, companions.estimate if companions else None, auto)
        if nxt is None:
            break
        _check_before_writing(nxt, kind, solvers.petsc_options, out is not None)
        current = nxt
    return res


def resume_run(
    out_dir: str | Path,
    quiet: bool = False,
    petsc_options: dict | None = None,
    wait: bool = False,
    *,
    solver_factory: SolverFactory = make_solver,
    stop: StopState | None = None,
) -> RunResult:
    """Continue the interrupted run of ``out_dir`` (in ``out_dir.partial``) from its checkpoint.

    The scene and the solver are the ones in its scene.toml and summary.json, and so is the
    accuracy target (the summary's ``accuracy``: the resumed run's estimate decides whether it
    is met; a run that misses it is not refined on resume); on completion
    the run moves to ``out_dir`` (``out_dir`` itself may also name the ``.partial``
    directory, or an interrupted run written before the staging layout). ``solver_factory``
    and ``stop``: as for :func:`run_scene`.
    """
    stop = stop if stop is not None else StopState()
    with RunDirectory(
        out_dir, wait=wait, should_stop=lambda: stop.requested, flag="--resume"
    ) as rd:
        work = rd.resume()
        where = f"--resume {str(out_dir)!r}"
        toml = work / "scene.toml"
        if not os.path.lexists(toml):
            raise SceneError(f"{where}: no scene.toml there (not a gyrorod run)")
        if os.path.islink(toml):
            raise SceneError(f"{where}: its scene.toml is a symbolic link; refused")
        scene = load_scene(toml)
        summ = read_state(work)
        scene = dataclasses.replace(scene, name=str(summ.get("scene", scene.name)))
        kind = summ.get("solver") or scene.solver.kind
        if kind not in SOLVER_KINDS:
            raise SceneError(
                f"{where}: its summary.json names solver {kind!r}, not 'fe' or 'mol'; run it again"
            )
        _check_before_writing(scene, kind, petsc_options)
        solvers = Solvers(solver_factory, petsc_options, stop, quiet)
        acc = resumed_target(summ, scene)
        res = run_once(scene, kind, work, quiet, solvers, resume=True, acc=acc)
        rd.promote()
    res.out_dir = rd.target
    return res
