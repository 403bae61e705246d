"""Error control of adaptive steps: the local error, its norm, and the step controller.

A stepper estimates the local error of the step it just took (:class:`LocalError`, from
:meth:`fem.steppers.base.Stepper.local_error`); an *error norm* turns it into one number, <= 1
to accept (:class:`ErrorNorm`: the positions' and the angles' errors, the angles' in their
acoustic branch, :class:`AcousticFilter`); the :class:`StepController` proposes the next step
from it. The FE solver takes the norm and the controller as constructor arguments, so a study
can measure or replace either without touching the solver.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem

from fem.discretization import RodDiscretization


@dataclass(frozen=True)
class LocalError:
    """The estimated local errors of one step, with the values they are relative to.

    Attributes:
        h: the step.
        r, r_old, r_new: the positions' error and the positions before and after the step.
        theta, theta_old, theta_new: the angles' (None: the estimate has the positions only).
    """

    h: float
    r: np.ndarray
    r_old: np.ndarray
    r_new: np.ndarray
    theta: np.ndarray | None = None
    theta_old: np.ndarray | None = None
    theta_new: np.ndarray | None = None


def position_error_norm(
    e: np.ndarray, q_old: np.ndarray, q_new: np.ndarray, tolerance: float
) -> float:
    """RMS over the dofs of e / (tol (1 + |q|)), |q| the larger of the old and new values.

    A local error per step (absolute and relative, both tol). Per step, not per unit time: a
    per-unit-time norm (e / h) asks every step to resolve the arrest's high-frequency ringing
    of the positions to tol per unit time, which after a violent snap asks for steps far
    shorter than the motion needs; per step the global error grows like tol^(2/3).
    """
    w = tolerance * (1.0 + np.maximum(np.abs(q_old), np.abs(q_new)))
    return float(np.sqrt(np.mean((e / w) ** 2)))


def third_difference(t, y):
    """6 y[t0, t1, t2, t3], the third divided difference: about d3y/dt3 for smooth y."""
    d01, d12, d23 = ((y[i + 1] - y[i]) / (t[i + 1] - t[i]) for i in range(3))
    d012, d123 = (d12 - d01) / (t[2] - t[0]), (d23 - d12) / (t[3] - t[1])
    return 6.0 * (d123 - d012) / (t[3] - t[0])


class ErrorNorm:
    """The controlled norm of a step's local error: the larger of the positions' and angles'.

    Each per step, the tolerance absolute and relative (:func:`position_error_norm`); the
    angles' in their acoustic branch when the stepper has an ``angle_filter``
    (:class:`AcousticFilter`). A study may pass any callable ``(stepper, LocalError,
    tolerance) -> float`` instead (``FESolver(error_norm=...)``), e.g. one made of
    :meth:`positions` and :meth:`angles`.
    """

    @staticmethod
    def positions(err: LocalError, tolerance: float) -> float:
        """The positions' part of the norm."""
        return position_error_norm(err.r, err.r_old, err.r_new, tolerance)

    @staticmethod
    def angles(
        err: LocalError,
        tolerance: float,
        angle_filter: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> float:
        """The angles' part (0 if the estimate has none), through ``angle_filter`` if given."""
        if err.theta is None or err.theta_old is None or err.theta_new is None:
            return 0.0
        e = err.theta if angle_filter is None else angle_filter(err.theta)
        return position_error_norm(e, err.theta_old, err.theta_new, tolerance)

    def __call__(self, stepper, err: LocalError, tolerance: float) -> float:
        """The norm (<= 1: accept the step)."""
        if err.theta is None:
            return self.positions(err, tolerance)
        angles = self.angles(err, tolerance, getattr(stepper, "angle_filter", None))
        return max(max(0.0, self.positions(err, tolerance)), angles)


@dataclass(frozen=True)
class ControllerState:
    """The adaptive loop's state between steps (part of the checkpoint).

    Attributes:
        h_next: the step proposed next (None: the first step, ``time_step``).
        grow_ok: the next step may grow (False right after a rejection).
        h_accepted: the latest accepted step (None: none yet).
    """

    h_next: float | None = None
    grow_ok: bool = True
    h_accepted: float | None = None

    def checkpoint(self) -> dict:
        """The state as checkpoint entries (NaN for None)."""
        return {
            "h_next": math.nan if self.h_next is None else self.h_next,
            "grow_ok": self.grow_ok,
            "h_accepted": math.nan if self.h_accepted is None else self.h_accepted,
        }

    @staticmethod
    def from_checkpoint(ck: dict) -> ControllerState:
        """The state of :meth:`checkpoint`."""

        def num(key: str) -> float | None:
            v = float(ck[key]) if key in ck else math.nan
            return None if math.isnan(v) else v

        return ControllerState(num("h_next"), bool(ck.get("grow_ok", True)), num("h_accepted"))


@dataclass(frozen=True)
class StepController:
    """The adaptive step's size: h_new = h clip(safety err^(-1/order), fac_min, fac_max).

    No growth right after a rejection; a step that would leave a sliver before a stop is
    split in two. After a failed SNES solve the step is cut by ``snes_cut``.

    Attributes:
        safety, order, fac_min, fac_max: the controller (order 3: the local error per step
            is O(h^3)).
        snes_cut: the step factor after a failed SNES solve.
    """

    safety: float = 0.9
    order: float = 3.0
    fac_min: float = 0.2
    fac_max: float = 2.0
    snes_cut: float = 0.25

    def factor(self, err: float, grow_ok: bool) -> float:
        """The step factor for an error norm ``err``."""
        fac = self.safety * (1.0 / err) ** (1.0 / self.order) if err > 0 else self.fac_max
        return min(max(fac, self.fac_min), self.fac_max if grow_ok else 1.0)

    def first_state(self, time_step: float, h_max: float, state: ControllerState):
        """The state at the start of an interval: the first step ``time_step`` if none yet."""
        if state.h_next is None:
            return ControllerState(min(time_step, h_max), state.grow_ok, state.h_accepted)
        return state

    @staticmethod
    def propose(state: ControllerState, T: float, stop: float, h_min: float, h_max: float):
        """(h, T_new) of the next step from T towards ``stop``, landing on it exactly."""
        remaining = stop - T
        assert state.h_next is not None
        h = max(min(state.h_next, h_max), h_min)
        if remaining <= 1.01 * h:
            return remaining, stop
        if remaining < 2.0 * h:
            h = 0.5 * remaining
        return h, T + h

    @staticmethod
    def accepted(
        state: ControllerState, h: float, fac: float, T_new: float, stop: float
    ) -> ControllerState:
        """The state after accepting a step h with factor ``fac``.

        A step cut short to land on ``stop`` does not shrink the next one.
        """
        assert state.h_next is not None
        truncated = T_new == stop and h < state.h_next
        h_next = h * fac if not truncated else max(state.h_next, h * fac)
        return ControllerState(h_next, True, h)


class AcousticFilter:
    """The angles' local error restricted to the acoustic branch of their finite-element space.

    A P2 space on N elements carries 2N modes of theta (fewer by its clamped ends), in two
    branches (the dispersion analysis of higher-order elements, e.g. Thompson and Pinsky,
    Comput. Mech. 13, 255-275, 1994): the N lowest, the *acoustic* branch, approximate the
    rod's modes (the discrete frequencies of d2/dS2 are within 3 % of the exact ones up to
    mode N at N = 32), and the N above them, the *optical* branch, are the elements' internal
    oscillation, with frequency errors of 8 to 29 %. After an arch's arrest the step-by-step
    estimate of the angles is dominated by the ringing of the highest modes, and resolving in
    time what the mesh does not resolve in space buys no accuracy: the angles' estimate is
    measured in the acoustic branch only, the M-orthogonal projection onto the N lowest
    eigenmodes of the theta space's int theta' phi' dS = lambda int theta phi dS, theta's
    clamped values fixed. The positions' estimate is unfiltered (a mode of wavenumber k moves r
    by about theta / k, so the optical branch hardly enters it). A cut lower than the branch
    is not safe (see docs: time integration, after the arrest).

    Args:
        disc: the discretization (serial: the projection is a dense matrix on the local dofs).
    """

    def __init__(self, disc: RodDiscretization):
        import scipy.linalg as sla

        V = disc.V_t
        u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        stiff = fem.assemble_matrix(fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx))
        mass = fem.assemble_matrix(fem.form(ufl.inner(u, v) * ufl.dx))
        # theta's clamped dofs: those of the discretization's Dirichlet conditions
        fixed = np.concatenate([bc.dof_indices()[0] for bc in disc.bcs])
        self.free = np.flatnonzero(~np.isin(disc.idx_t, fixed))
        n = self.free.size
        elements = disc.mesh.topology.index_map(disc.mesh.topology.dim).size_local
        self.modes = min(elements, n)
        K = stiff.to_dense()[np.ix_(self.free, self.free)]
        M = mass.to_dense()[np.ix_(self.free, self.free)]
        self.eigenvalues, phi = sla.eigh(K, M, subset_by_index=[0, self.modes - 1])
        self._phi = phi  # M-orthonormal: phi^T M phi = I
        self._phiTM = phi.T @ M

    def __call__(self, e: np.ndarray) -> np.ndarray:
        """``e`` (theta's dof order) projected onto the acoustic branch (zero at the clamps)."""
        out = np.zeros_like(e)
        out[self.free] = self._phi @ (self._phiTM @ e[self.free])
        return out
