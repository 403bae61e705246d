"""Read an .npz of a run directory within a memory bound decided before anything is allocated.

``numpy.load`` allocates each array from its ``.npy`` header, then decompresses into it: a
4 MB ``checkpoint.npz`` or ``centreline.npz`` (deflate, zip64) can declare and hold a 4 GiB
array of zeros, and ``gyrorod run --resume`` or ``gyrorod render`` then grew at 240-410 MB/s.
:func:`inspect_npz` reads every member's header only (its shape and dtype: what it would take
to hold it), and :func:`load_npz` refuses the file before reading any data if a member is not
a plain numeric or text array, its header disagrees with the archive's own sizes, or the
whole is larger than the caller allows (the caller knows what the run can have written: its
nodes, frames and state size).

Prototype of the fix of issue 25 (cause "npz arrays decompressed without a bound"): for
``postprocess.io.read_centreline`` and ``runs.runner.read_checkpoint``.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from postprocess.io import DamagedFileError, open_nofollow

ALLOWED_KINDS = "biufU"
"""dtype kinds a run writes: bool, integers, floats, text (never objects, never void)."""

MAX_MEMBERS = 10_000
"""More members than any run writes (a checkpoint has ~70)."""


class NpzTooLargeError(DamagedFileError):
    """An .npz whose arrays would take more memory than allowed (or lie about their size)."""


@dataclass(frozen=True)
class NpzMember:
    """One array of an .npz, from its header: name (without .npy), shape, dtype, bytes."""

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype
    nbytes: int


def _header(f) -> tuple[tuple[int, ...], np.dtype, int]:
    """(shape, dtype, header length) of an .npy stream, reading the header only."""
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    elif version in ((2, 0), (3, 0)):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        raise ValueError(f"unknown .npy version {version}")
    return tuple(int(n) for n in shape), np.dtype(dtype), f.tell()


def _members(z: zipfile.ZipFile, name: str) -> dict[str, NpzMember]:
    infos = z.infolist()
    if len(infos) > MAX_MEMBERS:
        raise DamagedFileError(f"{name}: {len(infos)} members; not a gyrorod file")
    out = {}
    for info in infos:
        if not info.filename.endswith(".npy"):
            raise DamagedFileError(f"{name}: member {info.filename!r} is not an array")
        with z.open(info) as f:
            shape, dtype, head = _header(f)
        key = info.filename[:-4]
        if dtype.kind not in ALLOWED_KINDS or dtype.hasobject or dtype.fields:
            raise DamagedFileError(
                f"{name}: array {key!r} has dtype {dtype}; a gyrorod file holds numbers and "
                "text only"
            )
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes != info.file_size - head:
            raise NpzTooLargeError(
                f"{name}: array {key!r} declares {nbytes} bytes but the archive records "
                f"{info.file_size - head}; damaged or crafted"
            )
        out[key] = NpzMember(key, shape, dtype, nbytes)
    return out


def _opened(path, read):
    """``read(zipfile, name)`` on ``path`` opened once, without following a link."""
    path = Path(path)
    try:
        with open_nofollow(path, "rb") as fh, zipfile.ZipFile(fh) as z:
            return read(z, path.name)
    except DamagedFileError:
        raise
    except (zipfile.BadZipFile, ValueError, EOFError, KeyError, NotImplementedError) as exc:
        raise DamagedFileError(
            f"{path.name}: not a readable .npz ({type(exc).__name__}: {exc})"
        ) from None


def inspect_npz(path) -> dict[str, NpzMember]:
    """Every member's shape, dtype and size in bytes, without reading its data.

    Raises:
        DamagedFileError: not a zip archive, a member that is not an .npy array, an object or
            structured dtype, or a header whose size disagrees with the archive's record of
            the member (a declared 4 GiB array in a member recorded smaller, or the reverse).
        UnsafePathError: ``path`` is a symbolic link or not a regular file.
    """
    return _opened(path, _members)


def load_npz(path, max_bytes: float, shapes: dict | None = None) -> dict[str, np.ndarray]:
    """The arrays of an .npz, refused before any allocation beyond ``max_bytes`` in total.

    The headers are checked and the data read from one open file (no window in which the
    file checked and the file read differ).

    Args:
        path: the file (opened without following links).
        max_bytes: the most the arrays may take together (what the caller's run can have
            written; e.g. frames x nodes x 3 x 8 bytes for a centreline).
        shapes: optional {name: callable(members) -> expected shape}: a member whose header
            shape differs is refused (e.g. ``X`` must be ``(t.size, S.size)``).

    Raises:
        NpzTooLargeError: the arrays' headers add up to more than ``max_bytes``.
        DamagedFileError: as :func:`inspect_npz`, or a shape other than expected.
    """

    def read(z: zipfile.ZipFile, name: str) -> dict[str, np.ndarray]:
        members = _members(z, name)
        total = sum(m.nbytes for m in members.values())
        if total > max_bytes:
            big = max(members.values(), key=lambda m: m.nbytes)
            raise NpzTooLargeError(
                f"{name}: its arrays would take {total / 2**20:.4g} MiB (the largest, "
                f"{big.name!r}, {big.shape} {big.dtype}), more than the "
                f"{max_bytes / 2**20:.4g} MiB this run can have written; damaged or crafted"
            )
        for key, want in (shapes or {}).items():
            if key in members and members[key].shape != tuple(want(members)):
                raise DamagedFileError(
                    f"{name}: array {key!r} has shape {members[key].shape}, expected "
                    f"{tuple(want(members))}"
                )
        out = {}
        for key in members:
            with z.open(key + ".npy") as f:
                out[key] = np.lib.format.read_array(f, allow_pickle=False)
        return out

    return _opened(path, read)


__all__ = ["NpzMember", "NpzTooLargeError", "inspect_npz", "load_npz"]
