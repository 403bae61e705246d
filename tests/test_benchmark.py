"""The work-precision bookkeeping of the benchmark (``postprocess.work_precision``), and the
tables of the accuracy-cost study read back from its CSV."""

import math

import pytest

from postprocess.work_precision import max_error, ratios, time_at_error
from tests.support.processes import python_module


def _rows(family, pts):
    return [{"family": family, "wall_time": w, "error": e} for w, e in pts]


def test_time_at_error_interpolates_log_log_along_the_pareto_front():
    # error ~ wall^-2: 1e-2 at 1 s, 1e-4 at 10 s; a dominated run (slower, worse) is ignored
    rows = _rows("a", [(1.0, 1e-2), (10.0, 1e-4), (5.0, 5e-2), (math.nan, math.nan)])
    assert time_at_error(rows, "a", 1e-3) == pytest.approx(10**0.5)
    assert time_at_error(rows, "a", 1e-2) == pytest.approx(1.0)
    assert math.isnan(time_at_error(rows, "a", 1e-5))  # never reached
    assert time_at_error(rows, "a", 1.0) == pytest.approx(1.0)  # the cheapest already beats it


def test_ratios_pair_each_fe_family_with_each_peer():
    rows = _rows("fe_fixed", [(1.0, 1e-2), (4.0, 1e-4)]) + _rows(
        "mol", [(10.0, 1e-2), (40.0, 1e-4)]
    )
    r = ratios(rows, 1e-3)
    t_fe, t_mol, ratio = r[("fe_fixed", "mol")]
    assert ratio == pytest.approx(0.1) and t_fe == pytest.approx(2.0)
    assert math.isnan(r[("fe_adaptive", "mol")][2])


def test_max_error_on_common_times_or_by_interpolation():
    import numpy as np

    t = np.linspace(0.0, 1.0, 11)
    assert max_error(t, t**2, t, t**2 + 0.5 * t) == pytest.approx(0.5)
    fine = np.linspace(0.0, 1.0, 101)
    assert max_error(t, 2 * t, fine, 2 * fine) == pytest.approx(0.0, abs=1e-12)


def test_accuracy_cost_tables_put_another_integrator_beside_the_default(tmp_path):
    """``python -m runs.studies.accuracy_cost --table CSV``: the tables of an earlier run."""
    from postprocess.io import write_csv

    def row(solver, wall, dt=4.75e-3):
        return {
            "scene": "cantilever_straight",
            "accuracy": 1e-3,
            "solver": solver,
            "elements": 12,
            "time_step": dt if solver != "mol" else None,
            "runs": 1,
            "estimated_error": 9e-4,
            "true_error": 8e-4,
            "met": True,
            "wall_run": wall / 2,
            "wall_total": wall,
        }

    rows = [row("fe", 3.0), row("mol", 18.0), row("fe-radau5", 1.5, 0.05)]
    write_csv(tmp_path / "accuracy_cost.csv", list(rows[0]), rows)
    r = python_module("runs.studies.accuracy_cost", "--table", str(tmp_path / "accuracy_cost.csv"))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[2].endswith("| 6.0 |")  # MoL / FE, in total
    assert "radau5: N, dt [ms], runs" in lines[4]
    assert lines[6] == (
        "| cantilever_straight | 0.001 | 12, 4.75, 1 | 12, 50.00, 1 | "
        "9.0e-04 / 8.0e-04; 9.0e-04 / 8.0e-04 | 3.00 / 1.50 | 2.0 |"
    )
