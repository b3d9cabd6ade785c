# %% [markdown]
# # Quick start: a scene from scratch
#
# This notebook builds a simulation in Python, runs it small (N = 100 spheres, about ten
# seconds on one core), and reads back what it measured: the pressure, the kinetic to
# potential energy ratio and the coordination against the volume fraction φ, and the
# jamming point φ_J with its uncertainty.
#
# **The words.** A *scene* is the whole description of one simulation: the contact model
# (`material`), the particles, the time step (`integration`), what is written (`output`),
# and the protocol, an ordered list of *stages*. Each stage is one LAMMPS run with its own
# stopping condition: `generate` places a dilute gas, `compress` shrinks the periodic box at
# a constant strain rate until a volume fraction or pressure is reached, `relax` lets the
# packing settle, `checkpoint` saves the state, `decompress` expands the box until the
# packing unjams. The shipped scenes (`lmpflow run default`) are TOML files with the same
# keys; here the scene is a Python mapping, given to `lmpflow.load`, which validates it and
# names any bad key with its allowed range.
#
# **Units.** Lengths are in units of the mean particle radius (`mean_radius = 1`), the
# contact stiffness k_n and density are the chapter's (Table 12.1), and the pressure `p` is
# the dimensionless P·d/k_n (d the mean diameter): the mean overlap relative to the size.

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

import lmpflow

scene = lmpflow.load({
    "name": "my-first-scene",
    # Table 12.1's Hookean contact model: normal stiffness, tangential stiffness and
    # damping relative to the normal ones, Coulomb friction coefficient mu
    "material": {"kn": 1e5, "kt_over_kn": 0.2, "mu": 0.3, "gamma_n": 1000.0,
                 "gammat_over_gamman": 0.2, "gammab_over_gamman": 0.1,
                 "gammabr_over_gamman": 0.02, "density": 2000.0},
    # 100 polydisperse spheres, radii spread over a factor 3 around the mean
    "particles": {"n": 100, "mean_radius": 1.0, "width": 3.0, "seed": 1},
    "integration": {"dt": 0.0037},  # a small fraction of the binary collision time
    "output": {"sample_every": 200, "contacts_every": 1000},
    "stages": [
        {"type": "generate", "phi": 0.1, "velocity": 0.01},
        {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.5},
        {"type": "relax", "name": "relax", "max_steps": 2000, "until_ke": 1e-8},
        {"type": "compress", "name": "load", "strain_rate": 3e-3, "until_p": 5e-3},
        {"type": "checkpoint", "name": "pz"},
        # unload at an adaptive rate (inertial number <= 1e-3) until p falls below 1e-7
        {"type": "decompress", "name": "unload", "strain_rate": 1e-6, "max_inertial": 1e-3,
         "max_rate": 1e-4, "until_p": 1e-7, "min_phi": 0.5},
    ],
})
print(scene.name, "-", scene.particles.n, "particles,", len(scene.stages), "stages:",
      ", ".join(s.name or s.type for s in scene.stages))

# %% [markdown]
# `lmpflow.render` shows the LAMMPS deck the scene becomes, without running anything: a
# way to check what will happen before spending CPU on it.

# %%
deck = lmpflow.render(scene)
print("\n".join(deck.splitlines()[:12]), "\n...", len(deck.splitlines()), "lines")

# %% [markdown]
# ## Run it
#
# `lmpflow.run` runs the stages in order into a run folder: the deck, the LAMMPS log, the
# checkpoints and `observables.h5`, one row per sample of every observable. (A run folder
# that already holds a finished run is refused, so this cell reuses it if it is there.)

# %%
out = Path("runs/my-first-scene")
if not (out / "observables.h5").exists():
    result = lmpflow.run(scene, str(out), progress=False)
    print(f"{result.steps} steps in {result.wall_seconds:.1f} s")

# %% [markdown]
# ## The series: one row per sample
#
# `lmpflow.series` reads the run's samples into a pandas DataFrame: the step, the stage it
# was taken in, φ, p, the energies, z (contacts per particle) and z* (the same with the
# rattlers, particles held by too few contacts to be part of the rigid network, removed).

# %%
df = lmpflow.series(out)
print(len(df), "samples;", len(df.columns), "columns")
df[["step", "stage", "phi", "p", "ek_ep", "z", "z_star"]].iloc[::25]

# %% [markdown]
# Below jamming the spheres only collide: the pressure is the small collisional one of the
# compression (about 1e-4 here, set by its rate), the kinetic energy E_k dwarfs the elastic
# energy E_p, and no particle is held (z* = 0). Near φ_J a contact network spans the box and
# the packing resists: p grows linearly with φ - φ_J for Hookean contacts, E_k/E_p drops by
# orders of magnitude, and z* jumps to its jamming value C_J, between 4 (infinite friction,
# d + 1) and 6 (frictionless, the isostatic count 2d). Decompressing from the checkpoint
# follows the jammed branch down to the φ where the pressure vanishes, the chapter's φ_J.
# On the fast loading the rise is smeared over 0.59-0.62 by the collisional pressure: the
# unloading's sharp drop is the better-defined point.

# %%
names = [s.name or s.type for s in scene.stages]
load = df[df["stage"] == names.index("load")]
unload = df[df["stage"] == names.index("unload")]
fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
for part, label in ((load, "loading"), (unload, "unloading")):
    axes[0].semilogy(part["phi"], part["p"].clip(lower=1e-8), label=label)
    axes[1].semilogy(part["phi"], part["ek_ep"], label=label)
    axes[2].plot(part["phi"], part["z_star"], label=label)
axes[0].set(xlabel="φ", ylabel="p = P d / k_n")
axes[1].set(xlabel="φ", ylabel="E_k / E_p")
axes[2].set(xlabel="φ", ylabel="z* (rattlers removed)")
axes[0].legend()
fig.tight_layout()

# %% [markdown]
# ## The jamming point, with its uncertainty
#
# `lmpflow.summary` applies every estimator of φ_J and C_J and picks the one the tables
# use: here φ_J from the unloading branch (p → 0 extrapolated, fitted on several pressure
# windows; the error combines a block-bootstrap of each fit and the spread between
# windows). Each estimator says how it was computed and, in `flag`, why not to trust it.
# The error is the fit's: a packing of other random positions (another seed) would differ
# by several times as much, which only more seeds measure. The table lists the estimators
# that gave a value; the others (in `s["estimators"]`) say in their flag why they did not:
# this run has no slow loading near jamming, so the loading-branch extrapolations lack
# samples.

# %%
s = lmpflow.summary(out)
for key in ("phi_J", "C_J"):
    if s[key] is None:
        print(f"{key}: – ({s[key + '_flag']})")
    else:
        print(f"{key} = {s[key]:.4g} ± {s[key + '_err']:.2g}  ({s[key + '_estimator']}) "
              f"{s[key + '_flag'] or 'no flag'}")
estimators = pd.DataFrame(s["estimators"]).T
estimators[["value", "err", "flag"]].dropna(subset=["value"])
