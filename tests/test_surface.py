"""The command surface: scene names, copies of shipped scenes, help texts, progress, the report.

Unit tests without whole runs (the runs of ``gyrorod branch``, ``convergence``, ``sweep`` and
the strain output are in ``tests/test_surface_runs.py``).
"""

import argparse
import io
import re

import pytest

from runs.cli import _parser, main
from runs.run.progress import Progress
from runs.scene import SCENES_DIR, SceneError, load_scene, resolve_scene_path, shipped_scenes

# --- scene names ------------------------------------------------------------------------------


def test_load_scene_takes_a_shipped_name_as_the_command_line_does():
    by_name = load_scene("cantilever_straight", ["loading.alpha=10"])
    by_path = load_scene(SCENES_DIR / "cantilever_straight.toml", ["loading.alpha=10"])
    assert by_name == by_path and by_name.name == "cantilever_straight"
    assert load_scene("arch.toml").support.kind == "arch"  # (a .toml name not here: shipped)


@pytest.mark.parametrize("api", [True, False])
def test_a_misspelled_scene_name_gets_the_closest_names(api, capsys):
    if api:
        with pytest.raises(SceneError) as exc:
            load_scene("cantilever_straigt")
        text = str(exc.value)
    else:
        assert main(["run", "cantilever_straigt"]) == 2
        text = capsys.readouterr().err
    assert "no such file, nor a shipped scene's name" in text
    assert "closest: 'cantilever_straight'" in text and "`gyrorod scenes`" in text


def test_a_directory_named_like_a_shipped_scene_is_not_a_scene_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "arch").mkdir()
    assert resolve_scene_path("arch") == SCENES_DIR / "arch.toml"
    (tmp_path / "mine").mkdir()
    with pytest.raises(SceneError, match="'mine': a directory, not a scene"):
        resolve_scene_path("mine")
    # a file of the user's own in the working directory comes first
    (tmp_path / "cantilever_straight").write_text("[geometry]\nlength = 0.05\n")
    assert load_scene("cantilever_straight").geometry.length == 0.05


def test_a_missing_path_is_reported_as_a_file_that_cannot_be_read(tmp_path):
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "nowhere.toml")


# --- gyrorod scenes --copy --------------------------------------------------------------------


def test_scenes_copy_writes_an_editable_scene_and_never_overwrites(tmp_path, capsys):
    dest = tmp_path / "my_arch.toml"
    assert main(["scenes", "--copy", "arch", str(dest)]) == 0
    assert dest.read_text() == (SCENES_DIR / "arch.toml").read_text()
    assert load_scene(dest).support.kind == "arch"
    dest.write_text("# mine\n")
    assert main(["scenes", "--copy", "arch", str(dest)]) == 2
    assert "exists" in capsys.readouterr().err and dest.read_text() == "# mine\n"
    assert main(["scenes", "--copy", "arch", str(dest), "--force"]) == 0
    assert dest.read_text().startswith("# Pre-arched")
    assert main(["scenes", "--copy", "cantilever_straight", str(tmp_path)]) == 0
    assert (tmp_path / "cantilever_straight.toml").is_file()


def test_scenes_copy_answers_a_misspelled_name(tmp_path, capsys):
    assert main(["scenes", "--copy", "arc", str(tmp_path / "x.toml")]) == 2
    assert "closest: 'arch'" in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()


def test_scenes_lists_every_shipped_scene(capsys):
    assert main(["scenes"]) == 0
    listed = [ln.split()[0] for ln in capsys.readouterr().out.splitlines()]
    assert listed == shipped_scenes() and "arch" in listed


# --- help texts -------------------------------------------------------------------------------


def _parsers(p: argparse.ArgumentParser, path=("gyrorod",)):
    yield path, p
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _parsers(sub, (*path, name))


PARSERS = list(_parsers(_parser()))


@pytest.mark.parametrize("path, parser", PARSERS, ids=[" ".join(p) for p, _ in PARSERS])
def test_every_option_of_every_subcommand_has_help(path, parser):
    missing = [
        a.option_strings or [a.dest]
        for a in parser._actions
        if not isinstance(a, argparse._SubParsersAction) and not (a.help and a.help.strip())
    ]
    assert not missing, f"{' '.join(path)}: options without help: {missing}"


@pytest.mark.parametrize("path, parser", PARSERS, ids=[" ".join(p) for p, _ in PARSERS])
def test_help_shows_no_raw_rest_markup(path, parser):
    text = parser.format_help()
    assert not re.search(r"``|:(func|mod|class|data|meth):", text), text


def test_run_help_says_how_petsc_options_are_given():
    text = dict(PARSERS)[("gyrorod", "run")].format_help()
    assert "-rod_" in text and "-rod_snes_monitor" in text and "[solver.petsc]" in text


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert re.fullmatch(r"gyrorod \d+\.\d+\.\d+\S*\n", capsys.readouterr().out)


# --- progress ---------------------------------------------------------------------------------


def test_progress_in_a_log_is_lines_at_every_tenth_without_carriage_returns():
    log = io.StringIO()  # (not a terminal)
    p = Progress(2.0, stream=log)
    for k in range(201):
        p.update(0.01 * k)
    p.close()
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 10 and lines[0].startswith("gyrorod: run:  10 % (0.2 of 2 s simulated)")
    assert lines[-1].startswith("gyrorod: run: 100 % (2 of 2 s simulated)")


def test_a_companion_says_it_started_and_reports_every_quarter():
    log = io.StringIO()
    p = Progress(1.0, "estimate: companion 1/3 (tolerance 8e-05)", stream=log)
    for k in range(101):
        p.update(0.01 * k)
    p.close()
    lines = log.getvalue().splitlines()
    assert lines[0] == "gyrorod: estimate: companion 1/3 (tolerance 8e-05): started"
    assert [ln.split(": ")[-1].split(" %")[0].strip() for ln in lines[1:]] == [
        "25",
        "50",
        "75",
        "100",
    ]


def test_a_resumed_run_counts_from_where_it_was():
    log = io.StringIO()
    p = Progress(1.0, stream=log, initial=0.55)
    p.update(0.58)
    p.update(0.61)
    lines = log.getvalue().splitlines()
    assert len(lines) == 1 and "61 % (0.61 of 1 s simulated)" in lines[0]


# --- sweeps: error bars and the figure ---------------------------------------------------------


def test_a_sweep_keeps_each_points_error_bars_and_draws_them(tmp_path):
    import csv

    from runs.sweep import run_sweep

    res = run_sweep(
        "cantilever_straight",
        ["loading.alpha=1,2,4,8"],
        out=tmp_path,
        evaluate="tests.support.sweeps:error_bar_eval",
    )
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [float(r["C_c_error"]) for r in rows] == pytest.approx([2e-3, 3e-3, 5e-3, 9e-3])
    assert {r["target_met"] for r in rows} == {"True"} and rows[0]["max_dYm"] == "0.0008"
    assert (tmp_path / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "sweep.pdf").read_bytes()[:5] == b"%PDF-"
    fig = res.figure
    assert fig["metric"] == "C_c" and fig["with_error_bars"] == 4 and fig["layout"] == []
    # Type 42 (TrueType) fonts in the PDF, as journals ask
    assert b"/FontType 3" not in (tmp_path / "sweep.pdf").read_bytes()


def test_a_two_axis_sweep_is_a_map_and_a_bisection_its_bracket(tmp_path):
    from runs.sweep import run_sweep

    grid = ["loading.alpha=1,2,4", "loading.omega_0=4,5"]
    res = run_sweep(
        "cantilever_straight",
        grid,
        out=tmp_path / "m",
        evaluate="tests.support.sweeps:error_bar_eval",
    )
    assert res.figure["metric"] == "C_c" and "largest error bar ± 0.005" in res.figure["title"]
    assert res.figure["layout"] == []
    bis = run_sweep(
        "cantilever_straight",
        ["loading.omega_0=4,5"],
        out=tmp_path / "b",
        bisect="loading.alpha=1:8:0.5",
        evaluate="tests.support.sweeps:error_bar_eval",
    )
    assert bis.figure["metric"] == "loading.alpha" and bis.figure["points"] == 2
    assert "bracketed to 0.5" in bis.figure["title"] and bis.figure["layout"] == []
    assert (tmp_path / "b" / "sweep.png").is_file()


def test_point_metrics_keep_the_estimate_of_the_run():
    from runs.sweep.points import point_metrics

    summary = {
        "C_c": 7.91,
        "t_c": 4.15,
        "estimate": {"C_c": 3e-4, "t_c": 2e-5, "max_dYm": 9e-4},
        "accuracy": {"target": 1e-3, "estimated_error": 9e-4, "met": True},
    }
    rec = point_metrics(None, {}, summary)
    assert rec["C_c_error"] == 3e-4 and rec["t_c_error"] == 2e-5 and rec["t_snap_error"] is None
    assert rec["max_dYm"] == 9e-4 and rec["accuracy_target"] == 1e-3 and rec["target_met"]
