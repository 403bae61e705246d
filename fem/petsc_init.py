"""Start PETSc so that it reads no options but the ones gyrorod gives it.

A bare ``from petsc4py import PETSc`` initialises PETSc with no arguments, and PETSc then reads
options from ``~/.petscrc``, from ``.petscrc`` and ``petscrc`` in the working directory, and from
the ``PETSC_OPTIONS`` and ``PETSC_OPTIONS_YAML`` environment variables. Any of them can hold
``-rod_*`` options, which the solvers take as the user's own (a monitor that writes wherever its
viewer says, a Python preconditioner that imports a module and calls it): a scene bundle
unpacked and run from its own folder could run code. :func:`start_petsc` initialises PETSc
first, through ``petsc4py.init``, with ``-skip_petscrc`` and without those variables, so the
options database holds only what gyrorod sets: the scene's allow-listed ``[solver.petsc]`` and
the command line's ``-rod_*`` (``runs.petsc_options``).

Every module that uses PETSc imports it from here (``from fem.petsc_init import PETSc``), never
``petsc4py`` directly: whichever is imported first in a process (the command line, a sweep
worker, a test) starts PETSc this way. ``import dolfinx_solver`` comes first (it loads MPI; it
does not import petsc4py), and ``import dolfinx`` after (it imports ``petsc4py.PETSc``).
"""

from __future__ import annotations

import os
import sys

IGNORED_ENVIRONMENT = ("PETSC_OPTIONS", "PETSC_OPTIONS_YAML")
"""Environment variables PETSc would read options from at initialisation."""

INIT_ARGS = ("-skip_petscrc",)
"""PETSc's own switch for not reading ~/.petscrc, .petscrc and petscrc."""

_STARTED: dict = {}


class PETScStartError(RuntimeError):
    """PETSc was initialised before :func:`start_petsc` (a bare ``petsc4py`` import)."""


def start_petsc():
    """Initialise PETSc once per process with :data:`INIT_ARGS`; returns ``petsc4py.PETSc``.

    The :data:`IGNORED_ENVIRONMENT` variables are removed from ``os.environ`` (so the
    processes gyrorod starts, e.g. sweep workers, do not see them either);
    :func:`ignored_environment` names the ones that were set.

    Raises:
        PETScStartError: PETSc was already initialised without ``-skip_petscrc`` (it may have
            read an options file): a module imported ``petsc4py.PETSc`` directly.
    """
    if _STARTED:
        return _STARTED["PETSc"]
    import dolfinx_solver  # noqa: F401  (loads MPI first; it does not import petsc4py)

    if "petsc4py.PETSc" not in sys.modules:
        dropped = [k for k in IGNORED_ENVIRONMENT if k in os.environ]
        for k in dropped:
            # (del unsets it in the C environment too, which is what PETSc reads)
            del os.environ[k]
        import petsc4py

        petsc4py.init(["gyrorod", *INIT_ARGS])
        _STARTED["dropped"] = dropped
    from petsc4py import PETSc

    if not PETSc.Options().hasName(INIT_ARGS[0].lstrip("-")):
        raise PETScStartError(
            "PETSc was initialised before fem.petsc_init.start_petsc (a module imported "
            "petsc4py.PETSc directly), so it may have read options files; import PETSc "
            "from fem.petsc_init"
        )
    _STARTED["PETSc"] = PETSc
    _STARTED.setdefault("dropped", [])
    return PETSc


def ignored_environment() -> list[str]:
    """The PETSc variables that were set when :func:`start_petsc` ran (and were ignored)."""
    return list(_STARTED.get("dropped", []))


def __getattr__(name: str):
    # ``from fem.petsc_init import PETSc`` starts PETSc on first use of the name
    if name == "PETSc":
        return start_petsc()
    raise AttributeError(name)


__all__ = [
    "IGNORED_ENVIRONMENT",
    "INIT_ARGS",
    "PETScStartError",
    "ignored_environment",
    "start_petsc",
]
