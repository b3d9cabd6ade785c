"""Case records of the fault suite (``make fault``): one JSON line per case tried.

When ``LMPFLOW_FAULT_LOG`` names a file, every case appends ``{"group", "case", "outcome",
...}`` to it; ``analysis/fault_report.py`` turns the file into RELIABILITY.md. Outcomes:
``clear`` (refused with one clear message), ``accepted`` (valid input, ran or rendered),
``recovered`` (resumed to the uninterrupted series), ``traceback``, ``silent`` (wrong result
without an error), ``debris`` (files left by a refused input), ``hang`` (timeout),
``unclear`` (refused, but the message does not name the key or file), ``failed`` (a resume
that did not finish).
"""

from __future__ import annotations

import json
import os
from typing import Any

BAD = ("traceback", "silent", "debris", "hang", "unclear", "failed")


def record(group: str, case: str, outcome: str, **extra: Any) -> None:
    """Append one case to the log (no-op without ``LMPFLOW_FAULT_LOG``)."""
    path = os.environ.get("LMPFLOW_FAULT_LOG")
    if not path:
        return
    line = json.dumps({"group": group, "case": case[:300], "outcome": outcome, **extra},
                      default=str)
    with open(path, "a") as f:
        f.write(line + "\n")
