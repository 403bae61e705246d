"""Property-based fuzzing of every input gyrorod takes (issue 25): scenes, --set, API, run files.

    python tests/fuzz_round2.py                      # the long campaign (every family)
    python tests/fuzz_round2.py --examples 20 --only api-replace run-files

The properties, for every case: no traceback, an exit code of the README's table, nothing
written outside the run directory (a victim folder beside it and the rest of the tree are
compared before and after), no hang (a wall-clock limit per case; a run that is making
progress when it expires is counted as slow, not as a hang), and, for a damaged run that is
resumed anyway, the uninterrupted run's answer (anything else is data lost). A refusal must be
one line (no control characters, at most 1000 characters) naming what it refuses.

Families (each a hypothesis strategy, derandomized: the same cases every time):

- ``scene-trees``: nested tables through ``scene_from_dict``: real sections and keys with values
  of every type and size (400- and 5000-digit integers, NaN, deep nesting, 10^5-character
  strings, control characters and non-string keys);
- ``set-strings``: ``--set`` texts through ``apply_overrides`` and ``scene_from_dict``;
- ``api-replace``: a valid Scene edited with ``dataclasses.replace``: ``run_scene`` must refuse
  exactly what ``scene_from_dict`` refuses for the same values, before any solver is made;
- ``api-program``: ``Scene.with_program`` with random programs, durations and breakpoints: a
  Scene whose scene.toml ``scene_from_dict`` accepts, or one SceneError;
- ``cli-set``: ``gyrorod run`` of a short scene with one fuzzed ``--set``;
- ``run-files``: one file of an interrupted or finished run damaged (bytes, truncation, edits of
  JSON or npz entries with the digest recomputed, links, FIFOs, deep JSON), then ``gyrorod run
  --resume`` or ``gyrorod render``;
- ``sweep-points``: a stored sweep point damaged, then the sweep rerun;
- ``signals-companions``, ``signals-render``: SIGTERM, SIGINT, two SIGTERMs or SIGKILL at a
  random moment of a run's companion runs (into a directory holding the same finished run) or
  of ``gyrorod render``; then the run must resume to the uninterrupted data, and the render
  must leave the run's files as they were and no partial movie under the requested name.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import support_probe as sp  # noqa: E402

OUTCOMES = ("handled", "traceback", "hang", "lost", "slow")


@dataclass
class Tally:
    """Counts of one family: tried, handled, tracebacks, hangs, data lost (and slow runs)."""

    family: str
    counts: dict = field(default_factory=lambda: dict.fromkeys(OUTCOMES, 0))
    notes: list = field(default_factory=list)
    seconds: float = 0.0

    def add(self, outcome: str, note: str = "") -> None:
        self.counts[outcome] += 1
        if outcome not in ("handled", "slow") and note:
            self.notes.append(note[:600])

    @property
    def tried(self) -> int:
        return sum(self.counts.values())

    def row(self) -> str:
        c = self.counts
        return (
            f"| {self.family} | {self.tried} | {c['handled'] + c['slow']} | {c['traceback']} | "
            f"{c['hang']} | {c['lost']} |"
        )


def show(x, n: int = 200) -> str:
    """``repr(x)`` cut to ``n`` characters (an int beyond the int-string limit has no repr)."""
    try:
        return repr(x)[:n]
    except ValueError:
        return f"<{type(x).__name__} beyond the int-string limit>"


def one_line(text: str) -> bool:
    """A refusal a user can read: one line, no control characters, at most 1000 characters."""
    return (
        bool(text)
        and len(text) <= 1000
        and all(ch.isprintable() or ch == " " for ch in text)
        and ": " in text
    )


def _settings(examples: int):
    from hypothesis import HealthCheck, settings

    return settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )


class _Alarm(Exception):
    pass


def _alarm(signum, frame):
    raise _Alarm


def _bounded(call: Callable, seconds: int):
    """``call()`` with a SIGALRM after ``seconds`` (raises _Alarm: counted as a hang)."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        return call()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# --- strategies ------------------------------------------------------------------------------


def values():
    """Scalars and containers of every kind and size, and the extremes the probe found."""
    from hypothesis import strategies as st

    numbers = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(),
        st.sampled_from(
            [
                0,
                -1,
                2,
                10**400,
                -(10**400),
                1e-308,
                5e-324,
                1e308,
                -1e308,
                1e-300,
                1e6,
                1e23,
                2**63,
                float("nan"),
            ]
        ),
    )
    # (5000 digits: made by a map, since no repr of it exists within the int-string limit)
    numbers = numbers | st.just(5000).map(lambda n: BigInt(7 * (10**n - 1) // 9))
    texts = st.one_of(
        st.text(max_size=20),
        st.sampled_from(["auto", "fe", "mol", "python", "ascii:/tmp/x", "a\nb", "\x1b[31m", ""]),
        st.integers(min_value=10**4, max_value=10**5).map(lambda n: "x" * n),
    )
    scalars = st.one_of(numbers, st.booleans(), texts)
    return st.recursive(
        scalars,
        lambda inner: st.one_of(
            st.lists(inner, max_size=4),
            st.dictionaries(
                st.one_of(
                    st.sampled_from(["inner", "outer", "s", "values"]),
                    st.text(max_size=6),
                ),
                inner,
                max_size=3,
            ),
        ),
        max_leaves=6,
    ) | st.integers(min_value=20, max_value=150).map(lambda n: _nested(n))


class BigInt(int):
    """An int beyond the int-string limit, with a repr (hypothesis prints every example)."""

    def __repr__(self) -> str:
        return f"<int of {self.bit_length()} bits>"


def _nested(depth: int):
    v: object = 1
    for _ in range(depth):
        v = [v]
    return v


def scene_trees():
    """Scene-like tables: a valid scene with keys changed, or noise, or odd keys."""
    from hypothesis import strategies as st

    from runs.scene import SECTIONS, Scene

    base = Scene().to_dict()
    paths = [(sec, k) for sec, tab in base.items() for k in tab] + [
        ("solver", "petsc"),
        ("geometry", "bogus"),
    ]

    def perturb(changes):
        tree = {sec: dict(tab) for sec, tab in base.items()}
        for (sec, k), v in changes:
            tree[sec][k] = v
        return tree

    odd_keys = st.one_of(
        st.integers(),
        st.none(),
        st.sampled_from(["len\ngth", "\x00", "geometry ", "x" * 10000]),
        st.text(max_size=8),
    )
    return st.one_of(
        st.lists(st.tuples(st.sampled_from(paths), values()), min_size=1, max_size=3).map(perturb),
        st.dictionaries(odd_keys, st.dictionaries(odd_keys, values(), max_size=2), max_size=2),
        st.fixed_dictionaries(
            {}, optional={n: st.dictionaries(odd_keys, values(), max_size=2) for n in SECTIONS}
        ),
        values(),
    )


def set_strings():
    """``--set`` texts: real keys with fuzzed TOML values, and noise."""
    from hypothesis import strategies as st

    from runs.scene import Scene

    keys = [f"{s}.{k}" for s, t in Scene().to_dict().items() for k in t]
    raw = st.one_of(
        st.text(max_size=30),
        st.sampled_from(
            [
                "1" + "0" * 400,
                "7" * 5000,
                "1e-308",
                "1e308",
                "nan",
                "inf",
                "[" * 3000,
                "{inner=1e-120,outer=0.00185}",
                "{s=[0,0.04],values=[1e-308,0.00185]}",
                "'python'",
                "[[[]]]",
                '"' + "x" * 50000 + '"',
            ]
        ),
        st.floats(allow_nan=True).map(repr),
        st.integers().map(str),
    )
    one = st.one_of(
        st.tuples(st.sampled_from(keys), raw).map(lambda kv: f"{kv[0]}={kv[1]}"),
        st.text(max_size=40),
        st.sampled_from(["=", "a.b=", ".=1", "geometry.length.x=1", "solver.petsc.a\nb=1"]),
    )
    return st.lists(one, min_size=1, max_size=3)


def replacements():
    """(section, key, value) edits of a valid Scene for ``dataclasses.replace``."""
    from hypothesis import strategies as st

    from runs.scene import Scene

    base = Scene().to_dict()
    paths = [(s, k) for s, t in base.items() for k in t if k != "petsc"]
    return st.lists(st.tuples(st.sampled_from(paths), values()), min_size=1, max_size=2)


def programs():
    """Arguments of ``with_program``: omega, domega (callables), duration, breakpoints."""
    from hypothesis import strategies as st

    amp = st.one_of(
        st.floats(min_value=-1e3, max_value=1e3),
        st.sampled_from([0.0, 1e7, 1e200, -1e200, float("nan"), float("inf")]),
    )
    kinds = st.sampled_from(["const", "ramp", "sin", "kink", "nan", "complex", "raise", "shape"])
    dur = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([1.0, 0.5, True, 0, -1.0, 1e308, 1e-300, "1", 10**400]),
    )
    bps = st.one_of(
        st.just(()),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
        st.sampled_from([[0.5], [5.0], [-1.0], list(np.linspace(0.1, 0.9, 100_000))]),
    )
    return st.tuples(kinds, amp, st.booleans(), dur, bps)


class UserCallableError(RuntimeError):
    """What a fuzzed program's own callable raises (its propagation is not a finding)."""


def _program(kind, a, consistent):
    """(omega, domega) of a kind; ``consistent``: domega is omega's derivative."""

    def arr(t):
        return np.asarray(t, float)

    if kind == "const":
        return (lambda t: a + 0 * arr(t)), (lambda t: 0 * arr(t) + (0.0 if consistent else 1.0))
    if kind == "ramp":
        return (lambda t: a * arr(t)), (lambda t: (a if consistent else 2 * a) + 0 * arr(t))
    if kind == "sin":
        return (lambda t: a * np.sin(arr(t))), (
            lambda t: (a if consistent else -a) * np.cos(arr(t))
        )
    if kind == "kink":
        return (lambda t: np.where(arr(t) < 0.5, a * arr(t), a / 2)), (
            lambda t: np.where(arr(t) < 0.5, a, 0.0)
        )
    if kind == "nan":
        return (lambda t: np.nan * arr(t)), (lambda t: 0 * arr(t))
    if kind == "complex":
        return (lambda t: (a + 1j) + 0 * arr(t)), (lambda t: 0 * arr(t))
    if kind == "raise":

        def boom(t):
            raise UserCallableError("the user's callable failed")

        return boom, boom
    return (lambda t: np.zeros(3)), (lambda t: np.zeros(3))


# --- in-process families ----------------------------------------------------------------------


def _api_outcome(call, note: str, seconds: int = 20) -> tuple[str, str]:
    from runs.scene import SceneError

    try:
        _bounded(call, seconds)
        return "handled", ""
    except SceneError as exc:
        text = str(exc)
        return ("handled", "") if one_line(text) else ("traceback", f"unreadable: {text[:300]!r}")
    except _Alarm:
        return "hang", f"no answer in {seconds} s <- {note}"
    except UserCallableError:
        return "handled", ""  # (the user's own callable raised: theirs to see, unchanged)
    except Exception as exc:  # noqa: BLE001 - the finding
        return "traceback", f"{type(exc).__name__}: {str(exc)[:200]} <- {note}"


def fuzz_scene_trees(t: Tally, examples: int) -> None:
    from hypothesis import given

    from runs.scene import scene_from_dict

    @_settings(examples)
    @given(scene_trees())
    def case(tree):
        t.add(*_api_outcome(lambda: scene_from_dict(tree), show(tree)))

    case()


def fuzz_set_strings(t: Tally, examples: int) -> None:
    from hypothesis import given

    from runs.scene import SCENES_DIR, apply_overrides, read_scene_data, scene_from_dict

    raw, _ = read_scene_data(SCENES_DIR / "cantilever_straight.toml")

    @_settings(examples)
    @given(set_strings())
    def case(overrides):
        t.add(
            *_api_outcome(lambda: scene_from_dict(apply_overrides(raw, overrides)), show(overrides))
        )

    case()


class _Reached(Exception):
    """Raised by the stand-in solver: run_scene got as far as making a solver."""


def fuzz_api_replace(t: Tally, examples: int) -> None:
    """``run_scene`` refuses what ``scene_from_dict`` refuses, before making a solver."""
    from hypothesis import given

    from runs.run import run_scene
    from runs.scene import SceneError, scene_from_dict

    base = sp.scene(*sp.TINY)

    def reached(*a, **k):
        raise _Reached

    @_settings(examples)
    @given(replacements())
    def case(edits):
        sc = base
        for (sec, key), v in edits:
            sc = dataclasses.replace(sc, **{sec: dataclasses.replace(getattr(sc, sec), **{key: v})})
        note = show(edits)
        try:
            scene_from_dict(sc.to_dict())
            valid = True
        except SceneError:
            valid = False
        except Exception as exc:  # noqa: BLE001 - the reference itself failed
            t.add("traceback", f"scene_from_dict: {type(exc).__name__}: {exc} <- {note}")
            return
        try:
            _bounded(lambda: run_scene(sc, "fe", None, quiet=True, solver_factory=reached), 20)
            t.add("lost", f"run_scene returned without a solver <- {note}")
        except _Reached:
            if valid:
                t.add("handled")
            else:
                t.add("traceback", f"invalid scene reached the solver (not revalidated) <- {note}")
        except SceneError as exc:
            t.add("handled" if one_line(str(exc)) else "traceback", f"{exc!s:.300} <- {note}")
        except _Alarm:
            t.add("hang", f"run_scene set-up did not end <- {note}")
        except Exception as exc:  # noqa: BLE001 - the finding
            t.add("traceback", f"{type(exc).__name__}: {str(exc)[:200]} <- {note}")

    case()


def fuzz_api_program(t: Tally, examples: int) -> None:
    """``with_program``: a Scene valid by the scene-file rules, or one SceneError."""
    import warnings

    from hypothesis import given

    from runs.scene import SceneError, scene_from_dict

    base = sp.scene(*sp.TINY)

    @_settings(examples)
    @given(programs())
    def case(args):
        kind, a, consistent, duration, bps = args
        omega, domega = _program(kind, a, consistent)
        note = (
            f"{kind} a={a!r} consistent={consistent} duration={show(duration)} bps={show(bps, 60)}"
        )

        def call():
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                new = base.with_program(omega, domega, duration, bps)
            try:
                scene_from_dict(new.to_dict())
            except SceneError as exc:
                raise _Invalid(str(exc)) from None

        try:
            outcome = _api_outcome(call, note)
        except _Invalid as exc:
            outcome = ("traceback", f"accepted a program its scene.toml refuses: {exc} <- {note}")
        t.add(*outcome)

    case()


class _Invalid(Exception):
    pass


# --- command-line families ------------------------------------------------------------------


def _judge(
    o: sp.Outcome, where: Path, before: dict, skip=(), codes=sp.DOCUMENTED
) -> tuple[str, str]:
    """Classify a command-line outcome; ``before``: the tree outside the run beforehand."""
    after = sp.tree(where, skip=skip)
    changed = sp.differences(before, after)
    if changed:
        return "lost", f"outside the run: {changed[:3]} <- {o}"
    if o.timed_out:
        return "hang", str(o)
    bad = sp.problems_of(o, codes=codes, lines=2)
    if bad:
        return "traceback", "; ".join(bad) + f" <- {o}"
    return "handled", ""


def fuzz_cli_set(t: Tally, examples: int, timeout: float = 60.0) -> None:
    from hypothesis import given
    from hypothesis import strategies as st

    from runs.scene import Scene

    keys = [f"{s}.{k}" for s, tab in Scene().to_dict().items() for k in tab]
    raw = st.one_of(
        st.sampled_from(
            [
                "1" + "0" * 400,
                "1e-308",
                "1e308",
                "-1",
                "0",
                "nan",
                "{inner=1e-12,outer=0.00185}",
                "'svd'",
                "[]",
                "1e23",
                "true",
            ]
        ),
        st.floats(min_value=-1e6, max_value=1e6).map(repr),
    )

    @_settings(examples)
    @given(st.sampled_from(keys), raw)
    def case(key, value):
        with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-set-") as tmp:
            tmp = Path(tmp)
            before = sp.tree(tmp)
            args = ["run", "cantilever_straight", *sp.sets(sp.TINY), "--set", f"{key}={value}"]
            o = sp.gyrorod(*args, "--out", "D", "--quiet", cwd=tmp, timeout=timeout)
            outcome, note = _judge(o, tmp, before, skip=("D", "D.partial", "D.lock"))
            if outcome == "hang" and _progressing(tmp / "D.partial"):
                outcome = "slow"
            t.add(outcome, f"--set {key}={value[:80]}: {note}")

    case()


def _progressing(part: Path) -> bool:
    try:
        return (part / "timeseries.csv").stat().st_size > 4096
    except OSError:
        return False


DAMAGES = (
    "truncate",
    "flip bytes",
    "random bytes",
    "empty",
    "delete",
    "deep JSON",
    "JSON edit",
    "npz edit",
    "npz bomb",
    "link outside",
    "FIFO",
    "directory",
)
RUN_FILES = (
    "summary.json",
    "checkpoint.npz",
    "centreline.npz",
    "rod.pvd",
    "frames/rod_000002.vtu",
    "timeseries.csv",
    "scene.toml",
    "Ym.png",
)


def _damage(p: Path, how: str, rng: random.Random, victim: Path) -> None:
    """Damage ``p`` (a run file) the way ``how`` says."""
    data = p.read_bytes() if p.is_file() and not p.is_symlink() else b""
    if how == "truncate":
        p.write_bytes(data[: rng.randrange(max(1, len(data)))])
    elif how == "flip bytes":
        b = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            if b:
                b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        p.write_bytes(bytes(b))
    elif how == "random bytes":
        p.write_bytes(os.urandom(rng.randint(1, 4000)))
    elif how == "empty":
        p.write_bytes(b"")
    elif how == "delete":
        p.unlink()
    elif how == "deep JSON":
        p.write_text(sp.deep_json(rng.choice([1000, 100_000])))
    elif how == "JSON edit" and p.suffix == ".json":
        _edit_json(p, data, rng)
    elif how in ("npz edit", "JSON edit") and p.suffix == ".npz" and _loads(p):
        _edit_npz(p, rng)
    elif how == "npz bomb":
        p.unlink(missing_ok=True)
        sp.write_npz_bomb(p, "X" if p.name == "centreline.npz" else "solver.w")
    elif how == "link outside":
        p.unlink(missing_ok=True)
        p.symlink_to(victim / "keep.txt")
    elif how == "FIFO":
        p.unlink(missing_ok=True)
        os.mkfifo(p)
    elif how == "directory":
        p.unlink(missing_ok=True)
        p.mkdir()
    else:  # (an edit that does not apply to this file: a byte flip instead)
        _damage(p, "flip bytes", rng, victim)


def _edit_json(p: Path, data: bytes, rng: random.Random) -> None:
    """One entry of a JSON object set to an odd value."""
    s = json.loads(data)
    key = rng.choice(sorted(s)) if isinstance(s, dict) and s else None
    if key is not None:
        s[key] = rng.choice([None, -999.0, float("nan"), "x" * 10000, [[]], 10**400, True])
    p.write_text(json.dumps(s))


def _edit_npz(p: Path, rng: random.Random) -> None:
    """One value of one array of an .npz changed, and its digest recomputed (crafted)."""
    a = sp.npz_arrays(p)
    key = rng.choice(sorted(k for k in a if k != "digest"))
    v = np.array(a[key])
    if v.dtype.kind == "f" and v.size:
        v.flat[rng.randrange(v.size)] = rng.choice([0.0, -1.0, -1e300, 1e300, float("nan")])
    elif v.dtype.kind in "iub" and v.size:
        v = v.astype(np.int64)
        v.flat[rng.randrange(v.size)] = rng.choice([0, -1, -3, 10**6, -(10**9)])
    elif v.dtype.kind == "U":
        v = np.asarray(rng.choice(["", "[", sp.deep_json(100_000), "{}", "x" * 10000]))
    a[key] = v
    a.pop("digest", None)
    a["digest"] = np.asarray(sp.arrays_digest(a))
    p.unlink()
    with open(p, "wb") as f:
        np.savez(f, **a)


def _loads(p: Path) -> bool:
    try:
        sp.npz_arrays(p)
        return True
    except (OSError, ValueError, EOFError, KeyError):
        return False


def fuzz_run_files(t: Tally, cases: int, seed: int = 25, timeout: float = 90.0) -> None:
    """Damage one file of an interrupted (resume) or finished (render) run; judge the outcome."""
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-runs-") as store:
        store = Path(store)
        ref = sp.finished_run(store / "ref")
        part = sp.interrupted_run(store / "int")
        want = (ref / "timeseries.csv").read_bytes()
        for i in range(cases):
            action = rng.choice(["resume", "resume", "render"])
            name = rng.choice(RUN_FILES)
            how = rng.choice(DAMAGES)
            with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-run-") as tmp:
                tmp = Path(tmp)
                victim = tmp / "victim"
                victim.mkdir()
                (victim / "keep.txt").write_text("the user's\n")
                if action == "resume":
                    d, where = tmp / "D", sp.copy_run(part, tmp / "D.partial")
                else:
                    d = where = sp.copy_run(ref, tmp / "D")
                target = where / name
                if not os.path.lexists(target):
                    target.parent.mkdir(parents=True, exist_ok=True)
                    target.write_bytes(b"")
                try:
                    _damage(target, how, rng, victim)
                except Exception as exc:  # noqa: BLE001 - the harness's: not a case
                    t.notes.append(f"harness: {how} of {name}: {type(exc).__name__}: {exc}")
                    continue
                before = sp.tree(tmp, skip=("D", "D.partial", "D.lock"))
                if action == "resume":
                    args = ["run", "--resume", "D", "--quiet"]
                else:
                    args = ["render", "D", "--no-movie", "--snapshot", "end", "--quiet"]
                o = sp.gyrorod(*args, cwd=tmp, timeout=timeout, memory=3 * sp.GiB)
                outcome, note = _judge(o, tmp, before, skip=("D", "D.partial", "D.lock"))
                if outcome == "handled" and action == "resume" and o.rc == 0:
                    got = (
                        (d / "timeseries.csv").read_bytes()
                        if (d / "timeseries.csv").exists()
                        else b""
                    )
                    if got != want:
                        outcome, note = "lost", f"resumed to another answer: {o}"
                t.add(outcome, f"#{i} {action} after {how} of {name}: {note}")


def fuzz_sweep_points(t: Tally, cases: int, seed: int = 7, timeout: float = 90.0) -> None:
    """Damage a stored point record, rerun the sweep."""
    rng = random.Random(seed)
    sweep = sp.mol_sweep("--out", "S")
    with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-sweep-") as store:
        store = Path(store)
        o = sp.gyrorod(*sweep, cwd=store, timeout=timeout)
        assert o.rc == 0, str(o)
        want = (store / "S" / "sweep.csv").read_text()
        for i in range(cases):
            how = rng.choice([d for d in DAMAGES if d not in ("npz edit", "npz bomb")])
            with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-pt-") as tmp:
                tmp = Path(tmp)
                shutil.copytree(store / "S", tmp / "S")
                victim = tmp / "victim"
                victim.mkdir()
                (victim / "keep.txt").write_text("the user's\n")
                p = sorted((tmp / "S" / "points").glob("*.json"))[rng.randrange(2)]
                try:
                    _damage(p, how, rng, victim)
                except Exception as exc:  # noqa: BLE001 - the harness's: not a case
                    t.notes.append(f"harness: {how} of {p.name}: {type(exc).__name__}: {exc}")
                    continue
                before = sp.tree(tmp, skip=("S",))
                o = sp.gyrorod(*sweep, cwd=tmp, timeout=timeout)
                outcome, note = _judge(o, tmp, before, skip=("S",))
                if outcome == "handled" and o.rc == 0:
                    got = (tmp / "S" / "sweep.csv").read_text()
                    strip = [",".join(r.split(",")[:-5]) for r in got.splitlines()]
                    ref = [",".join(r.split(",")[:-5]) for r in want.splitlines()]
                    if strip != ref:
                        outcome, note = "lost", f"sweep.csv reports another result: {got[:300]}"
                t.add(outcome, f"#{i} {how} of {p.name}: {note}")


SIGNALS = ("SIGTERM", "SIGINT", "SIGTERM twice", "SIGKILL")
"""How a process is stopped at a random moment (two SIGTERMs 0-0.3 s apart)."""

WITH_ESTIMATE = tuple(x for x in sp.B if "error_estimate" not in x)
"""The base case with its error estimate (its companions run after the steps)."""


def _signal(p, how: str, rng: random.Random) -> None:
    import contextlib
    import subprocess

    with contextlib.suppress(ProcessLookupError):
        if how == "SIGKILL":
            p.send_signal(signal.SIGKILL)
            return
        p.send_signal(signal.SIGINT if how == "SIGINT" else signal.SIGTERM)
        if how == "SIGTERM twice":
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(rng.uniform(0.0, 0.3))
            p.send_signal(signal.SIGTERM)


def _wait(cond: Callable[[], bool], p, timeout: float) -> bool:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if cond():
            return True
        if p.poll() is not None:
            return cond()
        time.sleep(0.02)
    return False


def _data(d: Path) -> tuple[bytes, bytes] | None:
    try:
        with np.load(d / "centreline.npz") as f:
            cl = b"".join(np.ascontiguousarray(f[k]).tobytes() for k in sorted(f.files))
        return (d / "timeseries.csv").read_bytes(), cl
    except OSError:
        return None


def fuzz_signals_companions(t: Tally, cases: int, seed: int = 16, timeout: float = 90.0) -> None:
    """A signal at a random moment of the estimate's companion runs (after the steps).

    Into a directory holding the same finished run. Afterwards: no traceback, a documented
    exit code, at most two lines; the finished run unchanged or replaced by a complete one
    with the same data; whatever the signal left resumes (or reruns) to that data.
    """
    rng = random.Random(seed)
    args = ["run", "cantilever_straight", *sp.sets(WITH_ESTIMATE), "--out", "D", "--quiet"]
    with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-sig-") as store:
        ref = Path(store) / "ref"
        ref.mkdir()
        o = sp.gyrorod(*args, cwd=ref, timeout=timeout)
        assert o.rc == 0, f"the reference run failed: {o}"
        want = _data(ref / "D")
        est_wall = float(sp.read_json(ref / "D" / "summary.json")["estimate"]["wall_time"])
        for i in range(cases):
            how, frac = rng.choice(SIGNALS), rng.uniform(0.0, 1.2)
            note = f"#{i} {how} at {frac:.2f} of the companions' {est_wall:.2f} s: "
            with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-sig-") as tmp:
                tmp = Path(tmp)
                sp.copy_run(ref / "D", tmp / "D")
                (tmp / "victim").mkdir()
                (tmp / "victim" / "keep.txt").write_text("the user's\n")
                before = sp.tree(tmp, skip=("D", "D.partial", "D.lock", ".D.replaced"))
                t0 = time.perf_counter()
                p = sp.start(*args, cwd=tmp)
                # centreline.npz is written when the steps are done, before the companions
                done = tmp / "D.partial" / "centreline.npz"
                if not _wait(done.exists, p, 60):
                    t.add("hang", note + f"never finished its steps: {sp.finish(p, 5)}")
                    continue
                time.sleep(frac * est_wall)
                _signal(p, how, rng)
                o = sp.finish(p, timeout, t0)
                codes = (0, -9) if how == "SIGKILL" else sp.DOCUMENTED  # (0: done before it)
                # (.D.replaced: the finished run while the new one is promoted, for the next
                # run into D to remove; a SIGKILL right then leaves it)
                own = ("D", "D.partial", "D.lock", ".D.replaced")
                outcome, why = _judge(o, tmp, before, own, codes)
                if outcome == "handled":
                    outcome, why = _signalled_run_outcome(tmp, args, want, o, timeout)
                t.add(outcome, note + why)


def _signalled_run_outcome(tmp: Path, args, want, o: sp.Outcome, timeout: float):
    from runs.run.rundir import read_state, resumable

    if o.rc not in (0, 130, -9):
        return "traceback", f"exit {o.rc}: {o}"
    part = tmp / "D.partial"
    if resumable(part):
        r = sp.gyrorod("run", "--resume", "D", "--quiet", cwd=tmp, timeout=timeout)
        if r.rc != 0:
            return "lost", f"resume failed: {r}"
    elif os.path.lexists(part):
        r = sp.gyrorod(*args, "--overwrite", cwd=tmp, timeout=timeout)
        if r.rc != 0:
            return "lost", f"a fresh run failed: {r}"
    if not read_state(tmp / "D").get("complete") or _data(tmp / "D") != want:
        return "lost", f"D is not the uninterrupted run's data (exit {o.rc})"
    return "handled", ""


def fuzz_signals_render(t: Tally, cases: int, seed: int = 19, timeout: float = 120.0) -> None:
    """A signal at a random moment of ``gyrorod render`` (a GIF of a finished run).

    Afterwards: no traceback, a documented exit code, at most two lines; the run's files
    unchanged; no movie under the requested name unless the render ended well and the movie is
    whole; a second render then succeeds.
    """
    rng = random.Random(seed)
    render = ["render", "D", "--out", "movie.gif", "--size", "320x240", "--quiet"]
    with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-rsig-") as store:
        ref = sp.finished_run(Path(store) / "D")
        t0 = time.perf_counter()
        o = sp.gyrorod(*render, cwd=Path(store), timeout=timeout)
        assert o.rc == 0, f"the reference render failed: {o}"
        wall = time.perf_counter() - t0
        run_files = sp.tree(ref, skip=("render",))
        for i in range(cases):
            how, delay = rng.choice(SIGNALS), rng.uniform(0.0, 1.1 * wall)
            note = f"#{i} {how} after {delay:.2f} s of a {wall:.1f} s render: "
            with tempfile.TemporaryDirectory(prefix="gyrorod-fuzz-rsig-") as tmp:
                tmp = Path(tmp)
                sp.copy_run(ref, tmp / "D")
                shutil.rmtree(tmp / "D" / "render", ignore_errors=True)
                before = sp.tree(tmp, skip=("D",))
                t0 = time.perf_counter()
                p = sp.start(*render, cwd=tmp)
                time.sleep(delay)
                _signal(p, how, rng)
                o = sp.finish(p, timeout, t0)
                # (the movie, its end snapshot movie_t*.png; a SIGKILL leaves the movie's
                # temporary file: litter, not a loss)
                skip = ("D", *(q.name for q in tmp.glob("*movie*")))
                codes = (0, -9) if how == "SIGKILL" else sp.DOCUMENTED  # (0: done before it)
                outcome, why = _judge(o, tmp, before, skip, codes)
                if outcome == "handled":
                    outcome, why = _rendered_outcome(tmp, render, run_files, o, timeout)
                t.add(outcome, note + why)


def _rendered_outcome(tmp: Path, render, run_files: dict, o: sp.Outcome, timeout: float):
    if o.rc not in (0, 130, -9):
        return "traceback", f"exit {o.rc}: {o}"
    changed = sp.differences(run_files, sp.tree(tmp / "D", skip=("render",)))
    if changed:
        return "lost", f"the run's files changed: {changed[:3]}"
    movie = tmp / "movie.gif"  # (whole if it is there at all: a stop after it was published)
    if movie.exists() and not movie.read_bytes().endswith(b"\x3b"):
        return "lost", f"a truncated movie under the requested name after exit {o.rc}"
    if o.rc == 0 and not movie.exists():
        return "lost", "exit 0 and no movie"
    r = sp.gyrorod(*render, "--overwrite", cwd=tmp, timeout=timeout)
    if r.rc != 0 or not movie.read_bytes().endswith(b"\x3b"):
        return "lost", f"the render after it failed: {r}"
    return "handled", ""


FAMILIES: dict[str, Callable] = {
    "scene-trees": fuzz_scene_trees,
    "set-strings": fuzz_set_strings,
    "api-replace": fuzz_api_replace,
    "api-program": fuzz_api_program,
    "cli-set": fuzz_cli_set,
    "run-files": fuzz_run_files,
    "sweep-points": fuzz_sweep_points,
    "signals-companions": fuzz_signals_companions,
    "signals-render": fuzz_signals_render,
}
CAMPAIGN = {
    "scene-trees": 2000,
    "set-strings": 1000,
    "api-replace": 400,
    "api-program": 300,
    "cli-set": 60,
    "run-files": 120,
    "sweep-points": 30,
    "signals-companions": 24,
    "signals-render": 16,
}
"""Cases per family of the long campaign (python tests/fuzz_round2.py)."""


def campaign(sizes: dict[str, int], save: Callable | None = None) -> list[Tally]:
    """Run the families with the given numbers of cases; their tallies (``save``d after each)."""
    out = []
    for name, n in sizes.items():
        t = Tally(name)
        t0 = time.perf_counter()
        try:
            FAMILIES[name](t, n)
        except Exception as exc:  # noqa: BLE001 - the harness's own failure: report, go on
            t.notes.append(f"HARNESS ERROR after {t.tried} cases: {type(exc).__name__}: {exc}")
        t.seconds = time.perf_counter() - t0
        out.append(t)
        print(t.row(), f"({t.seconds:.0f} s)", flush=True)
        if save is not None:
            save(out)
    return out


def table(tallies: list[Tally]) -> str:
    rows = [
        "| family | cases tried | handled | tracebacks | hangs | data lost |",
        "|---|---|---|---|---|---|",
    ]
    rows += [t.row() for t in tallies]
    tot = {k: sum(t.counts[k] for t in tallies) for k in OUTCOMES}
    rows.append(
        f"| **all** | **{sum(tot.values())}** | **{tot['handled'] + tot['slow']}** | "
        f"**{tot['traceback']}** | **{tot['hang']}** | **{tot['lost']}** |"
    )
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--examples", type=int, default=None, help="cases per family (default: CAMPAIGN)"
    )
    ap.add_argument("--only", nargs="*", choices=list(FAMILIES), help="these families only")
    ap.add_argument("--json", help="write the tallies and their notes to this file")
    args = ap.parse_args(argv)
    names = args.only or list(FAMILIES)
    sizes = {n: args.examples or CAMPAIGN[n] for n in names}

    def save(tallies):
        if args.json:
            rows = [
                {"family": t.family, **t.counts, "seconds": t.seconds, "notes": t.notes}
                for t in tallies
            ]
            Path(args.json).write_text(json.dumps(rows, indent=1))

    tallies = campaign(sizes, save)
    print(table(tallies))
    for t in tallies:
        for note in t.notes[:8]:
            print(f"  {t.family}: {note[:400]}", file=sys.stderr)
    return (
        0
        if all(t.counts["traceback"] + t.counts["hang"] + t.counts["lost"] == 0 for t in tallies)
        else 1
    )


if __name__ == "__main__":
    sys.exit(main())
