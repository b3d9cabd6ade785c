"""One HDF5 file per run (``observables.h5``): series, per-contact snapshots, provenance.

Layout::

    /                attrs: config (JSON), deck (text), lmpflow_version, lammps_version,
                     lammps_packages (JSON), mpi_ranks, seed, stage_names (JSON), created
    /series/<col>    1-D datasets, one per column of :data:`lmpflow.io.schema.COLUMNS`
    /snapshots/      the per-contact snapshots as contiguous ragged arrays (as in the CF
                     conventions): one row per snapshot in
        count, natoms      its number of contacts, and of positions (N, or 0 without them)
        step, time, phi, p, stage, branch, box (k x 3 edge lengths)
        contacts/<f>       id1, id2, delta_n, fn, ft, sliding: all snapshots' contacts one
                           after the other, snapshot k's at rows o_k ... o_k + count_k - 1,
                           o_k = count_0 + ... + count_(k-1)
        atoms/x            positions ordered by id (natoms rows per snapshot, likewise)
    /particles/radius  radii ordered by id (written with the first snapshot)
    /checkpoints     attrs: checkpoint name -> JSON of its metadata

A flush appends to each dataset once, however many snapshots it holds (HDF5 makes an object in
~0.2 ms, so that the earlier layout, a group of 7 datasets per snapshot, cost a serial run's
core ~2 % at the demo's cadence). Files of that layout (``/contacts/<k>`` groups) are read as
before, and :meth:`RunStore.upgrade` rewrites one before a resume appends to it.

The file is opened, appended to and closed at each flush, so a killed run leaves a readable
file holding everything up to the last flush. A flush rewrites each column's last, partial
chunk in place, so a kill inside it could damage rows of earlier flushes too: before it
writes, it saves those rows in a journal (``observables.h5.journal.npz``, removed when the
write is whole), from which :meth:`RunStore.recover` (called by a resume) repairs the file.

Readers and the writer coexist. The writer opens the file without HDF5's file lock, so that
no reader, lmpflow's or anyone's (a notebook's ``h5py.File(path, "r")`` held open), can make
a write fail; instead, every write holds an exclusive ``flock`` on the sidecar
``observables.h5.lock`` and every read through this module a shared one, for the duration of
one call: lmpflow's readers see the file as of the last whole flush, never a write half done,
and a waiting write goes before the reads that come after it (a turnstile), so that readers
polling back to back delay a write by one read at most. A reader that bypasses this module
sees the file as it is on disk: between flushes it is whole (open it with ``locking=False``
and reopen it to see new rows); during a flush it may read a block half written.

A serial run writes its full buffers in a writer thread while LAMMPS runs (``background``);
every call that reads the file, records a checkpoint or ends the run first waits for that
write. Datasets carry Fletcher-32 checksums: bytes overwritten inside the file are an error
on reading (:class:`DamagedFileError`), not data.

The readers check what they return, so that no command turns a damaged file into output: the
``config`` attribute a JSON object (:func:`read_attrs`, :func:`read_run`) and a valid scene
through the model that wrote it (:func:`scene_of`, :attr:`RunData.scene`, :func:`check_run`),
``/series`` against :mod:`lmpflow.io.schema` (each column of its type, all of one length, none
of the first ones missing: :func:`read_series`, :func:`read_run`). Each failure is a
:class:`DamagedFileError` of one line naming the file and what is wrong.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np
from h5py import h5d, h5s

from lmpflow.contacts.stats import Contacts
from lmpflow.errors import DamagedFileError
from lmpflow.io.folder import RunFolder, fsync
from lmpflow.io.schema import COLUMNS, FIRST_COLUMNS, INT_COLUMNS, column_dtype
from lmpflow.model.config import Scene, from_stored

if TYPE_CHECKING:  # pandas is imported where a series is read (a run's start does without)
    import pandas as pd

#: /snapshots datasets, one row per snapshot, and their types ((k, 3) for ``box``)
SNAPSHOT_INFO = {"count": "i8", "natoms": "i8", "step": "i8", "time": "f8", "phi": "f8",
                 "p": "f8", "stage": "i8", "branch": "i8", "box": "f8"}
#: /snapshots/contacts datasets, one row per contact (the :class:`Contacts` fields stored)
CONTACT_FIELDS = {"id1": "i8", "id2": "i8", "delta_n": "f8", "fn": "f8", "ft": "f8",
                  "sliding": "?"}
INFO = tuple(n for n in SNAPSHOT_INFO if n not in ("count", "natoms"))
"""A snapshot's info: what :meth:`RunStore.add_snapshot` takes (``box`` optional)."""
_VERIFY_ROWS = 1 << 20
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


Snapshot = tuple[dict[str, Any], dict[str, np.ndarray], "np.ndarray | None"]
"""A buffered snapshot: its info (step, time, phi, p, stage, branch, box), its contacts' arrays
(:data:`CONTACT_FIELDS`) and its positions ordered by id (or None)."""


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
        with _writing(self.path, "w") as f:
            for k, v in attrs.items():
                f.attrs[k] = v if isinstance(v, (str, int, float)) else json.dumps(v)
            f.attrs["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            _layout(f)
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
        with _writing(self.path, "a") as f:
            f["checkpoints"].attrs[name] = json.dumps(meta)

    def set_attr(self, name: str, value: str) -> None:
        self.flush()
        with _writing(self.path, "a") as f:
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

    def _write(self, rows: list[dict[str, float]], snaps: list[Snapshot]) -> None:
        if not rows and not snaps:
            return
        size0 = self.path.stat().st_size if self.path.exists() else 0
        with _writing(self.path, "a") as f:
            if "snapshots" not in f:
                raise DamagedFileError(f"{self.path}: of the earlier layout (a group per "
                                       "snapshot): RunStore.upgrade() it before appending")
            _save_journal(f, self.path, _appended(f, bool(rows), bool(snaps)))
            if rows:
                g = f["series"]
                block = np.array([[r[c] for c in COLUMNS] for r in rows], dtype=float)
                for k, c in enumerate(COLUMNS):
                    _append(g, c, block[:, k])
            if snaps:
                _append_snapshots(f, snaps)
                if "particles" not in f and self._radius is not None:
                    f.create_dataset("particles/radius", data=self._radius, fletcher32=True)
        journal_path(self.path).unlink(missing_ok=True)  # the write is whole: no repair
        self.largest_write = max(self.largest_write, self.path.stat().st_size - size0)

    def counts(self) -> tuple[int, int]:
        """(series rows, snapshots) in the file, after a flush: what a checkpoint records."""
        self.flush()
        with _open(self.path, "r") as f:
            return int(f["series"]["step"].shape[0]), len(_snapshots(f))

    def recover(self) -> bool:
        """Undo a write a kill cut short, from its journal (see :func:`_save_journal`): each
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
        with _open(self.path, "a") as f:
            for name in sorted({k.rsplit(":", 1)[0] for k in entries}):
                n, start = (int(v) for v in entries[f"{name}:len"])
                if n < 0:  # created by the cut write
                    if name in f:
                        del f[name]
                    continue
                ds = f[name]
                ds.resize((start, *ds.shape[1:]))  # the partial chunk goes whole
                parent, leaf = name.rsplit("/", 1)
                _append(f[parent], leaf, entries[f"{name}:rows"])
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
        with _open(self.path, "r") as f:
            names: list[str] = []
            f.visititems(lambda name, obj: names.append(name)
                         if isinstance(obj, h5py.Dataset) else None)
            for name in names:
                try:
                    _read_through(f[name])
                except (OSError, ValueError, KeyError) as err:
                    why = " ".join(str(err).split())
                    raise DamagedFileError(f"{self.path}: dataset /{name} is corrupted "
                                           f"({why}){_cut_short(self.path)}") from None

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
        with _open(self.path, "r") as f:
            if "snapshots" in f:
                return False
        tmp = self.path.with_name(self.path.name + ".upgrade.tmp")
        with guard(self.path, exclusive=True):  # no reader sees it half replaced
            try:
                with _open(self.path, "r", locked=False) as f, \
                        h5py.File(tmp, "w", locking=False) as g:
                    for k, v in f.attrs.items():
                        g.attrs[k] = v
                    for name in f:
                        if name not in ("contacts", "series"):
                            f.copy(f[name], g, name)
                    _layout(g)
                    n = f["series"]["step"].shape[0]
                    for c in COLUMNS:  # a column the file lacks: NaN as on reading (0:
                        #                 stage, branch: an earlier version's single branch)
                        _append(g["series"], c, f["series"][c][:] if c in f["series"] else
                                np.zeros(n) if c in INT_COLUMNS else np.full(n, np.nan))
                    old = _Groups(f)
                    _append_snapshots(g, [old.buffered(k) for k in range(len(old))])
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
        with _open(self.path, "a") as f:  # exclusive: a writer's call
            have, snaps = int(f["series"]["step"].shape[0]), _snapshots(f)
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
        with _open(self.path, "r") as f:
            b, s = f["series"]["branch"][:], f["series"]["step"][:]
            snaps = _snapshots(f).keys()
        before = (b < branch) | ((b == branch) & (s <= step))
        rows = int(np.argmin(before)) if not before.all() else len(before)
        self.truncate_to(rows, sum(key <= (branch, step) for key in snaps))


def _read_through(d: h5py.Dataset) -> None:
    """Read all of ``d`` (its chunks' checksums are checked on reading), 2^20 rows at a time:
    a ragged column can hold 10^7 of them."""
    if d.ndim == 0 or d.shape[0] == 0:
        d[()]
        return
    for i in range(0, d.shape[0], _VERIFY_ROWS):
        d[i:i + _VERIFY_ROWS]


def _layout(f: h5py.File) -> None:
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


def _cut_short(path: str | Path) -> str:
    """The hint for a damaged file whose last write was cut short (its journal is there)."""
    return ("; its last write was cut short: `lmpflow run --resume` repairs it from "
            f"{journal_path(path).name}" if journal_path(path).exists() else "")


def journal_path(path: str | Path) -> Path:
    """The journal of ``path``'s write in progress (``observables.h5.journal.npz``)."""
    path = Path(path)
    return path.with_name(path.name + ".journal.npz")


def _appended(f: h5py.File, rows: bool, snaps: bool) -> list[str]:
    """The datasets a write of series ``rows`` and of snapshots ``snaps`` appends to."""
    names = [f"series/{c}" for c in COLUMNS if rows and f"series/{c}" in f]
    if snaps:
        names += [f"snapshots/contacts/{c}" for c in CONTACT_FIELDS]
        names += ["snapshots/atoms/x", "snapshots/natoms", "snapshots/count",
                  *(f"snapshots/{c}" for c in INFO), "particles/radius"]
    return names


def _save_journal(f: h5py.File, path: Path, names: list[str]) -> None:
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


def _append(g: h5py.Group, name: str, block: np.ndarray) -> None:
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


def _append_snapshots(f: h5py.File, snaps: list[Snapshot]) -> None:
    """Append buffered snapshots to ``/snapshots``, each dataset once; ``count`` last."""
    if not snaps:
        return
    g = f["snapshots"]
    for name in CONTACT_FIELDS:
        _append(g["contacts"], name, np.concatenate([a[name] for _, a, _ in snaps]))
    xs = [x for _, _, x in snaps if x is not None]
    if xs:
        _append(g["atoms"], "x", np.concatenate(xs))
    _append(g, "natoms", np.array([0 if x is None else len(x) for _, _, x in snaps]))
    for name in INFO:
        _append(g, name, np.array([info[name] for info, _, _ in snaps]))
    _append(g, "count", np.array([len(a["id1"]) for _, a, _ in snaps]))


class _Ragged:
    """The snapshots of a file of this layout (``/snapshots``). ``count`` is appended last,
    so that rows of a write cut short lie beyond the offsets (a resume truncates them)."""

    def __init__(self, f: h5py.File) -> None:
        self.g = f["snapshots"]
        self.count = self.g["count"][:]
        self.info = {n: self.g[n][:len(self.count)] for n in SNAPSHOT_INFO if n != "count"}
        self.o = np.concatenate([[0], np.cumsum(self.count)])
        self.oa = np.concatenate([[0], np.cumsum(self.info["natoms"])])
        short = [f"/snapshots/{n}" for n, v in self.info.items() if len(v) < len(self.count)]
        short += [f"/snapshots/contacts/{n}" for n in CONTACT_FIELDS
                  if self.g["contacts"][n].shape[0] < self.o[-1]]
        short += ["/snapshots/atoms/x"] if self.g["atoms/x"].shape[0] < self.oa[-1] else []
        if short:
            raise KeyError(f"{', '.join(short)}: fewer rows than /snapshots/count says")

    def __len__(self) -> int:
        return len(self.count)

    def keys(self) -> list[tuple[int, int]]:
        """(branch, step) of each snapshot."""
        return list(zip(self.info["branch"].tolist(), self.info["step"].tolist()))

    def _info(self, k: int) -> dict[str, Any]:
        return {n: v[k] for n, v in self.info.items() if n != "natoms"}

    def read(self, k: int, fields: tuple[str, ...] | None) -> dict[str, Any]:
        want = (*CONTACT_FIELDS, "x") if fields is None else fields
        snap: dict[str, Any] = {n: self.g["contacts"][n][self.o[k]:self.o[k + 1]]
                                for n in want if n in CONTACT_FIELDS}
        if "x" in want and self.info["natoms"][k]:
            snap["x"] = self.g["atoms/x"][self.oa[k]:self.oa[k + 1]]
        return {**snap, **self._info(k)}

    def read_all(self, fields: tuple[str, ...] | None) -> list[dict[str, Any]]:
        """Every snapshot, each column read once."""
        want = (*CONTACT_FIELDS, "x") if fields is None else fields
        cols = {n: np.split(self.g["contacts"][n][:self.o[-1]], self.o[1:-1])
                for n in want if n in CONTACT_FIELDS}
        if "x" in want:
            cols["x"] = np.split(self.g["atoms/x"][:self.oa[-1]], self.oa[1:-1])
        return [{**{n: c[k] for n, c in cols.items()
                    if n != "x" or self.info["natoms"][k]}, **self._info(k)}
                for k in range(len(self))]

    def truncate(self, keep: int) -> None:
        for name in SNAPSHOT_INFO:
            self.g[name].resize(keep, axis=0)
        for name in CONTACT_FIELDS:
            self.g["contacts"][name].resize((self.o[keep],))
        self.g["atoms/x"].resize(self.oa[keep], axis=0)


class _Groups:
    """The snapshots of a file of the earlier layout: a group ``/contacts/<k>`` each, its
    arrays as datasets and its info as attributes."""

    def __init__(self, f: h5py.File) -> None:
        self.g = f["contacts"]
        self.names = sorted(self.g)

    def __len__(self) -> int:
        return len(self.names)

    def keys(self) -> list[tuple[int, int]]:
        return [(int(self.g[k].attrs.get("branch", 0)), int(self.g[k].attrs["step"]))
                for k in self.names]

    def read(self, k: int, fields: tuple[str, ...] | None) -> dict[str, Any]:
        g = self.g[self.names[k]]
        snap = {n: g[n][:] for n in (fields if fields is not None else g) if n in g}
        snap.update({a: g.attrs[a] for a in g.attrs})
        return snap

    def buffered(self, k: int) -> Snapshot:
        """Snapshot ``k`` as :meth:`RunStore.add_snapshot` buffers it (for the upgrade)."""
        snap = self.read(k, None)
        info = {n: snap.get(n, 0 if n in ("stage", "branch") else np.nan) for n in INFO}
        info["box"] = snap.get("box", np.full(3, np.nan))
        return info, {n: snap[n] for n in CONTACT_FIELDS}, snap.get("x")

    def read_all(self, fields: tuple[str, ...] | None) -> list[dict[str, Any]]:
        return [self.read(k, fields) for k in range(len(self))]

    def truncate(self, keep: int) -> None:
        for k in self.names[keep:]:
            del self.g[k]


def _snapshots(f: h5py.File) -> _Ragged | _Groups:
    """The snapshots of ``f``, whichever layout wrote it."""
    return _Ragged(f) if "snapshots" in f else _Groups(f)


def lock_path(path: str | Path) -> Path:
    """The sidecar of ``path`` that orders its reads and writes (``observables.h5.lock``)."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


UNSUPPORTED = (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL)
"""flock's errors on a file system without it (NFS without lockd, Lustre without -o flock):
there reads and writes go unordered, as before this lock existed, rather than failing."""


def _lock(fd: int, how: int) -> bool:
    """``flock(fd, how)``; False where the file system has no flock."""
    try:
        fcntl.flock(fd, how)
        return True
    except OSError as err:
        if err.errno in UNSUPPORTED:
            return False
        raise


@contextlib.contextmanager
def guard(path: str | Path, exclusive: bool) -> Iterator[None]:
    """Hold ``flock`` on :func:`lock_path` (exclusive: a write; shared: a read) for the body:
    a reader of its own holds ``guard(h5, exclusive=False)`` around ``h5py.File(h5, "r",
    locking=False)`` to see the file as of a whole flush, as lmpflow's readers do.

    ``flock`` locks belong to an open file description, so that two threads of one process
    exclude each other as two processes do (HDF5 refuses, within one process, to open a file
    for writing that is open for reading). A turnstile keeps readers from starving the
    writer: a writer holds the gate (``observables.h5.gate``) while it waits for the lock,
    and a reader passes the gate before it takes the lock, so a reader that comes while a
    writer waits queues behind it. A reader finds no sidecar where no writer of this version
    ever wrote (or a read-only copy): it reads without one, as nothing writes there.
    """
    lock, gate = lock_path(path), gate_path(path)
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644) if exclusive else \
            os.open(lock, os.O_RDONLY)
    except OSError:
        if exclusive:
            raise
        yield
        return
    try:
        try:
            gd = os.open(gate, os.O_RDWR | os.O_CREAT, 0o644) if exclusive else \
                os.open(gate, os.O_RDONLY)
        except OSError:
            gd = -1
        try:
            if gd >= 0:
                _lock(gd, fcntl.LOCK_EX)  # the writer: while it waits; a reader: passing
                if not exclusive:
                    os.close(gd)
                    gd = -1
            _lock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        finally:
            if gd >= 0:
                os.close(gd)  # the writer holds the lock now: the gate opens
        yield
    finally:
        os.close(fd)  # releases the lock


def gate_path(path: str | Path) -> Path:
    """The turnstile of ``path``'s lock (``observables.h5.gate``): see :func:`guard`."""
    path = Path(path)
    return path.with_name(path.name + ".gate")


@contextlib.contextmanager
def _writing(path: str | Path, mode: str) -> Iterator[h5py.File]:
    """The file opened for writing under the exclusive lock, without HDF5's own file lock
    (which a reader holding the file open would make fail)."""
    with guard(path, exclusive=True), h5py.File(path, mode, locking=False) as f:
        yield f


@contextlib.contextmanager
def _open(path: str | Path, mode: str, locked: bool = True) -> Iterator[h5py.File]:
    """``h5py.File`` whose failures (truncated, overwritten or missing file, missing groups)
    become a :class:`DamagedFileError` naming the file; under the sidecar lock (shared to
    read, exclusive for ``mode="a"``) unless ``locked`` is False (the caller holds it)."""
    if Path(path).is_dir():
        raise DamagedFileError(f"{path}: a folder, not an HDF5 file")
    held = guard(path, exclusive=mode != "r") if locked else contextlib.nullcontext()
    try:
        with held, h5py.File(path, mode, locking=False) as f:
            yield f
    except DamagedFileError:
        raise
    except FileNotFoundError:
        raise DamagedFileError(f"{path}: missing") from None
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as err:
        why = " ".join(str(err).split())  # HDF5 messages span lines
        raise DamagedFileError(f"{path}: unreadable or corrupted HDF5 file ({why})"
                               f"{_cut_short(path)}") from None


def _h5(path: str | Path) -> Path:
    """A run folder's ``observables.h5``, or the file itself."""
    path = Path(path)
    return RunFolder(path).h5 if path.is_dir() else path


_KINDS = {"i8": "iu", "f8": "f"}
"""The numpy kinds a stored column of each type may have (any width or sign of integer)."""


def _kind(d: h5py.Dataset) -> str:
    """What a dataset holds, in words (for a message)."""
    if h5py.check_string_dtype(d.dtype) is not None or d.dtype.kind in "SUO":
        return "strings"
    return f"{d.dtype} values" if d.dtype.kind in "iufb" else f"values of type {d.dtype}"


def _series_columns(f: h5py.File, path: str | Path) -> dict[str, h5py.Dataset]:
    """The ``/series`` datasets of :data:`COLUMNS` that ``f`` holds, checked against the
    schema: one-dimensional, of the stored type (integers or floats), all of one length, and
    every column of :data:`FIRST_COLUMNS` present.

    Raises
    ------
    DamagedFileError
        Naming the file, the column and what is wrong with it.
    """
    g = f.get("series")
    if not isinstance(g, h5py.Group):
        raise DamagedFileError(f"{path}: no /series group (not a run's file, or damaged)")
    missing = [c for c in FIRST_COLUMNS if c not in g]
    if missing:
        raise DamagedFileError(f"{path}: /series/{missing[0]} is missing"
                               + (f" (and {len(missing) - 1} more columns)" if
                                  len(missing) > 1 else "") + ": a damaged file")
    cols: dict[str, h5py.Dataset] = {}
    for c in COLUMNS:
        if c not in g:
            continue
        d = g[c]
        want = column_dtype(c)
        if not isinstance(d, h5py.Dataset) or d.ndim != 1:
            raise DamagedFileError(f"{path}: /series/{c} is not a one-dimensional dataset")
        if d.dtype.kind not in _KINDS[want]:
            raise DamagedFileError(f"{path}: /series/{c} holds {_kind(d)}; allowed: "
                                   + ("integers" if want == "i8" else "floats")
                                   + " (a damaged file)")
        cols[c] = d
    lengths = {c: d.shape[0] for c, d in cols.items()}
    n = max(set(lengths.values()), key=list(lengths.values()).count)  # the most common
    odd = [c for c, k in lengths.items() if k != n]
    if odd:
        shown = ", ".join(f"/series/{c} has {lengths[c]}" for c in odd[:3])
        more = f" (and {len(odd) - 3} more)" if len(odd) > 3 else ""
        raise DamagedFileError(f"{path}: series columns of unequal length: {shown}{more} rows, "
                               f"the others {n} (a damaged file, or a write cut short: "
                               "`lmpflow run --resume` truncates a killed run's file to its "
                               "checkpoint)")
    return cols


def _series(f: h5py.File, path: str | Path) -> pd.DataFrame:
    """``/series`` as a DataFrame of :data:`COLUMNS`, validated (:func:`_series_columns`); a
    later column that a file of an earlier version lacks is NaN."""
    import pandas as pd

    cols = _series_columns(f, path)
    n = len(cols["step"])
    df = pd.DataFrame({c: cols[c][:] if c in cols else np.full(n, np.nan) for c in COLUMNS})
    return df


def _attrs(f: h5py.File, path: str | Path) -> dict[str, Any]:
    """Root attributes, text decoded; the ``config`` attribute checked to hold a JSON object
    (the scene itself is validated by :func:`scene_of`).

    Raises
    ------
    DamagedFileError
        When ``config`` is missing, not text, not JSON or not a JSON object.
    """
    attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    cfg = attrs.get("config")
    if cfg is None:
        raise DamagedFileError(f"{path}: no config attribute (every lmpflow run stores its "
                               "scene there): not a run's file, or damaged")
    if not isinstance(cfg, str):
        raise DamagedFileError(f"{path}: the config attribute is not text (a "
                               f"{type(cfg).__name__}): a damaged file")
    try:
        raw = json.loads(cfg)
    except ValueError as err:
        raise DamagedFileError(f"{path}: the config attribute is not JSON ({err}): a damaged "
                               "file") from None
    if not isinstance(raw, dict):
        raise DamagedFileError(f"{path}: the config attribute is a JSON {type(raw).__name__}, "
                               "not a scene (a JSON object): a damaged file")
    return attrs


def scene_of(attrs: dict[str, Any], where: str | Path) -> Scene:
    """The scene stored in a run's HDF5 attributes (``config``, as :func:`read_attrs` returns
    them) through the model that wrote it (:func:`lmpflow.model.config.from_stored`).

    Raises
    ------
    DamagedFileError
        On one line naming ``where`` (the file) and what is wrong with the config.
    """
    if not isinstance(attrs.get("config"), str):
        raise DamagedFileError(f"{where}: no config attribute (every lmpflow run stores its "
                               "scene there)")
    try:
        return from_stored(json.loads(attrs["config"]), f"{where}: the config attribute")
    except ValueError as err:  # DamagedFileError, or JSON that _attrs did not see
        lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
        raise DamagedFileError(" ".join(lines[:1]) + " " + "; ".join(lines[1:])
                               if len(lines) > 1 else str(err)) from None


def read_series(path: str | Path) -> pd.DataFrame:
    """The time series of a run as a DataFrame (columns as in :data:`COLUMNS`; a column that
    a file from an earlier version lacks is NaN).

    Raises
    ------
    DamagedFileError
        When the file is unreadable, or its series is not what lmpflow writes (a column
        missing, of strings, or shorter than the others: :func:`_series_columns`).
    """
    h5 = _h5(path)
    with _open(h5, "r") as f:
        return _series(f, h5)


def read_attrs(path: str | Path) -> dict[str, Any]:
    """Root attributes (provenance) of a run's HDF5 file; DamagedFileError when its
    ``config`` attribute is missing or not a JSON object (see :func:`_attrs`)."""
    h5 = _h5(path)
    with _open(h5, "r") as f:
        return _attrs(f, h5)


def read_scene(path: str | Path) -> Scene:
    """The scene a run stored in its HDF5 file, validated (:func:`scene_of`)."""
    return scene_of(read_attrs(path), _h5(path))


def check_run(path: str | Path) -> Scene:
    """Validate a run's HDF5 file as every read-side command needs it (the attributes, the
    stored scene and the series: :func:`read_run`'s checks) without keeping what it read;
    its scene.

    Raises
    ------
    DamagedFileError
        Naming the file and what is wrong.
    """
    return read_run(path, snapshots=False).scene


def iter_snapshots(path: str | Path, fields: tuple[str, ...] | None = None
                   ) -> Iterator[dict[str, Any]]:
    """Per-contact snapshots one at a time: a dict of arrays (all, or ``fields``) plus attrs."""
    h5 = _h5(path)
    with _open(h5, "r") as f:
        n = len(_snapshots(f))
    for k in range(n):  # the file is open (and locked) only while one snapshot is read
        with _open(h5, "r") as f:
            snap = _snapshots(f).read(k, fields)
        yield snap


def read_snapshots(path: str | Path, fields: tuple[str, ...] | None = None
                   ) -> list[dict[str, Any]]:
    """All per-contact snapshots in a list (see :func:`iter_snapshots`)."""
    with _open(_h5(path), "r") as f:
        return _snapshots(f).read_all(fields)


def snapshot_count(path: str | Path) -> int:
    with _open(_h5(path), "r") as f:
        return len(_snapshots(f))


def read_snapshot(path: str | Path, index: int, fields: tuple[str, ...] | None = None
                  ) -> dict[str, Any]:
    """Snapshot number ``index`` (0-based, in step order): its arrays (all, or ``fields``)
    and attrs."""
    with _open(_h5(path), "r") as f:
        snaps = _snapshots(f)
        if not -len(snaps) <= index < len(snaps):
            raise IndexError(f"{path}: snapshot {index} of {len(snaps)}")
        return snaps.read(index % len(snaps), fields)


@dataclass(frozen=True)
class RunData:
    """What an analysis reads of one run, read from its HDF5 file in one pass: provenance
    (``attrs``, with the stored config), the ``series`` and the contact ``snapshots`` (each
    a dict of the read fields' arrays plus its attrs, in step order)."""

    path: Path
    attrs: dict[str, Any]
    series: pd.DataFrame
    snapshots: list[dict[str, Any]]

    @cached_property
    def scene(self) -> Scene:
        """The stored scene, validated once (:func:`scene_of`; DamagedFileError naming the
        file when it is not a valid scene)."""
        return scene_of(self.attrs, _h5(self.path))


def read_run(path: str | Path, fields: tuple[str, ...] | None = ("id1", "id2"),
             snapshots: bool = True) -> RunData:
    """A run's :class:`RunData` (the snapshots' ``fields`` only, none if not ``snapshots``),
    its attributes and series validated as :func:`read_attrs` and :func:`read_series` do
    them (and its scene on first use of :attr:`RunData.scene`)."""
    h5 = _h5(path)
    with _open(h5, "r") as f:
        attrs, series = _attrs(f, h5), _series(f, h5)
        snaps = _snapshots(f).read_all(fields) if snapshots else []
        return RunData(Path(path), attrs, series, snaps)


def read_radii(path: str | Path) -> np.ndarray | None:
    """Radii ordered by id, if the run stored positions with its snapshots."""
    with _open(_h5(path), "r") as f:
        return f["particles/radius"][:] if "particles" in f else None
