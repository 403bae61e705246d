r"""Independent checks of the weakly-nonlinear shooting (``fem.weakly_nonlinear``).

* :func:`verify_reformulation`: the shooting's ODE reformulation of the non-local term against
  the *original* double integrals, evaluated by brute-force ``scipy.integrate.dblquad`` on the
  shooting's dense output.
* :func:`c_star_fd`: the threshold by finite differences, never by shooting.

Self-adjointness. The eigenproblem is -phi'' = C M phi with
M phi = a phi + delta int_0^1 min(S, eta) phi(eta) deta, M symmetric; its quadratic form is

    <M phi, phi> = int S phi^2 - (delta/2) int int min(S, eta) [phi(S) - phi(eta)]^2,

positive for near-uniform phi, so a positive C* exists for every delta (even delta >= 2, where
a(S) <= 0 on the whole beam). ``c_star_fd`` discretizes the same generalized eigenproblem with
second-order finite differences (ghost-point Neumann condition at S = 0, trapezium rule for the
min kernel, whose kink sits on a node) and solves it with ``scipy.linalg.eig``; it never uses
shooting, and its error against the shooting value falls like N^-2.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import dblquad
from scipy.linalg import eig

from fem.weakly_nonlinear import _DPHI, _J, _PHI, LeadingOrder, _a, leading_order

__all__ = ["c_star_fd", "fd_convergence", "verify_reformulation"]


def verify_reformulation(
    delta: float, S_points=(0.1, 0.3, 0.5, 0.7, 0.9), lo: LeadingOrder | None = None
) -> dict:
    """Check the ODE reformulation against the original non-local operator.

    For each S in S_points: J_ode(S) (a state of the shooting) versus the literal double
    integral int_0^S int_xi^1 phi0(eta) deta dxi by ``dblquad`` on the dense phi0; and the
    residual of the original equation phi0'' + C* S phi0 - delta C* int int [phi0(S) -
    phi0(eta)], with phi0'' from a 5-point difference of the dense phi0' (not from the ODE).
    Returns max absolute errors, normalized by max |phi0| and C* max |phi0| respectively.
    """
    if lo is None:
        lo = leading_order(delta)
    C, d = lo.C_star, lo.delta
    phi = lambda s: float(lo.sol.sol(s)[_PHI])  # noqa: E731
    h = 1e-3
    j_err = 0.0
    res = 0.0
    for s in S_points:
        dbl, _ = dblquad(
            lambda eta, xi: phi(eta),
            0.0,
            s,
            lambda xi: xi,
            lambda xi: 1.0,
            epsabs=1e-13,
            epsrel=1e-12,
        )
        inner1, _ = dblquad(
            lambda eta, xi: 1.0, 0.0, s, lambda xi: xi, lambda xi: 1.0, epsabs=1e-13, epsrel=1e-12
        )
        j_err = max(j_err, abs(float(lo.sol.sol(s)[_J]) - dbl))
        dp = lambda x: float(lo.sol.sol(x)[_DPHI])  # noqa: E731
        d2 = (-dp(s + 2 * h) + 8 * dp(s + h) - 8 * dp(s - h) + dp(s - 2 * h)) / (12 * h)
        r = d2 + C * s * phi(s) - d * C * (phi(s) * inner1 - dbl)
        res = max(res, abs(r))
    scale = float(np.max(np.abs(lo.phi(np.linspace(0, 1, 201)))))
    return {"J_error": j_err / scale, "residual": res / (C * scale)}


# --------------------------------------------------------------------------------------------
# independent check: finite differences + generalized eigenvalue problem
# --------------------------------------------------------------------------------------------
def c_star_fd(delta: float, N: int, return_mode: bool = False):
    """C*(delta) from a 2nd-order finite-difference discretization (no shooting).

    Nodes S_i = i/N; unknowns phi_0..phi_{N-1} (phi_N = 0). -phi'' by centred differences,
    the Neumann condition phi'(0) = 0 by a ghost node phi_{-1} = phi_1; the kernel
    int_0^1 min(S, eta) phi(eta) deta by the trapezium rule. Solves M phi = lambda K phi with
    ``scipy.linalg.eig`` (K is nonsingular, M's first row vanishes) and returns
    C* = 1/lambda_max over the real positive lambda. With return_mode also (S, phi) normalized
    to phi(0) = 1 (including the node S = 1).
    """
    N = int(N)
    h = 1.0 / N
    S = np.arange(N) * h
    K = np.diag(np.full(N, 2.0)) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)
    K[0, 1] = -2.0
    K /= h * h
    w = np.full(N, h)
    w[0] = 0.5 * h
    G = np.minimum.outer(S, S) * w[None, :]
    M = np.diag(_a(S, delta)) + delta * G
    lam, vec = eig(M, K)
    real = np.isfinite(lam) & (np.abs(lam.imag) <= 1e-10 * np.abs(lam).max())
    cand = np.where(real & (lam.real > 0), lam.real, -np.inf)
    k = int(np.argmax(cand))
    if not np.isfinite(cand[k]):
        raise RuntimeError("no positive eigenvalue")
    C = 1.0 / cand[k]
    if not return_mode:
        return C
    v = np.real(vec[:, k])
    v = np.append(v / v[0], 0.0)
    return C, np.append(S, 1.0), v


def fd_convergence(delta: float, Ns=(20, 40, 80, 160), C_ref: float | None = None) -> dict:
    """Errors |C*_fd(N) - C*_shooting| of the finite-difference threshold at each N.

    Returns:
        {"N", "h" (= 1/N), "error", "C_ref"}; the orders follow from ``postprocess.metrics``.
    """
    if C_ref is None:
        C_ref = leading_order(delta).C_star
    Ns = list(Ns)
    err = np.array([abs(c_star_fd(delta, n) - C_ref) for n in Ns])
    return {"N": Ns, "h": 1.0 / np.asarray(Ns, dtype=float), "error": err, "C_ref": C_ref}
