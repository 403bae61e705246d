"""A traced equilibrium branch and the load path it follows: the data of ``fem.continuation``.

:class:`LoadPath` maps the continuation parameter p to the loads (C, E); a :class:`Branch` holds
its :class:`BranchPoint` s, the :class:`Event` s (folds, bifurcations) found between them and
why the trace stopped. Plain numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class LoadPath:
    """p -> (C, E). kind 'C' (E = E0), 'E' (C = C0) or 'Omega' (C = k p^2, E = E0)."""

    kind: str
    C0: float = 0.0
    E0: float = 0.0
    k: float = 1.0

    def __post_init__(self):
        if self.kind not in ("C", "E", "Omega"):
            raise ValueError(f"kind: {self.kind!r} is not one of ('C', 'E', 'Omega')")

    def loads(self, p: float) -> tuple[float, float]:
        """The loads (C, E) at parameter value p."""
        if self.kind == "C":
            return float(p), self.E0
        if self.kind == "E":
            return self.C0, float(p)
        return self.k * p * p, self.E0

    def dloads(self, p: float) -> tuple[float, float]:
        """(dC/dp, dE/dp) at parameter value p."""
        if self.kind == "C":
            return 1.0, 0.0
        if self.kind == "E":
            return 0.0, 1.0
        return 2.0 * self.k * p, 0.0


@dataclass
class BranchPoint:
    """One converged point of a branch (loads dimensionless; Ym, theta0, tip_Y of the state).

    Attributes:
        p: the parameter; C, E: the loads there.
        Ym: midpoint deflection y(L/2)/L; theta0: tangent angle at S = 0; tip_Y: Y(0).
        newton_its: corrector iterations; ds: the step that reached it; tangent_p: dp/ds.
        lam_min, lam_imag: real and imaginary part of the smallest finite eigenvalue of
            J v = lambda M v (nan if stability was not computed); stable: its verdict.
        q: the state vector (kept only when asked, e.g. for branch switching).
    """

    p: float
    C: float
    E: float
    Ym: float
    theta0: float
    tip_Y: float
    newton_its: int
    ds: float
    tangent_p: float
    lam_min: float = math.nan
    lam_imag: float = 0.0
    stable: bool | None = None
    q: np.ndarray | None = field(default=None, repr=False)


@dataclass
class Event:
    """A fold or a bifurcation found between two points of a branch.

    Attributes:
        kind: "fold" or "bifurcation"; p: its parameter value; Ym: the midpoint deflection there.
        index: the event lies between points index - 1 and index.
        refined: p (and q) were refined beyond the points' interpolation.
    """

    kind: str  # "fold" or "bifurcation"
    p: float
    index: int  # between points index-1 and index
    Ym: float
    refined: bool = False
    q: np.ndarray | None = field(default=None, repr=False)  # state at the event, if refined
    _before: tuple | None = field(default=None, repr=False)  # (q, p, tangent, ds) of the step


@dataclass
class Branch:
    """A traced branch: its points in order, the events found on it and why it stopped."""

    path: LoadPath
    points: list[BranchPoint] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    stop_reason: str = ""
    failed_steps: int = 0
    last_state: np.ndarray | None = field(default=None, repr=False)  # the trace's final state

    def column(self, name):
        """One BranchPoint attribute over the branch, as a float array."""
        return np.array([getattr(pt, name) for pt in self.points], dtype=float)

    @property
    def folds(self):
        """The fold events."""
        return [e for e in self.events if e.kind == "fold"]

    @property
    def bifurcations(self):
        """The bifurcation events."""
        return [e for e in self.events if e.kind == "bifurcation"]

    def rows(self) -> list[dict]:
        """One dict per point with the columns of ``branch.csv`` (no state vectors)."""
        keys = (
            "p",
            "C",
            "E",
            "Ym",
            "theta0",
            "tip_Y",
            "stable",
            "lam_min",
            "lam_imag",
            "tangent_p",
            "newton_its",
            "ds",
        )
        return [{k: getattr(pt, k) for k in keys} for pt in self.points]
