"""The integrators: one registry of the time steppers, what they are and who may choose them.

``generalized-alpha`` (:class:`fem.steppers.generalized_alpha.GeneralizedAlpha`, the default)
    the one-leg generalized-alpha, rho_inf in [0, 1].
``midpoint``
    the same at rho_inf = 1: the implicit midpoint rule with the velocity projection (a scene's
    shorthand; its checkpoints are generalized-alpha's).
``radau3``, ``radau5`` (:class:`fem.steppers.radau.RadauIIA`, 2 and 3 stages)
    collocation at the Radau points; fixed steps only.
``generalized-alpha-endpoint`` (:class:`fem.steppers.endpoint.GeneralizedAlphaEndpoint`)
    every equation at t_{n+1}: a study's comparison, not a scene's choice (``user_facing``
    False).

:data:`SCENE_INTEGRATORS` are the names a scene's ``discretization.integrator`` may take;
``FESolver(integrator=...)`` takes every name here. The error modes of the adaptive estimate
are registered here too (:data:`ERROR_MODES`). Plain Python: the scene model reads this module
without DOLFINx; the steppers are imported when one is built.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fem.steppers.scheme import EndpointScheme, Scheme

Builder = Callable[..., Any]
"""(disc, physics, rho_inf, petsc_options, newton) -> a ``fem.steppers.base.Stepper``."""


@dataclass(frozen=True)
class Integrator:
    """One time integrator of the FE solver.

    Attributes:
        name: the scene's and the solver's name of it.
        order: the global temporal order of the positions, as measured on the rod (Radau
            IIA's ODE order is 2s - 1; with the rod's index-3 constraint radau5 shows one less).
        fixed_step_only: no local error estimate, so no adaptive steps.
        checkpoint_scheme: the tag of its checkpoint layout (a checkpoint resumes only its own).
        user_facing: a scene may choose it (False: studies only).
        build: (disc, physics, rho_inf, petsc_options, newton) -> the stepper.
    """

    name: str
    order: int
    fixed_step_only: bool
    checkpoint_scheme: str
    user_facing: bool
    build: Builder


def _generalized_alpha(disc, physics, rho_inf, petsc_options, newton):
    from fem.steppers.generalized_alpha import GeneralizedAlpha

    return GeneralizedAlpha(disc, physics, Scheme(rho_inf), petsc_options, newton)


def _midpoint(disc, physics, rho_inf, petsc_options, newton):
    return _generalized_alpha(disc, physics, 1.0, petsc_options, newton)


def _endpoint(disc, physics, rho_inf, petsc_options, newton):
    from fem.steppers.endpoint import GeneralizedAlphaEndpoint

    return GeneralizedAlphaEndpoint(disc, physics, EndpointScheme(rho_inf), petsc_options, newton)


def _radau(stages: int) -> Builder:
    def build(disc, physics, rho_inf, petsc_options, newton):
        from fem.steppers.radau import RadauIIA

        return RadauIIA(disc, physics, Scheme(rho_inf), petsc_options, newton, stages=stages)

    return build


INTEGRATORS: dict[str, Integrator] = {
    i.name: i
    for i in (
        Integrator("generalized-alpha", 2, False, "one-leg-1", True, _generalized_alpha),
        Integrator("midpoint", 2, False, "one-leg-1", True, _midpoint),
        Integrator("radau3", 3, True, "radau-2-1", True, _radau(2)),
        Integrator("radau5", 4, True, "radau-3-1", True, _radau(3)),
        Integrator("generalized-alpha-endpoint", 2, False, "endpoint-1", False, _endpoint),
    )
}
"""Every integrator the FE solver takes, by name."""

SCENE_INTEGRATORS = tuple(n for n, i in INTEGRATORS.items() if i.user_facing)
"""The values of a scene's ``discretization.integrator``."""

FIXED_STEP_INTEGRATORS = tuple(n for n, i in INTEGRATORS.items() if i.fixed_step_only)
"""The integrators without a local error estimate: fixed steps only."""

ERROR_MODES = ("acoustic", "all")
"""The modes of theta the adaptive error estimate measures (scene ``discretization.error_modes``):
the acoustic branch of their space (``fem.steppers.control.AcousticFilter``) or every mode."""

ACOUSTIC_MAX_ELEMENTS = 500
"""Above this many elements the angles' estimate keeps every mode: the dense eigenproblem of
the acoustic filter grows like elements^3."""


def integrator(name: str) -> Integrator:
    """The registry's entry ``name``.

    Raises:
        ValueError: for a name not in :data:`INTEGRATORS`.
    """
    if name not in INTEGRATORS:
        raise ValueError(
            f"integrator: {name!r} is not one of " + ", ".join(repr(i) for i in INTEGRATORS)
        )
    return INTEGRATORS[name]


def make_stepper(
    name: str, disc, physics, rho_inf: float, petsc_options: dict | None = None, newton=None
):
    """The ``fem.steppers.base.Stepper`` of integrator ``name`` (``midpoint``: rho_inf = 1).

    Args:
        name: a key of :data:`INTEGRATORS`.
        disc: the ``fem.discretization.RodDiscretization``.
        physics: the ``forms.physics.Physics`` switches.
        rho_inf: generalized-alpha's spectral radius at infinity.
        petsc_options: PETSc options without the ``rod_`` prefix.
        newton: the ``fem.newton.NewtonPolicy`` (None: the default).

    Raises:
        ValueError: for an unknown integrator or rho_inf outside [0, 1].
    """
    entry = integrator(name)
    stepper = entry.build(disc, physics, rho_inf, petsc_options, newton)
    stepper.name = entry.name
    stepper.checkpoint_scheme = entry.checkpoint_scheme
    return stepper
