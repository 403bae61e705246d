"""Shared fixtures: where the reference data and the shipped scenes are, small scenes, run dirs.

The stored MoL references live in ``tests/data/reference`` of the source checkout (they are
not part of the installed package); tests reach them through ``reference_dir`` only.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from runs.scene import SCENES_DIR, load_scene
from tests.support.runs import MOL_QUICK

REFERENCE_DIR = Path(__file__).resolve().parent / "data" / "reference"

FAST_MODULES = {
    "test_benchmark",
    "test_buckling_scene",
    "test_critical",
    "test_estimate",
    "test_forms",
    "test_generalized_alpha",
    "test_layering",
    "test_limits",
    "test_loading",
    "test_outcome",
    "test_petsc_options",
    "test_physics",
    "test_readme",
    "test_rest_guess",
    "test_scene",
    "test_stability",
    "test_surface",
    "test_sweep",
    "test_version",
    "test_weakly_nonlinear",
}
"""Modules of unit tests (validation, synthetic series, stand-in solvers and evaluators, small
static and eigenvalue solves, the import graph): ``make test-fast`` runs them, but for the
tests of :data:`NOT_FAST`, which run whole protocols, the README's commands or start
processes."""
NOT_FAST = (
    "test_real_bisection_through_run_scene",
    "test_the_absurd_force_bound_leaves_real_runs_alone",
    "test_shipped_scene_estimate",
    "test_specimen_estimate",
    "test_radau5_estimate",
    "test_the_large_specimen",
    "test_a_companion_run_stops_at_its_end_time",
    "test_lean_companions",
    "test_mpi_",
    "test_end_to_end_mol",
    "test_two_workers",
    "test_readme_block_runs",
)


def pytest_collection_modifyitems(config, items):
    """Mark the fast tier (``-m fast``): :data:`FAST_MODULES` but :data:`NOT_FAST`."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1]
        if module in FAST_MODULES and not item.name.startswith(NOT_FAST):
            item.add_marker(pytest.mark.fast)


# A short run: constant Omega just above the Greenhill threshold, a curved beam so it moves.
SHORT_CANTILEVER = [
    "loading.kind='constant'",
    "loading.omega=11.0",
    "loading.duration=0.3",
    "geometry.natural_curvature=1.5",
    "discretization.elements=16",
    "discretization.time_step=2e-3",
    "output.interval=0.01",
    "output.frame_interval=0.05",
]


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """The stored MoL references of ``runs.verification.reference`` (read-only)."""
    assert REFERENCE_DIR.is_dir(), REFERENCE_DIR
    return REFERENCE_DIR


@pytest.fixture(scope="session")
def scenes_dir() -> Path:
    """The shipped scenes."""
    return SCENES_DIR


@pytest.fixture
def run_dir(tmp_path) -> Path:
    """A fresh, not yet created run directory."""
    return tmp_path / "run"


@pytest.fixture
def short_cantilever():
    """The shipped straight cantilever as a 0.3 s constant-Omega run of a curved beam."""
    return load_scene(SCENES_DIR / "cantilever_straight.toml", SHORT_CANTILEVER)


@pytest.fixture(scope="session")
def short_mol_run(tmp_path_factory):
    """Every result file of a short MoL run of ``short_cantilever`` (session-wide, read-only).

    Returns:
        (run directory, the RunResult).
    """
    from runs.run import run_scene

    out = tmp_path_factory.mktemp("short_mol_run")
    # (no estimate: its readers need the files, and the MoL's companions of this sudden start
    # cost several times the run)
    sets = [*SHORT_CANTILEVER, *MOL_QUICK, "discretization.error_estimate=false"]
    scene = load_scene(SCENES_DIR / "cantilever_straight.toml", sets)
    return out, run_scene(scene, solver="mol", out_dir=out, quiet=True)
