"""Dimensionless rod problems of the FE tests: constant loads, or a smooth ramp of C."""

from __future__ import annotations

import math

import numpy as np

from fem.problem import RodProblem


def smooth(u):
    """The smootherstep S2(u) = 6u^5 - 15u^4 + 10u^3, clamped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def dsmooth(u):
    """Its derivative (0 outside (0, 1))."""
    u = np.asarray(u, dtype=float)
    return np.where((u > 0) & (u < 1), 30.0 * u**2 * (1.0 - u) ** 2, 0.0)


def problem(support="cantilever", C=0.0, E=0.0, delta=0.1, ups=0.5, w=None, duration=2.0, **kw):
    """Constant loads (as callables); w defaults to the consistent sqrt(delta C)."""
    wv = math.sqrt(delta * C) if w is None else w
    return RodProblem(
        support=support,
        delta=delta,
        damping_number=ups,
        centrifugal_number=lambda T: C,
        euler_number=lambda T: E,
        omega_tstar=lambda T: wv,
        duration=duration,
        **kw,
    )


def ramp_problem(
    Cmax=12.0, Tr=1.0, delta=0.1, ups=0.5, Ek=0.3, duration=2.0, support="cantilever", **kw
):
    """C ramps smoothly (smootherstep) from 0 to Cmax over [0, Tr], E = Ek Cmax S2'(T/Tr)."""
    return RodProblem(
        support=support,
        delta=delta,
        damping_number=ups,
        centrifugal_number=lambda T: Cmax * float(smooth(T / Tr)),
        euler_number=lambda T: Ek * Cmax * float(dsmooth(T / Tr)),
        omega_tstar=lambda T: math.sqrt(delta * Cmax * float(smooth(T / Tr))),
        duration=duration,
        breakpoints=(Tr,),
        **kw,
    )
