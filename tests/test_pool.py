"""Solvers kept from run to run (``runs.run.solver.SolverPool``) give a fresh solver's results.

A sweep's points share their solvers' forms: a kept solver is rebound to the next point's
problem (``RodDiscretization.rebind``). Its time series must be the one a new solver computes,
bit for bit, for another loading program, delta (radius) and Upsilon (damping) and another
time step, with each integrator family; a problem that needs other forms is refused; a sweep's
stored points equal the same points run alone.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import pytest

import runs
from runs.run import make_solver, solve_columns
from runs.run.solver import SolverPool
from runs.scene import load_scene
from runs.scene.files import resolve_scene_path

SHORT = ["loading.omega_e=7.0", "loading.alpha=8.0", "loading.hold_time=0.1"]
"""A cantilever run of ~0.5 s (ramp 5 -> 7 rad/s and a short hold)."""

INTEGRATORS = {
    "radau5": ["discretization.integrator=radau5", "discretization.time_step=0.004"],
    "generalized-alpha": [
        "discretization.integrator=generalized-alpha",
        "discretization.time_step=0.002",
    ],
    "adaptive": [
        "discretization.integrator=generalized-alpha",
        "discretization.adaptive=true",
        "discretization.tolerance=1e-4",
        "discretization.time_step=0.002",
    ],
}


def _scene(integrator: str, extra=()):
    sets = [*SHORT, "discretization.elements=8", *INTEGRATORS[integrator], *extra]
    return load_scene(resolve_scene_path("cantilever_straight"), sets)


@pytest.mark.parametrize("integrator", list(INTEGRATORS))
def test_a_kept_solver_rebound_to_another_point_computes_what_a_new_one_does(integrator):
    first = _scene(integrator)
    other = _scene(
        integrator,
        ["loading.alpha=6.0", "geometry.radius=0.3", "material.damping=0.05"]
        + (["discretization.time_step=0.005"] if integrator == "radau5" else []),
    )
    pool = SolverPool()
    solve_columns(first, "fe", solver_factory=pool.factory())
    reused = pool.factory()
    kept = next(iter(pool._kept.values()))
    got = solve_columns(other, "fe", solver_factory=reused)
    assert next(iter(pool._kept.values())) is kept  # (the same solver served the second run)
    fresh = solve_columns(other, "fe", solver_factory=make_solver)
    for column in ("Ym", "tip_x", "tip_y", "N_clamp_x"):
        np.testing.assert_array_equal(got[column], fresh[column], err_msg=column)
    assert got["Ym"].size == fresh["Ym"].size > 100


def test_a_problem_with_other_forms_gets_its_own_solver():
    pool = SolverPool()
    factory = pool.factory()
    straight = _scene("radau5")
    a = factory(straight, "fe", None)
    curved = _scene("radau5", ["geometry.natural_curvature=10.0"])
    b = factory(curved, "fe", None)
    finer = _scene("radau5", ["discretization.elements=10"])
    c = factory(finer, "fe", None)
    assert len({id(a), id(b), id(c)}) == 3 and len(pool._kept) == 3
    with pytest.raises(ValueError, match="other forms"):
        a.disc.rebind(curved.rod_problem())
    # within one run a kept solver serves one request: the second gets a solver of its own
    assert factory(straight, "fe", None) is not a


def test_a_sweeps_points_are_the_points_run_alone(tmp_path):
    sets = [*SHORT, "discretization.elements=8", *INTEGRATORS["radau5"]]
    res = runs.run_sweep(
        "cantilever_straight",
        grid=["loading.alpha=6,8"],
        sets=sets,
        workers=1,
        out=tmp_path / "sweep",
    )
    records = sorted(res.rows, key=lambda r: r["loading.alpha"])
    assert len(records) == 2
    for rec in records:
        alone = runs.run_scene(
            load_scene(
                resolve_scene_path("cantilever_straight"),
                [*sets, f"loading.alpha={rec['loading.alpha']}"],
            ),
            quiet=True,
        )
        assert rec["status"] == "ok"
        assert rec["Ym_final"] == alone.summary["Ym_final"]
        assert rec["max_dYm"] == alone.summary["estimate"]["max_dYm"] > 0


@pytest.mark.parametrize("integrator", list(INTEGRATORS))
def test_a_solver_kept_after_a_failed_run_computes_what_a_new_one_does(integrator):
    """A sweep's point that fails mid-run (a solver error, the sanity check) hands its solver,
    stopped where the failure left it, to the next point: whose results must not show it."""
    from fem.problem import SolverError

    pool = SolverPool()
    factory = pool.factory()

    def failing(*a, **kw):  # (the kept solver itself, failing after 40 outputs)
        solver = factory(*a, **kw)
        for k, _T, _state in solver.solve(np.linspace(0.0, 2.0, 400)):
            if k == 40:
                raise SolverError("stand-in failure mid-run")
        raise AssertionError("never failed")

    with pytest.raises(SolverError, match="stand-in"):
        solve_columns(_scene(integrator, ["loading.alpha=2.0"]), "fe", solver_factory=failing)
    kept = next(iter(pool._kept.values()))
    passing = _scene(integrator)
    got = solve_columns(passing, "fe", solver_factory=pool.factory())
    assert next(iter(pool._kept.values())) is kept
    fresh = solve_columns(passing, "fe", solver_factory=make_solver)
    for column in ("Ym", "tip_x", "tip_y", "N_clamp_x"):
        np.testing.assert_array_equal(got[column], fresh[column], err_msg=column)
