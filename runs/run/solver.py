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

        # (a Scene built in Python skips validation: the scene's options pass the allow-list)
        opts = {**check_scene_options(scene.solver.petsc), **(petsc_options or {})}
        assert d.time_step is not None
        tolerance: dict[str, Any] = {} if d.tolerance is None else {"tolerance": d.tolerance}
        return FESolver(
            problem,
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
            **solver_keywords,
        )
    raise SceneError(f"solver.kind: {kind!r} is not allowed; allowed one of 'mol', 'fe'")
