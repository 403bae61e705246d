"""Helpers the tests share: stand-in solvers, small runs, fault injection, the fault campaign.

``runs`` (small runs and their files, stand-in solvers, a solver factory that requests a stop),
``processes`` (``gyrorod`` in a subprocess, process trees), ``inject`` (faults at the operating
system's interface through an audit hook, so that no library code is patched), ``sweeps``
(sweep evaluators picklable by reference), ``problems`` (dimensionless rod problems of the FE
tests), ``extreme_cases`` (scenes at extreme parameters) and the fault and fuzz campaign
(``faults`` with ``fuzz``, ``damage``, ``kills``, ``disk``: ``python -m tests.support.faults``).
"""
