"""Scene model: defaults, dimensionless groups, overrides and one test per validation error."""

import math

import pytest

from runs.cli import main
from runs.scene import SCENES_DIR, SceneError, key_table, load_scene, scene_from_dict


def test_groups_match_hand_computation():
    s = load_scene(
        None, ["geometry.length=0.05", "geometry.thickness=0.002", "geometry.radius=0.5"]
    )
    E, rho, eta, b, h, L, R = 1.164e6, 1170.0, 0.0323, 0.01, 0.002, 0.05, 0.5
    B, rhoA = E * b * h**3 / 12, rho * b * h
    g = s.groups()
    t_star = math.sqrt(rhoA * L**4 / B)
    assert g.t_star == pytest.approx(t_star, rel=1e-14)
    assert g.delta == pytest.approx(L / R)
    assert g.damping_number == pytest.approx(eta * L**4 / (B * t_star))
    assert g.centrifugal_number(10.0) == pytest.approx(rhoA * 100 * R * L**3 / B)
    assert g.euler_number(5.0) == pytest.approx(rhoA * 5 * R * L**3 / B)
    # Coriolis coefficient: (Omega t*)^2 = delta C
    p = s.rod_problem()
    T = 0.7 * p.duration
    assert p.omega_tstar(T) ** 2 == pytest.approx(g.delta * p.centrifugal_number(T), rel=1e-12)


def test_kappa0_hat_and_problem_profiles():
    s = load_scene(None, ["geometry.natural_curvature=1.5"])
    assert s.groups().kappa0_hat == pytest.approx(1.5 * s.geometry.length)
    s = load_scene(None, ["geometry.thickness={inner=0.001, outer=0.002}"])
    p = s.rod_problem()
    assert float(p.thickness_ratio(0.0)) == pytest.approx(0.5)
    assert float(p.stiffness(0.0)) == pytest.approx(0.125)
    assert float(p.mass(1.0)) == pytest.approx(1.0)


@pytest.mark.parametrize("path", sorted(SCENES_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_scenes_load(path):
    s = load_scene(path)
    assert s.rod_problem().duration > 0


def test_arch_scene_has_the_papers_centrifugal_number():
    s = load_scene(SCENES_DIR / "arch.toml")
    assert s.groups().centrifugal_number(12.0) == pytest.approx(373.0, rel=1e-5)


@pytest.mark.parametrize(
    "override, fragment",
    [
        (
            "material.youngs_modulus=0",
            "material.youngs_modulus: 0 is out of range; allowed (0, inf)",
        ),
        ("material.youngs_modulus=-1e6", "material.youngs_modulus"),
        ("material.density=-5", "material.density: -5 is out of range"),
        ("material.damping=-0.1", "material.damping: -0.1 is out of range; allowed [0, inf)"),
        ("geometry.length=0", "geometry.length: 0 is out of range"),
        ("geometry.length=nan", "geometry.length: nan is not finite"),
        ("geometry.radius=inf", "geometry.radius: inf is not finite"),
        ("geometry.thickness=0.02", "geometry.thickness: 0.02 m is not below geometry.width"),
        ("geometry.width=0.5", "geometry.width: 0.5 m is not below geometry.length"),
        (
            "support.end_shortening=1.0",
            "support.end_shortening: 1.0 is out of range; allowed (0, 1)",
        ),
        ("support.end_shortening=0", "support.end_shortening: 0 is out of range"),
        ("support.kind='clamped'", "support.kind: 'clamped' is not allowed; allowed one of"),
        ("geometry.length='long'", "geometry.length: 'long' is a string, expected a number"),
        ("physics.euler=1", "physics.euler: 1 is an integer, expected true or false"),
        ("discretization.elements=10.5", "discretization.elements: 10.5 is a number, expected an"),
        (
            "discretization.elements=1",
            "discretization.elements: 1 is out of range; allowed auto or [2, 8000]",
        ),
        (
            "discretization.rho_inf=1.5",
            "discretization.rho_inf: 1.5 is out of range; allowed [0, 1]",
        ),
        ("discretization.rtol=0", "discretization.rtol: 0 is out of range"),
        ("geometry.lenght=0.05", "geometry.lenght: unknown key; did you mean 'length'?"),
        ("geometri.length=0.05", "geometri: unknown key; did you mean 'geometry'?"),
        ("loading.omega_e=4", "loading.omega_e: 4.0 rad/s must exceed loading.omega_0"),
        ("loading.alpha=1000", "loading.alpha: 1000.0 rad/s^2 makes the ramp"),
        ("output.fields=['vtk']", "output.fields: ['vtk'] is not allowed"),
        ("output.interval=0.1", "output.frame_interval: 0.02 s must be at least output.interval"),
        ("geometry.thickness={inner=0.001}", "geometry.thickness: a table must have keys"),
        (
            "geometry.thickness={s=[0, 0.01], values=[0.001, 0.001]}",
            "geometry.thickness.s: must run from 0 to geometry.length",
        ),
        ("solver.petsc={snes_monitor=[1]}", "solver.petsc.snes_monitor"),
    ],
)
def test_validation_errors_name_field_value_range(override, fragment):
    with pytest.raises(SceneError) as exc:
        load_scene(None, [override])
    assert fragment in str(exc.value)


def test_section_must_be_a_table():
    with pytest.raises(SceneError, match=r"geometry: expected a table \[geometry\], got a number"):
        scene_from_dict({"geometry": 3.0})


def test_malformed_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nlength = 1\n")
    with pytest.raises(SceneError, match="malformed TOML"):
        load_scene(bad)
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "missing.toml")


def test_cli_reports_bad_input_and_exits_nonzero(tmp_path, capsys):
    rc = main(
        [
            "run",
            str(SCENES_DIR / "cantilever_straight.toml"),
            "--set",
            "geometry.length=-1",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert rc == 2
    assert "geometry.length: -1 is out of range" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing that looks like output


def test_unwritable_output_directory(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    rc = main(["run", "cantilever_straight", "--out", str(blocker / "sub"), "--quiet"])
    assert rc == 2
    assert "output directory is not writable" in capsys.readouterr().err


def test_key_table_covers_every_key_with_unit_and_range():
    rows = key_table()
    keys = {r[0] for r in rows}
    assert {
        "geometry.length",
        "material.youngs_modulus",
        "loading.alpha",
        "support.end_shortening",
        "physics.coriolis",
    } <= keys
    assert all(r[1] and r[3] and r[4] for r in rows)


def test_frame_interval_must_be_a_multiple_of_the_interval():
    with pytest.raises(SceneError) as exc:
        load_scene(None, ["output.interval=0.01", "output.frame_interval=0.025"])
    assert str(exc.value) == (
        "output.frame_interval: 0.025 s is not a whole multiple of "
        "output.interval = 0.01 s (frames are written at output rows); "
        "allowed e.g. 0.02 or 0.03"
    )
    # multiples within round-off are accepted (0.3 / 0.1 = 2.9999999999999996)
    assert load_scene(None, ["output.interval=0.1", "output.frame_interval=0.3"])


def test_with_program_writes_a_scene_that_reruns_the_same_loading(tmp_path):
    import numpy as np
    import tomli_w

    base = load_scene(SCENES_DIR / "cantilever_straight.toml")
    s = base.with_program(
        omega=lambda t: 12.0 * (1 - np.exp(-t)), domega=lambda t: 12.0 * np.exp(-t), duration=6.0
    )
    assert s.loading.kind == "samples" and s.omega_program is None
    path = tmp_path / "scene.toml"
    path.write_text(tomli_w.dumps(s.to_dict()))
    again = load_scene(path).program()
    x = np.linspace(0.0, 6.0, 3001)
    for f in ("omega", "domega", "phi"):
        assert np.array_equal(getattr(again, f)(x), getattr(s.program(), f)(x)), f
    assert again.duration == 6.0
    assert abs(again.omega(2.0) - 12.0 * (1 - math.exp(-2.0))) < 1e-8
    # other kinds keep their scene files free of sample arrays
    assert "samples" not in tomli_w.dumps(base.to_dict())


def test_with_program_refuses_a_domega_that_is_not_the_derivative():
    import numpy as np

    base = load_scene(None)
    with pytest.raises(
        SceneError,
        match=r"with_program: domega is not the derivative of omega: "
        r"the largest mismatch is over t = \[0, ",
    ):
        base.with_program(
            omega=lambda t: 12.0 * (1 - np.exp(-2 * t)),
            domega=lambda t: 12.0 * np.exp(-t),
            duration=6.0,
        )
    with pytest.raises(SceneError, match="duration: -1 is not allowed"):
        base.with_program(np.sin, np.cos, -1)


@pytest.mark.parametrize(
    "sets, fragment",
    [
        (
            [
                "loading.kind='samples'",
                "loading.samples_t=[0.0, 1.0]",
                "loading.samples_omega=[0.0]",
                "loading.samples_domega=[0.0, 0.0]",
            ],
            "loading.samples: t, omega and domega must be arrays",
        ),
        (
            [
                "loading.kind='samples'",
                "loading.samples_t=[0.0, 2.0, 1.0]",
                "loading.samples_omega=[0.0, 1.0, 1.0]",
                "loading.samples_domega=[0.0, 0.0, 0.0]",
            ],
            "loading.samples: t must start at 0 and not decrease",
        ),
        (["loading.samples_t=[0.0, 1.0]"], "samples are used only with loading.kind = 'samples'"),
        (["loading.kind='samples'", "loading.samples_t=[0.0, 'a']"], "loading.samples_t[1]: 'a'"),
    ],
)
def test_sample_tables_are_validated(sets, fragment):
    with pytest.raises(SceneError) as exc:
        load_scene(None, sets)
    assert fragment in str(exc.value)
