"""Onsets that are what they say: the |Ym| = 0.15 rule, buckling or a transient swing.

At alpha = 20 rad/s^2 (E = 1.58) the ramp's jerk in the Euler force sets the rod swinging about
its quasi-static state, and the first swing crosses 0.15 at C ~ 3.5, far below C* = 7.96; |Ym|
then falls back below 0.15 while C still grows, and the rod buckles for good near C = 7.3. The
quasi-static equilibrium under the same E(t) reaches 0.15 at C ~ 5.3 (the paper's mechanism
(II): the Euler force as an imperfection lowers the onset, but not to 3.5). At alpha = 5 the
crossing is the buckling onset the README reports (C_c = 7.91).
"""

import numpy as np
import pytest

from runs.run import run_scene
from runs.scene import SCENES_DIR, load_scene

SETS = [
    "discretization.elements=16",
    "discretization.time_step=4e-3",
    "output.interval=4e-3",
    "output.frame_interval=4e-3",
    "output.fields=[]",
]


def run(alpha, extra=()):
    scene = load_scene(
        SCENES_DIR / "cantilever_straight.toml", SETS + [f"loading.alpha={alpha}", *extra]
    )
    return run_scene(scene, solver="fe", quiet=True).summary


def test_start_of_ramp_swing_is_labelled_transient():
    s = run(20.0)
    assert s["onset"] == "transient"
    assert s["C_c"] == pytest.approx(3.5, abs=0.1)  # the paper's rule fires early
    assert s["C_c"] < 0.5 * s["C_star"]
    assert s["C_star"] == pytest.approx(7.9568, abs=1e-4)
    assert s["C_c_quasistatic"] == pytest.approx(5.33, abs=0.02)
    assert s["C_c"] < s["C_c_quasistatic"] < s["C_c_buckling"] < s["C_star"]
    assert s["C_c_buckling"] == pytest.approx(7.33, abs=0.05) and s["direction_buckling"] == -1


def test_normal_ramp_is_a_buckling_onset():
    s = run(5.0)
    assert s["onset"] == "buckling"
    assert s["C_c"] == pytest.approx(7.913, abs=0.01)  # README: 7.913 (32 P2, 1 ms)
    assert s["C_c_buckling"] == s["C_c"] and s["C_c_quasistatic"] is None


# --- onset classification: buckling or a transient swing ----------------------------------------


def _series(ym, C):
    n = len(ym)
    return {
        "t": np.arange(n, dtype=float),
        "Ym": np.asarray(ym, float),
        "C": np.asarray(C, float),
        "Omega": np.sqrt(np.asarray(C, float)),
    }


def test_classify_onset_transient_then_buckling():
    from postprocess.metrics import classify_onset, onset

    C = np.linspace(2.0, 10.0, 9)
    ym = [0.0, -0.1, -0.2, -0.1, -0.12, -0.14, -0.3, -0.4, -0.4]  # swings through, back, buckles
    cols = _series(ym, C)
    c = classify_onset(cols)
    assert c["onset"] == "transient"
    assert onset(cols)["C_c"] == pytest.approx(3.5)  # the paper's rule: the first crossing
    assert c["C_c_buckling"] == pytest.approx(7.0 + 1.0 / 16) and c["direction_buckling"] == -1


def test_classify_onset_lasting_crossing_and_unloading_are_buckling():
    from postprocess.metrics import classify_onset

    up = _series([0.0, 0.05, 0.2, 0.3, 0.3], [6.0, 7.0, 8.0, 9.0, 9.0])
    assert classify_onset(up)["onset"] == "buckling"
    # buckled, then the program lowers Omega and the rod straightens: not a transient
    down = _series([0.0, 0.2, 0.3, 0.1, 0.0], [6.0, 8.0, 9.0, 7.0, 5.0])
    assert classify_onset(down)["onset"] == "buckling"
    # the same return at a held load is a transient, and there is no buckling onset
    held = _series([0.0, 0.2, 0.3, 0.1, 0.0], [6.0, 8.0, 9.0, 9.0, 9.0])
    c = classify_onset(held)
    assert c["onset"] == "transient" and c["C_c_buckling"] is None
    assert classify_onset(_series([0.0, 0.1, 0.1], [1.0, 2.0, 3.0]))["onset"] is None
