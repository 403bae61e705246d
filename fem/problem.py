"""The dimensionless rod problem every solver takes, and the state every solver yields.

This is the contract between the scene model (``runs.scene``, SI units) and the solvers
(``fem.mol`` and ``fem.fe``). Variables and scalings follow the S.M. of the paper, section
"Non-dimensionalization": lengths by L, time by t* = (rhoA L^4 / B)^(1/2), forces by B / L^2,
X shifted by R - L so that X = 1 at the clamped outer end. In those units the dynamic elastica is
(S.M. eq. "elasticasystem", written here for a section that may vary along the rod)

    N_X' + m [C (1 - delta + delta X) + delta E Y + 2 w Y_t] = m X_tt + Upsilon X_t
    N_Y' + m [delta C Y - E (1 - delta + delta X) - 2 w X_t] = m Y_tt + Upsilon Y_t
    (b (theta' - kappa0))' - N_X sin(theta) + N_Y cos(theta) = 0,   X' = cos theta, Y' = sin theta

with w = Omega t* (signed; w^2 = delta C), b(S) = B(S)/B_ref and m(S) = rhoA(S)/rhoA_ref. The
reference section is the clamped outer end S = 1, so for a uniform beam b = m = 1 and the
equations are the paper's. Damping eta is per unit length and uniform, so Upsilon carries no m.
Boundary conditions (S.M. eq. "elasticaBCs"): X(1) = 1, Y(1) = 0, theta(1) = 0, and at S = 0
either N = 0, theta'(0) = kappa0(0) (cantilever) or X(0) = chi, Y(0) = 0, theta(0) = 0 (arch).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fem.profile import Profile
from forms.physics import Physics

SUPPORTS = ("cantilever", "arch")


@dataclass(frozen=True, kw_only=True)
class RodProblem(Physics):
    """A dimensionless rod problem (see module docstring for the equations).

    It carries the physics switches (:class:`forms.physics.Physics`, whose rule it keeps:
    inertia off means no Coriolis force and no damping) beside the geometry and the loads.

    Attributes:
        support: ``"cantilever"`` (free inner end) or ``"arch"`` (both ends clamped).
        delta: L / R, the variation of the fictitious forces along the rod.
        damping_number: Upsilon = eta L^4 / (B t*).
        end_shortening: chi in (0, 1) for the arch (inner end at X = chi); unused otherwise.
        kappa0: natural curvature L kappa0(S) (dimensionless, kappa0_hat for a uniform beam).
        thickness_ratio: h(S) / h(1); bending stiffness b = ratio^3, mass m = ratio.
        centrifugal_number: C(T) = rhoA Omega^2 R L^3 / B at dimensionless time T.
        euler_number: E(T) = rhoA dOmega/dt R L^3 / B.
        omega_tstar: Omega(T) t*, signed (the Coriolis coefficient is 2 Omega t*).
        duration: dimensionless end time T_end.
        breakpoints: dimensionless times where the loading program changes piece (for steppers).
        centrifugal, euler, coriolis, damping, inertia: the physics switches (inherited); a
            term switched off is not assembled.
    """

    support: str
    delta: float
    damping_number: float
    centrifugal_number: Callable[[float], float]
    euler_number: Callable[[float], float]
    omega_tstar: Callable[[float], float]
    duration: float
    end_shortening: float = 0.0
    kappa0: Profile = field(default_factory=lambda: Profile.constant(0.0))
    thickness_ratio: Profile = field(default_factory=lambda: Profile.constant(1.0))
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.support not in SUPPORTS:
            raise ValueError(f"support: {self.support!r} is not one of {SUPPORTS}")

    @property
    def physics(self) -> Physics:
        """The switches alone."""
        return Physics.of(self)

    @property
    def stiffness(self) -> Profile:
        """b(S) = B(S)/B_ref = (h(S)/h_ref)^3 (width uniform)."""
        tr = self.thickness_ratio
        if tr.is_constant:
            return Profile.constant(tr.values[0] ** 3)
        return Profile.from_callable(lambda S: tr(S) ** 3)

    @property
    def mass(self) -> Profile:
        """m(S) = rhoA(S)/rhoA_ref = h(S)/h_ref."""
        return self.thickness_ratio

    @property
    def uniform(self) -> bool:
        """True if the section does not vary along the rod (b = m = 1)."""
        return self.thickness_ratio.is_constant

    def forms_key(self) -> tuple | None:
        """What a solver's compiled forms and clamps fix of this problem (None: not comparable).

        Two problems with equal keys are solved by the same forms: they differ at most in
        their loading program (C, E, Omega t* of T, duration, breakpoints), which a solver
        reads at every step, and in delta and Upsilon, which are ``fem.Constant`` values
        (``RodDiscretization.rebind``). A section given by a callable has no key: two
        callables cannot be told equal.
        """
        profiles = (self.kappa0, self.thickness_ratio)
        if any(p.kind == "callable" for p in profiles):
            return None
        shape = tuple((p.kind, p.values, p.nodes) for p in profiles)
        return (self.support, float(self.end_shortening), shape, Physics.of(self))

    def loads(self, T: float) -> tuple[float, float, float]:
        """(C, E, Omega t*) at time T with the switched-off terms set to zero."""
        C = self.centrifugal_number(T) if self.centrifugal else 0.0
        E = self.euler_number(T) if self.euler else 0.0
        w = self.omega_tstar(T) if self.coriolis else 0.0
        return C, E, w


@dataclass
class RodState:
    """The rod at one dimensionless time, on the solver's output nodes (dimensionless).

    Attributes:
        T: dimensionless time.
        S: arclength nodes in [0, 1], increasing.
        X, Y: centreline (X shifted so the clamp is at X = 1), theta: tangent angle.
        NX, NY: internal force resultant (in units of B_ref / L^2), if the solver has it.
        kappa: curvature theta_S (dimensionless, in units of 1/L), if the solver has it.
        extra: solver-specific arrays (velocities, multipliers, ...).
    """

    T: float
    S: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    theta: np.ndarray
    NX: np.ndarray | None = None
    NY: np.ndarray | None = None
    kappa: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def midpoint_deflection(self) -> float:
        """Ym = y(s = L/2) / L."""
        return float(np.interp(0.5, self.S, self.Y))

    def tip(self) -> tuple[float, float]:
        """(X, Y) of the inner end S = 0."""
        return float(self.X[0]), float(self.Y[0])


def natural_shape(kappa0: Profile, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stress-free cantilever shape: theta(S) = -int_S^1 kappa0, X, Y from the clamp at (1, 0).

    For a uniform kappa0 this is the S.M.'s closed form theta = -kappa0 (1 - S),
    X = 1 - sin[kappa0 (1 - S)] / kappa0, Y = (1 - cos[kappa0 (1 - S)]) / kappa0.
    """
    S = np.asarray(S, dtype=float)
    if kappa0.is_constant:
        k = kappa0.values[0]
        theta = -k * (1.0 - S)
        if k == 0.0:
            return S.copy(), np.zeros_like(S), theta
        return 1.0 - np.sin(k * (1.0 - S)) / k, (1.0 - np.cos(k * (1.0 - S))) / k, theta
    from scipy.integrate import quad

    K = kappa0.integral(S)
    theta = K - kappa0.integral(1.0)
    th = lambda s: float(kappa0.integral(s) - kappa0.integral(1.0))  # noqa: E731
    X = np.array([1.0 - quad(lambda s: np.cos(th(s)), si, 1.0, limit=200)[0] for si in S])
    Y = np.array([-quad(lambda s: np.sin(th(s)), si, 1.0, limit=200)[0] for si in S])
    return X, Y, theta


@dataclass(frozen=True)
class RestGuess:
    """A starting guess for the unloaded equilibrium, as nodal values (dimensionless).

    Attributes:
        X, Y: centreline (clamp at X = 1), theta: tangent angle, NX, NY: contact force in
            units of B_ref / L^2; arrays of the same shape as the S they were evaluated at.
    """

    X: np.ndarray
    Y: np.ndarray
    theta: np.ndarray
    NX: np.ndarray
    NY: np.ndarray


def rest_guess(problem: RodProblem, S) -> RestGuess:
    """The starting guess of every solver's rest-state solve at C = E = 0.

    Cantilever: the stress-free natural shape (:func:`natural_shape`) with N = 0. Arch: the
    S.M.'s mode-1 guess with a straight chord between the clamps, X = chi + (1 - chi) S,
    Y = chi^(1/2) (1 - cos 2 pi S) / pi, theta = 2 chi^(1/2) sin 2 pi S, N_X = -4 pi^2, N_Y = 0.

    Both clamps hold exactly (not only to round-off): X(0) = chi, X(1) = 1, Y = theta = 0 at
    S = 0 and S = 1. The FE solver's SNES callbacks rely on it (they assume every iterate, the
    first included, carries the Dirichlet values). So X is written from whichever end is
    nearer, and the periodic terms take their argument reduced to [-1/2, 1/2]: sin(2 pi)
    is -2.4e-16 in floating point, sin(0) is 0.

    Args:
        problem: the dimensionless problem (support, kappa0, chi are used).
        S: arclength nodes in [0, 1].

    Returns:
        The guess at S.
    """
    S = np.asarray(S, dtype=float)
    zero = np.zeros_like(S)
    if problem.support == "cantilever":
        X, Y, theta = natural_shape(problem.kappa0, S)
        return RestGuess(X=X, Y=Y, theta=theta, NX=zero, NY=zero.copy())
    chi = problem.end_shortening
    sq = math.sqrt(chi)
    near_inner = S <= 0.5
    X = np.where(near_inner, chi + (1.0 - chi) * S, 1.0 - (1.0 - chi) * (1.0 - S))
    u = 2.0 * np.pi * np.where(near_inner, S, S - 1.0)  # 2 pi S reduced to [-pi, pi]
    return RestGuess(
        X=X,
        Y=sq * (1.0 - np.cos(u)) / np.pi,
        theta=2.0 * sq * np.sin(u),
        NX=np.full_like(S, -4.0 * np.pi**2),
        NY=zero,
    )


def check_resume(ck: dict, solver: str, output_times, mismatch: str | None = None) -> None:
    """Refuse a checkpoint taken by another run (the check every solver's ``solve`` makes).

    Args:
        ck: the checkpoint (``solver.checkpoint()``, possibly read back from checkpoint.npz).
        solver: this solver's name ("fe", "mol").
        output_times: this run's requested dimensionless output times.
        mismatch: the solver's own verdict on its discretization (e.g. "has N = 40, this
            solver 50"), or None if it matches; checked after the solver name.

    Raises:
        ValueError: "resume: checkpoint ...; it belongs to another run", saying what differs:
            the solver, the discretization, or an output index / time not among these outputs.
    """

    def bad(what):
        return ValueError(f"resume: checkpoint {what}; it belongs to another run")

    if str(ck.get("solver")) != solver:
        raise bad(f"is from solver {ck.get('solver')!r}, not {solver!r}")
    if mismatch is not None:
        raise bad(mismatch)
    k = int(ck["k"])
    outs = output_times
    if not (0 <= k < len(outs) and abs(outs[k] - float(ck["T"])) <= 1e-9 * max(1, outs[k])):
        raise bad(f"is at output {k} (T = {float(ck['T']):.6g}), not one of these outputs")


class SolverError(RuntimeError):
    """A solver could not advance: says which step, which time, which residual and why.

    Solvers are generators: every state yielded before the error was raised is valid, so the
    caller keeps (and writes) everything computed up to the last good step.
    """

    def __init__(
        self,
        message: str,
        step: int | None = None,
        T: float | None = None,
        residual: float | None = None,
        reason: str | None = None,
    ):
        parts = [message]
        if step is not None:
            parts.append(f"step {step}")
        if T is not None:
            parts.append(f"T = {T:.6g}")
        if residual is not None:
            parts.append(f"residual norm {residual:.3e}")
        if reason is not None:
            parts.append(f"reason {reason}")
        super().__init__("; ".join(parts))
        self.step, self.T, self.residual, self.reason = step, T, residual, reason
