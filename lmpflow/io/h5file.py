"""Opening a run's HDF5 file (``observables.h5``) as lmpflow's readers and its writer do:
under a ``flock`` on its sidecar ``observables.h5.lock`` (shared to read, exclusive to write),
with a turnstile (``observables.h5.gate``) so that readers never starve the writer, without
HDF5's own file lock; an unreadable file becomes a :class:`DamagedFileError` of one line.

The why of the locking is in :mod:`lmpflow.io.store`'s docstring and :func:`guard`'s.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

import h5py

from lmpflow.errors import DamagedFileError
from lmpflow.io.folder import RunFolder


def lock_path(path: str | Path) -> Path:
    """The sidecar of ``path`` that orders its reads and writes (``observables.h5.lock``)."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


UNSUPPORTED = (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL)
"""flock's errors on a file system without it (NFS without lockd, Lustre without -o flock):
there reads and writes go unordered, as before this lock existed, rather than failing."""


def try_flock(fd: int, how: int) -> bool:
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
                try_flock(gd, fcntl.LOCK_EX)  # the writer: while it waits; a reader: passing
                if not exclusive:
                    os.close(gd)
                    gd = -1
            try_flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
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
def writing(path: str | Path, mode: str) -> Iterator[h5py.File]:
    """The file opened for writing under the exclusive lock, without HDF5's own file lock
    (which a reader holding the file open would make fail)."""
    with guard(path, exclusive=True), h5py.File(path, mode, locking=False) as f:
        yield f


@contextlib.contextmanager
def open_h5(path: str | Path, mode: str, locked: bool = True) -> Iterator[h5py.File]:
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
                               f"{cut_short(path)}") from None



def h5_of(path: str | Path) -> Path:
    """A run folder's ``observables.h5``, or the file itself."""
    path = Path(path)
    return RunFolder(path).h5 if path.is_dir() else path



def cut_short(path: str | Path) -> str:
    """The hint for a damaged file whose last write was cut short (its journal is there)."""
    return ("; its last write was cut short: `lmpflow run --resume` repairs it from "
            f"{journal_path(path).name}" if journal_path(path).exists() else "")


def journal_path(path: str | Path) -> Path:
    """The journal of ``path``'s write in progress (``observables.h5.journal.npz``)."""
    path = Path(path)
    return path.with_name(path.name + ".journal.npz")
