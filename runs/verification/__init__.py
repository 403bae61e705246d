"""Verification of a scene's discretization and of the FE solver against the MoL reference.

``convergence`` runs a user's scene on a ladder of meshes or time steps and reports the
observed orders (``gyrorod convergence``); ``reference`` computes and stores the MoL
reference data the test suite compares the FE solver with (``python -m
runs.verification.reference``).
"""
