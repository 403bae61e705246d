r"""Weakly-nonlinear analysis of the centrifugal buckling of a cantilevered beam (reference).

This module reproduces the S.M. section "Weakly-nonlinear analysis of buckling of cantilevered
beams" of the paper with numpy/scipy only (no DOLFINx). It gives the buckling threshold
C*(delta), the leading-order mode phi0(S), and the constants c1, c2, c3 of the amplitude equation,
for the geometric ratio delta = L/R in [0, 5].

Problem
-------
Steady, P = Q = 0 (S.M. eq. ``elasticathetaonlysteadycantilever``; the paper's ``\dd`` macro is
the second derivative)::

    theta'' + C S sin(theta) + E S cos(theta)
        - delta int_0^S int_xi^1 ( E cos[theta(S) - theta(eta)]
                                   + C sin[theta(S) - theta(eta)] ) deta dxi = 0,
    theta'(0) = kappa0_hat,  theta(1) = 0.

S = 0 is the free (inner) end, S = 1 the clamp. With C = C* + eps C1 and
theta = eps^(1/2) (A phi0 + eps theta1 + ...), and E, kappa0_hat = O(eps^(3/2)):

* leading order (eqs. ``leadingorderproblem``, ``phiproblem``)::

      L phi = phi'' + C* S phi - delta C* int_0^S int_xi^1 [phi(S) - phi(eta)] deta dxi = 0,
      phi(0) = 1, phi'(0) = 0, phi(1) = 0;

* first order, solvability (eqs. ``firstorderproblemeqn``, ``amplitudeeqn``, ``defnc1c2c3``)::

      0 = eps^(-3/2) (kappa0_hat - c1 E) - c2 C1 A + c3 A^3,
      a(S) = (1 - delta) S + delta S^2 / 2,
      U = -int_0^S int_xi^1 phi,  V = -int_0^S int_xi^1 phi^2,  W = -int_0^S int_xi^1 phi^3,
      c1 = int a phi,   c2 = int (a phi^2 - delta U phi),
      c3 = C*/6 int (a phi^4 - 3 delta U phi^3 + 3 delta V phi^2 - delta W phi).

  Multiplying by eps^(3/2) and writing alpha = eps^(1/2) A (the physical amplitude,
  theta ~ alpha phi0) removes eps: ``c3 alpha^3 - c2 (C - C*) alpha + (kappa0_hat - c1 E) = 0``
  (``amplitude_roots``). For kappa0_hat = E = 0 this is the supercritical pitchfork
  alpha = +-(c2/c3)^(1/2) (C - C*)^(1/2) (``amplitude_coefficient`` = (c2/c3)^(1/2)).

The non-local term as ODEs (the reformulation used for shooting)
----------------------------------------------------------------
Let J(S) = int_0^S int_xi^1 phi(eta) deta dxi = -U(S). Then exactly

    J(0) = 0,   J'(S) = int_S^1 phi,   J'' = -phi,   J'(1) = 0,

and the double integral of the constant is I1(S) = S - S^2/2, so S - delta I1(S) = a(S) and

    L phi = phi'' + C [a(S) phi + delta J].

Swapping the order of integration, J(S) = int_0^1 min(S, eta) phi(eta) deta: the non-local part
is the symmetric, positive "min" kernel (the Green's function of -d^2/dS^2 with g(0) = 0,
g'(1) = 0). Shooting from S = 0 the state (phi, phi', J, J') needs J'(0) = int_0^1 phi =: m,
which is not known at S = 0: it is an extra shooting unknown, fixed by the extra condition
J'(1) = 0. Because the problem is linear, no 2-D Newton is needed: integrate the two
fundamental solutions y_a (phi = 1, m = 0) and y_b (phi = 0, m = 1); a solution with
phi(0) = 1 and the right m exists iff the 2x2 "Evans" determinant

    D(C) = phi_a(1) J'_b(1) - phi_b(1) J'_a(1)

vanishes. D is continuous (entire) in C, D(0) = 1, so C* is the first sign change of D on a
scan in C, polished by brentq; m then follows from whichever row of the 2x2 system is better
conditioned. (Using phi(1; C) after eliminating m would have poles where J'_b(1) = 0.)

The constants are accumulated as extra ODE states in a final integration at the eigenvalue, so
they are under the same tolerance control. V and W need int_S^1 phi^k, again unknown when going
forward; but int_0^S int_xi^1 g = Q_g(S) + S (P_g(1) - P_g(S)) with P_g = int_0^S g and
Q_g = int_0^S xi g(xi), both forward integrals, and every int f(S) V(S) dS splits into forward
accumulators times the end values P_g(1). Two identities serve as checks (``diagnostics``):
with U'' = phi, U(0) = U'(1) = 0 (integrate L phi = 0 against phi by parts)

    c2 = int_0^1 phi'^2 dS / C*  (> 0: this is the S.M.'s argument that c2 > 0),
    int W phi = int U phi^3,   int V phi^2 = -int_0^1 (int_S^1 phi^2)^2 dS,

which give c3 a second way.

Independent checks
------------------
``fem.weakly_nonlinear_checks``: the ODE reformulation against the original double integrals
(``verify_reformulation``) and C* by finite differences without shooting (``c_star_fd``).

delta = 0 (Greenhill)
---------------------
phi0 = 3^(1/6) Gamma(2/3)/2 [sqrt(3) Ai(-C*^(1/3) S) + Bi(-C*^(1/3) S)] (eq. ``phisolnzerodelta``),
C* the first positive root of sqrt(3) Ai(-C^(1/3)) + Bi(-C^(1/3)) = 0 (7.8373...), and
c1 = 3^(-1/3) Gamma(1/3)^-1 C*^(-2/3) Ai(-C*^(1/3))^-1, E_c/kappa0_hat = 1/c1 = 3.5947...
(eq. ``bucklingdirection``; the paper quotes 3.59).

Sign conventions and the sign change of c1
------------------------------------------
phi0(0) = 1 > 0 so A > 0 means theta > 0 near the free end, i.e. Y < 0 (Y = -int_S^1 sin theta):
the beam deflects towards -y, the direction of the Euler force at the clamp. The branch connected
to the unbuckled state has sign(alpha) = -sign(kappa0_hat - c1 E) (for C < C*,
alpha ~ (kappa0_hat - c1 E)/(c2 (C - C*))): the paper's "this term determines the sign of A" is
up to this minus sign, and its conclusion (for kappa0_hat > 0 the beam follows its natural
curvature, towards +y, iff E < E_c = kappa0_hat/c1) is unchanged.

c1 = int a phi changes sign at delta_0 ~ 1.38 (``c1_sign_change``). For delta > 1 the inner part
of the beam, S < 2(delta - 1)/delta, has crossed the rotation axis (1 - delta + delta X < 0 with
X ~ S), where the Euler force points the other way; a(S) is the Euler load accumulated from the
free end. At delta_0 the net Euler forcing of the mode vanishes, E_c = kappa0_hat/c1 -> +-inf,
and for delta > delta_0, c1 < 0 and E_c < 0: a beam with kappa0_hat > 0 and E > 0 then always
buckles towards its natural curvature, and the Euler force alone pushes the mode towards +y.
``weakly_nonlinear_constants`` returns 1/c1 as it is (inf at c1 == 0, negative beyond); it does
not clip or hide the sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import airy, gamma

__all__ = [
    "greenhill_threshold_airy",
    "phi0_airy",
    "c1_airy",
    "Ec_over_kappa_airy",
    "phi0_shooting",
    "leading_order",
    "LeadingOrder",
    "weakly_nonlinear_constants",
    "c1_sign_change",
    "amplitude_roots",
    "table",
]

RTOL = 1e-12
ATOL = 1e-14
_METHOD = "DOP853"


# --------------------------------------------------------------------------------------------
# delta = 0: the Greenhill problem in closed form
# --------------------------------------------------------------------------------------------
def _greenhill_f(c: float) -> float:
    ai, _, bi, _ = airy(-np.cbrt(c))
    return math.sqrt(3.0) * ai + bi


def greenhill_threshold_airy(c_lo: float = 1.0, c_hi: float = 20.0) -> float:
    """First positive root C* of sqrt(3) Ai(-C^(1/3)) + Bi(-C^(1/3)) = 0 (7.8373...).

    The function is 2 * 3^(-1/6) / Gamma(2/3) > 0 at C = 0 and is scanned from there, so the
    root returned is the first one (the scan fails loudly if [c_lo, c_hi] misses it).
    """
    grid = np.linspace(1e-6, c_hi, 400)
    vals = np.array([_greenhill_f(c) for c in grid])
    idx = np.nonzero(np.sign(vals[1:]) != np.sign(vals[:-1]))[0]
    if idx.size == 0:
        raise RuntimeError("no sign change of sqrt(3)Ai + Bi below c_hi")
    i = int(idx[0])
    if grid[i + 1] < c_lo:
        raise RuntimeError("first root lies below c_lo")
    return brentq(_greenhill_f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)


def phi0_airy(S, C_star: float | None = None) -> np.ndarray:
    """Closed-form delta = 0 mode (S.M. eq. phisolnzerodelta), normalized to phi0(0) = 1."""
    if C_star is None:
        C_star = greenhill_threshold_airy()
    c = np.cbrt(C_star)
    ai, _, bi, _ = airy(-c * np.asarray(S, dtype=float))
    return 3.0 ** (1.0 / 6.0) * gamma(2.0 / 3.0) / 2.0 * (math.sqrt(3.0) * ai + bi)


def c1_airy(C_star: float | None = None) -> float:
    """c1 at delta = 0 from the S.M.'s analytic expression.

    c1 = 3^(-1/3) Gamma(1/3)^(-1) C*^(-2/3) Ai(-C*^(1/3))^(-1). (Derivation: c1 = int S phi0 =
    -phi0'(1)/C*, and the Wronskian Ai Bi' - Ai' Bi = 1/pi with Bi(-c) = -sqrt(3) Ai(-c) gives
    sqrt(3) Ai'(-c) + Bi'(-c) = 1/(pi Ai(-c)).)
    """
    if C_star is None:
        C_star = greenhill_threshold_airy()
    ai = airy(-np.cbrt(C_star))[0]
    return 3.0 ** (-1.0 / 3.0) / gamma(1.0 / 3.0) * C_star ** (-2.0 / 3.0) / ai


def Ec_over_kappa_airy(C_star: float | None = None) -> float:
    """E_c / kappa0_hat = 1/c1 at delta = 0 (S.M. eq. bucklingdirection; paper: ~3.59)."""
    return 1.0 / c1_airy(C_star)


# --------------------------------------------------------------------------------------------
# general delta: shooting on the augmented ODE system
# --------------------------------------------------------------------------------------------
def _a(S, delta):
    """a(S) = S - delta (S - S^2/2) = (1 - delta) S + delta S^2/2."""
    return (1.0 - delta) * S + 0.5 * delta * S * S


def _fundamental_rhs(S, y, C, delta):
    # two copies of (phi, phi', J, J'):  phi'' = -C (a phi + delta J),  J'' = -phi
    a = _a(S, delta)
    return np.array(
        [
            y[1],
            -C * (a * y[0] + delta * y[2]),
            y[3],
            -y[0],
            y[5],
            -C * (a * y[4] + delta * y[6]),
            y[7],
            -y[4],
        ]
    )


_Y0_FUND = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def _end_matrix(C, delta, rtol=RTOL, atol=ATOL):
    """[[phi_a(1), phi_b(1)], [J'_a(1), J'_b(1)]] for the two fundamental solutions."""
    sol = solve_ivp(
        _fundamental_rhs,
        (0.0, 1.0),
        _Y0_FUND,
        args=(C, delta),
        method=_METHOD,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed at C={C}, delta={delta}: {sol.message}")
    y = sol.y[:, -1]
    return np.array([[y[0], y[4]], [y[3], y[7]]])


def _evans(C, delta, rtol=RTOL, atol=ATOL):
    return float(np.linalg.det(_end_matrix(C, delta, rtol, atol)))


def _find_c_star(delta, dC=0.25, C_max=400.0, scan_rtol=1e-9):
    """First positive zero of D(C): scan from C = 0 (D(0) = 1) in steps dC, then brentq."""
    c_prev, d_prev = 0.0, 1.0
    c = dC
    while c <= C_max:
        d = _evans(c, delta, rtol=scan_rtol, atol=1e-12)
        if d == 0.0:
            return c
        if np.sign(d) != np.sign(d_prev):
            return brentq(_evans, c_prev, c, args=(delta,), xtol=1e-14, rtol=1e-15)
        c_prev, d_prev = c, d
        c += dC
    raise RuntimeError(f"no buckling threshold below C_max={C_max} for delta={delta}")


# state layout of the final integration at C = C*
_PHI, _DPHI, _J, _DJ = 0, 1, 2, 3
_P2, _Q2, _P3, _Q3 = 4, 5, 6, 7
(
    _A_APHI,
    _A_APHI2,
    _A_JPHI,
    _A_APHI4,
    _A_JPHI3,
    _A_PHI2Q2,
    _A_SPHI2,
    _A_SPHI2P2,
    _A_PHIQ3,
    _A_SPHI,
    _A_SPHIP3,
    _A_DPHI2,
    _A_PHI,
    _A_P2,
    _A_P2SQ,
) = range(8, 23)
_NSTATE = 23


def _full_rhs(S, y, C, delta):
    a = _a(S, delta)
    p, dp, J, dJ = y[_PHI], y[_DPHI], y[_J], y[_DJ]
    p2 = p * p
    p3 = p2 * p
    out = np.empty(_NSTATE)
    out[_PHI] = dp
    out[_DPHI] = -C * (a * p + delta * J)
    out[_J] = dJ
    out[_DJ] = -p
    out[_P2] = p2
    out[_Q2] = S * p2
    out[_P3] = p3
    out[_Q3] = S * p3
    out[_A_APHI] = a * p
    out[_A_APHI2] = a * p2
    out[_A_JPHI] = J * p
    out[_A_APHI4] = a * p2 * p2
    out[_A_JPHI3] = J * p3
    out[_A_PHI2Q2] = p2 * y[_Q2]
    out[_A_SPHI2] = S * p2
    out[_A_SPHI2P2] = S * p2 * y[_P2]
    out[_A_PHIQ3] = p * y[_Q3]
    out[_A_SPHI] = S * p
    out[_A_SPHIP3] = S * p * y[_P3]
    out[_A_DPHI2] = dp * dp
    out[_A_PHI] = p
    out[_A_P2] = y[_P2]
    out[_A_P2SQ] = y[_P2] ** 2
    return out


@dataclass(frozen=True)
class LeadingOrder:
    """Solution of the leading-order problem at one delta.

    Attributes:
        delta: L/R.
        C_star: buckling threshold.
        m: int_0^1 phi0 = J'(0), the extra shooting unknown.
        end: the full state at S = 1 (see the ``_full_rhs`` layout); end[0] = phi0(1),
            end[3] = J'(1) are the two end conditions (both ~ 0).
        sol: ``solve_ivp`` result with dense output; sol.sol(S)[0] is phi0, [1] phi0',
            [2] J = -U.
    """

    delta: float
    C_star: float
    m: float
    end: np.ndarray
    sol: Any

    def phi(self, S):
        """phi0(S), the leading-order mode (phi0(0) = 1)."""
        return self.sol.sol(np.asarray(S, dtype=float))[_PHI]

    def dphi(self, S):
        """phi0'(S)."""
        return self.sol.sol(np.asarray(S, dtype=float))[_DPHI]

    def U(self, S):
        """The double integral U = -int_0^S int_xi^1 phi0 at S (S.M. eq. defnc1c2c3)."""
        return -self.sol.sol(np.asarray(S, dtype=float))[_J]


def leading_order(
    delta: float, rtol: float = RTOL, atol: float = ATOL, dC: float = 0.25, C_max: float = 400.0
) -> LeadingOrder:
    """Solve L phi0 = 0, phi0(0) = 1, phi0'(0) = 0, phi0(1) = 0 by shooting in C (and m)."""
    delta = float(delta)
    if delta < 0.0:
        raise ValueError("delta = L/R must be >= 0")
    C_star = _find_c_star(delta, dC=dC, C_max=C_max)
    Mend = _end_matrix(C_star, delta, rtol, atol)
    # null vector (1, m): pick the better-conditioned row (phi_b = 0 identically at delta = 0)
    row = 0 if abs(Mend[0, 1]) > abs(Mend[1, 1]) else 1
    m = -Mend[row, 0] / Mend[row, 1]
    y0 = np.zeros(_NSTATE)
    y0[_PHI] = 1.0
    y0[_DJ] = m
    sol = solve_ivp(
        _full_rhs,
        (0.0, 1.0),
        y0,
        args=(C_star, delta),
        method=_METHOD,
        rtol=rtol,
        atol=atol,
        dense_output=True,
    )
    if not sol.success:
        raise RuntimeError(f"final solve_ivp failed at delta={delta}: {sol.message}")
    return LeadingOrder(delta=delta, C_star=C_star, m=m, end=sol.y[:, -1].copy(), sol=sol)


def phi0_shooting(
    delta: float, n_points: int = 201, rtol: float = RTOL, atol: float = ATOL, **kw
) -> tuple[float, np.ndarray, np.ndarray]:
    """(C_star, S, phi0(S)) on a uniform grid of n_points in [0, 1], by shooting."""
    lo = leading_order(delta, rtol=rtol, atol=atol, **kw)
    S = np.linspace(0.0, 1.0, n_points)
    return lo.C_star, S, lo.phi(S)


def _constants_from(lo: LeadingOrder) -> dict:
    d, C, e = lo.delta, lo.C_star, lo.end
    P2, P3 = e[_P2], e[_P3]
    c1 = e[_A_APHI]
    c2 = e[_A_APHI2] + d * e[_A_JPHI]  # -delta int U phi = +delta int J phi
    int_V_phi2 = -(e[_A_PHI2Q2] + P2 * e[_A_SPHI2] - e[_A_SPHI2P2])
    int_W_phi = -(e[_A_PHIQ3] + P3 * e[_A_SPHI] - e[_A_SPHIP3])
    int_U_phi3 = -e[_A_JPHI3]
    c3 = C / 6.0 * (e[_A_APHI4] - 3.0 * d * int_U_phi3 + 3.0 * d * int_V_phi2 - d * int_W_phi)
    # identities (independent routes to c2, c3)
    c2_energy = e[_A_DPHI2] / C
    int_V_phi2_alt = -(P2 * P2 - 2.0 * P2 * e[_A_P2] + e[_A_P2SQ])
    c3_alt = C / 6.0 * (e[_A_APHI4] - 4.0 * d * int_U_phi3 + 3.0 * d * int_V_phi2_alt)
    if c1 == 0.0:
        ec = math.inf
    else:
        ec = 1.0 / c1
    amp = math.sqrt(c2 / c3) if (c2 > 0 and c3 > 0) else math.nan
    return {
        "delta": d,
        "C_star": C,
        "c1": c1,
        "c2": c2,
        "c3": c3,
        "E_c_over_kappa": ec,
        "amplitude_coefficient": amp,
        "diagnostics": {
            "m": lo.m,
            "int_phi": e[_A_PHI],
            "phi_at_1": e[_PHI],
            "dJ_at_1": e[_DJ],
            "c2_energy": c2_energy,
            "c3_alt": c3_alt,
            "int_W_phi": int_W_phi,
            "int_U_phi3": int_U_phi3,
            "int_V_phi2": int_V_phi2,
            "int_V_phi2_alt": int_V_phi2_alt,
        },
    }


def weakly_nonlinear_constants(delta: float, rtol: float = RTOL, atol: float = ATOL) -> dict:
    """C*, c1, c2, c3 (S.M. eq. defnc1c2c3), E_c/kappa0_hat = 1/c1 and (c2/c3)^(1/2) at delta.

    Returns a dict with keys ``delta, C_star, c1, c2, c3, E_c_over_kappa,
    amplitude_coefficient`` and ``diagnostics`` (end-condition residuals, the extra unknown m
    and int phi0, and the identity-based values ``c2_energy`` = int phi0'^2 / C* and ``c3_alt``).
    ``E_c_over_kappa`` is 1/c1 as is: inf if c1 == 0, negative for delta beyond the sign change
    of c1 (~1.38). ``amplitude_coefficient`` is nan unless c2, c3 > 0 (no supercritical fork).
    """
    return _constants_from(leading_order(delta, rtol=rtol, atol=atol))


# --------------------------------------------------------------------------------------------
# sign change of c1, amplitude equation, table
# --------------------------------------------------------------------------------------------
def c1_sign_change(bracket=(1.0, 2.0), xtol: float = 1e-8) -> float:
    """delta_0 in bracket where c1(delta_0) = 0 (E_c/kappa0_hat = 1/c1 blows up); brentq."""
    f = lambda d: weakly_nonlinear_constants(d)["c1"]  # noqa: E731
    return brentq(f, bracket[0], bracket[1], xtol=xtol)


def amplitude_roots(consts: dict, C: float, kappa0: float = 0.0, E: float = 0.0) -> np.ndarray:
    """Real roots alpha of c3 alpha^3 - c2 (C - C*) alpha + (kappa0 - c1 E) = 0, sorted.

    alpha = eps^(1/2) A is the physical amplitude: theta ~ alpha phi0(S). (The S.M.'s amplitude
    equation multiplied by eps^(3/2); eps drops out.)
    """
    c1, c2, c3, Cs = consts["c1"], consts["c2"], consts["c3"], consts["C_star"]
    r = np.roots([c3, 0.0, -c2 * (C - Cs), kappa0 - c1 * E])
    r = r[np.abs(r.imag) <= 1e-9 * max(1.0, np.abs(r).max())].real
    return np.sort(r)


def table(deltas) -> list[dict]:
    """One row per delta: delta, C_star, c1, c2, c3, E_c_over_kappa, amplitude_coefficient.

    Plain floats (no diagnostics), for ``gyrorod buckling --delta ...``.
    """
    keys = ("delta", "C_star", "c1", "c2", "c3", "E_c_over_kappa", "amplitude_coefficient")
    rows = []
    for d in np.atleast_1d(np.asarray(deltas, dtype=float)):
        c = weakly_nonlinear_constants(float(d))
        rows.append({k: float(c[k]) for k in keys})
    return rows
