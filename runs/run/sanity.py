"""No NaN, Inf or absurd state reaches an output file: it ends the run as a solver failure.

A tolerance so loose that the integrator returns nonsense (the MoL at atol = 1e308, say) must
not be written as a result: every output is checked for finite
values, for points within reach of the clamp and for internal forces below a bound set by
the loads.
"""

from __future__ import annotations

import math

import numpy as np

from fem.problem import RodState, SolverError

REACH_SLACK = 1e-2
"""An inextensible rod of length 1 clamped at (1, 0) has every point within distance 1 of the
clamp; a state further out than 1 + REACH_SLACK (dimensionless) is not a solution."""

FORCE_FACTOR = 1e4
"""|N| (dimensionless, N L^2 / B) beyond FORCE_FACTOR (10 + C (1 + delta) + |E| (1 + delta))
is refused as absurd. The internal force is the integral of the loads along the rod (at most
~C (1 + delta) centrifugal, ~|E| (1 + delta) Euler) plus elastic and inertial forces of
order ten; 1e4 leaves room for snap-through transients (a resolved arrest of the shipped arch
peaks far below the bound, ``tests/test_limits.py``)."""


def force_bound(g, prog, t):
    """The force beyond which a state is absurd at time t [s] (see :data:`FORCE_FACTOR`).

    ``t`` a float gives a float; an array of times (a run's outputs, computed once) an array.
    """
    C = np.abs(g.centrifugal_number(prog.omega(t)))
    E = np.abs(g.euler_number(prog.domega(t)))
    bound = FORCE_FACTOR * (10.0 + (C + E) * (1.0 + g.delta))
    return float(bound) if np.ndim(bound) == 0 else bound


FIELDS = ("X", "Y", "theta", "NX", "NY", "kappa")
"""The RodState arrays :func:`check_finite` checks (those the solver has)."""


def check_finite(state: RodState, k: int, T: float, force_bound: float = math.inf) -> None:
    """No NaN, Inf or absurd state reaches an output file: it ends the run as a solver failure.

    Absurd: a point further from the clamp than the rod is long (:data:`REACH_SLACK`), or an
    internal force beyond ``force_bound``.
    """
    fields = [(n, np.asarray(v)) for n in FIELDS if (v := getattr(state, n)) is not None]
    # (a NaN or Inf anywhere makes the sum non-finite: one test per field instead of a scan;
    # only then, or when finite values overflow the sum, is each field scanned)
    with np.errstate(over="ignore", invalid="ignore"):  # (an absurd state is refused below)
        total = sum(float(v.sum()) for _, v in fields)
    if not math.isfinite(total):
        for name, v in fields:
            if not np.isfinite(v).all():
                raise SolverError(
                    "non-finite state", step=k, T=T, reason=f"NaN/Inf in {name} at output {k}"
                )
    reach = float(np.hypot(np.asarray(state.X) - 1.0, np.asarray(state.Y)).max())
    if reach > 1.0 + REACH_SLACK:
        raise SolverError(
            "absurd state",
            step=k,
            T=T,
            reason=f"a point lies {reach:.6g} rod lengths from the clamp (at most 1) at output {k}",
        )
    if state.NX is not None and state.NY is not None:
        n = float(np.hypot(state.NX, state.NY).max())
        if n > force_bound:
            raise SolverError(
                "absurd state",
                step=k,
                T=T,
                reason=f"internal force {n:.3g} (N L^2/B) beyond {force_bound:.3g} at output {k}",
            )
