"""Property-based fuzzing of scenes, --set, the API and run files (issue 25), a small budget.

The families and properties are ``tests/fuzz_round2.py``'s (no traceback, a documented exit
code, nothing written outside the run, no hang, a damaged resume refused or giving the
uninterrupted answer). The default suite runs a few dozen derandomized cases per family in
seconds; ``GYROROD_FUZZ_EXAMPLES=N`` sets the cases per family, and the ``slow`` test runs the
long campaign (``python tests/fuzz_round2.py`` prints its table).
"""

from __future__ import annotations

import os

import fuzz_round2 as fz
import pytest

N = int(os.environ.get("GYROROD_FUZZ_EXAMPLES", "0"))


def check(t: fz.Tally) -> None:
    bad = t.counts["traceback"] + t.counts["hang"] + t.counts["lost"]
    assert bad == 0, f"{t.row()}\n" + "\n".join(t.notes[:5])


def run(name: str, default: int) -> fz.Tally:
    t = fz.Tally(name)
    fz.FAMILIES[name](t, N or default)
    assert t.tried >= 1
    return t


FAMILIES = [
    ("scene-trees", 60),
    ("set-strings", 60),
    ("api-replace", 40),
    ("api-program", 40),
    ("cli-set", 3),
    ("signals-companions", 2),
    ("signals-render", 1),
]
"""(family, cases in the default suite)."""


@pytest.mark.parametrize("family, cases", [pytest.param(f, n, id=f) for f, n in FAMILIES])
def test_a_few_dozen_cases(family, cases):
    """In-process families: dozens of cases in seconds; cli-set: three runs of a short scene;
    the signal families: a run's companions and a render, each stopped at a random moment."""
    check(run(family, cases))


def test_the_properties_catch_what_they_are_meant_to():
    """The checker itself: a traceback, a hang, an outside write and two lines are findings."""
    import support_probe as sp

    assert fz.one_line("geometry.length: -1 is out of range; allowed (0, inf) m")
    assert not fz.one_line("two\nlines: x") and not fz.one_line("x" * 2000 + ": y")
    o = sp.Outcome(["x"], 1, "", "Traceback (most recent call last):\n  boom", 0.1)
    assert sp.problems_of(o)
    assert sp.problems_of(sp.Outcome(["x"], -9, "", "", 60.0, timed_out=True))
    assert sp.problems_of(sp.Outcome(["x"], 2, "", "a: b\nc: d\ne: f\n", 0.1), lines=2)
    assert sp.differences({"a": ("file", 1, "x")}, {}) == ["a deleted"]


@pytest.mark.slow
@pytest.mark.parametrize("family", list(fz.CAMPAIGN))
def test_the_long_campaign(family):
    """python tests/fuzz_round2.py: the numbers of docs/verification.md (under load, a case
    near its time limit may count as a hang: run it on a quiet machine)."""
    t = fz.Tally(family)
    fz.FAMILIES[family](t, N or fz.CAMPAIGN[family])
    check(t)
