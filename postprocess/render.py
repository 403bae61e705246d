"""Animations (MP4, GIF) and PNG snapshots of a run, rendered off-screen with pyvista.

``gyrorod render RUN_DIR`` and :func:`render_run` draw the rod as what it is: a strip of width b
(out of the plane) and thickness h(s) (in the plane), so a tapered rod tapers, coloured by a
field (tension, bending moment, curvature or theta, SI units on a labelled scalar bar), with
the clamp(s). Two views:

- ``rotating``: the camera on the arm, as the paper's camera (x radial to the right, y up);
- ``lab``: the arm and the rod turned by phi(t) about the rotation axis (the origin), with the
  axis and the arm drawn.

Every frame carries a stamp (t, Omega, dOmega/dt, and phi in the lab view); a scale bar in mm
replaces axis labels (the rod sits at x ~ R, where default labels all read the same); a side
panel can draw Ym(t) or Ym(Omega) up to the current time; ``trail`` draws the path of the free
end (cantilever) or the midpoint (arch): the whole history in the rotating view, the last turn
in the lab view. The camera is a parallel projection, so lengths in the image are to scale:
:class:`ViewMapping` gives the pixel of a world point (the tests check the rod's pixels with it).

Reads result files only (``postprocess.rundata``); never imports DOLFINx.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from postprocess.rundata import FIELDS, RunData, RunDataError, load_run
from postprocess.vtu import rotate_z

FRAMES = ("rotating", "lab")
PANELS = ("t", "Omega")
MOVIE_SUFFIXES = (".mp4", ".gif")
DEFAULT_SIZE = (960, 540)
DEFAULT_FPS = 25.0

BACKGROUND = "#1f2630"  # dark, so every colour of the (diverging) map stands out, grey too
FOREGROUND = "#e8e8e8"  # text, scale bar
CLAMP_COLOUR = "#7d8794"
ARM_COLOUR = "#4a5462"
TRAIL_COLOUR = "#8f7a45"  # a dim gold: faint on the dark background
INSET_BACKGROUND = "#2b3440"
CMAP = "coolwarm"

# the part of the view the rod is fitted into (normalised viewport coordinates): room above for
# the stamp, below for the scale bar, right for the scalar bar
_SAFE_X, _SAFE_Y = (0.04, 0.80), (0.15, 0.82)


class RenderError(RunDataError):
    """Bad render options or a run that cannot give the picture asked for (one line)."""


@dataclass(frozen=True)
class ViewMapping:
    """World (x, y) in m -> image pixel (column, row from the top) of the rod's viewport.

    Attributes:
        centre: world point at the viewport centre (m); px_per_m: the scale.
        viewport: (left, top, width, height) of the rod's view in image pixels.
        tilt: camera tilt about x in rad (0: looking straight down the rotation axis).
    """

    centre: tuple[float, float]
    px_per_m: float
    viewport: tuple[int, int, int, int]
    tilt: float = 0.0

    def to_pixel(self, x, y):
        """Pixel coordinates (column, row), continuous (pixel i spans [i, i + 1))."""
        left, top, w, h = self.viewport
        col = left + 0.5 * w + (np.asarray(x) - self.centre[0]) * self.px_per_m
        row = top + 0.5 * h - (np.asarray(y) - self.centre[1]) * self.px_per_m * math.cos(self.tilt)
        return col, row


@dataclass
class RenderResult:
    """What :func:`render_run` wrote and measured.

    ``mapping`` is the pixel mapping of the main view; ``inset`` (lab frame) one per run frame
    for the magnified view, whose camera follows the clamp.
    """

    movie: Path | None
    snapshots: list[Path]
    frames: int
    wall_time: float
    mapping: ViewMapping
    inset: list[ViewMapping] | None
    run: RunData = field(repr=False)
    playback: float = 1.0  # movie seconds per simulated second

    @property
    def seconds_per_frame(self) -> float:
        """Wall time per rendered frame in s (set-up included)."""
        return self.wall_time / max(self.frames, 1)


def _font() -> str | None:
    """A TrueType font with Greek letters (VTK's built-in fonts have none): matplotlib's."""
    try:
        import matplotlib

        path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        return str(path) if path.exists() else None
    except ImportError:  # pragma: no cover
        return None


def check_options(
    run_dir,
    out=None,
    *,
    field="tension",
    frame="rotating",
    fps=DEFAULT_FPS,
    every=1,
    size=DEFAULT_SIZE,
    panel=None,
    tilt=0.0,
    snapshots=("end",),
    movie=True,
) -> tuple[Path | None, list]:
    """Validate render options before any work (one clear error each); (movie path, snaps)."""
    if field not in FIELDS:
        raise RenderError(
            f"--field: {field!r} is not allowed; allowed one of "
            + ", ".join(repr(f) for f in FIELDS)
        )
    if frame not in FRAMES:
        raise RenderError(f"--frame: {frame!r} is not allowed; allowed one of 'rotating', 'lab'")
    if (
        isinstance(fps, bool)
        or not isinstance(fps, (int, float))
        or not (math.isfinite(fps) and 0 < fps <= 120)
    ):
        raise RenderError(f"--fps: {fps!r} is out of range; allowed (0, 120]")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise RenderError(f"--every: {every!r} is out of range; allowed an integer >= 1")
    w, h = size
    if not all(isinstance(v, int) and 64 <= v <= 4096 for v in (w, h)):
        raise RenderError(f"--size: {w}x{h} is out of range; allowed 64 to 4096 pixels each")
    if panel is not None and panel not in PANELS:
        raise RenderError(f"--panel: {panel!r} is not allowed; allowed one of 't', 'Omega'")
    if not (isinstance(tilt, (int, float)) and 0.0 <= tilt <= 80.0):
        raise RenderError(f"--tilt: {tilt!r} is out of range; allowed [0, 80] degrees")
    snaps = []
    if list(snapshots or ()) == ["none"]:
        snapshots = ()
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
    if not movie and not snaps:
        raise RenderError("--no-movie with --snapshot none: nothing to write")
    run_dir = Path(run_dir)
    path = None
    if movie:
        path = Path(out) if out is not None else run_dir / "render" / f"{frame}_{field}.mp4"
        if path.suffix.lower() not in MOVIE_SUFFIXES:
            raise RenderError(f"--out: {str(path)!r} must end in .mp4 or .gif")
        if path.suffix.lower() == ".mp4" and (w % 2 or h % 2):
            raise RenderError(f"--size: {w}x{h} must be even for MP4 (H.264 4:2:0)")
    elif out is not None and Path(out).suffix:
        raise RenderError("--out: with --no-movie give a directory for the snapshots")
    return path, snaps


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
    stamp: bool = True,
    scale_bar: bool = True,
    inset: bool = True,
    quiet: bool = True,
) -> RenderResult:
    """Render a finished or interrupted run to a movie and PNG snapshots.

    Args:
        run_dir: the run directory (what ``gyrorod run --out`` wrote).
        out: movie path, ``.mp4`` or ``.gif`` (default ``RUN_DIR/render/<frame>_<field>.mp4``);
            with ``movie=False`` a directory for the snapshots (default ``RUN_DIR/render``).
        field: colour field, one of ``postprocess.rundata.FIELDS``.
        frame: ``"rotating"`` (camera on the arm) or ``"lab"`` (arm turned by phi(t)).
        fps: movie frames per second.
        every: use every n-th frame of the run.
        size: (width, height) in pixels.
        trail: draw the path of the free end (arch: the midpoint).
        panel: ``"t"`` or ``"Omega"``: a side panel with Ym against t or Omega up to now.
        tilt: camera tilt about x in degrees (0: down the rotation axis; more shows the width b).
        snapshots: times in s (nearest frame) or ``"end"``, each written as a PNG next to the
            movie (``<stem>_t<time>s.png``); ``("none",)`` or empty: no PNG.
        movie: write the movie (else snapshots only).
        stamp: the time stamp (t, Omega, dOmega/dt, phi) on every frame.
        scale_bar: the length scale bar in mm.
        inset: in the lab frame, a magnified view of the rod about the clamp (on by default).
        quiet: no progress bar.

    Raises:
        RenderError: bad options, not a run directory, a field the run does not have, no
            frames, a lab frame without phi, or a panel without timeseries.csv.
    """
    movie_path, snaps = check_options(
        run_dir,
        out,
        field=field,
        frame=frame,
        fps=fps,
        every=every,
        size=size,
        panel=panel,
        tilt=tilt,
        snapshots=snapshots,
        movie=movie,
    )
    try:
        run = load_run(run_dir, need_phi=frame == "lab")
    except RenderError:
        raise
    except RunDataError as exc:
        raise RenderError(str(exc)) from None
    if field not in run.fields:
        raise RenderError(
            f"--field: {field!r} is not in this run's frames (it has "
            + ", ".join(sorted(run.fields))
            + "); tension and bending_moment "
            "need 'vtu' in output.fields"
        )
    if panel is not None and run.series is None:
        raise RenderError(
            f"--panel: needs {run.directory / 'timeseries.csv'} (the run did not "
            "write 'timeseries')"
        )
    snap_dir = (
        movie_path.parent
        if movie_path is not None
        else Path(out)
        if out is not None
        else Path(run_dir) / "render"
    )
    stem = movie_path.stem if movie_path is not None else f"{frame}_{field}"
    indices = list(range(0, run.t.size, every))
    snap_frames = sorted(
        {run.t.size - 1 if s == "end" else int(np.argmin(np.abs(run.t - s))) for s in snaps}
    )
    wall0 = time.perf_counter()
    scene = _Scene(
        run,
        field=field,
        frame=frame,
        size=size,
        trail=trail,
        panel=panel,
        tilt=math.radians(tilt),
        stamp=stamp,
        scale_bar=scale_bar,
        inset=inset,
    )
    written = []
    try:
        if movie_path is not None:
            movie_path.parent.mkdir(parents=True, exist_ok=True)
            if movie_path.suffix.lower() == ".gif":
                scene.plotter.open_gif(str(movie_path), fps=fps, subrectangles=True)
            else:
                scene.plotter.open_movie(
                    str(movie_path), framerate=fps, quality=7, macro_block_size=2
                )
            from tqdm import tqdm

            for k in tqdm(
                indices, disable=quiet, delay=1.0, leave=False, unit="frame", desc="render"
            ):
                scene.draw(k)
                scene.plotter.write_frame()
        snap_dir.mkdir(parents=True, exist_ok=True)
        for k in snap_frames:
            scene.draw(k)
            scene.plotter.render()  # (screenshot() alone returns the last rendered image)
            path = snap_dir / f"{stem}_t{run.t[k]:.3f}s.png"
            scene.plotter.screenshot(str(path))
            written.append(path)
    finally:
        scene.plotter.close()
    frames = len(indices) if movie_path is not None else len(snap_frames)
    step = float(np.median(np.diff(run.t))) * every if run.t.size > 1 else 0.0
    return RenderResult(
        movie=movie_path,
        snapshots=written,
        frames=frames,
        wall_time=time.perf_counter() - wall0,
        mapping=scene.mapping,
        inset=scene.inset_mappings(),
        run=run,
        playback=(1.0 / fps) / step if step > 0 else 1.0,
    )


def strip_points(xy, theta, thickness, width: float) -> np.ndarray:
    """Corners of the rod as a (2, 2, m) structured block, flattened to (4 m, 3) in VTK order.

    Node i of the centreline at (x, y), tangent angle theta, becomes the four points
    (x, y) +- n h/2 (n the in-plane normal), z = +- b/2: a strip of width b out of the plane
    and thickness h(s) in it.
    """
    xy, th, h = np.asarray(xy, float), np.asarray(theta, float), np.asarray(thickness, float)
    n = np.column_stack([-np.sin(th), np.cos(th)]) * (0.5 * h)[:, None]
    m = xy.shape[0]
    pts = np.empty((2, 2, m, 3))
    for k, z in enumerate((-0.5 * width, 0.5 * width)):
        for j, side in enumerate((-1.0, 1.0)):
            pts[k, j, :, :2] = xy + side * n
            pts[k, j, :, 2] = z
    return pts.reshape(-1, 3)


def _set_font(props, font: str | None) -> None:
    """Use the TrueType file ``font`` for VTK text properties (VTK's own fonts lack Greek)."""
    if font:
        for prop in props:
            prop.SetFontFamily(4)  # VTK_FONT_FILE
            prop.SetFontFile(font)


class _Scene:
    """The pyvista plotter and actors of one render; ``draw(k)`` sets frame k.

    Layout: the rod's view (left, or all of the window), the scalar bar at its right edge, the
    stamp above, the scale bar below; with a panel, the chart in a right-hand column; in the lab
    frame, an inset renderer magnifying the rod about the clamp (at true scale in the main view
    the rod is a few pixels long, the arm being ~10 times longer).
    """

    def __init__(
        self, run: RunData, *, field, frame, size, trail, panel, tilt, stamp, scale_bar, inset
    ):
        import pyvista as pv

        self.run, self.field, self.tilt = run, field, tilt
        self.lab = frame == "lab"
        self.trail = trail
        self.font = _font()
        w, h = size
        self.size = size
        self.fs = max(0.6, min(w, 1.6 * h) / 960.0)  # font scale with the window
        kw = {"col_weights": [0.64, 0.36]} if panel else {}
        self.plotter = pl = pv.Plotter(
            off_screen=True,
            window_size=[w, h],
            shape=(1, 2) if panel else (1, 1),
            border=False,
            **kw,
        )
        pl.subplot(0, 0)
        pl.renderer.set_background(BACKGROUND)
        self.view_size = (int(round(w * 0.64)) if panel else w, h)
        self.safe_x = (0.03, 0.50) if self.lab and inset else _SAFE_X
        self._add_rod(pv)
        self._add_fixed(pv)
        j = (
            0
            if run.support == "cantilever"
            else int(np.argmin(np.abs(run.arclength - run.length / 2)))
        )
        self.trail_xy = run.xy[:, j, :]  # the free end, or an arch's midpoint
        self.mapping = self._camera()
        self.inset = self._add_inset(pv) if self.lab and inset else None
        self.stamp = self._add_stamp() if stamp else None
        if scale_bar:
            self._add_scale_bar(pv)
        self.panel = None
        if panel:
            self._add_panel(pv, panel)
            pl.subplot(0, 0)

    # -- set-up --
    def _add_rod(self, pv) -> None:
        run, field = self.run, self.field
        values = run.fields[field]
        vmax = float(np.nanmax(np.abs(values))) if values.size else 0.0
        self.clim = (-vmax, vmax) if vmax > 0 else (-1.0, 1.0)
        label, unit = FIELDS[field]
        self.rod = pv.StructuredGrid()
        self.rod.points = strip_points(run.xy[0], run.theta[0], run.thickness, run.width)
        self.rod.dimensions = (run.xy.shape[1], 2, 2)
        self.rod.point_data[field] = self._scalars(0)
        fs = self.fs
        self.rod_actor = self.plotter.add_mesh(
            self.rod,
            scalars=field,
            cmap=CMAP,
            clim=self.clim,
            ambient=0.35,
            diffuse=0.65,
            scalar_bar_args=dict(
                title=f"{label}\n[{unit}]",
                vertical=True,
                position_x=0.86,
                position_y=0.18,
                height=0.6,
                width=0.05,
                color=FOREGROUND,
                fmt="%.3g",
                title_font_size=int(14 * fs),
                label_font_size=int(12 * fs),
            ),
        )
        for bar in self.plotter.scalar_bars.values():
            _set_font((bar.GetTitleTextProperty(), bar.GetLabelTextProperty()), self.font)
            bar.SetVerticalTitleSeparation(int(round(10 * fs)))  # (two title lines)

    def _add_fixed(self, pv) -> None:
        """Add the clamps and, in the lab frame, the arm and the axis.

        The outer clamp holds (R, 0) along e_x, an arch's inner one its end where frame 0 has
        it; each is kept with its points, to be turned by phi in the lab frame.
        """
        run, pl = self.run, self.plotter
        L, b, R = run.length, run.width, run.radius
        self.clamp_len = cl = 0.08 * L
        self.clamp_h = ch = max(5.0 * float(run.thickness[-1]), 0.12 * L)
        boxes = [pv.Box((R, R + cl, -ch / 2, ch / 2, -0.65 * b, 0.65 * b))]
        if run.support == "arch":
            x0, y0 = run.xy[0, 0]
            boxes.append(pv.Box((x0 - cl, x0, y0 - ch / 2, y0 + ch / 2, -0.65 * b, 0.65 * b)))
        self.fixed, self.fixed_actors = [], []
        for box in boxes:
            self.fixed_actors.append(pl.add_mesh(box, color=CLAMP_COLOUR, ambient=0.4))
            self.fixed.append((box, box.points.copy()))
        if self.lab:
            # the arm up to where the rod begins, then a thin rail under the rod to the clamp
            arm_w, rail_w = max(0.025 * R, 2.0 * ch), 0.3 * ch
            z0 = -0.65 * b - 0.002  # below the rod, which covers it where they overlap
            x_end = max(R - 1.15 * L, 0.2 * R)
            for box in (
                pv.Box((0.0, x_end, -arm_w / 2, arm_w / 2, z0 - 0.004, z0)),
                pv.Box((x_end, R + cl, -rail_w / 2, rail_w / 2, z0 - 0.004, z0)),
            ):
                self.fixed_actors.append(pl.add_mesh(box, color=ARM_COLOUR, ambient=0.4))
                self.fixed.append((box, box.points.copy()))
            hub = pv.Cylinder(
                center=(0, 0, z0),
                direction=(0, 0, 1),
                radius=1.6 * arm_w,
                height=0.006,
                resolution=48,
            )
            pl.add_mesh(hub, color=CLAMP_COLOUR, ambient=0.4)
            pl.add_mesh(pv.Line((0, 0, -0.05), (0, 0, 0.05)), color=FOREGROUND, line_width=3)

    def _fit(self, x0, x1, y0, y1, safe_x, safe_y, view_size):
        """(centre, px per m) putting the box [x0, x1] x [y0, y1] in the safe region."""
        c = math.cos(self.tilt)
        span_x = x1 - x0
        span_y = (y1 - y0) * c + self.run.width * math.sin(self.tilt)
        vw, vh = view_size
        fw, fh = safe_x[1] - safe_x[0], safe_y[1] - safe_y[0]
        k = min(fw * vw / span_x, fh * vh / max(span_y, 1e-9))
        # the safe region's centre is not the viewport's: shift the camera so that the box's
        # centre lands on it
        sx, sy = 0.5 * sum(safe_x), 0.5 * sum(safe_y)
        cx = 0.5 * (x0 + x1) - (sx - 0.5) * vw / k
        cy = 0.5 * (y0 + y1) - (sy - 0.5) * vh / (k * c)
        return (cx, cy), k

    def _set_camera(self, camera, centre, k, view_h) -> None:
        cx, cy = centre
        c, s = math.cos(self.tilt), math.sin(self.tilt)
        d = 10.0
        camera.SetFocalPoint(cx, cy, 0.0)
        camera.SetPosition(cx, cy - d * s, d * c)
        camera.SetViewUp(0.0, c, s)
        camera.ParallelProjectionOn()
        camera.SetParallelScale(0.5 * view_h / k)
        camera.SetClippingRange(0.1 * d, 10.0 * d)

    def _camera(self) -> ViewMapping:
        run = self.run
        if self.lab:  # everything the arm sweeps: a disc about the axis
            r = (
                max(
                    float(np.hypot(run.xy[..., 0], run.xy[..., 1]).max()),
                    run.radius + self.clamp_len,
                )
                * 1.04
            )
            box = (-r, r, -r, r)
        else:
            pts = run.xy.reshape(-1, 2)
            pad = 0.5 * float(run.thickness.max())
            x0 = float(pts[:, 0].min()) - pad
            if run.support == "arch":
                x0 = min(x0, float(run.xy[0, 0, 0]) - self.clamp_len)
            box = (
                x0,
                run.radius + self.clamp_len,
                min(float(pts[:, 1].min()) - pad, -self.clamp_h / 2),
                max(float(pts[:, 1].max()) + pad, self.clamp_h / 2),
            )
        centre, k = self._fit(*box, self.safe_x, _SAFE_Y, self.view_size)
        self._set_camera(self.plotter.camera, centre, k, self.view_size[1])
        self._k, self._centre = k, centre
        return ViewMapping(centre, k, (0, 0, *self.view_size), self.tilt)

    def _add_inset(self, pv) -> ViewMapping:
        """Add a second renderer over the right of the lab view, magnifying the rod.

        Its camera follows the rod's region without turning, so the rod turns in it by phi.
        """
        from vtkmodules.vtkRenderingCore import vtkRenderer

        run = self.run
        vw, vh = self.view_size
        x0, x1, y0, y1 = 0.50, 0.80, 0.08, 0.86
        ren = vtkRenderer()
        ren.SetViewport(x0 * vw / self.size[0], y0, x1 * vw / self.size[0], y1)
        ren.SetLayer(1)
        ren.SetPreserveColorBuffer(False)
        ren.SetBackground(*pv.Color(INSET_BACKGROUND).float_rgb)
        rw = self.plotter.render_window
        rw.SetNumberOfLayers(2)
        rw.AddRenderer(ren)
        for actor in (self.rod_actor, *self.fixed_actors):
            ren.AddActor(actor)
        ren.AddLight(_headlight())
        self.inset_renderer = ren
        iw, ih = int(round((x1 - x0) * vw)), int(round((y1 - y0) * vh))
        # the box the rod and the clamp occupy in the rotating frame, over the whole run; the
        # camera follows its centre, and it turns in the view, so fit its circumscribed circle
        pts = run.xy.reshape(-1, 2)
        bx0, bx1 = float(pts[:, 0].min()), run.radius + self.clamp_len
        by0 = min(float(pts[:, 1].min()), -self.clamp_h / 2)
        by1 = max(float(pts[:, 1].max()), self.clamp_h / 2)
        self._inset_box_centre = (0.5 * (bx0 + bx1), 0.5 * (by0 + by1))
        half = 0.5 * math.hypot(bx1 - bx0, by1 - by0) + 2.0 * float(run.thickness.max())
        self._inset_k = min(iw, ih) / (2.0 * half)
        self._inset_view = (int(round(x0 * vw)), int(round((1 - y1) * vh)), iw, ih)
        mag = self._inset_k / self._k
        self._text(
            f"the rod ×{mag:.0f} (same frame, camera following the arm's end)",
            (6, ih - int(round(22 * self.fs))),
            7,
            ren,
        )
        # (a 2D actor's position is in its renderer's viewport)
        return self._inset_mapping(0)

    def inset_mappings(self) -> list[ViewMapping] | None:
        if self.inset is None:
            return None
        return [self._inset_mapping(k) for k in range(self.run.t.size)]

    def _inset_mapping(self, k: int) -> ViewMapping:
        c, s = math.cos(self.run.phi[k]), math.sin(self.run.phi[k])
        bx, by = self._inset_box_centre
        centre = (c * bx - s * by, s * bx + c * by)
        return ViewMapping(centre, self._inset_k, self._inset_view, self.tilt)

    def _text(self, text, position, size, renderer=None):
        """A 2D text actor at ``position`` (pixels from the bottom left) in the given font."""
        from vtkmodules.vtkRenderingCore import vtkTextActor

        actor = vtkTextActor()
        actor.SetInput(text)
        actor.SetPosition(*position)
        prop = actor.GetTextProperty()
        prop.SetFontSize(int(round(size * self.fs * 1.6)))
        prop.SetColor(*_rgb(FOREGROUND))
        _set_font((prop,), self.font)
        (renderer or self.plotter.renderer).AddViewProp(actor)
        return actor

    def _add_stamp(self):
        run = self.run
        w, h = self.size
        where = (
            "lab frame: the arm turns by φ about the axis (origin)"
            if self.lab
            else "rotating frame: x radial (outward, to the right), y up"
        )
        state = "" if run.complete else f"; interrupted run, frames to t = {run.t[-1]:.3f} s"
        self._text(
            f"{run.name} ({run.solver}), {where}{state}", (12, h - int(round(54 * self.fs))), 8
        )
        return self._text("", (12, h - int(round(30 * self.fs))), 11)

    def _add_scale_bar(self, pv) -> None:
        """A bar of a round length in mm at the bottom left, in world units (to scale)."""
        k = self._k
        vw, vh = self.view_size
        target = 0.18 * vw / k * 1e3  # mm
        length = max(v * 10.0**e for e in range(-2, 5) for v in (1, 2, 5) if v * 10.0**e <= target)
        col0, row = 0.05 * vw, 0.92 * vh
        x0 = self._centre[0] + (col0 - 0.5 * vw) / k
        y0 = self._centre[1] - (row - 0.5 * vh) / (k * math.cos(self.tilt))
        bar = pv.Box((x0, x0 + length * 1e-3, y0, y0 + 3.0 / k, 0.0, 0.0))
        self.plotter.add_mesh(bar, color=FOREGROUND, lighting=False)
        self._text(f"{length:g} mm", (int(col0), int(vh - row + 8)), 9)

    def _add_panel(self, pv, panel: str) -> None:
        run, pl = self.run, self.plotter
        ts = run.series
        x = ts["t"] if panel == "t" else ts["Omega"]
        y = ts["Ym"]
        pl.subplot(0, 1)
        pl.renderer.set_background("white")
        chart = pv.Chart2D()
        chart.line(x, y, color=(0.78, 0.78, 0.78), width=1.0)
        self.panel_line = chart.line(x[:1], y[:1], color=(0.13, 0.36, 0.68), width=2.5)
        self.panel_dot = chart.scatter(x[:1], y[:1], color=(0.8, 0.15, 0.1), size=9, style="o")
        chart.x_label = "t [s]" if panel == "t" else "Ω [rad/s]"
        chart.y_label = "Ym = y(L/2)/L"
        for axis in (chart.x_axis, chart.y_axis):
            _set_font((axis.GetTitleProperties(), axis.GetLabelProperties()), self.font)
        pad_x = 0.02 * (float(x.max() - x.min()) or 1.0)
        lo, hi = float(min(y.min(), -0.15)), float(max(y.max(), 0.15))
        chart.x_range = [float(x.min()) - pad_x, float(x.max()) + pad_x]
        chart.y_range = [lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)]
        pl.add_chart(chart)
        self.panel = (x, y)

    # -- per frame --
    def _scalars(self, k: int) -> np.ndarray:
        f = self.run.fields[self.field][k]
        return np.broadcast_to(f, (2, 2, f.size)).reshape(-1).copy()

    def _positions(self, k: int) -> np.ndarray:
        xy = self.run.xy[k]
        if not self.lab:
            return xy
        return rotate_z(self.run.phi[k], np.column_stack([xy, np.zeros(len(xy))]))[:, :2]

    def draw(self, k: int) -> None:
        run = self.run
        theta = run.theta[k] + (run.phi[k] if self.lab else 0.0)
        self.rod.points = strip_points(self._positions(k), theta, run.thickness, run.width)
        self.rod.point_data[self.field] = self._scalars(k)
        if self.lab:
            for mesh, base in self.fixed:
                mesh.points = rotate_z(run.phi[k], base)
        if self.inset is not None:
            self.inset = self._inset_mapping(k)
            self._set_camera(
                self.inset_renderer.GetActiveCamera(),
                self.inset.centre,
                self._inset_k,
                self._inset_view[3],
            )
        if self.trail:
            self._draw_trail(k)
        if self.stamp is not None:
            self.stamp.SetInput(self._stamp_text(k))
        if self.panel is not None:
            x, y = self.panel
            n = max(int(np.searchsorted(run.series["t"], run.t[k], side="right")), 1)
            self.panel_line.update(x[:n], y[:n])
            self.panel_dot.update(x[n - 1 : n], y[n - 1 : n])

    def _draw_trail(self, k: int) -> None:
        import pyvista as pv

        run = self.run
        first = 0
        if self.lab:  # the last turn only: a full history would be a disc of circles
            first = int(np.searchsorted(run.phi, run.phi[k] - 2.0 * math.pi))
        p = self.trail_xy[first : k + 1]
        if self.lab:  # each past position turned by the arm angle it had then
            ph = run.phi[first : k + 1]
            c, s = np.cos(ph), np.sin(ph)
            p = np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]])
        if len(p) < 2:  # (a line needs two points: repeat the one there is)
            p = np.vstack([p, p])
        pts = np.column_stack([p, np.full(len(p), 0.5 * run.width + 1e-4)])  # above the rod
        if getattr(self, "trail_mesh", None) is None:  # one mesh, updated in place
            self.trail_mesh = pv.lines_from_points(pts)
            # faint by its colour, not by opacity: a translucent actor costs a depth-peeling
            # pass per frame (+50 ms at 960x540 in software OpenGL)
            actor = self.plotter.add_mesh(
                self.trail_mesh, color=TRAIL_COLOUR, line_width=1.5, lighting=False
            )
            if self.inset is not None:
                self.inset_renderer.AddActor(actor)
        else:
            self.trail_mesh.points = pts
            self.trail_mesh.lines = np.concatenate([[len(pts)], np.arange(len(pts))])

    def _stamp_text(self, k: int) -> str:
        run = self.run
        parts = [f"t = {run.t[k]:.3f} s"]
        if run.omega is not None:
            parts += [f"Ω = {run.omega[k]:.2f} rad/s", f"dΩ/dt = {run.domega[k]:.2f} rad/s²"]
        if self.lab:
            parts.append(f"φ = {run.phi[k]:.2f} rad")
        return "   ".join(parts)


def _rgb(color) -> tuple[float, float, float]:
    import pyvista as pv

    return pv.Color(color).float_rgb


def _headlight():
    from vtkmodules.vtkRenderingCore import vtkLight

    light = vtkLight()
    light.SetLightTypeToHeadlight()
    return light
