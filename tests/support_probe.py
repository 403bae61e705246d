"""Tools of the hardening probe (``tests/test_hardening_round2.py``): gyrorod run as a user runs it.

Every case runs ``gyrorod`` (the worktree's ``.venv/bin/gyrorod``) or a short Python script in
a fresh process, in a directory of its own, with a wall-clock timeout (the whole process group
is killed when it expires: a hang is a result, not a stuck suite) and an address-space limit
(``RLIMIT_AS``: a runaway allocation fails inside the limit instead of taking the machine).
What a case left behind is read from the file tree (:func:`tree`): a file changed, created or
deleted outside the run directory is data lost.

The checks say what a user must get (README, "Exit codes"): a documented exit code, one line
on stderr naming what they gave, no traceback, no hang, bounded memory.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import stat
import struct
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GiB = 2**30

_BIN = Path(sys.executable).parent
GYROROD = (
    [str(_BIN / "gyrorod")] if (_BIN / "gyrorod").exists() else [sys.executable, "-m", "runs.cli"]
)
"""The command a user types (the venv's entry point; ``python -m runs.cli`` without one)."""

B = (
    "loading.hold_time=0.2",
    "discretization.error_estimate=false",
    "discretization.elements=8",
    "discretization.time_step=0.005",
)
"""The issue's base overrides: a 3.4 s straight-cantilever run of a few seconds' wall time."""

TINY = (
    "loading.kind='constant'",
    "loading.omega=8.0",
    "loading.duration=0.1",
    "discretization.error_estimate=false",
    "discretization.elements=4",
    "discretization.time_step=0.005",
    "output.interval=0.01",
    "output.frame_interval=0.02",
    "output.fields=['timeseries']",
)
"""A 0.1 s run (20 steps, the time series only): for cases about what happens around a run."""

MOL_SWEEP_SETS = (
    "loading.kind='constant'",
    "loading.duration=0.05",
    "discretization.elements=6",
    "output.fields=['timeseries']",
)
"""A two-point MoL sweep of a 0.05 s run (seconds): for cases about the sweep's files."""


def mol_sweep(*extra) -> list[str]:
    """``gyrorod sweep`` arguments of the two-point MoL sweep, then ``extra``."""
    return [
        "sweep",
        "cantilever_straight",
        "--solver",
        "mol",
        *sets(MOL_SWEEP_SETS),
        "--grid",
        "loading.omega=5,6",
        "--quiet",
        *extra,
    ]


DOCUMENTED = (0, 1, 2, 3, 4, 130, 141)
"""The exit codes of the README's table (runs.cli.EXIT_CODES)."""

MEMORY = 3 * GiB
"""Address space of a probed process: a normal run needs ~1.2 GB (DOLFINx, PETSc, MPI)."""


def sets(overrides) -> list[str]:
    """``--set`` arguments for a list of overrides."""
    return [a for v in overrides for a in ("--set", v)]


# --- running gyrorod -----------------------------------------------------------------------------


@dataclass
class Outcome:
    """What a process did: exit code (negative: killed by that signal), output, time."""

    args: list
    rc: int | None
    out: str
    err: str
    wall: float
    timed_out: bool = False
    notes: list = field(default_factory=list)

    @property
    def lines(self) -> list[str]:
        """stderr's non-empty lines (a progress bar's carriage returns are not lines)."""
        return [ln for ln in self.err.splitlines() if ln.strip() and "\r" not in ln]

    @property
    def traceback(self) -> bool:
        return "Traceback (most recent call last)" in self.err

    def __str__(self) -> str:
        what = " ".join(str(a) for a in self.args)
        err = self.err if len(self.err) < 1500 else self.err[:600] + " [...] " + self.err[-700:]
        return (
            f"{what[:300]}\n  -> rc {self.rc}{' (TIMED OUT)' if self.timed_out else ''} in "
            f"{self.wall:.1f} s; stderr ({len(self.err)} chars):\n{textwrap.indent(err, '    ')}"
        )


CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
"""The caller's cache (DOLFINx's compiled forms): shared, so no probed process compiles again."""


def _probe_home() -> Path:
    home = Path(tempfile.gettempdir()) / f"gyrorod-probe-home-{os.getuid()}"
    home.mkdir(exist_ok=True)
    return home


def environment(home: Path | None = None, **extra) -> dict:
    """The environment of a probed process: one thread, no display, a HOME of its own.

    HOME is an empty folder outside the case's directory (no ~/.petscrc of the caller), the
    cache the caller's. PETSc variables of the caller's environment are dropped (a case sets
    its own).
    """
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith("PETSC_OPTIONS") and k not in ("DISPLAY", "PYTEST_CURRENT_TEST")
    }
    env.update(
        HOME=str(home or _probe_home()),
        XDG_CACHE_HOME=str(CACHE),
        MPLCONFIGDIR=str(CACHE / "gyrorod-probe-matplotlib"),
        OPENBLAS_NUM_THREADS="1",
        OMP_NUM_THREADS="1",
        MPLBACKEND="Agg",
        PYVISTA_OFF_SCREEN="true",
        PYTHONPATH=str(ROOT),
    )
    env.update({k: str(v) for k, v in extra.items()})
    return env


def _limits(memory: int | None):
    def apply():
        # a shell's background job ignores SIGINT, and Python keeps an ignored SIGINT: a user's
        # terminal delivers it, so the probed process gets the default back
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if memory:
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    return apply


def start(
    *args,
    cwd: Path,
    memory: int | None = MEMORY,
    env: dict | None = None,
    python: str | None = None,
) -> subprocess.Popen:
    """``gyrorod ARGS`` (or ``python -c PYTHON``) started in ``cwd``, in its own session."""
    cmd = [sys.executable, "-c", python, *map(str, args)] if python else [*GYROROD, *map(str, args)]
    return subprocess.Popen(
        cmd,
        cwd=cwd,
        env=env if env is not None else environment(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        errors="replace",
        start_new_session=True,
        preexec_fn=_limits(memory),
    )


def kill_group(p: subprocess.Popen) -> None:
    """SIGKILL the process group of ``p`` (ours: started by :func:`start`)."""
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def finish(p: subprocess.Popen, timeout: float, t0: float | None = None) -> Outcome:
    """Wait for ``p`` at most ``timeout`` s (then kill its group): its :class:`Outcome`."""
    t0 = time.perf_counter() if t0 is None else t0
    timed_out = False
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        kill_group(p)
        out, err = p.communicate()
    kill_group(p)  # (anything it left behind in its group)
    return Outcome(list(p.args), p.returncode, out, err, time.perf_counter() - t0, timed_out)


def gyrorod(
    *args, cwd: Path, timeout: float = 120.0, memory: int | None = MEMORY, env=None
) -> Outcome:
    """``gyrorod ARGS`` in ``cwd``: exit code, output and wall time (killed after ``timeout``)."""
    t0 = time.perf_counter()
    return finish(start(*args, cwd=cwd, memory=memory, env=env), timeout, t0)


def python(
    code: str, *args, cwd: Path, timeout: float = 120.0, memory: int | None = MEMORY, env=None
) -> Outcome:
    """A Python script (the API as a user scripts it) in a fresh process in ``cwd``."""
    t0 = time.perf_counter()
    return finish(
        start(*args, cwd=cwd, memory=memory, env=env, python=textwrap.dedent(code)), timeout, t0
    )


# --- what a case must give --------------------------------------------------------------------


def problems_of(o: Outcome, codes=DOCUMENTED, lines: int | None = None, mentions=()) -> list[str]:
    """What is wrong with an outcome (empty: nothing).

    Args:
        o: the outcome.
        codes: the exit codes allowed.
        lines: at most this many stderr lines (None: any).
        mentions: texts stderr must contain (what the user gave).
    """
    bad = []
    if o.timed_out:
        bad.append(f"no answer within {o.wall:.0f} s (a hang or a runaway)")
    if o.rc not in codes:
        bad.append(f"exit code {o.rc}, expected one of {sorted(codes)}")
    if o.traceback:
        bad.append("a traceback on stderr")
    if lines is not None and len(o.lines) > lines:
        bad.append(f"{len(o.lines)} lines on stderr, expected at most {lines}")
    long = [ln for ln in o.lines if len(ln) > 1000]
    if long:
        bad.append(f"a stderr line of {len(long[0])} characters")
    for m in mentions:
        if m not in o.err:
            bad.append(f"stderr does not name {m!r}")
    return bad


def assert_refused(o: Outcome, *mentions: str, code: int = 2, lines: int = 1) -> None:
    """One line on stderr naming ``mentions``, exit ``code``, no traceback, in time."""
    bad = problems_of(o, (code,), lines, mentions)
    assert not bad, "; ".join(bad) + "\n" + str(o)


def assert_handled(o: Outcome, codes=DOCUMENTED, lines: int | None = 2) -> None:
    """A documented exit code, at most ``lines`` lines on stderr, no traceback, in time."""
    bad = problems_of(o, codes, lines)
    assert not bad, "; ".join(bad) + "\n" + str(o)


# --- the file tree --------------------------------------------------------------------------


def tree(root: Path, skip=()) -> dict[str, tuple]:
    """{relative path: (kind, size, sha256 | link target)} of everything under ``root``.

    Links are not followed; ``skip`` names top-level entries left out (the run's own
    directories, whose content the case judges itself).
    """
    root = Path(root)
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        rel_dir = os.path.relpath(dirpath, root)
        if rel_dir == ".":
            dirnames[:] = [d for d in dirnames if d not in skip]
            filenames = [f for f in filenames if f not in skip]
        for name in dirnames + filenames:
            p = os.path.join(dirpath, name)
            rel = os.path.normpath(os.path.join(rel_dir, name))
            st = os.lstat(p)
            if stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", 0, os.readlink(p))
            elif stat.S_ISDIR(st.st_mode):
                out[rel] = ("dir", 0, "")
            elif stat.S_ISREG(st.st_mode):
                with open(p, "rb") as f:
                    out[rel] = ("file", st.st_size, hashlib.sha256(f.read()).hexdigest())
            else:
                out[rel] = ("special", 0, stat.filemode(st.st_mode))
    return out


def differences(before: dict, after: dict) -> list[str]:
    """What changed between two :func:`tree` snapshots, one phrase per path."""
    out = []
    for k in sorted(set(before) | set(after)):
        if k not in after:
            out.append(f"{k} deleted")
        elif k not in before:
            out.append(f"{k} created")
        elif before[k] != after[k]:
            out.append(f"{k} changed")
    return out


# --- run directories ------------------------------------------------------------------------


def scene(*overrides):
    """The shipped straight cantilever with ``overrides`` (the API's Scene)."""
    from runs.scene import SCENES_DIR, load_scene

    return load_scene(SCENES_DIR / "cantilever_straight.toml", list(overrides))


class _StopAfter:
    """A solver factory whose solvers ask the run to stop after output ``k`` (as SIGTERM does)."""

    def __init__(self, real, k, stop):
        self.real, self.k, self.stop = real, k, stop

    def __call__(self, *a, **kw):
        s = self.real(*a, **kw)
        solve = s.solve

        def cut(times, resume=None):
            for item in solve(times, resume=resume):
                yield item
                if item[0] == self.k:
                    self.stop.request()

        s.solve = cut
        return s


def interrupted_run(d: Path, overrides=B, solver: str = "fe", k_stop: int = 30) -> Path:
    """A run into ``d`` stopped (as by SIGTERM) after output ``k_stop``: ``d.partial``.

    In this process, through the library (no import cost per case).
    """
    from runs.run import StopState, make_solver, run_scene

    stop = StopState()
    try:
        run_scene(
            scene(*overrides),
            solver,
            d,
            quiet=True,
            solver_factory=_StopAfter(make_solver, k_stop, stop),
            stop=stop,
        )
    except KeyboardInterrupt:
        pass
    part = Path(str(d) + ".partial")
    assert (part / "checkpoint.npz").exists(), sorted(os.listdir(part))
    return part


def finished_run(d: Path, overrides=B, solver: str = "fe") -> Path:
    """A finished run in ``d`` (in this process)."""
    from runs.run import run_scene

    run_scene(scene(*overrides), solver, d, quiet=True)
    return d


def copy_run(src: Path, dst: Path) -> Path:
    """A copy of a run directory (links copied as links)."""
    shutil.copytree(src, dst, symlinks=True)
    return dst


# --- crafted files --------------------------------------------------------------------------


def npz_arrays(path: Path) -> dict:
    """Every array of an .npz (small files only: the probe's own)."""
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def arrays_digest(arrays: dict) -> str:
    """The checkpoint's digest as gyrorod computes it (sha256 of names, dtypes, shapes, bytes).

    Anyone can recompute it: it detects damage, not intent.
    """
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def edit_checkpoint(path: Path, **changes) -> None:
    """Change entries of a checkpoint.npz and recompute its digest (a crafted checkpoint).

    ``solver__alg_h=0.0`` sets ``solver.alg_h``; a callable value maps the entry's array.
    """
    a = npz_arrays(path)
    a.pop("digest", None)
    for k, v in changes.items():
        key = k.replace("__", ".")
        a[key] = np.asarray(v(a[key]) if callable(v) else v)
    a["digest"] = np.asarray(arrays_digest(a))
    path.unlink()
    with open(path, "wb") as f:
        np.savez(f, **a)


def deep_json(depth: int = 100_000) -> str:
    """A JSON text nested ``depth`` deep (valid JSON; json.loads raises RecursionError)."""
    return "[" * depth + "]" * depth


_CHUNK = 64 * 2**20


def _zeros_deflate(n_chunks: int) -> tuple[bytes, int]:
    """A raw deflate stream of ``n_chunks`` x 64 MiB of zeros, built from two compressed chunks.

    After a full flush the compressor's output for a chunk of zeros repeats byte for byte, so a
    stream of any length costs two compressions. Returns (stream, crc32 of the zeros).
    """
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    z = bytes(_CHUNK)
    first = c.compress(z) + c.flush(zlib.Z_FULL_FLUSH)
    again = c.compress(z) + c.flush(zlib.Z_FULL_FLUSH)
    tail = c.flush(zlib.Z_FINISH)
    crc = 0
    for _ in range(n_chunks):
        crc = zlib.crc32(z, crc)
    return first + again * (n_chunks - 1) + tail, crc


_BOMBS: dict = {}


def write_npz_bomb(path: Path, bomb: str, mib: int = 4096, **arrays) -> None:
    """An .npz whose member ``bomb`` is a valid float64 array of ``mib`` MiB of zeros (64 | mib).

    The file is a few MB (deflate), a valid zip64 archive that ``numpy.load`` reads in full
    given the memory; the other ``arrays`` are stored as given. Written by hand: no library
    writes a 4 GiB member without first holding or compressing 4 GiB.
    """
    n = mib * 2**20 // _CHUNK
    if n not in _BOMBS:
        _BOMBS[n] = _zeros_deflate(n)
    stream, crc0 = _BOMBS[n]
    count = n * _CHUNK // 8
    header = _npy_header({"descr": "<f8", "fortran_order": False, "shape": (count,)})
    # the member's data: the .npy header, then the zeros (crc over both)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = c.compress(header) + c.flush(zlib.Z_FULL_FLUSH)
    data = head + stream
    crc = _crc_concat(zlib.crc32(header), crc0, n * _CHUNK)
    size = len(header) + n * _CHUNK
    members = []
    for k, v in arrays.items():
        import io

        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.asarray(v), allow_pickle=False)
        raw = buf.getvalue()
        members.append((f"{k}.npy", raw, zlib.crc32(raw), len(raw), 0))
    members.append((f"{bomb}.npy", data, crc, size, 8))
    _write_zip64(path, members)


def _npy_header(d: dict) -> bytes:
    text = repr(d).encode("latin1")
    pad = 64 - (10 + len(text) + 1) % 64
    text = text + b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text


def _crc_concat(crc_a: int, crc_b: int, len_b: int) -> int:
    """crc32(A + B) from crc32(A), crc32(B) and len(B) (zlib's crc32_combine, in Python)."""

    def gf2_times(mat, vec):
        s, i = 0, 0
        while vec:
            if vec & 1:
                s ^= mat[i]
            vec >>= 1
            i += 1
        return s

    def square(mat):
        return [gf2_times(mat, mat[n]) for n in range(32)]

    if len_b == 0:
        return crc_a
    odd = [0xEDB88320] + [1 << n for n in range(31)]
    even = square(odd)
    odd = square(even)
    while True:
        even = square(odd)
        if len_b & 1:
            crc_a = gf2_times(even, crc_a)
        len_b >>= 1
        if not len_b:
            break
        odd = square(even)
        if len_b & 1:
            crc_a = gf2_times(odd, crc_a)
        len_b >>= 1
        if not len_b:
            break
    return crc_a ^ crc_b


def _write_zip64(path: Path, members) -> None:
    """A zip64 archive of (name, data, crc, uncompressed size, method) members."""
    out = bytearray()
    central = bytearray()
    for name, data, crc, size, method in members:
        offset = len(out)
        nm = name.encode()
        extra = struct.pack("<HHQQ", 1, 16, size, len(data))
        out += struct.pack(
            "<IHHHHHIIIHH",
            0x04034B50,
            45,
            0,
            method,
            0,
            0x21,
            crc,
            0xFFFFFFFF,
            0xFFFFFFFF,
            len(nm),
            len(extra),
        )
        out += nm + extra + data
        cextra = struct.pack("<HHQQQ", 1, 24, size, len(data), offset)
        central += struct.pack(
            "<IHHHHHHIIIHHHHHII",
            0x02014B50,
            45,
            45,
            0,
            method,
            0,
            0x21,
            crc,
            0xFFFFFFFF,
            0xFFFFFFFF,
            len(nm),
            len(cextra),
            0,
            0,
            0,
            0,
            0xFFFFFFFF,
        )
        central += nm + cextra
    cd_offset = len(out)
    out += central
    eocd64 = len(out)
    n = len(members)
    out += struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, 45, 45, 0, 0, n, n, len(central), cd_offset)
    out += struct.pack("<IIQI", 0x07064B50, 0, eocd64, 1)
    out += struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
    Path(path).write_bytes(bytes(out))
    with zipfile.ZipFile(path) as z:  # (a valid archive: zipfile reads its directory)
        assert [i.filename for i in z.infolist()] == [m[0] for m in members]


def read_json(path: Path) -> dict:
    """A JSON file of the probe's own (small)."""
    return json.loads(Path(path).read_text())
