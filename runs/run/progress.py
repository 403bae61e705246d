"""The progress display of a run and of its companion runs: a bar on a terminal, lines in a log.

On a terminal (stderr a TTY) a tqdm bar of the simulated time, shown after 1 s and removed at
the end, so that the report that follows stands alone. Anywhere else (``make``, CI, ``| tee``,
a batch job's log) a bar would be dozens of carriage-return updates glued to the next line, so
the display is a line at every tenth of the simulated time (a companion run: every quarter,
after a line saying it started), or after :data:`LOG_EVERY` s without one, each on its own
line.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

LOG_EVERY = 30.0
"""A log's progress line at least this often [s wall time] (a slow run's tenths are far apart)."""

LOG_STEP = {"run": 0.1, "companion": 0.25}
"""A log's progress line at every this fraction of the simulated time: a run's, a companion's."""


class Progress:
    """Progress of a solve over a simulated time: ``update(t)``, then ``close()``.

    Args:
        total: the simulated time to reach [s].
        label: what is solving ("run", "estimate: companion 1/2 (time_step 0.0095)").
        initial: the simulated time already done (a resumed run) [s].
        stream: where it goes (default stderr).
        log: lines instead of a bar (default: when ``stream`` is not a terminal).
    """

    def __init__(
        self,
        total: float,
        label: str = "run",
        initial: float = 0.0,
        stream: TextIO | None = None,
        log: bool | None = None,
    ):
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.log = (not (isatty and isatty())) if log is None else log
        self.total, self.label, self.t = float(total), label, float(initial)
        self.wall0 = self.last = time.perf_counter()
        self.step = LOG_STEP["run" if label == "run" else "companion"]
        self.next = self._next_step(self.t)
        self.bar = None
        if self.log:
            if label != "run":  # (a companion says it started: the estimate phase can be long)
                print(f"gyrorod: {label}: started", file=self.stream, flush=True)
            return
        from tqdm import tqdm

        self.bar = tqdm(
            total=self.total,
            unit="s",
            delay=1.0,
            leave=False,
            initial=self.t,
            file=self.stream,
            desc=None if label == "run" else label,
            bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s simulated [{elapsed}<{remaining}]",
        )

    def _next_step(self, t: float) -> float:
        done = int(t / self.total / self.step + 1e-9) if self.total > 0 else 0
        return (done + 1) * self.step * self.total

    def _line(self, what: str) -> None:
        elapsed = time.perf_counter() - self.wall0
        print(f"gyrorod: {self.label}: {what} ({elapsed:.0f} s elapsed)", file=self.stream)
        self.stream.flush()
        self.last = time.perf_counter()

    def update(self, t: float) -> None:
        """The solve has reached simulated time ``t`` [s]."""
        self.t = float(t)
        if self.bar is not None:
            self.bar.update(self.t - self.bar.n)
            return
        step = self.t >= self.next - 1e-12 * self.total
        if step or time.perf_counter() - self.last >= LOG_EVERY:
            share = 100.0 * self.t / self.total if self.total > 0 else 100.0
            # (rounded down between steps: a line on the clock never claims the next step)
            share = round(share) if step else int(share)
            self._line(f"{share:3d} % ({self.t:.4g} of {self.total:.4g} s simulated)")
            self.next = self._next_step(self.t)

    def close(self) -> None:
        """End the display (a bar is removed)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run_progress(
    total: float, quiet: bool, label: str = "run", initial: float | None = None
) -> Progress | None:
    """The progress display of a solve to ``total`` [s] simulated (None when ``quiet``)."""
    if quiet:
        return None
    return Progress(total, label, 0.0 if initial is None else initial)
