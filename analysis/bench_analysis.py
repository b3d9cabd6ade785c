"""Analysis speed (make bench): 1000 snapshots of N = 4096, and the dump path.

Writes a Markdown section (appended to BENCHMARKS.md by ``make bench``):

1. An lmpflow HDF5 run with 1000 per-contact snapshots of a 4096-particle packing (about
   12k contacts each, 3% of them replaced between snapshots) and 10^4 series samples:
   wall time of ``analyse_run`` (network series, transitions, event contacts) and of
   ``write_report`` (all figures and tables).
2. The same contacts written as a LAMMPS custom dump (positions of a random packing), read
   back with MDAnalysis and analysed by ``lmpflow.io.dumps.analyze_dump``: time per frame.
3. The event detector on synthetic signals (:mod:`lmpflow.bench.detection`, which the tests
   use too): recall and precision at the default threshold for four noise levels.

Medians of ``--rounds`` rounds. Uses only the public API.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import lmpflow
from lmpflow.bench.detection import recall_precision
from lmpflow.contacts.stats import Contacts
from lmpflow.figures.chapter import write_report
from lmpflow.io.schema import COLUMNS
from lmpflow.io.store import RunStore
from lmpflow.io.tables import emit
from lmpflow.model import config
from lmpflow.post.analysis import analyse_run

N, SNAPS, SAMPLES = 4096, 1000, 10_000


def fake_run(folder: Path, seed: int = 0) -> Path:
    """An HDF5 run of the shape described in the module doc (window branch included)."""
    rng = np.random.default_rng(seed)
    scene = config.load("default", ["particles.n=4096"])
    folder.mkdir(parents=True)
    st = RunStore(folder / "observables.h5", flush_every=500)
    st.create({"config": scene.to_json(), "deck": "", "lmpflow_version": lmpflow.__version__})
    window = scene.stages.index(next(s for s in scene.stages if s.name == "window"))
    pool = np.unique(np.sort(rng.integers(1, N + 1, size=(40_000, 2)), axis=1), axis=0)
    pool = pool[pool[:, 0] != pool[:, 1]]
    on = rng.random(len(pool)) < 12_000 / len(pool)
    p = np.linspace(0.022, 0.026, SAMPLES)
    base = 1e-9 * (1 + 10 ** (0.1 * rng.standard_normal(SAMPLES)))
    for k in range(0, SAMPLES, 700):
        base[k:] *= 1 + 1e4 * np.exp(-0.05 * np.arange(SAMPLES - k))
    every = SAMPLES // SNAPS
    for k in range(SAMPLES):
        row = {c: 0.0 for c in COLUMNS}
        row.update(step=1000 * k, time=3.7 * k, phi=0.68, p=p[k], ek_ep=base[k], z=6.0,
                   z_star=6.2, stage=window, branch=1)
        st.append(row)
        if k % every == 0:
            flip = rng.random(len(pool)) < 0.015
            on ^= flip
            a = pool[on]
            c = Contacts(a[:, 0], a[:, 1], *(rng.random(len(a)) * 0.01 for _ in range(4)),
                         np.zeros(len(a), bool), np.full(len(a), 1.0))
            st.add_snapshot({"step": 1000 * k, "time": 3.7 * k, "phi": 0.68, "p": p[k],
                             "stage": window, "branch": 1}, c,
                            (rng.random((N, 3)) * 30, np.full(N, 1.0)), np.full(3, 30.0))
    st.flush()
    return folder


def write_dump(path: Path, frames: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    box = 27.0
    r = rng.uniform(0.5, 1.5, N)
    with open(path, "w") as f:
        for k in range(frames):
            x = rng.random((N, 3)) * box
            v = rng.standard_normal((N, 3)) * 1e-4
            f.write(f"ITEM: TIMESTEP\n{k * 1000}\nITEM: NUMBER OF ATOMS\n{N}\n"
                    "ITEM: BOX BOUNDS pp pp pp\n" + f"0 {box}\n" * 3 +
                    "ITEM: ATOMS id radius x y z vx vy vz\n")
            data = np.column_stack([np.arange(1, N + 1), r, x, v])
            np.savetxt(f, data, fmt=["%d"] + ["%.17g"] * 7)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="-", help="Markdown file to append to ('-': stdout)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--dump-frames", type=int, default=50)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="lmpflow-bench-analysis-"))
    run = fake_run(tmp / "run")
    t_an, t_rep = [], []
    for k in range(args.rounds):
        t0 = time.perf_counter()
        a = analyse_run(run)
        t1 = time.perf_counter()
        write_report([a], tmp / f"report{k}")
        t_an.append(t1 - t0)
        t_rep.append(time.perf_counter() - t1)
    dump = tmp / "dump.lammpstrj"
    write_dump(dump, args.dump_frames)
    from lmpflow.io.dumps import analyze_dump

    t_dump = []
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        analyze_dump(dump, kn=1e5, density=2000.0, min_contacts=2)
        t_dump.append(time.perf_counter() - t0)
    per_frame = statistics.median(t_dump) / args.dump_frames
    lines = [
        "", "## Analysis speed", "",
        f"Produced by `analysis/bench_analysis.py` (lmpflow {lmpflow.__version__}), "
        f"{args.rounds} rounds, medians, serial.", "",
        "| task | median wall [s] | all rounds [s] |", "|---|---|---|",
        f"| `analyse_run`: {SNAPS} snapshots of N = {N} ({a.network['n_contacts'].mean():.0f} "
        f"contacts each), {SAMPLES} samples, {a.transitions.n_events} events | "
        f"{statistics.median(t_an):.2f} | {', '.join(f'{t:.2f}' for t in t_an)} |",
        f"| `write_report` (6 figures, 2 tables, events.csv) | {statistics.median(t_rep):.2f} | "
        f"{', '.join(f'{t:.2f}' for t in t_rep)} |",
        f"| `analyze_dump` (MDAnalysis + periodic KD-tree), {args.dump_frames} frames of "
        f"N = {N} | {statistics.median(t_dump):.2f} | {', '.join(f'{t:.2f}' for t in t_dump)} |",
        "", f"Goal: 1000 snapshots of N = 4096 analysed in under 60 s: "
        f"{statistics.median(t_an) + statistics.median(t_rep):.1f} s from an lmpflow run "
        f"(analysis + report); from a dump, {per_frame * 1000:.0f} s per 1000 frames "
        f"({per_frame * 1e3:.0f} ms per frame, most of it MDAnalysis's text parser).", "",
        "Event detector on synthetic signals (30 signals x 8 events each, amplitudes "
        "10^1.5 to 10^5, default threshold: factor 10 and 6 sigma):", "",
        "| noise sigma (log10) | recall | precision |", "|---|---|---|",
        *[f"| {s:g} | {r:.3f} | {p:.3f} |" for s, r, p in recall_precision()], ""]
    emit("\n".join(lines), None if args.out == "-" else args.out)


if __name__ == "__main__":
    main()
