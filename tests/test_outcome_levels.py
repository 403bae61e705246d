"""The outcome check refined level by level (runs.run.outcome_levels), on made-up trajectories.

Each level's run is a synthetic Ym(t) (snapping at a given time, or staying home), so that what
the refinement does with agreeing and disagreeing levels is checked without solving; a real
sensitive arch is in tests/test_certify.py's slow cases and docs/verification.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from runs.run.companion_runs import CompanionReport
from runs.run.estimate import CompanionRun, DecisionError, Estimate
from runs.run.outcome import outcome_resolved
from runs.run.outcome_levels import Level, finest_outcome, level_scene, refine, space_matters
from runs.scene import SCENES_DIR, load_scene

T = np.linspace(0.0, 4.0, 2001)


def arch(levels: int = 2):
    return load_scene(
        SCENES_DIR / "arch.toml", [f"discretization.outcome_levels={levels}"]
    )  # (final hold 1 s: the settled reading averages over t > 3 s)


def trajectory(t_snap: float | None) -> dict:
    """Ym from +0.1 (home), through the chord at t_snap, to -0.1 (snapped); or staying home."""
    y = np.full_like(T, 0.1)
    if t_snap is not None:
        y = 0.1 * np.tanh((t_snap - T) / 0.01)
    return {"t": T, "Ym": y}


def level(what: str, t_snap: float | None) -> Level:
    return Level(what, CompanionRun(columns=trajectory(t_snap)), None, 1.0)


def sensitive_report(scene, run_snap, level1_snap) -> tuple[CompanionReport, Level]:
    """The report of a check whose level-1 rerun disagrees with the run."""
    first = level("tolerance 1.25e-06", level1_snap)
    res = outcome_resolved(scene, trajectory(run_snap), first.run.columns)
    assert res["outcome_resolved"] is False
    return CompanionReport(res["outcome_check"], False), first


def runner(snaps: dict[int, float | None], seen: list):
    def run_level(sc, what, k):
        seen.append((k, sc.discretization.elements, sc.discretization.tolerance))
        return level(what, snaps[k])

    return run_level


def test_two_agreeing_levels_resolve_the_outcome_and_it_is_the_finest_levels():
    """The run stays home, levels 1 and 2 snap at the same time: resolved, snapped."""
    scene, seen = arch(3), []
    report, first = sensitive_report(scene, None, 3.0)
    refine(report, scene, "fe", first, runner({2: 3.0, 3: 3.0}, seen))
    assert report.outcome_resolved is True
    assert [k for k, *_ in seen] == [2], "stops at the first two levels that agree"
    check = report.outcome_check
    assert len(check["levels"]) == 2 and check["run_vs_level_1"]["outcome"] == "sensitive"
    assert seen[0][2] == pytest.approx(scene.discretization.tolerance / 64)
    out = finest_outcome({"snapped": False, "snapped_first_passage": False, "t_snap": None}, check)
    assert out["snapped"] is True and out["run_outcome"]["snapped"] is False
    assert out["outcome_from"] == check["companion"]


def test_levels_that_keep_disagreeing_stay_sensitive_up_to_the_budget():
    scene, seen = arch(3), []
    report, first = sensitive_report(scene, None, 3.0)
    refine(report, scene, "fe", first, runner({2: None, 3: 3.0}, seen))
    assert report.outcome_resolved is False
    assert [k for k, *_ in seen] == [2, 3], "the whole budget"
    check = report.outcome_check
    assert check["outcome"] == "sensitive" and check["t_part"] is not None
    assert len(check["levels"]) == 3
    assert finest_outcome({"snapped": False}, check)["snapped"] is True  # (level 3's)


def test_a_budget_of_one_level_or_a_resolved_check_runs_nothing_more():
    seen: list = []
    scene = arch(1)
    report, first = sensitive_report(scene, None, 3.0)
    refine(report, scene, "fe", first, runner({}, seen))
    scene = arch(3)
    resolved = CompanionReport({"outcome": "resolved"}, True)
    refine(resolved, scene, "fe", first, runner({}, seen))
    assert seen == [] and "levels" not in report.outcome_check
    assert finest_outcome({"snapped": True}, report.outcome_check) == {}


def test_the_mesh_doubles_where_the_estimate_says_space_matters():
    scene, seen = arch(3), []
    n = scene.discretization.elements
    report, first = sensitive_report(scene, None, 3.0)
    report.estimate = Estimate(
        [], decision=DecisionError(1e-3, 3.0, max_dYm_space_to_decision=6e-4)
    )
    assert space_matters(report.estimate)
    refine(report, scene, "fe", first, runner({2: None, 3: 3.0}, seen))
    assert [e for _, e, _ in seen] == [2 * n, 4 * n]
    assert level_scene(scene, "fe", 2, 1)[0].discretization.elements == n
    report.estimate.decision.max_dYm_space_to_decision = 4e-4
    assert not space_matters(report.estimate)
