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
