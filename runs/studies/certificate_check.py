"""Is the energy certificate right? Certified wells against long runs, on several arches.

    python -m runs.studies.certificate_check [--specimen NAME ...] [--hold 2.5] [--mol N]
                                             [--out results/certificate_check] [--table]
    python -m runs.studies.certificate_check --bisect NAME [--bracket LO HI]

For every specimen (the shipped arch, at its alpha and below the snap; arches of other h, L, R,
chi, at alpha just below and just above their threshold and far above it) the FE runs at the
arch scene's own settings through a final hold of ``--hold`` seconds with the certificate
watching every step end (``runs.verification.certified``), and, with ``--mol N``, the MoL at
N through 0.3 s past its own certificate. Per run: the barrier (height, the saddle's Ym), the
certified well and when (after the ramp's end), the well the run ends in (the separator's sign
at the last state: the test of the certificate) and the settled reading of the final hold's
mean Ym, whether H ever rose in the hold (dH/dT <= 0 at the step ends), the states after the
certificate on the other side of the separator below the barrier (must be none), and the
lowest Pi at which the run crossed the separator (must be at or above the barrier: the check
that phi = 0 separates the wells). ``--bisect`` finds a specimen's alpha threshold of the
certified outcome by bisection with runs cut at their certificate.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from runs.run.certify import hold_centrifugal_number
from runs.scene import SCENES_DIR, load_scene
from runs.verification.certified import CertifiedRun, certified_run

GEOMETRY_B = ["geometry.thickness=0.00193", "geometry.length=0.0937", "geometry.radius=0.608"]
GEOMETRY_D = ["geometry.thickness=0.0018", "geometry.length=0.08", "geometry.radius=0.5"]
GEOMETRY_E = [
    "geometry.thickness=0.0023",
    "geometry.length=0.1",
    "geometry.radius=0.65",
    "loading.omega_e=15.0",
]
D = [*GEOMETRY_D, "support.end_shortening=0.04"]
D_THRESHOLD = (31.88, 33.44)
"""alpha [rad/s^2] certified home / snapped, the bracket after ``--bisect D_chi0.04``."""

SPECIMENS: dict[str, list[str]] = {
    "shipped": [],
    "shipped_alpha5": ["loading.alpha=5.0"],
    "B_chi0.07_alpha137": [
        *GEOMETRY_B,
        "support.end_shortening=0.07",
        "loading.alpha=137.0",
        "loading.jerk_time=0.05",
    ],
    "D_chi0.04": D,
    "D_chi0.04_below": [*D, f"loading.alpha={D_THRESHOLD[0]}"],
    "D_chi0.04_above": [*D, f"loading.alpha={D_THRESHOLD[1]}"],
    "D_chi0.04_far": [*D, "loading.alpha=90.0", "loading.jerk_time=0.05"],
    "E_chi0.09_alpha40": [*GEOMETRY_E, "support.end_shortening=0.09", "loading.alpha=40.0"],
}
"""Overrides of runs/scenes/arch.toml (D_chi0.04 alone: the geometry to bisect)."""


def specimen_scene(name: str, hold: float, extra=()):
    """The specimen's scene with a final hold of ``hold`` s."""
    sets = [*SPECIMENS[name], f"loading.final_hold={hold}", *extra]
    return load_scene(SCENES_DIR / "arch.toml", sets)


def crossing_energy(run: CertifiedRun) -> float:
    """The lowest Pi at a sign change of the separator in the hold (inf if none)."""
    h = run.history
    if h.shape[0] < 2:
        return math.inf
    s = np.sign(h[:, 2])
    i = np.flatnonzero(s[1:] != s[:-1])
    if i.size == 0:
        return math.inf
    return float(np.min(np.maximum(h[i, 3], h[i + 1, 3])))


def check(run: CertifiedRun) -> dict:
    """The run's certificate against how it ends (module docstring)."""
    b = run.barrier
    row = run.row()
    end_well = int(np.sign(run.final_side)) if np.isfinite(run.final_side) else None
    row.update(
        barrier_height=b.height,
        saddle_Ym=b.saddle.Ym,
        well_Ym=b.home.Ym,
        end_well=end_well,
        crossing_Pi_minus_barrier=crossing_energy(run) - b.energy,
        certificate_right=None if run.well is None else run.well == end_well,
    )
    return row


def barrier_table(names) -> str:
    """Per specimen: the landscape at its final hold in the FE and the MoL.

    FE at 16, 32, 64 P2 elements, the MoL at N = 100, 200, 400, and the static snap threshold
    at that C (the fold of the home well's branch in E, FE 32).
    """
    from fem.barrier import _fe_continue, fe_barrier, mol_barrier
    from fem.continuation import LoadPath, trace
    from fem.static import StaticSystem

    lines = [
        "| specimen | C_e | chi | discretization | barrier height | well Ym | saddle Ym "
        "| symmetric height | g^T H^-1 g | static E fold |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        sc = specimen_scene(name, 1.0)
        p = sc.rod_problem()
        C = hold_centrifugal_number(sc)
        levels = [("FE", n) for n in (16, 32, 64)] + [("MoL", n) for n in (100, 200, 400)]
        for kind, n in levels:
            if kind == "FE":
                label, b = f"FE {n} P2", fe_barrier(p, C, elements=n)
            else:
                label, b = f"MoL N = {n}", mol_barrier(p, C, elements=n)
            fold = "-"
            if label == "FE 32 P2":
                sysm = StaticSystem(p, 32)
                q = _fe_continue(sysm, sysm.rest_guess(), C)
                br = trace(sysm, LoadPath("E", C0=C), q, 0.0, 2000.0, ds=0.05, with_stability=False)
                folds = [e.p for e in br.folds]
                fold = f"{folds[0]:.2f}" if folds else "none"
            sym = b.equilibria["symmetric"].energy - b.home.energy
            lines.append(
                f"| {name} | {C:.1f} | {p.end_shortening:g} | {label} | {b.height:.6f} | "
                f"{b.home.Ym:+.4f} | {b.saddle.Ym:+.4f} | {sym:.4f} | {b.separation:.2e} | "
                f"{fold} |"
            )
    return "\n".join(lines)


def bisect(name: str, lo: float, hi: float, iterations: int = 5) -> tuple[float, float]:
    """Bracket the alpha at which the certified FE outcome changes (home at lo, snapped at hi)."""

    def well(alpha):
        sc = specimen_scene(name, 1.0, [f"loading.alpha={alpha}"])
        r = certified_run(sc, "fe", stop_after=0.0)
        print(f"  alpha={alpha:.4g}: certified {r.well} (wall {r.wall:.0f} s)", flush=True)
        return r.well

    if well(lo) != 1 or well(hi) != -1:
        raise SystemExit(f"{name}: the bracket [{lo}, {hi}] does not straddle the threshold")
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if well(mid) == -1:
            hi = mid
        else:
            lo = mid
    return lo, hi


def main(argv=None) -> int:
    """Run the specimens, bisect one, or print the stored table."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.certificate_check", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--specimen", action="append", choices=sorted(SPECIMENS))
    ap.add_argument("--hold", type=float, default=2.5, help="final hold [s] of the long runs")
    ap.add_argument("--mol", type=int, default=0, help="also the MoL at this N")
    ap.add_argument("--out", default="results/certificate_check")
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--bisect", choices=sorted(SPECIMENS))
    ap.add_argument("--barriers", action="store_true", help="print the barrier table only")
    ap.add_argument("--bracket", type=float, nargs=2, default=(10.0, 40.0))
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.bisect:
        lo, hi = bisect(args.bisect, *args.bracket)
        print(f"{args.bisect}: certified home at alpha = {lo:.4g}, snapped at {hi:.4g}")
        return 0
    names = args.specimen or [n for n in SPECIMENS if n != "D_chi0.04"]
    if args.barriers:
        print(barrier_table(names))
        return 0
    if args.table:
        print(render(out, names))
        return 0
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        for kind in ("fe", "mol") if args.mol else ("fe",):
            path = out / f"{name}_{kind}.json"
            if path.exists():
                continue
            extra = []
            if kind == "mol":
                extra = [
                    f"discretization.elements={args.mol}",
                    "discretization.rtol=1e-7",
                    "discretization.atol=1e-9",
                ]
            sc = specimen_scene(name, args.hold, extra)
            r = certified_run(sc, kind, stop_after=None if kind == "fe" else 0.3, label=name)
            row = {"specimen": name, **check(r), "alpha": sc.loading.alpha}
            path.write_text(json.dumps(row, indent=1) + "\n")
            print(json.dumps(row), flush=True)
    return 0


def render(out: Path, names) -> str:
    """The table of the stored runs."""
    lines = [
        "| specimen | solver | alpha | barrier height | saddle Ym / well Ym | certified well "
        "(after ramp end) | ends in | settled reading | H rose | contradictions "
        "| min Pi at phi = 0 minus barrier | run / to certificate [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        for kind in ("fe", "mol"):
            p = out / f"{name}_{kind}.json"
            if not p.exists():
                continue
            r = json.loads(p.read_text())
            w = r["certified_well"]
            cw = "-" if w is None else f"{w:+d} ({r['after_hold']:.3f} s)"
            lines.append(
                f"| {name} | {kind} | {r['alpha']:g} | {r['barrier_height']:.4f} | "
                f"{r['saddle_Ym']:+.4f} / {r['well_Ym']:+.4f} | {cw} | {r['end_well']:+d} | "
                f"{r['settled']} | {r['rise']:.1e} | {r['contradictions']} | "
                f"{r['crossing_Pi_minus_barrier']:+.3g} | {r['t_end']:.2f} / "
                f"{r['t_certified'] or float('nan'):.3f} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
