"""Local worker processes: started by a forkserver (or spawned), never outliving the sweep.

Forking a process that has imported PETSc/dolfinx is unsafe, so workers start from a forkserver
(which preloads only what is fork-safe) or are spawned. Stopping: a stop request (the CLI's
first SIGTERM / Ctrl-C) stops handing out points; the points being computed finish and are
stored, then the sweep raises KeyboardInterrupt. A second signal interrupts at once: the
workers are killed, their points are not stored. Local workers die with the sweep whatever
kills it (:func:`die_with_parent`): a watchdog thread in each kills it once the sweep's process
is gone, and the kernel kills it when its parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux).
Both are needed: a forkserver worker's parent is the forkserver, which exits only when its
liveness pipe closes, and every worker holds that pipe (multiprocessing passes it to them);
once the workers are gone, the forkserver and then the resource tracker (whose pipe they all
held) exit by themselves. Ctrl-C in a terminal signals the whole process group: workers ignore
SIGINT and leave the decision to the sweep.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from dataclasses import replace

from runs.errors import SceneError
from runs.run.stop import StopState
from runs.sweep.points import PointEvaluator, SweepContext
from runs.sweep.tasks import Progress, Task, TaskResult, execute, position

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

    from runs.sweep.forkserver_guard import alive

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
            ["runs.sweep.forkserver_guard", "numpy", "scipy.integrate", "runs.run.runner"]
        )
    return ctx


def run_local(
    ctx: SweepContext,
    tasks: list[Task],
    workers: int,
    progress: Progress,
    start_method: str | None,
    stop: StopState,
) -> list[TaskResult]:
    """Evaluate ``tasks`` in this process (one worker, or one task) or in a pool of workers."""
    if workers <= 1 or len(tasks) <= 1:
        return _run_here(ctx, tasks, progress, stop)
    mp_ctx = _start_method(start_method)
    pending = list(reversed(tasks))
    results: list[TaskResult] = []
    while pending:
        broken = _pool_round(ctx, pending, workers, mp_ctx, results, progress, stop)
        if stop.requested:
            raise KeyboardInterrupt  # (the points that were being computed are stored)
        # a worker died (segfault, OOM kill): the tasks it may have held are recorded as
        # failed in this sweep's table but not stored, so a rerun tries them again
        for t in broken:
            r = TaskResult(t.index, [_crashed_record(ctx, t)], 0, 1)
            results.append(r)
            progress.update(r)
    return results


def _run_here(ctx: SweepContext, tasks: list[Task], progress, stop: StopState):
    results = []
    ev = PointEvaluator(ctx, warm=bool(tasks))
    pending = list(reversed(tasks))
    while pending:
        if stop.requested:
            raise KeyboardInterrupt
        r = execute(ev, pending.pop())
        if r.busy:  # another sweep computes it: come back to it last, then wait for it
            pending.insert(0, replace(tasks[position(tasks, r.index)], wait=True))
            continue
        results.append(r)
        progress.update(r)
    return results


def _pool_round(ctx, pending, workers, mp_ctx, results, progress, stop) -> list[Task]:
    """One pool, until the queue is empty, a stop is requested or a worker dies.

    Returns the tasks a dead worker may have held.
    """
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    broken: list[Task] = []
    with ProcessPoolExecutor(
        max_workers=min(workers, len(pending)),
        mp_context=mp_ctx,
        initializer=_init_worker,
        initargs=(ctx, os.getpid()),
    ) as pool:
        inflight: dict = {}
        try:
            while pending or inflight:
                # at most one task per worker: a stop request then waits for exactly the
                # points being computed, none queued behind them
                while pending and len(inflight) < workers and not stop.requested:
                    t = pending.pop()
                    inflight[pool.submit(_run_task, t)] = t
                if not inflight:
                    break
                broken += _collect(inflight, pending, results, progress)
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
    return broken


def _collect(inflight: dict, pending: list, results: list, progress) -> list[Task]:
    """The tasks finished within 0.5 s into ``results``; returns those of a dead worker."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    broken = []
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
    return broken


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
