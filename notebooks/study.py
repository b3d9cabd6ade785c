# %% [markdown]
# # A study: a small friction sweep and its results table
#
# One run gives one packing's φ_J. The chapter's questions are about trends: how the
# jamming point moves with friction, rate or damping. A *study* (a sweep) runs one scene
# over the values of one or more parameters (its *axes*) and analyses every run the same
# way, into Table 12.2 and the chapter's figures.
#
# Friction is the first trend: with Coulomb friction μ, tangential forces hold packings
# that would collapse without them, so a frictional packing jams looser (lower φ_J) and with
# fewer contacts (C_J falls from the frictionless isostatic 6 towards 4 = d + 1 as μ
# grows). This notebook runs μ = 0.1 and μ = 1 at N = 100, about half a minute on one core:
# small and fast enough that some of the analysis's checks fail, which the table flags
# (read on to see why).

# %%
import pandas as pd
from IPython.display import Image

import lmpflow

# %% [markdown]
# ## The sweep, as a mapping
#
# A sweep has a `name`, a `base` scene (here the shipped `default`), overrides `set` for
# every run (here: the scaled-down sizes and rates of the `tiny` sweep, and one window
# rate), and its `axes`. The shipped sweeps (`inputs/sweeps/*.toml`, `lmpflow sweep
# friction`) are TOML files with these keys.
#
# Runs that share everything up to the branch are run once: both friction values need
# their own packing (a *prepare*: generate, compress, load to the checkpoint p_z), and each
# prepare gets one branch (the window and the unloading). Finished runs live in a store
# beside the sweep folder and are reused when the sweep runs again.

# %%
spec = {
    "name": "nb-friction",
    "base": "default",
    "set": ["particles.n=100", "stages.gas.strain_rate=3e-2", "stages.relax.max_steps=2000",
            "stages.load.strain_rate=3e-3", "stages.load.until_p=2e-3",
            "stages.load_max.until_phi=0.62", "stages.window.until_p=3e-3",
            "stages.window.strain_rate=1e-3", "output.sample_every=200",
            "output.contacts_every=1000"],
    "axes": {"material.mu": [0.1, 1.0]},
}
analyses = lmpflow.study(spec, out="runs/nb-friction", progress=False)
print(len(analyses), "runs analysed:", ", ".join(
    f"mu = {a.params['mu']:g}" for a in analyses))

# %% [markdown]
# ## The results table
#
# `lmpflow.table` is Table 12.2 as a DataFrame: one row per run, each number with its
# uncertainty and the estimator it comes from, the state at p_z (φ_z, E_k/E_p there), the
# events counted in the window, and a `flags` column saying why a number is not to be
# trusted. Every other estimator is in the columns further right.

# %%
table = lmpflow.table(analyses)
table[["mu", "phi_J", "phi_J_err", "phi_J_estimator", "C_J", "C_J_err", "phi_z",
       "events_window"]].round(4)

# %% [markdown]
# Friction lowers φ_J, the chapter's first trend. The flags are worth reading: at this size
# and these rates (N = 100, loaded 30 times faster than the shipped `default`, p_z scaled
# down tenfold to 0.002)
# the checks fire, and the table says so rather than hiding it.

# %%
for _, row in table.iterrows():
    print(f"mu = {row['mu']:g}: phi_J = {row['phi_J']:.4f}; {row['flags'] or 'no flag'}")

# %% [markdown]
# A φ_J *at or past* φ_z is impossible for a packing in equilibrium (it was already
# jammed, at pressure p_z, at a lower φ). Here both rows have a reason. At μ = 0.1 the
# fast loading reached p_z before the packing had compacted, and the slow window then
# compacted it further, so the unloading that follows finds a φ_J a little above that φ_z.
# At μ = 1 the dilute gas, compressed at 3e-2, already carries a collisional pressure
# above p_z = 0.002 at φ ≈ 0.48: that φ_z is not a jammed state at all. The same fast
# unloading gives the μ = 1 packing a C_J below the isostatic bound d + 1 = 4. The
# shipped `friction` study (N = 500, the chapter's p_z = 0.022, slower rates, about an hour
# on two cores) is the protocol these checks are made for. Each ± is the fit's; only
# more seeds (an axis `particles.seed`) measure the spread between packings, several
# times larger.
#
# ## A chapter figure
#
# `lmpflow.figure` draws any chapter figure from the analyses; Figure 12.1 shows p,
# E_k/E_p and z* against φ for every run of the study.

# %%
path = lmpflow.figure("fig12_1", analyses, "runs/nb-friction/fig12_1.png")
Image(filename=str(path), width=720)
