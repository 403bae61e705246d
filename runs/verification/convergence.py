"""Mesh- and time-step-convergence studies of a user's scene (``gyrorod convergence``).

Runs the scene at each level of a ladder (elements, or time steps; the other is held at the
scene's value, keys left auto resolved first: :func:`held_discretization`), compares one
quantity against the finest level (or a Richardson extrapolation of the three finest), and
reports per level the error (in the quantity's unit), the observed order between consecutive
levels, the least-squares order over all levels and the wall time, as a printed table, a CSV
and a log-log plot (PNG and PDF) with the fitted order and a slope guide. The quantity is a
time series (its error: the max over the run) or a headline scalar (C_c, Omega_c, t_c of a
cantilever, t_snap of an arch). The MoL has no time step: its ladder is elements, its rtol
held. A Richardson reference assumes an order, so the orders measured against it are
circular; the table, the CSV and the plot say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from postprocess.metrics import fitted_order, observed_orders
from runs.run import run_scene
from runs.scene import Scene, SceneError, apply_overrides, scene_from_dict
from runs.scene.choice import initial_choice

QUANTITIES = {
    "Ym": ("Ym",),  # midpoint deflection y(L/2)/L
    "tip": ("tip_x", "tip_y"),  # inner-end position, m
    "N": ("N_clamp_x", "N_clamp_y"),  # clamp reaction, N
}
"""The time series a study can compare (their columns)."""
SCALARS = {"C_c": "cantilever", "Omega_c": "cantilever", "t_c": "cantilever", "t_snap": "arch"}
"""The headline scalars a study can compare (the summary's keys) and the support they need."""
PLURAL = {"cantilever": "cantilevers", "arch": "arches"}
UNITS = {"Ym": "1", "tip": "m", "N": "N", "C_c": "1", "Omega_c": "rad/s", "t_c": "s", "t_snap": "s"}
"""Units of the error of each quantity ("1": dimensionless)."""


@dataclass
class Level:
    """One level of a ladder: its discretization, the quantity's series, and its error.

    Attributes:
        elements: mesh; time_step: in s (None: the MoL's, which has none); series: the
            quantity's time series (concatenated components), or a scalar's one value (nan
            where the run has none); wall_time: s; error: max |series - reference| (nan for
            the reference level); order: observed order against the previous level.
    """

    elements: int
    time_step: float | None
    series: np.ndarray
    wall_time: float
    error: float = math.nan
    order: float = math.nan


def held_discretization(scene: Scene, kind: str) -> tuple[Scene, dict]:
    """The scene with its auto elements and time step resolved, and the values they got.

    A study holds one of the two while the other is its ladder. Keys left auto get the first
    choice of accuracy on demand for the scene's target (``runs.scene.choice.initial_choice``)
    for fixed steps, which every level runs with; the MoL's time step does not exist (its rtol
    is held). Returns the scene and {key: value} of the keys that were auto.
    """
    d = scene.discretization
    if kind == "fe" and d.time_step is None and d.adaptive:
        scene = replace(scene, discretization=replace(d, adaptive=False))
    chosen = initial_choice(scene, kind)
    dc = chosen.discretization
    resolved: dict = {}
    if d.elements is None:
        resolved["elements"] = dc.elements
    if kind == "fe" and d.time_step is None:
        resolved["time_step"] = dc.time_step
    if kind == "fe" and d.integrator == "auto":
        resolved["integrator"] = dc.integrator
    return chosen, resolved


def _resolved_text(scene: Scene, resolved: dict, ladder: str) -> str:
    """What the study says of the held key it resolved ("" if it was not auto)."""
    held = {k: v for k, v in resolved.items() if k != ladder}
    if not held:
        return ""
    said = ", ".join(
        f"time_step = {v:.4g} s" if k == "time_step" else f"{k} = {v}" for k, v in held.items()
    )
    return (
        f"held: {said} (auto, resolved as the first choice of accuracy on demand for "
        f"discretization.accuracy = {scene.discretization.accuracy:g}, fixed steps)"
    )


def _rescene(
    scene: Scene, elements: int, dt: float | None, interval: float | None, kind: str
) -> Scene:
    # A level is its (elements, step): fixed steps even where the scene steps adaptively (the
    # arch), no outcome-check companion and no estimate's companions (the study itself is the
    # refinement and measures the errors). The MoL has no step: its rtol is held.
    sets = [
        f"discretization.elements={elements}",
        "discretization.outcome_check=false",
        "discretization.error_estimate=false",
    ]
    if kind == "fe":
        sets += [f"discretization.time_step={dt!r}", "discretization.adaptive=false"]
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
        resolved: the held key the study resolved from auto, and its value ("" if none).
        solver: "fe" or "mol".
    """

    levels: list[Level]
    quantity: str
    spatial: bool
    reference: str = "finest"
    fitted_order: float = math.nan
    richardson_order: float = math.nan
    resolved: str = ""
    solver: str = "fe"

    @property
    def scalar(self) -> bool:
        """The quantity is a headline scalar (C_c, ...), not a time series."""
        return self.quantity in SCALARS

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
    elements: list[int] | None = None,
    time_steps: list[float] | None = None,
    quantity: str = "Ym",
    solver: str | None = None,
    reference: str = "finest",
) -> Study:
    """Run the ladder and fill in errors, observed orders and the fitted order.

    Exactly one of ``elements`` and ``time_steps`` has more than one value: that is the
    ladder; the other (None or empty: the scene's value) is held, keys left auto resolved
    first (:func:`held_discretization`). The MoL has no time step: its ladder is elements.

    Raises:
        SceneError: a bad quantity, reference or ladder (one line, before any run).
    """
    kind = solver or scene.solver.kind
    held, resolved = held_discretization(scene, kind)
    given = {"elements": elements, "time_step": time_steps}  # (given keys are not auto's)
    hd = held.discretization
    elements = list(elements or [hd.elements])
    if kind == "mol":
        if time_steps and (len(time_steps) > 1 or time_steps[0] != hd.time_step):
            raise SceneError(
                "--dt: the MoL has no time step (its integrator controls its error to "
                "discretization.rtol); its ladder is --elements"
            )
        time_steps = [hd.time_step]
    time_steps = list(time_steps or [hd.time_step])
    interval = _check_ladder(held, elements, time_steps, quantity, reference)
    if kind == "mol" and quantity == "N":
        raise SceneError(
            "--quantity: 'N' (the clamp force) is not computed by the MoL (solver 'mol'); "
            "allowed with it: Ym, tip or a scalar, or N with --solver fe"
        )
    levels = []
    for n in elements:
        for dt in time_steps:
            res = run_scene(
                _rescene(held, n, dt, interval, kind), solver=kind, out_dir=None, quiet=True
            )
            levels.append(Level(n, dt, _measured(res, quantity), res.summary["wall_time"]))
    spatial = len(elements) > 1
    h = np.array([1.0 / lv.elements if spatial else lv.time_step for lv in levels])
    order = np.argsort(-h)
    levels = [levels[i] for i in order]
    fit, p_rich = _errors_and_orders(levels, h[order], reference)
    resolved = {k: v for k, v in resolved.items() if not given.get(k)}
    said = _resolved_text(scene, resolved, "elements" if spatial else "time_step")
    if kind == "mol":
        said = (
            f"held: discretization.rtol = {hd.rtol:g} (the MoL's integrator tolerance; it "
            "has no time step)"
        )
    return Study(levels, quantity, spatial, reference, fit, p_rich, said, kind)


def _measured(res, quantity: str) -> np.ndarray:
    """What a level's run gives of the quantity: its series, or its scalar (nan: none)."""
    if quantity in SCALARS:
        v = res.summary.get(quantity)
        return np.array([math.nan if v is None else float(v)])
    return np.concatenate([res.columns[c] for c in QUANTITIES[quantity]])


def _check_ladder(scene, elements, time_steps, quantity: str, reference: str) -> float | None:
    """Refuse a ladder that cannot be measured; returns the output interval it needs.

    A time-step ladder is sampled on its coarsest step (None: the scene's interval), so that
    every level shares the output times.
    """
    if quantity not in QUANTITIES and quantity not in SCALARS:
        raise SceneError(
            f"--quantity: {quantity!r} is not allowed; allowed one of "
            + ", ".join([*QUANTITIES, *SCALARS])
        )
    support = scene.support.kind
    if SCALARS.get(quantity, support) != support:
        allowed = ", ".join(q for q, s in SCALARS.items() if s == support)
        raise SceneError(
            f"--quantity: {quantity!r} is a scalar of {PLURAL[SCALARS[quantity]]}; a scene with "
            "support "
            f"{support!r} has {allowed} (or the time series Ym, tip, N)"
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
    if len(set(ladder)) != len(ladder) or min(x or 0 for x in ladder) <= 0:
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
        d = np.abs(lv.series - ref)
        lv.error = float(np.nanmax(d)) if np.any(np.isfinite(d)) else math.nan
    errs = [lv.error for lv in compare]
    p = observed_orders(h[: len(compare)], errs)
    for lv, pi in zip(compare[1:], p, strict=True):
        lv.order = float(pi)
    ok = [(hi, e) for hi, e in zip(h, errs, strict=False) if e > 0 and np.isfinite(e)]
    fit = fitted_order(*zip(*ok, strict=True)) if len(ok) >= 2 else math.nan
    return fit, p_rich


def _level(lv: Level, spatial: bool) -> str:
    return f"{lv.elements} elements" if spatial else f"dt = {lv.time_step:g} s"


def _held(study: Study) -> str:
    """What the ladder holds: the step (or the MoL's rtol note) or the mesh."""
    first = study.levels[0]
    if not study.spatial:
        return f"N = {first.elements}"
    return "the MoL (rtol held)" if first.time_step is None else f"Δt = {first.time_step:g} s"


def _is_reference(study: Study, lv: Level) -> bool:
    return study.reference == "finest" and lv is study.levels[-1]


def write_report(study: Study, out: Path) -> tuple[str, dict]:
    """Write convergence.csv, convergence.png and convergence.pdf into ``out``.

    Returns:
        (the printed table, what the figure shows: ``postprocess.plots.plot_convergence``'s
        dict, with the legend texts and the files; no figure, ``files`` empty, when no level
        has a positive error).
    """
    from postprocess.plots import plot_convergence

    out.mkdir(parents=True, exist_ok=True)
    q, unit, note = study.quantity, study.unit, study.note
    fit = "" if math.isnan(study.fitted_order) else f"{study.fitted_order:.2f}"  # as plotted
    _write_csv(study, out / "convergence.csv", fit)
    ok = [lv for lv in study.levels if not math.isnan(lv.error) and lv.error > 0]
    finest = _level(study.levels[-1], study.spatial)
    ref = (
        f"reference: Richardson from {finest} and the two coarser"
        if study.reference == "richardson"
        else f"reference: the finest level ({finest})"
    )
    what = "mesh" if study.spatial else "time-step"
    if not ok:  # (a quantity every level gives exactly alike: no error on a log axis)
        for stale in ("convergence.png", "convergence.pdf"):
            (out / stale).unlink(missing_ok=True)
        text = _table(study, fit) + "\n(no figure: no level has a positive error to plot)"
        return text, {"files": []}
    shown = plot_convergence(
        [lv.elements if study.spatial else lv.time_step for lv in ok],
        [lv.error for lv in ok],
        fitted_order=study.fitted_order,
        spatial=study.spatial,
        quantity=q,
        unit=unit,
        out=out / "convergence",
        title=f"{what} convergence of {q} at {_held(study)}; {ref}",
        note=(
            f"orders circular: the reference assumes p = {study.richardson_order:.2f}"
            if note
            else ""
        ),
    )
    return _table(study, fit), shown


def _cell(v):
    """No value, error or order (the reference level, a run without the scalar): empty."""
    return None if v is None or math.isnan(v) else v


def _write_csv(study: Study, path: Path, fit: str) -> None:
    """convergence.csv: one row per level (no error or order: an empty cell).

    A scalar's study also has each level's ``value``; the MoL's levels no time step.
    """
    q = study.quantity
    cols = ["elements", "time_step_s", *(["value"] if study.scalar else []), f"error_{q}"]
    cols += ["error_unit", "observed_order", "fitted_order", "reference", "note", "wall_time_s"]
    rows = [
        {
            "elements": lv.elements,
            "time_step_s": lv.time_step,
            "value": _cell(float(lv.series[0])) if study.scalar else None,
            f"error_{q}": _cell(lv.error),
            "error_unit": study.unit,
            "observed_order": _cell(lv.order),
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
    value = f" {study.quantity:>12}" if study.scalar else ""
    lines = [
        f"{'elements':>9} {'dt [s]':>10}{value} {f'error [{unit}]':>11} {'order':>6} "
        f"{'wall [s]':>9}"
    ]
    for lv in study.levels:
        if _is_reference(study, lv):
            err = "reference"
        else:
            err = "none" if math.isnan(lv.error) else f"{lv.error:.3e}"
        order = "" if math.isnan(lv.order) else f"{lv.order:.2f}"
        dt = "-" if lv.time_step is None else f"{lv.time_step:.3g}"
        v = ""
        if study.scalar:
            v = " " + ("none" if math.isnan(lv.series[0]) else f"{lv.series[0]:.8g}").rjust(12)
        lines.append(f"{lv.elements:>9d} {dt:>10}{v} {err:>11} {order:>6} {lv.wall_time:>9.2f}")
    ref = (
        "Richardson extrapolation of the three finest levels"
        if study.reference == "richardson"
        else "the finest level"
    )
    lines.append(
        f"fitted order {fit} (least squares over the levels with an error); reference: {ref}"
    )
    if study.resolved:
        lines.append(study.resolved)
    if study.note:
        lines.append(f"NOTE: {study.note}")
    return "\n".join(lines)
