"""``lmpflow status SWEEP_DIR``: where a sweep stands, from its own records only (and
``lmpflow status RUN_DIR``: where one run stands, :func:`run_report`).

Reads ``SWEEP_DIR/sweep.json`` (written by the sweep at every job's end and when it stops)
and each job's ``state.json`` (written by the run at every checkpoint and stage end), both
through the models that wrote them (:mod:`lmpflow.studies.record`,
:func:`lmpflow.io.runstate.read_state`), so it works while the sweep runs in another process
or on a cluster node that shares the folder. A job is

* ``done``: its state says finished (whatever the record says);
* ``running``: a process holds its folder's writer lock (``.writer.lock``) now;
* ``failed`` / ``skipped``: from the record, with its reason, or failed from its state
  (``status = "failed"`` and the error);
* ``interrupted``: its state is not finished and no process writes it: the run was stopped
  (a signal to the sweep, a kill, a cancelled Slurm job); the next sweep resumes it from
  its last checkpoint;
* ``pending``: no state yet and nobody writing it;
* ``damaged``: its ``state.json`` is not a run's state (a list, a folder, a string
  ``steps_done``, ...): shown with the file and what is wrong, the other jobs as usual.

A ``SWEEP_DIR`` that is not a folder, or whose ``sweep.json`` is not a sweep record, is one
error naming the file (the command's exit code 2). Running is read from the lock, so a run
killed while its state said "running" is not shown running forever. (On a cluster the lock
is seen across nodes where the shared file system passes ``flock`` on, as NFSv4 does.)

Progress is ``steps_done / est_steps``. The ETA divides the estimated steps left by the
sweep's measured speed: est. steps per wall second of its finished jobs in this sweep (or the
sweep's own cost model before any has finished, or when they recorded no estimate), over its
workers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from lmpflow.errors import DamagedFileError
from lmpflow.io import runstate
from lmpflow.io.folder import SWEEP, RunFolder
from lmpflow.model.estimate import duration
from lmpflow.studies import record
from lmpflow.studies.jobs import ATOM_STEPS_PER_SECOND

COLUMNS = ("id", "kind", "status", "progress", "wall_seconds", "reason", "params")
SHOWN = ("done", "running", "failed", "skipped", "interrupted", "damaged", "pending")


def _state(folder: Path) -> tuple[dict[str, Any] | None, str]:
    """A job's state (None when it has none yet) and, for a damaged one, what is wrong."""
    path = RunFolder(folder).state
    if not (path.exists() or path.is_symlink()):
        return None, ""
    try:
        state = runstate.read_state(folder)
        wall = state.get("wall_seconds")
        if wall is not None and (isinstance(wall, bool) or not isinstance(wall, (int, float))
                                 or not 0 <= wall < math.inf):
            raise DamagedFileError(f"{path}: wall_seconds = {wall!r}: allowed a number >= 0")
    except DamagedFileError as err:
        return None, str(err)
    return state, ""


def _status(recorded: str, state: dict[str, Any] | None, writing: bool) -> str:
    if state is not None and state.get("status") == "finished":
        return "done"
    if writing:
        return "running"
    if recorded in ("failed", "skipped"):
        return recorded
    if state is None:
        return "interrupted" if recorded == "interrupted" else "pending"
    return "failed" if state.get("status") == "failed" else "interrupted"


def jobs(sweep_dir: str | Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """One row per job of the sweep (see the module doc) and the sweep's record.

    Raises
    ------
    DamagedFileError
        ``sweep_dir`` is not a sweep folder or its record is damaged (the message names it).
    """
    sweep_dir = Path(sweep_dir)
    rec = record.read(sweep_dir)
    rows = []
    for jid, j in rec.jobs.items():
        folder = sweep_dir / j.folder
        state, damage = _state(folder)
        status = "damaged" if damage else _status(j.status, state, runstate.busy(folder))
        reason = damage or j.reason
        if status == "failed" and state is not None and state.get("error") and not reason:
            reason = f"{state.get('failed_stage')} at step {state.get('failed_step')}: " \
                     f"{state['error']}"
        if status == "interrupted" and not reason:
            reason = (f"its state says {state.get('status')!r} but no process writes it: "  # type: ignore[union-attr]
                      "resumes from its last checkpoint when the sweep runs again")
        done = 0.0 if state is None else float(state["steps_done"])
        est = j.est_steps
        progress = 1.0 if status == "done" else (min(done / est, 0.99) if est > 0 else 0.0)
        rows.append({"id": jid, "kind": j.kind, "status": status, "progress": progress,
                     "wall_seconds": (state or {}).get("wall_seconds", j.wall_seconds),
                     "reason": reason, "params": j.params, "est_steps": est,
                     "n": _atoms(state)})
    return pd.DataFrame(rows), rec.model_dump()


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
    speed = 0.0
    if len(fin):
        speed = float(fin["est_steps"].sum() / fin["wall_seconds"].astype(float).sum())
    if not speed > 0:  # none finished, or none with an estimate: the cost model
        n = df["n"].dropna()
        speed = ATOM_STEPS_PER_SECOND / (float(n.median()) if len(n) else 1000.0)
    return left / speed / max(1, workers)


def is_run_folder(folder: str | Path) -> bool:
    """``folder`` holds one run (its state or its series), not a sweep."""
    f = RunFolder(Path(folder))
    return not (Path(folder) / SWEEP).exists() and (f.state.exists() or f.h5.exists())


def run_report(folder: str | Path) -> str:
    """The text ``lmpflow status RUN_DIR`` prints: the run's state (finished, running,
    interrupted, failed, killed: :func:`lmpflow.post.summary.unfinished`) and its stages,
    those done, the one it is in or stopped in, those left."""
    from lmpflow.post.summary import unfinished

    folder = Path(folder)
    run = RunFolder(folder)
    state = run.read_state()
    if state is None:  # its series, no commit yet
        if runstate.busy(folder):
            return f"run in {folder}: running, before its first checkpoint"
        return (f"run in {folder}: killed before its first checkpoint (no state.json): "
                "nothing to resume; start it again into a new --out (or delete this one)")
    why = unfinished(folder)
    try:
        names = [st.get("name", st.get("type")) for st in state["config"]["stages"]]
        name = state["config"].get("name", "scene")
    except (KeyError, TypeError, AttributeError):
        return f"run in {folder}: {why or 'finished'}"
    if why is None:
        cost = ", ".join(f"{float(state[k]):{form}}{unit}" for k, form, unit in (
            ("steps_run", ".0f", " steps"), ("wall_seconds", ".3g", " s wall"),
            ("cpu_seconds", ".3g", " s CPU")) if isinstance(state.get(k), (int, float))
            and not isinstance(state.get(k), bool))
        return (f"run {name!r} in {folder}: finished" + (f" ({cost})" if cost else "") +
                "\n  stages done: " + stage_list(names))
    here, at = state.get("failed_stage"), state.get("stage_index", 0)
    index = names.index(here) if here in names else at if (
        isinstance(at, int) and 0 <= at <= len(names)) else len(names)
    lines = [f"run {name!r} in {folder}: {why}"]
    if names[:index]:
        lines.append("  stages done: " + stage_list(names[:index]))
    if index < len(names):
        lines.append(f"  {'in' if runstate.busy(folder) else 'stopped in'}: {names[index]}")
    if names[index + 1:]:
        lines.append("  stages left: " + stage_list(names[index + 1:]))
    return "\n".join(lines)


STAGES_SHOWN = 6
"""Stage names shown at each end of a long list (a multi-rate fast pass has 83-409)."""


def stage_list(names: list[str]) -> str:
    """``names`` joined; the middle of a list longer than 2 x STAGES_SHOWN + 1 as
    "... (N more)"."""
    if len(names) <= 2 * STAGES_SHOWN + 1:
        return ", ".join(names)
    k = STAGES_SHOWN
    return (", ".join(names[:k]) + f", ... ({len(names) - 2 * k} more), "
            + ", ".join(names[-k:]))


def report(sweep_dir: str | Path) -> str:
    """The text ``lmpflow status`` prints."""
    df, rec = jobs(sweep_dir)
    w = rec["execution"].get("workers", 1)
    workers = w if isinstance(w, int) and not isinstance(w, bool) and w >= 1 else 1
    count = df["status"].value_counts()
    lines = [f"sweep {rec['name']!r} in {sweep_dir}: "
             + ", ".join(f"{s} {int(count.get(s, 0))}" for s in SHOWN
                         if s not in ("interrupted", "damaged") or count.get(s, 0))
             + f" | ETA {duration(eta_seconds(df, workers))} on {workers} worker"
             + "s" * (workers != 1)]
    names = [param_name(r.params, list(df["params"])) for r in df.itertuples()]
    width = max([len(n) for n in names] + [4])
    lines.append(f"  {'kind':7s} {'run':{width}s}  {'status':11s} {'done':>6s}  id")
    for r, name in zip(df.itertuples(), names):
        tail = f"  {r.reason}" if r.status in ("failed", "skipped", "interrupted",
                                                 "damaged") and r.reason else ""
        pct = f"{100 * r.progress:5.1f}%"
        lines.append(f"  {r.kind:7s} {name:{width}s}  {r.status:11s} {pct}  {r.id[:8]}{tail}")
    return "\n".join(lines)


def short_keys(keys: list[str]) -> dict[str, str]:
    """Each dotted sweep key by its last part (``material.mu`` -> ``mu``), or by as many
    last parts as tell it from the others (``load.strain_rate``, ``window.strain_rate``)."""
    out = {}
    for k in keys:
        parts = k.split(".")
        n = 1
        while n < len(parts) and sum(o.split(".")[-n:] == parts[-n:] for o in keys) > 1:
            n += 1
        out[k] = ".".join(parts[-n:])
    return out


def param_name(params: dict[str, Any], every: list[dict[str, Any]] | None = None) -> str:
    """A job named by its sweep parameters, ``mu=0.1 seed=2`` (short keys:
    :func:`short_keys` over the keys of ``every`` job), ``(base)`` without any."""
    keys = sorted({k for p in (every or [params]) for k in p}, key=str)
    short = short_keys(keys)
    return " ".join(f"{short[k]}={v:g}" if isinstance(v, float) else f"{short[k]}={v}"
                    for k, v in params.items()) or "(base)"


def _run_word(folder: Path) -> str:
    """finished / running / stopped (resumable) / not started, of one run folder."""
    state = RunFolder(folder).read_state()
    if runstate.busy(folder):
        return "running"
    if state is None:
        return "not started" if not folder.exists() else "killed before its first checkpoint"
    return "finished" if state.get("status") == "finished" else "stopped (a rerun resumes it)"


def _study_line(folder: Path) -> str:
    """One line for a multi-rate study folder: its record's outcome, or where it is."""
    from lmpflow.studies import multirate as mr

    record = folder / mr.RECORD
    if record.exists():
        try:
            rec = json.loads(record.read_text())
        except (OSError, ValueError) as err:
            return f"{mr.RECORD} unreadable ({err}); a rerun writes it again"
        flags = sorted({f.get("kind", "?") for f in rec.get("flags", [])})
        return (f"finished: {len(rec.get('events', []))} fast event(s), "
                f"{len(rec.get('segments', []))} segment(s), speed-up "
                f"{float(rec.get('cost', {}).get('speedup', float('nan'))):.3g}x"
                + (f"; flagged: {', '.join(flags)}" if flags else ""))
    segs = sorted((folder / mr.SEGMENTS).iterdir()) if (folder / mr.SEGMENTS).is_dir() else []
    words = [_run_word(s) for s in segs]
    return (f"fast pass {_run_word(folder / mr.FAST)}; segments: {words.count('finished')} "
            f"finished of {len(segs)} planned so far"
            + (f", {words.count('running')} running" if "running" in words else ""))


def multirate_report(folder: str | Path) -> str | None:
    """The text ``lmpflow status`` prints for a multi-rate study folder (``fast/``,
    ``segments/``, ``multirate.json``) or a folder of points (``points/``, ``prepare/``);
    None for any other folder."""
    from lmpflow.studies import multirate as mr
    from lmpflow.studies import multirate_points as mp

    folder = Path(folder)
    if (folder / mp.POINTS).is_dir():
        lines = [f"multirate points in {folder}:"]
        for d in sorted((folder / mp.PREPARE).iterdir()) if (folder / mp.PREPARE).is_dir() \
                else []:
            lines.append(f"  shared preparation {d.name}: {_run_word(d)}")
        for d in sorted((folder / mp.POINTS).iterdir()):
            if d.is_dir():
                lines.append(f"  {d.name}: {_study_line(d)}")
        return "\n".join(lines)
    if (folder / mr.RECORD).exists() or (folder / mr.FAST).is_dir():
        return f"multirate study in {folder}: {_study_line(folder)}"
    return None
