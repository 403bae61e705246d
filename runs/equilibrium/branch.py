"""Quasi-static equilibrium branches of a scene's rod, with stability, folds and bifurcations.

The scene gives the rod (support, delta, sections, natural curvature, chi) and the default loads;
inertia, damping and Coriolis are never assembled (quasi-static). The parameter is C
(centrifugal number, E held), E (Euler number, C held) or Omega (angular velocity with the
angular acceleration alpha held: C = k Omega^2, E = k alpha, k = rhoA R L^3 / B, the
quasi-static counterpart of a ramp). The branch starts at the equilibrium at ``start``
(reached from the rest state by load increments) and is traced by pseudo-arclength or natural-
parameter continuation (``fem.continuation``); each point carries the stability of
``fem.stability``. ``gyrorod branch`` (``runs.cli.branch``) is the command line.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from postprocess.io import write_csv

PARAMS = ("C", "E", "Omega")
"""The parameters a branch can be traced in."""


def fe_buckling_table(
    deltas, elements: int = 64, degree: int = 2, with_reference: bool = True
) -> list[dict]:
    """FE C*, c1, c2, c3 per delta (and the shooting values): ``fem.stability``'s.

    Imported lazily, so that the CLI starts without DOLFINx.
    """
    from fem.stability import fe_buckling_table as table

    return table(deltas, elements, degree, with_reference)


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


def branch_elements(scene, elements: int | None = None) -> tuple[int, str]:
    """The elements a branch is traced with, and where the number comes from.

    ``elements`` if given, else the scene's ``discretization.elements``; left auto, the FE
    run's first choice for the scene's accuracy target (``runs.scene.choice.initial_choice``,
    as ``gyrorod run`` starts with).
    """
    if elements is not None:
        return int(elements), "--elements"
    if scene.discretization.elements is not None:
        return int(scene.discretization.elements), "discretization.elements"
    from runs.scene.choice import initial_choice

    n = initial_choice(scene, "fe").discretization.elements
    return int(n), (
        "discretization.elements = auto: the FE run's first choice for accuracy "
        f"{scene.discretization.accuracy:g}"
    )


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
    """Trace the scene's branch(es). Returns (dict label -> Branch, LoadPath, k).

    The mesh: ``elements``, else the scene's (auto resolved: :func:`branch_elements`).

    With ``switch`` the first bifurcation found is refined and both bifurcating branches are
    traced to ``to`` as well; with ``mirror`` the disconnected branch of an imperfect
    pitchfork (:func:`mirror_branch`).
    """
    from fem.continuation import equilibrium, trace
    from fem.static import StaticSystem

    if param not in PARAMS:
        raise ValueError(f"param: {param!r} is not one of {PARAMS}")
    prob, path, k = scene_path(scene, param, C0, E0, alpha)
    sysm = StaticSystem(prob, branch_elements(scene, elements)[0])
    q = equilibrium(sysm, path, start, substeps=8)
    steps = {"ds": ds, "ds_max": ds_max, "max_points": max_points}
    main = trace(sysm, path, q, start, to, method=method, keep_states=switch, **steps)
    out = {"main": main}
    if not quiet:
        print(
            f"gyrorod branch: {len(main.points)} points, {main.failed_steps} rejected steps; "
            f"{main.stop_reason}"
        )
    if switch and main.bifurcations:
        out.update(_switched(sysm, path, main, to, steps))
    if mirror:
        try:
            out["disconnected"] = mirror_branch(sysm, path, main, to, start, **steps)
        except Exception as exc:
            print(f"gyrorod branch: mirror branch failed: {exc}", file=sys.stderr)
    return out, path, k


def _switched(sysm, path, main, to: float, steps: dict) -> dict:
    """The two branches bifurcating at the main branch's first bifurcation (refined there)."""
    from fem.continuation import locate_bifurcation, switch_branch

    out = {}
    pb, qb = locate_bifurcation(sysm, path, main, main.bifurcations[0])
    for lab, sg in (("bifurcated+", 1.0), ("bifurcated-", -1.0)):
        try:
            out[lab] = switch_branch(sysm, path, qb, pb, to, sign=sg, **steps)
        except Exception as exc:  # keep the main branch; say what failed
            print(f"gyrorod branch: switching ({lab}) failed: {exc}", file=sys.stderr)
    main.events[main.events.index(main.bifurcations[0])].p = pb
    return _named_by_side(out)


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
