"""Stiff and extreme cases: C up to 1e4, E up to 1e2, Upsilon = 0 and 1e3, delta = 5, N from 8 to
4000, Delta t from 1e-5 to 10 t*, chi = 0.3, snap-through at very high alpha, a sudden start.

Each case either converges (to an analytic value, to the other solver, or under refinement at a
stated rate) or stops with a clear error (SolverError naming the step or time and the residual or
reason; SceneError naming the field, value and range), and every row a run writes is finite.
Scenes are shipped scenes plus overrides; the target dimensionless groups are reached through
``Scene.groups()`` (``tests/support/extreme_cases.py``). Numbers in comments were measured on the
2-core development machine; the asserted bounds leave a margin.

Violent cases (sudden C = 1e4, the E = 100 whip, the arch after a snap at E = 1036) are chaotic
in the long run: results there differ between step sizes by O(1), so what is asserted is the
convergence over a window before the chaos, and for the long run "completes with finite rows or
stops with a clear error, without hanging".
"""

from __future__ import annotations

import time

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

from fem.mol import MAX_ELEMENTS, MoLSolver, arch_thrust_exact
from fem.problem import SolverError
from postprocess.metrics import snap_time
from runs.run import make_solver, run_scene
from runs.scene import SceneError
from tests.support.extreme_cases import (
    assert_all_finite,
    assert_state_finite,
    base_scene,
    damping_for,
    energy,
    orders,
    ratios,
    run_converges_or_fails_clearly,
    t_star,
    with_c_ramp,
    with_omega_bump,
)

TS = t_star()  # t* of the straight cantilever, 0.0950 s
DETAIL = ["output.interval=0.01", "output.frame_interval=0.01"]


def dyn(scene, solver="fe"):
    return run_scene(scene, solver=solver, quiet=True)


def max_diff(a, b, key="Ym", mask=None):
    d = np.abs(np.asarray(a[key]) - np.asarray(b[key]))
    return float(np.max(d if mask is None else d[mask]))


# ============================================================================ C up to 1e4
# kappa0 = 1.5 1/m (kappa0_hat = 0.06) picks the branch. At C = 1e4 the cantilever is folded over
# at the clamp and points outward (tip at x = 0.389 m > R = 0.35 m) under a tension of ~1e4: the
# fold is a boundary layer of width ~ C^(-1/2) = 0.01 L, so the meshes below go to 256 elements.


def c_big(N, extra=()):
    sc = base_scene(
        overrides=[
            "geometry.natural_curvature=1.5",
            f"discretization.elements={N}",
            *DETAIL,
            *extra,
        ]
    )
    return sc


def test_c_1e4_equilibrium_converges_fe_and_mol():
    """Quasi-static ramp to C = 1e4 (through E up to 277 on the way): the FE equilibrium
    converges under mesh refinement (1024 and 4000 elements, not run here: Ym = -0.0207506)
    and the MoL approaches it at second order."""
    fe = {}
    for N in (64, 128, 256):
        res = dyn(with_c_ramp(c_big(N, ["physics.inertia=false"]), 1e4, 2.0, 6.0))
        assert_all_finite(res.columns)
        assert res.columns["C"][-1] == pytest.approx(1e4, rel=1e-9)
        fe[N] = res.columns
    Ym = np.array([fe[N]["Ym"][-1] for N in (64, 128, 256)])
    tip = np.array([fe[N]["tip_y"][-1] for N in (64, 128, 256)])
    assert fe[256]["tip_x"][-1] > 0.38  # folded over: the tip is outward of the clamp (0.35 m)
    # measured Ym -0.0208113, -0.0207580, -0.0207510 and tip_y -8.838e-4, -8.816e-4, -8.813e-4
    # m: differences shrink 7.6x and 7x
    assert ratios(np.abs(np.diff(Ym)))[0] > 4.0
    assert ratios(np.abs(np.diff(tip)))[0] > 4.0
    # MoL N = 100, 200: Ym -0.018551, -0.020283; error vs FE 2.2e-3 -> 4.7e-4
    err = []
    for N in (100, 200):
        res = dyn(with_c_ramp(c_big(N, ["physics.inertia=false"]), 1e4, 2.0, 6.0), "mol")
        assert_all_finite(res.columns)
        err.append(abs(res.columns["Ym"][-1] - Ym[-1]))
    assert err[1] < 1e-3 and err[0] / err[1] > 2.5, err


def test_c_1e4_slow_damped_ramp_reaches_the_equilibrium():
    """Dynamic ramp to C = 1e4 over 20 t* with Upsilon = 10: the run is finite throughout and
    ends in the quasi-static equilibrium of the same mesh (measured: equal to 4e-14), after
    swinging through |Ym| = 0.42 on the way."""
    eta = damping_for(10.0)
    over = [f"material.damping={eta}", f"discretization.time_step={0.01 * TS}"]
    res = dyn(with_c_ramp(c_big(32, over), 1e4, 20.0, 25.0))
    assert_all_finite(res.columns)
    qs = dyn(with_c_ramp(c_big(32, ["physics.inertia=false"]), 1e4, 2.0, 6.0))
    assert res.columns["Ym"][-1] == pytest.approx(qs.columns["Ym"][-1], abs=1e-5)
    assert res.columns["tip_x"][-1] == pytest.approx(qs.columns["tip_x"][-1], abs=1e-7)
    assert np.abs(res.columns["Ym"]).max() < 1.0


def test_c_1e4_sudden_start_completes_or_fails_clearly(tmp_path):
    """Omega switched on at t = 0 at C = 1e4: the compressed rod is violently unstable (growth
    rates up to ~C/2 = 5e3 per t*), so mesh-scale modes blow up from round-off within ~0.02 t*.
    The FE solver stops there (measured: SNES diverges at T = 0.017 for every step tried) with
    a clear SolverError; every row written before is finite."""
    W = base_scene().groups().omega_for_centrifugal_number(1e4)
    sc = c_big(
        16,
        [
            "loading.kind='constant'",
            f"loading.omega={W}",
            f"loading.duration={0.2 * TS}",
            f"discretization.time_step={1e-4 * TS}",
            f"output.interval={0.005 * TS}",
            f"output.frame_interval={0.005 * TS}",
        ],
    )
    cols, summary, err = run_converges_or_fails_clearly(sc, "fe", tmp_path, wall_limit=60.0)
    assert summary["groups"]["C"] == pytest.approx(1e4, rel=1e-9)


# ============================================================================ E up to 1e2
# The straight cantilever's protocol with Omega 5 -> 15 rad/s at alpha = 1267 rad/s^2 (E = 100
# for 0.13 t*), pre-load shortened (preload_alpha 50, hold 0.2 s, jerk intervals 5 ms).


def e100(N, dt, final_hold, extra=()):
    al = 100.0 / base_scene().groups().centrifugal_per_omega2
    return base_scene(
        overrides=[
            f"loading.alpha={al}",
            "loading.jerk_time=0.005",
            "loading.preload_alpha=50",
            "loading.hold_time=0.2",
            f"loading.final_hold={final_hold}",
            f"discretization.elements={N}",
            f"discretization.time_step={dt}",
            "output.interval=0.005",
            "output.frame_interval=0.005",
            "discretization.rtol=1e-7",
            "discretization.atol=1e-9",
            *extra,
        ]
    )


def test_e_100_converges_in_time_through_the_impulse():
    """Through the E = 100 ramp and 0.3 t* after it (T <= 3.66): FE Ym converges at about
    second order in Delta t (successive max differences 1.2e-2, 3.3e-3) and in space."""
    runs = [dyn(e100(16, dt, 0.03)).columns for dt in (1e-3, 5e-4, 2.5e-4)]
    for c in runs:
        assert_all_finite(c)
        assert c["E"].max() == pytest.approx(100.0, rel=1e-9)
        assert np.abs(c["Ym"]).max() > 0.3  # a large swing
    d = [max_diff(a, b) for a, b in zip(runs, runs[1:], strict=False)]
    assert ratios(d)[0] > 3.0, d
    finer = dyn(e100(32, 2.5e-4, 0.03)).columns
    assert max_diff(finer, runs[-1]) < 2e-4  # measured 3.7e-5


def test_e_100_long_run_completes_or_fails_clearly(tmp_path):
    """After the impulse the rod whips chaotically (theta up to 4 rad, |N| spikes of 300); with
    the default rho_inf = 0.8 and Delta t = 1 ms the FE solver stops at T ~ 4.05 (SNES,
    DIVERGED_MAX_IT) with a clear error; rho_inf = 0.5 completes. Rows are finite either way."""
    for rho in (0.8, 0.5):
        out = tmp_path / f"rho{rho}"
        cols, _, err = run_converges_or_fails_clearly(
            e100(16, 1e-3, 0.5, [f"discretization.rho_inf={rho}"]), "fe", out, wall_limit=60.0
        )
        assert cols["t"][-1] > 0.33  # at least through the impulse


@pytest.mark.slow
def test_e_100_fe_agrees_with_mol():
    """Same window, MoL N = 16, 32 vs FE 16 elements, 0.25 ms (measured max |dYm| 7.8e-3 and
    2.5e-3: the MoL converges to the FE solution, whose own error is ~1e-3). 12 s."""
    fe = dyn(e100(16, 2.5e-4, 0.03)).columns
    err = []
    for N in (16, 32):
        m = dyn(e100(N, 1e-3, 0.03), "mol").columns
        assert_all_finite(m)
        err.append(max_diff(m, fe))
    assert err[1] < 5e-3 and err[0] / err[1] > 2.5, err


# ============================================================================ Upsilon = 0
# A non-rotating, undamped rod: Omega = W sin^2(pi t / tau) for t < tau, then 0. After tau the rod
# vibrates freely in an inertial frame and its energy 1/2 int |v|^2 + 1/2 int theta'^2 is
# conserved by the semi-discrete FE system (exactly, see extreme_cases.energy).


def free_vibration(rho, dt, omega_peak=1.0, width=1.0, end=11.0, N=8):
    sc = base_scene(
        overrides=[
            "material.damping=0.0",
            f"discretization.elements={N}",
            f"discretization.time_step={dt * TS}",
            f"discretization.rho_inf={rho}",
        ]
    )
    assert sc.groups().damping_number == 0.0
    return with_omega_bump(sc, omega_peak, width, end)


def energy_history(scene, every):
    s = make_solver(scene, "fe")
    end = scene.program().duration / TS
    T = np.arange(0.0, end + 1e-9, every)
    H = []
    for _, _, st in s.solve(T):
        assert_state_finite(st)
        H.append(sum(energy(st)))
    return T, np.array(H)


def relative_drift(T, H, T0):
    i0 = int(np.searchsorted(T, T0 - 1e-9))
    return (H[i0:] - H[i0]) / H[i0]


def test_undamped_energy_error_is_second_order():
    """rho_inf = 0.8, Delta t = 0.04, 0.02, 0.01 t*, ten t* of free vibration after the bump
    (Ym up to 0.16): max |H - H(tau)| / H(tau) = 1.6e-3, 4.9e-4, 1.3e-4 (ratios 3.3, 3.7). The
    error oscillates with the motion; no dissipation is visible at these resolved frequencies."""
    drift = []
    for dt in (0.04, 0.02, 0.01):
        T, H = energy_history(free_vibration(0.8, dt), 0.25)
        assert H[-1] > 0.3  # the bump put energy in
        drift.append(np.abs(relative_drift(T, H, 1.0)).max())
    assert np.all(ratios(drift) > 3.0), drift
    assert drift[-1] < 3e-4


def test_rho_08_dissipates_at_third_order_in_the_step():
    """Coarse steps (Delta t = 0.5, 0.25, 0.125 t*, omega_1 Delta t up to 1.8) and a small
    amplitude: with rho_inf = 0.8 the energy never exceeds its value at the end of the bump and
    falls, by 77 %, 9.2 %, 1.2 % over 28 t* (ratios 8.4, 7.5: the O((omega h)^3) numerical
    damping of generalized-alpha). (Step to step it is not monotone at these steps: rises of
    up to 4 % at 0.5 t*.)"""
    loss = []
    for dt in (0.5, 0.25, 0.125):
        T, H = energy_history(free_vibration(0.8, dt, omega_peak=0.3, width=2.0, end=30.0), 0.5)
        rel = relative_drift(T, H, 2.0)
        q = rel.size // 4
        assert rel.max() <= 1e-3 and rel[-q:].mean() < rel[:q].mean() < 0.0, rel
        loss.append(-rel[-1])
    assert loss[0] > 0.3
    assert np.all(ratios(loss) > 5.0), loss


def with_integrator(scene, integrator):
    """The scene with another ``discretization.integrator``."""
    from dataclasses import replace

    return replace(scene, discretization=replace(scene.discretization, integrator=integrator))


def test_undamped_energy_is_conserved_with_rho_1():
    """Generalized-alpha itself at rho_inf = 1 (its one-leg form: the midpoint rule, the
    constraint at t_{n+1}, the velocity projected onto the constraint's tangent after each step)
    keeps the energy of the free vibration to at least second order in Delta t: over the 10 t*
    after the spin 5.1e-4, 8.2e-5, 1.2e-5 at 0.04, 0.02, 0.01 t* (ratios 6.2, 6.9: the
    projection's small loss dominates the midpoint rule's oscillation), over 60 t* 3.7e-3,
    5.3e-4, 6.7e-5, a net loss, never a gain. 'midpoint' is the same scheme."""
    drift = []
    for dt in (0.04, 0.02, 0.01):
        T, H = energy_history(free_vibration(1.0, dt), 0.25)
        assert H[-1] > 0.3
        drift.append(np.abs(relative_drift(T, H, 1.0)).max())
    assert np.all(ratios(drift) > 3.0), drift
    assert drift[-1] < 1.5e-5
    long = []
    for dt in (0.02, 0.01):
        T, H = energy_history(free_vibration(1.0, dt, end=60.0), 0.5)
        r = relative_drift(T, H, 1.0)
        assert r[-1] < 0.0, "the projection gave energy to the rod"
        long.append(np.abs(r).max())
    assert long[0] / long[1] > 5.0 and long[1] < 1.5e-4, long
    T2, H2 = energy_history(with_integrator(free_vibration(1.0, 0.01, end=60.0), "midpoint"), 0.5)
    np.testing.assert_allclose(H2, H, rtol=1e-10)


def test_the_endpoint_placement_fails_undamped_at_rho_1():
    """The contrast: with every equation at t_{n+1} (gyrorod 0.1's generalized-alpha), rho_inf
    = 1 and Upsilon = 0, the contact force alternates from step to step with growing amplitude
    and SNES diverges (T = 6.8 at Delta t = 0.04 t*): the trapezoidal-like placement has no
    energy bound on this nonlinear constrained system."""
    scene = with_integrator(free_vibration(1.0, 0.04), "generalized-alpha-endpoint")
    with pytest.raises(SolverError):
        energy_history(scene, 0.25)


def test_midpoint_rule_matches_the_mol_reference_on_the_protocol(reference_dir):
    """Damped, rotating, buckling: the midpoint rule (generalized-alpha at rho_inf = 1) against
    the stored MoL reference of the alpha = 10 protocol (16 elements): 9.4e-4 at 6 ms, 2.5e-4
    at 3 ms (second order)."""
    from postprocess.work_precision import max_error
    from runs.run import solve_columns
    from runs.verification.reference import case_scene, read_reference

    ref, _ = read_reference("straight_alpha10", reference_dir)
    err = []
    for dt in (6e-3, 3e-3):
        sc = case_scene(
            "straight_alpha10",
            [
                "output.interval=0.01",
                "output.frame_interval=0.01",
                "discretization.elements=16",
                f"discretization.time_step={dt}",
                "discretization.adaptive=false",
                "discretization.integrator='midpoint'",
            ],
        )
        c = solve_columns(sc, "fe")
        err.append(max_error(c["t"], c["Ym"], ref["t"], ref["Ym"]))
    assert err[0] < 1.5e-3 and err[0] / err[1] > 3.0, err


def test_rho_1_small_amplitude_conserves_energy():
    """At a small amplitude (Ym ~ 0.05) rho_inf = 1 conserves the energy to second order over
    5 t* of free vibration."""
    drift = []
    for dt in (0.04, 0.02, 0.01):
        T, H = energy_history(free_vibration(1.0, dt, omega_peak=0.3, end=6.0), 0.25)
        drift.append(np.abs(relative_drift(T, H, 1.0)).max())
    assert np.all(ratios(drift) > 3.0), drift
    assert drift[-1] < 2e-5


# ============================================================ Upsilon = 1e3, Delta t up to 10 t*
# Overdamped (eta = 228 Pa s): the first mode relaxes over Upsilon / 12.4 = 81 t*, so a step of
# 10 t* resolves the motion. C ramps to 6 (below C*) over 40 t*, held to 200 t*.


def overdamped(N, dt_ts):
    sc = base_scene(
        overrides=[
            "geometry.natural_curvature=1.5",
            f"material.damping={damping_for(1000.0)}",
            f"discretization.elements={N}",
            f"discretization.time_step={dt_ts * TS}",
            f"output.interval={10 * TS}",
            f"output.frame_interval={10 * TS}",
            "discretization.rtol=1e-8",
            "discretization.atol=1e-10",
        ]
    )
    assert sc.groups().damping_number == pytest.approx(1000.0, rel=1e-12)
    return with_c_ramp(sc, 6.0, 40.0, 200.0)


def test_overdamped_large_steps_converge_at_second_order():
    """Delta t = 10, 5, 2.5, 1.25 t* (20 to 160 steps) against 0.2 t*: max |dYm| 1.4e-4, 3.5e-5,
    8.5e-6, 2.1e-6 (orders 2.06, 2.02, 2.01); the fine FE run agrees with the MoL (N = 64) to
    8e-7."""
    ref = dyn(overdamped(16, 0.2)).columns
    assert ref["Ym"][-1] > 0.015  # the curved beam deflects under C = 6
    err = []
    for dt in (10.0, 5.0, 2.5, 1.25):
        c = dyn(overdamped(16, dt)).columns
        assert_all_finite(c)
        err.append(max_diff(c, ref))
    assert np.all(orders(err) > 1.8), err
    assert err[0] < 1e-3
    mol = dyn(overdamped(64, 1.0), "mol").columns
    assert_all_finite(mol)
    assert max_diff(mol, ref) < 1e-5


# ============================================================================ delta = 5
# R = L / 5 = 8 mm: the inner 80 % of the beam lies across the rotation axis.


def delta5(N, extra=()):
    return base_scene(
        overrides=["geometry.radius=0.008", f"discretization.elements={N}", *DETAIL, *extra]
    )


def test_delta_5_post_buckling_matches_weakly_nonlinear_theory():
    """Quasi-static ramp to C = C*(5) + dC with kappa0_hat = 1e-6 (32 elements): the tip angle
    against the root of c3 a^3 - c2 (C - C*) a + kappa0 = 0 (shooting, fem.weakly_nonlinear):
    relative deviation 1.1e-2, 5.5e-3, 2.8e-3 for dC = 0.4, 0.2, 0.1, i.e. O(a^2) = O(dC)."""
    from fem.weakly_nonlinear import amplitude_roots, weakly_nonlinear_constants

    K = weakly_nonlinear_constants(5.0)
    assert K["C_star"] == pytest.approx(15.1172172, rel=1e-7)
    k0 = 1e-6
    dev = []
    for dC in (0.4, 0.2, 0.1):
        sc = delta5(32, [f"geometry.natural_curvature={k0 / 0.04}", "physics.inertia=false"])
        assert sc.groups().delta == pytest.approx(5.0)
        sc = with_c_ramp(sc, K["C_star"] + dC, 10.0, 10.0)
        st = [s for _, _, s in make_solver(sc, "fe").solve(np.linspace(0.0, 10.0, 41))][-1]
        assert_state_finite(st)
        a = amplitude_roots(K, K["C_star"] + dC, kappa0=k0)
        a = a[np.argmax(np.abs(a))]
        dev.append(1.0 - st.theta[0] / a)
    dev = np.array(dev)
    assert np.all(dev > 0) and dev[0] < 0.02, dev
    assert np.all((ratios(dev) > 1.6) & (ratios(dev) < 2.6)), dev


@pytest.mark.slow
def test_delta_5_dynamics_fe_agrees_with_mol():
    """Dynamic ramp to C = 20 over 20 t*, 10 t* hold (Coriolis 2 w with w = 10): FE 16 and 32
    elements agree to 1.5e-5 over the run; MoL N = 32, 64 approach them at second order (max
    |dYm| 6.7e-3, 1.7e-3) and their Richardson extrapolation is within 2.3e-4 of the FE over the
    whole run. 12 s."""
    ts5 = delta5(16).groups().t_star

    def sc(N, dt=0.01):
        return with_c_ramp(
            delta5(
                N,
                [
                    "geometry.natural_curvature=1.5",
                    f"discretization.time_step={dt * ts5}",
                    f"output.interval={0.5 * ts5}",
                    f"output.frame_interval={0.5 * ts5}",
                    "discretization.rtol=1e-8",
                    "discretization.atol=1e-10",
                ],
            ),
            20.0,
            20.0,
            30.0,
        )

    fe16, fe32 = dyn(sc(16)).columns, dyn(sc(32)).columns
    assert abs(fe16["Ym"][-1] - fe32["Ym"][-1]) < 1e-4
    assert fe32["Ym"][-1] > 0.3  # buckled (toward +y here)
    m32, m64 = dyn(sc(32), "mol").columns, dyn(sc(64), "mol").columns
    rich = {"Ym": m64["Ym"] + (m64["Ym"] - m32["Ym"]) / 3.0}
    assert max_diff(m64, fe32) < 0.5 * max_diff(m32, fe32)
    assert max_diff(rich, fe32) < 5e-4


# ============================================================================ N from 8 to 4000


def n_case(N):
    sc = base_scene(
        overrides=[
            "geometry.natural_curvature=3.0",
            f"discretization.elements={N}",
            f"discretization.time_step={0.05 * TS}",
            f"output.interval={0.1 * TS}",
            f"output.frame_interval={0.1 * TS}",
        ]
    )
    return with_c_ramp(sc, 12.0, 1.0, 1.0)


def test_mesh_from_8_to_4000_elements_fe():
    """20 steps of a buckling ramp (kappa0_hat = 0.12, C -> 12 over 1 t*) at 8, 16, 32 and 4000
    P2 elements (40k unknowns, 1.4 s): against N = 4000 the errors in Ym and the tip fall at
    order ~4 (Ym 1.7e-5, 1.2e-6, 8.1e-8) and in the clamp force at order >= 2."""
    st = {}
    for N in (8, 16, 32, 4000):
        s = make_solver(n_case(N), "fe")
        states = [x for _, _, x in s.solve(np.linspace(0.0, 1.0, 11))]
        for x in states:
            assert_state_finite(x)
        assert s.stats["snes_failures"] == 0
        st[N] = states[-1]
    ref = st[4000]
    assert ref.S.size == 8001 and abs(ref.midpoint_deflection()) > 0.3
    e_ym = [abs(st[N].midpoint_deflection() - ref.midpoint_deflection()) for N in (8, 16, 32)]
    e_tip = [np.hypot(st[N].X[0] - ref.X[0], st[N].Y[0] - ref.Y[0]) for N in (8, 16, 32)]
    e_N = [abs(st[N].NX[-1] - ref.NX[-1]) for N in (8, 16, 32)]
    assert np.all(orders(e_ym) > 3.5), e_ym
    assert np.all(orders(e_tip) > 3.5), e_tip
    assert np.all(orders(e_N) > 1.8), e_N


def test_mol_refuses_huge_meshes_before_allocating():
    """The MoL's matrices are dense (~2.6 GB and ~3 s per right-hand side at N = 4000): it says
    so at once instead of swapping for hours; the scene validation says it for solver.kind =
    'mol'. N = 8 (the smallest of the range here) runs."""
    problem = n_case(8).rod_problem()
    t0 = time.perf_counter()
    with pytest.raises(SolverError, match=r"elements = 4000.*allowed \[3, 2000\].*GB"):
        MoLSolver(problem, elements=4000)
    with pytest.raises(SceneError, match="use solver.kind = 'fe' for fine meshes"):
        run_scene(n_case(4000), solver="mol", quiet=True)  # checked before the run
    assert time.perf_counter() - t0 < 2.0
    with pytest.raises(
        SceneError,
        match=r"discretization.elements: 4000 is out of range for "
        r"solver.kind = 'mol'; allowed \[3, 2000\]",
    ):
        base_scene(overrides=["solver.kind='mol'", "discretization.elements=4000"])
    with pytest.raises(SceneError, match=r"discretization.elements: 2 is out of range"):
        base_scene(overrides=["solver.kind='mol'", "discretization.elements=2"])
    base_scene(overrides=["solver.kind='mol'", f"discretization.elements={MAX_ELEMENTS}"])
    res = dyn(n_case(8), "mol")
    assert_all_finite(res.columns)
    assert abs(res.columns["Ym"][-1]) > 0.3


# ============================================================================ Delta t = 1e-5 t*


def test_tiny_steps_1e_5_t_star():
    """A sudden start (constant Omega, C = 5, consistent initial accelerations) on a curved beam,
    0.01 t* at Delta t = 1e-3, 1e-4, 1e-5 t* (10 to 1000 steps): one Newton iteration per
    step, no failure, positions converge (successive max differences 1.6e-7, 3.3e-9)."""
    W = base_scene().groups().omega_for_centrifugal_number(5.0)
    states = []
    for dt in (1e-3, 1e-4, 1e-5):
        sc = base_scene(
            overrides=[
                "geometry.natural_curvature=3.0",
                "discretization.elements=8",
                f"discretization.time_step={dt * TS}",
                "loading.kind='constant'",
                f"loading.omega={W}",
                f"loading.duration={0.01 * TS}",
                f"output.interval={0.002 * TS}",
                f"output.frame_interval={0.002 * TS}",
            ]
        )
        s = make_solver(sc, "fe")
        out = [x for _, _, x in s.solve(np.linspace(0.0, 0.01, 6))]
        for x in out:
            assert_state_finite(x)
        st = s.stats
        assert st["snes_failures"] == 0 and st["step_halvings"] == 0
        assert st["newton_iterations"] <= 2.2 * st["steps"]
        assert out[-1].Y[0] - out[0].Y[0] > 2e-5  # it moved (by a0 T^2 / 2)
        states.append(out[-1])
    d = [
        max(np.abs(a.X - b.X).max(), np.abs(a.Y - b.Y).max())
        for a, b in zip(states, states[1:], strict=False)
    ]
    assert d[0] < 1e-6 and ratios(d)[0] > 20.0, d


# ============================================================================ chi up to 0.3


@pytest.mark.parametrize("chi", [0.1, 0.3])
def test_deep_arch_rest_thrust_converges_to_the_exact_elastica(chi):
    """Pre-buckled arch at chi = 0.3 (Ym = 0.314): thrust against the exact elastica
    (fem.mol.arch_thrust_exact, -46.612 at chi = 0.3). FE 4, 8, 16 P2 elements: errors 0.19,
    2.6e-2, 1.7e-3 (order 3.9 at the finest); MoL N = 25, 50, 100: order 2.00."""
    P = arch_thrust_exact(chi)
    fe, mol = [], []
    for N in (4, 8, 16):
        st = make_solver(
            base_scene("arch", [f"support.end_shortening={chi}", f"discretization.elements={N}"]),
            "fe",
        ).rest_state()
        assert_state_finite(st)
        assert np.ptp(st.NX) < 1e-10  # no load: N_X uniform
        fe.append(abs(np.mean(st.NX) - P))
    for N in (25, 50, 100):
        st = MoLSolver(
            base_scene("arch", [f"support.end_shortening={chi}"]).rod_problem(), elements=N
        ).rest_state()
        mol.append(abs(st.extra["P"] - P))
    assert orders(fe)[-1] > 3.5 and fe[-1] < 3e-3, fe
    assert np.all(np.abs(orders(mol) - 2.0) < 0.1), mol


def deep_arch(N, dt, solver_tol=(), extra=()):
    return base_scene(
        "arch",
        overrides=[
            "support.end_shortening=0.3",
            "loading.hold_time=0.3",
            "loading.final_hold=0.3",
            f"discretization.elements={N}",
            f"discretization.time_step={dt}",
            "discretization.adaptive=false",
            "output.interval=0.005",
            "output.frame_interval=0.005",
            *solver_tol,
            *extra,
        ],
    )


@pytest.mark.slow
def test_deep_arch_dynamics_fe_converges_and_agrees_with_mol():
    """chi = 0.3 under the arch protocol (alpha = 20, E = 52; no snap): FE 16 elements at 1 ms
    and 0.5 ms differ by 9e-5, 16 vs 32 elements by 1e-4; the MoL N = 24, 48 approaches the
    FE (4.9e-3, 1.2e-3) and its Richardson value is within 8.5e-5. 17 s."""
    tol = ["discretization.rtol=1e-7", "discretization.atol=1e-9"]
    f1, f2 = dyn(deep_arch(16, 1e-3)).columns, dyn(deep_arch(16, 5e-4)).columns
    f3 = dyn(deep_arch(32, 5e-4)).columns
    for c in (f1, f2, f3):
        assert_all_finite(c)
        assert np.all(c["Ym"] > 0.1)  # never snaps
    assert max_diff(f1, f2) < 3e-4 and max_diff(f2, f3) < 3e-4
    m24, m48 = (
        dyn(deep_arch(24, 1e-3, tol), "mol").columns,
        dyn(deep_arch(48, 1e-3, tol), "mol").columns,
    )
    assert max_diff(m48, f3) < 0.4 * max_diff(m24, f3)
    rich = {"Ym": m48["Ym"] + (m48["Ym"] - m24["Ym"]) / 3.0}
    assert max_diff(rich, f3) < 3e-4


# ============================================================ snap-through at very high alpha
# The arch (chi = 0.05) spun from rest straight to 12 rad/s at alpha = 400 rad/s^2 (E = 1036,
# 20x the paper's), jerk intervals 10 ms: it snaps (Ym changes sign) at t = 0.016 s.


def fast_snap(N, dt, final_hold=0.01, extra=()):
    # fixed steps at rho_inf = 0.5, as measured (the arch scene itself is adaptive now)
    return base_scene(
        "arch",
        overrides=[
            "discretization.adaptive=false",
            "discretization.rho_inf=0.5",
            "loading.omega_0=0",
            "loading.alpha=400",
            "loading.jerk_time=0.01",
            f"loading.final_hold={final_hold}",
            f"discretization.elements={N}",
            f"discretization.time_step={dt}",
            "output.interval=0.001",
            "output.frame_interval=0.001",
            "discretization.rtol=1e-7",
            "discretization.atol=1e-9",
            *extra,
        ],
    )


def test_snap_at_very_high_alpha_converges_through_the_snap():
    """FE 32 elements, rho_inf = 0.5, Delta t = 0.2, 0.1, 0.05 ms, to t = 0.05 s: every run
    snaps at the same time (0.016 s on the 1 ms output grid), and Ym converges through the
    snap (successive max differences 2.3e-2, 5.7e-3)."""
    runs = []
    for dt in (2e-4, 1e-4, 5e-5):
        c = dyn(fast_snap(32, dt)).columns
        assert_all_finite(c)
        assert c["E"].max() == pytest.approx(
            400 * base_scene("arch").groups().centrifugal_per_omega2, rel=1e-9
        )
        runs.append(c)
    snaps = [snap_time(c["t"], c["Ym"]) for c in runs]
    assert snaps[0] is not None and 0.015 < snaps[0] < 0.03
    assert max(snaps) - min(snaps) <= 0.0011, snaps
    d = [max_diff(a, b) for a, b in zip(runs, runs[1:], strict=False)]
    assert ratios(d)[0] > 2.5 and d[-1] < 1e-2, d


def test_snap_at_very_high_alpha_default_step_completes_or_fails_clearly(tmp_path):
    """With the scene's Delta t = 0.5 ms and a 0.1 s hold after the ramp: measured, SNES
    diverges at step 38 (T = 0.031 t*, mid-snap) and the FE stops with a clear SolverError."""
    run_converges_or_fails_clearly(fast_snap(32, 5e-4, 0.1), "fe", tmp_path, wall_limit=60.0)


def test_snap_at_very_high_alpha_fe_agrees_with_mol():
    """MoL N = 32 snaps at the same time as the FE (32 elements, 0.05 ms; 0.016 s) and agrees
    with it to 6.7e-4 before the snap and 9.6e-3 through it (t <= 0.04 s: the MoL's spatial
    error at N = 32). 6 s."""
    fe = dyn(fast_snap(32, 5e-5)).columns
    mol = dyn(fast_snap(32, 1e-3), "mol").columns
    assert_all_finite(mol)
    assert abs(snap_time(fe["t"], fe["Ym"]) - snap_time(mol["t"], mol["Ym"])) <= 0.0011
    assert max_diff(fe, mol, mask=fe["t"] <= 0.015) < 2e-3
    assert max_diff(fe, mol, mask=fe["t"] <= 0.04) < 1.5e-2


# ============================================================ sudden start (no jerk interval)


def sudden(dt, N=16, extra=()):
    return base_scene(
        overrides=[
            "loading.jerk_time=0",
            "loading.alpha=10",
            "loading.hold_time=0.5",
            f"discretization.elements={N}",
            f"discretization.time_step={dt}",
            *DETAIL,
            *extra,
        ]
    )


def test_sudden_start_converges_at_reduced_order():
    """The protocol with jerk_time = 0 (dOmega/dt jumps at the four ramp corners): FE Ym over
    the 2.5 s run converges in Delta t, but only at first order (successive max differences
    2.2e-3, 7.2e-4, 3.5e-4 for 4, 2, 1, 0.5 ms, ratios 3.1 then 2.0; with the smoothed
    protocol it is second order): the jumps excite every mesh mode, which rho_inf = 0.8 damps
    at a step-dependent rate."""
    runs = [dyn(sudden(dt)).columns for dt in (2e-3, 1e-3, 5e-4)]
    for c in runs:
        assert_all_finite(c)
        assert c["Ym"][-1] < -0.3  # buckled, toward -y
    d = [max_diff(a, b) for a, b in zip(runs, runs[1:], strict=False)]
    assert 1.4 < ratios(d)[0] < 3.0 and d[-1] < 1e-3, d


@pytest.mark.slow
def test_sudden_start_fe_agrees_with_mol():
    """MoL N = 16 at rtol 1e-5 (37 s: the jumps force ~3e4 Radau steps; at rtol 1e-7, N = 32
    it takes 410 s and 3e5 steps) against FE 16 elements at 0.5 ms: max |dYm| 2.2e-3."""
    fe = dyn(sudden(5e-4)).columns
    mol = dyn(
        sudden(1e-3, extra=["discretization.rtol=1e-5", "discretization.atol=1e-7"]), "mol"
    ).columns
    assert_all_finite(mol)
    assert max_diff(fe, mol) < 4e-3


# ============================================================ step budget, solver limits
def test_step_budget_stops_fixed_steps_before_the_first_step_and_adaptive_when_spent(tmp_path):
    """A run that would take more than discretization.max_steps steps is a clear error: with
    fixed steps a SceneError before anything is written (the size estimate counts them), with
    adaptive steps a SolverError when the budget is spent."""
    sets = [
        "loading.kind='constant'",
        "loading.omega=11.0",
        "loading.duration=0.3",
        "discretization.elements=8",
        "discretization.time_step=1e-4",
        "discretization.max_steps=1000",
        *DETAIL,
    ]
    with pytest.raises(SceneError, match="needs ~3e\\+03 steps.*max_steps = 1000"):
        base_scene(overrides=sets)
    sc = base_scene(overrides=[*sets[: -len(DETAIL)], "discretization.max_steps=3000", *DETAIL])
    assert (
        run_scene(sc, "fe", tmp_path / "fixed", quiet=True).summary["solver_stats"]["steps"] == 3000
    )  # (the estimate is the exact count for equal output intervals)
    ad = base_scene(
        overrides=[
            "loading.kind='constant'",
            "loading.omega=11.0",
            "loading.duration=0.3",
            "discretization.elements=8",
            "discretization.adaptive=true",
            "discretization.tolerance=1e-5",
            "discretization.max_steps=5",
            *DETAIL,
        ]
    )
    with pytest.raises(SolverError, match="spent discretization.max_steps = 5.*MAX_STEPS"):
        run_scene(ad, "fe", None, quiet=True)


def test_mol_size_limit_is_checked_before_anything_is_written(tmp_path):
    """--solver mol on a scene with more intervals than the dense MoL takes: a SceneError
    naming the field, value and range, exit code 2, no output directory."""
    from runs.cli import main

    out = tmp_path / "never"
    rc = main(
        [
            "run",
            "cantilever_straight",
            "--solver",
            "mol",
            "--quiet",
            "--out",
            str(out),
            "--set",
            f"discretization.elements={MAX_ELEMENTS + 1}",
        ]
    )
    assert rc == 2
    assert not out.exists()
