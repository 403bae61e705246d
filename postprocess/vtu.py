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
Frame times in the PVD are seconds. Frames are written by VTK's own XML writer (to memory, then
to the file through :func:`postprocess.io.atomic_write_bytes`, which never follows a link), which
stores field data; meshio and pyvista read them back. Every file a PVD names must be one of its
own frames (``frames/rod_NNNNNN.vtu``): :func:`read_pvd` refuses any other entry (an absolute
path, ``..``), so a crafted ``rod.pvd`` cannot make a reader or a resumed run touch a file
outside the run directory.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from postprocess.io import (
    DamagedFileError,
    atomic_write_bytes,
    atomic_write_text,
    open_nofollow,
    real_directory,
)
from postprocess.metrics import surface_strain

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


class PVDWriter:
    """Writes ``DIR/rod.pvd`` and ``DIR/frames/rod_NNNNNN.vtu``; the PVD is rewritten per frame.

    Args:
        directory: run directory.
        length: L in m; radius: R in m; EI_ref: B of the reference section in N m^2.
        keep_until: resume an existing collection: keep its frames with t <= keep_until (s),
            delete the later ones.
        frame: ``"rotating"`` (``rod.pvd``, points on the reference line, with
            ``displacement``) or ``"lab"`` (``rod_lab.pvd``, points at their lab positions).
    """

    def __init__(
        self,
        directory: Path,
        length: float,
        radius: float,
        EI_ref: float,
        keep_until: float | None = None,
        frame: str = "rotating",
    ):
        self.dir = Path(directory)
        self.frame = frame
        self.stem, self.folder = COLLECTIONS[frame]
        # a link planted as frames/ would make the stale-frame cleanup below delete files
        # elsewhere: the folder must be a real directory
        folder = real_directory(self.dir / self.folder)
        # the writer's modules now, not at the first frame: an import is no place for a
        # second Ctrl-C / SIGTERM to land (VTK's lazy loader turns it into an ImportError)
        import pyvista  # noqa: F401
        from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter  # noqa: F401

        self.L, self.R, self.B = length, radius, EI_ref
        self.entries: list[tuple[float, str]] = []
        pvd = self.dir / f"{self.stem}.pvd"
        if keep_until is not None and os.path.lexists(pvd):
            tol = 1e-12 * max(1.0, abs(keep_until))
            for t, path in read_pvd(pvd, names=(self.folder, self.stem)):
                if t <= keep_until + tol:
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
        import pyvista as pv

        L, R, B = self.L, self.R, self.B
        S = np.asarray(S, float)
        n = S.size
        ref = np.column_stack([R - L + L * S, np.zeros(n), np.zeros(n)])
        cur = np.column_stack([R - L + L * np.asarray(X), L * np.asarray(Y), np.zeros(n)])
        lab = self.frame == "lab"
        if lab and phi is None:
            raise ValueError("the lab-frame collection needs phi")
        turn = (lambda v: rotate_z(phi, v)) if lab else (lambda v: v)
        data = {"theta": np.asarray(theta, float), "arclength": L * S}
        if not lab:
            data["displacement"] = cur - ref
        if kappa is not None:
            k = np.asarray(kappa, float)
            b = np.ones(n) if stiffness is None else np.asarray(stiffness, float)
            k0 = np.zeros(n) if kappa0 is None else np.asarray(kappa0, float)
            data["curvature"] = k / L
            data["bending_moment"] = B / L * b * (k - k0)
            if thickness is not None:  # |kappa - kappa0| h / 2: how far from small strains
                data["surface_strain"] = surface_strain((k - k0) / L, thickness)
        if NX is not None and NY is not None:
            fx, fy = B / L**2 * np.asarray(NX, float), B / L**2 * np.asarray(NY, float)
            th = np.asarray(theta, float)
            force = turn(np.column_stack([fx, fy, np.zeros(n)]))
            data["N_X"], data["N_Y"] = force[:, 0], force[:, 1]
            data["force"] = force
            data["tension"] = fx * np.cos(th) + fy * np.sin(th)
        if width is not None:
            data["width"] = np.full(n, float(width))
        if thickness is not None:
            data["thickness"] = np.broadcast_to(np.asarray(thickness, float), (n,)).copy()
        points = turn(cur) if lab else ref
        cells = np.column_stack([np.full(n - 1, 2), np.arange(n - 1), np.arange(1, n)])
        grid = pv.UnstructuredGrid(
            cells.ravel(), np.full(n - 1, pv.CellType.LINE, np.uint8), points
        )
        for name, v in data.items():
            grid.point_data[name] = v
        fields = {"t": t, "TimeValue": t, "Omega": omega, "dOmega": domega, "phi": phi}
        for name, v in fields.items():
            if v is not None:
                grid.field_data[name] = np.array([float(v)])
        name = f"{self.folder}/{self.stem}_{len(self.entries):06d}.vtu"
        atomic_write_bytes(self.dir / name, _vtu_bytes(grid))
        self.entries.append((float(t), name))
        self._write_pvd()
        return self.dir / name

    def _write_pvd(self) -> None:
        rows = "\n".join(
            f'    <DataSet timestep="{t:.12g}" group="" part="0" file={quoteattr(f)}/>'
            for t, f in self.entries
        )
        atomic_write_text(
            self.dir / f"{self.stem}.pvd",
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n",
        )


def _vtu_bytes(grid) -> bytes:
    """The grid as a binary, zlib-compressed VTU file (what ``pyvista``'s ``save`` writes)."""
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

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
