"""What a run will cost, estimated before it starts, and the limits it is refused beyond.

Every key has a range (``runs.scene``), but values inside the ranges can still combine into runs
no machine holds: ``loading.omega_e = 1e6`` makes a protocol 2e5 s long, 1e8 output rows
(~25 GB of output times and columns in memory) at the default ``output.interval``;
``loading.hold_time = 1e308`` one that cannot even be counted. :func:`estimate` counts a run's
rows, frames and (FE, fixed steps) time steps and estimates its memory and disk use;
:func:`check_run_size` refuses, with one line naming the keys to change, a run beyond
:data:`MAX_ROWS`, :data:`MAX_FRAMES` (:data:`MAX_FRAMES_VTU` with VTU frames: the PVD is
rewritten at every frame, so its I/O grows with the square of the frames), the step budget
(``discretization.max_steps``) or the memory limit (:func:`memory_limit`); :func:`check_disk`
refuses a run whose files would not fit on the output file system. :func:`check_groups`
refuses a scene whose dimensionless groups are not finite (``material.youngs_modulus =
1e-308`` underflows the bending stiffness to 0).

This module takes the scene as an argument and imports nothing of ``runs`` but the error, so
that validation (``runs.scene.validate``) can call it.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass

from postprocess.io import MAX_FRAMES as READER_MAX_FRAMES
from runs.errors import SceneError
from runs.scene.choice import initial_choice
from runs.scene.sections import SOLVER_KINDS

MAX_ROWS = 10**7
"""Output rows (timeseries.csv lines; every one is also a solver output): ~2.5 GB of memory."""
MAX_FRAMES = READER_MAX_FRAMES
"""Frames (centreline / checkpoint) of a run without VTU output (the readers of its files
refuse one holding more: ``postprocess.io.MAX_FRAMES``)."""
MAX_FRAMES_VTU = 2 * 10**4
"""Frames with ``vtu`` or ``vtu_lab``: the PVD is rewritten per frame (~frames^2 x 40 B)."""
BYTES_PER_ROW = 250
"""Memory per output row: the runner's columns and output times (~113 B) and the solver's
list and set of output times (~100 B, fem.fe), rounded up."""
FE_BASE, FE_PER_ELEMENT = 120e6, 30e3
"""FE solver memory: a base and a part per P2 element (DOLFINx, PETSc LU; resident memory at
1000 to 16000 elements, rounded up)."""
MOL_BASE = 120e6
"""MoL memory besides its dense matrices (fem.mol.MEMORY_PER_N2 bytes x N^2)."""
MEMORY_FRACTION = 0.5
"""A run may use at most this fraction of the machine's physical memory."""
MAX_LOAD_NUMBER = 1e12
"""Largest centrifugal number C and Euler number |E| a loading may reach. The paper's rods stay
below 1e3 and the FE still converges far above; beyond 1e12 the squared loads in the residual
norms approach overflow and no rod is slender."""
DENSE_PRECONDITIONERS = ("svd", "qr")
"""PETSc preconditioners that factor the Newton matrix as a dense one: memory n^2, work n^3."""
MAX_DENSE_UNKNOWNS = 4000
"""Unknowns a dense preconditioner may factor (~10 N + 3 for N P2-P2-DG1 elements): 128 MB and
~6e10 flops per factorization, one per Newton iteration; beyond, a run takes hours per second
simulated (2000 elements with ``svd`` grew at ~200 MB/s)."""
CSV_BYTES_PER_ROW, VTU_BYTES_PER_NODE, VTU_BYTES_PER_FRAME = 230, 300, 2500
"""Disk per output row (17 digits x 12 columns) and per VTU frame (binary zlib: a fixed part and
a part per node)."""


@dataclass(frozen=True)
class RunSize:
    """A run's size before it starts (counts as floats: they may be beyond any integer).

    Attributes:
        duration: simulated time in s; rows: output rows; frames: frames; steps: FE fixed
            steps (None: adaptive or MoL, decided as the run goes); nodes: output nodes per
            frame; memory: estimated peak memory in bytes; disk: estimated bytes written.
    """

    duration: float
    rows: float
    frames: float
    steps: float | None
    nodes: int
    memory: float
    disk: float


def _fmt(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "inf"


def memory_limit() -> float:
    """Bytes a run may use: :data:`MEMORY_FRACTION` of the physical memory (8 GB if unknown)."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        total = 16e9
    return MEMORY_FRACTION * float(total)


def _output_counts(scene) -> tuple[float, float, float]:
    """The run's duration [s], output rows and frames (inf where beyond any float)."""
    duration = float(scene.program().duration)
    out = scene.output
    ratio = duration / out.interval
    rows = math.inf
    if math.isfinite(ratio) and ratio < 1e15:  # (as runs.run.output_schedule counts them)
        n = math.floor(ratio + 1e-9)
        rows = n + 1.0 + float(duration - out.interval * n > 1e-9 * max(duration, 1.0))
    elif math.isfinite(ratio):
        rows = ratio
    per_frame = out.frame_interval / out.interval  # (rows per frame; inf for 1e308 / 1e-308)
    every = max(1.0, round(per_frame)) if per_frame < 1e15 else per_frame
    return duration, rows, rows / every + 1.0


def estimate(scene, kind: str, writes: bool = True) -> RunSize:
    """Count a run's rows, frames and steps and estimate its memory and disk use.

    ``writes``: the run writes its outputs (frames then go to disk, not memory).
    """
    out, d = scene.output, scene.discretization
    duration, rows, frames = _output_counts(scene)
    steps = None
    if kind == "fe" and not d.adaptive:  # equal steps no longer than time_step per output gap
        per_gap = out.interval / d.time_step
        steps = (
            (rows - 1) * max(1.0, math.ceil(per_gap - 1e-9)) if math.isfinite(per_gap) else math.inf
        )
    nodes = 2 * d.elements + 1 if kind == "fe" else d.elements + 1
    fields = set(out.fields) if writes else set()
    if kind == "fe":
        base = FE_BASE + FE_PER_ELEMENT * d.elements
    else:
        from fem.mol import MEMORY_PER_N2

        base = MOL_BASE + MEMORY_PER_N2 * d.elements**2
    memory = base + BYTES_PER_ROW * rows + (0.0 if writes else frames * nodes * 7 * 8)
    disk = 0.0
    if "timeseries" in fields:
        disk += CSV_BYTES_PER_ROW * rows
    if "centreline" in fields:
        disk += 2 * frames * (2 + 3 * nodes) * 8  # centreline.part, then centreline.npz
    for f in ("vtu", "vtu_lab"):
        if f in fields:
            disk += frames * (VTU_BYTES_PER_FRAME + VTU_BYTES_PER_NODE * nodes)
    return RunSize(duration, rows, frames, steps, nodes, memory, disk)


def _longest_part(scene) -> str:
    """The loading key that makes the run long (for messages)."""
    ld = scene.loading
    if scene.omega_program is not None or ld.kind == "samples":
        return "the loading program's length"
    if ld.kind == "constant":
        return f"loading.duration = {ld.duration!r} s"
    parts = {
        "loading.hold_time": ld.hold_time,
        "loading.final_hold": ld.final_hold,
        "loading.omega_e / loading.alpha": (ld.omega_e - ld.omega_0) / ld.alpha,
        "loading.omega_0 / loading.preload_alpha": ld.omega_0 / ld.preload_alpha,
    }
    key = max(parts, key=lambda k: parts[k])
    return f"{key} = {_fmt(parts[key])} s"


def check_dense_preconditioner(scene, kind: str, options: dict, where: str) -> None:
    """Refuse a dense preconditioner (:data:`DENSE_PRECONDITIONERS`) on too large a mesh.

    ``options``: the PETSc options (``pc_type``), ``where``: how the message names them.

    Raises:
        SceneError: the unknowns beyond :data:`MAX_DENSE_UNKNOWNS`, with the memory and work.
    """
    pc = options.get("pc_type")
    n_el = scene.discretization.elements
    if kind != "fe" or pc not in DENSE_PRECONDITIONERS or n_el is None:
        return
    n = 10 * n_el + 3
    if n > MAX_DENSE_UNKNOWNS:
        raise SceneError(
            f"{where}: {pc!r} factors the Newton matrix as a dense one, {n} x {n} at "
            f"{n_el} elements (~{8 * n * n / 1e9:.3g} GB, ~{n**3 / 1e9:.3g} Gflop per "
            f"factorization); allowed with at most {(MAX_DENSE_UNKNOWNS - 3) // 10} elements "
            "(use pc_type = 'lu')"
        )


def check_output_size(scene, writes: bool = True) -> None:
    """Refuse a program, output rows or frames beyond the limits (no discretization needed).

    Raises:
        SceneError: naming the key, the count and its limit.
    """
    out = scene.output
    duration, rows, frames = _output_counts(scene)
    if not math.isfinite(duration) or duration <= 0:
        raise SceneError(
            f"loading: the program lasts {_fmt(duration)} s "
            f"({_longest_part(scene)}); allowed a finite, positive length"
        )
    if rows > MAX_ROWS:
        need = duration / (MAX_ROWS - 2)
        raise SceneError(
            f"output.interval: {out.interval!r} s gives {_fmt(rows)} output "
            f"rows over the {_fmt(duration)} s run ({_longest_part(scene)}); "
            f"allowed at most {MAX_ROWS:.0e} rows "
            f"(~{BYTES_PER_ROW * MAX_ROWS / 1e9:.1g} GB): use output.interval >= "
            f"{need:.3g} s or a shorter loading"
        )
    vtu = bool({"vtu", "vtu_lab"} & set(out.fields)) and writes
    cap = MAX_FRAMES_VTU if vtu else MAX_FRAMES
    if frames > cap:
        why = " with vtu output (rod.pvd is rewritten at every frame)" if vtu else ""
        need = duration / (cap - 1)
        raise SceneError(
            f"output.frame_interval: {out.frame_interval!r} s gives "
            f"{_fmt(frames)} frames over the {_fmt(duration)} s run; allowed "
            f"at most {cap:.0e}{why}: use output.frame_interval >= {need:.3g} s"
        )


def check_run_size(scene, kind: str, writes: bool = True, memory: float | None = None) -> RunSize:
    """Refuse a run beyond the limits (module docstring); returns its :class:`RunSize`.

    ``memory``: the bytes the run may use (default :func:`memory_limit`).

    Raises:
        SceneError: naming the count, its limit, what makes it large and what to change.
    """
    check_dense_preconditioner(scene, kind, scene.solver.petsc, "solver.petsc.pc_type")
    check_output_size(scene, writes)
    s = estimate(scene, kind, writes)
    d = scene.discretization
    if s.steps is not None and s.steps > d.max_steps:
        raise SceneError(
            f"discretization.time_step: {d.time_step!r} s needs ~{_fmt(s.steps)} "
            f"steps over the {_fmt(s.duration)} s run, more than "
            f"discretization.max_steps = {d.max_steps}; raise one of them or "
            "shorten the run"
        )
    if kind == "fe" and d.time_step > s.duration:
        raise SceneError(
            f"discretization.time_step: {d.time_step!r} s is longer than the run "
            f"({_fmt(s.duration)} s); allowed (0, {s.duration:.6g}] s"
        )
    limit = memory_limit() if memory is None else memory
    if s.memory > limit:
        raise SceneError(
            f"run size: ~{s.memory / 1e9:.3g} GB of memory estimated "
            f"({_fmt(s.rows)} rows, {d.elements} elements, solver {kind}), more "
            f"than the {limit / 1e9:.3g} GB allowed ({MEMORY_FRACTION:.0%} of this "
            "machine's memory); use fewer elements, a larger output.interval or "
            "a shorter loading"
        )
    return s


def check_disk(scene, kind: str, directory, free: float | None = None) -> None:
    """Refuse a run whose files (estimated) would not fit in ``directory``'s file system.

    ``free``: the bytes free there (default: what the file system says).

    Raises:
        SceneError: estimate and free space, in GB.
    """
    s = estimate(scene, kind, writes=True)
    if free is None:
        try:
            free = shutil.disk_usage(directory).free
        except OSError:
            return
    if s.disk > free:
        raise SceneError(
            f"run size: ~{s.disk / 1e9:.3g} GB of result files estimated "
            f"({_fmt(s.rows)} rows, {_fmt(s.frames)} frames), but only "
            f"{free / 1e9:.3g} GB free in {str(directory)!r}; free space, or "
            "write fewer output.fields or frames"
        )


def check_groups(scene) -> None:
    """The dimensionless groups must be finite and positive (no overflow or underflow).

    Raises:
        SceneError: naming the group, its value and the keys it comes from.
    """
    _check_section_products(scene)
    gr = _check_group_values(scene)
    if gr is not None and scene.omega_program is None:
        _check_loads(scene, gr)


def _check_section_products(scene) -> None:
    """EI and rhoA of the reference section are usable positive numbers."""
    m, g = scene.material, scene.geometry
    try:
        h = scene.reference_thickness
        EI = m.youngs_modulus * g.width * h**3 / 12.0
        rhoA = m.density * g.width * h
    except (OverflowError, ZeroDivisionError):
        EI = rhoA = math.nan
    for name, v, keys in (
        ("bending stiffness EI", EI, "material.youngs_modulus, geometry.width, geometry.thickness"),
        ("mass per length rhoA", rhoA, "material.density, geometry.width, geometry.thickness"),
    ):
        if not (math.isfinite(v) and v > 1e-290):
            raise SceneError(
                f"{keys.split(',')[0]}: gives a {name} of {v:.3g} (SI), which "
                f"is not a usable positive finite number (from {keys}); allowed "
                "values whose products stay within floating point"
            )


_T_STAR_KEYS = ("material.youngs_modulus", "material.density", "geometry.length")


def _check_group_values(scene):
    """t*, C / Omega^2, Upsilon and delta are finite (t* within 1e-12 to 1e12 s).

    Returns the groups, or None where they cannot be computed (refused as t* = nan).
    """
    try:
        gr = scene.groups()
        vals = [
            ("t*", gr.t_star, "s", _T_STAR_KEYS),
            (
                "C / Omega^2",
                gr.centrifugal_per_omega2,
                "s^2",
                ("geometry.radius", "geometry.length"),
            ),
            ("Upsilon", gr.damping_number, "", ("material.damping",)),
            ("delta = L/R", gr.delta, "", ("geometry.radius", "geometry.length")),
        ]
    except (OverflowError, ZeroDivisionError, ValueError):
        gr, vals = None, [("t*", math.nan, "s", _T_STAR_KEYS)]
    for name, v, unit, keys in vals:
        ok = math.isfinite(v) and (v > 0 or (name == "Upsilon" and v == 0))
        if ok and name == "t*":
            ok = 1e-12 < v < 1e12
        if not ok:
            allowed = "in (1e-12, 1e12) s" if name == "t*" else "finite"
            given = ", ".join(f"{k} = {getattr_path(scene, k)!r}" for k in keys)
            raise SceneError(
                f"{keys[0]}: {given} make the scene's {name} {v:.3g}"
                f"{' ' + unit if unit else ''}; allowed {name} {allowed} (what "
                "the solvers can represent)"
            )
    return gr


def _check_loads(scene, gr) -> None:
    """The loading's largest C and |E| stay within :data:`MAX_LOAD_NUMBER`."""
    ld = scene.loading
    if ld.kind == "protocol":
        w, dw = max(ld.omega_0, ld.omega_e), max(ld.alpha, ld.preload_alpha)
        keys = "loading.omega_e", "loading.alpha"
    elif ld.kind == "constant":
        w, dw = abs(ld.omega), 0.0
        keys = "loading.omega", "loading.omega"
    else:
        w = max((abs(x) for x in ld.samples_omega), default=0.0)
        dw = max((abs(x) for x in ld.samples_domega), default=0.0)
        keys = "loading.samples_omega", "loading.samples_domega"
    for what, v, key in (
        ("C", gr.centrifugal_per_omega2 * w * w, keys[0]),
        ("|E|", gr.centrifugal_per_omega2 * dw, keys[1]),
    ):
        if not (math.isfinite(v) and v <= MAX_LOAD_NUMBER):
            raise SceneError(
                f"{key}: the loading reaches {what} = {v:.3g} (C / Omega^2 = "
                f"{gr.centrifugal_per_omega2:.3g} s^2); allowed {what} <= "
                f"{MAX_LOAD_NUMBER:.0e}"
            )


def getattr_path(scene, key: str):
    """The value of a dotted scene key (``material.damping``)."""
    sec, name = key.split(".")
    return getattr(getattr(scene, sec), name)


def check_solver_limits(scene, kind: str, writes: bool = True) -> None:
    """Check the limits that depend on the solver, and the run's size (raises SceneError).

    The MoL reference is dense (O(N^2) memory, O(N^3) work per step), so it takes 3 <= N <=
    fem.mol.MAX_ELEMENTS; the FE solver takes the key's range. Then the run's rows, frames,
    steps and memory (``runs.scene.limits.check_run_size``; ``writes``: the run writes its
    outputs). Called for ``[solver] kind`` at validation; call it again when a run overrides the
    kind. Keys left to ``discretization.accuracy`` are checked at their first choice
    (``runs.scene.choice.initial_choice``; a refined run is checked again before it starts).
    """
    if kind not in SOLVER_KINDS:
        raise SceneError(f"solver.kind: {kind!r} is not allowed; allowed one of 'fe', 'mol'")
    if "energy" in scene.output.fields and (kind != "fe" or not scene.physics.inertia):
        raise SceneError(
            "output.fields: 'energy' (the energy balance) needs solver.kind = 'fe' "
            "and physics.inertia = true; allowed there only"
        )
    check_output_size(scene, writes)  # (before the choice of auto keys counts the rows)
    d = scene.discretization
    chosen = [k for k in ("elements", "time_step", "tolerance") if getattr(d, k) is None]
    if d.elements is None or (kind == "fe" and None in (d.time_step, d.tolerance)):
        scene = initial_choice(scene, kind)  # auto keys: their first choice
    try:
        if kind == "mol":
            _check_mol_elements(scene)
        check_run_size(scene, kind, writes)
    except SceneError as exc:
        raise _blame_the_given_keys(exc, scene, chosen) from None


def _blame_the_given_keys(exc: SceneError, scene, chosen: list[str]) -> SceneError:
    """``exc``, saying which given keys an auto-chosen key it names was derived from.

    An auto key is chosen from discretization.accuracy on the rod's time scale t* (set by
    geometry.length, geometry.thickness and material); the user gave those, not the key.
    """
    msg = str(exc)
    key = next((k for k in chosen if msg.startswith(f"discretization.{k}:")), None)
    if key is None:
        return exc
    g = scene.geometry
    return SceneError(
        f"{msg} [discretization.{key} was left auto and chosen for discretization.accuracy = "
        f"{scene.discretization.accuracy:g} on the rod's time scale t* = "
        f"{scene.groups().t_star:.3g} s (from geometry.length = {g.length:g} m, "
        "geometry.thickness and material): check those keys, or set "
        f"discretization.{key}]"
    )


def _check_mol_elements(scene) -> None:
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
