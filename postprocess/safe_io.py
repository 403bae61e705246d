"""Reading run files and user texts safely: no link followed, no block, no unbounded parse.

A run directory is shared with whoever can write to it, and scene files travel between people,
so every read here is one the reader can bound before it starts:

- :func:`open_nofollow` opens a run file without following a symbolic link and without
  blocking on a FIFO planted in its place; :func:`read_regular_file` reads a file of at most a
  given size; :func:`real_directory` refuses a linked directory.
- :func:`loads_toml`, :func:`loads_json` and :func:`finite_float` fail only with
  :class:`ParseError`, one line: besides their own errors the standard library's parsers raise
  ValueError for an integer beyond Python's int-string limit (``tomllib``), RecursionError for
  a text nested 100000 deep (``json``: a valid ``summary.json``, a checkpoint's strings, a
  sweep point record), and ``math.isfinite`` OverflowError on a TOML integer of 400 digits.
- :func:`load_npz` reads an ``.npz`` within a memory bound decided before anything is
  allocated: ``numpy.load`` allocates each array from its ``.npy`` header, then decompresses
  into it, so a 4 MB ``checkpoint.npz`` or ``centreline.npz`` (deflate, zip64) could declare
  and fill a 4 GiB array of zeros. Every member's header is read first; a member that is not
  a plain numeric or text array, whose header disagrees with the archive's own sizes, or a
  total beyond what the caller's run can have written is refused before any data is read.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import struct
import tomllib
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class UnsafePathError(OSError):
    """A run-directory path is a symbolic link (or not a regular file / directory)."""


class DamagedFileError(ValueError):
    """A result file that cannot be continued or read back (torn, edited, not ours)."""


_FLAGS = {
    "r": os.O_RDONLY,
    "w": os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
    "a": os.O_WRONLY | os.O_CREAT | os.O_APPEND,
    "x": os.O_WRONLY | os.O_CREAT | os.O_EXCL,
}


def open_nofollow(path, mode: str = "r", **kw):
    """``open(path, mode)`` that refuses a symbolic link and anything but a regular file.

    ``mode`` is one of r, w, a, x with an optional b; ``kw`` go to :func:`os.fdopen` (e.g.
    ``encoding``). The last path component is opened with ``O_NOFOLLOW`` (a link raises
    :class:`UnsafePathError`) and ``O_NONBLOCK`` (a FIFO planted in its place cannot block the
    open; the flag is cleared again for a regular file).

    Raises:
        UnsafePathError: the path is a symbolic link, a FIFO, a device or a directory.
        OSError: as ``open`` (missing file, permissions, disk full, ...).
    """
    flags = _FLAGS[mode.replace("b", "")] | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise UnsafePathError(
                errno.ELOOP,
                "is a symbolic link (refused: run files are never read or written through links)",
                str(path),
            ) from None
        raise
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise UnsafePathError(errno.EINVAL, "is not a regular file", str(path))
        os.set_blocking(fd, True)
        return os.fdopen(fd, mode, **kw)
    except BaseException:
        os.close(fd)
        raise


def read_regular_file(path, max_bytes: int, follow: bool = True) -> bytes | None:
    """The bytes of a regular file of at most ``max_bytes`` (None if it is larger).

    Opened without blocking (a FIFO named instead of a file cannot hang the reader) and, with
    ``follow`` False, without following a symbolic link.

    Raises:
        UnsafePathError: not a regular file (a FIFO, a device, a directory), or a link when
            ``follow`` is False.
        OSError: as ``open``.
    """
    if not follow:
        with open_nofollow(path, "rb") as f:
            data = f.read(max_bytes + 1)
        return data if len(data) <= max_bytes else None
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NONBLOCK)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UnsafePathError(errno.EINVAL, "is not a regular file", str(path))
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb") as f:
            fd = -1
            data = f.read(max_bytes + 1)
    finally:
        if fd >= 0:
            os.close(fd)
    return data if len(data) <= max_bytes else None


def real_directory(path, create: bool = True) -> Path:
    """``path`` as a directory that is not a symbolic link (created if missing and ``create``).

    Raises:
        UnsafePathError: the path is a symbolic link or not a directory.
    """
    path = Path(path)
    if create:
        try:
            path.mkdir()
        except FileExistsError:
            pass
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        raise UnsafePathError(
            errno.ELOOP,
            "is a symbolic link (refused: run directories are never entered through links)",
            str(path),
        )
    if not stat.S_ISDIR(st.st_mode):
        raise UnsafePathError(errno.ENOTDIR, "is not a directory", str(path))
    return path


# --- texts -------------------------------------------------------------------------------------

MAX_FLOAT = 1.7976931348623157e308
"""The largest finite float; an integer beyond it is not a number gyrorod can use."""


class ParseError(ValueError):
    """A text that is not what was expected, in one line."""


class NumberTooLongError(ParseError):
    """A number with more digits than Python reads (its int-string limit)."""


def loads_toml(text: str, what: str) -> dict:
    """``tomllib.loads`` that fails only with :class:`ParseError` (``what: reason``)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(f"{what}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ParseError(f"{what}: nested too deeply to be a scene") from None
    except ValueError as exc:  # (an integer beyond Python's int-string limit)
        raise NumberTooLongError(
            f"{what}: a number too long to read ({str(exc).split(';')[0]})"
        ) from None


def loads_json(text: str | bytes, what: str):
    """``json.loads`` that fails only with :class:`ParseError` (deep nesting included)."""
    try:
        return json.loads(text)
    except RecursionError:
        raise ParseError(f"{what}: nested too deeply to be a gyrorod file") from None
    except ValueError as exc:  # (JSONDecodeError, UnicodeDecodeError, the int-string limit)
        raise ParseError(f"{what}: not JSON ({str(exc)[:200]})") from None


def finite_float(v) -> float | None:
    """``v`` as a finite float, or None (a bool, not a number, NaN, Inf, beyond 1.8e308).

    An integer of any size is compared exactly, without converting it (no OverflowError).
    """
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    if isinstance(v, int):
        return float(v) if -MAX_FLOAT <= v <= MAX_FLOAT else None
    return v if math.isfinite(v) else None


# --- npz archives ------------------------------------------------------------------------------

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
    except MemoryError:
        raise NpzTooLargeError(f"{path.name}: its arrays do not fit in memory") from None
    except (
        zipfile.BadZipFile,
        zlib.error,
        struct.error,
        ValueError,
        EOFError,
        KeyError,
        NotImplementedError,
        OverflowError,
    ) as exc:
        raise DamagedFileError(
            f"{path.name}: not a readable .npz ({type(exc).__name__}: {str(exc)[:200]})"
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


__all__ = [
    "MAX_FLOAT",
    "DamagedFileError",
    "NpzMember",
    "NpzTooLargeError",
    "NumberTooLongError",
    "ParseError",
    "UnsafePathError",
    "finite_float",
    "inspect_npz",
    "load_npz",
    "loads_json",
    "loads_toml",
    "open_nofollow",
    "read_regular_file",
    "real_directory",
]
