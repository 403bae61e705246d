"""The sweep engine: grid parsing and validation, the resumable point store, failures,
local workers and MPI ranks (``runs.sweep``)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runs.cli.sweep import add_parser, cmd
from runs.run import run_scene
from runs.scene import SceneError, load_scene
from runs.sweep import run_sweep
from runs.sweep.grid import Axis, grid_points, parse_axis, parse_grid
from runs.sweep.points import PointStore
from tests.support.sweeps import control, fake_eval, marks

ROOT = Path(__file__).resolve().parents[1]

# The brief's cheap scene: constant Omega for 0.2 s, 10 elements, time series only. The MoL
# solver is named explicitly: it needs no JIT, so MPI ranks on 2 shared cores start fast.
CHEAP = [
    "solver.kind='mol'",
    "loading.kind='constant'",
    "loading.duration=0.2",
    "discretization.elements=10",
    "output.interval=0.01",
    "output.frame_interval=0.05",
    "output.fields=['timeseries']",
]
# Quasi-static (no inertia) runs of a curved cantilever: a real, non-trivial deflection in ~10 ms.
STATIC = CHEAP + ["physics.inertia=false"]


def read_csv(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# --- grid parsing and validation --------------------------------------------------------------


def test_range_and_list_axes():
    a = parse_axis("loading.omega=5:11:4")
    assert a.key == "loading.omega" and a.values == (5, 7, 9, 11)
    assert all(isinstance(v, int) for v in a.values)
    b = parse_axis("loading.alpha=0.1:0.5:5")
    assert b.values == (0.1, 0.2, 0.3, 0.4, 0.5)  # cleaned: 0.30000000000000004 -> 0.3
    assert parse_axis("loading.omega=5.0:6:3").values == (5.0, 5.5, 6.0)
    assert parse_axis("loading.omega=5:6:3").values == (5.0, 5.5, 6.0)  # not all integral
    c = parse_axis("support.kind=cantilever,'arch'")
    assert c.values == ("cantilever", "arch")
    d = parse_axis("output.fields=['timeseries'],['timeseries', 'plots']")
    assert d.values == (["timeseries"], ["timeseries", "plots"])
    assert parse_axis("geometry.radius=0.35").values == (0.35,)


@pytest.mark.parametrize(
    "spec, words",
    [
        ("loading.omega=1:2", "start:stop:num"),
        ("loading.omega=1:2:3:4", "start:stop:num"),
        ("loading.omega=1:2:0", "num '0'"),
        ("loading.omega=1:2:2.5", "num '2.5'"),
        ("loading.omega=a:2:3", "start 'a'"),
        ("loading.omega=1:inf:3", "stop 'inf'"),
        ("loading.omega", "section.key=values"),
        ("omega=1,2", "section.key=values"),
        ("loading.omega=", "no values"),
        ("loading.omega=1,,2", "empty value"),
        ("loading.omega=1,1", "repeated"),
    ],
)
def test_bad_grid_spec_names_the_argument(spec, words):
    with pytest.raises(SceneError) as e:
        parse_axis(spec)
    assert repr(spec) in str(e.value) and words in str(e.value)


def test_grid_is_the_cartesian_product():
    axes = parse_grid(["loading.omega=1,2,3", "geometry.radius=0.3,0.4"])
    pts = grid_points(axes)
    assert len(pts) == 6
    assert pts[0] == {"loading.omega": 1, "geometry.radius": 0.3}
    assert pts[1] == {"loading.omega": 1, "geometry.radius": 0.4}
    assert {(p["loading.omega"], p["geometry.radius"]) for p in pts} == {
        (w, r) for w in (1, 2, 3) for r in (0.3, 0.4)
    }
    with pytest.raises(SceneError, match="given twice"):
        parse_grid(["loading.omega=1,2", "loading.omega=3"])
    assert grid_points([]) == [{}]


def test_unknown_key_and_bad_value_stop_before_anything_runs(tmp_path):
    out = tmp_path / "s"
    with pytest.raises(SceneError) as e:
        run_sweep("cantilever_straight", ["loading.omgea=5,6"], CHEAP, out=out, evaluate=fake_eval)
    msg = str(e.value)
    assert "--grid 'loading.omgea=5,6'" in msg and "unknown key" in msg and "'omega'" in msg
    with pytest.raises(SceneError) as e:
        run_sweep(
            "cantilever_straight",
            ["discretization.elements=1,10"],
            CHEAP,
            out=out,
            evaluate=fake_eval,
        )
    assert "discretization.elements: 1 is out of range" in str(e.value)
    with pytest.raises(SceneError, match="geometry.lenght"):
        run_sweep(
            "cantilever_straight",
            ["loading.omega=5,6"],
            CHEAP + ["geometry.lenght=1"],
            out=out,
            evaluate=fake_eval,
        )
    assert not out.exists()


def test_cli_parser_and_exit_codes(tmp_path, capsys):
    import argparse

    ap = argparse.ArgumentParser(prog="gyrorod")
    sub = ap.add_subparsers(dest="command")
    add_parser(sub)
    base = [
        "sweep",
        "cantilever_straight",
        "--out",
        str(tmp_path / "c"),
        "--quiet",
        "--evaluator",
        "tests.support.sweeps:fake_eval",
        *sum((["--set", s] for s in CHEAP), []),
    ]
    args = ap.parse_args(base + ["--grid", "loading.omega=8:10:3"])
    assert cmd(args) == 0
    assert len(read_csv(tmp_path / "c" / "sweep.csv")) == 3
    assert cmd(ap.parse_args(base + ["--grid", "loading.omega=6:8:3"])) == 1  # 7 fails
    assert cmd(ap.parse_args(base + ["--grid", "loading.omega=6:8"])) == 2
    assert "start:stop:num" in capsys.readouterr().err


# --- the store: resume, failures, atomic records ----------------------------------------------

GRID = ["loading.omega=8:10:3", "geometry.natural_curvature=-1,1"]


def test_resume_computes_only_what_is_missing(tmp_path):
    out = tmp_path / "r"
    kw = dict(out=out, evaluate=fake_eval, keep_runs=True)
    r1 = run_sweep("cantilever_straight", GRID, CHEAP, **kw)
    assert (r1.total, r1.evaluated, r1.cached, r1.failed) == (6, 6, 0, 0)
    first = marks(out)
    assert len(first) == 6 and set(first.values()) == {1}
    r2 = run_sweep("cantilever_straight", GRID, CHEAP, **kw)
    assert (r2.evaluated, r2.cached) == (0, 6)
    assert marks(out) == first
    assert [row["point"] for row in r2.rows] == [row["point"] for row in r1.rows]
    victim = r1.rows[4]["point"]
    (out / "points" / f"{victim}.json").unlink()
    r3 = run_sweep("cantilever_straight", GRID, CHEAP, **kw)
    assert (r3.evaluated, r3.cached) == (1, 5)
    again = marks(out)
    assert again[victim] == 2 and all(again[h] == 1 for h in again if h != victim)
    # a changed base scene is a different point: nothing is reused by mistake
    r4 = run_sweep("cantilever_straight", GRID, CHEAP + ["geometry.radius=0.4"], **kw)
    assert r4.evaluated == 6


def test_interrupted_sweep_resumes(tmp_path):
    out = tmp_path / "i"
    (control(out) / "interrupt-at").write_text("9")
    kw = dict(out=out, evaluate=fake_eval, keep_runs=True)
    with pytest.raises(KeyboardInterrupt):
        run_sweep("cantilever_straight", ["loading.omega=8:11:4"], CHEAP, **kw)
    assert len(list((out / "points").glob("*.json"))) == 1  # omega = 8 finished, stored
    r = run_sweep("cantilever_straight", ["loading.omega=8:11:4"], CHEAP, **kw)
    assert (r.cached, r.evaluated, r.failed) == (1, 3, 0)
    assert list((out / "points").glob(".*tmp")) == []


def test_failed_point_is_recorded_and_the_rest_finish(tmp_path):
    out = tmp_path / "f"
    # omega = 7 raises SolverError; interval 0.05 with frame_interval 0.02 is a SceneError that
    # only this combination has (each value alone is valid)
    grid = ["loading.omega=6:8:3", "output.interval=0.01,0.05", "output.frame_interval=0.02,0.1"]
    r = run_sweep("cantilever_straight", grid, CHEAP, out=out, evaluate=fake_eval, keep_runs=True)
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 12 and r.total == 12
    solver_fail = [row for row in rows if row["error"].startswith("SolverError")]
    scene_fail = [row for row in rows if row["error"].startswith("SceneError")]
    assert len(solver_fail) == 3
    assert all(
        row["loading.omega"] == "7"
        and row["status"] == "failed"
        and "synthetic Newton failure; step 3; T = 0.25" in row["error"]
        for row in solver_fail
    )
    assert len(scene_fail) == 3
    assert all(
        row["output.interval"] == "0.05"
        and row["output.frame_interval"] == "0.02"
        and row["status"] == "failed"
        and "output.frame_interval" in row["error"]
        for row in scene_fail
    )
    good = [row for row in rows if row["status"] == "ok"]
    assert len(good) == 6 and all(row["Ym_final"] != "" for row in good)
    assert r.failed == 6
    # failures are stored: a rerun does not retry them, --retry-failed does
    assert (
        run_sweep(
            "cantilever_straight", grid, CHEAP, out=out, evaluate=fake_eval, keep_runs=True
        ).evaluated
        == 0
    )
    assert (
        run_sweep(
            "cantilever_straight",
            grid,
            CHEAP,
            out=out,
            evaluate=fake_eval,
            keep_runs=True,
            retry_failed=True,
        ).evaluated
        == 6
    )


def test_torn_record_is_recomputed_and_records_are_atomic(tmp_path):
    store = PointStore(tmp_path)
    store.put({"hash": "abc", "status": "ok", "result": {"x": np.float64(1.5)}})
    assert store.get("abc")["result"] == {"x": 1.5}
    assert [p.name for p in (tmp_path / "points").iterdir()] == ["abc.json"]
    out = tmp_path / "t"
    r = run_sweep("cantilever_straight", ["loading.omega=8,9"], CHEAP, out=out, evaluate=fake_eval)
    p = out / "points" / f"{r.rows[0]['point']}.json"
    p.write_text(p.read_text()[:40])  # a half-written file from a non-atomic writer
    assert (
        run_sweep(
            "cantilever_straight", ["loading.omega=8,9"], CHEAP, out=out, evaluate=fake_eval
        ).evaluated
        == 1
    )


# --- real runs, workers, MPI ------------------------------------------------------------------


def test_end_to_end_mol_matches_run_scene_and_two_workers_match_one(tmp_path):
    grid = ["loading.omega=6,9", "geometry.natural_curvature=-1.5,0,1.5"]
    r1 = run_sweep(
        "cantilever_straight", grid, STATIC, "mol", workers=1, out=tmp_path / "w1", keep_runs=True
    )
    r2 = run_sweep("cantilever_straight", grid, STATIC, "mol", workers=2, out=tmp_path / "w2")
    assert r1.failed == r2.failed == 0 and r1.evaluated == r2.evaluated == 6
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]  # noqa
    assert strip(r1.rows) == strip(r2.rows)
    # a point agrees with a direct run of the same scene
    row = next(
        r for r in r1.rows if r["loading.omega"] == 9 and r["geometry.natural_curvature"] == 1.5
    )
    direct = run_scene(
        load_scene(
            ROOT / "runs/scenes/cantilever_straight.toml",
            STATIC + ["loading.omega=9", "geometry.natural_curvature=1.5"],
        ),
        solver="mol",
        quiet=True,
    )
    assert row["Ym_final"] == pytest.approx(direct.summary["Ym_final"], abs=1e-12)
    assert abs(row["Ym_final"]) > 1e-3  # the run did something
    # --keep-runs kept the run directory with the scene's output.fields
    rec = json.loads((tmp_path / "w1" / "points" / f"{row['point']}.json").read_text())
    assert sorted(p.name for p in Path(rec["run_dir"]).iterdir()) == [
        ".gyrorod-manifest.json",
        "scene.toml",
        "summary.json",
        "timeseries.csv",
        "timeseries.csv-metadata.json",
    ]
    # points are named by their resolved scene: kappa0 = 0 (the base value) is the same point
    # whether or not it is a grid axis
    assert (
        run_sweep(
            "cantilever_straight", grid[:1], STATIC, "mol", out=tmp_path / "w1", keep_runs=True
        ).evaluated
        == 0
    )


def test_two_workers_give_the_same_table_as_one(tmp_path):
    grid = ["loading.omega=6:10:5", "geometry.natural_curvature=-1,0.5,1"]
    r1 = run_sweep(
        "cantilever_straight",
        grid,
        CHEAP,
        workers=1,
        out=tmp_path / "a",
        evaluate=fake_eval,
        keep_runs=True,
    )
    r2 = run_sweep(
        "cantilever_straight",
        grid,
        CHEAP,
        workers=2,
        out=tmp_path / "b",
        evaluate=fake_eval,
        keep_runs=True,
    )
    assert r1.total == r2.total == 15 and r1.failed == r2.failed == 3

    def cols(p):
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in read_csv(p / "sweep.csv")]

    assert cols(tmp_path / "a") == cols(tmp_path / "b")
    pids = {json.loads(p.read_text())["pid"] for p in (tmp_path / "b" / "points").glob("*.json")}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2  # ran in the worker processes
    assert set(marks(tmp_path / "b").values()) == {1}


def _mpiexec():
    exe = Path(sys.executable).parent / "mpiexec"
    if not exe.exists():
        pytest.skip("no mpiexec next to the interpreter")
    return exe


def _mpi_sweep(n, out, grid, evaluator, extra=(), timeout=120):
    env = dict(
        os.environ,
        OPENBLAS_NUM_THREADS="1",
        PYTHONPATH=str(ROOT),
    )
    cmdline = [
        str(_mpiexec()),
        "-n",
        str(n),
        sys.executable,
        "-m",
        "runs.cli",
        "sweep",
        "cantilever_straight",
        "--out",
        str(out),
        "--quiet",
        "--keep-runs",
        "--evaluator",
        evaluator,
        *extra,
        *sum((["--grid", g] for g in grid), []),
        *sum((["--set", s] for s in STATIC), []),
    ]
    return subprocess.run(
        cmdline, capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env
    )


@pytest.mark.parametrize(
    "n, schedule",
    [
        (2, "static"),
        pytest.param(3, "dynamic", marks=pytest.mark.slow),  # 3 ranks oversubscribe 2 cores
    ],
)
def test_mpi_ranks_do_every_point_exactly_once(tmp_path, n, schedule):
    out = tmp_path / "mpi"
    grid = ["loading.omega=6,9", "geometry.natural_curvature=-1,0.5,1"]
    p = _mpi_sweep(
        n, out, grid, "tests.support.sweeps:marking_run_point", ["--mpi-schedule", schedule]
    )
    assert p.returncode == 0, p.stderr
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    counts = marks(out)
    assert sorted(counts) == sorted(r["point"] for r in rows)
    assert set(counts.values()) == {1}  # every point exactly once
    ranks = {json.loads(q.read_text())["rank"] for q in (out / "points").glob("*.json")}
    assert ranks == ({0, 1} if schedule == "static" else {1, 2})
    man = json.loads((out / "sweep.json").read_text())
    assert (man["mpi_size"], man["evaluated"], man["total"]) == (n, 6, 6)
    # the MPI table equals a local one
    run_sweep("cantilever_straight", grid, STATIC, out=tmp_path / "loc")

    def strip(rows):
        return [
            (
                r["loading.omega"],
                r["geometry.natural_curvature"],
                r["Ym_final"],
                r["C_c"],
                r["status"],
            )
            for r in rows
        ]

    assert strip(rows) == strip(read_csv(tmp_path / "loc" / "sweep.csv"))
    # resume under MPI: nothing recomputed
    p = _mpi_sweep(
        n, out, grid, "tests.support.sweeps:marking_run_point", ["--mpi-schedule", schedule]
    )
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "sweep.json").read_text())["evaluated"] == 0
    assert set(marks(out).values()) == {1}


def test_mpi_failures_and_validation(tmp_path):
    out = tmp_path / "mf"
    p = _mpi_sweep(2, out, ["loading.omega=6:8:3"], "tests.support.sweeps:fake_eval")
    assert p.returncode == 1, p.stderr  # one point failed, the rest ran
    rows = read_csv(out / "sweep.csv")
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    p = _mpi_sweep(2, out, ["loading.omgea=6,8"], "tests.support.sweeps:fake_eval")
    assert p.returncode == 2 and p.stderr.count("unknown key") == 1  # reported once


def test_axis_objects_and_python_api(tmp_path):
    r = run_sweep(
        "cantilever_straight",
        [Axis("loading.omega", (8, 10))],
        CHEAP,
        out=tmp_path / "api",
        evaluate=fake_eval,
    )
    assert [row["loading.omega"] for row in r.rows] == [8, 10]
    assert r.rows[1]["Ym_final"] == pytest.approx(0.01)


def test_a_point_stored_by_another_sweep_is_reported_under_this_sweeps_axes(tmp_path):
    out = tmp_path / "x"
    run_sweep("cantilever_straight", ["loading.omega=8,9"], CHEAP, out=out, evaluate=fake_eval)
    # natural_curvature = 0 is the base scene's value: those two points are already stored
    r = run_sweep(
        "cantilever_straight",
        ["loading.omega=8,9", "geometry.natural_curvature=0,1"],
        CHEAP,
        out=out,
        evaluate=fake_eval,
    )
    assert (r.cached, r.evaluated) == (2, 2)
    rows = read_csv(out / "sweep.csv")
    assert [(x["loading.omega"], x["geometry.natural_curvature"]) for x in rows] == [
        ("8", "0"),
        ("8", "1"),
        ("9", "0"),
        ("9", "1"),
    ]
