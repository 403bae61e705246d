"""Run-directory safety: one writer, staging beside the run directory, the refusal policy,
kills in the finishing window, links planted in a run directory, exit codes (issue 12)."""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fem.problem import SolverError
from postprocess import io, manifest
from postprocess.io import read_summary, read_timeseries
from runs.cli import EXIT_CODES, main
from runs.run import UNFINISHED, StopState, partial_dir, resume_run, run_scene
from runs.run.checkpoint import read_checkpoint, write_checkpoint
from runs.run.rundir import RunDirBusy, RunDirectory
from runs.scene import SCENES_DIR, SceneError, load_scene
from tests.support.inject import Killed, disk_full, killed_at, name_is, replaced
from tests.support.processes import start
from tests.support.runs import SHORT, FailsAt, data_files, digest, stand_in, stopping_solver

ROOT = Path(__file__).resolve().parents[1]
EVERY_FILE = "output.fields=['timeseries', 'centreline', 'plots', 'vtu', 'checkpoint']"
"""The default outputs and Ym.png (the plot is asked for: the finishing window draws it)."""
CLI_SHORT = [a for s in [*SHORT, EVERY_FILE] for a in ("--set", s)]


def scene(*extra):
    return load_scene(SCENES_DIR / "cantilever_straight.toml", [*SHORT, EVERY_FILE, *extra])


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished FE run (the issue's small run, fewer rows) and its file digests."""
    d = tmp_path_factory.mktemp("finished") / "D"
    run_scene(scene(), "fe", d, quiet=True)
    return d, digest(d)


def copy_of(finished, tmp_path) -> Path:
    import shutil

    d = tmp_path / "D"
    shutil.copytree(finished[0], d)
    return d


def interrupted(d, k_stop=12, **kw):
    """Run into ``d`` and have the run's own stop request end it after output ``k_stop + 1``
    (as the CLI's signal handler does)."""
    stop = StopState()
    with pytest.raises(KeyboardInterrupt):
        run_scene(
            scene(), "fe", d, quiet=True, solver_factory=stopping_solver(stop, k_stop), stop=stop
        )


# --- one writer ------------------------------------------------------------------------------


def test_a_second_writer_gets_one_line_and_exit_2(tmp_path, capsys):
    d = tmp_path / "D"
    with RunDirectory(d):  # (another process would hold the same flock; so does another fd)
        rc = main(["run", "cantilever_straight", *CLI_SHORT, "--out", str(d), "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1
        assert "another gyrorod process is writing it (pid" in err[0] and "--wait" in err[0]
        with pytest.raises(RunDirBusy):
            run_scene(scene(), "fe", d, quiet=True)
        assert not d.exists() and not partial_dir(d).exists()
    assert not Path(str(d) + ".lock").exists()  # released and removed


def test_wait_waits_for_the_other_writer(tmp_path):
    d = tmp_path / "D"
    holder = RunDirectory(d).__enter__()
    threading.Timer(1.0, holder.__exit__).start()
    t0 = time.perf_counter()
    res = run_scene(scene(), "fe", d, quiet=True, wait=True)
    assert time.perf_counter() - t0 > 1.0 and res.summary["complete"]


# --- staging and the refusal policy ----------------------------------------------------------


def test_a_failing_run_leaves_the_finished_result_intact(finished, tmp_path, capsys):
    d = copy_of(finished, tmp_path)
    # refused before anything is written: a bad PETSc option (the reproduction)
    rc = main(
        [
            "run",
            "cantilever_straight",
            *CLI_SHORT,
            "-rod_pc_type",
            "nonexistent",
            "--out",
            str(d),
            "--quiet",
        ]
    )
    assert rc == 2 and "Unable to find requested PC type" in capsys.readouterr().err
    assert digest(d) == finished[1] and not partial_dir(d).exists()
    # a solver that fails (Newton allowed one iteration, no tolerance met): exit 3, D unchanged
    no_newton = [
        *("-rod_snes_max_it", "1", "-rod_snes_rtol", "1e-14"),
        *("-rod_snes_atol", "1e-300", "-rod_snes_stol", "0"),
    ]
    rc = main(["run", "cantilever_straight", *CLI_SHORT, "--out", str(d), "--quiet", *no_newton])
    err = capsys.readouterr().err
    assert rc == 3 and "D.partial" in err and "unchanged" in err and "DIVERGED" in err
    assert digest(d) == finished[1]
    # a solver failure during the run: D as it was, the failed run's files in D.partial
    with pytest.raises(SolverError, match="synthetic failure"):
        run_scene(scene(), "fe", d, quiet=True, solver_factory=stand_in(FailsAt(30)))
    assert digest(d) == finished[1]
    s = read_summary(partial_dir(d))
    assert s["complete"] is False and "synthetic failure" in s["error"]
    assert read_timeseries(partial_dir(d))["t"].size == 30


def test_a_rerun_with_fewer_fields_leaves_no_stale_files(finished, tmp_path):
    d = copy_of(finished, tmp_path)
    assert {"frames", "rod.pvd", "Ym.png"} <= set(os.listdir(d))
    run_scene(scene("output.fields=['timeseries']"), "fe", d, quiet=True)
    assert sorted(os.listdir(d)) == [
        ".gyrorod-manifest.json",
        "scene.toml",
        "summary.json",
        "timeseries.csv",
        "timeseries.csv-metadata.json",
    ]
    assert not partial_dir(d).exists() and not Path(str(d) + ".lock").exists()


def test_a_foreign_directory_is_refused_without_overwrite(tmp_path):
    d = tmp_path / "thesis"
    d.mkdir()
    (d / "chapter1.tex").write_text("keep")
    with pytest.raises(
        SceneError, match="holds files a gyrorod run does not write.*chapter1.tex.*--overwrite"
    ):
        run_scene(scene(), "fe", d, quiet=True)
    assert os.listdir(d) == ["chapter1.tex"]
    run_scene(scene("output.fields=['timeseries']"), "fe", d, quiet=True, overwrite=True)
    assert "chapter1.tex" not in os.listdir(d)
    f = tmp_path / "afile"
    f.write_text("")
    with pytest.raises(SceneError, match="exists and is not a directory"):
        run_scene(scene(), "fe", f, quiet=True, overwrite=True)


def test_an_interrupted_run_is_kept_until_resumed_or_overwritten(finished, tmp_path):
    d = copy_of(finished, tmp_path)
    interrupted(d)
    assert digest(d) == finished[1]
    with pytest.raises(
        SceneError,
        match=r"holds an interrupted run \(stopped at t = 0.13 s\);"
        " continue it with gyrorod run --resume",
    ):
        run_scene(scene(), "fe", d, quiet=True)
    # --resume DIR or --resume DIR.partial
    assert main(["run", "--resume", str(partial_dir(d)), "--quiet"]) == 0
    assert data_files(d) == data_files(finished[0]) and not partial_dir(d).exists()
    # a new interrupted run, discarded by --overwrite
    interrupted(d)
    run_scene(scene(), "fe", d, quiet=True, overwrite=True)
    assert not partial_dir(d).exists()


def test_a_solver_failure_is_not_kept_for_resuming(tmp_path):
    d = tmp_path / "D"
    with pytest.raises(SolverError):
        run_scene(scene(), "fe", d, quiet=True, solver_factory=stand_in(FailsAt(30)))
    assert partial_dir(d).exists()
    run_scene(scene(), "fe", d, quiet=True)  # (a rerun discards it without --overwrite)
    assert read_summary(d)["complete"]


@pytest.mark.parametrize(
    "out, words",
    [
        ("", "an empty path"),
        (".", "of the run's own"),
        ("x/..", "of the run's own"),
        ("r.partial", "staging directories"),
    ],
)
def test_out_paths_that_cannot_be_a_run_directory(out, words, capsys):
    assert main(["run", "cantilever_straight", "--out", out, "--quiet"]) == 2
    assert words in capsys.readouterr().err


def test_an_out_link_runs_into_its_target(tmp_path):
    target = tmp_path / "real"
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    run_scene(scene("output.fields=['timeseries']"), "fe", link, quiet=True)
    assert link.is_symlink() and (target / "summary.json").exists()


def test_the_summary_names_an_error_from_the_first_write(tmp_path):
    """A run killed at any moment leaves a summary that says it did not finish."""
    with replaced("summary.json") as written:
        run_scene(scene("output.fields=['timeseries']"), "fe", tmp_path / "D", quiet=True)
    seen = [json.loads(text) for text in written]
    assert len(seen) == 2
    assert seen[0]["error"] == UNFINISHED and seen[0]["complete"] is False
    assert seen[-1]["error"] is None and seen[-1]["complete"] is True


# --- kills in the finishing window (a process that vanishes at that point: tests.support.inject)


def test_killed_while_plotting_the_run_stays_resumable(tmp_path):
    """Before: the checkpoint was removed before plotting, so a SIGKILL there left complete
    data marked incomplete and a resume that was refused."""
    d = tmp_path / "D"
    with killed_at("open", name_is("Ym.png")), pytest.raises(Killed):
        run_scene(scene(), "fe", d, quiet=True)
    part = partial_dir(d)
    assert (part / "checkpoint.npz").exists() and read_summary(part)["error"] == UNFINISHED
    res = resume_run(d, quiet=True)
    assert res.summary["complete"] and (d / "Ym.png").exists()


def test_killed_after_the_complete_summary_the_next_writer_promotes_it(finished, tmp_path):
    d = tmp_path / "D"
    with killed_at("os.rename", lambda p: p == str(d)), pytest.raises(Killed):
        run_scene(scene(), "fe", d, quiet=True)
    assert not d.exists() and read_summary(partial_dir(d))["complete"]
    with pytest.raises(SceneError, match="complete; nothing to resume"):
        resume_run(d, quiet=True)
    assert data_files(d) == data_files(finished[0]) and not partial_dir(d).exists()


@pytest.mark.parametrize("state", ["old moved away", "new in place"])
def test_a_promotion_cut_short_is_finished_by_the_next_writer(finished, tmp_path, state):
    import shutil

    d = copy_of(finished, tmp_path)
    rd = RunDirectory(d)
    if state == "old moved away":  # killed between the two renames
        shutil.copytree(d, rd.partial)
        os.rename(d, rd.replaced)
    else:  # killed before the old one was removed
        shutil.copytree(d, rd.replaced)
        (rd.replaced / "summary.json").write_text('{"old": true}')  # (an older run of its own)
        manifest.write(rd.replaced)
    with RunDirectory(d):
        pass
    assert digest(d) == finished[1]
    assert not rd.replaced.exists() and not rd.partial.exists()


# --- links planted in a run directory --------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["frames", "checkpoint.npz", "timeseries.csv", "rod.pvd", "centreline.part"]
)
def test_links_planted_in_an_interrupted_run_are_refused(name, tmp_path):
    d = tmp_path / "D"
    interrupted(d)
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "rod_000005.vtu").write_text("someone else's file")
    (victim / "f").write_text("someone else's file")
    p = partial_dir(d) / name
    if p.is_dir():
        import shutil

        shutil.rmtree(p)
        p.symlink_to(victim, target_is_directory=True)
    else:
        p.unlink(missing_ok=True)
        p.symlink_to(victim / "f")
    with pytest.raises(SceneError, match="symbolic link|not readable|cannot be continued"):
        resume_run(d, quiet=True)
    assert sorted(os.listdir(victim)) == ["f", "rod_000005.vtu"]
    assert (victim / "f").read_text() == "someone else's file"


def test_a_pvd_entry_outside_the_run_directory_is_refused(tmp_path):
    d = tmp_path / "D"
    interrupted(d)
    pvd = partial_dir(d) / "rod.pvd"
    pvd.write_text(pvd.read_text().replace("frames/rod_000001.vtu", "../../../../etc/passwd"))
    with pytest.raises(SceneError, match="not a frame of this run directory"):
        resume_run(d, quiet=True)
    from postprocess.rundata import RunDataError, load_run
    from postprocess.vtu import PVDError, read_pvd

    with pytest.raises(PVDError):
        read_pvd(pvd)
    with pytest.raises(RunDataError, match="not a frame of this run directory"):
        load_run(partial_dir(d))  # (what gyrorod render reads: one line, exit 2)


def test_atomic_writes_never_follow_a_planted_temporary_name(tmp_path):
    """Temporary files are new, exclusive names: a link at the old fixed name is ignored."""
    victim = tmp_path / "victim"
    victim.write_text("keep")
    (tmp_path / "checkpoint.tmp.npz").symlink_to(victim)
    write_checkpoint(tmp_path / "checkpoint.npz", {"x": np.arange(3)}, {"k": 1})
    assert victim.read_text() == "keep"
    solver, meta = read_checkpoint(tmp_path / "checkpoint.npz")
    assert meta["k"] == 1 and list(solver["x"]) == [0, 1, 2]
    link = tmp_path / "summary.json"
    link.symlink_to(victim)
    io.write_summary(link, {"a": 1})  # replaces the link itself
    assert victim.read_text() == "keep" and not link.is_symlink()


# --- disk full (injected at the system interface; tests/test_faults.py has a real tmpfs) -----


def test_disk_full_ends_the_run_with_exit_4_and_resume_completes_it(finished, tmp_path, capsys):
    d = tmp_path / "D"
    with disk_full(lambda p: p.endswith(".vtu") or ".vtu." in p, after=7):  # the 8th frame
        rc = main(["run", "cantilever_straight", *CLI_SHORT, "--out", str(d), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 4 and len(err) == 2 and "[Errno 28] No space left on device" in err[0]
    part = partial_dir(d)
    s = read_summary(part)
    assert s["complete"] is False and "No space left" in s["error"]
    assert not list(part.rglob("*.tmp")) and not d.exists()
    assert main(["run", "--resume", str(d), "--quiet"]) == 0
    assert data_files(d) == data_files(finished[0])


def test_every_exit_code_is_documented():
    readme = (ROOT / "README.md").read_text()
    for code, meaning in EXIT_CODES.items():
        assert f"| {code} | {meaning} |" in readme


def test_sigterm_twice_names_the_error(tmp_path):
    """A double SIGTERM (the second while the run is stopping) still leaves a summary that
    says how the run ended (it left "error": null in 4 of 5 trials)."""
    import signal

    for i, pause in enumerate((0.0, 0.05, 0.3)):
        d = tmp_path / f"D{i}"
        p = start("run", "cantilever_straight", *CLI_SHORT, "--out", str(d), "--quiet")
        assert _wait(lambda d=d: (partial_dir(d) / "checkpoint.npz").exists(), 120)
        p.send_signal(signal.SIGTERM)
        time.sleep(pause)
        try:
            p.send_signal(signal.SIGTERM)
        except ProcessLookupError:
            pass
        _, err = p.communicate(timeout=120)
        assert p.returncode == 130 and "Traceback" not in err, err
        s = json.loads((partial_dir(d) / "summary.json").read_text())
        assert s["complete"] is False and s["error"]


def _wait(pred, timeout):
    t0 = time.time()
    while time.time() - t0 < timeout and not pred():
        time.sleep(0.05)
    return pred()


def test_a_second_signal_turned_into_a_library_error_is_still_an_interruption(tmp_path):
    """The campaign caught VTK's lazy importer turning a second SIGTERM's KeyboardInterrupt into
    an ImportError (a traceback, exit 1): after a stop request, such an error is the stop."""
    stop = StopState()

    class Second(FailsAt):
        def solve(self, times, resume=None):
            for k, T, state in FailsAt(10**9).solve(times):
                yield k, T, state
                if k == 5:
                    stop.request()
                    raise ImportError("Failed to load vtkIOXML")

    with pytest.raises(KeyboardInterrupt, match="second signal.*ImportError"):
        run_scene(
            scene(), "fe", tmp_path / "D", quiet=True, solver_factory=stand_in(Second(0)), stop=stop
        )
    assert "KeyboardInterrupt" in read_summary(partial_dir(tmp_path / "D"))["error"]


def test_a_second_signal_during_the_checkpoint_waits_for_its_end(tmp_path, monkeypatch):
    """A second SIGTERM that arrives while the stop's checkpoint is written does not cut the
    write short (in one rehearsal it left numpy's half-closed zip archive, whose clean-up
    printed a traceback): the checkpoint of the stop's output is on disk, the run stops right
    after it, and resuming from it gives the uninterrupted run's files."""
    import runs.run.loop as loop_module
    from runs.cli.run import stop_handler
    from runs.run.checkpoint import read_checkpoint

    stop = StopState()
    handle = stop_handler(stop)
    written = []
    real = loop_module.write_checkpoint

    def second_signal_then_write(path, solver_ck, run):
        if stop.requested:
            handle(15, None)  # (as the CLI's handler is called by the second SIGTERM)
        real(path, solver_ck, run)
        written.append(run.k)

    monkeypatch.setattr(loop_module, "write_checkpoint", second_signal_then_write)
    d = tmp_path / "D"
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene(), "fe", d, quiet=True, solver_factory=stopping_solver(stop, 12), stop=stop)
    _, meta = read_checkpoint(partial_dir(d) / "checkpoint.npz")
    assert written[-1] == 13 and int(meta["k"]) == 13  # (the stop's output, not before)
    assert not list(partial_dir(d).rglob("*.tmp"))
    s = read_summary(partial_dir(d))
    assert s["complete"] is False and "KeyboardInterrupt" in s["error"]
    monkeypatch.undo()
    resume_run(d, quiet=True)
    fresh = tmp_path / "F"
    run_scene(scene(), "fe", fresh, quiet=True)
    assert data_files(d) == data_files(fresh)


def test_a_deferred_block_holds_a_second_signal_until_its_end():
    stop = StopState()
    stop.request()
    with pytest.raises(KeyboardInterrupt):
        stop.interrupt()
    with pytest.raises(KeyboardInterrupt):
        with stop.deferred():
            stop.interrupt()
            reached = True  # (the block runs to its end)
    assert reached and not stop.pending and not stop.deferring
    with pytest.raises(ValueError):  # (the block's own error wins over the held signal)
        with stop.deferred():
            stop.interrupt()
            raise ValueError
