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
    One time loop for every integrator (``fem.fe_loop``; the stepper, ``fem.steppers``,
    substitutes its update formulas into the forms once; a step is prepare -> one SNES Newton
    solve (PETSc's LU, MUMPS as the fallback; ``fem.newton``) -> commit). The default is
    generalized-alpha in its one-leg form (Chung-Hulbert parameters from rho_inf in [0, 1];
    rho_inf = 1 is the implicit midpoint rule; see docs: time integration). Rows and
    multiplier are scaled by the step (the Jacobian stays O(1) as the step shrinks); the SNES
    tolerances are for the scaled residual. The start is consistent: if the loads at T = 0 do
    not vanish, the initial accelerations and contact force come from one linear solve (force
    balance, moment balance and the constraint differentiated twice in time) at the rest
    state. Newton starts from a predictor: constant acceleration for r, linear extrapolation of
    theta and N from the last two steps.
    Fixed steps (default): ``time_step`` at most, the interval between breakpoints cut into
    equal steps; a failed step is retried as two half steps (``max_step_halvings`` levels).
    Adaptive steps (``adaptive=True``): after each converged step the stepper estimates the
    local error of the positions and the angles per step; the step is accepted if its norm is
    <= 1, else repeated shorter; the next step follows from the norm (``fem.steppers.control``:
    the error norm and the step controller, both constructor arguments), limited to
    [min_step, max_step] and landing on every breakpoint. A failed SNES solve cuts the step and
    retries (``max_step_halvings`` times) before SolverError is raised. ``time_step`` is the
    first step; the global error grows like ``tolerance``^(2/3).
    Energy (``energy=True``): the kinetic and bending energy and the work of each load are
    accumulated over the accepted steps (``fem.energy``).

Dense output
    Steps land on the problem's breakpoints and the end only; an output inside a step is
    interpolated at the scheme's order (``fem.steppers.base.dense_output``), so the output
    cadence does not cap the step. A checkpoint holds the latest step ends and the loop's
    position: a resumed run interpolates the outputs left in its step, takes the same steps.

Quasi-static (inertia off)
    No inertia, damping or Coriolis term is in the form; one static SNES solve per output time,
    continuing from the previous solution (if it fails, the load interval is bisected, up to
    8 levels, before SolverError is raised).

Output (``RodState``)
    X, Y, theta at the sorted position dofs S (vertices and, for P2, midpoints); NX, NY and
    kappa = theta', discontinuous for P2-P2-DG1, averaged over the cells sharing a node; ``extra``
    holds ``velocity_X``, ``velocity_Y`` (dynamic runs) on the same nodes.

PETSc options: prefix ``rod_`` (``fem.newton``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np

from fem.callbacks import Callbacks, SolverCallback
from fem.discretization import RodDiscretization
from fem.energy import EnergyMeter
from fem.fe_loop import AdaptiveSteps, FixedLoop, FixedSteps, OutputMark, StepLimits, stops
from fem.fe_static import StaticSolve
from fem.newton import DEFAULT_PETSC_OPTIONS, NewtonPolicy, NewtonSolve
from fem.problem import RodProblem, RodState, check_resume
from fem.spaces import ElementPair, recommended_pair
from fem.stats import FE_STATS, initial_stats, reset_run_stats
from fem.steppers.base import Stepper
from fem.steppers.control import AcousticFilter, ControllerState, ErrorNorm, StepController
from fem.steppers.registry import ACOUSTIC_MAX_ELEMENTS, ERROR_MODES, INTEGRATORS, Integrator
from fem.steppers.registry import integrator as registry_entry

__all__ = ["DEFAULT_PETSC_OPTIONS", "FESolver"]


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
        consistent_start: consistent initial accelerations and N when the loads at T = 0 do
            not vanish (default); False: zero acceleration (an inconsistent start, for studies).
        max_step_halvings: a dynamic step whose SNES solve fails is retried as two half steps,
            recursively up to this depth (0: raise at the first failure). Adaptive: the number
            of cuts (by the controller's ``snes_cut``) of one step after SNES failures.
        adaptive: variable steps by local error control (module docstring); ``time_step`` is
            then the first step.
        tolerance: absolute and relative tolerance of the local error per step of the
            positions and angles (dimensionless; the global error grows like tol^(2/3)).
        min_step, max_step: adaptive: dimensionless step limits (default 1e-10 max(1, T_end)
            and none); an error above tolerance at min_step raises SolverError.
        max_steps: step budget (None: unlimited); a fixed-step run that needs more raises
            SolverError before its first step, an adaptive one when the budget is spent.
        integrator: a name of ``fem.steppers.registry.INTEGRATORS`` ("generalized-alpha",
            the default; "midpoint"; "radau3", "radau5", fixed steps only; the study-only
            "generalized-alpha-endpoint"), or an :class:`fem.steppers.registry.Integrator` of
            a study's own.
        error_modes: adaptive, generalized-alpha: "acoustic" (default) measures the angles'
            local error in the acoustic branch of their space only
            (:class:`fem.steppers.control.AcousticFilter`; up to ``ACOUSTIC_MAX_ELEMENTS``
            elements, every mode above), "all" in every mode.
        energy: accumulate the energy balance (``fem.energy``); states then carry
            ``extra["energy"]``.
        comm: the MPI communicator (default serial).
        callbacks: :class:`fem.callbacks.SolverCallback` objects, called after every accepted
            step and before every output.
        controller: the adaptive step controller (default
            :class:`fem.steppers.control.StepController`).
        error_norm: adaptive: the norm of a step's local error, a callable
            ``(stepper, LocalError, tolerance) -> float`` (<= 1: accept); default
            :class:`fem.steppers.control.ErrorNorm` (the angles' error filtered as
            ``error_modes`` asks).
        newton: how the steps reuse their Newton matrix (:class:`fem.newton.NewtonPolicy`).

    Attributes:
        stepper: the :class:`fem.steppers.base.Stepper` of the dynamic runs (None if inertia
            is off).
        stats: of the latest ``solve`` run, the keys of ``fem.stats.FE_STATS``.
    """

    stepper: Stepper | None
    energy: EnergyMeter | None
    _mark: OutputMark | None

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
        integrator: str | Integrator = "generalized-alpha",
        error_modes: str = "acoustic",
        energy: bool = False,
        comm=None,
        callbacks: Iterable[SolverCallback] | None = None,
        controller: StepController | None = None,
        error_norm=None,
        newton: NewtonPolicy | None = None,
    ):
        entry = _check_arguments(
            elements, time_step, rho_inf, integrator, error_modes, tolerance, adaptive
        )
        t0 = time.perf_counter()
        self.elements = int(elements)
        self.time_step = float(time_step)
        self.rho_inf = float(rho_inf)
        self.petsc_options = dict(petsc_options or {})
        self.consistent_start = bool(consistent_start)
        self.max_step_halvings = max_step_halvings
        self.adaptive = bool(adaptive)
        self.tolerance = float(tolerance)
        self.integrator = entry.name
        self.limits = StepLimits.checked(min_step, max_step, max_steps, self.tolerance)
        self.controller = controller or StepController()
        self.newton = newton or NewtonPolicy()
        self.callbacks = Callbacks(callbacks)
        self.pair = pair or recommended_pair(degree)
        self.disc = d = RodDiscretization(
            problem, elements, self.pair, comm, lean_callbacks=self.newton.lean_callbacks
        )
        self.physics = problem.physics
        self.stats = initial_stats(FE_STATS)
        self._solve = NewtonSolve(self.petsc_options, self.stats)
        self._mark = None
        self.stepper, self.energy = None, None
        self.error_norm = error_norm or ErrorNorm()
        if problem.inertia:
            self._build_dynamic(entry, error_modes, energy)
        self.statics = StaticSolve(d, self.physics, self.petsc_options, self._solve)
        self._fixed = FixedSteps(self)
        self._adaptive = AdaptiveSteps(self, self.limits, self.controller, self.error_norm)
        self.stats["setup_time"] = time.perf_counter() - t0

    def _build_dynamic(self, entry: Integrator, error_modes: str, energy: bool) -> None:
        """The stepper, the angles' error filter and the energy meter of a dynamic run."""
        st = entry.build(self.disc, self.physics, self.rho_inf, self.petsc_options, self.newton)
        st.name, st.checkpoint_scheme = entry.name, entry.checkpoint_scheme
        self.stepper = st
        self._set_angle_filter(error_modes)
        if energy:
            self.energy = EnergyMeter(self.disc, self.physics)

    def _set_angle_filter(self, error_modes: str) -> None:
        """Give the stepper the acoustic filter of an adaptive run's angles, if it applies."""
        if (
            self.adaptive
            and error_modes == "acoustic"
            and hasattr(self.stepper, "angle_filter")
            and self.elements <= ACOUSTIC_MAX_ELEMENTS
        ):
            filt = AcousticFilter(self.disc)
            self.stepper.angle_filter = filt  # type: ignore[union-attr]
            self.stats["angle_error_modes"] = filt.modes

    @property
    def problem(self) -> RodProblem:
        """The problem solved: the discretization's (:meth:`RodDiscretization.rebind`)."""
        return self.disc.problem

    @property
    def static_forms(self):
        """The static forms (``forms.rod.RodForms``: no inertia, damping or Coriolis term)."""
        return self.statics.forms

    @property
    def scheme(self):
        """The generalized-alpha parameters of the dynamic stepper (None if quasi-static)."""
        return None if self.stepper is None else self.stepper.scheme

    # -- states --
    def rest_state(self) -> RodState:
        """The unloaded equilibrium: the natural shape (cantilever) or the pre-buckled arch.

        Leaves the solver's unknown at the rest state (N unscaled); see
        :meth:`fem.fe_static.StaticSolve.rest_state`.
        """
        if self.stepper is not None:
            self.stepper.n_scale = 1.0
        return self.statics.rest_state()

    def initial_accelerations(self) -> np.ndarray:
        """The consistent initial accelerations at the rest state in the unknown (N set too)."""
        return self.statics.consistent_start(self.consistent_start)

    def multiplier_dofs(self):
        """(S, N_X, N_Y) at the dofs of the multiplier space, unaveraged, in physical units."""
        d = self.disc
        xs = d.V_N.tabulate_dof_coordinates()[:, 0]
        n_scale = 1.0 if self.stepper is None else self.stepper.n_scale
        vals = d.w.x.array[d.idx_N].reshape(-1, 2) / n_scale
        o = np.argsort(xs, kind="stable")
        return xs[o], vals[o, 0], vals[o, 1]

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
        self._mark = None
        reset_run_stats(self.stats, FE_STATS)  # (stats describe the latest run, as the MoL's)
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

    def _emit(self, mark: OutputMark, T: float, state: RodState):
        """Record where the run is (``mark``), tell the callbacks, and yield output k at T."""
        self._mark = mark
        self.callbacks.output(mark.k, T, state)
        yield mark.k, T, state

    def _solve_quasistatic(self, outs, resume=None):
        d = self.disc
        if resume is None:
            self.rest_state()
            T_prev, k0 = 0.0, 0
        else:
            d.w.x.array[:] = resume["w"]
            T_prev, k0 = float(resume["T"]), int(resume["k"]) + 1
        for k in range(k0, len(outs)):
            T = outs[k]
            self.statics.continue_to(T_prev, T, k, self.stats)
            self.callbacks.step(self.stats["steps"], T, T - T_prev, self)
            T_prev = T
            yield from self._emit(OutputMark(k, T), T, d.state(T, 1.0))

    # -- the dynamic run: one time loop for every stepper, fixed or adaptive steps --
    def _solve_dynamic(self, outs, resume=None):
        end = outs[-1] if outs else 0.0
        tol = 1e-12 * max(1.0, end)
        if resume is None:
            T, step = 0.0, 0
            k_out = yield from self._start(outs, tol)
        else:
            k_out, T, step = self._restore_checkpoint(resume)
        if not self.adaptive:
            self._fixed.check_budget(self.problem.breakpoints, end, T, step, self.limits)
        # (after a resume: the outputs left in the latest step come first)
        k_out = yield from self._emit_to(outs, k_out, T, step, tol)
        for stop in stops(self.problem.breakpoints, end):
            if stop <= T * (1.0 + 1e-12):
                continue
            steps = (
                self._adaptive.run(stop, T, step, end)
                if self.adaptive
                else self._fixed.run(stop, T, step)
            )
            for T, step in steps:
                k_out = yield from self._emit_to(outs, k_out, T, step, tol)
            T = stop

    def _emit_to(self, outs, k_out: int, T: float, step: int, tol: float):
        """Yield the outputs from ``k_out`` up to T, the latest step's end; the next index.

        Three or more at once (``Stepper.states_at``; for fewer its array set-up costs more
        than it saves), the others and those with the energy balance (assembled at each
        output) by :meth:`_output`: the same states, bit for bit.
        """
        ks = []
        while k_out < len(outs) and outs[k_out] <= T + tol:
            ks.append(k_out)
            k_out += 1
        times = [outs[k] for k in ks]
        batch = len(ks) > 2 and self.energy is None and self.disc.batch_states
        states = self._dynamic().states_at(times) if batch else [self._output(t) for t in times]
        for k, t, state in zip(ks, times, states, strict=True):
            yield from self._emit(OutputMark(k, t, T, step), t, state)
        return k_out

    def _dynamic(self) -> Stepper:
        """The stepper (dynamic runs have one)."""
        assert self.stepper is not None
        return self.stepper

    def _start(self, outs, tol):
        """The consistent start, and the outputs at T = 0; returns the next output's index."""
        st = self._dynamic()
        rest = self.rest_state()
        rdd0 = self.initial_accelerations()
        st.start(rdd0)
        if self.energy is not None:
            self.energy.start(0.0, st.velocity())
        self._fixed = FixedSteps(self)
        self._adaptive.state = ControllerState()
        k_out = 0
        while k_out < len(outs) and outs[k_out] <= tol:
            state = self._output(0.0) if (rdd0 != 0).any() else rest
            if self.energy is not None:
                state.extra["energy"] = self.energy.values()
            yield from self._emit(OutputMark(k_out, 0.0, 0.0, 0), outs[k_out], state)
            k_out += 1
        return k_out

    def _output(self, T) -> RodState:
        """The rod at output time T: the latest step's end, or interpolated within the step.

        With the energy balance, K and U are assembled at the interpolated state and the works
        interpolated by cubic Hermite from their values and powers at the step's ends.
        """
        st = self._dynamic()
        if T >= st.t_end:
            state = st.state(T)
            if self.energy is not None:
                state.extra["energy"] = self.energy.values()
            return state
        with st.interpolated(T) as v:
            state = st.state_with(T, v)
            if self.energy is not None:
                state.extra["energy"] = self.energy.values_at(T, v)
        return state

    def _attempt(self, h, T_new, step) -> None:
        """One step of size h to T_new: predictor, SNES solve, commit (raises SolverError)."""
        st = self._dynamic()
        st.prepare(h, T_new)
        assert st.timer is not None
        self._solve(st.problem, st.timer, step, T_new)
        st.commit(h, T_new)

    def _accepted(self, h, T_new, step) -> None:
        stats = self.stats
        stats["steps"] += 1
        stats["min_step"] = h if stats["min_step"] is None else min(stats["min_step"], h)
        stats["max_step"] = h if stats["max_step"] is None else max(stats["max_step"], h)
        if self.energy is not None:
            self.energy.step(T_new, self._dynamic().velocity())
        self.callbacks.step(step, T_new, h, self)

    # -- checkpoints --
    def checkpoint(self) -> dict:
        """The solver's complete state after the latest yielded output.

        Arrays and numbers (``np.savez``-able): pass it as ``solve(..., resume=...)`` to
        continue from there.
        """
        if self._mark is None:
            raise RuntimeError("checkpoint(): no output has been yielded yet")
        d = self.disc
        ck = {
            "solver": "fe",
            "elements": self.elements,
            "ndofs": d.w.x.array.size,
            "adaptive": self.adaptive,
            "integrator": self.integrator,
            **self._mark.fields(),
            "w": d.w.x.array.copy(),
        }
        if self.stepper is not None:
            ck.update(self.stepper.checkpoint())
            ck.update(self._adaptive.state.checkpoint())
            if self._fixed.loop is not None:  # where in the interval between stops it is
                ck.update(self._fixed.loop.checkpoint())
            if self.energy is not None:
                ck.update(self.energy.checkpoint())
        return ck

    def _check_resume(self, ck, outs):
        mismatch = None
        if int(ck["elements"]) != self.elements or int(ck["ndofs"]) != self.disc.w.x.array.size:
            mismatch = f"has {int(ck['elements'])} elements, this solver {self.elements}"
        elif bool(ck["adaptive"]) != self.adaptive:
            mismatch = "differs in adaptive stepping"
        elif str(ck.get("integrator")) != self.integrator:
            mismatch = f"is from integrator {str(ck.get('integrator'))!r}"
        elif self.stepper is not None:
            want = self.stepper.checkpoint_scheme
            have = str(ck["scheme"]) if "scheme" in ck else None
            if have != want:
                mismatch = f"is from scheme {have!r}, this solver's is {want!r}"
            elif self.energy is not None and "energy_E0" not in ck:
                mismatch = "has no energy balance to continue"
        check_resume(ck, "fe", outs, mismatch)

    def _restore_checkpoint(self, ck):
        self.disc.w.x.array[:] = ck["w"]
        self._dynamic().restore_checkpoint(ck)
        if self.energy is not None:
            self.energy.restore(ck)
        self._adaptive.state = ControllerState.from_checkpoint(ck)
        self._fixed = FixedSteps(self)
        self._fixed.loop = FixedLoop.from_checkpoint(ck)
        # T: the output time of the checkpoint; T_step: the end of the step the solver state
        # is at (later, if the output was interpolated)
        self._mark = OutputMark(int(ck["k"]), float(ck["T"]), float(ck["T_step"]), int(ck["step"]))
        return int(ck["k"]) + 1, float(ck["T_step"]), int(ck["step"])


def _check_arguments(
    elements, time_step, rho_inf, integrator, error_modes, tolerance, adaptive
) -> Integrator:
    """Refuse bad arguments before anything is built; the integrator's registry entry."""
    if not (isinstance(elements, (int, np.integer)) and elements >= 1):
        raise ValueError(f"elements: {elements!r} must be a positive integer")
    if not (time_step > 0 and math.isfinite(time_step)):
        raise ValueError(f"time_step: {time_step!r} must be positive")
    if not (0.0 <= rho_inf <= 1.0):
        raise ValueError(f"rho_inf: {rho_inf!r} is out of range; allowed [0, 1]")
    entry = integrator if isinstance(integrator, Integrator) else registry_entry(integrator)
    if error_modes not in ERROR_MODES:
        raise ValueError(
            f"error_modes: {error_modes!r} is not one of " + ", ".join(repr(m) for m in ERROR_MODES)
        )
    if not (tolerance > 0 and math.isfinite(tolerance)):
        raise ValueError(f"tolerance: {tolerance!r} must be positive")
    if adaptive and entry.fixed_step_only:
        raise ValueError(
            f"integrator: {entry.name!r} has fixed steps only (no local error "
            "estimate); allowed with adaptive: "
            + ", ".join(repr(n) for n, i in INTEGRATORS.items() if not i.fixed_step_only)
        )
    return entry
