"""Callbacks: what a study, a diagnostic or a progress display may watch while a solver runs.

Both solvers (:class:`fem.fe.FESolver`, :class:`fem.mol.MoLSolver`) take ``callbacks=[...]``
and call every one after each accepted step and before each output is yielded, in the order
given. A callback observes; it must not change the solver's state (the run would no longer be
the one its checkpoint resumes). Subclass :class:`SolverCallback` and override what you need::

    class ClampForce(SolverCallback):
        def __init__(self):
            self.history = []

        def on_step(self, info):
            N = info.solver.stepper.multiplier_end()
            self.history.append((info.T, N[-1]))

Plain Python: importing it needs no DOLFINx.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fem.problem import RodState


@dataclass(frozen=True)
class StepInfo:
    """One accepted step.

    Attributes:
        step: the step's number in the run (1 for the first; a resumed run continues).
        T: dimensionless time at the step's end.
        h: the step's length (dimensionless).
        solver: the solver that took it (its stepper and discretization hold the state).
    """

    step: int
    T: float
    h: float
    solver: Any


class SolverCallback:
    """Base class of the solvers' callbacks; every method does nothing unless overridden."""

    def on_step(self, info: StepInfo) -> None:
        """After an accepted step (rejected attempts never reach it)."""

    def on_output(self, k: int, T: float, state: RodState) -> None:
        """Before output ``k`` at dimensionless time ``T`` is yielded."""


class Callbacks:
    """The callbacks of one solver, called in order."""

    def __init__(self, callbacks: Iterable[SolverCallback] | None = None):
        self.items: Sequence[SolverCallback] = tuple(callbacks or ())
        for cb in self.items:
            if not isinstance(cb, SolverCallback):
                raise TypeError(
                    f"callbacks: {cb!r} is not a fem.callbacks.SolverCallback "
                    "(subclass it and override on_step / on_output)"
                )

    def step(self, step: int, T: float, h: float, solver: Any) -> None:
        """Tell every callback about an accepted step."""
        if self.items:
            info = StepInfo(step, T, h, solver)
            for cb in self.items:
                cb.on_step(info)

    def output(self, k: int, T: float, state: RodState) -> None:
        """Tell every callback about an output."""
        for cb in self.items:
            cb.on_output(k, T, state)
