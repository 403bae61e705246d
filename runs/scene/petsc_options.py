"""PETSc options for the FE solver: the allow-list of what a scene file may set.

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

The command line (``-rod_...``) is the user's own and stays free; its options are tried before
the run (``runs.scene.petsc_command_line``).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable

from runs.errors import SceneError, shown, shown_key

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
    return shown(v) if not isinstance(v, bool) else str(v).lower()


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
        path = f"{where}.{shown_key(raw)}"
        if isinstance(v, str) and re.fullmatch(r"\s*(python|shell)\s*", v, re.IGNORECASE):
            raise SceneError(
                f"{path}: {shown(v)} is refused in a scene file: a {v.strip()} type "
                "runs code set from Python; give it on the command line "
                f"(-rod_{shown_key(name)} {v.strip()}) if you mean it"
            )
        for pattern, why in REFUSED:
            if re.fullmatch(pattern, name):
                raise SceneError(
                    f"{path}: refused in a scene file: it {why} (scene files are "
                    "shared; give it on the command line as -rod_"
                    f"{shown_key(name)} if you mean it)"
                )
        check = ALLOWED.get(name)
        if check is None:
            near = difflib.get_close_matches(name, list(ALLOWED), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise SceneError(
                f"{path}: not an option a scene file may set{hint} (the allowed "
                "families: docs/user-guide/petsc-options.md; the command line may give "
                f"any option: -rod_{shown_key(name)} ...)"
            )
        bad = check(v)
        if bad is not None:
            raise SceneError(f"{path}: {_value_text(v)} is not allowed; allowed {bad}")
        out[name] = v
    return out
