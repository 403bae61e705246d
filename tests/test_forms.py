"""The UFL forms against the S.M.'s strong equations, written here independently.

A manufactured state (any smooth X, Y, theta, N, r_t, r_tt and section b, m, kappa0, none of them
a solution) is put into ``forms.rod`` and into the strong equations of the S.M. (eq.
"elasticasystem", generalised to b(S), m(S)); after integration by parts the weak residual must be
minus the strong residual tested with the same functions, plus the boundary terms [N.u] and
[b (theta' - kappa0) psi]. A sign error in any force term makes the two differ. Each load term
is also checked on its own, by zeroing the other coefficients (Constants: no recompilation).
The energies beside the terms are checked against them: each term is its energy's derivative.
"""

from fem.petsc_init import PETSc  # noqa: F401  (starts PETSc before dolfinx imports it)
from mpi4py import MPI

import numpy as np
import pytest
import ufl
from dolfinx import fem

import forms.rod as rod
from fem.spaces import interval_mesh
from forms.physics import Physics
from forms.rod import RodCoefficients, rod_residual

VALUES = dict(C=3.7, E=-1.3, w=0.8, delta=0.25, Upsilon=0.45)


@pytest.fixture(scope="module")
def setup():
    msh = interval_mesh(6)
    x = ufl.SpatialCoordinate(msh)[0]
    const = {k: fem.Constant(msh, v) for k, v in VALUES.items()}
    # scales that let a test switch parts of the state off without recompiling
    sc = {k: fem.Constant(msh, 1.0) for k in ("rt", "rtt", "N")}
    X = x + 0.1 * ufl.sin(2 * x) - 0.3
    Y = 0.2 * x**2 - 0.05 * ufl.cos(3 * x)
    theta = 0.5 * ufl.sin(1.5 * x) + 0.2
    N = sc["N"] * ufl.as_vector([ufl.cos(x) - 2.0, x**3 + 0.5])
    r = ufl.as_vector([X, Y])
    r_t = sc["rt"] * ufl.as_vector([0.3 * ufl.cos(x), -0.2 * x**2 + 0.1])
    r_tt = sc["rtt"] * ufl.as_vector([x**2 - 0.4, ufl.sin(3 * x)])
    b = 1.0 + 0.5 * x + 0.2 * x**2
    m = 0.7 + 0.3 * x
    kappa0 = 0.4 - 0.3 * x
    V2 = fem.functionspace(msh, ("Lagrange", 3, (2,)))
    V1 = fem.functionspace(msh, ("Lagrange", 3))
    u, psi, mu = ufl.TestFunction(V2), ufl.TestFunction(V1), ufl.TestFunction(V2)
    dx = ufl.Measure("dx", domain=msh, metadata={"quadrature_degree": 14})
    coeffs = RodCoefficients(
        C=const["C"],
        E=const["E"],
        w=const["w"],
        delta=const["delta"],
        Upsilon=const["Upsilon"],
        b=b,
        m=m,
        kappa0=kappa0,
    )
    weak = rod_residual((r, theta, N), (u, psi, mu), coeffs, Physics(), r_t=r_t, r_tt=r_tt, dx=dx)

    # --- the strong form, typed from the S.M. ---
    C, E, w, d, Ups = (const[k] for k in ("C", "E", "w", "delta", "Upsilon"))
    Xt, Yt = r_t[0], r_t[1]
    RX = N[0].dx(0) + m * (C * (1 - d + d * X) + d * E * Y + 2 * w * Yt) - m * r_tt[0] - Ups * Xt
    RY = N[1].dx(0) + m * (d * C * Y - E * (1 - d + d * X) - 2 * w * Xt) - m * r_tt[1] - Ups * Yt
    RM = (b * (theta.dx(0) - kappa0)).dx(0) - N[0] * ufl.sin(theta) + N[1] * ufl.cos(theta)
    strong_force = -(RX * u[0] + RY * u[1]) * dx
    strong_moment = -RM * psi * dx
    constraint = ((X.dx(0) - ufl.cos(theta)) * mu[0] + (Y.dx(0) - ufl.sin(theta)) * mu[1]) * dx

    def vec(form):
        f = fem.form(form)
        return lambda: fem.assemble_vector(f).array.copy()

    # boundary values [N.u]_0^1 and [b (theta' - kappa0) psi]_0^1 at the end dofs
    def at(expr, s):
        """expr at the end S = s (reference point 0 of the first / 1 of the last cell)."""
        e = fem.Expression(expr, np.array([[0.0]]) if s == 0.0 else np.array([[1.0]]))
        cell = 0 if s == 0.0 else msh.topology.index_map(1).size_local - 1
        return lambda: e.eval(msh, np.array([cell], dtype=np.int32)).ravel()

    def end_dofs(V):
        xs = V.tabulate_dof_coordinates()[:, 0]
        return int(np.argmin(np.abs(xs - 0.0))), int(np.argmin(np.abs(xs - 1.0)))

    return dict(
        const=const,
        sc=sc,
        V2=V2,
        V1=V1,
        weak_force=vec(weak.force),
        weak_moment=vec(weak.moment),
        weak_constraint=vec(weak.constraint),
        strong_force=vec(strong_force),
        strong_moment=vec(strong_moment),
        strong_constraint=vec(constraint),
        N0=at(N, 0.0),
        N1=at(N, 1.0),
        M0=at(b * (theta.dx(0) - kappa0), 0.0),
        M1=at(b * (theta.dx(0) - kappa0), 1.0),
        ends2=end_dofs(V2),
        ends1=end_dofs(V1),
        weak=weak,
    )


def _reset(s):
    for k, v in VALUES.items():
        s["const"][k].value = v
    for c in s["sc"].values():
        c.value = 1.0


def _force_parts(s):
    """(weak, -strong + boundary terms) of the force block, both blocked (x, y per node)."""
    wk = s["weak_force"]().reshape(-1, 2)
    st = s["strong_force"]().reshape(-1, 2)
    i0, i1 = s["ends2"]
    st[i0] -= s["N0"]()  # [N.u]_0^1 = N(1).u(1) - N(0).u(0)
    st[i1] += s["N1"]()
    return wk, st


def test_force_balance_matches_strong_form(setup):
    _reset(setup)
    wk, st = _force_parts(setup)
    assert np.max(np.abs(wk)) > 0.1  # not trivially zero
    np.testing.assert_allclose(wk, st, atol=1e-11)


@pytest.mark.parametrize(
    "term", ["centrifugal", "euler", "coriolis", "damping", "inertia", "contact_force"]
)
def test_each_force_term_alone(setup, term):
    """Only one effect nonzero at a time: catches a sign error in that term alone."""
    s = setup
    _reset(s)
    keep = {"centrifugal": "C", "euler": "E", "coriolis": "w", "damping": "Upsilon"}
    for k in ("C", "E", "w", "Upsilon"):
        if keep.get(term) != k:
            s["const"][k].value = 0.0
    s["sc"]["rt"].value = 1.0 if term in ("coriolis", "damping") else 0.0
    s["sc"]["rtt"].value = 1.0 if term == "inertia" else 0.0
    s["sc"]["N"].value = 1.0 if term == "contact_force" else 0.0
    wk, st = _force_parts(s)
    assert np.max(np.abs(wk)) > 1e-3  # the term is really there
    np.testing.assert_allclose(wk, st, atol=1e-11)
    # and flipping the sign of that term's coefficient changes the residual
    if term in keep:
        s["const"][keep[term]].value *= -1.0
        wk2, _ = _force_parts(s)
        assert np.max(np.abs(wk2 - st)) > 1e-3


def test_moment_balance_matches_strong_form(setup):
    s = setup
    _reset(s)
    wk = s["weak_moment"]()
    st = s["strong_moment"]()
    i0, i1 = s["ends1"]
    st[i0] -= s["M0"]()[0]
    st[i1] += s["M1"]()[0]
    assert np.max(np.abs(wk)) > 0.1
    np.testing.assert_allclose(wk, st, atol=1e-11)


def test_constraint(setup):
    s = setup
    np.testing.assert_allclose(s["weak_constraint"](), s["strong_constraint"](), atol=1e-13)


def test_switched_off_terms_are_absent():
    msh = interval_mesh(2, MPI.COMM_SELF)
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    Vs = fem.functionspace(msh, ("Lagrange", 2))
    r, u = fem.Function(V), ufl.TestFunction(V)
    th, psi = fem.Function(Vs), ufl.TestFunction(Vs)
    N = fem.Function(V)
    c = {k: fem.Constant(msh, 1.0) for k in VALUES}
    co = RodCoefficients(**c)
    q, tests = (r, th, N), (u, psi, u)
    full = rod_residual(q, tests, co, Physics(), r_t=r, r_tt=r)
    assert set(full.terms) == {
        "inertia",
        "damping",
        "coriolis",
        "centrifugal",
        "euler",
        "contact_force",
        "bending",
        "contact_moment",
        "inextensibility",
    }
    assert c["w"] in full.force.constants() and c["C"] in full.force.constants()
    off = rod_residual(
        q, tests, co, Physics(coriolis=False, euler=False, damping=False), r_t=r, r_tt=r
    )
    assert "coriolis" not in off.terms and "euler" not in off.terms
    consts = off.force.constants()
    assert c["w"] not in consts and c["E"] not in consts and c["Upsilon"] not in consts
    static = rod_residual(q, tests, co, Physics(inertia=False))
    assert {"inertia", "damping", "coriolis"}.isdisjoint(static.terms)
    with pytest.raises(ValueError):
        rod_residual(q, tests, co, Physics(inertia=True))  # needs r_t, r_tt


def test_module_exports():
    for name in rod.__all__:
        assert hasattr(rod, name)


def test_each_energy_is_the_integral_of_its_residual_term():
    """dV/dr [u] = centrifugal, dU/dtheta [psi] = bending, dK/dv [u] = inertia at r_tt = v; the
    powers are the load terms at u = -v; the Coriolis power vanishes; H = K + U + V."""
    msh = interval_mesh(5, MPI.COMM_SELF)
    V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
    Vs = fem.functionspace(msh, ("Lagrange", 2))
    r, v, th = fem.Function(V), fem.Function(V), fem.Function(Vs)
    r.interpolate(lambda x: np.vstack([x[0] + 0.1 * np.sin(2 * x[0]), 0.3 * x[0] ** 2]))
    v.interpolate(lambda x: np.vstack([np.cos(x[0]), 0.5 - x[0]]))
    th.interpolate(lambda x: 0.4 * np.sin(3 * x[0]))
    u, psi = ufl.TestFunction(V), ufl.TestFunction(Vs)
    S = ufl.SpatialCoordinate(msh)[0]
    m, b, k0 = 0.7 + 0.3 * S, 1.0 + 0.5 * S, 0.4 - 0.3 * S
    C, E, w, d = (fem.Constant(msh, x) for x in (3.7, -1.3, 0.8, 0.25))

    def vec(form):
        return fem.assemble_vector(fem.form(form)).array

    def num(form):
        return fem.assemble_scalar(fem.form(form))

    pairs = [
        (
            ufl.derivative(rod.centrifugal_potential(m, C, d, r), r, u),
            rod.centrifugal(m, C, d, r, u),
        ),
        (ufl.derivative(rod.bending_energy(b, th, k0), th, psi), rod.bending(b, th, k0, psi)),
        (ufl.derivative(rod.kinetic_energy(m, v), v, u), rod.inertia(m, v, u)),
    ]
    for energy_form, term in pairs:
        got, want = vec(energy_form), vec(term)
        assert np.max(np.abs(want)) > 0.1
        np.testing.assert_allclose(got, want, atol=1e-13)
    assert num(rod.centrifugal_power(m, C, d, r, v)) == pytest.approx(
        -num(rod.centrifugal(m, C, d, r, v))
    )
    assert num(rod.euler_power(m, E, d, r, v)) == pytest.approx(-num(rod.euler(m, E, d, r, v)))
    assert abs(num(rod.coriolis_power(m, w, v))) < 1e-14
    Ups = fem.Constant(msh, 0.45)
    assert num(rod.dissipation(Ups, v)) == pytest.approx(0.45 * num(ufl.inner(v, v) * ufl.dx))
    co = RodCoefficients(C=C, E=E, w=w, delta=d, Upsilon=Ups, b=b, m=m, kappa0=k0)
    H = num(rod.rotating_frame_energy(co, r, th, v))
    parts = (
        rod.kinetic_energy(m, v),
        rod.bending_energy(b, th, k0),
        rod.centrifugal_potential(m, C, d, r),
    )
    assert H == pytest.approx(sum(num(f) for f in parts), rel=1e-14)
