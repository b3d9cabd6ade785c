"""SIGTERM and SIGINT to a run: a request to stop at the next chunk, not an exception.

Python turns SIGINT into ``KeyboardInterrupt`` wherever the interpreter happens to be: inside
a LAMMPS call's return, a ``finally`` block, or a weakref callback, where it is printed as
"Exception ignored" and lost, so that the run went on. Here, once the driver runs its
blocks, both signals only set a flag; the driver reads it after every chunk (LAMMPS runs the
chunk to its end: a C call is not interrupted), writes a resume checkpoint, marks the run
``interrupted`` and stops. Before that (the set-up: the gas, which takes minutes at large N,
and the files) a signal raises :class:`Interrupted` at once, as nothing is committed yet. A
second signal while the first is pending stops at once (``KeyboardInterrupt``): the user
insists; once the stop is being carried out (:meth:`StopRequest.settle`), further signals are
only recorded, so that the checkpoint and ``state.json`` are written whole.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):
    """The run stopped on a signal (:attr:`signum`), its resume checkpoint committed
    (``note``: which one, where it is not at the stopping step)."""

    def __init__(self, signum: int, note: str = "") -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}{note}")
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """The shell's convention for a process ended by the signal: 128 + its number."""
        return 128 + self.signum


class StopRequest:
    """Context manager: while inside, SIGINT and SIGTERM set :attr:`signum` (the first one
    received) instead of raising; the previous handlers come back on exit. Outside the main
    thread (where handlers cannot be installed) it does nothing and :attr:`signum` stays None.
    """

    def __init__(self, immediate: bool = True) -> None:
        self.signum: int | None = None
        self.immediate = immediate
        """Raise :class:`Interrupted` in the handler (the set-up), else only set the flag."""
        self.settled = False
        """Once the stop is being carried out: further signals are recorded, not raised."""
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)  # type: ignore[arg-type]
        self._previous.clear()

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal came."""
        if self.signum is not None:
            raise Interrupted(self.signum)

    def settle(self) -> None:
        """From now on a signal is only recorded: the stop is being carried out (its resume
        checkpoint and the state's record), which a second signal must not cut short."""
        self.settled = True

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.settled:
            return
        if self.signum is not None:
            raise KeyboardInterrupt(f"{signal.Signals(signum).name} twice: stopping now")
        self.signum = signum
        if self.immediate:
            raise Interrupted(signum)
