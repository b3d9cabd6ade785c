"""The writer of a run's HDF5 file (:class:`RunStore`): buffered rows and snapshots appended at
each flush, each dataset once, in a writer thread for a serial run; a journal of the rows a
flush rewrites in place (:func:`save_journal`), from which :meth:`RunStore.recover` repairs a
write a kill cut short; the upgrade of a file of the earlier layout.

The file's layout is described in :mod:`lmpflow.io.store`, which re-exports
:class:`RunStore` beside the readers.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from h5py import h5d, h5s

from lmpflow.contacts.stats import Contacts
from lmpflow.errors import DamagedFileError
from lmpflow.io.folder import fsync
from lmpflow.io.h5file import cut_short, guard, journal_path, open_h5, writing
from lmpflow.io.schema import COLUMNS, INT_COLUMNS
from lmpflow.io.snapshots import CONTACT_FIELDS, INFO, SNAPSHOT_INFO, Groups, Snapshot, snapshots_of

VERIFY_ROWS = 1 << 20
"""Rows :meth:`RunStore.verify` reads at a time."""
_CHUNK = 1024
"""Rows per chunk of a ragged column. A flush rewrites its column's last, partial chunk:
decompressed, checksummed and compressed again, and, grown, stored anew (the old space is lost
to the file). Small chunks keep both small (measured on the demo's run at 20 and 100 samples
per flush against 4096 and 16384: the fastest with gzip, and the smallest file)."""


def _filters(dtype: str) -> dict[str, Any]:
    """Fletcher-32 for every ragged column; gzip for the integer and boolean ones only (to
    0.1-0.2 of their size; gzip left the floats at 0.9-0.95 of theirs, for ~10 % of a
    flush's time, measured on the demo's run)."""
    return {"fletcher32": True, **({} if dtype == "f8" else {"compression": "gzip",
                                                             "compression_opts": 1})}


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

    def __init__(self, path: str | Path, flush_every: int = 100, background: bool = False
                 ) -> None:
        self.path = Path(path)
        self.flush_every = flush_every
        self._rows: list[dict[str, float]] = []
        self._snaps: list[Snapshot] = []
        self._writer = ThreadPoolExecutor(1, "lmpflow-hdf5") if background else None
        self._pending: Future | None = None
        self._inflight: tuple[list, list] = ([], [])    # what the thread's write holds
        self._radius: np.ndarray | None = None           # written with the first positions
        self.largest_write = 0
        """The most bytes one write added to the file (for the disk-space guard)."""

    def create(self, attrs: dict[str, Any]) -> None:
        """Start a new file with provenance attributes, empty series and no snapshots."""
        with writing(self.path, "w") as f:
            for k, v in attrs.items():
                f.attrs[k] = v if isinstance(v, (str, int, float)) else json.dumps(v)
            f.attrs["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            layout(f)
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
        """Queue one per-contact snapshot (``info``: step, time, phi, p, stage, branch), with
        positions and radii ordered by id, and the box's edge lengths (NaN if not given)."""
        missing = set(INFO) - {"box"} - set(info)
        if missing:
            raise ValueError(f"snapshot info lacks {sorted(missing)}")
        arrays = {"id1": contacts.id1, "id2": contacts.id2, "delta_n": contacts.delta,
                  "fn": contacts.fn, "ft": contacts.ft, "sliding": contacts.sliding}
        box = np.full(3, np.nan) if box is None else np.asarray(box, dtype=float)
        self._snaps.append(({**info, "box": box}, arrays, None if atoms is None else atoms[0]))
        if atoms is not None and self._radius is None:
            self._radius = np.asarray(atoms[1], dtype=float)

    def add_checkpoint(self, name: str, meta: dict[str, Any]) -> None:
        self.flush()
        with writing(self.path, "a") as f:
            f["checkpoints"].attrs[name] = json.dumps(meta)

    def set_attr(self, name: str, value: str) -> None:
        self.flush()
        with writing(self.path, "a") as f:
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

    @property
    def writing(self) -> bool:
        """True while the writer thread has a write in flight (not yet done)."""
        return self._pending is not None and not self._pending.done()

    def wait(self) -> None:
        """Wait for the writer thread's write in flight, if any (its error is raised here);
        what is buffered stays buffered (:meth:`flush` writes it)."""
        self._wait()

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

    def _write(self, rows: list[dict[str, float]], snaps: list[Snapshot]) -> None:
        if not rows and not snaps:
            return
        size0 = self.path.stat().st_size if self.path.exists() else 0
        with writing(self.path, "a") as f:
            if "snapshots" not in f:
                raise DamagedFileError(f"{self.path}: of the earlier layout (a group per "
                                       "snapshot): RunStore.upgrade() it before appending")
            save_journal(f, self.path, appended(f, bool(rows), bool(snaps)))
            if rows:
                g = f["series"]
                block = np.array([[r[c] for c in COLUMNS] for r in rows], dtype=float)
                for k, c in enumerate(COLUMNS):
                    append_block(g, c, block[:, k])
            if snaps:
                append_snapshots(f, snaps)
                if "particles" not in f and self._radius is not None:
                    f.create_dataset("particles/radius", data=self._radius, fletcher32=True)
        journal_path(self.path).unlink(missing_ok=True)  # the write is whole: no repair
        self.largest_write = max(self.largest_write, self.path.stat().st_size - size0)

    def counts(self) -> tuple[int, int]:
        """(series rows, snapshots) in the file, after a flush: what a checkpoint records."""
        self.flush()
        with open_h5(self.path, "r") as f:
            return int(f["series"]["step"].shape[0]), len(snapshots_of(f))

    def recover(self) -> bool:
        """Undo a write a kill cut short, from its journal (see :func:`save_journal`): each
        dataset back to its length before that write, the rows of its last chunk written
        anew into a fresh chunk; datasets the write created are removed. True when it did.

        Raises
        ------
        DamagedFileError
            When the file cannot be opened (HDF5's own metadata torn: not repairable).
        """
        self.flush()
        journal = journal_path(self.path)
        if not journal.exists():
            return False
        with np.load(journal, allow_pickle=False) as j:
            entries = {k: j[k] for k in j.files}
        with open_h5(self.path, "a") as f:
            for name in sorted({k.rsplit(":", 1)[0] for k in entries}):
                n, start = (int(v) for v in entries[f"{name}:len"])
                if n < 0:  # created by the cut write
                    if name in f:
                        del f[name]
                    continue
                ds = f[name]
                ds.resize((start, *ds.shape[1:]))  # the partial chunk goes whole
                parent, leaf = name.rsplit("/", 1)
                append_block(f[parent], leaf, entries[f"{name}:rows"])
        journal.unlink()
        return True

    def verify(self) -> None:
        """Read every dataset once (their Fletcher-32 checksums are checked on reading):
        a resume does not continue a file whose recorded data is damaged.

        Raises
        ------
        DamagedFileError
            Naming the file and the first unreadable dataset.
        """
        self.flush()
        with open_h5(self.path, "r") as f:
            names: list[str] = []
            f.visititems(lambda name, obj: names.append(name)
                         if isinstance(obj, h5py.Dataset) else None)
            for name in names:
                try:
                    read_through(f[name])
                except (OSError, ValueError, KeyError) as err:
                    why = " ".join(str(err).split())
                    raise DamagedFileError(f"{self.path}: dataset /{name} is corrupted "
                                           f"({why}){cut_short(self.path)}") from None

    def upgrade(self) -> bool:
        """Rewrite a file of the earlier layout (a ``/contacts/<k>`` group per snapshot) in
        this one, all else copied as it is: into a temporary file, fsynced, then renamed over
        it (a kill meanwhile leaves the old file). True when it did.

        Raises
        ------
        DamagedFileError
            When the file cannot be read.
        """
        self.flush()
        with open_h5(self.path, "r") as f:
            if "snapshots" in f:
                return False
        tmp = self.path.with_name(self.path.name + ".upgrade.tmp")
        with guard(self.path, exclusive=True):  # no reader sees it half replaced
            try:
                with open_h5(self.path, "r", locked=False) as f, \
                        h5py.File(tmp, "w", locking=False) as g:
                    for k, v in f.attrs.items():
                        g.attrs[k] = v
                    for name in f:
                        if name not in ("contacts", "series"):
                            f.copy(f[name], g, name)
                    layout(g)
                    n = f["series"]["step"].shape[0]
                    for c in COLUMNS:  # a column the file lacks: NaN as on reading (0:
                        #                 stage, branch: an earlier version's single branch)
                        append_block(g["series"], c, f["series"][c][:] if c in f["series"] else
                                np.zeros(n) if c in INT_COLUMNS else np.full(n, np.nan))
                    old = Groups(f)
                    append_snapshots(g, [old.buffered(k) for k in range(len(old))])
                fsync(tmp)
                os.replace(tmp, self.path)
            except BaseException:
                tmp.unlink(missing_ok=True)
                raise
        return True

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
        with open_h5(self.path, "a") as f:  # exclusive: a writer's call
            have, snaps = int(f["series"]["step"].shape[0]), snapshots_of(f)
            if have < rows or len(snaps) < snapshots:
                raise DamagedFileError(
                    f"{self.path}: holds {have} series rows and {len(snaps)} snapshots, fewer "
                    f"than the {rows} and {snapshots} recorded at the resume checkpoint: data "
                    "was lost (truncated or replaced file)")
            for c in f["series"]:
                f["series"][c].resize((rows,))
            snaps.truncate(snapshots)

    def truncate_through(self, branch: int, step: int) -> None:
        """Keep the rows and snapshots up to (``branch``, ``step``): resume of a run whose
        state file records no row counts. (branch, step) increases along the series even
        where ``step`` alone falls back (a branch restarts from an earlier checkpoint)."""
        self.flush()
        with open_h5(self.path, "r") as f:
            b, s = f["series"]["branch"][:], f["series"]["step"][:]
            snaps = snapshots_of(f).keys()
        before = (b < branch) | ((b == branch) & (s <= step))
        rows = int(np.argmin(before)) if not before.all() else len(before)
        self.truncate_to(rows, sum(key <= (branch, step) for key in snaps))


def read_through(d: h5py.Dataset) -> None:
    """Read all of ``d`` (its chunks' checksums are checked on reading), 2^20 rows at a time:
    a ragged column can hold 10^7 of them."""
    if d.ndim == 0 or d.shape[0] == 0:
        d[()]
        return
    for i in range(0, d.shape[0], VERIFY_ROWS):
        d[i:i + VERIFY_ROWS]


def layout(f: h5py.File) -> None:
    """The empty, extendable datasets of ``/series`` and ``/snapshots``."""
    g = f.create_group("series")
    for c in COLUMNS:
        g.create_dataset(c, shape=(0,), maxshape=(None,), chunks=(4096,),
                         dtype="i8" if c in INT_COLUMNS else "f8", fletcher32=True)
    s = f.create_group("snapshots")
    for name, dtype in SNAPSHOT_INFO.items():
        tail = (3,) if name == "box" else ()
        s.create_dataset(name, shape=(0, *tail), maxshape=(None, *tail), dtype=dtype,
                         chunks=(1024, *tail), fletcher32=True)
    for name, dtype in CONTACT_FIELDS.items():
        s.create_dataset(f"contacts/{name}", shape=(0,), maxshape=(None,), dtype=dtype,
                         chunks=(_CHUNK,), **_filters(dtype))
    s.create_dataset("atoms/x", shape=(0, 3), maxshape=(None, 3), dtype="f8",
                     chunks=(_CHUNK, 3), **_filters("f8"))



def appended(f: h5py.File, rows: bool, snaps: bool) -> list[str]:
    """The datasets a write of series ``rows`` and of snapshots ``snaps`` appends to."""
    names = [f"series/{c}" for c in COLUMNS if rows and f"series/{c}" in f]
    if snaps:
        names += [f"snapshots/contacts/{c}" for c in CONTACT_FIELDS]
        names += ["snapshots/atoms/x", "snapshots/natoms", "snapshots/count",
                  *(f"snapshots/{c}" for c in INFO), "particles/radius"]
    return names


def save_journal(f: h5py.File, path: Path, names: list[str]) -> None:
    r"""Before a write: save, for each dataset it appends to, its length and the rows of its
    last, partial chunk, which the write rewrites in place (a kill during it can leave that
    chunk failing its checksum, rows of earlier writes included); a dataset it creates is
    recorded with length -1. Written to a temporary name and renamed (a kill meanwhile
    leaves the old journal or none); removed once the write is whole. Not fsynced: it guards
    against a killed process, whose writes the kernel still completes, not a power cut.

    .. math:: s = n - (n \bmod c), \qquad \text{rows} = d[s:n]

    for a dataset of n rows in chunks of c.
    """
    entries: dict[str, np.ndarray] = {}
    for name in names:
        if name not in f:
            entries[f"{name}:len"] = np.array([-1, -1])
            continue
        if name == "particles/radius":  # written once, when it is created
            continue
        ds = f[name]
        n = ds.shape[0]
        start = n - n % ds.chunks[0] if ds.chunks else 0
        entries[f"{name}:len"] = np.array([n, start])
        entries[f"{name}:rows"] = ds[start:n]
    tmp = path.with_name(path.name + ".journal.tmp.npz")
    np.savez(tmp, **entries)  # type: ignore[arg-type]
    os.replace(tmp, journal_path(path))


def append_block(g: h5py.Group, name: str, block: np.ndarray) -> None:
    """Append ``block`` to the extendable dataset ``g[name]`` along its first axis, in one
    write of h5py's low-level API (its high-level indexing costs ~0.4 ms a call)."""
    if not len(block):
        return
    ds = h5d.open(g.id, name.encode())
    n = ds.shape[0]
    block = np.ascontiguousarray(block, dtype=ds.dtype)
    ds.set_extent((n + len(block), *block.shape[1:]))
    space = ds.get_space()
    space.select_hyperslab((n,) + (0,) * (block.ndim - 1), block.shape)
    ds.write(h5s.create_simple(block.shape), space, block)


def append_snapshots(f: h5py.File, snaps: list[Snapshot]) -> None:
    """Append buffered snapshots to ``/snapshots``, each dataset once; ``count`` last."""
    if not snaps:
        return
    g = f["snapshots"]
    for name in CONTACT_FIELDS:
        append_block(g["contacts"], name, np.concatenate([a[name] for _, a, _ in snaps]))
    xs = [x for _, _, x in snaps if x is not None]
    if xs:
        append_block(g["atoms"], "x", np.concatenate(xs))
    append_block(g, "natoms", np.array([0 if x is None else len(x) for _, _, x in snaps]))
    for name in INFO:
        append_block(g, name, np.array([info[name] for info, _, _ in snaps]))
    append_block(g, "count", np.array([len(a["id1"]) for _, a, _ in snaps]))
