"""The arch through the snap and the arrest at every rho_inf.

Fixed 0.5 ms steps: every rho_inf in [0, 1] runs through the snap and a 1 s hold, and the
contact force does not grow (the endpoint placement, ``generalized-alpha-endpoint``, fails here
at rho_inf >= 0.6). The arch scene's own (adaptive) settings: the contact force after the
arrest is resolved step by step, no alternation at any rho_inf. The study behind it:
``python -m runs.studies.integrators``. N at the clamp is read after every accepted step by a
solver callback.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

from fem.callbacks import SolverCallback
from fem.fe import FESolver
from runs.scene import SCENES_DIR, load_scene

SNAP = ["loading.hold_time=0.3", "loading.alpha=20"]


def _run(rho, sets, fixed_step=None):
    """Run the arch; return (t [s] at every step, N_X at the clamp there, solver stats)."""
    sc = load_scene(SCENES_DIR / "arch.toml", [*SNAP, f"discretization.rho_inf={rho}", *sets])
    d, ts = sc.discretization, sc.groups().t_star
    p = sc.rod_problem()
    kw = (
        dict(time_step=fixed_step / ts)
        if fixed_step is not None
        else dict(time_step=d.time_step / ts, adaptive=True, tolerance=d.tolerance)
    )
    clamp = _ClampForce(ts)
    s = FESolver(p, elements=d.elements, rho_inf=rho, callbacks=[clamp], **kw)
    for _ in s.solve(np.arange(0.0, p.duration + 1e-12, 0.01 / ts)):
        pass
    return np.array(clamp.t), np.array(clamp.N), s.stats


class _ClampForce(SolverCallback):
    """N_X at the clamp after every accepted step (rejected attempts never reach on_step)."""

    def __init__(self, t_star):
        self.t_star, self.dof = t_star, None
        self.t, self.N = [], []

    def on_step(self, info):
        if self.dof is None:  # the N_X dof of the clamp's cell end (DG1, blocked)
            xs = info.solver.disc.V_N.tabulate_dof_coordinates()[:, 0]
            self.dof = 2 * int(np.argmax(xs))
        self.t.append(info.T * self.t_star)
        self.N.append(float(info.solver.stepper.multiplier_end()[self.dof]))


def _turning(t, N, window):
    """Fraction of steps in the window at which N turns (changes the sign of its increment):
    ~1 for a step-to-step alternation, small for a resolved signal."""
    m = (t > window[0]) & (t < window[1])
    d = np.diff(N[m])
    return float(np.mean(np.sign(d[1:]) != np.sign(d[:-1])))


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 0.9, 1.0])
def test_fixed_steps_run_through_the_snap_and_the_hold_at_every_rho(rho):
    """32 elements, 0.5 ms, the 1 s final hold: completes without a step halving, and the clamp
    force decays over the hold (the damping) instead of growing."""
    t, N, st = _run(rho, ["discretization.elements=32"], fixed_step=5e-4)
    assert t[-1] == pytest.approx(2.85, abs=1e-9) and st["step_halvings"] == 0
    i = np.argmax(np.abs(N) > 300)  # the arrest: |N_X| far above the rest state's ~70
    t_arrest = t[i]
    assert 1.55 < t_arrest < 1.65
    early = np.abs(N[(t > t_arrest) & (t < t_arrest + 0.3)]).max()
    late = np.abs(N[t > t[-1] - 0.3]).max()
    assert late < early, (early, late)


@pytest.mark.parametrize(
    "rho",
    [
        pytest.param(0.0, marks=pytest.mark.slow),
        pytest.param(0.5, marks=pytest.mark.slow),
        0.8,
        pytest.param(0.9, marks=pytest.mark.slow),
        1.0,
    ],
)
def test_the_arch_scenes_own_steps_resolve_the_contact_force_at_every_rho(rho):
    """The scene's adaptive steps (tolerance 1e-5, 32 elements) follow the arrest's ringing:
    N at the clamp turns at few steps (it is resolved, not alternating), even at rho_inf = 1
    where nothing damps what a step would not resolve. 0.3 s final hold."""
    t, N, st = _run(rho, ["loading.final_hold=0.3"])
    assert st["step_halvings"] == 0 and st["rejected_snes"] == 0
    t_arrest = t[np.argmax(np.abs(N) > 300)]
    turning = _turning(t, N, (t_arrest, t[-1]))
    assert turning < 0.3, turning
    assert np.abs(N).max() < 5e3
