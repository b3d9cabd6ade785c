"""Stopping a local sweep on SIGTERM or SIGINT: its runs stop with it, none is left behind.

Each run of a local sweep is an ``lmpflow run`` process (with ``ranks > 1``: ``mpiexec`` and
its ranks) started in a process group of its own (:class:`Runs`), so that a Ctrl-C at the
terminal reaches the sweep alone and the sweep decides what its runs get. While
:func:`stop_on_signals` is active, SIGTERM or SIGINT to the sweep

1. forwards the same signal to every run's process group (``lmpflow run`` stops at its next
   chunk and records its state; until it handles the signal, the signal ends it, and its
   state is its last checkpoint), and starts no further run;
2. after :data:`GRACE` seconds, or at a second signal, kills what is left (SIGKILL).

The sweep then records the stopped runs as ``interrupted`` in ``sweep.json``
(:func:`lmpflow.studies.sweep.run_sweep`) and ends with :class:`Interrupted`; ``lmpflow
status`` shows each run's real state from its ``state.json`` and writer lock, and the same
sweep run again resumes them from their checkpoints.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator

GRACE = 60.0
"""Seconds the runs have to stop after the signal is forwarded, before SIGKILL."""

STOPPED_EXIT = -1000
"""Return code of a run the stopped sweep did not start."""


class Interrupted(KeyboardInterrupt):
    """A sweep stopped by a signal (its runs are stopped and recorded); ``signum`` names it.
    A KeyboardInterrupt, so that what handles Ctrl-C handles it."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


class Runs:
    """The run processes of a sweep, each in a process group of its own."""

    def __init__(self) -> None:
        self._procs: set[subprocess.Popen] = set()
        self._lock = threading.RLock()  # the handler may interrupt a holder
        self.signum: int | None = None
        self.stopped_at = 0.0

    def run(self, args: list[str]) -> tuple[int, str]:
        """Run ``args`` to its end; (return code, tail of its stderr). Not started once the
        sweep is stopped (:data:`STOPPED_EXIT`)."""
        with self._lock:
            if self.signum is not None:
                return STOPPED_EXIT, "not started: the sweep was stopped"
            proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                    text=True, process_group=0)
            self._procs.add(proc)
        try:
            _, err = proc.communicate()
        finally:
            with self._lock:
                self._procs.discard(proc)
        return proc.returncode, "\n".join(err.strip().splitlines()[-6:])

    def _signal(self, signum: int) -> None:
        for proc in list(self._procs):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signum)

    def stop(self, signum: int) -> None:
        """Forward ``signum`` to every run (a second call kills them)."""
        with self._lock:
            again = self.signum is not None
            if not again:
                self.signum, self.stopped_at = signum, time.time()
            self._signal(signal.SIGKILL if again else signum)

    def overdue(self) -> None:
        """Kill the runs still going :data:`GRACE` seconds after the stop."""
        if self.signum is not None and time.time() - self.stopped_at > GRACE:
            with self._lock:
                self._signal(signal.SIGKILL)


@contextlib.contextmanager
def stop_on_signals(runs: Runs) -> Iterator[None]:
    """SIGTERM and SIGINT stop ``runs`` while the body runs (handlers of the main thread,
    restored on leaving; elsewhere nothing is installed)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = (signal.SIGTERM, signal.SIGINT)
    before = {s: signal.getsignal(s) for s in sigs}
    for s in sigs:
        signal.signal(s, lambda signum, frame: runs.stop(signum))
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)
