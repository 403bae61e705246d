"""The physics of gyrorod in UFL: semi-discrete forms of the rotating planar Kirchhoff rod.

See :mod:`forms.rod`. Nothing in this package creates Functions, meshes, files or solvers.
"""

from forms.rod import (
    FORCE_TERMS,
    MOMENT_TERMS,
    RodCoefficients,
    RodForms,
    bending,
    centrifugal,
    contact_force,
    contact_moment,
    coriolis,
    damping,
    euler,
    inertia,
    inextensibility,
    inextensibility_acceleration,
    initial_acceleration_residual,
    rod_residual,
)

__all__ = [
    "FORCE_TERMS",
    "MOMENT_TERMS",
    "RodCoefficients",
    "RodForms",
    "bending",
    "centrifugal",
    "contact_force",
    "contact_moment",
    "coriolis",
    "damping",
    "euler",
    "inertia",
    "inextensibility",
    "inextensibility_acceleration",
    "initial_acceleration_residual",
    "rod_residual",
]
