"""Sweeps: identities and cache, branch = uninterrupted run, isolation of a killed run, Dask."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from lmpflow import cli
from lmpflow.io import store
from lmpflow.io.folder import RunFolder
from lmpflow.model import config
from lmpflow.post.analysis import analyse_run
from lmpflow.simulate import runner
from lmpflow.studies import status as sweep_status
from lmpflow.studies import sweep as sw

TINY = sw.load_spec("tiny")


def _spec(**changes):
    """The tiny sweep's declaration as a table, with ``changes``."""
    return {**TINY.model_dump(exclude={"folder"}, exclude_none=True), **changes}


def test_identities_share_what_the_study_allows(tmp_path):
    plan = sw.expand(TINY, tmp_path)
    assert len(plan.prepares) == 2 and len(plan.leaves) == 4  # mu re-prepares; rate branches
    again = sw.expand(TINY, tmp_path / "elsewhere")
    assert set(plan.jobs) == set(again.jobs)  # identities do not depend on the folder
    gn = _spec(axes={"material.gamma_n": [500.0, 2000.0]})
    assert len(sw.expand(gn, tmp_path).prepares) == 2  # gamma_n re-prepares by default ...
    reuse = sw.expand(dict(gn, reuse_prepared=["material.gamma_n"]), tmp_path)
    assert len(reuse.prepares) == 1 and len(reuse.leaves) == 2  # ... unless the study says
    leaf = reuse.jobs[reuse.leaves[0]]
    prep = reuse.jobs[leaf.parent]
    assert prep.scene["material"]["gamma_n"] == 1000.0  # the base value
    assert {reuse.jobs[k].scene["material"]["gamma_n"] for k in reuse.leaves} == {500.0, 2000.0}
    zipped = sw.expand(_spec(mode="zip", axes={"material.mu": [0.1, 1.0],
                                               "stages.window.strain_rate": [1e-3, 3e-4]}),
                       tmp_path)
    assert len(zipped.leaves) == 2


def _write_toml(path: Path, spec: dict) -> Path:
    lines = []
    for k, v in spec.items():
        if k.startswith("_") or isinstance(v, dict):
            continue
        lines.append(f"{k} = {json.dumps(v)}")
    for k, v in spec.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{json.dumps(kk)} = {json.dumps(vv)}" for kk, vv in v.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("change, words", [
    ({"axes": {"material.mu": [0.1, -1.0]}}, ["mu", "-1"]),
    ({"mode": "diagonal"}, ["mode", "diagonal", "product"]),
    ({"colour": 1}, ["colour"]),
    ({"reuse_prepared": ["stages.window.strain_rate"]}, ["reuse_prepared"]),
    ({"mode": "zip", "axes": {"material.mu": [0.1], "particles.seed": [1, 2]}}, ["lengths"]),
], ids=["value", "mode", "key", "reuse", "zip"])
def test_bad_sweep_files_fail_with_the_key_and_write_nothing(tmp_path, change, words):
    spec = _spec(**change)
    spec["base"] = "default"
    f = _write_toml(tmp_path / "bad.toml", spec)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli.main, ["sweep", str(f), "--out", str(out)])
    assert res.exit_code == 2, res.output
    for w in words:
        assert w in res.output
    assert not out.exists()


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "tiny"
    res = CliRunner().invoke(cli.main, ["sweep", "tiny", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_a_second_invocation_recomputes_nothing(tiny_sweep):
    root = tiny_sweep.parent  # the branches, and the prepares in the sibling store/
    mtimes = {p: p.stat().st_mtime for p in root.rglob("observables.h5")}
    assert len(mtimes) == 6 and len(list((root / "store").iterdir())) >= 2
    res = CliRunner().invoke(cli.main, ["sweep", "tiny", "--out", str(tiny_sweep)])
    assert res.exit_code == 0 and "6 cached" in res.output
    assert {p: p.stat().st_mtime for p in root.rglob("observables.h5")} == mtimes
    dry = CliRunner().invoke(cli.main, ["sweep", "tiny", "--out", str(tiny_sweep), "--dry-run"])
    assert dry.output.count("[cached]") == 6


def test_branch_from_the_shared_checkpoint_equals_the_uninterrupted_run(tiny_sweep, tmp_path):
    """The branch (its own process, read_restart of the prepare's checkpoint, contact history
    included) and one process doing prepare + restart + window give the same window."""
    data = json.loads((tiny_sweep / "sweep.json").read_text())
    leaf = data["leaves"][0]
    params = data["jobs"][leaf]["params"]
    overrides = TINY.set + [f"{k}={json.dumps(v)}" for k, v in params.items()]
    whole = runner.run(config.load("default", overrides), tmp_path / "whole", progress=False)
    a = analyse_run(tiny_sweep / data["jobs"][leaf]["folder"])
    b = analyse_run(whole.out)
    assert len(a.window) == len(b.window) > 5
    for col in ("p", "phi", "z", "ep_tangential"):
        np.testing.assert_allclose(a.window[col], b.window[col], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(a.window["ek_ep"], b.window["ek_ep"], rtol=1e-4)
    assert a.window["ep_tangential"].iloc[0] > 0  # the tangential springs survived the restart
    # the loading branch and jamming numbers come from the shared prepare run
    assert a.summary["phi_z"] == pytest.approx(b.summary["phi_z"], rel=1e-9)


def test_report_on_the_sweep_uses_its_branches(tiny_sweep, tmp_path):
    res = CliRunner().invoke(cli.main, ["report", str(tiny_sweep), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    import pandas as pd

    t = pd.read_csv(tmp_path / "table12_2.csv")
    assert len(t) == 4 and sorted(set(t["mu"])) == [0.1, 1.0]
    assert sorted(set(t["strain_rate"])) == [3e-4, 1e-3]


def _pid_of(marker: str) -> int | None:
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if any(marker.encode() in c for c in cmd) and b"run" in cmd:
                return int(d.name)
    return None


def _run_sweep_killing(plan: sw.Sweep, job_id: str, when) -> bool:
    """Run ``plan`` while a thread SIGKILLs job ``job_id``'s process once ``when()`` holds;
    whether it did."""
    killed = threading.Event()

    def killer() -> None:
        # the job's process is found once (a scan of /proc is slow); then ``when`` is polled
        # every millisecond, so that a window of a few milliseconds is not missed
        deadline, pid = time.time() + 120, None
        while time.time() < deadline:
            pid = pid or _pid_of(job_id)
            if pid and when():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
                    killed.set()
                return
            time.sleep(0.001 if pid else 0.01)

    th = threading.Thread(target=killer)
    th.start()
    sw.run_sweep(plan, progress=False)
    th.join()
    return killed.is_set()


def test_a_killed_run_fails_alone_and_resumes_on_the_next_invocation(tmp_path):
    """SIGKILL one branch mid-run: the sweep records it with its reason and finishes the
    others; the next invocation resumes it from its checkpoint and recomputes nothing else."""
    spec = _spec(axes={"stages.window.strain_rate": [1e-3, 1e-5]},
                 set=TINY.set + ["stages.window.until_p=2.6e-3", "output.checkpoint_every=2000"])
    plan = sw.expand(spec, tmp_path / "s")
    slow = next(j for j in plan.jobs.values() if j.params.get("stages.window.strain_rate") == 1e-5)

    def mid_run() -> bool:  # committed a checkpoint, not finished (a loaded machine is slow)
        st = RunFolder(slow.folder).read_state()
        return (slow.folder / "checkpoints" / "last.restart").exists() and bool(
            st) and st.get("status") == "running"

    killed = _run_sweep_killing(plan, slow.id, mid_run)
    assert killed
    status = {j.id: j.status for j in plan.jobs.values()}
    assert status[slow.id] == "failed" and "-9" in slow.reason
    assert sum(s == "done" for s in status.values()) == 2
    saved = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert saved["jobs"][slow.id]["status"] == "failed"
    table, _ = sweep_status.jobs(tmp_path / "s")  # what `lmpflow status` reads
    row = table.set_index("id").loc[slow.id]
    assert row["status"] == "failed" and "-9" in row["reason"] and 0 <= row["progress"] < 1
    assert sorted(table["status"]) == ["done", "done", "failed"]
    text = sweep_status.report(tmp_path / "s")
    assert "done 2, running 0, failed 1" in text and "-9" in text
    again = sw.expand(spec, tmp_path / "s")
    assert again.jobs[slow.id].status == "resume"
    assert sum(j.status == "cached" for j in again.jobs.values()) == 2
    sw.run_sweep(again, progress=False)
    assert again.jobs[slow.id].status == "done", again.jobs[slow.id].reason
    series = store.read_series(slow.folder)
    window = series[series["stage"] == 1]  # restart, window, unload
    assert window["p"].iloc[-1] >= 2.6e-3 and series["p"].iloc[-1] <= 1e-7
    assert np.all(np.diff(series["step"]) > 0)  # resumed: no repeated or lost samples
    assert "done 3, running 0, failed 0" in sweep_status.report(tmp_path / "s")


def test_dask_local_cluster_runs_a_sweep(tmp_path):
    pytest.importorskip("distributed")
    spec = _spec(axes={"material.mu": [0.1], "stages.window.strain_rate": [1e-3, 3e-4]},
                 execution={"scheduler": "dask", "workers": 2})
    plan = sw.run_sweep(sw.expand(spec, tmp_path / "d"), progress=False)
    assert {j.status for j in plan.jobs.values()} == {"done"}
    assert len(sw.leaf_folders(tmp_path / "d")) == 2


def test_a_dangling_branch_link_is_replaced(tmp_path):
    """A sweep killed before a branch ran leaves runs/<id> pointing at nothing: the next
    invocation replaces it instead of failing with FileExistsError (reliability item 4)."""
    runs = tmp_path / "s" / "runs"
    runs.mkdir(parents=True)
    link = runs / "abc"
    link.symlink_to("../../store/gone")
    target = tmp_path / "store" / "abc"
    sw.link_branch(link, target)
    assert link.is_symlink() and link.resolve() == target.resolve()
    sw.link_branch(link, target)  # idempotent
    real = runs / "real"
    real.mkdir()
    sw.link_branch(real, target)  # a real folder is left alone
    assert real.is_dir() and not real.is_symlink()


def test_out_must_name_a_folder():
    from click.testing import CliRunner

    from lmpflow.cli import main

    for cmd in (["run", "default", "--out", ""], ["sweep", "tiny", "--out", "", "--dry-run"]):
        res = CliRunner().invoke(main, cmd)
        assert res.exit_code == 2 and "a run folder must be named" in res.output


def test_status_of_a_folder_that_is_not_a_sweep(tmp_path):
    res = CliRunner().invoke(cli.main, ["status", str(tmp_path)])
    assert res.exit_code == 2 and "no sweep.json" in res.output
    (tmp_path / "sweep.json").write_text('{"jobs": ')  # mid-write or corrupt
    res = CliRunner().invoke(cli.main, ["status", str(tmp_path)])
    assert res.exit_code == 2 and "not readable as JSON" in res.output


LMPFLOW = [sys.executable, "-m", "lmpflow"]


def test_two_sweeps_on_one_store_at_once_share_every_job(tmp_path):
    """Reliability item 3: two identical sweeps started together on one store (separate
    processes, separate study folders). Before the writer lock the second failed 0 of 6 jobs
    (a run folder already holding the other's run, or HDF5 lock errors); now it waits for
    the other's writer and reuses the entry: both finish every job, each entry written once."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1]))
    procs = [subprocess.Popen(LMPFLOW + ["sweep", "tiny", "--out", str(tmp_path / name)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env=env) for name in ("s1", "s2")]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    for p, out in zip(procs, outs):
        assert p.returncode == 0, out
        assert "(6 of 6 jobs ok)" in out, out
    entries = [d for d in (tmp_path / "store").iterdir() if d.is_dir()]
    assert len(entries) == 6
    for d in entries:
        assert not list(d.glob("log.resume-*")), d  # nobody resumed another's run
        state = json.loads((d / "state.json").read_text())
        assert state["status"] == "finished"
        steps = store.read_series(d)["step"].to_numpy()
        assert len(steps) > 3 and len(np.unique(steps)) == len(steps)  # no sample twice
    for a, b in zip(sorted((tmp_path / "s1" / "runs").iterdir()),
                    sorted((tmp_path / "s2" / "runs").iterdir())):
        assert a.resolve() == b.resolve()  # both studies link the same entries


def test_a_folder_being_written_is_refused_with_exit_3_and_nothing_touched(tmp_path):
    """While one process holds a run folder's writer lock, `lmpflow run` (fresh or
    --resume) into it ends at once with exit code 3 and the holder's pid."""
    from lmpflow.io import runstate

    out = tmp_path / "busy"
    out.mkdir()
    (out / "state.json").write_text("{}")
    with runstate.writer_lock(out):
        before = sorted(p.name for p in out.iterdir())
        for args in (["run", "default", "--set", "particles.n=50", "--out", str(out)],
                     ["run", "--resume", str(out)]):
            proc = subprocess.run(LMPFLOW + args, capture_output=True, text=True, timeout=120)
            assert proc.returncode == runstate.BUSY_EXIT, proc.stderr
            assert "another process" in proc.stderr and "writing this run" in proc.stderr
            assert sorted(p.name for p in out.iterdir()) == before
            assert "estimate" not in proc.stderr  # refused before the estimate
        assert runstate.busy(out)
    assert not runstate.busy(out)  # released with the holder's file descriptor
    runstate.wait_for_writer(out)  # returns at once when nobody writes
    # a writer before its first commit (observables.h5, no state.json): busy, not "delete it"
    young = tmp_path / "young"
    young.mkdir()
    (young / "observables.h5").write_bytes(b"")
    with runstate.writer_lock(young):
        for extra in ([], ["--redo-uncommitted"]):
            proc = subprocess.run(LMPFLOW + ["run", "default", "--set", "particles.n=50",
                                             "--out", str(young), *extra],
                                  capture_output=True, text=True, timeout=120)
            assert proc.returncode == runstate.BUSY_EXIT, proc.stderr
            assert "delete" not in proc.stderr and "another process" in proc.stderr


def test_a_sweep_redoes_an_entry_killed_before_its_first_checkpoint(tmp_path):
    """SIGKILL a prepare after its HDF5 file exists but before state.json does: nothing can
    be resumed. Before, every rerun failed ('already holds a run'); now the sweep starts the
    entry over (by hand, `lmpflow run` refuses the folder and says why)."""
    spec = _spec(axes={"material.mu": [0.1], "stages.window.strain_rate": [1e-3]},
                 set=TINY.set + ["stages.gas.strain_rate=3e-3"])  # a longer gas stage
    plan = sw.expand(spec, tmp_path / "s")
    prep = plan.prepares[0]
    killed = _run_sweep_killing(plan, prep.id, lambda: (
        prep.folder / "observables.h5").exists() and not (prep.folder / "state.json").exists())
    assert killed and not (prep.folder / "state.json").exists()
    assert plan.jobs[prep.id].status == "failed"
    res = CliRunner().invoke(cli.main, ["run", str(prep.folder.parent / f"{prep.id}.json"),
                                        "--out", str(prep.folder)])
    assert res.exit_code == 2 and "killed before its first checkpoint" in res.output
    again = sw.run_sweep(sw.expand(spec, tmp_path / "s"), progress=False)
    assert {j.status for j in again.jobs.values()} == {"done"}, [
        j.reason for j in again.jobs.values()]
    series = store.read_series(prep.folder)
    # started over: the first sample is the first of a fresh run (output.sample_every=200)
    assert np.all(np.diff(series["step"]) > 0) and series["step"].iloc[0] == 200


def test_submit_without_sbatch_is_one_clear_error(tmp_path, monkeypatch):
    """--submit slurm on a machine without Slurm's clients: exit 1 and one line, no
    traceback; --dry-run still prints the scripts."""
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    res = CliRunner().invoke(cli.main, ["sweep", "tiny", "--out", str(tmp_path / "s"),
                                        "--submit", "slurm"])
    assert res.exit_code == 1 and "cannot run sbatch" in res.output, res.output
    dry = CliRunner().invoke(cli.main, ["sweep", "tiny", "--out", str(tmp_path / "d"),
                                        "--submit", "slurm", "--dry-run"])
    assert dry.exit_code == 0 and "#SBATCH --array=0-1" in dry.output


def test_a_sweep_declaration_is_a_validated_model():
    """Every key of a sweep file, execution's too, is checked before any work: the message
    names the key, the value and what is allowed; the model round-trips and the CLI's
    execution options replace only what they name."""
    from lmpflow.studies import spec as sp

    bad = [({"execution": {"ranks": 0}}, "execution.ranks = 0: .*greater than or equal to 1"),
           ({"execution": {"colour": 1}}, "execution.colour = 1: unknown key"),
           ({"execution": {"watchdog": -1}}, "execution.watchdog = -1: allowed 0 \\(off\\)"),
           ({"execution": {"scheduler": "slurm"}}, "execution.scheduler = 'slurm'"),
           ({"execution": {"workers": "2"}}, "execution.workers = '2'"),
           ({"mode": "diagonal"}, "mode = 'diagonal'"),
           ({"name": "a b"}, "name = 'a b'"),
           ({"folder": "/etc"}, "folder: unknown key")]
    bad += [({"execution": {"watchdog": {"a": 1}}}, "execution.watchdog: allowed 0 \\(off\\)"),
            ({"execution": {"jobqueue": {"kind": "sge"}}}, "kind = 'sge': allowed 'slurm' or"),
            ({"execution": {"jobqueue": {"jobs": "many"}}}, "jobs = 'many': allowed an integer"),
            ({"set": ["material.mu"]}, "sweep key set = .*expected key=value"),
            ({"set": "material.mu=0.1"}, "sweep key set.*a single string")]
    for raw, words in bad:
        with pytest.raises(config.ConfigError, match=words):
            sp.parse(raw)
    # what typed() takes, a set takes; a table from the earlier load_spec (with _dir) too
    for ok in (["material.mu=0.2"], [("material.mu", 0.2)], {"material.mu": 0.2}):
        assert sp.parse({"set": ok}).set == ok
    assert sp.parse({"_dir": "/somewhere", "base": "b.toml"}).folder == "/somewhere"
    assert sp.parse(TINY.model_dump(exclude={"folder"}), TINY.folder) == TINY
    two = TINY.with_execution(workers=2, scheduler=None)
    assert two.execution.workers == 2 and two.execution.scheduler == TINY.execution.scheduler
    assert two.with_execution(workers=None) == two
    with pytest.raises(config.ConfigError, match="execution.workers = 0"):
        TINY.with_execution(workers=0)
    plan = sw.expand(two, Path("unused"))
    assert plan.execution == {"scheduler": "local", "workers": 2, "ranks": 1}


def test_a_base_restarting_from_a_file_is_checked_against_it_before_any_work(tmp_path):
    """Describing a scene reads no file, so the sweep resolves its restart files itself: a
    base whose file has no lmpflow sidecar, or whose compression ends below the phi the
    file holds, is refused by expand, naming the key, with nothing written."""
    restart = tmp_path / "p.restart"
    restart.write_bytes(b"")
    base = tmp_path / "base.json"
    base.write_text(json.dumps({"stages": [
        {"type": "restart", "name": "r", "path": str(restart)},
        {"type": "compress", "name": "window", "strain_rate": 1e-3, "until_phi": 0.55}]}))
    spec = {"name": "ff", "base": str(base), "axes": {"stages.window.strain_rate": [1e-3]}}
    with pytest.raises(config.ConfigError, match=r"stages\.r\.path = .*p\.json beside it"):
        sw.expand(spec, tmp_path / "x" / "sweep")
    restart.with_suffix(".json").write_text('{"phi": 0.6, "vsolid": 1.0, "v0": 2.0}')
    with pytest.raises(config.ConfigError, match=r"stages\.window\.until_phi = 0\.55: allowed "
                                                 r"range is above the current phi = 0\.6"):
        sw.expand(spec, tmp_path / "x" / "sweep")
    assert not (tmp_path / "x").exists()
