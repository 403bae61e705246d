"""What a sweep point costs against its solve, in one process.

    python -m runs.studies.sweep_point [--scene cantilever_straight] [--rounds 2]
                                       [--grid loading.alpha=4,6,8,10] [--set KEY=VALUE ...]

Per round, alternated in one process after a warm-up run (imports, JIT): each grid point run
alone with ``discretization.error_estimate = false`` (the *solve*), each run with the scene's
defaults (the run a user gets, its error estimate included), and the same points as a fresh
one-worker sweep (``runs.run_sweep``: a point is the run with its estimate, stored with its
error bars), once with the worker's solvers kept from point to point (the default:
``runs.sweep.points.SOLVERS``) and once without (a pool of size 0: every point builds its
solvers, as before the pool). Prints the per-point wall times and the ratios sweep / solve and
sweep / run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import runs
from runs.run.solver import SolverPool
from runs.scene import apply_overrides
from runs.sweep import points as sweep_points
from runs.sweep.grid import grid_points, parse_grid
from runs.sweep.points import base_scene_data, point_data


def _runs(points: list[dict], name: str, extra: list[str]) -> float:
    """Wall time [s] of every point's scene dict run alone with ``extra`` overrides."""
    t0 = time.perf_counter()
    for data in points:
        runs.run_scene(runs.scene_from_dict(apply_overrides(data, extra), name=name), quiet=True)
    return time.perf_counter() - t0


def measure(scene: str, grid: str, sets: list[str], rounds: int) -> list[dict]:
    """One row per round: per-point wall times [s] of the solve, the run and the sweep."""
    # the sweep's own points: its grid parser and point scenes (runs.sweep)
    base, name = base_scene_data(scene, sets)
    points = [point_data(base, p) for p in grid_points(parse_grid([grid]))]
    no_estimate = ["discretization.error_estimate=false"]
    _runs(points[:1], name, no_estimate)  # warm-up: imports, JIT
    rows = []
    for _ in range(rounds):
        solve = _runs(points, name, no_estimate)
        run = _runs(points, name, [])
        per_point = {"solve": solve / len(points), "run": run / len(points)}
        # a fresh pool per sweep: its first point builds the solvers, as in a new worker
        for label, size in (("sweep_unpooled", 0), ("sweep", SolverPool().size)):
            sweep_points.SOLVERS = SolverPool(size)
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                runs.run_sweep(scene, grid=[grid], sets=sets, workers=1, out=Path(tmp) / "s")
                per_point[label] = (time.perf_counter() - t0) / len(points)
        rows.append(per_point)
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
            f"sweep point {r['sweep']:.2f} s ({r['sweep_unpooled']:.2f} s without kept "
            f"solvers); sweep / solve {r['sweep'] / r['solve']:.2f}, "
            f"sweep / run {r['sweep'] / r['run']:.2f}"
        )
    return rows


if __name__ == "__main__":
    main()
