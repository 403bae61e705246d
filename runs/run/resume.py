"""What ``--resume`` checks before it continues an interrupted run from its checkpoint.

Every file read is checked: a damaged or crafted summary, checkpoint, CSV or PVD gives one
SceneError naming it, never a traceback, and nothing of a run that does not match the scene
(its solver, its scene.toml, its output times) is continued.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from postprocess.io import TIMESERIES_COLUMNS, read_summary, read_timeseries
from postprocess.safe_io import UnsafePathError, open_nofollow
from runs.errors import SceneError
from runs.run.checkpoint import (
    CHECKPOINT,
    CheckpointError,
    RunCheckpoint,
    read_checkpoint,
    scene_digest,
)
from runs.run.restore_check import check_restored


def resume_state(
    out: Path,
    scene_text: str,
    kind: str,
    t_out: np.ndarray,
    columns: tuple[str, ...] = TIMESERIES_COLUMNS,
    max_bytes: float = math.inf,
    t_star: float | None = None,
) -> tuple[dict, RunCheckpoint]:
    """Check that ``out`` holds an interrupted run of this scene: (solver state, checkpoint).

    ``max_bytes``: the most its checkpoint may hold (``runs.run.checkpoint.checkpoint_bound``).
    ``t_star``: the scene's t* [s]; given, the solver's state is also checked for physical
    sense (``runs.run.restore_check``: its digest detects damage, not intent).

    Raises:
        SceneError: not a gyrorod run, a complete one, no or a damaged checkpoint, another
            solver or scene, a time that is not an output time of this scene.
    """
    where = f"--resume {str(out)!r}"
    _check_unfinished(out, where)
    csv = out / "timeseries.csv"
    if os.path.lexists(csv) and _first_line(csv) != ",".join(columns):
        raise SceneError(
            f"{where}: its timeseries.csv has other columns than "
            "this gyrorod writes (a run from an older version, or damaged); run it "
            "again"
        )
    try:
        solver_ck, meta = read_checkpoint(out / CHECKPOINT, max_bytes)
    except CheckpointError as exc:
        raise SceneError(f"{where}: its {CHECKPOINT} is {exc}; run it again") from None
    missing = [m for m in RunCheckpoint.REQUIRED if m not in meta]
    if missing:
        raise SceneError(
            f"{where}: its {CHECKPOINT} lacks {', '.join(missing)} (not a "
            "gyrorod checkpoint); run it again"
        )
    if str(meta["solver"]) != kind:
        raise SceneError(
            f"{where}: the checkpoint is from solver {str(meta['solver'])!r}, not {kind!r}"
        )
    if str(meta["scene_sha256"]) != scene_digest(scene_text):
        raise SceneError(
            f"{where}: the scene differs from the one the run "
            "started with (scene.toml); resume takes no overrides"
        )
    try:
        ck = RunCheckpoint.from_entries(meta)
    except (TypeError, ValueError) as exc:
        raise SceneError(
            f"{where}: its {CHECKPOINT} has a malformed entry ({exc}); run it again"
        ) from None
    k = ck.k
    if not (0 <= k < t_out.size - 1 and abs(t_out[k] - ck.t) <= 1e-12 * max(1.0, t_out[k])):
        raise SceneError(f"{where}: checkpoint time {ck.t} s is not an output time of this scene")
    if t_star is not None:  # (its digest detects damage, not intent)
        _check_sense(solver_ck, ck, float(t_out[-1]) / t_star, t_star, f"{where}: its {CHECKPOINT}")
    return solver_ck, ck


def _check_sense(solver_ck: dict, ck: RunCheckpoint, T_end: float, t_star: float, where: str):
    check_restored(solver_ck, {"k": ck.k, "t": ck.t}, T_end, t_star, where)


def _check_unfinished(out: Path, where: str) -> None:
    """``out`` holds a readable summary of an unfinished run, and a checkpoint."""
    summ = out / "summary.json"
    if not os.path.lexists(summ):
        raise SceneError(f"{where}: no summary.json there (not a gyrorod run)")
    try:
        s = read_summary(summ)
    except (OSError, ValueError) as exc:
        raise SceneError(
            f"{where}: its summary.json is not readable ({exc}); run it again"
        ) from None
    if not isinstance(s, dict):
        raise SceneError(f"{where}: its summary.json is not a gyrorod summary; run it again")
    if s.get("complete") is True:
        raise SceneError(f"{where}: the run is complete; nothing to resume")
    if not os.path.lexists(out / CHECKPOINT):
        raise SceneError(
            f"{where}: no {CHECKPOINT} (the run stopped before "
            "its first frame, or 'checkpoint' is not in output.fields); "
            "run it again instead"
        )


def resumed_columns(out: Path, k_done: int, t_out: np.ndarray) -> dict:
    """timeseries.csv of the interrupted run: its first k_done + 1 rows must be this run's."""
    try:
        cols = read_timeseries(out / "timeseries.csv")
        t = np.atleast_1d(cols["t"])[: k_done + 1]
        ok = (
            t.size == k_done + 1
            and all(
                np.all(np.isfinite(np.atleast_1d(cols[c])[: k_done + 1]))
                for c in ("t", "T", "Omega", "Ym")
            )
            and np.allclose(t, t_out[: k_done + 1], rtol=1e-9, atol=1e-12)
        )
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        ok = False
    if not ok:
        raise SceneError(
            f"--resume {str(out)!r}: its timeseries.csv does not hold the rows "
            "up to the checkpoint (damaged or edited); run it again"
        )
    return cols


def _first_line(path: Path) -> str:
    """The first line of a file (at most 4 kB), "" if unreadable; a link is refused."""
    try:
        with open_nofollow(path, "r", errors="replace") as f:
            return f.readline(4096).strip()
    except UnsafePathError as exc:
        raise SceneError(f"--resume: {path.name} {exc.strerror}; run it again") from None
    except OSError:
        return ""
