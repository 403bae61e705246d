"""The fit of the cost model's constants (``runs.scene.cost_model``) to calibration runs.

    python -m runs.studies.cost_model --fit DIR/calibration.csv [...] [--estimate-factor ga=1.0]

The calibration runs are ``runs.studies.cost_model --calibrate``'s; :func:`fit` returns the
constants as ``runs.scene.cost_model`` declares them, and the command prints them in its form.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from runs.scene.cost_model import SPACE_ORDER, Family

FIT_RANGE = (5e-5, 5e-3)
"""Errors the constants are fitted on: the targets' range, above the references' own error
(their checks differ from them by up to 3e-5 on the abrupt jerks)."""

SPACE_FIT_ELEMENTS = (8, 12, 16)
"""The mesh ladder's meshes B is fitted on."""

NOMINAL = {"ga": 2.0, "radau3": 3.0, "radau5": 4.0}
"""The families' nominal orders (printed beside the fitted ones)."""


def read(paths: list[Path]) -> list[dict]:
    """The rows of calibration.csv files, typed."""
    rows = []
    for path in paths:
        with open(path, newline="") as fh:
            rows += list(csv.DictReader(fh))
    for r in rows:
        for k in ("elements", "steps", "rows"):
            r[k] = int(r[k])
        for k in ("h", "setup_cpu", "solve_cpu", "t_star", "duration", "excitation"):
            r[k] = float(r[k])
        r["error"] = float(r["error"]) if r["error"] not in ("", None) else None
    return rows


def space_constant(rows: list[dict]) -> float:
    """B: the largest (e - e_finest) N^4 of the mesh ladders (the finest: the ladder's floor).

    The floor is the ladder's own time error, which on the abrupt jerks is not below the finer
    meshes' spatial error.
    """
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
    return B


def cost_coefficients(rows: list[dict], names: list[str]) -> tuple[np.ndarray, tuple]:
    """Per family (c0, c1) of a step and the shared (r0, r1) of a row, jointly least-squares.

    Solve CPU = steps (c0 + c1 N) + rows (r0 + r1 N).
    """
    runs_ = [r for r in rows if r["family"] in names and r["kind"] != "reference"]
    M = np.zeros((len(runs_), 2 * len(names) + 2))
    y = np.array([r["solve_cpu"] for r in runs_])
    for i, r in enumerate(runs_):
        j = names.index(r["family"])
        M[i, 2 * j], M[i, 2 * j + 1] = r["steps"], r["steps"] * r["elements"]
        M[i, -2], M[i, -1] = r["rows"], r["rows"] * r["elements"]
    coef = np.maximum(np.linalg.lstsq(M, y, rcond=None)[0], 0.0)  # (slopes in the noise: 0)
    rel = np.abs(M @ coef - y) / y
    print(
        f"rows: {coef[-2]:.3g} + {coef[-1]:.3g} N s each (solve CPU fit within "
        f"{100 * np.median(rel):.0f} % median, {100 * np.percentile(rel, 90):.0f} % at the 90th "
        f"percentile, of {len(y)} runs)"
    )
    return coef, (float(coef[-2]), float(coef[-1]))


def error_constants(rows: list[dict], name: str, B: float) -> tuple[float, float, float]:
    """(p, k, A) of a family: log e = log A + k log r + p log x over :data:`FIT_RANGE`.

    The order within each specimen (its own intercept), then k from the specimens'
    intercepts against log r, A the upper envelope (a pick meets its target on every
    calibration specimen).
    """
    lo, hi = FIT_RANGE
    pts = []
    for r in rows:
        if r["family"] != name or r["kind"] != "time" or r["error"] is None:
            continue
        e_t = r["error"] - B * r["elements"] ** -SPACE_ORDER
        if lo <= r["error"] <= hi and e_t > 0:
            pts.append((r["h"] / r["t_star"], e_t, r["specimen"], r["excitation"]))
    sps = sorted({sp for _, _, sp, _ in pts})
    X = np.zeros((len(pts), len(sps) + 1))
    for i, (x, _, sp, _) in enumerate(pts):
        X[i, 0], X[i, 1 + sps.index(sp)] = math.log(x), 1.0
    sol = np.linalg.lstsq(X, np.log([e for _, e, _, _ in pts]), rcond=None)[0]
    p, icpt = float(sol[0]), sol[1:]
    lr = np.log([next(r for _, _, s_, r in pts if s_ == sp) for sp in sps])
    k = float(np.polyfit(lr, icpt, 1)[0]) if np.ptp(lr) > 0 else 0.0
    A_all = [(e / (x**p * r**k), sp, x) for x, e, sp, r in pts]
    A, sp, x = max(A_all)
    print(
        f"{name}: order {p:.2f} (nominal {NOMINAL[name]:.3g}), k {k:.2f}, A {A:.4g} (largest: "
        f"{sp}, {x:g} t*; median {np.median([a for a, _, _ in A_all]):.4g} of {len(pts)} points "
        f"on {len(sps)} specimens)"
    )
    return p, k, A


def fit(rows: list[dict], ladders: dict, estimate_factor: dict[str, float]):
    """(B_SPACE, FAMILIES) from the calibration rows.

    ``ladders``: {family: (integrator, steps in t*)} (the longest is the family's h_max).
    """
    B = space_constant(rows)
    names = list(ladders)
    coef, row = cost_coefficients(rows, names)
    fams = []
    for j, (name, (integ, xs)) in enumerate(ladders.items()):
        p, k, A = error_constants(rows, name, B)
        mine = [r for r in rows if r["family"] == name]
        N = np.array([r["elements"] for r in mine], float)
        su = np.array([r["setup_cpu"] for r in mine])
        s0, s1 = np.linalg.lstsq(np.column_stack([np.ones_like(N), N]), su, rcond=None)[0]
        c0, c1 = float(coef[2 * j]), float(coef[2 * j + 1])
        print(f"  set-up {s0:.4g} + {s1:.3g} N s; step {c0:.4g} + {c1:.3g} N s")
        fams.append(
            Family(
                name,
                integ,
                p,
                float(A),
                k,
                max(xs),
                (float(s0), float(s1)),
                (c0, c1),
                row,
                estimate_factor.get(name, 1.0),
            )  # fmt: skip
        )
    return B, tuple(fams)
