"""Quasi-static equilibrium branches of the rod: natural-parameter and pseudo-arclength.

The static system is ``fem.stability.StaticSystem`` (the FE forms of ``forms.rod`` with inertia,
damping and Coriolis switched off: those terms are not assembled). A branch is traced in one
load parameter p through a :class:`LoadPath` p -> (C, E):

    ``C``      C = p, E fixed;
    ``E``      E = p, C fixed;
    ``Omega``  p = Omega t* or Omega in rad/s with C = k p^2 and E = k alpha held fixed
               (k = C / Omega^2 of the scene, alpha the angular acceleration), i.e.
               E = (alpha / Omega^2) C: the quasi-static version of a ramp at constant alpha.

Natural-parameter continuation (``method="natural"``)
    Steps in p; the predictor is the tangent q + dp dq/dp (J dq/dp = -F_p); Newton at fixed p.
    It cannot pass a fold (there J is singular and the branch turns back in p).

Pseudo-arclength continuation (``method="arclength"``)
    Unknowns (q, p); the extra equation <t, (q - q_k, p - p_k)> = ds with t the unit tangent at
    the last point, in the inner product <(a, alpha), (b, beta)> = mean over the geometric dofs
    (X, Y, theta; not N, not clamped) of a b + alpha beta / p_scale^2. Predictor q_k + ds t;
    corrector Newton on the bordered system [[J, F_p], [t_q^T W, t_p / p_scale^2]] (SuperLU).
    The bordered matrix stays regular at a fold, so the branch is followed around it.

Step control: after a converged step ds is multiplied by clip((target_its / its)^(1/2),
0.5, 2) within [ds_min, ds_max]; a failed corrector (no convergence in ``max_it``) is retried
with ds / 2 from the same point, until ds < ds_min (then the trace stops and says why).

Every point gets a stability flag from ``fem.stability.stability`` (finite eigenvalues of
J v = lambda M v, M the position mass). Between two points
    a *fold* is reported where dp/ds (the parameter component of the tangent) changes sign;
        its parameter is the vertex of the parabola p(s) through the three nearest points;
    a *bifurcation* where the smallest eigenvalue changes sign with no fold; located by linear
        interpolation of lambda_min in p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fem.problem import SolverError
from fem.stability import critical_mode, stability
from fem.static import StaticSystem

__all__ = [
    "LoadPath",
    "BranchPoint",
    "Branch",
    "Event",
    "trace",
    "equilibrium",
    "locate_bifurcation",
    "switch_branch",
]


@dataclass(frozen=True)
class LoadPath:
    """p -> (C, E). kind 'C' (E = E0), 'E' (C = C0) or 'Omega' (C = k p^2, E = E0)."""

    kind: str
    C0: float = 0.0
    E0: float = 0.0
    k: float = 1.0

    def __post_init__(self):
        if self.kind not in ("C", "E", "Omega"):
            raise ValueError(f"kind: {self.kind!r} is not one of ('C', 'E', 'Omega')")

    def loads(self, p: float) -> tuple[float, float]:
        """The loads (C, E) at parameter value p."""
        if self.kind == "C":
            return float(p), self.E0
        if self.kind == "E":
            return self.C0, float(p)
        return self.k * p * p, self.E0

    def dloads(self, p: float) -> tuple[float, float]:
        """(dC/dp, dE/dp) at parameter value p."""
        if self.kind == "C":
            return 1.0, 0.0
        if self.kind == "E":
            return 0.0, 1.0
        return 2.0 * self.k * p, 0.0


@dataclass
class BranchPoint:
    """One converged point of a branch (loads dimensionless; Ym, theta0, tip_Y of the state).

    Attributes:
        p: the parameter; C, E: the loads there.
        Ym: midpoint deflection y(L/2)/L; theta0: tangent angle at S = 0; tip_Y: Y(0).
        newton_its: corrector iterations; ds: the step that reached it; tangent_p: dp/ds.
        lam_min, lam_imag: real and imaginary part of the smallest finite eigenvalue of
            J v = lambda M v (nan if stability was not computed); stable: its verdict.
        q: the state vector (kept only when asked, e.g. for branch switching).
    """

    p: float
    C: float
    E: float
    Ym: float
    theta0: float
    tip_Y: float
    newton_its: int
    ds: float
    tangent_p: float
    lam_min: float = math.nan
    lam_imag: float = 0.0
    stable: bool | None = None
    q: np.ndarray | None = field(default=None, repr=False)


@dataclass
class Event:
    """A fold or a bifurcation found between two points of a branch.

    Attributes:
        kind: "fold" or "bifurcation"; p: its parameter value; Ym: the midpoint deflection there.
        index: the event lies between points index - 1 and index.
        refined: p (and q) were refined beyond the points' interpolation.
    """

    kind: str  # "fold" or "bifurcation"
    p: float
    index: int  # between points index-1 and index
    Ym: float
    refined: bool = False
    q: np.ndarray | None = field(default=None, repr=False)  # state at the event, if refined
    _before: tuple | None = field(default=None, repr=False)  # (q, p, tangent, ds) of the step

    def as_dict(self):
        """The event's plain fields (kind, p, index, Ym, refined) as a dict."""
        return {
            "kind": self.kind,
            "p": self.p,
            "index": self.index,
            "Ym": self.Ym,
            "refined": self.refined,
        }


@dataclass
class Branch:
    """A traced branch: its points in order, the events found on it and why it stopped."""

    path: LoadPath
    points: list[BranchPoint] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    stop_reason: str = ""
    failed_steps: int = 0

    def column(self, name):
        """One BranchPoint attribute over the branch, as a float array."""
        return np.array([getattr(pt, name) for pt in self.points], dtype=float)

    @property
    def folds(self):
        """The fold events."""
        return [e for e in self.events if e.kind == "fold"]

    @property
    def bifurcations(self):
        """The bifurcation events."""
        return [e for e in self.events if e.kind == "bifurcation"]

    def rows(self) -> list[dict]:
        """One dict per point with the columns of ``branch.csv`` (no state vectors)."""
        keys = (
            "p",
            "C",
            "E",
            "Ym",
            "theta0",
            "tip_Y",
            "stable",
            "lam_min",
            "lam_imag",
            "tangent_p",
            "newton_its",
            "ds",
        )
        return [{k: getattr(pt, k) for k in keys} for pt in self.points]


def equilibrium(sysm: StaticSystem, path: LoadPath, p: float, q0=None, substeps: int = 1):
    """The equilibrium at parameter p by Newton.

    From q0, or, if q0 is None, from the rest guess: first the rest state, then ``substeps``
    load increments up to the loads at p.

    Returns:
        The state vector q.
    """
    q = sysm.rest_guess() if q0 is None else q0
    if q0 is None:
        q, _ = sysm.newton(q, 0.0, 0.0)
        for i in range(1, substeps + 1):
            f = i / substeps
            C, E = path.loads(p)
            q, _ = sysm.newton(q, f * C, f * E)
        return q
    C, E = path.loads(p)
    q, _ = sysm.newton(q, C, E)
    return q


class _Tracer:
    def __init__(self, sysm: StaticSystem, path: LoadPath, p_scale: float, tol: float, max_it: int):
        self.s, self.path = sysm, path
        self.geo = sysm.geometric.astype(float)
        self.ngeo = max(1.0, self.geo.sum())
        self.ps2 = p_scale**2
        self.tol = tol
        self.max_it = max_it
        self.corr_rel, self.corr_abs = 0.5, 2e-3

    def F(self, q, p):
        C, E = self.path.loads(p)
        return self.s.residual(q, C, E)

    def Fp(self, q, p):
        C, E = self.path.loads(p)
        dC, dE = self.path.dloads(p)
        FC, FE = self.s.load_derivatives(q, C, E)
        return dC * FC + dE * FE

    def J(self, q, p):
        C, E = self.path.loads(p)
        return self.s.jacobian(q, C, E)

    def ftol(self, p):
        C, E = self.path.loads(p)
        return self.tol * (1.0 + abs(C) + abs(E))

    def dot(self, a, alpha, b, beta):
        return float(np.sum(self.geo * a * b) / self.ngeo + alpha * beta / self.ps2)

    def normalize(self, tq, tp):
        n = math.sqrt(self.dot(tq, tp, tq, tp))
        return tq / n, tp / n

    def bordered(self, J, Fp, tq, tp):
        row = (self.geo * tq / self.ngeo)[None, :]
        A = sp.bmat(
            [
                [J, sp.csr_matrix(Fp[:, None])],
                [sp.csr_matrix(row), sp.csr_matrix([[tp / self.ps2]])],
            ],
            format="csc",
        )
        return spla.splu(A)

    def tangent(self, q, p, prev=None, direction=1.0):
        J, Fp = self.J(q, p), self.Fp(q, p)
        if prev is None:
            dq = spla.spsolve(J.tocsc(), -Fp)
            tq, tp = self.normalize(dq, 1.0)
            return tq * direction, tp * direction
        lu = self.bordered(J, Fp, *prev)
        rhs = np.zeros(q.size + 1)
        rhs[-1] = 1.0
        z = lu.solve(rhs)
        tq, tp = self.normalize(z[:-1], z[-1])
        if self.dot(tq, tp, *prev) < 0:
            tq, tp = -tq, -tp
        return tq, tp

    def corrector_arclength(self, q0, p0, t, ds):
        tq, tp = t
        q = q0 + ds * tq
        p = p0 + ds * tp
        q = self.s.apply_bc(q)
        for it in range(1, self.max_it + 1):
            J, Fp = self.J(q, p), self.Fp(q, p)
            F = self.F(q, p)
            g = self.dot(tq, tp, q - q0, p - p0) - ds
            lu = self.bordered(J, Fp, tq, tp)
            z = lu.solve(-np.append(F, g))
            if not np.all(np.isfinite(z)):
                raise SolverError("bordered solve failed")
            q = q + z[:-1]
            p = p + z[-1]
            Fn = self.F(q, p)
            if not np.all(np.isfinite(Fn)):
                raise SolverError("residual not finite")
            if np.abs(Fn).max() <= self.ftol(p) and abs(
                self.dot(tq, tp, q - q0, p - p0) - ds
            ) <= 1e-10 * max(1.0, ds):
                self._check_distance(q - q0 - ds * tq, ds * tq)
                return q, p, it
        raise SolverError("arclength corrector did not converge", reason=f"{self.max_it} its")

    def _check_distance(self, corr, pred):
        # the corrector must stay close to the predictor (else it may have jumped branches)
        g = self.s.geometric
        c = float(np.abs(corr[g]).max())
        if c > self.corr_rel * float(np.abs(pred[g]).max()) + self.corr_abs:
            raise SolverError("corrector moved too far from the predictor", reason=f"{c:.3g}")

    def corrector_natural(self, q0, p0, dqdp, dp):
        p = p0 + dp
        q = self.s.apply_bc(q0 + dp * dqdp)
        for it in range(1, self.max_it + 1):
            F = self.F(q, p)
            dq = spla.spsolve(self.J(q, p).tocsc(), -F)
            if not np.all(np.isfinite(dq)):
                raise SolverError("singular Jacobian")
            q = q + dq
            if np.abs(self.F(q, p)).max() <= self.ftol(p):
                self._check_distance(q - q0 - dp * dqdp, dp * dqdp)
                return q, p, it
        raise SolverError("Newton did not converge", reason=f"{self.max_it} its")


def _point(sysm, path, q, p, its, ds, tp, with_stability, keep_states):
    C, E = path.loads(p)
    f = sysm.fields(q)
    pt = BranchPoint(
        p=float(p),
        C=C,
        E=E,
        Ym=float(np.interp(0.5, f["S"], f["Y"])),
        theta0=float(f["theta"][0]),
        tip_Y=float(f["Y"][0]),
        newton_its=int(its),
        ds=float(ds),
        tangent_p=float(tp),
        q=q.copy() if keep_states else None,
    )
    if with_stability:
        st = stability(sysm, q, C, E)
        pt.lam_min = float(st.smallest.real)
        pt.lam_imag = float(st.smallest.imag)
        pt.stable = st.stable
    return pt


def _detect(branch: Branch, s_hist: list[float]):
    pts = branch.points
    i = len(pts) - 1
    if i < 1:
        return
    a, b = pts[i - 1], pts[i]
    if np.sign(a.tangent_p) != np.sign(b.tangent_p) and a.tangent_p != 0.0:
        j = max(1, min(i, len(pts) - 2)) if len(pts) >= 3 else None
        if j is not None:
            ss = np.array(s_hist[j - 1 : j + 2])
            pp = np.array([pts[k].p for k in range(j - 1, j + 2)])
            yy = np.array([pts[k].Ym for k in range(j - 1, j + 2)])
            c = np.polyfit(ss - ss[1], pp, 2)
            if c[0] != 0.0:
                sv = -c[1] / (2 * c[0])
                pf = float(np.polyval(c, sv))
                ym = float(np.polyval(np.polyfit(ss - ss[1], yy, 2), sv))
            else:
                pf, ym = b.p, b.Ym
        else:
            pf, ym = b.p, b.Ym
        branch.events.append(Event("fold", pf, i, ym))
    elif (
        np.isfinite(a.lam_min)
        and np.isfinite(b.lam_min)
        and np.sign(a.lam_min) != np.sign(b.lam_min)
    ):
        w = a.lam_min / (a.lam_min - b.lam_min)
        branch.events.append(
            Event("bifurcation", float(a.p + w * (b.p - a.p)), i, float(a.Ym + w * (b.Ym - a.Ym)))
        )


def trace(
    sysm: StaticSystem,
    path: LoadPath,
    q0: np.ndarray,
    p0: float,
    p_end: float,
    method: str = "arclength",
    ds: float = 0.05,
    ds_min: float = 1e-5,
    ds_max: float = 0.1,
    max_points: int = 400,
    target_its: int = 4,
    max_it: int = 8,
    p_scale: float | None = None,
    direction: float | None = None,
    with_stability: bool = True,
    keep_states: bool = False,
    tol: float = 1e-9,
    stop_at_return: bool = True,
    min_cos: float = 0.9,
    refine: bool = True,
) -> Branch:
    """Trace the branch through the equilibrium q0 at p0 towards p_end.

    q0 must be an equilibrium at p0 (it is polished by Newton). ds is the (scaled) arclength
    step for "arclength" and the parameter step for "natural" (both adapted). direction (+1/-1)
    is the initial sign of dp/ds (default towards p_end). The trace stops when p leaves the
    interval between p0 and p_end (the last point is then placed on p_end by a natural step),
    after max_points, or when ds falls below ds_min (``stop_reason``). A step after which the
    unit tangent turned by more than arccos(min_cos) is rejected and retried with ds / 2 (it
    may have jumped between the close branches of an imperfect pitchfork), and so is a step
    whose converged point lies farther from the predictor (max over X, Y, theta) than half the
    predictor's own increment plus 2e-3.
    With ``refine`` every event is located precisely (``Event.refined``): a fold by maximising
    (minimising) p over the arclength step that contains it (bounded Brent on the corrector from
    the point before it), a bifurcation by secant iterations on lambda_min(p).
    """
    if method not in ("arclength", "natural"):
        raise ValueError(f"method: {method!r} is not one of ('arclength', 'natural')")
    p_scale = p_scale or max(abs(p_end - p0), 1e-3)
    tr = _Tracer(sysm, path, p_scale, tol, max_it)
    C, E = path.loads(p0)
    q, its0 = sysm.newton(q0, C, E)
    sgn = direction if direction is not None else (1.0 if p_end >= p0 else -1.0)
    lo, hi = min(p0, p_end), max(p0, p_end)
    branch = Branch(path)
    t = tr.tangent(q, p0, None, sgn)
    branch.points.append(_point(sysm, path, q, p0, its0, 0.0, t[1], with_stability, keep_states))
    s_hist = [0.0]
    p = p0
    h = ds
    while len(branch.points) < max_points:
        try:
            if method == "arclength":
                qn, pn, its = tr.corrector_arclength(q, p, t, h)
            else:
                dqdp = spla.spsolve(tr.J(q, p).tocsc(), -tr.Fp(q, p))
                step = sgn * h
                if (p + step - p_end) * sgn > 0:
                    step = p_end - p
                qn, pn, its = tr.corrector_natural(q, p, dqdp, step)
        except (SolverError, RuntimeError):
            branch.failed_steps += 1
            h *= 0.5
            if h < ds_min:
                branch.stop_reason = f"step size below ds_min = {ds_min:g} at p = {p:.6g}"
                break
            continue
        done = False
        if pn < lo - 1e-12 * p_scale or pn > hi + 1e-12 * p_scale:
            # left the interval: land on p_end (or p0 when returning) with a natural step
            land = p_end if abs(pn - p_end) < abs(pn - p0) else p0
            if land == p0 and not stop_at_return:
                land = None
            if land is not None:
                try:
                    qn, _ = sysm.newton(q + (land - p) / (pn - p) * (qn - q), *path.loads(land))
                    pn = land
                except SolverError:
                    pass
                done = True
        if method == "arclength":
            tn = tr.tangent(qn, pn, t)
        else:
            dq = spla.spsolve(tr.J(qn, pn).tocsc(), -tr.Fp(qn, pn))
            tn = tr.normalize(dq * sgn, sgn)
        if tr.dot(*tn, *t) < min_cos and h > ds_min and not done:
            # the tangent turned too much: the step may have jumped to another branch
            branch.failed_steps += 1
            h *= 0.5
            continue
        s_hist.append(s_hist[-1] + (h if method == "arclength" else abs(pn - p)))
        before = (q, p, t, h)
        q, p, t = qn, pn, tn
        branch.points.append(_point(sysm, path, q, p, its, h, t[1], with_stability, keep_states))
        n_ev = len(branch.events)
        _detect(branch, s_hist)
        if len(branch.events) > n_ev:
            ev = branch.events[-1]
            ev._before = before
            if refine:
                try:
                    _refine(tr, sysm, path, branch, ev, method)
                except (SolverError, RuntimeError, ValueError):
                    pass  # keep the interpolated location (refined stays False)
        if done or (method == "natural" and abs(p - p_end) <= 1e-14 * p_scale):
            branch.stop_reason = f"reached p = {p:.6g}"
            break
        h = float(
            np.clip(h * np.clip(math.sqrt(target_its / max(its, 1)), 0.5, 2.0), ds_min, ds_max)
        )
    else:
        branch.stop_reason = f"max_points = {max_points}"
    if keep_states is False:
        branch.last_state = q
    return branch


def _refine(tr, sysm, path, branch, ev, method):
    from scipy.optimize import minimize_scalar

    qa, pa, ta, h = ev._before
    if ev.kind == "bifurcation":
        if not np.isfinite(branch.points[ev.index].lam_min):
            return
        pb, qb = locate_bifurcation(sysm, path, branch, ev)
        ev.p, ev.q, ev.refined = pb, qb, True
        ev.Ym = sysm.midpoint_deflection(qb)
        return
    if method != "arclength":
        return
    sign = 1.0 if branch.points[ev.index - 1].tangent_p > 0 else -1.0
    saved = tr.corr_rel, tr.corr_abs
    tr.corr_rel = tr.corr_abs = np.inf
    cache = {}

    def f(sv):
        q, p, _ = tr.corrector_arclength(qa, pa, ta, sv)
        cache[sv] = (q, p)
        return -sign * p

    try:
        res = minimize_scalar(f, bounds=(0.0, h), method="bounded", options={"xatol": 1e-7 * h})
    finally:
        tr.corr_rel, tr.corr_abs = saved
    q, p = cache.get(res.x) or tr.corrector_arclength(qa, pa, ta, res.x)[:2]
    ev.p, ev.q, ev.refined = float(p), q, True
    ev.Ym = sysm.midpoint_deflection(q)


def locate_bifurcation(
    sysm: StaticSystem,
    path: LoadPath,
    branch: Branch,
    event: Event,
    tol: float = 1e-10,
    max_it: int = 30,
) -> tuple[float, np.ndarray]:
    """Refine a bifurcation event by secant iterations on lambda_min(p) along the branch.

    Newton at fixed p from the state before the event; if ``trace`` refined the event already,
    its values are returned.

    Returns:
        (p_b, q_b): the parameter and the state at the bifurcation.
    """
    a, b = branch.points[event.index - 1], branch.points[event.index]
    qa = a.q if a.q is not None else (event._before[0] if event._before else None)
    if qa is None:
        raise ValueError("locate_bifurcation needs the state before the event")
    if event.refined and event.q is not None:
        return event.p, event.q
    pa, pb, la, lb = a.p, b.p, a.lam_min, b.lam_min
    q = qa
    for _ in range(max_it):
        pm = pa - la * (pb - pa) / (lb - la)
        q, _ = sysm.newton(q, *path.loads(pm))
        lm, _ = critical_mode(sysm, q, *path.loads(pm))
        if abs(lm) <= tol * (1.0 + abs(la) + abs(lb)) or abs(pb - pa) <= tol * abs(pm):
            return float(pm), q
        if np.sign(lm) == np.sign(la):
            pa, la = pm, lm
        else:
            pb, lb = pm, lm
    return float(pm), q


def switch_branch(
    sysm: StaticSystem,
    path: LoadPath,
    q_b: np.ndarray,
    p_b: float,
    p_end: float,
    ds: float = 0.02,
    sign: float = 1.0,
    **trace_kw,
) -> Branch:
    """The branch bifurcating at (q_b, p_b), traced towards p_end.

    One pseudo-arclength corrector step of length ds along the critical mode (tangent (v, 0),
    v the null vector of J: Keller's switching), then ``trace`` from the new point.
    """
    tr = _Tracer(
        sysm, path, trace_kw.get("p_scale") or max(abs(p_end - p_b), 1e-3), tol=1e-9, max_it=12
    )
    _, v = critical_mode(sysm, q_b, *path.loads(p_b))
    v[~sysm.geometric & ~np.isin(np.arange(v.size), sysm.disc.idx_N)] = 0.0
    tq, tp = tr.normalize(sign * v, 0.0)
    tr.corr_rel, tr.corr_abs = np.inf, np.inf  # the first step leaves along the mode
    q, p, _ = tr.corrector_arclength(q_b, p_b, (tq, tp), ds)
    direction = 1.0 if p_end >= p else -1.0
    return trace(sysm, path, q, p, p_end, direction=direction, **trace_kw)
