"""Critical values by bracketing and bisection, on top of the sweep's point store.

The onset of buckling (the C or Omega where |Ym| first reaches 0.15) is already a per-run
quantity (``postprocess.metrics.onset``). What needs many runs is a threshold in a *scene
parameter*, found here by bisection on one scalar key, e.g. ``loading.alpha`` (the Euler
number E = (C/Omega^2) alpha):

``direction``
    the buckling direction: the sign of Ym where |Ym| first reaches 0.15, else the sign of the
    final Ym (0 if the rod did not move). Its switch in E is where a curved cantilever stops
    buckling with its curvature and starts buckling against it (main text Fig. 3).
``snapped``
    whether an arch snapped in the settled reading: the mean Ym over the final hold lies in
    the other well (``postprocess.metrics.snap_outcome``), so a snap that comes back during
    the ringing does not count.
``first-passage``
    whether an arch snapped in the first-passage reading: it entered the other well at all.

For the two snap criteria a run whose outcome is not resolved (``outcome_resolved`` false in its
record: the coarser rerun of the outcome check disagrees, ``runs.run.outcome.outcome_resolved``) is
rerun one level finer (``runs.run.companions.refinement``), up to ``MAX_REFINEMENTS`` times, and the
first resolved label is taken; a label still unresolved then is used and counted in the result's
``unresolved``. Its runs check one level each (``discretization.outcome_levels = 1`` unless the
overrides say otherwise): the bisection's reruns are the level-by-level refinement that a single
run does in its check (``runs.run.outcome_levels``), kept as points of their own.
``onset``
    whether the rod *buckled* within the run: |Ym| reached 0.15 and stayed above it while the
    load did not fall (``postprocess.metrics.classify_onset``; e.g. the smallest constant
    Omega, or the largest damping, that buckles the rod within the simulated time). A run
    whose only crossings are transient swings (|Ym| back below 0.15 at the same or a higher
    load) counts as *no* onset; every bisection reports in ``transients`` how many of its runs
    had a transient first crossing, whatever the criterion.

Every evaluation goes through :class:`runs.sweep.points.PointEvaluator`, i.e. the same
``DIR/points/<hash>.json`` store as a grid sweep: a bisection reuses the grid's runs (and vice
versa) whenever a value coincides, and an interrupted bisection resumes from its stored runs.

Method: the criterion's label is evaluated at ``scan`` (>= 2) evenly spaced values in [lo, hi];
the first pair of neighbours with different labels is the initial bracket, which is halved until
it is no wider than ``tol``. The final bracket [lo, hi] always has label(lo) = the label at the
scan's low end and label(hi) != label(lo): it encloses the *first* change of the label from the
low end. If the scan sees no change the status is ``no_change`` (widen the range or raise
``scan``); more than one change in the scan is reported in ``changes`` (the threshold is not
unique in the range).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from runs.errors import SceneError
from runs.run.companions import refinement
from runs.sweep.points import PointEvaluator, SweepContext, base_scene_data, validate_axes

# --- criteria: a run's stored result -> a label -----------------------------------------------


class CriterionError(ValueError):
    """The criterion cannot be decided for a run (it failed, or lacks the quantity)."""


def label_direction(result: dict) -> int:
    """The sign of the buckling direction, else of the final Ym (0 if the rod did not move)."""
    d = result.get("direction")
    if d is not None and not (isinstance(d, float) and math.isnan(d)):
        return int(np.sign(d))
    ym = result.get("Ym_final")
    if ym is None or (isinstance(ym, float) and math.isnan(ym)):
        raise CriterionError("direction: the run has neither a buckling direction nor Ym_final")
    return int(np.sign(ym))


def label_snapped(result: dict) -> bool:
    """Whether the arch snapped and stayed (the settled reading), from ``snapped``."""
    s = result.get("snapped")
    if s is None:
        raise CriterionError("snapped: the run has no snapping result (arches only)")
    return bool(s)


def label_first_passage(result: dict) -> bool:
    """Whether the arch entered the other well at all (the first-passage reading)."""
    s = result.get("snapped_first_passage")
    if s is None:
        raise CriterionError("first-passage: the run has no snapping result (arches only)")
    return bool(s)


def label_onset(result: dict) -> bool:
    """Whether the rod buckled within the run (a lasting |Ym| = 0.15 crossing; not a transient).

    Raises:
        CriterionError: a record without the onset classification (a custom evaluator that
            does not keep ``onset`` and ``C_c_buckling``, see ``runs.sweep.points.METRICS``).
    """
    if "onset" not in result:
        raise CriterionError(
            "onset: the run's record has no onset classification (keep "
            "'onset' and 'C_c_buckling' of the summary)"
        )
    return result.get("C_c_buckling") is not None


CRITERIA: dict[str, Callable[[dict], Any]] = {
    "direction": label_direction,
    "snapped": label_snapped,
    "first-passage": label_first_passage,
    "onset": label_onset,
}

SNAP_CRITERIA = ("snapped", "first-passage")
OUTCOME_LEVELS = "discretization.outcome_levels"
"""Set to 1 on a snap bisection's points (unless given): :data:`MAX_REFINEMENTS` is its budget.
(The budget of the check, not a refinement: ``sweep.csv``'s ``refined`` leaves it out.)"""
MAX_REFINEMENTS = 3
"""Reruns, each one level finer, of a point whose snap outcome is not resolved."""


@dataclass(frozen=True)
class BisectSpec:
    """``--bisect key=lo:hi:tol``: bracket + bisect ``key`` for a change of ``criterion``."""

    key: str
    lo: float
    hi: float
    tol: float
    criterion: str = "direction"
    scan: int = 2
    max_runs: int = 60


# --- bracketing and bisection -----------------------------------------------------------------


@dataclass
class CriticalResult:
    """A bisection's outcome: the final bracket [lo, hi] and how it was found.

    ``estimate`` is the bracket's midpoint; ``n_runs`` counts evaluations (stored or not),
    ``n_new`` those computed afresh; ``transients`` the runs whose first |Ym| = 0.15 crossing
    was a transient swing (not counted as onsets by ``onset``); ``history`` lists (value,
    label, point hash).
    """

    key: str
    criterion: str
    tol: float
    lo: float | None = None
    hi: float | None = None
    estimate: float | None = None
    label_lo: Any = None
    label_hi: Any = None
    n_runs: int = 0
    n_new: int = 0
    changes: int = 0
    transients: int = 0  # runs whose first |Ym| = 0.15 crossing was a transient swing
    unresolved: int = 0  # snap criteria: values whose outcome stayed unresolved
    status: str = "ok"  # ok | no_change | failed | max_runs
    error: str | None = None
    history: list = field(default_factory=list)


def bracket_and_bisect(
    label_at: Callable[[float], tuple[Any, str | None]],
    lo: float,
    hi: float,
    tol: float,
    scan: int = 2,
    max_runs: int = 60,
    key: str = "x",
    criterion: str = "label",
) -> CriticalResult:
    """Find where ``label_at(x)[0]`` first changes from its value at ``lo``, to ``tol``.

    ``label_at(x)`` returns (label, point hash); it raises :class:`CriterionError` when the
    label cannot be decided (the result is then ``failed``, with the bracket reached so far).
    """
    res = CriticalResult(key=key, criterion=criterion, tol=tol, lo=lo, hi=hi)

    def lab(x):
        if res.n_runs >= max_runs:
            raise _MaxRuns
        res.n_runs += 1
        v, h = label_at(x)
        res.history.append((x, v, h))
        return v

    try:
        xs = [float(x) for x in np.linspace(lo, hi, scan)]
        labels = [lab(x) for x in xs]
        res.changes = sum(a != b for a, b in zip(labels, labels[1:], strict=False))
        j = next((i for i in range(len(xs) - 1) if labels[i] != labels[i + 1]), None)
        if j is None:
            res.status = "no_change"
            res.label_lo = res.label_hi = labels[0]
            res.lo, res.hi = xs[0], xs[-1]
            return res
        a, b, la, lb = xs[j], xs[j + 1], labels[j], labels[j + 1]
        res.lo, res.hi, res.label_lo, res.label_hi = a, b, la, lb
        while b - a > tol:
            m = 0.5 * (a + b)
            lm = lab(m)
            if lm == la:
                a = m
            else:
                b, lb = m, lm
            res.lo, res.hi, res.label_hi = a, b, lb
        res.estimate = 0.5 * (a + b)
    except CriterionError as exc:
        res.status, res.error = "failed", str(exc)
    except _MaxRuns:
        res.status = "max_runs"
        res.error = f"stopped after {max_runs} runs with bracket width {res.hi - res.lo:.3g}"
    if res.estimate is None and res.label_lo is not None:
        res.estimate = 0.5 * (res.lo + res.hi)
    return res


class _MaxRuns(Exception):
    pass


def find_critical(ev, overrides: dict, spec) -> tuple[CriticalResult, list[dict]]:
    """Bisect ``spec.key`` at the grid point ``overrides`` with evaluator ``ev``.

    ``ev`` is a :class:`runs.sweep.points.PointEvaluator` (so every run is stored and reused) and
    ``spec`` a :class:`BisectSpec`. Returns the result and the point records used.
    """
    criterion = CRITERIA[spec.criterion]
    records: list[dict] = []
    fresh0 = ev.fresh

    unresolved = []

    # (snap criteria: the bisection refines level by level itself, so its runs check one level)
    one_level = {OUTCOME_LEVELS: 1} if spec.criterion in SNAP_CRITERIA else {}

    def label_at(x):
        point = {**one_level, **overrides, spec.key: x}
        for level in range(MAX_REFINEMENTS + 1):
            rec, _ = ev.point(point)
            records.append(rec)
            if rec["status"] != "ok":
                raise CriterionError(f"{spec.key} = {x:.10g}: run failed: {rec['error']}")
            result = rec.get("result") or {}
            if spec.criterion not in SNAP_CRITERIA or result.get("outcome_resolved") is not False:
                break
            if level == MAX_REFINEMENTS:
                unresolved.append(x)
                break
            _, scene, _ = ev.resolve(point)
            point = {**point, **refinement(scene, ev.ctx.solver)}
        try:
            return criterion(result), rec["hash"]
        except CriterionError as exc:
            raise CriterionError(f"{spec.key} = {x:.10g}: {exc}") from None

    res = bracket_and_bisect(
        label_at,
        spec.lo,
        spec.hi,
        spec.tol,
        spec.scan,
        spec.max_runs,
        key=spec.key,
        criterion=spec.criterion,
    )
    res.n_new = ev.fresh - fresh0
    res.unresolved = len(unresolved)
    res.transients = sum((r.get("result") or {}).get("onset") == "transient" for r in records)
    return res, records


def find_threshold(
    scene,
    key: str,
    lo: float,
    hi: float,
    tol: float,
    criterion: str = "direction",
    sets=(),
    solver: str | None = None,
    out=None,
    evaluate=None,
    scan: int = 2,
    overrides: dict | None = None,
) -> CriticalResult:
    """One bisection from Python: ``scene`` (file, shipped name, Scene or dict) + ``sets``.

    Runs are stored in ``out`` (a sweep directory; a temporary one if None), so calling this
    again, or a ``gyrorod sweep`` into the same ``out``, reuses them.
    """
    import tempfile

    base, name = base_scene_data(scene, sets)
    spec = BisectSpec(key, float(lo), float(hi), float(tol), criterion, scan)
    if criterion not in CRITERIA:
        raise SceneError(f"--criterion {criterion!r}: allowed one of {', '.join(CRITERIA)}")
    validate_axes(base, [], name, spec)
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory()
        out = tmp.name
    try:
        ctx = SweepContext(
            base=base,
            name=name,
            solver=solver or base["solver"]["kind"],
            out=str(out),
            evaluate=evaluate,
        )
        res, _ = find_critical(PointEvaluator(ctx), dict(overrides or {}), spec)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return res
