"""Run directories: one writer at a time, and a finished result replaced only by a finished one.

``gyrorod run --out D`` (and ``run_scene(..., out_dir=D)``) never writes into ``D`` itself::

    D/            the latest finished run: what readers (render, postprocess, sweeps) see
    D.partial/    the run being written, or an interrupted or failed one; its summary.json
                  says why it stopped; ``gyrorod run --resume D`` continues it here
    D.lock        exists while a run holds D (an exclusive ``flock``; removed when it ends)
    .D.replaced/  for microseconds: the previous D while D.partial is renamed into place

A run writes everything into ``D.partial`` and, once complete (summary written with
``complete: true``, checkpoint removed), renames it to ``D``; the previous ``D`` is removed only
then. A failure or a kill at any moment therefore leaves the previous finished ``D`` intact and
its own files, clearly named, in ``D.partial``; nothing of an earlier run survives a rerun,
since every run starts from an empty ``D.partial``. The policy for a new run into ``D``
(:meth:`RunDirectory.fresh`):

- ``D`` missing, empty or a gyrorod run: the new run replaces it when it completes.
- ``D`` holds anything a run does not write (``notes.txt``, a thesis chapter): refused, unless
  ``overwrite`` (then it too is replaced on completion).
- ``D.partial`` holds an interrupted run that can be resumed (a checkpoint, stopped by a signal,
  a kill or a full disk rather than by the solver): refused unless ``overwrite``, naming
  ``--resume``; a failed run's ``D.partial`` (solver error, no checkpoint) is discarded.

Every step holds ``D.lock``: a second writer gets :class:`RunDirBusy` (one line, exit 2) or,
with ``wait``, waits for the first to finish. A promotion cut short by a kill is finished by
the next run or resume that takes the lock (:meth:`RunDirectory.recover`).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import socket
import stat
import time
from collections.abc import Callable
from pathlib import Path

from postprocess.io import UnsafePathError, open_nofollow, real_directory
from runs.errors import SceneError

PARTIAL = ".partial"
"""Suffix of the staging directory beside the run directory."""

RUN_FILES = frozenset(
    {
        "timeseries.csv",
        "timeseries.csv-metadata.json",
        "summary.json",
        "centreline.npz",
        "centreline.part",
        "scene.toml",
        "Ym.png",
        "checkpoint.npz",
        "rod.pvd",
        "rod_lab.pvd",
        "frames",
        "frames_lab",
        "open_in_paraview.py",
        "render",
        ".gyrorod-write-test",
        "centreline.tmp.npz",
        "checkpoint.tmp.npz",
    }
)
"""Names a run directory may hold (``render/``: ``gyrorod render``'s default output); anything
else, apart from our own ``.*.tmp`` files, makes a directory "not a gyrorod run"."""


class RunDirBusy(SceneError):
    """Another process holds the run directory's (or sweep point's) lock."""


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 200, 0).decode(errors="replace").split()
    except OSError:
        return ""
    return f" (pid {text[0]} on {text[1]})" if len(text) >= 2 else ""


class FileLock:
    """An exclusive ``flock`` on ``path``, created on acquiring and removed on release.

    Removing a lock file is safe because a process that locked a file another one has just
    unlinked notices (the inode at ``path`` is no longer its own) and locks the new file
    instead. The kernel drops the lock of a process that dies, so a kill leaves no stale lock
    (at worst a lock file, which the next writer takes over).

    Args:
        path: the lock file.
        what: how messages name the locked thing, e.g. ``"--out 'results/x'"``.
        wait: wait for the holder instead of raising :class:`RunDirBusy`.
        should_stop: polled while waiting; when it returns True the wait ends with
            KeyboardInterrupt (a signal asked the waiting command to stop).
    """

    def __init__(
        self,
        path: Path,
        what: str,
        wait: bool = False,
        should_stop: Callable[[], bool] | None = None,
    ):
        self.path, self.what, self.wait = Path(path), what, wait
        self.should_stop = should_stop or (lambda: False)
        self.fd: int | None = None

    def try_acquire(self) -> bool:
        """Take the lock without waiting; False if another process holds it."""
        while True:
            try:
                fd = os.open(
                    self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666
                )
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise SceneError(
                        f"{self.what}: its lock file {str(self.path)!r} is a "
                        "symbolic link; refused (remove it)"
                    ) from None
                raise SceneError(
                    f"{self.what}: cannot create its lock file {str(self.path)!r} ({exc.strerror})"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self._busy = _holder(fd)
                os.close(fd)
                return False
            try:
                same = os.stat(self.path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # unlinked by the holder that just released it: lock the new file
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(
                fd,
                f"{os.getpid()} {socket.gethostname()} "
                f"{time.strftime('%Y-%m-%dT%H:%M:%S')}\n".encode(),
                0,
            )
            self.fd = fd
            return True

    def acquire(self) -> FileLock:
        """Take the lock (waiting if ``wait``); raises :class:`RunDirBusy` if held."""
        while not self.try_acquire():
            if not self.wait:
                raise RunDirBusy(
                    f"{self.what}: another gyrorod process is writing it"
                    f"{self._busy}; wait for it to finish, or pass --wait"
                )
            if self.should_stop():
                raise KeyboardInterrupt
            time.sleep(0.2)
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock."""
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> FileLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _entries(d: Path) -> list[str]:
    try:
        return os.listdir(d)
    except OSError:
        return []


def _temporary(name: str) -> bool:
    """A torn temporary file of an atomic write (ours: .NAME.XXXX.tmp; older: NAME.tmp)."""
    return name.endswith(".tmp") and (name.startswith(".") or name[:-4] in RUN_FILES)


def classify(d: Path) -> str:
    """What a directory is: ``"missing"``, ``"empty"``, ``"run"`` or ``"foreign"``.

    ``"run"``: every entry is one a run writes (:data:`RUN_FILES`, or a ``.*.tmp`` file of an
    interrupted atomic write) and there is a summary.json or scene.toml. A symbolic link or a
    file is ``"foreign"``.
    """
    try:
        st = os.lstat(d)
    except FileNotFoundError:
        return "missing"
    if not stat.S_ISDIR(st.st_mode):
        return "foreign"
    names = _entries(d)
    if not names:
        return "empty"
    for n in names:
        if n not in RUN_FILES and not _temporary(n):
            return "foreign"
    return "run" if {"summary.json", "scene.toml"} & set(names) else "foreign"


def read_state(d: Path) -> dict:
    """A run directory's summary.json as a dict ({} if missing or unreadable)."""
    try:
        with open_nofollow(d / "summary.json", "r", errors="replace") as f:
            s = json.loads(f.read(4 * 2**20))
    except (OSError, ValueError):
        return {}
    return s if isinstance(s, dict) else {}


def resumable(d: Path) -> bool:
    """Whether an incomplete run in ``d`` is worth keeping (a fresh run then refuses to discard it).

    It is if it has a checkpoint and stopped for another reason than the solver's (a signal, a
    kill, a full disk: resuming continues it; after a solver failure it would fail again).
    """
    s = read_state(d)
    err = str(s.get("error") or "")
    return (
        not s.get("complete")
        and os.path.isfile(d / "checkpoint.npz")
        and not err.startswith("SolverError")
    )


def _rmtree(d: Path) -> None:
    if os.path.islink(d) or os.path.isfile(d):
        os.unlink(d)
    elif os.path.lexists(d):
        shutil.rmtree(d)


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def check_out_path(out, flag: str = "--out") -> Path:
    """The run directory a ``--out`` argument names (a symbolic link: its target).

    Raises:
        SceneError: an empty path, ``.``/``..``/``/`` (a run replaces its whole directory,
            so it needs a directory of its own), or a name ending in ``.partial``.
    """
    text = os.fspath(out)
    if not text.strip():
        raise SceneError(f"{flag} {text!r}: an empty path; give the run's directory")
    p = Path(text)
    if os.path.islink(p):
        p = Path(os.path.realpath(p))
    if p.name in ("", ".", "..") or p.name != p.name.strip():
        raise SceneError(
            f"{flag} {text!r}: give a directory of the run's own (e.g. "
            "results/myrun): a run replaces its whole directory when it completes"
        )
    if p.name.endswith(PARTIAL) and flag == "--out":
        raise SceneError(
            f"{flag} {text!r}: names ending in {PARTIAL} are the staging "
            "directories of runs; choose another name"
        )
    return p


class RunDirectory:
    """The lock on a run directory ``D`` and its staging directory ``D.partial``.

    Use as a context manager (the lock is held inside); then :meth:`fresh` or :meth:`resume`
    give the directory to write, and :meth:`promote` moves a completed run into ``D``.

    Args:
        target: ``D``.
        wait: wait for another writer instead of raising :class:`RunDirBusy`.
        should_stop: see :class:`FileLock`.
        flag: how messages name the directory's argument (``--out``, ``--resume``).
    """

    def __init__(
        self,
        target,
        wait: bool = False,
        should_stop: Callable[[], bool] | None = None,
        flag: str = "--out",
    ):
        if flag == "--resume" and os.fspath(target).rstrip("/").endswith(PARTIAL):
            target = os.fspath(target).rstrip("/")[: -len(PARTIAL)]  # the staging dir named
        self.target = check_out_path(target, flag)
        self.flag = flag
        self.what = f"{flag} {str(target)!r}"
        self.partial = self.target.with_name(self.target.name + PARTIAL)
        self.replaced = self.target.with_name(f".{self.target.name}.replaced")
        self.lock = FileLock(
            self.target.with_name(self.target.name + ".lock"), self.what, wait, should_stop
        )

    def __enter__(self) -> RunDirectory:
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SceneError(
                f"{self.what}: output directory is not writable (cannot create "
                f"{str(parent)!r}: {exc.strerror})"
            ) from None
        if not os.access(parent, os.W_OK | os.X_OK):
            raise SceneError(
                f"{self.what}: output directory is not writable (no write "
                f"permission in {str(parent)!r})"
            )
        self.lock.acquire()
        try:
            self.recover()
        except BaseException:
            self.lock.release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.lock.release()

    # -- states --
    def recover(self) -> None:
        """Finish a promotion a kill cut short, and promote a completed, unpromoted run."""
        if os.path.lexists(self.replaced):
            if os.path.lexists(self.target):
                _rmtree(self.replaced)  # killed after D.partial became D
            elif classify(self.partial) == "run" and read_state(self.partial).get("complete"):
                os.rename(self.partial, self.target)
                _rmtree(self.replaced)
            else:  # (cannot happen) put the old D back
                os.rename(self.replaced, self.target)
        if classify(self.partial) == "run" and read_state(self.partial).get("complete"):
            self.promote()  # killed between its summary and the rename

    def fresh(self, overwrite: bool = False) -> Path:
        """An empty ``D.partial`` for a new run, after the refusal policy (module docstring).

        Raises:
            SceneError: D is a file or holds foreign files, or D.partial holds a resumable
                run, and not ``overwrite``.
        """
        kind = classify(self.target)
        if kind == "foreign" and not os.path.isdir(self.target):
            raise SceneError(f"{self.what}: exists and is not a directory")
        if kind == "foreign" and not overwrite:
            odd = next(
                (
                    n
                    for n in sorted(_entries(self.target))
                    if n not in RUN_FILES and not _temporary(n)
                ),
                "no summary.json",
            )
            raise SceneError(
                f"{self.what}: holds files a gyrorod run does not write (e.g. "
                f"{odd!r}); a run replaces its whole directory when it completes, "
                "so choose another --out, or pass --overwrite to replace it"
            )
        pk = classify(self.partial)
        if pk != "missing" and not overwrite:
            if pk == "foreign":
                raise SceneError(
                    f"{self.what}: {str(self.partial)!r} exists and is not a "
                    "gyrorod run; move it away, or pass --overwrite to replace it"
                )
            if resumable(self.partial):
                t = read_state(self.partial).get("t_end")
                at = f" at t = {t:.6g} s" if isinstance(t, (int, float)) else ""
                raise SceneError(
                    f"{self.what}: {str(self.partial)!r} holds an interrupted run "
                    f"(stopped{at}); continue it with gyrorod run --resume "
                    f"{self.target}, or pass --overwrite to discard it"
                )
        _rmtree(self.partial)
        self.partial.mkdir()
        return self.partial

    def resume(self) -> Path:
        """The directory of the interrupted run to continue (``D.partial``).

        A run interrupted before this layout (its files in ``D`` itself, incomplete, with a
        checkpoint) is first moved to ``D.partial``.

        Raises:
            SceneError: there is no interrupted run (missing, complete, or not a run).
        """
        where = f"{self.flag} {str(self.target)!r}"
        if classify(self.partial) == "run":
            return real_directory(self.partial, create=False)
        kind = classify(self.target)
        if kind == "run":
            s = read_state(self.target)
            if s.get("complete"):
                raise SceneError(f"{where}: the run is complete; nothing to resume")
            if os.path.isfile(self.target / "checkpoint.npz"):
                os.rename(self.target, self.partial)  # (an interrupted run of the old layout)
                return self.partial
        if kind == "missing":
            raise SceneError(f"{where}: no scene.toml there (not a gyrorod run; nothing to resume)")
        raise SceneError(
            f"{where}: no interrupted run to resume there (no {self.partial.name}"
            " with a checkpoint)"
        )

    def promote(self) -> None:
        """Move the completed ``D.partial`` into ``D``, then remove the previous ``D``."""
        for n in _entries(self.partial):  # torn temporary files of atomic writes
            if _temporary(n):
                try:
                    os.unlink(self.partial / n)
                except OSError:
                    pass
        if os.path.lexists(self.target):
            _rmtree(self.replaced)
            os.rename(self.target, self.replaced)
            os.rename(self.partial, self.target)
            _fsync_dir(self.target.parent)
            _rmtree(self.replaced)
        else:
            os.rename(self.partial, self.target)
            _fsync_dir(self.target.parent)


__all__ = [
    "PARTIAL",
    "RUN_FILES",
    "FileLock",
    "RunDirBusy",
    "RunDirectory",
    "UnsafePathError",
    "check_out_path",
    "classify",
    "read_state",
    "resumable",
]
