"""A run folder's state file (``state.json``) and the checksummed resume checkpoints it names.

The resume checkpoint is written in this order; each step is atomic, so a kill between any two
leaves a run that resumes to a series with no gap and no duplicate:

1. LAMMPS writes ``checkpoints/last.<gen>.restart.tmp``; it is fsynced and renamed;
2. its sidecar ``checkpoints/last.<gen>.json`` (metadata and sha256) is written atomically;
3. the HDF5 buffer is flushed and the series row and snapshot counts are read;
4. ``state.json`` is replaced atomically: it names the checkpoint, its sha256, those counts and
   the previous checkpoint (the fallback when this one turns out damaged);
5. ``checkpoints/last.restart`` and ``last.json`` (links to the newest) are updated and older
   generations deleted.

A kill before step 4 leaves ``state.json`` naming the previous checkpoint and its counts: resume
truncates the series to them and continues from there. The checkpoint is verified against its
sha256 before LAMMPS reads it (LAMMPS can hang on a corrupted restart file).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.io.folder import (
    CHECKPOINTS,
    LAST,
    RESUME,
    STATE,
    RunFolder,
    lock_exclusively,
    sidecar,
    write_json,
)

BUSY_EXIT = 3
"""Exit code of ``lmpflow run`` when another process is writing its folder."""


@dataclass(frozen=True)
class Entry:
    """One resume checkpoint as ``state.json`` records it."""

    path: str
    """The restart file, relative to the run folder."""
    sha256: str | None
    """None for a run written before checksums (it is then used unverified)."""
    rows: int | None
    """Series rows the HDF5 file held when it was written (None: before row counts)."""
    snapshots: int | None
    stage_index: int
    steps_done: int
    step: int
    branch: int
    generation: int = 0
    last_snap: int | None = None
    """Step of the last contact snapshot before it (the snapshot cadence continues from it)."""
    spent: dict[str, float] | None = None
    """What the run had cost when it was written: ``wall_seconds``, ``cpu_seconds`` and
    ``steps_run`` summed over its processes up to this checkpoint (a resume adds its own;
    the work a killed process did past it is redone, so not counted). None before costs."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


SPENT = ("wall_seconds", "cpu_seconds", "steps_run")
"""The costs a checkpoint records (:attr:`Entry.spent`)."""


def watchdog_problem(value: Any) -> str | None:
    """What is wrong with a watchdog value (None if it is 0, off, or finite seconds)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            0 <= value < float("inf")):
        return ("allowed 0 (off) or a finite number of seconds > 0 (a run with no progress "
                "for that long is ended)")
    return None


def check_watchdog(value: Any, key: str) -> None:
    """ConfigError naming ``key`` unless ``value`` is 0 (off) or a finite number of seconds."""
    why = watchdog_problem(value)
    if why:
        raise ConfigError(f"{key} = {value!r}: {why}")


# -- one writer per run folder ----------------------------------------------------------------
class BusyError(RuntimeError):
    """Another process holds the run folder's writer lock."""


@contextlib.contextmanager
def writer_lock(folder: str | Path) -> Iterator[None]:
    """Hold ``folder``'s writer lock (``folder/.writer.lock``, created with the folder) for
    the body: an advisory ``flock`` that the kernel releases when the holder exits, killed
    or not, so a crashed writer never leaves a stale lock. The holder's pid is written into
    the file for the message of the next one.

    Raises
    ------
    BusyError
        When another process holds it (after a moment: :func:`busy`'s probe, e.g. from
        ``lmpflow status``, holds it shared for microseconds and must not look like a writer).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(RunFolder(Path(folder)).lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        holder = lock_exclusively(fd)
        if holder is not None:
            raise BusyError(f"{folder}: another process (pid {holder}) is writing this "
                            "run; wait for it to end, or use another --out")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def busy(folder: str | Path) -> bool:
    """Whether a process holds ``folder``'s writer lock now."""
    path = RunFolder(Path(folder)).lock
    if not path.exists():
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def wait_for_writer(folder: str | Path) -> None:
    """Block until no process holds ``folder``'s writer lock (returns at once if none)."""
    path = RunFolder(Path(folder)).lock
    if not path.exists():
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)  # granted once the exclusive holder is gone
    finally:
        os.close(fd)


# -- atomic, durable writes --------------------------------------------------------------------
def write_state(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``state.json`` (atomically): the one commit point of a resume checkpoint."""
    write_json(path, data)


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def link_last(folder: Path, entry: Entry) -> None:
    """Point ``checkpoints/last.restart`` and ``last.json`` at ``entry`` (hard links, each
    replaced atomically): the newest checkpoint under a fixed name, for users and tools."""
    src = folder / entry.path
    for suffix in (".restart", ".json"):
        target = src.with_suffix(suffix)
        tmp = RunFolder(Path(folder)).checkpoints / f"{LAST}{suffix}.link"
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        try:
            os.link(target, tmp)
        except OSError:  # no hard links on this file system
            shutil.copyfile(target, tmp)
        os.replace(tmp, RunFolder(Path(folder)).checkpoints / f"{LAST}{suffix}")


def prune(folder: Path, keep: set[str]) -> None:
    """Delete resume-checkpoint generations (and temp files) not named in ``keep``."""
    names = {Path(p).with_suffix("").name for p in keep}
    for f in RunFolder(Path(folder)).checkpoints.glob(f"{LAST}.*"):
        stem = f.name.split(".")
        if len(stem) >= 3 and stem[1].isdigit() and f"{LAST}.{stem[1]}" not in names:
            f.unlink(missing_ok=True)


# -- reading, validating ---------------------------------------------------------------------
def _int(where: str, value: Any, low: int = 0, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (
            high is not None and value > high):
        rng = f">= {low}" if high is None else f"{low} to {high}"
        raise DamagedFileError(f"{where} = {value!r}: allowed an integer {rng}")
    return value


def read_state(folder: str | Path) -> dict[str, Any]:
    """``state.json`` of a run folder, checked for the keys resume needs.

    Raises
    ------
    DamagedFileError
        Missing, empty, truncated or not a state file; the message names it.
    """
    path = RunFolder(Path(folder)).state
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DamagedFileError(f"{path}: missing: the folder holds no resumable lmpflow run"
                               ) from None
    except (OSError, UnicodeDecodeError) as err:
        raise DamagedFileError(f"{path}: unreadable ({err})") from None
    try:
        state = json.loads(text)
    except json.JSONDecodeError as err:
        what = "empty" if not text.strip() else f"truncated or not JSON ({err})"
        raise DamagedFileError(f"{path}: {what}") from None
    if not isinstance(state, dict):
        raise DamagedFileError(f"{path}: not a state file (a JSON {type(state).__name__})")
    if not isinstance(state.get("config"), dict):
        raise DamagedFileError(f"{path}: no scene config (key 'config')")
    for key in ("stage_index", "steps_done", "step", "branch"):
        _int(f"{path}: {key}", state.get(key))
    return state


def _entry(path: Path, raw: Any, what: str) -> Entry:
    if not isinstance(raw, dict):
        raise DamagedFileError(f"{path}: {what} is not a checkpoint record")
    try:
        e = Entry(**raw)
    except TypeError as err:
        raise DamagedFileError(f"{path}: {what}: {err}") from None
    for key in ("stage_index", "steps_done", "step", "branch", "generation"):
        _int(f"{path}: {what}.{key}", getattr(e, key))
    for key in ("rows", "snapshots"):
        if getattr(e, key) is not None:
            _int(f"{path}: {what}.{key}", getattr(e, key))
    if e.spent is not None:
        ok = isinstance(e.spent, dict) and set(e.spent) == set(SPENT) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v < float("inf")
            for v in e.spent.values())
        if not ok:
            raise DamagedFileError(f"{path}: {what}.spent = {e.spent!r}: allowed a table of "
                                   f"{', '.join(SPENT)} (non-negative numbers)")
    if not (isinstance(e.path, str) and e.path.startswith(f"{CHECKPOINTS}/")
            and ".." not in e.path and "\n" not in e.path):
        raise DamagedFileError(f"{path}: {what}.path = {e.path!r}: allowed a file in "
                               f"{CHECKPOINTS}/")
    return e


def entries(folder: str | Path, state: dict[str, Any], n_stages: int) -> list[Entry]:
    """The checkpoints ``state`` names, newest first (a state from before checksums names
    ``checkpoints/last.restart`` alone)."""
    path = RunFolder(Path(folder)).state
    out = []
    if "checkpoint" in state:
        out.append(_entry(path, state["checkpoint"], "checkpoint"))
        if state.get("previous") is not None:
            out.append(_entry(path, state["previous"], "previous"))
    else:
        out.append(Entry(RESUME, None, None, None,
                         state["stage_index"], state["steps_done"], state["step"],
                         state["branch"]))
    for e in out:
        # stage_index = n_stages: every stage ran, the run was killed before it was marked done
        _int(f"{path}: stage_index", e.stage_index, 0, n_stages)
    return out


def damage(folder: str | Path, entry: Entry) -> str | None:
    """What is wrong with ``entry``'s restart file and sidecar, or None when intact."""
    restart = Path(folder) / entry.path
    side = sidecar(restart)
    if not restart.is_file():
        return f"{restart}: missing"
    if not side.is_file():
        return f"{side}: missing"
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        return f"{side}: truncated or not JSON ({err})"
    if not isinstance(meta, dict) or "vsolid" not in meta:
        return f"{side}: not restart metadata"
    if entry.sha256 is not None:
        if meta.get("sha256") != entry.sha256:
            return f"{side}: its sha256 is not the one {STATE} recorded"
        if sha256(restart) != entry.sha256:
            return f"{restart}: corrupted (sha256 differs from the one recorded at writing)"
    return None


def usable(folder: str | Path, candidates: list[Entry]) -> tuple[Entry, list[str]]:
    """The newest intact checkpoint among ``candidates`` and the damage found in newer ones.

    Raises
    ------
    DamagedFileError
        When none is intact.
    """
    found: list[str] = []  # why each candidate is not intact
    for e in candidates:
        bad = damage(folder, e)
        if bad is None:
            return e, found
        found.append(bad)
    raise DamagedFileError("no intact checkpoint to resume from: " + "; ".join(found))


def restart_metadata(path: str | Path) -> dict[str, Any]:
    """The JSON sidecar lmpflow writes beside every restart file (``X.restart`` -> ``X.json``:
    phi, volumes, engine, sha256).

    Raises
    ------
    FileNotFoundError
        When there is none (not a restart file lmpflow wrote).
    DamagedFileError
        When it is unreadable, or holds no number ``phi``.
    """
    meta = sidecar(path)
    if not meta.exists():
        raise FileNotFoundError(f"no lmpflow metadata {meta.name} beside it")
    try:
        data = json.loads(meta.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DamagedFileError(f"{meta}: unreadable restart metadata ({err})") from None
    phi = data.get("phi") if isinstance(data, dict) else None
    if not isinstance(phi, (int, float)) or isinstance(phi, bool):
        raise DamagedFileError(f"{meta}: not lmpflow restart metadata (no number phi)")
    return data


def verify_restart(path: str | Path) -> None:
    """Check a restart file against the sha256 of its sidecar (when it has one) before
    LAMMPS reads it: a corrupted file can make ``read_restart`` hang."""
    path = Path(path)
    side = sidecar(path)
    try:
        want = json.loads(side.read_text()).get("sha256")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as err:
        raise DamagedFileError(f"{side}: unreadable restart metadata ({err})") from None
    if not path.is_file():
        raise DamagedFileError(f"{path}: missing")
    if want is not None and sha256(path) != want:
        raise DamagedFileError(f"{path}: corrupted (sha256 differs from the one recorded in "
                               f"{side.name} when it was written)")
