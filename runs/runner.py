"""Run a scene with one solver and write the common result files.

The solvers (``fem.mol.MoLSolver``, ``fem.fe.FESolver``) are generators yielding
``(k, T, RodState)`` at the requested dimensionless output times; this module turns each state
into SI rows and frames and decides what to write. Files are written as the run goes (rows
flushed, PVD rewritten per frame, summary first written as incomplete) so an interrupted or
failed run leaves valid files up to its last good step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from fem.problem import RodState, SolverError
from postprocess import metrics
from postprocess.io import TIMESERIES_COLUMNS, TimeseriesWriter, write_centreline, write_summary
from runs.scene import Scene, SceneError


@dataclass
class RunResult:
    """What a run computed: the time-series columns, frames and the summary dict."""

    columns: dict[str, np.ndarray]
    frames: list[RodState]
    summary: dict
    out_dir: Path | None = None
    error: Exception | None = field(default=None, repr=False)


def make_solver(scene: Scene, kind: str | None = None, petsc_options: dict | None = None):
    """The solver object for a scene (``kind`` overrides ``[solver] kind``)."""
    kind = kind or scene.solver.kind
    problem = scene.rod_problem()
    d = scene.discretization
    if kind == "mol":
        from fem.mol import MoLSolver

        return MoLSolver(problem, elements=d.elements, rtol=d.rtol, atol=d.atol)
    if kind == "fe":
        from fem.fe import FESolver

        opts = {**scene.solver.petsc, **(petsc_options or {})}
        return FESolver(problem, elements=d.elements,
                        time_step=d.time_step / scene.groups().t_star, rho_inf=d.rho_inf,
                        petsc_options=opts, adaptive=d.adaptive, tolerance=d.tolerance)
    raise SceneError(f"solver.kind: {kind!r} is not allowed; allowed one of 'mol', 'fe'")


def output_schedule(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Output times in s (every output.interval, and the end) and a mask of frame times."""
    dur = scene.program().duration
    dt = scene.output.interval
    n = int(math.floor(dur / dt + 1e-9))
    t = dt * np.arange(n + 1)
    if dur - t[-1] > 1e-9 * max(dur, 1.0):
        t = np.append(t, dur)
    every = max(1, int(round(scene.output.frame_interval / dt)))
    frames = np.zeros(t.size, bool)
    frames[::every] = True
    frames[-1] = True
    return t, frames


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".gyrorod-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise SceneError(f"--out {str(out)!r}: output directory is not writable "
                         f"({exc.strerror})") from None


def groups_summary(scene: Scene) -> dict:
    g = scene.groups()
    ld = scene.loading
    out = {"t_star": g.t_star, "delta": g.delta, "Upsilon": g.damping_number,
           "kappa0_hat": g.kappa0_hat, "EI": g.EI, "rhoA": g.rhoA,
           "C_per_Omega2": g.centrifugal_per_omega2}
    if scene.omega_program is None and ld.kind == "protocol":
        out.update(C_0=float(g.centrifugal_number(ld.omega_0)),
                   C_e=float(g.centrifugal_number(ld.omega_e)),
                   E_alpha=float(g.euler_number(ld.alpha)))
    elif scene.omega_program is None:
        out.update(C=float(g.centrifugal_number(ld.omega)))
    return out


def run_scene(scene: Scene, solver: str | None = None, out_dir: str | Path | None = None,
              quiet: bool = False, petsc_options: dict | None = None) -> RunResult:
    """Run ``scene`` and write its outputs to ``out_dir`` (nothing is written if None).

    Raises:
        SolverError: after writing everything up to the last good step, with the summary
            marked incomplete.
    """
    kind = solver or scene.solver.kind
    g = scene.groups()
    prog = scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    fields_ = set(scene.output.fields) if out_dir is not None else set()
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        _check_writable(out)
        (out / "scene.toml").write_text(
            f"# resolved scene {scene.name!r}, solver {kind}\n" + tomli_w.dumps(scene.to_dict()))

    t_out, is_frame = output_schedule(scene)
    summary = {"scene": scene.name, "solver": kind, "complete": False, "error": None,
               "groups": groups_summary(scene), "outputs": sorted(fields_ | {"summary"})}
    if out is not None:
        write_summary(out / "summary.json", summary)

    problem = scene.rod_problem()
    stiff = problem.stiffness
    k0 = problem.kappa0
    force = g.EI / L**2
    ts_writer = TimeseriesWriter(out / "timeseries.csv") if "timeseries" in fields_ else None
    pvd = None
    if "vtu" in fields_:
        from postprocess.vtu import PVDWriter

        pvd = PVDWriter(out, L, R, g.EI)

    rows: dict[str, list] = {c: [] for c in TIMESERIES_COLUMNS}
    frames: list[RodState] = []
    frame_t: list[float] = []
    error: Exception | None = None
    wall0 = time.perf_counter()
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=float(prog.duration), unit="s", delay=1.0, leave=False,
                   bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s simulated [{elapsed}<"
                              "{remaining}]")
    solver_obj = None
    try:
        solver_obj = make_solver(scene, kind, petsc_options)
        for k, T, state in solver_obj.solve(t_out / g.t_star):
            t = float(t_out[k])
            w, dw = float(prog.omega(t)), float(prog.domega(t))
            tip_X, tip_Y = state.tip()
            row = {"t": t, "T": float(T), "Omega": w, "dOmega": dw,
                   "C": float(g.centrifugal_number(w)), "E": float(g.euler_number(dw)),
                   "Ym": state.midpoint_deflection(),
                   "tip_x": R - L + L * tip_X, "tip_y": L * tip_Y,
                   # reaction at the clamp (the internal force at S = 1), N
                   "N_clamp_x": np.nan if state.NX is None else force * float(state.NX[-1]),
                   "N_clamp_y": np.nan if state.NY is None else force * float(state.NY[-1])}
            for c, v in row.items():
                rows[c].append(v)
            if ts_writer is not None:
                ts_writer.write(row)
            if is_frame[k]:
                if "centreline" in fields_ or out is None:
                    frames.append(state)
                    frame_t.append(t)
                if pvd is not None:
                    pvd.write(t, state.S, state.X, state.Y, state.theta, state.NX, state.NY,
                              state.kappa, stiff(state.S), k0(state.S))
            if bar is not None:
                bar.update(t - bar.n)
    except (SolverError, KeyboardInterrupt) as exc:
        error = exc
    finally:
        if bar is not None:
            bar.close()
        if ts_writer is not None:
            ts_writer.close()

    columns = {c: np.asarray(v, float) for c, v in rows.items()}
    summary["wall_time"] = time.perf_counter() - wall0
    summary["solver_stats"] = dict(getattr(solver_obj, "stats", {}) or {})
    summary["t_end"] = float(columns["t"][-1]) if columns["t"].size else None
    if columns["t"].size:
        summary.update(metrics.onset(columns))
        summary["Ym_final"] = float(columns["Ym"][-1])
        if scene.support.kind == "arch":
            summary["snapped"] = metrics.snapped(columns["Ym"])
    summary["complete"] = error is None
    if error is not None:
        summary["error"] = f"{type(error).__name__}: {error}" if str(error) else \
            type(error).__name__
    if out is not None:
        if "centreline" in fields_ and frames:
            write_centreline(out / "centreline.npz", frames[0].S, frame_t,
                             np.asarray(frame_t) / g.t_star,
                             [f.X for f in frames], [f.Y for f in frames],
                             [f.theta for f in frames], L, R)
        if "plots" in fields_ and columns["t"].size > 1:
            from postprocess.plots import plot_midpoint_deflection

            plot_midpoint_deflection(columns, out / "Ym.png",
                                     f"{scene.name} ({kind})", summary)
        write_summary(out / "summary.json", summary)
    result = RunResult(columns, frames, summary, out, error)
    if error is not None:
        raise error
    return result


def petsc_args_to_dict(args: list[str], prefix: str = "-rod_") -> dict:
    """['-rod_snes_monitor', '-rod_snes_rtol', '1e-9'] -> {'snes_monitor': '', ...}."""
    out: dict[str, str] = {}
    i = 0
    while i < len(args):
        a = args[i]
        if not a.startswith(prefix):
            raise SceneError(f"unknown argument {a!r} (PETSc options must start with {prefix})")
        key = a[len(prefix):]
        val = ""
        if i + 1 < len(args) and not (args[i + 1].startswith("-") and
                                      not _is_number(args[i + 1])):
            val = args[i + 1]
            i += 1
        out[key] = val
        i += 1
    return out


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False

