# %% [markdown]
# # External dumps: analysing a LAMMPS run that lmpflow did not make
#
# lmpflow's analysis does not need an lmpflow run. Any LAMMPS simulation of spheres that
# writes a custom dump with the columns `id radius x y z` (and `vx vy vz` for the kinetic
# energy) can be read: the contacts are found again from the positions and radii (pairs
# closer than the sum of their radii in the periodic box), and from them the same
# observables a run records: φ, the contact pressure, E_k/E_p, z, z* and the contacts gained
# and lost between frames.
#
# Here the dump comes from a plain LAMMPS deck, written by hand and run through the LAMMPS
# Python module (`lmpflow.open_lammps()` is a bare `lammps` object, the installed wheel's
# MPI library loaded first; `lmp -in deck.lmp` would do the same): 200 spheres of two sizes, `pair_style granular` with Hookean normal
# contacts and Coulomb friction, compressed through jamming by `fix deform`. It takes a
# few seconds. The compression (volumetric strain rate 0.011) is fast on purpose: a jammed
# state in seconds; the point here is the reading, not the protocol.

# %%
from pathlib import Path

import warnings

import matplotlib.pyplot as plt
import lmpflow

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm, in a bare kernel
KN, MU, DENSITY, DT = 1e5, 0.3, 1.0, 0.002
out = Path("runs/external")
out.mkdir(parents=True, exist_ok=True)
deck = f"""
units lj
atom_style sphere
boundary p p p
comm_modify vel yes
# 216 spheres on a cubic lattice of spacing 3 (no overlaps), half of diameter 2, half 2.8
lattice sc {1 / 27}
region box block 0 6 0 6 0 6
create_box 2 box
create_atoms 1 box
set type 1 type/fraction 2 0.5 7
set type 1 diameter 2.0
set type 2 diameter 2.8
set group all density {DENSITY}
velocity all create 1.0 4129 loop geom
# Hookean normal force with a velocity dashpot, tangential spring capped by Coulomb friction
pair_style granular
pair_coeff * * hooke {KN} 20.0 tangential linear_history {0.2 * KN} 0.2 {MU} damping velocity
fix integrate all nve/sphere
fix damp all viscous 0.5
fix squeeze all deform 1 x trate -0.0036 y trate -0.0036 z trate -0.0036 remap x
compute virial all pressure NULL virial
timestep {DT}
dump frames all custom 1000 {out / 'dump.lammpstrj'} id radius x y z vx vy vz
dump_modify frames sort id
"""
lmp = lmpflow.open_lammps()
lmp.commands_string(deck)
thermo = []  # LAMMPS's own virial pressure at each dumped frame
for _ in range(40):
    lmp.command("run 1000")
    thermo.append((int(lmp.get_thermo("step")), lmp.extract_compute("virial", 0, 0)))
d = 2 * float(lmp.numpy.extract_atom("radius").mean())  # the mean diameter
lmp.close()
dump = out / "dump.lammpstrj"
print(dump, f"{dump.stat().st_size / 1e6:.1f} MB")

# %% [markdown]
# ## The dump's observables
#
# `lmpflow.analyze_dump` reads every frame and gives one row per frame. It needs the
# contact stiffness and density (for the energies and the dimensionless pressure
# p = P d / k_n) and the friction coefficient, which sets the rattler rule behind z*: a
# particle with fewer than 2 contacts (μ > 0), or fewer than d + 1 = 4 (μ = 0: without
# tangential forces fewer cannot hold it), is a rattler, removed iteratively.

# %%
df = lmpflow.analyze_dump(dump, kn=KN, density=DENSITY, mu=MU, dt=DT)
df[["step", "phi", "p", "ek_ep", "z", "z_star", "n_rattlers", "gained", "lost"]].iloc[::4]

# %% [markdown]
# ## A check against LAMMPS itself
#
# The dump's pressure is computed from the overlaps alone: the elastic normal forces
# k_n δ along the lines of centres. LAMMPS's virial pressure sums every pair force; the
# tangential forces, perpendicular to the line of centres, add nothing to its trace, but
# the normal dashpot does, in proportion to the relative normal velocities. In a jammed,
# nearly quasi-static state (E_k/E_p small) the two must agree; during the compression
# below jamming, with few contacts, they need not.

# %%
lammps_p = {step: value * d / KN for step, value in thermo}
df["p_lammps"] = df["step"].map(lammps_p)
jammed = df[df["p"] > 1e-3]
rel = ((jammed["p"] - jammed["p_lammps"]) / jammed["p_lammps"]).abs()
print(f"{len(jammed)} jammed frames: dump p and LAMMPS virial p differ by "
      f"{100 * rel.median():.1f} % (median), {100 * rel.max():.1f} % (largest)")

fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
ax[0].semilogy(df["phi"], df["p"].clip(lower=1e-8), "o-", ms=3, label="from the dump")
ax[0].semilogy(df["phi"], df["p_lammps"].clip(lower=1e-8), "x", label="LAMMPS virial")
ax[0].set(xlabel="φ", ylabel="p = P d / k_n")
ax[0].legend()
ax[1].semilogy(df["phi"], df["ek_ep"], "o-", ms=3)
ax[1].set(xlabel="φ", ylabel="E_k / E_p")
ax[2].plot(df["phi"], df["z"], "o-", ms=3, label="z")
ax[2].plot(df["phi"], df["z_star"], "o-", ms=3, label="z* (rattlers removed)")
ax[2].set(xlabel="φ", ylabel="contacts per particle")
ax[2].legend()
fig.tight_layout()

# %% [markdown]
# The pressure leaves zero where a contact network first spans the box, and z* jumps there
# from 0 to about 4-5 (a frictional packing; a frictionless one would jam near 6). The
# compression is fast, so this is the jamming point of a fast quench, not the chapter's
# quasi-static one (the notebooks quickstart and study measure that with lmpflow's stages).
#
# From the command line the same analysis is `lmpflow analyze runs/external/dump.lammpstrj
# --mu 0.3 --kn 1e5 --density 1 --dt 0.002 --out runs/external/analyzed`, which writes
# `series.csv` (these columns) and `events.csv` (the transitions, as for a run's window).
