"""Pseudo-arclength and natural-parameter continuation: the tangent and the correctors.

:class:`Tracer` evaluates the static residual along a load path p -> (C, E), its tangent, and
the correctors of one continuation step (``fem.continuation`` has the method and the trace);
the inner product of the arclength is the mean over the geometric dofs (X, Y, theta; not N,
not clamped) plus the parameter's, scaled by p_scale.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fem.problem import SolverError
from fem.static import StaticSystem


class Tracer:
    """The predictor-corrector numerics of a branch in the load parameter p.

    Args:
        sysm: the static system.
        path: p -> (C, E).
        p_scale: the parameter's scale in the arclength metric.
        tol: the residual tolerance (relative to 1 + |C| + |E|).
        max_it: corrector iterations before a step fails.
    """

    def __init__(self, sysm: StaticSystem, path, p_scale: float, tol: float, max_it: int):
        self.s, self.path = sysm, path
        self.geo = sysm.geometric.astype(float)
        self.ngeo = max(1.0, self.geo.sum())
        self.ps2 = p_scale**2
        self.tol = tol
        self.max_it = max_it
        self.corr_rel, self.corr_abs = 0.5, 2e-3

    def F(self, q, p):
        """The static residual at (q, p)."""
        C, E = self.path.loads(p)
        return self.s.residual(q, C, E)

    def Fp(self, q, p):
        """dF/dp at (q, p) (F is affine in C and E)."""
        C, E = self.path.loads(p)
        dC, dE = self.path.dloads(p)
        FC, FE = self.s.load_derivatives(q, C, E)
        return dC * FC + dE * FE

    def J(self, q, p):
        """dF/dq at (q, p)."""
        C, E = self.path.loads(p)
        return self.s.jacobian(q, C, E)

    def ftol(self, p):
        """The residual tolerance at p."""
        C, E = self.path.loads(p)
        return self.tol * (1.0 + abs(C) + abs(E))

    def dot(self, a, alpha, b, beta):
        """The arclength inner product of (a, alpha) and (b, beta)."""
        return float(np.sum(self.geo * a * b) / self.ngeo + alpha * beta / self.ps2)

    def normalize(self, tq, tp):
        """(tq, tp) scaled to unit length."""
        n = math.sqrt(self.dot(tq, tp, tq, tp))
        return tq / n, tp / n

    def bordered(self, J, Fp, tq, tp):
        """The LU of [[J, F_p], [t_q^T W, t_p / p_scale^2]] (SuperLU)."""
        row = (self.geo * tq / self.ngeo)[None, :]
        A = sp.bmat(
            [
                [J, sp.csr_matrix(Fp[:, None])],
                [sp.csr_matrix(row), sp.csr_matrix([[tp / self.ps2]])],
            ],
            format="csc",
        )
        return spla.splu(A)

    def tangent(self, q, p, prev=None, direction=1.0):
        """The unit tangent at (q, p), oriented along ``prev`` (or ``direction`` in p)."""
        J, Fp = self.J(q, p), self.Fp(q, p)
        if prev is None:
            dq = spla.spsolve(J.tocsc(), -Fp)
            tq, tp = self.normalize(dq, 1.0)
            return tq * direction, tp * direction
        lu = self.bordered(J, Fp, *prev)
        rhs = np.zeros(q.size + 1)
        rhs[-1] = 1.0
        z = lu.solve(rhs)
        tq, tp = self.normalize(z[:-1], z[-1])
        if self.dot(tq, tp, *prev) < 0:
            tq, tp = -tq, -tp
        return tq, tp

    def corrector_arclength(self, q0, p0, t, ds):
        """Newton on the bordered system from q0 + ds t: (q, p, iterations)."""
        tq, tp = t
        q = q0 + ds * tq
        p = p0 + ds * tp
        q = self.s.apply_bc(q)
        for it in range(1, self.max_it + 1):
            J, Fp = self.J(q, p), self.Fp(q, p)
            F = self.F(q, p)
            g = self.dot(tq, tp, q - q0, p - p0) - ds
            lu = self.bordered(J, Fp, tq, tp)
            z = lu.solve(-np.append(F, g))
            if not np.all(np.isfinite(z)):
                raise SolverError("bordered solve failed")
            q = q + z[:-1]
            p = p + z[-1]
            Fn = self.F(q, p)
            if not np.all(np.isfinite(Fn)):
                raise SolverError("residual not finite")
            if np.abs(Fn).max() <= self.ftol(p) and abs(
                self.dot(tq, tp, q - q0, p - p0) - ds
            ) <= 1e-10 * max(1.0, ds):
                self._check_distance(q - q0 - ds * tq, ds * tq)
                return q, p, it
        raise SolverError("arclength corrector did not converge", reason=f"{self.max_it} its")

    def _check_distance(self, corr, pred):
        # the corrector must stay close to the predictor (else it may have jumped branches)
        g = self.s.geometric
        c = float(np.abs(corr[g]).max())
        if c > self.corr_rel * float(np.abs(pred[g]).max()) + self.corr_abs:
            raise SolverError("corrector moved too far from the predictor", reason=f"{c:.3g}")

    def corrector_natural(self, q0, p0, dqdp, dp):
        """Newton at p0 + dp from the tangent predictor: (q, p, iterations)."""
        p = p0 + dp
        q = self.s.apply_bc(q0 + dp * dqdp)
        for it in range(1, self.max_it + 1):
            F = self.F(q, p)
            dq = spla.spsolve(self.J(q, p).tocsc(), -F)
            if not np.all(np.isfinite(dq)):
                raise SolverError("singular Jacobian")
            q = q + dq
            if np.abs(self.F(q, p)).max() <= self.ftol(p):
                self._check_distance(q - q0 - dp * dqdp, dp * dqdp)
                return q, p, it
        raise SolverError("Newton did not converge", reason=f"{self.max_it} its")
