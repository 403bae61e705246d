"""Run a scene with one solver and write the common result files.

The solvers (``fem.mol.MoLSolver``, ``fem.fe.FESolver``) are generators yielding
``(k, T, RodState)`` at the requested dimensionless output times; this module turns each state
into SI rows and frames and decides what to write. Files are written as the run goes (rows
flushed, PVD rewritten per frame, centreline frames streamed, summary first written as
unfinished, the solver's state checkpointed at every frame) so an interrupted or failed run
leaves valid files up to its last good step and ``gyrorod run --resume DIR`` continues it.
They go into ``DIR.partial`` under the lock ``DIR.lock`` and become ``DIR`` when the run is
complete (``runs.rundir``), so a failure never touches the previous result in ``DIR``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
import zipfile
from array import array
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import tomli_w

from fem.problem import RodState, SolverError
from postprocess import metrics
from postprocess.io import (
    TIMESERIES_COLUMNS,
    CentrelineWriter,
    DamagedFileError,
    TimeseriesWriter,
    UnsafePathError,
    atomic_save_npz,
    atomic_write_text,
    json_default,
    open_nofollow,
    read_summary,
    read_timeseries,
    write_summary,
)
from runs import estimate as est_
from runs.estimate import auto_keys, initial_choice
from runs.limits import check_disk
from runs.petsc_options import check_command_line_options, check_scene_options
from runs.rundir import RunDirectory, read_state
from runs.scene import Scene, SceneError, check_solver_limits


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
    if auto_keys(scene, kind):  # (run_scene resolves them before; a direct caller gets this)
        scene = initial_choice(scene, kind)
    check_solver_limits(scene, kind)
    problem = scene.rod_problem()
    d = scene.discretization
    if kind == "mol":
        from fem.mol import MoLSolver

        return MoLSolver(problem, elements=d.elements, rtol=d.rtol, atol=d.atol)
    if kind == "fe":
        from fem.fe import FESolver

        # (a Scene built in Python skips validation: the scene's options pass the allow-list)
        opts = {**check_scene_options(scene.solver.petsc), **(petsc_options or {})}
        return FESolver(
            problem,
            elements=d.elements,
            time_step=d.time_step / scene.groups().t_star,
            rho_inf=d.rho_inf,
            petsc_options=opts,
            adaptive=d.adaptive,
            **({} if d.tolerance is None else {"tolerance": d.tolerance}),
            max_steps=d.max_steps,
            integrator=d.integrator,
            error_modes=d.error_modes,
            energy="energy" in scene.output.fields,
        )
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


CHECKPOINT = "checkpoint.npz"
_STOP = {"requested": False, "finishing": False}


def request_stop() -> None:
    """Ask the running ``run_scene`` to stop after its current output (signal handlers)."""
    _STOP["requested"] = True


def stop_requested() -> bool:
    """True once :func:`request_stop` was called for the running run."""
    return _STOP["requested"]


def finishing() -> bool:
    """True while a run writes how it ended (a second signal must not cut that short)."""
    return _STOP["finishing"]


def _arrays_digest(arrays: dict) -> str:
    """sha256 over every array's name, dtype, shape and bytes (a damaged checkpoint shows)."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _write_checkpoint(path: Path, solver_ck: dict, meta: dict) -> None:
    """checkpoint.npz, atomically: the solver's state, the runner's bookkeeping, a digest."""
    arrays = {f"solver.{k}": np.asarray(v) for k, v in solver_ck.items()}
    arrays.update({f"run.{k}": np.asarray(v) for k, v in meta.items()})
    arrays["digest"] = np.asarray(_arrays_digest(arrays))
    atomic_save_npz(path, **arrays)


class CheckpointError(ValueError):
    """A checkpoint.npz that is not one gyrorod wrote intact."""


def read_checkpoint(path: Path) -> tuple[dict, dict]:
    """(solver state, runner bookkeeping) from a checkpoint.npz.

    Raises:
        CheckpointError: not a readable .npz, object arrays, or contents that do not match the
            digest written with them (a checkpoint from before the digest is taken as is).
    """
    try:
        with open_nofollow(path, "rb") as fh, np.load(fh, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CheckpointError(f"not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    stored = arrays.pop("digest", None)
    if stored is not None and str(stored) != _arrays_digest(arrays):
        raise CheckpointError("its contents do not match their digest (damaged or edited)")
    solver = {k[7:]: _scalar(v) for k, v in arrays.items() if k.startswith("solver.")}
    meta = {k[4:]: _scalar(v) for k, v in arrays.items() if k.startswith("run.")}
    return solver, meta


def _scalar(a: np.ndarray):
    return a.item() if a.ndim == 0 else a


def _scene_digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def merge_stats(before: dict, after: dict) -> dict:
    """Solver statistics of a run resumed once: counters and times add up, extrema combine."""
    out = dict(before)
    for k, v in after.items():
        b = out.get(k)
        if isinstance(v, (int, float)) and isinstance(b, (int, float)):
            out[k] = (
                min(b, v)
                if k.startswith("min")
                else max(b, v)
                if k.startswith("max") or k.endswith("_max")
                else b + v
            )
        elif isinstance(v, list) and isinstance(b, list):
            out[k] = b + v
        elif v is not None or k not in out:
            out[k] = v
    return out


class _Outputs:
    """The files a run writes as it goes (those in ``output.fields``).

    Opened for a fresh or a resumed run; ``write`` takes one output, ``close`` closes the
    streams.
    """

    def __init__(
        self, scene: Scene, out: Path | None, fields_: set, k_done: int, t_done: float | None
    ):
        g = scene.groups()
        self.out, self.fields = out, fields_
        self.L, self.R = scene.geometry.length, scene.geometry.radius
        problem = scene.rod_problem()
        self.stiff, self.k0 = problem.stiffness, problem.kappa0
        self.t_done = t_done
        keep = k_done + 1 if t_done is not None else None
        self.columns = timeseries_columns(scene)
        self.ts = (
            TimeseriesWriter(out / "timeseries.csv", columns=self.columns, keep_rows=keep)
            if "timeseries" in fields_
            else None
        )
        self.width, self.thickness = scene.geometry.width, scene.thickness_at
        self.pvd = []  # rod.pvd and, if asked, rod_lab.pvd
        if fields_ & {"vtu", "vtu_lab"}:
            from postprocess.vtu import PVDWriter

            self.pvd = [
                PVDWriter(out, self.L, self.R, g.EI, keep_until=t_done, frame=frame)
                for frame, key in (("rotating", "vtu"), ("lab", "vtu_lab"))
                if key in fields_
            ]
        if "vtu" in fields_:  # next to rod.pvd: ParaView in one step
            from postprocess.paraview import write_paraview_script

            write_paraview_script(out)
        self.cl = None
        self.expect: dict = {}  # resume: the digests of the kept rows and frames

    def write(self, row: dict, state: RodState, frame: bool, frames: list) -> None:
        """One output: its time-series row and, at a frame, the centreline and VTU frame."""
        if self.ts is not None:
            self.ts.write(row)
        if not frame:
            return
        if self.out is None:
            frames.append(state)
        if "centreline" in self.fields:
            if self.cl is None:
                self.cl = CentrelineWriter(
                    self.out, state.S, self.L, self.R, keep_until=self.t_done
                )
                _check_kept(self.cl, self.expect.get("centreline_sha256"))
            self.cl.write(row["t"], row["T"], state.X, state.Y, state.theta)
        for writer in self.pvd:
            writer.write(
                row["t"],
                state.S,
                state.X,
                state.Y,
                state.theta,
                state.NX,
                state.NY,
                state.kappa,
                self.stiff(state.S),
                self.k0(state.S),
                width=self.width,
                thickness=self.thickness(self.L * state.S),
                omega=row["Omega"],
                domega=row["dOmega"],
                phi=row["phi"],
            )

    def close(self) -> None:
        """Close the streamed files (the centreline's part file becomes centreline.npz)."""
        for w in (self.ts, self.cl):
            if w is not None:
                w.close()


def _check_kept(writer, expected) -> None:
    """On resume: the rows / frames kept must be the ones the checkpoint saw written."""
    if expected and writer is not None and writer.digest() != str(expected):
        raise DamagedFileError(
            "the rows or frames kept up to the checkpoint are not the ones "
            "the run wrote (damaged or edited)"
        )


def timeseries_columns(scene: Scene) -> tuple[str, ...]:
    """The columns of a scene's timeseries.csv.

    ``postprocess.io.TIMESERIES_COLUMNS`` and, with ``energy`` in ``output.fields``, the
    energy balance (``fem.energy.COLUMNS``, in J).
    """
    if "energy" not in scene.output.fields:
        return TIMESERIES_COLUMNS
    from fem.energy import COLUMNS

    return (*TIMESERIES_COLUMNS, *COLUMNS)


def _row(g, prog, L: float, R: float, t: float, T: float, state: RodState) -> dict:
    """The SI time-series row of one output (see :func:`timeseries_columns`).

    ``g``, ``prog``: the scene's groups and Omega(t) program; L, R: length and radius in m.
    Energies (``state.extra["energy"]``, dimensionless, in units of B/L) become J.
    """
    force = g.EI / L**2
    w, dw = float(prog.omega(t)), float(prog.domega(t))
    tip_X, tip_Y = state.tip()
    return {
        "t": t,
        "T": float(T),
        "Omega": w,
        "dOmega": dw,
        "C": float(g.centrifugal_number(w)),
        "E": float(g.euler_number(dw)),
        "Ym": state.midpoint_deflection(),
        "tip_x": R - L + L * tip_X,
        "tip_y": L * tip_Y,
        # reaction at the clamp (the internal force at S = 1), N
        "N_clamp_x": np.nan if state.NX is None else force * float(state.NX[-1]),
        "N_clamp_y": np.nan if state.NY is None else force * float(state.NY[-1]),
        "phi": float(prog.phi(t)),
        **{k: v * g.EI / L for k, v in state.extra.get("energy", {}).items()},
    }


def _progress_bar(scene: Scene, quiet: bool, t_done: float | None):
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(
        total=float(scene.program().duration),
        unit="s",
        delay=1.0,
        leave=False,
        initial=0.0 if t_done is None else t_done,
        bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s simulated [{elapsed}<{remaining}]",
    )


def snap_summary(scene: Scene, columns: dict) -> dict:
    """An arch run's snap outcome (both readings, :func:`postprocess.metrics.snap_outcome`).

    ``snapped`` is the settled reading (the mean Ym over the final hold lies in the other
    well), ``snapped_first_passage`` the first-passage one; ``t_snap`` [s] the first entry into
    the other well, ``Ym_post_mean`` the final window's mean, ``final_well`` +1 / -1 / 0 (home,
    other, undecided).
    """
    ld = scene.loading
    window = ld.final_hold if (scene.omega_program is None and ld.kind == "protocol") else None
    o = metrics.snap_outcome(columns["t"], columns["Ym"], window)
    return {
        "snapped": o["snapped"],
        "snapped_first_passage": o["first_passage"],
        "t_snap": o["t_snap"],
        "final_well": o["final_well"],
        "Ym_post_mean": o["Ym_post_mean"],
        "t_last_crossing": o["t_last_crossing"],
    }


def refinement(scene: Scene, kind: str, levels: int = 1) -> dict:
    """The discretization ``levels`` levels finer in time (coarser if negative), as overrides.

    Overrides {"discretization.key": value}. One level: FE adaptive, tolerance / 8 (the global
    error ~ tol^(2/3) falls by 4); FE fixed, half the time step (by 4 again); MoL, rtol and
    atol / 10. The mesh stays: the snap outcome hinges on the time resolution of the arrest
    (the spatial error is small at the meshes used). Coarser FE adaptive tolerances are capped
    at 1e-2, MoL tolerances at 1e-2 (rtol) and 1e-3 (atol). A scene whose discretization is
    left to ``discretization.accuracy`` (auto keys) changes its target instead: by 4 a level.
    """
    d = scene.discretization
    if auto_keys(scene, kind):
        return {"discretization.accuracy": min(d.accuracy / 4.0**levels, 0.5)}
    if kind == "mol":
        f = 10.0**levels
        return {
            "discretization.rtol": min(d.rtol / f, 1e-2),
            "discretization.atol": min(d.atol / f, 1e-3),
        }
    if d.adaptive:
        return {"discretization.tolerance": min(d.tolerance / 8.0**levels, 1e-2)}
    return {"discretization.time_step": d.time_step / 2.0**levels}


def companion_scene(scene: Scene, kind: str, levels: int) -> tuple[Scene, str]:
    """The scene ``levels`` levels finer (coarser if negative) in time, and what changed.

    Without its own outcome check and writing nothing but the time series: the outcome
    check's companion run.
    """
    ref = refinement(scene, kind, levels)
    new = replace(
        scene.discretization,
        outcome_check=False,
        error_estimate=False,
        **{k.split(".", 1)[1]: v for k, v in ref.items()},
    )
    what = ", ".join(f"{k.split('.', 1)[1]} {v:.3g}" for k, v in ref.items())
    return replace(
        scene, discretization=new, output=replace(scene.output, fields=["timeseries"])
    ), what


def outcome_resolved(scene: Scene, columns: dict, fine: dict) -> dict:
    """Whether a run's snap outcome is resolved, judged against a companion rerun's columns.

    The companion differs by one level of time resolution (:func:`refinement`; the outcome
    check takes it one level coarser, whose error is about 4 times the run's). Resolved means:
    both readings of the outcome agree (first passage and settled well), the snap times agree
    to 1 ms, and the two trajectories agree (|dYm| < a quarter of |Ym(0)|) up to the decision:
    the last time either run crossed the chord toward its final well, or, without a snap, the
    deepest excursion toward the other well. After the decision an arrested arch rings
    chaotically (the runs part), but no longer leaves its well. If an error four times larger
    changes neither the outcome nor the path to it, the run's own error does not either.

    Returns:
        {"outcome_resolved", "outcome_check": {the companion run's readings, "t_decision" [s],
        "max_dYm_to_decision"}}.
    """
    window = (
        scene.loading.final_hold
        if (scene.omega_program is None and scene.loading.kind == "protocol")
        else None
    )
    a = metrics.snap_outcome(columns["t"], columns["Ym"], window)
    b = metrics.snap_outcome(fine["t"], fine["Ym"], window)
    t, y = np.asarray(columns["t"]), np.asarray(columns["Ym"])
    y_fine = np.interp(t, fine["t"], fine["Ym"])
    decided = [x["t_last_crossing"] for x in (a, b) if x["t_last_crossing"] is not None]
    if decided:
        t_dec = max(decided)
    elif a["first_passage"] or b["first_passage"]:
        t_dec = max(x["t_snap"] for x in (a, b) if x["t_snap"] is not None)
    else:  # no snap: the moment the midpoint came closest to the other well
        t_dec = float(t[np.argmax(-np.sign(y[0]) * y)])
    m = t <= t_dec + 1e-12
    dy = float(np.max(np.abs(y[m] - y_fine[m])))
    same = a["snapped"] == b["snapped"] and a["first_passage"] == b["first_passage"]
    if same and a["t_snap"] is not None:
        same = abs(a["t_snap"] - b["t_snap"]) <= 1e-3
    ok = bool(same and dy < 0.25 * abs(y[0]))
    return {
        "outcome_resolved": ok,
        "outcome_check": {
            "snapped": b["snapped"],
            "snapped_first_passage": b["first_passage"],
            "t_snap": b["t_snap"],
            "Ym_post_mean": b["Ym_post_mean"],
            "t_decision": t_dec,
            "max_dYm_to_decision": dy,
        },
    }


def solve_columns(
    scene: Scene, kind: str, petsc_options: dict | None = None, t_end: float | None = None
) -> dict:
    """Run a scene for its time series only (no files, no summary, no companions of its own).

    ``t_end`` [s]: stop after the first output at or after it (default: the whole protocol).
    A stop request (Ctrl-C, SIGTERM) ends it with KeyboardInterrupt after the current output.
    """
    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    t_out, _ = output_schedule(scene)
    if t_end is not None:
        t_out = t_out[: max(int(np.searchsorted(t_out, t_end)) + 1, 2)]
    rows: dict[str, array] = {c: array("d") for c in TIMESERIES_COLUMNS}
    solver = make_solver(scene, kind, petsc_options)
    for k, T, state in solver.solve(t_out / g.t_star):
        t = float(t_out[k])
        _check_finite(state, k, float(T), _force_bound(g, prog, t))
        for c, v in _row(g, prog, L, R, t, T, state).items():
            if c in rows:
                rows[c].append(v)
        if _STOP["requested"]:
            raise KeyboardInterrupt
    return {c: np.asarray(v, float) for c, v in rows.items()}


def _scalars(scene: Scene, columns: dict) -> dict:
    """The headline scalars of a companion's time series (what the estimate compares)."""
    if scene.support.kind == "arch":
        return snap_summary(scene, columns)
    out = metrics.onset(columns)
    out["onset"] = metrics.classify_onset(columns)["onset"]
    return out


def _companion_run(
    scene: Scene, kind: str, what: str, petsc_options=None, t_end: float | None = None
) -> dict:
    """A companion's {"columns": ...}, or {"error": ...} if its solver or scene failed.

    (E.g. N / 2 below the MoL's minimum.) An interrupt propagates.
    """
    try:
        return {"columns": solve_columns(scene, kind, petsc_options, t_end=t_end)}
    except (SolverError, SceneError) as exc:
        return {"error": f"{what}: {exc}"}


def companion_step(
    scene: Scene, kind: str, columns: dict, summary: dict, petsc_options=None
) -> dict:
    """The companion runs of a finished run: its error estimate and (arches) outcome check.

    With ``discretization.error_estimate``: the companions of
    :func:`runs.estimate.companions` (FE: 2 dt, then 2 dt and N / 2; Radau IIA: dt / 2, then
    N / 2; MoL: N / 2), combined by
    :func:`runs.estimate.estimate`. Arches with ``discretization.outcome_check``: the rerun
    one level coarser in time (:func:`companion_scene`), which decides whether the snap
    outcome is resolved (:func:`outcome_resolved`); for the FE it is the estimate's first
    companion, run once. A companion that fails leaves the outcome unresolved and the
    estimate empty; an interrupted one (Ctrl-C) is reported as such, the run itself stays
    complete.

    Returns:
        The summary's additions: ``estimate`` (with its ``wall_time``) and, for arches,
        ``outcome_resolved`` and ``outcome_check``.
    """
    d = scene.discretization
    check = scene.support.kind == "arch" and d.outcome_check
    if not (d.error_estimate or check) or columns["t"].size < 2:
        return {}
    comps = est_.companions(scene, kind) if d.error_estimate else []
    jobs = [(est_.companion_scene(scene, c), c.what) for c in comps]
    i_check = None
    if check:
        sets = refinement(scene, kind, -1)
        i_check = next((i for i, c in enumerate(comps) if c.sets == sets), None)
        if i_check is None:  # (the MoL's, or without an estimate)
            jobs.insert(0, companion_scene(scene, kind, -1))
            i_check = 0
    add, results = {}, []
    t0 = time.perf_counter()
    for sc, what in jobs:
        try:
            results.append(_companion_run(sc, kind, what, petsc_options))
        except KeyboardInterrupt:  # (the run itself is complete and stays so)
            results = None
            break
    wall = time.perf_counter() - t0
    if results is None:
        if check:
            add.update(
                outcome_resolved=None,
                outcome_check={"companion": jobs[i_check][1], "error": "interrupted"},
            )
        if d.error_estimate:
            add["estimate"] = {
                "companions": [c.what for c in comps],
                "max_dYm": None,
                "note": "interrupted",
            }
        return add
    window = None
    if check:
        r, what = results[i_check], jobs[i_check][1]
        if "error" in r:
            add.update(
                outcome_resolved=False,
                outcome_check={"companion": what, "error": r["error"], "wall_time": wall},
            )
        else:
            res = outcome_resolved(scene, columns, r["columns"])
            window = res["outcome_check"]["t_decision"]
            res["outcome_check"].update(companion=what, wall_time=wall)
            add.update(res)
    if d.error_estimate:
        runs = results[len(results) - len(comps) :]
        for r in runs:
            if "columns" in r:
                r["summary"] = _scalars(scene, r["columns"])
        decision = None
        fine = est_.decision_companion(scene, kind) if window is not None else None
        if fine is not None:
            t1 = time.perf_counter()
            try:
                decision = (
                    fine,
                    _companion_run(
                        est_.companion_scene(scene, fine), kind, fine.what, petsc_options
                    ),
                )
                if "columns" in decision[1]:
                    decision[1]["summary"] = _scalars(scene, decision[1]["columns"])
            except KeyboardInterrupt:
                decision = (fine, {"error": f"{fine.what}: interrupted"})
            wall += time.perf_counter() - t1
        e = est_.estimate(
            scene,
            kind,
            columns,
            summary,
            comps,
            runs,
            window=window,
            decision=decision,
            finer=est_.finer_in_time(scene, kind),
        )
        e["wall_time"] = wall
        add["estimate"] = e
    return add


def outcome_check(scene: Scene, kind: str, columns: dict, petsc_options=None) -> dict:
    """Rerun an arch one level coarser (:func:`companion_scene`) and judge its outcome.

    See :func:`outcome_resolved`; a companion run that fails leaves the outcome unresolved. The
    companion is coarser, not finer, so that the check costs about half the run (a finer one
    would cost twice the run); a bisection that meets an unresolved outcome reruns the point
    one level finer (``runs.critical``). (:func:`companion_step` does this and the error
    estimate together.)
    """
    sc = replace(
        scene,
        discretization=replace(scene.discretization, outcome_check=True, error_estimate=False),
    )
    return companion_step(sc, kind, columns, {}, petsc_options)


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


def _finish_summary(
    summary: dict,
    scene: Scene,
    columns: dict,
    stats: dict,
    meta: dict,
    resume: bool,
    wall: float,
    error: Exception | None,
) -> None:
    """Fill in the summary's wall time, solver statistics, metrics and completion."""
    summary["wall_time"] = float(meta.get("wall_time", 0.0)) + wall
    summary["solver_stats"] = merge_stats(_json(meta.get("stats")), stats) if resume else stats
    summary["t_end"] = float(columns["t"][-1]) if columns["t"].size else None
    if columns["t"].size:
        summary["Ym_final"] = float(columns["Ym"][-1])
        if scene.support.kind == "arch":  # (an arch starts beyond |Ym| = 0.15: no onset)
            summary.update(snap_summary(scene, columns))
        else:
            summary.update(metrics.onset(columns))
            from runs.onset import onset_summary  # buckling or transient? (runs.onset)

            summary.update(onset_summary(scene, columns, make_solver))
        if "energy_residual" in columns:
            summary["energy_balance"] = energy_balance(columns)
    summary["complete"] = error is None
    if error is not None:
        summary["error"] = (
            f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
        )


UNFINISHED = (
    "unfinished: the run is in progress, or was killed before it could record why it stopped"
)
"""The error a summary names until the run records its end (what a SIGKILL leaves)."""


def partial_dir(out_dir: str | Path) -> Path:
    """Where a run into ``out_dir`` writes as it goes and leaves its files if it fails.

    That is ``out_dir`` + ``.partial`` (see ``runs.rundir``); also where an interrupted run
    waits for ``--resume``.
    """
    return RunDirectory(out_dir, flag="--resume").partial  # (DIR.partial itself: the same)


def run_scene(
    scene: Scene,
    solver: str | None = None,
    out_dir: str | Path | None = None,
    quiet: bool = False,
    petsc_options: dict | None = None,
    resume: bool = False,
    overwrite: bool = False,
    wait: bool = False,
) -> RunResult:
    """Run ``scene`` and write its outputs to ``out_dir`` (nothing is written if None).

    Keys of ``[discretization]`` left auto are first chosen for ``discretization.accuracy``
    (:func:`runs.estimate.initial_choice`); after the run its companion runs give the error
    estimate (:func:`companion_step`) and, if the estimate misses the target, the run is
    repeated with a finer choice (:func:`runs.estimate.refine_choice`, at most
    ``runs.estimate.MAX_ATTEMPTS`` runs; the last one's files stay). The summary's
    ``accuracy`` says what was chosen and whether the target is met; scene.toml holds the
    discretization actually used, so a rerun of it repeats the last run.

    Frames (``RunResult.frames``) are kept in memory only when nothing is written (library
    use); a run that writes streams them to centreline.npz / the VTU frames, so its memory does
    not grow with the run's length. The files are written as the run goes into
    ``out_dir.partial`` (:func:`partial_dir`), under the exclusive lock ``out_dir.lock``, and
    moved to ``out_dir`` when the run completes, replacing the previous run there; a failed or
    interrupted run leaves ``out_dir`` as it was and its own files in ``out_dir.partial``
    (``runs.rundir`` has the policy). With ``resume``, ``out_dir`` names an interrupted run of
    this scene: the run continues from its ``checkpoint.npz`` (written at every frame while
    ``checkpoint`` is among ``output.fields``) and appends to its files; see
    :func:`resume_run`.

    Args:
        scene: the scene (SI units).
        solver: "fe" or "mol" (default the scene's ``[solver] kind``).
        out_dir: the run directory, or None to write nothing.
        quiet: no progress bar.
        petsc_options: FE options (without the ``rod_`` prefix) over the scene's.
        resume: continue the interrupted run of ``out_dir``.
        overwrite: replace whatever ``out_dir`` holds, and discard an interrupted run in
            ``out_dir.partial`` (without it, both are refused with a SceneError).
        wait: wait for another process writing ``out_dir`` instead of refusing.

    Returns:
        The time-series columns (SI), the frames (only without ``out_dir``) and the summary.

    Raises:
        SceneError: before anything is written (a scene beyond the solver's limits, bad PETSc
            options, a busy or foreign ``out_dir``; on resume, a damaged run directory).
        SolverError: after writing everything up to the last good step into
            ``out_dir.partial``, with the summary marked incomplete and naming the error; also
            OSError (e.g. a full disk) and KeyboardInterrupt (a stop request) the same way.
    """
    kind = solver or scene.solver.kind
    auto = () if resume else auto_keys(scene, kind)
    first = initial_choice(scene, kind) if auto else scene
    # before anything is written: the solver's limits and the run's size, the options
    check_solver_limits(first, kind, writes=out_dir is not None)
    check_command_line_options(petsc_options, kind, scene.solver.petsc)
    acc = {
        "target": scene.discretization.accuracy,
        "chosen": list(auto),
        "attempts": [],
        "wall0": time.perf_counter(),
    }
    if out_dir is None:
        if resume:
            raise SceneError("resume: needs the output directory of the interrupted run")
        return _attempts(first, kind, None, quiet, petsc_options, False, acc)
    with RunDirectory(
        out_dir, wait=wait, should_stop=stop_requested, flag="--resume" if resume else "--out"
    ) as rd:
        if not resume:
            check_disk(first, kind, rd.target.parent)
        work = rd.resume() if resume else rd.fresh(overwrite)
        res = _attempts(
            first, kind, work, quiet, petsc_options, resume, acc, fresh=lambda: rd.fresh(True)
        )
        rd.promote()
    res.out_dir = rd.target
    return res


def _attempts(
    scene: Scene,
    kind: str,
    out: Path | None,
    quiet: bool,
    petsc_options,
    resume: bool,
    acc: dict,
    fresh=None,
) -> RunResult:
    """The run, repeated finer (into an emptied ``out``, ``fresh()``) while it misses its target.

    Only keys left auto are refined (``acc["chosen"]``); without any, one run.
    """
    auto = tuple(acc["chosen"])
    current = scene
    for attempt in range(est_.MAX_ATTEMPTS if auto else 1):
        if attempt and out is not None:
            out = fresh()
        res = _run(current, kind, out, quiet, petsc_options, resume, acc)
        s = res.summary
        if not (
            auto
            and s["accuracy"]["met"] is False
            and attempt + 1 < est_.MAX_ATTEMPTS
            and not _STOP["requested"]
        ):
            break
        nxt = est_.refine_choice(current, kind, s["estimate"], auto)
        if nxt is None:
            break
        check_solver_limits(nxt, kind, writes=out is not None)
        current = nxt
    return res


def _run(
    scene: Scene,
    kind: str,
    out: Path | None,
    quiet: bool,
    petsc_options: dict | None,
    resume: bool,
    acc: dict | None = None,
) -> RunResult:
    """The run itself, writing into ``out`` (the locked staging directory) or nowhere.

    Then its companion runs (:func:`companion_step`) and, with ``acc`` (the accuracy target,
    the keys chosen for it, the attempts so far: :func:`_attempts`), the summary's
    ``accuracy`` and ``discretization``.
    """
    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    fields_ = set(scene.output.fields) if out is not None else set()
    scene_text = tomli_w.dumps(scene.to_dict())
    t_out, is_frame = output_schedule(scene)
    solver_ck, meta = None, {}
    if resume:
        solver_ck, meta = _resume_state(out, scene_text, kind, t_out, timeseries_columns(scene))
    elif out is not None:
        note = ""
        if acc and acc["chosen"]:
            note = (
                f"; {', '.join(acc['chosen'])} chosen for discretization.accuracy = "
                f"{acc['target']:g} (run {len(acc['attempts']) + 1})"
            )
        atomic_write_text(
            out / "scene.toml",
            f"# resolved scene {scene.name!r}, solver {kind}{note}\n" + scene_text,
        )

    k_done = int(meta["k"]) if resume else -1  # last output already on disk
    t_done = float(t_out[k_done]) if resume else None
    # until the run records its end, the summary on disk says it is unfinished (all a SIGKILL
    # leaves; "error": null would read as "no error")
    summary = {
        "scene": scene.name,
        "solver": kind,
        "complete": False,
        "error": UNFINISHED,
        "groups": groups_summary(scene),
        "outputs": sorted(fields_ | {"summary"}),
    }
    if resume:
        summary["resumed_from"] = [*json.loads(str(meta["resumed_from"])), t_done]
    if out is not None:
        write_summary(out / "summary.json", summary)
    summary["error"] = None
    try:
        files = _Outputs(scene, out, fields_, k_done, t_done)
        if resume:
            files.expect = {k: meta.get(k) for k in ("csv_sha256", "centreline_sha256")}
            _check_kept(files.ts, files.expect["csv_sha256"])
    except (UnsafePathError, DamagedFileError) as exc:
        raise _classify_error(exc, resume, out) from None

    # float64 arrays, not lists of Python floats: 8 bytes a value (a long run's memory)
    rows: dict[str, array] = {c: array("d") for c in files.columns}
    if resume:  # the columns so far, for the summary's metrics
        before = (
            _resumed_columns(out, k_done, t_out)
            if "timeseries" in fields_
            else {c: meta[f"col.{c}"] for c in files.columns}
        )
        for c in files.columns:
            rows[c] = array("d", np.atleast_1d(before[c])[: k_done + 1])
    frames: list[RodState] = []
    digest = _scene_digest(scene_text)
    error: BaseException | None = None
    wall0 = time.perf_counter()
    bar = _progress_bar(scene, quiet, t_done)
    solver_obj = None
    _STOP.update(requested=False, finishing=False)
    k = k_done
    try:
        solver_obj = make_solver(scene, kind, petsc_options)
        for k, T, state in solver_obj.solve(t_out / g.t_star, resume=solver_ck):
            t = float(t_out[k])
            _check_finite(state, k, float(T), _force_bound(g, prog, t))
            row = _row(g, prog, L, R, t, T, state)
            for c, v in row.items():
                rows[c].append(v)
            files.write(row, state, bool(is_frame[k]), frames)
            if (
                (is_frame[k] or _STOP["requested"])
                and "checkpoint" in fields_
                and k < t_out.size - 1
            ):
                extra = (
                    {}
                    if "timeseries" in fields_
                    else {f"col.{c}": np.asarray(v, float) for c, v in rows.items()}
                )
                _write_checkpoint(
                    out / CHECKPOINT,
                    solver_obj.checkpoint(),
                    {
                        "k": k,
                        "t": t,
                        "scene_sha256": digest,
                        "solver": kind,
                        "wall_time": float(meta.get("wall_time", 0.0))
                        + time.perf_counter()
                        - wall0,
                        "stats": json.dumps(
                            merge_stats(_json(meta.get("stats")), dict(solver_obj.stats)),
                            default=json_default,
                        ),
                        "resumed_from": json.dumps(summary.get("resumed_from", [])),
                        "csv_sha256": files.ts.digest() if files.ts is not None else "",
                        "centreline_sha256": files.cl.digest() if files.cl is not None else "",
                        **extra,
                    },
                )
            if bar is not None:
                bar.update(t - bar.n)
            if _STOP["requested"]:
                raise KeyboardInterrupt
    except BaseException as exc:  # noqa: B036 - recorded in the summary, raised again below
        # (on resume the centreline file is first read at the first frame after the cut)
        error = _classify_error(
            exc,
            resume and (k == k_done or isinstance(exc, (UnsafePathError, DamagedFileError))),
            out,
        )
        if _STOP["requested"] and not isinstance(
            error, (KeyboardInterrupt, SolverError, SceneError, OSError)
        ):
            # a second signal's KeyboardInterrupt that a library turned into its own error
            # (measured: VTK's lazy importer made it an ImportError): it is the interruption
            error = KeyboardInterrupt(f"stopped by a second signal ({type(exc).__name__}: {exc})")
    finally:
        # from here a second Ctrl-C / SIGTERM no longer cuts the run short: the summary must
        # be written to say how it ended (the CLI's handler reads this flag)
        _STOP["finishing"] = True
        if bar is not None:
            bar.close()
    try:
        files.close()
    except OSError as exc:
        error = error or exc

    columns = {c: np.asarray(v, float) for c, v in rows.items()}
    _finish_summary(
        summary,
        scene,
        columns,
        dict(getattr(solver_obj, "stats", {}) or {}),
        meta,
        resume,
        time.perf_counter() - wall0,
        error,
    )
    if error is None:  # (the summary on disk says "unfinished" until they are done too)
        summary.update(companion_step(scene, kind, columns, summary, petsc_options))
    if acc is not None:
        _accuracy_summary(summary, scene, kind, acc)
    if out is not None:
        # order: plots, the summary (complete), then the checkpoint goes. A kill at any moment
        # leaves a run that is either resumable (checkpoint, summary incomplete) or complete.
        try:
            if "plots" in fields_ and columns["t"].size > 1:
                from postprocess.plots import plot_midpoint_deflection

                plot_midpoint_deflection(columns, out / "Ym.png", f"{scene.name} ({kind})", summary)
            write_summary(out / "summary.json", summary)
            if error is None:
                (out / CHECKPOINT).unlink(missing_ok=True)
        except OSError as exc:
            if error is None:
                error = exc
                _finish_summary(summary, scene, columns, {}, meta, resume, 0.0, error)
                try:
                    write_summary(out / "summary.json", summary)
                except OSError:
                    pass  # the summary on disk still says the run is unfinished
    result = RunResult(
        columns, frames, summary, out, error if isinstance(error, Exception) else None
    )
    if error is not None:
        raise error
    return result


def _accuracy_summary(summary: dict, scene: Scene, kind: str, acc: dict) -> None:
    """The summary's ``accuracy`` (target, chosen keys, attempts) and ``discretization``."""
    e = summary.get("estimate") or {}
    err = est_.target_error(e, scene)
    d = scene.discretization
    acc["attempts"].append(
        {
            "elements": d.elements,
            "time_step": d.time_step,
            "tolerance": d.tolerance if d.adaptive else None,
            "estimated_error": err,
            "wall_time": summary.get("wall_time"),
            **(
                {"time_order_observed": e["time_order_observed"]}
                if "time_order_observed" in e
                else {}
            ),
        }
    )
    summary["accuracy"] = {
        "target": acc["target"],
        "chosen": list(acc["chosen"]),
        "met": est_.target_met(e, scene, acc["target"]),
        "estimated_error": err,
        "attempts": list(acc["attempts"]),
    }
    summary["discretization"] = (
        {
            "elements": d.elements,
            "time_step": d.time_step,
            "adaptive": d.adaptive,
            "tolerance": d.tolerance,
            "integrator": d.integrator,
            "rho_inf": d.rho_inf,
            "error_modes": d.error_modes,
        }
        if kind == "fe"
        else {"elements": d.elements, "rtol": d.rtol, "atol": d.atol}
    )
    summary["wall_time_total"] = time.perf_counter() - acc["wall0"]


def _classify_error(exc: BaseException, before_first_output: bool, out) -> BaseException:
    """The error a run ends with, as the CLI reports it.

    PETSc's own errors become a SolverError; on resume, a checkpoint the solver cannot take
    (before its first output) or a damaged result file becomes a SceneError.
    """
    if type(exc).__module__.startswith("petsc4py"):
        code = exc.args[0] if exc.args else "?"
        return SolverError("PETSc error", reason=f"PETSC_ERROR_{code}")
    if isinstance(exc, (UnsafePathError, DamagedFileError)) and before_first_output:
        return SceneError(
            f"--resume {str(out)!r}: its files cannot be continued ({exc}); run it again"
        )
    if before_first_output and isinstance(exc, (ValueError, KeyError, IndexError, TypeError)):
        return SceneError(
            f"--resume {str(out)!r}: its checkpoint.npz does not fit this scene "
            f"and solver ({type(exc).__name__}: {exc}); run it again"
        )
    return exc


def _resumed_columns(out: Path, k_done: int, t_out: np.ndarray) -> dict:
    """timeseries.csv of the interrupted run: its first k_done + 1 rows must be this run's."""
    try:
        cols = read_timeseries(out / "timeseries.csv")
        t = np.atleast_1d(cols["t"])[: k_done + 1]
        ok = (
            t.size == k_done + 1
            and all(
                np.all(np.isfinite(np.atleast_1d(cols[c])[: k_done + 1]))
                for c in ("t", "T", "Omega", "Ym")
            )
            and np.allclose(t, t_out[: k_done + 1], rtol=1e-9, atol=1e-12)
        )
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        ok = False
    if not ok:
        raise SceneError(
            f"--resume {str(out)!r}: its timeseries.csv does not hold the rows "
            "up to the checkpoint (damaged or edited); run it again"
        )
    return cols


REACH_SLACK = 1e-2
"""An inextensible rod of length 1 clamped at (1, 0) has every point within distance 1 of the
clamp; a state further out than 1 + REACH_SLACK (dimensionless) is not a solution."""

FORCE_FACTOR = 1e4
"""|N| (dimensionless, N L^2 / B) beyond FORCE_FACTOR (10 + C (1 + delta) + |E| (1 + delta))
is refused as absurd. The internal force is the integral of the loads along the rod (at most
~C (1 + delta) centrifugal, ~|E| (1 + delta) Euler) plus elastic and inertial forces of
order ten; 1e4 leaves room for snap-through transients (a resolved arrest of the shipped arch
at alpha = 30 peaks at ~1.2e3, 2e-4 of the bound)."""


def _force_bound(g, prog, t: float) -> float:
    """The force beyond which a state is absurd at time t (see :data:`FORCE_FACTOR`)."""
    C = abs(float(g.centrifugal_number(prog.omega(t))))
    E = abs(float(g.euler_number(prog.domega(t))))
    return FORCE_FACTOR * (10.0 + (C + E) * (1.0 + g.delta))


def _check_finite(state: RodState, k: int, T: float, force_bound: float = math.inf) -> None:
    """No NaN, Inf or absurd state reaches an output file: it ends the run as a solver failure.

    Absurd: a point further from the clamp than the rod is long (:data:`REACH_SLACK`), or an
    internal force beyond ``force_bound`` (a tolerance so loose that the integrator returns
    nonsense, e.g. the MoL at atol = 1e308, gave clamp forces of 1e146 N).
    """
    for name in ("X", "Y", "theta", "NX", "NY", "kappa"):
        v = getattr(state, name)
        if v is not None and not np.all(np.isfinite(v)):
            raise SolverError(
                "non-finite state", step=k, T=T, reason=f"NaN/Inf in {name} at output {k}"
            )
    reach = float(np.max(np.hypot(np.asarray(state.X) - 1.0, np.asarray(state.Y))))
    if reach > 1.0 + REACH_SLACK:
        raise SolverError(
            "absurd state",
            step=k,
            T=T,
            reason=f"a point lies {reach:.6g} rod lengths from the clamp (at most 1) at output {k}",
        )
    if state.NX is not None and state.NY is not None:
        n = float(np.max(np.hypot(state.NX, state.NY)))
        if n > force_bound:
            raise SolverError(
                "absurd state",
                step=k,
                T=T,
                reason=f"internal force {n:.3g} (N L^2/B) beyond {force_bound:.3g} at output {k}",
            )


def _json(text) -> dict:
    return json.loads(str(text)) if text is not None else {}


def _first_line(path: Path) -> str:
    with open(path) as f:
        return f.readline().strip()


def _resume_state(
    out: Path,
    scene_text: str,
    kind: str,
    t_out: np.ndarray,
    columns: tuple[str, ...] = TIMESERIES_COLUMNS,
):
    """Check that ``out`` holds an interrupted run of this scene; its checkpoint.

    Every file read is checked (a damaged or crafted summary, checkpoint, CSV or PVD gives one
    SceneError naming it, never a traceback).
    """
    where = f"--resume {str(out)!r}"
    summ = out / "summary.json"
    if not os.path.lexists(summ):
        raise SceneError(f"{where}: no summary.json there (not a gyrorod run)")
    try:
        s = read_summary(summ)
    except (OSError, ValueError) as exc:
        raise SceneError(
            f"{where}: its summary.json is not readable ({exc}); run it again"
        ) from None
    if not isinstance(s, dict):
        raise SceneError(f"{where}: its summary.json is not a gyrorod summary; run it again")
    if s.get("complete") is True:
        raise SceneError(f"{where}: the run is complete; nothing to resume")
    ck = out / CHECKPOINT
    if not os.path.lexists(ck):
        raise SceneError(
            f"{where}: no {CHECKPOINT} (the run stopped before "
            "its first frame, or 'checkpoint' is not in output.fields); "
            "run it again instead"
        )
    csv = out / "timeseries.csv"
    if os.path.lexists(csv) and _first_line(csv) != ",".join(columns):
        raise SceneError(
            f"{where}: its timeseries.csv has other columns than "
            "this gyrorod writes (a run from an older version, or damaged); run it "
            "again"
        )
    try:
        solver_ck, meta = read_checkpoint(ck)
    except CheckpointError as exc:
        raise SceneError(f"{where}: its {CHECKPOINT} is {exc}; run it again") from None
    need = ("k", "t", "solver", "scene_sha256", "resumed_from")
    missing = [m for m in need if m not in meta]
    if missing:
        raise SceneError(
            f"{where}: its {CHECKPOINT} lacks {', '.join(missing)} (not a "
            "gyrorod checkpoint); run it again"
        )
    if str(meta["solver"]) != kind:
        raise SceneError(
            f"{where}: the checkpoint is from solver {str(meta['solver'])!r}, not {kind!r}"
        )
    if str(meta["scene_sha256"]) != _scene_digest(scene_text):
        raise SceneError(
            f"{where}: the scene differs from the one the run "
            "started with (scene.toml); resume takes no overrides"
        )
    try:
        k, t_ck = int(meta["k"]), float(meta["t"])
        json.loads(str(meta["resumed_from"]))
        json.loads(str(meta.get("stats", "{}")))
    except (TypeError, ValueError) as exc:
        raise SceneError(
            f"{where}: its {CHECKPOINT} has a malformed entry ({exc}); run it again"
        ) from None
    if not (0 <= k < t_out.size - 1 and abs(t_out[k] - t_ck) <= 1e-12 * max(1.0, t_out[k])):
        raise SceneError(f"{where}: checkpoint time {t_ck} s is not an output time of this scene")
    return solver_ck, meta


def _first_line(path: Path) -> str:
    try:
        with open_nofollow(path, "r", errors="replace") as f:
            return f.readline(4096).strip()
    except UnsafePathError as exc:
        raise SceneError(f"--resume: {path.name} {exc.strerror}; run it again") from None
    except OSError:
        return ""


def resume_run(
    out_dir: str | Path, quiet: bool = False, petsc_options: dict | None = None, wait: bool = False
) -> RunResult:
    """Continue the interrupted run of ``out_dir`` (in ``out_dir.partial``) from its checkpoint.

    The scene and the solver are the ones in its scene.toml and summary.json; on completion
    the run moves to ``out_dir`` (``out_dir`` itself may also name the ``.partial``
    directory, or an interrupted run written before the staging layout).
    """
    from runs.scene import load_scene

    with RunDirectory(out_dir, wait=wait, should_stop=stop_requested, flag="--resume") as rd:
        work = rd.resume()
        where = f"--resume {str(out_dir)!r}"
        toml = work / "scene.toml"
        if not os.path.lexists(toml):
            raise SceneError(f"{where}: no scene.toml there (not a gyrorod run)")
        if os.path.islink(toml):
            raise SceneError(f"{where}: its scene.toml is a symbolic link; refused")
        scene = load_scene(toml)
        summ = read_state(work)
        scene = dataclasses.replace(scene, name=str(summ.get("scene", scene.name)))
        kind = summ.get("solver") or scene.solver.kind
        if kind not in ("fe", "mol"):
            raise SceneError(
                f"{where}: its summary.json names solver {kind!r}, not 'fe' or 'mol'; run it again"
            )
        check_solver_limits(scene, kind)
        check_command_line_options(petsc_options, kind, scene.solver.petsc)
        res = _run(scene, kind, work, quiet, petsc_options, resume=True)
        rd.promote()
    res.out_dir = rd.target
    return res
