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
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from fem.arclength import Tracer
from fem.branches import Branch, BranchPoint, Event, LoadPath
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
    """Trace the branch through the equilibrium q0 at p0 (polished by Newton) towards p_end.

    ds is the (scaled) arclength step for "arclength" and the parameter step for "natural"
    (both adapted); direction (+1/-1) the initial sign of dp/ds (default towards p_end). The
    trace stops when p leaves the interval between p0 and p_end (the last point is then placed
    on p_end by a natural step), after max_points, or when ds falls below ds_min
    (``stop_reason``). Steps that may have jumped branches are retried shorter
    (:meth:`_Walk.step`); with ``refine`` every event is located precisely (:func:`_refine`).
    """
    if method not in ("arclength", "natural"):
        raise ValueError(f"method: {method!r} is not one of ('arclength', 'natural')")
    p_scale = p_scale or max(abs(p_end - p0), 1e-3)
    sgn = direction if direction is not None else (1.0 if p_end >= p0 else -1.0)
    tr = Tracer(sysm, path, p_scale, tol, max_it)
    walk = _Walk(tr, method, sgn, (p0, p_end, p_scale), (with_stability, keep_states))
    walk.stop_at_return, walk.refine, walk.min_cos = stop_at_return, refine, min_cos
    walk.start(*sysm.newton(q0, *path.loads(p0)))
    h, branch = ds, walk.branch
    while len(branch.points) < max_points:
        step = walk.step(h)  # (None: the corrector failed)
        if step is None or (step.rejected and h > ds_min and not step.done):
            branch.failed_steps += 1
            h *= 0.5
            if step is None and h < ds_min:
                branch.stop_reason = f"step size below ds_min = {ds_min:g} at p = {walk.p:.6g}"
                break
            continue
        walk.accept(step, h)
        if step.done or (method == "natural" and abs(walk.p - p_end) <= 1e-14 * p_scale):
            branch.stop_reason = f"reached p = {walk.p:.6g}"
            break
        h = float(
            np.clip(h * np.clip(math.sqrt(target_its / max(step.its, 1)), 0.5, 2.0), ds_min, ds_max)
        )
    else:
        branch.stop_reason = f"max_points = {max_points}"
    branch.last_state = walk.q
    return branch


@dataclass(frozen=True)
class _Step:
    """A converged continuation step: the new point, its tangent and how it was reached.

    Attributes:
        q, p, t: the point and its unit tangent; its: corrector iterations.
        done: the step left the interval and was placed on its end (the trace ends).
        rejected: the tangent turned by more than arccos(min_cos) (the step may have jumped).
    """

    q: np.ndarray
    p: float
    t: tuple
    its: int
    done: bool
    rejected: bool


class _Walk:
    """The state of one trace: the latest point, its tangent, the arclength, the branch."""

    def __init__(self, tr: Tracer, method: str, sgn: float, interval, recorded):
        self.tr, self.method, self.sgn = tr, method, sgn
        self.p0, self.p_end, self.p_scale = interval  # (p0, p_end, p_scale)
        self.with_stability, self.keep_states = recorded  # (stability per point, states kept)
        self.stop_at_return, self.refine, self.min_cos = True, True, 0.9
        self.lo, self.hi = min(self.p0, self.p_end), max(self.p0, self.p_end)
        self.branch = Branch(tr.path)

    def start(self, q, its0) -> None:
        """The first point: the polished equilibrium at p0."""
        tr = self.tr
        self.q, self.p = q, self.p0
        self.t = tr.tangent(q, self.p0, None, self.sgn)
        self.branch.points.append(self._point(q, self.p0, its0, 0.0, self.t[1]))
        self.s_hist = [0.0]

    def _point(self, q, p, its, h, tp):
        return _point(
            self.tr.s, self.tr.path, q, p, its, h, tp, self.with_stability, self.keep_states
        )

    def step(self, h: float) -> _Step | None:
        """One corrector step of length h from the latest point (None: it failed).

        A step after which the unit tangent turned by more than arccos(min_cos) is marked
        rejected (it may have jumped between the close branches of an imperfect pitchfork);
        the corrector itself fails a step whose point lies farther from the predictor (max over
        X, Y, theta) than half the predictor's own increment plus 2e-3.
        """
        tr, q, p, t = self.tr, self.q, self.p, self.t
        try:
            if self.method == "arclength":
                qn, pn, its = tr.corrector_arclength(q, p, t, h)
            else:
                dqdp = spla.spsolve(tr.J(q, p).tocsc(), -tr.Fp(q, p))
                dp = self.sgn * h
                if (p + dp - self.p_end) * self.sgn > 0:
                    dp = self.p_end - p
                qn, pn, its = tr.corrector_natural(q, p, dqdp, dp)
        except (SolverError, RuntimeError):
            return None
        qn, pn, done = self._land(qn, pn)
        if self.method == "arclength":
            tn = tr.tangent(qn, pn, t)
        else:
            dq = spla.spsolve(tr.J(qn, pn).tocsc(), -tr.Fp(qn, pn))
            tn = tr.normalize(dq * self.sgn, self.sgn)
        return _Step(qn, pn, tn, its, done, tr.dot(*tn, *t) < self.min_cos)

    def _land(self, qn, pn):
        """A point beyond the interval is placed on p_end (or on p0, returning) by Newton."""
        s, q, p = self.tr.s, self.q, self.p
        tol = 1e-12 * self.p_scale
        if not (pn < self.lo - tol or pn > self.hi + tol):
            return qn, pn, False
        land = self.p_end if abs(pn - self.p_end) < abs(pn - self.p0) else self.p0
        if land == self.p0 and not self.stop_at_return:
            return qn, pn, True
        try:
            qn, _ = s.newton(q + (land - p) / (pn - p) * (qn - q), *self.tr.path.loads(land))
            pn = land
        except SolverError:
            pass
        return qn, pn, True

    def accept(self, step: _Step, h: float) -> None:
        """Append the step's point, look for an event between it and the one before."""
        branch = self.branch
        self.s_hist.append(
            self.s_hist[-1] + (h if self.method == "arclength" else abs(step.p - self.p))
        )
        before = (self.q, self.p, self.t, h)
        self.q, self.p, self.t = step.q, step.p, step.t
        branch.points.append(self._point(step.q, step.p, step.its, h, step.t[1]))
        n_ev = len(branch.events)
        _detect(branch, self.s_hist)
        if len(branch.events) > n_ev:
            ev = branch.events[-1]
            ev._before = before
            if self.refine:
                try:
                    _refine(self.tr, self.tr.s, self.tr.path, branch, ev, self.method)
                except (SolverError, RuntimeError, ValueError):
                    pass  # keep the interpolated location (refined stays False)


def _refine(tr, sysm, path, branch, ev, method):
    """Locate an event precisely (``Event.refined``).

    A fold by maximising (minimising) p over the arclength step that contains it (bounded Brent
    on the corrector from the point before it), a bifurcation by secant iterations on
    lambda_min(p).
    """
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
    tr = Tracer(
        sysm, path, trace_kw.get("p_scale") or max(abs(p_end - p_b), 1e-3), tol=1e-9, max_it=12
    )
    _, v = critical_mode(sysm, q_b, *path.loads(p_b))
    v[~sysm.geometric & ~np.isin(np.arange(v.size), sysm.disc.idx_N)] = 0.0
    tq, tp = tr.normalize(sign * v, 0.0)
    tr.corr_rel, tr.corr_abs = np.inf, np.inf  # the first step leaves along the mode
    q, p, _ = tr.corrector_arclength(q_b, p_b, (tq, tp), ds)
    direction = 1.0 if p_end >= p else -1.0
    return trace(sysm, path, q, p, p_end, direction=direction, **trace_kw)
