"""The command surface with real runs: branch and convergence of auto scenes, the strain output,
the time series' units, the report of a run without an estimate.

Short protocols (a hold of 0.2 s, or a constant Omega for 0.3 s) keep each run to seconds.
"""

import csv
import json
import math

import numpy as np
import pytest

from postprocess.io import read_summary, read_timeseries, read_units
from runs.cli import main
from runs.run.strain import STRAIN_LIMIT
from runs.scene import load_scene
from runs.scene.choice import initial_choice
from runs.verification.convergence import convergence_study

HOLD = ["loading.hold_time=0.2"]
CONSTANT = [
    "loading.kind='constant'",
    "loading.omega=11.0",
    "loading.duration=0.3",
    "geometry.natural_curvature=1.5",
    "output.interval=0.01",
    "output.frame_interval=0.05",
]


def test_branch_of_a_shipped_scene_resolves_auto_elements(tmp_path, capsys):
    scene = load_scene("cantilever_straight")
    assert scene.discretization.elements is None  # (the shipped scenes leave it auto)
    n = initial_choice(scene, "fe").discretization.elements
    out = tmp_path / "b"
    argv = ["branch", "cantilever_straight", "--param", "C", "--to", "9", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"gyrorod branch: {n} elements (discretization.elements = auto" in text
    events = list(csv.DictReader((out / "events.csv").open()))
    assert [e["kind"] for e in events] == ["bifurcation"]
    # Greenhill's threshold of this rod (gyrorod buckling: C* = 7.957)
    assert float(events[0]["p"]) == pytest.approx(7.957, abs=2e-3)


def test_an_element_ladder_alone_holds_the_auto_time_step(tmp_path, capsys):
    out = tmp_path / "c"
    argv = ["convergence", "cantilever_straight", "--elements", "4,8", "--out", str(out)]
    assert main([*argv, *(a for s in CONSTANT for a in ("--set", s))]) == 0
    text = capsys.readouterr().out
    chosen = initial_choice(load_scene("cantilever_straight", CONSTANT), "fe").discretization
    dt = chosen.time_step
    rows = list(csv.DictReader((out / "convergence.csv").open()))
    assert [float(r["time_step_s"]) for r in rows] == pytest.approx([dt, dt])
    assert f"held: time_step = {dt:.4g} s, integrator = {chosen.integrator} (auto" in text
    assert float(rows[0]["error_Ym"]) > 0


def test_a_step_given_with_the_ladder_is_not_said_to_be_auto():
    scene = load_scene("cantilever_straight", CONSTANT)
    study = convergence_study(scene, [4, 8], time_steps=[0.01])
    assert [lv.time_step for lv in study.levels] == [0.01, 0.01]
    assert "time_step" not in study.resolved and "integrator = " in study.resolved


def test_a_time_step_ladder_alone_holds_the_auto_elements():
    scene = load_scene("cantilever_straight", CONSTANT)
    study = convergence_study(scene, time_steps=[0.01, 0.005])
    chosen = initial_choice(scene, "fe").discretization
    n = chosen.elements
    assert [lv.elements for lv in study.levels] == [n, n]
    assert study.resolved.startswith(f"held: elements = {n}, integrator = {chosen.integrator} (")
    assert study.levels[0].error > 0 and not study.spatial


def test_the_mol_ladder_is_elements_with_its_rtol_held(tmp_path):
    # (a loose rtol: the ladder's shape is tested, not its accuracy; see MOL_QUICK)
    scene = load_scene(
        "cantilever_straight", [*CONSTANT, "discretization.rtol=1e-6", "discretization.atol=1e-8"]
    )
    study = convergence_study(scene, [6, 12], solver="mol")
    assert [lv.time_step for lv in study.levels] == [None, None]
    assert "rtol" in study.resolved and study.levels[0].error > 0
    with pytest.raises(Exception, match="the MoL has no time step"):
        convergence_study(scene, time_steps=[0.01, 0.005], solver="mol")


def test_a_headline_scalar_converges_at_the_space_order(tmp_path):
    from runs.verification.convergence import write_report

    scene = load_scene("cantilever_straight", HOLD)
    study = convergence_study(scene, [4, 8, 16], quantity="C_c")
    text, shown = write_report(study, tmp_path)
    rows = list(csv.DictReader((tmp_path / "convergence.csv").open()))
    values = [float(r["value"]) for r in rows]
    assert all(7.9 < v < 8.1 for v in values)  # C_c of this protocol, each level
    errors = [float(r["error_C_c"]) for r in rows[:2]]
    assert errors[0] == pytest.approx(abs(values[0] - values[2]))
    # P2 positions at the midpoint vertex: order 4 (C_c is read off Ym)
    assert 3.0 < study.levels[1].order < 5.0, text
    assert not shown["overlap"]


def test_a_scalar_of_the_other_support_is_refused_before_any_run():
    with pytest.raises(Exception, match="t_snap.*scalar of arches"):
        convergence_study(load_scene("cantilever_straight"), [4, 8], quantity="t_snap")


def test_strain_in_the_time_series_the_frames_and_the_summary(tmp_path, capsys):
    out = tmp_path / "r"
    sets = [*HOLD, "discretization.error_estimate=false"]
    argv = ["run", "cantilever_straight", "--out", str(out), "--quiet"]
    assert main([*argv, *(a for s in sets for a in ("--set", s))]) == 0
    captured = capsys.readouterr()
    ts, s = read_timeseries(out), read_summary(out)
    # the buckled cantilever's clamp: kappa ~ 173 1/m, h/2 = 0.925 mm, about 16 %
    assert s["max_surface_strain"] == pytest.approx(np.max(ts["max_surface_strain"]))
    assert 0.12 < s["max_surface_strain"] < 0.2
    assert ts["max_surface_strain"][0] == pytest.approx(0.0, abs=1e-9)  # straight at rest
    assert len(s["warnings"]) == 1 and "surface strain" in s["warnings"][0]
    assert captured.err.count("gyrorod: warning: the surface strain") == 1
    # --quiet hides the progress, not the report; no estimate ran, so the report says none
    assert "C_c = " in captured.out and "estimate" not in captured.out
    assert "\r" not in captured.err and "simulated" not in captured.err
    # the last frame: its surface strain is the series' last value
    import pyvista as pv

    frames = sorted((out / "frames").glob("*.vtu"))
    last = pv.read(frames[-1])
    assert np.max(last.point_data["surface_strain"]) == pytest.approx(
        ts["max_surface_strain"][-1], rel=1e-9
    )
    # the units beside the CSV (a CSV on the Web description), and the CSV as it was
    units = read_units(out)
    assert units["t"] == "s" and units["Ym"] == "1" and units["N_clamp_x"] == "N"
    assert list(units) == list(ts)
    meta = json.loads((out / "timeseries.csv-metadata.json").read_text())
    assert meta["url"] == "timeseries.csv"
    with open(out / "timeseries.csv") as f:
        assert next(csv.reader(f)) == list(ts)  # the header is the names only


def test_a_gentle_run_has_no_strain_warning(tmp_path):
    from runs.run import run_scene

    # below the onset (constant Omega under the threshold): small strains
    scene = load_scene(
        "cantilever_straight", [*CONSTANT, "loading.omega=6.0", "discretization.elements=8"]
    )
    s = run_scene(scene, out_dir=None, quiet=True).summary
    assert s["max_surface_strain"] < STRAIN_LIMIT and s["warnings"] == []
    assert math.isfinite(s["max_surface_strain"]) and s["max_surface_strain"] > 0
