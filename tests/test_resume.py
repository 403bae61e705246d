"""Interrupted runs and `gyrorod run --resume DIR`.

A run checkpoints the solver's state at a frame every output.checkpoint_interval s of wall
(and at a stop request). Interrupted (a stop request as Ctrl-C or
`kill` make, or a real SIGTERM), it leaves valid CSV / PVD / centreline files up to the last
finished output and a summary marked incomplete; resumed, it must end with the same files as
the uninterrupted run: bit for bit for the FE solver (fixed and adaptive steps, the stepping
state is in the checkpoint), to the integration tolerance for the MoL (Radau restarts).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fem.problem import RodState, SolverError
from postprocess.io import read_centreline, read_summary, read_timeseries
from postprocess.vtu import read_pvd
from runs.cli import main
from runs.cli.report import report_line
from runs.run import StopState, partial_dir, resume_run, run_scene
from runs.scene import SceneError, load_scene
from tests.support.runs import StandIn, stand_in, stopping_solver

ROOT = Path(__file__).resolve().parents[1]
SHORT = [
    "loading.kind='constant'",
    "loading.omega=11.0",
    "loading.duration=0.3",
    "geometry.natural_curvature=1.5",
    "discretization.elements=12",
    "discretization.time_step=2e-3",
    "output.interval=0.01",
    "output.frame_interval=0.05",
]
CASES = {
    "fe": (SHORT, 0.0),
    "fe_adaptive": ([*SHORT, "discretization.adaptive=true", "discretization.tolerance=1e-4"], 0.0),
    # steps of 3 ms, outputs every 10 ms: outputs inside steps (dense output), energy too
    "fe_dense": (
        [
            *SHORT,
            "discretization.time_step=3e-3",
            "output.fields=['timeseries', 'centreline', 'vtu', 'checkpoint', 'energy']",
        ],
        0.0,
    ),
    "fe_quasistatic": ([*SHORT, "physics.inertia=false"], 0.0),
    "fe_midpoint": ([*SHORT, "discretization.integrator='midpoint'"], 0.0),
    # stage unknowns, the collocation polynomial's dense output, a Jacobian kept across steps
    "fe_radau5": (
        [*SHORT, "discretization.integrator='radau5'", "discretization.time_step=7e-3"],
        0.0,
    ),
    # (no estimate: the MoL's companions at this tolerance cost minutes; the FE cases check
    # that the accuracy survives a resume, through the same code)
    "mol": (
        [
            *SHORT,
            "discretization.elements=8",  # (16 costs 3x as much: the sudden start's modes)
            "discretization.rtol=1e-8",
            "discretization.atol=1e-10",
            "discretization.error_estimate=false",
        ],
        1e-6,
    ),
}


def _scene(case):
    return load_scene(ROOT / "runs" / "scenes" / "cantilever_straight.toml", CASES[case][0])


def _interrupted(scene, kind, out, k_stop):
    """Run, with the run's solver requesting a stop (as the CLI's signal handler does) while it
    computes output k_stop + 1: the run ends after writing that output."""
    stop = StopState()
    with pytest.raises(KeyboardInterrupt):
        run_scene(
            scene, kind, out, quiet=True, solver_factory=stopping_solver(stop, k_stop), stop=stop
        )


@pytest.mark.parametrize("case", list(CASES))
def test_resumed_run_matches_the_uninterrupted_run(case, tmp_path):
    kind = "mol" if case == "mol" else "fe"
    full = run_scene(_scene(case), kind, tmp_path / "full", quiet=True)
    assert full.summary["complete"]

    out = tmp_path / "cut"
    _interrupted(_scene(case), kind, out, 12)  # stops at t = 0.13 s, between frames 0.10, 0.15
    # the interrupted run lives beside the run directory, which it never created
    part = partial_dir(out)
    assert not out.exists() and part == out.with_name("cut.partial")
    s = read_summary(part)
    assert s["complete"] is False and "KeyboardInterrupt" in s["error"]
    assert read_timeseries(part)["t"][-1] == pytest.approx(0.13)
    assert [t for t, _ in read_pvd(part)] == pytest.approx([0.0, 0.05, 0.10])
    assert (part / "checkpoint.npz").exists()

    res = resume_run(out, quiet=True)
    assert res.out_dir == out and not part.exists()
    s = read_summary(out)
    assert s["complete"] is True and s["resumed_from"] == pytest.approx([0.13])
    assert not (out / "checkpoint.npz").exists() and not (out / "centreline.part").exists()
    a, b = read_timeseries(tmp_path / "full"), read_timeseries(out)
    assert a["t"] == pytest.approx(b["t"], abs=1e-12)
    tol = CASES[case][1]
    assert np.abs(b["Ym"]).max() > 0.03  # the beam bent: the comparison means something
    assert np.abs(a["Ym"] - b["Ym"]).max() <= tol
    assert np.abs(a["tip_y"] - b["tip_y"]).max() <= tol * 0.04
    if "energy_residual" in a:  # the energy balance continues, interpolated outputs too
        assert np.abs(a["energy_residual"] - b["energy_residual"]).max() <= tol
        assert np.abs(a["E_kinetic"] - b["E_kinetic"]).max() <= tol
    ca, cb = read_centreline(tmp_path / "full"), read_centreline(out)
    assert ca["t"] == pytest.approx(cb["t"])
    assert np.abs(ca["Y"] - cb["Y"]).max() <= tol
    assert [t for t, _ in read_pvd(out)] == pytest.approx(
        [t for t, _ in read_pvd(tmp_path / "full")]
    )
    assert len(list((out / "frames").glob("*.vtu"))) == len(read_pvd(out))
    assert res.summary["C_c"] == full.summary["C_c"] or tol > 0
    # the accuracy target survives the interruption: resumed, the run still says what was
    # asked, what its estimate found and whether that meets it (and one attempt, not two)
    if case == "mol":
        return
    acc_a, acc_b = full.summary["accuracy"], s["accuracy"]
    assert acc_b["target"] == acc_a["target"] and acc_b["met"] == acc_a["met"] is not None
    assert acc_b["estimated_error"] == pytest.approx(acc_a["estimated_error"], rel=1e-3)
    assert len(acc_b["attempts"]) == len(acc_a["attempts"]) == 1
    assert "target" in report_line(s) and s["estimate"]["max_dYm"] is not None
    if kind == "fe":
        st_a, st_b = full.summary["solver_stats"], s["solver_stats"]
        assert st_b["steps"] == st_a["steps"]  # steps before + after the cut add up
        assert st_b["newton_iterations"] == st_a["newton_iterations"]


def test_resume_refuses_what_it_cannot_continue(tmp_path):
    out = tmp_path / "run"
    _interrupted(_scene("fe"), "fe", out, 7)
    # a scene edited after the interruption
    part = partial_dir(out)
    text = (part / "scene.toml").read_text()
    (part / "scene.toml").write_text(text.replace("duration = 0.3", "duration = 0.4"))
    with pytest.raises(SceneError, match="scene differs"):
        resume_run(out, quiet=True)
    (part / "scene.toml").write_text(text)
    # options that would change the run
    assert main(["run", "--resume", str(out), "--set", "loading.omega=12"]) == 2
    assert main(["run", "--resume", str(out), "--quiet"]) == 0
    with pytest.raises(SceneError, match="complete; nothing to resume"):
        resume_run(out, quiet=True)
    with pytest.raises(SceneError, match="no scene.toml"):
        resume_run(tmp_path / "nothing-here", quiet=True)
    # a run that wrote no checkpoint
    sc = load_scene(
        ROOT / "runs" / "scenes" / "cantilever_straight.toml",
        [*SHORT, "output.fields=['timeseries']"],
    )
    _interrupted(sc, "fe", tmp_path / "nock", 7)
    with pytest.raises(SceneError, match="no checkpoint.npz"):
        resume_run(tmp_path / "nock", quiet=True)


@pytest.mark.parametrize("interval", [0.0, 1e6])
def test_checkpoints_follow_their_wall_time_cadence(interval, tmp_path):
    """At every frame with output.checkpoint_interval = 0; with a long one, at the first frame
    only. Each finds every frame so far on disk and listed in rod.pvd (a resume keeps only the
    listed ones). Observed through the solver factory: a checkpoint asks the solver for its
    state."""
    from runs.run import make_solver

    seen = []

    def factory(scene, kind, petsc_options):
        solver = make_solver(scene, kind, petsc_options)
        state = solver.checkpoint

        def recording():
            seen.append([t for t, _ in read_pvd(partial_dir(tmp_path / "run"))])
            return state()

        solver.checkpoint = recording  # this test's own solver object, not the library
        return solver

    sc = load_scene(
        ROOT / "runs" / "scenes" / "cantilever_straight.toml",
        [*SHORT, f"output.checkpoint_interval={interval}"],
    )
    run_scene(sc, "fe", tmp_path / "run", quiet=True, solver_factory=factory)
    frames = [t for t, _ in read_pvd(tmp_path / "run")]
    assert frames == pytest.approx(np.arange(0.0, 0.3 + 1e-9, 0.05))
    expected = frames[:-1] if interval == 0.0 else frames[:1]
    assert [listed[-1] for listed in seen] == pytest.approx(expected)
    for listed in seen:
        assert listed == pytest.approx([f for f in frames if f <= listed[-1] + 1e-12])


def test_sigterm_then_resume_on_the_command_line(tmp_path):
    """A real `kill` of `gyrorod run`: exit 130, incomplete summary, then --resume completes
    with the rows of an uninterrupted run."""
    sets = [
        *SHORT,
        "loading.duration=3.0",
        # 6000 steps (several seconds): the kill must land in the steps, not in the error
        # estimate that follows them (a complete run, which --resume does not take)
        "discretization.time_step=5e-4",
        "output.interval=0.005",
        "output.frame_interval=0.005",
        "output.fields=['timeseries', 'checkpoint']",
    ]
    args = sum((["--set", s] for s in sets), [])
    out = tmp_path / "killed"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "runs.cli",
        "run",
        "cantilever_straight",
        "--quiet",
        "--out",
        str(out),
        *args,
    ]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    t0 = time.time()
    while not (partial_dir(out) / "checkpoint.npz").exists() and time.time() - t0 < 120:
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err
    part = partial_dir(out)
    s = json.loads((part / "summary.json").read_text())
    assert s["complete"] is False
    t_cut = read_timeseries(part)["t"][-1]
    assert 0.0 < t_cut < 3.0
    rc = subprocess.run(
        [sys.executable, "-m", "runs.cli", "run", "--resume", str(out), "--quiet"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert rc.returncode == 0, rc.stderr
    assert read_summary(out)["complete"] is True
    ref = tmp_path / "ref"
    run_scene(
        load_scene(ROOT / "runs" / "scenes" / "cantilever_straight.toml", sets),
        "fe",
        ref,
        quiet=True,
    )
    a, b = read_timeseries(ref), read_timeseries(out)
    assert a["t"].size == b["t"].size
    assert np.array_equal(a["Ym"], b["Ym"])


def test_a_run_without_its_time_series_checkpoints_and_resumes(tmp_path):
    """Without timeseries.csv the checkpoint carries the columns so far (``run.col.*``); the
    run used to fail at the output after its first checkpoint (the checkpoint's arrays held
    the rows' buffers). Resumed, it ends with the uninterrupted run's centreline and columns."""
    sets = [*SHORT, "output.fields=['centreline', 'checkpoint']"]
    sc = load_scene(ROOT / "runs" / "scenes" / "cantilever_straight.toml", sets)
    full = run_scene(sc, "fe", tmp_path / "full", quiet=True)
    _interrupted(sc, "fe", tmp_path / "cut", 12)
    with np.load(partial_dir(tmp_path / "cut") / "checkpoint.npz") as ck:
        assert ck["run.col.t"].size == 14 and "run.col.Ym" in ck.files  # (t = 0 to 0.13 s)
    res = resume_run(tmp_path / "cut", quiet=True)
    for c in full.columns:
        np.testing.assert_array_equal(res.columns[c], full.columns[c], err_msg=c)
    a, b = read_centreline(tmp_path / "full"), read_centreline(tmp_path / "cut")
    for k in ("t", "X", "Y", "theta"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_a_non_finite_state_never_reaches_the_files(tmp_path):
    """A solver that returns NaN (here a stand-in) ends the run as a solver failure: the rows
    before it are kept, no NaN row is written, the summary is incomplete."""

    class NaNAfterThree(StandIn):
        def state(self, k, T, S):
            Y = np.full(5, np.nan) if k == 3 else np.zeros(5)
            return RodState(T=T, S=S, X=S.copy(), Y=Y, theta=np.zeros(5))

    out = tmp_path / "run"
    with pytest.raises(SolverError, match="non-finite state.*NaN/Inf in Y"):
        run_scene(_scene("fe"), "fe", out, quiet=True, solver_factory=stand_in(NaNAfterThree()))
    ts = read_timeseries(partial_dir(out))
    assert ts["t"].size == 3 and np.all(np.isfinite(ts["Ym"]))
    s = read_summary(partial_dir(out))
    assert s["complete"] is False and "NaN/Inf in Y" in s["error"]
