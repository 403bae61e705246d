"""The linear buckling threshold C* of a straight cantilever, with numpy alone.

The same linear problem as ``fem.references.cantilever_threshold`` (its docstring derives it):
with the state y = (theta, mu, Y, P) the linearization is y' = A(S; C) y,

    theta' = mu / b,   mu' = -C G theta + delta C P,   Y' = theta,   P' = m Y,

mu(0) = P(0) = 0 at the free end, theta(1) = Y(1) = 0 at the clamp. Being linear, it is
shot once for all starts: the propagator Phi(1) (y(1) = Phi y(0)) is the product of the
classical Runge-Kutta step matrices of the steps over S (each a 4 x 4 matrix, all of them
computed at once), and a buckling mode exists where the determinant Phi_00 Phi_22 - Phi_02
Phi_20 of the end values of the starts (theta, Y) = (1, 0) and (0, 1) vanishes. C* is its first
sign change on a scan in C (on a coarse grid in S, many C at once), polished by the Illinois
method on the determinant Richardson-extrapolated from 256 and 512 steps (error O(h^6); within
1e-10 of the scipy reference, ``tests/test_stability.py``). A run's onset classification
needs C* (``runs.run.onset``), and this costs neither scipy's import nor its integrator's
Python loop.
"""

from __future__ import annotations

import numpy as np

STEPS = 512
"""Runge-Kutta steps over S of the polished determinant (and half of them, extrapolated)."""

SCAN_STEPS = 64
"""Steps over S of the scan, which only brackets the first sign change."""


def _profile(p, S: np.ndarray) -> np.ndarray:
    if p is None:
        return np.ones_like(S)
    if callable(p):
        return np.asarray(p(S), dtype=float) * np.ones_like(S)
    return float(p) * np.ones_like(S)


class _Propagator:
    """The determinant of the shots' end values as a function of C, on n steps over S."""

    def __init__(self, delta: float, b, m, n: int):
        self.n, self.h = n, 1.0 / n
        half = np.linspace(0.0, 1.0, 2 * n + 1)  # step ends and midpoints
        quarter = np.linspace(0.0, 1.0, 4 * n + 1)
        g = _profile(m, quarter) * (1.0 - delta + delta * quarter)  # G' = m (1 - delta + delta S)
        q = 0.25 * self.h
        G = np.concatenate([[0.0], np.cumsum(q / 3.0 * (g[:-1:2] + 4.0 * g[1::2] + g[2::2]))])
        self.inv_b, self.m, self.G, self.delta = (
            1.0 / _profile(b, half),
            _profile(m, half),
            G,
            delta,
        )

    def _A(self, C: np.ndarray) -> np.ndarray:
        """A(S; C) at the half-grid points: (len(C), 2n + 1, 4, 4)."""
        A = np.zeros((C.size, self.G.size, 4, 4))
        A[:, :, 0, 1] = self.inv_b
        A[:, :, 1, 0] = -C[:, None] * self.G
        A[:, :, 1, 3] = self.delta * C[:, None]
        A[:, :, 2, 0] = 1.0
        A[:, :, 3, 2] = self.m
        return A

    def det(self, C) -> np.ndarray:
        """The determinant at each C (an array of C, or a number)."""
        C = np.atleast_1d(np.asarray(C, float))
        A, h, eye = self._A(C), self.h, np.eye(4)
        A0, A1, A2 = A[:, 0:-1:2], A[:, 1::2], A[:, 2::2]
        K1 = A0
        K2 = A1 @ (eye + 0.5 * h * K1)
        K3 = A1 @ (eye + 0.5 * h * K2)
        K4 = A2 @ (eye + h * K3)
        P = eye + h / 6.0 * (K1 + 2.0 * K2 + 2.0 * K3 + K4)  # (len(C), n, 4, 4), step by step
        while P.shape[1] > 1:  # the product, later steps on the left, pairwise
            if P.shape[1] % 2:
                P = np.concatenate([P, np.broadcast_to(eye, (C.size, 1, 4, 4))], axis=1)
            P = P[:, 1::2] @ P[:, 0::2]
        Phi = P[:, 0]
        return Phi[:, 0, 0] * Phi[:, 2, 2] - Phi[:, 0, 2] * Phi[:, 2, 0]


def cantilever_threshold(
    delta: float = 0.0, b=None, m=None, dC: float = 0.25, C_max: float = 400.0
) -> float:
    """C* of a straight cantilever with sections b(S), m(S) (module docstring).

    Args as ``fem.references.cantilever_threshold``: delta = L / R, b and m numbers or
    vectorized callables (default 1), the scan's step dC and its end C_max.

    Raises:
        RuntimeError: no threshold below C_max.
    """
    scan = _Propagator(float(delta), b, m, SCAN_STEPS)
    coarse, fine = (_Propagator(float(delta), b, m, n) for n in (STEPS // 2, STEPS))

    def det(c: float) -> float:  # (Richardson: the O(h^4) terms cancel)
        d_c, d_f = float(coarse.det(c)[0]), float(fine.det(c)[0])
        return d_f + (d_f - d_c) / 15.0

    Cs = np.arange(1, int(C_max / dC) + 1) * dC
    for start in range(0, Cs.size, 64):
        chunk = Cs[start : start + 64]
        signs = np.sign(np.concatenate([[1.0], scan.det(chunk)]))
        change = np.nonzero(signs[1:] != signs[:-1])[0]
        if change.size:
            j = start + int(change[0])
            lo = Cs[j - 1] if j > 0 else 0.0
            return _root(det, max(lo - dC, 0.0), Cs[j] + dC, dC)
    raise RuntimeError(f"no buckling threshold below C = {C_max} (delta = {float(delta)})")


def _root(det, lo: float, hi: float, dC: float) -> float:
    """The first zero of det in [lo, hi] (found by the coarse scan near its middle)."""
    grid = np.linspace(lo, hi, 9)
    vals = np.array([det(c) if c > 0 else 1.0 for c in grid])
    k = int(np.nonzero(np.sign(vals[1:]) != np.sign(vals[:-1]))[0][0])
    a, b, fa, fb = grid[k], grid[k + 1], vals[k], vals[k + 1]
    side = 0
    for _ in range(100):  # Illinois (regula falsi with halving)
        c = (a * fb - b * fa) / (fb - fa)
        fc = det(c)
        if fc == 0.0 or abs(b - a) < 1e-13 * max(1.0, abs(c)):
            return float(c)
        if np.sign(fc) == np.sign(fb):
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
    return float(c)
