"""Where a sweep's points run: in this process, in local worker processes, or over MPI.

Locally, points run in ``workers`` processes started with the "forkserver" (or "spawn") method,
never "fork": forking a process that has imported PETSc/dolfinx is unsafe. Under
``mpiexec -n K`` (detected from the launcher's environment and ``mpi4py``), every rank evaluates
points on its own (MoL uses no MPI; the FE solver builds its mesh on ``COMM_SELF``); with K = 2
the pending points are dealt round-robin ("static"), with K >= 3 rank 0 only coordinates and hands
out one point at a time to the K - 1 others ("dynamic", load-balanced). Only plain point-to-point
messages are used (results go to rank 0); waiting ranks poll with short sleeps instead of
spinning in MPI. With a bisection the unit of work (a :class:`Task`) is one bisection (its runs
are sequential), so bisections at different grid points run in parallel.

Stopping. :func:`request_stop` (the CLI's first SIGTERM / Ctrl-C) stops handing out points; the
points being computed finish and are stored, then the sweep raises KeyboardInterrupt (exit 130).
A second signal interrupts at once: the workers are killed, their points are not stored. Local
workers die with the sweep whatever kills it (:func:`die_with_parent`): a watchdog thread in
each kills it once the sweep's process is gone, and the kernel kills it when its parent dies
(``prctl(PR_SET_PDEATHSIG)``, Linux). Both are needed: a forkserver worker's parent is the
forkserver, which exits only when its liveness pipe closes, and every worker holds that pipe
(multiprocessing passes it to them); once the workers are gone, the forkserver and then the
resource tracker (whose pipe they all held) exit by themselves. Without this, a SIGKILL of the
sweep left both workers computing and the forkserver and tracker running. Ctrl-C in a terminal
signals the whole process group: workers ignore SIGINT and leave the decision to the sweep.

Claims. Two sweeps on one store never compute a point twice: a point is computed under an
exclusive lock on ``points/<hash>.claim`` (``runs.rundir.FileLock``; the kernel releases the
lock of a process that dies, so a claim never goes stale). A task whose point another process
holds is put back at the end of the queue; when it comes round again, it waits for the claim and
reads the stored record.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, replace

from runs.critical import BisectSpec, find_critical
from runs.points import PointEvaluator, SweepContext
from runs.scene import SceneError

MPI_ENV_VARS = ("PMI_SIZE", "PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE")
"""Set by mpiexec / srun (MPICH/Intel hydra, PMIx, Open MPI, MVAPICH): only then is mpi4py
imported, so a plain run never initialises MPI."""


@dataclass(frozen=True)
class Task:
    """A grid point (``bisect`` None: one evaluation) or a bisection at that grid point."""

    index: int
    overrides: tuple  # ((key, value), ...) of the grid axes
    bisect: BisectSpec | None = None
    wait: bool = False  # wait for a point another process has claimed


@dataclass
class TaskResult:
    """What a task produced: its point records, how many were computed afresh, failures."""

    index: int
    records: list
    fresh: int
    failed: int
    critical: dict | None = None
    rank: int = 0
    busy: bool = False  # the point is claimed by another process: retry the task later


_STOP = {"requested": False}


def request_stop() -> None:
    """Stop handing out points (the points being computed finish and are stored)."""
    _STOP["requested"] = True


def stop_requested() -> bool:
    """True once :func:`request_stop` was called."""
    return _STOP["requested"]


def execute(ev: PointEvaluator, task: Task) -> TaskResult:
    """Evaluate one task (a point, or a bisection at a grid point) through the store."""
    before = ev.fresh
    ov = dict(task.overrides)
    if task.bisect is None:
        rec, _ = ev.point(ov, wait=task.wait)
        if rec is None:
            return TaskResult(task.index, [], 0, 0, None, ev.ctx.rank, busy=True)
        return TaskResult(
            task.index, [rec], ev.fresh - before, int(rec["status"] != "ok"), None, ev.ctx.rank
        )
    crit, recs = find_critical(ev, ov, task.bisect)
    return TaskResult(
        task.index, recs, ev.fresh - before, int(crit.status == "failed"), asdict(crit), ev.ctx.rank
    )


_WORKER: PointEvaluator | None = None
PR_SET_PDEATHSIG = 1


def die_with_parent(sweep_pid: int, poll: float = 0.5) -> None:
    """Make this worker process die when its parent or the sweep's process ``sweep_pid`` dies.

    The kernel sends SIGKILL when the parent exits (``prctl(PR_SET_PDEATHSIG)`` through ctypes,
    Linux only); a daemon thread checks every ``poll`` s that the sweep's process still exists
    and the parent is still the same (a worker of the forkserver is the forkserver's child), and
    kills this process otherwise (also where prctl is missing, or while the main thread is in a
    long C call: the kernel's signal does not need the GIL).
    """
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass

    from runs._forkserver_guard import alive

    def gone() -> bool:  # (a killed sweep is a zombie until its own parent reaps it)
        return os.getppid() != parent or not alive(sweep_pid)

    def watch():
        while not gone():
            time.sleep(poll)
        os.kill(os.getpid(), signal.SIGKILL)

    if gone():  # (the parent died before prctl took effect)
        os.kill(os.getpid(), signal.SIGKILL)
    threading.Thread(target=watch, name="gyrorod-parent-watchdog", daemon=True).start()


def _init_worker(ctx: SweepContext, sweep_pid: int | None = None) -> None:
    global _WORKER
    if sweep_pid is not None:
        die_with_parent(sweep_pid)
    # Ctrl-C in a terminal reaches the whole process group: the sweep decides (it lets the
    # points being computed finish), so a worker ignores it
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER = PointEvaluator(ctx, warm=True)


def _run_task(task: Task) -> TaskResult:
    assert _WORKER is not None, "worker not initialised"
    return execute(_WORKER, task)


class Progress:
    """tqdm bar over tasks, with done / failed / remaining and runs computed afresh."""

    def __init__(
        self, total: int, cached: int, quiet: bool, unit: str = "pt", cached_failed: int = 0
    ):
        self.total, self.finished, self.failed, self.fresh = total, cached, cached_failed, 0
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=cached,
                unit=unit,
                desc="sweep",
                dynamic_ncols=True,
                file=sys.stderr,
            )
            self._post()

    def _post(self):
        if self.bar is not None:
            self.bar.set_postfix(
                done=self.finished - self.failed,
                failed=self.failed,
                remaining=self.total - self.finished,
                new=self.fresh,
                refresh=False,
            )

    def update(self, res: TaskResult):
        """Count one finished task."""
        self.finished += 1
        self.failed += res.failed
        self.fresh += res.fresh
        if self.bar is not None:
            self._post()
            self.bar.update(1)

    def close(self):
        """Close the bar (if any)."""
        if self.bar is not None:
            self.bar.close()


def _start_method(name: str | None):
    import multiprocessing as mp

    if name is None:
        name = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    if name == "fork":
        raise SceneError(
            "--start-method fork: unsafe after PETSc/dolfinx imports; use forkserver or spawn"
        )
    ctx = mp.get_context(name)
    if name == "forkserver":
        # imported once in the server, inherited by every worker; no PETSc here (fork safety).
        # The guard makes the server and its children die with this process (its docstring).
        os.environ["GYROROD_SWEEP_PID"] = str(os.getpid())
        ctx.set_forkserver_preload(
            ["runs._forkserver_guard", "numpy", "scipy.integrate", "runs.runner"]
        )
    return ctx


def _run_local(
    ctx: SweepContext, tasks: list[Task], workers: int, progress: Progress, start_method: str | None
) -> list[TaskResult]:
    results: list[TaskResult] = []
    if workers <= 1 or len(tasks) <= 1:
        ev = PointEvaluator(ctx, warm=bool(tasks))
        pending = list(reversed(tasks))
        while pending:
            if _STOP["requested"]:
                raise KeyboardInterrupt
            r = execute(ev, pending.pop())
            if r.busy:  # another sweep computes it: come back to it last, then wait for it
                pending.insert(0, replace(tasks[_position(tasks, r.index)], wait=True))
                continue
            results.append(r)
            progress.update(r)
        return results
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    mp_ctx = _start_method(start_method)
    pending = list(reversed(tasks))
    while pending:
        broken: list[Task] = []
        with ProcessPoolExecutor(
            max_workers=min(workers, len(pending)),
            mp_context=mp_ctx,
            initializer=_init_worker,
            initargs=(ctx, os.getpid()),
        ) as pool:
            inflight = {}
            try:
                while pending or inflight:
                    # at most one task per worker: a stop request then waits for exactly the
                    # points being computed, none queued behind them
                    while pending and len(inflight) < workers and not _STOP["requested"]:
                        t = pending.pop()
                        inflight[pool.submit(_run_task, t)] = t
                    if not inflight:
                        break
                    fin, _ = wait(inflight, timeout=0.5, return_when=FIRST_COMPLETED)
                    for fut in fin:
                        t = inflight.pop(fut)
                        try:
                            r = fut.result()
                        except BrokenProcessPool:
                            broken.append(t)
                            continue
                        if r.busy:
                            pending.insert(0, replace(t, wait=True))
                            continue
                        results.append(r)
                        progress.update(r)
            except BrokenProcessPool:
                broken.extend(inflight.values())
            except BaseException:
                # interrupted at once: drop the queue and kill the workers now (a point being
                # computed is lost, never half-stored: records are written atomically)
                procs = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for proc in procs:
                    proc.kill()
                raise
        if _STOP["requested"]:
            raise KeyboardInterrupt  # (the points that were being computed are stored)
        if broken:
            # a worker died (segfault, OOM kill): the tasks it may have held are recorded as
            # failed in this sweep's table but not stored, so a rerun tries them again
            for t in broken:
                r = TaskResult(t.index, [_crashed_record(ctx, t)], 0, 1)
                results.append(r)
                progress.update(r)
    return results


def _position(tasks: list[Task], index: int) -> int:
    return next(i for i, t in enumerate(tasks) if t.index == index)


def _crashed_record(ctx: SweepContext, t: Task) -> dict:
    ev = PointEvaluator(ctx)
    h, _, _ = ev.resolve(dict(t.overrides))
    return {
        "hash": h,
        "overrides": dict(t.overrides),
        "status": "failed",
        "error": "worker process died (BrokenProcessPool); not stored, rerun to retry",
        "result": {},
        "wall_time": None,
    }


def mpi_comm(mode: str = "auto"):
    """COMM_WORLD if running under an MPI launcher with more than one rank, else None."""
    if mode == "off" or (mode == "auto" and not any(v in os.environ for v in MPI_ENV_VARS)):
        return None
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


TAG_TASK, TAG_RESULT = 11, 12


def _poll_recv(comm, source, tag, sleep: float = 0.005):
    """Receive a pickled message, sleeping between probes (MPICH spins in a blocking recv)."""
    from mpi4py import MPI

    st = MPI.Status()
    while not comm.iprobe(source=source, tag=tag, status=st):
        time.sleep(sleep)
    return comm.recv(source=st.Get_source(), tag=st.Get_tag()), st.Get_source()


def _run_mpi(
    comm, ctx: SweepContext, tasks: list[Task], progress: Progress | None, schedule: str
) -> list[TaskResult] | None:
    """Evaluate ``tasks`` (the same list on every rank) over COMM_WORLD; results on rank 0."""
    rank, size = comm.Get_rank(), comm.Get_size()
    if schedule == "auto":
        schedule = "static" if size == 2 else "dynamic"
    ctx = replace(ctx, rank=rank)
    ev = PointEvaluator(ctx, warm=bool(tasks) and (rank > 0 or schedule != "dynamic"))
    results: list[TaskResult] = []
    if schedule == "static":
        reqs = []
        mine = list(reversed(tasks[rank::size]))
        while mine:
            if _STOP["requested"]:
                raise KeyboardInterrupt
            t = mine.pop()
            r = execute(ev, t)
            if r.busy:  # claimed by another sweep: last, then wait for it
                mine.insert(0, replace(t, wait=True))
                continue
            if rank == 0:
                results.append(r)
                progress.update(r)
                while comm.iprobe(source=MPI_ANY(), tag=TAG_RESULT):
                    other = comm.recv(source=MPI_ANY(), tag=TAG_RESULT)
                    results.append(other)
                    progress.update(other)
            else:
                reqs.append(comm.isend(r, dest=0, tag=TAG_RESULT))
        if rank == 0:
            while len(results) < len(tasks):
                other, _ = _poll_recv(comm, MPI_ANY(), TAG_RESULT)
                results.append(other)
                progress.update(other)
        else:
            for q in reqs:
                while not q.Test():
                    time.sleep(0.005)
        return results if rank == 0 else None
    if rank == 0:
        queue = list(reversed(tasks))
        active = 0
        for w in range(1, size):
            if queue:
                comm.send(queue.pop(), dest=w, tag=TAG_TASK)
                active += 1
            else:
                comm.send(None, dest=w, tag=TAG_TASK)
        while active:
            r, src = _poll_recv(comm, MPI_ANY(), TAG_RESULT)
            if r.busy:
                queue.insert(0, replace(tasks[_position(tasks, r.index)], wait=True))
            else:
                results.append(r)
                progress.update(r)
            if _STOP["requested"]:
                raise KeyboardInterrupt
            if queue:
                comm.send(queue.pop(), dest=src, tag=TAG_TASK)
            else:
                comm.send(None, dest=src, tag=TAG_TASK)
                active -= 1
        return results
    while True:
        t, _ = _poll_recv(comm, 0, TAG_TASK)
        if t is None:
            return None
        if _STOP["requested"]:
            raise KeyboardInterrupt
        comm.send(execute(ev, t), dest=0, tag=TAG_RESULT)


def MPI_ANY():  # noqa: N802 - mirrors MPI.ANY_SOURCE, imported lazily
    """``MPI.ANY_SOURCE`` (mpi4py is imported only under an MPI launcher)."""
    from mpi4py import MPI

    return MPI.ANY_SOURCE
