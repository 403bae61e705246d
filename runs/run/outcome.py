"""An arch's snap outcome, and whether a rerun one level finer confirms it.

Both readings of the outcome (``postprocess.metrics.snap_outcome``): *settled* (the mean Ym
over the final hold lies in the other well) and *first passage* (the arch entered the other
well at all); where the run's energy certificate decided the final well
(``runs.run.certify``), that well. The outcome check (``discretization.outcome_check``) reruns
the arch one level finer in time (``runs.run.companions.refined_scene``) and calls the outcome
resolved when both are certified in the same well or the rerun reaches the same outcome along
the same path; otherwise *sensitive*, with when and how fast the two trajectories part
(:func:`outcome_resolved`).
"""

from __future__ import annotations

import math

import numpy as np

from postprocess import metrics
from runs.scene.model import Scene


def final_window(scene: Scene) -> float | None:
    """The final hold [s] over which the settled reading averages (None: not a protocol)."""
    ld = scene.loading
    return ld.final_hold if (scene.omega_program is None and ld.kind == "protocol") else None


def last_crossing(t, ym, well: int) -> float | None:
    """The last output time [s] at which Ym crossed the chord into ``well`` (+1 home, -1 other).

    None if it never was on the other side (or is not in that well at the end).
    """
    t, ym = np.asarray(t, float), np.asarray(ym, float)
    away = np.flatnonzero(np.sign(ym) != well * np.sign(ym[0]))
    if not away.size or away[-1] + 1 >= ym.size:
        return None
    return float(t[away[-1] + 1])


def snap_summary(
    scene: Scene, columns: dict, certified: dict | None = None, stopped: bool = False
) -> dict:
    """An arch run's snap outcome (both readings, :func:`postprocess.metrics.snap_outcome`).

    ``snapped`` is the settled reading (the mean Ym over the final hold lies in the other
    well), ``snapped_first_passage`` the first-passage one; ``t_snap`` [s] the first entry into
    the other well, ``Ym_post_mean`` the final window's mean, ``final_well`` +1 / -1 / 0 (home,
    other, undecided).

    With a certificate (``certified``: ``runs.run.certify.OutcomeCertifier.summary``, also
    reported as ``outcome_certified``) the final well is the certified one; a run ``stopped``
    at its certificate has no final hold to average, so ``Ym_post_mean`` is None there, and
    ``t_last_crossing`` is the last time Ym crossed the chord toward the certified well.
    """
    t, ym = np.asarray(columns["t"], float), np.asarray(columns["Ym"], float)
    o = metrics.snap_outcome(t, ym, final_window(scene))
    out = {
        "snapped": o["snapped"],
        "snapped_first_passage": o["first_passage"],
        "t_snap": o["t_snap"],
        "final_well": o["final_well"],
        "Ym_post_mean": o["Ym_post_mean"],
        "t_last_crossing": o["t_last_crossing"],
    }
    if certified is None:
        return out
    well = certified.get("well")
    if well is not None and ym.size > 1:
        out.update(snapped=well == -1, final_well=well)
        out["t_last_crossing"] = last_crossing(t, ym, well)
    if stopped:
        out["Ym_post_mean"] = None
    out["outcome_certified"] = certified
    return out


PART_FRACTION = 0.1
"""Two trajectories have parted once |dYm| exceeds this fraction of |Ym(0)| (the arch's rise)."""


def parting(t, dy, scale: float) -> dict:
    """When two trajectories part and how fast their separation grew on the way.

    ``dy``: |Ym_a - Ym_b| at the output times ``t``; they part at the first time the
    separation exceeds :data:`PART_FRACTION` ``scale``. The growth rate [1/s] is that of the
    separation's running maximum over its last two decades before then (the whole run if it
    never was that small): a trajectory pair on a knife's edge separates exponentially, at the
    rate of the unstable equilibrium it passes near.

    Returns:
        {"t_part" [s] or None, "separation_growth_rate" [1/s] or None, "doubling_time" [s]}.
    """
    t, dy = np.asarray(t, float), np.asarray(dy, float)
    out: dict = {"t_part": None, "separation_growth_rate": None, "doubling_time": None}
    above = np.flatnonzero(dy > PART_FRACTION * scale)
    if not above.size:
        return out
    i = int(above[0])
    out["t_part"] = float(t[i])
    env = np.maximum.accumulate(dy[: i + 1])
    small = np.flatnonzero(env < 1e-2 * env[-1])
    j = int(small[-1]) if small.size else 0
    if i > j and env[j] > 0 and t[i] > t[j]:
        rate = math.log(env[-1] / env[j]) / (t[i] - t[j])
        out["separation_growth_rate"] = rate
        out["doubling_time"] = math.log(2.0) / rate if rate > 0 else None
    return out


def outcome_resolved(
    scene: Scene, columns: dict, fine: dict, wells: tuple[int | None, int | None] = (None, None)
) -> dict:
    """Whether a run's snap outcome is resolved, judged against a refined rerun's columns.

    The rerun is one level finer in time (``runs.run.companions.refinement``: FE adaptive,
    tolerance / 8; its error is about a quarter of the run's). Resolved means: both are
    certified in the same well (``wells``, ``runs.run.certify``: neither can leave it), or
    both readings of the outcome agree (first passage and settled well), the snap times agree
    to 1 ms, and the two trajectories agree (|dYm| < a quarter of |Ym(0)|) up to the decision:
    the last time either run crossed the chord toward its final well, or, without a snap, the
    deepest excursion toward the other well. After the decision an arrested arch rings
    chaotically (the runs part), but no longer leaves its well. Otherwise the outcome is
    *sensitive* to the time resolution: the check says when the trajectories part and how fast
    their separation grows (:func:`parting`).

    Returns:
        {"outcome_resolved", "outcome_check": {"outcome": "resolved" or "sensitive", the
        rerun's readings and certified well, "t_decision" [s], "max_dYm_to_decision", and
        where sensitive "t_part", "separation_growth_rate", "doubling_time"}}.
    """
    window = final_window(scene)
    a = metrics.snap_outcome(columns["t"], columns["Ym"], window)
    b = metrics.snap_outcome(fine["t"], fine["Ym"], window)
    for x, well, c in ((a, wells[0], columns), (b, wells[1], fine)):
        if well is not None:
            x.update(snapped=well == -1, final_well=well)
            x["t_last_crossing"] = last_crossing(c["t"], c["Ym"], well)
    t, y = np.asarray(columns["t"]), np.asarray(columns["Ym"])
    n = min(t.size, int(np.searchsorted(t, fine["t"][-1], side="right")))
    t, y = t[:n], y[:n]  # (over the span both runs cover)
    y_fine = np.interp(t, fine["t"], fine["Ym"])
    decided = [x["t_last_crossing"] for x in (a, b) if x["t_last_crossing"] is not None]
    if decided:
        t_dec = max(decided)
    elif a["first_passage"] or b["first_passage"]:
        t_dec = max(x["t_snap"] for x in (a, b) if x["t_snap"] is not None)
    else:  # no snap: the moment the midpoint came closest to the other well
        t_dec = float(t[np.argmax(-np.sign(y[0]) * y)])
    dy = np.abs(y - y_fine)
    d_dec = float(np.max(dy[t <= t_dec + 1e-12]))
    same = a["snapped"] == b["snapped"] and a["first_passage"] == b["first_passage"]
    if same and a["t_snap"] is not None:
        same = abs(a["t_snap"] - b["t_snap"]) <= 1e-3
    certified = wells[0] is not None and wells[0] == wells[1]
    ok = bool(certified or (same and d_dec < 0.25 * abs(y[0])))
    check = {
        "outcome": "resolved" if ok else "sensitive",
        "snapped": b["snapped"],
        "snapped_first_passage": b["first_passage"],
        "t_snap": b["t_snap"],
        "final_well": b["final_well"],
        "Ym_post_mean": b["Ym_post_mean"] if wells[1] is None else None,
        "certified_well": wells[1],
        "t_decision": t_dec,
        "max_dYm_to_decision": d_dec,
    }
    if not ok:
        check.update(parting(t, dy, abs(y[0])))
    return {"outcome_resolved": ok, "outcome_check": check}
