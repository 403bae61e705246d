"""Every way of damaging an interrupted run before ``--resume``, and what each must give."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tests.support.runs import data_files, digest, interrupted_run
from tests.support.tally import Tally, clean_refusal


def _write(p: Path, data: bytes) -> None:
    p.unlink(missing_ok=True)
    p.write_bytes(data)


def _link(p: Path, target: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    else:
        p.unlink(missing_ok=True)
    p.symlink_to(target)


def _npz(p: Path, **arrays) -> None:
    p.unlink(missing_ok=True)
    with open(p, "wb") as f:
        np.savez(f, **arrays)


def _edit_checkpoint(p: Path, change: Callable[[dict], None]) -> None:
    with np.load(p, allow_pickle=False) as f:
        a = {k: f[k] for k in f.files}
    change(a)
    _npz(p, **a)


CRAFTED: dict[str, Callable[[Path, Path], None]] = {
    # (partial directory, a victim directory outside the run) -> damage
    "checkpoint: empty": lambda d, v: _write(d / "checkpoint.npz", b""),
    "checkpoint: random bytes": lambda d, v: _write(d / "checkpoint.npz", os.urandom(2000)),
    "checkpoint: truncated": lambda d, v: _write(
        d / "checkpoint.npz", (d / "checkpoint.npz").read_bytes()[:300]
    ),
    "checkpoint: object array (pickle)": lambda d, v: _npz(
        d / "checkpoint.npz", **{"run.k": np.array([{"x": 1}], dtype=object)}
    ),
    "checkpoint: keys missing": lambda d, v: _npz(d / "checkpoint.npz", x=np.zeros(3)),
    "checkpoint: k edited (digest)": lambda d, v: _edit_checkpoint(
        d / "checkpoint.npz", lambda a: a.update({"run.k": np.asarray(3)})
    ),
    "checkpoint: state edited, digest dropped": lambda d, v: _edit_checkpoint(
        d / "checkpoint.npz", lambda a: (a.pop("digest"), a.update({"solver.w": np.zeros(5)}))
    ),
    "checkpoint: k out of range, digest dropped": lambda d, v: _edit_checkpoint(
        d / "checkpoint.npz", lambda a: (a.pop("digest"), a.update({"run.k": np.asarray(10**9)}))
    ),
    "checkpoint: a symlink": lambda d, v: _link(d / "checkpoint.npz", v / "victim.npz"),
    "checkpoint: a FIFO": lambda d, v: (
        (d / "checkpoint.npz").unlink(),
        os.mkfifo(d / "checkpoint.npz"),
    ),
    "summary: not JSON": lambda d, v: _write(d / "summary.json", b"{not json"),
    "summary: a list": lambda d, v: _write(d / "summary.json", b"[1, 2]"),
    "summary: binary": lambda d, v: _write(d / "summary.json", os.urandom(500)),
    "summary: missing": lambda d, v: (d / "summary.json").unlink(),
    "summary: a symlink": lambda d, v: _link(d / "summary.json", v / "victim.txt"),
    "timeseries: NUL bytes": lambda d, v: _write(d / "timeseries.csv", b"\x00" * 4000),
    "timeseries: rows removed": lambda d, v: _write(
        d / "timeseries.csv", b"".join((d / "timeseries.csv").read_bytes().splitlines(True)[:4])
    ),
    "timeseries: other header": lambda d, v: _write(d / "timeseries.csv", b"a,b\n1,2\n"),
    "timeseries: values garbled": lambda d, v: _write(
        d / "timeseries.csv", (d / "timeseries.csv").read_bytes().replace(b"e-", b"x-")
    ),
    "timeseries: a symlink": lambda d, v: _link(d / "timeseries.csv", v / "victim.txt"),
    "pvd: not XML": lambda d, v: _write(d / "rod.pvd", b"<VTKFile><Collection>"),
    "pvd: ../../etc/passwd entry": lambda d, v: _write(
        d / "rod.pvd",
        (
            b'<?xml version="1.0"?><VTKFile type="Collection"><Collection>'
            b'<DataSet timestep="0" file="../../../../etc/passwd"/></Collection></VTKFile>'
        ),
    ),
    "pvd: absolute entry": lambda d, v: _write(
        d / "rod.pvd",
        (
            b'<VTKFile><Collection><DataSet timestep="0" file="'
            + str(v / "victim.txt").encode()
            + b'"/></Collection></VTKFile>'
        ),
    ),
    "pvd: NaN timestep": lambda d, v: _write(
        d / "rod.pvd",
        (
            b'<VTKFile><Collection><DataSet timestep="nan" file="frames/rod_000000.vtu"/>'
            b"</Collection></VTKFile>"
        ),
    ),
    "frames: a symlink to another directory": lambda d, v: _link(d / "frames", v),
    "centreline part: random bytes": lambda d, v: _write(d / "centreline.part", os.urandom(1001)),
    "centreline part: a symlink": lambda d, v: _link(d / "centreline.part", v / "victim.txt"),
    "scene.toml: a symlink": lambda d, v: _link(d / "scene.toml", v / "victim.txt"),
    "scene.toml: binary": lambda d, v: _write(d / "scene.toml", os.urandom(300)),
}
"""Every way of damaging an interrupted run tried before ``--resume``."""


def crafted_files(tally: Tally, names=None) -> None:
    """Damage an interrupted run (:data:`CRAFTED`) and resume it.

    Each must give one clean refusal, or a correct resume; the finished run beside it and the
    victim files outside never change.
    """
    from runs.run import resume_run
    from runs.run.rundir import RunDirectory

    for name in names or list(CRAFTED):
        with tempfile.TemporaryDirectory(prefix="gyrorod-crafted-") as tmp:
            tmp = Path(tmp)
            d = interrupted_run(tmp)
            part = RunDirectory(d).partial
            victim = tmp / "victim"
            victim.mkdir()
            (victim / "victim.txt").write_text("keep me\n")
            (victim / "rod_000003.vtu").write_text("not a frame of the run\n")
            _npz(victim / "victim.npz", x=np.arange(3.0))
            before, vbefore, want = digest(d), digest(victim), data_files(d)
            CRAFTED[name](part, victim)
            try:
                resume_run(d, quiet=True)
                # a damage the resume could live with: then its data must be the
                # uninterrupted run's (D held that very run)
                outcome, note = "handled", ""
                if data_files(d) != want:
                    outcome, note = "lost", f"{name}: resumed into different data"
                before = digest(d)
            except Exception as exc:  # noqa: BLE001 - counted
                outcome = "handled" if clean_refusal(exc) else "traceback"
                note = f"{name}: {type(exc).__name__}: {exc}"
            if digest(d) != before or digest(victim) != vbefore:
                outcome, note = "lost", f"{name}: a finished or outside file changed"
            tally.add(outcome, note)
