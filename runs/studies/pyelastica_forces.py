"""The loads of the rotating frame for PyElastica: centrifugal, Euler, Coriolis, damping.

Used by the PyElastica peer (``runs.studies.pyelastica_peer``), which describes the model; the
per-node kernel is compiled by numba (``cache=True``). ``ea`` is None without the optional
extra (``pip install 'gyrorod[peer]'``).
"""

from __future__ import annotations

import numpy as np

try:  # the peer is an optional extra
    import elastica as ea
    from numba import njit
except ImportError:  # pragma: no cover - exercised when the extra is absent
    ea = None


def require() -> None:
    """Raise ImportError (saying how to install it) unless PyElastica is importable."""
    if ea is None:
        raise ImportError("PyElastica is not installed: pip install 'gyrorod[peer]'")


if ea is not None:

    @njit(cache=True)
    def _rotating_frame_forces(pos, vel, mass, damp_per_mass, w, dw, fc, fe, fcor, fext):
        """Add the rotating-frame body forces and the damping to the nodal external forces.

        mass: lumped node masses m_i = rhoA l_i; damp_per_mass: eta / rhoA, so that
        eta l_i = damp_per_mass m_i. fc, fe, fcor: 1.0 or 0.0 (physics switches).
        """
        w2 = fc * w * w
        e = fe * dw
        c = fcor * 2.0 * w
        for i in range(pos.shape[1]):
            m = mass[i]
            x, y = pos[0, i], pos[1, i]
            vx, vy = vel[0, i], vel[1, i]
            fext[0, i] += m * (w2 * x + e * y + c * vy - damp_per_mass * vx)
            fext[1, i] += m * (w2 * y - e * x - c * vx - damp_per_mass * vy)

    class RotatingFrameForces(ea.NoForces):
        """Centrifugal, Euler and Coriolis forces of the rotating frame, and viscous damping.

        The rotation is about e_z through the origin; ``omega``, ``domega`` are tables of
        Omega, dOmega/dt at the mid-step times (k + 1/2) dt where PositionVerlet evaluates the
        forces, so the table lookup is exact and costs nothing per step.
        """

        def __init__(
            self, omega, domega, dt, damping_per_mass, centrifugal=True, euler=True, coriolis=True
        ):
            super().__init__()
            self.omega = np.asarray(omega, float)
            self.domega = np.asarray(domega, float)
            self.dt = float(dt)
            self.damp = float(damping_per_mass)
            self.switches = (float(centrifugal), float(euler), float(coriolis))

        def apply_forces(self, system, time=0.0):
            k = min(int(time / self.dt), self.omega.size - 1)
            _rotating_frame_forces(
                system.position_collection,
                system.velocity_collection,
                system.mass,
                self.damp,
                self.omega[k],
                self.domega[k],
                *self.switches,
                system.external_forces,
            )

    class Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
        """A PyElastica simulator with constraints and forcing."""
