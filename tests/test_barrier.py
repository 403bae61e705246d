"""fem.barrier: the arch's wells, saddles and barrier at constant Omega, in the FE and the MoL.

Independent checks: the energies' gradients are the solvers' own static residuals (a wrong sign
or factor in V fails them), the unloaded elastica's buckling loads in the small-chi limit
(U ~ P_n chi: 4 pi^2, 80.763 and 16 pi^2 for modes 1, 2 and 3), the reflection symmetry, the
continuation in E (its unstable branch returns to E = 0 on the saddle), the mesh convergence
at the order of each discretization and the agreement of FE and MoL.
"""

import math

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from fem.barrier import (
    FEEnergy,
    MoLEnergy,
    _fe_continue,
    _fe_modes,
    _fe_state,
    _mol_state,
    fe_barrier,
    hold_problem,
    mol_barrier,
    reflect,
)
from fem.problem import RodProblem
from runs.scene import SCENES_DIR, load_scene

MODE2 = 8.986818916**2  # clamped-clamped column, antisymmetric mode: tan(k/2) = k/2


def _arch(**over):
    sc = load_scene(SCENES_DIR / "arch.toml", [f"{k}={v}" for k, v in over.items()])
    g = sc.groups()
    return sc.rod_problem(), float(g.centrifugal_number(sc.loading.omega_e))


@pytest.fixture(scope="module")
def shipped():
    """The shipped arch's problem, its C_e and its FE (32 P2) and MoL (N = 100) landscapes."""
    problem, C = _arch()
    return problem, C, fe_barrier(problem, C, elements=32), mol_barrier(problem, C, elements=100)


def test_fe_energy_gradient_is_the_static_residual(shipped):
    """dPi/dq (central differences of FEEnergy) = the FE static residual with N = 0."""
    from fem.static import StaticSystem

    problem, C, _, _ = shipped
    sysm = StaticSystem(problem, 8)
    energy = FEEnergy(problem, 8, 2, C)
    rng = np.random.default_rng(1)
    q = sysm.rest_guess()
    q[sysm.geometric] += 0.05 * rng.standard_normal(int(sysm.geometric.sum()))
    q[sysm.disc.idx_N] = 0.0
    F = sysm.residual(q, C, 0.0)
    for _ in range(3):
        d = np.zeros_like(q)
        d[sysm.geometric] = rng.standard_normal(int(sysm.geometric.sum()))
        eps = 1e-6
        fd = (
            energy.potential(_fe_state(sysm, q + eps * d))
            - energy.potential(_fe_state(sysm, q - eps * d))
        ) / (2 * eps)
        assert fd == pytest.approx(F @ d, rel=1e-6)


def test_fe_kinetic_and_bending_energy_match_the_energy_meter(shipped):
    """K and U from the nodal state equal fem.energy's assembled forms."""
    from fem.energy import EnergyMeter
    from fem.problem import Physics
    from fem.static import StaticSystem

    problem, C, _, _ = shipped
    sysm = StaticSystem(problem, 8)
    d = sysm.disc
    rng = np.random.default_rng(2)
    q = sysm.rest_guess()
    v = rng.standard_normal(d.idx_r.size)
    state = _fe_state(sysm, q)
    vv = v.reshape(-1, 2)[d.order_r]
    state.extra.update(velocity_X=vv[:, 0], velocity_Y=vv[:, 1])
    meter = EnergyMeter(d, Physics())
    d.w.x.array[:] = q
    meter.start(0.0, v)
    ref = meter.values()
    energy = FEEnergy(problem, 8, 2, C)
    assert energy.kinetic(state) == pytest.approx(ref["E_kinetic"], rel=1e-12)
    assert energy.bending(state) == pytest.approx(ref["E_bending"], rel=1e-12)


def test_mol_energy_gradient_is_the_static_residual(shipped):
    """dPi/dtheta_i (MoLEnergy) = h x the MoL static residual at P = Q = 0."""
    from fem.mol import MoLSolver

    problem, C, _, _ = shipped
    mol = MoLSolver(problem, elements=40)
    energy = MoLEnergy(problem, 40, C)
    rng = np.random.default_rng(3)
    x = np.concatenate([0.3 * rng.standard_normal(mol.n), [0.0, 0.0]])
    res = mol.static_residual(x, loads=(C, 0.0))[: mol.n]
    eps = 1e-6
    for i in (0, 7, 19, mol.n - 1):
        xp, xm = x.copy(), x.copy()
        xp[i] += eps
        xm[i] -= eps
        fd = (energy.potential(_mol_state(mol, xp)) - energy.potential(_mol_state(mol, xm))) / (
            2 * eps
        )
        assert fd == pytest.approx(mol.h * res[i], rel=1e-6, abs=1e-9)


def test_shipped_landscape_fe(shipped):
    """Equilibria to round-off, Morse indices 0, 1, 2, mirror pairs, the barrier's ordering."""
    _, C, b, _ = shipped
    eq = b.equilibria
    for e in eq.values():
        assert e.residual < 1e-10, e.name
    assert eq["home well"].unstable == eq["other well"].unstable == 0
    assert eq["asymmetric saddle"].unstable == eq["mirror saddle"].unstable == 1
    assert eq["symmetric"].unstable == 2
    for a, m in (("home well", "other well"), ("asymmetric saddle", "mirror saddle")):
        assert eq[a].energy == pytest.approx(eq[m].energy, abs=1e-10)
        assert eq[a].Ym == pytest.approx(-eq[m].Ym, abs=1e-12)
    assert b.saddle.name in ("asymmetric saddle", "mirror saddle")
    assert b.home.energy < b.saddle.energy < eq["symmetric"].energy
    assert b.height == pytest.approx(b.saddle.energy - b.home.energy)
    assert b.home.Ym > 0 > b.other.Ym


def test_fe_modes_are_the_stability_modules(shipped):
    """The tangent-space eigenvalues equal fem.stability's smallest ones (the same pencil)."""
    from fem.stability import smallest_eigenvalues
    from fem.static import StaticSystem

    problem, C, _, _ = shipped
    sysm = StaticSystem(problem, 32)
    q = _fe_continue(sysm, sysm.rest_guess(), C)
    mine = _fe_modes(sysm, sysm.jacobian(q, C, 0.0))[:3]
    theirs = np.sort(smallest_eigenvalues(sysm, q, C, 0.0, nev=3).real)
    assert mine == pytest.approx(theirs, rel=1e-8)


def test_separator_names_the_wells_and_vanishes_on_both_saddles(shipped):
    """phi = +1, -1 on the wells, 0 on both saddles; Ym is no such coordinate (saddle's Ym is
    most of the well's); the saddle is a strict local minimum of Pi on phi = 0."""
    _, _, fe, mol = shipped
    for b in (fe, mol):
        assert b.side(b.home.state) == pytest.approx(1.0)
        assert b.side(b.other.state) == pytest.approx(-1.0)
        assert abs(b.side(b.saddle.state)) < 1e-12
        assert abs(b.side(b.mirror.state)) < 1e-12
        assert b.side(reflect(b.home.state)) == pytest.approx(-1.0)
        assert b.separation < 0
        assert abs(b.saddle.Ym) > 0.5 * abs(b.home.Ym)


def test_fe_and_mol_landscapes_agree(shipped):
    """Barrier height and saddle eigenvalue, FE 32 P2 against MoL N = 100 (its O(h^2) error)."""
    _, _, fe, mol = shipped
    assert mol.height == pytest.approx(fe.height, rel=2e-3)
    assert mol.saddle.eigenvalues[0] == pytest.approx(fe.saddle.eigenvalues[0], rel=2e-3)
    assert mol.saddle.Ym == pytest.approx(fe.saddle.Ym, abs=1e-3)


def test_saddle_is_where_the_E_branch_returns(shipped):
    """Continuation in E at C_e: the home well's branch folds and its unstable part comes back
    to E = 0 on the asymmetric saddle (the barrier), not on the symmetric equilibrium."""
    from fem.continuation import LoadPath, trace
    from fem.static import StaticSystem

    problem, C, b, _ = shipped
    sysm = StaticSystem(problem, 32)
    q = _fe_continue(sysm, sysm.rest_guess(), C)
    br = trace(sysm, LoadPath("E", C0=C), q, 0.0, 400.0, ds=0.05, keep_states=True)
    assert [e.kind for e in br.events] == ["fold"]
    end = br.points[-1]
    assert end.p == 0.0 and end.stable is False
    energy = FEEnergy(problem, 32, 2, C)
    assert energy.potential(_fe_state(sysm, end.q)) == pytest.approx(b.energy, abs=1e-9)
    assert end.Ym == pytest.approx(b.saddle.Ym, abs=1e-9)


def test_barrier_converges_at_the_order_of_each_discretization():
    """FE P2: the saddle's energy at O(h^4); MoL: O(h^2); their limits agree."""
    problem, C = _arch()
    fe = [fe_barrier(problem, C, elements=n).energy for n in (8, 16, 32)]
    order_fe = math.log2((fe[1] - fe[0]) / (fe[2] - fe[1]))
    assert 3.5 < order_fe < 4.5
    mol = [mol_barrier(problem, C, elements=n).energy for n in (50, 100, 200)]
    order_mol = math.log2((mol[1] - mol[0]) / (mol[2] - mol[1]))
    assert 1.8 < order_mol < 2.2
    mol_limit = mol[2] + (mol[2] - mol[1]) / 3.0  # Richardson
    fe_limit = fe[2] + (fe[2] - fe[1]) / 15.0
    assert mol_limit == pytest.approx(fe_limit, abs=5e-5)


@pytest.mark.parametrize(
    "chi", [0.002, 0.004], ids=lambda c: f"chi{c}"
)  # small chi: the linear buckling loads
def test_unloaded_elastica_energies_are_the_buckling_loads_times_chi(chi):
    """At C = 0, U_n = P_n chi (1 + O(chi)): modes 1, 2, 3 of the clamped-clamped column."""

    def z(T):
        return 0.0

    problem = RodProblem(
        support="arch",
        delta=0.1,
        damping_number=0.0,
        centrifugal_number=z,
        euler_number=z,
        omega_tstar=z,
        duration=1.0,
        end_shortening=chi,
    )
    b = fe_barrier(problem, 0.0, elements=32)
    tol = 0.5 * chi  # the first correction: 0.19 chi (mode 2) to 0.26 chi (mode 3) relative
    assert b.home.energy / chi == pytest.approx(4 * np.pi**2, rel=tol)
    assert b.saddle.energy / chi == pytest.approx(MODE2, rel=tol)
    assert b.equilibria["symmetric"].energy / chi == pytest.approx(16 * np.pi**2, rel=tol)


def test_hold_problem_freezes_the_loads():
    problem, C = _arch()
    h = hold_problem(problem, C)
    for T in (0.0, 1.0, 7.0):
        assert h.loads(T) == (C, 0.0, pytest.approx(math.sqrt(problem.delta * C)))


def test_barrier_refuses_a_cantilever():
    from fem.static import straight_cantilever

    with pytest.raises(ValueError, match="support"):
        fe_barrier(straight_cantilever(0.1), 10.0, elements=8)
