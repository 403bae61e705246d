"""The companion runs of a run: what each one changes, and by what factor its error differs.

A *companion* differs from the run in known ratios of its time step (or tolerance) and mesh,
so that its error is a_t e_time + a_s e_space with known factors a (the ratio of its dt, N,
tolerance to the run's raised to the orders); differences of the time series then give the
errors themselves (``runs.run.estimate``). FE: one companion at 2 dt and one at 2 dt and
N / 2 (or, for Radau IIA, finer ones: :data:`FINER_IN_TIME`); MoL: one at N / 2; adaptive
FE arches add one at tol / 8 through the snap (:func:`decision_companion`). The outcome check
of an arch reruns it one level coarser in time (:func:`refinement`, :func:`refined_scene`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from fem.steppers.registry import INTEGRATORS
from runs.scene.choice import (
    MOL_SPACE_ORDER,
    SPACE_ORDER_MIDPOINT,
    SPACE_ORDER_VERTEX,
    TIME_ORDER,
    auto_keys,
)
from runs.scene.model import Scene


@dataclass(frozen=True)
class Companion:
    """A companion run: its overrides and the factors of its error parts over the run's.

    Attributes:
        sets: {"discretization.key": value} of the companion.
        a_time, a_space: its temporal and spatial error, each over the run's (None: this part
            is not estimated).
        what: the overrides as text.
        order_check: the companion measures the observed temporal order only (it is not
            part of the error's solve, :func:`time_order_check`).
    """

    sets: dict
    a_time: float | None
    a_space: float | None
    what: str
    order_check: bool = False


def _like(n: float, elements: int) -> int:
    """The integer nearest n with the parity of ``elements`` (>= 2).

    Ym at S = 1/2 is then the same kind of node (a vertex for even meshes, a P2 midpoint node
    for odd ones) in the run and its companion, so both errors have the same order.
    """
    p = elements % 2
    m = 2 * int(math.floor((n - p) / 2.0 + 0.5)) + p
    return max(m, 2 + p)


def space_order(elements: int, kind: str) -> int:
    """The order of the spatial error of Ym at S = 1/2 for this mesh and solver."""
    if kind == "mol":
        return MOL_SPACE_ORDER
    return SPACE_ORDER_VERTEX if elements % 2 == 0 else SPACE_ORDER_MIDPOINT


def _what(sets: dict) -> str:
    return ", ".join(f"{k.split('.', 1)[1]} {v:.4g}" for k, v in sets.items())


TOLERANCE_CAP = 1e-2
"""The coarsest adaptive tolerance of a companion (:func:`refinement` caps it so)."""


def _time_sets(d, factor: float, order: int) -> tuple[dict, float]:  # (d: Discretization)
    """Overrides that scale the temporal error by ``factor``, and the factor they give."""
    if d.adaptive:  # global error ~ tol^(order / (order + 1)); tolerances capped at 1e-2
        tol = min(d.tolerance * factor ** ((order + 1) / order), TOLERANCE_CAP)
        return {"discretization.tolerance": tol}, (tol / d.tolerance) ** (order / (order + 1))
    return {"discretization.time_step": d.time_step * factor ** (1.0 / order)}, factor


FINER_IN_TIME = tuple(n for n, i in INTEGRATORS.items() if i.order > 2)
"""Integrators whose temporal companion is finer (dt / 2), not coarser (2 dt).

Their steps are long (radau5 at 1e-3: about a third of the rod's first period), so a
companion at 2 dt can be outside the asymptotic range where the run still is not: the
ringing's phase error, which grows like dt^5, saturates there, and (Y_2dt - Y) / (2^p - 1)
is then optimistic (see the docs: error bars). A finer companion stays a closer
approximation of the truth however far out of range the run is, so Y - Y_dt/2 measures the
run's error itself (underestimating it by the factor 1 - e_dt/2 / e, not more than 2 while
halving the step at least halves the error). It costs two runs' steps; Radau's runs are
the cheap ones.

That needs halving the step to cut the error by a known factor; a third companion at 2 dt
(half a run) measures it (``runs.run.estimate.time_order_check``): the observed order p_obs
from max |Y_2dt - Y| / max |Y - Y_dt/2|. The time part is then (Y - Y_dt/2) / (1 - 2^-p_obs),
p_obs taken between p - :data:`ORDER_SLACK` and p (on the way into the asymptotic range the
error falls slower than 2^p, so the assumed order would be optimistic); below that range the
run is outside the asymptotic range and its target counts as missed, whatever the estimate
says (``python -m runs.studies.time_range`` shows where a specimen's range starts)."""

ORDER_SLACK = 2.0
"""How far the observed temporal order may fall below the assumed one before a run counts as
outside the asymptotic range (radau5: below 2, where a halved step no longer cuts the error
by 4; a slack of one order refined runs well inside their range far past their target)."""


def finer_in_time(scene: Scene, kind: str) -> bool:
    """Whether a run's temporal companion is one level finer (:data:`FINER_IN_TIME`)."""
    d = scene.discretization
    return kind == "fe" and not d.adaptive and d.integrator in FINER_IN_TIME


def companions(scene: Scene, kind: str, finer: bool | None = None) -> list[Companion]:
    """The companion runs of a resolved scene (no auto keys left).

    Args:
        scene: the run's scene.
        kind: "fe" or "mol".
        finer: the temporal companion one level finer (fixed steps: dt / 2; adaptive: a
            quarter of the error), with a spatial one at N / 2 and the run's step; else both
            coarser (2 dt; 2 dt and N / 2). None: :func:`finer_in_time` decides.
    """
    d = scene.discretization
    if finer is None:
        finer = finer_in_time(scene, kind)
    n = d.elements
    assert n is not None, "companions of a scene with its keys chosen"
    q = space_order(n, kind)
    nc = _like(n / 2, n)
    if kind == "mol":
        space = Companion({"discretization.elements": nc}, 1.0, (n / nc) ** q, f"elements {nc}")
        if not finer:
            return [replace(space, a_time=None)]
        sets = {"discretization.rtol": d.rtol / 10, "discretization.atol": d.atol / 10}
        return [Companion(sets, 0.1, 1.0, _what(sets)), space]
    p = TIME_ORDER[d.integrator]
    # finer: dt / 2 at fixed steps, a quarter of the error adaptively; else 4 times the error
    factor = (0.25 if d.adaptive else 0.5**p) if finer else 4.0
    tsets, a_t = _time_sets(d, factor, p)
    time_part = Companion(tsets, a_t, 1.0, _what(tsets))
    check = []  # (a finer fixed step: 2 dt for the observed order, :func:`time_order_check`)
    if finer and not d.adaptive:
        assert d.time_step is not None
        csets = {"discretization.time_step": 2.0 * d.time_step}
        check = [Companion(csets, 2.0**p, 1.0, _what(csets), order_check=True)]
    if nc >= n:  # two elements: no coarser mesh, the spatial part is not estimated
        return [replace(time_part, a_space=None), *check]
    if finer:  # the refined rerun (time), and the mesh coarsened at the run's step
        ssets = {"discretization.elements": nc}
        return [time_part, Companion(ssets, 1.0, (n / nc) ** q, _what(ssets)), *check]
    ssets = {**tsets, "discretization.elements": nc}
    return [time_part, Companion(ssets, a_t, (n / nc) ** q, _what(ssets))]


def decision_companion(scene: Scene, kind: str) -> Companion | None:
    """The temporal companion one level finer of an adaptive FE arch (its whole run's error).

    Through a snap the companion at 8 x the tolerance is outside the asymptotic range (its
    error is well below the 4 times the run's that tol^(2/3) says, while from tol / 8 to tol
    the factor holds; ``python -m runs.studies.arch_tolerance``, see the docs: error bars).
    So the temporal error up to the snap decision (what an arch's target is checked against)
    is taken from a companion at tol / 8, and so is the error after it, unscaled
    (``runs.run.estimate.estimate``); the coarser pair still gives the space part. None where
    this does not apply (cantilevers, fixed steps, the MoL).
    """
    d = scene.discretization
    if kind != "fe" or scene.support.kind != "arch" or not d.adaptive:
        return None
    tsets, a_t = _time_sets(d, 0.25, TIME_ORDER[d.integrator])
    return Companion(tsets, a_t, 1.0, _what(tsets))


def companion_scene(scene: Scene, comp: Companion) -> Scene:
    """The companion's scene: its overrides, no estimate or outcome check of its own."""
    new = replace(
        scene.discretization,
        error_estimate=False,
        outcome_check=False,
        **{k.split(".", 1)[1]: v for k, v in comp.sets.items()},
    )
    return replace(scene, discretization=new, output=replace(scene.output, fields=["timeseries"]))


def refinement(scene: Scene, kind: str, levels: int = 1) -> dict:
    """The discretization ``levels`` levels finer in time (coarser if negative), as overrides.

    Overrides {"discretization.key": value}. One level: FE adaptive, tolerance / 8 (the global
    error ~ tol^(2/3) falls by 4); FE fixed, half the time step (by 4 again); MoL, rtol and
    atol / 10. The mesh stays: the snap outcome hinges on the time resolution of the arrest
    (the spatial error is small at the meshes used). Coarser FE adaptive tolerances are capped
    at 1e-2, MoL tolerances at 1e-2 (rtol) and 1e-3 (atol). A scene whose discretization is
    left to ``discretization.accuracy`` (auto keys) changes its target instead: by 4 a level.
    """
    d = scene.discretization
    if auto_keys(scene, kind):
        return {"discretization.accuracy": min(d.accuracy / 4.0**levels, 0.5)}
    if kind == "mol":
        f = 10.0**levels
        return {
            "discretization.rtol": min(d.rtol / f, 1e-2),
            "discretization.atol": min(d.atol / f, 1e-3),
        }
    if d.adaptive:
        assert d.tolerance is not None
        return {"discretization.tolerance": min(d.tolerance / 8.0**levels, 1e-2)}
    assert d.time_step is not None
    return {"discretization.time_step": d.time_step / 2.0**levels}


def refined_scene(scene: Scene, kind: str, levels: int) -> tuple[Scene, str]:
    """The scene ``levels`` levels finer (coarser if negative) in time, and what changed.

    Without its own outcome check and writing nothing but the time series: the outcome
    check's companion run.
    """
    ref = refinement(scene, kind, levels)
    new = replace(
        scene.discretization,
        outcome_check=False,
        error_estimate=False,
        **{k.split(".", 1)[1]: v for k, v in ref.items()},
    )
    what = ", ".join(f"{k.split('.', 1)[1]} {v:.3g}" for k, v in ref.items())
    return replace(
        scene, discretization=new, output=replace(scene.output, fields=["timeseries"])
    ), what
