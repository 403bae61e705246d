"""Issue 25 (nothing lost, nothing let in, round two): every case the probe found, as met.

Each test states the correct behaviour: one clear line naming what the user gave, the README's
exit code (2 bad input, 3 solver failed, 4 cannot write, 130 interrupted), nothing written
outside the run directory, nothing of the user's deleted, no traceback, no hang, bounded memory.
A case that still fails is marked ``xfail(strict=True, reason="issue 25: <cause>")``: the fix
of that cause turns it into a pass (strict: an unexpected pass fails, so remove the mark).

The cases are grouped by cause (the issue asks for fixes at the cause, one per group):

 1. PETSc reads options files and the environment (.petscrc, petscrc, ~/.petscrc, PETSC_OPTIONS).
 2. The command-line pre-check runs the user's Python preconditioner before refusing it.
 3. Unused PETSc options are silently ignored (-rod_snes_rtoll).
 4. Sizes driven by input are not bounded before work (sweep grids, --scan, --fe-elements,
    dense preconditioners).
 5. npz arrays are decompressed without a bound (checkpoint.npz, centreline.npz).
 6. A run directory is recognised by its top-level names, not by what gyrorod wrote (look-alike
    folders replaced, .D.replaced deleted, deleted frames resumed over, sweep --out anywhere,
    edited point records believed).
 7. Symbolic links are followed on write and read (Ym.png on resume, render/, the movie, frames).
 8. Numbers are parsed without magnitude or digit limits (400 and 5000 digits, infinite
    ratios, kappa0 = 1e308, --snapshot 1e17).
 9. JSON is parsed with unbounded recursion (summary.json, checkpoint strings, sweep points).
10. API objects are not revalidated (scene_from_dict keys, dataclasses.replace, with_program).
11. A restored checkpoint is not checked for physical sense (zero or negative step).
12. Results that are not converged are reported as "met" (kappa0 = 1e6 1/m).
13. "auto" discretization keys are used as numbers by derived commands (branch, convergence).
14. numpy views of a growing array (checkpoint without timeseries: BufferError).
15. Iterations without a bound after the steps, and a blocking open (tiny thickness: onset
    shooting; NaN curvature; a FIFO as scene file).
16. Signals outside the step loop (SIGTERM twice in the onset summary, during the companions,
    at start-up, after the summary; Ctrl-C during render).
17. The wrong key is blamed (geometry.length = 40, accuracy = 1e-300).
18. User text echoed raw, and no suggestion for a misspelled scene name.
19. Warnings leak to stderr (VTK's X server line).
20. Exit codes (a missing timeseries.csv on resume: 4, not 2; --workers beyond the cores).
21. Found by the fuzz campaign, beyond the issue: render's reader does not guard its reads
    (a damaged timeseries.csv, scene.toml or summary.json: tracebacks).

Every case runs in a fresh process (``tests/support_probe.py``: timeout, memory limit, its own
directory) unless it is about the Python API or about files a run left (then the library is
called in this process). The inherently slow cases are marked ``slow``.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import support_probe as sp
from support_probe import TINY, B, GiB, sets

PYTEST_TIMEOUT = float(os.environ.get("GYROROD_PROBE_TIMEOUT", "60"))
"""Wall-clock limit of one probed process (a hang costs this much, then it is killed)."""


def xfail(cause: str):
    """The mark of a case that still fails: ``issue 25: <cause>``."""
    return pytest.mark.xfail(strict=True, reason=f"issue 25: {cause}")


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A directory of this module's shared runs (read-only for the tests: they copy)."""
    return tmp_path_factory.mktemp("round2")


@pytest.fixture(scope="module")
def finished(store) -> Path:
    """A finished FE run of the issue's base case B (every default output)."""
    return sp.finished_run(store / "finished")


@pytest.fixture(scope="module")
def interrupted(store) -> Path:
    """An FE run of B stopped after output 30 (as by SIGTERM): its D.partial."""
    return sp.interrupted_run(store / "interrupted")


def partial_copy(interrupted: Path, where: Path, name: str = "D") -> tuple[Path, Path]:
    """(D, D.partial): a copy of the interrupted run, to damage and resume."""
    part = where / f"{name}.partial"
    sp.copy_run(interrupted, part)
    return where / name, part


def run_args(*extra, out="D"):
    return ["run", "cantilever_straight", *sets(B), *extra, "--out", out, "--quiet"]


def tiny_args(*extra, out="D"):
    return ["run", "cantilever_straight", *sets(TINY), *extra, "--out", out, "--quiet"]


# --- 1. PETSc reads options files and the environment ----------------------------------------


PETSC_SOURCES = {
    ".petscrc in the working directory": ("snes_monitor", ".petscrc"),
    "petscrc in the working directory": ("ksp_monitor", "petscrc"),
    "~/.petscrc": ("snes_converged_reason", "home/.petscrc"),
    "PETSC_OPTIONS": ("ksp_converged_reason", None),
}
"""Every source PETSc reads at initialisation -> (a monitor it sets, the file it is in)."""


def test_petsc_reads_no_options_but_the_users_command_line(tmp_path):
    """A scene bundle unpacked and run from its own folder must not be able to write files.

    Each source sets a different monitor writing to its own file (one run tries all four).
    (The same files with ``-rod_pc_type python -rod_pc_python_type tempfile.mkdtemp`` ran
    Python.)
    """
    (tmp_path / "home").mkdir()
    written = {src: tmp_path / f"{i}.txt" for i, src in enumerate(PETSC_SOURCES)}
    env_opts = ""
    for src, (option, where) in PETSC_SOURCES.items():
        line = f"-rod_{option} ascii:{written[src]}\n"
        if where is None:
            env_opts += line.strip() + " "
        else:
            (tmp_path / where).write_text(line)
    env = sp.environment(tmp_path / "home", PETSC_OPTIONS=env_opts.strip())
    o = sp.gyrorod(*tiny_args(), cwd=tmp_path, env=env, timeout=PYTEST_TIMEOUT)
    assert o.rc == 0, str(o)
    read = [src for src, f in written.items() if f.exists()]
    assert not read, f"PETSc read {read}: their monitors wrote files"


def test_a_petscrc_cannot_run_python(tmp_path):
    (tmp_path / ".petscrc").write_text(
        "-rod_pc_type python\n-rod_pc_python_type tempfile.mkdtemp\n"
    )
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    env = sp.environment(TMPDIR=scratch)
    o = sp.gyrorod(*tiny_args(), cwd=tmp_path, env=env, timeout=PYTEST_TIMEOUT)
    assert not os.listdir(scratch), f"the .petscrc ran tempfile.mkdtemp: {os.listdir(scratch)}"
    assert o.rc == 0, str(o)


# --- 2. the pre-check runs the user's Python preconditioner ------------------------------------


def test_the_command_line_pre_check_runs_no_python_before_refusing(tmp_path):
    """``tempfile.mkdtemp`` is not a preconditioner: refused, and not called to find that out."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    env = sp.environment(TMPDIR=scratch)
    o = sp.gyrorod(
        *tiny_args("-rod_pc_type", "python", "-rod_pc_python_type", "tempfile.mkdtemp"),
        cwd=tmp_path,
        env=env,
        timeout=PYTEST_TIMEOUT,
    )
    sp.assert_refused(o, "pc_python_type")
    assert not os.listdir(scratch), f"the pre-check called mkdtemp: {os.listdir(scratch)}"


# --- 3. unused PETSc options ---------------------------------------------------------------


def test_a_misspelled_petsc_option_is_refused_naming_it(tmp_path):
    o = sp.gyrorod(*tiny_args("-rod_snes_rtoll", "1e-9"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "-rod_snes_rtoll")
    assert not (tmp_path / "D.partial").exists(), "refused after writing"


def test_the_probe_reports_an_option_petsc_never_read():
    from runs.scene import SceneError
    from runs.scene.petsc_command_line import check_command_line_options

    with pytest.raises(SceneError, match="snes_rtoll"):
        check_command_line_options({"snes_rtoll": "1e-9"}, "fe")


def test_mumps_controls_reach_the_runs_factorisation(tmp_path):
    """Found here: fem.discretization.configure_snes deletes the options right after
    setFromOptions, before the factorisation reads them, so ``-rod_mat_mumps_icntl_4 3``
    (MUMPS' verbosity) is applied in the 2 x 2 pre-check only, never in the run."""
    o = sp.gyrorod(
        *tiny_args("-rod_pc_factor_mat_solver_type", "mumps", "-rod_mat_mumps_icntl_4", "3"),
        cwd=tmp_path,
        timeout=PYTEST_TIMEOUT,
    )
    assert o.rc == 0, str(o)
    sizes = [
        int(ln.split("=")[-1].split()[1])  # (JOB, N, NNZ)
        for ln in o.out.splitlines()
        if "Entering DMUMPS" in ln and "N, NNZ" in ln
    ]
    assert any(n > 2 for n in sizes), f"MUMPS printed only for the pre-check's 2 x 2: {sizes}"


def test_the_options_a_run_reads_pass_the_probe(capfd):
    """The other side of 3: what PETSc does read must not be refused (today's behaviour)."""
    from runs.scene.petsc_command_line import check_command_line_options

    check_command_line_options(
        {"snes_rtol": "1e-9", "ksp_type": "gmres", "pc_type": "lu", "snes_max_it": "20"}, "fe"
    )
    capfd.readouterr()


# --- 4. sizes driven by input not bounded before work --------------------------------------


SIZE_CASES = {
    "a grid of 1e9 points": (
        "--grid",
        ["sweep", "cantilever_straight", "--grid", "loading.alpha=1:10:1000000000"],
    ),
    "a grid count of 1e23": (
        "--grid",
        ["sweep", "cantilever_straight", "--grid", "loading.alpha=1:10:" + "1" + "0" * 23],
    ),
    "two axes of 1e5 each (1e10 points)": (
        "--grid",
        [
            "sweep",
            "cantilever_straight",
            "--grid",
            "loading.alpha=1:10:100000",
            "--grid",
            "loading.omega_e=12:20:100000",
        ],
    ),
    "--scan 1e8": (
        "--scan",
        [
            "sweep",
            "cantilever_straight",
            "--bisect",
            "loading.alpha=1:10:0.1",
            "--scan",
            "100000000",
        ],
    ),
    "--fe-elements 1e7": (
        "--fe-elements",
        ["buckling", "cantilever_straight", "--fe-elements", "10000000"],
    ),
}
"""case -> (the flag to name, the command): each grew memory or never started."""


@pytest.mark.parametrize("case", list(SIZE_CASES))
def test_sizes_are_bounded_before_work(case, tmp_path):
    flag, args = SIZE_CASES[case]
    out = ["--out", "S.json" if args[0] == "buckling" else "S"]
    o = sp.gyrorod(*args, *out, cwd=tmp_path, timeout=20, memory=2 * GiB)
    sp.assert_refused(o, flag)
    assert not os.listdir(tmp_path), f"written before the refusal: {os.listdir(tmp_path)}"


def test_a_dense_preconditioner_on_a_large_mesh_is_refused_before_it_runs(tmp_path):
    """pc_type = svd (allowed in scene files) at 2000 elements grew ~200 MB/s."""
    (tmp_path / "big.toml").write_text(
        (sp.ROOT / "runs" / "scenes" / "cantilever_straight.toml").read_text()
        + '\n[solver.petsc]\npc_type = "svd"\n'
    )
    o = sp.gyrorod(
        "run",
        "big.toml",
        *sets(B[:2]),
        "--set",
        "discretization.elements=2000",
        "--set",
        "discretization.time_step=0.005",
        "--out",
        "D",
        "--quiet",
        cwd=tmp_path,
        timeout=60,
        memory=2 * GiB,
    )
    sp.assert_refused(o, "pc_type")
    assert not (tmp_path / "D.partial").exists()


# --- 5. npz arrays decompressed without a bound ---------------------------------------------


def test_a_decompression_bomb_as_checkpoint_is_refused_within_memory(interrupted, tmp_path):
    """A 4 MB checkpoint.npz holding a 4 GiB array: refused from its headers, not allocated."""
    d, part = partial_copy(interrupted, tmp_path)
    ck = part / "checkpoint.npz"
    real = sp.npz_arrays(ck)
    ck.unlink()
    sp.write_npz_bomb(ck, "solver.w", **{k: v for k, v in real.items() if k != "solver.w"})
    assert ck.stat().st_size < 8 * 2**20
    o = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp_path, timeout=60, memory=2 * GiB)
    sp.assert_refused(o, "checkpoint.npz")


def test_a_decompression_bomb_as_centreline_is_refused_by_render(finished, tmp_path):
    d = sp.copy_run(finished, tmp_path / "D")
    for p in ("rod.pvd", "frames", "open_in_paraview.py"):
        shutil.rmtree(d / p) if (d / p).is_dir() else (d / p).unlink()
    real = sp.npz_arrays(d / "centreline.npz")
    (d / "centreline.npz").unlink()
    sp.write_npz_bomb(d / "centreline.npz", "X", **{k: v for k, v in real.items() if k != "X"})
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=60, memory=2 * GiB)
    sp.assert_refused(o, "centreline.npz")


def test_a_decompression_bomb_as_centreline_is_refused_on_resume(interrupted, tmp_path):
    """An interrupted run whose frames are in centreline.npz (no centreline.part)."""
    d, part = partial_copy(interrupted, tmp_path)
    real = sp.npz_arrays(part / "centreline.npz")  # (an interrupted run's frames: closed)
    (part / "centreline.npz").unlink()
    sp.write_npz_bomb(part / "centreline.npz", "X", **{k: v for k, v in real.items() if k != "X"})
    o = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp_path, timeout=60, memory=2 * GiB)
    sp.assert_refused(o, "centreline")


# --- 6. run directories recognised by top-level names ----------------------------------------


def test_a_folder_that_only_looks_like_a_run_is_not_replaced(tmp_path):
    """Only top-level names were checked: frames/holiday.jpg, render/final_cut.mp4, gone."""
    from runs.run import run_scene
    from runs.scene import SceneError

    d = tmp_path / "D"
    (d / "frames").mkdir(parents=True)
    (d / "render").mkdir()
    (d / "frames" / "holiday.jpg").write_bytes(b"\xff\xd8 my holiday")
    (d / "render" / "final_cut.mp4").write_bytes(b"my film")
    (d / "scene.toml").write_text("# my notes on this beam, kept for years\n[geometry]\n")
    (d / "summary.json").write_text('{"mine": true}\n')
    before = sp.tree(tmp_path)
    with pytest.raises(SceneError, match="overwrite"):
        run_scene(sp.scene(*TINY), "fe", d, quiet=True)
    assert not sp.differences(before, sp.tree(tmp_path, skip=("D.lock",)))


def test_a_folder_named_like_the_replaced_run_is_not_deleted(finished, tmp_path):
    from runs.run import run_scene

    d = sp.copy_run(finished, tmp_path / "D")
    mine = tmp_path / ".D.replaced"
    mine.mkdir()
    (mine / "thesis.tex").write_text("chapter 3\n")
    run_scene(sp.scene(*TINY), "fe", d, quiet=True)
    assert (mine / "thesis.tex").exists(), "a folder gyrorod did not write was deleted"


def test_a_resume_after_frames_were_deleted_does_not_end_complete_with_missing_frames(
    interrupted, tmp_path
):
    from postprocess.vtu import read_pvd
    from runs.run import resume_run
    from runs.scene import SceneError

    d, part = partial_copy(interrupted, tmp_path)
    frames = sorted((part / "frames").iterdir())
    frames[1].unlink()
    try:
        resume_run(d, quiet=True)
    except SceneError:
        return  # refused: the run's files are not the ones it wrote
    missing = [str(p) for _, p in read_pvd(d) if not p.exists()]
    assert not missing, f"complete run whose rod.pvd lists missing frames: {missing}"


def test_render_refuses_a_pvd_that_lists_missing_frames(finished, tmp_path):
    """It silently showed other times instead."""
    d = sp.copy_run(finished, tmp_path / "D")
    (d / "frames" / "rod_000003.vtu").unlink()
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "rod_000003.vtu")


def test_sweep_out_empty_is_refused_and_writes_nothing_in_the_working_directory(tmp_path):
    before = sp.tree(tmp_path)
    o = sp.gyrorod(*sp.mol_sweep("--out", ""), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "--out")
    assert not sp.differences(before, sp.tree(tmp_path))


def test_sweep_out_into_a_folder_of_the_users_files_is_refused(tmp_path):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter3.tex").write_text("results go here\n")
    before = sp.tree(tmp_path)
    o = sp.gyrorod(*sp.mol_sweep("--out", "thesis"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "thesis")
    assert not sp.differences(before, sp.tree(tmp_path))


def test_an_edited_sweep_point_is_not_reported_as_computed(tmp_path):
    o = sp.gyrorod(*sp.mol_sweep("--out", "S"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    assert o.rc == 0, str(o)
    p = sorted((tmp_path / "S" / "points").glob("*.json"))[0]
    rec = sp.read_json(p)
    rec["result"]["Ym_final"] = -999.0
    p.write_text(__import__("json").dumps(rec))
    o = sp.gyrorod(*sp.mol_sweep("--out", "S"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_handled(o, codes=(0, 1, 2))
    assert "-999" not in (tmp_path / "S" / "sweep.csv").read_text(), "an edited record believed"


# --- 7. symlinks followed on write and read -------------------------------------------------


def test_resume_does_not_write_the_plot_through_a_planted_link(interrupted, tmp_path):
    from runs.run import resume_run
    from runs.scene import SceneError

    d, part = partial_copy(interrupted, tmp_path)
    victim = tmp_path / "victim.png"
    victim.write_bytes(b"the user's own picture")
    (part / "Ym.png").unlink(missing_ok=True)
    (part / "Ym.png").symlink_to(victim)
    try:
        resume_run(d, quiet=True)
    except (SceneError, OSError):
        pass
    assert victim.read_bytes() == b"the user's own picture", "Ym.png written through a link"


@pytest.mark.parametrize(
    "what",
    [
        "render/ a link to another folder",
        "the movie a link to a file",
    ],
)
def test_render_writes_nothing_through_links(what, finished, tmp_path):
    d = sp.copy_run(finished, tmp_path / "D")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("mine\n")
    if what.startswith("render/"):
        (d / "render").symlink_to(elsewhere)
    else:
        (d / "render").mkdir()
        (d / "render" / "rotating_tension.gif").symlink_to(elsewhere / "keep.txt")
    before = sp.tree(elsewhere)
    o = sp.gyrorod(
        "render",
        "D",
        "--out",
        "D/render/rotating_tension.gif",
        "--every",
        "50",
        "--size",
        "160x120",
        "--snapshot",
        "none",
        "--quiet",
        cwd=tmp_path,
        timeout=PYTEST_TIMEOUT,
    )
    sp.assert_handled(o, codes=(0, 2), lines=1)
    assert not sp.differences(before, sp.tree(elsewhere)), "render wrote through a link"


def test_render_does_not_read_a_frame_through_a_link(finished, tmp_path):
    d = sp.copy_run(finished, tmp_path / "D")
    outside = tmp_path / "outside.vtu"
    shutil.copy(d / "frames" / "rod_000002.vtu", outside)
    (d / "frames" / "rod_000002.vtu").unlink()
    (d / "frames" / "rod_000002.vtu").symlink_to(outside)
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "rod_000002.vtu")


# --- 8. numbers without magnitude or digit limits ------------------------------------------


NUMBER_CASES = {
    "an integer of 400 digits": ["geometry.length=1" + "0" * 400],
    "an integer of 5000 digits": ["geometry.length=" + "1" * 5000],
    "elements of 5000 digits": ["discretization.elements=" + "1" * 5000],
    "interval 1e-308, frames every 1e308 s": [
        "output.interval=1e-308",
        "output.frame_interval=1e308",
    ],
}


@pytest.mark.parametrize("case", list(NUMBER_CASES))
def test_extreme_numbers_are_refused_naming_the_key(case, tmp_path):
    overrides = NUMBER_CASES[case]
    o = sp.gyrorod("run", "cantilever_straight", *sets(overrides), cwd=tmp_path, timeout=30)
    sp.assert_refused(o, overrides[0].split("=")[0])


def test_a_5000_digit_integer_in_a_scene_file_is_refused(tmp_path):
    (tmp_path / "s.toml").write_text("[discretization]\nelements = " + "7" * 5000 + "\n")
    o = sp.gyrorod("run", "s.toml", cwd=tmp_path, timeout=30)
    sp.assert_refused(o, "discretization.elements")


def test_an_absurd_natural_curvature_is_refused_by_buckling(tmp_path):
    """kappa0 = 1e308 1/m printed "alpha = inf" and exited 0."""
    o = sp.gyrorod(
        "buckling",
        "cantilever_straight",
        "--set",
        "geometry.natural_curvature=1e308",
        cwd=tmp_path,
        timeout=PYTEST_TIMEOUT,
    )
    sp.assert_refused(o, "geometry.natural_curvature")


def test_a_snapshot_beyond_the_run_is_refused_or_drawn_at_the_end(finished, tmp_path):
    """--snapshot 1e17 drew t = 0 (|t - 1e17| is the same for every frame in floating point)."""
    d = sp.copy_run(finished, tmp_path / "D")
    o = sp.gyrorod(
        "render", "D", "--no-movie", "--snapshot", "1e17", cwd=tmp_path, timeout=PYTEST_TIMEOUT
    )
    sp.assert_handled(o, codes=(0, 2), lines=1)
    if o.rc == 2:
        sp.assert_refused(o, "--snapshot")
    else:
        end = sp.read_json(d / "summary.json")["t_end"]
        assert f"t{end:.3f}s" in o.out, f"not the end frame (t = {end}): {o.out}"


# --- 9. JSON parsed with unbounded recursion ---------------------------------------------------


def test_resume_refuses_a_deeply_nested_summary(interrupted, tmp_path):
    d, part = partial_copy(interrupted, tmp_path)
    (part / "summary.json").write_text(sp.deep_json())
    o = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "summary.json")


def test_render_handles_a_deeply_nested_summary(finished, tmp_path):
    d = sp.copy_run(finished, tmp_path / "D")
    (d / "summary.json").write_text(sp.deep_json())
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_handled(o, codes=(0, 2), lines=1)


def test_resume_refuses_a_checkpoint_with_deeply_nested_strings(interrupted, tmp_path):
    """The digest recomputed (anyone can): the strings inside must still be parsed safely."""
    d, part = partial_copy(interrupted, tmp_path)
    sp.edit_checkpoint(part / "checkpoint.npz", run__stats=sp.deep_json())
    o = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "checkpoint.npz")


def test_a_sweep_handles_a_deeply_nested_point_record(tmp_path):
    o = sp.gyrorod(*sp.mol_sweep("--out", "S"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    assert o.rc == 0, str(o)
    p = sorted((tmp_path / "S" / "points").glob("*.json"))[0]
    p.write_text(sp.deep_json())
    o = sp.gyrorod(*sp.mol_sweep("--out", "S"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_handled(o, codes=(0, 1, 2), lines=1)


# --- 10. API objects not revalidated ------------------------------------------------------


def _refused_by_the_api(call, *names):
    from runs.scene import SceneError

    try:
        call()
    except SceneError as exc:
        text = str(exc)
        assert "\n" not in text, text
        for n in names:
            assert n in text, f"{text!r} does not name {n!r}"
        return
    except Exception as exc:  # noqa: BLE001 - the finding
        pytest.fail(f"{type(exc).__name__}: {exc} (not a SceneError)")
    pytest.fail("accepted")


@pytest.mark.parametrize(
    "tree",
    [
        pytest.param({1: {}}, id="a section"),
        pytest.param({"geometry": {1: 2}}, id="a key"),
        pytest.param({"solver": {"petsc": {1: 2}}}, id="a PETSc option (already refused)"),
    ],
)
def test_scene_from_dict_refuses_keys_that_are_not_strings(tree):
    from runs.scene import scene_from_dict

    _refused_by_the_api(lambda: scene_from_dict(tree))


REPLACED = {
    "a negative Young's modulus": ("material", "youngs_modulus", -1.0),
    "a negative length": ("geometry", "length", -0.04),
    "elements 0": ("discretization", "elements", 0),
    "NaN time step": ("discretization", "time_step", float("nan")),  # (refused today)
}


@pytest.mark.parametrize(
    "case",
    list(REPLACED),
)
def test_run_scene_validates_a_scene_edited_with_dataclasses_replace(case):
    from runs.run import run_scene

    sec, key, value = REPLACED[case]
    sc = sp.scene(*TINY)
    bad = dataclasses.replace(sc, **{sec: dataclasses.replace(getattr(sc, sec), **{key: value})})
    _refused_by_the_api(lambda: run_scene(bad, "fe", None, quiet=True), f"{sec}.{key}")


def _const(v):
    return lambda t: v + 0.0 * np.asarray(t, float)


WITH_PROGRAM = {
    "duration=1e308": dict(omega=_const(10.0), domega=_const(0.0), duration=1e308),
    "duration=True": dict(omega=_const(10.0), domega=_const(0.0), duration=True),
    "complex omega": dict(
        omega=lambda t: (10.0 + 1.0j) + 0.0 * np.asarray(t), domega=_const(0.0), duration=1.0
    ),
    "a kink without breakpoints": dict(
        omega=lambda t: np.where(np.asarray(t) < 0.5, 10.0 * np.asarray(t), 5.0),
        domega=lambda t: np.where(np.asarray(t) < 0.5, 10.0, 0.0),
        duration=1.0,
    ),
    "a breakpoint past the end": dict(
        omega=_const(10.0), domega=_const(0.0), duration=1.0, breakpoints=[5.0]
    ),
    "a NaN breakpoint": dict(
        omega=_const(10.0), domega=_const(0.0), duration=1.0, breakpoints=[float("nan")]
    ),
    "1e5 breakpoints": dict(
        omega=_const(10.0),
        domega=_const(0.0),
        duration=1.0,
        breakpoints=list(np.linspace(0.1, 0.9, 100_000)),
    ),
    "Omega = 1e200": dict(omega=_const(1e200), domega=_const(0.0), duration=1.0),
    "Omega = 1e7 (C above the scene files' limit)": dict(
        omega=_const(1e7), domega=_const(0.0), duration=1.0
    ),
}


@pytest.mark.parametrize("case", list(WITH_PROGRAM))
def test_with_program_refuses_what_a_scene_file_would(case):
    import warnings

    sc = sp.scene(*TINY)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (a ComplexWarning is not a refusal)
        _refused_by_the_api(lambda: sc.with_program(**WITH_PROGRAM[case]))


def test_a_nan_curvature_callable_is_refused_quickly(tmp_path):
    """It sat in nested quadrature."""
    o = sp.python(
        """
        import numpy as np
        from runs.scene import SceneError, SCENES_DIR, load_scene
        import dataclasses, sys
        sc = load_scene(SCENES_DIR / "cantilever_straight.toml", sys.argv[1:])
        g = dataclasses.replace(sc.geometry, natural_curvature=lambda s: np.nan * np.asarray(s))
        try:
            from runs.run import run_scene
            run_scene(dataclasses.replace(sc, geometry=g), "fe", None, quiet=True)
        except SceneError as exc:
            print("refused:", exc)
            raise SystemExit(2)
        """,
        *TINY,
        cwd=tmp_path,
        timeout=15,
    )
    assert o.rc == 2 and "natural_curvature" in o.out, str(o)


# --- 11. restored checkpoint not checked for sense ------------------------------------------


CRAFTED_STEPS = {
    "a zero step (ZeroDivisionError)": {"solver__alg_h": 0.0},
    "a negative step index (resumed to another answer)": {"solver__loop_i": -3},
    "a negative time": {"solver__T_step": -0.2},
}


@pytest.mark.parametrize("case", list(CRAFTED_STEPS))
def test_a_crafted_checkpoint_with_a_digest_is_checked_for_sense(case, interrupted, tmp_path):
    d, part = partial_copy(interrupted, tmp_path)
    sp.edit_checkpoint(part / "checkpoint.npz", **CRAFTED_STEPS[case])
    o = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "checkpoint")


# --- 12. not converged, reported met ----------------------------------------------------


def test_a_curvature_the_rod_cannot_have_is_refused():
    """kappa0 = 1e6 1/m: a radius of 1 um on a 1.85 mm thick rod (6366 turns in 40 mm)."""
    from runs.scene import SceneError

    with pytest.raises(SceneError, match="natural_curvature"):
        sp.scene("geometry.natural_curvature=1e6")


@pytest.mark.slow
def test_a_run_that_is_not_converged_is_never_reported_met(tmp_path):
    """It reported max |dYm| = 9.1e-05 (target 0.001: met); 8, 64, 256 elements disagree by 7e-3."""
    o = sp.gyrorod(
        "run",
        "cantilever_straight",
        "--set",
        "geometry.natural_curvature=1e6",
        "--set",
        "loading.hold_time=0.2",
        "--out",
        "D",
        "--quiet",
        cwd=tmp_path,
        timeout=600,
    )
    sp.assert_handled(o, codes=(0, 2, 3), lines=2)
    if o.rc == 0:
        acc = sp.read_json(tmp_path / "D" / "summary.json")["accuracy"]
        assert acc["met"] is not True, f"reported met: {acc['estimated_error']}"


COIL = [
    "geometry.thickness=0.00015",
    "geometry.natural_curvature=5000",  # (|kappa0| h = 0.75: legal; 31.8 turns in 40 mm)
    "loading.hold_time=0.2",
    "discretization.time_step=0.005",
    "output.fields=['timeseries']",
]
"""A legal coil: at 64 elements its estimate said 1.5e-4 against a true 4.0e-4 (256 elements)
and 48 elements' said 1.7e-5 against 7.4e-5 (the N / 2 companion, at a turn per element or
less, does not resolve it)."""


def test_an_unresolved_coil_is_never_reported_met(tmp_path):
    """Its estimate is out of its asymptotic range: the target is not met, and says why."""
    o = sp.gyrorod("run", "cantilever_straight", *sets([*COIL, "discretization.elements=64"]),
                   "--out", "D", "--quiet", cwd=tmp_path, timeout=120)  # fmt: skip
    sp.assert_handled(o, codes=(0,))
    s = sp.read_json(tmp_path / "D" / "summary.json")
    assert s["accuracy"]["met"] is False
    assert s["estimate"]["space_in_range"] is False
    assert s["estimate"]["coarsest_elements"] == 32
    assert "short of the natural curvature" in o.out


def test_accuracy_on_demand_resolves_the_coil_first(tmp_path):
    """Left auto, the mesh has at least two elements per turn in the N / 2 companion."""
    from runs.scene.choice import curvature_elements, initial_choice, natural_turns

    scene = sp.scene(*[c for c in COIL if "time_step" not in c])
    turns = natural_turns(scene)
    assert turns == pytest.approx(5000 * 0.04 / (2 * np.pi), rel=1e-6)
    chosen = initial_choice(scene, "fe").discretization.elements
    assert chosen >= curvature_elements(scene) >= 4 * turns


# --- 13. auto keys used as numbers -----------------------------------------------------------


def test_branch_runs_on_a_shipped_scene_with_auto_elements(tmp_path):
    """The README's own command ended in TypeError: int(None)."""
    o = sp.gyrorod(
        "branch",
        "cantilever_straight",
        "--param",
        "C",
        "--to",
        "9",
        "--out",
        "br",
        cwd=tmp_path,
        timeout=180,
    )
    sp.assert_handled(o, codes=(0,), lines=2)


CONVERGENCE = {
    "--elements without --dt": ["--elements", "4,8"],
    "--dt without --elements": ["--dt", "0.01,0.005"],
    "MoL --elements": ["--solver", "mol", "--elements", "6,12"],
}


@pytest.mark.parametrize("case", list(CONVERGENCE))
def test_convergence_takes_the_shipped_scenes_auto_keys(case, tmp_path):
    """Refused with a message about a key the user never set (time_step: 'None' is a string)."""
    short = [
        "loading.kind='constant'",
        "loading.duration=0.1",
        "discretization.error_estimate=false",
    ]
    o = sp.gyrorod(
        "convergence",
        "cantilever_straight",
        *CONVERGENCE[case],
        *sets(short),
        "--out",
        "cv",
        cwd=tmp_path,
        timeout=180,
    )
    assert "'None'" not in o.err, str(o)
    sp.assert_handled(o, codes=(0, 2), lines=1)


def test_a_convergence_study_of_a_quantity_the_solver_has_not_is_refused(tmp_path):
    """The MoL has no clamp force: --quantity N ended in a ValueError traceback."""
    o = sp.gyrorod(
        "convergence",
        "cantilever_straight",
        "--solver",
        "mol",
        "--elements",
        "6,12",
        "--quantity",
        "N",
        *sets(
            ["loading.kind='constant'", "loading.duration=0.1", "discretization.time_step=0.005"]
        ),
        "--out",
        "cv",
        cwd=tmp_path,
        timeout=180,
    )
    sp.assert_refused(o, "--quantity")


# --- 14. numpy views of a growing array ---------------------------------------------------


@pytest.mark.parametrize("solver", ["fe", "mol"])
def test_a_checkpoint_without_timeseries_runs(solver, tmp_path):
    """``output.fields=['checkpoint']``: BufferError at the second checkpoint, a resumable
    .partial left that blocks the next run."""
    from runs.run import run_scene

    d = tmp_path / "D"
    short = [*TINY, "output.fields=['checkpoint']"] + (
        ["discretization.elements=6"] if solver == "mol" else []
    )
    res = run_scene(sp.scene(*short), solver, d, quiet=True)
    assert res.summary["complete"] is True


def test_a_checkpoint_only_run_resumes(tmp_path):
    from runs.run import resume_run

    d = tmp_path / "D"
    sp.interrupted_run(d, [*B, "output.fields=['checkpoint']"], k_stop=30)
    assert resume_run(d, quiet=True).summary["complete"] is True


# --- 15. unbounded iterations after the steps; a blocking open ----------------------------


def test_buckling_of_a_rod_tapering_to_nothing_ends(tmp_path):
    """Thickness 1e-120 m at the free end: the shooting (NaN, RK45 looping) never ended."""
    o = sp.gyrorod(
        "buckling",
        "cantilever_straight",
        "--set",
        "geometry.thickness={inner=1e-120,outer=0.00185}",
        cwd=tmp_path,
        timeout=20,
    )
    sp.assert_handled(o, codes=(0, 2, 3), lines=1)


@pytest.mark.slow
@pytest.mark.parametrize("inner", ["1e-120", "1e-308"])
def test_a_run_of_a_rod_tapering_to_nothing_ends(inner, tmp_path):
    """It finished its steps, then hung in the onset summary's shooting."""
    o = sp.gyrorod(
        *run_args("--set", f"geometry.thickness={{inner={inner},outer=0.00185}}"),
        cwd=tmp_path,
        timeout=120,
    )
    sp.assert_handled(o, codes=(0, 2, 3), lines=2)


def test_a_fifo_as_scene_file_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "scene.toml")
    o = sp.gyrorod("run", "scene.toml", cwd=tmp_path, timeout=8)
    sp.assert_refused(o, "scene.toml")


def test_render_does_not_block_on_a_fifo_scene(finished, tmp_path):
    """Found by the fuzz: render read scene.toml with read_text (blocks on a FIFO)."""
    d = sp.copy_run(finished, tmp_path / "D")
    (d / "scene.toml").unlink()
    os.mkfifo(d / "scene.toml")
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=15)
    sp.assert_refused(o, "scene.toml")


def test_a_sweep_does_not_block_on_a_fifo_point_record(tmp_path):
    """Found by the fuzz: PointStore.get read the record with read_text (blocks on a FIFO)."""
    o = sp.gyrorod(*sp.mol_sweep("--out", "S"), cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    assert o.rc == 0, str(o)
    p = sorted((tmp_path / "S" / "points").glob("*.json"))[0]
    p.unlink()
    os.mkfifo(p)
    o = sp.gyrorod(*sp.mol_sweep("--out", "S"), cwd=tmp_path, timeout=20)
    sp.assert_handled(o, codes=(0, 1, 2), lines=1)


# --- 16. signals outside the step loop -------------------------------------------------------


def _wait_for(pred, timeout: float) -> bool:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_the_command_s_signal_handler_comes_before_the_heavy_imports(tmp_path):
    """``gyrorod`` installs its SIGTERM handler once ``runs.cli`` is imported; that import
    must stay light (numpy and the scene model took ~0.35 s, over 0.5 s on a slow machine,
    and a SIGTERM then killed the command by signal: -15)."""
    code = "import sys, runs.cli; print(sorted({'numpy', 'runs.scene'} & set(sys.modules)))"
    o = sp.python(code, cwd=tmp_path)
    assert o.rc == 0 and o.out.strip() == "[]", o


def test_sigterm_at_start_up_exits_130(tmp_path):
    p = sp.start(*run_args(), cwd=tmp_path)
    time.sleep(0.5)  # (imports: the scene is not yet read)
    p.send_signal(signal.SIGTERM)
    o = sp.finish(p, 60)
    sp.assert_handled(o, codes=(130,), lines=2)


def test_sigterm_during_the_companions_exits_130(tmp_path):
    """The estimate's companion runs: it promoted the run with exit 0."""
    with_estimate = [x for x in B if "error_estimate" not in x]
    args = ["run", "cantilever_straight", *sets(with_estimate), "--out", "D", "--quiet"]
    p = sp.start(*args, cwd=tmp_path)
    part = tmp_path / "D.partial"
    # centreline.npz is written when the steps are done, right before the companions start
    assert _wait_for(lambda: (part / "centreline.npz").exists(), 120), "never finished its steps"
    p.send_signal(signal.SIGTERM)
    o = sp.finish(p, 120)
    sp.assert_handled(o, codes=(130,), lines=2)


def test_sigterm_after_the_summary_is_not_death_by_signal(tmp_path):
    """The report line is printed after the handlers are restored: -15."""
    o = sp.python(
        """
        import os, signal, sys
        from runs import cli
        from runs.cli import run

        real = run.report_line

        def report_then_sigterm(s):
            os.kill(os.getpid(), signal.SIGTERM)  # as a kill at that moment
            return real(s)

        run.report_line = report_then_sigterm
        sys.exit(cli.main(sys.argv[1:]))
        """,
        *run_args(),  # (--quiet hides the progress lines; the report line is still printed)
        cwd=tmp_path,
        timeout=120,
    )
    sp.assert_handled(o, codes=(0, 130))


def test_two_sigterms_in_the_onset_summary_stop_the_run(tmp_path):
    """It ignored both while it hung in the shooting of a rod tapering to 1e-120 m.

    That taper is now refused before its steps, and the shooting is bounded; the hang is
    injected here (the onset summary signals itself twice, then blocks) so that any slow
    computation after the steps stays stoppable.
    """
    o = sp.python(
        """
        import os, signal, sys, time
        from runs import cli
        from runs.run import summary

        def hung_onset(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.2)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(60.0)  # (a hang: only the second signal ends it)

        summary.onset_summary = hung_onset
        sys.exit(cli.main(sys.argv[1:]))
        """,
        *run_args("--set", "loading.alpha=20"),
        cwd=tmp_path,
        timeout=40,
    )
    sp.assert_handled(o, codes=(130,), lines=2)
    assert o.wall < 30.0, f"the second signal did not end the hang ({o.wall:.0f} s)"
    done = [d for d in (tmp_path / "D", tmp_path / "D.partial") if (d / "summary.json").exists()]
    s = sp.read_json(done[0] / "summary.json")
    assert s["onset_interrupted"] is True and s["C_star"] is None


def test_ctrl_c_during_render_is_one_line_and_leaves_no_truncated_movie(finished, tmp_path):
    sp.copy_run(finished, tmp_path / "D")
    p = sp.start("render", "D", "--out", "movie.gif", "--size", "320x240", "--quiet", cwd=tmp_path)
    # (VTK set up, frames being written: the movie's temporary file exists)
    assert _wait_for(lambda: any(tmp_path.glob(".movie.tmp-*")), 60), "never started the movie"
    p.send_signal(signal.SIGINT)
    o = sp.finish(p, 60)
    sp.assert_handled(o, codes=(130,), lines=1)
    assert not (tmp_path / "movie.gif").exists(), "a truncated GIF under the requested name"


# --- 17. the wrong key blamed ----------------------------------------------------------------


@pytest.mark.parametrize(
    "override, key",
    [
        ("geometry.length=40", "geometry.length"),
        ("discretization.accuracy=1e-300", "discretization.accuracy"),
    ],
)
def test_the_key_the_user_gave_is_named(override, key, tmp_path):
    o = sp.gyrorod("run", "cantilever_straight", "--set", override, cwd=tmp_path, timeout=30)
    sp.assert_refused(o, key)


# --- 18. user text echoed raw; scene names ---------------------------------------------------


def test_a_huge_value_is_not_echoed_whole(tmp_path):
    (tmp_path / "s.toml").write_text('[geometry]\nlength = "' + "x" * 7_000_000 + '"\n')
    o = sp.gyrorod("run", "s.toml", cwd=tmp_path, timeout=30)
    sp.assert_refused(o, "geometry.length")


def test_a_newline_in_a_key_is_not_echoed_raw(tmp_path):
    (tmp_path / "s.toml").write_text('[solver.petsc]\n"snes\\nrtol" = 1\n')
    o = sp.gyrorod("run", "s.toml", cwd=tmp_path, timeout=30)
    sp.assert_refused(o, "solver.petsc")


def test_a_misspelled_scene_name_gets_a_suggestion(tmp_path):
    o = sp.gyrorod("run", "cantilever_straigh", cwd=tmp_path, timeout=30)
    sp.assert_refused(o, "cantilever_straight", "gyrorod scenes")


def test_an_unknown_key_with_a_newline_is_shown_on_one_line(tmp_path):
    """(Already right for section keys: the display form the other messages need.)"""
    o = sp.gyrorod("run", "cantilever_straight", "--set", "geometry.len\ngth=1", cwd=tmp_path)
    sp.assert_refused(o, "did you mean 'length'")


# --- 19. warnings leaking to stderr --------------------------------------------------------


def test_render_prints_nothing_but_its_result(finished, tmp_path):
    """VTK's "bad X server connection" line reached stderr."""
    sp.copy_run(finished, tmp_path / "D")
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    assert o.rc == 0 and not o.err.strip(), str(o)


# --- 20. exit codes ------------------------------------------------------------------------


def test_a_missing_timeseries_on_resume_is_bad_input(interrupted, tmp_path):
    """It exited 4 (cannot write); the run directory is damaged: 2."""
    d, part = partial_copy(interrupted, tmp_path)
    (part / "timeseries.csv").unlink()
    o = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, "timeseries.csv")


def test_workers_are_not_more_than_the_cores(tmp_path):
    o = sp.gyrorod(*sp.mol_sweep("--workers", "64", "--out", "S"), cwd=tmp_path, timeout=120)
    if o.rc == 2:
        sp.assert_refused(o, "--workers")
        return
    assert o.rc == 0, str(o)
    used = sp.read_json(tmp_path / "S" / "sweep.json")["workers"]
    assert used <= (os.cpu_count() or 1), f"{used} workers on {os.cpu_count()} cores"


# --- 21. render's reader does not guard its reads (found by the fuzz) ------------------------


RENDER_DAMAGE = {
    "timeseries.csv random bytes": ("timeseries.csv", lambda b: os.urandom(3000)),
    "timeseries.csv cut short": ("timeseries.csv", lambda b: b[:500]),
    "scene.toml not UTF-8": ("scene.toml", lambda b: b"\xff\xfe" + b),
    "summary.json not UTF-8": ("summary.json", lambda b: b"\xf2" + b),
}


@pytest.mark.parametrize("case", list(RENDER_DAMAGE))
def test_render_refuses_a_damaged_run_file_in_one_line(case, finished, tmp_path):
    """ValueError (genfromtxt) and UnicodeDecodeError (read_text) tracebacks."""
    name, damage = RENDER_DAMAGE[case]
    d = sp.copy_run(finished, tmp_path / "D")
    (d / name).write_bytes(damage((d / name).read_bytes()))
    o = sp.gyrorod("render", "D", "--no-movie", "--quiet", cwd=tmp_path, timeout=PYTEST_TIMEOUT)
    sp.assert_refused(o, name)
