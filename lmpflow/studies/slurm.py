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
--key=value`` line each (``partition``, ``time``, ``mem-per-cpu``, ``account``, ...; ``key =
true`` for a flag such as ``requeue``). A key must be one of sbatch's full long option names
(:data:`LONG_OPTIONS`): sbatch takes any unique prefix of one (``arr`` is ``--array``), so a
prefix could reach an option lmpflow sets itself (:data:`RESERVED`). Every line is read back
as sbatch reads it (:func:`script_options`) and refused unless it says exactly what was meant:
a path with white space, ``#``, a backslash, a quote or ``%`` cannot be written in one
(sbatch cuts a line at ``#``, drops backslashes and quotes, and expands ``%`` in file
names); a store path with a newline cannot be a line of a task list.

Unless that table sets them, each array asks for the time and memory of lmpflow's own cost
model (:mod:`lmpflow.model.estimate`, the numbers ``lmpflow info`` and ``sweep --dry-run``
print) with a safety margin (:func:`requests`): ``--time`` is :data:`TIME_MARGIN` times its
longest task's serial estimate (at least :data:`MIN_TIME_SECONDS`), ``--mem`` is
:data:`MEM_MARGIN` times its largest task's (at least :data:`MIN_MEM_BYTES`); a comment in the
script says where each number came from. ``time`` sets the time; ``mem``, ``mem-per-cpu`` or
``mem-per-gpu`` the memory (sbatch takes one of them).
"""

from __future__ import annotations

import math
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.model import estimate
from lmpflow.studies import sweep as sw
from lmpflow.studies.jobs import Job

_VALUE = re.compile(r"[A-Za-z0-9_.:,=+/@%-]{1,200}")

_FLAGS = ("contiguous", "help", "hold", "ignore-pbs", "no-requeue", "overcommit",
          "oversubscribe", "parsable", "quiet", "reboot", "requeue", "spread-job",
          "test-only", "usage", "use-min-nodes", "verbose", "version", "wait")
_OPTIONAL = ("exclusive", "export", "get-user-env", "nice", "no-kill", "propagate", "wrap")
_REQUIRED = ("account", "acctg-freq", "array", "batch", "bb", "bbf", "begin", "chdir",
             "cluster-constraint", "clusters", "comment", "constraint", "container",
             "core-spec", "cores-per-socket", "cpu-freq", "cpus-per-gpu", "cpus-per-task",
             "deadline", "delay-boot", "dependency", "distribution", "error", "exclude",
             "export-file", "extra-node-info", "gid", "gpu-bind", "gpu-freq", "gpus",
             "gpus-per-node", "gpus-per-socket", "gpus-per-task", "gres", "gres-flags",
             "hint", "input", "job-name", "kill-on-invalid-dep", "licenses", "mail-type",
             "mail-user", "mcs-label", "mem", "mem-bind", "mem-per-cpu", "mem-per-gpu",
             "mincpus", "network", "nodefile", "nodelist", "nodes", "ntasks",
             "ntasks-per-core", "ntasks-per-gpu", "ntasks-per-node", "ntasks-per-socket",
             "open-mode", "output", "partition", "power", "prefer", "priority", "profile",
             "qos", "reservation", "signal", "sockets-per-node", "switches", "thread-spec",
             "threads-per-core", "time", "time-min", "tmp", "uid", "wait-all-nodes", "wckey")
LONG_OPTIONS: dict[str, str] = {**{k: "none" for k in _FLAGS},
                                **{k: "optional" for k in _OPTIONAL},
                                **{k: "required" for k in _REQUIRED}}
"""sbatch's long options (slurm-wlm 22.05.8: ``man sbatch`` and ``sbatch --help`` on the
project's cluster, ``cluster/slurm.sh``) and whether each takes a value."""
RESERVED = {"array": "lmpflow sets it", "ntasks": "lmpflow sets it (execution.ranks)",
            "output": "lmpflow sets it", "job-name": "lmpflow sets it",
            "dependency": "lmpflow sets it", "parsable": "lmpflow sets it",
            "wrap": "it replaces the batch script", "test-only": "nothing would be submitted",
            "wait": "it blocks the submission until the jobs end",
            "help": "nothing would be submitted", "usage": "nothing would be submitted",
            "version": "nothing would be submitted"}
"""Options lmpflow sets itself, or that would stop the arrays from being what it submits."""


def script_options(script: str) -> list[str]:
    """The options sbatch reads from ``script``'s ``#SBATCH`` lines, as sbatch 22.05 reads
    them (``src/sbatch/opt.c``: ``_opt_batch_script`` and ``_get_argument``): lines up to
    the first command; in each, arguments split at white space, a backslash escapes the next
    character, quotes group and are dropped, an unquoted ``#`` ends the line.

    Raises
    ------
    ValueError
        An unmatched quote (sbatch refuses the script).
    """
    out = []
    for n, line in enumerate(script.split("\n"), 1):
        if not line.startswith(("#SBATCH", "#SLURM")):
            if line.strip() and not line.lstrip().startswith("#"):
                break  # the first command: sbatch reads no further
            continue
        text = line[len("#SBATCH" if line.startswith("#SBATCH") else "#SLURM"):]
        i = 0
        while True:
            while i < len(text) and text[i].isspace():
                i += 1
            if i == len(text):
                break
            arg, quote, escape = [], "", False
            while i < len(text) and (quote or not text[i].isspace()):
                c = text[i]
                i += 1
                if escape:
                    escape = False
                elif c == "\\":
                    escape = True
                    continue
                elif quote:
                    if c == quote:
                        quote = ""
                        continue
                elif c in "\"'":
                    quote = c
                    continue
                elif c == "#":  # the rest of the line is a comment
                    i = len(text)
                    break
                arg.append(c)
            if quote:
                raise ValueError(f"line {n}: unmatched {quote} in {line!r}")
            if arg:
                out.append("".join(arg))
    return out


def _line(option: str, what: str) -> str:
    """``#SBATCH <option>``, refused unless sbatch reads back ``option`` unchanged."""
    line = f"#SBATCH {option}"
    try:
        got = script_options(line)
    except ValueError:
        got = None
    if got != [option]:
        read = ("a script it refuses (unmatched quote)" if got is None else
                repr(got[0]) if len(got) == 1 else f"{len(got)} arguments {got}")
        raise ConfigError(f"{what}: sbatch would read the line {line!r} as {read}; "
                          "allowed for --submit slurm: a path without white space, #, \\, "
                          "quotes or %")
    return line


class SubmitError(RuntimeError):
    """sbatch refused an array."""


@dataclass(frozen=True)
class Array:
    """One job array: its script, the store entries its tasks run (task i: line i + 1)."""

    kind: str
    script: str
    folders: list[Path]


TIME_MARGIN = 4.0
"""``--time`` over the estimate: the cost model's rate R was measured between 3.8e6 and 1.1e7
atom-steps/s on this project's machine (a slower or busier node takes up to ~1.3x the
estimate), and the steps follow a model p(phi) (measured 1.00-1.14x the steps run on the
default scene and its presets, benchmarks/resources/steps.md; a packing whose pressure rises
more slowly spends longer at an adaptive rate's floor): 4x covers both; a task that runs out
of time anyway resumes from its checkpoint when the sweep is submitted again."""
MIN_TIME_SECONDS = 1800.0
"""``--time`` of a short task: start-up (Python, LAMMPS, the plugin's first build on a node)
and the queue's granularity dwarf a seconds-long estimate."""
MEM_MARGIN = 2.0
"""``--mem`` over the estimate: the measured line M_0 + m_a N has ~5 % scatter, and the end of
a run (the HDF5 file's last chunks, a restart's read on resume) lies outside it."""
MIN_MEM_BYTES = 1e9
"""``--mem`` of a small task."""
MEMORY_KEYS = ("mem", "mem-per-cpu", "mem-per-gpu")
"""``[execution.slurm]`` keys that set the memory (sbatch refuses more than one)."""


def slurm_time(seconds: float) -> str:
    """``seconds`` rounded up to whole minutes as sbatch's ``--time`` reads it:
    ``HH:MM:SS``, or ``D-HH:MM:SS`` from a day on."""
    minutes = max(1, math.ceil(seconds / 60.0))
    d, rest = divmod(minutes, 24 * 60)
    h, m = divmod(rest, 60)
    return f"{d}-{h:02d}:{m:02d}:00" if d else f"{h:02d}:{m:02d}:00"


def task_memory(job: Job, ranks: int) -> float:
    """Estimated resident bytes of one task: each of its ``ranks`` MPI ranks a Python and
    LAMMPS of its own (M_0 each), the atoms' share (m_a N) split between them
    (:mod:`lmpflow.model.estimate`)."""
    n = int(job.scene["particles"]["n"])
    return ranks * estimate.MEMORY_BASE + estimate.MEMORY_PER_ATOM * n


def requests(todo: list[Job], ranks: int, table: dict[str, Any]) -> list[str]:
    """The ``--time`` and ``--mem`` lines of an array of the jobs ``todo`` (see the module
    doc), each after a comment saying where it came from; none for what ``table`` (the
    sweep's ``[execution.slurm]``) sets."""
    out = []
    if "time" in table:
        out.append("# --time: the sweep's [execution.slurm] time")
    else:
        longest = max(todo, key=lambda j: j.est_seconds)
        est = longest.est_seconds
        want = max(TIME_MARGIN * est, MIN_TIME_SECONDS)
        out += [f"# --time: {TIME_MARGIN:g} x lmpflow's estimate of the longest task "
                f"({longest.id[:8]}: ~{longest.est_steps:.3g} steps of "
                f"{longest.scene['particles']['n']} atoms at {estimate.ATOM_STEPS_PER_SECOND:.2g} "
                f"atom-steps/s, ~{estimate.duration(est)} serial; lmpflow/model/estimate.py), "
                f"at least {estimate.duration(MIN_TIME_SECONDS)}; set execution.slurm.time "
                "to override", f"#SBATCH --time={slurm_time(want)}"]
    given = [k for k in MEMORY_KEYS if k in table]
    if given:
        out.append(f"# --{given[0]}: the sweep's [execution.slurm] {given[0]}")
    else:
        big = max(todo, key=lambda j: task_memory(j, ranks))
        mem = task_memory(big, ranks)
        want_mb = math.ceil(max(MEM_MARGIN * mem, MIN_MEM_BYTES) / 1e6)
        out += [f"# --mem: {MEM_MARGIN:g} x lmpflow's estimate of the largest task "
                f"({big.scene['particles']['n']} atoms, {ranks} rank(s): {ranks} x "
                f"{estimate.size(estimate.MEMORY_BASE)} + "
                f"{estimate.size(estimate.MEMORY_PER_ATOM)} per atom = {estimate.size(mem)}), "
                f"at least {estimate.size(MIN_MEM_BYTES)}; set execution.slurm.mem to override",
                f"#SBATCH --mem={want_mb}M"]
    return out


def options(execution: dict[str, Any]) -> list[str]:
    """``#SBATCH`` lines of ``[execution.slurm]`` (ConfigError naming a bad key or value)."""
    table = execution.get("slurm", {})
    if not isinstance(table, dict):
        raise ConfigError(f"execution.slurm = {table!r}: allowed a table of sbatch options")
    lines = []
    for key, value in table.items():
        where = f"execution.slurm.{key} = {value!r}"
        kind = LONG_OPTIONS.get(key)
        if kind is None:
            near = sorted(k for k in LONG_OPTIONS if k.startswith(str(key)[:3]))
            raise ConfigError(f"{where}: not an sbatch long option (full names only: sbatch "
                              f"reads a prefix as the option it abbreviates)"
                              + (f"; did you mean one of {near}?" if near else ""))
        if key in RESERVED:
            raise ConfigError(f"{where}: reserved ({RESERVED[key]}); allowed: sbatch's other "
                              "long options")
        if value is True and kind != "required":
            lines.append(_line(f"--{key}", where))
            continue
        if kind == "none":
            raise ConfigError(f"{where}: --{key} takes no value; allowed: true")
        text = str(value)
        if isinstance(value, bool) or not _VALUE.fullmatch(text):
            raise ConfigError(f"{where}: allowed a value of letters, digits and _.:,=+/@%-"
                              + (" or true (the bare flag)" if kind == "optional" else ""))
        lines.append(_line(f"--{key}={text}", where))
    return lines


def _shown(path: Path) -> str:
    """``path`` as text, quoted when it holds a character that would break the line."""
    text = str(path)
    return text if text.isprintable() else repr(text)


def _task_list_problem(folders: list[Path]) -> str | None:
    """Why ``folders`` cannot be a task list (one folder a line, read with sed), or None."""
    for f in folders:
        if "\n" in str(f) or "\r" in str(f):
            return (f"store folder {_shown(f)}: holds a line break, and a task list holds one "
                    "folder a line; allowed for --submit slurm: a --store without line breaks")
    return None


def arrays(plan: sw.Sweep, python: str = sys.executable) -> list[Array]:
    """The prepare and the branch array of the jobs not yet done (pure: writes nothing)."""
    ranks = int(plan.execution.get("ranks", 1))
    dog = plan.execution.get("watchdog")
    extra = options(plan.execution)
    logs = plan.out / "slurm"
    out = []
    for kind in ("prepare", "branch"):
        jobs = [j for j in plan.jobs.values() if j.kind == kind and j.status != "cached"]
        todo = [j.folder for j in jobs]
        if not todo:
            continue
        listing = logs / f"{kind}.txt"
        output = _line(f"--output={logs}/{kind}-%A_%a.out", f"sweep folder {_shown(plan.out)}")
        if "%" in str(logs):  # sbatch expands %A, %j, ... in a file name
            raise ConfigError(f"sweep folder {_shown(plan.out)}: holds %, which sbatch expands "
                              "in the --output file name; allowed for --submit slurm: a path "
                              "without white space, #, \\, quotes or %")
        why = _task_list_problem(todo)
        if why:
            raise ConfigError(why)
        job = [python, "-m", "lmpflow", "job", '"$folder"', "--ranks", str(ranks)]
        if dog is not None:
            job += ["--watchdog", repr(float(dog))]
        lines = ["#!/bin/bash",
                 f"#SBATCH --job-name=lmpflow-{plan.name}-{kind}",
                 f"#SBATCH --array=0-{len(todo) - 1}",
                 f"#SBATCH --ntasks={ranks}",
                 output,
                 *extra,
                 *requests(jobs, ranks, plan.execution.get("slurm", {})),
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
