"""Whether an arch's snap outcome is resolved, and bisection that refines where it is not.

``runs.run.outcome.outcome_resolved`` judges a run against its refined rerun;
``runs.sweep.critical`` reruns a point finer while its outcome is unresolved (snap criteria
only).
"""

import math

import numpy as np
import pytest

from runs.run.companions import refinement
from runs.run.outcome import outcome_resolved
from runs.scene import SCENES_DIR, load_scene
from runs.sweep.critical import MAX_REFINEMENTS, find_threshold

T = np.linspace(0.0, 3.0, 1501)


def _arch_scene(*sets):
    return load_scene(SCENES_DIR / "arch.toml", ["loading.final_hold=0.5", *sets])


def _snap(t_snap=1.5, back_at=None, ring=0.0):
    """Ym: 0.14 at rest, a snap to -0.12 at t_snap, optionally back home at ``back_at``."""
    y = 0.14 - 0.26 / (1 + np.exp(-(T - t_snap) / 0.01))
    if back_at is not None:
        y = y + 0.26 / (1 + np.exp(-(T - back_at) / 0.01))
    return y + ring * np.sin(300 * T) * (T > t_snap)


def test_agreeing_runs_are_resolved():
    sc = _arch_scene()
    run = {"t": T, "Ym": _snap(ring=0.02)}
    fine = {"t": T, "Ym": _snap(ring=0.021)}
    r = outcome_resolved(sc, run, fine)
    assert r["outcome_resolved"] is True
    c = r["outcome_check"]
    assert c["snapped"] and c["snapped_first_passage"]
    assert c["t_decision"] == pytest.approx(1.5, abs=0.01)  # the last chord crossing
    assert c["max_dYm_to_decision"] < 1e-3


def test_a_refined_run_that_comes_back_makes_it_unresolved():
    sc = _arch_scene()
    r = outcome_resolved(sc, {"t": T, "Ym": _snap()}, {"t": T, "Ym": _snap(back_at=2.0)})
    assert r["outcome_resolved"] is False
    assert r["outcome_check"]["snapped"] is False  # the refined run's reading
    assert r["outcome_check"]["snapped_first_passage"] is True


def test_same_labels_reached_by_different_paths_are_unresolved():
    """Both settle in the other well, but the coarse run went there through an excursion home
    that the refined one does not make: the label agrees by chance, not by resolution."""
    sc = _arch_scene()
    detour = _snap(t_snap=1.2)
    detour = np.where((T > 1.4) & (T < 1.6), 0.14, detour)  # home and back
    r = outcome_resolved(sc, {"t": T, "Ym": detour}, {"t": T, "Ym": _snap(t_snap=1.2)})
    assert r["outcome_resolved"] is False


def test_different_snap_times_are_unresolved():
    sc = _arch_scene()
    r = outcome_resolved(sc, {"t": T, "Ym": _snap(1.50)}, {"t": T, "Ym": _snap(1.52)})
    assert r["outcome_resolved"] is False


def test_no_snap_is_judged_up_to_the_deepest_excursion():
    sc = _arch_scene()
    y = 0.14 - 0.12 * np.exp(-(((T - 1.0) / 0.05) ** 2))  # dips to 0.02: not across the chord
    r = outcome_resolved(sc, {"t": T, "Ym": y}, {"t": T, "Ym": y + 0.001})
    assert r["outcome_resolved"] is True and r["outcome_check"]["snapped_first_passage"] is False
    assert r["outcome_check"]["t_decision"] == pytest.approx(1.0, abs=0.003)
    # across the chord (to -0.01) and back, never half way into the other well: decided when
    # it crosses back home
    y = 0.14 - 0.15 * np.exp(-(((T - 1.0) / 0.05) ** 2))
    r = outcome_resolved(sc, {"t": T, "Ym": y}, {"t": T, "Ym": y + 0.001})
    assert r["outcome_resolved"] is True
    assert 1.0 < r["outcome_check"]["t_decision"] < 1.03


def test_refinement_is_one_level_finer_in_time():
    adaptive = _arch_scene("discretization.adaptive=true", "discretization.tolerance=1e-6")
    assert refinement(adaptive, "fe") == {"discretization.tolerance": pytest.approx(1.25e-7)}
    fixed = _arch_scene("discretization.adaptive=false", "discretization.time_step=5e-4")
    assert refinement(fixed, "fe") == {"discretization.time_step": pytest.approx(2.5e-4)}
    assert refinement(fixed, "fe", -1) == {"discretization.time_step": pytest.approx(1e-3)}
    mol = refinement(fixed, "mol")
    assert mol["discretization.rtol"] == pytest.approx(fixed.discretization.rtol / 10)
    # a discretization left to the accuracy target: the target by 4 a level
    auto = _arch_scene("discretization.elements='auto'", "discretization.tolerance='auto'")
    assert refinement(auto, "fe") == {"discretization.accuracy": pytest.approx(2.5e-4)}


def test_bisection_refines_unresolved_points(tmp_path):
    """The coarse outcome puts the threshold at 20, the resolved one at 22: bisecting
    ``snapped`` reruns the unresolved points at half the step until resolved (dt 5e-4 -> 6.25e-5,
    three levels) and finds 22; ``first-passage`` needs no refinement and finds 20."""
    sets = [
        "discretization.adaptive=false",
        "discretization.time_step=5e-4",
        "loading.hold_time=0.3",
    ]
    r = find_threshold(
        "arch",
        "loading.alpha",
        10.0,
        30.0,
        0.25,
        criterion="snapped",
        sets=sets,
        out=tmp_path / "s",
        evaluate="tests.support.sweeps:resolving_evaluator",
    )
    assert r.status == "ok" and r.estimate == pytest.approx(22.0, abs=0.25)
    assert r.unresolved == 0
    f = find_threshold(
        "arch",
        "loading.alpha",
        10.0,
        30.0,
        0.25,
        criterion="first-passage",
        sets=sets,
        out=tmp_path / "f",
        evaluate="tests.support.sweeps:resolving_evaluator",
    )
    assert f.estimate == pytest.approx(20.0, abs=0.25)
    assert math.ceil(math.log2(5e-4 / 1e-4)) == MAX_REFINEMENTS  # it takes all three levels


def test_runs_certified_in_the_same_well_are_resolved_whatever_their_paths():
    """Both certified in the inverted well: resolved, though one detours home first."""
    sc = _arch_scene()
    detour = _snap(t_snap=1.2) + 0.26 / (1 + np.exp(-(T - 1.4) / 0.01))
    detour -= 0.26 / (1 + np.exp(-(T - 1.6) / 0.01))
    run, fine = {"t": T, "Ym": detour}, {"t": T, "Ym": _snap(t_snap=1.5)}
    assert outcome_resolved(sc, run, fine)["outcome_resolved"] is False
    r = outcome_resolved(sc, run, fine, wells=(-1, -1))
    assert r["outcome_resolved"] is True and r["outcome_check"]["outcome"] == "resolved"
    assert r["outcome_check"]["certified_well"] == -1
    other = outcome_resolved(sc, run, fine, wells=(-1, 1))  # certified in different wells
    assert other["outcome_resolved"] is False


def test_a_sensitive_outcome_says_when_the_runs_part_and_how_fast():
    """Two runs whose separation grows like 1e-7 exp(60 t) part (|dYm| > 0.1 Ym(0)) near
    t = ln(0.014 / 1e-7) / 60 and the check recovers the growth rate 60 / s."""
    sc = _arch_scene()
    y = _snap(t_snap=2.5)
    sep = np.minimum(1e-7 * np.exp(60.0 * T), 0.3)
    r = outcome_resolved(sc, {"t": T, "Ym": y}, {"t": T, "Ym": y + sep})
    c = r["outcome_check"]
    assert r["outcome_resolved"] is False and c["outcome"] == "sensitive"
    assert c["t_part"] == pytest.approx(math.log(0.014 / 1e-7) / 60.0, abs=0.004)
    assert c["separation_growth_rate"] == pytest.approx(60.0, rel=0.03)
    assert c["doubling_time"] == pytest.approx(math.log(2) / 60.0, rel=0.03)


def test_the_report_line_names_certified_and_sensitive_outcomes():
    from runs.cli.report import outcome_note

    s = {
        "outcome_certified": {"well": -1, "time": 3.654},
        "outcome_resolved": True,
        "outcome_check": {"outcome": "resolved"},
    }
    assert outcome_note(s) == "certified at 3.654 s, resolved"
    s = {
        "outcome_resolved": False,
        "outcome_check": {
            "outcome": "sensitive",
            "companion": "tolerance 1.25e-06",
            "t_part": 3.31,
            "doubling_time": 0.0048,
        },
    }
    assert outcome_note(s) == (
        "sensitive: the rerun at tolerance 1.25e-06 parts from it at 3.310 s, "
        "their separation doubling every 4.8 ms"
    )
    assert outcome_note({"outcome_resolved": None}) == "unchecked"


def test_the_check_budget_of_a_bisection_point_is_no_refinement_in_sweep_csv():
    """sweep.csv's ``refined`` names a rerun's finer discretization, not outcome_levels = 1."""
    from runs.sweep.sweep import _rows
    from runs.sweep.tasks import TaskResult

    def rec(h, **ov):
        return {"hash": h, "overrides": {"loading.alpha": 20.0, **ov}, "result": {}}

    first = rec("a", **{"discretization.outcome_levels": 1})
    rerun = rec("b", **{"discretization.outcome_levels": 1, "discretization.tolerance": 1.25e-6})
    rows = _rows([TaskResult(0, [first, rerun], 2, 0)], ["loading.alpha"], None)
    assert [r["refined"] for r in rows] == ["", "discretization.tolerance = 1.25e-06"]
