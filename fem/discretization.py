"""The discrete rod every FE solve shares: mesh, mixed space, coefficients, clamps, SNES set-up.

:class:`RodDiscretization` holds the reference mesh S in [0, 1], the mixed space
positions x theta x N (``fem.spaces``), the named coefficients of ``forms.rod`` (C, E, Omega t*
as ``fem.Constant``; the section profiles b(S), m(S), kappa0(S) as UFL expressions of the
coordinate), the Dirichlet conditions (clamp at S = 1; the arch's inner clamp at S = 0) and the
nodal sampling of the unknown into a :class:`fem.problem.RodState`. The time steppers
(``fem.steppers``), the FE solver (``fem.fe``) and the static system (``fem.static``) build
their forms on it; their SNES are set up by ``fem.newton``.
"""

from __future__ import annotations

from collections.abc import Sequence

from fem.petsc_init import PETSc

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import NonlinearProblem

from fem.constants import ScalarConstants
from fem.newton import OPTIONS_PREFIX, configure_snes, lean_callbacks
from fem.problem import RodProblem, RodState, rest_guess
from fem.profile import Profile
from fem.spaces import ElementPair, interval_mesh, mixed_space, subspace_map
from forms.physics import Physics
from forms.rod import RodCoefficients, rod_residual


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


class RodDiscretization:
    """Mesh, mixed space, coefficients and boundary conditions shared by every solve.

    Args:
        problem: the dimensionless problem.
        elements: uniform cells on S in [0, 1].
        pair: the element pair.
        comm: the MPI communicator (default: serial).
        lean_callbacks: the SNES problems get :func:`fem.newton.lean_callbacks`.
    """

    def __init__(
        self,
        problem: RodProblem,
        elements: int,
        pair: ElementPair,
        comm=None,
        lean_callbacks: bool = True,
    ):
        self.problem = problem
        self.pair = pair
        self.use_lean_callbacks = lean_callbacks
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
        self._loads = ScalarConstants(self.coeffs.C, self.coeffs.E, self.coeffs.w)

        # sub-space index maps into the mixed vector
        self.V_r, self.idx_r = subspace_map(W, 0)
        self.V_X, self.idx_X = subspace_map(W, 0, 0)
        _, self.idx_Y = subspace_map(W, 0, 1)
        self.V_t, self.idx_t = subspace_map(W, 1)
        self.V_N, self.idx_N = subspace_map(W, 2)
        xs = self.V_X.tabulate_dof_coordinates()[:, 0]
        self.order = np.argsort(xs, kind="stable")
        self.S = xs[self.order]
        self.order_t: np.ndarray | None = None  # (theta on other nodes: interpolated)
        if pair.theta_degree == pair.position_degree:
            xt = self.V_t.tabulate_dof_coordinates()[:, 0]
            self.order_t = np.argsort(xt, kind="stable")
        xr = self.V_r.tabulate_dof_coordinates()[:, 0]
        self.order_r = np.argsort(xr, kind="stable")

        self.bcs, self.bcs_zero = self._boundary_conditions()
        self._nodal_expr: SparseRows | None = None
        # (the sorted nodes' entries of the mixed vector, one fancy index per field and output)
        self._sorted_X, self._sorted_Y = self.idx_X[self.order], self.idx_Y[self.order]
        self._sorted_t = None if self.order_t is None else self.idx_t[self.order_t]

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

    def rebind(self, problem: RodProblem) -> None:
        """Discretize ``problem`` from now on with these forms, matrices and JIT modules.

        For problems with the same :meth:`fem.problem.RodProblem.forms_key` (another loading
        program, delta or Upsilon, which are read at every step or are ``fem.Constant``
        values): a sweep's points build their forms once per process
        (``runs.run.solver.SolverPool``). A solver's next run starts from rest as any run does.

        Raises:
            ValueError: the problem needs other forms (another section, support or physics).
        """
        key = problem.forms_key()
        if key is None or key != self.problem.forms_key():
            raise ValueError("rebind: the problem needs other forms than this discretization's")
        self.problem = problem
        self.coeffs.delta.value = problem.delta
        self.coeffs.Upsilon.value = problem.damping_number

    def set_loads(self, T: float):
        """Set the load coefficients C, E and Omega t* to their values at dimensionless T."""
        self._loads.set(*self.problem.loads(T))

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
        if self.use_lean_callbacks:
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
        return SparseRows(
            np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), 3 * n_nodes
        )

    def state(self, T: float, n_scale: float = 1.0, extra: dict | None = None) -> RodState:
        """The current unknown as a RodState at time T, with N = N~ / n_scale."""
        a = self.w.x.array
        theta = a[self._sorted_t] if self._sorted_t is not None else self._theta_at_nodes()
        NX, NY, kappa = self.nodal_fields()
        return RodState(
            T=float(T),
            S=self.S.copy(),
            X=a[self._sorted_X],  # (fancy indexing copies)
            Y=a[self._sorted_Y],
            theta=theta,
            NX=NX / n_scale,
            NY=NY / n_scale,
            kappa=kappa,
            extra=extra or {},
        )

    def states(
        self, times: Sequence[float], rows: np.ndarray, n_scale: float, velocities: np.ndarray
    ) -> list[RodState]:
        """RodStates of several unknowns at once: row i of ``rows`` at ``times[i]``.

        The values :meth:`state` gives for each row held in ``w`` (bit for bit: the same fancy
        indices, and one sparse product whose sums run in the same order), with ``extra`` the
        velocity at the sorted position nodes as :meth:`fem.steppers.base.Stepper.state_with`
        gives it. A run's outputs within one step then cost one product, not one each.
        Only where theta has its own nodes (:meth:`batch_states`).
        """
        assert self._sorted_t is not None, "batched states need theta on the position nodes"
        if self._nodal_expr is None:
            self._nodal_expr = self._nodal_matrix()
        X, Y, theta = rows[:, self._sorted_X], rows[:, self._sorted_Y], rows[:, self._sorted_t]
        nodal = self._nodal_expr.times_rows(rows)
        n = nodal.shape[1] // 3
        NX, NY, kappa = nodal[:, :n] / n_scale, nodal[:, n : 2 * n] / n_scale, nodal[:, 2 * n :]
        v = velocities.reshape(len(times), -1, 2)[:, self.order_r]
        return [
            RodState(
                T=float(T),
                S=self.S.copy(),
                X=X[i],
                Y=Y[i],
                theta=theta[i],
                NX=NX[i],
                NY=NY[i],
                kappa=kappa[i],
                extra={"velocity_X": v[i, :, 0].copy(), "velocity_Y": v[i, :, 1].copy()},
            )
            for i, T in enumerate(times)
        ]

    @property
    def batch_states(self) -> bool:
        """Whether :meth:`states` applies (theta on the position nodes)."""
        return self._sorted_t is not None

    def _theta_at_nodes(self):
        th = fem.Function(self.V_X)
        th.interpolate(self.w.sub(1))
        return th.x.array[self.order]


class SparseRows:
    """A sparse matrix as (row, column, value) triples: ``M @ x`` sums value * x[column] by row.

    (numpy's ``bincount`` does the sums: scipy.sparse is not imported for one product per
    output.)
    """

    def __init__(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n_rows: int):
        self.rows, self.cols, self.vals, self.n_rows = rows, cols, vals, n_rows

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return np.bincount(self.rows, weights=self.vals * x[self.cols], minlength=self.n_rows)

    def times_rows(self, xs: np.ndarray) -> np.ndarray:
        """``M @ x`` for every row x of ``xs``, as rows, in one bincount.

        Each row's sums run in the order of :meth:`__matmul__`: each result is that product's,
        bit for bit.
        """
        m = xs.shape[0]
        bins = (self.rows[None, :] + self.n_rows * np.arange(m)[:, None]).ravel()
        weights = (self.vals[None, :] * xs[:, self.cols]).ravel()
        return np.bincount(bins, weights=weights, minlength=m * self.n_rows).reshape(m, self.n_rows)
