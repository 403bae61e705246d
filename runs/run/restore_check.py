"""A restored checkpoint checked for physical sense before the solver continues from it.

``checkpoint.npz`` carries a digest, an unkeyed sha256: it detects damage, not intent, since
anyone can recompute it. A checkpoint edited and re-digested with a zero step size
(``alg_h = 0``) ended in a ZeroDivisionError, and one with a negative step index
(``loop_i = -3``) or a negative time resumed and completed with another answer. So the
state is checked for sense as well as for integrity: every number finite (NaN only where it
means "none"), times within the run and in order, step sizes positive and not longer than the
run, counts not negative, the output index and time consistent with the runner's own record.

``runs.run.resume.resume_state`` calls it before any solver is made; a stepper's own
``restore_checkpoint`` still checks what only it knows.
"""

from __future__ import annotations

import math
import re

import numpy as np

from runs.errors import SceneError

NAN_MEANS_NONE = frozenset({"h_next", "h_accepted"})
"""Solver entries where NaN stands for "not set yet" (the adaptive controller's)."""

STEP_SIZES = re.compile(r"(alg_h|h_next|h_accepted|h|dt|step_size)")
"""Entries that are a step size (dimensionless time): positive, at most the run's length."""

TIMES = re.compile(r"(T|T_step|T_stepper|end\d+_t|loop_stop|loop_seg|N_step_time|N_prev_time|t0|t)")
"""Entries that are a time (dimensionless): in [0, the run's end]."""

COUNTS = re.compile(r"(k|step|steps|loop_i|elements|ndofs)")
"""Entries that count something: whole numbers, not negative."""


def check_restored(solver: dict, meta: dict, T_end: float, t_star: float, where: str) -> None:
    """Refuse a checkpoint whose state makes no physical sense (one SceneError naming it).

    Args:
        solver: the solver's entries (``solver.*`` of checkpoint.npz, without the prefix).
        meta: the runner's entries (``run.*``): ``k``, ``t`` [s].
        T_end: the run's end in units of t*.
        t_star: t* in s.
        where: how the message names the file (``--resume 'D': its checkpoint.npz``).

    Raises:
        SceneError: the first entry out of sense, with its value and what it must be.
    """
    slack = 1e-9 * max(1.0, T_end)

    def refuse(key, value, must):
        raise SceneError(f"{where}: entry {key} = {value!r} {must}; damaged or crafted")

    for key, v in solver.items():
        a = np.asarray(v)
        if a.dtype.kind in "fc":
            bad = ~np.isfinite(a)
            if key in NAN_MEANS_NONE:
                bad &= ~np.isnan(a)
            if np.any(bad):
                refuse(key, float(a[bad].flat[0]), "is not finite")
        if a.ndim != 0 or a.dtype.kind not in "biuf":
            continue
        x = float(a)
        if STEP_SIZES.fullmatch(key) and not math.isnan(x) and not 0.0 < x <= T_end + slack:
            refuse(key, x, f"must be a step size in (0, {T_end:.6g}] (units of t*)")
        if TIMES.fullmatch(key) and not -slack <= x <= T_end + slack:
            refuse(key, x, f"must be a time in [0, {T_end:.6g}] (units of t*)")
        if COUNTS.fullmatch(key) and not (x >= 0 and float(x).is_integer()):
            refuse(key, x, "must be a whole number >= 0")
    ends = sorted(
        (int(m.group(1)), float(solver[k])) for k in solver if (m := re.fullmatch(r"end(\d+)_t", k))
    )
    times = [t for _, t in ends]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        refuse("end*_t", times, "must increase")
    if "T" in solver and "t" in meta:
        T_run = float(meta["t"]) / t_star
        if abs(float(solver["T"]) - T_run) > 1e-9 * max(1.0, T_run):
            refuse("T", float(solver["T"]), f"must be the checkpoint's time {T_run:.12g} (t/t*)")
    if "k" in solver and "k" in meta and int(solver["k"]) != int(meta["k"]):
        refuse("k", int(solver["k"]), f"must be the checkpoint's output {int(meta['k'])}")


__all__ = ["check_restored"]
