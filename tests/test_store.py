"""The HDF5 file's layout: snapshots as contiguous ragged arrays, written once per flush.

Every test writes with :class:`RunStore` and checks what is read back against the arrays it
wrote (built here, independently of the store), or against a file of the earlier layout (a
group per snapshot) written with plain h5py as lmpflow wrote it until this layout (``legacy_h5``).
"""

from __future__ import annotations

import os

import h5py
import numpy as np
import pytest
from legacy_h5 import downgrade

from lmpflow.contacts.stats import Contacts
from lmpflow.errors import DamagedFileError
from lmpflow.io import h5writer, store
from lmpflow.io.schema import COLUMNS

N = 40
FIELDS = ("id1", "id2", "delta_n", "fn", "ft", "sliding")


def contacts(rng: np.random.Generator, n: int) -> Contacts:
    ids = np.sort(rng.choice(np.arange(1, N + 1), size=(n, 2)), axis=1)
    return Contacts(ids[:, 0], ids[:, 1], rng.random(n) * 1e-3, rng.random(n), rng.random(n),
                    rng.random(n), rng.random(n) < 0.3, np.ones(n))


def row(i: int, branch: int = 0) -> dict[str, float]:
    return {**{c: float(i) + 0.5 for c in COLUMNS}, "step": 100 * i, "branch": branch,
            "stage": 1}


def expected(c: Contacts, x: np.ndarray | None, info: dict, box) -> dict:
    out = {"id1": c.id1, "id2": c.id2, "delta_n": c.delta, "fn": c.fn, "ft": c.ft,
           "sliding": c.sliding, **info, "box": np.asarray(box, float)}
    return out if x is None else {**out, "x": x}


def write(path, counts, flush_every=3, atoms=True, seed=0, branch=0, start=0):
    """A file of ``len(counts)`` rows, each with a snapshot of ``counts[k]`` contacts
    (positions on every second one if ``atoms``); the snapshots as expected on reading."""
    rng = np.random.default_rng(seed)
    s = store.RunStore(path, flush_every)
    if not path.exists():
        s.create({"config": "{}", "lmpflow_version": "test"})
    radius = rng.random(N) + 0.5
    want = []
    for k, n in enumerate(counts, start):
        c = contacts(rng, n)
        x = rng.random((N, 3)) * 10 if atoms and k % 2 == 0 else None
        info = {"step": 100 * k, "time": 0.25 * k, "phi": 0.6 + k * 1e-3, "p": 1e-3 * k,
                "stage": 1, "branch": branch}
        box = (10.0 + k, 10.0, 9.0)
        s.append(row(k, branch))
        s.add_snapshot(info, c, None if x is None else (x, radius), box)
        want.append(expected(c, x, info, box))
    s.flush()
    return want, radius


def assert_snapshot(got: dict, want: dict) -> None:
    assert set(got) == set(want), (set(got) ^ set(want))
    for k, v in want.items():
        np.testing.assert_array_equal(got[k], v, err_msg=k)


def objects(path) -> int:
    with h5py.File(path, "r") as f:
        names: list[str] = []
        f.visit(names.append)
        return len(names)


def test_snapshots_read_back_as_written(tmp_path):
    """Snapshots of 0 to 300 contacts, with and without positions, over several flushes: each
    reads back exactly, by every reader."""
    counts = [5, 0, 300, 17, 1, 0, 64]
    want, radius = write(tmp_path / "o.h5", counts)
    h5 = tmp_path / "o.h5"
    got = store.read_snapshots(h5)
    assert len(got) == store.snapshot_count(h5) == len(want)
    for g, w in zip(got, want):
        assert_snapshot(g, w)
    for k in (0, 2, 5, -1):
        assert_snapshot(store.read_snapshot(h5, k), want[k])
    for g, w in zip(store.iter_snapshots(h5), want):
        assert_snapshot(g, w)
    ids = store.read_run(h5).snapshots  # the default fields
    for g, w in zip(ids, want):
        assert_snapshot(g, {k: v for k, v in w.items() if k not in (*FIELDS[2:], "x")})
    assert store.read_snapshots(h5, ())[3]["step"] == 300
    np.testing.assert_array_equal(store.read_radii(h5), radius)
    assert store.read_series(h5)["step"].tolist() == [100 * k for k in range(len(counts))]
    with pytest.raises(IndexError):
        store.read_snapshot(h5, len(counts))
    with h5py.File(h5, "r") as f:  # the README's recipe, with h5py alone
        o = np.r_[0, np.cumsum(f["snapshots/count"])]
        np.testing.assert_array_equal(f["snapshots/contacts/fn"][o[2]:o[2 + 1]], want[2]["fn"])


def test_a_flush_appends_to_each_dataset_and_makes_no_objects(tmp_path):
    """The file holds as many HDF5 objects after 40 snapshots as after 1 (the earlier layout
    made a group and 7 datasets per snapshot, ~0.2 ms of HDF5's time each)."""
    h5 = tmp_path / "o.h5"
    write(h5, [10])
    one = objects(h5)
    write(h5, [10] * 39, seed=1, start=1)
    assert objects(h5) == one
    assert store.snapshot_count(h5) == 40
    with h5py.File(h5, "r") as f:
        assert f["snapshots/contacts/id1"].shape == (400,)
        assert f["snapshots/atoms/x"].shape == (20 * N, 3)     # every second one
        assert f["snapshots/contacts/fn"].fletcher32 and f["snapshots/count"].fletcher32


def test_truncation_keeps_a_prefix_and_appending_goes_on_from_it(tmp_path):
    h5 = tmp_path / "o.h5"
    want, _ = write(h5, [3, 8, 0, 5, 9])
    s = store.RunStore(h5)
    s.truncate_to(3, 2)
    assert s.counts() == (3, 2)
    more, _ = write(h5, [4, 6], seed=7, start=2)
    got = store.read_snapshots(h5)
    assert len(got) == 4
    for g, w in zip(got, want[:2] + more):
        assert_snapshot(g, w)
    with h5py.File(h5, "r") as f:  # nothing of the cut snapshots is left
        assert f["snapshots/contacts/id1"].shape == (3 + 8 + 4 + 6,)
    with pytest.raises(DamagedFileError, match="fewer than the 9 and 4"):
        s.truncate_to(9, 4)


def test_truncation_through_a_branch_step(tmp_path):
    h5 = tmp_path / "o.h5"
    write(h5, [2, 2, 2], branch=0)
    write(h5, [2, 2], branch=1, start=1)       # steps 100, 200 again, in branch 1
    s = store.RunStore(h5)
    s.truncate_through(1, 100)
    assert [(int(x["branch"]), int(x["step"])) for x in store.read_snapshots(h5, ())] == [
        (0, 0), (0, 100), (0, 200), (1, 100)]
    assert s.counts() == (4, 4)


def test_rows_past_the_count_are_ignored_and_missing_rows_are_damage(tmp_path):
    """``count`` is written last: a write cut short leaves rows beyond the offsets, which
    readers ignore; a column shorter than the counts say is a damaged file."""
    h5 = tmp_path / "o.h5"
    want, _ = write(h5, [3, 4])
    with h5py.File(h5, "a") as f:
        for name in FIELDS:
            d = f[f"snapshots/contacts/{name}"]
            d.resize((9,))
        f["snapshots/step"].resize((3,))
    for g, w in zip(store.read_snapshots(h5), want):
        assert_snapshot(g, w)
    with h5py.File(h5, "a") as f:
        f["snapshots/contacts/fn"].resize((5,))
    with pytest.raises(DamagedFileError, match="snapshots/contacts/fn: fewer rows"):
        store.read_snapshots(h5)


@pytest.mark.parametrize("rows", [1 << 20, 300])
def test_overwritten_bytes_in_a_contact_column_are_found(tmp_path, monkeypatch, rows):
    """Bytes overwritten in the third chunk of fn are found by :meth:`RunStore.verify`,
    also when it reads the column a block of ``rows`` at a time."""
    monkeypatch.setattr(h5writer, "VERIFY_ROWS", rows)
    h5 = tmp_path / "o.h5"
    write(h5, [1500, 1500])
    store.RunStore(h5).verify()
    with h5py.File(h5, "r") as f:
        assert f["snapshots/contacts/fn"].chunks == (1024,)
        at = f["snapshots/contacts/fn"].id.get_chunk_info(2).byte_offset
    with open(h5, "r+b") as f:
        f.seek(at + 40)
        f.write(b"\x13" * 16)
    with pytest.raises(DamagedFileError, match="/snapshots/contacts/fn is corrupted"):
        store.RunStore(h5).verify()


def test_a_file_of_the_earlier_layout_reads_the_same_and_upgrades(tmp_path):
    """A group per snapshot (the earlier layout): read as before; appending to it is refused;
    :meth:`RunStore.upgrade` rewrites it (attributes, series, checkpoints, radii kept) and it
    takes new snapshots."""
    new = tmp_path / "new.h5"
    want, _ = write(new, [3, 0, 12, 5])
    with h5py.File(new, "a") as f:
        f["checkpoints"].attrs["pz"] = '{"step": 100}'
    old = tmp_path / "old.h5"
    downgrade(new, old)
    with h5py.File(old, "r") as f:
        assert "snapshots" not in f and len(f["contacts"]) == 4
    for g, w in zip(store.read_snapshots(old), want):
        assert_snapshot(g, w)
    assert_snapshot(store.read_snapshot(old, 2), want[2])
    with pytest.raises(DamagedFileError, match="upgrade"):
        store.RunStore(old, flush_every=1).append(row(9))
    s = store.RunStore(old)
    s.truncate_to(4, 3)
    assert s.upgrade() and not s.upgrade()
    assert not list(tmp_path.glob("*.tmp"))
    for g, w in zip(store.read_snapshots(old), want[:3]):
        assert_snapshot(g, w)
    assert store.read_series(old).equals(store.read_series(new))
    np.testing.assert_array_equal(store.read_radii(old), store.read_radii(new))
    with h5py.File(old, "r") as f:
        assert "contacts" not in f and f["checkpoints"].attrs["pz"] == '{"step": 100}'
        assert f.attrs["config"] == "{}" and f.attrs["lmpflow_version"] == "test"
    more, _ = write(old, [7], seed=5, start=3)
    got = store.read_snapshots(old)
    assert len(got) == 4
    assert_snapshot(got[3], more[0])


def test_an_upgrade_that_fails_leaves_the_file_as_it_was(tmp_path, monkeypatch):
    new = tmp_path / "new.h5"
    write(new, [3, 4])
    old = tmp_path / "old.h5"
    downgrade(new, old)
    before = old.read_bytes()

    def fail(*args):
        raise OSError("no space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="no space"):
        store.RunStore(old).upgrade()
    assert old.read_bytes() == before and not list(tmp_path.glob("*.tmp"))


def test_a_snapshot_needs_its_info_and_may_lack_its_box(tmp_path):
    rng = np.random.default_rng(3)
    s = store.RunStore(tmp_path / "o.h5", flush_every=1)
    s.create({"config": "{}"})
    info = {"step": 5, "time": 0.5, "phi": 0.6, "p": 1e-3, "stage": 2, "branch": 0}
    with pytest.raises(ValueError, match=r"lacks \['phi'\]"):
        s.add_snapshot({k: v for k, v in info.items() if k != "phi"}, contacts(rng, 3))
    s.add_snapshot(info, contacts(rng, 3))
    s.append(row(0))
    got = store.read_snapshot(tmp_path / "o.h5", 0)
    assert np.isnan(got["box"]).all() and got["stage"] == 2 and "x" not in got
    assert store.read_radii(tmp_path / "o.h5") is None


class _Cut(BaseException):
    """Stands for SIGKILL in the middle of a write."""


def test_a_write_cut_inside_a_rewritten_chunk_is_repaired_from_its_journal(tmp_path,
                                                                         monkeypatch):
    """A kill while a flush rewrites a column's last, partial chunk in place can leave that
    chunk failing its checksum, rows of earlier flushes included (found by make fault: the
    resume was refused). Simulated: the write of /snapshots/contacts/id1's chunk torn (its
    bytes overwritten on disk) and the process 'killed'. verify() fails; recover() puts every
    dataset back to the last whole write from the journal, and the file reads as it was."""
    import pandas as pd

    path = tmp_path / "o.h5"
    s = store.RunStore(path, flush_every=1000)
    s.create({"config": "{}"})
    row = {c: 1.0 for c in store.COLUMNS}

    for k in range(3):
        s.append({**row, "step": k})
        s.add_snapshot({"step": k, "time": k, "phi": 0.5, "p": 0.01, "stage": 0,
                        "branch": 0}, contacts(np.random.default_rng(k), 300))
    s.flush()
    before = store.read_series(path), store.read_snapshots(path)
    append = h5writer.append_block

    def torn(g, name, block):
        append(g, name, block)
        if name == "id1":  # its partial chunk rewritten: tear it on disk, then "die"
            ds = g[name]
            info = ds.id.get_chunk_info_by_coord((0,))
            with open(path, "r+b") as raw:
                raw.seek(info.byte_offset)
                raw.write(b"\xff" * min(64, info.size))
            raise _Cut()

    with monkeypatch.context() as m:
        m.setattr(h5writer, "append_block", torn)
        s.append({**row, "step": 3})
        s.add_snapshot({"step": 3, "time": 3, "phi": 0.5, "p": 0.01, "stage": 0,
                        "branch": 0}, contacts(np.random.default_rng(3), 300))
        with pytest.raises(_Cut):
            s.flush()
    assert store.journal_path(path).exists()
    fresh = store.RunStore(path)  # the resumed process
    with pytest.raises(DamagedFileError, match="id1.*lmpflow run --resume. repairs it"):
        fresh.verify()
    assert fresh.recover()
    fresh.verify()
    assert not store.journal_path(path).exists()
    series, snaps = store.read_series(path), store.read_snapshots(path)
    pd.testing.assert_frame_equal(series, before[0])
    assert len(snaps) == 3
    for a, b in zip(snaps, before[1]):
        for k in ("id1", "id2", "fn", "sliding"):
            np.testing.assert_array_equal(a[k], b[k])
    assert not fresh.recover()  # nothing left to repair
