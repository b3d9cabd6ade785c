"""Where the read-side commands write: an output target is refused, or replaced whole.

``lmpflow report``, ``tables`` and ``analyze`` write a folder of files; ``export``, ``plot``
and ``summary`` one file. As for a run folder (refused when it holds a run), nothing is ever
half replaced or left half written:

* a **file** target (:func:`replacing`) that exists as a file is replaced atomically: the
  new file is written beside it under a temporary name of this process
  (``NAME.<pid>.tmp``) and renamed over it, so that a reader sees the old file or the new
  one, never part of either. A folder (or anything else that is not a file) in its place is
  refused, naming it.
* a **folder** target (:func:`staged_folder`) is built whole in a temporary folder beside
  it (``.NAME.<pid>.tmp``). A new target is that folder, renamed. An existing folder keeps
  every file the command does not write (a user's notes beside a report stay); each file the
  command writes is renamed over its earlier version, each atomically, once all of them are
  written. A target that exists but is not a folder, or a folder in the place of one of the
  command's files, is refused, naming it.
* on any error (damaged input found while writing, a full disk, Ctrl-C) the temporary file
  or folder is removed, and so are the parent folders made for it: nothing is written.
* a path the file system cannot hold (a component longer than its ``NAME_MAX``, a NUL
  byte) is refused before any work (:func:`check_target`).

What a read-side command computed from a run is kept for the next command that needs it
(:func:`cached_json`): the fits behind a summary take seconds, reading it back milliseconds.
An entry is named by a digest of its inputs (the data themselves, not a file's name or date)
and of the code that computes it, so a changed run, other arguments or an edited analysis
never meet an old entry; it lives outside the run folder (:func:`cache_folder`), so a
read-only run is cached too.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError

NAME_MAX = 255
"""Bytes of one path component where the file system does not say (Linux: ext4, xfs, tmpfs)."""
PATH_MAX = 4096


def _name_max(path: Path) -> int:
    """The file system's longest component in bytes, at the nearest existing ancestor."""
    base = path.absolute()
    while base != base.parent:
        try:
            if base.exists():
                break
        except OSError:  # ENAMETOOLONG: what is checked here
            pass
        base = base.parent
    try:
        return int(os.pathconf(base, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return NAME_MAX


def check_target(path: str | Path, option: str = "--out") -> None:
    """ConfigError naming ``option`` and ``path`` when no file or folder can be made there:
    a NUL byte, a component longer than the file system's limit, or a path longer than
    ``PATH_MAX``; called before any work."""
    text = str(path)
    if "\0" in text:
        raise ConfigError(f"{option} {text!r}: holds a NUL byte; allowed: a path without it")
    limit = _name_max(Path(text))
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > limit:
            raise ConfigError(f"{option} {text[:60]}...: a path component of {size} bytes "
                              f"({part[:20]}...); allowed: at most {limit} bytes each")
    if len(os.fsencode(text)) > PATH_MAX - 200:  # room for the names lmpflow adds below it
        raise ConfigError(f"{option}: a path of {len(os.fsencode(text))} bytes; allowed: at "
                          f"most {PATH_MAX - 200}")


def check_file(path: str | Path, option: str = "--out") -> None:
    """ConfigError naming ``path`` when it cannot be a file target (:func:`replacing`):
    :func:`check_target`, or it exists and is a folder (or not a file); before any work."""
    check_target(path, option)
    if Path(path).exists() and not Path(path).is_file():
        raise ConfigError(f"{option} {path}: a folder, not a file: not replaced; allowed: a "
                          "file path (a new one, or a file to replace)")


def check_folder(out: str | Path, option: str = "--out") -> None:
    """ConfigError naming ``out`` when it cannot be a folder target (:func:`staged_folder`):
    :func:`check_target`, or it exists and is not a folder; called before any work."""
    check_target(out, option)
    if Path(out).exists() and not Path(out).is_dir():
        raise ConfigError(f"{option} {out}: a file, not a folder: not replaced; allowed: a "
                          "folder (a new one, or one to write the output into)")


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing ancestors; the ones created, outermost first."""
    missing = []
    p = folder
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{p}: a file, not a folder: nothing can be written below it")
    made = []
    for q in reversed(missing):
        try:
            q.mkdir()
        except FileExistsError:
            continue
        made.append(q)
    return made


def _remove_made(made: list[Path]) -> None:
    """Remove the folders :func:`_make_parents` created, innermost first, where empty."""
    for q in reversed(made):
        with contextlib.suppress(OSError):
            q.rmdir()


def _cannot_write(target: Path, err: OSError) -> ConfigError:
    why = err.strerror or str(err)
    where = f" ({err.filename})" if err.filename and str(err.filename) != str(target) else ""
    return ConfigError(f"{target}: cannot be written: {why}{where}; nothing written")


@contextlib.contextmanager
def replacing(path: str | Path, option: str = "--out") -> Iterator[Path]:
    """The temporary path to write ``path``'s new content to; renamed over ``path`` when the
    body ends without an error, removed otherwise (see the module doc).

    Raises
    ------
    ConfigError
        ``path`` is a folder (or not a file), cannot be made there, or cannot be written
        (the message names it; nothing is written).
    """
    check_file(path, option)
    path = Path(os.path.abspath(path))  # "x" and "." have a parent and a name
    made: list[Path] = []
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        made = _make_parents(path.parent)
        yield tmp
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        _remove_made(made)
        if isinstance(err, OSError):
            raise _cannot_write(path, err) from None
        raise


def _commit(tmp: Path, out: Path) -> None:
    """Move the staged files of ``tmp`` into ``out`` (see the module doc)."""
    if not out.exists():
        try:
            os.rename(tmp, out)  # atomic: the whole folder appears at once
            return
        except OSError:
            if not out.is_dir():  # made meanwhile by another process: merged below
                raise
    names = sorted(p.name for p in tmp.iterdir())
    clash = [out / n for n in names if (out / n).exists() and not (out / n).is_file()]
    if clash:
        raise ConfigError(f"{clash[0]}: a folder where a file of this output goes: not "
                          "replaced; nothing written")
    for n in names:
        os.replace(tmp / n, out / n)
    tmp.rmdir()


@contextlib.contextmanager
def staged_folder(out: str | Path, option: str = "--out") -> Iterator[Path]:
    """A temporary folder (beside ``out``) to write the output's files into; its files go into
    ``out`` when the body ends without an error, and it is removed otherwise (see the module
    doc). The body writes plain files only.

    Raises
    ------
    ConfigError
        ``out`` is a file (or not a folder), holds a folder where one of the files goes,
        cannot be made there, or cannot be written (named; nothing is written).
    """
    check_folder(out, option)
    out = Path(os.path.abspath(out))  # "." has a name
    made: list[Path] = []
    tmp: Path | None = None
    try:
        made = _make_parents(out.parent)
        for k in range(100):  # a name no other process uses (a stale one is not touched)
            candidate = out.with_name(f".{out.name}.{os.getpid()}{f'.{k}' if k else ''}.tmp")
            try:
                candidate.mkdir()
            except FileExistsError:
                continue
            tmp = candidate
            break
        if tmp is None:
            raise ConfigError(f"{out}: no free temporary name beside it; nothing written")
        yield tmp
        _commit(tmp, out)
    except BaseException as err:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)  # this process's own folder
        _remove_made(made)
        if isinstance(err, OSError):
            raise _cannot_write(out, err) from None
        raise


# ---- the analysis cache: what a read-side command computed, kept for the next one ------

CACHE_ENV = "LMPFLOW_CACHE"
"""The cache root, the plugin's too (:mod:`lmpflow.simulate.plugin`); the analysis cache is its
``analysis/`` folder."""
NO_CACHE_ENV = "LMPFLOW_NO_CACHE"
"""Set (non-empty) to compute every analysis afresh and cache nothing."""
CACHE_ENTRIES = 2000
"""At most this many cached results (the oldest are removed; one is tens of kB)."""
CACHE_FIGURES = 200
"""At most this many cached figures (:func:`cached_file`; one is 50-300 kB)."""


def cache_folder() -> Path | None:
    """Where analysis results are cached: ``$LMPFLOW_CACHE/analysis``, else
    ``~/.cache/lmpflow/analysis``; None when ``$LMPFLOW_NO_CACHE`` is set."""
    if os.environ.get(NO_CACHE_ENV):
        return None
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "lmpflow") / "analysis"


def code_version(root: Path | None = None) -> str:
    """A digest of the source of every ``.py`` file under ``root`` (default: the whole
    ``lmpflow`` package, subpackages included) and of the package's versions
    (``__version__``, ``ESTIMATOR_VERSION``, ``IDENTITY_VERSION``): a result cached under it
    is recomputed after any edit to the code, wherever the code it depends on lives (the
    estimators in ``post``, the rattler rule in ``model``, the contact statistics in
    ``contacts``)."""
    return _code_version(Path(root or Path(__file__).resolve().parents[1]))


@functools.lru_cache(maxsize=8)
def _code_version(root: Path) -> str:
    from lmpflow.version import ESTIMATOR_VERSION, IDENTITY_VERSION, __version__

    h = hashlib.blake2b(f"{__version__}|{ESTIMATOR_VERSION}|{IDENTITY_VERSION}".encode(),
                        digest_size=16)
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def fingerprint(*parts: Any) -> str:
    """A digest of the inputs of a computation: DataFrames and arrays by their column names,
    dtypes and bytes; anything else by its JSON text (sorted keys)."""
    import numpy as np

    h = hashlib.blake2b(digest_size=20)

    def add(part: Any) -> None:
        if hasattr(part, "columns") and hasattr(part, "__getitem__"):  # a DataFrame
            h.update(b"frame")
            for col in part.columns:
                h.update(str(col).encode())
                add(part[col].to_numpy())
        elif isinstance(part, np.ndarray):
            arr = np.ascontiguousarray(part)
            h.update(f"array{arr.dtype.str}{arr.shape}".encode())
            h.update(arr.tobytes() if arr.dtype != object else repr(arr.tolist()).encode())
        else:
            h.update(json.dumps(part, sort_keys=True, default=repr).encode())

    for part in parts:
        add(part)
    return h.hexdigest()


def stamps(paths: list[Path]) -> dict[str, list[int]]:
    """Each file's ``[size, mtime_ns]`` (``[-1, -1]`` for one that is not there), by its
    resolved path: what :func:`fresh_json` compares to tell that a result's inputs are
    unchanged without reading them."""
    out = {}
    for p in paths:
        try:
            st = Path(p).stat()
            out[str(Path(p).resolve())] = [st.st_size, st.st_mtime_ns]
        except OSError:
            out[str(Path(p).resolve())] = [-1, -1]
    return out


def fresh_json(path: Path, args: dict[str, Any]) -> dict[str, Any] | None:
    """The JSON result at ``path`` if it is still the answer: its ``provenance`` records
    this :func:`code_version`, these ``args`` and :func:`stamps` of its input files that
    still hold; else None (also when ``LMPFLOW_NO_CACHE`` is set, or the file cannot be
    read). Nothing but the file and the inputs' metadata is read: no HDF5, no pandas."""
    if os.environ.get("LMPFLOW_NO_CACHE"):
        return None
    try:
        res = json.loads(Path(path).read_text())
        prov = res["provenance"]
        if prov["code"] != code_version() or prov["args"] != json.loads(json.dumps(args)):
            return None
        files = prov["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return res if files and stamps([Path(p) for p in files]) == files else None


def cached_file(kind: str, key: str, dest: Path, make: Callable[[Path], Path]) -> Path:
    """``make(dest)`` (which writes the file ``dest``), or a copy of the file it wrote
    earlier for the same ``key`` (:func:`fingerprint` of its inputs and the code), from
    :func:`cache_folder` as ``kind-key`` with ``dest``'s suffix. Used for the report's
    figures: a report of unchanged runs copies them instead of drawing them again. A cache
    that cannot be read or written is ignored (the file is made)."""
    folder = cache_folder()
    hit = None if folder is None else folder / f"{kind}-{key}{dest.suffix}"
    if hit is not None and hit.is_file():
        with contextlib.suppress(OSError):
            shutil.copyfile(hit, dest)
            os.utime(hit)  # recently used: pruned last
            return dest
    made = make(dest)
    if hit is not None:
        with contextlib.suppress(OSError):
            hit.parent.mkdir(parents=True, exist_ok=True)
            tmp = hit.with_name(f"{hit.name}.{os.getpid()}.{threading.get_ident()}.tmp")
            shutil.copyfile(made, tmp)
            os.replace(tmp, hit)
            _prune(hit.parent)
    return made


def cached_json(kind: str, key: str, compute: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``compute()``, or what it returned earlier for the same ``key`` (from
    :func:`fingerprint` of its inputs and :func:`code_version` of its code), from
    :func:`cache_folder`. The value is always the JSON round trip of the result (floats,
    lists, dicts), cached or not, so that both paths give equal values of equal types. A
    cache that cannot be read or written (a read-only home, a damaged entry) is ignored."""
    folder = cache_folder()
    path = None if folder is None else folder / f"{kind}-{key}.json"
    if path is not None:
        try:
            hit = json.loads(path.read_text())
            with contextlib.suppress(OSError):
                os.utime(path)  # recently used: pruned last
            return hit
        except (OSError, ValueError):
            pass
    value = compute()
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):  # not JSON (a numpy integer): as computed, uncached
        return value
    if path is not None:
        with contextlib.suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
            # this process's and thread's own temporary name: a sweep analyses in threads
            tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
            tmp.write_text(text)
            os.replace(tmp, path)
            _prune(path.parent)
    return json.loads(text)


TMP_AGE = 3600.0
"""Seconds after which a cache's temporary file (of a writer killed mid-write) is removed."""


def _prune(folder: Path) -> None:
    """Remove the oldest results beyond :data:`CACHE_ENTRIES`, the oldest figures beyond
    :data:`CACHE_FIGURES`, and temporary files older than :data:`TMP_AGE`."""
    now = time.time()
    for tmp in folder.glob("*.tmp"):
        with contextlib.suppress(OSError):
            if now - tmp.stat().st_mtime > TMP_AGE:
                tmp.unlink()

    def mtime(p: Path) -> float:
        try:
            return p.stat().st_mtime
        except OSError:
            return 0.0

    for pattern, keep in (("*.json", CACHE_ENTRIES), ("*.png", CACHE_FIGURES)):
        entries = list(folder.glob(pattern))
        if len(entries) <= keep:
            continue
        entries.sort(key=mtime)
        for p in entries[: len(entries) - keep]:
            with contextlib.suppress(OSError):
                p.unlink()
