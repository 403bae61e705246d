"""The README works verbatim, and the key table in the user guide is the one the code declares.

Every ```sh and ```python block of the README runs here, in order, as a new user would run
them: in an empty directory (with the checkout's ``.venv`` linked into it, so that ``source
.venv/bin/activate`` works), ``.venv/bin`` first on PATH. A block preceded by the comment
``<!-- readme-test: skip (why) -->`` is not run (``make demo`` itself, ParaView).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from runs.scene import key_table

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SCENES_GUIDE = ROOT / "docs" / "user-guide" / "scenes.md"
SKIP = "<!-- readme-test: skip"


def readme_blocks() -> list[tuple[int, str, str, bool]]:
    """(line, language, code, skipped) of every sh / python block, in order."""
    text = README.read_text()
    out = []
    for m in re.finditer(r"^```(sh|python)\n(.*?)^```$", text, re.M | re.S):
        line = text[: m.start()].count("\n") + 1
        previous = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        out.append((line, m.group(1), m.group(2), previous.startswith(SKIP)))
    return out


BLOCKS = readme_blocks()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    (d / ".venv").symlink_to(ROOT / ".venv")
    return d


def test_readme_is_short_and_has_blocks():
    assert len(README.read_text().splitlines()) <= 300
    assert sum(not skipped for *_, skipped in BLOCKS) >= 5


@pytest.mark.parametrize(
    "line, lang, code, skipped", BLOCKS, ids=[f"line{b[0]}-{b[1]}" for b in BLOCKS]
)
def test_readme_block_runs(workdir, line, lang, code, skipped):
    if skipped:
        pytest.skip(f"README line {line} is marked {SKIP} ...-->")
    env = dict(os.environ)
    env["PATH"] = f"{ROOT / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    cmd = ["bash", "-e", "-c", code] if lang == "sh" else [sys.executable, "-c", code]
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (
        f"README line {line} ({lang}) exited {proc.returncode}:\n"
        + proc.stdout[-2000:]
        + proc.stderr[-3000:]
    )
    if lang == "python":  # an example shows what it computed, and no progress bars
        assert proc.stdout.strip(), f"README line {line}: the Python example prints nothing"
        assert "simulated" not in proc.stderr and "\r" not in proc.stderr, proc.stderr[-2000:]


def test_key_table_in_the_user_guide_is_current():
    text = SCENES_GUIDE.read_text()
    start, end = "<!-- keys:start -->", "<!-- keys:end -->"
    assert start in text and end in text
    table = text.split(start)[1].split(end)[0]
    for key, unit, default, allowed, meaning in key_table():
        row = (
            "| "
            + " | ".join(x.replace("|", "\\|") for x in (key, unit, default, allowed, meaning))
            + " |"
        )
        assert row in table, (
            f"the key table of {SCENES_GUIDE.name} is stale for {key}: run `gyrorod keys`"
        )
    assert table.count("\n| ") - 1 == len(key_table())
