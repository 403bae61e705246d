"""Fault and fuzz campaign: bad inputs, damaged files and kills, and what each leaves behind.

    python -m runs.studies.faults            # the campaign, a table of counts
    python -m runs.studies.faults --readme   # ... and write the table into README.md

Every case is tried for real and counted in one of three ways: handled (a valid result, or a
refusal that is a single ``SceneError`` line naming the field, its value and what is allowed,
or a killed run that is complete, resumable or clearly incomplete), a traceback (any other
exception: a bug), or data lost (a finished result changed by a later failure, a file outside
the run directory touched, a resumed run that differs from the uninterrupted one, a sweep point
computed twice, a process left behind). The families:

- ``scene fuzz``: random TOML trees of known and unknown sections, keys and values of every
  type (extreme numbers, NaN, deep nesting) through ``scene_from_dict`` (hypothesis,
  derandomized: the same cases every time);
- ``scene files``: random bytes, text, BOMs, NULs and oversized files through
  ``read_scene_data`` and ``--set`` strings through ``apply_overrides``;
- ``damaged run files``: every way of damaging an interrupted run's checkpoint, summary, CSV,
  PVD, centreline and directories (:data:`CRAFTED`) before ``--resume``;
- ``killed runs``: SIGKILL, SIGTERM or two SIGTERMs at a random moment of ``gyrorod run`` into
  a directory holding a finished run, then ``--resume`` to the end, compared with an
  uninterrupted run bit for bit (FE);
- ``killed sweeps``: SIGKILL or SIGTERM of a 2-worker sweep at a random moment, then a rerun;
  and two sweeps at once on one store;
- ``two writers``, ``tiny disk``: a second run into a busy directory; a run into a 256 kB tmpfs
  (or, where mounting is not permitted, a simulated ENOSPC).

The tests (``tests/test_faults.py``) run the same functions with fewer cases; the README's
table is this module's output.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
S = [
    "discretization.elements=16",
    "discretization.time_step=0.004",
    "loading.hold_time=0.2",
    "loading.omega_e=8",
]
"""The issue's small run (2 s simulated, ~2 s of wall time)."""
SHORT = S + ["output.interval=0.01", "output.frame_interval=0.05"]


@dataclass
class Tally:
    """Counts of one family of cases."""

    family: str
    tried: int = 0
    handled: int = 0
    tracebacks: int = 0
    lost: int = 0
    notes: list = field(default_factory=list)

    def add(self, outcome: str, note: str = "") -> None:
        """Count one case: ``"handled"``, ``"traceback"`` or ``"lost"``."""
        self.tried += 1
        if outcome == "handled":
            self.handled += 1
        elif outcome == "traceback":
            self.tracebacks += 1
        else:
            self.lost += 1
        if outcome != "handled" and note:
            self.notes.append(note)


ONE_LINE = re.compile(r"^[^\n]+$")


def clean_refusal(exc: BaseException) -> bool:
    """A SceneError of one line that names what it refuses (``field: ...``)."""
    from runs.scene import SceneError

    text = str(exc)
    return isinstance(exc, SceneError) and bool(ONE_LINE.match(text)) and ": " in text


# --- scene fuzzing (hypothesis) ------------------------------------------------------------------


def scene_trees():
    """A hypothesis strategy of scene-like nested tables: real sections and keys, plus noise."""
    from hypothesis import strategies as st

    from runs.scene import SECTIONS

    numbers = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, -0.0, 1e-308, 5e-324, 1e308, -1e308, 1e6, 1e-6, 2.0, 0.5, -1.0]),
        st.integers(min_value=-(2**63), max_value=2**63 - 1),
        st.sampled_from([0, 1, 2, 3, 16, 100, 2000, 8000, 8001, 10**9]),
    )
    scalars = st.one_of(
        numbers,
        st.booleans(),
        st.text(max_size=12),
        st.sampled_from(
            [
                "fe",
                "mol",
                "arch",
                "cantilever",
                "protocol",
                "constant",
                "samples",
                "python",
                "midpoint",
                "ascii:/tmp/x",
                "timeseries",
                "vtu",
            ]
        ),
    )
    values = st.recursive(
        scalars,
        lambda inner: st.one_of(
            st.lists(inner, max_size=4),
            st.dictionaries(
                st.sampled_from(["inner", "outer", "s", "values", "x"]) | st.text(max_size=6),
                inner,
                max_size=3,
            ),
        ),
        max_leaves=8,
    )
    keys = {
        name: [f.name for f in __import__("dataclasses").fields(cls)] + ["bogus"]
        for name, cls in SECTIONS.items()
    }
    petsc = st.dictionaries(
        st.sampled_from(
            [
                "snes_rtol",
                "pc_type",
                "pc_python_type",
                "snes_monitor",
                "options_file",
                "ksp_view",
                "snes_max_it",
                "mat_mumps_icntl_14",
                "bogus",
            ]
        ),
        scalars,
        max_size=3,
    )

    def section(name):
        ks = st.sampled_from(keys[name])
        tab = st.dictionaries(ks, values, max_size=4)
        if name == "solver":
            tab = st.one_of(tab, st.fixed_dictionaries({}, optional={"petsc": petsc}))
        return tab

    sections = st.fixed_dictionaries({}, optional={n: section(n) for n in SECTIONS})
    # a valid scene with one to three keys changed: reaches the checks behind the first key
    # (consistency, dimensionless groups, run size) that random trees rarely get past
    from runs.scene import Scene

    base = Scene().to_dict()
    paths = [(sec, k) for sec, tab in base.items() for k in tab]
    extremes = st.one_of(
        numbers,
        st.floats(min_value=-1e3, max_value=1e3),
        scalars,
        st.floats(min_value=1e-9, max_value=1e9),
    )

    def perturb(changes):
        tree = {sec: dict(tab) for sec, tab in base.items()}
        for (sec, k), v in changes:
            tree[sec][k] = v
        return tree

    perturbed = st.lists(st.tuples(st.sampled_from(paths), extremes), min_size=1, max_size=3).map(
        perturb
    )
    return st.one_of(
        perturbed,
        perturbed,
        sections,
        st.dictionaries(st.text(max_size=8), values, max_size=3),
        values,
    )


def fuzz_scenes(tally: Tally, examples: int) -> None:
    """Random scene trees through ``scene_from_dict``: a Scene or one clean SceneError."""
    from hypothesis import HealthCheck, given, settings

    from runs.scene import Scene, scene_from_dict

    @settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(scene_trees())
    def case(tree):
        try:
            sc = scene_from_dict(tree)
            tally.add("handled" if isinstance(sc, Scene) else "traceback", repr(tree)[:200])
        except Exception as exc:  # noqa: BLE001 - counted
            tally.add(
                "handled" if clean_refusal(exc) else "traceback",
                f"{type(exc).__name__}: {exc} <- {repr(tree)[:200]}",
            )

    case()


def fuzz_scene_files(tally: Tally, examples: int) -> None:
    """Random bytes and texts as scene files, and random ``--set`` strings."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from runs.scene import apply_overrides, load_scene, read_scene_data, scene_from_dict

    base = (ROOT / "runs" / "scenes" / "cantilever_straight.toml").read_bytes()
    tmp = Path(tempfile.mkdtemp(prefix="gyrorod-fuzz-"))
    contents = st.one_of(
        st.binary(max_size=300),
        st.text(max_size=300).map(lambda t: t.encode("utf-8", "surrogatepass")),
        st.sampled_from(
            [
                b"\xef\xbb\xbf" + base,
                base.replace(b"\n", b"\r\n"),
                b"\x00" * 10,
                base[:57],
                b"[material\n",
                b"a = " + b"[" * 2000 + b"]" * 2000,
                b"\xff\xfe" + base,
                base + b"\n[material]\n",
            ]
        ),
        st.binary(max_size=40).map(lambda b: base[:200] + b + base[200:]),
    )
    sets = st.lists(
        st.one_of(
            st.text(max_size=30),
            st.sampled_from(
                [
                    "geometry.length=1e308",
                    "a.b=c",
                    "=",
                    "x",
                    "loading.omega_e=[[[",
                    "solver.petsc.pc_type='python'",
                    "geometry.thickness={inner=1,outer=2}",
                    "output.fields=[]",
                    "material=3",
                    "material.youngs_modulus.x=1",
                ]
            ),
        ),
        max_size=3,
    )

    @settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(contents, sets)
    def case(data, overrides):
        path = tmp / "scene.toml"
        path.write_bytes(data)
        try:
            raw, _ = read_scene_data(path)
            scene_from_dict(apply_overrides(raw, overrides))
            tally.add("handled")
        except Exception as exc:  # noqa: BLE001 - counted
            tally.add(
                "handled" if clean_refusal(exc) else "traceback",
                f"{type(exc).__name__}: {exc} <- {data[:80]!r} {overrides!r}",
            )

    try:
        case()
        # a 50 MB file: refused by its size without reading it all
        big = tmp / "big.toml"
        with open(big, "wb") as f:
            f.truncate(50 * 2**20)
        try:
            load_scene(big)
            tally.add("traceback", "a 50 MB scene file was accepted")
        except Exception as exc:  # noqa: BLE001 - counted
            tally.add("handled" if clean_refusal(exc) else "traceback", str(exc))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --- runs on the command line ------------------------------------------------------------------


def gyrorod(*args: str, timeout: float = 300.0, **kw) -> subprocess.CompletedProcess:
    """``python -m runs.cli ARGS`` in a fresh process (exit code and output)."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "runs.cli", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


def start(*args: str) -> subprocess.Popen:
    """``python -m runs.cli ARGS`` started in the background (its own process group)."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.Popen(
        [sys.executable, "-m", "runs.cli", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def sets(values) -> list[str]:
    """``--set`` arguments for a list of overrides."""
    return [a for v in values for a in ("--set", v)]


def digest(d: Path) -> dict:
    """{relative path: sha256} of every file under ``d`` (summary.json: without wall times)."""
    out = {}
    for p in sorted(Path(d).rglob("*")):
        if p.is_file():
            data = p.read_bytes()
            if p.name == "summary.json":
                s = json.loads(data)
                for k in ("wall_time", "solver_stats", "resumed_from"):
                    s.pop(k, None)
                data = json.dumps(s, sort_keys=True).encode()
            out[str(p.relative_to(d))] = hashlib.sha256(data).hexdigest()
    return out


def data_files(d: Path) -> dict:
    """The data a run produces (CSV bytes, centreline arrays), for comparisons across runs."""
    out = {"timeseries.csv": hashlib.sha256((d / "timeseries.csv").read_bytes()).hexdigest()}
    with np.load(d / "centreline.npz") as f:
        out["centreline"] = hashlib.sha256(
            b"".join(np.ascontiguousarray(f[k]).tobytes() for k in sorted(f.files))
        ).hexdigest()
    return out


def stopping_solver(make_solver: Callable, k_stop: int) -> Callable:
    """``make_solver`` whose solvers ask the run to stop after output k_stop + 1.

    As the CLI's signal handler does: the run ends after writing that output.
    """
    from runs import runner

    def make(*a, **k):
        s = make_solver(*a, **k)
        solve = s.solve

        def cut(times, resume=None):
            for item in solve(times, resume=resume):
                yield item
                if item[0] == k_stop:
                    runner.request_stop()

        s.solve = cut
        return s

    return make


def interrupted_run(where: Path, extra=()) -> Path:
    """A finished run in ``where/D`` and an interrupted rerun of it in ``where/D.partial``."""
    from runs import runner
    from runs.scene import SCENES_DIR, load_scene

    sc = load_scene(SCENES_DIR / "cantilever_straight.toml", [*SHORT, *extra])
    d = where / "D"
    runner.run_scene(sc, "fe", d, quiet=True)
    real = runner.make_solver
    runner.make_solver = stopping_solver(real, 12)
    try:
        runner.run_scene(sc, "fe", d, quiet=True)
    except KeyboardInterrupt:
        pass
    finally:
        runner.make_solver = real
    return d


def _write(p: Path, data: bytes) -> None:
    p.unlink(missing_ok=True)
    p.write_bytes(data)


def _link(p: Path, target: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    else:
        p.unlink(missing_ok=True)
    p.symlink_to(target)


def _npz(p: Path, **arrays) -> None:
    p.unlink(missing_ok=True)
    with open(p, "wb") as f:
        np.savez(f, **arrays)


def _edit_checkpoint(p: Path, change: Callable[[dict], None]) -> None:
    with np.load(p, allow_pickle=False) as f:
        a = {k: f[k] for k in f.files}
    change(a)
    _npz(p, **a)


CRAFTED: dict[str, Callable[[Path, Path], None]] = {
    # (partial directory, a victim directory outside the run) -> damage
    "checkpoint: empty": lambda d, v: _write(d / "checkpoint.npz", b""),
    "checkpoint: random bytes": lambda d, v: _write(d / "checkpoint.npz", os.urandom(2000)),
    "checkpoint: truncated": lambda d, v: _write(
        d / "checkpoint.npz", (d / "checkpoint.npz").read_bytes()[:300]
    ),
    "checkpoint: object array (pickle)": lambda d, v: _npz(
        d / "checkpoint.npz", **{"run.k": np.array([{"x": 1}], dtype=object)}
    ),
    "checkpoint: keys missing": lambda d, v: _npz(d / "checkpoint.npz", x=np.zeros(3)),
    "checkpoint: k edited (digest)": lambda d, v: _edit_checkpoint(
        d / "checkpoint.npz", lambda a: a.update({"run.k": np.asarray(3)})
    ),
    "checkpoint: state edited, digest dropped": lambda d, v: _edit_checkpoint(
        d / "checkpoint.npz", lambda a: (a.pop("digest"), a.update({"solver.w": np.zeros(5)}))
    ),
    "checkpoint: k out of range, digest dropped": lambda d, v: _edit_checkpoint(
        d / "checkpoint.npz", lambda a: (a.pop("digest"), a.update({"run.k": np.asarray(10**9)}))
    ),
    "checkpoint: a symlink": lambda d, v: _link(d / "checkpoint.npz", v / "victim.npz"),
    "checkpoint: a FIFO": lambda d, v: (
        (d / "checkpoint.npz").unlink(),
        os.mkfifo(d / "checkpoint.npz"),
    ),
    "summary: not JSON": lambda d, v: _write(d / "summary.json", b"{not json"),
    "summary: a list": lambda d, v: _write(d / "summary.json", b"[1, 2]"),
    "summary: binary": lambda d, v: _write(d / "summary.json", os.urandom(500)),
    "summary: missing": lambda d, v: (d / "summary.json").unlink(),
    "summary: a symlink": lambda d, v: _link(d / "summary.json", v / "victim.txt"),
    "timeseries: NUL bytes": lambda d, v: _write(d / "timeseries.csv", b"\x00" * 4000),
    "timeseries: rows removed": lambda d, v: _write(
        d / "timeseries.csv", b"".join((d / "timeseries.csv").read_bytes().splitlines(True)[:4])
    ),
    "timeseries: other header": lambda d, v: _write(d / "timeseries.csv", b"a,b\n1,2\n"),
    "timeseries: values garbled": lambda d, v: _write(
        d / "timeseries.csv", (d / "timeseries.csv").read_bytes().replace(b"e-", b"x-")
    ),
    "timeseries: a symlink": lambda d, v: _link(d / "timeseries.csv", v / "victim.txt"),
    "pvd: not XML": lambda d, v: _write(d / "rod.pvd", b"<VTKFile><Collection>"),
    "pvd: ../../etc/passwd entry": lambda d, v: _write(
        d / "rod.pvd",
        (
            b'<?xml version="1.0"?><VTKFile type="Collection"><Collection>'
            b'<DataSet timestep="0" file="../../../../etc/passwd"/></Collection></VTKFile>'
        ),
    ),
    "pvd: absolute entry": lambda d, v: _write(
        d / "rod.pvd",
        (
            b'<VTKFile><Collection><DataSet timestep="0" file="'
            + str(v / "victim.txt").encode()
            + b'"/></Collection></VTKFile>'
        ),
    ),
    "pvd: NaN timestep": lambda d, v: _write(
        d / "rod.pvd",
        (
            b'<VTKFile><Collection><DataSet timestep="nan" file="frames/rod_000000.vtu"/>'
            b"</Collection></VTKFile>"
        ),
    ),
    "frames: a symlink to another directory": lambda d, v: _link(d / "frames", v),
    "centreline part: random bytes": lambda d, v: _write(d / "centreline.part", os.urandom(1001)),
    "centreline part: a symlink": lambda d, v: _link(d / "centreline.part", v / "victim.txt"),
    "scene.toml: a symlink": lambda d, v: _link(d / "scene.toml", v / "victim.txt"),
    "scene.toml: binary": lambda d, v: _write(d / "scene.toml", os.urandom(300)),
}
"""Every way of damaging an interrupted run tried before ``--resume``."""


def crafted_files(tally: Tally, names=None) -> None:
    """Damage an interrupted run (:data:`CRAFTED`) and resume it.

    Each must give one clean refusal, or a correct resume; the finished run beside it and the
    victim files outside never change.
    """
    from runs import runner
    from runs.rundir import RunDirectory

    for name in names or list(CRAFTED):
        with tempfile.TemporaryDirectory(prefix="gyrorod-crafted-") as tmp:
            tmp = Path(tmp)
            d = interrupted_run(tmp)
            part = RunDirectory(d).partial
            victim = tmp / "victim"
            victim.mkdir()
            (victim / "victim.txt").write_text("keep me\n")
            (victim / "rod_000003.vtu").write_text("not a frame of the run\n")
            _npz(victim / "victim.npz", x=np.arange(3.0))
            before, vbefore, want = digest(d), digest(victim), data_files(d)
            CRAFTED[name](part, victim)
            try:
                runner.resume_run(d, quiet=True)
                # a damage the resume could live with: then its data must be the
                # uninterrupted run's (D held that very run)
                outcome, note = "handled", ""
                if data_files(d) != want:
                    outcome, note = "lost", f"{name}: resumed into different data"
                before = digest(d)
            except Exception as exc:  # noqa: BLE001 - counted
                outcome = "handled" if clean_refusal(exc) else "traceback"
                note = f"{name}: {type(exc).__name__}: {exc}"
            if digest(d) != before or digest(victim) != vbefore:
                outcome, note = "lost", f"{name}: a finished or outside file changed"
            tally.add(outcome, note)


def _wait_for(pred: Callable[[], bool], timeout: float) -> bool:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def killed_runs(tally: Tally, trials: int, seed: int = 12) -> None:
    """Kill ``gyrorod run`` into a directory holding a finished run, at random moments.

    Afterwards the finished run must be unchanged (or, if the rerun completed, replaced by an
    identical one), the staging directory complete, resumable or clearly incomplete (its
    summary names why it stopped), and ``--resume`` (or a fresh run) must end with the
    uninterrupted run's data, bit for bit.
    """
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="gyrorod-kill-") as tmp:
        tmp = Path(tmp)
        ref = tmp / "ref"
        r = gyrorod("run", "cantilever_straight", *sets(SHORT), "--out", str(ref), "--quiet")
        assert r.returncode == 0, r.stderr
        want = data_files(ref)
        for i in range(trials):
            d = tmp / f"D{i}"
            shutil.copytree(ref, d)
            old = digest(d)
            how = rng.choice(["SIGKILL", "SIGTERM", "SIGTERM twice", "SIGKILL"])
            delay = rng.uniform(0.3, 4.0)
            p = start("run", "cantilever_straight", *sets(SHORT), "--out", str(d), "--quiet")
            time.sleep(delay)
            if how == "SIGKILL":
                p.send_signal(signal.SIGKILL)
            else:
                p.send_signal(signal.SIGTERM)
                if how == "SIGTERM twice":
                    time.sleep(rng.uniform(0.0, 0.3))
                    with contextlib.suppress(ProcessLookupError):
                        p.send_signal(signal.SIGTERM)
            _, err = p.communicate(timeout=120)
            note = f"{how} after {delay:.2f} s (rc {p.returncode}): "
            tally.add(*_check_killed(d, old, want, p.returncode, err, note))


def _check_killed(d: Path, old: dict, want: dict, rc: int, err: str, note: str):
    from runs.rundir import RunDirectory, classify, read_state, resumable

    part = RunDirectory(d).partial
    if "Traceback" in err:
        return "traceback", note + err[-300:]
    now = digest(d) if d.exists() else {}
    if now != old and not (d.exists() and data_files(d) == want and read_state(d).get("complete")):
        return "lost", note + "the finished run changed"
    if classify(part) == "run":
        s = read_state(part)
        if not s.get("complete") and not s.get("error"):
            return "lost", note + "staging summary names no error"
    if resumable(part):
        r = gyrorod("run", "--resume", str(d), "--quiet")
        if r.returncode != 0:
            return (
                "traceback" if "Traceback" in r.stderr else "lost"
            ), note + "resume failed: " + r.stderr[-300:]
    elif classify(part) == "run" and read_state(part).get("complete"):
        RunDirectory(d).__enter__().__exit__()  # the next writer promotes it
    else:
        r = gyrorod("run", "cantilever_straight", *sets(SHORT), "--out", str(d), "--quiet")
        if r.returncode != 0:
            return "lost", note + "a fresh run failed: " + r.stderr[-300:]
    if data_files(d) != want or os.path.lexists(part):
        return "lost", note + "the resumed run differs from the uninterrupted one"
    return "handled", ""


def _descendants(pid: int) -> set[int]:
    """Every process whose chain of parents leads to ``pid`` (from /proc)."""
    parents = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text()
                parents[int(p.name)] = int(stat.rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = set(), [pid]
    while todo:
        q = todo.pop()
        kids = [c for c, pp in parents.items() if pp == q]
        out.update(kids)
        todo.extend(kids)
    return out


def _alive(pids) -> set[int]:
    alive = set()
    for q in pids:
        try:
            with open(f"/proc/{q}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.add(q)
        except OSError:
            pass
    return alive


SWEEP = [
    "--solver",
    "mol",
    "--set",
    "loading.kind='constant'",
    "--set",
    "loading.duration=0.2",
    "--set",
    "discretization.elements=10",
    "--set",
    "output.fields=['timeseries']",
    "--grid",
    "loading.omega=5:12:8",
    "--workers",
    "2",
    "--keep-runs",
    "--quiet",
    "--evaluator",
    "tests.test_sweep:marking_run_point",
]


def _marks(out: Path) -> dict:
    counts: dict = {}
    d = out / "marks"
    for p in d.iterdir() if d.exists() else ():
        counts[p.name.split("-")[0]] = counts.get(p.name.split("-")[0], 0) + 1
    return counts


def killed_sweeps(tally: Tally, trials: int, seed: int = 7) -> None:
    """Kill a 2-worker sweep at a random moment, then check it and rerun it.

    No process of it may be left, every stored record must be whole, and a rerun must finish
    the grid computing only the points not stored (the marks count evaluations).
    """
    rng = random.Random(seed)
    for _ in range(trials):
        with tempfile.TemporaryDirectory(prefix="gyrorod-sweepkill-") as tmp:
            out = Path(tmp) / "sw"
            how = rng.choice(["SIGKILL", "SIGTERM"])
            delay = rng.uniform(1.0, 6.0)
            p = start("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
            time.sleep(delay)
            family = _descendants(p.pid)
            p.send_signal(signal.SIGKILL if how == "SIGKILL" else signal.SIGTERM)
            _, err = p.communicate(timeout=120)
            note = f"{how} after {delay:.2f} s (rc {p.returncode}): "
            left = family and not _wait_for(lambda f=family: not _alive(f), 10.0)
            if left:
                for q in _alive(family):  # (ours: started by this campaign)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(q, signal.SIGKILL)
                tally.add("lost", note + f"{len(family)} processes left running")
                continue
            if "Traceback" in err:
                tally.add("traceback", note + err[-300:])
                continue
            stored = set()
            for f in (out / "points").glob("*.json"):
                rec = json.loads(f.read_text())
                if rec.get("status") != "ok":
                    tally.add("lost", note + f"stored record {f.name} not ok")
                    break
                stored.add(f.stem)
            else:
                before = _marks(out)
                r = gyrorod("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
                after = _marks(out)
                again = [h for h in stored if after.get(h, 0) != before.get(h, 0)]
                if r.returncode != 0 or again or len(list((out / "points").glob("*.json"))) != 8:
                    tally.add("lost", note + f"rerun rc {r.returncode}, recomputed {again}")
                else:
                    tally.add("handled")


def two_sweeps(tally: Tally) -> None:
    """Two sweeps at once on one store: every point is computed exactly once."""
    with tempfile.TemporaryDirectory(prefix="gyrorod-2sweeps-") as tmp:
        out = Path(tmp) / "sw"
        a = start("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
        b = start("sweep", "cantilever_straight", *SWEEP, "--out", str(out))
        ea, eb = a.communicate(timeout=300)[1], b.communicate(timeout=300)[1]
        m = _marks(out)
        if a.returncode or b.returncode:
            tally.add(
                "traceback" if "Traceback" in ea + eb else "lost",
                f"rc {a.returncode}/{b.returncode}: {(ea + eb)[-300:]}",
            )
        elif len(m) != 8 or any(v != 1 for v in m.values()):
            tally.add("lost", f"evaluations per point {sorted(m.values())}")
        else:
            tally.add("handled")


def two_writers(tally: Tally) -> None:
    """A second ``gyrorod run`` into a directory being written.

    It gets one line and exit 2, and the first run's data stay complete and sound; with
    --wait the second runs after the first.
    """
    with tempfile.TemporaryDirectory(prefix="gyrorod-writers-") as tmp:
        d = Path(tmp) / "D"
        first = start(
            "run",
            "cantilever_straight",
            *sets(S),
            "--set",
            "loading.hold_time=4",
            "--out",
            str(d),
            "--quiet",
        )
        if not _wait_for(lambda: os.path.exists(str(d) + ".lock"), 60):
            tally.add("lost", "the first run never took the lock")
            return
        second = gyrorod("run", "cantilever_straight", *sets(S), "--out", str(d), "--quiet")
        waiting = start(
            "run", "cantilever_straight", *sets(SHORT), "--out", str(d), "--quiet", "--wait"
        )
        first.communicate(timeout=300)
        _, werr = waiting.communicate(timeout=300)
        lines = second.stderr.strip().splitlines()
        ok = (
            second.returncode == 2
            and len(lines) == 1
            and "another gyrorod process" in lines[0]
            and first.returncode == 0
            and waiting.returncode == 0
        )
        from postprocess.io import read_summary, read_timeseries

        ts = read_timeseries(d)
        ok = ok and bool(np.all(np.diff(ts["t"]) > 0)) and read_summary(d)["complete"]
        tally.add(
            "handled" if ok else "lost",
            f"rc {second.returncode}: {second.stderr}"
            f" / first {first.returncode} / waiting {waiting.returncode}: {werr[-200:]}",
        )


@contextlib.contextmanager
def tiny_tmpfs(size: str = "256k"):
    """A tmpfs of ``size`` mounted on a fresh directory, or None if mounting is not permitted."""
    d = Path(tempfile.mkdtemp(prefix="gyrorod-tiny-"))
    ok = False
    if hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount"):
        ok = (
            subprocess.run(
                ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)], capture_output=True
            ).returncode
            == 0
        )
    try:
        yield d if ok else None
    finally:
        if ok:
            subprocess.run(["umount", "-l", str(d)], capture_output=True)
        shutil.rmtree(d, ignore_errors=True)


def tiny_disk(tally: Tally) -> None:
    """Runs into a tmpfs that is too small, or that fills up while the run goes.

    Too small for the estimated files: refused in one line, exit 2, nothing written. Filled
    during the run: exit 4 and one line (plus where the files are), nothing touched but the
    run's staging directory, no temporary files left, the summary naming an error; once space
    is freed, ``--resume`` completes the run with the uninterrupted run's data.
    """
    with tiny_tmpfs("64k") as mnt:
        if mnt is None:
            tally.add("handled" if _simulated_enospc() else "lost", "simulated ENOSPC")
            return
        r = gyrorod("run", "cantilever_straight", *sets(SHORT), "--out", str(mnt / "D"), "--quiet")
        tally.add(
            "handled"
            if r.returncode == 2
            and len(r.stderr.strip().splitlines()) == 1
            and "GB free" in r.stderr
            and not os.listdir(mnt)
            else "lost",
            f"too small: rc {r.returncode}: {r.stderr[-300:]}",
        )
    with tiny_tmpfs("8m") as mnt:
        d = mnt / "D"
        part = Path(str(d) + ".partial")
        long = [*SHORT, "loading.hold_time=3.0"]
        p = start("run", "cantilever_straight", *sets(long), "--out", str(d), "--quiet")
        _wait_for(lambda: (part / "checkpoint.npz").exists(), 120)
        filler = mnt / "filler"
        with contextlib.suppress(OSError), open(filler, "wb", buffering=0) as f:
            while True:  # take every block left
                f.write(b"\0" * 65536)
                f.flush()
        _, err = p.communicate(timeout=300)
        lines = err.strip().splitlines()
        temps = [q.name for q in part.rglob("*.tmp")] if part.exists() else []
        summ = {}
        with contextlib.suppress(OSError, ValueError):
            summ = json.loads((part / "summary.json").read_text())
        ok = (
            p.returncode == 4
            and "No space left" in err
            and "Traceback" not in err
            and not temps
            and bool(summ.get("error"))
            and len(lines) == 2
            and not d.exists()
        )
        filler.unlink()
        if ok:
            r2 = gyrorod("run", "--resume", str(d), "--quiet")
            ref = mnt / "ref"
            r3 = gyrorod("run", "cantilever_straight", *sets(long), "--out", str(ref), "--quiet")
            ok = r2.returncode == 0 and r3.returncode == 0 and data_files(d) == data_files(ref)
        tally.add(
            "handled" if ok else "lost",
            f"filled: rc {p.returncode}: {err[-300:]} "
            f"temps {temps} summary error {summ.get('error')!r}",
        )


def full_after(rows: int) -> Callable:
    """A ``TimeseriesWriter.write`` that raises ENOSPC after ``rows`` rows (a disk filling up)."""
    from postprocess import io

    real = io.TimeseriesWriter.write
    count = [0]

    def write(self, row):
        count[0] += 1
        if count[0] > rows:
            raise OSError(errno.ENOSPC, "No space left on device", "timeseries.csv")
        real(self, row)

    return write


def _simulated_enospc() -> bool:
    """ENOSPC raised by the CSV writer after 40 rows: the run ends with the error recorded."""
    from postprocess import io
    from runs import runner
    from runs.scene import SCENES_DIR, load_scene

    real = io.TimeseriesWriter.write
    io.TimeseriesWriter.write = full_after(40)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            d = Path(tmp) / "D"
            sc = load_scene(SCENES_DIR / "cantilever_straight.toml", SHORT)
            try:
                runner.run_scene(sc, "fe", d, quiet=True)
                return False
            except OSError:
                s = json.loads((Path(str(d) + ".partial") / "summary.json").read_text())
                return "No space left" in (s.get("error") or "") and not d.exists()
    finally:
        io.TimeseriesWriter.write = real


FAMILIES = (
    "scene fuzz",
    "scene files",
    "damaged run files",
    "killed runs",
    "killed sweeps",
    "two sweeps on one store",
    "two writers",
    "tiny disk",
)


def campaign(quick: bool = False) -> list[Tally]:
    """Run every family (fewer cases with ``quick``); returns their tallies."""
    n = 40 if quick else 1
    out = [Tally(f) for f in FAMILIES]
    fuzz_scenes(out[0], 2000 // n * (1 if not quick else 4))
    fuzz_scene_files(out[1], 1000 // n * (1 if not quick else 4))
    crafted_files(out[2])
    killed_runs(out[3], 3 if quick else 16)
    killed_sweeps(out[4], 1 if quick else 6)
    two_sweeps(out[5])
    two_writers(out[6])
    tiny_disk(out[7])
    return out


def table(tallies: list[Tally]) -> str:
    """The README's table of counts."""
    rows = [
        "| family | cases tried | handled (valid, refused in one line, resumable) | "
        "tracebacks | data lost |",
        "|---|---|---|---|---|",
    ]
    for t in tallies:
        rows.append(f"| {t.family} | {t.tried} | {t.handled} | {t.tracebacks} | {t.lost} |")
    tot = [sum(getattr(t, k) for t in tallies) for k in ("tried", "handled", "tracebacks", "lost")]
    rows.append(f"| **all** | **{tot[0]}** | **{tot[1]}** | **{tot[2]}** | **{tot[3]}** |")
    return "\n".join(rows)


def write_readme(text: str, readme: Path = ROOT / "README.md") -> None:
    """Put ``text`` between the README's ``faults:start`` / ``faults:end`` markers."""
    a, b = "<!-- faults:start -->\n", "<!-- faults:end -->"
    s = readme.read_text()
    readme.write_text(s.split(a)[0] + a + text + "\n" + b + s.split(b, 1)[1])


def main(argv=None) -> int:
    """Run the campaign and print (``--readme``: also write) the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases (the tests' size)")
    ap.add_argument("--readme", action="store_true", help="write the table into README.md")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    tallies = campaign(args.quick)
    text = table(tallies)
    print(text)
    for t in tallies:
        for note in t.notes[:5]:
            print(f"  {t.family}: {note}", file=sys.stderr)
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.readme:
        write_readme(text)
    return 0 if not any(t.tracebacks or t.lost for t in tallies) else 1


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "CRAFTED",
    "FAMILIES",
    "Tally",
    "campaign",
    "clean_refusal",
    "crafted_files",
    "fuzz_scene_files",
    "fuzz_scenes",
    "killed_runs",
    "killed_sweeps",
    "table",
    "tiny_disk",
    "two_sweeps",
    "two_writers",
]
