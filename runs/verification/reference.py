"""Reference data for the FE verification, computed by the repo's own MoL solver.

    python -m runs.verification.reference [--out DIR] [--case NAME ...]  # regenerate
    python -m runs.verification.reference --compare [--out DIR] [--case ...]  # FE against them

Each verification case is a shipped scene plus overrides. For each, the MoL reference runs at N =
100, rtol = 1e-8 (cantilevers; the paper used N = 100) and the time series (t, C, E, Ym, tip_x,
tip_y) is stored as a small CSV with a JSON sidecar holding the onset C_c, the buckling direction
and, for arches, the snapping outcome. The short arch cases use shortened holds (0.3 s) and N = 200,
rtol = 1e-7, the level ``python -m runs.studies.arch_references`` shows converged against N = 400
and rtol / 2 (at N = 60 the pre-snap Ym is 6e-4 off N = 400's, most of the FE's 1e-3 tolerance);
what is compared for them is the pre-snap curve, the snap time and the outcome. The test suite
compares the FE solver against these files; regenerate them with this command after any change
to the MoL reference or the scenes.

Where the files live: ``tests/data/reference`` of a source checkout (:func:`source_data_dir`),
which is not part of the installed package; the tests find it through their ``reference_dir``
fixture. Reading and writing take the directory explicitly; the command's ``--out`` defaults
to the source checkout's directory and is required elsewhere.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from postprocess.io import write_csv
from postprocess.metrics import snap_outcome, snap_time
from runs.run import run_scene
from runs.scene import SCENES_DIR, load_scene


def source_data_dir() -> Path | None:
    """``tests/data/reference`` of the source checkout this module runs from, or None."""
    d = Path(__file__).resolve().parents[2] / "tests" / "data" / "reference"
    return d if d.is_dir() else None


REFERENCE_DISCRETIZATION = [
    "discretization.elements=100",
    "discretization.rtol=1e-8",
    "discretization.atol=1e-10",
    "output.interval=0.01",
    "output.frame_interval=0.01",
]

ARCH_SHORT = ["loading.hold_time=0.3", "loading.final_hold=0.0"]
ARCH_DISCRETIZATION = [
    "discretization.elements=200",
    "discretization.rtol=1e-7",
    "discretization.atol=1e-9",
    "output.interval=0.005",
    "output.frame_interval=0.005",
]

CASES: dict[str, tuple[str, list[str]]] = {
    "straight_alpha1.5": ("cantilever_straight", ["loading.alpha=1.5"]),
    "straight_alpha5": ("cantilever_straight", ["loading.alpha=5.0"]),
    "straight_alpha10": ("cantilever_straight", ["loading.alpha=10.0"]),
    "curved_plus_alpha2": ("cantilever_curved_plus", ["loading.alpha=2.0"]),
    "curved_plus_alpha10": ("cantilever_curved_plus", ["loading.alpha=10.0"]),
    "curved_minus_alpha2": ("cantilever_curved_minus", ["loading.alpha=2.0"]),
    "curved_minus_alpha10": ("cantilever_curved_minus", ["loading.alpha=10.0"]),
    "arch_snap": ("arch", ["loading.alpha=20.0", *ARCH_SHORT]),
    "arch_nosnap": ("arch", ["loading.alpha=5.0", *ARCH_SHORT]),
}

# --- arches through the whole run: the snap, the arrest and the final hold ----------------------
# Two geometries, each at alpha below, just above (1.2x), well above (2.5x) and far above (5.4x)
# the first-passage threshold (alpha_c = 14.7 rad/s^2 for A, 25.4 for B, bisected with the FE
# solver before these references existed; the MoL files say what actually happens):
#   A: the shipped arch (VPS22, h = 2 mm, L = 96.35 mm, R = 700 mm) at chi = 0.035;
#   B: another specimen (VPS22, h = 1.93 mm, L = 93.7 mm, R = 608 mm) at chi = 0.07;
# plus C, B's beam at chi = 0.05, alpha = 50 after a 2 s hold (the arrest benchmark's specimen).
# Protocol Omega_0 = 5 -> Omega_e = 12 rad/s, 1 s hold, 0.6 s final hold (jerk intervals of 50 ms
# at alpha > 70, where 100 ms would not fit in the ramp). What is compared:
# both snap readings, the snap time and the mean Ym over the final hold.
ARCH_RUN_PROTOCOL = ["loading.hold_time=1.0", "loading.final_hold=0.6"]
GEOMETRY_B = ["geometry.thickness=0.00193", "geometry.length=0.0937", "geometry.radius=0.608"]
ARCH_RUN_OUTPUT = ["output.interval=0.002", "output.frame_interval=0.02"]
ARCH_RUN_DISCRETIZATION = [
    "discretization.elements=100",
    "discretization.rtol=1e-7",
    "discretization.atol=1e-9",
    "discretization.outcome_check=false",
    *ARCH_RUN_OUTPUT,
]


def _far(alpha: float) -> list[str]:
    """A 50 ms jerk interval where 100 ms would leave no ramp (alpha > 70 rad/s^2 here)."""
    return ["loading.jerk_time=0.05"] if alpha > 70.0 else []


ARCH_RUN_CASES: dict[str, tuple[str, list[str]]] = {
    **{
        f"archA_alpha{a:g}": (
            "arch",
            ["support.end_shortening=0.035", f"loading.alpha={a}", *ARCH_RUN_PROTOCOL, *_far(a)],
        )
        for a in (11.0, 17.5, 37.0, 80.0)
    },
    **{
        f"archB_alpha{a:g}": (
            "arch",
            [
                *GEOMETRY_B,
                "support.end_shortening=0.07",
                f"loading.alpha={a}",
                *ARCH_RUN_PROTOCOL,
                *_far(a),
            ],
        )
        for a in (19.0, 30.5, 64.0, 137.0)
    },
    "archC_alpha50": (
        "arch",
        [
            *GEOMETRY_B,
            "support.end_shortening=0.05",
            "loading.alpha=50.0",
            "loading.hold_time=2.0",
            "loading.final_hold=0.5",
        ],
    ),
}
CASES.update(ARCH_RUN_CASES)

# --- arches whose reference is the MoL cut at its energy certificate ---------------------------
# The final well is decided once the rotating-frame energy lies below the MoL's own barrier
# (``fem.certificate``); the run stops there, so the ringing after the arrest, where the MoL
# spends most of its steps, is not computed, and the outcome is no final-hold mean but a
# certified well. Each case's discretization is the one ``python -m runs.studies.
# arch_references`` shows converged in the outcome; the final hold is 2 s, room for the
# certificate (the protocol up to the ramp's end is the case's own).
CERTIFIED_CASES: dict[str, list[str]] = {}
CERTIFIED_HOLD = ["loading.final_hold=2.0"]


def case_scene(name: str, extra: list[str] = ()):
    """The scene of verification case ``name`` with its overrides and then ``extra``."""
    scene, overrides = CASES[name]
    hold = CERTIFIED_HOLD if name in CERTIFIED_CASES else []
    return load_scene(SCENES_DIR / f"{scene}.toml", [*overrides, *hold, *extra])


def reference_discretization(name: str) -> list[str]:
    """The MoL reference's discretization overrides of case ``name`` (arches are coarser)."""
    if name in CERTIFIED_CASES:
        return [*CERTIFIED_CASES[name], *ARCH_RUN_OUTPUT]
    if name in ARCH_RUN_CASES:
        return ARCH_RUN_DISCRETIZATION
    return ARCH_DISCRETIZATION if CASES[name][0] == "arch" else REFERENCE_DISCRETIZATION


NO_COMPANIONS = ["discretization.error_estimate=false", "discretization.outcome_check=false"]
"""A reference is its own run: no error estimate or outcome check, whose finer levels would cost
several times the run and replace its readings by theirs (the reference's convergence is shown
by ``runs.studies.arch_references`` instead)."""


def write_reference(name: str, out: Path) -> dict:
    """Run the MoL reference of case ``name`` and write ``out/<name>.csv`` and ``.json``.

    Returns:
        The JSON sidecar's contents (onset, direction, snapping, wall time).
    """
    disc = reference_discretization(name)
    scene = case_scene(name, [*disc, *NO_COMPANIONS])
    if name in CERTIFIED_CASES:
        from runs.verification.certified import certified_run

        run = certified_run(scene, "mol", stop_after=0.0)
        return store_certified(name, run.columns, run.row(), out)
    res = run_scene(scene, solver="mol", out_dir=None, quiet=True)
    c = res.columns
    out.mkdir(parents=True, exist_ok=True)
    cols = ("t", "C", "E", "Ym", "tip_x", "tip_y")
    write_csv(
        out / f"{name}.csv",
        cols,
        ({k: float(c[k][i]) for k in cols} for i in range(c["t"].size)),
        float_format=".10g",
    )
    s = res.summary
    meta = {
        "case": name,
        "scene": CASES[name][0],
        "overrides": CASES[name][1],
        "discretization": disc,
        "C_c": s.get("C_c"),
        "Omega_c": s.get("Omega_c"),
        "direction": s.get("direction"),
        "snapped": s.get("snapped"),
        "Ym_final": s.get("Ym_final"),
        "wall_time": s["wall_time"],
    }
    if name in ARCH_RUN_CASES:
        meta["outcome"] = snap_outcome(c["t"], c["Ym"], scene.loading.final_hold)
    (out / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def store_certified(name: str, columns: dict, row: dict, out: Path) -> dict:
    """Write the reference of a certified case from its run's columns and scalars.

    Args:
        name: the case (one of :data:`CERTIFIED_CASES`).
        columns: t, C, E, Ym, tip_x, tip_y of the run (``runs.certified.CertifiedRun``).
        row: its scalars (``CertifiedRun.row()``).
        out: the reference directory.

    Returns:
        The JSON sidecar: ``outcome`` carries the first passage, the snap time and
        ``certified`` (well, its time and time after the ramp's end, margin, allowance,
        barrier height); the settled reading's keys are the certified well's (the final hold
        is not run to its end, so there is no final-hold mean).
    """
    if row.get("certified_well") is None:
        raise ValueError(f"{name}: the run was not certified by the end of its final hold")
    out.mkdir(parents=True, exist_ok=True)
    cols = ("t", "C", "E", "Ym", "tip_x", "tip_y")
    n = len(columns["t"])
    write_csv(
        out / f"{name}.csv",
        cols,
        ({k: float(columns[k][i]) for k in cols} for i in range(n)),
        float_format=".10g",
    )
    well = int(row["certified_well"])
    meta = {
        "case": name,
        "scene": CASES[name][0],
        "overrides": [*CASES[name][1], *CERTIFIED_HOLD],
        "discretization": reference_discretization(name),
        "C_c": None,
        "Omega_c": None,
        "direction": None,
        "snapped": well == -1,
        "Ym_final": float(columns["Ym"][-1]),
        "wall_time": float(row["wall"]),
        "outcome": {
            "first_passage": bool(row["first_passage"]),
            "t_snap": row["t_snap"],
            "snapped": well == -1,
            "final_well": well,
            "Ym_post_mean": None,
            "t_last_crossing": None,
            "certified": {
                "well": well,
                "time": row["t_certified"],
                "after_ramp_end": row["after_hold"],
                "margin": row["margin"],
                "allowance": row["allowance"],
                "barrier_height": row["barrier_height"],
            },
        },
    }
    (out / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def read_reference(name: str, directory: Path) -> tuple[dict, dict]:
    """The stored reference of case ``name`` in ``directory``: (columns, JSON sidecar)."""
    data = np.genfromtxt(directory / f"{name}.csv", delimiter=",", names=True)
    cols = {k: np.asarray(data[k]) for k in data.dtype.names}
    return cols, json.loads((directory / f"{name}.json").read_text())


FE_CANTILEVER = [
    "discretization.elements=32",
    "discretization.time_step=1e-3",
    "discretization.rho_inf=0.8",
    "output.interval=0.01",
    "output.frame_interval=0.01",
]
FE_ARCH = [
    "discretization.elements=32",
    "discretization.adaptive=false",
    "discretization.time_step=5e-4",
    "discretization.rho_inf=0.5",
    "output.interval=0.005",
    "output.frame_interval=0.005",
]


def compare(name: str, directory: Path) -> dict:
    """Run the FE solver on a verification case and compare it with the stored reference.

    For arches the Ym error is taken before the snap (t < t_snap - 0.05 s): after it neither
    solver is converged at affordable cost (see the module docstring).
    """
    ref, meta = read_reference(name, directory)
    arch = CASES[name][0] == "arch"
    res = run_scene(
        case_scene(name, FE_ARCH if arch else FE_CANTILEVER), solver="fe", out_dir=None, quiet=True
    )
    t, Ym = res.columns["t"], res.columns["Ym"]
    if t.size != ref["t"].size or np.max(np.abs(t - ref["t"])) > 1e-9:
        raise ValueError(f"{name}: FE output times differ from the reference's")
    t_ref_snap = snap_time(ref["t"], ref["Ym"]) if arch else None
    window = t < (t_ref_snap - 0.05 if t_ref_snap is not None else np.inf)
    s = res.summary
    return {
        "case": name,
        "max_abs_dYm": float(np.max(np.abs(Ym[window] - ref["Ym"][window]))),
        "C_c_fe": s.get("C_c"),
        "C_c_mol": meta["C_c"],
        "direction_fe": s.get("direction"),
        "direction_mol": meta["direction"],
        "snapped_fe": s.get("snapped"),
        "snapped_mol": meta["snapped"],
        "t_snap_fe": snap_time(t, Ym) if arch else None,
        "t_snap_mol": t_ref_snap,
        "fe_wall_time": s["wall_time"],
        "mol_wall_time": meta["wall_time"],
    }


POST_MEAN_TOLERANCE = 0.02
"""How close the FE's mean Ym over the final hold must come to the MoL's (units of L). After an
arrest the arch rings chaotically (two converged runs part within ~0.2 s of the snap, and the
MoL at N = 100, rtol 1e-7 is itself not trajectory-converged there); the final hold's mean is a
statistic of that ringing around the well's equilibrium, reproducible to ~0.01."""


def compare_run(name: str, directory: Path, extra: list[str] = ()) -> dict:
    """An arch through the whole run against the stored MoL reference.

    The FE runs at the arch scene's own settings (plus ``extra``) through the whole final hold;
    compared: both snap readings, the snap time and the final hold's mean Ym; the FE's outcome
    check says whether its outcome is resolved, and ``certified_fe`` is the well its energy
    certificate names (None: not certified).
    """
    ref, meta = read_reference(name, directory)
    sc = case_scene(name, [*ARCH_RUN_OUTPUT, *extra])
    if "certified" in meta["outcome"]:
        return _compare_certified(name, sc, meta)
    # the whole final hold (its mean is compared), certified on the way
    sc = case_scene(name, [*ARCH_RUN_OUTPUT, "discretization.stop_at_certificate=false", *extra])
    res = run_scene(sc, solver="fe", out_dir=None, quiet=True)
    s, o = res.summary, meta["outcome"]
    return {
        "case": name,
        "E": float(sc.groups().euler_number(sc.loading.alpha)),
        "snapped_fe": s["snapped"],
        "snapped_mol": o["snapped"],
        "first_passage_fe": s["snapped_first_passage"],
        "first_passage_mol": o["first_passage"],
        "t_snap_fe": s["t_snap"],
        "t_snap_mol": o["t_snap"],
        "post_mean_fe": s["Ym_post_mean"],
        "post_mean_mol": o["Ym_post_mean"],
        "resolved_fe": s.get("outcome_resolved"),
        "certified_fe": (s.get("outcome_certified") or {}).get("well"),
        "certified_mol": None,
        "fe_wall_time": s["wall_time"] + (s.get("outcome_check") or {}).get("wall_time", 0),
        "mol_wall_time": meta["wall_time"],
    }


def _compare_certified(name: str, sc, meta: dict) -> dict:
    """A certified case: the FE at the arch scene's settings, also cut at its certificate."""
    from runs.verification.certified import certified_run

    run = certified_run(sc, "fe", stop_after=0.0)
    o = meta["outcome"]
    return {
        "case": name,
        "E": float(sc.groups().euler_number(sc.loading.alpha)),
        "snapped_fe": run.well == -1,
        "snapped_mol": o["snapped"],
        "first_passage_fe": run.first_passage,
        "first_passage_mol": o["first_passage"],
        "t_snap_fe": run.t_snap,
        "t_snap_mol": o["t_snap"],
        "certified_fe": run.well,
        "certified_mol": o["certified"]["well"],
        "post_mean_fe": None,
        "post_mean_mol": None,
        "resolved_fe": None,
        "fe_wall_time": run.wall + run.barrier_wall,
        "mol_wall_time": meta["wall_time"],
    }


def _signed(v, fmt: str = ".3f") -> str:
    return "-" if v is None else format(v, "+" + fmt)


def main(argv=None) -> int:
    """Regenerate the references, or with ``--compare`` print the FE's agreement with them."""
    ap = argparse.ArgumentParser(
        prog="python -m runs.verification.reference", description=__doc__.split("\n\n")[0]
    )
    default = source_data_dir()
    ap.add_argument(
        "--out",
        default=None if default is None else str(default),
        required=default is None,
        help="the reference directory (default: tests/data/reference of this source checkout)",
    )
    ap.add_argument("--case", action="append", choices=sorted(CASES))
    ap.add_argument(
        "--compare",
        action="store_true",
        help="run the FE solver on the cases and print its agreement with the "
        "stored references instead of regenerating them",
    )
    args = ap.parse_args(argv)
    if args.compare:
        _print_comparison(args.case or list(CASES), Path(args.out))
        return 0
    for name in args.case or CASES:
        meta = write_reference(name, Path(args.out))
        print(
            f"{name:24s} C_c={meta['C_c']} dir={meta['direction']} snapped={meta['snapped']}"
            f" wall={meta['wall_time']:.1f} s"
        )
    return 0


def _cell(v, p=4) -> str:
    if v is None:
        return "-"
    return ("yes" if v else "no") if isinstance(v, bool) else f"{v:.{p}g}"


def _print_comparison(names: list[str], directory: Path) -> None:
    """The FE against the stored references: a table of the cases, one of the arch runs."""
    f = _cell
    print(
        "| case | max \\|dYm\\| | C_c FE | C_c MoL | dir FE/MoL | snapped FE/MoL | "
        "t_snap FE/MoL [s] | wall FE/MoL [s] |\n|---|---|---|---|---|---|---|---|"
    )
    for name in (n for n in names if n not in ARCH_RUN_CASES):
        r = compare(name, directory)
        print(
            f"| {name} | {r['max_abs_dYm']:.1e} | {f(r['C_c_fe'])} | {f(r['C_c_mol'])} | "
            f"{f(r['direction_fe'])}/{f(r['direction_mol'])} | {f(r['snapped_fe'])}/"
            f"{f(r['snapped_mol'])} | {f(r['t_snap_fe'])}/{f(r['t_snap_mol'])} | "
            f"{r['fe_wall_time']:.1f}/{r['mol_wall_time']:.1f} |",
            flush=True,
        )
    runs = [n for n in names if n in ARCH_RUN_CASES]
    if runs:
        print(
            "\n| case | E | first passage FE/MoL | settled snap FE/MoL | t_snap FE/MoL [s] "
            "| final-hold mean Ym FE/MoL | certified well FE/MoL | FE resolved "
            "| wall FE/MoL [s] |\n"
            "|---|---|---|---|---|---|---|---|---|"
        )
    for name in runs:
        r = compare_run(name, directory)
        print(
            f"| {name} | {r['E']:.1f} | {f(r['first_passage_fe'])}/"
            f"{f(r['first_passage_mol'])} | {f(r['snapped_fe'])}/{f(r['snapped_mol'])} | "
            f"{f(r['t_snap_fe'], 5)}/{f(r['t_snap_mol'], 5)} | "
            f"{_signed(r['post_mean_fe'])}/{_signed(r['post_mean_mol'])} | "
            f"{_signed(r.get('certified_fe'), 'd')}/{_signed(r.get('certified_mol'), 'd')} | "
            f"{f(r['resolved_fe'])} | {r['fe_wall_time']:.0f}/{r['mol_wall_time']:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    raise SystemExit(main())
