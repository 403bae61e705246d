"""Shared helpers of the paper-figure scripts (fig2b, fig2c, fig2d, fig3ab, fig3c, fig3d, fig4).

Every run goes through :func:`runs.sweep.run_sweep` / :func:`runs.critical.find_threshold` with
the evaluator :func:`timeseries_point`, into one point store ``<out>/_store`` shared by all the
figure scripts: a point asked for by two figures (e.g. the alpha = 5 straight cantilever of
Fig. 2b and of Fig. 2c) is computed once, and a rerun recomputes nothing.

The evaluator keeps the summary metrics of :func:`runs.points.run_point` plus the time series
``t, Omega, dOmega, C, E, Ym`` subsampled to ``SERIES_DT`` (the raw output interval is 2 ms):
the figures are drawn from these stored series, so every plotted number comes from a run.

Numerics (the FE solver, P2 elements). Cantilevers: ``discretization.elements = 16``, ``time_step =
2e-3`` s (:data:`CANTILEVER_SETS`); checked once against elements = 32, time_step = 1e-3 s on the
alpha = 5 straight protocol (with a 0.5 s hold): max |Delta Ym| over the whole run 1.2e-4, C_c
7.78788 vs 7.78790 (2e-5), at half the cost (2.6 s vs 5.1 s). Arches: the arch scene's own
discretization (adaptive steps at a local error of 1e-5 per step, 32 elements, rho_inf = 0.8, the
outcome check on; docs: the integrators' theory page) with ``loading.hold_time = 0.3``
s and without the error estimate's companion runs (the figures read the snap outcome, whose
resolution the outcome check decides; :data:`ARCH_SETS`); until gyrorod 0.2 they ran at fixed
5e-4 s, rho_inf = 0.5, which got violent snaps' outcome wrong.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fem.problem import SolverError
from postprocess import metrics, plots
from postprocess.io import read_summary, read_timeseries
from postprocess.io import write_csv as _write_csv
from runs.run import make_solver, partial_dir, run_scene
from runs.run.onset import onset_summary
from runs.scene import load_scene, resolve_scene_path
from runs.sweep import points as sweep_module
from runs.sweep import run_sweep
from runs.sweep.grid import grid_points, parse_grid
from runs.sweep.points import PointEvaluator, SweepContext, base_scene_data, point_metrics

CANTILEVER_SETS = (
    "discretization.elements=16",
    "discretization.time_step=2e-3",
    "output.fields=['timeseries']",
)
CANTILEVER_QUICK_SETS = (
    "discretization.elements=8",
    "discretization.time_step=4e-3",
    "output.fields=['timeseries']",
    "loading.hold_time=0.5",
)
ARCH_SETS = (
    "loading.hold_time=0.3",
    "output.fields=['timeseries']",
    "discretization.error_estimate=false",
)
ARCH_QUICK_SETS = (
    "discretization.elements=16",
    "discretization.time_step=1e-3",
    "discretization.rho_inf=0.5",
    "loading.hold_time=0.3",
    "output.fields=['timeseries']",
    "discretization.error_estimate=false",
)

SERIES_DT = 0.01
"""Spacing [s] of the time series kept per point (every 5th row of the 2 ms output)."""

SERIES = ("t", "Omega", "dOmega", "C", "E", "Ym")
ESTIMATED = ("C_c", "Omega_c", "t_c", "t_snap", "max_dYm", "resolved")
"""What a point keeps of its run's error estimate (``summary.json``'s ``estimate``)."""
EVALUATOR = "runs.figures._common:timeseries_point"
L_STRAIGHT = 0.04
"""Length of the shipped cantilevers [m]: kappa0_hat = kappa0 * L."""


def timeseries_point(scene, solver, run_dir) -> dict:
    """Sweep evaluator: :func:`runs.points.point_metrics` + a subsampled time series.

    The points of a worker share their solvers' forms (``runs.sweep.points.SOLVERS``).

    A run that fails part-way (SolverError) keeps its series and onset up to the failure, with
    ``complete = False`` and the error text (the figures say which runs stopped early).
    """
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(run_dir) if run_dir is not None else Path(tmp) / "run"
        try:
            res = run_scene(
                scene,
                solver=solver,
                out_dir=d,
                quiet=True,
                solver_factory=sweep_module.SOLVERS.factory(),
            )
            cols, s = res.columns, res.summary
        except SolverError as exc:
            # keep the series up to the failure: an onset before it is still valid (a failed
            # run's files are in its .partial directory)
            part = partial_dir(d)
            cols, s = read_timeseries(part / "timeseries.csv"), read_summary(part / "summary.json")
            if not cols["t"].size:
                raise
            s.update(
                metrics.onset(cols),
                Ym_final=float(cols["Ym"][-1]),
                t_end=float(cols["t"][-1]),
                error=f"{type(exc).__name__}: {exc}",
            )
            if scene.support.kind == "cantilever":
                s.update(onset_summary(scene, cols, make_solver))
    out = point_metrics(scene, cols, s)
    out["complete"] = bool(s.get("complete"))
    out["error"] = s.get("error")
    t = cols["t"]
    step = max(1, int(round(SERIES_DT / scene.output.interval)))
    idx = np.arange(0, t.size, step)
    if t.size and idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    out["series"] = {c: [float(v) for v in cols[c][idx]] for c in SERIES}
    out["groups"] = s.get("groups")
    e = s.get("estimate") or {}  # the error bars of the headline numbers (runs.estimate)
    out["estimate"] = {k: e.get(k) for k in ESTIMATED if k in e} or None
    return out


TRANSIENT_LABEL = r"first $|Y_\mathrm{m}|$ = 0.15 crossing on a transient swing (not buckling)"
"""Legend text of the red crosses that mark a transient first crossing."""


def mark_transient(ax, x: float, y: float, ms: float = 10) -> None:
    """A red cross at a transient first crossing (one legend entry per axes)."""
    first = not any(ln.get_label() == TRANSIENT_LABEL for ln in ax.lines)
    ax.plot(
        x,
        y,
        "x",
        color="C3",
        ms=0.8 * ms,
        mew=1.6,
        zorder=6,
        label=TRANSIENT_LABEL if first else None,
    )


def mark_onsets(ax, res: dict, x: str, y, color, ms: float = 10, **star) -> None:
    """Mark a run's onset: a star at its buckling onset, a red cross at a transient crossing.

    ``res`` is a point's result (the summary keys of ``runs.onset``). The paper's rule (the
    first |Ym| = 0.15 crossing, ``C_c``) and the buckling onset coincide unless that first
    crossing was a transient swing (``onset == "transient"``); then the crossing is drawn as a
    red cross and the star goes to the run's lasting crossing (``*_buckling``), if any.

    Args:
        ax: the axes.
        res: the run's result dict.
        x: "Omega" or "C": the abscissa (``Omega_c`` / ``C_c`` and their ``_buckling``).
        y: the ordinate: a number, or a callable of the crossing's direction (+-1).
        color: the star's colour (the cross is red).
        ms: the star's size.
        **star: more keywords for the star (e.g. ``mec``, ``zorder``).
    """

    def yv(direction):
        return y(direction) if callable(y) else y

    if res.get(f"{x}_c") is None:
        return
    if res.get("onset") == "transient":
        mark_transient(ax, res[f"{x}_c"], yv(res.get("direction") or 0), ms)
        if res.get(f"{x}_c_buckling") is None:
            return
        xb, d = res[f"{x}_c_buckling"], res.get("direction_buckling") or 0
    else:
        xb, d = res[f"{x}_c"], res.get("direction") or 0
    ax.plot(xb, yv(d), "*", color=color, ms=ms, **star)


def store_dir(out: Path) -> Path:
    return Path(out) / "_store"


def sweep_points(scene: str, grid: list[str], sets, out: Path, workers: int = 2) -> list[dict]:
    """Run (or read back) a grid through the shared store.

    Returns:
        One record per grid point in grid order, each ``{"overrides": {...}, "status",
        "error", "result": {...}}``.
    """
    store = store_dir(out)
    run_sweep(
        scene,
        grid,
        list(sets),
        solver="fe",
        workers=workers,
        out=store,
        evaluate=EVALUATOR,
        quiet=True,
    )
    base, name = base_scene_data(scene, list(sets))
    ev = PointEvaluator(
        SweepContext(base=base, name=name, solver="fe", out=str(store), evaluate=EVALUATOR)
    )
    recs = []
    for p in grid_points(parse_grid(grid)):
        h, _, _ = ev.resolve(p)
        rec = ev.store.get(h)
        recs.append(
            dict(rec or {"status": "missing", "error": "not stored", "result": {}}, overrides=p)
        )
    return recs


def series(rec: dict) -> dict[str, np.ndarray]:
    s = (rec.get("result") or {}).get("series") or {}
    return {k: np.asarray(v, float) for k, v in s.items()}


def series_rows(s: dict[str, np.ndarray], **fixed) -> list[dict]:
    """A run's series as data-table rows: ``fixed`` (e.g. alpha, E) then t, Omega, C, Ym."""
    return [
        {**fixed, "t": s["t"][j], "Omega": s["Omega"][j], "C": s["C"][j], "Ym": s["Ym"][j]}
        for j in range(s["t"].size)
    ]


def groups(scene_name: str, sets=()) -> "object":
    """Scene.groups() of a shipped scene with overrides."""
    return load_scene(resolve_scene_path(scene_name), list(sets)).groups()


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    """A figure's data table (``postprocess.io.write_csv``, floats to 8 significant digits)."""
    _write_csv(path, columns, rows, float_format=".8g")


def pyplot():
    """Pyplot with TrueType fonts in PDF (``postprocess.plots.pyplot``)."""
    return plots.pyplot()


def save(fig, out: Path, name: str) -> list[Path]:
    """Write ``out/name``.png and .pdf, saying on stderr what is wrong with the layout, if any."""
    for problem in plots.layout_problems(fig):
        print(f"{name}: layout: {problem}", file=sys.stderr)
    return plots.save(fig, Path(out) / name)


def pm(value, error, unit: str = "") -> str:
    """A headline number with its error bar (``postprocess.plots.value_with_error``)."""
    return plots.value_with_error(value, error, unit)


def bracketed(value, lo, hi) -> str:
    """A bisected threshold with its final bracket's half width as the error bar."""
    if value is None or lo is None or hi is None:
        return "none"
    return plots.value_with_error(value, 0.5 * (hi - lo)) + " (bracket)"


def estimated(res: dict, key: str):
    """The error bar of ``res[key]`` from the point's stored error estimate, or None."""
    e = res.get("estimate") or {}
    return e.get(key)


def parser(doc: str):
    import argparse

    ap = argparse.ArgumentParser(
        description=doc.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", default="results/figures", help="output directory")
    ap.add_argument("--quick", action="store_true", help="coarse version (tests)")
    ap.add_argument("--workers", type=int, default=2, help="parallel runs")
    return ap


class Timer:
    def __init__(self):
        self.t0 = time.perf_counter()

    def __str__(self):
        return f"{time.perf_counter() - self.t0:.1f} s"
