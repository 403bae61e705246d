"""Numerical machinery of gyrorod: the rod problem contract, the MoL reference, the FE solver.

Importing this package does not import DOLFINx; only ``fem.fe`` and the modules it uses do, so
the method-of-lines reference and the postprocessing run on machines without it.
"""
