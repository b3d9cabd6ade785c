"""Fault cases of sweeps, Slurm, Dask and ``lmpflow status`` (issue 30 items 3, 4 and 5's
sweep part), each recorded for RELIABILITY.md (``tests/fault_log.py``):

* ``[execution.slurm]`` keys that abbreviate a reserved sbatch option, and paths that sbatch
  would read otherwise in an ``#SBATCH`` line or a task list: refused with one line, exit 2,
  nothing written; the accepted ones read back by sbatch's own rules exactly as meant;
* a Dask address that does not answer and a jobqueue key dask-jobqueue does not take: one
  line and exit 2 before any work, in ``--dry-run`` too;
* ``lmpflow status`` on damaged records: one line naming the file, exit 2 (a damaged entry
  among good ones is shown as ``damaged``, see :mod:`lmpflow.studies.status`);
* SIGTERM and SIGINT to a running ``lmpflow sweep``: its runs stop, no process is left, the
  record and ``lmpflow status`` say what each run is.

The real Slurm cases (sbatch reading the scripts, jobqueue jobs sbatch refuses) are in
``tests/test_cluster.py``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from fault_log import record

from lmpflow.cli import main
from lmpflow.studies import slurm
from lmpflow.studies import sweep as sw

TINY_SET = sw.load_spec("tiny").set


def _outcome(res, *words: str) -> str:
    """``clear`` (exit 2, one line naming ``words``), ``traceback``, ``accepted`` (exit 0)
    or ``unclear``."""
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        return "traceback"
    if res.exit_code == 0:
        return "accepted"
    lines = res.stderr.strip().splitlines()  # the error; stdout may hold the stage tree
    if (res.exit_code == 2 and len(lines) == 1 and lines[0].startswith("lmpflow: ")
            and all(w in lines[0] for w in words)):
        return "clear"
    return "unclear"


def _spec_file(folder: Path, execution: str = "") -> Path:
    """A one-prepare, one-branch version of the tiny sweep, with ``execution`` tables."""
    path = folder / "s.toml"
    path.write_text(f'name = "ft"\nbase = "default"\nset = {json.dumps(TINY_SET)}\n'
                    '[axes]\n"material.mu" = [0.1]\n'
                    f'"stages.window.strain_rate" = [1e-3]\n{execution}')
    return path


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# -- [execution.slurm] keys: full long names only ----------------------------------------------
@pytest.mark.parametrize("key, value, reaches", [
    ("arr", '"0-99"', "array"), ("dep", '"afterok:1"', "dependency"),
    ("outp", '"/tmp/elsewhere"', "output"), ("job-n", '"other"', "job-name"),
    ("a", '"0-3"', "array"), ("ntask", "8", "ntasks"), ("wra", '"hostname"', "wrap"),
    ("array", '"0-99"', "array"), ("wrap", '"hostname"', "wrap"),
    ("test-only", "true", "test-only"), ("wait", "true", "wait"), ("partitio", '"debug"', ""),
    ("requeue", '"yes"', ""),
])
def test_slurm_keys_that_are_not_full_names_or_are_reserved_are_refused(tmp_path, key, value,
                                                                         reaches):
    """sbatch reads a unique prefix as its option (``--arr`` is ``--array``): before, such
    keys passed lmpflow's reserved list and overrode its own lines."""
    spec = _spec_file(tmp_path, f'[execution.slurm]\n"{key}" = {value}\n')
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm", "--dry-run"])
    outcome = _outcome(res, f"execution.slurm.{key}")
    record("slurm options", f"[execution.slurm] {key} = {value} (sbatch: --{reaches or key})",
           outcome, message=res.output[-300:])
    assert outcome == "clear", res.output
    assert not (tmp_path / "s").exists()


def test_slurm_options_are_read_back_by_sbatch_exactly_as_written(tmp_path):
    """Accepted options, flags (``key = true``) included, each reach sbatch as one option,
    once, and lmpflow's own options are the ones it wrote."""
    spec = _spec_file(tmp_path, '[execution.slurm]\npartition = "debug"\ntime = "00:30:00"\n'
                      '"mem-per-cpu" = "2G"\nrequeue = true\nexclusive = true\n'
                      'nice = 10\n"kill-on-invalid-dep" = "yes"\n')
    res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "s"),
                                    "--submit", "slurm", "--dry-run"])
    record("slurm options", "full names, flags and values", _outcome(res))
    assert res.exit_code == 0, res.output
    for plan_script in res.output.split("#!/bin/bash")[1:]:
        opts = slurm.script_options("#!/bin/bash" + plan_script)
        names = [o.split("=")[0] for o in opts]
        assert sorted(names) == sorted(set(names))  # each option once
        for want in ("--partition=debug", "--time=00:30:00", "--mem-per-cpu=2G", "--requeue",
                     "--exclusive", "--nice=10", "--kill-on-invalid-dep=yes", "--ntasks=1"):
            assert want in opts
        out = next(o for o in opts if o.startswith("--output="))
        assert out.startswith(f"--output={(tmp_path / 's').resolve()}/slurm/")


def test_script_options_reads_as_sbatch_does():
    """The parser of sbatch's ``#SBATCH`` lines (checked against sbatch itself in
    test_cluster.py): ``#`` ends a line, a backslash escapes, quotes group and vanish, the
    first command ends the options."""
    script = ("#!/bin/bash\n#SBATCH --output=/a#b/c.out\n#SBATCH --comment=a\\\\b\"c d\"\n"
              "# a comment\n\n#SBATCH --x='y z' --w\nset -e\n#SBATCH --after=1\n")
    assert slurm.script_options(script) == ["--output=/a", "--comment=a\\bc d", "--x=y z",
                                            "--w"]
    with pytest.raises(ValueError, match="unmatched"):
        slurm.script_options("#SBATCH --output=/it's/x\n")


# -- paths in #SBATCH lines and task lists -----------------------------------------------------
@pytest.mark.parametrize("out, store, words", [
    ("a#b/s", None, ["#"]), ("a\\b/s", None, ["\\"]), ("it's/s", None, ["'"]),
    ('say"hi/s', None, ['"']), ("a b/s", None, ["a b"]), ("a\nb/s", None, []),
    ("50%/s", None, ["%"]), ("ok/s", "st\nore", ["line break"]),
], ids=["hash", "backslash", "quote", "double-quote", "space", "newline", "percent",
        "store-newline"])
def test_paths_sbatch_would_read_otherwise_are_refused(tmp_path, out, store, words):
    """Before, ``#`` and ``\\`` silently sent the logs elsewhere, ``'`` made sbatch fail at
    submission and a --store with a newline split the task list."""
    args = ["sweep", str(_spec_file(tmp_path)), "--out", str(tmp_path / out), "--submit",
            "slurm"]
    if store is not None:
        args += ["--store", str(tmp_path / store)]
    before = _listing(tmp_path)
    for dry in (True, False):
        res = CliRunner().invoke(main, args + ["--dry-run"] if dry else args,
                                 env={"PATH": str(tmp_path / "no-sbatch")})
        outcome = _outcome(res, *words)
        if outcome == "clear" and _listing(tmp_path) != before:
            outcome = "debris"
        record("slurm paths", f"{'--dry-run ' if dry else ''}--out {out!r}"
               + (f" --store {store!r}" if store else ""), outcome, message=res.output[-300:])
        assert outcome == "clear", res.output


def test_a_path_component_longer_than_255_bytes_is_a_clear_error(tmp_path):
    long = "x" * 300
    for extra in (["--submit", "slurm"], ["--submit", "slurm", "--dry-run"], ["--dry-run"]):
        res = CliRunner().invoke(main, ["sweep", str(_spec_file(tmp_path)), "--out",
                                        str(tmp_path / long / "s"), *extra])
        outcome = _outcome(res, "--out", "300 bytes", "255")
        record("long paths", f"sweep {' '.join(extra)} --out <300-byte component>", outcome,
               message=res.output[-300:])
        assert outcome == "clear", res.output
    res = CliRunner().invoke(main, ["sweep", str(_spec_file(tmp_path)), "--out",
                                    str(tmp_path / "s"), "--store", str(tmp_path / long),
                                    "--dry-run"])
    outcome = _outcome(res, "--store", "255")
    record("long paths", "sweep --store <300-byte component>", outcome)
    assert outcome == "clear", res.output


# -- lmpflow status on damaged records ---------------------------------------------------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished one-prepare, one-branch sweep (its folder; the store beside it)."""
    root = tmp_path_factory.mktemp("finished")
    plan = sw.run_sweep(sw.expand(sw.load_spec(_spec_file(root)), root / "s"), progress=False)
    assert {j.status for j in plan.jobs.values()} == {"done"}
    return root / "s"


def _copy(finished: Path, tmp_path: Path) -> Path:
    shutil.copytree(finished.parent, tmp_path / "c", symlinks=True)
    return tmp_path / "c" / "s"


def _record(sweep_dir: Path) -> dict:
    return json.loads((sweep_dir / "sweep.json").read_text())


def _damage_record(sweep_dir: Path, how: str) -> None:
    rec = _record(sweep_dir)
    first = next(iter(rec["jobs"]))
    if how == "list":
        rec = list(rec["jobs"])
    elif how == "empty":
        rec = {}
    elif how == "folder = 5":
        rec["jobs"][first]["folder"] = 5
    elif how == "status = 'weird'":
        rec["jobs"][first]["status"] = "weird"
    elif how == "jobs = []":
        rec["jobs"] = []
    (sweep_dir / "sweep.json").write_text(json.dumps(rec))


@pytest.mark.parametrize("how", ["list", "empty", "folder = 5", "status = 'weird'", "jobs = []"])
def test_status_of_a_damaged_sweep_record_is_one_line_naming_it(finished, tmp_path, how):
    sweep_dir = _copy(finished, tmp_path)
    _damage_record(sweep_dir, how)
    res = CliRunner().invoke(main, ["status", str(sweep_dir)])
    outcome = _outcome(res, str(sweep_dir / "sweep.json"))
    record("status", f"sweep.json: {how}", outcome, message=res.output[-300:])
    assert outcome == "clear", res.output
    res = CliRunner().invoke(main, ["report", str(sweep_dir), "--out", str(tmp_path / "r")])
    record("report", f"sweep.json: {how}", _outcome(res, "sweep.json"),
           message=res.output[-300:])  # cli.report's own (reads the record outside its
    # error handler before the cli change asked for): recorded, not asserted here


def test_status_with_est_steps_0_shows_the_sweep(finished, tmp_path):
    """Before: ZeroDivisionError (the measured speed of finished jobs was 0 steps/s)."""
    sweep_dir = _copy(finished, tmp_path)
    rec = _record(sweep_dir)
    for j in rec["jobs"].values():
        j["est_steps"] = 0
    (sweep_dir / "sweep.json").write_text(json.dumps(rec))
    res = CliRunner().invoke(main, ["status", str(sweep_dir)])
    outcome = "accepted" if res.exit_code == 0 and "done 2" in res.output else _outcome(res)
    record("status", "sweep.json: est_steps = 0", outcome, message=res.output[-300:])
    assert outcome == "accepted", res.output


@pytest.mark.parametrize("how", ["file", "link loop", "dangling link"])
def test_status_of_what_is_not_a_folder_is_one_line(tmp_path, how):
    target = tmp_path / "x"
    if how == "file":
        target.write_text("not a sweep")
    elif how == "link loop":
        target.symlink_to(tmp_path / "y")
        (tmp_path / "y").symlink_to(target)
    else:
        target.symlink_to(tmp_path / "gone")
    res = CliRunner().invoke(main, ["status", str(target)])
    outcome = _outcome(res, str(target))
    record("status", f"SWEEP_DIR: a {how}", outcome, message=res.output[-300:])
    assert outcome == "clear", res.output


@pytest.mark.parametrize("how", ["list", "folder", "steps_done = 'ten'", "est_steps",
                                 "wall_seconds = 'x'", "no config", "empty"])
def test_a_damaged_entry_state_is_shown_damaged_beside_the_others(finished, tmp_path, how):
    """One entry's state.json is not a run's state: that row says ``damaged`` with the file
    and what is wrong; the other job is shown as usual (exit 0: the record is whole)."""
    sweep_dir = _copy(finished, tmp_path)
    rec = _record(sweep_dir)
    jid, job = next(iter(rec["jobs"].items()))
    state = (sweep_dir / job["folder"] / "state.json").resolve()
    good = json.loads(state.read_text())
    if how == "list":
        state.write_text("[1, 2]")
    elif how == "folder":
        state.unlink()
        state.mkdir()
    elif how == "steps_done = 'ten'":
        state.write_text(json.dumps({**good, "steps_done": "ten", "status": "running"}))
    elif how == "wall_seconds = 'x'":
        state.write_text(json.dumps({**good, "wall_seconds": "x"}))
    elif how == "no config":
        state.write_text(json.dumps({k: v for k, v in good.items() if k != "config"}))
    elif how == "empty":
        state.write_text("")
    else:  # a running state next to a record whose estimate is 0
        state.write_text(json.dumps({**good, "status": "running"}))
        rec["jobs"][jid]["est_steps"] = 0
        (sweep_dir / "sweep.json").write_text(json.dumps(rec))
    res = CliRunner().invoke(main, ["status", str(sweep_dir)])
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        outcome = "traceback"
    elif how == "est_steps":
        outcome = "accepted" if res.exit_code == 0 and "interrupted" in res.output else "unclear"
    else:
        rows = [ln for ln in res.output.splitlines() if jid[:8] in ln]
        ok = (res.exit_code == 0 and len(rows) == 1 and "damaged" in rows[0]
              and "state.json" in rows[0] and "done 1" in res.output)
        outcome = "clear" if ok else "unclear"
    record("status", f"an entry's state.json: {how}", outcome, message=res.output[-300:])
    assert outcome in ("clear", "accepted"), res.output


# -- Dask and dask-jobqueue before any work ----------------------------------------------------
def test_a_dask_address_that_does_not_answer_is_a_clear_error_at_once(tmp_path):
    """Before: an OSError traceback after Dask's 30 s connect timeout, the store laid out."""
    for dry in ([], ["--dry-run"]):
        t0 = time.time()
        res = CliRunner().invoke(main, ["sweep", str(_spec_file(tmp_path)), "--out",
                                        str(tmp_path / "s"), "--address", "tcp://127.0.0.1:9",
                                        *dry])
        took = time.time() - t0
        outcome = _outcome(res, "execution.address", "tcp://127.0.0.1:9")
        if outcome == "clear" and (tmp_path / "s").exists():
            outcome = "debris"
        record("dask", f"sweep {' '.join(dry)} --address tcp://127.0.0.1:9", outcome,
               seconds=round(took, 2), message=res.output[-300:])
        assert outcome == "clear" and took < sw.ADDRESS_TIMEOUT + 5, res.output


@pytest.mark.parametrize("key", ["memroy", "walltme", "workers", "n_workers"])
def test_a_jobqueue_key_dask_jobqueue_does_not_take_is_refused_before_any_work(tmp_path, key):
    """Before: ``memroy`` passed --dry-run and failed after the store was laid out."""
    pytest.importorskip("dask_jobqueue")
    spec = _spec_file(tmp_path, '[execution]\nscheduler = "dask"\n[execution.jobqueue]\n'
                      f'kind = "slurm"\ncores = 1\n{key} = "2GB"\n')
    for dry in (["--dry-run"], []):
        res = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "s"), *dry])
        outcome = _outcome(res, "execution.jobqueue", key)
        if outcome == "clear" and (tmp_path / "s").exists():
            outcome = "debris"
        record("dask", f"sweep {' '.join(dry)} [execution.jobqueue] {key} = '2GB'", outcome,
               message=res.output[-300:])
        assert outcome == "clear", res.output
    assert not (tmp_path / "store").exists()


# -- signals to a local sweep ------------------------------------------------------------------
LMPFLOW = [sys.executable, "-m", "lmpflow"]
SLOW = ["stages.gas.strain_rate=3e-3", "output.checkpoint_every=2000"]


def _processes_under(marker: str) -> list[int]:
    """Pids of the processes whose command line mentions ``marker`` (a store path)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                cmd = (d / "cmdline").read_bytes()
            except OSError:
                continue
            if marker.encode() in cmd:
                pids.append(int(d.name))
    return pids


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_to_a_sweep_stops_its_runs_and_status_reads_their_state(tmp_path, signum):
    """Before: SIGTERM left the runs going unattended (orphans), SIGINT waited for them, and
    status said "running" forever. Now the signal reaches every run's process group, nothing
    is left, the record marks them interrupted and status agrees with their state files;
    the sweep run again resumes and finishes."""
    from lmpflow.io import runstate
    from lmpflow.io.folder import RunFolder

    spec = tmp_path / "s.toml"
    spec.write_text(f'name = "sig"\nbase = "default"\nset = {json.dumps(TINY_SET + SLOW)}\n'
                    '[axes]\n"material.mu" = [0.1, 1.0]\n'
                    '"stages.window.strain_rate" = [1e-3]\n[execution]\nworkers = 2\n')
    plan = sw.expand(sw.load_spec(spec), tmp_path / "s")
    store = str(tmp_path / "store")
    proc = subprocess.Popen(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:  # both prepares write, one has committed a checkpoint
        writing = [j for j in plan.prepares if runstate.busy(j.folder)]
        if len(writing) == 2 and any(RunFolder(j.folder).state.exists() for j in writing):
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("the prepares did not start")
    os.kill(proc.pid, signum)
    try:
        out, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        proc.kill()
        record("signals", f"{signum.name} to lmpflow sweep", "hang")
        raise
    time.sleep(0.5)
    left = _processes_under(store)
    for pid in left:  # clean up what the old code left behind
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    rec = tmp_path / "s" / "sweep.json"  # before: none, when no job had ended
    saved = json.loads(rec.read_text()) if rec.exists() else {"jobs": {}}
    statuses = sorted(j["status"] for j in saved["jobs"].values())
    shown = subprocess.run(LMPFLOW + ["status", str(tmp_path / "s")], capture_output=True,
                           text=True, timeout=60)
    ok = (not left and "Traceback" not in err and proc.returncode != 0
          and statuses.count("interrupted") == 2 and "running 0" in shown.stdout
          and shown.stdout.count("interrupted") >= 3)  # the header and both prepares
    record("signals", f"{signum.name} to lmpflow sweep (2 runs)",
           "clear" if ok else "debris" if left else "silent",
           left=len(left), statuses=statuses, message=(err + shown.stdout)[-300:])
    assert not left, f"processes left: {left}"
    assert ok, (statuses, shown.stdout, err[-2000:])
    assert proc.returncode == 128 + signum, err[-2000:]  # the shell's code for the signal
    again = subprocess.run(LMPFLOW + ["sweep", str(spec), "--out", str(tmp_path / "s")],
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "(4 of 4 jobs ok)" in again.stdout, again.stderr[-2000:]
    assert "done 4, running 0, failed 0" in sw_status(tmp_path / "s")


def sw_status(folder: Path) -> str:
    from lmpflow.studies import status

    return status.report(folder)
