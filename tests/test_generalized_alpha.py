"""Generalized-alpha alone: parameters, measured order, spectral radius, and its FE wrapper."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fem.generalized_alpha import Scheme
from postprocess.metrics import fitted_order as fit_order

RHOS = (0.0, 0.3, 0.5, 0.8, 1.0)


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
    with pytest.raises(ValueError):
        Scheme(1.2)


def _oscillator(h, rho, T=4.0, m=1.0, c=0.3, k=9.0):
    """m r'' + c r' + k r = sin(2t) + t, r(0) = 0.1, v(0) = 0, consistent rdd(0)."""
    f = lambda t: np.sin(2.0 * t) + t  # noqa: E731
    s = Scheme(rho)
    r0, v0 = 0.1, 0.0
    a0 = (f(0.0) - c * v0 - k * r0) / m
    st = np.array([r0, v0, a0, a0])
    n = int(round(T / h))
    for i in range(n):
        st = s.step_linear(h, m, c, k, f((i + 1) * h), st)
    ref = solve_ivp(
        lambda t, y: [y[1], (f(t) - c * y[1] - k * y[0]) / m],
        (0, T),
        [r0, v0],
        rtol=1e-12,
        atol=1e-13,
    ).y[:, -1]
    return abs(st[0] - ref[0]), abs(st[1] - ref[1])


@pytest.mark.parametrize("rho", RHOS)
def test_second_order_on_oscillator(rho):
    # omega h from 0.06 to 0.0075: the asymptotic range (rho_inf = 0 is still 1.87 from 0.12).
    hs = np.array([0.02, 0.01, 0.005, 0.0025])
    errs = np.array([_oscillator(h, rho) for h in hs])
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
        st = np.array([0.1, 0.0, -0.9, -0.9])
        for _ in range(int(round(4.0 / h))):
            st = s.step_linear(h, 1.0, 0.0, 9.0, 0.0, st)
        errs.append(abs(st[0] - 0.1 * np.cos(3.0 * 4.0)))
    assert fit_order(hs, errs) < 1.5


@pytest.mark.parametrize("rho", RHOS)
def test_spectral_radius_tends_to_rho_inf(rho):
    s = Scheme(rho)
    radii = [s.spectral_radius(wh) for wh in (1e2, 1e3, 1e5)]
    assert radii[-1] == pytest.approx(rho, abs=1e-3)
    # monotone approach and unconditional stability over the whole range
    grid = np.logspace(-3, 6, 60)
    rs = np.array([s.spectral_radius(wh) for wh in grid])
    assert np.all(rs <= 1.0 + 1e-10)
    assert rs[0] == pytest.approx(1.0, abs=1e-6)  # no dissipation of resolved frequencies
    assert abs(radii[-1] - rho) <= abs(radii[0] - rho) + 1e-12


def test_fe_history_matches_scheme():
    """The UFL substitution (FEHistory) reproduces Scheme.step_linear through SNES."""
    import dolfinx_solver  # noqa: F401

    import ufl
    from dolfinx import fem
    from dolfinx.fem.petsc import NonlinearProblem

    from fem.generalized_alpha import FEHistory
    from fem.spaces import interval_mesh

    msh = interval_mesh(1)
    V = fem.functionspace(msh, ("DG", 0))
    q = fem.Function(V)
    v = ufl.TestFunction(V)
    scheme = Scheme(0.8)
    hist = FEHistory(scheme, V)
    k, c = 25.0, 0.4
    Fc = fem.Constant(msh, 0.0)
    F = (hist.acceleration(q) + c * hist.velocity(q) + k * q - Fc) * v * ufl.dx
    prob = NonlinearProblem(
        F,
        q,
        petsc_options_prefix="gatest_",
        petsc_options={
            "snes_rtol": 1e-14,
            "snes_atol": 1e-14,
            "ksp_type": "preonly",
            "pc_type": "lu",
        },
    )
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
