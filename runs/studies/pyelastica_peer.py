"""PyElastica peer: the benchmark cantilever solved by an explicit Cosserat-rod library.

PyElastica (PyPI ``pyelastica``, the optional extra ``pip install 'gyrorod[peer]'``) is the
explicit, symplectic discrete Cosserat-rod code a user would otherwise pick for a soft slender rod.
This module sets up the same physical problem as a gyrorod scene, runs it and returns the time
series on the benchmark's output times, so that ``runs.studies.benchmark`` can put it on the same
work-precision plot as the FE and MoL solvers.

What is modelled
----------------
gyrorod solves the planar, inextensible, unshearable Kirchhoff rod in the frame rotating with the
arm (``fem.problem``; the S.M.'s eq. "elasticasystem"). In SI units, per unit reference length,

    rhoA r_tt = n' + rhoA Omega^2 r_perp - rhoA dOmega/dt e_z x r - 2 rhoA Omega e_z x r_t
                - eta r_t,

with r the position in the rotating frame measured from the rotation axis, r_perp its part
perpendicular to the axis (here all of it: the rod lies in the plane z = 0 of rotation), eta the
scene's ``material.damping`` (Pa s = N s/m^2, a force per unit length per unit velocity, uniform
and carrying no rhoA: ``forms.rod.damping`` is ``Upsilon r_t`` with Upsilon = eta L^4/(B t*),
which is exactly -eta r_t in SI), and the bending moment B (theta' - kappa0) with B = EI.

Geometry and signs, as a run writes them (``tip_x = R - L + L X``): the rotation axis
is the origin, the outer end is clamped at (R, 0) with its tangent along e_x, and the beam
extends *inwards*, its free end at (R - L, 0) when straight, so the centrifugal force pushes the
beam towards the clamp and compresses it (the Greenhill-like buckling of the paper). Omega > 0 is
a rotation about +e_z; the Euler force -rhoA dOmega/dt e_z x r = rhoA dOmega/dt (y, -x) then
pushes the beam towards -y during spin-up, the reference's buckling direction -1.

The PyElastica model
--------------------
- **Rod.** ``CosseratRod.straight_rod`` (given the node positions and directors) with
  ``n_elements`` elements from the clamp inwards, direction -e_x, normal e_z (director d1 = e_z,
  so in-plane bending is about d1 and uses ``bend_matrix[0, 0]``). Ym = y(s = L/2)/L, linear
  along the reference arclength s between nodes (gyrorod's S = 1 - s/L).
- **Clamp.** ``OneEndFixedBC`` on node 0 and element 0 (position and directors held), the
  library's usual clamp. Where the clamp sits on the discrete rod matters (``clamp``):
  ``"node"``, the usual set-up, puts node 0 on the clamp; then the held element 0 fixes the
  tangent at s = dl/2 instead of s = 0, an O(dl) error. ``"staggered"`` (the default) centres
  element 0 on the clamp, node 0 a half element outside it, dl = L/(n - 1/2), node n at the
  free end s = L: the held tangent is then the clamp's, and the error is O(dl^2). The half
  element outside the clamp only adds its own (tiny) axial strain.
- **Section.** PyElastica's rod has a circular section of radius r_c. We choose r_c (small,
  ``section_radius``) and set the library's density and Young's modulus so that the mass per
  length and the bending stiffness are exactly the scene's rectangular strip's:
  rho_c = rhoA/(pi r_c^2), E_c = EI/(pi r_c^4/4). What a circular section then adds and gyrorod
  does not have is all O((r_c/L)^2): axial compliance (EA_c = 4 EI/r_c^2, strain
  ~ C r_c^2/(4 L^2) at centrifugal number C), shear compliance (shear modulus
  ``shear_modulus_ratio`` E_c, default 1, three times the library's default E/3) and rotary
  inertia (rho_c I_c = rhoA r_c^2/4 per length); the error it gives is ~1.7e-3 (r_c/1 mm)^2
  on the benchmark case.
- **Out of plane.** The twist and out-of-plane bending stiffnesses are the library's for a circle;
  every load lies in z = 0 and the initial state is planar, so z, v_z and the out-of-plane
  rotations stay exactly zero (the run checks max |z| and raises if the motion left the plane).
- **Loads.** ``RotatingFrameForces``, a PyElastica forcing class (subclass of ``NoForces``),
  adds to each node, with lumped mass m_i = rhoA l_i and lumped reference length l_i,
  m_i [Omega^2 (x, y) + dOmega/dt (y, -x) + 2 Omega (v_y, -v_x)] - eta l_i (v_x, v_y), the same
  terms gyrorod has (each switched off when the scene's ``[physics]`` switch is), with Omega(t),
  dOmega/dt(t) from ``scene.program()``, evaluated once for all steps at the times where
  PositionVerlet evaluates forces (mid-step). gyrorod's section has no rotary inertia, so the
  Euler torque -J dOmega/dt on the section's spin is not added (part of the O(r_c^2) error).
- **Natural shape.** The initial shape is ``fem.problem.natural_shape`` (straight here; a node
  outside the clamp lies on the clamp's tangent); the rest curvature is set to the library's
  curvature of that shape, so the rod starts stress-free.
- **Time stepping.** ``PositionVerlet`` (second order, symplectic, explicit; PyElastica's usual
  choice) at a fixed dt that divides the output interval, so every output time is a step. Its
  stability limit is set by the stiff shear, rotation and axial modes of the discrete Cosserat
  rod, not by bending (``stable_time_step``: ~r_c^2/(2 c0) for r_c < dl, c0 = (EI/rhoA)^(1/2));
  ``run`` uses ``SAFETY`` = 0.8 of it, where the time-discretisation error is negligible, so
  the cost is set by the section radius.

The measurements behind these choices are in the docs (performance: the PyElastica peer).
Only uniform cantilevers are supported (a tapered or arch scene raises ``NotImplementedError``).
Wall time is measured around the whole run (setup and stepping); numba compiles the library's
kernels once per machine (``cache=True``, ~20 s), and ``warm_up()`` does that before timing.

    python -m runs.studies.pyelastica_peer [--elements 40 ...] [--radius 5e-4 ...] [--safety 0.8]
        [--shear-ratio 1] [--clamp staggered|node]

runs the benchmark case and prints the error against the stored MoL reference.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import time

import numpy as np

from runs.studies.pyelastica_forces import ea, require

if ea is not None:
    from runs.studies.pyelastica_forces import RotatingFrameForces, Simulator

#: Timoshenko shear coefficient PyElastica uses for its circular section.
ALPHA_C = 27.0 / 28.0
#: Default fraction of the estimated stability limit used as the time step.
SAFETY = 0.8


def available() -> bool:
    """True if PyElastica (``import elastica``) is importable."""
    return ea is not None


def section_parameters(EI: float, rhoA: float, section_radius: float) -> dict:
    """Density and Young's modulus of a circular section of radius r_c with the given EI, rhoA."""
    area = math.pi * section_radius**2
    second_moment = math.pi * section_radius**4 / 4.0
    return {"density": rhoA / area, "youngs_modulus": EI / second_moment}


def stable_time_step(
    scene,
    n_elements: int,
    section_radius: float,
    shear_modulus_ratio: float = 1.0,
    safety: float = 1.0,
    clamp: str = "staggered",
) -> float:
    """Estimated PositionVerlet stability limit in s (see the module docstring), times ``safety``.

    The highest mode of the straight discrete rod is the element zigzag in which alternate
    elements rotate and alternate nodes move sideways. Its frequency squared is the sum of three
    parts, each giving a limit 2 / omega: section rotation against shear,
    dt_s = r_c^2 / (2 c0 k), rotation against bending, dt_b = r_c dl / (2 c0), and node
    translation against shear, dt_t = r_c dl / (2 c0 k), with k = (shear_modulus_ratio
    alpha_c)^(1/2) and c0 = (EI / rhoA)^(1/2); so dt_crit = (dt_s^-2 + dt_b^-2 + dt_t^-2)^(-1/2).
    (The axial zigzag, limit r_c dl / (2 c0), is never the smallest.) Measured on the benchmark
    scene: stable at 0.9 dt_crit, unstable at 1.1 dt_crit, for n = 10 to 80 and r_c = 0.25 to
    1 mm.
    """
    g = scene.groups()
    c0 = math.sqrt(g.EI / g.rhoA)
    s = node_arclength(n_elements, scene.geometry.length, clamp)
    dl = float(s[1] - s[0])
    k = math.sqrt(shear_modulus_ratio * ALPHA_C)
    r = section_radius
    dt_s = r * r / (2.0 * c0 * k)
    dt_b = r * dl / (2.0 * c0)
    dt_t = dt_b / k
    return safety / math.sqrt(dt_s**-2 + dt_b**-2 + dt_t**-2)


def default_time_step(
    scene,
    n_elements: int,
    section_radius: float,
    shear_modulus_ratio: float = 1.0,
    safety: float = SAFETY,
    clamp: str = "staggered",
    interval: float | None = None,
) -> float:
    """The time step [s]: ``safety`` times the stability limit, shortened to divide ``interval``.

    ``interval`` (default: the scene's output interval) becomes a whole number of steps.
    """
    dt_max = stable_time_step(scene, n_elements, section_radius, shear_modulus_ratio, safety, clamp)
    interval = scene.output.interval if interval is None else interval
    return interval / math.ceil(interval / dt_max - 1e-9)


@contextlib.contextmanager
def _quiet_library_log():
    """Drop the library's root-logger warning about a small mass moment of inertia.

    The warning says the moment is "smaller than tolerance": it compares SI values of a
    millimetre-thin rod (~1e-12 kg m) with an absolute tolerance and is harmless here.
    """
    root = logging.getLogger()
    filt = logging.Filter("elastica-quiet")  # rejects every record not from that logger name
    root.addFilter(filt)
    try:
        yield
    finally:
        root.removeFilter(filt)


def _check_scene(scene):
    if scene.support.kind != "cantilever":
        raise NotImplementedError("the PyElastica peer handles cantilevers only")
    h = scene.thickness_at(np.linspace(0.0, scene.geometry.length, 11))
    if np.ptp(h) > 1e-12 * h.max():
        raise NotImplementedError("the PyElastica peer handles uniform sections only")
    if not scene.physics.inertia:
        raise NotImplementedError("the PyElastica peer is dynamic (physics.inertia = true)")


def node_arclength(n_elements: int, L: float, clamp: str = "staggered") -> np.ndarray:
    """Reference arclength of the nodes in m, measured from the clamp along the rod.

    clamp = "node": node 0 on the clamp (s = 0), dl = L / n. clamp = "staggered": element 0 is
    centred on the clamp, node 0 a half element outside it (s = -dl/2), dl = L / (n - 1/2).
    """
    if clamp == "node":
        return L * np.arange(n_elements + 1) / n_elements
    if clamp == "staggered":
        dl = L / (n_elements - 0.5)
        return dl * (np.arange(n_elements + 1) - 0.5)
    raise ValueError(f"clamp: {clamp!r} is not 'staggered' or 'node'")


def build(
    scene,
    n_elements: int,
    dt: float,
    section_radius: float = 2.5e-4,
    shear_modulus_ratio: float = 1.0,
    n_steps: int | None = None,
    clamp: str = "staggered",
):
    """Build the PyElastica simulator for ``scene``; returns (simulator, rod, stepper).

    n_steps: number of steps the load tables cover (default: the scene's duration / dt).
    clamp: where the clamp sits on the discrete rod (see ``node_arclength``).
    """
    require()
    _check_scene(scene)
    g, mat, ph = scene.groups(), scene.material, scene.physics
    prog = scene.program()
    if n_steps is None:
        n_steps = round(prog.duration / dt)
    t_mid = (np.arange(n_steps + 1) + 0.5) * dt
    omega, domega = prog.omega(t_mid), prog.domega(t_mid)
    rod = _rod(scene, n_elements, section_radius, shear_modulus_ratio, clamp)
    sim = Simulator()
    sim.append(rod)
    sim.constrain(rod).using(
        ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
    )
    damping = mat.damping if ph.damping else 0.0
    sim.add_forcing_to(rod).using(
        RotatingFrameForces,
        omega,
        domega,
        dt,
        damping / g.rhoA,
        centrifugal=ph.centrifugal,
        euler=ph.euler,
        coriolis=ph.coriolis,
    )
    sim.finalize()
    return sim, rod, ea.PositionVerlet()


def _rod(scene, n_elements: int, section_radius: float, shear_modulus_ratio: float, clamp: str):
    """The Cosserat rod in the scene's natural shape, stress-free.

    The natural shape at the nodes' reference arclength s from the clamp (gyrorod S = 1 - s/L);
    a node outside the clamp (s < 0) lies on the clamp's tangent, the line y = 0.
    """
    from fem.problem import natural_shape

    g, geo = scene.groups(), scene.geometry
    L, R = geo.length, geo.radius
    sec = section_parameters(g.EI, g.rhoA, section_radius)
    s = node_arclength(n_elements, L, clamp)
    X, Y, _ = natural_shape(scene.rod_problem().kappa0, np.minimum(1.0, 1.0 - s / L))
    position = np.zeros((3, n_elements + 1))
    position[0] = np.where(s < 0, R - s, R - L + L * X)
    position[1] = np.where(s < 0, 0.0, L * Y)
    tang = np.diff(position, axis=1)
    rest_lengths = np.linalg.norm(tang, axis=0)
    tang /= rest_lengths
    normal = np.array([0.0, 0.0, 1.0])
    directors = np.zeros((3, 3, n_elements))
    directors[0] = normal[:, None]
    directors[1] = np.cross(tang.T, normal).T
    directors[2] = tang
    with _quiet_library_log():
        rod = ea.CosseratRod.straight_rod(
            n_elements,
            start=position[:, 0].copy(),
            direction=np.array([-1.0, 0.0, 0.0]),
            normal=normal,
            base_length=float(np.sum(rest_lengths)),
            base_radius=section_radius,
            density=sec["density"],
            youngs_modulus=sec["youngs_modulus"],
            shear_modulus=shear_modulus_ratio * sec["youngs_modulus"],
            position=position,
            directors=directors,
        )
    rod.rest_kappa[:] = rod.kappa  # stress-free natural shape (zero when straight)
    return rod


def _midpoint_deflection(rod, s_nodes, L):
    """Ym = y(s = L/2) / L, linear along the reference arclength between nodes."""
    return float(np.interp(0.5 * L, s_nodes, rod.position_collection[1]) / L)


def run(
    scene,
    n_elements: int = 40,
    dt: float | None = None,
    section_radius: float = 5e-4,
    shear_modulus_ratio: float = 1.0,
    t_out=None,
    safety: float = SAFETY,
    clamp: str = "staggered",
):
    """Run ``scene`` in PyElastica; returns (t [s], Ym, wall_time [s], stats).

    t_out: output times in s (default ``runs.run.output_schedule(scene)``), multiples of dt.
    dt: the time step in s (default ``safety`` times ``stable_time_step``, rounded down so that
    the output interval is a whole number of steps).
    stats: steps, dt, the discretisation, the largest axial strain and |z| at the outputs, the
    final tip position (m) and the clamped element's axial force (``clamp_axial_force``, N,
    tension positive). Raises FloatingPointError if the explicit scheme blows up.
    """
    require()
    wall0 = time.perf_counter()
    if t_out is None:
        from runs.run import output_schedule

        t_out, _ = output_schedule(scene)
    t_out = np.asarray(t_out, float)
    if dt is None:
        interval = float(np.min(np.diff(t_out))) if t_out.size > 1 else float(t_out[-1])
        dt = default_time_step(
            scene, n_elements, section_radius, shear_modulus_ratio, safety, clamp, interval
        )
    steps_at = np.rint(t_out / dt).astype(np.int64)
    if np.max(np.abs(steps_at * dt - t_out)) > 1e-9 * max(1.0, t_out[-1]):
        raise ValueError(f"dt = {dt:g} s does not divide the output times")
    sim, rod, stepper = build(
        scene,
        n_elements,
        dt,
        section_radius,
        shear_modulus_ratio,
        n_steps=int(steps_at[-1]),
        clamp=clamp,
    )
    where = (n_elements, section_radius, clamp)
    ym, k, z_max, strain_max = _step(sim, rod, stepper, steps_at, dt, scene, where, t_out)
    wall = time.perf_counter() - wall0
    stats = {
        "steps": int(k),
        "dt": float(dt),
        "n_elements": int(n_elements),
        "section_radius": float(section_radius),
        "shear_modulus_ratio": float(shear_modulus_ratio),
        "clamp": clamp,
        "axial_strain_max": strain_max,
        "z_max": z_max,
        "tip_x": float(rod.position_collection[0, -1]),
        "tip_y": float(rod.position_collection[1, -1]),
        "clamp_axial_force": float(rod.internal_stress[2, 0]),
    }
    return t_out, ym, wall, stats


def _step(sim, rod, stepper, steps_at, dt: float, scene, where: tuple, t_out):
    """Step to every output; (Ym at the outputs, steps, max |z|, max axial strain).

    ``where``: (elements, section radius [m], clamp). Raises FloatingPointError where the
    explicit scheme blows up, RuntimeError where the rod left the plane.
    """
    L = scene.geometry.length
    n_elements, section_radius, clamp = where
    s_nodes = node_arclength(n_elements, L, clamp)
    ym = np.empty(t_out.size)
    z_max = strain_max = 0.0
    k, t = 0, np.float64(0.0)
    for j, target in enumerate(steps_at):
        while k < target:
            t = stepper.step(sim, t, dt)
            k += 1
        ym[j] = _midpoint_deflection(rod, s_nodes, L)
        z_max = max(z_max, float(np.max(np.abs(rod.position_collection[2]))))
        strain_max = max(strain_max, float(np.max(np.abs(rod.dilatation - 1.0))))
        # |Ym| <= 1/2 for any shape of an (almost) inextensible rod, and the axial strain is
        # O((r_c/L)^2): beyond either, the explicit scheme has blown up
        if not np.isfinite(ym[j]) or abs(ym[j]) > 0.51 or not strain_max < 0.05:
            raise FloatingPointError(
                f"PyElastica diverged at t = {t_out[j]:.4g} s "
                f"(dt = {dt:.3g} s, n = {n_elements}, r_c = "
                f"{section_radius:g} m)"
            )
    if z_max > 1e-12 * L:
        raise RuntimeError(f"the rod left the plane z = 0 (max |z| = {z_max:.3g} m)")
    return ym, k, z_max, strain_max


def warm_up():
    """Compile numba kernels (PyElastica's and ours) with a few steps of a tiny rod."""
    require()
    from runs.verification.reference import case_scene

    scene = case_scene("straight_alpha10")
    sim, _, stepper = build(scene, 4, 1e-6, n_steps=10)
    t = np.float64(0.0)
    for _ in range(3):
        t = stepper.step(sim, t, 1e-6)


def main(argv=None) -> int:
    """Run the benchmark case (or ``--scene``) and print the error against the reference.

    python -m runs.studies.pyelastica_peer [--elements 40] [--radius 5e-4 ...] [--safety 0.8]
        [--shear-ratio 1] [--clamp staggered|node] [--scene FILE.toml --json]

    With ``--scene`` the peer runs that scene file instead (one ``--elements`` and one
    ``--radius``); ``--json`` prints its time series and statistics as JSON.
    """
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.pyelastica_peer",
        description="PyElastica on the benchmark cantilever",
    )
    ap.add_argument("--elements", type=int, action="append")
    ap.add_argument("--radius", type=float, action="append", help="section radius r_c in m")
    ap.add_argument("--safety", type=float, default=SAFETY)
    ap.add_argument("--shear-ratio", type=float, default=1.0)
    ap.add_argument("--clamp", choices=("staggered", "node"), default="staggered")
    ap.add_argument("--scene", help="a scene file to run instead of the benchmark case")
    ap.add_argument("--json", action="store_true", help="print {t, Ym, stats} as JSON")
    args = ap.parse_args(argv)
    require()
    warm_up()
    if args.scene:
        return _scene_file(args)
    from postprocess.work_precision import max_error
    from runs.studies.work_precision import reference
    from runs.studies.work_precision import scene as case

    t_ref, ym_ref = reference("mol")
    scene = case([])
    for n in args.elements or [40]:
        for r in args.radius or [5e-4]:
            t, ym, wall, st = _run(scene, n, r, args)
            print(
                f"n={n} r_c={r:g} m dt={st['dt']:.3g} s steps={st['steps']} "
                f"error={max_error(t, ym, t_ref, ym_ref):.3e} wall={wall:.1f} s "
                f"max strain={st['axial_strain_max']:.2e}",
                flush=True,
            )
    return 0


def _run(scene, n: int, r: float, args):
    """:func:`run` at ``n`` elements and section radius ``r`` with the command line's settings."""
    return run(
        scene,
        n,
        section_radius=r,
        safety=args.safety,
        shear_modulus_ratio=args.shear_ratio,
        clamp=args.clamp,
    )


def _scene_file(args) -> int:
    """The peer on a scene file at one discretisation; its series as JSON or one line."""
    import json

    from runs.scene import load_scene

    scene = load_scene(args.scene)
    (n,), (r,) = args.elements or [40], args.radius or [5e-4]
    t, ym, wall, st = _run(scene, n, r, args)
    if args.json:
        print(json.dumps({"t": t.tolist(), "Ym": ym.tolist(), "stats": st}))
    else:
        print(f"n={n} r_c={r:g} m max |Ym| = {np.max(np.abs(ym)):.4g} wall={wall:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
