"""Runs and sweeps killed at random moments, two sweeps on one store, two writers of one run."""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import signal
import tempfile
import time
from pathlib import Path

import numpy as np

from tests.support.processes import alive, descendants, gyrorod, sets, start, wait_for
from tests.support.runs import SHORT, S, data_files, digest
from tests.support.tally import Tally


def killed_runs(tally: Tally, trials: int, seed: int = 12) -> None:
    """Kill ``gyrorod run`` into a directory holding a finished run, at random moments.

    Afterwards the finished run must be unchanged (or, if the rerun completed, replaced by an
    identical one), the staging directory complete, resumable or clearly incomplete (its
    summary names why it stopped), and ``--resume`` (or a fresh run) must end with the
    uninterrupted run's data, bit for bit.
    """
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="gyrorod-kill-") as tmp:
        tmp = Path(tmp)
        ref = tmp / "ref"
        r = gyrorod("run", "cantilever_straight", *sets(SHORT), "--out", str(ref), "--quiet")
        assert r.returncode == 0, r.stderr
        want = data_files(ref)
        for i in range(trials):
            d = tmp / f"D{i}"
            shutil.copytree(ref, d)
            old = digest(d)
            how = rng.choice(["SIGKILL", "SIGTERM", "SIGTERM twice", "SIGKILL"])
            delay = rng.uniform(0.3, 4.0)
            p = start("run", "cantilever_straight", *sets(SHORT), "--out", str(d), "--quiet")
            time.sleep(delay)
            if how == "SIGKILL":
                p.send_signal(signal.SIGKILL)
            else:
                p.send_signal(signal.SIGTERM)
                if how == "SIGTERM twice":
                    time.sleep(rng.uniform(0.0, 0.3))
                    with contextlib.suppress(ProcessLookupError):
                        p.send_signal(signal.SIGTERM)
            _, err = p.communicate(timeout=120)
            note = f"{how} after {delay:.2f} s (rc {p.returncode}): "
            tally.add(*_check_killed(d, old, want, p.returncode, err, note))


def _check_killed(d: Path, old: dict, want: dict, rc: int, err: str, note: str):
    from runs.run.rundir import RunDirectory, classify, read_state, resumable

    part = RunDirectory(d).partial
    if "Traceback" in err:
        return "traceback", note + err[-300:]
    now = digest(d) if d.exists() else {}
    if now != old and not (d.exists() and data_files(d) == want and read_state(d).get("complete")):
        return "lost", note + "the finished run changed"
    if classify(part) == "run":
        s = read_state(part)
        if not s.get("complete") and not s.get("error"):
            return "lost", note + "staging summary names no error"
    if resumable(part):
        r = gyrorod("run", "--resume", str(d), "--quiet")
        if r.returncode != 0:
            return (
                "traceback" if "Traceback" in r.stderr else "lost"
            ), note + "resume failed: " + r.stderr[-300:]
    elif classify(part) == "run" and read_state(part).get("complete"):
        RunDirectory(d).__enter__().__exit__()  # the next writer promotes it
    else:
        r = gyrorod("run", "cantilever_straight", *sets(SHORT), "--out", str(d), "--quiet")
        if r.returncode != 0:
            return "lost", note + "a fresh run failed: " + r.stderr[-300:]
    if data_files(d) != want or os.path.lexists(part):
        return "lost", note + "the resumed run differs from the uninterrupted one"
    return "handled", ""


SWEEP = [
    "--solver",
    "mol",
    "--set",
    "loading.kind='constant'",
    "--set",
    "loading.duration=0.2",
    "--set",
    "discretization.elements=10",
    "--set",
    "output.fields=['timeseries']",
    "--grid",
    "loading.omega=5:12:8",
    "--workers",
    "2",
    "--keep-runs",
    "--quiet",
    "--evaluator",
    "tests.support.sweeps:marking_run_point",
]


def _marks(out: Path) -> dict:
    from tests.support.sweeps import marks

    return marks(out)


def killed_sweeps(tally: Tally, trials: int, seed: int = 7) -> None:
    """Kill a 2-worker sweep at a random moment, then check it and rerun it.

    No process of it may be left, every stored record must be whole, and a rerun must finish
    the grid computing only the points not stored (the marks count evaluations).
    """
    rng = random.Random(seed)
    for _ in range(trials):
        with tempfile.TemporaryDirectory(prefix="gyrorod-sweepkill-") as tmp:
            out = Path(tmp) / "sw"
            how = rng.choice(["SIGKILL", "SIGTERM"])
            delay = rng.uniform(1.0, 6.0)
            p = start("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
            time.sleep(delay)
            family = descendants(p.pid)
            p.send_signal(signal.SIGKILL if how == "SIGKILL" else signal.SIGTERM)
            _, err = p.communicate(timeout=120)
            note = f"{how} after {delay:.2f} s (rc {p.returncode}): "
            left = family and not wait_for(lambda f=family: not alive(f), 10.0)
            if left:
                for q in alive(family):  # (ours: started by this campaign)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(q, signal.SIGKILL)
                tally.add("lost", note + f"{len(family)} processes left running")
                continue
            if "Traceback" in err:
                tally.add("traceback", note + err[-300:])
                continue
            stored = set()
            for f in (out / "points").glob("*.json"):
                rec = json.loads(f.read_text())
                if rec.get("status") != "ok":
                    tally.add("lost", note + f"stored record {f.name} not ok")
                    break
                stored.add(f.stem)
            else:
                before = _marks(out)
                r = gyrorod("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
                after = _marks(out)
                again = [h for h in stored if after.get(h, 0) != before.get(h, 0)]
                if r.returncode != 0 or again or len(list((out / "points").glob("*.json"))) != 8:
                    tally.add("lost", note + f"rerun rc {r.returncode}, recomputed {again}")
                else:
                    tally.add("handled")


def two_sweeps(tally: Tally) -> None:
    """Two sweeps at once on one store: every point is computed exactly once."""
    with tempfile.TemporaryDirectory(prefix="gyrorod-2sweeps-") as tmp:
        out = Path(tmp) / "sw"
        a = start("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
        b = start("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
        ea, eb = a.communicate(timeout=300)[1], b.communicate(timeout=300)[1]
        m = _marks(out)
        if a.returncode or b.returncode:
            tally.add(
                "traceback" if "Traceback" in ea + eb else "lost",
                f"rc {a.returncode}/{b.returncode}: {(ea + eb)[-300:]}",
            )
        elif len(m) != 8 or any(v != 1 for v in m.values()):
            tally.add("lost", f"evaluations per point {sorted(m.values())}")
        else:
            tally.add("handled")


def two_writers(tally: Tally) -> None:
    """A second ``gyrorod run`` into a directory being written.

    It gets one line and exit 2, and the first run's data stay complete and sound; with
    --wait the second runs after the first.
    """
    with tempfile.TemporaryDirectory(prefix="gyrorod-writers-") as tmp:
        d = Path(tmp) / "D"
        first = start(
            "run",
            "cantilever_straight",
            *sets(S),
            "--set",
            "loading.hold_time=4",
            "--out",
            str(d),
            "--quiet",
        )
        if not wait_for(lambda: os.path.exists(str(d) + ".lock"), 60):
            tally.add("lost", "the first run never took the lock")
            return
        second = gyrorod("run", "cantilever_straight", *sets(S), "--out", str(d), "--quiet")
        waiting = start(
            "run", "cantilever_straight", *sets(SHORT), "--out", str(d), "--quiet", "--wait"
        )
        first.communicate(timeout=300)
        _, werr = waiting.communicate(timeout=300)
        lines = second.stderr.strip().splitlines()
        ok = (
            second.returncode == 2
            and len(lines) == 1
            and "another gyrorod process" in lines[0]
            and first.returncode == 0
            and waiting.returncode == 0
        )
        from postprocess.io import read_summary, read_timeseries

        ts = read_timeseries(d)
        ok = ok and bool(np.all(np.diff(ts["t"]) > 0)) and read_summary(d)["complete"]
        tally.add(
            "handled" if ok else "lost",
            f"rc {second.returncode}: {second.stderr}"
            f" / first {first.returncode} / waiting {waiting.returncode}: {werr[-200:]}",
        )
