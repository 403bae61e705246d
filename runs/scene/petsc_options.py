"""PETSc options for the FE solver: an allow-list for scene files, a dry run for the command line.

Scene files are shared between people, so the options in a scene's ``[solver.petsc]`` table
must not run code or write files. They pass :func:`check_scene_options` when the scene is read
(before anything runs): every name must belong to one of the :data:`ALLOWED` families (solver
and preconditioner types from a fixed list, tolerances and counts in a range, MUMPS controls,
monitors and views to the terminal only) and its value must pass the family's check. Refused,
each with its own message:

- anything naming ``python`` (``pc_type = "python"``, ``pc_python_type``, ``snes_python_type``):
  PETSc would import a module and call it;
- ``options_file`` and the other ``options_*`` (they read more options from anywhere), ``info``,
  ``log_*``, ``history``, ``malloc_*``;
- a monitor or view with a value (``snes_monitor = "ascii:/some/path"``, ``ksp_view =
  "binary:x"``): a PETSc viewer writes wherever its value says; from a scene file they print to
  the terminal only (``true``);
- ``*_draw*``, ``*_save*``, ``*_dump*``, ``viewer_*``, ``draw_*``: files or windows;
- ``shell`` types (they need code set from Python) and every other name, with a suggestion
  when it looks like an allowed one.

The command line (``-rod_...``) is the user's own and stays free. Its options (with the scene's
and the solver's defaults) are tried on a 2 x 2 system before the run
(:func:`check_command_line_options`), so an unknown type, a malformed number or a viewer that
cannot be opened is one line and exit status 2 before anything is written, not a PETSc
traceback in the middle of a run.
"""

from __future__ import annotations

import difflib
import io
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable

from runs.errors import SceneError

Check = Callable[[object], str | None]
"""A value check: None if the value is allowed, else the allowed range as text."""


def _choice(*names: str) -> Check:
    def check(v):
        return (
            None
            if isinstance(v, str) and v in names
            else "one of " + ", ".join(repr(n) for n in names)
        )

    return check


def _real(lo: float, hi: float, lo_open: bool = False) -> Check:
    def check(v):
        ok = (
            isinstance(v, (int, float))
            and not isinstance(v, bool)
            and math.isfinite(v)
            and (v > lo if lo_open else v >= lo)
            and v <= hi
        )
        return None if ok else f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"

    return check


def _int(lo: int, hi: int) -> Check:
    def check(v):
        ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        return None if ok else f"an integer in [{lo}, {hi}]"

    return check


def _flag(v) -> str | None:
    """A monitor or view from a scene file: on or off, to the terminal only (no viewer)."""
    return (
        None
        if isinstance(v, bool) or v == ""
        else "true or false (to the terminal only; a viewer such as 'ascii:FILE' writes a file: "
        "give it on the command line instead)"
    )


SNES_TYPES = (
    "newtonls",
    "newtontr",
    "nrichardson",
    "ngmres",
    "qn",
    "ncg",
    "anderson",
    "ksponly",
    "vinewtonrsls",
    "vinewtonssls",
)
KSP_TYPES = (
    "preonly",
    "gmres",
    "fgmres",
    "lgmres",
    "bcgs",
    "bcgsl",
    "ibcgs",
    "tfqmr",
    "cg",
    "minres",
    "richardson",
    "chebyshev",
    "gcr",
)
PC_TYPES = (
    "lu",
    "ilu",
    "cholesky",
    "icc",
    "jacobi",
    "pbjacobi",
    "bjacobi",
    "asm",
    "sor",
    "eisenstat",
    "none",
    "svd",
    "qr",
)

ALLOWED: dict[str, Check] = {
    "snes_type": _choice(*SNES_TYPES),
    "snes_linesearch_type": _choice("bt", "basic", "l2", "cp", "nleqerr", "secant", "none"),
    "snes_linesearch_order": _int(1, 3),
    "snes_linesearch_max_it": _int(1, 1000),
    "snes_linesearch_damping": _real(0.0, 10.0, lo_open=True),
    "snes_linesearch_minlambda": _real(0.0, 1.0),
    "snes_rtol": _real(0.0, 1.0),
    "snes_atol": _real(0.0, 1e10),
    "snes_stol": _real(0.0, 1.0),
    "snes_divergence_tolerance": _real(-1.0, 1e300),
    "snes_max_it": _int(1, 10000),
    "snes_max_funcs": _int(1, 10**7),
    "snes_max_fail": _int(0, 10000),
    "snes_max_linear_solve_fail": _int(0, 10000),
    "snes_lag_jacobian": _int(-2, 1000),
    "snes_lag_preconditioner": _int(-2, 1000),
    "snes_force_iteration": _flag,
    "snes_error_if_not_converged": _flag,
    "snes_qn_type": _choice("lbfgs", "broyden", "badbroyden"),
    "snes_qn_m": _int(1, 1000),
    "snes_ngmres_m": _int(1, 1000),
    "snes_anderson_m": _int(1, 1000),
    "snes_tr_delta0": _real(0.0, 1e10, lo_open=True),
    "ksp_type": _choice(*KSP_TYPES),
    "ksp_rtol": _real(0.0, 1.0),
    "ksp_atol": _real(0.0, 1e10),
    "ksp_divtol": _real(1.0, 1e300),
    "ksp_max_it": _int(1, 10**6),
    "ksp_gmres_restart": _int(1, 10000),
    "ksp_norm_type": _choice("none", "preconditioned", "unpreconditioned", "natural"),
    "ksp_pc_side": _choice("left", "right", "symmetric"),
    "ksp_error_if_not_converged": _flag,
    "pc_type": _choice(*PC_TYPES),
    "pc_factor_mat_solver_type": _choice(
        "petsc", "mumps", "superlu", "superlu_dist", "umfpack", "klu", "cholmod"
    ),
    "pc_factor_mat_ordering_type": _choice(
        "natural", "nd", "1wd", "rcm", "qmd", "rowlength", "amd", "metisnd"
    ),
    "pc_factor_shift_type": _choice("none", "nonzero", "positive_definite", "inblocks"),
    "pc_factor_shift_amount": _real(0.0, 1e10),
    "pc_factor_levels": _int(0, 20),
    "pc_factor_fill": _real(1.0, 1e3),
    "pc_factor_pivot_in_blocks": _flag,
    "pc_factor_nonzeros_along_diagonal": _real(0.0, 1.0),
    "pc_sor_omega": _real(0.0, 2.0, lo_open=True),
    "pc_asm_overlap": _int(0, 100),
    "mat_mumps_icntl_7": _int(0, 7),
    "mat_mumps_icntl_13": _int(0, 1),
    "mat_mumps_icntl_14": _int(0, 1000),
    "mat_mumps_icntl_24": _int(0, 1),
    "mat_mumps_cntl_1": _real(0.0, 1.0),
    "mat_mumps_cntl_3": _real(-1e10, 1e10),
    "mat_mumps_cntl_4": _real(-1.0, 1e10),
    # to the terminal only: without a value PETSc's viewers print to stdout
    "snes_monitor": _flag,
    "snes_monitor_short": _flag,
    "snes_converged_reason": _flag,
    "snes_linesearch_monitor": _flag,
    "ksp_monitor": _flag,
    "ksp_monitor_short": _flag,
    "ksp_monitor_true_residual": _flag,
    "ksp_converged_reason": _flag,
    "snes_view": _flag,
    "ksp_view": _flag,
    "pc_view": _flag,
    "options_left": _flag,
}
"""Option (without the ``rod_`` prefix) -> value check: what a scene file may set."""

REFUSED: tuple[tuple[str, str], ...] = (
    (r".*python.*", "would make PETSc import a Python module and call it"),
    (r"options_.*", "reads more options from a file or elsewhere"),
    (
        r"(info|history|log_.*|malloc_.*|memory_.*|on_error_.*|start_in_debugger|"
        r"debugger.*|stop_for_debugger)",
        "writes files or starts programs",
    ),
    (r".*(_draw.*|_save.*|_dump.*)|viewer_.*|draw_.*", "writes files or opens windows"),
)
"""Families refused outright (regex on the name, why): a test per family keeps them refused."""


def _value_text(v) -> str:
    return repr(v) if not isinstance(v, bool) else str(v).lower()


def check_scene_options(options: dict, where: str = "solver.petsc") -> dict:
    """Check a scene file's PETSc options against :data:`ALLOWED`; returns them normalised.

    Names are taken without leading dashes and without the ``rod_`` prefix (both are dropped
    if present).

    Raises:
        SceneError: the first refused option, naming it, its value and what is allowed.
    """
    out = {}
    for raw, v in options.items():
        name = str(raw).lstrip("-")
        if name.startswith("rod_"):
            name = name[4:]
        path = f"{where}.{raw}"
        if isinstance(v, str) and re.fullmatch(r"\s*(python|shell)\s*", v, re.IGNORECASE):
            raise SceneError(
                f"{path}: {v!r} is refused in a scene file: a {v.strip()} type "
                "runs code set from Python; give it on the command line "
                f"(-rod_{name} {v.strip()}) if you mean it"
            )
        for pattern, why in REFUSED:
            if re.fullmatch(pattern, name):
                raise SceneError(
                    f"{path}: refused in a scene file: it {why} (scene files are "
                    "shared; give it on the command line as -rod_"
                    f"{name} if you mean it)"
                )
        check = ALLOWED.get(name)
        if check is None:
            near = difflib.get_close_matches(name, list(ALLOWED), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise SceneError(
                f"{path}: not an option a scene file may set{hint} (the allowed "
                "families: docs/user-guide/petsc-options.md; the command line may give "
                f"any option: -rod_{name} ...)"
            )
        bad = check(v)
        if bad is not None:
            raise SceneError(f"{path}: {_value_text(v)} is not allowed; allowed {bad}")
        out[name] = v
    return out


def _option_text(v) -> str:
    if v is True:
        return ""
    if v is False:
        return "false"
    return str(v)


def check_command_line_options(
    options: dict | None, kind: str, scene_options: dict | None = None
) -> None:
    """Try the FE solver's PETSc options on a 2 x 2 linear system before the run.

    ``options`` (the command line's, free) over ``scene_options`` over the solver's defaults
    are set under a private prefix, a SNES and its KSP/PC are configured from them and one
    linear solve is done, with PETSc's error output captured. No-op without options.

    Raises:
        SceneError: options given to the MoL solver (it has no PETSc), or the first option
            PETSc refuses, with PETSc's own reason (e.g. ``Unable to find requested PC type
            nonexistent``).
    """
    options = dict(options or {})
    if not options:
        return
    if kind != "fe":
        raise SceneError(
            f"-rod_{next(iter(options))}: PETSc options apply to the FE solver only, not {kind!r}"
        )
    reason = _probe({**(scene_options or {}), **options})
    if reason is None:
        return
    # name the option at fault: the first one that fails on its own
    for name, value in options.items():
        alone = _probe({**(scene_options or {}), name: value})
        if alone is not None:
            text = f"-rod_{name}" + (f" {_option_text(value)}" if _option_text(value) else "")
            raise SceneError(f"{text}: refused by PETSc: {alone}")
    raise SceneError(
        f"PETSc options {' '.join(f'-rod_{k}' for k in options)}: refused by "
        f"PETSc together: {reason}"
    )


_PROBES = [0]


def _probe(options: dict) -> str | None:
    """None if PETSc takes ``options`` (plus the FE defaults), else its last error line."""
    import dolfinx_solver  # noqa: F401  (before petsc4py: sets up the MPI libraries)
    from petsc4py import PETSc

    from fem.fe import DEFAULT_PETSC_OPTIONS

    _PROBES[0] += 1
    prefix = f"gyrorodprobe{_PROBES[0]}_"
    opts = PETSc.Options()
    merged = {**DEFAULT_PETSC_OPTIONS, **options}
    names = []
    for k, v in merged.items():
        opts[prefix + str(k).lstrip("-")] = _option_text(v)
        names.append(prefix + str(k).lstrip("-"))
    A = PETSc.Mat().createAIJ([2, 2], nnz=1, comm=PETSc.COMM_SELF)
    A.setValue(0, 0, 2.0)
    A.setValue(1, 1, 3.0)
    A.assemble()
    snes = PETSc.SNES().create(PETSc.COMM_SELF)
    snes.setOptionsPrefix(prefix)
    with tempfile.TemporaryFile() as err:
        # PETSc prints its error stack to fd 2, or (petsc4py, when sys.stderr is not the
        # process's) to sys.stderr: capture both and keep the message
        saved, py_err = os.dup(2), sys.stderr
        os.dup2(err.fileno(), 2)
        sys.stderr = py_buf = io.StringIO()
        PETSc.Sys.pushErrorHandler("traceback")  # (petsc4py's own handler prints nothing)
        try:
            snes.setFromOptions()
            ksp = snes.getKSP()
            ksp.setOperators(A)
            ksp.setUp()
            b, x = A.createVecLeft(), A.createVecRight()
            b.set(1.0)
            ksp.solve(b, x)
            failed = None
        except PETSc.Error as exc:
            failed = exc
        finally:
            PETSc.Sys.popErrorHandler()
            sys.stderr = py_err
            os.dup2(saved, 2)
            os.close(saved)
            snes.destroy()
            A.destroy()
            for n in names:
                opts.delValue(n)
        if failed is None:
            return None
        err.seek(0)
        text = err.read().decode(errors="replace") + "\n" + py_buf.getvalue()
    message = _last_message(text)
    text = message if message is not None else f"PETSc error code {failed.ierr}"
    return text.replace(prefix, "")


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
