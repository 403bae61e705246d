"""An arch run cut at its energy certificate against the same run through its whole final hold.

    python -m runs.studies.certified_outcome [--specimen NAME ...] [--cheap] [--defaults]
                                             [--out results/certified_outcome]

Per specimen (the shipped arch and arches of other h, L, R, chi, alpha) the run is made twice
in one process, alternately: with ``discretization.stop_at_certificate`` (it ends at its first
certified output) and without (the whole final hold). The table gives the first passage, the
certified well and when (after the ramp's end), the margin barrier - H against its allowance
(dimensionless, B_ref / L), the well the whole hold settles in and its mean Ym (the check of
the certificate: the two wells must agree), the wall times of both and their ratio. The runs
are the runs alone (no companions) unless ``--defaults`` (the error estimate and the outcome
check as ``gyrorod run`` does them; the table then adds the outcome check's verdict).
``--cheap``: 8 elements at tolerance 1e-4 instead of the scene's 32 at 1e-5. The machine is
shared: compare the ratios, not the wall times of another run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from runs.run import run_scene
from runs.scene import SCENES_DIR, load_scene

OWN = ["geometry.thickness=0.0021", "geometry.length=0.088", "geometry.radius=0.55"]
SPECIMENS: dict[str, list[str]] = {
    "shipped": [],
    "shipped_alpha5": ["loading.alpha=5.0"],
    "h1.9_alpha25": ["geometry.thickness=0.0019", "loading.alpha=25.0"],
    "own_chi0.06_alpha10": [*OWN, "support.end_shortening=0.06", "loading.alpha=10.0"],
    "own_chi0.06_alpha60": [*OWN, "support.end_shortening=0.06", "loading.alpha=60.0"],
    "D_chi0.04_alpha45": [
        "geometry.thickness=0.0018",
        "geometry.length=0.08",
        "geometry.radius=0.5",
        "support.end_shortening=0.04",
        "loading.alpha=45.0",
    ],
}
"""Overrides of runs/scenes/arch.toml."""

CHEAP = ["discretization.elements=8", "discretization.tolerance=1e-4"]
ALONE = [
    "discretization.error_estimate=false",
    "discretization.outcome_check=false",
    "output.fields=[]",
]


def one(name: str, stop: bool, cheap: bool, defaults: bool) -> dict:
    """The specimen's run, cut at its certificate (``stop``) or not; its summary's readings."""
    sets = [
        *SPECIMENS[name],
        *(CHEAP if cheap else []),
        *([] if defaults else ALONE),
        f"discretization.stop_at_certificate={'true' if stop else 'false'}",
    ]
    scene = load_scene(SCENES_DIR / "arch.toml", sets)
    t0 = time.perf_counter()
    s = run_scene(scene, quiet=True).summary
    wall = time.perf_counter() - t0
    c = s.get("outcome_certified") or {}
    check = s.get("outcome_check") or {}
    return {
        "specimen": name,
        "stop": stop,
        "wall": wall,
        "t_end": s["t_end"],
        "steps": s["solver_stats"].get("steps"),
        "first_passage": s["snapped_first_passage"],
        "snapped": s["snapped"],
        "final_well": s["final_well"],
        "Ym_post_mean": s["Ym_post_mean"],
        "certified_well": c.get("well"),
        "after_ramp_end": c.get("after_ramp_end"),
        "margin": c.get("margin_dimensionless"),
        "allowance": c.get("allowance_dimensionless"),
        "barrier_wall": c.get("barrier_wall_time"),
        "outcome": check.get("outcome"),
        "max_dYm_to_decision": (s.get("accuracy") or {}).get("estimated_error"),
    }


def _f(v, fmt=".3g") -> str:
    return "-" if v is None else format(v, fmt)


def table(rows: list[dict]) -> str:
    """The Markdown table of the runs (pairs: cut, whole)."""
    out = [
        "| specimen | first passage | certified well (after ramp end [s]) | margin / allowance "
        "| whole hold: well (mean Ym) | outcome check | wall cut / whole [s] | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    by = {}
    for r in rows:
        by.setdefault(r["specimen"], {})[r["stop"]] = r
    for name, pair in by.items():
        cut, whole = pair.get(True), pair.get(False)
        if cut is None or whole is None:
            continue
        well = cut["certified_well"]
        cert = "none" if well is None else f"{well:+d} ({cut['after_ramp_end']:.3f})"
        out.append(
            f"| {name} | {'yes' if cut['first_passage'] else 'no'} | {cert} | "
            f"{_f(cut['margin'])} / {_f(cut['allowance'])} | {whole['final_well']:+d} "
            f"({_f(whole['Ym_post_mean'], '+.3f')}) | {cut['outcome'] or '-'} | "
            f"{cut['wall']:.1f} / {whole['wall']:.1f} | {cut['wall'] / whole['wall']:.2f} |"
        )
    return "\n".join(out)


def main(argv=None) -> int:
    """Run the specimens both ways and print the table."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.certified_outcome", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--specimen", action="append", choices=sorted(SPECIMENS))
    ap.add_argument("--cheap", action="store_true", help="8 elements at tolerance 1e-4")
    ap.add_argument("--defaults", action="store_true", help="with the companions of a run")
    ap.add_argument("--out", default="results/certified_outcome")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.specimen or SPECIMENS:
        for stop in (True, False):
            r = one(name, stop, args.cheap, args.defaults)
            rows.append(r)
            print(json.dumps(r), flush=True)
    (out / "certified_outcome.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
