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
(``fem.continuation``). Each point carries the stability of ``fem.stability``. With --switch,
the first bifurcation found on the branch is refined and both bifurcating branches are traced
to --to as well (e.g. the perfect pitchfork of the straight cantilever). With --mirror, the
disconnected branch of an imperfect pitchfork is traced from the mirror image of the end state
(through its fold and back along its unstable part).

Output (DIR, default results/<scene>-branch-<param>):
    branch.csv   one row per point: branch label, p, C, E, Omega (if param Omega), Ym,
                 theta(0), Y(0), stable, lambda_min (smallest omega^2), dp/ds, Newton its, ds;
    events.csv   folds and bifurcations: branch, kind, p, Ym;
    branch.png, branch.pdf   Ym vs p: stable solid, unstable dashed, folds (o) and
                 bifurcations (x) marked.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from postprocess.io import write_csv

PARAMS = ("C", "E", "Omega")


def fe_buckling_table(
    deltas, elements: int = 64, degree: int = 2, with_reference: bool = True
) -> list[dict]:
    """FE C*, c1, c2, c3 per delta (and the shooting values): ``fem.stability``'s.

    Imported lazily, so that the CLI starts without DOLFINx.
    """
    from fem.stability import fe_buckling_table as table

    return table(deltas, elements, degree, with_reference)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``branch`` to ``gyrorod``'s subparsers (``runs.cli`` wires ``cmd`` to it)."""
    p = subparsers.add_parser(
        "branch",
        help="trace a quasi-static equilibrium branch of a scene "
        "with stability, folds and bifurcations",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", help="scene TOML file or shipped scene name")
    p.add_argument("--param", required=True, choices=PARAMS)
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
    p.add_argument("--elements", type=int, default=None, help="default: the scene's")
    p.add_argument("--method", choices=("arclength", "natural"), default="arclength")
    p.add_argument("--ds", type=float, default=0.01, help="initial step (scaled arclength)")
    p.add_argument("--ds-max", type=float, default=0.05)
    p.add_argument("--max-points", type=int, default=400)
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
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--out", help="output directory")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd)
    return p


def check_arguments(args, scene) -> None:
    """Refuse ``gyrorod branch`` arguments no branch can be traced with (before any solve).

    Every number must be finite; C and Omega are not negative (C = rhoA Omega^2 R L^3 / B, and
    Omega's sign does not change C) and stay within ``runs.limits.MAX_LOAD_NUMBER``; ``--to``
    differs from ``--from``; steps and counts are positive; ``--elements`` is in the scene key's
    range.

    Raises:
        SceneError: naming the argument, its value and what is allowed.
    """
    import math

    from runs.limits import MAX_LOAD_NUMBER
    from runs.scene import SceneError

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
        from dataclasses import fields

        from runs.scene import Discretization

        m = next(f for f in fields(Discretization) if f.name == "elements").metadata
        if not m["lo"] <= args.elements <= m["hi"]:
            raise SceneError(
                f"--elements: {args.elements!r} is out of range; allowed [{m['lo']}, {m['hi']}]"
            )
    if args.out is not None and not str(args.out).strip():
        raise SceneError("--out '': an empty path; give the output directory")


def scene_path(scene, param: str, C0: float = 0.0, E0: float = 0.0, alpha: float | None = None):
    """(RodProblem, LoadPath, k) of a scene for the parameter (k = C / Omega^2 in s^2)."""
    from fem.continuation import LoadPath

    prob = scene.rod_problem()
    k = scene.groups().centrifugal_per_omega2
    if param == "C":
        path = LoadPath("C", E0=E0)
    elif param == "E":
        path = LoadPath("E", C0=C0)
    else:
        a = scene.loading.alpha if alpha is None else alpha
        path = LoadPath("Omega", E0=k * a, k=k)
    return prob, path, k


def branch_scene(
    scene,
    param: str,
    to: float,
    start: float = 0.0,
    *,
    C0: float = 0.0,
    E0: float = 0.0,
    alpha: float | None = None,
    elements: int | None = None,
    method: str = "arclength",
    ds: float = 0.01,
    ds_max: float = 0.05,
    max_points: int = 400,
    switch: bool = False,
    mirror: bool = False,
    quiet: bool = True,
):
    """Trace the scene's branch(es). Returns (dict label -> Branch, LoadPath, k)."""
    from fem.continuation import equilibrium, locate_bifurcation, switch_branch, trace
    from fem.static import StaticSystem

    if param not in PARAMS:
        raise ValueError(f"param: {param!r} is not one of {PARAMS}")
    prob, path, k = scene_path(scene, param, C0, E0, alpha)
    n = elements or scene.discretization.elements
    sysm = StaticSystem(prob, n)
    q = equilibrium(sysm, path, start, substeps=8)
    main = trace(
        sysm,
        path,
        q,
        start,
        to,
        method=method,
        ds=ds,
        ds_max=ds_max,
        max_points=max_points,
        keep_states=switch,
    )
    out = {"main": main}
    if not quiet:
        print(
            f"gyrorod branch: {len(main.points)} points, {main.failed_steps} rejected steps; "
            f"{main.stop_reason}"
        )
    if switch and main.bifurcations:
        pb, qb = locate_bifurcation(sysm, path, main, main.bifurcations[0])
        for lab, sg in (("bifurcated+", 1.0), ("bifurcated-", -1.0)):
            try:
                out[lab] = switch_branch(
                    sysm, path, qb, pb, to, sign=sg, ds=ds, ds_max=ds_max, max_points=max_points
                )
            except Exception as exc:  # keep the main branch; say what failed
                print(f"gyrorod branch: switching ({lab}) failed: {exc}", file=sys.stderr)
        out = _named_by_side(out)
        main.events[main.events.index(main.bifurcations[0])].p = pb
    if mirror:
        try:
            out["disconnected"] = mirror_branch(
                sysm, path, main, to, start, ds=ds, ds_max=ds_max, max_points=max_points
            )
        except Exception as exc:
            print(f"gyrorod branch: mirror branch failed: {exc}", file=sys.stderr)
    return out, path, k


def _named_by_side(branches: dict) -> dict:
    """'bifurcated+' for the bifurcated branch that ends at Ym > 0, '-' for Ym < 0.

    The switching direction's sign is the null vector's, which is arbitrary.
    """
    out = {k: v for k, v in branches.items() if not k.startswith("bifurcated")}
    for b in (branches.get("bifurcated+"), branches.get("bifurcated-")):
        if b is not None:
            side = "+" if b.points and b.points[-1].Ym >= 0 else "-"
            out[f"bifurcated{side}" if f"bifurcated{side}" not in out else f"bifurcated{side}2"] = b
    return out


def mirror_branch(sysm, path, main, to: float, start: float, **trace_kw):
    """The disconnected branch of an imperfect pitchfork.

    Newton at p = to from the mirror image (Y, theta, N_Y -> -Y, -theta, -N_Y) of the main
    branch's end state, then pseudo-arclength back towards ``start`` (through the fold,
    returning to p = to on the unstable part).
    """
    from fem.continuation import trace

    q = getattr(main, "last_state", None)
    if q is None:
        q = main.points[-1].q
    d = sysm.disc
    qm = q.copy()
    qm[d.idx_Y] *= -1.0
    qm[d.idx_t] *= -1.0
    qm[d.idx_N[1::2]] *= -1.0
    qm, _ = sysm.newton(qm, *path.loads(to))
    if abs(sysm.midpoint_deflection(qm) - sysm.midpoint_deflection(q)) < 1e-6:
        raise RuntimeError("the mirror image converged back to the main branch")
    return trace(sysm, path, qm, to, start, **trace_kw)


def write_outputs(
    branches: dict, path, out: Path, param: str, k: float = 1.0, title: str = ""
) -> None:
    """Write branch.csv, events.csv and the plot branch.png/.pdf into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for lab, b in branches.items():
        for r in b.rows():
            r = {"branch": lab, **r}
            if param == "Omega":
                r["Omega"] = r["p"]
            rows.append(r)
    write_csv(
        out / "branch.csv",
        list(rows[0]) if rows else ["branch", "p"],
        [{kk: (int(v) if isinstance(v, bool) else v) for kk, v in r.items()} for r in rows],
    )
    write_csv(
        out / "events.csv",
        ["branch", "kind", "p", "Ym"],
        [
            {"branch": lab, "kind": e.kind, "p": e.p, "Ym": e.Ym}
            for lab, b in branches.items()
            for e in b.events
        ],
    )
    plot_branches(branches, out / "branch", param, title)


def plot_branches(
    branches: dict,
    stem: Path,
    param: str,
    title: str = "",
    ax=None,
    color=None,
    label_prefix: str = "",
):
    """Plot Ym against p: stable solid, unstable dashed, folds o, bifurcations x.

    Writes stem.png/.pdf when no axes are given; returns the axes.
    """
    from postprocess.plots import STABLE, UNSTABLE, pyplot

    plt = pyplot()
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(5.5, 4))
    for i, (lab, b) in enumerate(branches.items()):
        p, y = b.column("p"), b.column("Ym")
        st = np.array([bool(pt.stable) if pt.stable is not None else True for pt in b.points])
        c = color or f"C{i}"
        first = True
        # contiguous runs of equal stability (runs share their end points)
        start = 0
        for j in range(1, len(p) + 1):
            if j == len(p) or st[j] != st[start]:
                sl = slice(start, min(j + 1, len(p)))
                ax.plot(
                    p[sl],
                    y[sl],
                    **(STABLE if st[start] else UNSTABLE),
                    color=c,
                    label=(label_prefix + lab) if first else None,
                )
                first = False
                start = j
        for e in b.events:
            ax.plot([e.p], [e.Ym], "o" if e.kind == "fold" else "x", color="k", ms=6, mfc="none")
    ax.set_xlabel(
        {"C": "centrifugal number C", "E": "Euler number E", "Omega": r"$\Omega$ [rad/s]"}[param]
    )
    ax.set_ylabel(r"$Y_m = y(L/2)/L$")
    if title:
        ax.set_title(title, fontsize=9)
    if own:
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(f"{stem}.png", dpi=150)
        fig.savefig(f"{stem}.pdf")
        plt.close(fig)
    return ax


def cmd(args) -> int:
    """Run ``gyrorod branch`` from parsed arguments (0 on success, 2 on a scene error)."""
    from fem.problem import SolverError
    from runs.scene import SceneError, load_scene, resolve_scene_path

    try:
        scene = load_scene(resolve_scene_path(args.scene), args.set)
        check_arguments(args, scene)
    except SceneError as exc:
        print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("results") / f"{scene.name}-branch-{args.param}"
    try:
        branches, path, k = branch_scene(
            scene,
            args.param,
            args.to,
            args.start,
            C0=args.C,
            E0=args.E,
            alpha=args.alpha,
            elements=args.elements,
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
    write_outputs(branches, path, out, args.param, k, title=f"{scene.name}: {args.param}")
    if not args.quiet:
        for lab, b in branches.items():
            for e in b.events:
                print(f"  {lab}: {e.kind} at {args.param} = {e.p:.8g} (Ym = {e.Ym:.4g})")
        print(f"-> {out}/branch.csv, events.csv, branch.png")
    return 0


def main(argv=None) -> int:
    """``gyrorod branch ...`` as a function; returns the exit code."""
    ap = argparse.ArgumentParser(prog="gyrorod")
    sub = ap.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
