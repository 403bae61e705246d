"""An arch run cut at its energy certificate against the same run through its whole final hold.

    python -m runs.studies.certified_outcome [--specimen NAME ...] [--cheap] [--defaults]
                                             [--out results/certified_outcome]
    python -m runs.studies.certified_outcome --overhead [--specimen NAME] [--repeat 2]

Per specimen (the shipped arch and arches of other h, L, R, chi, alpha) the run is made twice
in one process, alternately: with ``discretization.stop_at_certificate`` (it ends at its first
certified output) and without (the whole final hold). The table gives the first passage, the
certified well and when (after the ramp's end), the margin barrier - H against its allowance
(dimensionless, B_ref / L), the well the whole hold settles in and its mean Ym (the check of
the certificate: the two wells must agree), the wall times of both and their ratio. The runs
are the runs alone (no companions) unless ``--defaults`` (the error estimate and the outcome
check as ``gyrorod run`` does them; the table then adds the outcome check's verdict).
``--cheap``: 8 elements at tolerance 1e-4 instead of the scene's 32 at 1e-5. The machine is
shared: compare the ratios, not the wall times of another run.

``--overhead``: what watching costs. The whole run (alone, through its whole hold) with the
certificate (the barrier, the FE's energy balance, the observer at every output) and without
it, alternately ``--repeat`` times; the ratio of their solve times and per step. Then one
watched run under cProfile: the share of its time in each part of the watching, which the
machine's load does not blur as it does the ratios.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from runs.run import run_scene
from runs.scene import SCENES_DIR, load_scene

OWN = ["geometry.thickness=0.0021", "geometry.length=0.088", "geometry.radius=0.55"]
SPECIMENS: dict[str, list[str]] = {
    "shipped": [],
    "shipped_alpha5": ["loading.alpha=5.0"],
    "h1.9_alpha25": ["geometry.thickness=0.0019", "loading.alpha=25.0"],
    "own_chi0.06_alpha10": [*OWN, "support.end_shortening=0.06", "loading.alpha=10.0"],
    "own_chi0.06_alpha60": [*OWN, "support.end_shortening=0.06", "loading.alpha=60.0"],
    "D_chi0.04_alpha45": [
        "geometry.thickness=0.0018",
        "geometry.length=0.08",
        "geometry.radius=0.5",
        "support.end_shortening=0.04",
        "loading.alpha=45.0",
    ],
}
"""Overrides of runs/scenes/arch.toml."""

CHEAP = ["discretization.elements=8", "discretization.tolerance=1e-4"]
ALONE = [
    "discretization.error_estimate=false",
    "discretization.outcome_check=false",
    "output.fields=[]",
]


def one(name: str, stop: bool, cheap: bool, defaults: bool) -> dict:
    """The specimen's run, cut at its certificate (``stop``) or not; its summary's readings."""
    sets = [
        *SPECIMENS[name],
        *(CHEAP if cheap else []),
        *([] if defaults else ALONE),
        f"discretization.stop_at_certificate={'true' if stop else 'false'}",
    ]
    scene = load_scene(SCENES_DIR / "arch.toml", sets)
    t0, c0 = time.perf_counter(), time.process_time()
    s = run_scene(scene, quiet=True).summary
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    c = s.get("outcome_certified") or {}
    check = s.get("outcome_check") or {}
    return {
        "specimen": name,
        "stop": stop,
        "wall": wall,
        "cpu": cpu,
        "t_end": s["t_end"],
        "steps": s["solver_stats"].get("steps"),
        "first_passage": s["snapped_first_passage"],
        "snapped": s["snapped"],
        "final_well": s["final_well"],
        "Ym_post_mean": s["Ym_post_mean"],
        "certified_well": c.get("well"),
        "after_ramp_end": c.get("after_ramp_end"),
        "margin": c.get("margin_dimensionless"),
        "allowance": c.get("allowance_dimensionless"),
        "barrier_wall": c.get("barrier_wall_time"),
        "outcome": check.get("outcome"),
        "max_dYm_to_decision": (s.get("accuracy") or {}).get("estimated_error"),
    }


def overhead(name: str, repeat: int, cheap: bool) -> list[dict]:
    """The specimen's whole run with and without the certificate, alternately."""
    import runs.run.loop as loop

    certifiable = loop.certifiable
    rows = []
    try:
        for _ in range(repeat):
            for watched in (True, False):
                loop.certifiable = certifiable if watched else (lambda scene, kind: False)
                r = one(name, False, cheap, False)
                r["watched"] = watched
                rows.append(r)
                print(json.dumps(r), flush=True)
    finally:
        loop.certifiable = certifiable
    _profile(name, cheap)
    on = [r for r in rows if r["watched"]]
    off = [r for r in rows if not r["watched"]]
    w_on, w_off = (sum(r["wall"] for r in x) for x in (on, off))
    c_on, c_off = (sum(r["cpu"] for r in x) for x in (on, off))
    s_on, s_off = (sum(r["steps"] for r in x) for x in (on, off))
    print(
        f"{name}: with / without the certificate: wall {w_on:.1f} / {w_off:.1f} s (ratio "
        f"{w_on / w_off:.3f}), CPU {c_on:.1f} / {c_off:.1f} s (ratio {c_on / c_off:.3f}), "
        f"CPU per step {1e3 * c_on / s_on:.3f} / {1e3 * c_off / s_off:.3f} ms; "
        f"barrier {on[0]['barrier_wall']:.2f} s of it"
    )
    return rows


WATCHING = {
    "the energy balance (every step)": ("energy.py", "step"),
    "the observer (every output)": ("certify.py", "observe"),
    "the barrier (once)": ("certify.py", "barrier_for"),
    "the steps themselves": ("fe.py", "_attempt"),
}


def _profile(name: str, cheap: bool) -> None:
    """One watched run under cProfile: each part's share of the run's time."""
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    one(name, False, cheap, False)
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt  # type: ignore[attr-defined]
    for what, (module, func) in WATCHING.items():
        cum = sum(
            v[3]
            for k, v in st.stats.items()  # type: ignore[attr-defined]
            if k[0].endswith("/" + module) and k[2] == func
        )
        print(f"{name}: {what}: {cum:.2f} s of {total:.1f} s ({100 * cum / total:.1f} %)")


def _f(v, fmt=".3g") -> str:
    return "-" if v is None else format(v, fmt)


def table(rows: list[dict]) -> str:
    """The Markdown table of the runs (pairs: cut, whole)."""
    out = [
        "| specimen | first passage | certified well (after ramp end [s]) | margin / allowance "
        "| whole hold: well (mean Ym) | outcome check | wall cut / whole [s] | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    by = {}
    for r in rows:
        by.setdefault(r["specimen"], {})[r["stop"]] = r
    for name, pair in by.items():
        cut, whole = pair.get(True), pair.get(False)
        if cut is None or whole is None:
            continue
        well = cut["certified_well"]
        cert = "none" if well is None else f"{well:+d} ({cut['after_ramp_end']:.3f})"
        out.append(
            f"| {name} | {'yes' if cut['first_passage'] else 'no'} | {cert} | "
            f"{_f(cut['margin'])} / {_f(cut['allowance'])} | {whole['final_well']:+d} "
            f"({_f(whole['Ym_post_mean'], '+.3f')}) | {cut['outcome'] or '-'} | "
            f"{cut['wall']:.1f} / {whole['wall']:.1f} | {cut['wall'] / whole['wall']:.2f} |"
        )
    return "\n".join(out)


def main(argv=None) -> int:
    """Run the specimens both ways and print the table."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.certified_outcome", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--specimen", action="append", choices=sorted(SPECIMENS))
    ap.add_argument("--cheap", action="store_true", help="8 elements at tolerance 1e-4")
    ap.add_argument("--defaults", action="store_true", help="with the companions of a run")
    ap.add_argument("--out", default="results/certified_outcome")
    ap.add_argument("--overhead", action="store_true", help="what the certificate costs")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.overhead:
        for name in args.specimen or ["shipped"]:
            rows = overhead(name, args.repeat, args.cheap)
            (out / f"overhead_{name}.json").write_text(json.dumps(rows, indent=1) + "\n")
        return 0
    rows = []
    for name in args.specimen or SPECIMENS:
        for stop in (True, False):
            r = one(name, stop, args.cheap, args.defaults)
            rows.append(r)
            print(json.dumps(r), flush=True)
    (out / "certified_outcome.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
