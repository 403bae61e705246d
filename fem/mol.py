"""Method-of-lines reference solver: the paper's theta-only equation, integrated by Radau.

The discretization in space, theta on a uniform mesh with the min-kernel of the non-local terms,
is :mod:`fem.mol_operator` (its derivation is there).

Time integration
----------------
scipy's ``Radau`` (order 5, L-stable) with the exact Jacobian [[0, I], [da/dtheta, da/dv]]: it
follows from differentiating Phi(theta, v, a, P, Q) = 0 (and the constraint rows), so
da/dtheta = -B^{-1} dPhi/dtheta with the same bordered matrix B. One integration segment per
interval between ``problem.breakpoints`` (no step straddles a loading kink); outputs between steps
come from Radau's dense output (its collocation polynomial, of the order of its error estimate).
Loads should be switched on smoothly: an abrupt step excites every mesh mode above atol, and
resolving them costs far more steps. scipy's Radau does not expose rejected step attempts, so
``stats["rejected_steps"]`` counts only the quasi-static mode's rejected load steps.

Quasi-static mode (``problem.inertia`` False): the static equations (v = a = 0) are solved by
Newton with the exact Jacobian at each output time, continuing from the previous solution along
the loading program with adaptive load steps (a step is bisected if Newton needs more than
``qs_max_newton`` iterations, backtracks, or moves theta by more than ``qs_max_dtheta``), so that
it follows the connected branch through an unfolded pitchfork instead of jumping.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np
from scipy.integrate import Radau

from fem.callbacks import Callbacks, SolverCallback
from fem.mol_operator import MAX_ELEMENTS, MEMORY_PER_N2, MoLOperator, check_size
from fem.problem import RodProblem, RodState, SolverError, check_resume, natural_shape
from fem.stats import MOL_STATS, initial_stats

__all__ = [
    "MAX_ELEMENTS",
    "MEMORY_PER_N2",
    "MoLSolver",
    "arch_thrust_exact",
    "check_size",
]


def arch_thrust_exact(chi: float) -> float:
    """Exact elastica thrust P = N_X of the clamped-clamped arch's first mode.

    The first mode is one full period of the inflexional elastica: |P| = 16 K(m)^2 and the
    end-to-end distance 1 - chi = 2 E(m)/K(m) - 1, i.e. E(m)/K(m) = 1 - chi/2 (m = k^2).
    """
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk

    if not 0.0 < chi < 1.0:
        raise ValueError(f"chi = {chi!r} must be in (0, 1)")
    target = 1.0 - 0.5 * chi
    m = brentq(lambda m: ellipe(m) / ellipk(m) - target, 0.0, 1.0 - 1e-15, xtol=1e-15, rtol=1e-15)
    return -16.0 * float(ellipk(m)) ** 2


class MoLSolver(MoLOperator):
    """Method-of-lines solver of a ``RodProblem`` (see module docstring).

    Args:
        problem: the dimensionless problem.
        elements: N, the number of mesh intervals (N + 1 points).
        rtol, atol: Radau tolerances (the quasi-static Newton converges to round-off instead).
        callbacks: :class:`fem.callbacks.SolverCallback` objects, called after every Radau step
            (quasi-static: after every output's load steps) and before every output.

    After (or during) ``solve``, ``stats`` holds the keys of ``fem.stats.MOL_STATS`` (Radau's
    counters, or the static Newton's in quasi-static mode; wall_time excludes the time the
    caller spends between yields) and, for dynamic runs, segments (the end times of the
    integration segments).
    """

    def __init__(
        self,
        problem: RodProblem,
        elements: int = 100,
        rtol: float = 1e-8,
        atol: float = 1e-10,
        *,
        callbacks: Iterable[SolverCallback] | None = None,
    ):
        super().__init__(problem, elements, rtol, atol)
        self.callbacks = Callbacks(callbacks)
        self.stats = initial_stats(MOL_STATS)
        self._ck: tuple | None = None

    # -------------------------------------------------------------------------- states
    def rest_state(self) -> RodState:
        """The rod at rest at T = 0 (C = E = 0): natural shape or pre-buckled arch."""
        if not self.arch:
            _, _, theta = natural_shape(self.problem.kappa0, self.S)
            return self._state(
                0.0,
                theta[1 : self.N],
                np.zeros(self.n),
                np.zeros(self.n),
                0.0,
                0.0,
                loads=(0.0, 0.0, 0.0, 0.0),
            )
        x = self.arch_rest()
        n = self.n
        return self._state(
            0.0, x[:n], np.zeros(n), np.zeros(n), x[n], x[n + 1], loads=(0.0, 0.0, 0.0, 0.0)
        )

    def arch_rest(self) -> np.ndarray:
        """(theta_1..theta_{N-1}, P, Q) of the pre-buckled arch from the S.M.'s mode-1 guess."""
        chi = self.problem.end_shortening
        if not 0.0 < chi < 1.0:
            raise ValueError(f"arch needs end_shortening in (0, 1), got {chi!r}")
        Su = self.S[1 : self.N]
        x0 = np.concatenate([2.0 * np.sqrt(chi) * np.sin(2.0 * np.pi * Su), [-4 * np.pi**2, 0]])
        return self.solve_static(x0, loads=(0.0, 0.0))

    # --------------------------------------------------------------------------- solve
    def solve(self, output_times, resume: dict | None = None):
        """Yield (k, T, RodState) for each requested time (ascending, in [0, duration]).

        ``resume``: a :meth:`checkpoint` taken after output k of a run with the same problem,
        discretization and output times; outputs k + 1, ... follow. Radau restarts there from
        the checkpointed state (its step-size history is not kept), so the continued run agrees
        with the uninterrupted one to the integration tolerance, not bit for bit.
        """
        times = np.asarray(output_times, dtype=float).ravel()
        if times.size == 0:
            return
        if (
            np.any(np.diff(times) < 0)
            or times[0] < 0
            or times[-1] > self.problem.duration * (1 + 1e-12) + 1e-12
        ):
            raise ValueError("output_times must be ascending and in [0, problem.duration]")
        if resume is not None:
            self._check_resume(resume, times)
        self._ck = None
        self._nrhs = self._njev = self._nlu = 0
        self.stats = initial_stats(MOL_STATS)
        t_start = time.perf_counter()
        self._paused = 0.0
        try:
            if self.problem.inertia:
                yield from self._solve_dynamic(times, t_start, resume)
            else:
                yield from self._solve_quasistatic(times, t_start, resume)
        finally:
            self._update_stats(t_start)

    def _update_stats(self, t_start):
        st = self.stats
        st["wall_time"] = time.perf_counter() - t_start - self._paused
        if not self.problem.inertia:
            st["rhs_evaluations"] = self._nrhs
            st["jacobian_evaluations"] = self._njev
            st["lu_decompositions"] = self._nlu

    def _rest_x(self):
        n = self.n
        if self.arch:
            x = self.arch_rest()
            return x[:n], x
        _, _, theta = natural_shape(self.problem.kappa0, self.S)
        return theta[1 : self.N], theta[1 : self.N].copy()

    # --------------------------------------------------------------------- checkpoints
    def checkpoint(self) -> dict:
        """The state after the latest yielded output (``np.savez``-able), for ``resume``."""
        if self._ck is None:
            raise RuntimeError("checkpoint(): no output has been yielded yet")
        k, T, y = self._ck
        return {"solver": "mol", "elements": self.N, "k": k, "T": T, "y": np.array(y)}

    def _check_resume(self, ck, times):
        n = int(ck["elements"]) if str(ck.get("solver")) == "mol" else self.N
        check_resume(
            ck, "mol", times, None if n == self.N else f"has N = {n}, this solver {self.N}"
        )

    def _solve_dynamic(self, times, t_start, resume=None):
        n = self.n
        th0, _ = self._rest_x()
        y = np.concatenate([th0, np.zeros(n)])
        T_end = float(times[-1])
        t0, k = 0.0, 0
        if resume is not None:
            y = np.array(resume["y"], dtype=float)
            t0, k = float(resume["T"]), int(resume["k"]) + 1
        bps = sorted(b for b in self.problem.breakpoints if t0 < b < T_end)
        edges = [t0] + bps + [T_end]
        st = self.stats
        st["segments"] = []
        while k < times.size and times[k] <= 0.0:
            yield from self._yield((k, float(times[k]), self._dynamic_state(k, 0.0, y)))
            k += 1
        for t1 in edges[1:]:
            if t1 <= t0:
                continue
            st["segments"].append(t1)
            try:
                solver = Radau(self._fun, t0, y, t1, rtol=self.rtol, atol=self.atol, jac=self._jac)
            except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
                raise SolverError(
                    "Radau could not start", step=st["steps"], T=t0, reason=str(exc)
                ) from exc
            k = yield from self._segment(solver, t1, times, k, t_start)
            y = solver.y.copy()
            t0 = t1

    def _dynamic_state(self, k: int, T: float, y: np.ndarray) -> RodState:
        """The state of output k at T from Radau's (theta, v) ``y`` (also the checkpoint's)."""
        n = self.n
        self._ck = (k, T, y)
        a, P, Q = self.accelerations(T, y[:n], y[n:])
        return self._state(T, y[:n], y[n:], a, P, Q)

    def _segment(self, solver, t1: float, times, k: int, t_start: float):
        """Radau's steps to the segment's end t1, with the outputs in it; the next output."""
        st = self.stats
        base = dict(st)
        while solver.status == "running":
            try:
                msg = solver.step()
            except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
                raise SolverError(
                    "Radau failed",
                    step=st["steps"],
                    T=solver.t,
                    reason=f"{type(exc).__name__}: {exc}",
                ) from exc
            if solver.status == "failed":
                self._radau_stats(st, base, solver, t_start)
                raise SolverError("Radau failed", step=st["steps"], T=solver.t, reason=msg)
            st["steps"] += 1
            self.callbacks.step(st["steps"], solver.t, solver.t - solver.t_old, self)
            sol = None
            while k < times.size and times[k] <= solver.t:
                if times[k] == solver.t or solver.t == t1 and times[k] >= t1:
                    yy = solver.y
                else:
                    if sol is None:
                        sol = solver.dense_output()
                    yy = sol(times[k])
                T = float(times[k])
                yield from self._yield((k, T, self._dynamic_state(k, T, yy)))
                k += 1
            self._radau_stats(st, base, solver, t_start)
        return k

    def _radau_stats(self, st, base, solver, t_start):
        st["rhs_evaluations"] = base["rhs_evaluations"] + solver.nfev
        st["jacobian_evaluations"] = base["jacobian_evaluations"] + solver.njev
        st["lu_decompositions"] = base["lu_decompositions"] + solver.nlu
        st["wall_time"] = time.perf_counter() - t_start - self._paused

    def _yield(self, item):
        """Tell the callbacks, then yield one output (the caller's time is not solver time)."""
        self.callbacks.output(*item)
        t0 = time.perf_counter()
        yield item
        self._paused += time.perf_counter() - t0

    def _solve_quasistatic(self, times, t_start, resume=None):
        n = self.n
        _, x = self._rest_x()
        L_prev: tuple[float, ...] = (0.0, 0.0)
        T_prev, k0 = 0.0, 0
        if resume is not None:
            x = np.array(resume["y"], dtype=float)
            T_prev, k0 = float(resume["T"]), int(resume["k"]) + 1
            L_prev = tuple(self.problem.loads(T_prev)[:2])
        for k in range(k0, times.size):
            T = float(times[k])
            x = self._continue_static(x, L_prev, T_prev, T)
            self.callbacks.step(self.stats["steps"], T, T - T_prev, self)
            C, E, _ = self.problem.loads(T)
            T_prev, L_prev = T, (C, E)
            P, Q = (x[n], x[n + 1]) if self.arch else (0.0, 0.0)
            state = self._state(T, x[:n], np.zeros(n), np.zeros(n), P, Q, loads=(C, E, 0.0, 0.0))
            self._update_stats(t_start)
            self._ck = (k, T, x.copy())
            yield from self._yield((k, T, state))

    #: quasi-static continuation: largest accepted change of theta per load step (rad) and
    #: largest number of Newton iterations; a larger step is bisected, so that Newton cannot jump
    #: from the connected branch to another one past a (unfolded) pitchfork.
    qs_max_dtheta = 0.05
    qs_max_newton = 8
    qs_max_substeps = 20000

    def _continue_static(self, x, L_prev, Ta, Tb):
        """Static solution at Tb continued from x (in equilibrium under loads L_prev at Ta).

        Path s in [0, 1]: T(s) = Ta + s (Tb - Ta),
        loads (C, E)(T(s)) + (1 - s)(L_prev - (C, E)(Ta)), i.e. the loading program, plus a
        linear homotopy from whatever x was in equilibrium with (the rest state at C = E = 0
        before the first output). Adaptive steps in s.
        """
        n = self.n
        La = np.asarray(self.problem.loads(Ta)[:2], dtype=float)
        jump = np.asarray(L_prev, dtype=float) - La

        def loads(sv):
            Ts = Tb if sv >= 1.0 else Ta + sv * (Tb - Ta)
            return tuple(np.asarray(self.problem.loads(Ts)[:2]) + (1.0 - sv) * jump), Ts

        sv, ds, subs = 0.0, 1.0, 0
        while sv < 1.0:
            sn = min(sv + ds, 1.0)
            Ls, Ts = loads(sn)
            err = None
            try:
                xn = self.solve_static(x, T=Ts, loads=Ls)
                its, lam_min = self._last_newton
                ok = (
                    its <= self.qs_max_newton
                    and lam_min == 1.0
                    and np.abs(xn[:n] - x[:n]).max() <= self.qs_max_dtheta
                )
            except SolverError as exc:
                ok, err = False, exc
            subs += 1
            if ok:
                x, sv = xn, sn
                ds *= 2.0
                self.stats["steps"] += 1
            else:
                self.stats["rejected_steps"] += 1
                ds *= 0.5
                if ds < 1e-10 or subs > self.qs_max_substeps:
                    raise SolverError(
                        "quasi-static continuation failed",
                        T=Ts,
                        reason=str(err) if err else "load step too small",
                    )
        return x
