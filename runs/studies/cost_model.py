"""A cost model for accuracy on demand that picks the method too: integrator, mesh and step.

    python -m runs.studies.cost_model --calibrate [--specimen NAME ...] [--out DIR]
    python -m runs.studies.cost_model --fit DIR/calibration.csv [...] [--estimate-factor ga=1.0]
    python -m runs.studies.cost_model --holdout [--accuracy 1e-3 ...] [--out DIR]
    python -m runs.studies.cost_model --choose 1e-4 --scene cantilever_straight [--set ...]

The model (pure python, :func:`choose`; :data:`FAMILIES` holds the fitted constants) predicts,
for a cantilever's target max |dYm| over the run, each family's cheapest discretization and its
cost, and picks the cheapest family:

- error: e(N, h) = A r^k (h / t*)^p + B N^-4 (N even: Ym at a vertex, order 4 of P2), the
  temporal part per family (orders p fitted in the targets' range: 1.87, 2.29 and 2.73 for
  generalized-alpha, radau3 and radau5, below the nominal 2, 3, 4 where the abrupt jerks' ringing
  is not yet resolved; adaptive generalized-alpha e = A r^k tol^(p/3)), the
  spatial part shared. r = t* / t_j (:func:`excitation`): the largest error of these protocols
  is the ringing the pre-load's jerk (duration t_j) excites, larger the more abrupt the jerk is
  for the rod; k is fitted across the calibration specimens, A and B are the largest values
  measured on them (the upper envelope, so that a pick meets its target on the first try);
- cost (CPU seconds): set-up s0 + s1 N, then per step c0 + c1 N (adaptive: the steps the
  tolerance takes, n = D / t* * k tol^(-1/3)), per output row r0 + r1 N, and the error
  estimate's companions as a multiple of the steps' cost (``estimate_factor``: measured by
  ``runs.studies.cheap_estimate``);
- the choice: for every even N (multiples of 4 as ``runs.accuracy`` makes them) the step that
  spends the target less the mesh's part (times ``SAFETY``), the cheapest (N, h) per family, the
  cheapest family. Arches are not modelled: their snap needs the adaptive generalized-alpha of
  the scene (``runs.accuracy.initial_choice``), and :func:`choose` refuses them.

Calibration (``--calibrate``): on each calibration specimen (the shipped cantilevers, others of
``runs.studies.estimate_check`` and :data:`CALIBRATION_OWN`, of other jerk times), a reference
(radau5, 48 elements, at min(0.05 t*, 5 ms); its own convergence against 32 elements at 1.5
times the step is printed), each family's step ladder at 32
elements, a mesh ladder (radau5 at 0.05 t*) and, on the first specimen, a cost ladder in N
(4 to 64) of every family; every run as the runner makes it without files (set-up, steps, a
full output per row), its CPU time split into set-up and solve. ``--fit`` fits the constants
and prints them as :data:`FAMILIES`. ``--holdout`` runs, on specimens held out of the
calibration (:data:`HOLDOUT`), each family's choice and the pick, against each specimen's
reference: whether the pick meets the target on the first try and is the cheapest family that
meets it. Each family's choice runs as the default path would (:func:`run_and_estimate`: the
run and its estimate, both CPU-timed; the estimate's max |dYm| is compared with the true
error too).
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path

SAFETY = 0.8
"""The pick aims at this fraction of the target (as ``runs.estimate.SAFETY``)."""

SPACE_ORDER = 4
"""Ym at a vertex of P2 (N even)."""


@dataclass(frozen=True)
class Family:
    """One way of integrating in time, with its fitted error and cost constants.

    Attributes:
        name: the family's name; integrator: ``discretization.integrator``; adaptive: steps.
        p: the temporal order of max |dYm| in the step (adaptive: in tol^(1/3)).
        A: e_time = A (h / t*)^p (adaptive: A tol^(p / 3)).
        steps_k: adaptive only: steps per t* = steps_k tol^(-1/3).
        setup: (s0, s1): set-up CPU [s] = s0 + s1 N.
        step: (c0, c1): CPU per step [s] = c0 + c1 N.
        row: (r0, r1): CPU per output row [s] = r0 + r1 N.
        estimate_factor: the error estimate's companions, CPU over the run's steps' CPU.
        k: A grows like (t* / t_j)^k, t_j the protocol's jerk time (:func:`excitation`).
    """

    name: str
    integrator: str
    adaptive: bool
    p: float
    A: float
    setup: tuple[float, float]
    step: tuple[float, float]
    row: tuple[float, float]
    estimate_factor: float
    steps_k: float = 0.0
    k: float = 0.0


@dataclass(frozen=True)
class Choice:
    """What :func:`choose` picks: the keys to run and what it predicts.

    Attributes:
        family: the family's name; integrator, adaptive: its keys.
        elements: N; time_step: the step [s] (adaptive: the first step); tolerance: adaptive.
        predicted_error: max |dYm| predicted; predicted_cost: CPU [s] of the run (and of its
            estimate, if asked).
    """

    family: str
    integrator: str
    adaptive: bool
    elements: int
    time_step: float
    tolerance: float | None
    predicted_error: float
    predicted_cost: float


# fitted by ``python -m runs.studies.cost_model --calibrate`` then ``--fit DIR/calibration.csv
# --estimate-factor ga=1.0 --estimate-factor radau3=3.5 --estimate-factor radau5=3.5
# --estimate-factor ga_adaptive=1.0`` on the 9 calibration specimens (319 runs; CPU times on the
# shared 2-core machine at a load of 8-16, which inflates them about 2x evenly); the estimate
# factors are the companions' steps of the lean schemes (``runs.studies.cheap_estimate``:
# generalized-alpha's coarse pair at 2 dt, 0.5 + 0.5 of the run's steps; Radau's finer scheme,
# 2 + 1 + 0.5)
B_SPACE = 0.08370
"""e_space = B_SPACE N^-4 (the largest of the calibration's meshes 8-16; median 0.0384)."""

FAMILIES = (
    Family("ga", "generalized-alpha", False, 1.865, 0.3576, (0.03394, 5.8e-6), (6.363e-4, 0.0),
           (6.167e-5, 3.041e-6), 1.0, k=1.39),
    Family("radau3", "radau3", False, 2.29, 0.128, (0.04662, 4.05e-5), (8.973e-4, 0.0),
           (6.167e-5, 3.041e-6), 3.5, k=1.19),
    Family("radau5", "radau5", False, 2.73, 0.02647, (0.05448, 7.47e-4), (1.129e-3, 1.00e-5),
           (6.167e-5, 3.041e-6), 3.5, k=1.34),
    Family("ga_adaptive", "generalized-alpha", True, 1.665, 0.6265, (0.03403, 2.67e-4),
           (9.354e-4, 2.5e-6), (6.167e-5, 3.041e-6), 1.0, 0.5126, k=0.16),
)  # fmt: skip
"""The fitted families (negative cost slopes, within the fit's noise, set to 0)."""


ELEMENTS = tuple(range(8, 68, 4))
"""The meshes the choice considers (multiples of 4, as ``runs.accuracy`` chooses them; at
least 8, so that the estimate's companion at N / 2 has 4 elements, where the spatial error
is measured in its asymptotic range: 1.8e-4 at 4 elements, 9.9e-6 at 8 on the straight
cantilever, a factor 18 for 2^4 = 16)."""


R_UNMODELLED = 4.0
"""The excitation ratio assumed where the loading has no jerk time (a constant Omega switched
on at once, a tabulated program): about the largest calibrated."""


def excitation(t_star: float, loading) -> float:
    """The ratio r = t* / t_j of a protocol (``loading``: a ``runs.scene.Loading``).

    Other loadings: :data:`R_UNMODELLED`.
    """
    if getattr(loading, "kind", None) == "protocol" and loading.jerk_time > 0:
        return t_star / loading.jerk_time
    return R_UNMODELLED


def family_choice(
    fam: Family,
    target: float,
    t_star: float,
    duration: float,
    rows: int,
    estimate: bool = True,
    space: float = B_SPACE,
    excitation_ratio: float = 1.0,
) -> Choice | None:
    """The cheapest (N, h) of one family for ``target`` (None: no mesh leaves a time budget).

    Args:
        fam: the family.
        target: max |dYm| over the run.
        t_star: the scene's t* [s].
        duration: its protocol's duration [s].
        rows: output rows of the run.
        estimate: add the estimate's companions to the cost.
        space: B of the spatial part.
        excitation_ratio: r = t* / t_j of the scene (:func:`excitation`).
    """
    best = None
    aim = SAFETY * target
    A = fam.A * excitation_ratio**fam.k
    for n in ELEMENTS:
        e_s = space * n**-SPACE_ORDER
        budget = aim - e_s
        if budget <= 0.0:
            continue
        if fam.adaptive:
            tol = (budget / A) ** (3.0 / fam.p)
            steps = duration / t_star * fam.steps_k * tol ** (-1.0 / 3.0)
            h = 0.1 * t_star * (budget / A) ** (1.0 / fam.p)  # (the first step)
        else:
            tol = None
            h = t_star * (budget / A) ** (1.0 / fam.p)
            steps = math.ceil(duration / h)
        step_cpu = steps * (fam.step[0] + fam.step[1] * n)
        cost = (
            fam.setup[0]
            + fam.setup[1] * n
            + step_cpu
            + rows * (fam.row[0] + fam.row[1] * n)
            + (fam.estimate_factor * step_cpu if estimate else 0.0)
        )
        c = Choice(fam.name, fam.integrator, fam.adaptive, n, h, tol, e_s + budget, cost)
        if best is None or c.predicted_cost < best.predicted_cost:
            best = c
    return best


def choose(
    target: float,
    scene_kind: str = "cantilever",
    t_star: float = 0.1,
    duration: float = 5.0,
    rows: int = 2500,
    families: tuple[Family, ...] = FAMILIES,
    estimate: bool = True,
    space: float = B_SPACE,
    excitation_ratio: float = 1.0,
) -> Choice:
    """The cheapest family and its discretization for a target max |dYm| (module docstring).

    Args:
        target: max |dYm| over the run.
        scene_kind: "cantilever" (modelled) or "arch" (not: the scene's adaptive
            generalized-alpha; ``runs.accuracy.initial_choice`` gives its keys).
        t_star: the scene's time scale t* [s].
        duration: its protocol's duration [s].
        rows: its output rows (duration / output.interval + 1).
        families: the candidates.
        estimate: count the error estimate's companions in the cost (the default path).
        space: B of the spatial part.
        excitation_ratio: r = t* / t_j (:func:`excitation`).

    Raises:
        ValueError: a target outside (0, 1), an unknown scene kind, no family can reach it.
    """
    if not (0.0 < target < 1.0):
        raise ValueError(f"target: {target!r} must lie in (0, 1)")
    if scene_kind == "arch":
        raise ValueError(
            "arches are not modelled: their snap needs the scene's adaptive generalized-alpha "
            "(runs.accuracy.initial_choice)"
        )
    if scene_kind != "cantilever":
        raise ValueError(f"scene_kind: {scene_kind!r}; allowed 'cantilever', 'arch'")
    picks = [
        family_choice(f, target, t_star, duration, rows, estimate, space, excitation_ratio)
        for f in families
    ]
    picks = [c for c in picks if c is not None]
    if not picks:
        raise ValueError(f"no family reaches max |dYm| = {target:g} within {ELEMENTS[-1]} elements")
    return min(picks, key=lambda c: c.predicted_cost)


# --- calibration (needs DOLFINx; the model above does not) ------------------------------------

CALIBRATION = [
    "straight",
    "curved_plus",
    "curved_minus",
    "tapered",
    "long_L60_h2_R500",
    "straight_alpha1.5",
]
"""Specimens of ``runs.studies.estimate_check`` the constants are fitted on."""


def _own(name: str, sets: list[str]):
    from runs.studies.estimate_check import LONG, Specimen

    return Specimen(name, "cantilever_straight", [*(LONG if "LONG" in sets else []),
                                                   *(s for s in sets if s != "LONG")])  # fmt: skip


CALIBRATION_OWN = {
    "cal_straight_jerk0.03": ["loading.jerk_time=0.03"],
    "cal_straight_jerk0.3": ["loading.jerk_time=0.3"],
    "cal_long_jerk0.05": ["LONG", "loading.jerk_time=0.05"],  # (estimate_check's LONG)
}
"""Calibration specimens of other jerk times (r = t* / t_j from 0.32 to 4)."""

HOLDOUT = [
    "own_short_L30_h1.6",
    "own_curved_kappa2_alpha3",
    "own_L70_h2.1_alpha12",
    "large_L80_h2.3_R700_kappa-2",
    "curved_kappa3_alpha8",
    "fast_alpha20_transient",
]
"""Specimens held out of the calibration (``runs.studies.cheap_estimate.OWN`` and others)."""

LADDERS = {
    "ga": ("generalized-alpha", False, (0.1, 0.07, 0.05, 0.035, 0.025, 0.0125)),
    "radau3": ("radau3", False, (0.4, 0.28, 0.2, 0.14, 0.1, 0.05)),
    "radau5": ("radau5", False, (1.0, 0.8, 0.6, 0.45, 0.35, 0.25, 0.15)),
    "ga_adaptive": ("generalized-alpha", True, (1e-3, 3e-4, 1e-4, 3e-5, 1e-5)),
}
"""Each family's ladder: steps in t* (adaptive: tolerances)."""

REFERENCE = (48, 0.05, 5e-3)
"""The reference: radau5, 48 elements, the step min(0.05 t*, 5 ms)."""
REFERENCE_CHECK = (32, 1.5)
"""Its check: 32 elements, 1.5 times the reference's step."""


def _reference_runs(sp: str, t_star: float) -> tuple[dict, dict, float]:
    """(reference, its check, the reference's step in t*)."""
    n, x, cap = REFERENCE
    x = min(x, cap / t_star)
    ref = timed_run(_scene(sp, _sets("radau5", False, n, x, t_star)))
    chk = timed_run(_scene(sp, _sets("radau5", False, REFERENCE_CHECK[0],
                                     REFERENCE_CHECK[1] * x, t_star)))  # fmt: skip
    return ref, chk, x


LADDER_ELEMENTS = 32
MESH_LADDER = (4, 8, 12, 16, 24)
MESH_LADDER_STEP = 0.05
COST_LADDER = (4, 8, 16, 32, 64)


def _scene(specimen: str, sets: list[str]):
    from runs.studies.cheap_estimate import BY_NAME
    from runs.studies.estimate_check import SCENES_DIR, load_scene

    sp = BY_NAME.get(specimen) or _own(specimen, CALIBRATION_OWN[specimen])
    return load_scene(
        SCENES_DIR / f"{sp.scene}.toml",
        [
            *sp.sets,
            *sets,
            "output.fields=['timeseries']",
            "discretization.error_estimate=false",
        ],
    )


def _sets(integrator: str, adaptive: bool, n: int, h_or_tol: float, t_star: float) -> list[str]:
    sets = [f"discretization.integrator='{integrator}'", f"discretization.elements={n}"]
    if adaptive:
        sets += [
            "discretization.adaptive=true",
            f"discretization.tolerance={h_or_tol}",
            f"discretization.time_step={0.005 * t_star}",
        ]
    else:
        sets += ["discretization.adaptive=false", f"discretization.time_step={h_or_tol * t_star}"]
    return sets


def timed_run(scene) -> dict:
    """One run as the runner makes it without files: Ym, CPU of set-up and solve, counts."""
    import numpy as np

    from runs.runner import _check_finite, _row, make_solver, output_schedule

    g, prog = scene.groups(), scene.program()
    L, R = scene.geometry.length, scene.geometry.radius
    t_out, _ = output_schedule(scene)
    c0 = time.process_time()
    solver = make_solver(scene, "fe")
    c1 = time.process_time()
    ym = []
    for k, T, state in solver.solve(t_out / g.t_star):
        _check_finite(state, k, float(T))
        ym.append(_row(g, prog, L, R, float(t_out[k]), T, state)["Ym"])
    c2 = time.process_time()
    return {
        "t": t_out,
        "Ym": np.asarray(ym),
        "setup_cpu": c1 - c0,
        "solve_cpu": c2 - c1,
        "steps": solver.stats["steps"],
        "rows": t_out.size,
    }


def _error(run: dict, ref: dict) -> float:
    import numpy as np

    return float(np.max(np.abs(run["Ym"] - np.interp(run["t"], ref["t"], ref["Ym"]))))


def calibrate(specimens: list[str], out: Path, cost_ladder: bool = True) -> list[dict]:
    """The calibration runs (module docstring), appended to ``out/calibration.csv``."""
    rows = []
    path = out / "calibration.csv"
    out.mkdir(parents=True, exist_ok=True)
    fields = [
        "specimen", "kind", "family", "elements", "h_or_tol", "error", "setup_cpu",
        "solve_cpu", "steps", "rows", "t_star", "duration", "excitation",
    ]  # fmt: skip
    new = not path.exists()
    with open(path, "a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        if new:
            w.writeheader()

        def record(sp, kind, fam, n, x, run, ref, t_star, dur):
            row = {
                "specimen": sp,
                "kind": kind,
                "family": fam,
                "elements": n,
                "h_or_tol": x,
                "error": _error(run, ref) if ref is not None else "",
                "setup_cpu": run["setup_cpu"],
                "solve_cpu": run["solve_cpu"],
                "steps": run["steps"],
                "rows": run["rows"],
                "t_star": t_star,
                "duration": dur,
                "excitation": r_exc,
            }
            w.writerow(row)
            fh.flush()
            rows.append(row)
            print(
                f"{sp:28s} {kind:9s} {fam:12s} N={n:3d} x={x:<8.4g} error {row['error']!s:>22s} "
                f"setup {run['setup_cpu']:.3f} solve {run['solve_cpu']:.3f} steps {run['steps']}",
                flush=True,
            )

        for i, sp in enumerate(specimens):
            base = _scene(sp, [])
            t_star, dur = base.groups().t_star, base.program().duration
            r_exc = excitation(t_star, base.loading)
            ref, chk, x_ref = _reference_runs(sp, t_star)
            record(sp, "reference", "radau5", REFERENCE[0], x_ref, ref, None, t_star, dur)
            record(sp, "ref_check", "radau5", REFERENCE_CHECK[0], REFERENCE_CHECK[1] * x_ref,
                   chk, ref, t_star, dur)  # fmt: skip
            for fam, (integ, adaptive, xs) in LADDERS.items():
                for x in xs:
                    run = timed_run(_scene(sp, _sets(integ, adaptive, LADDER_ELEMENTS, x, t_star)))
                    record(sp, "time", fam, LADDER_ELEMENTS, x, run, ref, t_star, dur)
            for n in MESH_LADDER:
                run = timed_run(_scene(sp, _sets("radau5", False, n, MESH_LADDER_STEP, t_star)))
                record(sp, "space", "radau5", n, MESH_LADDER_STEP, run, ref, t_star, dur)
            if cost_ladder and i == 0:
                for fam, (integ, adaptive, xs) in LADDERS.items():
                    x = xs[len(xs) // 2]
                    for n in COST_LADDER:
                        run = timed_run(_scene(sp, _sets(integ, adaptive, n, x, t_star)))
                        record(sp, "cost", fam, n, x, run, ref, t_star, dur)
    return rows


def _read(paths: list[Path]) -> list[dict]:
    rows = []
    for path in paths:
        with open(path, newline="") as fh:
            rows += list(csv.DictReader(fh))
    ratio = {}
    for r in rows:
        for k in ("elements", "steps", "rows"):
            r[k] = int(r[k])
        for k in ("h_or_tol", "setup_cpu", "solve_cpu", "t_star", "duration"):
            r[k] = float(r[k])
        r["error"] = float(r["error"]) if r["error"] not in ("", None) else None
        if r.get("excitation") in ("", None):  # (files written before the column)
            sp = r["specimen"]
            if sp not in ratio:
                ratio[sp] = excitation(r["t_star"], _scene(sp, []).loading)
            r["excitation"] = ratio[sp]
        r["excitation"] = float(r["excitation"])
    return rows


FIT_RANGE = (5e-5, 5e-3)
"""Errors the constants are fitted on: the targets' range, above the references' own error
(their checks differ from them by up to 3e-5 on the abrupt jerks)."""

SPACE_FIT_ELEMENTS = (8, 12, 16)


def fit(rows: list[dict], estimate_factor: dict[str, float]) -> tuple[float, tuple]:
    """(B_SPACE, FAMILIES) from the calibration rows (module docstring).

    Temporal part: per family, the order p_eff of a least-squares line through log e against
    log x (x = h / t*, or the tolerance) of every calibration point whose error lies in
    :data:`FIT_RANGE` (on the way into the asymptotic range, or to a plateau, the error falls
    slower than the nominal order), and A the largest e / x^p_eff of those points (the upper
    envelope: a pick meets its target on every calibration specimen). Spatial part: the
    largest e N^4 of the mesh ladder. Costs: one least-squares fit over every run, CPU of the
    solve = steps (c0 + c1 N) per family + rows (r0 + r1 N) shared; set-up s0 + s1 N per family.
    """
    import numpy as np

    lo, hi = FIT_RANGE
    # the mesh ladder's errors less its finest mesh's (the floor: the ladder's own time error,
    # which on the abrupt jerks is not below the finer meshes' spatial error)
    space = []
    for sp in sorted({r["specimen"] for r in rows if r["kind"] == "space"}):
        ladder = {r["elements"]: r["error"] for r in rows if r["kind"] == "space" and
                  r["specimen"] == sp}  # fmt: skip
        floor = ladder[max(ladder)]
        space += [
            (e - floor) * n**SPACE_ORDER
            for n, e in ladder.items()
            if n in SPACE_FIT_ELEMENTS and e > floor
        ]
    B = max(space)
    print(f"B_SPACE: max of {len(space)} = {B:.4g} (median {np.median(space):.4g})")
    names = list(LADDERS)
    # the costs, jointly: per family c0, c1; shared r0, r1
    runs_ = [r for r in rows if r["family"] in LADDERS]
    M = np.zeros((len(runs_), 2 * len(names) + 2))
    y = np.array([r["solve_cpu"] for r in runs_])
    for i, r in enumerate(runs_):
        j = names.index(r["family"])
        M[i, 2 * j], M[i, 2 * j + 1] = r["steps"], r["steps"] * r["elements"]
        M[i, -2], M[i, -1] = r["rows"], r["rows"] * r["elements"]
    coef = np.linalg.lstsq(M, y, rcond=None)[0]
    rel = np.abs(M @ coef - y) / y
    r0, r1 = float(coef[-2]), float(coef[-1])
    print(
        f"rows: {r0:.3g} + {r1:.3g} N s each (solve CPU fit within {100 * np.median(rel):.0f} % "
        f"median, {100 * np.percentile(rel, 90):.0f} % at the 90th percentile, of {len(y)} runs)"
    )
    fams = []
    for j, (name, (integ, adaptive, _)) in enumerate(LADDERS.items()):
        mine = [r for r in rows if r["family"] == name]
        pts = []
        for r in mine:
            if r["kind"] != "time" or r["error"] is None:
                continue
            e_t = r["error"] - B * r["elements"] ** -SPACE_ORDER
            if lo <= r["error"] <= hi and e_t > 0:
                pts.append((r["h_or_tol"], e_t, r["specimen"], r["excitation"]))
        # log e = log A + k log r + p log x: the order within each specimen (its own
        # intercept), then k from the specimens' intercepts, A the upper envelope
        sps = sorted({sp for _, _, sp, _ in pts})
        X = np.zeros((len(pts), len(sps) + 1))
        for i, (x, _, sp, _) in enumerate(pts):
            X[i, 0], X[i, 1 + sps.index(sp)] = math.log(x), 1.0
        le = np.log([e for _, e, _, _ in pts])
        sol = np.linalg.lstsq(X, le, rcond=None)[0]
        p_eff, icpt = float(sol[0]), sol[1:]
        lr = np.log([next(r for _, _, s_, r in pts if s_ == sp) for sp in sps])
        k = float(np.polyfit(lr, icpt, 1)[0]) if np.ptp(lr) > 0 else 0.0
        A_all = [(e / (x**p_eff * r**k), sp, x) for x, e, sp, r in pts]
        A, sp, x = max(A_all)
        nominal = {"ga": 2.0, "radau3": 3.0, "radau5": 4.0, "ga_adaptive": 2.0 / 3.0}[name]
        print(
            f"{name}: order {p_eff:.2f} (nominal {nominal:.3g}), k {k:.2f}, A {A:.4g} (largest: "
            f"{sp}, {x:g}; median {np.median([a for a, _, _ in A_all]):.4g} of {len(pts)} "
            f"points on {len(sps)} specimens)"
        )
        N = np.array([r["elements"] for r in mine], float)
        su = np.array([r["setup_cpu"] for r in mine])
        s0, s1 = np.linalg.lstsq(np.column_stack([np.ones_like(N), N]), su, rcond=None)[0]
        c0, c1 = float(coef[2 * j]), float(coef[2 * j + 1])
        print(f"  set-up {s0:.4g} + {s1:.3g} N s; step {c0:.4g} + {c1:.3g} N s")
        steps_k = 0.0
        if adaptive:
            ks = [
                r["steps"] / (r["duration"] / r["t_star"]) * r["h_or_tol"] ** (1.0 / 3.0)
                for r in mine
                if r["kind"] == "time"
            ]
            steps_k = float(np.median(ks))
            print(f"  steps per t* = {steps_k:.4g} tol^(-1/3) (median of {len(ks)})")
        # (adaptive: e = A tol^(p_eff); Family keeps p as the exponent of tol^(p / 3))
        p = 3.0 * p_eff if adaptive else p_eff
        fams.append(
            Family(
                name,
                integ,
                adaptive,
                p,
                float(A),
                (float(s0), float(s1)),
                (c0, c1),
                (r0, r1),
                estimate_factor.get(name, 1.0),
                steps_k,
                k,
            )
        )
    return B, tuple(fams)


def run_and_estimate(scene) -> dict:
    """The run as the default path makes it (no files) and its estimate, each CPU-timed.

    The run: ``runs.runner.solve_columns`` (set-up, steps, rows). The estimate: fixed steps,
    the lean scheme of ``runs.studies.cheap_estimate.PROTOTYPE_SCHEMES`` (companions that
    compute Ym only); adaptive steps, today's companions (``runs.runner.companion_step``).
    """
    from dataclasses import replace

    from postprocess.metrics import classify_onset, onset
    from runs.runner import companion_step, solve_columns
    from runs.studies import cheap_estimate as ce

    c0 = time.process_time()
    cols = solve_columns(scene, "fe")
    c1 = time.process_time()
    summary = {**onset(cols), "onset": classify_onset(cols)["onset"]}
    d = scene.discretization
    if d.adaptive:
        sc = replace(scene, discretization=replace(d, error_estimate=True))
        e = companion_step(sc, "fe", cols, summary)["estimate"]
    else:
        scheme = ce.SCHEMES[ce.PROTOTYPE_SCHEMES[d.integrator]]
        e = ce.run_scheme(scene, cols, summary, scheme, ce._solver(scene))["estimate"]
    c2 = time.process_time()
    return {"t": cols["t"], "Ym": cols["Ym"], "run_cpu": c1 - c0, "estimate_cpu": c2 - c1,
            "estimate": e}  # fmt: skip


def _scene_numbers(scene) -> tuple[float, float, int]:
    from runs.runner import output_schedule

    return scene.groups().t_star, scene.program().duration, output_schedule(scene)[0].size


def holdout(
    specimens: list[str], accuracies: list[float], families: tuple, space: float, out: Path
) -> list[dict]:
    """Each family's choice and the pick on held-out specimens, against their references."""
    rows = []
    for sp in specimens:
        base = _scene(sp, [])
        t_star, dur, n_rows = _scene_numbers(base)
        ref, chk, x_ref = _reference_runs(sp, t_star)
        r = excitation(t_star, base.loading)
        print(
            f"{sp}: t* = {t_star:.4g} s, r = {r:.3g}; reference (48 el., {x_ref:.3g} t*) within "
            f"{_error(chk, ref):.2g} of its check"
        )
        for acc in accuracies:
            picks = {}
            for fam in families:
                c = family_choice(fam, acc, t_star, dur, n_rows, space=space, excitation_ratio=r)
                if c is None:
                    continue
                x = c.tolerance if fam.adaptive else c.time_step / t_star
                run = run_and_estimate(
                    _scene(sp, _sets(fam.integrator, fam.adaptive, c.elements, x, t_star))
                )
                err = _error(run, ref)
                cost = run["run_cpu"] + run["estimate_cpu"]  # (what the default path pays)
                est = run["estimate"].get("max_dYm")
                picks[fam.name] = (c, err, cost)
                rows.append(
                    {
                        "specimen": sp,
                        "accuracy": acc,
                        "family": fam.name,
                        "elements": c.elements,
                        "h_over_tstar": c.time_step / t_star,
                        "tolerance": c.tolerance,
                        "predicted_error": c.predicted_error,
                        "error": err,
                        "met": err <= acc,
                        "predicted_cost": c.predicted_cost,
                        "cost": cost,
                        "run_cpu": run["run_cpu"],
                        "estimate_cpu": run["estimate_cpu"],
                        "estimated_error": est,
                    }
                )
                ratio = f"{est / err:5.2f}" if est is not None and err > 0 else "  -  "
                print(
                    f"  {acc:7.0e} {fam.name:12s} N={c.elements:3d} h={c.time_step / t_star:7.4f} "
                    f"t* error {err:9.3g} (pred {c.predicted_error:9.3g}, est/true {ratio}) "
                    f"{'met' if err <= acc else 'MISSED':6s} cost {cost:7.3f} = run "
                    f"{run['run_cpu']:.3f} + estimate {run['estimate_cpu']:.3f} "
                    f"(pred {c.predicted_cost:7.3f})",
                    flush=True,
                )
            pick = min(picks, key=lambda f: picks[f][0].predicted_cost)
            met = {f: v for f, v in picks.items() if v[1] <= acc}
            cheapest = min(met, key=lambda f: met[f][2]) if met else None
            print(
                f"  -> pick {pick}: {'met' if pick in met else 'MISSED'} on the first try; "
                f"cheapest family that met it: {cheapest}"
                + (
                    f" ({met[cheapest][2]:.3f} against the pick's {picks[pick][2]:.3f})"
                    if cheapest not in (None, pick)
                    else ""
                ),
                flush=True,
            )
            rows.append(
                {"specimen": sp, "accuracy": acc, "family": "PICK:" + pick,
                 "met": pick in met, "cheapest": cheapest}
            )  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    from postprocess.io import write_csv

    cols = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k)
                  if k in rows[0] else 99)  # fmt: skip
    write_csv(out / "holdout.csv", cols, rows)
    return rows


def main(argv=None):
    """Run the calibration, the fit, the held-out check or a choice (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibrate", action="store_true")
    ap.add_argument("--fit", type=Path, nargs="+", help="calibration.csv files: fit the constants")
    ap.add_argument("--holdout", action="store_true")
    ap.add_argument("--choose", type=float, help="a target: print the choice for --scene")
    ap.add_argument("--scene", default="cantilever_straight")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--specimen", action="append")
    ap.add_argument("--accuracy", type=float, action="append")
    ap.add_argument(
        "--estimate-factor",
        action="append",
        default=[],
        metavar="FAMILY=X",
        help="companions' CPU over the run's steps' (runs.studies.cheap_estimate), e.g. ga=0.5",
    )
    ap.add_argument("--out", type=Path, default=Path("results/cost_model"))
    args = ap.parse_args(argv)
    factors = {f.name: f.estimate_factor for f in FAMILIES}
    factors.update({k: float(v) for k, v in (s.split("=") for s in args.estimate_factor)})
    families, space = FAMILIES, B_SPACE
    if args.calibrate:
        calibrate(args.specimen or [*CALIBRATION, *CALIBRATION_OWN], args.out)
    if args.fit is not None:
        space, families = fit(_read(args.fit), factors)
        print(f"B_SPACE = {space!r}\nFAMILIES = (")
        for f in families:
            print(f"    {f!r},")
        print(")")
    if args.holdout:
        holdout(args.specimen or HOLDOUT, args.accuracy or [1e-3, 1e-4], families, space, args.out)
    if args.choose is not None:
        from runs.scene import load_scene, resolve_scene_path

        scene = load_scene(resolve_scene_path(args.scene), args.set)
        t_star, dur, n_rows = _scene_numbers(scene)
        r = excitation(t_star, scene.loading)
        for f in families:
            print(family_choice(f, args.choose, t_star, dur, n_rows, space=space,
                                excitation_ratio=r))  # fmt: skip
        kind = scene.support.kind
        print(
            "pick:",
            choose(args.choose, kind, t_star, dur, n_rows, families, space=space,
                   excitation_ratio=r),
        )  # fmt: skip


if __name__ == "__main__":
    main()
