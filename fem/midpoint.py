"""Ym alone: the midpoint's deflection at many output times, from the steps' dense output.

A companion run of the error estimate needs only Ym(t) at the run's output times, not a
:class:`fem.problem.RodState` per output (its nodal forces and curvature, an SI row). So
:func:`midpoint_deflections` runs the solver's own time loop with two outputs (the start and
the end: outputs never cut a step, so the steps are those of the full run), records after each
accepted step the dense output of the two position dofs around S = 1/2 as a polynomial in the
step (``fem.steppers.base.Stepper.step_polynomial``: generalized-alpha's cubic Hermite,
Radau IIA's collocation polynomial), and evaluates them at every output time at once. The
values are those of the full outputs to round-off (``tests/test_dense_output.py``).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from fem.callbacks import Callbacks, SolverCallback, StepInfo


def midpoint_weights(disc) -> tuple[np.ndarray, np.ndarray]:
    """(indices into the position dofs, weights): Ym = y(S = 1/2) as ``RodState`` reads it.

    ``np.interp(0.5, S, Y)`` over the sorted position nodes: the two nodes around S = 1/2
    (S = 1/2 itself is a node of every P2 mesh, weight 1 and 0).
    """
    xr = disc.V_r.tabulate_dof_coordinates()[:, 0]
    S = xr[disc.order_r]
    i = int(np.clip(np.searchsorted(S, 0.5, side="right") - 1, 0, S.size - 2))
    w = (0.5 - S[i]) / (S[i + 1] - S[i])
    nodes = disc.order_r[[i, i + 1]]
    return 2 * nodes.astype(np.int64) + 1, np.array([1.0 - w, w])  # (Y of the blocked (X, Y))


class StepPolynomials(SolverCallback):
    """Records Ym's polynomial over every accepted step; :meth:`at` evaluates them."""

    def __init__(self, dofs: np.ndarray, weights: np.ndarray):
        self.dofs, self.weights = dofs, weights
        self.starts: list[float] = []
        self.lengths: list[float] = []
        self.coefficients: list[np.ndarray] = []

    def on_step(self, info: StepInfo) -> None:
        """Record the step's polynomial of Ym."""
        t0, h, c = info.solver.stepper.step_polynomial(self.dofs)
        self.starts.append(t0)
        self.lengths.append(h)
        self.coefficients.append(c @ self.weights)

    def at(self, T: np.ndarray) -> np.ndarray:
        """Ym at the dimensionless times T, each in the latest step starting at or before it."""
        starts = np.asarray(self.starts)
        j = np.clip(np.searchsorted(starts, T, side="right") - 1, 0, starts.size - 1)
        x = (T - starts[j]) / np.asarray(self.lengths)[j]
        coef = np.asarray(self.coefficients)[j]  # (times, degree + 1), lowest first
        y = coef[:, -1].copy()
        for k in range(coef.shape[1] - 2, -1, -1):
            y = y * x + coef[:, k]
        return y


def midpoint_deflections(
    solver,
    output_times: Iterable[float],
    time_step: float | None = None,
    callbacks: Iterable[SolverCallback] = (),
) -> np.ndarray:
    """Ym at the dimensionless ``output_times`` of a run of ``solver`` (a ``fem.fe.FESolver``).

    Args:
        solver: the FE solver; its time step and callbacks are restored on return.
        output_times: ascending dimensionless times, the first 0.
        time_step: the run's step (dimensionless; default the solver's own).
        callbacks: called after every step, with the solver's own (e.g. a stop request's,
            which raises to end the run).

    A solver without a dynamic stepper (quasi-static) gives its full outputs' Ym instead.
    """
    T = np.asarray(list(output_times), float)
    stepper = getattr(solver, "stepper", None)
    if stepper is None or T.size < 2:
        return np.array([s.midpoint_deflection() for _, _, s in solver.solve(T)])
    rec = StepPolynomials(*midpoint_weights(solver.disc))
    keep = solver.time_step, solver.callbacks
    if time_step is not None:
        solver.time_step = float(time_step)
    solver.callbacks = Callbacks((*keep[1].items, *callbacks, rec))
    try:
        y0 = None
        for k, _, state in solver.solve([float(T[0]), float(T[-1])]):
            if k == 0:
                y0 = state.midpoint_deflection()
    finally:
        solver.time_step, solver.callbacks = keep
    y = rec.at(T)
    y[T <= T[0]] = y0  # (the start: the rest state, or the consistent start's)
    return y
