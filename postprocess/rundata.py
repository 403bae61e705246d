"""A run directory as a viewer needs it: frames in SI, the section, and the loading at each frame.

Reads only result files (numpy, meshio, tomllib): the VTU frames of ``rod.pvd`` when present
(they carry every field), else ``centreline.npz`` (theta, and curvature by differencing theta);
``scene.toml`` for the geometry; ``timeseries.csv`` for Omega, dOmega, phi and Ym. Runs written
before ``phi`` was an output get phi by integrating Omega from the CSV (:func:`integrate_phi`),
and say so in :attr:`RunData.phi_source`. An interrupted run (summary ``complete: false``) gives
the frames it wrote.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from postprocess.io import centreline_bound, read_centreline, read_timeseries
from postprocess.safe_io import (
    ParseError,
    finite_float,
    loads_json,
    loads_toml,
    read_regular_file,
    real_directory,
)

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
    L, R, b = _geometry(d, scene)
    series = _read_series(d)
    t, xy, theta, s, fields, h, loads = _frames_of(d, L, R, _centreline_bound(scene, summary))
    if h is None:
        geo = scene.get("geometry", {})
        h = thickness_profile(geo.get("thickness", 0.00185), s, L)
    run = RunData(
        directory=d,
        name=summary.get("scene", d.name),
        solver=summary.get("solver", "?"),
        complete=bool(summary.get("complete", False)),
        length=L,
        radius=R,
        width=b,
        support=str((scene.get("support") or {}).get("kind", "cantilever")),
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


MAX_SCENE_BYTES = 16 * 2**20
"""A run's scene.toml holds at most a sampled program (~6 MB); summary.json a few kB."""


def _read_text(d: Path, name: str) -> str | None:
    """A run file's UTF-8 text (None if missing), or a RunDataError naming it.

    Opened without following a link or blocking on a FIFO, and at most
    :data:`MAX_SCENE_BYTES`.
    """
    where = f"RUN_DIR {str(d)!r}: its {name}"
    if not os.path.lexists(d / name):
        return None
    try:
        data = read_regular_file(d / name, MAX_SCENE_BYTES, follow=False)
    except OSError as exc:
        raise RunDataError(f"{where} cannot be read ({exc.strerror or exc})") from None
    if data is None:
        raise RunDataError(f"{where} is larger than {MAX_SCENE_BYTES // 2**20} MB (damaged?)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RunDataError(
            f"{where} is not UTF-8 text (byte {exc.start}; damaged or not gyrorod's)"
        ) from None


def _read_scene_and_summary(d: Path) -> tuple[dict, dict]:
    """The run's scene.toml tables and its summary ({} if it has none), or a RunDataError."""
    if not d.is_dir():
        raise RunDataError(f"RUN_DIR {str(d)!r}: no such directory")
    text = _read_text(d, "scene.toml")
    if text is None:
        hint = " (it has summary.json but no scene.toml)" if (d / "summary.json").exists() else ""
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: not a gyrorod run directory (no scene.toml"
            f"{hint}); give the directory `gyrorod run --out` wrote"
        )
    try:
        scene = loads_toml(text, f"RUN_DIR {str(d)!r}: its scene.toml")
        summary_text = _read_text(d, "summary.json")
        summary = {} if summary_text is None else loads_json(summary_text, "summary.json")
    except ParseError as exc:
        raise RunDataError(f"RUN_DIR {str(d)!r}: {exc}") from None
    if not isinstance(summary, dict):
        raise RunDataError(f"RUN_DIR {str(d)!r}: its summary.json is not a gyrorod summary")
    return scene, summary


def _geometry(d: Path, scene: dict) -> tuple[float, float, float]:
    """(L, R, b) in m from scene.toml (positive finite numbers), or a RunDataError."""
    geo = scene.get("geometry", {})
    geo = geo if isinstance(geo, dict) else {}
    out = []
    for key, default in (("length", 0.04), ("radius", 0.35), ("width", 0.01)):
        v = finite_float(geo.get(key, default))
        if v is None or v <= 0:
            raise RunDataError(
                f"RUN_DIR {str(d)!r}: its scene.toml has geometry.{key} = "
                f"{str(geo.get(key))[:40]!r}, not a positive number (damaged?)"
            )
        out.append(v)
    return out[0], out[1], out[2]


def _centreline_bound(scene: dict, summary: dict) -> float:
    """The most bytes the run's centreline.npz can hold: its nodes, at most MAX_FRAMES frames."""
    disc = scene.get("discretization", {})
    n = disc.get("elements") if isinstance(disc, dict) else None
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10**6:
        n = 10**4  # (a run of the FE's most elements a memory limit allows)
    nodes = n + 1 if summary.get("solver") == "mol" else 2 * n + 1
    return centreline_bound(nodes)


def _why(exc: BaseException) -> str:
    """An exception's message on one line, cut to 200 characters."""
    return " ".join(str(exc).split())[:200]


def _read_series(d: Path) -> dict | None:
    """timeseries.csv's columns (None if missing or empty), or a RunDataError."""
    if not os.path.lexists(d / "timeseries.csv"):
        return None
    try:
        series = read_timeseries(d)
        if series["t"].size == 0:
            return None
        for c in ("t", "Omega", "dOmega"):
            if not np.all(np.isfinite(series[c])):
                raise ValueError(f"column {c} is not finite everywhere")
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: its timeseries.csv cannot be read "
            f"({type(exc).__name__}: {_why(exc)}; damaged?)"
        ) from None
    return series


def _frames_of(d: Path, L: float, R: float, max_bytes: float):
    """The run's frames (:func:`_read_frames`), or a RunDataError saying why there are none."""
    try:
        frames = _read_frames(d, L, R, max_bytes)
    except RunDataError:
        raise
    except (OSError, ValueError, KeyError, EOFError, IndexError, TypeError, SyntaxError) as exc:
        # (PVDError, DamagedFileError, meshio's ReadError, an XML ParseError, ...)
        raise RunDataError(f"RUN_DIR {str(d)!r}: its frames cannot be read ({_why(exc)})") from None
    except Exception as exc:  # noqa: BLE001 - meshio.ReadError and zlib.error are bare
        if type(exc).__module__.split(".")[0] not in ("meshio", "zlib"):
            raise
        raise RunDataError(f"RUN_DIR {str(d)!r}: its frames cannot be read ({_why(exc)})") from None
    if frames is None:
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: no frames to render: neither rod.pvd with "
            "frames nor centreline.npz (the run wrote neither 'vtu' nor "
            "'centreline', or stopped before its first frame)"
        )
    return frames


def _read_vtu_frames(d: Path):
    """The VTU frames rod.pvd lists: [(t, meshio mesh)], every one present and not a link."""
    import meshio

    from postprocess.vtu import read_pvd

    entries = read_pvd(d)
    missing = [p for _, p in entries if not os.path.lexists(p)]
    if missing:
        raise RunDataError(
            f"RUN_DIR {str(d)!r}: rod.pvd lists {missing[0].relative_to(d)} (and "
            f"{len(missing) - 1} more) but it is missing; the run's frames were removed or "
            "moved: run it again (or render its centreline.npz: remove rod.pvd)"
        )
    for folder in {p.parent for _, p in entries}:
        try:
            real_directory(folder, create=False)
        except OSError as exc:
            raise RunDataError(
                f"RUN_DIR {str(d)!r}: its {folder.relative_to(d)} {exc.strerror or exc}"
            ) from None
    out = []
    for t, p in entries:
        st = os.lstat(p)
        if not stat.S_ISREG(st.st_mode):  # (meshio opens by name: checked first)
            what = "is a symbolic link" if stat.S_ISLNK(st.st_mode) else "is not a regular file"
            raise RunDataError(
                f"RUN_DIR {str(d)!r}: its frame {p.relative_to(d)} {what} (refused: run files "
                "are never read through links)"
            )
        out.append((t, meshio.read(p, file_format="vtu")))
    return out


def _read_frames(d: Path, L: float, R: float, max_bytes: float):
    """(t, xy, theta, s, fields, thickness or None, loads or None) from VTU or NPZ, or None."""
    if os.path.lexists(d / "rod.pvd"):
        entries = _read_vtu_frames(d)
        if entries:
            meshes = [m for _, m in entries]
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
    if os.path.lexists(d / "centreline.npz"):
        c = read_centreline(d, max_bytes)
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
