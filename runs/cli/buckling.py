"""``gyrorod buckling``: a scene's C* and Omega*, and the uniform cantilever's C*(delta) table."""

from __future__ import annotations

import sys
from pathlib import Path

from postprocess.io import atomic_write_text
from runs.cli.common import petsc_without_signal_handler
from runs.errors import SceneError
from runs.scene.files import load_scene, resolve_scene_path


def add_parser(sub) -> None:
    """Add ``buckling`` to ``gyrorod``'s subparsers."""
    buck = sub.add_parser(
        "buckling",
        help="linear buckling threshold C* and Omega* of a "
        "scene's rod, or C*(delta) and the weakly-nonlinear constants c1, c2, "
        "c3 of the uniform straight cantilever",
        description="With SCENE: the FE and shooting threshold C* of the "
        "scene's rod (its delta and sections, made straight and unloaded) and "
        "the matching Omega*. With --delta (or neither): the S.M.'s C*(delta), "
        "c1, c2, c3 table of the uniform straight cantilever.",
    )
    buck.add_argument(
        "scene",
        nargs="*",
        metavar="SCENE",
        help="scene TOML file(s) or shipped scene name(s) (cantilevers)",
    )
    buck.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a key of every SCENE (repeatable)",
    )
    buck.add_argument(
        "--delta",
        type=float,
        action="append",
        metavar="D",
        help="L/R for the uniform-cantilever table (repeatable; default 0 when no SCENE is given)",
    )
    buck.add_argument("--out", help="write the rows (table and scenes) as JSON to this file")
    buck.add_argument(
        "--fe-elements",
        type=int,
        default=32,
        metavar="N",
        help="P2 elements of the FE linear buckling eigenproblem (default 32; "
        "0: skip the FE in the delta table)",
    )


def cmd(args) -> int:
    """``gyrorod buckling``: a scene's C* and Omega*, and/or the C*(delta), c1, c2, c3 table."""
    import json

    scenes = [load_scene(resolve_scene_path(s), args.set) for s in args.scene]
    if args.set and not scenes:
        raise SceneError("--set: needs a SCENE (the delta table has no scene keys)")
    deltas = args.delta or ([] if scenes else [0.0])
    for d in deltas:
        if not (0.0 <= d <= 5.0):
            raise SceneError(f"--delta: {d!r} is out of range; allowed [0, 5]")
    most = _max_elements()
    if args.fe_elements < 0 or 0 < args.fe_elements < 2 or args.fe_elements > most:
        raise SceneError(
            f"--fe-elements: {args.fe_elements!r} is out of range; allowed 0 or 2 to {most} "
            "(discretization.elements' range)"
        )
    if args.fe_elements or scenes:
        petsc_without_signal_handler()
    rows = _delta_table(deltas, args.fe_elements) if deltas else []
    if scenes and _scene_rows(scenes, args.fe_elements, rows) != 0:
        return 3
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(rows, indent=2) + "\n")
    return 0


def _max_elements() -> int:
    """The most FE elements a scene may have (``discretization.elements``' declared range)."""
    from dataclasses import fields

    from runs.scene.sections import Discretization

    spec = {f.name: f for f in fields(Discretization)}["elements"].metadata["key"]
    return int(spec.hi)


def _scene_rows(scenes, fe_elements: int, rows: list) -> int:
    """Each scene's C* and Omega*, printed and appended to ``rows``; 3 if an FE solve fails."""
    from fem.problem import SolverError
    from runs.equilibrium.buckling import check_has_threshold, format_scene, scene_buckling

    if fe_elements == 0:
        raise SceneError("--fe-elements: 0 skips the FE, which a SCENE needs; allowed >= 4")
    for sc in scenes:  # checked (arch, no load) before any eigenproblem is solved
        check_has_threshold(sc)
    for i, sc in enumerate(scenes):
        try:
            row = scene_buckling(sc, fe_elements)
        except SolverError as exc:
            print(
                f"gyrorod: buckling: scene {sc.name!r}: the FE eigenproblem failed: {exc}",
                file=sys.stderr,
            )
            return 3
        print(("\n" if rows or i else "") + format_scene(row))
        rows.append(row)
    return 0


def _delta_table(deltas, fe_elements: int) -> list[dict]:
    """The uniform straight cantilever's C*(delta), c1, c2, c3 rows, printed."""
    from fem.weakly_nonlinear import table

    rows = table(deltas)
    if fe_elements:
        from fem.stability import fe_buckling_table

        fe_rows = fe_buckling_table(deltas, fe_elements, with_reference=False)
        for r, fe in zip(rows, fe_rows, strict=True):
            r.update({k: fe[k] for k in ("C_star_fe", "c1_fe", "c2_fe", "c3_fe", "elements")})
    print(
        "shooting (S.M. eq. phiproblem)"
        + (f"; FE: P2, {fe_elements} elements" if fe_elements else "")
    )
    print(
        f"{'delta':>7} {'C*':>12} {'c1':>11} {'c2':>11} {'c3':>11} {'E_c/kappa0':>11}"
        + (f" {'C* FE':>12} {'c1 FE':>11}" if fe_elements else "")
    )
    for r in rows:
        line = (
            f"{r['delta']:7.4g} {r['C_star']:12.8f} {r['c1']:11.7f} {r['c2']:11.7f} "
            f"{r['c3']:11.7f} {r['E_c_over_kappa']:11.5g}"
        )
        if fe_elements:
            line += f" {r['C_star_fe']:12.8f} {r['c1_fe']:11.7f}"
        print(line)
    return rows
