"""The mechanisms proposed for issue 25's causes, shown to work before they are wired in.

Each prototype module (``fem.petsc_init``, ``runs.petsc_probe``, ``postprocess.safe_npz``,
``postprocess.safe_parse``, ``runs.manifest``, ``runs.restore_check``) is tried here on the
very inputs of ``tests/test_hardening_round2.py``, with a control showing that the test can
fail (the same input through today's path does the harm).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import support_probe as sp

# --- fem.petsc_init: PETSc started without options files or environment ------------------------

PETSC_SCRIPT = """
import sys
mode, monitor = sys.argv[1], sys.argv[2]
if mode == "start":
    from fem.petsc_init import start_petsc
    PETSc = start_petsc()
else:
    import dolfinx_solver  # noqa: F401
    from petsc4py import PETSc
opts = PETSc.Options()
# a SNES under the solver's prefix, as fem.discretization.configure_snes makes it
A = PETSc.Mat().createAIJ([2, 2], nnz=1, comm=PETSc.COMM_SELF)
A.setValue(0, 0, 2.0); A.setValue(1, 1, 3.0); A.assemble()
b, x, r = A.createVecLeft(), A.createVecRight(), A.createVecLeft()
b.set(1.0)
def F(s, x, f):
    A.mult(x, f); f.axpy(-1.0, b)
snes = PETSc.SNES().create(PETSc.COMM_SELF)
snes.setOptionsPrefix("rod_")
snes.setFunction(F, r); snes.setJacobian(lambda *a: None, A, A)
snes.setFromOptions(); snes.solve(None, x)
print(sorted(opts.getAll()))
"""


@pytest.fixture(scope="module")
def petsc_sources(tmp_path_factory):
    """A folder holding every options source PETSc reads, each setting a monitor to a file."""
    d = tmp_path_factory.mktemp("petscrc")
    (d / "home").mkdir()
    files = {name: d / f"{name}.txt" for name in ("dot", "plain", "home", "env")}
    (d / ".petscrc").write_text(f"-rod_snes_monitor ascii:{files['dot']}\n-from_dot 1\n")
    (d / "petscrc").write_text(f"-rod_ksp_monitor ascii:{files['plain']}\n-from_plain 1\n")
    (d / "home" / ".petscrc").write_text(
        f"-rod_snes_converged_reason ascii:{files['home']}\n-from_home 1\n"
    )
    env = sp.environment(
        d / "home",
        PETSC_OPTIONS=f"-rod_ksp_converged_reason ascii:{files['env']} -from_env 1",
    )
    return d, files, env


def test_a_bare_petsc_import_reads_every_source(petsc_sources):
    """The control: today's ``from petsc4py import PETSc`` reads all four."""
    d, files, env = petsc_sources
    for f in files.values():
        f.unlink(missing_ok=True)
    o = sp.python(PETSC_SCRIPT, "bare", "-", cwd=d, env=env, timeout=60)
    assert o.rc == 0, str(o)
    for name in ("from_dot", "from_plain", "from_home", "from_env"):
        assert name in o.out, o.out
    assert all(f.exists() for f in files.values()), {k: f.exists() for k, f in files.items()}


def test_start_petsc_reads_none_of_them(petsc_sources):
    d, files, env = petsc_sources
    for f in files.values():
        f.unlink(missing_ok=True)
    o = sp.python(PETSC_SCRIPT, "start", "-", cwd=d, env=env, timeout=60)
    assert o.rc == 0, str(o)
    assert o.out.strip() == "['skip_petscrc']", o.out
    assert not any(f.exists() for f in files.values()), {k: f.exists() for k, f in files.items()}


def test_start_petsc_refuses_to_pretend_after_a_bare_import(tmp_path):
    o = sp.python(
        """
        import dolfinx_solver
        from petsc4py import PETSc
        from fem.petsc_init import PETScStartError, start_petsc
        try:
            start_petsc()
        except PETScStartError as exc:
            print("refused:", exc)
        """,
        cwd=tmp_path,
        timeout=60,
    )
    assert o.rc == 0 and "refused:" in o.out, str(o)


def test_start_petsc_keeps_the_command_line_options(tmp_path):
    """What gyrorod sets itself (configure_snes) still reaches PETSc."""
    o = sp.python(
        """
        from fem.petsc_init import start_petsc
        PETSc = start_petsc()
        opts = PETSc.Options()
        opts["rod_snes_rtol"] = "1e-9"
        snes = PETSc.SNES().create(PETSc.COMM_SELF)
        snes.setOptionsPrefix("rod_")
        snes.setFromOptions()
        print(snes.getTolerances()[0])
        """,
        cwd=tmp_path,
        timeout=60,
    )
    assert o.rc == 0 and float(o.out.split()[-1]) == 1e-9, str(o)


# --- runs.petsc_probe: unused options, Python types ----------------------------------------------


def test_unused_options_finds_a_misspelling_and_nothing_else():
    from fem.discretization import DEFAULT_PETSC_OPTIONS
    from runs.petsc_probe import unused_options

    base = DEFAULT_PETSC_OPTIONS
    assert unused_options({"snes_rtoll": "1e-9"}, base) == ["snes_rtoll"]
    used = {
        "snes_rtol": "1e-9",
        "snes_monitor": "",
        "snes_view": "",
        "snes_converged_reason": "",
        "ksp_view": "",
        "ksp_monitor": "",
        "snes_linesearch_monitor": "",
        "snes_max_it": "20",
        "pc_factor_shift_type": "nonzero",
    }
    assert unused_options(used, base) == []
    # MUMPS controls are read only when MUMPS factors (not with the default LU)
    mumps = {"pc_factor_mat_solver_type": "mumps", "mat_mumps_icntl_14": "50"}
    assert unused_options(mumps, base) == []
    assert unused_options({"mat_mumps_icntl_14": "50"}, base) == ["mat_mumps_icntl_14"]


def test_check_used_names_the_option_and_suggests_the_right_one():
    from fem.discretization import DEFAULT_PETSC_OPTIONS
    from runs.petsc_probe import check_used
    from runs.scene import SceneError

    with pytest.raises(SceneError, match=r"-rod_snes_rtoll: .*did you mean -rod_snes_rtol\?"):
        check_used({"snes_rtoll": "1e-9"}, DEFAULT_PETSC_OPTIONS)


def test_a_python_type_is_checked_without_being_called(tmp_path, monkeypatch):
    import tempfile

    from runs.petsc_probe import check_python_types
    from runs.scene import SceneError

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(SceneError, match="pc_python_type tempfile.mkdtemp: is a function"):
        check_python_types({"pc_type": "python", "pc_python_type": "tempfile.mkdtemp"})
    assert not os.listdir(tmp_path), "mkdtemp was called"
    with pytest.raises(SceneError, match="cannot find it"):
        check_python_types({"pc_type": "python", "pc_python_type": "no_such_module.PC"})
    rest = check_python_types({"pc_type": "python", "pc_python_type": "fractions.Fraction"})
    assert rest == {}  # (the probe runs without the Python context)


# --- postprocess.safe_npz: bounded npz loading -------------------------------------------------


def test_a_4_gib_bomb_is_refused_from_its_headers(tmp_path):
    """In a process limited to 2 GiB: refused before allocating, in milliseconds."""
    sp.write_npz_bomb(tmp_path / "bomb.npz", "X", S=np.arange(3.0))
    assert (tmp_path / "bomb.npz").stat().st_size < 8 * 2**20
    o = sp.python(
        """
        import time
        from postprocess.safe_npz import NpzTooLargeError, load_npz
        t0 = time.perf_counter()
        try:
            load_npz("bomb.npz", 64 * 2**20)
        except NpzTooLargeError as exc:
            print(f"refused in {time.perf_counter() - t0:.3f} s:", exc)
        """,
        cwd=tmp_path,
        timeout=60,
        memory=2 * sp.GiB,
    )
    assert o.rc == 0 and "refused in" in o.out and "4096 MiB" in o.out, str(o)


def test_the_bomb_is_a_valid_npz_that_numpy_loads_whole(tmp_path):
    """The control, at 128 MiB: numpy allocates the whole array from the header."""
    sp.write_npz_bomb(tmp_path / "b.npz", "X", mib=128, S=np.arange(3.0))
    with np.load(tmp_path / "b.npz") as f:
        assert f["X"].shape == (128 * 2**20 // 8,) and not f["X"].any()


def test_safe_npz_reads_what_a_run_writes(tmp_path):
    from postprocess.io import DamagedFileError
    from postprocess.safe_npz import load_npz

    np.savez_compressed(
        tmp_path / "ok.npz", S=np.linspace(0, 1, 5), X=np.ones((3, 5)), s=np.asarray("fe")
    )
    a = load_npz(tmp_path / "ok.npz", 1e6, shapes={"X": lambda m: (3, m["S"].shape[0])})
    assert a["X"].shape == (3, 5) and str(a["s"]) == "fe"
    with pytest.raises(DamagedFileError, match="expected"):
        load_npz(tmp_path / "ok.npz", 1e6, shapes={"X": lambda m: (4, 5)})
    np.savez(tmp_path / "obj.npz", a=np.array([{1: 2}], dtype=object))
    with pytest.raises(DamagedFileError, match="dtype object"):
        load_npz(tmp_path / "obj.npz", 1e6)
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(DamagedFileError, match="not a readable"):
        load_npz(tmp_path / "junk.npz", 1e6)


def test_safe_npz_reads_a_real_checkpoint(tmp_path):
    part = sp.interrupted_run(
        tmp_path / "D", sp.TINY + ("output.fields=['timeseries','checkpoint']",), k_stop=3
    )
    from postprocess.safe_npz import load_npz

    got = load_npz(part / "checkpoint.npz", 2**20)
    want = sp.npz_arrays(part / "checkpoint.npz")
    assert sorted(got) == sorted(want)
    same = [got[k].dtype == want[k].dtype and got[k].tobytes() == want[k].tobytes() for k in want]
    assert all(same)  # (bit for bit: NaN entries too)


# --- postprocess.safe_parse ------------------------------------------------------------------


def test_safe_parse_turns_every_parser_failure_into_one_value_error():
    from postprocess.safe_parse import ParseError, finite_float, loads_json, loads_toml

    with pytest.raises(ParseError, match="too long"):
        loads_toml("v = " + "1" * 5000, "--set")
    with pytest.raises(ParseError, match="nested too deeply"):
        loads_json(sp.deep_json(), "summary.json")
    with pytest.raises(ParseError, match="not JSON"):
        loads_json("{", "summary.json")
    assert loads_toml("v = " + "1" + "0" * 400, "x")["v"] == 10**400  # (parses: then bounded)
    assert finite_float(10**400) is None and finite_float(True) is None
    assert finite_float(float("inf")) is None and finite_float(3) == 3.0


# --- runs.manifest -----------------------------------------------------------------------------


def test_a_manifest_tells_the_users_files_from_the_runs(tmp_path):
    from runs import manifest

    d = sp.finished_run(tmp_path / "D", sp.TINY + ("output.fields=['timeseries','vtu']",))
    manifest.write(d)
    assert manifest.verify(d) == []
    (d / "frames" / "holiday.jpg").write_bytes(b"mine")
    assert manifest.verify(d) == ["frames/holiday.jpg not written by gyrorod"]
    (d / "frames" / "holiday.jpg").unlink()
    with open(d / "scene.toml", "a") as f:
        f.write("# my notes\n")
    assert manifest.verify(d) == ["scene.toml changed since gyrorod wrote it"]
    shutil.rmtree(d)
    d.mkdir()
    (d / "summary.json").write_text("{}")
    assert manifest.verify(d) == ["summary.json (no manifest)"]


def test_a_manifest_lists_render_outputs_added_later(tmp_path):
    from runs import manifest

    d = sp.finished_run(tmp_path / "D", sp.TINY)
    manifest.write(d)
    (d / "render").mkdir()
    (d / "render" / "movie.gif").write_bytes(b"GIF89a")
    assert manifest.verify(d) == [
        "render not written by gyrorod",
        "render/movie.gif not written by gyrorod",
    ]
    manifest.add(d, [d / "render" / "movie.gif"], "gyrorod render")
    assert manifest.verify(d) == []
    (d / "render" / "link.png").symlink_to(tmp_path)
    assert manifest.verify(d) == ["render/link.png not written by gyrorod"]


def test_a_point_record_digest_detects_an_edit():
    from runs.manifest import record_digest

    rec = {"hash": "ab", "status": "ok", "result": {"C_c": 7.9}}
    rec["digest"] = record_digest(rec)
    assert record_digest(rec) == rec["digest"]
    rec["result"]["C_c"] = -999.0
    assert record_digest(rec) != rec["digest"]


# --- runs.restore_check ----------------------------------------------------------------------


def _check(part: Path, overrides):
    from runs.restore_check import check_restored
    from runs.run.checkpoint import read_checkpoint

    sc = sp.scene(*overrides)
    g = sc.groups()
    s, m = read_checkpoint(part / "checkpoint.npz")
    check_restored(s, m, sc.program().duration / g.t_star, g.t_star, "checkpoint.npz")


@pytest.mark.parametrize(
    "solver, extra",
    [
        ("fe", ()),
        ("fe", ("discretization.adaptive=true", "discretization.tolerance=1e-4")),
        ("fe", ("discretization.integrator='radau5'",)),
        ("mol", ("discretization.elements=6",)),
    ],
)
def test_real_checkpoints_make_sense(solver, extra, tmp_path):
    ov = (*sp.TINY, "output.fields=['timeseries','checkpoint']", *extra)
    part = sp.interrupted_run(tmp_path / "D", ov, solver=solver, k_stop=5)
    _check(part, ov)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"solver__alg_h": 0.0}, "alg_h = 0.0 must be a step size"),
        ({"solver__loop_i": -3}, "loop_i = -3"),
        ({"solver__T_step": -0.2}, "T_step = -0.2 must be a time"),
        ({"solver__w": lambda w: np.full_like(w, np.nan)}, "w = nan is not finite"),
    ],
)
def test_crafted_checkpoints_do_not(change, words, tmp_path):
    from runs.scene import SceneError

    ov = (*sp.TINY, "output.fields=['timeseries','checkpoint']")
    part = sp.interrupted_run(tmp_path / "D", ov, k_stop=5)
    sp.edit_checkpoint(part / "checkpoint.npz", **change)
    with pytest.raises(SceneError, match=words.replace("(", r"\(")):
        _check(part, ov)
