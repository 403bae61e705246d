"""An arch's snap outcome, and whether a rerun one level coarser confirms it.

Both readings of the outcome (``postprocess.metrics.snap_outcome``): *settled* (the mean Ym
over the final hold lies in the other well) and *first passage* (the arch entered the other
well at all). The outcome check (``discretization.outcome_check``) reruns the arch one level
coarser in time (``runs.run.companions.refined_scene``) and calls the outcome resolved when
the rerun reaches the same outcome along the same path (:func:`outcome_resolved`).
"""

from __future__ import annotations

import numpy as np

from postprocess import metrics
from runs.scene.model import Scene


def final_window(scene: Scene) -> float | None:
    """The final hold [s] over which the settled reading averages (None: not a protocol)."""
    ld = scene.loading
    return ld.final_hold if (scene.omega_program is None and ld.kind == "protocol") else None


def snap_summary(scene: Scene, columns: dict) -> dict:
    """An arch run's snap outcome (both readings, :func:`postprocess.metrics.snap_outcome`).

    ``snapped`` is the settled reading (the mean Ym over the final hold lies in the other
    well), ``snapped_first_passage`` the first-passage one; ``t_snap`` [s] the first entry into
    the other well, ``Ym_post_mean`` the final window's mean, ``final_well`` +1 / -1 / 0 (home,
    other, undecided).
    """
    o = metrics.snap_outcome(columns["t"], columns["Ym"], final_window(scene))
    return {
        "snapped": o["snapped"],
        "snapped_first_passage": o["first_passage"],
        "t_snap": o["t_snap"],
        "final_well": o["final_well"],
        "Ym_post_mean": o["Ym_post_mean"],
        "t_last_crossing": o["t_last_crossing"],
    }


def outcome_resolved(scene: Scene, columns: dict, fine: dict) -> dict:
    """Whether a run's snap outcome is resolved, judged against a companion rerun's columns.

    The companion differs by one level of time resolution (``runs.run.companions.refinement``; the
    outcome check takes it one level coarser, whose error is about 4 times the run's). Resolved
    means: both readings of the outcome agree (first passage and settled well), the snap times agree
    to 1 ms, and the two trajectories agree (|dYm| < a quarter of |Ym(0)|) up to the decision: the
    last time either run crossed the chord toward its final well, or, without a snap, the deepest
    excursion toward the other well. After the decision an arrested arch rings chaotically (the runs
    part), but no longer leaves its well. If an error four times larger changes neither the outcome
    nor the path to it, the run's own error does not either.

    Returns:
        {"outcome_resolved", "outcome_check": {the companion run's readings, "t_decision" [s],
        "max_dYm_to_decision"}}.
    """
    window = final_window(scene)
    a = metrics.snap_outcome(columns["t"], columns["Ym"], window)
    b = metrics.snap_outcome(fine["t"], fine["Ym"], window)
    t, y = np.asarray(columns["t"]), np.asarray(columns["Ym"])
    y_fine = np.interp(t, fine["t"], fine["Ym"])
    decided = [x["t_last_crossing"] for x in (a, b) if x["t_last_crossing"] is not None]
    if decided:
        t_dec = max(decided)
    elif a["first_passage"] or b["first_passage"]:
        t_dec = max(x["t_snap"] for x in (a, b) if x["t_snap"] is not None)
    else:  # no snap: the moment the midpoint came closest to the other well
        t_dec = float(t[np.argmax(-np.sign(y[0]) * y)])
    m = t <= t_dec + 1e-12
    dy = float(np.max(np.abs(y[m] - y_fine[m])))
    same = a["snapped"] == b["snapped"] and a["first_passage"] == b["first_passage"]
    if same and a["t_snap"] is not None:
        same = abs(a["t_snap"] - b["t_snap"]) <= 1e-3
    ok = bool(same and dy < 0.25 * abs(y[0]))
    return {
        "outcome_resolved": ok,
        "outcome_check": {
            "snapped": b["snapped"],
            "snapped_first_passage": b["first_passage"],
            "t_snap": b["t_snap"],
            "Ym_post_mean": b["Ym_post_mean"],
            "t_decision": t_dec,
            "max_dYm_to_decision": dy,
        },
    }
