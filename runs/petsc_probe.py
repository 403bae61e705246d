"""The command line's PETSc options tried before a run: refused if PETSc never reads them.

``runs.petsc_options.check_command_line_options`` tries the ``-rod_*`` options on a 2 x 2
linear system, so that a malformed value is one line before anything is written. Two holes
remain, closed here:

- an option PETSc never reads (``-rod_snes_rtoll 1e-9``, a misspelling) passed silently: PETSc
  marks every option it queries as used (``PetscOptionsUsed``), so after a probe that queries
  what a run queries (:func:`unused_options`: a whole SNES solve of a 2 x 2 nonlinear system,
  with its KSP, PC, line search, monitors and views) an option left unused is a mistake;
- ``-rod_pc_type python -rod_pc_python_type tempfile.mkdtemp`` made the probe call
  ``tempfile.mkdtemp`` (PETSc calls the named object to make the context) before refusing it
  ("Python context not set"): :func:`check_python_types` checks the name without calling it,
  and the probe runs with the Python types left out.

Prototype of the fix of issue 25 (causes "unused PETSc options silently ignored" and "the
pre-check runs the user's Python preconditioner"); ``check_command_line_options`` is where it
belongs.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import io
import os
import sys
import tempfile

from runs.errors import SceneError
from runs.scene.petsc_options import ALLOWED

_PROBES = [0]


def _text(v) -> str:
    if v is True or v == "":
        return ""
    if v is False:
        return "false"
    return str(v)


def check_python_types(options: dict) -> dict:
    """Check every ``*_python_type`` names a class, without calling it; the options without them.

    PETSc makes a Python context by calling the named object: a class is what it needs, and
    anything else (``tempfile.mkdtemp``) would run and then fail. Importing the module is
    the least the check can do (the run imports it anyway: it is the user's own command
    line); nothing in it is called.

    Returns:
        The options with the ``python`` types and their ``*_python_type`` removed (for the
        probe, which must not create the context).

    Raises:
        SceneError: a ``*_python_type`` that is not ``module.Class`` (naming the option and
            what the name is).
    """
    rest = {}
    for name, value in options.items():
        if not name.endswith("_python_type"):
            if _text(value).strip().lower() != "python":
                rest[name] = value
            continue
        text = _text(value)
        module, _, attr = text.rpartition(".")
        try:
            obj = getattr(importlib.import_module(module), attr) if module else None
        except (ImportError, AttributeError, ValueError) as exc:
            raise SceneError(
                f"-rod_{name} {text}: cannot find it ({type(exc).__name__}: {exc}); give "
                "module.Class of a Python preconditioner or solver context"
            ) from None
        if not inspect.isclass(obj):
            what = "nothing" if obj is None else f"a {type(obj).__name__}"
            raise SceneError(
                f"-rod_{name} {text}: is {what}, not a class; PETSc would call it to make "
                "the context (give module.Class)"
            )
    return rest


def unused_options(options: dict, base: dict | None = None) -> list[str]:
    """The names of ``options`` PETSc does not read in a run's solve (a misspelling).

    ``options`` (without the ``rod_`` prefix) over ``base`` (the scene's and the solver's
    defaults) are set under a private prefix, and a SNES with its KSP and PC solves
    F(x) = A x - b = 0 for a 2 x 2 diagonal A (Newton, from x = 0; a line search, monitors and
    views at their usual points); then ``PETSc.Options().used`` says which were queried.
    PETSc's output during the probe (monitors, views) is swallowed.

    Raises:
        SceneError: PETSc refuses the options (its own reason).
    """
    import dolfinx_solver  # noqa: F401  (before petsc4py)
    from petsc4py import PETSc

    _PROBES[0] += 1
    prefix = f"gyrorodunused{_PROBES[0]}_"
    opts = PETSc.Options()
    merged = {**(base or {}), **options}
    for k, v in merged.items():
        opts[prefix + k] = _text(v)
    A = PETSc.Mat().createAIJ([2, 2], nnz=1, comm=PETSc.COMM_SELF)
    A.setValue(0, 0, 2.0)
    A.setValue(1, 1, 3.0)
    A.assemble()
    b, x, r = A.createVecLeft(), A.createVecRight(), A.createVecLeft()
    b.set(1.0)
    x.set(0.0)

    def residual(snes, x, f):
        A.mult(x, f)
        f.axpy(-1.0, b)

    def jacobian(snes, x, J, P):
        pass  # (A is constant)

    snes = PETSc.SNES().create(PETSc.COMM_SELF)
    snes.setOptionsPrefix(prefix)
    snes.setFunction(residual, r)
    snes.setJacobian(jacobian, A, A)
    failed = None
    with tempfile.TemporaryFile() as out:
        saved = [os.dup(1), os.dup(2)]
        py = sys.stdout, sys.stderr
        sys.stdout.flush()
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
        sys.stdout = sys.stderr = io.StringIO()
        try:
            snes.setFromOptions()
            snes.solve(None, x)
        except PETSc.Error as exc:
            failed = exc
        finally:
            sys.stdout, sys.stderr = py
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            unused = [k for k in options if not opts.used(prefix + k)]
            snes.destroy()
            A.destroy()
            for k in merged:
                opts.delValue(prefix + k)
    if failed is not None:
        raise SceneError(f"PETSc options: refused by PETSc (error code {failed.ierr})")
    return unused


def check_used(options: dict, base: dict | None = None) -> None:
    """Refuse an option PETSc does not read, naming it and the allowed name it looks like.

    Raises:
        SceneError: ``-rod_snes_rtoll: PETSc does not use this option (misspelled? did you
            mean -rod_snes_rtol?)``.
    """
    rest = check_python_types(options)
    unused = unused_options(rest, base)
    if unused:
        name = unused[0]
        near = difflib.get_close_matches(name, list(ALLOWED), n=1)
        hint = f"; did you mean -rod_{near[0]}?" if near else ""
        raise SceneError(
            f"-rod_{name}: PETSc does not use this option (misspelled, or an option of "
            f"another solver){hint}"
        )


__all__ = ["check_python_types", "check_used", "unused_options"]
