"""Helpers of ``tests/test_extreme.py``: scenes at extreme parameter values, the discrete energy,
observed orders, and the "converges or stops with a clear error" check.

Everything is built from a shipped scene plus ``--set``-style overrides (SI units); a target
dimensionless group is reached through ``Scene.groups()`` (C = C_per_Omega2 Omega^2,
E = C_per_Omega2 dOmega/dt, Upsilon proportional to material.damping, delta = L / R).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from pytest import approx

from fem.problem import RodState, SolverError
from postprocess.io import read_summary, read_timeseries
from runs.run import partial_dir, run_scene
from runs.scene import SCENES_DIR, Scene, load_scene

#: No files: the tests look at the returned columns only.
NO_FILES = ["output.fields=[]", "discretization.error_estimate=false"]
"""No files, no companion runs for an error estimate (these cases measure their errors)."""


def base_scene(name: str = "cantilever_straight", overrides=()) -> Scene:
    return load_scene(SCENES_DIR / f"{name}.toml", [*NO_FILES, *overrides])


def t_star(name: str = "cantilever_straight", overrides=()) -> float:
    return base_scene(name, overrides).groups().t_star


def damping_for(upsilon: float, name: str = "cantilever_straight", overrides=()) -> float:
    """material.damping [Pa s] giving the damping number Upsilon (Upsilon is linear in eta)."""
    sc = base_scene(name, overrides)
    return sc.material.damping * upsilon / sc.groups().damping_number


def smootherstep(u):
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def dsmootherstep(u):
    u = np.asarray(u, dtype=float)
    return np.where((u > 0.0) & (u < 1.0), 30.0 * u * u * (1.0 - u) ** 2, 0.0)


def with_c_ramp(scene: Scene, C_max: float, ramp: float, end: float) -> Scene:
    """Omega rising smoothly (smootherstep) from 0 to the value giving C = C_max over ``ramp``
    dimensionless time units, then held; the run lasts ``end`` time units."""
    g = scene.groups()
    ts, W = g.t_star, g.omega_for_centrifugal_number(C_max)
    tr = ramp * ts
    return scene.with_program(
        lambda t: W * smootherstep(np.asarray(t) / tr),
        lambda t: W / tr * dsmootherstep(np.asarray(t) / tr),
        end * ts,
    )


def with_omega_bump(scene: Scene, omega_peak: float, width: float, end: float) -> Scene:
    """Omega = omega_peak sin^2(pi t / tau) for t < tau (tau = ``width`` t*), then 0: a smooth
    spin there and back that sets a non-rotating rod vibrating freely after tau."""
    tau = width * scene.groups().t_star

    def omega(t):
        t = np.asarray(t, dtype=float)
        return omega_peak * np.where(t < tau, np.sin(np.pi * t / tau) ** 2, 0.0)

    def domega(t):
        t = np.asarray(t, dtype=float)
        return omega_peak * np.pi / tau * np.where(t < tau, np.sin(2.0 * np.pi * t / tau), 0.0)

    return scene.with_program(omega, domega, end * scene.groups().t_star)


# --- the discrete energy of the P2 solution --------------------------------------------------

_GP = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
_GW = np.array([5.0, 8.0, 5.0]) / 9.0
_N = np.array([_GP * (_GP - 1) / 2, 1 - _GP**2, _GP * (_GP + 1) / 2])  # P2 shapes at the points
_DN = np.array([_GP - 0.5, -2.0 * _GP, _GP + 0.5])  # their d/dxi, xi in [-1, 1]


def energy(state: RodState, kappa0: float = 0.0) -> tuple[float, float]:
    """(kinetic, elastic) energy 1/2 int m |v|^2, 1/2 int b (theta' - kappa0)^2 of a uniform beam
    (m = b = 1) from an FE RodState on its sorted P2 nodes (vertex, midpoint, vertex, ...).

    Per element the quadratic through the three nodes is rebuilt and integrated by 3-point
    Gauss, exact for |v|^2 (degree 4) and theta'^2 (degree 2): this is the energy the
    semi-discrete FE system conserves when C = E = w = Upsilon = 0. Nodes without a velocity
    (the rest state) have zero kinetic energy.
    """
    S = state.S
    n = (S.size - 1) // 2
    if S.size != 2 * n + 1:
        raise ValueError("energy() needs the P2 nodes of an FE state")
    i = 2 * np.arange(n)
    jac = 0.5 * (S[i + 2] - S[i])
    zero = np.zeros_like(S)

    def at_points(f):  # (elements, 3) values at the Gauss points
        return f[i, None] * _N[0] + f[i + 1, None] * _N[1] + f[i + 2, None] * _N[2]

    vx = at_points(state.extra.get("velocity_X", zero))
    vy = at_points(state.extra.get("velocity_Y", zero))
    th = state.theta
    dth = (th[i, None] * _DN[0] + th[i + 1, None] * _DN[1] + th[i + 2, None] * _DN[2]) / jac[
        :, None
    ]
    kin = 0.5 * float(np.sum(((vx**2 + vy**2) @ _GW) * jac))
    ela = 0.5 * float(np.sum((((dth - kappa0) ** 2) @ _GW) * jac))
    return kin, ela


# --- orders and invariants -------------------------------------------------------------------


def ratios(values) -> np.ndarray:
    """Successive ratios d_k / d_{k+1} of a sequence of (positive) differences or errors."""
    v = np.asarray(values, dtype=float)
    return v[:-1] / v[1:]


def orders(errors, refinement: float = 2.0) -> np.ndarray:
    """Observed orders log(e_k / e_{k+1}) / log(refinement)."""
    return np.log(ratios(errors)) / math.log(refinement)


def assert_all_finite(columns: dict, skip=()) -> None:
    """Every value of every time-series column is finite."""
    for name, col in columns.items():
        if name in skip:
            continue
        col = np.asarray(col, dtype=float)
        bad = ~np.isfinite(col)
        assert not bad.any(), (
            f"column {name}: {bad.sum()} non-finite values, first at row "
            f"{int(np.flatnonzero(bad)[0])}"
        )


def assert_state_finite(state: RodState) -> None:
    for name in ("X", "Y", "theta", "NX", "NY", "kappa"):
        v = getattr(state, name)
        if v is not None:
            assert np.all(np.isfinite(v)), f"state at T = {state.T}: {name} not finite"
    for name, v in state.extra.items():
        assert np.all(np.isfinite(v)), f"state at T = {state.T}: extra[{name!r}] not finite"


#: what a SolverError must say: where (step or T), how far (residual) or why (reason)
CLEAR_ERROR = re.compile(r"(step \d+|T = [-+0-9.e]+)")


def assert_clear_solver_error(exc: BaseException) -> None:
    assert isinstance(exc, SolverError), f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    assert CLEAR_ERROR.search(msg), f"SolverError names no step or time: {msg!r}"
    assert "residual norm" in msg or "reason" in msg, (
        f"SolverError gives no residual or reason: {msg!r}"
    )


def run_converges_or_fails_clearly(
    scene: Scene, solver: str, out_dir: Path, wall_limit: float
) -> tuple[dict, dict, SolverError | None]:
    """Run ``scene`` writing its time series to ``out_dir``. Either it completes, or it raises a
    clear SolverError (step/time and residual/reason) with the summary marked incomplete and the
    error recorded. Either way every row written is finite and it ends within ``wall_limit``
    seconds (no hang). Returns (columns read back from timeseries.csv, summary, error)."""
    scene = replace(scene, output=replace(scene.output, fields=["timeseries"]))
    t0 = time.perf_counter()
    err = None
    try:
        run_scene(scene, solver=solver, out_dir=out_dir, quiet=True)
    except SolverError as exc:
        err = exc
    wall = time.perf_counter() - t0
    assert wall < wall_limit, f"{'failed' if err else 'finished'} only after {wall:.1f} s"
    # a failed run's files stay in its staging directory, the run directory is untouched
    where = partial_dir(out_dir) if err is not None else out_dir
    cols, summary = read_timeseries(where), read_summary(where)
    assert cols["t"].size >= 1
    assert_all_finite(cols)
    if err is None:
        assert summary["complete"] is True and summary["error"] is None
        assert cols["t"][-1] == approx(scene.program().duration, rel=1e-9)
    else:
        assert_clear_solver_error(err)
        assert summary["complete"] is False and str(err) in summary["error"]
    return cols, summary, err
