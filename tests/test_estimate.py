"""The error estimate and accuracy on demand (runs.run.estimate, runs.run.accuracy).

The estimate is checked against true errors: the shipped cantilever scenes against their
stored MoL references, and specimens of other h, L, R, kappa0 and alpha against a fine FE
reference (twice the elements, an eighth of the step). It passes when estimate / true error
lies in [1/3, 3] (within a factor of 3, and never optimistic by more). The full study, with
arches and both targets, is ``python -m runs.studies.estimate_check`` (``-m slow`` here).
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import numpy as np
import pytest

from runs.cli.report import plus_minus
from runs.run import accuracy, run_scene
from runs.run import companions as comp
from runs.run.estimate import CompanionRun, Estimate, _parts, estimate
from runs.scene import SCENES_DIR, SceneError, choice, load_scene
from runs.verification.reference import read_reference
from tests.support.processes import python_module

FACTOR = 3.0


def _estimate(*args, **kw) -> dict:
    """The estimate as the summary holds it."""
    return estimate(*args, **kw).to_dict()


def _scene(name="cantilever_straight", *sets):
    return load_scene(SCENES_DIR / f"{name}.toml", list(sets))


# --- the algebra, on synthetic errors --------------------------------------------------------


def test_the_coarser_pair_separates_time_and_space_errors_of_the_assumed_orders():
    sc = _scene(
        "cantilever_straight", "discretization.elements=16", "discretization.time_step=0.004"
    )
    comps = comp.companions(sc, "fe")
    assert [c.sets for c in comps] == [
        {"discretization.time_step": pytest.approx(0.008)},
        {"discretization.time_step": pytest.approx(0.008), "discretization.elements": 8},
    ]
    t = np.linspace(0.0, 1.0, 50)
    exact = np.sin(3 * t)
    e_t, e_s = 1e-3 * np.cos(5 * t), -2e-5 * t  # the run's own errors
    y = exact + e_t + e_s
    ys = [exact + c.a_time * e_t + c.a_space * e_s for c in comps]
    g_t, g_s = _parts(y, ys, comps)
    np.testing.assert_allclose(g_t, e_t, atol=1e-15)
    np.testing.assert_allclose(g_s, e_s, atol=1e-15)


def test_odd_meshes_keep_their_node_kind_and_lower_order():
    sc = _scene(
        "cantilever_straight", "discretization.elements=15", "discretization.time_step=0.004"
    )
    space = comp.companions(sc, "fe")[1]
    assert space.sets["discretization.elements"] % 2 == 1  # Ym on a P2 midpoint node too
    assert space.a_space == pytest.approx((15 / space.sets["discretization.elements"]) ** 3)


def test_adaptive_companions_scale_the_tolerance_and_respect_its_cap():
    sc = _scene(
        "cantilever_straight",
        "discretization.adaptive=true",
        "discretization.tolerance=1e-4",
        "discretization.elements=16",
    )
    c = comp.companions(sc, "fe")[0]
    assert c.sets == {"discretization.tolerance": pytest.approx(8e-4)}
    assert c.a_time == pytest.approx(4.0)
    loose = _scene(
        "cantilever_straight",
        "discretization.adaptive=true",
        "discretization.tolerance=5e-3",
        "discretization.elements=16",
    )
    c = comp.companions(loose, "fe")[0]
    assert c.sets == {"discretization.tolerance": pytest.approx(1e-2)}
    assert c.a_time == pytest.approx(2.0 ** (2 / 3))  # what the capped tolerance gives


def test_an_adaptive_arch_takes_its_error_to_the_decision_from_a_finer_companion():
    """Synthetic errors where the coarser companion is outside the asymptotic range (its time
    error 2 times the run's, not the assumed 4): the coarser pair underestimates the error
    to the decision by about 3, the companion at tol / 8 (error a quarter of the run's) gets it."""
    arch = _scene("arch")
    assert comp.decision_companion(_scene("cantilever_straight"), "fe") is None
    assert comp.decision_companion(arch, "mol") is None
    assert (
        comp.decision_companion(
            _scene("arch", "discretization.adaptive=false", "discretization.time_step=5e-4"), "fe"
        )
        is None
    )
    fine = comp.decision_companion(arch, "fe")
    tol = arch.discretization.tolerance
    assert fine.sets == {"discretization.tolerance": pytest.approx(tol / 8)}
    assert fine.a_time == pytest.approx(0.25)
    comps = comp.companions(arch, "fe")
    t = np.linspace(0.0, 2.0, 401)
    exact = 0.1 * np.cos(2 * t)
    e_t, e_s = 1e-3 * np.sin(7 * t), 3e-5 * np.ones_like(t)
    y = exact + e_t + e_s
    runs = [
        CompanionRun(columns={"t": t, "Ym": exact + 2.0 * e_t + c.a_space * e_s}, scalars={})
        for c in comps
    ]
    window = 1.5
    upto = t <= window + 0.01  # the companion stops at the first output past the decision
    fine_run = CompanionRun(columns={"t": t[upto], "Ym": (exact + 0.25 * e_t + e_s)[upto]})
    true = float(np.max(np.abs(e_t + e_s)[t <= window]))
    coarse = _estimate(arch, "fe", {"t": t, "Ym": y}, {}, comps, runs, window=window)
    assert coarse["max_dYm_to_decision"] == pytest.approx(
        float(np.max(np.abs(e_t / 3 + e_s)[t <= window])), rel=1e-6
    )  # optimistic by ~3
    got = _estimate(
        arch, "fe", {"t": t, "Ym": y}, {}, comps, runs, window=window, decision=(fine, fine_run)
    )
    assert got["max_dYm_to_decision"] == pytest.approx(true, rel=1e-6)
    assert got["max_dYm_to_decision_coarse"] == coarse["max_dYm_to_decision"]
    assert got["decision_companion"] == fine.what
    failed = _estimate(
        arch,
        "fe",
        {"t": t, "Ym": y},
        {},
        comps,
        runs,
        window=window,
        decision=(fine, CompanionRun(error="boom")),
    )
    assert failed["max_dYm_to_decision"] is None and failed["resolved"] is False


def test_past_the_decision_the_finer_companion_gives_the_error_unscaled():
    """After the arrest no order holds: the finer companion may be as far from the truth as
    the run (here its error is the run's with the opposite sign), and the difference itself,
    not 4/3 of it, is the estimate; the coarser pair's value is kept beside it."""
    arch = _scene("arch")
    fine = comp.decision_companion(arch, "fe")
    comps = comp.companions(arch, "fe")
    t = np.linspace(0.0, 2.0, 401)
    exact = 0.1 * np.cos(2 * t)
    window = 1.5
    before = t <= window + 1e-12
    e_t = np.where(before, 1e-4 * np.sin(7 * t), 4e-3 * np.sin(40 * t))
    y = exact + e_t
    runs = [CompanionRun(columns={"t": t, "Ym": exact + 2.0 * e_t}, scalars={}) for c in comps]
    y_fine = exact + np.where(before, 0.25 * e_t, -e_t)
    got = _estimate(
        arch,
        "fe",
        {"t": t, "Ym": y},
        {},
        comps,
        runs,
        window=window,
        decision=(fine, CompanionRun(columns={"t": t, "Ym": y_fine})),
    )
    assert got["max_dYm_to_decision"] == pytest.approx(float(np.max(np.abs(e_t[before]))), rel=1e-6)
    after = float(np.max(np.abs(y - y_fine)[~before]))
    assert got["max_dYm_after_decision"] == pytest.approx(after, rel=1e-12)
    assert got["max_dYm"] == pytest.approx(after, rel=1e-12)  # 2 x the true 4e-3: pessimistic
    # (the coarser pair, its time error 2 x the run's where 4 x is assumed: optimistic by 3)
    assert got["max_dYm_coarse"] == pytest.approx(float(np.max(np.abs(e_t))) / 3, rel=1e-6)
    # the snap time's error: the finer companion's own snap time against the run's (its
    # error a quarter), and the mesh's part from the coarser pair's snap times
    ts, dts, dss = 1.2, 4e-4, 1e-5  # the run's snap time, its time and mesh errors [s]
    snap = {"t_snap": ts, "snapped_first_passage": True}
    for r, c in zip(runs, comps, strict=True):
        r.scalars = {**snap, "t_snap": ts + dts * c.a_time + dss * c.a_space}
    fine_snap = CompanionRun(
        columns={"t": t, "Ym": y_fine}, scalars={**snap, "t_snap": ts + 0.25 * dts + dss}
    )
    got = _estimate(
        arch,
        "fe",
        {"t": t, "Ym": y},
        {**snap, "t_snap": ts + dts + dss},
        comps,
        runs,
        window=window,
        decision=(fine, fine_snap),
    )
    assert got["t_snap"] - got["sampling"]["t_snap"] == pytest.approx(dts + dss, rel=1e-6)
    assert got["resolved"]
    fine_snap.scalars["snapped_first_passage"] = False  # the finer run did not snap
    assert not _estimate(
        arch,
        "fe",
        {"t": t, "Ym": y},
        {**snap, "t_snap": ts + dts + dss},
        comps,
        runs,
        window=window,
        decision=(fine, fine_snap),
    )["resolved"]


def test_radau_takes_a_finer_time_companion_and_the_mesh_at_the_runs_step():
    """Radau IIA's long steps put a 2 dt companion out of range (README): its time companion is
    at dt / 2 (error 2^-4 of the run's with radau5), its space companion at N / 2 and dt; the
    pair still separates the two parts exactly."""
    sc = _scene(
        "cantilever_straight",
        "discretization.elements=16",
        "discretization.time_step=0.04",
        "discretization.integrator='radau5'",
    )
    assert comp.finer_in_time(sc, "fe") and not comp.finer_in_time(sc, "mol")
    comps = comp.companions(sc, "fe")
    assert [c.sets for c in comps] == [
        {"discretization.time_step": pytest.approx(0.02)},
        {"discretization.elements": 8},
        {"discretization.time_step": pytest.approx(0.08)},
    ]
    assert (comps[0].a_time, comps[0].a_space) == (pytest.approx(1 / 16), 1.0)
    assert (comps[1].a_time, comps[1].a_space) == (1.0, pytest.approx(16.0))
    assert [c.order_check for c in comps] == [False, False, True]
    t = np.linspace(0.0, 1.0, 50)
    e_t, e_s = 1e-3 * np.cos(5 * t), -2e-5 * t
    y = np.sin(3 * t) + e_t + e_s
    ys = [np.sin(3 * t) + c.a_time * e_t + c.a_space * e_s for c in comps]
    g_t, g_s = _parts(y, ys[:2], comps[:2])
    np.testing.assert_allclose(g_t, e_t, atol=1e-15)
    np.testing.assert_allclose(g_s, e_s, atol=1e-15)
    ga = _scene(
        "cantilever_straight", "discretization.elements=16", "discretization.time_step=0.004"
    )
    assert not comp.finer_in_time(ga, "fe")


def test_a_run_outside_the_asymptotic_range_in_time_misses_its_target_and_halves_its_step():
    """The third companion (2 dt) measures the order: errors of 16 / 1 / 1/16 (order 4) and
    4 / 1 / 1/4 pass, the second scaled by its observed order; errors of 1.3 / 1 / 0.75 (an error
    that hardly changes with the step) do not, and the run then misses its target
    whatever the estimate says, and is refined by at least 2."""
    sc = _scene(
        "cantilever_straight",
        "discretization.elements=16",
        "discretization.time_step=0.08",
        "discretization.integrator='radau5'",
        "discretization.accuracy=1e-3",
    )
    comps = comp.companions(sc, "fe")
    t = np.linspace(0.0, 4.0, 400)
    exact, e = np.sin(3 * t), 2e-4 * np.cos(9 * t)

    def check(a_fine, a_coarse):
        cols = {"t": t, "Ym": exact + e, "C": t, "Omega": t}
        runs = [
            CompanionRun(columns={"t": t, "Ym": exact + a * e}, scalars={})
            for a in (a_fine, 1.0, a_coarse)
        ]
        return estimate(sc, "fe", cols, {}, comps, runs, finer=True)

    inside = check(1 / 16, 16.0)
    s = inside.to_dict()
    assert s["time_order_observed"] == pytest.approx(4.0)
    assert s["time_in_range"] and accuracy.target_met(inside, sc, 1e-3)
    assert s["max_dYm"] == pytest.approx(2e-4, rel=1e-9)
    # on the way in (order 2 observed where 4 is assumed) the observed order scales it
    coming = check(1 / 4, 4.0).to_dict()
    assert coming["time_order_observed"] == pytest.approx(2.0) and coming["time_in_range"]
    assert coming["max_dYm"] == pytest.approx(2e-4, rel=1e-9)  # the assumed 4: 1.6e-4
    outside = check(0.75, 1.3)
    s = outside.to_dict()
    assert s["time_order_observed"] == pytest.approx(math.log2(0.3 / 0.25))
    assert s["time_in_range"] is False
    assert s["max_dYm"] < 1e-3 and accuracy.target_met(outside, sc, 1e-3) is False
    nxt = accuracy.refine_choice(sc, "fe", outside, ("elements", "time_step"))
    assert nxt.discretization.time_step <= 0.5 * sc.discretization.time_step + 1e-15


def test_a_companion_run_stops_at_its_end_time():
    from runs.run import solve_columns

    sc = _scene(
        "cantilever_straight",
        "discretization.elements=4",
        "discretization.time_step=0.01",
        "output.fields=['timeseries']",
    )
    cols = solve_columns(sc, "fe", t_end=0.1)
    dt = sc.output.interval
    assert cols["t"][-1] == pytest.approx(0.1, abs=dt)
    assert cols["t"].size == pytest.approx(0.1 / dt + 1, abs=1)


@pytest.mark.parametrize(
    "value, error, text",
    [
        (7.91353, 0.00031, "7.9135 ± 0.0003"),
        (10.01264, 0.0014, "10.0126 ± 0.0014"),
        (1.8494, None, "1.849"),
        (None, 0.1, "none"),
    ],
)
def test_numbers_are_printed_with_their_error_bars(value, error, text):
    assert plus_minus(value, error) == text


# --- accuracy on demand: what is chosen, and what is not touched -------------------------------


def test_explicit_keys_win_and_auto_keys_are_chosen_for_the_target():
    explicit = _scene(
        "cantilever_straight", "discretization.elements=40", "discretization.time_step=0.0007"
    )
    assert choice.auto_keys(explicit, "fe") == ()
    assert explicit.discretization.integrator == "generalized-alpha"  # ("auto": no pick)
    auto = _scene("cantilever_straight", "discretization.accuracy=1e-3")
    assert auto.discretization.integrator == "auto"
    assert choice.auto_keys(auto, "fe") == ("integrator", "elements", "time_step")
    assert choice.auto_keys(auto, "mol") == ("elements",)
    # one integrator given: its mesh and step from its family of the cost model
    ga = [f"discretization.integrator='{choice.DEFAULT_INTEGRATOR}'"]
    a3, a4 = (
        choice.initial_choice(
            _scene("cantilever_straight", *ga, f"discretization.accuracy={acc}"), "fe"
        ).discretization
        for acc in (1e-3, 1e-4)
    )
    assert a3.integrator == a4.integrator == "generalized-alpha"
    assert a4.time_step < a3.time_step / 10 ** (1 / 2.0) and a4.elements >= a3.elements
    assert a3.elements % 4 == 0 and a4.elements % 4 == 0
    half = _scene("cantilever_straight", "discretization.elements=24")
    assert choice.auto_keys(half, "fe") == ("integrator", "time_step")
    assert choice.initial_choice(half, "fe").discretization.elements == 24
    # adaptive steps: generalized-alpha (the only integrator with a local error estimate)
    adaptive = _scene("cantilever_straight", "discretization.adaptive=true")
    assert adaptive.discretization.integrator == "generalized-alpha"
    assert choice.auto_keys(adaptive, "fe") == ("elements", "time_step", "tolerance")


def test_the_cost_model_picks_the_integrator_mesh_and_step():
    """ "auto" on a fixed-step cantilever: the cheapest family of runs.scene.cost_model."""
    from runs.scene import cost_model

    for acc in (3e-3, 1e-3, 1e-4):
        sc = _scene("cantilever_straight", f"discretization.accuracy={acc}")
        d = choice.initial_choice(sc, "fe").discretization
        g = sc.groups()
        pick = cost_model.choose(
            acc,
            g.t_star,
            sc.program().duration,
            int(sc.program().duration / sc.output.interval) + 2,
            cost_model.excitation(g.t_star, sc.loading),
        )
        assert (d.integrator, d.elements, d.time_step) == (
            pick.integrator,
            pick.elements,
            pytest.approx(pick.time_step),
        )
        assert pick.predicted_error <= cost_model.SAFETY * acc * (1 + 1e-12)


def test_the_shipped_arch_keeps_its_explicit_discretization():
    arch = _scene("arch")
    d = arch.discretization
    assert None not in (d.elements, d.time_step, d.tolerance)
    assert choice.auto_keys(arch, "fe") == ()
    assert choice.initial_choice(arch, "fe") is arch
    assert d.integrator == "generalized-alpha" and d.adaptive  # ("auto": what the snap needs)


def test_shipped_cantilevers_leave_their_discretization_to_the_accuracy():
    for name in (
        "cantilever_straight",
        "cantilever_curved_plus",
        "cantilever_curved_minus",
        "cantilever_tapered",
    ):
        d = _scene(name).discretization
        assert d.accuracy == 1e-3 and d.elements is None and d.time_step is None, name


@pytest.mark.parametrize(
    "value, words",
    [
        ("discretization.accuracy=0", "discretization.accuracy: 0 is out of range; allowed (0, 1)"),
        ("discretization.accuracy=2", "discretization.accuracy: 2 is out of range; allowed (0, 1)"),
        ("discretization.elements='many'", "discretization.elements: 'many'"),
    ],
)
def test_bad_accuracy_settings_are_refused_with_the_allowed_range(value, words):
    with pytest.raises(SceneError, match="discretization"):
        _scene("cantilever_straight", value)
    try:
        _scene("cantilever_straight", value)
    except SceneError as exc:
        assert words in str(exc), str(exc)


def test_a_missed_target_refines_the_part_that_is_too_large():
    sc = choice.initial_choice(
        _scene("cantilever_straight", "discretization.integrator='generalized-alpha'"), "fe"
    )
    d = sc.discretization
    missed = Estimate([], max_dYm=2e-3, solved=True, max_dYm_time=1.9e-3, max_dYm_space=1e-4)
    nxt = accuracy.refine_choice(sc, "fe", missed, ("elements", "time_step"))
    assert nxt.discretization.elements == d.elements  # the mesh is within its share
    assert nxt.discretization.time_step < 0.7 * d.time_step
    assert accuracy.refine_choice(sc, "fe", missed, ()) is None


# --- the estimate against true errors --------------------------------------------------------

SHIPPED_MOL = {
    "cantilever_straight": "straight_alpha5",
    "cantilever_curved_plus": "curved_plus_alpha10",
    "cantilever_curved_minus": "curved_minus_alpha10",
}


@pytest.mark.parametrize("name", sorted(SHIPPED_MOL))
def test_shipped_scene_estimate_is_within_a_factor_3_of_the_mol_error(name, reference_dir):
    """As shipped (accuracy 1e-3): the estimated max |dYm| against the stored MoL run's
    (N = 100, rtol 1e-8, its own error ~6e-5)."""
    sc = _scene(name, "output.fields=['timeseries']")
    res = run_scene(sc, "fe", out_dir=None, quiet=True)
    s = res.summary
    ref, _ = read_reference(SHIPPED_MOL[name], reference_dir)
    y = np.interp(ref["t"], res.columns["t"], res.columns["Ym"])
    true = float(np.max(np.abs(y - ref["Ym"])))
    e = s["estimate"]["max_dYm"]
    assert s["accuracy"]["met"] is True and e <= 1e-3
    assert 1 / FACTOR <= e / true <= FACTOR, (e, true)
    assert s["estimate"]["resolved"] is True
    assert s["estimate"]["C_c"] is not None and s["estimate"]["C_c"] > 0


def _number(text: str):
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _estimate_check(out, *args) -> list[dict]:
    """``python -m runs.studies.estimate_check --out OUT ARGS``, its rows read back."""
    r = python_module("runs.studies.estimate_check", "--out", str(out), *args, timeout=3600)
    assert r.returncode == 0, r.stderr[-2000:]
    with open(out / "estimate_check.csv", newline="") as f:
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


@pytest.mark.parametrize("name", ["quick_straight", "quick_long", "quick_curved_kappa3"])
def test_specimen_estimate_is_within_a_factor_3_of_a_fine_reference(name, tmp_path):
    """Short protocols (defaults: the slow study has the full ones): the straight beam at a
    fast ramp, a longer thinner beam at a larger radius (L 60 mm, h 2 mm, R 0.5 m, alpha 4),
    and a curved one (kappa0 = 3 /m, alpha 8)."""
    rows = _estimate_check(tmp_path, "--specimen", name, "--accuracy", "1e-3")
    by = {r["quantity"]: r for r in rows if r["reference"] == "fe"}
    r = by["max_dYm"]
    assert r["estimate"] <= 1e-3
    assert 1 / FACTOR <= r["ratio"] <= FACTOR, r


@pytest.mark.parametrize("name", ["quick_straight", "quick_long"])
def test_radau5_estimate_is_within_a_factor_3_of_a_fine_reference(name, tmp_path):
    """The same with radau5 (its finer time companion and the order check): max |dYm| and C_c."""
    rows = _estimate_check(
        tmp_path, "--specimen", name, "--accuracy", "1e-3", "--integrator", "radau5"
    )
    for r in rows:
        if r["reference"] == "fe" and r["quantity"] in ("max_dYm", "C_c"):
            assert 1 / FACTOR <= r["ratio"] <= FACTOR, r


def _outside(rows):
    return [
        r
        for r in rows
        if r["reference"] == "fe"
        and r["true_error"] is not None
        and not (1 / FACTOR <= r["ratio"] <= FACTOR)
    ]


PESSIMISTIC_ONSETS = {
    (name, acc, q)
    for name, accs in (("own_L70_h2.1_alpha12", (1e-3, 1e-4)), ("curved_minus", (1e-4,)))
    for acc in accs
    for q in ("C_c", "Omega_c", "t_c")
}
"""Onsets whose error bar is an upper bound, 3.2-17 times the true error (docs: verification,
the error estimate): the true Ym error passes near a zero of its ringing at the crossing, and
the crossing error's floor (a third of the nearby envelope) is then far above it."""


@pytest.mark.slow
def test_estimate_check_study_every_specimen_and_both_targets(tmp_path):
    """The full study: every specimen (the shipped cantilevers and arch, other geometries,
    arches below and above the snap), targets 1e-3 and 1e-4: max |dYm| over the whole run
    (arches: also up to the snap decision), C_c, Omega_c, t_c and t_snap within a factor of 3
    of the fine FE reference, except the onsets of :data:`PESSIMISTIC_ONSETS`, which must
    still not be optimistic."""
    rows = _estimate_check(tmp_path)
    outside = _outside(rows)
    known = [
        r for r in outside if (r["specimen"], r["accuracy"], r["quantity"]) in PESSIMISTIC_ONSETS
    ]
    assert all(r["ratio"] > 3 for r in known), known
    assert [r for r in outside if r not in known] == []


@pytest.mark.slow
def test_estimate_check_study_with_radau5(tmp_path):
    """The cantilever specimens with radau5 (README, Error bars: "With radau5")."""
    names = [
        "straight",
        "curved_plus",
        "curved_minus",
        "tapered",
        "straight_alpha1.5",
        "long_L60_h2_R500",
        "curved_kappa3_alpha8",
        "large_L80_h2.3_R700_kappa-2",
        "fast_alpha20_transient",
    ]
    argv = ["--integrator", "radau5"]
    for n in names:
        argv += ["--specimen", n]
    assert not _outside(_estimate_check(tmp_path, *argv))


def test_the_one_line_report_carries_the_error_bars_and_the_target():
    from runs.cli.report import report_line

    s = {
        "C_c": 7.91353,
        "Omega_c": 10.01264,
        "t_c": 4.15251,
        "Ym_final": -0.35,
        "wall_time": 1.5,
        "wall_time_total": 3.0,
        "estimate": {
            "C_c": 3.1e-4,
            "Omega_c": 1.4e-4,
            "t_c": 2e-5,
            "resolved": True,
            "wall_time": 1.2,
        },
        "accuracy": {"target": 1e-3, "estimated_error": 9e-4, "met": True, "attempts": [{}]},
    }
    line = report_line(s)
    assert line.startswith(
        "C_c = 7.9135 ± 0.0003 (Omega_c = 10.01264 ± 0.00014 rad/s, t_c = 4.15251 ± 0.00002 s)"
    ), line
    assert "max |dYm| = 0.0009 (target 0.001: met)" in line
    # the time outside the solve is named for what it was: the companions' and the rest
    assert line.endswith("wall 1.50 s (+1.20 s estimate, +0.30 s set-up and outputs)"), line
    s["accuracy"].update(estimated_error=2e-3, met=False, attempts=[{}, {}])
    s["estimate"]["resolved"] = False
    line = report_line(s)
    assert "NOT met" in line and "unresolved" in line and "1 earlier run and set-up)" in line
    # no estimate ran (error_estimate = false): no "estimate" in the wall times
    del s["estimate"]
    s["accuracy"] = {"target": 1e-3, "estimated_error": None, "met": None, "attempts": [{}]}
    line = report_line(s)
    assert "estimate" not in line and line.endswith("(+1.50 s set-up and outputs)"), line


def test_the_large_specimen_is_outside_radau5s_asymptotic_range_at_its_first_steps():
    """Why the order check exists (README, Error bars: "With radau5"): from 82 to 41 ms the
    large specimen's error only halves, where order 4 says 16; from 41 to 21 ms it falls by 12
    (``python -m runs.studies.time_range``, its table read back)."""
    steps = ("0.0823603", "0.0411802", "0.0205901")
    r = python_module("runs.studies.time_range", *(a for s in steps for a in ("--step", s)))
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [ln.split("|") for ln in r.stdout.splitlines() if ln.startswith("| ") and "e-" in ln]
    e82, e41, e21 = (float(cells[2]) for cells in rows)
    assert e82 / e41 < 4.0
    assert e41 / e21 > 8.0


@pytest.mark.parametrize("integrator", ["generalized-alpha", "radau5"])
def test_lean_companions_give_the_full_companions_estimate(integrator):
    """Companions that compute Ym alone (the run's own solver where the mesh is the run's)
    give the estimate of companions run in full, to round-off."""
    from runs.run.companion_runs import Solvers, companion_step

    sc = _scene(
        "cantilever_straight",
        f"discretization.integrator='{integrator}'",
        "loading.duration=1.5",
        "output.fields=['timeseries']",
        "discretization.error_estimate=false",
    )
    res = run_scene(sc, "fe", out_dir=None, quiet=True)
    run = choice.initial_choice(sc, "fe")
    on = replace(run, discretization=replace(run.discretization, error_estimate=True))
    from runs.run import make_solver

    solver = make_solver(run, "fe")
    list(solver.solve([0.0, 1e-3]))  # (a used solver: the companions restart it)
    full = companion_step(on, "fe", res.columns, res.summary, Solvers()).estimate
    lean = companion_step(on, "fe", res.columns, res.summary, Solvers(), solver).estimate
    assert full is not None and lean is not None and full.max_dYm > 0
    a, b = full.to_dict(), lean.to_dict()
    assert a.keys() == b.keys()
    for k, v in a.items():
        if isinstance(v, float) and k != "wall_time":
            assert b[k] == pytest.approx(v, rel=1e-9, abs=1e-15), k
        elif k != "wall_time":
            assert b[k] == v, k
