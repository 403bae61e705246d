"""Generalized-alpha alone on analytic oscillators: parameters, order, spectral radius, and the
velocity projection on a constrained one (a pendulum, x^2 + y^2 = 1).

The one-leg formulas (``fem.steppers.scheme.Scheme``, the default stepper's) are tested on
numbers here and through UFL and SNES below (the same methods build the stepper's forms); the
endpoint placement (``EndpointScheme``, study-only) likewise.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fem.steppers.scheme import EndpointScheme, Scheme
from postprocess.metrics import fitted_order as fit_order

RHOS = (0.0, 0.3, 0.5, 0.8, 1.0)
M, C, K = 1.0, 0.3, 9.0


def _load(t):
    return np.sin(2.0 * t) + t


def _reference(T=4.0, r0=0.1):
    """m r'' + c r' + k r = sin(2t) + t, r(0) = 0.1, v(0) = 0, to round-off."""
    return solve_ivp(
        lambda t, y: [y[1], (_load(t) - C * y[1] - K * y[0]) / M],
        (0, T),
        [r0, 0.0],
        rtol=1e-12,
        atol=1e-13,
    ).y[:, -1]


def _one_leg(h, rho, T=4.0, r0=0.1):
    s = Scheme(rho)
    st = np.array([r0, 0.0, (_load(0.0) - K * r0) / M])  # consistent a(0)
    for i in range(int(round(T / h))):
        st = s.step_one_leg(h, M, C, K, _load, (i + 1) * h, st)
    return st


def _endpoint(h, rho, T=4.0, r0=0.1):
    s = EndpointScheme(rho)
    a0 = (_load(0.0) - K * r0) / M
    st = np.array([r0, 0.0, a0, a0])
    for i in range(int(round(T / h))):
        st = s.step_linear(h, M, C, K, _load((i + 1) * h), st)
    return st


def test_parameters_limits():
    # rho_inf = 1: trapezoidal rule (alpha_m = alpha_f = 1/2, gamma = 1/2, beta = 1/4).
    s = Scheme(1.0)
    assert (s.alpha_m, s.alpha_f, s.gamma, s.beta) == pytest.approx((0.5, 0.5, 0.5, 0.25))
    # rho_inf = 0: asymptotic annihilation (alpha_m = -1, alpha_f = 0, gamma = 3/2, beta = 1).
    s = Scheme(0.0)
    assert (s.alpha_m, s.alpha_f, s.gamma, s.beta) == pytest.approx((-1.0, 0.0, 1.5, 1.0))
    for r in RHOS:  # second-order condition gamma = 1/2 - alpha_m + alpha_f
        s = Scheme(r)
        assert s.gamma == pytest.approx(0.5 - s.alpha_m + s.alpha_f)
    with pytest.raises(ValueError, match="rho_inf: 1.2 is out of range"):
        Scheme(1.2)


@pytest.mark.parametrize("rho", RHOS)
@pytest.mark.parametrize("placement", [_one_leg, _endpoint], ids=["one-leg", "endpoint"])
def test_second_order_on_oscillator(rho, placement):
    # omega h from 0.06 to 0.0075: the asymptotic range (rho_inf = 0 is still 1.87 from 0.12).
    hs = np.array([0.02, 0.01, 0.005, 0.0025])
    ref = _reference()
    errs = np.array([np.abs(placement(h, rho)[:2] - ref) for h in hs])
    assert fit_order(hs, errs[:, 0]) >= 1.9, errs[:, 0]
    assert fit_order(hs, errs[:, 1]) >= 1.9, errs[:, 1]


def test_a_first_order_scheme_would_be_caught():
    # Contrast: gamma = 1/2 + 0.1 breaks the second-order condition; the same fit must see it.
    class Broken(Scheme):
        @property
        def gamma(self):
            return 0.6 + self.alpha_f - self.alpha_m

    hs = np.array([0.04, 0.02, 0.01, 0.005])
    errs = []
    for h in hs:
        s = Broken(0.8)
        st = np.array([0.1, 0.0, -0.9])
        for i in range(int(round(4.0 / h))):
            st = s.step_one_leg(h, 1.0, 0.0, 9.0, lambda t: 0.0, (i + 1) * h, st)
        errs.append(abs(st[0] - 0.1 * np.cos(3.0 * 4.0)))
    assert fit_order(hs, errs) < 1.5


@pytest.mark.parametrize("rho", RHOS)
@pytest.mark.parametrize("cls", [Scheme, EndpointScheme], ids=["one-leg", "endpoint"])
def test_spectral_radius_tends_to_rho_inf(rho, cls):
    s = cls(rho)
    radii = [s.spectral_radius(wh) for wh in (1e2, 1e3, 1e5)]
    assert radii[-1] == pytest.approx(rho, abs=1e-3)
    # monotone approach and unconditional stability over the whole range
    grid = np.logspace(-3, 6, 60)
    rs = np.array([s.spectral_radius(wh) for wh in grid])
    assert np.all(rs <= 1.0 + 1e-10)
    assert rs[0] == pytest.approx(1.0, abs=1e-6)  # no dissipation of resolved frequencies
    assert abs(radii[-1] - rho) <= abs(radii[0] - rho) + 1e-12


# --- the pendulum: an index-3 system as the rod's, and the velocity projection -----------------

G, TH0 = 9.81, 1.0


def _pendulum_step(sc, h, q, v, a, lam):
    """One one-leg step of q'' = -g e_y - lam q, |q| = 1 (the rod's placement: the forces at
    the alpha_f-weighted state with the step's multiplier, the constraint at t_{n+1})."""
    cb, cg = sc.newmark_coefficients(h)
    ah, vh = sc.newmark(h, q, v, a)
    x, lam = sc.predictor(h, q, v, a), lam
    for _ in range(50):
        a1, qa = sc.new_acceleration(cb, x, ah), sc.at_alpha_f(x, q)
        F = np.r_[sc.at_alpha_m(a1, a) + np.array([0.0, G]) + lam * qa, 0.5 * (x @ x - 1.0)]
        J = np.zeros((3, 3))
        J[:2, :2] = ((1 - sc.alpha_m) * cb + lam * (1 - sc.alpha_f)) * np.eye(2)
        J[:2, 2], J[2, :2] = qa, x
        dz = np.linalg.solve(J, -F)
        x, lam = x + dz[:2], lam + dz[2]
        if np.abs(dz).max() < 1e-15:
            break
    return x, sc.new_velocity(cg, x, vh), sc.new_acceleration(cb, x, ah), lam


def _pendulum(rho, h, steps, project, radial_v0=0.0):
    """Run the pendulum from theta0 = 1 at rest (or with a radial, inconsistent velocity);
    the final position and the velocity constraint q . v after every step."""
    sc = Scheme(rho)
    q = np.array([np.sin(TH0), -np.cos(TH0)])
    v = radial_v0 * q
    a = -G * np.sin(TH0) * np.array([np.cos(TH0), np.sin(TH0)])
    lam = G * np.cos(TH0)
    violation = []
    for _ in range(steps):
        x, v1, a1, lam = _pendulum_step(sc, h, q, v, a, lam)
        if project:  # the least change of v onto the constraint's tangent q . v = 0
            a1, v1 = sc.projected(h, a1, v1, v1 - (x @ v1) / (x @ x) * x)
        q, v, a = x, v1, a1
        violation.append(q @ v)
    return q, np.array(violation)


@pytest.mark.parametrize("rho, project", [(0.0, False), (0.8, False), (1.0, False), (1.0, True)])
def test_pendulum_is_second_order_with_and_without_the_projection(rho, project):
    T = 2.0
    ref = solve_ivp(
        lambda t, y: [y[1], -G * np.sin(y[0])], (0, T), [TH0, 0.0], rtol=1e-13, atol=1e-13
    ).y[0, -1]
    exact = np.array([np.sin(ref), -np.cos(ref)])
    hs = np.array([0.02, 0.01, 0.005, 0.0025])
    errs = [np.linalg.norm(_pendulum(rho, h, int(round(T / h)), project)[0] - exact) for h in hs]
    assert fit_order(hs, np.array(errs)) >= 1.9, errs


def test_the_projection_removes_the_undamped_alternation_at_rho_one():
    """Started with a radial velocity (off the constraint's tangent): at rho_inf = 1 the
    violation q . v alternates from step to step and never decays, rho_inf = 0.8 damps it,
    the projection removes it at the first step."""
    _, free = _pendulum(1.0, 0.01, 300, project=False, radial_v0=0.05)
    _, damped = _pendulum(0.8, 0.01, 300, project=False, radial_v0=0.05)
    _, projected = _pendulum(1.0, 0.01, 300, project=True, radial_v0=0.05)
    tail = free[-50:]
    assert np.all(np.sign(tail[1:]) != np.sign(tail[:-1])) and np.abs(tail).min() > 0.04
    assert np.abs(damped[-50:]).max() < 1e-2 * np.abs(damped[0])
    assert np.abs(projected).max() < 1e-14


# --- the same formulas through UFL and SNES ----------------------------------------------------


def _snes_problem(F, q, prefix):
    from dolfinx.fem.petsc import NonlinearProblem

    return NonlinearProblem(
        F,
        q,
        petsc_options_prefix=prefix,
        petsc_options={
            "snes_rtol": 1e-14,
            "snes_atol": 1e-14,
            "ksp_type": "preonly",
            "pc_type": "lu",
        },
    )


def _one_dof(name):
    import ufl
    from dolfinx import fem

    from fem.spaces import interval_mesh

    msh = interval_mesh(1)
    V = fem.functionspace(msh, ("DG", 0))
    return msh, V, fem.Function(V, name=name), ufl.TestFunction(V)


def test_one_leg_forms_match_the_scheme_on_numbers():
    """The one-leg stepper's construction: Scheme's formulas on fem.Constant / fem.Function
    coefficients in a UFL residual, solved by SNES, reproduce Scheme.step_one_leg."""
    import ufl
    from dolfinx import fem

    msh, V, q, v = _one_dof("r")
    sc, k, c = Scheme(0.8), 25.0, 0.4
    cb, cg, load = (fem.Constant(msh, 0.0) for _ in range(3))
    r_n, v_n, a_n, a_hist, v_hist = (fem.Function(V) for _ in range(5))
    a1 = sc.new_acceleration(cb, q, a_hist)
    v1 = sc.new_velocity(cg, q, v_hist)
    balance = sc.at_alpha_m(a1, a_n) + c * sc.at_alpha_f(v1, v_n) + k * sc.at_alpha_f(q, r_n)
    prob = _snes_problem((balance - load) * v * ufl.dx, q, "onelegtest_")
    f = np.cos
    st = np.array([0.2, 0.0, -k * 0.2])
    for f_, val in zip((r_n, v_n, a_n), st, strict=True):
        f_.x.array[:] = val
    T = 0.0
    for h in [0.05] * 10 + [0.02] * 5:
        T += h
        cb.value, cg.value = sc.newmark_coefficients(h)
        ah, vh = sc.newmark(h, r_n.x.array, v_n.x.array, a_n.x.array)
        a_hist.x.array[:], v_hist.x.array[:] = ah, vh
        load.value = f(sc.load_time(h, T))
        q.x.array[:] = sc.predictor(h, r_n.x.array, v_n.x.array, a_n.x.array)
        prob.solve()
        assert prob.solver.getConvergedReason() > 0
        r1 = q.x.array.copy()
        a_n.x.array[:] = sc.new_acceleration(cb.value, r1, a_hist.x.array)
        v_n.x.array[:] = sc.new_velocity(cg.value, r1, v_hist.x.array)
        r_n.x.array[:] = r1
        st = sc.step_one_leg(h, 1.0, c, k, f, T, st)
        assert r_n.x.array[0] == pytest.approx(st[0], abs=1e-12)
        assert v_n.x.array[0] == pytest.approx(st[1], abs=1e-10)
        assert a_n.x.array[0] == pytest.approx(st[2], abs=1e-8)


def test_fe_history_matches_the_endpoint_scheme():
    """The endpoint stepper's UFL substitution (FEHistory) reproduces
    EndpointScheme.step_linear through SNES."""
    import ufl
    from dolfinx import fem

    from fem.steppers.endpoint import FEHistory

    msh, V, q, v = _one_dof("r")
    scheme = EndpointScheme(0.8)
    hist = FEHistory(scheme, V)
    k, c = 25.0, 0.4
    Fc = fem.Constant(msh, 0.0)
    F = (hist.acceleration(q) + c * hist.velocity(q) + k * q - Fc) * v * ufl.dx
    prob = _snes_problem(F, q, "gatest_")
    r0 = 0.2
    hist.initialize([r0], [0.0], [-k * r0])
    st = np.array([r0, 0.0, -k * r0, -k * r0])
    f = lambda t: np.cos(t)  # noqa: E731
    for i, h in enumerate([0.05] * 10 + [0.02] * 5):
        T = 0.05 * min(i + 1, 10) + 0.02 * max(0, i + 1 - 10)
        Fc.value = f(T)
        hist.prepare(h)
        q.x.array[:] = hist.predictor()
        prob.solve()
        assert prob.solver.getConvergedReason() > 0
        hist.commit(q.x.array)
        st = scheme.step_linear(h, 1.0, c, k, f(T), st)
        assert hist.r[0] == pytest.approx(st[0], abs=1e-12)
        assert hist.v[0] == pytest.approx(st[1], abs=1e-10)
        assert hist.rdd[0] == pytest.approx(st[3], abs=1e-8)
