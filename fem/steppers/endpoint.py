"""Generalized-alpha with every equation at t_{n+1}: a study-only stepper, kept for comparison.

The endpoint placement (Arnold and Bruls, Multibody Syst. Dyn. 18, 2007): the force and moment
balance and the constraint at t_{n+1} with the true acceleration rdd_{n+1}; the alpha weights
live in the auxiliary acceleration a (``fem.steppers.scheme.EndpointScheme``). The same
amplification matrix as the one-leg form for a linear system; for the nonlinear rod it behaves
like the trapezoidal rule (forces at the ends of the step, not at a weighted state) and, after
a violent arrest, the contact force alternates and grows until Newton fails at rho_inf >= 0.6.
It is registered as not user-facing (``fem.steppers.registry``): a scene cannot choose it, a
study can (``FESolver(integrator="generalized-alpha-endpoint")``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import override

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem

from fem.discretization import RodDiscretization
from fem.newton import NewtonPolicy
from fem.steppers.base import AlgebraicHistory, Checkpoint, Saved, Stepper
from fem.steppers.control import LocalError
from fem.steppers.scheme import EndpointScheme
from forms.physics import Physics


class FEHistory:
    """Endpoint generalized-alpha state of a field r in a DOLFINx space, as UFL coefficients.

    Holds the stored (r_n, v_n, a_n, rdd_n) as numpy arrays, and the coefficients the forms use:
    ``c_v``, ``c_a`` (``fem.Constant``) and ``hist_v``, ``hist_a`` (``fem.Function`` in ``V``).
    ``velocity(r)`` and ``acceleration(r)`` return the UFL expressions of v_{n+1}, rdd_{n+1} in
    terms of the unknown r = r_{n+1}; build the forms once with them, then per step call
    ``prepare(h)`` before the solve and ``commit(r_new)`` after it.
    """

    def __init__(self, scheme: EndpointScheme, V):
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

    def initialize(self, r0, v0=None, rdd0=None) -> None:
        """Start from r0 with velocity v0 and (consistent) acceleration rdd0; a_0 = rdd_0."""
        self.r = np.array(r0, dtype=float)
        self.v = np.zeros_like(self.r) if v0 is None else np.array(v0, dtype=float)
        self.rdd = np.zeros_like(self.r) if rdd0 is None else np.array(rdd0, dtype=float)
        self.a = self.rdd.copy()

    def prepare(self, h: float) -> None:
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
        assert self.h is not None
        return self.scheme.predictor(self.h, self.r, self.v, self.a)

    def commit(self, r_new) -> None:
        """Accept r_{n+1}: update (r, v, a, rdd) to t_{n+1}."""
        assert self.h is not None
        r_new = np.array(r_new, dtype=float)
        self.v, self.a, self.rdd = self.scheme.advance(
            self.h, r_new, self.r, self.v, self.a, self.rdd
        )
        self.r = r_new


@dataclass(frozen=True)
class EndpointSaved(Saved):
    """The endpoint stepper's state between steps."""

    r: np.ndarray
    v: np.ndarray
    a: np.ndarray
    rdd: np.ndarray
    algebraic: AlgebraicHistory | None


class GeneralizedAlphaEndpoint(Stepper):
    """Generalized-alpha with every equation at t_{n+1} (module docstring).

    Row and multiplier scale 1 / c_a.
    """

    def __init__(
        self,
        disc: RodDiscretization,
        physics: Physics,
        scheme: EndpointScheme,
        petsc_options: dict | None = None,
        newton: NewtonPolicy | None = None,
    ):
        super().__init__(disc, physics, scheme, petsc_options, newton)
        self.scheme: EndpointScheme = scheme
        self.history = FEHistory(scheme, disc.V_r)
        r = ufl.split(disc.w)[0]
        self.forms = disc.forms(
            physics, n_scale=self.s, r_t=self.history.velocity(r), r_tt=self.history.acceleration(r)
        )
        self._build(self.forms.residual(self.s))
        self.algebraic: AlgebraicHistory | None = None

    @override
    def start(self, rdd0):
        d = self.disc
        self.history.initialize(d.w.x.array[d.idx_r].copy(), None, rdd0)
        self.n_scale = 1.0
        self.algebraic = AlgebraicHistory(self._algebraic())
        self.ends = ()
        self._record_end(0.0)

    @override
    def prepare(self, h, T_new):
        d, hist = self.disc, self.history
        self._set_scale(self.scheme.row_scale(h))
        d.set_loads(T_new)
        hist.prepare(h)
        a = d.w.x.array
        a[d.idx_r] = hist.predictor()
        assert self.algebraic is not None
        guess = self.algebraic.predict(h)
        if guess is not None:
            a[d.idx_t] = guess[0]
            a[d.idx_N] = guess[1] * self.n_scale

    @override
    def commit(self, h, T_new):
        d = self.disc
        self.history.commit(d.w.x.array[d.idx_r])
        assert self.algebraic is not None
        self.algebraic = self.algebraic.committed(self._algebraic(), h)
        self._record_end(T_new)

    @override
    def change_step(self, h, h_prev):
        # a_n is the acceleration at t_n + (alpha_m - alpha_f) h, not at t_n: a_n - rdd_n =
        # O(h). Rescale that offset to the new step, or every step change kicks the
        # constrained (index-3) dofs' a and the error estimate chases the kick.
        hist = self.history
        hist.a = hist.rdd + (hist.a - hist.rdd) * (h / h_prev)

    @override
    def save(self) -> EndpointSaved:
        hist = self.history
        return EndpointSaved(
            **self._saved(),
            r=hist.r.copy(),
            v=hist.v.copy(),
            a=hist.a.copy(),
            rdd=hist.rdd.copy(),
            algebraic=self.algebraic,
        )

    @override
    def restore(self, saved):
        assert isinstance(saved, EndpointSaved)
        hist = self.history
        self._restore_saved(saved)
        hist.r, hist.v, hist.a, hist.rdd = (
            x.copy() for x in (saved.r, saved.v, saved.a, saved.rdd)
        )
        self.algebraic = saved.algebraic

    @override
    def local_error(self, h, saved):
        """Zienkiewicz-Xie on the positions: e = (beta - 1/6) h^2 (a_{n+1} - a_n)."""
        assert isinstance(saved, EndpointSaved)
        hist = self.history
        e = (self.scheme.beta - 1.0 / 6.0) * h * h * (hist.a - saved.a)
        return LocalError(h, e, saved.r, hist.r)

    @override
    def position(self):
        return self.history.r

    @override
    def velocity(self):
        return self.history.v

    @override
    def _checkpoint_fields(self) -> Checkpoint:
        hist = self.history
        assert self.algebraic is not None
        return {"a": hist.a.copy(), "rdd": hist.rdd.copy(), **self.algebraic.checkpoint()}

    @override
    def _restore_fields(self, ck):
        hist = self.history
        hist.r, hist.v, hist.a, hist.rdd = (np.array(ck[k], float) for k in ("r", "v", "a", "rdd"))
        hist.h = None  # prepare() resets c_v, c_a
        self.algebraic = AlgebraicHistory.from_checkpoint(ck)
