"""A sweep's record, ``SWEEP_DIR/sweep.json``, as a validated model.

:func:`lmpflow.studies.sweep.save` writes it through :class:`SweepRecord` at every job's end
and when a sweep stops; ``lmpflow status`` and the read-side commands read it back through
the same model (:func:`read`), so a record that is not one (a list, ``{}``, ``folder = 5``,
a negative ``est_steps``) is one error naming the file, the key and what is allowed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lmpflow.errors import DamagedFileError
from lmpflow.io.folder import SweepFolder

STATUSES = ("pending", "cached", "resume", "running", "done", "failed", "skipped",
            "interrupted")
"""A job's status in the record: ``interrupted`` is a run a signal to the sweep stopped."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True, strict=True, allow_inf_nan=False)


class JobRecord(_Strict):
    """One job (a prepare or a branch) as the sweep last saw it."""

    kind: Literal["prepare", "branch"]
    folder: str = Field(min_length=1, description="its store entry, relative to SWEEP_DIR")
    params: dict[str, Any] = Field(default_factory=dict)
    parent: str | None = None
    status: Literal[STATUSES]  # type: ignore[valid-type]
    reason: str = ""
    wall_seconds: float | None = Field(None, ge=0)
    est_steps: float = Field(0.0, ge=0)


class SweepRecord(_Strict):
    """``sweep.json``: the study's name, execution, leaves (its branches) and jobs."""

    name: str = Field(min_length=1)
    lmpflow_version: str = ""
    execution: dict[str, Any] = Field(default_factory=dict)
    leaves: list[str] = Field(default_factory=list)
    jobs: dict[str, JobRecord] = Field(min_length=1)


def _problem(err: ValidationError) -> str:
    e = err.errors()[0]
    key = ".".join(str(x) for x in e["loc"])
    shown = "" if isinstance(e.get("input"), (dict, list)) else f" = {e.get('input')!r}"
    more = f" (and {len(err.errors()) - 1} more)" if len(err.errors()) > 1 else ""
    return f"{key or 'the record'}{shown}: {e['msg']}{more}"


def validate(data: Any, path: Path | str) -> SweepRecord:
    """``data`` (``sweep.json`` as parsed) as a :class:`SweepRecord`; DamagedFileError naming
    ``path``, the key and what is wrong otherwise."""
    if not isinstance(data, dict):
        raise DamagedFileError(f"{path}: not a sweep record (a JSON {type(data).__name__}, "
                               "allowed an object with name, execution, leaves and jobs)")
    try:
        rec = SweepRecord.model_validate(_floats(data))
    except ValidationError as err:
        raise DamagedFileError(f"{path}: not a sweep record: {_problem(err)}") from None
    missing = [j for j in rec.leaves if j not in rec.jobs]
    if missing:
        raise DamagedFileError(f"{path}: not a sweep record: leaves {missing[:3]} are not jobs")
    return rec


def _floats(data: dict[str, Any]) -> dict[str, Any]:
    """JSON integers where the model keeps floats (``est_steps = 0``), as the strict model
    takes them."""
    jobs = data.get("jobs")
    if not isinstance(jobs, dict):
        return data
    out = {}
    for jid, j in jobs.items():
        if isinstance(j, dict):
            j = {k: float(v) if k in ("est_steps", "wall_seconds") and type(v) is int else v
                 for k, v in j.items()}
        out[jid] = j
    return {**data, "jobs": out}


def read(sweep_dir: str | Path) -> SweepRecord:
    """``SWEEP_DIR/sweep.json``, validated.

    Raises
    ------
    DamagedFileError
        ``sweep_dir`` is not a folder (a file, a link loop), its record is missing,
        unreadable, not JSON, or not a sweep record; the message names the path.
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        what = ("a file, not a sweep folder" if sweep_dir.is_file() else
                "a link that leads to no folder (a loop, or dangling)" if sweep_dir.is_symlink()
                else "no such folder")
        raise DamagedFileError(f"{sweep_dir}: {what}")
    path = SweepFolder(sweep_dir).record
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DamagedFileError(f"{sweep_dir}: no sweep.json (not a sweep folder, or the sweep "
                               "has not started a job yet)") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DamagedFileError(f"{path}: unreadable ({getattr(err, 'strerror', None) or err})"
                               ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise DamagedFileError(f"{path}: not readable as JSON ({err}); the sweep that writes "
                               "it may be mid-write: try again") from None
    return validate(data, path)
