"""Runs into a file system that is too small, or that fills up while the run goes."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from tests.support.processes import gyrorod, sets, start, wait_for
from tests.support.runs import SHORT, data_files
from tests.support.tally import Tally


@contextlib.contextmanager
def tiny_tmpfs(size: str = "256k"):
    """A tmpfs of ``size`` mounted on a fresh directory, or None if mounting is not permitted."""
    d = Path(tempfile.mkdtemp(prefix="gyrorod-tiny-"))
    ok = False
    if hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount"):
        ok = (
            subprocess.run(
                ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)], capture_output=True
            ).returncode
            == 0
        )
    try:
        yield d if ok else None
    finally:
        if ok:
            subprocess.run(["umount", "-l", str(d)], capture_output=True)
        shutil.rmtree(d, ignore_errors=True)


def tiny_disk(tally: Tally) -> None:
    """Runs into a tmpfs that is too small, or that fills up while the run goes.

    Too small for the estimated files: refused in one line, exit 2, nothing written. Filled
    during the run: exit 4 and one line (plus where the files are), nothing touched but the
    run's staging directory, no temporary files left, the summary naming an error; once space
    is freed, ``--resume`` completes the run with the uninterrupted run's data.
    """
    with tiny_tmpfs("64k") as mnt:
        if mnt is None:
            tally.add("handled" if _simulated_enospc() else "lost", "simulated ENOSPC")
            return
        r = gyrorod("run", "cantilever_straight", *sets(SHORT), "--out", str(mnt / "D"), "--quiet")
        tally.add(
            "handled"
            if r.returncode == 2
            and len(r.stderr.strip().splitlines()) == 1
            and "GB free" in r.stderr
            and not os.listdir(mnt)
            else "lost",
            f"too small: rc {r.returncode}: {r.stderr[-300:]}",
        )
    with tiny_tmpfs("8m") as mnt:
        d = mnt / "D"
        part = Path(str(d) + ".partial")
        long = [*SHORT, "loading.hold_time=3.0"]
        p = start("run", "cantilever_straight", *sets(long), "--out", str(d), "--quiet")
        wait_for(lambda: (part / "checkpoint.npz").exists(), 120)
        filler = mnt / "filler"
        with contextlib.suppress(OSError), open(filler, "wb", buffering=0) as f:
            while True:  # take every block left
                f.write(b"\0" * 65536)
                f.flush()
        _, err = p.communicate(timeout=300)
        lines = err.strip().splitlines()
        temps = [q.name for q in part.rglob("*.tmp")] if part.exists() else []
        summ = {}
        with contextlib.suppress(OSError, ValueError):
            summ = json.loads((part / "summary.json").read_text())
        ok = (
            p.returncode == 4
            and "No space left" in err
            and "Traceback" not in err
            and not temps
            and bool(summ.get("error"))
            and len(lines) == 2
            and not d.exists()
        )
        filler.unlink()
        if ok:
            r2 = gyrorod("run", "--resume", str(d), "--quiet")
            ref = mnt / "ref"
            r3 = gyrorod("run", "cantilever_straight", *sets(long), "--out", str(ref), "--quiet")
            ok = r2.returncode == 0 and r3.returncode == 0 and data_files(d) == data_files(ref)
        tally.add(
            "handled" if ok else "lost",
            f"filled: rc {p.returncode}: {err[-300:]} "
            f"temps {temps} summary error {summ.get('error')!r}",
        )


def _simulated_enospc() -> bool:
    """A full disk where no tmpfs can be mounted: ENOSPC at the eighth frame file.

    The run ends with the error recorded in its summary, the previous result untouched.
    """
    from runs.run import run_scene
    from runs.scene import SCENES_DIR, load_scene
    from tests.support.inject import disk_full

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "D"
        sc = load_scene(SCENES_DIR / "cantilever_straight.toml", SHORT)
        try:
            with disk_full(lambda p: p.endswith(".vtu") or ".vtu." in p, after=7):
                run_scene(sc, "fe", d, quiet=True)
            return False
        except OSError as exc:
            if exc.errno != errno.ENOSPC:
                return False
            s = json.loads((Path(str(d) + ".partial") / "summary.json").read_text())
            return "No space left" in (s.get("error") or "") and not d.exists()
