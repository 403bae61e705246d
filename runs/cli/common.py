"""What every ``gyrorod`` subcommand shares: PETSc arguments, PETSc's signal handler, errors."""

from __future__ import annotations

from runs.errors import SceneError
from runs.scene.sections import SOLVER_KINDS

SOLVER_CHOICES = tuple(sorted(SOLVER_KINDS, reverse=True))
"""``--solver``'s choices as the help has always listed them ({mol,fe})."""


def petsc_args_to_dict(args: list[str], prefix: str = "-rod_") -> dict:
    """['-rod_snes_monitor', '-rod_snes_rtol', '1e-9'] -> {'snes_monitor': '', ...}."""
    out: dict[str, str] = {}
    i = 0
    while i < len(args):
        a = args[i]
        if not a.startswith(prefix):
            raise SceneError(f"unknown argument {a!r} (PETSc options must start with {prefix})")
        key = a[len(prefix) :]
        val = ""
        if i + 1 < len(args) and not (args[i + 1].startswith("-") and not _is_number(args[i + 1])):
            val = args[i + 1]
            i += 1
        out[key] = val
        i += 1
    return out


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def petsc_without_signal_handler() -> None:
    """Initialise PETSc now and remove the signal handler it installs.

    PETSc's handler aborts the process on SIGTERM (no files closed) and on SIGPIPE (``gyrorod
    buckling SCENE | head`` would end in MPI_Abort instead of quietly); Python's own handling
    (KeyboardInterrupt, BrokenPipeError, ours for SIGTERM) is what the commands rely on.
    """
    from fem.petsc_init import PETSc

    PETSc.Sys.popSignalHandler()


def os_error(exc: OSError) -> str:
    """An OSError in one line: what failed, on which file (``[Errno 28] No space left ...``)."""
    name = getattr(exc, "filename", None)
    what = exc.strerror or str(exc)
    code = f"[Errno {exc.errno}] " if exc.errno else ""
    return f"{code}{what}" + (f": {name}" if name else "")


def numbers(text, kind, name):
    """A comma-separated list of numbers of ``--name``, or a SceneError."""
    try:
        return [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SceneError(f"--{name}: {text!r} is not a comma-separated list of numbers") from None
