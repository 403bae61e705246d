"""Element-pair study for the mixed rod formulation.

Run ``python -m runs.studies.element_pairs`` (about a minute). For each pair of (positions, theta,
N) elements it measures, on

* a static post-buckled cantilever (delta = 0.1, C = 12, E = 0.5, kappa0 = 0): errors of the tip
  position, of X and theta over the rod and of N against a scipy ``solve_bvp`` reference at
  8/16/32 elements, with the fitted orders, and whether SNES reported convergence;
* the arch at rest (chi = 0.05, C = E = 0): the relative spread of the multiplier (exactly
  constant for the exact solution) and the scaled smallest singular value of the Jacobian at the
  solution (or at the S.M.'s mode-1 guess when SNES fails);
* the Greenhill problem (cantilever, delta = 0, E = 0): the discrete linear buckling threshold C_c
  from the generalized eigenproblem of the static Jacobian at the straight state
  (``fem.stability.buckling_pencil``, solved densely here so that singular pairs are reported rather
  than stop the study), against the exact root of sqrt(3) Ai(-C^(1/3)) + Bi(-C^(1/3)) = 0
  (C_c = 7.837347...), and the scaled smallest singular value of the Jacobian at the straight
  state at C = 0.

Findings (the recommended pair P2-P2-DG1 is the default of ``fem.fe``): pairs with N in
DG_{k-1} under P_k positions are stable everywhere (P1-P1-DG0 order 2; P2-P2-DG1 tip order 4,
positions/theta between nodes order 3, N order 2, Greenhill 7.837451 / 7.837354 / 7.837348;
P3-P3-DG2 higher). N in DG0 under P2 positions leaves the midpoint bubbles uncontrolled:
exactly singular without centrifugal stiffness (arch at rest, straight state at delta = 0) and,
with it, SNES converges to an O(1)-wrong answer. Continuous N (P2-P2-P1) is singular at the arch
at rest and the straight state; equal-order pairs are singular at the straight state and give a
checkerboard multiplier on the arch.

The independent references are ``fem.references`` (``solve_bvp``) and
``fem.weakly_nonlinear.greenhill_threshold_airy``; the static Jacobian is
``fem.static.StaticSystem``'s.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from fem.problem import RodProblem, SolverError
from fem.references import between_nodes_error, static_reference, static_reference_path
from fem.spaces import ElementPair
from fem.stability import buckling_pencil
from fem.static import StaticSystem, straight_cantilever
from fem.weakly_nonlinear import greenhill_threshold_airy
from postprocess.metrics import fitted_order


def _problem(support, C, E, delta, chi=0.05, inertia=False, ramp=False, **kw):
    """A constant-load static problem; ``ramp``: C(T) = C T for continuation over T in [0, 1]."""
    Cf = (lambda T: C * T) if ramp else (lambda T: C)
    return RodProblem(
        support=support,
        delta=delta,
        damping_number=0.0,
        centrifugal_number=Cf,
        euler_number=lambda T: E,
        omega_tstar=lambda T: 0.0,
        duration=1.0,
        end_shortening=chi,
        inertia=inertia,
        coriolis=False,
        damping=False,
        **kw,
    )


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


def fe_buckling_threshold(elements, pair):
    """Discrete Greenhill threshold C_c of a pair (uniform cantilever, delta = 0, E = 0).

    The pencil J0 v = C B v of ``fem.stability.buckling_pencil``, solved densely (every
    eigenvalue, so that a singular pair gives an answer to report instead of a failed
    shift-and-invert); C_c is the smallest positive real eigenvalue.

    Returns:
        (C_c or nan, sigma_min / sigma_max of J0, the error text of a failed solve or "").
    """
    import scipy.linalg as sl

    sysm = StaticSystem(straight_cantilever(0.0), elements, pair=pair)
    # the straight guess is exactly the discrete equilibrium at C = 0: J0 even if Newton fails
    smin0 = scaled_smin(sysm.jacobian(sysm.rest_guess(), 0.0, 0.0))
    try:
        _, J0, B = buckling_pencil(sysm)
    except SolverError as ex:  # a singular pair: report, don't stop the study
        return float("nan"), smin0, str(ex).splitlines()[0]
    ev = sl.eig(J0.toarray(), B.toarray(), right=False)
    ev = ev[np.isfinite(ev)]
    ev = ev[(np.abs(ev.imag) < 1e-8 * np.abs(ev.real) + 1e-12) & (ev.real > 1e-8)].real
    return float(np.min(ev)), smin0, ""


def alternation(v) -> float:
    """Fraction of sign changes in the sequence v - mean(v) (1 for a checkerboard)."""
    dv = np.sign(np.asarray(v) - np.mean(v))
    dv = dv[dv != 0]
    return float(np.mean(dv[1:] != dv[:-1])) if dv.size > 1 else 0.0


PAIRS = (
    "P1-P1-DG0",
    "P2-P2-DG1",
    "P3-P3-DG2",
    "P2-P2-DG0",
    "P2-P1-DG0",
    "P2-P2-P1",
    "P2-P2-P2",
    "P1-P1-P1",
)


C_CANT, E_CANT, DELTA = 12.0, 0.5, 0.1
"""The post-buckled cantilever of the first table (and its delta)."""


def study(pairs=PAIRS, meshes=(8, 16, 32), out=sys.stdout):
    """Run the study and print the two markdown tables; returns the raw rows."""
    t0 = time.perf_counter()
    ref_c = static_reference_path("cantilever", C_CANT, E_CANT, DELTA)
    ref_a = static_reference("arch", 0.0, 0.0, DELTA, chi=0.05)
    notes = []
    rows = [_pair_row(name, meshes, ref_c, ref_a, notes) for name in pairs]
    p = lambda *a: print(*a, file=out)  # noqa: E731
    _cantilever_table(rows, meshes, p)
    p("")
    _arch_and_greenhill_table(rows, meshes, greenhill_threshold_airy(), p)
    if notes:
        p("\nFailures:")
        for n in notes:
            p(f"- {n}")
    p(f"\n(study took {time.perf_counter() - t0:.0f} s)")
    return rows


def _pair_row(name: str, meshes, ref_c, ref_a, notes: list) -> dict:
    """One pair: cantilever errors per mesh, the arch at rest, the Greenhill threshold."""
    pair = ElementPair.parse(name)
    row = {"pair": name}
    row["cant"] = [
        static_errors(pair, n, "cantilever", C_CANT, E_CANT, DELTA, ref_c)[0] for n in meshes
    ]
    for n, e in zip(meshes, row["cant"], strict=True):
        if not e["converged"]:
            notes.append(f"{name}, cantilever, {n} elements: {e['error']}")
    ea, sa = static_errors(pair, 16, "arch", 0.0, 0.0, DELTA, ref_a)
    row["arch"] = ea
    arch = StaticSystem(sa.problem, 16, pair=pair)  # the same dofs as the solver's
    q = sa.disc.w.x.array
    if not ea["converged"]:
        notes.append(f"{name}, arch: {ea['error']}")
        q = arch.rest_guess()
    row["arch_smin"] = scaled_smin(arch.jacobian(q, 0.0, 0.0))
    row["greenhill"] = [fe_buckling_threshold(n, pair=pair) for n in meshes]
    for n, g in zip(meshes, row["greenhill"], strict=True):
        if g[2]:
            notes.append(f"{name}, Greenhill, {n} elements: {g[2]}")
    return row


def _cantilever_table(rows, meshes, p) -> None:
    """The first table: errors against solve_bvp at each mesh, and their fitted orders."""
    hs = [1.0 / n for n in meshes]

    def order(key, r):
        es = [e.get(key) for e in r["cant"]]
        if not all(e is not None and e > 0 for e in es):
            return "-"
        return f"{fitted_order(hs, es):.2f}"

    def col(key, r):
        return " / ".join(f"{e[key]:.1e}" if key in e else "fail" for e in r["cant"])

    p(
        f"Static post-buckled cantilever (delta = {DELTA}, C = {C_CANT}, E = {E_CANT}, "
        f"continuation in C); max errors against solve_bvp at {'/'.join(map(str, meshes))} "
        "elements and fitted order. 'nodes': at the position nodes; 'between': at 5 points "
        "inside every cell."
    )
    p(
        "| pair | SNES converged | tip | order | r at nodes | order | r between | order "
        "| theta between | order | N (rel) | order |"
    )
    p("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        conv = " / ".join("yes" if e["converged"] else "no" for e in r["cant"])
        cells = []
        for k in ("tip", "X", "r_between", "theta_between", "N_rel"):
            cells += [col(k, r), order(k, r)]
        p(f"| {r['pair']} | {conv} | " + " | ".join(cells) + " |")


def _arch_and_greenhill_table(rows, meshes, Cg: float, p) -> None:
    """The second table: the arch at rest and the Greenhill threshold of each pair."""
    p(
        f"Arch at rest (chi = 0.05, 16 elements; exact N constant) and Greenhill threshold "
        f"(delta = 0, exact C_c = {Cg:.6f}); sigma = sigma_min/sigma_max of the static Jacobian"
    )
    p(
        "| pair | arch SNES | arch r error | N_X spread | N_X sign alternation | sigma (arch) "
        "| C_c " + " / ".join(map(str, meshes)) + " | sigma (straight, C = 0) |"
    )
    p("|---|---|---|---|---|---|---|---|")
    for r in rows:
        a = r["arch"]
        conv = "yes" if a["converged"] else "no"
        gh = " / ".join("fail" if not np.isfinite(g[0]) else f"{g[0]:.6f}" for g in r["greenhill"])
        sg = r["greenhill"][-1][1]

        def fmt(k, a=a):
            return f"{a[k]:.1e}" if k in a else "-"

        alt = f"{a['N_alternation']:.2f}" if a.get("N_spread", 0.0) > 1e-12 else "-"
        p(
            f"| {r['pair']} | {conv} | {fmt('X')} | {fmt('N_spread')} | {alt} | "
            f"{r['arch_smin']:.1e} | {gh} | {sg:.1e} |"
        )


if __name__ == "__main__":
    study()
