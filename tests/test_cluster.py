"""Sweeps on a real Slurm cluster (issue 13 item 1), marker ``cluster`` (`make cluster`).

The one-node cluster of ``cluster/slurm.sh`` (Debian's slurm-wlm and munge) is started by the
fixture when none answers (``SLURM_CONF`` unset or ``sinfo`` failing) and stopped after; the
tests are skipped where it cannot start (no root, no apt). A scaled study runs with
``ranks = 2`` (``mpiexec -n 2`` inside each Slurm job, launched through srun) through
dask-jobqueue's SLURMCluster and as plain sbatch job arrays; both give the series of the same
study run locally on 2 ranks, bit for bit. A job cancelled mid-run (``scancel``) resumes from
its checkpoint when the study is submitted again, and nothing finished is recomputed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lmpflow.io import store
from lmpflow.studies import sweep as sw

pytestmark = pytest.mark.cluster

ROOT = Path(__file__).parents[1]
LMPFLOW = [sys.executable, "-m", "lmpflow"]
SCALED = ["particles.n=100", "stages.gas.strain_rate=3e-2", "stages.relax.max_steps=2000",
          "stages.load.strain_rate=3e-3", "stages.load.until_p=2e-3",
          "stages.load_max.until_phi=0.62", "stages.window.until_p=3e-3",
          "output.sample_every=200", "output.contacts_every=1000"]
COLUMNS = ("step", "phi", "p", "z", "ek_ep")


def _spec_file(path: Path, execution: str, rates: tuple[float, ...] = (1e-3, 3e-4),
               extra_set: tuple[str, ...] = ()) -> Path:
    sets = json.dumps(SCALED + list(extra_set))
    path.write_text(f"name = \"tiny\"\nbase = \"default\"\nset = {sets}\n"
                    "[axes]\n\"material.mu\" = [0.1]\n"
                    f"\"stages.window.strain_rate\" = {json.dumps(list(rates))}\n{execution}")
    return path


def _sinfo(env: dict[str, str]) -> bool:
    try:
        done = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True,
                              env=env, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0 and "idle" in done.stdout


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """The environment of a running Slurm cluster (started here if none answers)."""
    env = dict(os.environ)
    if env.get("SLURM_CONF") and _sinfo(env):
        yield env
        return
    folder = tmp_path_factory.mktemp("slurm")
    env.update(LMPFLOW_SLURM_DIR=str(folder), SLURM_CONF=str(folder / "slurm.conf"))
    t0 = time.time()
    up = subprocess.run([str(ROOT / "cluster" / "slurm.sh"), "start"], capture_output=True,
                        text=True, env=env, timeout=600)
    if up.returncode != 0:
        pytest.skip(f"no Slurm cluster here: {(up.stderr or up.stdout).strip()[-300:]}")
    print(f"slurm cluster up in {time.time() - t0:.1f} s")
    try:
        yield env
    finally:
        subprocess.run([str(ROOT / "cluster" / "slurm.sh"), "stop"], env=env,
                       capture_output=True, timeout=120)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The study run locally on 2 ranks: the reference."""
    root = tmp_path_factory.mktemp("local")
    spec = _spec_file(root / "s.toml", "[execution]\nranks = 2\nworkers = 1\n")
    done = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(root / "s")],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return root / "store"


def _same_as_local(store_dir: Path, local: Path) -> None:
    entries = sorted(p.name for p in local.iterdir() if p.is_dir())
    assert entries == sorted(p.name for p in store_dir.iterdir() if p.is_dir())
    for name in entries:
        a, b = store.read_series(local / name), store.read_series(store_dir / name)
        assert store.read_attrs(store_dir / name)["mpi_ranks"] == 2
        for col in COLUMNS:  # same decomposition, same arithmetic: bit for bit
            np.testing.assert_array_equal(a[col], b[col], err_msg=f"{name} {col}")


def _wait_for_queue(env: dict[str, str], timeout: float = 900) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        q = subprocess.run(["squeue", "-h", "--me"], capture_output=True, text=True, env=env)
        if q.returncode == 0 and not q.stdout.strip():
            return
        time.sleep(0.5)
    raise AssertionError("Slurm jobs did not finish in time")


def test_a_study_through_dask_jobqueue_equals_the_local_run(tmp_path, slurm, local):
    spec = _spec_file(tmp_path / "s.toml", "[execution]\nscheduler = \"dask\"\nranks = 2\n"
                      "[execution.jobqueue]\nkind = \"slurm\"\ncores = 2\nprocesses = 1\n"
                      "memory = \"2GB\"\nwalltime = \"00:30:00\"\njobs = 1\n"
                      f"log_directory = \"{tmp_path / 'logs'}\"\n")
    t0 = time.time()
    done = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, env=slurm, timeout=900)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    print(f"dask-jobqueue study: {time.time() - t0:.1f} s")
    assert "(3 of 3 jobs ok)" in done.stdout
    assert "Traceback" not in done.stderr and "distributed." not in done.stderr
    _same_as_local(tmp_path / "store", local)


def test_a_study_as_sbatch_job_arrays_equals_the_local_run(tmp_path, slurm, local):
    spec = _spec_file(tmp_path / "s.toml", "[execution]\nranks = 2\n[execution.slurm]\n"
                      "time = \"00:30:00\"\n")
    dry = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm", "--dry-run"],
                         capture_output=True, text=True, env=slurm, timeout=300)
    assert dry.returncode == 0, dry.stderr
    assert "#SBATCH --array=0-0" in dry.stdout and "#SBATCH --array=0-1" in dry.stdout
    assert "#SBATCH --ntasks=2" in dry.stdout and "#SBATCH --time=00:30:00" in dry.stdout
    assert "--dependency=afterany:" in dry.stdout and "lmpflow job" in dry.stdout
    assert not (tmp_path / "s").exists() and not (tmp_path / "store").exists()
    t0 = time.time()
    sub = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm"],
                         capture_output=True, text=True, env=slurm, timeout=300)
    assert sub.returncode == 0, sub.stderr
    assert "submitted: prepare array" in sub.stdout and "branch array" in sub.stdout
    _wait_for_queue(slurm)
    print(f"sbatch arrays study: {time.time() - t0:.1f} s")
    status = subprocess.run(LMPFLOW + ["status", str(tmp_path / "s")], capture_output=True,
                            text=True, timeout=120)
    assert "done 3, running 0, failed 0" in status.stdout, status.stdout
    _same_as_local(tmp_path / "store", local)


def test_a_cancelled_slurm_job_resumes_and_nothing_finished_is_recomputed(tmp_path, slurm):
    """The slow branch's array task is cancelled (scancel) once it has checkpointed; the
    study submitted again holds that branch only, which resumes from its checkpoint."""
    spec = _spec_file(tmp_path / "s.toml", "[execution]\nranks = 1\n", rates=(1e-3, 2e-5),
                      extra_set=("stages.window.until_p=2.6e-3", "output.checkpoint_every=2000"))
    plan = sw.expand(sw.load_spec(spec), tmp_path / "s")
    slow = next(j for j in plan.jobs.values() if j.params.get("stages.window.strain_rate") == 2e-5)
    sub = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm"],
                         capture_output=True, text=True, env=slurm, timeout=300)
    assert sub.returncode == 0, sub.stderr
    branch_array = sub.stdout.split("branch array ")[1].split(";")[0]
    deadline = time.time() + 600
    while time.time() < deadline and not (
            (slow.folder / "state.json").exists() and
            json.loads((slow.folder / "state.json").read_text()).get("step", 0) > 0 and
            (slow.folder / "checkpoints" / "last.restart").exists()):
        time.sleep(0.2)
    finished = {j.id: (j.folder / "observables.h5").stat().st_mtime
                for j in plan.jobs.values() if j is not slow and
                sw.run_status(j.folder) == "done"}
    subprocess.run(["scancel", branch_array], env=slurm, check=True)
    _wait_for_queue(slurm)
    assert sw.run_status(slow.folder) == "resume"  # killed mid-run, checkpoint on disk
    again = sw.expand(sw.load_spec(spec), tmp_path / "s")
    from lmpflow.studies import slurm as sl

    todo = [f for a in sl.arrays(again) for f in a.folders]
    assert slow.folder in todo and plan.prepares[0].folder not in todo
    assert all(sw.run_status(f) != "done" for f in todo)
    sub = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm"],
                         capture_output=True, text=True, env=slurm, timeout=300)
    assert sub.returncode == 0, sub.stderr
    _wait_for_queue(slurm)
    assert sw.run_status(slow.folder) == "done"
    assert list(slow.folder.glob("log.resume-*"))  # resumed, not started over
    for jid, mtime in finished.items():  # finished entries untouched
        assert (plan.jobs[jid].folder / "observables.h5").stat().st_mtime == mtime
    series = store.read_series(slow.folder)
    assert np.all(np.diff(series["step"]) > 0)  # no sample lost or repeated by the resume


def test_the_cluster_script_refuses_unknown_verbs():
    done = subprocess.run([str(ROOT / "cluster" / "slurm.sh"), "launch"], capture_output=True,
                          text=True)
    assert done.returncode == 2 and "usage" in done.stderr
    assert shutil.which("bash")


def _held(env: dict[str, str], script: Path) -> dict[str, str]:
    """Submit ``script`` held, read its job record (``scontrol show job``), cancel it."""
    done = subprocess.run(["sbatch", "--parsable", "--hold", str(script)], capture_output=True,
                          text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    job = done.stdout.strip().split(";")[0]
    try:
        show = subprocess.run(["scontrol", "show", "job", job, "-o"], capture_output=True,
                              text=True, env=env, timeout=60, check=True).stdout
    finally:
        subprocess.run(["scancel", job], env=env, timeout=60)
    return dict(f.split("=", 1) for f in show.split() if "=" in f)


def test_sbatch_reads_batch_scripts_as_script_options_does(tmp_path, slurm):
    """The parser lmpflow checks its #SBATCH lines with agrees with sbatch 22.05 on what made
    the issue's paths go wrong: a '#' ends the line, a backslash vanishes, quotes group and
    vanish, an unmatched quote makes sbatch refuse the script."""
    from lmpflow.studies import slurm as sl

    for i, (path, comment) in enumerate([("a#b", "plain"), ("a\\b", "x\\\\y"),
                                         ("ok+=,@", "'q#uoted'\"+x\"")]):
        script = tmp_path / f"s{i}.sh"
        script.write_text(f"#!/bin/bash\n#SBATCH --output={tmp_path}/{path}/x.out\n"
                          f"#SBATCH --comment={comment}\ntrue\n")
        want = dict(o[2:].split("=", 1) for o in sl.script_options(script.read_text()))
        job = _held(slurm, script)
        assert job["StdOut"] == want["output"] and job["Comment"] == want["comment"], job
    quote = tmp_path / "q.sh"
    quote.write_text(f"#!/bin/bash\n#SBATCH --output={tmp_path}/it's/x.out\ntrue\n")
    with pytest.raises(ValueError):
        sl.script_options(quote.read_text())
    done = subprocess.run(["sbatch", "--test-only", str(quote)], capture_output=True,
                          text=True, env=slurm, timeout=60)
    assert done.returncode != 0 and "Unmatched" in done.stderr


def test_sbatch_takes_the_generated_arrays_as_written(tmp_path, slurm):
    """The scripts of a study in a folder with unusual (allowed) characters, with options and
    a flag: sbatch --test-only accepts them and, held, writes the logs where lmpflow says."""
    from lmpflow.studies import slurm as sl

    spec = _spec_file(tmp_path / "s.toml", "[execution]\nranks = 1\n[execution.slurm]\n"
                      "time = \"00:10:00\"\nrequeue = true\npartition = \"debug\"\n")
    plan = sw.expand(sw.load_spec(spec), tmp_path / "odd+name=1,2@x" / "s")
    logs = plan.out / "slurm"
    logs.mkdir(parents=True)
    for a in sl.arrays(plan):
        script = logs / f"{a.kind}.sbatch"
        script.write_text(a.script)
        test = subprocess.run(["sbatch", "--test-only", str(script)], capture_output=True,
                              text=True, env=slurm, timeout=60)
        assert test.returncode == 0, test.stderr
        job = _held(slurm, script)
        assert Path(job["StdOut"]).parent == logs and job["Partition"] == "debug", job
        assert job["TimeLimit"] == "00:10:00" and job["Requeue"] == "1", job


def test_a_jobqueue_cluster_whose_jobs_sbatch_refuses_ends_the_sweep_with_the_reason(tmp_path,
                                                                                     slurm):
    """Before: tracebacks from Dask's event loop and a sweep waiting forever for workers."""
    from fault_log import record

    spec = _spec_file(tmp_path / "s.toml", "[execution]\nscheduler = \"dask\"\n"
                      "[execution.jobqueue]\nkind = \"slurm\"\ncores = 1\nprocesses = 1\n"
                      "memory = \"1GB\"\nwalltime = \"00:10:00\"\nqueue = \"nosuch\"\njobs = 1\n")
    t0 = time.time()
    try:
        done = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s")],
                              capture_output=True, text=True, env=slurm, timeout=180)
    except subprocess.TimeoutExpired:
        record("dask", "jobqueue jobs sbatch refuses (queue = 'nosuch')", "hang")
        raise
    ok = (done.returncode == 1 and "Traceback" not in done.stderr
          and "invalid partition" in done.stderr.lower())
    record("dask", "jobqueue jobs sbatch refuses (queue = 'nosuch')",
           "clear" if ok else "traceback" if "Traceback" in done.stderr else "unclear",
           seconds=round(time.time() - t0, 1), message=done.stderr[-300:])
    assert ok, done.stderr[-3000:]
    status = subprocess.run(LMPFLOW + ["status", str(tmp_path / "s")], capture_output=True,
                            text=True, timeout=120)
    assert "failed 1, skipped 2" in status.stdout and "refused" in status.stdout
