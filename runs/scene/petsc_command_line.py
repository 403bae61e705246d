"""The command line's PETSc options, tried before a run: refused if PETSc refuses or skips them.

The command line (``-rod_...``) is the user's own and may give any option, but a mistake in it
must be one line and exit status 2 before anything is written, not a PETSc traceback in the
middle of a run, nor an option silently ignored. :func:`check_command_line_options` therefore
sets the options (over the scene's and the solver's defaults) under a private prefix and
solves a 2 x 2 nonlinear system with a SNES configured from them, its KSP, PC, line search,
monitors and views included, with PETSc's output captured. Then:

- an option PETSc refuses (an unknown type, a malformed number, a viewer that cannot be
  opened) is named with PETSc's own reason;
- an option PETSc never read (``-rod_snes_rtoll 1e-9``, a misspelling, or a MUMPS control
  without ``-rod_pc_factor_mat_solver_type mumps``) is refused with the nearest known name:
  PETSc marks every option it queries as used, and the probe queries what a run queries;
- a ``*_python_type`` is checked to name a class without calling it (PETSc would call it to
  make the context: ``tempfile.mkdtemp`` would have run), and the probe runs without the
  Python types.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import io
import os
import re
import sys
import tempfile
from dataclasses import dataclass

from runs.errors import SceneError
from runs.scene.petsc_options import ALLOWED


def option_text(v) -> str:
    """A value as PETSc's options database takes it (a flag: empty)."""
    if v is True:
        return ""
    if v is False:
        return "false"
    return str(v)


def check_command_line_options(
    options: dict | None, kind: str, scene_options: dict | None = None
) -> None:
    """Try the FE solver's command-line PETSc options on a small solve before the run.

    No-op without options.

    Raises:
        SceneError: options given to the MoL solver (it has no PETSc), a ``*_python_type`` that
            is not a class, the first option PETSc refuses (with PETSc's own reason, e.g.
            ``Unable to find requested PC type nonexistent``), or an option PETSc does not
            read (with a suggestion).
    """
    options = dict(options or {})
    if not options:
        return
    if kind != "fe":
        raise SceneError(
            f"-rod_{next(iter(options))}: PETSc options apply to the FE solver only, not {kind!r}"
        )
    rest = check_python_types(options)
    base = dict(scene_options or {})
    found = _probe(base, rest)
    if found.error is not None:
        # name the option at fault: the first one that fails on its own
        for name, value in rest.items():
            alone = _probe(base, {name: value}).error
            if alone is not None:
                text = f"-rod_{name}" + (f" {option_text(value)}" if option_text(value) else "")
                raise SceneError(f"{text}: refused by PETSc: {alone}")
        raise SceneError(
            f"PETSc options {' '.join(f'-rod_{k}' for k in rest)}: refused by "
            f"PETSc together: {found.error}"
        )
    if found.unused:
        name = found.unused[0]
        near = difflib.get_close_matches(name, [*ALLOWED, *rest], n=2)
        near = [n for n in near if n != name]
        hint = f"; did you mean -rod_{near[0]}?" if near else ""
        mumps = (
            " (MUMPS controls need -rod_pc_factor_mat_solver_type mumps)"
            if name.startswith("mat_mumps_")
            else ""
        )
        raise SceneError(
            f"-rod_{name}: PETSc does not use this option with these settings (misspelled, "
            f"or an option of another solver){mumps}{hint}"
        )


def check_python_types(options: dict) -> dict:
    """Check that every ``*_python_type`` names a class, without calling it.

    PETSc makes a Python context by calling the named object: a class is what it needs, and
    anything else (``tempfile.mkdtemp``) would run and then fail. The module is imported (the
    run imports it anyway: it is the user's own command line); nothing in it is called.

    Returns:
        The options without the ``python`` types and their ``*_python_type`` (the probe must
        not create the context).

    Raises:
        SceneError: a ``*_python_type`` that is not ``module.Class``, naming the option and
            what the name is.
    """
    rest = {}
    for name, value in options.items():
        if not name.endswith("_python_type"):
            if option_text(value).strip().lower() != "python":
                rest[name] = value
            continue
        text = option_text(value)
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


@dataclass(frozen=True)
class ProbeResult:
    """What the probe found: PETSc's error (None: none) and the options it never read."""

    error: str | None
    unused: tuple[str, ...] = ()


_PROBES = [0]


def _probe(base: dict, options: dict) -> ProbeResult:
    """Solve F(x) = A x - b = 0 (A = diag(2, 3)) with a SNES set up from ``options``.

    ``options`` over ``base`` over the FE solver's defaults are set under a private prefix;
    the SNES, its KSP and PC are configured from them and one Newton solve is done, with
    PETSc's output (monitors, views, its error stack) captured. The prefix's options are
    removed afterwards whatever happened.
    """
    from fem.petsc_init import PETSc

    from fem.newton import DEFAULT_PETSC_OPTIONS

    _PROBES[0] += 1
    prefix = f"gyrorodprobe{_PROBES[0]}_"
    opts = PETSc.Options()
    merged = {**DEFAULT_PETSC_OPTIONS, **base, **options}
    for k, v in merged.items():
        opts[prefix + str(k).lstrip("-")] = option_text(v)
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

    snes = PETSc.SNES().create(PETSc.COMM_SELF)
    snes.setOptionsPrefix(prefix)
    snes.setFunction(residual, r)
    snes.setJacobian(lambda *args: None, A, A)  # (A is constant)
    failed, unused, text = None, (), ""
    with _captured() as out:
        PETSc.Sys.pushErrorHandler("traceback")  # (petsc4py's own handler prints nothing)
        try:
            snes.setFromOptions()
            snes.solve(None, x)
        except PETSc.Error as exc:
            failed = exc
        finally:
            PETSc.Sys.popErrorHandler()
            unused = tuple(k for k in options if not opts.used(prefix + str(k).lstrip("-")))
            snes.destroy()
            A.destroy()
            for k in merged:
                opts.delValue(prefix + str(k).lstrip("-"))
    text = out.getvalue()
    if failed is None:
        return ProbeResult(None, unused)
    message = _last_message(text)
    error = message if message is not None else f"PETSc error code {failed.ierr}"
    return ProbeResult(error.replace(prefix, ""))


class _captured:
    """Fds 1 and 2 and ``sys.stdout``/``sys.stderr`` captured into one text (``getvalue``)."""

    def __enter__(self):
        self._file = tempfile.TemporaryFile()
        sys.stdout.flush()
        sys.stderr.flush()
        self._fds = [os.dup(1), os.dup(2)]
        self._py = sys.stdout, sys.stderr
        os.dup2(self._file.fileno(), 1)
        os.dup2(self._file.fileno(), 2)
        # PETSc prints to fd 1/2, or (petsc4py, when sys.stderr is not the process's) there
        self._buf = io.StringIO()
        sys.stdout = sys.stderr = self._buf
        return self

    def __exit__(self, *exc):
        sys.stdout, sys.stderr = self._py
        os.dup2(self._fds[0], 1)
        os.dup2(self._fds[1], 2)
        for fd in self._fds:
            os.close(fd)
        self._file.seek(0)
        self._text = self._file.read().decode(errors="replace") + "\n" + self._buf.getvalue()
        self._file.close()

    def getvalue(self) -> str:
        return self._text


def _last_message(text: str) -> str | None:
    """The last message line of a PETSc error traceback (None if there is none).

    PETSc's traceback: a header, the general then the specific message, then "See .../faq".
    """
    msg, inside = [], False
    for ln in text.splitlines():
        ln = re.sub(r"^\[\d+\]PETSC ERROR:\s*", "", ln.strip())
        if "Error Message" in ln and "End of" not in ln:
            inside = True
        elif "release/faq" in ln or ln.startswith(("#", "---", "WARNING!")):
            inside = False
        elif inside and ln and not ln.startswith(("See https", "*")):
            msg.append(re.sub(r",? call one of$", "", ln))
    return msg[-1] if msg else None


__all__ = ["ProbeResult", "check_command_line_options", "check_python_types", "option_text"]
