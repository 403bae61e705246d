"""What a run's |Ym| = 0.15 onset is: a buckling onset or a transient swing (summary keys).

:func:`onset_summary` is what a run adds to every cantilever's summary (``runs.run.summary``):

``onset``
    ``"buckling"``, ``"transient"`` or None (|Ym| never reached 0.15): the kind of the first
    crossing, which is what ``C_c`` (the paper's rule) reports; see
    ``postprocess.metrics.classify_onset`` for the test (does the crossing last while the load
    does not fall?) and why it is not a cut in C_c / C*.
``C_c_buckling``, ``Omega_c_buckling``, ``t_c_buckling``, ``direction_buckling``
    the first lasting crossing: the same as ``C_c`` ... for a buckling onset, later for a
    transient one, None if the rod never buckled for good within the run.
``C_star``
    the linear threshold of the scene's rod made straight and unloaded
    (``runs.equilibrium.buckling``; shooting, cached per delta and section), for scale.
``C_c_quasistatic``, ``Omega_c_quasistatic``
    only when the onset is transient (None otherwise): where the *quasi-static* equilibrium
    following the same Omega(t) (so with the same E(t)) reaches |Ym| = 0.15, the onset the
    swing pre-empted. Computed by :func:`quasistatic_onset`: the FE solver in its quasi-static
    mode (``physics.inertia = false``: one static solve per output time, continuing from the
    previous one; the model of Fig. 2(d)'s triangles) on the scene's mesh (at most 32 P2
    elements, which give C* to 5e-8), first every 10 ms of the program, then on 64
    sub-intervals of the 10 ms in which |Ym| first reaches 0.15, interpolated linearly there.
    It costs a few hundred static solves, paid only by transient runs. If a static
    solve fails, the two are None and ``quasistatic_error`` says why.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from postprocess.metrics import ONSET_THRESHOLD, classify_onset, first_crossing, interpolate_at
from runs.equilibrium.buckling import threshold as c_star
from runs.scene.model import Scene

COARSE_DT = 0.01
"""Spacing [s] of the quasi-static pass that brackets the crossing."""
FINE_STEPS = 64
"""Sub-intervals of the bracketing interval in the second pass."""
MAX_ELEMENTS = 32
"""Elements of the quasi-static runs (the scene's, if fewer)."""

KEYS = (
    "onset",
    "C_c_buckling",
    "Omega_c_buckling",
    "t_c_buckling",
    "direction_buckling",
    "C_star",
    "C_c_quasistatic",
    "Omega_c_quasistatic",
)
"""The summary keys :func:`onset_summary` returns."""


def onset_summary(
    scene: Scene, columns: dict, make_solver: Callable, threshold: float = ONSET_THRESHOLD
) -> dict:
    """The onset keys of a cantilever run's summary (see the module docstring).

    Args:
        scene: the scene that was run.
        columns: its time-series columns (SI), as arrays.
        make_solver: the run's solver factory (``runs.run.solver.SolverFactory``).
        threshold: the onset level of |Ym|.

    Returns:
        A dict with every key of :data:`KEYS`.
    """
    out = dict.fromkeys(KEYS)
    out.update(classify_onset(columns, threshold))
    try:
        out["C_star"] = c_star(scene)
    except RuntimeError:  # no threshold in the shooting's range: C* stays None, the run stands
        out["C_star"] = None
    if out["onset"] == "transient" and scene.physics.inertia:
        from fem.problem import SolverError

        try:
            qs = quasistatic_onset(scene, make_solver, threshold)
        except SolverError as exc:  # the run's own results stand; say why this one is missing
            out["quasistatic_error"] = f"{type(exc).__name__}: {exc}"
        else:
            out.update(C_c_quasistatic=qs["C_c"], Omega_c_quasistatic=qs["Omega_c"])
    return out


def quasistatic_onset(
    scene: Scene,
    make_solver: Callable,
    threshold: float = ONSET_THRESHOLD,
    elements: int | None = None,
) -> dict:
    """Where the quasi-static equilibrium under the scene's Omega(t) first reaches |Ym| = 0.15.

    Args:
        scene: the scene (its rod, loading and switches; inertia is switched off here).
        make_solver: the solver factory (``runs.run.solver.SolverFactory``).
        threshold: the level of |Ym|.
        elements: P2 elements (default: the scene's, at most :data:`MAX_ELEMENTS`).

    Returns:
        {"C_c", "Omega_c" [rad/s], "t_c" [s]}: None each if the equilibrium never reaches the
        level within the program.

    Raises:
        SolverError: a static solve failed (after the solver's own load bisection).
    """
    n = elements or min(scene.discretization.elements or MAX_ELEMENTS, MAX_ELEMENTS)
    qs = dataclasses.replace(
        scene,
        physics=dataclasses.replace(scene.physics, inertia=False),
        discretization=dataclasses.replace(scene.discretization, elements=n),
    )
    prog, g = qs.program(), qs.groups()
    dur = prog.duration
    t = np.append(np.arange(0.0, dur, COARSE_DT), dur)
    t = t[np.concatenate([[True], np.diff(t) > 1e-12])]
    ym = _equilibrium_ym(qs, t, make_solver)
    cr = first_crossing(t, ym, threshold)
    if cr is not None and cr != (0, 0.0):
        i = cr[0]
        fine = np.concatenate([t[:i], np.linspace(t[i], t[i + 1], FINE_STEPS + 1)])
        ym_fine = _equilibrium_ym(qs, fine, make_solver)
        cr = first_crossing(fine, ym_fine, threshold)
        t = fine
    if cr is None:
        return {"C_c": None, "Omega_c": None, "t_c": None}
    t_c = interpolate_at(t, cr)
    omega = float(prog.omega(t_c))
    return {"C_c": float(g.centrifugal_number(omega)), "Omega_c": omega, "t_c": t_c}


def _equilibrium_ym(scene: Scene, t: np.ndarray, make_solver) -> np.ndarray:
    """Ym of the quasi-static solver at the times t [s] (one static solve each, in order)."""
    solver = make_solver(scene, "fe", None)
    T = t / scene.groups().t_star
    ym = np.full(t.size, math.nan)
    for k, _, state in solver.solve(T):
        ym[k] = state.midpoint_deflection()
    return ym
