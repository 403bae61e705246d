"""Scalar measures of a run, computed from its time series (any solver)."""

from __future__ import annotations

import numpy as np

ONSET_THRESHOLD = 0.15
"""The paper's empirical onset: the first time |Ym| reaches 0.15 (main text, Fig. 2)."""


def first_crossing(t, value, threshold: float = ONSET_THRESHOLD):
    """Index fraction where |value| first reaches threshold, linearly interpolated, or None.

    Returns (i, w): the crossing lies between samples i and i + 1 at weight w in [0, 1].
    """
    a = np.abs(np.asarray(value, dtype=float))
    hit = np.flatnonzero(a >= threshold)
    if hit.size == 0:
        return None
    j = int(hit[0])
    if j == 0:
        return 0, 0.0
    w = (threshold - a[j - 1]) / (a[j] - a[j - 1])
    return j - 1, float(w)


def interpolate_at(series, crossing) -> float | None:
    if crossing is None:
        return None
    i, w = crossing
    s = np.asarray(series, dtype=float)
    if w == 0.0:
        return float(s[i])
    return float((1.0 - w) * s[i] + w * s[i + 1])


def onset(columns: dict, threshold: float = ONSET_THRESHOLD) -> dict:
    """C_c, Omega_c, t_c where |Ym| first reaches threshold (None where it never does)."""
    cr = first_crossing(columns["t"], columns["Ym"], threshold)
    return {"C_c": interpolate_at(columns["C"], cr),
            "Omega_c": interpolate_at(columns["Omega"], cr),
            "t_c": interpolate_at(columns["t"], cr),
            "direction": None if cr is None else int(np.sign(columns["Ym"][cr[0] + 1]))}


def snapped(Ym) -> bool:
    """An arch snapped if its midpoint ends on the other side of the chord it started on.

    A large excursion that comes back does not count: the final sign decides.
    """
    Ym = np.asarray(Ym, dtype=float)
    return bool(np.sign(Ym[-1]) != np.sign(Ym[0]) and abs(Ym[-1]) > 0.1 * abs(Ym[0]))
