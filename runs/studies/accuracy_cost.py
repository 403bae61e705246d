"""What accuracy on demand costs: each shipped cantilever scene at 1e-3 and 1e-4, FE and MoL.

    python -m runs.studies.accuracy_cost [--accuracy 1e-3 --accuracy 1e-4] [--scene NAME]
                                         [--solver fe --solver mol] [--integrator radau5]
                                         [--readme] [--out results/accuracy_cost]
    python -m runs.studies.accuracy_cost --table results/accuracy_cost/accuracy_cost.csv

Every scene runs as a user runs it (``run_scene`` with ``discretization.accuracy`` and the
discretization left auto): the first choice, the companion runs of the error estimate and, if
the estimate misses the target, the refined runs. Reported per scene, target and solver: the
discretization that was chosen, the estimated max |dYm|, the true max |dYm| against the stored
MoL reference where there is one (``tests/data/reference``, N = 100, rtol 1e-8: its own error,
~6e-5, limits this column near 1e-4), the wall time of the last run alone and the total (all
runs and their companions: what the user waits). ``--integrator`` adds FE rows with another
time integrator (e.g. radau5) beside the scene's own. ``--readme`` prints the README's tables;
``--table CSV`` prints them from the CSV of an earlier run, without running anything.
Wall times depend on the machine and its load: compare the rows of one run.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from runs.run import run_scene
from runs.scene import SCENES_DIR, load_scene
from runs.verification.reference import read_reference, source_data_dir

SCENES = {
    "cantilever_straight": "straight_alpha5",
    "cantilever_curved_plus": "curved_plus_alpha10",
    "cantilever_curved_minus": "curved_minus_alpha10",
    "cantilever_tapered": None,
}
"""The shipped cantilever scenes and their stored MoL reference case (None: none stored)."""


def measure(
    name: str, accuracy: float, solver: str, mol_dir: Path | None, integrator: str | None = None
) -> dict:
    """One scene at one target with one solver (FE: and integrator): the row of the table."""
    scene = load_scene(
        SCENES_DIR / f"{name}.toml",
        [
            f"discretization.accuracy={accuracy}",
            "discretization.elements='auto'",
            "discretization.time_step='auto'",
            "output.fields=['timeseries']",
            *([f"discretization.integrator='{integrator}'"] if integrator else []),
        ],
    )
    res = run_scene(scene, solver, out_dir=None, quiet=True)
    s = res.summary
    d, acc = s["discretization"], s["accuracy"]
    true = math.nan
    case = SCENES[name]
    if case is not None and mol_dir is not None and (mol_dir / f"{case}.csv").exists():
        ref, _ = read_reference(case, mol_dir)
        y = np.interp(ref["t"], res.columns["t"], res.columns["Ym"])
        true = float(np.max(np.abs(y - ref["Ym"])))
    return {
        "scene": name,
        "accuracy": accuracy,
        "solver": f"fe-{integrator}" if integrator else solver,
        "elements": d["elements"],
        "time_step": d.get("time_step") if solver == "fe" else None,
        "runs": len(acc["attempts"]),
        "estimated_error": acc["estimated_error"],
        "met": acc["met"],
        "true_error": true,
        "wall_run": s["wall_time"],
        "wall_total": s["wall_time_total"],
    }


def read_rows(path: Path) -> list[dict]:
    """The rows of an accuracy_cost.csv, numbers as numbers (an empty cell: None)."""
    import csv

    def value(text: str):
        if text == "":
            return None
        try:
            return int(text)
        except ValueError:
            try:
                return float(text)
            except ValueError:
                return text

    with open(path, newline="") as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def readme_table(rows: list[dict]) -> str:
    """The README's table: per scene and target, FE and MoL side by side."""
    by = {(r["scene"], r["accuracy"], r["solver"]): r for r in rows}
    e = lambda v: "-" if v is None or not math.isfinite(v) else f"{v:.1e}"  # noqa: E731
    lines = [
        "| scene | target | FE: N, dt [ms], runs | FE est. / true error | FE wall: run / "
        "total [s] | MoL: N, runs | MoL est. / true error | MoL wall: run / total [s] | "
        "MoL / FE (total) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, accuracy in dict.fromkeys((r["scene"], r["accuracy"]) for r in rows):
        f, m = by.get((name, accuracy, "fe")), by.get((name, accuracy, "mol"))
        cells = [name, f"{accuracy:g}"]
        for r, size in (
            (f, lambda r: f"{r['elements']}, {1e3 * r['time_step']:.2f}, {r['runs']}"),
            (m, lambda r: f"{r['elements']}, {r['runs']}"),
        ):
            cells += (
                [
                    size(r),
                    f"{e(r['estimated_error'])} / {e(r['true_error'])}",
                    f"{r['wall_run']:.2f} / {r['wall_total']:.2f}",
                ]
                if r
                else ["-"] * 3
            )
        cells.append(f"{m['wall_total'] / f['wall_total']:.1f}" if f and m else "-")
        lines.append("| " + " | ".join(cells) + " |")
    for other in dict.fromkeys(r["solver"] for r in rows if r["solver"].startswith("fe-")):
        lines += [
            "",
            f"| scene | target | FE: N, dt [ms], runs | {other[3:]}: N, dt [ms], runs | "
            f"FE / {other[3:]} est. / true error | FE / {other[3:]} wall: total [s] | "
            f"FE / {other[3:]} (total) |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, accuracy in dict.fromkeys((r["scene"], r["accuracy"]) for r in rows):
            f, o = by.get((name, accuracy, "fe")), by.get((name, accuracy, other))
            if not (f and o):
                continue
            size = lambda r: f"{r['elements']}, {1e3 * r['time_step']:.2f}, {r['runs']}"  # noqa: E731
            lines.append(
                f"| {name} | {accuracy:g} | {size(f)} | {size(o)} | "
                f"{e(f['estimated_error'])} / {e(f['true_error'])}; "
                f"{e(o['estimated_error'])} / {e(o['true_error'])} | "
                f"{f['wall_total']:.2f} / {o['wall_total']:.2f} | "
                f"{f['wall_total'] / o['wall_total']:.1f} |"
            )
    return "\n".join(lines)


def main(argv=None):
    """Run the study (module docstring); returns the rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--accuracy",
        type=float,
        action="append",
        help="target max |dYm| (repeatable; default 1e-3 and 1e-4)",
    )
    ap.add_argument(
        "--scene",
        action="append",
        choices=sorted(SCENES),
        help="a shipped cantilever scene (repeatable; default all four)",
    )
    ap.add_argument(
        "--solver", action="append", choices=("fe", "mol"), help="solver (repeatable; default both)"
    )
    ap.add_argument(
        "--integrator",
        action="append",
        default=[],
        help="FE rows with this time integrator too (repeatable, e.g. radau5)",
    )
    ap.add_argument("--readme", action="store_true", help="print the README's tables")
    ap.add_argument("--out", default="results/accuracy_cost", help="directory of accuracy_cost.csv")
    ap.add_argument("--table", metavar="CSV", help="print the tables of an earlier run's CSV")
    args = ap.parse_args(argv)
    if args.table:
        print(readme_table(read_rows(Path(args.table))))
        return []
    mol_dir = source_data_dir()
    rows = []
    for name in args.scene or list(SCENES):
        for acc in args.accuracy or [1e-3, 1e-4]:
            runs = [(s, None) for s in args.solver or ["fe", "mol"]]
            for solver, integ in runs + [("fe", i) for i in args.integrator]:
                r = measure(name, acc, solver, mol_dir, integ)
                rows.append(r)
                print(
                    f"{name:24s} {acc:7.0e} {r['solver']:9s} N {r['elements']:4d} "
                    f"runs {r['runs']} "
                    f"est {r['estimated_error']:.2e} true {r['true_error']:.2e} wall "
                    f"{r['wall_run']:6.2f} / {r['wall_total']:6.2f} s",
                    flush=True,
                )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "accuracy_cost.csv", list(rows[0]), rows)
    if args.readme:
        print(readme_table(rows))
    return rows


if __name__ == "__main__":
    main()
