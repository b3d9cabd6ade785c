# %% [markdown]
# # External data: a LAMMPS dump made outside lmpflow
#
# `lmpflow analyze DUMP` (or `lmpflow.io.dumps.analyze_dump`) reads a LAMMPS custom dump with
# `id radius x y z [vx vy vz]`, finds the contacts from overlaps in the periodic box, and gives
# the same observables as a run's series (p, E_k/E_p, z, z*, contacts gained and lost),
# plus the transitions. Here the dump comes from a small lmpflow run with `output.dump_every`
# (any LAMMPS run writing those columns works the same).

# %%
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

import lmpflow
from lmpflow.io.dumps import analyze_dump
from lmpflow.model.config import rattler_rule

SMALL = os.environ.get("LMPFLOW_NOTEBOOK_SMALL") == "1"
OUT = Path("runs/notebook-external" + ("-small" if SMALL else ""))
n = 100 if SMALL else 500
scene = lmpflow.load("default", [f"particles.n={n}", "stages.load.strain_rate=3e-3",
                                 "stages.load.until_p=2e-3", "stages.load_max.until_phi=0.62",
                                 "stages.window.until_p=3e-3", "stages.window.strain_rate=1e-3",
                                 "output.dump_every=2000", "output.sample_every=500"])
if not (OUT / "state.json").exists():
    lmpflow.run(scene, str(OUT), progress=False)
dump = OUT / "dump.lammpstrj"
print(dump, dump.stat().st_size, "bytes")

# %% [markdown]
# ## In Python

# %%
m = scene.material
df = analyze_dump(dump, kn=m.kn, density=m.density, min_contacts=rattler_rule(m.mu),
                  dt=scene.integration.dt)
df[["step", "phi", "p", "ek_ep", "z", "z_star", "gained", "lost"]].tail()

# %%
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].semilogy(df["phi"], df["p"].clip(lower=1e-9))
ax[0].set(xlabel="φ", ylabel="p (from the dump)")
ax[1].plot(df["phi"], df["z_star"])
ax[1].set(xlabel="φ", ylabel="z* (from the dump)")
fig.tight_layout()

# %% [markdown]
# ## From the command line: series.csv and events.csv

# %%
done = subprocess.run([sys.executable, "-m", "lmpflow", "analyze", str(dump), "--log",
                       str(OUT / "log.lammps"), "--dt", str(scene.integration.dt), "--mu",
                       str(m.mu), "--out", str(OUT / "analyzed")],
                      capture_output=True, text=True, check=True)
print(done.stdout)
pd.read_csv(OUT / "analyzed" / "series.csv").columns.tolist()
