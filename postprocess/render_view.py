"""The geometry and the look of ``gyrorod render``'s pictures: colours, the strip, the camera, text.

:class:`ViewMapping` maps a world point to its pixel (the camera is a parallel projection, so
lengths in the image are to scale); :func:`strip_points` builds the rod's strip; :func:`fit_box`
and :func:`set_camera` put a box of the world into a region of a viewport; :class:`Caption` is a
text that shrinks (and then wraps) until it fits the width it is given, and reports its box.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BACKGROUND = "#1f2630"  # dark, so every colour of the (diverging) map stands out, grey too
FOREGROUND = "#e8e8e8"  # text, scale bar
CLAMP_COLOUR = "#7d8794"
ARM_COLOUR = "#4a5462"
TRAIL_COLOUR = "#8f7a45"  # a dim gold: faint on the dark background
INSET_BACKGROUND = "#2b3440"
CMAP = "coolwarm"
MIN_FONT_PX = 7  # captions shrink to this before they wrap


def headless_opengl() -> None:
    """Without a display, ask VTK for its EGL window first.

    VTK 9.4+ tries an X window first and, without an X server, logs "bad X server connection"
    on stderr before falling back to EGL; naming EGL skips the attempt (and its warning).
    """
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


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


def fit_box(box, safe_x, safe_y, view_size, tilt: float = 0.0, width: float = 0.0):
    """(centre, px per m) putting the world box (x0, x1, y0, y1) in the safe region.

    ``safe_x``, ``safe_y``: the region as fractions of the viewport (x from the left, y from
    the top); a tilted camera foreshortens y by cos(tilt) and shows the width b by sin(tilt).
    """
    x0, x1, y0, y1 = box
    c = math.cos(tilt)
    span_x = x1 - x0
    span_y = (y1 - y0) * c + width * math.sin(tilt)
    vw, vh = view_size
    fw, fh = safe_x[1] - safe_x[0], safe_y[1] - safe_y[0]
    k = min(fw * vw / span_x, fh * vh / max(span_y, 1e-9))
    # the safe region's centre is not the viewport's: shift the camera so that the box's
    # centre lands on it
    sx, sy = 0.5 * sum(safe_x), 0.5 * sum(safe_y)
    cx = 0.5 * (x0 + x1) - (sx - 0.5) * vw / k
    cy = 0.5 * (y0 + y1) - (sy - 0.5) * vh / (k * c)
    return (cx, cy), k


def set_camera(camera, centre, k: float, view_h: int, tilt: float = 0.0) -> None:
    """A parallel camera over ``centre`` at ``k`` px per m, tilted about x by ``tilt``."""
    cx, cy = centre
    c, s = math.cos(tilt), math.sin(tilt)
    d = 10.0
    camera.SetFocalPoint(cx, cy, 0.0)
    camera.SetPosition(cx, cy - d * s, d * c)
    camera.SetViewUp(0.0, c, s)
    camera.ParallelProjectionOn()
    camera.SetParallelScale(0.5 * view_h / k)
    camera.SetClippingRange(0.1 * d, 10.0 * d)


def font_file() -> str | None:
    """A TrueType font with Greek letters (VTK's built-in fonts have none): matplotlib's."""
    try:
        import matplotlib

        path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        return str(path) if path.exists() else None
    except ImportError:  # pragma: no cover
        return None


def set_font(props, font: str | None) -> None:
    """Use the TrueType file ``font`` for VTK text properties (VTK's own fonts lack Greek)."""
    if font:
        for prop in props:
            prop.SetFontFamily(4)  # VTK_FONT_FILE
            prop.SetFontFile(font)


def rgb(color) -> tuple[float, float, float]:
    """A colour name or hex string as VTK's (r, g, b) in [0, 1]."""
    import pyvista as pv

    return pv.Color(color).float_rgb


def headlight():
    """A light that moves with the camera."""
    from vtkmodules.vtkRenderingCore import vtkLight

    light = vtkLight()
    light.SetLightTypeToHeadlight()
    return light


class Caption:
    """A 2D text of a renderer that fits its width: it shrinks, then wraps at '; ' or ', '.

    Args:
        renderer: the VTK renderer it belongs to (its position is in that renderer's
            viewport, in pixels from the bottom left).
        text: the text; position: (x, y) of its bottom left (``top=True``: its top left) in
            pixels.
        size: the font size in pixels it would like; width: the pixels it may take.
        font: a TrueType file or None.
        viewport: (left, bottom) of the renderer's viewport in image pixels, for :meth:`box`.
        top: anchor the text at its top (more lines grow downwards).
    """

    def __init__(self, renderer, text, position, size, width, font, viewport=(0, 0), top=False):
        from vtkmodules.vtkRenderingCore import vtkTextActor

        self.renderer, self.width, self.viewport = renderer, max(int(width), 8), viewport
        self.size = max(int(round(size)), MIN_FONT_PX)
        self.actor = vtkTextActor()
        self.actor.SetPosition(*position)
        prop = self.actor.GetTextProperty()
        prop.SetColor(*rgb(FOREGROUND))
        if top:
            prop.SetVerticalJustificationToTop()
        set_font((prop,), font)
        renderer.AddViewProp(self.actor)
        self.set(text)

    def _bounds(self) -> list[float]:
        bb = [0.0] * 4  # (x0, x1, y0, y1) relative to the actor's position
        self.actor.GetBoundingBox(self.renderer, bb)
        return bb

    def set(self, text) -> None:
        """Show ``text`` (or the first of a list of ever shorter texts that fits the width).

        Each text on one line down to 80 % of the wanted size, then wrapped (after '; ', then
        ', ') down to :data:`MIN_FONT_PX`; the last form is kept if nothing fits.
        """
        texts = [text] if isinstance(text, str) else list(text)
        forms = [lines for t in texts for lines in _wrappings(t)]
        for i, lines in enumerate(forms):
            floor = MIN_FONT_PX if i == len(forms) - 1 else max(MIN_FONT_PX, 0.8 * self.size)
            if self._fit("\n".join(lines), floor):
                return

    def _fit(self, text: str, floor: float) -> bool:
        prop = self.actor.GetTextProperty()
        self.actor.SetInput(text)
        size = self.size
        while True:
            prop.SetFontSize(size)
            bb = self._bounds()
            if bb[1] - bb[0] <= self.width:
                return True
            if size - 1 < floor:
                return False
            size -= 1

    def box(self, image_height: int) -> tuple[float, float, float, float]:
        """(left, top, right, bottom) in image pixels (rows from the top)."""
        bb = self._bounds()
        x, y = self.actor.GetPosition()
        x, y = self.viewport[0] + x, self.viewport[1] + y
        return (x + bb[0], image_height - (y + bb[3]), x + bb[1], image_height - (y + bb[2]))


def _wrappings(text: str):
    """The text on one line, then split after each '; ', then after each ', ' too."""
    yield [text]
    lines = [text]
    for sep in ("; ", ", "):
        finer = [q for line in lines for q in _split_after(line, sep)]
        if len(finer) > len(lines):
            yield finer
        lines = finer


def _split_after(line: str, sep: str) -> list[str]:
    parts = [p.strip() for p in line.split(sep)]
    return [p + sep.rstrip() for p in parts[:-1]] + [parts[-1]]
