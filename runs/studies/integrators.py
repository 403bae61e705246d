"""The study that chose gyrorod's time integrator for the arch's snap-through and arrest.

    python -m runs.studies.integrators [--out results/integrators] [--only A,B,...] [--quick]

The semi-discrete rod is an index-3 DAE (positions with inertia, the angle held by a
quasi-static moment balance, the contact force N the multiplier of inextensibility). After an
arch snaps, the arrest excites the rod's bending modes up to ~2 kHz (a resolved run's N has 45 %
of its power above 500 Hz and 19 % above 1 kHz, the same at 32 and 64 elements: physics of the
model, not of the mesh). Candidates, each on the same mesh, forms and SNES:

``one-leg``
    generalized-alpha, Chung-Hulbert's one-leg form: force and moment balance at the
    alpha_f-weighted state, the constraint at t_{n+1}
    (``fem.steppers.generalized_alpha.GeneralizedAlpha``).
``endpoint``
    generalized-alpha with every equation at t_{n+1} (Arnold-Bruls; gyrorod 0.1's,
    ``fem.steppers.endpoint.GeneralizedAlphaEndpoint``, registered as study-only).
``ggl``
    the endpoint placement stabilized to index 2 (Gear-Gupta-Leimkuhler, in the
    Arnold-Brüls-Cardona line): the velocity constraint v' = n(theta) omega at t_{n+1} as well,
    with a position correction (D, D_theta) = M0^-1 G^T nu (L2 metric) keeping r and theta on
    the position constraint; twice the unknowns. Defined here (:class:`GGLEndpoint`), a study.
``one-leg-dg``
    the one-leg form with the contact moment by the discrete gradient about the midpoint
    (exactly energy-consistent at rho_inf = 1); defined here (:class:`OneLegDiscreteGradient`,
    given to the solver as an integrator of the study's own, :data:`ONE_LEG_DG`).

Tables (each from runs stored as JSON in ``--out``, so a rerun only computes what is missing):

A. the shipped arch (32 elements) through the snap and a 1 s hold at 0.5 ms, every rho_inf:
   completes? halvings, Newton iterations per step, wall; N after the arrest against a
   resolved run (1/16 ms): its power near the step's Nyquist frequency and its spread.
B. temporal orders of r (Ym), theta and N on a smooth arch run (no snap, 16 elements).
C. the snap-through issue's specimen (chi = 0.05, alpha = 50): the outcome, the mean Ym over
   the last 0.2 s and when the run parts from a resolved one (64 elements, 1/32 ms), fixed
   steps and adaptive ones.
D. the undamped free vibration at rho_inf = 1: energy drift per halving of the step.
E. what the arrest excites: the spectra of N and Ym of resolved runs at 32 and 64 elements.
F. the adaptive controller, error per unit time (the old norm) against per step.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fem.petsc_init import PETSc

import basix.ufl
import numpy as np
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from dolfinx.fem.petsc import NonlinearProblem

from fem.fe import FESolver
from fem.newton import configure_snes, lean_callbacks
from fem.problem import SolverError
from fem.spaces import subspace_map
from fem.steppers.control import ErrorNorm
from fem.steppers.endpoint import FEHistory
from fem.steppers.generalized_alpha import GeneralizedAlpha
from fem.steppers.registry import Integrator
from fem.steppers.scheme import EndpointScheme, Scheme
from forms.physics import Physics
from forms.rod import inextensibility, rod_residual
from postprocess.metrics import fitted_order, snap_outcome
from runs.scene import SCENES_DIR, load_scene

ARCH = SCENES_DIR / "arch.toml"
SNAP = ["loading.hold_time=0.3", "loading.final_hold=1.0", "loading.alpha=20"]
SMOOTH = ["loading.alpha=10", "loading.hold_time=0.3", "loading.final_hold=0.3"]
SPECIMEN = [
    "geometry.thickness=0.00193",
    "geometry.length=0.0937",
    "geometry.radius=0.608",
    "support.end_shortening=0.05",
    "loading.alpha=50",
    "loading.hold_time=2.0",
    "loading.final_hold=0.5",
]
RHOS = (0.0, 0.5, 0.8, 0.9, 1.0)
WINDOW = (1.75, 2.2)  # s: the ringing after the arrest (shipped arch, alpha = 20)


# --- the two study-only schemes -----------------------------------------------------------


class OneLegDiscreteGradient(GeneralizedAlpha):
    """The one-leg form with a discrete-gradient contact moment.

    The contact moment is -N . n_d(theta_n, theta_{n+1}), n_d the discrete gradient of
    t(theta) = (cos, sin) about the midpoint: energy-consistent at rho_inf = 1, but its moment
    balance mixes t_{n+1-alpha_f} (bending) and t_{n+1/2} (contact): first order at
    rho_inf < 1 (table B).
    """

    def _build(self, F):
        d = self.disc
        r, th, Nt = ufl.split(d.w)
        tests = ufl.TestFunctions(d.W)
        half = 0.5 * (th - self.theta_n)
        small = ufl.lt(abs(half), 1e-3)
        sinc = ufl.conditional(small, 1 - half**2 / 6 + half**4 / 120, ufl.sin(half) / half)
        mid = 0.5 * (th + self.theta_n)
        n_d = sinc * ufl.as_vector([-ufl.sin(mid), ufl.cos(mid)])
        moment = self.forms.terms["bending"] - ufl.inner(Nt / self.s, n_d) * tests[1] * d.dx
        super()._build(
            self.s * (self.forms.force + moment) + inextensibility(r, th, tests[2], d.dx)
        )


ONE_LEG_DG = Integrator(
    "one-leg-dg",
    2,
    False,
    "one-leg-dg-study",
    False,
    lambda disc, physics, rho, opts, newton: OneLegDiscreteGradient(
        disc, physics, Scheme(rho), opts, newton
    ),
)
"""The discrete-gradient variant as an integrator of the study's own (not in the registry)."""


class GGLEndpoint:
    """Stabilized index-2 generalized-alpha, every equation at t_{n+1} (a study, not a stepper).

    Unknowns (r, theta, N~, D, D_theta, nu) in P2^2 x P2 x DG1^2 x P2^2 x P2 x DG1^2. The Newmark
    histories act on the uncorrected positions r - D, theta - D_theta; the force and moment
    balance and both constraints (r' = t(theta), v' = n(theta) omega) hold at t_{n+1}; the
    correction is (D, D_theta) = M0^-1 G^T nu with the L2 metric M0. Fixed steps, halving on a
    failed solve; the same SNES defaults and lean callbacks as the library.
    """

    def __init__(self, problem, elements, time_step, rho_inf):
        self.problem, self.h = problem, time_step
        self.scheme = sc = EndpointScheme(rho_inf)
        self.fe = FESolver(problem, elements=elements, time_step=time_step, rho_inf=rho_inf)
        d = self.d = self.fe.disc
        cell = d.mesh.basix_cell()
        P = basix.ufl.element("Lagrange", cell, 2, shape=(2,))
        T = basix.ufl.element("Lagrange", cell, 2)
        Ne = basix.ufl.element("DG", cell, 1, shape=(2,))
        W = fem.functionspace(d.mesh, basix.ufl.mixed_element([P, T, Ne, P, T, Ne]))
        self.q = fem.Function(W)
        self.V_r, self.idx_r = subspace_map(W, 0)
        self.V_t, self.idx_t = subspace_map(W, 1)
        self.V_N, self.idx_N = subspace_map(W, 2)
        self.idx_D = [subspace_map(W, i)[1] for i in (3, 4, 5)]
        self.hr, self.ht = FEHistory(sc, self.V_r), FEHistory(sc, self.V_t)
        self.s, self.sv = fem.Constant(d.mesh, 1.0), fem.Constant(d.mesh, 1.0)
        r, th, Nt, D, Dt, nu = ufl.split(self.q)
        u, psi, mu, ut, pt, eta = ufl.TestFunctions(W)
        v = self.hr.velocity(r - D)
        om = self.ht.velocity(th - Dt)
        forms = rod_residual(
            (r, th, Nt / self.s),
            (u, psi, mu),
            d.coeffs,
            Physics.of(problem),
            r_t=v,
            r_tt=self.hr.acceleration(r - D),
            dx=d.dx,
        )
        n = ufl.as_vector([-ufl.sin(th), ufl.cos(th)])
        vel = ufl.inner(v.dx(0) - n * om, eta) * d.dx
        proj = (
            ufl.inner(D, ut)
            + Dt * pt
            - ufl.inner(nu, ut.dx(0))
            - (nu[0] * ufl.sin(th) - nu[1] * ufl.cos(th)) * pt
        ) * d.dx
        F = self.s * (forms.force + forms.moment) + forms.constraint + self.sv * vel + proj
        bcs = self._clamps(W)
        J = ufl.derivative(F, self.q, ufl.TrialFunction(W))
        self.prob = NonlinearProblem(F, self.q, bcs=bcs, J=J, petsc_options_prefix="ggl_")
        configure_snes(self.prob.solver, None)
        lean_callbacks(self.prob, self.q, bcs)
        xs = self.V_r.tabulate_dof_coordinates()[:, 0]
        self._mid = int(np.argmin(np.abs(xs - 0.5)))
        self._clamp = int(np.argmax(self.V_N.tabulate_dof_coordinates()[:, 0]))
        self.xt = self.V_t.tabulate_dof_coordinates()[:, 0]
        self.newton = 0
        self.halvings = 0

    def _clamps(self, W):
        """The clamps of (r, theta) and zero corrections (D, D_theta) there."""
        msh, problem = self.d.mesh, self.problem
        clamp = dmesh.locate_entities_boundary(msh, 0, lambda x: np.isclose(x[0], 1.0))
        inner = dmesh.locate_entities_boundary(msh, 0, lambda x: np.isclose(x[0], 0.0))
        sets = [(clamp, (1.0, 0.0, 0.0))]
        if problem.support == "arch":
            sets.append((inner, (problem.end_shortening, 0.0, 0.0)))
        bcs = []
        for facets, vals in sets:
            for sub, val in zip((W.sub(0).sub(0), W.sub(0).sub(1), W.sub(1)), vals, strict=True):
                bcs.append(
                    fem.dirichletbc(
                        PETSc.ScalarType(val), fem.locate_dofs_topological(sub, 0, facets), sub
                    )
                )
            for sub in (W.sub(3).sub(0), W.sub(3).sub(1), W.sub(4)):
                bcs.append(
                    fem.dirichletbc(
                        PETSc.ScalarType(0.0), fem.locate_dofs_topological(sub, 0, facets), sub
                    )
                )
        return bcs

    def _copy(self, Vb, arr, Vo):
        f, g = fem.Function(Vb), fem.Function(Vo)
        f.x.array[:] = arr
        g.interpolate(f)
        return g.x.array.copy()

    def start(self):
        """Rest state and consistent accelerations from the library's FE solver."""
        fe, d = self.fe, self.d
        fe.rest_state()
        rdd0 = fe.initial_accelerations()
        a = self.q.x.array
        a[:] = 0.0
        for (Vb, ib), (Vo, io) in (
            ((d.V_r, d.idx_r), (self.V_r, self.idx_r)),
            ((d.V_t, d.idx_t), (self.V_t, self.idx_t)),
            ((d.V_N, d.idx_N), (self.V_N, self.idx_N)),
        ):
            a[io] = self._copy(Vb, d.w.x.array[ib], Vo)
        self.hr.initialize(a[self.idx_r], None, self._copy(d.V_r, rdd0, self.V_r))
        self.ht.initialize(a[self.idx_t], None, None)
        self.n_scale = 1.0

    def _save(self):
        return (
            self.q.x.array.copy(),
            self.n_scale,
            [x.copy() for x in (self.hr.r, self.hr.v, self.hr.a, self.hr.rdd)],
            [x.copy() for x in (self.ht.r, self.ht.v, self.ht.a, self.ht.rdd)],
        )

    def _restore(self, st):
        self.q.x.array[:] = st[0]
        self.n_scale = st[1]
        self.hr.r, self.hr.v, self.hr.a, self.hr.rdd = (x.copy() for x in st[2])
        self.ht.r, self.ht.v, self.ht.a, self.ht.rdd = (x.copy() for x in st[3])

    def _step(self, h, T_new):
        sc = self.scheme
        s = sc.row_scale(h)
        a = self.q.x.array
        a[self.idx_N] *= s / self.n_scale
        self.n_scale = s
        self.s.value, self.sv.value = s, 1.0 / sc.c_v(h)
        self.d.set_loads(T_new)
        self.hr.prepare(h)
        self.ht.prepare(h)
        a[self.idx_r] = self.hr.predictor()
        a[self.idx_t] = self.ht.predictor()
        for idx in self.idx_D:
            a[idx] = 0.0
        self.prob.solve()
        snes = self.prob.solver
        if snes.getConvergedReason() <= 0:
            raise SolverError("GGL step", T=T_new, reason=str(snes.getConvergedReason()))
        self.newton += snes.getIterationNumber()
        for x, dx, hist in (
            (self.idx_r, self.idx_D[0], self.hr),
            (self.idx_t, self.idx_D[1], self.ht),
        ):
            new = a[x].copy()
            hist.commit(new - a[dx])
            hist.r = new

    def step(self, h, T_new, depth=0):
        """One step; a failed solve is retried as two half steps (up to 4 levels)."""
        saved = self._save()
        try:
            self._step(h, T_new)
        except SolverError:
            if depth >= 4:
                raise
            self._restore(saved)
            self.halvings += 1
            self.step(0.5 * h, T_new - 0.5 * h, depth + 1)
            self.step(0.5 * h, T_new, depth + 1)

    def sample(self):
        """(Ym, N_X at the clamp, theta(0.25)) now."""
        a = self.q.x.array
        o = np.argsort(self.xt)
        return (
            a[self.idx_r].reshape(-1, 2)[self._mid, 1],
            a[self.idx_N].reshape(-1, 2)[self._clamp, 0] / self.n_scale,
            float(np.interp(0.25, self.xt[o], a[self.idx_t][o])),
        )


# --- one run of a scheme, sampled every step -----------------------------------------------


def run_scheme(
    scheme: str,
    sets: list,
    rho: float,
    dt: float,
    elements: int,
    t_end: float | None = None,
    every: int = 1,
    adaptive_tol: float | None = None,
    scene_path: Path = ARCH,
) -> dict:
    """Run ``scheme`` on the arch scene + ``sets`` with fixed steps dt [s] (or adaptive).

    Returns:
        {"t", "Ym", "N", "theta": lists (every ``every``-th step or output), "error",
        "wall", "steps", "newton", "halvings"}.
    """
    sc = load_scene(scene_path, sets)
    p, ts = sc.rod_problem(), sc.groups().t_star
    h = dt / ts
    end = (t_end if t_end is not None else p.duration * ts) / ts
    out = {"t": [], "Ym": [], "N": [], "theta": [], "error": None}
    t0 = time.perf_counter()
    if scheme == "ggl":
        return _run_ggl(GGLEndpoint(p, elements, h, rho), h, ts, end, every, out, t0)
    integrator = {
        "one-leg": "generalized-alpha",
        "endpoint": "generalized-alpha-endpoint",
        "one-leg-dg": ONE_LEG_DG,
    }[scheme]
    s = FESolver(
        p,
        elements=elements,
        time_step=h,
        rho_inf=rho,
        integrator=integrator,
        adaptive=adaptive_tol is not None,
        tolerance=adaptive_tol or 1e-4,
    )
    times = (
        np.arange(0, int(round(end / h)) + 1, every) * h
        if adaptive_tol is None
        else np.arange(0.0, end + 1e-12, 0.002 / ts)
    )
    try:
        for _, T, st in s.solve(times):
            sample = (st.midpoint_deflection(), st.NX[-1], np.interp(0.25, st.S, st.theta))
            for k, val in zip(("t", "Ym", "N", "theta"), (T * ts, *sample), strict=True):
                out[k].append(float(val))
    except SolverError as exc:
        out["error"] = str(exc)
    out.update(
        wall=time.perf_counter() - t0,
        steps=s.stats["steps"],
        newton=s.stats["newton_iterations"],
        halvings=s.stats["step_halvings"],
    )
    return out


def _run_ggl(g: GGLEndpoint, h: float, ts: float, end: float, every: int, out: dict, t0: float):
    """run_scheme's record of the GGL study scheme (fixed steps h to ``end``)."""
    g.start()
    n = int(round(end / h))
    try:
        for i in range(1, n + 1):
            g.step(h, i * h)
            if i % every == 0:
                y, N, th = g.sample()
                for k, val in zip(("t", "Ym", "N", "theta"), (i * h * ts, y, N, th), strict=True):
                    out[k].append(float(val))
    except SolverError as exc:
        out["error"] = str(exc)
    out.update(wall=time.perf_counter() - t0, steps=n, newton=g.newton, halvings=g.halvings)
    return out


def cached(store: Path, name: str, fn):
    """The JSON record ``store/name.json``, computed by ``fn()`` if missing."""
    path = store / f"{name}.json"
    if path.exists():
        return json.loads(path.read_text())
    rec = fn()
    store.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec))
    return rec


# --- measures ------------------------------------------------------------------------------


def _psd(t, x, window):
    t, x = np.asarray(t), np.asarray(x)
    m = (t > window[0]) & (t < window[1])
    x = x[m] - x[m].mean()
    dt = t[1] - t[0]
    f = np.fft.rfftfreq(x.size, dt)
    return f, np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2 * dt / x.size


def nyquist_excess(run: dict, ref: dict, window=WINDOW) -> tuple[float, float]:
    """N after the arrest against a resolved run, over the ringing window.

    Returns (PSD of N in the top fifth below the run's Nyquist frequency / the resolved run's
    PSD there, std of N / the resolved run's): ~1 is the physical content; >> 1, unresolved
    modes piled up near Nyquist (no numerical dissipation).
    """
    f, P = _psd(run["t"], run["N"], window)
    fr, Pr = _psd(ref["t"], ref["N"], window)
    top = 0.5 / (run["t"][1] - run["t"][0])
    band = (0.8 * top, top)
    m, mr = (f >= band[0]) & (f < band[1]), (fr >= band[0]) & (fr < band[1])
    t = np.asarray(run["t"])
    tr = np.asarray(ref["t"])
    sd = np.std(np.asarray(run["N"])[(t > window[0]) & (t < window[1])])
    sdr = np.std(np.asarray(ref["N"])[(tr > window[0]) & (tr < window[1])])
    return float(P[m].mean() / Pr[mr].mean()), float(sd / sdr)


def parting_time(run: dict, ref: dict, after: float, threshold: float = 0.005):
    """The first time after ``after`` [s] at which |Ym - Ym_ref| exceeds ``threshold``."""
    t = np.asarray(run["t"])
    d = np.abs(np.asarray(run["Ym"]) - np.interp(t, ref["t"], ref["Ym"]))
    bad = (t >= after) & (d > threshold)
    return float(t[np.argmax(bad)]) if bad.any() else None


# --- the tables ------------------------------------------------------------------------------

SCHEMES = ("one-leg", "endpoint", "ggl")


def table_a(store: Path, quick: bool) -> list[str]:
    """A: through the snap and a 1 s hold at 0.5 ms, every rho_inf."""
    ref = cached(
        store,
        "A_ref",
        lambda: run_scheme("endpoint", SNAP, 0.5, 6.25e-5, 32, t_end=WINDOW[1] + 0.01),
    )
    rows = [
        "| scheme | rho_inf | completes | halvings | Newton / step | wall [s] | "
        "N near Nyquist / resolved | std N / resolved |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sch in SCHEMES:
        for rho in RHOS if not quick else (0.5, 1.0):
            r = cached(
                store,
                f"A_{sch}_{rho}",
                lambda sch=sch, rho=rho: run_scheme(sch, SNAP, rho, 5e-4, 32),
            )
            done = r["error"] is None
            ex = nyquist_excess(r, ref) if (done or r["t"][-1] > WINDOW[1]) else (None, None)
            fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
            rows.append(
                f"| {sch} | {rho:g} | {'yes' if done else 'no, t = %.3f s' % r['t'][-1]}"
                f" | {r['halvings']} | {r['newton'] / max(r['steps'], 1):.2f} | "
                f"{r['wall']:.1f} | {fmt(ex[0])} | {fmt(ex[1])} |"
            )
    return rows


def table_b(store: Path, quick: bool) -> list[str]:
    """B: temporal orders on a smooth arch run."""
    dts = (2e-3, 1e-3, 5e-4, 2.5e-4) if not quick else (2e-3, 1e-3, 5e-4)
    ref = cached(
        store, "B_ref", lambda: run_scheme("endpoint", SMOOTH, 0.5, 3.125e-5, 16, every=64)
    )
    rows = [
        "| scheme | rho_inf | Ym errors (order) | theta(1/4) errors (order) | "
        "N_X at the clamp errors (order) |",
        "|---|---|---|---|---|",
    ]
    for sch in (*SCHEMES, "one-leg-dg"):
        for rho in (0.5, 0.8, 1.0):
            errs = {k: [] for k in ("Ym", "theta", "N")}
            for dt in dts:
                r = cached(
                    store,
                    f"B_{sch}_{rho}_{dt:g}",
                    lambda sch=sch, rho=rho, dt=dt: run_scheme(
                        sch, SMOOTH, rho, dt, 16, every=int(round(2e-3 / dt))
                    ),
                )
                t = np.round(np.asarray(r["t"]) / 2e-3).astype(int)
                tr = np.round(np.asarray(ref["t"]) / 2e-3).astype(int)
                common, ia, ib = np.intersect1d(t, tr, return_indices=True)
                for k in errs:
                    a, b = np.asarray(r[k])[ia], np.asarray(ref[k])[ib]
                    errs[k].append(float(np.max(np.abs(a - b)) / np.max(np.abs(ref[k]))))
            cells = []
            for k in ("Ym", "theta", "N"):
                e = errs[k]
                cells.append(
                    " / ".join(f"{x:.1e}" for x in e)
                    + f" ({fitted_order(np.array(dts), np.array(e)):.2f})"
                )
            rows.append(f"| {sch} | {rho:g} | " + " | ".join(cells) + " |")
    return rows


def table_c(store: Path, quick: bool) -> list[str]:
    """C: the snap-through issue's specimen, outcome and post-snap mean."""
    ref = cached(
        store,
        "C_ref",
        lambda: run_scheme("one-leg", SPECIMEN, 0.8, 3.125e-5, 64, t_end=3.5, every=8),
    )
    rows = [
        "| scheme | rho_inf | steps | settled outcome | mean Ym, last 0.2 s | parts from "
        "the resolved run at [s] | wall [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    cases = [
        (s, rho, dt, None)
        for s in ("one-leg", "endpoint")
        for rho in (0.5, 0.8, 1.0)
        for dt in ((5e-4, 2.5e-4, 1.25e-4) if not quick else (5e-4,))
    ]
    cases += [("one-leg", 0.8, 1e-3, tol) for tol in (1e-5, 1e-6)]
    for sch, rho, dt, tol in cases:
        name = f"C_{sch}_{rho}_{dt:g}" + (f"_tol{tol:g}" if tol else "")
        r = cached(
            store,
            name,
            lambda sch=sch, rho=rho, dt=dt, tol=tol: run_scheme(
                sch, SPECIMEN, rho, dt, 32, every=4 if tol is None else 1, adaptive_tol=tol
            ),
        )
        if r["error"] is not None:
            rows.append(f"| {sch} | {rho:g} | {dt * 1e3:g} ms | failed: {r['error'][:40]} | | | |")
            continue
        o = snap_outcome(r["t"], r["Ym"], 0.5)
        t = np.asarray(r["t"])
        mean = float(np.mean(np.asarray(r["Ym"])[t >= t[-1] - 0.2]))
        label = (
            "snaps and stays"
            if o["snapped"]
            else "snaps, comes back"
            if o["first_passage"]
            else "no snap"
        )
        part = parting_time(r, ref, 3.15)
        steps = f"{dt * 1e3:g} ms" if tol is None else f"adaptive, tol {tol:g} ({r['steps']})"
        rows.append(
            f"| {sch} | {rho:g} | {steps} | {label} | {mean:+.3f} | "
            f"{'-' if part is None else f'{part:.3f}'} | {r['wall']:.1f} |"
        )
    return rows


def free_vibration():
    """The straight cantilever, undamped, spun up and down and then left vibrating freely.

    Omega = sin^2(pi t / t*) rad/s for one t*, then 0: the case of ``tests/test_extreme.py``.
    """
    sc = load_scene(SCENES_DIR / "cantilever_straight.toml", ["material.damping=0.0"])
    ts = sc.groups().t_star

    def omega(t):
        t = np.asarray(t, float)
        return np.where(t < ts, np.sin(np.pi * t / ts) ** 2, 0.0)

    def domega(t):
        t = np.asarray(t, float)
        return np.where(t < ts, np.pi / ts * np.sin(2.0 * np.pi * t / ts), 0.0)

    return sc.with_program(omega, domega, 11.0 * ts)


def table_d(store: Path, quick: bool) -> list[str]:
    """D: undamped free vibration, energy drift at rho_inf = 1 (8 elements, after the spin)."""
    rows = ["| scheme | drift at 0.04 / 0.02 / 0.01 t* | ratios |", "|---|---|---|"]
    p = free_vibration().rod_problem()
    for integ in ("generalized-alpha", "generalized-alpha-endpoint"):

        def go(integ=integ):
            drift = []
            for dt in (0.04, 0.02, 0.01):
                s = FESolver(
                    p, elements=8, time_step=dt, rho_inf=1.0, integrator=integ, energy=True
                )
                T = np.arange(0.0, 11.0 + 1e-9, 0.25)
                try:
                    H = np.array(
                        [
                            st.extra["energy"]["E_kinetic"] + st.extra["energy"]["E_bending"]
                            for _, _, st in s.solve(T)
                        ]
                    )
                except SolverError as exc:
                    return {"drift": drift, "error": str(exc)}
                i0 = int(np.searchsorted(T, 1.0 - 1e-9))
                drift.append(float(np.abs((H[i0:] - H[i0]) / H[i0]).max()))
            return {"drift": drift, "error": None}

        r = cached(store, f"D_{integ}", go)
        if r["error"]:
            rows.append(f"| {integ} | fails: {r['error'][:50]} | |")
        else:
            d = r["drift"]
            rows.append(
                f"| {integ} | "
                + " / ".join(f"{x:.1e}" for x in d)
                + " | "
                + ", ".join(f"{d[i] / d[i + 1]:.1f}" for i in range(2))
                + " |"
            )
    return rows


def table_e(store: Path, quick: bool) -> list[str]:
    """E: what the arrest excites, from resolved runs (1/16 ms) of the shipped arch."""
    rows = [
        "| elements | N power above 500 Hz / 1 kHz / 2 kHz | Ym power above 100 / 500 Hz | "
        "N sampled at 0.5 ms: steps where it turns |",
        "|---|---|---|---|",
    ]
    for el in (32, 64) if not quick else (32,):
        ref = (
            cached(
                store,
                "A_ref",
                lambda: run_scheme("endpoint", SNAP, 0.5, 6.25e-5, 32, t_end=WINDOW[1] + 0.01),
            )
            if el == 32
            else cached(
                store,
                "E_ref64",
                lambda: run_scheme("endpoint", SNAP, 0.5, 6.25e-5, 64, t_end=WINDOW[1] + 0.01),
            )
        )
        out = []
        for key, cuts in (("N", (500, 1000, 2000)), ("Ym", (100, 500))):
            f, P = _psd(ref["t"], ref[key], WINDOW)
            tail = np.cumsum(P[::-1])[::-1] / P.sum()
            out.append(" / ".join(f"{tail[np.searchsorted(f, c)]:.2g}" for c in cuts))
        t, N = np.asarray(ref["t"]), np.asarray(ref["N"])
        m = (t > WINDOW[0]) & (t < WINDOW[1])
        dN = np.diff(N[m][::8])  # every 8th of the 1/16 ms steps: 0.5 ms
        turns = float(np.mean(np.sign(dN[1:]) != np.sign(dN[:-1])))
        rows.append(f"| {el} | {out[0]} | {out[1]} | {turns:.0%} |")
    return rows


def per_unit_time(stepper, err, tolerance) -> float:
    """The old error norm, per unit time: the shipped norm (per step) divided by the step."""
    return ErrorNorm()(stepper, err, tolerance) / err.h


def table_f(store: Path, quick: bool) -> list[str]:
    """F: adaptive steps, error per unit time (the old norm) and per step, to t = 3.30 s.

    The issue's specimen up to 0.1 s after the snap, 32 elements, rho_inf = 0.8.
    """
    rows = [
        "| error per | tolerance | steps to 3.30 s | smallest step [t*] | wall [s] |",
        "|---|---|---|---|---|",
    ]
    for mode, tol in (("unit time", 1e-4), ("step", 1e-5), ("step", 1e-6)):

        def go(mode=mode, tol=tol):
            sc = load_scene(ARCH, SPECIMEN)
            p, ts = sc.rod_problem(), sc.groups().t_star
            s = FESolver(
                p,
                elements=32,
                time_step=1e-3 / ts,
                rho_inf=0.8,
                adaptive=True,
                tolerance=tol,
                max_steps=400000,
                error_norm=per_unit_time if mode == "unit time" else None,
            )
            t0 = time.perf_counter()
            try:
                for _ in s.solve(np.arange(0.0, 3.30 + 1e-9, 0.01) / ts):
                    pass
                err = None
            except SolverError as exc:
                err = str(exc)
            return {
                "steps": s.stats["steps"],
                "min_step": s.stats["min_step"],
                "wall": time.perf_counter() - t0,
                "error": err,
            }

        r = cached(store, f"F_{mode.replace(' ', '')}_{tol:g}", go)
        note = "" if r["error"] is None else " (stopped: " + r["error"][:50] + ")"
        rows.append(
            f"| {mode} | {tol:g} | {r['steps']}{note} | {r['min_step']:.2g} | {r['wall']:.1f} |"
        )
    return rows


TABLES = {"A": table_a, "B": table_b, "C": table_c, "D": table_d, "E": table_e, "F": table_f}


def main(argv=None) -> int:
    """Print the study's tables (markdown), computing the runs missing from ``--out``."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.integrators", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument(
        "--out",
        default="results/integrators",
        help="directory of the stored runs (default results/integrators)",
    )
    ap.add_argument("--only", default="A,B,C,D,E,F", help="tables to print, e.g. A,C")
    ap.add_argument("--quick", action="store_true", help="fewer rho_inf and steps (a smoke run)")
    args = ap.parse_args(argv)
    store = Path(args.out)
    for name in args.only.split(","):
        title = TABLES[name].__doc__.split(":", 1)[1].split("\n\n")[0].strip()
        print(f"\n### Table {name}: {title}\n", flush=True)
        print("\n".join(TABLES[name](store, args.quick)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
