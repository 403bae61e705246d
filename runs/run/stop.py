"""A request to stop, owned by whoever handles the signals (the CLI) and passed to the run.

The CLI's first Ctrl-C or SIGTERM calls :meth:`StopState.request`; a run (or a sweep) checks
:attr:`StopState.requested` after each output (each point) and stops there, its files closed
and its summary saying why. While the run writes how it ended, :attr:`StopState.finishing` is
set: a second signal must not cut that short, except inside :meth:`StopState.interruptible`.
Inside :meth:`StopState.deferred` (a checkpoint being written) a second signal waits for the
block's end.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass
class StopState:
    """Whether a stop was asked for, and whether the run is writing how it ended.

    Attributes:
        requested: a stop was asked for (the run ends after its current output).
        finishing: the run is recording its end (a second signal is then ignored).
        deferring: inside :meth:`deferred` (a second signal is then held until its end).
        pending: a second signal arrived while deferring.
    """

    requested: bool = False
    finishing: bool = False
    deferring: bool = False
    pending: bool = False

    def request(self) -> None:
        """Ask the run to stop after its current output (a signal handler calls this)."""
        self.requested = True

    def reset(self) -> None:
        """Clear the flags: a run starts its solve with them clear."""
        self.requested = self.finishing = self.deferring = self.pending = False

    def interrupt(self) -> None:
        """A second signal: KeyboardInterrupt now, or at the end of a :meth:`deferred` block."""
        if self.deferring:
            self.pending = True
            return
        raise KeyboardInterrupt

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """A block that a second signal does not cut short; it takes effect when the block ends.

        For a checkpoint's write: cut short, it would leave the previous checkpoint (the file
        is replaced atomically) and a half-written zip archive whose clean-up prints a
        traceback; held, the run stops at once after it with the newer checkpoint on disk.
        """
        was, self.deferring = self.deferring, True
        try:
            yield
        finally:
            self.deferring = was
        if self.pending and not was:
            self.pending = False
            raise KeyboardInterrupt

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """A block that a second signal cuts short (KeyboardInterrupt), also while finishing.

        For the computations after the steps that have no outputs to stop at (the onset
        summary's shooting and static solves): the caller catches the KeyboardInterrupt and
        records what is missing; the run's own results stand.
        """
        was, self.finishing = self.finishing, False
        try:
            yield
        finally:
            self.finishing = was
