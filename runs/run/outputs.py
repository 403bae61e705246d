"""What a run writes as it goes: the output schedule, the time-series rows, the files.

Files are written as the run goes (rows flushed, VTU frames written whole, centreline frames
streamed), so an interrupted or failed run leaves valid files up to its last good step; the PVD
collection, rewritten whole, lists the frames up to its last rewrite (every
:data:`COLLECTION_INTERVAL` s of wall, before every checkpoint and at the end). On resume the
writers keep what is on disk up to the checkpoint and append after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fem.problem import RodState
from postprocess.io import (
    TIMESERIES_COLUMNS,
    CentrelineWriter,
    TimeseriesWriter,
    write_columns_metadata,
)
from postprocess.safe_io import DamagedFileError
from runs.run.sanity import force_bound
from runs.scene.model import Scene

COLLECTION_INTERVAL = 2.0
"""Wall time [s] between rewrites of rod.pvd while a run goes (a rewrite costs about as much
as a frame, and more the longer the run; ParaView reloads it when the run ends)."""


def output_schedule(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Output times in s (every output.interval, and the end) and a mask of frame times."""
    dur = scene.program().duration
    dt = scene.output.interval
    n = int(math.floor(dur / dt + 1e-9))
    t = dt * np.arange(n + 1)
    if dur - t[-1] > 1e-9 * max(dur, 1.0):
        t = np.append(t, dur)
    per_frame = scene.output.frame_interval / dt  # (inf past 1e308: the first and last only)
    every = max(1, int(round(per_frame))) if per_frame < t.size else t.size
    frames = np.zeros(t.size, bool)
    frames[::every] = True
    frames[-1] = True
    return t, frames


class RunFiles:
    """The files a run writes as it goes (those in ``output.fields``).

    Opened for a fresh or a resumed run; ``write`` takes one output, ``close`` closes the
    streams.
    """

    def __init__(
        self, scene: Scene, out: Path | None, fields_: set, k_done: int, t_done: float | None
    ):
        g = scene.groups()
        self.out, self.fields = out, fields_
        if out is None:  # (nothing is written: no fields)
            assert not fields_
        self.L, self.R = scene.geometry.length, scene.geometry.radius
        problem = scene.rod_problem()
        self.stiff, self.k0 = problem.stiffness, problem.kappa0
        self.t_done = t_done
        self.frames = int(np.count_nonzero(output_schedule(scene)[1]))
        keep = k_done + 1 if t_done is not None else None
        self.columns = timeseries_columns(scene)
        self.ts = (
            TimeseriesWriter(out / "timeseries.csv", columns=self.columns, keep_rows=keep)
            if out is not None and "timeseries" in fields_
            else None
        )
        if out is not None and self.ts is not None:  # (the columns' units, beside the CSV)
            write_columns_metadata(out / "timeseries.csv", self.columns)
        self.width, self.thickness = scene.geometry.width, scene.thickness_at
        self.pvd = []  # rod.pvd and, if asked, rod_lab.pvd
        if out is not None and fields_ & {"vtu", "vtu_lab"}:
            from postprocess.vtu import PVDWriter

            self.pvd = [
                PVDWriter(
                    out,
                    self.L,
                    self.R,
                    g.EI,
                    keep_until=t_done,
                    frame=frame,
                    collection_every=COLLECTION_INTERVAL,
                )
                for frame, key in (("rotating", "vtu"), ("lab", "vtu_lab"))
                if key in fields_
            ]
        if out is not None and "vtu" in fields_:  # next to rod.pvd: ParaView in one step
            from postprocess.paraview import write_paraview_script

            write_paraview_script(out)
        self.cl: CentrelineWriter | None = None
        self.expect: dict = {}  # resume: the digests of the kept rows and frames

    def write(self, row: dict, state: RodState, frame: bool, frames: list) -> None:
        """One output: its time-series row and, at a frame, the centreline and VTU frame."""
        if self.ts is not None:
            self.ts.write(row)
        if not frame:
            return
        if self.out is None:
            frames.append(state)
        if "centreline" in self.fields and self.out is not None:
            if self.cl is None:
                self.cl = CentrelineWriter(
                    self.out,
                    state.S,
                    self.L,
                    self.R,
                    keep_until=self.t_done,
                    max_frames=self.frames,
                )
                check_kept(self.cl, self.expect.get("centreline_sha256"))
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

    def flush(self) -> None:
        """Everything written so far on disk and listed (before a checkpoint records it)."""
        for writer in self.pvd:
            writer.flush()

    def close(self) -> None:
        """Close the files (the PVD lists every frame; centreline.part becomes .npz)."""
        try:
            self.flush()
        finally:
            for w in (self.ts, self.cl):
                if w is not None:
                    w.close()


def check_kept(writer, expected) -> None:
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


@dataclass(frozen=True)
class LoadingRows:
    """What the rows of a run's outputs read off its program alone, for every output at once.

    Omega, dOmega/dt, C, E and phi at each output time, and the force bound of the sanity
    check (``runs.run.sanity.force_bound``), computed as arrays before the run: an output then
    costs only what its rod's state does. Lists of floats (``at`` indexes them).
    """

    omega: list[float]
    domega: list[float]
    C: list[float]
    E: list[float]
    phi: list[float]
    force_bound: list[float]

    @classmethod
    def of(cls, g, prog, t_out: np.ndarray) -> LoadingRows:
        """The rows of the outputs at times ``t_out`` [s] of the program ``prog``."""
        t = np.asarray(t_out, float)
        w = np.broadcast_to(np.asarray(prog.omega(t), float), t.shape)
        dw = np.broadcast_to(np.asarray(prog.domega(t), float), t.shape)
        phi = np.broadcast_to(np.asarray(prog.phi(t), float), t.shape)
        bound = np.broadcast_to(np.asarray(force_bound(g, prog, t), float), t.shape)
        return cls(
            w.tolist(),
            dw.tolist(),
            np.asarray(g.centrifugal_number(w), float).tolist(),
            np.asarray(g.euler_number(dw), float).tolist(),
            phi.tolist(),
            bound.tolist(),
        )

    def at(self, k: int) -> tuple[float, float, float, float, float]:
        """(Omega, dOmega, C, E, phi) of output k."""
        return self.omega[k], self.domega[k], self.C[k], self.E[k], self.phi[k]


def output_row(
    g,
    prog,
    L: float,
    R: float,
    t: float,
    T: float,
    state: RodState,
    gauge=None,
    loading: tuple[float, float, float, float, float] | None = None,
) -> dict:
    """The SI time-series row of one output (see :func:`timeseries_columns`).

    ``g``, ``prog``: the scene's groups and Omega(t) program; L, R: length and radius in m.
    Energies (``state.extra["energy"]``, dimensionless, in units of B/L) become J. ``gauge``
    (a ``runs.run.strain.StrainGauge``) gives ``max_surface_strain`` (nan without one).
    ``loading``: (Omega, dOmega, C, E, phi) at t when computed before (:class:`LoadingRows`).
    """
    force = g.EI / L**2
    if loading is None:
        loading = LoadingRows.of(g, prog, np.array([t])).at(0)
    w, dw, C, E, phi = loading
    tip_X, tip_Y = state.tip()
    return {
        "t": t,
        "T": float(T),
        "Omega": w,
        "dOmega": dw,
        "C": C,
        "E": E,
        "Ym": state.midpoint_deflection(),
        "tip_x": R - L + L * tip_X,
        "tip_y": L * tip_Y,
        # reaction at the clamp (the internal force at S = 1), N
        "N_clamp_x": np.nan if state.NX is None else force * float(state.NX[-1]),
        "N_clamp_y": np.nan if state.NY is None else force * float(state.NY[-1]),
        "phi": phi,
        "max_surface_strain": np.nan if gauge is None else gauge.largest(state),
        **{k: v * g.EI / L for k, v in state.extra.get("energy", {}).items()},
    }
