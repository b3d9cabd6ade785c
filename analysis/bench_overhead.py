"""The driver's overhead on the demo's scene, whole process against whole process (make bench).

The scene is the demo's (``default``: N = 500, a sample every 500 steps, a contact snapshot
every 5000) without its last stage, an adaptive unloading whose rate only the driver can set,
and without cadence checkpoints (each stage's end still writes one): its ``lmpflow run``
follows its saved deck under ``lmp`` to the last bit, the same steps
(``tests/test_runner.py::test_sampling_leaves_the_trajectory_unchanged``). A cadence
checkpoint re-initialises LAMMPS and changes the roundoff, so that stages that stop at a
pressure stop elsewhere: the default scene is measured against its own loop time (4.).

This machine's process-to-process noise (several per cent, either way) is as large as the
effect, hence estimators that split it:

1. Side by side: ``lmpflow run`` and the deck under the ``lmp`` binary started together, one
   on each core, the cores swapped every round; the rounds' wall ratios. A study of runs side
   by side is this; lmpflow's HDF5 writer thread then shares its run's core (on a free
   second core it would not).
2. Outside LAMMPS's loop: each process's wall over its own LAMMPS loop time (the "Loop time"
   lines of its log), lmpflow's over lmp's, per round: start-up, the driver between runs, the
   samples and snapshots it takes, its checkpoints; free of the noise between processes (a
   process's two times share its machine state). Inside the loop, the loop times' ratio, side
   by side: the sampling fix's computes, the writer thread's share of the core, and hosting
   LAMMPS in Python, measured by itself: the same deck run by LAMMPS inside a Python process
   (the wheel's module, no driver) against the binary, side by side. 1. is 2. times that.
3. Instructions (valgrind's cachegrind, the same count every time): the whole process each,
   split into the functions of LAMMPS and of the lmpflow plugin, and the rest (Python, numpy,
   HDF5, libc, MPI): the work each does, not its time.
4. The demo's scene as ``make demo`` runs it (cadence checkpoints, the adaptive stage): its
   wall over its loop time, in process, two runs side by side per round (2.'s part).

Medians with a 95 % distribution-free interval (:func:`lmpflow.bench.overhead.median_ci`).
The raw rounds go to ``benchmarks/overhead/overhead.json``, saved after each round (an
interrupted bench of the same version continues from it, and ``--extend`` adds rounds to a
finished one); ``--from-json`` writes the section from it without running. Measuring takes
about 60 minutes here, more than half of it under valgrind.

Run: ``.venv/bin/python analysis/bench_overhead.py [--rounds 10] [--append BENCHMARKS.md]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from bench_core import plain_deck, steady_scene  # this folder's: run as a script

import lmpflow
from lmpflow.bench import overhead
from lmpflow.bench.overhead import Command
from lmpflow.bench.speed import lmp_binary, loop_seconds, loop_steps
from lmpflow.io.tables import emit
from lmpflow.model import config
from lmpflow.simulate import plugin

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "overhead" / "overhead.json"
LMP, ENV = lmp_binary()  # not bin/lmp, a wrapper whose start-up would count for lmpflow


def scenes(tmp: Path) -> tuple[Path, Path]:
    """The demo's scene file, and the one :func:`main` compares with its deck."""
    scene = config.load("default")
    whole, steady = tmp / "demo.json", tmp / "demo_steady.json"
    whole.write_text(json.dumps(scene.to_dict()))
    steady.write_text(json.dumps(steady_scene(scene).to_dict()))
    return whole, steady


def lmpflow_run(scene: Path, out: Path) -> Command:
    return Command([sys.executable, "-m", "lmpflow", "run", str(scene), "--out", str(out),
                    "--no-progress"], out.parent)


HOST = ("from lmpflow.simulate import session\n"
        "lmp = session.lammps_module().lammps(cmdargs=['-screen', 'none', '-log', 'log.lammps'])\n"
        "lmp.file('deck.lmp')\nlmp.close()\n")
"""The deck run by LAMMPS in a Python process (the wheel's module, MPI preloaded as lmpflow
does), without lmpflow's driver: what hosting LAMMPS in Python costs by itself."""


def hosted(run: Path, folder: Path) -> Command:
    cmd = plain_deck(run, folder)
    return Command([sys.executable, "-c", HOST], cmd.cwd)


def logged(folder: Path) -> dict[str, float]:
    text = (folder / "log.lammps").read_text()
    return {"loop": loop_seconds(text), "steps": loop_steps(text)}


def measure(tmp: Path, rounds: int, host_rounds: int, demo_rounds: int, count: bool,
            res: dict[str, Any]) -> dict[str, Any]:
    """Fill ``res`` (a fresh one, or what an interrupted bench saved) round by round, saving
    it after each."""
    whole, steady = scenes(tmp)
    first = tmp / "first"  # the deck the lmp runs copy
    if not (first / "deck.lmp").exists():
        shutil.rmtree(first, ignore_errors=True)
        subprocess.run(lmpflow_run(steady, first).argv, check=True, capture_output=True,
                       env=ENV)
    for k in range(len(res["pairs"]), rounds):
        lf, lmp = one_round(k, (tmp / f"lf{k}", lambda f: lmpflow_run(steady, f)),
                            (tmp / f"lmp{k}", lambda f: plain_deck(first, f)))
        res["pairs"].append({"lmpflow": lf, "lmp": lmp})
        save(res)
    res.setdefault("host", [])
    for k in range(len(res["host"]), host_rounds):
        py, lmp = one_round(k, (tmp / f"py{k}", lambda f: hosted(first, f)),
                            (tmp / f"pl{k}", lambda f: plain_deck(first, f)))
        res["host"].append({"python": py, "lmp": lmp})
        save(res)
    for k in range(len(res["demo"]) // 2, demo_rounds):
        res["demo"] += one_round(k, (tmp / f"da{k}", lambda f: lmpflow_run(whole, f)),
                                 (tmp / f"db{k}", lambda f: lmpflow_run(whole, f)))
        save(res)
    if count and shutil.which("valgrind") and "instructions" not in res:
        res["instructions"] = count_instructions(tmp, steady, first)
    res["complete"] = True
    save(res)
    return res


Job = tuple[Path, Callable[[Path], Command]]
"""A run's folder, and its command there (made once the folder is cleared)."""


def one_round(k: int, a: Job, b: Job) -> list[dict[str, float]]:
    """Round ``k`` of the two jobs side by side: each one's wall, loop time and steps."""
    for folder, _ in (a, b):
        shutil.rmtree(folder, ignore_errors=True)
    cmds = [make(folder) for folder, make in (a, b)]
    (wa, wb), = overhead.side_by_side(lambda _: cmds[0], lambda _: cmds[1], 1, ENV, k)
    return [{"wall": wa, **logged(a[0])}, {"wall": wb, **logged(b[0])}]


def save(res: dict[str, Any]) -> None:
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS.with_suffix(".tmp")
    tmp.write_text(json.dumps(res, indent=1))
    tmp.replace(RESULTS)


def machine() -> str:
    """The processor's model (``/proc/cpuinfo``) and how many there are."""
    try:
        info = Path("/proc/cpuinfo").read_text()
        model = next(ln.split(":", 1)[1].strip() for ln in info.splitlines()
                     if ln.startswith("model name"))
    except (OSError, StopIteration):
        model = platform.machine()
    return f"{model}, {os.cpu_count()} processors"


def fresh() -> dict[str, Any]:
    return {"lmpflow_version": lmpflow.__version__, "machine": machine(),
            "date": time.strftime("%Y-%m-%d"), "complete": False, "pairs": [], "demo": []}


def count_instructions(tmp: Path, steady: Path, first: Path) -> dict[str, dict[str, int]]:
    """Cachegrind's counts of both processes, run at the same time."""
    names = overhead.defined_functions([LMP.parent / "liblammps.so.0", plugin.path()])
    for folder in ("cg_lf", "cg_lmp"):
        shutil.rmtree(tmp / folder, ignore_errors=True)
    jobs = {"lmpflow": lmpflow_run(steady, tmp / "cg_lf"),
            "lmp": plain_deck(first, tmp / "cg_lmp")}
    counts = overhead.instructions(jobs, names.__contains__, {**ENV, "PYTHONHASHSEED": "0"})
    for k, folder in (("lmpflow", "cg_lf"), ("lmp", "cg_lmp")):
        counts[k]["steps"] = int(logged(tmp / folder)["steps"])
    return counts


def _ci(values: list[float]) -> str:
    med, lo, hi = overhead.median_ci(values)
    return f"{med:.3f} ({lo:.3f}-{hi:.3f})"


def markdown(res: dict[str, Any]) -> str:
    pairs, demo = res["pairs"], res["demo"]
    n = len(pairs)
    steps = sorted({int(p[s]["steps"]) for p in pairs for s in ("lmpflow", "lmp")})
    wall = [p["lmpflow"]["wall"] / p["lmp"]["wall"] for p in pairs]
    loop = [p["lmpflow"]["loop"] / p["lmp"]["loop"] for p in pairs]
    own = {s: [p[s]["wall"] / p[s]["loop"] for p in pairs] for s in ("lmpflow", "lmp")}
    inproc = [a / b for a, b in zip(own["lmpflow"], own["lmp"])]
    text = [
        "## The driver's overhead on the demo's scene", "",
        f"Produced by `analysis/bench_overhead.py` (`make bench`), lmpflow "
        f"{res['lmpflow_version']}, {res['machine']}, {res['date']}. Whole process against "
        "whole process, serial: `lmpflow run` of the demo's scene (`default`, N = 500) "
        "without its adaptive last stage and without cadence checkpoints, against its saved "
        "deck under the `lmp` binary (not the environment's `bin/lmp`, a Python wrapper whose "
        "start-up would count for lmpflow). The two run the same steps to the last bit "
        f"({'/'.join(map(str, steps))}). Medians over {n} rounds with their 95 % "
        "distribution-free interval.", "",
        "| estimator | lmpflow / lmp |", "|---|---|",
        f"| 1. wall, side by side (one per core, swapped every round) | {_ci(wall)} |",
        f"| 2. outside LAMMPS's loop: (wall / own loop time), lmpflow's over lmp's | "
        f"{_ci(inproc)} |",
        f"| inside it: LAMMPS loop time, side by side | {_ci(loop)} |",
    ]
    host = res.get("host") or []
    if host:
        hw = [h["python"]["wall"] / h["lmp"]["wall"] for h in host]
        hl = [h["python"]["loop"] / h["lmp"]["loop"] for h in host]
        text += [f"| the deck in a Python process (`lammps().file`, no driver), wall, side by "
                 f"side ({len(host)} rounds) | {_ci(hw)} |",
                 f"| its LAMMPS loop time, side by side | {_ci(hl)} |"]
    cg = res.get("instructions")
    if cg:
        a, b = cg["lmpflow"], cg["lmp"]
        text += [
            f"| 3. instructions, whole process (cachegrind) | {a['total'] / b['total']:.4f} |",
            f"| instructions in LAMMPS's and the plugin's functions | "
            f"{a['kept'] / b['kept']:.4f} |"]
    text += [
        "",
        "Own wall over own loop time (median and interval): lmpflow "
        f"{_ci(own['lmpflow'])}, lmp {_ci(own['lmp'])}.", ""]
    if cg:
        a, b = cg["lmpflow"], cg["lmp"]
        text += [
            f"Instructions (steps {a['steps']} and {b['steps']}): lmpflow {a['total']:.4g} "
            f"({a['kept']:.4g} in LAMMPS and the plugin, {a['total'] - a['kept']:.3g} in the "
            f"rest: Python, numpy, HDF5, libc, MPI), lmp {b['total']:.4g} ({b['kept']:.4g}; "
            f"{b['total'] - b['kept']:.3g}). Instructions are work, not seconds: the "
            "interpreter's and HDF5's run at another rate than the contact loop's.", ""]
    dw = [d["wall"] / d["loop"] for d in demo]
    dsteps = sorted({int(d["steps"]) for d in demo})
    text += [
        "The demo's scene as `make demo` runs it (cadence checkpoints every 200000 steps, the "
        f"adaptive stage; {'/'.join(map(str, dsteps))} steps): wall over its own loop time, "
        f"{len(demo)} runs (two side by side per round): {_ci(dw)}; over lmp's own wall over "
        f"its loop time above: {np.median(dw) / np.median(own['lmp']):.3f} (the ratio "
        "of the two medians: 2.'s part, outside LAMMPS's loop). Its deck under `lmp` cannot "
        "run the adaptive stage, and a cadence checkpoint changes the trajectory's roundoff "
        "(a new run segment: atoms sorted, neighbours rebuilt), so that a stage that stops at "
        "a pressure stops elsewhere: the part inside the loop is not measured on this scene "
        "(it is the same sampling fix, writer and host as above).", ""]
    return "\n".join(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--host-rounds", type=int, default=6)
    ap.add_argument("--demo-rounds", type=int, default=3)
    ap.add_argument("--no-instructions", action="store_true", help="skip cachegrind")
    ap.add_argument("--from-json", action="store_true",
                    help=f"write the section from {RESULTS.relative_to(RESULTS.parents[2])}")
    ap.add_argument("--out", type=Path, default=Path("runs/overhead"), help="the runs' folder")
    ap.add_argument("--append", type=Path, default=None)
    ap.add_argument("--extend", action="store_true",
                    help="add rounds to the finished bench of this version in the JSON")
    args = ap.parse_args()
    if args.rounds < 6:
        ap.error(f"--rounds {args.rounds}: at least 6 (for a 95 % interval of the median)")
    for key in ("host_rounds", "demo_rounds"):
        if getattr(args, key) < 1:
            ap.error(f"--{key.replace('_', '-')} {getattr(args, key)}: at least 1")
    if not args.from_json:
        # an interrupted bench of this version continues; a finished one is measured anew,
        # or with --extend takes more rounds (up to --rounds, --host-rounds, --demo-rounds)
        res = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
        if res.get("lmpflow_version") != lmpflow.__version__ or (
                res.get("complete", True) and not args.extend):
            res = fresh()
            shutil.rmtree(args.out, ignore_errors=True)  # its deck names this plugin
        args.out.mkdir(parents=True, exist_ok=True)
        measure(args.out.resolve(), args.rounds, args.host_rounds, args.demo_rounds,
                not args.no_instructions, res)
    emit(markdown(json.loads(RESULTS.read_text())), args.append)


if __name__ == "__main__":
    main()
