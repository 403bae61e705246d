"""The static discrete system of the FE rod, shared by continuation, stability and buckling.

``StaticSystem`` wraps :class:`fem.discretization.RodDiscretization` (mesh, P_k-P_k-DG_{k-1}
mixed space, coefficients, clamps) and the static forms of ``forms.rod`` with inertia, damping
and Coriolis switched off (they are not assembled). It evaluates, for a state vector q (the
mixed dof vector) and loads (C, E):

    F(q; C, E)  the static residual, zero on the Dirichlet rows (the clamped values are kept in
                q itself);
    J(q; C, E)  its Jacobian dF/dq (scipy CSR; Dirichlet rows and columns replaced by the
                identity): the one static Jacobian of the code;
    F_C, F_E    dF/dC and dF/dE (F is affine in C and in E: exact differences);
    M           the mass matrix on the positions, int m r.u (zero on theta, N and the clamped
                dofs).

The eigenproblems built on it (buckling, stability) are in ``fem.stability``.
"""

from __future__ import annotations

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import ufl
from dolfinx import fem

from fem.discretization import RodDiscretization
from fem.problem import RodProblem, SolverError
from fem.profile import Profile
from fem.spaces import ElementPair, recommended_pair
from forms.physics import Physics

__all__ = ["StaticSystem", "straight_cantilever"]


def straight_cantilever(
    delta: float, kappa0: float = 0.0, thickness_ratio: Profile | None = None
) -> RodProblem:
    """A quasi-static cantilever problem whose loads are set per evaluation, not by callables.

    Args:
        delta: L / R.
        kappa0: uniform natural curvature L kappa0.
        thickness_ratio: h(S) / h(1) (default uniform).
    """

    def z(T):
        return 0.0

    return RodProblem(
        support="cantilever",
        delta=float(delta),
        damping_number=0.0,
        centrifugal_number=z,
        euler_number=z,
        omega_tstar=z,
        duration=1.0,
        kappa0=Profile.constant(kappa0),
        inertia=False,
        thickness_ratio=thickness_ratio or Profile.constant(1.0),
    )


class StaticSystem:
    """Static residual, Jacobian, load derivatives and position mass of a rod problem.

    Args:
        problem: the dimensionless problem (only support, delta, sections, kappa0, chi and the
            centrifugal/euler switches are used; loads are arguments of the methods).
        elements: uniform cells.
        degree: k of P_k - P_k - DG_{k-1} (or ``pair``).
    """

    def __init__(
        self,
        problem: RodProblem,
        elements: int = 64,
        degree: int = 2,
        pair: ElementPair | None = None,
    ):
        self.problem = problem
        self.pair = pair or recommended_pair(degree)
        self.elements = int(elements)
        self.disc = d = RodDiscretization(problem, self.elements, self.pair)
        # both load terms are kept in the form (their switch decides only whether the
        # parameter may be non-zero); inertia off assembles no inertia, damping or Coriolis term
        self.physics = Physics(inertia=False)
        forms = d.forms(self.physics)
        F = forms.residual()
        self._F = fem.form(F)
        self._J = fem.form(ufl.derivative(F, d.w, ufl.TrialFunction(d.W)))
        r = ufl.split(ufl.TrialFunction(d.W))[0]
        u = ufl.split(ufl.TestFunction(d.W))[0]
        self._M = fem.form(d.coeffs.m * ufl.inner(r, u) * d.dx)
        self.n = d.W.dofmap.index_map.size_local * d.W.dofmap.index_map_bs
        bc = [np.asarray(b.dof_indices()[0], dtype=np.int64) for b in d.bcs]
        self.bc_dofs = np.unique(np.concatenate(bc)) if bc else np.zeros(0, np.int64)
        self._free = np.ones(self.n, dtype=bool)
        self._free[self.bc_dofs] = False
        geo = np.zeros(self.n, dtype=bool)
        geo[d.idx_r] = True
        geo[d.idx_t] = True
        self.geometric = geo & self._free  # dofs measured by the arclength (not N, not clamps)
        self._Mmat = None

    # -- state vectors --
    def rest_guess(self) -> np.ndarray:
        """The natural shape (cantilever) or the S.M.'s mode-1 arch (``fem.problem.rest_guess``).

        Returns:
            The mixed dof vector of the guess, clamps exact.
        """
        return self.apply_bc(self.disc.rest_guess())

    def apply_bc(self, q: np.ndarray) -> np.ndarray:
        """A copy of q with the Dirichlet (clamp) values written into their dofs."""
        q = np.array(q, dtype=float)
        for b in self.disc.bcs:
            dofs = b.dof_indices()[0]
            q[dofs] = b.g.value if hasattr(b.g, "value") else b.g.x.array[dofs]
        return q

    def _set(self, q, C, E):
        d = self.disc
        d.w.x.array[:] = q
        d.coeffs.C.value = float(C)
        d.coeffs.E.value = float(E)
        d.coeffs.w.value = 0.0

    # -- assembly --
    def residual(self, q, C, E) -> np.ndarray:
        """The static residual F(q; C, E), zero on the Dirichlet rows."""
        self._set(q, C, E)
        b = fem.assemble_vector(self._F)
        F = b.array[: self.n].copy()
        F[self.bc_dofs] = 0.0
        return F

    def jacobian(self, q, C, E) -> sp.csr_matrix:
        """dF/dq at (q; C, E), scipy CSR, Dirichlet rows and columns replaced by the identity."""
        self._set(q, C, E)
        A = fem.assemble_matrix(self._J, bcs=self.disc.bcs_zero, diag=1.0)
        return A.to_scipy().tocsr()[: self.n, : self.n]

    def load_derivatives(self, q, C, E) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dC, dF/dE) at q (F is affine in each load)."""
        F0 = self.residual(q, C, E)
        return self.residual(q, C + 1.0, E) - F0, self.residual(q, C, E + 1.0) - F0

    def mass(self) -> sp.csr_matrix:
        """The position mass matrix int m r.u (zero on theta, N and the clamped dofs; cached)."""
        if self._Mmat is None:
            M = fem.assemble_matrix(self._M, bcs=self.disc.bcs_zero, diag=0.0)
            self._Mmat = M.to_scipy().tocsr()[: self.n, : self.n]
        return self._Mmat

    # -- Newton --
    def newton(self, q0, C, E, rtol=1e-10, atol=1e-11, max_it=25, lin=None):
        """Newton (full steps, SuperLU) from q0; returns (q, iterations). Raises SolverError."""
        q = self.apply_bc(q0)
        F = self.residual(q, C, E)
        r0 = np.linalg.norm(F)
        for it in range(max_it + 1):
            nr = np.linalg.norm(F)
            if not np.isfinite(nr):
                raise SolverError("static Newton diverged", reason="nan residual")
            if nr <= max(atol, rtol * r0):
                return q, it
            if it == max_it:
                break
            J = self.jacobian(q, C, E)
            try:
                dq = spla.spsolve(J.tocsc(), -F)
            except RuntimeError as exc:
                raise SolverError("singular static Jacobian", reason=str(exc)) from exc
            if not np.all(np.isfinite(dq)):
                raise SolverError("singular static Jacobian", reason="non-finite update")
            q = q + dq
            F = self.residual(q, C, E)
        raise SolverError(
            "static Newton did not converge",
            residual=float(np.linalg.norm(F)),
            reason=f"{max_it} iterations",
        )

    # -- sampling --
    def fields(self, q) -> dict:
        """Nodal S, X, Y, theta (sorted) of the state q."""
        d = self.disc
        X = q[d.idx_X][d.order]
        Y = q[d.idx_Y][d.order]
        th = q[d.idx_t][d.order_t] if d.order_t is not None else None
        return {"S": d.S.copy(), "X": X, "Y": Y, "theta": th}

    def midpoint_deflection(self, q) -> float:
        """Ym = Y(1/2) of the state q."""
        f = self.fields(q)
        return float(np.interp(0.5, f["S"], f["Y"]))

    def theta_at(self, q, S: float) -> float:
        """theta(S) of the state q, linear between the nodes."""
        f = self.fields(q)
        return float(np.interp(S, f["S"], f["theta"]))
