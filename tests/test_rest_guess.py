"""The one rest-state guess (``fem.problem.rest_guess``) that the FE solver and the static system
share: both clamps exact, and the arch's rest state the same discrete equilibrium as before.

The FE solver's lean SNES callbacks assume that every iterate carries the Dirichlet values. The
FE copy of the arch guess used to start from X = S, which breaks the inner clamp X(0) = chi: its
first Newton update then ignored the clamp's coupling (no lifting) and the rest solve took 6
iterations instead of 3, converging to the same equilibrium all the same.
"""

import numpy as np
import pytest

from fem.problem import RodProblem, rest_guess

TIGHT = {"snes_rtol": 1e-14, "snes_atol": 1e-12, "snes_stol": 1e-16, "snes_max_it": 50}


def arch(chi):
    def z(T):
        return 0.0

    return RodProblem(
        support="arch",
        delta=0.1,
        damping_number=0.5,
        centrifugal_number=z,
        euler_number=z,
        omega_tstar=z,
        duration=1.0,
        end_shortening=chi,
    )


@pytest.mark.parametrize("chi", [0.05, 0.1, 0.3, 0.7])
def test_arch_guess_holds_both_clamps_exactly(chi):
    g = rest_guess(arch(chi), np.array([0.0, 0.25, 0.5, 0.75, 1.0]))
    assert (g.X[0], g.Y[0], g.theta[0]) == (chi, 0.0, 0.0)
    assert (g.X[-1], g.Y[-1], g.theta[-1]) == (1.0, 0.0, 0.0)
    np.testing.assert_allclose(
        g.X, chi + (1 - chi) * np.array([0, 0.25, 0.5, 0.75, 1]), rtol=0, atol=1e-15
    )
    assert g.NX[2] == pytest.approx(-4 * np.pi**2) and not g.NY.any()


def test_fe_guess_carries_the_dirichlet_values_exactly():
    from fem.fe import FESolver

    s = FESolver(arch(0.1), elements=8)
    q = s.disc.rest_guess()
    for bc in s.disc.bcs:
        dofs = bc.dof_indices()[0]
        assert np.array_equal(q[dofs], np.full(dofs.size, bc.g.value)), bc.g.value


@pytest.mark.parametrize("chi, elements", [(0.05, 8), (0.3, 8), (0.3, 32)])
def test_arch_rest_state_is_the_discrete_equilibrium(chi, elements):
    """FE SNES from the shared guess and the static system's Newton from the old X = S guess
    (which its apply_bc mends) reach the same discrete equilibrium to round-off."""
    from fem.fe import FESolver
    from fem.static import StaticSystem

    s = FESolver(arch(chi), elements=elements, petsc_options=TIGHT)
    s.rest_state()
    q_fe = s.disc.w.x.array.copy()
    sysm = StaticSystem(arch(chi), elements)
    d = sysm.disc
    old = sysm.rest_guess()
    old[d.idx_X] = d.V_X.tabulate_dof_coordinates()[:, 0]  # X = S: the old FE guess
    q_old, _ = sysm.newton(old, 0.0, 0.0, rtol=1e-14, atol=1e-12)
    assert np.max(np.abs(q_fe - q_old)) < 1e-11 * np.max(np.abs(q_old))
    assert np.max(np.abs(sysm.residual(q_fe, 0.0, 0.0))) < 1e-10
