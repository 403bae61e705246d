"""The discrete rod every FE solve shares: mesh, mixed space, coefficients, clamps, SNES set-up.

:class:`RodDiscretization` holds the reference mesh S in [0, 1], the mixed space
positions x theta x N (``fem.spaces``), the named coefficients of ``forms.rod`` (C, E, Omega t*
as ``fem.Constant``; the section profiles b(S), m(S), kappa0(S) as UFL expressions of the
coordinate), the Dirichlet conditions (clamp at S = 1; the arch's inner clamp at S = 0) and the
nodal sampling of the unknown into a :class:`fem.problem.RodState`. The dynamic integrators
(``fem.integrators``), the FE solver (``fem.fe``) and the static system (``fem.static``) build
their forms on it.

PETSc options: prefix ``rod_``. Defaults (:data:`DEFAULT_PETSC_OPTIONS`) < the options dict
given (keys without the prefix, the scene's ``[solver.petsc]``) < anything already in the PETSc
options database, e.g. ``-rod_snes_monitor`` on the command line through ``petsc4py.init``.
"""

from __future__ import annotations

import time

import dolfinx_solver  # noqa: F401  (must come before dolfinx / petsc4py)
from petsc4py import PETSc

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import NonlinearProblem

from fem.problem import Physics, RodProblem, RodState, rest_guess
from fem.profile import Profile
from fem.spaces import ElementPair, interval_mesh, mixed_space, subspace_map
from forms.rod import RodCoefficients, rod_residual

OPTIONS_PREFIX = "rod_"

DEFAULT_PETSC_OPTIONS = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "bt",
    "snes_rtol": 1e-8,
    "snes_atol": 1e-13,
    "snes_stol": 1e-10,
    "snes_max_it": 25,
    "ksp_type": "preonly",
    "pc_type": "lu",
    # PETSc's own sparse LU: ~2x less time per Newton iteration than MUMPS on these small
    # banded systems (python -m runs.studies.profile_step). It does not pivot and the
    # multiplier block has zeros on the diagonal: in DOLFINx's own (natural) dof order it
    # factors every pair and start tried; RCM or ND orderings hit a zero pivot on the straight
    # start, and pc_factor_nonzeros_along_diagonal crashed PETSc (SEGV) on P3-P3-DG2. Should a
    # factorization fail, the solver switches that SNES to MUMPS (pivoting) and repeats.
    "pc_factor_mat_solver_type": "petsc",
    "pc_factor_mat_ordering_type": "natural",
}
FALLBACK_LU = "mumps"

_REASONS = {
    getattr(PETSc.SNES.ConvergedReason, k): k
    for k in dir(PETSc.SNES.ConvergedReason)
    if not k.startswith("_")
}


def reason_name(code: int) -> str:
    """The name of a PETSc SNES converged reason (e.g. ``DIVERGED_LINEAR_SOLVE``)."""
    return _REASONS.get(int(code), str(code))


def _option_value(v):
    if v is True:
        return ""
    if v is False:
        return "false"
    return str(v)


def configure_snes(snes, options: dict | None) -> None:
    """Apply defaults and ``options`` under the SNES prefix; existing database entries win."""
    opts = PETSc.Options()
    prefix = snes.getOptionsPrefix() or ""
    merged = dict(DEFAULT_PETSC_OPTIONS)
    merged.update(options or {})
    mine = []
    for k, v in merged.items():
        name = prefix + str(k).lstrip("-")
        if opts.hasName(name):
            continue
        opts[name] = _option_value(v)
        mine.append(name)
    snes.setFromOptions()
    for name in mine:
        opts.delValue(name)


def _profile_coefficient(profile: Profile, S, msh, power: int = 1):
    """A UFL coefficient for profile(S)**power; Constants for constant and linear profiles."""
    if profile.kind == "constant":
        return fem.Constant(msh, float(profile.values[0]) ** power)
    if profile.kind == "linear":
        a = fem.Constant(msh, float(profile.values[0]))
        b = fem.Constant(msh, float(profile.values[1]))
        return (a + (b - a) * S) ** power
    expr = profile.ufl(S)
    if expr is not None:
        return expr**power
    V4 = fem.functionspace(msh, ("Lagrange", 4))
    f = fem.Function(V4)
    f.interpolate(lambda x: np.asarray(profile(x[0]), dtype=float) ** power)
    return f


class Timed:
    """Wraps the SNES residual/Jacobian callbacks to accumulate assembly time."""

    def __init__(self, snes):
        self.time = 0.0
        b, (f, fargs, fkargs) = snes.getFunction()
        A, P, (j, jargs, jkargs) = snes.getJacobian()

        def timed_f(*args, **kw):
            t = time.perf_counter()
            f(*args, **kw)
            self.time += time.perf_counter() - t

        def timed_j(*args, **kw):
            t = time.perf_counter()
            j(*args, **kw)
            self.time += time.perf_counter() - t

        snes.setFunction(timed_f, b, args=fargs, kargs=fkargs)
        snes.setJacobian(timed_j, A, P, args=jargs, kargs=jkargs)


class JacobianPolicy:
    """When the lean Jacobian callback assembles (see :func:`lean_callbacks`).

    Attributes:
        reuse: assemble at the first Newton iteration of a solve only (the chord method
            within a step).
        fresh: assemble at every iteration (a retry after a failure with a reused matrix).
        max_age: if > 0, one matrix serves this many Newton iterations counted across solves
            (a modified Newton iteration over several steps; the stepper calls :meth:`stale`
            when the matrix's step changes). 0: off.
        age: iterations the current matrix has served (None: none assembled yet).
        on_assemble: called just before each assembly, with the unknown already set (a
            stepper records what the matrix is assembled at, so that a resumed run can
            rebuild it).
    """

    def __init__(self):
        self.reuse = False
        self.fresh = False
        self.max_age = 0
        self.age = None
        self.on_assemble = None

    def stale(self) -> None:
        """Assemble at the next iteration."""
        self.age = None

    def keep(self, iteration: int) -> bool:
        """Whether the callback keeps the current matrix at this Newton iteration."""
        if self.fresh:
            self.age = 1 if self.max_age else None
            return False
        if self.max_age:
            if self.age is not None and self.age < self.max_age:
                self.age += 1
                return True
            self.age = 1
            return False
        return self.reuse and iteration > 0


def lean_callbacks(prob, w, bcs) -> None:
    """Replace DOLFINx's generic SNES residual/Jacobian callbacks by lean serial ones.

    DOLFINx's residual callback lifts the Dirichlet values into the residual (apply_lifting,
    which packs the Jacobian form's coefficients at every residual evaluation). Every iterate
    here satisfies the Dirichlet conditions already (the rest state, the predictor and the
    Newton updates, whose Dirichlet rows are identity rows with zero right-hand side, keep the
    clamp's values), so the lifting term J (g - x) is zero and the residual is the assembled
    form with the Dirichlet rows set to x - g. At 16 elements this halves the callbacks' time
    (python -m runs.studies.profile_step --elements 16); results agree with the generic
    callbacks to round-off (tests/test_fe.py).
    """
    from dolfinx.fem.petsc import assemble_matrix, assemble_vector, set_bc

    F, J, A, b = prob.F, prob.J, prob.A, prob.b
    arr = w.x.array

    def residual(snes, x, b_):
        arr[:] = x.getArray(readonly=True)
        with b_.localForm() as loc:
            loc.set(0.0)
        assemble_vector(b_, F)
        set_bc(b_, bcs, x, -1.0)

    # prob.jacobian_policy.reuse: assemble at the first Newton iteration of a solve only and
    # reuse that matrix after it (an unassembled matrix keeps its PETSc state, so its LU
    # factors are reused as they are); .fresh forces assembly at every iteration. (The
    # callbacks hold the policy, not prob: the SNES holds the callbacks.)
    policy = prob.jacobian_policy = JacobianPolicy()

    def assemble_jacobian_now():
        """Assemble the Jacobian at the unknown's current value (also a resumed run's)."""
        A.zeroEntries()
        assemble_matrix(A, J, bcs=bcs, diag=1.0)
        A.assemble()

    def jacobian(snes, x, A_, P_):
        arr[:] = x.getArray(readonly=True)
        if policy.keep(snes.getIterationNumber()):
            return
        if policy.on_assemble is not None:
            policy.on_assemble()
        assemble_jacobian_now()  # (A_ is A: the SNES was given A for both)

    prob.solver.setFunction(residual, b)
    prob.solver.setJacobian(jacobian, A, A)
    prob.assemble_jacobian_now = assemble_jacobian_now


class RodDiscretization:
    """Mesh, mixed space, coefficients and boundary conditions shared by every solve."""

    def __init__(self, problem: RodProblem, elements: int, pair: ElementPair, comm=None):
        self.problem = problem
        self.pair = pair
        self.mesh = msh = interval_mesh(elements, comm)
        self.W = W = mixed_space(msh, pair)
        self.w = fem.Function(W, name="q")
        self.dx = ufl.Measure(
            "dx", domain=msh, metadata={"quadrature_degree": pair.quadrature_degree}
        )
        S = ufl.SpatialCoordinate(msh)[0]
        self.S_ufl = S
        c = lambda v=0.0: fem.Constant(msh, float(v))  # noqa: E731
        tr = problem.thickness_ratio
        self.coeffs = RodCoefficients(
            C=c(),
            E=c(),
            w=c(),
            delta=c(problem.delta),
            Upsilon=c(problem.damping_number),
            b=_profile_coefficient(tr, S, msh, 3),
            m=_profile_coefficient(tr, S, msh, 1),
            kappa0=_profile_coefficient(problem.kappa0, S, msh, 1),
        )
        self.chi = c(problem.end_shortening)

        # sub-space index maps into the mixed vector
        self.V_r, self.idx_r = subspace_map(W, 0)
        self.V_X, self.idx_X = subspace_map(W, 0, 0)
        _, self.idx_Y = subspace_map(W, 0, 1)
        self.V_t, self.idx_t = subspace_map(W, 1)
        self.V_N, self.idx_N = subspace_map(W, 2)
        xs = self.V_X.tabulate_dof_coordinates()[:, 0]
        self.order = np.argsort(xs, kind="stable")
        self.S = xs[self.order]
        if pair.theta_degree == pair.position_degree:
            xt = self.V_t.tabulate_dof_coordinates()[:, 0]
            self.order_t = np.argsort(xt, kind="stable")
        else:
            self.order_t = None
        xr = self.V_r.tabulate_dof_coordinates()[:, 0]
        self.order_r = np.argsort(xr, kind="stable")

        self.bcs, self.bcs_zero = self._boundary_conditions()
        self._nodal_expr = None

    # -- boundary conditions --
    def _boundary_conditions(self, W=None, blocks=((0, 1),)):
        """(clamps, the same with zero values) on the (position, theta) sub-spaces ``blocks``.

        Of ``W`` (default: this discretization's space; a multi-stage space has one
        (position, theta) pair per stage).
        """
        from dolfinx import mesh as dmesh

        msh, W = self.mesh, (self.W if W is None else W)
        tdim = msh.topology.dim
        clamp = dmesh.locate_entities_boundary(msh, tdim - 1, lambda x: np.isclose(x[0], 1.0))
        inner = dmesh.locate_entities_boundary(msh, tdim - 1, lambda x: np.isclose(x[0], 0.0))
        values = [1.0, 0.0, 0.0]
        sets = [(clamp, values)]
        if self.problem.support == "arch":
            sets.append((inner, [self.problem.end_shortening, 0.0, 0.0]))
        bcs, zero = [], []
        for ir, it in blocks:
            subs = [W.sub(ir).sub(0), W.sub(ir).sub(1), W.sub(it)]
            for facets, vals in sets:
                for sub, v in zip(subs, vals, strict=True):
                    dofs = fem.locate_dofs_topological(sub, tdim - 1, facets)
                    bcs.append(fem.dirichletbc(PETSc.ScalarType(v), dofs, sub))
                    zero.append(fem.dirichletbc(PETSc.ScalarType(0.0), dofs, sub))
        return bcs, zero

    def set_loads(self, T: float):
        """Set the load coefficients C, E and Omega t* to their values at dimensionless T."""
        C, E, w = self.problem.loads(T)
        self.coeffs.C.value = C
        self.coeffs.E.value = E
        self.coeffs.w.value = w

    def forms(self, physics: Physics, n_scale=None, r_t=None, r_tt=None, w=None):
        """The rod forms with unknown ``w`` (default self.w); N = N~ / n_scale if given."""
        w = self.w if w is None else w
        r, th, Nt = ufl.split(w)
        N = Nt if n_scale is None else Nt / n_scale
        tests = ufl.TestFunctions(self.W)
        return rod_residual((r, th, N), tests, self.coeffs, physics, r_t=r_t, r_tt=r_tt, dx=self.dx)

    def nonlinear_problem(self, F, w=None, bcs=None, petsc_options=None):
        """A DOLFINx NonlinearProblem for F(w) = 0 with the lean SNES callbacks.

        Args:
            F: the residual form.
            w: its unknown (default self.w).
            bcs: Dirichlet conditions (default the clamps).
            petsc_options: options without the ``rod_`` prefix.

        Returns:
            The problem, its SNES configured (defaults < ``petsc_options`` < the database).
        """
        w = self.w if w is None else w
        bcs = self.bcs if bcs is None else bcs
        J = ufl.derivative(F, w, ufl.TrialFunction(w.function_space))
        prob = NonlinearProblem(F, w, bcs=bcs, J=J, petsc_options_prefix=OPTIONS_PREFIX)
        configure_snes(prob.solver, petsc_options)
        lean_callbacks(prob, w, bcs)
        return prob

    def rest_guess(self) -> np.ndarray:
        """:func:`fem.problem.rest_guess` interpolated into the mixed dof vector.

        Returns:
            The mixed vector (r, theta, N unscaled); its clamped dofs hold the Dirichlet
            values exactly, as the lean SNES callbacks assume.
        """
        p = self.problem
        q = np.zeros(self.w.x.array.size)
        parts = (
            (self.V_r, self.idx_r, ("X", "Y")),
            (self.V_t, self.idx_t, ("theta",)),
            (self.V_N, self.idx_N, ("NX", "NY")),
        )
        for V, idx, names in parts:
            f = fem.Function(V)

            def values(x, names=names):
                g = rest_guess(p, x[0])
                return np.vstack([getattr(g, n) for n in names])

            f.interpolate(values)
            q[idx] = f.x.array
        return q

    # -- nodal sampling --
    def nodal_fields(self, w=None):
        """(N_X, N_Y, theta') averaged at the sorted position nodes, from the raw unknown w.

        Each is evaluated in every cell at the position nodes and averaged over the cells that
        share a node: a linear map of the unknown, built once (:meth:`_nodal_matrix`), so an
        output costs one sparse product.
        """
        w = self.w if w is None else w
        if self._nodal_expr is None:
            self._nodal_expr = self._nodal_matrix()
        out = self._nodal_expr @ w.x.array
        n = out.size // 3
        return out[:n], out[n : 2 * n], out[2 * n :]

    def _nodal_matrix(self):
        """The sparse matrix w -> (N_X, N_Y, theta') at the sorted nodes (stacked).

        Probed with the UFL expression itself: for each local dof of theta and N, the unit
        vectors of that dof in every third cell (cells two apart share no dof) are evaluated
        on those cells, 3 x 7 evaluations for P2-P2-DG1 whatever the mesh.
        """
        from scipy.sparse import coo_matrix

        w = fem.Function(self.W)
        _, th, Nt = ufl.split(w)
        expr = fem.Expression(
            ufl.as_vector([Nt[0], Nt[1], th.dx(0)]), self.V_X.element.interpolation_points
        )
        ncells = self.mesh.topology.index_map(self.mesh.topology.dim).size_local
        node_of = self.V_X.dofmap.list  # (cells, nodes per cell), unsorted node numbers
        n_nodes = self.V_X.dofmap.index_map.size_local
        counts = np.zeros(n_nodes)
        np.add.at(counts, node_of.ravel(), 1.0)
        rank = np.empty(n_nodes, dtype=np.int64)
        rank[self.order] = np.arange(n_nodes)  # unsorted node -> sorted position
        subs = [self.W.sub(1)] + [self.W.sub(2).sub(k) for k in range(2)]
        rows, cols, vals = [], [], []
        for sub in subs:
            dofs = sub.dofmap.list  # (cells, local dofs) into the mixed vector
            for color in range(3):
                cells = np.arange(color, ncells, 3, dtype=np.int32)
                if cells.size == 0:
                    continue
                for loc in range(dofs.shape[1]):
                    w.x.array[:] = 0.0
                    w.x.array[dofs[cells, loc]] = 1.0
                    v = expr.eval(self.mesh, cells)  # (cells, nodes per cell, 3)
                    for f in range(3):
                        val = v[:, :, f]
                        nz = np.nonzero(val)
                        node = node_of[cells][nz]
                        rows.append(f * n_nodes + rank[node])
                        cols.append(dofs[cells, loc][nz[0]])
                        vals.append(val[nz] / counts[node])
        M = coo_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(3 * n_nodes, self.w.x.array.size),
        )
        return M.tocsr()

    def state(self, T: float, n_scale: float = 1.0, extra: dict | None = None) -> RodState:
        """The current unknown as a RodState at time T, with N = N~ / n_scale."""
        a = self.w.x.array
        X = a[self.idx_X][self.order]
        Y = a[self.idx_Y][self.order]
        if self.order_t is not None:
            theta = a[self.idx_t][self.order_t]
        else:
            theta = self._theta_at_nodes()
        NX, NY, kappa = self.nodal_fields()
        return RodState(
            T=float(T),
            S=self.S.copy(),
            X=X.copy(),
            Y=Y.copy(),
            theta=theta.copy(),
            NX=NX / n_scale,
            NY=NY / n_scale,
            kappa=kappa,
            extra=extra or {},
        )

    def _theta_at_nodes(self):
        th = fem.Function(self.V_X)
        th.interpolate(self.w.sub(1))
        return th.x.array[self.order]
