"""FESolver: rest states, static equilibria against independent references, the time loop's
bookkeeping, PETSc options, conservation laws, and agreement with the MoL reference.

References are independent of the FE code: scipy ``solve_bvp`` of the static elastica
(``fem.references.static_reference``) and the MoL solver (``fem.mol``), which solves the
paper's theta-only integro-differential equation by finite differences and Radau.
"""

import math

from fem.petsc_init import PETSc

import numpy as np
import pytest
import ufl
from dolfinx import fem

from fem.callbacks import SolverCallback
from fem.fe import DEFAULT_PETSC_OPTIONS, FESolver
from fem.newton import NewtonPolicy
from fem.problem import RodProblem, SolverError, natural_shape
from fem.profile import Profile
from fem.references import static_reference, static_reference_path
from fem.spaces import ElementPair
from forms.rod import rotating_frame_energy
from tests.support.problems import problem, ramp_problem

# --- rest states -------------------------------------------------------------------------------


@pytest.mark.parametrize("kappa0", [Profile.constant(2.0), Profile.linear(-1.0, 3.0)])
def test_cantilever_rest_state_is_the_natural_shape_and_stays_at_rest(kappa0):
    p = problem(kappa0=kappa0)
    s = FESolver(p, elements=8, time_step=0.05)
    st = s.rest_state()
    X, Y, th = natural_shape(kappa0, st.S)
    # theta is linear or quadratic here, so P2 holds it exactly; X, Y are the discrete
    # equilibrium, within O(h^4) of the exact shape at the nodes
    np.testing.assert_allclose(st.theta, th, atol=1e-12)
    np.testing.assert_allclose(st.X, X, atol=2e-5)
    np.testing.assert_allclose(st.Y, Y, atol=2e-5)
    np.testing.assert_allclose(st.kappa, kappa0(st.S), atol=1e-10)
    assert np.max(np.abs(st.NX)) < 1e-10 and np.max(np.abs(st.NY)) < 1e-10
    # with no loads the rest state is a discrete equilibrium: nothing moves
    last = list(s.solve([0.0, 0.5]))[-1][2]
    np.testing.assert_allclose(last.X, st.X, atol=1e-11)
    np.testing.assert_allclose(last.Y, st.Y, atol=1e-11)


def test_arch_rest_state_against_bvp_and_exact_thrust():
    from fem.mol import arch_thrust_exact

    chi = 0.05
    s = FESolver(problem("arch", end_shortening=chi), elements=16)
    st = s.rest_state()
    ref = static_reference("arch", 0.0, 0.0, 0.1, chi=chi)(st.S)
    assert st.X[0] == pytest.approx(chi, abs=1e-14) and st.X[-1] == pytest.approx(1.0, abs=1e-14)
    assert np.max(np.abs(st.Y - ref[1])) < 1e-5  # measured 1e-6 at 16 elements
    assert st.midpoint_deflection() > 0.1  # buckled upwards, as the S.M.'s mode-1 guess
    # N is constant for the exact solution; the DG multiplier reproduces that to round-off
    _, NX, NY = s.multiplier_dofs()
    assert np.ptp(NX) < 1e-9 and np.max(np.abs(NY)) < 1e-9
    assert NX[0] == pytest.approx(ref[4, 0], rel=1e-4)
    assert NX[0] == pytest.approx(arch_thrust_exact(chi), rel=1e-4)  # N_X, i.e. compressive


# --- static equilibria and the failure mode of unstable pairs


@pytest.fixture(scope="module")
def postbuckled_reference():
    return static_reference_path("cantilever", 12.0, 0.5, 0.1)


def _quasistatic(pair=None, elements=16):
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
        p, elements=elements, pair=pair, petsc_options={"snes_rtol": 1e-12, "snes_atol": 1e-13}
    )
    return s, list(s.solve(np.linspace(0.0, 1.0, 13)))[-1][2]


def test_static_postbuckled_cantilever_against_bvp(postbuckled_reference):
    s, st = _quasistatic()
    y = postbuckled_reference(st.S)
    # tolerances from the measured errors (1.8e-6, 2.2e-6, 3.3e-5 rel.) with margin
    assert math.hypot(st.X[0] - y[0, 0], st.Y[0] - y[1, 0]) < 1e-5
    assert np.max(np.abs(st.theta - y[2])) < 2e-5
    Sn, NX, NY = s.multiplier_dofs()
    yn = postbuckled_reference(Sn)
    assert max(np.max(np.abs(NX - yn[4])), np.max(np.abs(NY - yn[5]))) < 1e-3
    assert st.tip()[1] < -0.5  # buckled in the direction of the Euler force (-y for E > 0)
    assert s.stats["snes_failures"] == 0


def test_unstable_pair_converges_to_a_wrong_answer_and_the_reference_check_catches_it(
    postbuckled_reference,
):
    """P2-P2-DG0: SNES reports convergence, the answer is wrong. Only the comparison with an
    independent solution sees it, so that comparison is what the tests above rely on."""
    s, st = _quasistatic(pair=ElementPair.parse("P2-P2-DG0"))
    assert s.stats["snes_failures"] == 0  # SNES was happy...
    y = postbuckled_reference(st.S)
    assert np.max(np.abs(st.X - y[0])) > 0.1  # ...and the answer is wrong


def test_quasistatic_has_no_dynamic_terms():
    p = problem(C=3.0, E=0.5, inertia=False, coriolis=False, damping=False)
    s = FESolver(p, elements=4)
    assert s.stepper is None
    assert {"inertia", "damping", "coriolis"}.isdisjoint(s.static_forms.terms)
    states = [st for _, _, st in s.solve([0.0, 1.0])]
    assert states[1].tip()[1] < 0.0 and "velocity_X" not in states[1].extra


# --- time loop bookkeeping ---------------------------------------------------------------------


def test_steps_land_on_breakpoints_and_outputs_are_dense():
    p = problem(C=2.0, E=0.5, breakpoints=(0.6,))
    s = FESolver(p, elements=4, time_step=0.1)
    out = list(s.solve([0.0, 0.25, 1.0]))
    assert [k for k, _, _ in out] == [0, 1, 2]
    assert [T for _, T, _ in out] == [0.0, 0.25, 1.0]
    assert [st.T for _, _, st in out] == [0.0, 0.25, 1.0]
    # the output at 0.25 is interpolated within a step, it cuts none: [0, 0.6]: 6 steps,
    # [0.6, 1]: 4 steps
    assert s.stats["steps"] == 10
    assert s.stats["min_step"] == pytest.approx(0.1)
    assert s.stats["newton_iterations"] >= s.stats["steps"]
    for key in ("wall_time", "assembly_time", "solve_time", "other_time"):
        assert s.stats[key] >= 0.0
    with pytest.raises(ValueError):
        list(s.solve([0.5, 0.25]))


def test_solver_error_carries_step_time_reason_and_earlier_states_stay_valid():
    p = problem(C=2.0, E=1.0)
    s = FESolver(
        p,
        elements=4,
        time_step=0.1,
        max_step_halvings=0,
        petsc_options={
            "snes_max_it": 1,
            "snes_rtol": 1e-14,
            "snes_atol": 1e-12,
            "snes_stol": 1e-30,
        },
    )
    got = []
    with pytest.raises(SolverError) as err:
        for k, T, st in s.solve([0.0, 0.3]):
            got.append((k, T, st))
    assert [T for _, T, _ in got] == [0.0]
    e = err.value
    assert e.step == 1 and e.T == pytest.approx(0.1) and e.reason == "DIVERGED_MAX_IT"
    assert e.residual is not None and e.residual > 0
    assert s.stats["snes_failures"] == 1
    assert np.all(np.isfinite(got[0][2].X))


def test_petsc_options_precedence():
    """The dict over the defaults; a solver's options never reach the next solver's SNES."""
    s = FESolver(problem(C=1.0), elements=4, petsc_options={"snes_max_it": 3, "snes_rtol": 1e-9})
    rtol, atol, stol, max_it = s.stepper.problem.solver.getTolerances()[:4]
    assert max_it == 3 and rtol == pytest.approx(1e-9)  # the dict beats the default
    assert stol == pytest.approx(DEFAULT_PETSC_OPTIONS["snes_stol"])  # default
    assert s.stepper.problem.solver.getKSP().getPC().getType() == "lu"
    other = FESolver(problem(C=1.0), elements=4)
    rtol, _, _, max_it = other.stepper.problem.solver.getTolerances()[:4]
    assert rtol == pytest.approx(DEFAULT_PETSC_OPTIONS["snes_rtol"])
    assert max_it == DEFAULT_PETSC_OPTIONS["snes_max_it"]
    # (left in the database for the first factorization, replaced by the next solver's)
    assert PETSc.Options().getReal("rod_snes_rtol") == pytest.approx(
        DEFAULT_PETSC_OPTIONS["snes_rtol"]
    )


# --- conservation: the Jacobi integral of the rotating frame --------------------------------------


def _jacobi_integral(s):
    """H = K + U + V of ``forms.rod`` (the rotating frame's energy) and int |v|^2: H is
    conserved without damping and Euler force (Coriolis does no work)."""
    d = s.disc
    v = fem.Function(d.V_r)
    r, th, _ = ufl.split(d.w)
    Hf = fem.form(rotating_frame_energy(d.coeffs, r, th, v, d.dx))
    D = fem.form(ufl.inner(v, v) * d.dx)

    def value():
        v.x.array[:] = s.stepper.velocity()
        return fem.assemble_scalar(Hf), fem.assemble_scalar(D)

    return value


@pytest.mark.parametrize("ups", [0.0, 0.8])
def test_energy_balance_rho_one(ups):
    """Sudden start at constant C (consistent initial acceleration), natural curvature 1.5: the
    Jacobi integral is conserved for Upsilon = 0 and decreases by Upsilon int int |v|^2 otherwise;
    the discrepancy is second order in the step. A wrong sign of the centrifugal (potential) or
    damping term, or a wrong initial acceleration, breaks it."""
    delta, C = 0.2, 4.0
    T_end = 1.0
    errs = []
    dts = (0.04, 0.02, 0.01, 0.005)
    for dt in dts:
        p = problem(C=C, E=0.0, delta=delta, ups=ups, kappa0=Profile.constant(1.5), euler=False)
        s = FESolver(p, elements=8, time_step=dt, rho_inf=1.0)
        val = None
        Hs, Ds = [], []
        for _, _, _ in s.solve(np.arange(0.0, T_end + 1e-12, dt)):
            if val is None:
                val = _jacobi_integral(s)
            H, Dv = val()
            Hs.append(H)
            Ds.append(Dv)
        Hs, Ds = np.array(Hs), np.array(Ds)
        diss = np.concatenate([[0.0], np.cumsum(0.5 * (Ds[1:] + Ds[:-1]) * dt)]) * ups
        balance = Hs - Hs[0] + diss
        kinetic = 0.5 * Ds.max()
        assert kinetic > 0.05  # it does move
        errs.append(np.max(np.abs(balance)) / kinetic)
    assert errs[-1] < 1e-4
    # the max over time of an oscillating error: local ratios scatter (2.2, 1.7, 2.0 measured)
    assert np.polyfit(np.log(dts), np.log(errs), 1)[0] > 1.8, errs


# --- against the MoL reference -----------------------------------------------------------------


def _ym(solver, times):
    return np.array([st.midpoint_deflection() for _, _, st in solver.solve(times)])


def test_cantilever_ramp_matches_mol():
    """Short smooth ramp through the buckling threshold: Ym(t) within 1e-3 of the MoL, same
    direction and onset. MoL at 80 intervals is within ~1e-4 of its own limit here."""
    from fem.mol import MoLSolver

    p = ramp_problem(Cmax=12.0, Tr=1.0, duration=1.0)
    ts = np.linspace(0.0, 1.0, 41)
    fe = _ym(FESolver(p, elements=24, time_step=0.005), ts)
    mol = _ym(MoLSolver(p, elements=80, rtol=1e-8, atol=1e-10), ts)
    assert np.max(np.abs(fe - mol)) < 1e-3
    assert np.sign(fe[-1]) == np.sign(mol[-1]) == -1.0
    onset = lambda y: ts[np.argmax(np.abs(y) > 0.05)]  # noqa: E731
    assert onset(fe) == onset(mol)


def test_coriolis_matters_and_matches_mol():
    """Large delta so that Coriolis is not negligible: the FE with and without Coriolis differ
    by much more than the FE-MoL difference (a sign error in the Coriolis term would show)."""
    from fem.mol import MoLSolver

    p = ramp_problem(
        Cmax=10.0, Tr=0.6, delta=0.8, ups=0.2, Ek=1.0, duration=1.0, kappa0=Profile.constant(1.0)
    )
    q = ramp_problem(
        Cmax=10.0,
        Tr=0.6,
        delta=0.8,
        ups=0.2,
        Ek=1.0,
        duration=1.0,
        kappa0=Profile.constant(1.0),
        coriolis=False,
    )
    ts = np.linspace(0.0, 1.0, 21)
    fe = _ym(FESolver(p, elements=16, time_step=0.005), ts)
    fe_nc = _ym(FESolver(q, elements=16, time_step=0.005), ts)
    mol = _ym(MoLSolver(p, elements=60, rtol=1e-8, atol=1e-10), ts)
    diff = np.max(np.abs(fe - mol))
    assert diff < 1e-3
    assert np.max(np.abs(fe - fe_nc)) > 20 * diff


def _arch_problem(duration=None):
    """The arch scene (chi = 0.05, delta = 0.138, Upsilon = 1.07) with 0.3 s holds; it snaps
    under the Euler force at T = 2.62 (both solvers)."""
    from dataclasses import replace
    from pathlib import Path

    from runs.scene import load_scene

    sc = load_scene(
        Path(__file__).parent.parent / "runs" / "scenes" / "arch.toml",
        ["loading.hold_time=0.3", "loading.final_hold=0.3"],
    )
    p = sc.rod_problem()
    return p if duration is None else replace(p, duration=duration)


def test_arch_preload_matches_mol():
    """Arch during the pre-load ramp (C to 60, E = 13): Ym within 1e-3 of the MoL (whose own
    error at 40 intervals is about 3e-4 here)."""
    from fem.mol import MoLSolver

    p = _arch_problem(duration=1.2)
    ts = np.linspace(0.0, 1.2, 25)
    fe = _ym(FESolver(p, elements=16, time_step=0.005, rho_inf=0.5), ts)
    mol = _ym(MoLSolver(p, elements=40, rtol=1e-8, atol=1e-10), ts)
    assert np.max(np.abs(fe - mol)) < 1e-3
    assert fe[-1] < fe[0]  # the loads flatten it


def test_arch_snaps_through_with_rho_half():
    """The whole shortened arch protocol at the scene's step (2 ms = 3.35e-3 t*): with
    rho_inf = 0.5 the FE passes the snap (at T = 2.62, as the MoL) without a failed solve.
    (Every rho_inf does with the one-leg form: tests/test_snap_through.py.)"""
    p = _arch_problem()
    ts = np.linspace(0.0, p.duration, 200)
    s = FESolver(p, elements=32, time_step=3.35e-3, rho_inf=0.5)
    ym = _ym(s, ts)
    assert s.stats["snes_failures"] == 0
    assert ym[0] > 0.13 and ym[-1] < -0.05
    assert ts[np.argmax(ym < 0.0)] == pytest.approx(2.62, abs=0.02)


# --- full protocols (slow): the scenes of runs/scenes against the MoL ---------------------------

CANTILEVER_SCENES = (
    "cantilever_straight",
    "cantilever_curved_plus",
    "cantilever_curved_minus",
    "cantilever_tapered",
)


@pytest.mark.slow
@pytest.mark.parametrize("name", CANTILEVER_SCENES)
def test_protocol_scene_matches_mol(name):
    """The shipped cantilever scenes, whole protocol, both solvers at the scene resolution
    (100 elements / intervals, FE at the scene's 1 ms step, rho_inf = 0.8): Ym(t) within 1e-3;
    same buckling direction and onset (|Ym| > 0.05) to within one output interval."""
    from pathlib import Path

    from fem.mol import MoLSolver
    from runs.scene import load_scene

    sc = load_scene(Path(__file__).parent.parent / "runs" / "scenes" / f"{name}.toml")
    p = sc.rod_problem()
    dt = sc.discretization.time_step / sc.groups().t_star
    ts = np.linspace(0.0, p.duration, 801)
    fe = _ym(FESolver(p, elements=100, time_step=dt, rho_inf=0.8), ts)
    mol = _ym(MoLSolver(p, elements=100, rtol=1e-8, atol=1e-10), ts)
    assert np.max(np.abs(fe - mol)) < 1e-3
    assert np.sign(fe[-1]) == np.sign(mol[-1])
    i_fe, i_mol = np.argmax(np.abs(fe) > 0.05), np.argmax(np.abs(mol) > 0.05)
    assert abs(int(i_fe) - int(i_mol)) <= 1


@pytest.mark.slow
def test_arch_snap_matches_mol():
    """The arch snaps under the Euler force (holds shortened to 0.3 s). Before the snap Ym
    agrees within 1e-3; the snap happens at the same time (Ym changes sign within 0.01 t*)
    and both end snapped. After the snap the inextensible arch is arrested violently (N spikes
    of several hundred, sub-1e-3 t* dynamics): the MoL takes ~1.5e5 Radau steps there, the FE
    needs rho_inf = 0.5 and a step ~5e-4; Ym there is not compared pointwise. (MoL at 40
    intervals: about 13 minutes.)"""
    from fem.mol import MoLSolver

    p = _arch_problem()
    ts = np.linspace(0.0, p.duration, 400)
    fe = _ym(FESolver(p, elements=32, time_step=5e-4, rho_inf=0.5), ts)
    mol = _ym(MoLSolver(p, elements=40, rtol=1e-8, atol=1e-10), ts)
    i_fe, i_mol = int(np.argmax(fe < 0.0)), int(np.argmax(mol < 0.0))
    assert fe[i_fe] < 0 and mol[i_mol] < 0
    assert abs(ts[i_fe] - ts[i_mol]) < 0.01
    pre = ts < ts[min(i_fe, i_mol)] - 0.15
    assert np.max(np.abs(fe[pre] - mol[pre])) < 1e-3
    assert fe[-1] < -0.05 and mol[-1] < -0.05


def _protocol_start(petsc_options):
    """The first 0.05 s of the straight protocol (a straight start at zero load)."""
    from runs.verification.reference import case_scene

    sc = case_scene("straight_alpha10", [])
    g = sc.groups()
    s = FESolver(
        sc.rod_problem(), elements=8, time_step=2e-3 / g.t_star, petsc_options=petsc_options
    )
    Y = np.array([st.Y for _, _, st in s.solve(np.linspace(0.0, 0.05, 6) / g.t_star)])
    return s, Y


def test_zero_pivot_in_the_default_lu_falls_back_to_mumps():
    """PETSc's LU does not pivot; in RCM order the straight start has a zero pivot. With the
    solver type left to the default, the solve is repeated with MUMPS and gives MUMPS's answer;
    chosen explicitly, the failure is reported, not papered over."""
    s, Y = _protocol_start({"pc_factor_mat_ordering_type": "rcm"})
    assert s.stats["lu_fallbacks"] >= 1
    _, Y_mumps = _protocol_start({"pc_factor_mat_solver_type": "mumps"})
    assert np.abs(Y - Y_mumps).max() < 1e-12
    _, Y_default = _protocol_start({})  # natural order: no zero pivot, no fallback
    assert np.abs(Y_default - Y_mumps).max() < 1e-12
    with pytest.raises(SolverError, match="DIVERGED_LINEAR_SOLVE"):
        _protocol_start(
            {"pc_factor_mat_solver_type": "petsc", "pc_factor_mat_ordering_type": "rcm"}
        )


@pytest.mark.parametrize("case", ["curved_plus_alpha10", "arch_snap"])
def test_lean_snes_callbacks_agree_with_dolfinx_generic_ones(case):
    """fem.newton replaces DOLFINx's SNES callbacks by lean ones without the Dirichlet
    lifting (every iterate satisfies the clamp values); the states must agree to round-off, for the
    cantilever and for the arch, whose inner clamp sits at X = chi."""
    from runs.verification.reference import case_scene

    sc = case_scene(case, [])
    g = sc.groups()
    times = np.linspace(0.0, 0.6, 7) / g.t_star

    def run(lean):
        # full Newton in both: DOLFINx's callbacks assemble the matrix at every iteration
        s = FESolver(
            sc.rod_problem(),
            elements=8,
            time_step=2e-3 / g.t_star,
            rho_inf=0.5,
            newton=NewtonPolicy(chord=False, lean_callbacks=lean),
        )
        return np.array([np.concatenate([st.X, st.Y, st.NX]) for _, _, st in s.solve(times)])

    lean, generic = run(True), run(False)
    assert np.abs(lean).max() > 0.1
    # (the arch's first rest-state Newton step differs; both converge to the SNES tolerance)
    assert np.abs(lean - generic).max() < 1e-10 * np.abs(generic).max()


def _arch_start(reuse: bool, step_max_it: int | None = None):
    """The arch through the first 0.4 s of its protocol, with or without the chord Newton."""
    from runs.verification.reference import case_scene

    sc = case_scene("arch_snap", [])
    g = sc.groups()
    s = FESolver(
        sc.rod_problem(),
        elements=8,
        time_step=1e-2 / g.t_star,
        rho_inf=0.8,
        max_step_halvings=0,
        newton=NewtonPolicy(chord=reuse),
    )
    if step_max_it is not None:  # the dynamic steps only (the rest state needs three)
        s.stepper.problem.solver.setTolerances(max_it=step_max_it)
    times = np.linspace(0.0, 0.4, 5) / g.t_star
    return s, np.array([np.concatenate([st.X, st.Y, st.NX]) for _, _, st in s.solve(times)])


def test_chord_newton_within_a_step_converges_to_the_full_newton_answer():
    """NewtonPolicy.chord: the step's Newton matrix is assembled at its first iteration only.
    It changes the path to the SNES tolerance, not the answer: the states agree with full
    Newton to the tolerance (rtol 1e-8); it takes more, cheaper iterations."""
    chord, a = _arch_start(True)
    full, b = _arch_start(False)
    assert np.abs(a - b).max() < 1e-7 * np.abs(b).max()
    assert chord.stats["newton_iterations"] > full.stats["newton_iterations"]
    assert chord.stats["jacobian_refreshes"] == 0


def test_a_step_that_fails_with_the_reused_matrix_is_repeated_with_a_fresh_one():
    """With the steps' SNES limited to two iterations the chord iteration cannot converge where
    full Newton does: each such step is repeated with a fresh matrix at every iteration,
    counted in the stats, and the run is the full-Newton run, without a failure or a cut."""
    chord, a = _arch_start(True, step_max_it=2)
    full, b = _arch_start(False, step_max_it=2)
    assert chord.stats["jacobian_refreshes"] > 0
    assert full.stats["jacobian_refreshes"] == 0
    assert chord.stats["snes_failures"] == full.stats["snes_failures"] == 0
    assert chord.stats["step_halvings"] == full.stats["step_halvings"] == 0
    assert np.abs(a - b).max() < 1e-7 * np.abs(b).max()


# --- callbacks, typed state and checkpoints ----------------------------------------------------


class _Recorder(SolverCallback):
    def __init__(self):
        self.steps, self.outputs = [], []

    def on_step(self, info):
        self.steps.append((info.step, info.T, info.h, info.solver.stepper.velocity().copy()))

    def on_output(self, k, T, state):
        self.outputs.append((k, T, state.Y.copy()))


@pytest.mark.parametrize("kw", [{}, {"adaptive": True}, {"integrator": "radau5"}])
def test_callbacks_see_every_accepted_step_and_every_output(kw):
    rec = _Recorder()
    p = ramp_problem(Cmax=12.0, Tr=0.5, duration=0.6)
    s = FESolver(p, elements=4, time_step=0.05, callbacks=[rec], **kw)
    times = [0.0, 0.13, 0.4, 0.6]
    out = list(s.solve(times))
    assert [st[0] for st in rec.steps] == list(range(1, s.stats["steps"] + 1))
    assert rec.steps[-1][1] == pytest.approx(0.6)
    assert sum(h for _, _, h, _ in rec.steps) == pytest.approx(0.6)
    assert [(k, T) for k, T, _ in rec.outputs] == [(k, T) for k, T, _ in out]
    assert all(
        np.array_equal(y, st.Y) for (_, _, y), (_, _, st) in zip(rec.outputs, out, strict=True)
    )
    plain = [st.Y for _, _, st in FESolver(p, elements=4, time_step=0.05, **kw).solve(times)]
    assert all(np.array_equal(a, st.Y) for a, (_, _, st) in zip(plain, out, strict=True))


def test_a_callback_must_be_a_solver_callback():
    with pytest.raises(TypeError, match="callbacks: .* is not a fem.callbacks.SolverCallback"):
        FESolver(problem(C=1.0), elements=2, callbacks=[print])


@pytest.mark.parametrize(
    "kw",
    [{}, {"adaptive": True}, {"integrator": "radau5"}, {"integrator": "midpoint"}],
)
def test_save_is_frozen_and_a_resumed_run_is_bit_for_bit_the_uninterrupted_one(kw):
    from dataclasses import FrozenInstanceError

    p = ramp_problem(Cmax=12.0, Tr=0.5, duration=0.6)
    times = np.linspace(0.0, 0.6, 9)
    s = FESolver(p, elements=4, time_step=0.03, **kw)
    full, ck = [], None
    for k, _, st in s.solve(times):
        full.append(np.concatenate([st.X, st.Y, st.NX]))
        if k == 3:
            ck = s.checkpoint()
            saved = s.stepper.save()
            with pytest.raises(FrozenInstanceError):
                saved.n_scale = 2.0
    s2 = FESolver(p, elements=4, time_step=0.03, **kw)
    resumed = [np.concatenate([st.X, st.Y, st.NX]) for _, _, st in s2.solve(times, resume=ck)]
    assert all(np.array_equal(a, b) for a, b in zip(full[4:], resumed, strict=True))


def test_a_checkpoint_without_a_scheme_tag_is_refused():
    p = ramp_problem(Cmax=12.0, Tr=0.5, duration=0.6)
    s = FESolver(p, elements=4, time_step=0.05)
    times = [0.0, 0.3, 0.6]
    for k, _, _ in s.solve(times):
        if k == 1:
            ck = s.checkpoint()
    del ck["scheme"]
    with pytest.raises(ValueError, match="is from scheme None, this solver's is 'one-leg-1'"):
        list(FESolver(p, elements=4, time_step=0.05).solve(times, resume=ck))


def test_scalar_constants_set_what_the_forms_assemble():
    """fem.constants.ScalarConstants writes into the Constants' own values: an assembled form
    sees each new value, Constant.value reads it back, and a non-scalar is refused."""
    from mpi4py import MPI

    from dolfinx import mesh

    from fem.constants import ScalarConstants

    msh = mesh.create_unit_interval(MPI.COMM_WORLD, 4)
    a, b = fem.Constant(msh, 0.0), fem.Constant(msh, 0.0)
    form = fem.form((a + 10.0 * b) * ufl.dx(domain=msh))
    both = ScalarConstants(a, b)
    for x, y in ((1.5, 0.25), (-3.0, 7.0)):
        both.set(x, y)
        assert fem.assemble_scalar(form) == pytest.approx(x + 10.0 * y, rel=1e-15)
        assert (float(a.value), float(b.value)) == (x, y) == (both.get(0), both.get(1))
    with pytest.raises(ValueError, match="scalar"):
        ScalarConstants(fem.Constant(msh, np.zeros(2)))
