"""Result files written off the solver's thread, and a wall-time cadence for costly outputs.

:class:`WriterThread` runs the writes handed to it (``submit(fn, *args)``) in order on one
thread behind a bounded queue, so a solver hands a frame over and steps on while the file is
written. What it guarantees is what the inline writers guarantee: every file is written whole
(atomically) and in the order submitted, and :meth:`WriterThread.flush` returns once everything
submitted is on disk. A caller flushes before it records what is on disk (a checkpoint) or
promotes a run, so a crash or a kill leaves the files valid up to the last flush. A failed
write is not lost in the thread: its error is raised again in the caller, at its next
``submit``, ``flush`` or ``close``, and the writes after it are dropped (nothing is written
beyond a failed one). :class:`Inline` has the same interface and writes at once.

:class:`Cadence` says when an output repeated often (a checkpoint, a collection file that is
rewritten whole) is due: at most once every ``every`` seconds of wall time.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable


class Inline:
    """The writer interface, writing at once in the caller's thread."""

    def submit(self, fn: Callable, /, *args, **kwargs) -> None:
        """Run ``fn(*args, **kwargs)`` now."""
        fn(*args, **kwargs)

    def flush(self) -> None:
        """Nothing is pending."""

    def close(self) -> None:
        """Nothing to stop."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class WriterThread(Inline):
    """Runs submitted writes in order on one daemon thread behind a bounded queue.

    Args:
        maxsize: writes that may wait at most; ``submit`` blocks while the queue is full (a
            writer slower than the solver slows the solver down instead of filling memory).
        name: the thread's name.
    """

    def __init__(self, maxsize: int = 16, name: str = "gyrorod-writer"):
        if not (isinstance(maxsize, int) and maxsize >= 1):
            raise ValueError(f"maxsize: {maxsize!r} must be a positive integer")
        self._q: queue.Queue = queue.Queue(maxsize)
        self._error: BaseException | None = None
        self._reported = False
        self._closed = False
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._q.get()
            try:
                if job is None:
                    return
                if self._error is None:  # (after a failure nothing more is written)
                    fn, args, kwargs = job
                    fn(*args, **kwargs)
            except BaseException as exc:  # noqa: BLE001  (raised again in the caller)
                self._error = exc
            finally:
                self._q.task_done()

    def _raise(self, again: bool = True) -> None:
        """Raise a failed write's error: itself the first time, then (``again``) a RuntimeError.

        (A write after a failure would leave a gap in the files.)
        """
        exc = self._error
        if exc is None:
            return
        if not self._reported:
            self._reported = True
            raise exc
        if again:
            raise RuntimeError("an earlier write failed; nothing was written after it") from exc

    def submit(self, fn: Callable, /, *args, **kwargs) -> None:
        """Queue ``fn(*args, **kwargs)``; raises the error of an earlier write, if any.

        The arguments must not change after the call (pass copies of arrays the caller
        reuses). Blocks while the queue is full.
        """
        if self._closed:
            raise RuntimeError("the writer thread is closed")
        self._raise()
        self._q.put((fn, args, kwargs))

    def flush(self) -> None:
        """Wait until every submitted write is done; raises the error of a failed one."""
        self._q.join()
        self._raise()

    def close(self) -> None:
        """Wait for the writes, then stop the thread (idempotent).

        Raises a write error not raised before.
        """
        if self._closed:
            return
        self._closed = True
        try:
            self._q.join()
        finally:
            self._q.put(None)
            self._thread.join()
        self._raise(again=False)


class Cadence:
    """Whether an output is due: the first time, then once ``every`` s of wall have passed.

    ``every = 0`` makes it due every time. ``clock`` is the wall clock (``time.monotonic``).
    """

    def __init__(self, every: float, clock: Callable[[], float] = time.monotonic):
        if not every >= 0:
            raise ValueError(f"every: {every!r} must be a non-negative number of seconds")
        self.every = float(every)
        self._clock = clock
        self._last: float | None = None

    def due(self) -> bool:
        """True if the output is due now (call :meth:`done` once it is written)."""
        return self._last is None or self._clock() - self._last >= self.every

    def done(self) -> None:
        """The output was just written: the next one is due ``every`` s from now."""
        self._last = self._clock()
