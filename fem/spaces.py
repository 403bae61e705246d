"""Meshes and mixed spaces for the rod: positions r = (X, Y), tangent angle theta, force N.

The mesh is the reference configuration S in [0, 1] (S = 0 the inner end, S = 1 the clamp); its
geometry never moves, the deformation lives in the unknown r. The mixed space is
``positions x theta x N`` from an :class:`ElementPair`. The recommended pair (chosen on the
evidence of ``runs/studies/element_pairs.py``) is P_k - P_k - DG_{k-1}: continuous positions and
angle of degree k and a discontinuous multiplier one degree lower, so that N spans exactly the
derivatives r' of the position space (the constraint X' = cos theta is then imposed cell by cell,
and the saddle point is stable for the cantilever and the arch alike).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ElementPair:
    """Element families and degrees of (positions, theta, N)."""

    position_degree: int = 2
    theta_degree: int = 2
    n_family: str = "DG"
    n_degree: int = 1

    @property
    def name(self) -> str:
        """The pair's name, e.g. 'P2-P2-DG1' (the form :meth:`parse` reads)."""
        nf = "DG" if self.n_family == "DG" else "P"
        return f"P{self.position_degree}-P{self.theta_degree}-{nf}{self.n_degree}"

    @staticmethod
    def parse(name: str) -> ElementPair:
        """'P2-P2-DG1' -> ElementPair(2, 2, 'DG', 1)."""
        p, t, n = name.upper().split("-")
        fam = "DG" if n.startswith("DG") else "P"
        return ElementPair(int(p[1:]), int(t[1:]), fam, int(n[len(fam) :]))

    @property
    def quadrature_degree(self) -> int:
        """Enough for the mass terms exactly and the sin/cos terms to well beyond the error."""
        k = max(self.position_degree, self.theta_degree)
        return 3 * k + 1


def recommended_pair(degree: int = 2) -> ElementPair:
    """P_k - P_k - DG_{k-1}."""
    if degree < 1:
        raise ValueError(f"degree: {degree!r} is out of range; allowed >= 1")
    return ElementPair(degree, degree, "DG", degree - 1)


def interval_mesh(elements: int, comm=None):
    """The reference configuration S in [0, 1] with ``elements`` uniform cells."""
    from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)
    from mpi4py import MPI

    from dolfinx import mesh

    return mesh.create_interval(comm or MPI.COMM_SELF, int(elements), [0.0, 1.0])


def mixed_space(msh, pair: ElementPair):
    """The mixed space positions (vector) x theta x N (vector)."""
    from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)

    import basix.ufl
    from dolfinx import fem

    cell = msh.basix_cell()
    P = basix.ufl.element("Lagrange", cell, pair.position_degree, shape=(2,))
    T = basix.ufl.element("Lagrange", cell, pair.theta_degree)
    if pair.n_family == "DG":
        N = basix.ufl.element("DG", cell, pair.n_degree, shape=(2,))
    else:
        N = basix.ufl.element("Lagrange", cell, pair.n_degree, shape=(2,))
    return fem.functionspace(msh, basix.ufl.mixed_element([P, T, N]))


def subspace_map(W, i: int, j: int | None = None):
    """(collapsed subspace, indices into the mixed vector) of sub-space i (component j)."""
    sub = W.sub(i) if j is None else W.sub(i).sub(j)
    V, dofs = sub.collapse()
    return V, np.asarray(dofs, dtype=np.int32).ravel()
