"""Animations (MP4, GIF) and PNG snapshots of a run, rendered off-screen with pyvista.

``gyrorod render RUN_DIR`` and :func:`render_run` draw the rod as what it is: a strip of width b
(out of the plane) and thickness h(s) (in the plane), so a tapered rod tapers, coloured by a
field (tension, bending moment, curvature or theta, SI units on a labelled scalar bar), with
the clamp(s). Two views:

- ``rotating``: the camera on the arm, as the paper's camera (x radial to the right, y up);
- ``lab``: the arm and the rod turned by phi(t) about the rotation axis (the origin), with the
  axis and the arm drawn, and an inset magnifying the rod.

Every frame carries a stamp (t, Omega, dOmega/dt, and phi in the lab view); a scale bar in mm
replaces axis labels (the rod sits at x ~ R, where default labels all read the same); a side
panel can draw Ym(t) or Ym(Omega) up to the current time with the onset or the snap marked;
``trail`` draws the path of the free end (cantilever) or the midpoint (arch) from the dense
time series: the whole history in the rotating view, the last turn in the lab view. Captions
shrink (then wrap) to fit any window size. The camera is a parallel projection, so lengths in
the image are to scale: :class:`ViewMapping` gives the pixel of a world point.

Files are written under a temporary name and renamed when complete, so an interrupted render
leaves nothing under the requested name; an existing file is kept unless ``overwrite``. Reads
result files only (``postprocess.rundata``: ``DIR`` or ``DIR.partial``); never imports DOLFINx.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from postprocess import manifest
from postprocess.render_scene import RodScene
from postprocess.render_stop import FrameStop, frame_stop
from postprocess.render_view import ViewMapping, strip_points  # noqa: F401 (the public API)
from postprocess.rundata import FIELDS, RunData, RunDataError, load_run, run_directory
from postprocess.safe_io import real_directory

FRAMES = ("rotating", "lab")
PANELS = ("t", "Omega")
MOVIE_SUFFIXES = (".mp4", ".gif")
DEFAULT_SIZE = (960, 540)
DEFAULT_FPS = 25.0


class RenderError(RunDataError):
    """Bad render options or a run that cannot give the picture asked for (one line)."""


@dataclass(frozen=True)
class RenderOptions:
    """What :func:`render_run` is asked to draw and write (its keyword arguments)."""

    field: str = "tension"
    frame: str = "rotating"
    fps: float = DEFAULT_FPS
    every: int = 1
    size: tuple[int, int] = DEFAULT_SIZE
    trail: bool = False
    panel: str | None = None
    tilt: float = 0.0  # degrees
    snapshots: tuple = ("end",)
    movie: bool = True
    overwrite: bool = False
    stamp: bool = True
    scale_bar: bool = True
    inset: bool = True
    quiet: bool = True


@dataclass
class RenderResult:
    """What :func:`render_run` wrote and measured.

    ``mapping`` is the pixel mapping of the main view; ``inset`` (lab frame) one per run frame
    for the magnified view, whose camera follows the clamp. ``captions``: each caption's box
    (left, top, right, bottom) in image pixels, as drawn on the last frame rendered.
    ``movie_seconds`` / ``simulated_seconds``: the movie's length and the span of run time it
    shows.
    """

    movie: Path | None
    snapshots: list[Path]
    frames: int
    wall_time: float
    mapping: ViewMapping
    inset: list[ViewMapping] | None
    run: RunData = field(repr=False)
    movie_seconds: float = 0.0
    simulated_seconds: float = 0.0
    captions: list[tuple[float, float, float, float]] = field(default_factory=list)

    @property
    def seconds_per_frame(self) -> float:
        """Wall time per rendered frame in s (set-up included)."""
        return self.wall_time / max(self.frames, 1)

    def speed(self) -> str:
        """The movie's speed in words: simulated seconds per movie second."""
        return speed_text(self.movie_seconds, self.simulated_seconds)


def speed_text(movie_seconds: float, simulated_seconds: float) -> str:
    """E.g. '6.84 s of movie for 3.4 s simulated: 0.5x real time (slow motion)'."""
    if movie_seconds <= 0:
        return ""
    ratio = simulated_seconds / movie_seconds
    how = "slow motion" if ratio < 0.95 else "fast motion" if ratio > 1.05 else "about real time"
    return (
        f"{movie_seconds:.3g} s of movie for {simulated_seconds:.3g} s simulated: "
        f"{ratio:.2g}x real time ({how})"
    )


def _check_choices(field_, frame, panel) -> None:
    if field_ not in FIELDS:
        allowed = ", ".join(repr(f) for f in FIELDS)
        raise RenderError(f"--field: {field_!r} is not allowed; allowed one of {allowed}")
    if frame not in FRAMES:
        raise RenderError(f"--frame: {frame!r} is not allowed; allowed one of 'rotating', 'lab'")
    if panel is not None and panel not in PANELS:
        raise RenderError(f"--panel: {panel!r} is not allowed; allowed one of 't', 'Omega'")


def _number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def _check_numbers(fps, every, size, tilt) -> None:
    if not (_number(fps) and math.isfinite(fps) and 0 < fps <= 120):
        raise RenderError(f"--fps: {fps!r} is out of range; allowed (0, 120]")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise RenderError(f"--every: {every!r} is out of range; allowed an integer >= 1")
    w, h = size
    if not all(isinstance(v, int) and 64 <= v <= 4096 for v in (w, h)):
        raise RenderError(f"--size: {w}x{h} is out of range; allowed 64 to 4096 pixels each")
    if not (_number(tilt) and 0.0 <= tilt <= 80.0):
        raise RenderError(f"--tilt: {tilt!r} is out of range; allowed [0, 80] degrees")


def _check_snapshots(snapshots) -> list:
    """The snapshot times as 'end' or floats [s] (their range is checked against the run)."""
    if list(snapshots or ()) == ["none"]:
        return []
    snaps = []
    for s in snapshots or ():
        if s == "end":
            snaps.append(s)
            continue
        try:
            v = float(s)
        except (TypeError, ValueError):
            raise RenderError(f"--snapshot: {s!r} is not a time in s, 'end' or 'none'") from None
        if not (math.isfinite(v) and v >= 0):
            raise RenderError(f"--snapshot: {s!r} is out of range; allowed [0, inf) s or 'end'")
        snaps.append(v)
    return snaps


def check_options(
    run_dir, out=None, options: RenderOptions | None = None, **kw
) -> tuple[Path, Path | None, list]:
    """Validate render options before any work (one clear error each).

    ``options`` or the keyword arguments of :class:`RenderOptions`.

    Returns:
        (the run directory under the name that exists, the movie path or None, the snapshot
        times: 'end' or floats in s).
    """
    o = options or RenderOptions(**kw)
    _check_choices(o.field, o.frame, o.panel)
    _check_numbers(o.fps, o.every, o.size, o.tilt)
    snaps = _check_snapshots(o.snapshots)
    if not o.movie and not snaps:
        raise RenderError("--no-movie with --snapshot none: nothing to write")
    try:
        run_dir = run_directory(run_dir)
    except RunDataError as exc:
        raise RenderError(str(exc)) from None
    path = None
    if o.movie:
        path = Path(out) if out is not None else run_dir / "render" / f"{o.frame}_{o.field}.mp4"
        if path.suffix.lower() not in MOVIE_SUFFIXES:
            raise RenderError(f"--out: {str(path)!r} must end in .mp4 or .gif")
        w, h = o.size
        if path.suffix.lower() == ".mp4" and (w % 2 or h % 2):
            raise RenderError(f"--size: {w}x{h} must be even for MP4 (H.264 4:2:0)")
        _check_free(path, o.overwrite)
    elif out is not None and Path(out).suffix:
        raise RenderError("--out: with --no-movie give a directory for the snapshots")
    return run_dir, path, snaps


def _check_free(path: Path, overwrite: bool) -> None:
    if os.path.lexists(path) and not overwrite:
        raise RenderError(
            f"--out: {str(path)!r} exists (an earlier render?); give --overwrite to replace "
            "it, or another --out"
        )


def _load(run_dir, frame: str, field_: str, panel) -> RunData:
    """The run, with the field and the panel's time series it needs (one clear error each)."""
    try:
        run = load_run(run_dir, need_phi=frame == "lab")
    except RunDataError as exc:
        raise RenderError(str(exc)) from None
    if field_ not in run.fields:
        raise RenderError(
            f"--field: {field_!r} is not in this run's frames (it has "
            + ", ".join(sorted(run.fields))
            + "); tension and bending_moment need 'vtu' in output.fields"
        )
    if panel is not None and run.series is None:
        raise RenderError(
            f"--panel: needs {run.directory / 'timeseries.csv'} (the run did not "
            "write 'timeseries')"
        )
    return run


def snapshot_frames(run: RunData, snaps) -> list[int]:
    """The frame nearest each snapshot time; a time outside the run's frames is refused."""
    t0, t1 = float(run.t[0]), float(run.t[-1])
    tol = 1e-9 * max(1.0, abs(t1))
    out = set()
    for s in snaps:
        if s == "end":
            out.add(run.t.size - 1)
            continue
        if not t0 - tol <= s <= t1 + tol:
            raise RenderError(f"--snapshot: {s:g} s is outside the run's frames [{t0:g}, {t1:g}] s")
        out.add(int(np.argmin(np.abs(run.t - s))))
    return sorted(out)


def render_run(
    run_dir,
    out=None,
    *,
    field: str = "tension",
    frame: str = "rotating",
    fps: float = DEFAULT_FPS,
    every: int = 1,
    size=DEFAULT_SIZE,
    trail: bool = False,
    panel: str | None = None,
    tilt: float = 0.0,
    snapshots=("end",),
    movie: bool = True,
    overwrite: bool = False,
    stamp: bool = True,
    scale_bar: bool = True,
    inset: bool = True,
    quiet: bool = True,
) -> RenderResult:
    """Render a finished or interrupted run to a movie and PNG snapshots.

    Args:
        run_dir: the run directory (what ``gyrorod run --out`` wrote), or its ``.partial``
            name (an interrupted run), either way.
        out: movie path, ``.mp4`` or ``.gif`` (default ``RUN_DIR/render/<frame>_<field>.mp4``);
            with ``movie=False`` a directory for the snapshots (default ``RUN_DIR/render``).
        field: colour field, one of ``postprocess.rundata.FIELDS``.
        frame: ``"rotating"`` (camera on the arm) or ``"lab"`` (arm turned by phi(t)).
        fps: movie frames per second.
        every: use every n-th frame of the run.
        size: (width, height) in pixels.
        trail: draw the path of the free end (arch: the midpoint), from the dense time series.
        panel: ``"t"`` or ``"Omega"``: a side panel with Ym against t or Omega up to now.
        tilt: camera tilt about x in degrees (0: down the rotation axis; more shows the width b).
        snapshots: times in s (nearest frame; within the run's frames) or ``"end"``, each
            written as a PNG next to the movie (``<stem>_t<time>s.png``); ``("none",)`` or
            empty: no PNG.
        movie: write the movie (else snapshots only).
        overwrite: replace existing files of the same names (else they are an error).
        stamp: the time stamp (t, Omega, dOmega/dt, phi) on every frame.
        scale_bar: the length scale bar in mm.
        inset: in the lab frame, a magnified view of the rod about the clamp (on by default).
        quiet: no progress bar.

    Raises:
        RenderError: bad options, not a run directory, a field the run does not have, no
            frames, a lab frame without phi, a panel without timeseries.csv, a snapshot time
            outside the run, or a file that exists (without ``overwrite``).
        KeyboardInterrupt: passed on, after removing the partly written files.
    """
    given = locals()  # (the keyword arguments only: nothing else is bound yet)
    opts = RenderOptions(**{f.name: given[f.name] for f in fields(RenderOptions)})
    opts = replace(opts, size=tuple(opts.size), snapshots=tuple(opts.snapshots or ()))
    return _render(run_dir, out, opts)


def _render(run_dir, out, o: RenderOptions) -> RenderResult:
    run_dir, movie_path, snaps = check_options(run_dir, out, o)
    run = _load(run_dir, o.frame, o.field, o.panel)
    snap_frames = snapshot_frames(run, snaps)
    snap_dir = movie_path.parent if movie_path is not None else Path(out or run_dir / "render")
    stem = movie_path.stem if movie_path is not None else f"{o.frame}_{o.field}"
    snap_paths = [snap_dir / f"{stem}_t{run.t[k]:.3f}s.png" for k in snap_frames]
    for p in snap_paths:
        _check_free(p, o.overwrite)
    indices = list(range(0, run.t.size, o.every))
    for p in [movie_path, *snap_paths]:
        if p is not None:
            _output_folder(p.parent, run_dir)
    wall0 = time.perf_counter()
    with frame_stop() as stop:
        scene = RodScene(run, o)
        written: list[Path] = []
        try:
            stop.check()
            if movie_path is not None:
                _write_movie(scene, movie_path, indices, o, stop)
                written.append(movie_path)
            for k, path in zip(snap_frames, snap_paths, strict=True):
                stop.check()
                _write_snapshot(scene, k, path, o.overwrite)
                written.append(path)
            captions = [c.box(o.size[1]) for c in scene.captions]
        finally:
            stop.stopping = True  # (the clean-up below must not be cut short)
            scene.plotter.close()
            _record(run_dir, written)
    return RenderResult(
        movie=movie_path,
        snapshots=snap_paths,
        frames=len(indices if movie_path is not None else snap_frames),
        wall_time=time.perf_counter() - wall0,
        mapping=scene.mapping,
        inset=scene.inset_mappings(),
        run=run,
        movie_seconds=len(indices) / o.fps if movie_path is not None else 0.0,
        simulated_seconds=float(run.t[indices[-1]] - run.t[indices[0]]),
        captions=captions,
    )


def _inside(path: Path, run_dir: Path) -> Path | None:
    """``path`` relative to ``run_dir`` if it lies inside it (by name, links not followed)."""
    try:
        return Path(os.path.abspath(path)).relative_to(os.path.abspath(run_dir))
    except ValueError:
        return None


def _output_folder(folder: Path, run_dir: Path) -> None:
    """Create the folder of an output; inside the run directory, never through a link.

    A ``render/`` planted as a link in a run directory would make the movie land elsewhere;
    outside it, the folder is the user's own choice (links followed as usual).
    """
    rel = _inside(folder, run_dir)
    if rel is None:
        folder.mkdir(parents=True, exist_ok=True)
        return
    here = Path(run_dir)
    for part in rel.parts:
        here = here / part
        try:
            real_directory(here)
        except OSError as exc:
            raise RenderError(f"--out: {str(here)!r} {exc.strerror}; refused") from None


def _record(run_dir: Path, written: list[Path]) -> None:
    """Add the files written inside the run directory to its manifest (they are gyrorod's)."""
    inside = [p for p in written if _inside(p, run_dir) is not None and p.exists()]
    if inside:
        try:
            manifest.add(run_dir, inside, "gyrorod render")
        except OSError:
            pass  # (a read-only run directory: the files stay unrecorded, i.e. the user's)


def _temporary(path: Path) -> Path:
    """A hidden name beside ``path`` with its suffix (the writers choose the format by it)."""
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def _publish(tmp: Path, path: Path, overwrite: bool) -> None:
    """Give the complete file ``tmp`` its name; without ``overwrite`` never replace a file."""
    if overwrite:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)  # (fails if path exists, atomically)
    except FileExistsError:
        raise RenderError(f"--out: {str(path)!r} appeared while rendering; kept") from None
    except OSError:  # a file system without hard links
        if os.path.lexists(path):
            raise RenderError(f"--out: {str(path)!r} appeared while rendering; kept") from None
        os.rename(tmp, path)
        return
    os.unlink(tmp)


def _write_movie(
    scene: RodScene, path: Path, indices, o: RenderOptions, stop: FrameStop | None = None
) -> None:
    """Every frame of ``indices`` into ``path``, through a temporary file."""
    tmp, pl, stop = _temporary(path), scene.plotter, stop or FrameStop()
    try:
        if path.suffix.lower() == ".gif":
            pl.open_gif(str(tmp), fps=o.fps, subrectangles=True)
        else:
            pl.open_movie(str(tmp), framerate=o.fps, quality=7, macro_block_size=2)
        from tqdm import tqdm

        for k in tqdm(
            indices, disable=o.quiet, delay=1.0, leave=False, unit="frame", desc="render"
        ):
            scene.draw(k)
            pl.write_frame()
            stop.check()
        pl.mwriter.close()
        pl.mwriter = None
        stop.check()
        _publish(tmp, path, o.overwrite)
    finally:
        if getattr(pl, "mwriter", None) is not None:
            try:
                pl.mwriter.close()
            except Exception:  # noqa: BLE001 (an encoder killed by the same Ctrl-C)
                pass
            pl.mwriter = None
        tmp.unlink(missing_ok=True)


def _write_snapshot(scene: RodScene, k: int, path: Path, overwrite: bool) -> None:
    tmp = _temporary(path)
    try:
        scene.draw(k)
        scene.plotter.render()  # (screenshot() alone returns the last rendered image)
        scene.plotter.screenshot(str(tmp))
        _publish(tmp, path, overwrite)
    finally:
        tmp.unlink(missing_ok=True)


def report(res: RenderResult) -> str:
    """The lines ``gyrorod render`` prints: what it wrote, how fast, the movie's speed."""
    what = [str(p) for p in ([res.movie] if res.movie else []) + res.snapshots]
    src = res.run.phi_source
    src = "" if src in (None, "frames", "timeseries") else f"; phi {src}"
    lines = [
        f"gyrorod: {res.frames} frames in {res.wall_time:.1f} s "
        f"({1e3 * res.seconds_per_frame:.0f} ms/frame{src}) -> " + ", ".join(what)
    ]
    if res.movie:
        lines.append(f"gyrorod: {res.speed()}")
    return "\n".join(lines)
