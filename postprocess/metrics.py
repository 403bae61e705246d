"""Scalar measures of a run, computed from its time series (any solver), and order fits.

Everything here is numpy only: the onset (the first crossing of |Ym| = 0.15) and whether it
is a buckling onset or a transient swing (:func:`classify_onset`), the arch's snap outcome
(both readings of "snapped", :func:`snap_outcome`), the surface strain of a frame
(:func:`surface_strain`), and the observed and fitted orders of a convergence study.
"""

from __future__ import annotations

import numpy as np

ONSET_THRESHOLD = 0.15
"""The paper's empirical onset: the first time |Ym| reaches 0.15 (main text, Fig. 2)."""


# --- first crossings ----------------------------------------------------------------------------


def first_crossing(t, value, threshold: float = ONSET_THRESHOLD, absolute: bool = True):
    """Where ``value`` (or ``|value|``) first reaches ``threshold``, as an index fraction.

    Args:
        t: the sample times (only their number matters; kept for the call's readability).
        value: the samples.
        threshold: the level.
        absolute: compare |value| (the onset); False compares the signed value (a quantity
            increasing through the level, e.g. C reaching 15).

    Returns:
        (i, w): the crossing lies between samples i and i + 1 at weight w in [0, 1], linearly
        interpolated; (0, 0.0) if the first sample is already at or past the level; None if
        the level is never reached.
    """
    a = np.asarray(value, dtype=float)
    if absolute:
        a = np.abs(a)
    hit = np.flatnonzero(a >= threshold)
    if hit.size == 0:
        return None
    j = int(hit[0])
    if j == 0:
        return 0, 0.0
    w = (threshold - a[j - 1]) / (a[j] - a[j - 1])
    return j - 1, float(w)


def interpolate_at(series, crossing) -> float | None:
    """``series`` linearly interpolated at a :func:`first_crossing` result (None if None)."""
    if crossing is None:
        return None
    i, w = crossing
    s = np.asarray(series, dtype=float)
    if w == 0.0:
        return float(s[i])
    return float((1.0 - w) * s[i] + w * s[i + 1])


def value_at(x, y, x0: float) -> float:
    """The value of y where x first reaches x0 from below (linear; the figures' C = 15 cuts).

    Returns:
        The value, or nan if x never reaches x0 or already starts at or above it.
    """
    cr = first_crossing(x, x, x0, absolute=False)
    if cr is None or cr == (0, 0.0):
        return float("nan")
    return interpolate_at(y, cr)


def onset(columns: dict, threshold: float = ONSET_THRESHOLD) -> dict:
    """C_c, Omega_c, t_c where |Ym| first reaches threshold (None where it never does).

    Args:
        columns: time-series columns (``t``, ``Ym``, ``C``, ``Omega``) as arrays.
        threshold: the onset level of |Ym|.

    Returns:
        {"C_c", "Omega_c" [rad/s], "t_c" [s], "direction"}: direction is the sign of Ym just
        after the crossing (None without onset).
    """
    cr = first_crossing(columns["t"], columns["Ym"], threshold)
    return {
        "C_c": interpolate_at(columns["C"], cr),
        "Omega_c": interpolate_at(columns["Omega"], cr),
        "t_c": interpolate_at(columns["t"], cr),
        "direction": None if cr is None else int(np.sign(columns["Ym"][cr[0] + 1])),
    }


def up_crossings(value, threshold: float = ONSET_THRESHOLD) -> list[tuple[int, float]]:
    """Every place where |value| rises to ``threshold``, as (i, w) like :func:`first_crossing`.

    (0, 0.0) first if the series starts at or above the level.
    """
    a = np.abs(np.asarray(value, dtype=float))
    above = a >= threshold
    js = np.flatnonzero(above[1:] & ~above[:-1]) + 1
    out = [(0, 0.0)] if above.size and above[0] else []
    out += [(int(j - 1), float((threshold - a[j - 1]) / (a[j] - a[j - 1]))) for j in js]
    return out


def classify_onset(columns: dict, threshold: float = ONSET_THRESHOLD) -> dict:
    """Whether the |Ym| = threshold crossing the paper's rule reports is a buckling onset.

    The rule (:func:`onset`) takes the *first* crossing, which also fires when a free
    oscillation about a still sub-threshold equilibrium swings through 0.15 (a fast ramp's jerk
    in the Euler force sets the rod ringing). A crossing is a ``"buckling"`` onset if it
    *lasts*: |Ym| does not fall back below the threshold while the load is at or above its
    value there (C >= C_c; a rod that straightens because Omega is lowered stays buckled);
    otherwise it is ``"transient"``. No cut in C_c / C* could tell the two apart, since the
    Euler force, an imperfection, lowers the quasi-static onset itself well below C* (see the
    docs: what an onset is).

    Args:
        columns: time-series columns (``t``, ``Ym``, ``C``, ``Omega``) as arrays.
        threshold: the onset level of |Ym|.

    Returns:
        {"onset": None (no crossing), "buckling" or "transient" (the first crossing's kind),
        "C_c_buckling", "Omega_c_buckling" [rad/s], "t_c_buckling" [s], "direction_buckling":
        the first lasting crossing (None without one)}.
    """
    a = np.abs(np.asarray(columns["Ym"], dtype=float))
    out = {
        "onset": None,
        "C_c_buckling": None,
        "Omega_c_buckling": None,
        "t_c_buckling": None,
        "direction_buckling": None,
    }
    crossings = up_crossings(a, threshold)
    if not crossings:
        return out
    kinds = _crossing_kinds(a, np.asarray(columns["C"], dtype=float), crossings, threshold)
    out["onset"] = kinds[0]
    lasting = [cr for cr, k in zip(crossings, kinds, strict=True) if k == "buckling"]
    if lasting:
        cr = lasting[0]
        out.update(
            C_c_buckling=interpolate_at(columns["C"], cr),
            Omega_c_buckling=interpolate_at(columns["Omega"], cr),
            t_c_buckling=interpolate_at(columns["t"], cr),
            direction_buckling=int(np.sign(np.asarray(columns["Ym"])[min(cr[0] + 1, a.size - 1)])),
        )
    return out


def _crossing_kinds(a: np.ndarray, C: np.ndarray, crossings, threshold: float) -> list[str]:
    """The kind of each crossing of |Ym| (``a``): "buckling" or "transient".

    A crossing is a buckling onset if |Ym| stays at or above the threshold for as long as C
    stays at or above its value at the crossing.
    """
    kinds = []
    for i, w in crossings:
        c_cross = interpolate_at(C, (i, w))
        later = np.arange(i + 1, a.size)
        back = later[(a[later] < threshold) & (C[later] >= c_cross)]
        kinds.append("buckling" if back.size == 0 else "transient")
    return kinds


# --- the snap test (arches) ---------------------------------------------------------------------

WELL_FRACTION = 0.5
"""The midpoint is *in* a well when it lies on that well's side of the chord with |Ym| at least
this fraction of its rest value |Ym(0)|; between the two bands lies the barrier region, so a
brief crossing of the chord near the top of the barrier is not a snap."""


def snap_outcome(t, Ym, final_window: float | None = None) -> dict:
    """The two readings of "the arch snapped", made explicit, and what they rest on.

    The paper leaves implicit whether an arch that reaches the other well and later returns has
    snapped. Both readings are reported:

    ``first_passage``
        the midpoint entered the other well (the sign opposite to Ym(0), |Ym| >=
        ``WELL_FRACTION`` |Ym(0)|) at least once; ``t_snap`` [s] is the first entry (linearly
        interpolated between outputs).
    ``snapped``
        the *settled* reading: the mean of Ym over the final window lies in the other well
        (``final_well`` = -1). ``final_well`` = +1 if the mean lies in the home well, 0 if in
        the barrier region (still undecided at the end of the run).

    Args:
        t: output times [s], ascending.
        Ym: midpoint deflection at those times; Ym[0] is the rest state.
        final_window: length [s] of the final window (the protocol's final hold); None or 0:
            the last 10 % of the run.

    Returns:
        {"first_passage", "t_snap", "snapped", "final_well", "Ym_post_mean", "t_last_crossing"}
        with ``t_last_crossing`` [s] the last time Ym crossed the chord toward the final well
        (None if it never did, or if the final well is undecided).
    """
    t, Ym = np.asarray(t, float), np.asarray(Ym, float)
    out = {
        "first_passage": False,
        "t_snap": None,
        "snapped": False,
        "final_well": 0,
        "Ym_post_mean": None,
        "t_last_crossing": None,
    }
    if Ym.size < 2 or Ym[0] == 0.0:
        return out
    home = np.sign(Ym[0])
    band = WELL_FRACTION * abs(Ym[0])
    depth = -home * Ym  # > band: in the other well
    cr = first_crossing(t, depth, band, absolute=False)
    if cr is not None:
        out["first_passage"] = True
        out["t_snap"] = interpolate_at(t, cr)
    win = final_window if final_window and final_window > 0 else 0.1 * (t[-1] - t[0])
    m = t >= t[-1] - win - 1e-12
    mean = float(np.mean(Ym[m]))
    out["Ym_post_mean"] = mean
    well = 0 if abs(mean) < band else int(np.sign(mean) * home)
    out["final_well"] = well
    out["snapped"] = well == -1
    if well != 0:
        side = np.sign(mean)
        away = np.flatnonzero(np.sign(Ym) != side)
        if away.size and away[-1] + 1 < Ym.size:
            out["t_last_crossing"] = float(t[away[-1] + 1])
    return out


def snap_time(t, Ym) -> float | None:
    """First time [s] the midpoint entered the other well (see :func:`snap_outcome`), or None."""
    return snap_outcome(t, Ym)["t_snap"]


# --- strain ------------------------------------------------------------------------------------


def surface_strain(curvature_change, thickness) -> np.ndarray:
    """The bending strain at the rod's surfaces, |kappa - kappa0| h / 2 [1], per node.

    ``curvature_change`` kappa - kappa0 [1/m] (the bending from the stress-free shape) and
    ``thickness`` h [m] (an array on the same nodes, or one value).
    """
    return np.abs(np.asarray(curvature_change, float)) * np.asarray(thickness, float) / 2.0


# --- convergence orders -------------------------------------------------------------------------


def observed_orders(h, err) -> np.ndarray:
    """p_i = log(e_i / e_{i+1}) / log(h_i / h_{i+1}) between consecutive levels.

    Args:
        h: the level sizes (element length 1/N, time step, tolerance, ...).
        err: the errors at those levels.
    """
    h, err = np.asarray(h, float), np.asarray(err, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(err[:-1] / err[1:]) / np.log(h[:-1] / h[1:])


def fitted_order(h, err) -> float:
    """The least-squares slope of log(err) against log(h): the order over all levels."""
    h, err = np.asarray(h, float), np.asarray(err, float)
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])
