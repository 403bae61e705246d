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
import os
import sys
from importlib.metadata import version as _version

from runs.cli import branch, buckling, convergence, keys, render, run, sweep
from runs.cli.common import os_error
from runs.errors import SceneError

EXIT_CODES = {
    0: "done",
    1: "sweep: some points failed (each is stored with its error)",
    2: "bad input: a scene value, option or file; a run directory that is busy (another "
    "writer), foreign or damaged; refused before anything is written",
    3: "the solver failed (the run's files up to the last good step are in DIR.partial)",
    4: "results could not be written (disk full, permissions, a read-only file system)",
    130: "interrupted by Ctrl-C or SIGTERM (a run: resumable with --resume; a sweep: "
    "finished points are stored)",
    141: "stdout was closed early (gyrorod keys | head)",
}
"""Every exit status of ``gyrorod`` and what it means (the docs' table of exit status)."""


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="gyrorod",
        description="Slender elastic rods on unsteadily rotating frames (FE and MoL solvers).",
    )
    ap.add_argument("--version", action="version", version=f"gyrorod {_version('gyrorod')}")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in (run, convergence, buckling, sweep, branch, render):
        command.add_parser(sub)
    keys.add_parsers(sub)
    return ap


COMMANDS = {
    "convergence": convergence.cmd,
    "buckling": buckling.cmd,
    "sweep": sweep.cmd,
    "branch": branch.cmd,
    "render": render.cmd,
    "keys": keys.cmd_keys,
    "scenes": keys.cmd_scenes,
}
"""Each subcommand (but ``run``, which also takes PETSc options) and what runs it."""


def main(argv: list[str] | None = None) -> int:
    """Run ``gyrorod`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    A closed pipe (``gyrorod keys | head``) ends it quietly with 141.
    """
    try:
        rc = _main(argv)
        sys.stdout.flush()  # (inside the try: a pipe closed early fails here, not at exit)
        return rc
    except BrokenPipeError:
        # Python ignores SIGPIPE, so the write raised; point stdout at /dev/null so that the
        # interpreter's own flush at exit does not raise again, and exit as a killed writer
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = _parser()
    args, extra = ap.parse_known_args(argv)
    try:
        if args.command == "run":
            return run.cmd(args, extra)
        if extra:
            ap.error(f"unrecognized arguments: {' '.join(extra)}")
        return COMMANDS[args.command](args)
    except SceneError as exc:
        print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if isinstance(exc, BrokenPipeError):
            raise
        print(f"gyrorod: error: cannot write: {os_error(exc)}", file=sys.stderr)
        return 4
