"""Running one scene: the loop, what it writes, checkpoints and resume, companions, accuracy.

:func:`run_scene` runs a scene and writes its result files (:func:`resume_run` continues an
interrupted one); :func:`solve_columns` runs it for its time series only. The modules:
``solver`` (the solver of a scene), ``loop`` (one run), ``outputs`` (the rows and files it
writes), ``checkpoint`` and ``resume``, ``sanity`` (no absurd state is written), ``summary``
(summary.json), ``companions`` / ``companion_runs`` / ``estimate`` (error bars from companion
runs), ``outcome`` (an arch's snap outcome and its check), ``onset`` (buckling or transient),
``accuracy`` (accuracy on demand), ``rundir`` (run directories, one writer at a time),
``stop`` (a stop request) and ``runner`` (the entry points).
"""

from runs.run.companion_runs import solve_columns
from runs.run.loop import RunResult
from runs.run.outputs import output_schedule, timeseries_columns
from runs.run.runner import partial_dir, resume_run, run_scene
from runs.run.solver import SolverFactory, make_solver
from runs.run.stop import StopState
from runs.run.summary import UNFINISHED

__all__ = [
    "UNFINISHED",
    "RunResult",
    "SolverFactory",
    "StopState",
    "make_solver",
    "output_schedule",
    "partial_dir",
    "resume_run",
    "run_scene",
    "solve_columns",
    "timeseries_columns",
]
