"""Measured convergence orders of the FE solver (fitted, asserted with a small margin).

Spatial, static: post-buckled cantilever against scipy ``solve_bvp`` (independent).
Spatial, dynamic: a post-buckled dynamic state at T = 1.5 after a smooth ramp through the
buckling threshold, against a 64-element run with the same (small) step, so that the temporal
error cancels to leading order.
Temporal: the same dynamic state on a fixed mesh against a run with a 16x smaller step.
Multiplier in time: N does not alternate from step to step with rho_inf = 0.8; the contrast
(rho_inf = 1 after an inconsistent start) does, and the same measure sees it.

Measured (P2-P2-DG1; see the report table): static tip 3.97, r between nodes 2.97, theta between
nodes 2.87, N 2.00; dynamic r, theta at the vertices 3.7-4.0, N 2.0; temporal r, theta, N 2.0.
"""

import math

import numpy as np
import pytest

from fem.fe import FESolver
from fem.problem import RodProblem
from fem.references import between_nodes_error, static_reference_path
from fem.spaces import ElementPair
from postprocess.metrics import fitted_order
from tests.support.problems import problem, ramp_problem

PTS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


# --- static spatial orders ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def ref_static():
    return static_reference_path("cantilever", 12.0, 0.5, 0.1)


def _static_errors(pair, n, ref):
    p = RodProblem(
        support="cantilever",
        delta=0.1,
        damping_number=0.0,
        centrifugal_number=lambda T: 12.0 * T,
        euler_number=lambda T: 0.5,
        omega_tstar=lambda T: 0.0,
        duration=1.0,
        inertia=False,
    )
    s = FESolver(
        p,
        elements=n,
        pair=pair,
        petsc_options={"snes_rtol": 1e-13, "snes_atol": 1e-13, "snes_stol": 1e-14},
    )
    st = list(s.solve(np.linspace(0.0, 1.0, 13)))[-1][2]
    y = ref(st.S)
    tip = math.hypot(st.X[0] - y[0, 0], st.Y[0] - y[1, 0])
    rb, tb = between_nodes_error(s, ref)
    Sn, NX, NY = s.multiplier_dofs()
    yn = ref(Sn)
    eN = max(np.max(np.abs(NX - yn[4])), np.max(np.abs(NY - yn[5])))
    return tip, rb, tb, eN


@pytest.mark.parametrize(
    "name, meshes, expect",
    [
        # expected orders: tip, r between nodes, theta between nodes, N
        ("P2-P2-DG1", (8, 16, 32), (3.8, 2.8, 2.7, 1.9)),
        ("P1-P1-DG0", (8, 16, 32), (1.9, 1.85, 1.85, 1.9)),
    ],
)
def test_static_spatial_orders(ref_static, name, meshes, expect):
    errs = np.array([_static_errors(ElementPair.parse(name), n, ref_static) for n in meshes])
    hs = 1.0 / np.array(meshes)
    orders = [fitted_order(hs, errs[:, j]) for j in range(4)]
    for o, e, label in zip(orders, expect, ("tip", "r", "theta", "N"), strict=True):
        assert o >= e, f"{name} {label}: order {o:.2f} < {e} (errors {errs[:, 0]})"


# --- dynamic: spatial and temporal


def _dyn(ne, dt, T=1.5, rho=0.8):
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=T)
    s = FESolver(p, elements=ne, time_step=dt, rho_inf=rho)
    st = list(s.solve([0.0, T]))[-1][2]
    idx = [int(np.argmin(np.abs(st.S - x))) for x in PTS]
    return st.X[idx], st.Y[idx], st.theta[idx], st.NX[idx], st.NY[idx]


def _err(a, b):
    """max over the sample points of |r - r_ref|, |theta - theta_ref|, |N - N_ref|."""
    return (
        np.max(np.hypot(a[0] - b[0], a[1] - b[1])),
        np.max(np.abs(a[2] - b[2])),
        np.max(np.hypot(a[3] - b[3], a[4] - b[4])),
    )


def test_dynamic_spatial_orders():
    dt = 0.005
    ref = _dyn(64, dt)
    assert ref[1][2] < -0.3  # post-buckled (Ym about -0.38)
    meshes = np.array([4, 8, 16])
    errs = np.array([_err(_dyn(n, dt), ref) for n in meshes])
    orders = [fitted_order(1.0 / meshes, errs[:, j]) for j in range(3)]
    assert orders[0] >= 3.6, (orders, errs)  # r at the vertices (measured 3.7, 4.0)
    assert orders[1] >= 3.6, (orders, errs)  # theta at the vertices (3.9, 4.0)
    assert orders[2] >= 1.9, (orders, errs)  # N (2.0, 2.1)


def test_temporal_order():
    """r, theta and N at the end of a buckling ramp converge at second order in the step.

    N is the one-leg scheme's step multiplier (at t_{n+1} - alpha_f h) extrapolated to t_{n+1};
    at 0.04 t* that extrapolation of the post-buckled N oscillation is not yet asymptotic
    (N orders 1.90, 1.68, 2.07, 2.30 from 0.04 to 0.0025), so the ladder starts at 0.02."""
    ne = 8
    ref = _dyn(ne, 0.0003125)
    dts = np.array([0.02, 0.01, 0.005, 0.0025])
    errs = np.array([_err(_dyn(ne, dt), ref) for dt in dts])
    orders = [fitted_order(dts, errs[:, j]) for j in range(3)]
    for o, label in zip(orders, ("r", "theta", "N"), strict=True):
        assert o >= 1.9, (label, orders, errs)


# --- the multiplier in time


def _alternation(d):
    """|sum (-1)^n d_n| / sum |d_n|: 1 for a step-to-step alternation, ~0 for smooth variation."""
    s = (-1.0) ** np.arange(d.size)
    return abs(np.sum(s * d)) / np.sum(np.abs(d))


def _N_history(p, rho, consistent=True, dt=0.01, steps=100, integrator="generalized-alpha"):
    s = FESolver(
        p, elements=8, time_step=dt, rho_inf=rho, consistent_start=consistent, integrator=integrator
    )
    N = np.array([st.NX[len(st.S) // 2] for _, _, st in s.solve(np.arange(steps + 1) * dt)])
    return np.diff(N)[1:]  # first differences, from the second step on


def test_multiplier_does_not_alternate_with_recommended_rho():
    # smooth ramp: second differences small against first differences, no alternation
    d1 = _N_history(ramp_problem(Cmax=12.0, Tr=1.0, duration=1.0), 0.8)
    late = d1[-20:]
    assert np.max(np.abs(np.diff(late))) < 0.15 * np.max(np.abs(late))  # measured 0.06
    assert _alternation(d1[:20]) < 0.1 and _alternation(late) < 0.1
    # sudden start without consistent initial acceleration: rho_inf = 0.8 damps it out
    sudden = problem(C=8.0, E=1.0, delta=0.1, ups=0.5, duration=1.0)
    assert _alternation(_N_history(sudden, 0.8, consistent=False)[-20:]) < 0.1  # 0.03


def test_contrast_rho_one_after_inconsistent_start_alternates_with_the_endpoint_scheme():
    """With every equation at t_{n+1} (gyrorod 0.1's placement), rho_inf = 1 after an
    inconsistent start leaves N alternating step to step for good; the one-leg form (the
    midpoint rule at rho_inf = 1) does not: its force balance sits mid-step."""
    sudden = problem(C=8.0, E=1.0, delta=0.1, ups=0.5, duration=1.0)
    endpoint = _N_history(sudden, 1.0, consistent=False, integrator="generalized-alpha-endpoint")
    assert _alternation(endpoint[-20:]) > 0.5  # measured 1.0
    assert _alternation(_N_history(sudden, 1.0, consistent=False)[-20:]) < 0.2  # 0.12
