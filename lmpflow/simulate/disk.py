"""The disk guard: a run stops before a write that could fill the disk.

A full disk mid-write corrupts HDF5 files and leaves partial restart files; stopped before the
write, the run fails with its committed checkpoint intact and resumes once space is back.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path


class DiskFullError(RuntimeError):
    """Too little free space left for the run's next write."""


class DiskGuard:
    """Each series sample, snapshot and checkpoint first checks that the free space in
    ``folder`` exceeds twice the largest such write seen so far plus ``margin`` bytes. A series
    sample that only adds a row to the buffer (no write) reuses a reading less than ``fresh``
    seconds old that had twice the space needed (the file system is asked ~50 µs per call
    while the run writes, a sample's share of a small scene's chunk); every write is checked
    against a new reading.

    Parameters
    ----------
    folder
        The run folder.
    margin
        Bytes kept free beyond twice the largest write.
    fresh
        Seconds a reading serves a series sample.
    """

    def __init__(self, folder: Path, margin: int = 1 << 20, fresh: float = 0.5) -> None:
        self.folder, self.margin, self.largest, self.fresh = folder, margin, 0, fresh
        self._read: tuple[float, int] | None = None   # (time.monotonic(), free bytes)

    def learn(self, nbytes: int) -> None:
        """Note a write of ``nbytes`` (the largest so far sets the space needed)."""
        self.largest = max(self.largest, int(nbytes))

    def problem(self, what: str, small: bool = False) -> str | None:
        """Why ``what`` cannot be written now (None if it can); ``small``: a series sample."""
        need = 2 * self.largest + self.margin
        now = time.monotonic()
        if small and self._read is not None and now - self._read[0] < self.fresh and (
                self._read[1] >= 2 * need):
            return None
        free = shutil.disk_usage(self.folder).free
        self._read = (now, free)
        if free >= need:
            return None
        return (f"disk full: {free / 2**20:.2f} MiB free in {self.folder}, the next {what} "
                f"needs up to {need / 2**20:.2f} MiB; free space, then lmpflow run --resume "
                f"{self.folder}")
