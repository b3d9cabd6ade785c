"""Resume never loses or duplicates data (reliability issue items 1, 2, 6).

A tiny scene with a branch (a ``restart`` stage back to an earlier checkpoint, where ``step``
falls back) is killed at chosen points of the checkpoint sequence and inside the branch, then
resumed; the series must equal the uninterrupted run's: the same (branch, step) rows, no gap,
no duplicate, phi equal at matching steps (phi is a function of the step alone under fix
deform trate). A kill is simulated in-process by an exception that no handler of the runner
catches (nothing more is written, as under SIGKILL), and once by SIGKILL of a real process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lmpflow.errors import DamagedFileError
from lmpflow.io import runstate, store
from lmpflow.model import config
from lmpflow.simulate import runner

BIN = Path(sys.executable).parent

SCENE = {"name": "b", "particles": {"n": 60, "seed": 3},
         "output": {"sample_every": 500, "checkpoint_every": 2000, "contacts_every": 1500,
                    "flush_every": 2},
         "stages": [{"type": "generate", "phi": 0.1},
                    {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.2},
                    {"type": "checkpoint", "name": "pz"},
                    {"type": "compress", "name": "more", "strain_rate": 3e-2,
                     "until_phi": 0.3},
                    {"type": "restart", "name": "br", "checkpoint": "pz"},
                    {"type": "relax", "name": "win", "max_steps": 4000}]}
"""About 14,000 steps of 60 spheres: 21 rows in branch 0, 9 in the branch (stage 5)."""


class Killed(BaseException):
    """Stands for SIGKILL: no ``except Exception`` / ``KeyboardInterrupt`` handler sees it."""


def scene() -> config.Scene:
    return config.from_dict(SCENE)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    runner.run(scene(), out, progress=False)
    return out


def snapshot_keys(run: Path) -> list[tuple[int, int]]:
    return [(int(s["branch"]), int(s["step"])) for s in store.read_snapshots(run, ())]


def assert_same_run(ref: Path, got: Path) -> float:
    """The resumed run holds the uninterrupted run's rows and snapshots; the largest phi
    difference at matching steps is returned (and bounded)."""
    a, b = store.read_series(ref), store.read_series(got)
    for col in ("branch", "stage", "step"):
        np.testing.assert_array_equal(b[col].to_numpy(), a[col].to_numpy(), err_msg=col)
    dphi = float(np.max(np.abs(a["phi"].to_numpy() - b["phi"].to_numpy())))
    assert dphi < 1e-12
    # the particles' trajectory too, bit for bit (phi is the box's alone while compressing)
    for col in ("p", "ek_ep", "z"):
        np.testing.assert_array_equal(b[col].to_numpy(), a[col].to_numpy(), err_msg=col)
    assert snapshot_keys(got) == snapshot_keys(ref)
    st, st_ref = (json.loads((r / "state.json").read_text()) for r in (got, ref))
    assert st["status"] == "finished"
    # its cost: the uninterrupted run's steps exactly (what the killed process did past its
    # checkpoint is redone, not counted), the wall and CPU time of every process that made it
    assert st["steps_run"] == st_ref["steps_run"] > 0
    spent = st["checkpoint"]["spent"]
    assert 0 < spent["steps_run"] <= st["steps_run"] and spent["cpu_seconds"] <= st["cpu_seconds"]
    assert st["wall_seconds"] >= spent["wall_seconds"] > 0
    return dphi


def kill_at(monkeypatch, owner: object, name: str, call: int, after: bool = False) -> None:
    """Make ``owner.name`` raise :class:`Killed` on its ``call``-th call (before it does
    anything, or just after it returned)."""
    original = getattr(owner, name)
    count = {"n": 0}

    def wrapped(*args, **kwargs):
        count["n"] += 1
        if count["n"] == call and not after:
            raise Killed(name)
        out = original(*args, **kwargs)
        if count["n"] == call:
            raise Killed(name)
        return out

    monkeypatch.setattr(owner, name, wrapped)


def kill_hooks(where: str, call: int) -> runner.RunHooks:
    """Hooks that raise :class:`Killed` just after the ``call``-th stored series row
    (``where = "record"``) or checkpoint stage (``"stage_checkpoint"``) of a run."""
    count = {"n": 0}

    def hit() -> None:
        count["n"] += 1
        if count["n"] == call:
            raise Killed(where)

    if where == "record":
        return runner.RunHooks(after_record=lambda row: hit())
    assert where == "stage_checkpoint", where
    return runner.RunHooks(after_checkpoint=lambda kind, step: hit() if kind == "stage" else None)


def killed_run(tmp_path: Path, monkeypatch, where: str, call: int,
               after: bool = False) -> Path:
    """A run killed at ``where``: a function of :mod:`lmpflow.io.runstate` (before or just
    after its ``call``-th call), or a run hook (:func:`kill_hooks`, always just after)."""
    out = tmp_path / "run"
    hooks = None
    with monkeypatch.context() as m:
        if where in ("record", "stage_checkpoint"):
            assert after, where
            hooks = kill_hooks(where, call)
        else:
            kill_at(m, runstate, where, call, after)
        with pytest.raises(Killed):
            runner.run(scene(), out, progress=False, hooks=hooks)
    assert json.loads((out / "state.json").read_text())["status"] == "running"
    return out


# (where, call): state.json write 8 and row 25 (record) are inside the branch (step < its
# checkpoint)
KILLS = [
    ("write_state", 3, False),    # restart + sidecar written, rows flushed, state.json not
    ("write_state", 8, False),    # the same inside the branch
    ("write_state", 8, True),     # state.json written, last.restart link not updated
    ("link_last", 8, True),       # links updated, old generations not pruned
    ("record", 25, True),         # mid-branch, rows flushed past the checkpoint
    ("record", 15, True),         # mid-stage in branch 0
    ("stage_checkpoint", 1, True),  # the pz checkpoint written, stage not ended
]


@pytest.mark.parametrize("where, call, after", KILLS)
def test_a_kill_at_each_point_resumes_to_the_uninterrupted_series(tmp_path, monkeypatch,
                                                                  reference, where, call,
                                                                  after):
    out = killed_run(tmp_path, monkeypatch, where, call, after)
    runner.run(None, out, resume=True, progress=False)
    assert_same_run(reference, out)


def test_resume_inside_the_branch_keeps_branch_0(tmp_path, monkeypatch, reference):
    """Item 1: truncating by searchsorted on ``step`` (not monotonic once the branch restarts
    from an earlier step) cut branch-0 rows and snapshots."""
    out = killed_run(tmp_path, monkeypatch, "record", 27, True)
    before = store.read_series(out)
    assert before["branch"].iloc[-1] == 1 and (before["branch"] == 0).sum() == 21
    runner.run(None, out, resume=True, progress=False)
    got = store.read_series(out)
    assert (got["branch"] == 0).sum() == 21
    assert_same_run(reference, out)


def test_a_kill_twice_in_a_row_still_resumes(tmp_path, monkeypatch, reference):
    out = killed_run(tmp_path, monkeypatch, "record", 10, True)
    with pytest.raises(Killed):
        runner.run(None, out, resume=True, progress=False, hooks=kill_hooks("record", 12))
    runner.run(None, out, resume=True, progress=False)
    assert_same_run(reference, out)


def test_sigkill_of_a_real_run_inside_the_branch(tmp_path, reference):
    cfg = tmp_path / "b.json"
    cfg.write_text(json.dumps(SCENE))
    out = tmp_path / "run"
    proc = subprocess.Popen([str(BIN / "python"), "-m", "lmpflow", "run", str(cfg), "--out",
                             str(out), "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    try:
        while time.time() < deadline:  # wait for a checkpoint inside the branch
            try:
                st = json.loads((out / "state.json").read_text())
            except (OSError, ValueError):
                st = {}
            if st.get("branch") == 1 and st.get("stage_index") == 5:
                break
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    st = json.loads((out / "state.json").read_text())
    assert st["status"] == "running" and st["branch"] == 1
    done = subprocess.run([str(BIN / "python"), "-m", "lmpflow", "run", "--resume", "--out",
                           str(out), "--no-progress"], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert_same_run(reference, out)


# -- damaged files: a clear error naming the file, or the previous good checkpoint ----------
def _interrupted(tmp_path: Path, monkeypatch) -> Path:
    """A run killed mid-branch with two checkpoint generations on disk."""
    return killed_run(tmp_path, monkeypatch, "record", 25, True)


def _flip_bytes(path: Path, offset: int, n: int = 256) -> None:
    data = bytearray(path.read_bytes())
    at = min(offset, max(len(data) - n, 0))
    data[at:at + n] = os.urandom(min(n, len(data)))[:len(data[at:at + n])]
    path.write_bytes(bytes(data))


def test_a_corrupted_checkpoint_falls_back_to_the_previous_one(tmp_path, monkeypatch,
                                                               reference, caplog):
    out = _interrupted(tmp_path, monkeypatch)
    st = json.loads((out / "state.json").read_text())
    newest = out / st["checkpoint"]["path"]
    assert st["previous"] is not None
    _flip_bytes(newest, 2000)
    with caplog.at_level("WARNING"):
        runner.run(None, out, resume=True, progress=False)
    assert "corrupted" in caplog.text and newest.name in caplog.text
    assert_same_run(reference, out)


def test_both_checkpoints_corrupted_is_a_clear_error_and_writes_nothing(tmp_path, monkeypatch):
    out = _interrupted(tmp_path, monkeypatch)
    st = json.loads((out / "state.json").read_text())
    for key in ("checkpoint", "previous"):
        _flip_bytes(out / st[key]["path"], 2000)
    before = sorted(p.name for p in out.iterdir())
    rows = len(store.read_series(out))
    with pytest.raises(DamagedFileError, match="no intact checkpoint.*corrupted"):
        runner.run(None, out, resume=True, progress=False)
    assert sorted(p.name for p in out.iterdir()) == before
    assert len(store.read_series(out)) == rows


@pytest.mark.parametrize("text, what", [
    ("", "empty"), ('{"config": {', "truncated"), ("[1, 2]", "not a state file"),
    ('{"stage_index": 1}', "no scene config"),
])
def test_a_damaged_state_file_is_named(tmp_path, monkeypatch, text, what):
    out = _interrupted(tmp_path, monkeypatch)
    (out / "state.json").write_text(text)
    with pytest.raises(DamagedFileError, match=f"state.json: {what}"):
        runner.run(None, out, resume=True, progress=False)


@pytest.mark.parametrize("spent", [{"wall_seconds": -1.0, "cpu_seconds": 1.0, "steps_run": 5},
                                   {"wall_seconds": 1.0, "steps_run": 5}, "fast", None])
def test_a_damaged_cost_record_is_named(tmp_path, monkeypatch, spent):
    """A checkpoint's ``spent`` that is not a table of the three non-negative costs: named,
    and nothing run (None, as in a state written before costs, resumes)."""
    out = _interrupted(tmp_path, monkeypatch)
    st = json.loads((out / "state.json").read_text())
    st["checkpoint"]["spent"] = spent
    (out / "state.json").write_text(json.dumps(st))
    if spent is None:
        runner.run(None, out, resume=True, progress=False)
        done = json.loads((out / "state.json").read_text())
        assert done["status"] == "finished" and done["steps_run"] > 0
        return
    rows = len(store.read_series(out))
    with pytest.raises(DamagedFileError, match="checkpoint.spent = .*allowed a table of "
                       "wall_seconds, cpu_seconds, steps_run"):
        runner.run(None, out, resume=True, progress=False)
    assert len(store.read_series(out)) == rows


def test_stage_index_out_of_range_does_not_finish_the_run(tmp_path, monkeypatch):
    out = _interrupted(tmp_path, monkeypatch)
    st = json.loads((out / "state.json").read_text())
    st["stage_index"] = st["checkpoint"]["stage_index"] = 99
    (out / "state.json").write_text(json.dumps(st))
    with pytest.raises(DamagedFileError, match="stage_index = 99: allowed an integer 0 to 6"):
        runner.run(None, out, resume=True, progress=False)
    assert json.loads((out / "state.json").read_text())["status"] == "running"


@pytest.mark.parametrize("how", ["truncate", "empty", "delete"])
def test_a_damaged_sidecar_falls_back_or_is_named(tmp_path, monkeypatch, reference, how):
    out = _interrupted(tmp_path, monkeypatch)
    st = json.loads((out / "state.json").read_text())
    side = (out / st["checkpoint"]["path"]).with_suffix(".json")
    if how == "delete":
        side.unlink()
    else:
        side.write_text(side.read_text()[:40] if how == "truncate" else "")
    runner.run(None, out, resume=True, progress=False)
    assert_same_run(reference, out)


@pytest.mark.parametrize("keep", [0.5, 0.0])
def test_a_truncated_hdf5_file_is_a_clear_error(tmp_path, monkeypatch, keep):
    out = _interrupted(tmp_path, monkeypatch)
    h5 = out / "observables.h5"
    h5.write_bytes(h5.read_bytes()[:int(h5.stat().st_size * keep)])
    with pytest.raises(DamagedFileError, match="observables.h5"):
        runner.run(None, out, resume=True, progress=False)


def test_an_hdf5_file_with_fewer_rows_than_recorded_is_refused(tmp_path, monkeypatch):
    out = _interrupted(tmp_path, monkeypatch)
    s = store.RunStore(out / "observables.h5")
    s.truncate_to(5, 0)
    with pytest.raises(DamagedFileError, match="fewer than the .* recorded"):
        runner.run(None, out, resume=True, progress=False)


def test_a_corrupted_branch_checkpoint_is_named_before_lammps_reads_it(tmp_path, monkeypatch):
    """The branch's restart (checkpoints/pz.restart) is verified against its sidecar's sha256
    before read_restart: 256 random bytes in it made LAMMPS hang."""
    out = killed_run(tmp_path, monkeypatch, "record", 15, True)
    _flip_bytes(out / "checkpoints" / "pz.restart", 1500)
    with pytest.raises(DamagedFileError, match="pz.restart: corrupted"):
        runner.run(None, out, resume=True, progress=False)
    st = json.loads((out / "state.json").read_text())
    assert st["status"] == "failed" and "pz.restart" in st["error"]


def test_legacy_state_without_row_counts_truncates_by_branch_and_step(tmp_path, monkeypatch,
                                                                      reference):
    """A state file written before row counts: truncation by (branch, step), not by step."""
    out = _interrupted(tmp_path, monkeypatch)
    st = json.loads((out / "state.json").read_text())
    legacy = {k: st[k] for k in ("config", "stage_index", "steps_done", "step", "branch",
                                 "status")}
    (out / "state.json").write_text(json.dumps(legacy))
    ck = out / "checkpoints"
    for suffix in (".restart", ".json"):  # the one checkpoint of the old layout
        (ck / f"last{suffix}").unlink()
        (ck / f"last{suffix}").write_bytes(
            (out / st["checkpoint"]["path"]).with_suffix(suffix).read_bytes())
    runner.run(None, out, resume=True, progress=False)
    a, b = store.read_series(reference), store.read_series(out)
    np.testing.assert_array_equal(b["step"].to_numpy(), a["step"].to_numpy())
    np.testing.assert_array_equal(b["branch"].to_numpy(), a["branch"].to_numpy())


# -- the command line: one line naming the file, exit code 2, no traceback -------------------
def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "python"), "-m", "lmpflow", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("damage", ["truncate", "overwrite", "delete"])
def test_summary_report_and_plot_name_a_damaged_hdf5_file(tmp_path, reference, damage):
    import shutil

    import h5py

    run = tmp_path / "run"
    shutil.copytree(reference, run)
    h5 = run / "observables.h5"
    if damage == "truncate":
        h5.write_bytes(h5.read_bytes()[:h5.stat().st_size // 3])
    elif damage == "overwrite":  # bytes inside the phi series: caught by its checksum
        with h5py.File(h5, "r") as f:
            at = f["series/phi"].id.get_chunk_info(0).byte_offset
        with open(h5, "r+b") as f:
            f.seek(at + 8)
            f.write(b"\x13" * 16)
    else:
        h5.unlink()
        h5.mkdir()  # a folder where the file was
    for args in (["summary", str(run)], ["report", str(run), "--out", str(tmp_path / "rep")],
                 ["plot", str(run)]):
        done = _cli(*args)
        assert done.returncode == 2, (args, done.stderr)
        assert "Traceback" not in done.stderr and "observables.h5" in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("text", ["", '{"config": {"na', "null"])
def test_resume_on_the_command_line_names_a_damaged_state_file(tmp_path, monkeypatch, text):
    out = _interrupted(tmp_path, monkeypatch)
    (out / "state.json").write_text(text)
    done = _cli("run", "--resume", "--out", str(out), "--no-progress")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "state.json" in done.stderr


def test_a_sweep_reads_a_damaged_state_file_as_unfinished(tmp_path):
    from lmpflow.studies import sweep

    (tmp_path / "state.json").write_text('{"status": "runn')
    assert sweep.run_status(tmp_path) == "resume"


def test_bytes_overwritten_in_the_series_stop_the_resume(tmp_path, monkeypatch):
    """Resume reads every dataset (Fletcher-32) before it appends to a damaged file."""
    import h5py

    out = _interrupted(tmp_path, monkeypatch)
    h5 = out / "observables.h5"
    with h5py.File(h5, "r") as f:
        at = f["series/p"].id.get_chunk_info(0).byte_offset
    with open(h5, "r+b") as f:
        f.seek(at + 8)
        f.write(b"\x13" * 16)
    with pytest.raises(DamagedFileError, match=r"dataset /series/p is corrupted"):
        runner.run(None, out, resume=True, progress=False)


def test_a_run_killed_under_the_earlier_file_layout_resumes(tmp_path, monkeypatch,
                                                           reference):
    """A run killed mid-branch whose HDF5 file is of the earlier layout (a group per
    snapshot) is rewritten in the current one on resume and ends as the uninterrupted run
    does."""
    import h5py
    from legacy_h5 import downgrade

    out = _interrupted(tmp_path, monkeypatch)
    h5 = out / "observables.h5"
    downgrade(h5, tmp_path / "old.h5")
    os.replace(tmp_path / "old.h5", h5)
    assert store.snapshot_count(h5) > 0
    runner.run(None, out, resume=True, progress=False)
    assert_same_run(reference, out)
    with h5py.File(h5, "r") as f:
        assert "contacts" not in f and "snapshots" in f


def test_a_branch_takes_contact_snapshots_from_its_start(reference):
    """The snapshot cadence restarts with a branch: it restarts from an earlier step, and
    continuing branch 0's cadence left it without snapshots until it passed branch 0's last
    step (analyse_run brackets events with snapshots of the branch)."""
    keys = snapshot_keys(reference)
    assert [s for b, s in keys if b == 1] == [6500, 7500, 9000]
    assert [s for b, s in keys if b == 0] == [500, 1500, 3000, 4500, 6000, 7500, 9000]


DISK_SCENE = {"name": "df", "particles": {"n": 200, "seed": 3},
              "output": {"sample_every": 200, "checkpoint_every": 2000,
                         "contacts_every": 1000, "flush_every": 2},
              "stages": [{"type": "generate", "phi": 0.1},
                         {"type": "compress", "name": "gas", "strain_rate": 3e-2,
                          "until_phi": 0.4},
                         {"type": "checkpoint", "name": "pz"},
                         {"type": "relax", "name": "settle", "max_steps": 20000}]}
"""About 32,000 steps of 200 spheres writing 1.8 MB: more than the 2.5 MB tmpfs leaves."""


@pytest.fixture
def small_disk(tmp_path):
    """A 2.5 MB tmpfs (root only; skipped where mounting is not allowed), unmounted after."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2500k", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_stops_the_run_cleanly_and_it_resumes_once_space_is_back(tmp_path,
                                                                              small_disk):
    """Reliability item 4, on a real full file system. Before: h5py tracebacks, then a bus
    error (rc 135), state.json left 'running', a partial last.<gen>.restart.tmp. Now: exit 1
    with one message ('disk full', the MiB free and needed), every file readable, no temp
    file; after the tmpfs is grown, resume gives the uninterrupted run's series."""
    cfg = tmp_path / "df.json"
    cfg.write_text(json.dumps(DISK_SCENE))
    lmpflow = [str(BIN / "python"), "-m", "lmpflow", "run", "--no-progress"]
    whole = subprocess.run(lmpflow + [str(cfg), "--out", str(tmp_path / "whole")],
                           capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr
    out = small_disk / "r"
    full = subprocess.run(lmpflow + [str(cfg), "--out", str(out)], capture_output=True,
                          text=True, timeout=300)
    assert full.returncode == 1, full.stderr
    assert "Traceback" not in full.stderr and "disk full" in full.stderr
    assert "MiB free" in full.stderr and "--resume" in full.stderr
    st = runstate.read_state(out)
    assert st["status"] == "failed" and "disk full" in st["error"]
    assert not list(out.rglob("*.tmp"))
    store.RunStore(out / "observables.h5").verify()  # checksums of every dataset
    subprocess.run(["mount", "-o", "remount,size=50m", str(small_disk)], check=True)
    again = subprocess.run(lmpflow + ["--resume", str(out)], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    a, b = store.read_series(tmp_path / "whole"), store.read_series(out)
    np.testing.assert_array_equal(a["step"], b["step"])
    np.testing.assert_array_equal(a["phi"], b["phi"])


def _row(i: int) -> dict[str, float]:
    from lmpflow.io.schema import COLUMNS
    return {c: float(i) for c in COLUMNS}


def test_background_writes_land_in_order_and_are_waited_for(tmp_path):
    """A serial run's store writes full buffers in a thread: the rows arrive in order, every
    reading call waits for the write, and the bytes of the largest write are known."""
    s = store.RunStore(tmp_path / "o.h5", flush_every=3, background=True)
    s.create({"config": "{}"})
    for i in range(10):
        s.append(_row(i))
    assert s.counts() == (10, 0)          # waits for the thread, then writes the last row
    s.close()
    series = store.read_series(tmp_path / "o.h5")
    assert series["step"].tolist() == list(range(10))
    assert series["phi"].tolist() == [float(i) for i in range(10)]
    assert s.largest_write > 0


def test_a_failed_background_write_is_raised_by_the_next_call(tmp_path):
    """A write that fails in the thread (here: the file replaced by a folder) is not lost: the
    next flush raises it, and its rows stay buffered, written by a flush that can."""
    s = store.RunStore(tmp_path / "o.h5", flush_every=2, background=True)
    s.create({"config": "{}"})
    (tmp_path / "o.h5").unlink()
    (tmp_path / "o.h5").mkdir()           # h5py cannot open a folder
    s.append(_row(0))
    s.append(_row(1))                     # the thread's write fails
    s.append(_row(2))
    with pytest.raises(OSError):
        s.flush()
    (tmp_path / "o.h5").rmdir()
    s.create({"config": "{}"})
    s.flush()
    s.close()
    assert store.read_series(tmp_path / "o.h5")["step"].tolist() == [0, 1, 2]
