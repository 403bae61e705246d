"""``gyrorod convergence``: the table, the CSV and the plot (PNG + PDF) a paper can print."""

import csv
import re
import subprocess
import sys

import pytest

from runs.cli import main
from runs.scene import SCENES_DIR, load_scene
from runs.verification.convergence import convergence_study, write_report

SHORT = [
    "loading.kind='constant'",
    "loading.omega=11.0",
    "loading.duration=0.3",
    "geometry.natural_curvature=1.5",
    "output.interval=0.01",
    "output.frame_interval=0.05",
    "output.fields=[]",
    "discretization.time_step=2e-3",
]


@pytest.fixture(scope="module")
def richardson_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("conv")
    scene = load_scene(SCENES_DIR / "cantilever_straight.toml", SHORT)
    study = convergence_study(scene, [2, 4, 8], [2e-3], "Ym", "fe", "richardson")
    text, shown = write_report(study, out)
    return out, study, text, shown


def test_files_legend_and_csv_agree(richardson_study):
    out, study, text, shown = richardson_study
    png, pdf = out / "convergence.png", out / "convergence.pdf"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pdf.read_bytes()[:5] == b"%PDF-"
    rows = list(csv.DictReader((out / "convergence.csv").open()))
    assert len(rows) == 3 and {r["error_unit"] for r in rows} == {"1"}
    fitted = {r["fitted_order"] for r in rows}
    assert len(fitted) == 1
    legend = " ".join(shown["legend"])
    m = re.search(r"order p = ([0-9.]+)", legend)
    assert m and m.group(1) == fitted.pop(), (legend, rows)
    assert 3.0 < float(m.group(1)) < 4.5  # P2 in space: the order is near 4 on these meshes
    assert not shown["overlap"], shown
    assert shown["xticklabels"] == ["2", "4", "8"]
    assert len(shown["yticklabels"]) >= 2  # at least one whole decade, labelled


def test_richardson_says_its_orders_are_circular(richardson_study):
    out, study, text, shown = richardson_study
    assert "circular" in study.note and f"{study.richardson_order:.2f}" in study.note
    assert "circular" in text
    assert all("circular" in r["note"] for r in csv.DictReader((out / "convergence.csv").open()))
    assert "circular" in shown["title"]
    # it is circular: the order between the two finest levels is the one Richardson assumed
    assert study.levels[-1].order == pytest.approx(study.richardson_order, abs=0.05)


def test_finest_reference_has_no_note_and_tip_names_its_unit(tmp_path):
    scene = load_scene(SCENES_DIR / "cantilever_straight.toml", SHORT)
    study = convergence_study(scene, [4], [0.01, 0.005], "tip", "fe")
    text, shown = write_report(study, tmp_path)
    assert study.note == "" and "circular" not in text and "circular" not in shown["title"]
    assert "error [m]" in text
    rows = list(csv.DictReader((tmp_path / "convergence.csv").open()))
    assert rows[0]["error_unit"] == "m" and rows[1]["error_tip"] == ""  # the reference level


def _subparser(name):
    import argparse

    from runs.cli import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def test_every_option_has_help():
    opts = [a for a in _subparser("convergence")._actions if a.dest != "help"]
    assert {a.dest for a in opts} >= {
        "scene",
        "solver",
        "elements",
        "dt",
        "quantity",
        "reference",
        "set",
        "out",
    }
    assert all(a.help and a.help.strip() for a in opts), [a.dest for a in opts if not a.help]
    text = subprocess.run(
        [sys.executable, "-m", "runs.cli", "convergence", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert all(a.option_strings[0] in text for a in opts if a.option_strings)


def test_bad_ladder_is_one_line_exit_2(capsys):
    rc = main(
        ["convergence", "cantilever_straight", "--elements", "4,8", "--reference", "richardson"]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "3 for richardson" in err
