"""Scalar ``fem.Constant`` values set at a step's cost, not at the setter's.

dolfinx's ``Constant.value`` setter makes a new numpy view of the C++ value and an
``np.asarray`` of the new value at every call, about 10 microseconds; a radau5 step sets
thirteen (the loads at every stage and at the step's end, the row scale), a few percent of its
cost on the default mesh. :class:`ScalarConstants` makes the views once and writes into them
(a fraction of a microsecond); assembly reads the same memory, so the forms see the values as
before.
"""

from __future__ import annotations

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

from dolfinx import fem


class ScalarConstants:
    """Scalar Constants set and read through views of their values made once.

    Args:
        constants: scalar ``fem.Constant`` objects (kept alive here with their views).
    """

    def __init__(self, *constants: fem.Constant):
        self.constants = constants
        # (the C++ value's memory, which Constant.value's setter copies into)
        self._views = tuple(c._cpp_object.value for c in constants)
        if any(v.shape != () for v in self._views):
            raise ValueError("ScalarConstants: every constant must be a scalar")

    def set(self, *values: float) -> None:
        """Give the constants these values, in order."""
        for view, v in zip(self._views, values, strict=True):
            view[()] = v

    def get(self, i: int = 0) -> float:
        """The value of constant ``i``."""
        return float(self._views[i])
