"""Radau IIA for the constrained rod: collocation at the Radau points, fixed steps.

Stiffly accurate and L-stable: every stage satisfies the force and moment balance and the
constraint at its own time. Order 2s - 1 for ODEs (``fem.steppers.collocation``); in the rod's
positions one less for s = 3, where the index-3 constraint costs one. ``rho_inf`` does not
apply. Fixed steps only (no embedded error estimate). Where the step, not the mesh, limits
the accuracy, radau5 reaches a given accuracy with far longer steps than generalized-alpha;
it is not shown to survive an arch's arrest (see docs: time integration).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import override

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import ufl
from dolfinx import fem

from fem.constants import ScalarConstants
from fem.discretization import RodDiscretization
from fem.newton import NewtonPolicy, Timed
from fem.steppers.base import Checkpoint, Saved, Stepper, scaled_integrals
from fem.steppers.collocation import radau_tableau, stage_derivative
from fem.steppers.scheme import Scheme
from forms.physics import Physics
from forms.rod import rod_residual

RADAU_SNES = {"snes_rtol": 1e-6, "snes_linesearch_type": "basic"}
"""SNES defaults of the Radau steppers (the scene's [solver.petsc] wins): with a kept
Jacobian the iteration converges linearly, and 1e-6 of the predictor's residual is far below
the step's truncation error; the plain Newton update, as a modified Newton iteration wants."""


@dataclass(frozen=True)
class StageHistory:
    """The latest step's collocation data, for the dense output and the next predictor.

    Attributes:
        t, h: the step's start and length.
        r, theta: positions and angles at its start.
        R, Theta, N: the stage values (N physical).
    """

    t: float
    h: float
    r: np.ndarray
    R: list[np.ndarray]
    theta: np.ndarray
    Theta: list[np.ndarray]
    N: list[np.ndarray]

    def checkpoint(self) -> Checkpoint:
        """The history as checkpoint entries."""
        return dict(
            stage_t=self.t,
            stage_h=self.h,
            stage_r=self.r,
            stage_theta=self.theta,
            stage_R=np.array(self.R),
            stage_Theta=np.array(self.Theta),
            stage_N=np.array(self.N),
        )

    @staticmethod
    def from_checkpoint(ck: Checkpoint) -> StageHistory | None:
        """The history of a checkpoint (None: it was taken before the first step)."""
        if "stage_t" not in ck:
            return None
        return StageHistory(
            float(ck["stage_t"]),
            float(ck["stage_h"]),
            np.array(ck["stage_r"], float),
            list(np.array(ck["stage_R"])),
            np.array(ck["stage_theta"], float),
            list(np.array(ck["stage_Theta"])),
            list(np.array(ck["stage_N"])),
        )


JACOBIAN_KEYS = ("jac_Z", "jac_r0", "jac_v0", "jac_h", "jac_loads")
"""What the kept Jacobian was assembled at, in a checkpoint (and ``jac_age``, its age)."""


@dataclass(frozen=True)
class RadauSaved(Saved):
    """The Radau stepper's state between steps."""

    Z: np.ndarray
    r_n: np.ndarray
    v_n: np.ndarray
    a_end: np.ndarray | None
    stages: StageHistory | None
    T: float


def _horner(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """sum_k c[k] x^k for a column x of m values: (m, dofs), c monomial (lowest first)."""
    y = np.repeat(c[-1][None, :], x.shape[0], axis=0)
    for k in range(c.shape[0] - 2, -1, -1):
        y = y * x + c[k]
    return y


class RadauIIA(Stepper):
    """Radau IIA with s stages for the constrained rod (module docstring).

    The rod as a first-order system in (r, v) with the algebraic theta and N. Unknowns of a
    step are the stage values (R_i, Theta_i, N~_i), i = 1..s, at t_n + c_i h, in one mixed
    space of 3s fields; the stage velocities and accelerations are those of
    ``fem.steppers.collocation``, and each stage satisfies the force and moment balance and
    the constraint at its own time and loads (collocation). Stiffly accurate: r_{n+1} = R_s,
    v_{n+1} = V_s, theta and N at t_{n+1} are the last stage's. Rows and multipliers scaled by
    h^2 as in generalized-alpha. Newton starts from the previous step's collocation polynomial
    extrapolated to the new stages; one SNES solve of the coupled 3s-field system per step
    (PETSc's LU), its Jacobian kept over ``newton.radau_jacobian_age`` Newton iterations across
    steps (a modified Newton iteration; a step that fails with it is repeated with a fresh one,
    a new step length assembles anew; a checkpoint records what it was assembled at, so a
    resumed run is bit for bit the uninterrupted one). Dense output: the collocation
    polynomial through (t_n, r_n) and the stages (theta likewise; N through the stages), the
    velocity its derivative.
    """

    def __init__(
        self,
        disc: RodDiscretization,
        physics: Physics,
        scheme: Scheme,
        petsc_options: dict | None = None,
        newton: NewtonPolicy | None = None,
        stages: int = 3,
    ):
        super().__init__(disc, physics, scheme, petsc_options, newton)
        if not disc.use_lean_callbacks:
            raise ValueError("Radau IIA keeps its Jacobian across steps: it needs lean_callbacks")
        self.stages = s = int(stages)
        self.c, self.A = radau_tableau(s)
        self.Winv = np.linalg.inv(self.A)
        # the dense output's interpolation on the nodes (0, c) and, for N, on c
        self._vander_inv = (
            np.linalg.inv(np.vander(np.concatenate([[0.0], self.c]), increasing=True)),
            np.linalg.inv(np.vander(self.c, increasing=True)),
        )
        self._stage_space()
        f = lambda V, n: fem.Function(V, name=n)  # noqa: E731
        self.r_n, self.v_n = f(disc.V_r, "r_n"), f(disc.V_r, "v_n")
        self.cw = [[fem.Constant(disc.mesh, 0.0) for _ in range(s)] for _ in range(s)]  # W_ij/h
        self.loads = [tuple(fem.Constant(disc.mesh, 0.0) for _ in range(3)) for _ in range(s)]
        self._stage_loads = [ScalarConstants(*ld) for ld in self.loads]
        F = self._stage_forms()
        bcs, _ = disc._boundary_conditions(self.Ws, [(3 * i, 3 * i + 1) for i in range(s)])
        self.problem = disc.nonlinear_problem(
            F, w=self.Z, bcs=bcs, petsc_options={**RADAU_SNES, **self.petsc_options}
        )
        policy = self.problem.jacobian_policy
        policy.max_age = self.newton.radau_jacobian_age
        policy.on_assemble = self._jacobian_snapshot
        self._jac: Checkpoint | None = None  # what the kept Jacobian was assembled at
        self.timer = Timed(self.problem.solver)
        self.h: float | None = None
        self.T = 0.0
        self._a_end: np.ndarray | None = None  # acceleration at the latest step end
        self._stage_hist: StageHistory | None = None
        self._dense: tuple | None = None  # the latest step's dense output (None: not yet)

    def _stage_space(self) -> None:
        """The mixed space of the s stages and the indices of each stage's fields in it."""
        import basix.ufl

        disc, s = self.disc, self.stages
        sub = [disc.W.sub(i).ufl_element() for i in range(3)]
        self.Ws = fem.functionspace(disc.mesh, basix.ufl.mixed_element(sub * s))
        self.Z = fem.Function(self.Ws, name="stages")
        # per stage: the Z dofs of (r, theta, N), in the dof order of disc.V_r, V_t, V_N (so
        # that z[ir] and a[disc.idx_r] are the same field's values), from the dofmaps (cell by
        # cell, the same local numbering) rather than by collapsing nine sub-spaces
        self.idx = [
            tuple(
                self._stage_map(self.Ws.sub(3 * i + k), V)
                for k, V in enumerate((disc.V_r, disc.V_t, disc.V_N))
            )
            for i in range(s)
        ]

    def _stage_forms(self):
        """Every stage's force and moment balance and constraint, in one form."""
        disc, s = self.disc, self.stages
        parts = ufl.split(self.Z)
        R = [parts[3 * i] for i in range(s)]
        Th = [parts[3 * i + 1] for i in range(s)]
        Nt = [parts[3 * i + 2] for i in range(s)]
        tests = ufl.TestFunctions(self.Ws)
        V = [stage_derivative(self.cw[i], R, self.r_n) for i in range(s)]
        Acc = [stage_derivative(self.cw[i], V, self.v_n) for i in range(s)]
        integrals = []
        for i in range(s):
            C, E, w = self.loads[i]
            k = replace(disc.coeffs, C=C, E=E, w=w)
            ti = (tests[3 * i], tests[3 * i + 1], tests[3 * i + 2])
            fi = rod_residual(
                (R[i], Th[i], Nt[i] / self.s),
                ti,
                k,
                self.physics,
                r_t=V[i],
                r_tt=Acc[i],
                dx=disc.dx,
            )
            # (the stage terms share every stage's unknowns through V and Acc: large to analyse)
            integrals += scaled_integrals(self.s, fi.force, fi.moment)
            integrals += fi.constraint.integrals()
        self.forms = fi
        return ufl.Form(integrals)

    @staticmethod
    def _stage_map(sub, V) -> np.ndarray:
        """Indices into the stage unknown of ``sub``'s dofs, in the order of the collapsed V."""
        bs = V.dofmap.bs
        lists = [sub.dofmap.list] if bs == 1 else [sub.sub(k).dofmap.list for k in range(bs)]
        out = np.empty(V.dofmap.index_map.size_local * bs, dtype=np.int32)
        for k, lst in enumerate(lists):
            out[bs * V.dofmap.list.ravel() + k] = lst.ravel()
        return out

    def _jacobian_snapshot(self) -> None:
        """Remember what the Jacobian being assembled depends on.

        The unknown, the history, the loads and h, so that a resumed run rebuilds the same
        kept Jacobian (bit-for-bit resume).
        """
        self._jac = {
            "jac_Z": self.Z.x.array.copy(),
            "jac_r0": self.r_n.x.array.copy(),
            "jac_v0": self.v_n.x.array.copy(),
            "jac_h": self.h,
            "jac_loads": np.array([[c.value for c in ld] for ld in self.loads], float),
        }

    def _set_h(self, h: float) -> None:
        for i in range(self.stages):
            for j in range(self.stages):
                self.cw[i][j].value = self.Winv[i, j] / h
        self.h = h

    # -- arrays of the stage unknown --
    def _stage_arrays(self):
        z = self.Z.x.array
        return (
            [z[ir].copy() for ir, _, _ in self.idx],
            [z[it].copy() for _, it, _ in self.idx],
            [z[iN] / self.n_scale for _, _, iN in self.idx],
        )

    @override
    def start(self, rdd0):
        d = self.disc
        a = d.w.x.array
        self.r_n.x.array[:] = a[d.idx_r]
        self.v_n.x.array[:] = 0.0
        self._a_end = np.array(rdd0, float)
        self.n_scale = 1.0
        self.T = 0.0
        self.h = None
        self._stage_hist = None
        self.ends = ()
        self._record_end(0.0)

    def _loads_at(self, t0, h):
        for stage, ci in zip(self._stage_loads, self.c, strict=True):
            stage.set(*self.disc.problem.loads(t0 + ci * h))

    @override
    def prepare(self, h, T_new):
        d = self.disc
        t0 = T_new - h
        if h != self.h:
            self._set_h(h)
            self.problem.jacobian_policy.stale()  # (the Jacobian depends on h)
        self._set_scale(h * h)
        self._loads_at(t0, h)
        d.set_loads(T_new)
        z = self.Z.x.array
        end = self.ends[-1]
        if self._stage_hist is None:  # from rest: Taylor with the consistent acceleration
            assert self._a_end is not None
            for ci, (ir, it, iN) in zip(self.c, self.idx, strict=True):
                tau = ci * h
                z[ir] = end.r + tau * end.v + 0.5 * tau * tau * self._a_end
                z[it] = end.theta
                z[iN] = end.N * self.n_scale
            return
        # the previous step's collocation polynomial, extrapolated to the new stage times (one
        # product per field for all stages: the predictor is a per-step cost of every run)
        r, th, N = self._extrapolated(t0 + self.c * h)
        for i, (ir, it, iN) in enumerate(self.idx):
            z[ir], z[it], z[iN] = r[i], th[i], N[i] * self.n_scale

    @override
    def set_n_scale(self, scale):
        if scale != self.n_scale:
            f = scale / self.n_scale
            for _, _, iN in self.idx:
                self.Z.x.array[iN] *= f
            self.disc.w.x.array[self.disc.idx_N] *= f
            self.n_scale = scale

    @override
    def commit(self, h, T_new):
        d, s = self.disc, self.stages
        Rs, Ths, Ns = self._stage_arrays()
        r_n = self.r_n.x.array.copy()
        th_n = self.ends[-1].theta
        Vs = [stage_derivative(self.Winv[i], Rs, r_n) / h for i in range(s)]
        v_n = self.v_n.x.array
        acc_end = stage_derivative(self.Winv[-1], Vs, v_n) / h
        self._stage_hist = StageHistory(T_new - h, h, r_n, Rs, th_n, Ths, Ns)
        self._dense = None
        self.r_n.x.array[:] = Rs[-1]
        self.v_n.x.array[:] = Vs[-1]
        self._a_end = acc_end
        a = d.w.x.array
        a[d.idx_r] = Rs[-1]
        a[d.idx_t] = Ths[-1]
        a[d.idx_N] = Ns[-1] * self.n_scale
        self.T = T_new
        self._record_end(T_new)

    @override
    def interpolate(self, T):
        """The collocation polynomial of the latest step at T (class docstring).

        Its coefficients in x = (T - t_n) / h are computed once per step (a Vandermonde solve
        on the s + 1 nodes), then each output is their product with the powers of x.
        """
        r, v, th, N = self.interpolate_many([T])
        return r[0], v[0], th[0], N[0]

    @override
    def interpolate_many(self, times):
        """:meth:`interpolate` at several times of the latest step, as (m, dofs) arrays.

        Horner's scheme on all of them at once, element by element (no BLAS product, whose
        summation order may depend on how many rows there are): row i is the value at
        times[i] whatever the other times are, so a resumed run's outputs are the run's.
        """
        hist, (cr, cth, cN) = self._coefficients()
        x = ((np.asarray(times, float) - hist.t) / hist.h)[:, None]
        dcr = cr[1:] * np.arange(1.0, len(cr))[:, None]  # (the velocity's, times h)
        return _horner(cr, x), _horner(dcr, x) / hist.h, _horner(cth, x), _horner(cN, x)

    def _extrapolated(self, T: np.ndarray):
        """r, theta and N of the latest step's collocation polynomial at the times T (rows)."""
        hist, (cr, cth, cN) = self._coefficients()
        p = ((T - hist.t) / hist.h)[:, None] ** np.arange(len(cr))
        return p @ cr, p @ cth, p[:, : len(cN)] @ cN

    @override
    def step_polynomial(self, dofs):
        """The collocation polynomial of the latest step at the position ``dofs``."""
        hist = self._stage_hist
        assert hist is not None
        c = self._vander_inv[0] @ np.array([hist.r[dofs], *[R[dofs] for R in hist.R]])
        return hist.t, hist.h, c

    def _coefficients(self) -> tuple[StageHistory, tuple]:
        """The latest step's history and its dense output's coefficients (computed once)."""
        hist = self._stage_hist
        assert hist is not None
        if self._dense is None:
            self._dense = self._dense_coefficients(hist)
        return hist, self._dense

    def _dense_coefficients(self, hist: StageHistory):
        """Monomial coefficients (in x = (T - t_n) / h, lowest first) of r, theta, N."""
        Vinv, VinvN = self._vander_inv
        cr = Vinv @ np.array([hist.r, *hist.R])
        cth = Vinv @ np.array([hist.theta, *hist.Theta])
        cN = VinvN @ np.array(hist.N)
        return cr, cth, cN

    @override
    def save(self) -> RadauSaved:
        return RadauSaved(
            **self._saved(),
            Z=self.Z.x.array.copy(),
            r_n=self.r_n.x.array.copy(),
            v_n=self.v_n.x.array.copy(),
            a_end=self._a_end,
            stages=self._stage_hist,
            T=self.T,
        )

    @override
    def restore(self, saved):
        assert isinstance(saved, RadauSaved)
        self._restore_saved(saved)
        self.Z.x.array[:] = saved.Z
        self.r_n.x.array[:] = saved.r_n
        self.v_n.x.array[:] = saved.v_n
        self._a_end, self._stage_hist, self.T = saved.a_end, saved.stages, saved.T
        self._dense = None

    @override
    def position(self):
        return self.r_n.x.array

    @override
    def velocity(self):
        return self.v_n.x.array

    @override
    def _checkpoint_fields(self) -> Checkpoint:
        assert self._a_end is not None
        ck: Checkpoint = {
            "a_end": self._a_end.copy(),
            "T_stepper": self.T,
            "Z": self.Z.x.array.copy(),
            "h": np.nan if self.h is None else self.h,
        }
        reuse = self.problem.jacobian_policy
        if self._jac is not None and reuse.age is not None:
            ck.update(self._jac, jac_age=reuse.age)
        if self._stage_hist is not None:
            ck.update(self._stage_hist.checkpoint())
        return ck

    @override
    def _restore_fields(self, ck):
        self.r_n.x.array[:] = ck["r"]
        self.v_n.x.array[:] = ck["v"]
        self._a_end = np.array(ck["a_end"], float)
        self.T = float(ck["T_stepper"])
        self.h = None
        reuse = self.problem.jacobian_policy
        reuse.stale()
        if "jac_age" in ck:
            self._rebuild_jacobian(ck)
        if not np.isnan(float(ck["h"])):
            self._set_h(float(ck["h"]))  # (the step it was at: no new Jacobian for it)
        self.Z.x.array[:] = ck["Z"]
        self._stage_hist = StageHistory.from_checkpoint(ck)
        self._dense = None

    def _rebuild_jacobian(self, ck: Checkpoint) -> None:
        """Assemble the kept Jacobian as it was assembled, and give it its age back."""
        self.Z.x.array[:] = ck["jac_Z"]
        self.r_n.x.array[:] = ck["jac_r0"]
        self.v_n.x.array[:] = ck["jac_v0"]
        for ld, vals in zip(self.loads, np.asarray(ck["jac_loads"]), strict=True):
            for c, v in zip(ld, vals, strict=True):
                c.value = float(v)
        self._set_h(float(ck["jac_h"]))
        self.s.value = float(ck["jac_h"]) ** 2  # (the row scale of that step)
        self.problem.assemble_jacobian_now()
        self._jac = {k: ck[k] for k in JACOBIAN_KEYS}
        self.problem.jacobian_policy.age = int(ck["jac_age"])
        self.r_n.x.array[:] = ck["r"]
        self.v_n.x.array[:] = ck["v"]
