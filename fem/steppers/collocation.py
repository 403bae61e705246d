"""Radau IIA collocation: the tableau and the stage formulas, for numpy arrays and UFL alike.

The s-stage Radau IIA method collocates at the right Radau points c_1 < ... < c_s = 1 of the
step (order 2s - 1 for ODEs, stiffly accurate and L-stable). For the second-order system of the
rod the stage velocities and accelerations follow from the stage positions with W = A^-1::

    V_i = sum_j W_ij (R_j - r_n) / h,    A_i = sum_j W_ij (V_j - v_n) / h.

:func:`stage_derivative` is that sum, the one formula of ``fem.steppers.radau`` (in its forms,
with the weights W_ij / h as ``fem.Constant``, and in its commit, on arrays) and of
:func:`step_linear`, the method on a linear oscillator (the tests' analytic check).
Plain numpy: importing it needs no DOLFINx.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


def radau_tableau(stages: int) -> tuple[np.ndarray, np.ndarray]:
    """(c, A) of the s-stage Radau IIA method (order 2s - 1, stiffly accurate: c_s = 1).

    c: the roots of P_s(2x - 1) - P_{s-1}(2x - 1) (Legendre polynomials, Radau right points);
    A_ij = int_0^{c_i} l_j, l_j the Lagrange polynomials on c.
    """
    from numpy.polynomial import legendre as L

    if stages == 1:
        return np.array([1.0]), np.array([[1.0]])
    ps = L.Legendre.basis(stages) - L.Legendre.basis(stages - 1)
    c = np.sort(np.real(ps.roots()) + 1.0) / 2.0
    c[-1] = 1.0
    A = np.zeros((stages, stages))
    for j in range(stages):
        others = np.delete(c, j)
        lj = np.polynomial.Polynomial.fromroots(others) / np.prod(c[j] - others)
        Lj = lj.integ()
        A[:, j] = Lj(c) - Lj(0.0)
    return c, A


def stage_derivative(weights: Any, X: Sequence | np.ndarray, x0: Any) -> Any:
    """sum_j weights_j (X_j - x0): a stage's derivative from the stage values X (one row of W)."""
    return sum(weights[j] * (X[j] - x0) for j in range(len(X)))


def step_linear(
    stages: int,
    h: float,
    m: float,
    c: float,
    k: float,
    f: Callable[[float], float],
    t_n: float,
    r_n: float,
    v_n: float,
) -> tuple[float, float]:
    """One Radau IIA step of m r'' + c r' + k r = f(t) from (r_n, v_n) at t_n: (r, v) at t_n + h.

    Every stage satisfies the equation at its own time t_n + c_i h; the stage equations are
    linear in the stage positions, solved from their values at the unit vectors.
    """
    nodes, A = radau_tableau(stages)
    W = np.linalg.inv(A)

    def stage_residuals(R):
        V = [stage_derivative(W[i], R, r_n) / h for i in range(stages)]
        Acc = [stage_derivative(W[i], V, v_n) / h for i in range(stages)]
        return np.array(
            [m * Acc[i] + c * V[i] + k * R[i] - f(t_n + nodes[i] * h) for i in range(stages)]
        )

    r0 = stage_residuals(np.zeros(stages))
    M = np.array([stage_residuals(e) - r0 for e in np.eye(stages)]).T
    R = np.linalg.solve(M, -r0)
    return float(R[-1]), float(stage_derivative(W[-1], R, r_n) / h)
