"""What a run's files cost: per VTU frame, per checkpoint, and in a whole run, before and after.

    python -m runs.studies.output_cost [--scene cantilever_straight] [--repeats 3]
                                       [--cadence 2.0] [--runs] [--paraview]

Frames (always): the frames of the shipped scene (its RodStates at ``output.frame_interval``,
from one solve) are written into fresh directories by each way of writing them, the ways
alternated over ``--repeats`` rounds; reported per frame (median) and for the run's frames:

- ``vtk``: VTK's XML writer through a pyvista grid, the PVD rewritten after every frame (what
  gyrorod wrote up to the lean writer);
- ``lean``: :func:`postprocess.vtu.vtu_bytes`, the PVD rewritten after every frame (the
  writer's default);
- ``lean+cadence``: the PVD rewritten at most every ``--cadence`` s of wall (and at close);
- ``lean+cadence+thread``: the same on a :class:`postprocess.background.WriterThread` (the
  caller's time: the ``write`` calls and the final flush).

Rewriting a file in place (``os.replace`` over an existing name) costs ~1.4 ms on this ext4
disk (the file system starts writing the new file back at once: ``auto_da_alloc``), where a new
name costs 0.14 ms: a frame is a new file, the PVD and the checkpoint are rewrites.

Checkpoints (always): the solver's checkpoint at a frame of the same run, written as a run
writes it (``runs.run.checkpoint.write_checkpoint``, over the previous one), its parts timed:
the digest, ``np.savez`` to memory, the atomic write. A run checkpoints every
``output.checkpoint_interval`` s of wall (default 2 s; at every frame up to it: 261 on the
shipped scene).

Runs (``--runs``): the whole scene in this process (``run_scene``, error estimate off, so the
outputs are what differs), alternated: ``timeseries`` (``output.fields = ['timeseries']``: no
frames, no checkpoints), ``every_frame`` (the default outputs, a checkpoint and the PVD at
every frame: ``output.checkpoint_interval = 0`` and ``--cadence 0``) and ``defaults`` (the
default outputs as a run writes them). Reported: the run's wall and CPU and its outputs' cost
over the ``timeseries`` run.

``--plots``: Ym.png in a fresh process per way (its imports included), alternated: ``pyplot``
(``postprocess.plots.plot_midpoint_deflection`` as it is) and ``figure`` (the same plot drawn
on a ``matplotlib.figure.Figure`` with the Agg canvas, without importing ``pyplot``:
:data:`LEAN_PLOT`, the prototype of that change).

``--paraview``: the lean frames and their PVD opened with ParaView's own readers (``pvpython``,
when installed): the arrays, the field data and the time values it reports.

``--rows``: what an output costs beyond the steps, in layers, on one solver in this process
(``--repeats`` rounds, medians): ``steps`` (the run's steps alone, Ym from their dense output:
``fem.midpoint``), ``states`` (the solver's RodState at every output), ``rows`` (and each
output's sanity check and time-series row: ``solve_columns``), ``files`` (and the run's files
and summary: ``run_scene`` with the error estimate off). Run by path with ``PYTHONPATH`` set to
another source tree, the script times that tree's code.
"""

from __future__ import annotations

import argparse
import io
import math
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from postprocess.background import Inline, WriterThread
from postprocess.vtu import PVDWriter, read_pvd

WAYS = {
    "vtk": {"engine": "vtk"},
    "lean": {},
    "lean+cadence": {"collection_every": None},
    "lean+cadence+thread": {"collection_every": None, "thread": True},
}
"""The ways of writing the frames (``collection_every`` None: the ``--cadence``)."""


def frame_states(scene_name: str) -> tuple[object, list, list]:
    """(scene, [(row, state)] at the frame times, checkpoints) of one solve, no files."""
    from runs.run import make_solver, output_schedule
    from runs.run.outputs import output_row
    from runs.scene import load_scene, resolve_scene_path
    from runs.scene.choice import initial_choice

    scene = load_scene(resolve_scene_path(scene_name), ["discretization.error_estimate=false"])
    scene = initial_choice(scene, "fe")
    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    t_out, is_frame = output_schedule(scene)
    solver = make_solver(scene, "fe")
    frames, cks = [], []
    for k, T, state in solver.solve(t_out / g.t_star):
        if is_frame[k]:
            frames.append((output_row(g, prog, L, R, float(t_out[k]), T, state), state))
            if k < t_out.size - 1:
                cks.append(solver.checkpoint())
    return scene, frames, cks


def write_frames(scene, frames, directory: Path, way: dict, cadence: float) -> float:
    """Write every frame the way ``way`` says; the caller's wall time [s]."""
    problem = scene.rod_problem()
    L, R = scene.geometry.length, scene.geometry.radius
    opts = {k: v for k, v in way.items() if k != "thread"}
    if "collection_every" in opts:
        opts["collection_every"] = cadence
    t0 = time.perf_counter()
    bg = WriterThread() if way.get("thread") else Inline()
    w = PVDWriter(directory, L, R, scene.groups().EI, background=bg, **opts)
    for row, st in frames:
        w.write(
            row["t"],
            st.S,
            st.X,
            st.Y,
            st.theta,
            st.NX,
            st.NY,
            st.kappa,
            problem.stiffness(st.S),
            problem.kappa0(st.S),
            width=scene.geometry.width,
            thickness=scene.thickness_at(L * st.S),
            omega=row["Omega"],
            domega=row["dOmega"],
            phi=row["phi"],
        )
    w.close()
    bg.close()
    return time.perf_counter() - t0


def frames_study(scene, frames, repeats: int, cadence: float, work: Path) -> dict:
    """{way: [wall per frame [s]]}, the ways alternated (module docstring)."""
    res: dict[str, list] = {w: [] for w in WAYS}
    for r in range(repeats):
        for name, way in WAYS.items():
            d = work / f"frames-{name}-{r}"
            d.mkdir(parents=True)
            res[name].append(write_frames(scene, frames, d, way, cadence) / len(frames))
            assert len(read_pvd(d)) == len(frames)
            shutil.rmtree(d)
    return res


def checkpoint_study(cks: list, repeats: int, work: Path) -> dict:
    """Per checkpoint [s]: the whole write and its parts (module docstring), medians."""
    from runs.run.checkpoint import RunCheckpoint, arrays_digest, write_checkpoint

    path = work / "checkpoint.npz"
    meta = RunCheckpoint(k=1, t=0.1, scene_sha256="0" * 64, solver="fe", wall_time=1.0)
    parts: dict[str, list] = {"write": [], "digest": [], "savez": [], "atomic": []}
    for _ in range(repeats):
        for ck in cks:
            t0 = time.perf_counter()
            write_checkpoint(path, ck, meta)
            parts["write"].append(time.perf_counter() - t0)
            arrays = {f"solver.{k}": np.asarray(v) for k, v in ck.items()}
            t0 = time.perf_counter()
            arrays_digest(arrays)
            parts["digest"].append(time.perf_counter() - t0)
            buf = io.BytesIO()
            t0 = time.perf_counter()
            np.savez(buf, **arrays)
            parts["savez"].append(time.perf_counter() - t0)
            from postprocess.io import atomic_write_bytes

            data = buf.getvalue()
            t0 = time.perf_counter()
            atomic_write_bytes(path, data)
            parts["atomic"].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in parts.items()}


def runs_study(scene_name: str, repeats: int, work: Path) -> dict:
    """{variant: [(wall [s], CPU [s], checkpoints written)]} of whole runs (module docstring).

    The CPU time (``time.process_time``) is what a loaded machine does not blur.
    """
    import runs.run.loop as loop
    import runs.run.outputs as outputs
    from runs.run import run_scene
    from runs.scene import load_scene, resolve_scene_path

    base = ["discretization.error_estimate=false"]
    variants = {
        "timeseries": ([*base, "output.fields=['timeseries']"], outputs.COLLECTION_INTERVAL),
        "every_frame": ([*base, "output.checkpoint_interval=0"], 0.0),
        "defaults": (base, outputs.COLLECTION_INTERVAL),
    }
    res: dict[str, list] = {v: [] for v in variants}
    path = resolve_scene_path(scene_name)
    run_scene(load_scene(path, variants["timeseries"][0]), quiet=True)  # (imports, JIT)
    count = [0]
    write = loop.write_checkpoint

    def counted(*a):
        count[0] += 1
        write(*a)

    keep = outputs.COLLECTION_INTERVAL
    loop.write_checkpoint = counted
    try:
        for r in range(repeats):
            for name, (sets, pvd_every) in variants.items():
                scene, count[0] = load_scene(path, sets), 0
                outputs.COLLECTION_INTERVAL = pvd_every
                t0, c0 = time.perf_counter(), time.process_time()
                res_ = run_scene(scene, out_dir=work / f"{name}-{r}", quiet=True)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                if name != "timeseries":  # (every frame listed, each a readable file)
                    frames = read_pvd(work / f"{name}-{r}")
                    assert len(frames) == res_.columns["t"][::10].size, len(frames)
                    assert all(p.exists() for _, p in frames)
                res[name].append((wall, cpu, count[0]))
    finally:
        loop.write_checkpoint, outputs.COLLECTION_INTERVAL = write, keep
    return res


LEAN_PLOT = """
import time
t0 = time.perf_counter()
import numpy as np
from matplotlib.figure import Figure
from matplotlib.backends.backend_agg import FigureCanvasAgg
from postprocess.metrics import ONSET_THRESHOLD
t1 = time.perf_counter()
cols = dict(np.load(PATH))
fig = Figure(figsize=(9, 3.4), constrained_layout=True)
FigureCanvasAgg(fig)
a, b = fig.subplots(1, 2)
a.plot(cols["Omega"], cols["Ym"], lw=1.2)
a.set_xlabel(r"$\\Omega$ [rad/s]")
a.set_ylabel(r"$Y_\\mathrm{m} = y(L/2)/L$")
b.plot(cols["t"], cols["Ym"], lw=1.2)
b.set_xlabel("t [s]")
for ax in (a, b):
    ax.axhline(ONSET_THRESHOLD, color="0.6", lw=0.6, ls=":")
    ax.axhline(-ONSET_THRESHOLD, color="0.6", lw=0.6, ls=":")
    ax.grid(alpha=0.3)
fig.suptitle("title")
fig.savefig(OUT, dpi=120)
print(t1 - t0, time.perf_counter() - t1)
"""
PYPLOT = """
import time
t0 = time.perf_counter()
import numpy as np
from postprocess.plots import plot_midpoint_deflection
t1 = time.perf_counter()
cols = dict(np.load(PATH))
plot_midpoint_deflection(cols, OUT, "title", {})
print(t1 - t0, time.perf_counter() - t1)
"""


def plots_study(repeats: int, work: Path) -> dict:
    """{way: [(import [s], drawing [s])]}: Ym.png in fresh processes (module docstring)."""
    import sys

    t = np.linspace(0.0, 5.2, 2601)
    cols = {"t": t, "Omega": 5.0 + 2.0 * t, "Ym": 0.3 * np.tanh(t - 3.0)}
    path = work / "cols.npz"
    np.savez(path, **cols)
    res: dict[str, list] = {"pyplot": [], "figure": []}
    for _ in range(repeats):
        for name, code in (("pyplot", PYPLOT), ("figure", LEAN_PLOT)):
            src = code.replace("PATH", repr(str(path))).replace("OUT", repr(str(work / "y.png")))
            p = subprocess.run(
                [sys.executable, "-c", src], capture_output=True, text=True, check=True
            )
            res[name].append(tuple(float(x) for x in p.stdout.split()))
    return res


PARAVIEW_CHECK = """
import sys
from paraview.simple import PVDReader, servermanager
from vtkmodules.numpy_interface import dataset_adapter as dsa
r = PVDReader(FileName=sys.argv[1])
times = list(r.TimestepValues)
r.UpdatePipeline(times[-1])
d = dsa.WrapDataObject(servermanager.Fetch(r))
print(len(times), times[-1], d.GetNumberOfPoints(), d.GetNumberOfCells(),
      ",".join(d.PointData.keys()), ",".join(d.FieldData.keys()),
      float(d.FieldData["TimeValue"][0]))
"""


def paraview_check(scene, frames, work: Path) -> str | None:
    """What ParaView's PVD reader sees in the lean frames (None without ``pvpython``)."""
    exe = shutil.which("pvpython")
    if exe is None:
        return None
    d = work / "paraview"
    d.mkdir()
    write_frames(scene, frames, d, {}, 0.0)
    p = subprocess.run(
        [exe, "-c", PARAVIEW_CHECK, str(d / "rod.pvd")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    return (p.stdout.strip().splitlines() or [p.stderr.strip()[-500:]])[-1]


def rows_study(scene_name: str, repeats: int, work: Path) -> dict[str, float]:
    """Median wall [s] of each layer of ``--rows`` (module docstring), alternated."""
    from fem.midpoint import midpoint_deflections
    from runs.run import make_solver, output_schedule, run_scene, solve_columns
    from runs.scene import load_scene, resolve_scene_path
    from runs.scene.choice import initial_choice

    base = load_scene(resolve_scene_path(scene_name), ["discretization.error_estimate=false"])
    sc = initial_choice(base, "fe")
    solver = make_solver(sc, "fe")
    g, d = sc.groups(), sc.discretization
    T = output_schedule(sc)[0] / g.t_star
    layers = {
        "steps": lambda i: midpoint_deflections(solver, T, d.time_step / g.t_star),
        "states": lambda i: sum(1 for _ in solver.solve(T)),
        "rows": lambda i: solve_columns(sc, "fe", solver_factory=lambda *a: solver),
        "files": lambda i: run_scene(
            base, "fe", work / f"rows{i}", quiet=True, solver_factory=lambda *a: solver
        ),
    }
    walls: dict[str, list[float]] = {k: [] for k in layers}
    for i in range(repeats + 1):  # (the first round warms up)
        for name, run in layers.items():
            t0 = time.perf_counter()
            run(i)
            if i:
                walls[name].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in walls.items()}


def _print_rows(scene_name: str, repeats: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="gyrorod-output-rows-") as tmp:
        layers = rows_study(scene_name, repeats, Path(tmp))
    for name, w in layers.items():
        print(f"  {name:7s} {w:.3f} s (median of {repeats})")
    return layers


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cadence", type=float, default=2.0, help="wall seconds between rewrites")
    ap.add_argument("--runs", action="store_true", help="also whole runs in this process")
    ap.add_argument("--paraview", action="store_true", help="open the frames with pvpython")
    ap.add_argument("--plots", action="store_true", help="Ym.png: pyplot against Figure")
    ap.add_argument("--rows", action="store_true", help="only the layers of an output's cost")
    return ap


def main(argv=None):
    """Run the study (module docstring)."""
    args = _parser().parse_args(argv)
    import os

    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores)")
    if args.rows:
        return _print_rows(args.scene, args.repeats)
    scene, frames, cks = frame_states(args.scene)
    with tempfile.TemporaryDirectory(prefix="gyrorod-output-cost-") as tmp:
        work = Path(tmp)
        res = frames_study(scene, frames, args.repeats, args.cadence, work)
        base = statistics.median(res["vtk"])
        print(f"frames: {len(frames)} of {frames[0][1].S.size} nodes; per frame [ms], median:")
        for name, v in res.items():
            m = statistics.median(v)
            print(
                f"  {name:22s} {1e3 * m:8.3f} ms  ({m * len(frames):6.3f} s for the run's frames, "
                f"{base / m:5.1f}x faster than vtk)"
            )
        ck = checkpoint_study(cks, args.repeats, work)
        walls = [1.0, 5.0, 60.0]
        print(
            f"checkpoint: {1e3 * ck['write']:.3f} ms each (digest {1e3 * ck['digest']:.3f}, savez "
            f"{1e3 * ck['savez']:.3f}, atomic write over the last {1e3 * ck['atomic']:.3f} ms); "
            f"{len(cks)} at every frame = {len(cks) * ck['write']:.3f} s; at a {args.cadence:g} s "
            "cadence, for a run of "
            + ", ".join(f"{w:g} s: {math.ceil(w / args.cadence)}" for w in walls)
        )
        if args.plots:
            pr = plots_study(args.repeats, work)
            for name, v in pr.items():
                imp = statistics.median(x for x, _ in v)
                draw = statistics.median(x for _, x in v)
                print(f"Ym.png by {name:6s}: import {imp:.3f} s, drawing {draw:.3f} s (medians)")
        if args.paraview:
            print(f"ParaView's PVD reader: {paraview_check(scene, frames, work)}")
        if args.runs:
            rr = runs_study(args.scene, args.repeats, work)
            w_ts = statistics.median(w for w, _, _ in rr["timeseries"])
            c_ts = statistics.median(c for _, c, _ in rr["timeseries"])
            print(
                "whole runs (error estimate off), medians [s]: wall, CPU, and the outputs' "
                "share over the timeseries-only run"
            )
            for name, v in rr.items():
                w = statistics.median(x for x, _, _ in v)
                c = statistics.median(x for _, x, _ in v)
                ck_ = f"  ({v[0][2]} checkpoints)"
                print(
                    f"  {name:12s} wall {w:7.3f} (+{w - w_ts:6.3f})  "
                    f"CPU {c:7.3f} (+{c - c_ts:6.3f}){ck_}"
                )
    return res


if __name__ == "__main__":
    main()
