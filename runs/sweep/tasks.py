"""What a sweep hands out: a task (a point, or a bisection at a point) and its result.

:func:`execute` evaluates a task through the point store (``runs.sweep.points``), wherever it
runs: in this process, in a local worker (``runs.sweep.local``) or on an MPI rank
(``runs.sweep.mpi``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass

from runs.sweep.critical import BisectSpec, find_critical
from runs.sweep.points import PointEvaluator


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


class Progress:
    """Progress over tasks, with done / failed / remaining and runs computed afresh.

    A tqdm bar on a terminal; in a log (stderr not a terminal) a line at every tenth of the
    tasks or after ``runs.run.progress.LOG_EVERY`` s (as a run's progress).
    """

    def __init__(
        self, total: int, cached: int, quiet: bool, unit: str = "pt", cached_failed: int = 0
    ):
        from runs.run.progress import LOG_EVERY

        self.total, self.finished, self.failed, self.fresh = total, cached, cached_failed, 0
        self.bar = None
        self.log = not quiet and not sys.stderr.isatty()
        self.unit, self.every, self.last = unit, LOG_EVERY, time.perf_counter()
        self.next = self._next_tenth()
        if not quiet and not self.log:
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

    def _next_tenth(self) -> int:
        step = max(1, math.ceil(self.total / 10))
        return (self.finished // step + 1) * step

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
        elif self.log and (
            self.finished >= min(self.next, self.total)
            or time.perf_counter() - self.last >= self.every
        ):
            done = self.finished - self.failed
            print(
                f"gyrorod sweep: {self.finished}/{self.total} {self.unit} ({done} done, "
                f"{self.failed} failed, {self.total - self.finished} remaining, "
                f"{self.fresh} new)",
                file=sys.stderr,
                flush=True,
            )
            self.last, self.next = time.perf_counter(), self._next_tenth()

    def close(self):
        """Close the bar (if any)."""
        if self.bar is not None:
            self.bar.close()


def position(tasks: list[Task], index: int) -> int:
    """Where the task of grid point ``index`` is in ``tasks``."""
    return next(i for i, t in enumerate(tasks) if t.index == index)
