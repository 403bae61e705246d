"""Generalized-alpha: its parameters and update formulas, for numpy arrays and UFL alike.

Convention. Chung and Hulbert's parameters, in which alpha_m and alpha_f weight the *old*
values (PETSc's TSALPHA2 uses the Jansen-Whiting-Hulbert convention, whose alpha_m, alpha_f
weight the new ones: alpha^PETSc = 1 - alpha^CH)::

    alpha_m = (2 rho_inf - 1) / (rho_inf + 1),   alpha_f = rho_inf / (rho_inf + 1),
    gamma = 1/2 + alpha_f - alpha_m,             beta = (gamma + 1/2)^2 / 4.

Newmark's updates make the new acceleration and velocity affine in the new position r::

    a_{n+1} = (r - r_n - h v_n - h^2 (1/2 - beta) a_n) / (beta h^2) = c_b r + a_hist,
    v_{n+1} = v_n + h ((1 - gamma) a_n + gamma a_{n+1})             = c_g r + v_hist,

c_b = 1 / (beta h^2), c_g = gamma / (beta h). The one-leg ("generalized midpoint") placement,
gyrorod's default, evaluates the force balance at the alpha_f-weighted state and the
alpha_m-weighted acceleration (:meth:`Scheme.at_alpha_f`, :meth:`Scheme.at_alpha_m`), the loads
at t_{n+1-alpha_f}. Every formula is plain arithmetic on its arguments, so the same method gives
the UFL expression the stepper's forms are built from (``fem.Constant`` and ``fem.Function``
arguments) and the numbers its commit and the oscillator tests compute (arrays, floats).

:class:`EndpointScheme` adds the endpoint placement (Arnold and Bruls, Multibody Syst. Dyn. 18,
2007): every equation at t_{n+1} with the true acceleration rdd_{n+1}, the alpha weights in an
auxiliary acceleration a. For a linear system both placements have the same amplification
matrix (spectral radius rho_inf as omega h -> infinity, second order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Scheme:
    """Generalized-alpha parameters from rho_inf in [0, 1] and the one-leg update formulas."""

    rho_inf: float = 0.8

    def __post_init__(self) -> None:
        if not (0.0 <= self.rho_inf <= 1.0):
            raise ValueError(f"rho_inf: {self.rho_inf!r} is out of range; allowed [0, 1]")

    @property
    def alpha_m(self) -> float:
        """Weight of the old acceleration a_n."""
        return (2.0 * self.rho_inf - 1.0) / (self.rho_inf + 1.0)

    @property
    def alpha_f(self) -> float:
        """Weight of the old state (one-leg) or the old true acceleration (endpoint)."""
        return self.rho_inf / (self.rho_inf + 1.0)

    @property
    def gamma(self) -> float:
        """Newmark gamma = 1/2 + alpha_f - alpha_m (second order)."""
        return 0.5 + self.alpha_f - self.alpha_m

    @property
    def beta(self) -> float:
        """Newmark beta = (gamma + 1/2)^2 / 4."""
        return 0.25 * (self.gamma + 0.5) ** 2

    # -- Newmark's updates --
    def newmark_coefficients(self, h: float) -> tuple[float, float]:
        """(c_b, c_g) = (1 / (beta h^2), gamma / (beta h)) of a step h."""
        return 1.0 / (self.beta * h * h), self.gamma / (self.beta * h)

    def _a_hist(self, h, r, v, a):
        """a_{n+1} - r_{n+1} / (beta h^2), from the Newmark position update."""
        b = self.beta
        return -(r + h * v) / (b * h * h) - (1.0 - 2.0 * b) / (2.0 * b) * a

    def newmark(self, h: float, r, v, a):
        """(a_hist, v_hist) of the Newmark updates from the state (r, v, a) at t_n."""
        ah = self._a_hist(h, r, v, a)
        return ah, v + h * (1.0 - self.gamma) * a + h * self.gamma * ah

    @staticmethod
    def new_acceleration(c_b, r, a_hist):
        """a_{n+1} = c_b r + a_hist for the new position r."""
        return c_b * r + a_hist

    @staticmethod
    def new_velocity(c_g, r, v_hist):
        """v_{n+1} = c_g r + v_hist for the new position r."""
        return c_g * r + v_hist

    @staticmethod
    def predictor(h: float, r, v, a):
        """The constant-acceleration guess r_n + h v_n + h^2/2 a_n of r_{n+1}."""
        return r + h * v + 0.5 * h * h * a

    # -- the one-leg placement --
    def at_alpha_f(self, new, old):
        """(1 - alpha_f) new + alpha_f old: the state where the one-leg forces act."""
        return (1 - self.alpha_f) * new + self.alpha_f * old

    def at_alpha_m(self, new, old):
        """(1 - alpha_m) new + alpha_m old: the acceleration of the one-leg inertia."""
        return (1 - self.alpha_m) * new + self.alpha_m * old

    def load_time(self, h: float, T_new: float) -> float:
        """t_{n+1-alpha_f}, where the one-leg step takes its loads."""
        return T_new - self.alpha_f * h

    def one_leg_row_scale(self, h: float) -> float:
        """Beta h^2 / (1 - alpha_m), the inverse of the one-leg mass block's coefficient."""
        return self.beta * h * h / (1.0 - self.alpha_m)

    def projected(self, h: float, a_new, v_new, v_proj):
        """(a_{n+1}, v_{n+1}) after the velocity is replaced by ``v_proj``.

        The acceleration moves with it, so that v_{n+1} = v_n + h ((1 - gamma) a_n + gamma
        a_{n+1}) stays exact.
        """
        return a_new + (v_proj - v_new) / (self.gamma * h), v_proj

    # -- a linear single-degree-of-freedom oscillator: the tests and the amplification matrix --
    def step_one_leg(
        self, h: float, m: float, c: float, k: float, f: Callable[[float], float], T_new, state
    ) -> np.ndarray:
        """One one-leg step of m r'' + c r' + k r = f(t) to T_new from state (r, v, a).

        The balance at the alpha-weighted state, loads at t_{n+1-alpha_f}; the balance is
        linear in the new position, solved from its values at 0 and 1.
        """
        r, v, a = state
        c_b, c_g = self.newmark_coefficients(h)
        ah, vh = self.newmark(h, r, v, a)
        load = f(self.load_time(h, T_new))

        def balance(x):
            a1 = self.new_acceleration(c_b, x, ah)
            v1 = self.new_velocity(c_g, x, vh)
            inertia = m * self.at_alpha_m(a1, a)
            return inertia + c * self.at_alpha_f(v1, v) + k * self.at_alpha_f(x, r) - load

        r0 = balance(0.0)
        x = -r0 / (balance(1.0) - r0)
        return np.array([x, self.new_velocity(c_g, x, vh), self.new_acceleration(c_b, x, ah)])

    def amplification_matrix(self, omega_h: float, zeta: float = 0.0) -> np.ndarray:
        """3x3 map of (r, v h, a h^2) over a free one-leg step of r'' + 2 zeta w r' + w^2 r = 0."""
        k, c = omega_h**2, 2.0 * zeta * omega_h
        cols = [self.step_one_leg(1.0, 1.0, c, k, _no_load, 1.0, e) for e in np.eye(3)]
        return np.array(cols).T

    def spectral_radius(self, omega_h: float, zeta: float = 0.0) -> float:
        """Largest |eigenvalue| of :meth:`amplification_matrix` (rho_inf as omega h -> inf)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.amplification_matrix(omega_h, zeta)))))


def _no_load(t: float) -> float:
    return 0.0


@dataclass(frozen=True)
class EndpointScheme(Scheme):
    """The endpoint placement's formulas (study-only stepper ``generalized-alpha-endpoint``).

    Every equation at t_{n+1} with the true acceleration rdd_{n+1}; the alpha weighting lives
    in the auxiliary acceleration a::

        (1 - alpha_m) a_{n+1} + alpha_m a_n = (1 - alpha_f) rdd_{n+1} + alpha_f rdd_n,

    with Newmark's updates in a. Eliminating a_{n+1}, v_{n+1} = c_v r_{n+1} + hist_v and
    rdd_{n+1} = c_a r_{n+1} + hist_a.
    """

    def c_v(self, h: float) -> float:
        """dv_{n+1}/dr_{n+1} = gamma / (beta h) for a step h."""
        return self.gamma / (self.beta * h)

    def c_a(self, h: float) -> float:
        """drdd_{n+1}/dr_{n+1} = (1 - alpha_m) / ((1 - alpha_f) beta h^2) for a step h."""
        return (1.0 - self.alpha_m) / ((1.0 - self.alpha_f) * self.beta * h * h)

    def history(self, h: float, r, v, a, rdd):
        """(hist_v, hist_a): v_{n+1} = c_v r_{n+1} + hist_v, rdd_{n+1} = c_a r_{n+1} + hist_a."""
        g, am, af = self.gamma, self.alpha_m, self.alpha_f
        ah = self._a_hist(h, r, v, a)
        hist_v = v + h * (1.0 - g) * a + h * g * ah
        hist_a = ((1.0 - am) * ah + am * a - af * rdd) / (1.0 - af)
        return hist_v, hist_a

    def advance(self, h: float, r_new, r, v, a, rdd):
        """(v, a, rdd) at t_{n+1} from the new position and the old state."""
        b, g, am, af = self.beta, self.gamma, self.alpha_m, self.alpha_f
        a_new = (r_new - r - h * v) / (b * h * h) - (1.0 - 2.0 * b) / (2.0 * b) * a
        v_new = v + h * ((1.0 - g) * a + g * a_new)
        rdd_new = ((1.0 - am) * a_new + am * a - af * rdd) / (1.0 - af)
        return v_new, a_new, rdd_new

    def row_scale(self, h: float) -> float:
        """1 / c_a: multiplying the force and moment rows by it makes the mass block O(1)."""
        return 1.0 / self.c_a(h)

    def step_linear(self, h: float, m: float, c: float, k: float, f_new: float, state: Any):
        """One endpoint step of m rdd + c v + k r = f(t_{n+1}) from state (r, v, a, rdd)."""
        r, v, a, rdd = state
        hv, ha = self.history(h, r, v, a, rdd)
        r_new = (f_new - m * ha - c * hv) / (m * self.c_a(h) + c * self.c_v(h) + k)
        v_new, a_new, rdd_new = self.advance(h, r_new, r, v, a, rdd)
        return np.array([r_new, v_new, a_new, rdd_new])

    def amplification_matrix(self, omega_h: float, zeta: float = 0.0) -> np.ndarray:
        """4x4 map of (r, v h, a h^2, rdd h^2) over a free endpoint step."""
        k, c = omega_h**2, 2.0 * zeta * omega_h
        cols = [self.step_linear(1.0, 1.0, c, k, 0.0, e) for e in np.eye(4)]
        return np.array(cols).T
