"""``gyrorod render`` as a user meets it: its files, its words, its layout and its trail.

Captions fit the image at small and large sizes; the trail follows the dense time series; the
movie's speed is said in simulated seconds per movie second; a snapshot time outside the run
is refused; files are written under a temporary name (Ctrl-C leaves nothing truncated), earlier
renders are kept unless ``--overwrite``; an interrupted run renders from either of its names;
no VTK warning reaches stderr.
"""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from render_runs import FRAME_DT, L, R, synthetic_run

from postprocess.render import render_run, speed_text
from postprocess.render_overlays import panel_marks, trail_path
from postprocess.rundata import load_run
from runs.cli import main

ROOT = Path(__file__).resolve().parents[1]


def render_command(run, out, *args) -> list[str]:
    """``gyrorod render RUN --out OUT --quiet ARGS`` as a command line for a subprocess."""
    return [
        sys.executable,
        "-m",
        "runs.cli",
        "render",
        str(run),
        "--out",
        str(out),
        "--quiet",
        *args,
    ]


def inside(box, w, h) -> bool:
    x0, y0, x1, y1 = box
    return 0 <= x0 and 0 <= y0 and x1 <= w and y1 <= h


def overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@pytest.mark.parametrize("size", [(320, 180), (640, 360), (1920, 1080)])
@pytest.mark.parametrize("frame, panel", [("rotating", "t"), ("lab", None)])
def test_captions_fit_inside_the_image_and_apart(tmp_path, size, frame, panel):
    """Every caption (the stamp's two lines, the scale bar's, the inset's) lies inside the
    image and overlaps no other, at every size, on an interrupted run (the longest title)."""
    run = synthetic_run(tmp_path / "run", phis=(0.0, 2.0), complete=False)
    res = render_run(
        run,
        tmp_path / "png",
        movie=False,
        size=size,
        frame=frame,
        panel=panel,
        snapshots=("end",),
    )
    boxes = res.captions
    assert len(boxes) == (4 if frame == "lab" else 3)
    w, h = size
    for b in boxes:
        assert inside(b, w if panel is None else 0.64 * w + 1, h), (b, size)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not overlap(a, b), (a, b, size)
    if frame == "lab":  # the inset's caption inside the inset
        left, top, iw, ih = res.inset[-1].viewport
        x0, y0, x1, y1 = boxes[-1]
        assert left <= x0 and x1 <= left + iw and top <= y0 and y1 <= top + ih


def test_lab_trail_follows_the_dense_series_between_frames(tmp_path):
    """At 5 rad per frame the frames alone would draw a polygon of chords; the trail's
    vertices are the time series' (20 per frame), all on the tip's circle."""
    omega, n = 5.0 / FRAME_DT, 6
    run = load_run(synthetic_run(tmp_path / "run", phis=omega * FRAME_DT * np.arange(n), dense=20))
    k = 1
    p = trail_path(run, k, lab=True)
    assert len(p) == 21  # the series rows before t_1 and the frame's own point
    r = np.hypot(p[:, 0], p[:, 1])
    assert np.allclose(r, R - L, rtol=1e-12)
    # the turn between vertices is the series' (0.25 rad), not the frames' (5 rad)
    turn = np.diff(np.unwrap(np.arctan2(p[:, 1], p[:, 0])))
    assert np.allclose(turn, omega * FRAME_DT / 20, rtol=1e-9)
    # the last turn only, in the lab frame: at frame 5 the path spans 2 pi, no more
    full = trail_path(run, n - 1, lab=True)
    span = np.ptp(np.unwrap(np.arctan2(full[:, 1], full[:, 0])))
    assert 2 * math.pi - 0.25 - 1e-9 <= span <= 2 * math.pi + 1e-9
    # the rotating frame: the whole history (the rod is at rest: one point repeated)
    assert len(trail_path(run, n - 1, lab=False)) == (n - 1) * 20 + 1


def test_panel_marks_the_onset_or_the_snap(tmp_path):
    run = load_run(synthetic_run(tmp_path / "c", summary={"t_c": 0.05, "Omega_c": 9.0}))
    assert panel_marks(run, "t") == [("onset", 0.05)]
    assert panel_marks(run, "Omega") == [("onset", 9.0)]
    s = {"onset": "transient", "t_c": 0.02, "t_c_buckling": 0.08}
    run = load_run(synthetic_run(tmp_path / "tr", summary=s))
    assert panel_marks(run, "t") == [("transient crossing", 0.02), ("buckling onset", 0.08)]
    arch = synthetic_run(tmp_path / "a", phis=(0, 0, 0), support="arch", summary={"t_snap": 0.15})
    assert panel_marks(load_run(arch), "t") == [("snap", 0.15)]
    res = render_run(arch, tmp_path / "a.gif", panel="t", size=(480, 272))
    assert res.frames == 3


def test_speed_is_simulated_seconds_per_movie_second(tmp_path, capsys):
    assert (
        speed_text(6.84, 3.4) == "6.84 s of movie for 3.4 s simulated: 0.5x real time (slow motion)"
    )
    assert speed_text(1.0, 4.0).endswith("4x real time (fast motion)")
    run = synthetic_run(tmp_path / "run", phis=[0.0] * 11)  # 1 s in 11 frames
    rc = main(
        ["render", str(run), "--fps", "5", "--size", "320x192", "--out", str(tmp_path / "m.gif")]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "2.2 s of movie for 1 s simulated: 0.45x real time (slow motion)" in out, out


@pytest.mark.parametrize("when", ["99", "1e17", "-0.5"])
def test_snapshot_outside_the_run_is_refused(tmp_path, capsys, when):
    run = synthetic_run(tmp_path / "run", phis=(0.0, 0.1, 0.2))
    rc = main(["render", str(run), "--no-movie", "--snapshot", when])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert ("outside the run's frames [0, 0.2] s" in err) or ("out of range" in err), err
    assert not (run / "render").exists()


def test_earlier_renders_are_kept_unless_overwrite(tmp_path, capsys):
    run = synthetic_run(tmp_path / "run", phis=(0.0, 0.1))
    out = tmp_path / "m.gif"
    args = ["render", str(run), "--size", "320x192", "--out", str(out), "--quiet"]
    assert main(args + ["--snapshot", "none"]) == 0
    first = out.read_bytes()
    assert main(args + ["--snapshot", "none"]) == 2
    err = capsys.readouterr().err
    assert "exists" in err and "--overwrite" in err and out.read_bytes() == first
    # a file of the user's under a snapshot's name is kept too
    pngs = tmp_path / "pngs"
    pngs.mkdir()
    mine = pngs / "rotating_tension_t0.100s.png"
    mine.write_bytes(b"mine")
    snap = ["render", str(run), "--no-movie", "--out", str(pngs), "--size", "320x192"]
    assert main(snap) == 2 and mine.read_bytes() == b"mine"
    assert main(snap + ["--overwrite"]) == 0 and mine.read_bytes()[:4] == b"\x89PNG"
    assert main(args + ["--snapshot", "none", "--overwrite", "--fps", "5"]) == 0
    assert out.read_bytes() != first
    assert not [p for p in tmp_path.rglob(".*")]  # no temporary left


def test_ctrl_c_leaves_nothing_truncated(tmp_path):
    run = synthetic_run(tmp_path / "run", phis=[0.0] * 400)
    out = tmp_path / "movie" / "m.mp4"
    proc = subprocess.Popen(
        render_command(run, out, "--size", "640x360", "--snapshot", "none"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while not (out.parent.exists() and any(out.parent.iterdir())):  # the temporary file
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.5)  # some frames into it
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and "interrupted" in err and "Traceback" not in err, err
    assert list(out.parent.iterdir()) == []  # neither the movie nor its temporary


def test_interrupted_run_renders_from_either_name(tmp_path):
    run = synthetic_run(tmp_path / "cut.partial", phis=(0.0, 0.5), complete=False)
    res = render_run(tmp_path / "cut", tmp_path / "a.gif", size=(320, 192))
    assert res.run.directory == run and res.frames == 2
    done = synthetic_run(tmp_path / "done", phis=(0.0, 0.5))
    res = render_run(tmp_path / "done.partial", tmp_path / "b.gif", size=(320, 192))
    assert res.run.directory == done


def test_no_vtk_warning_on_stderr(tmp_path):
    run = synthetic_run(tmp_path / "run", phis=(0.0, 0.1))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW")}
    proc = subprocess.run(
        render_command(run, tmp_path / "m.mp4", "--size", "320x192"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "", proc.stderr  # (with --quiet: no progress bar either)
