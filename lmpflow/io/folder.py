"""The run folder and the sweep folder: every file name lmpflow writes, in one place.

A run folder holds::

    scene.json            the validated scene (reloads as a Scene)
    deck.lmp              the rendered deck (deck.resume-<step>.lmp for each resume)
    log.lammps            LAMMPS' log (log.resume-<step>.lammps)
    initial.data          the gas the first stage generated
    lmpflow_hooke.so      the plugin the deck loads (a read-only copy of the built one)
    observables.h5        series, contact snapshots, provenance (lmpflow.io.store)
    observables.h5.lock   orders its reads and writes (flock; .gate: its turnstile)
    state.json            the resume checkpoint's commit record (lmpflow.io.runstate)
    checkpoints/          NAME.restart + NAME.json per checkpoint stage; last.<gen>.* resume
    dump.lammpstrj        optional positions dump
    summary.json          the estimators' fit details (``lmpflow summary``)
    overview.png          the run's figure (``lmpflow plot``)
    ladder_row[-I<x>].json  a rate-ladder rung's estimators, cached (lmpflow.bench.convergence)
    watchdog.<rank>.txt   stacks of a stalled run
    .writer.lock          held by the one process writing the folder

and a sweep folder ``sweep.json`` (its jobs) beside links to the run folders of its store.
Writes of JSON records are atomic (:func:`write_json`).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lmpflow.errors import ForeignFilesError

SCENE = "scene.json"
DECK = "deck.lmp"
LOG = "log.lammps"
DATA = "initial.data"
H5 = "observables.h5"
STATE = "state.json"
CHECKPOINTS = "checkpoints"
DUMP = "dump.lammpstrj"
PLUGIN = "lmpflow_hooke.so"
"""The plugin's copy beside the deck (:func:`lmpflow.deck.folder.install_plugin`)."""
LOCK = ".writer.lock"
"""Held (``flock``, exclusive) by the one process that writes a run folder."""
LAST = "last"
"""Base name of the resume checkpoints (a reserved stage name, so no stage collides)."""
SWEEP = "sweep.json"
SUMMARY = "summary.json"
"""The per-window fit details of ``lmpflow summary``."""
OVERVIEW = "overview.png"
"""``lmpflow plot``'s figure of the run."""


_NUM = r"[0-9]+"
_TMP = r"(\.[0-9]+\.tmp)?"  # write_json's and the output module's temporary names
OWN = re.compile("|".join([
    *(re.escape(n) + _TMP for n in (SCENE, DECK, LOG, DATA, H5, STATE, DUMP, SUMMARY,
                                     OVERVIEW, LOCK)),
    rf"\.?{re.escape(PLUGIN)}" + _TMP,
    re.escape(H5) + r"\.(upgrade\.tmp|lock|gate|journal(\.tmp)?\.npz)",
    rf"deck\.resume-{_NUM}\.lmp",
    rf"log\.resume-{_NUM}\.lammps", r"ladder_row(-I[0-9.e+-]+)?\.json" + _TMP,
    rf"watchdog\.{_NUM}\.txt"]))
"""The names of the files lmpflow writes in a run folder, besides ``checkpoints/``."""
_OWN_LAST = re.compile(rf"{LAST}(\.{_NUM})?\.(restart|json)(\.tmp|\.link|\.[0-9]+\.tmp)?")
"""``checkpoints/``: the resume checkpoints, their links and temporary names."""


def _own_checkpoint(name: str, stages: set[str]) -> bool:
    """``name`` in ``checkpoints/`` is lmpflow's: a resume checkpoint's file, or a
    checkpoint stage's restart or sidecar (of the stages named in the run's scene)."""
    if _OWN_LAST.fullmatch(name):
        return True
    m = re.fullmatch(r"(.+)\.(restart|json)(\.tmp|\.[0-9]+\.tmp)?", name)
    return m is not None and m.group(1) in stages


LOCK_ATTEMPTS = 50
"""Tries, 10 ms apart, to take a writer lock before it counts as held by another writer."""


def lock_exclusively(fd: int) -> str | None:
    """``flock`` the open writer lock ``fd`` exclusively; None when taken, else the pid the
    holder wrote into it. Tried :data:`LOCK_ATTEMPTS` times 10 ms apart: a probe such as
    ``lmpflow status``'s holds it shared for microseconds and must not look like a writer."""
    for attempt in range(LOCK_ATTEMPTS):
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return None
        except BlockingIOError:
            if attempt + 1 < LOCK_ATTEMPTS:
                time.sleep(0.01)
    return os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"


def _is_file(p: Path) -> bool:
    """A file or a link (a link is removed, never what it points at)."""
    return p.is_symlink() or p.is_file()


def checkpoint(name: str) -> str:
    """``checkpoints/NAME.restart``, relative to the run folder (as decks name it)."""
    return f"{CHECKPOINTS}/{name}.restart"


RESUME = checkpoint(LAST)
"""The newest resume checkpoint under a fixed name (a link to its generation)."""


def sidecar(restart: str | Path) -> Path:
    """The JSON sidecar lmpflow writes beside every restart file (``X.restart`` ->
    ``X.json``: phi, volumes, engine, sha256)."""
    return Path(restart).with_suffix(".json")


def generation_path(gen: int) -> str:
    """``checkpoints/last.<gen>.restart``: the resume checkpoint of generation ``gen``."""
    return f"{CHECKPOINTS}/{LAST}.{gen}.restart"


def fsync(path: str | Path) -> None:
    """Flush ``path``'s data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_json(path: str | Path, data: Any, sort_keys: bool = True) -> None:
    """Write ``data`` to ``path`` atomically (temp file of this process, fsync, rename): two
    processes writing it at once leave one whole version."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as f:
        f.write(json.dumps(data, indent=1, sort_keys=sort_keys))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


@dataclass(frozen=True)
class RunFolder:
    """The files of one run, by role."""

    path: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))

    @property
    def scene(self) -> Path:
        return self.path / SCENE

    @property
    def h5(self) -> Path:
        return self.path / H5

    @property
    def state(self) -> Path:
        return self.path / STATE

    @property
    def data(self) -> Path:
        return self.path / DATA

    @property
    def checkpoints(self) -> Path:
        return self.path / CHECKPOINTS

    @property
    def lock(self) -> Path:
        return self.path / LOCK

    def checkpoint(self, name: str) -> Path:
        return self.path / checkpoint(name)

    def deck(self, resumed_at: int | None = None) -> Path:
        """``deck.lmp``, or ``deck.resume-<step>.lmp`` for the deck of a resume at ``step``."""
        return self.path / (DECK if resumed_at is None else f"deck.resume-{resumed_at}.lmp")

    def log(self, resumed_at: int | None = None) -> Path:
        return self.path / (LOG if resumed_at is None else f"log.resume-{resumed_at}.lammps")

    @property
    def summary(self) -> Path:
        return self.path / SUMMARY

    @property
    def overview(self) -> Path:
        return self.path / OVERVIEW

    def ladder_row(self, unload_imax: float | None = None) -> Path:
        """The cached estimator row of a ladder rung (of its unloading at I_v <= x)."""
        name = "ladder_row.json" if unload_imax is None else f"ladder_row-I{unload_imax:g}.json"
        return self.path / name

    def watchdog(self, rank: int) -> Path:
        return self.path / f"watchdog.{rank}.txt"

    def stalled(self) -> list[Path]:
        """The watchdog files a stalled run left (non-empty), sorted."""
        return sorted(f for f in self.path.glob("watchdog.*.txt") if f.stat().st_size)

    def holds_run(self) -> bool:
        """A run was started here (its series or its commit record exists)."""
        return self.state.exists() or self.h5.exists()

    def uncommitted(self) -> bool:
        """A writer was killed here before its first commit (``state.json``): its series
        exists, no checkpoint does, so nothing in it can be resumed."""
        return self.h5.exists() and not self.state.exists()

    def discard_uncommitted(self) -> None:
        """Remove the files of a run killed before its first commit (lmpflow's own only)."""
        stages = self._checkpoint_stages()  # before scene.json goes
        for f in (self.h5, self.path / f"{H5}.lock", self.path / f"{H5}.gate", self.deck(),
                  self.scene, self.data, self.log()):
            f.unlink(missing_ok=True)
        self._remove_checkpoints(stages)

    def _checkpoint_stages(self) -> set[str]:
        """The checkpoint stages of the scene stored here (none if it is missing or damaged:
        then no stage checkpoint counts as lmpflow's)."""
        try:
            stages = json.loads(self.scene.read_text()).get("stages", [])
            return {st["name"] for st in stages if isinstance(st, dict) and
                    st.get("type") == "checkpoint" and isinstance(st.get("name"), str)}
        except (OSError, ValueError, AttributeError, KeyError, TypeError):
            return set()

    def foreign(self) -> list[Path]:
        """The files and folders here that lmpflow did not write (:data:`OWN`, and in
        ``checkpoints/`` the resume checkpoints and those of the scene's checkpoint stages),
        sorted; [] for a missing folder."""
        if not self.path.is_dir():
            return []
        stages = self._checkpoint_stages()
        out = []
        for p in self.path.iterdir():
            if p.name == CHECKPOINTS and p.is_dir() and not p.is_symlink():
                out += [q for q in p.iterdir()
                        if not (_is_file(q) and _own_checkpoint(q.name, stages))]
            elif not (_is_file(p) and OWN.fullmatch(p.name)):
                out.append(p)
        return sorted(out)

    def clear(self) -> None:
        """Remove lmpflow's files of a run here, and the folder if nothing else is left.

        Raises
        ------
        ForeignFilesError
            Before removing anything: when the folder holds any file lmpflow did not write
            (they are named), when another process writes the run (its writer lock), or when
            the folder is a link or a file. A folder with a user's files is never emptied.
        """
        if not self.path.exists() and not self.path.is_symlink():
            return
        if self.path.is_symlink() or not self.path.is_dir():
            raise ForeignFilesError(f"{self.path}: a {'link' if self.path.is_symlink() else 'file'}"
                                    ", not a run folder: nothing removed")
        with self._locked():
            foreign = self.foreign()
            if foreign:
                names = ", ".join(str(p.relative_to(self.path)) for p in foreign[:5])
                more = f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
                raise ForeignFilesError(
                    f"{self.path}: holds files lmpflow did not write ({names}{more}): "
                    "nothing removed; give another --out or move them")
            stages = self._checkpoint_stages()  # before scene.json goes
            for p in self.path.iterdir():  # each checked again: only lmpflow's go
                if _is_file(p) and OWN.fullmatch(p.name):
                    p.unlink()
            self._remove_checkpoints(stages)
        with contextlib.suppress(OSError):  # not empty: a file appeared meanwhile, it stays
            self.path.rmdir()

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the run's writer lock (as ``lmpflow.io.runstate.writer_lock`` does), or refuse:
        a run being written is not cleared."""
        if not self.lock.exists():
            yield
            return
        fd = os.open(self.lock, os.O_RDWR)
        try:
            holder = lock_exclusively(fd)
            if holder is not None:
                raise ForeignFilesError(f"{self.path}: another process (pid {holder}) is "
                                        "writing this run: nothing removed")
            yield
        finally:
            os.close(fd)

    def _remove_checkpoints(self, stages: set[str] | None = None) -> None:
        """Remove ``checkpoints/``'s own files, and the folder once empty."""
        if not self.checkpoints.is_dir():
            return
        stages = self._checkpoint_stages() if stages is None else stages
        for q in self.checkpoints.iterdir():
            if _is_file(q) and _own_checkpoint(q.name, stages):
                q.unlink()
        with contextlib.suppress(OSError):  # not empty: it holds what lmpflow did not write
            self.checkpoints.rmdir()

    @property
    def job_scene(self) -> Path:
        """A sweep store entry's scene file, beside its folder (``STORE/ID.json``)."""
        return self.path.parent / f"{self.path.name}.json"

    def read_scene(self) -> dict[str, Any]:
        """The stored scene as a dict (:func:`lmpflow.model.config.from_dict` makes it a Scene)."""
        return json.loads(self.scene.read_text())

    def read_state(self) -> dict[str, Any] | None:
        """``state.json`` as written, None if absent; a damaged one reads as
        ``{"status": "damaged"}`` (its resume then fails naming the file)."""
        if not self.state.exists():
            return None
        try:
            state = json.loads(self.state.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return {"status": "damaged"}
        return state if isinstance(state, dict) else {"status": "damaged"}


@dataclass(frozen=True)
class SweepFolder:
    """A sweep's folder: its record ``sweep.json``."""

    path: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))

    @property
    def record(self) -> Path:
        return self.path / SWEEP

    def is_sweep(self) -> bool:
        return self.record.exists()

    def read(self) -> dict[str, Any]:
        return json.loads(self.record.read_text())

    def write(self, data: dict[str, Any]) -> None:
        """Atomically (two sweeps into one folder: one whole record wins), jobs in the order
        the sweep lists them (prepares before their branches)."""
        write_json(self.record, data, sort_keys=False)


def is_run(path: str | Path) -> bool:
    """``path`` is a run folder (holds ``observables.h5``)."""
    return RunFolder(Path(path)).h5.exists()


def runs_under(path: str | Path) -> list[Path]:
    """Every run folder at or below ``path``, sorted."""
    return sorted(h.parent for h in Path(path).rglob(H5))
