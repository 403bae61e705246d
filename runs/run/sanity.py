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


def force_bound(g, prog, t: float) -> float:
    """The force beyond which a state is absurd at time t (see :data:`FORCE_FACTOR`)."""
    C = abs(float(g.centrifugal_number(prog.omega(t))))
    E = abs(float(g.euler_number(prog.domega(t))))
    return FORCE_FACTOR * (10.0 + (C + E) * (1.0 + g.delta))


def check_finite(state: RodState, k: int, T: float, force_bound: float = math.inf) -> None:
    """No NaN, Inf or absurd state reaches an output file: it ends the run as a solver failure.

    Absurd: a point further from the clamp than the rod is long (:data:`REACH_SLACK`), or an
    internal force beyond ``force_bound``.
    """
    for name in ("X", "Y", "theta", "NX", "NY", "kappa"):
        v = getattr(state, name)
        if v is not None and not np.all(np.isfinite(v)):
            raise SolverError(
                "non-finite state", step=k, T=T, reason=f"NaN/Inf in {name} at output {k}"
            )
    reach = float(np.max(np.hypot(np.asarray(state.X) - 1.0, np.asarray(state.Y))))
    if reach > 1.0 + REACH_SLACK:
        raise SolverError(
            "absurd state",
            step=k,
            T=T,
            reason=f"a point lies {reach:.6g} rod lengths from the clamp (at most 1) at output {k}",
        )
    if state.NX is not None and state.NY is not None:
        n = float(np.max(np.hypot(state.NX, state.NY)))
        if n > force_bound:
            raise SolverError(
                "absurd state",
                step=k,
                T=T,
                reason=f"internal force {n:.3g} (N L^2/B) beyond {force_bound:.3g} at output {k}",
            )
