"""A sweep: a scene over a grid of overrides (or a bisection at each grid point), resumably.

See ``runs.sweep`` for what it writes and how it runs in parallel.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from postprocess.io import atomic_write_text, write_csv
from runs.errors import SceneError
from runs.run.stop import StopState
from runs.scene.model import Scene
from runs.scene.sections import SOLVER_KINDS
from runs.sweep.critical import OUTCOME_LEVELS, BisectSpec, CriticalResult
from runs.sweep.grid import Axis, check_points, grid_points, parse_bisect, parse_grid
from runs.sweep.local import run_local
from runs.sweep.mpi import mpi_comm, run_mpi
from runs.sweep.plot import plot_sweep
from runs.sweep.points import PointEvaluator, SweepContext, base_scene_data, done, validate_axes
from runs.sweep.tasks import Progress, Task, TaskResult

CSV_METRICS = (
    "C_c",
    "C_c_error",
    "Omega_c",
    "Omega_c_error",
    "t_c",
    "t_c_error",
    "direction",
    "onset",
    "C_c_buckling",
    "Ym_final",
    "snapped",
    "snapped_first_passage",
    "t_snap",
    "t_snap_error",
    "outcome_resolved",
    "max_dYm",
    "accuracy_target",
    "target_met",
    "wall_time",
)
"""sweep.csv's columns after the grid keys: each point's headline numbers with their error
bars (``<key>_error``, empty without an estimate), the estimated max |dYm| its accuracy
target is checked against and whether it is met (``runs.sweep.points.ERROR_BARS``)."""
CSV_TAIL = ("refined", "status", "error", "point")
"""``refined``: the discretization overrides of a bisection's rerun of an unresolved snap
outcome (empty for the scene's own discretization)."""


@dataclass
class SweepResult:
    """What a sweep did (rank 0 of an MPI run; other ranks get ``rows`` empty)."""

    out: Path
    axes: list
    rows: list = field(default_factory=list)  # one dict per point (as in sweep.csv)
    critical: list = field(default_factory=list)  # one dict per bisection (critical.csv)
    total: int = 0  # tasks: grid points (or bisections)
    cached: int = 0  # grid points found stored before starting
    evaluated: int = 0  # runs computed afresh in this call
    failed: int = 0  # tasks that failed
    wall_time: float = 0.0
    workers: int = 1
    mpi_size: int = 1
    figure: dict | None = None  # what sweep.png shows (``runs.sweep.plot``); None: not drawn


def run_sweep(
    scene: str | Path | Scene | dict | None,
    grid: Sequence[str | Axis] = (),
    sets: Sequence[str] = (),
    solver: str | None = None,
    workers: int = 1,
    out: str | Path | None = None,
    bisect: BisectSpec | str | None = None,
    criterion: str = "direction",
    scan: int = 2,
    evaluate=None,
    keep_runs: bool = False,
    retry_failed: bool = False,
    quiet: bool = True,
    mpi: str = "auto",
    mpi_schedule: str = "auto",
    start_method: str | None = None,
    stop: StopState | None = None,
) -> SweepResult:
    """Run (or resume) a sweep; see ``runs.sweep``. Returns counts and the table rows.

    With ``workers > 1`` a script calling this needs an ``if __name__ == "__main__":`` guard
    (workers re-import the main module); ``evaluate`` must be picklable by reference or a
    ``"module:function"`` string. ``stop``: set by the caller's signal handlers (no new point
    starts, then KeyboardInterrupt); cleared when the sweep ends. ``workers`` beyond the cores
    this process may use (:func:`available_cores`) are not started: the sweep uses as many
    as there are cores (``SweepResult.workers``).

    Raises:
        SceneError: before anything runs, if the scene, a ``--set``, a ``--grid`` or the
            ``--bisect`` spec is invalid.
    """
    t0 = time.perf_counter()
    stop = stop if stop is not None else StopState()
    comm = mpi_comm(mpi)
    rank = 0 if comm is None else comm.Get_rank()
    base, name = base_scene_data(scene, sets)
    axes, bisect = _parse(grid, bisect, criterion, scan)
    validate_axes(base, axes, name, bisect)
    kind = solver or base["solver"]["kind"]
    _check_arguments(kind, workers, mpi_schedule, out)
    workers = min(workers, available_cores())
    out = Path(out) if out is not None else Path("results") / f"{name}-sweep"
    _check_out(comm, rank, out)
    ctx = SweepContext(base, name, kind, str(out), evaluate, keep_runs, retry_failed)
    tasks = [Task(i, tuple(p.items()), bisect) for i, p in enumerate(grid_points(axes))]
    cached, todo = _todo(comm, rank, ctx, tasks, bisect)
    run = (quiet, workers, start_method, mpi_schedule, stop)
    new = _execute(comm, rank, ctx, len(tasks), cached, todo, bisect, *run)
    size = 1 if comm is None else comm.Get_size()
    res = SweepResult(out, axes, total=len(tasks), cached=len(cached), mpi_size=size)
    res.workers = workers if comm is None else size
    if rank == 0:
        _tabulate(res, tasks, cached, new, axes, bisect)
    res.wall_time = time.perf_counter() - t0
    if rank == 0:
        write_tables(res, _keys(axes, bisect), bisect, kind, name, sets, grid)
        res.figure = plot_sweep(res, bisect)
    return res


def _parse(grid, bisect, criterion: str, scan: int) -> tuple[list[Axis], BisectSpec | None]:
    """The grid's axes and the bisection, their runs counted before any is made."""
    axes = parse_grid(grid)
    if isinstance(bisect, str):
        bisect = parse_bisect(bisect, criterion, scan)
    if bisect is not None:
        check_points(axes, bisect.scan)
    return axes, bisect


def _execute(comm, rank, ctx, total, cached, todo, bisect, quiet, workers, start, schedule, stop):
    """The new results of ``todo``: here, in local workers or over MPI.

    With a progress bar on rank 0; a stop request ends with the sweep.
    """
    progress = None
    if rank == 0:
        unit = "pt" if bisect is None else "bisection"
        failed = sum(r.failed for r in cached)
        progress = Progress(total, len(cached), quiet, unit=unit, cached_failed=failed)
    try:
        if comm is None:
            return run_local(ctx, todo, workers, progress, start, stop)
        return _run_over_mpi(comm, ctx, todo, progress, schedule, stop)
    finally:
        stop.requested = False  # (a stop request ends with this sweep)
        if progress is not None:
            progress.close()


def _check_arguments(kind: str, workers, mpi_schedule: str, out) -> None:
    if out is not None and not str(out).strip():
        raise SceneError(f"--out {str(out)!r}: an empty path; give the sweep's directory")
    if kind not in SOLVER_KINDS:
        raise SceneError(f"--solver {kind!r}: allowed one of 'mol', 'fe'")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SceneError(f"--workers {workers!r}: must be a positive integer")
    if mpi_schedule not in ("auto", "static", "dynamic"):
        raise SceneError(f"--mpi-schedule {mpi_schedule!r}: allowed auto, static, dynamic")


def _check_out(comm, rank: int, out: Path) -> None:
    """The output directory is writable (rank 0 decides; every rank stops, or none does)."""
    problem = None
    if rank == 0:
        try:
            _check_writable(out)
        except SceneError as exc:
            problem = str(exc)
    if comm is not None:
        problem = comm.bcast(problem, root=0)
    if problem is not None:
        raise SceneError(problem)


def _todo(comm, rank: int, ctx: SweepContext, tasks: list[Task], bisect):
    """(the grid points already stored, the tasks to run).

    Rank 0 decides what is stored and every rank works on the same to-do list (a bisection
    always runs: its runs are reused).
    """
    ev = PointEvaluator(ctx)
    cached: list[TaskResult] = []
    todo = tasks
    if rank == 0 and bisect is None:
        todo = []
        for t in tasks:
            h, _, _ = ev.resolve(dict(t.overrides))
            rec = ev.store.get(h)
            if done(rec, ctx.retry_failed):
                rec = dict(rec, overrides=dict(t.overrides))
                cached.append(TaskResult(t.index, [rec], 0, int(rec["status"] != "ok")))
            else:
                todo.append(t)
    if comm is not None:
        todo_idx = comm.bcast([t.index for t in todo] if rank == 0 else None, root=0)
        todo = [tasks[i] for i in todo_idx]
    return cached, todo


def _run_over_mpi(comm, ctx, todo, progress, mpi_schedule: str, stop):
    rank = comm.Get_rank()
    try:
        return run_mpi(comm, ctx, todo, progress, mpi_schedule, stop)
    except BaseException as exc:
        # one rank cannot go on (interrupt, a bug outside a point's evaluation): the others
        # would wait for it forever, so end the job; stored points stay
        print(
            f"gyrorod sweep: rank {rank}: {type(exc).__name__}: {exc}; aborting the "
            "MPI job (finished points are stored; rerun to resume)",
            file=sys.stderr,
        )
        sys.stderr.flush()
        comm.Abort(130 if isinstance(exc, KeyboardInterrupt) else 1)
        raise


def _keys(axes, bisect) -> list[str]:
    return [a.key for a in axes] + ([bisect.key] if bisect is not None else [])


def _tabulate(res: SweepResult, tasks, cached, new, axes, bisect) -> None:
    """Rank 0: the counts, the rows of sweep.csv and those of critical.csv into ``res``."""
    allres = sorted(cached + list(new), key=lambda r: r.index)
    res.evaluated = sum(r.fresh for r in new)
    res.failed = sum(r.failed for r in allres)
    res.rows = _rows(allres, _keys(axes, bisect), bisect)
    res.critical = [
        dict(dict(tasks[r.index].overrides), **r.critical) for r in allres if r.critical is not None
    ]


SWEEP_FILES = frozenset(
    {"sweep.csv", "critical.csv", "sweep.json", "sweep.png", "sweep.pdf", "points", "runs"}
)
"""What a sweep writes in its directory (``runs/``: the runs kept with keep_runs)."""


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity; the machine's if unknown)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _check_writable(out: Path) -> None:
    """``out`` is missing, empty or an earlier sweep's; ``out/points`` can be made.

    A sweep adds its files to the directory (it does not replace it): a folder of the user's
    files (``--out thesis``, ``--out .``) is refused before anything is written. An earlier
    sweep's directory (it has ``points/``) is taken as it is: its points are reused.
    """
    if os.path.isdir(out):
        earlier = os.path.isdir(out / "points") and not os.path.islink(out / "points")
        odd = sorted(
            n
            for n in os.listdir(out)
            if n not in SWEEP_FILES and not (n.startswith(".") and n.endswith(".tmp"))
        )
        if odd and not earlier:
            raise SceneError(
                f"--out {str(out)!r}: holds files a sweep does not write (e.g. {odd[0]!r}); "
                "give a new or empty directory, or an earlier sweep's"
            )
    elif os.path.lexists(out):
        raise SceneError(f"--out {str(out)!r}: exists and is not a directory")
    try:
        (out / "points").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(
            f"--out {str(out)!r}: output directory is not writable ({exc.strerror})"
        ) from None


def _rows(results: list[TaskResult], keys: list[str], bisect: BisectSpec | None) -> list[dict]:
    rows, seen = [], set()
    for r in results:
        for rec in r.records:
            if rec is None or rec["hash"] in seen:
                continue
            seen.add(rec["hash"])
            ov = rec.get("overrides", {})
            row = {k: ov.get(k) for k in keys}
            res = rec.get("result") or {}
            for m in CSV_METRICS:
                row[m] = rec.get("wall_time") if m == "wall_time" else res.get(m)
            row["refined"] = "; ".join(
                f"{k} = {v}"
                for k, v in ov.items()
                if k.startswith("discretization.") and k not in (*keys, OUTCOME_LEVELS)
            )
            row.update(status=rec.get("status"), error=rec.get("error"), point=rec["hash"])
            row["_order"] = (r.index, ov.get(bisect.key) if bisect is not None else 0)
            rows.append(row)
    rows.sort(key=lambda row: row.pop("_order"))
    return rows


CRITICAL_COLUMNS = tuple(
    f.name
    for f in fields(CriticalResult)
    if f.name not in ("key", "criterion", "tol", "unresolved", "history")
)
"""critical.csv's columns after the grid keys, key, criterion and tol: a bisection's result."""


def write_tables(
    res: SweepResult, keys: list[str], bisect: BisectSpec | None, solver: str, name: str, sets, grid
) -> None:
    """Write sweep.csv, critical.csv (with a bisection) and sweep.json into ``res.out``."""
    write_csv(
        res.out / "sweep.csv",
        keys + list(CSV_METRICS) + list(CSV_TAIL),
        res.rows,
        float_format=".12g",
    )
    if bisect is not None:
        gkeys = [a.key for a in res.axes]
        write_csv(
            res.out / "critical.csv",
            gkeys + ["key", "criterion", "tol"] + list(CRITICAL_COLUMNS),
            res.critical,
            float_format=".12g",
        )
    manifest = {
        "scene": name,
        "solver": solver,
        "sets": list(sets),
        "grid": [a.spec or f"{a.key}={a.values}" for a in res.axes],
        "axes": {a.key: list(a.values) for a in res.axes},
        "bisect": asdict(bisect) if bisect is not None else None,
        "total": res.total,
        "cached": res.cached,
        "evaluated": res.evaluated,
        "failed": res.failed,
        "wall_time": res.wall_time,
        "workers": res.workers,
        "mpi_size": res.mpi_size,
    }
    atomic_write_text(res.out / "sweep.json", json.dumps(manifest, indent=2, default=str) + "\n")
