"""postprocess/ on its own: the result files (written by a short MoL run, or synthesized),
the metrics (first crossing, onset, snap test, orders), the table writer; no DOLFINx needed.

The snap-test tests moved here from tests/test_critical.py (the test lives in
postprocess.metrics now).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from postprocess import metrics
from postprocess.io import (
    TIMESERIES_COLUMNS,
    CentrelineWriter,
    TimeseriesWriter,
    read_centreline,
    read_summary,
    read_timeseries,
    write_csv,
)
from postprocess.vtu import PVDWriter, read_pvd


def test_postprocess_imports_without_dolfinx():
    code = (
        "import sys; import postprocess.io, postprocess.metrics, postprocess.vtu, "
        "postprocess.plots, postprocess.render, postprocess.paraview, postprocess.rundata; "
        "heavy = {'dolfinx', 'petsc4py', 'ufl', 'runs', 'fem'} & "
        "{m.split('.')[0] for m in sys.modules}; assert not heavy, heavy"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


# --- reading what a run wrote ---------------------------------------------------------------


def test_readers_give_back_what_the_run_returned(short_mol_run):
    out, res = short_mol_run
    ts = read_timeseries(out)
    assert tuple(ts) == TIMESERIES_COLUMNS
    for c in TIMESERIES_COLUMNS:
        np.testing.assert_array_equal(ts[c], res.columns[c])  # 17 digits round-trip exactly
    s = read_summary(out)
    assert s == json.loads(json.dumps(res.summary, default=float))
    assert s["complete"] is True and s["C_c"] == metrics.onset(ts)["C_c"]
    cl = read_centreline(out)
    frames = cl["X"].shape[0]
    assert cl["X"].shape == cl["Y"].shape == cl["theta"].shape == (frames, cl["S"].size)
    np.testing.assert_allclose(cl["t"], ts["t"][::5])  # frames every 0.05 s, rows every 0.01 s
    # the centreline's inner end is the time series' tip (tip_x = R - L + L X(0))
    L, R = float(cl["length"]), float(cl["radius"])
    np.testing.assert_allclose(R - L + L * cl["X"][:, 0], ts["tip_x"][::5], rtol=1e-12)
    pvd = read_pvd(out)
    assert [t for t, _ in pvd] == pytest.approx(list(cl["t"]))
    assert all(path.exists() for _, path in pvd)


def test_timeseries_writer_resumes_after_its_first_rows(tmp_path):
    path = tmp_path / "timeseries.csv"
    rows = [{c: float(i) + 0.1 * j for j, c in enumerate(TIMESERIES_COLUMNS)} for i in range(5)]
    w = TimeseriesWriter(path)
    for r in rows:
        w.write(r)
    w.close()
    w = TimeseriesWriter(path, keep_rows=3)  # a resume: rows after the checkpoint are dropped
    w.write(rows[4])
    w.close()
    got = read_timeseries(path)
    np.testing.assert_array_equal(got["t"], [0.0, 1.0, 2.0, 4.0])
    with pytest.raises(ValueError, match="at least 9 rows"):
        TimeseriesWriter(path, keep_rows=9)


def test_centreline_writer_streams_and_resumes(tmp_path):
    S = np.linspace(0.0, 1.0, 5)
    w = CentrelineWriter(tmp_path, S, 0.04, 0.35)
    for k in range(4):
        w.write(0.1 * k, k, S + k, 0 * S - k, 0 * S + 2 * k)
    w.close()
    c = read_centreline(tmp_path)
    assert not (tmp_path / "centreline.part").exists()
    np.testing.assert_array_equal(c["X"][2], S + 2)
    w = CentrelineWriter(tmp_path, S, 0.04, 0.35, keep_until=0.1)  # keeps t = 0, 0.1
    w.write(0.2, 9, S, S, S)
    w.close()
    c = read_centreline(tmp_path)
    np.testing.assert_allclose(c["t"], [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(c["T"], [0.0, 1.0, 9.0])


def test_pvd_frames_carry_si_fields(tmp_path):
    import meshio

    S = np.linspace(0.0, 1.0, 9)
    L, R, B = 0.04, 0.35, 2e-5
    w = PVDWriter(tmp_path, L, R, B)
    w.write(0.5, S, S, 0.1 * S, 0 * S, NX=-np.ones(9), NY=0 * S, kappa=np.full(9, 2.0))
    ((t, path),) = read_pvd(tmp_path)
    mesh = meshio.read(path)
    assert t == 0.5
    np.testing.assert_allclose(mesh.point_data["displacement"][:, 1], L * 0.1 * S)
    np.testing.assert_allclose(mesh.point_data["curvature"], 2.0 / L)
    np.testing.assert_allclose(mesh.point_data["bending_moment"], B / L * 2.0)
    np.testing.assert_allclose(mesh.point_data["tension"], -B / L**2)  # N_X along theta = 0


def _frame_args(n: int, k: int = 0) -> tuple[tuple, dict]:
    """A frame's arrays (dimensionless, as a solver gives them), different for each k."""
    S = np.linspace(0.0, 1.0, n)
    rng = np.random.default_rng(k)
    th = 0.3 * np.sin(np.pi * S) + 1e-3 * rng.standard_normal(n)
    kw = dict(
        NX=rng.standard_normal(n),
        NY=rng.standard_normal(n),
        kappa=rng.standard_normal(n),
        stiffness=1.0 + 0.1 * S,
        kappa0=0.5 * S,
        width=0.01,
        thickness=0.002 * (1.0 - 0.2 * S),
        omega=3.0 + k,
        domega=-0.7,
        phi=0.1 * k,
    )
    return (0.01 * k, S, S + 0.01 * th, 0.1 * th, th), kw


@pytest.mark.parametrize("frame", ["rotating", "lab"])
def test_lean_frames_hold_the_vtk_writers_content_bit_for_bit(tmp_path, frame):
    # the lean writer's frames read back (meshio and pyvista/VTK) as exactly the arrays and
    # field data VTK's own XML writer stores: same names, order, components, values, times
    import meshio
    import pyvista as pv

    args, kw = _frame_args(17, 3)
    paths = {}
    for engine in ("lean", "vtk"):
        (tmp_path / engine).mkdir()
        w = PVDWriter(tmp_path / engine, 0.04, 0.35, 2e-5, frame=frame, engine=engine)
        paths[engine] = w.write(*args, **kw)
        w.close()
    a, b = (meshio.read(paths[e]) for e in ("lean", "vtk"))
    assert list(a.point_data) == list(b.point_data) and "tension" in a.point_data
    assert ("displacement" in a.point_data) == (frame == "rotating")
    for name in b.point_data:
        np.testing.assert_array_equal(a.point_data[name], b.point_data[name])
    assert list(a.field_data) == ["t", "TimeValue", "Omega", "dOmega", "phi"]
    for name in b.field_data:
        np.testing.assert_array_equal(a.field_data[name], b.field_data[name])
    np.testing.assert_array_equal(a.points, b.points)
    assert [c.type for c in a.cells] == ["line"]
    np.testing.assert_array_equal(a.cells[0].data, b.cells[0].data)
    pa, pb = (pv.read(paths[e]) for e in ("lean", "vtk"))
    assert pa.active_scalars_name == pb.active_scalars_name == "theta"
    assert list(pa.point_data) == list(pb.point_data)
    for name in pb.point_data:
        np.testing.assert_array_equal(pa.point_data[name], pb.point_data[name])
    np.testing.assert_array_equal(pa.points, pb.points)
    np.testing.assert_array_equal(pa.celltypes, pb.celltypes)
    assert float(pa.field_data["TimeValue"][0]) == args[0]


def test_lean_frame_is_plain_xml_with_the_given_arrays(tmp_path):
    import xml.etree.ElementTree as ET

    from postprocess.vtu import vtu_bytes

    pts = np.column_stack([np.arange(4.0), np.zeros(4), np.zeros(4)])
    data = {"a": np.array([1.0, -2.5, np.pi, 1e-300]), "v": np.arange(12.0).reshape(4, 3)}
    root = ET.fromstring(vtu_bytes(pts, data, {"TimeValue": 0.25}))
    assert root.get("header_type") == "UInt64" and root.get("byte_order") == "LittleEndian"
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == "4" and piece.get("NumberOfCells") == "3"
    import meshio

    (tmp_path / "f.vtu").write_bytes(vtu_bytes(pts, data, {"TimeValue": 0.25}))
    m = meshio.read(tmp_path / "f.vtu")
    np.testing.assert_array_equal(m.point_data["a"], data["a"])
    np.testing.assert_array_equal(m.point_data["v"], data["v"])
    np.testing.assert_array_equal(m.cells[0].data, [[0, 1], [1, 2], [2, 3]])


def test_pvd_collection_cadence_lists_frames_up_to_the_last_flush(tmp_path):
    from postprocess.background import WriterThread

    with WriterThread(maxsize=2) as bg:
        w = PVDWriter(tmp_path, 0.04, 0.35, 2e-5, background=bg, collection_every=3600.0)
        for k in range(5):
            args, kw = _frame_args(9, k)
            w.write(*args, **kw)
        bg.flush()
        assert len(read_pvd(tmp_path)) == 1  # (the first frame's PVD; the next is an hour off)
        assert len(list((tmp_path / "frames").glob("*.vtu"))) == 5
        w.flush()  # what a caller does before a checkpoint
        assert [t for t, _ in read_pvd(tmp_path)] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])
        args, kw = _frame_args(9, 5)
        w.write(*args, **kw)
        w.close()
    assert len(read_pvd(tmp_path)) == 6


def test_writer_thread_reraises_a_failed_write_and_writes_nothing_after_it():
    from postprocess.background import WriterThread

    done = []

    def fail():
        raise OSError(28, "No space left on device")

    bg = WriterThread(maxsize=4)
    bg.submit(done.append, 1)
    bg.submit(fail)
    bg.submit(done.append, 2)  # (queued behind the failure: dropped)
    with pytest.raises(OSError, match="No space left"):
        bg.flush()
    with pytest.raises(RuntimeError, match="earlier write failed"):
        bg.submit(done.append, 3)
    bg.close()  # (the error was raised already: closing does not raise it twice)
    assert done == [1]
    with pytest.raises(RuntimeError, match="closed"):
        bg.submit(done.append, 4)


def test_pvd_writer_raises_a_frame_write_error_in_the_caller(tmp_path):
    import shutil

    from postprocess.background import WriterThread

    bg = WriterThread()
    w = PVDWriter(tmp_path, 0.04, 0.35, 2e-5, background=bg)
    args, kw = _frame_args(9)
    w.write(*args, **kw)
    w.flush()
    shutil.rmtree(tmp_path / "frames")  # the next frame's file cannot be created
    w.write(*args, **kw)
    with pytest.raises(FileNotFoundError):
        w.close()
    bg.close()
    assert len(read_pvd(tmp_path)) == 1  # (the PVD still lists the frame that exists)


def test_cadence_is_due_first_then_every_interval():
    from postprocess.background import Cadence

    now = [0.0]
    c = Cadence(2.0, clock=lambda: now[0])
    assert c.due()
    c.done()
    now[0] = 1.9
    assert not c.due()
    now[0] = 2.0
    assert c.due()
    assert Cadence(0.0).due()
    with pytest.raises(ValueError, match="non-negative"):
        Cadence(-1.0)


_KILLED_WRITER = """
import sys, time
import numpy as np
from postprocess.background import WriterThread
from postprocess.vtu import PVDWriter
import tests.test_postprocess as tp

out = sys.argv[1]
bg = WriterThread(maxsize=64)
w = PVDWriter(out, 0.04, 0.35, 2e-5, background=bg, collection_every=0.05)
for k in range(100000):
    args, kw = tp._frame_args(9, k % 7)
    w.write(k * 1e-3, *args[1:], **kw)
    bg.submit(time.sleep, 0.002)  # a slow disk: the queue fills
    if k == 20:
        w.flush()
        print("flushed", flush=True)
"""


def test_a_kill_mid_queue_leaves_valid_files(tmp_path):
    # SIGKILL while frames wait in the queue: the PVD lists frames that are all complete
    # files (meshio reads each), at least those flushed, and no temporary file is listed
    import os
    import signal
    import time

    import meshio

    p = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
    )
    try:
        assert p.stdout.readline().strip() == "flushed"
        time.sleep(0.3)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    frames = read_pvd(tmp_path)
    assert len(frames) >= 21
    times = [t for t, _ in frames]
    assert times == sorted(times) and times[:21] == pytest.approx(1e-3 * np.arange(21))
    for _, path in frames:
        m = meshio.read(path)
        assert m.points.shape == (9, 3) and "TimeValue" in m.field_data


# --- metrics ----------------------------------------------------------------------------------


def test_first_crossing_absolute_and_signed():
    t = np.arange(5.0)
    y = np.array([0.0, -0.1, -0.2, 0.3, 0.0])
    assert metrics.first_crossing(t, y, 0.15) == (1, pytest.approx(0.5))
    assert metrics.first_crossing(t, y, 0.15, absolute=False) == (2, pytest.approx(0.7))
    assert metrics.first_crossing(t, y, 0.5) is None
    assert metrics.first_crossing(t, [0.2, 0.3], 0.15) == (0, 0.0)
    assert metrics.interpolate_at([10.0, 20.0, 30.0], (1, 0.25)) == pytest.approx(22.5)
    assert metrics.interpolate_at([1.0], None) is None


def test_value_at_and_onset():
    C = np.array([13.0, 14.0, 16.0, 17.0])
    Ym = np.array([0.1, 0.2, 0.4, 0.5])
    assert metrics.value_at(C, Ym, 15.0) == pytest.approx(0.3)
    assert np.isnan(metrics.value_at(C, Ym, 20.0)) and np.isnan(metrics.value_at(C, Ym, 12.0))
    cols = {"t": np.arange(4.0), "C": C, "Omega": 2 * C, "Ym": -Ym}
    on = metrics.onset(cols)
    assert on["direction"] == -1 and on["t_c"] == pytest.approx(0.5)
    assert on["C_c"] == pytest.approx(13.5) and on["Omega_c"] == pytest.approx(27.0)
    assert metrics.onset(dict(cols, Ym=0 * Ym))["C_c"] is None


def test_snap_outcome_reports_both_readings():
    t = np.linspace(0.0, 2.0, 201)
    snap = 0.14 * np.where(t < 1.0, 1.0, -1.0)
    o = metrics.snap_outcome(t, snap, final_window=0.5)
    assert o["first_passage"] and o["snapped"] and o["final_well"] == -1
    assert o["t_snap"] == pytest.approx(0.995, abs=0.006)  # between the samples at 0.99, 1.0
    assert o["Ym_post_mean"] == pytest.approx(-0.14) and o["t_last_crossing"] == 1.0
    assert metrics.snap_time(t, snap) == o["t_snap"]
    # reaches the other well and comes back: a snap in the first-passage reading only
    back = 0.14 - 0.32 * np.exp(-(((t - 1.0) / 0.1) ** 2))
    o = metrics.snap_outcome(t, back, final_window=0.5)
    assert back.min() < -0.07 and o["first_passage"] and not o["snapped"]
    assert o["final_well"] == 1
    # crosses the chord but never gets half way into the other well: no snap at all
    shallow = 0.14 - 0.2 * np.exp(-(((t - 1.0) / 0.1) ** 2))
    o = metrics.snap_outcome(t, shallow)
    assert shallow.min() < 0 and not o["first_passage"] and o["t_snap"] is None
    # still ringing across the barrier at the end: undecided, not snapped
    ringing = np.where(t < 1.0, 0.14, 0.14 * np.sin(40 * t))
    o = metrics.snap_outcome(t, ringing, final_window=0.5)
    assert o["first_passage"] and o["final_well"] == 0 and not o["snapped"]
    assert o["t_last_crossing"] is None


def test_snap_outcome_settled_reading_follows_the_final_mean():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 4.0, 401)
    for _ in range(200):
        Ym = np.cumsum(rng.normal(0, 0.02, t.size)) + 0.2
        Ym[0] = 0.2
        o = metrics.snap_outcome(t, Ym, final_window=0.4)
        mean = Ym[t >= 3.6 - 1e-12].mean()
        assert o["snapped"] == (mean <= -0.1)
        if o["snapped"]:
            assert o["first_passage"]  # settling in the other well means it got there


def test_orders_of_a_synthetic_ladder():
    h = np.array([0.1, 0.05, 0.025, 0.0125])
    err = 3.0 * h**4 * (1 + 0.01 * np.array([1, -1, 1, -1]))
    np.testing.assert_allclose(metrics.observed_orders(h, err), 4.0, atol=0.03)
    assert metrics.fitted_order(h, err) == pytest.approx(4.0, abs=0.01)
    assert metrics.fitted_order(h, 2.0 * h**2) == pytest.approx(2.0, abs=1e-12)


# --- the table writer -------------------------------------------------------------------------


def test_write_csv_formats_cells_and_writes_atomically(tmp_path):
    path = tmp_path / "sub" / "t.csv"
    rows = [
        {"a": 1.0 / 3.0, "b": None, "c": [1, {"x": 2}], "d": True},
        {"a": np.float64(2.5), "b": 7, "c": "text, with comma"},
    ]
    write_csv(path, ["a", "b", "c", "d"], rows, float_format=".4g")
    assert path.read_bytes() == (
        b'a,b,c,d\n0.3333,,"[1,{""x"":2}]",True\n2.5,7,"text, with comma",\n'
    )
    write_csv(path, ["a"], [{"a": 0.1 + 0.2}])  # default: str(), which round-trips
    assert path.read_text() == "a\n0.30000000000000004\n"
    assert not list(path.parent.glob("*.tmp"))
