"""Parameter studies: expand a sweep file into runs that share content-addressed stages.

A sweep file (TOML)::

    name = "friction"
    base = "default"                 # a shipped config name, or a path (relative to the file)
    set = ["particles.n=500"]        # overrides of the base, for every run
    mode = "product"                 # or "zip": axes as parallel lists
    reuse_prepared = []              # material/particle keys that may change after the
                                     # prepared packing (the p_z checkpoint) without
                                     # re-preparing it
    [axes]
    "material.mu" = [0.0001, 0.1, 1.0]
    [execution]
    workers = 2                      # local pool: default cores // ranks
    ranks = 1                        # MPI ranks per run (mpiexec -n ranks)
    scheduler = "local"              # or "dask": address = "tcp://..." or [execution.jobqueue]
    watchdog = 3600                  # s a run may go without progress (lmpflow run --watchdog)

Each run's scene is cut at its last ``restart`` stage. The *prepare* stage group (everything
before it: gas, compression to p_z, checkpoint, further loading) has identity
``sha256(version, material, particles, integration, output, stages)``; the *branch* (the
restart and what follows) has ``sha256(prepare id, its material/integration/output, its
stages)``. Both live in ``STORE/<id>`` (default ``STORE`` = ``store/`` beside ``DIR``, shared
by the studies run there; ``DIR/runs/<id>`` are links to the study's branches): an identity
whose folder
holds a finished run is not recomputed; an unfinished one is resumed from its last
checkpoint. A change of a key listed in ``reuse_prepared`` is applied to the branch only, so
the branch starts from the packing prepared with the base value (the chapter does this for
gamma_n and gamma_t, and re-prepares for mu and k_t); a stage key such as
``stages.window.strain_rate`` only ever changes the branch.

Every run is a separate process (``lmpflow run``), so a LAMMPS crash or a kill fails that run
only: it is recorded with its reason in ``DIR/sweep.json`` and the others go on.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.io import runstate
from lmpflow.io.folder import RunFolder, SweepFolder, checkpoint, write_json
from lmpflow.io.tables import seed_note
from lmpflow.model.config import apply_overrides, from_dict, read_raw, typed
from lmpflow.model.estimate import stage_steps
from lmpflow.simulate import session
from lmpflow.simulate.inputs import check_restarts
from lmpflow.studies import record, stopping
from lmpflow.studies import spec as spec_model
from lmpflow.studies.spec import SweepSpec
from lmpflow.version import IDENTITY_VERSION, __version__

log = logging.getLogger("lmpflow.studies.sweep")

ATOM_STEPS_PER_SECOND = 5.0e6
"""Serial throughput used for cost estimates (measured: 10.4k steps/s at N = 500)."""


@dataclass
class Job:
    """One process to run: a prepare stage group or a branch."""

    id: str
    kind: str  # "prepare" | "branch"
    folder: Path
    scene: dict[str, Any]
    params: dict[str, Any]
    parent: str | None = None
    est_steps: float = 0.0
    status: str = "pending"  # pending, cached, resume, running, done, failed, skipped
    reason: str = ""
    wall: float = 0.0
    children: list[str] = field(default_factory=list)

    @property
    def est_seconds(self) -> float:
        return self.est_steps * self.scene["particles"]["n"] / ATOM_STEPS_PER_SECOND


@dataclass
class Sweep:
    name: str
    out: Path
    jobs: dict[str, Job]
    execution: dict[str, Any]
    leaves: list[str]
    store: Path | None = None
    """Where its prepares and branches live (shared by the studies that name it)."""

    @property
    def prepares(self) -> list[Job]:
        return [j for j in self.jobs.values() if j.kind == "prepare"]

    @property
    def roots(self) -> list[Job]:
        """The jobs that wait for none: the prepares, and the branches of a base that starts
        from a restart file."""
        return [j for j in self.jobs.values() if j.parent is None]


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def _key_in(key: str, keys: list[str]) -> bool:
    return any(key == k or key.startswith(k + ".") for k in keys)


def _combinations(axes: dict[str, list[Any]], mode: str) -> list[dict[str, Any]]:
    keys = list(axes)
    if not keys:
        return [{}]
    if mode == "zip":
        lengths = {k: len(v) for k, v in axes.items()}
        if len(set(lengths.values())) != 1:
            raise ConfigError(f"sweep mode = 'zip': axes have different lengths {lengths}")
        return [dict(zip(keys, vals)) for vals in zip(*axes.values())]
    if mode != "product":
        raise ConfigError(f"sweep mode = {mode!r}: allowed 'product', 'zip'")
    return [dict(zip(keys, vals)) for vals in itertools.product(*axes.values())]


def estimate_steps(scene: dict[str, Any], phi0: float | None = None) -> float:
    """Rough step count of a scene (for --dry-run and the ETA): the cost model's,
    :func:`lmpflow.model.estimate.stage_steps`."""
    return stage_steps(scene, phi0)[0]


def load_spec(path: str | Path) -> SweepSpec:
    """Read a sweep TOML (a path, or a shipped name from ``inputs/sweeps``), validated."""
    return spec_model.load(path)


def expand(spec: SweepSpec | dict[str, Any], out: str | Path,
           store: str | Path | None = None) -> Sweep:
    """All jobs of a sweep, validated before any work starts (ConfigError on bad input).

    Prepares and branches live in ``store`` (default: ``store/`` beside ``out``), so that
    studies run into sibling folders share them; ``out/runs`` links to the branches.
    """
    spec = spec_model.parse(spec)
    check_path("--out", out)
    out = Path(out).resolve()
    store = Path(store).resolve() if store else out.parent / "store"
    check_path("--store", store)
    base_ref = spec.base
    beside = Path(spec.folder) / base_ref  # a path relative to the sweep file
    base = read_raw(beside if beside.exists() else base_ref)
    common = typed(spec.set)
    axes = {k: (v if isinstance(v, list) else [v]) for k, v in spec.axes.items()}
    reuse = list(spec.reuse_prepared)
    execution = spec.execution.resolved(os.cpu_count() or 1)
    jobs: dict[str, Job] = {}
    leaves: list[str] = []
    for combo in _combinations(axes, spec.mode):
        overrides = common + list(combo.items())
        prep_overrides = common + [(k, v) for k, v in combo.items() if not _key_in(k, reuse)]
        leaf_raw = apply_overrides(base, overrides)
        prep_raw = apply_overrides(base, prep_overrides)
        # the whole scene must be valid, also against the restart files it reads, before
        # any work
        check_restarts(from_dict(leaf_raw))
        from_dict(prep_raw)
        stages = leaf_raw["stages"]
        cut = max((i for i, s in enumerate(stages) if s["type"] == "restart"), default=None)
        if cut is None:
            raise ConfigError(f"sweep base {base_ref!r}: needs a restart stage (the branch "
                              "point); found stages "
                              f"{[s.get('name', s['type']) for s in stages]}")
        restart = stages[cut]
        prep_scene = {k: v for k, v in prep_raw.items() if k != "stages"}
        prep_scene["stages"] = prep_raw["stages"][:cut]
        prep_scene["name"] = f"{spec.name}-prepare"
        pid: str | None = None  # a base that starts from a restart file prepares nothing
        if cut > 0:
            pid = _digest({"v": IDENTITY_VERSION,
                           **{k: v for k, v in prep_scene.items() if k != "name"}})
        if pid is not None and pid not in jobs:
            prep_names = {st.get("name") for st in prep_scene["stages"]}
            jobs[pid] = Job(pid, "prepare", store / pid, prep_scene,
                            {k: v for k, v in combo.items() if not _key_in(k, reuse) and (
                                not k.startswith("stages.") or k.split(".")[1] in prep_names)})
            jobs[pid].est_steps = estimate_steps(prep_scene)
        branch_stages = [{"type": "restart", "name": restart["name"],
                          "path": str(store / str(pid) / checkpoint(restart["checkpoint"]))
                          if restart.get("checkpoint") else restart["path"]}]
        branch_stages += stages[cut + 1:]
        leaf_scene = {k: v for k, v in leaf_raw.items() if k != "stages"}
        leaf_scene["stages"] = branch_stages
        source = {} if pid is not None else {"v": IDENTITY_VERSION,
                                             "source": _restart_identity(restart["path"])}
        bid = _digest({"parent": pid, **{k: v for k, v in leaf_scene.items()
                                         if k not in ("name", "stages")},
                       "stages": stages[cut + 1:], "checkpoint": restart.get("checkpoint"),
                       **source})
        leaf_scene["name"] = f"{spec.name}-{bid[:8]}"
        if bid not in jobs:
            phi_start = (stage_steps(prep_scene)[1].get(restart.get("checkpoint"))
                         if pid is not None else _restart_phi(restart["path"]))
            jobs[bid] = Job(bid, "branch", store / bid, leaf_scene, combo, parent=pid,
                            est_steps=estimate_steps(leaf_scene, phi_start))
            if pid is not None:
                jobs[pid].children.append(bid)
            leaves.append(bid)
    check_scheduler(execution)
    sw = Sweep(spec.name, out, jobs, execution, leaves, store)
    refresh_status(sw)
    return sw


def _restart_identity(path: str) -> dict[str, Any]:
    """What names the restart file a base scene starts from in its branches' identity: its
    absolute path and content (the sha256 of its lmpflow sidecar, else of the file), so a
    file rewritten in place is a new starting point."""
    try:
        sha = runstate.restart_metadata(path).get("sha256")
    except (OSError, ConfigError):
        sha = None
    if not isinstance(sha, str):
        try:
            sha = runstate.sha256(path)
        except OSError as err:
            raise ConfigError(f"sweep base: restart path = {path!r}: cannot be read "
                              f"({err.strerror or err}); allowed: an existing restart "
                              "file") from None
    return {"path": str(Path(path).resolve()), "sha256": sha}


def _restart_phi(path: str) -> float | None:
    """phi of a restart file from its lmpflow sidecar, None if unknown."""
    try:
        return float(runstate.restart_metadata(path)["phi"])
    except (OSError, ConfigError, KeyError, TypeError, ValueError):
        return None


ADDRESS_TIMEOUT = 5.0
"""Seconds a Dask scheduler's address has to accept a connection (Dask's own: 30)."""


def check_scheduler(execution: dict[str, Any]) -> None:
    """ConfigError, before any work, when ``execution.address`` names no Dask scheduler that
    accepts a connection within :data:`ADDRESS_TIMEOUT` (``tcp://``, ``tls://`` or
    ``host:port``; other protocols are left to Dask)."""
    address = execution.get("address")
    if execution.get("scheduler") != "dask" or not address:
        return
    scheme, sep, rest = str(address).rpartition("://")
    if scheme not in ("", "tcp", "tls"):
        return
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"execution.address = {address!r}: allowed tcp://HOST:PORT (the "
                          "address `dask scheduler` prints)")
    try:
        socket.create_connection((host, int(port)), timeout=ADDRESS_TIMEOUT).close()
    except OSError as err:
        why = (f"no answer within {ADDRESS_TIMEOUT:g} s" if isinstance(err, TimeoutError)
               else err.strerror or str(err))
        raise ConfigError(f"execution.address = {address!r}: no Dask scheduler there ({why});"
                          " allowed: the address of a running scheduler") from None


NAME_MAX = 255
"""Bytes of one path component on Linux file systems (ext4, xfs, btrfs, tmpfs, NFS)."""
PATH_MAX = 4096


def check_path(option: str, path: str | Path) -> None:
    """ConfigError naming ``option`` when ``path`` cannot be a folder here: a component
    longer than :data:`NAME_MAX` bytes (the store's entries add ``/<16 hex>/checkpoints/...``
    below it), the whole longer than :data:`PATH_MAX`, or a NUL byte."""
    text = str(path)
    if "\0" in text:
        raise ConfigError(f"{option} {text!r}: holds a NUL byte; allowed: a path without it")
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            raise ConfigError(f"{option} {text[:60]}...: a path component of {size} bytes "
                              f"({part[:20]}...); allowed: at most {NAME_MAX} bytes each")
    if len(os.fsencode(text)) > PATH_MAX - 200:  # room for the store's own names below it
        raise ConfigError(f"{option}: a path of {len(os.fsencode(text))} bytes; allowed: at "
                          f"most {PATH_MAX - 200}")


def _state(folder: Path) -> dict[str, Any] | None:
    """The run's state file; a damaged one reads as an unfinished run (its resume then
    fails with a message naming the file, recorded as the job's reason)."""
    return RunFolder(folder).read_state()


def run_status(folder: Path, state: dict[str, Any] | None = None) -> str:
    """'done', 'resume' (interrupted or failed run with a state file), or 'pending'."""
    state = _state(folder) if state is None else state
    if state is None:
        return "pending"
    return "done" if state.get("status") == "finished" else "resume"


def refresh_status(sw: Sweep) -> None:
    """Set each job's status (and, when finished, its wall time) from its folder."""
    for j in sw.jobs.values():
        state = _state(j.folder)
        s = run_status(j.folder, state)
        j.status = "cached" if s == "done" else s
        if state is not None and s == "done":  # the wall time it took when it ran
            j.wall = float(state.get("wall_seconds", 0.0))


def tree(sw: Sweep) -> str:
    """The stage tree with cache state and estimated cost (``--dry-run``)."""
    lines = [f"sweep {sw.name!r} -> {sw.out}"]
    todo = 0.0
    for p in sw.roots:
        if p.kind == "branch":  # its base starts from a restart file
            lines.append(f"branch {p.id}  {_params(p.params)}  [{p.status}]  "
                         f"~{p.est_steps:.3g} steps, ~{_dur(p.est_seconds)}  (from "
                         f"{p.scene['stages'][0]['path']})")
        else:
            lines.append(f"prepare {p.id}  {_params(p.params)}  [{p.status}]  "
                         f"~{p.est_steps:.3g} steps, ~{_dur(p.est_seconds)}")
        todo += p.est_seconds if p.status != "cached" else 0.0
        for cid in p.children:
            c = sw.jobs[cid]
            lines.append(f"  └─ branch {c.id}  {_params(c.params)}  [{c.status}]  "
                         f"~{c.est_steps:.3g} steps, ~{_dur(c.est_seconds)}")
            todo += c.est_seconds if c.status != "cached" else 0.0
    n = {s: sum(j.status == s for j in sw.jobs.values()) for s in ("cached", "resume", "pending")}
    workers = int(sw.execution["workers"])
    lines.append(f"{len(sw.jobs)} jobs: {n['cached']} cached, {n['resume']} to resume, "
                 f"{n['pending']} to run; estimated {_dur(todo)} of CPU, "
                 f"~{_dur(todo / workers)} on {workers} worker{'s' * (workers != 1)}")
    lines.append(f"seeds: {seed_note(leaf_seeds(sw))}")
    if sw.store is not None:
        lines.append(f"store {sw.store}" + ("" if sw.store.exists() else
                                              " (a new folder: created when the sweep runs)"))
    return "\n".join(lines)


def leaf_seeds(sw: Sweep) -> list[tuple[str, int]]:
    """(parameter point, seed) of each branch: its parameters but the seed, and its scene's
    ``particles.seed``."""
    out = []
    for jid in sw.leaves:
        j = sw.jobs[jid]
        point = json.dumps({k: v for k, v in j.params.items() if k != "particles.seed"},
                           sort_keys=True, default=str)
        out.append((point, int(j.scene.get("particles", {}).get("seed", 1))))
    return out


def _params(p: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "(base)"


def _dur(s: float) -> str:
    return f"{s / 3600:.1f} h" if s > 5400 else f"{s / 60:.1f} min" if s > 90 else f"{s:.0f} s"


def command(folder: Path, ranks: int, resume: bool, watchdog: float | None = None
            ) -> list[str]:
    """The process that runs (or resumes) the store entry ``folder``; a fresh run starts over
    the files of a writer killed before its first checkpoint."""
    exe = [sys.executable, "-m", "lmpflow", "run"] + (
        [] if watchdog is None else ["--watchdog", repr(float(watchdog))])
    if resume:
        args = exe + ["--resume", str(folder), "--no-progress"]
    else:
        args = exe + [str(RunFolder(folder).job_scene), "--out", str(folder),
                      "--no-progress", "--redo-uncommitted"]
    return session.mpiexec(ranks) + args if ranks > 1 else args


def execute_command(args: list[str]) -> tuple[int, str]:
    """Run one process; (return code, tail of its stderr)."""
    proc = subprocess.run(args, capture_output=True, text=True)
    return proc.returncode, "\n".join(proc.stderr.strip().splitlines()[-6:])


MAX_WAITS = 20


def execute_job(folder: str, ranks: int, watchdog: float | None = None,
                runs: stopping.Runs | None = None) -> tuple[int, str]:
    """Run, resume or reuse the store entry ``folder`` (what every executor calls, on the
    machine that runs it): a finished entry is reused; one that another process is writing
    (a second sweep on the same store) is waited for, then looked at again. With ``runs``
    (a local sweep) the process is one of them, stopped with the sweep."""
    path = Path(folder)
    rc, err = 0, ""
    for _ in range(MAX_WAITS):
        status = run_status(path)
        if status == "done":
            return 0, ""
        args = command(path, ranks, status == "resume", watchdog)
        rc, err = execute_command(args) if runs is None else runs.run(args)
        if runs is not None and runs.signum is not None:
            return rc, err  # stopped: no second try
        if rc == runstate.BUSY_EXIT:
            runstate.wait_for_writer(path)
        elif not (rc == 2 and run_status(path) != status):  # 2: refused, before any work,
            return rc, err  # a folder another writer moved on since it was looked at
    return rc, err


def _reason(job: Job, rc: int, err: str) -> str:
    stalled = RunFolder(job.folder).stalled()
    if stalled:
        return f"no progress within the watchdog's time: stacks in {stalled[0]}"
    st = _state(job.folder)
    if st is not None and st.get("error"):
        return f"{st.get('failed_stage')} at step {st.get('failed_step')}: {st['error']}"
    return f"exit code {rc}: {err}" if err else f"exit code {rc}"


@dataclass
class Pool:
    """Where the jobs run: a ``concurrent.futures`` executor, and what stops it from running
    any (``problem()``: a dask-jobqueue cluster whose every job the scheduler refused)."""

    executor: Executor
    refused: list[str] = field(default_factory=list)
    workers: Any = None
    """The Dask client of a jobqueue cluster (its workers are counted), else None."""

    def problem(self) -> str | None:
        """Why no job can run, or None: every cluster job refused and no worker came up."""
        if not self.refused or (self.workers is not None and
                                self.workers.scheduler_info().get("workers")):
            return None
        return f"the cluster's jobs were refused: {self.refused[-1]}"


def _submit_error(err: BaseException) -> str:
    """The scheduler's own words from dask-jobqueue's RuntimeError (its stderr), one line."""
    text = str(err)
    tail = text.split("stderr:", 1)[1] if "stderr:" in text else text
    lines = [ln.strip() for ln in tail.splitlines() if ln.strip()]
    return "; ".join(lines[-2:]) or type(err).__name__


def _watched(job_cls: type, refused: list[str]) -> type:
    """``job_cls`` whose start records a refused submission in ``refused`` instead of
    raising it into Dask's event loop (where it is logged as a traceback and the cluster
    waits for the worker forever)."""

    class Watched(job_cls):
        async def start(self) -> None:
            try:
                await super().start()
            except Exception as err:  # sbatch (or qsub) refused the job
                refused.append(_submit_error(err))
                # Dask's bookkeeping asserts a started job runs; this one has no job id,
                # so closing it cancels nothing
                from distributed.core import Status

                self.status = Status.running

    Watched.__name__ = job_cls.__name__
    return Watched


@contextlib.contextmanager
def executor(execution: dict[str, Any]) -> Iterator[Pool]:
    """The jobs' :class:`Pool`: a thread pool of ``workers`` (each job is its own ``lmpflow
    run`` process), or a Dask cluster's executor (``Client.get_executor``): a running
    scheduler at ``address``, a dask-jobqueue cluster (``jobqueue``), or a local one.
    Shut down on leaving, the Dask client and cluster closed."""
    if execution["scheduler"] != "dask":
        with ThreadPoolExecutor(int(execution["workers"])) as pool:
            yield Pool(pool)
        return
    from dask.distributed import Client, LocalCluster

    for name in ("distributed", "dask_jobqueue"):  # their INFO lines drown progress
        logging.getLogger(name).setLevel(logging.WARNING)
    cluster: Any = None
    refused: list[str] = []
    jq = execution.get("jobqueue")
    if execution.get("address"):
        client = Client(execution["address"], timeout=ADDRESS_TIMEOUT * 2)
    else:
        if jq:
            import dask_jobqueue

            jq = dict(jq)
            kind = jq.pop("kind", "slurm").lower()
            jobs = int(jq.pop("jobs", 1))
            cls = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[kind]
            watched: Any = _watched(getattr(cls, "job_cls"), refused)
            cluster = cls(job_cls=watched, **jq)
            cluster.scale(jobs=jobs)
        else:
            cluster = LocalCluster(n_workers=int(execution["workers"]), threads_per_worker=1,
                                   processes=True, dashboard_address=None)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    try:  # a job is a side effect: never deduplicated
        yield Pool(client.get_executor(pure=False), refused, client if jq else None)
    finally:
        # every result is in: comms closing while the workers' jobs end are no news
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        client.close()
        if cluster is not None:
            cluster.close()


def link_branch(link: Path, folder: Path) -> None:
    """``link`` -> ``folder`` (relative). A link left dangling by a killed sweep (its target
    not yet created) or pointing elsewhere is replaced; a real folder there is left alone."""
    target = os.path.relpath(folder, link.parent)
    if link.is_symlink() and os.readlink(link) != target:
        link.unlink()
    if not link.is_symlink() and not link.exists():
        with contextlib.suppress(FileExistsError):  # another sweep made it meanwhile
            link.symlink_to(target)


def lay_out(sw: Sweep) -> None:
    """The study folder, its links to the branches, and each job's scene file in the store
    (what a job's process reads: ``lmpflow run STORE/<id>.json``)."""
    if sw.store is not None and not sw.store.exists():  # said once, where it appears
        log.info(f"[{sw.name}] created the store {sw.store}: the runs of this study live "
                 f"there (shared by the studies that use it; --store DIR to choose), "
                 f"{sw.out}/runs links to them")
    sw.out.mkdir(parents=True, exist_ok=True)
    (sw.out / "runs").mkdir(exist_ok=True)
    for j in sw.jobs.values():
        j.folder.parent.mkdir(parents=True, exist_ok=True)
        if j.kind == "branch":  # the study's own view of its branches
            link_branch(sw.out / "runs" / j.id, j.folder)
        if j.status != "cached":  # atomically: another sweep may be reading it
            write_json(RunFolder(j.folder).job_scene, j.scene)


def run_sweep(sw: Sweep, progress: bool = True) -> Sweep:
    """Run every job not cached: prepares first, each branch as soon as its prepare is done.
    The jobs run on the executor; their results are taken here, in this thread, as they come
    (a Dask future's callback would run on the client's event loop)."""
    lay_out(sw)
    ranks = int(sw.execution.get("ranks", 1))
    watchdog = sw.execution.get("watchdog")
    t0 = time.time()
    running: dict[Future, Job] = {}
    local = sw.execution["scheduler"] != "dask"
    runs = stopping.Runs() if local else None  # a local sweep's processes: stopped with it

    def start(job: Job) -> None:
        if job.status == "cached":
            finished(job, None)
            return
        job.status = "running"
        job.wall = time.time()
        extra = (runs,) if runs is not None else ()
        running[pool.executor.submit(execute_job, str(job.folder), ranks, watchdog,
                                     *extra)] = job

    def finished(job: Job, fut: Future | None) -> None:
        stopped = runs is not None and runs.signum is not None
        if fut is not None:
            try:
                rc, err = fut.result()
            except Exception as e:
                rc, err = -1, repr(e)
            job.wall = time.time() - job.wall
            job.status = "done" if rc == 0 and run_status(job.folder) == "done" else "failed"
            if job.status == "failed" and stopped:
                name = signal.Signals(runs.signum).name  # type: ignore[union-attr, arg-type]
                job.status = "interrupted"
                job.reason = (f"stopped by {name} to the sweep: resumes from its last "
                              "checkpoint when the sweep runs again")
            elif job.status == "failed":
                job.reason = _reason(job, rc, err)
        save(sw)
        if progress:
            log.info(_progress_line(sw, t0, job, _busy(running, local,
                                                        int(sw.execution["workers"]))))
        for cid in job.children:
            child = sw.jobs[cid]
            if stopped:
                continue  # nothing starts once the sweep is stopped: they stay pending
            if job.status in ("done", "cached"):
                start(child)
            else:
                child.status, child.reason = "skipped", f"prepare {job.id} failed"

    signals = stopping.stop_on_signals(runs) if runs is not None else contextlib.nullcontext()
    with signals, executor(sw.execution) as pool:
        for p in sw.roots:
            start(p)
        while running:  # a timeout keeps Ctrl-C responsive
            done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in done:
                finished(running.pop(fut), fut)
            if runs is not None:
                runs.overdue()
            why = pool.problem()
            if why:  # nothing will ever run: the sweep ends with the reason
                for fut, job in list(running.items()):
                    fut.cancel()
                    job.status, job.reason = "failed", why
                    job.wall = time.time() - job.wall
                    for cid in job.children:
                        sw.jobs[cid].status = "skipped"
                        sw.jobs[cid].reason = f"prepare {job.id} failed"
                running.clear()
    save(sw)
    if runs is not None and runs.signum is not None:
        stopped = [j for j in sw.jobs.values() if j.status == "interrupted"]
        log.warning(f"[{sw.name}] stopped by {signal.Signals(runs.signum).name}: "
                    f"{len(stopped)} runs interrupted, "
                    f"{sum(j.status == 'pending' for j in sw.jobs.values())} not started; "
                    f"`lmpflow status {sw.out}` shows each; the same sweep run again "
                    "resumes them")
        raise stopping.Interrupted(runs.signum)
    return sw


def _busy(running: dict[Future, Job], local: bool, workers: int) -> tuple[int, int]:
    """(jobs a worker runs now, jobs submitted and waiting for one) among ``running``: a
    local pool's futures say when a worker took them; a Dask cluster's do not, so there at
    most ``workers`` of them run."""
    live = [f for f in running if not f.done()]
    now = sum(f.running() for f in live) if local else min(len(live), workers)
    return now, len(live) - now


def _progress_line(sw: Sweep, t0: float, job: Job, busy: tuple[int, int] | None = None
                   ) -> str:
    """One line per finished job: what it did, the counts and the ETA. ``busy``: (running,
    queued) from :func:`_busy`; a job submitted but waiting for a worker counts as pending
    (default: every submitted one runs)."""
    count = {s: sum(j.status == s for j in sw.jobs.values())
             for s in ("done", "running", "failed", "cached", "pending", "resume", "skipped")}
    if busy is not None:
        count["running"], queued = busy
        count["pending"] += queued
    done_cost = sum(j.est_seconds for j in sw.jobs.values() if j.status == "done")
    left = sum(j.est_seconds for j in sw.jobs.values()
               if j.status in ("running", "pending", "resume"))
    elapsed = time.time() - t0
    eta = left * elapsed / done_cost if done_cost > 0 else left / int(sw.execution["workers"])
    extra = f" ({job.reason})" if job.status == "failed" else ""
    return (f"[{sw.name}] {job.kind} {job.id[:8]} {job.status}{extra} | done {count['done']}, "
            f"active {count['running']}, failed {count['failed']}, cached {count['cached']}, "
            f"pending {count['pending'] + count['resume']} | ETA {_dur(eta)}")


def save(sw: Sweep) -> None:
    """Write ``sweep.json`` (each job's status, wall time and reason), atomically."""
    data = {"name": sw.name, "lmpflow_version": __version__, "execution": sw.execution,
            "leaves": sw.leaves,
            "jobs": {j.id: {"kind": j.kind, "folder": os.path.relpath(j.folder, sw.out),
                            "params": j.params, "parent": j.parent, "status": j.status,
                            "reason": j.reason, "wall_seconds": round(j.wall, 2)
                            if j.status in ("done", "failed", "cached") else None,
                            "est_steps": j.est_steps}
                     for j in sw.jobs.values()}}
    folder = SweepFolder(sw.out)
    rec = record.validate(data, folder.record)  # what status reads back, checked as written
    folder.write(rec.model_dump())  # atomic: two sweeps into one folder, one whole wins


def leaf_folders(sweep_dir: str | Path) -> list[Path]:
    """Finished branch runs of a sweep folder (from its sweep.json)."""
    sweep_dir = Path(sweep_dir)
    rec = record.read(sweep_dir)
    out = []
    for jid in rec.leaves:
        folder = sweep_dir / rec.jobs[jid].folder
        if run_status(folder) == "done":
            out.append(folder)
    return out


def unfinished_leaves(sweep_dir: str | Path) -> list[Path]:
    """Branch runs of a sweep folder that have not finished (the ones :func:`leaf_folders`
    leaves out)."""
    sweep_dir = Path(sweep_dir)
    rec = record.read(sweep_dir)
    return [sweep_dir / rec.jobs[jid].folder for jid in rec.leaves
            if run_status(sweep_dir / rec.jobs[jid].folder) != "done"]
