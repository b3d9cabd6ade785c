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

import json
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from lmpflow.errors import DamagedFileError
from lmpflow.io.h5file import gate_path, guard, h5_of, journal_path, lock_path, open_h5
from lmpflow.io.h5writer import RunStore
from lmpflow.io.schema import COLUMNS, FIRST_COLUMNS, column_dtype
from lmpflow.io.snapshots import CONTACT_FIELDS, INFO, SNAPSHOT_INFO, snapshots_of
from lmpflow.model.config import Scene, from_stored

if TYPE_CHECKING:  # pandas is imported where a series is read (a run's start does without)
    import pandas as pd

__all__ = [
    "COLUMNS", "CONTACT_FIELDS", "INFO", "SNAPSHOT_INFO", "RunData", "RunStore", "check_run",
    "gate_path", "guard", "iter_snapshots", "journal_path", "lock_path", "read_attrs",
    "read_radii", "read_run", "read_scene", "read_series", "read_snapshot", "read_snapshots",
    "scene_of", "snapshot_count",
]

# The readers below open files with open_h5, looked up in this module at each call (a test
# counts the opens by replacing store.open_h5).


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
    h5 = h5_of(path)
    with open_h5(h5, "r") as f:
        return _series(f, h5)


def read_attrs(path: str | Path) -> dict[str, Any]:
    """Root attributes (provenance) of a run's HDF5 file; DamagedFileError when its
    ``config`` attribute is missing or not a JSON object (see :func:`_attrs`)."""
    h5 = h5_of(path)
    with open_h5(h5, "r") as f:
        return _attrs(f, h5)


def read_scene(path: str | Path) -> Scene:
    """The scene a run stored in its HDF5 file, validated (:func:`scene_of`)."""
    return scene_of(read_attrs(path), h5_of(path))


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
    h5 = h5_of(path)
    with open_h5(h5, "r") as f:
        n = len(snapshots_of(f))
    for k in range(n):  # the file is open (and locked) only while one snapshot is read
        with open_h5(h5, "r") as f:
            snap = snapshots_of(f).read(k, fields)
        yield snap


def read_snapshots(path: str | Path, fields: tuple[str, ...] | None = None
                   ) -> list[dict[str, Any]]:
    """All per-contact snapshots in a list (see :func:`iter_snapshots`)."""
    with open_h5(h5_of(path), "r") as f:
        return snapshots_of(f).read_all(fields)


def snapshot_count(path: str | Path) -> int:
    with open_h5(h5_of(path), "r") as f:
        return len(snapshots_of(f))


def read_snapshot(path: str | Path, index: int, fields: tuple[str, ...] | None = None
                  ) -> dict[str, Any]:
    """Snapshot number ``index`` (0-based, in step order): its arrays (all, or ``fields``)
    and attrs."""
    with open_h5(h5_of(path), "r") as f:
        snaps = snapshots_of(f)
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
        return scene_of(self.attrs, h5_of(self.path))


def read_run(path: str | Path, fields: tuple[str, ...] | None = ("id1", "id2"),
             snapshots: bool = True) -> RunData:
    """A run's :class:`RunData` (the snapshots' ``fields`` only, none if not ``snapshots``),
    its attributes and series validated as :func:`read_attrs` and :func:`read_series` do
    them (and its scene on first use of :attr:`RunData.scene`)."""
    h5 = h5_of(path)
    with open_h5(h5, "r") as f:
        attrs, series = _attrs(f, h5), _series(f, h5)
        snaps = snapshots_of(f).read_all(fields) if snapshots else []
        return RunData(Path(path), attrs, series, snaps)


def read_radii(path: str | Path) -> np.ndarray | None:
    """Radii ordered by id, if the run stored positions with its snapshots."""
    with open_h5(h5_of(path), "r") as f:
        return f["particles/radius"][:] if "particles" in f else None
