# %% [markdown]
# # The transitions of one run: events in a pressure window
#
# A jammed packing compressed slowly does not deform smoothly. Most of the time it
# responds elastically, with little kinetic energy; now and then a contact network gives
# way somewhere, particles slide or roll into new positions and the stored elastic energy
# is briefly released as motion: a *rearrangement event*. The chapter studies them in a
# *window* of pressure just above a checkpoint p_z: the kinetic to potential energy ratio
# E_k/E_p has a smooth baseline (set by the compression rate) and bursts above it.
#
# This notebook runs one small packing through such a window, finds the events as the
# report does, and looks at the contacts gained and lost across the largest one.

# %%
from pathlib import Path

import matplotlib.pyplot as plt

import lmpflow

# %% [markdown]
# ## A run with a window
#
# The shipped `default` scene loads to p_z, saves a checkpoint, and then a *branch* restarts
# from that checkpoint (`restart` stage) and compresses slowly through the window (`window`
# stage) before unloading. Here it is scaled down: N = 200, loaded 30 times faster than
# `default` to p_z = 0.002, the window to 0.003 at strain rate 1e-4 (ten times faster than
# `default`), contact snapshots every 500 steps: about 20 seconds. Overrides are
# `KEY=VALUE` strings on top of the shipped scene (stages are addressed by name).

# %%
scene = lmpflow.load("default", [
    "particles.n=200", "stages.gas.strain_rate=3e-2", "stages.relax.max_steps=2000",
    "stages.load.strain_rate=3e-3", "stages.load.until_p=2e-3",
    "stages.load_max.until_phi=0.62", "stages.window.until_p=3e-3",
    "stages.window.strain_rate=1e-4", "output.sample_every=100", "output.contacts_every=500"])
out = Path("runs/transitions")
if not (out / "observables.h5").exists():
    lmpflow.run(scene, str(out), progress=False)
print(out, "-", len(lmpflow.series(out)), "samples")

# %% [markdown]
# ## Baseline and events
#
# `lmpflow.analyse` reads the run and detects the events of its window: the baseline is a
# running median of log E_k/E_p (iterated, so the bursts do not lift it), and an event is
# a stretch where E_k/E_p exceeds the baseline by a factor 10 *and* by 6 standard
# deviations of the baseline's noise. A burst already under way when the window starts is
# marked `initial` and not counted.

# %%
a = lmpflow.analyse(out)
w = a.window
events = a.events[~a.events["initial"].astype(bool)]
print(f"window: {len(w)} samples, p = {w['p'].min():.4f} to {w['p'].max():.4f}; "
      f"noise of log10(E_k/E_p) = {a.transitions.sigma:.2f}; {len(events)} events")

t = w["time"] - w["time"].iloc[0]
fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
top.semilogy(t, w["p"].clip(lower=1e-9), color="tab:green")
top.set(ylabel="p = P d / k_n", title=f"the window: {len(events)} events")
bottom.semilogy(t, w["ek_ep"], lw=0.8, label="E_k/E_p")
bottom.semilogy(t, a.transitions.baseline, color="k", ls="--", label="baseline")
for k, (_, e) in enumerate(events.iterrows()):
    bottom.axvline(e["t_peak"] - w["time"].iloc[0], color="tab:red", alpha=0.4,
                   label="event peak" if k == 0 else None)
bottom.set(xlabel="time (since the window's start)", ylabel="E_k / E_p")
bottom.legend()
fig.tight_layout()

# %% [markdown]
# Look at where the window starts: the packing loaded fast to p_z was not in mechanical
# equilibrium there, and at the slow window rate it first relaxes, its pressure falling by
# orders of magnitude (it unjams), before the compression jams it again and p rises to the
# window's end. The chapter's protocol loads slowly to p_z (`default` at 1e-4, `chapter` at
# 1e-5) so that its window starts jammed. Bursts also need a slow window to stand out: the
# kinetic energy of the compression itself grows as the square of the rate, and it sets the
# baseline; at this size and rate few or none pass both thresholds.
#
# Each event's row says where it starts and peaks (as pressure and time), how far above
# the baseline it peaks, how fast it decays, and the contacts gained and lost between the
# contact snapshots before and after it (`snap_a`, `snap_b`).

# %%
events[["p_onset", "p_peak", "peak_ratio", "decay_rate_t", "snap_a", "snap_b", "gained",
        "lost"]].round(5)

# %% [markdown]
# ## The largest change in 3-D
#
# `a.network` has one row per contact snapshot: its step, pressure, z* and the contacts
# gained and lost since the previous snapshot. The pair of consecutive snapshots inside the
# window with the most changes brackets the largest rearrangement (an event's own
# snapshots are in its `snap_a`, `snap_b`). `lmpflow.contact_changes` gives, for two
# snapshots, each particle's position and radius and how many contacts it gained and lost.

# %%
net = a.network
inside = net[(net["branch"] == w["branch"].iloc[0])
             & net["step"].between(w["step"].min(), w["step"].max())]
change = (inside["gained"] + inside["lost"]).iloc[1:]
b = int(change.idxmax())
snaps = int(inside.index[inside.index.get_loc(b) - 1]), b
x, r, gained, lost = lmpflow.contact_changes(out, *snaps)
rest = (gained == 0) & (lost == 0)
fig = plt.figure(figsize=(5.5, 5.5))
ax = fig.add_subplot(projection="3d")
ax.scatter(*x[rest].T, s=4 * r[rest] ** 2, color="lightgrey", alpha=0.25, label="unchanged")
ax.scatter(*x[lost > 0].T, s=20 * r[lost > 0] ** 2, color="tab:blue", label="lost contacts")
ax.scatter(*x[gained > 0].T, s=20 * r[gained > 0] ** 2, color="tab:red",
           label="gained contacts")
ax.legend(loc="upper left")
print(f"snapshots {snaps}: {int(gained.sum() // 2)} contacts gained, "
      f"{int(lost.sum() // 2)} lost, {int((~rest).sum())} of {len(r)} particles involved")

# %% [markdown]
# For a closer look, `lmpflow.export_changes` writes the same picture as
# a LAMMPS dump with `gained` and `lost` columns, which OVITO or ParaView open directly.

# %%
path = lmpflow.export_changes(out, *snaps, out / "changes.dump")
print(path, "-", len(path.read_text().splitlines()), "lines")
