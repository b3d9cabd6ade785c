"""Run a rendered deck in-process with the LAMMPS Python module.

Each block's ``run N`` is executed in chunks ``run C start S0 stop S0+N pre no post no`` (one run
as far as LAMMPS and ``fix deform`` are concerned). Between chunks the driver samples the
observables, evaluates stop conditions, writes cadence checkpoints and updates the progress bar.
Where every stop condition is LAMMPS's (``fix halt``) and the plugin is loaded, a chunk holds a
batch of samples (up to the next contact snapshot or checkpoint, at most ``BATCH`` samples):
the plugin's ``fix lmpflow/sample`` records the samples inside the run, and the driver samples
the chunk's last step itself. Chunks and samples leave the trajectory bitwise unchanged.
Every rank executes the same commands; rank 0 alone writes files.
"""

from __future__ import annotations

import contextlib
import faulthandler
import json
import logging
import math
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from lmpflow.contacts.stats import network_stats, series_row
from lmpflow.deck.render import (
    Adaptive,
    Block,
    Deck,
    ResumePoint,
    RunSpec,
    pair_style,
    render_deck,
)
from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.io import runstate
from lmpflow.io.folder import (
    LOCK,
    RESUME,
    STATE,
    RunFolder,
    fsync,
    generation_path,
    sidecar,
    write_json,
)
from lmpflow.io.runstate import Entry
from lmpflow.io.store import RunStore
from lmpflow.model import generate, physics
from lmpflow.model.config import Generate, Scene, from_dict
from lmpflow.simulate import session
from lmpflow.simulate.inputs import resolve, resumed_scene
from lmpflow.simulate.observe import (
    NETWORK_COMPUTE,
    SAMPLE_FIX,
    box_length,
    can_sample_in_run,
    gather_contacts,
    gather_positions,
    global_values,
    in_run_samples,
    local_contacts,
    network_vector,
    sample_fix,
)
from lmpflow.simulate.progress import Remaining, target_of
from lmpflow.simulate.signals import Interrupted, StopRequest
from lmpflow.version import __version__

logger = logging.getLogger("lmpflow.simulate.runner")

_CAUSES = (
    ("Lost atoms", "particles moved too far in one step: time step too large for the contact "
                   "stiffness, or overlaps exploded (see the dt/t_c numbers of `lmpflow info`)"),
    ("Out of range atoms", "positions became huge: unstable integration (dt, damping)"),
    ("Neighbor list overflow", "far too many neighbours: overlaps exploded or skin too large"),
    ("nan", "a NaN appeared: unstable integration (dt, damping, strain rate)"),
    ("Cannot open", "a file named in the deck is missing or not readable"),
    ("No space left", "the disk is full: free space, then resume the run"),
)


class RunError(RuntimeError):
    """A run that stopped; the message names stage, step and the likely cause."""


class RunInterrupted(RunError):
    """A signal stopped the run at a chunk's end, after its resume checkpoint; ``state.json``
    says ``interrupted`` and the message gives the resume command."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


@dataclass(frozen=True)
class RunResult:
    out: Path
    steps: int
    wall_seconds: float
    h5: Path

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.wall_seconds if self.wall_seconds > 0 else math.nan


@contextlib.contextmanager
def _inside(path: Path) -> Iterator[None]:
    """Run LAMMPS from the run folder, so the deck's relative paths resolve as under `lmp`."""
    old = Path.cwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def likely_cause(message: str) -> str:
    low = message.lower()
    for key, cause in _CAUSES:
        if key.lower() in low:
            return cause
    return "see log.lammps in the run folder"


class DiskFullError(RuntimeError):
    """Too little free space left for the run's next write."""


class _DiskGuard:
    """Stops a run before a write that could fill the disk (a full disk mid-write corrupts
    HDF5 files and leaves partial restart files): each series sample, snapshot and
    checkpoint first checks that the free space exceeds twice the largest such write seen so
    far plus ``margin`` bytes. The run then fails with the committed checkpoint intact and
    resumes once space is back. A series sample that only adds a row to the buffer (no write)
    reuses a reading less than ``fresh`` seconds old that had twice the space needed (the file
    system is asked ~50 µs per call while the run writes, a sample's share of a small scene's
    chunk); every write is checked against a new reading."""

    def __init__(self, folder: Path, margin: int = 1 << 20, fresh: float = 0.5) -> None:
        self.folder, self.margin, self.largest, self.fresh = folder, margin, 0, fresh
        self._read: tuple[float, int] | None = None   # (time.monotonic(), free bytes)

    def learn(self, nbytes: int) -> None:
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


BATCH = 20
"""Most samples one chunk holds where the samples are taken inside the run."""

WATCHDOG_SECONDS = 3600.0
"""Default time a run may go without finishing a chunk (its steps, sample and checkpoint)."""


class _Watchdog:
    """A run that makes no progress for ``seconds`` is ended with the Python stacks of every
    thread in ``watchdog.<rank>.txt`` (:func:`faulthandler.dump_traceback_later`, a C
    thread: it fires while LAMMPS or MPI holds the interpreter). Fed before every chunk of
    a (de)compression, paused between them; 0 = off. A chunk that holds several samples is
    sized to half the time at the last chunk's pace (:meth:`_Driver.batch_samples`). The run
    stays resumable, like a killed one."""

    def __init__(self, seconds: float, path: Path | None) -> None:
        self.seconds = float(seconds)
        self.path = path
        self.file = open(path, "w") if self.seconds > 0 and path is not None else None
        self.armed: float | None = None   # time.monotonic() of the last arming
        self.slack = min(1.0, self.seconds / 10)

    def feed(self) -> None:
        """Re-arm, unless armed less than ``slack`` (1 s, or a tenth of the timeout) ago:
        arming costs ~1 ms (faulthandler restarts its thread), as much as a small scene's
        chunk, and the deadline moves by at most the slack."""
        if self.file is None:
            return
        now = time.monotonic()
        if self.armed is None or now - self.armed >= self.slack:
            faulthandler.dump_traceback_later(self.seconds, exit=True, file=self.file)
            self.armed = now

    def pause(self) -> None:
        if self.file is not None:
            faulthandler.cancel_dump_traceback_later()
            self.armed = None

    def close(self) -> None:
        """Stop watching; the (empty) stacks file goes."""
        if self.file is not None:
            self.pause()
            self.file.close()
            self.file = None
            if self.path is not None and self.path.stat().st_size == 0:
                self.path.unlink(missing_ok=True)


class _Driver:
    def __init__(self, scene: Scene, deck: Deck, store: RunStore, progress: bool, lmp: Any,
                 comm: Any, state: dict[str, Any], watchdog: Any = None,
                 started: tuple[float, float] | None = None,
                 stop: StopRequest | None = None) -> None:
        self.scene, self.deck, self.store = scene, deck, store
        self.stop = stop if stop is not None else StopRequest()
        """Set by SIGINT/SIGTERM; read after every chunk and block (:meth:`interrupt`)."""
        self.watchdog = watchdog if watchdog is not None else _Watchdog(0.0, None)
        self.disk = _DiskGuard(store.path.parent)  # the run folder
        self.lmp, self.comm, self.me = lmp, comm, (0 if comm is None else comm.Get_rank())
        self.progress = progress and self.me == 0
        self.names = [s.name for s in scene.stages]
        resumed: Entry | None = state.get("entry")
        self.branch = resumed.branch if resumed else 0
        self.stage_index = deck.start_index
        self.stage_done0 = 0
        self.last_ckpt = self.last_snap = -(10**18)
        if resumed is not None:  # the cadences continue as in the uninterrupted run
            self.last_ckpt = resumed.step
            if resumed.last_snap is not None:
                self.last_snap = resumed.last_snap
        self.entry = resumed
        """The newest resume checkpoint (the fallback of the next one)."""
        self.generation = int(state.get("generation", 0))
        self.steps_run = 0
        before = resumed.spent if resumed is not None and resumed.spent else {}
        self.spent0 = {k: float(before.get(k, 0.0)) for k in runstate.SPENT}
        """The cost of the run up to the checkpoint it resumed from (0 for a new run)."""
        self.t0, self.c0 = started or (time.perf_counter(), time.process_time())
        """When this process started (wall, CPU): its cost counts from there."""

    def spent(self) -> dict[str, float]:
        """The run's cost so far: what it had cost at its resume point plus this process's
        wall and CPU seconds (this rank's CPU) and steps."""
        return {"wall_seconds": round(self.spent0["wall_seconds"] + time.perf_counter() -
                                      self.t0, 3),
                "cpu_seconds": round(self.spent0["cpu_seconds"] + time.process_time() -
                                     self.c0, 3),
                "steps_run": int(self.spent0["steps_run"]) + self.steps_run}

    # -- small helpers -------------------------------------------------------------------
    def step(self) -> int:
        return int(self.lmp.get_thermo("step"))

    def bcast(self, value: Any) -> Any:
        return value if self.comm is None else self.comm.bcast(value, root=0)

    def ensure_space(self, what: str, small: bool = False) -> None:
        """Raise DiskFullError on every rank when rank 0 finds too little space for ``what``
        (collective: every rank calls it); ``small``: a series sample."""
        why = self.bcast(self.disk.problem(what, small) if self.me == 0 else None)
        if why is not None:
            raise DiskFullError(why)

    def barrier(self) -> None:
        if self.comm is not None:
            self.comm.Barrier()

    def meta(self) -> dict[str, Any]:
        """Checkpoint metadata. Collective (evaluates the pressure): every rank calls it."""
        step = self.step()
        return {"step": step, "time": step * self.dt,  # as the series' (global_values)
                "phi": float(self.lmp.extract_variable("lf_phi")),
                "p": float(self.lmp.extract_variable("lf_p")),
                "vsolid": self.deck.vsolid, "v0": self.deck.v0, "scene": self.scene.name,
                "lmpflow_version": __version__, "pair_style": pair_style(self.deck)}

    # -- sampling ------------------------------------------------------------------------
    def sample(self, rate: float) -> dict[str, float] | None:
        every = self.scene.output.contacts_every
        snap = bool(every) and self.step() // every > self.last_snap // every  # aligned
        # the statistics from the plugin's compute where there is one, at every sample (one
        # path, so a row does not depend on whether it has a snapshot); the contacts
        # themselves for a snapshot, or without it (collective: every rank calls these)
        native = self.lmp.has_id("compute", NETWORK_COMPUTE)
        c = (gather_contacts(local_contacts(self.lmp, self.scene.material), self.comm)
             if snap or not native else None)
        stats = network_vector(self.lmp) if native else None
        x = gather_positions(self.lmp) if snap else None  # collective: every rank calls it
        values = global_values(self.lmp)  # collective, also where computes are not current
        if stats is None and self.me == 0:
            assert c is not None
            stats = network_stats(c, self.scene.material.kn, int(self.lmp.get_natoms()),
                                  self.scene.rattler_min_contacts)
        snapshot = (c, x, box_length(self.lmp)) if snap else None
        row = self.record(values, stats, rate, snapshot)
        if snap:
            self.last_snap = int(values["step"])
        return row

    def record(self, values: dict[str, float], stats: dict[str, float] | None, rate: float,
               snapshot: tuple[Any, Any, Any] | None = None) -> dict[str, float] | None:
        """Store one sample's row (rank 0; its row, else None), with its contact snapshot
        ``(contacts, (x, r), box)`` if given. Collective (the disk check)."""
        # a series sample that does not fill the buffer writes nothing now
        self.ensure_space("contact snapshot" if snapshot else "series sample",
                          small=snapshot is None and not self.store.flushes_next)
        if self.me != 0:
            return None
        assert stats is not None
        row = series_row(values=values, stats=stats, material=self.scene.material,
                         d=self.scene.particles.d, v0=self.deck.v0, strain_rate=rate,
                         stage=self.stage_index, branch=self.branch)
        self.store.append(row)
        if snapshot is not None:
            c, x, box = snapshot
            info = {k: row[k] for k in ("step", "time", "phi", "p", "stage", "branch")}
            self.store.add_snapshot(info, c, x, box)
        self.disk.learn(self.store.largest_write)  # the largest write so far
        return row

    def batch_samples(self, seconds_per_step: float | None) -> int:
        """Most samples the next chunk may hold: ``BATCH``, or under a watchdog as many as
        half its time allows at the last chunk's pace (one while that is unknown), so that
        the watchdog, fed once per chunk, still ends a stall after its time."""
        if self.watchdog.seconds <= 0:
            return BATCH
        if seconds_per_step is None:
            return 1
        per_sample = seconds_per_step * self.scene.output.sample_every
        return max(1, min(BATCH, int(0.5 * self.watchdog.seconds / max(per_sample, 1e-12))))

    def chunk_end(self, before: int, s1: int, samples: int) -> int:
        """The last step of a chunk from ``before``: the next sample step (a multiple of
        ``sample_every``) for ``samples`` = 1; for more, the first sample step at which a
        contact snapshot or a cadence checkpoint is due, at most ``samples`` samples on (the
        steps at which one-sample chunks would snapshot and checkpoint). At most ``s1``."""
        out = self.scene.output
        every = out.sample_every

        def sample_at_or_after(step: int) -> int:
            return -(-step // every) * every

        first = (before // every + 1) * every
        end = min(s1, first + (samples - 1) * every)
        if out.contacts_every:
            due = (self.last_snap // out.contacts_every + 1) * out.contacts_every
            end = min(end, sample_at_or_after(max(first, due)))
        if out.checkpoint_every:
            end = min(end, sample_at_or_after(max(first, self.last_ckpt +
                                                   out.checkpoint_every)))
        return end

    def batched(self, spec: "RunSpec") -> bool:
        """Whether a block's samples can be taken inside its runs: its stop conditions are all
        LAMMPS's (a fix halt that checks at every sample step: a per-sample chunk would see no
        more), and the plugin's sampling fix and network compute are there."""
        every = self.scene.output.sample_every
        return (spec.adaptive is None and spec.until_ek_ep is None and (
            spec.stop_variable is None or every % spec.check_every == 0)
            and can_sample_in_run(self.lmp))

    # -- checkpoints -----------------------------------------------------------------------
    def write_restart(self, rel: str) -> str | None:
        """``write_restart`` to ``rel`` via a temp name, fsynced; its sha256 (rank 0)."""
        tmp = rel + ".tmp"
        self.ensure_space("checkpoint")
        self.lmp.command(f'write_restart "{tmp}"')
        self.barrier()
        if self.me != 0:
            return None
        self.disk.learn(Path(tmp).stat().st_size)
        fsync(tmp)
        os.replace(tmp, rel)
        return runstate.sha256(rel)

    def stage_checkpoint(self, rel: str, stage: str) -> None:
        """A checkpoint stage: restart file, sidecar (metadata, sha256), HDF5 record."""
        sha = self.write_restart(rel)
        meta = self.meta()  # collective
        if self.me == 0:
            write_json(sidecar(rel), {**meta, "sha256": sha})
            self.store.add_checkpoint(stage, meta)
        self.barrier()

    def resume_checkpoint(self, point: ResumePoint) -> None:
        """The resume checkpoint, in the order of :mod:`lmpflow.io.runstate`: restart file and
        sidecar under a new generation, HDF5 flush, then ``state.json`` (the commit)."""
        gen = self.generation + 1
        rel = generation_path(gen)
        sha = self.write_restart(rel)
        meta = self.meta()  # collective
        if self.me == 0:
            write_json(sidecar(rel), {**meta, "sha256": sha})
            rows, snaps = self.store.counts()
            entry = Entry(rel, sha, rows, snaps, point.stage_index, point.steps_done,
                          int(meta["step"]), self.branch, gen, self.last_snap, self.spent())
            prev = self.entry if self.entry is not None and self.entry.sha256 else None
            runstate.write_state(Path(STATE), {
                "config": self.scene.to_dict(), "stage_index": point.stage_index,
                "steps_done": point.steps_done, "step": entry.step, "branch": self.branch,
                "status": "running", "generation": gen, "checkpoint": entry.to_dict(),
                "previous": prev.to_dict() if prev else None})
            runstate.link_last(Path("."), entry)
            runstate.prune(Path("."), {entry.path} | ({prev.path} if prev else set()))
            self.entry = entry
        self.generation = gen
        self.barrier()

    def cadence_checkpoint(self, force: bool = False) -> bool:
        """Write the resume checkpoint if due; True when written.

        ``write_restart`` calls ``lmp->init()``, which resets fix deform's reference box: the
        caller must start a new run segment (``start`` = now, ``pre yes``) after it.
        """
        every = self.scene.output.checkpoint_every
        s = self.step()
        if force or (every and s - self.last_ckpt >= every):
            self.resume_checkpoint(ResumePoint(self.stage_index,
                                               self.stage_done0 + s - self.stage_s0, RESUME))
            self.last_ckpt = s
            return True
        return False

    # -- blocks ----------------------------------------------------------------------------
    def interrupt(self) -> None:
        """Stop on a signal: the resume checkpoint here (unless one is at this step), then
        :class:`Interrupted` (collective: rank 0's signal decides). Further signals are only
        recorded from here: the checkpoint and the state's record are not cut short."""
        self.stop.settle()
        if self.last_ckpt != self.step():
            self.cadence_checkpoint(force=True)
        raise Interrupted(self.bcast(self.stop.signum))

    def execute(self) -> None:
        self.stop.immediate = False  # from here a signal stops the run at a chunk's end
        for k, block in enumerate(self.deck.blocks):
            if k and self.bcast(self.stop.requested):  # a block boundary: a checkpoint
                self.interrupt()
            if block.stage in self.names:
                self.stage_index = self.names.index(block.stage)
            resumed = k == 1 and self.deck.blocks[0].stage == "resume"
            self.stage_done0 = self.deck.steps_done if resumed else 0
            if block.kind == "restart" and block.stage != "resume":
                self.branch += 1
                self.last_snap = -(10**18)  # a branch snapshots on its own cadence
            if block.reads:  # LAMMPS can hang on a corrupted restart file
                runstate.verify_restart(block.reads)
            self.lmp.commands_string(block.before)
            self.stage_s0 = self.step()
            if block.checkpoint:
                self.stage_checkpoint(block.checkpoint, block.stage)
            if block.run is not None:
                self.run_block(block)
            if block.after.strip():
                self.lmp.commands_string(block.after)
            if block.stage != "resume":
                self.stage_index += 1
                self.stage_s0, self.stage_done0 = self.step(), 0
                self.cadence_checkpoint(force=True)

    def run_block(self, block: Block) -> None:
        spec = block.run
        assert spec is not None
        total = int(spec.steps) if spec.steps.isdigit() else int(
            self.lmp.extract_variable(spec.steps))
        s0 = self.step()
        s1 = s0 + max(total, 0)
        chunk = self.scene.output.sample_every
        ad = spec.adaptive
        # the bar's total: the stage's length where the deck knows it, else the steps left
        # estimated after every chunk, or none (lmpflow.simulate.progress)
        stage = self.scene.stages[self.names.index(block.stage)] if (
            block.stage in self.names) else None
        remain = None if stage is None else Remaining(target_of(stage, self.dt, ad is not None))
        known = remain is None or remain.target.exact
        bar = tqdm(total=s1 - s0 if known else None, desc=block.stage, unit="step",
                   disable=not self.progress, dynamic_ncols=True, leave=True)
        first = True
        rate = abs(spec.strain_rate)
        state = {"p": float(self.lmp.extract_variable("lf_p")),
                 "phi": float(self.lmp.extract_variable("lf_phi"))} if ad else {}
        batched = self.batched(spec)
        if batched:  # after the stage's fix deform: it samples the deformed box
            self.lmp.command(sample_fix(chunk))
        pace: float | None = None  # wall seconds per step of the last chunk
        try:
            while self.step() < s1:
                self.watchdog.feed()  # the chunk, its samples and checkpoint: within the time
                before = self.step()
                samples = self.bcast(self.batch_samples(pace)) if batched else 1
                n = self.chunk_end(before, s1, samples) - before  # samples on multiples of chunk
                if ad is not None:  # the rate for this chunk, from the last sample's p
                    new = self.bcast(self._adapt(ad, state["p"]))
                    if new != rate:
                        self.lmp.command("unfix lf_deform")
                        self.lmp.command(ad.deform_line(new))
                        s0, first, rate = before, True, new  # fix deform's origin is now
                    if ad.target_phi is not None:
                        left = math.log(ad.target_phi / state["phi"]) * -ad.sign / (rate *
                                                                                  self.dt)
                        n = max(1, min(n, math.ceil(left - 1e-9)))
                t0 = time.perf_counter()
                self.lmp.command(f"run {n} start {s0} stop {s1} pre {'yes' if first else 'no'} "
                                 f"post no")
                first = False
                after = self.step()
                pace = (time.perf_counter() - t0) / max(after - before, 1)
                self.steps_run += after - before
                if batched:  # the chunk's samples but its last, which the driver takes
                    for values, stats in in_run_samples(self.lmp):
                        if before < values["step"] < after:
                            self.record(values, stats, spec.strain_rate)
                row = self.sample(-ad.sign * rate if ad else spec.strain_rate)
                done = after < before + n
                if spec.stop_variable and not done:
                    done = float(self.lmp.extract_variable(spec.stop_variable)) > 0.5
                if self.me == 0 and row is not None:
                    if spec.until_ek_ep is not None and row["ek_ep"] <= spec.until_ek_ep:
                        done = True
                    if ad is not None and ad.target_phi is not None and (
                            -ad.sign * (row["phi"] - ad.target_phi) >= -1e-12):
                        done = True
                    if not known and remain is not None:  # the steps left at the next rate
                        remain.observe(row["phi"], row["p"])
                        more = None if done else remain.steps(
                            self._adapt(ad, row["p"]) if ad is not None else rate)
                        bar.total = (bar.n + after - before if done else None if more is None
                                     else bar.n + after - before + math.ceil(more))
                    bar.update(after - before)
                    bar.set_postfix(phi=f"{row['phi']:.4f}", p=f"{row['p']:.3g}",
                                    ek_ep=f"{row['ek_ep']:.2e}", refresh=False,
                                    **({"rate": f"{rate:.2g}"} if ad is not None else {}))
                if ad is not None:
                    state = self.bcast({"p": row["p"], "phi": row["phi"]} if row else None)
                done, stop = self.bcast((done, self.stop.requested))
                if done:  # a signal here stops the run at the next block's boundary, after
                    break  # the stage-end checkpoint (as an uninterrupted run has it)
                if stop:
                    self.interrupt()
                if self.cadence_checkpoint():
                    s0, first = self.step(), True  # init() reset fix deform: new segment
            if batched:
                self.lmp.command(f"unfix {SAMPLE_FIX}")
        finally:
            self.watchdog.pause()
            bar.close()

    @property
    def dt(self) -> float:
        return self.scene.integration.dt

    def _adapt(self, ad: "Adaptive", p: float) -> float:
        m = self.scene.material
        return physics.adaptive_rate(ad.inertial_bound(p), self.scene.particles.d, m.density, p,
                                     m.kn, ad.rate_min, ad.rate_max)


def _check_out(out: Path) -> None:
    """Refuse a run folder that holds a run, is a file, or cannot be created or written
    (before any work; nothing is created)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"run folder {out}: a file; allowed: a new or an empty folder")
    if RunFolder(out).uncommitted():
        raise FileExistsError(f"{out} holds a run killed before its first checkpoint (no "
                              "state.json): nothing to resume; delete it, or use another --out")
    if RunFolder(out).holds_run():
        raise FileExistsError(f"{out} already holds a run: use --resume, or another --out")
    base = out
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ConfigError(f"run folder {out}: {base} is a file, not a folder")
    try:  # a probe: read-only folders and file systems (also for root)
        os.rmdir(tempfile.mkdtemp(prefix=".lmpflow-probe-", dir=base))
    except OSError as err:
        raise ConfigError(f"run folder {out}: cannot write in {base} "
                          f"({err.strerror or err}); allowed: a writable location") from None


def _provenance(scene: Scene, deck: Deck, lmp: Any) -> dict[str, Any]:
    return {"config": scene.to_json(), "deck": deck.text, "lmpflow_version": __version__,
            "seed": scene.particles.seed, "stage_names": [s.name for s in scene.stages],
            "pair_style": pair_style(deck), **session.version_info(lmp)}


def _discard_uncommitted(out: Path) -> None:
    logger.warning(f"lmpflow: warning: {out} holds a run killed before its first checkpoint "
                   "(no state.json): its files are discarded and the run starts again")
    RunFolder(out).discard_uncommitted()


@contextlib.contextmanager
def _writing(out: Path, comm: Any) -> Iterator[None]:
    """Hold ``out``'s writer lock (:func:`runstate.writer_lock`) on rank 0 for the body;
    every rank raises :class:`runstate.BusyError` if another process holds it. A run that
    fails before writing anything takes the folder it created with it."""
    created = not out.exists()
    top = out  # the outermost folder this run creates
    while not top.parent.exists():
        top = top.parent
    me = 0 if comm is None else comm.Get_rank()
    with contextlib.ExitStack() as stack:
        err = None
        if me == 0:
            try:
                stack.enter_context(runstate.writer_lock(out))
            except runstate.BusyError as e:
                err = str(e)
        err = err if comm is None else comm.bcast(err, root=0)
        if err is not None:
            raise runstate.BusyError(err)
        try:
            yield
        except BaseException:
            if me == 0 and created and out.is_dir() and {
                    p.name for p in out.iterdir()} <= {LOCK}:
                shutil.rmtree(top, ignore_errors=True)
            raise


def run(scene: Scene | None, out: str | Path, *, resume: bool = False,
        progress: bool = True, redo_uncommitted: bool = False,
        watchdog: float = WATCHDOG_SECONDS) -> RunResult:
    """Run ``scene`` into folder ``out`` (created), or continue the killed run in ``out``.

    One process writes a run folder at a time (its writer lock). ``redo_uncommitted``
    starts a fresh run over the files of one killed before its first checkpoint (sweeps
    pass it for their store entries; by hand such a folder is refused). ``watchdog``: seconds
    a (de)compression may go without finishing a chunk before the run is ended with its
    stacks (:class:`_Watchdog`; 0 = off).

    Raises
    ------
    RunError
        When LAMMPS fails; the HDF5 file and the last checkpoint stay readable.
    RunInterrupted
        On SIGINT or SIGTERM (see :mod:`lmpflow.simulate.signals`): the run stops at the
        end of its chunk with a resume checkpoint, ``state.json`` says ``interrupted``.
    runstate.BusyError
        Before any work, when another process is writing ``out``.
    """
    out = Path(out).resolve()
    comm = session.comm()
    runstate.check_watchdog(watchdog, "watchdog")
    assert resume or scene is not None

    def check(under_lock: bool) -> None:
        if not under_lock and runstate.busy(out):
            raise runstate.BusyError(f"{out}: another process is writing this run; wait for "
                                     "it to end, or use another --out")
        if resume and under_lock and (RunFolder(out).read_state() or {}).get(
                "status") == "finished":  # another writer finished it since it was looked at
            raise ConfigError(f"{out}: the run has finished: nothing to resume")
        if not resume:
            if under_lock and redo_uncommitted and RunFolder(out).uncommitted():
                _discard_uncommitted(out)
            if under_lock or not (redo_uncommitted and RunFolder(out).uncommitted()):
                _check_out(out)

    _on_root(comm, lambda: check(False))  # before any work: nothing is created
    # SIGINT/SIGTERM stop the run at a chunk's end; during the set-up at once, but for
    # several ranks (an exception on one rank alone would leave the others in a collective)
    with _writing(out, comm), StopRequest(immediate=comm is None) as stop:
        _on_root(comm, lambda: check(True))  # a writer may have finished meanwhile
        try:
            return _run(scene, out, resume, progress, comm, watchdog, stop)
        except Interrupted as err:  # in the set-up, before any step: nothing committed
            if not resume and RunFolder(out).uncommitted():
                RunFolder(out).discard_uncommitted()  # (serial only) so it can start again
            then = (f"resume with: lmpflow run --resume --out {out}" if resume else
                    "nothing to resume: start it again")
            raise RunInterrupted(f"{err} before its first step\n  {then}",
                                 err.exit_code) from None


def _run(scene: Scene | None, out: Path, resume: bool, progress: bool, comm: Any,
         watchdog: float, stop: StopRequest) -> RunResult:
    me = 0 if comm is None else comm.Get_rank()
    state: dict[str, Any] = {}
    resumed: dict[str, Any] = {}
    point = None
    if resume:
        state = runstate.read_state(out)
        scene, entry, generation = _resume_point(out, state)
        point = ResumePoint(entry.stage_index, entry.steps_done, entry.path)
        resumed = {"entry": entry, "generation": generation}
    assert scene is not None
    deck = render_deck(scene, resolve(scene), point)
    folder = RunFolder(out)
    resumed_at = None if point is None else resumed["entry"].step
    # serial: full buffers are written in a thread while LAMMPS runs (it releases the
    # interpreter); on several ranks the other core is busy
    store = RunStore(folder.h5, scene.output.flush_every, background=comm is None)
    if point is not None:  # before anything is written: the series ends at the checkpoint
        _on_root(comm, lambda: _truncate(store, resumed["entry"]))
    if me == 0:
        first = scene.stages[0]
        # the gas first: a failed insertion leaves no half-written run folder behind
        gas = generate.gas(scene.particles, first, progress=progress) if (
            point is None and isinstance(first, Generate)) else None
        folder.checkpoints.mkdir(parents=True, exist_ok=True)
        folder.deck(resumed_at).write_text(deck.text)
        if point is None:
            folder.scene.write_text(json.dumps(scene.to_dict(), indent=1))
        if gas is not None:
            generate.write_data(gas, scene.material.density, folder.data)
    if comm is not None:
        comm.Barrier()
    t0, c0 = time.perf_counter(), time.process_time()
    with _inside(out):
        lmp = session.open_lammps(folder.log(resumed_at).name)
        dog = _Watchdog(watchdog, folder.watchdog(me))
        try:
            if me == 0 and point is None:
                store.create(_provenance(scene, deck, lmp))
            driver = _Driver(scene, deck, store, progress, lmp, comm, resumed, dog,
                             started=(t0, c0), stop=stop)  # the cost includes LAMMPS' start
            try:
                driver.execute()
            except Interrupted as err:  # at a chunk's end, after its resume checkpoint
                stop.settle()
                where = _fail(store, me, driver, str(err), state, "interrupted")
                then = (f"resume with: lmpflow run --resume --out {out}"
                        if driver.entry is not None else "no checkpoint was committed yet: "
                        "run it again into a new --out (or delete this one)")
                raise RunInterrupted(f"{err} in {where}\n  {then}", err.exit_code) from None
            except KeyboardInterrupt:  # a second signal before the first was acted on
                stop.settle()
                _fail(store, me, driver, "interrupted at once (a second signal)", state,
                      "interrupted")
                raise
            except DamagedFileError as err:  # a restart file failed its checksum
                _fail(store, me, driver, str(err), state)
                raise
            except DiskFullError as err:  # stopped before the write: nothing damaged
                where = _fail(store, me, driver, str(err), state)
                then = (f"last checkpoint: {out / RESUME}" if driver.entry is not None
                        else "no checkpoint was committed yet: free space and run it again "
                             "into a new --out (or delete this one)")
                raise RunError(f"stopped in {where}: {err}\n  {then}") from None
            except Exception as err:  # LAMMPS raises plain Exception subclasses
                msg = str(err).strip() or type(err).__name__
                where = _fail(store, me, driver, msg, state)
                raise RunError(f"LAMMPS failed in {where}: {msg}\n  likely cause: "
                               f"{likely_cause(msg)}\n  last checkpoint: "
                               f"{out / RESUME}") from None
            steps = driver.steps_run
            if me == 0:
                store.flush()
                st = json.loads(Path(STATE).read_text())
                st["status"] = "finished"
                # summed over the processes that made it (a resume adds to its checkpoint's);
                # CPU time: the run's cost whatever else the machine does
                st.update(driver.spent())
                write_json(Path(STATE), st)
        finally:
            store.close()
            dog.close()
            lmp.close()
    return RunResult(out, steps, time.perf_counter() - t0, folder.h5)


def _fail(store: RunStore, me: int, driver: _Driver, msg: str, state: dict[str, Any],
          status: str = "failed") -> str:
    """Record why the run ended early (``status``: failed or interrupted) in ``state.json``
    and the HDF5 file; returns where (stage and step)."""
    names = driver.names
    stage = names[driver.stage_index] if driver.stage_index < len(names) else "end"
    try:
        step = driver.step()
    except Exception:
        step = -1
    where = f"stage {stage!r} at step {step}"
    if me == 0:
        try:
            store.flush()
        except Exception as err:  # e.g. the writer thread's last write (disk full): recorded
            msg = f"{msg}; the HDF5 file's last write failed too: {' '.join(str(err).split())}"
        path = Path(STATE)
        try:
            st = json.loads(path.read_text()) if path.exists() else dict(state)
        except (OSError, ValueError):
            st = dict(state)
        if st:  # else nothing was committed: the folder stays one to start over in
            st.update({"status": status, "error": msg, "failed_stage": stage,
                       "failed_step": step})
            if status == "failed":
                st["likely_cause"] = likely_cause(msg)
            write_json(path, st)
        with contextlib.suppress(Exception):
            store.set_attr("error", f"{where}: {msg}")
    return where


def _resume_point(out: Path, state: dict[str, Any]) -> tuple[Scene, Entry, int]:
    """The scene, the intact checkpoint to continue from and the newest generation number
    of a killed run's ``state``.

    Raises
    ------
    DamagedFileError
        When the state's config is invalid, or no checkpoint it names is intact.
    """
    try:
        scene = from_dict(state["config"])
    except ConfigError as err:
        raise DamagedFileError(f"{out / STATE}: its config is not valid: {err}") from None
    candidates = runstate.entries(out, state, len(scene.stages))
    entry, damage = runstate.usable(out, candidates)
    for bad in damage:
        logger.warning(f"lmpflow: warning: {bad}; resuming from the previous checkpoint "
                       f"{entry.path} (step {entry.step})")
    generation = max(e.generation for e in candidates)
    return resumed_scene(scene, out / entry.path), entry, generation


def _truncate(store: RunStore, entry: Entry) -> None:
    """Repair a write a kill cut short (its journal), check the HDF5 file, rewrite it in the
    current layout if it is of the earlier one, then cut its series and snapshots back to
    what they were at ``entry``."""
    store.recover()
    store.verify()
    store.upgrade()
    if entry.rows is not None and entry.snapshots is not None:
        store.truncate_to(entry.rows, entry.snapshots)
    else:  # a state file from before row counts
        store.truncate_through(entry.branch, entry.step)


def _on_root(comm: Any, fn: Any) -> None:
    """Call ``fn`` on rank 0 only and raise the refusal it raises (a damaged file, a busy or
    occupied folder, a bad input) on every rank: the others would wait at the next
    collective forever, and a rank that looked at the folder itself could find rank 0's own
    lock and fail alone."""
    err: Exception | None = None
    if comm is None or comm.Get_rank() == 0:
        try:
            fn()
        except (runstate.BusyError, FileExistsError, ConfigError) as e:  # DamagedFileError too
            err = e
    err = err if comm is None else comm.bcast(err, root=0)
    if err is not None:
        raise err
