"""Error bars for a run's headline numbers, and a discretization chosen for a target accuracy.

The estimate (:func:`estimate`)
    The FE solver's errors behave like e = e_time + e_space with e_time ~ K_t dt^p (p = 2,
    generalized-alpha) and e_space ~ K_s N^-q (q = 4: P2 positions at the mesh nodes, where
    Ym is read when N is even; 3 at a P2 midpoint node, N odd), orders measured in the README's
    verification. A *companion* run differs from the run in known ratios, so that its error is
    a_t e_time + a_s e_space with known factors a (the ratio of its dt, N, tolerance to the run's
    raised to the orders). Differences of the time series (and of the scalars read off them: C_c,
    Omega_c, t_c, t_snap) then give the errors themselves:

    - FE (cantilevers and arches alike; coarser, so cheap): one companion at 2 dt (a_t = 4,
      a_s = 1) and one at 2 dt and N / 2 (a_s = 16 at even N): e_time = (Y_2dt - Y) / 3,
      e_space = (Y_2dt,N/2 - Y_2dt) / 15, as time series; e = e_time + e_space. Each part is
      reported, so a user sees which knob to turn. For arches the first companion is also the
      outcome check's rerun one level coarser (``runs.runner.refinement``), run once.
    - the MoL (the reference solver): a companion at N / 2 (second order in N, a = 4); its
      temporal error (Radau at rtol) is not estimated (it is orders below at rtol 1e-8).

    Adaptive FE steps: the tolerance scales by 8 for a factor 4 (global error ~ tol^(2/3)).
    Adaptive FE arches: through a snap the companion at 8 x the tolerance is outside that
    range, so the temporal error comes from a companion one level finer (tol / 8,
    :func:`decision_companion`): up to the snap decision as 4/3 (Y - Y_tol/8); after it
    (the arrest's ringing, in no asymptotic range at any affordable tolerance) as the
    difference |Y - Y_tol/8| itself, with no factor that assumes an order.
    Crossing times (t_c, t_snap) are interpolated between output rows; the interpolation error
    of a crossing, (dt_out^2 / 8) |Ym''| / |Ym'|, is added (it is common to the run and its
    companions, so their differences do not see it).

    When it can be wrong: outside the asymptotic range (a companion that buckles the other way,
    snaps differently or fails: the affected numbers are reported as unresolved, None), where
    the order is lower than assumed (a sudden start, jerk_time = 0, makes generalized-alpha
    first order: the time part is then underestimated by a factor up to 3), and where the
    time and space parts cancel in the run but not in the companions.

Accuracy on demand (:func:`initial_choice`, :func:`refine_choice`)
    Keys left ``auto`` (elements, time_step, tolerance) get a first choice from the target and
    the known orders, calibrated on the shipped scenes in units of t* (``runs.accuracy``); after
    the run the estimate checks the target, and a run that misses it is repeated with the
    parts that are too large refined by the known orders (a budget of a fifth of the target
    for the mesh, which is cheap, the rest for the time step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from runs.accuracy import (  # noqa: F401  (re-exported: the first choice lives there)
    AUTO_KEYS,
    GUESS_ELEMENTS,
    GUESS_STEP,
    MOL_SPACE_ORDER,
    SPACE_ORDER_MIDPOINT,
    SPACE_ORDER_VERTEX,
    TIME_ORDER,
    TOLERANCE_AT_1E3,
    _mult4,
    auto_keys,
    initial_choice,
)
from runs.scene import Scene

MAX_ATTEMPTS = 4
"""Runs of an accuracy-on-demand scene at most: the first choice and three refinements."""

MIN_REFINEMENT = 0.7
"""A refined step (or mesh spacing) is at most this fraction of the last: where the error
falls slower than the order says (outside the asymptotic range), the order alone would
creep."""

SPACE_BUDGET = 0.2
"""The share of the target allotted to the mesh when a run is refined (the cheap knob)."""
SAFETY = 0.8
"""Refined runs aim at this fraction of the target."""


# --- what a companion is ---------------------------------------------------------------------


@dataclass(frozen=True)
class Companion:
    """A companion run: its overrides and the factors of its error parts over the run's.

    Attributes:
        sets: {"discretization.key": value} of the companion.
        a_time, a_space: its temporal and spatial error, each over the run's (None: this part
            is not estimated).
        what: the overrides as text.
        order_check: the companion measures the observed temporal order only (it is not
            part of the error's solve, :func:`time_order_check`).
    """

    sets: dict
    a_time: float | None
    a_space: float | None
    what: str
    order_check: bool = False


def _like(n: float, elements: int) -> int:
    """The integer nearest n with the parity of ``elements`` (>= 2).

    Ym at S = 1/2 is then the same kind of node (a vertex for even meshes, a P2 midpoint node
    for odd ones) in the run and its companion, so both errors have the same order.
    """
    p = elements % 2
    m = 2 * int(math.floor((n - p) / 2.0 + 0.5)) + p
    return max(m, 2 + p)


def space_order(elements: int, kind: str) -> int:
    """The order of the spatial error of Ym at S = 1/2 for this mesh and solver."""
    if kind == "mol":
        return MOL_SPACE_ORDER
    return SPACE_ORDER_VERTEX if elements % 2 == 0 else SPACE_ORDER_MIDPOINT


def _what(sets: dict) -> str:
    return ", ".join(f"{k.split('.', 1)[1]} {v:.4g}" for k, v in sets.items())


TOLERANCE_CAP = 1e-2
"""The coarsest adaptive tolerance of a companion (``runs.runner.refinement`` caps it so)."""


def _time_sets(d, factor: float, order: int) -> tuple[dict, float]:
    """Overrides that scale the temporal error by ``factor``, and the factor they give."""
    if d.adaptive:  # global error ~ tol^(order / (order + 1)); tolerances capped at 1e-2
        tol = min(d.tolerance * factor ** ((order + 1) / order), TOLERANCE_CAP)
        return {"discretization.tolerance": tol}, (tol / d.tolerance) ** (order / (order + 1))
    return {"discretization.time_step": d.time_step * factor ** (1.0 / order)}, factor


FINER_IN_TIME = ("radau3", "radau5")
"""Integrators whose temporal companion is finer (dt / 2), not coarser (2 dt).

Their steps are long (radau5 at 1e-3: about a third of the rod's first period), so a
companion at 2 dt is outside the asymptotic range where the run still is not: the ringing's
phase error, which grows like dt^5, saturates there, and (Y_2dt - Y) / (2^p - 1) was
optimistic by 6 on the large specimen (README, Error bars). A finer companion stays a closer
approximation of the truth however far out of range the run is, so Y - Y_dt/2 measures the
run's error itself (underestimating it by the factor 1 - e_dt/2 / e, not more than 2 while
halving the step at least halves the error). It costs two runs' steps; Radau's runs are
the cheap ones.

That needs halving the step to cut the error by a known factor; a third companion at 2 dt
(half a run) measures it (:func:`time_order_check`): the observed order p_obs from
max |Y_2dt - Y| / max |Y - Y_dt/2|. The time part is then (Y - Y_dt/2) / (1 - 2^-p_obs), p_obs
taken between p - :data:`ORDER_SLACK` and p (on the way into the asymptotic range the error
falls slower than 2^p, so the assumed order would be optimistic); below that range the run
is outside the asymptotic range and its target counts as missed, whatever the estimate says
(the large specimen at 82 ms: its error halves from 82 to 41 ms, then falls by 12 to 21 ms,
``python -m runs.studies.time_range``)."""

ORDER_SLACK = 2.0
"""How far the observed temporal order may fall below the assumed one before a run counts as
outside the asymptotic range (radau5: below 2, where a halved step no longer cuts the error
by 4; with one order, 3, the long specimen at 1e-4 was refined past its asymptotic range,
21 ms at p_obs 2.2 to 11 ms, for an error 65 times below the target)."""


def finer_in_time(scene: Scene, kind: str) -> bool:
    """Whether a run's temporal companion is one level finer (:data:`FINER_IN_TIME`)."""
    d = scene.discretization
    return kind == "fe" and not d.adaptive and d.integrator in FINER_IN_TIME


def companions(scene: Scene, kind: str, finer: bool | None = None) -> list[Companion]:
    """The companion runs of a resolved scene (no auto keys left).

    Args:
        scene: the run's scene.
        kind: "fe" or "mol".
        finer: the temporal companion one level finer (fixed steps: dt / 2; adaptive: a
            quarter of the error), with a spatial one at N / 2 and the run's step; else both
            coarser (2 dt; 2 dt and N / 2). None: :func:`finer_in_time` decides.
    """
    d = scene.discretization
    if finer is None:
        finer = finer_in_time(scene, kind)
    n = d.elements
    q = space_order(n, kind)
    nc = _like(n / 2, n)
    if kind == "mol":
        space = Companion({"discretization.elements": nc}, 1.0, (n / nc) ** q, f"elements {nc}")
        if not finer:
            return [replace(space, a_time=None)]
        sets = {"discretization.rtol": d.rtol / 10, "discretization.atol": d.atol / 10}
        return [Companion(sets, 0.1, 1.0, _what(sets)), space]
    p = TIME_ORDER[d.integrator]
    # finer: dt / 2 at fixed steps, a quarter of the error adaptively; else 4 times the error
    factor = (0.25 if d.adaptive else 0.5**p) if finer else 4.0
    tsets, a_t = _time_sets(d, factor, p)
    time_part = Companion(tsets, a_t, 1.0, _what(tsets))
    check = []  # (a finer fixed step: 2 dt for the observed order, :func:`time_order_check`)
    if finer and not d.adaptive:
        csets = {"discretization.time_step": 2.0 * d.time_step}
        check = [Companion(csets, 2.0**p, 1.0, _what(csets), order_check=True)]
    if nc >= n:  # two elements: no coarser mesh, the spatial part is not estimated
        return [replace(time_part, a_space=None), *check]
    if finer:  # the refined rerun (time), and the mesh coarsened at the run's step
        ssets = {"discretization.elements": nc}
        return [time_part, Companion(ssets, 1.0, (n / nc) ** q, _what(ssets)), *check]
    ssets = {**tsets, "discretization.elements": nc}
    return [time_part, Companion(ssets, a_t, (n / nc) ** q, _what(ssets))]


def decision_companion(scene: Scene, kind: str) -> Companion | None:
    """The temporal companion one level finer of an adaptive FE arch (its whole run's error).

    Through a snap the companion at 8 x the tolerance is outside the asymptotic range: on the
    shipped arch and B's beam its error is 1.3-2.3 times the run's where tol^(2/3) says 4,
    while from tol / 8 to tol the factor is 3.2-5.4 (``python -m runs.studies.arch_tolerance``,
    README). So the temporal
    error up to the snap decision (what an arch's target is checked against) is taken from a
    companion at tol / 8, and so is the error after it, unscaled (:func:`estimate`); the
    coarser pair still gives the space part. None where this does not apply (cantilevers,
    fixed steps, the MoL).
    """
    d = scene.discretization
    if kind != "fe" or scene.support.kind != "arch" or not d.adaptive:
        return None
    tsets, a_t = _time_sets(d, 0.25, TIME_ORDER[d.integrator])
    return Companion(tsets, a_t, 1.0, _what(tsets))


def companion_scene(scene: Scene, comp: Companion) -> Scene:
    """The companion's scene: its overrides, no estimate or outcome check of its own."""
    new = replace(
        scene.discretization,
        error_estimate=False,
        outcome_check=False,
        **{k.split(".", 1)[1]: v for k, v in comp.sets.items()},
    )
    return replace(scene, discretization=new, output=replace(scene.output, fields=["timeseries"]))


# --- combining the run and its companions ------------------------------------------------------


def _parts(y, ys, comps):
    """(e_time, e_space) of a quantity from the run's value y and the companions' ys.

    Arrays (time series on common times) or floats. Two companions (the cantilever pair):
    solved exactly. One: the whole difference as one error with the conservative factor
    (the part not estimated is None).
    """
    if len(comps) == 2:  # y_j - y = (a_t,j - 1) e_time + (a_s,j - 1) e_space, j = 1, 2
        (c1, c2), (y1, y2) = comps, ys
        m = np.array([[c1.a_time - 1.0, c1.a_space - 1.0], [c2.a_time - 1.0, c2.a_space - 1.0]])
        inv = np.linalg.inv(m)
        d1, d2 = y1 - y, y2 - y
        return inv[0, 0] * d1 + inv[0, 1] * d2, inv[1, 0] * d1 + inv[1, 1] * d2
    (c,), (y1,) = comps, ys
    a = [x for x in (c.a_time, c.a_space) if x is not None]
    k = min(a, key=lambda x: abs(x - 1.0))  # the factor closest to 1: the larger bound
    e = (y1 - y) / (k - 1.0)
    return (e, None) if c.a_time is not None else (None, e)


def time_order_check(y, y_fine, y_coarse, order: int) -> dict:
    """The observed temporal order from the run and companions at dt / 2 and 2 dt (one mesh).

    In the asymptotic range max |Y_2dt - Y| / max |Y - Y_dt/2| = 2^p; the run is taken as
    inside it if the observed order is at least p - :data:`ORDER_SLACK`.

    Returns:
        {"time_order_observed" (None where a difference vanishes), "time_in_range"}.
    """
    num = float(np.max(np.abs(np.asarray(y_coarse) - y)))
    den = float(np.max(np.abs(np.asarray(y) - y_fine)))
    if num <= 0.0 or den <= 0.0:
        return {"time_order_observed": None, "time_in_range": True}
    p_obs = math.log2(num / den)
    return {"time_order_observed": p_obs, "time_in_range": bool(p_obs >= order - ORDER_SLACK)}


def _max_abs(x) -> float | None:
    return None if x is None else float(np.max(np.abs(x)))


def _sum(a, b):
    if a is None:
        return b
    return a if b is None else a + b


ENVELOPE_WINDOW = 0.3
"""Half-width, in t*, of the window around a crossing where the error's envelope is taken:
about a period of the rod's second bending mode, the ringing of which the error carries."""


def crossing_error(t, y, e, t_cross: float, window: float) -> float:
    """The error [s] of the time at which y crosses a level, from the estimated error e(t) of y.

    Linearized: |e| / |y'| at the crossing. Where e(t) oscillates (a ringing mode whose phase
    the companions do not reproduce exactly), its value at one instant is uncertain by a
    fraction of its local amplitude, so |e| at the crossing is taken as at least a third of
    max |e| within ``window`` [s]: a crossing at a zero of the estimated e is not read as
    exact. A floor, not a sum: with the true error A sin(phase) and the envelope A right,
    the floor A / 3 is never optimistic by more than 3, and a sum |e| + A / 3 made the
    estimate pessimistic by more than 3 wherever |sin(phase)| < 1/6 (the shipped straight
    beam's C_c at 1e-3: 3.4).
    """
    t, y, e = (np.asarray(a, float) for a in (t, y, e))
    i = int(np.clip(np.searchsorted(t, t_cross), 1, t.size - 1))
    slope = abs((y[i] - y[i - 1]) / (t[i] - t[i - 1]))
    m = np.abs(t - t_cross) <= window
    local = abs(float(np.interp(t_cross, t, e)))
    if m.any():
        local = max(local, float(np.max(np.abs(e[m]))) / 3.0)
    return math.inf if slope == 0 else local / slope


def crossing_sampling_error(t, Ym, t_cross: float | None) -> float:
    """Interpolation error [s] of a crossing time read linearly between output rows.

    Linear interpolation of Ym between rows dt_out apart misplaces a crossing by about
    (dt_out^2 / 8) |Ym''| / |Ym'| (second differences of the rows there); 0 without a crossing
    or with fewer than four rows.
    """
    t, Ym = np.asarray(t, float), np.asarray(Ym, float)
    if t_cross is None or t.size < 4:
        return 0.0
    i = int(np.clip(np.searchsorted(t, t_cross) - 1, 1, t.size - 3))
    dt = t[i + 1] - t[i]
    d1 = (Ym[i + 1] - Ym[i]) / dt
    d2 = max(
        abs(Ym[i + 1] - 2 * Ym[i] + Ym[i - 1]) / (t[i] - t[i - 1]) ** 2,
        abs(Ym[i + 2] - 2 * Ym[i + 1] + Ym[i]) / (t[i + 2] - t[i + 1]) ** 2,
    )
    return 0.0 if d1 == 0 else float(dt * dt / 8.0 * d2 / abs(d1))


SCALARS = {"cantilever": ("C_c", "Omega_c", "t_c"), "arch": ("t_snap",)}
"""The scalar headline numbers of each support, with error bars."""


def estimate(
    scene: Scene,
    kind: str,
    columns: dict,
    summary: dict,
    comps: list[Companion],
    runs: list[dict],
    finer: bool = False,
    window: float | None = None,
    decision: tuple[Companion, dict] | None = None,
) -> dict:
    """The error estimate of a run from its companions' results.

    Args:
        scene: the run's (resolved) scene.
        kind: "fe" or "mol".
        columns: the run's time series (``t``, ``Ym``, ``C``, ``Omega``).
        summary: the run's summary (C_c, Omega_c, t_c, direction, onset, t_snap, snapped).
        comps: the companions (:func:`companions`).
        finer: the companions are one level finer (else the coarser pair).
        runs: for each companion, {"columns": its columns, "summary": its scalars} (the same
            keys as ``summary``), or {"error": text} if it failed.
        window: arches: estimate max |dYm| also up to this time [s] (the snap decision).
        decision: (companion, its run) of :func:`decision_companion`: the temporal error
            from it instead of the coarser pair, up to the decision as (Y - Y_f) / (1 -
            a_time), t_snap's from its own snap time the same way (with its "summary"),
            after the decision as |Y - Y_f| unscaled (past an arrest
            there is no asymptotic range for a factor to assume: measured, a run one level
            finer was sometimes further from a resolved one than the run itself, README); the
            coarser pair's values stay as ``max_dYm_to_decision_coarse`` and
            ``max_dYm_coarse``. A companion that stops before the run's end (``t_end``)
            leaves the whole run's value to the coarser pair.

    Returns:
        The summary's ``estimate``: {"max_dYm", "max_dYm_time", "max_dYm_space", per scalar
        its error (None: not resolved), "resolved" (False where a companion disagrees on the
        direction, the onset kind or the snap), "companions", "note"}.
    """
    out = {"companions": [c.what for c in comps], "kind": "finer" if finer else "coarser"}
    failed = [r["error"] for r in runs if "error" in r]
    if failed:
        out.update(max_dYm=None, resolved=False, note="a companion run failed: " + failed[0])
        return out
    t = np.asarray(columns["t"], float)
    y = np.asarray(columns["Ym"], float)
    all_runs, pairs = runs, list(zip(comps, runs, strict=True))  # (all decide "resolved")
    checks = [(c, r) for c, r in pairs if c.order_check]
    comps = [c for c, _ in pairs if not c.order_check]
    runs = [r for c, r in pairs if not c.order_check]
    ys = [np.interp(t, r["columns"]["t"], r["columns"]["Ym"]) for r in runs]
    if checks:  # (the finer time companion is the first: :func:`companions`)
        ((cc, rc),) = checks
        p = round(math.log2(cc.a_time))
        out.update(
            time_order_check(y, ys[0], np.interp(t, rc["columns"]["t"], rc["columns"]["Ym"]), p)
        )
        if out["time_order_observed"] is not None:  # Y - Y_dt/2 = (1 - 2^-p_obs) e
            p_eff = min(max(out["time_order_observed"], p - ORDER_SLACK), p)
            comps = [replace(comps[0], a_time=2.0**-p_eff), *comps[1:]]
    e_t, e_s = _parts(y, ys, comps)
    e = _sum(e_t, e_s)
    out.update(max_dYm=_max_abs(e), max_dYm_time=_max_abs(e_t), max_dYm_space=_max_abs(e_s))
    e_decision = None  # the error up to the decision from the finer companion
    if window is not None:
        m = t <= window + 1e-12
        out["max_dYm_to_decision"] = _max_abs(e[m])
        out["t_decision"] = window
        if decision is not None:
            comp, run = decision
            out["decision_companion"] = comp.what
            if "error" in run:
                out.update(
                    max_dYm_to_decision=None,
                    resolved=False,
                    note="the decision companion failed: " + run["error"],
                )
                return out
            tf, yf = (np.asarray(run["columns"][k], float) for k in ("t", "Ym"))
            m &= t <= tf[-1] + 1e-12
            d_f = np.interp(t, tf, yf) - y
            e_decision = d_f[m] / (comp.a_time - 1.0)
            if e_s is not None:
                e_decision = e_decision + e_s[m]
            out["max_dYm_to_decision_coarse"] = out["max_dYm_to_decision"]
            out["max_dYm_to_decision"] = _max_abs(e_decision)
            if tf[-1] >= t[-1] - 1e-12:  # the whole run: after the decision, unscaled
                after = t > window + 1e-12
                e_after = np.abs(d_f[after])
                if e_s is not None:
                    e_after = e_after + np.abs(e_s[after])
                out["max_dYm_coarse"] = out["max_dYm"]
                out["max_dYm_after_decision"] = _max_abs(e_after) if after.any() else 0.0
                out["max_dYm"] = max(out["max_dYm_to_decision"], out["max_dYm_after_decision"])
    resolved = True
    support = scene.support.kind
    sampling = {}
    if support == "cantilever":
        t_c = summary.get("t_c")
        if t_c is None:
            out.update(C_c=None, Omega_c=None, t_c=None)
            if any(r["summary"].get("t_c") is not None for r in all_runs):
                resolved = False
        else:
            dt = crossing_error(t, y, e, t_c, ENVELOPE_WINDOW * scene.groups().t_star)
            st = crossing_sampling_error(t, y, t_c)
            i = min(max(int(np.searchsorted(t, t_c)), 0), t.size - 1)
            out["t_c"], sampling["t_c"] = dt + st, st
            for key, col in (("C_c", "C"), ("Omega_c", "Omega")):
                rate = abs(float(np.gradient(np.asarray(columns[col], float), t)[i]))
                out[key], sampling[key] = (dt + st) * rate, st * rate
            if any(r["summary"].get("t_c") is None for r in all_runs):
                resolved = False
        for key in ("direction", "onset"):
            if any(r["summary"].get(key) != summary.get(key) for r in all_runs):
                resolved = False
    else:
        t_snap = summary.get("t_snap")
        if t_snap is None:
            out["t_snap"] = None
        else:
            depth = -np.sign(y[0]) * y
            st = crossing_sampling_error(t, depth, t_snap)
            ts_f = (decision[1].get("summary") or {}).get("t_snap") if decision else None
            if ts_f is not None:
                # through the snap the finer companion is the one in range (the snap time
                # can follow the decision, the last chord crossing, by a few ms), and its own
                # snap time is compared, not e(t) / Ym' at the run's: across a snap of a few
                # ms the slope between output rows is a chord, and that linearization was
                # optimistic by 3 on the shipped arch (README); the mesh's part from the pair
                ts = [r["summary"].get("t_snap") for r in runs]
                e_space = 0.0
                if e_s is not None and None not in ts:
                    e_space = abs(_parts(t_snap, ts, comps)[1] or 0.0)
                dt = abs(ts_f - t_snap) / abs(decision[0].a_time - 1.0) + e_space
            else:
                dt = crossing_error(
                    t, depth, -np.sign(y[0]) * e, t_snap, ENVELOPE_WINDOW * scene.groups().t_star
                )
            out["t_snap"], sampling["t_snap"] = dt + st, st
        finals = [r["summary"] for r in all_runs]
        if decision is not None and "summary" in decision[1]:
            finals.append(decision[1]["summary"])
        if any(
            f.get("snapped_first_passage") != summary.get("snapped_first_passage") for f in finals
        ):
            resolved = False
    out["sampling"] = sampling
    out["resolved"] = resolved
    if kind == "mol":
        out["note"] = (
            "spatial error only (the MoL's Radau error at rtol is not estimated)"
            if comps[0].a_space is not None
            else "temporal error only (Radau at rtol / 10; the spatial error is not estimated)"
        )
    return out


def target_error(est: dict, scene: Scene) -> float | None:
    """The estimated error the accuracy target is checked against.

    max |dYm| over the run; for arches up to the snap decision (after an arrest the ringing is
    not converged at any affordable cost, README).
    """
    if scene.support.kind == "arch" and est.get("max_dYm_to_decision") is not None:
        return est["max_dYm_to_decision"]
    return est.get("max_dYm")


def target_met(est: dict, scene: Scene, target: float) -> bool | None:
    """Whether the estimate says the run meets ``target`` (None: no estimate).

    Not met where the run is outside the asymptotic range in time (``time_in_range``): its
    estimate may then be optimistic, whatever it says.
    """
    err = target_error(est, scene)
    if err is None:
        return None
    return bool(err <= target and est.get("time_in_range", True))


# --- accuracy on demand ------------------------------------------------------------------------


def refine_choice(scene: Scene, kind: str, est: dict, auto: tuple[str, ...]) -> Scene | None:
    """The next choice after a run whose estimate missed the target (None: nothing to refine).

    With both parts estimated: the mesh gets a fifth of the target, the time step (or
    tolerance) the rest, each part refined by its order only if it is above its share. With
    one part only (a two-element mesh; the MoL): both by the same factor. A run outside the
    asymptotic range in time (``time_in_range`` false) has its step at least halved.
    """
    d = scene.discretization
    A = SAFETY * d.accuracy
    err = target_error(est, scene)
    if err is None or not auto:
        return None
    e_t, e_s = est.get("max_dYm_time"), est.get("max_dYm_space")
    if e_t is None or e_s is None:
        e_t = e_s = err  # one part not estimated: scale both
        share_s = share_t = A
    else:
        e_t, e_s = e_t or 0.0, e_s or 0.0
        share_s = SPACE_BUDGET * A
        share_t = A - min(e_s, share_s)
    sets = {}
    q = space_order(d.elements, kind)
    if "elements" in auto and e_s > share_s:
        f = min((share_s / e_s) ** (1.0 / q), MIN_REFINEMENT)
        sets["elements"] = _mult4(d.elements / f)
    if kind == "fe":
        p = TIME_ORDER[d.integrator]
        out_of_range = est.get("time_in_range") is False
        if e_t > share_t or out_of_range:
            f = min((share_t / e_t) ** (1.0 / p) if e_t > 0 else 1.0, MIN_REFINEMENT)
            if out_of_range:  # (the estimate is not to be trusted: at least the dt / 2 tried)
                f = min(f, 0.5)
            if d.adaptive and "tolerance" in auto:
                sets["tolerance"] = d.tolerance * f ** (p + 1)
            elif not d.adaptive and "time_step" in auto:
                sets["time_step"] = d.time_step * f
    if not sets:
        return None
    return replace(scene, discretization=replace(d, **sets))


# --- numbers with their error bars ---------------------------------------------------------------


def plus_minus(value: float | None, error: float | None, unit: str = "") -> str:
    """A number with its error bar, e.g. ``7.9135 ± 0.0003``.

    The error to one significant digit (two if it starts with 1), the value to the same
    decimal place; "none" without a value, no ± without an error.
    """
    if value is None:
        return "none"
    u = f" {unit}" if unit else ""
    if error is None or not math.isfinite(error):
        return f"{value:.4g}{u}"
    if error == 0:
        return f"{value:.6g} ± 0{u}"
    exp = math.floor(math.log10(abs(error)))
    lead = abs(error) / 10.0**exp
    digits = 1 if lead >= 1.95 else 2
    dec = max(0, digits - 1 - exp)
    if dec == 0:
        return f"{value:.0f} ± {error:.0f}{u}" if exp < 5 else f"{value:.4g} ± {error:.1g}{u}"
    return f"{value:.{dec}f} ± {error:.{dec}f}{u}"
