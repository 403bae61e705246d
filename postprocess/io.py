"""Result files every solver writes, and their readers (numpy only).

A run directory holds ``timeseries.csv``, ``summary.json``, ``centreline.npz``, ``scene.toml``,
``Ym.png`` and, when asked, ``rod.pvd`` with ``frames/rod_NNNNNN.vtu``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

TIMESERIES_COLUMNS = ("t", "T", "Omega", "dOmega", "C", "E", "Ym", "tip_x", "tip_y",
                      "N_clamp_x", "N_clamp_y")
"""t [s], T = t/t* [-], Omega [rad/s], dOmega [rad/s^2], C, E [-], Ym = y(L/2)/L [-],
tip_x, tip_y [m]: the inner end in the rotating frame, origin on the rotation axis;
N_clamp_x, N_clamp_y [N]: internal force at the clamped outer end (NaN if the solver has none)."""


def atomic_write_text(path: Path, text: str) -> None:
    """Write via a temporary file and rename, so a reader never sees half a file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class TimeseriesWriter:
    """Appends rows to timeseries.csv and flushes each, so an interrupted run keeps its rows."""

    def __init__(self, path: Path, columns=TIMESERIES_COLUMNS):
        self.columns = tuple(columns)
        self._f = open(path, "w")
        self._f.write(",".join(self.columns) + "\n")

    def write(self, row: dict) -> None:
        self._f.write(",".join(f"{row[c]:.12g}" for c in self.columns) + "\n")
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def read_timeseries(path) -> dict[str, np.ndarray]:
    """timeseries.csv (or a run directory) -> {column: array}."""
    path = Path(path)
    if path.is_dir():
        path = path / "timeseries.csv"
    data = np.genfromtxt(path, delimiter=",", names=True)
    data = np.atleast_1d(data)
    return {name: np.asarray(data[name], dtype=float) for name in data.dtype.names}


def write_summary(path: Path, summary: dict) -> None:
    atomic_write_text(Path(path), json.dumps(summary, indent=2, default=_jsonable) + "\n")


def read_summary(path) -> dict:
    path = Path(path)
    if path.is_dir():
        path = path / "summary.json"
    return json.loads(path.read_text())


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def write_centreline(path: Path, S, t, T, X, Y, theta, length: float, radius: float) -> None:
    """centreline.npz: S [-], t [s], T [-], and X, Y, theta [-] (frames x nodes)."""
    tmp = Path(path).with_name("centreline.tmp.npz")
    np.savez_compressed(tmp, S=np.asarray(S), t=np.asarray(t), T=np.asarray(T),
                        X=np.asarray(X), Y=np.asarray(Y), theta=np.asarray(theta),
                        length=length, radius=radius)
    os.replace(tmp, path)


def read_centreline(path) -> dict[str, np.ndarray]:
    path = Path(path)
    if path.is_dir():
        path = path / "centreline.npz"
    with np.load(path) as f:
        return {k: f[k] for k in f.files}
