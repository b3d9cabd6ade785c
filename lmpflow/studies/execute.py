"""Running a sweep's jobs: each an ``lmpflow run`` process on the machine that runs it
(:func:`execute_job`), on a local thread pool or a Dask cluster (:func:`executor`); prepares
first, each branch as soon as its prepare is done (:func:`run_sweep`), the record written at
every job's end. A crash or a kill fails that job only; a signal to the sweep stops its runs
at their next checkpoint (:mod:`lmpflow.studies.stopping`).
"""

from __future__ import annotations

import contextlib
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
from lmpflow.io.folder import RunFolder, write_json
from lmpflow.simulate import session
from lmpflow.studies import stopping
from lmpflow.studies.jobs import Job, Sweep, format_duration, read_state, run_status, save

log = logging.getLogger("lmpflow.studies.sweep")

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
    st = read_state(job.folder)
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
            log.info(_progress_line(sw, t0, job, busy_counts(
                running, local, int(sw.execution["workers"]))))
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


def busy_counts(running: dict[Future, Job], local: bool, workers: int) -> tuple[int, int]:
    """(jobs a worker runs now, jobs submitted and waiting for one) among ``running``: a
    local pool's futures say when a worker took them; a Dask cluster's do not, so there at
    most ``workers`` of them run."""
    live = [f for f in running if not f.done()]
    now = sum(f.running() for f in live) if local else min(len(live), workers)
    return now, len(live) - now


def _progress_line(sw: Sweep, t0: float, job: Job, busy: tuple[int, int] | None = None
                   ) -> str:
    """One line per finished job: what it did, the counts and the ETA. ``busy``: (running,
    queued) from :func:`busy_counts`; a job submitted but waiting for a worker counts as pending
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
            f"pending {count['pending'] + count['resume']} | ETA {format_duration(eta)}")
