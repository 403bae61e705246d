"""``gyrorod buckling SCENE``: the FE threshold C* of a scene's rod and Omega*, checked against
independent shooting solutions of the same linear problem (same delta, same sections)."""

import json
import math

import pytest

from fem.references import cantilever_threshold, tapered_threshold
from fem.weakly_nonlinear import weakly_nonlinear_constants
from runs.cli import main
from runs.equilibrium.buckling import scene_buckling, threshold
from runs.scene import SCENES_DIR, load_scene


def scene(name, sets=()):
    return load_scene(SCENES_DIR / f"{name}.toml", list(sets))


@pytest.mark.parametrize("delta", [0.0, 0.5, 1.38, 5.0])
def test_general_shooting_is_the_weakly_nonlinear_threshold_for_a_uniform_rod(delta):
    # two formulations (Y and its integral as states, against the double integral J):
    # the same eigenvalue to the integrators' tolerance
    assert cantilever_threshold(delta) == pytest.approx(
        weakly_nonlinear_constants(delta)["C_star"], rel=1e-11
    )


@pytest.mark.parametrize("delta", [0.0, 0.1143, 1.38])
@pytest.mark.parametrize("inner", [1.0, 0.4])
def test_the_numpy_propagator_is_the_scipy_shooting(delta, inner):
    """fem.threshold (what a run's onset uses: no scipy) against fem.references (DOP853)."""
    from fem import threshold as numpy_shooting

    h = lambda S: inner + (1.0 - inner) * S  # noqa: E731
    sections = {} if inner == 1.0 else {"b": lambda S: h(S) ** 3, "m": h}
    got = numpy_shooting.cantilever_threshold(delta, **sections)
    assert got == pytest.approx(cantilever_threshold(delta, **sections), rel=1e-10)


def test_tapered_scene_against_the_tapered_column_threshold():
    sc = scene("cantilever_tapered")
    row = scene_buckling(sc, elements=16)
    h = sc.geometry.thickness
    ref = tapered_threshold(h["inner"] / h["outer"], delta=sc.groups().delta)
    assert row["C_star_shooting"] == pytest.approx(ref, rel=1e-12)  # the same problem
    assert ref > 8.3  # the lighter, softer tip: well above the uniform 7.96
    err = abs(row["C_star_fe"] - ref)
    assert err < 1e-5 * ref
    # the printed mesh error is honest: the true error is within a factor 3 of it
    assert row["C_star_fe_error"] / 3 < err < 3 * row["C_star_fe_error"], (err, row)
    assert any("sections vary" in n for n in row["notes"]) and "c1" not in row


def test_straight_scene_against_shooting_and_omega_star_near_10():
    sc = scene("cantilever_straight")
    row = scene_buckling(sc, elements=16)
    ref = weakly_nonlinear_constants(sc.groups().delta)["C_star"]
    assert abs(row["C_star_fe"] - ref) < 3 * row["C_star_fe_error"] + 1e-12
    assert abs(row["C_star_fe"] - ref) < 1e-5 * ref
    k = sc.groups().centrifugal_per_omega2
    assert row["Omega_star"] == pytest.approx(math.sqrt(row["C_star_fe"] / k), rel=1e-12)
    assert 9.9 < row["Omega_star"] < 10.1  # "C* = 7.84 is reached at Omega ~ 10 rad/s" (S.M.)
    assert threshold(sc) == row["C_star_shooting"]


def test_curved_scene_is_the_straight_rods_threshold_with_a_note():
    row = scene_buckling(scene("cantilever_curved_plus"), elements=8)
    straight = scene_buckling(scene("cantilever_straight"), elements=8)
    assert row["C_star_fe"] == straight["C_star_fe"]
    assert any("natural curvature" in n for n in row["notes"])
    assert row["E_c"] == pytest.approx(0.06 / row["c1"], rel=1e-3)


def test_other_delta_and_no_euler_note(tmp_path):
    sc = scene("cantilever_straight", ["geometry.radius=0.05", "physics.euler=false"])
    row = scene_buckling(sc, elements=8)
    assert row["delta"] == pytest.approx(0.8)
    assert row["C_star_shooting"] == pytest.approx(weakly_nonlinear_constants(0.8)["C_star"])
    assert not any("Euler" in n for n in row["notes"])


def test_cli_scene_and_delta_table(tmp_path, capsys):
    out = tmp_path / "b.json"
    rc = main(
        ["buckling", "cantilever_straight", "--delta", "0", "--fe-elements", "8", "--out", str(out)]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "7.837347" in text and "Omega*" in text
    rows = json.loads(out.read_text())
    assert [r.get("scene") for r in rows] == [None, "cantilever_straight"]


@pytest.mark.parametrize(
    "args, words",
    [
        (["arch"], "gyrorod branch"),
        (["cantilever_straight", "--set", "physics.centrifugal=false"], "centrifugal"),
        (["cantilever_straight", "--fe-elements", "2"], "--fe-elements"),
        (["--set", "geometry.length=0.05"], "needs a SCENE"),
    ],
)
def test_cli_refusals_are_one_line_exit_2(capsys, args, words):
    rc = main(["buckling", *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and words in err, err
