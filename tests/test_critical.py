"""Critical-value finders (``runs.sweep.critical``): bracketing + bisection, the criteria,
and sharing runs with grid sweeps through the point store."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from runs.scene import SceneError
from runs.sweep import run_sweep
from runs.sweep.critical import (
    CriterionError,
    bracket_and_bisect,
    find_threshold,
    label_direction,
    label_onset,
    label_snapped,
)
from runs.sweep.grid import parse_bisect

CHEAP = [
    "loading.kind='constant'",
    "loading.duration=0.2",
    "discretization.elements=10",
    "output.interval=0.01",
    "output.frame_interval=0.05",
    "output.fields=['timeseries']",
]
PROTO = ["output.fields=['timeseries']", "discretization.elements=10"]


def switch_alpha(kappa0: float) -> float:
    """The injected 'direction switch': alpha* = 6 + 2 kappa0 (rad/s^2), irrational offsets."""
    return 6.0 + 2.0 * kappa0 + math.pi / 100


def fake_direction(scene, solver, run_dir):
    """Buckles with the curvature below alpha*, against it above (a monotone switch in E)."""
    a, k = scene.loading.alpha, scene.geometry.natural_curvature
    d = 1 if a < switch_alpha(k) else -1
    return {"direction": d, "Ym_final": 0.3 * d, "C_c": 9.0, "snapped": None}


def fake_snap(scene, solver, run_dir):
    """An arch that snaps (and stays) for alpha > 12.345, and fails to run at alpha = 15."""
    a = scene.loading.alpha
    if a == 15.0:
        raise RuntimeError("synthetic crash at alpha = 15")
    return {"snapped": a > 12.345, "Ym_final": -0.1 if a > 12.345 else 0.1}


def fake_onset(scene, solver, run_dir):
    """Buckles within the run once C exceeds 7.84 (Greenhill), i.e. Omega > 9.97 rad/s."""
    C = scene.groups().centrifugal_number(scene.loading.omega)
    if C > 7.84:
        return {
            "C_c": float(C),
            "onset": "buckling",
            "C_c_buckling": float(C),
            "direction": None,
            "Ym_final": 0.0,
        }
    # below the threshold: a transient swing through 0.15 (no buckling onset) above C = 7
    return {
        "C_c": 2.8 if C > 7.0 else None,
        "onset": "transient" if C > 7.0 else None,
        "C_c_buckling": None,
        "direction": None,
        "Ym_final": 0.0,
    }


# --- the bisection itself ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "x_star, lo, hi, tol",
    [(3.7, 0.0, 10.0, 1e-3), (0.123, 0.1, 0.2, 1e-6), (-4.2, -5.0, 7.0, 0.05)],
)
def test_bisection_finds_a_monotone_threshold_to_tolerance(x_star, lo, hi, tol):
    calls = []

    def label(x):
        calls.append(x)
        return (x >= x_star), f"h{len(calls)}"

    r = bracket_and_bisect(label, lo, hi, tol)
    assert r.status == "ok" and r.error is None
    assert r.lo <= x_star <= r.hi and r.hi - r.lo <= tol
    assert (r.label_lo, r.label_hi) == (False, True)
    assert abs(r.estimate - x_star) <= tol / 2
    expected = 2 + math.ceil(math.log2((hi - lo) / tol))
    assert r.n_runs == len(calls) == expected
    assert [h[0] for h in r.history] == calls


def test_no_change_and_first_of_several_changes():
    r = bracket_and_bisect(lambda x: (1, None), 0.0, 1.0, 1e-3)
    assert r.status == "no_change" and r.n_runs == 2 and (r.lo, r.hi) == (0.0, 1.0)
    # label +1 on [0, 2.5), -1 on [2.5, 6.5), +1 beyond: a scan of 11 sees two changes and the
    # bisection takes the first
    r = bracket_and_bisect(
        lambda x: (1 if (x < 2.5 or x >= 6.5) else -1, None), 0.0, 10.0, 1e-2, scan=11
    )
    assert r.changes == 2 and r.status == "ok" and r.lo <= 2.5 <= r.hi
    assert r.hi - r.lo <= 1e-2

    # an undecidable label ends the search with the bracket reached so far
    def fails_above_half(x):
        if 0.5 < x < 1.0:
            raise CriterionError(f"no result at {x}")
        return x > 0.8, None

    r = bracket_and_bisect(fails_above_half, 0.0, 1.0, 1e-3)
    assert r.status == "failed" and "no result at 0.75" in r.error
    assert (r.lo, r.hi) == (0.5, 1.0) and r.label_lo is False and r.n_runs == 4
    r = bracket_and_bisect(lambda x: (x > 0.3, None), 0.0, 1.0, 1e-9, max_runs=5)
    assert r.status == "max_runs" and r.n_runs == 5 and r.lo <= 0.3 <= r.hi


def test_bisect_spec_validation():
    assert parse_bisect("loading.alpha=1:20:0.01").tol == 0.01
    for spec, words in [
        ("loading.alpha=1:20", "lo:hi:tol"),
        ("loading.alpha=5:1:0.1", "exceed"),
        ("loading.alpha=1:5:0", "positive"),
        ("alpha=1:5:0.1", "section.key"),
    ]:
        with pytest.raises(SceneError, match=words):
            parse_bisect(spec)
    with pytest.raises(SceneError, match="--criterion"):
        parse_bisect("loading.alpha=1:5:0.1", criterion="colour")
    with pytest.raises(SceneError, match="also a --grid axis"):
        run_sweep(
            "cantilever_straight",
            ["loading.alpha=1,2"],
            PROTO,
            bisect="loading.alpha=1:5:0.1",
            evaluate=fake_direction,
        )
    with pytest.raises(
        SceneError,
        match="--bisect loading.alpha: loading.alpha: 150.0 .*shorter than loading.jerk_time",
    ):
        run_sweep(
            "cantilever_straight",
            [],
            PROTO,
            bisect="loading.alpha=1:150:0.1",
            evaluate=fake_direction,
        )


# --- criteria ---------------------------------------------------------------------------------


def test_labels():
    assert label_direction({"direction": -1, "Ym_final": 0.3}) == -1
    assert label_direction({"direction": None, "Ym_final": 0.01}) == 1  # leaned, not buckled
    assert label_direction({"direction": None, "Ym_final": -0.0}) == 0
    with pytest.raises(CriterionError):
        label_direction({})
    assert label_snapped({"snapped": True}) is True
    with pytest.raises(CriterionError, match="arches only"):
        label_snapped({"snapped": None})
    assert label_onset({"C_c": 8.1, "onset": "buckling", "C_c_buckling": 8.1}) is True
    assert label_onset({"C_c": None, "onset": None, "C_c_buckling": None}) is False
    # a transient swing through 0.15 is not an onset, even if it crossed first
    assert label_onset({"C_c": 2.8, "onset": "transient", "C_c_buckling": None}) is False
    assert label_onset({"C_c": 2.8, "onset": "transient", "C_c_buckling": 8.3}) is True
    with pytest.raises(CriterionError, match="no onset classification"):
        label_onset({"C_c": 8.1})


# --- through the point store ------------------------------------------------------------------


def test_direction_switch_per_grid_point_and_shared_runs(tmp_path):
    out = tmp_path / "d"
    r = run_sweep(
        "cantilever_curved_minus",
        ["geometry.natural_curvature=-1.5,1.5"],
        PROTO,
        bisect="loading.alpha=1:20:0.01",
        criterion="direction",
        evaluate=fake_direction,
        out=out,
    )
    assert len(r.critical) == 2 and r.failed == 0
    for c in r.critical:
        a_star = switch_alpha(c["geometry.natural_curvature"])
        assert c["status"] == "ok" and c["lo"] <= a_star <= c["hi"]
        assert c["hi"] - c["lo"] <= 0.01 and (c["label_lo"], c["label_hi"]) == (1, -1)
        assert c["n_runs"] == c["n_new"] == 2 + math.ceil(math.log2(19 / 0.01))
    rows = list(csv.DictReader(open(out / "critical.csv")))
    assert [float(x["geometry.natural_curvature"]) for x in rows] == [-1.5, 1.5]
    assert float(rows[0]["lo"]) == pytest.approx(r.critical[0]["lo"])
    sweep_rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(sweep_rows) == 2 * r.critical[0]["n_runs"]
    assert {"loading.alpha", "geometry.natural_curvature", "direction"} <= set(sweep_rows[0])
    # the same bisection again: everything is read back
    again = run_sweep(
        "cantilever_curved_minus",
        ["geometry.natural_curvature=-1.5,1.5"],
        PROTO,
        bisect="loading.alpha=1:20:0.01",
        evaluate=fake_direction,
        out=out,
    )
    assert again.evaluated == 0 and [c["n_new"] for c in again.critical] == [0, 0]
    assert [c["lo"] for c in again.critical] == [c["lo"] for c in r.critical]
    # a grid through the bracket ends reuses them; a finer tolerance reuses the whole path
    g = run_sweep(
        "cantilever_curved_minus",
        ["geometry.natural_curvature=-1.5", "loading.alpha=1,20"],
        PROTO,
        evaluate=fake_direction,
        out=out,
    )
    assert (g.cached, g.evaluated) == (2, 0)
    fine = run_sweep(
        "cantilever_curved_minus",
        ["geometry.natural_curvature=-1.5"],
        PROTO,
        bisect="loading.alpha=1:20:0.001",
        evaluate=fake_direction,
        out=out,
    )
    c = fine.critical[0]
    assert c["n_runs"] - c["n_new"] == r.critical[0]["n_runs"]
    assert c["n_new"] == math.ceil(math.log2(19 / 0.001)) - math.ceil(math.log2(19 / 0.01))


def test_snapping_threshold_and_a_failed_run(tmp_path):
    r = find_threshold(
        "arch",
        "loading.alpha",
        5.0,
        20.0,
        1e-3,
        criterion="snapped",
        sets=PROTO,
        evaluate=fake_snap,
        out=tmp_path / "s",
    )
    assert r.status == "ok" and r.lo <= 12.345 <= r.hi and r.hi - r.lo <= 1e-3
    assert (r.label_lo, r.label_hi) == (False, True)
    # the bracket [10, 20] has its midpoint at 15, where the run fails: reported, not hidden
    bad = run_sweep(
        "arch",
        [],
        PROTO,
        bisect="loading.alpha=10:20:1e-3",
        criterion="snapped",
        evaluate=fake_snap,
        out=tmp_path / "s",
    )
    c = bad.critical[0]
    assert c["status"] == "failed" and "synthetic crash at alpha = 15" in c["error"]
    assert (c["lo"], c["hi"]) == (10.0, 20.0) and bad.failed == 1
    # a criterion the runs cannot answer (a cantilever has no snapping) fails cleanly
    cant = find_threshold(
        "cantilever_straight",
        "loading.alpha",
        1.0,
        20.0,
        0.1,
        criterion="snapped",
        sets=PROTO,
        evaluate=fake_direction,
    )
    assert cant.status == "failed" and "arches only" in cant.error


def test_onset_threshold_in_omega(tmp_path):
    r = find_threshold(
        "cantilever_straight",
        "loading.omega",
        5.0,
        15.0,
        1e-3,
        criterion="onset",
        sets=CHEAP,
        evaluate=fake_onset,
    )
    omega_star = math.sqrt(
        7.84 / (1170 * 0.01 * 0.00185 * 0.35 * 0.04**3 / (1.164e6 * 0.01 * 0.00185**3 / 12))
    )
    assert r.lo <= omega_star <= r.hi and r.hi - r.lo <= 1e-3
    # the transient crossings between C = 7 and 7.84 were seen and not counted
    assert r.transients >= 1 and r.label_lo is False


def test_real_bisection_through_run_scene(tmp_path):
    """End to end with MoL: quasi-static curved cantilever, onset of |Ym| >= 0.15 in Omega."""
    sets = CHEAP + ["physics.inertia=false", "geometry.natural_curvature=1.5"]
    # (the quasi-static branch is followed up to just above C* = 7.84, Omega = 9.97 rad/s)
    r = find_threshold(
        "cantilever_straight",
        "loading.omega",
        8.0,
        10.2,
        0.1,
        criterion="onset",
        sets=sets,
        solver="mol",
        out=tmp_path / "q",
    )
    assert r.status == "ok", r.error
    assert r.n_runs == len(r.history) == r.n_new == 2 + math.ceil(math.log2(2.2 / 0.1))
    assert r.hi - r.lo <= 0.1 and (r.label_lo, r.label_hi) == (False, True)
    # below the bracket no onset, above it onset: check the two ends with direct runs
    from runs.run import run_scene
    from runs.scene import load_scene

    scene_path = Path(__file__).resolve().parents[1] / "runs/scenes/cantilever_straight.toml"
    for w, want in ((r.lo, False), (r.hi, True)):
        s = run_scene(
            load_scene(scene_path, sets + [f"loading.omega={w!r}"]), solver="mol", quiet=True
        ).summary
        assert (s["C_c"] is not None) is want


def test_default_evaluation_reports_snapping_for_arches_only():
    from runs.scene import load_scene
    from runs.sweep.points import run_point

    root = Path(__file__).resolve().parents[1] / "runs/scenes"
    sets = CHEAP + ["physics.inertia=false", "loading.omega=5"]
    arch = run_point(load_scene(root / "arch.toml", sets), "mol", None)
    assert arch["snapped"] is False and arch["snapped_first_passage"] is False
    assert arch["final_well"] == 1 and abs(arch["Ym_final"]) > 0.05  # still arched
    cant = run_point(load_scene(root / "cantilever_straight.toml", sets), "mol", None)
    assert cant["snapped"] is None and cant["snapped_first_passage"] is None
