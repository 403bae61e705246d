# %% [markdown]
# # Cantilever buckling and its direction
#
# A straight cantilever of length $L$ is clamped at radius $R$ on an arm whose angular velocity
# $\Omega(t)$ is ramped up at $\dot\Omega = \alpha$. The centrifugal force $\rho A\Omega^2 r$
# compresses it along its axis, like a column under its own weight turned inside out; past a
# critical $\Omega$ it buckles. The Euler force $-\rho A\dot\Omega\,\mathbf e_z\times\mathbf r$
# pushes every section sideways, towards $-y$: it is an imperfection that picks the side.
# A beam made with a natural curvature $\kappa_0$ is a second imperfection; the two compete.
#
# In the dimensionless variables of the paper's Supplemental Material (lengths by $L$, time by
# $t^* = (\rho A L^4/B)^{1/2}$, forces by $B/L^2$) the loading enters through the centrifugal
# and Euler numbers
#
# $$
# \mathcal C(t) = \frac{\rho A\,\Omega^2 R L^3}{B}, \qquad
# \mathcal E(t) = \frac{\rho A\,\dot\Omega\, R L^3}{B},
# $$
#
# and the weakly-nonlinear analysis of the S.M. gives, near the threshold $\mathcal C^\star$ of
# the straight rod, the amplitude equation
#
# $$
# c_3 A^3 - c_2(\mathcal C - \mathcal C^\star) A + (\hat\kappa_0 - c_1\mathcal E) = 0,
# \qquad \hat\kappa_0 = L\kappa_0 .
# $$
#
# The constant term decides the side: a rod buckles towards $+y$ if
# $\hat\kappa_0 > c_1\mathcal E$ and towards $-y$ otherwise, i.e. with its curvature below
# $\mathcal E_c = \hat\kappa_0/c_1$ and with the Euler force above it.
#
# This demo
#
# 1. loads the shipped straight cantilever, prints its dimensionless groups and computes
#    $\mathcal C^\star$, $c_1$ at its $\delta = L/R$ by shooting (independently of the FE solver);
# 2. ramps it slowly ($\alpha = 1.5$ rad/s²) and compares the onset $\mathcal C_c$ (where
#    $|Y_m| = |y(L/2)|/L$ first reaches 0.15, the paper's definition) with $\mathcal C^\star$;
# 3. runs the beams with $\kappa_0 = \pm 1.5$ m⁻¹ at $\alpha = 2$ and $10$ rad/s² (the paper's
#    Fig. 3a, b) and **checks that every buckling direction is the one the amplitude
#    equation predicts**.

# %%
import os
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import runs
from fem.weakly_nonlinear import weakly_nonlinear_constants

QUICK = "--quick" in sys.argv[1:] or os.environ.get("GYROROD_DEMO_QUICK") == "1"
OUT = Path(os.environ.get("GYROROD_DEMO_OUT", "results/demos")) / "cantilever_buckling"

# %% [markdown]
# ## The rod and its threshold
#
# A scene is a TOML file in SI units; `--set`-style overrides are applied on loading. The quick
# mode shortens the 2 s hold before the ramp and skips the error bars (the companion runs of the
# error estimate), which this check does not need.

# %%
quick = ["loading.hold_time=0.2", "discretization.error_estimate=false"] if QUICK else []
straight = runs.load_scene(runs.SCENES_DIR / "cantilever_straight.toml", quick)

g = straight.groups()
print(f"t* = {g.t_star:.4f} s, delta = L/R = {g.delta:.4f}, Upsilon = {g.damping_number:.4f}")
print(f"C/Omega^2 = {g.centrifugal_per_omega2:.5f} s^2")

wnl = weakly_nonlinear_constants(g.delta)
C_star, c1 = wnl["C_star"], wnl["c1"]
print(f"shooting at delta = {g.delta:.4f}: C* = {C_star:.5f}, c1 = {c1:.5f}")
print(f"C* is reached at Omega* = {g.omega_for_centrifugal_number(C_star):.3f} rad/s")

# %% [markdown]
# ## A slow ramp buckles near the threshold
#
# `runs.run_scene` runs the FE solver (the default `solver.kind`) and returns the time series
# (SI units) and the summary, which holds the onset: `C_c`, `Omega_c`, `t_c`, and the buckling
# `direction` (the sign of $Y_m$ there).

# %%
slow = runs.run_scene(
    runs.load_scene(runs.SCENES_DIR / "cantilever_straight.toml", ["loading.alpha=1.5", *quick]),
    quiet=True,
)
s = slow.summary
print(
    f"alpha = 1.5 rad/s^2 (E = {s['groups']['E_alpha']:.3f}): C_c = {s['C_c']:.4f} "
    f"(Omega_c = {s['Omega_c']:.3f} rad/s), direction {s['direction']:+d}, "
    f"C_c / C* = {s['C_c'] / C_star:.4f}"
)
if s.get("estimate"):
    print(f"  error bar of C_c: {s['estimate']['C_c']:.2g}")

# %% [markdown]
# The onset lies a few per cent above $\mathcal C^\star$: the 0.15 level is reached somewhat
# after the pitchfork, and the ramp's Euler force, small here, unfolds it. The straight rod buckles
# towards $-y$, the side of the Euler force.

# %%
assert s["direction"] == -1, "a straight cantilever buckles towards the Euler force (-y)"
assert abs(s["C_c"] / C_star - 1) < 0.05, "a slow ramp buckles within 5 % of C*"

# %% [markdown]
# ## Curvature against the Euler force
#
# The same beam with $\kappa_0 = \pm 1.5$ m⁻¹ ($\hat\kappa_0 = \pm 0.06$). At each $\alpha$
# the Euler number during the ramp is $\mathcal E = (\mathcal C/\Omega^2)\,\alpha$; the
# amplitude equation predicts the side from the sign of $\hat\kappa_0 - c_1\mathcal E$.

# %%
cases = {}
for kappa0 in (+1.5, -1.5):
    for alpha in (2.0, 10.0):
        scene = runs.load_scene(
            runs.SCENES_DIR / "cantilever_straight.toml",
            [f"geometry.natural_curvature={kappa0}", f"loading.alpha={alpha}", *quick],
        )
        res = runs.run_scene(scene, quiet=True)
        gr = scene.groups()
        E = gr.centrifugal_per_omega2 * alpha
        predicted = int(np.sign(gr.kappa0_hat - c1 * E))
        cases[kappa0, alpha] = (res, predicted)
        print(
            f"kappa0 = {kappa0:+.1f} 1/m, alpha = {alpha:4.1f} rad/s^2: E = {E:.3f} "
            f"(E_c = {abs(gr.kappa0_hat) / c1:.3f}), C_c = {res.summary['C_c']:.3f}, "
            f"direction {res.summary['direction']:+d}, predicted {predicted:+d}"
        )

# %% [markdown]
# At $\alpha = 10$ rad/s² the Euler force wins and both beams buckle towards $-y$; at
# $\alpha = 2$ rad/s² each follows its own curvature (the paper's Fig. 3a, b).

# %%
for (kappa0, alpha), (res, predicted) in cases.items():
    assert res.summary["direction"] == predicted, (kappa0, alpha)
print("every buckling direction is the weakly-nonlinear prediction")

# %% [markdown]
# ## The picture
#
# $Y_m$ against $\mathcal C(t)$ for the five runs, the threshold $\mathcal C^\star$ dashed.

# %%
fig, ax = plt.subplots(figsize=(6.4, 4))
k = g.centrifugal_per_omega2
ax.plot(k * slow.columns["Omega"] ** 2, slow.columns["Ym"], "k", label=r"straight, $\alpha$ = 1.5")
for (kappa0, alpha), (res, _) in cases.items():
    ax.plot(
        k * res.columns["Omega"] ** 2,
        res.columns["Ym"],
        ls="-" if alpha == 2.0 else "--",
        label=rf"$\kappa_0$ = {kappa0:+.1f} 1/m, $\alpha$ = {alpha:g}",
    )
ax.axvline(C_star, color="grey", lw=0.8, ls=":")
ax.set(xlabel=r"centrifugal number $\mathcal{C}$", ylabel=r"$Y_m = y(L/2)/L$", xlim=(0, 16))
ax.legend(fontsize=8)
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "direction.png", dpi=120, bbox_inches="tight")
print(f"wrote {OUT / 'direction.png'}")
