"""The paper-figure scripts (runs/figures/) in their --quick form: files, columns, physics, looks.

Each script runs as ``python -m runs.figures.<name> --quick --out TMP`` (coarse FE runs:
8 elements, 4 ms, 0.5 s hold), through ``tests/figure_layout.py``, which records
``postprocess.plots.layout_problems`` of every figure it saves: no two texts (a legend counts as
one) overlap, none is cut off, no legend covers data. Every PDF embeds TrueType fonts, no Type 3.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("dolfinx_solver")  # the FE solver (sets up the MPI libraries)


def run_fig(name: str, out: Path) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "figure_layout.py"), name, str(out), "--quick"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=1800,
        env={
            "OPENBLAS_NUM_THREADS": "1",
            **{k: v for k, v in __import__("os").environ.items() if k != "OPENBLAS_NUM_THREADS"},
        },
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


FONT_SUBTYPES = {"Type1", "Type3", "TrueType", "Type0", "CIDFontType0", "CIDFontType2"}


def pdf_font_types(path: Path) -> set[str]:
    """The font subtypes a PDF embeds (matplotlib writes its font dictionaries uncompressed)."""
    found = re.findall(rb"/Subtype\s*/(\w+)", path.read_bytes())
    return {m.decode() for m in found} & FONT_SUBTYPES


def check_looks(name: str, out: Path) -> None:
    """Every figure the script saved: no layout problem, TrueType fonts only."""
    layout = json.loads((out / f"{name}.layout.json").read_text())
    assert layout, f"{name} saved no figure"
    for stem, problems in layout.items():
        assert problems == [], (stem, problems)
        types = pdf_font_types(out / f"{stem}.pdf")
        assert "Type3" not in types and types & {"TrueType", "Type0", "CIDFontType2"}, types


def read(path: Path) -> tuple[list[str], list[dict]]:
    with open(path) as fh:
        rd = csv.DictReader(fh)
        return list(rd.fieldnames or []), list(rd)


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("figures")


# the arch figures' --quick runs take tens of minutes on two shared cores: make test-slow
ARCH_FIGURES = [pytest.param(n, marks=pytest.mark.slow) for n in ("fig4", "fig4b")]


@pytest.mark.parametrize(
    "name", ["sm_fig1", "fig2b_branch", "fig2c", "fig2d", "fig3c", "fig3d", *ARCH_FIGURES]
)
def test_quick_figure_looks(out, name):
    """The scripts not checked for their physics below: their figures' looks."""
    run_fig(name, out)
    check_looks(name, out)


def test_fig2b_quick(out):
    run_fig("fig2b", out)
    check_looks("fig2b", out)
    for ext in ("png", "pdf", "csv"):
        assert (out / f"fig2b.{ext}").stat().st_size > 0
    cols, rows = read(out / "fig2b.csv")
    assert cols == ["alpha", "E", "t", "Omega", "C", "Ym"]
    assert {float(r["alpha"]) for r in rows} == {1.5, 5.0, 10.0}
    om = [float(r["Omega"]) for r in rows]
    assert min(om) >= 0.0 and abs(max(om) - 15.0) < 1e-6
    assert all(abs(float(r["Ym"])) < 0.6 for r in rows)  # |Ym| <= 1/2 for any shape
    _, onset = read(out / "fig2b_onset.csv")
    cc = {float(r["alpha"]): float(r["C_c"]) for r in onset}
    # the paper: a higher alpha lowers the onset; the onset is near C* ~ 7.8 ... 8
    assert cc[10.0] < cc[5.0] < cc[1.5]
    assert all(6.5 < c < 9.5 for c in cc.values())
    # and the beam buckles towards -y, the direction of the Euler force
    assert all(int(r["direction"]) == -1 for r in onset)


def test_fig3ab_quick(out):
    run_fig("fig3ab", out)
    check_looks("fig3ab", out)
    for ext in ("png", "pdf", "csv"):
        assert (out / f"fig3ab.{ext}").stat().st_size > 0
    cols, _ = read(out / "fig3ab.csv")
    assert cols == ["panel", "alpha", "kappa0", "E", "t", "Omega", "C", "Ym"]
    _, summ = read(out / "fig3ab_summary.csv")
    d = {(float(r["alpha"]), float(r["kappa0"])): int(r["direction"]) for r in summ}
    # alpha = 10: both beams buckle the same way (the Euler force's, -y)
    assert d[(10.0, 1.5)] == d[(10.0, -1.5)] == -1
    # alpha = 2: opposite ways, each with its own curvature
    assert d[(2.0, 1.5)] == 1 and d[(2.0, -1.5)] == -1


def test_fig2d_marks_transient_onsets_apart(tmp_path):
    """A transient first crossing is drawn as its own marker and the curve takes the buckling
    onset (no runs: records as the point store gives them)."""
    from runs.figures import _common as common
    from runs.figures import fig2d

    def rec(alpha, **res):
        return {"overrides": {"loading.alpha": alpha}, "status": "ok", "result": res}

    recs = {
        "full": [
            rec(5.0, C_c=7.91, onset="buckling", C_c_buckling=7.91),
            rec(20.0, C_c=3.50, onset="transient", C_c_buckling=7.33, C_c_quasistatic=5.33),
        ],
        "quasistatic": [rec(20.0, C_c=5.33, onset="buckling", C_c_buckling=5.33)],
        "no_euler": [],
    }
    rows = fig2d.onset_rows(recs, 0.0789)
    fig, ax = common.pyplot().subplots()
    fig2d.plot_model(ax, "full", "full", rows)
    marks = [ln for ln in ax.lines if ln.get_marker() == "x"]
    assert [(m.get_xdata()[0], m.get_ydata()[0]) for m in marks] == [
        (pytest.approx(0.0789 * 20.0), 3.50)
    ]
    assert marks[0].get_label() == common.TRANSIENT_LABEL
    curve = next(ln for ln in ax.lines if ln.get_marker() != "x")
    assert list(curve.get_ydata()) == [7.91, 7.33]  # the buckling onsets, not the crossing
    rows = fig2d.write(recs, 0.0789, 0.114, tmp_path, cs=7.96)
    cols, csv_rows = read(tmp_path / "fig2d.csv")
    assert {"onset", "C_c_buckling", "C_c_quasistatic"} <= set(cols)
    t = next(r for r in csv_rows if r["model"] == "full" and r["onset"] == "transient")
    assert float(t["C_c"]) == 3.5 and float(t["C_c_buckling"]) == 7.33
    assert len(rows) == 3 and (tmp_path / "fig2d.pdf").read_bytes()[:5] == b"%PDF-"


def test_fig4b_protocol_readings_set_the_ramp_they_say():
    """Fig. 4(b)'s protocol readings: Omega_0 per reading, and the ramp that results (from the
    scene's own loading program): from rest the ramp starts at Omega = 0; with the same
    increment every C_e has the same ramp duration at a given alpha; the ramp-mean reading of
    E is alpha's times (Omega_e - Omega_0) / (alpha Delta t)."""
    import numpy as np

    from runs.figures import fig4b
    from runs.scene import load_scene, resolve_scene_path

    assert fig4b.omega_0("paper", 12.0, 5.0) == 5.0
    assert fig4b.omega_0("from-rest", 12.0, 5.0) == 0.0
    assert fig4b.omega_0("same-increment", 15.3, 5.0) == pytest.approx(15.3 - 7.0)
    with pytest.raises(ValueError, match="protocol"):
        fig4b.omega_0("ramp", 12.0, 5.0)
    durations = []
    for w in (7.6355, 12.0, 15.28):
        for reading in ("from-rest", "same-increment"):
            w0 = fig4b.omega_0(reading, w, 5.0)
            sc = load_scene(
                resolve_scene_path("arch"),
                [f"loading.omega_e={w}", f"loading.omega_0={w0}", "loading.alpha=20"],
            )
            prog = sc.program()
            t = np.linspace(0.0, prog.duration, 20001)
            om, dom = prog.omega(t), prog.domega(t)
            ramp = t[(dom > 1e-9) & (om > w0 + 1e-9)]
            assert om[-1] == pytest.approx(w, abs=1e-6)
            if reading == "same-increment":
                durations.append(ramp[-1] - ramp[0])
            else:
                assert prog.omega(0.0) == pytest.approx(0.0, abs=1e-12)
            mean = (w - w0) / (ramp[-1] - ramp[0])
            f = fig4b.ramp_mean_factor(20.0, w0, w, sc.loading.jerk_time)
            assert mean == pytest.approx(20.0 * f, rel=2e-3)
    assert np.ptp(durations) < 1e-3


def test_branch_named_plus_ends_at_positive_ym(out):
    """The bifurcated branches are named by the side they end on (the switching direction's
    sign is the null vector's, arbitrary)."""
    if not (out / "fig2b_branch.csv").exists():
        run_fig("fig2b_branch", out)
    _, rows = read(out / "fig2b_branch.csv")
    last = {}
    for r in rows:
        if float(r["alpha"]) == 0.0:
            last[r["branch"]] = float(r["Ym"])
    assert last["bifurcated+"] > 0.3 and last["bifurcated-"] < -0.3, last
