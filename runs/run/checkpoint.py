"""The run's checkpoint.npz: the solver's state and the run's own bookkeeping, with a digest.

Written atomically at every frame while ``checkpoint`` is among ``output.fields`` (and when a
stop is requested), removed when the run completes; ``gyrorod run --resume`` continues from it.
The file holds the solver's arrays under ``solver.*``, the :class:`RunCheckpoint` under
``run.*`` and a sha256 ``digest`` over all of them, so a damaged or edited checkpoint shows.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from postprocess.io import atomic_save_npz, json_default
from postprocess.safe_io import DamagedFileError, load_npz, loads_json

CHECKPOINT = "checkpoint.npz"
"""The checkpoint's name in the run directory."""


@dataclass(frozen=True)
class RunCheckpoint:
    """Where the run was at its last checkpoint, and what it had done up to there.

    Attributes:
        k: the index of the last output written.
        t: its time in s.
        scene_sha256: the digest of the resolved scene.toml (a resume takes no overrides).
        solver: "fe" or "mol".
        wall_time: wall time in s spent up to the checkpoint (resumed runs' included).
        stats: the solver statistics up to the checkpoint (``merge_stats`` of the pieces).
        resumed_from: the times in s of the earlier resumes.
        csv_sha256, centreline_sha256: digests of the rows and frames written up to the
            checkpoint ("" or None: that file is not written).
        columns: the time-series columns so far when timeseries.csv is not written.
    """

    k: int
    t: float
    scene_sha256: str
    solver: str
    wall_time: float = 0.0
    stats: dict = field(default_factory=dict)
    resumed_from: list = field(default_factory=list)
    csv_sha256: str | None = None
    centreline_sha256: str | None = None
    columns: dict = field(default_factory=dict)

    REQUIRED = ("k", "t", "solver", "scene_sha256", "resumed_from")
    """The entries every gyrorod checkpoint has."""

    def entries(self) -> dict:
        """The ``run.*`` entries of the file (without the prefix), in the file's order."""
        return {
            "k": self.k,
            "t": self.t,
            "scene_sha256": self.scene_sha256,
            "solver": self.solver,
            "wall_time": self.wall_time,
            "stats": json.dumps(self.stats, default=json_default),
            "resumed_from": json.dumps(self.resumed_from),
            "csv_sha256": self.csv_sha256,
            "centreline_sha256": self.centreline_sha256,
            **{f"col.{c}": np.asarray(v, float) for c, v in self.columns.items()},
        }

    @classmethod
    def from_entries(cls, meta: dict) -> RunCheckpoint:
        """The checkpoint of the ``run.*`` entries read back.

        Raises:
            KeyError: a required entry is missing; TypeError, ValueError: one is malformed.
        """
        return cls(
            k=int(meta["k"]),
            t=float(meta["t"]),
            scene_sha256=str(meta["scene_sha256"]),
            solver=str(meta["solver"]),
            wall_time=float(meta.get("wall_time", 0.0)),
            stats=_json(meta.get("stats"), "stats"),
            resumed_from=_json(meta["resumed_from"], "resumed_from"),
            csv_sha256=meta.get("csv_sha256"),
            centreline_sha256=meta.get("centreline_sha256"),
            columns={c[4:]: v for c, v in meta.items() if c.startswith("col.")},
        )


def _json(text, what: str):
    """A JSON entry of the checkpoint (ParseError, a ValueError, if it is not JSON)."""
    return loads_json(str(text), f"checkpoint entry run.{what}") if text is not None else {}


def arrays_digest(arrays: dict) -> str:
    """sha256 over every array's name, dtype, shape and bytes (a damaged checkpoint shows)."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def scene_digest(text: str) -> str:
    """The sha256 of a resolved scene's TOML text."""
    return hashlib.sha256(text.encode()).hexdigest()


def write_checkpoint(path: Path, solver_ck: dict, run: RunCheckpoint | dict) -> None:
    """checkpoint.npz, atomically: the solver's state, the run's bookkeeping, a digest."""
    entries = run.entries() if isinstance(run, RunCheckpoint) else run
    arrays = {f"solver.{k}": np.asarray(v) for k, v in solver_ck.items()}
    arrays.update({f"run.{k}": np.asarray(v) for k, v in entries.items()})
    arrays["digest"] = np.asarray(arrays_digest(arrays))
    atomic_save_npz(path, False, **arrays)


class CheckpointError(ValueError):
    """A checkpoint.npz that is not one gyrorod wrote intact."""


def checkpoint_bound(elements: int, rows: int, columns: int) -> float:
    """The most bytes a checkpoint of a run can hold (a larger one is damaged or crafted).

    The solver's state is a few vectors of its ~10 N + 3 unknowns (P2-P2-DG1; Radau's stages:
    3 each), 64 of them allowed; the time series (when timeseries.csv is not written) ``rows``
    x ``columns``; the text entries (statistics, digests) 16 MiB.
    """
    return 64.0 * (10 * elements + 3) * 8 + 8.0 * rows * columns + 16 * 2**20


def read_checkpoint(path: Path, max_bytes: float = math.inf) -> tuple[dict, dict]:
    """(solver state, the ``run.*`` entries) from a checkpoint.npz.

    ``max_bytes``: the most its arrays may hold (:func:`checkpoint_bound`), checked from the
    archive's headers before any array is read.

    Raises:
        CheckpointError: not a readable .npz, arrays larger than allowed, object arrays, or
            contents that do not match the digest written with them (a checkpoint from before
            the digest is taken as is).
    """
    try:
        arrays = load_npz(path, max_bytes)
    except DamagedFileError as exc:
        raise CheckpointError(str(exc)) from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CheckpointError(f"not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    stored = arrays.pop("digest", None)
    if stored is not None and str(stored) != arrays_digest(arrays):
        raise CheckpointError("its contents do not match their digest (damaged or edited)")
    solver = {k[7:]: _scalar(v) for k, v in arrays.items() if k.startswith("solver.")}
    meta = {k[4:]: _scalar(v) for k, v in arrays.items() if k.startswith("run.")}
    return solver, meta


def _scalar(a: np.ndarray):
    return a.item() if a.ndim == 0 else a


def merge_stats(before: dict, after: dict) -> dict:
    """Solver statistics of a run resumed once: counters and times add up, extrema combine."""
    out = dict(before)
    for k, v in after.items():
        b = out.get(k)
        if isinstance(v, (int, float)) and isinstance(b, (int, float)):
            out[k] = (
                min(b, v)
                if k.startswith("min")
                else max(b, v)
                if k.startswith("max") or k.endswith("_max")
                else b + v
            )
        elif isinstance(v, list) and isinstance(b, list):
            out[k] = b + v
        elif v is not None or k not in out:
            out[k] = v
    return out
