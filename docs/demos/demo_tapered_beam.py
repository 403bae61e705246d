# %% [markdown]
# # A tapered beam
#
# Nothing in gyrorod assumes a uniform section. The bending stiffness $B(s)$, the mass per
# length $\rho A(s)$ and the natural curvature $\kappa_0(s)$ are coefficients of the weak form
# (and of the method-of-lines equation), so a beam whose thickness $h(s)$ varies needs a
# different scene, not different code. In units of the clamped section ($S = 1$), with
# $b(S) = (h/h_1)^3$ and $m(S) = h/h_1$, the straight cantilever's linear buckling problem under
# its own centrifugal load is, for $\delta = L/R \to 0$,
#
# $$
# (b\,\theta')' + \mathcal C\, M(S)\,\theta = 0, \qquad M(S) = \int_0^S m, \qquad
# b\,\theta'(0) = 0,\ \theta(1) = 0,
# $$
#
# and for $\delta > 0$ the load varies along the rod too. A lighter, softer tip carries less
# of the centrifugal load, so the threshold $\mathcal C^\star$ (in units of the clamped section's
# $\mathcal C$) rises.
#
# This demo takes the shipped tapered cantilever (1.2 mm at the free end to 1.85 mm at the
# clamp), computes its $\mathcal C^\star$ by the FE eigenproblem (SLEPc, P2 elements, what
# `gyrorod buckling` prints), **checks it against an independent shooting solution**
# (`fem.references.tapered_threshold`, scipy only), and ramps it beside the uniform beam.

# %%
import os
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import runs
from fem.references import tapered_threshold

QUICK = "--quick" in sys.argv[1:] or os.environ.get("GYROROD_DEMO_QUICK") == "1"
OUT = Path(os.environ.get("GYROROD_DEMO_OUT", "results/demos")) / "tapered_beam"

# %% [markdown]
# ## The section
#
# `geometry.thickness` takes a number, a linear profile `{inner = ..., outer = ...}` or a table
# `{s = [...], values = [...]}` (s in m from the inner end). The shipped file uses the linear one.

# %%
tapered = runs.load_scene(runs.SCENES_DIR / "cantilever_tapered.toml")
L = tapered.geometry.length
print("thickness:", tapered.geometry.thickness)
h_free, h_clamp = tapered.thickness_at(0.0), tapered.thickness_at(L)
print(f"h(0) = {1e3 * h_free:.3f} mm, h(L) = {1e3 * h_clamp:.3f} mm")

# %% [markdown]
# ## The threshold, two ways
#
# `runs.scene_buckling` solves the FE eigenproblem at `elements` and half as many; their
# difference, scaled by the eigenvalue's order 4, is the printed mesh error estimate.

# %%
elements = 16 if QUICK else 32
fe = runs.scene_buckling(tapered, elements=elements)
ratio = h_free / h_clamp
shooting = tapered_threshold(ratio, delta=tapered.groups().delta)
print(
    f"C* FE ({elements} P2) = {fe['C_star_fe']:.9f} +- {fe['C_star_fe_error']:.1e} (mesh estimate)"
)
print(f"C* shooting        = {shooting:.9f}; difference {fe['C_star_fe'] - shooting:.1e}")
print(f"Omega* = {fe['Omega_star']:.3f} rad/s")
for note in fe["notes"]:
    print("note:", note)

# %%
assert abs(fe["C_star_fe"] - shooting) < 1e-5 * shooting, "FE and shooting thresholds agree"
assert abs(fe["C_star_fe"] - shooting) < 10 * fe["C_star_fe_error"] + 1e-9

# %% [markdown]
# The uniform beam of the same clamped section, for scale:

# %%
straight = runs.load_scene(runs.SCENES_DIR / "cantilever_straight.toml")
uniform = runs.scene_buckling(straight, elements=elements)
print(
    f"uniform C* = {uniform['C_star_fe']:.6f}, tapered / uniform = "
    f"{fe['C_star_fe'] / uniform['C_star_fe']:.4f}"
)

# %% [markdown]
# ## Ramping both
#
# A slow ramp ($\alpha = 1.5$ rad/s²) takes each beam through its threshold; the onset
# $\mathcal C_c$ ($|Y_m| = 0.15$) lies a few per cent above its $\mathcal C^\star$ for both.

# %%
sets = ["loading.alpha=1.5"]
if QUICK:
    sets += ["loading.hold_time=0.2", "loading.omega_e=12", "discretization.error_estimate=false"]
ramps = {}
for name, scene, C_star in (
    ("uniform", straight, uniform["C_star_fe"]),
    ("tapered", tapered, fe["C_star_fe"]),
):
    res = runs.run_scene(runs.load_scene(runs.SCENES_DIR / f"{scene.name}.toml", sets), quiet=True)
    ramps[name] = res
    print(f"{name}: C_c = {res.summary['C_c']:.4f}, C_c / C* = {res.summary['C_c'] / C_star:.4f}")

# %%
fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.4))
s = np.linspace(0, L, 50)
a1.plot(1e3 * s, 1e3 * tapered.thickness_at(s), label="tapered")
a1.plot(1e3 * s, 1e3 * straight.thickness_at(s), label="uniform")
a1.set(xlabel="s [mm] (0: free end)", ylabel="h [mm]")
a1.legend()
k = tapered.groups().centrifugal_per_omega2
for name, res in ramps.items():
    a2.plot(k * res.columns["Omega"] ** 2, res.columns["Ym"], label=name)
for C_star in (uniform["C_star_fe"], fe["C_star_fe"]):
    a2.axvline(C_star, color="grey", ls=":", lw=0.8)
a2.set(xlabel=r"$\mathcal{C}$ (clamped section)", ylabel=r"$Y_m$", xlim=(0, 12))
a2.legend()
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "tapered.png", dpi=120, bbox_inches="tight")
print(f"wrote {OUT / 'tapered.png'}")
