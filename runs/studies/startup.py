"""Where a ``gyrorod run`` spends its wall time, phase by phase, and the whole process's wall.

    python -m runs.studies.startup [--scene cantilever_straight] [--repeats 3]
                                   [--variant defaults --variant radau5 ...] [--processes]
                                   [--same-process] [--baseline DIR] [--out results/startup]

Phases (default): every variant runs as ``gyrorod run SCENE --quiet`` in a fresh child
process (the variants alternated, ``--repeats`` rounds), the child's time charged to the
innermost phase active at each moment (so the phases add up to the child's wall):

- ``import``: every module import (``importlib``'s ``_find_and_load``), whoever triggers it;
- ``scene``: reading the scene, its limits and checks, the first discretization choice;
- ``rundir``: the locked staging directory (``RunDirectory``: lock, fresh, promote);
- ``setup``: ``FESolver`` / ``MoLSolver`` construction less what is below (mesh, spaces,
  the UFL forms of the stepper);
- ``problem``: DOLFINx's ``NonlinearProblem`` (forms, matrix, SNES) less the JIT;
- ``jit_signature``, ``jit_load``, ``jit``: FFCx's form signature (the hash of the UFL
  expression), the cache lookup and load of the compiled module, the rest of the JIT call
  (FFCx's own pre-processing; a compilation when the cache misses);
- ``start``: the rest state and the consistent start (solves before the first step);
- ``steps``: the time loop (the solver's generator between outputs);
- ``out_timeseries``, ``out_centreline``, ``out_vtu``, ``out_checkpoint``, ``out_paraview``:
  each output kind (the checkpoint: the solver's state and the atomic ``.npz``);
- ``summary``: the metrics (onset, C*), ``plots``: Ym.png, ``write_summary``: summary.json;
- ``estimate:...``: the same phases inside the error estimate's companion runs;
- ``other``: the rest (the CLI, the runner's rows and checks).

``--processes``: the wall of each variant as a whole process (``/usr/bin/time``'s measure:
spawn to exit) and its CPU time (user + system, ``getrusage`` of the children: what a loaded
machine blurs least), alternated, median and min over ``--repeats``, with the 1-minute load
average. ``--same-process``: the scene run ``--repeats`` times in one process (``run_scene``):
what a second run in the same process saves today (imports, JIT, forms) is the first run's
wall minus the later ones'.

``--prototype`` also runs every variant with this issue's pieces wired in by patching the
runner (:func:`prototype`: lean frames on a writer thread, the PVD and checkpoints every
:data:`CADENCE` s, the estimate's companions lean), in the columns ``<variant>+proto``.

``--baseline DIR`` also times the code of another source tree (e.g. ``git archive main | tar
-x -C DIR``), alternated with this checkout's, in the columns ``<variant>@base``.

Variants (the issue's ladder): ``defaults`` (the shipped scene), ``timeseries``
(``output.fields = ['timeseries']``), ``no_estimate`` (and ``error_estimate = false``),
``radau5`` (and ``integrator = 'radau5'``).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

VARIANTS = {
    "defaults": [],
    "timeseries": ["output.fields=['timeseries']"],
    "no_estimate": ["output.fields=['timeseries']", "discretization.error_estimate=false"],
    "radau5": [
        "output.fields=['timeseries']",
        "discretization.error_estimate=false",
        "discretization.integrator='radau5'",
    ],
    "radau5_defaults": ["discretization.integrator='radau5'"],
}
"""The issue's ladder of variants of the shipped scene: overrides (``--set``) of each
(``radau5_defaults``: the shipped defaults, outputs and estimate, with radau5: the default
path once accuracy on demand picks the integrator)."""

ROOT = Path(__file__).resolve().parents[2]


def gyrorod_exe() -> str:
    """The ``gyrorod`` console script beside the running interpreter."""
    exe = Path(sys.executable).with_name("gyrorod")
    return str(exe) if exe.exists() else "gyrorod"


def run_args(scene: str, sets: list[str], out: Path) -> list[str]:
    """The ``gyrorod run`` arguments of a variant."""
    args = ["run", scene, "--quiet", "--overwrite", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    return args


def load_average() -> float:
    """The 1-minute load average (other jobs on the machine)."""
    return os.getloadavg()[0]


# --- the phase clock (in the child) -------------------------------------------------------------


class PhaseClock:
    """Charges wall time to the innermost active phase (exclusive times, adding up to the wall).

    A phase inside ``estimate`` is charged as ``estimate:<phase>``.
    """

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.stack: list[str] = []
        self.acc: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.t = clock()
        self.t0 = self.t

    def _key(self) -> str:
        if not self.stack:
            return "other"
        name = self.stack[-1]
        if name != "estimate" and "estimate" in self.stack:
            return "estimate:" + name
        return name

    def _switch(self) -> None:
        now = self.clock()
        self.acc[self._key()] += now - self.t
        self.t = now

    def push(self, name: str) -> None:
        self._switch()
        self.stack.append(name)
        self.calls[self._key()] += 1

    def pop(self) -> None:
        self._switch()
        self.stack.pop()

    def totals(self) -> dict[str, float]:
        self._switch()
        out = dict(self.acc)
        out["total"] = self.clock() - self.t0
        return out


CLOCK = PhaseClock()


def _wrap(owner, attr: str, name: str) -> None:
    f = getattr(owner, attr)

    @functools.wraps(f)
    def timed(*a, **k):
        CLOCK.push(name)
        try:
            return f(*a, **k)
        finally:
            CLOCK.pop()

    setattr(owner, attr, timed)


def _wrap_generator(owner, attr: str, name: str) -> None:
    f = getattr(owner, attr)

    @functools.wraps(f)
    def timed(*a, **k):
        it = f(*a, **k)
        try:
            while True:
                CLOCK.push(name)
                try:
                    item = next(it)
                except StopIteration:
                    return
                finally:
                    CLOCK.pop()
                yield item
        finally:
            it.close()

    setattr(owner, attr, timed)


PHASES = {
    "runs.scene": [("load_scene", "scene")],
    "runs.runner": [
        ("check_solver_limits", "scene"),
        ("check_disk", "scene"),
        ("initial_choice", "scene"),
        ("check_command_line_options", "scene"),
        ("_write_checkpoint", "out_checkpoint"),
        ("_finish_summary", "summary"),
        ("write_summary", "write_summary"),
        ("companion_step", "estimate"),
    ],
    "runs.rundir": [
        ("RunDirectory.__enter__", "rundir"),
        ("RunDirectory.__exit__", "rundir"),
        ("RunDirectory.fresh", "rundir"),
        ("RunDirectory.promote", "rundir"),
    ],
    "fem.fe": [
        ("FESolver.__init__", "setup"),
        ("FESolver.rest_state", "start"),
        ("FESolver._consistent_start", "start"),
        ("FESolver.checkpoint", "out_checkpoint"),
        ("FESolver.solve", "steps"),
    ],
    "fem.mol": [("MoLSolver.__init__", "setup"), ("MoLSolver.solve", "steps")],
    "dolfinx.fem.petsc": [("NonlinearProblem.__init__", "problem")],
    "dolfinx.jit": [("ffcx_jit", "jit")],
    "ffcx.naming": [("compute_signature", "jit_signature")],
    "ffcx.codegeneration.jit": [("get_cached_module", "jit_load")],
    "postprocess.io": [
        ("TimeseriesWriter.__init__", "out_timeseries"),
        ("TimeseriesWriter.write", "out_timeseries"),
        ("CentrelineWriter.__init__", "out_centreline"),
        ("CentrelineWriter.write", "out_centreline"),
        ("CentrelineWriter.close", "out_centreline"),
    ],
    "postprocess.vtu": [("PVDWriter.__init__", "out_vtu"), ("PVDWriter.write", "out_vtu")],
    "postprocess.paraview": [("write_paraview_script", "out_paraview")],
    "postprocess.plots": [("plot_midpoint_deflection", "plots")],
}
"""{module: [(attribute, phase)]}: wrapped when the module is first imported (so the study
imports nothing the run would not); ``solve`` methods are generators (timed between yields)."""

GENERATORS = {"FESolver.solve", "MoLSolver.solve"}


def _instrument(module) -> None:
    for path, phase in PHASES.pop(module.__name__, ()):
        owner = module
        *parents, attr = path.split(".")
        for p in parents:
            owner = getattr(owner, p)
        (_wrap_generator if path in GENERATORS else _wrap)(owner, attr, phase)


def instrument() -> None:
    """Charge every import to ``import`` and wrap the run's phases as their modules load.

    CPython looks ``importlib._bootstrap._find_and_load`` up at every import, so wrapping it
    sees every module loaded from here on.
    """
    import importlib._bootstrap as bs

    find_and_load = bs._find_and_load

    def timed(name, *a, **k):
        CLOCK.push("import")
        try:
            module = find_and_load(name, *a, **k)
        finally:
            CLOCK.pop()
        if name in PHASES:
            _instrument(module)
        return module

    bs._find_and_load = timed
    for name in list(PHASES):
        if name in sys.modules:
            _instrument(sys.modules[name])


PROTOTYPE_ENV = "GYROROD_STUDY_PROTOTYPE"
"""Set in a child's environment: run with the proposed wiring patched in (:func:`prototype`)."""

CADENCE = 2.0
"""The prototype's PVD and checkpoint cadence [s of wall]."""


@contextlib.contextmanager
def prototype():
    """The run with this issue's pieces wired in by patching (the wiring helper's target).

    Frames on a writer thread, the PVD and the checkpoints at :data:`CADENCE`
    (``runs.studies.output_cost.prototype_outputs``), the estimate's companions lean
    (``runs.studies.cheap_estimate.prototype_estimate``).
    """
    from runs.studies.cheap_estimate import prototype_estimate
    from runs.studies.output_cost import prototype_outputs

    with prototype_outputs(CADENCE), prototype_estimate():
        yield


def child(scene: str, sets: list[str], out: Path, clock: str = "wall") -> dict:
    """One instrumented ``gyrorod run`` in this process: {phase: seconds, "total", "calls"}."""
    if clock == "cpu":
        CLOCK.__init__(time.process_time)
    instrument()
    import runs.cli

    with contextlib.ExitStack() as stack:
        if os.environ.get(PROTOTYPE_ENV):
            stack.enter_context(prototype())
            import runs.runner as rr  # (the patched functions, timed again)

            _wrap(rr, "companion_step", "estimate")
            _wrap(rr, "_write_checkpoint", "out_checkpoint")
        code = runs.cli.main(run_args(scene, sets, out))
    totals = CLOCK.totals()
    return {"phases": totals, "calls": dict(CLOCK.calls), "exit": code}


# --- the parent ---------------------------------------------------------------------------------


def _env(source: Path | None) -> tuple[dict, Path]:
    """(environment, working directory) of a child running the code of ``source``.

    None: this checkout; ``"prototype"``: this checkout with :func:`prototype`. A directory
    (e.g. ``git archive <commit> | tar -x -C DIR``): its packages come first on the path,
    ahead of the editable install's.
    """
    env = dict(os.environ)
    env.pop(PROTOTYPE_ENV, None)
    if source is None:
        return env, ROOT
    if source == "prototype":
        env[PROTOTYPE_ENV] = "1"
        return env, ROOT
    env["PYTHONPATH"] = os.pathsep.join([str(source), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env, Path(source)


def _child_cmd(scene: str, variant: str, out: Path, clock: str = "wall") -> list[str]:
    # (run by path, so that a baseline source tree without this study can be timed)
    argv = [__file__, "--child", variant, "--scene", scene, "--out", str(out), "--clock", clock]
    code = (
        "import runpy, sys; sys.argv = " + repr(argv) + "; "
        "runpy.run_path(sys.argv[0], run_name='__main__')"
    )
    return [sys.executable, "-c", code]


def _labels(variants: list[str], sources: dict) -> list[tuple[str, str, Path | None]]:
    return [(f"{v}{lab}", v, src) for v in variants for lab, src in sources.items()]


def phases(
    scene: str, variants: list[str], repeats: int, work: Path, sources: dict, clock: str = "wall"
) -> dict:
    """{label: [child results]} of ``repeats`` alternated rounds (module docstring)."""
    labels = _labels(variants, sources)
    res: dict[str, list] = {lab: [] for lab, _, _ in labels}
    for _ in range(repeats):
        for lab, v, src in labels:
            env, cwd = _env(src)
            load = load_average()
            t0 = time.perf_counter()
            p = subprocess.run(
                _child_cmd(scene, v, work / lab, clock),
                capture_output=True,
                text=True,
                cwd=cwd,
                env=env,
                check=False,
            )
            wall = time.perf_counter() - t0
            if p.returncode != 0:
                raise RuntimeError(f"{lab}: child failed:\n{p.stderr[-2000:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            r.update(process_wall=wall, load=load)
            res[lab].append(r)
    return res


LAUNCH = """
import sys
import runs.cli
from runs.studies.startup import prototype
with prototype():
    sys.exit(runs.cli.main(sys.argv[1:]))
"""
"""``gyrorod`` with :func:`prototype` (a whole process, nothing timed inside)."""


def _children_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def processes(scene: str, variants: list[str], repeats: int, work: Path, sources: dict) -> dict:
    """{label: [(process wall [s], load, process CPU [s])]}: whole processes, alternated."""
    exe = gyrorod_exe()
    labels = _labels(variants, sources)
    res: dict[str, list] = {lab: [] for lab, _, _ in labels}
    for _ in range(repeats):
        for lab, v, src in labels:
            env, cwd = _env(src)
            load = load_average()
            cmd = [exe, *run_args(scene, VARIANTS[v], work / lab)]
            if src == "prototype":
                cmd = [sys.executable, "-c", LAUNCH, *cmd[1:]]
            c0, t0 = _children_cpu(), time.perf_counter()
            subprocess.run(cmd, check=True, cwd=cwd, env=env, stdout=subprocess.DEVNULL)
            res[lab].append((time.perf_counter() - t0, load, _children_cpu() - c0))
    return res


def same_process(scene: str, repeats: int, work: Path, sets: list[str]) -> list[dict]:
    """The scene run ``repeats`` times in this process: CPU and wall of each.

    The first includes the imports of the runner and the scene model (later imports fall in
    the runs themselves).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    from runs.runner import run_scene
    from runs.scene import load_scene, resolve_scene_path

    t_import, c_import = time.perf_counter() - t0, time.process_time() - c0
    out = []
    for i in range(repeats):
        t1, c1 = time.perf_counter(), time.process_time()
        sc = load_scene(resolve_scene_path(scene), sets)
        res = run_scene(sc, out_dir=work / f"same{i}", quiet=True, overwrite=True)
        s = res.summary
        out.append(
            {
                "run": i + 1,
                "cpu": time.process_time() - c1 + (c_import if i == 0 else 0.0),
                "wall": time.perf_counter() - t1 + (t_import if i == 0 else 0.0),
                "solver_wall": s["wall_time"],
                "setup_time": s["solver_stats"].get("setup_time"),
                "estimate": (s.get("estimate") or {}).get("wall_time"),
            }
        )
    return out


ORDER = [
    "import",
    "scene",
    "rundir",
    "setup",
    "problem",
    "jit_signature",
    "jit_load",
    "jit",
    "start",
    "steps",
    "out_timeseries",
    "out_centreline",
    "out_vtu",
    "out_paraview",
    "out_checkpoint",
    "summary",
    "plots",
    "write_summary",
    "other",
]


def _table(res: dict) -> list[dict]:
    keys = set()
    for rs in res.values():
        for r in rs:
            keys |= set(r["phases"])
    est = sorted(k for k in keys if k.startswith("estimate"))
    names = [k for k in ORDER if k in keys] + est + ["total", "process_wall"]
    rows = []
    for name in names:
        row = {"phase": name}
        for v, rs in res.items():
            vals = [
                r["process_wall"] if name == "process_wall" else r["phases"].get(name, 0.0)
                for r in rs
            ]
            row[v] = statistics.median(vals)
        rows.append(row)
    return rows


def main(argv=None):
    """Run the study (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--variant", action="append", choices=sorted(VARIANTS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--processes", action="store_true", help="whole-process walls only")
    ap.add_argument("--same-process", action="store_true", help="repeated runs in one process")
    ap.add_argument("--set", action="append", default=[], help="extra overrides (--same-process)")
    ap.add_argument("--out", default=None, help="work directory (default: a temporary one)")
    ap.add_argument(
        "--baseline",
        type=Path,
        help="also time the code of this source tree (e.g. git archive main | tar -x -C DIR), "
        "alternated with this checkout's; its rows are labelled @base",
    )
    ap.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="phases in wall time (default) or in the child's CPU time (what a loaded "
        "machine blurs less)",
    )
    ap.add_argument(
        "--prototype",
        action="store_true",
        help="also run each variant with the proposed wiring patched in (columns +proto)",
    )
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        r = child(args.scene, VARIANTS[args.child], Path(args.out), args.clock)
        print(json.dumps(r))
        return r
    variants = args.variant or list(VARIANTS)
    sources = {"": None}
    if args.baseline is not None:
        sources = {"@base": args.baseline.resolve(), "": None}
    if args.prototype:
        sources["+proto"] = "prototype"
    with tempfile.TemporaryDirectory(prefix="gyrorod-startup-") as tmp:
        work = Path(args.out) if args.out else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        print(f"load average at start: {load_average():.2f} (2 cores)")
        if args.same_process:
            rows = same_process(args.scene, args.repeats, work, args.set)
            for r in rows:
                print(
                    f"run {r['run']}: CPU {r['cpu']:.3f} s, wall {r['wall']:.3f} s (solver "
                    f"{r['solver_wall']:.3f} s, "
                    f"set-up {r['setup_time']:.3f} s, estimate {r['estimate'] or 0:.3f} s)"
                )
            return rows
        if args.processes:
            res = processes(args.scene, variants, args.repeats, work, sources)
            print(
                f"{'variant':22s} {'wall med':>9s} {'wall min':>9s} {'CPU med':>8s} "
                f"{'CPU min':>8s}  load"
            )
            for v, rs in res.items():
                walls = [w for w, _, _ in rs]
                cpus = [c for _, _, c in rs]
                loads = " ".join(f"{x:.1f}" for _, x, _ in rs)
                print(
                    f"{v:22s} {statistics.median(walls):9.3f} {min(walls):9.3f} "
                    f"{statistics.median(cpus):8.3f} {min(cpus):8.3f}  {loads}"
                )
            return res
        res = phases(args.scene, variants, args.repeats, work, sources, args.clock)
        rows = _table(res)
        print(
            f"median of {args.repeats} alternated rounds [s]; loads "
            + ", ".join(f"{v} " + "/".join(f"{r['load']:.1f}" for r in rs) for v, rs in res.items())
        )
        labels = list(res)
        print(f"{'phase':24s}" + "".join(f"{v:>17s}" for v in labels))
        for row in rows:
            print(f"{row['phase']:24s}" + "".join(f"{row[v]:17.3f}" for v in labels))
        calls = res[labels[0]][0]["calls"]
        jits = {k: v for k, v in calls.items() if "jit" in k or k.endswith("problem")}
        print(f"calls ({labels[0]}): " + ", ".join(f"{k} {v}" for k, v in sorted(jits.items())))
        return rows


if __name__ == "__main__":
    main()
