"""The public points at which a caller (a test, a benchmark, a study) sees into a run of
:func:`lmpflow.simulate.runner.run`: callbacks after each stored row, each chunk's sample and
each checkpoint, and the choice of how samples are taken. A test kills a run at the n-th row
by raising from :attr:`RunHooks.after_record`, where it patched the driver's methods before.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class RunHooks:
    """Where a caller (a test, a benchmark) sees into a run: callbacks on rank 0, which change
    nothing unless they raise (an exception from one ends the run there, as a kill would; on
    several ranks it ends rank 0 alone), and the choice of how samples are taken."""

    after_record: Callable[[dict[str, float]], None] | None = None
    """After each series row is stored (the row): a sample inside a run or between chunks."""
    after_sample: Callable[[str, dict[str, float]], None] | None = None
    """After the sample the driver takes at a chunk's end (the block's stage, the row), before
    the chunk's stop conditions and a pending signal are read."""
    after_checkpoint: Callable[[str, int], None] | None = None
    """After each checkpoint is written: its kind (``"stage"``: a checkpoint stage's restart
    file, ``"resume"``: a resume checkpoint, committed) and the step."""
    in_run_samples: bool = True
    """False: one chunk per sample, each taken by the driver (the plugin's ``fix
    lmpflow/sample`` unused): the same rows, the path to compare the batches against."""
