"""Stopping a render between frames: Ctrl-C and SIGTERM as a request, not an exception in VTK."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator

STUCK_AFTER = 2.0
"""Seconds after a first Ctrl-C or SIGTERM from which a second one stops a render at once."""


class FrameStop:
    """Ctrl-C and SIGTERM stop a render between frames (a KeyboardInterrupt from :meth:`check`).

    Raised inside VTK (a frame being drawn or encoded) the interrupt makes VTK print errors
    and the encoder read a cut frame; so a signal is noted and acted on after the frame. A
    second one within :data:`STUCK_AFTER` s is the same request; a later one means something
    is stuck and is raised at once. While the render cleans up, signals are ignored.
    """

    def __init__(self) -> None:
        self.at: float | None = None
        self.stopping = False

    def __call__(self, signum, frame) -> None:
        """The signal handler: note the request (or, if stuck, raise it)."""
        if self.stopping:
            return
        if self.at is None:
            self.at = time.monotonic()
        elif time.monotonic() - self.at > STUCK_AFTER:
            self.stopping = True
            raise KeyboardInterrupt

    def check(self) -> None:
        """Stop here (KeyboardInterrupt) if a signal came."""
        if self.at is not None and not self.stopping:
            self.stopping = True
            raise KeyboardInterrupt


@contextlib.contextmanager
def frame_stop() -> Iterator[FrameStop]:
    """A :class:`FrameStop` as the handler of SIGINT and SIGTERM (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield FrameStop()  # (no handlers outside the main thread: never set)
        return
    stop = FrameStop()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
