"""Error bars for a run's headline numbers, from the differences to its companion runs.

The FE solver's errors behave like e = e_time + e_space with e_time ~ K_t dt^p (p = 2,
generalized-alpha) and e_space ~ K_s N^-q (q = 4: P2 positions at the mesh nodes, where Ym is
read when N is even; 3 at a P2 midpoint node, N odd). A companion run (``runs.run.companions``)
differs from the run in known ratios, so its error is a_t e_time + a_s e_space with known
factors a; differences of the time series (and of the scalars read off them: C_c, Omega_c,
t_c, t_snap) then give the errors themselves:

- FE (cantilevers and arches alike; coarser, so cheap): one companion at 2 dt (a_t = 4,
  a_s = 1) and one at 2 dt and N / 2 (a_s = 16 at even N): e_time = (Y_2dt - Y) / 3,
  e_space = (Y_2dt,N/2 - Y_2dt) / 15, as time series; e = e_time + e_space. Each part is
  reported, so a user sees which knob to turn. For arches the first companion is also the
  outcome check's rerun one level coarser, run once.
- the MoL (the reference solver): a companion at N / 2 (second order in N, a = 4); its
  temporal error (Radau at rtol) is not estimated (it is orders below at rtol 1e-8).

Adaptive FE steps: the tolerance scales by 8 for a factor 4 (global error ~ tol^(2/3)).
Adaptive FE arches: through a snap the companion at 8 x the tolerance is outside that range,
so the temporal error comes from a companion one level finer (tol / 8): up to the snap
decision as 4/3 (Y - Y_tol/8); after it (the arrest's ringing, in no asymptotic range at any
affordable tolerance) as the difference |Y - Y_tol/8| itself, with no factor that assumes an
order. Crossing times (t_c, t_snap) are interpolated between output rows; the interpolation
error of a crossing, (dt_out^2 / 8) |Ym''| / |Ym'|, is added (it is common to the run and its
companions, so their differences do not see it).

When it can be wrong: outside the asymptotic range (a companion that buckles the other way,
snaps differently or fails: the affected numbers are reported as unresolved, None), where the
order is lower than assumed (a sudden start, jerk_time = 0, makes generalized-alpha first
order: the time part is then underestimated by a factor up to 3), and where the time and space
parts cancel in the run but not in the companions.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, replace

import numpy as np

from runs.run.companions import ORDER_SLACK, Companion
from runs.scene.choice import MIN_ELEMENTS_PER_TURN, natural_turns
from runs.scene.model import Scene


@dataclass
class CompanionRun:
    """What a companion run gave: its time series and headline scalars, or why it failed.

    Attributes:
        columns: its time-series columns (``t``, ``Ym``, ...), None if it failed.
        scalars: the headline numbers read off them (the run's summary keys: C_c, t_c,
            direction, onset, t_snap, snapped_first_passage, ...), None until read.
        error: why it failed (its solver's or scene's error), None if it ran.
    """

    columns: dict | None = None
    scalars: dict | None = None
    error: str | None = None


@dataclass
class OrderCheck:
    """The observed temporal order from the run and its companions at dt / 2 and 2 dt."""

    time_order_observed: float | None  # None where a difference vanishes
    time_in_range: bool


@dataclass(frozen=True)
class CurvatureCheck:
    """Whether the estimate's coarsest mesh resolves the rod's natural curvature.

    Attributes:
        natural_turns: the turns of kappa0 along the rod (``runs.scene.choice.natural_turns``).
        coarsest_elements: the fewest elements of the run and its companions.
        space_in_range: at least ``MIN_ELEMENTS_PER_TURN`` of them per turn; else the spatial
            error is outside its asymptotic range and the target is not met, whatever the
            estimate says.
    """

    natural_turns: float
    coarsest_elements: int
    space_in_range: bool


def curvature_check(scene: Scene, comps: list[Companion]) -> CurvatureCheck | None:
    """The :class:`CurvatureCheck` of a run and its companions (None: a straight rod)."""
    turns = natural_turns(scene)
    if turns <= 0.0:
        return None
    n = scene.discretization.elements
    assert n is not None, "an estimate of a scene with its keys chosen"
    coarsest = min([n, *(int(c.sets.get("discretization.elements", n)) for c in comps)])
    return CurvatureCheck(turns, coarsest, coarsest >= MIN_ELEMENTS_PER_TURN * turns)


@dataclass
class DecisionError:
    """An arch's error up to the snap decision (and, from a finer companion, after it).

    Attributes:
        max_dYm_to_decision: max |dYm| up to ``t_decision`` (None: its companion failed).
        t_decision: the snap decision [s] (``runs.run.outcome.outcome_resolved``).
        decision_companion: the finer companion's overrides (None: the coarser pair's).
        max_dYm_to_decision_coarse: the coarser pair's value, when the finer one replaced it.
        max_dYm_coarse, max_dYm_after_decision: the coarser pair's whole-run value and the
            finer companion's after the decision, when it reached the run's end.
        max_dYm_space_to_decision: the spatial part up to the decision (None: not estimated).
    """

    max_dYm_to_decision: float | None
    t_decision: float
    decision_companion: str | None = None
    max_dYm_to_decision_coarse: float | None = None
    max_dYm_coarse: float | None = None
    max_dYm_after_decision: float | None = None
    max_dYm_space_to_decision: float | None = None

    def entries(self) -> dict:
        """The summary keys (the optional ones only where they apply)."""
        out = {"max_dYm_to_decision": self.max_dYm_to_decision, "t_decision": self.t_decision}
        for k in (
            "decision_companion",
            "max_dYm_to_decision_coarse",
            "max_dYm_coarse",
            "max_dYm_after_decision",
            "max_dYm_space_to_decision",
        ):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out


@dataclass
class Estimate:
    """A run's error estimate: the summary's ``estimate``.

    Attributes:
        companions: the companions' overrides as text.
        kind: "finer" or "coarser" companions (None: the companions were interrupted).
        order: the observed temporal order (Radau's finer companions only).
        max_dYm: max |dYm| over the run (None: not resolved).
        max_dYm_time, max_dYm_space: its temporal and spatial parts (None: not estimated);
            ``solved`` says whether the parts were solved for at all.
        decision: arches: the error up to the snap decision.
        headline: the error of each headline number (cantilevers: C_c, Omega_c, t_c; arches:
            t_snap; None: not resolved).
        sampling: the part of each crossing time's error that is the sampling between rows.
        resolved: False where a companion disagrees on the direction, onset kind or snap.
        curvature: whether the coarsest mesh resolves the natural curvature (None: straight).
        note: what the estimate leaves out, or why there is none.
        wall_time: the companions' wall time [s].
    """

    companions: list[str]
    kind: str | None = None
    order: OrderCheck | None = None
    max_dYm: float | None = None
    solved: bool = False
    max_dYm_time: float | None = None
    max_dYm_space: float | None = None
    decision: DecisionError | None = None
    headline: dict = field(default_factory=dict)
    sampling: dict | None = None
    resolved: bool | None = None
    curvature: CurvatureCheck | None = None
    note: str | None = None
    wall_time: float | None = None

    def to_dict(self) -> dict:
        """The summary's ``estimate``: the keys that apply, in the order the summary has."""
        out: dict = {"companions": self.companions}
        if self.kind is not None:
            out["kind"] = self.kind
        if self.order is not None:
            out.update(
                time_order_observed=self.order.time_order_observed,
                time_in_range=self.order.time_in_range,
            )
        out["max_dYm"] = self.max_dYm
        if self.solved:
            out.update(max_dYm_time=self.max_dYm_time, max_dYm_space=self.max_dYm_space)
        if self.decision is not None:
            out.update(self.decision.entries())
        out.update(self.headline)
        if self.curvature is not None:
            out.update(dataclasses.asdict(self.curvature))
        for k in ("sampling", "resolved", "note", "wall_time"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out

    @property
    def to_decision(self) -> float | None:
        """The estimated max |dYm| up to the snap decision (None: no arch, not resolved)."""
        return None if self.decision is None else self.decision.max_dYm_to_decision

    @property
    def time_in_range(self) -> bool:
        """False where the observed temporal order says the run is outside its range."""
        return True if self.order is None else self.order.time_in_range

    @property
    def space_in_range(self) -> bool:
        """False where the coarsest mesh does not resolve the natural curvature."""
        return True if self.curvature is None else self.curvature.space_in_range


def interrupted(comps: list[Companion]) -> Estimate:
    """The estimate of a run whose companions were interrupted (Ctrl-C): none."""
    return Estimate([c.what for c in comps], max_dYm=None, note="interrupted")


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


def time_order_check(y, y_fine, y_coarse, order: int) -> OrderCheck:
    """The observed temporal order from the run and companions at dt / 2 and 2 dt (one mesh).

    In the asymptotic range max |Y_2dt - Y| / max |Y - Y_dt/2| = 2^p; the run is taken as
    inside it if the observed order is at least p - ``runs.run.companions.ORDER_SLACK``.
    """
    num = float(np.max(np.abs(np.asarray(y_coarse) - y)))
    den = float(np.max(np.abs(np.asarray(y) - y_fine)))
    if num <= 0.0 or den <= 0.0:
        return OrderCheck(None, True)
    p_obs = math.log2(num / den)
    return OrderCheck(p_obs, bool(p_obs >= order - ORDER_SLACK))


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
    the floor A / 3 is never optimistic by more than 3, while a sum |e| + A / 3 would be
    pessimistic by more than 3 wherever |sin(phase)| < 1/6.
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


def estimate(
    scene: Scene,
    kind: str,
    columns: dict,
    scalars: dict,
    comps: list[Companion],
    runs: list[CompanionRun],
    finer: bool = False,
    window: float | None = None,
    decision: tuple[Companion, CompanionRun] | None = None,
) -> Estimate:
    """The error estimate of a run from its companions' results.

    Args:
        scene: the run's (resolved) scene.
        kind: "fe" or "mol".
        columns: the run's time series (``t``, ``Ym``, ``C``, ``Omega``).
        scalars: the run's headline numbers (C_c, Omega_c, t_c, direction, onset, t_snap,
            snapped_first_passage: its summary's keys).
        comps: the companions (``runs.run.companions.companions``).
        runs: each companion's result, with its ``scalars`` (the same keys).
        finer: the companions are one level finer (else the coarser pair).
        window: arches: estimate max |dYm| also up to this time [s] (the snap decision).
        decision: (companion, its run) of ``runs.run.companions.decision_companion``: the
            temporal error from it instead of the coarser pair, up to the decision as
            (Y - Y_f) / (1 - a_time), t_snap's from its own snap time the same way, after the
            decision as |Y - Y_f| unscaled (past an arrest there is no asymptotic range for
            a factor to assume); the coarser pair's values stay as
            ``max_dYm_to_decision_coarse`` and ``max_dYm_coarse``. A companion that stops
            before the run's end leaves the whole run's value to the coarser pair.
    """
    out = Estimate([c.what for c in comps], kind="finer" if finer else "coarser")
    out.curvature = curvature_check(scene, comps)
    failed = [r.error for r in runs if r.error is not None]
    if failed:
        out.resolved, out.note = False, "a companion run failed: " + failed[0]
        return out
    t = np.asarray(columns["t"], float)
    y = np.asarray(columns["Ym"], float)
    e, e_s, comps_used, runs_used = _solve(out, t, y, comps, runs)
    if window is not None and not _decision_error(out, t, y, e, e_s, window, decision):
        return out
    if scene.support.kind == "cantilever":
        out.sampling, out.resolved = _cantilever_errors(out, scene, columns, scalars, t, y, e, runs)
    else:
        out.sampling = _snap_time_error(
            out, scene, scalars, t, y, e, e_s, comps_used, runs_used, decision
        )
        finals = [r.scalars or {} for r in runs]
        if decision is not None and decision[1].scalars is not None:
            finals.append(decision[1].scalars)
        first = scalars.get("snapped_first_passage")
        out.resolved = not any(f.get("snapped_first_passage") != first for f in finals)
    if kind == "mol":
        out.note = (
            "spatial error only (the MoL's Radau error at rtol is not estimated)"
            if comps_used[0].a_space is not None
            else "temporal error only (Radau at rtol / 10; the spatial error is not estimated)"
        )
    return out


def _solve(out: Estimate, t, y, comps: list[Companion], runs: list[CompanionRun]):
    """Solve the companions' differences for the error's parts (and the observed order).

    Returns:
        (e, e_space, the companions solved with, their runs): the order check's companion is
        not one of them; its observed order replaces the assumed one (between p - slack and
        p) in the factor of the finer time companion.
    """
    pairs = list(zip(comps, runs, strict=True))
    checks = [(c, r) for c, r in pairs if c.order_check]
    comps = [c for c, _ in pairs if not c.order_check]
    runs = [r for c, r in pairs if not c.order_check]
    ys = [_ym_at(t, r) for r in runs]
    if checks:  # (the finer time companion is the first: companions.companions)
        ((cc, rc),) = checks
        assert cc.a_time is not None
        p = round(math.log2(cc.a_time))
        out.order = time_order_check(y, ys[0], _ym_at(t, rc), p)
        if out.order.time_order_observed is not None:  # Y - Y_dt/2 = (1 - 2^-p_obs) e
            p_eff = min(max(out.order.time_order_observed, p - ORDER_SLACK), p)
            comps = [replace(comps[0], a_time=2.0**-p_eff), *comps[1:]]
    e_t, e_s = _parts(y, ys, comps)
    e = _sum(e_t, e_s)
    out.max_dYm, out.solved = _max_abs(e), True
    out.max_dYm_time, out.max_dYm_space = _max_abs(e_t), _max_abs(e_s)
    return e, e_s, comps, runs


def _ym_at(t, run: CompanionRun) -> np.ndarray:
    """A companion's Ym interpolated at the run's output times ``t``."""
    assert run.columns is not None
    return np.interp(t, run.columns["t"], run.columns["Ym"])


def _decision_error(out: Estimate, t, y, e, e_s, window: float, decision) -> bool:
    """The error up to the snap decision and, from a finer companion, after it.

    Returns False (the estimate ends there, unresolved) if the decision companion failed.
    """
    m = t <= window + 1e-12
    d = out.decision = DecisionError(_max_abs(e[m]), window)
    if e_s is not None:
        d.max_dYm_space_to_decision = _max_abs(e_s[m])
    if decision is None:
        return True
    comp, run = decision
    d.decision_companion = comp.what
    if run.error is not None:
        d.max_dYm_to_decision = None
        out.resolved, out.note = False, "the decision companion failed: " + run.error
        return False
    tf, yf = (np.asarray(run.columns[k], float) for k in ("t", "Ym"))
    m &= t <= tf[-1] + 1e-12
    d_f = np.interp(t, tf, yf) - y
    e_decision = d_f[m] / (comp.a_time - 1.0)
    if e_s is not None:
        e_decision = e_decision + e_s[m]
    d.max_dYm_to_decision_coarse = d.max_dYm_to_decision
    d.max_dYm_to_decision = _max_abs(e_decision)
    if tf[-1] >= t[-1] - 1e-12:  # the whole run: after the decision, unscaled
        after = t > window + 1e-12
        e_after = np.abs(d_f[after])
        if e_s is not None:
            e_after = e_after + np.abs(e_s[after])
        d.max_dYm_coarse = out.max_dYm
        d.max_dYm_after_decision = _max_abs(e_after) if after.any() else 0.0
        assert d.max_dYm_to_decision is not None and d.max_dYm_after_decision is not None
        out.max_dYm = max(d.max_dYm_to_decision, d.max_dYm_after_decision)
    return True


def _cantilever_errors(out: Estimate, scene: Scene, columns, scalars, t, y, e, runs):
    """The errors of C_c, Omega_c and t_c into ``out.headline``: (sampling parts, resolved).

    Not resolved where a companion crosses |Ym| = 0.15 and the run does not (or the other way
    round), or buckles in another direction or with another kind of onset.
    """
    resolved = True
    sampling = {}
    t_c = scalars.get("t_c")
    if t_c is None:
        out.headline.update(C_c=None, Omega_c=None, t_c=None)
        if any((r.scalars or {}).get("t_c") is not None for r in runs):
            resolved = False
    else:
        dt = crossing_error(t, y, e, t_c, ENVELOPE_WINDOW * scene.groups().t_star)
        st = crossing_sampling_error(t, y, t_c)
        i = min(max(int(np.searchsorted(t, t_c)), 0), t.size - 1)
        out.headline["t_c"], sampling["t_c"] = dt + st, st
        for key, col in (("C_c", "C"), ("Omega_c", "Omega")):
            rate = abs(float(np.gradient(np.asarray(columns[col], float), t)[i]))
            out.headline[key], sampling[key] = (dt + st) * rate, st * rate
        if any((r.scalars or {}).get("t_c") is None for r in runs):
            resolved = False
    for key in ("direction", "onset"):
        if any((r.scalars or {}).get(key) != scalars.get(key) for r in runs):
            resolved = False
    return sampling, resolved


def _snap_time_error(out: Estimate, scene: Scene, scalars, t, y, e, e_s, comps, runs, decision):
    """The error of t_snap into ``out.headline``; returns its sampling part.

    With a decision companion its own snap time is compared (through the snap it is the one
    in range, and across a snap of a few ms the slope between output rows is a chord, which
    makes the linearized e(t) / Ym' optimistic); the mesh's part comes from the coarser pair.
    Without one, the linearized error of the crossing.
    """
    t_snap = scalars.get("t_snap")
    if t_snap is None:
        out.headline["t_snap"] = None
        return {}
    depth = -np.sign(y[0]) * y
    st = crossing_sampling_error(t, depth, t_snap)
    ts_f = (decision[1].scalars or {}).get("t_snap") if decision else None
    if ts_f is not None:
        ts = [(r.scalars or {}).get("t_snap") for r in runs]
        e_space = 0.0
        if e_s is not None and None not in ts:
            e_space = abs(_parts(t_snap, ts, comps)[1] or 0.0)
        dt = abs(ts_f - t_snap) / abs(decision[0].a_time - 1.0) + e_space
    else:
        dt = crossing_error(
            t, depth, -np.sign(y[0]) * e, t_snap, ENVELOPE_WINDOW * scene.groups().t_star
        )
    out.headline["t_snap"] = dt + st
    return {"t_snap": st}
