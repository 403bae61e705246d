"""What every time stepper of the rod shares: the interface, the dense output, the checkpoint.

A :class:`Stepper` substitutes its update formulas into the rod's forms once (``fem.Constant``
and history ``fem.Function`` coefficients, so a step only changes numbers) and advances one
step as *prepare* (constants, history, loads, Newton predictor) -> one SNES solve by the caller
(:class:`fem.fe.FESolver`, which owns the time loop, the LU fallback and the error handling) ->
*commit*. :meth:`Stepper.save` / :meth:`Stepper.restore` undo an attempt (a frozen
:class:`Saved`), :meth:`Stepper.local_error` estimates an adaptive step's local error,
:meth:`Stepper.state` is the output at the step's end, :meth:`Stepper.checkpoint` the state to
resume from, bit for bit.

Scaling. Force and moment rows are multiplied by ``s`` ~ beta h^2 and the multiplier is solved
for as N~ = s N, so that the Jacobian stays O(1) as h shrinks (unscaled it grows like h^-4 and
Newton meets a round-off floor in the residual); :attr:`Stepper.n_scale` is the s of the N~
currently in the unknown.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
from dolfinx import fem

from fem.constants import ScalarConstants
from fem.discretization import RodDiscretization
from fem.newton import NewtonPolicy, Timed
from fem.problem import RodState
from forms.physics import Physics

if TYPE_CHECKING:
    from fem.steppers.control import LocalError
    from fem.steppers.scheme import Scheme

Checkpoint = dict[str, Any]
"""A stepper's or a solver's state as ``np.savez``-able arrays and numbers, by name."""


@dataclass(frozen=True)
class StepEnd:
    """The rod at the end of an accepted step, as the dense output needs it.

    Attributes:
        t: dimensionless time.
        r, v: positions and velocity (r dofs).
        theta: angle dofs.
        N: the contact force (physical, unscaled; the stepper's output value at t).
    """

    t: float
    r: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    N: np.ndarray


def dense_output(ends: Sequence[StepEnd], T: float | np.ndarray):
    """(r, v, theta, N) at T in [t_n, t_{n+1}], the latest step of ``ends`` (oldest first).

    ``T`` an array of m times: each field an (m, dofs) array, row i that at T[i] alone.

    Positions: the cubic Hermite interpolant of r and v at both ends of the step (interpolation
    error O(h^4), its derivative the velocity, O(h^3)); both end values are the scheme's, so
    the interpolant's error is the scheme's O(h^2) plus a higher-order term. theta: the
    quadratic through the latest three step ends (O(h^3); theta is algebraic, it has no
    derivative of its own to make a Hermite interpolant with). N: linear between the two ends
    (O(h^2), the multiplier's own order). Every interpolant reproduces the end values exactly
    and keeps the clamped values (equal at every end).
    """
    e0, e1 = ends[-2], ends[-1]
    h = e1.t - e0.t
    # (T an array of m times: every coefficient a column, every field an (m, dofs) array,
    # each element from the same operations in the same order as for one time)
    if np.ndim(T) != 0:
        T = np.asarray(T, float)[:, None]
    s = (T - e0.t) / h
    s2, s3 = s * s, s * s * s
    r = (
        (2 * s3 - 3 * s2 + 1) * e0.r
        + (s3 - 2 * s2 + s) * h * e0.v
        + (3 * s2 - 2 * s3) * e1.r
        + (s3 - s2) * h * e1.v
    )
    v = (6 * s2 - 6 * s) * (e0.r - e1.r) / h + (3 * s2 - 4 * s + 1) * e0.v + (3 * s2 - 2 * s) * e1.v
    pts = ends[-3:]
    theta = np.zeros(np.broadcast_shapes(np.shape(T), e1.theta.shape))
    for j, pj in enumerate(pts):
        w = 1.0
        for m, pm in enumerate(pts):
            if m != j:
                w *= (T - pm.t) / (pj.t - pm.t)
        theta += w * pj.theta
    N = (1.0 - s) * e0.N + s * e1.N
    return r, v, theta, N


def scaled_integrals(scale, *forms) -> list:
    """The integrals of ``forms``, each times ``scale``: the same as ``scale * (a + b)``.

    Without the Forms in between: UFL analyses every Form it constructs (a traversal of all
    its integrands), which was most of the step forms' set-up.
    """
    return [itg.reconstruct(scale * itg.integrand()) for f in forms for itg in f.integrals()]


Algebraic = tuple[np.ndarray, np.ndarray]
"""(theta, N physical) at a step end."""


@dataclass(frozen=True)
class AlgebraicHistory:
    """The algebraic unknowns at the latest two step ends, for the Newton predictor.

    Attributes:
        last: (theta, N) at the latest step end.
        previous: (theta, N) at the end before (None: only one end so far).
        h: the step between them.
    """

    last: Algebraic
    previous: Algebraic | None = None
    h: float = 0.0

    def predict(self, h: float) -> Algebraic | None:
        """(theta, N) extrapolated linearly to the end of a step h (None: nothing to go on)."""
        if self.previous is None:
            return None
        (th1, n1), (th0, n0) = self.last, self.previous
        f = h / self.h
        return th1 + f * (th1 - th0), n1 + f * (n1 - n0)

    def committed(self, current: Algebraic, h: float) -> AlgebraicHistory:
        """The history after a step h that ended at ``current``."""
        return AlgebraicHistory(current, self.last, h)

    def checkpoint(self) -> Checkpoint:
        """The history's arrays (``alg_theta1``, ``alg_N1`` repeat the latest end)."""
        ck: Checkpoint = {"alg_last_theta": self.last[0], "alg_last_N": self.last[1]}
        if self.previous is not None:
            (th1, n1), (th0, n0) = self.last, self.previous
            ck.update(alg_theta1=th1, alg_N1=n1, alg_theta0=th0, alg_N0=n0, alg_h=self.h)
        return ck

    @staticmethod
    def from_checkpoint(ck: Checkpoint) -> AlgebraicHistory:
        """The history of a :meth:`checkpoint`."""
        last = (np.array(ck["alg_last_theta"]), np.array(ck["alg_last_N"]))
        if "alg_h" not in ck:
            return AlgebraicHistory(last)
        previous = (np.array(ck["alg_theta0"]), np.array(ck["alg_N0"]))
        return AlgebraicHistory(last, previous, float(ck["alg_h"]))


@dataclass(frozen=True)
class Saved:
    """What every stepper's :meth:`Stepper.save` holds: the unknown, its scale, the step ends."""

    w: np.ndarray
    n_scale: float
    ends: tuple[StepEnd, ...]


class Stepper(ABC):
    """The interface of a time stepper, and what every stepper shares.

    The discretization, the SNES problem of a step, the multiplier scale, the step ends of the
    dense output and the checkpoint fields common to all.

    Args:
        disc: the discretization (its unknown ``disc.w`` is the step's unknown).
        physics: the terms in the forms.
        scheme: the generalized-alpha parameters (Radau: unused but for rho_inf).
        petsc_options: PETSc options without the ``rod_`` prefix.
        newton: how the steps reuse their Newton matrix.
    """

    name = ""
    """The registry's name of the stepper (``fem.steppers.registry``)."""
    checkpoint_scheme = ""
    """The tag of the stepper's checkpoint layout: a checkpoint resumes only its own."""

    def __init__(
        self,
        disc: RodDiscretization,
        physics: Physics,
        scheme: Scheme,
        petsc_options: dict | None = None,
        newton: NewtonPolicy | None = None,
    ):
        self.disc = disc
        self.physics = physics
        self.scheme = scheme
        self.petsc_options = dict(petsc_options or {})
        self.newton = newton or NewtonPolicy()
        self.n_scale = 1.0
        self.s = fem.Constant(disc.mesh, 1.0)  # row and multiplier scale of the current step
        self._s = ScalarConstants(self.s)
        self.ends: tuple[StepEnd, ...] = ()  # the latest step ends, oldest first (at most 4)
        self.forms: Any = None
        self.problem: Any = None
        self.timer: Timed | None = None

    def _build(self, F) -> None:
        self.problem = self.disc.nonlinear_problem(F, petsc_options=self.petsc_options)
        policy = getattr(self.problem, "jacobian_policy", None)  # (the lean callbacks')
        if policy is not None:
            policy.reuse = self.newton.chord
        self.timer = Timed(self.problem.solver)

    # -- the multiplier's scale --
    def set_n_scale(self, scale: float) -> None:
        """Rescale the unknown's N~ = s N to the scale ``scale``."""
        if scale != self.n_scale:
            self.disc.w.x.array[self.disc.idx_N] *= scale / self.n_scale
            self.n_scale = scale

    def _set_scale(self, s: float) -> None:
        if s != self._s.get():
            self._s.set(s)
        self.set_n_scale(s)

    def _algebraic(self) -> Algebraic:
        """(theta, N physical) now in the unknown."""
        d = self.disc
        a = d.w.x.array
        return a[d.idx_t].copy(), a[d.idx_N] / self.n_scale

    # -- interface --
    @abstractmethod
    def start(self, rdd0: np.ndarray) -> None:
        """Start from the rest state in ``disc.w`` (N unscaled) with accelerations ``rdd0``."""

    @abstractmethod
    def prepare(self, h: float, T_new: float) -> None:
        """Set the step's constants, history and loads; write the Newton predictor into w."""

    @abstractmethod
    def commit(self, h: float, T_new: float) -> None:
        """Accept the converged step to T_new: advance the history."""

    def change_step(self, h: float, h_prev: float) -> None:  # noqa: B027  (optional)
        """Adapt the history to a step h after accepted steps h_prev (adaptive stepping)."""

    @abstractmethod
    def save(self) -> Saved:
        """Everything a rejected attempt must not change (see :meth:`restore`)."""

    @abstractmethod
    def restore(self, saved: Saved) -> None:
        """Return to the state :meth:`save` returned."""

    def _saved(self) -> dict[str, Any]:
        """The :class:`Saved` fields every stepper's ``save`` holds (copies)."""
        return {"w": self.disc.w.x.array.copy(), "n_scale": self.n_scale, "ends": self.ends}

    def _restore_saved(self, saved: Saved) -> None:
        """Restore the :class:`Saved` fields every stepper's ``save`` holds."""
        self.disc.w.x.array[:] = saved.w
        self.n_scale = saved.n_scale
        self.ends = saved.ends

    def local_error(self, h: float, saved: Saved) -> LocalError:
        """The estimated local error of the step just committed (``saved``: from before it).

        Raises:
            NotImplementedError: the stepper has fixed steps only.
        """
        raise NotImplementedError(f"{self.name}: fixed steps only (no local error estimate)")

    @abstractmethod
    def position(self) -> np.ndarray:
        """R at the end of the latest step (r dofs)."""

    @abstractmethod
    def velocity(self) -> np.ndarray:
        """V = dr/dT at the end of the latest step (r dofs)."""

    def state(self, T: float) -> RodState:
        """The rod at the end of the latest step (``extra``: velocity_X, velocity_Y)."""
        return self.state_with(T, self.velocity())

    def state_with(self, T: float, velocity: np.ndarray) -> RodState:
        """The RodState of the unknown now in ``disc.w``, with this velocity."""
        d = self.disc
        v = velocity.reshape(-1, 2)[d.order_r]
        return d.state(
            T, self.n_scale, extra={"velocity_X": v[:, 0].copy(), "velocity_Y": v[:, 1].copy()}
        )

    def states_at(self, times: Sequence[float]) -> list[RodState]:
        """The rod at several times of the latest step at once (its end for T >= t_end).

        Each the state :meth:`state` or :meth:`state_with` within :meth:`interpolated` gives,
        bit for bit (``fem.discretization.RodDiscretization.states``), built from one copy of
        the unknown per output and one product for them all. The unknown is not touched.
        """
        d = self.disc
        rows = np.repeat(self._end_unknown()[None, :], len(times), axis=0)
        velocities = np.repeat(self.velocity()[None, :], len(times), axis=0)
        inner = [i for i, T in enumerate(times) if T < self.t_end]
        if inner:
            r, v, theta, N = self.interpolate_many([times[i] for i in inner])
            sel = np.asarray(inner)[:, None]
            rows[sel, d.idx_r], rows[sel, d.idx_t] = r, theta
            rows[sel, d.idx_N] = N * self.n_scale
            velocities[inner] = v
        return d.states(times, rows, self.n_scale, velocities)

    def _end_unknown(self) -> np.ndarray:
        """A copy of the unknown as :meth:`state` reads it at the latest step's end."""
        return self.disc.w.x.array.copy()

    # -- dense output: the rod between step ends --
    def _end_multiplier(self) -> np.ndarray:
        """N (physical) at the end of the latest step, as the output gives it."""
        d = self.disc
        return d.w.x.array[d.idx_N] / self.n_scale

    def _record_end(self, T: float) -> None:
        """Remember the rod at the end of the step just committed (or the start) at T."""
        d = self.disc
        a = d.w.x.array
        end = StepEnd(
            float(T),
            a[d.idx_r].copy(),
            self.velocity().copy(),
            a[d.idx_t].copy(),
            self._end_multiplier().copy(),
        )
        self.ends = (*self.ends[-3:], end)

    @property
    def t_end(self) -> float:
        """The time of the latest step end."""
        return self.ends[-1].t

    def interpolate(self, T: float):
        """(r, v, theta, N physical) at T within the latest step (:func:`dense_output`)."""
        return dense_output(self.ends, T)

    def interpolate_many(self, times: Sequence[float]):
        """:meth:`interpolate` at several times: (m, dofs) arrays.

        Row i is the value at times[i] alone, bit for bit (:func:`dense_output`).
        """
        return dense_output(self.ends, np.asarray(times, float))

    def step_polynomial(self, dofs: np.ndarray) -> tuple[float, float, np.ndarray]:
        """The positions ``dofs`` over the latest step as a polynomial (``fem.midpoint``).

        Returns (t_n, h, c) with r(t_n + x h)[dofs] = sum_k c[k] x^k, c of shape (degree + 1,
        len(dofs)): here the cubic Hermite interpolant of :func:`dense_output`.
        """
        e0, e1 = self.ends[-2], self.ends[-1]
        h = e1.t - e0.t
        r0, r1, hv0, hv1 = e0.r[dofs], e1.r[dofs], h * e0.v[dofs], h * e1.v[dofs]
        return (
            e0.t,
            h,
            np.array([r0, hv0, 3 * (r1 - r0) - 2 * hv0 - hv1, 2 * (r0 - r1) + hv0 + hv1]),
        )

    @contextmanager
    def interpolated(self, T: float) -> Iterator[np.ndarray]:
        """Within the block, ``disc.w`` holds the rod interpolated at T in the latest step.

        Yields the interpolated velocity (r dofs); the unknown is restored on exit, so the
        stepping continues untouched (assembling at the interpolated state, e.g. the energy,
        is allowed inside).
        """
        d = self.disc
        a = d.w.x.array
        keep = a.copy()
        r, v, theta, N = self.interpolate(T)
        a[d.idx_r] = r
        a[d.idx_t] = theta
        a[d.idx_N] = N * self.n_scale
        try:
            yield v
        finally:
            a[:] = keep

    # -- checkpoints --
    def checkpoint(self) -> Checkpoint:
        """The stepper's complete state as ``np.savez``-able arrays and numbers."""
        ck: Checkpoint = {
            "scheme": self.checkpoint_scheme,
            "n_scale": self.n_scale,
            "r": self.position().copy(),
            "v": self.velocity().copy(),
        }
        ck.update(self._checkpoint_fields())
        for i, e in enumerate(self.ends):
            ck.update(
                {
                    f"end{i}_t": e.t,
                    f"end{i}_r": e.r,
                    f"end{i}_theta": e.theta,
                    f"end{i}_v": e.v,
                    f"end{i}_N": e.N,
                }
            )
        return ck

    @abstractmethod
    def _checkpoint_fields(self) -> Checkpoint:
        """The stepper's own checkpoint entries (beyond scheme, n_scale, r, v, the ends)."""

    def restore_checkpoint(self, ck: Checkpoint) -> None:
        """Continue from a :meth:`checkpoint` (``disc.w`` already holds its unknown)."""
        self.n_scale = float(ck["n_scale"])
        self._restore_fields(ck)
        self.ends = tuple(
            StepEnd(
                float(ck[f"end{i}_t"]),
                np.array(ck[f"end{i}_r"], float),
                np.array(ck[f"end{i}_v"], float),
                np.array(ck[f"end{i}_theta"], float),
                np.array(ck[f"end{i}_N"], float),
            )
            for i in range(4)
            if f"end{i}_t" in ck
        )

    @abstractmethod
    def _restore_fields(self, ck: Checkpoint) -> None:
        """Restore the stepper's own state from a checkpoint (n_scale is set already)."""
