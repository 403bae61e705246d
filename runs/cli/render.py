"""``gyrorod render``: animate a run (MP4, GIF) and write PNG snapshots (``postprocess.render``)."""

from __future__ import annotations

import sys

from postprocess.render import DEFAULT_FPS, DEFAULT_SIZE, RenderError, render_run, report
from postprocess.rundata import FIELDS


def add_parser(sub) -> None:
    """The ``gyrorod render`` subcommand."""
    p = sub.add_parser(
        "render",
        help="animate a run (MP4/GIF) and write PNG snapshots",
        description="Render a finished or interrupted run off-screen with "
        "pyvista: the rod as a strip of width b and thickness h(s), coloured by "
        "a field, in the rotating or the lab frame.",
    )
    p.add_argument(
        "run_dir", metavar="RUN_DIR", help="a run directory (gyrorod run --out), or DIR.partial"
    )
    p.add_argument(
        "--field", default="tension", help="colour: " + ", ".join(FIELDS) + " (default tension)"
    )
    p.add_argument(
        "--frame",
        default="rotating",
        help="rotating (camera on the arm) or lab (the arm turning by phi(t)); default rotating",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=DEFAULT_FPS,
        help=f"movie frames per second (default {DEFAULT_FPS:g})",
    )
    p.add_argument("--every", type=int, default=1, help="use every n-th frame (default 1)")
    p.add_argument(
        "--size",
        default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}",
        help="WIDTHxHEIGHT in pixels (default %(default)s)",
    )
    p.add_argument(
        "--out",
        help="movie file, .mp4 or .gif (default RUN_DIR/render/"
        "<frame>_<field>.mp4); with --no-movie a directory",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="replace files of an earlier render (else kept)"
    )
    _add_picture_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")


def _add_picture_options(p) -> None:
    """Snapshots, movie, trail, panel and camera tilt."""
    p.add_argument(
        "--snapshot",
        action="append",
        metavar="T",
        help="also write a PNG of the frame nearest T seconds (within the run), or 'end' "
        "(repeatable; default: end; 'none': no PNG)",
    )
    p.add_argument("--no-movie", action="store_true", help="write only the snapshots")
    p.add_argument(
        "--trail", action="store_true", help="draw the free end's (arch: the midpoint's) path"
    )
    p.add_argument(
        "--panel",
        help="side panel: Ym against t or Omega (give t or Omega), drawn up to the current "
        "time, with the onset (arch: the snap) marked",
    )
    p.add_argument(
        "--tilt",
        type=float,
        default=0.0,
        help="camera tilt about x in degrees (0: down the rotation axis; a tilt shows the width b)",
    )


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise RenderError(f"--size: {text!r} is not WIDTHxHEIGHT, e.g. 960x540") from None
    return w, h


def cmd(args) -> int:
    """Run ``gyrorod render``: 0; 2 with one line on bad input; 130 on Ctrl-C."""
    try:
        res = render_run(
            args.run_dir,
            args.out,
            field=args.field,
            frame=args.frame,
            fps=args.fps,
            every=args.every,
            size=_size(args.size),
            trail=args.trail,
            panel=args.panel,
            tilt=args.tilt,
            snapshots=args.snapshot or ("end",),
            movie=not args.no_movie,
            overwrite=args.overwrite,
            quiet=args.quiet,
        )
    except RenderError as exc:
        print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gyrorod: render interrupted; the file being written was removed", file=sys.stderr)
        return 130
    if not args.quiet:
        print(report(res))
    return 0
