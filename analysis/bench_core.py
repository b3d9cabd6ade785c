"""Side-by-side timings of the core driver (make bench): writes BENCHMARKS.md.

1. lmpflow's driver against the same rendered deck under the plain `lmp` executable, for a
   faster N = 1000 variant of the default scene without its last stage (an adaptive unloading,
   whose rate only the driver sets between chunks: under plain `lmp` it would run at its
   slowest rate).
2. Sampling cost: default cadence against no sampling (one chunk per stage).
3. The cost of one sample (in process, the driver's ``_Driver.sample`` timed) on the demo's scene,
   with the statistics read from the plugin's ``compute lmpflow/network`` (the default) and
   with them computed from the contacts in Python (the compute's name switched off for the
   run).
Rounds are interleaved and medians reported, because this 2-core machine is noisy. The demo's
scene, whole process against whole process, is ``analysis/bench_overhead.py``'s.
Uses only the public API plus the wheel's lmp executable (``speed.lmp_binary``: not the
environment's bin/lmp, a wrapper whose ~0.2 s start-up would count for lmpflow).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import lmpflow
from lmpflow.bench.overhead import Command
from lmpflow.bench.speed import lmp_binary
from lmpflow.model import config
from lmpflow.simulate import runner

OVERRIDES = ["particles.n=1000", "stages.relax.max_steps=2000", "stages.load.strain_rate=1e-3",
             "stages.load_max.until_phi=0.68", "stages.window.strain_rate=1e-4",
             "output.checkpoint_every=0"]


def timed_lmpflow(scene, folder: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    res = runner.run(scene, folder, progress=False)
    return time.perf_counter() - t0, res.steps


def plain_deck(run_dir: Path, folder: Path) -> Command:
    """The plain-LAMMPS run of ``run_dir``'s saved deck, in a fresh ``folder``: the wheel's
    ``lmp`` executable (not bin/lmp, a wrapper whose start-up would count for lmpflow), to run
    with :func:`lmpflow.bench.speed.lmp_binary`'s environment."""
    folder.mkdir(parents=True)
    (folder / "checkpoints").mkdir()
    for name in ("deck.lmp", "initial.data", "lmpflow_hooke.so"):
        shutil.copy(run_dir / name, folder / name)
    return Command([str(lmp_binary()[0]), "-in", "deck.lmp", "-screen", "none"], folder)


def timed_plain(run_dir: Path, folder: Path) -> float:
    cmd = plain_deck(run_dir, folder)
    t0 = time.perf_counter()
    subprocess.run(list(cmd.argv), cwd=cmd.cwd, check=True, env=lmp_binary()[1])
    return time.perf_counter() - t0


def without_adaptive(scene: config.Scene) -> config.Scene:
    """``scene`` without its last stage, the default scene's adaptive unloading (refused if
    another stage adapts its rate: plain ``lmp`` could not run the same protocol)."""
    raw = scene.to_dict()
    stages = raw["stages"][:-1]
    if any(st.get("max_inertial") for st in stages):
        raise ValueError("an adaptive stage is left: plain lmp would not run the same protocol")
    return config.from_dict({**raw, "name": f"{raw['name']}_fixed", "stages": stages})


def steady_scene(scene: config.Scene) -> config.Scene:
    """``scene`` as the overhead benches run it: :func:`without_adaptive`, and without cadence
    checkpoints (each stage's end still writes one), so that its ``lmpflow run`` follows its
    saved deck under plain ``lmp`` to the last bit."""
    raw = without_adaptive(scene).to_dict()
    return config.from_dict({**raw, "output": {**raw["output"], "checkpoint_every": 0}})


def sample_cost(scene: config.Scene, folder: Path, native: bool) -> tuple[float, int, float]:
    """(seconds spent in the driver's samples, their number, the run's wall seconds) of an
    in-process run; ``native=False`` hides the plugin's compute from the driver."""
    spent, read = [0.0, 0], []
    original, name, vector = runner._Driver.sample, runner.NETWORK_COMPUTE, runner.network_vector

    def timed(self, rate):
        t0 = time.perf_counter()
        try:
            return original(self, rate)
        finally:
            spent[0] += time.perf_counter() - t0
            spent[1] += 1

    runner._Driver.sample = timed
    runner.NETWORK_COMPUTE = name if native else "lf_no_such_compute"
    runner.network_vector = lambda lmp: read.append(1) or vector(lmp)
    try:
        t0 = time.perf_counter()
        runner.run(scene, folder, progress=False)
        wall = time.perf_counter() - t0
    finally:
        runner._Driver.sample, runner.NETWORK_COMPUTE = original, name
        runner.network_vector = vector
    if len(read) != (spent[1] if native else 0):  # the switch took effect
        raise RuntimeError(f"{len(read)} reads of the compute in {spent[1]} samples")
    return spent[0], spent[1], wall


def sample_rows(tmp: Path, rounds: int) -> list[str]:
    scene = without_adaptive(config.load("default"))
    got: dict[str, list[tuple[float, int, float]]] = {"compute lmpflow/network": [],
                                                      "contacts, in Python": []}
    for k in range(rounds):
        for label, native in (("compute lmpflow/network", True), ("contacts, in Python", False)):
            got[label].append(sample_cost(scene, tmp / f"s{k}{native}", native))
    text = ["The cost of a sample on the demo's scene (`default`, N = 500, without its "
            "adaptive stage), in process: the driver's `_Driver.sample` timed, with the "
            "statistics from the plugin's `compute lmpflow/network` (lmpflow's default) or from "
            "the contacts in Python (every 10th sample is a snapshot, whose contacts are read "
            "either way), "
            f"{rounds} interleaved rounds, medians.", "",
            "| statistics from | samples | ms per sample | all rounds [ms] | share of the run |",
            "|---|---|---|---|---|"]
    for label, runs in got.items():
        per = [1e3 * t / n for t, n, _ in runs]
        share = statistics.median(t / w for t, _, w in runs)
        text.append(f"| {label} | {runs[0][1]} | {statistics.median(per):.2f} | "
                    f"{', '.join(f'{x:.2f}' for x in per)} | {100 * share:.1f}% |")
    return text + [""]


def paired(v: list[float], ref: list[float]) -> str:
    """The ratios of round k's time to the reference's round k (run side by side, so that the
    machine's drift between rounds cancels): their median and range."""
    r = [a / b for a, b in zip(v, ref)]
    return f"{statistics.median(r):.3f} ({min(r):.3f}-{max(r):.3f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="BENCHMARKS.md")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    base = without_adaptive(config.load("default", OVERRIDES))
    quiet = without_adaptive(config.load("default", OVERRIDES + ["output.sample_every=100000000"]))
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
        f"`{' '.join(OVERRIDES)}`, without its last stage (the adaptive unloading) "
        f"({steps} steps, serial).", "",
        "Ratios: of the medians, and the median (range) of the rounds' own ratios.", "",
        "| variant | median wall [s] | all rounds [s] | ratio to plain lmp | per round |",
        "|---|---|---|---|---|",
    ]
    for k, v in rows.items():
        text.append(f"| {k} | {med[k]:.2f} | {', '.join(f'{x:.2f}' for x in v)} | "
                    f"{med[k] / med['plain lmp']:.3f} | {paired(v, rows['plain lmp'])} |")
    text += ["", f"Sampling cost at the default cadence (`sample_every` = "
                 f"{base.output.sample_every}): "
                 f"{100 * (med['lmpflow'] / med['no sampling'] - 1):.1f}% of the run time.", ""]
    with tempfile.TemporaryDirectory() as tmp:
        text += sample_rows(Path(tmp), min(args.rounds, 3))
    Path(args.out).write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
