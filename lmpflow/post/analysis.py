"""Analyse a finished run: loading branch, pressure window, transitions, contact changes.

A run that starts from another run's checkpoint (a sweep branch) takes its loading branch,
jamming point and p_z state from that run (:func:`prepared_from`).

The *window* is what the chapter studies between p_z and p_z + 0.004: the compression stages
after the run's last ``restart`` stage (the branch from the p_z checkpoint); a run without a
restart uses its loading branch restricted to that pressure range.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.contacts import network
from lmpflow.io.store import RunData, read_run
from lmpflow.model.config import Scene
from lmpflow.post.params import (
    NAME_KEYS,
    differing,
    disambiguate,
    name_values,
    run_name,
    run_params,
    window_stage_indices,
)
from lmpflow.post.summary import (
    default_p_z,
    loading_branch,
    stage_types,
    summarize_data,
)
from lmpflow.post.summary import prepared_from as prepared_from  # its home: summary
from lmpflow.post.transitions import Detector, Transitions, detect

WINDOW_WIDTH = 0.004
"""The chapter's pressure window: p_z to p_z + 0.004."""


@dataclass
class RunAnalysis:
    """Everything the report draws for one run."""

    run_dir: Path
    scene: Scene
    """The scene the run stored (reloaded as a Scene)."""
    params: dict[str, float]
    """mu, strain_rate (window), kt_over_kn, gamma_n, gammat_over_gamman, n."""
    loading: pd.DataFrame
    window: pd.DataFrame
    transitions: Transitions
    network: pd.DataFrame
    summary: dict[str, Any]
    events: pd.DataFrame = field(default_factory=pd.DataFrame)
    """transitions.events plus ``gained``/``lost`` contacts between the snapshots bracketing
    each event (``snap_a``/``snap_b`` their indices)."""

    @property
    def label(self) -> str:
        return self.run_dir.name


def window_rows(df: pd.DataFrame, scene: Scene, p_z: float) -> pd.DataFrame:
    """Series rows of the window (see module doc)."""
    idx = window_stage_indices(scene)
    if idx:
        rows = df[df["stage"].isin(idx) & (df["branch"] == df["branch"].max())]
    else:
        load = loading_branch(df, stage_types(scene))
        rows = load[(load["p"] >= p_z) & (load["p"] <= p_z + WINDOW_WIDTH)]
    return rows.reset_index(drop=True)


def bracket(net: pd.DataFrame, step_a: int, step_b: int, branch: int) -> tuple[int, int] | None:
    """Indices of the last snapshot at or before ``step_a`` and the first at or after
    ``step_b`` on ``branch``; None when either is missing."""
    on = net[net["branch"] == branch]
    before, after = on[on["step"] <= step_a], on[on["step"] >= step_b]
    if before.empty or after.empty:
        return None
    return int(before.index[-1]), int(after.index[0])


def event_contacts(snapshots: list[dict[str, Any]], net: pd.DataFrame, events: pd.DataFrame,
                   branch: int) -> pd.DataFrame:
    """Events with the contacts gained and lost between their bracketing snapshots (of
    ``snapshots``, the run's, in step order, with ``id1``/``id2``)."""
    ev = events.copy()
    for col in ("snap_a", "snap_b", "gained", "lost"):
        ev[col] = np.nan
    for k, row in ev.iterrows():
        br = bracket(net, int(row["step_onset"]), int(row["step_settled"]), branch)
        if br is None:
            continue
        g, lo = network.snapshot_changes(*(snapshots[i] for i in br))
        ev.loc[k, ["snap_a", "snap_b", "gained", "lost"]] = [br[0], br[1], len(g), len(lo)]
    return ev


def analyse(data: RunData, loading: RunData | None = None, detector: Detector = Detector(),
            *, threshold: float = 1e-5, p_z: float | None = None) -> RunAnalysis:
    """One run's analysis from its data (no run file is read; the summary may come from the
    analysis cache: :func:`lmpflow.post.summary.summarize_cached`). ``loading``: the data of
    the run it was prepared from (:func:`prepared_from`), whose loading branch is its own."""
    scene = data.scene
    df = data.series
    load_df, load_scene = (df, scene) if loading is None else (loading.series, loading.scene)
    load_types = stage_types(load_scene)
    p_z = default_p_z(load_scene) if p_z is None else p_z
    summ = summarize_data(data, loading, threshold=threshold, p_z=p_z)  # as `summary` gives it
    win = window_rows(df, scene, p_z)
    tr = detect(win["ek_ep"].to_numpy(), win["time"].to_numpy(), win["p"].to_numpy(),
                detector, step=win["step"].to_numpy())
    net = (network.network_series(data.snapshots, scene.particles.n,
                                  scene.rattler_min_contacts)
           if data.snapshots else pd.DataFrame(columns=["step", "p", "branch"]))
    branch = int(win["branch"].iloc[0]) if len(win) else 0
    ev = event_contacts(data.snapshots, net, tr.events, branch) if len(net) else tr.events
    summ["events_window"] = tr.n_events
    summ["window_sigma_log10"] = tr.sigma
    return RunAnalysis(data.path, scene, run_params(scene), loading_branch(load_df, load_types),
                       win, tr, net, summ, ev)


def analyse_run(run_dir: str | Path, detector: Detector = Detector(), *,
                threshold: float = 1e-5, p_z: float | None = None) -> RunAnalysis:
    """Load and analyse one lmpflow run folder: its HDF5 file read once (and that of the run
    it was prepared from, series and config only), then :func:`analyse`.

    Raises
    ------
    DamagedFileError
        When either HDF5 file, its series or its stored scene is damaged (named).
    """
    data = read_run(Path(run_dir))
    prep = prepared_from(data.scene)
    loading = None if prep is None else read_run(prep, snapshots=False)
    return analyse(data, loading, detector, threshold=threshold, p_z=p_z)


TABLE_ESTIMATORS = ("phi_J_energy", "phi_J_p0", "phi_J_unload", "phi_J_unload_cross",
                    "C_J_p0", "C_J_p0_unload", "C_J_at_phi",
                    "C_J_p0_rule2", "C_J_p0_rule4", "C_J_p0_rule4_once", "C_J_p0_unload_low")


def run_names(analyses: list[RunAnalysis]) -> list[str]:
    """One name per run by the parameters of :data:`NAME_KEYS` that differ between these
    runs (``mu`` when none does); runs that still share a name get their folder's name in
    brackets."""
    values = [name_values(a.scene) for a in analyses]
    keys = differing(values, [k for k, _ in NAME_KEYS])
    return disambiguate([run_name(v, keys) for v in values], [a.label for a in analyses])


def table(analyses: list[RunAnalysis]) -> pd.DataFrame:
    """Table 12.2: one row per run (sorted by mu), with each number's uncertainty and the
    estimator it comes from, and every other estimator beside it. ``run`` names the run by
    its parameters (:func:`run_names`), ``folder`` is its folder; ``flags`` holds the flags
    and then the notes (``note: ...``) of phi_J and C_J."""
    rows = []
    for a, name in zip(analyses, run_names(analyses)):
        s = a.summary
        row: dict[str, Any] = {"mu": a.params["mu"]}
        for k in ("phi_J", "phi_J_err", "phi_J_estimator", "C_J", "C_J_err", "C_J_estimator",
                  "phi_z", "phi_z_err", "ek_ep_z", "ek_ep_z_err"):
            row[k] = s.get(k)
        notes = [f"note: {k} {s[f'{k}_note']}" for k in ("phi_J", "C_J") if s.get(f"{k}_note")]
        row.update(events_window=s["events_window"], flags="; ".join(
            f for f in (s.get("phi_J_flag"), s.get("C_J_flag"), *notes) if f))
        for est in TABLE_ESTIMATORS:
            e = s.get("estimators", {}).get(est, {})
            row[est], row[f"{est}_err"] = e.get("value"), e.get("err")
            row[f"{est}_flag"] = e.get("flag", "not run")
        row.update({"lambda": s.get("lambda"), "gamma_p": s.get("gamma_p"), "n": a.params["n"],
                    "strain_rate": a.params["strain_rate"], "run": name,
                    "folder": str(a.run_dir)})
        rows.append(row)
    return pd.DataFrame(rows).sort_values(["mu", "run"]).reset_index(drop=True)

