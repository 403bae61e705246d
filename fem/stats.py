"""The solvers' statistics: one registry of the keys each solver's ``stats`` dict holds.

A run's summary (``solver_stats``) is this dict. Per-run entries are reset by every ``solve``;
the others describe the solver object (its set-up, the error modes it measures). Plain
Python: importing it needs no DOLFINx.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

StatValue = int | float | str | None


@dataclass(frozen=True)
class Stat:
    """One entry of a solver's ``stats``.

    Attributes:
        name: the key.
        meaning: what it counts or times (times in s).
        initial: its value before anything is counted.
        per_run: reset at the start of every ``solve`` (False: kept over runs).
    """

    name: str
    meaning: str
    initial: StatValue = 0
    per_run: bool = True


FE_STATS = (
    Stat(
        "angle_error_modes",
        "the modes of theta the adaptive error estimate measures: their number, or 'all'",
        "all",
        per_run=False,
    ),
    Stat("steps", "accepted steps (quasi-static: load steps)"),
    Stat("newton_iterations", "Newton iterations, in total"),
    Stat("newton_max", "the most Newton iterations of one solve"),
    Stat("snes_failures", "failed SNES solves, including those retried"),
    Stat("step_halvings", "fixed steps: steps retried as two half steps"),
    Stat("rejected_error", "adaptive: steps repeated for their local error"),
    Stat("rejected_snes", "adaptive: steps repeated, shorter, after a failed SNES solve"),
    Stat("jacobian_refreshes", "steps repeated with a fresh Newton matrix at every iteration"),
    Stat("min_step", "the shortest accepted step", None),
    Stat("max_step", "the longest accepted step", None),
    Stat("wall_time", "the run's wall time", 0.0),
    Stat("setup_time", "building the forms and the solvers", 0.0, per_run=False),
    Stat("assembly_time", "the residual and Jacobian callbacks", 0.0),
    Stat("solve_time", "SNES minus assembly: LU, line search, ...", 0.0),
    Stat("other_time", "predictor, history, output", 0.0),
)
"""The FE solver's statistics. ``lu_fallbacks`` (SNES switched to MUMPS after a failed
factorization) is added when it first happens."""

MOL_STATS = (
    Stat("steps", "Radau steps (quasi-static: accepted load steps)"),
    Stat("rejected_steps", "quasi-static: rejected load steps (Radau does not expose its own)"),
    Stat("rhs_evaluations", "right-hand side (or static residual) evaluations"),
    Stat("jacobian_evaluations", "Jacobian evaluations"),
    Stat("lu_decompositions", "LU decompositions"),
    Stat("wall_time", "solver time, without the caller's time between outputs", 0.0),
)
"""The MoL solver's statistics. Dynamic runs add ``segments``, the end times of their
integration segments."""


def initial_stats(registry: Iterable[Stat]) -> dict[str, Any]:
    """A fresh ``stats`` dict of a solver."""
    return {s.name: s.initial for s in registry}


def reset_run_stats(stats: dict, registry: Iterable[Stat]) -> None:
    """Reset the per-run entries of ``stats`` (the others, and added keys, stay)."""
    stats.update({s.name: s.initial for s in registry if s.per_run})
