"""A sweep's jobs: the prepares and branches it runs (:class:`Job`, :class:`Sweep`), the state
of each read from its store folder, and the sweep's record (``sweep.json``, written by
:func:`save` at every job's end through :mod:`lmpflow.studies.record`, and read back by
:func:`leaf_folders`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lmpflow.io.folder import RunFolder, SweepFolder
from lmpflow.studies import record
from lmpflow.version import __version__

ATOM_STEPS_PER_SECOND = 5.0e6
"""Serial throughput used for cost estimates (measured: 10.4k steps/s at N = 500)."""


@dataclass
class Job:
    """One process to run: a prepare stage group or a branch."""

    id: str
    kind: str  # "prepare" | "branch"
    folder: Path
    scene: dict[str, Any]
    params: dict[str, Any]
    parent: str | None = None
    est_steps: float = 0.0
    status: str = "pending"  # pending, cached, resume, running, done, failed, skipped
    reason: str = ""
    wall: float = 0.0
    children: list[str] = field(default_factory=list)

    @property
    def est_seconds(self) -> float:
        return self.est_steps * self.scene["particles"]["n"] / ATOM_STEPS_PER_SECOND


@dataclass
class Sweep:
    name: str
    out: Path
    jobs: dict[str, Job]
    execution: dict[str, Any]
    leaves: list[str]
    store: Path | None = None
    """Where its prepares and branches live (shared by the studies that name it)."""

    @property
    def prepares(self) -> list[Job]:
        return [j for j in self.jobs.values() if j.kind == "prepare"]

    @property
    def roots(self) -> list[Job]:
        """The jobs that wait for none: the prepares, and the branches of a base that starts
        from a restart file."""
        return [j for j in self.jobs.values() if j.parent is None]


def read_state(folder: Path) -> dict[str, Any] | None:
    """The run's state file; a damaged one reads as an unfinished run (its resume then
    fails with a message naming the file, recorded as the job's reason)."""
    return RunFolder(folder).read_state()


def run_status(folder: Path, state: dict[str, Any] | None = None) -> str:
    """'done', 'resume' (interrupted or failed run with a state file), or 'pending'."""
    state = read_state(folder) if state is None else state
    if state is None:
        return "pending"
    return "done" if state.get("status") == "finished" else "resume"


def refresh_status(sw: Sweep) -> None:
    """Set each job's status (and, when finished, its wall time) from its folder."""
    for j in sw.jobs.values():
        state = read_state(j.folder)
        s = run_status(j.folder, state)
        j.status = "cached" if s == "done" else s
        if state is not None and s == "done":  # the wall time it took when it ran
            j.wall = float(state.get("wall_seconds", 0.0))



def format_duration(s: float) -> str:
    """``42 s``, ``7.5 min`` (above 90 s), ``2.1 h`` (above 1.5 h): a job's cost."""
    return f"{s / 3600:.1f} h" if s > 5400 else f"{s / 60:.1f} min" if s > 90 else f"{s:.0f} s"



def save(sw: Sweep) -> None:
    """Write ``sweep.json`` (each job's status, wall time and reason), atomically."""
    data = {"name": sw.name, "lmpflow_version": __version__, "execution": sw.execution,
            "leaves": sw.leaves,
            "jobs": {j.id: {"kind": j.kind, "folder": os.path.relpath(j.folder, sw.out),
                            "params": j.params, "parent": j.parent, "status": j.status,
                            "reason": j.reason, "wall_seconds": round(j.wall, 2)
                            if j.status in ("done", "failed", "cached") else None,
                            "est_steps": j.est_steps}
                     for j in sw.jobs.values()}}
    folder = SweepFolder(sw.out)
    rec = record.validate(data, folder.record)  # what status reads back, checked as written
    folder.write(rec.model_dump())  # atomic: two sweeps into one folder, one whole wins


def leaf_folders(sweep_dir: str | Path) -> list[Path]:
    """Finished branch runs of a sweep folder (from its sweep.json)."""
    sweep_dir = Path(sweep_dir)
    rec = record.read(sweep_dir)
    out = []
    for jid in rec.leaves:
        folder = sweep_dir / rec.jobs[jid].folder
        if run_status(folder) == "done":
            out.append(folder)
    return out


def unfinished_leaves(sweep_dir: str | Path) -> list[Path]:
    """Branch runs of a sweep folder that have not finished (the ones :func:`leaf_folders`
    leaves out)."""
    sweep_dir = Path(sweep_dir)
    rec = record.read(sweep_dir)
    return [sweep_dir / rec.jobs[jid].folder for jid in rec.leaves
            if run_status(sweep_dir / rec.jobs[jid].folder) != "done"]
