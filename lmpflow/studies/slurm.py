"""A sweep as plain Slurm job arrays (``lmpflow sweep SPEC --submit slurm``), for clusters
that forbid a long-lived scheduler process such as Dask's.

Two arrays: one task per prepare still to run, then one per branch, held by
``--dependency=afterany:<prepares>`` (a branch whose prepare failed fails at once, naming
the missing checkpoint). Each task runs ``lmpflow job STORE/<id>`` on its node, which reuses,
resumes or runs that store entry exactly as a local sweep does (:func:`sweep.execute_job`):
a task cancelled or killed mid-run resumes from its checkpoint when the sweep is submitted
again, and finished entries are never recomputed. ``lmpflow status SWEEP_DIR`` follows the
jobs from their folders.

Options for ``sbatch`` come from the sweep's ``[execution.slurm]`` table, one ``#SBATCH
--key=value`` line each (``partition``, ``time``, ``mem-per-cpu``, ``account``, ...); keys and
values are checked so that nothing but one option reaches each line.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lmpflow.model.config import ConfigError
from lmpflow.studies import sweep as sw

_KEY = re.compile(r"[a-z][a-z0-9-]{0,40}")
_VALUE = re.compile(r"[A-Za-z0-9_.:,=+/@%-]{1,200}")
RESERVED = {"array", "ntasks", "output", "job-name", "dependency", "parsable"}
"""Options lmpflow sets itself."""


class SubmitError(RuntimeError):
    """sbatch refused an array."""


@dataclass(frozen=True)
class Array:
    """One job array: its script, the store entries its tasks run (task i: line i + 1)."""

    kind: str
    script: str
    folders: list[Path]


def options(execution: dict[str, Any]) -> list[str]:
    """``#SBATCH`` lines of ``[execution.slurm]`` (ConfigError naming a bad key or value)."""
    table = execution.get("slurm", {})
    if not isinstance(table, dict):
        raise ConfigError(f"execution.slurm = {table!r}: allowed a table of sbatch options")
    lines = []
    for key, value in table.items():
        if not _KEY.fullmatch(str(key)) or key in RESERVED:
            raise ConfigError(f"execution.slurm.{key} = {value!r}: unknown or reserved sbatch "
                              f"option; allowed: long option names other than "
                              f"{sorted(RESERVED)}")
        text = str(value)
        if isinstance(value, bool) or not _VALUE.fullmatch(text):
            raise ConfigError(f"execution.slurm.{key} = {value!r}: allowed a value of "
                              "letters, digits and _.:,=+/@%-")
        lines.append(f"#SBATCH --{key}={text}")
    return lines


def arrays(plan: sw.Sweep, python: str = sys.executable) -> list[Array]:
    """The prepare and the branch array of the jobs not yet done (pure: writes nothing)."""
    ranks = int(plan.execution.get("ranks", 1))
    dog = plan.execution.get("watchdog")
    extra = options(plan.execution)
    logs = plan.out / "slurm"
    if re.search(r"\s", str(logs)):  # #SBATCH lines cannot quote a path
        raise ConfigError(f"sweep folder {plan.out}: has white space; allowed for --submit "
                          "slurm: a path without it")
    out = []
    for kind in ("prepare", "branch"):
        todo = [j.folder for j in plan.jobs.values() if j.kind == kind and j.status != "cached"]
        if not todo:
            continue
        listing = logs / f"{kind}.txt"
        job = [python, "-m", "lmpflow", "job", '"$folder"', "--ranks", str(ranks)]
        if dog is not None:
            job += ["--watchdog", repr(float(dog))]
        lines = ["#!/bin/bash",
                 f"#SBATCH --job-name=lmpflow-{plan.name}-{kind}",
                 f"#SBATCH --array=0-{len(todo) - 1}",
                 f"#SBATCH --ntasks={ranks}",
                 f"#SBATCH --output={logs}/{kind}-%A_%a.out",
                 *extra,
                 "set -euo pipefail",
                 f'folder=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" {shlex.quote(str(listing))})',
                 " ".join(a if a == '"$folder"' else shlex.quote(a) for a in job), ""]
        out.append(Array(kind, "\n".join(lines), todo))
    return out


def sbatch_commands(batches: list[Array], logs: Path) -> list[list[str]]:
    """The ``sbatch`` calls, the branch array after the prepares (``{prepare}``: its id)."""
    cmds = []
    for a in batches:
        cmd = ["sbatch", "--parsable"]
        if a.kind == "branch" and any(b.kind == "prepare" for b in batches):
            cmd.append("--dependency=afterany:{prepare}")
        cmds.append(cmd + [str(logs / f"{a.kind}.sbatch")])
    return cmds


def dry_run(plan: sw.Sweep) -> str:
    """What ``--submit slurm`` would write and run."""
    batches = arrays(plan)
    if not batches:
        return "nothing to submit: every job is done"
    logs = plan.out / "slurm"
    text = []
    for a, cmd in zip(batches, sbatch_commands(batches, logs)):
        text += [f"# {logs / (a.kind + '.sbatch')} ({len(a.folders)} tasks)", a.script,
                 "# " + " ".join(cmd).replace("{prepare}", "<job id of the prepare array>"),
                 ""]
    return "\n".join(text)


def submit(plan: sw.Sweep) -> dict[str, str]:
    """Write the arrays' scripts and task lists into ``SWEEP_DIR/slurm/``, lay out the study
    and submit; the Slurm job id of each array (``{}`` when every job is done)."""
    batches = arrays(plan)
    if not batches:
        return {}
    logs = plan.out / "slurm"
    sw.lay_out(plan)
    logs.mkdir(exist_ok=True)
    for a in batches:
        (logs / f"{a.kind}.txt").write_text("".join(f"{f}\n" for f in a.folders))
        (logs / f"{a.kind}.sbatch").write_text(a.script)
    sw.save(plan)
    ids: dict[str, str] = {}
    for a, cmd in zip(batches, sbatch_commands(batches, logs)):
        cmd = [c.format(**ids) for c in cmd]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as err:  # no sbatch on this machine
            raise SubmitError(f"cannot run sbatch ({err.strerror or err}): submit from a "
                              "machine with Slurm's client commands (or try --dry-run)") from None
        if done.returncode != 0:
            raise SubmitError(f"sbatch {logs / (a.kind + '.sbatch')} failed: "
                              f"{done.stderr.strip() or done.returncode}")
        ids[a.kind] = done.stdout.strip().split(";")[0]
    return ids
