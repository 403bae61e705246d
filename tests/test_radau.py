"""Radau IIA for the constrained rod (``discretization.integrator = "radau3" | "radau5"``).

Collocation in the stage values of (r, theta, N) with the constraint at every stage. Measured
orders on a smooth ramp (8 elements, steps 0.04, 0.02, 0.01 against a step of 2.5e-4): radau3
about 3 (its ODE order), radau5 about 4 (5 for ODEs; the index-3 constraint costs one), both
far more accurate than generalized-alpha at the same step. The Jacobian is kept across steps
(a modified Newton iteration, ``fem.newton.NewtonPolicy.radau_jacobian_age``); that changes the
path to the SNES tolerance, not the answer. Alone, on a linear oscillator, the collocation
formulas (``fem.steppers.collocation``) show the ODE orders 3 and 5 and L-stability.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fem.fe import FESolver
from fem.newton import NewtonPolicy
from fem.steppers.collocation import radau_tableau, step_linear
from fem.steppers.registry import INTEGRATORS
from postprocess.metrics import fitted_order, observed_orders
from runs.scene import SceneError, load_scene
from runs.scene.choice import TIME_ORDER
from tests.support.problems import ramp_problem


def test_tableau():
    c, A = radau_tableau(3)
    assert c == pytest.approx([(4 - 6**0.5) / 10, (4 + 6**0.5) / 10, 1.0])
    assert A[-1] == pytest.approx([(16 - 6**0.5) / 36, (16 + 6**0.5) / 36, 1 / 9])
    c2, A2 = radau_tableau(2)
    assert c2 == pytest.approx([1 / 3, 1.0])
    assert np.allclose(A2, [[5 / 12, -1 / 12], [3 / 4, 1 / 4]])
    assert set(TIME_ORDER) == set(INTEGRATORS)  # every integrator has a measured order
    assert all(TIME_ORDER[n] == i.order for n, i in INTEGRATORS.items())


M, C, K = 1.0, 0.3, 9.0


def _load(t):
    return np.sin(2.0 * t) + t


@pytest.mark.parametrize(
    "stages, order, hs", [(2, 3, [0.2, 0.1, 0.05, 0.025]), (3, 5, [0.4, 0.2, 0.1, 0.05])]
)
def test_ode_order_on_an_oscillator(stages, order, hs):
    """m r'' + c r' + k r = sin(2t) + t to T = 4: the position and the velocity converge at
    2s - 1, the collocation's ODE order (asserted 0.2 below it)."""
    ref = solve_ivp(
        lambda t, y: [y[1], (_load(t) - C * y[1] - K * y[0]) / M],
        (0, 4.0),
        [0.1, 0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-14,
    ).y[:, -1]
    errs = []
    for h in hs:
        r, v = 0.1, 0.0
        for i in range(int(round(4.0 / h))):
            r, v = step_linear(stages, h, M, C, K, _load, i * h, r, v)
        errs.append([abs(r - ref[0]), abs(v - ref[1])])
    errs = np.array(errs)
    assert fitted_order(np.array(hs), errs[:, 0]) > order - 0.2, errs[:, 0]
    assert fitted_order(np.array(hs), errs[:, 1]) > order - 0.2, errs[:, 1]


@pytest.mark.parametrize("stages", [2, 3])
def test_l_stable_on_a_stiff_oscillator(stages):
    """The amplification of a free step of r'' + w^2 r = 0 tends to 0 as w h -> infinity
    (like s / (w h): R(z) ~ s / z for the s-stage method): stiff modes are annihilated, not
    carried (stiffly accurate), while a resolved one keeps its amplitude."""

    def radius(wh):
        cols = [
            step_linear(stages, 1.0, 1.0, 0.0, wh**2, lambda t: 0.0, 0.0, *e) for e in np.eye(2)
        ]
        return float(np.max(np.abs(np.linalg.eigvals(np.array(cols).T))))

    assert radius(1e-3) == pytest.approx(1.0, abs=1e-6)
    assert radius(1e2) < 0.05 and radius(1e4) < 5e-4
    assert radius(1e4) < 0.02 * radius(1e2)


def _ym(solver, times):
    return np.array([st.midpoint_deflection() for _, _, st in solver.solve(times)])


@pytest.mark.parametrize(
    "integrator, order, at_004", [("radau3", 2.4, 1e-4), ("radau5", 3.4, 3e-6)]
)
def test_temporal_order_and_dense_output(integrator, order, at_004):
    """At step ends (every 0.04) and inside steps (every 0.015): the collocation polynomial's
    dense output converges like the step ends do."""
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.2)
    ends = np.arange(0.0, 1.2 + 1e-12, 0.04)
    inside = np.arange(0.0, 1.2 + 1e-12, 0.015)
    ref_e = _ym(FESolver(p, elements=8, time_step=2.5e-4, integrator="radau5"), ends)
    ref_i = _ym(FESolver(p, elements=8, time_step=2.5e-4, integrator="radau5"), inside)
    hs = np.array([0.04, 0.02, 0.01])
    e_end, e_in = [], []
    for h in hs:
        e_end.append(
            np.max(
                np.abs(
                    _ym(FESolver(p, elements=8, time_step=h, integrator=integrator), ends) - ref_e
                )
            )
        )
        e_in.append(
            np.max(
                np.abs(
                    _ym(FESolver(p, elements=8, time_step=h, integrator=integrator), inside) - ref_i
                )
            )
        )
    assert e_end[0] < at_004
    assert np.all(observed_orders(hs, e_end) > order), e_end
    assert np.all(observed_orders(hs, e_in) > order - 0.5), e_in


def test_radau_beats_generalized_alpha_at_the_same_step():
    """The reason it exists: at a step of 0.04 t* generalized-alpha is 1e-3 off, radau5 1e-6."""
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.2)
    t = np.arange(0.0, 1.2 + 1e-12, 0.04)
    ref = _ym(FESolver(p, elements=8, time_step=2.5e-4, integrator="radau5"), t)
    ga = np.abs(_ym(FESolver(p, elements=8, time_step=0.04), t) - ref).max()
    r5 = np.abs(_ym(FESolver(p, elements=8, time_step=0.04, integrator="radau5"), t) - ref).max()
    assert r5 < 1e-2 * ga


def _run(age, max_it=None):
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.2)
    s = FESolver(
        p,
        elements=8,
        time_step=0.05,
        integrator="radau5",
        max_step_halvings=0,
        newton=NewtonPolicy(radau_jacobian_age=age),
    )
    if max_it is not None:  # the dynamic steps only
        s.stepper.problem.solver.setTolerances(max_it=max_it)
    t = np.arange(0.0, 1.2 + 1e-12, 0.05)
    return s, np.array([np.concatenate([st.X, st.Y, st.NX]) for _, _, st in s.solve(t)])


def test_kept_jacobian_converges_to_the_full_newton_answer():
    """One Jacobian over several steps: the same states (to the SNES tolerance) with more,
    cheaper iterations, and fewer assemblies."""
    kept, a = _run(NewtonPolicy().radau_jacobian_age)
    full, b = _run(1)
    assert np.abs(a - b).max() < 1e-6 * np.abs(b).max()
    assert kept.stats["newton_iterations"] > full.stats["newton_iterations"]
    assert kept.stats["jacobian_refreshes"] == 0


def test_a_step_that_fails_with_the_kept_jacobian_is_repeated_with_a_fresh_one():
    """With two iterations per solve the kept Jacobian cannot converge where Newton does: the
    step is repeated with a fresh matrix at every iteration, without a failure or a cut."""
    kept, a = _run(NewtonPolicy().radau_jacobian_age, max_it=3)
    full, b = _run(1, max_it=3)
    assert kept.stats["jacobian_refreshes"] > 0
    assert kept.stats["snes_failures"] == full.stats["snes_failures"] == 0
    assert kept.stats["step_halvings"] == 0
    assert np.abs(a - b).max() < 1e-6 * np.abs(b).max()


def test_the_jacobian_age_is_checked():
    with pytest.raises(ValueError, match="radau_jacobian_age: 0 must be a positive integer"):
        NewtonPolicy(radau_jacobian_age=0)


def test_radau_needs_fixed_steps():
    with pytest.raises(ValueError, match="fixed steps only"):
        FESolver(ramp_problem(), elements=4, integrator="radau5", adaptive=True)
    with pytest.raises(SceneError, match="discretization.integrator: 'radau5' has fixed"):
        load_scene(None, ["discretization.integrator='radau5'", "discretization.adaptive=true"])
