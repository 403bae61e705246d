"""``gyrorod convergence``: a mesh or time-step ladder of a scene, its table and plot."""

from __future__ import annotations

from pathlib import Path

from runs.cli.common import SOLVER_CHOICES, numbers
from runs.scene.files import load_scene, resolve_scene_path


def add_parser(sub) -> None:
    """Add ``convergence`` to ``gyrorod``'s subparsers."""
    conv = sub.add_parser(
        "convergence",
        help="mesh or time-step convergence study of a scene",
        description="Run a scene on a ladder of meshes (--elements) or time steps (--dt), "
        "the other held at the scene's value, and report the error of one quantity (a "
        "time series' max over the run, or a headline scalar) per level, the observed and "
        "fitted orders: a table, convergence.csv and a log-log plot (convergence.png, "
        "convergence.pdf).",
    )
    conv.add_argument("scene", help="scene TOML file or shipped scene name")
    conv.add_argument(
        "--solver", choices=SOLVER_CHOICES, help="solver (default: the scene's [solver] kind)"
    )
    conv.add_argument(
        "--elements",
        default=None,
        metavar="N1,N2,...",
        help="element ladder, comma list, e.g. 8,16,32,64 (default: the scene's elements, "
        "held; auto: resolved first, as the output says)",
    )
    conv.add_argument(
        "--dt",
        default=None,
        metavar="DT1,DT2,...",
        help="time-step ladder in s, comma list, each dividing the largest "
        "(default: the scene's time step, held; auto: resolved first, as the output says; "
        "the MoL has none: its ladder is --elements, its rtol held)",
    )
    conv.add_argument(
        "--quantity",
        default="Ym",
        choices=("Ym", "tip", "N", "C_c", "Omega_c", "t_c", "t_snap"),
        help="what is compared: a time series, its error the max over the run: Ym "
        "(midpoint deflection y(L/2)/L, dimensionless), tip (inner-end position x, y, in "
        "m), N (clamp force N_x, N_y, in N); or a headline scalar: C_c, Omega_c [rad/s], "
        "t_c [s] (cantilevers), t_snap [s] (arches); default Ym",
    )
    conv.add_argument(
        "--reference",
        default="finest",
        choices=("finest", "richardson"),
        help="what the errors are measured against: the finest level, or a "
        "Richardson extrapolation of the three finest (it assumes the order "
        "estimated from them, so the orders it gives there are circular)",
    )
    conv.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scene key for every level (repeatable)",
    )
    conv.add_argument("--out", help="output directory (default results/<scene>-convergence)")


def cmd(args) -> int:
    """``gyrorod convergence``: a mesh or time-step ladder of a scene, table and plot."""
    from runs.verification.convergence import convergence_study, write_report

    scene = load_scene(resolve_scene_path(args.scene), args.set)
    els = numbers(args.elements, int, "elements") if args.elements else None
    dts = numbers(args.dt, float, "dt") if args.dt else None
    study = convergence_study(scene, els, dts, args.quantity, args.solver, args.reference)
    out = Path(args.out) if args.out else Path("results") / f"{scene.name}-convergence"
    text, shown = write_report(study, out)
    print(text)
    names = ["convergence.csv"] + [Path(f).name for f in shown["files"]]
    print(f"-> {out}/" + ", ".join(names))
    return 0
