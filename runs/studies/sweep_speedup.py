"""Sweep speed-up: the same fresh sweep timed at 1 and 2 local workers and under mpiexec -n 2.

    python -m runs.studies.sweep_speedup [--points 4] [--solver mol] [--scene cantilever_straight]
                                         [--evaluator runs.studies.sweep_speedup:sleep_point]

``--evaluator runs.studies.sweep_speedup:sleep_point`` replaces the runs by 0.5 s waits, which
measures the engine's own overhead and concurrency whatever else loads the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from runs.scene import Scene
from runs.sweep import run_sweep

BENCH_SETS = [
    "loading.kind='constant'",
    "loading.duration=0.2",
    "discretization.elements=10",
    "output.interval=0.01",
    "output.frame_interval=0.05",
    "output.fields=['timeseries']",
]


def sleep_point(scene: Scene, solver: str, run_dir: Path | None) -> dict:
    """A stand-in evaluation that only waits 0.5 s (measures the engine, not the cores)."""
    time.sleep(0.5)
    return {"Ym_final": 0.0}


def benchmark(
    workers_list: Sequence[int] = (1, 2),
    points: int = 4,
    solver: str = "mol",
    with_mpi: bool = True,
    scene: str = "cantilever_straight",
    evaluate: str | None = None,
) -> list[dict]:
    """Time the same fresh sweep at each worker count and under ``mpiexec -n 2`` (static).

    The grid is ``points`` values of ``geometry.natural_curvature`` in [0.2, 0.5] 1/m on a
    0.2 s constant-Omega (11 rad/s, just above Greenhill) cantilever (:data:`BENCH_SETS`):
    points of similar cost. Every configuration starts from an empty store. Per configuration:
    wall time of the whole sweep, the sums of the points' own wall and CPU times (CPU time
    about equal across configurations but wall time growing means the cores were shared with
    other jobs), speed-up against the first configuration, and the 1-minute load average when
    it started. ``evaluate="runs.studies.sweep_speedup:sleep_point"`` replaces the runs by 0.5 s
    waits, which measures the engine's own overhead and concurrency whatever else loads the
    machine.
    """
    grid = [f"geometry.natural_curvature=0.2:0.5:{points}"]
    sets = BENCH_SETS + ["loading.omega=11.0"]
    rows = []
    for w in workers_list:
        with tempfile.TemporaryDirectory() as d:
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            run_sweep(scene, grid, sets, solver, workers=w, out=d, mpi="off", evaluate=evaluate)
            rows.append(_summary(f"local x{w}", time.perf_counter() - t0, d, load))
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if with_mpi and mpiexec.exists():
        rows.append(_under_mpiexec(mpiexec, scene, solver, evaluate, grid, sets))
    base = rows[0]["wall"]
    for r in rows:
        r["speedup"] = base / r["wall"]
    return rows


def _summary(mode: str, wall: float, d, load: float) -> dict:
    """One configuration's row: its wall time, the points' wall and CPU times, the load."""
    recs = [json.loads(p.read_text()) for p in (Path(d) / "points").glob("*.json")]
    return {
        "mode": mode,
        "wall": wall,
        "points": len(recs),
        "failed": sum(r["status"] != "ok" for r in recs),
        "work": sum(r["wall_time"] for r in recs),
        "cpu": sum(r.get("cpu_time") or 0.0 for r in recs),
        "load": load,
    }


def _under_mpiexec(mpiexec: Path, scene, solver, evaluate, grid, sets) -> dict:
    """The same sweep under ``mpiexec -n 2`` (static schedule)."""
    with tempfile.TemporaryDirectory() as d:
        cmdline = [
            str(mpiexec),
            "-n",
            "2",
            sys.executable,
            "-m",
            "runs.cli",
            "sweep",
            scene,
            "--out",
            d,
            "--solver",
            solver,
            "--quiet",
            *(["--evaluator", evaluate] if evaluate else []),
            *sum((["--grid", g] for g in grid), []),
            *sum((["--set", s] for s in sets), []),
        ]
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        subprocess.run(
            cmdline, capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2]
        )
        return _summary("mpiexec -n 2", time.perf_counter() - t0, d, load)


def main(argv: list[str] | None = None) -> int:
    """Print the speed-up table (see the module docstring)."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.sweep_speedup", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--solver", choices=("mol", "fe"), default="mol")
    ap.add_argument("--points", type=int, default=4, help="grid points")
    ap.add_argument(
        "--evaluator",
        default=None,
        metavar="MODULE:FUNCTION",
        help="e.g. runs.studies.sweep_speedup:sleep_point (the engine alone)",
    )
    args = ap.parse_args(argv)
    rows = benchmark(
        points=args.points, solver=args.solver, scene=args.scene, evaluate=args.evaluator
    )
    print(
        f"{'mode':14s} {'points':>6s} {'failed':>6s} {'wall [s]':>9s} "
        f"{'points wall [s]':>15s} {'points cpu [s]':>14s} {'speed-up':>9s} "
        f"{'load avg':>9s}"
    )
    for r in rows:
        print(
            f"{r['mode']:14s} {r['points']:6d} {r['failed']:6d} {r['wall']:9.2f} "
            f"{r['work']:15.2f} {r['cpu']:14.2f} {r['speedup']:9.2f} {r['load']:9.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
