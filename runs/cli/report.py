"""The one-line report of a run: its headline numbers with their error bars."""

from __future__ import annotations

import math


def plus_minus(value: float | None, error: float | None, unit: str = "") -> str:
    """A number with its error bar, e.g. ``7.9135 ± 0.0003``.

    The error to one significant digit (two if it starts with 1), the value to the same
    decimal place; "none" without a value, no ± without an error.
    """
    if value is None:
        return "none"
    u = f" {unit}" if unit else ""
    if error is None or not math.isfinite(error):
        return f"{value:.4g}{u}"
    if error == 0:
        return f"{value:.6g} ± 0{u}"
    exp = math.floor(math.log10(abs(error)))
    lead = abs(error) / 10.0**exp
    digits = 1 if lead >= 1.95 else 2
    dec = max(0, digits - 1 - exp)
    if dec == 0:
        return f"{value:.0f} ± {error:.0f}{u}" if exp < 5 else f"{value:.4g} ± {error:.1g}{u}"
    return f"{value:.{dec}f} ± {error:.{dec}f}{u}"


def report_line(s: dict) -> str:
    """The run's one-line report: its headline numbers with their error bars.

    ``C_c = 7.914 ± 0.001 (Omega_c = 10.0126 ± 0.0009 rad/s, t_c = 4.1525 ± 0.0002 s)`` for a
    cantilever, the snap outcome and ``t_snap ± ...`` for an arch, then max |dYm| against the
    accuracy target, the final Ym and the wall times (:func:`wall_times`).
    """
    e = s.get("estimate") or {}
    parts = []
    if "snapped" in s:
        where = ", in neither well at the end" if s.get("final_well") == 0 else ""
        parts.append(f"snapped: {'yes' if s['snapped'] else 'no'}{where} ({outcome_note(s)})")
        if s.get("t_snap") is not None:
            parts.append(f"t_snap = {plus_minus(s['t_snap'], e.get('t_snap'), 's')}")
    elif s.get("C_c") is None:
        parts.append("C_c = none")
    else:
        parts.append(
            f"C_c = {plus_minus(s['C_c'], e.get('C_c'))} (Omega_c = "
            f"{plus_minus(s['Omega_c'], e.get('Omega_c'), 'rad/s')}, t_c = "
            f"{plus_minus(s['t_c'], e.get('t_c'), 's')})"
        )
    acc = s.get("accuracy") or {}
    err = acc.get("estimated_error")
    if err is not None:
        what = "max |dYm| to the snap decision" if "snapped" in s else "max |dYm|"
        met = "met" if acc.get("met") else "NOT met"
        if e.get("time_in_range") is False:
            met += (
                f", the step outside its asymptotic range: observed order "
                f"{e['time_order_observed']:.1f}"
            )
        if e.get("space_in_range") is False:
            met += (
                f", the mesh short of the natural curvature: {e['coarsest_elements']} elements "
                f"on {e['natural_turns']:.3g} turns"
            )
        parts.append(f"{what} = {err:.2g} (target {acc['target']:g}: {met})")
    elif e.get("note"):
        parts.append(f"no error estimate ({e['note']})")
    if e and e.get("resolved") is False:
        parts.append("a companion run disagrees (direction, onset or snap): unresolved")
    parts.append(f"final Ym = {s['Ym_final']:.4g}")
    parts.append(wall_times(s))
    return ", ".join(parts)


def outcome_note(s: dict) -> str:
    """How an arch's outcome is known: certified (when), resolved, sensitive (where, how fast).

    E.g. ``certified at 3.652 s, resolved`` or ``sensitive: the rerun at tolerance 1.25e-06
    parts from it at 3.31 s, their separation doubling every 4.8 ms``.
    """
    cert = s.get("outcome_certified") or {}
    check = s.get("outcome_check") or {}
    out = []
    if cert.get("well") is not None:
        out.append(f"certified at {cert['time']:.3f} s")
    ok = s.get("outcome_resolved")
    levels = check.get("levels") or ()
    if ok is None:
        out.append("unchecked")
    elif ok and len(levels) > 1:
        out.append(f"resolved at level {len(levels)}, {check['companion']}")
    elif ok:
        out.append("resolved")
    elif check.get("outcome") == "sensitive":
        text = f"sensitive: the rerun at {check.get('companion', 'a finer level')}"
        if len(levels) > 1:
            text = f"sensitive to level {len(levels)}: {check['companion']}"
        if check.get("t_part") is not None:
            text += f" parts from it at {check['t_part']:.3f} s"
            if check.get("doubling_time") is not None:
                text += f", their separation doubling every {1e3 * check['doubling_time']:.2g} ms"
        else:
            text += " ends in another well"
        out.append(text)
    else:
        out.append("NOT resolved")
    run = s.get("run_outcome")
    if run is not None and run.get("snapped") != s.get("snapped"):
        out.append(f"the run itself ends {'snapped' if run.get('snapped') else 'home'}")
    return ", ".join(out)


def wall_times(s: dict) -> str:
    """``wall 8.63 s (+5.36 s estimate, +0.41 s set-up and outputs)``: where the time went.

    The run's solve; the companion runs, named for what they did (the error estimate, or an
    arch's outcome check), only when they ran; earlier runs of accuracy on demand; and the
    rest (building the solver, the onset analysis, plots and files), each when above 0.05 s.
    """
    e = s.get("estimate") or {}
    check = s.get("outcome_check") or {}
    total = s.get("wall_time_total")
    extras = []
    companions = 0.0
    if e.get("wall_time") is not None:
        companions = float(e["wall_time"])
        extras.append(f"+{companions:.2f} s estimate")
    elif check.get("wall_time") is not None:
        companions = float(check["wall_time"])
        extras.append(f"+{companions:.2f} s outcome check")
    levels = check.get("levels") or ()
    if len(levels) > 1:  # (the outcome check's finer levels, beyond its first rerun)
        more = sum(float(lv.get("wall_time") or 0.0) for lv in levels[1:])
        companions += more
        extras.append(f"+{more:.2f} s outcome levels")
    if total is not None:
        rest = float(total) - float(s.get("wall_time") or 0.0) - companions
        n = len((s.get("accuracy") or {}).get("attempts") or ())
        what = (
            f"{n - 1} earlier run{'s' if n > 2 else ''} and set-up"
            if n > 1
            else "set-up and outputs"
        )
        if rest > 0.05:
            extras.append(f"+{rest:.2f} s {what}")
    return f"wall {s['wall_time']:.2f} s" + (f" ({', '.join(extras)})" if extras else "")


def transient_note(s: dict) -> str:
    """The report line of a run whose first |Ym| = 0.15 crossing was a transient swing."""

    def num(k):
        return "none" if s.get(k) is None else f"{s[k]:.4g}"

    return (
        f"onset: transient (|Ym| fell back below 0.15 at a higher C): buckling onset "
        f"C_c = {num('C_c_buckling')}, quasi-static C_c = {num('C_c_quasistatic')}, "
        f"C* = {num('C_star')}"
    )
