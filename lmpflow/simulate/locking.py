"""Claiming a run folder: the checks before any work, and the writer lock held across ranks.

One process writes a run folder at a time (:func:`lmpflow.io.runstate.writer_lock`, held by
rank 0); a refusal found on rank 0 is raised on every rank (:func:`on_root`), so that no rank
waits at a collective for one that gave up.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError, ForeignFilesError
from lmpflow.io import runstate
from lmpflow.io.folder import LOCK, RunFolder

logger = logging.getLogger("lmpflow.simulate.locking")


def check_out(out: Path) -> None:
    """Refuse a run folder that holds a run, holds files lmpflow did not write
    (:meth:`RunFolder.foreign`), is a file, or cannot be created or written (before any
    work; nothing is created)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"run folder {out}: a file; allowed: a new or an empty folder")
    if RunFolder(out).uncommitted():
        raise FileExistsError(f"{out} holds a run killed before its first checkpoint (no "
                              "state.json): nothing to resume; delete it, or use another --out")
    if RunFolder(out).holds_run():
        raise FileExistsError(f"{out} already holds a run: use --resume, or another --out")
    foreign = RunFolder(out).foreign()
    if foreign:  # a run replaces lmpflow's own file names only; a user's files stay refused
        named = ", ".join(str(p.relative_to(out)) for p in foreign[:5]) + (
            f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise ForeignFilesError(f"run folder {out} holds files lmpflow did not write ({named}); "
                                "allowed: a new or an empty folder, or one holding only "
                                "lmpflow's files")
    base = out
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ConfigError(f"run folder {out}: {base} is a file, not a folder")
    try:  # a probe: read-only folders and file systems (also for root)
        os.rmdir(tempfile.mkdtemp(prefix=".lmpflow-probe-", dir=base))
    except OSError as err:
        raise ConfigError(f"run folder {out}: cannot write in {base} "
                          f"({err.strerror or err}); allowed: a writable location") from None


def discard_uncommitted(out: Path) -> None:
    """Delete the files of a run killed before its first checkpoint (with a warning)."""
    logger.warning(f"lmpflow: warning: {out} holds a run killed before its first checkpoint "
                   "(no state.json): its files are discarded and the run starts again")
    RunFolder(out).discard_uncommitted()


@contextlib.contextmanager
def writing(out: Path, comm: Any) -> Iterator[None]:
    """Hold ``out``'s writer lock (:func:`runstate.writer_lock`) on rank 0 for the body;
    every rank raises :class:`runstate.BusyError` if another process holds it. A run that
    fails before writing anything takes the folder it created with it."""
    created = not out.exists()
    top = out  # the outermost folder this run creates
    while not top.parent.exists():
        top = top.parent
    me = 0 if comm is None else comm.Get_rank()
    with contextlib.ExitStack() as stack:
        err = None
        if me == 0:
            try:
                stack.enter_context(runstate.writer_lock(out))
            except runstate.BusyError as e:
                err = str(e)
        err = err if comm is None else comm.bcast(err, root=0)
        if err is not None:
            raise runstate.BusyError(err)
        try:
            yield
        except BaseException:
            if me == 0 and created and out.is_dir() and {
                    p.name for p in out.iterdir()} <= {LOCK}:
                shutil.rmtree(top, ignore_errors=True)
            raise


def on_root(comm: Any, fn: Callable[[], Any]) -> None:
    """Call ``fn`` on rank 0 only and raise the refusal it raises (a damaged file, a busy or
    occupied folder, a bad input) on every rank: the others would wait at the next
    collective forever, and a rank that looked at the folder itself could find rank 0's own
    lock and fail alone."""
    err: Exception | None = None
    if comm is None or comm.Get_rank() == 0:
        try:
            fn()
        except (runstate.BusyError, FileExistsError, ConfigError) as e:  # DamagedFileError too
            err = e
    err = err if comm is None else comm.bcast(err, root=0)
    if err is not None:
        raise err
