"""Synthetic run directories for the render tests, written with the writers a real run uses.

A straight rod at rest in every frame (frame k at arm angle ``phis[k]``), so the shape, the
section and the arm angle are known exactly.
"""

from pathlib import Path

import numpy as np
import tomli_w

from postprocess.io import TimeseriesWriter, write_summary
from postprocess.vtu import PVDWriter

L, R, B_WIDTH, EI = 0.04, 0.10, 0.01, 1e-5
FRAME_DT = 0.1


def synthetic_run(
    d: Path,
    phis=(0.0,),
    thickness=0.00185,
    tension=0.5,
    n=41,
    *,
    with_loads=True,
    complete=True,
    support="cantilever",
    dense: int = 1,
    summary: dict | None = None,
) -> Path:
    """A run directory of a straight rod at rest in every frame, frame k at arm angle phis[k].

    ``with_loads=False`` mimics a run from before phi was an output (no phi column, no field
    data); ``dense``: time-series rows per frame interval (phi linear between frames, the free
    end ``tip_x, tip_y`` at rest); ``summary``: more keys for summary.json.
    """
    d.mkdir(parents=True, exist_ok=True)
    scene = {
        "geometry": {"length": L, "width": B_WIDTH, "radius": R, "thickness": thickness},
        "support": {"kind": support},
    }
    (d / "scene.toml").write_text(tomli_w.dumps(scene))
    S = np.linspace(0.0, 1.0, n)
    h = (
        np.full(n, thickness)
        if not isinstance(thickness, dict)
        else thickness["inner"] + (thickness["outer"] - thickness["inner"]) * S
    )
    t = np.arange(len(phis)) * FRAME_DT
    pvd = PVDWriter(d, L, R, EI)
    cols = ["t", "Omega", "dOmega", "Ym", "tip_x", "tip_y"] + (["phi"] if with_loads else [])
    ts = TimeseriesWriter(d / "timeseries.csv", columns=cols)
    omega = np.gradient(np.asarray(phis, float), t) if len(phis) > 1 else np.zeros(1)
    rows = np.arange((len(phis) - 1) * dense + 1) * FRAME_DT / dense
    for tr in rows:
        ts.write(
            {
                "t": tr,
                "Omega": np.interp(tr, t, omega),
                "dOmega": 0.0,
                "Ym": 0.0,
                "tip_x": R - L,
                "tip_y": 0.0,
                "phi": np.interp(tr, t, phis),
            }
        )
    ts.close()
    for k, phi in enumerate(phis):
        NX = np.full(n, tension * L**2 / EI)  # tension [N] = EI/L^2 NX along theta = 0
        loads = dict(omega=omega[k], domega=0.0, phi=phi) if with_loads else {}
        pvd.write(
            t[k],
            S,
            S,
            np.zeros(n),
            np.zeros(n),
            NX,
            np.zeros(n),
            np.zeros(n),
            width=B_WIDTH,
            thickness=h,
            **loads,
        )
    info = {"scene": "synthetic", "solver": "none", "complete": complete, **(summary or {})}
    write_summary(d / "summary.json", info)
    return d


def rod_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the rod coloured by a positive tension: saturated red (everything else drawn —
    background, clamp, arm, text, scale bar — is grey)."""
    rgb = img[..., :3].astype(int)
    mask = (rgb[..., 0] - np.maximum(rgb[..., 1], rgb[..., 2])) > 60
    mask[:, int(0.84 * img.shape[1]) :] = False  # the scalar bar (its red end)
    return mask


SHORT = [
    "loading.kind='constant'",
    "loading.omega=11.0",
    "loading.duration=0.2",
    "geometry.natural_curvature=1.5",
    "discretization.elements=8",
    "discretization.time_step=4e-3",
    "output.interval=0.01",
    "output.frame_interval=0.04",
]
"""A short real cantilever run: 0.2 s at constant Omega, frames every 0.04 s (6 frames)."""


def short_run(out: Path, fields=("timeseries", "vtu", "centreline")) -> Path:
    """Run :data:`SHORT` into ``out`` with ``gyrorod run`` (its outputs: ``fields``)."""
    from runs.cli import main

    sets = [*SHORT, f"output.fields={list(fields)!r}"]
    args = ["run", "cantilever_straight", "--out", str(out), "--quiet"]
    assert main(args + [a for s in sets for a in ("--set", s)]) == 0
    return out
