"""``gyrorod`` in a subprocess, and the processes it leaves."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
"""The source checkout (where ``python -m runs.cli`` runs)."""
_THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def _env() -> dict:
    return {**os.environ, **_THREADS}


def gyrorod(*args: str, timeout: float = 300.0, **kw) -> subprocess.CompletedProcess:
    """``gyrorod ARGS`` (``python -m runs.cli``) in a fresh process: exit code and output."""
    return subprocess.run(
        [sys.executable, "-m", "runs.cli", *args],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


def python_module(module: str, *args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    """``python -m MODULE ARGS`` in a fresh process from the checkout (a study, a script)."""
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def start(*args: str) -> subprocess.Popen:
    """``python -m runs.cli ARGS`` started in the background (its own process group)."""
    return subprocess.Popen(
        [sys.executable, "-m", "runs.cli", *args],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def sets(values) -> list[str]:
    """``--set`` arguments for a list of overrides."""
    return [a for v in values for a in ("--set", v)]


def wait_for(pred: Callable[[], bool], timeout: float) -> bool:
    """Whether ``pred()`` became true within ``timeout`` seconds (polled every 50 ms)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def descendants(pid: int) -> set[int]:
    """Every process whose chain of parents leads to ``pid`` (from /proc)."""
    parents = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text()
                parents[int(p.name)] = int(stat.rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = set(), [pid]
    while todo:
        q = todo.pop()
        kids = [c for c, pp in parents.items() if pp == q]
        out.update(kids)
        todo.extend(kids)
    return out


def alive(pids) -> set[int]:
    """Those of ``pids`` that run (not zombies)."""
    alive = set()
    for q in pids:
        try:
            with open(f"/proc/{q}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.add(q)
        except OSError:
            pass
    return alive
