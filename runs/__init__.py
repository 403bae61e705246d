"""The scene model, the runner, sweeps, critical values and the command line of gyrorod.

The public API is importable from the package itself, loaded on first use (so that
``import runs`` stays cheap and pulls in DOLFINx only when a solver is asked for)::

    import runs

    scene = runs.load_scene(runs.SCENES_DIR / "cantilever_straight.toml", ["loading.alpha=10"])
    result = runs.run_scene(scene, out_dir="results/mine")

Library modules live here; studies and scripts (benchmarks, profiles, the element-pair study)
are in ``runs.studies`` and the paper-figure scripts in ``runs.figures``; no library module
imports either.

Importing this package sets ``OPENBLAS_NUM_THREADS=1`` unless the environment says otherwise:
the solvers' dense solves are small, and threaded BLAS on two cores made Radau's LU ~10x slower.
numpy reads the variable once, at its first import, so it is set here, before any module of
the package imports numpy (``gyrorod`` and every ``python -m runs...`` import this first).
"""

import importlib
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

_PUBLIC = {
    "Scene": "runs.scene",
    "SCENES_DIR": "runs.scene",
    "SceneError": "runs.errors",
    "load_scene": "runs.scene",
    "scene_from_dict": "runs.scene",
    "RunResult": "runs.runner",
    "run_scene": "runs.runner",
    "make_solver": "runs.runner",
    "run_sweep": "runs.sweep",
    "convergence_study": "runs.convergence",
    "scene_buckling": "runs.buckling",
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
