"""Run a rendered deck in-process with the LAMMPS Python module.

Each block's ``run N`` is executed in chunks ``run C start S0 stop S0+N pre no post no`` (one run
as far as LAMMPS and ``fix deform`` are concerned). Between chunks the driver samples the
observables, evaluates stop conditions, writes cadence checkpoints and updates the progress bar.
Where every stop condition is LAMMPS's (``fix halt``) and the plugin is loaded, a chunk holds a
batch of samples (up to the next contact snapshot or checkpoint, at most ``BATCH`` samples):
the plugin's ``fix lmpflow/sample`` records the samples inside the run, and the driver samples
the chunk's last step itself. Chunks and samples leave the trajectory bitwise unchanged.
Every rank executes the same commands; rank 0 alone writes files.

The parts of a run live beside this module: where chunks end (:mod:`.schedule`), the adaptive
rate (:mod:`.adaptive`), the watchdog (:mod:`.watchdog`), the disk guard (:mod:`.disk`), why a
run stopped (:mod:`.diagnosis`), claiming the folder (:mod:`.locking`), and the checkpoint
commit (:mod:`lmpflow.io.checkpoint`). :class:`RunHooks` are the public points at which a
caller (a test, a benchmark) sees into a run.

What stays here, over 500 lines, is the driver (the only code that runs LAMMPS's chunks,
samples and checkpoint commands) and :func:`run`, its entry with the error handling around it:
one concept, kept whole because the benchmarks time the driver's sampling by replacing its
names (``analysis/bench_core.py``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lmpflow.contacts.stats import network_stats, series_row
from lmpflow.deck.folder import install_plugin
from lmpflow.deck.render import Block, Deck, ResumePoint, RunSpec, beside, pair_style, render_deck
from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.io import checkpoint, runstate
from lmpflow.io.folder import PLUGIN, RESUME, STATE, RunFolder, generation_path
from lmpflow.io.runstate import Entry
from lmpflow.io.store import RunStore
from lmpflow.model import generate
from lmpflow.model.config import Generate, Scene
from lmpflow.simulate import schedule, session
from lmpflow.simulate.adaptive import AdaptiveRate
from lmpflow.simulate.diagnosis import RunError, RunInterrupted, likely_cause, record_failure
from lmpflow.simulate.disk import DiskFullError, DiskGuard
from lmpflow.simulate.hooks import RunHooks
from lmpflow.simulate.inputs import resolve, resumed_scene
from lmpflow.simulate.locking import check_out, discard_uncommitted, on_root, writing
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
from lmpflow.simulate.progress import StageBar
from lmpflow.simulate.schedule import BATCH
from lmpflow.simulate.signals import Interrupted, StopRequest
from lmpflow.simulate.watchdog import WATCHDOG_SECONDS, Watchdog
from lmpflow.version import __version__

__all__ = ["BATCH", "WATCHDOG_SECONDS", "DiskFullError", "RunError", "RunHooks",
           "RunInterrupted", "RunResult", "likely_cause", "run"]

logger = logging.getLogger("lmpflow.simulate.runner")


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


class _Driver:
    def __init__(self, scene: Scene, deck: Deck, store: RunStore, progress: bool, lmp: Any,
                 comm: Any, state: dict[str, Any], watchdog: Watchdog | None = None,
                 started: tuple[float, float] | None = None,
                 stop: StopRequest | None = None, hooks: RunHooks | None = None) -> None:
        self.scene, self.deck, self.store = scene, deck, store
        self.hooks = hooks if hooks is not None else RunHooks()
        self.stop = stop if stop is not None else StopRequest()
        """Set by SIGINT/SIGTERM; read after every chunk and block (:meth:`interrupt`)."""
        self.watchdog = watchdog if watchdog is not None else Watchdog(0.0, None)
        self.disk = DiskGuard(store.path.parent)  # the run folder
        self.cadence = schedule.Cadence.of(scene.output)
        self.lmp, self.comm, self.me = lmp, comm, (0 if comm is None else comm.Get_rank())
        self.progress = progress and self.me == 0
        self.names = [s.name for s in scene.stages]
        resumed: Entry | None = state.get("entry")
        self.branch = resumed.branch if resumed else 0
        self.stage_index = deck.start_index
        self.stage_done0 = 0
        self.last_ckpt = self.last_snap = schedule.NEVER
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
        snap = schedule.snapshot_due(self.step(), self.last_snap, self.cadence.contacts_every)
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
        if self.hooks.after_record is not None:
            self.hooks.after_record(row)
        return row


    def batched(self, spec: RunSpec) -> bool:
        """Whether a block's samples are taken inside its runs (:func:`schedule.samples_in_run`,
        and the plugin's sampling fix and network compute are there)."""
        return (self.hooks.in_run_samples and schedule.samples_in_run(
            self.cadence.sample_every, adaptive=spec.adaptive is not None,
            until_ek_ep=spec.until_ek_ep, stop_variable=spec.stop_variable,
            check_every=spec.check_every) and can_sample_in_run(self.lmp))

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
        return checkpoint.settle_restart(tmp, rel)

    def checkpoint_written(self, kind: str) -> None:
        if self.me == 0 and self.hooks.after_checkpoint is not None:
            self.hooks.after_checkpoint(kind, self.step())

    def stage_checkpoint(self, rel: str, stage: str) -> None:
        """A checkpoint stage: restart file, sidecar (metadata, sha256), HDF5 record."""
        sha = self.write_restart(rel)
        meta = self.meta()  # collective
        if self.me == 0:
            checkpoint.write_sidecar(rel, meta, sha)
            self.store.add_checkpoint(stage, meta)
        self.barrier()
        self.checkpoint_written("stage")

    def resume_checkpoint(self, point: ResumePoint) -> None:
        """The resume checkpoint, in the order of :mod:`lmpflow.io.runstate`: restart file and
        sidecar under a new generation, HDF5 flush, then ``state.json`` (the commit)."""
        gen = self.generation + 1
        rel = generation_path(gen)
        sha = self.write_restart(rel)
        meta = self.meta()  # collective
        if self.me == 0:
            checkpoint.write_sidecar(rel, meta, sha)
            rows, snaps = self.store.counts()
            entry = Entry(rel, sha, rows, snaps, point.stage_index, point.steps_done,
                          int(meta["step"]), self.branch, gen, self.last_snap, self.spent())
            prev = self.entry if self.entry is not None and self.entry.sha256 else None
            checkpoint.commit_resume(Path("."), self.scene.to_dict(), entry, prev)
            self.entry = entry
        self.generation = gen
        self.barrier()
        self.checkpoint_written("resume")

    def cadence_checkpoint(self, force: bool = False) -> bool:
        """Write the resume checkpoint if due; True when written.

        ``write_restart`` calls ``lmp->init()``, which resets fix deform's reference box: the
        caller must start a new run segment (``start`` = now, ``pre yes``) after it.
        """
        s = self.step()
        if force or schedule.checkpoint_due(s, self.last_ckpt, self.cadence.checkpoint_every):
            self.resume_checkpoint(ResumePoint(self.stage_index,
                                               self.stage_done0 + s - self.stage_s0, RESUME))
            self.last_ckpt = s
            return True
        return False

    # -- blocks ----------------------------------------------------------------------------
    def interrupt(self) -> None:
        """Stop on a signal, then :class:`Interrupted` (collective: rank 0's signal decides).
        Further signals are only recorded from here: the state's record is not cut short.

        Where this branch has a resume checkpoint at most ``checkpoint_every`` steps back, no
        checkpoint is written here: the resume starts from that one and runs the steps since
        again, to the uninterrupted run's trajectory bit for bit (a checkpoint is also a new
        run segment, ``pre yes``: one written off the cadence would make the resumed run
        rebuild its neighbour lists where the uninterrupted one did not, and part from it).
        Otherwise (none yet, or ``checkpoint_every = 0``) the resume checkpoint is written
        here, and the resumed run continues from it: the same statistics, not the same bits.
        """
        self.stop.settle()
        s, every, e = self.step(), self.cadence.checkpoint_every, self.entry
        exact = (e is not None and every > 0 and e.branch == self.branch
                 and 0 <= s - e.step <= every)
        if not exact and self.last_ckpt != s:
            self.cadence_checkpoint(force=True)
        note = (f"; it resumes from its checkpoint at step {e.step}, {s - e.step} steps "
                "back, and runs them again exactly" if exact and e is not None and e.step != s
                else "")
        raise Interrupted(self.bcast(self.stop.signum), note)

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
                self.last_snap = schedule.NEVER  # a branch snapshots on its own cadence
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
        # the adaptive rate (lmpflow.simulate.adaptive): chosen before every chunk
        adapt = None if spec.adaptive is None else AdaptiveRate(
            spec.adaptive, self.scene, self.lmp, self.bcast, spec.strain_rate)
        stage = self.scene.stages[self.names.index(block.stage)] if (
            block.stage in self.names) else None
        bar = StageBar(stage, block.stage, s1 - s0, self.dt, adapt is not None, self.progress)
        first = True
        rate = abs(spec.strain_rate)
        batched = self.batched(spec)
        if batched:  # after the stage's fix deform: it samples the deformed box
            self.lmp.command(sample_fix(chunk))
        pace: float | None = None  # wall seconds per step of the last chunk
        try:
            while self.step() < s1:
                self.watchdog.feed()  # the chunk, its samples and checkpoint: within the time
                before = self.step()
                samples = self.bcast(schedule.batch_samples(
                    self.watchdog.seconds, pace, chunk)) if batched else 1
                n = schedule.chunk_end(before, s1, samples, self.cadence, self.last_snap,
                                       self.last_ckpt) - before  # samples on multiples of chunk
                if adapt is not None:  # the rate for this chunk, from the last sample's p
                    n, changed = adapt.begin_chunk(n)
                    if changed:
                        s0, first = before, True  # fix deform's origin is now
                    rate = adapt.rate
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
                row = self.sample(adapt.signed if adapt is not None else spec.strain_rate)
                if row is not None and self.hooks.after_sample is not None:
                    self.hooks.after_sample(block.stage, row)
                done = after < before + n
                if spec.stop_variable and not done:
                    done = float(self.lmp.extract_variable(spec.stop_variable)) > 0.5
                if self.me == 0 and row is not None:
                    if spec.until_ek_ep is not None and row["ek_ep"] <= spec.until_ek_ep:
                        done = True
                    if adapt is not None and adapt.reached(row):
                        done = True
                    p = row["p"]
                    bar.chunk(row, after - before, done, lambda: (
                        adapt.rate_for(p) if adapt is not None else rate),
                        rate if adapt is not None else None)
                if adapt is not None:
                    adapt.follow(row)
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


def _provenance(scene: Scene, deck: Deck, lmp: Any) -> dict[str, Any]:
    return {"config": scene.to_json(), "deck": deck.text, "lmpflow_version": __version__,
            "seed": scene.particles.seed, "stage_names": [s.name for s in scene.stages],
            "pair_style": pair_style(deck), **session.version_info(lmp)}


def precheck(out: Path, resume: bool = False, redo_uncommitted: bool = False,
             under_lock: bool = False) -> None:
    """The refusals of a run into ``out`` (resolved) before any work, on rank 0
    (:func:`~lmpflow.simulate.locking.on_root`): another process writing it (BusyError, first),
    then a folder that holds a run, a user's files or cannot be written
    (:func:`~lmpflow.simulate.locking.check_out`; one killed before its first checkpoint is
    discarded under the lock with ``redo_uncommitted``). ``lmpflow run`` calls it before it
    prints the estimate, :func:`run` again before and under the writer lock."""
    if not under_lock and runstate.busy(out):
        raise runstate.BusyError(f"{out}: another process is writing this run; wait for "
                                 "it to end, or use another --out")
    if resume and under_lock and (RunFolder(out).read_state() or {}).get(
            "status") == "finished":  # another writer finished it since it was looked at
        raise ConfigError(f"{out}: the run has finished: nothing to resume")
    if not resume:
        if under_lock and redo_uncommitted and RunFolder(out).uncommitted():
            discard_uncommitted(out)
        if under_lock or not (redo_uncommitted and RunFolder(out).uncommitted()):
            check_out(out)


def run(scene: Scene | None, out: str | Path, *, resume: bool = False,
        progress: bool = True, redo_uncommitted: bool = False,
        watchdog: float = WATCHDOG_SECONDS, hooks: RunHooks | None = None) -> RunResult:
    """Run ``scene`` into folder ``out`` (created), or continue the killed run in ``out``.

    One process writes a run folder at a time (its writer lock). ``redo_uncommitted``
    starts a fresh run over the files of one killed before its first checkpoint (sweeps
    pass it for their store entries; by hand such a folder is refused). ``watchdog``: seconds
    a (de)compression may go without finishing a chunk before the run is ended with its
    stacks (:class:`~lmpflow.simulate.watchdog.Watchdog`; 0 = off). ``hooks``: callbacks
    into the run (:class:`RunHooks`).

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
        precheck(out, resume, redo_uncommitted, under_lock)

    on_root(comm, lambda: check(False))  # before any work: nothing is created
    # SIGINT/SIGTERM stop the run at a chunk's end; during the set-up at once, but for
    # several ranks (an exception on one rank alone would leave the others in a collective)
    with writing(out, comm), StopRequest(immediate=comm is None) as stop:
        on_root(comm, lambda: check(True))  # a writer may have finished meanwhile
        try:
            return _run(scene, out, resume, progress, comm, watchdog, stop, hooks)
        except Interrupted as err:  # in the set-up, before any step: nothing committed
            if not resume and RunFolder(out).uncommitted():
                RunFolder(out).discard_uncommitted()  # (serial only) so it can start again
            then = (f"resume with: lmpflow run --resume --out {out}" if resume else
                    "nothing to resume: start it again")
            raise RunInterrupted(f"{err} before its first step\n  {then}",
                                 err.exit_code) from None


def _run(scene: Scene | None, out: Path, resume: bool, progress: bool, comm: Any,
         watchdog: float, stop: StopRequest, hooks: RunHooks | None = None) -> RunResult:
    me = 0 if comm is None else comm.Get_rank()
    state: dict[str, Any] = {}
    resumed: dict[str, Any] = {}
    point = None
    if resume:
        state = runstate.read_state(out)
        scene, entry, generation = checkpoint.resume_point(out, state)
        scene = resumed_scene(scene, out / entry.path)
        point = ResumePoint(entry.stage_index, entry.steps_done, entry.path)
        resumed = {"entry": entry, "generation": generation}
    assert scene is not None
    inputs = beside(resolve(scene), PLUGIN)  # the deck loads the plugin's copy in the folder
    deck = render_deck(scene, inputs, point)
    folder = RunFolder(out)
    resumed_at = None if point is None else resumed["entry"].step
    # serial: full buffers are written in a thread while LAMMPS runs (it releases the
    # interpreter); on several ranks the other core is busy
    store = RunStore(folder.h5, scene.output.flush_every, background=comm is None)
    if point is not None:  # before anything is written: the series ends at the checkpoint
        on_root(comm, lambda: checkpoint.rewind(store, resumed["entry"]))
    if me == 0:
        first = scene.stages[0]
        # the gas first: a failed insertion leaves no half-written run folder behind
        gas = generate.gas(scene.particles, first, progress=progress) if (
            point is None and isinstance(first, Generate)) else None
        folder.checkpoints.mkdir(parents=True, exist_ok=True)
        folder.deck(resumed_at).write_text(deck.text)
        install_plugin(inputs, out)  # what the deck reads beside it: the folder runs anywhere
        if point is None:
            folder.scene.write_text(json.dumps(scene.to_dict(), indent=1))
        if gas is not None:
            generate.write_data(gas, scene.material.density, folder.data)
    if comm is not None:
        comm.Barrier()
    t0, c0 = time.perf_counter(), time.process_time()
    with _inside(out):
        lmp = session.open_lammps(folder.log(resumed_at).name)
        dog = Watchdog(watchdog, folder.watchdog(me))
        try:
            if me == 0 and point is None:
                store.create(_provenance(scene, deck, lmp))
            driver = _Driver(scene, deck, store, progress, lmp, comm, resumed, dog,
                             started=(t0, c0), stop=stop, hooks=hooks)  # cost from LAMMPS' start
            try:
                driver.execute()
            except Interrupted as err:  # at a chunk's end (its resume checkpoint committed)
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
                # summed over the processes that made it (a resume adds to its checkpoint's);
                # CPU time: the run's cost whatever else the machine does
                checkpoint.mark_finished(Path(STATE), driver.spent())
        finally:
            store.close()
            dog.close()
            lmp.close()
    return RunResult(out, steps, time.perf_counter() - t0, folder.h5)


def _fail(store: RunStore, me: int, driver: _Driver, msg: str, state: dict[str, Any],
          status: str = "failed") -> str:
    """:func:`record_failure` at the driver's stage and step; returns where."""
    names = driver.names
    stage = names[driver.stage_index] if driver.stage_index < len(names) else "end"
    try:
        step = driver.step()
    except Exception:
        step = -1
    return record_failure(store, me, stage, step, msg, state, status)
