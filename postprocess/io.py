"""Result files every solver writes, and their readers (numpy only).

A run directory holds ``timeseries.csv`` (its columns' units in
``timeseries.csv-metadata.json``), ``summary.json``, ``centreline.npz``, ``scene.toml``,
``Ym.png`` and, when asked, ``rod.pvd`` with ``frames/rod_NNNNNN.vtu``; while a run goes (and
after it is interrupted) also ``checkpoint.npz`` (the solver state at the last frame, for
``gyrorod run --resume``) and ``centreline.part`` (the frames so far).

Run-directory files are opened with :func:`open_nofollow` (``O_NOFOLLOW``: a symbolic link
planted in a run directory is refused, never written through or read from) and replaced
through uniquely named temporary files (:func:`atomic_write_text`, :func:`atomic_save_npz`), so
a planted ``*.tmp`` name cannot redirect a write either.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from postprocess.safe_io import (
    DamagedFileError,
    ParseError,
    load_npz,
    loads_json,
    open_nofollow,
    read_regular_file,
)

TIMESERIES_COLUMNS = (
    "t",
    "T",
    "Omega",
    "dOmega",
    "C",
    "E",
    "Ym",
    "tip_x",
    "tip_y",
    "N_clamp_x",
    "N_clamp_y",
    "phi",
    "max_surface_strain",
)
"""The columns of timeseries.csv; :data:`COLUMN_UNITS` gives each one's unit and meaning
(runs before ``phi`` existed lack it, ``postprocess.rundata`` then integrates Omega; runs
before ``max_surface_strain`` existed lack that)."""

COLUMN_UNITS = {
    "t": ("s", "time"),
    "T": ("1", "dimensionless time t / t*"),
    "Omega": ("rad/s", "angular velocity of the arm"),
    "dOmega": ("rad/s^2", "angular acceleration of the arm"),
    "C": ("1", "centrifugal number rhoA Omega^2 R L^3 / B"),
    "E": ("1", "Euler number rhoA dOmega R L^3 / B"),
    "Ym": ("1", "midpoint deflection y(L/2) / L"),
    "tip_x": ("m", "inner end x in the rotating frame, origin on the rotation axis"),
    "tip_y": ("m", "inner end y in the rotating frame"),
    "N_clamp_x": ("N", "internal force at the clamped outer end, x (empty: the solver has none)"),
    "N_clamp_y": ("N", "internal force at the clamped outer end, y"),
    "phi": ("rad", "arm angle, the integral of Omega from 0 to t"),
    "max_surface_strain": ("1", "largest surface strain |kappa - kappa0| h / 2 along the rod"),
    "E_kinetic": ("J", "kinetic energy in the rotating frame"),
    "E_bending": ("J", "bending energy"),
    "W_centrifugal": ("J", "work of the centrifugal force since t = 0"),
    "W_euler": ("J", "work of the Euler force since t = 0"),
    "W_coriolis": ("J", "work of the Coriolis force since t = 0 (zero but for the scheme)"),
    "W_damping": ("J", "energy dissipated by the damping since t = 0"),
    "energy_residual": (
        "J",
        "energy balance: E_kinetic + E_bending - their values at t = 0 - (W_centrifugal + "
        "W_euler + W_coriolis - W_damping)",
    ),
}
"""Every time-series column's unit ("1": dimensionless) and meaning, as written beside the
CSV in ``timeseries.csv-metadata.json`` (:func:`write_columns_metadata`); the energy columns
are ``fem.energy.COLUMNS``."""

METADATA_SUFFIX = "-metadata.json"
"""``timeseries.csv`` + this: the columns' units, as the W3C's CSV on the Web names it."""


def write_columns_metadata(csv_path, columns: Sequence[str]) -> Path:
    """Write ``<csv>-metadata.json``: each column's name, unit and meaning, next to the CSV.

    A W3C *CSV on the Web* (CSVW) table description (``schema:unitText`` per column), so
    the CSV itself stays a plain table that numpy, pandas and ParaView read unchanged.
    Returns the file written.
    """
    csv_path = Path(csv_path)
    described = []
    for c in columns:
        unit, meaning = COLUMN_UNITS.get(c, ("", ""))
        described.append(
            {
                "name": c,
                "titles": c,
                "datatype": "double",
                "schema:unitText": unit,
                "dc:description": meaning,
            }
        )
    meta = {
        "@context": "http://www.w3.org/ns/csvw",
        "url": csv_path.name,
        "dc:title": "gyrorod time series (SI units; 1 = dimensionless)",
        "tableSchema": {"columns": described},
    }
    out = csv_path.with_name(csv_path.name + METADATA_SUFFIX)
    atomic_write_text(out, json.dumps(meta, indent=1) + "\n")
    return out


def read_units(path) -> dict[str, str]:
    """{column: unit} of a run's timeseries.csv (a run directory or the CSV).

    Read from its metadata file; {} for a run written before it existed.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "timeseries.csv"
    try:
        with open_nofollow(path.with_name(path.name + METADATA_SUFFIX), "r") as f:
            meta = json.loads(f.read(2**20))
        return {c["name"]: c["schema:unitText"] for c in meta["tableSchema"]["columns"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def _read_umask() -> int:
    """The process's umask (from /proc where it can be read without changing it)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _atomic(path: Path, write, binary: bool) -> None:
    """Write ``path`` via a new, uniquely named file beside it and ``os.replace``.

    The temporary file is created exclusively (``mkstemp``: ``O_EXCL | O_NOFOLLOW``), so a
    link planted under any name cannot redirect the write, and it is removed if writing fails
    (disk full); ``os.replace`` replaces a link at ``path`` itself, never its target.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", text=not binary
    )
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; result files are shared
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write via a temporary file and rename, so a reader never sees half a file."""
    _atomic(path, lambda f: f.write(text), binary=False)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`_atomic`)."""
    _atomic(path, lambda f: f.write(data), binary=True)


def atomic_save_npz(path: Path, compressed: bool = False, **arrays) -> None:
    """``np.savez`` (or ``savez_compressed``) to ``path`` atomically (see :func:`_atomic`)."""
    save = np.savez_compressed if compressed else np.savez
    _atomic(path, lambda f: save(f, **arrays), binary=True)


class TimeseriesWriter:
    """Appends rows to timeseries.csv and flushes each, so an interrupted run keeps its rows.

    ``keep_rows``: continue an existing file after its first ``keep_rows`` rows (resume); the
    rows after them (written after the last checkpoint) are dropped. :meth:`digest` is the
    sha256 of the file's text so far (a checkpoint stores it, so that a resumed run can tell
    its kept rows are the ones it wrote).
    """

    def __init__(self, path: Path, columns=TIMESERIES_COLUMNS, keep_rows: int | None = None):
        self.columns = tuple(columns)
        path = Path(path)
        self._sha = hashlib.sha256()
        if keep_rows is None:
            self._f = open_nofollow(path, "w")
            self._write(",".join(self.columns) + "\n")
        else:
            try:
                with open_nofollow(path, "r", errors="replace") as f:
                    lines = f.read().splitlines()
            except FileNotFoundError:  # (the run's own file, gone: the directory is damaged)
                raise DamagedFileError(
                    f"{path}: missing; the interrupted run wrote {keep_rows} rows there"
                ) from None
            if not lines or lines[0] != ",".join(self.columns) or len(lines) - 1 < keep_rows:
                raise DamagedFileError(f"{path}: expected a header and at least {keep_rows} rows")
            text = "\n".join(lines[: keep_rows + 1]) + "\n"
            atomic_write_text(path, text)
            self._sha.update(text.encode())
            self._f = open_nofollow(path, "a")

    def _write(self, line: str) -> None:
        self._f.write(line)
        self._sha.update(line.encode())

    def write(self, row: dict) -> None:
        """Append one row (every column, 17 significant digits) and flush it."""
        self._write(",".join(f"{row[c]:.17g}" for c in self.columns) + "\n")  # round-trips
        self._f.flush()

    def digest(self) -> str:
        """sha256 (hex) of the file's text written or kept so far."""
        return self._sha.hexdigest()

    def close(self) -> None:
        """Close the file."""
        self._f.close()


def read_timeseries(path) -> dict[str, np.ndarray]:
    """timeseries.csv (or a run directory) -> {column: array}."""
    path = Path(path)
    if path.is_dir():
        path = path / "timeseries.csv"
    with open_nofollow(path, "r", errors="replace") as f:
        data = np.genfromtxt(f, delimiter=",", names=True)
    data = np.atleast_1d(data)
    return {name: np.asarray(data[name], dtype=float) for name in data.dtype.names}


def write_csv(
    path: Path, columns: Sequence[str], rows: Iterable[dict], float_format: str | None = None
) -> None:
    """Write a table: a header, then one line per row dict (the one CSV writer of the tables).

    Written atomically (a reader never sees half a table), LF line ends, parent directory
    created. A missing key or None is an empty cell; a list or dict is canonical JSON; a float
    is ``format(v, float_format)`` (default ``str(v)``, which round-trips); anything else is
    ``str(v)``. Streamed result files (``timeseries.csv``) have :class:`TimeseriesWriter`.

    Args:
        path: the file.
        columns: the header, in order.
        rows: dicts keyed by column.
        float_format: e.g. ".12g" (sweep tables) or ".8g" (figure data).
    """

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return str(v) if float_format is None else format(v, float_format)
        if isinstance(v, (list, dict)):
            return json.dumps(v, sort_keys=True, separators=(",", ":"), default=str)
        return str(v)

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(columns))
    for row in rows:
        w.writerow([cell(row.get(c)) for c in columns])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, buf.getvalue())


def write_summary(path: Path, summary: dict) -> None:
    """Write summary.json atomically (numpy scalars and arrays as JSON numbers and lists)."""
    atomic_write_text(Path(path), json.dumps(summary, indent=2, default=json_default) + "\n")


MAX_SUMMARY_BYTES = 16 * 2**20
"""summary.json is a few kB; anything beyond this is not one gyrorod wrote."""


def read_summary(path):
    """summary.json (or a run directory's), parsed (a dict, if gyrorod wrote it).

    Raises:
        ParseError: not JSON, nested too deeply, or larger than :data:`MAX_SUMMARY_BYTES`.
        OSError: unreadable (UnsafePathError: a link, a FIFO).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "summary.json"
    data = read_regular_file(path, MAX_SUMMARY_BYTES, follow=False)
    if data is None:
        raise ParseError(f"{path.name}: larger than {MAX_SUMMARY_BYTES // 2**20} MB")
    return loads_json(data, path.name)


def json_default(v):
    """``json.dumps(default=...)`` for numpy values: scalars as numbers, arrays as lists."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def write_centreline(path: Path, S, t, T, X, Y, theta, length: float, radius: float) -> None:
    """centreline.npz: S [-], t [s], T [-], and X, Y, theta [-] (frames x nodes)."""
    atomic_save_npz(
        path,
        compressed=True,
        S=np.asarray(S),
        t=np.asarray(t),
        T=np.asarray(T),
        X=np.asarray(X),
        Y=np.asarray(Y),
        theta=np.asarray(theta),
        length=length,
        radius=radius,
    )


MAX_FRAMES = 10**5
"""The most frames a run writes (``runs.scene.limits`` refuses a run with more)."""


def centreline_bound(nodes: int, frames: int = MAX_FRAMES + 1) -> float:
    """The most bytes centreline.npz (or .part) holds for ``frames`` frames of ``nodes`` nodes."""
    return 8.0 * (frames * (2 + 3 * nodes) + nodes) + 2**16


class CentrelineWriter:
    """Streams centreline frames to ``centreline.part`` (raw float64 rows t, T, X, Y, theta).

    It turns them into ``centreline.npz`` on ``close()``, so a long run holds no frames in
    memory. ``keep_until``: resume, keeping the frames with t <= keep_until from an existing
    ``centreline.part`` or ``centreline.npz`` and dropping later ones; ``max_frames``: the
    frames the run can have (a kept file holding more is refused unread).
    """

    def __init__(
        self,
        directory: Path,
        S,
        length: float,
        radius: float,
        keep_until: float | None = None,
        max_frames: int = MAX_FRAMES + 1,
    ):
        self.dir = Path(directory)
        self.S = np.asarray(S, float)
        self.L, self.R = length, radius
        self.part = self.dir / "centreline.part"
        self.max_bytes = centreline_bound(self.S.size, max_frames)
        kept = np.zeros((0, 2 + 3 * self.S.size))
        if keep_until is not None:
            try:
                if os.path.lexists(self.part):
                    kept = self._read_part()
                elif os.path.lexists(self.dir / "centreline.npz"):
                    c = read_centreline(self.dir, self.max_bytes)
                    if np.asarray(c["S"]).size == self.S.size:
                        kept = np.column_stack([c["t"], c["T"], c["X"], c["Y"], c["theta"]])
            except DamagedFileError:
                raise
            except (ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
                raise DamagedFileError(
                    f"{self.dir}: its centreline frames cannot be read "
                    f"({type(exc).__name__}: {exc})"
                ) from None
            kept = kept[kept[:, 0] <= keep_until + 1e-12 * max(1.0, abs(keep_until))]
        self._f = open_nofollow(self.part, "wb")
        kept = np.ascontiguousarray(kept, dtype=np.float64)
        kept.tofile(self._f)
        self._f.flush()
        self._sha = hashlib.sha256(kept.tobytes())
        self.frames = kept.shape[0]

    def _read_part(self) -> np.ndarray:
        """(frames, 2 + 3 nodes) rows of centreline.part; a torn last row is dropped."""
        width = 2 + 3 * self.S.size
        raw = read_regular_file(self.part, int(self.max_bytes), follow=False)
        if raw is None:
            raise DamagedFileError(f"{self.part}: larger than the run's frames can be")
        data = np.frombuffer(raw[: len(raw) // 8 * 8], dtype=np.float64)
        data = data[: data.size // width * width].reshape(-1, width)
        t = data[:, 0]
        if not (np.all(np.isfinite(data)) and np.all(np.diff(t) > 0) and np.all(t >= 0)):
            raise DamagedFileError(
                f"{self.part}: not frames this run wrote (non-finite values or times out of order)"
            )
        return data

    def write(self, t: float, T: float, X, Y, theta) -> None:
        """Append one frame (t in s, T = t/t*, dimensionless X, Y, theta) and flush it."""
        row = np.concatenate([[t, T], X, Y, theta]).astype(np.float64)
        row.tofile(self._f)
        self._f.flush()
        self._sha.update(row.tobytes())
        self.frames += 1

    def digest(self) -> str:
        """sha256 (hex) of the frames written or kept so far (as :class:`TimeseriesWriter`)."""
        return self._sha.hexdigest()

    def close(self) -> None:
        """Close the part file and turn it into centreline.npz (then remove it)."""
        self._f.close()
        n = self.S.size
        data = self._read_part()
        if data.shape[0]:
            write_centreline(
                self.dir / "centreline.npz",
                self.S,
                data[:, 0],
                data[:, 1],
                data[:, 2 : 2 + n],
                data[:, 2 + n : 2 + 2 * n],
                data[:, 2 + 2 * n :],
                self.L,
                self.R,
            )
        self.part.unlink()


def read_centreline(path, max_bytes: float = math.inf) -> dict[str, np.ndarray]:
    """centreline.npz (or a run directory's) -> {S, t, T, X, Y, theta, length, radius}.

    ``max_bytes``: the most its arrays may hold (:func:`centreline_bound`), checked from the
    archive's headers before any array is read; X, Y, theta must be (frames, nodes).

    Raises:
        DamagedFileError: not a readable .npz, too large, or arrays of other shapes.
        OSError: unreadable (UnsafePathError: a link, a FIFO).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "centreline.npz"

    def frames_by_nodes(m):
        return (m["t"].shape[0] if "t" in m and m["t"].shape else -1, _nodes(m))

    shapes = {"X": frames_by_nodes, "Y": frames_by_nodes, "theta": frames_by_nodes}
    return load_npz(path, max_bytes, shapes)


def _nodes(members) -> int:
    S = members.get("S")
    return S.shape[0] if S is not None and len(S.shape) == 1 else -1
