"""The cost model's choice (``runs.scene.cost_model``, pure python: no solver runs)."""

import pytest

from runs.scene.cost_model import (
    ELEMENTS,
    FAMILIES,
    SAFETY,
    choose,
    excitation,
    family,
    family_choice,
)

KW = dict(t_star=0.095, duration=5.2, rows=2601)


@pytest.mark.parametrize("target", [3e-3, 1e-3, 1e-4, 1e-5])
def test_the_pick_is_the_cheapest_family_and_aims_below_the_target(target):
    each = [family_choice(f, target, **KW) for f in FAMILIES]
    each = [c for c in each if c is not None]
    pick = choose(target, **KW)
    assert pick.predicted_cost == min(c.predicted_cost for c in each)
    assert pick.predicted_error <= SAFETY * target * (1 + 1e-12)
    assert pick.elements % 4 == 0 and pick.time_step > 0


def test_a_tighter_target_costs_more_and_refines():
    for fam in FAMILIES:
        a, b = (family_choice(fam, t, **KW) for t in (1e-3, 1e-5))
        assert b.predicted_cost > a.predicted_cost
        assert b.time_step < a.time_step or b.elements > a.elements


def test_steps_stay_within_the_calibrated_range():
    for fam in FAMILIES:
        c = family_choice(fam, 0.5, **KW)
        assert c.time_step <= fam.h_max * KW["t_star"] * (1 + 1e-12)


def test_a_more_abrupt_jerk_asks_for_a_shorter_step():
    class Protocol:
        kind = "protocol"

        def __init__(self, jerk_time):
            self.jerk_time = jerk_time

    smooth, abrupt = (excitation(0.095, Protocol(tj)) for tj in (0.3, 0.03))
    assert abrupt > smooth
    a = choose(1e-3, excitation_ratio=smooth, **KW)
    b = choose(1e-3, excitation_ratio=abrupt, **KW)
    assert b.predicted_cost >= a.predicted_cost
    assert excitation(0.095, Protocol(0.0)) == excitation(0.095, None)  # (not modelled)


def test_a_given_mesh_is_kept_and_a_longer_protocol_costs_more():
    c = choose(1e-3, t_star=0.1, duration=2.0, rows=1001, elements=(24,))
    assert c.elements == 24
    long = choose(1e-3, t_star=0.1, duration=20.0, rows=10001)
    short = choose(1e-3, t_star=0.1, duration=2.0, rows=1001)
    assert long.predicted_cost > short.predicted_cost
    assert family("midpoint") is None and family("radau5") in FAMILIES


def test_unreachable_and_bad_targets_are_refused():
    with pytest.raises(ValueError, match="must lie in"):
        choose(0.0, **KW)
    with pytest.raises(ValueError, match="no integrator reaches"):
        choose(1e-9, **KW, elements=(ELEMENTS[0],))
