"""``gyrorod sweep``: the command line of ``runs.sweep.run_sweep`` (see that package).

Ctrl-C or SIGTERM stop the sweep after the points being computed (they are stored, exit 130);
a second signal stops it at once.
"""

from __future__ import annotations

import argparse
import sys

from runs.cli.common import SOLVER_CHOICES
from runs.errors import SceneError, one_line
from runs.run.stop import StopState

DESCRIPTION = """\
Run a scene over a grid of overrides (the Cartesian product of the --grid axes), point by
point into a store, so that an interrupted or repeated sweep resumes where it stopped; with
--bisect, find a critical value at each grid point instead. In parallel with --workers, or
under mpiexec / srun. Writes sweep.csv (one row per point, with its error bars), sweep.png /
sweep.pdf (the result drawn), critical.csv (with --bisect) and sweep.json into --out."""
"""The subcommand's description (``gyrorod sweep --help``), plain text."""


def add_parser(sub) -> None:
    """Add ``sweep`` to ``gyrorod``'s subparsers."""
    p = sub.add_parser(
        "sweep",
        help="run a scene over a grid of values (resumable, "
        "parallel, MPI), optionally bisecting a critical value",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_grid_arguments(p)
    _add_bisect_and_parallel_arguments(p)


def _add_grid_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="scene TOML file or shipped scene name")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=START:STOP:NUM|V1,V2,..",
        help="a grid axis (repeatable; the grid is their Cartesian product)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scene key for every point (repeatable)",
    )
    p.add_argument("--solver", choices=SOLVER_CHOICES, help="override [solver] kind")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local worker processes (ignored under mpiexec: one point per rank)",
    )
    p.add_argument("--out", help="sweep directory (default results/<scene>-sweep)")
    p.add_argument(
        "--keep-runs",
        action="store_true",
        help="also write each point's run directory DIR/runs/<hash>/",
    )
    p.add_argument("--retry-failed", action="store_true", help="recompute points stored as failed")


def _add_bisect_and_parallel_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bisect",
        metavar="KEY=LO:HI:TOL",
        help="at each point of the grid, bracket and bisect KEY in [LO, HI] to TOL "
        "for a change of --criterion",
    )
    p.add_argument(
        "--criterion",
        default="direction",
        choices=("direction", "snapped", "first-passage", "onset"),
        help="what --bisect looks for: the sign of the buckling direction, an arch "
        "snapping and staying (snapped: the final hold's mean in the other "
        "well) or reaching the other well at all (first-passage), both rerun "
        "finer where the outcome is not resolved, or a buckling onset (|Ym| >= "
        "0.15 reached and kept; a transient swing through 0.15 does not count)",
    )
    p.add_argument(
        "--scan",
        type=int,
        default=2,
        help="--bisect: values scanned evenly in [LO, HI] to bracket (default 2, the ends)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")
    p.add_argument(
        "--mpi",
        choices=("auto", "on", "off"),
        default="auto",
        help="auto: use MPI when started by mpiexec/srun with more than one rank",
    )
    p.add_argument(
        "--mpi-schedule",
        choices=("auto", "static", "dynamic"),
        default="auto",
        help="static: round-robin over all ranks; dynamic: rank 0 hands out points "
        "(auto: static for 2 ranks, dynamic for more)",
    )
    p.add_argument(
        "--start-method",
        choices=("forkserver", "spawn"),
        default=None,
        help="local worker start method (default forkserver where available)",
    )
    p.add_argument("--evaluator", default=None, metavar="MODULE:FUNCTION", help=argparse.SUPPRESS)


def cmd(args) -> int:
    """Run ``gyrorod sweep`` from parsed arguments.

    Returns:
        The exit code: 0 if every point succeeded, 1 if some failed, 2 on an invalid spec, 130
        if interrupted (finished points stay stored). Ctrl-C or SIGTERM stops the sweep after
        the points being computed (they are stored); a second one stops it at once.
    """
    import signal

    from runs.sweep.mpi import mpi_comm

    comm = mpi_comm(args.mpi)
    rank = 0 if comm is None else comm.Get_rank()
    quiet = args.quiet or rank != 0
    if args.workers <= 1:
        _petsc_without_signal_handler()
    stop = StopState()
    handle = stop_handler(stop)
    previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        _note_workers(args, quiet or comm is not None)
        res = _sweep(args, quiet, stop)
    except SceneError as exc:
        if rank == 0:
            print(f"gyrorod: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if rank == 0:
            print(
                "gyrorod: sweep interrupted; finished points are stored, rerun the same "
                "command to resume",
                file=sys.stderr,
            )
        return 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if rank != 0:
        return 0
    if not args.quiet:
        print(report(res))
    return 1 if res.failed else 0


def _note_workers(args, quiet: bool) -> None:
    """One line when --workers asks for more workers than there are cores to run them."""
    from runs.sweep.sweep import available_cores

    n = available_cores()
    if not quiet and isinstance(args.workers, int) and args.workers > n:
        print(
            f"gyrorod: note: --workers {args.workers}: {n} cores available, {n} workers run",
            file=sys.stderr,
        )


def _sweep(args, quiet: bool, stop: StopState):
    from runs.sweep.sweep import run_sweep

    return run_sweep(
        args.scene,
        args.grid,
        args.set,
        args.solver,
        args.workers,
        args.out,
        args.bisect,
        args.criterion,
        args.scan,
        args.evaluator,
        keep_runs=args.keep_runs,
        retry_failed=args.retry_failed,
        quiet=quiet,
        mpi=args.mpi,
        mpi_schedule=args.mpi_schedule,
        start_method=args.start_method,
        stop=stop,
    )


def _petsc_without_signal_handler() -> None:
    """Initialise PETSc now and remove the SIGTERM handler it installs.

    Points run in this process: PETSc (FE points) would install its handler (abort, nothing
    stored) when it initialises.
    """
    try:
        from fem.petsc_init import PETSc

        PETSc.Sys.popSignalHandler()
    except ImportError:
        pass


def stop_handler(stop: StopState):
    """First Ctrl-C / SIGTERM: finish the points being computed, then stop; second: at once."""

    def handle(signum, frame):
        if stop.requested:
            raise KeyboardInterrupt
        stop.request()

    return handle


def report(res) -> str:
    """The text ``gyrorod sweep`` prints: counts, wall time, bisections, failed points."""
    drawn = ", sweep.png" if getattr(res, "figure", None) else ""
    where = (
        f"{res.wall_time:.1f} s on {res.workers} "
        f"{'MPI ranks' if res.mpi_size > 1 else 'worker(s)'} -> {res.out}/sweep.csv{drawn}"
    )
    if res.critical:
        reused = sum(c["n_runs"] - c["n_new"] for c in res.critical)
        lines = [
            f"sweep: {res.total} bisections, {reused} runs read back from the store, "
            f"{res.evaluated} computed, {res.failed} bisections failed, {where}"
        ]
    else:
        lines = [
            f"sweep: {res.total} points, {res.cached} already stored, {res.evaluated} "
            f"computed, {res.failed} failed, {where}"
        ]
    for c in res.critical:
        lines.append(
            f"  {c['key']} in [{c['lo']:.6g}, {c['hi']:.6g}] ({c['criterion']}: "
            f"{c['label_lo']} -> {c['label_hi']}), {c['n_runs']} runs "
            f"({c['n_new']} new), {c['status']}"
            + (f": {c['error']}" if c.get("error") else "")
            + (
                f"; {c['transients']} run(s) crossed |Ym| = 0.15 on a transient swing "
                "first (not an onset)"
                if c.get("transients")
                else ""
            )
        )
    for row in res.rows:
        if row["status"] != "ok":
            lines.append(f"  failed {row['point']}: {row['error']}")
    return "\n".join(lines)
