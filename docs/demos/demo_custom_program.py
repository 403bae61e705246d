# %% [markdown]
# # Your own Ω(t) from Python
#
# The shipped scenes follow the paper's protocol: a pre-load ramp to $\Omega_0$, a hold, a
# ramp at constant $\dot\Omega = \alpha$ with smooth jerk intervals. Any other program is a
# Python function away: `Scene.with_program(omega, domega, duration)` takes $\Omega(t)$ in
# rad/s and its derivative $\dot\Omega(t)$ in rad/s², checks that the second is the derivative
# of the first, and tabulates both (a cubic Hermite table, refined until it reproduces them to
# about $10^{-10}$ of their scale). The run's `scene.toml` then holds the table as
# `[loading] kind = "samples"`, so `gyrorod run DIR/scene.toml` reruns the same loading.
#
# Here the arm spins up like a motor with a first-order response, squared so that it starts
# smoothly (a jump in $\dot\Omega$ at $t = 0$ is an inconsistent start that costs the time
# integrator an order):
#
# $$
# \Omega(t) = \Omega_e\,\bigl(1 - e^{-t/\tau}\bigr)^2, \qquad
# \dot\Omega(t) = \frac{2\Omega_e}{\tau}\,\bigl(1 - e^{-t/\tau}\bigr)\,e^{-t/\tau}.
# $$
#
# The Euler force is largest early, when $\Omega$ is still small; the centrifugal number
# $\mathcal C \propto \Omega^2$ passes the threshold later. The arm's angle
# $\varphi(t) = \int_0^t \Omega$, which the lab-frame view of a run turns the rod by, has the
# closed form
#
# $$
# \varphi(t) = \Omega_e\Bigl[t - 2\tau\bigl(1 - e^{-t/\tau}\bigr)
#              + \tfrac{\tau}{2}\bigl(1 - e^{-2t/\tau}\bigr)\Bigr],
# $$
#
# and **the demo checks the run's `phi` column against it**: the loading the solver saw is the
# one written down here.

# %%
import os
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import runs

QUICK = "--quick" in sys.argv[1:] or os.environ.get("GYROROD_DEMO_QUICK") == "1"
OUT = Path(os.environ.get("GYROROD_DEMO_OUT", "results/demos")) / "custom_program"

# %% [markdown]
# ## The program

# %%
omega_e, tau = 14.0, 1.0  # rad/s, s
duration = 4.0 if QUICK else 6.0


def omega(t):
    """Omega(t) in rad/s."""
    return omega_e * (1 - np.exp(-t / tau)) ** 2


def domega(t):
    """dOmega/dt in rad/s^2."""
    return 2 * omega_e / tau * (1 - np.exp(-t / tau)) * np.exp(-t / tau)


def phi_exact(t):
    """The arm angle, the integral of Omega from 0 to t, in rad."""
    return omega_e * (t - 2 * tau * (1 - np.exp(-t / tau)) + tau / 2 * (1 - np.exp(-2 * t / tau)))


# %% [markdown]
# A derivative that does not match is refused before anything runs, with the largest
# mismatch and where it is:

# %%
quick = ["discretization.error_estimate=false", "output.fields=['timeseries', 'plots']"]
base = runs.load_scene(runs.SCENES_DIR / "cantilever_straight.toml", quick if QUICK else [])
try:
    base.with_program(omega, lambda t: 0.5 * domega(t), duration)
except runs.SceneError as exc:
    print("refused:", exc)

# %%
scene = base.with_program(omega, domega, duration)
print(f"tabulated: {len(scene.loading.samples_t)} samples over {duration} s")

# %% [markdown]
# ## The run
#
# `out_dir` makes the run write its directory (time series, summary, centreline, VTU frames for
# ParaView, a plot; the quick mode writes only the time series and the plot); without it
# nothing is written and the frames stay in memory.

# %%
out = OUT / "run"
res = runs.run_scene(scene, out_dir=out, quiet=True)
s = res.summary
print(
    f"C_c = {s['C_c']:.3f} at t_c = {s['t_c']:.3f} s (Omega_c = {s['Omega_c']:.3f} rad/s), "
    f"direction {s['direction']:+d}, final Ym = {s['Ym_final']:+.4f}"
)
print("files:", ", ".join(sorted(p.name for p in out.iterdir())))

# %% [markdown]
# ## The check

# %%
t, phi = res.columns["t"], res.columns["phi"]
err = np.max(np.abs(phi - phi_exact(t)))
print(f"phi(end) = {phi[-1]:.9f} rad, exact {phi_exact(t[-1]):.9f}; max |error| = {err:.1e} rad")
assert err < 1e-8 * phi[-1], "the run's arm angle is the integral of the program"
assert np.allclose(res.columns["Omega"], omega(t), rtol=0, atol=1e-8 * omega_e)

# %% [markdown]
# ## The picture
#
# $\Omega$, the Euler number $\mathcal E(t)$ and the midpoint deflection; the onset is where
# $|Y_m|$ first reaches 0.15.

# %%
g = scene.groups()
fig, ax = plt.subplots(3, 1, figsize=(6, 6), sharex=True)
ax[0].plot(t, res.columns["Omega"])
ax[0].set(ylabel=r"$\Omega$ [rad/s]")
ax[1].plot(t, g.centrifugal_per_omega2 * res.columns["dOmega"])
ax[1].set(ylabel=r"$\mathcal{E}$")
ax[2].plot(t, res.columns["Ym"])
ax[2].axvline(s["t_c"], color="grey", ls=":")
ax[2].set(ylabel=r"$Y_m$", xlabel="t [s]")
fig.savefig(OUT / "program.png", dpi=120, bbox_inches="tight")
print(f"wrote {OUT / 'program.png'}")
