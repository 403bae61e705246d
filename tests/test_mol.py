"""Method-of-lines reference solver (fem.mol): equilibria, exactness, convergence, physics.

Loads are switched on with smootherstep ramps (zero first and second derivatives at the start):
an abrupt step in C excites every mesh mode above atol and Radau must then resolve them, which
costs 100x more steps without testing anything else.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import brentq

from fem.mol import MoLSolver, arch_thrust_exact
from fem.problem import RodProblem, SolverError, natural_shape
from fem.profile import Profile


def s2(T, T0, T1, a0, a1):
    """Smootherstep from a0 at T0 to a1 at T1 (clamped outside)."""
    u = min(max((T - T0) / (T1 - T0), 0.0), 1.0)
    return a0 + (a1 - a0) * u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def cantilever(
    C,
    E=lambda T: 0.0,
    delta=0.1,
    ups=1.0,
    duration=10.0,
    kappa0=0.06,
    taper=None,
    breakpoints=(),
    **kw,
):
    return RodProblem(
        support="cantilever",
        delta=delta,
        damping_number=ups,
        centrifugal_number=C,
        euler_number=E,
        omega_tstar=lambda T: (delta * C(T)) ** 0.5,
        duration=duration,
        kappa0=kappa0 if isinstance(kappa0, Profile) else Profile.constant(kappa0),
        thickness_ratio=taper if taper is not None else Profile.constant(1.0),
        breakpoints=breakpoints,
        **kw,
    )


def arch(chi=0.05, C=lambda T: 0.0, E=lambda T: 0.0, delta=0.1, ups=1.0, duration=5.0, **kw):
    return RodProblem(
        support="arch",
        delta=delta,
        damping_number=ups,
        centrifugal_number=C,
        euler_number=E,
        omega_tstar=lambda T: (delta * C(T)) ** 0.5,
        duration=duration,
        end_shortening=chi,
        **kw,
    )


def final(solver, T):
    return [s for _, _, s in solver.solve([0.0, T])][-1]


def order(values):
    """Observed orders from successive differences of a sequence at N, 2N, 4N, ..."""
    d = np.abs(np.diff(np.asarray(values)))
    return np.log2(d[:-1] / d[1:])


# ------------------------------------------------------------------------------ exact helpers
def test_arch_thrust_exact_limits():
    assert arch_thrust_exact(1e-7) == pytest.approx(-4 * np.pi**2, rel=1e-6)
    off = arch_thrust_exact(0.05) / (-4 * np.pi**2) - 1.0
    assert 0.025 < off < 0.027  # "~2.6 % off at chi = 0.05"
    # It is an elastica: the thrust grows with the end-shortening.
    assert arch_thrust_exact(0.2) < arch_thrust_exact(0.1) < arch_thrust_exact(0.05)


@pytest.mark.parametrize("support", ["cantilever", "arch"])
def test_jacobian_is_exact(support):
    """The analytic Jacobian of (theta_T, v_T) and of the static residual vs central differences."""
    rng = np.random.default_rng(1)
    kw = dict(thickness_ratio=Profile.linear(0.6, 1.0))
    if support == "cantilever":
        pb = cantilever(
            lambda T: 5.0 + T,
            E=lambda T: 0.3,
            kappa0=Profile.linear(0.06, 0.1),
            taper=kw["thickness_ratio"],
        )
    else:
        pb = arch(C=lambda T: 5.0 + T, E=lambda T: 0.3, **kw)
    m = MoLSolver(pb, elements=10)
    n = m.n
    y = np.concatenate([0.3 * rng.normal(size=n), rng.normal(size=n)])
    J = m._jac(1.3, y)
    eps = 1e-6
    Jfd = np.column_stack(
        [(m._fun(1.3, y + eps * e) - m._fun(1.3, y - eps * e)) / (2 * eps) for e in np.eye(2 * n)]
    )
    assert np.abs(J - Jfd).max() < 1e-7 * np.abs(J).max()
    x = y[:n] if support == "cantilever" else np.concatenate([y[:n], [-30.0, 2.0]])
    _, Js = m._static(x, None, (6.0, 0.4), jac=True)
    Jsfd = np.column_stack(
        [
            (
                m.static_residual(x + eps * e, loads=(6.0, 0.4))
                - m.static_residual(x - eps * e, loads=(6.0, 0.4))
            )
            / (2 * eps)
            for e in np.eye(x.size)
        ]
    )
    assert np.abs(Js - Jsfd).max() < 1e-7 * np.abs(Js).max()


# ------------------------------------------------------------------------------ rest states
@pytest.mark.parametrize(
    "kappa0",
    [
        Profile.constant(0.06),
        Profile.linear(0.2, -0.1),
        Profile.table([0.0, 0.3, 1.0], [0.1, 0.0, 0.05]),
    ],
)
def test_cantilever_rest_state_is_natural_shape_and_equilibrium(kappa0):
    pb = cantilever(lambda T: 0.0, kappa0=kappa0, taper=Profile.linear(0.7, 1.0))
    m = MoLSolver(pb, elements=64)
    st = m.rest_state()
    X, Y, theta = natural_shape(kappa0, m.S)
    np.testing.assert_allclose(st.theta, theta, atol=1e-14)
    np.testing.assert_allclose(st.X, X, atol=1e-5)  # trapezium reconstruction, O(h^2)
    np.testing.assert_allclose(st.Y, Y, atol=1e-5)
    res = m.static_residual(st.theta[1 : m.N])
    scale = np.abs(m.Lmat @ st.theta[1 : m.N]).max()
    assert np.abs(res).max() < 1e-10 * max(scale, 1.0)
    assert np.abs(st.NX).max() == 0.0 and np.abs(st.NY).max() == 0.0
    # A load would not leave it in equilibrium (the residual can fail).
    assert np.abs(m.static_residual(st.theta[1 : m.N], loads=(1.0, 0.1))).max() > 1e-3
    if kappa0.is_constant:
        k = kappa0.values[0]
        np.testing.assert_allclose(theta, -k * (1 - m.S), atol=1e-15)
        np.testing.assert_allclose(X, 1 - np.sin(k * (1 - m.S)) / k, atol=1e-14)


def test_cantilever_at_rest_stays_at_rest():
    m = MoLSolver(cantilever(lambda T: 0.0, kappa0=0.1), elements=20)
    st = final(m, 5.0)
    assert np.abs(st.extra["theta_T"]).max() < 1e-12
    np.testing.assert_allclose(st.theta, m.rest_state().theta, atol=1e-12)


def test_arch_rest_state_is_equilibrium():
    chi = 0.05
    m = MoLSolver(arch(chi), elements=50)
    st = m.rest_state()
    x = np.concatenate([st.theta[1 : m.N], [st.extra["P"], st.extra["Q"]]])
    assert np.abs(m.static_residual(x)).max() < 1e-9
    assert st.X[0] == pytest.approx(chi, abs=1e-12) and abs(st.Y[0]) < 1e-12
    assert abs(st.extra["Q"]) < 1e-10
    np.testing.assert_allclose(st.NX, st.extra["P"], atol=1e-12)  # no loads: N_X = P uniform
    # Mode 1: symmetric about S = 1/2 in Y, antisymmetric in theta.
    np.testing.assert_allclose(st.theta, -st.theta[::-1], atol=1e-10)
    assert st.midpoint_deflection() > 0.1
    # Staying at rest dynamically (P, Q from the differentiated constraints).
    st2 = final(m, 3.0)
    np.testing.assert_allclose(st2.theta, st.theta, atol=1e-9)
    assert st2.extra["P"] == pytest.approx(st.extra["P"], rel=1e-8)


def test_arch_thrust_converges_at_second_order():
    chi = 0.05
    P_ex = arch_thrust_exact(chi)
    Ns = np.array([25, 50, 100, 200])
    errs = np.array(
        [abs(MoLSolver(arch(chi), elements=N).rest_state().extra["P"] - P_ex) for N in Ns]
    )
    slope = -np.polyfit(np.log(Ns), np.log(errs), 1)[0]
    assert slope >= 1.8
    assert errs[-1] < 1e-4 * abs(P_ex)


# ------------------------------------------------------------------------------ physics
@pytest.mark.parametrize("C_end, buckles", [(7.7, False), (8.0, True)])
def test_greenhill_threshold(C_end, buckles):
    """Straight cantilever, kappa0 = 1e-4, delta = 0.01: straight at C = 7.7, buckled at 8.0."""
    C = lambda T: s2(T, 0.0, 10.0, 0.0, C_end)  # noqa: E731
    pb = cantilever(C, delta=0.01, ups=1.0, kappa0=1e-4, duration=60.0, breakpoints=(10.0,))
    m = MoLSolver(pb, elements=30)
    Ym = np.array([s.midpoint_deflection() for _, _, s in m.solve(np.linspace(0, 60, 13))])
    if buckles:
        assert abs(Ym[-1]) > 0.05 and abs(Ym[-1] - Ym[-2]) < 1e-3  # settled, O(0.1)
    else:
        assert np.abs(Ym).max() < 2e-3
    st = m.stats
    assert st["steps"] > 0 and st["rhs_evaluations"] > st["steps"]
    assert st["jacobian_evaluations"] >= 1 and st["lu_decompositions"] >= 1
    assert st["rejected_steps"] == 0 and st["wall_time"] > 0


def test_dynamic_spatial_error_second_order():
    """Ym at T = 10 of a curved cantilever loaded by ramps of C and E (Richardson-free order)."""
    C = lambda T: s2(T, 0.0, 8.0, 0.0, 10.0)  # noqa: E731
    pb = cantilever(
        C, E=lambda T: s2(T, 0.0, 4.0, 0.0, 0.3), ups=0.5, duration=10.0, breakpoints=(4.0, 8.0)
    )
    Ym = [final(MoLSolver(pb, elements=N), 10.0).midpoint_deflection() for N in (16, 32, 64)]
    assert Ym[-1] < -0.2  # buckled by the Euler force
    assert order(Ym)[0] >= 1.8


def test_static_spatial_error_second_order():
    """Quasi-static post-buckled Ym (tapered, delta = 0.1) at N = 20, 40, 80, 160."""
    pb = cantilever(
        lambda T: 10.0 * T,
        E=lambda T: 0.1 * T,
        duration=1.0,
        inertia=False,
        taper=Profile.linear(0.7, 1.0),
    )
    Ym = []
    for N in (20, 40, 80, 160):
        Ym.append(
            [s for _, _, s in MoLSolver(pb, elements=N).solve(np.linspace(0, 1, 6))][
                -1
            ].midpoint_deflection()
        )
    assert abs(Ym[-1]) > 0.1
    assert np.all(order(Ym) >= 1.8)


@pytest.mark.parametrize("E_end, sign", [(0.05, +1), (0.8, -1)])
def test_curved_cantilever_buckling_direction(E_end, sign):
    """kappa0 = 0.06: toward +y below E_c (~3.59 kappa0 = 0.215), toward -y above."""
    delta = 0.1
    C = lambda T: s2(T, 0.0, 40.0, 0.0, 11.0)  # noqa: E731
    pb = cantilever(
        C,
        E=lambda T: s2(T, 0.0, 5.0, 0.0, E_end),
        delta=delta,
        ups=1.0,
        kappa0=0.06,
        duration=45.0,
        breakpoints=(5.0, 40.0),
    )
    states = [s for _, _, s in MoLSolver(pb, elements=24).solve([0.0, 20.0, 45.0])]
    assert sign * states[-1].midpoint_deflection() > 0.1
    # Most of the deflection comes after the threshold (C(20) = 5.5 < C* ~ 7.8).
    assert abs(states[1].midpoint_deflection()) < 0.5 * abs(states[-1].midpoint_deflection())


def test_quasistatic_agrees_with_slow_damped_dynamics():
    C = lambda T: s2(T, 0.0, 40.0, 0.0, 10.0)  # noqa: E731
    E = lambda T: s2(T, 0.0, 40.0, 0.0, 0.1)  # noqa: E731
    times = [0.0, 30.0, 80.0]
    dyn = cantilever(C, E=E, ups=1.0, duration=80.0, breakpoints=(40.0,))
    qs = cantilever(C, E=E, ups=1.0, duration=80.0, breakpoints=(40.0,), inertia=False)
    sd = [s for _, _, s in MoLSolver(dyn, elements=24).solve(times)]
    mq = MoLSolver(qs, elements=24)
    sq = [s for _, _, s in mq.solve(times)]
    assert abs(sq[-1].midpoint_deflection()) > 0.1  # post-buckled
    np.testing.assert_allclose(sd[-1].theta, sq[-1].theta, atol=1e-6)
    np.testing.assert_allclose(sd[-1].NX, sq[-1].NX, atol=1e-5)
    np.testing.assert_allclose(sd[-1].NY, sq[-1].NY, atol=1e-5)
    # Mid-ramp the slow dynamics lags the quasi-static branch only slightly.
    assert sd[1].midpoint_deflection() == pytest.approx(sq[1].midpoint_deflection(), rel=0.05)
    assert np.abs(sq[-1].extra["theta_T"]).max() == 0.0 and mq.stats["steps"] >= 2


# ------------------------------------------------------------------------------ varying section
def test_tapered_beam_runs_and_zero_taper_is_uniform():
    C = lambda T: s2(T, 0.0, 4.0, 0.0, 6.0)  # noqa: E731
    E = lambda T: s2(T, 0.0, 4.0, 0.0, 0.3)  # noqa: E731
    times = [0.0, 2.0, 5.0]
    uni = [s for _, _, s in MoLSolver(cantilever(C, E=E, duration=5.0), 20).solve(times)]
    flat = Profile.table([0.0, 0.5, 1.0], [1.0, 1.0, 1.0])  # not "constant": general code path
    zt = [s for _, _, s in MoLSolver(cantilever(C, E=E, duration=5.0, taper=flat), 20).solve(times)]
    for a, b in zip(uni, zt, strict=True):
        np.testing.assert_allclose(a.theta, b.theta, atol=1e-12)
        np.testing.assert_allclose(a.NY, b.NY, atol=1e-11)
    tap = [
        s
        for _, _, s in MoLSolver(
            cantilever(C, E=E, duration=5.0, taper=Profile.linear(0.65, 1.0)), 20
        ).solve(times)
    ]
    assert np.all(np.isfinite(tap[-1].theta))
    assert abs(tap[-1].midpoint_deflection() - uni[-1].midpoint_deflection()) > 1e-3
    assert tap[-1].NX[0] == 0.0 and tap[-1].NY[0] == 0.0


def test_tapered_statics_match_independent_bvp():
    """The m(S)-weighted double integrals vs the force-resultant BVP solved by solve_bvp."""
    delta, C, E, k0 = 0.2, 6.0, 0.5, 0.06
    taper = Profile.linear(0.65, 1.0)
    h = lambda S: 0.65 + 0.35 * S  # noqa: E731

    def rhs(S, u):
        X, Y, th, NX, NY, q = u
        m, bb = h(S), h(S) ** 3
        return np.vstack(
            [
                np.cos(th),
                np.sin(th),
                k0 + q / bb,
                -m * (C * (1 - delta + delta * X) + delta * E * Y),
                -m * (delta * C * Y - E * (1 - delta + delta * X)),
                NX * np.sin(th) - NY * np.cos(th),
            ]
        )

    def bc(u0, u1):
        return np.array([u0[3], u0[4], u0[5], u1[0] - 1.0, u1[1], u1[2]])

    Sg = np.linspace(0, 1, 51)
    guess = np.vstack([Sg, 0 * Sg, 0 * Sg, -C * Sg, E * Sg, 0 * Sg])
    bvp = solve_bvp(rhs, bc, Sg, guess, tol=1e-10, max_nodes=100000)
    assert bvp.success
    pb = cantilever(
        lambda T: C, E=lambda T: E, delta=delta, kappa0=k0, taper=taper, duration=1.0, inertia=False
    )
    errs = []
    for N in (100, 200):
        st = [s for _, _, s in MoLSolver(pb, elements=N).solve([1.0])][0]
        ref = bvp.sol(st.S)
        assert np.abs(ref[2]).max() > 0.05  # a real deflection
        errs.append(
            [
                np.abs(st.theta - ref[2]).max(),
                np.abs(st.Y - ref[1]).max(),
                np.abs(st.NX - ref[3]).max(),
                np.abs(st.NY - ref[4]).max(),
            ]
        )
    errs = np.array(errs)
    assert np.all(errs[1] < 1e-5)
    assert np.all(np.log2(errs[0] / errs[1]) >= 1.8)


def _cantilever_frequencies(h, count=2):
    """omega_k of (b y'')'' = omega^2 m y, b = h^3, m = h, by shooting from the clamp."""

    def shoot(om):
        ends = []
        for init in ([0, 0, 1, 0], [0, 0, 0, 1]):
            f = lambda S, u: [u[1], u[2] / h(S) ** 3, u[3], om**2 * h(S) * u[0]]  # noqa: E731
            ends.append(solve_ivp(f, (1.0, 0.0), init, rtol=1e-12, atol=1e-14).y[2:, -1])
        return np.linalg.det(np.array(ends))

    grid = np.linspace(1.0, 25.0, 49)  # omega_1, omega_2 ~ 3.5, 22 for the uniform beam
    vals = [shoot(o) for o in grid]
    roots = [
        brentq(shoot, a, b, xtol=1e-13)
        for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True)
        if fa * fb < 0
    ]
    return np.array(roots[:count])


@pytest.mark.parametrize("inner", [1.0, 0.6])
def test_linear_frequencies_match_beam_theory(inner):
    """Eigenvalues of the exact Jacobian at rest vs (b y'')'' = omega^2 m y (checks m(S), b(S))."""
    taper = Profile.linear(inner, 1.0)
    pb = cantilever(lambda T: 0.0, kappa0=0.0, ups=0.0, taper=taper)
    ref = _cantilever_frequencies(lambda S: inner + (1.0 - inner) * S)
    if inner == 1.0:
        assert ref[0] == pytest.approx(1.8751040687**2, rel=1e-8)
    errs = []
    for N in (50, 100):
        m = MoLSolver(pb, elements=N)
        J = m._jac(0.0, np.zeros(2 * m.n))
        om = np.sort(np.sqrt(-np.linalg.eigvals(J[m.n :, : m.n]).real))[:2]
        errs.append(np.abs(om / ref - 1.0))
    assert np.all(errs[1] < 1e-4)
    assert np.all(np.log2(errs[0] / errs[1]) >= 1.8)


# ------------------------------------------------------------------------------ arch dynamics
def test_arch_dynamics_keeps_constraints_and_segments():
    chi = 0.05
    pb = arch(
        chi,
        E=lambda T: s2(T, 0.0, 1.0, 0.0, 20.0),
        C=lambda T: s2(T, 0.0, 1.0, 0.0, 5.0),
        ups=1.0,
        duration=3.0,
        breakpoints=(1.0,),
    )
    m = MoLSolver(pb, elements=40)
    states = [s for _, _, s in m.solve(np.linspace(0.0, 3.0, 7))]
    for s in states:
        assert s.X[0] == pytest.approx(chi, abs=1e-7) and abs(s.Y[0]) < 1e-7
        assert s.theta[0] == 0.0 and s.theta[-1] == 0.0
    assert abs(states[-1].midpoint_deflection() - states[0].midpoint_deflection()) > 1e-3
    assert 1.0 in m.stats["segments"]


def test_output_times_and_errors():
    m = MoLSolver(cantilever(lambda T: 0.0, duration=1.0), elements=10)
    with pytest.raises(ValueError):
        list(m.solve([0.5, 0.2]))
    with pytest.raises(ValueError):
        list(m.solve([0.0, 2.0]))
    out = list(m.solve([0.0, 0.0, 0.5, 1.0]))
    assert [k for k, _, _ in out] == [0, 1, 2, 3] and out[-1][1] == 1.0
    # Failures raise SolverError naming the time; states yielded before stay valid.
    bad = lambda T: 0.0 if T < 0.5 else np.nan  # noqa: E731
    for inertia in (True, False):
        pb = cantilever(bad, duration=1.0, inertia=inertia)
        got = []
        with pytest.raises(SolverError, match="T = "):
            for _, T, _ in MoLSolver(pb, elements=10).solve([0.0, 0.25, 1.0]):
                got.append(T)
        assert got == [0.0, 0.25]


# ------------------------------------------------------------------------------ the paper's form
def _paper_residual(S_eval, th, th_S, th_SS, v, a, P, Q, C, E, delta, ups, fine=4001):
    """RHS of the S.M.'s eq. (elasticathetaonly) (uniform beam), nested integrals on a fine grid."""
    eta = np.linspace(0.0, 1.0, fine)
    he = eta[1] - eta[0]
    out = []
    for S in S_eval:
        G = (a(eta) + ups * v(eta) + delta * E) * np.cos(th(S) - th(eta)) + (
            v(eta) + np.sqrt(delta * C)
        ) ** 2 * np.sin(th(S) - th(eta))
        inner = np.concatenate([[0.0], np.cumsum(0.5 * he * (G[1:] + G[:-1]))])
        inner = inner[-1] - inner  # int_xi^1 G
        mask = eta <= S + 1e-14
        xi, f = eta[mask], inner[mask]
        outer = np.sum(0.5 * np.diff(xi) * (f[1:] + f[:-1])) if xi.size > 1 else 0.0
        out.append(th_SS(S) - (P - C * S) * np.sin(th(S)) + (Q + E * S) * np.cos(th(S)) - outer)
    return np.array(out)


def test_generalised_equation_reduces_to_the_papers():
    """For m = b = 1 and w = (delta C)^{1/2} the discrete Phi approximates minus the S.M.'s eq."""
    C, E, delta, ups, P, Q = 6.0, 0.7, 0.3, 0.8, -20.0, 3.0

    def th(S):
        return 0.4 * np.sin(2 * np.pi * S) + 0.2 * np.sin(np.pi * S)

    def th_S(S):
        return 0.8 * np.pi * np.cos(2 * np.pi * S) + 0.2 * np.pi * np.cos(np.pi * S)

    def th_SS(S):
        return -1.6 * np.pi**2 * np.sin(2 * np.pi * S) - 0.2 * np.pi**2 * np.sin(np.pi * S)

    v = lambda S: 0.9 * np.sin(np.pi * S) * (1 + S)  # noqa: E731
    a = lambda S: 2.0 * np.sin(3 * np.pi * S) - 0.5 * np.sin(np.pi * S)  # noqa: E731
    pb = arch(0.05, C=lambda T: C, E=lambda T: E, delta=delta, ups=ups)
    errs = []
    for N in (20, 40):
        m = MoLSolver(pb, elements=N)
        S = m.S
        phi, *_ = m._phi_parts(th(S), v(S), a(S), 0.0)
        Su = S[1:N]
        phi = phi + P * np.sin(th(Su)) - Q * np.cos(th(Su))
        ref = _paper_residual(Su, th, th_S, th_SS, v, a, P, Q, C, E, delta, ups)
        assert np.abs(ref).max() > 10.0
        errs.append(np.abs(phi + ref).max() / np.abs(ref).max())
    # O(h^2) agreement (a Coriolis of the wrong sign leaves a 6 % difference at N = 40).
    assert errs[1] < 5e-3 and np.log2(errs[0] / errs[1]) >= 1.8


@pytest.mark.parametrize("inertia", [True, False])
def test_callbacks_see_every_step_and_every_output(inertia):
    from fem.callbacks import SolverCallback

    class Record(SolverCallback):
        def __init__(self):
            self.steps, self.outputs = [], []

        def on_step(self, info):
            self.steps.append((info.step, info.T, info.h))

        def on_output(self, k, T, state):
            self.outputs.append((k, T, state.Y.copy()))

    rec = Record()
    p = cantilever(C=lambda T: 12.0 * s2(T, 0.0, 1.0, 0.0, 1.0), inertia=inertia, duration=1.0)
    times = [0.0, 0.3, 1.0]
    m = MoLSolver(p, elements=12, callbacks=[rec])
    out = list(m.solve(times))
    assert [(k, T) for k, T, _ in rec.outputs] == [(k, T) for k, T, _ in out]
    assert all(
        np.array_equal(y, st.Y) for (_, _, y), (_, _, st) in zip(rec.outputs, out, strict=True)
    )
    plain = [st.Y for _, _, st in MoLSolver(p, elements=12).solve(times)]
    assert all(np.array_equal(a, st.Y) for a, (_, _, st) in zip(plain, out, strict=True))
    if inertia:  # every Radau step, in order, to the end
        assert [s for s, _, _ in rec.steps] == list(range(1, m.stats["steps"] + 1))
        assert sum(h for _, _, h in rec.steps) == pytest.approx(1.0)
    else:  # after each output's load steps
        assert [T for _, T, _ in rec.steps] == times
        assert rec.steps[-1][0] == m.stats["steps"]
