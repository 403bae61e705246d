"""The planar Kirchhoff rod in a rotating frame, written semi-discretely in UFL.

Every function here takes UFL expressions of the unknowns q = (r, theta, N) with r = (X, Y) and
N = (N_X, N_Y), of their time derivatives r_t, r_tt (whatever they are: a Function, a
generalized-alpha expression of the new state and stored history, a manufactured expression of
the coordinate), of named coefficients (``fem.Constant`` for C, E, w, delta, Upsilon, UFL
expressions of the coordinate for b(S), m(S), kappa0(S)) and of test functions, and returns a
UFL form. Nothing here creates Functions, meshes, files or solvers.

Strong form (the S.M. eq. "elasticasystem" for a section varying along the rod, see
``fem.problem``)::

    N' + m f = m r_tt + Upsilon r_t,
    (b (theta' - kappa0))' - N_X sin(theta) + N_Y cos(theta) = 0,
    X' = cos(theta),  Y' = sin(theta),

with f = f_centrifugal + f_Euler + f_Coriolis per unit mass,

    f_centrifugal = C (1 - delta + delta X, delta Y),
    f_Euler       = E (delta Y, -(1 - delta + delta X)),
    f_Coriolis    = 2 w (Y_t, -X_t).

Weak form. The force balance is tested with u = (u_X, u_Y) and N' is integrated by parts; the
moment balance is tested with psi and (b (theta' - kappa0))' is integrated by parts; the
constraint is tested with mu = (mu_X, mu_Y) (the multiplier N is the contact force)::

    force:      int m r_tt.u + Upsilon r_t.u - m f.u + N.u'                 = 0
    moment:     int b (theta' - kappa0) psi' + (N_X sin theta - N_Y cos theta) psi = 0
    constraint: int (X' - cos theta) mu_X + (Y' - sin theta) mu_Y           = 0

The boundary terms vanish where the test functions vanish (clamps) and give the natural
conditions N(0) = 0 and b (theta'(0) - kappa0(0)) = 0 at a free inner end. Residual convention:
every term is written on the side "residual = inertia + damping - loads + internal = 0", so the
load terms carry a minus sign: ``centrifugal`` returns  - int m f_centrifugal . u.

A term that a scene switches off is not added to the form at all (``rod_residual`` omits it);
it is never assembled as a zero.

Energies. Beside each term whose work is an energy sits that energy, so that an energy balance
reads the same physics as the residual: the kinetic energy K = 1/2 int m |r_t|^2 (inertia),
the bending energy U = 1/2 int b (theta' - kappa0)^2 (its derivative is ``bending``), the
centrifugal potential V (its derivative is ``centrifugal``), and the power of every other load
(``euler_power``, ``coriolis_power``, the damping's ``dissipation``). Without damping and Euler
force H = K + U + V is conserved (``rotating_frame_energy``; Coriolis does no work).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import ufl

from forms.physics import Physics

__all__ = [
    "FORCE_TERMS",
    "MOMENT_TERMS",
    "RodCoefficients",
    "RodForms",
    "bending",
    "bending_energy",
    "centrifugal",
    "centrifugal_potential",
    "centrifugal_power",
    "contact_force",
    "contact_moment",
    "coriolis",
    "coriolis_power",
    "damping",
    "dissipation",
    "euler",
    "euler_power",
    "inertia",
    "inextensibility",
    "inextensibility_acceleration",
    "initial_acceleration_residual",
    "kinetic_energy",
    "rod_residual",
    "rotating_frame_energy",
]


def _d(expr):
    """Derivative with respect to the (one-dimensional) reference arclength S."""
    return ufl.grad(expr)[..., 0] if ufl.shape(expr) else ufl.grad(expr)[0]


def _radial(r, delta):
    """The dimensionless distance from the rotation axis, x / R = 1 - delta + delta X."""
    return 1.0 - delta + delta * r[0]


# --- force balance (tested with u) --------------------------------------------------------------


def inertia(m, r_tt, u, dx=ufl.dx):
    """Translational inertia, int m r_tt . u."""
    return m * ufl.inner(r_tt, u) * dx


def kinetic_energy(m, r_t, dx=ufl.dx):
    """K = 1/2 int m |r_t|^2, the relative motion's kinetic energy (``inertia``'s energy)."""
    return 0.5 * m * ufl.inner(r_t, r_t) * dx


def damping(Upsilon, r_t, u, dx=ufl.dx):
    """Viscous damping, int Upsilon r_t . u (uniform, per unit length: carries no m)."""
    return Upsilon * ufl.inner(r_t, u) * dx


def dissipation(Upsilon, r_t, dx=ufl.dx):
    """D = int Upsilon |r_t|^2 >= 0, the power the damping takes out (``damping`` at u = r_t)."""
    return damping(Upsilon, r_t, r_t, dx)


def centrifugal(m, C, delta, r, u, dx=ufl.dx):
    """- int m C [(1 - delta + delta X) u_X + delta Y u_Y]  (centrifugal load, on the left)."""
    return -m * C * (_radial(r, delta) * u[0] + delta * r[1] * u[1]) * dx


def centrifugal_potential(m, C, delta, r, dx=ufl.dx):
    """V = - int m C [(1 - delta) X + delta (X^2 + Y^2) / 2], the centrifugal potential.

    Dimensionless -1/2 int rhoA Omega^2 |x|^2 ds, x the position from the rotation axis, less
    its constant (which is infinite at delta = 0): its derivative in a direction u is
    ``centrifugal(m, C, delta, r, u)``.
    """
    return -m * C * ((1.0 - delta) * r[0] + 0.5 * delta * ufl.inner(r, r)) * dx


def centrifugal_power(m, C, delta, r, r_t, dx=ufl.dx):
    """P = int m f_centrifugal . r_t, the centrifugal force's power (``centrifugal`` at -r_t)."""
    return -centrifugal(m, C, delta, r, r_t, dx)


def euler(m, E, delta, r, u, dx=ufl.dx):
    """- int m E [delta Y u_X - (1 - delta + delta X) u_Y]  (Euler load, moved to the residual)."""
    return -m * E * (delta * r[1] * u[0] - _radial(r, delta) * u[1]) * dx


def euler_power(m, E, delta, r, r_t, dx=ufl.dx):
    """P = int m f_Euler . r_t, the Euler force's power (``euler`` at -r_t)."""
    return -euler(m, E, delta, r, r_t, dx)


def coriolis(m, w, r_t, u, dx=ufl.dx):
    """- int m 2 w (Y_t u_X - X_t u_Y)  (Coriolis load, w = Omega t*; moved to the residual)."""
    return -m * 2.0 * w * (r_t[1] * u[0] - r_t[0] * u[1]) * dx


def coriolis_power(m, w, r_t, dx=ufl.dx):
    """P = int m f_Coriolis . r_t, identically zero (the force is normal to r_t): a check."""
    return -coriolis(m, w, r_t, r_t, dx)


def contact_force(N, u, dx=ufl.dx):
    """The internal force, int N . u' (N' integrated by parts; N(0) = 0 is natural)."""
    return ufl.inner(N, _d(u)) * dx


# --- moment balance (tested with psi) -----------------------------------------------------------


def bending(b, theta, kappa0, psi, dx=ufl.dx):
    """Bending, int b (theta' - kappa0) psi' (moment with natural curvature kappa0)."""
    return b * (_d(theta) - kappa0) * _d(psi) * dx


def bending_energy(b, theta, kappa0, dx=ufl.dx):
    """U = 1/2 int b (theta' - kappa0)^2; its derivative in a direction psi is ``bending``."""
    return 0.5 * b * (theta.dx(0) - kappa0) ** 2 * dx


def contact_moment(N, theta, psi, dx=ufl.dx):
    """Moment of the internal force (-r' x N), int (N_X sin theta - N_Y cos theta) psi."""
    return (N[0] * ufl.sin(theta) - N[1] * ufl.cos(theta)) * psi * dx


# --- constraint (tested with mu) ----------------------------------------------------------------


def inextensibility(r, theta, mu, dx=ufl.dx):
    """Inextensible and unshearable, int (X' - cos theta) mu_X + (Y' - sin theta) mu_Y."""
    rs = _d(r)
    return ((rs[0] - ufl.cos(theta)) * mu[0] + (rs[1] - ufl.sin(theta)) * mu[1]) * dx


def inextensibility_acceleration(r_tt, theta, theta_t, theta_tt, mu, dx=ufl.dx):
    """The constraint differentiated twice in time (for consistent initial accelerations).

    d^2/dT^2 (X' - cos theta) = X_tt' + sin(theta) theta_tt + cos(theta) theta_t^2, and
    d^2/dT^2 (Y' - sin theta) = Y_tt' - cos(theta) theta_tt + sin(theta) theta_t^2.
    """
    a = _d(r_tt)
    s, c = ufl.sin(theta), ufl.cos(theta)
    return (
        (a[0] + s * theta_tt + c * theta_t**2) * mu[0]
        + (a[1] - c * theta_tt + s * theta_t**2) * mu[1]
    ) * dx


# --- assembling the named terms -----------------------------------------------------------------


@dataclass
class RodCoefficients:
    """Named coefficients of the rod forms.

    C, E, w, delta, Upsilon: scalars (``fem.Constant`` so that changing them never recompiles);
    b, m, kappa0: UFL expressions of the coordinate (or Constants / floats for uniform sections).
    """

    C: Any
    E: Any
    w: Any
    delta: Any
    Upsilon: Any
    b: Any = 1.0
    m: Any = 1.0
    kappa0: Any = 0.0


@dataclass
class RodForms:
    """The three residual blocks, each the sum of its named terms (``terms`` keeps them apart)."""

    force: Any
    moment: Any
    constraint: Any
    terms: dict = field(default_factory=dict)

    def residual(self, row_scale=None):
        """The sum force + moment + constraint; force and moment rows times ``row_scale``."""
        if row_scale is None:
            return self.force + self.moment + self.constraint
        return row_scale * (self.force + self.moment) + self.constraint


def rod_residual(
    q,
    tests,
    coeffs: RodCoefficients,
    physics: Physics | None = None,
    r_t=None,
    r_tt=None,
    dx=ufl.dx,
) -> RodForms:
    """The rod residual: force, moment and constraint blocks built from the named terms.

    Args:
        q: (r, theta, N), UFL expressions of the unknowns (r and N vectors of length 2).
        tests: (u, psi, mu), test functions of the three blocks.
        coeffs: the named coefficients.
        physics: which effects enter (:class:`forms.physics.Physics`); a term switched off is
            not in the form. None: every term.
        r_t: UFL expression of the velocity of r (needed with inertia: damping, Coriolis).
        r_tt: UFL expression of the acceleration of r (needed with inertia).
        dx: the integration measure (carrying the quadrature degree).
    """
    r, theta, N = q
    u, psi, mu = tests
    k = coeffs
    physics = physics if physics is not None else Physics()
    terms: dict[str, ufl.Form] = {}
    if physics.inertia:
        if r_tt is None or r_t is None:
            raise ValueError("inertia needs r_t and r_tt")
        terms["inertia"] = inertia(k.m, r_tt, u, dx)
        if physics.damping:
            terms["damping"] = damping(k.Upsilon, r_t, u, dx)
        if physics.coriolis:
            terms["coriolis"] = coriolis(k.m, k.w, r_t, u, dx)
    if physics.centrifugal:
        terms["centrifugal"] = centrifugal(k.m, k.C, k.delta, r, u, dx)
    if physics.euler:
        terms["euler"] = euler(k.m, k.E, k.delta, r, u, dx)
    terms["contact_force"] = contact_force(N, u, dx)
    terms["bending"] = bending(k.b, theta, k.kappa0, psi, dx)
    terms["contact_moment"] = contact_moment(N, theta, psi, dx)
    terms["inextensibility"] = inextensibility(r, theta, mu, dx)

    return RodForms(
        force=_sum(terms, FORCE_TERMS),
        moment=_sum(terms, MOMENT_TERMS),
        constraint=terms["inextensibility"],
        terms=terms,
    )


FORCE_TERMS = ("inertia", "damping", "coriolis", "centrifugal", "euler", "contact_force")
MOMENT_TERMS = ("bending", "contact_moment")


def _sum(terms, names):
    # one Form of all the terms' integrals: UFL analyses every Form it constructs (a traversal
    # of all its integrands), so a chain of "+" costs a traversal per term added
    integrals = [itg for n in names if n in terms for itg in terms[n].integrals()]
    return ufl.Form(integrals) if integrals else None


def initial_acceleration_residual(
    q0,
    r_t0,
    theta_t0,
    unknowns,
    tests,
    coeffs: RodCoefficients,
    physics: Physics | None = None,
    dx=ufl.dx,
):
    """Residual for consistent accelerations at a known state q0 = (r0, theta0, .).

    Unknowns (r_tt, theta_tt, N): the force balance at (r0, r_t0) with r_tt unknown, the moment
    balance at theta0 with N unknown, and the twice time-differentiated constraint. Linear in the
    unknowns; well posed for the stable element pairs (the same saddle-point structure as a
    time step in the limit of a vanishing step).
    """
    r0, theta0, _ = q0
    r_tt, theta_tt, N = unknowns
    u, psi, mu = tests
    forms = rod_residual((r0, theta0, N), tests, coeffs, physics, r_t=r_t0, r_tt=r_tt, dx=dx)
    return (
        forms.force
        + forms.moment
        + inextensibility_acceleration(r_tt, theta0, theta_t0, theta_tt, mu, dx)
    )


def rotating_frame_energy(coeffs: RodCoefficients, r, theta, r_t, dx=ufl.dx):
    """H = K + U + V, the rod's energy in the rotating frame at (r, theta) moving with r_t.

    Conserved where the frame spins steadily and nothing damps (no Euler force, no damping):
    the Coriolis force does no work and the contact force none on an inextensible rod.
    """
    k = coeffs
    integrals = [
        itg
        for f in (
            kinetic_energy(k.m, r_t, dx),
            bending_energy(k.b, theta, k.kappa0, dx),
            centrifugal_potential(k.m, k.C, k.delta, r, dx),
        )
        for itg in f.integrals()
    ]
    return ufl.Form(integrals)
