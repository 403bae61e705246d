"""fem.stability: FE linear buckling threshold, mode constants and equilibrium stability.

References are independent of the FE code: the shooting solution of the S.M. leading-order
problem (``fem.weakly_nonlinear``), the closed-form Airy root at delta = 0, and the
Euler-Bernoulli clamped-free frequency omega_1^2 = beta_1^4 (beta_1 = 1.8751...: root of
1 + cos b cosh b = 0) for the unloaded cantilever.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest
from scipy.optimize import brentq

from fem.stability import (
    buckling_convergence,
    fe_buckling_table,
    fe_c1_sign_change,
    fe_weakly_nonlinear_constants,
    linear_buckling,
    stability,
)
from fem.static import StaticSystem, straight_cantilever
from fem.weakly_nonlinear import (
    c1_sign_change,
    greenhill_threshold_airy,
    leading_order,
    weakly_nonlinear_constants,
)
from postprocess.metrics import fitted_order, observed_orders


@pytest.fixture(scope="module")
def shooting():
    return {d: weakly_nonlinear_constants(d) for d in (0.0, 0.5, 1.0, 2.0, 5.0)}


@pytest.mark.parametrize("delta", [0.0, 0.5, 1.0, 2.0, 5.0])
def test_c_star_fe_matches_shooting(delta, shooting):
    """At 32 P2 elements FE C* and shooting agree to 1e-5 relative (observed 5e-8 .. 1e-6)."""
    res = linear_buckling(delta, elements=32)
    ref = shooting[delta]["C_star"]
    assert abs(res.C_star - ref) / ref < 1e-5
    # the FE eigenvalue is a Rayleigh-Ritz-type approximation: here it lies above the exact one
    assert res.C_star > ref


def test_c_star_delta0_airy():
    res = linear_buckling(0.0, elements=32)
    assert abs(res.C_star / greenhill_threshold_airy() - 1.0) < 1e-6


@pytest.mark.parametrize(
    "delta,degree,elements",
    [
        (0.0, 2, (4, 8, 16, 32)),
        (1.0, 2, (4, 8, 16, 32)),
        (5.0, 2, (4, 8, 16, 32)),
        (2.0, 1, (16, 32, 64)),
        (0.0, 3, (2, 4, 8)),
    ],
)
def test_c_star_convergence_order(delta, degree, elements):
    """P_k-P_k-DG_{k-1}: the eigenvalue error falls like h^(2k) (h^4 for the default P2)."""
    conv = buckling_convergence(delta, elements=elements, degree=degree)
    expected = 2 * degree
    assert abs(fitted_order(conv["h"], conv["error"]) - expected) < 0.3, conv
    assert np.all(observed_orders(conv["h"], conv["error"]) > expected - 0.5), conv
    assert np.all(np.diff(conv["error"]) < 0)


@pytest.mark.parametrize("delta", [0.0, 1.0, 2.0])
def test_mode_and_constants_match_shooting(delta, shooting):
    res = linear_buckling(delta, elements=32)
    lo = leading_order(delta)
    assert res.phi[0] == pytest.approx(1.0)
    assert np.abs(res.phi - lo.phi(res.S)).max() < 1e-5
    fe = fe_weakly_nonlinear_constants(res)
    ref = shooting[delta]
    assert fe["c1"] == pytest.approx(ref["c1"], rel=1e-6)
    assert fe["c2"] == pytest.approx(ref["c2"], rel=1e-5)
    assert fe["c3"] == pytest.approx(ref["c3"], rel=1e-5)
    assert fe["c2_energy"] == pytest.approx(ref["c2"], rel=1e-4)


def test_c1_sign_change_fe_vs_shooting():
    lo, hi = linear_buckling(1.30, elements=16).c1, linear_buckling(1.45, elements=16).c1
    assert lo > 0 > hi
    d_fe = fe_c1_sign_change(elements=32)
    d_sh = c1_sign_change(bracket=(1.3, 1.45))
    assert abs(d_fe - d_sh) < 1e-6
    assert 1.37 < d_fe < 1.39


def test_fe_buckling_table_rows():
    rows = fe_buckling_table([0.0, 1.0], elements=16)
    assert [r["delta"] for r in rows] == [0.0, 1.0]
    for r in rows:
        assert r["C_star_rel_error"] < 1e-4
        assert r["c1_fe"] == pytest.approx(r["c1_shooting"], rel=1e-4)


# -- stability of equilibria -----------------------------------------------------------------


@pytest.fixture(scope="module")
def cantilever():
    return StaticSystem(straight_cantilever(0.3), 32)


def test_unloaded_cantilever_frequency(cantilever):
    """lambda_min = omega_1^2 of the clamped-free beam at rest (no loads)."""
    q, _ = cantilever.newton(cantilever.rest_guess(), 0.0, 0.0)
    st = stability(cantilever, q, 0.0, 0.0)
    beta = brentq(lambda b: 1.0 + np.cos(b) * np.cosh(b), 1.5, 2.5)
    beta2 = brentq(lambda b: 1.0 + np.cos(b) * np.cosh(b), 4.0, 5.0)
    assert st.stable and not st.flutter
    assert st.eigenvalues[0].real == pytest.approx(beta**4, rel=1e-6)
    assert st.eigenvalues[1].real == pytest.approx(beta2**4, rel=1e-5)


def test_straight_state_loses_stability_at_c_star(cantilever):
    Cs = linear_buckling(0.3, system=cantilever).C_star
    q = cantilever.rest_guess()
    lams = []
    for C in (0.95 * Cs, (1 - 1e-4) * Cs, (1 + 1e-4) * Cs, 1.05 * Cs):
        q, _ = cantilever.newton(q, C, 0.0)
        assert np.abs(q[cantilever.disc.idx_Y]).max() < 1e-12  # still straight
        lams.append(stability(cantilever, q, C, 0.0).smallest.real)
    assert lams[0] > 0 and lams[1] > 0 and lams[2] < 0 and lams[3] < 0
    # lambda_min vanishes at C* (the static and the dynamic criterion coincide)
    slope = (lams[3] - lams[0]) / (0.1 * Cs)
    assert abs(lams[1] / slope) < 2e-3 * Cs


def test_buckled_state_is_stable_and_mirror_exists(cantilever):
    """Above C* the (nearly perfect) buckled branch is stable, the straight one unstable."""
    Cs = linear_buckling(0.3, system=cantilever).C_star
    C = 1.2 * Cs
    res = linear_buckling(0.3, system=cantilever)
    d = cantilever.disc
    q0 = cantilever.rest_guess()
    q0[d.idx_t] += 0.5 * res.vector[d.idx_t]  # kick along the mode, Newton finds the branch
    q, _ = cantilever.newton(q0, C, 0.0)
    assert abs(cantilever.theta_at(q, 0.0)) > 0.3
    assert stability(cantilever, q, C, 0.0).stable
    qs, _ = cantilever.newton(cantilever.rest_guess(), C, 0.0)
    assert not stability(cantilever, qs, C, 0.0).stable
