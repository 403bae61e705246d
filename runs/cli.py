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

SCENE is a TOML path or the name of a shipped scene (e.g. ``cantilever_straight``).

Exit status (:data:`EXIT_CODES`; the README lists them): 0 done, 1 a sweep with failed
points, 2 bad input (scene, option, a run directory that is busy, foreign or damaged; always
before anything is written), 3 the solver failed, 4 results could not be written (disk full,
permissions), 130 interrupted (Ctrl-C, SIGTERM), 141 stdout closed early.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import version as _version
from pathlib import Path

from runs.scene import SCENES_DIR, SceneError, resolve_scene_path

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
"""Every exit status of ``gyrorod`` and what it means (the README's table)."""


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


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="gyrorod",
        description="Slender elastic rods on unsteadily rotating frames (FE and MoL solvers).",
    )
    ap.add_argument("--version", action="version", version=f"gyrorod {_version('gyrorod')}")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene and write its results")
    run.add_argument("scene", nargs="?", help="scene TOML file or shipped scene name")
    run.add_argument(
        "--resume",
        metavar="DIR",
        help="continue the interrupted run in DIR "
        "from its last checkpoint (its scene.toml; no SCENE, --set or --solver)",
    )
    run.add_argument("--solver", choices=("mol", "fe"), help="override [solver] kind")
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
    run.add_argument("--quiet", action="store_true", help="no progress bar or report")
    conv = sub.add_parser(
        "convergence",
        help="mesh or time-step convergence study of a scene",
        description="Run a scene on a ladder of meshes or time steps and "
        "report the error of one time series (max over the run) per level, "
        "the observed and fitted orders: a table, convergence.csv and a "
        "log-log plot (convergence.png, convergence.pdf).",
    )
    conv.add_argument("scene", help="scene TOML file or shipped scene name")
    conv.add_argument(
        "--solver", choices=("mol", "fe"), help="solver (default: the scene's [solver] kind)"
    )
    conv.add_argument(
        "--elements",
        default=None,
        metavar="N1,N2,...",
        help="element ladder, comma list, e.g. 8,16,32,64 (default: the scene's elements, held)",
    )
    conv.add_argument(
        "--dt",
        default=None,
        metavar="DT1,DT2,...",
        help="time-step ladder in s, comma list, each dividing the largest "
        "(default: the scene's time step, held)",
    )
    conv.add_argument(
        "--quantity",
        default="Ym",
        choices=("Ym", "tip", "N"),
        help="time series compared: Ym (midpoint deflection y(L/2)/L, "
        "dimensionless), tip (inner-end position x, y, in m) or N (clamp "
        "force N_x, N_y, in N); default Ym",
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
    from postprocess import render
    from runs import branch, sweep_cli

    sweep_cli.add_parser(sub)
    branch.add_parser(sub)
    render.add_parser(sub)
    sub.add_parser("keys", help="list every scene key with unit, default and range")
    sub.add_parser("scenes", help="list the shipped scenes")
    return ap


def cmd_run(args, extra) -> int:
    """``gyrorod run``: a scene, or ``--resume DIR``; ``extra`` holds the -rod_ PETSc options."""
    from runs.rundir import check_out_path
    from runs.runner import resume_run, run_scene
    from runs.scene import load_scene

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
            lambda: resume_run(out, quiet=args.quiet, petsc_options=petsc, wait=args.wait),
            out,
            args.quiet,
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
        lambda: run_scene(
            scene,
            kind,
            out,
            quiet=args.quiet,
            petsc_options=petsc,
            overwrite=args.overwrite,
            wait=args.wait,
        ),
        out,
        args.quiet,
    )


def _request_stop(signum, frame):
    """Stop the run on Ctrl-C or `kill` (SIGTERM) after the output being computed.

    The run ends with its files closed, a checkpoint and the summary marked incomplete; a second
    signal stops at once (KeyboardInterrupt, which the runner handles the same way, minus the last
    output), except while the run writes how it ended: cutting that short would leave a
    summary that does not say (the signal is then ignored; the run is about to end anyway).
    """
    from runs import runner

    if runner.stop_requested() and not runner.finishing():
        raise KeyboardInterrupt
    runner.request_stop()


def _petsc_without_signal_handler() -> None:
    """Initialise PETSc now and remove the signal handler it installs.

    PETSc's handler aborts the process on SIGTERM (no files closed) and on SIGPIPE (``gyrorod
    buckling SCENE | head`` would end in MPI_Abort instead of quietly); Python's own handling
    (KeyboardInterrupt, BrokenPipeError, ours for SIGTERM) is what the commands rely on.
    """
    import dolfinx_solver  # noqa: F401  (before petsc4py)
    from petsc4py import PETSc

    PETSc.Sys.popSignalHandler()


def _run_reporting(run, out, quiet) -> int:
    import signal

    from fem.problem import SolverError

    _petsc_without_signal_handler()
    previous = {sig: signal.signal(sig, _request_stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    from runs.runner import partial_dir

    part = partial_dir(out)
    target = part.with_name(part.name[: -len(".partial")])
    try:
        res = run()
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
            f"gyrorod: cannot write the results: {_os_error(exc)}\n  what was written is in "
            f"{part}; {target} is unchanged; once fixed (free space?), continue with: "
            f"gyrorod run --resume {target}",
            file=sys.stderr,
        )
        return 4
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if not quiet:
        s = res.summary
        print("  " + report_line(s) + f" -> {out}")
        if s.get("onset") == "transient":
            print("  " + transient_note(s))
    return 0


def report_line(s: dict) -> str:
    """The run's one-line report: its headline numbers with their error bars.

    ``C_c = 7.914 ± 0.001 (Omega_c = 10.0126 ± 0.0009 rad/s, t_c = 4.1525 ± 0.0002 s)`` for a
    cantilever, the snap outcome and ``t_snap ± ...`` for an arch, then max |dYm| against the
    accuracy target, the discretization and the wall times (the run's, then the companions').
    """
    from runs.estimate import plus_minus

    e = s.get("estimate") or {}
    parts = []
    if "snapped" in s:
        res = {True: "resolved", False: "NOT resolved", None: "unchecked"}[
            s.get("outcome_resolved")
        ]
        parts.append(f"snapped: {'yes' if s['snapped'] else 'no'} ({res})")
        if s.get("t_snap") is not None:
            parts.append(f"t_snap = {plus_minus(s['t_snap'], e.get('t_snap'), 's')}")
    elif s.get("C_c") is None:
        parts.append("C_c = none")
    else:
        parts.append(
            f"C_c = {plus_minus(s['C_c'], e.get('C_c'))} (Omega_c = "
            f"{plus_minus(s['Omega_c'], e.get('Omega_c'), 'rad/s')}, t_c = "
            f"{plus_minus(s['t_c'], e.get('t_c'), 's')})"
        )
    acc = s.get("accuracy") or {}
    err = acc.get("estimated_error")
    if err is not None:
        what = "max |dYm| to the snap decision" if "snapped" in s else "max |dYm|"
        met = "met" if acc.get("met") else "NOT met"
        if e.get("time_in_range") is False:
            met += (
                f", the step outside its asymptotic range: observed order "
                f"{e['time_order_observed']:.1f}"
            )
        parts.append(f"{what} = {err:.2g} (target {acc['target']:g}: {met})")
    elif e.get("note"):
        parts.append(f"no error estimate ({e['note']})")
    if e and e.get("resolved") is False:
        parts.append("a companion run disagrees (direction, onset or snap): unresolved")
    parts.append(f"final Ym = {s['Ym_final']:.4g}")
    extra = (s.get("wall_time_total") or 0.0) - (s.get("wall_time") or 0.0)
    n = len(acc.get("attempts") or ())
    what = "estimate" + (f" and {n - 1} earlier run{'s' if n > 2 else ''}" if n > 1 else "")
    parts.append(
        f"wall {s['wall_time']:.2f} s" + (f" (+{extra:.2f} s {what})" if extra > 0.005 else "")
    )
    return ", ".join(parts)


def _os_error(exc: OSError) -> str:
    """An OSError in one line: what failed, on which file (``[Errno 28] No space left ...``)."""
    name = getattr(exc, "filename", None)
    what = exc.strerror or str(exc)
    code = f"[Errno {exc.errno}] " if exc.errno else ""
    return f"{code}{what}" + (f": {name}" if name else "")


def transient_note(s: dict) -> str:
    """The report line of a run whose first |Ym| = 0.15 crossing was a transient swing."""

    def num(k):
        return "none" if s.get(k) is None else f"{s[k]:.4g}"

    return (
        f"onset: transient (|Ym| fell back below 0.15 at a higher C): buckling onset "
        f"C_c = {num('C_c_buckling')}, quasi-static C_c = {num('C_c_quasistatic')}, "
        f"C* = {num('C_star')}"
    )


def _numbers(text, kind, name):
    try:
        return [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SceneError(f"--{name}: {text!r} is not a comma-separated list of numbers") from None


def cmd_convergence(args) -> int:
    """``gyrorod convergence``: a mesh or time-step ladder of a scene, table and plot."""
    from runs.convergence import convergence_study, write_report
    from runs.scene import load_scene

    scene = load_scene(resolve_scene_path(args.scene), args.set)
    els = (
        _numbers(args.elements, int, "elements")
        if args.elements
        else [scene.discretization.elements]
    )
    dts = _numbers(args.dt, float, "dt") if args.dt else [scene.discretization.time_step]
    study = convergence_study(scene, els, dts, args.quantity, args.solver, args.reference)
    out = Path(args.out) if args.out else Path("results") / f"{scene.name}-convergence"
    text, _ = write_report(study, out)
    print(text)
    print(f"-> {out}/convergence.csv, convergence.png, convergence.pdf")
    return 0


def cmd_buckling(args) -> int:
    """``gyrorod buckling``: a scene's C* and Omega*, and/or the C*(delta), c1, c2, c3 table."""
    import json

    from runs.scene import load_scene

    scenes = [load_scene(resolve_scene_path(s), args.set) for s in args.scene]
    if args.set and not scenes:
        raise SceneError("--set: needs a SCENE (the delta table has no scene keys)")
    deltas = args.delta or ([] if scenes else [0.0])
    for d in deltas:
        if not (0.0 <= d <= 5.0):
            raise SceneError(f"--delta: {d!r} is out of range; allowed [0, 5]")
    if args.fe_elements < 0 or 0 < args.fe_elements < 2:
        raise SceneError(f"--fe-elements: {args.fe_elements!r} is out of range; allowed 0 or >= 2")
    if args.fe_elements or scenes:
        _petsc_without_signal_handler()
    rows = _delta_table(deltas, args.fe_elements) if deltas else []
    if scenes:
        from runs.buckling import check_has_threshold, format_scene, scene_buckling

        if args.fe_elements == 0:
            raise SceneError("--fe-elements: 0 skips the FE, which a SCENE needs; allowed >= 4")
        for sc in scenes:  # checked (arch, no load) before any eigenproblem is solved
            check_has_threshold(sc)
        from fem.problem import SolverError

        for i, sc in enumerate(scenes):
            try:
                row = scene_buckling(sc, args.fe_elements)
            except SolverError as exc:
                print(
                    f"gyrorod: buckling: scene {sc.name!r}: the FE eigenproblem failed: {exc}",
                    file=sys.stderr,
                )
                return 3
            print(("\n" if rows or i else "") + format_scene(row))
            rows.append(row)
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=2) + "\n")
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


def cmd_keys() -> int:
    """``gyrorod keys``: the scene key table (the README's)."""
    from runs.scene import key_table

    print("| key | unit | default | allowed | meaning |\n|---|---|---|---|---|")
    for row in key_table():
        print("| " + " | ".join(x.replace("|", "\\|") for x in row) + " |")
    return 0


def cmd_scenes() -> int:
    """``gyrorod scenes``: the shipped scenes with their first comment line."""
    for p in sorted(SCENES_DIR.glob("*.toml")):
        first = next(
            (ln[1:].strip() for ln in p.read_text().splitlines() if ln.startswith("#")), ""
        )
        print(f"{p.stem:28s} {first}")
    return 0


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
            return cmd_run(args, extra)
        if args.command == "branch" and not extra:
            from runs import branch

            return branch.cmd(args)
        if args.command == "sweep" and not extra:
            from runs import sweep_cli

            return sweep_cli.cmd(args)
        if args.command == "convergence" and not extra:
            return cmd_convergence(args)
        if args.command == "render" and not extra:
            from postprocess import render

            return render.cmd(args)
        if extra:
            ap.error(f"unrecognized arguments: {' '.join(extra)}")
        if args.command == "buckling":
            return cmd_buckling(args)
        if args.command == "keys":
            return cmd_keys()
        return cmd_scenes()
    except SceneError as exc:
        print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if isinstance(exc, BrokenPipeError):
            raise
        print(f"gyrorod: error: cannot write: {_os_error(exc)}", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
