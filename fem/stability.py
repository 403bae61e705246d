"""Linear buckling and stability of rod equilibria from the FE linearization (SLEPc).

The static system (residual, Jacobian, position mass) is ``fem.static.StaticSystem``.

Linear buckling threshold C*(delta) of the straight cantilever
    The straight state X = S, Y = 0, theta = 0 is an equilibrium for every C when E = kappa0 = 0,
    with a discrete contact force N linear in C. The Jacobian about it is therefore affine in C,
    J(C) = J0 + C G (J0 at C = 0, G = J(1) - J0, N re-solved at each). Buckling is the
    generalized eigenvalue problem

        J0 v = C (-G) v,

    whose "B" = -G is singular: its constraint rows, its theta-N coupling and the clamped rows
    vanish (the multiplier block stays in the pencil, so that v satisfies the linearized
    inextensibility exactly; the singular directions are infinite eigenvalues). It is solved by
    SLEPc Krylov-Schur with shift-and-invert about a target (J0 - sigma B = J(sigma) factored by
    MUMPS), and C* is the smallest positive real eigenvalue. The mode phi = delta theta is
    normalised phi(0) = 1; c1 = int a phi with a(S) = (1 - delta) S + delta S^2/2 (and c2, c3 by
    the S.M. formulas evaluated on the FE mode, ``fe_weakly_nonlinear_constants``).

Stability of an equilibrium
    The linearized dynamics (inertia on, no damping, no Coriolis) about q is M dq_tt + J dq = 0
    with the constraint rows in J; dq = v exp(s T) gives the pencil J v = lambda M v with
    lambda = -s^2. M is singular (theta, N, clamped dofs): those are infinite eigenvalues; the
    finite ones are the squared natural frequencies of the constrained rod. The equilibrium is
    (linearly) stable iff all finite lambda are real and positive. The Euler load makes J
    non-symmetric (its position block has the antisymmetric part E delta [[0, 1], [-1, 0]]), so
    lambda may be complex (flutter): reported as unstable. ``smallest_eigenvalues`` returns the
    finite eigenvalues with the smallest real part (shift-and-invert about a target below the
    spectrum, chosen from the size of the loads and of N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from fem.petsc_init import PETSc

import numpy as np
import scipy.sparse as sp
import ufl
from dolfinx import fem

from fem.problem import SolverError
from fem.static import StaticSystem, straight_cantilever

__all__ = [
    "BucklingResult",
    "linear_buckling",
    "buckling_pencil",
    "fe_weakly_nonlinear_constants",
    "StabilityResult",
    "stability",
    "smallest_eigenvalues",
    "critical_mode",
    "fe_buckling_table",
    "fe_c1_sign_change",
    "buckling_convergence",
    "generalized_eigs",
]


# --------------------------------------------------------------------------------------------
# SLEPc helpers
# --------------------------------------------------------------------------------------------
def _petsc(A: sp.csr_matrix) -> PETSc.Mat:
    A = A.tocsr()
    A.sort_indices()
    M = PETSc.Mat().createAIJ(
        size=A.shape,
        csr=(A.indptr.astype(PETSc.IntType), A.indices.astype(PETSc.IntType), A.data),
        comm=PETSc.COMM_SELF,
    )
    M.assemble()
    return M


def generalized_eigs(
    A: sp.csr_matrix,
    B: sp.csr_matrix,
    target: float,
    nev: int = 6,
    tol: float = 1e-12,
    which: str = "magnitude",
):
    """Eigenpairs of A v = lambda B v nearest ``target`` (SLEPc, shift-and-invert, MUMPS).

    Returns (lambdas complex array, vectors as columns, real part of each vector).
    """
    from slepc4py import SLEPc

    Ap, Bp = _petsc(A), _petsc(B)
    eps = SLEPc.EPS().create(PETSc.COMM_SELF)
    eps.setOperators(Ap, Bp)
    eps.setProblemType(SLEPc.EPS.ProblemType.GNHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    ksp = st.getKSP()
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType("mumps")
    eps.setTarget(float(target))
    eps.setWhichEigenpairs(
        SLEPc.EPS.Which.TARGET_MAGNITUDE if which == "magnitude" else SLEPc.EPS.Which.TARGET_REAL
    )
    eps.setDimensions(nev=int(nev), ncv=max(2 * int(nev) + 1, 20))
    eps.setTolerances(tol, 500)
    eps.solve()
    nconv = eps.getConverged()
    lams, vecs = [], []
    vr, vi = Ap.createVecs()
    for i in range(nconv):
        lam = eps.getEigenpair(i, vr, vi)
        lams.append(complex(lam))
        vecs.append(vr.getArray().copy() + 1j * vi.getArray().copy())
    for o in (eps, Ap, Bp, vr, vi):
        o.destroy()
    if not lams:
        raise SolverError("SLEPc found no eigenpair", reason=f"target {target}")
    return np.array(lams), np.array(vecs).T


# --------------------------------------------------------------------------------------------
# linear buckling
# --------------------------------------------------------------------------------------------
def _a(S, delta):
    return (1.0 - delta) * S + 0.5 * delta * S * S


@dataclass
class BucklingResult:
    """C* and the mode of the straight cantilever at one mesh.

    S, phi: theta-mode on the sorted theta nodes, phi(0) = 1; c1 = int a phi (exact quadrature
    of the FE mode; nan for a non-uniform section, where the S.M.'s c1 does not apply);
    eigenvalues: the converged C's nearest the target (for inspection).
    A tapered (non-uniform) straight cantilever is allowed: C* is then the threshold of the
    reference (clamped-end) section's C.
    """

    delta: float
    elements: int
    degree: int
    C_star: float
    c1: float
    S: np.ndarray
    phi: np.ndarray
    eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0))
    system: Any = field(default=None, repr=False)
    vector: np.ndarray | None = field(default=None, repr=False)


def buckling_pencil(sysm: StaticSystem) -> tuple[np.ndarray, sp.csr_matrix, sp.csr_matrix]:
    """The straight cantilever's buckling pencil J0 v = C B v (see the module docstring).

    The straight state X = S, Y = theta = 0 is solved for at C = 0 and C = 1 (E = 0; N is linear
    in C), J0 = J(C = 0) and B = J(0) - J(1) = -G, so that J(C) = J0 - C B.

    Args:
        sysm: the static system of a naturally straight cantilever (any section profile).

    Returns:
        (q0, J0, B): the straight state at C = 0 and the two matrices (scipy CSR).

    Raises:
        SolverError: if Newton fails, or the state at C = 1 is not straight.
    """
    qa, _ = sysm.newton(sysm.rest_guess(), 0.0, 0.0)  # straight: X = S, Y = 0, theta = 0
    qb, _ = sysm.newton(qa, 1.0, 0.0)  # the discrete straight state with N at C = 1
    geo_move = np.abs(qb - qa)[sysm.geometric].max()
    if geo_move > 1e-10:
        raise SolverError("the straight state is not an equilibrium", reason=f"{geo_move:.2e}")
    J0 = sysm.jacobian(qa, 0.0, 0.0)
    B = (J0 - sysm.jacobian(qb, 1.0, 0.0)).tocsr()
    B.eliminate_zeros()
    return qa, J0, B


def linear_buckling(
    delta: float,
    elements: int = 64,
    degree: int = 2,
    target: float = 0.0,
    nev: int = 6,
    system: StaticSystem | None = None,
) -> BucklingResult:
    """FE buckling threshold C*(delta) of the uniform straight cantilever (see module doc)."""
    sysm = system or StaticSystem(straight_cantilever(delta), elements, degree)
    d = sysm.disc
    if sysm.problem.support != "cantilever":
        raise ValueError("linear_buckling: the straight state needs a cantilever")
    k0 = getattr(d.coeffs.kappa0, "value", None)
    if k0 is None or float(np.max(np.abs(k0))) != 0.0:
        raise ValueError("linear_buckling: needs a naturally straight cantilever")
    d.coeffs.delta.value = float(delta)  # a reused system may be retargeted to another delta
    _, J0, B = buckling_pencil(sysm)
    lam, vec = generalized_eigs(J0, B, target, nev=nev)
    real = np.abs(lam.imag) <= 1e-8 * np.maximum(1.0, np.abs(lam.real))
    pos = real & (lam.real > 0)
    if not pos.any():
        raise SolverError(
            "no positive buckling eigenvalue near the target",
            reason=f"target {target}, found {lam}",
        )
    k = int(np.argmin(np.where(pos, lam.real, np.inf)))
    v = vec[:, k]
    v = np.real(v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])))
    th = v[d.idx_t]
    order = d.order_t
    S = sysm.disc.V_t.tabulate_dof_coordinates()[:, 0][order]
    phi = th[order]
    scale = phi[0]
    phi = phi / scale
    # c1 = int a phi by the mesh quadrature of the FE function
    fphi = fem.Function(d.V_t)
    fphi.x.array[:] = th / scale
    Sx = ufl.SpatialCoordinate(d.mesh)[0]
    c1 = (
        fem.assemble_scalar(fem.form(((1.0 - delta) * Sx + 0.5 * delta * Sx * Sx) * fphi * d.dx))
        if sysm.problem.uniform
        else math.nan
    )
    vfull = v / scale
    return BucklingResult(
        delta=float(delta),
        elements=sysm.elements,
        degree=sysm.pair.theta_degree,
        C_star=float(lam[k].real),
        c1=float(c1),
        S=S,
        phi=phi,
        eigenvalues=np.sort(lam.real[real]),
        system=sysm,
        vector=vfull,
    )


def fe_weakly_nonlinear_constants(res: BucklingResult, n_fine: int = 4001) -> dict:
    """c1, c2, c3 (S.M. eq. defnc1c2c3) evaluated on the FE mode.

    phi is sampled from the FE function on a fine uniform grid (P_k interpolation inside each
    cell) and the nested integrals U, V, W are cumulative Simpson quadratures; c1 is the exact
    mesh-quadrature value of ``res``. Also c2 by the energy identity int phi'^2 / C*.
    """
    from scipy.integrate import cumulative_simpson, simpson

    d = res.system.disc
    assert res.vector is not None
    delta, C = res.delta, res.C_star
    S = np.linspace(0.0, 1.0, n_fine)
    fphi = fem.Function(d.V_t)
    fphi.x.array[:] = res.vector[d.idx_t]
    phi = _eval_function(fphi, S)
    dphi = np.gradient(phi, S, edge_order=2)
    a = _a(S, delta)

    def dbl(g):  # -int_0^S int_xi^1 g
        tail = simpson(g, x=S) - cumulative_simpson(g, x=S, initial=0.0)
        return -cumulative_simpson(tail, x=S, initial=0.0)

    U, V, W = dbl(phi), dbl(phi**2), dbl(phi**3)
    c2 = simpson(a * phi**2 - delta * U * phi, x=S)
    c3 = (
        C
        / 6.0
        * simpson(
            a * phi**4 - 3 * delta * U * phi**3 + 3 * delta * V * phi**2 - delta * W * phi, x=S
        )
    )
    return {
        "delta": delta,
        "C_star": C,
        "c1": res.c1,
        "c2": float(c2),
        "c3": float(c3),
        "c2_energy": float(simpson(dphi**2, x=S) / C),
    }


def _eval_function(f, S):
    from dolfinx import geometry

    msh = f.function_space.mesh
    pts = np.zeros((len(S), 3))
    pts[:, 0] = np.clip(S, 0.0, 1.0)
    tree = geometry.bb_tree(msh, msh.topology.dim)
    cand = geometry.compute_collisions_points(tree, pts)
    cells = geometry.compute_colliding_cells(msh, cand, pts)
    cell = np.array([cells.links(i)[0] for i in range(len(S))], dtype=np.int32)
    return f.eval(pts, cell).ravel()


def buckling_convergence(
    delta: float, elements=(4, 8, 16, 32), degree: int = 2, C_ref: float | None = None
) -> dict:
    """FE C* at each mesh and its errors against C_ref (shooting by default).

    Returns:
        {"delta", "elements", "h" (= 1/elements), "C_star", "C_ref", "error"}; the orders
        follow from ``postprocess.metrics`` (``observed_orders``, ``fitted_order`` of h, error).
    """
    if C_ref is None:
        from fem.weakly_nonlinear import weakly_nonlinear_constants

        C_ref = weakly_nonlinear_constants(delta)["C_star"]
    Cs = np.array([linear_buckling(delta, n, degree).C_star for n in elements])
    err = np.abs(Cs - C_ref)
    return {
        "delta": delta,
        "elements": list(elements),
        "h": 1.0 / np.asarray(elements, dtype=float),
        "C_star": Cs,
        "C_ref": C_ref,
        "error": err,
    }


def fe_c1_sign_change(
    bracket=(1.3, 1.45), elements: int = 32, degree: int = 2, xtol: float = 1e-7
) -> float:
    """delta_0 where the FE c1 vanishes (brentq on the FE eigenmode's c1; one system reused)."""
    from scipy.optimize import brentq

    sysm = StaticSystem(straight_cantilever(bracket[0]), elements, degree)
    return brentq(lambda dl: linear_buckling(dl, system=sysm).c1, *bracket, xtol=xtol)


def fe_buckling_table(
    deltas, elements: int = 64, degree: int = 2, with_reference: bool = True
) -> list[dict]:
    """Rows delta, elements, C_star_fe, c1_fe, c2_fe, c3_fe (and shooting values, rel. errors).

    For ``gyrorod buckling``: one StaticSystem is built and retargeted to every delta.
    """
    rows = []
    sysm = None
    for dl in np.atleast_1d(np.asarray(deltas, dtype=float)):
        if sysm is None:
            sysm = StaticSystem(straight_cantilever(float(dl)), int(elements), degree)
        res = linear_buckling(float(dl), system=sysm)
        k = fe_weakly_nonlinear_constants(res)
        row = {
            "delta": float(dl),
            "elements": int(elements),
            "degree": int(degree),
            "C_star_fe": res.C_star,
            "c1_fe": res.c1,
            "c2_fe": k["c2"],
            "c3_fe": k["c3"],
        }
        if with_reference:
            from fem.weakly_nonlinear import weakly_nonlinear_constants

            ref = weakly_nonlinear_constants(float(dl))
            for key in ("C_star", "c1", "c2", "c3"):
                row[f"{key}_shooting"] = float(ref[key])
            row["C_star_rel_error"] = abs(res.C_star - ref["C_star"]) / ref["C_star"]
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------
# stability of an equilibrium
# --------------------------------------------------------------------------------------------
@dataclass
class StabilityResult:
    """Finite eigenvalues lambda (= omega^2) of J v = lambda M v with the smallest real parts."""

    eigenvalues: np.ndarray
    stable: bool
    flutter: bool

    @property
    def smallest(self) -> complex:
        """The finite eigenvalue with the smallest real part."""
        return complex(self.eigenvalues[0])


def _target_below(sysm: StaticSystem, q, C, E) -> float:
    Nmax = float(np.abs(q[sysm.disc.idx_N]).max()) if q.size else 0.0
    return -(5.0 + 2.0 * (abs(C) + abs(E) + Nmax))


def smallest_eigenvalues(
    sysm: StaticSystem, q, C, E, nev: int = 4, J: sp.csr_matrix | None = None
) -> np.ndarray:
    """The nev finite eigenvalues of J v = lambda M v with the smallest real part (sorted)."""
    J = sysm.jacobian(q, C, E) if J is None else J
    M = sysm.mass()
    sigma = _target_below(sysm, q, C, E)
    lam, _ = generalized_eigs(J, M, sigma, nev=nev + 2)
    lam = lam[np.isfinite(lam) & (np.abs(lam) < 1e12)]
    lam = lam[np.argsort(lam.real)]
    return lam[:nev]


def critical_mode(sysm: StaticSystem, q, C, E) -> tuple[float, np.ndarray]:
    """(lambda_min, its eigenvector) of J v = lambda M v at q.

    Near a bifurcation the eigenvector is the direction of the bifurcating branch (the null
    vector of J at the bifurcation point).
    """
    J = sysm.jacobian(q, C, E)
    sigma = _target_below(sysm, q, C, E)
    lam, vec = generalized_eigs(J, sysm.mass(), sigma, nev=4)
    ok = np.isfinite(lam) & (np.abs(lam) < 1e12)
    k = int(np.argmin(np.where(ok, lam.real, np.inf)))
    v = vec[:, k]
    v = np.real(v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])))
    return float(lam[k].real), v


def stability(
    sysm: StaticSystem, q, C, E, nev: int = 4, imag_tol: float = 1e-8, J=None
) -> StabilityResult:
    """Linear stability of the equilibrium q at loads (C, E) (see module docstring)."""
    lam = smallest_eigenvalues(sysm, q, C, E, nev=nev, J=J)
    flutter = bool(np.any(np.abs(lam.imag) > imag_tol * np.maximum(1.0, np.abs(lam.real))))
    stable = bool(lam[0].real > 0 and not flutter)
    return StabilityResult(eigenvalues=lam, stable=stable, flutter=flutter)
