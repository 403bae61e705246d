"""Is the error estimate right? Each specimen against a fine reference (and the stored MoL).

    python -m runs.studies.estimate_check [--accuracy 1e-3 --accuracy 1e-4] [--specimen NAME]
                                          [--out results/estimate_check]

For every specimen (the shipped cantilevers and arch and others of other h, L, R, kappa0,
alpha, arches below and above the snap) and target accuracy, the scene runs as a user runs it
(``run_scene``; cantilevers: elements and time step chosen for the target; arches: the arch
scene's own explicit discretization, whatever the target), with the companion runs' estimate;
then a reference runs finer by 2 in the elements and 8 in the time step (adaptive: the
tolerance by 64; errors below 1/16 and 1/64 of the run's), and where the specimen is one of
the stored MoL cases (``tests/data/reference``) the MoL too. Printed and written
(``estimate_check.csv``) per quantity: the estimate, the true error and their ratio; the
estimate passes if the ratio lies in [1/3, 3]. Crossing times are compared without the
sampling part of their estimate (the reference is sampled on the same output rows, so the
true error does not contain it); ``sampling_check`` verifies that part against outputs 20
times denser.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from postprocess.metrics import onset, snap_outcome
from runs.run import run_scene, solve_columns
from runs.scene import SCENES_DIR, load_scene
from runs.verification.reference import read_reference, source_data_dir

LONG = [
    "geometry.length=0.06",
    "geometry.thickness=0.002",
    "geometry.radius=0.5",
    "loading.omega_0=2.5",
    "loading.omega_e=7.5",
    "loading.alpha=2.0",
]
LARGE = [
    "geometry.length=0.08",
    "geometry.thickness=0.0023",
    "geometry.radius=0.7",
    "geometry.natural_curvature=-2.0",
    "loading.omega_0=1.5",
    "loading.omega_e=5.0",
    "loading.alpha=1.0",
    "loading.preload_alpha=2.0",
]
GEOMETRY_B = ["geometry.thickness=0.00193", "geometry.length=0.0937", "geometry.radius=0.608"]
ARCH_SHORT = ["loading.hold_time=0.3", "loading.final_hold=0.3"]


@dataclass(frozen=True)
class Specimen:
    """A scene and overrides to check the estimate on; ``mol``: its stored MoL case."""

    name: str
    scene: str
    sets: list = field(default_factory=list)
    mol: str | None = None


SPECIMENS = [
    Specimen("straight", "cantilever_straight", [], "straight_alpha5"),
    Specimen("curved_plus", "cantilever_curved_plus", [], "curved_plus_alpha10"),
    Specimen("curved_minus", "cantilever_curved_minus", [], "curved_minus_alpha10"),
    Specimen("tapered", "cantilever_tapered"),
    Specimen(
        "straight_alpha1.5", "cantilever_straight", ["loading.alpha=1.5"], "straight_alpha1.5"
    ),
    Specimen("long_L60_h2_R500", "cantilever_straight", LONG),
    Specimen(
        "curved_kappa3_alpha8",
        "cantilever_straight",
        ["geometry.natural_curvature=3.0", "loading.alpha=8.0"],
    ),
    Specimen("large_L80_h2.3_R700_kappa-2", "cantilever_straight", LARGE),
    Specimen("fast_alpha20_transient", "cantilever_straight", ["loading.alpha=20.0"]),
    # others of h, L, R, kappa0, alpha and jerk time, none of them in the cost model's fit
    Specimen(
        "own_short_L30_h1.6",
        "cantilever_straight",
        ["geometry.length=0.03", "geometry.thickness=0.0016", "geometry.radius=0.4"],
    ),
    Specimen(
        "own_curved_kappa2_alpha3",
        "cantilever_straight",
        ["geometry.natural_curvature=2.0", "loading.alpha=3.0", "geometry.radius=0.6"],
    ),
    Specimen(
        "own_L70_h2.1_alpha12",
        "cantilever_straight",
        [
            "geometry.length=0.07",
            "geometry.thickness=0.0021",
            "geometry.radius=0.55",
            "loading.omega_0=2.0",
            "loading.omega_e=8.0",
            "loading.alpha=12.0",
        ],
    ),
    Specimen(
        "own_tapered_jerk0.04_kappa-1",
        "cantilever_tapered",
        ["loading.jerk_time=0.04", "geometry.natural_curvature=-1.0", "loading.alpha=6.0"],
    ),
    Specimen("arch_nosnap", "arch", ["loading.alpha=5.0", *ARCH_SHORT]),
    Specimen("arch_snap", "arch", ["loading.alpha=20.0", *ARCH_SHORT]),
    Specimen(
        "archB_chi0.07_snap",
        "arch",
        [*GEOMETRY_B, "support.end_shortening=0.07", "loading.alpha=30.5", *ARCH_SHORT],
    ),
    # the snap-through issue's specimen (B's beam at chi = 0.05, a violent snap at alpha = 50)
    # with the short holds; not one the estimate's decision companion was diagnosed on
    Specimen(
        "archC_chi0.05_alpha50",
        "arch",
        [*GEOMETRY_B, "support.end_shortening=0.05", "loading.alpha=50.0", *ARCH_SHORT],
    ),
]
QUICK = [
    # short protocols for the default test suite (a 0.2 s hold, a fast ramp)
    Specimen(
        "quick_straight",
        "cantilever_straight",
        ["loading.hold_time=0.2", "loading.alpha=10.0", "loading.omega_e=12.0"],
    ),
    Specimen(
        "quick_long",
        "cantilever_straight",
        [*LONG, "loading.hold_time=0.2", "loading.alpha=4.0", "loading.omega_e=6.5"],
    ),
    Specimen(
        "quick_curved_kappa3",
        "cantilever_straight",
        [
            "geometry.natural_curvature=3.0",
            "loading.hold_time=0.2",
            "loading.alpha=8.0",
            "loading.omega_e=12.0",
        ],
    ),
]
BY_NAME = {s.name: s for s in SPECIMENS + QUICK}


INTEGRATOR = {"integrator": None}
"""The FE integrator of the checked runs (None: each scene's own)."""


def _scene(sp: Specimen, accuracy: float, extra=()):
    integ = INTEGRATOR["integrator"]
    auto = (
        []
        if sp.scene == "arch"
        else ["discretization.elements='auto'", "discretization.time_step='auto'"]
    )
    return load_scene(
        SCENES_DIR / f"{sp.scene}.toml",
        [
            *sp.sets,
            f"discretization.accuracy={accuracy}",
            *auto,
            "output.fields=['timeseries']",
            *([f"discretization.integrator='{integ}'"] if integ else []),
            *extra,
        ],
    )


def reference_columns(scene, d: dict, time_factor: float = 8.0) -> dict:
    """The fine reference of a run with discretization ``d`` (the summary's).

    Twice the elements and the time step / ``time_factor`` (adaptive: the tolerance /
    time_factor^2, the same factor in the global error).
    """
    sets = dict(
        elements=2 * d["elements"],
        integrator=d["integrator"],  # (an "auto" one with a step given would not be the run's)
        error_estimate=False,
        outcome_check=False,
    )
    if d["adaptive"]:
        sets["tolerance"] = d["tolerance"] / time_factor**2
    else:
        sets["time_step"] = d["time_step"] / time_factor
    return solve_columns(replace(scene, discretization=replace(scene.discretization, **sets)), "fe")


def _scalars(scene, cols) -> dict:
    if scene.support.kind == "arch":
        return {"t_snap": snap_outcome(cols["t"], cols["Ym"])["t_snap"]}
    return {k: onset(cols)[k] for k in ("C_c", "Omega_c", "t_c")}


def _ratio(est, true):
    if est is None or true is None:
        return math.nan
    return est / true if true > 0 else math.inf


def check(sp: Specimen, accuracy: float, mol_dir: Path | None = None) -> list[dict]:
    """The estimate of one specimen at one target against its references.

    Returns:
        Rows (specimen, accuracy, quantity, estimate, true error, ratio, reference, the
        discretization chosen, wall times).
    """
    scene = _scene(sp, accuracy)
    res = run_scene(scene, "fe", out_dir=None, quiet=True)
    s, e = res.summary, res.summary["estimate"]
    d = s["discretization"]
    base = {
        "specimen": sp.name,
        "accuracy": accuracy,
        "elements": d["elements"],
        "time_step": d["time_step"],
        "tolerance": d["tolerance"] if d["adaptive"] else None,
        "wall_run": s["wall_time"],
        "wall_total": s["wall_time_total"],
        "resolved": e.get("resolved"),
    }
    # generalized-alpha at dt / 8: its error is 1/64 of the run's
    refs = {"fe": reference_columns(scene, d)}
    if sp.mol and mol_dir is not None and (mol_dir / f"{sp.mol}.csv").exists():
        ref, _ = read_reference(sp.mol, mol_dir)
        refs["mol"] = ref
    rows = []
    for rname, ref in refs.items():
        own = _reference_error(ref, refs["fe"]) if rname == "mol" else None
        for q, est, true in _items(scene, res, rname, ref):
            rows.append(
                {
                    **base,
                    "reference": rname,
                    "quantity": q,
                    "estimate": est,
                    "true_error": true,
                    "ratio": _ratio(est, true),
                    "reference_error": own,
                    "judged": own is None or true is None or own < true / 3.0,
                }
            )
    return rows


def _reference_error(ref: dict, fine: dict) -> float:
    """The stored reference's own error: max |dYm| from the fine FE reference, on its rows.

    A reference can judge a run's error only if its own is well below it: where the stored MoL
    run is off the fine reference by more than a third of the run's difference from it, that
    difference is mostly the MoL's error (the default path at 1e-4 is ~15 times more accurate
    than the stored N = 100 runs), and the row is printed but not counted.
    """
    return float(np.max(np.abs(ref["Ym"] - np.interp(ref["t"], fine["t"], fine["Ym"]))))


def _items(scene, res, rname: str, ref: dict) -> list[tuple]:
    """(quantity, estimated error, true error) of a run against one reference."""
    s, e, cols = res.summary, res.summary["estimate"], res.columns
    t = cols["t"]
    # the MoL references are stored every 10 ms (5 ms arches): compared on their rows, Ym
    # only (their own crossing times, read from those rows, are off by up to ~1e-3 in C_c)
    if rname == "mol":
        y, yr, tt = np.interp(ref["t"], t, cols["Ym"]), ref["Ym"], ref["t"]
    else:
        y, yr, tt = cols["Ym"], np.interp(t, ref["t"], ref["Ym"]), t
    dy = np.abs(y - yr)
    items = [("max_dYm", e.get("max_dYm"), float(np.max(dy)))]
    if scene.support.kind == "arch" and e.get("t_decision") is not None:
        m = tt <= e["t_decision"] + 1e-12
        items.append(("max_dYm_to_decision", e.get("max_dYm_to_decision"), float(np.max(dy[m]))))
    sr = _scalars(scene, ref) if rname == "fe" else {}
    samp = e.get("sampling") or {}
    for key, v in sr.items():
        if s.get(key) is None or v is None or e.get(key) is None:
            items.append((key, e.get(key), None))
            continue
        items.append((key, e[key] - samp.get(key, 0.0), abs(s[key] - v)))
    return items


def sampling_check(sp: Specimen, accuracy: float = 1e-3, dense: float = 1e-4) -> dict:
    """The sampling part of t_c / C_c: the run at its output interval and at ``dense``."""
    scene = _scene(sp, accuracy, ["discretization.error_estimate=false"])
    coarse = run_scene(scene, "fe", out_dir=None, quiet=True)
    d = coarse.summary["discretization"]
    fine = _scene(
        sp,
        accuracy,
        [
            f"output.interval={dense}",
            f"output.frame_interval={dense}",
            f"discretization.elements={d['elements']}",
            f"discretization.time_step={d['time_step']}",
            f"discretization.integrator='{d['integrator']}'",
            "discretization.error_estimate=false",
        ],
    )
    c_f = solve_columns(fine, "fe")
    from runs.run.estimate import crossing_sampling_error

    tc = coarse.summary["t_c"]
    return {
        "estimate": crossing_sampling_error(coarse.columns["t"], coarse.columns["Ym"], tc),
        "true_error": abs(tc - onset(c_f)["t_c"]),
    }


def _print_row(r, acc):
    """One row of the table as it comes."""
    f = lambda v: "-" if v is None else f"{v:10.3g}"  # noqa: E731
    note = "" if r["judged"] else "  (reference coarser than the run: not counted)"
    print(
        f"{r['specimen']:30s} {acc:7.0e} {r['elements']:4d} "
        f"{1e3 * r['time_step']:8.3f} {r['reference']:>4s} {r['quantity']:>20s} "
        f"{f(r['estimate'])} {f(r['true_error'])} {r['ratio']:6.2f}{note}",
        flush=True,
    )


def main(argv=None):
    """Run the check (module docstring); returns the rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--accuracy",
        type=float,
        action="append",
        help="target max |dYm| of the cantilevers (repeatable; default 1e-3 and "
        "1e-4; arches run their scene's explicit discretization once)",
    )
    ap.add_argument(
        "--specimen",
        action="append",
        choices=sorted(BY_NAME),
        help="a specimen (repeatable; default all but the quick ones)",
    )
    ap.add_argument(
        "--integrator", default=None, help="FE integrator of every run (default: each scene's)"
    )
    ap.add_argument(
        "--out", default="results/estimate_check", help="directory of estimate_check.csv"
    )
    args = ap.parse_args(argv)
    INTEGRATOR["integrator"] = args.integrator
    mol_dir = source_data_dir()
    rows = []
    print(f"integrator: {args.integrator or 'the scenes'}")
    print(
        f"{'specimen':30s} {'target':>7s} {'N':>4s} {'dt [ms]':>8s} {'ref':>4s} "
        f"{'quantity':>20s} {'estimate':>10s} {'true':>10s} {'ratio':>6s}"
    )
    for name in args.specimen or [s.name for s in SPECIMENS]:
        accs = args.accuracy or [1e-3, 1e-4]
        if BY_NAME[name].scene == "arch":  # (its explicit discretization: one run does)
            accs = accs[:1]
        for acc in accs:
            for r in check(BY_NAME[name], acc, mol_dir):
                rows.append(r)
                _print_row(r, acc)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "estimate_check.csv", list(rows[0]), rows)
    # (a quantity neither the run nor its reference has, e.g. an arch's t_snap without a
    # snap, is not a check)
    checked = [r for r in rows if r["true_error"] is not None and r["judged"]]
    bad = [r for r in checked if not (1 / 3 <= r["ratio"] <= 3)]
    skipped = sum(1 for r in rows if not r["judged"])
    print(
        f"{len(checked) - len(bad)} of {len(checked)} within a factor of 3"
        + (
            f" ({skipped} rows against a reference coarser than the run not counted)"
            if skipped
            else ""
        )
    )
    return rows


if __name__ == "__main__":
    main()
