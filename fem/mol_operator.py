"""The method of lines' discrete operator: the paper's theta-only integro-differential equation.

What is solved
--------------
The S.M. ("Numerical solution") eliminates X, Y, N_X, N_Y from the dynamic elastica and solves one
integro-differential equation for the tangent angle theta(S, T). We do the same for the
generalised equations of ``fem.problem`` (section with b(S), m(S); Coriolis 2 w, w = Omega t*,
centrifugal C (1 - delta + delta X), Euler, damping Upsilon kept as separate switchable terms).

Derivation (brief). With X = 1 - int_S^1 cos theta, Y = -int_S^1 sin theta (clamp at X(1) = 1,
Y(1) = 0), X_T = int_S^1 sin theta theta_T, Y_T = -int_S^1 cos theta theta_T and
X_TT = int_S^1 (sin theta theta_TT + cos theta theta_T^2), Y_TT likewise, the force balances
integrate from N(0) = (P, Q) to

    N_X(S) = P - C M(S) + int_0^S m(xi) int_xi^1 [g sin theta + h cos theta]
             + Ups int_0^S int_xi^1 v sin theta
    N_Y(S) = Q + E M(S) - int_0^S m(xi) int_xi^1 [g cos theta - h sin theta]
             - Ups int_0^S int_xi^1 v cos theta

with v = theta_T, g = theta_TT + delta E, h = theta_T^2 + 2 w theta_T + delta C and
M(S) = int_0^S m. (The centrifugal C(1 - delta + delta X) gives -C M(S) and the delta C cos theta
in h; delta E Y gives the delta E in g; the Coriolis 2 w Y_T, -2 w X_T give the 2 w theta_T in h.)
Put in (b (theta' - kappa0))' - N_X sin theta + N_Y cos theta = 0 and use the addition formulae:

    0 = (b (theta' - kappa0))' - (P - C M) sin theta + (Q + E M) cos theta
        - int_0^1 M(min(S, eta)) [g cos(theta(S) - theta(eta)) + h sin(theta(S) - theta(eta))] d eta
        - Ups int_0^1 min(S, eta) v cos(theta(S) - theta(eta)) d eta.

For m = b = 1 (M = S) and w^2 = delta C, h = (theta_T + (delta C)^{1/2})^2: this is the S.M.'s eq.
"elasticathetaonly" term by term. (With Coriolis switched off w = 0 but delta C stays in h.) Note
that m multiplies at the outer integration variable xi, damping is per unit length (no m).

Why the min-kernel
------------------
int_0^S f(xi) int_xi^1 g(eta) d eta d xi = int_0^1 F(min(S, eta)) g(eta) d eta, F' = f, by swapping
the order of integration. Discretised with the trapezium rule in eta (the kink at eta = S sits on a
node, so it stays second order; qw_j are its weights), the matrix multiplying theta_TT is A_ij =
M(min(S_i, S_j)) qw_j cos(theta_i - theta_j): for theta = 0 it is the Green's function of -d^2/dS^2
(zero at 0, free at 1), condition ~ N^2. Nesting two cumulative trapezium sums instead gives a
matrix with condition ~ N^4, which made the arch's P, Q elimination nearly singular. Products K u
are O(N) via cumulative sums.

Discretisation
--------------
Uniform mesh S_i = i/N; (b (theta' - kappa0))' in conservative centred form with fluxes
q_{i+1/2} = b(S_{i+1/2}) [(theta_{i+1} - theta_i)/h - kbar0_{i+1/2}], kbar0 the cell mean of kappa0
(exact Profile integral, so the natural shape theta = -int_S^1 kappa0 is an exact discrete
equilibrium). Unknowns theta_1 .. theta_{N-1}; theta_N = 0. Cantilever: row S = 0 of the kernel
vanishes, so the equation at S = 0 is algebraic, q'(0) = 0; with the ghost flux q_{-1/2} = -q_{1/2}
(the BC theta'(0) = kappa0(0), i.e. q(0) = 0) it is q_{1/2} = 0, which fixes
theta_0 = theta_1 - h kbar0_{1/2}. Arch: theta_0 = 0 and P, Q are unknowns fixed by the twice
time-differentiated trapezium constraints sum qw_j cos theta_j = 1 - chi, sum qw_j sin theta_j = 0:
the bordered system [[A, s, -c], [G, 0, 0]] (a, P, Q) = (f, r) gives theta_TT = a, P and Q at once,
so theta_T = v, v_T = a(theta, v, T) is an ODE. (The position constraints themselves are not
re-imposed: they hold to the integration tolerance, as in the paper's method.)
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from fem.problem import RodProblem, RodState, SolverError


def _bordered(A, su, cu, qw_u):
    """A bordered by the arch's multipliers.

    Columns (sin, -cos) for P, Q and the rows of the (differentiated) trapezium constraints
    int cos theta = 1 - chi, int sin theta = 0.
    """
    n = A.shape[0]
    B = np.zeros((n + 2, n + 2))
    B[:n, :n] = A
    B[:n, n] = su
    B[:n, n + 1] = -cu
    B[n, :n] = -qw_u * su
    B[n + 1, :n] = qw_u * cu
    return B


#: Largest N the MoL accepts. Its kernels, mass matrix and Radau's Jacobian and LU factors are
#: dense: about MEMORY_PER_N2 * N^2 bytes, and O(N^3) work per right-hand side (a dense solve)
#: and per Jacobian, so a run at N = 4000 would take hours. The FE solver is sparse; use it for
#: fine meshes.
MAX_ELEMENTS = 2000
MEMORY_PER_N2 = 160  # bytes: 4 (n x n) float kernels + (2n)^2 Jacobian, real and complex LU


def check_size(elements: int) -> None:
    """Raise SolverError (before anything is allocated) if N is beyond :data:`MAX_ELEMENTS`."""
    N = int(elements)
    if N > MAX_ELEMENTS:
        gb = MEMORY_PER_N2 * N**2 / 1e9
        raise SolverError(
            f"MoL: discretization.elements = {N} is out of range for the method-of-lines "
            f"reference; allowed [3, {MAX_ELEMENTS}]",
            reason=f"its matrices are dense (~{gb:.2g} GB at N = {N}, O(N^3) work per step); "
            "use the FE solver for fine meshes",
        )


class MoLOperator:
    """The discrete theta-only equations of a ``RodProblem`` (see module docstring).

    theta_TT = a(T, theta, v) and its exact Jacobian (dynamics), the static residual and its
    Jacobian, and the rod's state from the angles.

    Args:
        problem: the dimensionless problem.
        elements: N, the number of mesh intervals (N + 1 points).
        rtol, atol: Radau tolerances (the quasi-static Newton converges to round-off instead).
    """

    def __init__(
        self, problem: RodProblem, elements: int = 100, rtol: float = 1e-8, atol: float = 1e-10
    ):
        if elements < 3:
            raise ValueError("elements must be >= 3")
        check_size(elements)
        self.problem = problem
        self.N = N = int(elements)
        self.rtol, self.atol = float(rtol), float(atol)
        self.arch = problem.support == "arch"
        self.h = h = 1.0 / N
        self.S = S = np.linspace(0.0, 1.0, N + 1)
        self.n = N - 1  # unknown angles theta_1 .. theta_{N-1}
        # trapezium-rule quadrature weights on the N + 1 nodes (the integrals over S)
        qw = np.full(N + 1, h)
        qw[0] = qw[-1] = 0.5 * h
        self.qw = qw
        self.M = np.asarray(problem.mass.integral(S), dtype=float)  # M(S) = int_0^S m
        Sh = 0.5 * (S[1:] + S[:-1])
        self.bh = np.asarray(problem.stiffness(Sh), dtype=float)  # b at half nodes
        K0 = problem.kappa0.integral(S)
        self.kbar = np.diff(K0) / h  # cell means of kappa0
        # Dense kernels on the unknown nodes (for the mass matrix and Jacobians).
        iu = np.arange(1, N)
        imin = np.minimum.outer(iu, iu)
        self.Km_u = self.M[imin] * qw[iu][None, :]
        self.K1_u = S[imin] * qw[iu][None, :]
        # Constant part of the discrete (b (theta' - kappa0))' on the unknowns: L theta_u + l0.
        Lm = np.zeros((self.n, self.n))
        for k in range(N):  # flux q_k between nodes k and k+1 (O(N) set-up, once)
            if k == 0 and not self.arch:
                continue  # cantilever: q_{1/2} = 0 (BC)
            c = self.bh[k] / h**2
            # L_r = (q_r - q_{r-1})/h: q_k enters row k with +1/h and row k+1 with -1/h.
            if 1 <= k <= N - 1:  # row k gets +q_k/h
                if 1 <= k + 1 <= N - 1:
                    Lm[k - 1, k] += c
                Lm[k - 1, k - 1] -= c
            if 1 <= k + 1 <= N - 1:  # row k+1 gets -q_k/h
                Lm[k, k] -= c
                if 1 <= k <= N - 1:
                    Lm[k, k - 1] += c
        self.Lmat = Lm
        self._nrhs = self._njev = self._nlu = 0
        self._load_cache: dict = {}

    # ----------------------------------------------------------------------------- helpers
    def _kprod(self, Mv: np.ndarray, u: np.ndarray) -> np.ndarray:
        """sum_j Mv[min(i, j)] qw_j u_j for all nodes i, O(N) by cumulative sums."""
        qu = self.qw * u
        return np.cumsum(Mv * qu) + Mv * (qu.sum() - np.cumsum(qu))

    def _full(self, th_u: np.ndarray, v_u: np.ndarray | None = None):
        """Angles (and rates) on all N + 1 nodes from the unknowns."""
        N = self.N
        th = np.zeros(N + 1)
        th[1:N] = th_u
        if not self.arch:
            th[0] = th_u[0] - self.h * self.kbar[0]
        if v_u is None:
            return th
        v = np.zeros(N + 1)
        v[1:N] = v_u
        if not self.arch:
            v[0] = v_u[0]
        return th, v

    def _elastic(self, th: np.ndarray) -> np.ndarray:
        """(b (theta' - kappa0))' at the unknown nodes."""
        q = self.bh * (np.diff(th) / self.h - self.kbar)
        if not self.arch:
            q[0] = 0.0
        return np.diff(q) / self.h

    def _kterms(self, Mv, g, hh, c, s):
        """T_i = int K [g cos(th_i - th) + h sin(th_i - th)] and its d/d th_i (row factor)."""
        U = self._kprod(Mv, g * c - hh * s)
        V = self._kprod(Mv, g * s + hh * c)
        return c * U + s * V, -s * U + c * V, U, V

    def _loads(self, T: float):
        """(C, E, w, Upsilon) at T; cached, since Radau revisits its collocation times."""
        T = float(T)
        hit = self._load_cache.get(T)
        if hit is None:
            C, E, w = self.problem.loads(T)
            ups = self.problem.damping_number if self.problem.damping else 0.0
            if len(self._load_cache) > 64:
                self._load_cache.clear()
            hit = self._load_cache[T] = (C, E, w, ups)
        return hit

    def _phi_parts(self, th, v, a, T):
        """Everything of Phi = 0 except the P, Q terms, and the row-derivative diagonals.

        Phi = A a + Tm(dE, h) + T1 - L theta - C M s - E M c + P s - Q c (at unknown rows), where
        A a + Tm(dE, h) = Tm(a + dE, h). Returns (phi0, diag, c, s, g, hh, g1, C, E, w, ups).
        """
        C, E, w, ups = self._loads(T)
        d = self.problem.delta
        c, s = np.cos(th), np.sin(th)
        g = a + d * E
        hh = v * v + 2.0 * w * v + d * C
        g1 = ups * v
        Tm, dTm, _, _ = self._kterms(self.M, g, hh, c, s)
        T1, dT1, _, _ = self._kterms(self.S, g1, np.zeros_like(g1), c, s)
        r = slice(1, self.N)
        phi0 = (Tm + T1 - C * self.M * s - E * self.M * c)[r] - self._elastic(th)
        diag = (dTm + dT1 - C * self.M * c + E * self.M * s)[r]
        return phi0, diag, c, s, g, hh, g1, C, E, w, ups

    # ------------------------------------------------------------------------ dynamics
    def _mass_matrix(self, cu, su):
        return self.Km_u * (np.outer(cu, cu) + np.outer(su, su))

    def _bordered(self, cu, su):
        A = self._mass_matrix(cu, su)
        if not self.arch:
            return A
        return _bordered(A, su, cu, self.qw[1 : self.N])

    def accelerations(self, T: float, th_u: np.ndarray, v_u: np.ndarray):
        """theta_TT at the unknown nodes and (P, Q) (zero for the cantilever)."""
        th, v = self._full(th_u, v_u)
        zero = np.zeros_like(th)
        phi0, _, c, s, *_ = self._phi_parts(th, v, zero, T)
        r = slice(1, self.N)
        cu, su = c[r], s[r]
        B = self._bordered(cu, su)
        if self.arch:
            qw_u = self.qw[r]
            vu2 = v_u * v_u
            rhs = np.concatenate([-phi0, [np.sum(qw_u * cu * vu2), np.sum(qw_u * su * vu2)]])
            z = np.linalg.solve(B, rhs)
            return z[: self.n], float(z[self.n]), float(z[self.n + 1])
        return np.linalg.solve(B, -phi0), 0.0, 0.0

    def _fun(self, T, y):
        self._nrhs += 1
        n = self.n
        a, _, _ = self.accelerations(T, y[:n], y[n:])
        return np.concatenate([y[n:], a])

    def _jacobian_blocks(self, T, th_u, v_u):
        """(d theta_TT / d theta, d theta_TT / d v) on the unknowns, exact."""
        n, N = self.n, self.N
        a_u, P, Q = self.accelerations(T, th_u, v_u)
        th, v = self._full(th_u, v_u)
        a = np.zeros(N + 1)
        a[1:N] = a_u
        if not self.arch:
            a[0] = a_u[0]
        _, diag, c, s, g, hh, g1, C, E, w, ups = self._phi_parts(th, v, a, T)
        r = slice(1, N)
        cu, su = c[r], s[r]
        Cm = np.outer(cu, cu) + np.outer(su, su)  # cos(th_i - th_k)
        Sm = np.outer(su, cu) - np.outer(cu, su)  # sin(th_i - th_k)
        phi_th = (
            self.Km_u * (Sm * g[r][None, :] - Cm * hh[r][None, :])
            + self.K1_u * Sm * g1[r][None, :]
            - self.Lmat
        )
        phi_th[np.diag_indices(n)] += diag + P * cu + Q * su
        phi_v = self.Km_u * Sm * (2.0 * v_u + 2.0 * w)[None, :] + ups * self.K1_u * Cm
        B = self._bordered(cu, su)
        rhs = np.hstack([phi_th, phi_v])
        if self.arch:
            qw_u = self.qw[r]
            psi = np.zeros((2, 2 * n))
            psi[0, :n] = qw_u * (-cu * a_u + su * v_u**2)
            psi[1, :n] = qw_u * (-su * a_u - cu * v_u**2)
            psi[0, n:] = -2.0 * qw_u * cu * v_u
            psi[1, n:] = -2.0 * qw_u * su * v_u
            rhs = np.vstack([rhs, psi])
        dz = -sla.lu_solve(sla.lu_factor(B, check_finite=False), rhs, check_finite=False)
        return dz[:n, :n], dz[:n, n:]

    def _jac(self, T, y):
        n = self.n
        da_th, da_v = self._jacobian_blocks(T, y[:n], y[n:])
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = da_th
        J[n:, n:] = da_v
        return J

    # -------------------------------------------------------------------------- statics
    def static_residual(
        self, x: np.ndarray, T: float | None = None, loads: tuple[float, float] | None = None
    ) -> np.ndarray:
        """Residual of the static discrete equations (theta_T = theta_TT = 0).

        x = theta on the unknown nodes (cantilever), or (theta_unknowns, P, Q) (arch). Loads are
        (C, E) given, or those of the problem at time T (default C = E = 0).
        """
        return self._static(x, T, loads)[0]

    def _static(self, x, T, loads, jac=False):
        n, N = self.n, self.N
        self._nrhs += 1
        self._njev += bool(jac)
        if loads is not None:
            C, E = loads
        elif T is not None:
            C, E, _ = self.problem.loads(T)
        else:
            C, E = 0.0, 0.0
        th_u = x[:n]
        P, Q = (x[n], x[n + 1]) if self.arch else (0.0, 0.0)
        th = self._full(th_u)
        d = self.problem.delta
        c, s = np.cos(th), np.sin(th)
        g = np.full(N + 1, d * E)
        hh = np.full(N + 1, d * C)
        Tm, dTm, _, _ = self._kterms(self.M, g, hh, c, s)
        r = slice(1, N)
        cu, su = c[r], s[r]
        res = (Tm - (C * self.M - P) * s - (E * self.M + Q) * c)[r] - self._elastic(th)
        if self.arch:
            chi = self.problem.end_shortening
            res = np.concatenate([res, [np.sum(self.qw * c) - (1.0 - chi), np.sum(self.qw * s)]])
        if not jac:
            return res, None
        Cm = np.outer(cu, cu) + np.outer(su, su)
        Sm = np.outer(su, cu) - np.outer(cu, su)
        J = self.Km_u * (Sm * g[r][None, :] - Cm * hh[r][None, :]) - self.Lmat
        J[np.diag_indices(n)] += (dTm - C * self.M * c + E * self.M * s)[r] + P * cu + Q * su
        if self.arch:
            J = _bordered(J, su, cu, self.qw[r])
        return res, J

    def solve_static(
        self,
        x0: np.ndarray,
        T: float | None = None,
        loads: tuple[float, float] | None = None,
        maxiter: int = 60,
    ) -> np.ndarray:
        """Newton with exact Jacobian and backtracking on |residual|; raises SolverError."""
        x = np.array(x0, dtype=float)
        res, J = self._static(x, T, loads, jac=True)
        nrm = np.linalg.norm(res)
        scale = max(1.0, np.abs(x).max())
        lam_min = 1.0
        if not np.isfinite(nrm):
            raise SolverError("static Newton: non-finite residual", T=T)
        for it in range(maxiter):
            self._nlu += 1
            try:
                dx = -np.linalg.solve(J, res)
            except np.linalg.LinAlgError as exc:
                raise SolverError(
                    "static Newton: singular Jacobian", T=T, residual=nrm, reason=str(exc)
                ) from exc
            if not np.all(np.isfinite(dx)):
                raise SolverError("static Newton: non-finite step", T=T, residual=nrm)
            if np.abs(dx).max() <= 1e-11 * scale:  # quadratic convergence: done after this one
                self._last_newton = (it + 1, lam_min)
                return x + dx
            lam = 1.0
            while True:
                xn = x + lam * dx
                rn, Jn = self._static(xn, T, loads, jac=True)
                nn = np.linalg.norm(rn)
                if not np.isfinite(nn):
                    nn = np.inf
                if nn < nrm or lam < 1e-4 or nn < 1e-11:
                    break
                lam *= 0.5
            lam_min = min(lam_min, lam)
            x, res, J, nrm_old, nrm = xn, rn, Jn, nrm, nn
            if lam < 1e-4 and nn >= nrm_old:
                break
        raise SolverError(
            "static Newton did not converge", T=T, residual=nrm, reason=f"{maxiter} iterations"
        )

    def _state(self, T, th_u, v_u, a_u, P, Q, loads=None) -> RodState:
        N, h = self.N, self.h
        th, v = self._full(th_u, v_u)
        a = np.zeros(N + 1)
        a[1:N] = a_u
        if not self.arch:
            a[0] = a_u[0]
        if loads is None:
            loads = self._loads(T)
        C, E, w, ups = loads
        d = self.problem.delta
        c, s = np.cos(th), np.sin(th)
        # X, Y from the clamp by the trapezium rule.
        cum = lambda f: np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * h)])  # noqa
        ic, is_ = cum(c), cum(s)
        X = 1.0 - (ic[-1] - ic)
        Y = -(is_[-1] - is_)
        g = a + d * E
        hh = v * v + 2.0 * w * v + d * C
        NX = P - C * self.M + self._kprod(self.M, g * s + hh * c) + self._kprod(self.S, ups * v * s)
        NY = Q + E * self.M - self._kprod(self.M, g * c - hh * s) - self._kprod(self.S, ups * v * c)
        kappa = np.empty(N + 1)
        kappa[1:N] = (th[2:] - th[:-2]) / (2 * h)
        kappa[0] = (-3 * th[0] + 4 * th[1] - th[2]) / (2 * h)
        if not self.arch:
            kappa[0] = float(self.problem.kappa0(0.0))
        kappa[N] = (3 * th[N] - 4 * th[N - 1] + th[N - 2]) / (2 * h)
        extra = {"theta_T": v, "theta_TT": a}
        if self.arch:
            extra.update(P=float(P), Q=float(Q))
        return RodState(
            T=float(T), S=self.S.copy(), X=X, Y=Y, theta=th, NX=NX, NY=NY, kappa=kappa, extra=extra
        )
