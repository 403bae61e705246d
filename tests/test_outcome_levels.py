"""The outcome check refined level by level (runs.run.outcome_levels), on made-up trajectories.

Each level's run is a synthetic Ym(t) (snapping at a given time, or staying home), so that what
the refinement does with agreeing and disagreeing levels is checked without solving; the slow
case runs a real sensitive arch (archB_alpha137 at the arch scene's settings, ~11 minutes; see
docs/verification.md).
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


def test_the_report_line_says_where_the_finest_level_ends():
    """archB_alpha137's shape: the run snapped, levels 1 and 2 end in neither well."""
    from runs.cli.report import outcome_note, report_line

    check = {
        "outcome": "resolved",
        "snapped": False,
        "snapped_first_passage": True,
        "t_snap": 2.1018,
        "final_well": 0,
        "Ym_post_mean": -0.0765,
        "companion": "tolerance 1.56e-07, elements 64",
        "levels": [{"wall_time": 172.0}, {"wall_time": 440.0}],
    }
    own = {"snapped": True, "snapped_first_passage": True, "t_snap": 2.1018, "final_well": -1}
    s = {**own, "outcome_resolved": True, "outcome_check": check, "Ym_final": -0.12}
    s.update(finest_outcome(own, check), wall_time=41.0)
    assert s["final_well"] == 0 and s["run_outcome"]["final_well"] == -1
    note = outcome_note(s)
    assert "resolved at level 2, tolerance 1.56e-07, elements 64" in note
    assert "the run itself ends snapped" in note
    line = report_line(s)
    assert (
        line.startswith("snapped: no, in neither well at the end (")
        and "+440.00 s outcome levels" in line
    )


ARCH_B137 = [
    "geometry.thickness=0.00193",
    "geometry.length=0.0937",
    "geometry.radius=0.608",
    "support.end_shortening=0.07",
    "loading.alpha=137",
    "loading.hold_time=1.0",
    "loading.final_hold=0.6",
    "loading.jerk_time=0.05",
    "output.fields=['timeseries']",
]


@pytest.mark.slow
def test_archB_alpha137_is_resolved_at_level_2_in_neither_well():
    """The run snaps and its tol / 8 rerun parts from it in the ringing; tol / 64 on 64 elements
    agrees with tol / 8: in neither well at the end of the 0.6 s hold, as the MoL at N = 100."""
    from runs.run import run_scene

    res = run_scene(load_scene(SCENES_DIR / "arch.toml", ARCH_B137), "fe", None, quiet=True)
    s = res.summary
    assert s["outcome_resolved"] is True
    assert len(s["outcome_check"]["levels"]) == 2
    assert s["outcome_check"]["run_vs_level_1"]["outcome"] == "sensitive"
    assert s["snapped_first_passage"] is True and s["snapped"] is False and s["final_well"] == 0
    assert s["run_outcome"]["snapped"] is True
