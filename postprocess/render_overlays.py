"""What ``gyrorod render`` draws over the rod: the stamp, the scale bar, the trail and the panel.

Each piece takes the scene (:class:`postprocess.render_scene.RodScene`) it belongs to and has a
``draw(k)`` for frame k. The trail (:func:`trail_path`) follows the dense time series between
frames (``tip_x, tip_y`` of ``timeseries.csv``, every ``output.interval``; an arch's midpoint:
``Ym`` there, its x between frames), so a fast-turning arm's trail is a smooth curve, not one
vertex per frame. The panel draws Ym against t or Omega up to now, with the onset (|Ym| = 0.15,
cantilevers) or the snap time (arches) of the run's summary marked.
"""

from __future__ import annotations

import math

import numpy as np

from postprocess.metrics import ONSET_THRESHOLD
from postprocess.render_view import FOREGROUND, TRAIL_COLOUR, Caption, set_font


class Stamp:
    """The two lines at the top of the rod's view: what is shown, then t, Omega, dOmega/dt."""

    def __init__(self, scene):
        run, vw, vh, fs = scene.run, *scene.view_size, scene.fs
        where = (
            "lab frame: the arm turns by φ about the axis (origin)"
            if scene.lab
            else "rotating frame: x radial (outward, to the right), y up"
        )
        state = "" if run.complete else f"; interrupted run, frames to t = {run.t[-1]:.3f} s"
        ren, width = scene.plotter.renderer, vw - 24
        name = f"{run.name} ({run.solver})"
        self.title = Caption(
            ren,
            [
                f"{name}, {where}{state}",
                f"{name}, {'lab' if scene.lab else 'rotating'} frame{state}",
            ],
            (12, vh - 6),
            13 * fs,
            width,
            scene.font,
            top=True,
        )
        below = vh - self.title.box(vh)[3] - 4
        self.line = Caption(ren, "", (12, below), 17.5 * fs, width, scene.font, top=True)
        self.scene = scene
        self.draw(run.t.size - 1)  # (the longest line: the layout is measured with it)

    @property
    def bottom(self) -> float:
        """The stamp's lowest pixel row (from the top of the image)."""
        return self.line.box(self.scene.size[1])[3]

    def draw(self, k: int) -> None:
        """Set the stamp of frame k."""
        run = self.scene.run
        parts = [f"t = {run.t[k]:.3f} s"]
        if run.omega is not None:
            parts += [f"Ω = {run.omega[k]:.2f} rad/s", f"dΩ/dt = {run.domega[k]:.2f} rad/s²"]
        if self.scene.lab:
            parts.append(f"φ = {run.phi[k]:.2f} rad")
        self.line.set(",   ".join(parts))

    @property
    def captions(self) -> list[Caption]:
        """The stamp's texts."""
        return [self.title, self.line]


class ScaleBar:
    """A bar of a round length in mm at the bottom left of the rod's view, to scale."""

    def __init__(self, scene, pv):
        k, (vw, vh) = scene.k, scene.view_size
        target = 0.18 * vw / k * 1e3  # mm
        length = max(v * 10.0**e for e in range(-2, 5) for v in (1, 2, 5) if v * 10.0**e <= target)
        col0, row = 0.05 * vw, 0.92 * vh
        x0 = scene.centre[0] + (col0 - 0.5 * vw) / k
        y0 = scene.centre[1] - (row - 0.5 * vh) / (k * math.cos(scene.tilt))
        bar = pv.Box((x0, x0 + length * 1e-3, y0, y0 + 3.0 / k, 0.0, 0.0))
        scene.plotter.add_mesh(bar, color=FOREGROUND, lighting=False)
        self.caption = Caption(
            scene.plotter.renderer,
            f"{length:g} mm",
            (int(col0), int(vh - row + 8)),
            14.4 * scene.fs,
            0.4 * vw,
            scene.font,
        )


def trail_path(run, k: int, lab: bool) -> np.ndarray:
    """The path (n, 2) [m] of the free end (an arch: the midpoint) up to frame k.

    From the dense time series where the run has it (see the module docstring), ending at the
    frame's own point; in the lab frame each point is turned by the arm angle it had then, and
    only the last turn is kept (a whole history would be a disc of circles).
    """
    t, xy = _dense_path(run)
    n = int(np.searchsorted(t, run.t[k] - 1e-12, side="left"))
    j = _trail_node(run)
    t = np.append(t[:n], run.t[k])
    p = np.vstack([xy[:n], run.xy[k, j]])
    if lab:
        phi = np.interp(t, run.series["t"], run.series["phi"]) if _has(run, "phi") else None
        phi = np.interp(t, run.t, run.phi) if phi is None else phi
        first = int(np.searchsorted(phi, phi[-1] - 2.0 * math.pi))
        c, s, p = np.cos(phi[first:]), np.sin(phi[first:]), p[first:]
        p = np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]])
    return p


def _has(run, *cols) -> bool:
    return run.series is not None and all(c in run.series for c in cols)


def _trail_node(run) -> int:
    if run.support == "cantilever":
        return 0
    return int(np.argmin(np.abs(run.arclength - run.length / 2)))


def _dense_path(run) -> tuple[np.ndarray, np.ndarray]:
    """(t, xy) of the trail's point: the time series' rows where it has them, else the frames."""
    j = _trail_node(run)
    if run.support == "cantilever" and _has(run, "tip_x", "tip_y"):
        return run.series["t"], np.column_stack([run.series["tip_x"], run.series["tip_y"]])
    if run.support == "arch" and _has(run, "Ym"):
        t = run.series["t"]
        x = np.interp(t, run.t, run.xy[:, j, 0])  # (x moves little: between frames, linear)
        return t, np.column_stack([x, run.length * run.series["Ym"]])
    return run.t, run.xy[:, j, :]


class Trail:
    """The trail's line, one mesh updated in place."""

    def __init__(self, scene):
        self.scene, self.mesh = scene, None

    def draw(self, k: int) -> None:
        """Draw the trail up to frame k."""
        import pyvista as pv

        scene = self.scene
        p = trail_path(scene.run, k, scene.lab)
        if len(p) < 2:  # (a line needs two points: repeat the one there is)
            p = np.vstack([p, p])
        pts = np.column_stack([p, np.full(len(p), 0.5 * scene.run.width + 1e-4)])  # above
        if self.mesh is None:
            self.mesh = pv.lines_from_points(pts)
            # faint by its colour, not by opacity: a translucent actor costs a depth-peeling
            # pass per frame (+50 ms at 960x540 in software OpenGL)
            actor = scene.plotter.add_mesh(
                self.mesh, color=TRAIL_COLOUR, line_width=1.5, lighting=False
            )
            if scene.inset is not None:
                scene.inset.renderer.AddActor(actor)
        else:
            self.mesh.points = pts
            self.mesh.lines = np.concatenate([[len(pts)], np.arange(len(pts))])


def panel_marks(run, panel: str) -> list[tuple[str, float]]:
    """(label, abscissa) of the events to mark on the Ym panel, from the run's summary.

    A cantilever's buckling onset (and a transient first crossing apart, if its first
    crossing was one); an arch's snap (its first entry into the other well).
    """
    s, key = run.summary, "t" if panel == "t" else "Omega"
    marks = []
    if run.support == "arch":
        if s.get("t_snap") is not None:
            marks.append(("snap", _at(run, s["t_snap"], key)))
        return marks
    if s.get("onset") == "transient" and s.get(f"{key}_c") is not None:
        marks.append(("transient crossing", float(s[f"{key}_c"])))
        if s.get(f"{key}_c_buckling") is not None:
            marks.append(("buckling onset", float(s[f"{key}_c_buckling"])))
    elif s.get(f"{key}_c") is not None:
        marks.append(("onset", float(s[f"{key}_c"])))
    return marks


def _at(run, t: float, key: str) -> float:
    return float(t) if key == "t" else float(np.interp(t, run.series["t"], run.series["Omega"]))


class Panel:
    """Ym against t or Omega, drawn up to the current frame, with the run's events marked."""

    def __init__(self, scene, pv, panel: str):
        run, pl = scene.run, scene.plotter
        ts = run.series
        self.x, self.y = (ts["t"] if panel == "t" else ts["Omega"]), ts["Ym"]
        x, y = self.x, self.y
        pl.subplot(0, 1)
        pl.renderer.set_background("white")
        chart = pv.Chart2D()
        lo, hi = float(y.min()), float(y.max())
        if run.support == "cantilever":  # the onset threshold, on the scale
            lo, hi = min(lo, -ONSET_THRESHOLD), max(hi, ONSET_THRESHOLD)
        pad = 0.05 * (hi - lo or 1.0)
        chart.line(x, y, color=(0.78, 0.78, 0.78), width=1.0)
        if run.support == "cantilever":
            for sign in (1.0, -1.0):
                chart.line(
                    x[[0, -1]],
                    [sign * ONSET_THRESHOLD] * 2,
                    color=(0.55, 0.55, 0.55),
                    width=1.0,
                    style=":",
                )
        for (label, xm), col in zip(panel_marks(run, panel), _MARK_COLOURS, strict=False):
            chart.line(
                [xm, xm],
                [lo - pad, hi + pad],
                color=col,
                width=1.5,
                style="--",
                label=f"{label}: {xm:.3g} {'s' if panel == 't' else 'rad/s'}",
            )
        self.line = chart.line(x[:1], y[:1], color=(0.13, 0.36, 0.68), width=2.5)
        self.dot = chart.scatter(x[:1], y[:1], color=(0.8, 0.15, 0.1), size=9, style="o")
        chart.x_label = "t [s]" if panel == "t" else "Ω [rad/s]"
        chart.y_label = "Ym = y(L/2)/L"
        for axis in (chart.x_axis, chart.y_axis):
            set_font((axis.GetTitleProperties(), axis.GetLabelProperties()), scene.font)
            axis.label_size = axis.tick_label_size = max(7, int(round(13 * scene.fs)))
        pad_x = 0.02 * (float(x.max() - x.min()) or 1.0)
        chart.x_range = [float(x.min()) - pad_x, float(x.max()) + pad_x]
        chart.y_range = [lo - pad, hi + pad]
        chart.legend_visible = bool(panel_marks(run, panel))
        chart.GetLegend().GetLabelProperties().SetFontSize(max(7, int(round(12 * scene.fs))))
        pl.add_chart(chart)
        pl.subplot(0, 0)
        self.scene = scene

    def draw(self, k: int) -> None:
        """Draw the curve up to frame k."""
        t = self.scene.run.series["t"]
        n = max(int(np.searchsorted(t, self.scene.run.t[k], side="right")), 1)
        self.line.update(self.x[:n], self.y[:n])
        self.dot.update(self.x[n - 1 : n], self.y[n - 1 : n])


_MARK_COLOURS = ((0.8, 0.15, 0.1), (0.1, 0.55, 0.2))
