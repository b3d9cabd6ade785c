"""Data safety (reliability issue, third round, items 1 and 2): a reader never stops or changes
a writer, and nothing lmpflow does deletes a file it did not write.

Both run through the real LAMMPS wheel and the real HDF5 library: a tiny scene is run with and
without readers polling its file, and the two files must hold the same series and snapshots.
Every case is recorded (``tests/fault_log.py``) for RELIABILITY.md.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fault_log import record

from lmpflow.errors import ForeignFilesError
from lmpflow.io import store
from lmpflow.io.folder import RunFolder
from lmpflow.model import config
from lmpflow.simulate import runner

BIN = Path(sys.executable).parent

SCENE = {"name": "safe", "particles": {"n": 60, "seed": 3},
         "output": {"sample_every": 100, "checkpoint_every": 2000, "contacts_every": 500,
                    "flush_every": 2},
         "stages": [{"type": "generate", "phi": 0.1},
                    {"type": "compress", "name": "gas", "strain_rate": 3e-2, "until_phi": 0.3},
                    {"type": "checkpoint", "name": "pz"},
                    {"type": "relax", "name": "rest", "max_steps": 4000}]}
"""About 15,000 steps of 60 spheres, a flush every 2 samples: ~75 writes of the file."""


@pytest.fixture(scope="module")
def quiet_run(tmp_path_factory) -> Path:
    """The scene run with nobody reading its file."""
    out = tmp_path_factory.mktemp("quiet") / "run"
    runner.run(config.from_dict(SCENE), out, progress=False)
    return out


def assert_same_file(ref: Path, got: Path) -> None:
    """Same series (every column, bit for bit) and the same snapshots' contacts."""
    a, b = store.read_series(ref), store.read_series(got)
    assert len(a) == len(b) > 50
    for c in a.columns:
        np.testing.assert_array_equal(b[c].to_numpy(), a[c].to_numpy(), err_msg=c)
    sa, sb = store.read_snapshots(ref), store.read_snapshots(got)
    assert len(sa) == len(sb) > 5
    for x, y in zip(sa, sb):
        for k in ("id1", "id2", "fn", "ft"):
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)


def _poll(h5: Path, stop: threading.Event, seen: list[int], errors: list[str]) -> None:
    """Read the series through the public API every 20 ms until ``stop``."""
    while not stop.is_set():
        if h5.exists():
            try:
                seen.append(len(store.read_series(h5)))
            except Exception as err:  # noqa: BLE001 - every failure is the finding
                errors.append(f"{type(err).__name__}: {err}")
        time.sleep(0.02)


def test_a_reader_polling_a_running_run_neither_stops_nor_changes_it(tmp_path, quiet_run):
    """``read_series`` every 20 ms in this process while the run writes: the run finishes,
    every read succeeds and sees a growing series, and the file equals the quiet run's."""
    out = tmp_path / "run"
    stop, seen, errors = threading.Event(), [], []
    reader = threading.Thread(target=_poll, args=(RunFolder(out).h5, stop, seen, errors))
    reader.start()
    try:
        runner.run(config.from_dict(SCENE), out, progress=False)
    finally:
        stop.set()
        reader.join()
    assert not errors, errors[:3]
    assert len(seen) > 10 and seen == sorted(seen) and 0 < seen[-1] <= len(
        store.read_series(out))  # the last poll may come before the run's last flush
    assert_same_file(quiet_run, out)
    record("data safety", "read_series every 20 ms while the run writes (same process)",
           "accepted", reads=len(seen))


def test_a_file_held_open_by_another_process_does_not_stop_the_run(tmp_path, quiet_run):
    """A notebook's ``h5py.File(path, "r")`` held open (with HDF5's default file locking)
    for the whole run, from another process, while ``lmpflow run`` writes: exit 0 and the
    quiet run's file."""
    cfg, out = tmp_path / "safe.json", tmp_path / "run"
    cfg.write_text(json.dumps(SCENE))
    h5 = RunFolder(out).h5
    holder = subprocess.Popen([str(BIN / "python"), "-c", (
        "import sys, time, h5py, pathlib\n"
        "p = pathlib.Path(sys.argv[1])\n"
        "while not p.exists(): time.sleep(0.005)\n"
        "time.sleep(0.05)\n"
        "f = h5py.File(p, 'r')\n"
        "print('open', flush=True)\n"
        "time.sleep(600)\n"), str(h5)], stdout=subprocess.PIPE, text=True)
    try:
        run = subprocess.Popen([str(BIN / "python"), "-m", "lmpflow", "run", str(cfg),
                                "--out", str(out), "--no-progress"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert holder.stdout.readline().strip() == "open"  # held before the run ends
        _, err = run.communicate(timeout=300)
        assert holder.poll() is None  # still holding it
    finally:
        holder.kill()
        holder.wait()
    assert run.returncode == 0, err
    assert_same_file(quiet_run, out)
    record("data safety", "h5py.File(observables.h5, 'r') held open by another process for "
           "the whole run", "accepted")


def test_a_reader_sees_the_last_flush_of_a_file_being_written(tmp_path):
    """Between flushes the file on disk is whole: a reader of a live store sees every row of
    the flushes so far, and none of the buffer; a read in progress (its shared lock held)
    delays a write, it does not fail it."""
    path = tmp_path / "o.h5"
    s = store.RunStore(path, flush_every=3, background=True)
    s.create({"config": "{}"})
    row = {c: 1.0 for c in store.COLUMNS}
    for i in range(7):
        s.append({**row, "step": i})
    s.wait()
    assert list(store.read_series(path)["step"]) == list(range(6))
    with store.guard(path, exclusive=False):  # a reader mid-read
        for i in range(7, 9):
            s.append({**row, "step": i})  # the second write waits in the writer thread
        time.sleep(0.2)
        assert s.writing
    s.flush()
    s.close()
    assert list(store.read_series(path)["step"]) == list(range(9))


# -- nothing deletes what lmpflow did not make ----------------------------------------------
@pytest.mark.parametrize("where", ["notes.txt", "checkpoints/mine.txt", "mydata/",
                                   "checkpoints/notes.json", "checkpoints/my_packing.restart",
                                   "ladder_row_notes_by_me.json", "watchdog.my-todo.txt",
                                   "scene.json.bak"])
def test_clear_refuses_a_run_folder_with_a_foreign_file_and_removes_nothing(quiet_run,
                                                                            tmp_path, where):
    out = tmp_path / "run"
    subprocess.run(["cp", "-a", str(quiet_run), str(out)], check=True)
    target = out / where.rstrip("/")
    if where.endswith("/"):
        target.mkdir()
        (target / "x.csv").write_text("1,2\n")
    else:
        target.write_text("mine")
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    with pytest.raises(ForeignFilesError, match=where.rstrip("/")):
        RunFolder(out).clear()
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    record("data safety", f"clear() a run folder holding {where}", "clear")


def test_clear_refuses_a_run_being_written_and_a_link(tmp_path, quiet_run):
    """A run another process writes (its writer lock held) is not cleared, nor is a link
    to a run folder (its target's files would go)."""
    from lmpflow.io import runstate

    out = tmp_path / "run"
    subprocess.run(["cp", "-a", str(quiet_run), str(out)], check=True)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    ready, done = threading.Event(), threading.Event()

    def writer() -> None:
        with runstate.writer_lock(out):
            ready.set()
            done.wait(30)

    t = threading.Thread(target=writer)
    t.start()
    ready.wait(30)
    try:
        with pytest.raises(ForeignFilesError, match="another process"):
            RunFolder(out).clear()
    finally:
        done.set()
        t.join()
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    link = tmp_path / "link"
    link.symlink_to(out)
    with pytest.raises(ForeignFilesError, match="a link"):
        RunFolder(link).clear()
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    record("data safety", "clear() a run being written, and a link to a run", "clear")


def test_clear_removes_a_previous_run_whole(quiet_run, tmp_path):
    out = tmp_path / "run"
    subprocess.run(["cp", "-a", str(quiet_run), str(out)], check=True)
    assert RunFolder(out).foreign() == []
    RunFolder(out).clear()
    assert not out.exists()


@pytest.mark.parametrize("content", ["run+notes", "notes only"])
def test_demo_refuses_a_folder_with_a_users_file(tmp_path, quiet_run, content):
    """``lmpflow demo --out DIR``: DIR holding a user's file (beside a run or not) is refused
    in one line naming the file, exit 2, before any work, and left as it was."""
    out = tmp_path / "demo"
    if content == "run+notes":
        subprocess.run(["cp", "-a", str(quiet_run), str(out)], check=True)
    else:
        out.mkdir()
    (out / "notes.txt").write_text("my notes")
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    done = subprocess.run([str(BIN / "lmpflow"), "demo", "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=60)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "notes.txt" in lines[0], done.stderr
    assert "Traceback" not in done.stderr
    assert (out / "notes.txt").read_text() == "my notes"
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    record("data safety", f"demo --out a folder holding a user's file ({content})", "clear")


def test_a_status_probe_does_not_turn_a_starting_writer_away(tmp_path):
    """``lmpflow status`` probes a run's writer lock shared (runstate.busy); a writer that
    starts during the probe waits for it instead of ending with exit 3 (BusyError), while a
    lock held for longer than the writer's patience is still another writer."""
    import fcntl
    import os

    from lmpflow.io import runstate

    out = tmp_path / "run"
    out.mkdir()
    lock = RunFolder(out).lock
    lock.touch()

    def hold(seconds: float) -> threading.Thread:
        fd = os.open(lock, os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_SH)

        def release() -> None:
            time.sleep(seconds)
            os.close(fd)

        t = threading.Thread(target=release)
        t.start()
        return t

    t = hold(0.1)
    with runstate.writer_lock(out):
        assert runstate.busy(out)
    t.join()
    t = hold(3.0)
    with pytest.raises(runstate.BusyError):
        with runstate.writer_lock(out):
            pass
    t.join()
    record("data safety", "a writer starting while status probes its lock", "accepted")


def test_a_waiting_write_goes_before_the_reads_that_come_after_it(tmp_path):
    """The turnstile: while a read holds the file, a write waits; a read that comes after
    the write began waiting gets the file only after the write (readers polling back to back
    would otherwise keep a shared lock held forever, and a serial run's LAMMPS waits for its
    writes)."""
    path = tmp_path / "o.h5"
    s = store.RunStore(path, flush_every=1)
    s.create({"config": "{}"})
    order: list[str] = []
    first_read, release = threading.Event(), threading.Event()

    def long_read() -> None:
        with store.guard(path, exclusive=False):
            first_read.set()
            release.wait(30)
        order.append("first read done")

    def write() -> None:
        with store.guard(path, exclusive=True):
            order.append("write")

    def late_read() -> None:
        with store.guard(path, exclusive=False):
            order.append("late read")

    a = threading.Thread(target=long_read)
    a.start()
    first_read.wait(30)
    b = threading.Thread(target=write)
    b.start()
    time.sleep(0.2)  # the write waits, holding the gate
    c = threading.Thread(target=late_read)
    c.start()
    time.sleep(0.2)
    assert order == []  # neither the write nor the late read has the file
    release.set()
    for t in (a, b, c):
        t.join(30)
    assert order.index("write") < order.index("late read"), order
    record("data safety", "a read that comes while a write waits queues behind it", "clear")


@pytest.mark.parametrize("mine", ["notes.txt", "checkpoints/important.restart", "data/"])
def test_a_run_refuses_an_out_folder_holding_a_users_files(tmp_path, mine):
    """`lmpflow run --out DIR` where DIR holds files lmpflow did not write (the new-user
    trial's folder with its own checkpoints/important.restart): one line naming them, exit
    2, before any work; the folder is left exactly as it was."""
    out = tmp_path / "out"
    target = out / mine
    if mine.endswith("/"):
        target.mkdir(parents=True)
        (target / "x.csv").write_text("1\n")
    else:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text("keep\n")
    before = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    done = subprocess.run([str(BIN / "lmpflow"), "run", "docs/guide/examples/first.toml",
                           "--out", str(out)], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 2, done.stderr
    assert "holds files lmpflow did not write" in done.stderr
    assert mine.rstrip("/") in done.stderr and "Traceback" not in done.stderr
    assert "estimate" not in done.stderr  # refused before the estimate is printed
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == before
    record("data safety", f"run --out a folder holding a user's {mine}", "refused")


def test_a_run_refuses_a_folder_holding_a_run_before_its_estimate(tmp_path):
    """`lmpflow run --out DIR` where DIR already holds a run (its state.json): one line
    saying so, exit 2, and no cost estimate first (the trial's finding: it printed the
    estimate of a run it then refused); the folder is untouched."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "state.json").write_text('{"status": "finished"}\n')
    done = subprocess.run([str(BIN / "lmpflow"), "run", "docs/guide/examples/first.toml",
                           "--out", str(out)], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 2, done.stderr
    assert "already holds a run" in done.stderr, done.stderr
    assert "estimate" not in done.stderr and "Traceback" not in done.stderr
    assert [p.name for p in out.iterdir()] == ["state.json"]
    record("data safety", "run --out a folder holding a run", "refused before its estimate")
