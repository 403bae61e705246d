"""The outcome check refined level by level, until two successive levels agree or the budget ends.

The outcome check (``runs.run.companion_runs``) reruns an arch one level finer in time: level
1. Where that rerun and the run disagree (the outcome is *sensitive*), the check goes on up to
``discretization.outcome_levels``: level k is k levels finer in time than the run
(``runs.run.companions.refinement``: FE adaptive, tolerance / 8 a level), and its mesh doubles
over the previous level's where the error estimate's spatial part is at least half its error
to the snap decision. It stops at the first two successive levels that agree (both certified
in the same well, or the same outcome along the same path: ``runs.run.outcome.
outcome_resolved``). The outcome reported is the finest level's (:func:`finest_outcome`); the
run's own readings stay in ``run_outcome``. Levels that keep disagreeing leave the outcome
*sensitive*, with when and how fast the two finest levels part.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from runs.run.companions import refined_scene
from runs.run.estimate import CompanionRun, Estimate
from runs.run.outcome import outcome_resolved
from runs.scene.model import Scene

SPACE_SHARE = 0.5
"""The share of the error to the snap decision from which the next level doubles the mesh."""


@dataclass
class Level:
    """One level of the outcome check: what it changed, its run, its certified well, wall [s]."""

    what: str
    run: CompanionRun
    well: int | None
    wall: float

    def entry(self) -> dict:
        """The level's line in the summary's ``outcome_check.levels``."""
        cols = self.run.columns
        out: dict = {"companion": self.what, "wall_time": self.wall, "certified_well": self.well}
        if self.run.error is not None or cols is None:
            out["error"] = self.run.error
        return out


def space_matters(est: Estimate | None) -> bool:
    """Whether the estimate's spatial part is at least :data:`SPACE_SHARE` of its error."""
    d = est.decision if est is not None else None
    if d is None or d.max_dYm_space_to_decision is None or not d.max_dYm_to_decision:
        return False
    return d.max_dYm_space_to_decision >= SPACE_SHARE * d.max_dYm_to_decision


def level_scene(scene: Scene, kind: str, level: int, mesh_factor: int) -> tuple[Scene, str]:
    """The scene of outcome-check level ``level`` (its mesh ``mesh_factor`` times the run's)."""
    sc, what = refined_scene(scene, kind, level)
    if mesh_factor > 1:
        n = int(scene.discretization.elements or 0) * mesh_factor
        sc = replace(sc, discretization=replace(sc.discretization, elements=n))
        what += f", elements {n}"
    return sc, what


def refine(
    report,
    scene: Scene,
    kind: str,
    first: Level,
    run_level: Callable[[Scene, str, int], Level],
) -> None:
    """Refine a sensitive outcome check into ``report`` (a ``CompanionReport``; module docstring).

    ``first``: the level-1 rerun; ``run_level(scene, what, k)`` runs level k. Nothing happens
    where the check is resolved, failed, or the budget is one level.
    """
    budget = scene.discretization.outcome_levels
    if report.outcome_resolved is not False or budget < 2 or first.run.columns is None:
        return
    levels, factor, res = [first], 1, None
    spatial = space_matters(report.estimate)
    for k in range(2, budget + 1):
        factor *= 2 if spatial else 1
        lv = run_level(*level_scene(scene, kind, k, factor), k)
        levels.append(lv)
        if lv.run.columns is None:
            break
        prev = levels[-2]
        assert prev.run.columns is not None
        res = outcome_resolved(scene, prev.run.columns, lv.run.columns, (prev.well, lv.well))
        if res["outcome_resolved"]:
            break
    first_check = report.outcome_check
    if res is None:  # (level 2 failed: the level-1 check stands, with the failure noted)
        first_check["levels"] = [lv.entry() for lv in levels]
        return
    check = res["outcome_check"]
    decided = levels[-1] if levels[-1].run.columns is not None else levels[-2]
    check.update(
        companion=decided.what,
        wall_time=first.wall,  # (the finer levels: their own entries)
        levels=[lv.entry() for lv in levels],
        run_vs_level_1={
            k: first_check.get(k)
            for k in ("outcome", "t_part", "separation_growth_rate", "doubling_time")
        },
    )
    report.outcome_resolved, report.outcome_check = res["outcome_resolved"], check


def finest_outcome(metrics: dict, check: dict | None) -> dict:
    """The summary's outcome keys from the finest level, where the check refined past level 1.

    :data:`OUTCOME_KEYS` become the finest level's (the ``outcome_check``'s rerun),
    ``outcome_from`` says which; ``run_outcome`` keeps the run's own.
    Empty where the check stopped at level 1 (its rerun and the run then agree, or the budget
    was one level).
    """
    if not check or "levels" not in check or "snapped" not in check:
        return {}
    own = {k: metrics.get(k) for k in OUTCOME_KEYS}
    return {
        **{k: check.get(k) for k in OUTCOME_KEYS},
        "outcome_from": check["companion"],
        "run_outcome": own,
    }


OUTCOME_KEYS = ("snapped", "snapped_first_passage", "t_snap", "final_well", "Ym_post_mean")
"""The summary keys :func:`finest_outcome` takes from the finest level."""


def run_level(sc: Scene, kind: str, what: str, k: int, certifier, companion_run) -> Level:
    """Run level ``k`` (scene ``sc``), certified like the run where the run is.

    ``certifier``: the run's ``runs.run.certify.OutcomeCertifier`` (its barrier is reused on
    the run's mesh, computed afresh on a finer one); ``companion_run(scene, what, label,
    certifier)`` runs it. A stop request ends the level as failed (the run stays complete).
    """
    from runs.run.certify import OutcomeCertifier

    watch = None
    if certifier is not None:
        same_mesh = sc.discretization.elements == certifier.scene.discretization.elements
        watch = OutcomeCertifier(sc, kind, barrier=certifier.barrier if same_mesh else None)
    t0 = time.perf_counter()
    try:
        run = companion_run(sc, what, f"outcome check, level {k}", watch)
    except KeyboardInterrupt:
        run = CompanionRun(error=f"{what}: interrupted")
    return Level(what, run, watch.well if watch is not None else None, time.perf_counter() - t0)


def level_runner(kind: str, solvers, certifier, companion_run) -> Callable:
    """The ``run_level(scene, what, k)`` of :func:`refine`.

    From ``runs.run.companion_runs``'s ``companion_run(scene, kind, what, solvers, label,
    certifier=...)``.
    """

    def one(sc, what, label, watch):
        return companion_run(sc, kind, what, solvers, label, certifier=watch)

    def level(sc, what, k):
        return run_level(sc, kind, what, k, certifier, one)

    return level
