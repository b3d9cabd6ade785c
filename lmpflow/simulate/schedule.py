"""The chunk schedule of a run block: where each ``run N`` chunk ends, how many samples it holds,
and when a contact snapshot or a cadence checkpoint is due.

Pure functions on integers (steps) and a :class:`Cadence`; no LAMMPS, no file. The driver
(:mod:`lmpflow.simulate.runner`) asks them before every chunk. A chunk of one sample ends at the
next multiple of ``sample_every``; a batch of samples (taken inside the run by the plugin's
``fix lmpflow/sample``) ends at the first sample step at which a snapshot or a checkpoint is due,
at most ``samples`` samples on: the steps at which one-sample chunks would snapshot and
checkpoint, so that batches leave the series and the checkpoints where they were.
"""

from __future__ import annotations

from dataclasses import dataclass

BATCH = 20
"""Most samples one chunk holds where the samples are taken inside the run."""

NEVER = -(10**18)
"""The step of a snapshot or checkpoint that has not happened (every cadence is due)."""


@dataclass(frozen=True)
class Cadence:
    """A run's output cadences, in steps (0: never)."""

    sample_every: int
    contacts_every: int = 0
    checkpoint_every: int = 0

    @classmethod
    def of(cls, output: object) -> Cadence:
        """The cadences of a scene's ``output`` section."""
        return cls(int(getattr(output, "sample_every")), int(getattr(output, "contacts_every")),
                   int(getattr(output, "checkpoint_every")))


def sample_at_or_after(step: int, every: int) -> int:
    """The first multiple of ``every`` at or after ``step``."""
    return -(-step // every) * every


def snapshot_due(step: int, last_snap: int, contacts_every: int) -> bool:
    """Whether a sample at ``step`` holds a contact snapshot: a multiple of ``contacts_every``
    lies in ``(last_snap, step]`` (the snapshots stay aligned to it)."""
    return bool(contacts_every) and step // contacts_every > last_snap // contacts_every


def checkpoint_due(step: int, last_ckpt: int, checkpoint_every: int) -> bool:
    """Whether the cadence checkpoint is due at ``step``: ``checkpoint_every`` steps or more
    since the last one."""
    return bool(checkpoint_every) and step - last_ckpt >= checkpoint_every


def batch_samples(watchdog_seconds: float, seconds_per_step: float | None,
                  sample_every: int) -> int:
    """Most samples the next chunk may hold: :data:`BATCH`, or under a watchdog as many as
    half its time allows at the last chunk's pace (one while that is unknown), so that the
    watchdog, fed once per chunk, still ends a stall after its time.

    Parameters
    ----------
    watchdog_seconds
        The watchdog's timeout (0 or less: none).
    seconds_per_step
        Wall seconds per step of the last chunk, None before the first.
    sample_every
        Steps per sample.
    """
    if watchdog_seconds <= 0:
        return BATCH
    if seconds_per_step is None:
        return 1
    per_sample = seconds_per_step * sample_every
    return max(1, min(BATCH, int(0.5 * watchdog_seconds / max(per_sample, 1e-12))))


def chunk_end(before: int, s1: int, samples: int, cadence: Cadence, last_snap: int,
              last_ckpt: int) -> int:
    """The last step of a chunk that starts at step ``before``: the next sample step (a
    multiple of ``sample_every``) for ``samples`` = 1; for more, the first sample step at
    which a contact snapshot or a cadence checkpoint is due, at most ``samples`` samples on.
    At most ``s1`` (the block's end).

    Parameters
    ----------
    before, s1
        The chunk's first step and the block's last.
    samples
        Most samples the chunk holds (:func:`batch_samples`; 1 for a chunk per sample).
    cadence
        The run's cadences.
    last_snap, last_ckpt
        Steps of the last snapshot and the last checkpoint (:data:`NEVER` if none yet).
    """
    every = cadence.sample_every
    first = (before // every + 1) * every
    end = min(s1, first + (samples - 1) * every)
    if cadence.contacts_every:
        due = (last_snap // cadence.contacts_every + 1) * cadence.contacts_every
        end = min(end, sample_at_or_after(max(first, due), every))
    if cadence.checkpoint_every:
        end = min(end, sample_at_or_after(max(first, last_ckpt + cadence.checkpoint_every),
                                          every))
    return end


def samples_in_run(sample_every: int, *, adaptive: bool, until_ek_ep: float | None,
                   stop_variable: str | None, check_every: int) -> bool:
    """Whether a block's samples can be taken inside its runs (given the plugin's sampling fix
    and network compute): its stop conditions are all LAMMPS's (a ``fix halt`` that checks at
    every sample step: a per-sample chunk would see no more). An adaptive rate and an
    ``until_ek_ep`` stop are decided in Python after every sample."""
    return (not adaptive and until_ek_ep is None and (
        stop_variable is None or sample_every % check_every == 0))
