"""An exclusive lock on a file: one writer at a time for a run directory or a sweep point.

``FileLock`` is an ``flock`` on a lock file beside what it guards (``D.lock``, a sweep point's
``.claim``), created on acquiring and removed on release; a second writer gets
:class:`RunDirBusy` (one line, exit 2) or, with ``wait``, waits for the first.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path

from runs.errors import SceneError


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


__all__ = ["FileLock", "RunDirBusy"]
