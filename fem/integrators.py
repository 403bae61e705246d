"""Time integrators of the dynamic rod behind one small stepper interface.

The semi-discrete rod (``forms.rod``) is an index-3 differential-algebraic system: positions r
carry inertia, the angle theta is held by the quasi-static moment balance, and the contact
force N is the multiplier of the inextensibility constraint r' = (cos theta, sin theta). A
:class:`Stepper` substitutes its update formulas into those forms once (``fem.Constant`` and
history ``fem.Function`` coefficients, so a step only changes numbers), and advances one step
as *prepare* (constants, history, loads, Newton predictor) -> one SNES solve by the caller
(:class:`fem.fe.FESolver`, which owns the time loop, the LU fallback and the error handling) ->
*commit*. ``save``/``restore`` undo an attempt, ``error_norm`` estimates the local error for
adaptive steps, ``state`` is the output at the step's end, ``checkpoint`` the state to resume
from. Which stepper a run uses is the scene key ``discretization.integrator``:

``generalized-alpha`` (:class:`GeneralizedAlpha`, the default)
    Chung and Hulbert's generalized-alpha in its one-leg ("generalized midpoint") form: the
    force and moment balance at t_{n+1-alpha_f}, with the inertia at the alpha_m-weighted
    Newmark acceleration and the elastic, load, damping and contact-moment terms at the
    alpha_f-weighted *state* (r, theta, v), not at weighted forces; the constraint at t_{n+1};
    N is the step's constraint force (it acts at t_{n+1-alpha_f}; outputs extrapolate it to
    t_{n+1}). rho_inf in [0, 1]; rho_inf = 1 is the implicit midpoint rule (energy error second
    order and bounded, no numerical dissipation). Chosen on the study ``python -m
    runs.studies.integrators`` (README, "Time integration"): it runs the arch through the snap
    and the arrest at every rho_inf, where the endpoint placement below fails for rho_inf >=
    0.6 and a stabilized index-2 (GGL) endpoint variant for rho_inf = 1; r and theta are
    second order and N, taken at its own time, too.
``generalized-alpha-endpoint`` (:class:`GeneralizedAlphaEndpoint`)
    every equation at t_{n+1} with the true acceleration (Arnold and Bruls, Multibody Syst.
    Dyn. 18, 2007), gyrorod's integrator up to 0.1. The same amplification matrix for a linear
    system; for the nonlinear rod it behaves like the trapezoidal rule (forces at the ends of
    the step, not at a weighted state) and, after a violent arrest, the contact force
    alternates and grows until Newton fails at rho_inf >= 0.6. Kept for comparison.
``midpoint``
    :class:`GeneralizedAlpha` at rho_inf = 1 (gyrorod 0.1's separate SHAKE-type midpoint rule
    is exactly this scheme; its checkpoints resume here).
``radau3``, ``radau5`` (:class:`RadauIIA`, 2 and 3 stages)
    collocation at the Radau points, stiffly accurate and L-stable: every stage satisfies the
    force and moment balance and the constraint at its own time. Measured orders 3 and 4 in
    the positions (tests/test_radau.py). Fixed steps only (no local error estimate). Where
    the step, not the mesh, limits the accuracy (the cantilever protocols) radau5 reaches
    1e-3 in max |dYm| with ~11 times longer steps than generalized-alpha (README,
    Performance). Not shown to survive an arch's arrest; the arches keep generalized-alpha.

Scaling. Force and moment rows are multiplied by ``s`` ~ beta h^2 and the multiplier is
solved for as N~ = s N, so that the Jacobian stays O(1) as h shrinks (unscaled it grows like
h^-4 and Newton meets a round-off floor in the residual); :attr:`Stepper.n_scale` is the s of
the N~ currently in the unknown.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace
from typing import NamedTuple, override

import dolfinx_solver  # noqa: F401  (must come before dolfinx / petsc4py)

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import LinearProblem

from fem.discretization import RodDiscretization, Timed
from fem.generalized_alpha import FEHistory, Scheme
from fem.problem import Physics, RodState
from forms.rod import inextensibility, rod_residual

INTEGRATORS = ("generalized-alpha", "generalized-alpha-endpoint", "midpoint", "radau3", "radau5")
"""The scene's ``discretization.integrator`` values."""

FIXED_STEP_INTEGRATORS = ("radau3", "radau5")
"""Integrators without a local error estimate: fixed steps only."""

JACOBIAN_REUSE = True
"""The step's SNES assembles and factors its Newton matrix at the first Newton iteration of a
step only and reuses it for the step's further iterations (the chord method within a step):
one matrix per step instead of one per iteration. Within a step the matrix changes little
(its mass block is constant under the row scaling, the rest moves with the state), and the
iteration converges to the same tolerance, only the path to it changes. A step whose SNES fails
with the reused matrix is repeated with a fresh one at every iteration before it counts as a
failure (:meth:`fem.fe.FESolver._solve`). The gain is modest at the meshes the arches use (the
factorization of a 32-element system is cheap beside the residuals): 3.5 Newton iterations per
step instead of 2.1 at about the same time per step (0.77 against 0.76 ms on the issue
specimen, ``python -m runs.studies.arrest_steps``), 63 s of CPU against 68 s there."""

CHECKPOINT_SCHEME = {
    "generalized-alpha": "one-leg-1",
    "midpoint": "one-leg-1",
    "generalized-alpha-endpoint": "endpoint-1",
    "radau3": "radau-2-1",
    "radau5": "radau-3-1",
}
"""Tag of each stepper's checkpoint layout (checkpoints of gyrorod 0.1 have none)."""


class StepEnd(NamedTuple):
    """The rod at the end of an accepted step, as the dense output needs it.

    t: dimensionless time; r, v: positions and velocity (r dofs); theta: angle dofs; N: the
    contact force (physical, unscaled; the stepper's output value at t). v and N may be None in
    the ends rebuilt from a checkpoint of an older version (only the latest end then has them).
    """

    t: float
    r: np.ndarray
    v: np.ndarray | None
    theta: np.ndarray
    N: np.ndarray | None


def dense_output(ends, T: float):
    """(r, v, theta, N) at T in [t_n, t_{n+1}], the latest step of ``ends`` (oldest first).

    Positions: the cubic Hermite interpolant of r and v at both ends of the step (interpolation
    error O(h^4), its derivative the velocity, O(h^3)); both end values are the scheme's, so
    the interpolant's error is the scheme's O(h^2) plus a higher-order term. theta: the
    quadratic through the latest three step ends (O(h^3); theta is algebraic, it has no
    derivative of its own to make a Hermite interpolant with). N: linear between the two ends
    (O(h^2), the multiplier's own order). Every interpolant reproduces the end values exactly
    and keeps the clamped values (equal at every end).
    """
    e0, e1 = ends[-2], ends[-1]
    h = e1.t - e0.t
    s = (T - e0.t) / h
    s2, s3 = s * s, s * s * s
    r = (
        (2 * s3 - 3 * s2 + 1) * e0.r
        + (s3 - 2 * s2 + s) * h * e0.v
        + (3 * s2 - 2 * s3) * e1.r
        + (s3 - s2) * h * e1.v
    )
    v = (6 * s2 - 6 * s) * (e0.r - e1.r) / h + (3 * s2 - 4 * s + 1) * e0.v + (3 * s2 - 2 * s) * e1.v
    pts = ends[-3:]
    theta = np.zeros_like(e1.theta)
    for j, pj in enumerate(pts):
        w = 1.0
        for m, pm in enumerate(pts):
            if m != j:
                w *= (T - pm.t) / (pj.t - pm.t)
        theta += w * pj.theta
    N = (1.0 - s) * e0.N + s * e1.N
    return r, v, theta, N


def _scaled_integrals(scale, *forms) -> list:
    """The integrals of ``forms``, each times ``scale``: the same as ``scale * (a + b)``.

    Without the Forms in between: UFL analyses every Form it constructs (a traversal of all
    its integrands), which was most of the step forms' set-up.
    """
    return [itg.reconstruct(scale * itg.integrand()) for f in forms for itg in f.integrals()]


class Stepper:
    """What every integrator shares.

    The discretization, the SNES problem of a step, the multiplier scale, and the
    extrapolating Newton predictor of theta and N.

    Args:
        disc: the discretization (its unknown ``disc.w`` is the step's unknown).
        physics: the terms in the forms.
        scheme: the generalized-alpha parameters.
        petsc_options: PETSc options without the ``rod_`` prefix.
    """

    name = ""

    def __init__(
        self,
        disc: RodDiscretization,
        physics: Physics,
        scheme: Scheme,
        petsc_options: dict | None = None,
    ):
        self.disc = disc
        self.physics = physics
        self.scheme = scheme
        self.petsc_options = dict(petsc_options or {})
        self.n_scale = 1.0
        self.s = fem.Constant(disc.mesh, 1.0)  # row and multiplier scale of the current step
        self._alg_hist = None  # ((theta, N) at n, (theta, N) at n - 1, h_{n-1})
        self._alg_last = None
        self._ends: tuple[StepEnd, ...] = ()  # the latest step ends, oldest first (at most 4)
        self.forms = None
        self.problem = None
        self.timer = None

    def _build(self, F):
        self.problem = self.disc.nonlinear_problem(F, petsc_options=self.petsc_options)
        policy = getattr(self.problem, "jacobian_policy", None)  # (the lean callbacks')
        if policy is not None:
            policy.reuse = JACOBIAN_REUSE
        self.timer = Timed(self.problem.solver)

    # -- the multiplier's scale --
    def set_n_scale(self, scale: float) -> None:
        """Rescale the unknown's N~ = s N to the scale ``scale``."""
        if scale != self.n_scale:
            self.disc.w.x.array[self.disc.idx_N] *= scale / self.n_scale
            self.n_scale = scale

    def _set_scale(self, s: float) -> None:
        if s != self.s.value:
            self.s.value = s
        self.set_n_scale(s)

    # -- the extrapolating predictor of the algebraic unknowns --
    def _algebraic(self):
        d = self.disc
        a = d.w.x.array
        return a[d.idx_t].copy(), a[d.idx_N] / self.n_scale

    def _predict_algebraic(self, h: float) -> None:
        """Theta and N (physical) by linear extrapolation from the last two steps."""
        if self._alg_hist is None:
            return
        d = self.disc
        a = d.w.x.array
        (th1, n1), (th0, n0), h_prev = self._alg_hist
        f = h / h_prev
        a[d.idx_t] = th1 + f * (th1 - th0)
        a[d.idx_N] = (n1 + f * (n1 - n0)) * self.n_scale

    def _commit_algebraic(self, h: float) -> None:
        cur = self._algebraic()
        prev = self._alg_hist[0] if self._alg_hist is not None else self._alg_last
        self._alg_hist = (cur, prev, h) if prev is not None else None
        self._alg_last = cur

    # -- interface --
    def start(self, rdd0: np.ndarray) -> None:
        """Start from the rest state in ``disc.w`` (N unscaled) with accelerations ``rdd0``."""
        raise NotImplementedError

    def prepare(self, h: float, T_new: float) -> None:
        """Set the step's constants, history and loads; write the Newton predictor into w."""
        raise NotImplementedError

    def commit(self, h: float, T_new: float) -> None:
        """Accept the converged step to T_new: advance the history."""
        raise NotImplementedError

    def change_step(self, h: float, h_prev: float) -> None:
        """Adapt the history to a step h after accepted steps h_prev (adaptive stepping)."""

    def save(self):
        """Everything a rejected attempt must not change (see :meth:`restore`)."""
        raise NotImplementedError

    def restore(self, saved) -> None:
        """Return to the state :meth:`save` returned."""
        raise NotImplementedError

    def error_norm(self, h: float, saved, tolerance: float) -> float:
        """The controlled local-error norm of the step just committed (<= 1: accept).

        Args:
            h: the step.
            saved: :meth:`save` taken before the step.
            tolerance: the local error per step allowed (absolute and relative).
        """
        raise NotImplementedError

    def velocity(self) -> np.ndarray:
        """V = dr/dT at the end of the latest step (r dofs)."""
        raise NotImplementedError

    def state(self, T: float) -> RodState:
        """The rod at the end of the latest step (``extra``: velocity_X, velocity_Y)."""
        return self._state(T, self.velocity())

    def _state(self, T: float, velocity: np.ndarray) -> RodState:
        """The RodState of the unknown now in ``disc.w``, with this velocity."""
        d = self.disc
        v = velocity.reshape(-1, 2)[d.order_r]
        return d.state(
            T, self.n_scale, extra={"velocity_X": v[:, 0].copy(), "velocity_Y": v[:, 1].copy()}
        )

    # -- dense output: the rod between step ends --
    def _end_multiplier(self) -> np.ndarray:
        """N (physical) at the end of the latest step, as the output gives it."""
        d = self.disc
        return d.w.x.array[d.idx_N] / self.n_scale

    def _record_end(self, T: float) -> None:
        """Remember the rod at the end of the step just committed (or the start) at T."""
        d = self.disc
        a = d.w.x.array
        end = StepEnd(
            float(T),
            a[d.idx_r].copy(),
            self.velocity().copy(),
            a[d.idx_t].copy(),
            self._end_multiplier().copy(),
        )
        self._ends = (*self._ends[-3:], end)

    @property
    def t_end(self) -> float:
        """The time of the latest step end."""
        return self._ends[-1].t

    def interpolate(self, T: float):
        """(r, v, theta, N physical) at T within the latest step (:func:`dense_output`)."""
        return dense_output(self._ends, T)

    @contextmanager
    def interpolated(self, T: float):
        """Within the block, ``disc.w`` holds the rod interpolated at T in the latest step.

        Yields the interpolated velocity (r dofs); the unknown is restored on exit, so the
        stepping continues untouched (assembling at the interpolated state, e.g. the energy,
        is allowed inside).
        """
        d = self.disc
        a = d.w.x.array
        keep = a.copy()
        r, v, theta, N = self.interpolate(T)
        a[d.idx_r] = r
        a[d.idx_t] = theta
        a[d.idx_N] = N * self.n_scale
        try:
            yield v
        finally:
            a[:] = keep

    def state_at(self, T: float) -> RodState:
        """The rod at T in [t_n, t_{n+1}] of the latest step: exact at its end, else dense."""
        if T >= self.t_end:
            return self.state(T)
        with self.interpolated(T) as v:
            return self._state(T, v)

    def checkpoint(self) -> dict:
        """The stepper's complete state as ``np.savez``-able arrays and numbers."""
        raise NotImplementedError

    def restore_checkpoint(self, ck: dict) -> None:
        """Continue from a :meth:`checkpoint` (``disc.w`` already holds its unknown)."""
        raise NotImplementedError

    def _ends_checkpoint(self) -> dict:
        ck = {}
        for i, e in enumerate(self._ends):
            ck[f"end{i}_t"], ck[f"end{i}_r"], ck[f"end{i}_theta"] = e.t, e.r, e.theta
            if e.v is not None:
                ck[f"end{i}_v"], ck[f"end{i}_N"] = e.v, e.N
        return ck

    def _ends_restore(self, ck: dict) -> bool:
        """The step ends of a checkpoint; False if it has none (an older version's)."""

        def arr(key):
            return np.array(ck[key], float) if key in ck else None

        self._ends = tuple(
            StepEnd(
                float(ck[f"end{i}_t"]),
                arr(f"end{i}_r"),
                arr(f"end{i}_v"),
                arr(f"end{i}_theta"),
                arr(f"end{i}_N"),
            )
            for i in range(4)
            if f"end{i}_t" in ck
        )
        return bool(self._ends)

    def _alg_checkpoint(self) -> dict:
        ck = {"alg_last_theta": self._alg_last[0], "alg_last_N": self._alg_last[1]}
        if self._alg_hist is not None:
            (th1, n1), (th0, n0), h_prev = self._alg_hist
            ck.update(alg_theta1=th1, alg_N1=n1, alg_theta0=th0, alg_N0=n0, alg_h=h_prev)
        return ck

    def _alg_restore(self, ck: dict) -> None:
        self._alg_last = (np.array(ck["alg_last_theta"]), np.array(ck["alg_last_N"]))
        self._alg_hist = None
        if "alg_h" in ck:
            self._alg_hist = (
                (np.array(ck["alg_theta1"]), np.array(ck["alg_N1"])),
                (np.array(ck["alg_theta0"]), np.array(ck["alg_N0"])),
                float(ck["alg_h"]),
            )


def position_error_norm(
    e: np.ndarray, q_old: np.ndarray, q_new: np.ndarray, tolerance: float
) -> float:
    """RMS over the dofs of e / (tol (1 + |q|)), |q| the larger of the old and new values.

    A local error per step (absolute and relative, both tol). Per step, not per unit time: a
    per-unit-time norm (e / h) asks every step to resolve the arrest's high-frequency ringing
    of the positions to tol per unit time, which after a violent snap meant steps of 1e-7 t*
    where 1e-5 t* resolve the motion; per step the global error grows like tol^(2/3).
    """
    w = tolerance * (1.0 + np.maximum(np.abs(q_old), np.abs(q_new)))
    return float(np.sqrt(np.mean((e / w) ** 2)))


ERROR_MODES = ("acoustic", "all")
"""The scene's ``discretization.error_modes`` values (:class:`AcousticFilter`)."""

ACOUSTIC_MAX_ELEMENTS = 500
"""Above this many elements the angles' estimate keeps every mode: the dense eigenproblem of
:class:`AcousticFilter` grows like elements^3 (setup 0.9 s at 500 elements, 5.6 s at 1000,
against 0.1 s without it, on a loaded machine)."""


class AcousticFilter:
    """The angles' local error restricted to the acoustic branch of their finite-element space.

    A P2 space on N elements carries 2N modes of theta (fewer by its clamped ends), in two
    branches (the dispersion analysis of higher-order elements, e.g. Thompson and Pinsky,
    Comput. Mech. 13, 255-275, 1994): the N lowest, the *acoustic* branch, approximate the
    rod's modes (the discrete frequencies of d2/dS2 are within 3 % of the exact ones up to
    mode N at N = 32), and the N above them, the *optical* branch, are the elements' internal
    oscillation, with frequency errors of 8 to 29 % (``tests/test_adaptive.py`` measures
    both). After an arch's arrest the step-by-step estimate of the angles is dominated by the
    ringing of the highest modes (README, Time integration, "After the arrest"), and resolving
    in time what the mesh does not resolve in space buys no accuracy: the angles' estimate is
    measured in the acoustic branch only, the M-orthogonal projection onto the N lowest
    eigenmodes of the theta space's int theta' phi' dS = lambda int theta phi dS, theta's
    clamped values fixed. The positions' estimate is unfiltered (a mode of wavenumber k moves r
    by about theta / k, so the optical branch hardly enters it). A cut lower than the branch
    is not safe: 8 or 16 sine modes of 32 elements' angles get a verification case's settled
    outcome wrong (``python -m runs.studies.arrest_steps --lowpass 8 16``).

    Args:
        disc: the discretization (serial: the projection is a dense matrix on the local dofs).
    """

    def __init__(self, disc: RodDiscretization):
        import scipy.linalg as sla

        V = disc.V_t
        u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        stiff = fem.assemble_matrix(fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx))
        mass = fem.assemble_matrix(fem.form(ufl.inner(u, v) * ufl.dx))
        # theta's clamped dofs: those of the discretization's Dirichlet conditions
        fixed = np.concatenate([bc.dof_indices()[0] for bc in disc.bcs])
        self.free = np.flatnonzero(~np.isin(disc.idx_t, fixed))
        n = self.free.size
        elements = disc.mesh.topology.index_map(disc.mesh.topology.dim).size_local
        self.modes = min(elements, n)
        K = stiff.to_dense()[np.ix_(self.free, self.free)]
        M = mass.to_dense()[np.ix_(self.free, self.free)]
        self.eigenvalues, phi = sla.eigh(K, M, subset_by_index=[0, self.modes - 1])
        self._phi = phi  # M-orthonormal: phi^T M phi = I
        self._phiTM = phi.T @ M

    def __call__(self, e: np.ndarray) -> np.ndarray:
        """``e`` (theta's dof order) projected onto the acoustic branch (zero at the clamps)."""
        out = np.zeros_like(e)
        out[self.free] = self._phi @ (self._phiTM @ e[self.free])
        return out


class VelocityProjection:
    """Project a velocity onto the tangent of the discrete inextensibility constraint.

    The position constraint at t_{n+1} leaves the velocity's constraint-violating part to the
    update formulas; at rho_inf = 1 (the midpoint rule) they carry it as an undamped
    step-to-step alternation, which the nonlinear constraint feeds every step and N shows
    (after an arch's arrest it grew to a tenth of N within 0.5 s). The cure of the SHAKE/RATTLE
    family (Andersen 1983): after the step, v <- v + d with d the mass-weighted least change
    that satisfies the constraint differentiated in time, r_t' = omega n(theta), with the
    angular velocity omega free:

        int m d . w + int mu . (w' - phi n(theta)) = 0,
        int nu . ((v + d)' - omega n(theta)) = 0,

    for all (w, phi, nu) in the rod's own mixed space (zero at the clamps), theta the step's
    new angle. The multiplier space is the rod's, so the tangent is exactly that of the
    discrete position constraint: a projection onto a nearby manifold instead (t . v' = 0 with
    a scalar multiplier) fought the position solve every step and cost N its convergence. One
    linear solve (MUMPS: the saddle point has zero blocks) the size of the step's Newton system.
    """

    def __init__(self, disc: RodDiscretization):
        self.disc = disc
        W = disc.W
        self.v = fem.Function(disc.V_r, name="velocity")
        self.q = fem.Function(W, name="q_new")
        d, om, mu = ufl.TrialFunctions(W)
        w, ph, nu = ufl.TestFunctions(W)
        th = ufl.split(self.q)[1]
        n = ufl.as_vector([-ufl.sin(th), ufl.cos(th)])
        m, dx = disc.coeffs.m, disc.dx

        def tangent(lam, u, o):  # int lam . (u' - o n(theta)): the constraint's linearization
            return ufl.inner(lam, u.dx(0) - o * n) * dx

        a = m * ufl.inner(d, w) * dx + tangent(mu, w, ph) + tangent(nu, d, om)
        L = -ufl.inner(nu, self.v.dx(0)) * dx
        self.problem = LinearProblem(
            a,
            L,
            bcs=disc.bcs_zero,
            petsc_options_prefix="rod_vproj_",
            petsc_options={
                "ksp_type": "preonly",
                "pc_type": "lu",
                "pc_factor_mat_solver_type": "mumps",
            },
        )

    def __call__(self, v: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The projected velocity (r dofs) for velocity v and the step's new unknowns q."""
        self.v.x.array[:] = v
        self.q.x.array[:] = q
        z = self.problem.solve()
        return v + z.x.array[self.disc.idx_r]


class GeneralizedAlpha(Stepper):
    """Generalized-alpha in its one-leg form (module docstring), rho_inf in [0, 1].

    Step n -> n+1, unknowns (r, theta, N~) with r = r_{n+1}, theta = theta_{n+1}::

        a_{n+1} = (r - r_n - h v_n - h^2 (1/2 - beta) a_n) / (beta h^2)       (Newmark)
        v_{n+1} = v_n + h ((1 - gamma) a_n + gamma a_{n+1})
        force, moment at   r_a = (1 - af) r + af r_n,  v_a, theta_a likewise,
                           acceleration a_m = (1 - am) a_{n+1} + am a_n,  loads at t_{n+1-af}
        constraint at      (r, theta)

    The contact moment is taken at theta_a with the step's multiplier, so the moment balance
    holds at one time level (taking it at another, e.g. the discrete gradient about the
    midpoint, costs an order at rho_inf < 1). Row and multiplier scale s = beta h^2 /
    (1 - alpha_m), the inverse of the mass block's coefficient.

    N output at t_{n+1}: the step multipliers N_s live at t_{n+1} - af h; the output extrapolates
    linearly from the last two of them (second order; the first step interpolates from the
    consistent N at T = 0).
    """

    name = "generalized-alpha"

    def __init__(self, disc, physics, scheme, petsc_options=None):
        super().__init__(disc, physics, scheme, petsc_options)
        msh = disc.mesh
        self.cb = fem.Constant(msh, 0.0)  # 1 / (beta h^2): a_{n+1} = cb r + a_hist
        self.cg = fem.Constant(msh, 0.0)  # gamma / (beta h): v_{n+1} = cg r + v_hist
        f = lambda V, n: fem.Function(V, name=n)  # noqa: E731
        self.r0, self.v0, self.a0 = f(disc.V_r, "r_n"), f(disc.V_r, "v_n"), f(disc.V_r, "a_n")
        self.a_hist, self.v_hist = f(disc.V_r, "a_hist"), f(disc.V_r, "v_hist")
        self.th0 = f(disc.V_t, "theta_n")
        am, af = scheme.alpha_m, scheme.alpha_f
        r, th, Nt = ufl.split(disc.w)
        a1 = self.cb * r + self.a_hist
        v1 = self.cg * r + self.v_hist
        tests = ufl.TestFunctions(disc.W)
        self.forms = rod_residual(
            ((1 - af) * r + af * self.r0, (1 - af) * th + af * self.th0, Nt / self.s),
            tests,
            disc.coeffs,
            physics,
            r_t=(1 - af) * v1 + af * self.v0,
            r_tt=(1 - am) * a1 + am * self.a0,
            dx=disc.dx,
        )
        self._build(
            ufl.Form(
                _scaled_integrals(self.s, self.forms.force, self.forms.moment)
                + list(inextensibility(r, th, tests[2], disc.dx).integrals())
            )
        )
        self.h = None  # the step the constants cb, cg are set for
        # rho_inf = 1 damps nothing: the velocity's constraint-violating part is projected out
        self.projection = VelocityProjection(disc) if scheme.rho_inf == 1.0 else None
        self.angle_filter: AcousticFilter | None = None  # (set by adaptive runs)
        self._reset()

    def _reset(self):
        self.T = 0.0
        self._N_prev = None  # (N physical, its time): the step multiplier before the last
        self._N_step = None  # (N physical, its time): the last step's multiplier
        self._a_prev = None  # a_{n-1}, for the shift of a_n when the step changes
        self._ends = ()

    # -- the scheme on arrays --
    @override
    def start(self, rdd0):
        d = self.disc
        a = d.w.x.array
        self.r0.x.array[:] = a[d.idx_r]
        self.v0.x.array[:] = 0.0
        self.a0.x.array[:] = rdd0
        self.th0.x.array[:] = a[d.idx_t]
        self.n_scale = 1.0
        self._reset()
        self._alg_hist = None
        self._alg_last = self._algebraic()
        self._N_prev = (self._alg_last[1].copy(), 0.0)  # the consistent N at T = 0
        self._record_end(0.0)

    @override
    def prepare(self, h, T_new):
        sc, d = self.scheme, self.disc
        if h != self.h:
            self.cb.value = 1.0 / (sc.beta * h * h)
            self.cg.value = sc.gamma / (sc.beta * h)
            self.h = h
        self._set_scale(sc.beta * h * h / (1.0 - sc.alpha_m))
        r0, v0, a0 = self.r0.x.array, self.v0.x.array, self.a0.x.array
        ah, vh = sc.newmark(h, r0, v0, a0)
        self.a_hist.x.array[:] = ah
        self.v_hist.x.array[:] = vh
        d.set_loads(T_new - sc.alpha_f * h)
        a = d.w.x.array
        a[d.idx_r] = r0 + h * v0 + 0.5 * h * h * a0  # constant acceleration; keeps the clamps
        self._predict_algebraic(h)

    @override
    def commit(self, h, T_new):
        sc, d = self.scheme, self.disc
        a = d.w.x.array
        r1 = a[d.idx_r].copy()
        self._a_prev = self.a0.x.array.copy()
        a1 = r1 * self.cb.value + self.a_hist.x.array
        v1 = r1 * self.cg.value + self.v_hist.x.array
        if self.projection is not None:
            v_proj = self.projection(v1, a)
            a1 += (v_proj - v1) / (sc.gamma * h)  # (keeps v_{n+1} = v_n + h (...) exact)
            v1 = v_proj
        self.a0.x.array[:] = a1
        self.v0.x.array[:] = v1
        self.r0.x.array[:] = r1
        self.th0.x.array[:] = a[d.idx_t]
        if self._N_step is not None:
            self._N_prev = self._N_step
        self._N_step = (a[d.idx_N] / self.n_scale, T_new - sc.alpha_f * h)
        self.T = T_new
        self._commit_algebraic(h)
        self._record_end(T_new)

    @override
    def change_step(self, h, h_prev):
        # a_n stands for the acceleration at t_n + (alpha_m - alpha_f) h: when h changes, move
        # it along the acceleration's slope, or every step change kicks a on the constrained
        # dofs and the error estimate chases the kick down to tiny steps
        if self._a_prev is None or h_prev is None:
            return
        sc = self.scheme
        a0 = self.a0.x.array
        a0 += (sc.alpha_m - sc.alpha_f) * (h - h_prev) * (a0 - self._a_prev) / h_prev

    @override
    def save(self):
        d = self.disc
        return (
            d.w.x.array.copy(),
            self.n_scale,
            self.r0.x.array.copy(),
            self.v0.x.array.copy(),
            self.a0.x.array.copy(),
            self.th0.x.array.copy(),
            self._alg_hist,
            self._alg_last,
            self._N_prev,
            self._N_step,
            self._a_prev,
            self.T,
            self._ends,
        )

    @override
    def restore(self, saved):
        d = self.disc
        d.w.x.array[:] = saved[0]
        self.n_scale = saved[1]
        for f, x in zip((self.r0, self.v0, self.a0, self.th0), saved[2:6], strict=True):
            f.x.array[:] = x
        (
            self._alg_hist,
            self._alg_last,
            self._N_prev,
            self._N_step,
            self._a_prev,
            self.T,
            self._ends,
        ) = saved[6:]

    @override
    def error_norm(self, h, saved, tolerance):
        """Local error of the positions and the angles, per unit time.

        e = |beta - 1/6| h^3 d3q (the Newmark position update's local error, Zienkiewicz and
        Xie 1991, with d3q the third time derivative) for q = r and q = theta, d3q from the
        third divided difference over the last four step ends. Only positions and angles
        enter: they are what a user reads and they are smooth through an arrest. Estimates
        built on the Newmark acceleration a (as e = (beta - 1/6) h^2 (a_{n+1} - a_n)) are not:
        the index-3 velocity satisfies the constraint only to O(h^2), and when the step drops
        that mismatch returns in a as O(mismatch / h), which such an estimate reads as error
        and answers with a smaller step, down to collapse. Nor does N enter, whose ringing
        after an arrest is no error of what the user reads. Until four step ends exist (the
        first steps of a run, which starts consistent at rest) the acceleration form is used.
        The norm is the larger of the two, each per step, the tolerance absolute and relative
        (:func:`position_error_norm`); the angles' in their acoustic branch when
        :attr:`angle_filter` is set (:class:`AcousticFilter`, ``discretization.error_modes``).
        """
        c = abs(self.scheme.beta - 1.0 / 6.0)
        r_old, th_old = saved[2], saved[5]
        r_new, th_new = self.r0.x.array, self.th0.x.array
        if len(self._ends) < 4:
            e = c * h * h * (self.a0.x.array - saved[4])
            return position_error_norm(e, r_old, r_new, tolerance)
        pts = self._ends[-4:]
        t = [p.t for p in pts]
        err = 0.0
        for field_, old, new in (("r", r_old, r_new), ("theta", th_old, th_new)):
            e = c * h**3 * _third_difference(t, [getattr(p, field_) for p in pts])
            if field_ == "theta" and self.angle_filter is not None:
                e = self.angle_filter(e)
            err = max(err, position_error_norm(e, old, new, tolerance))
        return err

    @override
    def velocity(self):
        return self.v0.x.array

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
    def state(self, T):
        d = self.disc
        a = d.w.x.array
        N_step = a[d.idx_N].copy()
        a[d.idx_N] = self.multiplier_end() * self.n_scale
        try:
            return super().state(T)
        finally:
            a[d.idx_N] = N_step

    @override
    def checkpoint(self):
        ck = {
            "scheme": CHECKPOINT_SCHEME[self.name],
            "n_scale": self.n_scale,
            "r": self.r0.x.array.copy(),
            "v": self.v0.x.array.copy(),
            "a": self.a0.x.array.copy(),
            "theta_n": self.th0.x.array.copy(),
            "T_stepper": self.T,
            **self._alg_checkpoint(),
        }
        for key, val in (("N_step", self._N_step), ("N_prev", self._N_prev)):
            if val is not None:
                ck[key], ck[key + "_time"] = val[0].copy(), val[1]
        if self._a_prev is not None:
            ck["a_prev"] = self._a_prev.copy()
        ck.update(self._ends_checkpoint())
        return ck

    @override
    def restore_checkpoint(self, ck):
        self.n_scale = float(ck["n_scale"])
        self.r0.x.array[:] = ck["r"]
        self.v0.x.array[:] = ck["v"]
        # gyrorod 0.1's midpoint checkpoints hold no a: at rho_inf = 1 the step does not use it
        self.a0.x.array[:] = ck["a"] if "a" in ck else 0.0
        self.th0.x.array[:] = ck["theta_n"]
        self.h = None
        self._reset()
        self.T = float(ck["T_stepper"] if "T_stepper" in ck else ck["T"])
        for key in ("N_step", "N_prev"):
            if key in ck:
                setattr(self, "_" + key, (np.array(ck[key], float), float(ck[key + "_time"])))
        self._a_prev = np.array(ck["a_prev"], float) if "a_prev" in ck else None
        if "alg_last_theta" in ck:
            self._alg_restore(ck)
        else:  # a gyrorod 0.1 midpoint checkpoint: no predictor history
            self._alg_last, self._alg_hist = self._algebraic(), None
        if not self._ends_restore(ck):
            # an older checkpoint (taken at a step end, when steps still landed on outputs):
            # (t, r, theta) of the three ends before the latest, then the latest in full
            self._ends = tuple(
                StepEnd(
                    float(ck[f"q_hist{i}_t"]),
                    np.array(ck[f"q_hist{i}_r"], float),
                    None,
                    np.array(ck[f"q_hist{i}_theta"], float),
                    None,
                )
                for i in range(3)
                if f"q_hist{i}_t" in ck
            )
            self._record_end(self.T)


class GeneralizedAlphaEndpoint(Stepper):
    """Generalized-alpha with every equation at t_{n+1} (Arnold and Bruls 2007).

    The force and moment balance and the constraint at t_{n+1} with the true acceleration
    rdd_{n+1}; the alpha weights live in the auxiliary acceleration a (``fem.generalized_alpha
    .FEHistory``). Row and multiplier scale 1 / c_a. See the module docstring for why it is
    no longer the default.
    """

    name = "generalized-alpha-endpoint"

    def __init__(self, disc, physics, scheme, petsc_options=None):
        super().__init__(disc, physics, scheme, petsc_options)
        self.history = FEHistory(scheme, disc.V_r)
        r = ufl.split(disc.w)[0]
        self.forms = disc.forms(
            physics, n_scale=self.s, r_t=self.history.velocity(r), r_tt=self.history.acceleration(r)
        )
        self._build(self.forms.residual(self.s))
        self._h_accepted = None

    @override
    def start(self, rdd0):
        d = self.disc
        self.history.initialize(d.w.x.array[d.idx_r].copy(), None, rdd0)
        self.n_scale = 1.0
        self._alg_hist = None
        self._alg_last = self._algebraic()
        self._ends = ()
        self._record_end(0.0)

    @override
    def prepare(self, h, T_new):
        d, hist = self.disc, self.history
        self._set_scale(self.scheme.row_scale(h))
        d.set_loads(T_new)
        hist.prepare(h)
        d.w.x.array[d.idx_r] = hist.predictor()
        self._predict_algebraic(h)

    @override
    def commit(self, h, T_new):
        d = self.disc
        self.history.commit(d.w.x.array[d.idx_r])
        self._commit_algebraic(h)
        self._record_end(T_new)

    @override
    def change_step(self, h, h_prev):
        # a_n is the acceleration at t_n + (alpha_m - alpha_f) h, not at t_n: a_n - rdd_n =
        # O(h). Rescale that offset to the new step, or every step change kicks the
        # constrained (index-3) dofs' a and the error estimate chases the kick.
        hist = self.history
        hist.a = hist.rdd + (hist.a - hist.rdd) * (h / h_prev)

    @override
    def save(self):
        d, hist = self.disc, self.history
        return (
            d.w.x.array.copy(),
            self.n_scale,
            hist.r.copy(),
            hist.v.copy(),
            hist.a.copy(),
            hist.rdd.copy(),
            self._alg_hist,
            self._alg_last,
            self._ends,
        )

    @override
    def restore(self, saved):
        d, hist = self.disc, self.history
        d.w.x.array[:] = saved[0]
        self.n_scale = saved[1]
        hist.r, hist.v, hist.a, hist.rdd = (x.copy() for x in saved[2:6])
        self._alg_hist, self._alg_last, self._ends = saved[6], saved[7], saved[8]

    @override
    def error_norm(self, h, saved, tolerance):
        """Zienkiewicz-Xie on the positions: e = (beta - 1/6) h^2 (a_{n+1} - a_n)."""
        hist = self.history
        e = (self.scheme.beta - 1.0 / 6.0) * h * h * (hist.a - saved[4])
        return position_error_norm(e, saved[2], hist.r, tolerance)

    @override
    def velocity(self):
        return self.history.v

    @override
    def checkpoint(self):
        hist = self.history
        return {
            "scheme": CHECKPOINT_SCHEME[self.name],
            "n_scale": self.n_scale,
            "r": hist.r.copy(),
            "v": hist.v.copy(),
            "a": hist.a.copy(),
            "rdd": hist.rdd.copy(),
            **self._alg_checkpoint(),
            **self._ends_checkpoint(),
        }

    @override
    def restore_checkpoint(self, ck):
        hist = self.history
        self.n_scale = float(ck["n_scale"])
        hist.r, hist.v, hist.a, hist.rdd = (np.array(ck[k], float) for k in ("r", "v", "a", "rdd"))
        hist.h = None  # prepare() resets c_v, c_a
        self._alg_restore(ck)
        if not self._ends_restore(ck):  # an older checkpoint, taken at a step end
            self._ends = ()
            self._record_end(float(ck.get("T_step", ck["T"])))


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


RADAU_SNES = {"snes_rtol": 1e-6, "snes_linesearch_type": "basic"}
"""SNES defaults of the Radau steppers (the scene's [solver.petsc] wins): with a kept
Jacobian the iteration converges linearly, and 1e-6 of the predictor's residual is far below
the step's truncation error (straight cantilever protocol, radau5, 8 elements, 45 ms: max
|dYm| 3.5278e-4 at rtol 1e-6, 3.5280e-4 at 1e-8 and 1e-10, with 361 / 463 / 547 Newton
iterations); the plain Newton update, as a modified Newton iteration wants."""

RADAU_JACOBIAN_AGE = 12
"""Newton iterations (across steps) one Jacobian and its LU factors serve in a Radau step.
The Jacobian changes slowly at a fixed step. On the same protocol (8 elements, 45 ms) a new
Jacobian at every iteration took 0.31 s, 3 iterations per Jacobian 0.22 s, 6 0.18 s, at the
same error; at 4 elements (best of three) 6 took 0.128 s, 12 0.126 s, 20 and 40 0.121 s, with
no step repeated for a stale matrix."""


class RadauIIA(Stepper):
    """Radau IIA with s stages for the constrained rod, stiffly accurate and L-stable.

    Order 2s - 1 for ODEs; measured in r (tests/test_radau.py): 3 for s = 2 and 4 for s = 3,
    where the index-3 constraint costs one. ``rho_inf`` does not apply.

    The rod as a first-order system in (r, v) with the algebraic theta and N. Unknowns of a
    step are the stage values (R_i, Theta_i, N~_i), i = 1..s, at t_n + c_i h, in one mixed
    space of 3s fields; with W = A^-1 the stage velocities and accelerations are
    V_i = sum_j W_ij (R_j - r_n) / h and A_i = sum_j W_ij (V_j - v_n) / h, and each stage
    satisfies the force and moment balance and the constraint at its own time and loads
    (collocation). Stiffly accurate: r_{n+1} = R_s, v_{n+1} = V_s, theta and N at t_{n+1} are
    the last stage's. Rows and multipliers scaled by h^2 as in generalized-alpha. Newton starts
    from the previous step's collocation polynomial extrapolated to the new stages; one SNES
    solve of the coupled 3s-field system per step (PETSc's LU), its Jacobian kept over
    ``RADAU_JACOBIAN_AGE`` Newton iterations across steps (a modified Newton iteration; a
    step that fails with it is repeated with a fresh one, a new step length assembles anew;
    a checkpoint records what it was assembled at, so a resumed run is bit for bit the
    uninterrupted one). Dense output: the collocation
    polynomial through (t_n, r_n) and the stages (theta likewise; N through the stages), the
    velocity its derivative. Fixed steps only (no embedded error estimate).
    """

    def __init__(self, disc, physics, scheme, petsc_options=None, stages: int = 3):
        super().__init__(disc, physics, scheme, petsc_options)
        import basix.ufl

        self.stages = s = int(stages)
        self.c, self.A = radau_tableau(s)
        self.Winv = np.linalg.inv(self.A)
        # the dense output's interpolation on the nodes (0, c) and, for N, on c
        self._vander_inv = (
            np.linalg.inv(np.vander(np.concatenate([[0.0], self.c]), increasing=True)),
            np.linalg.inv(np.vander(self.c, increasing=True)),
        )
        msh = disc.mesh
        sub = [disc.W.sub(i).ufl_element() for i in range(3)]
        self.Ws = fem.functionspace(msh, basix.ufl.mixed_element(sub * s))
        self.Z = fem.Function(self.Ws, name="stages")
        # per stage: the Z dofs of (r, theta, N), in the dof order of disc.V_r, V_t, V_N (so
        # that z[ir] and a[disc.idx_r] are the same field's values), from the dofmaps (cell by
        # cell, the same local numbering) rather than by collapsing nine sub-spaces
        self.idx = [
            tuple(
                self._stage_map(self.Ws.sub(3 * i + k), V)
                for k, V in enumerate((disc.V_r, disc.V_t, disc.V_N))
            )
            for i in range(s)
        ]
        f = lambda V, n: fem.Function(V, name=n)  # noqa: E731
        self.r0, self.v0 = f(disc.V_r, "r_n"), f(disc.V_r, "v_n")
        self.cw = [[fem.Constant(msh, 0.0) for _ in range(s)] for _ in range(s)]  # W_ij / h
        self.loads = [tuple(fem.Constant(msh, 0.0) for _ in range(3)) for _ in range(s)]
        parts = ufl.split(self.Z)
        R = [parts[3 * i] for i in range(s)]
        Th = [parts[3 * i + 1] for i in range(s)]
        Nt = [parts[3 * i + 2] for i in range(s)]
        tests = ufl.TestFunctions(self.Ws)
        V = [sum(self.cw[i][j] * (R[j] - self.r0) for j in range(s)) for i in range(s)]
        Acc = [sum(self.cw[i][j] * (V[j] - self.v0) for j in range(s)) for i in range(s)]
        integrals = []
        for i in range(s):
            C, E, w = self.loads[i]
            k = replace(disc.coeffs, C=C, E=E, w=w)
            ti = (tests[3 * i], tests[3 * i + 1], tests[3 * i + 2])
            fi = rod_residual(
                (R[i], Th[i], Nt[i] / self.s), ti, k, physics, r_t=V[i], r_tt=Acc[i], dx=disc.dx
            )
            # (the stage terms share every stage's unknowns through V and Acc: large to analyse)
            integrals += _scaled_integrals(self.s, fi.force, fi.moment)
            integrals += fi.constraint.integrals()
        F = ufl.Form(integrals)
        self.forms = fi
        bcs, _ = disc._boundary_conditions(self.Ws, [(3 * i, 3 * i + 1) for i in range(s)])
        self.problem = disc.nonlinear_problem(
            F, w=self.Z, bcs=bcs, petsc_options={**RADAU_SNES, **self.petsc_options}
        )
        policy = self.problem.jacobian_policy
        policy.max_age = RADAU_JACOBIAN_AGE
        policy.on_assemble = self._jacobian_snapshot
        self._jac = None  # what the kept Jacobian was assembled at (for checkpoints)
        self.timer = Timed(self.problem.solver)
        self.h = None
        self.T = 0.0
        self._a_end = None  # acceleration at the latest step end (the first predictor)
        self._stage_hist = None  # (t_n, h, r_n, [R_i], theta_n, [Theta_i], [N_i physical])
        self._dense = None  # coefficients of the latest step's dense output (None: not yet)

    @staticmethod
    def _stage_map(sub, V) -> np.ndarray:
        """Indices into the stage unknown of ``sub``'s dofs, in the order of the collapsed V."""
        bs = V.dofmap.bs
        lists = [sub.dofmap.list] if bs == 1 else [sub.sub(k).dofmap.list for k in range(bs)]
        out = np.empty(V.dofmap.index_map.size_local * bs, dtype=np.int32)
        for k, lst in enumerate(lists):
            out[bs * V.dofmap.list.ravel() + k] = lst.ravel()
        return out

    def _jacobian_snapshot(self) -> None:
        """Remember what the Jacobian being assembled depends on.

        The unknown, the history, the loads and h, so that a resumed run rebuilds the same
        kept Jacobian (bit-for-bit resume).
        """
        self._jac = {
            "jac_Z": self.Z.x.array.copy(),
            "jac_r0": self.r0.x.array.copy(),
            "jac_v0": self.v0.x.array.copy(),
            "jac_h": self.h,
            "jac_loads": np.array([[c.value for c in ld] for ld in self.loads], float),
        }

    def _set_h(self, h: float) -> None:
        for i in range(self.stages):
            for j in range(self.stages):
                self.cw[i][j].value = self.Winv[i, j] / h
        self.h = h

    # -- arrays of the stage unknown --
    def _stage_arrays(self):
        z = self.Z.x.array
        return (
            [z[ir].copy() for ir, _, _ in self.idx],
            [z[it].copy() for _, it, _ in self.idx],
            [z[iN] / self.n_scale for _, _, iN in self.idx],
        )

    @override
    def start(self, rdd0):
        d = self.disc
        a = d.w.x.array
        self.r0.x.array[:] = a[d.idx_r]
        self.v0.x.array[:] = 0.0
        self._a_end = np.array(rdd0, float)
        self.n_scale = 1.0
        self.T = 0.0
        self.h = None
        self._stage_hist = None
        self._ends = ()
        self._record_end(0.0)

    def _loads_at(self, t0, h):
        for (C, E, w), ci in zip(self.loads, self.c, strict=True):
            C.value, E.value, w.value = self.disc.problem.loads(t0 + ci * h)

    @override
    def prepare(self, h, T_new):
        d = self.disc
        t0 = T_new - h
        if h != self.h:
            self._set_h(h)
            self.problem.jacobian_policy.stale()  # (the Jacobian depends on h)
        self._set_scale(h * h)
        self._loads_at(t0, h)
        d.set_loads(T_new)
        z = self.Z.x.array
        end = self._ends[-1]
        if self._stage_hist is None:  # from rest: Taylor with the consistent acceleration
            for ci, (ir, it, iN) in zip(self.c, self.idx, strict=True):
                tau = ci * h
                z[ir] = end.r + tau * end.v + 0.5 * tau * tau * self._a_end
                z[it] = end.theta
                z[iN] = end.N * self.n_scale
            return
        # the previous step's collocation polynomial, extrapolated to the new stage times
        for ci, (ir, it, iN) in zip(self.c, self.idx, strict=True):
            r, _, th, N = self.interpolate(t0 + ci * h)
            z[ir], z[it], z[iN] = r, th, N * self.n_scale

    @override
    def set_n_scale(self, scale):
        if scale != self.n_scale:
            f = scale / self.n_scale
            for _, _, iN in self.idx:
                self.Z.x.array[iN] *= f
            self.disc.w.x.array[self.disc.idx_N] *= f
            self.n_scale = scale

    @override
    def commit(self, h, T_new):
        d = self.disc
        Rs, Ths, Ns = self._stage_arrays()
        r0 = self.r0.x.array.copy()
        th0 = self._ends[-1].theta
        Vs = [
            sum(self.Winv[i, j] * (Rs[j] - r0) for j in range(self.stages)) / h
            for i in range(self.stages)
        ]
        v0 = self.v0.x.array
        acc_end = sum(self.Winv[-1, j] * (Vs[j] - v0) for j in range(self.stages)) / h
        self._stage_hist = (T_new - h, h, r0, Rs, th0, Ths, Ns)
        self._dense = None
        self.r0.x.array[:] = Rs[-1]
        self.v0.x.array[:] = Vs[-1]
        self._a_end = acc_end
        a = d.w.x.array
        a[d.idx_r] = Rs[-1]
        a[d.idx_t] = Ths[-1]
        a[d.idx_N] = Ns[-1] * self.n_scale
        self.T = T_new
        self._record_end(T_new)

    @override
    def interpolate(self, T):
        """The collocation polynomial of the latest step at T (class docstring).

        Its coefficients in x = (T - t_n) / h are computed once per step (a Vandermonde solve
        on the s + 1 nodes), then each output is a Horner evaluation.
        """
        tp, hp = self._stage_hist[0], self._stage_hist[1]
        if self._dense is None:
            self._dense = self._dense_coefficients()
        cr, cth, cN = self._dense
        x = (T - tp) / hp
        r, th, N = cr[-1].copy(), cth[-1].copy(), cN[-1].copy()
        v = (len(cr) - 1) * cr[-1]
        for k in range(len(cr) - 2, -1, -1):
            r = r * x + cr[k]
            th = th * x + cth[k]
            if k >= 1:
                v = v * x + k * cr[k]
        for k in range(len(cN) - 2, -1, -1):
            N = N * x + cN[k]
        return r, v / hp, th, N

    def _dense_coefficients(self):
        """Monomial coefficients (in x = (T - t_n) / h, lowest first) of r, theta, N."""
        _, _, rp, Rp, thp, Thp, Np = self._stage_hist
        Vinv, VinvN = self._vander_inv
        cr = Vinv @ np.array([rp, *Rp])
        cth = Vinv @ np.array([thp, *Thp])
        cN = VinvN @ np.array(Np)
        return cr, cth, cN

    @override
    def save(self):
        d = self.disc
        return (
            d.w.x.array.copy(),
            self.Z.x.array.copy(),
            self.n_scale,
            self.r0.x.array.copy(),
            self.v0.x.array.copy(),
            self._a_end,
            self._stage_hist,
            self.T,
            self._ends,
        )

    @override
    def restore(self, saved):
        d = self.disc
        d.w.x.array[:] = saved[0]
        self.Z.x.array[:] = saved[1]
        self.n_scale = saved[2]
        self.r0.x.array[:] = saved[3]
        self.v0.x.array[:] = saved[4]
        self._a_end, self._stage_hist, self.T, self._ends = saved[5:]
        self._dense = None

    @override
    def error_norm(self, h, saved, tolerance):
        raise NotImplementedError("Radau IIA steps are fixed (no embedded error estimate)")

    @override
    def velocity(self):
        return self.v0.x.array

    @override
    def checkpoint(self):
        ck = {
            "scheme": CHECKPOINT_SCHEME[self.name],
            "n_scale": self.n_scale,
            "r": self.r0.x.array.copy(),
            "v": self.v0.x.array.copy(),
            "a_end": self._a_end.copy(),
            "T_stepper": self.T,
            "Z": self.Z.x.array.copy(),
            "h": np.nan if self.h is None else self.h,
            **self._ends_checkpoint(),
        }
        reuse = self.problem.jacobian_policy
        if self._jac is not None and reuse.age is not None:
            ck.update(self._jac, jac_age=reuse.age)
        if self._stage_hist is not None:
            tp, hp, rp, Rp, thp, Thp, Np = self._stage_hist
            ck.update(
                stage_t=tp,
                stage_h=hp,
                stage_r=rp,
                stage_theta=thp,
                stage_R=np.array(Rp),
                stage_Theta=np.array(Thp),
                stage_N=np.array(Np),
            )
        return ck

    @override
    def restore_checkpoint(self, ck):
        self.n_scale = float(ck["n_scale"])
        self.r0.x.array[:] = ck["r"]
        self.v0.x.array[:] = ck["v"]
        self._a_end = np.array(ck["a_end"], float)
        self.T = float(ck["T_stepper"])
        self.h = None
        reuse = self.problem.jacobian_policy
        reuse.stale()
        if "jac_age" in ck:  # rebuild the kept Jacobian as it was assembled, and its age
            self.Z.x.array[:] = ck["jac_Z"]
            self.r0.x.array[:] = ck["jac_r0"]
            self.v0.x.array[:] = ck["jac_v0"]
            for ld, vals in zip(self.loads, np.asarray(ck["jac_loads"]), strict=True):
                for c, v in zip(ld, vals, strict=True):
                    c.value = float(v)
            self._set_h(float(ck["jac_h"]))
            self.s.value = float(ck["jac_h"]) ** 2  # (the row scale of that step)
            self.problem.assemble_jacobian_now()
            self._jac = {k: ck[k] for k in ("jac_Z", "jac_r0", "jac_v0", "jac_h", "jac_loads")}
            reuse.age = int(ck["jac_age"])
            self.r0.x.array[:] = ck["r"]
            self.v0.x.array[:] = ck["v"]
        if not np.isnan(float(ck.get("h", np.nan))):
            self._set_h(float(ck["h"]))  # (the step it was at: no new Jacobian for it)
        self.Z.x.array[:] = ck["Z"]
        self._stage_hist = None
        self._dense = None
        if "stage_t" in ck:
            self._stage_hist = (
                float(ck["stage_t"]),
                float(ck["stage_h"]),
                np.array(ck["stage_r"], float),
                list(np.array(ck["stage_R"])),
                np.array(ck["stage_theta"], float),
                list(np.array(ck["stage_Theta"])),
                list(np.array(ck["stage_N"])),
            )
        self._ends_restore(ck)


def _third_difference(t, y):
    """6 y[t0, t1, t2, t3], the third divided difference: about d3y/dt3 for smooth y."""
    d01, d12, d23 = ((y[i + 1] - y[i]) / (t[i + 1] - t[i]) for i in range(3))
    d012, d123 = (d12 - d01) / (t[2] - t[0]), (d23 - d12) / (t[3] - t[1])
    return 6.0 * (d123 - d012) / (t[3] - t[0])


def make_stepper(
    integrator: str,
    disc: RodDiscretization,
    physics: Physics,
    rho_inf: float,
    petsc_options: dict | None = None,
) -> Stepper:
    """The stepper of a scene's ``discretization.integrator`` (``midpoint``: rho_inf = 1).

    Raises:
        ValueError: for an unknown integrator or rho_inf outside [0, 1].
    """
    if integrator not in INTEGRATORS:
        raise ValueError(
            f"integrator: {integrator!r} is not one of " + ", ".join(repr(i) for i in INTEGRATORS)
        )
    if integrator == "midpoint":
        rho_inf = 1.0
    scheme = Scheme(rho_inf)
    if integrator in FIXED_STEP_INTEGRATORS:
        st = RadauIIA(
            disc, physics, scheme, petsc_options, stages=2 if integrator == "radau3" else 3
        )
    else:
        cls = (
            GeneralizedAlphaEndpoint
            if integrator == "generalized-alpha-endpoint"
            else GeneralizedAlpha
        )
        st = cls(disc, physics, scheme, petsc_options)
    st.name = integrator
    return st
