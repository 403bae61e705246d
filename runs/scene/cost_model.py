"""The cost model that picks a cantilever's integrator, mesh and step for a target accuracy.

Pure Python (``runs.scene.choice`` asks it for the first choice of a scene whose
``discretization.integrator`` is "auto"). For a target max |dYm| over the run it predicts each
family's cheapest discretization and its cost, and :func:`choose` picks the cheapest family:

- error: e(N, h) = A r^k (h / t*)^p + B N^-4, the temporal part per family (its order p fitted
  in the targets' range: below the nominal 2, 3, 4 where the jerks' ringing is not resolved
  yet), the spatial part shared (N even: Ym at a vertex, order 4 of P2). r = t* / t_j
  (:func:`excitation`): the largest error of these protocols is the ringing the jerk (of
  duration t_j) excites, the larger the more abrupt the jerk is for the rod. k is fitted across
  the calibration specimens, A and B are the largest values measured on them (the upper
  envelope: a pick meets its target on the first try, the error estimate checks it);
- cost (CPU seconds of a run with its error estimate): set-up s0 + s1 N, then per step
  c0 + c1 N, per output row r0 + r1 N, and the estimate's companions as a multiple of the
  steps' cost (``estimate_factor``: their steps, ``runs.run.companions``);
- the choice: for every mesh of :data:`ELEMENTS` the step that spends the target less the
  mesh's part (times :data:`SAFETY`), at most the family's longest calibrated step, then the
  cheapest (N, h) per family and the cheapest family.

The constants come from ``python -m runs.studies.cost_model --calibrate`` and ``--fit`` (319
runs on 9 cantilever specimens against radau5 references at 48 elements; CPU times on the
shared 2-core machine, which a load inflates about evenly: only their ratios matter here);
``--holdout`` checks the picks on specimens held out of the fit. Arches are not modelled:
their snap needs adaptive generalized-alpha.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SAFETY = 0.8
"""A pick aims at this fraction of the target (as ``runs.run.accuracy.SAFETY``)."""

SPACE_ORDER = 4
"""The order of Ym's spatial error at a P2 vertex (N even)."""


@dataclass(frozen=True)
class Family:
    """One way of integrating in time, with its fitted error and cost constants.

    Attributes:
        name: the family's name; integrator: its ``discretization.integrator``.
        p: the temporal order of max |dYm| in h / t* (fitted, dimensionless).
        A: e_time = A r^k (h / t*)^p (dimensionless, as Ym).
        k: the exponent of the excitation ratio r = t* / t_j (:func:`excitation`).
        h_max: the longest step calibrated [t*]; no longer one is picked.
        setup: (s0 [s], s1 [s]): set-up CPU = s0 + s1 N.
        step: (c0 [s], c1 [s]): CPU per step = c0 + c1 N.
        row: (r0 [s], r1 [s]): CPU per output row = r0 + r1 N.
        estimate_factor: the error estimate's companions' steps over the run's (-).
    """

    name: str
    integrator: str
    p: float
    A: float
    k: float
    h_max: float
    setup: tuple[float, float]
    step: tuple[float, float]
    row: tuple[float, float]
    estimate_factor: float


@dataclass(frozen=True)
class Choice:
    """What :func:`choose` picks and what it predicts.

    Attributes:
        family, integrator: the family's name and ``discretization.integrator``.
        elements: N; time_step: the step [s].
        predicted_error: max |dYm| predicted (-); predicted_cost: CPU of the run and its
            estimate [s].
    """

    family: str
    integrator: str
    elements: int
    time_step: float
    predicted_error: float
    predicted_cost: float


B_SPACE = 0.08370
"""e_space = B_SPACE N^-4: the largest of the calibration's meshes 8 to 16 (median 0.038)."""

_ROW = (6.167e-5, 3.041e-6)  # (the output rows' cost, shared by every family)

FAMILIES = (
    Family("ga", "generalized-alpha", 1.865, 0.3576, 1.39, 0.1, (0.03394, 5.8e-6),
           (6.363e-4, 0.0), _ROW, 1.0),
    Family("radau3", "radau3", 2.29, 0.128, 1.19, 0.4, (0.04662, 4.05e-5), (8.973e-4, 0.0),
           _ROW, 3.5),
    Family("radau5", "radau5", 2.73, 0.02647, 1.34, 1.0, (0.05448, 7.47e-4),
           (1.129e-3, 1.00e-5), _ROW, 3.5),
)  # fmt: skip
"""The fitted fixed-step families (cost slopes below the fit's noise set to 0; the estimate
factors: generalized-alpha's companions at 2 dt and at (2 dt, N / 2), half a run each at most;
Radau's at dt / 2, (dt, N / 2) and 2 dt, 3.5 runs at most)."""

ELEMENTS = tuple(range(8, 68, 4))
"""The meshes considered: multiples of 4 (so that a run and its N / 2 companion both have a
vertex at S = 1/2), at least 8 (its companion at 4 elements is still in the asymptotic range
of the spatial error: 1.8e-4 at 4 elements, 9.9e-6 at 8 on the straight cantilever, a factor
18 for 2^4 = 16)."""

R_UNMODELLED = 4.0
"""The excitation ratio assumed for a loading without a jerk time (a constant Omega switched
on at once, a tabulated program): about the largest calibrated."""


def excitation(t_star: float, loading) -> float:
    """The ratio r = t* / t_j of a protocol (``loading``: a ``runs.scene.sections.Loading``).

    Other loadings: :data:`R_UNMODELLED`.
    """
    if getattr(loading, "kind", None) == "protocol" and loading.jerk_time > 0:
        return t_star / loading.jerk_time
    return R_UNMODELLED


def family_choice(
    fam: Family,
    target: float,
    t_star: float,
    duration: float,
    rows: int,
    excitation_ratio: float = 1.0,
    elements: tuple[int, ...] = ELEMENTS,
) -> Choice | None:
    """The cheapest (N, h) of one family for ``target`` (None: no mesh leaves a time budget).

    Args:
        fam: the family.
        target: max |dYm| over the run.
        t_star: the scene's t* [s].
        duration: its protocol's duration [s].
        rows: its output rows.
        excitation_ratio: r = t* / t_j (:func:`excitation`).
        elements: the meshes to consider (one, when the scene gives it).
    """
    best = None
    A = fam.A * excitation_ratio**fam.k
    for n in elements:
        e_s = B_SPACE * n**-SPACE_ORDER
        budget = SAFETY * target - e_s
        if budget <= 0.0:
            continue
        x = min((budget / A) ** (1.0 / fam.p), fam.h_max)
        steps = math.ceil(duration / (x * t_star) - 1e-9)
        step_cpu = steps * (fam.step[0] + fam.step[1] * n)
        cost = (
            fam.setup[0]
            + fam.setup[1] * n
            + (1.0 + fam.estimate_factor) * step_cpu
            + rows * (fam.row[0] + fam.row[1] * n)
        )
        c = Choice(fam.name, fam.integrator, n, x * t_star, e_s + A * x**fam.p, cost)
        if best is None or c.predicted_cost < best.predicted_cost:
            best = c
    return best


def choose(
    target: float,
    t_star: float,
    duration: float,
    rows: int,
    excitation_ratio: float = 1.0,
    families: tuple[Family, ...] = FAMILIES,
    elements: tuple[int, ...] = ELEMENTS,
) -> Choice:
    """The cheapest family and its discretization for a target max |dYm| (module docstring).

    Arguments as :func:`family_choice`; ``families``: the candidates.

    Raises:
        ValueError: a target outside (0, 1), or one that no family reaches on these meshes.
    """
    if not (0.0 < target < 1.0):
        raise ValueError(f"target: {target!r} must lie in (0, 1)")
    picks = [
        family_choice(f, target, t_star, duration, rows, excitation_ratio, elements)
        for f in families
    ]
    picks = [c for c in picks if c is not None]
    if not picks:
        raise ValueError(
            f"no integrator reaches max |dYm| = {target:g} with up to {max(elements)} elements"
        )
    return min(picks, key=lambda c: c.predicted_cost)


def family(integrator: str) -> Family | None:
    """The family of a fixed-step integrator (None: not modelled, e.g. midpoint)."""
    return next((f for f in FAMILIES if f.integrator == integrator), None)
