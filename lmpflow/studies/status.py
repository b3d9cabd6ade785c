"""``lmpflow status SWEEP_DIR``: where a sweep stands, from its own records only.

Reads ``SWEEP_DIR/sweep.json`` (written by the sweep at every job's end) and each job's
``state.json`` (written by the run at every checkpoint and stage end), so it works while the
sweep runs in another process or on a cluster node that shares the folder. A job is

* ``done``: its folder's state says finished (whatever the record says);
* ``running``: the record says so and the state is not finished, or the state advanced after
  the record was written;
* ``failed`` / ``skipped``: from the record, with its reason;
* ``pending``: no state yet.

Progress is ``steps_done / est_steps``. The ETA divides the estimated steps left by the
sweep's measured speed: est. steps per wall second of its finished jobs in this sweep (or the
sweep's own cost model before any has finished), over its workers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from lmpflow.io.folder import RunFolder, SweepFolder
from lmpflow.model.config import ConfigError
from lmpflow.studies.sweep import ATOM_STEPS_PER_SECOND, _dur

COLUMNS = ("id", "kind", "status", "progress", "wall_seconds", "reason", "params")


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: not readable as JSON ({err}); the sweep that writes it "
                          "may be mid-write: try again") from None


def jobs(sweep_dir: str | Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """One row per job of the sweep (see the module doc) and the sweep's record."""
    sweep_dir = Path(sweep_dir)
    rec = _read_json(SweepFolder(sweep_dir).record)
    if rec is None:
        raise ConfigError(f"{sweep_dir}: no sweep.json (not a sweep folder, or the sweep has "
                          "not started a job yet)")
    rows = []
    for jid, j in rec["jobs"].items():
        folder = sweep_dir / j["folder"]
        state = _read_json(RunFolder(folder).state) if folder.exists() else None
        status = j["status"]
        if state is not None and state.get("status") == "finished":
            status = "done"
        elif status in ("done", "cached"):
            status = "done" if state is not None else "pending"  # store entry removed
        elif state is not None and status in ("pending", "resume"):
            status = "running"  # started after the record was written
        elif state is None and status not in ("failed", "skipped"):
            status = "pending"
        done = 0.0 if state is None else float(state.get("steps_done", state.get("steps_run", 0)))
        est = float(j.get("est_steps") or 0.0)
        progress = 1.0 if status == "done" else (min(done / est, 0.99) if est > 0 else 0.0)
        rows.append({"id": jid, "kind": j["kind"], "status": status, "progress": progress,
                     "wall_seconds": (state or {}).get("wall_seconds", j.get("wall_seconds")),
                     "reason": j.get("reason", ""), "params": j.get("params", {}),
                     "est_steps": est, "n": _atoms(state)})
    return pd.DataFrame(rows), rec


def _atoms(state: dict[str, Any] | None) -> int | None:
    try:
        return int(state["config"]["particles"]["n"])  # type: ignore[index]
    except (TypeError, KeyError, ValueError):
        return None


def eta_seconds(df: pd.DataFrame, workers: int) -> float:
    """Wall seconds left: estimated steps left at the measured est. steps per second."""
    left = float(((1.0 - df["progress"]) * df["est_steps"])[
        df["status"].isin(["pending", "running"])].sum())
    fin = df[(df["status"] == "done") & df["wall_seconds"].notna()
             & (df["wall_seconds"].astype(float) > 0)]
    if len(fin):
        speed = float(fin["est_steps"].sum() / fin["wall_seconds"].astype(float).sum())
    else:
        n = df["n"].dropna()
        speed = ATOM_STEPS_PER_SECOND / (float(n.median()) if len(n) else 1000.0)
    return left / speed / max(1, workers)


def report(sweep_dir: str | Path) -> str:
    """The text ``lmpflow status`` prints."""
    df, rec = jobs(sweep_dir)
    workers = int(rec.get("execution", {}).get("workers", 1))
    count = df["status"].value_counts()
    lines = [f"sweep {rec.get('name', '?')!r} in {sweep_dir}: "
             + ", ".join(f"{s} {int(count.get(s, 0))}" for s in
                         ("done", "running", "failed", "skipped", "pending"))
             + f" | ETA {_dur(eta_seconds(df, workers))} on {workers} workers"]
    for r in df.itertuples():
        params = ", ".join(f"{k}={v}" for k, v in r.params.items()) or "(base)"
        tail = f"  {r.reason}" if r.status in ("failed", "skipped") and r.reason else ""
        pct = f"{100 * r.progress:5.1f}%"
        lines.append(f"  {r.kind:7s} {r.id[:8]}  {r.status:8s} {pct}  {params}{tail}")
    return "\n".join(lines)
