"""Rendering with real off-screen pyvista: movies decode, the rod's pixels are where they must be.

The pixel tests use synthetic run directories written by the postprocess writers, so the shape,
the section and the arm angle are known exactly; the movie and ParaView tests use a real short
run. The camera is a parallel projection and ``ViewMapping`` says where a world point lands.
"""

import json
import math
import subprocess
import sys

import imageio.v3 as iio
import meshio
import numpy as np
import pytest
from render_runs import L, R, rod_mask, short_run, synthetic_run

from postprocess.io import TimeseriesWriter
from postprocess.paraview import FIELD_ARRAYS, POINT_ARRAYS, SCRIPT_NAME
from postprocess.render import RenderError, render_run
from postprocess.rundata import integrate_phi, load_run
from postprocess.vtu import read_pvd
from runs.cli import main

SIZE = (480, 272)


@pytest.fixture(scope="module", autouse=True)
def opengl():
    """Skip the module, saying why, where VTK cannot render off-screen."""
    import pyvista as pv

    try:
        pl = pv.Plotter(off_screen=True, window_size=[64, 64])
        pl.add_mesh(pv.Sphere())
        img = pl.screenshot(return_img=True)
        pl.close()
    except Exception as exc:  # noqa: BLE001 (any VTK/OpenGL failure means: cannot test here)
        pytest.skip(f"no off-screen OpenGL rendering available ({type(exc).__name__}: {exc})")
    assert img.shape[:2] == (64, 64)


def snapshot(run_dir, tmp_path, **kw) -> tuple[np.ndarray, object]:
    res = render_run(run_dir, tmp_path / "png", movie=False, size=SIZE, **kw)
    return [iio.imread(p) for p in res.snapshots], res


def test_rest_state_is_a_horizontal_strip_of_the_right_length(tmp_path):
    run = synthetic_run(tmp_path / "rest")
    (img,), res = snapshot(run, tmp_path, snapshots=("end",))
    m = res.mapping
    mask = rod_mask(img)
    rows, cols = np.nonzero(mask)
    assert mask.sum() > 100
    # where the mapping says the strip is: from x = R - L (free end) to x = R (the clamp)
    c0, r0 = m.to_pixel(R - L, 0.0)
    c1, _ = m.to_pixel(R, 0.0)
    assert abs(cols.min() - c0) <= 1.5 and abs(cols.max() + 1 - c1) <= 1.5
    assert abs((cols.max() + 1 - cols.min()) - L * m.px_per_m) <= 2.0
    # horizontal: every column of the strip has the same rows, centred on y = 0
    thickness_px = 0.00185 * m.px_per_m
    per_col = mask[:, cols.min() + 2 : cols.max() - 2].sum(axis=0)
    assert np.all(np.abs(per_col - thickness_px) <= 1.5), (per_col.min(), per_col.max())
    assert abs(0.5 * (rows.min() + rows.max() + 1) - r0) <= 1.0
    # the scale: the picture is to scale at the mapping's px per m (a sanity bound on it)
    assert 2000 < m.px_per_m < 20000


def test_tapered_rod_is_thinner_at_the_free_end(tmp_path):
    run = synthetic_run(tmp_path / "taper", thickness={"inner": 0.0012, "outer": 0.00185})
    assert np.allclose(load_run(run).thickness[[0, -1]], [0.0012, 0.00185])
    (img,), res = snapshot(run, tmp_path)
    m, mask = res.mapping, rod_mask(img)

    def px_thickness(x):
        col = int(m.to_pixel(x, 0.0)[0])
        return mask[:, col - 1 : col + 2].sum(axis=0).mean()

    free, clamp = px_thickness(R - 0.95 * L), px_thickness(R - 0.05 * L)
    assert free == pytest.approx((0.0012 + 0.05 * 0.00065) * m.px_per_m, abs=1.5)
    assert clamp == pytest.approx((0.00185 - 0.05 * 0.00065) * m.px_per_m, abs=1.5)
    assert clamp - free > 3.0  # visibly: the taper is ~6 px at this scale


def _angle_about_axis(mask, m) -> float:
    rows, cols = np.nonzero(mask)
    c0, r0 = m.to_pixel(0.0, 0.0)
    return math.atan2(-(rows.mean() + 0.5 - r0), cols.mean() + 0.5 - c0)


@pytest.mark.parametrize("phis", [(0.3, 1.3), (2.0, 4.5)])
def test_lab_frame_turns_the_rod_by_phi(tmp_path, phis):
    """The rod's image centroid turns about the axis by the difference of phi, and sits at phi:
    a sign error in phi (or a clockwise turn) fails both."""
    run = synthetic_run(tmp_path / "lab", phis=phis)
    imgs, res = snapshot(run, tmp_path, frame="lab", inset=False, snapshots=(0.0, 0.1))
    a = [_angle_about_axis(rod_mask(img), res.mapping) for img in imgs]
    for ak, phi in zip(a, phis, strict=True):
        assert math.remainder(ak - phi, 2 * math.pi) == pytest.approx(0.0, abs=0.03)
    turned = math.remainder(a[1] - a[0], 2 * math.pi)
    assert turned == pytest.approx(math.remainder(phis[1] - phis[0], 2 * math.pi), abs=0.03)


def test_lab_inset_shows_the_rod_turned_by_phi(tmp_path):
    """In the magnified inset (camera following the arm's end, not turning) the strip's long
    axis makes the angle phi with the image's x-axis, and lies where the inset mapping says."""
    phis = (0.4, 1.1)
    run = synthetic_run(tmp_path / "inset", phis=phis)
    imgs, res = snapshot(run, tmp_path, frame="lab", snapshots=(0.0, 0.1))
    for k, (img, phi) in enumerate(zip(imgs, phis, strict=True)):
        m = res.inset[k]
        left, top, w, h = m.viewport
        mask = np.zeros(img.shape[:2], bool)
        mask[top : top + h, left : left + w] = rod_mask(img)[top : top + h, left : left + w]
        rows, cols = np.nonzero(mask)
        x, y = cols + 0.5, -(rows + 0.5)
        cov = np.cov(np.vstack([x, y]))
        evals, evecs = np.linalg.eigh(cov)
        axis = math.atan2(evecs[1, -1], evecs[0, -1])
        assert math.remainder(axis - phi, math.pi) == pytest.approx(0.0, abs=0.03)
        # the centroid: the rod's middle (R - L/2, 0) turned by phi
        cc, rc = m.to_pixel(math.cos(phi) * (R - L / 2), math.sin(phi) * (R - L / 2))
        assert abs(cols.mean() + 0.5 - cc) <= 2.0 and abs(rows.mean() + 0.5 - rc) <= 2.0


def test_stamp_is_drawn_on_every_frame(tmp_path):
    run = synthetic_run(tmp_path / "stamp")
    (on,), _ = snapshot(run, tmp_path / "a")
    (off,), _ = snapshot(run, tmp_path / "b", stamp=False)
    top = slice(0, int(0.09 * SIZE[1]))
    differs = np.abs(on[top].astype(int) - off[top].astype(int)).sum(axis=-1) > 60
    assert differs.sum() > 100  # text pixels in the stamp's band
    assert np.array_equal(on[SIZE[1] // 2 :], off[SIZE[1] // 2 :])  # and nowhere else


def test_old_runs_without_phi_integrate_omega(tmp_path):
    """A run from before phi was an output (no column, no field data): phi from Omega."""
    alpha, n = 3.0, 21
    d = synthetic_run(tmp_path / "old", phis=[0.0] * n, with_loads=False)
    t = np.linspace(0.0, 2.0, 201)
    ts = TimeseriesWriter(d / "timeseries.csv", columns=("t", "Omega", "dOmega", "Ym"))
    for tk in t:
        ts.write({"t": tk, "Omega": alpha * tk, "dOmega": alpha, "Ym": 0.0})
    ts.close()
    run = load_run(d)
    assert run.phi_source == "integrated from Omega in timeseries.csv"
    assert np.allclose(run.phi, 0.5 * alpha * run.t**2, atol=1e-12)
    # the Hermite rule is exact for cubic Omega; the trapezium rule is not
    tt = np.linspace(0.0, 1.0, 11)
    assert np.abs(integrate_phi(tt, tt**3, 3 * tt**2) - tt**4 / 4).max() < 1e-15
    assert np.abs(integrate_phi(tt, tt**2) - tt**3 / 3).max() > 1e-4
    # and without a CSV either, the lab frame says what is missing
    (d / "timeseries.csv").unlink()
    with pytest.raises(RenderError, match="the lab frame needs the arm angle phi"):
        render_run(d, tmp_path / "x.gif", frame="lab")


def test_interrupted_run_renders_what_is_there(tmp_path):
    run = synthetic_run(tmp_path / "cut", phis=(0.0, 0.5, 1.0), complete=False)
    res = render_run(run, tmp_path / "cut.gif", size=SIZE, every=1)
    assert res.run.complete is False and res.frames == 3
    assert len(iio.imread(res.movie, index=None)) == 3


# --- a real run: movies, ParaView script, CLI ---------------------------------------------------


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    return short_run(tmp_path_factory.mktemp("real") / "run")


@pytest.mark.parametrize("suffix, every, frame", [(".gif", 2, "rotating"), (".mp4", 1, "lab")])
def test_movie_decodes_to_the_expected_number_of_frames(real_run, tmp_path, suffix, every, frame):
    n = len(read_pvd(real_run))
    assert n == 6  # 0, 0.04, ..., 0.2 s
    out = tmp_path / f"movie{suffix}"
    res = render_run(
        real_run, out, frame=frame, every=every, size=SIZE, fps=10, trail=True, panel="t"
    )
    frames = iio.imread(out, index=None)
    assert len(frames) == res.frames == math.ceil(n / every)
    assert frames[0].shape[:2] == (SIZE[1], SIZE[0])
    assert [p.name for p in res.snapshots] == [f"movie_t{0.2:.3f}s.png"]
    # successive frames differ (the stamp at least): the movie is not one picture repeated
    assert not np.array_equal(frames[0], frames[-1])


def test_every_field_renders_with_its_unit(real_run, tmp_path):
    for f in ("tension", "bending_moment", "curvature", "theta"):
        res = render_run(real_run, tmp_path / f, movie=False, field=f, size=(320, 192))
        assert res.snapshots[0].exists()


def test_paraview_script_compiles_and_names_only_arrays_the_frames_have(real_run):
    """Without ParaView: the script compiles and its arrays are in a real run's frames
    (tests/test_paraview.py runs it in ParaView)."""
    import ast

    path = real_run / SCRIPT_NAME
    compile(ast.parse(path.read_text()), str(path), "exec")
    mesh = meshio.read(read_pvd(real_run)[-1][1])
    assert set(POINT_ARRAYS) <= set(mesh.point_data)
    assert set(FIELD_ARRAYS) <= set(mesh.field_data)
    assert "RUN = {'support': 'cantilever'" in path.read_text()


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["render", "{tmp}/nowhere"], "no such directory"),
        (["render", "{tmp}"], "not a gyrorod run directory (no scene.toml"),
        (["render", "{run}", "--field", "stress"], "--field: 'stress' is not allowed; allowed one"),
        (["render", "{run}", "--fps", "0"], "--fps: 0.0 is out of range; allowed (0, 120]"),
        (["render", "{run}", "--every", "0"], "--every: 0 is out of range"),
        (["render", "{run}", "--out", "{tmp}/m.avi"], "must end in .mp4 or .gif"),
        (["render", "{run}", "--size", "961x540"], "must be even for MP4"),
        (["render", "{run}", "--frame", "inertial"], "--frame: 'inertial' is not allowed"),
        (
            ["render", "{cl}", "--field", "tension"],
            "--field: 'tension' is not in this run's frames",
        ),
        (["render", "{empty}"], "no frames to render"),
        (["render", "{run}", "--no-movie", "--snapshot", "none"], "nothing to write"),
        (["render", "{run}", "--snapshot", "soon"], "--snapshot: 'soon' is not a time in s"),
        (["render", "{run}", "--panel", "C"], "--panel: 'C' is not allowed; allowed one of"),
    ],
)
def test_render_cli_errors_are_one_line_and_exit_2(real_run, tmp_path, capsys, args, fragment):
    cl = tmp_path / "cl"  # centreline only: theta and curvature, no tension
    cl.mkdir()
    for f in ("scene.toml", "summary.json", "centreline.npz"):
        (cl / f).write_bytes((real_run / f).read_bytes())
    empty = tmp_path / "empty"  # a run that stopped before its first frame
    empty.mkdir()
    (empty / "scene.toml").write_text((real_run / "scene.toml").read_text())
    (empty / "summary.json").write_text(json.dumps({"complete": False}))
    fill = {"tmp": str(tmp_path), "run": str(real_run), "cl": str(cl), "empty": str(empty)}
    before = set(real_run.rglob("*"))
    rc = main([a.format(**fill) for a in args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("gyrorod: error: ") and err.count("\n") == 1, err
    assert fragment in err
    assert set(real_run.rglob("*")) == before  # nothing written


def test_centreline_only_run_renders_theta_and_curvature(real_run, tmp_path):
    cl = tmp_path / "cl"
    cl.mkdir()
    for f in ("scene.toml", "summary.json", "centreline.npz", "timeseries.csv"):
        (cl / f).write_bytes((real_run / f).read_bytes())
    run = load_run(cl)
    assert sorted(run.fields) == ["curvature", "theta"]
    assert run.phi_source == "timeseries"
    # the natural curvature 1.5 1/m at rest, from differencing theta
    assert np.allclose(run.fields["curvature"][0], 1.5, rtol=1e-3)
    assert render_run(cl, tmp_path / "c.gif", field="curvature", size=(320, 192)).frames == 6


def test_broken_pipe_ends_quietly():
    """`gyrorod keys | head` used to end in a BrokenPipeError traceback."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "runs.cli", "keys"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # the reader goes away before the table is written
    with proc.stderr:
        err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode == 141  # 128 + SIGPIPE, what a shell reports for a killed writer
