"""End-to-end: `gyrorod run` writes the common result format; VTU frames read back right."""

import json

import meshio
import numpy as np
import pytest

from postprocess.io import TIMESERIES_COLUMNS, read_centreline, read_summary, read_timeseries
from postprocess.vtu import read_pvd
from runs.cli import main
from runs.run import run_scene
from runs.scene import load_scene
from tests.support.runs import MOL_QUICK

# A short run: constant Omega just above the Greenhill threshold, a curved beam so it moves.
SHORT = [
    "loading.kind='constant'",
    "loading.omega=11.0",
    "loading.duration=0.3",
    "geometry.natural_curvature=1.5",
    "discretization.elements=16",
    "discretization.time_step=2e-3",
    "output.interval=0.01",
    "output.frame_interval=0.05",
]


@pytest.mark.parametrize("solver", ["mol", "fe"])
def test_run_writes_every_output_and_vtu_matches_centreline(solver, tmp_path):
    out = tmp_path / solver
    rc = main(
        [
            "run",
            "cantilever_straight",
            "--solver",
            solver,
            "--out",
            str(out),
            "--quiet",
            *sum((["--set", s] for s in [*SHORT, *(MOL_QUICK if solver == "mol" else [])]), []),
        ]
    )
    assert rc == 0
    for name in (
        "timeseries.csv",
        "summary.json",
        "centreline.npz",
        "scene.toml",
        "rod.pvd",
    ):
        assert (out / name).exists(), name
    assert not (out / "Ym.png").exists()  # (plots: asked for, not by default)
    ts = read_timeseries(out)
    assert set(TIMESERIES_COLUMNS) <= set(ts)
    assert np.allclose(np.diff(ts["t"]), 0.01)
    assert ts["t"][-1] == pytest.approx(0.3)
    summary = read_summary(out)
    assert summary["complete"] is True and summary["solver"] == solver
    assert summary["groups"]["delta"] == pytest.approx(0.04 / 0.35)
    cl = read_centreline(out)
    frames = read_pvd(out)
    # frame times in seconds, every 0.05 s
    assert [t for t, _ in frames] == pytest.approx(list(np.arange(0.0, 0.3001, 0.05)))
    assert cl["t"] == pytest.approx([t for t, _ in frames])
    L, R = 0.04, 0.35
    for k, (_, path) in enumerate(frames):
        mesh = meshio.read(path)
        warped = mesh.points + mesh.point_data["displacement"]
        assert np.allclose(warped[:, 0], R - L + L * cl["X"][k], atol=1e-12)
        assert np.allclose(warped[:, 1], L * cl["Y"][k], atol=1e-12)
        assert np.allclose(mesh.point_data["theta"], cl["theta"][k])
        for f in ("curvature", "N_X", "N_Y", "tension", "bending_moment"):
            assert np.all(np.isfinite(mesh.point_data[f])), f
    # the rest frame: stress-free natural shape, curvature kappa0 everywhere, no moment
    m0 = meshio.read(frames[0][1])
    assert np.allclose(m0.point_data["curvature"], 1.5, atol=1e-6)
    assert np.allclose(m0.point_data["bending_moment"], 0.0, atol=1e-9)
    # phi = Omega t for the constant program (switched on at t = 0), exactly
    assert np.allclose(ts["phi"], 11.0 * ts["t"], rtol=1e-15, atol=0)
    # what viewers need in every frame: the section as point data, the loading as field data
    for t, path in frames:
        mesh = meshio.read(path)
        assert np.allclose(mesh.point_data["width"], 0.01)
        assert np.allclose(mesh.point_data["thickness"], 0.00185)
        fd = {k: float(v[0]) for k, v in mesh.field_data.items()}
        assert fd["t"] == fd["TimeValue"] == pytest.approx(t, abs=1e-12)
        assert fd["Omega"] == 11.0 and fd["dOmega"] == 0.0
        assert fd["phi"] == pytest.approx(11.0 * t, rel=1e-14)
    assert (out / "open_in_paraview.py").exists() and not (out / "rod_lab.pvd").exists()


def test_lab_frame_collection_has_the_points_turned_by_phi(tmp_path):
    """output.fields 'vtu_lab': rod_lab.pvd with the rotating-frame centreline turned by phi."""
    out = tmp_path / "lab"
    rc = main(
        [
            "run",
            "cantilever_straight",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "output.fields=['timeseries', 'vtu', 'vtu_lab']",
            "--set",
            "geometry.thickness={inner=0.0012, outer=0.00185}",
            *sum((["--set", s] for s in SHORT), []),
        ]
    )
    assert rc == 0
    rot, lab = read_pvd(out), read_pvd(out / "rod_lab.pvd")
    assert [t for t, _ in lab] == [t for t, _ in rot]
    for (t, p_rot), (_, p_lab) in zip(rot, lab, strict=True):
        a, b = meshio.read(p_rot), meshio.read(p_lab)
        phi = 11.0 * t
        x, y = (a.points + a.point_data["displacement"])[:, :2].T
        c, s = np.cos(phi), np.sin(phi)
        assert np.allclose(b.points[:, 0], c * x - s * y, atol=1e-12)
        assert np.allclose(b.points[:, 1], s * x + c * y, atol=1e-12)
        assert "displacement" not in b.point_data
        assert np.allclose(b.point_data["tension"], a.point_data["tension"])
        # the taper: 1.2 mm at the free (inner) end to 1.85 mm at the clamp
        h = b.point_data["thickness"]
        s_ = b.point_data["arclength"]
        assert np.allclose(h, 0.0012 + (0.00185 - 0.0012) * s_ / 0.04)


def test_outputs_not_asked_for_are_not_written(tmp_path):
    out = tmp_path / "o"
    rc = main(
        [
            "run",
            "cantilever_straight",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "output.fields=['timeseries']",
            *sum((["--set", s] for s in SHORT), []),
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == [
        ".gyrorod-manifest.json",  # (what the run wrote: postprocess.manifest)
        "scene.toml",
        "summary.json",
        "timeseries.csv",
        "timeseries.csv-metadata.json",  # (its units: part of the time series)
    ]


def test_resolved_scene_reruns_identically(tmp_path):
    out = tmp_path / "a"
    main(
        [
            "run",
            "cantilever_straight",
            "--out",
            str(out),
            "--quiet",
            *sum((["--set", s] for s in SHORT), []),
        ]
    )
    again = run_scene(load_scene(out / "scene.toml"), out_dir=None, quiet=True)
    assert np.allclose(again.columns["Ym"], read_timeseries(out)["Ym"], atol=1e-11)


def test_summary_is_json_with_groups_and_stats(tmp_path):
    out = tmp_path / "s"
    main(
        [
            "run",
            "cantilever_straight",
            "--out",
            str(out),
            "--quiet",
            *sum((["--set", s] for s in SHORT), []),
        ]
    )
    s = json.loads((out / "summary.json").read_text())
    for k in ("C_c", "Omega_c", "Ym_final", "wall_time", "solver_stats", "groups"):
        assert k in s
    for k in ("t_star", "delta", "Upsilon", "kappa0_hat"):
        assert k in s["groups"]
