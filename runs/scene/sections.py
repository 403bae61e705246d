"""The sections of a scene file, each key declared once with its unit, default and range.

``[material]``, ``[geometry]``, ``[support]``, ``[loading]``, ``[physics]``,
``[discretization]``, ``[output]`` and ``[solver]`` (with ``[solver.petsc]``): one frozen
dataclass each, in SI units. The key table (``gyrorod keys``) is printed from these
declarations, and validation (``runs.scene.validate``) checks a file against them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from fem.steppers.registry import ERROR_MODES, SCENE_INTEGRATORS
from forms.physics import SWITCHES
from runs.scene.choice import AUTO_INTEGRATOR
from runs.scene.keys import key, table

_MEANING = {sw.name: sw.meaning for sw in SWITCHES}

SOLVER_KINDS = ("fe", "mol")
"""The solvers a scene can run with: the finite elements and the method-of-lines reference."""


@dataclass(frozen=True)
class Material:
    """Linear elastic material with viscous damping."""

    youngs_modulus: float = key(
        1.164e6,
        "Pa",
        "Young's modulus E (paper: VPS32 1.164 MPa, VPS22 863 kPa)",
        lo=0,
        lo_open=True,
    )
    density: float = key(
        1170.0, "kg/m^3", "density rho (VPS32 1170, VPS22 1190)", lo=0, lo_open=True
    )
    damping: float = key(
        0.0323,
        "Pa s",
        "viscous damping coefficient eta per unit length (paper: 0.0323 VPS32, 0.0427 VPS22)",
        lo=0,
    )


@dataclass(frozen=True)
class Geometry:
    """Rectangular section b x h, length L, clamp at radius R from the rotation axis."""

    length: float = key(0.04, "m", "beam length L (paper: 0.04 to 0.10)", lo=0, lo_open=True)
    width: float = key(0.01, "m", "section width b (paper: 0.010)", lo=0, lo_open=True)
    thickness: Any = key(
        0.00185,
        "m",
        "section thickness h: a number, {inner=, outer=} for a "
        "linear taper, or {s=[...], values=[...]} (s in m from the inner end); "
        "paper: 0.0018 to 0.0023",
        kind="profile",
        lo=0,
        lo_open=True,
    )
    radius: float = key(
        0.35, "m", "radius R of the clamped outer end (paper: 0.35 to 0.70)", lo=0, lo_open=True
    )
    natural_curvature: Any = key(
        0.0,
        "1/m",
        "natural curvature kappa0 (same forms as thickness; paper: -5 to 5)",
        kind="profile",
    )


@dataclass(frozen=True)
class Support:
    """How the inner end is held; the outer end is always clamped along e_x at radius R."""

    kind: str = key(
        "cantilever",
        "-",
        "cantilever (free inner end) or arch (clamped inner "
        "end, L(1 - chi) inwards of the outer one)",
        kind="str",
        choices=("cantilever", "arch"),
    )
    end_shortening: float = key(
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
    """The angular-velocity program Omega(t) (see ``runs.scene.loading``)."""

    kind: str = key(
        "protocol",
        "-",
        "protocol (the paper's pre-load + ramp), constant, or "
        "samples (a tabulated program, as Scene.with_program writes it)",
        kind="str",
        choices=("protocol", "constant", "samples"),
    )
    omega_0: float = key(5.0, "rad/s", "protocol: pre-load angular velocity Omega_0", lo=0)
    omega_e: float = key(
        15.0, "rad/s", "protocol: final angular velocity Omega_e", lo=0, lo_open=True
    )
    alpha: float = key(5.0, "rad/s^2", "protocol: ramp acceleration alpha", lo=0, lo_open=True)
    jerk_time: float = key(
        0.1,
        "s",
        "protocol: smootherstep jerk interval t_j at each end of every ramp (0: sudden start)",
        lo=0,
    )
    preload_alpha: float = key(
        5.0, "rad/s^2", "protocol: pre-load ramp acceleration", lo=0, lo_open=True
    )
    hold_time: float = key(2.0, "s", "protocol: hold at Omega_0 before the ramp", lo=0)
    final_hold: float = key(0.0, "s", "protocol: hold at Omega_e after the ramp", lo=0)
    omega: float = key(10.0, "rad/s", "constant: the angular velocity, switched on at t = 0")
    duration: float = key(5.0, "s", "constant: simulated time", lo=0, lo_open=True)
    samples_t: list = key(
        [],
        "s",
        "samples: times from 0 to the end of the run, "
        "non-decreasing (a time given twice is a jump of dOmega)",
        kind="floats",
    )
    samples_omega: list = key(
        [],
        "rad/s",
        "samples: Omega at samples_t (cubic Hermite interpolation with samples_domega as slopes)",
        kind="floats",
    )
    samples_domega: list = key([], "rad/s^2", "samples: dOmega/dt at samples_t", kind="floats")


@dataclass(frozen=True)
class PhysicsSection:
    """The [physics] section as written: which effects are in the model.

    One key per switch of :data:`forms.physics.SWITCHES` (names and meanings from there). The
    switches the solvers apply are a :class:`forms.physics.Physics` (built by
    :meth:`Scene.rod_problem`), which holds the rule that a quasi-static scene has no damping and
    no Coriolis force; this section keeps what the file says, so the resolved scene.toml and the
    sweep's point hashes do not change with the rule.
    """

    centrifugal: bool = key(True, "-", _MEANING["centrifugal"], kind="bool")
    euler: bool = key(True, "-", _MEANING["euler"], kind="bool")
    coriolis: bool = key(True, "-", _MEANING["coriolis"], kind="bool")
    damping: bool = key(True, "-", _MEANING["damping"], kind="bool")
    inertia: bool = key(True, "-", _MEANING["inertia"], kind="bool")


if tuple(f.name for f in fields(PhysicsSection)) != tuple(sw.name for sw in SWITCHES):
    raise ImportError("runs.scene.sections.PhysicsSection must list forms.physics.SWITCHES")


@dataclass(frozen=True)
class Discretization:
    """Mesh and time-stepping controls (each solver reads the keys that apply to it)."""

    accuracy: float = key(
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
    # the FE's largest mesh that runs every shipped scene (see the docs: limits); the MoL has
    # its own, lower limit (check_solver_limits)
    elements: int | None = key(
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
    time_step: float | None = key(
        None,
        "s",
        "FE: fixed time step (the first step if "
        "adaptive); auto: chosen for discretization.accuracy",
        lo=0,
        lo_open=True,
        auto=True,
    )
    adaptive: bool = key(
        False,
        "-",
        "FE: adaptive steps (local error estimate, "
        "rejection; outputs are interpolated within steps)",
        kind="bool",
    )
    tolerance: float | None = key(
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
    error_estimate: bool = key(
        True,
        "-",
        "run the companion runs of the error estimate "
        "(summary.json 'estimate': max |dYm|, C_c, Omega_c, t_c, "
        "t_snap with their errors)",
        kind="bool",
    )
    rho_inf: float = key(
        0.8,
        "-",
        "FE: generalized-alpha spectral radius at infinity (1: "
        "no numerical dissipation, the midpoint rule)",
        lo=0,
        hi=1,
    )
    integrator: str = key(
        "auto",
        "-",
        "FE: time integrator: auto (fixed-step cantilevers whose time_step is "
        "auto: the cheapest of generalized-alpha, radau3, radau5 for "
        "discretization.accuracy, from a cost model; elsewhere "
        "generalized-alpha), generalized-alpha (one-leg form), midpoint "
        "(generalized-alpha at rho_inf = 1), radau3, radau5 (Radau IIA with 2 "
        "and 3 stages, stiffly accurate, orders 3 and 4 in the positions; "
        "fixed steps only)",
        kind="str",
        choices=(AUTO_INTEGRATOR, *SCENE_INTEGRATORS),
    )
    error_modes: str = key(
        "acoustic",
        "-",
        "FE adaptive (generalized-alpha): the modes of "
        "theta whose local error the step control measures: acoustic (the "
        "lowest one per element, the ones the mesh resolves; up to 500 "
        "elements, every mode above) or all (also the elements' internal "
        "oscillations, which after an arch's arrest cost many more steps)",
        kind="str",
        choices=ERROR_MODES,
    )
    outcome_check: bool = key(
        True,
        "-",
        "arches: rerun one level finer in time (FE "
        "adaptive: tolerance / 8; FE fixed: half the time step; MoL: "
        "rtol / 10) and report in the summary whether the snap outcome "
        "is resolved (both certified in the same well, or the same outcome "
        "along the same path) or sensitive (when and how fast the two "
        "trajectories part); for an adaptive FE arch the rerun is also the "
        "error estimate's companion to the snap decision",
        kind="bool",
    )
    outcome_levels: int = key(
        2,
        "-",
        "arches: the finest level the outcome check may refine to (1: one rerun, "
        "one level finer; each further level is one level finer again in time, "
        "and doubles the mesh where the estimate's space part is at least half "
        "its error to the snap decision); it stops at the first two successive "
        "levels that agree, and the summary's outcome is the finest level's",
        kind="int",
        lo=1,
        hi=4,
    )
    stop_at_certificate: bool = key(
        True,
        "-",
        "arches with a final hold: end the run at the first output "
        "where its outcome is certified (the rotating-frame energy below the "
        "barrier between the wells: the arch can no longer leave its well; "
        "summary.json 'outcome_certified'); false: run the whole hold",
        kind="bool",
    )
    max_steps: int = key(
        2000000,
        "-",
        "FE: step budget; a run that needs more stops with a "
        "clear error (fixed steps: before the first step)",
        kind="int",
        lo=1,
    )
    # the ranges keep the answers meaningful and the runs finite (see the docs: limits)
    rtol: float = key(1e-8, "-", "MoL: Radau relative tolerance", lo=1e-13, hi=1e-2)
    atol: float = key(1e-10, "-", "MoL: Radau absolute tolerance (theta in rad)", lo=1e-16, hi=1e-3)


@dataclass(frozen=True)
class Output:
    """What to write and how often; outputs not listed are not computed or written."""

    interval: float = key(
        0.002,
        "s",
        "time between rows of timeseries.csv "
        "(FE: interpolated within steps at the scheme's order; it does not "
        "limit the step)",
        lo=0,
        lo_open=True,
    )
    frame_interval: float = key(
        0.02,
        "s",
        "time between centreline / VTU frames, a whole "
        "multiple of output.interval (frames are output rows)",
        lo=0,
        lo_open=True,
    )
    fields: list = key(
        ["timeseries", "centreline", "vtu", "checkpoint"],
        "-",
        "outputs to write, any of timeseries, centreline, plots (Ym.png, not by "
        "default: matplotlib costs a third of a short run), vtu, vtu_lab "
        "(a second PVD, rod_lab.pvd, with the points at their lab-frame "
        "positions), checkpoint (solver state at a frame every "
        "output.checkpoint_interval for --resume; removed when the run "
        "completes), energy (FE dynamic runs: kinetic and "
        "bending energy, the work of each load and the balance residual as "
        "timeseries columns, in J); summary.json and scene.toml are "
        "always written",
        kind="list",
        choices=("timeseries", "centreline", "plots", "vtu", "vtu_lab", "checkpoint", "energy"),
    )
    checkpoint_interval: float = key(
        2.0,
        "s",
        "wall time between checkpoints (written at the first frame after it "
        "has passed, and at a stop request; 0: at every frame); a run "
        "killed outright resumes from its last one",
        lo=0,
    )


@dataclass(frozen=True)
class Solver:
    """Which solver runs the scene; ``[solver.petsc]`` holds PETSc options for the FE solver."""

    kind: str = key(
        "fe",
        "-",
        "fe (finite elements) or mol (method-of-lines reference)",
        kind="str",
        choices=SOLVER_KINDS,
    )
    petsc: dict = key(
        {},
        "-",
        "PETSc options for the FE solver (prefix rod_), e.g. "
        "snes_monitor = true; only the allow-listed families (see the docs: "
        "PETSc options from scene files)",
        kind="dict",
    )


SECTIONS: dict[str, type] = {
    "material": Material,
    "geometry": Geometry,
    "support": Support,
    "loading": Loading,
    "physics": PhysicsSection,
    "discretization": Discretization,
    "output": Output,
    "solver": Solver,
}


def key_table() -> list[tuple[str, str, str, str, str]]:
    """(key, unit, default, allowed, meaning) for every scene key: the docs' key table."""
    return table(SECTIONS)
