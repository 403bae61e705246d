"""A one-step ParaView view of a run: ``open_in_paraview.py`` written next to ``rod.pvd``.

``pvpython open_in_paraview.py`` (or ParaView's *View > Python Shell > Run Script*, or
``paraview --script=open_in_paraview.py``) opens the collection, warps it by ``displacement``,
colours it by ``tension`` with a scalar bar, and adds a time annotation with Omega and dOmega/dt
from each frame's field data. ParaView is not needed to write the script; the tests check that
it compiles and that every array it names is in the frames a real run writes.
"""

from __future__ import annotations

from pathlib import Path

from postprocess.io import atomic_write_text

SCRIPT_NAME = "open_in_paraview.py"
POINT_ARRAYS = ("displacement", "tension")
"""Point-data arrays the script uses (warp vector, colour)."""
FIELD_ARRAYS = ("Omega", "dOmega")
"""Field-data arrays the script's annotation uses (besides ParaView's own t_value)."""

_TEMPLATE = '''\
"""Open this run in ParaView: pvpython {script}   (or paraview --script={script}).

Written by gyrorod next to rod.pvd. Warp By Vector on 'displacement' puts the reference line on
the computed centreline; colour by 'tension' [N]; the stamp shows t, Omega and dOmega/dt from the
frames' field data. The section's 'width' and 'thickness' [m] are point data too (Tube/Ribbon);
rod_lab.pvd (output.fields 'vtu_lab') has the lab-frame positions and needs no warp.
"""
import os

from paraview.simple import (ColorBy, GetActiveViewOrCreate, GetAnimationScene, PVDReader,
                             PythonAnnotation, Render, ResetCamera, Show, WarpByVector)

WARP_VECTOR = {warp!r}
COLOUR = {colour!r}
try:
    HERE = os.path.dirname(os.path.abspath(__file__))
except NameError:  # ParaView's Run Script may not define __file__
    HERE = {here!r}

rod = PVDReader(registrationName="rod.pvd", FileName=os.path.join(HERE, "rod.pvd"))
GetAnimationScene().UpdateAnimationUsingDataTimeSteps()
warped = WarpByVector(registrationName="deformed", Input=rod)
warped.Vectors = ["POINTS", WARP_VECTOR]
warped.ScaleFactor = 1.0
view = GetActiveViewOrCreate("RenderView")
shown = Show(warped, view)
shown.LineWidth = 4.0
ColorBy(shown, ("POINTS", COLOUR))
shown.RescaleTransferFunctionToDataRangeOverTime()
shown.SetScalarBarVisibility(view, True)
stamp = PythonAnnotation(registrationName="stamp", Input=rod)
stamp.ArrayAssociation = "Field Data"
stamp.Expression = ("'t = %.3f s   Omega = %.3f rad/s   dOmega/dt = %.3f rad/s^2' "
                    "% (t_value, {omega}[0], {domega}[0])")
Show(stamp, view)
view.InteractionMode = "2D"
view.CameraPosition = [{cx!r}, 0.0, 1.0]
view.CameraFocalPoint = [{cx!r}, 0.0, 0.0]
view.CameraViewUp = [0.0, 1.0, 0.0]
ResetCamera(view)
Render(view)
'''


def script_text(directory: Path, centre_x: float = 0.0) -> str:
    """The pvpython script for the run in ``directory``, the camera over x = centre_x [m]."""
    warp, colour = POINT_ARRAYS
    omega, domega = FIELD_ARRAYS
    return _TEMPLATE.format(
        script=SCRIPT_NAME,
        warp=warp,
        colour=colour,
        omega=omega,
        domega=domega,
        here=str(Path(directory).resolve()),
        cx=float(centre_x),
    )


def write_paraview_script(directory: Path, centre_x: float = 0.0) -> Path:
    """Write ``DIR/open_in_paraview.py`` (camera over x = centre_x [m]); returns its path."""
    path = Path(directory) / SCRIPT_NAME
    atomic_write_text(path, script_text(directory, centre_x))
    return path


def preview(run_dir, out, size=(720, 360), frame: int = -1) -> Path:
    """Draw with pyvista what the script shows in ParaView (a stand-in: ParaView is not needed).

    The last frame (or ``frame``) of ``rod.pvd``, warped by ``displacement``, coloured by
    ``tension``, with the script's annotation text; labelled as a stand-in. The README's picture.
    """
    import pyvista as pv

    from postprocess.vtu import read_pvd

    run_dir = Path(run_dir)
    t, path = read_pvd(run_dir)[frame]
    mesh = pv.read(path)
    warp, colour = POINT_ARRAYS
    omega, domega = (float(mesh.field_data[k][0]) for k in FIELD_ARRAYS)
    warped = mesh.warp_by_vector(warp, factor=1.0)
    pl = pv.Plotter(off_screen=True, window_size=list(size))
    pl.set_background("#32343d")  # ParaView's default background
    pl.add_mesh(
        warped,
        scalars=colour,
        line_width=4,
        cmap="coolwarm",
        scalar_bar_args=dict(title=colour, color="white"),
    )
    pl.add_text(
        f"t = {t:.3f} s   Omega = {omega:.3f} rad/s   dOmega/dt = {domega:.3f} rad/s^2",
        position="upper_left",
        font_size=10,
        color="white",
    )
    pl.add_text(
        "pyvista stand-in for the view open_in_paraview.py sets up in ParaView",
        position="lower_right",
        font_size=7,
        color="#b0b0b0",
    )
    pl.view_xy()
    pl.enable_parallel_projection()
    pl.reset_camera(bounds=warped.bounds)
    pl.camera.zoom(0.8)
    out = Path(out)
    pl.screenshot(str(out))
    pl.close()
    return out


if __name__ == "__main__":  # python -m postprocess.paraview RUN_DIR OUT.png
    import sys

    print(preview(sys.argv[1], sys.argv[2]))
