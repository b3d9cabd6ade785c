# %% [markdown]
# # Quick start: one run, its series in pandas, p, E_k/E_p and z against φ
#
# The shipped `default` scene (Table 12.1's contact model, N = 500, rates scaled up): a gas is
# compressed to φ = 0.5, relaxed, loaded to p_z = 0.022 (checkpoint), further loaded, then a
# branch from the checkpoint runs the window p_z → 0.026 and unloads until the packing
# unjams. Set `LMPFLOW_NOTEBOOK_SMALL=1` for a seconds-long version (what the tests run).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt

import lmpflow
from lmpflow.io.store import read_series
from lmpflow.post.summary import summarize_run

SMALL = os.environ.get("LMPFLOW_NOTEBOOK_SMALL") == "1"
SCALE = ["particles.n=100", "stages.gas.strain_rate=3e-2", "stages.relax.max_steps=2000",
         "stages.load.strain_rate=3e-3", "stages.load.until_p=2e-3",
         "stages.load_max.until_phi=0.62", "stages.window.until_p=3e-3",
         "stages.window.strain_rate=1e-3", "output.sample_every=200",
         "output.contacts_every=1000"] if SMALL else []
OUT = Path("runs/notebook-quickstart" + ("-small" if SMALL else ""))

# %% [markdown]
# ## Run (or reuse a finished run)

# %%
scene = lmpflow.load("default", SCALE)
if not (OUT / "state.json").exists():
    lmpflow.run(scene, str(OUT), progress=False)
print(lmpflow.render(scene).splitlines()[0])

# %% [markdown]
# ## The series: one row per sample, every observable

# %%
df = read_series(OUT)
print(len(df), "samples;", ", ".join(df.columns[:12]), "...")
df[["step", "stage", "branch", "phi", "p", "ek_ep", "z", "z_star"]].describe()

# %%
load = df[df["branch"] == 0]
fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
axes[0].semilogy(load["phi"], load["p"].clip(lower=1e-9))
axes[0].set(xlabel="φ", ylabel="p")
axes[1].semilogy(load["phi"], load["ek_ep"])
axes[1].set(xlabel="φ", ylabel="E_k / E_p")
axes[2].plot(load["phi"], load["z"], label="z")
axes[2].plot(load["phi"], load["z_star"], label="z* (rattlers removed)")
axes[2].set(xlabel="φ", ylabel="coordination")
axes[2].legend()
fig.tight_layout()

# %% [markdown]
# ## Jamming: every estimator with its uncertainty, and which one the table uses

# %%
s = summarize_run(OUT)
print(f"phi_J = {s['phi_J']} ± {s['phi_J_err']} ({s['phi_J_estimator']}) {s['phi_J_flag']}")
print(f"C_J   = {s['C_J']} ± {s['C_J_err']} ({s['C_J_estimator']}) {s['C_J_flag']}")
{k: (e["value"], e["err"], e["flag"]) for k, e in s["estimators"].items()}
