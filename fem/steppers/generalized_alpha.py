"""Generalized-alpha in its one-leg form: gyrorod's default time stepper.

Chung and Hulbert's generalized-alpha in its one-leg ("generalized midpoint") form: the force
and moment balance at t_{n+1-alpha_f}, with the inertia at the alpha_m-weighted Newmark
acceleration and the elastic, load, damping and contact-moment terms at the alpha_f-weighted
*state* (r, theta, v), not at weighted forces; the constraint at t_{n+1}; N is the step's
constraint force (it acts at t_{n+1-alpha_f}; outputs extrapolate it to t_{n+1}). rho_inf in
[0, 1]; rho_inf = 1 is the implicit midpoint rule (energy error second order and bounded, no
numerical dissipation), with the velocity projected onto the constraint's tangent after every
step (``fem.steppers.projection``). r and theta are second order and N, taken at its own time,
too. Why this placement and not the endpoint one: see docs, time integration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import override

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem

from fem.constants import ScalarConstants
from fem.discretization import RodDiscretization
from fem.newton import NewtonPolicy
from fem.problem import RodState
from fem.steppers.base import (
    AlgebraicHistory,
    Checkpoint,
    Saved,
    Stepper,
    scaled_integrals,
)
from fem.steppers.control import AcousticFilter, LocalError, third_difference
from fem.steppers.projection import VelocityProjection
from fem.steppers.scheme import Scheme
from forms.physics import Physics
from forms.rod import inextensibility, rod_residual

TimedMultiplier = tuple[np.ndarray, float]
"""A step's multiplier (physical) and the time it acts at."""


@dataclass(frozen=True)
class OneLegSaved(Saved):
    """The one-leg stepper's state between steps (``save``/``restore``)."""

    r_n: np.ndarray
    v_n: np.ndarray
    a_n: np.ndarray
    theta_n: np.ndarray
    algebraic: AlgebraicHistory | None
    N_prev: TimedMultiplier | None
    N_step: TimedMultiplier | None
    a_prev: np.ndarray | None
    T: float


class GeneralizedAlpha(Stepper):
    """Generalized-alpha in its one-leg form (module docstring), rho_inf in [0, 1].

    Step n -> n+1, unknowns (r, theta, N~) with r = r_{n+1}, theta = theta_{n+1}::

        a_{n+1} = (r - r_n - h v_n - h^2 (1/2 - beta) a_n) / (beta h^2)       (Newmark)
        v_{n+1} = v_n + h ((1 - gamma) a_n + gamma a_{n+1})
        force, moment at   r_a = (1 - af) r + af r_n,  v_a, theta_a likewise,
                           acceleration a_m = (1 - am) a_{n+1} + am a_n,  loads at t_{n+1-af}
        constraint at      (r, theta)

    The formulas are :class:`fem.steppers.scheme.Scheme`'s, the same for the forms and the
    commit. The contact moment is taken at theta_a with the step's multiplier, so the moment
    balance holds at one time level (taking it at another, e.g. the discrete gradient about
    the midpoint, costs an order at rho_inf < 1). Row and multiplier scale s = beta h^2 /
    (1 - alpha_m), the inverse of the mass block's coefficient.

    N output at t_{n+1}: the step multipliers N_s live at t_{n+1} - af h; the output extrapolates
    linearly from the last two of them (second order; the first step interpolates from the
    consistent N at T = 0).

    Attributes:
        angle_filter: the angles' error projection of adaptive runs (set by the solver).
    """

    def __init__(
        self,
        disc: RodDiscretization,
        physics: Physics,
        scheme: Scheme,
        petsc_options: dict | None = None,
        newton: NewtonPolicy | None = None,
    ):
        super().__init__(disc, physics, scheme, petsc_options, newton)
        msh = disc.mesh
        self.cb = fem.Constant(msh, 0.0)  # 1 / (beta h^2): a_{n+1} = cb r + a_hist
        self.cg = fem.Constant(msh, 0.0)  # gamma / (beta h): v_{n+1} = cg r + v_hist
        self._newmark = ScalarConstants(self.cb, self.cg)
        f = lambda V, n: fem.Function(V, name=n)  # noqa: E731
        self.r_n, self.v_n, self.a_n = f(disc.V_r, "r_n"), f(disc.V_r, "v_n"), f(disc.V_r, "a_n")
        self.a_hist, self.v_hist = f(disc.V_r, "a_hist"), f(disc.V_r, "v_hist")
        self.theta_n = f(disc.V_t, "theta_n")
        r, th, Nt = ufl.split(disc.w)
        tests = ufl.TestFunctions(disc.W)
        self.forms = self._forms(r, th, Nt, tests)
        self._build(
            ufl.Form(
                scaled_integrals(self.s, self.forms.force, self.forms.moment)
                + list(inextensibility(r, th, tests[2], disc.dx).integrals())
            )
        )
        self.h: float | None = None  # the step the constants cb, cg are set for
        # rho_inf = 1 damps nothing: the velocity's constraint-violating part is projected out
        self.projection = VelocityProjection(disc) if scheme.rho_inf == 1.0 else None
        self.angle_filter: AcousticFilter | None = None
        self.algebraic: AlgebraicHistory | None = None
        self._reset()

    def _forms(self, r, th, Nt, tests):
        """The force and moment balance at the alpha-weighted state (the constraint apart)."""
        d, sc = self.disc, self.scheme
        a1 = sc.new_acceleration(self.cb, r, self.a_hist)
        v1 = sc.new_velocity(self.cg, r, self.v_hist)
        return rod_residual(
            (sc.at_alpha_f(r, self.r_n), sc.at_alpha_f(th, self.theta_n), Nt / self.s),
            tests,
            d.coeffs,
            self.physics,
            r_t=sc.at_alpha_f(v1, self.v_n),
            r_tt=sc.at_alpha_m(a1, self.a_n),
            dx=d.dx,
        )

    def _reset(self) -> None:
        self.T = 0.0
        self._N_prev: TimedMultiplier | None = None  # the step multiplier before the last
        self._N_step: TimedMultiplier | None = None  # the last step's multiplier
        self._a_prev: np.ndarray | None = None  # a_{n-1}, for the shift of a_n at a new step
        self.ends = ()

    # -- the scheme on arrays --
    @override
    def start(self, rdd0):
        d = self.disc
        a = d.w.x.array
        self.r_n.x.array[:] = a[d.idx_r]
        self.v_n.x.array[:] = 0.0
        self.a_n.x.array[:] = rdd0
        self.theta_n.x.array[:] = a[d.idx_t]
        self.n_scale = 1.0
        self._reset()
        self.algebraic = AlgebraicHistory(self._algebraic())
        self._N_prev = (self.algebraic.last[1].copy(), 0.0)  # the consistent N at T = 0
        self._record_end(0.0)

    @override
    def prepare(self, h, T_new):
        sc, d = self.scheme, self.disc
        if h != self.h:
            self._newmark.set(*sc.newmark_coefficients(h))
            self.h = h
        self._set_scale(sc.one_leg_row_scale(h))
        r_n, v_n, a_n = self.r_n.x.array, self.v_n.x.array, self.a_n.x.array
        ah, vh = sc.newmark(h, r_n, v_n, a_n)
        self.a_hist.x.array[:] = ah
        self.v_hist.x.array[:] = vh
        d.set_loads(sc.load_time(h, T_new))
        a = d.w.x.array
        a[d.idx_r] = sc.predictor(h, r_n, v_n, a_n)  # constant acceleration; keeps the clamps
        assert self.algebraic is not None
        guess = self.algebraic.predict(h)
        if guess is not None:
            a[d.idx_t] = guess[0]
            a[d.idx_N] = guess[1] * self.n_scale

    @override
    def commit(self, h, T_new):
        sc, d = self.scheme, self.disc
        a = d.w.x.array
        r1 = a[d.idx_r].copy()
        self._a_prev = self.a_n.x.array.copy()
        a1 = sc.new_acceleration(self._newmark.get(0), r1, self.a_hist.x.array)
        v1 = sc.new_velocity(self._newmark.get(1), r1, self.v_hist.x.array)
        if self.projection is not None:
            a1, v1 = sc.projected(h, a1, v1, self.projection(v1, a))
        self.a_n.x.array[:] = a1
        self.v_n.x.array[:] = v1
        self.r_n.x.array[:] = r1
        self.theta_n.x.array[:] = a[d.idx_t]
        if self._N_step is not None:
            self._N_prev = self._N_step
        self._N_step = (a[d.idx_N] / self.n_scale, sc.load_time(h, T_new))
        self.T = T_new
        assert self.algebraic is not None
        self.algebraic = self.algebraic.committed(self._algebraic(), h)
        self._record_end(T_new)

    @override
    def change_step(self, h, h_prev):
        # a_n stands for the acceleration at t_n + (alpha_m - alpha_f) h: when h changes, move
        # it along the acceleration's slope, or every step change kicks a on the constrained
        # dofs and the error estimate chases the kick down to tiny steps
        if self._a_prev is None or h_prev is None:
            return
        sc = self.scheme
        a_n = self.a_n.x.array
        a_n += (sc.alpha_m - sc.alpha_f) * (h - h_prev) * (a_n - self._a_prev) / h_prev

    @override
    def save(self) -> OneLegSaved:
        return OneLegSaved(
            **self._saved(),
            r_n=self.r_n.x.array.copy(),
            v_n=self.v_n.x.array.copy(),
            a_n=self.a_n.x.array.copy(),
            theta_n=self.theta_n.x.array.copy(),
            algebraic=self.algebraic,
            N_prev=self._N_prev,
            N_step=self._N_step,
            a_prev=self._a_prev,
            T=self.T,
        )

    @override
    def restore(self, saved):
        assert isinstance(saved, OneLegSaved)
        self._restore_saved(saved)
        self.r_n.x.array[:] = saved.r_n
        self.v_n.x.array[:] = saved.v_n
        self.a_n.x.array[:] = saved.a_n
        self.theta_n.x.array[:] = saved.theta_n
        self.algebraic = saved.algebraic
        self._N_prev, self._N_step = saved.N_prev, saved.N_step
        self._a_prev = saved.a_prev
        self.T = saved.T

    @override
    def local_error(self, h, saved):
        """Local error per step of the positions and the angles.

        e = |beta - 1/6| h^3 d3q (the Newmark position update's local error, Zienkiewicz and
        Xie 1991, with d3q the third time derivative) for q = r and q = theta, d3q from the
        third divided difference over the last four step ends. Only positions and angles
        enter: they are what a user reads and they are smooth through an arrest. Estimates
        built on the Newmark acceleration a (as e = (beta - 1/6) h^2 (a_{n+1} - a_n)) are not:
        the index-3 velocity satisfies the constraint only to O(h^2), and when the step drops
        that mismatch returns in a as O(mismatch / h), which such an estimate reads as error
        and answers with a smaller step, down to collapse. Nor does N enter, whose ringing
        after an arrest is no error of what the user reads. Until four step ends exist (the
        first steps of a run, which starts consistent at rest) the acceleration form is used,
        for the positions only.
        """
        assert isinstance(saved, OneLegSaved)
        c = abs(self.scheme.beta - 1.0 / 6.0)
        r_new, th_new = self.r_n.x.array, self.theta_n.x.array
        if len(self.ends) < 4:
            e = c * h * h * (self.a_n.x.array - saved.a_n)
            return LocalError(h, e, saved.r_n, r_new)
        pts = self.ends[-4:]
        t = [p.t for p in pts]
        e_r = c * h**3 * third_difference(t, [p.r for p in pts])
        e_theta = c * h**3 * third_difference(t, [p.theta for p in pts])
        return LocalError(h, e_r, saved.r_n, r_new, e_theta, saved.theta_n, th_new)

    @override
    def position(self):
        return self.r_n.x.array

    @override
    def velocity(self):
        return self.v_n.x.array

    def multiplier_end(self) -> np.ndarray:
        """N (physical, N dofs) at t_{n+1}, extrapolated from the last two step multipliers."""
        if self._N_step is None:
            return self.disc.w.x.array[self.disc.idx_N] / self.n_scale
        N_s, t_s = self._N_step
        if self._N_prev is None or t_s <= self._N_prev[1]:
            return N_s
        N_p, t_p = self._N_prev
        return N_s + (N_s - N_p) * (self.T - t_s) / (t_s - t_p)

    @override
    def _end_multiplier(self):
        return self.multiplier_end()

    @override
    def state(self, T) -> RodState:
        d = self.disc
        a = d.w.x.array
        N_step = a[d.idx_N].copy()
        a[d.idx_N] = self.multiplier_end() * self.n_scale
        try:
            return super().state(T)
        finally:
            a[d.idx_N] = N_step

    @override
    def _end_unknown(self) -> np.ndarray:
        a = self.disc.w.x.array.copy()
        a[self.disc.idx_N] = self.multiplier_end() * self.n_scale  # (as :meth:`state`)
        return a

    @override
    def _checkpoint_fields(self) -> Checkpoint:
        assert self.algebraic is not None
        ck: Checkpoint = {
            "a": self.a_n.x.array.copy(),
            "theta_n": self.theta_n.x.array.copy(),
            "T_stepper": self.T,
            **self.algebraic.checkpoint(),
        }
        for key, val in (("N_step", self._N_step), ("N_prev", self._N_prev)):
            if val is not None:
                ck[key], ck[key + "_time"] = val[0].copy(), val[1]
        if self._a_prev is not None:
            ck["a_prev"] = self._a_prev.copy()
        return ck

    @override
    def _restore_fields(self, ck):
        self.r_n.x.array[:] = ck["r"]
        self.v_n.x.array[:] = ck["v"]
        self.a_n.x.array[:] = ck["a"]
        self.theta_n.x.array[:] = ck["theta_n"]
        self.h = None
        self._reset()
        self.T = float(ck["T_stepper"])
        for key in ("N_step", "N_prev"):
            if key in ck:
                setattr(self, "_" + key, (np.array(ck[key], float), float(ck[key + "_time"])))
        self._a_prev = np.array(ck["a_prev"], float) if "a_prev" in ck else None
        self.algebraic = AlgebraicHistory.from_checkpoint(ck)
