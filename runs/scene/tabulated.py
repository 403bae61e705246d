"""Angular-velocity programs given as samples or as Python callables: a Hermite table.

A program given as Python callables (``Scene.with_program``) is checked (dOmega must be the
derivative of Omega) and tabulated (:func:`tabulate`): a piecewise cubic Hermite table of Omega with
dOmega as its slopes, refined until it reproduces both callables to ~1e-10, so that the scene file
can store the samples and a rerun drives the same Omega(t) bit for bit.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable

import numpy as np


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


def _as_vectorized(f: Callable, name: str = "omega") -> Callable:
    """Return f accepting an array of times: f itself if it does, else f on each float.

    A complex value is refused (ProgramError), not cast to its real part.
    """

    def call(x):
        with np.errstate(all="ignore"):  # (a non-finite value is refused by the callers)
            return f(x)

    def real(v, t):
        v = np.asarray(v)
        if np.iscomplexobj(v) and np.any(np.imag(v) != 0):
            k = int(np.flatnonzero(np.imag(v).ravel() != 0)[0]) if v.ndim else 0
            x = float(np.ravel(t)[min(k, np.size(t) - 1)])
            raise ProgramError(f"{name}({x:.6g} s) = {v.ravel()[k]!r} is complex; allowed real")
        return np.real(v)

    def one(x: float) -> float:
        v = real(call(x), x)
        if np.size(v) != 1:
            raise ProgramError(
                f"{name}({x:.6g} s) has shape {np.shape(v)}; allowed one number per time"
            )
        return float(np.ravel(v)[0])

    def g(t):
        t = np.asarray(t, dtype=float)
        try:
            v = np.asarray(real(call(t), t), dtype=float)
            if v.shape != t.shape:
                v = np.broadcast_to(v, t.shape).astype(float)
        except (TypeError, ValueError):
            v = np.array([one(float(x)) for x in t.ravel()]).reshape(t.shape)
        return v

    return g


MAX_BREAKPOINTS = 1000
"""The most breakpoints a program may declare (each splits the tabulation's grid)."""

KINK_SHIFT = 0.3819660112501051
"""The second derivative check's grid is the first shifted by this fraction of a cell
(1 - 1/golden ratio): a jump of dOmega on a node of one grid is inside a cell of the other."""


def check_breakpoints(breakpoints, duration: float) -> tuple[float, ...]:
    """The breakpoints as floats, sorted, or ProgramError: real numbers in (0, duration)."""
    try:
        bps = list(breakpoints)
    except TypeError:
        raise ProgramError(f"breakpoints: {breakpoints!r} is not a list of times") from None
    if len(bps) > MAX_BREAKPOINTS:
        raise ProgramError(f"breakpoints: {len(bps)} given; allowed at most {MAX_BREAKPOINTS}")
    for b in bps:
        ok = isinstance(b, (int, float, np.floating, np.integer)) and not isinstance(b, bool)
        if not (ok and math.isfinite(b) and 0.0 < b < duration):
            raise ProgramError(
                f"breakpoints: {b!r} is not allowed; allowed times in (0, {duration:g}) s"
            )
    return tuple(sorted(float(b) for b in bps))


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
    w, dw = _as_vectorized(omega, "omega"), _as_vectorized(domega, "domega")
    for shift in (0.0, KINK_SHIFT):
        nodes = _segment_grid(duration, breakpoints, cells, shift)
        _check_derivative_on(nodes, w, dw, duration, rtol, levels)


def _check_derivative_on(nodes, w, dw, duration: float, rtol: float, levels: int) -> None:
    """:func:`check_derivative` on the cells between ``nodes``."""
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
            with np.errstate(over="ignore"):
                scale = float(
                    np.abs(dwq).max() + max(np.abs(wa).max(), np.abs(wb).max()) / duration
                )
            if not math.isfinite(scale):
                raise ProgramError(
                    f"omega over {duration:.6g} s: max |omega| / duration is beyond any "
                    "floating-point number; allowed a finite rate"
                )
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


def _segment_grid(duration: float, breakpoints, cells: int, shift: float = 0.0) -> np.ndarray:
    """About ``cells`` uniform intervals on [0, duration] with every breakpoint a node.

    ``shift``: the interior nodes of each segment moved by this fraction of a cell.
    """
    bps = sorted({0.0, float(duration)} | {float(b) for b in breakpoints if 0.0 < b < duration})
    parts = []
    for p, q in zip(bps, bps[1:], strict=False):
        n = max(2, math.ceil(cells * ((q - p) / duration)))  # (no overflow at 1e308 s)
        inner = p + (q - p) * ((np.arange(n) + shift) / n)
        parts.append(np.concatenate([[p], inner[inner > p]]) if shift else inner)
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
    breakpoints = check_breakpoints(breakpoints, duration)
    check_derivative(omega, domega, duration, breakpoints)
    w, dw = _as_vectorized(omega, "omega"), _as_vectorized(domega, "domega")
    cells, tol_w, tol_dw = _first_cells(w, dw, duration, breakpoints, rtol)
    done = _refine(cells, w, dw, tol_w, tol_dw, 1e-12 * duration, rtol, max_samples)
    return HermiteTable(*_nodes(done))


def _first_cells(w, dw, duration: float, breakpoints, rtol: float):
    """The cells of a 256-interval grid, with the tolerances on Omega and dOmega.

    A cell is (a, b, Omega(a), Omega(b), dOmega(a), dOmega(b)); one ending at a breakpoint
    where dOmega jumps takes its left limit there.
    """
    grid = _segment_grid(duration, breakpoints, 256)
    tw, tdw = w(grid), dw(grid)
    scale_w = max(float(np.abs(tw).max()), float(np.abs(tdw).max()) * duration)
    scale_dw = max(float(np.abs(tdw).max()), float(np.abs(tw).max()) / duration)
    tol_w, tol_dw = rtol * scale_w, 100.0 * rtol * scale_dw
    a, b = grid[:-1], grid[1:]
    wa, wb, da, db = tw[:-1], tw[1:], tdw[:-1], tdw[1:]
    eps = 1e-9 * duration
    ends_at_bp = np.isin(b, [p for p in breakpoints if 0.0 < p < duration])
    if ends_at_bp.any():
        left = dw(b[ends_at_bp] - eps)
        jump = np.abs(left - db[ends_at_bp]) > tol_dw  # a continuous dOmega keeps one node
        db = db.copy()
        db[np.flatnonzero(ends_at_bp)[jump]] = left[jump]
    return (a, b, wa, wb, da, db), tol_w, tol_dw


_QUARTERS = np.array([0.25, 0.5, 0.75])


def _fits(cells, w, dw, tol_w: float, tol_dw: float, min_h: float) -> np.ndarray:
    """Which cells the cubic Hermite interpolant fits at their quarter points (or too short)."""
    a, b, wa, wb, da, db = cells
    u = _QUARTERS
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
    return (
        (np.abs(table_w - w(x)) <= tol_w).all(axis=1)
        & (np.abs(table_dw - dw(x)) <= tol_dw).all(axis=1)
    ) | (h < min_h)


def _refine(cells, w, dw, tol_w, tol_dw, min_h, rtol, max_samples) -> np.ndarray:
    """Halve every cell that does not fit until all do; the cells sorted by their start."""
    done = []
    while cells[0].size:
        ok = _fits(cells, w, dw, tol_w, tol_dw, min_h)
        done.append(np.column_stack([c[ok] for c in cells]))
        if sum(d.shape[0] for d in done) + 2 * (~ok).sum() > max_samples:
            raise ProgramError(
                f"omega could not be tabulated to {rtol:g} in {max_samples} "
                f"samples (not smooth enough near t = {cells[0][~ok][0]:.6g} s); pass the "
                "times where domega jumps in breakpoints"
            )
        a, b, wa, wb, da, db = (v[~ok] for v in cells)
        m = 0.5 * (a + b)
        wm, dm = w(m), dw(m)
        cells = (
            np.concatenate([a, m]),
            np.concatenate([m, b]),
            np.concatenate([wa, wm]),
            np.concatenate([wm, wb]),
            np.concatenate([da, dm]),
            np.concatenate([dm, db]),
        )
    out = np.concatenate(done)
    return out[np.argsort(out[:, 0], kind="stable")]


def _nodes(cells: np.ndarray) -> tuple[list, list, list]:
    """(t, Omega, dOmega) of the table's nodes.

    Every cell's start, and its end where the next cell starts with another slope (a jump of
    dOmega: the time listed twice).
    """
    t, wv, dv = [], [], []
    for k, (ca, cb, cwa, cwb, cda, cdb) in enumerate(cells):
        t.append(ca), wv.append(cwa), dv.append(cda)
        nxt = cells[k + 1] if k + 1 < len(cells) else None
        if nxt is None or cdb != nxt[4]:
            t.append(cb), wv.append(cwb), dv.append(cdb)
    return t, wv, dv
