"""VTU frames and a PVD collection that ParaView opens as an animation of the centreline.

In ``rod.pvd`` (``frames/rod_NNNNNN.vtu``) the points sit on the reference line (the straight
parameter line x = R - L + s, y = 0 in the rotating frame), and the point field ``displacement``
carries them to the deformed centreline, so ParaView's *Warp By Vector* shows the rod as
computed. With ``vtu_lab`` among the outputs a second collection, ``rod_lab.pvd``
(``frames_lab/``), has the points at their lab-frame positions, the arm turned by phi(t) about the
rotation axis (the z-axis through the origin), and vectors in lab axes; it needs no warp.

Point data (SI: m, rad, 1/m, N, N m): ``displacement`` (rotating collection only), ``theta``
(tangent angle to the arm, in both collections), ``curvature``, ``N_X``, ``N_Y``, ``force``,
``tension``, ``bending_moment``, ``surface_strain`` (|kappa - kappa0| h / 2, dimensionless),
``arclength``, and the section ``width`` b and ``thickness`` h(s), for ParaView's Tube/Ribbon
filters. Field data: ``t`` [s], ``Omega`` [rad/s], ``dOmega``
[rad/s^2], ``phi`` [rad] and ``TimeValue`` (= t, the name ParaView reads a frame's time from).
Frame times in the PVD are seconds. Frames are VTK XML files with binary arrays (base64,
uncompressed, UInt64 block headers), written by :func:`vtu_bytes` (a few lines of XML and the
arrays' bytes; ``engine="vtk"`` writes the same content through VTK's XML writer,
zlib-compressed, as gyrorod did before) and put on disk through
:func:`postprocess.io.atomic_write_bytes`, which never follows a link; ParaView, pyvista and
meshio read them. The writes may run on a :class:`postprocess.background.WriterThread`, and the
PVD, rewritten whole, at a wall-time cadence: it then lists the frames up to its last rewrite
(:meth:`PVDWriter.flush`, which :meth:`PVDWriter.close` and a caller about to checkpoint call),
each of them a complete file. Every file a PVD names must be one of its
own frames (``frames/rod_NNNNNN.vtu``): :func:`read_pvd` refuses any other entry (an absolute
path, ``..``), so a crafted ``rod.pvd`` cannot make a reader or a resumed run touch a file
outside the run directory.
"""

from __future__ import annotations

import os
import re
import stat
from base64 import b64encode
from pathlib import Path

import numpy as np

from postprocess.background import Cadence, Inline
from postprocess.io import atomic_write_bytes, atomic_write_text
from postprocess.metrics import surface_strain
from postprocess.safe_io import DamagedFileError, open_nofollow, real_directory


def quoteattr(text: str) -> str:
    """``text`` as a double-quoted XML attribute value (as ``xml.sax.saxutils.quoteattr``).

    Here rather than imported: ``xml.sax.saxutils`` imports ``urllib.request`` (and with it
    http, email, ssl), ~0.1 s of every command's start-up.
    """
    for a, b in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;")):
        text = text.replace(a, b)
    return '"' + text.replace("\n", "&#10;").replace("\r", "&#13;").replace("\t", "&#9;") + '"'


COLLECTIONS = {"rotating": ("rod", "frames"), "lab": ("rod_lab", "frames_lab")}
"""frame -> (PVD stem, folder of its VTU files)."""


class PVDError(DamagedFileError):
    """A PVD file that cannot be read, or that names a file outside its run directory."""


def _frame_name(folder: str, stem: str) -> re.Pattern:
    return re.compile(rf"{re.escape(folder)}/{re.escape(stem)}_\d{{6}}\.vtu")


def rotate_z(phi: float, xyz) -> np.ndarray:
    """Points or vectors (n x 3) turned by phi [rad] about the z-axis (counter-clockwise)."""
    c, s = np.cos(phi), np.sin(phi)
    v = np.asarray(xyz, dtype=float)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]])


def _is_frame_file(path: Path) -> bool:
    """A frame file as the writer left it: a regular, non-empty file (not a link)."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and st.st_size > 0


class PVDWriter:
    """Writes ``DIR/frames/rod_NNNNNN.vtu`` and ``DIR/rod.pvd``, the collection that lists them.

    Args:
        directory: run directory.
        length: L in m; radius: R in m; EI_ref: B of the reference section in N m^2.
        keep_until: resume an existing collection: keep its frames with t <= keep_until (s),
            delete the later ones.
        frame: ``"rotating"`` (``rod.pvd``, points on the reference line, with
            ``displacement``) or ``"lab"`` (``rod_lab.pvd``, points at their lab positions).
        background: where the files are written: a :class:`postprocess.background.WriterThread`
            (shared with other writers; its owner closes it) or, by default, at once.
        collection_every: rewrite the PVD at most every this many seconds of wall time (and at
            :meth:`flush` / :meth:`close`); 0 (default): after every frame.
        engine: ``"lean"`` (:func:`vtu_bytes`, default) or ``"vtk"`` (VTK's XML writer).
    """

    def __init__(
        self,
        directory: Path,
        length: float,
        radius: float,
        EI_ref: float,
        keep_until: float | None = None,
        frame: str = "rotating",
        background: Inline | None = None,
        collection_every: float = 0.0,
        engine: str = "lean",
    ):
        if engine not in ENGINES:
            raise ValueError(f"engine: {engine!r} is not one of {', '.join(ENGINES)}")
        self.dir = Path(directory)
        self.frame = frame
        self.stem, self.folder = COLLECTIONS[frame]
        # a link planted as frames/ would make the stale-frame cleanup below delete files
        # elsewhere: the folder must be a real directory
        folder = real_directory(self.dir / self.folder)
        if engine == "vtk":
            # the writer's modules now, not at the first frame: an import is no place for a
            # second Ctrl-C / SIGTERM to land (VTK's lazy loader turns it into an ImportError)
            import pyvista  # noqa: F401
            from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter  # noqa: F401
        self.engine = engine
        self.background = background if background is not None else Inline()
        self._cadence = Cadence(collection_every)
        self._listed = 0  # entries the PVD on disk (or queued for it) lists
        self.L, self.R, self.B = length, radius, EI_ref
        self.entries: list[tuple[float, str]] = []
        pvd = self.dir / f"{self.stem}.pvd"
        if keep_until is not None and os.path.lexists(pvd):
            tol = 1e-12 * max(1.0, abs(keep_until))
            for t, path in read_pvd(pvd, names=(self.folder, self.stem)):
                if t <= keep_until + tol:
                    if not _is_frame_file(path):  # (the collection would list a hole)
                        raise DamagedFileError(
                            f"{pvd.name} lists {self.folder}/{path.name}, which is missing "
                            "or not a regular file"
                        )
                    self.entries.append((t, f"{self.folder}/{path.name}"))
            self._write_pvd()
        keep = {name for _, name in self.entries}  # (a fresh run removes stale frames)
        pattern = _frame_name(self.folder, self.stem)
        with os.scandir(folder) as it:
            for f in it:  # unlink removes a link itself, never its target
                if (
                    pattern.fullmatch(f"{self.folder}/{f.name}")
                    and f"{self.folder}/{f.name}" not in keep
                ):
                    os.unlink(f.path)

    def write(
        self,
        t: float,
        S,
        X,
        Y,
        theta,
        NX=None,
        NY=None,
        kappa=None,
        stiffness=None,
        kappa0=None,
        width: float | None = None,
        thickness=None,
        omega: float | None = None,
        domega: float | None = None,
        phi: float | None = None,
    ) -> Path:
        """Write one frame from dimensionless arrays (see ``fem.problem.RodState``).

        ``stiffness`` = b(S) and ``kappa0`` = L kappa0(S) on the same nodes give the bending
        moment B_ref/L * b (kappa - kappa0); both default to the uniform, straight values.
        ``width`` [m] and ``thickness`` [m, per node] are the section, ``omega``, ``domega`` and
        ``phi`` the loading at t (SI); each is written when given. The lab frame needs ``phi``.
        """
        L, R, B = self.L, self.R, self.B
        S = np.asarray(S, float)
        n = S.size
        ref = np.column_stack([R - L + L * S, np.zeros(n), np.zeros(n)])
        cur = np.column_stack([R - L + L * np.asarray(X), L * np.asarray(Y), np.zeros(n)])
        lab = self.frame == "lab"
        if lab and phi is None:
            raise ValueError("the lab-frame collection needs phi")
        turn = (lambda v: rotate_z(phi, v)) if lab else (lambda v: v)
        data = {"theta": np.array(theta, float), "arclength": L * S}
        if not lab:
            data["displacement"] = cur - ref
        if kappa is not None:
            data.update(self._bending(kappa, stiffness, kappa0, thickness, n))
        if NX is not None and NY is not None:
            fx, fy = B / L**2 * np.asarray(NX, float), B / L**2 * np.asarray(NY, float)
            th = np.asarray(theta, float)
            force = turn(np.column_stack([fx, fy, np.zeros(n)]))
            data["N_X"], data["N_Y"] = force[:, 0].copy(), force[:, 1].copy()
            data["force"] = force
            data["tension"] = fx * np.cos(th) + fy * np.sin(th)
        if width is not None:
            data["width"] = np.full(n, float(width))
        if thickness is not None:
            data["thickness"] = np.broadcast_to(np.asarray(thickness, float), (n,)).copy()
        points = turn(cur) if lab else ref
        fields = {"t": t, "TimeValue": t, "Omega": omega, "dOmega": domega, "phi": phi}
        fields = {k: float(v) for k, v in fields.items() if v is not None}
        name = f"{self.folder}/{self.stem}_{len(self.entries):06d}.vtu"
        # (every array above is a new one: the thread may serialize them later)
        self.background.submit(self._write_frame, self.dir / name, points, data, fields)
        self.entries.append((float(t), name))
        if self._cadence.due():
            self._submit_pvd()
        return self.dir / name

    def _bending(self, kappa, stiffness, kappa0, thickness, n: int) -> dict:
        """Curvature [1/m], bending moment [N m] and (given h) surface strain at the nodes."""
        L = self.L
        k = np.asarray(kappa, float)
        b = np.ones(n) if stiffness is None else np.asarray(stiffness, float)
        k0 = np.zeros(n) if kappa0 is None else np.asarray(kappa0, float)
        out = {"curvature": k / L, "bending_moment": self.B / L * b * (k - k0)}
        if thickness is not None:  # |kappa - kappa0| h / 2: how far from small strains
            out["surface_strain"] = surface_strain((k - k0) / L, thickness)
        return out

    def _write_frame(self, path: Path, points, data: dict, fields: dict) -> None:
        encode = vtu_bytes if self.engine == "lean" else vtk_vtu_bytes
        atomic_write_bytes(path, encode(points, data, fields))

    def _submit_pvd(self) -> None:
        """Queue the PVD as it stands (after the frames it lists, which are queued first)."""
        self.background.submit(self._write_pvd_text, self._pvd_text())
        self._listed = len(self.entries)
        self._cadence.done()

    def flush(self) -> None:
        """Every frame written and listed in the PVD (call before a checkpoint is taken)."""
        if self._listed != len(self.entries):
            self._submit_pvd()
        self.background.flush()

    def close(self) -> None:
        """Flush (the writer thread, if any, is its owner's to close)."""
        self.flush()

    def _pvd_text(self) -> str:
        rows = "\n".join(
            f'    <DataSet timestep="{t:.12g}" group="" part="0" file={quoteattr(f)}/>'
            for t, f in self.entries
        )
        return (
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n"
        )

    def _write_pvd_text(self, text: str) -> None:
        atomic_write_text(self.dir / f"{self.stem}.pvd", text)

    def _write_pvd(self) -> None:
        self._write_pvd_text(self._pvd_text())
        self._listed = len(self.entries)


ENGINES = ("lean", "vtk")
"""How frames are encoded: :func:`vtu_bytes` or VTK's XML writer (:func:`vtk_vtu_bytes`)."""

_VTK_LINE = 3


def _line_cells(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(connectivity, offsets, types) of the n - 1 line cells joining consecutive points."""
    conn = np.repeat(np.arange(n, dtype=np.int64), 2)[1:-1]
    offsets = 2 * np.arange(1, n, dtype=np.int64)
    return conn, offsets, np.full(n - 1, _VTK_LINE, np.uint8)


_VTK_TYPES = {"<f8": "Float64", "<i8": "Int64", "|u1": "UInt8"}


def vtu_bytes(points, point_data: dict, field_data: dict, scalars: str | None = "theta") -> bytes:
    """A VTU file of a polyline (points joined in order by line cells), its arrays binary.

    VTK's binary XML layout, uncompressed: ``header_type="UInt64"``, each array's text the
    base64 of its byte count (a little-endian UInt64) followed by the base64 of its bytes, as
    VTK's XML writer encodes them. The file is plain XML.

    Args:
        points: (n, 3) coordinates.
        point_data: {name: (n,) or (n, 3) array}, in the order the file lists them.
        field_data: {name: float}, one-tuple Float64 arrays (e.g. ``TimeValue``).
        scalars: the point array ParaView colours by at first (``<PointData Scalars=...>``).
    """
    points = np.asarray(points, dtype="<f8")
    n = points.shape[0]

    def array(name: str, a, dtype: str, extra: str = "") -> str:
        a = np.ascontiguousarray(a, dtype=dtype)
        body = a.tobytes()
        size = np.array([len(body)], "<u8").tobytes()
        comps = f' NumberOfComponents="{a.shape[1]}"' if a.ndim == 2 else ""
        return (
            f'<DataArray type="{_VTK_TYPES[dtype]}" Name={quoteattr(name)}{comps}{extra} '
            f'format="binary">{b64encode(size).decode()}{b64encode(body).decode()}</DataArray>'
        )

    conn, offsets, types = _line_cells(n)
    one = ' NumberOfTuples="1"'
    fd = "".join(f"\n      {array(k, [v], '<f8', one)}" for k, v in field_data.items())
    pd = "".join(f"\n        {array(k, v, '<f8')}" for k, v in point_data.items())
    active = f" Scalars={quoteattr(scalars)}" if scalars in point_data else ""
    return (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n  <UnstructuredGrid>\n'
        f"    <FieldData>{fd}\n    </FieldData>\n"
        f'    <Piece NumberOfPoints="{n}" NumberOfCells="{n - 1}">\n'
        f"      <PointData{active}>{pd}\n      </PointData>\n"
        "      <CellData>\n      </CellData>\n"
        f"      <Points>\n        {array('Points', points, '<f8')}\n      </Points>\n"
        "      <Cells>\n"
        f"        {array('connectivity', conn, '<i8')}\n"
        f"        {array('offsets', offsets, '<i8')}\n"
        f"        {array('types', types, '|u1')}\n"
        "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n"
    ).encode()


def vtk_vtu_bytes(points, point_data: dict, field_data: dict) -> bytes:
    """The same frame through VTK's XML writer: inline binary, zlib-compressed.

    (pyvista's ``save`` writes this; gyrorod's frames up to the lean writer.)
    """
    import pyvista as pv
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

    points = np.asarray(points, float)
    n = points.shape[0]
    cells = np.column_stack([np.full(n - 1, 2), np.arange(n - 1), np.arange(1, n)])
    grid = pv.UnstructuredGrid(cells.ravel(), np.full(n - 1, pv.CellType.LINE, np.uint8), points)
    for name, v in point_data.items():
        grid.point_data[name] = v
    for name, v in field_data.items():
        grid.field_data[name] = np.array([float(v)])
    w = vtkXMLUnstructuredGridWriter()
    w.SetInputData(grid)
    w.SetDataModeToBinary()
    w.SetCompressorTypeToZLib()
    w.SetWriteToOutputString(True)
    if not w.Write():
        raise OSError("VTK's XML writer failed to write a frame")
    return w.GetOutputString().encode("latin-1")


def read_pvd(path, names: tuple[str, str] | None = None) -> list[tuple[float, Path]]:
    """[(time in s, vtu path)] from a PVD file (or a run directory: its rod.pvd).

    Every entry must name a frame of the run directory: ``<folder>/<stem>_NNNNNN.vtu`` of one of
    :data:`COLLECTIONS` (or of ``names`` = (folder, stem)), with a finite time.

    Raises:
        PVDError: the file is not a readable PVD, or an entry names anything else (an absolute
            path, ``..``, another file), or a time is not a finite number.
    """
    import xml.etree.ElementTree as ET

    path = Path(path)
    if path.is_dir():
        path = path / "rod.pvd"
    allowed = (
        [_frame_name(*names)]
        if names is not None
        else [_frame_name(folder, stem) for stem, folder in COLLECTIONS.values()]
    )
    try:
        with open_nofollow(path, "rb") as f:
            root = ET.fromstring(f.read(16 * 2**20 + 1))
    except (ET.ParseError, UnicodeError) as exc:
        raise PVDError(f"{path}: not a readable PVD file ({exc})") from None
    out = []
    for d in root.iter("DataSet"):
        name, ts = d.get("file"), d.get("timestep")
        if name is None or not any(p.fullmatch(name) for p in allowed):
            raise PVDError(
                f"{path}: entry file={name!r} is not a frame of this run directory "
                "(expected frames/rod_NNNNNN.vtu); refused"
            )
        try:
            t = float(ts)
        except (TypeError, ValueError):
            t = float("nan")
        if not np.isfinite(t):
            raise PVDError(f"{path}: entry {name!r} has timestep={ts!r}, not a finite number")
        out.append((t, path.parent / name))
    return out
