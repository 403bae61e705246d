"""Method-of-lines reference solver: the paper's theta-only integro-differential equation.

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

Time integration
----------------
scipy's ``Radau`` (order 5, L-stable) with the exact Jacobian [[0, I], [da/dtheta, da/dv]]: it
follows from differentiating Phi(theta, v, a, P, Q) = 0 (and the constraint rows), so
da/dtheta = -B^{-1} dPhi/dtheta with the same bordered matrix B. One integration segment per
interval between ``problem.breakpoints`` (no step straddles a loading kink); outputs between steps
come from Radau's dense output (its collocation polynomial, of the order of its error estimate).
Loads should be switched on smoothly: an abrupt step excites every mesh mode above atol, and
resolving them costs ~100x more steps. scipy's Radau does not expose rejected step attempts, so
``stats["rejected_steps"]`` counts only the quasi-static mode's rejected load steps.

Quasi-static mode (``problem.inertia`` False): the static equations (v = a = 0) are solved by
Newton with the exact Jacobian at each output time, continuing from the previous solution along
the loading program with adaptive load steps (a step is bisected if Newton needs more than
``qs_max_newton`` iterations, backtracks, or moves theta by more than ``qs_max_dtheta``), so that
it follows the connected branch through an unfolded pitchfork instead of jumping.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
from scipy.integrate import Radau

from fem.problem import RodProblem, RodState, SolverError, check_resume, natural_shape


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
#: and per Jacobian. Measured on one core: N = 800 takes 0.03 s per right-hand side and 0.7 s
#: per complex LU; N = 2000 about 0.4 s and 10 s (0.6 GB); N = 4000 would need ~2.6 GB and
#: ~3 s per right-hand side, hours for a run. The FE solver is sparse; use it for fine meshes.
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


def arch_thrust_exact(chi: float) -> float:
    """Exact elastica thrust P = N_X of the clamped-clamped arch's first mode.

    The first mode is one full period of the inflexional elastica: |P| = 16 K(m)^2 and the
    end-to-end distance 1 - chi = 2 E(m)/K(m) - 1, i.e. E(m)/K(m) = 1 - chi/2 (m = k^2).
    """
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk

    if not 0.0 < chi < 1.0:
        raise ValueError(f"chi = {chi!r} must be in (0, 1)")
    target = 1.0 - 0.5 * chi
    m = brentq(lambda m: ellipe(m) / ellipk(m) - target, 0.0, 1.0 - 1e-15, xtol=1e-15, rtol=1e-15)
    return -16.0 * float(ellipk(m)) ** 2


class MoLSolver:
    """Method-of-lines solver of a ``RodProblem`` (see module docstring).

    Args:
        problem: the dimensionless problem.
        elements: N, the number of mesh intervals (N + 1 points).
        rtol, atol: Radau tolerances (the quasi-static Newton converges to round-off instead).

    After (or during) ``solve``, ``stats`` holds steps, rejected_steps, rhs_evaluations,
    jacobian_evaluations, lu_decompositions (Radau's counters, or the static Newton's in
    quasi-static mode), wall_time in s (solver time, excluding the time the caller spends between
    yields) and, for dynamic runs, segments (the end times of the integration segments).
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
        self.stats = dict(
            steps=0,
            rejected_steps=0,
            rhs_evaluations=0,
            jacobian_evaluations=0,
            lu_decompositions=0,
            wall_time=0.0,
        )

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

    # -------------------------------------------------------------------------- states
    def rest_state(self) -> RodState:
        """The rod at rest at T = 0 (C = E = 0): natural shape or pre-buckled arch."""
        if not self.arch:
            _, _, theta = natural_shape(self.problem.kappa0, self.S)
            return self._state(
                0.0,
                theta[1 : self.N],
                np.zeros(self.n),
                np.zeros(self.n),
                0.0,
                0.0,
                loads=(0.0, 0.0, 0.0, 0.0),
            )
        x = self.arch_rest()
        n = self.n
        return self._state(
            0.0, x[:n], np.zeros(n), np.zeros(n), x[n], x[n + 1], loads=(0.0, 0.0, 0.0, 0.0)
        )

    def arch_rest(self) -> np.ndarray:
        """(theta_1..theta_{N-1}, P, Q) of the pre-buckled arch from the S.M.'s mode-1 guess."""
        chi = self.problem.end_shortening
        if not 0.0 < chi < 1.0:
            raise ValueError(f"arch needs end_shortening in (0, 1), got {chi!r}")
        Su = self.S[1 : self.N]
        x0 = np.concatenate([2.0 * np.sqrt(chi) * np.sin(2.0 * np.pi * Su), [-4 * np.pi**2, 0]])
        return self.solve_static(x0, loads=(0.0, 0.0))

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

    # --------------------------------------------------------------------------- solve
    def solve(self, output_times, resume: dict | None = None):
        """Yield (k, T, RodState) for each requested time (ascending, in [0, duration]).

        ``resume``: a :meth:`checkpoint` taken after output k of a run with the same problem,
        discretization and output times; outputs k + 1, ... follow. Radau restarts there from
        the checkpointed state (its step-size history is not kept), so the continued run agrees
        with the uninterrupted one to the integration tolerance, not bit for bit.
        """
        times = np.asarray(output_times, dtype=float).ravel()
        if times.size == 0:
            return
        if (
            np.any(np.diff(times) < 0)
            or times[0] < 0
            or times[-1] > self.problem.duration * (1 + 1e-12) + 1e-12
        ):
            raise ValueError("output_times must be ascending and in [0, problem.duration]")
        if resume is not None:
            self._check_resume(resume, times)
        self._ck = None
        self._nrhs = self._njev = self._nlu = 0
        self.stats = dict(
            steps=0,
            rejected_steps=0,
            rhs_evaluations=0,
            jacobian_evaluations=0,
            lu_decompositions=0,
            wall_time=0.0,
        )
        t_start = time.perf_counter()
        self._paused = 0.0
        try:
            if self.problem.inertia:
                yield from self._solve_dynamic(times, t_start, resume)
            else:
                yield from self._solve_quasistatic(times, t_start, resume)
        finally:
            self._update_stats(t_start)

    def _update_stats(self, t_start):
        st = self.stats
        st["wall_time"] = time.perf_counter() - t_start - self._paused
        if not self.problem.inertia:
            st["rhs_evaluations"] = self._nrhs
            st["jacobian_evaluations"] = self._njev
            st["lu_decompositions"] = self._nlu

    def _rest_x(self):
        n = self.n
        if self.arch:
            x = self.arch_rest()
            return x[:n], x
        _, _, theta = natural_shape(self.problem.kappa0, self.S)
        return theta[1 : self.N], theta[1 : self.N].copy()

    # --------------------------------------------------------------------- checkpoints
    def checkpoint(self) -> dict:
        """The state after the latest yielded output (``np.savez``-able), for ``resume``."""
        if getattr(self, "_ck", None) is None:
            raise RuntimeError("checkpoint(): no output has been yielded yet")
        k, T, y = self._ck
        return {"solver": "mol", "elements": self.N, "k": k, "T": T, "y": np.array(y)}

    def _check_resume(self, ck, times):
        n = int(ck["elements"]) if str(ck.get("solver")) == "mol" else self.N
        check_resume(
            ck, "mol", times, None if n == self.N else f"has N = {n}, this solver {self.N}"
        )

    def _solve_dynamic(self, times, t_start, resume=None):
        n = self.n
        th0, _ = self._rest_x()
        y = np.concatenate([th0, np.zeros(n)])
        T_end = float(times[-1])
        t0, k = 0.0, 0
        if resume is not None:
            y = np.array(resume["y"], dtype=float)
            t0, k = float(resume["T"]), int(resume["k"]) + 1
        bps = sorted(b for b in self.problem.breakpoints if t0 < b < T_end)
        edges = [t0] + bps + [T_end]
        st = self.stats
        st["segments"] = []

        def emit(T, yy):
            self._ck = (k, T, yy)
            a, P, Q = self.accelerations(T, yy[:n], yy[n:])
            return self._state(T, yy[:n], yy[n:], a, P, Q)

        while k < times.size and times[k] <= 0.0:
            yield from self._yield((k, float(times[k]), emit(0.0, y)))
            k += 1
        for t1 in edges[1:]:
            if t1 <= t0:
                continue
            st["segments"].append(t1)
            try:
                solver = Radau(self._fun, t0, y, t1, rtol=self.rtol, atol=self.atol, jac=self._jac)
            except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
                raise SolverError(
                    "Radau could not start", step=st["steps"], T=t0, reason=str(exc)
                ) from exc
            base = dict(st)
            while solver.status == "running":
                try:
                    msg = solver.step()
                except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
                    raise SolverError(
                        "Radau failed",
                        step=st["steps"],
                        T=solver.t,
                        reason=f"{type(exc).__name__}: {exc}",
                    ) from exc
                if solver.status == "failed":
                    self._radau_stats(st, base, solver, t_start)
                    raise SolverError("Radau failed", step=st["steps"], T=solver.t, reason=msg)
                st["steps"] += 1
                sol = None
                while k < times.size and times[k] <= solver.t:
                    if times[k] == solver.t or solver.t == t1 and times[k] >= t1:
                        yy = solver.y
                    else:
                        if sol is None:
                            sol = solver.dense_output()
                        yy = sol(times[k])
                    yield from self._yield((k, float(times[k]), emit(float(times[k]), yy)))
                    k += 1
                self._radau_stats(st, base, solver, t_start)
            y = solver.y.copy()
            t0 = t1

    def _radau_stats(self, st, base, solver, t_start):
        st["rhs_evaluations"] = base["rhs_evaluations"] + solver.nfev
        st["jacobian_evaluations"] = base["jacobian_evaluations"] + solver.njev
        st["lu_decompositions"] = base["lu_decompositions"] + solver.nlu
        st["wall_time"] = time.perf_counter() - t_start - self._paused

    def _yield(self, item):
        """Yield one output, keeping the caller's time out of ``stats["wall_time"]``."""
        t0 = time.perf_counter()
        yield item
        self._paused += time.perf_counter() - t0

    def _solve_quasistatic(self, times, t_start, resume=None):
        n = self.n
        _, x = self._rest_x()
        T_prev, L_prev, k0 = 0.0, (0.0, 0.0), 0
        if resume is not None:
            x = np.array(resume["y"], dtype=float)
            T_prev, k0 = float(resume["T"]), int(resume["k"]) + 1
            L_prev = tuple(self.problem.loads(T_prev)[:2])
        for k in range(k0, times.size):
            T = float(times[k])
            x = self._continue_static(x, L_prev, T_prev, T)
            C, E, _ = self.problem.loads(T)
            T_prev, L_prev = T, (C, E)
            P, Q = (x[n], x[n + 1]) if self.arch else (0.0, 0.0)
            state = self._state(T, x[:n], np.zeros(n), np.zeros(n), P, Q, loads=(C, E, 0.0, 0.0))
            self._update_stats(t_start)
            self._ck = (k, T, x.copy())
            yield from self._yield((k, T, state))

    #: quasi-static continuation: largest accepted change of theta per load step (rad) and
    #: largest number of Newton iterations; a larger step is bisected, so that Newton cannot jump
    #: from the connected branch to another one past a (unfolded) pitchfork.
    qs_max_dtheta = 0.05
    qs_max_newton = 8
    qs_max_substeps = 20000

    def _continue_static(self, x, L_prev, Ta, Tb):
        """Static solution at Tb continued from x (in equilibrium under loads L_prev at Ta).

        Path s in [0, 1]: T(s) = Ta + s (Tb - Ta),
        loads (C, E)(T(s)) + (1 - s)(L_prev - (C, E)(Ta)), i.e. the loading program, plus a
        linear homotopy from whatever x was in equilibrium with (the rest state at C = E = 0
        before the first output). Adaptive steps in s.
        """
        n = self.n
        La = np.asarray(self.problem.loads(Ta)[:2], dtype=float)
        jump = np.asarray(L_prev, dtype=float) - La

        def loads(sv):
            Ts = Tb if sv >= 1.0 else Ta + sv * (Tb - Ta)
            return tuple(np.asarray(self.problem.loads(Ts)[:2]) + (1.0 - sv) * jump), Ts

        sv, ds, subs = 0.0, 1.0, 0
        while sv < 1.0:
            sn = min(sv + ds, 1.0)
            Ls, Ts = loads(sn)
            err = None
            try:
                xn = self.solve_static(x, T=Ts, loads=Ls)
                its, lam_min = self._last_newton
                ok = (
                    its <= self.qs_max_newton
                    and lam_min == 1.0
                    and np.abs(xn[:n] - x[:n]).max() <= self.qs_max_dtheta
                )
            except SolverError as exc:
                ok, err = False, exc
            subs += 1
            if ok:
                x, sv = xn, sn
                ds *= 2.0
                self.stats["steps"] += 1
            else:
                self.stats["rejected_steps"] += 1
                ds *= 0.5
                if ds < 1e-10 or subs > self.qs_max_substeps:
                    raise SolverError(
                        "quasi-static continuation failed",
                        T=Ts,
                        reason=str(err) if err else "load step too small",
                    )
        return x
