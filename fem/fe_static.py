"""The FE rod's static solves: the rest state, the consistent start, quasi-static load steps.

One static SNES problem (the forms of ``forms.rod`` with inertia, damping and Coriolis switched
off: those terms are not assembled) serves the rest state of every run and the outputs of a
quasi-static run; the consistent start of a dynamic run is one linear solve of its own.
"""

from __future__ import annotations

from dataclasses import replace

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import NonlinearProblem

from fem.discretization import RodDiscretization
from fem.newton import FALLBACK_LU, OPTIONS_PREFIX, NewtonSolve, Timed, configure_snes, reason_name
from fem.problem import RodState, SolverError
from forms.physics import Physics
from forms.rod import initial_acceleration_residual


class StaticSolve:
    """The static problem of the FE rod and the solves made with it.

    Args:
        disc: the discretization (its unknown is the solves' unknown).
        physics: the problem's switches (the static forms keep the load terms only).
        petsc_options: PETSc options without the ``rod_`` prefix.
        newton: the solver's Newton solve (its fallbacks and statistics).
        max_bisections: quasi-static: load bisections of a failed step before giving up.
    """

    def __init__(
        self,
        disc: RodDiscretization,
        physics: Physics,
        petsc_options: dict,
        newton: NewtonSolve,
        max_bisections: int = 8,
    ):
        self.disc = disc
        self.physics = physics
        self.petsc_options = petsc_options
        self.newton = newton
        self.max_bisections = max_bisections
        static = replace(Physics.of(physics), coriolis=False, damping=False, inertia=False)
        self.forms = disc.forms(static)
        self.problem = disc.nonlinear_problem(self.forms.residual(), petsc_options=petsc_options)
        self.timer = Timed(self.problem.solver)

    def rest_state(self) -> RodState:
        """The unloaded equilibrium, left in the unknown (N unscaled).

        The *discrete* equilibrium at C = E = 0, a static SNES solve started from the
        interpolated natural shape (cantilever; it converges in one or two iterations and moves
        the nodes by O(h^4): the interpolant of the exact shape does not satisfy X' = cos(theta)
        against DG1 exactly) or from the S.M.'s mode-1 guess (arch). A dynamic run without
        loads therefore stays at rest to round-off.
        """
        d = self.disc
        d.w.x.array[:] = d.rest_guess()
        for c in (d.coeffs.C, d.coeffs.E, d.coeffs.w):
            c.value = 0.0
        self.newton(self.problem, self.timer, 0, 0.0)
        return d.state(0.0, 1.0)

    def continue_to(self, Ta: float, Tb: float, k: int, stats: dict, depth: int = 0) -> None:
        """Static solve at loads(Tb) from the solution at Ta; on failure bisect [Ta, Tb]."""
        d = self.disc
        backup = d.w.x.array.copy()
        d.set_loads(Tb)
        try:
            self.newton(self.problem, self.timer, k, Tb)
            stats["steps"] += 1
        except SolverError:
            if depth >= self.max_bisections or Tb == Ta:
                raise
            d.w.x.array[:] = backup
            Tm = 0.5 * (Ta + Tb)
            self.continue_to(Ta, Tm, k, stats, depth + 1)
            self.continue_to(Tm, Tb, k, stats, depth + 1)

    def consistent_start(self, enabled: bool = True) -> np.ndarray:
        """Initial accelerations (returned) and N at T = 0 (unscaled, written into the unknown).

        From the rest state in the unknown: the force balance, the moment balance and the
        constraint differentiated twice in time, one linear solve. Zero accelerations if no
        load acts at T = 0 or if not ``enabled`` (an inconsistent start, for studies).
        """
        d, p = self.disc, self.disc.problem
        C, E, _ = p.loads(0.0)
        r0 = d.w.x.array[d.idx_r].copy()
        if (C == 0.0 and E == 0.0) or not enabled:
            return np.zeros_like(r0)
        z = fem.Function(d.W, name="accelerations")
        F = initial_acceleration_residual(
            ufl.split(d.w),
            ufl.as_vector([0.0, 0.0]),
            0.0,
            ufl.split(z),
            ufl.TestFunctions(d.W),
            d.coeffs,
            self.physics,
            dx=d.dx,
        )
        d.set_loads(0.0)
        J = ufl.derivative(F, z, ufl.TrialFunction(d.W))
        # Linear in z: one linear solve (ksponly) under its own prefix rod_init_, with the
        # user's linear-solver options.
        prob = NonlinearProblem(
            F, z, bcs=d.bcs_zero, J=J, petsc_options_prefix=OPTIONS_PREFIX + "init_"
        )
        configure_snes(
            prob.solver,
            {
                "pc_factor_mat_solver_type": FALLBACK_LU,  # one solve
                **self.petsc_options,
                "snes_type": "ksponly",
            },
        )
        prob.solve()
        reason = prob.solver.getConvergedReason()
        if reason <= 0:
            raise SolverError(
                "consistent initial acceleration: SNES did not converge",
                step=0,
                T=0.0,
                reason=reason_name(reason),
            )
        d.w.x.array[d.idx_N] = z.x.array[d.idx_N]  # N at T = 0 (unscaled)
        return z.x.array[d.idx_r].copy()
