"""FESolver(adaptive=True): error control by the local error estimate of generalized-alpha.

References are fixed-step runs of the same discretization (8 elements) at a step 10-20 times
below the coarsest one compared, so only the time-discretization error is measured.
"""

import math

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

from fem.callbacks import SolverCallback
from fem.fe import FESolver
from fem.problem import RodProblem, SolverError
from fem.steppers.control import StepController
from fem.steppers.generalized_alpha import GeneralizedAlpha
from fem.steppers.registry import Integrator
from fem.steppers.scheme import Scheme
from tests.support.problems import dsmooth, problem, ramp_problem, smooth


def _ym(solver, times):
    return np.array([st.midpoint_deflection() for _, _, st in solver.solve(times)])


def protocol_problem(C1=2.0, C2=12.0, t1=0.5, t2=4.0, t3=4.3, end=4.8, delta=0.1, ups=2.0, Ek=0.3):
    """A protocol in miniature: spin up to C1 (below buckling), a long hold in which the rod
    comes to rest, then a fast ramp to C2 that buckles it."""

    def C(T):
        if T <= t1:
            return C1 * float(smooth(T / t1))
        if T <= t2:
            return C1
        return C1 + (C2 - C1) * float(smooth((T - t2) / (t3 - t2)))

    def E(T):
        if T <= t1:
            return Ek * C1 * float(dsmooth(T / t1))
        if t2 < T < t3:
            return Ek * (C2 - C1) * float(dsmooth((T - t2) / (t3 - t2)))
        return 0.0

    return RodProblem(
        support="cantilever",
        delta=delta,
        damping_number=ups,
        centrifugal_number=C,
        euler_number=E,
        omega_tstar=lambda T: math.sqrt(delta * C(T)),
        duration=end,
        breakpoints=(t1, t2, t3),
    )


def test_global_error_scales_as_the_tolerance_to_the_two_thirds():
    """The tolerance bounds the local error per step (third order), so the global error of a
    second-order scheme over a fixed interval grows like tol^(2/3): measured Ym errors 1.7e-4,
    3.8e-5, 8.4e-6 at tol 1e-5, 1e-6, 1e-7 (0.37-0.39 tol^(2/3)), slope 0.66."""
    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.5)
    ts = np.linspace(0.0, 1.5, 31)
    ref = _ym(FESolver(p, elements=8, time_step=5e-4), ts)
    tols = np.array([1e-5, 1e-6, 1e-7])
    errs, steps = [], []
    for tol in tols:
        s = FESolver(p, elements=8, time_step=0.01, adaptive=True, tolerance=tol)
        errs.append(np.max(np.abs(_ym(s, ts) - ref)))
        st = s.stats
        steps.append(st["steps"])
        assert st["min_step"] <= st["max_step"]
        assert st["rejected_snes"] == 0
    errs = np.array(errs)
    assert np.all(errs <= tols ** (2.0 / 3.0)), errs
    slope = np.polyfit(np.log(tols), np.log(errs), 1)[0]
    assert 0.55 < slope < 0.8, (slope, errs)
    assert steps[0] < steps[1] < steps[2]


def _shape(solver, times):
    """Positions and angle at every node and output: what the error estimate controls."""
    return np.array([np.r_[st.X, st.Y, st.theta] for _, _, st in solver.solve(times)])


def test_adaptive_needs_fewer_steps_than_fixed_steps_of_equal_accuracy():
    """Equal accuracy measured in what the controller controls, positions and angles at every
    node (the largest error is an angle's): on the protocol (spin-up, long hold, fast
    buckling ramp) adaptive steps need 0.48 (tol 1e-6) and 0.42 (tol 1e-7) of the solves of
    fixed steps of equal accuracy (errors 3.1e-4, 5.5e-5)."""
    p = protocol_problem()
    ts = np.linspace(0.0, p.duration, 25)
    ref = _shape(FESolver(p, elements=8, time_step=5e-4), ts)
    assert _ym(FESolver(p, elements=8, time_step=5e-4), ts)[-1] < -0.1  # it buckles
    fixed = {}
    for dt in (0.01, 0.005):
        s = FESolver(p, elements=8, time_step=dt)
        fixed[dt] = (np.max(np.abs(_shape(s, ts) - ref)), s.stats["steps"])
    # second order: halving the step divides the error by about 4 (measured 3.7)
    ratio = fixed[0.01][0] / fixed[0.005][0]
    assert 3.0 < ratio < 5.5, fixed
    e5, n5 = fixed[0.005]
    for tol in (1e-6, 1e-7):
        s = FESolver(p, elements=8, time_step=0.01, adaptive=True, tolerance=tol)
        err = np.max(np.abs(_shape(s, ts) - ref))
        work = s.stats["steps"] + s.stats["rejected_error"] + s.stats["rejected_snes"]
        n_equal = n5 * math.sqrt(e5 / err)  # the fixed step of equal accuracy, err ~ h^2
        assert work < 0.6 * n_equal, (tol, err, work, n_equal, fixed)
        assert s.stats["max_step"] > 10 * s.stats["min_step"]  # long steps in the hold


def test_breakpoints_are_hit_exactly_and_outputs_cut_no_step():
    p = problem(C=2.0, E=0.5, breakpoints=(0.6,))
    seen = []

    class StepEnds(SolverCallback):
        def on_step(self, info):
            seen.append(info.T)

    s = FESolver(
        p, elements=4, time_step=0.1, adaptive=True, tolerance=1e-4, callbacks=[StepEnds()]
    )
    outs = [0.0, 0.25, 0.7, 1.0]
    out = list(s.solve(outs))
    assert [T for _, T, _ in out] == outs
    assert [st.T for _, _, st in out] == outs
    for t in (0.6, 1.0):
        assert t in seen  # a step ends exactly there
    for t in (0.25, 0.7):
        assert t not in seen  # outputs are interpolated (dense output), they shorten no step
    assert max(seen) == 1.0
    assert s.stats["steps"] >= 4


def test_fixed_steps_stay_the_default():
    p = ramp_problem(Cmax=12.0, Tr=0.5, duration=0.6)
    ts = [0.0, 0.2, 0.6]

    def run(**kw):
        s = FESolver(p, elements=4, time_step=0.02, **kw)
        sts = [st for _, _, st in s.solve(ts)]
        return np.concatenate([np.r_[st.X, st.Y, st.theta, st.NX, st.NY] for st in sts]), s

    a, sa = run()
    b, sb = run(adaptive=False, tolerance=1e-2, min_step=1e-3, max_step=0.5)
    c, sc = run(adaptive=True, tolerance=1e-2)
    assert np.array_equal(a, b)
    # fixed: ceil(0.2 / 0.02) + 0.3 / 0.02 + 0.1 / 0.02 steps of equal length per interval
    assert sa.stats["steps"] == sb.stats["steps"] == 10 + 15 + 5
    assert sa.stats["rejected_error"] == 0
    assert sc.stats["steps"] != sa.stats["steps"]
    assert not np.array_equal(a, c)


def test_snes_failure_cuts_the_step_then_raises():
    p = problem(C=2.0, E=1.0)
    s = FESolver(
        p,
        elements=4,
        time_step=0.1,
        adaptive=True,
        max_step_halvings=2,
        petsc_options={
            "snes_max_it": 1,
            "snes_rtol": 1e-14,
            "snes_atol": 1e-12,
            "snes_stol": 1e-30,
        },
    )
    got = []
    with pytest.raises(SolverError) as err:
        for _, T, _ in s.solve([0.0, 0.3]):
            got.append(T)
    assert got == [0.0]
    e = err.value
    assert e.reason == "DIVERGED_MAX_IT" and e.step == 1
    assert e.T == pytest.approx(0.1 * StepController().snes_cut ** 2)
    assert e.residual is not None and e.residual > 0
    assert s.stats["rejected_snes"] == 3 and s.stats["snes_failures"] == 3


class _FlakyAlpha(GeneralizedAlpha):
    """generalized-alpha whose steps above 0.03 fail after their solve and commit."""

    def commit(self, h, T_new):
        super().commit(h, T_new)
        if h > 0.03:
            raise SolverError("forced failure", T=T_new, reason="FORCED")


def _flaky() -> Integrator:
    """The flaky stepper as an integrator of a study's own (the registry's interface)."""
    return Integrator(
        "flaky",
        2,
        False,
        "one-leg-1",
        False,
        lambda disc, physics, rho, opts, newton: _FlakyAlpha(
            disc, physics, Scheme(rho), opts, newton
        ),
    )


def test_snes_failure_is_recovered_by_a_shorter_step():
    """Solves with a step above 0.03 are made to fail (after a real solve, so the state is
    dirty): the controller cuts the step, the run completes, and matches an undisturbed run
    with the same step limit."""
    p = ramp_problem(Cmax=12.0, Tr=0.5, duration=0.6)
    ts = [0.0, 0.3, 0.6]
    s = FESolver(p, elements=4, time_step=0.1, adaptive=True, tolerance=1e-3, integrator=_flaky())
    y = _ym(s, ts)
    assert s.stats["rejected_snes"] >= 1
    assert s.stats["max_step"] <= 0.03
    ref = _ym(FESolver(p, elements=4, time_step=0.002), ts)
    assert np.max(np.abs(y - ref)) < 1e-3


@pytest.mark.parametrize(
    "kw",
    [
        dict(tolerance=0.0),
        dict(tolerance=-1.0),
        dict(min_step=0.0),
        dict(max_step=-1.0),
        dict(min_step=0.1, max_step=0.01),
    ],
)
def test_bad_arguments(kw):
    with pytest.raises(ValueError):
        FESolver(problem(C=1.0), elements=2, adaptive=True, **kw)


def _p2_laplacian(n_el: int):
    """Stiffness and mass of d2/dS2 on n_el uniform P2 elements, assembled by hand, with the
    vertex-midpoint-vertex dof order along S."""
    h = 1.0 / n_el
    Ke = np.array([[7, -8, 1], [-8, 16, -8], [1, -8, 7]]) / (3 * h)
    Me = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]]) * h / 30
    n = 2 * n_el + 1
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in range(n_el):
        i = [2 * e, 2 * e + 1, 2 * e + 2]
        K[np.ix_(i, i)] += Ke
        M[np.ix_(i, i)] += Me
    return K, M


def test_the_acoustic_branch_is_the_resolved_half_of_the_angles_spectrum():
    """The claim AcousticFilter rests on, measured: on 32 P2 elements clamped at both ends the
    N lowest discrete frequencies of d2/dS2 are within 3 % of k pi, every one above them is
    off by 8 % (7.98) or more; the filter's eigenvalues are the hand-assembled ones."""
    import scipy.linalg as sla

    from fem.steppers.control import AcousticFilter

    n_el = 32
    K, M = _p2_laplacian(n_el)
    free = slice(1, 2 * n_el)
    lam = sla.eigh(K[free, free], M[free, free], eigvals_only=True)
    k = np.arange(1, lam.size + 1)
    err = np.sqrt(lam) / (k * np.pi) - 1.0
    assert np.max(np.abs(err[:n_el])) < 0.03
    assert np.min(err[n_el:]) > 0.075
    s = FESolver(problem("arch", end_shortening=0.05), elements=n_el, adaptive=True)
    filt = s.stepper.angle_filter
    assert isinstance(filt, AcousticFilter) and filt.modes == n_el
    assert s.stats["angle_error_modes"] == n_el
    np.testing.assert_allclose(filt.eigenvalues, lam[:n_el], rtol=1e-9)


def test_the_acoustic_filter_keeps_the_rod_modes_and_drops_the_optical_ones():
    """Projection on the angles' dofs: smooth angle fields pass, the optical eigenvectors of
    the hand-assembled space (mapped to the solver's dof order by S) do not, twice is once,
    the clamped values stay zero."""
    import scipy.linalg as sla

    n_el = 16
    s = FESolver(problem("arch", end_shortening=0.05), elements=n_el, adaptive=True)
    filt = s.stepper.angle_filter
    S = s.disc.V_t.tabulate_dof_coordinates()[:, 0]
    low = np.sin(3 * np.pi * S) + 0.5 * np.sin(5 * np.pi * S)
    np.testing.assert_allclose(filt(low), low, atol=2e-3)
    K, M = _p2_laplacian(n_el)
    free = slice(1, 2 * n_el)
    _, vec = sla.eigh(K[free, free], M[free, free])
    order = np.argsort(S)  # solver dof of the i-th node along S
    for k in (n_el + 1, n_el + 4, 2 * n_el - 1):
        opt = np.zeros_like(S)
        opt[order[1:-1]] = vec[:, k - 1]
        assert np.linalg.norm(filt(opt)) < 1e-8 * np.linalg.norm(opt), k
    for k in (1, n_el // 2, n_el):
        ac = np.zeros_like(S)
        ac[order[1:-1]] = vec[:, k - 1]
        np.testing.assert_allclose(filt(ac), ac, atol=1e-8 * np.abs(ac).max())
    mixed = low + np.cos(40 * S)
    np.testing.assert_allclose(filt(filt(mixed)), filt(mixed), atol=1e-10)
    ends = np.isclose(S, 0.0) | np.isclose(S, 1.0)
    assert np.all(filt(mixed + 1.0)[ends] == 0.0)


@pytest.mark.parametrize("kw", [dict(adaptive=False), dict(adaptive=True, error_modes="all")])
def test_the_acoustic_filter_is_built_for_adaptive_runs_only(kw):
    s = FESolver(problem("arch", end_shortening=0.05), elements=8, **kw)
    assert s.stepper.angle_filter is None and s.stats["angle_error_modes"] == "all"


def test_an_unknown_error_modes_value_is_refused():
    with pytest.raises(ValueError, match="error_modes: 'optical'"):
        FESolver(problem(C=1.0), elements=2, adaptive=True, error_modes="optical")


@pytest.mark.parametrize("modes, expected", [("acoustic", 32), ("all", "all")])
def test_the_scene_key_error_modes_reaches_the_solver(modes, expected):
    from runs.run import make_solver
    from runs.scene import SCENES_DIR, load_scene

    scene = load_scene(SCENES_DIR / "arch.toml", [f"discretization.error_modes='{modes}'"])
    assert scene.discretization.adaptive and scene.discretization.elements == 32
    assert make_solver(scene, "fe").stats["angle_error_modes"] == expected
