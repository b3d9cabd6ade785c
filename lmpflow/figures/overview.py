"""Figures of one run: (a) p, (b) E_k/E_p and (c) the coordination number against phi on the
loading branch (and unloading, if any; chapter Fig. 12.1 a, b, d), (d) E_k/E_p against p in the
window. A branch run (from another run's checkpoint) shows the loading branch of the run it was
prepared from. The title names the run by its parameters, then its folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.axes import Axes

from lmpflow.figures import style
from lmpflow.figures.format import run_name, tex_number
from lmpflow.io.folder import RunFolder
from lmpflow.io.output import replacing
from lmpflow.io.store import read_run
from lmpflow.post.analysis import prepared_from, run_params, window_rows
from lmpflow.post.summary import (
    default_p_z,
    loading_branch,
    stage_types,
    unloading_branch,
)

LINE: dict[str, Any] = {"ls": "-", "marker": ".", "ms": 2, "lw": 0.8}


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
    p_z = default_p_z(scene)
    source = ""
    prep = prepared_from(scene)
    if load.empty and prep is not None:  # a branch: its loading is its preparation's
        pdata = read_run(prep, snapshots=False)
        load = loading_branch(pdata.series, stage_types(pdata.scene))
        p_z, source = default_p_z(pdata.scene), f" (of {prep.name})"
    unload = unloading_branch(df, types)
    window = window_rows(df, scene, p_z)
    params = run_params(scene)
    fig = style.new_figure(10, 7.5)
    ax = fig.subplots(2, 2)
    for a, y, ylabel, title in ((ax[0, 0], "p", "$p$", "(a) pressure"),
                                (ax[0, 1], "ek_ep", "$E_k/E_p$", "(b) energy ratio")):
        a.plot(load["phi"], load[y].where(load[y] > 0), color="C0", label="loading" + source,
               **LINE)
        if len(unload):
            a.plot(unload["phi"], unload[y].where(unload[y] > 0), color="C5",
                   label="unloading", **LINE)
        a.set(xlabel=r"$\phi$", ylabel=ylabel, yscale="log", title=title)
    ax[0, 0].axhline(p_z, label=rf"$p_z = {tex_number(p_z)}$", **style.LEVEL)
    ax[0, 1].axhline(1e-5, label=r"$10^{-5}$ ($\phi_J$ criterion)",
                     **{**style.LEVEL, "ls": "--", "color": "gray"})
    a = ax[1, 0]
    a.plot(load["phi"], load["z"], color="C2", label="$z$ (all)", **LINE)
    a.plot(load["phi"], load["z_star"], color="C4", label="$z^*$ (no rattlers)", **LINE)
    a.set(xlabel=r"$\phi$", ylabel="$C$", title="(c) coordination number")
    _window_panel(ax[1, 1], window, params["strain_rate"])
    for a in ax.flat:
        style.legend(a, loc="best")
    fig.suptitle(f"{run_name(params, ('mu', 'strain_rate', 'n'))}: run {run_dir.name}, "
                 f"lmpflow {data.attrs.get('lmpflow_version', '?')}")
    path = Path(out) if out else RunFolder(run_dir).overview
    with replacing(path) as tmp:
        style.save(fig, tmp, dpi=120, format="png")
    return path


def _window_panel(a: Axes, window: pd.DataFrame, rate: float) -> None:
    a.set(xlabel="$p$", ylabel=r"$E_k/E_p$", title="(d) window from the $p_z$ checkpoint")
    if window.empty:
        a.text(0.5, 0.5, "no window: the run has no branch from a checkpoint",
               transform=a.transAxes, ha="center", va="center", fontsize=9, gid="no-data")
        return
    a.plot(window["p"], window["ek_ep"].where(window["ek_ep"] > 0), color="C3",
           label=rf"window, $\dot\varepsilon_v = {tex_number(rate, True)}$", **LINE)
    a.set(yscale="log")
