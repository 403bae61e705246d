"""Are the arch references converged, outcome included? MoL at N = 100, 200, 400 and rtol / 2.

    python -m runs.studies.arch_references [--case NAME ...] [--levels 100 200 400]
                                           [--rtol 1e-7] [--halve] [--fe]
                                           [--out results/arch_references] [--table]
    python -m runs.studies.arch_references --specimen NAME --set KEY=VALUE ... [...]

Every arch case of ``runs.verification.reference`` (the verification table's, the benchmark's
``arch_snap``; each with a 2 s final hold, which leaves the protocol up to the ramp's end as it
is and gives the certificate room) runs in the MoL at each N of ``--levels`` at ``--rtol`` and, with
``--halve``, once more at rtol / 2 on the middle level, each cut at its energy certificate
(``fem.certificate``: the final well is decided once H is below the MoL's own barrier).
``--fe`` adds the FE at the arch scene's own settings (32 P2 elements, tolerance 1e-5) and at
32 and 64 elements with tolerances 1e-5 and 1.25e-6 (the P2 spatial error at 32 elements is
below the MoL's at N = 400: ``runs.studies.certificate_check --barriers``). Each run is
written to ``--out`` as ``<case>_<level>.json`` and ``.npz`` (t, Ym) and skipped when its JSON
exists, so the study can be resumed and run case by case. ``--table`` prints, per case and
level: first passage, snap time, certified well and when (after the ramp's end), the pre-snap
difference max |dYm| to the finest MoL (t < t_snap - 0.05 s) and the wall time; then, per case,
the levels that agree with the finest on the outcome. ``--specimen NAME --set KEY=VALUE ...``
runs a specimen of one's own instead: the arch scene with those overrides, stored as ``NAME``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from runs.errors import SceneError
from runs.scene import SCENES_DIR, load_scene
from runs.verification.certified import certified_run
from runs.verification.reference import (
    CASES,
    CERTIFIED_CASES,
    case_scene,
    read_reference,
    source_data_dir,
    store_certified,
)

ARCH_CASES = [n for n in CASES if CASES[n][0] == "arch"]
FINAL_HOLD = ["loading.final_hold=2.0"]  # room for the certificate (the run stops at it)
MOL_OUTPUT = ["output.interval=0.002", "output.frame_interval=0.02"]


def _scene(case: str, sets: list[str], own: list[str] | None = None):
    """The case's scene, or with ``own`` (``--specimen``'s overrides) the arch scene's."""
    if own is not None:
        return load_scene(SCENES_DIR / "arch.toml", [*own, *FINAL_HOLD, *MOL_OUTPUT, *sets])
    return case_scene(case, [*FINAL_HOLD, *MOL_OUTPUT, *sets])


def levels(args) -> list[tuple[str, str, list[str]]]:
    """(label, kind, overrides) of every level to run."""
    out = []
    for n in args.levels:
        out.append(
            (
                f"mol_N{n}_rtol{args.rtol:g}",
                "mol",
                [
                    f"discretization.elements={n}",
                    f"discretization.rtol={args.rtol}",
                    f"discretization.atol={args.rtol / 100}",
                ],
            )
        )
    if args.halve and args.levels:
        n = sorted(args.levels)[len(args.levels) // 2]
        r = args.rtol / 2
        out.append(
            (
                f"mol_N{n}_rtol{r:g}",
                "mol",
                [
                    f"discretization.elements={n}",
                    f"discretization.rtol={r}",
                    f"discretization.atol={r / 100}",
                ],
            )
        )
    if args.fe:
        out.append(("fe_scene", "fe", []))
        for n, tol in ((32, 1.25e-6), (64, 1e-5), (64, 1.25e-6)):
            sets = [f"discretization.elements={n}", f"discretization.tolerance={tol}"]
            out.append((f"fe_{n}_tol{tol:g}", "fe", sets))
    return out


def run_level(
    case: str, label: str, kind: str, sets: list[str], out: Path, own: list[str] | None = None
) -> dict:
    """Run one level of one case (cut at its certificate) and write its JSON and npz."""
    r = certified_run(_scene(case, sets, own), kind, stop_after=0.0, label=label)
    row = {"case": case, **r.row(), "overrides": sets}
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / f"{case}_{label}.npz", **r.columns, history=r.history)
    (out / f"{case}_{label}.json").write_text(json.dumps(row, indent=1) + "\n")
    return row


def _read(out: Path, case: str, label: str):
    j = out / f"{case}_{label}.json"
    if not j.exists():
        return None, None
    z = np.load(out / f"{case}_{label}.npz")
    return json.loads(j.read_text()), z


def _fineness(label: str) -> tuple[int, float]:
    """A MoL level's order from coarse to fine: N, then the smaller rtol."""
    return int(label.split("_")[1][1:]), -float(label.split("rtol")[1])


def _finest(mols: list[str]) -> str:
    """The finest MoL level: largest N, then smallest rtol."""
    return max(mols, key=_fineness)


def table(out: Path, cases) -> str:
    """The Markdown table of every stored run, and the stored reference (module docstring)."""

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    lines = [
        "| case | level | first passage | t_snap [s] | certified well (after ramp end) "
        "| pre-snap max \\|dYm\\| to finest MoL | wall [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    stored_dir = source_data_dir()
    for case in cases:
        labels = sorted(p.stem[len(case) + 1 :] for p in out.glob(f"{case}_*.json"))
        runs = {lb: _read(out, case, lb) for lb in labels}
        mols = sorted((lb for lb in runs if lb.startswith("mol_N")), key=_fineness)
        if not mols:
            continue
        finest = _finest(mols)
        ref_row, ref = runs[finest]
        t_cut = (ref_row["t_snap"] or np.inf) - 0.05

        def dy(t, y, ref=ref, t_cut=t_cut):
            m = (t < t_cut) & (t <= ref["t"][-1])
            return float(np.max(np.abs(y[m] - np.interp(t[m], ref["t"], ref["Ym"]))))

        for lb in [*mols, *sorted(lb for lb in runs if lb not in mols)]:
            row, z = runs[lb]
            w = row["certified_well"]
            cw = "-" if w is None else f"{_well(w)} ({row['after_hold']:.3f} s)"
            lines.append(
                f"| {case} | {lb} | {_yes(row['first_passage'])} | "
                f"{f(row['t_snap'], '.4f')} | {cw} | {dy(z['t'], z['Ym']):.1e} | "
                f"{row['wall']:.0f} |"
            )
        if stored_dir is not None and (stored_dir / f"{case}.json").exists():
            cols, meta = read_reference(case, stored_dir)
            o = meta.get("outcome") or {}
            fp = o.get("first_passage", meta.get("snapped"))
            settled = o.get("final_well")
            if settled is None and meta.get("snapped") is not None:  # a short reference
                settled = -1 if meta["snapped"] else 1
            lines.append(
                f"| {case} | stored reference ({', '.join(meta['discretization'][:2])}) | "
                f"{_yes(fp)} | {f(o.get('t_snap'), '.4f')} | "
                f"settled reading: {_well(settled)} | "
                f"{dy(cols['t'], cols['Ym']):.1e} | {meta['wall_time']:.0f} |"
            )
        agree = [lb for lb in mols if runs[lb][0]["certified_well"] == ref_row["certified_well"]]
        verdicts.append(
            f"- {case}: the finest MoL ({finest}) certifies "
            f"{_well(ref_row['certified_well'])}; the same: {', '.join(agree)}"
        )
    return "\n".join(lines + [""] + verdicts)


def store(out: Path, case: str) -> str:
    """Write the stored run at the case's reference discretization as its reference."""
    sets = CERTIFIED_CASES.get(case)
    if sets is None:
        return f"{case}: not a certified case (runs.reference.CERTIFIED_CASES)"
    for p in out.glob(f"{case}_*.json"):
        row, z = _read(out, case, p.stem[len(case) + 1 :])
        if row["overrides"] == sets:
            meta = store_certified(case, {k: z[k] for k in z.files}, row, source_data_dir())
            return f"{case}: stored from {p.name}: {meta['outcome']['certified']}"
    return f"{case}: no stored run with {sets}"


def _well(w) -> str:
    return {1: "home", -1: "snapped", None: "none"}[w]


def _yes(v) -> str:
    return "-" if v is None else ("yes" if v else "no")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m runs.studies.arch_references", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--case", action="append", choices=ARCH_CASES)
    ap.add_argument(
        "--specimen", metavar="NAME", help="a specimen of one's own: the arch scene with --set"
    )
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an override of the arch scene for --specimen (repeatable)",
    )
    ap.add_argument("--levels", type=int, nargs="*", default=[100, 200, 400])
    ap.add_argument("--rtol", type=float, default=1e-7)
    ap.add_argument("--halve", action="store_true", help="also rtol / 2 on the middle level")
    ap.add_argument(
        "--fe", action="store_true", help="also the FE (scene settings; 64 el., tol / 8)"
    )
    ap.add_argument("--out", default="results/arch_references")
    ap.add_argument("--table", action="store_true", help="print the stored runs' table only")
    ap.add_argument(
        "--store",
        action="store_true",
        help="write the stored run of each case's reference discretization "
        "(runs.reference.CERTIFIED_CASES) as its reference in tests/data/reference",
    )
    return ap


def main(argv=None) -> int:
    """Run the levels not yet stored, or print the table."""
    ap = _parser()
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.sets and not args.specimen:
        ap.error("--set needs --specimen NAME")
    if args.specimen:
        if args.case or not args.specimen.replace("_", "").replace(".", "").isalnum():
            ap.error("--specimen NAME (letters, digits, '_', '.') replaces --case")
        try:  # a bad override is refused before any run
            _scene(args.specimen, [], args.sets)
        except SceneError as e:
            ap.error(str(e))
    cases = [args.specimen] if args.specimen else args.case or ARCH_CASES
    own = args.sets if args.specimen else None
    lv = levels(args)
    if args.table:
        print(table(out, cases))
        return 0
    if args.store:
        for case in cases:
            print(store(out, case))
        return 0
    for case in cases:
        for label, kind, sets in lv:
            if (out / f"{case}_{label}.json").exists():
                continue
            row = run_level(case, label, kind, sets, out, own)
            print(
                f"{case:18s} {label:22s} fp={row['first_passage']!s:5s} "
                f"t_snap={row['t_snap']} well={row['certified_well']} "
                f"after={row['after_hold']} wall={row['wall']:.0f}s",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
