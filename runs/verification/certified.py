"""Arch runs cut at their energy certificate: the outcome decided, the ringing not computed.

:func:`certified_run` runs a scene's solver (no files), feeds its states to
``fem.certificate.EnergyCertificate`` (the FE: every accepted step's end; the MoL: its
outputs) and stops ``stop_after`` seconds after the certificate, or runs the whole protocol.
It returns the time series (the columns of a reference: t, C, E, Ym, tip_x, tip_y), the
certificate, the energy history of the final hold and what the run cost. The MoL references of
the arches (``runs.verification.reference``) and the arch studies
(``runs.studies.arch_references``, ``certificate_check``, ``arch_cost``) use it; a normal run
certifies its outcome through the same callback (``runs.run.certify``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from fem.barrier import Barrier
from fem.certificate import Certificate, CertificateWatch, EnergyCertificate
from postprocess.metrics import snap_outcome
from runs.run.certify import barrier_for, hold_start
from runs.run.outputs import output_schedule
from runs.run.solver import make_solver
from runs.scene import Scene
from runs.scene.choice import initial_choice

COLUMNS = ("t", "C", "E", "Ym", "tip_x", "tip_y")
"""The columns of :attr:`CertifiedRun.columns` (those of the stored references)."""


@dataclass
class CertifiedRun:
    """One arch run and its certificate.

    Attributes:
        label, kind: what ran ("fe" / "mol").
        columns: t [s], C, E, Ym, tip_x, tip_y [m] at the outputs up to where it stopped.
        certificate: the certificate (None: not certified by the end).
        t_certified: its time [s]; t_hold: the final hold's start [s]; t_end: the last output.
        stopped: the run was cut after its certificate (not run to the protocol's end).
        first_passage, t_snap: the first-passage reading (``postprocess.metrics.snap_outcome``).
        settled: the settled reading's final well (+1, -1, 0) if the run reached the end.
        final_side: the separator at the last state observed in the hold.
        rise: the largest rise of H above its running minimum in the hold.
        contradictions: states after the certificate on the other side below the barrier.
        wall: wall time [s] of the solve (barrier excluded); barrier_wall: the barrier's.
        steps: accepted steps.
        barrier: the landscape used.
        history: (t [s], H, phi, Pi, allowance) in the hold.
    """

    label: str
    kind: str
    columns: dict
    certificate: Certificate | None
    t_certified: float | None
    t_hold: float
    t_end: float
    stopped: bool
    first_passage: bool
    t_snap: float | None
    settled: int | None
    final_side: float
    rise: float
    contradictions: int
    wall: float
    barrier_wall: float
    steps: int
    barrier: Barrier = field(repr=False)
    history: np.ndarray = field(repr=False)

    @property
    def t(self) -> np.ndarray:
        """The output times [s]."""
        return self.columns["t"]

    @property
    def Ym(self) -> np.ndarray:
        """The midpoint deflection at the outputs."""
        return self.columns["Ym"]

    @property
    def well(self) -> int | None:
        """The certified well (+1 home, -1 snapped) or None."""
        return None if self.certificate is None else self.certificate.well

    def row(self) -> dict:
        """The run's scalars (for tables and JSON)."""
        c = self.certificate
        return {
            "label": self.label,
            "kind": self.kind,
            "first_passage": self.first_passage,
            "t_snap": self.t_snap,
            "certified_well": self.well,
            "t_certified": self.t_certified,
            "after_hold": None if c is None else self.t_certified - self.t_hold,
            "margin": None if c is None else c.margin,
            "allowance": None if c is None else c.allowance,
            "barrier_height": self.barrier.height,
            "settled": self.settled,
            "final_side": self.final_side,
            "t_end": self.t_end,
            "stopped": self.stopped,
            "rise": self.rise,
            "contradictions": self.contradictions,
            "wall": self.wall,
            "barrier_wall": self.barrier_wall,
            "steps": self.steps,
        }


def certified_run(
    scene: Scene,
    kind: str,
    stop_after: float | None = 0.0,
    label: str = "",
    barrier: Barrier | None = None,
    energy: bool = True,
) -> CertifiedRun:
    """Run ``scene`` with the certificate; stop ``stop_after`` s after it (None: never).

    Args:
        scene: an arch scene with a protocol (its final hold is the certificate's hold).
        kind: "fe" or "mol".
        stop_after: seconds to run on after the certificate (0: stop at it; None: the whole
            protocol).
        label: for the tables.
        barrier: the landscape (default: :func:`barrier_for` the scene and its solver).
        energy: FE: run the energy balance (its residual is the certificate's allowance).
    """
    scene = initial_choice(scene, kind)
    ts = scene.groups().t_star
    if kind == "fe" and energy and "energy" not in scene.output.fields:
        scene = replace(
            scene, output=replace(scene.output, fields=[*scene.output.fields, "energy"])
        )
    t0 = time.perf_counter()
    b = barrier or barrier_for(scene, kind)
    barrier_wall = time.perf_counter() - t0
    cert = EnergyCertificate(b, scene.rod_problem(), record=True)
    solver = make_solver(scene, kind, callbacks=[CertificateWatch(cert)])
    columns, stopped, wall = _solve(scene, solver, cert, stop_after)
    t, Ym = columns["t"], columns["Ym"]
    h = np.array(cert.history, float).reshape(-1, 5)
    h[:, 0] *= ts
    fp = snap_outcome(t, Ym, scene.loading.final_hold)
    c = cert.certificate
    return CertifiedRun(
        label=label,
        kind=kind,
        columns=columns,
        certificate=c,
        t_certified=None if c is None else c.T * ts,
        t_hold=hold_start(scene),
        t_end=float(t[-1]),
        stopped=stopped,
        first_passage=fp["first_passage"],
        t_snap=fp["t_snap"],
        settled=None if stopped else fp["final_well"],
        final_side=float(h[-1, 2]) if h.size else math.nan,
        rise=cert.rise,
        contradictions=cert.contradictions,
        wall=wall,
        barrier_wall=barrier_wall,
        steps=int(solver.stats.get("steps", 0)),
        barrier=b,
        history=h,
    )


def _solve(scene: Scene, solver, cert: EnergyCertificate, stop_after: float | None):
    """The run's columns at its outputs, cut ``stop_after`` s after the certificate.

    Returns (columns, stopped before the protocol's end, wall time [s]).
    """
    g = scene.groups()
    ts = g.t_star
    t_out, _ = output_schedule(scene)
    prog, L, R = scene.program(), scene.geometry.length, scene.geometry.radius
    rows = {k: [] for k in COLUMNS}
    stopped = False
    t0 = time.perf_counter()
    for k, T, st in solver.solve(t_out / ts):
        t = float(t_out[k])
        tip_X, tip_Y = st.tip()
        row = (
            t,
            float(g.centrifugal_number(prog.omega(t))),
            float(g.euler_number(prog.domega(t))),
            st.midpoint_deflection(),
            R - L + L * tip_X,
            L * tip_Y,
        )
        for key, v in zip(COLUMNS, row, strict=True):
            rows[key].append(v)
        c = cert.certificate
        if stop_after is not None and c is not None and T >= c.T + stop_after / ts:
            stopped = k < t_out.size - 1
            break
    wall = time.perf_counter() - t0
    columns = {k: np.asarray(v, float) for k, v in rows.items()}
    return columns, stopped, wall
