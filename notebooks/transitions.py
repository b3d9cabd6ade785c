# %% [markdown]
# # Transitions: the events of a window, the contacts gained and lost around the largest one
#
# A run's window (p_z → 0.026 at a slow rate) is analysed as the report does: E_k/E_p's
# baseline, the events (bursts above it), and for each event the contacts gained and lost
# between the contact snapshots around it. The largest one is drawn in 3-D (Figure 12.2(d))
# and exported for OVITO or ParaView. `LMPFLOW_NOTEBOOK_SMALL=1`: a seconds-long window.

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt

import lmpflow
from lmpflow.io.export import changed_positions, export_changes
from lmpflow.post.analysis import analyse_run
from lmpflow.post.transitions import counted

SMALL = os.environ.get("LMPFLOW_NOTEBOOK_SMALL") == "1"
SCALE = ["particles.n=200", "stages.gas.strain_rate=3e-2", "stages.relax.max_steps=2000",
         "stages.load.strain_rate=3e-3", "stages.load.until_p=2e-3",
         "stages.load_max.until_phi=0.62", "stages.window.until_p=3e-3",
         "stages.window.strain_rate=1e-4", "output.sample_every=100",
         "output.contacts_every=500"] if SMALL else []
OUT = Path("runs/notebook-transitions" + ("-small" if SMALL else ""))
if not (OUT / "state.json").exists():
    lmpflow.run(lmpflow.load("default", SCALE), str(OUT), progress=False)

# %%
a = analyse_run(OUT)
w = a.window
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.semilogy(w["p"], w["ek_ep"], lw=0.8, label="E_k/E_p")
ax.semilogy(w["p"], a.transitions.baseline, label="baseline")
for _, e in counted(a.events).iterrows():
    ax.axvline(e["p_peak"], color="tab:red", alpha=0.3)
ax.set(xlabel="p", ylabel="E_k / E_p", title=f"{len(counted(a.events))} events")
ax.legend()

# %%
events = counted(a.events)
events[["p_onset", "p_peak", "peak_ratio", "decay_rate_t", "gained", "lost"]]

# %% [markdown]
# ## The largest event in 3-D: particles that gained (red) and lost (blue) contacts

# %%
ev = events.loc[events["peak_ratio"].idxmax()] if len(events) else None
if ev is not None and ev["snap_a"] == ev["snap_a"]:
    snaps = int(ev["snap_a"]), int(ev["snap_b"])
else:  # no event between two snapshots in this window: the window's first and last
    from lmpflow.io.store import snapshot_count
    n = snapshot_count(OUT)
    snaps = n - 4, n - 1
x, r, gained, lost = changed_positions(OUT, *snaps)
fig = plt.figure(figsize=(6, 6))
ax = fig.add_subplot(projection="3d")
rest = (gained == 0) & (lost == 0)
ax.scatter(*x[rest].T, s=4 * r[rest] ** 2, color="lightgrey", alpha=0.2)
ax.scatter(*x[lost > 0].T, s=20 * r[lost > 0] ** 2, color="tab:blue", label="lost")
ax.scatter(*x[gained > 0].T, s=20 * r[gained > 0] ** 2, color="tab:red", label="gained")
ax.legend()
print(f"snapshots {snaps}: {int(gained.sum() // 2)} contacts gained, {int(lost.sum() // 2)} lost")

# %% [markdown]
# ## The same picture for OVITO or ParaView (a LAMMPS dump with gained/lost columns)

# %%
path = export_changes(OUT, *snaps, OUT / "changes.dump")
print(path, path.stat().st_size, "bytes")
