"""The Newton solves of the FE rod: SNES set-up, the lean callbacks, and one solve with fallbacks.

PETSc options: prefix ``rod_``. Defaults (:data:`DEFAULT_PETSC_OPTIONS`) < the options dict
given (keys without the prefix: the scene's ``[solver.petsc]``, then the command line's
``-rod_*``). PETSc reads no other source (``fem.petsc_init``).

:class:`NewtonPolicy` says how the steps reuse their Newton matrix (a constructor argument of
the FE solver, not a module setting); :class:`JacobianPolicy` is the state the lean Jacobian
callback keeps; :class:`NewtonSolve` runs one SNES solve with the fallbacks the FE solver relies
on (MUMPS after a failed factorization, a fresh matrix after a failure with a reused one).
"""

from __future__ import annotations

import atexit
import time
from dataclasses import dataclass

from fem.petsc_init import PETSc

from fem.problem import SolverError

OPTIONS_PREFIX = "rod_"

DEFAULT_PETSC_OPTIONS = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "bt",
    "snes_rtol": 1e-8,
    "snes_atol": 1e-13,
    "snes_stol": 1e-10,
    "snes_max_it": 25,
    "ksp_type": "preonly",
    "pc_type": "lu",
    # PETSc's own sparse LU: faster than MUMPS on these small banded systems (see docs:
    # performance). It does not pivot and the
    # multiplier block has zeros on the diagonal: in DOLFINx's own (natural) dof order it
    # factors every pair and start tried; RCM or ND orderings hit a zero pivot on the straight
    # start, and pc_factor_nonzeros_along_diagonal crashed PETSc (SEGV) on P3-P3-DG2. Should a
    # factorization fail, the solver switches that SNES to MUMPS (pivoting) and repeats.
    "pc_factor_mat_solver_type": "petsc",
    "pc_factor_mat_ordering_type": "natural",
}
FALLBACK_LU = "mumps"

_REASONS = {
    getattr(PETSc.SNES.ConvergedReason, k): k
    for k in dir(PETSc.SNES.ConvergedReason)
    if not k.startswith("_")
}


def reason_name(code: int) -> str:
    """The name of a PETSc SNES converged reason (e.g. ``DIVERGED_LINEAR_SOLVE``)."""
    return _REASONS.get(int(code), str(code))


def _option_value(v):
    if v is True:
        return ""
    if v is False:
        return "false"
    return str(v)


_LEFT: dict[str, list[str]] = {}
"""The options :func:`configure_snes` left in PETSc's database, by options prefix."""


@atexit.register
def release_options() -> None:
    """Remove every option :func:`configure_snes` left (before PETSc finalizes).

    PETSc lists the options left unused when it finalizes (a debug build does by default);
    those are gyrorod's own defaults that a solver did not need (a line search under
    ``ksponly``), not the user's mistakes.
    """
    opts = PETSc.Options()
    for names in _LEFT.values():
        for name in names:
            opts.delValue(name)
    _LEFT.clear()


def configure_snes(snes, options: dict | None) -> None:
    """Apply the defaults and ``options`` (without the prefix) under the SNES's prefix.

    The options stay in PETSc's database until the next SNES of the same prefix is configured
    (then they are replaced as a whole, so nothing of one solver's options reaches another):
    some are read only when the SNES first solves, after this call (the factorization's own,
    such as MUMPS' ``mat_mumps_icntl_*``, when it first factors).
    """
    opts = PETSc.Options()
    prefix = snes.getOptionsPrefix() or ""
    for name in _LEFT.pop(prefix, []):
        opts.delValue(name)
    merged = dict(DEFAULT_PETSC_OPTIONS)
    merged.update(options or {})
    names = []
    for k, v in merged.items():
        name = prefix + str(k).lstrip("-")
        opts[name] = _option_value(v)
        names.append(name)
    snes.setFromOptions()
    _LEFT[prefix] = names


@dataclass(frozen=True)
class NewtonPolicy:
    """How the time steps' Newton iterations assemble their matrix.

    Attributes:
        chord: generalized-alpha: assemble and factor the Newton matrix at the first iteration
            of a step only and reuse it for the step's further iterations (the chord method
            within a step: one matrix per step instead of one per iteration). Within a step
            the matrix changes little (its mass block is constant under the row scaling), and
            the iteration converges to the same tolerance, only the path to it changes. A step
            whose solve fails with the reused matrix is repeated with a fresh one at every
            iteration before it counts as a failure.
        radau_jacobian_age: Radau IIA: Newton iterations (across steps) one Jacobian and its
            LU factors serve (a modified Newton iteration; at a fixed step the Jacobian
            changes slowly). 1: a new Jacobian at every iteration.
        lean_callbacks: the SNES residual and Jacobian callbacks without the Dirichlet lifting
            (:func:`lean_callbacks`); False keeps DOLFINx's generic ones (full Newton only: the
            matrix reuse above needs the lean Jacobian callback).
    """

    chord: bool = True
    radau_jacobian_age: int = 12
    lean_callbacks: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.radau_jacobian_age, int) and self.radau_jacobian_age >= 1):
            raise ValueError(
                f"radau_jacobian_age: {self.radau_jacobian_age!r} must be a positive integer"
            )


class Timed:
    """Wraps the SNES residual/Jacobian callbacks to accumulate assembly time."""

    def __init__(self, snes):
        self.time = 0.0
        b, (f, fargs, fkargs) = snes.getFunction()
        A, P, (j, jargs, jkargs) = snes.getJacobian()

        def timed_f(*args, **kw):
            t = time.perf_counter()
            f(*args, **kw)
            self.time += time.perf_counter() - t

        def timed_j(*args, **kw):
            t = time.perf_counter()
            j(*args, **kw)
            self.time += time.perf_counter() - t

        snes.setFunction(timed_f, b, args=fargs, kargs=fkargs)
        snes.setJacobian(timed_j, A, P, args=jargs, kargs=jkargs)


class JacobianPolicy:
    """When the lean Jacobian callback assembles (see :func:`lean_callbacks`).

    Attributes:
        reuse: assemble at the first Newton iteration of a solve only (the chord method
            within a step).
        fresh: assemble at every iteration (a retry after a failure with a reused matrix).
        max_age: if > 0, one matrix serves this many Newton iterations counted across solves
            (a modified Newton iteration over several steps; the stepper calls :meth:`stale`
            when the matrix's step changes). 0: off.
        age: iterations the current matrix has served (None: none assembled yet).
        on_assemble: called just before each assembly, with the unknown already set (a
            stepper records what the matrix is assembled at, so that a resumed run can
            rebuild it).
    """

    def __init__(self):
        self.reuse = False
        self.fresh = False
        self.max_age = 0
        self.age = None
        self.on_assemble = None

    def stale(self) -> None:
        """Assemble at the next iteration."""
        self.age = None

    def keep(self, iteration: int) -> bool:
        """Whether the callback keeps the current matrix at this Newton iteration."""
        if self.fresh:
            self.age = 1 if self.max_age else None
            return False
        if self.max_age:
            if self.age is not None and self.age < self.max_age:
                self.age += 1
                return True
            self.age = 1
            return False
        return self.reuse and iteration > 0


def lean_callbacks(prob, w, bcs) -> None:
    """Replace DOLFINx's generic SNES residual/Jacobian callbacks by lean serial ones.

    DOLFINx's residual callback lifts the Dirichlet values into the residual (apply_lifting,
    which packs the Jacobian form's coefficients at every residual evaluation). Every iterate
    here satisfies the Dirichlet conditions already (the rest state, the predictor and the
    Newton updates, whose Dirichlet rows are identity rows with zero right-hand side, keep the
    clamp's values), so the lifting term J (g - x) is zero and the residual is the assembled
    form with the Dirichlet rows set to x - g; results agree with the generic callbacks to
    round-off. The callbacks' cost matters at the small meshes of the rod (see docs: performance).
    """
    from dolfinx.fem import assemble_vector
    from dolfinx.fem.petsc import assemble_matrix

    F, J, A, b = prob.F, prob.J, prob.A, prob.b
    arr = w.x.array

    def residual(snes, x, b_):
        xa = x.getArray(readonly=True)
        arr[:] = xa
        # one local view for the zeroing, the assembly and the Dirichlet rows: DOLFINx's
        # PETSc wrappers each open their own (half of a residual's cost at these sizes)
        with b_.localForm() as loc:
            a = loc.array_w
            a[:] = 0.0
            assemble_vector(a, F)
            for bc in bcs:
                bc.set(a, xa, -1.0)  # (x - g on the clamp's rows, as set_bc(b, bcs, x, -1))

    # prob.jacobian_policy.reuse: assemble at the first Newton iteration of a solve only and
    # reuse that matrix after it (an unassembled matrix keeps its PETSc state, so its LU
    # factors are reused as they are); .fresh forces assembly at every iteration. (The
    # callbacks hold the policy, not prob: the SNES holds the callbacks.)
    policy = prob.jacobian_policy = JacobianPolicy()

    def assemble_jacobian_now():
        """Assemble the Jacobian at the unknown's current value (also a resumed run's)."""
        A.zeroEntries()
        assemble_matrix(A, J, bcs=bcs, diag=1.0)
        A.assemble()

    def jacobian(snes, x, A_, P_):
        arr[:] = x.getArray(readonly=True)
        if policy.keep(snes.getIterationNumber()):
            return
        if policy.on_assemble is not None:
            policy.on_assemble()
        assemble_jacobian_now()  # (A_ is A: the SNES was given A for both)

    prob.solver.setFunction(residual, b)
    prob.solver.setJacobian(jacobian, A, A)
    prob.assemble_jacobian_now = assemble_jacobian_now


class NewtonSolve:
    """One SNES solve of a time step or a static load step, with its fallbacks and counters.

    A solve whose factorization fails (a PETSc error, or DIVERGED_LINEAR_SOLVE: PETSc's LU
    does not pivot) is repeated with MUMPS when the LU was left at the default; a solve that
    fails with a reused Newton matrix is repeated with a fresh one at every iteration. Counts
    into ``stats`` (``fem.stats.FE_STATS``).

    Args:
        petsc_options: the options the SNES were configured with (without the prefix).
        stats: the solver's statistics, updated in place.
    """

    def __init__(self, petsc_options: dict, stats: dict):
        self.petsc_options = petsc_options
        self.stats = stats
        self._fallback_ok: dict[int, bool] = {}

    def can_fall_back(self, snes) -> bool:
        """True if this SNES factors with PETSc's LU by default (not by the user's choice)."""
        ok = self._fallback_ok.get(snes.handle)
        if ok is None:
            pc = snes.getKSP().getPC()
            ok = (
                pc.getType() == "lu"
                and pc.getFactorSolverType() == "petsc"
                and "pc_factor_mat_solver_type" not in self.petsc_options
            )
            self._fallback_ok[snes.handle] = ok
        return ok

    def fall_back(self, snes) -> None:
        """Switch this SNES to MUMPS for good."""
        self._fallback_ok[snes.handle] = False
        pc = snes.getKSP().getPC()
        pc.reset()
        pc.setType("lu")
        pc.setFactorSolverType(FALLBACK_LU)
        self.stats["lu_fallbacks"] = self.stats.get("lu_fallbacks", 0) + 1

    def __call__(self, prob, timer: Timed, step: int, T: float) -> int:
        """Solve ``prob`` (its unknown holds the predictor); the Newton iterations it took.

        Raises:
            SolverError: the solve failed (after its fallbacks), naming step, time and reason.
        """
        t = time.perf_counter()
        a0 = timer.time
        snes = prob.solver
        unknown = prob.u  # (disc.w, or a multi-stage step's own)
        policy = getattr(prob, "jacobian_policy", None)
        reuse = policy is not None and (policy.reuse or policy.max_age > 0) and not policy.fresh
        backup = unknown.x.array.copy() if self.can_fall_back(snes) or reuse else None
        try:
            prob.solve()
        except PETSc.Error as exc:  # e.g. a factorization failing on a singular matrix
            if isinstance(exc.__cause__, KeyboardInterrupt):  # Ctrl-C inside a callback
                raise KeyboardInterrupt from None
            if backup is not None and self.can_fall_back(snes):
                unknown.x.array[:] = backup
                self.fall_back(snes)
                return self(prob, timer, step, T)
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
            and self.can_fall_back(snes)
            and reason == PETSc.SNES.ConvergedReason.DIVERGED_LINEAR_SOLVE
        ):
            unknown.x.array[:] = backup  # a zero pivot: factor with pivoting instead
            self.fall_back(snes)
            return self(prob, timer, step, T)
        if reason <= 0 and reuse:
            # a reused Newton matrix (modified Newton) may be too stale for this step: repeat
            # it with a fresh matrix at every iteration before calling it a failure
            assert policy is not None
            unknown.x.array[:] = backup
            self.stats["jacobian_refreshes"] += 1
            policy.fresh = True
            try:
                return self(prob, timer, step, T)
            finally:
                policy.fresh = False
        return self._count(snes, reason, t, timer.time - a0, step, T, unknown)

    def _count(self, snes, reason, t, assembly, step, T, unknown) -> int:
        its = snes.getIterationNumber()
        el = time.perf_counter() - t
        self.stats["assembly_time"] += assembly
        self.stats["solve_time"] += el - assembly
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
