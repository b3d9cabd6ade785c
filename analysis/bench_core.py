"""Side-by-side timings of the core driver (make bench): writes BENCHMARKS.md.

1. lmpflow's driver against the same rendered deck under the plain `lmp` executable.
2. Sampling cost: default cadence against no sampling (one chunk per stage).
Rounds are interleaved and medians reported, because this 2-core machine is noisy.
Uses only the public API plus the lmp binary of the environment.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lmpflow
from lmpflow.model import config
from lmpflow.simulate import runner

OVERRIDES = ["particles.n=1000", "stages.relax.max_steps=2000", "stages.load.strain_rate=1e-3",
             "stages.load_max.until_phi=0.68", "stages.window.strain_rate=1e-4",
             "output.checkpoint_every=0"]


def timed_lmpflow(scene, folder: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    res = runner.run(scene, folder, progress=False)
    return time.perf_counter() - t0, res.steps


def timed_plain(run_dir: Path, folder: Path) -> float:
    folder.mkdir()
    (folder / "checkpoints").mkdir()
    for name in ("deck.lmp", "initial.data"):
        shutil.copy(run_dir / name, folder / name)
    t0 = time.perf_counter()
    subprocess.run([str(Path(sys.executable).parent / "lmp"), "-in", "deck.lmp", "-log",
                    "none", "-screen", "none"], cwd=folder, check=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="BENCHMARKS.md")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    base = config.load("default", OVERRIDES)
    quiet = config.load("default", OVERRIDES + ["output.sample_every=100000000"])
    rows: dict[str, list[float]] = {"lmpflow": [], "plain lmp": [], "no sampling": []}
    steps = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            t, steps = timed_lmpflow(base, Path(tmp) / f"a{k}")
            rows["lmpflow"].append(t)
            rows["plain lmp"].append(timed_plain(Path(tmp) / f"a{k}", Path(tmp) / f"p{k}"))
            rows["no sampling"].append(timed_lmpflow(quiet, Path(tmp) / f"q{k}")[0])
    med = {k: statistics.median(v) for k, v in rows.items()}
    text = [
        "# Benchmarks", "",
        f"Produced by `make bench` (`analysis/bench_core.py`), lmpflow {lmpflow.__version__}, "
        f"{args.rounds} interleaved rounds, medians. Scene: `default` with "
        f"`{' '.join(OVERRIDES)}` ({steps} steps, serial).", "",
        "| variant | median wall [s] | all rounds [s] | ratio to plain lmp |", "|---|---|---|---|",
    ]
    for k, v in rows.items():
        text.append(f"| {k} | {med[k]:.2f} | {', '.join(f'{x:.2f}' for x in v)} | "
                    f"{med[k] / med['plain lmp']:.3f} |")
    text += ["", f"Sampling cost at the default cadence (`sample_every` = "
                 f"{base.output.sample_every}): "
                 f"{100 * (med['lmpflow'] / med['no sampling'] - 1):.1f}% of the run time.", ""]
    Path(args.out).write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
