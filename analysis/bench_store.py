"""The HDF5 writer's cost on the overhead bench's scene, and reading a large run (make bench).

1. The writer: the demo's scene as ``analysis/bench_overhead.py`` runs it (without its adaptive
   last stage and without cadence checkpoints), in this process, with
   :meth:`lmpflow.io.store.RunStore._write` timed on the writing thread's CPU clock
   (``time.thread_time``): the CPU seconds the writer thread takes from its run's core when
   runs share the cores, the number of writes, the run's wall and LAMMPS loop time. The same
   script run by another checkout's interpreter (``--label``) measures that checkout's writer:
   start both at once, one per core (``taskset``), for a fair pair.
2. Reading (``--read``): a run of 200 snapshots of N = 4096 (``bench_analysis.fake_run``,
   ~12k contacts each) read by :func:`~lmpflow.io.store.read_run` (the ids) and
   :func:`~lmpflow.io.store.iter_snapshots` (every field), median of 5 and 3 rounds.

Each measurement adds a line to ``benchmarks/store/store.jsonl``; the section (printed, or
``--append``-ed to BENCHMARKS.md) shows every line; ``--from-results`` writes it without
measuring. A line from another checkout: ``OTHER/.venv/bin/python analysis/bench_store.py
--label NAME`` run from this checkout (its lmpflow is the other's).

Run: ``.venv/bin/python analysis/bench_store.py [--read] [--label NAME] [--append F]``
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from bench_core import steady_scene  # this folder's: run as a script

import lmpflow
from lmpflow.bench.speed import loop_seconds
from lmpflow.io import store
from lmpflow.io.tables import emit
from lmpflow.model import config
from lmpflow.simulate import runner

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "store" / "store.jsonl"


def writer_cost(out: Path) -> dict[str, float]:
    """The writer thread's CPU seconds and writes in a run of the bench's scene."""
    spent = {"writer_cpu": 0.0, "writes": 0}
    write = store.RunStore._write

    def timed(self, rows, snaps):
        t0 = time.thread_time()
        try:
            return write(self, rows, snaps)
        finally:
            spent["writer_cpu"] += time.thread_time() - t0
            spent["writes"] += 1

    scene = steady_scene(config.load("default"))
    store.RunStore._write = timed
    try:
        res = runner.run(scene, out, progress=False)
    finally:
        store.RunStore._write = write
    loop = loop_seconds((out / "log.lammps").read_text())
    return {**spent, "wall": res.wall_seconds, "loop": loop, "steps": res.steps,
            "flush_every": scene.output.flush_every}


def read_cost(tmp: Path) -> dict[str, float]:
    """Median seconds to read a 200-snapshot N = 4096 run: ids (read_run), every field."""
    import bench_analysis

    bench_analysis.SNAPS, bench_analysis.SAMPLES = 200, 2000
    run = bench_analysis.fake_run(tmp / "read")
    ids, every = [], []
    for k in range(5):
        t0 = time.perf_counter()
        store.read_run(run)
        ids.append(time.perf_counter() - t0)
        if k < 3:
            t0 = time.perf_counter()
            for _ in store.iter_snapshots(run):
                pass
            every.append(time.perf_counter() - t0)
    return {"read_ids": statistics.median(ids), "read_all": statistics.median(every),
            "file_mb": (run / "observables.h5").stat().st_size / 1e6}


def commit(package: Path) -> str:
    """The git commit of the checkout ``package`` (lmpflow's folder) is in, and '+' if its
    working tree differs."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(package), *args], capture_output=True,
                              text=True).stdout.strip()
    return git("rev-parse", "--short", "HEAD") + ("+" if git("status", "--porcelain",
                                                               "--", ".") else "")


def markdown(rows: list[dict]) -> str:
    text = ["## The HDF5 writer and reader", "",
            "Produced by `analysis/bench_store.py` (`make bench`; a checkout's line: its "
            "interpreter running this script, `--label`), rows from "
            "`benchmarks/store/store.jsonl`. The writer: the overhead bench's scene (the "
            "demo's, N = 500, a sample every 500 steps, a snapshot every 5000) run in "
            "process, the writer thread's CPU seconds (`time.thread_time`: what it takes from "
            "its run's core when runs share the cores) over the run's LAMMPS loop time. "
            "Reading: 200 snapshots of N = 4096 (~12k contacts each), medians.", "",
            "| checkout | commit | date | flush_every | writes | writer CPU [s] | loop [s] "
            "| writer / loop | read ids [s] | read every field [s] | file [MB] |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        read = (f"{r['read_ids']:.3f} | {r['read_all']:.3f} | {r['file_mb']:.1f}"
                if "read_ids" in r else "- | - | -")
        text.append(f"| {r['label']} | {r['commit']} | {r['date']} | {r['flush_every']} | "
                    f"{r['writes']} | {r['writer_cpu']:.2f} | {r['loop']:.1f} | "
                    f"{r['writer_cpu'] / r['loop']:.2%} | {read} |")
    return "\n".join(text) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", default="current")
    ap.add_argument("--read", action="store_true", help="also time reading a large run")
    ap.add_argument("--from-results", action="store_true",
                    help=f"write the section from {RESULTS.name} without measuring")
    ap.add_argument("--append", type=Path, default=None, help="Markdown file to append to")
    args = ap.parse_args()
    if not args.from_results:
        tmp = Path(tempfile.mkdtemp(prefix="bench_store"))
        package = Path(lmpflow.__file__).parent
        try:
            res = {"label": args.label, "commit": commit(package),
                   "date": time.strftime("%Y-%m-%d"), **writer_cost(tmp / "run")}
            if args.read:
                res.update(read_cost(tmp))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        with open(RESULTS, "a") as f:
            f.write(json.dumps(res) + "\n")
    rows = [json.loads(ln) for ln in RESULTS.read_text().splitlines() if ln.strip()]
    emit(markdown(rows), args.append)


if __name__ == "__main__":
    main()
