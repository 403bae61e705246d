"""A request to stop, owned by whoever handles the signals (the CLI) and passed to the run.

The CLI's first Ctrl-C or SIGTERM calls :meth:`StopState.request`; a run (or a sweep) checks
:attr:`StopState.requested` after each output (each point) and stops there, its files closed
and its summary saying why. While the run writes how it ended, :attr:`StopState.finishing` is
set: a second signal must not cut that short.
"""

from __future__ import annotations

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
