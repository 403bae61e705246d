"""The FE solver's dynamic time loop: fixed or adaptive steps between stops, and its state.

Steps land on the problem's breakpoints and the end (:func:`stops`); outputs between step ends
are interpolated, so they cut no step. Between two stops :class:`FixedSteps` cuts the interval
into equal steps of at most ``time_step`` (a step whose SNES solve fails is retried as two half
steps), :class:`AdaptiveSteps` controls the local error per step. Each keeps its position in
a frozen dataclass (:class:`FixedLoop`, ``fem.steppers.control.ControllerState``) that the
solver's checkpoint holds, so a resumed run takes exactly the steps of the uninterrupted one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from fem.problem import SolverError
from fem.steppers.control import ControllerState, LocalError, StepController

Pending = tuple[tuple[float, float, int], ...]
"""(h, T_new, depth) of the (half) steps still to take, in order."""


@dataclass(frozen=True)
class OutputMark:
    """The run's position after an output (the checkpoint's k, T, T_step, step).

    Attributes:
        k, T: the output's index and time.
        T_step: the end of the step the solver state is at (later than T if the output was
            interpolated; None in quasi-static runs).
        step: the steps taken so far (None in quasi-static runs).
    """

    k: int
    T: float
    T_step: float | None = None
    step: int | None = None

    def fields(self) -> dict[str, Any]:
        """The checkpoint entries."""
        out: dict[str, Any] = {"k": self.k, "T": self.T}
        if self.T_step is not None:
            out["T_step"] = self.T_step
        if self.step is not None:
            out["step"] = self.step
        return out


@dataclass(frozen=True)
class FixedLoop:
    """Where the fixed-step loop is within the interval between two stops.

    Attributes:
        stop, seg: the interval's end and start.
        i: the regular steps begun.
        pending: the (half) steps still to take of the current regular step.
    """

    stop: float
    seg: float
    i: int = 0
    pending: Pending = ()

    def checkpoint(self) -> dict[str, Any]:
        """The checkpoint entries."""
        return dict(
            loop_stop=self.stop,
            loop_seg=self.seg,
            loop_i=self.i,
            loop_pending=np.array(self.pending, float).reshape(-1, 3),
        )

    @staticmethod
    def from_checkpoint(ck: dict) -> FixedLoop | None:
        """The loop of a checkpoint (None: taken outside a fixed-step interval)."""
        if "loop_stop" not in ck:
            return None
        pending = tuple(
            (float(h), float(t), int(d))
            for h, t, d in np.asarray(ck["loop_pending"]).reshape(-1, 3)
        )
        return FixedLoop(float(ck["loop_stop"]), float(ck["loop_seg"]), int(ck["loop_i"]), pending)


def stops(breakpoints, end: float) -> list[float]:
    """Where steps must land: the breakpoints in (0, end), and the end.

    Output times are not among them: outputs between step ends are interpolated (dense
    output), so the output cadence never shortens a step.
    """
    tol = 1e-12 * max(1.0, end)
    merged: list[float] = []
    for p in sorted({b for b in breakpoints if 0.0 < b < end} | {end}):
        if p <= tol or (merged and p - merged[-1] <= tol):
            continue
        merged.append(p)
    return merged


class StepTaker(Protocol):
    """What the loops need of the solver: its stepper, statistics and one step."""

    stepper: Any
    stats: dict
    time_step: float
    max_step_halvings: int

    def _attempt(self, h: float, T_new: float, step: int) -> None: ...

    def _accepted(self, h: float, T_new: float, step: int) -> None: ...


class FixedSteps:
    """Equal steps of at most ``time_step`` between stops, halved where a solve fails."""

    def __init__(self, solver: StepTaker):
        self.solver = solver
        self.loop: FixedLoop | None = None

    def budget(self, breakpoints, end: float, T: float, step: int) -> int:
        """The steps a run at T (after ``step`` steps) needs to reach ``end``."""
        need = step
        for stop in stops(breakpoints, end):
            if stop > T * (1.0 + 1e-12):
                need += max(1, math.ceil((stop - T) / self.solver.time_step - 1e-9))
                T = stop
        return need

    def check_budget(self, breakpoints, end: float, T: float, step: int, limits) -> None:
        """Refuse, before the first step, a run that needs more than ``limits.max_steps``."""
        need = self.budget(breakpoints, end, T, step)
        if limits.max_steps is not None and need > limits.max_steps:
            raise SolverError(
                f"the run needs {need} steps of {self.solver.time_step:.3g} t*, more "
                f"than discretization.max_steps = {limits.max_steps}",
                step=step,
                T=T,
                reason="MAX_STEPS",
            )

    def run(self, stop: float, T: float, step: int) -> Iterator[tuple[float, int]]:
        """Steps from T to ``stop``; yields (T, step) after every accepted (sub)step.

        The interval from the previous stop to ``stop`` is cut into n equal steps. A step
        whose SNES solve fails is retried as two half steps, recursively
        (``max_step_halvings`` levels).
        """
        s = self.solver
        if self.loop is None or self.loop.stop != stop:
            self.loop = FixedLoop(stop, T)
        seg = self.loop.seg
        n = max(1, math.ceil((stop - seg) / s.time_step - 1e-9))
        h = (stop - seg) / n
        while self.loop.i < n or self.loop.pending:
            lp = self.loop
            if not lp.pending:
                i = lp.i + 1
                lp = self.loop = replace(
                    lp, i=i, pending=((h, stop if i == n else seg + i * h, 0),)
                )
                step += 1
            hh, T_new, depth = lp.pending[0]
            saved = s.stepper.save()
            try:
                s._attempt(hh, T_new, step)
            except SolverError:
                if depth >= s.max_step_halvings:
                    raise
                s.stepper.restore(saved)
                s.stats["step_halvings"] += 1
                halves = ((0.5 * hh, T_new - 0.5 * hh, depth + 1), (0.5 * hh, T_new, depth + 1))
                self.loop = replace(lp, pending=halves + lp.pending[1:])
                continue
            self.loop = replace(lp, pending=lp.pending[1:])
            s._accepted(hh, T_new, step)
            yield T_new, step


@dataclass(frozen=True)
class StepLimits:
    """The adaptive steps' limits and budget.

    Attributes:
        min_step, max_step: dimensionless step limits (None: 1e-10 max(1, T_end) and none).
        max_steps: the step budget (None: unlimited).
        tolerance: the local error per step allowed (absolute and relative).
    """

    min_step: float | None
    max_step: float | None
    max_steps: int | None
    tolerance: float

    @staticmethod
    def checked(min_step, max_step, max_steps, tolerance: float) -> StepLimits:
        """The limits, each checked (ValueError names the argument and its value)."""
        if max_steps is not None and not (int(max_steps) >= 1):
            raise ValueError(f"max_steps: {max_steps!r} must be a positive integer")
        lo = None if min_step is None else float(min_step)
        hi = None if max_step is None else float(max_step)
        if lo is not None and not lo > 0:
            raise ValueError(f"min_step: {min_step!r} must be positive")
        if hi is not None and not hi > 0:
            raise ValueError(f"max_step: {max_step!r} must be positive")
        if lo is not None and hi is not None and lo > hi:
            raise ValueError("min_step must not exceed max_step")
        return StepLimits(lo, hi, None if max_steps is None else int(max_steps), tolerance)


class AdaptiveSteps:
    """Steps by local error control between stops (``fem.steppers.control``)."""

    def __init__(
        self,
        solver: StepTaker,
        limits: StepLimits,
        controller: StepController,
        error_norm: Callable[[Any, LocalError, float], float],
    ):
        self.solver = solver
        self.limits = limits
        self.controller = controller
        self.error_norm = error_norm
        self.state = ControllerState()

    def run(self, stop: float, T: float, step: int, end: float) -> Iterator[tuple[float, int]]:
        """Steps from T to ``stop`` (landing on it exactly); yields (T, step) per step."""
        lim, ctl = self.limits, self.controller
        h_min = lim.min_step if lim.min_step is not None else 1e-10 * max(1.0, end)
        h_max = lim.max_step if lim.max_step is not None else math.inf
        self.state = ctl.first_state(self.solver.time_step, h_max, self.state)
        while T < stop:
            h, T_new = ctl.propose(self.state, T, stop, h_min, h_max)
            step += 1
            if lim.max_steps is not None and step > lim.max_steps:
                raise SolverError(
                    f"adaptive stepping spent discretization.max_steps = {lim.max_steps} "
                    f"steps (last step {self.state.h_accepted or h:.3g} t*)",
                    step=step,
                    T=T,
                    reason="MAX_STEPS",
                )
            h, T_new, fac = self._step(h, T, T_new, step, h_min)
            self.solver._accepted(h, T_new, step)
            self.state = ctl.accepted(self.state, h, fac, T_new, stop)
            T = T_new
            yield T, step

    def _step(self, h: float, T: float, T_new: float, step: int, h_min: float):
        """One accepted step from T, retried shorter as needed: (h, T_new, its factor)."""
        s, ctl, st = self.solver, self.controller, self.state
        saved = s.stepper.save()
        cuts, grow_ok = 0, st.grow_ok
        while True:
            if st.h_accepted is not None and h != st.h_accepted:
                s.stepper.change_step(h, st.h_accepted)
            try:
                s._attempt(h, T_new, step)
            except SolverError:
                s.stepper.restore(saved)
                s.stats["rejected_snes"] += 1
                cuts += 1
                if cuts > s.max_step_halvings or ctl.snes_cut * h < h_min:
                    raise
                h *= ctl.snes_cut
                T_new = T + h
                grow_ok = False
                continue
            err = self.error_norm(s.stepper, s.stepper.local_error(h, saved), self.limits.tolerance)
            fac = ctl.factor(err, grow_ok)
            if err <= 1.0 or h <= h_min * (1.0 + 1e-12):
                if err > 1.0:
                    s.stepper.restore(saved)
                    raise SolverError(
                        "adaptive step: local error above tolerance at the minimal step",
                        step=step,
                        T=T_new,
                        reason=f"ERROR_NORM_{err:.3g}",
                    )
                return h, T_new, fac
            s.stepper.restore(saved)
            s.stats["rejected_error"] += 1
            h = max(h * fac, h_min)
            T_new = T + h
            grow_ok = False
