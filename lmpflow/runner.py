"""Run a rendered deck in-process with the LAMMPS Python module.

Each block's ``run N`` is executed in chunks ``run C start S0 stop S0+N pre no post no`` (one run
as far as LAMMPS and ``fix deform`` are concerned). Between chunks the driver samples the
observables, evaluates stop conditions, writes cadence checkpoints and updates the progress bar.
Every rank executes the same commands; rank 0 alone writes files.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from . import __version__, generate, physics, session
from .config import Generate, Scene, from_dict
from .deck import (
    CHECKPOINT_DIR,
    Adaptive,
    DATA_FILE,
    RESUME_FILE,
    Block,
    Deck,
    ResumePoint,
    pair_style,
    render_deck,
    resumed_scene,
)
from .observe import (
    box_length,
    gather_contacts,
    gather_positions,
    local_contacts,
    global_values,
    series_row,
)
from .store import RunStore

STATE_FILE = "state.json"
H5_FILE = "observables.h5"

_CAUSES = (
    ("Lost atoms", "particles moved too far in one step: time step too large for the contact "
                   "stiffness, or overlaps exploded (see the dt/t_c numbers of `lmpflow info`)"),
    ("Out of range atoms", "positions became huge: unstable integration (dt, damping)"),
    ("Neighbor list overflow", "far too many neighbours: overlaps exploded or skin too large"),
    ("nan", "a NaN appeared: unstable integration (dt, damping, strain rate)"),
    ("Cannot open", "a file named in the deck is missing or not readable"),
)


class RunError(RuntimeError):
    """A run that stopped; the message names stage, step and the likely cause."""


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


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    os.replace(tmp, path)


def likely_cause(message: str) -> str:
    low = message.lower()
    for key, cause in _CAUSES:
        if key.lower() in low:
            return cause
    return "see log.lammps in the run folder"


class _Driver:
    def __init__(self, scene: Scene, deck: Deck, store: RunStore, progress: bool, lmp: Any,
                 comm: Any, state: dict[str, Any]) -> None:
        self.scene, self.deck, self.store = scene, deck, store
        self.lmp, self.comm, self.me = lmp, comm, (0 if comm is None else comm.Get_rank())
        self.progress = progress and self.me == 0
        self.names = [s.name for s in scene.stages]
        self.branch = int(state.get("branch", 0))
        self.stage_index = deck.start_index
        self.stage_done0 = 0
        self.last_ckpt = self.last_snap = -(10**18)
        self.steps_run = 0

    # -- small helpers -------------------------------------------------------------------
    def step(self) -> int:
        return int(self.lmp.get_thermo("step"))

    def bcast(self, value: Any) -> Any:
        return value if self.comm is None else self.comm.bcast(value, root=0)

    def barrier(self) -> None:
        if self.comm is not None:
            self.comm.Barrier()

    def meta(self) -> dict[str, Any]:
        """Checkpoint metadata. Collective (evaluates the pressure): every rank calls it."""
        return {"step": self.step(), "time": float(self.lmp.get_thermo("time")),
                "phi": float(self.lmp.extract_variable("lf_phi")),
                "p": float(self.lmp.extract_variable("lf_p")),
                "vsolid": self.deck.vsolid, "v0": self.deck.v0, "scene": self.scene.name,
                "lmpflow_version": __version__, "pair_style": pair_style(self.deck)}

    # -- sampling ------------------------------------------------------------------------
    def sample(self, rate: float) -> dict[str, float] | None:
        c = gather_contacts(local_contacts(self.lmp, self.scene.material), self.comm)
        every = self.scene.output.contacts_every
        snap = bool(every) and self.step() // every > self.last_snap // every  # aligned
        x = gather_positions(self.lmp) if snap else None  # collective: every rank calls it
        values = global_values(self.lmp)  # collective, also where computes are not current
        row = None
        if self.me == 0:
            assert c is not None
            row = series_row(values=values, contacts=c, material=self.scene.material,
                             d=self.scene.particles.d, v0=self.deck.v0,
                             n_atoms=int(self.lmp.get_natoms()),
                             min_contacts=self.scene.rattler_min_contacts,
                             strain_rate=rate, stage=self.stage_index, branch=self.branch)
            self.store.append(row)
            if snap:
                info = {k: row[k] for k in ("step", "time", "phi", "p", "stage", "branch")}
                self.store.add_snapshot(info, c, x, box_length(self.lmp))
        if snap:
            self.last_snap = self.step()
        return row

    # -- checkpoints -----------------------------------------------------------------------
    def checkpoint(self, rel: str, resume: ResumePoint | None) -> None:
        """write_restart to ``rel`` (atomically); with ``resume``, also the state file."""
        tmp = rel + ".tmp"
        self.lmp.command(f'write_restart "{tmp}"')
        self.barrier()
        meta = self.meta()  # collective
        if self.me == 0:
            os.replace(tmp, rel)
            _write_json(Path(rel).with_suffix(".json"), meta)
            if resume is not None:
                self.store.flush()
                _write_json(Path(STATE_FILE), {
                    "config": self.scene.to_dict(), "stage_index": resume.stage_index,
                    "steps_done": resume.steps_done, "step": meta["step"],
                    "branch": self.branch, "status": "running"})
        self.barrier()

    def cadence_checkpoint(self, force: bool = False) -> bool:
        """Write the resume checkpoint if due; True when written.

        ``write_restart`` calls ``lmp->init()``, which resets fix deform's reference box: the
        caller must start a new run segment (``start`` = now, ``pre yes``) after it.
        """
        every = self.scene.output.checkpoint_every
        s = self.step()
        if force or (every and s - self.last_ckpt >= every):
            self.checkpoint(RESUME_FILE, ResumePoint(self.stage_index,
                                                     self.stage_done0 + s - self.stage_s0))
            self.last_ckpt = s
            return True
        return False

    # -- blocks ----------------------------------------------------------------------------
    def execute(self) -> None:
        for k, block in enumerate(self.deck.blocks):
            if block.stage in self.names:
                self.stage_index = self.names.index(block.stage)
            resumed = k == 1 and self.deck.blocks[0].stage == "resume"
            self.stage_done0 = self.deck.steps_done if resumed else 0
            if block.kind == "restart" and block.stage != "resume":
                self.branch += 1
            self.lmp.commands_string(block.before)
            self.stage_s0 = self.step()
            if block.checkpoint:
                self.checkpoint(block.checkpoint, None)
                meta = self.meta()  # collective
                if self.me == 0:
                    self.store.add_checkpoint(block.stage, meta)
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
        bar = tqdm(total=s1 - s0, desc=block.stage, unit="step", disable=not self.progress,
                   dynamic_ncols=True, leave=True)
        first = True
        ad = spec.adaptive
        rate = abs(spec.strain_rate)
        state = {"p": float(self.lmp.extract_variable("lf_p")),
                 "phi": float(self.lmp.extract_variable("lf_phi"))} if ad else {}
        try:
            while self.step() < s1:
                before = self.step()
                n = min(chunk - before % chunk, s1 - before)  # samples on multiples of chunk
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
                self.lmp.command(f"run {n} start {s0} stop {s1} pre {'yes' if first else 'no'} "
                                 f"post no")
                first = False
                after = self.step()
                self.steps_run += after - before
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
                    bar.update(after - before)
                    bar.set_postfix(phi=f"{row['phi']:.4f}", p=f"{row['p']:.3g}",
                                    ek_ep=f"{row['ek_ep']:.2e}", refresh=False)
                if ad is not None:
                    state = self.bcast({"p": row["p"], "phi": row["phi"]} if row else None)
                if self.bcast(done):
                    break
                if self.cadence_checkpoint():
                    s0, first = self.step(), True  # init() reset fix deform: new segment
        finally:
            bar.close()

    @property
    def dt(self) -> float:
        return self.scene.integration.dt

    def _adapt(self, ad: "Adaptive", p: float) -> float:
        m = self.scene.material
        return physics.adaptive_rate(ad.max_inertial, self.scene.particles.d, m.density, p,
                                     m.kn, ad.rate_min, ad.rate_max)


def _check_out(out: Path) -> None:
    if (out / STATE_FILE).exists() or (out / H5_FILE).exists():
        raise FileExistsError(f"{out} already holds a run: use --resume, or another --out")


def _provenance(scene: Scene, deck: Deck, lmp: Any) -> dict[str, Any]:
    return {"config": scene.to_json(), "deck": deck.text, "lmpflow_version": __version__,
            "seed": scene.particles.seed, "stage_names": [s.name for s in scene.stages],
            "pair_style": pair_style(deck), **session.version_info(lmp)}


def run(scene: Scene | None, out: str | Path, *, resume: bool = False,
        progress: bool = True) -> RunResult:
    """Run ``scene`` into folder ``out`` (created), or continue the killed run in ``out``.

    Raises
    ------
    RunError
        When LAMMPS fails; the HDF5 file and the last checkpoint stay readable.
    """
    out = Path(out).resolve()
    comm = session.comm()
    me = 0 if comm is None else comm.Get_rank()
    state: dict[str, Any] = {}
    point = None
    if resume:
        state = json.loads((out / STATE_FILE).read_text())
        point = ResumePoint(int(state["stage_index"]), int(state["steps_done"]))
        scene = resumed_scene(from_dict(state["config"]), out / point.path)
    else:
        assert scene is not None
        _check_out(out)
    deck = render_deck(scene, point)
    store = RunStore(out / H5_FILE, scene.output.flush_every)
    if me == 0:
        first = scene.stages[0]
        # the gas first: a failed insertion leaves no half-written run folder behind
        gas = generate.gas(scene.particles, first) if (
            point is None and isinstance(first, Generate)) else None
        (out / CHECKPOINT_DIR).mkdir(parents=True, exist_ok=True)
        name = "deck.lmp" if point is None else f"deck.resume-{state['step']}.lmp"
        (out / name).write_text(deck.text)
        if point is None:
            (out / "scene.json").write_text(json.dumps(scene.to_dict(), indent=1))
        if gas is not None:
            generate.write_data(gas, scene.material.density, out / DATA_FILE)
    if comm is not None:
        comm.Barrier()
    t0 = time.perf_counter()
    with _inside(out):
        log = "log.lammps" if point is None else f"log.resume-{state['step']}.lammps"
        lmp = session.open_lammps(log)
        try:
            if me == 0:
                if point is None:
                    store.create(_provenance(scene, deck, lmp))
                else:
                    store.truncate_after(int(state["step"]))
            driver = _Driver(scene, deck, store, progress, lmp, comm, state)
            try:
                driver.execute()
            except KeyboardInterrupt:
                _fail(store, me, driver, "interrupted (Ctrl-C)", state)
                raise
            except Exception as err:  # LAMMPS raises plain Exception subclasses
                msg = str(err).strip() or type(err).__name__
                where = _fail(store, me, driver, msg, state)
                raise RunError(f"LAMMPS failed in {where}: {msg}\n  likely cause: "
                               f"{likely_cause(msg)}\n  last checkpoint: "
                               f"{out / RESUME_FILE}") from None
            steps = driver.steps_run
            if me == 0:
                store.flush()
                st = json.loads(Path(STATE_FILE).read_text())
                st["status"] = "finished"
                st["wall_seconds"] = round(float(st.get("wall_seconds", 0.0)) +
                                           time.perf_counter() - t0, 3)  # summed over resumes
                st["steps_run"] = int(st.get("steps_run", 0)) + steps
                _write_json(Path(STATE_FILE), st)
        finally:
            lmp.close()
    return RunResult(out, steps, time.perf_counter() - t0, out / H5_FILE)


def _fail(store: RunStore, me: int, driver: _Driver, msg: str, state: dict[str, Any]) -> str:
    names = driver.names
    stage = names[driver.stage_index] if driver.stage_index < len(names) else "end"
    try:
        step = driver.step()
    except Exception:
        step = -1
    where = f"stage {stage!r} at step {step}"
    if me == 0:
        store.flush()
        path = Path(STATE_FILE)
        st = json.loads(path.read_text()) if path.exists() else dict(state)
        st.update({"status": "failed", "error": msg, "failed_stage": stage, "failed_step": step,
                   "likely_cause": likely_cause(msg)})
        _write_json(path, st)
        with contextlib.suppress(Exception):
            store.set_attr("error", f"{where}: {msg}")
    return where
