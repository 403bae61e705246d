"""Parameter sweeps: ``gyrorod sweep`` runs a scene over a grid of overrides, resumably.

    gyrorod sweep SCENE --grid KEY=START:STOP:NUM [--grid KEY=V1,V2,...] [--set KEY=VALUE ...]
                  [--solver mol|fe] [--workers K] [--out DIR] [--keep-runs] [--retry-failed]
                  [--bisect KEY=LO:HI:TOL --criterion direction|snapped|onset [--scan N]]
    mpiexec -n K gyrorod sweep SCENE ...        # the same, one simulation per MPI rank
    python -m runs.sweep --benchmark            # speed-up at 1 and 2 workers (and MPI -n 2)

The grid is the Cartesian product of the ``--grid`` axes (first axis slowest). ``START:STOP:NUM``
is ``numpy.linspace`` (integers if START and STOP are integers and every value is integral);
``V1,V2,...`` is a list of TOML values. Every axis value is checked against the scene up front, so
an unknown key or an out-of-range value stops the sweep before anything runs, with the scene's
:class:`~runs.scene.SceneError` (a combination of values that is only invalid together is recorded
as a failed point instead).

Where results go (``--out DIR``, default ``results/<scene>-sweep``)::

    DIR/points/<hash>.json   one record per finished point, written atomically as it completes
    DIR/runs/<hash>/         its run directory (only with --keep-runs; output.fields decide files)
    DIR/sweep.csv            one row per point of this sweep (written at the end)
    DIR/critical.csv         with --bisect: one row per point of the remaining grid
    DIR/sweep.json           what was asked and the counts (total, cached, evaluated, failed)

``<hash>`` is a stable hash of the fully resolved scene of the point (base scene + ``--set`` +
the point's overrides, defaults filled in), the solver and the evaluator, so rerunning the same
command skips every stored point: an interrupted sweep resumes, and a bisection (``runs.critical``)
and a grid over the same scene share runs. A point whose evaluation raised (``SolverError``,
``SceneError``, anything) is stored as ``status = "failed"`` with the error text; the sweep goes
on, and a rerun does not retry it unless ``--retry-failed``.

Parallelism. Locally, points run in ``--workers`` processes started with the "forkserver" (or
"spawn") method, never "fork": forking a process that has imported PETSc/dolfinx is unsafe. Under
``mpiexec -n K`` (detected from the launcher's environment and ``mpi4py``), every rank evaluates
points on its own (MoL uses no MPI; the FE solver builds its mesh on ``COMM_SELF``); with K = 2
the pending points are dealt round-robin ("static"), with K >= 3 rank 0 only coordinates and hands
out one point at a time to the K - 1 others ("dynamic", load-balanced); ``--mpi-schedule``
chooses. Apart from two broadcasts at the start (whether the output directory is usable, and
rank 0's list of points not yet stored) only plain point-to-point messages are used (results go
to rank 0, which writes the tables); every rank writes its own point files into the shared
output directory, and nothing else is shared. Waiting ranks poll with short sleeps instead of
spinning in MPI. With ``--bisect`` the unit of work is one bisection (its runs are sequential),
so the bisections at different grid points run in parallel.

A custom evaluation (tests, other metrics) is any picklable ``f(scene, solver, run_dir) -> dict``
passed as ``evaluate=`` (or ``--evaluator module:function``); the default runs
:func:`runs.runner.run_scene` and returns the summary's metrics (:data:`METRICS`).
"""

from __future__ import annotations

import os

# Small dense solves: threaded BLAS on 2 cores made Radau's LU ~10x slower. Must precede numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import csv  # noqa: E402
import hashlib  # noqa: E402
import importlib  # noqa: E402
import io  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import socket  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import asdict, dataclass, field, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from runs.scene import (  # noqa: E402
    Scene,
    SceneError,
    apply_overrides,
    parse_value,
    read_scene_data,
    scene_from_dict,
)

STORE_VERSION = 1
"""Bumped when the meaning of a stored point changes (part of every point's hash)."""

METRICS = ("C_c", "Omega_c", "t_c", "direction", "Ym_final", "snapped", "t_end")
"""What the default evaluation keeps from a run's summary (``snapped``: arches only)."""

CSV_METRICS = ("C_c", "Omega_c", "direction", "Ym_final", "snapped", "wall_time")
CSV_TAIL = ("status", "error", "point")

Evaluate = Callable[[Scene, str, "Path | None"], dict]

MPI_ENV_VARS = ("PMI_SIZE", "PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE",
                "MV2_COMM_WORLD_SIZE")
"""Set by mpiexec / srun (MPICH/Intel hydra, PMIx, Open MPI, MVAPICH): only then is mpi4py
imported, so a plain run never initialises MPI."""


# --- grid specification -----------------------------------------------------------------------

@dataclass(frozen=True)
class Axis:
    """One ``--grid`` axis: a scene key path and its values, in order."""

    key: str
    values: tuple
    spec: str = ""


def _split_top_level(text: str, sep: str = ",") -> list[str]:
    """Split on ``sep`` outside brackets, braces and quotes (so TOML arrays survive)."""
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts]


_toml_value = parse_value


def _clean_float(v: float) -> float:
    """linspace values to 12 significant digits, so 0.1 is 0.1 and hashes are stable."""
    return float(f"{v:.12g}")


def _split_key(text: str, what: str) -> tuple[str, str]:
    if "=" not in text:
        raise SceneError(f"{what} {text!r}: expected section.key=values")
    key, raw = (s.strip() for s in text.split("=", 1))
    parts = key.split(".")
    if len(parts) < 2 or not all(p.strip() for p in parts):
        raise SceneError(f"{what} {text!r}: expected section.key=values, "
                         "e.g. loading.alpha=1:10:10")
    if not raw:
        raise SceneError(f"{what} {text!r}: no values after '='")
    return ".".join(p.strip() for p in parts), raw


def _number(text: str, what: str, name: str) -> int | float:
    v = _toml_value(text)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneError(f"{what}: {name} {text.strip()!r} is not a finite number")
    return v


def parse_axis(text: str) -> Axis:
    """``key=start:stop:num`` (linspace) or ``key=v1,v2,...`` (TOML values) -> :class:`Axis`.

    Raises:
        SceneError: naming the argument when the spec is malformed (the key itself is checked
            against the scene by :func:`validate_axes`).
    """
    what = f"--grid {text!r}"
    key, raw = _split_key(text, "--grid")
    if ":" in raw and not raw.lstrip().startswith(("'", '"', "[")):
        bits = raw.split(":")
        if len(bits) != 3:
            raise SceneError(f"{what}: expected start:stop:num, got {len(bits)} fields")
        start, stop = _number(bits[0], what, "start"), _number(bits[1], what, "stop")
        num = _toml_value(bits[2])
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SceneError(f"{what}: num {bits[2].strip()!r} is not a positive integer")
        import numpy as np

        vals = np.linspace(float(start), float(stop), num)
        if (isinstance(start, int) and isinstance(stop, int)
                and all(float(v).is_integer() for v in vals)):
            values = tuple(int(round(v)) for v in vals)
        else:
            values = tuple(_clean_float(v) for v in vals)
    else:
        items = _split_top_level(raw)
        if any(not it for it in items):
            raise SceneError(f"{what}: empty value in the list")
        values = tuple(_toml_value(it) for it in items)
    if len(set(map(_canonical, values))) != len(values):
        raise SceneError(f"{what}: repeated values {list(values)!r}")
    return Axis(key, values, text)


def parse_grid(specs: Sequence[str | Axis]) -> list[Axis]:
    """Parse every ``--grid``; a key given twice is an error."""
    axes = [s if isinstance(s, Axis) else parse_axis(s) for s in specs]
    seen = set()
    for a in axes:
        if a.key in seen:
            raise SceneError(f"--grid {a.spec!r}: key {a.key} is given twice")
        seen.add(a.key)
    return axes


def grid_points(axes: Sequence[Axis]) -> list[dict]:
    """The Cartesian product of the axes as override dicts {key: value} (first axis slowest)."""
    if not axes:
        return [{}]
    return [dict(zip([a.key for a in axes], combo))
            for combo in itertools.product(*[a.values for a in axes])]


@dataclass(frozen=True)
class BisectSpec:
    """``--bisect key=lo:hi:tol``: bracket + bisect ``key`` for a change of ``criterion``."""

    key: str
    lo: float
    hi: float
    tol: float
    criterion: str = "direction"
    scan: int = 2
    max_runs: int = 60


def parse_bisect(text: str, criterion: str = "direction", scan: int = 2) -> BisectSpec:
    from runs.critical import CRITERIA

    what = f"--bisect {text!r}"
    key, raw = _split_key(text, "--bisect")
    bits = raw.split(":")
    if len(bits) != 3:
        raise SceneError(f"{what}: expected key=lo:hi:tol, got {len(bits)} fields after '='")
    lo, hi, tol = (float(_number(b, what, n)) for b, n in zip(bits, ("lo", "hi", "tol")))
    if not hi > lo:
        raise SceneError(f"{what}: hi = {hi!r} must exceed lo = {lo!r}")
    if not tol > 0:
        raise SceneError(f"{what}: tol = {tol!r} must be positive")
    if criterion not in CRITERIA:
        raise SceneError(f"--criterion {criterion!r}: allowed one of {', '.join(CRITERIA)}")
    if isinstance(scan, bool) or not isinstance(scan, int) or scan < 2:
        raise SceneError(f"--scan {scan!r}: must be an integer >= 2")
    return BisectSpec(key, lo, hi, tol, criterion, scan)


# --- scenes of points -------------------------------------------------------------------------

def set_path(data: dict, key: str, value) -> dict:
    """A copy of the nested scene dict with ``key`` (dotted path) set to ``value``."""
    out = copy.deepcopy(data)
    node = out
    parts = key.split(".")
    for i, p in enumerate(parts[:-1]):
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise SceneError(f"{'.'.join(parts[:i + 1])}: is {nxt!r}, not a table, so "
                             f"{key} cannot be set")
        node = nxt
    node[parts[-1]] = copy.deepcopy(value)
    return out


def point_data(base: dict, overrides: dict) -> dict:
    data = base
    for k, v in overrides.items():
        data = set_path(data, k, v)
    return data


def base_scene_data(scene: str | Path | Scene | dict | None, sets: Sequence[str] = ()
                    ) -> tuple[dict, str]:
    """(canonical scene dict with defaults filled in, name) of a scene file/name/Scene/dict."""
    if isinstance(scene, Scene):
        if scene.omega_program is not None:
            raise SceneError("sweep: a scene with a Python-supplied Omega(t) cannot be swept "
                             "(its program is not part of the scene dict)")
        data, name = scene.to_dict(), scene.name
    elif isinstance(scene, dict):
        data, name = scene, "scene"
    elif scene is None:
        data, name = {}, "scene"
    else:
        from runs.cli import resolve_scene_path

        data, name = read_scene_data(resolve_scene_path(str(scene)))
    built = scene_from_dict(apply_overrides(data, list(sets)), name=name)
    return built.to_dict(), name


def validate_axes(base: dict, axes: Sequence[Axis], name: str = "scene",
                  bisect: BisectSpec | None = None) -> None:
    """Every axis value on its own (other keys at the base scene) must give a valid scene.

    Raises:
        SceneError: the scene's error, prefixed with the ``--grid`` argument at fault.
    """
    checks = [(f"--grid {a.spec!r}", a.key, v) for a in axes for v in a.values]
    if bisect is not None:
        if bisect.key in {a.key for a in axes}:
            raise SceneError(f"--bisect {bisect.key}: is also a --grid axis")
        checks += [(f"--bisect {bisect.key}", bisect.key, v) for v in (bisect.lo, bisect.hi)]
    for what, key, v in checks:
        try:
            scene_from_dict(set_path(base, key, v), name=name)
        except SceneError as exc:
            raise SceneError(f"{what}: {exc}") from None


def _canonical(v) -> str:
    return json.dumps(v, sort_keys=True, separators=(",", ":"), default=str)


def evaluator_id(evaluate) -> str:
    if evaluate is None:
        return "default"
    if isinstance(evaluate, str):
        return evaluate
    return f"{getattr(evaluate, '__module__', '?')}:{getattr(evaluate, '__qualname__', '?')}"


def point_hash(data: dict, solver: str, evaluator: str = "default") -> str:
    """Stable 16-hex-digit name of a point: its resolved scene dict, solver and evaluator."""
    blob = _canonical({"v": STORE_VERSION, "solver": solver, "evaluator": evaluator,
                       "scene": data})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# --- the point store --------------------------------------------------------------------------

class PointStore:
    """``DIR/points/<hash>.json``: one JSON record per finished point, written atomically."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.points = self.root / "points"

    def path(self, h: str) -> Path:
        return self.points / f"{h}.json"

    def run_dir(self, h: str) -> Path:
        return self.root / "runs" / h

    def get(self, h: str) -> dict | None:
        """The stored record, or None if absent or unreadable (a torn write is never seen)."""
        try:
            rec = json.loads(self.path(h).read_text())
        except (OSError, ValueError):
            return None
        return rec if isinstance(rec, dict) and rec.get("hash") == h else None

    def put(self, rec: dict) -> Path:
        """Write via a uniquely named temporary file and ``os.replace`` (atomic on POSIX)."""
        self.points.mkdir(parents=True, exist_ok=True)
        path = self.path(rec["hash"])
        fd, tmp = tempfile.mkstemp(dir=self.points, prefix=f".{rec['hash']}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(rec, f, indent=1, sort_keys=True, default=_jsonable)
                f.write("\n")
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        return path

    def hashes(self) -> set[str]:
        if not self.points.is_dir():
            return set()
        return {p.stem for p in self.points.glob("*.json")}


def _jsonable(v):
    try:
        import numpy as np

        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            return v.tolist()
    except ImportError:  # pragma: no cover
        pass
    return str(v)


def done(rec: dict | None, retry_failed: bool = False) -> bool:
    return rec is not None and (rec.get("status") == "ok" or not retry_failed)


# --- evaluating points ------------------------------------------------------------------------

def run_point(scene: Scene, solver: str, run_dir: Path | None) -> dict:
    """The default evaluation: :func:`runs.runner.run_scene`, its summary's :data:`METRICS`.

    For an arch, ``snapped`` is :func:`runs.critical.snapped_settled` (ends on the other side
    *and* stays there for one t*), ``snapped_final_sign`` is ``postprocess.metrics.snapped``.
    """
    from runs.critical import snap_residence, snapped_settled
    from runs.runner import run_scene

    res = run_scene(scene, solver=solver, out_dir=run_dir, quiet=True)
    s = res.summary
    out = {k: s.get(k) for k in METRICS}
    out["snapped"] = None
    out["solver_wall_time"] = s.get("wall_time")
    if scene.support.kind == "arch" and res.columns["t"].size:
        t, Ym = res.columns["t"], res.columns["Ym"]
        hold = scene.groups().t_star
        out["snapped_final_sign"] = s.get("snapped")
        out["snapped"] = snapped_settled(t, Ym, hold=hold)
        out["snap_residence"] = snap_residence(t, Ym)
    return out


def resolve_evaluate(evaluate) -> Evaluate:
    if evaluate is None:
        return run_point
    if isinstance(evaluate, str):
        mod, _, name = evaluate.partition(":")
        if not name:
            raise SceneError(f"--evaluator {evaluate!r}: expected module:function")
        try:
            obj = importlib.import_module(mod)
            for part in name.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError) as exc:
            raise SceneError(f"--evaluator {evaluate!r}: cannot import ({exc})") from None
        return obj
    return evaluate


@dataclass
class SweepContext:
    """Everything a worker needs to evaluate points (picklable; sent once to each worker)."""

    base: dict
    name: str
    solver: str
    out: str
    evaluate: Any = None          # None (run_point), "module:function" or a picklable callable
    keep_runs: bool = False
    retry_failed: bool = False
    rank: int = 0


class PointEvaluator:
    """Evaluates points through the store: a stored point is read back, never recomputed."""

    def __init__(self, ctx: SweepContext, warm: bool = False):
        self.ctx = ctx
        self.store = PointStore(ctx.out)
        self.fn = resolve_evaluate(ctx.evaluate)
        self.eval_id = evaluator_id(ctx.evaluate)
        self.fresh = 0
        if warm and ctx.evaluate is None:
            # import the solver now, so its import time is not charged to the first point
            try:
                importlib.import_module("fem.mol" if ctx.solver == "mol" else "fem.fe")
            except ImportError:
                pass        # reported by every point that needs it

    def resolve(self, overrides: dict) -> tuple[str, Scene | None, Exception | None]:
        """(hash, scene or None, the SceneError building it or None)."""
        data = point_data(self.ctx.base, overrides)
        try:
            scene = scene_from_dict(data, name=self.ctx.name)
        except SceneError as exc:
            return point_hash(data, self.ctx.solver, self.eval_id), None, exc
        return point_hash(scene.to_dict(), self.ctx.solver, self.eval_id), scene, None

    def point(self, overrides: dict) -> tuple[dict, bool]:
        """(record, freshly computed?) of one point."""
        h, scene, err = self.resolve(overrides)
        rec = self.store.get(h)
        if done(rec, self.ctx.retry_failed):
            # the same resolved scene may have been stored by a sweep with other axes: report
            # it under the overrides asked for now (the file keeps the ones it was run with)
            return dict(rec, overrides=dict(overrides)), False
        run_dir = self.store.run_dir(h) if self.ctx.keep_runs else None
        t0, c0 = time.perf_counter(), time.process_time()
        result, error = {}, None
        try:
            if err is not None:
                raise err
            result = dict(self.fn(scene, self.ctx.solver, run_dir) or {})
        except Exception as exc:  # noqa: BLE001 - any failure is recorded, the sweep goes on
            error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        rec = {"version": STORE_VERSION, "hash": h, "overrides": dict(overrides),
               "solver": self.ctx.solver, "evaluator": self.eval_id, "scene": self.ctx.name,
               "status": "ok" if error is None else "failed", "error": error,
               "result": result, "wall_time": time.perf_counter() - t0,
               "cpu_time": time.process_time() - c0,
               "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "host": socket.gethostname(),
               "pid": os.getpid(), "rank": self.ctx.rank,
               "run_dir": str(run_dir) if run_dir is not None else None}
        self.store.put(rec)
        self.fresh += 1
        return rec, True


# --- tasks: what a worker is handed -----------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """A grid point (``bisect`` None: one evaluation) or a bisection at that grid point."""

    index: int
    overrides: tuple                 # ((key, value), ...) of the grid axes
    bisect: BisectSpec | None = None


@dataclass
class TaskResult:
    index: int
    records: list
    fresh: int
    failed: int
    critical: dict | None = None
    rank: int = 0


def execute(ev: PointEvaluator, task: Task) -> TaskResult:
    before = ev.fresh
    ov = dict(task.overrides)
    if task.bisect is None:
        rec, _ = ev.point(ov)
        return TaskResult(task.index, [rec], ev.fresh - before,
                          int(rec["status"] != "ok"), None, ev.ctx.rank)
    from runs.critical import find_critical

    crit, recs = find_critical(ev, ov, task.bisect)
    return TaskResult(task.index, recs, ev.fresh - before, int(crit.status == "failed"),
                      asdict(crit), ev.ctx.rank)


_WORKER: PointEvaluator | None = None


def _init_worker(ctx: SweepContext) -> None:
    global _WORKER
    _WORKER = PointEvaluator(ctx, warm=True)


def _run_task(task: Task) -> TaskResult:
    assert _WORKER is not None, "worker not initialised"
    return execute(_WORKER, task)


# --- progress ---------------------------------------------------------------------------------

class Progress:
    """tqdm bar over tasks, with done / failed / remaining and runs computed afresh."""

    def __init__(self, total: int, cached: int, quiet: bool, unit: str = "pt",
                 cached_failed: int = 0):
        self.total, self.finished, self.failed, self.fresh = total, cached, cached_failed, 0
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=cached, unit=unit, desc="sweep",
                            dynamic_ncols=True, file=sys.stderr)
            self._post()

    def _post(self):
        if self.bar is not None:
            self.bar.set_postfix(done=self.finished - self.failed, failed=self.failed,
                                 remaining=self.total - self.finished, new=self.fresh,
                                 refresh=False)

    def update(self, res: TaskResult):
        self.finished += 1
        self.failed += res.failed
        self.fresh += res.fresh
        if self.bar is not None:
            self._post()
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


# --- drivers ----------------------------------------------------------------------------------

def _start_method(name: str | None):
    import multiprocessing as mp

    if name is None:
        name = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    if name == "fork":
        raise SceneError("--start-method fork: unsafe after PETSc/dolfinx imports; "
                         "use forkserver or spawn")
    ctx = mp.get_context(name)
    if name == "forkserver":
        # imported once in the server, inherited by every worker; no PETSc here (fork safety)
        ctx.set_forkserver_preload(["numpy", "scipy.integrate", "runs.runner"])
    return ctx


def _run_local(ctx: SweepContext, tasks: list[Task], workers: int, progress: Progress,
               start_method: str | None) -> list[TaskResult]:
    results: list[TaskResult] = []
    if workers <= 1 or len(tasks) <= 1:
        ev = PointEvaluator(ctx, warm=bool(tasks))
        for t in tasks:
            r = execute(ev, t)
            results.append(r)
            progress.update(r)
        return results
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    mp_ctx = _start_method(start_method)
    pending = list(reversed(tasks))
    while pending:
        broken: list[Task] = []
        with ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=mp_ctx,
                                 initializer=_init_worker, initargs=(ctx,)) as pool:
            inflight = {}
            try:
                while pending or inflight:
                    while pending and len(inflight) < 2 * workers:
                        t = pending.pop()
                        inflight[pool.submit(_run_task, t)] = t
                    fin, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    for fut in fin:
                        t = inflight.pop(fut)
                        try:
                            r = fut.result()
                        except BrokenProcessPool:
                            broken.append(t)
                            continue
                        results.append(r)
                        progress.update(r)
            except BrokenProcessPool:
                broken.extend(inflight.values())
            except BaseException:
                # interrupted: drop the queue and stop the workers now (a point being computed
                # is lost, never half-stored: records are written atomically)
                procs = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for proc in procs:
                    proc.terminate()
                raise
        if broken:
            # a worker died (segfault, OOM kill): the tasks it may have held are recorded as
            # failed in this sweep's table but not stored, so a rerun tries them again
            for t in broken:
                r = TaskResult(t.index, [_crashed_record(ctx, t)], 0, 1)
                results.append(r)
                progress.update(r)
    return results


def _crashed_record(ctx: SweepContext, t: Task) -> dict:
    ev = PointEvaluator(ctx)
    h, _, _ = ev.resolve(dict(t.overrides))
    return {"hash": h, "overrides": dict(t.overrides), "status": "failed",
            "error": "worker process died (BrokenProcessPool); not stored, rerun to retry",
            "result": {}, "wall_time": None}


def mpi_comm(mode: str = "auto"):
    """COMM_WORLD if running under an MPI launcher with more than one rank, else None."""
    if mode == "off" or (mode == "auto" and not any(v in os.environ for v in MPI_ENV_VARS)):
        return None
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


TAG_TASK, TAG_RESULT = 11, 12


def _poll_recv(comm, source, tag, sleep: float = 0.005):
    """Receive a pickled message, sleeping between probes (MPICH spins in a blocking recv)."""
    from mpi4py import MPI

    st = MPI.Status()
    while not comm.iprobe(source=source, tag=tag, status=st):
        time.sleep(sleep)
    return comm.recv(source=st.Get_source(), tag=st.Get_tag()), st.Get_source()


def _run_mpi(comm, ctx: SweepContext, tasks: list[Task], progress: Progress | None,
             schedule: str) -> list[TaskResult] | None:
    """Evaluate ``tasks`` (the same list on every rank) over COMM_WORLD; results on rank 0."""
    rank, size = comm.Get_rank(), comm.Get_size()
    if schedule == "auto":
        schedule = "static" if size == 2 else "dynamic"
    ctx = replace(ctx, rank=rank)
    ev = PointEvaluator(ctx, warm=bool(tasks) and (rank > 0 or schedule != "dynamic"))
    results: list[TaskResult] = []
    if schedule == "static":
        reqs = []
        for t in tasks[rank::size]:
            r = execute(ev, t)
            if rank == 0:
                results.append(r)
                progress.update(r)
                while comm.iprobe(source=MPI_ANY(), tag=TAG_RESULT):
                    other = comm.recv(source=MPI_ANY(), tag=TAG_RESULT)
                    results.append(other)
                    progress.update(other)
            else:
                reqs.append(comm.isend(r, dest=0, tag=TAG_RESULT))
        if rank == 0:
            while len(results) < len(tasks):
                other, _ = _poll_recv(comm, MPI_ANY(), TAG_RESULT)
                results.append(other)
                progress.update(other)
        else:
            for q in reqs:
                while not q.Test():
                    time.sleep(0.005)
        return results if rank == 0 else None
    if rank == 0:
        queue = list(reversed(tasks))
        active = 0
        for w in range(1, size):
            if queue:
                comm.send(queue.pop(), dest=w, tag=TAG_TASK)
                active += 1
            else:
                comm.send(None, dest=w, tag=TAG_TASK)
        while active:
            r, src = _poll_recv(comm, MPI_ANY(), TAG_RESULT)
            results.append(r)
            progress.update(r)
            if queue:
                comm.send(queue.pop(), dest=src, tag=TAG_TASK)
            else:
                comm.send(None, dest=src, tag=TAG_TASK)
                active -= 1
        return results
    while True:
        t, _ = _poll_recv(comm, 0, TAG_TASK)
        if t is None:
            return None
        comm.send(execute(ev, t), dest=0, tag=TAG_RESULT)


def MPI_ANY():  # noqa: N802 - mirrors MPI.ANY_SOURCE, imported lazily
    from mpi4py import MPI

    return MPI.ANY_SOURCE


# --- the sweep --------------------------------------------------------------------------------

@dataclass
class SweepResult:
    """What a sweep did (rank 0 of an MPI run; other ranks get ``rows`` empty)."""

    out: Path
    axes: list
    rows: list = field(default_factory=list)        # one dict per point (as in sweep.csv)
    critical: list = field(default_factory=list)    # one dict per bisection (critical.csv)
    total: int = 0           # tasks: grid points (or bisections)
    cached: int = 0          # grid points found stored before starting
    evaluated: int = 0       # runs computed afresh in this call
    failed: int = 0          # tasks that failed
    wall_time: float = 0.0
    workers: int = 1
    mpi_size: int = 1


def run_sweep(scene: str | Path | Scene | dict | None, grid: Sequence[str | Axis] = (),
              sets: Sequence[str] = (), solver: str | None = None, workers: int = 1,
              out: str | Path | None = None, bisect: BisectSpec | str | None = None,
              criterion: str = "direction", scan: int = 2, evaluate=None,
              keep_runs: bool = False, retry_failed: bool = False, quiet: bool = True,
              mpi: str = "auto", mpi_schedule: str = "auto", start_method: str | None = None
              ) -> SweepResult:
    """Run (or resume) a sweep; see the module docstring. Returns counts and the table rows.

    With ``workers > 1`` a script calling this needs the usual ``if __name__ == "__main__":``
    guard (worker processes re-import the main module). ``evaluate`` must be picklable by
    reference (a module-level function) or a ``"module:function"`` string.

    Raises:
        SceneError: before anything runs, if the scene, a ``--set``, a ``--grid`` or the
            ``--bisect`` spec is invalid.
    """
    t0 = time.perf_counter()
    comm = mpi_comm(mpi)
    rank = 0 if comm is None else comm.Get_rank()
    base, name = base_scene_data(scene, sets)
    axes = parse_grid(grid)
    if isinstance(bisect, str):
        bisect = parse_bisect(bisect, criterion, scan)
    validate_axes(base, axes, name, bisect)
    kind = solver or base["solver"]["kind"]
    if kind not in ("mol", "fe"):
        raise SceneError(f"--solver {kind!r}: allowed one of 'mol', 'fe'")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SceneError(f"--workers {workers!r}: must be a positive integer")
    if mpi_schedule not in ("auto", "static", "dynamic"):
        raise SceneError(f"--mpi-schedule {mpi_schedule!r}: allowed auto, static, dynamic")
    out = Path(out) if out is not None else Path("results") / f"{name}-sweep"
    problem = None
    if rank == 0:
        try:
            _check_writable(out)
        except SceneError as exc:
            problem = str(exc)
    if comm is not None:
        problem = comm.bcast(problem, root=0)      # every rank stops, or none does
    if problem is not None:
        raise SceneError(problem)
    ctx = SweepContext(base=base, name=name, solver=kind, out=str(out), evaluate=evaluate,
                       keep_runs=keep_runs, retry_failed=retry_failed)
    points = grid_points(axes)
    tasks = [Task(i, tuple(p.items()), bisect) for i, p in enumerate(points)]

    # rank 0 decides what is already stored and everyone works on the same to-do list
    ev = PointEvaluator(ctx)
    cached_results: list[TaskResult] = []
    todo = tasks
    if rank == 0 and bisect is None:
        todo = []
        for t in tasks:
            h, _, _ = ev.resolve(dict(t.overrides))
            rec = ev.store.get(h)
            if done(rec, retry_failed):
                rec = dict(rec, overrides=dict(t.overrides))
                cached_results.append(TaskResult(t.index, [rec], 0,
                                                 int(rec["status"] != "ok")))
            else:
                todo.append(t)
    if comm is not None:
        todo_idx = comm.bcast([t.index for t in todo] if rank == 0 else None, root=0)
        todo = [tasks[i] for i in todo_idx]

    progress = None
    if rank == 0:
        progress = Progress(len(tasks), len(cached_results), quiet,
                            unit="pt" if bisect is None else "bisection",
                            cached_failed=sum(r.failed for r in cached_results))
    try:
        if comm is None:
            new = _run_local(ctx, todo, workers, progress, start_method)
        else:
            try:
                new = _run_mpi(comm, ctx, todo, progress, mpi_schedule)
            except BaseException as exc:
                # one rank cannot go on (interrupt, a bug outside a point's evaluation): the
                # others would wait for it forever, so end the job; stored points stay
                print(f"gyrorod sweep: rank {rank}: {type(exc).__name__}: {exc}; aborting the "
                      "MPI job (finished points are stored; rerun to resume)", file=sys.stderr)
                sys.stderr.flush()
                comm.Abort(130 if isinstance(exc, KeyboardInterrupt) else 1)
                raise
    finally:
        if progress is not None:
            progress.close()
    res = SweepResult(out=out, axes=axes, total=len(tasks), cached=len(cached_results),
                      workers=workers if comm is None else comm.Get_size(),
                      mpi_size=1 if comm is None else comm.Get_size())
    if rank != 0:
        res.wall_time = time.perf_counter() - t0
        return res
    allres = sorted(cached_results + list(new), key=lambda r: r.index)
    res.evaluated = sum(r.fresh for r in new)
    res.failed = sum(r.failed for r in allres)
    keys = [a.key for a in axes] + ([bisect.key] if bisect is not None else [])
    res.rows = _rows(allres, keys, bisect)
    res.critical = [dict(dict(tasks[r.index].overrides), **r.critical) for r in allres
                    if r.critical is not None]
    res.wall_time = time.perf_counter() - t0
    write_tables(res, keys, bisect, kind, name, sets, grid)
    return res


def _check_writable(out: Path) -> None:
    try:
        (out / "points").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(f"--out {str(out)!r}: output directory is not writable "
                         f"({exc.strerror})") from None


def _rows(results: list[TaskResult], keys: list[str], bisect: BisectSpec | None) -> list[dict]:
    rows, seen = [], set()
    for r in results:
        for rec in r.records:
            if rec is None or rec["hash"] in seen:
                continue
            seen.add(rec["hash"])
            ov = rec.get("overrides", {})
            row = {k: ov.get(k) for k in keys}
            res = rec.get("result") or {}
            for m in CSV_METRICS:
                row[m] = rec.get("wall_time") if m == "wall_time" else res.get(m)
            row.update(status=rec.get("status"), error=rec.get("error"), point=rec["hash"])
            row["_order"] = (r.index, ov.get(bisect.key) if bisect is not None else 0)
            rows.append(row)
    rows.sort(key=lambda row: row.pop("_order"))
    return rows


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.12g}"
    if isinstance(v, (list, dict)):
        return _canonical(v)
    return str(v)


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_fmt(row.get(c)) for c in columns])
    from postprocess.io import atomic_write_text

    atomic_write_text(path, buf.getvalue())


CRITICAL_COLUMNS = ("lo", "hi", "estimate", "label_lo", "label_hi", "n_runs", "n_new",
                    "changes", "status", "error")


def write_tables(res: SweepResult, keys: list[str], bisect: BisectSpec | None, solver: str,
                 name: str, sets, grid) -> None:
    _write_csv(res.out / "sweep.csv", keys + list(CSV_METRICS) + list(CSV_TAIL), res.rows)
    if bisect is not None:
        gkeys = [a.key for a in res.axes]
        _write_csv(res.out / "critical.csv", gkeys + ["key", "criterion", "tol"]
                   + list(CRITICAL_COLUMNS), res.critical)
    manifest = {"scene": name, "solver": solver, "sets": list(sets),
                "grid": [a.spec or f"{a.key}={a.values}" for a in res.axes],
                "axes": {a.key: list(a.values) for a in res.axes},
                "bisect": asdict(bisect) if bisect is not None else None,
                "total": res.total, "cached": res.cached, "evaluated": res.evaluated,
                "failed": res.failed, "wall_time": res.wall_time, "workers": res.workers,
                "mpi_size": res.mpi_size}
    from postprocess.io import atomic_write_text

    atomic_write_text(res.out / "sweep.json", json.dumps(manifest, indent=2, default=str) + "\n")


# --- command line -----------------------------------------------------------------------------

def _add_arguments(p: argparse.ArgumentParser, scene_required: bool = True) -> None:
    p.add_argument("scene", nargs=None if scene_required else "?",
                   help="scene TOML file or shipped scene name")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=START:STOP:NUM|V1,V2,..",
                   help="a grid axis (repeatable; the grid is their Cartesian product)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene key for every point (repeatable)")
    p.add_argument("--solver", choices=("mol", "fe"), help="override [solver] kind")
    p.add_argument("--workers", type=int, default=1,
                   help="local worker processes (ignored under mpiexec: one point per rank)")
    p.add_argument("--out", help="sweep directory (default results/<scene>-sweep)")
    p.add_argument("--keep-runs", action="store_true",
                   help="also write each point's run directory DIR/runs/<hash>/")
    p.add_argument("--retry-failed", action="store_true",
                   help="recompute points stored as failed")
    p.add_argument("--bisect", metavar="KEY=LO:HI:TOL",
                   help="at each point of the grid, bracket and bisect KEY in [LO, HI] to TOL "
                        "for a change of --criterion")
    p.add_argument("--criterion", default="direction", choices=("direction", "snapped", "onset"),
                   help="what --bisect looks for: the sign of the buckling direction, an arch "
                        "snapping (and staying), or onset |Ym| >= 0.15 being reached")
    p.add_argument("--scan", type=int, default=2,
                   help="--bisect: values scanned evenly in [LO, HI] to bracket (default 2, "
                        "the ends)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")
    p.add_argument("--mpi", choices=("auto", "on", "off"), default="auto",
                   help="auto: use MPI when started by mpiexec/srun with more than one rank")
    p.add_argument("--mpi-schedule", choices=("auto", "static", "dynamic"), default="auto",
                   help="static: round-robin over all ranks; dynamic: rank 0 hands out points "
                        "(auto: static for 2 ranks, dynamic for more)")
    p.add_argument("--start-method", choices=("forkserver", "spawn"), default=None,
                   help="local worker start method (default forkserver where available)")
    p.add_argument("--evaluator", default=None, metavar="MODULE:FUNCTION",
                   help=argparse.SUPPRESS)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``sweep`` to ``gyrorod``'s subparsers (``runs.cli`` wires ``cmd`` to it)."""
    p = subparsers.add_parser("sweep", help="run a scene over a grid of values (resumable, "
                              "parallel, MPI), optionally bisecting a critical value",
                              description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_arguments(p)
    p.set_defaults(func=cmd)
    return p


def cmd(args) -> int:
    """Run ``gyrorod sweep`` from parsed arguments; 0 if every point succeeded, 1 if some
    failed, 2 on an invalid spec, 130 if interrupted (finished points stay stored)."""
    comm = mpi_comm(args.mpi)
    rank = 0 if comm is None else comm.Get_rank()
    quiet = args.quiet or rank != 0
    try:
        res = run_sweep(args.scene, args.grid, args.set, args.solver, args.workers, args.out,
                        args.bisect, args.criterion, args.scan, args.evaluator,
                        keep_runs=args.keep_runs, retry_failed=args.retry_failed, quiet=quiet,
                        mpi=args.mpi, mpi_schedule=args.mpi_schedule,
                        start_method=args.start_method)
    except SceneError as exc:
        if rank == 0:
            print(f"gyrorod: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if rank == 0:
            print("gyrorod: sweep interrupted; finished points are stored, rerun the same "
                  "command to resume", file=sys.stderr)
        return 130
    if rank != 0:
        return 0
    if not args.quiet:
        print(report(res))
    return 1 if res.failed else 0


def report(res: SweepResult) -> str:
    where = (f"{res.wall_time:.1f} s on {res.workers} "
             f"{'MPI ranks' if res.mpi_size > 1 else 'worker(s)'} -> {res.out}/sweep.csv")
    if res.critical:
        reused = sum(c["n_runs"] - c["n_new"] for c in res.critical)
        lines = [f"sweep: {res.total} bisections, {reused} runs read back from the store, "
                 f"{res.evaluated} computed, {res.failed} bisections failed, {where}"]
    else:
        lines = [f"sweep: {res.total} points, {res.cached} already stored, {res.evaluated} "
                 f"computed, {res.failed} failed, {where}"]
    for c in res.critical:
        lines.append(f"  {c['key']} in [{c['lo']:.6g}, {c['hi']:.6g}] ({c['criterion']}: "
                     f"{c['label_lo']} -> {c['label_hi']}), {c['n_runs']} runs "
                     f"({c['n_new']} new), {c['status']}"
                     + (f": {c['error']}" if c.get("error") else ""))
    for row in res.rows:
        if row["status"] != "ok":
            lines.append(f"  failed {row['point']}: {row['error']}")
    return "\n".join(lines)


# --- benchmark --------------------------------------------------------------------------------

BENCH_SETS = ["loading.kind='constant'", "loading.duration=0.2", "discretization.elements=10",
              "output.interval=0.01", "output.frame_interval=0.05",
              "output.fields=['timeseries']"]


def sleep_point(scene: Scene, solver: str, run_dir: Path | None) -> dict:
    """A stand-in evaluation that only waits 0.5 s (measures the engine, not the cores)."""
    time.sleep(0.5)
    return {"Ym_final": 0.0}


def benchmark(workers_list: Sequence[int] = (1, 2), points: int = 4, solver: str = "mol",
              with_mpi: bool = True, scene: str = "cantilever_straight",
              evaluate: str | None = None) -> list[dict]:
    """Time the same fresh sweep at each worker count and under ``mpiexec -n 2`` (static).

    The grid is ``points`` values of ``geometry.natural_curvature`` in [0.2, 0.5] 1/m on a
    0.2 s constant-Omega (11 rad/s, just above Greenhill) cantilever (:data:`BENCH_SETS`):
    points of similar cost. Every configuration starts from an empty store. Per configuration:
    wall time of the whole sweep, the sums of the points' own wall and CPU times (CPU time
    about equal across configurations but wall time growing means the cores were shared with
    other jobs), speed-up against the first configuration, and the 1-minute load average when
    it started. ``evaluate="runs.sweep:sleep_point"`` replaces the runs by 0.5 s waits, which
    measures the engine's own overhead and concurrency whatever else loads the machine.
    """
    import subprocess

    grid = [f"geometry.natural_curvature=0.2:0.5:{points}"]
    sets = BENCH_SETS + ["loading.omega=11.0"]
    rows = []

    def summarise(mode, wall, d, load):  # noqa: ANN001
        recs = [json.loads(p.read_text()) for p in (Path(d) / "points").glob("*.json")]
        return {"mode": mode, "wall": wall, "points": len(recs),
                "failed": sum(r["status"] != "ok" for r in recs),
                "work": sum(r["wall_time"] for r in recs),
                "cpu": sum(r.get("cpu_time") or 0.0 for r in recs), "load": load}

    for w in workers_list:
        with tempfile.TemporaryDirectory() as d:
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            run_sweep(scene, grid, sets, solver, workers=w, out=d, mpi="off",
                      evaluate=evaluate)
            rows.append(summarise(f"local x{w}", time.perf_counter() - t0, d, load))
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if with_mpi and mpiexec.exists():
        with tempfile.TemporaryDirectory() as d:
            cmdline = [str(mpiexec), "-n", "2", sys.executable, "-m", "runs.sweep", scene,
                       "--out", d, "--solver", solver, "--quiet",
                       *(["--evaluator", evaluate] if evaluate else []),
                       *sum((["--grid", g] for g in grid), []),
                       *sum((["--set", s] for s in sets), [])]
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            subprocess.run(cmdline, capture_output=True, text=True,
                           cwd=Path(__file__).resolve().parents[1])
            rows.append(summarise("mpiexec -n 2", time.perf_counter() - t0, d, load))
    base = rows[0]["wall"]
    for r in rows:
        r["speedup"] = base / r["wall"]
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runs.sweep", description=__doc__.split("\n\n")[0])
    _add_arguments(ap, scene_required=False)
    ap.add_argument("--benchmark", action="store_true",
                    help="time a fresh sweep at 1 and 2 local workers and under mpiexec -n 2")
    ap.add_argument("--points", type=int, default=4, help="--benchmark: grid points")
    # --benchmark --evaluator runs.sweep:sleep_point: the engine alone (0.5 s waits)
    args = ap.parse_args(argv)
    if args.benchmark:
        rows = benchmark(points=args.points, solver=args.solver or "mol",
                         scene=args.scene or "cantilever_straight", evaluate=args.evaluator)
        print(f"{'mode':14s} {'points':>6s} {'failed':>6s} {'wall [s]':>9s} "
              f"{'points wall [s]':>15s} {'points cpu [s]':>14s} {'speed-up':>9s} "
              f"{'load avg':>9s}")
        for r in rows:
            print(f"{r['mode']:14s} {r['points']:6d} {r['failed']:6d} {r['wall']:9.2f} "
                  f"{r['work']:15.2f} {r['cpu']:14.2f} {r['speedup']:9.2f} {r['load']:9.2f}")
        return 0
    if args.scene is None:
        ap.error("the following arguments are required: scene")
    return cmd(args)


if __name__ == "__main__":
    # run the importable module's main, so pickled tasks name runs.sweep, not __main__
    from runs.sweep import main as _main

    sys.exit(_main())
