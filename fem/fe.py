"""Finite-element solver of the rotating rod: mixed P2-P2-DG1, generalized-alpha, PETSc SNES.

Discretization
    Mesh: the reference configuration S in [0, 1], ``elements`` uniform cells (never moved).
    Unknowns: positions r = (X, Y) in P_k, tangent angle theta in P_k, contact force
    N = (N_X, N_Y) in DG_{k-1} (``fem.spaces.recommended_pair``; k = ``degree``, default 2). The
    weak form is ``forms.rod``. Dirichlet conditions: clamp at S = 1 (X = 1, Y = 0, theta = 0);
    the arch also clamps S = 0 (X = chi, Y = 0, theta = 0); the cantilever's free end is natural
    (N(0) = 0, theta'(0) = kappa0(0)).
    Sections: b(S) = thickness^3, m(S) = thickness, kappa0(S) enter as UFL expressions of the
    coordinate (``fem.Constant`` for uniform and linear profiles, so a new value never
    recompiles); profiles given as arbitrary callables are interpolated into P4.

Time stepping (inertia on)
    One time loop for every integrator (``fem.integrators``: the stepper substitutes its update
    formulas into the forms once; a step is prepare -> one SNES Newton solve (PETSc's LU,
    MUMPS as the fallback) -> commit). The default is generalized-alpha in its one-leg form
    (Chung-Hulbert parameters from rho_inf in [0, 1]; rho_inf = 1 is the implicit midpoint
    rule), chosen on the study ``python -m runs.studies.integrators``. Rows and multiplier are
    scaled by the step (the Jacobian stays O(1) as the step shrinks); the SNES tolerances are
    for the scaled residual. The start is consistent: if the loads at T = 0 do not vanish, the
    initial accelerations and contact force come from one linear solve (force balance, moment
    balance and the constraint differentiated twice in time) at the rest state. Newton starts
    from a predictor: constant acceleration for r, linear extrapolation of theta and N from the
    last two steps.
    Fixed steps (default): ``time_step`` at most, the interval between breakpoints cut into
    equal steps; a step whose SNES solve fails is retried as two half steps
    (``max_step_halvings`` levels) before SolverError is raised.
    Adaptive steps (``adaptive=True``): after each converged step the stepper estimates the
    local error of the positions and the angles per step (``Stepper.error_norm``; the global
    error grows like ``tolerance``^(2/3)); the step is accepted if the norm is <= 1, else
    rejected and repeated; next step h clip(0.9 norm^(-1/3), 0.2, 2) (no growth right after a
    rejection), limited to [min_step, max_step], shortened to land on every breakpoint (split
    in two when a single step would leave a sliver). A failed SNES solve cuts the step by 4
    and retries (``max_step_halvings`` times) before SolverError is raised. ``time_step`` is
    the first step.
    Energy (``energy=True``): the kinetic and bending energy and the work of each load are
    accumulated over the accepted steps (``fem.energy``).

Dense output
    Steps land on the problem's breakpoints and the end only; an output time inside a step is
    interpolated at the scheme's order (``fem.integrators.dense_output``: cubic Hermite in r
    from r and v at both step ends, theta quadratic through the latest three step ends, N
    linear; the energy balance at the interpolated state), so ``output.interval`` does not cap
    the step. A checkpoint holds the latest step ends and the loop's position, so a resumed
    run interpolates the outputs left in its step and takes the same steps.

Quasi-static (inertia off)
    No inertia, damping or Coriolis term is in the form; one static SNES solve per output time,
    continuing from the previous solution (if it fails, the load interval is bisected, up to
    8 levels, before SolverError is raised).

Output (``RodState``)
    S: sorted coordinates of the position dofs (vertices and, for P2, midpoints); X, Y, theta:
    their nodal values. NX, NY and kappa = theta' are discontinuous for P2-P2-DG1: each is
    evaluated in every cell at the position nodes and averaged over the cells sharing a node
    (the two one-sided values at a vertex, the single value at a midpoint). ``extra`` holds
    ``velocity_X``, ``velocity_Y`` (dynamic runs) on the same nodes.

PETSc options: prefix ``rod_``. Defaults (``fem.discretization``) < the ``petsc_options`` dict
(keys without the prefix, the scene's ``[solver.petsc]``) < anything already in the PETSc options
database, e.g. ``-rod_snes_monitor`` given on the command line through ``petsc4py.init``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator

import dolfinx_solver  # noqa: F401  (must come before dolfinx / petsc4py)
from petsc4py import PETSc

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import NonlinearProblem

from fem.discretization import (
    DEFAULT_PETSC_OPTIONS,  # noqa: F401  (re-exported)
    FALLBACK_LU,
    OPTIONS_PREFIX,
    RodDiscretization,
    Timed,
    configure_snes,
    reason_name,
)
from fem.energy import EnergyMeter
from fem.integrators import (
    ACOUSTIC_MAX_ELEMENTS,
    CHECKPOINT_SCHEME,
    ERROR_MODES,
    FIXED_STEP_INTEGRATORS,
    INTEGRATORS,
    AcousticFilter,
    make_stepper,
)
from fem.problem import Physics, RodProblem, RodState, SolverError, check_resume
from fem.spaces import ElementPair, recommended_pair
from forms.rod import initial_acceleration_residual


class FESolver:
    """Mixed finite-element solver of a :class:`fem.problem.RodProblem`.

    Args:
        problem: the dimensionless problem.
        elements: number of uniform cells on S in [0, 1].
        time_step: maximal dimensionless step (units of t*); steps are shortened to land on
            ``problem.breakpoints`` (outputs between step ends are interpolated).
        rho_inf: generalized-alpha spectral radius at infinity, in [0, 1].
        petsc_options: PETSc options without the ``rod_`` prefix (the scene's [solver.petsc]).
        degree: k of the P_k - P_k - DG_{k-1} pair.
        pair: another :class:`fem.spaces.ElementPair` (for studies; overrides ``degree``).
        consistent_start: compute consistent initial accelerations and N when the loads at
            T = 0 do not vanish (default); False starts from rest with zero acceleration (an
            inconsistent start, kept for studies of the multiplier's transient).
        max_step_halvings: a dynamic step whose SNES solve fails is retried as two half steps,
            recursively up to this depth (0: raise at the first failure). Adaptive: the number
            of cuts (by ``SNES_CUT``) of one step after SNES failures.
        adaptive: variable steps by local error control (module docstring); ``time_step`` is
            then the first step.
        tolerance: absolute and relative tolerance of the local error per step of the
            positions and angles (dimensionless; the global error grows like tol^(2/3)).
        min_step, max_step: dimensionless step limits (default 1e-10 max(1, T_end) and none);
            an error above tolerance at min_step raises SolverError.
        integrator: one of ``fem.integrators.INTEGRATORS`` (module docstring there):
            "generalized-alpha" (default), "generalized-alpha-endpoint", "midpoint",
            "radau3", "radau5" (Radau IIA with 2 and 3 stages; fixed steps only).
        error_modes: adaptive, generalized-alpha: "acoustic" (default) measures the angles'
            local error in the acoustic branch of their space only
            (:class:`fem.integrators.AcousticFilter`; up to ``ACOUSTIC_MAX_ELEMENTS``
            elements, every mode above), "all" in every mode.
        max_steps: step budget (None: unlimited). Fixed steps: a run that needs more raises
            SolverError before its first step; adaptive: when the budget is spent (a step size
            collapsing without rejections would otherwise look like a hang).
        energy: accumulate the energy balance (``fem.energy``); states then carry
            ``extra["energy"]``.

    Attributes:
        stepper: the :class:`fem.integrators.Stepper` of the dynamic runs (None if inertia is
            off).
        stats (of the latest ``solve`` run): steps (accepted), newton_iterations (total),
            newton_max (per solve),
            snes_failures (failed solves, including those retried), angle_error_modes (the
            modes of theta the adaptive estimate measures: their number, or "all"), step_halvings,
            rejected_error, rejected_snes (adaptive: steps repeated for error / SNES failure),
            min_step, max_step (accepted step lengths), wall_time,
            setup_time, assembly_time (residual and Jacobian callbacks), solve_time (SNES
            minus assembly: LU, line search, ...), other_time (predictor, history, output).
    """

    def __init__(
        self,
        problem: RodProblem,
        elements: int = 64,
        time_step: float = 0.01,
        rho_inf: float = 0.8,
        petsc_options: dict | None = None,
        degree: int = 2,
        *,
        pair: ElementPair | None = None,
        consistent_start: bool = True,
        max_step_halvings: int = 4,
        adaptive: bool = False,
        tolerance: float = 1e-4,
        min_step: float | None = None,
        max_step: float | None = None,
        max_steps: int | None = None,
        integrator: str = "generalized-alpha",
        error_modes: str = "acoustic",
        energy: bool = False,
        comm=None,
    ):
        if not (isinstance(elements, (int, np.integer)) and elements >= 1):
            raise ValueError(f"elements: {elements!r} must be a positive integer")
        if not (time_step > 0 and math.isfinite(time_step)):
            raise ValueError(f"time_step: {time_step!r} must be positive")
        if not (0.0 <= rho_inf <= 1.0):
            raise ValueError(f"rho_inf: {rho_inf!r} is out of range; allowed [0, 1]")
        if integrator not in INTEGRATORS:
            raise ValueError(
                f"integrator: {integrator!r} is not one of "
                + ", ".join(repr(i) for i in INTEGRATORS)
            )
        if error_modes not in ERROR_MODES:
            raise ValueError(
                f"error_modes: {error_modes!r} is not one of "
                + ", ".join(repr(m) for m in ERROR_MODES)
            )
        if not (tolerance > 0 and math.isfinite(tolerance)):
            raise ValueError(f"tolerance: {tolerance!r} must be positive")
        if adaptive and integrator in FIXED_STEP_INTEGRATORS:
            raise ValueError(
                f"integrator: {integrator!r} has fixed steps only (no local error "
                "estimate); allowed with adaptive: "
                + ", ".join(repr(i) for i in INTEGRATORS if i not in FIXED_STEP_INTEGRATORS)
            )
        if max_steps is not None and not (int(max_steps) >= 1):
            raise ValueError(f"max_steps: {max_steps!r} must be a positive integer")
        t0 = time.perf_counter()
        self.problem = problem
        self.elements = int(elements)
        self.time_step = float(time_step)
        self.rho_inf = float(rho_inf)
        self.petsc_options = dict(petsc_options or {})
        self.consistent_start = bool(consistent_start)
        self.max_bisections = 8  # quasi-static: load bisections before giving up
        self.max_step_halvings = max_step_halvings
        self.adaptive = bool(adaptive)
        self.tolerance = float(tolerance)
        self.integrator = integrator
        self.max_steps = None if max_steps is None else int(max_steps)
        self.min_step = None if min_step is None else float(min_step)
        self.max_step = None if max_step is None else float(max_step)
        if self.min_step is not None and not self.min_step > 0:
            raise ValueError(f"min_step: {min_step!r} must be positive")
        if self.max_step is not None and not self.max_step > 0:
            raise ValueError(f"max_step: {max_step!r} must be positive")
        if (
            self.min_step is not None
            and self.max_step is not None
            and self.min_step > self.max_step
        ):
            raise ValueError("min_step must not exceed max_step")
        self.pair = pair or recommended_pair(degree)
        self.disc = d = RodDiscretization(problem, elements, self.pair, comm)
        self.physics = Physics.of(problem)
        self.stats = dict(
            angle_error_modes="all",
            steps=0,
            newton_iterations=0,
            newton_max=0,
            snes_failures=0,
            step_halvings=0,
            rejected_error=0,
            rejected_snes=0,
            jacobian_refreshes=0,
            min_step=None,
            max_step=None,
            wall_time=0.0,
            setup_time=0.0,
            assembly_time=0.0,
            solve_time=0.0,
            other_time=0.0,
        )
        self._static = None
        self._fallback_ok: dict[int, bool] = {}
        self._rest: RodState | None = None
        self.stepper = None
        self.energy = None
        if problem.inertia:
            self.stepper = make_stepper(integrator, d, self.physics, rho_inf, self.petsc_options)
            self.dynamic_forms = self.stepper.forms
            if (
                self.adaptive
                and error_modes == "acoustic"
                and hasattr(self.stepper, "angle_filter")
                and elements <= ACOUSTIC_MAX_ELEMENTS
            ):
                self.stepper.angle_filter = AcousticFilter(d)
                self.stats["angle_error_modes"] = self.stepper.angle_filter.modes
            if energy:
                self.energy = EnergyMeter(d, self.physics)
        self._build_static()  # rest state (and quasi-static solves)
        self.stats["setup_time"] = time.perf_counter() - t0

    @property
    def scheme(self):
        """The generalized-alpha parameters of the dynamic stepper (None if quasi-static)."""
        return None if self.stepper is None else self.stepper.scheme

    # -- pieces --
    def _build_static(self):
        if self._static is None:
            phys = Physics(
                centrifugal=self.physics.centrifugal,
                euler=self.physics.euler,
                coriolis=False,
                damping=False,
                inertia=False,
            )
            self.static_forms = self.disc.forms(phys)
            self._static = self.disc.nonlinear_problem(
                self.static_forms.residual(), petsc_options=self.petsc_options
            )
            self._static_timer = Timed(self._static.solver)
        return self._static

    def _can_fall_back(self, snes) -> bool:
        """True if this SNES factors with PETSc's LU by default (not by the user's choice)."""
        ok = self._fallback_ok.get(snes.handle)
        if ok is None:
            pc = snes.getKSP().getPC()
            ok = (
                pc.getType() == "lu"
                and pc.getFactorSolverType() == "petsc"
                and "pc_factor_mat_solver_type" not in self.petsc_options
                and not PETSc.Options().hasName(OPTIONS_PREFIX + "pc_factor_mat_solver_type")
            )
            self._fallback_ok[snes.handle] = ok
        return ok

    def _fall_back(self, snes) -> None:
        self._fallback_ok[snes.handle] = False
        pc = snes.getKSP().getPC()
        pc.reset()
        pc.setType("lu")
        pc.setFactorSolverType(FALLBACK_LU)
        self.stats["lu_fallbacks"] = self.stats.get("lu_fallbacks", 0) + 1

    def _solve(self, prob, timer, step, T):
        t = time.perf_counter()
        a0 = timer.time
        snes = prob.solver
        unknown = prob.u  # (disc.w, or a multi-stage step's own)
        policy = getattr(prob, "jacobian_policy", None)
        reuse = policy is not None and (policy.reuse or policy.max_age > 0) and not policy.fresh
        backup = unknown.x.array.copy() if self._can_fall_back(snes) or reuse else None
        try:
            prob.solve()
        except PETSc.Error as exc:  # e.g. a factorization failing on a singular matrix
            if isinstance(exc.__cause__, KeyboardInterrupt):  # Ctrl-C inside a callback
                raise KeyboardInterrupt from None
            if backup is not None and self._can_fall_back(snes):
                unknown.x.array[:] = backup
                self._fall_back(snes)
                return self._solve(prob, timer, step, T)
            self.stats["snes_failures"] += 1
            raise SolverError(
                "PETSc error in the SNES solve",
                step=step,
                T=T,
                reason=f"PETSC_ERROR_{exc.args[0] if exc.args else '?'}",
            ) from exc
        reason = snes.getConvergedReason()
        if (
            backup is not None
            and self._can_fall_back(snes)
            and reason == PETSc.SNES.ConvergedReason.DIVERGED_LINEAR_SOLVE
        ):
            unknown.x.array[:] = backup  # a zero pivot: factor with pivoting instead
            self._fall_back(snes)
            return self._solve(prob, timer, step, T)
        if reason <= 0 and reuse:
            # a reused Newton matrix (modified Newton) may be too stale for this step: repeat
            # it with a fresh matrix at every iteration before calling it a failure
            unknown.x.array[:] = backup
            self.stats["jacobian_refreshes"] += 1
            policy.fresh = True
            try:
                return self._solve(prob, timer, step, T)
            finally:
                policy.fresh = False
        its = snes.getIterationNumber()
        el = time.perf_counter() - t
        self.stats["assembly_time"] += timer.time - a0
        self.stats["solve_time"] += el - (timer.time - a0)
        self.stats["newton_iterations"] += its
        self.stats["newton_max"] = max(self.stats["newton_max"], its)
        if reason <= 0:
            self.stats["snes_failures"] += 1
            raise SolverError(
                "SNES did not converge",
                step=step,
                T=T,
                residual=float(snes.getFunctionNorm()),
                reason=reason_name(reason),
            )
        unknown.x.scatter_forward()
        return its

    def rest_state(self) -> RodState:
        """The unloaded equilibrium: the natural shape (cantilever) or the pre-buckled arch.

        Both are the *discrete* equilibrium at C = E = 0, a static SNES solve started from the
        interpolated natural shape (cantilever; it converges in one or two iterations and moves
        the nodes by O(h^4), e.g. 1e-6 at 8 elements for kappa0 = 2: the interpolant of the exact
        shape does not satisfy X' = cos(theta) against DG1 exactly) or from the S.M.'s mode-1
        guess (arch). A dynamic run without loads therefore stays at rest to round-off.
        Leaves the solver's unknown at the rest state (N unscaled).
        """
        d = self.disc
        d.w.x.array[:] = d.rest_guess()
        if self.stepper is not None:
            self.stepper.n_scale = 1.0
        prob = self._build_static()
        for c in (d.coeffs.C, d.coeffs.E, d.coeffs.w):
            c.value = 0.0
        self._solve(prob, self._static_timer, 0, 0.0)
        self._rest = d.state(0.0, 1.0)
        return self._rest

    def _consistent_start(self) -> np.ndarray:
        """Initial accelerations (returned) and N at T = 0 (unscaled, written into the unknown).

        From the rest state; zero accelerations if no load acts at T = 0.
        """
        d, p = self.disc, self.problem
        C, E, w0 = p.loads(0.0)
        r0 = d.w.x.array[d.idx_r].copy()
        if (C == 0.0 and E == 0.0) or not self.consistent_start:
            return np.zeros_like(r0)
        z = fem.Function(d.W, name="accelerations")
        q0 = ufl.split(d.w)
        unknowns = ufl.split(z)
        zero2 = ufl.as_vector([0.0, 0.0])
        F = initial_acceleration_residual(
            q0, zero2, 0.0, unknowns, ufl.TestFunctions(d.W), d.coeffs, self.physics, dx=d.dx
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

    # -- the generator --
    def solve(
        self, output_times: Iterable[float], resume: dict | None = None
    ) -> Iterator[tuple[int, float, RodState]]:
        """Yield (k, T, RodState) for the k-th requested time T (ascending; T = 0: rest state).

        ``resume``: a :meth:`checkpoint` taken after output k of a run with the same problem,
        discretization and output times; the run continues from there and yields outputs
        k + 1, ... exactly as the uninterrupted run would (same steps, same predictor history).
        """
        outs = [float(t) for t in output_times]
        if any(t < 0 for t in outs) or any(b < a for a, b in zip(outs, outs[1:], strict=False)):
            raise ValueError("output_times must be non-negative and ascending")
        if resume is not None:
            self._check_resume(resume, outs)
        self._ck = None
        # stats describe the latest run (as the MoL's); setup_time stays
        self.stats.update(
            steps=0,
            newton_iterations=0,
            newton_max=0,
            snes_failures=0,
            step_halvings=0,
            rejected_error=0,
            rejected_snes=0,
            jacobian_refreshes=0,
            min_step=None,
            max_step=None,
            wall_time=0.0,
            assembly_time=0.0,
            solve_time=0.0,
            other_time=0.0,
        )
        wall0 = time.perf_counter()
        base = self.stats["assembly_time"] + self.stats["solve_time"]
        try:
            if self.problem.inertia:
                yield from self._solve_dynamic(outs, resume)
            else:
                yield from self._solve_quasistatic(outs, resume)
        finally:
            wall = time.perf_counter() - wall0
            self.stats["wall_time"] += wall
            used = self.stats["assembly_time"] + self.stats["solve_time"] - base
            self.stats["other_time"] += wall - used

    def _solve_quasistatic(self, outs, resume=None):
        d = self.disc
        prob = self._build_static()
        if resume is None:
            self.rest_state()
            T_prev, k0 = 0.0, 0
        else:
            d.w.x.array[:] = resume["w"]
            T_prev, k0 = float(resume["T"]), int(resume["k"]) + 1
        for k in range(k0, len(outs)):
            T = outs[k]
            self._continue_static(prob, T_prev, T, k)
            T_prev = T
            self._ck = {"k": k, "T": T}
            yield k, T, d.state(T, 1.0)

    def _continue_static(self, prob, Ta, Tb, k, depth=0):
        """Static solve at loads(Tb) from the solution at Ta; on failure bisect [Ta, Tb]."""
        d = self.disc
        backup = d.w.x.array.copy()
        d.set_loads(Tb)
        try:
            self._solve(prob, self._static_timer, k, Tb)
            self.stats["steps"] += 1
        except SolverError:
            if depth >= self.max_bisections or Tb == Ta:
                raise
            d.w.x.array[:] = backup
            Tm = 0.5 * (Ta + Tb)
            self._continue_static(prob, Ta, Tm, k, depth + 1)
            self._continue_static(prob, Tm, Tb, k, depth + 1)

    def _stops(self, end: float) -> list[float]:
        """Where steps must land: the problem's breakpoints in (0, end), and the end.

        Output times are not among them: outputs between step ends are interpolated (dense
        output), so the output cadence never shortens a step.
        """
        tol = 1e-12 * max(1.0, end)
        merged = []
        for p in sorted({b for b in self.problem.breakpoints if 0.0 < b < end} | {end}):
            if p <= tol or (merged and p - merged[-1] <= tol):
                continue
            merged.append(p)
        return merged

    # -- the dynamic run: one time loop for every stepper, fixed or adaptive steps --
    def _solve_dynamic(self, outs, resume=None):
        st = self.stepper
        end = outs[-1] if outs else 0.0
        tol = 1e-12 * max(1.0, end)
        if resume is None:
            rest = self.rest_state()
            rdd0 = self._consistent_start()
            st.start(rdd0)
            if self.energy is not None:
                self.energy.start(0.0, st.velocity())
            k_out, T, step = 0, 0.0, 0
            self._ctl = {"h_next": None, "grow_ok": True, "h_accepted": None}
            self._loop = {}
            while k_out < len(outs) and outs[k_out] <= tol:
                self._ck = {"k": k_out, "T": 0.0, "T_step": 0.0, "step": 0}
                state = self._output(0.0) if (rdd0 != 0).any() else rest
                if self.energy is not None:
                    state.extra["energy"] = self.energy.values()
                yield k_out, outs[k_out], state
                k_out += 1
        else:
            k_out, T, step = self._restore_checkpoint(resume)
        if not self.adaptive:
            self._check_budget(end, T, step)
        # (after a resume: the outputs left in the latest step come first)
        while k_out < len(outs) and outs[k_out] <= T + tol:
            self._ck = {"k": k_out, "T": outs[k_out], "T_step": T, "step": step}
            yield k_out, outs[k_out], self._output(outs[k_out])
            k_out += 1
        for stop in self._stops(end):
            if stop <= T * (1.0 + 1e-12):
                continue
            steps = (
                self._adaptive_steps(stop, T, step, end)
                if self.adaptive
                else self._fixed_steps(stop, T, step)
            )
            for T, step in steps:
                while k_out < len(outs) and outs[k_out] <= T + tol:
                    self._ck = {"k": k_out, "T": outs[k_out], "T_step": T, "step": step}
                    yield k_out, outs[k_out], self._output(outs[k_out])
                    k_out += 1
            T = stop

    def _output(self, T) -> RodState:
        """The rod at output time T: the latest step's end, or interpolated within the step.

        With the energy balance, K and U are assembled at the interpolated state and the works
        interpolated by cubic Hermite from their values and powers at the step's ends.
        """
        st = self.stepper
        if T >= st.t_end:
            state = st.state(T)
            if self.energy is not None:
                state.extra["energy"] = self.energy.values()
            return state
        with st.interpolated(T) as v:
            state = st._state(T, v)
            if self.energy is not None:
                state.extra["energy"] = self.energy.values_at(T, v)
        return state

    def _check_budget(self, end, T, step) -> None:
        """Fixed steps: refuse, before the first step, a run that needs more than max_steps."""
        need, T0 = step, T
        for stop in self._stops(end):
            if stop > T * (1.0 + 1e-12):
                need += max(1, math.ceil((stop - T) / self.time_step - 1e-9))
                T = stop
        if self.max_steps is not None and need > self.max_steps:
            raise SolverError(
                f"the run needs {need} steps of {self.time_step:.3g} t*, more "
                f"than discretization.max_steps = {self.max_steps}",
                step=step,
                T=T0,
                reason="MAX_STEPS",
            )

    def _attempt(self, h, T_new, step) -> None:
        """One step of size h to T_new: predictor, SNES solve, commit (raises SolverError)."""
        st = self.stepper
        st.prepare(h, T_new)
        self._solve(st.problem, st.timer, step, T_new)
        st.commit(h, T_new)

    def _accepted(self, h, T_new) -> None:
        st = self.stats
        st["steps"] += 1
        st["min_step"] = h if st["min_step"] is None else min(st["min_step"], h)
        st["max_step"] = h if st["max_step"] is None else max(st["max_step"], h)
        if self.energy is not None:
            self.energy.step(T_new, self.stepper.velocity())

    def _fixed_steps(self, stop, T, step):
        """Fixed steps from T to ``stop``; yields (T, step) after every accepted (sub)step.

        The interval from the previous stop to ``stop`` is cut into n equal steps of at most
        ``time_step``. A step whose SNES solve fails is retried as two half steps, recursively
        (``max_step_halvings`` levels). The loop's position (``self._loop``: the interval, the
        regular steps done, the half steps pending) is part of the checkpoint, so a resumed
        run takes exactly the steps of the uninterrupted one.
        """
        st, lp = self.stepper, self._loop
        if lp.get("stop") != stop:
            lp.update(stop=stop, seg=T, i=0, pending=[])
        seg = lp["seg"]
        n = max(1, math.ceil((stop - seg) / self.time_step - 1e-9))
        h = (stop - seg) / n
        while lp["i"] < n or lp["pending"]:
            if not lp["pending"]:
                lp["i"] += 1
                i = lp["i"]
                lp["pending"] = [(h, stop if i == n else seg + i * h, 0)]
                step += 1
            hh, T_new, depth = lp["pending"][0]
            saved = st.save()
            try:
                self._attempt(hh, T_new, step)
            except SolverError:
                if depth >= self.max_step_halvings:
                    raise
                st.restore(saved)
                self.stats["step_halvings"] += 1
                lp["pending"] = [
                    (0.5 * hh, T_new - 0.5 * hh, depth + 1),
                    (0.5 * hh, T_new, depth + 1),
                    *lp["pending"][1:],
                ]
                continue
            lp["pending"] = lp["pending"][1:]
            self._accepted(hh, T_new)
            yield T_new, step

    # -- adaptive time stepping --
    SAFETY = 0.9  # controller: h_new = h clip(SAFETY err^(-1/ORDER), FAC_MIN, FAC_MAX)
    ORDER = 3.0  # the controlled quantity (local error per step) is O(h^3)
    FAC_MIN = 0.2
    FAC_MAX = 2.0
    SNES_CUT = 0.25  # step factor after a failed SNES solve

    def _adaptive_steps(self, stop, T, step, end):
        """Variable steps from T to ``stop`` (landing on it exactly); yields (T, step) per step."""
        st, ctl = self.stepper, self._ctl
        h_min = self.min_step if self.min_step is not None else 1e-10 * max(1.0, end)
        h_max = self.max_step if self.max_step is not None else math.inf
        if ctl["h_next"] is None:
            ctl["h_next"] = min(self.time_step, h_max)
        while T < stop:
            remaining = stop - T
            h = max(min(ctl["h_next"], h_max), h_min)
            if remaining <= 1.01 * h:
                h, T_new = remaining, stop
            elif remaining < 2.0 * h:
                h = 0.5 * remaining
                T_new = T + h
            else:
                T_new = T + h
            step += 1
            if self.max_steps is not None and step > self.max_steps:
                raise SolverError(
                    f"adaptive stepping spent discretization.max_steps = {self.max_steps} "
                    f"steps (last step {ctl['h_accepted'] or h:.3g} t*)",
                    step=step,
                    T=T,
                    reason="MAX_STEPS",
                )
            saved = st.save()
            cuts, grow_ok = 0, ctl["grow_ok"]
            while True:
                if ctl["h_accepted"] is not None and h != ctl["h_accepted"]:
                    st.change_step(h, ctl["h_accepted"])
                try:
                    self._attempt(h, T_new, step)
                except SolverError:
                    st.restore(saved)
                    self.stats["rejected_snes"] += 1
                    cuts += 1
                    if cuts > self.max_step_halvings or self.SNES_CUT * h < h_min:
                        raise
                    h *= self.SNES_CUT
                    T_new = T + h
                    grow_ok = False
                    continue
                err = st.error_norm(h, saved, self.tolerance)
                fac = self.SAFETY * (1.0 / err) ** (1.0 / self.ORDER) if err > 0 else self.FAC_MAX
                fac = min(max(fac, self.FAC_MIN), self.FAC_MAX if grow_ok else 1.0)
                if err <= 1.0 or h <= h_min * (1.0 + 1e-12):
                    if err > 1.0:
                        st.restore(saved)
                        raise SolverError(
                            "adaptive step: local error above tolerance at the minimal step",
                            step=step,
                            T=T_new,
                            reason=f"ERROR_NORM_{err:.3g}",
                        )
                    break
                st.restore(saved)
                self.stats["rejected_error"] += 1
                h = max(h * fac, h_min)
                T_new = T + h
                grow_ok = False
            self._accepted(h, T_new)
            ctl["h_accepted"] = h
            T = T_new
            truncated = T_new == stop and h < ctl["h_next"]
            ctl["h_next"] = h * fac if not truncated else max(ctl["h_next"], h * fac)
            ctl["grow_ok"] = True
            yield T, step

    # -- checkpoints --
    def checkpoint(self) -> dict:
        """The solver's complete state after the latest yielded output.

        Arrays and numbers (``np.savez``-able): pass it as ``solve(..., resume=...)`` to
        continue from there.
        """
        if getattr(self, "_ck", None) is None:
            raise RuntimeError("checkpoint(): no output has been yielded yet")
        d = self.disc
        ck = {
            "solver": "fe",
            "elements": self.elements,
            "ndofs": d.w.x.array.size,
            "adaptive": self.adaptive,
            "integrator": self.integrator,
            **self._ck,
            "w": d.w.x.array.copy(),
        }
        if self.stepper is not None:
            ck.update(self.stepper.checkpoint())
            ctl = self._ctl
            ck.update(
                h_next=np.nan if ctl["h_next"] is None else ctl["h_next"],
                grow_ok=ctl["grow_ok"],
                h_accepted=np.nan if ctl["h_accepted"] is None else ctl["h_accepted"],
            )
            lp = self._loop
            if lp:  # fixed steps: where in the interval between stops the loop is
                ck.update(
                    loop_stop=lp["stop"],
                    loop_seg=lp["seg"],
                    loop_i=lp["i"],
                    loop_pending=np.array(lp["pending"], float).reshape(-1, 3),
                )
            if self.energy is not None:
                ck.update(self.energy.checkpoint())
        return ck

    def _check_resume(self, ck, outs):
        mismatch = None
        if int(ck["elements"]) != self.elements or int(ck["ndofs"]) != self.disc.w.x.array.size:
            mismatch = f"has {int(ck['elements'])} elements, this solver {self.elements}"
        elif bool(ck["adaptive"]) != self.adaptive:
            mismatch = "differs in adaptive stepping"
        elif str(ck.get("integrator", "generalized-alpha")) != self.integrator:
            mismatch = f"is from integrator {str(ck.get('integrator'))!r}"
        elif self.stepper is not None:
            want = CHECKPOINT_SCHEME[self.integrator]
            have = str(ck["scheme"]) if "scheme" in ck else None
            if have is None and self.integrator != "midpoint":
                # gyrorod 0.1's generalized-alpha was the endpoint placement, now another key
                mismatch = (
                    "was written by gyrorod 0.1, whose 'generalized-alpha' was the "
                    "endpoint placement; this version's 'generalized-alpha' is "
                    "another scheme, so the run cannot continue: run it again"
                )
            elif have is not None and have != want:
                mismatch = f"is from scheme {have!r}, this solver's is {want!r}"
            elif self.energy is not None and "energy_E0" not in ck:
                mismatch = "has no energy balance to continue"
        check_resume(ck, "fe", outs, mismatch)

    def _restore_checkpoint(self, ck):
        d = self.disc
        d.w.x.array[:] = ck["w"]
        self.stepper.restore_checkpoint(ck)
        if self.energy is not None:
            self.energy.restore(ck)

        def num(key):
            v = float(ck[key]) if key in ck else math.nan
            return None if math.isnan(v) else v

        self._ctl = {
            "h_next": num("h_next"),
            "grow_ok": bool(ck.get("grow_ok", True)),
            "h_accepted": num("h_accepted"),
        }
        self._loop = {}
        if "loop_stop" in ck:  # (older checkpoints were taken at a step end: a new interval)
            self._loop = {
                "stop": float(ck["loop_stop"]),
                "seg": float(ck["loop_seg"]),
                "i": int(ck["loop_i"]),
                "pending": [
                    (float(h), float(t), int(d))
                    for h, t, d in np.asarray(ck["loop_pending"]).reshape(-1, 3)
                ],
            }
        self._ck = {k: ck[k] for k in ("k", "T", "T_step", "step") if k in ck}
        # T: the output time of the checkpoint; T_step: the end of the step the solver state
        # is at (later, if the output was interpolated; older checkpoints: equal to T)
        T_step = float(ck["T_step"]) if "T_step" in ck else float(ck["T"])
        return int(ck["k"]) + 1, T_step, int(ck["step"])

    def multiplier_dofs(self):
        """(S, N_X, N_Y) at the dofs of the multiplier space, unaveraged, in physical units."""
        d = self.disc
        VN = d.V_N
        xs = VN.tabulate_dof_coordinates()[:, 0]
        n_scale = 1.0 if self.stepper is None else self.stepper.n_scale
        vals = d.w.x.array[d.idx_N].reshape(-1, 2) / n_scale
        o = np.argsort(xs, kind="stable")
        return xs[o], vals[o, 0], vals[o, 1]
