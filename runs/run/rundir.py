"""Run directories: one writer at a time, and nothing replaced that gyrorod did not write.

``gyrorod run --out D`` (and ``run_scene(..., out_dir=D)``) never writes into ``D`` itself::

    D/            the latest finished run: what readers (render, postprocess, sweeps) see;
                  its .gyrorod-manifest.json lists every file the run (and render) wrote
    D.partial/    the run being written, or an interrupted or failed one; its summary.json
                  says why it stopped; ``gyrorod run --resume D`` continues it here
    D.lock        exists while a run holds D (an exclusive ``flock``; removed when it ends)
    .D.replaced/  for microseconds: the previous D while D.partial is renamed into place

A run writes everything into ``D.partial`` and, once complete (summary written with
``complete: true``, checkpoint removed), records what it wrote (``postprocess.manifest``) and
renames it to ``D``; the previous ``D`` is removed only then. A failure or a kill at any moment
therefore leaves the previous finished ``D`` intact and its own files, clearly named, in
``D.partial``; nothing of an earlier run survives a rerun, since every run starts from an
empty ``D.partial``. The policy for a new run into ``D`` (:meth:`RunDirectory.fresh`):

- ``D`` missing, empty, or a run whose manifest lists everything in it as gyrorod wrote it:
  the new run replaces it when it completes.
- ``D`` holds anything else (``notes.txt``, ``frames/holiday.jpg``, a ``scene.toml`` edited
  since, a run written before manifests existed): refused, unless ``overwrite`` (then it too is
  replaced on completion).
- ``D.partial`` holds an interrupted run that can be resumed (a checkpoint, stopped by a signal,
  a kill or a full disk rather than by the solver): refused unless ``overwrite``, naming
  ``--resume``; a failed run's ``D.partial`` (solver error, no checkpoint) is discarded if it
  is a staging directory gyrorod made (its manifest says so) holding only run files.
- A ``.D.replaced`` gyrorod did not leave (no manifest that accounts for it) is never touched:
  the swap then uses a free name (``.D.replaced-1``, ...).

Every step holds ``D.lock``: a second writer gets :class:`RunDirBusy` (one line, exit 2) or,
with ``wait``, waits for the first to finish. A promotion cut short by a kill is finished by
the next run or resume that takes the lock (:meth:`RunDirectory.recover`).
"""

from __future__ import annotations

import os
import re
import shutil
import stat
from collections.abc import Callable
from pathlib import Path

from postprocess import manifest
from postprocess.io import read_summary
from postprocess.safe_io import UnsafePathError, real_directory
from runs.errors import SceneError
from runs.run.filelock import FileLock, RunDirBusy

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


def _entries(d: Path) -> list[str]:
    try:
        return os.listdir(d)
    except OSError:
        return []


def _temporary(name: str) -> bool:
    """A torn temporary file of an atomic write (ours: .NAME.XXXX.tmp; older: NAME.tmp)."""
    return name.endswith(".tmp") and (name.startswith(".") or name[:-4] in RUN_FILES)


def looks_like_run(d: Path) -> bool:
    """Whether a directory's top-level names are a run's, with a summary.json or scene.toml.

    :data:`RUN_FILES` and torn temporary files: what an interrupted run of any version left.
    """
    names = _entries(d)
    return (
        os.path.isdir(d)
        and not os.path.islink(d)
        and all(n in RUN_FILES or _temporary(n) or n == manifest.NAME for n in names)
        and bool({"summary.json", "scene.toml"} & set(names))
    )


def classify(d: Path) -> str:
    """What a directory is: ``"missing"``, ``"empty"``, ``"run"`` or ``"foreign"``.

    ``"run"``: a completed run whose manifest lists everything in it as gyrorod wrote it
    (``postprocess.manifest.verify``). A symbolic link or a file is ``"foreign"``.
    """
    try:
        st = os.lstat(d)
    except FileNotFoundError:
        return "missing"
    if not stat.S_ISDIR(st.st_mode):
        return "foreign"
    if not _entries(d):
        return "empty"
    return "run" if not manifest.is_staging(d) and not manifest.verify(d) else "foreign"


def _not_ours(d: Path) -> str:
    """Why directory ``d`` is not a run gyrorod may replace (for the refusal)."""
    if manifest.read(d) is None and looks_like_run(d):
        return (
            f"looks like a gyrorod run but has no {manifest.NAME} (the record of what "
            "gyrorod wrote; runs of older versions have none)"
        )
    found = manifest.verify(d)
    return f"holds files a gyrorod run does not write, or changed since (e.g. {found[0]!r})"


STAGED_FILES = re.compile(
    r"(frames/rod_\d{6}\.vtu|frames_lab/rod_lab_\d{6}\.vtu|(frames|frames_lab)/\..*\.tmp)"
)
"""Paths below the top level a run writes in its staging directory."""


def _foreign_in_staging(d: Path) -> str | None:
    """The first path of staging directory ``d`` a run does not write (None: none).

    ``d`` must carry gyrorod's staging manifest; its top-level names are run files, below them
    only frames (and what ``gyrorod render`` recorded in the manifest).
    """
    m = manifest.read(d)
    if m is None or m.get("staging") is not True:
        return f"no {manifest.NAME} of a staging directory"
    recorded = m["entries"]
    for rel, entry in manifest.scan(d).items():
        top = rel.split("/")[0]
        if recorded.get(rel) == entry:
            continue
        if "/" not in rel and (top in RUN_FILES or _temporary(top)):
            if entry["kind"] in ("file", "dir"):
                continue
        elif STAGED_FILES.fullmatch(rel) and entry["kind"] == "file":
            continue
        return rel
    return None


def read_state(d: Path) -> dict:
    """A run directory's summary.json as a dict ({} if missing, unreadable or not a dict)."""
    try:
        s = read_summary(d / "summary.json")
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
    def _leftovers(self) -> list[Path]:
        """The ``.D.replaced*`` swaps a killed promotion left (only those gyrorod wrote)."""
        parent = self.target.parent
        names = [n for n in _entries(parent) if n == self.replaced.name or _swap(n, self)]
        return [parent / n for n in sorted(names) if not manifest.verify(parent / n)]

    def _free_swap(self) -> Path:
        """A free name for the previous D during a promotion (``.D.replaced``, ``-1``, ...)."""
        k, swap = 0, self.replaced
        while os.path.lexists(swap):
            k += 1
            swap = self.replaced.with_name(f"{self.replaced.name}-{k}")
        return swap

    def recover(self) -> None:
        """Finish a promotion a kill cut short, and promote a completed, unpromoted run."""
        for swap in self._leftovers():
            if os.path.lexists(self.target):
                _rmtree(swap)  # killed after D.partial became D
            elif looks_like_run(self.partial) and read_state(self.partial).get("complete"):
                os.rename(self.partial, self.target)
                _rmtree(swap)
            else:  # (cannot happen) put the old D back
                os.rename(swap, self.target)
        if looks_like_run(self.partial) and read_state(self.partial).get("complete"):
            self.promote()  # killed between its summary and the rename

    def fresh(self, overwrite: bool = False) -> Path:
        """An empty ``D.partial`` for a new run, after the refusal policy (module docstring).

        Raises:
            SceneError: D is a file or holds what gyrorod did not write, or D.partial holds a
                resumable run or one gyrorod did not make, and not ``overwrite``.
        """
        kind = classify(self.target)
        if kind == "foreign" and not os.path.isdir(self.target):
            raise SceneError(f"{self.what}: exists and is not a directory")
        if kind == "foreign" and not overwrite:
            raise SceneError(
                f"{self.what}: {_not_ours(self.target)}; a run replaces its whole directory "
                "when it completes, so choose another --out, or pass --overwrite to replace it"
            )
        if os.path.lexists(self.partial) and not overwrite:
            self._check_discardable()
        _rmtree(self.partial)
        self.partial.mkdir()
        manifest.start(self.partial)
        return self.partial

    def _check_discardable(self) -> None:
        """Refuse to discard a D.partial that can be resumed, or that gyrorod did not make."""
        if not _entries(self.partial) and os.path.isdir(self.partial):
            return
        if not looks_like_run(self.partial):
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
        odd = _foreign_in_staging(self.partial)
        if odd is not None:
            raise SceneError(
                f"{self.what}: {str(self.partial)!r} holds a failed run, but also "
                f"{odd!r}, which a run does not write; move it away, or pass --overwrite "
                "to discard it all"
            )

    def resume(self) -> Path:
        """The directory of the interrupted run to continue (``D.partial``).

        A run interrupted before this layout (its files in ``D`` itself, incomplete, with a
        checkpoint) is first moved to ``D.partial``.

        Raises:
            SceneError: there is no interrupted run (missing, complete, or not a run).
        """
        where = f"{self.flag} {str(self.target)!r}"
        if looks_like_run(self.partial):
            return real_directory(self.partial, create=False)
        kind = classify(self.target)
        if looks_like_run(self.target):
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
        """Record what ``D.partial`` holds, move it into ``D``, then remove the previous ``D``."""
        for n in _entries(self.partial):  # torn temporary files of atomic writes
            if _temporary(n):
                try:
                    os.unlink(self.partial / n)
                except OSError:
                    pass
        manifest.write(self.partial)
        if os.path.lexists(self.target):
            swap = self._free_swap()
            os.rename(self.target, swap)
            os.rename(self.partial, self.target)
            _fsync_dir(self.target.parent)
            _rmtree(swap)
        else:
            os.rename(self.partial, self.target)
            _fsync_dir(self.target.parent)


def _swap(name: str, rd: RunDirectory) -> bool:
    """Whether ``name`` is one of ``rd``'s numbered swap names (``.D.replaced-3``)."""
    return re.fullmatch(re.escape(rd.replaced.name) + r"-\d+", name) is not None


__all__ = [
    "PARTIAL",
    "RUN_FILES",
    "FileLock",
    "RunDirBusy",
    "RunDirectory",
    "UnsafePathError",
    "check_out_path",
    "classify",
    "looks_like_run",
    "read_state",
    "resumable",
]
