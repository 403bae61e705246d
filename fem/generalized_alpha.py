"""Generalized-alpha time integration for the semi-discrete rod (Arnold-Bruls placement).

Convention. We use Chung and Hulbert's parameters, in which alpha_m and alpha_f weight the *old*
values (PETSc's TSALPHA2 uses the Jansen-Whiting-Hulbert convention, whose alpha_m, alpha_f
weight the new ones: alpha^PETSc = 1 - alpha^CH):

    alpha_m = (2 rho_inf - 1) / (rho_inf + 1),   alpha_f = rho_inf / (rho_inf + 1),
    gamma = 1/2 + alpha_f - alpha_m,             beta = (gamma + 1/2)^2 / 4.

Placement. Following Arnold and Bruls (Multibody Syst. Dyn. 18, 2007) for constrained systems,
*every* equation (force balance, moment balance, constraint) is evaluated at t_{n+1} with the
true acceleration rdd_{n+1}; the alpha weighting lives in the auxiliary, acceleration-like
variable a:

    (1 - alpha_m) a_{n+1} + alpha_m a_n = (1 - alpha_f) rdd_{n+1} + alpha_f rdd_n,
    r_{n+1} = r_n + h v_n + h^2 (1/2 - beta) a_n + h^2 beta a_{n+1},
    v_{n+1} = v_n + h (1 - gamma) a_n + h gamma a_{n+1}.

For a linear ODE this is exactly Chung-Hulbert's scheme (same amplification matrix, spectral
radius rho_inf as omega h -> infinity, second order). For the rod it keeps the constraint and the
multiplier N at t_{n+1}, which avoids the step-to-step alternation of N that the classic
placement shows after an inconsistent start.

Eliminating a_{n+1}, the velocity and true acceleration are affine in the new position:

    v_{n+1}   = c_v r_{n+1} + hist_v,    c_v = gamma / (beta h),
    rdd_{n+1} = c_a r_{n+1} + hist_a,    c_a = (1 - alpha_m) / ((1 - alpha_f) beta h^2),

with hist_v, hist_a linear combinations of the stored (r_n, v_n, a_n, rdd_n). ``Scheme`` holds
these formulas on plain numbers/arrays (tested on a single oscillator);
``FEHistory`` substitutes them into the semi-discrete UFL forms through two ``fem.Constant``
(c_v, c_a) and two history Functions (hist_v, hist_a), so forms are compiled once and a step only
changes constants and vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Scheme:
    """Generalized-alpha parameters from rho_inf in [0, 1] (Chung-Hulbert convention)."""

    rho_inf: float = 0.8

    def __post_init__(self):
        if not (0.0 <= self.rho_inf <= 1.0):
            raise ValueError(f"rho_inf: {self.rho_inf!r} is out of range; allowed [0, 1]")

    @property
    def alpha_m(self) -> float:
        """Weight of the old acceleration-like variable a_n."""
        return (2.0 * self.rho_inf - 1.0) / (self.rho_inf + 1.0)

    @property
    def alpha_f(self) -> float:
        """Weight of the old true acceleration rdd_n."""
        return self.rho_inf / (self.rho_inf + 1.0)

    @property
    def gamma(self) -> float:
        """Newmark gamma = 1/2 + alpha_f - alpha_m (second order)."""
        return 0.5 + self.alpha_f - self.alpha_m

    @property
    def beta(self) -> float:
        """Newmark beta = (gamma + 1/2)^2 / 4."""
        return 0.25 * (self.gamma + 0.5) ** 2

    # -- the affine maps r_{n+1} -> (v_{n+1}, rdd_{n+1}) --
    def c_v(self, h: float) -> float:
        """dv_{n+1}/dr_{n+1} = gamma / (beta h) for a step h."""
        return self.gamma / (self.beta * h)

    def c_a(self, h: float) -> float:
        """drdd_{n+1}/dr_{n+1} = (1 - alpha_m) / ((1 - alpha_f) beta h^2) for a step h."""
        return (1.0 - self.alpha_m) / ((1.0 - self.alpha_f) * self.beta * h * h)

    def _a_hist(self, h, r, v, a):
        """a_{n+1} - r_{n+1} / (beta h^2), from the Newmark position update."""
        b = self.beta
        return -(r + h * v) / (b * h * h) - (1.0 - 2.0 * b) / (2.0 * b) * a

    def newmark(self, h: float, r, v, a):
        """(a_hist, v_hist) of the Newmark updates from the state (r, v, a) at t_n.

        a_{n+1} = r_{n+1} / (beta h^2) + a_hist and v_{n+1} = gamma / (beta h) r_{n+1} + v_hist.
        """
        ah = self._a_hist(h, r, v, a)
        return ah, v + h * (1.0 - self.gamma) * a + h * self.gamma * ah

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

    # -- a linear single-degree-of-freedom oscillator, for tests and the amplification matrix --
    def step_linear(self, h: float, m: float, c: float, k: float, f_new: float, state):
        """One step of m rdd + c v + k r = f(t_{n+1}) from state (r, v, a, rdd)."""
        r, v, a, rdd = state
        hv, ha = self.history(h, r, v, a, rdd)
        r_new = (f_new - m * ha - c * hv) / (m * self.c_a(h) + c * self.c_v(h) + k)
        v_new, a_new, rdd_new = self.advance(h, r_new, r, v, a, rdd)
        return np.array([r_new, v_new, a_new, rdd_new])

    def amplification_matrix(self, omega_h: float, zeta: float = 0.0) -> np.ndarray:
        """4x4 map of (r, v h, a h^2, rdd h^2) over a free step of r'' + 2 zeta w r' + w^2 r = 0."""
        h = 1.0
        k = omega_h**2
        c = 2.0 * zeta * omega_h
        cols = [self.step_linear(h, 1.0, c, k, 0.0, e) for e in np.eye(4)]
        return np.array(cols).T

    def spectral_radius(self, omega_h: float, zeta: float = 0.0) -> float:
        """Largest |eigenvalue| of :meth:`amplification_matrix` (rho_inf as omega h -> inf)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.amplification_matrix(omega_h, zeta)))))


class FEHistory:
    """Generalized-alpha state of a vector field r in a DOLFINx space, as UFL-ready coefficients.

    Holds the stored (r_n, v_n, a_n, rdd_n) as numpy arrays, and the coefficients the forms use:
    ``c_v``, ``c_a`` (``fem.Constant``) and ``hist_v``, ``hist_a`` (``fem.Function`` in ``V``).
    ``velocity(r)`` and ``acceleration(r)`` return the UFL expressions of v_{n+1}, rdd_{n+1} in
    terms of the unknown r = r_{n+1}; build the forms once with them, then per step call
    ``prepare(h)`` before the solve and ``commit(r_new)`` after it.
    """

    def __init__(self, scheme: Scheme, V):
        from dolfinx import fem

        self.scheme = scheme
        self.V = V
        mesh = V.mesh
        self.c_v = fem.Constant(mesh, 0.0)
        self.c_a = fem.Constant(mesh, 0.0)
        self.hist_v = fem.Function(V, name="hist_v")
        self.hist_a = fem.Function(V, name="hist_a")
        n = self.hist_v.x.array.size
        self.r = np.zeros(n)
        self.v = np.zeros(n)
        self.a = np.zeros(n)
        self.rdd = np.zeros(n)
        self.h: float | None = None

    def velocity(self, r):
        """UFL expression of v_{n+1} = c_v r + hist_v in terms of the unknown r = r_{n+1}."""
        return self.c_v * r + self.hist_v

    def acceleration(self, r):
        """UFL expression of rdd_{n+1} = c_a r + hist_a in terms of the unknown r = r_{n+1}."""
        return self.c_a * r + self.hist_a

    def initialize(self, r0, v0=None, rdd0=None):
        """Start from r0 with velocity v0 and (consistent) acceleration rdd0; a_0 = rdd_0."""
        self.r = np.array(r0, dtype=float)
        self.v = np.zeros_like(self.r) if v0 is None else np.array(v0, dtype=float)
        self.rdd = np.zeros_like(self.r) if rdd0 is None else np.array(rdd0, dtype=float)
        self.a = self.rdd.copy()

    def prepare(self, h: float):
        """Set the constants and history coefficients for a step of size h from the stored state."""
        s = self.scheme
        if h != self.h:
            self.c_v.value = s.c_v(h)
            self.c_a.value = s.c_a(h)
            self.h = h
        hv, ha = s.history(h, self.r, self.v, self.a, self.rdd)
        self.hist_v.x.array[:] = hv
        self.hist_a.x.array[:] = ha

    def predictor(self) -> np.ndarray:
        """Constant-acceleration guess for r_{n+1}: r_n + h v_n + h^2/2 a_n."""
        h = self.h
        return self.r + h * self.v + 0.5 * h * h * self.a

    def commit(self, r_new):
        """Accept r_{n+1}: update (r, v, a, rdd) to t_{n+1}."""
        r_new = np.array(r_new, dtype=float)
        self.v, self.a, self.rdd = self.scheme.advance(
            self.h, r_new, self.r, self.v, self.a, self.rdd
        )
        self.r = r_new
