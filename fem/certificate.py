"""An energy certificate of an arch's final well, fed with the states of a run.

In a hold at constant Omega (C constant, E = 0) the rotating-frame energy H = K + U + V cannot
grow (``fem.barrier``: the damping dissipates it, the Coriolis force and the constraint do no
work). Once H lies below the barrier Pi_saddle, the state is confined to the component of
{Pi < Pi_saddle} it is in, i.e. to one well, for all later times: the outcome is decided. The
component is named by the sign of the separator phi (``Barrier.side``), which vanishes on both
mountain passes.

The margin. The barrier is the saddle of the run's own discretization (exact to Newton's
tolerance), and H is the discrete energy of the computed state (exact quadrature), so the
statement "the exact semi-discrete flow from this state never leaves the well" needs only
H < Pi_saddle. What the certificate must cover is that the computed state is not the exact one:
its time integration has committed an energy error, seen in the energy balance's residual
(``fem.energy``: numerical dissipation shows up there). The certificate therefore asks

    H + safety |energy balance residual| + rtol (Pi_saddle - Pi_well) < Pi_saddle,

the last term a floor for what the balance does not see (the outputs' interpolation between
step ends). Whether the computed trajectory reached the right well before it was trapped is a
question of convergence (two levels of refinement both certified in the same well), not of
this certificate.

Use::

    cert = EnergyCertificate(barrier, problem)
    solver = FESolver(problem, ..., callbacks=[CertificateWatch(cert)])
    for k, T, state in solver.solve(times):
        if cert.certificate is not None:
            break                     # cert.certificate: well, T, margin

States are whatever the solver yields (FE: nodal X, Y, theta and velocity_X, velocity_Y;
MoL: theta and theta_T). :class:`CertificateWatch` observes the FE at every accepted step's
end (with its energy balance residual when the solver runs one) and the MoL, whose steps have
no state of their own here, at every output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fem.barrier import Barrier
from fem.callbacks import SolverCallback, StepInfo
from fem.problem import RodProblem, RodState

__all__ = ["Certificate", "CertificateWatch", "EnergyCertificate"]


@dataclass(frozen=True)
class Certificate:
    """The certified final well of a run.

    Attributes:
        well: +1 the home well (the side the arch started on), -1 the other one (snapped).
        T: dimensionless time of the first state that certified it.
        energy: H there (units of B_ref / L).
        barrier: the saddle's Pi.
        margin: barrier - energy (> allowance).
        allowance: the energy error the margin had to exceed (module docstring).
        side: the separator phi there (its sign is the well).
    """

    well: int
    T: float
    energy: float
    barrier: float
    margin: float
    allowance: float
    side: float

    def as_dict(self, t_star: float | None = None, energy_unit: float | None = None) -> dict:
        """The summary's ``outcome_certified``.

        Well, time (in s if ``t_star`` is given), margin (in J if ``energy_unit`` = B_ref / L
        is given), their dimensionless values and the allowance.
        """
        out = {
            "well": self.well,
            "snapped": self.well == -1,
            "T": self.T,
            "margin_dimensionless": self.margin,
            "allowance_dimensionless": self.allowance,
            "side": self.side,
        }
        if t_star is not None:
            out["time"] = self.T * t_star
        if energy_unit is not None:
            out["margin"] = self.margin * energy_unit
        return out


class EnergyCertificate:
    """Watches a run's states and certifies its final well once H is below the barrier.

    Args:
        barrier: the landscape of the run's discretization at the hold's C
            (``fem.barrier.fe_barrier`` / ``mol_barrier``).
        problem: the run's problem (its loads tell when the hold is on).
        rtol: the allowance's floor, a fraction of the barrier's height.
        safety: factor on the energy balance residual in the allowance.

    Attributes:
        certificate: the first :class:`Certificate` (None until one is issued).
        withdrawn: (time, certificate) of each certificate whose hold ended (the loads
            changed): a certificate holds for as long as its hold lasts.
        rise: the largest rise of H above its running minimum since the hold began (a check of
            dH/dT <= 0 on this run: the time integration's energy error, output interpolation
            included).
        contradictions: states after the certificate with H below the barrier on the other
            side of the separator (impossible for the exact flow; counted as a check).
        history: (T, H, phi, Pi, allowance) of every state observed in the hold, if
            ``record``.
    """

    def __init__(
        self,
        barrier: Barrier,
        problem: RodProblem,
        rtol: float = 1e-3,
        safety: float = 2.0,
        record: bool = False,
    ):
        if not (rtol >= 0 and math.isfinite(rtol)):
            raise ValueError(f"rtol: {rtol!r} must be non-negative")
        if not (safety >= 0 and math.isfinite(safety)):
            raise ValueError(f"safety: {safety!r} must be non-negative")
        self.barrier = barrier
        self.problem = problem
        self.rtol, self.safety = float(rtol), float(safety)
        self.energy = barrier.energy_model
        self.certificate: Certificate | None = None
        self.withdrawn: list[tuple[float, Certificate]] = []
        self.rise = 0.0
        self.contradictions = 0
        self.record = bool(record)
        self.history: list[tuple[float, float, float, float, float]] = []
        self._H_min = math.inf

    def in_hold(self, T: float) -> bool:
        """True if the loads at T are the barrier's (C equal to 1e-12, E = 0)."""
        C, E, _ = self.problem.loads(T)
        Cb = self.barrier.C
        return E == 0.0 and abs(C - Cb) <= 1e-12 * max(1.0, abs(Cb))

    def observe(
        self, T: float, state: RodState, energy_error: float | None = None
    ) -> Certificate | None:
        """Take one state; return the certificate (the first, once issued) or None.

        Args:
            T: dimensionless time of the state.
            state: the solver's state at T.
            energy_error: the run's energy balance residual at T (dimensionless); default
                ``state.extra["energy"]["energy_residual"]`` if the state carries it, else 0.
        """
        if not self.in_hold(T):
            if self.certificate is not None:  # the hold is over: its certificate with it
                self.withdrawn.append((float(T), self.certificate))
                self.certificate = None
            self._H_min = math.inf
            return None
        K, U, V = self.energy.parts(state)
        H = K + U + V
        b = self.barrier
        # the separator only where it is read (below the barrier), unless recording
        phi = self.barrier.side(state) if self.record or H < b.energy else math.nan
        if energy_error is None:
            energy_error = state.extra.get("energy", {}).get("energy_residual", 0.0)
        allowance = self.safety * abs(float(energy_error)) + self.rtol * b.height
        if self.record:
            self.history.append((float(T), H, phi, U + V, allowance))
        self.rise = max(self.rise, H - self._H_min)
        self._H_min = min(self._H_min, H)
        if self.certificate is not None:
            if H < b.energy and np.sign(phi) != self.certificate.well:
                self.contradictions += 1
            return self.certificate
        if H + allowance < b.energy and phi != 0.0:
            self.certificate = Certificate(
                well=1 if phi > 0 else -1,
                T=float(T),
                energy=H,
                barrier=b.energy,
                margin=b.energy - H,
                allowance=allowance,
                side=phi,
            )
        return self.certificate


class CertificateWatch(SolverCallback):
    """A solver callback that feeds its states to an :class:`EnergyCertificate`.

    The FE (a solver with a ``stepper``): the end of every accepted step, built only where the
    certificate reads it (in the hold, or to withdraw a certificate when the hold ends), with
    the energy balance's values when the solver runs one. Any other solver: its outputs.

    Args:
        certificate: the certificate to feed (its ``certificate`` attribute is the result).
    """

    def __init__(self, certificate: EnergyCertificate):
        self.certificate = certificate
        self._steps = False

    def on_step(self, info: StepInfo) -> None:
        """Observe the FE's step end (other solvers are observed at their outputs)."""
        stepper = getattr(info.solver, "stepper", None)
        if stepper is None:
            return
        self._steps = True
        cert = self.certificate
        if cert.certificate is None and not cert.in_hold(info.T):
            return
        state = stepper.state(info.T)
        meter = getattr(info.solver, "energy", None)
        if meter is not None:
            state.extra["energy"] = meter.values()
        cert.observe(info.T, state)

    def on_output(self, k: int, T: float, state: RodState) -> None:
        """Observe an output of a solver whose steps are not observed."""
        if not self._steps:
            self.certificate.observe(T, state)
