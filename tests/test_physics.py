"""The physics switches: one class (``fem.problem.Physics``), one place for the static rule."""

from fem.problem import Physics, RodProblem
from runs.scene import load_scene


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
    assert Physics.of(p) == Physics(inertia=False)


def test_scene_keeps_what_it_says_and_the_problem_applies_the_rule():
    scene = load_scene(None, ["physics.inertia=false"])
    assert scene.physics.coriolis and scene.physics.damping  # the section as written
    assert scene.to_dict()["physics"]["coriolis"] is True  # so scene.toml and hashes keep it
    prob = scene.rod_problem()
    assert (prob.inertia, prob.coriolis, prob.damping) == (False, False, False)
