"""The scene model, running a scene, sweeps, verification and the command line of gyrorod.

The public API is importable from the package itself, loaded on first use (so that
``import runs`` stays cheap and pulls in DOLFINx only when a solver is asked for)::

    import runs

    scene = runs.load_scene("cantilever_straight", ["loading.alpha=10"])
    result = runs.run_scene(scene, out_dir="results/mine")

The subsystems, bottom up (each imports only its own and lower ones; ``tests/test_layering.py``
keeps it so): ``runs.scene`` (what to simulate: the keys, validation, files, loading, limits),
``runs.equilibrium`` (quasi-static analyses: buckling threshold, branches), ``runs.run`` (one
run: the loop, its files, checkpoints and resume, companion runs and error bars, accuracy on
demand), ``runs.sweep`` (grids, the point store, bisection, local and MPI workers),
``runs.verification`` (convergence studies, the MoL reference data) and ``runs.cli`` (every
``gyrorod`` subcommand). Studies and scripts are in ``runs.studies``, the paper-figure scripts
in ``runs.figures``; no library module imports either.

Importing this package sets ``OPENBLAS_NUM_THREADS=1`` unless the environment says otherwise:
the solvers' dense solves are small, and threaded BLAS on few cores slows them down. numpy
reads the variable once, at its first import, so it is set here, before any module of the
package imports numpy (``gyrorod`` and every ``python -m runs...`` import this first).
"""

import importlib
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

_PUBLIC = {
    "Scene": "runs.scene.model",
    "SCENES_DIR": "runs.scene.files",
    "SceneError": "runs.errors",
    "load_scene": "runs.scene.files",
    "shipped_scenes": "runs.scene.files",
    "scene_from_dict": "runs.scene.validate",
    "RunResult": "runs.run.loop",
    "run_scene": "runs.run.runner",
    "make_solver": "runs.run.solver",
    "run_sweep": "runs.sweep.sweep",
    "convergence_study": "runs.verification.convergence",
    "scene_buckling": "runs.equilibrium.buckling",
}
"""Each public name and the module that defines it (the one place a move of it is recorded)."""

__all__ = sorted([*_PUBLIC, "__version__"])


def __getattr__(name: str):
    """Load a public name from its module on first access (PEP 562)."""
    if name == "__version__":
        from importlib.metadata import version

        return version("gyrorod")
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value  # (later lookups skip this function)
        return value
    raise AttributeError(f"module 'runs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_PUBLIC, "__version__"])
