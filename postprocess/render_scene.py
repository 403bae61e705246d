"""The pyvista scene of one ``gyrorod render``: the rod, its clamps, the arm, the camera, the inset.

:class:`RodScene` lays out the window (the rod's view at the left, or all of it; a panel column
at the right; in the lab frame an inset magnifying the rod about the clamp), adds the actors and
the overlays of :mod:`postprocess.render_overlays`, and ``draw(k)`` sets frame k.
"""

from __future__ import annotations

import math

import numpy as np

from postprocess.render_overlays import Panel, ScaleBar, Stamp, Trail
from postprocess.render_view import (
    ARM_COLOUR,
    BACKGROUND,
    CLAMP_COLOUR,
    CMAP,
    FOREGROUND,
    INSET_BACKGROUND,
    Caption,
    ViewMapping,
    fit_box,
    font_file,
    headless_opengl,
    headlight,
    rgb,
    set_camera,
    set_font,
    strip_points,
)
from postprocess.rundata import FIELDS, RunData
from postprocess.vtu import rotate_z

# the part of the view the rod is fitted into (fractions of the viewport, y from the top):
# room above for the stamp (lowered further if the stamp wraps), below for the scale bar,
# right for the scalar bar
SAFE_X, SAFE_Y = (0.04, 0.80), (0.15, 0.82)
INSET_X, INSET_Y = (0.50, 0.80), (0.08, 0.86)  # (of the view, y from the bottom)
PANEL_WEIGHTS = (0.64, 0.36)


class RodScene:
    """The plotter and actors of one render.

    Args:
        run: the run's data.
        o: the options (``postprocess.render.RenderOptions``: field, frame, size, trail,
            panel, tilt in degrees, stamp, scale_bar, inset).
    """

    def __init__(self, run: RunData, o):
        headless_opengl()
        import pyvista as pv

        self.run, self.field, self.tilt, self.size = run, o.field, math.radians(o.tilt), o.size
        self.lab, self.font = o.frame == "lab", font_file()
        panel, inset = o.panel, o.inset
        w, h = o.size
        self.fs = max(0.6, min(w, 1.6 * h) / 960.0)  # font scale with the window
        kw = {"col_weights": list(PANEL_WEIGHTS)} if panel else {}
        self.plotter = pl = pv.Plotter(
            off_screen=True,
            window_size=[w, h],
            shape=(1, 2) if panel else (1, 1),
            border=False,
            **kw,
        )
        pl.subplot(0, 0)
        pl.renderer.set_background(BACKGROUND)
        self.view_size = (int(round(w * PANEL_WEIGHTS[0])) if panel else w, h)
        self.safe_x = (0.03, INSET_X[0]) if self.lab and inset else SAFE_X
        self.stamp = Stamp(self) if o.stamp else None
        self._add_rod(pv)
        self._add_fixed(pv)
        self.mapping = self._camera()
        self.inset = Inset(self, pv) if self.lab and inset else None
        self.scale_bar = ScaleBar(self, pv) if o.scale_bar else None
        self.trail = Trail(self) if o.trail else None
        self.panel = Panel(self, pv, panel) if panel else None

    @property
    def captions(self) -> list[Caption]:
        """Every caption drawn (stamp, scale bar, inset)."""
        out = list(self.stamp.captions) if self.stamp else []
        out += [self.scale_bar.caption] if self.scale_bar else []
        return out + ([self.inset.caption] if self.inset else [])

    # -- set-up --
    def _add_rod(self, pv) -> None:
        run, field, fs = self.run, self.field, self.fs
        values = run.fields[field]
        vmax = float(np.nanmax(np.abs(values))) if values.size else 0.0
        self.clim = (-vmax, vmax) if vmax > 0 else (-1.0, 1.0)
        label, unit = FIELDS[field]
        self.rod = pv.StructuredGrid()
        self.rod.points = strip_points(run.xy[0], run.theta[0], run.thickness, run.width)
        self.rod.dimensions = (run.xy.shape[1], 2, 2)
        self.rod.point_data[field] = self._scalars(0)
        # the bar from 18 % of the height up to the stamp's bottom (at most 78 %)
        top = 0.78 if self.stamp is None else min(0.78, 1.0 - self.stamp.bottom / self.size[1])
        bar = dict(title=f"{label}\n[{unit}]", vertical=True, position_x=0.86, position_y=0.18)
        bar.update(height=max(top - 0.18 - 0.02, 0.15), width=0.05, color=FOREGROUND, fmt="%.3g")
        bar.update(title_font_size=int(14 * fs), label_font_size=int(12 * fs))
        self.rod_actor = self.plotter.add_mesh(
            self.rod,
            scalars=field,
            cmap=CMAP,
            clim=self.clim,
            ambient=0.35,
            diffuse=0.65,
            scalar_bar_args=bar,
        )
        for sb in self.plotter.scalar_bars.values():
            set_font((sb.GetTitleTextProperty(), sb.GetLabelTextProperty()), self.font)
            sb.SetVerticalTitleSeparation(int(round(10 * fs)))  # (two title lines)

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
            self._add_arm(pv, ch)

    def _add_arm(self, pv, ch: float) -> None:
        """The arm up to where the rod begins, then a thin rail under the rod to the clamp."""
        run, pl = self.run, self.plotter
        L, b, R = run.length, run.width, run.radius
        arm_w, rail_w = max(0.025 * R, 2.0 * ch), 0.3 * ch
        z0 = -0.65 * b - 0.002  # below the rod, which covers it where they overlap
        x_end = max(R - 1.15 * L, 0.2 * R)
        for box in (
            pv.Box((0.0, x_end, -arm_w / 2, arm_w / 2, z0 - 0.004, z0)),
            pv.Box((x_end, R + self.clamp_len, -rail_w / 2, rail_w / 2, z0 - 0.004, z0)),
        ):
            self.fixed_actors.append(pl.add_mesh(box, color=ARM_COLOUR, ambient=0.4))
            self.fixed.append((box, box.points.copy()))
        hub = pv.Cylinder(
            center=(0, 0, z0), direction=(0, 0, 1), radius=1.6 * arm_w, height=0.006, resolution=48
        )
        pl.add_mesh(hub, color=CLAMP_COLOUR, ambient=0.4)
        pl.add_mesh(pv.Line((0, 0, -0.05), (0, 0, 0.05)), color=FOREGROUND, line_width=3)

    def rod_box(self) -> tuple[float, float, float, float]:
        """The box the rod and its clamp(s) occupy in the rotating frame over the whole run."""
        run = self.run
        pts = run.xy.reshape(-1, 2)
        pad = 0.5 * float(run.thickness.max())
        x0 = float(pts[:, 0].min()) - pad
        if run.support == "arch":
            x0 = min(x0, float(run.xy[0, 0, 0]) - self.clamp_len)
        return (
            x0,
            run.radius + self.clamp_len,
            min(float(pts[:, 1].min()) - pad, -self.clamp_h / 2),
            max(float(pts[:, 1].max()) + pad, self.clamp_h / 2),
        )

    def _camera(self) -> ViewMapping:
        run, (vw, vh) = self.run, self.view_size
        if self.lab:  # everything the arm sweeps: a disc about the axis
            r = np.hypot(run.xy[..., 0], run.xy[..., 1]).max()
            r = 1.04 * max(float(r), run.radius + self.clamp_len)
            box = (-r, r, -r, r)
        else:
            box = self.rod_box()
        top = SAFE_Y[0]
        if self.stamp is not None:  # below the stamp, however many lines it took
            top = max(top, (self.stamp.bottom + 6) / vh)
        safe_y = (top, max(SAFE_Y[1], top + 0.2))
        self.centre, self.k = fit_box(
            box, self.safe_x, safe_y, self.view_size, self.tilt, run.width
        )
        set_camera(self.plotter.camera, self.centre, self.k, vh, self.tilt)
        return ViewMapping(self.centre, self.k, (0, 0, vw, vh), self.tilt)

    def inset_mappings(self) -> list[ViewMapping] | None:
        """The inset's pixel mapping at every frame of the run (None without an inset)."""
        if self.inset is None:
            return None
        return [self.inset.mapping(k) for k in range(self.run.t.size)]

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
        """Set every actor to frame k."""
        run = self.run
        theta = run.theta[k] + (run.phi[k] if self.lab else 0.0)
        self.rod.points = strip_points(self._positions(k), theta, run.thickness, run.width)
        self.rod.point_data[self.field] = self._scalars(k)
        if self.lab:
            for mesh, base in self.fixed:
                mesh.points = rotate_z(run.phi[k], base)
        for part in (self.inset, self.trail, self.stamp, self.panel):
            if part is not None:
                part.draw(k)


class Inset:
    """A second renderer over the right of the lab view, magnifying the rod.

    Its camera follows the rod's region without turning, so the rod turns in it by phi (at true
    scale in the main view the rod is a few pixels long, the arm being ~10 times longer).
    """

    def __init__(self, scene: RodScene, pv):
        from vtkmodules.vtkRenderingCore import vtkRenderer

        self.scene = scene
        vw, vh = scene.view_size
        (x0, x1), (y0, y1) = INSET_X, INSET_Y
        if scene.stamp is not None:  # below the stamp, however many lines it took
            y1 = min(y1, 1.0 - (scene.stamp.bottom + 4) / vh)
        self.renderer = ren = vtkRenderer()
        ren.SetViewport(x0 * vw / scene.size[0], y0, x1 * vw / scene.size[0], y1)
        ren.SetLayer(1)
        ren.SetPreserveColorBuffer(False)
        ren.SetBackground(*rgb(INSET_BACKGROUND))
        rw = scene.plotter.render_window
        rw.SetNumberOfLayers(2)
        rw.AddRenderer(ren)
        for actor in (scene.rod_actor, *scene.fixed_actors):
            ren.AddActor(actor)
        ren.AddLight(headlight())
        iw, ih = int(round((x1 - x0) * vw)), int(round((y1 - y0) * vh))
        # the camera follows the centre of the rod's box, which turns in the view: fit the
        # box's circumscribed circle
        bx0, bx1, by0, by1 = scene.rod_box()
        self.box_centre = (0.5 * (bx0 + bx1), 0.5 * (by0 + by1))
        half = 0.5 * math.hypot(bx1 - bx0, by1 - by0) + 2.0 * float(scene.run.thickness.max())
        self.k = min(iw, ih) / (2.0 * half)
        self.view = (int(round(x0 * vw)), int(round((1 - y1) * vh)), iw, ih)
        # (a 2D actor's position is in its renderer's viewport)
        m = f"{self.k / scene.k:.0f}"
        self.caption = Caption(
            ren,
            [f"the rod ×{m}, camera following the arm's end", f"the rod ×{m}"],
            (6, ih - 4),
            11.2 * scene.fs,
            iw - 12,
            scene.font,
            viewport=(self.view[0], vh - self.view[1] - ih),
            top=True,
        )

    def mapping(self, k: int) -> ViewMapping:
        """The inset's pixel mapping at frame k (its camera over the turned box centre)."""
        c, s = math.cos(self.scene.run.phi[k]), math.sin(self.scene.run.phi[k])
        bx, by = self.box_centre
        return ViewMapping((c * bx - s * by, s * bx + c * by), self.k, self.view, self.scene.tilt)

    def draw(self, k: int) -> None:
        """Move the inset's camera to frame k."""
        m = self.mapping(k)
        set_camera(self.renderer.GetActiveCamera(), m.centre, self.k, self.view[3], m.tilt)
