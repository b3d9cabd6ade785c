"""One HDF5 file per run (``observables.h5``): series, per-contact snapshots, provenance.

Layout::

    /                attrs: config (JSON), deck (text), lmpflow_version, lammps_version,
                     lammps_packages (JSON), mpi_ranks, seed, stage_names (JSON), created
    /series/<col>    1-D datasets, one per column of :data:`lmpflow.io.schema.COLUMNS`
    /contacts/<k>    group per snapshot k (zero-padded): datasets id1, id2, delta_n, fn, ft,
                     sliding, x (N x 3 positions ordered by id); attrs step, time, phi, p,
                     stage, branch, box (3 edge lengths)
    /particles/radius  radii ordered by id (written with the first snapshot)
    /checkpoints     attrs: checkpoint name -> JSON of its metadata

The file is opened, appended to and closed at each flush, so a killed run leaves a readable
file holding everything up to the last flush. A serial run writes its full buffers in a writer
thread while LAMMPS runs (``background``); every call that reads the file, records a
checkpoint or ends the run first waits for that write. Datasets carry Fletcher-32 checksums: bytes
overwritten inside the file are an error on reading (:class:`DamagedFileError`), not data.
"""

from __future__ import annotations

import contextlib
import json
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from lmpflow.io.folder import RunFolder
from lmpflow.io.schema import COLUMNS, Contacts
from lmpflow.model.config import DamagedFileError

if TYPE_CHECKING:  # pandas is imported where a series is read (a run's start does without)
    import pandas as pd

_INT_COLUMNS = {"step", "n_contacts", "n_rattlers", "stage", "branch"}


class RunStore:
    """Buffered writer of one run's HDF5 file.

    Parameters
    ----------
    path : the HDF5 file.
    flush_every : samples buffered per write.
    background : write a full buffer in a writer thread (one write at a time; its error is
        raised by the next call), so that the caller goes on meanwhile: for a serial run,
        whose LAMMPS releases the interpreter while it runs. :meth:`flush` and every method
        that reads the file or records a checkpoint wait for it.
    """

    def __init__(self, path: str | Path, flush_every: int = 20, background: bool = False
                 ) -> None:
        self.path = Path(path)
        self.flush_every = flush_every
        self._rows: list[dict[str, float]] = []
        self._snaps: list[tuple[dict[str, Any], Contacts, Any]] = []
        self._writer = ThreadPoolExecutor(1, "lmpflow-hdf5") if background else None
        self._pending: Future | None = None
        self._inflight: tuple[list, list] = ([], [])    # what the thread's write holds
        self.largest_write = 0
        """The most bytes one write added to the file (for the disk-space guard)."""

    def create(self, attrs: dict[str, Any]) -> None:
        """Start a new file with provenance attributes and empty series."""
        with h5py.File(self.path, "w") as f:
            for k, v in attrs.items():
                f.attrs[k] = v if isinstance(v, (str, int, float)) else json.dumps(v)
            f.attrs["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            g = f.create_group("series")
            for c in COLUMNS:
                g.create_dataset(c, shape=(0,), maxshape=(None,), chunks=(4096,),
                                 dtype="i8" if c in _INT_COLUMNS else "f8", fletcher32=True)
            f.create_group("contacts")
            f.create_group("checkpoints")

    @property
    def flushes_next(self) -> bool:
        """Whether the next :meth:`append` writes the buffer (its rows and snapshots)."""
        return len(self._rows) + 1 >= self.flush_every

    def append(self, row: dict[str, float]) -> None:
        self._rows.append(row)
        if len(self._rows) < self.flush_every:
            return
        if self._writer is None:
            self.flush()
            return
        self._wait()
        self._inflight, self._rows, self._snaps = (self._rows, self._snaps), [], []
        self._pending = self._writer.submit(self._write, *self._inflight)

    def add_snapshot(self, info: dict[str, Any], contacts: Contacts,
                     atoms: tuple[np.ndarray, np.ndarray] | None = None,
                     box: np.ndarray | None = None) -> None:
        """Queue one per-contact snapshot, with positions and radii ordered by id."""
        info = dict(info) if box is None else {**info, "box": np.asarray(box, dtype=float)}
        self._snaps.append((info, contacts, atoms))

    def add_checkpoint(self, name: str, meta: dict[str, Any]) -> None:
        self.flush()
        with h5py.File(self.path, "a") as f:
            f["checkpoints"].attrs[name] = json.dumps(meta)

    def set_attr(self, name: str, value: str) -> None:
        self.flush()
        with h5py.File(self.path, "a") as f:
            f.attrs[name] = value

    def flush(self) -> None:
        """Write everything buffered, and wait for it (also for a write in the thread). What a
        failed write held stays buffered (the error is raised)."""
        self._wait()
        self._write(self._rows, self._snaps)
        self._rows, self._snaps = [], []

    def close(self) -> None:
        """End the writer thread, once its write is done (what is still buffered is not
        written: :meth:`flush` first)."""
        if self._writer is not None:
            self._writer.shutdown(wait=True)
            self._writer = None
        pending = self._pending
        if pending is not None and pending.exception() is not None:  # nobody waited for it
            warnings.warn(f"{self.path}: the last HDF5 write failed: {pending.exception()}",
                          RuntimeWarning, stacklevel=2)

    def _wait(self) -> None:
        """Wait for the writer thread's write; its error is raised here, and what it held goes
        back to the front of the buffers. Interrupted while waiting (Ctrl-C), the write stays
        pending, so that no second write overlaps it."""
        pending = self._pending
        if pending is None:
            return
        try:
            pending.result()
        except BaseException:
            if pending.done():
                rows, snaps = self._inflight
                self._rows[:0], self._snaps[:0] = rows, snaps
                self._pending, self._inflight = None, ([], [])
            raise
        self._pending, self._inflight = None, ([], [])

    def _write(self, rows: list[dict[str, float]],
               snaps: list[tuple[dict[str, Any], Contacts, Any]]) -> None:
        if not rows and not snaps:
            return
        size0 = self.path.stat().st_size if self.path.exists() else 0
        with h5py.File(self.path, "a") as f:
            if rows:
                g = f["series"]
                block = np.array([[r[c] for c in COLUMNS] for r in rows], dtype=float)
                for k, c in enumerate(COLUMNS):
                    ds = g[c]
                    n = ds.shape[0]
                    ds.resize((n + len(rows),))
                    ds[n:] = block[:, k]
            for info, c, atoms in snaps:
                g = f["contacts"].create_group(f"{len(f['contacts']):06d}")
                for k, v in info.items():
                    g.attrs[k] = v
                arrays = [("id1", c.id1), ("id2", c.id2), ("delta_n", c.delta), ("fn", c.fn),
                          ("ft", c.ft), ("sliding", c.sliding)]
                if atoms is not None:
                    arrays.append(("x", atoms[0]))
                    if "particles" not in f:
                        f.create_dataset("particles/radius", data=atoms[1], fletcher32=True)
                for name, arr in arrays:
                    g.create_dataset(name, data=arr, compression="gzip", compression_opts=1,
                                     fletcher32=True)
        self.largest_write = max(self.largest_write, self.path.stat().st_size - size0)

    def counts(self) -> tuple[int, int]:
        """(series rows, snapshots) in the file, after a flush: what a checkpoint records."""
        self.flush()
        with _open(self.path, "r") as f:
            return int(f["series"]["step"].shape[0]), len(f["contacts"])

    def verify(self) -> None:
        """Read every dataset once (their Fletcher-32 checksums are checked on reading):
        a resume does not continue a file whose recorded data is damaged.

        Raises
        ------
        DamagedFileError
            Naming the file and the first unreadable dataset.
        """
        self.flush()
        with _open(self.path, "r") as f:
            names: list[str] = []
            f.visititems(lambda name, obj: names.append(name)
                         if isinstance(obj, h5py.Dataset) else None)
            for name in names:
                try:
                    f[name][()]
                except (OSError, ValueError, KeyError) as err:
                    why = " ".join(str(err).split())
                    raise DamagedFileError(f"{self.path}: dataset /{name} is corrupted "
                                           f"({why})") from None

    def truncate_to(self, rows: int, snapshots: int) -> None:
        """Keep the first ``rows`` series rows and ``snapshots`` snapshots (used on resume:
        the counts the resume checkpoint recorded, so nothing after it stays and nothing
        before it goes, also inside a branch, where ``step`` is not monotonic).

        Raises
        ------
        DamagedFileError
            When the file holds fewer rows or snapshots than the checkpoint recorded.
        """
        self.flush()
        with _open(self.path, "a") as f:
            have, snaps = int(f["series"]["step"].shape[0]), sorted(f["contacts"])
            if have < rows or len(snaps) < snapshots:
                raise DamagedFileError(
                    f"{self.path}: holds {have} series rows and {len(snaps)} snapshots, fewer "
                    f"than the {rows} and {snapshots} recorded at the resume checkpoint: data "
                    "was lost (truncated or replaced file)")
            for c in f["series"]:
                f["series"][c].resize((rows,))
            for k in snaps[snapshots:]:
                del f["contacts"][k]

    def truncate_through(self, branch: int, step: int) -> None:
        """Keep the rows and snapshots up to (``branch``, ``step``): resume of a run whose
        state file records no row counts. (branch, step) increases along the series even
        where ``step`` alone falls back (a branch restarts from an earlier checkpoint)."""
        self.flush()
        with _open(self.path, "r") as f:
            b, s = f["series"]["branch"][:], f["series"]["step"][:]
            snaps = [(int(f["contacts"][k].attrs.get("branch", 0)),
                      int(f["contacts"][k].attrs["step"])) for k in sorted(f["contacts"])]
        before = (b < branch) | ((b == branch) & (s <= step))
        rows = int(np.argmin(before)) if not before.all() else len(before)
        self.truncate_to(rows, sum(key <= (branch, step) for key in snaps))


@contextlib.contextmanager
def _open(path: str | Path, mode: str) -> Iterator[h5py.File]:
    """``h5py.File`` whose failures (truncated, overwritten or missing file, missing groups)
    become a :class:`DamagedFileError` naming the file."""
    if Path(path).is_dir():
        raise DamagedFileError(f"{path}: a folder, not an HDF5 file")
    try:
        with h5py.File(path, mode) as f:
            yield f
    except DamagedFileError:
        raise
    except FileNotFoundError:
        raise DamagedFileError(f"{path}: missing") from None
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as err:
        why = " ".join(str(err).split())  # HDF5 messages span lines
        raise DamagedFileError(f"{path}: unreadable or corrupted HDF5 file ({why})") from None


def _h5(path: str | Path) -> Path:
    """A run folder's ``observables.h5``, or the file itself."""
    path = Path(path)
    return RunFolder(path).h5 if path.is_dir() else path


def _series(f: h5py.File) -> pd.DataFrame:
    import pandas as pd

    df = pd.DataFrame({c: f["series"][c][:] for c in f["series"]})
    for c in COLUMNS:
        if c not in df:
            df[c] = np.nan
    return df[list(COLUMNS)]


def _attrs(f: h5py.File) -> dict[str, Any]:
    return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}


def _snapshot(g: h5py.Group, fields: tuple[str, ...] | None) -> dict[str, Any]:
    snap = {n: g[n][:] for n in (fields if fields is not None else g) if n in g}
    snap.update({a: g.attrs[a] for a in g.attrs})
    return snap


def read_series(path: str | Path) -> pd.DataFrame:
    """The time series of a run as a DataFrame (columns as in :data:`COLUMNS`; a column that
    a file from an earlier version lacks is NaN)."""
    with _open(_h5(path), "r") as f:
        return _series(f)


def read_attrs(path: str | Path) -> dict[str, Any]:
    """Root attributes (provenance) of a run's HDF5 file."""
    with _open(_h5(path), "r") as f:
        return _attrs(f)


def iter_snapshots(path: str | Path, fields: tuple[str, ...] | None = None
                   ) -> Iterator[dict[str, Any]]:
    """Per-contact snapshots one at a time: a dict of arrays (all, or ``fields``) plus attrs."""
    with _open(_h5(path), "r") as f:
        for k in sorted(f["contacts"]):
            yield _snapshot(f["contacts"][k], fields)


def read_snapshots(path: str | Path, fields: tuple[str, ...] | None = None
                   ) -> list[dict[str, Any]]:
    """All per-contact snapshots in a list (see :func:`iter_snapshots`)."""
    return list(iter_snapshots(path, fields))


def snapshot_count(path: str | Path) -> int:
    with _open(_h5(path), "r") as f:
        return len(f["contacts"])


def read_snapshot(path: str | Path, index: int, fields: tuple[str, ...] | None = None
                  ) -> dict[str, Any]:
    """Snapshot number ``index`` (0-based, in step order): its arrays (all, or ``fields``)
    and attrs."""
    with _open(_h5(path), "r") as f:
        return _snapshot(f["contacts"][sorted(f["contacts"])[index]], fields)


@dataclass(frozen=True)
class RunData:
    """What an analysis reads of one run, read from its HDF5 file in one pass: provenance
    (``attrs``, with the stored config), the ``series`` and the contact ``snapshots`` (each
    a dict of the read fields' arrays plus its attrs, in step order)."""

    path: Path
    attrs: dict[str, Any]
    series: pd.DataFrame
    snapshots: list[dict[str, Any]]


def read_run(path: str | Path, fields: tuple[str, ...] | None = ("id1", "id2"),
             snapshots: bool = True) -> RunData:
    """A run's :class:`RunData` (the snapshots' ``fields`` only, none if not ``snapshots``)."""
    h5 = _h5(path)
    with _open(h5, "r") as f:
        snaps = ([_snapshot(f["contacts"][k], fields) for k in sorted(f["contacts"])]
                 if snapshots and "contacts" in f else [])
        return RunData(Path(path), _attrs(f), _series(f), snaps)


def read_radii(path: str | Path) -> np.ndarray | None:
    """Radii ordered by id, if the run stored positions with its snapshots."""
    with _open(_h5(path), "r") as f:
        return f["particles/radius"][:] if "particles" in f else None
