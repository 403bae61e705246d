"""The arch's energy landscape at constant angular velocity: its wells, saddles and barrier.

At constant Omega (C constant, E = 0) the rod in the rotating frame is conservative but for its
damping: with the rotating-frame energy

    H = K + Pi,   K = 1/2 int m |r_T|^2,   Pi = U + V,
    U = 1/2 int b (theta' - kappa0)^2,
    V = -C int m [(1 - delta) X + delta (X^2 + Y^2) / 2]

(dimensionless, in units of B_ref / L; V is -1/2 int rhoA Omega^2 |r|^2 ds up to the constant
-C (1 - delta)^2 / (2 delta) int m), dH/dT = -int Upsilon |r_T|^2 <= 0: the Coriolis force is
normal to the velocity and the contact force N (the multiplier of inextensibility and the
clamps) does no work on a motion that keeps the constraint. The equilibria are the critical
points of Pi on the constraint manifold; a state with H below the energy of the lowest saddle
(the mountain pass between the wells) can never leave the well it is in.

Symmetry. At E = 0 the problem is invariant under the reflection Y -> -Y, theta -> -theta,
N_Y -> -N_Y (the centrifugal force C (1 - delta + delta X, delta Y) and both clamps are), so the
wells and the saddles come in mirror pairs of equal energy; delta > 0 breaks the fore-aft
symmetry S -> 1 - S only.

Equilibria. They are continued in C (``fem.continuation``, E = 0) from the unloaded elastica's
first three modes: mode 1, the arch (the home well; the other well is its mirror), the
antisymmetric mode 2 (the S shape: one unstable direction, the mountain pass) and the
symmetric mode 3 (two unstable directions at C = 0). Their stability is that of
``fem.stability`` (finite eigenvalues of J v = lambda M v; the MoL: of the linearized
theta_TT = A theta). The barrier is the lowest equilibrium with exactly one unstable direction.

Which well. The sublevel set {Pi < Pi_saddle} has one component per well (every path between
the wells crosses Pi >= Pi_saddle). They are told apart by the separator

    phi(q) = int w Y dS / int w Y_home dS,   w = Y_home - (int Y_home Y_s / int Y_s^2) Y_s,

with Y_home the home well's and Y_s the saddle's deflection: phi is odd under the reflection,
+1 in the home well, -1 in the other, and 0 on the saddle and (by the symmetry) on its mirror,
so the hyperplane phi = 0 passes through both mountain passes. Pi restricted to it has a strict
local minimum at the saddle when g^T H^{-1} g < 0 (g the gradient of phi, H the constrained
Hessian; ``Barrier.separation``, negative on every arch checked): near the passes no state
below the barrier lies on phi = 0; globally, runs cross phi = 0 only above the barrier
(``tests/test_certificate.py``, ``runs.studies.certificate_check``), so sign(phi) names the
well. The midpoint deflection Ym is no such coordinate: the saddle's Ym is 50-90 % of the
well's, and runs cross Ym = Ym_saddle, even Ym = 0, below the barrier.

Two discretizations. The FE landscape (``fe_barrier``) is the static FE system of the run's own
mesh (``fem.static.StaticSystem``), its energies exact quadratures of the FE functions
(:class:`FEEnergy`); the MoL's (``mol_barrier``) is the MoL's static system at its N, with the
energy its equations conserve (:class:`MoLEnergy`: the trapezium-rule kernels of ``fem.mol``).
A run is certified against the barrier of its own discretization.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fem.hold import FEEnergy, MoLEnergy, hold_problem, reflect
from fem.problem import RodProblem, RodState, SolverError

__all__ = [
    "Barrier",
    "Equilibrium",
    "FEEnergy",
    "MoLEnergy",
    "fe_barrier",
    "hold_problem",
    "mol_barrier",
    "reflect",
]


# --------------------------------------------------------------------------------------------
# the landscape
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium of the hold.

    Attributes:
        name: "home well", "other well", "asymmetric saddle", "mirror saddle",
            "symmetric", "mirror symmetric".
        energy: Pi = U + V (dimensionless, units of B_ref / L).
        Ym: midpoint deflection.
        unstable: number of unstable directions (the Morse index).
        eigenvalues: the smallest eigenvalues lambda = omega^2 of the linearization.
        residual: the largest static residual entry (FE) or Newton's last residual (MoL).
        state: the equilibrium on the solver's nodes (S, X, Y, theta).
    """

    name: str
    energy: float
    Ym: float
    unstable: int
    eigenvalues: tuple[float, ...]
    residual: float
    state: RodState = field(repr=False)

    @classmethod
    def at(cls, name: str, energy, state: RodState, eigenvalues, residual: float):
        """The equilibrium ``state`` with its Pi, Ym and Morse index.

        ``energy``: the discretization's energy model; ``eigenvalues``: the finite ones,
        ascending.
        """
        lam = np.asarray(eigenvalues, float)
        return cls(
            name=name,
            energy=energy.potential(state),
            Ym=state.midpoint_deflection(),
            unstable=int(np.sum(lam < 0.0)),
            eigenvalues=tuple(float(v) for v in lam[:4]),
            residual=float(residual),
            state=state,
        )


@dataclass(frozen=True)
class Barrier:
    """The wells and saddles of an arch at constant C (E = 0) in one discretization.

    Attributes:
        solver: "fe" or "mol"; elements: its cells / intervals; degree: the FE's k (MoL: 0).
        C: the centrifugal number of the hold.
        home, other: the two wells (home: continued from the rest state, Ym > 0).
        saddle: the lowest equilibrium with one unstable direction (the mountain pass);
            mirror: its reflection (same energy).
        equilibria: every equilibrium found, by name.
        weights: the separator's w on the solver's nodes (module docstring).
        separation: g^T H^{-1} g at the saddle; < 0: Pi on {phi = 0} has a strict local
            minimum at the saddle, so phi separates the wells up to the barrier.
        energy_model: the discretization's :class:`FEEnergy` or :class:`MoLEnergy` at C.
    """

    solver: str
    elements: int
    degree: int
    C: float
    home: Equilibrium
    other: Equilibrium
    saddle: Equilibrium
    mirror: Equilibrium
    equilibria: dict = field(repr=False)
    weights: np.ndarray = field(repr=False)
    energy_model: FEEnergy | MoLEnergy = field(repr=False, compare=False)
    separation: float = math.nan

    @property
    def energy(self) -> float:
        """The barrier: the saddle's Pi."""
        return self.saddle.energy

    @property
    def height(self) -> float:
        """Pi_saddle - Pi_well (both wells have the same Pi)."""
        return self.saddle.energy - self.home.energy

    def side(self, state: RodState) -> float:
        """phi: +1 in the home well's equilibrium, -1 in the other's, 0 on both saddles."""
        e = self.energy_model
        return e.inner(state, self.weights) / e.inner(self.home.state, self.weights)


# each continued equilibrium's name and its mirror image's
_LABELS = {
    "home well": ("home well", "other well"),
    "asymmetric": ("asymmetric saddle", "mirror saddle"),
    "symmetric": ("symmetric", "mirror symmetric"),
}


# the unloaded elastica's first modes, as guesses: (theta(S), N_X, N_Y) for amplitude a
_K2 = 8.986818916  # 2 x the first root of tan x = x: mode 2 (antisymmetric) of the column


def _mode_guesses(chi: float):
    """theta(S), N_X, N_Y of modes 2 (S shape) and 3 (symmetric) with 1/2 int theta^2 = chi."""
    S = np.linspace(0.0, 1.0, 4001)
    out = {}
    for name, f, P in (
        ("asymmetric", lambda s: np.cos(_K2 * (s - 0.5)) - math.cos(_K2 / 2), _K2**2),
        ("symmetric", lambda s: np.sin(4.0 * np.pi * s), 16.0 * np.pi**2),
    ):
        a = math.sqrt(2.0 * chi / np.trapezoid(f(S) ** 2, S))
        Q = P * a * math.cos(_K2 / 2) if name == "asymmetric" else 0.0
        out[name] = (lambda s, f=f, a=a: a * f(np.asarray(s)), -P, Q)
    return out


def _shape_from_theta(theta, chi: float):
    """X(S), Y(S) of an angle field, X scaled onto the chord chi..1 (a guess only)."""
    from scipy.integrate import cumulative_trapezoid

    S = np.linspace(0.0, 1.0, 4001)
    th = theta(S)
    cx = cumulative_trapezoid(np.cos(th), S, initial=0.0)
    X = chi + cx * (1.0 - chi) / cx[-1]
    Y = cumulative_trapezoid(np.sin(th), S, initial=0.0)
    return (lambda s: np.interp(s, S, X)), (lambda s: np.interp(s, S, Y))


# --------------------------------------------------------------------------------------------
# FE
# --------------------------------------------------------------------------------------------
def _fe_vector(sysm, fX, fY, fth, NX: float, NY: float) -> np.ndarray:
    """A mixed dof vector interpolating the given fields (clamps exact)."""
    from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

    from dolfinx import fem

    d = sysm.disc
    q = np.zeros(d.w.x.array.size)
    for V, idx, fs in (
        (d.V_r, d.idx_r, (fX, fY)),
        (d.V_t, d.idx_t, (fth,)),
        (d.V_N, d.idx_N, (lambda s: NX + 0.0 * s, lambda s: NY + 0.0 * s)),
    ):
        f = fem.Function(V)
        f.interpolate(lambda x, fs=fs: np.vstack([g(x[0]) for g in fs]))
        q[idx] = f.x.array
    return sysm.apply_bc(q)


def _fe_reflect(sysm, q: np.ndarray) -> np.ndarray:
    """The mirror image of a mixed vector: Y, theta and N_Y change sign."""
    from fem.spaces import subspace_map

    d = sysm.disc
    _, idx_NY = subspace_map(d.W, 2, 1)
    r = q.copy()
    for idx in (d.idx_Y, d.idx_t, idx_NY):
        r[idx] *= -1.0
    return r


def _fe_state(sysm, q: np.ndarray) -> RodState:
    sysm.disc.w.x.array[:] = q
    return sysm.disc.state(0.0, 1.0)


def _fe_continue(sysm, q0: np.ndarray, C: float) -> np.ndarray:
    """The equilibrium q0 at C = 0 continued to C along its branch (E = 0)."""
    from fem.continuation import LoadPath, trace

    q, _ = sysm.newton(q0, 0.0, 0.0)
    if C == 0.0:
        return q
    br = trace(
        sysm,
        LoadPath("C", E0=0.0),
        q,
        0.0,
        C,
        method="arclength",
        ds=0.05,
        with_stability=False,
        max_points=2000,
    )
    if abs(br.points[-1].p - C) > 1e-9 * max(1.0, abs(C)):
        raise SolverError(
            "the equilibrium branch did not reach the hold's C",
            reason=f"{br.stop_reason}; last C = {br.points[-1].p:.6g}, wanted {C:.6g}",
        )
    q, _ = sysm.newton(br.last_state, C, 0.0)
    return q


def _fe_modes(sysm, J) -> np.ndarray:
    """Eigenvalues lambda = omega^2 of an FE equilibrium on the constraint's tangent space.

    At E = 0 the static Jacobian is symmetric, [[H, A^T], [A, 0]] on the free dofs (positions
    and angle; multiplier). With Z a basis of ker A, lambda solves Z^T H Z u = lambda Z^T M Z u:
    the finite eigenvalues of ``fem.stability``'s pencil J v = lambda M v (dense here, so none
    of them is lost and no infinite one gets in; the number of negative ones is the Morse
    index).
    """
    import scipy.linalg as sla

    A = J.toarray()
    if np.abs(A - A.T).max() > 1e-9 * max(1.0, np.abs(A).max()):
        raise SolverError("the static Jacobian is not symmetric (E = 0 expected)")
    primal = np.flatnonzero(sysm.geometric)
    mult = sysm.disc.idx_N
    Z = sla.null_space(A[np.ix_(mult, primal)])
    H = Z.T @ A[np.ix_(primal, primal)] @ Z
    M = Z.T @ sysm.mass().toarray()[np.ix_(primal, primal)] @ Z
    return sla.eigh(0.5 * (H + H.T), 0.5 * (M + M.T), eigvals_only=True)


def _fe_equilibrium(sysm, energy: FEEnergy, name: str, q: np.ndarray, C: float) -> Equilibrium:
    lam = _fe_modes(sysm, sysm.jacobian(q, C, 0.0))
    residual = float(np.abs(sysm.residual(q, C, 0.0)).max())
    return Equilibrium.at(name, energy, _fe_state(sysm, q), lam, residual)


def fe_barrier(
    problem: RodProblem, C: float, elements: int = 32, degree: int = 2, system=None
) -> Barrier:
    """The FE landscape of an arch at constant C (E = 0) on the run's mesh.

    Args:
        problem: the run's dimensionless problem (support "arch").
        C: the hold's centrifugal number.
        elements: the run's mesh (uniform cells).
        degree: its P_k.
        system: a ``fem.static.StaticSystem`` of this problem and mesh to reuse.

    Raises:
        ValueError: not an arch.
        SolverError: a branch failed to reach C, or no saddle with one unstable direction.
    """
    from fem.static import StaticSystem

    if problem.support != "arch":
        raise ValueError(f"support: {problem.support!r}; the barrier is an arch's")
    sysm = system or StaticSystem(problem, elements, degree)
    energy = FEEnergy(problem, sysm.elements, sysm.pair.position_degree, C)
    chi = problem.end_shortening
    start = {"home well": sysm.rest_guess()}
    for name, (th, NX, NY) in _mode_guesses(chi).items():
        fX, fY = _shape_from_theta(th, chi)
        start[name] = _fe_vector(sysm, fX, fY, th, NX, NY)
    eq, vectors = {}, {}
    for name, q0 in start.items():
        q = _fe_continue(sysm, q0, C)
        label, mirror = _LABELS[name]
        vectors[label], vectors[mirror] = q, _fe_reflect(sysm, q)
        for n_ in (label, mirror):
            eq[n_] = _fe_equilibrium(sysm, energy, n_, vectors[n_], C)
    if eq["home well"].Ym < 0:  # (the rest guess bulges to +Y; keep "home" on that side)
        raise SolverError(
            "the rest state does not bulge to +Y", reason=f"Ym = {eq['home well'].Ym}"
        )
    weights, sep = _fe_separator(sysm, energy, eq, vectors, C)
    return _assemble("fe", sysm.elements, sysm.pair.position_degree, C, eq, weights, sep, energy)


def _fe_separator(sysm, energy: FEEnergy, eq: dict, vectors: dict, C: float):
    """The separator's weights and g^T H^{-1} g at the saddle (module docstring)."""
    from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

    import scipy.sparse.linalg as spla
    import ufl
    from dolfinx import fem

    saddle = _lowest_saddle(eq)
    Yh, Ys = eq["home well"].state.Y, saddle.state.Y
    w = Yh - energy.inner(eq["home well"].state, Ys) / energy.inner(saddle.state, Ys) * Ys
    d = sysm.disc
    wf = fem.Function(d.V_X)
    wf.x.array[d.order] = w
    u = ufl.split(ufl.TestFunction(d.W))[0]
    g = fem.assemble_vector(fem.form(wf * u[1] * d.dx)).array[: sysm.n].copy()
    g[sysm.bc_dofs] = 0.0
    z = spla.spsolve(sysm.jacobian(vectors[saddle.name], C, 0.0).tocsc(), g)
    return w, float(g @ z)


def _lowest_saddle(eq: dict) -> Equilibrium:
    cands = [e for e in eq.values() if e.unstable == 1]
    if not cands:
        raise SolverError(
            "no equilibrium with one unstable direction among those found",
            reason=", ".join(f"{e.name}: {e.unstable}" for e in eq.values()),
        )
    # a mirror pair has one energy: keep the continued member (the first), not round-off's pick
    low = min(e.energy for e in cands)
    return next(e for e in cands if e.energy <= low + 1e-9 * max(1.0, abs(low)))


def _assemble(solver, elements, degree, C, eq, weights, sep, energy) -> Barrier:
    saddle = _lowest_saddle(eq)
    names = {"asymmetric saddle": "mirror saddle", "mirror saddle": "asymmetric saddle"}
    names.update({"symmetric": "mirror symmetric", "mirror symmetric": "symmetric"})
    mirror = eq[names[saddle.name]]
    b = Barrier(
        solver=solver,
        elements=int(elements),
        degree=int(degree),
        C=float(C),
        home=eq["home well"],
        other=eq["other well"],
        saddle=saddle,
        mirror=mirror,
        equilibria=eq,
        weights=np.asarray(weights, float),
        energy_model=energy,
        separation=float(sep),
    )
    return b


# --------------------------------------------------------------------------------------------
# MoL
# --------------------------------------------------------------------------------------------
def _mol_state(mol, x: np.ndarray) -> RodState:
    """The MoL's static state (theta unknowns, P, Q) on its N + 1 nodes."""
    th = mol._full(x[: mol.n])
    h = mol.h
    c, s = np.cos(th), np.sin(th)
    ic = np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * h)])
    is_ = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * h)])
    return RodState(
        T=0.0,
        S=mol.S.copy(),
        X=1.0 - (ic[-1] - ic),
        Y=-(is_[-1] - is_),
        theta=th,
        extra={"P": float(x[mol.n]), "Q": float(x[mol.n + 1])},
    )


def _mol_continue(mol, x0: np.ndarray, C: float, steps: int = 16) -> np.ndarray:
    """Natural continuation in C from the equilibrium x0 at C = 0 (E = 0), secant predictor."""
    x = mol.solve_static(x0, loads=(0.0, 0.0))
    if C == 0.0:
        return x
    c, dc, prev = 0.0, C / steps, None
    while c < C:
        cn = min(C, c + dc)
        guess = x if prev is None else x + (x - prev[1]) * (cn - c) / (c - prev[0])
        try:
            xn = mol.solve_static(guess, loads=(cn, 0.0))
            if np.abs(xn[: mol.n] - x[: mol.n]).max() > 0.2:
                raise SolverError("continuation step jumped", reason="|d theta| > 0.2")
        except SolverError:
            dc *= 0.5
            if dc < C * 1e-6:
                raise
            continue
        prev, x, c = (c, x), xn, cn
    return x


def _mol_equilibrium(mol, hold, energy: MoLEnergy, name: str, x: np.ndarray, C: float):
    n = mol.n
    res = float(np.abs(mol.static_residual(x, loads=(C, 0.0))).max())
    A = hold._jac(0.0, np.concatenate([x[:n], np.zeros(n)]))[n:, :n]  # d theta_TT / d theta
    mu = np.linalg.eigvals(A)
    lam = np.sort((-mu).real)  # lambda = omega^2 = -mu; two zeros: the constraints' directions
    scale = np.abs(lam).max()
    finite = lam[np.abs(lam) > 1e-9 * scale]
    return Equilibrium.at(name, energy, _mol_state(mol, x), finite, res)


def mol_barrier(problem: RodProblem, C: float, elements: int = 100) -> Barrier:
    """The MoL landscape of an arch at constant C (E = 0) at N = ``elements``.

    Raises:
        ValueError: not an arch.
        SolverError: a continuation failed, or no saddle with one unstable direction.
    """
    from fem.mol import MoLSolver

    if problem.support != "arch":
        raise ValueError(f"support: {problem.support!r}; the barrier is an arch's")
    mol = MoLSolver(problem, elements=elements)
    hold = MoLSolver(hold_problem(problem, C), elements=elements)
    energy = MoLEnergy(problem, elements, C)
    n = mol.n
    Su = mol.S[1 : mol.N]
    start = {"home well": mol.arch_rest()}
    for name, (th, NX, NY) in _mode_guesses(problem.end_shortening).items():
        start[name] = np.concatenate([th(Su), [NX, NY]])
    eq = {}
    for name, x0 in start.items():
        x = _mol_continue(mol, x0, C)
        xm = np.concatenate([-x[:n], [x[n], -x[n + 1]]])
        label, mirror = _LABELS[name]
        eq[label] = _mol_equilibrium(mol, hold, energy, label, x, C)
        eq[mirror] = _mol_equilibrium(mol, hold, energy, mirror, xm, C)
    if eq["home well"].Ym < 0:
        raise SolverError(
            "the rest state does not bulge to +Y", reason=f"Ym = {eq['home well'].Ym}"
        )
    saddle = _lowest_saddle(eq)
    Yh, Ys = eq["home well"].state.Y, saddle.state.Y
    w = Yh - energy.inner(eq["home well"].state, Ys) / energy.inner(saddle.state, Ys) * Ys
    sep = _mol_separation(mol, energy, saddle, w, C)
    return _assemble("mol", elements, 0, C, eq, w, sep, energy)


def _mol_separation(mol, energy: MoLEnergy, saddle: Equilibrium, w: np.ndarray, C: float):
    """g^T H^{-1} g at the saddle, g = d phi / d theta (phi = sum qw w Y, Y by the trapezium)."""
    n, h = mol.n, mol.h
    th = saddle.state.theta
    a = energy.qw * w
    # dY_j / d theta_i = -c_i (trapezium weight of node i in [S_j, 1]): h/2 at i = j, h above
    before = np.concatenate([[0.0], np.cumsum(a)[:-1]])
    g_full = -np.cos(th) * h * (before + 0.5 * a)
    g = g_full[1 : mol.N]
    x = np.concatenate([th[1 : mol.N], [saddle.state.extra["P"], saddle.state.extra["Q"]]])
    _, J = mol._static(x, None, (C, 0.0), jac=True)
    z = np.linalg.solve(J, np.concatenate([g / h, [0.0, 0.0]]))
    return float(g @ z[:n])
