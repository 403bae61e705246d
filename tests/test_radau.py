"""Radau IIA for the constrained rod (``discretization.integrator = "radau3" | "radau5"``).

Collocation in the stage values of (r, theta, N) with the constraint at every stage. Measured
orders on a smooth ramp (8 elements, steps 0.04, 0.02, 0.01 against a step of 2.5e-4): radau3
about 3 (its ODE order), radau5 about 4 (5 for ODEs; the index-3 constraint costs one), both
far more accurate than generalized-alpha at the same step. The Jacobian is kept across steps
(a modified Newton iteration, ``fem.integrators.RADAU_JACOBIAN_AGE``); that changes the path to
the SNES tolerance, not the answer.
"""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

import fem.integrators as integrators_module
from fem.fe import FESolver
from fem.integrators import INTEGRATORS, radau_tableau
from postprocess.metrics import observed_orders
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


def _run(monkeypatch, age, max_it=None):
    monkeypatch.setattr(integrators_module, "RADAU_JACOBIAN_AGE", age)
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.2)
    s = FESolver(p, elements=8, time_step=0.05, integrator="radau5", max_step_halvings=0)
    if max_it is not None:  # the dynamic steps only
        s.stepper.problem.solver.setTolerances(max_it=max_it)
    t = np.arange(0.0, 1.2 + 1e-12, 0.05)
    return s, np.array([np.concatenate([st.X, st.Y, st.NX]) for _, _, st in s.solve(t)])


def test_kept_jacobian_converges_to_the_full_newton_answer(monkeypatch):
    """One Jacobian over several steps: the same states (to the SNES tolerance) with more,
    cheaper iterations, and fewer assemblies."""
    kept, a = _run(monkeypatch, integrators_module.RADAU_JACOBIAN_AGE)
    full, b = _run(monkeypatch, 1)
    assert np.abs(a - b).max() < 1e-6 * np.abs(b).max()
    assert kept.stats["newton_iterations"] > full.stats["newton_iterations"]
    assert kept.stats["jacobian_refreshes"] == 0


def test_a_step_that_fails_with_the_kept_jacobian_is_repeated_with_a_fresh_one(monkeypatch):
    """With two iterations per solve the kept Jacobian cannot converge where Newton does: the
    step is repeated with a fresh matrix at every iteration, without a failure or a cut."""
    kept, a = _run(monkeypatch, integrators_module.RADAU_JACOBIAN_AGE, max_it=3)
    full, b = _run(monkeypatch, 1, max_it=3)
    assert kept.stats["jacobian_refreshes"] > 0
    assert kept.stats["snes_failures"] == full.stats["snes_failures"] == 0
    assert kept.stats["step_halvings"] == 0
    assert np.abs(a - b).max() < 1e-6 * np.abs(b).max()


def test_radau_needs_fixed_steps():
    with pytest.raises(ValueError, match="fixed steps only"):
        FESolver(ramp_problem(), elements=4, integrator="radau5", adaptive=True)
    with pytest.raises(SceneError, match="discretization.integrator: 'radau5' has fixed"):
        load_scene(None, ["discretization.integrator='radau5'", "discretization.adaptive=true"])
