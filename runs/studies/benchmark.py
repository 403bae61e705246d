"""Work-precision benchmark: error in Ym(t) against wall time, every solver side by side.

Two scenes (``--scene cantilever|arch|all``), and the arch through the arrest (``--scene arrest``:
:mod:`runs.studies.arrest_benchmark`, the outcome and the post-snap Ym against the MoL):

cantilever
    The straight-cantilever protocol (case ``straight_alpha10``, 44 t*). Error: max over the run of
    |Ym(t) - Ym_ref(t)| at the outputs (every 0.01 s); reference: the stored MoL run
    ``tests/data/reference/straight_alpha10.csv`` of the source checkout (N = 100, rtol 1e-8) or,
    with ``--reference fe``, FE 32 elements at dt = 1.25e-4 s. Families: the default path
    (``fe_default``: ``run_scene`` at ``discretization.accuracy`` = 3e-3 ... 1e-4 with the other
    keys at their defaults, as ``gyrorod run`` runs it: its wall includes the error estimate and
    any refined run; ``runs.studies.work_precision.run_default``), FE fixed steps (32 P2
    elements, several dt; 16 and 64 elements; rho_inf = 0.5 and 1.0 beside the default 0.8), FE
    adaptive (several tolerances), FE Radau IIA (``fe_radau5``: 8 elements, steps of 80 to
    15 ms, 16 elements at 25 ms and 4 at 80 to 45 ms; ``fe_radau3``: 16 elements), MoL (N =
    25, 50, 100; rtol 1e-6, 1e-8) and, if PyElastica is installed (``pip install
    'gyrorod[peer]'``), the explicit Cosserat-rod peer
    ``runs.studies.pyelastica_peer`` at several (elements, section radius) with PositionVerlet at
    0.8 of its stability limit (family ``pyelastica``; ``pyelastica_node_clamp``: the library's
    usual node-on-clamp discretisation, first order in the element length). Its numba kernels are
    compiled before the first timed run.
arch
    The arch snap-through (case ``arch_snap``: chi = 0.05, alpha = 20 rad/s^2, 0.3 s hold),
    from rest through the snap to the arrest on the other side (t <= 1.60 s; the snap crosses
    Ym = 0 at 1.57 s). After the arrest neither solver is converged at affordable cost (README,
    known limitations), so the window ends there. Error: max |Ym - Ym_ref| every 5 ms against
    FE 64 elements, dt = 2.5e-5 s, rho_inf = 0.5 (a MoL at N = 60, the stored reference's
    former level, is itself ~1e-3 off during the snap, where Ym changes by 3 per second).
    Families: FE fixed (32 P2 elements, several dt, and 16 elements; rho_inf = 0.5, and 0.8),
    FE adaptive, MoL (N = 30, 60, 120; rtol 1e-6, and N = 60 at 1e-8).

Work: wall time of the run, setup included, in one process, one run at a time.

    python -m runs.studies.benchmark --out results/benchmark [--scene all] [--quick]
                                     [--reference mol|fe]

writes ``benchmark.csv`` (scene, family, label, error, wall time, steps, rejected) and
``benchmark_<scene>.png`` (log-log error against wall time) and prints the tables and the wall-
time ratios at equal error 1e-3 by log-log interpolation
along each family's Pareto front (NaN if a family does not reach the error).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from postprocess.io import write_csv
from postprocess.work_precision import max_error, ratios
from runs.studies import pyelastica_peer
from runs.studies.work_precision import (
    ARCH_CASE,
    ARCH_WINDOW,
    CANTILEVER_TARGETS,
    FE_ELEMENTS,
    TARGETS,
    fe_sets,
    mol_sets,
    reference,
    run,
    run_default,
    scene,
)


def _peer_available() -> bool:
    return pyelastica_peer.available()


_PEER_WARM = []


def _run_pyelastica(n, radius, clamp="staggered"):
    """The PyElastica peer on the scene (numba compiled once, before the first timed run)."""
    if not _PEER_WARM:
        pyelastica_peer.warm_up()
        _PEER_WARM.append(True)
    return pyelastica_peer.run(scene([]), n, section_radius=radius, clamp=clamp)


def _peer_label(n, radius, clamp="staggered"):
    dt = pyelastica_peer.default_time_step(scene([]), n, radius, clamp=clamp)
    return f"n={n},r={radius * 1e3:.3g}mm,dt={dt * 1e6:.3g}us"


def cases(quick: bool, peer: bool = False):
    """(family, label, run) of the cantilever benchmark."""
    yield from _default_cases(quick)
    yield from _fe_cases(quick)
    yield from _radau_cases(quick)
    mol = (
        ((25, 1e-6), (50, 1e-6))
        if quick
        else ((25, 1e-6), (50, 1e-6), (100, 1e-6), (25, 1e-8), (50, 1e-8), (100, 1e-8))
    )
    for n, rtol in mol:
        yield "mol", f"N={n},rtol={rtol:g}", lambda n=n, rtol=rtol: run(mol_sets(n, rtol), "mol")
    if peer:
        yield from _peer_cases(quick)


def _default_cases(quick: bool):
    """The default path: what ``gyrorod run`` does with the scene's accuracy target.

    The first choice, the error estimate and a refined run where the estimate misses.
    """
    for acc in (1e-3, 1e-4) if quick else (3e-3, 1e-3, 3e-4, 1e-4):
        yield "fe_default", f"accuracy={acc:g}", lambda acc=acc: run_default(acc)


def _fe_cases(quick: bool):
    """Generalized-alpha at fixed steps (and other meshes, rho_inf) and adaptive."""
    dts = (1e-2, 4e-3, 1e-3) if quick else (1e-2, 6e-3, 4e-3, 2e-3, 1e-3, 5e-4)
    tols = (1e-3, 1e-4) if quick else (1e-3, 1e-4, 1e-5, 1e-6)
    for dt in dts:
        yield (
            "fe_fixed",
            f"N={FE_ELEMENTS},dt={dt:g}",
            lambda dt=dt: run(fe_sets(FE_ELEMENTS, dt), "fe"),
        )
    if not quick:
        for n, dt in ((16, 6e-3), (16, 2e-3), (64, 6e-3), (64, 2e-3)):
            yield "fe_fixed", f"N={n},dt={dt:g}", lambda n=n, dt=dt: run(fe_sets(n, dt), "fe")
        for rho in (0.5, 1.0):
            yield (
                "fe_fixed",
                f"N={FE_ELEMENTS},dt=0.004,rho_inf={rho:g}",
                lambda rho=rho: run(fe_sets(FE_ELEMENTS, 4e-3, rho), "fe"),
            )
    for tol in tols:
        yield (
            "fe_adaptive",
            f"N={FE_ELEMENTS},tol={tol:g}",
            lambda tol=tol: run(fe_sets(FE_ELEMENTS, 1e-3, adaptive_tol=tol), "fe"),
        )


def _radau_cases(quick: bool):
    """Radau IIA: radau5 at 8 elements and steps of 80 to 15 ms, at 4 and 16; radau3 at 16.

    At 8 elements the spatial error is far below the step's down to 1e-4 (16 elements at
    25 ms show it); at 4 it (2.5e-4) is below the step's at 1e-3.
    """
    radau = (80e-3, 45e-3, 25e-3) if quick else (80e-3, 60e-3, 45e-3, 35e-3, 25e-3, 15e-3)
    for dt in radau:
        yield (
            "fe_radau5",
            f"N=8,dt={dt:g}",
            lambda dt=dt: run(fe_sets(8, dt, integrator="radau5"), "fe"),
        )
    if quick:
        return
    for dt in (80e-3, 60e-3, 45e-3):
        yield (
            "fe_radau5",
            f"N=4,dt={dt:g}",
            lambda dt=dt: run(fe_sets(4, dt, integrator="radau5"), "fe"),
        )
    yield (
        "fe_radau5",
        "N=16,dt=0.025",
        lambda: run(fe_sets(16, 25e-3, integrator="radau5"), "fe"),
    )
    for dt in (20e-3, 12e-3, 8e-3):
        yield (
            "fe_radau3",
            f"N=16,dt={dt:g}",
            lambda dt=dt: run(fe_sets(16, dt, integrator="radau3"), "fe"),
        )


def _peer_cases(quick: bool):
    """The PyElastica peer at (elements, section radius in m).

    Its error is ~ a / n^2 (discretisation) plus ~ 1.7e-3 (r / 1 mm)^2 (the extensible,
    shearable circular section); dt ~ r^2 at small n.
    """
    pe = (
        ((10, 1e-3), (20, 1e-3))
        if quick
        else (
            (10, 1e-3),
            (20, 1e-3),
            (40, 1e-3),
            (20, 7.07e-4),
            (40, 7.07e-4),
            (40, 5e-4),
            (80, 3.54e-4),
        )
    )
    node = () if quick else ((20, 1e-3), (40, 1e-3))
    for n, r in pe:
        yield "pyelastica", _peer_label(n, r), lambda n=n, r=r: _run_pyelastica(n, r)
    for n, r in node:
        yield (
            "pyelastica_node_clamp",
            _peer_label(n, r, "node"),
            lambda n=n, r=r: _run_pyelastica(n, r, "node"),
        )


def arch_cases(quick: bool):
    """(family, label, run) of the arch snap-through benchmark (t <= ARCH_WINDOW)."""

    def arch_run(sets, kind):
        return lambda: run(sets, kind, ARCH_CASE, ARCH_WINDOW)

    dts = (1e-3, 2.5e-4) if quick else (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)
    for dt in dts:
        yield "fe_fixed", f"N=32,dt={dt:g}", arch_run(fe_sets(32, dt, 0.5), "fe")
    if not quick:
        yield "fe_fixed", "N=16,dt=0.0005", arch_run(fe_sets(16, 5e-4, 0.5), "fe")
        yield "fe_fixed", "N=32,dt=0.0005,rho_inf=0.8", arch_run(fe_sets(32, 5e-4, 0.8), "fe")
    for tol in (1e-3,) if quick else (1e-2, 1e-3, 1e-4):
        yield "fe_adaptive", f"N=32,tol={tol:g}", arch_run(fe_sets(32, 5e-4, 0.5, tol), "fe")
    mol = ((30, 1e-6),) if quick else ((30, 1e-6), (60, 1e-6), (120, 1e-6), (60, 1e-8))
    for n, rtol in mol:
        yield "mol", f"N={n},rtol={rtol:g}", arch_run(mol_sets(n, rtol), "mol")


def _measure(scene, family_cases, t_ref, ym_ref, others=None):
    """Run every case and score it against the reference.

    And against each of ``others`` ({name: (t, Ym)}) too, in columns ``error_<name>``.
    """
    rows = []
    others = others or {}
    for family, label, fn in family_cases:
        extra = {}
        try:
            t, ym, wall, stats = fn()
            err = max_error(t, ym, t_ref, ym_ref)
            extra = {f"error_{k}": max_error(t, ym, *v) for k, v in others.items()}
        except Exception as exc:  # noqa: BLE001  (a failed run is a row, not a crash)
            print(f"{scene:10s} {family:12s} {label:28s} FAILED: {exc}")
            wall, err, stats = math.nan, math.nan, {}
            extra = {f"error_{k}": math.nan for k in others}
        steps = stats.get("steps", "")
        row = dict(
            scene=scene,
            family=family,
            label=label,
            error=err,
            **extra,
            wall_time=wall,
            steps=steps,
            rejected=(stats.get("rejected_error", 0) or 0) + (stats.get("rejected_snes", 0) or 0)
            if family == "fe_adaptive"
            else "",
        )
        rows.append(row)
        also = "".join(f"  ({k} {v:9.3e})" for k, v in extra.items())
        print(
            f"{scene:10s} {family:12s} {label:28s} error {err:10.3e}{also}  wall "
            f"{wall:8.2f} s  steps {steps}",
            flush=True,
        )
    return rows


def _plot(rows, scene, target, out, ref_label):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for fam, mk in (
        ("fe_fixed", "o"),
        ("fe_adaptive", "s-"),
        ("fe_radau5", "v-"),
        ("fe_radau3", "<"),
        ("fe_default", "P-"),
        ("mol", "^"),
        ("pyelastica", "D"),
        ("pyelastica_node_clamp", "x"),
    ):
        r = [x for x in rows if x["family"] == fam and math.isfinite(x["error"])]
        if r:
            ax.loglog([x["wall_time"] for x in r], [x["error"] for x in r], mk, label=fam)
    ax.axhline(target, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("max |Ym - Ym_ref|")
    ax.set_title(f"{scene}: work-precision (ref {ref_label})")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / f"benchmark_{scene}.png", dpi=130)
    plt.close(fig)


def main(argv=None):
    """Run the benchmark (see the module docstring); returns the rows of benchmark.csv."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/benchmark")
    ap.add_argument(
        "--scene",
        choices=("cantilever", "arch", "all", "arrest"),
        default="all",
        help="arrest: the arch through the arrest, outcome and post-snap Ym against "
        "the MoL (runs.studies.arrest_benchmark; ~15 min, not in 'all')",
    )
    ap.add_argument(
        "--reference",
        choices=("mol", "fe"),
        default="mol",
        help="cantilever reference: mol (the stored MoL run, N = 100, whose own "
        "error ~6e-5 limits the errors below 1e-4) or fe (generalized-alpha "
        "at 0.125 ms, 32 elements; every row is then also scored against the "
        "stored MoL run, error_mol). The arch's reference is always a fine FE "
        "run",
    )
    ap.add_argument("--quick", action="store_true", help="fewer runs")
    args = ap.parse_args(argv)
    if args.scene == "arrest":
        from runs.studies import arrest_benchmark

        return arrest_benchmark.main(["--out", args.out, *(["--quick"] if args.quick else [])])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenes = ("cantilever", "arch") if args.scene == "all" else (args.scene,)
    import fem.fe  # noqa: F401  (DOLFINx's import, ~0.3 s, is not the first FE run's work)

    rows = []
    for which in scenes:
        these, ref_label = _scene_rows(which, args)
        target = TARGETS[which]
        for tgt in CANTILEVER_TARGETS if which == "cantilever" else (target,):
            for (fe, other), (t_fe, t_o, r) in ratios(these, tgt).items():
                print(
                    f"{which}: at error {tgt:g}: {fe} {t_fe:.2f} s, {other} {t_o:.2f} s, "
                    f"{fe}/{other} wall-time ratio {r:.3g} ({1 / r:.3g}x)"
                )
        _plot(these, which, target, out, ref_label)
        rows += these
    write_csv(out / "benchmark.csv", list(rows[0]), rows)
    return rows


def _scene_rows(which: str, args):
    """The measured rows of one benchmark scene and the label of its reference."""
    if which != "cantilever":
        t_ref, ym_ref = reference("fe", "arch")
        return _measure(which, arch_cases(args.quick), t_ref, ym_ref), "fe"
    t_ref, ym_ref = reference(args.reference)
    others = {}
    if args.reference != "mol":
        others["mol"] = reference("mol")
        print(
            f"cantilever reference {args.reference}: against the stored MoL run "
            f"(N = 100) {max_error(t_ref, ym_ref, *others['mol']):.2e}"
        )
    peer = _peer_available()
    if not peer:
        print("pyelastica: skipped (PyElastica not installed; pip install 'gyrorod[peer]')")
    return _measure(which, cases(args.quick, peer), t_ref, ym_ref, others), args.reference


if __name__ == "__main__":
    main()
