"""The run watchdog: a run that makes no progress for a set time is ended with its stacks.

:func:`faulthandler.dump_traceback_later` runs in a C thread, so it fires while LAMMPS or MPI
holds the interpreter; the stacks of every thread go to ``watchdog.<rank>.txt`` and the process
exits. The run stays resumable, like a killed one.
"""

from __future__ import annotations

import faulthandler
import time
from pathlib import Path

WATCHDOG_SECONDS = 3600.0
"""Default time a run may go without finishing a chunk (its steps, sample and checkpoint)."""


class Watchdog:
    """Ends a run that makes no progress for ``seconds`` with the Python stacks of every
    thread in ``path``. Fed before every chunk of a (de)compression, paused between them;
    0 = off. A chunk that holds several samples is sized to half the time at the last chunk's
    pace (:func:`lmpflow.simulate.schedule.batch_samples`).

    Parameters
    ----------
    seconds
        The timeout (0: off).
    path
        Where the stacks go (None: off).
    """

    def __init__(self, seconds: float, path: Path | None) -> None:
        self.seconds = float(seconds)
        self.path = path
        self.file = open(path, "w") if self.seconds > 0 and path is not None else None
        self.armed: float | None = None   # time.monotonic() of the last arming
        self.slack = min(1.0, self.seconds / 10)

    def feed(self) -> None:
        """Re-arm, unless armed less than ``slack`` (1 s, or a tenth of the timeout) ago:
        arming costs ~1 ms (faulthandler restarts its thread), as much as a small scene's
        chunk, and the deadline moves by at most the slack."""
        if self.file is None:
            return
        now = time.monotonic()
        if self.armed is None or now - self.armed >= self.slack:
            faulthandler.dump_traceback_later(self.seconds, exit=True, file=self.file)
            self.armed = now

    def pause(self) -> None:
        """Disarm (the next feed arms at once)."""
        if self.file is not None:
            faulthandler.cancel_dump_traceback_later()
            self.armed = None

    def close(self) -> None:
        """Stop watching; the (empty) stacks file goes."""
        if self.file is not None:
            self.pause()
            self.file.close()
            self.file = None
            if self.path is not None and self.path.stat().st_size == 0:
                self.path.unlink(missing_ok=True)
