"""What gyrorod wrote in a run directory, recorded beside it, so that only that is ever replaced.

A new run into ``D`` replaces ``D`` when it completes. Recognising "a gyrorod run" by its
top-level names let a look-alike folder be replaced with the user's ``frames/holiday.jpg``,
``render/final_cut.mp4`` or the comments of a hand-edited ``scene.toml``. So every run
directory gyrorod completes holds :data:`NAME`, the list of every file and folder it wrote with
its size, modification time and (for files up to :data:`HASHED_BYTES`) sha256; ``gyrorod
render`` adds what it writes there (:func:`add`). A directory is gyrorod's own (and may be
replaced without ``--overwrite``) only if :func:`verify` finds nothing in it that the manifest
does not list as it is: a file added, edited or replaced by a link makes it the user's. Files
gyrorod wrote and that are gone since are no loss.

The staging directory of a run being written (``D.partial``) holds the manifest from its
creation on (:func:`start`), marked ``staging``: it says the folder is gyrorod's, while its
files are listed when the run completes (:func:`write`).
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path

from postprocess.io import atomic_write_text
from postprocess.safe_io import ParseError, loads_json, open_nofollow, read_regular_file

NAME = ".gyrorod-manifest.json"
"""The manifest's file name in a run directory (not itself listed)."""
VERSION = 1
HASHED_BYTES = 2**20
"""Files up to this size are recorded with their sha256 (scene.toml, summary.json, plots);
larger ones (frames, centreline.npz) by size and modification time, so that checking a run of
thousands of frames costs one ``stat`` per file."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open_nofollow(path, "rb") as f:
        for block in iter(lambda: f.read(2**20), b""):
            h.update(block)
    return h.hexdigest()


def _entry(p: Path) -> dict:
    st = os.lstat(p)
    if stat.S_ISDIR(st.st_mode):
        return {"kind": "dir"}
    if not stat.S_ISREG(st.st_mode):
        return {"kind": "link" if stat.S_ISLNK(st.st_mode) else "other"}
    e = {"kind": "file", "size": st.st_size, "mtime_ns": st.st_mtime_ns}
    if st.st_size <= HASHED_BYTES:
        e["sha256"] = _sha256(p)
    return e


def scan(d: Path) -> dict[str, dict]:
    """{relative path: entry} of everything under ``d`` (no link followed; the manifest not).

    A link or anything but a regular file or directory is recorded as such (kind ``"link"``
    or ``"other"``), never followed.
    """
    d = Path(d)
    out: dict[str, dict] = {}
    for dirpath, dirnames, filenames in os.walk(d, followlinks=False):
        for name in sorted(dirnames + filenames):
            p = Path(dirpath) / name
            rel = p.relative_to(d).as_posix()
            if rel != NAME:
                out[rel] = _entry(p)
    return out


def _save(d: Path, manifest: dict) -> None:
    atomic_write_text(Path(d) / NAME, json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def start(d: Path, writer: str = "gyrorod run") -> None:
    """Mark the new, empty staging directory ``d`` as gyrorod's (its files listed later)."""
    _save(d, {"version": VERSION, "writer": writer, "staging": True, "entries": {}})


def write(d: Path, writer: str = "gyrorod run") -> dict:
    """Record everything now in ``d`` as written by gyrorod; returns the manifest.

    A run's last step before it is promoted into place. (A link planted in the staging
    directory is recorded as a link: replacing the run later removes the link, not its target.)
    """
    manifest = {"version": VERSION, "writer": writer, "entries": scan(d)}
    _save(d, manifest)
    return manifest


def add(d: Path, paths, writer: str) -> None:
    """Record more files gyrorod wrote in ``d`` (``gyrorod render``'s outputs under render/).

    A no-op if ``d`` has no manifest (a run written before manifests: it stays the user's).
    """
    current = read(d)
    if current is None:
        return
    root = Path(d).resolve()
    for p in paths:
        rel = Path(p).resolve().relative_to(root).as_posix()
        parts = rel.split("/")
        for i in range(1, len(parts)):
            current["entries"]["/".join(parts[:i])] = {"kind": "dir"}
        current["entries"][rel] = _entry(root / rel)
    if writer not in str(current.get("writer")):
        current["writer"] = f"{current.get('writer')}, {writer}"
    _save(d, current)


def read(d: Path) -> dict | None:
    """The manifest of ``d``, or None (missing, unreadable, not a manifest)."""
    try:
        data = read_regular_file(Path(d) / NAME, 256 * 2**20, follow=False)
        m = loads_json(data, NAME) if data is not None else None
    except (OSError, ParseError):
        return None
    ok = isinstance(m, dict) and m.get("version") == VERSION and isinstance(m.get("entries"), dict)
    return m if ok else None


def verify(d: Path) -> list[str]:
    """The paths in ``d`` gyrorod did not write, or that changed since (empty: all its own).

    Without a manifest every path is reported (a directory gyrorod cannot show it wrote is the
    user's, an empty one aside); a staging manifest lists no files yet.
    """
    m = read(d)
    now = scan(d)
    if m is None:
        return sorted(now) or ([NAME] if os.path.lexists(Path(d) / NAME) else [])
    want = m["entries"]
    return [k for k in sorted(now) if want.get(k) != now[k]]


def is_staging(d: Path) -> bool:
    """Whether ``d`` is a staging directory gyrorod created (:func:`start`)."""
    m = read(d)
    return m is not None and m.get("staging") is True


__all__ = ["HASHED_BYTES", "NAME", "add", "is_staging", "read", "scan", "start", "verify", "write"]
