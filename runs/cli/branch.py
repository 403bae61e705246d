"""``gyrorod branch``: quasi-static equilibrium branches of a scene, with stability.

    gyrorod branch SCENE --param C|E|Omega --to VALUE [--from VALUE] [--out DIR]
                   [--C C0] [--E E0] [--alpha A] [--elements N] [--method arclength|natural]
                   [--ds DS] [--ds-max DS] [--max-points N] [--switch] [--set SECTION.KEY=V]

The scene gives the rod (support, delta, sections, natural curvature, chi) and the default loads;
inertia, damping and Coriolis are never assembled (quasi-static). Parameters:

    C      centrifugal number, E held at --E (default 0);
    E      Euler number, C held at --C (default 0);
    Omega  angular velocity in rad/s with the angular acceleration alpha held (default the
           scene's [loading] alpha, --alpha 0 for the perfect problem): C = k Omega^2,
           E = k alpha, k = rhoA R L^3 / B (the quasi-static counterpart of a ramp).

The branch starts at the equilibrium at --from (default 0; reached from the rest state by load
increments) and is traced by pseudo-arclength (default) or natural-parameter continuation
(``fem.continuation``, ``runs.equilibrium.branch``). Each point carries the stability of
``fem.stability``. With --switch, the first bifurcation found on the branch is refined and both
bifurcating branches are traced to --to as well (e.g. the perfect pitchfork of the straight
cantilever). With --mirror, the disconnected branch of an imperfect pitchfork is traced from the
mirror image of the end state (through its fold and back along its unstable part).

Output (DIR, default results/<scene>-branch-<param>):
    branch.csv   one row per point: branch label, p, C, E, Omega (if param Omega), Ym,
                 theta(0), Y(0), stable, lambda_min (smallest omega^2), dp/ds, Newton its, ds;
    events.csv   folds and bifurcations: branch, kind, p, Ym;
    branch.png, branch.pdf   Ym vs p: stable solid, unstable dashed, folds (o) and
                 bifurcations (x) marked.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from runs.equilibrium.branch import PARAMS, branch_elements
from runs.errors import SceneError
from runs.scene.files import load_scene, resolve_scene_path
from runs.scene.keys import spec
from runs.scene.limits import MAX_LOAD_NUMBER
from runs.scene.sections import Discretization

DESCRIPTION = """\
Trace a quasi-static equilibrium branch of a scene's rod, with its stability, folds and
bifurcations (inertia, damping and Coriolis are not assembled). The parameter is
  C      the centrifugal number, E held at --E (default 0);
  E      the Euler number, C held at --C (default 0);
  Omega  the angular velocity in rad/s, the angular acceleration held at --alpha (default the
         scene's loading.alpha): the quasi-static counterpart of a ramp.
The mesh is the scene's discretization.elements (auto: the FE run's first choice for the
scene's accuracy target, printed) unless --elements is given.
Writes branch.csv, events.csv and branch.png / branch.pdf into --out."""
"""The subcommand's description (``gyrorod branch --help``), plain text."""


def add_parser(sub) -> None:
    """Add ``branch`` to ``gyrorod``'s subparsers."""
    p = sub.add_parser(
        "branch",
        help="trace a quasi-static equilibrium branch of a scene "
        "with stability, folds and bifurcations",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", help="scene TOML file or shipped scene name")
    p.add_argument(
        "--param", required=True, choices=PARAMS, help="the parameter traced (see above)"
    )
    p.add_argument("--to", type=float, required=True, help="end value of the parameter")
    p.add_argument("--from", dest="start", type=float, default=0.0, help="start value (default 0)")
    p.add_argument("--C", type=float, default=0.0, help="C held when --param E")
    p.add_argument("--E", type=float, default=0.0, help="E held when --param C")
    p.add_argument(
        "--alpha",
        type=float,
        default=None,
        help="rad/s^2 held when --param Omega (default the scene's loading.alpha)",
    )
    p.add_argument(
        "--elements",
        type=int,
        default=None,
        help="P2 elements of the static problem (default: the scene's discretization.elements; "
        "auto: the FE run's first choice for its accuracy)",
    )
    _add_continuation_arguments(p)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scene key (repeatable), e.g. geometry.natural_curvature=1.5",
    )
    p.add_argument("--out", help="output directory (default results/<scene>-branch-<param>)")
    p.add_argument("--quiet", action="store_true", help="print no progress, events or file list")


def _add_continuation_arguments(p) -> None:
    """How the branch is traced: method, steps, points, switching and the mirror branch."""
    p.add_argument(
        "--method",
        choices=("arclength", "natural"),
        default="arclength",
        help="pseudo-arclength continuation (through folds; default) or natural-parameter "
        "steps (stops at a fold)",
    )
    p.add_argument(
        "--ds", type=float, default=0.01, help="initial step (scaled arclength; default 0.01)"
    )
    p.add_argument(
        "--ds-max",
        type=float,
        default=0.05,
        help="largest step (scaled arclength; default 0.05), in (0, 1]",
    )
    p.add_argument(
        "--max-points",
        type=int,
        default=400,
        help="points of a branch at most (default 400)",
    )
    p.add_argument(
        "--switch",
        action="store_true",
        help="also trace the branches bifurcating at the first bifurcation",
    )
    p.add_argument(
        "--mirror",
        action="store_true",
        help="also trace the disconnected branch: from the mirror image (Y -> -Y) of "
        "the end state, back through its fold",
    )


def check_arguments(args, scene) -> None:
    """Refuse ``gyrorod branch`` arguments no branch can be traced with (before any solve).

    Every number must be finite; C and Omega are not negative (C = rhoA Omega^2 R L^3 / B, and
    Omega's sign does not change C) and stay within ``runs.scene.limits.MAX_LOAD_NUMBER``; ``--to``
    differs from ``--from``; steps and counts are positive; ``--elements`` is in the scene key's
    range.

    Raises:
        SceneError: naming the argument, its value and what is allowed.
    """
    k = scene.groups().centrifugal_per_omega2
    bound = {"C": MAX_LOAD_NUMBER, "E": MAX_LOAD_NUMBER, "Omega": math.sqrt(MAX_LOAD_NUMBER / k)}[
        args.param
    ]
    low = -bound if args.param == "E" else 0.0
    for flag, v in (("--to", args.to), ("--from", args.start)):
        if not (math.isfinite(v) and low <= v <= bound):
            raise SceneError(
                f"{flag}: {v!r} is out of range for --param {args.param}; allowed "
                f"[{low:g}, {bound:.6g}]"
                + (" (C and Omega are not negative)" if args.param != "E" else "")
            )
    if args.to == args.start:
        raise SceneError(f"--to: {args.to!r} equals --from; nothing to trace")
    for flag, v, lo in (("--C", args.C, 0.0), ("--E", args.E, -MAX_LOAD_NUMBER)):
        if not (math.isfinite(v) and lo <= v <= MAX_LOAD_NUMBER):
            raise SceneError(
                f"{flag}: {v!r} is out of range; allowed [{lo:g}, {MAX_LOAD_NUMBER:g}]"
            )
    if args.alpha is not None and not (
        math.isfinite(args.alpha) and abs(args.alpha) * k <= MAX_LOAD_NUMBER
    ):
        raise SceneError(
            f"--alpha: {args.alpha!r} is out of range; allowed a finite number "
            f"with |alpha| <= {MAX_LOAD_NUMBER / k:.6g} rad/s^2"
        )
    for flag, v in (("--ds", args.ds), ("--ds-max", args.ds_max)):
        if not (math.isfinite(v) and 0 < v <= 1):
            raise SceneError(f"{flag}: {v!r} is out of range; allowed (0, 1]")
    if args.ds > args.ds_max:
        raise SceneError(f"--ds: {args.ds!r} exceeds --ds-max = {args.ds_max!r}")
    if not 1 <= args.max_points <= 100000:
        raise SceneError(f"--max-points: {args.max_points!r} is out of range; allowed [1, 100000]")
    if args.elements is not None:
        m = spec(Discretization, "elements")
        if not m.lo <= args.elements <= m.hi:
            raise SceneError(
                f"--elements: {args.elements!r} is out of range; allowed [{m.lo}, {m.hi}]"
            )
    if args.out is not None and not str(args.out).strip():
        raise SceneError("--out '': an empty path; give the output directory")


def cmd(args) -> int:
    """Run ``gyrorod branch`` from parsed arguments (0 on success, 2 on a scene error)."""
    from fem.problem import SolverError
    from runs.equilibrium.branch import branch_scene, write_outputs

    try:
        scene = load_scene(resolve_scene_path(args.scene), args.set)
        check_arguments(args, scene)
    except SceneError as exc:
        print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("results") / f"{scene.name}-branch-{args.param}"
    n, source = branch_elements(scene, args.elements)
    if not args.quiet:
        print(f"gyrorod branch: {n} elements ({source})")
    try:
        branches, path, k = branch_scene(
            scene,
            args.param,
            args.to,
            args.start,
            C0=args.C,
            E0=args.E,
            alpha=args.alpha,
            elements=n,
            method=args.method,
            ds=args.ds,
            ds_max=args.ds_max,
            max_points=args.max_points,
            switch=args.switch,
            mirror=args.mirror,
            quiet=args.quiet,
        )
    except SolverError as exc:
        print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 1
    title = f"{scene.name}: {args.param}, {n} elements"
    write_outputs(branches, path, out, args.param, k, title=title)
    if not args.quiet:
        for lab, b in branches.items():
            for e in b.events:
                print(f"  {lab}: {e.kind} at {args.param} = {e.p:.8g} (Ym = {e.Ym:.4g})")
        print(f"-> {out}/branch.csv, events.csv, branch.png")
    return 0
