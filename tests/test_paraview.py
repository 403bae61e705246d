"""ParaView itself opens a run: pvpython renders ``open_in_paraview.py``'s view, checked by pixels.

Skipped, saying why, where pvpython cannot run (not installed, or no display and no Xvfb):
``.ci/run`` installs Debian's ``paraview`` and ``xvfb``. The rod's pixels are the difference
between the view and the same view without the rod, so colours and lighting do not matter.
"""

import json
import math
import shutil
import subprocess
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import tomli_w
from render_runs import short_run

from postprocess.io import write_summary
from postprocess.paraview import (
    SCRIPT_NAME,
    pvpython,
    run_script,
    virtual_display,
    write_paraview_script,
)
from postprocess.vtu import PVDWriter, read_pvd

PV, WHY = pvpython()
pytestmark = pytest.mark.skipif(PV is None, reason=f"ParaView's pvpython cannot run: {WHY}")
HELPER = Path(__file__).with_name("paraview_pixels.py")
L, R, B_WIDTH, H, EI = 0.04, 0.35, 0.01, 0.00185, 1e-5
CURLS = (0.0, 1.0, 2.0, 3.0, 4.0)  # the tangent turns by this much [rad] from the clamp
SIZE = (480, 272)


@pytest.fixture(scope="module", autouse=True)
def display():
    """One private X server for the module's ParaView processes (none where DISPLAY is set):
    ``xvfb-run -a`` per process races with concurrent ones for a display number."""
    with virtual_display() as name, pytest.MonkeyPatch.context() as mp:
        mp.setenv("DISPLAY", name)
        yield name


def curling_run(d: Path, support: str = "cantilever") -> Path:
    """A run whose first frame is straight and whose later ones curl up (theta = a (1 - S)).

    A camera fitted to the first frame would lose the rest; the rod keeps its length and
    thickness, so its area in the picture is the same in every frame.
    """
    d.mkdir(parents=True)
    scene = {"geometry": {"length": L, "width": B_WIDTH, "radius": R, "thickness": H}}
    scene["support"] = {"kind": support}
    (d / "scene.toml").write_text(tomli_w.dumps(scene))
    n = 81
    S = np.linspace(0.0, 1.0, n)
    pvd = PVDWriter(d, L, R, EI)
    for k, a in enumerate(CURLS):
        theta = a * (1.0 - S)
        # X(S) = 1 - int_S^1 cos(theta), Y(S) = -int_S^1 sin(theta) (trapezium rule)
        c, s = np.cos(theta), np.sin(theta)
        tail = lambda f: np.concatenate([np.cumsum(0.5 * (f[1:] + f[:-1])[::-1])[::-1], [0]])  # noqa: E731
        X, Y = 1.0 - tail(c) / (n - 1), -tail(s) / (n - 1)
        NX = np.linspace(-1.0, 2.0, n) * (k + 1)  # a signed tension
        pvd.write(
            0.1 * k,
            S,
            X,
            Y,
            theta,
            NX,
            0 * S,
            width=B_WIDTH,
            thickness=H,
            omega=2.0 * k,
            domega=1.0,
            phi=0.0,
        )
    write_summary(d / "summary.json", {"scene": "curling", "solver": "none", "complete": True})
    write_paraview_script(d)
    return d


def pixels(run: Path, out: Path, size=SIZE) -> dict:
    out.mkdir()
    proc = subprocess.run(
        [*PV, str(HELPER), str(run), str(out), *map(str, size)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads((out / "frames.json").read_text())
    img = {p.stem: iio.imread(p)[..., :3].astype(int) for p in out.glob("*.png")}
    return {"img": img, **info}


def changed(a, b) -> np.ndarray:
    return np.abs(a - b).max(axis=-1) > 8


def box(mask) -> tuple[int, int, int, int]:
    rows, cols = np.nonzero(mask)
    return rows.min(), rows.max(), cols.min(), cols.max()


def overlaps(a, b, pad=2) -> bool:
    return not (a[1] + pad < b[0] or b[1] + pad < a[0] or a[3] + pad < b[2] or b[3] + pad < a[2])


@pytest.mark.parametrize("support", ["cantilever", "arch"])
def test_rod_is_inside_the_view_at_every_frame_and_clear_of_bar_and_text(tmp_path, support):
    run = curling_run(tmp_path / "run", support)
    px = pixels(run, tmp_path / "png")
    img, n = px["img"], len(CURLS)
    assert len(px["times"]) == n
    w = SIZE[0]
    last = img[f"full_{n - 1}"]
    bar = box(changed(last, img["nobar"]))
    text = changed(last, img["notext"])
    clamps = changed(last, img["noclamp"])
    assert bar[2] > 0.8 * w  # the scalar bar at the right
    areas = []
    for k in range(n):
        rod = changed(img[f"full_{k}"], img[f"norod_{k}"])
        assert rod.sum() > 200, k
        # inside the frame: no rod pixel on (or next to) the border
        assert not (rod[:2].any() or rod[-2:].any() or rod[:, :2].any() or rod[:, -2:].any()), k
        assert not overlaps(box(rod), bar), (k, box(rod), bar)
        assert not (rod & text).any(), k
        areas.append(rod.sum())
    # the same rod in every frame: its area is kept (a clipped frame would lose some); the
    # straight frame is its length times its thickness in pixels
    assert max(areas) / min(areas) < 1.15, areas
    # the clamp(s): one block at the outer end, two for an arch, inside the frame too
    from scipy.ndimage import label

    parts, n_parts = label(clamps)
    blocks = [i for i in range(1, n_parts + 1) if (parts == i).sum() > 50]  # (not edge specks)
    assert len(blocks) == (2 if support == "arch" else 1)
    assert not (clamps[0].any() or clamps[-1].any() or clamps[:, 0].any() or clamps[:, -1].any())
    # the colour range is symmetric and spans the largest |tension| of the run
    lo, hi = px["range"]
    assert lo == pytest.approx(-hi) and hi == pytest.approx(2.0 * n * EI / L**2, rel=1e-6)


def test_thickness_in_the_picture_is_the_rods(tmp_path):
    """The strip is h thick: in the straight frame the rod is L long and h thick in pixels,
    in the ratio L/h (a 4-px line would not be)."""
    run = curling_run(tmp_path / "run")
    img = pixels(run, tmp_path / "png", size=(960, 544))["img"]
    rod = changed(img["full_0"], img["norod_0"])
    per_column = rod.sum(axis=0)
    length_px, thick_px = np.count_nonzero(per_column), np.median(per_column[per_column > 0])
    assert length_px / thick_px == pytest.approx(L / H, rel=0.08), (length_px, thick_px)


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """A short real run with VTU frames, promoted from its staging directory."""
    out = short_run(tmp_path_factory.mktemp("pv") / "run", ("timeseries", "vtu"))
    assert not out.with_name("run.partial").exists() and (out / SCRIPT_NAME).exists()
    return out


def test_screenshot_and_movie_headless_from_anywhere(real_run, tmp_path):
    png, movie = tmp_path / "a" / "rod.png", tmp_path / "m" / "rod.png"
    proc = run_script(real_run, "--screenshot", str(png), "--size", "320x192", "--time", "0.1")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert iio.imread(png).shape[:2] == (192, 320)
    proc = run_script(real_run, "--movie", str(movie), "--size", "320x192")
    assert proc.returncode == 0, proc.stderr[-2000:]
    frames = sorted(movie.parent.glob("rod.*.png"))
    assert len(frames) == len(read_pvd(real_run)) == 6
    assert not np.array_equal(iio.imread(frames[0]), iio.imread(frames[-1]))


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--screenshot", "x.png", "--time", "99"], "--time: 99 is outside the run's frames"),
        (["--field", "stress"], "--field: 'stress' is not one of"),
        (["--movie", "x.mp4"], "must end in .avi, .ogv or .png"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(real_run, tmp_path, args, fragment):
    proc = run_script(real_run, *[str(tmp_path / a) if a.endswith(".png") else a for a in args])
    assert proc.returncode == 2
    assert fragment in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_run_script_without___file___finds_the_promoted_run(real_run, tmp_path):
    """ParaView's Run Script may give no __file__; the script was written in DIR.partial, which
    is gone after the run completed: it must find DIR."""
    written = json_run(real_run)["written_in"]
    assert written.endswith("run.partial") and not Path(written).exists()
    runner = tmp_path / "runner.py"
    png = tmp_path / "gui.png"
    runner.write_text(
        "import sys\n"
        f"sys.argv = ['paraview', '--screenshot', {str(png)!r}, '--size', '320x192']\n"
        f"code = compile(open({str(real_run / SCRIPT_NAME)!r}).read(), 'Run Script', 'exec')\n"
        "exec(code, {'__name__': '__main__'})\n"
    )
    proc = subprocess.run(
        [*PV, str(runner)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert iio.imread(png).shape[:2] == (192, 320)


def json_run(run: Path) -> dict:
    """The RUN settings the script was written with."""
    import ast

    tree = ast.parse((run / SCRIPT_NAME).read_text())
    node = next(
        n
        for n in tree.body
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "RUN"
    )
    return ast.literal_eval(node.value)


def test_the_colour_range_covers_the_run(real_run, tmp_path):
    """The symmetric range is the largest |tension| over every frame, not the first's."""
    import meshio

    px = pixels(real_run, tmp_path / "png", size=(320, 192))
    vmax = max(np.abs(meshio.read(p).point_data["tension"]).max() for _, p in read_pvd(real_run))
    assert px["range"] == pytest.approx([-vmax, vmax], rel=1e-6)
    assert math.isfinite(vmax) and vmax > 0


@pytest.mark.skipif(shutil.which("paraview") is None, reason="no paraview GUI executable")
def test_the_gui_runs_the_script(real_run, tmp_path):
    """``paraview --script=open_in_paraview.py``: the GUI runs it as its Run Script does (no
    __file__, sys.argv == ['']) and shows the rod; the wrapper saves the GUI's view and quits."""
    png = tmp_path / "gui.png"
    wrapper = tmp_path / "wrapper.py"
    wrapper.write_text(
        f"code = compile(open({str(real_run / SCRIPT_NAME)!r}).read(), 'Run Script', 'exec')\n"
        "exec(code, {'__name__': '__main__'})\n"
        "from paraview.simple import GetActiveView, SaveScreenshot\n"
        f"SaveScreenshot({str(png)!r}, GetActiveView(), ImageResolution=[640, 360])\n"
        "import os\n"
        "os._exit(0)\n"
    )
    proc = subprocess.run(
        [shutil.which("paraview"), "--dr", f"--script={wrapper}"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 0 and png.exists(), proc.stderr[-2000:]
    img = iio.imread(png)[..., :3].astype(int)
    background = np.array([31, 38, 48])  # the script's background: the GUI took its view
    drawn = np.abs(img - background).max(axis=-1) > 8
    assert drawn.sum() > 2000
