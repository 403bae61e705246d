"""The energy balance as a run diagnostic (``output.fields`` 'energy', ``fem.energy``).

K + U - K_0 - U_0 = W_centrifugal + W_Euler + W_Coriolis - W_damping must close at the scheme's
order where the motion is resolved, through an arch's snap too; the Coriolis force does no work.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

from runs.run import run_scene
from runs.scene import SCENES_DIR, SceneError, load_scene

SNAP = [
    "discretization.elements=16",
    "loading.hold_time=0.3",
    "loading.final_hold=0.0",
    "loading.alpha=20",
    "output.fields=['timeseries','energy']",
    # (the balance is the run's own: no companion runs)
    "discretization.error_estimate=false",
    "discretization.outcome_check=false",
]


def _arch(dt, rho, extra=()):
    sc = load_scene(
        SCENES_DIR / "arch.toml",
        [
            *SNAP,
            "discretization.adaptive=false",
            f"discretization.time_step={dt}",
            f"discretization.rho_inf={rho}",
            *extra,
        ],
    )
    return run_scene(sc, solver="fe", quiet=True)


@pytest.mark.parametrize("rho", [1.0, 0.8])
def test_energy_balance_closes_at_second_order_through_a_snap(rho):
    """The arch (16 elements) snaps at t = 1.584 s; over the run up to 30 ms after the snap (the
    arrest's first rebound, resolved at these steps) the largest |residual| falls by 4 per
    halving of the step: 2.1e-7, 5.8e-8, 1.5e-8 J at rho_inf = 1 and 8.0e-7, 1.9e-7, 4.7e-8
    J at 0.8 (numerical dissipation) for 1, 0.5, 0.25 ms. Over the whole run it falls more
    slowly: after the arrest the rod rings at up to ~2 kHz, which these steps do not
    resolve."""
    res, snaps = [], []
    for dt in (1e-3, 5e-4, 2.5e-4):
        r = _arch(dt, rho)
        c = r.columns
        t_snap = r.summary["t_snap"]
        assert r.summary["snapped_first_passage"] and 1.5 < t_snap < 1.7
        snaps.append(t_snap)
        m = c["t"] <= t_snap + 0.03
        res.append(np.abs(c["energy_residual"][m]).max())
        peak = (c["E_kinetic"] + c["E_bending"])[m].max()
        assert np.all(c["W_coriolis"] == 0.0)  # normal to the velocity: no work, exactly
        assert c["W_damping"][-1] > 0 and np.all(np.diff(c["W_damping"]) >= -1e-18)
        assert c["W_euler"][m][-1] > 0  # the Euler force drives the snap
    ratios = np.array(res[:-1]) / np.array(res[1:])
    assert np.all(ratios > 3.2), (res, ratios)
    assert res[-1] < 2e-4 * peak  # the balance closes (measured 2.6e-5, 8.4e-5 of the peak)
    assert max(snaps) - min(snaps) < 2e-3


def test_energy_columns_are_in_joules_and_only_when_asked(tmp_path):
    r = _arch(1e-3, 1.0, ["loading.alpha=5"])  # no snap: a gentle deflection
    c, g = r.columns, r.summary["groups"]
    # bending energy of the pre-buckled rest state, 1/2 B int theta'^2 ds: with the first
    # mode theta = 2 chi^(1/2) sin(2 pi S), 4 pi^2 chi B / L (1 + O(chi)) at chi = 0.05
    U0 = c["E_bending"][0]
    assert U0 == pytest.approx(4 * np.pi**2 * 0.05 * g["EI"] / 0.0963526, rel=0.06)
    assert r.summary["energy_balance"]["relative"] < 1e-3
    plain = run_scene(
        load_scene(
            SCENES_DIR / "arch.toml",
            [
                *(k for k in SNAP if not k.startswith("output.fields")),
                "discretization.time_step=1e-3",
            ],
        ),
        solver="fe",
        quiet=True,
    )
    assert "E_kinetic" not in plain.columns and "energy_balance" not in plain.summary


def test_energy_needs_the_dynamic_fe_solver():
    sc = load_scene(SCENES_DIR / "arch.toml", SNAP)
    with pytest.raises(SceneError, match="energy"):
        run_scene(sc, solver="mol", quiet=True)
    with pytest.raises(SceneError, match="energy"):
        load_scene(SCENES_DIR / "arch.toml", [*SNAP, "physics.inertia=false"])
