"""Driver behaviour: resume after a kill, failures mid-run, MPI against serial."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lmpflow.io import store
from lmpflow.model import config
from lmpflow.simulate import runner

BIN = Path(sys.executable).parent

TOML = """
name = "t"
[particles]
n = 150
seed = 4
[output]
sample_every = 1000
checkpoint_every = 20000
[[stages]]
type = "generate"
phi = 0.1
[[stages]]
type = "compress"
name = "c"
strain_rate = 1e-3
until_phi = 0.3
[[stages]]
type = "relax"
name = "r"
max_steps = 30000
"""


def test_killed_run_resumes_from_its_last_checkpoint(tmp_path):
    cfg = tmp_path / "t.toml"
    cfg.write_text(TOML)
    ref = runner.run(config.load(cfg), tmp_path / "ref", progress=False)
    out = tmp_path / "killed"
    proc = subprocess.Popen([str(BIN / "lmpflow"), "run", str(cfg), "--out", str(out),
                             "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    state = out / "state.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if state.exists():
            st = json.loads(state.read_text())
            if st["stage_index"] == 1 and st["steps_done"] >= 40000:
                break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = json.loads(state.read_text())
    assert killed["status"] == "running"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([str(BIN / "lmpflow"), "run", "--resume", "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=300)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode == 0, done.stderr
    final = json.loads(state.read_text())
    assert final["status"] == "finished"
    # the cost is summed over the resume: the steps of the checkpoint it resumed from plus the
    # resumed process's own (the steps the killed process ran past it are redone, not
    # counted), so every step of the trajectory once; the resumed process's CPU seconds are
    # at most what the kernel charged it (its whole life, imports included)
    a, b = store.read_series(ref.out), store.read_series(out)
    spent = killed["checkpoint"]["spent"]
    assert spent["steps_run"] == killed["step"] > 0
    assert final["steps_run"] == int(b["step"].iloc[-1]) > spent["steps_run"]
    charged = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    assert 0 < final["cpu_seconds"] - spent["cpu_seconds"] <= charged + 0.002
    assert np.all(np.diff(b["step"]) > 0)
    # same protocol end: compression target reached, relax ran its full length
    for stage in (1, 2):
        assert a[a.stage == stage]["step"].iloc[-1] == pytest.approx(
            b[b.stage == stage]["step"].iloc[-1], abs=1)
    assert b["phi"].iloc[-1] == pytest.approx(a["phi"].iloc[-1], rel=1e-6)


def test_lammps_failure_names_stage_step_and_cause(tmp_path):
    s = config.from_dict({
        "particles": {"n": 100, "seed": 1},
        "integration": {"dt": 2.0, "force_unstable": True},
        "output": {"sample_every": 10},
        "stages": [{"type": "generate", "phi": 0.3, "velocity": 5.0},
                   {"type": "relax", "name": "boom", "max_steps": 5000}]})
    with pytest.raises(runner.RunError) as err:
        runner.run(s, tmp_path / "r", progress=False)
    text = str(err.value)
    assert "stage 'boom' at step" in text and "likely cause" in text
    st = json.loads((tmp_path / "r" / "state.json").read_text())
    assert st["status"] == "failed" and st["failed_stage"] == "boom"
    assert (tmp_path / "r" / "checkpoints" / "last.restart").exists()
    store.read_series(tmp_path / "r")  # the HDF5 file stays readable


def test_existing_run_folder_is_refused(tmp_path):
    s = config.from_dict({"particles": {"n": 20}, "stages": [{"type": "generate"}]})
    runner.run(s, tmp_path / "r", progress=False)
    with pytest.raises(FileExistsError):
        runner.run(s, tmp_path / "r", progress=False)


MPI_SCRIPT = """
import sys
from lmpflow.model import config
from lmpflow.simulate import runner
s = config.from_dict({"particles": {"n": 300, "seed": 5},
    "output": {"sample_every": 500, "contacts_every": 2000},
    "stages": [{"type": "generate", "phi": 0.1},
               {"type": "compress", "name": "c", "strain_rate": 1e-2, "until_phi": 0.62},
               {"type": "relax", "name": "r", "max_steps": 1000}]})
runner.run(s, sys.argv[1], progress=False)
"""


@pytest.mark.mpi
def test_two_mpi_ranks_give_the_serial_observables(tmp_path):
    """Identical protocol on 1 and 2 ranks. phi and steps agree exactly; the dynamics agree to
    round-off until collisions amplify the different force summation order (chaos), after which
    the states agree statistically (stated tolerance: 35% on the final relaxation's mean p and
    E_p, 10% on contacts, for this fast, dynamic compression of 300 spheres)."""
    script = tmp_path / "s.py"
    script.write_text(MPI_SCRIPT)
    env = dict(os.environ)
    for n, name in ((1, "serial"), (2, "mpi")):
        cmd = [str(BIN / "python"), str(script), str(tmp_path / name)]
        if n > 1:
            cmd = [str(BIN / "mpiexec"), "-n", "2"] + cmd
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
        assert done.returncode == 0, done.stderr[-3000:]
    a, b = store.read_series(tmp_path / "serial"), store.read_series(tmp_path / "mpi")
    assert store.read_attrs(tmp_path / "mpi")["mpi_ranks"] == 2
    np.testing.assert_array_equal(a["step"], b["step"])
    np.testing.assert_allclose(a["phi"], b["phi"], rtol=1e-12)
    first = slice(0, 5)  # before the first collisions amplify round-off
    for col in ("ek_trans", "n_contacts", "p"):
        np.testing.assert_allclose(a[col][first], b[col][first], rtol=1e-8, atol=1e-15)
    assert np.median(np.abs(a["ek_trans"] - b["ek_trans"]) / a["ek_trans"]) < 1e-6
    last = a.index[-1]
    for col, tol in (("n_contacts", 0.1), ("z_star", 0.1)):
        assert b[col][last] == pytest.approx(a[col][last], rel=tol), col
    # p and E_p of this near-jamming state are very sensitive: compare their means over the
    # final relaxation (two realizations of one process: 27% apart on the last sample alone)
    rest = a["stage"] == a["stage"].max()
    for col in ("p", "ep_normal"):
        assert b[col][rest].mean() == pytest.approx(a[col][rest].mean(), rel=0.35), col
    snaps_a, snaps_b = store.read_snapshots(tmp_path / "serial"), store.read_snapshots(
        tmp_path / "mpi")
    assert len(snaps_a) == len(snaps_b)
    # the gathered contact list has no duplicates across ranks
    pairs = {tuple(sorted(p)) for p in zip(snaps_b[-1]["id1"], snaps_b[-1]["id2"])}
    assert len(pairs) == len(snaps_b[-1]["id1"])


def test_np_option_reruns_itself_under_mpiexec(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text('name = "tiny"\n[particles]\nn = 60\n[output]\nsample_every = 100\n'
                   '[[stages]]\ntype = "generate"\nphi = 0.1\n'
                   '[[stages]]\ntype = "compress"\nname = "c"\nstrain_rate = 1e-2\n'
                   'until_phi = 0.12\n')
    out = tmp_path / "r"
    done = subprocess.run([str(BIN / "lmpflow"), "run", str(cfg), "--np", "2", "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert int(store.read_attrs(out)["mpi_ranks"]) == 2
    bad = subprocess.run([str(BIN / "lmpflow"), "run", str(cfg), "--np", "0"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--np = '0'" in bad.stderr


STOP_SCRIPT = """
import sys
from lmpflow.model import config
from lmpflow.simulate import runner
s = config.from_dict({"particles": {"n": 300, "seed": 5},
    "output": {"sample_every": 500, "checkpoint_every": 0},
    "stages": [{"type": "generate", "phi": 0.1},
               {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.55},
               {"type": "compress", "name": "load", "strain_rate": 3e-4, "until_p": 3e-3,
                "check_every": 7},
               {"type": "checkpoint", "name": "pz"},
               {"type": "decompress", "name": "unload", "strain_rate": 1e-4, "until_p": 1e-7,
                "max_inertial": 1e-3, "max_rate": 1e-2, "check_every": 7},
               {"type": "relax", "name": "rest", "max_steps": 20000, "until_ke": 1e-30,
                "until_p": 1e-3, "check_every": 3},
               {"type": "relax", "name": "calm", "max_steps": 20000, "until_ek_ep": 1e10},
               {"type": "decompress", "name": "open", "strain_rate": 1e-4, "until_phi": 0.5,
                "max_inertial": 1e-3, "max_rate": 1e-2}]})
runner.run(s, sys.argv[1], progress=False)
"""


@pytest.mark.mpi
def test_stop_conditions_on_two_ranks_do_not_hang(tmp_path):
    """until_p (compress, decompress) and relax criteria stop at steps that are not sample
    steps; on 2 ranks every rank evaluates the computes (they were not current on rank 0
    alone: the run deadlocked). until_ek_ep and an adaptive decompression's phi target are
    decided on rank 0 and broadcast. Bounded by a timeout."""
    script = tmp_path / "s.py"
    script.write_text(STOP_SCRIPT)
    done = subprocess.run([str(BIN / "mpiexec"), "-n", "2", str(BIN / "python"), str(script),
                           str(tmp_path / "r")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    df = store.read_series(tmp_path / "r")
    load, unload = df[df["stage"] == 2], df[df["stage"] == 4]
    assert load["p"].iloc[-1] >= 3e-3 and load["step"].iloc[-1] % 500 != 0
    assert unload["p"].iloc[-1] <= 1e-7 and unload["step"].iloc[-1] % 500 != 0
    calm, opened = df[df["stage"] == 6], df[df["stage"] == 7]
    assert len(calm) == 1  # until_ek_ep holds at the first check: one chunk
    # the adaptive phi target, reached within one step at the fastest rate (0.5 x 1e-2 x dt)
    assert opened["phi"].iloc[-1] == pytest.approx(0.5, abs=0.5 * 1e-2 * 0.0037)
    assert json.loads((tmp_path / "r" / "state.json").read_text())["status"] == "finished"


def test_a_run_that_fails_before_writing_leaves_no_folder(tmp_path, monkeypatch):
    """The writer lock creates the run folder; a run that fails before writing anything (a
    gas that cannot be placed) takes the folders it created, lock file included, with it."""
    from lmpflow.model import config, generate
    from lmpflow.simulate import runner

    def cannot_place(*args, **kwargs):
        raise RuntimeError("could not place particle 7")

    monkeypatch.setattr(generate, "gas", cannot_place)
    out = tmp_path / "new" / "run"
    with pytest.raises(RuntimeError, match="could not place"):
        runner.run(config.load("default", ["particles.n=50"]), out, progress=False)
    assert not (tmp_path / "new").exists()


STALL = {"name": "wd", "particles": {"n": 60, "seed": 3},
         "output": {"sample_every": 1_000_000, "checkpoint_every": 0},
         "stages": [{"type": "generate", "phi": 0.1},
                    {"type": "compress", "name": "slow", "strain_rate": 1e-3,
                     "until_phi": 0.2}]}


def test_the_watchdog_ends_a_run_without_progress_with_its_stacks(tmp_path):
    """Reliability item 7. One chunk of ~2e5 steps (sample_every = 1e6) under a 0.2 s
    watchdog is a run with no progress: it ends (exit 1) with the stacks of every thread in
    watchdog.0.txt, the LAMMPS call inside run_block among them; it resumes (watchdog off)
    to the series of the uninterrupted run; the run folder names the file as a stall."""
    from lmpflow.io.folder import RunFolder

    cfg = tmp_path / "wd.json"
    cfg.write_text(json.dumps(STALL))
    lmpflow = [str(BIN / "python"), "-m", "lmpflow", "run", "--no-progress"]
    whole = subprocess.run(lmpflow + [str(cfg), "--out", str(tmp_path / "whole")],
                           capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr
    assert not list((tmp_path / "whole").glob("watchdog.*"))  # an unused one is removed
    out = tmp_path / "stalled"
    stalled = subprocess.run(lmpflow + [str(cfg), "--out", str(out), "--watchdog", "0.2"],
                             capture_output=True, text=True, timeout=300)
    assert stalled.returncode == 1
    stacks = (out / "watchdog.0.txt").read_text()
    assert stacks.startswith("Timeout (0:00:00.200000)!") and "in run_block" in stacks
    assert "lammps" in stacks  # stopped inside the LAMMPS call, not after it
    assert RunFolder(out).stalled() == [out / "watchdog.0.txt"]  # what a sweep's reason names
    again = subprocess.run(lmpflow + ["--resume", str(out), "--watchdog", "0"],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    a, b = store.read_series(tmp_path / "whole"), store.read_series(out)
    np.testing.assert_array_equal(a["step"], b["step"])
    np.testing.assert_allclose(a["phi"], b["phi"], rtol=1e-12)


def test_the_watchdog_rearms_at_most_once_per_slack_and_still_fires(tmp_path, monkeypatch):
    """Feeding it every chunk re-arms faulthandler only when the slack (min(1 s, a tenth of
    the timeout)) has passed since the last arming (arming costs ~1 ms, as much as a small
    scene's chunk); a pause disarms, and the next feed arms at once; fed and then starved, it
    still fires (the real faulthandler, in a child process)."""
    import faulthandler

    from lmpflow.simulate.watchdog import Watchdog

    calls = []
    real = faulthandler.dump_traceback_later
    monkeypatch.setattr(faulthandler, "dump_traceback_later",
                        lambda *a, **k: (calls.append(a), real(*a, **k)))
    dog = Watchdog(30.0, tmp_path / "w.txt")
    for _ in range(1000):
        dog.feed()
    assert len(calls) == 1 and dog.slack == 1.0
    dog.pause()
    dog.feed()
    assert len(calls) == 2
    dog.close()
    code = ("import time; from pathlib import Path; from lmpflow.simulate.watchdog import "
            f"Watchdog\nd = Watchdog(0.5, Path({str(tmp_path / 'c.txt')!r}))\n"
            "for _ in range(100): d.feed(); time.sleep(0.001)\n"
            "time.sleep(5)\n")
    child = subprocess.run([str(BIN / "python"), "-c", code], capture_output=True, timeout=60)
    assert child.returncode != 0 and "Timeout" in (tmp_path / "c.txt").read_text()


def test_a_bad_watchdog_is_refused_before_any_work(tmp_path):
    from lmpflow.model import config
    from lmpflow.simulate import runner

    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(config.ConfigError, match="watchdog"):
            runner.run(config.from_dict(STALL), tmp_path / "r", watchdog=bad)
    assert not (tmp_path / "r").exists()


def test_the_disk_guard_asks_the_file_system_again_unless_a_sample_fits_a_fresh_reading(
        tmp_path, monkeypatch):
    """A series sample reuses a reading younger than ``fresh`` with twice the space needed;
    snapshots and checkpoints, stale readings and tight ones ask again (the guard itself on a
    real full disk: test_resume.test_a_full_disk_stops_the_run_cleanly...)."""
    from collections import namedtuple

    from lmpflow.simulate import disk

    calls, free = [], [10 << 20]
    usage_of = namedtuple("usage_of", "total used free")

    def usage(path):
        calls.append(path)
        return usage_of(total=1 << 30, used=0, free=free[0])

    monkeypatch.setattr(disk.shutil, "disk_usage", usage)
    guard = disk.DiskGuard(tmp_path, margin=1 << 20, fresh=60.0)
    assert guard.problem("series sample", small=True) is None and len(calls) == 1
    assert guard.problem("series sample", small=True) is None and len(calls) == 1
    assert guard.problem("checkpoint") is None and len(calls) == 2
    free[0] = 3 << 19  # 1.5 MiB: enough for the 1 MiB margin, not twice it
    guard.problem("checkpoint")
    assert guard.problem("series sample", small=True) is None and len(calls) == 4
    free[0] = 1 << 19
    assert "disk full" in guard.problem("series sample", small=True) and len(calls) == 5
    stale = disk.DiskGuard(tmp_path, fresh=0.0)
    stale.problem("series sample", small=True)
    stale.problem("series sample", small=True)
    assert len(calls) == 7


def test_sampling_leaves_the_trajectory_unchanged(tmp_path, monkeypatch):
    """Chunks (``run N start S0 stop S1 pre no``) and the samples between them (computes,
    contact snapshots, HDF5 writes) do not touch the dynamics, and the samples the plugin's
    fix lmpflow/sample takes inside a run are those the driver takes between runs: samples
    every 100 steps (one run per sample, or batches of them), every 700, and one chunk per
    stage give the same rows to the last bit, and the stages that stop at a pressure (fix
    halt) or a kinetic energy stop at the same steps; the time is step * dt (LAMMPS's own
    sums it run by run, so its last bits depend on the chunks). (A cadence checkpoint is left
    out: it starts a new run segment, ``pre yes``, whose re-sorting and rebuilding changes the
    roundoff.)"""
    stages = [{"type": "generate", "phi": 0.1, "velocity": 0.01},
              {"type": "compress", "name": "gas", "strain_rate": 1e-2, "until_phi": 0.55},
              {"type": "relax", "name": "rest", "max_steps": 6000, "until_ke": 1e-6},
              {"type": "compress", "name": "load", "strain_rate": 1e-3, "until_p": 2e-3}]
    rows, runs = {}, {}
    for name, every, batched in (("per sample", 100, False), ("batches", 100, True),
                                 ("batches of 700", 700, True), ("one chunk", 10**8, True)):
        s = config.from_dict({"name": "t", "particles": {"n": 150, "seed": 5}, "stages": stages,
                              "output": {"sample_every": every, "contacts_every": 3 * every,
                                         "checkpoint_every": 0}})
        runner.run(s, tmp_path / f"e{every}{batched}", progress=False,
                   hooks=runner.RunHooks(in_run_samples=batched))
        df = store.read_series(tmp_path / f"e{every}{batched}").set_index("step")
        np.testing.assert_array_equal(df["time"], df.index * s.integration.dt)
        rows[name] = df
        runs[name] = (tmp_path / f"e{every}{batched}" / "log.lammps").read_text().count(
            "\nrun ")
    assert runs["batches"] < runs["per sample"] / 2  # batches of 3: snapshots every 3
    assert rows["batches"].equals(rows["per sample"])
    ends = rows["one chunk"]  # one row per stage: its end
    assert len(ends) == 3 and ends["p"].iloc[-1] >= 2e-3 and ends["n_contacts"].iloc[-1] > 0
    for name in ("per sample", "batches of 700"):
        df = rows[name]
        common = df.index.intersection(rows["per sample"].index)
        assert len(common) > 20
        assert df.loc[common].equals(rows["per sample"].loc[common])
        last = df.groupby("stage").tail(1).drop(columns=["strain_rate"])
        assert last.equals(ends.drop(columns=["strain_rate"])), name


def test_batches_checkpoint_and_stop_where_single_samples_do(tmp_path, monkeypatch):
    """With cadence checkpoints (every 1500 steps, samples every 100, snapshots every 700) and
    a pressure stop checked every 330 steps (a stage that must stay one sample per chunk: a
    per-sample chunk sees the stop at sample steps that fix halt does not check), batches
    write their checkpoints at the steps single-sample chunks do, and give the same rows to
    the last bit."""
    stages = [{"type": "generate", "phi": 0.1, "velocity": 0.01},
              {"type": "compress", "name": "gas", "strain_rate": 1e-2, "until_phi": 0.55},
              {"type": "compress", "name": "load", "strain_rate": 1e-3, "until_p": 1e-3,
               "check_every": 330},
              {"type": "relax", "name": "rest", "max_steps": 3000}]
    rows, ckpts = {}, {}
    for batched in (False, True):
        s = config.from_dict({"name": "t", "particles": {"n": 150, "seed": 5}, "stages": stages,
                              "output": {"sample_every": 100, "contacts_every": 700,
                                         "checkpoint_every": 1500}})
        steps = []
        runner.run(s, tmp_path / f"b{batched}", progress=False, hooks=runner.RunHooks(
            in_run_samples=batched, after_checkpoint=lambda kind, step: steps.append(step)
            if kind == "resume" else None))
        rows[batched] = store.read_series(tmp_path / f"b{batched}")
        ckpts[batched] = steps
    assert len(ckpts[True]) > 20 and ckpts[True] == ckpts[False]
    assert rows[True].equals(rows[False])


def test_a_batch_holds_half_the_watchdog_time_at_the_last_pace():
    """BATCH samples without a watchdog; under one, one sample until a chunk's pace is known,
    then as many as half the watchdog's time allows (at least one, at most BATCH)."""
    from lmpflow.simulate import schedule

    def samples(seconds, pace):
        return schedule.batch_samples(seconds, pace, 500)

    assert samples(0.0, None) == samples(0.0, 1.0) == schedule.BATCH == 20
    assert samples(3600.0, None) == 1
    assert samples(3600.0, 1e-5) == schedule.BATCH  # 5 ms per sample
    assert samples(100.0, 0.01) == 10  # 5 s per sample: 10 in 50 s
    assert samples(100.0, 1.0) == 1  # a sample takes longer than the watchdog allows
