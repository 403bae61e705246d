"""What a sweep point costs against its solve, in one process.

    python -m runs.studies.sweep_point [--scene cantilever_straight] [--rounds 2]
                                       [--grid loading.alpha=4,6,8,10] [--set KEY=VALUE ...]

Per round, alternated in one process after a warm-up run (imports, JIT): each grid point run
alone with ``discretization.error_estimate = false`` (the *solve*), each run with the scene's
defaults (the run a user gets, its error estimate included), and the same points as a fresh
one-worker sweep (``runs.run_sweep``: a point is the run with its estimate, stored with its
error bars). Prints the per-point wall times and the ratios sweep / solve and sweep / run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import runs


def _values(grid: str) -> tuple[str, list[str]]:
    key, values = grid.split("=", 1)
    return key, values.split(",")


def _runs(scene: str, sets: list[str], key: str, values: list[str], extra: list[str]) -> float:
    """Wall time [s] of every grid point run alone with ``extra`` overrides."""
    t0 = time.perf_counter()
    for v in values:
        runs.run_scene(runs.load_scene(scene, [*sets, f"{key}={v}", *extra]), quiet=True)
    return time.perf_counter() - t0


def measure(scene: str, grid: str, sets: list[str], rounds: int) -> list[dict]:
    """One row per round: per-point wall times [s] of the solve, the run and the sweep."""
    key, values = _values(grid)
    runs.run_scene(
        runs.load_scene(scene, [*sets, "discretization.error_estimate=false"]), quiet=True
    )
    rows = []
    for _ in range(rounds):
        solve = _runs(scene, sets, key, values, ["discretization.error_estimate=false"])
        run = _runs(scene, sets, key, values, [])
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            runs.run_sweep(scene, grid=[grid], sets=sets, workers=1, out=Path(tmp) / "sweep")
            sweep = time.perf_counter() - t0
        n = len(values)
        rows.append({"solve": solve / n, "run": run / n, "sweep": sweep / n})
    return rows


def main(argv=None) -> list[dict]:
    """Measure and print (module docstring); returns the rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--grid", default="loading.alpha=4,6,8,10")
    ap.add_argument("--set", action="append", default=["loading.hold_time=0.5"], dest="sets")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    rows = measure(args.scene, args.grid, args.sets, args.rounds)
    for i, r in enumerate(rows):
        print(
            f"round {i}: per point: solve {r['solve']:.2f} s, run {r['run']:.2f} s, "
            f"sweep point {r['sweep']:.2f} s; sweep / solve {r['sweep'] / r['solve']:.2f}, "
            f"sweep / run {r['sweep'] / r['run']:.2f}"
        )
    return rows


if __name__ == "__main__":
    main()
