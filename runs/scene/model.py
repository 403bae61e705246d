"""A scene: the sections of a file, its dimensionless groups and the problem the solvers get.

The dimensionless groups (t*, delta, Upsilon, kappa0_hat, C(t), E(t)) are computed in one place,
:meth:`Scene.groups`, and the dimensionless problem handed to the solvers by
:meth:`Scene.rod_problem`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np

from fem.problem import RodProblem
from fem.profile import Profile
from postprocess.safe_io import finite_float
from runs.errors import SceneError, shown
from runs.scene.keys import AUTO
from runs.scene.limits import MAX_ROWS, check_groups, check_solver_limits
from runs.scene.loading import AngularVelocityProgram, paper_protocol
from runs.scene.sections import (
    SECTIONS,
    Discretization,
    Geometry,
    Loading,
    Material,
    Output,
    PhysicsSection,
    Solver,
    Support,
)
from runs.scene.tabulated import HermiteTable, ProgramError, tabulate


@dataclass(frozen=True)
class DimensionlessGroups:
    """The dimensionless numbers of a scene (S.M. "Non-dimensionalization").

    Attributes:
        t_star: inertia-bending time (rhoA L^4 / B)^(1/2) in s.
        delta: L / R.
        damping_number: Upsilon = eta L^4 / (B t*).
        kappa0_hat: L kappa0 at the inner end (the paper's kappa0_hat for a uniform beam).
        EI: bending stiffness B of the reference (outer-end) section in N m^2.
        rhoA: mass per length of the reference section in kg/m.
        centrifugal_per_omega2: C / Omega^2 = rhoA R L^3 / B in s^2 (E / dOmega has the same).
    """

    t_star: float
    delta: float
    damping_number: float
    kappa0_hat: float
    EI: float
    rhoA: float
    centrifugal_per_omega2: float

    def centrifugal_number(self, omega):
        """C = rhoA Omega^2 R L^3 / B at Omega [rad/s] (scalar or array)."""
        return self.centrifugal_per_omega2 * np.asarray(omega) ** 2

    def euler_number(self, domega):
        """E = rhoA dOmega/dt R L^3 / B at dOmega/dt [rad/s^2] (scalar or array)."""
        return self.centrifugal_per_omega2 * np.asarray(domega)

    def omega_for_centrifugal_number(self, C: float) -> float:
        """The Omega [rad/s] at which the centrifugal number is C."""
        return math.sqrt(C / self.centrifugal_per_omega2)


@dataclass(frozen=True)
class Scene:
    """A complete simulation description in SI units (see the docs: scene keys)."""

    material: Material = field(default_factory=Material)
    geometry: Geometry = field(default_factory=Geometry)
    support: Support = field(default_factory=Support)
    loading: Loading = field(default_factory=Loading)
    physics: PhysicsSection = field(default_factory=PhysicsSection)
    discretization: Discretization = field(default_factory=Discretization)
    output: Output = field(default_factory=Output)
    solver: Solver = field(default_factory=Solver)
    name: str = "scene"
    omega_program: AngularVelocityProgram | None = field(default=None, compare=False)

    # -- profiles in dimensionless S --
    def _profile(self, value, scale: float) -> Profile:
        L = self.geometry.length
        if callable(value):
            return Profile.from_callable(lambda S: scale * np.asarray(value(np.asarray(S) * L)))
        if isinstance(value, dict):
            if "inner" in value:
                return Profile.linear(scale * value["inner"], scale * value["outer"])
            return Profile.table(np.asarray(value["s"]) / L, scale * np.asarray(value["values"]))
        return Profile.constant(scale * value)

    def thickness_at(self, s) -> np.ndarray:
        """h(s) in m at arclength s in m from the inner end."""
        return self._profile(self.geometry.thickness, 1.0)(np.asarray(s) / self.geometry.length)

    def natural_curvature_at(self, s) -> np.ndarray:
        """kappa0(s) in 1/m at arclength s in m from the inner end."""
        g = self.geometry
        return self._profile(g.natural_curvature, 1.0)(np.asarray(s) / g.length)

    @property
    def reference_thickness(self) -> float:
        """H at the clamped outer end, the section that sets B, rhoA, t*, C and E."""
        return float(self.thickness_at(self.geometry.length))

    def groups(self) -> DimensionlessGroups:
        """The dimensionless groups of the scene (the one place they are computed)."""
        g, m = self.geometry, self.material
        h = self.reference_thickness
        EI = m.youngs_modulus * g.width * h**3 / 12.0
        rhoA = m.density * g.width * h
        t_star = math.sqrt(rhoA * g.length**4 / EI)
        kappa_hat = float(self._profile(g.natural_curvature, g.length)(0.0))
        return DimensionlessGroups(
            t_star=t_star,
            delta=g.length / g.radius,
            damping_number=m.damping * g.length**4 / (EI * t_star),
            kappa0_hat=kappa_hat,
            EI=EI,
            rhoA=rhoA,
            centrifugal_per_omega2=rhoA * g.radius * g.length**3 / EI,
        )

    def program(self) -> AngularVelocityProgram:
        """Omega(t) in SI: the Python-supplied program, else the [loading] section's."""
        if self.omega_program is not None:
            return self.omega_program
        ld = self.loading
        if ld.kind == "constant":
            return AngularVelocityProgram(duration=ld.duration, constant=ld.omega, label="constant")
        if ld.kind == "samples":
            table = HermiteTable(ld.samples_t, ld.samples_omega, ld.samples_domega)
            return AngularVelocityProgram(duration=table.duration, table=table, label="samples")
        return paper_protocol(
            ld.omega_0,
            ld.omega_e,
            ld.alpha,
            ld.jerk_time,
            ld.preload_alpha,
            ld.hold_time,
            ld.final_hold,
        )

    def rod_problem(self) -> RodProblem:
        """The dimensionless problem handed to the solvers."""
        gr, prog, ph = self.groups(), self.program(), self.physics
        ts, k = gr.t_star, gr.centrifugal_per_omega2
        h_ref = self.reference_thickness
        return RodProblem(
            support=self.support.kind,
            delta=gr.delta,
            damping_number=gr.damping_number if ph.damping else 0.0,
            centrifugal_number=lambda T: float(k * prog.omega(T * ts) ** 2),
            euler_number=lambda T: float(k * prog.domega(T * ts)),
            omega_tstar=lambda T: float(prog.omega(T * ts) * ts),
            duration=prog.duration / ts,
            end_shortening=self.support.end_shortening,
            kappa0=self._profile(self.geometry.natural_curvature, self.geometry.length),
            thickness_ratio=self._profile(self.geometry.thickness, 1.0 / h_ref),
            breakpoints=tuple(b / ts for b in prog.breakpoints()),
            centrifugal=ph.centrifugal,
            euler=ph.euler,
            coriolis=ph.coriolis,
            damping=ph.damping,
            inertia=ph.inertia,
        )

    def with_program(
        self, omega: Callable, domega: Callable, duration: float, breakpoints=()
    ) -> Scene:
        """A copy driven by a user-supplied Omega(t) [rad/s], dOmega/dt(t) [rad/s^2].

        The callables (of an array of times, or of one float) are checked, then tabulated
        (``runs.scene.tabulated.tabulate``: dOmega must be Omega's derivative; the table reproduces
        them to ~1e-10 of their scale) into ``[loading] kind = "samples"``, and the copy runs the
        table. Its scene.toml therefore reruns exactly this loading.

        Args:
            omega: Omega(t) in rad/s, t in s from 0 to ``duration``.
            domega: its derivative dOmega/dt(t) in rad/s^2.
            duration: the run's length in s.
            breakpoints: times in s where dOmega jumps (Omega has a kink); a jump anywhere else
                fails the derivative check.

        Raises:
            SceneError: duration out of range, a non-finite or complex value, breakpoints
                outside (0, duration), dOmega not the derivative of Omega (naming the largest
                mismatch and where), a program too rough to tabulate, or a copy that a scene
                file would be refused for (e.g. C beyond its limit).
        """
        longest = (MAX_ROWS - 2) * self.output.interval  # (the rows a run may have)
        x = finite_float(duration)  # (None for a bool, NaN, inf, an int beyond any float)
        if x is None or not 0 < x <= longest:
            raise SceneError(
                f"duration: {shown(duration)} is not allowed; allowed (0, {longest:.6g}] s "
                f"(at most {MAX_ROWS:.0e} output rows at output.interval = "
                f"{self.output.interval:g} s)"
            )
        try:
            table = tabulate(omega, domega, x, breakpoints)
        except ProgramError as exc:
            raise SceneError(f"with_program: {exc}") from None
        loading = replace(
            self.loading,
            kind="samples",
            samples_t=table.t.tolist(),
            samples_omega=table.w.tolist(),
            samples_domega=table.dw.tolist(),
        )
        copy = replace(self, loading=loading, omega_program=None)
        check_groups(copy)  # (C and E within a scene file's limits, as its scene.toml would be)
        check_solver_limits(copy, copy.solver.kind)
        return copy

    def to_dict(self) -> dict:
        """The resolved scene as nested TOML-ready tables (defaults filled in, no callables)."""
        out = {}
        for name in SECTIONS:
            sec = getattr(self, name)
            d = {}
            for f in fields(sec):
                v = getattr(sec, f.name)
                if callable(v):
                    continue
                if f.name.startswith("samples_") and self.loading.kind != "samples":
                    continue  # (keeps the scene files of the other kinds as they were)
                d[f.name] = AUTO if v is None else v
            out[name] = d
        return out
