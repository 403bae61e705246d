"""A request to stop, owned by whoever handles the signals (the CLI) and passed to the run.

The CLI's first Ctrl-C or SIGTERM calls :meth:`StopState.request`; a run (or a sweep) checks
:attr:`StopState.requested` after each output (each point) and stops there, its files closed
and its summary saying why. While the run writes how it ended, :attr:`StopState.finishing` is
set: a second signal must not cut that short, except inside :meth:`StopState.interruptible`.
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
    """

    requested: bool = False
    finishing: bool = False

    def request(self) -> None:
        """Ask the run to stop after its current output (a signal handler calls this)."""
        self.requested = True

    def reset(self) -> None:
        """Clear both flags: a run starts its solve with them clear."""
        self.requested = self.finishing = False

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
