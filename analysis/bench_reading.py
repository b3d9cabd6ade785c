"""Time the read-side commands a user waits for: ``lmpflow summary RUN`` and ``lmpflow report``
of the ``tiny`` sweep (issue 31 item 8), and write benchmarks/reading/timings.md.

Usage::

    .venv/bin/python analysis/bench_reading.py --label before   # on the code before a change
    .venv/bin/python analysis/bench_reading.py --label after    # ... and after it

Each label's wall times (every repetition) go into ``benchmarks/reading/timings.json``; the
markdown shows every label side by side (median, min-max over the repetitions). The ``tiny``
sweep is run once into ``--work`` (about 20 s on one core) and reused; the summary's run is its
first branch (N = 100, about 2 s of simulation). Every command is a fresh process, as a user
types it, so import time counts. *Cold* means the analysis has nothing cached from an earlier
call (the analysis cache, ``$LMPFLOW_CACHE/analysis`` with ``LMPFLOW_CACHE`` set to a folder
of ``--work``, and each run's ``summary.json`` removed before each repetition);
*warm* repeats the command on what the previous call left.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "reading"
LMPFLOW = [sys.executable, "-m", "lmpflow"]


def _leaves(sweep: Path) -> list[Path]:
    return sorted(p for p in (sweep / "runs").iterdir() if (p / "observables.h5").exists())


def _forget(runs: list[Path], cache: Path) -> None:
    """Remove what an earlier analysis left: the analysis cache, each run's summary."""
    shutil.rmtree(cache, ignore_errors=True)
    for run in runs:
        (run / "summary.json").unlink(missing_ok=True)


def _time(cmd: list[str], env: dict[str, str], cwd: Path = ROOT) -> tuple[float, float]:
    """Wall seconds and CPU seconds (user + system, of the child) of one command, run in
    ``cwd`` (``python -m`` puts it first on the path: the checkout whose code runs)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   cwd=cwd, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def measure(work: Path, repeat: int, code: Path | None = None
            ) -> dict[str, dict[str, list[float]]]:
    """Wall and CPU seconds of each command, ``repeat`` times (the lmpflow package of the
    checkout ``code`` when given, first on PYTHONPATH: another commit, side by side)."""
    sweep = work / "tiny"
    if not (sweep / "sweep.json").exists() or len(_leaves(sweep)) < 4:
        subprocess.run(LMPFLOW + ["sweep", "tiny", "--out", str(sweep), "--workers", "1"],
                       check=True, cwd=ROOT)
    leaves = _leaves(sweep)
    store = leaves[0].resolve().parent  # the branches and the prepares they start from
    every = [p for p in store.iterdir() if (p / "observables.h5").exists()]
    run = leaves[0]
    report = [*LMPFLOW, "report", str(sweep), "--out", str(work / "report")]
    cmds = {"lmpflow --version (start-up)": (LMPFLOW + ["--version"], False),
            "lmpflow summary RUN, cold": (LMPFLOW + ["summary", str(run)], True),
            "lmpflow summary RUN, warm": (LMPFLOW + ["summary", str(run)], False),
            "lmpflow report tiny, cold": (report, True),
            "lmpflow report tiny, warm": (report, False)}
    # its own analysis cache (the plugin's cache root too: neither command builds it)
    env = {**os.environ, "LMPFLOW_CACHE": str(work / "cache")}
    env.pop("LMPFLOW_NO_CACHE", None)
    if code is not None:  # its package first on the path (and the working folder)
        env["PYTHONPATH"] = str(code.resolve())
    times: dict[str, dict[str, list[float]]] = {}
    for name, (cmd, cold) in cmds.items():
        times[name] = {"wall": [], "cpu": []}
        for _ in range(repeat):
            if cold:
                _forget(every, work / "cache" / "analysis")
            wall, cpu = _time(cmd, env, ROOT if code is None else code.resolve())
            times[name]["wall"].append(round(wall, 3))
            times[name]["cpu"].append(round(cpu, 3))
        print(f"{name}: {times[name]}", flush=True)
    return times


def markdown(results: dict[str, dict]) -> str:
    labels = list(results)
    names = list(dict.fromkeys(n for r in results.values() for n in r["times"]))
    lines = ["## Analysis timings: summary and report at the speed of reading", "",
             "Regenerate: `.venv/bin/python analysis/bench_reading.py --label after` (after "
             "`--label before --code DIR` on a git worktree of the commit before a change, "
             "run just before; each label is kept in `benchmarks/reading/timings.json`).", "",
             "Wall seconds and CPU seconds (user + system) of each command as a user types "
             "it (a fresh process: imports count), median over the repetitions (min-max in "
             "brackets). `summary` reads one "
             "branch of the `tiny` sweep (N = 100); `report` the whole sweep (4 branches, "
             "Figures 12.1-12.6, Table 12.2). *Cold*: nothing cached by an earlier call (the "
             "analysis cache `$LMPFLOW_CACHE/analysis` and each run's `summary.json` removed "
             "first); *warm*: the same command "
             "again. The machine is shared (2 cores, other work running: the load average "
             "before -> after is given), so wall times are inflated by the load; the CPU "
             "time is the steadier measure of the work done.", ""]
    lines.append("| command | " + " | ".join(f"{lab}: wall | {lab}: CPU" for lab in labels)
                 + " |")
    lines.append("|---|" + "---:|" * (2 * len(labels)))
    for n in names:
        cells = []
        for lab in labels:
            got = results[lab]["times"].get(n)
            for kind in ("wall", "cpu"):
                t = got[kind] if got else []
                cells.append("–" if not t else
                             f"{statistics.median(t):.2f} s [{min(t):.2f}-{max(t):.2f}]")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines.append("")
    for lab in labels:
        r = results[lab]
        lines.append(f"- {lab}: {r['when']}, commit {r['commit']}, {r['repeat']} repetitions, "
                     f"load average {r['load']}{'; ' + r['note'] if r.get('note') else ''}")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", required=True, help="column name, e.g. before or after")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--work", type=Path, default=Path("/tmp/lmpflow-bench-reading"))
    ap.add_argument("--note", default="", help="a line about this label's code")
    ap.add_argument("--code", type=Path, default=None, help="time the lmpflow of this "
                    "checkout (e.g. a git worktree of the commit before a change) instead of "
                    "this one's")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    OUT.mkdir(parents=True, exist_ok=True)
    store = OUT / "timings.json"
    results = json.loads(store.read_text()) if store.exists() else {}
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    times = measure(args.work, args.repeat, args.code)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=args.code or ROOT).stdout.strip()
    results[args.label] = {"times": times, "repeat": args.repeat, "commit": commit,
                           "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                           "load": f"{load} -> " + " ".join(f"{x:.1f}" for x in
                                                             os.getloadavg()),
                           "note": args.note}
    store.write_text(json.dumps(results, indent=1) + "\n")
    (OUT / "timings.md").write_text(markdown(results))
    print(OUT / "timings.md")


if __name__ == "__main__":
    main()
