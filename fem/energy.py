"""Energy of the rod in the rotating frame and the work of each load, as a run diagnostic.

In the rotating frame the relative motion obeys (S.M., eq. "elasticasystem")

    d/dT (K + U) = P_centrifugal + P_Euler + P_Coriolis - D,

with K = 1/2 int m |v|^2 (kinetic, relative velocity v = dr/dT), U = 1/2 int b (theta' -
kappa0)^2 (bending), P_x = int m f_x . v the power of each fictitious force and D = int Upsilon
|v|^2 >= 0 the damping's dissipation: the forms of ``forms.rod``, beside the residual terms
they belong to. The contact force does no work: the rod is inextensible
and the clamps do not move (and the free end carries no load). P_Coriolis = 2 w int m (Y_t X_t -
X_t Y_t) vanishes identically (the Coriolis force is normal to v); it is accumulated anyway, as a
check. The works W_x = int P_x dT and the dissipation are accumulated step by step with the
trapezium rule on the powers at the step ends, which is second order, as the schemes are:
``residual`` = K + U - K_0 - U_0 - (W_centrifugal + W_Euler + W_Coriolis - W_damping) then
falls with the step at the scheme's order where the motion is resolved. Numerical dissipation
(generalized-alpha at rho_inf < 1 on modes it does not resolve) shows up in it too: this is how
a user sees whether a violent event, such as an arch's arrest after a snap, was resolved.

Every quantity here is dimensionless (energies in units of B_ref / L); the runner converts to J.
"""

from __future__ import annotations

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem

from fem.constants import ScalarConstants
from fem.discretization import RodDiscretization
from forms.physics import Physics
from forms.rod import (
    bending_energy,
    centrifugal_power,
    coriolis_power,
    dissipation,
    euler_power,
    kinetic_energy,
)

COLUMNS = (
    "E_kinetic",
    "E_bending",
    "W_centrifugal",
    "W_euler",
    "W_coriolis",
    "W_damping",
    "energy_residual",
)
"""The energy columns of ``timeseries.csv`` (all in J there), in order."""


def _integrand(form: ufl.Form):
    """The integrand of a form over the cells (its integrals summed)."""
    parts = form.integrals()
    if any(i.integral_type() != "cell" for i in parts):
        raise ValueError("an energy or power form integrates over the cells only")
    return sum(i.integrand() for i in parts)


class EnergyMeter:
    """Assembles K, U and the load powers at a step's end and accumulates the works.

    Args:
        disc: the discretization (positions and angle are read from its unknown ``disc.w``).
        physics: which loads are on (a load switched off has zero work and is not assembled).
    """

    def __init__(self, disc: RodDiscretization, physics: Physics):
        self.disc = disc
        msh = disc.mesh
        self.v = fem.Function(disc.V_r, name="velocity")
        k = disc.coeffs
        self.C, self.E, self.w = (fem.Constant(msh, 0.0) for _ in range(3))
        self._loads = ScalarConstants(self.C, self.E, self.w)
        r, th, _ = ufl.split(disc.w)
        v, dx = self.v, disc.dx
        forms = {
            "E_kinetic": kinetic_energy(k.m, v, dx),
            "E_bending": bending_energy(k.b, th, k.kappa0, dx),
        }
        powers = {}
        if physics.centrifugal:
            powers["W_centrifugal"] = centrifugal_power(k.m, self.C, k.delta, r, v, dx)
        if physics.euler:
            powers["W_euler"] = euler_power(k.m, self.E, k.delta, r, v, dx)
        if physics.coriolis:
            powers["W_coriolis"] = coriolis_power(k.m, self.w, v, dx)
        if physics.damping:
            powers["W_damping"] = dissipation(k.Upsilon, v, dx)
        self._energy = forms
        self._power = powers
        # every energy and power in one assembly (a vector on a DG0 space with one component
        # per quantity, summed over the cells): a step's end costs one call, not six
        self._names = [*forms, *powers]
        Q = fem.functionspace(msh, ("DG", 0, (len(self._names),)))
        q = ufl.TestFunction(Q)
        integrand = sum(
            _integrand(f) * q[i] for i, f in enumerate([*forms.values(), *powers.values()])
        )
        self._all = fem.form(integrand * dx)
        self._cells = fem.Function(Q)
        self.work = {n: 0.0 for n in COLUMNS[2:6]}
        self._P: dict[str, float] = {}  # the powers at the latest step end
        self._E0 = 0.0  # K + U at the start
        self._T = 0.0  # the latest step end
        self._last: dict[str, float] = {}  # K and U there
        self._prev: tuple[float, dict, dict] | None = None  # (T, works, powers) the end before

    def _evaluate(self, T: float, v: np.ndarray) -> tuple[dict, dict]:
        self._loads.set(*self.disc.problem.loads(T))
        self.v.x.array[:] = v
        b = self._cells.x.array
        b[:] = 0.0
        fem.assemble_vector(b, self._all)
        totals = b.reshape(-1, len(self._names)).sum(axis=0)
        values = dict(zip(self._names, (float(t) for t in totals), strict=True))
        energy = {n: values[n] for n in self._energy}
        power = {n: values[n] for n in self._power}
        return energy, power

    def start(self, T: float, v: np.ndarray) -> None:
        """The state at T (the run's start): K_0, U_0 and the powers; works reset to zero."""
        energy, self._P = self._evaluate(T, v)
        self._E0 = energy["E_kinetic"] + energy["E_bending"]
        self.work = {n: 0.0 for n in COLUMNS[2:6]}
        self._T = T
        self._last = energy
        self._prev = None

    def step(self, T: float, v: np.ndarray) -> None:
        """Accumulate the works over an accepted step ending at T (the unknown is its end)."""
        energy, P = self._evaluate(T, v)
        self._prev = (self._T, dict(self.work), self._P)
        h = T - self._T
        for n, p in P.items():
            self.work[n] += 0.5 * h * (self._P[n] + p)
        self._P, self._T, self._last = P, T, energy

    def values(self) -> dict:
        """The :data:`COLUMNS` at the latest step end (dimensionless)."""
        return self._values(self._last, self.work)

    def values_at(self, T: float, v: np.ndarray) -> dict:
        """The :data:`COLUMNS` at T inside the latest step, the unknown interpolated there.

        K and U are assembled at the interpolated state (``disc.w`` holds it, ``v`` is its
        velocity); each work is the cubic Hermite interpolant of its values and powers at the
        step's two ends (the powers are the works' derivatives), O(h^4) like the positions'.
        """
        energy, _ = self._evaluate(T, v)
        assert self._prev is not None  # (a step was taken: T lies inside it)
        T0, W0, P0 = self._prev
        h = self._T - T0
        s = (T - T0) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = 3 * s**2 - 2 * s**3, s**3 - s**2
        work = {
            n: h00 * W0[n]
            + h01 * self.work[n]
            + h * (h10 * P0.get(n, 0.0) + h11 * self._P.get(n, 0.0))
            for n in self.work
        }
        return self._values(energy, work)

    def _values(self, energy: dict, work: dict) -> dict:
        out = {"E_kinetic": energy["E_kinetic"], "E_bending": energy["E_bending"], **work}
        out["energy_residual"] = (
            out["E_kinetic"]
            + out["E_bending"]
            - self._E0
            - (work["W_centrifugal"] + work["W_euler"] + work["W_coriolis"] - work["W_damping"])
        )
        return out

    def checkpoint(self) -> dict:
        """The accumulators, for a resumed run to continue them."""
        ck = {f"energy_{n}": v for n, v in self.work.items()}
        if self._prev is not None:
            T0, W0, P0 = self._prev
            ck["energy_prev_T"] = T0
            ck.update({f"energy_prev_{n}": v for n, v in W0.items()})
            ck.update({f"energy_prev_P_{n}": v for n, v in P0.items()})
        ck.update({f"energy_P_{n}": v for n, v in self._P.items()})
        ck.update(
            energy_E0=self._E0,
            energy_T=self._T,
            energy_K=self._last["E_kinetic"],
            energy_U=self._last["E_bending"],
        )
        return ck

    def restore(self, ck: dict) -> None:
        """Continue from :meth:`checkpoint`."""
        self.work = {n: float(ck[f"energy_{n}"]) for n in COLUMNS[2:6]}
        self._P = {n: float(ck[f"energy_P_{n}"]) for n in self._power}
        self._E0, self._T = float(ck["energy_E0"]), float(ck["energy_T"])
        self._last = {"E_kinetic": float(ck["energy_K"]), "E_bending": float(ck["energy_U"])}
        self._prev = None
        if "energy_prev_T" in ck:
            self._prev = (
                float(ck["energy_prev_T"]),
                {n: float(ck[f"energy_prev_{n}"]) for n in COLUMNS[2:6]},
                {n: float(ck[f"energy_prev_P_{n}"]) for n in self._power},
            )
