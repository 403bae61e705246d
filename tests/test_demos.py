"""Every demo of the documentation runs, in its quick mode, and passes the check it prints.

Each demo (``docs/demos/demo_*.py``) asserts one number against an independent value (a
theory, a closed form, a scipy reference); here it runs as a user would run it, as a script,
from an empty directory, writing under the test's temporary directory.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

DEMOS = sorted((Path(__file__).resolve().parents[1] / "docs" / "demos").glob("demo_*.py"))


def test_there_are_demos():
    assert len(DEMOS) >= 6


@pytest.mark.parametrize("demo", DEMOS, ids=[d.stem for d in DEMOS])
def test_demo_runs_in_quick_mode(demo, tmp_path):
    env = dict(os.environ, GYROROD_DEMO_OUT=str(tmp_path / "out"), MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(demo), "--quick"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert list((tmp_path / "out").rglob("*.png")), "the demo drew its picture"
