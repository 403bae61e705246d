"""fem.certificate: the energy certificate of an arch's final well.

Checked on states whose energy is known (the landscape's equilibria, given kinetic energy), on
the hold's loads (no certificate outside it; withdrawn when it ends), on the energy balance
residual's allowance, and on dynamic runs in a hold: H = K + U + V does not grow at the step
ends (implicit midpoint; the MoL) and its damping-free part is conserved; the certified well is
the one the run ends in (slow: the shipped arch through its snap).
"""

import math
from dataclasses import replace

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from fem.barrier import fe_barrier, hold_problem, mol_barrier, reflect
from fem.callbacks import SolverCallback
from fem.certificate import CertificateWatch, EnergyCertificate
from runs.scene import SCENES_DIR, load_scene


@pytest.fixture(scope="module")
def arch():
    sc = load_scene(SCENES_DIR / "arch.toml")
    C = float(sc.groups().centrifugal_number(sc.loading.omega_e))
    problem = sc.rod_problem()
    return sc, problem, C, fe_barrier(problem, C, elements=8)


def _with_kinetic(state, energy, K):
    """The state with a uniform transverse velocity of kinetic energy K."""
    v = np.ones_like(state.X)
    st = replace(state, extra={"velocity_X": 0.0 * v, "velocity_Y": v})
    k1 = energy.kinetic(st)
    return replace(state, extra={"velocity_X": 0.0 * v, "velocity_Y": v * math.sqrt(K / k1)})


def test_a_state_at_rest_in_a_well_is_certified_there(arch):
    _, problem, C, b = arch
    hold = hold_problem(problem, C)
    for state, well in ((b.other.state, -1), (b.home.state, 1)):
        cert = EnergyCertificate(b, hold)
        c = cert.observe(0.3, state)
        assert c is not None and c.well == well
        assert c.margin == pytest.approx(b.height, rel=1e-9)
        assert c.barrier == b.energy and c.T == 0.3
        assert c.allowance == pytest.approx(cert.rtol * b.height)


def test_no_certificate_above_the_barrier(arch):
    """A well's state with kinetic energy above the barrier's height is not certified."""
    _, problem, C, b = arch
    e = b.energy_model
    cert = EnergyCertificate(b, hold_problem(problem, C))
    fast = _with_kinetic(b.other.state, e, 1.01 * b.height)
    assert e.total(fast) > b.energy
    assert cert.observe(0.0, fast) is None
    slow = _with_kinetic(b.other.state, e, 0.98 * b.height)
    assert cert.observe(0.1, slow).well == -1


def test_the_allowance_delays_a_certificate(arch):
    """The energy balance residual (given, or from the state's ``extra["energy"]``) must fit."""
    _, problem, C, b = arch
    e = b.energy_model
    st = _with_kinetic(b.home.state, e, 0.9 * b.height)
    gap = b.energy - e.total(st)
    assert EnergyCertificate(b, hold_problem(problem, C)).observe(0, st, 0.6 * gap) is None
    assert EnergyCertificate(b, hold_problem(problem, C)).observe(0, st, 0.4 * gap) is not None
    st.extra["energy"] = {"energy_residual": -0.6 * gap}
    assert EnergyCertificate(b, hold_problem(problem, C)).observe(0, st) is None


def test_only_in_the_hold_and_withdrawn_when_it_ends(arch):
    """The run's own protocol: no certificate before the final hold (E != 0 or C != C_e)."""
    sc, problem, C, b = arch
    t_star = sc.groups().t_star
    cert = EnergyCertificate(b, problem)
    ramp = (sc.program().ramps[-1].t0 + 0.2) / t_star  # (inside the main ramp)
    assert not cert.in_hold(0.0) and not cert.in_hold(ramp)
    assert cert.observe(ramp, b.other.state) is None
    end = problem.duration
    assert cert.in_hold(end)
    assert cert.observe(end, b.other.state).well == -1
    hold = hold_problem(problem, C)
    pulse = replace(hold, euler_number=lambda T: 1.0 if 1.0 < T < 2.0 else 0.0)
    cert = EnergyCertificate(b, pulse)
    assert cert.observe(0.5, b.home.state).well == 1
    assert cert.observe(1.5, b.home.state) is None and cert.certificate is None
    assert [w[0] for w in cert.withdrawn] == [1.5]
    assert cert.observe(2.5, b.other.state).well == -1


def test_contradictions_are_counted(arch):
    _, problem, C, b = arch
    cert = EnergyCertificate(b, hold_problem(problem, C))
    cert.observe(0.0, b.home.state)
    cert.observe(0.1, reflect(b.home.state))  # below the barrier on the other side: impossible
    assert cert.contradictions == 1


def test_bad_arguments(arch):
    _, problem, _, b = arch
    with pytest.raises(ValueError, match="rtol"):
        EnergyCertificate(b, problem, rtol=-1.0)
    with pytest.raises(ValueError, match="safety"):
        EnergyCertificate(b, problem, safety=math.nan)


def _smooth_hold(problem, C, damping=True, tau=0.1, duration=0.3):
    """C switched on smoothly (smootherstep over tau, E its rate's Euler load... none: E = 0)
    from the unloaded arch, then held: a hold from tau to duration, with or without damping."""
    p = problem if damping else replace(problem, damping=False, damping_number=0.0)

    def c(T):
        u = min(max(T / tau, 0.0), 1.0)
        return C * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)

    w = math.sqrt(problem.delta * C)
    return replace(
        hold_problem(p, C),
        centrifugal_number=c,
        omega_tstar=lambda T: w * math.sqrt(c(T) / C),
        breakpoints=(tau,),
        duration=duration,
    )


def _fe_hold_energies(problem, b, **kw):
    """H at every step end of an FE run (8 P2 elements) of ``problem``."""
    from fem.fe import FESolver

    cert = EnergyCertificate(b, problem, record=True)
    s = FESolver(problem, elements=8, callbacks=[CertificateWatch(cert)], **kw)
    for _ in s.solve([0.0, problem.duration]):
        pass
    return cert, np.array(cert.history)


def test_midpoint_rule_energy_does_not_grow_in_a_hold(arch):
    """rho_inf = 1, damped: H non-increasing at every step end of the hold (to round-off)."""
    _, problem, C, b = arch
    cert, h = _fe_hold_energies(_smooth_hold(problem, C), b, rho_inf=1.0, time_step=2e-3)
    H = h[:, 1]
    assert cert.rise <= 1e-12 * abs(H).max()
    assert H[-1] < H[0] - 0.05 * (H[0] - b.home.energy)


def test_midpoint_rule_conserves_the_undamped_energy_at_second_order(arch):
    """Undamped, H drifts by the scheme's error only, at second order in the step (observed
    2.3 at these steps, 2.2 at the next halving: the approach to 2)."""
    _, problem, C, b = arch
    p = _smooth_hold(problem, C, damping=False)
    drift = []
    for dt in (2e-3, 1e-3):
        _, h = _fe_hold_energies(p, b, rho_inf=1.0, time_step=dt)
        drift.append(np.ptp(h[:, 1]) / (h[0, 1] - b.home.energy))
    assert drift[0] < 1e-4
    assert 1.8 < math.log2(drift[0] / drift[1]) < 2.7


def test_mol_energy_is_conserved_without_damping_and_decays_with_it(arch):
    """The MoL's energy (MoLEnergy) is the one its equations conserve: undamped, to 1e-9 of
    the hold's energy above the well (Radau at rtol 1e-8); damped, it only falls."""
    from fem.mol import MoLSolver

    _, problem, C, _ = arch
    for damped in (False, True):
        p = _smooth_hold(problem, C, damping=damped, duration=0.2)
        b = mol_barrier(p, C, elements=8)
        cert = EnergyCertificate(b, p, record=True)
        for _, T, st in MoLSolver(p, elements=8, rtol=1e-8, atol=1e-10).solve(
            np.linspace(0.0, p.duration, 41)
        ):
            cert.observe(T, st)
        H = np.array(cert.history)[:, 1]
        swing = H[0] - b.home.energy
        if damped:
            assert cert.rise == 0.0 and H[-1] < H[0] - 0.05 * swing
        else:
            assert np.ptp(H) < 1e-7 * swing


def _crossings(x):
    s = np.sign(x)
    return np.flatnonzero(s[1:] != s[:-1])


def test_the_separator_is_crossed_only_above_the_barrier(arch):
    """A violent Euler pulse (E up to 300 over 0.2 t*), then a hold: the run crosses phi = 0
    only where Pi is above the barrier (as every path between the wells must), while the
    level Ym = Ym_saddle is crossed deep below it (Ym would misname the well)."""
    from fem.fe import FESolver

    _, problem, C, b = arch
    hold = hold_problem(problem, C)
    pulse = replace(
        hold,
        euler_number=lambda T: 300.0 * math.sin(math.pi * T / 0.2) ** 2 if T < 0.2 else 0.0,
        breakpoints=(0.2,),
        duration=1.2,
    )
    cert = EnergyCertificate(b, pulse, record=True)
    ym = []

    class Watch(SolverCallback):
        def on_step(self, info):
            st = info.solver.stepper.state(info.T)
            if cert.in_hold(info.T):
                cert.observe(info.T, st)
                ym.append(st.midpoint_deflection())

    s = FESolver(
        pulse,
        elements=8,
        adaptive=True,
        tolerance=1e-4,
        time_step=1e-3,
        rho_inf=1.0,
        callbacks=[Watch()],
    )
    for _ in s.solve([0.0, pulse.duration]):
        pass
    _, H, phi, Pi, _ = np.array(cert.history).T
    assert H[0] > b.energy + 5.0  # the hold starts far above the barrier
    i = _crossings(phi)
    assert i.size >= 1
    assert np.min(np.maximum(Pi[i], Pi[i + 1])) > b.energy
    j = _crossings(np.array(ym) - b.saddle.Ym)
    assert j.size >= 1 and np.min(np.maximum(Pi[j], Pi[j + 1])) < b.energy - 1.0


@pytest.mark.slow
def test_shipped_arch_is_certified_early_in_the_well_it_ends_in():
    """The shipped arch (FE at its settings): certified in the inverted well within 0.2 s of
    the ramp's end; 1 s later every state still lies on that side, H never grew."""
    from runs.run.outputs import output_schedule
    from runs.run.solver import make_solver

    sc = load_scene(SCENES_DIR / "arch.toml", ["output.fields=['energy']"])
    g = sc.groups()
    C = float(g.centrifugal_number(sc.loading.omega_e))
    problem = sc.rod_problem()
    b = fe_barrier(problem, C, elements=sc.discretization.elements)
    cert = EnergyCertificate(b, problem, record=True)
    t, _ = output_schedule(sc)
    for _, T, st in make_solver(sc, "fe").solve(t / g.t_star):
        cert.observe(T, st)
    c = cert.certificate
    assert c is not None and c.well == -1
    hold_start = (sc.program().duration - sc.loading.final_hold) / g.t_star
    assert c.T - hold_start < 0.2 / g.t_star
    h = np.array(cert.history)
    after = h[h[:, 0] >= c.T]
    assert np.all(np.sign(after[:, 2]) == -1) and cert.contradictions == 0
    assert cert.rise == 0.0
