"""The first choice of a discretization for a target accuracy (keys left "auto").

What accuracy on demand (``runs.run.accuracy``) refines and the scene's size checks need before
a run: the orders of the errors, the first guesses, and :func:`initial_choice`. A fixed-step FE
cantilever whose time step is left auto gets its integrator (when ``discretization.integrator``
is "auto", the default), mesh and step from the cost model (``runs.scene.cost_model``: the
cheapest that meets the target); anywhere else "auto" is generalized-alpha (arches: their snap
needs its adaptive steps) and the first guesses are those calibrated on the shipped scenes. It
imports nothing of the scene model (which imports it), so it takes any scene-like object with
``discretization``, ``support.kind``, ``physics.inertia``, ``loading``, ``output.interval``,
``groups().t_star``, ``program().duration``, ``geometry.length`` and
``natural_curvature_at(s)``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fem.steppers.registry import INTEGRATORS
from runs.scene import cost_model

TIME_ORDER = {name: entry.order for name, entry in INTEGRATORS.items()}
"""Global temporal order of the positions of each FE integrator (see the docs: verification;
radau5's is one below its ODE order 2s - 1, tests/test_radau.py)."""

SPACE_ORDER_VERTEX = 4
"""P2 positions at the mesh vertices (Ym at S = 1/2 is one when N is even)."""
SPACE_ORDER_MIDPOINT = 3
"""P2 positions at an element's midpoint node (Ym when N is odd)."""
MOL_SPACE_ORDER = 2
"""The MoL's centred differences and trapezium rule."""

AUTO_KEYS = ("elements", "time_step", "tolerance")
"""The keys ``discretization.accuracy`` may choose when left auto (and the integrator, when it
is "auto" on a fixed-step FE cantilever: :func:`picks_integrator`)."""

AUTO_INTEGRATOR = "auto"
"""``discretization.integrator`` left to the accuracy target (the key's default)."""

DEFAULT_INTEGRATOR = "generalized-alpha"
"""What "auto" is where the cost model does not pick (arches, adaptive or explicit steps, the
MoL, quasi-static scenes)."""

GUESS_ELEMENTS = {
    ("cantilever", "fe"): 12,
    ("arch", "fe"): 24,
    ("cantilever", "mol"): 28,
    ("arch", "mol"): 60,
}
"""First choice of elements at accuracy 1e-3 (scaled by (1e-3 / accuracy)^(1/order))."""

GUESS_STEP = {"cantilever": 0.05, "arch": 0.008}
"""First choice of the generalized-alpha step at accuracy 1e-3, in t* (scaled by (accuracy /
1e-3)^(1/order)), calibrated on the shipped scenes (``python -m runs.studies.estimate_check``):
the arch snaps on a time scale much shorter than its t*."""

STEP_FACTOR = {"radau3": 3.5, "radau5": 11.0}
"""The higher-order integrators' first step at 1e-3 relative to generalized-alpha's (others:
1), calibrated on the benchmark's cantilever protocol (``python -m runs.studies.benchmark
--scene cantilever``). Where the first step is outside radau5's asymptotic range the estimate's
order check says so and the step is halved (``runs.run.companions.FINER_IN_TIME``). Not
calibrated on arches (which step adaptively, with generalized-alpha)."""

TOLERANCE_AT_1E3 = 4e-4
"""Adaptive FE: the local tolerance whose global error is about 1e-3 (benchmark)."""


def picks_integrator(scene, kind: str) -> bool:
    """Whether the accuracy target picks the integrator (the cost model).

    Where ``discretization.integrator`` is "auto" on an FE cantilever with inertia at fixed
    steps whose time step is left auto too.
    """
    d = scene.discretization
    return (
        kind == "fe"
        and d.integrator == AUTO_INTEGRATOR
        and scene.support.kind == "cantilever"
        and not d.adaptive
        and d.time_step is None
        and scene.physics.inertia
    )


def auto_keys(scene, kind: str) -> tuple[str, ...]:
    """The discretization keys of the scene that are left to the accuracy target."""
    d = scene.discretization
    keys = [k for k in AUTO_KEYS if getattr(d, k) is None]
    if kind == "mol":
        keys = [k for k in keys if k == "elements"]
    elif d.adaptive:
        keys = [k for k in keys if k != "time_step"] if d.time_step is not None else keys
    else:
        keys = [k for k in keys if k != "tolerance"]
    if picks_integrator(scene, kind):
        keys.insert(0, "integrator")
    return tuple(keys)


def resolve_integrator(scene, kind: str = "fe"):
    """The scene with an "auto" integrator that the cost model does not pick as the default.

    Scenes are built so (``runs.scene.validate.scene_from_dict``): only a cantilever whose
    integrator is then still "auto" has it picked, with its step (:func:`initial_choice`).
    """
    d = scene.discretization
    if d.integrator != AUTO_INTEGRATOR or picks_integrator(scene, kind):
        return scene
    return replace(scene, discretization=replace(d, integrator=DEFAULT_INTEGRATOR))


def _mult4(n: float) -> int:
    return max(4, 4 * int(math.ceil(n / 4.0 - 1e-9)))


MIN_ELEMENTS_PER_TURN = 2.0
"""Elements per turn of the natural curvature that the estimate's coarsest mesh (the run's
N / 2 companion) needs for its spatial error to be in the asymptotic range. Below it the
companions do not resolve the coil the rod is made as, and their differences say nothing of
the run's error: a rod of h = 0.15 mm coiled 31.8 times in 40 mm (kappa0 = 5000 1/m) had its
max |dYm| underestimated 2.7 times at 64 elements (companion: 1 per turn) and 4.4 times at 48,
and overestimated at 128 (2 per turn); at 12.7 turns (h = 0.4 mm, kappa0 = 2000 1/m) 40
elements (1.6 per turn) were already safe."""


def natural_turns(scene) -> float:
    """The turns of the rod's natural curvature, the integral of |kappa0| ds over 2 pi."""
    length = scene.geometry.length
    s = np.linspace(0.0, length, 2001)
    k = np.abs(np.asarray(scene.natural_curvature_at(s), float))
    return float(np.sum(0.5 * (k[1:] + k[:-1]) * np.diff(s))) / (2.0 * math.pi)


def curvature_elements(scene) -> int:
    """The fewest elements (a multiple of 4) whose N / 2 companion resolves the curvature."""
    return _mult4(2.0 * MIN_ELEMENTS_PER_TURN * natural_turns(scene))


def initial_choice(scene, kind: str):
    """The scene with its auto keys filled in from the target (the scene itself if none).

    A fixed-step FE cantilever's step, with its integrator and mesh where those are auto too,
    from the cost model (:func:`_modelled`); elsewhere from the known orders and the first
    guesses. Elements a multiple of 4 (so that the run and its N / 2 companion both have a
    vertex at S = 1/2). Keys that do not apply to the solver (a MoL time step, a fixed step's
    tolerance) get harmless values.
    """
    scene = resolve_integrator(scene, kind)
    d = scene.discretization
    if (
        kind == "fe"
        and d.time_step is None
        and not d.adaptive
        and scene.support.kind == "cantilever"
        and scene.physics.inertia
        and (d.integrator == AUTO_INTEGRATOR or cost_model.family(d.integrator) is not None)
    ):
        modelled = _modelled(scene)
        if modelled is not None:
            return modelled
        if d.integrator == AUTO_INTEGRATOR:  # (no pick: the first guesses' integrator)
            scene = replace(scene, discretization=replace(d, integrator=DEFAULT_INTEGRATOR))
            d = scene.discretization
    A = d.accuracy
    support = scene.support.kind
    n1 = GUESS_ELEMENTS[(support, kind)]
    h1 = GUESS_STEP[support]
    sets = {}
    if d.elements is None:
        q = MOL_SPACE_ORDER if kind == "mol" else SPACE_ORDER_VERTEX
        sets["elements"] = max(_mult4(n1 * (1e-3 / A) ** (1.0 / q)), curvature_elements(scene))
    if kind == "mol":  # (time_step and tolerance are the FE's: they stay auto)
        pass
    elif d.time_step is None:
        dt = h1 * STEP_FACTOR.get(d.integrator, 1.0) * scene.groups().t_star
        dt *= (A / 1e-3) ** (1.0 / TIME_ORDER[d.integrator])
        if d.adaptive:  # the first step of an adaptive run: a tenth of the fixed one
            dt *= 0.1
        sets["time_step"] = dt
    if kind != "mol" and d.tolerance is None:
        sets["tolerance"] = TOLERANCE_AT_1E3 * (A / 1e-3) ** 1.5
    return replace(scene, discretization=replace(d, **sets)) if sets else scene


def _modelled(scene):
    """The cost model's integrator (if "auto"), mesh (if auto) and step for the target.

    None where it has no pick (a target that the given mesh's spatial error alone exceeds, or
    that no mesh up to ``cost_model.ELEMENTS`` reaches): the first guesses then apply.
    """
    d = scene.discretization
    g = scene.groups()
    duration = scene.program().duration
    rows = int(math.floor(duration / scene.output.interval + 1e-9)) + 2
    fams = cost_model.FAMILIES
    if d.integrator != AUTO_INTEGRATOR:
        fam = cost_model.family(d.integrator)
        assert fam is not None, "initial_choice asks only for a modelled integrator"
        fams = (fam,)
    try:
        c = cost_model.choose(
            d.accuracy,
            g.t_star,
            duration,
            rows,
            cost_model.excitation(g.t_star, scene.loading),
            fams,
            _meshes(scene) if d.elements is None else (d.elements,),
        )
    except ValueError:
        return None
    sets: dict = {"integrator": c.integrator, "time_step": c.time_step}
    if d.elements is None:
        sets["elements"] = c.elements
    if d.tolerance is None:
        sets["tolerance"] = TOLERANCE_AT_1E3 * (d.accuracy / 1e-3) ** 1.5
    return replace(scene, discretization=replace(d, **sets))


def _meshes(scene) -> tuple[int, ...]:
    """The cost model's meshes that resolve the natural curvature (:func:`curvature_elements`).

    A rod coiled beyond the model's largest mesh gets the fifteen meshes from the fewest it
    needs.
    """
    floor = curvature_elements(scene)
    meshes = tuple(n for n in cost_model.ELEMENTS if n >= floor)
    return meshes or tuple(range(floor, floor + 60, 4))
