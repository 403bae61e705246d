"""Parameter sweeps: ``gyrorod sweep`` runs a scene over a grid of overrides, resumably.

    gyrorod sweep SCENE --grid KEY=START:STOP:NUM [--grid KEY=V1,V2,...] [--set KEY=VALUE ...]
                  [--solver mol|fe] [--workers K] [--out DIR] [--keep-runs] [--retry-failed]
                  [--bisect KEY=LO:HI:TOL --criterion direction|snapped|onset [--scan N]]
    mpiexec -n K gyrorod sweep SCENE ...        # the same, one simulation per MPI rank

The grid is the Cartesian product of the ``--grid`` axes (first axis slowest). ``START:STOP:NUM``
is ``numpy.linspace`` (integers if START and STOP are integers and every value is integral);
``V1,V2,...`` is a list of TOML values. Every axis value is checked against the scene up front, so
an unknown key or an out-of-range value stops the sweep before anything runs, with the scene's
:class:`~runs.errors.SceneError` (a combination of values that is only invalid together is recorded
as a failed point instead).

Where results go (``--out DIR``, default ``results/<scene>-sweep``)::

    DIR/points/<hash>.json   one record per finished point, written atomically as it completes
    DIR/runs/<hash>/         its run directory (only with --keep-runs; output.fields decide files)
    DIR/sweep.csv            one row per point of this sweep (written at the end)
    DIR/critical.csv         with --bisect: one row per point of the remaining grid
    DIR/sweep.json           what was asked and the counts (total, cached, evaluated, failed)

``<hash>`` is a stable hash of the fully resolved scene of the point (base scene + ``--set`` + the
point's overrides, defaults filled in), the solver and the evaluator, so rerunning the same command
skips every stored point: an interrupted sweep resumes, and a bisection (``runs.sweep.critical``)
and a grid over the same scene share runs. A point whose evaluation raised (``SolverError``,
``SceneError``, anything) is stored as ``status = "failed"`` with the error text; the sweep goes on,
and a rerun does not retry it unless ``--retry-failed``.

Parallelism. Locally, points run in ``--workers`` processes started with the "forkserver" (or
"spawn") method, never "fork": forking a process that has imported PETSc/dolfinx is unsafe. Under
``mpiexec -n K`` (detected from the launcher's environment and ``mpi4py``), every rank evaluates
points on its own (MoL uses no MPI; the FE solver builds its mesh on ``COMM_SELF``); with K = 2
the pending points are dealt round-robin ("static"), with K >= 3 rank 0 only coordinates and hands
out one point at a time to the K - 1 others ("dynamic", load-balanced); ``--mpi-schedule``
chooses. Apart from two broadcasts at the start (whether the output directory is usable, and
rank 0's list of points not yet stored) only plain point-to-point messages are used (results go
to rank 0, which writes the tables); every rank writes its own point files into the shared
output directory, and nothing else is shared. Waiting ranks poll with short sleeps instead of
spinning in MPI. With ``--bisect`` the unit of work is one bisection (its runs are sequential),
so the bisections at different grid points run in parallel.

A custom evaluation (tests, other metrics) is any picklable ``f(scene, solver, run_dir) -> dict``
passed as ``evaluate=`` (or ``--evaluator module:function``); the default runs
:func:`runs.run.run_scene` and returns the summary's metrics (``runs.sweep.points.METRICS``).
"""

from runs.sweep.critical import BisectSpec, CriticalResult, find_threshold
from runs.sweep.grid import Axis
from runs.sweep.sweep import SweepResult, run_sweep

__all__ = ["Axis", "BisectSpec", "CriticalResult", "SweepResult", "find_threshold", "run_sweep"]
