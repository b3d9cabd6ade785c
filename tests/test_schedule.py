"""The chunk schedule (lmpflow/simulate/schedule.py) against schedules computed by hand, and
the property the driver relies on: batches of samples snapshot and checkpoint at the steps
one-sample chunks do, and sample the same steps.

Pure functions: no LAMMPS here (the same schedules through the real LAMMPS:
test_runner.test_sampling_leaves_the_trajectory_unchanged and
test_batches_checkpoint_and_stop_where_single_samples_do).
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lmpflow.simulate.schedule import (
    BATCH,
    NEVER,
    Cadence,
    batch_samples,
    checkpoint_due,
    chunk_end,
    sample_at_or_after,
    samples_in_run,
    snapshot_due,
)

C = Cadence(sample_every=100, contacts_every=700, checkpoint_every=1500)


@pytest.mark.parametrize("before, s1, samples, last_snap, last_ckpt, end", [
    (0, 10_000, 1, NEVER, 0, 100),        # one sample: the next multiple of 100
    (0, 10_000, 20, NEVER, 0, 100),       # no snapshot yet: due at the first sample
    (0, 10_000, 20, 0, 0, 700),           # the next snapshot (700) before 20 samples (2000)
    (700, 10_000, 20, 700, 0, 1400),      # snapshot 1400 before checkpoint 1500
    (1400, 10_000, 20, 1400, 0, 1500),    # checkpoint 1500 before snapshot 2100
    (1500, 1_700, 20, 1400, 1500, 1700),  # the block's end
    (150, 10_000, 1, 0, 0, 200),          # from a step off the sample grid: back on it
    (0, 250, 20, 0, 0, 250),
])
def test_chunk_ends_computed_by_hand(before, s1, samples, last_snap, last_ckpt, end):
    assert chunk_end(before, s1, samples, C, last_snap, last_ckpt) == end


def test_a_cadence_off_the_sample_grid_ends_at_the_first_sample_after_it():
    """Snapshots every 700 steps, samples every 300: the snapshot due at 700 is taken at the
    sample at 900; a checkpoint due at 1250 (every 1000 from a stage end at 250), sampled
    every 100, at 1300."""
    snaps = Cadence(sample_every=300, contacts_every=700)
    assert chunk_end(0, 10**6, 20, snaps, 0, NEVER) == 900
    assert chunk_end(0, 10**6, 1, snaps, 0, NEVER) == 300
    ckpt = Cadence(sample_every=100, checkpoint_every=1000)
    assert chunk_end(250, 10**6, 20, ckpt, NEVER, 250) == 1300
    assert chunk_end(250, 10**6, 20, Cadence(sample_every=100), NEVER, 250) == 2200
    assert sample_at_or_after(700, 300) == 900 and sample_at_or_after(900, 300) == 900


def test_snapshot_and_checkpoint_due_by_hand():
    assert snapshot_due(700, 0, 700) and not snapshot_due(699, 0, 700)
    assert snapshot_due(0, NEVER, 700) and not snapshot_due(10**6, NEVER, 0)
    # aligned to the multiples of 700: the one in (700, 1400] is taken at 1500, not 1600
    assert snapshot_due(900, 0, 700) and not snapshot_due(1200, 900, 700)
    assert snapshot_due(1500, 900, 700)
    assert checkpoint_due(1500, 0, 1500) and not checkpoint_due(1499, 0, 1500)
    assert not checkpoint_due(10**9, 0, 0)


def test_batch_sizes_by_hand():
    """BATCH (20) without a watchdog; under a 100 s one, as many samples as fit in 50 s at the
    last chunk's pace: 0.5 s per sample (500 steps at 1 ms) -> 100, capped at 20; 10 s -> 5;
    a sample longer than 50 s -> 1; pace unknown -> 1."""
    assert BATCH == 20
    assert batch_samples(0.0, None, 500) == batch_samples(-1.0, 1.0, 500) == 20
    assert batch_samples(100.0, 1e-3, 500) == 20
    assert batch_samples(100.0, 0.02, 500) == 5
    assert batch_samples(100.0, 0.2, 500) == 1
    assert batch_samples(100.0, None, 500) == 1
    assert batch_samples(100.0, 0.0, 500) == 20  # a chunk too fast to time


def test_which_blocks_take_their_samples_inside_the_run():
    """Only where every stop is LAMMPS's and fix halt checks at every sample step."""
    kw = {"adaptive": False, "until_ek_ep": None, "stop_variable": None, "check_every": 1}
    assert samples_in_run(100, **kw)
    assert not samples_in_run(100, **{**kw, "adaptive": True})
    assert not samples_in_run(100, **{**kw, "until_ek_ep": 1e-3})
    assert samples_in_run(100, **{**kw, "stop_variable": "lf_stop", "check_every": 10})
    assert not samples_in_run(100, **{**kw, "stop_variable": "lf_stop", "check_every": 7})


def walk(cadence: Cadence, s0: int, s1: int, samples: int, last_snap: int,
         last_ckpt: int) -> tuple[list[int], list[int], list[int]]:
    """The driver's loop over one block, without LAMMPS: (sample steps, snapshot steps,
    checkpoint steps). A chunk's samples inside the run are its multiples of sample_every
    before its end; its end is the driver's own sample, which may snapshot and checkpoint."""
    step, sampled, snaps, ckpts = s0, [], [], []
    every = cadence.sample_every
    while step < s1:
        end = chunk_end(step, s1, samples, cadence, last_snap, last_ckpt)
        assert step < end <= s1
        sampled += [s for s in range(sample_at_or_after(step + 1, every), end, every)]
        sampled.append(end)
        step = end
        if snapshot_due(step, last_snap, cadence.contacts_every):
            snaps.append(step)
            last_snap = step
        if checkpoint_due(step, last_ckpt, cadence.checkpoint_every):
            ckpts.append(step)
            last_ckpt = step
    return sampled, snaps, ckpts


def test_the_walk_by_hand():
    """The first 3000 steps of C from a checkpoint at 0 with no snapshot yet."""
    one = walk(C, 0, 3000, 1, NEVER, 0)
    assert one == (list(range(100, 3001, 100)), [100, 700, 1400, 2100, 2800], [1500, 3000])
    assert walk(C, 0, 3000, BATCH, NEVER, 0) == one


@settings(max_examples=300, deadline=None)
@given(every=st.integers(1, 400), contacts=st.integers(0, 3000), ckpt=st.integers(0, 5000),
       s0=st.integers(0, 2000), length=st.integers(1, 20_000), samples=st.integers(2, BATCH),
       snap0=st.one_of(st.just(NEVER), st.integers(0, 2000)))
def test_batches_sample_snapshot_and_checkpoint_where_single_samples_do(
        every, contacts, ckpt, s0, length, samples, snap0):
    cadence = Cadence(every, contacts, ckpt)
    last_snap = min(snap0, s0)
    assert walk(cadence, s0, s0 + length, samples, last_snap, s0) == walk(
        cadence, s0, s0 + length, 1, last_snap, s0)
