"""A run directory as a viewer needs it: frames in SI, the section, and the loading at each frame.

Reads only result files (numpy, meshio, tomllib): the VTU frames of ``rod.pvd`` when present
(they carry every field), else ``centreline.npz`` (theta, and curvature by differencing theta);
``scene.toml`` for the geometry; ``timeseries.csv`` for Omega, dOmega, phi and Ym. Runs written
before ``phi`` was an output get phi by integrating Omega from the CSV (:func:`integrate_phi`),
and say so in :attr:`RunData.phi_source`. An interrupted run (summary ``complete: false``) gives
the frames it wrote.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FIELDS = {
    "tension": ("tension", "N"),
    "bending_moment": ("bending moment", "N m"),
    "curvature": ("curvature", "1/m"),
    "surface_strain": ("surface strain |κ − κ0| h/2", "1"),
    "theta": ("θ", "rad"),
}
"""Colour fields a viewer offers: name -> (label, SI unit)."""


class RunDataError(ValueError):
    """A run directory cannot give what was asked (one line: what, where, what would help)."""


@dataclass
class RunData:
    """Frames and loading of one run, in SI units and the rotating frame.

    Attributes:
        directory: the run directory.
        name: scene name; solver: solver kind; complete: the summary's ``complete`` flag.
        length, radius, width: L, R, b in m; support: 'cantilever' or 'arch'.
        t: frame times in s (n,).
        xy: centreline positions in m, (n, m, 2), rotating frame, origin on the axis.
        theta: tangent angle in rad (n, m); arclength: s in m from the inner end (m,).
        thickness: h(s) in m (m,).
        fields: colour fields present, name -> (n, m) array in SI.
        omega, domega, phi: Omega [rad/s], dOmega [rad/s^2], phi [rad] at the frames, or None.
        phi_source: where phi came from ('frames', 'timeseries', 'integrated from Omega in
            timeseries.csv') or None.
        series: the time series (t, Omega, Ym, ...) if timeseries.csv exists.
        summary: the run's summary.json ({} if it has none).
    """

    directory: Path
    name: str
    solver: str
    complete: bool
    length: float
    radius: float
    width: float
    support: str
    t: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    arclength: np.ndarray
    thickness: np.ndarray
    fields: dict[str, np.ndarray]
    omega: np.ndarray | None = None
    domega: np.ndarray | None = None
    phi: np.ndarray | None = None
    phi_source: str | None = None
    series: dict[str, np.ndarray] | None = field(default=None, repr=False)
    summary: dict = field(default_factory=dict, repr=False)


def integrate_phi(t, omega, domega=None) -> np.ndarray:
    """phi(t_i) = int_0^t_i Omega from samples, phi(t_0) = 0.

    With dOmega the cubic Hermite rule h (W_a + W_b)/2 + h^2 (dW_a - dW_b)/12 (fourth order,
    exact for the tabulated programs), else the trapezium rule.
    """
    t, w = np.asarray(t, float), np.asarray(omega, float)
    h = np.diff(t)
    inc = 0.5 * h * (w[:-1] + w[1:])
    if domega is not None:
        dw = np.asarray(domega, float)
        inc = inc + h**2 * (dw[:-1] - dw[1:]) / 12.0
    return np.concatenate([[0.0], np.cumsum(inc)])


def thickness_profile(value, s, length: float) -> np.ndarray:
    """h(s) in m from a scene file's ``geometry.thickness`` (number, inner/outer, s/values)."""
    s = np.asarray(s, float)
    if isinstance(value, dict) and {"inner", "outer"} <= set(value):
        return value["inner"] + (value["outer"] - value["inner"]) * s / length
    if isinstance(value, dict) and {"s", "values"} <= set(value):
        return np.interp(s, value["s"], value["values"])
    return np.full(s.shape, float(value))


PARTIAL = ".partial"
"""Suffix of a run's staging directory (``runs.rundir``): an interrupted run waits there."""


def run_directory(directory) -> Path:
    """The run directory a viewer is given, under either of its names.

    ``DIR`` of an interrupted run is ``DIR.partial`` (as ``gyrorod run --resume DIR`` takes
    either name), and ``DIR.partial`` of a run that has since completed is ``DIR``; an
    existing directory is always itself.

    Raises:
        RunDataError: neither name is a directory.
    """
    d = Path(directory)
    if d.is_dir():
        return d
    other = (
        d.with_name(d.name[: -len(PARTIAL)])
        if d.name.endswith(PARTIAL)
        else d.with_name(d.name + PARTIAL)
    )
    if other.is_dir():
        return other
    raise RunDataError(f"RUN_DIR {str(d)!r}: no such directory (nor {str(other)!r})")


def load_run(directory, need_phi: bool = False) -> RunData:
    """Read the run in ``directory`` (or its other name, :func:`run_directory`) for viewing.

    Raises:
        RunDataError: not a run directory, no frames, or (``need_phi``) no way to get phi.
    """
    d = run_directory(directory)
    scene, summary = _read_scene_and_summary(d)
    geo = scene.get("geometry", {})
    L, R, b = (
        float(geo.get("length", 0.04)),
        float(geo.get("radius", 0.35)),
        float(geo.get("width", 0.01)),
    )
    series = None
    if (d / "timeseries.csv").exists():
        from postprocess.io import read_timeseries

        series = read_timeseries(d)
        if series["t"].size == 0:
            series = None
    t, xy, theta, s, fields, h, loads = _frames_of(d, L, R)
    if h is None:
        h = thickness_profile(geo.get("thickness", 0.00185), s, L)
    run = RunData(
        directory=d,
        name=summary.get("scene", d.name),
        solver=summary.get("solver", "?"),
        complete=bool(summary.get("complete", False)),
        length=L,
        radius=R,
        width=b,
        support=scene.get("support", {}).get("kind", "cantilever"),
        t=t,
        xy=xy,
        theta=theta,
        arclength=s,
        thickness=h,
        fields=fields,
        series=series,
        summary=summary,
    )
    _attach_loading(run, loads)
    if need_phi and run.phi is None:
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: the lab frame needs the arm angle phi, and this "
            "run has neither phi in its frames nor a timeseries.csv to integrate "
            "Omega from"
        )
    return run


def _read_scene_and_summary(d: Path) -> tuple[dict, dict]:
    """The run's scene.toml tables and its summary ({} if unreadable), or a RunDataError."""
    if not d.is_dir():
        raise RunDataError(f"RUN_DIR {str(d)!r}: no such directory")
    if not (d / "scene.toml").exists():
        hint = " (it has summary.json but no scene.toml)" if (d / "summary.json").exists() else ""
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: not a gyrorod run directory (no scene.toml"
            f"{hint}); give the directory `gyrorod run --out` wrote"
        )
    try:
        scene = tomllib.loads((d / "scene.toml").read_text())
    except tomllib.TOMLDecodeError as exc:
        raise RunDataError(f"RUN_DIR {str(d)!r}: scene.toml is malformed ({exc})") from None
    summary = {}
    if (d / "summary.json").exists():
        try:
            summary = json.loads((d / "summary.json").read_text())
        except json.JSONDecodeError:
            summary = {}
    return scene, summary


def _frames_of(d: Path, L: float, R: float):
    """The run's frames (:func:`_read_frames`), or a RunDataError saying why there are none."""
    try:
        frames = _read_frames(d, L, R)
    except (OSError, ValueError, KeyError, EOFError) as exc:  # (PVDError, DamagedFileError, ...)
        raise RunDataError(f"RUN_DIR {str(d)!r}: its frames cannot be read ({exc})") from None
    if frames is None:
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: no frames to render: neither rod.pvd with "
            "frames nor centreline.npz (the run wrote neither 'vtu' nor "
            "'centreline', or stopped before its first frame)"
        )
    return frames


def _read_frames(d: Path, L: float, R: float):
    """(t, xy, theta, s, fields, thickness or None, loads or None) from VTU or NPZ, or None."""
    if (d / "rod.pvd").exists():
        import meshio

        from postprocess.vtu import read_pvd

        entries = [(t, p) for t, p in read_pvd(d) if p.exists()]
        if entries:
            meshes = [meshio.read(p) for _, p in entries]
            pd0 = meshes[0].point_data
            xy = np.stack([(m.points + m.point_data["displacement"])[:, :2] for m in meshes])
            names = [f for f in FIELDS if f in pd0]
            fields = {f: np.stack([m.point_data[f] for m in meshes]) for f in names}
            h = np.asarray(pd0["thickness"], float) if "thickness" in pd0 else None
            keys = ("Omega", "dOmega", "phi")
            loads = None
            if all(k in m.field_data for m in meshes for k in keys):
                loads = {k: np.array([float(m.field_data[k][0]) for m in meshes]) for k in keys}
            return (
                np.array([t for t, _ in entries]),
                xy,
                fields["theta"],
                np.asarray(pd0["arclength"], float),
                fields,
                h,
                loads,
            )
    if (d / "centreline.npz").exists():
        from postprocess.io import read_centreline

        c = read_centreline(d)
        if c["t"].size == 0:
            return None
        s = L * np.asarray(c["S"], float)
        xy = np.stack([R - L + L * c["X"], L * c["Y"]], axis=-1)
        theta = np.asarray(c["theta"], float)
        # the centreline file has no curvature; theta' by second-order differences
        fields = {"theta": theta, "curvature": np.gradient(theta, s, axis=1)}
        return np.asarray(c["t"], float), xy, theta, s, fields, None, None
    return None


def _attach_loading(run: RunData, loads: dict | None) -> None:
    """Omega, dOmega, phi at the frames: from the frames, else from the time series."""
    if loads is not None:
        run.omega, run.domega, run.phi = loads["Omega"], loads["dOmega"], loads["phi"]
        run.phi_source = "frames"
        return
    ts = run.series
    if ts is None:
        return
    run.omega = np.interp(run.t, ts["t"], ts["Omega"])
    run.domega = np.interp(run.t, ts["t"], ts["dOmega"])
    if "phi" in ts:
        run.phi, run.phi_source = np.interp(run.t, ts["t"], ts["phi"]), "timeseries"
    else:  # a run from before the column: integrate the CSV's Omega (4th order with dOmega)
        phi = integrate_phi(ts["t"], ts["Omega"], ts["dOmega"])
        run.phi = np.interp(run.t, ts["t"], phi)
        run.phi_source = "integrated from Omega in timeseries.csv"
