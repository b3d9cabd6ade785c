"""Write RELIABILITY.md from a fault-suite run (``make fault``).

Reads the case log the suite writes (``LMPFLOW_FAULT_LOG``, one JSON line per case, see
``tests/fault_log.py``) and pytest's JUnit XML, and writes the counts: cases tried per group,
tracebacks, silent errors, debris, hangs (all 0 when the suite passes), the kill/resume
trials with their largest phi deviation, and what the suite found and what was fixed.

Usage: python analysis/fault_report.py --log runs/fault/cases.jsonl
       --junit runs/fault/junit.xml --out RELIABILITY.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
import xml.etree.ElementTree as ET
from collections import Counter, defaultdict
from pathlib import Path

OUTCOMES = ("clear", "accepted", "recovered", "traceback", "silent", "debris", "hang",
            "unclear", "failed")
BAD = ("traceback", "silent", "debris", "hang", "unclear", "failed")

FOUND = [
    ("1", "Resume inside a branch truncated the series by searchsorted on `step`, which falls "
          "back at a restart stage: branch-0 rows and snapshots were cut (8 of 30 rows in the "
          "test scene).",
     "Resume truncates to the row and snapshot counts state.json recorded with the checkpoint "
     "(old state files: by (branch, step))."),
    ("2", "A kill between `last.restart` and `state.json` resumed from the newer restart but "
          "truncated at the older step: a gap (step 6245 missing in the test scene).",
     "Each resume checkpoint is a new generation `checkpoints/last.<gen>.restart` (temp name, "
     "fsync, rename) with a sha256 sidecar; the HDF5 buffer is flushed; then state.json is "
     "replaced atomically and names the checkpoint, its sha256 and the counts: it is the one "
     "commit point. `last.restart` is a hard link to the newest."),
    ("-", "After a resume the snapshot cadence restarted (an extra contact snapshot) and a "
          "cadence checkpoint was written at once.",
     "Both cadences continue from the checkpoint (its step and last snapshot step are "
     "recorded)."),
    ("-", "A restart branch continued branch 0's snapshot cadence: restarting from an earlier "
          "step it took no contact snapshot until it passed branch 0's last step.",
     "The cadence restarts with each branch."),
    ("6", "Random bytes in a checkpoint hung LAMMPS; truncated/empty/missing state.json or "
          "sidecar gave tracebacks; `stage_index = 99` finished an unfinished run; a truncated "
          "or overwritten observables.h5 gave OSError tracebacks or went unnoticed.",
     "Checkpoints are verified against their sha256 before read_restart (resume falls back to "
     "the previous generation); every file is read defensively (DamagedFileError naming the "
     "file, exit 2); HDF5 datasets carry Fletcher-32 checksums and resume reads them all "
     "before appending; stage_index is range-checked."),
    ("9", "Tracebacks or silent acceptance for kn=inf, density=5e-324, gamma_n=1e308, a folder, "
          "binary file or JSON list as config, deep nesting, 5000-digit integers, --preset "
          "../configs/default, a file as --out; kt_over_kn=0 with mu>0 and dt=5e-324 accepted; "
          "sample_every=true became 1.",
     "Strict types (no bool/str to number), magnitude bounds (1e+-100; radii 1e+-30), a "
     "tangential spring required with friction, a 1e12-step bound per (de)compression, config "
     "files and --out checked before any work; every message names key, value and range."),
    ("3", "Two identical sweeps on one store: the second failed 0 of 6 jobs (a run folder "
          "'already holds a run', HDF5 'unable to lock file' tracebacks, a torn shared "
          "`<id>.json` temp file); a prepare killed before its first state.json failed every "
          "rerun ('already holds a run', and nothing to resume).",
     "One writer per run folder: `lmpflow run` holds an exclusive flock on "
     "`<run>/.writer.lock` (released by the kernel when the writer dies, so never stale); "
     "another process gets exit code 3 before any work. A sweep's job waits for the other "
     "writer, then reuses, resumes or runs the entry; an entry killed before its first "
     "checkpoint is started over (`--redo-uncommitted`); atomic writes use per-process temp "
     "names. Tested: two sweeps at once or seconds apart, one of them killed with all its "
     "runs at a random instant and rerun."),
    ("4", "A full disk (1 MB tmpfs, 200 spheres): h5py tracebacks, then a bus error (rc "
          "135); state.json left 'running' and a partial `last.3.restart.tmp` behind.",
     "A disk guard: before each series sample, snapshot and checkpoint, the free space must "
     "exceed twice the largest such write so far plus 1 MiB, else the run stops before "
     "writing (exit 1, 'disk full: X MiB free ..., needs up to Y MiB'), state.json says "
     "failed, nothing is damaged, and `--resume` after space is freed gives the "
     "uninterrupted series (tested on a real 2.5 MB tmpfs, grown by remount). A run that "
     "fails before its first checkpoint no longer writes a state.json without a config (it "
     "could never be resumed): its folder is one to start over in."),
    ("7", "A run that made no progress (the MPI deadlock of item 8, fixed earlier, was one) "
          "spun at 100 % CPU with no output until killed by hand.",
     "A watchdog (`lmpflow run --watchdog SECONDS`, default 3600; sweeps: "
     "`execution.watchdog`): a chunk of a (de)compression with its samples and checkpoint "
     "that takes longer (a chunk of several samples holds at most half that time at the "
     "last chunk's pace) ends the run (exit 1) with the Python stacks of every thread in "
     "`watchdog.<rank>.txt` (faulthandler's C thread: it fires inside LAMMPS or MPI calls); "
     "the run resumes like a killed one and a sweep gives the file as the job's reason."),
    ("fuzz", "`--set =1` and `material..kn=1` reached the model as an empty key.",
     "Refused: the key has an empty part."),
    ("fuzz", "`stages.c.type=inf` reported pydantic's union-tag text without the key.",
     "`stages.c.type = 'inf': unknown stage type; allowed: ...`."),
    ("fuzz", "`material.kn.x=1` reported `material.kn` without showing the value.",
     "The table set where a value belongs is shown: `material.kn = {'x': 1}`."),
    ("fuzz", "`integration.dt=1e-100` with a compression was accepted (the step bound was "
             "checked after phi moved to the target).",
     "The step bound uses the volume fraction before the stage."),
    ("fuzz", "A phi bound violated because an earlier stage moved phi named only the later key.",
     "The message names the key that set phi (`set by stages.generate.phi`)."),
    ("30.1", "A reader kills the writer: `h5py.File(observables.h5, 'r')` held open, or "
             "`read_series` polled, ended `lmpflow run` with exit 1 ('unable to lock file', "
             "blamed on LAMMPS).",
     "Writes open the file without HDF5's lock, under an exclusive flock on "
     "`observables.h5.lock`; lmpflow's reads take it shared for one call."),
    ("30.2", "`lmpflow demo --out DIR` deleted DIR with a user's files in it.",
     "`RunFolder.clear()` removes lmpflow's own files only and refuses, naming them, a folder "
     "with anything else (demo, the speed bench, discarding an uncommitted run)."),
    ("30.3", "29 read-side tracebacks (status, report, summary, plot, export, tables on "
             "damaged records and files; long path components; existing --out targets); "
             "export and plot wrote output from damaged files.",
     "Records validated through the models that write them; the series against the schema; "
     "output targets written atomically (`lmpflow.io.output`); one line, exit 2."),
    ("30.4", "Abbreviated `[execution.slurm]` keys (arr, dep, outp, job-n) reached sbatch's "
             "reserved options; `#`, `\\`, `'` and newlines in paths changed or broke the "
             "script.",
     "Keys must be sbatch's full long option names; every #SBATCH line is read back as sbatch "
     "reads it and refused unless unchanged."),
    ("30.5", "SIGTERM to a sweep orphaned its runs; status said running forever; SIGTERM to a "
             "run left state.json 'running'; about one SIGINT in ten was lost in a weakref "
             "callback and the run finished with exit 0.",
     "Signals set a flag read after every chunk: a resume checkpoint, state 'interrupted', "
     "the resume command, exit 128+signum; sweeps forward them to each run's process group."),
    ("30.6", "N = 5e6, a 1e10-step window or sample_every = 1 on 1e8 steps were accepted "
             "silently.",
     "`lmpflow info` and `lmpflow run` print steps, wall time, memory and disk first, with "
     "warnings past a day, the machine's memory, the free disk or 10 GB."),
]

OPEN = [
    "The writer lock is a POSIX flock: on NFS it holds only where the server supports "
    "flock (Linux NFSv4 emulates it with byte-range locks); stores on other network file "
    "systems are not covered.",
    "The disk guard checks free space before each write; a disk filled by another process "
    "between the check and the write (or a folder made read-only mid-run) still fails at "
    "the write with the library's error, the previous checkpoint intact.",
    "A kill during an HDF5 flush that tears HDF5's own metadata leaves the file unreadable "
    "(HDF5 is not crash-safe); resume then names the file but cannot repair it. A torn "
    "data chunk is repaired: a flush rewrites each column's last partial chunk in place (a "
    "kill there failed 1 of 12 kill -9 runs of this suite, a chunk of "
    "/snapshots/contacts/id1 failing its checksum, before the journal), so it first saves "
    "those rows in observables.h5.journal.npz, from which a resume restores the file "
    "(tests/test_store.py tears such a chunk on disk and repairs it).",
    "Kill/resume equality is checked for stages with deterministic step counts; stages "
    "stopped by until_p/until_ke/until_ek_ep diverge after a restart at round-off (chaos).",
    "The watchdog watches the chunked (de)compression and relaxation loops; a LAMMPS call "
    "outside them (read_restart, create_atoms, minimisation of a huge system) is not "
    "timed.",
]


def read_log(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def read_junit(path: Path) -> dict[str, Counter]:
    """Tests per file: passed, failed, skipped."""
    out: dict[str, Counter] = defaultdict(Counter)
    if not path.exists():
        return out
    for case in ET.parse(path).getroot().iter("testcase"):
        name = case.get("classname", "").split(".")[-1] + ".py"
        kind = ("failed" if case.find("failure") is not None or case.find("error") is not None
                else "skipped" if case.find("skipped") is not None else "passed")
        out[name][kind] += 1
    return out


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def markdown(rows: list[dict], junit: dict[str, Counter]) -> str:
    by_group: dict[str, Counter] = defaultdict(Counter)
    for r in rows:
        by_group[r["group"]][r["outcome"]] += 1
    total = Counter(r["outcome"] for r in rows)
    kills = [r for r in rows if r["group"] == "kill -9 + resume"]
    devs = [r["deviation"] for r in kills if r.get("deviation") is not None]
    failed_kills = [r for r in kills if r["outcome"] == "failed"]
    lines = [
        "# Reliability",
        "",
        f"Regenerated by `make fault` ({time.strftime('%Y-%m-%d')}, commit {_commit()}): "
        "`tests/test_fault.py` (marker `fault`, not in `make test`), `tests/test_resume.py`, "
        "and the third round's groups, which `make test` runs too: `tests/test_fault_studies.py` "
        "(Slurm, Dask, status, sweep signals), `tests/test_fault_readside.py` (read-side "
        "commands, output targets, long paths), `tests/test_data_safety.py`, "
        "`tests/test_signals.py`, `tests/test_estimate.py`.",
        "",
        f"**{len(rows)} cases tried: {sum(total[b] for b in ('traceback',))} tracebacks, "
        f"{total['silent']} silent errors, {total['debris']} with debris, {total['hang']} "
        f"hangs, {total['unclear']} unclear messages, {total['failed']} failed resumes.**",
        "",
        "| group | cases | " + " | ".join(OUTCOMES) + " |",
        "|---|---:|" + "---:|" * len(OUTCOMES),
    ]
    for g in sorted(by_group):
        c = by_group[g]
        lines.append(f"| {g} | {sum(c.values())} | " + " | ".join(str(c[o]) for o in OUTCOMES)
                     + " |")
    lines += [
        "",
        "Outcomes: *clear* = refused with one message naming the key (or the damaged file), "
        "exit 2, nothing written; *accepted* = a valid input (its deck renders; the `fuzz run` "
        "group runs it through LAMMPS to the end); *recovered* = resumed to the uninterrupted "
        "series (same (branch, stage, step) rows and snapshots, phi equal), also through a "
        "fallback checkpoint; the other columns are failures.",
        "",
        "## Kill -9 and resume",
        "",
        f"{len(kills)} runs of a 60-sphere scene through every deterministic stage type "
        "(generate, compress, checkpoint, relax, restart into a branch, decompress) were "
        f"SIGKILLed {sum(int(r.get('kills', 0)) for r in kills)} times at random instants "
        "(also during resumes) and resumed: largest |phi - phi_uninterrupted| at matching "
        f"steps = {max(devs) if devs else float('nan'):.3g}; rows, steps and snapshots "
        + ("identical in every run. " if not failed_kills else
           f"identical in every run that resumed; {len(failed_kills)} could not resume (see "
           "Open). ") + "`tests/test_resume.py` kills at each point of the checkpoint "
        "sequence (before state.json, after it, after the links, mid-stage, mid-branch, after "
        "a stage checkpoint) and checks the same equality.",
        "",
        "## Test files",
        "",
        "| file | passed | failed | skipped |",
        "|---|---:|---:|---:|",
    ]
    for name, c in sorted(junit.items()):
        lines.append(f"| {name} | {c['passed']} | {c['failed']} | {c['skipped']} |")
    lines += ["", "## Found and fixed (issue 11)", "", "| item | found | fixed |", "|---|---|---|"]
    lines += [f"| {i} | {found} | {fix} |" for i, found, fix in FOUND]
    lines += ["", "## Still open", ""] + [f"- {o}" for o in OPEN] + [""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=Path("runs/fault/cases.jsonl"))
    ap.add_argument("--junit", type=Path, default=Path("runs/fault/junit.xml"))
    ap.add_argument("--out", type=Path, default=Path("RELIABILITY.md"))
    args = ap.parse_args()
    rows = read_log(args.log)
    args.out.write_text(markdown(rows, read_junit(args.junit)))
    bad = sum(r["outcome"] in BAD for r in rows)
    print(f"{args.out}: {len(rows)} cases, {bad} failures")


if __name__ == "__main__":
    main()
