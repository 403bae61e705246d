"""Work-precision benchmark on the straight-cantilever protocol (case ``straight_alpha10``).

Error: max over the run of |Ym(t) - Ym_ref(t)| on the reference's output times (every 0.01 s);
reference: the stored MoL run ``tests/data/reference/straight_alpha10.csv`` (N = 100, rtol 1e-8)
or, with ``--reference fe``, FE 32 elements at dt = 1.25e-4 s. Work: wall time of the run
(setup included). Solvers: FE fixed steps (several dt), FE adaptive (several tolerances), MoL
(N = 25, 50, 100; rtol 1e-6, 1e-8) and, if PyElastica is installed (``pip install
'gyrorod[peer]'``), the explicit Cosserat-rod peer ``runs.pyelastica_peer`` at several
(elements, section radius) with PositionVerlet at 0.8 of its stability limit (family
``pyelastica``; ``pyelastica_node_clamp``: the same with the library's usual node-on-clamp
discretisation, first order in the element length). Its numba kernels are compiled before the
first timed run.

    python -m runs.benchmark --out results/benchmark [--quick] [--reference mol|fe]

writes ``benchmark.csv`` and ``benchmark.png`` (log-log error vs wall time) and prints the table
and the FE / MoL and FE / PyElastica wall-time ratios at equal error 1e-3 (log-log interpolation
along each family's Pareto front; NaN if a family does not reach 1e-3).
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np

CASE = "straight_alpha10"
REF_CSV = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference" / f"{CASE}.csv"
OUTPUT = ["output.interval=0.01", "output.frame_interval=0.01"]
FE_ELEMENTS = 32


def _scene(extra):
    from runs.reference import case_scene

    return case_scene(CASE, [*OUTPUT, *extra])


def _run_scene(extra, solver):
    from runs.runner import run_scene

    res = run_scene(_scene(extra), solver=solver, out_dir=None, quiet=True)
    if res.error is not None:
        raise res.error
    c = res.columns
    return c["t"], c["Ym"], res.summary["wall_time"], res.summary.get("solver_stats", {})


def _run_fe_adaptive(tol, dt0, elements=FE_ELEMENTS):
    """The adaptive FE solver on the scene (the runner has no adaptive keys yet)."""
    from fem.fe import FESolver
    from runs.runner import output_schedule

    scene = _scene([f"discretization.elements={elements}", f"discretization.time_step={dt0}"])
    g = scene.groups()
    d = scene.discretization
    t_out, _ = output_schedule(scene)
    wall0 = time.perf_counter()
    s = FESolver(scene.rod_problem(), elements=d.elements, time_step=d.time_step / g.t_star,
                 rho_inf=d.rho_inf, petsc_options=dict(scene.solver.petsc), adaptive=True,
                 tolerance=tol)
    ym = np.array([st.midpoint_deflection() for _, _, st in s.solve(t_out / g.t_star)])
    return t_out, ym, time.perf_counter() - wall0, dict(s.stats)


def _peer_available() -> bool:
    from runs import pyelastica_peer

    return pyelastica_peer.available()


_PEER_WARM = []


def _run_pyelastica(n, radius, clamp="staggered"):
    """The PyElastica peer on the scene (numba compiled once, before the first timed run)."""
    from runs import pyelastica_peer

    if not _PEER_WARM:
        pyelastica_peer.warm_up()
        _PEER_WARM.append(True)
    return pyelastica_peer.run(_scene([]), n, section_radius=radius, clamp=clamp)


def _peer_label(n, radius, clamp="staggered"):
    from runs import pyelastica_peer

    dt = pyelastica_peer.default_time_step(_scene([]), n, radius, clamp=clamp)
    return f"n={n},r={radius * 1e3:.3g}mm,dt={dt * 1e6:.3g}us"


def reference(kind: str):
    if kind == "mol":
        data = np.genfromtxt(REF_CSV, delimiter=",", names=True)
        return data["t"], data["Ym"]
    t, ym, _, _ = _run_scene([f"discretization.elements={FE_ELEMENTS}",
                              "discretization.time_step=1.25e-4"], "fe")
    return t, ym


def max_error(t, ym, t_ref, ym_ref):
    n = min(t.size, t_ref.size)
    if not np.allclose(t[:n], t_ref[:n], atol=1e-9):
        return float(np.max(np.abs(np.interp(t_ref, t, ym) - ym_ref)))
    return float(np.max(np.abs(ym[:n] - ym_ref[:n])))


def cases(quick: bool, peer: bool = False):
    dts = (1e-2, 4e-3, 1e-3) if quick else (1e-2, 6e-3, 4e-3, 2e-3, 1e-3, 5e-4)
    tols = (1e-3, 1e-4) if quick else (1e-3, 1e-4, 1e-5, 1e-6)
    mol = ((25, 1e-6), (50, 1e-6)) if quick else ((25, 1e-6), (50, 1e-6), (100, 1e-6),
                                                   (25, 1e-8), (50, 1e-8), (100, 1e-8))
    for dt in dts:
        yield "fe_fixed", f"dt={dt:g}", lambda dt=dt: _run_scene(
            [f"discretization.elements={FE_ELEMENTS}", f"discretization.time_step={dt}"], "fe")
    for tol in tols:
        yield "fe_adaptive", f"tol={tol:g}", lambda tol=tol: _run_fe_adaptive(tol, 1e-3)
    for n, rtol in mol:
        yield "mol", f"N={n},rtol={rtol:g}", lambda n=n, rtol=rtol: _run_scene(
            [f"discretization.elements={n}", f"discretization.rtol={rtol}",
             f"discretization.atol={rtol * 1e-2}"], "mol")
    if not peer:
        return
    # (elements, section radius in m): the error is ~ a / n^2 (discretisation) plus
    # ~ 1.7e-3 (r / 1 mm)^2 (the extensible, shearable circular section); dt ~ r^2 at small n
    pe = ((10, 1e-3), (20, 1e-3)) if quick else (
        (10, 1e-3), (20, 1e-3), (40, 1e-3), (20, 7.07e-4), (40, 7.07e-4), (40, 5e-4),
        (80, 3.54e-4))
    node = () if quick else ((20, 1e-3), (40, 1e-3))
    for n, r in pe:
        yield "pyelastica", _peer_label(n, r), lambda n=n, r=r: _run_pyelastica(n, r)
    for n, r in node:
        yield "pyelastica_node_clamp", _peer_label(n, r, "node"), \
            lambda n=n, r=r: _run_pyelastica(n, r, "node")


def time_at_error(rows, family, target):
    """Wall time at error ``target`` by log-log interpolation along the family's Pareto front."""
    pts = sorted((r["wall_time"], r["error"]) for r in rows if r["family"] == family
                 and math.isfinite(r["error"]) and r["error"] > 0)
    front = []
    for w, e in pts:  # increasing time, keep strictly decreasing error
        if not front or e < front[-1][1]:
            front.append((w, e))
    for (w0, e0), (w1, e1) in zip(front, front[1:]):
        if e1 <= target <= e0:
            if e0 == e1:
                return w0
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(w0) + f * (math.log(w1) - math.log(w0)))
    if front and front[0][1] <= target:
        return front[0][0]  # the cheapest run is already below the target (upper bound)
    return math.nan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/benchmark")
    ap.add_argument("--reference", choices=("mol", "fe"), default="mol")
    ap.add_argument("--quick", action="store_true", help="fewer runs")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_ref, ym_ref = reference(args.reference)
    peer = _peer_available()
    if not peer:
        print("pyelastica: skipped (PyElastica not installed; pip install 'gyrorod[peer]')")
    rows = []
    for family, label, run in cases(args.quick, peer):
        try:
            t, ym, wall, stats = run()
            err = max_error(t, ym, t_ref, ym_ref)
        except Exception as exc:  # noqa: BLE001  (a failed run is a row, not a crash)
            print(f"{family:12s} {label:22s} FAILED: {exc}")
            wall, err, stats = math.nan, math.nan, {}
        steps = stats.get("steps", "")
        row = dict(family=family, label=label, error=err, wall_time=wall, steps=steps,
                   rejected=(stats.get("rejected_error", 0) or 0)
                   + (stats.get("rejected_snes", 0) or 0) if family == "fe_adaptive" else "")
        rows.append(row)
        print(f"{family:12s} {label:22s} error {err:10.3e}  wall {wall:8.2f} s  steps {steps}",
              flush=True)
    with open(out / "benchmark.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    t_mol = time_at_error(rows, "mol", 1e-3)
    for fam in ("fe_fixed", "fe_adaptive"):
        t_fe = time_at_error(rows, fam, 1e-3)
        print(f"at error 1e-3: {fam} {t_fe:.2f} s, mol {t_mol:.2f} s, "
              f"{fam}/mol wall-time ratio {t_fe / t_mol:.3g}")
    if peer:
        t_pe = time_at_error(rows, "pyelastica", 1e-3)
        for fam in ("fe_fixed", "fe_adaptive"):
            t_fe = time_at_error(rows, fam, 1e-3)
            print(f"at error 1e-3: {fam} {t_fe:.2f} s, pyelastica {t_pe:.2f} s, "
                  f"{fam}/pyelastica wall-time ratio {t_fe / t_pe:.3g}")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.5))
        for fam, mk in (("fe_fixed", "o-"), ("fe_adaptive", "s-"), ("mol", "^"),
                        ("pyelastica", "D"), ("pyelastica_node_clamp", "x")):
            r = [x for x in rows if x["family"] == fam and math.isfinite(x["error"])]
            if r:
                ax.loglog([x["wall_time"] for x in r], [x["error"] for x in r], mk, label=fam)
        ax.axhline(1e-3, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel("max |Ym - Ym_ref|")
        ax.set_title(f"{CASE}: work-precision (ref {args.reference})")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "benchmark.png", dpi=130)
    except ImportError:
        pass
    return rows


if __name__ == "__main__":
    main()
