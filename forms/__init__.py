"""The physics of gyrorod: the switches and the semi-discrete UFL forms of the rotating rod.

:mod:`forms.physics` holds the physics switches (plain Python), :mod:`forms.rod` the residual
terms and the energies beside them (UFL). Nothing in this package creates Functions, meshes,
files or solvers. The package imports neither module, so that the switches load without UFL.
"""
