"""The time steppers of the FE solver, behind one interface.

- :mod:`fem.steppers.base`: the stepper interface, the dense output, the shared checkpoint
  fields;
- :mod:`fem.steppers.scheme`: generalized-alpha's parameters and update formulas (numpy and
  UFL alike);
- :mod:`fem.steppers.generalized_alpha`: the one-leg generalized-alpha (the default);
- :mod:`fem.steppers.projection`: the velocity projection at rho_inf = 1 (RATTLE);
- :mod:`fem.steppers.collocation`, :mod:`fem.steppers.radau`: Radau IIA;
- :mod:`fem.steppers.endpoint`: the endpoint placement (study-only);
- :mod:`fem.steppers.control`: the local error, its norm and the step controller;
- :mod:`fem.steppers.registry`: which integrators exist, and which a scene may choose.

The package imports none of them, so that the registry loads without DOLFINx.
"""
