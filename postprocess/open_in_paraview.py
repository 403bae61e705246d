"""Open a gyrorod run in ParaView: the rod as a strip of its width and thickness, with its clamps.

gyrorod copies this file next to ``rod.pvd`` as ``open_in_paraview.py``; run it there with

    pvpython open_in_paraview.py                    # an interactive window ('q' quits)
    paraview --script=open_in_paraview.py           # in the ParaView GUI
    xvfb-run -a pvpython open_in_paraview.py --screenshot rod.png [--time 1.5|end]
    xvfb-run -a pvpython open_in_paraview.py --movie rod.ogv [--fps 25]   # .avi, .ogv, .png

(``xvfb-run`` only where there is no display; pvpython without one crashes in VTK's X window.)
``--field`` picks the colour (tension, bending_moment, curvature, theta), ``--size WxH`` the
image. The pipeline: ``rod.pvd`` -> *Warp By Vector* on ``displacement`` (the reference line to
the computed centreline) -> a *Programmable Filter* that builds the strip of width b (out of the
plane) and thickness h(s) (in the plane) from the frames' ``width``, ``thickness`` and ``theta``
point data; the clamps are boxes at the clamped end(s). The colour range is symmetric about 0
over the whole run, on a diverging map; the camera (a parallel projection looking down the
rotation axis, x radial, y up) fits the rod's bounds over every frame. The stamp gives t, Omega
and dOmega/dt from the frames' field data. ParaView 5.10 or later.
"""

import argparse
import builtins  # (ParaView runs a Programmable Filter in __main__: it rebinds max, min, abs, sum)
import os
import sys

RUN = {}  # the run's settings: gyrorod writes them here when it copies this file

# the part of the view the rod is fitted into (fractions of the width and height): room above
# for the stamp and at the right for the scalar bar
SAFE_X, SAFE_Y = (0.03, 0.80), (0.10, 0.84)
BAR_X, BAR_Y, BAR_LENGTH = 0.86, 0.15, 0.65
BACKGROUND = [0.12, 0.15, 0.19]
CLAMP_COLOUR = [0.49, 0.53, 0.58]

STRIP_SCRIPT = """
import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray
from vtkmodules.vtkCommonDataModel import VTK_HEXAHEDRON, vtkCellArray

src = inputs[0]
o = np.argsort(np.asarray(src.PointData["arclength"]))
p = np.asarray(src.Points)[o]
th = np.asarray(src.PointData["theta"])[o]
h = np.asarray(src.PointData["thickness"])[o]
b = float(np.asarray(src.PointData["width"])[0])
n = np.column_stack([-np.sin(th), np.cos(th), 0.0 * th]) * (0.5 * h)[:, None]
z = np.array([0.0, 0.0, 0.5 * b])
m = len(o)
output.Points = np.concatenate([p - n - z, p + n - z, p + n + z, p - n + z])
i = np.arange(m - 1)
hexes = np.column_stack([np.full(m - 1, 8)] + [c * m + i for c in range(4)]
                        + [c * m + i + 1 for c in range(4)])
cells = vtkCellArray()
cells.SetCells(m - 1, numpy_to_vtkIdTypeArray(hexes.ravel().astype(np.int64), deep=True))
self.GetOutput().SetCells(VTK_HEXAHEDRON, cells)
for name in src.PointData.keys():
    a = np.asarray(src.PointData[name])[o]
    output.PointData.append(np.concatenate([a] * 4), name)
"""


def fail(message, status=2):
    """One line on stderr and exit (2: bad input, 1: ParaView failed)."""
    print(f"open_in_paraview.py: error: {message}", file=sys.stderr)
    raise SystemExit(status)


def run_directory():
    """The directory holding ``rod.pvd``: this script's, wherever the run directory now is.

    ParaView's *Run Script* may not define ``__file__``; then the command line's script path,
    the working directory, and the directory the run was written in (its staging name
    ``DIR.partial`` becomes ``DIR`` when the run completes) are tried in turn.
    """
    where = []
    try:
        where.append(os.path.dirname(os.path.abspath(__file__)))
    except NameError:
        pass
    if sys.argv and sys.argv[0].endswith(".py"):
        where.append(os.path.dirname(os.path.abspath(sys.argv[0])))
    where.append(os.getcwd())
    written = RUN.get("written_in", "")
    if written:
        where += [written, written[: -len(".partial")] if written.endswith(".partial") else ""]
    for d in where:
        if d and os.path.isfile(os.path.join(d, "rod.pvd")):
            return d
    fail("no rod.pvd found; looked in " + ", ".join(where))


def parse_args(argv):
    """The options (an interactive view without any); bad values exit 2 with one line."""
    fields = RUN.get("fields") or {"tension": ["tension", "N"]}
    ap = argparse.ArgumentParser(
        prog="open_in_paraview.py", description="Open this gyrorod run in ParaView."
    )
    ap.add_argument("--field", default="tension", help="colour: " + ", ".join(fields))
    ap.add_argument("--screenshot", metavar="PNG", help="write a PNG of one frame and exit")
    ap.add_argument("--time", default="end", help="the screenshot's time in s, or end")
    ap.add_argument("--movie", metavar="FILE", help="write every frame (.avi, .ogv, .png) and exit")
    ap.add_argument("--fps", type=float, default=25.0, help="movie frames per second")
    ap.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT in pixels")
    args = ap.parse_args(argv)
    if args.field not in fields:
        ap.error(f"--field: {args.field!r} is not one of " + ", ".join(fields))
    try:
        args.size = [int(v) for v in args.size.lower().split("x")]
    except ValueError:
        ap.error(f"--size: {args.size!r} is not WIDTHxHEIGHT")
    if len(args.size) != 2 or not builtins.all(64 <= v <= 8192 for v in args.size):
        ap.error("--size: each side must be 64 to 8192 pixels")
    if args.movie and os.path.splitext(args.movie)[1].lower() not in (".avi", ".ogv", ".png"):
        ap.error(f"--movie: {args.movie!r} must end in .avi, .ogv or .png")
    if not 0 < args.fps <= 120:
        ap.error(f"--fps: {args.fps!r} is out of range; allowed (0, 120]")
    return args


def frame_times(directory):
    """The frame times [s] listed in ``rod.pvd`` (before any ParaView object exists)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(os.path.join(directory, "rod.pvd")).getroot()
        times = sorted(float(d.get("timestep", "nan")) for d in root.iter("DataSet"))
    except (OSError, ET.ParseError, ValueError) as exc:
        fail(f"{os.path.join(directory, 'rod.pvd')}: cannot be read ({exc})", status=1)
    if not times:
        fail(f"{os.path.join(directory, 'rod.pvd')}: no frames", status=1)
    return times


def pick_time(times, text):
    """The frame time nearest ``text`` (s, or 'end'); a time outside the run exits 2."""
    if text == "end":
        return times[-1]
    try:
        t = float(text)
    except ValueError:
        fail(f"--time: {text!r} is not a time in s or end")
    if not times[0] - 1e-9 <= t <= times[-1] + 1e-9:
        fail(f"--time: {text} is outside the run's frames [{times[0]:g}, {times[-1]:g}] s")
    return builtins.min(times, key=lambda v: builtins.abs(v - t))


def _run_name(directory):
    """'scene (solver)' from the run's summary.json, and whether it is interrupted."""
    import json

    try:
        with open(os.path.join(directory, "summary.json")) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return os.path.basename(directory)
    cut = "" if s.get("complete") else "; interrupted run"
    return f"{s.get('scene', os.path.basename(directory))} ({s.get('solver', '?')}){cut}"


class View:
    """The pipeline, displays and view of the run; ``show(t)`` sets the time."""

    def __init__(self, directory, field, size):
        import paraview.simple as pv

        self.pv, self.field = pv, field
        self.name = _run_name(directory)
        self.reader = pv.PVDReader(
            registrationName="rod.pvd", FileName=os.path.join(directory, "rod.pvd")
        )
        self.times = list(self.reader.TimestepValues) or [0.0]
        scene = pv.GetAnimationScene()
        scene.UpdateAnimationUsingDataTimeSteps()
        self.warp = pv.WarpByVector(registrationName="deformed", Input=self.reader)
        self.warp.Vectors = ["POINTS", "displacement"]
        self.strip = pv.ProgrammableFilter(registrationName="strip", Input=self.warp)
        self.strip.OutputDataSetType = "vtkUnstructuredGrid"
        self.strip.Script = STRIP_SCRIPT
        self.view = pv.GetActiveViewOrCreate("RenderView")
        if size is None:  # (the GUI's view: its size is the window's)
            size = list(self.view.ViewSize)
        self.view.ViewSize = list(size)
        self.view.UseColorPaletteForBackground = 0
        self.view.Background = BACKGROUND
        self.view.OrientationAxesVisibility = 0
        self.view.CameraParallelProjection = 1
        self.display = pv.Show(self.strip, self.view)
        self.clamp_displays = []
        self.clamps = [self._clamp(c, n) for n, c in enumerate(self._clamp_boxes())]
        bounds, vmax = self._over_time()
        self._colour(vmax)
        self._stamp()
        pv.Render(self.view)  # (ParaView resets the camera on a view's first render)
        self.fit(bounds, size)

    def _clamp_boxes(self):
        """(centre, lengths) of the clamp boxes, from the first frame.

        The outer end's, and an arch's inner end's too; the sizes are ``gyrorod render``'s.
        """
        from paraview import servermanager

        self.pv.UpdatePipeline(time=self.times[0], proxy=self.warp)
        data = servermanager.Fetch(self.warp)
        pts, pd = data.GetPoints(), data.GetPointData()
        s = [pd.GetArray("arclength").GetValue(i) for i in range(data.GetNumberOfPoints())]
        inner, outer = s.index(builtins.min(s)), s.index(builtins.max(s))
        length = s[outer] - s[inner]
        b = pd.GetArray("width").GetValue(0)
        h_end = pd.GetArray("thickness").GetValue(outer)
        cl, ch = 0.08 * length, builtins.max(5.0 * h_end, 0.12 * length)
        ends = [(pts.GetPoint(outer), 1.0)]
        if RUN.get("support") == "arch":
            ends.append((pts.GetPoint(inner), -1.0))
        return [([x + side * cl / 2, y, 0.0], [cl, ch, 1.3 * b]) for (x, y, _), side in ends]

    def _clamp(self, box, n):
        centre, lengths = box
        src = self.pv.Box(registrationName=f"clamp{n}", Center=centre)
        src.XLength, src.YLength, src.ZLength = lengths
        d = self.pv.Show(src, self.view)
        d.AmbientColor = d.DiffuseColor = CLAMP_COLOUR
        d.ColorArrayName = ["POINTS", ""]
        self.clamp_displays.append(d)
        return src

    def _over_time(self):
        """The rod's bounds over every frame (with the clamps) and max |field|.

        From the warped centreline, padded by the section (cheaper than the strip per frame).
        """
        pv = self.pv
        lo, hi, vmax = [float("inf")] * 3, [-float("inf")] * 3, 0.0
        for t in self.times:
            pv.UpdatePipeline(time=t, proxy=self.warp)
            b = self.warp.GetDataInformation().GetBounds()
            lo = [builtins.min(lo[i], b[2 * i]) for i in range(3)]
            hi = [builtins.max(hi[i], b[2 * i + 1]) for i in range(3)]
            r = self.warp.PointData[self.field].GetRange()
            vmax = builtins.max(vmax, builtins.abs(r[0]), builtins.abs(r[1]))
        pad = 0.5 * self.warp.PointData["thickness"].GetRange()[1]
        lo, hi = [v - pad for v in lo], [v + pad for v in hi]
        for c in self.clamps:
            b = c.GetDataInformation().GetBounds()
            lo = [builtins.min(lo[i], b[2 * i]) for i in range(3)]
            hi = [builtins.max(hi[i], b[2 * i + 1]) for i in range(3)]
        return (lo, hi), vmax

    def _colour(self, vmax):
        """The field on a diverging map, symmetric about 0, fixed over the run."""
        pv = self.pv
        pv.ColorBy(self.display, ("POINTS", self.field))
        lut = pv.GetColorTransferFunction(self.field)
        lut.ApplyPreset("Cool to Warm", True)
        lut.AutomaticRescaleRangeMode = "Never"
        vmax = vmax if vmax > 0 else 1.0
        lut.RescaleTransferFunction(-vmax, vmax)
        pv.GetOpacityTransferFunction(self.field).RescaleTransferFunction(-vmax, vmax)
        self.display.SetScalarBarVisibility(self.view, True)
        bar = pv.GetScalarBar(lut, self.view)
        label, unit = (RUN.get("fields") or {}).get(self.field, [self.field, ""])
        bar.Title = f"{label} [{unit}]" if unit else label
        bar.ComponentTitle = ""
        bar.WindowLocation = "Any Location"
        bar.Orientation = "Vertical"
        bar.Position = [BAR_X, BAR_Y]
        bar.ScalarBarLength = BAR_LENGTH
        bar.HorizontalTitle = 1  # (above the bar: a vertical title beside it runs off the view)
        bar.TitleJustification = "Left"
        bar.TitleFontSize = bar.LabelFontSize = self.font(16)
        bar.ScalarBarThickness = self.font(16)
        bar.RangeLabelFormat = "%-#.3g"
        bar.AutomaticLabelFormat = 0
        bar.LabelFormat = "%-#.2g"
        self.bar = bar

    def _stamp(self):
        pv = self.pv
        stamp = pv.PythonAnnotation(registrationName="stamp", Input=self.reader)
        stamp.ArrayAssociation = "Field Data"
        stamp.Expression = (
            "'t = %.3f s   Omega = %.2f rad/s   dOmega/dt = %.2f rad/s^2' "
            "% (t_value, Omega[0], dOmega[0])"
        )
        d = self.stamp_display = pv.Show(stamp, self.view)
        d.WindowLocation = "Upper Left Corner"
        d.FontSize = self.font(14)
        title = pv.Text(registrationName="title")
        title.Text = f"{self.name}, rotating frame: x radial (outward, to the right), y up"
        d = self.title_display = pv.Show(title, self.view)
        d.WindowLocation = "Lower Left Corner"
        d.FontSize = self.font(11)

    def font(self, size):
        """A font size scaled with the view (``size`` at 1280x720)."""
        w, h = self.view.ViewSize
        return builtins.max(6, int(round(size * (w * h / (1280.0 * 720.0)) ** 0.5)))

    def fit(self, bounds, size):
        """Camera down the z-axis fitting ``bounds`` into the view's safe region."""
        (x0, y0, _), (x1, y1, z1) = bounds
        w, h = size
        fw, fh = SAFE_X[1] - SAFE_X[0], SAFE_Y[1] - SAFE_Y[0]
        k = builtins.min(
            fw * w / builtins.max(x1 - x0, 1e-12), fh * h / builtins.max(y1 - y0, 1e-12)
        )  # px per m
        cx = 0.5 * (x0 + x1) - (0.5 * builtins.sum(SAFE_X) - 0.5) * w / k
        cy = 0.5 * (y0 + y1) - (0.5 * builtins.sum(SAFE_Y) - 0.5) * h / k
        d = 10.0 * builtins.max(x1 - x0, y1 - y0, z1)
        v = self.view
        v.CameraFocalPoint = [cx, cy, 0.0]
        v.CameraPosition = [cx, cy, d]
        v.CameraViewUp = [0.0, 1.0, 0.0]
        v.CameraParallelScale = 0.5 * h / k
        v.CenterOfRotation = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0]

    def show(self, t):
        """Show the frame at time ``t`` [s]."""
        self.pv.GetAnimationScene().AnimationTime = t
        self.view.ViewTime = t
        self.pv.Render(self.view)


def _written(path, what):
    """Exit 1 with one line unless ``path`` (a PNG series: its first image) was written."""
    stem, ext = os.path.splitext(path)
    if not (os.path.isfile(path) or os.path.isfile(f"{stem}.0000{ext}")):
        fail(f"ParaView wrote no {what} {path!r}", status=1)
    print(f"open_in_paraview.py: wrote {path}")


def main(argv=None):
    """Build the view; write the screenshot or movie asked for, or hand the view over."""
    import paraview

    # (ParaView 5.11's GUI runs a script with sys.argv == [''] and paraview.fromGUI unset)
    gui = bool(getattr(paraview, "fromGUI", False)) or sys.argv[:1] in ([], [""])
    args = parse_args([] if gui else (sys.argv[1:] if argv is None else argv))
    import paraview.simple as pv

    directory = run_directory()
    t_shot = pick_time(frame_times(directory), args.time) if args.screenshot else None
    v = View(directory, args.field, None if gui else args.size)
    for path in (args.screenshot, args.movie):
        if path:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if args.screenshot:
        v.show(t_shot)
        pv.SaveScreenshot(args.screenshot, v.view, ImageResolution=args.size)
        _written(args.screenshot, "screenshot")
    if args.movie:
        v.show(v.times[0])
        pv.SaveAnimation(args.movie, v.view, ImageResolution=args.size, FrameRate=int(args.fps))
        _written(args.movie, f"movie ({len(v.times)} frames)")
    if args.screenshot or args.movie:
        return v
    v.show(v.times[-1])
    if not gui:
        pv.Interact(v.view)
    return v


if __name__ == "__main__":
    main()
