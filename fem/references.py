"""Independent references of the FE solver, with scipy only (no DOLFINx).

Used by the tests and by the element-pair study (``runs.studies.element_pairs``):

* :func:`static_reference`: the static elastica (cantilever or arch, any delta, b(S), m(S),
  kappa0(S)) by collocation, ``scipy.integrate.solve_bvp``; :func:`static_reference_path`
  reaches it by continuation in C;
* :func:`cantilever_threshold`: the linear buckling threshold C* of a straight cantilever with
  any sections b(S), m(S) and any delta, by shooting (``gyrorod buckling SCENE`` prints it
  beside the FE value); :func:`tapered_threshold` is it for a linear taper;
* :func:`between_nodes_error`: an FE solution's error against such a reference inside the cells
  (the only function here that needs DOLFINx, imported when called).

The Greenhill threshold (uniform column, delta = 0) is
``fem.weakly_nonlinear.greenhill_threshold_airy``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import brentq

__all__ = [
    "static_reference",
    "static_reference_path",
    "cantilever_threshold",
    "tapered_threshold",
    "between_nodes_error",
]


def _as_profile_fn(p):
    if p is None:
        return lambda S: np.ones_like(np.asarray(S, dtype=float))
    if callable(p):
        return lambda S: np.asarray(p(S), dtype=float) * np.ones_like(np.asarray(S, dtype=float))
    return lambda S: float(p) * np.ones_like(np.asarray(S, dtype=float))


def static_reference(
    support: str,
    C: float,
    E: float,
    delta: float,
    chi: float = 0.0,
    kappa0=0.0,
    b=None,
    m=None,
    guess=None,
    nodes: int = 801,
    tol: float = 1e-10,
):
    """Static equilibrium by collocation (``scipy.integrate.solve_bvp``), independent of the FE.

    Unknowns y = (X, Y, theta, M, N_X, N_Y) with the bending moment M = b (theta' - kappa0):
    X' = cos theta, Y' = sin theta, theta' = kappa0 + M / b, M' = N_X sin theta - N_Y cos theta,
    N_X' = -m [C (1 - delta + delta X) + delta E Y],
    N_Y' = -m [delta C Y - E (1 - delta + delta X)].
    Cantilever: M = N_X = N_Y = 0 at S = 0; arch: X = chi, Y = theta = 0 at S = 0; both:
    X = 1, Y = theta = 0 at S = 1.

    The guesses (a straight rod, the S.M.'s mode-1 arch) are written here, not taken from
    ``fem.problem.rest_guess``, so that the reference shares no code with the FE solver.

    Args:
        support: "cantilever" or "arch".
        C: centrifugal number.
        E: Euler number.
        delta: L / R.
        chi: the arch's end shortening.
        kappa0: natural curvature L kappa0(S), a number or a vectorised callable of S.
        b: stiffness b(S) (number or callable; default 1).
        m: mass m(S) (number or callable; default 1).
        guess: callable S -> (6, n) array, or None for the built-in guess.
        nodes: initial collocation nodes.
        tol: solve_bvp's final tolerance.

    Returns:
        A callable S -> (6, n) array of (X, Y, theta, M, N_X, N_Y) (``sol.sol`` of solve_bvp),
        after checking success.

    Raises:
        RuntimeError: if solve_bvp fails.
    """
    rhs, bc = _elastica(support, C, E, delta, chi, kappa0, b, m)
    S = np.linspace(0.0, 1.0, nodes)
    y0 = np.asarray(guess(S), dtype=float) if guess is not None else _guess(support, C, E, chi, S)
    # Coarse then tight: the tight tolerance from a rough guess can exhaust the node budget.
    for t in (1e-6, tol):
        sol = solve_bvp(rhs, bc, S, y0, tol=t, max_nodes=200000)
        if not sol.success:
            raise RuntimeError(f"solve_bvp: {sol.message}")
        S, y0 = sol.x, sol.y
    return sol.sol


def _elastica(support, C, E, delta, chi, kappa0, b, m):
    """The right-hand side and the boundary conditions of :func:`static_reference`."""
    k0, bf, mf = _as_profile_fn(kappa0), _as_profile_fn(b), _as_profile_fn(m)

    def rhs(S, y):
        X, Y, th, M, NX, NY = y
        xr = 1.0 - delta + delta * X
        return np.vstack(
            [
                np.cos(th),
                np.sin(th),
                k0(S) + M / bf(S),
                NX * np.sin(th) - NY * np.cos(th),
                -mf(S) * (C * xr + delta * E * Y),
                -mf(S) * (delta * C * Y - E * xr),
            ]
        )

    def bc(ya, yb):
        if support == "cantilever":
            left = [ya[3], ya[4], ya[5]]
        else:
            left = [ya[0] - chi, ya[1], ya[2]]
        return np.array(left + [yb[0] - 1.0, yb[1], yb[2]])

    return rhs, bc


def _guess(support, C, E, chi, S):
    """The built-in guess: a straight rod, or the S.M.'s mode-1 arch."""
    if support == "cantilever":
        return np.vstack([S, 0 * S, 0 * S, 0 * S, -C * S, E * S])
    sq = math.sqrt(chi)
    th = 2 * sq * np.sin(2 * np.pi * S)
    return np.vstack(
        [
            S,
            sq * (1 - np.cos(2 * np.pi * S)) / np.pi,
            th,
            4 * np.pi * sq * np.cos(2 * np.pi * S),
            -4 * np.pi**2 + 0 * S,
            0 * S,
        ]
    )


def static_reference_path(
    support: str, C: float, E: float, delta: float, steps: int | None = None, **kw
):
    """The :func:`static_reference` reached by continuation in C from 0.

    It follows the stable branch that the Euler force E selects, instead of whatever branch the
    first guess is nearest to; ``steps`` load steps (default one per unit of C).
    """
    steps = steps or max(1, math.ceil(abs(C) / 1.0))
    ref = None
    for k in range(1, steps + 1):
        guess = None if ref is None else ref
        ref = static_reference(support, C * k / steps, E, delta, guess=guess, **kw)
    return ref


def cantilever_threshold(
    delta: float = 0.0, b=None, m=None, dC: float = 0.25, C_max: float = 400.0
) -> float:
    """Linear buckling threshold C* of a straight cantilever with sections b(S), m(S), any delta.

    The straight state (theta = Y = 0, X = S) carries N_X = -C G(S), N_Y = 0 with
    G(S) = int_0^S m(xi) (1 - delta + delta xi) dxi (the centrifugal load on the inner part).
    Linearized about it (E = 0, kappa0 = 0), with the moment mu = b theta' and
    P(S) = int_0^S m Y (the transverse centrifugal load delta C m Y, integrated from the free
    end):

        theta' = mu / b,   mu' = -C G theta + delta C P,   Y' = theta,   P' = m Y,

    mu(0) = P(0) = 0 at the free end, theta(1) = Y(1) = 0 at the clamp. Y(0) is not known at
    the free end, so two solutions are shot from S = 0 (theta = 1, Y = 0 and theta = 0,
    Y = 1); a buckling mode exists iff the 2x2 determinant of their end values (theta(1),
    Y(1)) vanishes. It is 1 at C = 0; C* is its first sign change on a scan in steps dC,
    polished by brentq. For b = m = 1 this is the S.M.'s leading-order problem (eq.
    "phiproblem") written with Y instead of the double integral J = -P; at delta = 0 the Y
    equations decouple and it is (b theta')' + C G theta = 0.

    Args:
        delta: L / R (>= 0).
        b: bending stiffness B(S)/B(1) (number or vectorised callable; default 1).
        m: mass per length rhoA(S)/rhoA(1) (default 1).
        dC: scan step in C.
        C_max: the scan's end.

    Returns:
        C*, in units of the clamped (S = 1) section's C.

    Raises:
        RuntimeError: no threshold below C_max, or an integration failure.
    """
    det = _buckling_determinant(float(delta), _as_profile_fn(b), _as_profile_fn(m))
    c_prev, d_prev = 0.0, 1.0
    c = dC
    while c <= C_max:
        d = det(c)
        if d == 0.0:
            return c
        if np.sign(d) != np.sign(d_prev):
            return float(brentq(det, c_prev, c, xtol=1e-13, rtol=1e-14))
        c_prev, d_prev = c, d
        c += dC
    raise RuntimeError(f"no buckling threshold below C = {C_max} (delta = {float(delta)})")


class _NotFinite(ArithmeticError):
    """A shot's right-hand side is not finite (a vanishing section, an overflow)."""


def _buckling_determinant(delta, bf, mf):
    """C -> the 2x2 determinant of the two shots' end values (theta(1), Y(1))."""

    def rhs(S, y, C):
        # (theta, mu, Y, P) for the two shots, then G
        bS, mS, G = float(bf(S)), float(mf(S)), y[8]
        if not (bS > 0.0 and math.isfinite(bS) and math.isfinite(mS)):
            # (a section that vanishes: the step control would chase NaN for ever)
            raise _NotFinite(f"b = {bS:.3g}, m = {mS:.3g} at S = {S:.6g}")
        out = np.empty(9)
        for k in (0, 4):
            th, mu, Y, P = y[k : k + 4]
            out[k : k + 4] = (mu / bS, -C * G * th + delta * C * P, th, mS * Y)
        out[8] = mS * (1.0 - delta + delta * S)
        if not np.all(np.isfinite(out)):
            raise _NotFinite(f"the shot overflows at S = {S:.6g}")
        return out

    def det(C):
        y0 = np.array([1.0, 0, 0, 0, 0, 0, 1.0, 0, 0])
        try:
            sol = solve_ivp(rhs, (0.0, 1.0), y0, args=(C,), method="DOP853", rtol=1e-12, atol=1e-13)
        except _NotFinite as exc:
            raise RuntimeError(f"solve_ivp failed at C = {C}: {exc}") from None
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at C = {C}: {sol.message}")
        e = sol.y[:, -1]
        return e[0] * e[6] - e[4] * e[2]

    return det


def tapered_threshold(thickness_inner: float, delta: float = 0.0) -> float:
    """Linear buckling C* of a linearly tapered column under its centrifugal load.

    h(S) = h_i + (1 - h_i) S (outer end reference), b = h^3, m = h;
    :func:`cantilever_threshold` with these sections. At delta = 0 the linearized moment
    balance is (b theta')' + C M(S) theta = 0 with b theta'(0) = 0, theta(1) = 0 and
    M(S) = int_0^S m.
    """
    hi = float(thickness_inner)
    h = lambda S: hi + (1.0 - hi) * S  # noqa: E731
    return cantilever_threshold(delta, b=lambda S: h(S) ** 3, m=h)


def between_nodes_error(solver, ref, points=(0.1127016654, 0.3, 0.5, 0.7, 0.8872983346)):
    """An FE solution's largest errors against a reference inside the cells.

    Args:
        solver: an ``fem.fe.FESolver`` holding the solution.
        ref: a reference callable S -> (6, n) (:func:`static_reference`).
        points: reference-cell coordinates in (0, 1) where the errors are taken (not nodes).

    Returns:
        (max |r - r_ref|, max |theta - theta_ref|) over those points of every cell.
    """
    from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

    import ufl
    from dolfinx import fem

    d = solver.disc
    r, th, _ = ufl.split(d.w)
    expr = fem.Expression(ufl.as_vector([r[0], r[1], th]), np.array(points)[:, None])
    ncell = d.mesh.topology.index_map(1).size_local
    cells = np.arange(ncell, dtype=np.int32)
    vals = expr.eval(d.mesh, cells)  # (ncell, npts, 3)
    geo = d.mesh.geometry.x[:, 0][d.mesh.geometry.dofmaps[0]]  # (ncell, 2) vertex coordinates
    S = geo[:, :1] + np.asarray(points)[None, :] * (geo[:, 1:2] - geo[:, :1])
    y = ref(S.ravel())
    eX = np.max(np.hypot(vals[..., 0].ravel() - y[0], vals[..., 1].ravel() - y[1]))
    eT = np.max(np.abs(vals[..., 2].ravel() - y[2]))
    return float(eX), float(eT)
