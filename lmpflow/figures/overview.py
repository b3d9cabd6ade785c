"""Figures of one run: p, E_k/E_p and z against phi (chapter Fig. 12.1 a, b, d) and the window."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from lmpflow.io.folder import RunFolder
from lmpflow.io.output import replacing
from lmpflow.io.store import read_run
from lmpflow.post.summary import (
    default_p_z,
    loading_branch,
    stage_types,
    unloading_branch,
)


def plot_run(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write ``overview.png`` (or ``out``): loading branch against phi, window against p. An
    existing file there is replaced atomically (:func:`lmpflow.io.output.replacing`).

    Raises
    ------
    DamagedFileError
        When the run's HDF5 file, its series or its stored scene is damaged (nothing is
        written).
    """
    run_dir = Path(run_dir)
    data = read_run(run_dir, snapshots=False)  # validated: attributes, series, scene
    scene, df = data.scene, data.series
    types = stage_types(scene)
    load = loading_branch(df, types)
    unload = unloading_branch(df, types)
    window = df[(df["branch"] >= 1) & df["stage"].map(lambda i: types[int(i)] == "compress")]
    p_z = default_p_z(scene)
    fig = Figure(figsize=(10, 7.5), constrained_layout=True)
    ax = fig.subplots(2, 2)
    a = ax[0, 0]
    a.plot(load["phi"], load["p"], ".-", ms=2, lw=0.8, color="C0", label="loading")
    if len(unload):
        a.plot(unload["phi"], unload["p"], ".-", ms=2, lw=0.8, color="C5", label="unloading")
        a.legend(fontsize=8)
    a.axhline(p_z, ls=":", color="k", lw=0.8)
    a.set(xlabel=r"$\phi$", ylabel=r"$p$", title="(a) pressure", yscale="log")
    a = ax[0, 1]
    a.plot(load["phi"], load["ek_ep"], ".-", ms=2, lw=0.8, color="C1")
    a.axhline(1e-5, ls="--", color="gray", lw=0.8, label=r"$10^{-5}$ ($\phi_J$ criterion)")
    a.set(xlabel=r"$\phi$", ylabel=r"$E_k/E_p$", yscale="log", title="(b) energy ratio")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.plot(load["phi"], load["z"], ".-", ms=2, lw=0.8, color="C2", label="$z$ (all)")
    a.plot(load["phi"], load["z_star"], ".-", ms=2, lw=0.8, color="C4", label="$z^*$ (no rattlers)")
    a.set(xlabel=r"$\phi$", ylabel="$C$", title="(d) coordination number")
    a.legend(fontsize=8)
    a = ax[1, 1]
    if len(window):
        a.plot(window["p"], window["ek_ep"], ".-", ms=2, lw=0.8, color="C3")
        a.set(yscale="log")
    a.set(xlabel="$p$", ylabel=r"$E_k/E_p$", title="window from the $p_z$ checkpoint")
    fig.suptitle(f"{data.attrs.get('lmpflow_version', '')} scene: {run_dir.name}")
    path = Path(out) if out else RunFolder(run_dir).overview
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    return path
