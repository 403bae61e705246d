"""Sweep evaluations for the tests, picklable by reference (worker processes import them).

A sweep names them as ``--evaluator tests.support.sweeps:NAME``; each leaves a marker file
per evaluation (``DIR.control/marks``), so a test can count how often a point was computed,
and stops (KeyboardInterrupt) at the Omega written in ``DIR.control/interrupt-at``. The control
folder sits beside the sweep's ``DIR``: a sweep refuses a new ``--out`` holding files of others.
"""

from __future__ import annotations

import os
import time
import uuid
from pathlib import Path

import numpy as np

from fem.problem import SolverError
from runs.sweep.points import run_point


def control(out) -> Path:
    """The folder of a sweep into ``out``'s marks and interrupt-at file (made if missing)."""
    d = Path(out).with_name(Path(out).name + ".control")
    d.mkdir(parents=True, exist_ok=True)
    return d


def _mark(run_dir):
    """One marker file per evaluation: DIR.control/marks/<hash>-<unique>, counted by the tests."""
    if run_dir is not None:
        marks = control(Path(run_dir).parent.parent) / "marks"
        marks.mkdir(exist_ok=True)
        (marks / f"{Path(run_dir).name}-{os.getpid()}-{uuid.uuid4().hex}").write_text("")


def fake_eval(scene, solver, run_dir):
    """Cheap deterministic stand-in for a run; fails (SolverError) at Omega = 7 rad/s."""
    _mark(run_dir)
    time.sleep(0.02)
    w, k = scene.loading.omega, scene.geometry.natural_curvature
    if w == 7:
        raise SolverError("synthetic Newton failure", step=3, T=0.25, residual=1.5e3)
    at = control(Path(run_dir).parent.parent) / "interrupt-at" if run_dir is not None else None
    if at is not None and at.exists() and float(at.read_text()) == w:
        at.unlink()
        raise KeyboardInterrupt
    ym = (w - 9.0) * 0.01 + 0.1 * k
    return {
        "C_c": None if abs(ym) < 0.15 else 0.0789 * w * w,
        "Omega_c": None,
        "direction": int(np.sign(ym)) if abs(ym) >= 0.15 else None,
        "Ym_final": ym,
    }


def marking_run_point(scene, solver, run_dir):
    """The real evaluation (run_scene), plus a marker per evaluation."""
    _mark(run_dir)
    return run_point(scene, solver, run_dir)


def marks(out: Path) -> dict[str, int]:
    """Evaluations per point hash, from the marker files under ``out.control/marks``."""
    counts: dict[str, int] = {}
    d = control(out) / "marks"
    for p in d.iterdir() if d.exists() else ():
        h = p.name.split("-")[0]
        counts[h] = counts.get(h, 0) + 1
    return counts


def resolving_evaluator(scene, solver, run_dir):
    """A stand-in for a run: snaps for alpha >= 20, but below a step of 1e-4 s the outcome
    of alpha in [20, 24) is unresolved (it flips to 'no snap' when refined)."""
    a, dt = scene.loading.alpha, scene.discretization.time_step
    fine = dt < 1e-4
    snapped = a >= 24 or (a >= 20 and not fine) or (a >= 22 and fine)
    return {
        "snapped": bool(snapped),
        "snapped_first_passage": bool(a >= 20),
        "outcome_resolved": bool(fine or a < 20 or a >= 24),
    }


def error_bar_eval(scene, solver, run_dir):
    """A stand-in run with error bars: C_c(alpha) with an estimate, the direction by alpha."""
    a = scene.loading.alpha
    w = scene.loading.omega_0
    c = 7.9 - 0.05 * a + 0.01 * (w - 5.0)
    return {
        "C_c": c,
        "C_c_error": 1e-3 * (1.0 + a),
        "Omega_c": None,
        "direction": 1 if a < 3 else -1,
        "Ym_final": -0.3,
        "max_dYm": 8e-4,
        "accuracy_target": 1e-3,
        "target_met": True,
    }
