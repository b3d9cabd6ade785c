"""SIGTERM and SIGINT to ``lmpflow run`` (reliability issue, third round, item 5).

Each signal, sent to a real ``lmpflow run`` process at a moment inside a stage, must stop it
at the end of its chunk with exit code 128 + the signal's number, ``state.json`` saying
``interrupted``, the resume command printed, no process left; the resume then gives the
uninterrupted run's series (the same rows, phi equal at matching steps). A second signal
stops it at once, still marked ``interrupted``. Every case is recorded for RELIABILITY.md.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fault_log import record
from test_resume import SCENE as BRANCHED
from test_resume import assert_same_run

from lmpflow.model import config
from lmpflow.simulate import runner

BIN = Path(sys.executable).parent

SCENE = {**BRANCHED, "stages": [*BRANCHED["stages"][:-1],
                                {**BRANCHED["stages"][-1], "max_steps": 60000}]}
"""test_resume's branched scene, its last stage 15 times longer (~70,000 steps in all): a
signal sent within a second of the first checkpoint finds it running."""


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    runner.run(config.from_dict(SCENE), out, progress=False)
    return out


def _state(out: Path) -> dict:
    try:
        return json.loads((out / "state.json").read_text())
    except (OSError, ValueError):
        return {}


def _start(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """``lmpflow run`` of the tiny branched scene, once its first checkpoint is committed
    (the run is inside its first compression then)."""
    cfg, out = tmp_path / "b.json", tmp_path / "run"
    cfg.write_text(json.dumps(SCENE))
    proc = subprocess.Popen([str(BIN / "lmpflow"), "run", str(cfg), "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not _state(out) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.005)
    assert _state(out), "no checkpoint within 120 s"
    return proc, out


def _no_process_writes(out: Path) -> bool:
    """Nobody holds the run's writer lock (a leftover process would)."""
    from lmpflow.io import runstate

    return not runstate.busy(out)


@pytest.mark.parametrize("sig, delay", [(signal.SIGTERM, 0.0), (signal.SIGTERM, 0.4),
                                        (signal.SIGINT, 0.0), (signal.SIGINT, 0.2),
                                        (signal.SIGINT, 0.6)])
def test_a_signal_stops_the_run_at_a_chunk_and_it_resumes(tmp_path, reference, sig, delay):
    proc, out = _start(tmp_path)
    time.sleep(delay)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    name = signal.Signals(sig).name
    case = f"{name} to lmpflow run {delay:.1f} s after its first checkpoint"
    st = _state(out)
    ok = (proc.returncode == 128 + sig and st.get("status") == "interrupted"
          and f"lmpflow run --resume --out {out}" in err and "Traceback" not in err)
    record("signals", case, "clear" if ok else "unclear", exit=proc.returncode,
           status=st.get("status"))
    assert proc.returncode == 128 + sig, err
    assert st["status"] == "interrupted" and name in st["error"], st
    assert f"interrupted by {name}" in err and f"lmpflow run --resume --out {out}" in err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert _no_process_writes(out)
    done = subprocess.run([str(BIN / "lmpflow"), "run", "--resume", "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_same_run(reference, out)
    record("signals", case + ", then --resume", "recovered")


def test_a_second_signal_stops_at_once_and_marks_the_run(tmp_path):
    proc, out = _start(tmp_path)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert _state(out)["status"] == "interrupted", _state(out)
    assert _no_process_writes(out)
    record("signals", "two SIGINTs to lmpflow run at once", "clear")


def test_a_signal_handler_is_only_a_flag():
    """Inside StopRequest, once the driver runs (``immediate`` off), the first signal sets
    the flag and returns; in the set-up it raises at once; the handlers before it come back
    on exit."""
    from lmpflow.simulate.signals import Interrupted, StopRequest

    before = signal.getsignal(signal.SIGTERM)
    with StopRequest() as stop, pytest.raises(Interrupted):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
    with StopRequest() as stop:
        stop.immediate = False
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert stop.signum == signal.SIGTERM
        with pytest.raises(Interrupted) as err:
            stop.check()
        assert err.value.exit_code == 143
        with pytest.raises(KeyboardInterrupt):  # the second
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
    assert signal.getsignal(signal.SIGTERM) == before


UNTIL_P = {"name": "p", "particles": {"n": 60, "seed": 3},
           "output": {"sample_every": 100, "checkpoint_every": 2000},
           "stages": [{"type": "generate", "phi": 0.3},
                      {"type": "compress", "name": "load", "strain_rate": 3e-2,
                       "until_p": 1e-3, "check_every": 10},
                      {"type": "relax", "name": "win", "max_steps": 3000}]}
"""A stage that ends on a LAMMPS stop condition (until_p), then another."""


def test_a_signal_in_the_chunk_that_ends_a_stage_resumes_to_the_same_series(tmp_path,
                                                                            monkeypatch):
    """The flag set in the chunk whose sample ends ``load`` (p >= until_p): the run stops at
    the next block's boundary, after the stage-end checkpoint, and the resume gives the
    uninterrupted run's rows (before, the checkpoint sat inside the ended stage and the
    resume ran one more check interval of it)."""
    ref = tmp_path / "ref"
    runner.run(config.from_dict(UNTIL_P), ref, progress=False)
    sent = []

    def flagged(stage, row):
        if not sent and row["p"] >= 1e-3 and stage == "load":
            sent.append(row["step"])
            os.kill(os.getpid(), signal.SIGTERM)  # the handler sets the flag
            time.sleep(0.01)

    out = tmp_path / "run"
    with pytest.raises(runner.RunInterrupted):
        runner.run(config.from_dict(UNTIL_P), out, progress=False,
                   hooks=runner.RunHooks(after_sample=flagged))
    assert len(sent) == 1
    assert _state(out)["status"] == "interrupted"
    runner.run(None, out, resume=True, progress=False)
    assert_same_run(ref, out)
    record("signals", "a signal in the chunk that ends an until_p stage, then --resume",
           "recovered")


def test_a_second_signal_while_the_first_is_carried_out_is_only_recorded(tmp_path,
                                                                        monkeypatch):
    """A signal that arrives while the run writes its stop checkpoint and state (here: after
    the stop checkpoint, and at the start of the record of the stop) does not cut them short:
    state.json says interrupted."""
    fail, sent = runner.record_failure, []

    def late(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # the user presses Ctrl-C again
        time.sleep(0.01)
        sent.append("record")
        return fail(*args, **kwargs)

    def first(stage, row):
        if row["step"] > 3000 and not sent:
            sent.append("first")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)

    def checkpointed(kind, step):
        if sent == ["first"]:  # the stop checkpoint: Ctrl-C again
            sent.append("checkpoint")
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)

    out = tmp_path / "run"
    with monkeypatch.context() as m:
        m.setattr(runner, "record_failure", late)
        with pytest.raises(runner.RunInterrupted):
            # checkpoints at stage ends only: the stop writes its own resume checkpoint
            scene = {**UNTIL_P, "output": {**UNTIL_P["output"], "checkpoint_every": 0}}
            runner.run(config.from_dict(scene), out, progress=False, hooks=runner.RunHooks(
                after_sample=first, after_checkpoint=checkpointed))
    assert sent == ["first", "checkpoint", "record"]
    assert _state(out)["status"] == "interrupted"
    record("signals", "a second signal while the stop is written", "clear")


def test_a_signal_after_the_files_of_the_set_up_leaves_a_folder_to_start_again(tmp_path):
    """SIGTERM once the HDF5 file exists but before the first step: exit 143, and the same
    --out starts again (the uncommitted files are discarded, not left to refuse it)."""
    from lmpflow.io import store as store_mod

    out = tmp_path / "run"
    create = store_mod.RunStore.create

    def then_signal(self, attrs):
        create(self, attrs)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)

    store_mod.RunStore.create = then_signal
    try:
        with pytest.raises(runner.RunInterrupted) as err:
            runner.run(config.from_dict(UNTIL_P), out, progress=False)
    finally:
        store_mod.RunStore.create = create
    assert err.value.exit_code == 143 and "start it again" in str(err.value)
    runner.run(config.from_dict(UNTIL_P), out, progress=False)
    assert _state(out)["status"] == "finished"
    record("signals", "SIGTERM after the set-up's files, then the same --out again",
           "recovered")


DENSE = {"name": "dense", "particles": {"n": 60, "seed": 3}, "material": {"mu": 0.5},
         "output": {"sample_every": 200, "checkpoint_every": 3000, "contacts_every": 1000,
                    "flush_every": 2},
         "stages": [{"type": "generate", "phi": 0.1},
                    {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.5},
                    {"type": "compress", "name": "load", "strain_rate": 3e-3, "until_p": 3e-3},
                    {"type": "relax", "name": "hold", "max_steps": 6000}]}
"""60 frictional spheres loaded past jamming (tangential histories, a chaotic packing: a
neighbour list rebuilt one step off parts the trajectories within a few thousand steps)."""


def test_a_signal_inside_a_jammed_load_resumes_to_the_same_bits(tmp_path):
    """The stop writes no checkpoint off the cadence (a new run segment there would part the
    resumed trajectory from the uninterrupted one: found by a new user, p off by 1e-4); the
    resume runs the steps since the last checkpoint again, exactly."""
    ref = tmp_path / "ref"
    runner.run(config.from_dict(DENSE), ref, progress=False)
    rows = {"n": 0}

    def ctrl_c(row):
        rows["n"] += 1
        if rows["n"] == 100:  # inside 'load', between two cadence checkpoints
            os.kill(os.getpid(), signal.SIGINT)

    out = tmp_path / "run"
    with pytest.raises(runner.RunInterrupted, match="resumes from its checkpoint at step"):
        runner.run(config.from_dict(DENSE), out, progress=False,
                   hooks=runner.RunHooks(after_record=ctrl_c))
    runner.run(None, out, progress=False, resume=True)
    assert_same_run(ref, out)
    record("signals", "SIGINT inside a jammed frictional load, resumed: the same bits", "clear")
