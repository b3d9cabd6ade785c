"""Why a run stopped: the errors :func:`lmpflow.simulate.runner.run` raises, the likely cause
of a LAMMPS failure, and the record of the stop in ``state.json`` and the HDF5 file."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from lmpflow.io import checkpoint
from lmpflow.io.folder import STATE
from lmpflow.io.store import RunStore

CAUSES = (
    ("Lost atoms", "particles moved too far in one step: time step too large for the contact "
                   "stiffness, or overlaps exploded (see the dt/t_c numbers of `lmpflow info`)"),
    ("Out of range atoms", "positions became huge: unstable integration (dt, damping)"),
    ("Neighbor list overflow", "far too many neighbours: overlaps exploded or skin too large"),
    ("nan", "a NaN appeared: unstable integration (dt, damping, strain rate)"),
    ("Cannot open", "a file named in the deck is missing or not readable"),
    ("No space left", "the disk is full: free space, then resume the run"),
)
"""(text in LAMMPS's message, what it likely means), first match wins."""


class RunError(RuntimeError):
    """A run that stopped; the message names stage, step and the likely cause."""


class RunInterrupted(RunError):
    """A signal stopped the run at a chunk's end, after its resume checkpoint; ``state.json``
    says ``interrupted`` and the message gives the resume command."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def likely_cause(message: str) -> str:
    """The likely cause of a LAMMPS error ``message`` (:data:`CAUSES`), else where to look."""
    low = message.lower()
    for key, cause in CAUSES:
        if key.lower() in low:
            return cause
    return "see log.lammps in the run folder"


def record_failure(store: RunStore, me: int, stage: str, step: int, msg: str,
                   state: dict[str, Any], status: str = "failed") -> str:
    """Record why the run ended early in ``state.json`` (of the working directory, the run
    folder) and the HDF5 file; returns where (stage and step).

    Parameters
    ----------
    store
        The run's HDF5 file (flushed first).
    me
        This rank (rank 0 alone writes).
    stage, step
        Where the run stopped (step -1 where LAMMPS could not say).
    msg
        Why.
    state
        The state the run started from, recorded where ``state.json`` is unreadable.
    status
        ``failed`` (the likely cause is added) or ``interrupted``.
    """
    where = f"stage {stage!r} at step {step}"
    if me == 0:
        try:
            store.flush()
        except Exception as err:  # e.g. the writer thread's last write (disk full): recorded
            msg = f"{msg}; the HDF5 file's last write failed too: {' '.join(str(err).split())}"
        fields: dict[str, Any] = {"status": status, "error": msg, "failed_stage": stage,
                                  "failed_step": step}
        if status == "failed":
            fields["likely_cause"] = likely_cause(msg)
        checkpoint.mark_ended(Path(STATE), state, fields)
        with contextlib.suppress(Exception):
            store.set_attr("error", f"{where}: {msg}")
    return where
