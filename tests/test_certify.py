"""Arch runs that stop at their energy certificate (``runs.run.certify``).

On specimens of their own (not the shipped arch's h, L, R, chi, alpha): the run cut at its
certificate is the whole run up to there, its certified well is the one the whole run settles
in, and the summary says so; the settled reading stays where no certificate is issued.
"""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from runs.run import run_scene
from runs.run.certify import certifiable
from runs.scene import SCENES_DIR, load_scene

CHEAP = [
    "discretization.elements=8",
    "discretization.tolerance=1e-4",
    "discretization.error_estimate=false",
    "discretization.outcome_check=false",
    "output.fields=[]",
]
OWN = ["geometry.thickness=0.0021", "geometry.length=0.088", "geometry.radius=0.55"]


def _both(sets):
    """The run cut at its certificate and the whole run, of the arch scene with ``sets``."""
    cut = run_scene(load_scene(SCENES_DIR / "arch.toml", [*CHEAP, *sets]), quiet=True)
    whole = run_scene(
        load_scene(
            SCENES_DIR / "arch.toml", [*CHEAP, *sets, "discretization.stop_at_certificate=false"]
        ),
        quiet=True,
    )
    return cut, whole


def _check_cut_is_the_whole_run_up_to_there(cut, whole):
    n = cut.columns["t"].size
    assert n < whole.columns["t"].size
    for c in ("t", "Ym", "C", "E"):
        np.testing.assert_array_equal(cut.columns[c], whole.columns[c][:n])
    c, w = cut.summary, whole.summary
    assert c["outcome_certified"]["time"] == pytest.approx(c["t_end"])
    a, b = (dict(x["outcome_certified"]) for x in (c, w))
    a.pop("barrier_wall_time"), b.pop("barrier_wall_time")
    assert a == b
    assert c["Ym_post_mean"] is None and w["Ym_post_mean"] is not None
    assert c["complete"] and c["snapped_first_passage"] == w["snapped_first_passage"]


def test_a_first_passage_that_comes_back_is_certified_home():
    """chi = 0.06, alpha = 60: the midpoint enters the other well and returns; certified home
    0.15 s into the hold, where the whole hold also settles."""
    cut, whole = _both([*OWN, "support.end_shortening=0.06", "loading.alpha=60"])
    _check_cut_is_the_whole_run_up_to_there(cut, whole)
    c, w = cut.summary, whole.summary
    assert c["snapped_first_passage"] is True
    assert c["outcome_certified"]["well"] == 1 == w["final_well"]
    assert c["snapped"] is False and w["snapped"] is False
    cert = c["outcome_certified"]
    assert 0 < cert["after_ramp_end"] < 0.5 and cert["margin"] > 0
    assert cert["margin_dimensionless"] > cert["allowance_dimensionless"]


@pytest.mark.slow
def test_a_snap_is_certified_in_the_other_well():
    """h = 1.9 mm, alpha = 25 (8 elements): snapped, certified inverted 0.34 s into the hold;
    the whole hold's mean lies in the inverted well too."""
    cut, whole = _both(["geometry.thickness=0.0019", "loading.alpha=25"])
    _check_cut_is_the_whole_run_up_to_there(cut, whole)
    c, w = cut.summary, whole.summary
    assert c["outcome_certified"]["well"] == -1 == w["final_well"]
    assert c["snapped"] is True and w["snapped"] is True


@pytest.mark.slow
def test_an_uncertified_run_keeps_its_settled_reading():
    """A violent specimen (jerk 30 ms, alpha = 220) at a coarse tolerance: the energy balance's
    residual (its numerical dissipation) exceeds the barrier's height, so no certificate; the
    run goes to the end and reports the settled and first-passage readings."""
    sc = load_scene(
        SCENES_DIR / "arch.toml",
        [
            *CHEAP,
            *OWN,
            "support.end_shortening=0.06",
            "loading.alpha=220",
            "loading.jerk_time=0.03",
        ],
    )
    s = run_scene(sc, quiet=True).summary
    assert s["outcome_certified"]["well"] is None
    assert s["t_end"] == pytest.approx(sc.program().duration)
    assert s["Ym_post_mean"] is not None and s["snapped"] == (s["final_well"] == -1)


def test_what_can_be_certified():
    arch = load_scene(SCENES_DIR / "arch.toml")
    assert certifiable(arch, "fe") and certifiable(arch, "mol")
    assert not certifiable(load_scene(SCENES_DIR / "arch.toml", ["loading.final_hold=0"]), "fe")
    assert not certifiable(load_scene(SCENES_DIR / "cantilever_straight.toml"), "fe")


def test_an_arch_interrupted_before_its_certificate_resumes_to_the_same_one(tmp_path):
    """Stopped in the ramp (t = 3 s) and resumed, the run is certified at the same output in
    the same well, with the uninterrupted run's rows (its energy balance came back with the
    checkpoint: the allowance is the same)."""
    from runs.run import StopState, resume_run
    from tests.support.runs import stopping_solver

    sets = [
        *CHEAP,
        *OWN,
        "support.end_shortening=0.06",
        "loading.alpha=60",
        "output.fields=['timeseries', 'checkpoint']",
    ]
    sc = load_scene(SCENES_DIR / "arch.toml", sets)
    whole = run_scene(sc, quiet=True)
    stop = StopState()
    with pytest.raises(KeyboardInterrupt):
        run_scene(
            sc,
            "fe",
            tmp_path / "r",
            quiet=True,
            solver_factory=stopping_solver(stop, 1500),
            stop=stop,
        )
    res = resume_run(tmp_path / "r", quiet=True)
    a, b = res.summary, whole.summary
    assert a["resumed_from"] and a["complete"]
    assert a["outcome_certified"]["time"] == b["outcome_certified"]["time"]
    assert a["outcome_certified"]["well"] == b["outcome_certified"]["well"] == 1
    assert a["outcome_certified"]["margin"] == pytest.approx(b["outcome_certified"]["margin"])
    np.testing.assert_array_equal(res.columns["Ym"], whole.columns["Ym"])
