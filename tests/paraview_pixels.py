"""Run by pvpython (tests/test_paraview.py): open_in_paraview.py's view, part by part, as PNGs.

    pvpython tests/paraview_pixels.py RUN_DIR OUT_DIR WIDTH HEIGHT

For every frame k: ``full_k.png`` (what the user sees) and ``norod_k.png`` (the same without the
rod); once, at the last frame: ``nobar.png`` (no scalar bar), ``notext.png`` (no stamp or title)
and ``noclamp.png`` (no clamps). ``frames.json``: the frame times and the colour range.
"""

import importlib.util
import json
import os
import sys

from paraview.simple import Render, SaveScreenshot

run, out, w, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
spec = importlib.util.spec_from_file_location("oip", os.path.join(run, "open_in_paraview.py"))
oip = importlib.util.module_from_spec(spec)
spec.loader.exec_module(oip)
view = oip.View(run, "tension", [w, h])


def shot(name):
    Render(view.view)
    SaveScreenshot(os.path.join(out, name), view.view, ImageResolution=[w, h])


def without(displays, name):
    for d in displays:
        d.Visibility = 0
    shot(name)
    for d in displays:
        d.Visibility = 1


for k, t in enumerate(view.times):
    view.show(t)
    shot(f"full_{k}.png")
    without([view.display], f"norod_{k}.png")
without([view.bar], "nobar.png")
without([view.stamp_display, view.title_display], "notext.png")
without(view.clamp_displays, "noclamp.png")
lut = view.pv.GetColorTransferFunction("tension")
with open(os.path.join(out, "frames.json"), "w") as f:
    json.dump({"times": list(view.times), "range": [lut.RGBPoints[0], lut.RGBPoints[-4]]}, f)
