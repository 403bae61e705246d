"""Mesh- and time-step-convergence studies of a user's scene (``gyrorod convergence``).

Runs the scene at each level of a ladder (elements, or time steps), compares a time series of
one quantity against the finest level (or a Richardson extrapolation of the three finest), and
reports per level the error (max over the run, in the quantity's unit), the observed order
between consecutive levels, the least-squares order over all levels and the wall time, as a
printed table, a CSV and a log-log plot (PNG and PDF) with the fitted order and a slope guide.
A Richardson reference assumes an order, so the orders measured against it are circular; the
table, the CSV and the plot say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from postprocess.metrics import fitted_order, observed_orders
from runs.run import run_scene
from runs.scene import Scene, SceneError, apply_overrides, scene_from_dict

QUANTITIES = {
    "Ym": ("Ym",),  # midpoint deflection y(L/2)/L
    "tip": ("tip_x", "tip_y"),  # inner-end position, m
    "N": ("N_clamp_x", "N_clamp_y"),  # clamp reaction, N
}
UNITS = {"Ym": "1", "tip": "m", "N": "N"}
"""Units of the error of each quantity ("1": dimensionless)."""


@dataclass
class Level:
    """One level of a ladder: its discretization, the quantity's series, and its error.

    Attributes:
        elements: mesh; time_step: in s; series: the quantity's time series (concatenated
            components); wall_time: s; error: max |series - reference| (nan for the
            reference level); order: observed order against the previous level.
    """

    elements: int
    time_step: float
    series: np.ndarray
    wall_time: float
    error: float = math.nan
    order: float = math.nan


def _rescene(scene: Scene, elements: int, dt: float, interval: float | None) -> Scene:
    # A level is its (elements, step): fixed steps even where the scene steps adaptively (the
    # arch), no outcome-check companion and no estimate's companions (the study itself is the
    # refinement and measures the errors).
    sets = [
        f"discretization.elements={elements}",
        f"discretization.time_step={dt!r}",
        "discretization.adaptive=false",
        "discretization.outcome_check=false",
        "discretization.error_estimate=false",
    ]
    if interval is not None:
        # A temporal ladder must not be cut by the output grid (steps land on output times):
        # sample every level on the coarsest step.
        # (frames must be a whole number of rows: the nearest multiple, at least one row)
        frame = interval * max(1, round(scene.output.frame_interval / interval))
        sets += [f"output.interval={interval!r}", f"output.frame_interval={frame!r}"]
    return scene_from_dict(apply_overrides(scene.to_dict(), sets), name=scene.name)


def richardson(q1, q2, q3, r: float):
    """Extrapolate from three levels with ratio r, with the order estimated from them.

    Returns:
        (extrapolated series, the order p it assumed).
    """
    num = np.max(np.abs(q1 - q2))
    den = np.max(np.abs(q2 - q3))
    p = math.log(num / den) / math.log(r) if den > 0 and num > 0 else 2.0
    return q3 + (q3 - q2) / (r**p - 1.0), p


@dataclass
class Study:
    """A finished ladder: its levels, what was measured, the fit and the reference used.

    Attributes:
        levels: coarsest first.
        quantity: "Ym", "tip" or "N" (:data:`QUANTITIES`).
        spatial: True for an element ladder, False for a time-step ladder.
        reference: "finest" or "richardson".
        fitted_order: least-squares slope of log(error) against log(h) over the levels with an
            error (h = 1/elements or the time step); nan with fewer than two.
        richardson_order: the order the Richardson reference assumed (nan for "finest").
    """

    levels: list[Level]
    quantity: str
    spatial: bool
    reference: str = "finest"
    fitted_order: float = math.nan
    richardson_order: float = math.nan

    @property
    def unit(self) -> str:
        """The quantity's unit ("1" for the dimensionless Ym)."""
        return UNITS[self.quantity]

    @property
    def note(self) -> str:
        """The caveat the orders carry ("" for a finest-level reference).

        A Richardson reference is built with the order p estimated from the three finest
        levels, so the errors of those levels against it fall by r^p per level by construction:
        the orders between them reproduce p and verify nothing. With exactly three levels that
        is every order printed.
        """
        if self.reference != "richardson":
            return ""
        which = (
            "the orders printed are"
            if len(self.levels) == 3
            else "the orders between the three finest levels are"
        )
        return (
            f"circular: the Richardson reference assumes order p = "
            f"{self.richardson_order:.2f} estimated from the three finest levels, so "
            f"{which} that assumption, not a measurement"
        )


def convergence_study(
    scene: Scene,
    elements: list[int],
    time_steps: list[float],
    quantity: str = "Ym",
    solver: str | None = None,
    reference: str = "finest",
) -> Study:
    """Run the ladder and fill in errors, observed orders and the fitted order.

    Exactly one of ``elements`` and ``time_steps`` may have more than one value: that is the
    ladder; the other is held fixed.

    Raises:
        SceneError: a bad quantity, reference or ladder (one line, before any run).
    """
    interval = _check_ladder(scene, elements, time_steps, quantity, reference)
    cols = QUANTITIES[quantity]
    levels = []
    for n in elements:
        for dt in time_steps:
            res = run_scene(
                _rescene(scene, n, dt, interval), solver=solver, out_dir=None, quiet=True
            )
            series = np.concatenate([res.columns[c] for c in cols])
            levels.append(Level(n, dt, series, res.summary["wall_time"]))
    spatial = len(elements) > 1
    h = np.array([1.0 / lv.elements if spatial else lv.time_step for lv in levels])
    order = np.argsort(-h)
    levels = [levels[i] for i in order]
    fit, p_rich = _errors_and_orders(levels, h[order], reference)
    return Study(levels, quantity, spatial, reference, fit, p_rich)


def _check_ladder(scene, elements, time_steps, quantity: str, reference: str) -> float | None:
    """Refuse a ladder that cannot be measured; returns the output interval it needs.

    A time-step ladder is sampled on its coarsest step (None: the scene's interval), so that
    every level shares the output times.
    """
    if quantity not in QUANTITIES:
        raise SceneError(
            f"--quantity: {quantity!r} is not allowed; allowed one of " + ", ".join(QUANTITIES)
        )
    if reference not in ("finest", "richardson"):
        raise SceneError(
            f"--reference: {reference!r} is not allowed; allowed one of finest, richardson"
        )
    if (len(elements) > 1) == (len(time_steps) > 1):
        raise SceneError(
            "convergence: give a ladder in exactly one of --elements and --dt "
            f"(got {len(elements)} element counts and {len(time_steps)} steps)"
        )
    ladder = elements if len(elements) > 1 else time_steps
    if len(ladder) < 2 + (reference == "richardson"):
        raise SceneError("convergence: the ladder needs at least 2 levels (3 for richardson)")
    if len(set(ladder)) != len(ladder) or min(ladder) <= 0:
        raise SceneError(f"convergence: the ladder {ladder!r} must be distinct positive values")
    interval = None
    if len(time_steps) > 1 and scene.output.interval < max(time_steps):
        interval = max(time_steps)
        if any(abs(interval / dt - round(interval / dt)) > 1e-9 for dt in time_steps):
            raise SceneError(
                f"--dt: every step must divide the largest ({interval!r} s) so all "
                "levels share output times"
            )
    return interval


def _errors_and_orders(levels: list[Level], h: np.ndarray, reference: str):
    """Fill in each level's error and observed order (coarsest first).

    Returns:
        (the fitted order, the order the Richardson reference assumed or nan).
    """
    p_rich = math.nan
    if reference == "richardson":
        ref, p_rich = richardson(
            levels[-3].series, levels[-2].series, levels[-1].series, h[-2] / h[-1]
        )
        compare = levels
    else:
        ref = levels[-1].series
        compare = levels[:-1]
    for lv in compare:
        lv.error = float(np.nanmax(np.abs(lv.series - ref)))
    errs = [lv.error for lv in compare]
    p = observed_orders(h[: len(compare)], errs)
    for lv, pi in zip(compare[1:], p, strict=True):
        lv.order = float(pi)
    ok = [(hi, e) for hi, e in zip(h, errs, strict=False) if e > 0 and np.isfinite(e)]
    fit = fitted_order(*zip(*ok, strict=True)) if len(ok) >= 2 else math.nan
    return fit, p_rich


def _level(lv: Level, spatial: bool) -> str:
    return f"{lv.elements} elements" if spatial else f"dt = {lv.time_step:g} s"


def write_report(study: Study, out: Path) -> tuple[str, dict]:
    """Write convergence.csv, convergence.png and convergence.pdf into ``out``.

    Returns:
        (the printed table, what the figure shows: ``postprocess.plots.plot_convergence``'s
        dict, with the legend texts and the files).
    """
    from postprocess.plots import plot_convergence

    out.mkdir(parents=True, exist_ok=True)
    q, unit, note = study.quantity, study.unit, study.note
    fit = "" if math.isnan(study.fitted_order) else f"{study.fitted_order:.2f}"  # as plotted
    _write_csv(study, out / "convergence.csv", fit)
    ok = [lv for lv in study.levels if not math.isnan(lv.error) and lv.error > 0]
    first = study.levels[0]
    held = f"Δt = {first.time_step:g} s" if study.spatial else f"N = {first.elements}"
    finest = _level(study.levels[-1], study.spatial)
    ref = (
        f"reference: Richardson from {finest} and the two coarser"
        if study.reference == "richardson"
        else f"reference: the finest level ({finest})"
    )
    shown = plot_convergence(
        [lv.elements if study.spatial else lv.time_step for lv in ok],
        [lv.error for lv in ok],
        fitted_order=study.fitted_order,
        spatial=study.spatial,
        quantity=q,
        unit=unit,
        out=out / "convergence",
        title=f"{'mesh' if study.spatial else 'time-step'} convergence of {q} at {held}; {ref}",
        note=(
            f"orders circular: the reference assumes p = {study.richardson_order:.2f}"
            if note
            else ""
        ),
    )
    return _table(study, fit), shown


def _write_csv(study: Study, path: Path, fit: str) -> None:
    """convergence.csv: one row per level (no error or order: an empty cell)."""
    q = study.quantity
    cols = [
        "elements",
        "time_step_s",
        f"error_{q}",
        "error_unit",
        "observed_order",
        "fitted_order",
        "reference",
        "note",
        "wall_time_s",
    ]

    def cell(v):  # no error (the reference level) or no order: an empty cell
        return None if math.isnan(v) else v

    rows = [
        {
            "elements": lv.elements,
            "time_step_s": lv.time_step,
            f"error_{q}": cell(lv.error),
            "error_unit": study.unit,
            "observed_order": cell(lv.order),
            "fitted_order": "" if math.isnan(lv.error) else fit,
            "reference": study.reference,
            "note": study.note,
            "wall_time_s": lv.wall_time,
        }
        for lv in study.levels
    ]
    write_csv(path, cols, rows)


def _table(study: Study, fit: str) -> str:
    """The printed table: per level its error and observed order, then the fit and the note."""
    unit = study.unit
    lines = [f"{'elements':>9} {'dt [s]':>10} {f'error [{unit}]':>11} {'order':>6} {'wall [s]':>9}"]
    for lv in study.levels:
        err = "reference" if math.isnan(lv.error) else f"{lv.error:.3e}"
        order = "" if math.isnan(lv.order) else f"{lv.order:.2f}"
        lines.append(
            f"{lv.elements:>9d} {lv.time_step:>10.3g} {err:>11} {order:>6} {lv.wall_time:>9.2f}"
        )
    ref = (
        "Richardson extrapolation of the three finest levels"
        if study.reference == "richardson"
        else "the finest level"
    )
    lines.append(
        f"fitted order {fit} (least squares over the levels with an error); reference: {ref}"
    )
    if study.note:
        lines.append(f"NOTE: {study.note}")
    return "\n".join(lines)
