"""The physics switches: one definition (``forms.physics``), one place for the static rule."""

from dataclasses import fields

from fem.problem import RodProblem
from forms.physics import SWITCHES, Physics
from runs.scene import key_table, load_scene


def test_no_inertia_means_no_damping_and_no_coriolis():
    assert Physics(inertia=False) == Physics(coriolis=False, damping=False, inertia=False)
    assert Physics(coriolis=True, damping=True).coriolis  # with inertia they stay as asked
    p = RodProblem(
        support="cantilever",
        delta=0.1,
        damping_number=0.5,
        centrifugal_number=lambda T: 2.0,
        euler_number=lambda T: 1.0,
        omega_tstar=lambda T: 3.0,
        duration=1.0,
        inertia=False,
    )
    assert (p.coriolis, p.damping) == (False, False)
    assert p.loads(0.5) == (2.0, 1.0, 0.0)  # no Coriolis coefficient without inertia
    assert Physics.of(p) == p.physics == Physics(inertia=False)


def test_the_switches_are_listed_once_and_the_scene_has_one_key_each():
    assert [s.name for s in SWITCHES] == [f.name for f in fields(Physics)]
    assert Physics().as_dict() == {s.name: True for s in SWITCHES}
    scene_keys = {k: meaning for k, _, _, _, meaning in key_table() if k.startswith("physics.")}
    assert scene_keys == {f"physics.{s.name}": s.meaning for s in SWITCHES}


def test_scene_keeps_what_it_says_and_the_problem_applies_the_rule():
    scene = load_scene(None, ["physics.inertia=false"])
    assert scene.physics.coriolis and scene.physics.damping  # the section as written
    assert scene.to_dict()["physics"]["coriolis"] is True  # so scene.toml and hashes keep it
    prob = scene.rod_problem()
    assert (prob.inertia, prob.coriolis, prob.damping) == (False, False, False)
