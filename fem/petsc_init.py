"""PETSc, started so that it reads no options but the ones gyrorod gives it.

A bare ``from petsc4py import PETSc`` initialises PETSc with no arguments, and PETSc then reads
options from ``~/.petscrc``, from ``.petscrc`` and ``petscrc`` in the working directory and from
the ``PETSC_OPTIONS`` and ``PETSC_OPTIONS_YAML`` environment variables. Any of them can hold
``-rod_*`` options, which the solvers would take as the user's own: a monitor writing wherever
its viewer says, a Python preconditioner that imports a module and calls it. A scene bundle
unpacked and run from its own folder could then run code.

Importing this module starts PETSc once per process, through ``petsc4py.init`` with
``-skip_petscrc`` and with those variables removed from the environment (so the processes
gyrorod starts, sweep workers among them, do not see them either). The options database then
holds only what gyrorod sets: the scene's allow-listed ``[solver.petsc]`` and the command
line's ``-rod_*`` options (``runs.scene.petsc_options``). Every module that uses PETSc, DOLFINx
or SLEPc imports it from here first (``from fem.petsc_init import PETSc``, also before
``import dolfinx``, which imports ``petsc4py.PETSc`` itself; ``tests/test_layering.py`` checks
every import).
"""

from __future__ import annotations

import os
import sys

import dolfinx_solver  # noqa: F401  (loads MPI first; it does not import petsc4py)

IGNORED_ENVIRONMENT = ("PETSC_OPTIONS", "PETSC_OPTIONS_YAML")
"""Environment variables PETSc would read options from when it starts."""

INIT_ARGS = ("-skip_petscrc",)
"""PETSc's own switch for not reading ~/.petscrc, .petscrc and petscrc."""


class PETScStartError(RuntimeError):
    """PETSc was started before this module, by a bare ``petsc4py`` or ``dolfinx`` import."""


def _start():
    """Initialise PETSc with :data:`INIT_ARGS` and without :data:`IGNORED_ENVIRONMENT`."""
    if "petsc4py.PETSc" not in sys.modules:
        for k in IGNORED_ENVIRONMENT:
            # (del unsets it in the C environment too, which is what PETSc reads)
            os.environ.pop(k, None)
        import petsc4py

        petsc4py.init(["gyrorod", *INIT_ARGS])
    from petsc4py import PETSc

    if not PETSc.Options().hasName(INIT_ARGS[0].lstrip("-")):
        raise PETScStartError(
            "PETSc was started before fem.petsc_init (a module imported petsc4py or dolfinx "
            "first), so it may have read options files; import PETSc from fem.petsc_init first"
        )
    return PETSc


PETSc = _start()
"""``petsc4py.PETSc``, started as the module docstring says."""

__all__ = ["IGNORED_ENVIRONMENT", "INIT_ARGS", "PETSc", "PETScStartError"]
