"""Where a ``gyrorod run`` spends its time, phase by phase, and the whole process's wall and CPU.

    python -m runs.studies.startup [--scene cantilever_straight] [--repeats 3]
                                   [--variant defaults --variant ga_old ...] [--processes]
                                   [--same-process] [--baseline DIR] [--clock wall|cpu]

Phases (default): every variant runs as ``gyrorod run SCENE --quiet`` in a fresh child process
(the variants alternated, ``--repeats`` rounds), the child's time charged to the innermost
phase active at each moment (so the phases add up to the child's total):

- ``import``: every module import (``importlib``'s ``_find_and_load``), whoever triggers it;
- ``scene``: reading the scene, its limits and checks, the first discretization choice;
- ``rundir``: the locked staging directory (``RunDirectory``: lock, fresh, promote);
- ``setup``: ``FESolver`` / ``MoLSolver`` construction less what is below;
- ``problem``: DOLFINx's ``NonlinearProblem`` (forms, matrix, SNES) less the JIT;
- ``jit_signature``, ``jit_load``, ``jit``: FFCx's form signature, the cache lookup and load
  of the compiled module, the rest of the JIT call (a compilation when the cache misses);
- ``start``: the rest state and the consistent start (solves before the first step);
- ``steps``: the time loop (the solver's generator between outputs);
- ``out_timeseries``, ``out_centreline``, ``out_vtu``, ``out_checkpoint``, ``out_paraview``:
  each output kind (the checkpoint: the solver's state and the atomic ``.npz``);
- ``summary``: the headline numbers (onset, C*), ``plots``: Ym.png, ``write_summary``;
- ``estimate:...``: the same phases inside the error estimate's companions (``estimate``
  itself: the rest of it, e.g. Ym at the outputs);
- ``other``: the rest (the CLI, the rows and checks of the run).

``--processes``: each variant as a whole process (``/usr/bin/time``'s measure: spawn to exit)
and its CPU time (user + system of the child, ``getrusage``: what a loaded machine blurs
least), alternated, median and min over ``--repeats``, with the 1-minute load average; and
``python -c "import fem.petsc_init, dolfinx, fem.fe, runs.cli"`` (``import``), the issue's
yardstick of "the import alone". ``--same-process``: the scene run ``--repeats`` times in one
process (``run_scene``): what a second run in one process (a sweep's worker) no longer pays.

``--baseline DIR`` also times the code of another source tree (e.g. ``git archive main | tar
-x -C DIR``), alternated with this checkout's, in the columns ``<variant>@base``.

Variants (:data:`VARIANTS`): ``defaults`` (the shipped scene as it is), ``timeseries``
(``output.fields = ['timeseries']``), ``no_estimate`` (and ``error_estimate = false``),
``ga_old`` (the defaults before the cost model picked the integrator: generalized-alpha, the
plot, a checkpoint at every frame), ``ga`` (generalized-alpha, today's outputs).
"""

from __future__ import annotations

import argparse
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

OLD_FIELDS = "output.fields=['timeseries', 'centreline', 'plots', 'vtu', 'checkpoint']"
VARIANTS = {
    "defaults": [],
    "timeseries": ["output.fields=['timeseries']"],
    "no_estimate": ["output.fields=['timeseries']", "discretization.error_estimate=false"],
    "ga_old": [
        "discretization.integrator='generalized-alpha'",
        OLD_FIELDS,
        "output.checkpoint_interval=0",
    ],
    "ga": ["discretization.integrator='generalized-alpha'"],
}
"""Overrides (``--set``) of each variant of the shipped scene (module docstring)."""

BASE_VARIANTS = {"ga_old": []}
"""A variant's overrides in a ``--baseline`` tree that has not the keys above (there the old
defaults are its defaults)."""

ROOT = Path(__file__).resolve().parents[2]
IMPORT = "import fem.petsc_init, dolfinx, fem.fe, runs.cli"


def gyrorod_exe() -> str:
    """The ``gyrorod`` console script beside the running interpreter."""
    exe = Path(sys.executable).with_name("gyrorod")
    return str(exe) if exe.exists() else "gyrorod"


def run_args(scene: str, sets: list[str], out: Path) -> list[str]:
    """The ``gyrorod run`` arguments of a variant."""
    args = ["run", scene, "--quiet", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    return args


def load_average() -> float:
    """The 1-minute load average (other jobs on the machine)."""
    return os.getloadavg()[0]


def variant_sets(variant: str, source) -> list[str]:
    """The overrides of a variant for this checkout (None) or a baseline tree."""
    if source is not None and variant in BASE_VARIANTS:
        return BASE_VARIANTS[variant]
    return VARIANTS[variant]


# --- the phase clock (in the child) -------------------------------------------------------------


class PhaseClock:
    """Charges time to the innermost active phase (exclusive times, adding up to the total).

    A phase inside ``estimate`` is charged as ``estimate:<phase>``.
    """

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.stack: list[str] = []
        self.acc: dict[str, float] = defaultdict(float)
        self.t = self.t0 = clock()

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
        """Enter a phase."""
        self._switch()
        self.stack.append(name)

    def pop(self) -> None:
        """Leave the innermost phase."""
        self._switch()
        self.stack.pop()

    def totals(self) -> dict[str, float]:
        """{phase: seconds} and the total."""
        self._switch()
        return {**self.acc, "total": self.clock() - self.t0}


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
    "runs.cli.run": [("load_scene", "scene")],
    "runs.run.runner": [
        ("check_solver_limits", "scene"),
        ("check_disk", "scene"),
        ("initial_choice", "scene"),
        ("check_command_line_options", "scene"),
    ],
    "runs.run.loop": [
        ("write_checkpoint", "out_checkpoint"),
        ("headline", "summary"),
        ("write_summary", "write_summary"),
        ("companion_step", "estimate"),
    ],
    "runs.run.rundir": [
        ("RunDirectory.__enter__", "rundir"),
        ("RunDirectory.__exit__", "rundir"),
        ("RunDirectory.fresh", "rundir"),
        ("RunDirectory.promote", "rundir"),
    ],
    "fem.fe": [
        ("FESolver.__init__", "setup"),
        ("FESolver.rest_state", "start"),
        ("FESolver.initial_accelerations", "start"),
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
    "postprocess.vtu": [
        ("PVDWriter.__init__", "out_vtu"),
        ("PVDWriter.write", "out_vtu"),
        ("PVDWriter.flush", "out_vtu"),
    ],
    "postprocess.paraview": [("write_paraview_script", "out_paraview")],
    "postprocess.plots": [("plot_midpoint_deflection", "plots")],
}
"""{module: [(attribute, phase)]}: wrapped when the module is first imported (so the study
imports nothing the run would not); ``solve`` methods are generators (timed between yields).
A phase not found in a module (a baseline tree of another layout) is left out."""

GENERATORS = {"FESolver.solve", "MoLSolver.solve"}


def _instrument(module) -> None:
    for path, phase in PHASES.pop(module.__name__, ()):
        owner = module
        *parents, attr = path.split(".")
        try:
            for p in parents:
                owner = getattr(owner, p)
            (_wrap_generator if path in GENERATORS else _wrap)(owner, attr, phase)
        except AttributeError:
            continue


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


def child(scene: str, sets: list[str], out: Path, clock: str = "wall") -> dict:
    """One instrumented ``gyrorod run`` in this process: {phase: seconds, "total"}."""
    if clock == "cpu":
        CLOCK.__init__(time.process_time)
    instrument()
    import runs.cli

    code = runs.cli.main(run_args(scene, sets, out))
    return {"phases": CLOCK.totals(), "exit": code}


# --- the parent ---------------------------------------------------------------------------------


def _env(source: Path | None) -> tuple[dict, Path]:
    """(environment, working directory) of a child running the code of ``source``.

    None: this checkout. A directory (e.g. ``git archive <commit> | tar -x -C DIR``): its
    packages come first on the path, ahead of the editable install's.
    """
    env = dict(os.environ)
    if source is None:
        return env, ROOT
    env["PYTHONPATH"] = os.pathsep.join([str(source), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env, Path(source)


def _child_cmd(scene: str, sets: list[str], out: Path, clock: str) -> list[str]:
    # (run by path, so that a baseline source tree without this study can be timed)
    argv = [__file__, "--child", json.dumps(sets), "--scene", scene, "--out", str(out)]
    code = (
        "import runpy, sys; sys.argv = " + repr([*argv, "--clock", clock]) + "; "
        "runpy.run_path(sys.argv[0], run_name='__main__')"
    )
    return [sys.executable, "-c", code]


def _labels(variants: list[str], sources: dict) -> list[tuple[str, str, Path | None]]:
    return [(f"{v}{lab}", v, src) for v in variants for lab, src in sources.items()]


def phases(scene, variants, repeats, work: Path, sources: dict, clock: str = "wall") -> dict:
    """{label: [child results]} of ``repeats`` alternated rounds (module docstring)."""
    labels = _labels(variants, sources)
    res: dict[str, list] = {lab: [] for lab, _, _ in labels}
    for i in range(repeats):
        for lab, v, src in labels:
            env, cwd = _env(src)
            load = load_average()
            out = work / f"{lab}-{i}"
            cmd = _child_cmd(scene, variant_sets(v, src), out, clock)
            p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env, check=False)
            if p.returncode != 0:
                raise RuntimeError(f"{lab}: child failed:\n{p.stderr[-2000:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            r["load"] = load
            res[lab].append(r)
    return res


def _children_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def processes(scene, variants, repeats, work: Path, sources: dict) -> dict:
    """{label: [(process wall [s], load, process CPU [s])]}: whole processes, alternated.

    Each run writes into a fresh directory (a rerun over an old one also pays its removal).
    """
    labels = [("import", None, None), *_labels(variants, sources)]
    res: dict[str, list] = {lab: [] for lab, _, _ in labels}
    for i in range(repeats):
        for lab, v, src in labels:
            env, cwd = _env(src)
            load = load_average()
            if v is None:
                cmd = [sys.executable, "-c", IMPORT]
            else:
                cmd = [gyrorod_exe(), *run_args(scene, variant_sets(v, src), work / f"{lab}-{i}")]
            c0, t0 = _children_cpu(), time.perf_counter()
            subprocess.run(cmd, check=True, cwd=cwd, env=env, stdout=subprocess.DEVNULL)
            res[lab].append((time.perf_counter() - t0, load, _children_cpu() - c0))
    return res


def same_process(scene: str, repeats: int, work: Path, sets: list[str]) -> list[dict]:
    """The scene run ``repeats`` times in this process: CPU and wall of each.

    The first includes the imports of the runner and the scene model.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    from runs.run import run_scene
    from runs.scene import load_scene, resolve_scene_path

    t_import, c_import = time.perf_counter() - t0, time.process_time() - c0
    out = []
    for i in range(repeats):
        t1, c1 = time.perf_counter(), time.process_time()
        sc = load_scene(resolve_scene_path(scene), sets)
        res = run_scene(sc, out_dir=work / f"same{i}", quiet=True)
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
    "import", "scene", "rundir", "setup", "problem", "jit_signature", "jit_load", "jit", "start",
    "steps", "out_timeseries", "out_centreline", "out_vtu", "out_paraview", "out_checkpoint",
    "summary", "plots", "write_summary", "other",
]  # fmt: skip


def table(res: dict) -> list[dict]:
    """The phases' medians per label (the estimate's phases after the run's)."""
    keys = {k for rs in res.values() for r in rs for k in r["phases"]}
    est = sorted(k for k in keys if k.startswith("estimate"))
    names = [k for k in ORDER if k in keys] + est + ["total"]
    return [
        {"phase": name, **{v: statistics.median(r["phases"].get(name, 0.0) for r in rs)
                           for v, rs in res.items()}}
        for name in names
    ]  # fmt: skip


def _print_processes(res: dict) -> None:
    print(
        f"{'variant':22s} {'wall med':>9s} {'wall min':>9s} {'CPU med':>8s} {'CPU min':>8s}  load"
    )
    for v, rs in res.items():
        walls, cpus = [w for w, _, _ in rs], [c for _, _, c in rs]
        loads = " ".join(f"{x:.1f}" for _, x, _ in rs)
        print(
            f"{v:22s} {statistics.median(walls):9.3f} {min(walls):9.3f} "
            f"{statistics.median(cpus):8.3f} {min(cpus):8.3f}  {loads}"
        )
    imp = statistics.median(c for _, _, c in res["import"])
    for v, rs in res.items():
        if v != "import":
            cpu = statistics.median(c for _, _, c in rs)
            print(f"  {v}: {cpu / imp:.2f} x the import's CPU")


def _print_phases(res: dict, repeats: int, clock: str) -> None:
    print(
        f"{clock} time [s], median of {repeats} alternated rounds; loads "
        + ", ".join(f"{v} " + "/".join(f"{r['load']:.1f}" for r in rs) for v, rs in res.items())
    )
    labels = list(res)
    print(f"{'phase':24s}" + "".join(f"{v:>17s}" for v in labels))
    for row in table(res):
        print(f"{row['phase']:24s}" + "".join(f"{row[v]:17.3f}" for v in labels))


def main(argv=None):
    """Run the study (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--variant", action="append", choices=sorted(VARIANTS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--processes", action="store_true", help="whole processes: wall and CPU")
    ap.add_argument("--same-process", action="store_true", help="repeated runs in one process")
    ap.add_argument("--set", action="append", default=[], help="overrides (--same-process)")
    ap.add_argument("--out", default=None, help="work directory (default: a temporary one)")
    ap.add_argument("--baseline", type=Path, help="also time the code of this source tree")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="of the phases")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        r = child(args.scene, json.loads(args.child), Path(args.out), args.clock)
        print(json.dumps(r))
        return r
    variants = args.variant or list(VARIANTS)
    sources = {"": None} if args.baseline is None else {"@base": args.baseline.resolve(), "": None}
    with tempfile.TemporaryDirectory(prefix="gyrorod-startup-") as tmp:
        work = Path(args.out) if args.out else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        print(f"load average at start: {load_average():.2f} (2 cores)")
        if args.same_process:
            rows = same_process(args.scene, args.repeats, work, args.set)
            for r in rows:
                print(
                    f"run {r['run']}: CPU {r['cpu']:.3f} s, wall {r['wall']:.3f} s (solver "
                    f"{r['solver_wall']:.3f} s, set-up {r['setup_time']:.3f} s, estimate "
                    f"{r['estimate'] or 0:.3f} s)"
                )
            return rows
        if args.processes:
            res = processes(args.scene, variants, args.repeats, work, sources)
            _print_processes(res)
            return res
        res = phases(args.scene, variants, args.repeats, work, sources, args.clock)
        _print_phases(res, args.repeats, args.clock)
        return table(res)


if __name__ == "__main__":
    main()
