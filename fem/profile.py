"""Section properties that may vary along the rod: constant, linear or tabulated in S.

A profile is a function of the dimensionless arclength S in [0, 1] (S = 0 at the inner end,
S = 1 at the outer, clamped end). It evaluates on numpy arrays for the MoL reference and builds
the same function as a UFL expression for the finite-element forms, so a tapered beam is a
coefficient, not new code. A profile given as an arbitrary Python callable has no UFL form;
the FE solver then interpolates it (see ``fem.fe``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Profile:
    """A scalar function of the dimensionless arclength S.

    Attributes:
        kind: ``"constant"``, ``"linear"`` (from ``values[0]`` at S = 0 to ``values[1]`` at
            S = 1), ``"table"`` (piecewise linear through ``(nodes, values)``) or ``"callable"``.
        values: the constant, the two end values, or the tabulated values.
        nodes: the tabulated S nodes (strictly increasing, from 0 to 1) for ``"table"``.
        func: the vectorised callable for ``"callable"``.
    """

    kind: str
    values: tuple[float, ...] = ()
    nodes: tuple[float, ...] = ()
    func: Callable[[np.ndarray], np.ndarray] | None = field(default=None, compare=False)

    @staticmethod
    def constant(value: float) -> Profile:
        """f(S) = value."""
        return Profile("constant", (float(value),))

    @staticmethod
    def linear(inner: float, outer: float) -> Profile:
        """f(S) = inner + (outer - inner) S (a constant profile if the two are equal)."""
        if inner == outer:
            return Profile.constant(inner)
        return Profile("linear", (float(inner), float(outer)))

    @staticmethod
    def table(nodes, values) -> Profile:
        """Piecewise linear through (nodes, values), nodes in S from 0 to 1."""
        return Profile("table", tuple(map(float, values)), tuple(map(float, nodes)))

    @staticmethod
    def from_callable(func: Callable[[np.ndarray], np.ndarray]) -> Profile:
        """A vectorised callable of S (interpolated where a closed form is needed)."""
        return Profile("callable", func=func)

    @property
    def is_constant(self) -> bool:
        """True for a constant profile."""
        return self.kind == "constant"

    def __call__(self, S) -> np.ndarray:
        """Evaluate at S (scalar or array); returns a float array of S's shape."""
        S = np.asarray(S, dtype=float)
        if self.kind == "constant":
            return np.full_like(S, self.values[0])
        if self.kind == "linear":
            a, b = self.values
            return a + (b - a) * S
        if self.kind == "table":
            return np.interp(S, self.nodes, self.values)
        assert self.func is not None
        return np.asarray(self.func(S), dtype=float) * np.ones_like(S)

    def scaled(self, factor: float) -> Profile:
        """The profile multiplied by a constant."""
        if self.kind == "callable":
            f = self.func
            assert f is not None
            return Profile.from_callable(lambda S: factor * f(S))
        return Profile(self.kind, tuple(factor * v for v in self.values), self.nodes)

    def integral(self, S) -> np.ndarray:
        """The exact antiderivative int_0^S p (for natural shapes); callables use quadrature."""
        S = np.asarray(S, dtype=float)
        if self.kind == "constant":
            return self.values[0] * S
        if self.kind == "linear":
            a, b = self.values
            return a * S + 0.5 * (b - a) * S**2
        if self.kind == "table":
            x = np.asarray(self.nodes)
            y = np.asarray(self.values)
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(x))])
            i = np.clip(np.searchsorted(x, S, side="right") - 1, 0, len(x) - 2)
            ds = S - x[i]
            slope = (y[i + 1] - y[i]) / (x[i + 1] - x[i])
            return cum[i] + y[i] * ds + 0.5 * slope * ds**2
        from scipy.integrate import quad

        f = self.func
        assert f is not None
        flat = [quad(lambda s: float(f(np.asarray(s))), 0.0, s, limit=200)[0] for s in S.ravel()]
        return np.asarray(flat).reshape(S.shape)

    def ufl(self, S):
        """The profile as a UFL expression of the coordinate ``S``, or None for a callable."""
        import ufl

        if self.kind == "constant":
            return self.values[0]
        if self.kind == "linear":
            a, b = self.values
            return a + (b - a) * S
        if self.kind == "table":
            x, y = self.nodes, self.values
            expr = y[-1] + 0.0 * S
            # Build from the last segment backwards so each conditional picks its own piece.
            for k in range(len(x) - 2, -1, -1):
                seg = y[k] + (y[k + 1] - y[k]) * (S - x[k]) / (x[k + 1] - x[k])
                expr = ufl.conditional(ufl.lt(S, x[k + 1]), seg, expr)
            return expr
        return None
