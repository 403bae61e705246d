"""Accuracy on demand: is the target met, and if not, which finer choice to run next.

Keys left ``auto`` (elements, time_step, tolerance) get a first choice from the target and
the known orders (``runs.scene.choice``); after the run the estimate (``runs.run.estimate``)
checks the target, and a run that misses it is repeated with the parts that are too large
refined by the known orders (a budget of a fifth of the target for the mesh, which is cheap,
the rest for the time step), at most :data:`MAX_ATTEMPTS` runs in all.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

from runs.run.companions import space_order
from runs.run.estimate import Estimate
from runs.scene.choice import TIME_ORDER, _mult4, curvature_elements
from runs.scene.model import Scene

MAX_ATTEMPTS = 4
"""Runs of an accuracy-on-demand scene at most: the first choice and three refinements."""

MIN_REFINEMENT = 0.7
"""A refined step (or mesh spacing) is at most this fraction of the last: where the error
falls slower than the order says (outside the asymptotic range), the order alone would
creep."""

SPACE_BUDGET = 0.2
"""The share of the target allotted to the mesh when a run is refined (the cheap knob)."""
SAFETY = 0.8
"""Refined runs aim at this fraction of the target."""


@dataclass
class AccuracyTarget:
    """The accuracy asked of a run and what the attempts so far chose and found.

    Attributes:
        target: ``discretization.accuracy``.
        chosen: the keys left auto, chosen for the target.
        attempts: one record per finished run (its discretization and estimated error).
        wall0: ``time.perf_counter()`` when the first attempt started.
    """

    target: float
    chosen: tuple[str, ...]
    attempts: list = field(default_factory=list)
    wall0: float = field(default_factory=time.perf_counter)


def resumed_target(summary: dict, scene: Scene) -> AccuracyTarget:
    """The accuracy target of an interrupted run, from its summary.json, to resume it with.

    The target, the keys chosen for it and the attempts before the interrupted one (whose
    end, if recorded, is dropped: the resumed run is that attempt); without them (an older
    run), the scene's target and no chosen keys. What a summary holds is checked for type
    only: a resumed run's estimate decides whether the target is met.
    """
    prev = summary.get("accuracy")
    prev = prev if isinstance(prev, dict) else {}
    target = prev.get("target")
    if isinstance(target, bool) or not isinstance(target, (int, float)):
        target = scene.discretization.accuracy
    chosen = prev.get("chosen")
    chosen = tuple(k for k in chosen if isinstance(k, str)) if isinstance(chosen, list) else ()
    attempts = prev.get("attempts")
    attempts = [a for a in attempts if isinstance(a, dict)] if isinstance(attempts, list) else []
    if attempts and "wall_time" in summary:  # (the interrupted attempt's end was recorded)
        attempts = attempts[:-1]
    return AccuracyTarget(float(target), chosen, attempts)


def target_error(est: Estimate | None, scene: Scene) -> float | None:
    """The estimated error the accuracy target is checked against.

    max |dYm| over the run; for arches up to the snap decision (after an arrest the ringing is
    not converged at any affordable cost).
    """
    if est is None:
        return None
    if scene.support.kind == "arch" and est.to_decision is not None:
        return est.to_decision
    return est.max_dYm


def target_met(est: Estimate | None, scene: Scene, target: float) -> bool | None:
    """Whether the estimate says the run meets ``target`` (None: no estimate).

    Not met where the run is outside the asymptotic range in time (``time_in_range``) or in
    space (``space_in_range``: the natural curvature unresolved): its estimate may then be
    optimistic, whatever it says.
    """
    err = target_error(est, scene)
    if est is None or err is None:
        return None
    return bool(err <= target and est.time_in_range and est.space_in_range)


def refine_choice(
    scene: Scene, kind: str, est: Estimate | None, auto: tuple[str, ...]
) -> Scene | None:
    """The next choice after a run whose estimate missed the target (None: nothing to refine).

    With both parts estimated: the mesh gets a fifth of the target, the time step (or
    tolerance) the rest, each part refined by its order only if it is above its share. With
    one part only (a two-element mesh; the MoL): both by the same factor. A run outside the
    asymptotic range in time (``time_in_range`` false) has its step at least halved.
    """
    d = scene.discretization
    A = SAFETY * d.accuracy
    err = target_error(est, scene)
    if est is None or err is None or not auto:
        return None
    assert d.elements is not None, "a run's scene has its keys chosen"
    e_t, e_s = est.max_dYm_time, est.max_dYm_space
    if e_t is None or e_s is None:
        e_t = e_s = err  # one part not estimated: scale both
        share_s = share_t = A
    else:
        e_t, e_s = e_t or 0.0, e_s or 0.0
        share_s = SPACE_BUDGET * A
        share_t = A - min(e_s, share_s)
    sets: dict[str, float | int] = {}
    q = space_order(d.elements, kind)
    if "elements" in auto and e_s > share_s:
        f = min((share_s / e_s) ** (1.0 / q), MIN_REFINEMENT)
        sets["elements"] = _mult4(d.elements / f)
    if "elements" in auto and not est.space_in_range:  # (its e_s says nothing: resolve first)
        more = max(curvature_elements(scene), _mult4(d.elements + 1))
        sets["elements"] = max(int(sets.get("elements", 0)), more)
    if kind == "fe":
        p = TIME_ORDER[d.integrator]
        out_of_range = not est.time_in_range
        if e_t > share_t or out_of_range:
            f = min((share_t / e_t) ** (1.0 / p) if e_t > 0 else 1.0, MIN_REFINEMENT)
            if out_of_range:  # (the estimate is not to be trusted: at least the dt / 2 tried)
                f = min(f, 0.5)
            if d.adaptive and "tolerance" in auto and d.tolerance is not None:
                sets["tolerance"] = d.tolerance * f ** (p + 1)
            elif not d.adaptive and "time_step" in auto and d.time_step is not None:
                sets["time_step"] = d.time_step * f
    if not sets:
        return None
    return replace(scene, discretization=replace(d, **sets))  # type: ignore[arg-type]


def pending_summary(acc: AccuracyTarget) -> dict:
    """The summary's ``accuracy`` while a run goes: the target, the chosen keys, the attempts.

    What ``--resume`` continues the run with (:func:`resumed_target`).
    """
    return {
        "accuracy": {
            "target": acc.target,
            "chosen": list(acc.chosen),
            "met": None,
            "estimated_error": None,
            "attempts": list(acc.attempts),
        }
    }


def accuracy_summary(est: Estimate | None, wall_time, scene: Scene, kind: str, acc) -> dict:
    """The summary's ``accuracy``, ``discretization`` and ``wall_time_total`` of a run.

    ``accuracy``: the target, the keys chosen for it, whether it is met and every attempt so
    far; this run is recorded as an attempt in ``acc`` (an :class:`AccuracyTarget`).
    """
    err = target_error(est, scene)
    d = scene.discretization
    order = (
        {}
        if est is None or est.order is None
        else {"time_order_observed": est.order.time_order_observed}
    )
    acc.attempts.append(
        {
            "elements": d.elements,
            "time_step": d.time_step,
            "tolerance": d.tolerance if d.adaptive else None,
            "estimated_error": err,
            "wall_time": wall_time,
            **order,
        }
    )
    return {
        "accuracy": {
            "target": acc.target,
            "chosen": list(acc.chosen),
            "met": target_met(est, scene, acc.target),
            "estimated_error": err,
            "attempts": list(acc.attempts),
        },
        "discretization": (
            {
                "elements": d.elements,
                "time_step": d.time_step,
                "adaptive": d.adaptive,
                "tolerance": d.tolerance,
                "integrator": d.integrator,
                "rho_inf": d.rho_inf,
                "error_modes": d.error_modes,
            }
            if kind == "fe"
            else {"elements": d.elements, "rtol": d.rtol, "atol": d.atol}
        ),
        "wall_time_total": time.perf_counter() - acc.wall0,
    }
