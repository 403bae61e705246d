"""The rod's surface strain, and the warning when it leaves the model's small-strain range.

The model is a Kirchhoff rod of a linearly elastic material (moment B (kappa - kappa0)): it
assumes small strains. The bending strain at the surfaces, |kappa - kappa0| h(s) / 2, says how
far a run is from that; :data:`STRAIN_LIMIT` is where the docs (known limitations) put the end
of the range, and a run that passes it says so once, in its summary's ``warnings`` (the
command line prints them on stderr).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fem.problem import RodState
from postprocess.metrics import surface_strain
from runs.scene.model import Scene

STRAIN_LIMIT = 0.05
"""The largest surface strain |kappa - kappa0| h / 2 taken as small (see the docs: known
limitations, where the number is justified): at 5 % a neo-Hookean solid's stress differs from
the linear law's by 5 % and the thickness is a tenth of the radius of curvature."""


@dataclass(frozen=True)
class StrainGauge:
    """The surface strain of a scene's rod at a frame (:meth:`at_nodes`, :meth:`largest`).

    Attributes:
        length: L [m].
        thickness: h(s) [m] of the arclength s [m] (``Scene.thickness_at``).
        kappa0: the natural curvature L kappa0 of S = s / L (dimensionless, the solvers').
    """

    length: float
    thickness: Callable[[np.ndarray], np.ndarray]
    kappa0: Callable[[np.ndarray], np.ndarray]
    _nodes: dict = field(default_factory=dict, compare=False, repr=False)
    """(S, h(L S), kappa0(S)) of the latest nodes: a run's outputs share them, and evaluating
    the profiles was most of a row's strain."""

    @classmethod
    def of(cls, scene: Scene) -> StrainGauge:
        """The gauge of a scene's rod."""
        return cls(scene.geometry.length, scene.thickness_at, scene.rod_problem().kappa0)

    def at_nodes(self, state: RodState) -> np.ndarray | None:
        """|kappa - kappa0| h / 2 at each node of ``state`` (None: the solver gives no kappa)."""
        if state.kappa is None:
            return None
        L, S = self.length, np.asarray(state.S, float)
        cached = self._nodes.get("S")
        if cached is None or cached.shape != S.shape or not np.array_equal(cached, S):
            self._nodes.update(S=S.copy(), h=self.thickness(L * S), kappa0=self.kappa0(S))
        change = (np.asarray(state.kappa, float) - self._nodes["kappa0"]) / L
        return surface_strain(change, self._nodes["h"])

    def largest(self, state: RodState) -> float:
        """The largest surface strain along the rod (nan without kappa)."""
        e = self.at_nodes(state)
        return float(np.max(e)) if e is not None and e.size else float("nan")


def strain_warnings(columns: dict) -> list[str]:
    """The summary's ``warnings`` about strain: one line if the run passed the limit, else none."""
    e = np.asarray(columns.get("max_surface_strain", ()), float)
    if not e.size or not np.any(np.isfinite(e)):
        return []
    k = int(np.nanargmax(e))
    if e[k] <= STRAIN_LIMIT:
        return []
    return [
        f"the surface strain |kappa - kappa0| h/2 reaches {100 * e[k]:.1f} % (t = "
        f"{float(columns['t'][k]):.4g} s), beyond the {100 * STRAIN_LIMIT:.0f} % up to which "
        "a Kirchhoff rod of a linear material is a fair model (see the docs: known limitations)"
    ]
