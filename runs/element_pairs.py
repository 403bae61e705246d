"""Element-pair study for the mixed rod formulation, and the independent references it uses.

Run ``python -m runs.element_pairs`` (about a minute). For each pair of (positions, theta, N)
elements it measures, on

* a static post-buckled cantilever (delta = 0.1, C = 12, E = 0.5, kappa0 = 0): errors of the tip
  position, of X and theta over the rod and of N against a scipy ``solve_bvp`` reference at
  8/16/32 elements, with the fitted orders, and whether SNES reported convergence;
* the arch at rest (chi = 0.05, C = E = 0): the relative spread of the multiplier (exactly
  constant for the exact solution) and the scaled smallest singular value of the Jacobian at the
  solution (or at the S.M.'s mode-1 guess when SNES fails);
* the Greenhill problem (cantilever, delta = 0, E = 0): the discrete linear buckling threshold
  C_c from the generalized eigenproblem of the static Jacobian at the straight state, against
  the exact root of sqrt(3) Ai(-C^(1/3)) + Bi(-C^(1/3)) = 0 (C_c = 7.837347...), and the scaled
  smallest singular value of the Jacobian at the straight state at C = 0.

Findings (the recommended pair P2-P2-DG1 is the default of ``fem.fe``): pairs with N in
DG_{k-1} under P_k positions are stable everywhere (P1-P1-DG0 order 2; P2-P2-DG1 tip order 4,
positions/theta between nodes order 3, N order 2, Greenhill 7.837451 / 7.837354 / 7.837348;
P3-P3-DG2 higher). N in DG0 under P2 positions leaves the midpoint bubbles uncontrolled:
exactly singular without centrifugal stiffness (arch at rest, straight state at delta = 0) and,
with it, SNES converges to an O(1)-wrong answer. Continuous N (P2-P2-P1) is singular at the arch
at rest and the straight state; equal-order pairs are singular at the straight state and give a
checkerboard multiplier on the arch.

The references here use scipy only (no DOLFINx), so tests import them too:
``static_reference`` (cantilever or arch, any delta, b(S), m(S), kappa0(S)),
``greenhill_threshold`` and ``tapered_threshold`` (shooting for (b theta')' + C M(S) theta = 0).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import brentq

# --- independent references (scipy only) -----------------------------------------------------


def _as_profile_fn(p):
    if p is None:
        return lambda S: np.ones_like(np.asarray(S, dtype=float))
    if callable(p):
        return lambda S: np.asarray(p(S), dtype=float) * np.ones_like(np.asarray(S, dtype=float))
    return lambda S: float(p) * np.ones_like(np.asarray(S, dtype=float))


def static_reference(support: str, C: float, E: float, delta: float, chi: float = 0.0,
                     kappa0=0.0, b=None, m=None, guess=None, nodes: int = 801,
                     tol: float = 1e-10):
    """Static equilibrium by collocation (``scipy.integrate.solve_bvp``), independent of the FE.

    Unknowns y = (X, Y, theta, M, N_X, N_Y) with the bending moment M = b (theta' - kappa0):
    X' = cos theta, Y' = sin theta, theta' = kappa0 + M / b, M' = N_X sin theta - N_Y cos theta,
    N_X' = -m [C (1 - delta + delta X) + delta E Y],
    N_Y' = -m [delta C Y - E (1 - delta + delta X)].
    Cantilever: M = N_X = N_Y = 0 at S = 0; arch: X = chi, Y = theta = 0 at S = 0; both:
    X = 1, Y = theta = 0 at S = 1.

    Args:
        kappa0, b, m: numbers or vectorised callables of S (default kappa0 = 0, b = m = 1).
        guess: callable S -> (6, n) array, or None for the natural shape / the S.M. mode-1 guess.
    Returns: a callable S -> (6, n) array (``sol.sol`` of solve_bvp), after checking success.
    """
    k0, bf, mf = _as_profile_fn(kappa0), _as_profile_fn(b), _as_profile_fn(m)

    def rhs(S, y):
        X, Y, th, M, NX, NY = y
        xr = 1.0 - delta + delta * X
        return np.vstack([np.cos(th), np.sin(th), k0(S) + M / bf(S),
                          NX * np.sin(th) - NY * np.cos(th),
                          -mf(S) * (C * xr + delta * E * Y),
                          -mf(S) * (delta * C * Y - E * xr)])

    def bc(ya, yb):
        if support == "cantilever":
            left = [ya[3], ya[4], ya[5]]
        else:
            left = [ya[0] - chi, ya[1], ya[2]]
        return np.array(left + [yb[0] - 1.0, yb[1], yb[2]])

    S = np.linspace(0.0, 1.0, nodes)
    if guess is not None:
        y0 = np.asarray(guess(S), dtype=float)
    elif support == "cantilever":
        y0 = np.vstack([S, 0 * S, 0 * S, 0 * S, -C * S, E * S])
    else:
        sq = math.sqrt(chi)
        th = 2 * sq * np.sin(2 * np.pi * S)
        y0 = np.vstack([S, sq * (1 - np.cos(2 * np.pi * S)) / np.pi, th,
                        4 * np.pi * sq * np.cos(2 * np.pi * S), -4 * np.pi**2 + 0 * S, 0 * S])
    # Coarse then tight: the tight tolerance from a rough guess can exhaust the node budget.
    for t in (1e-6, tol):
        sol = solve_bvp(rhs, bc, S, y0, tol=t, max_nodes=200000)
        if not sol.success:
            raise RuntimeError(f"solve_bvp: {sol.message}")
        S, y0 = sol.x, sol.y
    return sol.sol


def static_reference_path(support: str, C: float, E: float, delta: float, steps: int | None = None,
                          **kw):
    """``static_reference`` reached by continuation in C from 0 (follows the stable branch that
    the Euler force E selects, instead of whatever branch the first guess is nearest to)."""
    steps = steps or max(1, math.ceil(abs(C) / 1.0))
    ref = None
    for k in range(1, steps + 1):
        guess = None if ref is None else ref
        ref = static_reference(support, C * k / steps, E, delta, guess=guess, **kw)
    return ref


def greenhill_threshold() -> float:
    """Exact C_c of (theta'' + C S theta = 0, theta'(0) = 0, theta(1) = 0): first root of
    sqrt(3) Ai(-C^(1/3)) + Bi(-C^(1/3)) (S.M. eq. phisolnzerodelta)."""
    from scipy.special import airy

    def f(C):
        ai, _, bi, _ = airy(-C ** (1.0 / 3.0))
        return math.sqrt(3.0) * ai + bi

    return brentq(f, 5.0, 10.0, xtol=1e-14, rtol=1e-15)


def tapered_threshold(thickness_inner: float, C_bracket=(1.0, 40.0)) -> float:
    """Linear buckling C_c of a linearly tapered column under its centrifugal load at delta = 0.

    h(S) = h_i + (1 - h_i) S (outer end reference), b = h^3, m = h. The straight state has
    N_X(S) = -C M(S) with M(S) = int_0^S m, so the linearized moment balance is
    (b theta')' + C M(S) theta = 0 with b theta'(0) = 0, theta(1) = 0. Shooting from S = 0
    (theta = 1, b theta' = 0) for theta(1; C) = 0, first root in C.
    """
    hi = float(thickness_inner)
    h = lambda S: hi + (1.0 - hi) * S  # noqa: E731
    M = lambda S: hi * S + 0.5 * (1.0 - hi) * S**2  # noqa: E731

    def theta1(C):
        f = lambda S, y: [y[1] / h(S) ** 3, -C * M(S) * y[0]]  # noqa: E731
        return solve_ivp(f, (0.0, 1.0), [1.0, 0.0], rtol=1e-13, atol=1e-14).y[0, -1]

    Cs = np.linspace(C_bracket[0], C_bracket[1], 80)
    a, fa = Cs[0], theta1(Cs[0])
    for b in Cs[1:]:  # the first sign change is the first eigenvalue
        fb = theta1(b)
        if fa * fb < 0:
            return brentq(theta1, a, b, xtol=1e-13, rtol=1e-14)
        a, fa = b, fb
    raise RuntimeError("no root in bracket")


# --- FE measurements ------------------------------------------------------------------------

def _problem(support, C, E, delta, chi=0.05, inertia=False, ramp=False, **kw):
    """A constant-load static problem; ``ramp``: C(T) = C T for continuation over T in [0, 1]."""
    from fem.problem import RodProblem

    Cf = (lambda T: C * T) if ramp else (lambda T: C)
    return RodProblem(support=support, delta=delta, damping_number=0.0,
                      centrifugal_number=Cf, euler_number=lambda T: E,
                      omega_tstar=lambda T: 0.0, duration=1.0, end_shortening=chi,
                      inertia=inertia, coriolis=False, damping=False, **kw)


TIGHT = {"snes_rtol": 1e-13, "snes_atol": 1e-13, "snes_stol": 1e-14, "snes_max_it": 50}


def static_errors(pair, elements, support, C, E, delta, ref, chi=0.05, petsc=None, **kw):
    """FE static solve with ``pair``; errors against the reference callable ``ref``."""
    from fem.fe import FESolver

    prob = _problem(support, C, E, delta, chi, ramp=True, **kw)
    s = FESolver(prob, elements=elements, pair=pair, petsc_options=petsc or TIGHT)
    out = {"converged": True}
    try:
        if support == "arch" and C == 0 and E == 0:
            st = s.rest_state()
        else:  # continuation in C, as the reference
            st = list(s.solve(np.linspace(0.0, 1.0, 13)))[-1][2]
    except Exception as e:  # SolverError and PETSc errors alike
        out["converged"] = False
        out["error"] = str(e).splitlines()[0]
        return out, s
    y = ref(st.S)
    out["tip"] = math.hypot(st.X[0] - y[0, 0], st.Y[0] - y[1, 0])
    out["X"] = float(np.max(np.abs(st.X - y[0])))
    out["theta"] = float(np.max(np.abs(st.theta - y[2])))
    Sn, NX, NY = s.multiplier_dofs()
    yn = ref(Sn)
    scale = max(1.0, float(np.max(np.abs(yn[4]))), float(np.max(np.abs(yn[5]))))
    out["N"] = float(max(np.max(np.abs(NX - yn[4])), np.max(np.abs(NY - yn[5]))))
    out["N_rel"] = out["N"] / scale
    out["N_spread"] = float((NX.max() - NX.min()) / max(1e-300, abs(NX.mean())))
    out["N_alternation"] = alternation(NX)
    out["r_between"], out["theta_between"] = between_nodes_error(s, ref)
    out["newton"] = s.stats["newton_iterations"]
    return out, s


def scaled_smin(A) -> float:
    """sigma_min / sigma_max of a (small) matrix, dense SVD."""
    sv = np.linalg.svd(A.toarray() if hasattr(A, "toarray") else A, compute_uv=False)
    return float(sv[-1] / sv[0])


def fe_buckling_threshold(elements, pair=None, delta=0.0, thickness_ratio=None, degree=2,
                          C_probe=1.0):
    """Discrete linear buckling C_c of the cantilever under its centrifugal load (E = 0).

    The straight state X = S, Y = theta = 0 with N_X from a static solve at C_probe (linear in
    C), the static Jacobian J(C) = J0 + C J1 at that state; C_c is the smallest positive
    eigenvalue of J0 x = -C J1 x. Returns (C_c, sigma_min/sigma_max of J0).
    """
    import scipy.linalg as sl

    from fem.fe import FESolver
    from fem.profile import Profile

    kw = {}
    if thickness_ratio is not None:
        kw["thickness_ratio"] = thickness_ratio if isinstance(thickness_ratio, Profile) else \
            Profile.linear(float(thickness_ratio), 1.0)
    prob = _problem("cantilever", C_probe, 0.0, delta, **kw)
    s = FESolver(prob, elements=elements, pair=pair, degree=degree, petsc_options=TIGHT)
    s.rest_state()
    d = s.disc
    d.coeffs.C.value = 0.0
    J0 = s.static_jacobian().toarray()
    smin0 = scaled_smin(J0)
    try:
        next(iter(s.solve([1.0])))  # straight state under C_probe (subcritical)
    except Exception as ex:  # noqa: BLE001  (a singular pair: report, don't stop the study)
        return float("nan"), smin0, str(ex).splitlines()[0]
    J1 = (s.static_jacobian().toarray() - J0) / C_probe
    ev = sl.eig(J0, -J1, right=False)
    ev = ev[np.isfinite(ev)]
    ev = ev[(np.abs(ev.imag) < 1e-8 * np.abs(ev.real) + 1e-12) & (ev.real > 1e-8)].real
    return float(np.min(ev)), smin0, ""


def between_nodes_error(solver, ref, points=(0.1127016654, 0.3, 0.5, 0.7, 0.8872983346)):
    """max |X - X_ref|, |theta - theta_ref| at points inside every cell (not at the nodes)."""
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


def alternation(v) -> float:
    """Fraction of sign changes in the sequence v - mean(v) (1 for a checkerboard)."""
    dv = np.sign(np.asarray(v) - np.mean(v))
    dv = dv[dv != 0]
    return float(np.mean(dv[1:] != dv[:-1])) if dv.size > 1 else 0.0


def fit_order(h, e) -> float:
    """Least-squares slope of log e against log h."""
    h, e = np.asarray(h, float), np.asarray(e, float)
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


PAIRS = ("P1-P1-DG0", "P2-P2-DG1", "P3-P3-DG2", "P2-P2-DG0", "P2-P1-DG0", "P2-P2-P1",
         "P2-P2-P2", "P1-P1-P1")


def study(pairs=PAIRS, meshes=(8, 16, 32), out=sys.stdout):
    """Run the study and print the two markdown tables; returns the raw rows."""
    from fem.spaces import ElementPair

    C, E, delta = 12.0, 0.5, 0.1
    t0 = time.perf_counter()
    ref_c = static_reference_path("cantilever", C, E, delta)
    ref_a = static_reference("arch", 0.0, 0.0, delta, chi=0.05)
    Cg = greenhill_threshold()
    rows = []
    notes = []
    for name in pairs:
        pair = ElementPair.parse(name)
        row = {"pair": name}
        row["cant"] = [static_errors(pair, n, "cantilever", C, E, delta, ref_c)[0]
                       for n in meshes]
        for n, e in zip(meshes, row["cant"]):
            if not e["converged"]:
                notes.append(f"{name}, cantilever, {n} elements: {e['error']}")
        ea, sa = static_errors(pair, 16, "arch", 0.0, 0.0, delta, ref_a)
        row["arch"] = ea
        if not ea["converged"]:
            notes.append(f"{name}, arch: {ea['error']}")
            sa._initial_guess_rest()
        row["arch_smin"] = scaled_smin(sa.static_jacobian())
        row["greenhill"] = [fe_buckling_threshold(n, pair=pair) for n in meshes]
        for n, g in zip(meshes, row["greenhill"]):
            if g[2]:
                notes.append(f"{name}, Greenhill, {n} elements: {g[2]}")
        rows.append(row)
    hs = [1.0 / n for n in meshes]

    def order(key, r):
        es = [e.get(key) for e in r["cant"]]
        if not all(e is not None and e > 0 for e in es):
            return "-"
        return f"{fit_order(hs, es):.2f}"

    def col(key, r):
        return " / ".join(f"{e[key]:.1e}" if key in e else "fail" for e in r["cant"])

    p = lambda *a: print(*a, file=out)  # noqa: E731
    p(f"Static post-buckled cantilever (delta = {delta}, C = {C}, E = {E}, continuation in C); "
      f"max errors against solve_bvp at {'/'.join(map(str, meshes))} elements and fitted order. "
      "'nodes': at the position nodes; 'between': at 5 points inside every cell.")
    p("| pair | SNES converged | tip | order | r at nodes | order | r between | order "
      "| theta between | order | N (rel) | order |")
    p("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        conv = " / ".join("yes" if e["converged"] else "no" for e in r["cant"])
        cells = []
        for k in ("tip", "X", "r_between", "theta_between", "N_rel"):
            cells += [col(k, r), order(k, r)]
        p(f"| {r['pair']} | {conv} | " + " | ".join(cells) + " |")
    p("")
    p(f"Arch at rest (chi = 0.05, 16 elements; exact N constant) and Greenhill threshold "
      f"(delta = 0, exact C_c = {Cg:.6f}); sigma = sigma_min/sigma_max of the static Jacobian")
    p("| pair | arch SNES | arch r error | N_X spread | N_X sign alternation | sigma (arch) "
      "| C_c " + " / ".join(map(str, meshes)) + " | sigma (straight, C = 0) |")
    p("|---|---|---|---|---|---|---|---|")
    for r in rows:
        a = r["arch"]
        conv = "yes" if a["converged"] else "no"
        gh = " / ".join("fail" if not np.isfinite(g[0]) else f"{g[0]:.6f}"
                        for g in r["greenhill"])
        sg = r["greenhill"][-1][1]
        fmt = lambda k: f"{a[k]:.1e}" if k in a else "-"  # noqa: E731
        alt = (f"{a['N_alternation']:.2f}" if a.get("N_spread", 0.0) > 1e-12 else "-")
        p(f"| {r['pair']} | {conv} | {fmt('X')} | {fmt('N_spread')} | {alt} | "
          f"{r['arch_smin']:.1e} | {gh} | {sg:.1e} |")
    if notes:
        p("\nFailures:")
        for n in notes:
            p(f"- {n}")
    p(f"\n(study took {time.perf_counter() - t0:.0f} s)")
    return rows


if __name__ == "__main__":
    study()
