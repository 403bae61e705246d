"""The fault and fuzz suite (tests.support.faults): fuzzed scenes and scene files, damaged run
files, kills of runs and sweeps at random moments, two writers, a tiny disk. Each family must
have no traceback and lose no data; the default suite runs a few cases of each, the slow one
the README's campaign."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support import damage, disk, faults, fuzz, kills
from tests.support.tally import Tally, clean_refusal

ROOT = Path(__file__).resolve().parents[1]


def check(t: Tally, at_least: int = 1) -> None:
    assert t.tried >= at_least
    assert t.tracebacks == 0 and t.lost == 0, "\n".join(t.notes[:5])
    assert t.handled == t.tried


def test_fuzzed_scenes_are_valid_or_refused_in_one_line():
    t = Tally("scene fuzz")
    fuzz.fuzz_scenes(t, 300)
    check(t, 300)


def test_fuzzed_scene_files_and_overrides_are_valid_or_refused_in_one_line():
    t = Tally("scene files")
    fuzz.fuzz_scene_files(t, 150)
    check(t, 150)


def test_the_fuzz_finds_what_it_is_meant_to_find():
    """The checker itself: a traceback or a multi-line error is not a clean refusal."""
    from runs.scene import SceneError

    assert clean_refusal(SceneError("geometry.length: -1 is out of range; allowed (0, inf) m"))
    assert not clean_refusal(SceneError("two\nlines: x"))
    assert not clean_refusal(ZeroDivisionError("float division by zero"))


@pytest.mark.parametrize(
    "names",
    [
        ["checkpoint: random bytes", "checkpoint: k edited (digest)", "checkpoint: a FIFO"],
        ["summary: not JSON", "timeseries: values garbled", "pvd: ../../etc/passwd entry"],
        [
            "frames: a symlink to another directory",
            "centreline part: random bytes",
            "scene.toml: binary",
        ],
    ],
)
def test_damaged_run_files_are_refused_on_resume(names):
    t = Tally("damaged run files")
    damage.crafted_files(t, names)
    check(t, len(names))


@pytest.mark.slow
def test_every_damaged_run_file_is_refused_on_resume():
    t = Tally("damaged run files")
    damage.crafted_files(t)
    check(t, len(damage.CRAFTED))


def test_runs_killed_at_random_moments_are_complete_or_resumable():
    t = Tally("killed runs")
    kills.killed_runs(t, 1, seed=3)  # (the campaign: 16, with -m slow)
    check(t, 1)


def test_a_sweep_killed_leaves_no_process_and_reruns_only_what_is_missing():
    t = Tally("killed sweeps")
    kills.killed_sweeps(t, 1, seed=5)
    check(t, 1)


def test_two_sweeps_on_one_store_compute_every_point_once():
    t = Tally("two sweeps")
    kills.two_sweeps(t)
    check(t)


def test_a_second_writer_is_refused_and_a_waiting_one_runs_after():
    t = Tally("two writers")
    kills.two_writers(t)
    check(t)


def test_a_full_disk_ends_the_run_cleanly_and_resume_completes_it():
    t = Tally("tiny disk")
    disk.tiny_disk(t)
    check(t)


def test_the_readme_table_is_the_campaigns_output_format():
    text = (ROOT / "README.md").read_text()
    table = text.split("<!-- faults:start -->\n")[1].split("<!-- faults:end -->")[0]
    rows = [r for r in table.strip().splitlines()[2:]]
    assert [r.split("|")[1].strip() for r in rows[:-1]] == list(faults.FAMILIES)
    lost = [int(r.split("|")[-2].strip().strip("*")) for r in rows]
    tracebacks = [int(r.split("|")[-3].strip().strip("*")) for r in rows]
    assert not any(lost) and not any(tracebacks)


@pytest.mark.slow
def test_the_campaign_reproduces_the_readme_table():
    """``python -m tests.support.faults --readme`` wrote the README's table; rerun it."""
    text = (ROOT / "README.md").read_text()
    table = text.split("<!-- faults:start -->\n")[1].split("<!-- faults:end -->")[0].strip()
    assert faults.table(faults.campaign()) == table
