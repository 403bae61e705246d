"""VTU frames and a PVD collection that ParaView opens as an animation of the centreline.

Points sit on the reference line (the straight parameter line x = R - L + s, y = 0 in the
rotating frame), and the point field ``displacement`` carries them to the deformed centreline,
so ParaView's *Warp By Vector* shows the rod as computed. All fields are SI: m, rad, 1/m, N, N m;
frame times in the PVD are seconds.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from postprocess.io import atomic_write_text


class PVDWriter:
    """Writes ``DIR/rod.pvd`` and ``DIR/frames/rod_NNNNNN.vtu``; the PVD is rewritten per frame.

    Args:
        directory: run directory.
        length: L in m; radius: R in m; EI_ref: B of the reference section in N m^2.
        keep_until: resume an existing collection: keep its frames with t <= keep_until (s),
            delete the later ones.
    """

    def __init__(self, directory: Path, length: float, radius: float, EI_ref: float,
                 keep_until: float | None = None):
        self.dir = Path(directory)
        (self.dir / "frames").mkdir(parents=True, exist_ok=True)
        self.L, self.R, self.B = length, radius, EI_ref
        self.entries: list[tuple[float, str]] = []
        if keep_until is not None and (self.dir / "rod.pvd").exists():
            tol = 1e-12 * max(1.0, abs(keep_until))
            for t, path in read_pvd(self.dir):
                if t <= keep_until + tol:
                    self.entries.append((t, str(path.relative_to(self.dir))))
            self._write_pvd()
        keep = {name for _, name in self.entries}  # (a fresh run removes stale frames)
        for f in (self.dir / "frames").glob("rod_*.vtu"):
            if f"frames/{f.name}" not in keep:
                f.unlink()

    def write(self, t: float, S, X, Y, theta, NX=None, NY=None, kappa=None,
              stiffness=None, kappa0=None) -> Path:
        """Write one frame from dimensionless arrays (see ``fem.problem.RodState``).

        ``stiffness`` = b(S) and ``kappa0`` = L kappa0(S) on the same nodes give the bending
        moment B_ref/L * b (kappa - kappa0); both default to the uniform, straight values.
        """
        L, R, B = self.L, self.R, self.B
        S = np.asarray(S, float)
        n = S.size
        ref = np.column_stack([R - L + L * S, np.zeros(n), np.zeros(n)])
        cur = np.column_stack([R - L + L * np.asarray(X), L * np.asarray(Y), np.zeros(n)])
        data = {"displacement": cur - ref, "theta": np.asarray(theta, float),
                "arclength": L * S}
        if kappa is not None:
            k = np.asarray(kappa, float)
            b = np.ones(n) if stiffness is None else np.asarray(stiffness, float)
            k0 = np.zeros(n) if kappa0 is None else np.asarray(kappa0, float)
            data["curvature"] = k / L
            data["bending_moment"] = B / L * b * (k - k0)
        if NX is not None and NY is not None:
            fx, fy = B / L**2 * np.asarray(NX, float), B / L**2 * np.asarray(NY, float)
            th = np.asarray(theta, float)
            data["N_X"], data["N_Y"] = fx, fy
            data["force"] = np.column_stack([fx, fy, np.zeros(n)])
            data["tension"] = fx * np.cos(th) + fy * np.sin(th)
        cells = [("line", np.column_stack([np.arange(n - 1), np.arange(1, n)]))]
        name = f"frames/rod_{len(self.entries):06d}.vtu"
        meshio.write(self.dir / name, meshio.Mesh(ref, cells, point_data=data),
                     file_format="vtu", binary=True)
        self.entries.append((float(t), name))
        self._write_pvd()
        return self.dir / name

    def _write_pvd(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t:.12g}" group="" part="0" '
                         f"file={quoteattr(f)}/>" for t, f in self.entries)
        atomic_write_text(self.dir / "rod.pvd",
                          '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                          f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")


def read_pvd(path) -> list[tuple[float, Path]]:
    """[(time in s, vtu path)] from a PVD file (or a run directory)."""
    import xml.etree.ElementTree as ET

    path = Path(path)
    if path.is_dir():
        path = path / "rod.pvd"
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), path.parent / d.get("file"))
            for d in root.iter("DataSet")]
