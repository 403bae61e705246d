"""Values inside the key ranges that blow up: refused before the run with one line, or the run
ends as a failure with its reason (runs.scene.limits; the run's absurd-state check,
runs.run.sanity)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fem.problem import RodState, SolverError
from postprocess.io import read_summary
from runs.cli import main
from runs.run import output_schedule, partial_dir, run_scene
from runs.run.sanity import FORCE_FACTOR
from runs.scene import SCENES_DIR, SceneError, limits, load_scene
from tests.support.runs import StandIn, stand_in

S = [
    "discretization.elements=16",
    "discretization.time_step=0.004",
    "loading.hold_time=0.2",
    "loading.omega_e=8",
]


def scene(*extra, name="cantilever_straight"):
    return load_scene(SCENES_DIR / f"{name}.toml", [*S, *extra])


@pytest.mark.parametrize(
    "value, words",
    [
        ("loading.hold_time=1e308", "output.interval: 0.002 s gives inf output rows"),
        ("discretization.time_step=1e308", "discretization.time_step: 1e+308 s is longer than"),
        ("material.youngs_modulus=1e-308", "material.youngs_modulus: gives a bending stiffness"),
        (
            "loading.omega_e=1e6",
            "gives 1e+08 output rows over the 2e+05 s run (loading.omega_e / loading.alpha",
        ),
        ("material.density=1e308", "t* 2.78e+151 s"),
        ("material.damping=1e308", "material.damping = 1e+308 make the scene's Upsilon inf"),
        ("geometry.radius=1e308", "loading.omega_e: the loading reaches C = inf"),
        ("discretization.time_step=1e-300", "more than discretization.max_steps"),
        ("output.frame_interval=1e-5", "output.frame_interval"),
        ("discretization.elements=8001", "allowed auto or [2, 8000]"),
    ],
)
def test_in_range_values_that_blow_up_are_refused_before_anything(value, words, tmp_path, capsys):
    out = tmp_path / "never"
    sets = [a for s in [*S, value] for a in ("--set", s)]
    assert main(["run", "cantilever_straight", *sets, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists() and not out.with_name("never.partial").exists()


@pytest.mark.parametrize(
    "value, words",
    [
        ("discretization.atol=1e308", "allowed [1e-16, 0.001]"),
        ("discretization.atol=1e-300", "allowed [1e-16, 0.001]"),
        ("discretization.rtol=0.5", "allowed [1e-13, 0.01]"),
        ("discretization.elements=2001", "out of range for solver.kind = 'mol'"),
    ],
)
def test_mol_tolerances_and_size_are_bounded(value, words):
    with pytest.raises(SceneError, match=words.replace("[", r"\[").replace("]", r"\]")):
        scene("solver.kind='mol'", value)


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["output.interval=0.003", "output.frame_interval=0.03"],
        ["loading.final_hold=0.0123"],
        ["loading.kind='constant'", "loading.duration=0.37"],
    ],
)
def test_the_estimate_counts_rows_frames_and_steps_exactly(extra):
    sc = scene(*extra)
    t, frames = output_schedule(sc)
    est = limits.estimate(sc, "fe")
    assert est.rows == t.size
    assert abs(est.frames - frames.sum()) <= 1
    plan = sum(
        max(1, math.ceil((b - a) / sc.discretization.time_step - 1e-9))
        for a, b in zip(t, t[1:], strict=False)
    )
    assert est.steps == pytest.approx(plan, rel=0.01)


def test_memory_and_disk_estimates_refuse_what_the_machine_cannot_hold(tmp_path):
    sc = scene()
    with pytest.raises(SceneError, match="GB of memory estimated"):
        limits.check_run_size(sc, "fe", memory=1e6)
    with pytest.raises(SceneError, match="GB of result files estimated.*free"):
        limits.check_disk(sc, "fe", tmp_path, free=1e3)
    limits.check_run_size(sc, "fe")  # (this machine holds it)
    limits.check_disk(sc, "fe", tmp_path)


class Absurd(StandIn):
    """A stand-in solver whose third state is absurd (``what``)."""

    def __init__(self, what):
        self.what = what

    def state(self, k, T, S):
        X, Y, N = S.copy(), np.zeros(5), np.zeros(5)
        if k == 2 and self.what == "force":
            N = np.full(5, 1e149)  # the MoL at atol = 1e308: 3.5e146 N
        if k == 2 and self.what == "reach":
            X = 3.0 * S
        return RodState(T=T, S=S, X=X, Y=Y, theta=np.zeros(5), NX=N, NY=N.copy())


@pytest.mark.parametrize(
    "what, words",
    [("force", "internal force 1.41e\\+149"), ("reach", "rod lengths from the clamp")],
)
def test_an_absurd_state_ends_the_run_as_a_failure(what, words, tmp_path):
    with pytest.raises(SolverError, match=f"absurd state.*{words}"):
        run_scene(scene(), "fe", tmp_path / "D", quiet=True, solver_factory=stand_in(Absurd(what)))
    s = read_summary(partial_dir(tmp_path / "D"))
    assert s["complete"] is False and "absurd state" in s["error"]


def test_the_absurd_force_bound_leaves_real_runs_alone():
    """The shipped arch snapping at a high rate: its resolved arrest peaks at |N| ~ 1.2e3
    (dimensionless), two orders of magnitude below the bound at every output."""
    res = run_scene(
        scene(
            "loading.alpha=30",
            "loading.hold_time=0.3",
            "loading.final_hold=0.2",
            "discretization.outcome_check=false",
            name="arch",
        ),
        "fe",
        None,
        quiet=True,
    )
    g = scene(name="arch").groups()
    c = res.columns
    force = (
        np.hypot(c["N_clamp_x"], c["N_clamp_y"])
        * g.EI**-1
        * scene(name="arch").geometry.length ** 2
    )
    bound = FORCE_FACTOR * (10.0 + (np.abs(c["C"]) + np.abs(c["E"])) * (1.0 + g.delta))
    assert res.summary["complete"] and force.max() > 300.0  # the arrest is in the run
    assert np.all(force < 1e-2 * bound)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--to", "nan"], "--to: nan is out of range"),
        (["--to", "-5"], "--to: -5.0 is out of range"),
        (["--to", "1e300"], "--to: 1e+300 is out of range"),
        (["--to", "10", "--from", "10"], "equals --from"),
        (["--to", "10", "--ds", "0"], "--ds: 0.0 is out of range"),
        (["--to", "10", "--max-points", "0"], "--max-points: 0"),
        (["--to", "10", "--E", "inf"], "--E: inf"),
    ],
)
def test_branch_arguments_are_checked(args, words, capsys):
    assert main(["branch", "cantilever_straight", "--param", "C", *args]) == 2
    assert words in capsys.readouterr().err


@pytest.mark.parametrize(
    "content, words",
    [
        (b"\xef\xbb\xbf[material]\ndensity = 1100.0\n", None),
        (b"[material]\x00\x01\x02", "binary data (a NUL byte at offset 10)"),
        (b"[material]\ndensity = \xff\xfe\n", "not UTF-8 text (byte 0xff at offset 21)"),
    ],
)
def test_scene_file_encodings(content, words, tmp_path):
    p = tmp_path / "s.toml"
    p.write_bytes(content)
    if words is None:
        assert load_scene(p).material.density == 1100.0
    else:
        with pytest.raises(SceneError, match=words.replace("(", r"\(").replace(")", r"\)")):
            load_scene(p)


def test_a_huge_scene_file_is_refused_by_its_size(tmp_path):
    p = tmp_path / "big.toml"
    with open(p, "wb") as f:
        f.truncate(50 * 2**20)
    with pytest.raises(SceneError, match="larger than 8 MB"):
        load_scene(p)


@pytest.mark.parametrize(
    "sets",
    [
        [],  # the paper's protocol
        ["loading.kind='constant'", "loading.omega=11.0", "loading.duration=0.3"],
        [
            "loading.kind='samples'",
            "loading.samples_t=[0.0, 0.4, 1.0]",
            "loading.samples_omega=[0.0, 6.0, 9.0]",
            "loading.samples_domega=[0.0, 10.0, 0.0]",
        ],
    ],
    ids=["protocol", "constant", "samples"],
)
def test_loading_rows_computed_before_the_run_are_the_outputs_own(sets):
    """A run reads Omega, dOmega, C, E, phi and the force bound of every output from arrays
    computed once (``LoadingRows``); they are what each output's own time gives."""
    from runs.run.outputs import LoadingRows
    from runs.run.sanity import force_bound

    sc = scene(*sets)
    g, prog = sc.groups(), sc.program()
    t_out, _ = output_schedule(sc)
    rows = LoadingRows.of(g, prog, t_out)
    for k in range(0, t_out.size, 7):
        t = float(t_out[k])
        w, dw = float(prog.omega(t)), float(prog.domega(t))
        want = (w, dw, float(g.centrifugal_number(w)), float(g.euler_number(dw)), prog.phi(t))
        assert rows.at(k) == pytest.approx(want, rel=1e-14, abs=1e-14)
        assert rows.force_bound[k] == pytest.approx(force_bound(g, prog, t), rel=1e-14)


def test_the_finite_check_names_the_field_and_lets_an_overflowing_sum_through():
    """The check sums each field once; a NaN is named by field, while finite values whose sum
    overflows are no NaN (the reach check refuses them instead)."""
    from runs.run.sanity import check_finite

    S_ = np.linspace(0.0, 1.0, 5)
    ok = dict(T=0.1, S=S_, X=S_.copy(), Y=0 * S_, theta=0 * S_, NX=0 * S_, NY=0 * S_)
    check_finite(RodState(**ok, kappa=0 * S_), 3, 0.1, 1.0)
    bad = 0 * S_
    bad[2] = np.nan
    with pytest.raises(SolverError, match="NaN/Inf in kappa at output 3"):
        check_finite(RodState(**ok, kappa=bad), 3, 0.1, 1.0)
    huge = {**ok, "X": np.full(5, 1e308), "Y": np.full(5, 1e308)}
    with pytest.raises(SolverError, match="absurd state") as info:
        check_finite(RodState(**huge, kappa=0 * S_), 3, 0.1, 1.0)
    assert "NaN" not in str(info.value)
