"""The point store and the evaluator that a sweep and a bisection share.

A point is a fully resolved scene (base scene + ``--set`` + the point's overrides, defaults filled
in), a solver and an evaluator; ``<hash>`` (:func:`point_hash`) names it stably, so rerunning a
sweep skips every stored point, an interrupted sweep resumes, and a bisection
(``runs.sweep.critical``) and a grid over the same scene share runs. ``DIR/points/<hash>.json``
holds one record per finished point, written atomically; a point whose evaluation raised is stored
as ``status = "failed"`` with the error text.

The default evaluation (:func:`run_point`) runs :func:`runs.run.run_scene` and keeps the
summary's :data:`METRICS`; a custom one is any picklable ``f(scene, solver, run_dir) -> dict``
(or a ``"module:function"`` string).
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import json
import os
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from postprocess.io import atomic_write_text, json_default
from postprocess.safe_io import loads_json, read_regular_file
from runs.errors import SceneError
from runs.run.runner import run_scene
from runs.run.solver import SolverPool
from runs.scene.files import apply_overrides, read_scene_data, resolve_scene_path
from runs.scene.model import Scene
from runs.scene.validate import scene_from_dict

STORE_VERSION = 4
"""Bumped when the meaning of a stored point changes (part of every point's hash).

2: records keep the onset classification (``onset``, ``C_c_buckling``, ...), which
``--criterion onset`` needs, and the arch's snap outcome in both readings; points stored by
version 1 are recomputed.
3: the snap outcome in both readings and whether it is resolved (the integrator changed too).
4: records carry their digest (an edited record is computed again, not believed).
"""

METRICS = (
    "C_c",
    "Omega_c",
    "t_c",
    "direction",
    "Ym_final",
    "snapped",
    "t_end",
    "snapped_first_passage",
    "t_snap",
    "final_well",
    "Ym_post_mean",
    "onset",
    "C_c_buckling",
    "Omega_c_buckling",
    "direction_buckling",
    "C_c_quasistatic",
    "C_star",
    "outcome_resolved",
    "outcome_from",
)
"""What the default evaluation keeps from a run's summary (the snap outcome: arches only; the
onset classification of ``runs.run.onset``: cantilevers only)."""

ERROR_BARS = ("C_c", "Omega_c", "t_c", "t_snap")
"""The headline numbers whose error bars (the run's estimate) a point keeps, as ``<key>_error``.

With them a point keeps ``max_dYm`` (the estimated error its accuracy target is checked
against: max |dYm| over the run, an arch's up to the snap decision), ``accuracy_target`` and
``target_met`` (points stored before these existed lack them: empty cells)."""

Evaluate = Callable[[Scene, str, "Path | None"], dict]


def set_path(data: dict, key: str, value) -> dict:
    """A copy of the nested scene dict with ``key`` (dotted path) set to ``value``."""
    out = copy.deepcopy(data)
    node = out
    parts = key.split(".")
    for i, p in enumerate(parts[:-1]):
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise SceneError(
                f"{'.'.join(parts[: i + 1])}: is {nxt!r}, not a table, so {key} cannot be set"
            )
        node = nxt
    node[parts[-1]] = copy.deepcopy(value)
    return out


def point_data(base: dict, overrides: dict) -> dict:
    """The scene dict of a point: ``base`` with every (dotted key, value) override set."""
    data = base
    for k, v in overrides.items():
        data = set_path(data, k, v)
    return data


def base_scene_data(
    scene: str | Path | Scene | dict | None, sets: Sequence[str] = ()
) -> tuple[dict, str]:
    """(canonical scene dict with defaults filled in, name) of a scene file/name/Scene/dict."""
    if isinstance(scene, Scene):
        if scene.omega_program is not None:
            raise SceneError(
                "sweep: a scene with a Python-supplied Omega(t) cannot be swept "
                "(its program is not part of the scene dict)"
            )
        data, name = scene.to_dict(), scene.name
    elif isinstance(scene, dict):
        data, name = scene, "scene"
    elif scene is None:
        data, name = {}, "scene"
    else:
        data, name = read_scene_data(resolve_scene_path(str(scene)))
    built = scene_from_dict(apply_overrides(data, list(sets)), name=name)
    return built.to_dict(), name


def validate_axes(base: dict, axes: Sequence, name: str = "scene", bisect=None) -> None:
    """Every axis value on its own (other keys at the base scene) must give a valid scene.

    Args:
        base: the base scene dict.
        axes: the ``runs.sweep.grid.Axis`` list.
        name: the scene's name (for messages).
        bisect: a ``runs.sweep.critical.BisectSpec`` whose ends are checked too, or None.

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


def canonical(v) -> str:
    """Compact JSON with sorted keys: the text a point's hash and table cells are made of."""
    return json.dumps(v, sort_keys=True, separators=(",", ":"), default=str)


def evaluator_id(evaluate) -> str:
    """The evaluator's name in a point's hash: "default", the given string or module:qualname."""
    if evaluate is None:
        return "default"
    if isinstance(evaluate, str):
        return evaluate
    return f"{getattr(evaluate, '__module__', '?')}:{getattr(evaluate, '__qualname__', '?')}"


def point_hash(data: dict, solver: str, evaluator: str = "default") -> str:
    """Stable 16-hex-digit name of a point: its resolved scene dict, solver and evaluator."""
    blob = canonical({"v": STORE_VERSION, "solver": solver, "evaluator": evaluator, "scene": data})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


MAX_RECORD_BYTES = 16 * 2**20
"""A point record is a few kB; a larger file is not one a sweep wrote."""


def record_digest(rec: dict) -> str:
    """sha256 of a point record's canonical JSON without its own ``digest`` entry.

    It detects a record damaged or edited since it was written (anyone can recompute it: it
    detects damage, not intent).
    """
    body = {k: v for k, v in rec.items() if k != "digest"}
    return hashlib.sha256(canonical(body).encode()).hexdigest()


class PointStore:
    """``DIR/points/<hash>.json``: one JSON record per finished point, written atomically."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.points = self.root / "points"

    def path(self, h: str) -> Path:
        """The record file of point ``h``."""
        return self.points / f"{h}.json"

    def run_dir(self, h: str) -> Path:
        """The run directory of point ``h`` (written only with keep_runs)."""
        return self.root / "runs" / h

    def get(self, h: str) -> dict | None:
        """The stored record, or None if absent, unreadable or not as it was written.

        A torn write is never seen (records are replaced atomically); a record edited since,
        damaged, nested too deeply or replaced by a link or a FIFO does not match its digest
        or cannot be read: the point is computed again rather than believed.
        """
        try:
            data = read_regular_file(self.path(h), MAX_RECORD_BYTES, follow=False)
            rec = loads_json(data, self.path(h).name) if data is not None else None
        except (OSError, ValueError):
            return None
        if not (isinstance(rec, dict) and rec.get("hash") == h):
            return None
        return rec if rec.get("digest") == record_digest(rec) else None

    def put(self, rec: dict) -> Path:
        """Write via a uniquely named temporary file and ``os.replace`` (atomic on POSIX).

        The record carries its digest (:func:`record_digest`), which :meth:`get` checks.
        """
        self.points.mkdir(parents=True, exist_ok=True)
        path = self.path(rec["hash"])
        rec = json.loads(json.dumps(rec, default=_json_default))  # (as it will read back)
        rec["digest"] = record_digest(rec)
        atomic_write_text(path, json.dumps(rec, indent=1, sort_keys=True) + "\n")
        return path

    def claim(self, h: str, wait: bool = True):
        """The lock under which point ``h`` is computed (``runs.run.filelock.FileLock``)."""
        from runs.run.filelock import FileLock

        self.points.mkdir(parents=True, exist_ok=True)
        return FileLock(self.points / f"{h}.claim", f"sweep point {h}", wait=wait)

    def hashes(self) -> set[str]:
        """The hashes of every stored record."""
        if not self.points.is_dir():
            return set()
        return {p.stem for p in self.points.glob("*.json")}


def _json_default(v):
    """Numpy values as JSON numbers and lists; anything else as its text (a record never fails)."""
    try:
        return json_default(v)
    except TypeError:
        return str(v)


def done(rec: dict | None, retry_failed: bool = False) -> bool:
    """True if a stored record needs no new run (ok, or failed and not to be retried)."""
    return rec is not None and (rec.get("status") == "ok" or not retry_failed)


SOLVERS = SolverPool()
"""This process's solvers, kept from point to point (:class:`runs.run.solver.SolverPool`)."""


def run_point(scene: Scene, solver: str, run_dir: Path | None) -> dict:
    """The default evaluation: :func:`runs.run.run_scene`, then :func:`point_metrics`.

    The points of a process share their solvers' forms (:data:`SOLVERS`).
    """
    res = run_scene(
        scene, solver=solver, out_dir=run_dir, quiet=True, solver_factory=SOLVERS.factory()
    )
    return point_metrics(scene, res.columns, res.summary)


def point_metrics(scene: Scene, columns: dict, summary: dict) -> dict:
    """The record of a run: its summary's :data:`METRICS` and their error bars (:data:`ERROR_BARS`).

    For an arch these include both readings of the snap (``runs.run.outcome.snap_summary``):
    ``snapped`` (settled: the final hold's mean Ym lies in the other well) and
    ``snapped_first_passage``. Arguments: the scene, the run's columns and summary.
    """
    out = {k: summary.get(k) for k in METRICS}
    est, acc = summary.get("estimate") or {}, summary.get("accuracy") or {}
    out.update({f"{k}_error": est.get(k) for k in ERROR_BARS})
    out.update(
        max_dYm=acc.get("estimated_error"),
        accuracy_target=acc.get("target"),
        target_met=acc.get("met"),
    )
    out["solver_wall_time"] = summary.get("wall_time")
    return out


def resolve_evaluate(evaluate) -> Evaluate:
    """The evaluation function: :func:`run_point`, an imported ``module:function`` or as given.

    Raises:
        SceneError: if a ``module:function`` string cannot be imported.
    """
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
    evaluate: Any = None  # None (run_point), "module:function" or a picklable callable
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
                pass  # reported by every point that needs it

    def resolve(self, overrides: dict) -> tuple[str, Scene | None, Exception | None]:
        """(hash, scene or None, the SceneError building it or None)."""
        data = point_data(self.ctx.base, overrides)
        try:
            scene = scene_from_dict(data, name=self.ctx.name)
        except SceneError as exc:
            return point_hash(data, self.ctx.solver, self.eval_id), None, exc
        return point_hash(scene.to_dict(), self.ctx.solver, self.eval_id), scene, None

    def point(self, overrides: dict, wait: bool = True) -> tuple[dict | None, bool]:
        """(record, freshly computed?) of one point.

        The point is computed under its claim (``PointStore.claim``): if another process holds
        it, this waits for it and reads its record (``wait``), or returns ``(None, False)``.
        """
        h, scene, err = self.resolve(overrides)
        rec = self.store.get(h)
        if done(rec, self.ctx.retry_failed):
            # the same resolved scene may have been stored by a sweep with other axes: report
            # it under the overrides asked for now (the file keeps the ones it was run with)
            return dict(rec, overrides=dict(overrides)), False
        claim = self.store.claim(h, wait=True)
        if not claim.try_acquire():
            if not wait:
                return None, False
            claim.acquire()
        try:
            now = self.store.get(h)
            if now is not None and (done(now, self.ctx.retry_failed) or now != rec):
                # stored (or recomputed, with --retry-failed) by the claim's holder meanwhile
                return dict(now, overrides=dict(overrides)), False
            return self._compute(h, scene, err, overrides)
        finally:
            claim.release()

    def _compute(self, h: str, scene, err, overrides: dict) -> tuple[dict, bool]:
        run_dir = self.store.run_dir(h) if self.ctx.keep_runs else None
        t0, c0 = time.perf_counter(), time.process_time()
        result, error = {}, None
        try:
            if err is not None:
                raise err
            result = dict(self.fn(scene, self.ctx.solver, run_dir) or {})
        except Exception as exc:  # noqa: BLE001 - any failure is recorded, the sweep goes on
            error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        rec = {
            "version": STORE_VERSION,
            "hash": h,
            "overrides": dict(overrides),
            "solver": self.ctx.solver,
            "evaluator": self.eval_id,
            "scene": self.ctx.name,
            "status": "ok" if error is None else "failed",
            "error": error,
            "result": result,
            "wall_time": time.perf_counter() - t0,
            "cpu_time": time.process_time() - c0,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "rank": self.ctx.rank,
            "run_dir": str(run_dir) if run_dir is not None else None,
        }
        self.store.put(rec)
        self.fresh += 1
        return rec, True
