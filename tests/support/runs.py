"""Small runs and their files, stand-in solvers, and a solver factory that asks a run to stop.

The stand-ins go where a run takes its solvers (``run_scene(..., solver_factory=...)``); a stop
is requested through the run's own :class:`~runs.run.StopState`, as the CLI's signal handler
does.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from fem.problem import RodState, SolverError
from runs.run import StopState, make_solver, run_scene
from runs.scene import SCENES_DIR, load_scene

S = [
    "discretization.elements=16",
    "discretization.time_step=0.004",
    "loading.hold_time=0.2",
    "loading.omega_e=8",
]
"""A small run of the straight cantilever (2 s simulated)."""
SHORT = S + ["output.interval=0.01", "output.frame_interval=0.05"]
"""The same with fewer rows and frames."""

MOL_QUICK = [
    "discretization.elements=8",
    "discretization.rtol=1e-6",
    "discretization.atol=1e-8",
]
"""The MoL of tests of what a run writes, not of its accuracy: a constant-Omega run starts
suddenly, which excites every mode of the mesh above atol; N = 16 at rtol 1e-8 costs ~7x as
much for the same files."""


def digest(d: Path) -> dict:
    """{relative path: sha256} of every file under ``d`` (summary.json: without wall times)."""
    out = {}
    for p in sorted(Path(d).rglob("*")):
        if p.is_file():
            data = p.read_bytes()
            if p.name == "summary.json":
                s = json.loads(data)
                for k in ("wall_time", "solver_stats", "resumed_from"):
                    s.pop(k, None)
                data = json.dumps(s, sort_keys=True).encode()
            out[str(p.relative_to(d))] = hashlib.sha256(data).hexdigest()
    return out


def data_files(d: Path) -> dict:
    """The data a run produces (CSV bytes, centreline arrays), for comparisons across runs."""
    out = {"timeseries.csv": hashlib.sha256((d / "timeseries.csv").read_bytes()).hexdigest()}
    with np.load(d / "centreline.npz") as f:
        out["centreline"] = hashlib.sha256(
            b"".join(np.ascontiguousarray(f[k]).tobytes() for k in sorted(f.files))
        ).hexdigest()
    return out


def stopping_solver(stop: StopState, k_stop: int, factory=make_solver):
    """A solver factory whose solvers request ``stop`` after output ``k_stop``.

    As the CLI's signal handler does: the run ends after writing the next output.
    """

    def make(*a, **k):
        s = factory(*a, **k)
        solve = s.solve

        def cut(times, resume=None):
            for item in solve(times, resume=resume):
                yield item
                if item[0] == k_stop:
                    stop.request()

        s.solve = cut
        return s

    return make


def interrupted_run(where: Path, extra=()) -> Path:
    """A finished run in ``where/D`` and an interrupted rerun of it in ``where/D.partial``."""
    sc = load_scene(SCENES_DIR / "cantilever_straight.toml", [*SHORT, *extra])
    d = where / "D"
    run_scene(sc, "fe", d, quiet=True)
    stop = StopState()
    try:
        run_scene(sc, "fe", d, quiet=True, solver_factory=stopping_solver(stop, 12), stop=stop)
    except KeyboardInterrupt:
        pass
    return d


class StandIn:
    """A stand-in solver: rest states at every output (``states`` may change one)."""

    stats: dict = {}

    def solve(self, times, resume=None):
        """Yield ``(k, T, state)`` like the solvers."""
        S = np.linspace(0.0, 1.0, 5)
        for k, T in enumerate(times):
            yield k, T, self.state(k, T, S)

    def state(self, k: int, T: float, S: np.ndarray) -> RodState:
        """The state at output ``k``: the straight rest state."""
        return RodState(T=T, S=S, X=S.copy(), Y=np.zeros(5), theta=np.zeros(5))

    def checkpoint(self):
        """A checkpoint of the stand-in."""
        return {"solver": "fe", "k": 0}


class FailsAt(StandIn):
    """Rest states, then a SolverError at output ``k``."""

    def __init__(self, k):
        self.k = k

    def state(self, k, T, S):
        """The rest state, or the failure at output ``self.k``."""
        if k == self.k:
            raise SolverError("synthetic failure", step=k, T=T, reason="TEST")
        return super().state(k, T, S)


def stand_in(solver) -> callable:
    """A solver factory that returns ``solver`` whatever it is asked for."""
    return lambda *a, **k: solver
