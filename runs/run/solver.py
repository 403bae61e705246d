"""The solver object of a scene: the FE solver (``fem.fe``) or the MoL reference (``fem.mol``).

Both are generators (``solve(times, resume=None)``) yielding ``(k, T, RodState)`` at the
requested dimensionless output times, with ``checkpoint()`` and ``stats``. A run takes the
function that builds them as an argument (:data:`SolverFactory`, default :func:`make_solver`),
so a script or a test can hand it another solver.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from runs.errors import SceneError
from runs.scene.choice import initial_choice
from runs.scene.model import Scene
from runs.scene.petsc_options import check_scene_options
from runs.scene.validate import check_solver_limits

SolverFactory = Callable[[Scene, str, "dict | None"], Any]
"""``factory(scene, kind, petsc_options)`` -> a solver: what a run builds its solvers with."""


def make_solver(
    scene: Scene, kind: str | None = None, petsc_options: dict | None = None, **solver_keywords
):
    """The solver object for a scene (``kind`` overrides ``[solver] kind``).

    ``solver_keywords`` go to the solver's constructor as they are (seams such as ``callbacks``,
    ``controller``, ``error_norm``, ``newton`` or ``max_step`` of :class:`fem.fe.FESolver`).
    """
    kind = kind or scene.solver.kind
    # (run_scene resolves the auto keys and the integrator before; a direct caller gets this)
    scene = initial_choice(scene, kind)
    check_solver_limits(scene, kind)
    problem = scene.rod_problem()
    d = scene.discretization
    assert d.elements is not None, "the auto keys are chosen above"
    if kind == "mol":
        from fem.mol import MoLSolver

        return MoLSolver(problem, elements=d.elements, rtol=d.rtol, atol=d.atol, **solver_keywords)
    if kind == "fe":
        from fem.fe import FESolver

        return FESolver(problem, **fe_arguments(scene, petsc_options), **solver_keywords)
    raise SceneError(f"solver.kind: {kind!r} is not allowed; allowed one of 'mol', 'fe'")


def fe_arguments(scene: Scene, petsc_options: dict | None = None) -> dict[str, Any]:
    """The :class:`fem.fe.FESolver` arguments of a scene whose keys are chosen, but the problem."""
    d = scene.discretization
    # (a Scene built in Python skips validation: the scene's options pass the allow-list)
    opts = {**check_scene_options(scene.solver.petsc), **(petsc_options or {})}
    assert d.time_step is not None
    tolerance: dict[str, Any] = {} if d.tolerance is None else {"tolerance": d.tolerance}
    return dict(
        elements=d.elements,
        time_step=d.time_step / scene.groups().t_star,
        rho_inf=d.rho_inf,
        petsc_options=opts,
        adaptive=d.adaptive,
        **tolerance,
        max_steps=d.max_steps,
        integrator=d.integrator,
        error_modes=d.error_modes,
        energy="energy" in scene.output.fields,
    )


class SolverPool:
    """FE solvers kept from one run to the next in a process: forms built once per sweep.

    Building a solver (its forms' UFL signatures, the JIT cache lookup, the matrices) takes
    about 0.2 s, as long as the steps of a short cantilever run; a sweep's points differ in
    their loading, which the forms read as constants. :meth:`factory` gives one run's solver
    factory: a scene whose solver arguments (all but the time step) and problem's
    :meth:`fem.problem.RodProblem.forms_key` match a kept solver gets that solver rebound to
    its problem (``RodDiscretization.rebind``), any other one a new solver, kept for the
    next runs (the ``size`` latest). A kept solver serves one request per run at most (a run
    holding it may ask for the same discretization again), and the pool is for runs one
    after the other, not at once. Results are those of fresh solvers (``tests/test_pool.py``).
    """

    def __init__(self, size: int = 8):
        self.size = int(size)
        self._kept: dict = {}  # key -> solver, oldest first

    def factory(self) -> SolverFactory:
        """A solver factory for one run (:data:`SolverFactory`)."""
        lent: set = set()

        def build(scene: Scene, kind: str | None, petsc_options: dict | None = None):
            kind = kind or scene.solver.kind
            chosen = initial_choice(scene, kind)
            key = self._key(chosen, kind, petsc_options)
            if key is None or key in lent:
                return make_solver(chosen, kind, petsc_options)
            lent.add(key)
            solver = self._kept.pop(key, None)
            if solver is None:
                solver = make_solver(chosen, kind, petsc_options)
            else:
                check_solver_limits(chosen, kind)
                solver.disc.rebind(chosen.rod_problem())
                solver.time_step = fe_arguments(chosen, petsc_options)["time_step"]
            self._kept[key] = solver  # (the latest used last)
            while len(self._kept) > self.size:
                self._kept.pop(next(iter(self._kept)))
            return solver

        return build

    @staticmethod
    def _key(scene: Scene, kind: str, petsc_options: dict | None):
        """What must match for a kept solver to serve ``scene`` (None: never pooled)."""
        forms = scene.rod_problem().forms_key()
        if kind != "fe" or forms is None or "energy" in scene.output.fields:
            return None  # (an energy meter's balance is a run's own: not kept)
        args = fe_arguments(scene, petsc_options)
        del args["time_step"]
        args["petsc_options"] = tuple(
            sorted((k, repr(v)) for k, v in args["petsc_options"].items())
        )
        return forms, tuple(sorted(args.items()))
