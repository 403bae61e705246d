"""The run's summary.json: what the run was, how it ended, its headline numbers and errors.

Written as the run starts, saying it is unfinished (all a SIGKILL leaves), and again when it
ends; :class:`RunSummary` holds it while the run goes and :meth:`RunSummary.to_dict` gives the
file's content (the keys that apply, in the file's order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from postprocess import metrics
from runs.run.checkpoint import merge_stats
from runs.run.companion_runs import CompanionReport
from runs.run.onset import KEYS as ONSET_KEYS
from runs.run.onset import onset_summary
from runs.run.outcome import snap_summary
from runs.run.strain import strain_warnings
from runs.scene.model import Scene

UNFINISHED = (
    "unfinished: the run is in progress, or was killed before it could record why it stopped"
)
"""The error a summary names until the run records its end (what a SIGKILL leaves)."""


def groups_summary(scene: Scene) -> dict:
    """The summary's ``groups``: t*, delta, Upsilon, kappa0_hat, EI, rhoA, C/Omega^2, loads."""
    g = scene.groups()
    ld = scene.loading
    out = {
        "t_star": g.t_star,
        "delta": g.delta,
        "Upsilon": g.damping_number,
        "kappa0_hat": g.kappa0_hat,
        "EI": g.EI,
        "rhoA": g.rhoA,
        "C_per_Omega2": g.centrifugal_per_omega2,
    }
    if scene.omega_program is None and ld.kind == "protocol":
        out.update(
            C_0=float(g.centrifugal_number(ld.omega_0)),
            C_e=float(g.centrifugal_number(ld.omega_e)),
            E_alpha=float(g.euler_number(ld.alpha)),
        )
    elif scene.omega_program is None and ld.kind == "constant":
        out.update(C=float(g.centrifugal_number(ld.omega)))
    return out


def energy_balance(columns: dict) -> dict:
    """How well the run's energy balance closes.

    The largest |residual| [J] and its ratio to the largest mechanical energy K + U reached. A
    resolved run keeps the ratio small (it falls at the scheme's order); numerical dissipation
    of a violent event shows up in it.
    """
    res = np.abs(np.asarray(columns["energy_residual"], float))
    mech = np.asarray(columns["E_kinetic"], float) + np.asarray(columns["E_bending"], float)
    peak = float(np.max(mech)) if mech.size else 0.0
    worst = float(np.max(res)) if res.size else 0.0
    return {
        "residual_max_J": worst,
        "mechanical_max_J": peak,
        "relative": worst / peak if peak > 0 else None,
    }


def headline(
    scene: Scene,
    columns: dict,
    solver_factory: Callable,
    certifier=None,
    stopped: bool = False,
    stop=None,
) -> dict:
    """The headline numbers read off a run's time series (the summary keys after ``t_end``).

    ``Ym_final``, ``max_surface_strain`` (over the run, ``runs.run.strain``); for an arch its
    snap outcome (:func:`runs.run.outcome.snap_summary`: certified by ``certifier``, a
    ``runs.run.certify.OutcomeCertifier``, where it could be, the run ``stopped`` there), for a
    cantilever its onset (``postprocess.metrics.onset``) and what kind of onset it was
    (``runs.run.onset.onset_summary``, which solves with ``solver_factory`` and which a
    second signal on ``stop``, a ``runs.run.stop.StopState``, cuts short); empty without
    rows.
    """
    if not columns["t"].size:
        return {}
    out = {"Ym_final": float(columns["Ym"][-1])}
    strain = np.asarray(columns.get("max_surface_strain", ()), float)
    if strain.size and np.any(np.isfinite(strain)):
        out["max_surface_strain"] = float(np.nanmax(strain))
    if scene.support.kind == "arch":  # (an arch starts beyond |Ym| = 0.15: no onset)
        certified = certifier.summary() if certifier is not None else None
        out.update(snap_summary(scene, columns, certified, stopped))
    else:
        out.update(metrics.onset(columns))
        out.update(_onset(scene, columns, solver_factory, stop))
    return out


def _onset(scene: Scene, columns: dict, solver_factory: Callable, stop) -> dict:
    """The onset summary, which a second Ctrl-C or SIGTERM cuts short (``onset_interrupted``).

    It follows the steps, where a run otherwise ignores a second signal while it records its
    end; a shooting or a static solve that takes long must still be stoppable.
    """
    if stop is None:
        return onset_summary(scene, columns, solver_factory)
    try:
        with stop.interruptible():
            return onset_summary(scene, columns, solver_factory)
    except KeyboardInterrupt:
        return {**dict.fromkeys(ONSET_KEYS), "onset_interrupted": True}


@dataclass
class RunSummary:
    """A run's summary while it goes (:meth:`to_dict` is summary.json).

    Attributes:
        scene, solver: the scene's name, "fe" or "mol".
        groups: the dimensionless groups (:func:`groups_summary`).
        outputs: the files written (``output.fields`` and the summary).
        resumed_from: the times [s] the run was resumed from (None: never resumed).
        complete: the run finished; error: why not (:data:`UNFINISHED` until it records
            its end).
        finished: the run's end is recorded (the keys from ``wall_time`` on exist).
        wall_time: the run's wall time [s] (resumed runs: every piece's).
        solver_stats: the solver's statistics (merged over the resumed pieces).
        t_end: the last output time [s] (None: no output).
        metrics: the headline numbers (:func:`headline`).
        warnings: what the user should know about the run's model (a strain beyond the small
            strains the model assumes, ``runs.run.strain``), one line each.
        energy_balance: with ``energy`` among the fields (:func:`energy_balance`).
        companions: the companion runs' estimate and outcome check.
        accuracy: the accuracy target's ``accuracy``, ``discretization`` and
            ``wall_time_total`` (``runs.run.accuracy.accuracy_summary``).
    """

    scene: str
    solver: str
    groups: dict
    outputs: list[str]
    resumed_from: list | None = None
    complete: bool = False
    error: str | None = UNFINISHED
    finished: bool = False
    wall_time: float = 0.0
    solver_stats: dict = field(default_factory=dict)
    t_end: float | None = None
    metrics: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    energy_balance: dict | None = None
    companions: CompanionReport | None = None
    accuracy: dict | None = None

    def finish(self, columns: dict, stats: dict, wall_time: float, error, metrics: dict):
        """Record the run's end: wall time, solver statistics, headline numbers, error."""
        self.finished = True
        self.wall_time, self.solver_stats = wall_time, stats
        self.t_end = float(columns["t"][-1]) if columns["t"].size else None
        self.metrics = metrics
        self.warnings = strain_warnings(columns)
        if columns["t"].size and "energy_residual" in columns:
            self.energy_balance = energy_balance(columns)
        self.ended(error)

    def ended(self, error: BaseException | None) -> None:
        """Record how the run ended: complete, or the error's text."""
        self.complete = error is None
        if error is not None:
            self.error = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__

    def to_dict(self) -> dict:
        """summary.json: the keys that apply, in the file's order."""
        out = {
            "scene": self.scene,
            "solver": self.solver,
            "complete": self.complete,
            "error": self.error,
            "groups": self.groups,
            "outputs": self.outputs,
        }
        if self.resumed_from is not None:
            out["resumed_from"] = self.resumed_from
        if self.finished:
            out.update(wall_time=self.wall_time, solver_stats=self.solver_stats, t_end=self.t_end)
            out.update(self.metrics)
            out["warnings"] = list(self.warnings)
            if self.energy_balance is not None:
                out["energy_balance"] = self.energy_balance
        if self.companions is not None:
            out.update(self.companions.entries())
        if self.accuracy is not None:
            out.update(self.accuracy)
        return out


def stats_after(before: dict, stats: dict, resume: bool) -> dict:
    """The summary's solver statistics: a resumed run's merged with the pieces before."""
    return merge_stats(before, stats) if resume else stats
