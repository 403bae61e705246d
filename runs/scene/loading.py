"""Angular-velocity programs Omega(t): the paper's two-stage protocol, constant, or user-given.

The S.M. ("Experimental protocol", "Rotational loading model") describes a pre-load ramp from 0
to Omega_0 at 5 rad/s^2, a 2 s hold, then a ramp from Omega_0 to Omega_e at alpha whose
acceleration rises from 0 to alpha and falls back through smootherstep S2 jerk intervals of
t_j = 0.1 s, with ramp duration Delta t = (Omega_e - Omega_0)/alpha + t_j.

The paper does not say how the pre-load ramp starts and ends. We smooth its ends with the same
S2 jerk intervals: an abrupt step in dOmega/dt is an inconsistent start for the time integrators
(it costs generalized-alpha an order of accuracy) and sets off transients the hold would then
have to damp. Omega(t) is the exact integral of dOmega/dt, so Omega at the end of each ramp equals
its target to round-off, and the arm angle phi(t) = int_0^t Omega (what a lab-frame view turns the
rod by) is the exact integral of Omega, piece by piece.

A program given as Python callables or samples is a table (``runs.scene.tabulated``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runs.scene.tabulated import HermiteTable


def smootherstep(t, t0: float, t1: float, a0: float, a1: float):
    """S.M.'s S2(t; t0, t1, a0, a1) = a0 + (a1 - a0)(6u^5 - 15u^4 + 10u^3), u = (t-t0)/(t1-t0).

    Clamped to a0 before t0 and a1 after t1.
    """
    u = np.clip((np.asarray(t, dtype=float) - t0) / (t1 - t0), 0.0, 1.0)
    return a0 + (a1 - a0) * u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def _s2_integral(u):
    """int_0^u (6v^5 - 15v^4 + 10v^3) dv = u^6 - 3u^5 + 2.5u^4."""
    return u**4 * (2.5 + u * (-3.0 + u))


def _s2_double_integral(u):
    """int_0^u (v^6 - 3v^5 + 2.5v^4) dv = u^7/7 - u^6/2 + u^5/2."""
    return u**5 * (0.5 + u * (-0.5 + u / 7.0))


@dataclass(frozen=True)
class Ramp:
    """Omega from ``start`` to ``end`` at acceleration ``alpha`` beginning at ``t0``.

    The acceleration rises from 0 to alpha during the first ``jerk_time`` seconds and falls back
    during the last ones; jerk_time = 0 is an abrupt (sudden) start and stop.
    """

    t0: float
    start: float
    end: float
    alpha: float
    jerk_time: float

    @property
    def duration(self) -> float:
        """(end - start)/alpha + t_j, so that Omega(t0 + duration) = end."""
        return (self.end - self.start) / self.alpha + self.jerk_time

    @property
    def t1(self) -> float:
        """End time of the ramp [s]."""
        return self.t0 + self.duration

    def _phases(self, t):
        tau = np.asarray(t, dtype=float) - self.t0
        tj, D = self.jerk_time, self.duration
        return tau, tj, D

    def _omega_scalar(self, t: float) -> float:
        # the same formulas as omega() in plain floats: the solvers evaluate the loads at one
        # time per step, where numpy's per-call overhead was ~0.1 ms of Python per step
        tj, D, a, w0 = self.jerk_time, self.duration, self.alpha, self.start
        tau = min(max(t - self.t0, 0.0), D)
        if tj == 0.0:
            return w0 + a * tau
        if tau < tj:
            return w0 + a * tj * _s2_integral(tau / tj)
        if tau < D - tj:
            return w0 + 0.5 * a * tj + a * (tau - tj)
        u3 = min(max((tau - (D - tj)) / tj, 0.0), 1.0)
        return w0 + 0.5 * a * tj + a * (D - 2.0 * tj) + a * tj * (u3 - _s2_integral(u3))

    def _domega_scalar(self, t: float) -> float:
        tj, D, a = self.jerk_time, self.duration, self.alpha
        tau = t - self.t0
        if tau < 0.0 or tau >= D:
            return 0.0
        if tj == 0.0:
            return a
        if tau < tj:
            u = tau / tj
            return a * u**3 * (10.0 + u * (-15.0 + 6.0 * u))
        if tau < D - tj:
            return a
        u = min(max((tau - (D - tj)) / tj, 0.0), 1.0)
        return a + (0.0 - a) * u**3 * (10.0 + u * (-15.0 + 6.0 * u))

    def domega(self, t):
        """dOmega/dt [rad/s^2] of the ramp at t [s] (scalar or array)."""
        if isinstance(t, (float, int)):
            return self._domega_scalar(float(t))
        tau, tj, D = self._phases(t)
        a = self.alpha
        if tj == 0.0:
            return np.where((tau >= 0) & (tau < D), a, 0.0)
        up = smootherstep(tau, 0.0, tj, 0.0, a)
        down = smootherstep(tau, D - tj, D, a, 0.0)
        out = np.where(tau < tj, up, np.where(tau < D - tj, a, down))
        return np.where((tau < 0) | (tau >= D), 0.0, out)

    def omega(self, t):
        """Omega [rad/s] of the ramp at t [s] (scalar or array)."""
        if isinstance(t, (float, int)):
            return self._omega_scalar(float(t))
        tau, tj, D = self._phases(t)
        a, w0 = self.alpha, self.start
        tau = np.clip(tau, 0.0, D)
        if tj == 0.0:
            return w0 + a * tau
        u1 = np.clip(tau / tj, 0.0, 1.0)
        u3 = np.clip((tau - (D - tj)) / tj, 0.0, 1.0)
        w_rise = w0 + a * tj * _s2_integral(u1)
        w_mid = w0 + 0.5 * a * tj + a * (tau - tj)
        w_end_mid = w0 + 0.5 * a * tj + a * (D - 2.0 * tj)
        w_fall = w_end_mid + a * tj * (u3 - _s2_integral(u3))
        return np.where(tau < tj, w_rise, np.where(tau < D - tj, w_mid, w_fall))

    def breakpoints(self) -> tuple[float, ...]:
        """Times [s] where the ramp's acceleration changes piece (the steppers land on them)."""
        if self.jerk_time == 0.0:
            return (self.t0, self.t1)
        return (self.t0, self.t0 + self.jerk_time, self.t1 - self.jerk_time, self.t1)

    def _phi_scalar(self, t: float) -> float:
        # phi() in plain floats (one call per output row; numpy's overhead was most of a row)
        tau = t - self.t0
        tj, D, a = self.jerk_time, self.duration, self.alpha
        tc = min(max(tau, 0.0), D)
        after = (self.end - self.start) * max(tau - D, 0.0)
        if tj == 0.0:
            return 0.5 * a * tc**2 + after
        u1 = min(max(tc / tj, 0.0), 1.0)
        rise = a * tj**2 * _s2_double_integral(u1)
        m = min(max(tc - tj, 0.0), D - 2.0 * tj)
        mid = 0.5 * a * tj * m + 0.5 * a * m**2
        u3 = min(max((tc - (D - tj)) / tj, 0.0), 1.0)
        w_end_mid = 0.5 * a * tj + a * (D - 2.0 * tj)
        fall = w_end_mid * tj * u3 + a * tj**2 * (0.5 * u3**2 - _s2_double_integral(u3))
        return rise + mid + fall + after

    def phi(self, t):
        """int_{-inf}^t (omega - start) in rad: the angle this ramp's increment adds, exactly.

        Integrates each piece of :meth:`omega` in closed form (rise, constant acceleration, fall,
        then the held increment end - start), so the sum over a program's ramps is phi(t) to
        round-off.
        """
        tau = np.asarray(t, dtype=float) - self.t0
        tj, D, a = self.jerk_time, self.duration, self.alpha
        tc = np.clip(tau, 0.0, D)
        after = (self.end - self.start) * np.maximum(tau - D, 0.0)
        if tj == 0.0:
            return 0.5 * a * tc**2 + after
        u1 = np.clip(tc / tj, 0.0, 1.0)
        rise = a * tj**2 * _s2_double_integral(u1)
        m = np.clip(tc - tj, 0.0, D - 2.0 * tj)  # time spent in the constant-alpha piece
        mid = 0.5 * a * tj * m + 0.5 * a * m**2
        u3 = np.clip((tc - (D - tj)) / tj, 0.0, 1.0)
        w_end_mid = 0.5 * a * tj + a * (D - 2.0 * tj)
        fall = w_end_mid * tj * u3 + a * tj**2 * (0.5 * u3**2 - _s2_double_integral(u3))
        out = rise + mid + fall + after
        return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class AngularVelocityProgram:
    """Omega(t) [rad/s], dOmega/dt(t) [rad/s^2] and phi(t) [rad] for t in [0, duration] [s].

    Built from ramps (the paper's protocol), a constant value, or a :class:`HermiteTable` (a
    tabulated user program, see :func:`tabulate`).
    """

    duration: float
    ramps: tuple[Ramp, ...] = ()
    constant: float = 0.0
    table: HermiteTable | None = None
    label: str = ""

    def omega(self, t):
        """Omega(t) [rad/s] (scalar or array t in s)."""
        if self.table is not None:
            return self.table.omega(t)
        if isinstance(t, (float, int)):  # plain floats (see Ramp._omega_scalar)
            return self.constant + sum(r._omega_scalar(float(t)) - r.start for r in self.ramps)
        out = np.full_like(np.asarray(t, dtype=float), self.constant)
        for r in self.ramps:
            # Each ramp adds its own increment, so consecutive ramps chain exactly.
            out = out + (r.omega(t) - r.start)
        return out

    def domega(self, t):
        """dOmega/dt(t) [rad/s^2] (scalar or array t in s)."""
        if self.table is not None:
            return self.table.domega(t)
        if isinstance(t, (float, int)):
            return float(sum(r._domega_scalar(float(t)) for r in self.ramps))
        out = np.zeros_like(np.asarray(t, dtype=float))
        for r in self.ramps:
            out = out + r.domega(t)
        return out

    def phi(self, t):
        """The arm angle [rad], the integral of Omega from 0 to t (t >= 0), exact for every kind."""
        if self.table is not None:
            return self.table.phi(t)
        if isinstance(t, (float, int)):
            return self.constant * max(float(t), 0.0) + sum(
                r._phi_scalar(float(t)) for r in self.ramps
            )
        out = self.constant * np.maximum(np.asarray(t, dtype=float), 0.0)
        for r in self.ramps:
            out = out + r.phi(t)
        return float(out) if np.ndim(out) == 0 else out

    def breakpoints(self) -> tuple[float, ...]:
        """Every ramp's breakpoints and the ends 0 and duration [s], sorted."""
        pts = {0.0, self.duration}
        for r in self.ramps:
            pts.update(r.breakpoints())
        if self.table is not None:
            pts.update(self.table.breakpoints())
        return tuple(sorted(p for p in pts if 0.0 <= p <= self.duration))


def paper_protocol(
    omega_0: float,
    omega_e: float,
    alpha: float,
    jerk_time: float = 0.1,
    preload_alpha: float = 5.0,
    hold_time: float = 2.0,
    final_hold: float = 0.0,
) -> AngularVelocityProgram:
    """The S.M.'s two-stage protocol; times in s, Omega in rad/s, accelerations in rad/s^2.

    Pre-load 0 -> omega_0 at preload_alpha (ends smoothed, see module docstring), hold for
    hold_time, ramp omega_0 -> omega_e at alpha, then hold omega_e for final_hold.
    """
    ramps = []
    t = 0.0
    if omega_0 > 0.0:
        pre = Ramp(0.0, 0.0, omega_0, preload_alpha, jerk_time)
        ramps.append(pre)
        t = pre.t1 + hold_time
    main = Ramp(t, omega_0, omega_e, alpha, jerk_time)
    ramps.append(main)
    return AngularVelocityProgram(
        duration=main.t1 + final_hold, ramps=tuple(ramps), label="protocol"
    )
