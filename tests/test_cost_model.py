"""The cost model's choice (``runs.studies.cost_model``, pure python: no solver runs)."""

import pytest

from runs.studies.cost_model import FAMILIES, SAFETY, choose, family_choice


@pytest.mark.parametrize("target", [3e-3, 1e-3, 1e-4, 1e-5])
def test_the_pick_is_the_cheapest_family_and_aims_below_the_target(target):
    kw = dict(t_star=0.095, duration=5.2, rows=2601)
    each = [family_choice(f, target, **kw) for f in FAMILIES]
    each = [c for c in each if c is not None]
    pick = choose(target, "cantilever", **kw)
    assert pick.predicted_cost == min(c.predicted_cost for c in each)
    assert pick.predicted_error <= SAFETY * target * (1 + 1e-12)
    assert pick.elements % 4 == 0 and pick.time_step > 0


def test_a_tighter_target_costs_more_and_refines():
    kw = dict(t_star=0.095, duration=5.2, rows=2601)
    for fam in FAMILIES:
        a, b = (family_choice(fam, t, **kw) for t in (1e-3, 1e-5))
        assert b.predicted_cost > a.predicted_cost
        assert b.time_step < a.time_step or b.elements > a.elements


def test_a_longer_protocol_takes_more_steps_at_the_same_step():
    short = choose(1e-3, t_star=0.1, duration=2.0, rows=1001)
    long = choose(1e-3, t_star=0.1, duration=20.0, rows=10001)
    assert long.predicted_cost > short.predicted_cost


def test_arches_and_bad_targets_are_refused():
    with pytest.raises(ValueError, match="arches are not modelled"):
        choose(1e-3, "arch")
    with pytest.raises(ValueError, match="must lie in"):
        choose(0.0)
    with pytest.raises(ValueError, match="scene_kind"):
        choose(1e-3, "beam")
