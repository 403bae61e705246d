"""Dense output: outputs between step ends are interpolated at the scheme's order.

``fem.steppers.base.dense_output`` on exact data (the interpolants' own orders), then the FE
solver with outputs in the middle of its steps: their error converges at the scheme's second
order and is no larger than at the step ends, so the output cadence no longer limits the step.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

from fem.fe import FESolver
from fem.steppers.base import StepEnd, dense_output
from postprocess.metrics import observed_orders
from tests.support.problems import ramp_problem


def _exact(t):
    """Smooth stand-ins: r and its derivative v (2 dofs), theta, N."""
    r = np.array([np.sin(2 * t), np.cos(3 * t)])
    v = np.array([2 * np.cos(2 * t), -3 * np.sin(3 * t)])
    return r, v, np.array([np.exp(-t)]), np.array([np.sin(t)])


def _end(t):
    r, v, th, n = _exact(t)
    return StepEnd(t, r, v, th, n)


def test_interpolant_orders_on_exact_data():
    """r: cubic Hermite, O(h^4); v: its derivative, O(h^3); theta: quadratic through three
    step ends, O(h^3); N: linear, O(h^2); every one exact at the step's end."""
    hs = np.array([0.1, 0.05, 0.025])
    errs = {k: [] for k in ("r", "v", "theta", "N")}
    for h in hs:
        t0 = 0.3
        ends = [_end(t0 - h), _end(t0), _end(t0 + h)]
        worst = dict.fromkeys(errs, 0.0)
        for s in np.linspace(0.0, 1.0, 11):
            T = t0 + s * h
            got = dense_output(ends, T)
            for name, g, x in zip(errs, got, _exact(T), strict=True):
                worst[name] = max(worst[name], float(np.max(np.abs(g - x))))
        for name in errs:
            errs[name].append(worst[name])
        at_end = dense_output(ends, t0 + h)
        for g, x in zip(at_end, _exact(t0 + h), strict=True):
            assert np.allclose(g, x, atol=1e-14)
    for name, p in (("r", 4), ("v", 3), ("theta", 3), ("N", 2)):
        assert observed_orders(hs, errs[name]) == pytest.approx([p, p], abs=0.25), name


def _ym(solver, times):
    return np.array([st.midpoint_deflection() for _, _, st in solver.solve(times)])


def test_outputs_inside_steps_converge_at_second_order():
    """Steps h = 0.04, 0.02, 0.01 with outputs every 0.015 (inside steps, never on most step
    ends): the errors against a fine run converge at order 2, and the outputs taken at step
    ends (every 0.04, all levels) carry errors as large, i.e. the interpolation adds nothing
    of the scheme's order."""
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.2)
    inside = np.arange(0.0, 1.2 + 1e-12, 0.015)
    on_ends = np.arange(0.0, 1.2 + 1e-12, 0.04)
    ref_in = _ym(FESolver(p, elements=8, time_step=1e-3), inside)
    ref_on = _ym(FESolver(p, elements=8, time_step=1e-3), on_ends)
    hs = np.array([0.04, 0.02, 0.01])
    e_in, e_on = [], []
    for h in hs:
        s = FESolver(p, elements=8, time_step=h)
        e_in.append(np.max(np.abs(_ym(s, inside) - ref_in)))
        assert s.stats["min_step"] == pytest.approx(h)  # no output shortened a step
        e_on.append(np.max(np.abs(_ym(FESolver(p, elements=8, time_step=h), on_ends) - ref_on)))
    assert e_in[0] > 1e-4  # the comparison means something
    assert observed_orders(hs, e_in) == pytest.approx([2.0, 2.0], abs=0.3)
    assert np.all(np.array(e_in) < 1.5 * np.array(e_on))


@pytest.mark.parametrize(
    "integrator, elements, dt",
    [("generalized-alpha", 12, 0.02), ("radau5", 8, 0.15), ("radau3", 7, 0.08)],
)
def test_ym_alone_is_the_full_outputs_ym(integrator, elements, dt):
    """fem.midpoint: Ym at every output from the steps' polynomials, at the solver's own step
    and at another one, equals Ym of the full outputs to round-off (odd meshes: S = 1/2 is a
    P2 midpoint node)."""
    from fem.midpoint import midpoint_deflections

    s = FESolver(ramp_problem(), elements=elements, time_step=dt, integrator=integrator)
    T = np.linspace(0.0, 2.0, 201)
    for step in (dt, 2 * dt):
        s.time_step = step
        full = np.array([st.midpoint_deflection() for _, _, st in s.solve(T)])
        s.time_step = dt
        lean = midpoint_deflections(s, T, time_step=step)
        assert np.abs(full).max() > 1e-3  # (the rod moved)
        assert np.abs(lean - full).max() <= 1e-13
        assert s.time_step == dt  # (restored)


def test_dense_output_of_many_times_is_each_time_s_bit_for_bit():
    """dense_output at an array of times gives, row by row, its value at each time alone."""
    ends = [_end(0.2), _end(0.3), _end(0.37)]
    times = np.array([0.3, 0.31, 0.333, 0.36999, 0.37])
    many = dense_output(ends, times)
    for i, T in enumerate(times):
        for got, one in zip(many, dense_output(ends, float(T)), strict=True):
            assert np.array_equal(got[i], one)


FIELDS = ("X", "Y", "theta", "NX", "NY", "kappa")


def _one_by_one(solver, T):
    """The rod at each time alone: a step's outputs through ``_output``, one by one."""
    solver.stepper.states_at = lambda times: [solver._output(t) for t in times]
    try:
        return [st for _, _, st in solver.solve(T)]
    finally:
        del solver.stepper.states_at


@pytest.mark.parametrize(
    "integrator, elements, dt",
    [("generalized-alpha", 12, 0.02), ("radau5", 8, 0.15), ("radau3", 7, 0.08)],
)
def test_a_step_s_outputs_at_once_are_each_output_alone(integrator, elements, dt):
    """The FE solver builds the outputs within a step at once (``Stepper.states_at``): each
    RodState, velocities included, is the one the output alone gives, bit for bit, at outputs
    inside steps and on step ends."""
    s = FESolver(ramp_problem(), elements=elements, time_step=dt, integrator=integrator)
    T = np.union1d(np.linspace(0.0, 2.0, 161), dt * np.arange(0, int(2.0 / dt) + 1))
    sizes, batch = [], s.stepper.states_at
    s.stepper.states_at = lambda times: sizes.append(len(times)) or batch(times)
    batched = [st for _, _, st in s.solve(T)]
    del s.stepper.states_at
    assert sizes and min(sizes) >= 3  # (a step's outputs at once where there are three)
    alone = _one_by_one(s, T)
    assert len(batched) == len(alone) == T.size
    assert np.abs(batched[-1].Y).max() > 1e-3  # (the rod moved)
    for a, b in zip(batched, alone, strict=True):
        assert a.T == b.T
        for name in FIELDS:
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.extra.keys() == b.extra.keys()  # (the rest state at T = 0 has none)
        for name in a.extra:
            assert np.array_equal(a.extra[name], b.extra[name]), name
