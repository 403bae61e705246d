"""Parameter sweeps: ``gyrorod sweep`` runs a scene over a grid of overrides, resumably.

    gyrorod sweep SCENE --grid KEY=START:STOP:NUM [--grid KEY=V1,V2,...] [--set KEY=VALUE ...]
                  [--solver mol|fe] [--workers K] [--out DIR] [--keep-runs] [--retry-failed]
                  [--bisect KEY=LO:HI:TOL --criterion direction|snapped|onset [--scan N]]
    mpiexec -n K gyrorod sweep SCENE ...        # the same, one simulation per MPI rank

The grid is the Cartesian product of the ``--grid`` axes (first axis slowest). ``START:STOP:NUM``
is ``numpy.linspace`` (integers if START and STOP are integers and every value is integral);
``V1,V2,...`` is a list of TOML values. Every axis value is checked against the scene up front, so
an unknown key or an out-of-range value stops the sweep before anything runs, with the scene's
:class:`~runs.scene.SceneError` (a combination of values that is only invalid together is recorded
as a failed point instead).

Where results go (``--out DIR``, default ``results/<scene>-sweep``)::

    DIR/points/<hash>.json   one record per finished point, written atomically as it completes
    DIR/runs/<hash>/         its run directory (only with --keep-runs; output.fields decide files)
    DIR/sweep.csv            one row per point of this sweep (written at the end)
    DIR/critical.csv         with --bisect: one row per point of the remaining grid
    DIR/sweep.json           what was asked and the counts (total, cached, evaluated, failed)

``<hash>`` is a stable hash of the fully resolved scene of the point (base scene + ``--set`` +
the point's overrides, defaults filled in), the solver and the evaluator, so rerunning the same
command skips every stored point: an interrupted sweep resumes, and a bisection (``runs.critical``)
and a grid over the same scene share runs. A point whose evaluation raised (``SolverError``,
``SceneError``, anything) is stored as ``status = "failed"`` with the error text; the sweep goes
on, and a rerun does not retry it unless ``--retry-failed``.

Parallelism. Locally, points run in ``--workers`` processes started with the "forkserver" (or
"spawn") method, never "fork": forking a process that has imported PETSc/dolfinx is unsafe. Under
``mpiexec -n K`` (detected from the launcher's environment and ``mpi4py``), every rank evaluates
points on its own (MoL uses no MPI; the FE solver builds its mesh on ``COMM_SELF``); with K = 2
the pending points are dealt round-robin ("static"), with K >= 3 rank 0 only coordinates and hands
out one point at a time to the K - 1 others ("dynamic", load-balanced); ``--mpi-schedule``
chooses. Apart from two broadcasts at the start (whether the output directory is usable, and
rank 0's list of points not yet stored) only plain point-to-point messages are used (results go
to rank 0, which writes the tables); every rank writes its own point files into the shared
output directory, and nothing else is shared. Waiting ranks poll with short sleeps instead of
spinning in MPI. With ``--bisect`` the unit of work is one bisection (its runs are sequential),
so the bisections at different grid points run in parallel.

A custom evaluation (tests, other metrics) is any picklable ``f(scene, solver, run_dir) -> dict``
passed as ``evaluate=`` (or ``--evaluator module:function``); the default runs
:func:`runs.runner.run_scene` and returns the summary's metrics (:data:`METRICS`).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from postprocess.io import atomic_write_text, write_csv
from runs import executors
from runs.critical import BisectSpec
from runs.executors import Progress, Task, TaskResult, _run_local, _run_mpi, mpi_comm
from runs.grid import Axis, grid_points, parse_bisect, parse_grid
from runs.points import (
    PointEvaluator,
    Scene,
    SweepContext,
    base_scene_data,
    done,
    validate_axes,
)
from runs.scene import SceneError

CSV_METRICS = (
    "C_c",
    "Omega_c",
    "direction",
    "onset",
    "C_c_buckling",
    "Ym_final",
    "snapped",
    "snapped_first_passage",
    "outcome_resolved",
    "wall_time",
)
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
) -> SweepResult:
    """Run (or resume) a sweep; see the module docstring. Returns counts and the table rows.

    With ``workers > 1`` a script calling this needs the usual ``if __name__ == "__main__":``
    guard (worker processes re-import the main module). ``evaluate`` must be picklable by
    reference (a module-level function) or a ``"module:function"`` string.

    Raises:
        SceneError: before anything runs, if the scene, a ``--set``, a ``--grid`` or the
            ``--bisect`` spec is invalid.
    """
    t0 = time.perf_counter()
    comm = mpi_comm(mpi)
    rank = 0 if comm is None else comm.Get_rank()
    base, name = base_scene_data(scene, sets)
    axes = parse_grid(grid)
    if isinstance(bisect, str):
        bisect = parse_bisect(bisect, criterion, scan)
    validate_axes(base, axes, name, bisect)
    kind = solver or base["solver"]["kind"]
    if kind not in ("mol", "fe"):
        raise SceneError(f"--solver {kind!r}: allowed one of 'mol', 'fe'")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SceneError(f"--workers {workers!r}: must be a positive integer")
    if mpi_schedule not in ("auto", "static", "dynamic"):
        raise SceneError(f"--mpi-schedule {mpi_schedule!r}: allowed auto, static, dynamic")
    out = Path(out) if out is not None else Path("results") / f"{name}-sweep"
    problem = None
    if rank == 0:
        try:
            _check_writable(out)
        except SceneError as exc:
            problem = str(exc)
    if comm is not None:
        problem = comm.bcast(problem, root=0)  # every rank stops, or none does
    if problem is not None:
        raise SceneError(problem)
    ctx = SweepContext(
        base=base,
        name=name,
        solver=kind,
        out=str(out),
        evaluate=evaluate,
        keep_runs=keep_runs,
        retry_failed=retry_failed,
    )
    points = grid_points(axes)
    tasks = [Task(i, tuple(p.items()), bisect) for i, p in enumerate(points)]

    # rank 0 decides what is already stored and everyone works on the same to-do list
    ev = PointEvaluator(ctx)
    cached_results: list[TaskResult] = []
    todo = tasks
    if rank == 0 and bisect is None:
        todo = []
        for t in tasks:
            h, _, _ = ev.resolve(dict(t.overrides))
            rec = ev.store.get(h)
            if done(rec, retry_failed):
                rec = dict(rec, overrides=dict(t.overrides))
                cached_results.append(TaskResult(t.index, [rec], 0, int(rec["status"] != "ok")))
            else:
                todo.append(t)
    if comm is not None:
        todo_idx = comm.bcast([t.index for t in todo] if rank == 0 else None, root=0)
        todo = [tasks[i] for i in todo_idx]

    progress = None
    if rank == 0:
        progress = Progress(
            len(tasks),
            len(cached_results),
            quiet,
            unit="pt" if bisect is None else "bisection",
            cached_failed=sum(r.failed for r in cached_results),
        )
    try:
        if comm is None:
            new = _run_local(ctx, todo, workers, progress, start_method)
        else:
            try:
                new = _run_mpi(comm, ctx, todo, progress, mpi_schedule)
            except BaseException as exc:
                # one rank cannot go on (interrupt, a bug outside a point's evaluation): the
                # others would wait for it forever, so end the job; stored points stay
                print(
                    f"gyrorod sweep: rank {rank}: {type(exc).__name__}: {exc}; aborting the "
                    "MPI job (finished points are stored; rerun to resume)",
                    file=sys.stderr,
                )
                sys.stderr.flush()
                comm.Abort(130 if isinstance(exc, KeyboardInterrupt) else 1)
                raise
    finally:
        executors._STOP["requested"] = False  # (a stop request ends with this sweep)
        if progress is not None:
            progress.close()
    res = SweepResult(
        out=out,
        axes=axes,
        total=len(tasks),
        cached=len(cached_results),
        workers=workers if comm is None else comm.Get_size(),
        mpi_size=1 if comm is None else comm.Get_size(),
    )
    if rank != 0:
        res.wall_time = time.perf_counter() - t0
        return res
    allres = sorted(cached_results + list(new), key=lambda r: r.index)
    res.evaluated = sum(r.fresh for r in new)
    res.failed = sum(r.failed for r in allres)
    keys = [a.key for a in axes] + ([bisect.key] if bisect is not None else [])
    res.rows = _rows(allres, keys, bisect)
    res.critical = [
        dict(dict(tasks[r.index].overrides), **r.critical) for r in allres if r.critical is not None
    ]
    res.wall_time = time.perf_counter() - t0
    write_tables(res, keys, bisect, kind, name, sets, grid)
    return res


def _check_writable(out: Path) -> None:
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
                if k.startswith("discretization.") and k not in keys
            )
            row.update(status=rec.get("status"), error=rec.get("error"), point=rec["hash"])
            row["_order"] = (r.index, ov.get(bisect.key) if bisect is not None else 0)
            rows.append(row)
    rows.sort(key=lambda row: row.pop("_order"))
    return rows


CRITICAL_COLUMNS = (
    "lo",
    "hi",
    "estimate",
    "label_lo",
    "label_hi",
    "n_runs",
    "n_new",
    "changes",
    "transients",
    "status",
    "error",
)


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
