"""Work-precision bookkeeping: errors of time series, wall time at equal error.

The benchmark (``runs.studies.benchmark``) runs each solver family at several resolutions; a
family's Pareto front (wall time against error) gives the wall time at which it reaches an
error target (:func:`time_at_error`), and :func:`ratios` compares the FE families with the
others at that target.
"""

from __future__ import annotations

import math

import numpy as np


def max_error(t, ym, t_ref, ym_ref):
    """Max |Ym - Ym_ref| on the common output times (or on the reference's, interpolated)."""
    n = min(t.size, t_ref.size)
    if not np.allclose(t[:n], t_ref[:n], atol=1e-9):
        return float(np.max(np.abs(np.interp(t_ref, t, ym) - ym_ref)))
    return float(np.max(np.abs(ym[:n] - ym_ref[:n])))


def time_at_error(rows, family, target):
    """Wall time at error ``target`` by log-log interpolation along the family's Pareto front."""
    pts = sorted(
        (r["wall_time"], r["error"])
        for r in rows
        if r["family"] == family and math.isfinite(r["error"]) and r["error"] > 0
    )
    front = []
    for w, e in pts:  # increasing time, keep strictly decreasing error
        if not front or e < front[-1][1]:
            front.append((w, e))
    for (w0, e0), (w1, e1) in zip(front, front[1:], strict=False):
        if e1 <= target <= e0:
            if e0 == e1:
                return w0
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(w0) + f * (math.log(w1) - math.log(w0)))
    if front and front[0][1] <= target:
        return front[0][0]  # the cheapest run is already below the target (upper bound)
    return math.nan


def ratios(rows, target, base="fe_fixed"):
    """{(fe family, other family): wall-time ratio fe / other at equal error target}."""
    out = {}
    fams = sorted({r["family"] for r in rows})
    fe_fams = dict.fromkeys(["fe_fixed", "fe_adaptive", *(f for f in fams if f.startswith("fe_"))])
    for fe in fe_fams:
        t_fe = time_at_error(rows, fe, target)
        for other in fams:
            if other.startswith("fe_"):
                continue
            t_o = time_at_error(rows, other, target)
            out[(fe, other)] = (t_fe, t_o, t_fe / t_o if t_o else math.nan)
    return out
