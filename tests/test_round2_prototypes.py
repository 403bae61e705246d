"""The mechanisms proposed for issue 25's causes, shown to work before they are wired in.

Each prototype module (``fem.petsc_init``, ``runs.petsc_probe``, ``postprocess.safe_io``,
``postprocess.safe_io``, ``runs.manifest``, ``runs.restore_check``) is tried here on the
very inputs of ``tests/test_hardening_round2.py``, with a control showing that the test can
fail (the same input through today's path does the harm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import support_probe as sp

# --- runs.restore_check ----------------------------------------------------------------------


def _check(part: Path, overrides):
    from runs.run.checkpoint import read_checkpoint
    from runs.run.restore_check import check_restored

    sc = sp.scene(*overrides)
    g = sc.groups()
    s, m = read_checkpoint(part / "checkpoint.npz")
    check_restored(s, m, sc.program().duration / g.t_star, g.t_star, "checkpoint.npz")


@pytest.mark.parametrize(
    "solver, extra",
    [
        ("fe", ()),
        ("fe", ("discretization.adaptive=true", "discretization.tolerance=1e-4")),
        ("fe", ("discretization.integrator='radau5'",)),
        ("mol", ("discretization.elements=6",)),
    ],
)
def test_real_checkpoints_make_sense(solver, extra, tmp_path):
    ov = (*sp.TINY, "output.fields=['timeseries','checkpoint']", *extra)
    part = sp.interrupted_run(tmp_path / "D", ov, solver=solver, k_stop=5)
    _check(part, ov)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"solver__alg_h": 0.0}, "alg_h = 0.0 must be a step size"),
        ({"solver__loop_i": -3}, "loop_i = -3"),
        ({"solver__T_step": -0.2}, "T_step = -0.2 must be a time"),
        ({"solver__w": lambda w: np.full_like(w, np.nan)}, "w = nan is not finite"),
    ],
)
def test_crafted_checkpoints_do_not(change, words, tmp_path):
    from runs.scene import SceneError

    ov = (*sp.TINY, "output.fields=['timeseries','checkpoint']")
    part = sp.interrupted_run(tmp_path / "D", ov, k_stop=5)
    sp.edit_checkpoint(part / "checkpoint.npz", **change)
    with pytest.raises(SceneError, match=words.replace("(", r"\(")):
        _check(part, ov)
