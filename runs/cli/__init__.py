"""The ``gyrorod`` command line.

    gyrorod run SCENE [--solver mol|fe] [--set section.key=value ...] [--out DIR] [--quiet]
                      [-rod_<petsc option> [value] ...]
    gyrorod run --resume DIR [--quiet] [-rod_...]   # continue an interrupted run
    gyrorod convergence SCENE --elements 8,16,32,64 [--dt ...] [--quantity Ym|tip|N]
    gyrorod buckling [SCENE ...] [--set ...] [--delta D ...] [--fe-elements N] [--out FILE.json]
    gyrorod branch SCENE --param C|E|Omega --to VALUE [--out DIR]
    gyrorod sweep SCENE --grid key=start:stop:num ... [--bisect key=lo:hi:tol --criterion ...]
    gyrorod render RUN_DIR [--field tension] [--frame rotating|lab] [--out movie.mp4|.gif] ...
    gyrorod keys          # every scene key with unit, default, allowed range
    gyrorod scenes        # the scene files shipped in runs/scenes
    gyrorod scenes --copy NAME PATH [--force]   # copy one to edit it

SCENE is a TOML path or the name of a shipped scene (e.g. ``cantilever_straight``).

Exit status (:data:`EXIT_CODES`; the docs list them): 0 done, 1 a sweep with failed
points, 2 bad input (scene, option, a run directory that is busy, foreign or damaged; always
before anything is written), 3 the solver failed, 4 results could not be written (disk full,
permissions), 130 interrupted (Ctrl-C, SIGTERM), 141 stdout closed early.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from runs.errors import SceneError, one_line

EXIT_CODES = {
    0: "done",
    1: "sweep: some points failed (each is stored with its error)",
    2: "bad input: a scene value, option or file; a run directory that is busy (another "
    "writer), foreign or damaged; refused before anything is written",
    3: "the solver failed (the run's files up to the last good step are in DIR.partial)",
    4: "results could not be written (disk full, permissions, a read-only file system)",
    130: "interrupted by Ctrl-C or SIGTERM (a run: resumable with --resume, or complete if "
    "its steps were done and only its error estimate was cut; a sweep: finished points are "
    "stored)",
    141: "stdout was closed early (gyrorod keys | head)",
}
"""Every exit status of ``gyrorod`` and what it means (the docs' table of exit status)."""


SUBCOMMANDS = {
    "run": "run",
    "convergence": "convergence",
    "buckling": "buckling",
    "sweep": "sweep",
    "branch": "branch",
    "render": "render",
    "keys": "keys",
    "scenes": "keys",
}
"""Each subcommand and its module in ``runs.cli`` (imported when it is needed: a command
builds its own parser only, so ``gyrorod run`` imports nothing of the others)."""


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import version

        print(f"gyrorod {version('gyrorod')}")  # (on stdout, as argparse's own action)
        parser.exit()


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``gyrorod``: every subcommand's, or ``command``'s only."""
    ap = argparse.ArgumentParser(
        prog="gyrorod",
        description="Slender elastic rods on unsteadily rotating frames (FE and MoL solvers).",
    )
    ap.add_argument("--version", action=_Version, help="show the version and exit")
    sub = ap.add_subparsers(dest="command", required=True)
    names = [SUBCOMMANDS[command]] if command in SUBCOMMANDS else SUBCOMMANDS.values()
    for name in dict.fromkeys(names):
        module = importlib.import_module(f"runs.cli.{name}")
        if name == "keys":
            module.add_parsers(sub)
        else:
            module.add_parser(sub)
    return ap


def _command(name: str, args) -> int:
    """Run subcommand ``name`` (but ``run``, which also takes PETSc options)."""
    module = importlib.import_module(f"runs.cli.{SUBCOMMANDS[name]}")
    if name == "keys":
        return module.cmd_keys(args)
    if name == "scenes":
        return module.cmd_scenes(args)
    return module.cmd(args)


def main(argv: list[str] | None = None) -> int:
    """Run ``gyrorod`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    A closed pipe (``gyrorod keys | head``) ends it quietly with 141. Ctrl-C and SIGTERM end
    it with 130 from the start to the end (a run's own handler takes over while it runs):
    never death by signal, whose -15 a script cannot tell from a crash.
    """
    return _guarded(argv, exiting=False)


def console() -> None:
    """The ``gyrorod`` command: :func:`main`, then the exit with SIGTERM and Ctrl-C ignored.

    The interpreter's finalization (PETSc, DOLFINx) takes a few hundred ms after the exit
    code is known; a signal then (the second of two SIGTERMs) must not turn that code into
    death by signal.
    """
    sys.exit(_guarded(None, exiting=True))


def _guarded(argv: list[str] | None, exiting: bool) -> int:
    """:func:`main`'s body; ``exiting``: leave SIGTERM and SIGINT ignored afterwards."""
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        rc = _main(argv)
        sys.stdout.flush()  # (inside the try: a pipe closed early fails here, not at exit)
        return rc
    except KeyboardInterrupt:
        print("gyrorod: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Python ignores SIGPIPE, so the write raised; point stdout at /dev/null so that the
        # interpreter's own flush at exit does not raise again, and exit as a killed writer
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13
    finally:
        if exiting:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN if exiting else previous)


def _interrupt(signum, frame):
    """SIGTERM outside a run: as Ctrl-C (KeyboardInterrupt), so that ``main`` returns 130."""
    raise KeyboardInterrupt


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = _parser(argv[0] if argv else None)
    args, extra = ap.parse_known_args(argv)
    try:
        if args.command == "run":
            from runs.cli import run

            return run.cmd(args, extra)
        if extra:
            ap.error(f"unrecognized arguments: {' '.join(extra)}")
        return _command(args.command, args)
    except SceneError as exc:
        print(f"gyrorod: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        if isinstance(exc, BrokenPipeError):
            raise
        from runs.cli.common import os_error

        print(f"gyrorod: error: cannot write: {os_error(exc)}", file=sys.stderr)
        return 4
