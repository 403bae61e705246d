"""The loading protocol of the S.M.: smootherstep ramps, exact end values, smooth pre-load."""

import numpy as np
import pytest
from scipy.integrate import quad

from runs.scene.loading import Ramp, paper_protocol, smootherstep


def test_smootherstep_end_values_and_flat_ends():
    t0, t1, a0, a1 = 0.3, 0.4, 2.0, 7.0
    assert smootherstep(t0, t0, t1, a0, a1) == pytest.approx(a0, abs=1e-15)
    assert smootherstep(t1, t0, t1, a0, a1) == pytest.approx(a1, abs=1e-14)
    h = 1e-6
    slope_max = 1.875 * (a1 - a0) / (t1 - t0)  # S2' at the midpoint
    curv_max = 5.7735 * (a1 - a0) / (t1 - t0) ** 2  # max |S2''|, at u = (3 -+ sqrt 3)/6
    for t in (t0, t1):
        f = lambda s: float(smootherstep(s, t0, t1, a0, a1))  # noqa: E731
        # one-sided differences from inside the interval: first and second derivatives vanish
        sgn = 1.0 if t == t0 else -1.0
        d1 = (f(t + sgn * h) - f(t)) / h
        d2 = (f(t + 2 * sgn * h) - 2 * f(t + sgn * h) + f(t)) / h**2
        assert abs(d1) < 1e-6 * slope_max and abs(d2) < 1e-3 * curv_max
    # monotonic in between, and the midpoint value is the mean
    s = smootherstep(np.linspace(t0, t1, 101), t0, t1, a0, a1)
    assert np.all(np.diff(s) > 0)
    assert smootherstep(0.35, t0, t1, a0, a1) == pytest.approx(4.5, rel=1e-12)


@pytest.mark.parametrize("alpha, tj", [(1.5, 0.1), (10.0, 0.1), (5.0, 0.0)])
def test_ramp_reaches_target_exactly(alpha, tj):
    r = Ramp(t0=1.0, start=5.0, end=15.0, alpha=alpha, jerk_time=tj)
    assert r.duration == pytest.approx(10.0 / alpha + tj)
    assert float(r.omega(r.t1)) == pytest.approx(15.0, abs=1e-12)
    assert float(r.omega(r.t0)) == pytest.approx(5.0, abs=1e-12)


def test_omega_is_the_integral_of_domega():
    prog = paper_protocol(5.0, 15.0, 10.0, 0.1)
    pts = prog.breakpoints()
    for ta, tb in zip(pts, pts[1:], strict=False):
        integral = quad(lambda t: float(prog.domega(t)), ta, tb, epsabs=1e-13)[0]
        assert float(prog.omega(tb) - prog.omega(ta)) == pytest.approx(integral, abs=1e-11)
    assert float(prog.omega(prog.duration)) == pytest.approx(15.0, abs=1e-12)


def test_protocol_stages():
    prog = paper_protocol(5.0, 15.0, 2.5, jerk_time=0.1, preload_alpha=5.0, hold_time=2.0)
    pre_end = 5.0 / 5.0 + 0.1
    # pre-load ends at Omega_0 with zero acceleration, then holds for 2 s
    assert float(prog.omega(pre_end)) == pytest.approx(5.0, abs=1e-12)
    hold = np.linspace(pre_end, pre_end + 2.0, 50)
    assert np.allclose(prog.omega(hold), 5.0, atol=1e-12)
    assert np.allclose(prog.domega(hold[:-1]), 0.0)
    # the pre-load ramp starts smoothly too (our choice, documented): no step in dOmega
    assert float(prog.domega(1e-6)) < 1e-9
    assert float(prog.domega(0.5)) == pytest.approx(5.0)
    # main ramp at alpha, duration (15 - 5)/2.5 + 0.1
    t_ramp = pre_end + 2.0
    assert prog.duration == pytest.approx(t_ramp + 10.0 / 2.5 + 0.1)
    assert float(prog.domega(t_ramp + 1.0)) == pytest.approx(2.5)
    assert float(prog.omega(t_ramp + 1.0)) == pytest.approx(5.0 + 2.5 * (1.0 - 0.05))


def test_domega_is_continuous_at_every_breakpoint():
    prog = paper_protocol(5.0, 15.0, 10.0, 0.1)
    for tb in prog.breakpoints():
        a = float(prog.domega(tb - 1e-9))
        b = float(prog.domega(tb + 1e-9))
        assert abs(a - b) < 1e-6, tb


@pytest.mark.parametrize("jerk_time", [0.1, 0.0])
def test_scalar_fast_path_equals_the_array_formulas(jerk_time):
    """The solvers evaluate Omega at one float time per step through a plain-float path; it
    must give the array formulas' values everywhere, across every piece and breakpoint."""
    prog = paper_protocol(5.0, 15.0, 10.0, jerk_time=jerk_time)
    t = np.concatenate([np.linspace(-0.1, prog.duration + 0.2, 4001), prog.breakpoints()])
    w = np.array([prog.omega(float(x)) for x in t])
    dw = np.array([prog.domega(float(x)) for x in t])
    assert isinstance(prog.omega(1.0), float) and isinstance(prog.domega(1.0), float)
    assert np.abs(w - prog.omega(t)).max() < 1e-13
    assert np.abs(dw - prog.domega(t)).max() < 1e-12


# --- the arm angle phi = int Omega, and tabulated programs --------------------------------------


@pytest.mark.parametrize("jerk_time, final_hold", [(0.1, 0.5), (0.0, 0.0), (0.3, 1.0)])
def test_phi_is_the_exact_integral_of_omega(jerk_time, final_hold):
    prog = paper_protocol(5.0, 15.0, 10.0, jerk_time, hold_time=0.7, final_hold=final_hold)
    ts = np.concatenate([np.linspace(0.0, prog.duration, 41), prog.breakpoints()])
    for t in ts:
        ref = (
            quad(
                lambda s: float(prog.omega(s)),
                0.0,
                t,
                epsabs=1e-13,
                limit=200,
                points=[b for b in prog.breakpoints() if 0 < b < t] or None,
            )[0]
            if t
            else 0.0
        )
        assert prog.phi(float(t)) == pytest.approx(ref, abs=1e-11)
    assert np.allclose(prog.phi(ts), [prog.phi(float(t)) for t in ts], rtol=0, atol=1e-12)
    # a symmetric smootherstep ramp covers the mean of its end speeds times its duration
    pre = 5.0 / 5.0 + jerk_time
    assert prog.phi(pre) == pytest.approx(2.5 * pre, abs=1e-12)


def test_phi_of_a_constant_program():
    from runs.scene import load_scene

    prog = load_scene(None, ["loading.kind='constant'", "loading.omega=7.5"]).program()
    assert prog.phi(2.0) == pytest.approx(15.0, abs=1e-14)


def test_hermite_table_is_consistent_and_reproduces_the_callables():
    from runs.scene.tabulated import tabulate

    W = 12.0
    tab = tabulate(lambda t: W * (1 - np.exp(-t)), lambda t: W * np.exp(-t), 6.0)
    x = np.linspace(0.0, 6.0, 20001)
    assert np.abs(tab.omega(x) - W * (1 - np.exp(-x))).max() < 1e-8
    assert np.abs(tab.domega(x) - W * np.exp(-x)).max() < 1e-6
    assert np.abs(tab.phi(x) - W * (x + np.exp(-x) - 1)).max() < 1e-8
    # the table's dOmega is its Omega's derivative and its phi its integral, to round-off
    h = 1e-6
    xs = np.linspace(0.01, 5.99, 997)
    fd = (tab.omega(xs + h) - tab.omega(xs - h)) / (2 * h)
    assert np.abs(fd - tab.domega(xs)).max() < 1e-7
    assert np.abs((tab.phi(xs + h) - tab.phi(xs - h)) / (2 * h) - tab.omega(xs)).max() < 1e-7
    # the scalar path gives the array values
    for t in (0.0, 0.3, 2.0, 6.0):
        assert tab.omega(t) == pytest.approx(float(tab.omega(np.array([t]))[0]), abs=1e-14)
        assert tab.phi(t) == pytest.approx(float(tab.phi(np.array([t]))[0]), abs=1e-13)


def test_tabulate_keeps_a_declared_jump_of_domega():
    from runs.scene.tabulated import tabulate

    tab = tabulate(
        lambda t: np.where(t < 1.0, 5.0 * t, 5.0),
        lambda t: np.where(t < 1.0, 5.0, 0.0),
        3.0,
        breakpoints=[1.0],
    )
    assert 1.0 in tab.breakpoints()
    assert tab.domega(0.999) == pytest.approx(5.0) and tab.domega(1.0) == 0.0
    assert tab.phi(3.0) == pytest.approx(2.5 + 10.0, abs=1e-12)


@pytest.mark.parametrize(
    "omega, domega, where",
    [
        # a wrong factor: d/dt 12(1 - e^{-2t}) = 24 e^{-2t}, largest mismatch at t = 0
        (lambda t: 12.0 * (1 - np.exp(-2 * t)), lambda t: 12.0 * np.exp(-t), "[0, "),
        # an undeclared jump of dOmega at t = 1
        (
            lambda t: np.where(t < 1.0, 5.0 * t, 5.0),
            lambda t: np.where(t < 1.0, 5.0, 0.0),
            ", 1] s",
        ),
        # the sign
        (lambda t: np.sin(t), lambda t: -np.cos(t), "["),
    ],
)
def test_check_derivative_names_the_largest_mismatch_and_where(omega, domega, where):
    from runs.scene.tabulated import ProgramError, check_derivative

    with pytest.raises(ProgramError) as exc:
        check_derivative(omega, domega, 3.0)
    msg = str(exc.value)
    assert msg.startswith("domega is not the derivative of omega: the largest mismatch is over")
    assert where in msg and "allowed" in msg and "rad/s^2" in msg


def test_check_derivative_accepts_a_kink_of_domega():
    """sin^2 bump then 0: dOmega continuous, its derivative jumps (the extreme suite's program)."""
    from runs.scene.tabulated import check_derivative

    tau = 0.19
    check_derivative(
        lambda t: 8.0 * np.where(t < tau, np.sin(np.pi * t / tau) ** 2, 0.0),
        lambda t: 8.0 * np.pi / tau * np.where(t < tau, np.sin(2 * np.pi * t / tau), 0.0),
        3.0,
    )
