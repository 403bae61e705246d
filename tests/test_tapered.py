"""Tapered cantilever: thickness h(S)/h(1) = Profile.linear(inner, 1), b = h^3, m = h.

Independent checks: the linear buckling threshold under the distributed centrifugal load at
delta = 0 against a scipy shooting solution of (b theta')' + C M(S) theta = 0, theta'(0) = 0,
theta(1) = 0 with M(S) = int_0^S m (``fem.references.tapered_threshold``); a static
post-buckled state against ``solve_bvp`` with the same b(S), m(S); a dynamic run against the MoL.
"""

import math

import numpy as np
import pytest

from fem.fe import FESolver
from fem.problem import RodProblem
from fem.profile import Profile
from fem.references import static_reference_path, tapered_threshold
from fem.stability import linear_buckling
from fem.static import StaticSystem, straight_cantilever
from fem.weakly_nonlinear import greenhill_threshold_airy
from postprocess.metrics import fitted_order
from tests.support.problems import ramp_problem


def fe_buckling_threshold(elements, inner=None):
    """The FE threshold C* of a cantilever tapered to h(0)/h(1) = inner (uniform if None)."""
    taper = None if inner is None else Profile.linear(float(inner), 1.0)
    sysm = StaticSystem(straight_cantilever(0.0, thickness_ratio=taper), elements)
    return linear_buckling(0.0, system=sysm).C_star


def test_tapered_threshold_against_shooting_and_converges():
    exact = tapered_threshold(0.5)
    assert exact > greenhill_threshold_airy() + 0.5  # the lighter, softer tip: a different number
    meshes = np.array([4, 8, 16])
    Cs = np.array([fe_buckling_threshold(n, 0.5) for n in meshes])
    errs = np.abs(Cs - exact)
    assert errs[-1] < 1e-4 * exact
    assert fitted_order(1.0 / meshes, errs) >= 3.5, (Cs, exact)  # eigenvalue error O(h^4) for P2


def test_taper_to_zero_recovers_uniform():
    uniform_fe = fe_buckling_threshold(16)
    assert uniform_fe == pytest.approx(greenhill_threshold_airy(), rel=1e-5)
    eps = np.array([0.1, 0.01])
    fe = np.array([fe_buckling_threshold(16, 1.0 - e) for e in eps])
    sh = np.array([tapered_threshold(1.0 - e) for e in eps])
    np.testing.assert_allclose(fe, sh, rtol=1e-5)
    gap = np.abs(fe - uniform_fe)
    assert gap[1] < 0.2 * gap[0] and gap[1] < 0.05  # -> uniform, linearly in the taper


def _static_tapered(n, inner=0.6, C=14.0, E=0.5, delta=0.1, profile=None):
    prof = profile or Profile.linear(inner, 1.0)
    p = RodProblem(
        support="cantilever",
        delta=delta,
        damping_number=0.0,
        centrifugal_number=lambda T: C * T,
        euler_number=lambda T: E,
        omega_tstar=lambda T: 0.0,
        duration=1.0,
        inertia=False,
        thickness_ratio=prof,
    )
    s = FESolver(p, elements=n, petsc_options={"snes_rtol": 1e-13, "snes_atol": 1e-13})
    return list(s.solve(np.linspace(0.0, 1.0, 15)))[-1][2]


def test_static_postbuckled_tapered_against_bvp():
    inner = 0.6
    h = lambda S: inner + (1.0 - inner) * np.asarray(S)  # noqa: E731
    ref = static_reference_path("cantilever", 14.0, 0.5, 0.1, b=lambda S: h(S) ** 3, m=h)
    meshes = np.array([8, 16, 32])
    errs = []
    for n in meshes:
        st = _static_tapered(n, inner)
        y = ref(st.S)
        errs.append(math.hypot(st.X[0] - y[0, 0], st.Y[0] - y[1, 0]))
    assert st.tip()[1] < -0.3  # buckled
    assert errs[-1] < 1e-6
    assert fitted_order(1.0 / meshes, errs) >= 3.7, errs


def test_callable_profile_is_interpolated_and_agrees():
    a = _static_tapered(8, 0.6)
    b = _static_tapered(8, profile=Profile.from_callable(lambda S: 0.6 + 0.4 * S))
    # h^3 is cubic, held exactly by the P4 interpolant: same discrete problem
    np.testing.assert_allclose(b.X, a.X, atol=1e-9)
    np.testing.assert_allclose(b.Y, a.Y, atol=1e-9)


def test_tapered_dynamic_matches_mol():
    from fem.mol import MoLSolver

    p = ramp_problem(Cmax=14.0, Tr=1.0, duration=1.0, thickness_ratio=Profile.linear(0.6, 1.0))
    ts = np.linspace(0.0, 1.0, 21)
    fe = np.array(
        [
            st.midpoint_deflection()
            for _, _, st in FESolver(p, elements=16, time_step=0.005).solve(ts)
        ]
    )
    mol = np.array(
        [
            st.midpoint_deflection()
            for _, _, st in MoLSolver(p, elements=80, rtol=1e-8, atol=1e-10).solve(ts)
        ]
    )
    assert np.max(np.abs(fe)) > 0.05
    assert np.max(np.abs(fe - mol)) < 1e-3
