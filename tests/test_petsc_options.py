"""PETSc options: scene files through the allow-list (a test per refused family), the command
line free but tried before the run (runs.scene.petsc_command_line): refused if PETSc refuses
an option or never reads it, a Python type checked without being called."""

from __future__ import annotations

import pytest

from runs.cli import main
from runs.scene import SceneError, scene_from_dict
from runs.scene.petsc_command_line import check_command_line_options, check_python_types
from runs.scene.petsc_options import ALLOWED, REFUSED, check_scene_options


def scene_with(options: dict):
    return scene_from_dict({"solver": {"petsc": options}})


@pytest.mark.parametrize(
    "options, words",
    [
        # python types: PETSc would import a module and call it (the reproduction)
        ({"pc_type": "python", "pc_python_type": "tempfile.mkdtemp"}, "a python type runs code"),
        ({"snes_type": "python"}, "a python type runs code"),
        ({"ksp_type": "shell"}, "a shell type runs code"),
        # any option naming python
        ({"pc_python_type": "tempfile.mkdtemp"}, "import a Python module"),
        ({"snes_python_type": "x.y"}, "import a Python module"),
        # options read from elsewhere
        ({"options_file": "/tmp/opts"}, "reads more options"),
        ({"options_file_yaml": "x.yaml"}, "reads more options"),
        # files, programs
        ({"log_view": "ascii:/tmp/log"}, "writes files or starts programs"),
        ({"info": "/tmp/info"}, "writes files or starts programs"),
        ({"history": "/tmp/h"}, "writes files or starts programs"),
        ({"malloc_dump": True}, "writes files or starts programs"),
        ({"start_in_debugger": True}, "writes files or starts programs"),
        # viewers writing files or opening windows
        ({"snes_monitor": "ascii:/some/path"}, "to the terminal only"),
        ({"ksp_monitor": "binary:out.bin"}, "to the terminal only"),
        ({"ksp_view": "ascii:/tmp/view.txt"}, "to the terminal only"),
        ({"snes_monitor_draw": True}, "writes files or opens windows"),
        ({"ksp_view_mat_save": True}, "writes files or opens windows"),
        ({"mat_view_dump": True}, "writes files or opens windows"),
        ({"viewer_binary_filename": "x"}, "writes files or opens windows"),
        ({"draw_pause": 1}, "writes files or opens windows"),
        # not on the list, or a value outside the family's check
        ({"snes_rtoll": 1e-8}, "did you mean 'snes_rtol'"),
        ({"mat_mumps_icntl_22": 1}, "not an option a scene file may set"),
        ({"snes_rtol": 2.0}, "allowed a number in [0, 1]"),
        ({"snes_max_it": 0}, "allowed an integer in [1, 10000]"),
        ({"snes_max_it": 1.5}, "allowed an integer"),
        ({"pc_type": "nonexistent"}, "allowed one of 'lu'"),
        ({"snes_monitor": "yes"}, "to the terminal only"),
    ],
)
def test_refused_family(options, words):
    with pytest.raises(SceneError, match="solver.petsc.") as exc:
        scene_with(options)
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_every_refused_family_is_tested():
    names = {k for opts, _ in test_refused_family.pytestmark[0].args[1] for k in opts}
    import re

    for pattern, _why in REFUSED:
        assert any(re.fullmatch(pattern, n) for n in names), pattern


def test_allowed_options_pass_and_are_normalised():
    ok = {
        "-snes_rtol": 1e-9,
        "rod_ksp_type": "preonly",
        "pc_type": "lu",
        "pc_factor_mat_solver_type": "mumps",
        "snes_monitor": True,
        "ksp_view": False,
        "snes_max_it": 50,
        "mat_mumps_icntl_14": 50,
        "snes_linesearch_type": "basic",
    }
    out = check_scene_options(ok)
    assert out["snes_rtol"] == 1e-9 and out["ksp_type"] == "preonly"
    assert set(out) <= set(ALLOWED)
    assert scene_with(ok).solver.petsc == out


def test_a_scene_file_cannot_make_petsc_write_a_file(tmp_path, capsys):
    target = tmp_path / "written-by-petsc.txt"
    scene = tmp_path / "s.toml"
    scene.write_text(f'[solver.petsc]\nsnes_monitor = "ascii:{target}"\n')
    assert main(["run", str(scene), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "solver.petsc.snes_monitor" in capsys.readouterr().err
    assert not target.exists() and not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "options, reason",
    [
        ({"pc_type": "nonexistent"}, "Unable to find requested PC type nonexistent"),
        ({"snes_rtol": "abc"}, "Input string abc has no numeric value"),
        ({"ksp_type": ""}, "Unable to find requested KSP type"),
        ({"snes_monitor": "ascii:/nonexistent/dir/x"}, "Cannot open PetscViewer file"),
        ({"pc_factor_mat_solver_type": "nonexistent"}, "Could not locate solver type nonexistent"),
        ({"snes_max_it": "-5"}, "must be non-negative"),
        ({"snes_linesearch_type": "zz"}, "Unable to find requested Line Search type"),
    ],
)
def test_bad_command_line_options_are_one_line_before_the_run(options, reason):
    with pytest.raises(SceneError) as exc:
        check_command_line_options(options, "fe")
    text = str(exc.value)
    assert reason in text and text.startswith(f"-rod_{next(iter(options))}") and "\n" not in text


def test_the_command_line_stays_free(tmp_path):
    """An option no scene file may give is the user's own choice on the command line."""
    log = tmp_path / "monitor.txt"
    check_command_line_options({"snes_monitor": f"ascii:{log}", "snes_max_it": "30"}, "fe")
    with pytest.raises(SceneError, match="FE solver only"):
        check_command_line_options({"snes_monitor": ""}, "mol")
    check_command_line_options({}, "mol")


def test_an_option_petsc_never_reads_is_refused_with_a_suggestion():
    with pytest.raises(SceneError, match=r"-rod_snes_rtoll: .*did you mean -rod_snes_rtol\?"):
        check_command_line_options({"snes_rtoll": "1e-9"}, "fe")


def test_the_options_a_run_reads_are_not_refused():
    check_command_line_options(
        {
            "snes_rtol": "1e-9",
            "snes_monitor": "",
            "snes_view": "",
            "snes_converged_reason": "",
            "ksp_view": "",
            "ksp_monitor": "",
            "snes_linesearch_monitor": "",
            "snes_max_it": "20",
            "pc_factor_shift_type": "nonzero",
        },
        "fe",
    )


def test_mumps_controls_are_read_only_when_mumps_factors():
    check_command_line_options(
        {"pc_factor_mat_solver_type": "mumps", "mat_mumps_icntl_14": "50"}, "fe"
    )
    with pytest.raises(SceneError, match="MUMPS controls need"):
        check_command_line_options({"mat_mumps_icntl_14": "50"}, "fe")
    # (the scene's own options count: MUMPS chosen there, the control on the command line)
    check_command_line_options(
        {"mat_mumps_icntl_14": "50"}, "fe", {"pc_factor_mat_solver_type": "mumps"}
    )


def test_a_python_type_is_checked_without_being_called(tmp_path, monkeypatch):
    import os
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(SceneError, match="pc_python_type tempfile.mkdtemp: is a function"):
        check_python_types({"pc_type": "python", "pc_python_type": "tempfile.mkdtemp"})
    assert not os.listdir(tmp_path), "mkdtemp was called"
    with pytest.raises(SceneError, match="cannot find it"):
        check_python_types({"pc_type": "python", "pc_python_type": "no_such_module.PC"})
    rest = check_python_types({"pc_type": "python", "pc_python_type": "fractions.Fraction"})
    assert rest == {}  # (the probe runs without the Python context)
