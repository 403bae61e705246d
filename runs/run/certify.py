"""An arch run's certified outcome: the barrier of its final hold, watched at every output.

In the final hold (C = C_e, E = 0) the rotating-frame energy H = K + U + V cannot grow, so once
H lies below the barrier (the lowest saddle between the wells, ``fem.barrier``) by more than
the run's energy error, the arch can never leave the well it is in (``fem.certificate``). An
arch run with a final hold is certified at its outputs by :class:`OutcomeCertifier`: the
barrier of the run's own discretization is computed when the run enters the hold, the FE runs
its energy balance (its residual is the certificate's allowance for the time integration's
energy error), and with ``discretization.stop_at_certificate`` the run ends at the first
certified output: what it would compute after that (the ringing in the well) cannot change its
outcome. The summary's ``outcome_certified`` says which well, when and by what margin
(:meth:`OutcomeCertifier.summary`).
"""

from __future__ import annotations

import time
from dataclasses import replace

from fem.barrier import Barrier, fe_barrier, mol_barrier
from fem.certificate import EnergyCertificate
from fem.problem import RodState, SolverError
from runs.scene.model import Scene


def hold_centrifugal_number(scene: Scene) -> float:
    """C of the protocol's final hold (Omega_e)."""
    return float(scene.groups().centrifugal_number(scene.loading.omega_e))


def hold_start(scene: Scene) -> float:
    """The time [s] the final hold begins (the ramp's end)."""
    return scene.program().duration - scene.loading.final_hold


def barrier_for(scene: Scene, kind: str) -> Barrier:
    """The landscape of the scene's own discretization (keys chosen) at its final hold."""
    C = hold_centrifugal_number(scene)
    n = scene.discretization.elements
    assert n is not None, "a barrier of a scene with its keys chosen"
    if kind == "fe":
        return fe_barrier(scene.rod_problem(), C, n)
    return mol_barrier(scene.rod_problem(), C, elements=n)


def certifiable(scene: Scene, kind: str) -> bool:
    """Whether a run's outcome can be certified: an arch with inertia and a final hold."""
    ld = scene.loading
    return (
        kind in ("fe", "mol")
        and scene.support.kind == "arch"
        and scene.physics.inertia
        and scene.omega_program is None
        and ld.kind == "protocol"
        and ld.final_hold > 0
    )


class OutcomeCertifier:
    """Certifies an arch run's final well at its outputs (module docstring).

    Args:
        scene: the run's scene (keys chosen).
        kind: "fe" or "mol".
        barrier: the landscape to use (default: computed when the run enters the hold).

    Attributes:
        certificate: the :class:`fem.certificate.EnergyCertificate` (None until the hold).
        barrier_wall: the wall time [s] the barrier took.
        error: why no barrier could be computed (the run is then not certified).
        stop: :meth:`observe` says stop once certified (``stop_at_certificate``).
        not_before: ... but not before this dimensionless time.
    """

    def __init__(self, scene: Scene, kind: str, barrier: Barrier | None = None):
        self.scene, self.kind = scene, kind
        self.t_star = scene.groups().t_star
        self._problem = scene.rod_problem()
        self._C_hold = hold_centrifugal_number(scene)
        self._barrier = barrier
        self.certificate: EnergyCertificate | None = None
        self.barrier_wall = 0.0
        self.error: str | None = None
        self.stop = bool(scene.discretization.stop_at_certificate)
        self.not_before = 0.0  # (dimensionless: a companion runs at least as far as its run)

    def solver_scene(self) -> Scene:
        """The scene the solver is built from: the FE runs its energy balance (the allowance)."""
        sc = self.scene
        if self.kind != "fe" or "energy" in sc.output.fields:
            return sc
        return replace(sc, output=replace(sc.output, fields=[*sc.output.fields, "energy"]))

    def _start(self) -> EnergyCertificate | None:
        if self.certificate is None and self.error is None:
            t0 = time.perf_counter()
            try:
                b = self._barrier or barrier_for(self.scene, self.kind)
            except SolverError as exc:
                self.error = f"no barrier: {exc}"
                return None
            finally:
                self.barrier_wall = time.perf_counter() - t0
            self._barrier = b
            self.certificate = EnergyCertificate(b, self._problem)
        return self.certificate

    @property
    def barrier(self) -> Barrier | None:
        """The landscape (None before the hold or without one)."""
        return self._barrier

    def observe(self, T: float, state: RodState) -> bool:
        """Take output state at dimensionless T; True when the run may stop here."""
        if self.certificate is None:
            C, E, _ = self._problem.loads(T)
            if E != 0.0 or abs(C - self._C_hold) > 1e-9 * max(1.0, C):
                return False
        cert = self._start()
        if cert is None:
            return False
        c = cert.observe(T, state)
        return bool(self.stop and c is not None and T >= self.not_before)

    @property
    def well(self) -> int | None:
        """The certified well (+1 home, -1 the other one) or None."""
        c = self.certificate.certificate if self.certificate is not None else None
        return None if c is None else c.well

    def summary(self) -> dict | None:
        """summary.json's ``outcome_certified`` (None: the run never reached its hold).

        ``well`` (+1 home, -1 snapped, None: not certified), ``snapped``, ``time`` [s] and
        ``after_ramp_end`` [s], ``margin`` = barrier - H [J] and its dimensionless value (in
        B_ref / L), the ``allowance`` it had to exceed, the ``barrier_height`` (saddle - well)
        [J], and the wall time of the barrier.
        """
        if self.certificate is None and self.error is None:
            return None
        g = self.scene.groups()
        unit = g.EI / self.scene.geometry.length
        out: dict = {"well": None, "snapped": None}
        if self.error is not None:
            out["error"] = self.error
            return out
        assert self.certificate is not None and self._barrier is not None
        c = self.certificate.certificate
        if c is not None:
            out.update(
                well=c.well,
                snapped=c.well == -1,
                time=c.T * self.t_star,
                after_ramp_end=c.T * self.t_star - hold_start(self.scene),
                margin=c.margin * unit,
                margin_dimensionless=c.margin,
                allowance_dimensionless=c.allowance,
            )
        out.update(
            barrier_height=self._barrier.height * unit,
            barrier_wall_time=self.barrier_wall,
            contradictions=self.certificate.contradictions,
        )
        return out
