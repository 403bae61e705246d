"""Velocity projection (RATTLE): the velocity onto the tangent of the discrete constraint.

At rho_inf = 1 generalized-alpha damps nothing, and the velocity's constraint-violating part,
which the update formulas carry from step to step, is projected out after every step
(:class:`VelocityProjection`); ``fem.steppers.scheme.Scheme.projected`` moves the acceleration
with it.
"""

from __future__ import annotations

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import LinearProblem

from fem.discretization import RodDiscretization


class VelocityProjection:
    """Project a velocity onto the tangent of the discrete inextensibility constraint.

    The position constraint at t_{n+1} leaves the velocity's constraint-violating part to the
    update formulas; at rho_inf = 1 (the midpoint rule) they carry it as an undamped
    step-to-step alternation, which the nonlinear constraint feeds every step and N shows
    (after an arch's arrest it grows to a visible part of N). The cure of the SHAKE/RATTLE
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
