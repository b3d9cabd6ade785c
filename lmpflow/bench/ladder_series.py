"""A rung's series: what its estimators read, from its run folders or from its archive.

:class:`RungSeries` holds a rung's loading branch, its unloading, its stages and its cost;
:func:`read_rung` reads them from a finished rung's run folders, and :func:`write_archive` /
:func:`read_archive` keep the same series, at full precision, in one ``.npz`` archive per row
(``benchmarks/convergence/series``) so that the estimators can be rerun when the run folders
are gone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.bench.ladder_protocol import Rung, setting
from lmpflow.io.folder import RunFolder
from lmpflow.io.store import read_series
from lmpflow.studies import sweep

SERIES = ("phi", "p", "ek_ep", "z", "z_star", "z_star_2", "z_star_4", "z_star_4_once",
          "strain_rate", "stage")
"""Columns of a rung's series that the estimators read (and the archive keeps)."""


@dataclass
class RungSeries:
    """What a rung's estimators read: its loading branch, its unloading (or None), the
    stage types and names of its scene, and its cost."""
    load: pd.DataFrame
    unload: pd.DataFrame | None
    types: list[str]
    names: list[str]
    cpu_seconds: float
    steps: int
    unload_cpu_seconds: float | None = None
    unload_steps: int | None = None


def read_rung(folder: Path, unload: Path | None) -> RungSeries:
    """A finished rung's series from its run folder (and its unloading's, if it ran)."""
    cfg = RunFolder(folder).read_scene()
    df = read_series(folder)
    df = df[df["branch"] == df["branch"].max()].assign(branch=0)
    state = RunFolder(folder).read_state() or {}
    out = RungSeries(df, None, [s["type"] for s in cfg["stages"]],
                     [s["name"] for s in cfg["stages"]], _cost(state),
                     int(state.get("steps_run", 0)))
    if unload is not None and sweep.run_status(unload) == "done":
        u = read_series(unload)
        ust = RunFolder(unload).read_state() or {}
        out.unload = u[u["strain_rate"] < 0]
        out.unload_cpu_seconds = _cost(ust)
        out.unload_steps = int(ust.get("steps_run", 0))
    return out


def _cost(state: dict[str, Any]) -> float:
    """A finished run's CPU seconds (its wall seconds where the run predates CPU timing)."""
    return float(state.get("cpu_seconds", state.get("wall_seconds", 0.0)))


def archive_path(archive: Path, rung: Rung, imax: float | None = None) -> Path:
    """``mu<mu>_rate<rate>_seed<s>_n<N>[_dt<f>_I<imax>].npz`` (the tail for front rows: a
    rung unloaded at ``imax`` under a setting other than the ladder's)."""
    tail = ""
    if setting(rung, imax) != "ladder":
        tail = (f"_dt{rung.dt_factor:g}" if rung.dt_factor != 1.0 else "") + f"_I{imax:g}"
    return archive / f"mu{rung.mu:g}_rate{rung.rate:g}_seed{rung.seed}_n{rung.n}{tail}.npz"


def write_archive(path: Path, rs: RungSeries) -> Path:
    """The series a rung's row is computed from, compressed, at full precision (float32
    would tie samples that differ and reorder the fits' thinning): the estimators can be
    rerun on it when the run folders are gone (about 0.4 MB a row)."""
    arrays: dict[str, Any] = {"types": np.array(rs.types), "names": np.array(rs.names),
                              "cost": np.array([rs.cpu_seconds, rs.steps,
                                                np.nan if rs.unload_cpu_seconds is None
                                                else rs.unload_cpu_seconds,
                                                np.nan if rs.unload_steps is None
                                                else rs.unload_steps])}
    for part, df in (("load", rs.load), ("unload", rs.unload)):
        if df is None:
            continue
        for c in SERIES:
            if c in df:
                dtype = np.int16 if c == "stage" else np.float64  # float32 ties reorder fits
                arrays[f"{part}/{c}"] = df[c].to_numpy().astype(dtype)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)
    return path


def read_archive(path: Path) -> RungSeries:
    """The series archived at ``path`` (:func:`write_archive`)."""
    with np.load(path) as z:
        parts = {part: pd.DataFrame({c: z[f"{part}/{c}"].astype(float if c != "stage" else int)
                                     for c in SERIES if f"{part}/{c}" in z})
                 for part in ("load", "unload")}
        cost = z["cost"]
        types, names = [str(t) for t in z["types"]], [str(n) for n in z["names"]]
    un = parts["unload"] if len(parts["unload"].columns) else None
    return RungSeries(parts["load"].assign(branch=0), un, types, names, float(cost[0]),
                      int(cost[1]), None if np.isnan(cost[2]) else float(cost[2]),
                      None if np.isnan(cost[3]) else int(cost[3]))

