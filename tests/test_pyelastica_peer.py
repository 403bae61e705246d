"""The PyElastica peer (``python -m runs.studies.pyelastica_peer``) solves gyrorod's equations.

Skipped unless the optional extra is installed (``pip install 'gyrorod[peer]'``). Two short runs
of the straight benchmark cantilever under a smooth 0.5 s spin-up to Omega_1 = 6 rad/s (C = 2.8,
below the Greenhill threshold C* = 7.84) and a 0.2 s hold, n = 20 elements, r_c = 1 mm:

- with the Euler force off, the rod stays straight and the axial force of the clamped element
  is the centrifugal compression rhoA Omega^2 L (R - L/2) of a straight rod within 2 %
  (measured: 0.04 %), and the free end has moved outwards by the axial shortening within 1 %
  (a wrong sign or factor of the centrifugal force, of rhoA or of EA_c fails this);
- with every term on, Ym(t) agrees with gyrorod's MoL solver (N = 40) within 1 % of max |Ym|
  (measured: 0.16 %). A wrong sign of the Euler force fails this (Ym changes sign), so do the
  damping left out (4.1 % off) and PyElastica's usual node-on-clamp discretisation (17 % off at
  n = 20, first order in dl). The Coriolis force is too weak in this run to be checked by it
  (left out: 0.18 % instead of 0.16 %).

The first run on a machine compiles PyElastica's numba kernels (~20 s, cached afterwards). The
peer runs as a user runs it, on a scene file (``--scene FILE --json``).
"""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import tomli_w

from runs.scene import load_scene
from tests.support.processes import python_module

if importlib.util.find_spec("elastica") is None:
    pytest.skip(
        "PyElastica is not installed (pip install 'gyrorod[peer]')", allow_module_level=True
    )

OMEGA_1, T_RAMP, T_HOLD = 6.0, 0.5, 0.2


def _spin_up(extra=()):
    from runs.scene import SCENES_DIR

    scene = load_scene(
        SCENES_DIR / "cantilever_straight.toml",
        ["output.interval=0.01", "output.frame_interval=0.01", *extra],
    )

    def omega(t):
        u = np.clip(np.asarray(t, float) / T_RAMP, 0.0, 1.0)
        return OMEGA_1 * u**3 * (10.0 - 15.0 * u + 6.0 * u**2)

    def domega(t):
        u = np.clip(np.asarray(t, float) / T_RAMP, 0.0, 1.0)
        return OMEGA_1 / T_RAMP * 30.0 * u**2 * (1.0 - u) ** 2

    return scene.with_program(omega, domega, T_RAMP + T_HOLD)


def _peer(scene, tmp_path, n=20, r=1e-3):
    """(t, Ym, stats) of the peer on ``scene`` (written to a scene file)."""
    path = tmp_path / "scene.toml"
    path.write_text(tomli_w.dumps(scene.to_dict()))
    p = python_module(
        "runs.studies.pyelastica_peer",
        *("--scene", str(path), "--elements", str(n), "--radius", str(r), "--json"),
    )
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    return np.asarray(out["t"]), np.asarray(out["Ym"]), out["stats"]


def test_centrifugal_compression_of_a_straight_rod(tmp_path):
    scene = _spin_up(["physics.euler=false"])
    _, ym, st = _peer(scene, tmp_path)
    g, geo = scene.groups(), scene.geometry
    L, R = geo.length, geo.radius
    N_clamp = g.rhoA * OMEGA_1**2 * L * (R - L / 2)  # compression at the clamp, N
    assert st["z_max"] == 0.0
    assert np.max(np.abs(ym)) < 1e-3  # only the Coriolis force of the axial motion bends it
    assert st["clamp_axial_force"] < 0.0  # compressed, not stretched
    assert st["clamp_axial_force"] == pytest.approx(-N_clamp, rel=0.02)
    # the free end moved outwards by the axial shortening int N / EA_c ~ 1e-5 m, plus that of
    # the clamped element's half outside the clamp (dl / 2 at the clamp's strain)
    EA_c = 4.0 * g.EI / 1e-3**2
    s = np.linspace(0.0, L, 401)  # from the clamp
    x = R - s
    shortening = np.trapezoid(g.rhoA * OMEGA_1**2 * (x**2 - (R - L) ** 2) / 2 / EA_c, s)
    dl = L / (20 - 0.5)
    shortening += N_clamp / EA_c * dl / 2
    assert st["tip_x"] - (R - L) == pytest.approx(shortening, rel=0.01)


def test_spin_up_agrees_with_mol(tmp_path):
    from runs.run import run_scene

    scene = _spin_up(
        ["discretization.elements=40", "discretization.rtol=1e-6", "discretization.atol=1e-8"]
    )  # the MoL's keys; the peer ignores them
    t, ym, _ = _peer(scene, tmp_path)
    ref = run_scene(scene, solver="mol", out_dir=None, quiet=True)
    assert np.allclose(ref.columns["t"], t)
    ym_ref = ref.columns["Ym"]
    peak = np.max(np.abs(ym_ref))
    assert peak > 0.02 and ym_ref[np.argmax(np.abs(ym_ref))] < 0  # bent towards -y
    assert np.max(np.abs(ym - ym_ref)) < 0.01 * peak
