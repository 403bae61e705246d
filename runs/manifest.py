"""What a run wrote, recorded beside it, so that only what gyrorod wrote is ever replaced.

A new run into ``D`` replaces ``D`` when it completes, and ``runs.rundir.classify`` decides
whether ``D`` is "a gyrorod run" from its top-level names: ``frames/holiday.jpg``,
``render/final_cut.mp4`` and the comments of a hand-edited ``scene.toml`` were deleted with it
(issue 25), and any folder named ``.D.replaced`` beside ``D`` was removed by the next run.
A manifest fixes the cause: every run directory gyrorod completes holds
``.gyrorod-manifest.json``, the list of every file and folder it wrote with its size and
sha256; ``gyrorod render`` adds what it writes under ``render/``. A directory may be replaced
(or a ``.D.replaced`` removed) only if :func:`verify` finds it exactly as recorded: a file
added, edited or replaced by a link makes it the user's, refused without ``--overwrite``.

The same record serves the resume check (frames deleted or edited in ``D.partial`` since the
checkpoint: the kept frames are compared with the manifest the checkpoint saw) and a sweep's
point records (:func:`record_digest`: an edited record is recomputed, not believed).

Prototype of the fix of issue 25 (cause "directory replacement trusts top-level names"):
``runs.rundir.classify`` / ``RunDirectory.fresh`` / ``promote`` / ``recover`` and
``runs.points.PointStore`` are where it belongs.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path

from postprocess.io import atomic_write_text, open_nofollow

NAME = ".gyrorod-manifest.json"
"""The manifest's file name in a run directory (not itself listed)."""
VERSION = 1


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open_nofollow(path, "rb") as f:
        for block in iter(lambda: f.read(2**20), b""):
            h.update(block)
    return h.hexdigest()


def scan(d: Path) -> dict[str, dict]:
    """{relative path: {"kind", "size", "sha256"}} of everything under ``d`` (no links followed).

    A link or anything but a regular file or directory is recorded as such (kind ``"link"``
    or ``"other"``): a manifest never lists one, so its presence fails :func:`verify`.
    """
    d = Path(d)
    out: dict[str, dict] = {}
    for dirpath, dirnames, filenames in os.walk(d, followlinks=False):
        for name in sorted(dirnames + filenames):
            p = Path(dirpath) / name
            rel = p.relative_to(d).as_posix()
            if rel == NAME:
                continue
            st = os.lstat(p)
            if stat.S_ISDIR(st.st_mode):
                out[rel] = {"kind": "dir"}
            elif stat.S_ISREG(st.st_mode):
                out[rel] = {"kind": "file", "size": st.st_size, "sha256": _sha256(p)}
            else:
                out[rel] = {"kind": "link" if stat.S_ISLNK(st.st_mode) else "other"}
    return out


def write(d: Path, writer: str = "gyrorod run") -> dict:
    """Record everything now in ``d`` as written by gyrorod (the run's last step before promotion).

    Returns the manifest written.
    """
    entries = scan(d)
    bad = [k for k, v in entries.items() if v["kind"] not in ("file", "dir")]
    if bad:
        raise ValueError(f"{d}: {bad[0]!r} is not a regular file or directory")
    manifest = {"version": VERSION, "writer": writer, "entries": entries}
    atomic_write_text(Path(d) / NAME, json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def add(d: Path, paths, writer: str) -> None:
    """Record more files gyrorod wrote in ``d`` (``gyrorod render``'s outputs under render/)."""
    current = read(d)
    if current is None:
        raise ValueError(f"{d}: no manifest to add to")
    now = scan(d)
    for p in paths:
        rel = Path(p).resolve().relative_to(Path(d).resolve()).as_posix()
        parts = rel.split("/")
        for i in range(1, len(parts)):
            current["entries"]["/".join(parts[:i])] = {"kind": "dir"}
        current["entries"][rel] = now[rel]
    current["writer"] = f"{current.get('writer')}, {writer}"
    atomic_write_text(Path(d) / NAME, json.dumps(current, indent=1, sort_keys=True) + "\n")


def read(d: Path) -> dict | None:
    """The manifest of ``d``, or None (missing, unreadable, not a manifest)."""
    try:
        with open_nofollow(Path(d) / NAME, "r") as f:
            m = json.loads(f.read(64 * 2**20))
    except (OSError, ValueError, RecursionError):
        return None
    ok = isinstance(m, dict) and m.get("version") == VERSION and isinstance(m.get("entries"), dict)
    return m if ok else None


def verify(d: Path) -> list[str]:
    """What in ``d`` gyrorod did not write, one phrase per path (empty: all of it is its own).

    Without a manifest, everything is reported (a directory gyrorod cannot show it wrote is
    the user's).
    """
    m = read(d)
    now = scan(d)
    if m is None:
        return [f"{k} (no manifest)" for k in sorted(now)] or ["no manifest"]
    want = m["entries"]
    out = []
    for k in sorted(set(now) | set(want)):
        if k not in want:
            out.append(f"{k} not written by gyrorod")
        elif k not in now:
            continue  # (gone since: nothing of the user's is lost by replacing the rest)
        elif now[k] != want[k]:
            out.append(f"{k} changed since gyrorod wrote it")
    return out


def record_digest(rec: dict) -> str:
    """sha256 of a sweep point record's canonical JSON (without its own ``digest`` field)."""
    body = {k: v for k, v in rec.items() if k != "digest"}
    return hashlib.sha256(
        json.dumps(body, sort_keys=True, separators=(",", ":"), default=str).encode()
    ).hexdigest()


__all__ = ["NAME", "add", "read", "record_digest", "scan", "verify", "write"]
