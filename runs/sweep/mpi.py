"""Points over MPI: under ``mpiexec -n K`` every rank evaluates points on its own.

The MoL uses no MPI; the FE solver builds its mesh on ``COMM_SELF``. With K = 2 the pending
points are dealt round-robin ("static"), with K >= 3 rank 0 only coordinates and hands out one
point at a time to the K - 1 others ("dynamic", load-balanced). Only plain point-to-point
messages are used (results go to rank 0); waiting ranks poll with short sleeps instead of
spinning in MPI. mpi4py is imported only under an MPI launcher (:data:`MPI_ENV_VARS`), so a
plain run never initialises MPI.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

from runs.run.stop import StopState
from runs.sweep.points import PointEvaluator, SweepContext
from runs.sweep.tasks import Progress, Task, TaskResult, execute, position

MPI_ENV_VARS = ("PMI_SIZE", "PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE")
"""Set by mpiexec / srun (MPICH/Intel hydra, PMIx, Open MPI, MVAPICH): only then is mpi4py
imported, so a plain run never initialises MPI."""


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


def run_mpi(
    comm, ctx: SweepContext, tasks: list[Task], progress: Progress | None, schedule: str, stop
) -> list[TaskResult] | None:
    """Evaluate ``tasks`` (the same list on every rank) over COMM_WORLD; results on rank 0."""
    rank, size = comm.Get_rank(), comm.Get_size()
    if schedule == "auto":
        schedule = "static" if size == 2 else "dynamic"
    ctx = replace(ctx, rank=rank)
    ev = PointEvaluator(ctx, warm=bool(tasks) and (rank > 0 or schedule != "dynamic"))
    if schedule == "static":
        return _static(comm, ev, tasks, progress, stop)
    if rank == 0:
        return _coordinate(comm, tasks, progress, stop)
    return _work(comm, ev, stop)


def _static(comm, ev: PointEvaluator, tasks: list[Task], progress, stop: StopState):
    """Round-robin: every rank its share; rank 0 gathers the results as they come."""
    rank, size = comm.Get_rank(), comm.Get_size()
    results: list[TaskResult] = []
    reqs = []
    mine = list(reversed(tasks[rank::size]))
    while mine:
        if stop.requested:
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
        return results
    for q in reqs:
        while not q.Test():
            time.sleep(0.005)
    return None


def _coordinate(comm, tasks: list[Task], progress, stop: StopState) -> list[TaskResult]:
    """Rank 0 of the dynamic schedule: hand out one task at a time, gather the results."""
    results: list[TaskResult] = []
    queue = list(reversed(tasks))
    active = 0
    for w in range(1, comm.Get_size()):
        if queue:
            comm.send(queue.pop(), dest=w, tag=TAG_TASK)
            active += 1
        else:
            comm.send(None, dest=w, tag=TAG_TASK)
    while active:
        r, src = _poll_recv(comm, MPI_ANY(), TAG_RESULT)
        if r.busy:
            queue.insert(0, replace(tasks[position(tasks, r.index)], wait=True))
        else:
            results.append(r)
            progress.update(r)
        if stop.requested:
            raise KeyboardInterrupt
        if queue:
            comm.send(queue.pop(), dest=src, tag=TAG_TASK)
        else:
            comm.send(None, dest=src, tag=TAG_TASK)
            active -= 1
    return results


def _work(comm, ev: PointEvaluator, stop: StopState) -> None:
    """A worker rank of the dynamic schedule: evaluate what rank 0 sends until it sends None."""
    while True:
        t, _ = _poll_recv(comm, 0, TAG_TASK)
        if t is None:
            return None
        if stop.requested:
            raise KeyboardInterrupt
        comm.send(execute(ev, t), dest=0, tag=TAG_RESULT)


def MPI_ANY():  # noqa: N802 - mirrors MPI.ANY_SOURCE, imported lazily
    """``MPI.ANY_SOURCE`` (mpi4py is imported only under an MPI launcher)."""
    from mpi4py import MPI

    return MPI.ANY_SOURCE
