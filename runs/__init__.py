"""The scene model, running a scene, sweeps, verification and the command line of gyrorod.

The subsystems, bottom up (each imports only its own and lower ones; ``tests/test_layering.py``
keeps it so): ``runs.scene`` (what to simulate: the keys, validation, files, loading, limits),
``runs.equilibrium`` (quasi-static analyses: buckling threshold, branches), ``runs.run`` (one
run: the loop, its files, checkpoints and resume, companion runs and error bars, accuracy on
demand), ``runs.sweep`` (grids, the point store, bisection, local and MPI workers),
``runs.verification`` (convergence studies, the MoL reference data) and ``runs.cli`` (every
``gyrorod`` subcommand). Studies and scripts are in ``runs.studies``, the paper-figure scripts
in ``runs.figures``; no library module imports either.

Importing this package sets ``OPENBLAS_NUM_THREADS=1`` unless the environment says otherwise:
the solvers' dense solves are small, and threaded BLAS on few cores slows them down. numpy
reads the variable once, at its first import, so it is set here, before any module of the
package imports numpy (``gyrorod`` and every ``python -m runs...`` import this first).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
