"""Scene model: a simulation described in SI units, read from TOML into typed dataclasses.

A scene file has the sections ``[material]``, ``[geometry]``, ``[support]``, ``[loading]``,
``[physics]``, ``[discretization]``, ``[output]`` and ``[solver]`` (with ``[solver.petsc]``).
Every key has a unit, a default and an allowed range, declared once below with the field; the
README's key table is generated from the same declarations (``gyrorod keys``). Validation runs
before any solve and raises :class:`SceneError` naming the field, the value and the allowed range.

The dimensionless groups (t*, delta, Upsilon, kappa0_hat, C(t), E(t)) are computed in one place,
:meth:`Scene.groups`, and the dimensionless problem handed to the solvers by
:meth:`Scene.rod_problem`.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from fem.problem import RodProblem
from fem.profile import Profile
from runs.accuracy import initial_choice
from runs.errors import SceneError
from runs.limits import check_groups, check_run_size
from runs.loading import (
    AngularVelocityProgram,
    HermiteTable,
    ProgramError,
    loading_start_time,
    paper_protocol,
    tabulate,
)
from runs.petsc_options import check_scene_options

SCENES_DIR = Path(__file__).resolve().parent / "scenes"
"""The shipped scenes (installed with the package)."""


def resolve_scene_path(text: str) -> Path:
    """A scene argument as a path: an existing file or ``*.toml`` as given, else a shipped name.

    ``cantilever_straight`` -> ``SCENES_DIR/cantilever_straight.toml`` if that exists; anything
    else is returned as a path (reading it then reports the missing file).
    """
    p = Path(text)
    if p.exists() or p.suffix == ".toml":
        return p
    shipped = SCENES_DIR / f"{text}.toml"
    return shipped if shipped.exists() else p


# --- field declarations -----------------------------------------------------------------------

AUTO = "auto"
"""The value of a key left to ``discretization.accuracy`` (None in the dataclasses)."""


def _key(
    default,
    unit: str,
    doc: str,
    kind: str = "float",
    lo=None,
    hi=None,
    lo_open=False,
    hi_open=False,
    choices=None,
    auto=False,
):
    """Declare a scene key: its default, SI unit, meaning and allowed values.

    ``auto``: the key may be "auto" (None here; the default if ``default`` is None), a value
    the run chooses itself (``runs.estimate``).
    """
    meta = dict(
        unit=unit,
        doc=doc,
        kind=kind,
        lo=lo,
        hi=hi,
        lo_open=lo_open,
        hi_open=hi_open,
        choices=choices,
        auto=auto,
    )
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return field(default=default, metadata=meta)


def _range_text(m) -> str:
    if m.get("auto"):
        return f"{AUTO} or " + _range_text(dict(m, auto=False))
    if m["choices"]:
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    if m["kind"] == "bool":
        return "true or false"
    lo, hi = m["lo"], m["hi"]
    if lo is None and hi is None:
        if m["kind"] == "floats":
            return "an array of finite numbers"
        return "any finite number" if m["kind"] in ("float", "profile") else m["kind"]
    left = "(" if (lo is None or m["lo_open"]) else "["
    right = ")" if (hi is None or m["hi_open"]) else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


@dataclass(frozen=True)
class Material:
    """Linear elastic material with viscous damping."""

    youngs_modulus: float = _key(
        1.164e6,
        "Pa",
        "Young's modulus E (paper: VPS32 1.164 MPa, VPS22 863 kPa)",
        lo=0,
        lo_open=True,
    )
    density: float = _key(
        1170.0, "kg/m^3", "density rho (VPS32 1170, VPS22 1190)", lo=0, lo_open=True
    )
    damping: float = _key(
        0.0323,
        "Pa s",
        "viscous damping coefficient eta per unit length (paper: 0.0323 VPS32, 0.0427 VPS22)",
        lo=0,
    )


@dataclass(frozen=True)
class Geometry:
    """Rectangular section b x h, length L, clamp at radius R from the rotation axis."""

    length: float = _key(0.04, "m", "beam length L (paper: 0.04 to 0.10)", lo=0, lo_open=True)
    width: float = _key(0.01, "m", "section width b (paper: 0.010)", lo=0, lo_open=True)
    thickness: Any = _key(
        0.00185,
        "m",
        "section thickness h: a number, {inner=, outer=} for a "
        "linear taper, or {s=[...], values=[...]} (s in m from the inner end); "
        "paper: 0.0018 to 0.0023",
        kind="profile",
        lo=0,
        lo_open=True,
    )
    radius: float = _key(
        0.35, "m", "radius R of the clamped outer end (paper: 0.35 to 0.70)", lo=0, lo_open=True
    )
    natural_curvature: Any = _key(
        0.0,
        "1/m",
        "natural curvature kappa0 (same forms as thickness; paper: -5 to 5)",
        kind="profile",
    )


@dataclass(frozen=True)
class Support:
    """How the inner end is held; the outer end is always clamped along e_x at radius R."""

    kind: str = _key(
        "cantilever",
        "-",
        "cantilever (free inner end) or arch (clamped inner "
        "end, L(1 - chi) inwards of the outer one)",
        kind="str",
        choices=("cantilever", "arch"),
    )
    end_shortening: float = _key(
        0.05,
        "-",
        "arch end-to-end shortening chi (arch only)",
        lo=0,
        hi=1,
        lo_open=True,
        hi_open=True,
    )


@dataclass(frozen=True)
class Loading:
    """The angular-velocity program Omega(t) (see ``runs.loading``)."""

    kind: str = _key(
        "protocol",
        "-",
        "protocol (the paper's pre-load + ramp), constant, or "
        "samples (a tabulated program, as Scene.with_program writes it)",
        kind="str",
        choices=("protocol", "constant", "samples"),
    )
    omega_0: float = _key(5.0, "rad/s", "protocol: pre-load angular velocity Omega_0", lo=0)
    omega_e: float = _key(
        15.0, "rad/s", "protocol: final angular velocity Omega_e", lo=0, lo_open=True
    )
    alpha: float = _key(5.0, "rad/s^2", "protocol: ramp acceleration alpha", lo=0, lo_open=True)
    jerk_time: float = _key(
        0.1,
        "s",
        "protocol: smootherstep jerk interval t_j at each end of every ramp (0: sudden start)",
        lo=0,
    )
    preload_alpha: float = _key(
        5.0, "rad/s^2", "protocol: pre-load ramp acceleration", lo=0, lo_open=True
    )
    hold_time: float = _key(2.0, "s", "protocol: hold at Omega_0 before the ramp", lo=0)
    final_hold: float = _key(0.0, "s", "protocol: hold at Omega_e after the ramp", lo=0)
    omega: float = _key(10.0, "rad/s", "constant: the angular velocity, switched on at t = 0")
    duration: float = _key(5.0, "s", "constant: simulated time", lo=0, lo_open=True)
    samples_t: list = _key(
        [],
        "s",
        "samples: times from 0 to the end of the run, "
        "non-decreasing (a time given twice is a jump of dOmega)",
        kind="floats",
    )
    samples_omega: list = _key(
        [],
        "rad/s",
        "samples: Omega at samples_t (cubic Hermite interpolation with samples_domega as slopes)",
        kind="floats",
    )
    samples_domega: list = _key([], "rad/s^2", "samples: dOmega/dt at samples_t", kind="floats")


@dataclass(frozen=True)
class Physics:
    """The [physics] section as written: which effects are in the model.

    The switches the solvers apply are ``fem.problem.Physics`` (built by :meth:`Scene.rod_problem`),
    which holds the rule that a quasi-static scene has no damping and no Coriolis force; this
    section keeps what the file says, so the resolved scene.toml and the sweep's point hashes do
    not change with the rule.
    """

    centrifugal: bool = _key(True, "-", "centrifugal force rhoA Omega^2 r", kind="bool")
    euler: bool = _key(True, "-", "Euler force -rhoA dOmega/dt e_z x r", kind="bool")
    coriolis: bool = _key(True, "-", "Coriolis force -2 rhoA Omega e_z x v", kind="bool")
    damping: bool = _key(True, "-", "viscous damping -eta v", kind="bool")
    inertia: bool = _key(
        True, "-", "inertia rhoA a (false: quasi-static, no Coriolis, no damping)", kind="bool"
    )


@dataclass(frozen=True)
class Discretization:
    """Mesh and time-stepping controls (each solver reads the keys that apply to it)."""

    accuracy: float = _key(
        1e-3,
        "-",
        "target of max |dYm| over the run (arches: up to the "
        "snap decision): elements, time_step and tolerance left auto are "
        "chosen for it, the error estimate checks it and the run is "
        "repeated finer (at most three times) where it is missed",
        lo=0,
        hi=1,
        lo_open=True,
        hi_open=True,
    )
    # FE maximum measured here (P2, PETSc LU, MUMPS fallback): the straight cantilever runs at
    # 24000 elements (protocol) and 16000 (sudden start), the curved one at 8000 but not at
    # 16000 (DIVERGED_LINEAR_SOLVE in the first solve), and 32000 fails for all; 100000 was
    # still setting up after 90 s. The MoL has its own, lower limit (check_solver_limits).
    elements: int | None = _key(
        None,
        "-",
        "elements (FE, at most 8000) or intervals N (MoL, "
        "N + 1 points, at most 2000); auto: chosen for "
        "discretization.accuracy",
        kind="int",
        lo=2,
        hi=8000,
        auto=True,
    )
    time_step: float | None = _key(
        None,
        "s",
        "FE: fixed time step (the first step if "
        "adaptive); auto: chosen for discretization.accuracy",
        lo=0,
        lo_open=True,
        auto=True,
    )
    adaptive: bool = _key(
        False,
        "-",
        "FE: adaptive steps (local error estimate, "
        "rejection; outputs are interpolated within steps)",
        kind="bool",
    )
    tolerance: float | None = _key(
        None,
        "-",
        "FE adaptive: local error tolerance per step of "
        "the positions and angles (absolute + relative; the global "
        "error grows like tolerance^(2/3)); auto: chosen for "
        "discretization.accuracy",
        lo=0,
        hi=1,
        lo_open=True,
        hi_open=True,
        auto=True,
    )
    error_estimate: bool = _key(
        True,
        "-",
        "run the companion runs of the error estimate "
        "(summary.json 'estimate': max |dYm|, C_c, Omega_c, t_c, "
        "t_snap with their errors)",
        kind="bool",
    )
    rho_inf: float = _key(
        0.8,
        "-",
        "FE: generalized-alpha spectral radius at infinity (1: "
        "no numerical dissipation, the midpoint rule)",
        lo=0,
        hi=1,
    )
    integrator: str = _key(
        "generalized-alpha",
        "-",
        "FE: time integrator: generalized-alpha "
        "(one-leg form, the default), generalized-alpha-endpoint (every "
        "equation at t_n+1; gyrorod 0.1's, unstable after violent snaps at "
        "rho_inf >= 0.6), midpoint (generalized-alpha at rho_inf = 1), "
        "radau3, radau5 (Radau IIA with 2 and 3 stages, stiffly accurate, "
        "measured orders 3 and 4; fixed steps only)",
        kind="str",
        choices=("generalized-alpha", "generalized-alpha-endpoint", "midpoint", "radau3", "radau5"),
    )
    error_modes: str = _key(
        "acoustic",
        "-",
        "FE adaptive (generalized-alpha): the modes of "
        "theta whose local error the step control measures: acoustic (the "
        "lowest one per element, the ones the mesh resolves; up to 500 "
        "elements, every mode above) or all (also the elements' internal "
        "oscillations, which after an arch's arrest cost 2.4x the steps on "
        "the snap-through issue's specimen)",
        kind="str",
        choices=("acoustic", "all"),
    )
    outcome_check: bool = _key(
        True,
        "-",
        "arches: rerun one level coarser in time (FE "
        "adaptive: tolerance x 8; FE fixed: twice the time step; MoL: "
        "rtol x 10) and report in the summary whether the snap outcome "
        "is resolved (same outcome along the same path; for the FE the "
        "rerun is also the error estimate's first companion)",
        kind="bool",
    )
    max_steps: int = _key(
        2000000,
        "-",
        "FE: step budget; a run that needs more stops with a "
        "clear error (fixed steps: before the first step)",
        kind="int",
        lo=1,
    )
    # measured on the short cantilever (16 intervals, reference rtol 1e-10): atol 1e-3 / 1e-2 /
    # 1 give max |dYm| 8e-5 / 1.6e-3 / 1.9e-2 (the last is no answer at all), rtol 1e-2 / 0.5
    # give 9e-5 / 8e-3; rtol 1e-14 took 163 s against 1.2 s, atol 1e-300 overflowed Radau's
    # error norm (NaN). The ranges keep the answers meaningful and the runs finite.
    rtol: float = _key(1e-8, "-", "MoL: Radau relative tolerance", lo=1e-13, hi=1e-2)
    atol: float = _key(
        1e-10, "-", "MoL: Radau absolute tolerance (theta in rad)", lo=1e-16, hi=1e-3
    )


@dataclass(frozen=True)
class Output:
    """What to write and how often; outputs not listed are not computed or written."""

    interval: float = _key(
        0.002,
        "s",
        "time between rows of timeseries.csv "
        "(FE: interpolated within steps at the scheme's order; it does not "
        "limit the step)",
        lo=0,
        lo_open=True,
    )
    frame_interval: float = _key(
        0.02,
        "s",
        "time between centreline / VTU frames, a whole "
        "multiple of output.interval (frames are output rows)",
        lo=0,
        lo_open=True,
    )
    fields: list = _key(
        ["timeseries", "centreline", "plots", "vtu", "checkpoint"],
        "-",
        "outputs to write, any of timeseries, centreline, plots, vtu, vtu_lab "
        "(a second PVD, rod_lab.pvd, with the points at their lab-frame "
        "positions), checkpoint (solver state at every frame for --resume; "
        "removed when the run completes), energy (FE dynamic runs: kinetic and "
        "bending energy, the work of each load and the balance residual as "
        "timeseries columns, in J); summary.json and scene.toml are "
        "always written",
        kind="list",
        choices=("timeseries", "centreline", "plots", "vtu", "vtu_lab", "checkpoint", "energy"),
    )


@dataclass(frozen=True)
class Solver:
    """Which solver runs the scene; ``[solver.petsc]`` holds PETSc options for the FE solver."""

    kind: str = _key(
        "fe",
        "-",
        "fe (finite elements) or mol (method-of-lines reference)",
        kind="str",
        choices=("fe", "mol"),
    )
    petsc: dict = _key(
        {},
        "-",
        "PETSc options for the FE solver (prefix rod_), e.g. "
        "snes_monitor = true; only the allow-listed families (README: PETSc "
        "options from scene files)",
        kind="dict",
    )


SECTIONS: dict[str, type] = {
    "material": Material,
    "geometry": Geometry,
    "support": Support,
    "loading": Loading,
    "physics": Physics,
    "discretization": Discretization,
    "output": Output,
    "solver": Solver,
}


# --- derived quantities -----------------------------------------------------------------------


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
    """A complete simulation description in SI units (see the README's key table)."""

    material: Material = field(default_factory=Material)
    geometry: Geometry = field(default_factory=Geometry)
    support: Support = field(default_factory=Support)
    loading: Loading = field(default_factory=Loading)
    physics: Physics = field(default_factory=Physics)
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

    def loading_start(self) -> float:
        """Time in s at which the main loading ramp starts (0 unless protocol)."""
        return loading_start_time(self.program())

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
        (``runs.loading.tabulate``: dOmega must be Omega's derivative; the table reproduces
        them to ~1e-10 of their scale) into ``[loading] kind = "samples"``, and the copy runs the
        table. Its scene.toml therefore reruns exactly this loading.

        Args:
            omega: Omega(t) in rad/s, t in s from 0 to ``duration``.
            domega: its derivative dOmega/dt(t) in rad/s^2.
            duration: the run's length in s.
            breakpoints: times in s where dOmega jumps (Omega has a kink); a jump anywhere else
                fails the derivative check.

        Raises:
            SceneError: duration out of range, a non-finite value, dOmega not the derivative
                of Omega (naming the largest mismatch and where), or a program too rough to
                tabulate.
        """
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise SceneError(f"duration: {duration!r} is not allowed; allowed (0, inf) s")
        try:
            table = tabulate(omega, domega, float(duration), breakpoints)
        except ProgramError as exc:
            raise SceneError(f"with_program: {exc}") from None
        loading = replace(
            self.loading,
            kind="samples",
            samples_t=table.t.tolist(),
            samples_omega=table.w.tolist(),
            samples_domega=table.dw.tolist(),
        )
        return replace(self, loading=loading, omega_program=None)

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


# --- reading and validation -------------------------------------------------------------------


def _type_name(v) -> str:
    """The TOML type of a value, with its article: 'an integer', 'a string', ..."""
    name = {
        bool: "boolean",
        int: "integer",
        float: "number",
        str: "string",
        list: "array",
        dict: "table",
    }.get(type(v), type(v).__name__)
    return ("an " if name[0] in "aeiou" else "a ") + name


def _check_number(path: str, v, m, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and isinstance(v, float)):
        want = "an integer" if integer else "a number"
        raise SceneError(
            f"{path}: {v!r} is {_type_name(v)}, expected {want} "
            f"(allowed {_range_text(m)}{'' if m['unit'] == '-' else ' ' + m['unit']})"
        )
    if not math.isfinite(v):
        raise SceneError(f"{path}: {v!r} is not finite; allowed {_range_text(m)}")
    lo, hi = m["lo"], m["hi"]
    bad = (lo is not None and (v < lo or (m["lo_open"] and v == lo))) or (
        hi is not None and (v > hi or (m["hi_open"] and v == hi))
    )
    if bad:
        unit = "" if m["unit"] == "-" else " " + m["unit"]
        raise SceneError(f"{path}: {v!r} is out of range; allowed {_range_text(m)}{unit}")
    return int(v) if integer else float(v)


def _check_profile(path: str, v, m, length: float | None):
    if callable(v):
        return v
    if isinstance(v, dict):
        keys = set(v)
        if keys == {"inner", "outer"}:
            return {k: _check_number(f"{path}.{k}", v[k], m) for k in ("inner", "outer")}
        if keys == {"s", "values"}:
            s, vals = v["s"], v["values"]
            if not (isinstance(s, list) and isinstance(vals, list) and len(s) == len(vals) >= 2):
                raise SceneError(f"{path}: s and values must be arrays of equal length >= 2")
            s = [_check_number(f"{path}.s", x, dict(m, lo=0, hi=None, lo_open=False)) for x in s]
            vals = [_check_number(f"{path}.values", x, m) for x in vals]
            if any(b <= a for a, b in zip(s, s[1:], strict=False)):
                raise SceneError(f"{path}.s: {s!r} must increase strictly")
            if length is not None and (abs(s[0]) > 1e-12 or abs(s[-1] - length) > 1e-9 * length):
                raise SceneError(
                    f"{path}.s: must run from 0 to geometry.length = {length} m, "
                    f"got {s[0]} to {s[-1]}"
                )
            return {"s": s, "values": vals}
        raise SceneError(
            f"{path}: a table must have keys inner/outer or s/values, got {sorted(keys)}"
        )
    return _check_number(path, v, m)


def _check_value(path: str, v, m, length=None):
    if m.get("auto") and v == AUTO:
        return None
    kind = m["kind"]
    if kind == "float":
        return _check_number(path, v, m)
    if kind == "int":
        return _check_number(path, v, m, integer=True)
    if kind == "profile":
        return _check_profile(path, v, m, length)
    if kind == "bool":
        if not isinstance(v, bool):
            raise SceneError(f"{path}: {v!r} is {_type_name(v)}, expected true or false")
        return v
    if kind == "str":
        if not isinstance(v, str) or v not in m["choices"]:
            raise SceneError(f"{path}: {v!r} is not allowed; allowed {_range_text(m)}")
        return v
    if kind == "list":
        if not isinstance(v, list) or any(x not in m["choices"] for x in v):
            raise SceneError(
                f"{path}: {v!r} is not allowed; allowed a list of " + ", ".join(m["choices"])
            )
        return list(dict.fromkeys(v))
    if kind == "floats":
        if not isinstance(v, list):
            raise SceneError(f"{path}: {v!r} is {_type_name(v)}, expected an array of numbers")
        num = dict(m, lo=None, hi=None)
        return [_check_number(f"{path}[{i}]", x, num) for i, x in enumerate(v)]
    if kind == "dict":
        if not isinstance(v, dict):
            raise SceneError(f"{path}: {v!r} is {_type_name(v)}, expected a table")
        for k, x in v.items():
            if not isinstance(x, (bool, int, float, str)):
                raise SceneError(f"{path}.{k}: {x!r} must be a boolean, number or string")
        if path == "solver.petsc":  # scene files are shared: an allow-list, no code, no files
            return check_scene_options(v, path)
        return dict(v)
    raise AssertionError(kind)


def _unknown(path: str, key: str, known) -> SceneError:
    near = difflib.get_close_matches(key, list(known), n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    shown = key if key.isprintable() and key.strip() == key and key else repr(key)  # one line
    return SceneError(f"{path}{shown}: unknown key{hint} (known: {', '.join(known)})")


def scene_from_dict(data: dict, name: str = "scene") -> Scene:
    """Validate a nested dict (as read from TOML) and build a :class:`Scene`."""
    if not isinstance(data, dict):
        raise SceneError(f"scene: expected a table of sections, got {_type_name(data)}")
    for key in data:
        if key not in SECTIONS:
            raise _unknown("", key, SECTIONS)
    length = (
        data.get("geometry", {}).get("length", Geometry.length)
        if isinstance(data.get("geometry", {}), dict)
        else None
    )
    length = length if isinstance(length, (int, float)) and not isinstance(length, bool) else None
    built = {}
    for sec_name, cls in SECTIONS.items():
        raw = data.get(sec_name, {})
        if not isinstance(raw, dict):
            raise SceneError(f"{sec_name}: expected a table [{sec_name}], got {_type_name(raw)}")
        names = {f.name: f for f in fields(cls)}
        for key in raw:
            if key not in names:
                raise _unknown(f"{sec_name}.", key, names)
        kw = {k: _check_value(f"{sec_name}.{k}", raw[k], names[k].metadata, length) for k in raw}
        built[sec_name] = cls(**kw)
    scene = Scene(**built, name=name)
    _check_consistency(scene)
    return scene


def _check_consistency(scene: Scene) -> None:
    """Checks that involve several keys."""
    g = scene.geometry
    h_all = scene.thickness_at(np.linspace(0.0, g.length, 201))
    h_max = float(np.max(h_all))
    if h_max >= g.width:
        raise SceneError(
            f"geometry.thickness: {h_max!r} m is not below geometry.width = "
            f"{g.width} m; a planar rod needs h < b (bending about the thin axis)"
        )
    if g.width >= g.length:
        raise SceneError(
            f"geometry.width: {g.width!r} m is not below geometry.length = "
            f"{g.length} m; a rod model needs b < L"
        )
    if np.any(h_all <= 0):
        raise SceneError("geometry.thickness: must be positive along the whole rod")
    check_groups(scene)  # (before anything divides by EI or t*)
    ld = scene.loading
    if ld.kind == "protocol":
        if ld.omega_e <= ld.omega_0:
            raise SceneError(
                f"loading.omega_e: {ld.omega_e!r} rad/s must exceed "
                f"loading.omega_0 = {ld.omega_0} rad/s"
            )
        for what, dw, a in (
            ("alpha", ld.omega_e - ld.omega_0, ld.alpha),
            ("preload_alpha", ld.omega_0, ld.preload_alpha),
        ):
            if dw > 0 and dw / a < ld.jerk_time:
                raise SceneError(
                    f"loading.{what}: {a!r} rad/s^2 makes the ramp ({dw / a:.4g} s "
                    f"at full acceleration) shorter than loading.jerk_time = "
                    f"{ld.jerk_time} s; allowed {what} <= {dw / ld.jerk_time:.4g}"
                )
    if ld.kind == "samples":
        try:
            HermiteTable(ld.samples_t, ld.samples_omega, ld.samples_domega)
        except ProgramError as exc:
            raise SceneError(f"loading.{exc}") from None
    elif ld.samples_t or ld.samples_omega or ld.samples_domega:
        raise SceneError(
            f"loading.samples_t: samples are used only with loading.kind = "
            f"'samples', not {ld.kind!r}"
        )
    d = scene.discretization
    if d.adaptive and d.integrator in ("radau3", "radau5"):
        raise SceneError(
            f"discretization.integrator: {d.integrator!r} has fixed steps only; "
            "allowed with discretization.adaptive = true: 'generalized-alpha', "
            "'generalized-alpha-endpoint', 'midpoint'"
        )
    out = scene.output
    if out.frame_interval < out.interval:
        raise SceneError(
            f"output.frame_interval: {out.frame_interval!r} s must be at least "
            f"output.interval = {out.interval} s"
        )
    # Frames are written at output rows, so a frame interval between two multiples of the row
    # interval used to be rounded silently; it is refused instead (round-off allowed).
    ratio = out.frame_interval / out.interval
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        lo, hi = math.floor(ratio) * out.interval, math.ceil(ratio) * out.interval
        raise SceneError(
            f"output.frame_interval: {out.frame_interval!r} s is not a whole "
            f"multiple of output.interval = {out.interval} s (frames are written "
            f"at output rows); allowed e.g. {lo:.6g} or {hi:.6g}"
        )
    check_solver_limits(scene, scene.solver.kind)


def check_solver_limits(scene: Scene, kind: str, writes: bool = True) -> None:
    """Check the limits that depend on the solver, and the run's size (raises SceneError).

    The MoL reference is dense (O(N^2) memory, O(N^3) work per step), so it takes 3 <= N <=
    fem.mol.MAX_ELEMENTS; the FE solver takes the key's range. Then the run's rows, frames,
    steps and memory (``runs.limits.check_run_size``; ``writes``: the run writes its outputs).
    Called for ``[solver] kind`` at validation; call it again when a run overrides the kind.
    Keys left to ``discretization.accuracy`` are checked at their first choice
    (``runs.accuracy.initial_choice``; a refined run is checked again before it starts).
    """
    if kind not in ("fe", "mol"):
        raise SceneError(f"solver.kind: {kind!r} is not allowed; allowed one of 'fe', 'mol'")
    if "energy" in scene.output.fields and (kind != "fe" or not scene.physics.inertia):
        raise SceneError(
            "output.fields: 'energy' (the energy balance) needs solver.kind = 'fe' "
            "and physics.inertia = true; allowed there only"
        )
    d = scene.discretization
    if d.elements is None or (kind == "fe" and None in (d.time_step, d.tolerance)):
        scene = initial_choice(scene, kind)  # auto keys: their first choice
    if kind == "mol":
        _check_mol_elements(scene)
    check_run_size(scene, kind, writes)


def _check_mol_elements(scene: Scene) -> None:
    from fem.mol import MAX_ELEMENTS, MEMORY_PER_N2

    n = scene.discretization.elements
    if n is not None and not 3 <= n <= MAX_ELEMENTS:
        why = (
            f" (the MoL's matrices are dense: ~{MEMORY_PER_N2 * n**2 / 1e9:.2g} GB and O(N^3) "
            "work per step; use solver.kind = 'fe' for fine meshes)"
            if n > MAX_ELEMENTS
            else ""
        )
        raise SceneError(
            f"discretization.elements: {n!r} is out of range for solver.kind = "
            f"'mol'; allowed [3, {MAX_ELEMENTS}]{why}"
        )


def parse_value(raw: str):
    """A value as ``--set`` reads it: TOML, else a bare word (arch, fe, ...)."""
    try:
        return tomllib.loads(f"v = {raw.strip()}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return raw.strip()


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` -> (["section", "key"], value), value parsed as TOML."""
    if "=" not in text:
        raise SceneError(f"--set {text!r}: expected section.key=value")
    path, raw = text.split("=", 1)
    parts = [p.strip() for p in path.strip().split(".")]
    if len(parts) < 2 or not all(parts):
        raise SceneError(f"--set {text!r}: expected section.key=value, e.g. geometry.length=0.05")
    return parts, parse_value(raw)


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """A copy of the raw scene tables with every ``section.key=value`` override applied."""
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for text in overrides:
        parts, value = parse_override(text)
        node = data
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise SceneError(f"--set {text!r}: {p} is not a section")
            node[p] = nxt = dict(nxt)
            node = nxt
        node[parts[-1]] = value
    return data


MAX_SCENE_BYTES = 8 * 2**20
"""A scene file is a short text; a sampled loading program of 1e5 samples is ~6 MB."""


def read_scene_data(path: str | Path) -> tuple[dict, str]:
    """The raw (unvalidated) tables of a TOML scene file and the scene's name (the file stem).

    The file must be UTF-8 text (a byte-order mark, as some editors write, is skipped) of at
    most :data:`MAX_SCENE_BYTES`; anything else is one SceneError, never a decode traceback.
    """
    p = Path(path)
    where = f"scene file {str(p)!r}"
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_SCENE_BYTES + 1)
    except OSError as exc:
        raise SceneError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if len(raw) > MAX_SCENE_BYTES:
        raise SceneError(
            f"{where}: larger than {MAX_SCENE_BYTES // 2**20} MB; a scene is a "
            "short TOML text file (is this the right file?)"
        )
    raw = raw.removeprefix(b"\xef\xbb\xbf")
    if b"\x00" in raw:
        raise SceneError(
            f"{where}: binary data (a NUL byte at offset {raw.index(0)}); a scene "
            "is a TOML text file"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(
            f"{where}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8"
        ) from None
    try:
        return tomllib.loads(text), p.stem
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{where}: malformed TOML: {exc}") from None
    except RecursionError:
        raise SceneError(f"{where}: nested too deeply to be a scene") from None


def load_scene(path: str | Path | None = None, overrides: list[str] = ()) -> Scene:
    """Read a TOML scene file (or the defaults if path is None) and apply ``--set`` overrides."""
    data, name = read_scene_data(path) if path is not None else ({}, "scene")
    return scene_from_dict(apply_overrides(data, list(overrides)), name=name)


def key_table() -> list[tuple[str, str, str, str, str]]:
    """(key, unit, default, allowed, meaning) for every scene key: the README's table."""
    rows = []
    for sec_name, cls in SECTIONS.items():
        for f in fields(cls):
            m = f.metadata
            default = f.default_factory() if f.default_factory is not MISSING else f.default
            rows.append(
                (
                    f"{sec_name}.{f.name}",
                    m["unit"],
                    repr(AUTO if default is None else default),
                    _range_text(m),
                    m["doc"],
                )
            )
    return rows
