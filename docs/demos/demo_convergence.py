# %% [markdown]
# # Mesh and time-step convergence
#
# Before trusting a number, refine and watch it settle at the rate the method promises. The FE
# solver discretizes the rod with mixed P2–P2–DG1 elements in $(X, Y, \theta, N)$ and steps it in
# time with generalized-α; at the mesh vertex $S = 1/2$ where the midpoint deflection
# $Y_m = y(L/2)/L$ is read, P2 converges at order 4 in the element length $h$, and
# generalized-α is second order in the step $\Delta t$:
#
# $$
# \max_t |Y_m^{h,\Delta t}(t) - Y_m(t)| \approx c_s h^4 + c_t \Delta t^2 .
# $$
#
# `runs.convergence_study` runs a scene on a ladder of meshes at one time step (or of steps on
# one mesh), takes the finest level as the reference and fits the order over the levels. This
# demo runs both ladders on the straight cantilever at $\alpha = 10$ rad/s² (the whole run:
# pre-load, hold, ramp, buckling and post-buckling) and **checks the two fitted orders: about 4
# in space and 2 in time**. The command line does the same with `gyrorod convergence`.

# %%
import os
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import runs

QUICK = "--quick" in sys.argv[1:] or os.environ.get("GYROROD_DEMO_QUICK") == "1"
OUT = Path(os.environ.get("GYROROD_DEMO_OUT", "results/demos")) / "convergence"

# %% [markdown]
# ## The scene
#
# The levels run without error estimate or accuracy target: the study measures the errors
# itself. The quick mode shortens the 2 s hold to 0.2 s and the ramp's end to 12 rad/s, which
# still buckles the beam (at about 10 rad/s), and uses coarser ladders.

# The shipped scene leaves the integrator to accuracy on demand (`auto`); this study is of
# generalized-α, so it names it.

# %%
sets = ["loading.alpha=10", "discretization.integrator='generalized-alpha'"]
if QUICK:
    sets += ["loading.hold_time=0.2", "loading.omega_e=12"]
scene = runs.load_scene(runs.SCENES_DIR / "cantilever_straight.toml", sets)

elements = [4, 8, 16] if QUICK else [4, 8, 16, 32]
steps = [4e-3, 2e-3, 1e-3] if QUICK else [4e-3, 2e-3, 1e-3, 5e-4]

# %% [markdown]
# ## In space: elements at a fixed step
#
# The fixed step is small enough that the time error, common to every level, cancels in the
# differences to the finest level; what is left is the mesh's.

# %%
space = runs.convergence_study(scene, elements=elements, time_steps=[1e-3])
for lv in space.levels[:-1]:
    order = "" if np.isnan(lv.order) else f", order {lv.order:.2f}"
    print(f"  {lv.elements:3d} elements: max |dYm| = {lv.error:.3e}{order}")
print(f"  {space.levels[-1].elements:3d} elements: the reference")
print(f"fitted order in space: {space.fitted_order:.2f}")

# %% [markdown]
# ## In time: steps on a fixed mesh

# %%
time_ = runs.convergence_study(scene, elements=[16], time_steps=steps)
for lv in time_.levels[:-1]:
    order = "" if np.isnan(lv.order) else f", order {lv.order:.2f}"
    print(f"  dt = {1e3 * lv.time_step:5.2f} ms: max |dYm| = {lv.error:.3e}{order}")
print(f"  dt = {1e3 * time_.levels[-1].time_step:5.2f} ms: the reference")
print(f"fitted order in time: {time_.fitted_order:.2f}")

# %% [markdown]
# ## The check
#
# The orders are measured over the whole run, through the buckling, not on a smooth test
# problem; they scatter a little about the theoretical values (the finest level is a
# reference with an error of its own, and at 4 elements the mesh is barely in the asymptotic
# range).

# %%
assert 3.5 < space.fitted_order < 5.5, f"P2 at the vertex: order 4, got {space.fitted_order}"
assert 1.7 < time_.fitted_order < 2.6, f"generalized-alpha: order 2, got {time_.fitted_order}"

# %% [markdown]
# ## The picture

# %%
fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
for ax, study, h, label, p in (
    (a1, space, [1 / lv.elements for lv in space.levels], "element length h = 1/N", 4),
    (a2, time_, [lv.time_step for lv in time_.levels], r"time step $\Delta t$ [s]", 2),
):
    h, e = np.array(h[:-1]), np.array([lv.error for lv in study.levels[:-1]])
    ax.loglog(h, e, "o-", label=f"fitted order {study.fitted_order:.2f}")
    ax.loglog(h, e[-1] * (h / h[-1]) ** p, "k:", label=f"order {p}")
    ax.set(xlabel=label, ylabel=r"max$_t$ |$\Delta Y_m$|")
    ax.legend()
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "convergence.png", dpi=120, bbox_inches="tight")
print(f"wrote {OUT / 'convergence.png'}")
