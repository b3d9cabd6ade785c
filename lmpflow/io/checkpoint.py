"""The commit of a checkpoint, and the state file's record of how a run ended.

The steps of :mod:`lmpflow.io.runstate`'s order that touch only files: a restart file LAMMPS
wrote under a temporary name made durable under its own (:func:`settle_restart`), its sidecar
(:func:`write_sidecar`), then for a resume checkpoint ``state.json`` naming it, the
``last.*`` links and the pruning of older generations (:func:`commit_resume`). The driver
(:mod:`lmpflow.simulate.runner`) has LAMMPS write the restart file and flushes the HDF5 file
in between. The end of a run (finished, failed, interrupted) is recorded in the same state
file (:func:`mark_finished`, :func:`mark_ended`), and a resumed run's HDF5 file is cut back
to its checkpoint (:func:`rewind`) after its state names the checkpoint to continue from
(:func:`resume_point`).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.io import runstate
from lmpflow.io.folder import STATE, fsync, sidecar, write_json
from lmpflow.io.runstate import Entry
from lmpflow.io.store import RunStore
from lmpflow.model.config import Scene, from_dict

logger = logging.getLogger("lmpflow.io.checkpoint")


def settle_restart(tmp: str | Path, rel: str | Path) -> str:
    """Make the restart file LAMMPS wrote to ``tmp`` durable as ``rel`` (fsync, rename);
    its sha256."""
    fsync(tmp)
    os.replace(tmp, rel)
    return runstate.sha256(rel)


def write_sidecar(rel: str | Path, meta: dict[str, Any], sha: str | None) -> None:
    """The sidecar of restart file ``rel``: its metadata and sha256 (atomically)."""
    write_json(sidecar(rel), {**meta, "sha256": sha})


def commit_resume(folder: Path, config: dict[str, Any], entry: Entry,
                  previous: Entry | None) -> None:
    """Commit the resume checkpoint ``entry`` (its restart file and sidecar already written,
    the HDF5 file flushed to its counts): ``state.json`` names it and ``previous`` (the
    fallback), then the links, then older generations are deleted.

    Parameters
    ----------
    folder
        The run folder.
    config
        The scene's dict (``Scene.to_dict()``), which a resume validates back.
    entry, previous
        The new checkpoint and the one before it (None for the first).
    """
    runstate.write_state(folder / STATE, {
        "config": config, "stage_index": entry.stage_index, "steps_done": entry.steps_done,
        "step": entry.step, "branch": entry.branch, "status": "running",
        "generation": entry.generation, "checkpoint": entry.to_dict(),
        "previous": previous.to_dict() if previous else None})
    runstate.link_last(folder, entry)
    runstate.prune(folder, {entry.path} | ({previous.path} if previous else set()))


def mark_finished(path: str | Path, spent: dict[str, float]) -> None:
    """Record in the state file at ``path`` that the run finished, and its cost ``spent``
    (summed over the processes that made it)."""
    st = json.loads(Path(path).read_text())
    st["status"] = "finished"
    st.update(spent)
    write_json(path, st)


def mark_ended(path: str | Path, fallback: dict[str, Any], fields: dict[str, Any]) -> bool:
    """Record ``fields`` (status, error, where) in the state file at ``path``, or in
    ``fallback`` (the state the run started from) where that file is missing or unreadable.
    Nothing is written where both are empty (no checkpoint was committed: the folder stays one
    to start over in); True when written."""
    path = Path(path)
    try:
        st = json.loads(path.read_text()) if path.exists() else dict(fallback)
    except (OSError, ValueError):
        st = dict(fallback)
    if not st:
        return False
    st.update(fields)
    write_json(path, st)
    return True


def rewind(store: RunStore, entry: Entry) -> None:
    """Bring the HDF5 file of a killed run back to the resume checkpoint ``entry``: repair a
    write a kill cut short (its journal), check the file, rewrite it in the current layout if
    it is of the earlier one, then cut its series and snapshots back to what they were at
    ``entry``."""
    store.recover()
    store.verify()
    store.upgrade()
    if entry.rows is not None and entry.snapshots is not None:
        store.truncate_to(entry.rows, entry.snapshots)
    else:  # a state file from before row counts
        store.truncate_through(entry.branch, entry.step)


def resume_point(out: Path, state: dict[str, Any]) -> tuple[Scene, Entry, int]:
    """The scene (as the state records it), the intact checkpoint to continue from and the
    newest generation number of a killed run's ``state``; a damaged newer checkpoint is
    passed over with a warning.

    Raises
    ------
    DamagedFileError
        When the state's config is invalid, or no checkpoint it names is intact.
    """
    try:
        scene = from_dict(state["config"])
    except ConfigError as err:
        raise DamagedFileError(f"{out / STATE}: its config is not valid: {err}") from None
    candidates = runstate.entries(out, state, len(scene.stages))
    entry, damage = runstate.usable(out, candidates)
    for bad in damage:
        logger.warning(f"lmpflow: warning: {bad}; resuming from the previous checkpoint "
                       f"{entry.path} (step {entry.step})")
    generation = max(e.generation for e in candidates)
    return scene, entry, generation
