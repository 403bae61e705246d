"""The rotating-frame energy of an arch held at constant angular velocity, in each discretization.

At constant Omega (C constant, E = 0) the rod in the rotating frame is conservative but for its
damping (``fem.barrier``). :func:`hold_problem` freezes a problem's loads so; :func:`reflect`
is the mirror symmetry Y -> -Y of the held arch; :class:`FEEnergy` and :class:`MoLEnergy` give
H = K + U + V of a state of each discretization: the FE's is the exact quadrature of its P_k
functions, the MoL's the energy its semi-discrete equations conserve (the trapezium-rule
kernels of ``fem.mol``), so each run is measured by its own discretization's energy.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fem.problem import RodProblem, RodState

__all__ = ["FEEnergy", "MoLEnergy", "hold_problem", "reflect"]


def hold_problem(problem: RodProblem, C: float) -> RodProblem:
    """The problem with its loads frozen at C, E = 0 (Omega t* = (delta C)^(1/2))."""
    w = math.sqrt(max(problem.delta * C, 0.0))
    return replace(
        problem,
        centrifugal_number=lambda T: C,
        euler_number=lambda T: 0.0,
        omega_tstar=lambda T: w,
        breakpoints=(),
    )


def reflect(state: RodState) -> RodState:
    """The mirror image Y -> -Y, theta -> -theta (velocities and N_Y likewise)."""
    extra = {k: v for k, v in state.extra.items() if k not in ("velocity_Y", "theta_T")}
    if "velocity_Y" in state.extra:
        extra["velocity_Y"] = -np.asarray(state.extra["velocity_Y"])
    if "theta_T" in state.extra:
        extra["theta_T"] = -np.asarray(state.extra["theta_T"])
    return replace(
        state,
        Y=-np.asarray(state.Y),
        theta=-np.asarray(state.theta),
        NY=None if state.NY is None else -np.asarray(state.NY),
        extra=extra,
    )


# the unloaded elastica's first modes, as guesses: (theta(S), N_X, N_Y) for amplitude a
_K2 = 8.986818916  # 2 x the first root of tan x = x: mode 2 (antisymmetric) of the column


class FEEnergy:
    """K, U and V of an FE state (mixed P_k - P_k - DG_{k-1}), from its nodal values.

    The FE positions, angle and velocity are P_k functions, so their nodal values (a
    :class:`fem.problem.RodState` of the FE solver: S, X, Y, theta and ``extra`` velocity_X,
    velocity_Y on the sorted P_k nodes) determine them; the integrals are Gauss quadratures of
    the degree of the FE forms (exact for a uniform section), i.e. the FE's own discrete energy.

    Args:
        problem: the dimensionless problem (delta and the section profiles are used).
        elements: uniform cells.
        degree: k.
        C: the centrifugal number of the hold.
    """

    def __init__(self, problem: RodProblem, elements: int, degree: int = 2, C: float = 0.0):
        self.problem = problem
        self.elements, self.degree, self.C = int(elements), int(degree), float(C)
        self.delta = float(problem.delta)
        self._ops: tuple | None = None
        self._inner: dict[int, tuple] = {}

    def _operators(self, S: np.ndarray):
        """(Q, D, w m, w b, kappa0): nodal values -> values / S-derivatives at the Gauss points.

        Built at the first state (its nodes fix the cell's Lagrange basis: DOLFINx's node
        positions, whatever the variant); every later state must have as many nodes.
        """
        k, n = self.degree, self.elements
        if S.size != k * n + 1:
            raise ValueError(f"state has {S.size} nodes; {n} P{k} cells have {k * n + 1}")
        if self._ops is None:
            h = 1.0 / n
            xg, wg = np.polynomial.legendre.leggauss((3 * k + 1) // 2 + 1)  # the forms' 3k + 1
            loc = (S[: k + 1] - S[0]) / h * 2.0 - 1.0  # the cell's nodes on [-1, 1]
            coef = np.linalg.inv(np.vander(loc, k + 1, increasing=True))
            xp = np.vander(xg, k + 1, increasing=True)
            dxp = np.zeros_like(xp)
            dxp[:, 1:] = xp[:, :-1] * np.arange(1, k + 1)
            phi, dphi = xp @ coef, dxp @ coef * (2.0 / h)  # (gauss, basis)
            ng = xg.size
            Q = np.zeros((n * ng, S.size))
            D = np.zeros_like(Q)
            for c in range(n):
                Q[c * ng : (c + 1) * ng, c * k : c * k + k + 1] = phi
                D[c * ng : (c + 1) * ng, c * k : c * k + k + 1] = dphi
            Sq = (S[:-1:k][:, None] + (xg[None, :] + 1.0) * 0.5 * h).ravel()
            w = np.tile(wg * 0.5 * h, n)
            p = self.problem

            def at(f):
                return np.broadcast_to(np.asarray(f(Sq), float), Sq.shape)

            self._ops = (Q, D, w * at(p.mass), w * at(p.stiffness), at(p.kappa0), w)
        return self._ops

    def bending(self, state: RodState) -> float:
        """U = 1/2 int b (theta' - kappa0)^2."""
        _, D, _, wb, k0, _ = self._operators(np.asarray(state.S))
        return float(0.5 * np.sum(wb * (D @ state.theta - k0) ** 2))

    def centrifugal(self, state: RodState) -> float:
        """V = -C int m [(1 - delta) X + delta (X^2 + Y^2) / 2]."""
        Q, _, wm, _, _, _ = self._operators(np.asarray(state.S))
        X, Y = Q @ state.X, Q @ state.Y
        d = self.delta
        return float(-self.C * np.sum(wm * ((1.0 - d) * X + 0.5 * d * (X * X + Y * Y))))

    def potential(self, state: RodState) -> float:
        """Pi = U + V."""
        return self.bending(state) + self.centrifugal(state)

    def kinetic(self, state: RodState) -> float:
        """K = 1/2 int m |r_T|^2 (from ``extra`` velocity_X, velocity_Y; 0 without them)."""
        if "velocity_X" not in state.extra:
            return 0.0
        Q, _, wm, _, _, _ = self._operators(np.asarray(state.S))
        vx, vy = Q @ state.extra["velocity_X"], Q @ state.extra["velocity_Y"]
        return float(0.5 * np.sum(wm * (vx * vx + vy * vy)))

    def total(self, state: RodState) -> float:
        """H = K + U + V."""
        return sum(self.parts(state))

    def parts(self, state: RodState) -> tuple[float, float, float]:
        """(K, U, V) at once (one product per operator: what a step's observer calls)."""
        Q, D, wm, wb, k0, _ = self._operators(np.asarray(state.S))
        ex = state.extra
        if "velocity_X" in ex:
            X, Y, vx, vy = (
                Q @ np.column_stack((state.X, state.Y, ex["velocity_X"], ex["velocity_Y"]))
            ).T
            K = 0.5 * float(wm @ (vx * vx + vy * vy))
        else:
            X, Y = (Q @ np.column_stack((state.X, state.Y))).T
            K = 0.0
        d = self.delta
        U = 0.5 * float(wb @ (D @ state.theta - k0) ** 2)
        V = -self.C * float(wm @ ((1.0 - d) * X + 0.5 * d * (X * X + Y * Y)))
        return K, U, V

    def inner(self, state: RodState, weights: np.ndarray) -> float:
        """The integral of w Y dS, w the P_k function of the nodal values ``weights``."""
        key = id(weights)
        a = self._inner.get(key)
        if a is None or a[0] is not weights:
            Q, _, _, _, _, w = self._operators(np.asarray(state.S))
            a = self._inner[key] = (weights, Q.T @ (w * (Q @ np.asarray(weights, float))))
        return float(a[1] @ state.Y)


class MoLEnergy:
    """K, U and V of a MoL state: the energy the MoL's semi-discrete equations conserve.

    With the trapezium weights qw and M(S) = int_0^S m of ``fem.mol`` (theta on the N + 1 nodes,
    mean natural curvature kbar per cell, b at the half nodes)::

        U = 1/2 sum_k b_{k+1/2} h ((theta_{k+1} - theta_k) / h - kbar_k)^2,
        V = -C (1 - delta / 2) M(1) + C sum_j qw_j M_j cos theta_j
            - (C delta / 2) sum_ij qw_i qw_j M(min(S_i, S_j)) cos(theta_i - theta_j),
        K = 1/2 sum_ij qw_i qw_j M(min(S_i, S_j)) cos(theta_i - theta_j) theta_T,i theta_T,j.

    The MoL's equations are (1 / qw_i) times the Lagrange equations of K - U - V with the
    constraint multipliers P, Q (its kernel terms are dK/d..., its static residual is
    (1 / h) dPi / dtheta_i): ``tests/test_barrier.py`` checks the gradient. V is the
    continuous -C int m [(1 - delta) X + delta (X^2 + Y^2) / 2] with X = 1 - int_S^1 cos theta,
    Y = -int_S^1 sin theta, so FE and MoL energies compare directly.

    Args:
        problem: the dimensionless problem.
        elements: N.
        C: the centrifugal number of the hold.
    """

    def __init__(self, problem: RodProblem, elements: int, C: float = 0.0):
        self.problem = problem
        self.N = N = int(elements)
        self.C = float(C)
        self.delta = float(problem.delta)
        self.h = h = 1.0 / N
        self.S = S = np.linspace(0.0, 1.0, N + 1)
        qw = np.full(N + 1, h)
        qw[0] = qw[-1] = 0.5 * h
        self.qw = qw
        self.M = np.asarray(problem.mass.integral(S), dtype=float)
        self.bh = np.asarray(problem.stiffness(0.5 * (S[1:] + S[:-1])), dtype=float)
        self.bh = np.broadcast_to(self.bh, (N,))
        self.kbar = np.diff(np.asarray(problem.kappa0.integral(S), dtype=float)) / h

    def _kprod(self, u: np.ndarray) -> np.ndarray:
        """sum_j M(min(S_i, S_j)) qw_j u_j for every node i (O(N), as ``fem.mol``)."""
        qu = self.qw * u
        return np.cumsum(self.M * qu) + self.M * (qu.sum() - np.cumsum(qu))

    def _quad(self, a: np.ndarray, b: np.ndarray) -> float:
        """sum_ij qw_i qw_j M(min) a_i b_j."""
        return float(np.sum(self.qw * a * self._kprod(b)))

    def _theta(self, state: RodState) -> np.ndarray:
        th = np.asarray(state.theta, float)
        if th.size != self.N + 1:
            raise ValueError(f"state has {th.size} nodes; the MoL at N = {self.N} has {self.N + 1}")
        return th

    def bending(self, state: RodState) -> float:
        """U (module docstring of the class)."""
        th = self._theta(state)
        return float(0.5 * np.sum(self.bh * self.h * (np.diff(th) / self.h - self.kbar) ** 2))

    def centrifugal(self, state: RodState) -> float:
        """V (class docstring)."""
        th = self._theta(state)
        c, s = np.cos(th), np.sin(th)
        d, C = self.delta, self.C
        pair = self._quad(c, c) + self._quad(s, s)
        return float(
            -C * (1.0 - 0.5 * d) * self.M[-1]
            + C * np.sum(self.qw * self.M * c)
            - 0.5 * C * d * pair
        )

    def potential(self, state: RodState) -> float:
        """Pi = U + V."""
        return self.bending(state) + self.centrifugal(state)

    def kinetic(self, state: RodState) -> float:
        """K (class docstring; from ``extra["theta_T"]``, 0 without it)."""
        v = state.extra.get("theta_T")
        if v is None:
            return 0.0
        th = self._theta(state)
        c, s = np.cos(th) * v, np.sin(th) * v
        return 0.5 * (self._quad(c, c) + self._quad(s, s))

    def total(self, state: RodState) -> float:
        """H = K + U + V."""
        return sum(self.parts(state))

    def parts(self, state: RodState) -> tuple[float, float, float]:
        """(K, U, V)."""
        return self.kinetic(state), self.bending(state), self.centrifugal(state)

    def inner(self, state: RodState, weights: np.ndarray) -> float:
        """sum_j qw_j w_j Y_j (the trapezium rule of int w Y dS)."""
        return float(np.sum(self.qw * np.asarray(weights, float) * np.asarray(state.Y, float)))
