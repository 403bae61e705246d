"""Reference data for the FE verification, computed by the repo's own MoL solver.

    python -m runs.reference [--out tests/data/reference] [--case NAME ...] [--elements N]

Each verification case is a shipped scene plus overrides. For each, the MoL reference runs at
N = 200, rtol = 1e-9 (cantilevers) and the time series (t, C, E, Ym, tip_x, tip_y) is stored as a
small CSV with a JSON sidecar holding the onset C_c, the buckling direction and, for arches, the
snapping outcome. The arch cases use shortened holds (0.3 s) and N = 60, rtol = 1e-7: after a
snap the MoL needs ~1e5 Radau steps (steps ~1e-5 t*) and the full protocol at N = 100 did not
finish in 30 minutes; what is compared for them is the pre-snap curve, the snap time and the
outcome. The test suite compares the FE solver against these files; regenerate them with this
command after any change to the MoL reference or the scenes.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from runs.cli import SCENES_DIR  # noqa: E402
from runs.runner import run_scene  # noqa: E402
from runs.scene import load_scene  # noqa: E402

DATA_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference"
REFERENCE_DISCRETIZATION = ["discretization.elements=200", "discretization.rtol=1e-9",
                            "discretization.atol=1e-11", "output.interval=0.01",
                            "output.frame_interval=0.01"]

ARCH_SHORT = ["loading.hold_time=0.3", "loading.final_hold=0.0"]
ARCH_DISCRETIZATION = ["discretization.elements=60", "discretization.rtol=1e-7",
                       "discretization.atol=1e-9", "output.interval=0.005",
                       "output.frame_interval=0.005"]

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


def case_scene(name: str, extra: list[str] = ()):
    scene, overrides = CASES[name]
    return load_scene(SCENES_DIR / f"{scene}.toml", [*overrides, *extra])


def reference_discretization(name: str) -> list[str]:
    return ARCH_DISCRETIZATION if CASES[name][0] == "arch" else REFERENCE_DISCRETIZATION


def write_reference(name: str, out: Path) -> dict:
    disc = reference_discretization(name)
    scene = case_scene(name, disc)
    res = run_scene(scene, solver="mol", out_dir=None, quiet=True)
    c = res.columns
    out.mkdir(parents=True, exist_ok=True)
    cols = ("t", "C", "E", "Ym", "tip_x", "tip_y")
    np.savetxt(out / f"{name}.csv", np.column_stack([c[k] for k in cols]), delimiter=",",
               header=",".join(cols), comments="", fmt="%.10g")
    s = res.summary
    meta = {"case": name, "scene": CASES[name][0], "overrides": CASES[name][1],
            "discretization": disc, "C_c": s.get("C_c"),
            "Omega_c": s.get("Omega_c"), "direction": s.get("direction"),
            "snapped": s.get("snapped"), "Ym_final": s.get("Ym_final"),
            "wall_time": s["wall_time"]}
    (out / f"{name}.json").write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def read_reference(name: str, directory: Path = DATA_DIR) -> tuple[dict, dict]:
    data = np.genfromtxt(directory / f"{name}.csv", delimiter=",", names=True)
    cols = {k: np.asarray(data[k]) for k in data.dtype.names}
    return cols, json.loads((directory / f"{name}.json").read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m runs.reference", description=__doc__.split(
        "\n\n")[0])
    ap.add_argument("--out", default=str(DATA_DIR))
    ap.add_argument("--case", action="append", choices=sorted(CASES))
    args = ap.parse_args(argv)
    for name in args.case or CASES:
        meta = write_reference(name, Path(args.out))
        print(f"{name:24s} C_c={meta['C_c']} dir={meta['direction']} snapped={meta['snapped']}"
              f" wall={meta['wall_time']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
