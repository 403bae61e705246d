"""``gyrorod run``: run a scene (or ``--resume DIR``), report its headline numbers, exit status.

Ctrl-C or SIGTERM stop the run after the output being computed: its files closed, a checkpoint
and the summary marked incomplete (exit 130, resumable); a second signal stops at once, except
while the run writes how it ended.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from runs.cli.common import (
    SOLVER_CHOICES,
    os_error,
    petsc_args_to_dict,
    petsc_without_signal_handler,
)
from runs.cli.report import report_line, transient_note
from runs.errors import SceneError
from runs.run.stop import StopState
from runs.scene.files import load_scene, resolve_scene_path

PETSC_EPILOG = """\
PETSc options (FE solver): give them after the other arguments with the prefix -rod_, e.g.
  gyrorod run cantilever_straight -rod_snes_monitor -rod_snes_rtol 1e-10
They are tried on a small system before the run (an unknown type or a malformed value is
refused before anything is written). A scene file may set options too, in its [solver.petsc]
table, but only those of an allow-list (no files written, no code run): see the user guide,
PETSc options."""
"""The end of ``gyrorod run --help``: how PETSc options are given."""


def add_parser(sub) -> None:
    """Add ``run`` to ``gyrorod``'s subparsers."""
    run = sub.add_parser(
        "run",
        help="run a scene and write its results",
        description="Run a scene (a TOML file or a shipped scene's name) with the FE or the "
        "MoL solver, write its results into --out and print one line with its headline "
        "numbers and their error bars.",
        epilog=PETSC_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("scene", nargs="?", help="scene TOML file or shipped scene name")
    run.add_argument(
        "--resume",
        metavar="DIR",
        help="continue the interrupted run in DIR "
        "from its last checkpoint (its scene.toml; no SCENE, --set or --solver)",
    )
    run.add_argument("--solver", choices=SOLVER_CHOICES, help="override [solver] kind")
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scene key (repeatable), e.g. geometry.length=0.05",
    )
    run.add_argument(
        "--out",
        help="output directory (default results/<scene>-<solver>); "
        "written as OUT.partial and moved to OUT when the run completes",
    )
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="replace OUT even if it holds "
        "other files, and discard an interrupted run in OUT.partial",
    )
    run.add_argument(
        "--wait",
        action="store_true",
        help="if another gyrorod process is writing OUT, wait for it instead of refusing",
    )
    run.add_argument(
        "--quiet",
        action="store_true",
        help="no progress display (start line, progress bar, companions); the one-line "
        "report and warnings still print",
    )


def cmd(args, extra) -> int:
    """``gyrorod run``: a scene, or ``--resume DIR``; ``extra`` holds the -rod_ PETSc options."""
    from runs.run.rundir import check_out_path
    from runs.run.runner import resume_run, run_scene

    petsc = petsc_args_to_dict(extra)
    if args.resume is not None:
        if args.scene or args.set or args.solver or args.out is not None or args.overwrite:
            raise SceneError(
                "--resume DIR takes no SCENE, --set, --solver, --out or "
                "--overwrite: the run continues with the scene in DIR/scene.toml"
            )
        check_out_path(args.resume, "--resume")
        out = Path(args.resume)
        return _run_reporting(
            lambda stop: resume_run(
                out, quiet=args.quiet, petsc_options=petsc, wait=args.wait, stop=stop
            ),
            out,
        )
    if args.scene is None:
        raise SceneError("run: give a SCENE (a TOML file or a shipped scene name) or --resume DIR")
    if args.out is not None:
        check_out_path(args.out)  # (before reading the scene: an empty --out is no default)
    scene = load_scene(resolve_scene_path(args.scene), args.set)
    kind = args.solver or scene.solver.kind
    out = Path(args.out) if args.out is not None else Path("results") / f"{scene.name}-{kind}"
    if not args.quiet:
        g = scene.groups()
        print(
            f"gyrorod: scene {scene.name!r}, solver {kind}, t* = {g.t_star:.4g} s, "
            f"delta = {g.delta:.4g}, Upsilon = {g.damping_number:.4g}, "
            f"kappa0_hat = {g.kappa0_hat:.4g}, C/Omega^2 = {g.centrifugal_per_omega2:.4g} s^2"
        )
    return _run_reporting(
        lambda stop: run_scene(
            scene,
            kind,
            out,
            quiet=args.quiet,
            petsc_options=petsc,
            overwrite=args.overwrite,
            wait=args.wait,
            stop=stop,
        ),
        out,
    )


def stop_handler(stop: StopState):
    """The handler of Ctrl-C and `kill` (SIGTERM): stop the run after the output being computed.

    The run ends with its files closed, a checkpoint and the summary marked incomplete; a
    second signal stops at once (KeyboardInterrupt, which the run handles the same way, minus
    the last output), except while the run writes how it ended: cutting that short would
    leave a summary that does not say (the signal is then ignored; the run is about to end
    anyway), and held while a checkpoint is written (it stops the run right after).
    """

    def handle(signum, frame):
        if stop.requested and not stop.finishing:
            stop.interrupt()
        else:
            stop.request()

    return handle


def _run_reporting(run, out) -> int:
    """Run ``run(stop)`` under the stop handler; report it and return the exit status.

    The one-line report is printed also with ``--quiet`` (which hides the progress only).
    """
    from fem.problem import SolverError
    from runs.run.runner import partial_dir

    petsc_without_signal_handler()
    stop = StopState()
    handle = stop_handler(stop)
    previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGTERM, signal.SIGINT)}
    part = partial_dir(out)
    target = part.with_name(part.name[: -len(".partial")])
    try:
        res = run(stop)
    except SolverError as exc:
        print(
            f"gyrorod: solver failed: {exc}\n  results up to the last good step are in "
            f"{part} (summary.json says why); {target} is unchanged",
            file=sys.stderr,
        )
        return 3
    except KeyboardInterrupt:
        print(
            f"gyrorod: interrupted; results so far are in {part} (marked incomplete); "
            f"continue with: gyrorod run --resume {target}",
            file=sys.stderr,
        )
        return 130
    except OSError as exc:
        if not os.path.isdir(part):
            raise
        print(
            f"gyrorod: cannot write the results: {os_error(exc)}\n  what was written is in "
            f"{part}; {target} is unchanged; once fixed (free space?), continue with: "
            f"gyrorod run --resume {target}",
            file=sys.stderr,
        )
        return 4
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    s = res.summary
    for w in s.get("warnings") or ():
        print(f"gyrorod: warning: {w}", file=sys.stderr)
    if stop.requested:  # (after its steps: the run is complete, what came after is not)
        print(
            f"gyrorod: interrupted after the run's steps; the run is complete in {out}, its "
            "error estimate (or outcome check) marked interrupted",
            file=sys.stderr,
        )
        return 130
    print("  " + report_line(s) + f" -> {out}")
    if s.get("onset") == "transient":
        print("  " + transient_note(s))
    return 0
