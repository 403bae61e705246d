# %% [markdown]
# # The arch's snap
#
# A beam of length $L$ clamped at both ends, the inner clamp moved $\chi L$ towards the outer
# one, buckles into an arch; it has two stable states, bulging towards $+y$ or $-y$. On the
# spinning arm the roles of the two fictitious forces swap compared with a cantilever: the
# Euler force $-\rho A\dot\Omega\,\mathbf e_z\times\mathbf r$ pushes the arch sideways and, if
# the angular acceleration is large enough, *snaps* it into the other state, while the
# centrifugal force only makes its shape asymmetric (the paper's Fig. 4).
#
# The rest state is Euler's elastica, which has a closed form. With the parameter $m = k^2$ of
# the complete elliptic integrals $K(m)$, $E(m)$, a clamped-clamped elastica of end shortening
# $\chi$ has
#
# $$
# \frac{E(m)}{K(m)} = 1 - \frac{\chi}{2}, \qquad
# Y_m(0) = \frac{y(L/2)}{L} = \frac{\sqrt m}{K(m)}
# \quad\bigl(\approx \tfrac{2}{\pi}\sqrt\chi \text{ for small } \chi\bigr),
# $$
#
# from four quarter-waves of the inflectional elastica, whose thrust is $P = 16 K(m)^2 B/L^2$.
#
# This demo
#
# 1. computes that height with scipy alone and **checks the FE solver's rest state against it**;
# 2. runs the shipped arch (VPS22, $\chi = 0.05$, $\Omega$ from 5 to 12 rad/s) at
#    $\alpha = 5$ rad/s², below its snapping threshold, and at the shipped $\alpha = 20$
#    rad/s², above it, and reads the two snap readings from the summary: `snapped_first_passage`
#    (the midpoint entered the other well at least once, at `t_snap`) and `snapped` (it is still
#    there, on average, over the final hold, or certified there).

# %%
import os
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

import runs

QUICK = "--quick" in sys.argv[1:] or os.environ.get("GYROROD_DEMO_QUICK") == "1"
OUT = Path(os.environ.get("GYROROD_DEMO_OUT", "results/demos")) / "arch_snap"

# %% [markdown]
# ## The rest state, exactly

# %%
chi = 0.05
m = brentq(lambda m: ellipe(m) / ellipk(m) - (1 - chi / 2), 1e-12, 0.99)
Ym_exact = np.sqrt(m) / ellipk(m)
print(
    f"chi = {chi}: m = {m:.8f}, Ym(0) = {Ym_exact:.8f} (small-chi limit {2 / np.pi * chi**0.5:.5f})"
)

# %% [markdown]
# ## Two ramps
#
# The shipped arch steps adaptively (tolerance $10^{-5}$ on 32 P2 elements, generalized-α at
# $\rho_\infty = 0.8$): long steps through the ramp, short ones through the snap and the ringing
# of the arrest. The demo shortens the 2 s hold before the ramp to 0.3 s and the final hold to
# 0.3 s. Its quick mode holds 0.1 s each, loosens the tolerance to $10^{-4}$ and skips the two
# kinds of companion runs: the error estimate's and the outcome check's (which reruns the arch
# one level finer to say whether the outcome is resolved). Each run stops once its outcome is
# certified: its energy in the rotating frame is below the barrier between the two wells, so
# the arch can no longer leave the well it is in.

# %%
if QUICK:
    sets = [
        "loading.hold_time=0.1",
        "loading.final_hold=0.1",
        "discretization.tolerance=1e-4",
        "discretization.error_estimate=false",
        "discretization.outcome_check=false",
    ]
else:
    sets = ["loading.hold_time=0.3", "loading.final_hold=0.3"]

results = {}
for alpha in (5.0, 20.0):
    scene = runs.load_scene(runs.SCENES_DIR / "arch.toml", [f"loading.alpha={alpha}", *sets])
    results[alpha] = res = runs.run_scene(scene, quiet=True)
    s = res.summary
    t_snap = "-" if s["t_snap"] is None else f"{s['t_snap']:.4f} s"
    cert = s["outcome_certified"]
    # a run cut at its certificate has no whole final hold to average: the certified well
    # stands for the settled reading (+1 home, -1 the other well)
    if cert["well"] is None:
        settled = f"final-hold mean Ym = {s['Ym_post_mean']:+.4f} (not certified)"
    else:
        settled = f"certified in well {cert['well']:+d} at {cert['time']:.3f} s"
    print(
        f"alpha = {alpha:4.1f} rad/s^2 (E = {s['groups']['E_alpha']:.1f}): "
        f"snapped (first passage) {s['snapped_first_passage']}, t_snap = {t_snap}, "
        f"snapped and stayed {s['snapped']}, {settled}, "
        f"outcome resolved: {s.get('outcome_resolved')}, "
        f"{s['solver_stats']['steps']} steps, wall {s['wall_time']:.1f} s"
    )

# %% [markdown]
# ## The check
#
# Every run starts from the rest state (the FE solver finds it by a static solve on its own
# mesh), so the first row of the time series is the FE elastica.

# %%
Ym0 = results[20.0].columns["Ym"][0]
rel = abs(Ym0 - Ym_exact) / Ym_exact
print(f"FE rest height Ym(0) = {Ym0:.8f}, exact {Ym_exact:.8f}, relative error {rel:.1e}")
assert rel < 1e-4, "the FE rest state is the exact clamped-clamped elastica"
assert not results[5.0].summary["snapped_first_passage"] and results[20.0].summary["snapped"]

# %% [markdown]
# ## The picture
#
# $Y_m(t)$ through both ramps, and the shapes before the snap and at the end (kept in memory
# because nothing was written to disk: `RunResult.frames` holds the centreline of every frame).

# %%
fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
for alpha, res in results.items():
    a1.plot(res.columns["t"], res.columns["Ym"], label=rf"$\alpha$ = {alpha:g} rad/s$^2$")
a1.axhline(0, color="grey", lw=0.6)
a1.set(xlabel="t [s]", ylabel=r"$Y_m$", title="midpoint deflection")
a1.legend()
snap = results[20.0]
for frame, label in ((snap.frames[0], "rest"), (snap.frames[-1], "end")):
    a2.plot(frame.X, frame.Y, label=label)
a2.set(xlabel="X = (x - R + L)/L", ylabel="Y = y/L", aspect="equal")
a2.set_title(r"$\alpha$ = 20 rad/s$^2$")
a2.legend(loc="lower left")
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "snap.png", dpi=120, bbox_inches="tight")
print(f"wrote {OUT / 'snap.png'}")
