"""Quasi-static analyses of a scene's rod: its buckling threshold and equilibrium branches.

``gyrorod buckling`` and ``gyrorod branch`` (``runs.cli``) are their command lines.

``buckling`` computes C* of the rod made straight and unloaded (FE eigenproblem and shooting),
which a run's onset classification also reads; ``branch`` traces equilibrium branches with
their stability, folds and bifurcations.
"""
