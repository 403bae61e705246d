"""The linear buckling threshold of a scene's rod (``gyrorod buckling SCENE``).

What C* means for a scene
    C* is the smallest C at which the *straight, unloaded* cantilever loses stability under
    its own centrifugal load: the linearization about theta = Y = 0 at E = 0 has a null mode
    (S.M. eq. "phiproblem" for a uniform beam). The scene gives the rod: delta = L/R and the
    sections b(S) = (h(S)/h(1))^3, m(S) = h(S)/h(1) (a tapered beam's lighter, softer tip
    enters here), and C is that of the clamped (reference) section, so the matching angular
    velocity is Omega* = (C* B / (rhoA R L^3))^(1/2) with the clamped section's B and rhoA.

    Two things of a scene are *not* in C*, on purpose, and the result says so when the scene
    has them:

    * a natural curvature kappa0: the rest state is then curved, not straight, and there is no
      bifurcation from it at all: the S.M.'s amplitude equation
      c3 A^3 - c2 (C - C*) A + (kappa0_hat - c1 E) = 0 treats kappa0_hat as an imperfection
      that unfolds the pitchfork *of the straight rod* at C*. So C* is the threshold of the
      same rod made straight, near which the curved rod's deflection grows fastest. (A
      "linear buckling analysis" about the curved rest state has no bifurcation to find.)
    * the Euler force E of the loading: likewise an imperfection (c1 E); C* is at E = 0.

    Arches have no straight state to buckle from (they snap through a fold of their curved
    equilibrium branch) and a rod without the centrifugal load has no threshold: both are
    refused with a line saying where to look instead (``gyrorod branch``).

Two independent computations: the FE generalized eigenproblem of ``fem.stability``
(P2-P2-DG1, SLEPc; its mesh error estimated from the same problem on half the elements, the
eigenvalue converging at order 4) and a scipy shooting solution of the same linear problem with
the same b(S), m(S), delta (``fem.references.cantilever_threshold``). For a uniform scene the
weakly-nonlinear constants c1, c2, c3 at the scene's delta (``fem.weakly_nonlinear``) are added,
and for a uniformly curved one the predicted switch of the buckling direction
E_c = kappa0_hat / c1 (S.M. eq. "bucklingdirection" at the scene's delta) and its alpha.

:func:`threshold` (the shooting C* alone, cached) is what the runner's onset classification
uses (``runs.run.onset``).
"""

from __future__ import annotations

import functools

from runs.scene import Scene, SceneError

EIGENVALUE_ORDER = 4
"""Convergence order of the FE buckling eigenvalue with P2 elements (2k; see the docs:
verification)."""


def check_has_threshold(scene: Scene) -> None:
    """Raise SceneError for a scene whose rod has no linear buckling threshold."""
    if scene.support.kind != "cantilever":
        raise SceneError(
            f"buckling: scene {scene.name!r} is an arch (both ends clamped): it has "
            "no straight state to buckle from; its instability is the snap-through "
            "fold of its equilibrium branch: trace it with `gyrorod branch "
            f"{scene.name} --param Omega --to ...` (folds are in events.csv)"
        )
    if not scene.physics.centrifugal:
        raise SceneError(
            f"buckling: scene {scene.name!r} has physics.centrifugal = false: "
            "without the centrifugal load the rod has no buckling threshold"
        )


@functools.lru_cache(maxsize=64)
def _shooting(delta: float, kind: str, values: tuple, nodes: tuple) -> float:
    from fem.profile import Profile

    if kind in ("constant", "linear"):  # smooth sections: numpy's propagator, no scipy
        from fem.threshold import cantilever_threshold
    else:  # (a table's kinks are met by the adaptive integrator's steps)
        from fem.references import cantilever_threshold  # type: ignore[assignment]

    tr = Profile(kind, values, nodes)
    if tr.is_constant and tr.values[0] == 1.0:
        return cantilever_threshold(delta)
    return cantilever_threshold(delta, b=lambda S: tr(S) ** 3, m=tr)


def threshold(scene: Scene) -> float | None:
    """C* of the scene's rod made straight and unloaded, by shooting (None if it has none).

    Cached per (delta, thickness profile): a sweep's points share it. Uniform and linearly
    tapered sections: ``fem.threshold`` (numpy, ~0.03 s); tabulated ones and callables:
    ``fem.references`` (scipy's DOP853, ~0.1 s after scipy's import).
    """
    try:
        check_has_threshold(scene)
    except SceneError:
        return None
    problem = scene.rod_problem()
    tr = problem.thickness_ratio
    if tr.kind == "callable":  # not hashable by value: no cache
        from fem.references import cantilever_threshold

        return cantilever_threshold(problem.delta, b=lambda S: tr(S) ** 3, m=tr)
    return _shooting(float(problem.delta), tr.kind, tr.values, tr.nodes)


def scene_buckling(scene: Scene, elements: int = 32) -> dict:
    """C* of a scene's rod by FE and by shooting, Omega*, and what C* leaves out.

    Args:
        scene: a cantilever scene.
        elements: P2 elements of the FE eigenproblem (its error is estimated against
            elements // 2).

    Returns:
        {"scene", "delta", "uniform", "kappa0_hat", "elements", "C_star_fe",
        "C_star_fe_error" (|C*(N) - C*(N/2)| / (2^4 - 1)), "C_star_shooting", "Omega_star"
        [rad/s] (from the FE C*), "C_per_Omega2" [s^2], "notes" (list of str); a uniform
        scene adds "c1", "c2", "c3" and, if curved, "E_c" and "alpha_c" [rad/s^2]}.

    Raises:
        SceneError: an arch, no centrifugal load, or too few elements (one line).
    """
    check_has_threshold(scene)
    if elements < 4:
        raise SceneError(
            f"--fe-elements: {elements!r} is out of range; allowed >= 4 (the "
            "error estimate uses half as many)"
        )
    from fem.stability import linear_buckling
    from fem.static import StaticSystem, straight_cantilever

    problem = scene.rod_problem()
    g = scene.groups()
    delta, tr = float(problem.delta), problem.thickness_ratio
    fe = {}
    for n in (elements, elements // 2):
        sysm = StaticSystem(straight_cantilever(delta, thickness_ratio=tr), n)
        fe[n] = linear_buckling(delta, system=sysm).C_star
    C_fe = fe[elements]
    out = {
        "scene": scene.name,
        "delta": delta,
        "uniform": bool(problem.uniform),
        "kappa0_hat": float(g.kappa0_hat),
        "elements": int(elements),
        "C_star_fe": C_fe,
        "C_star_fe_error": abs(C_fe - fe[elements // 2]) / (2**EIGENVALUE_ORDER - 1),
        "C_star_shooting": _shooting_or_none(scene),
        "Omega_star": g.omega_for_centrifugal_number(C_fe),
        "C_per_Omega2": g.centrifugal_per_omega2,
        "notes": [],
    }
    _what_c_star_leaves_out(scene, problem, out)
    return out


def _curved(problem) -> bool:
    k0 = problem.kappa0
    return not (k0.is_constant and k0.values[0] == 0.0)


def _what_c_star_leaves_out(scene: Scene, problem, out: dict) -> None:
    """What C* leaves out: the notes of a row and, for a uniform rod, c1, c2, c3.

    The notes: varying sections, a natural curvature, the loading's Euler force; a uniformly
    curved rod also gets the weakly-nonlinear switch of the buckling direction E_c.
    """
    g, notes = scene.groups(), out["notes"]
    if not problem.uniform:
        h = scene.thickness_at
        notes.append(
            f"sections vary (h = {1e3 * float(h(0.0)):.3g} mm at the free end, "
            f"{1e3 * float(h(scene.geometry.length)):.3g} mm at the clamp): C* is in "
            "units of the clamped section's C; the S.M.'s c1, c2, c3 assume a uniform "
            "beam and are not given"
        )
    if _curved(problem):
        notes.append(
            f"natural curvature (kappa0_hat = {g.kappa0_hat:.4g} at the free end): the "
            "rest state is not straight and has no bifurcation; kappa0_hat unfolds "
            "the pitchfork of the same rod made straight, whose C* this is (S.M. "
            "amplitude equation)"
        )
    if scene.physics.euler and _has_euler_load(scene):
        notes.append(
            "the loading's Euler force (" + _euler_text(scene) + ") is an "
            "imperfection too (c1 E in the amplitude equation); C* is at E = 0"
        )
    if problem.uniform:
        from fem.weakly_nonlinear import weakly_nonlinear_constants

        wnl = weakly_nonlinear_constants(out["delta"])
        out.update(c1=float(wnl["c1"]), c2=float(wnl["c2"]), c3=float(wnl["c3"]))
        if _curved(problem) and problem.kappa0.is_constant:
            out["E_c"] = float(g.kappa0_hat / wnl["c1"])
            out["alpha_c"] = out["E_c"] / g.centrifugal_per_omega2
            notes.append(
                f"weakly-nonlinear switch of the buckling direction: E_c = kappa0_hat"
                f"/c1 = {out['E_c']:.4g} (alpha = {out['alpha_c']:.4g} rad/s^2): below"
                " it the rod buckles with its curvature, above against it"
            )


def _shooting_or_none(scene: Scene) -> float | None:
    try:
        return threshold(scene)
    except RuntimeError:  # no root in the scan's range: the FE value stands alone
        return None


def _has_euler_load(scene: Scene) -> bool:
    """Whether dOmega/dt is non-zero somewhere (a constant Omega is switched on at t = 0)."""
    ld = scene.loading
    if ld.kind == "samples":
        return any(v != 0.0 for v in ld.samples_domega)
    return ld.kind == "protocol"


def _euler_text(scene: Scene) -> str:
    g, ld = scene.groups(), scene.loading
    if scene.omega_program is None and ld.kind == "protocol":
        return f"E = {float(g.euler_number(ld.alpha)):.4g} during the ramp at alpha = {ld.alpha:g}"
    return "E = (C/Omega^2) dOmega/dt"


def format_scene(row: dict) -> str:
    """The text ``gyrorod buckling SCENE`` prints for one scene."""
    err = row["C_star_fe_error"]
    lines = [
        f"scene {row['scene']!r}: delta = {row['delta']:.6g}, "
        f"{'uniform' if row['uniform'] else 'varying'} section, kappa0_hat = "
        f"{row['kappa0_hat']:.4g}",
        f"  C* FE (P2, {row['elements']} elements) {row['C_star_fe']:.10g}  (mesh error "
        f"~{err:.2g}, from {row['elements'] // 2} elements)",
        "  C* shooting (scipy)        "
        + (
            "none below C = 400"
            if row["C_star_shooting"] is None
            else f"{row['C_star_shooting']:.10g}"
        ),
        f"  Omega* = (C* B/(rhoA R L^3))^(1/2) = {row['Omega_star']:.6g} rad/s  "
        f"(C/Omega^2 = {row['C_per_Omega2']:.6g} s^2)",
    ]
    if "c1" in row:
        e = "inf" if row["c1"] == 0 else f"{1.0 / row['c1']:.5g}"
        lines.append(
            f"  weakly nonlinear: c1 = {row['c1']:.7g}, c2 = {row['c2']:.7g}, "
            f"c3 = {row['c3']:.7g}, E_c/kappa0_hat = 1/c1 = {e}"
        )
    lines += [f"  note: {n}" for n in row["notes"]]
    return "\n".join(lines)
