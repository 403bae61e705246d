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

A program given as Python callables (``Scene.with_program``) is checked (dOmega must be the
derivative of Omega) and tabulated (:func:`tabulate`): a piecewise cubic Hermite table of Omega with
dOmega as its slopes, refined until it reproduces both callables to ~1e-10, so that the scene file
can store the samples and a rerun drives the same Omega(t) bit for bit.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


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


def loading_start_time(program: AngularVelocityProgram) -> float:
    """Start of the main loading ramp (the last ramp), 0 for other programs."""
    return program.ramps[-1].t0 if program.ramps else 0.0


# --- tabulated programs -----------------------------------------------------------------------


class ProgramError(ValueError):
    """A user-supplied Omega(t) program is inconsistent or cannot be tabulated."""


class HermiteTable:
    """Omega(t) as the piecewise cubic Hermite interpolant of samples (t_i, Omega_i, dOmega_i).

    dOmega is the interpolant's exact derivative (the samples dOmega_i are its slopes) and phi its
    exact integral, so the three are consistent to round-off whatever the samples. A time listed
    twice (with equal Omega) is a jump of dOmega; dOmega is right-continuous there, as the
    protocol's ramps are.

    Args:
        t: sample times in s, non-decreasing from 0, a time at most twice, not at the ends.
        omega: Omega at the samples in rad/s.
        domega: dOmega/dt at the samples in rad/s^2.
    """

    def __init__(self, t, omega, domega):
        self.t = np.asarray(t, dtype=float)
        self.w = np.asarray(omega, dtype=float)
        self.dw = np.asarray(domega, dtype=float)
        t, w, dw = self.t, self.w, self.dw
        if not (t.ndim == 1 and t.size >= 2 and w.shape == t.shape and dw.shape == t.shape):
            raise ProgramError("samples: t, omega and domega must be arrays of equal length >= 2")
        h = np.diff(t)
        if (
            t[0] != 0.0
            or np.any(h < 0)
            or not (h[0] > 0 and h[-1] > 0)
            or np.any((h[1:] == 0) & (h[:-1] == 0))
        ):
            raise ProgramError(
                "samples: t must start at 0 and not decrease; a time may repeat "
                "once (a jump of domega), not at the ends"
            )
        if np.any(w[1:][h == 0] != w[:-1][h == 0]):
            raise ProgramError("samples: omega must be equal at a repeated time (it is continuous)")
        cell = t[1:] - t[:-1]
        full = 0.5 * cell * (w[:-1] + w[1:]) + cell**2 * (dw[:-1] - dw[1:]) / 12.0
        self.phi_nodes = np.concatenate([[0.0], np.cumsum(full)])
        # plain lists for the one-time-per-step scalar path (see Ramp._omega_scalar)
        self._tl, self._wl, self._dwl = t.tolist(), w.tolist(), dw.tolist()
        self._pl = self.phi_nodes.tolist()

    @property
    def duration(self) -> float:
        """The last sample time in s."""
        return float(self.t[-1])

    def breakpoints(self) -> tuple[float, ...]:
        """The times where dOmega jumps (listed twice), and the ends."""
        rep = self.t[1:][np.diff(self.t) == 0]
        return (0.0, *map(float, rep), self.duration)

    def _local(self, x):
        """(cell index, u in [0, 1], width, Omega and dOmega at both ends) for time(s) x.

        Plain floats take a bisect on lists (the solvers ask for one time per step, where
        numpy's per-call overhead would dominate); arrays a searchsorted. Outside the table x
        is clamped to it.
        """
        if isinstance(x, (float, int)):
            t, w, dw = self._tl, self._wl, self._dwl
            xc = min(max(float(x), t[0]), t[-1])
            i = min(max(bisect.bisect_right(t, xc) - 1, 0), len(t) - 2)
        else:
            t, w, dw = self.t, self.w, self.dw
            xc = np.clip(np.asarray(x, dtype=float), t[0], t[-1])
            i = np.clip(np.searchsorted(t, xc, side="right") - 1, 0, t.size - 2)
        h = t[i + 1] - t[i]
        return i, (xc - t[i]) / h, h, w[i], w[i + 1], dw[i], dw[i + 1]

    def omega(self, x):
        """Omega at x [s] (a float or an array), held at the end values outside the table."""
        _, u, h, w0, w1, d0, d1 = self._local(x)
        return (
            w0 + u * u * (3.0 - 2.0 * u) * (w1 - w0) + h * u * (1.0 - u) * ((1.0 - u) * d0 - u * d1)
        )

    def domega(self, x):
        """dOmega/dt at x [s]: the interpolant's derivative, right-continuous at a jump."""
        _, u, h, w0, w1, d0, d1 = self._local(x)
        return (
            6.0 * u * (1.0 - u) * (w1 - w0) / h
            + (1.0 - u) * (1.0 - 3.0 * u) * d0
            + u * (3.0 * u - 2.0) * d1
        )

    def phi(self, x):
        """int_0^x Omega in rad, exact for the interpolant (Omega held after the end)."""
        i, u, h, w0, w1, d0, d1 = self._local(x)
        u2 = u * u
        # int_0^u of the Hermite basis: H00 = u - u^3 + u^4/2, H01 = u^3 - u^4/2,
        # H10 = u^2/2 - 2u^3/3 + u^4/4, H11 = u^4/4 - u^3/3
        H01 = u2 * u - 0.5 * u2 * u2
        H10 = 0.5 * u2 - 2.0 * u2 * u / 3.0 + 0.25 * u2 * u2
        H11 = 0.25 * u2 * u2 - u2 * u / 3.0
        inside = h * (w0 * (u - H01) + w1 * H01 + h * (d0 * H10 + d1 * H11))
        scalar = isinstance(x, (float, int))
        base = self._pl[i] if scalar else self.phi_nodes[i]
        beyond = self._wl[-1] * np.maximum(
            (float(x) if scalar else np.asarray(x, float)) - self.duration, 0.0
        )
        return base + inside + (float(beyond) if scalar else beyond)


def _as_vectorized(f: Callable) -> Callable:
    """Return f accepting an array of times: f itself if it does, else f on each float."""

    def g(t):
        t = np.asarray(t, dtype=float)
        try:
            v = np.asarray(f(t), dtype=float)
            if v.shape != t.shape:
                v = np.broadcast_to(v, t.shape).astype(float)
        except (TypeError, ValueError):
            v = np.array([float(f(float(x))) for x in t.ravel()]).reshape(t.shape)
        return v

    return g


_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)


def check_derivative(
    omega: Callable,
    domega: Callable,
    duration: float,
    breakpoints=(),
    cells: int = 4096,
    rtol: float = 1e-5,
    levels: int = 3,
) -> None:
    """Raise ProgramError unless domega is the derivative of omega on [0, duration].

    On ``cells`` intervals (none straddling a breakpoint), Omega(b) - Omega(a) is compared with
    the 5-point Gauss-Legendre integral of dOmega over [a, b]; the mismatch per unit time (in
    rad/s^2) must stay below ``rtol`` times max|dOmega| + max|Omega|/duration. An interval that
    fails is split in 8 (the 64 worst), up to ``levels`` times, and only a mismatch that survives
    fails: the quadrature error at a kink of dOmega shrinks with the interval, while a wrong
    factor or sign, or a jump of dOmega not declared in breakpoints, does not.
    """
    w, dw = _as_vectorized(omega), _as_vectorized(domega)
    nodes = _segment_grid(duration, breakpoints, cells)
    a, b = nodes[:-1], nodes[1:]
    scale = None
    for level in range(levels + 1):
        h = b - a
        xq = 0.5 * (a + b)[:, None] + 0.5 * h[:, None] * _GAUSS_X[None, :]
        wa, wb, dwq = w(a), w(b), dw(xq)
        for name, x, v in (("omega", a, wa), ("omega", b, wb), ("domega", xq, dwq)):
            bad = ~np.isfinite(v)
            if bad.any():
                raise ProgramError(f"{name}({x[bad][0]:.6g} s) is not finite")
        if scale is None:
            scale = float(np.abs(dwq).max() + max(np.abs(wa).max(), np.abs(wb).max()) / duration)
        mean_dw = 0.5 * (dwq * _GAUSS_W[None, :]).sum(axis=1)
        slope = (wb - wa) / h
        mismatch = np.abs(slope - mean_dw)
        bad = mismatch > rtol * scale
        if not bad.any():
            return
        if level < levels:
            worst = np.flatnonzero(bad)[np.argsort(mismatch[bad])[-64:]]  # (bounded work)
            sub = np.linspace(0.0, 1.0, 9)
            pts = a[worst, None] + h[worst, None] * sub[None, :]
            a, b = pts[:, :-1].ravel(), pts[:, 1:].ravel()
    k = int(np.argmax(mismatch))
    raise ProgramError(
        f"domega is not the derivative of omega: the largest mismatch is over t = "
        f"[{a[k]:.6g}, {b[k]:.6g}] s, where (omega(b) - omega(a))/(b - a) = {slope[k]:.6g} "
        f"rad/s^2 but the mean of domega is {mean_dw[k]:.6g} rad/s^2 (difference "
        f"{mismatch[k]:.3g}, allowed {rtol * scale:.3g}); if domega jumps there, pass that "
        "time in breakpoints"
    )


def _segment_grid(duration: float, breakpoints, cells: int) -> np.ndarray:
    """About ``cells`` uniform intervals on [0, duration] with every breakpoint a node."""
    bps = sorted({0.0, float(duration)} | {float(b) for b in breakpoints if 0.0 < b < duration})
    parts = [
        np.linspace(p, q, max(2, math.ceil(cells * (q - p) / duration)) + 1)[:-1]
        for p, q in zip(bps, bps[1:], strict=False)
    ]
    return np.concatenate([*parts, [float(duration)]])


def tabulate(
    omega: Callable,
    domega: Callable,
    duration: float,
    breakpoints=(),
    rtol: float = 1e-10,
    max_samples: int = 200_000,
) -> HermiteTable:
    """A :class:`HermiteTable` reproducing the callables omega, domega on [0, duration].

    Checks the derivative first (:func:`check_derivative`), then bisects, interval by interval,
    until the interpolant matches omega to ``rtol`` (relative to max|Omega|, max|dOmega| T) and
    domega to 100 rtol at the quarter points of every interval. At a breakpoint where domega
    jumps the time is listed twice (left and right limits).

    Raises:
        ProgramError: domega is not omega's derivative, a value is not finite, or the table
            would need more than ``max_samples`` samples.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ProgramError(f"duration: {duration!r} is not allowed; allowed (0, inf) s")
    check_derivative(omega, domega, duration, breakpoints)
    w, dw = _as_vectorized(omega), _as_vectorized(domega)
    grid = _segment_grid(duration, breakpoints, 256)
    tw, tdw = w(grid), dw(grid)
    scale_w = max(float(np.abs(tw).max()), float(np.abs(tdw).max()) * duration)
    scale_dw = max(float(np.abs(tdw).max()), float(np.abs(tw).max()) / duration)
    tol_w, tol_dw = rtol * scale_w, 100.0 * rtol * scale_dw
    min_h = 1e-12 * duration
    # cells as (a, b) with values; refine all failing cells per pass (vectorised)
    a, b = grid[:-1], grid[1:]
    wa, wb, da, db = tw[:-1], tw[1:], tdw[:-1], tdw[1:]
    # one-sided slopes at the breakpoints: the cells ending there take domega's left limit
    eps = 1e-9 * duration
    ends_at_bp = np.isin(b, [p for p in breakpoints if 0.0 < p < duration])
    if ends_at_bp.any():
        left = dw(b[ends_at_bp] - eps)
        jump = np.abs(left - db[ends_at_bp]) > tol_dw  # a continuous dOmega keeps one node
        db = db.copy()
        db[np.flatnonzero(ends_at_bp)[jump]] = left[jump]
    done = []
    u = np.array([0.25, 0.5, 0.75])
    while a.size:
        h = b - a
        x = a[:, None] + h[:, None] * u[None, :]
        table_w = (
            wa[:, None]
            + u * u * (3 - 2 * u) * (wb - wa)[:, None]
            + h[:, None] * u * (1 - u) * ((1 - u) * da[:, None] - u * db[:, None])
        )
        table_dw = (
            6 * u * (1 - u) * ((wb - wa) / h)[:, None]
            + (1 - u) * (1 - 3 * u) * da[:, None]
            + u * (3 * u - 2) * db[:, None]
        )
        ok = (
            (np.abs(table_w - w(x)) <= tol_w).all(axis=1)
            & (np.abs(table_dw - dw(x)) <= tol_dw).all(axis=1)
        ) | (h < min_h)
        done.append(np.column_stack([a[ok], b[ok], wa[ok], wb[ok], da[ok], db[ok]]))
        if sum(d.shape[0] for d in done) + 2 * (~ok).sum() > max_samples:
            worst = a[~ok][0]
            raise ProgramError(
                f"omega could not be tabulated to {rtol:g} in {max_samples} "
                f"samples (not smooth enough near t = {worst:.6g} s); pass the "
                "times where domega jumps in breakpoints"
            )
        a, b, wa, wb, da, db = (v[~ok] for v in (a, b, wa, wb, da, db))
        m = 0.5 * (a + b)
        wm, dm = w(m), dw(m)
        a, b = np.concatenate([a, m]), np.concatenate([m, b])
        wa, wb = np.concatenate([wa, wm]), np.concatenate([wm, wb])
        da, db = np.concatenate([da, dm]), np.concatenate([dm, db])
    cells = np.concatenate(done)
    cells = cells[np.argsort(cells[:, 0], kind="stable")]
    # nodes: every cell's start, plus its end where the next cell starts with another slope
    t, wv, dv = [], [], []
    for k, (ca, cb, cwa, cwb, cda, cdb) in enumerate(cells):
        t.append(ca), wv.append(cwa), dv.append(cda)
        nxt = cells[k + 1] if k + 1 < len(cells) else None
        if nxt is None or cdb != nxt[4]:
            t.append(cb), wv.append(cwb), dv.append(cdb)
    return HermiteTable(t, wv, dv)
