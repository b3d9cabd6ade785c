"""Per-step speed on a jammed packing: lmpflow's decks, LAMMPS settings and peer engines.

A packing of N spheres is compressed to phi ~ 0.672 (``make_packing``), kept as an lmpflow
checkpoint and as a ``write_data`` file (``packing.data``, the format the peer decks in
``inputs/peers`` read). Each timing runs ``warm`` untimed steps, then ``steps`` timed ones,
as a slow compression (true rate 1e-6, remap x) of that packing:

* ``lmpflow``: the run driver on a scene that restarts from the checkpoint (sampling at the
  default cadence), serial or under ``mpiexec -n 2``;
* ``lmp``: the plain LAMMPS executable on the peer-style deck, with settings varied one at a
  time (pair newton, neighbour skin, OpenMP threads, MPI ranks, the lmpflow/hooke plugin in
  place of pair granular);
* ``liggghts``: LIGGGHTS 3.8 on its peer deck (Debian package ``liggghts``; skipped with a
  message when absent).

Throughput is steps/s of the timed part, parsed from LAMMPS's "Loop time" line or measured
around the driver's run.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from lmpflow.deck.render import processor_grid
from lmpflow.io.folder import RunFolder, checkpoint, sidecar
from lmpflow.model.config import Material, from_dict
from lmpflow.model.physics import CHAPTER_DT
from lmpflow.resources import inputs_dir
from lmpflow.simulate import plugin, session

RATE = 1e-6
_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


def make_packing(folder: Path, n: int, phi: float = 0.672, seed: int = 11) -> Path:
    """Compress a gas of ``n`` spheres to ``phi``; returns the folder (checkpoint + data)."""
    from lmpflow.simulate.runner import run

    data = folder / "packing.data"
    if data.exists():
        return folder
    RunFolder(folder / "run").clear()  # a cache: an interrupted build restarts
    raw = {"name": f"packing{n}", "particles": {"n": n, "seed": seed},
           "output": {"sample_every": 5000, "checkpoint_every": 0},
           "stages": [{"type": "generate", "phi": 0.3, "velocity": 0.01},
                      {"type": "compress", "name": "fast", "strain_rate": 1e-2,
                       "until_phi": 0.6},
                      {"type": "compress", "name": "slow", "strain_rate": 1e-3,
                       "until_phi": phi},
                      {"type": "checkpoint", "name": "jammed"}]}
    run(from_dict(raw), folder / "run", progress=False)
    restart = folder / "run" / checkpoint("jammed")
    lmp = session.open_lammps(None)
    try:
        # the restart's pair style is not restarted (lmpflow re-issues it): any will do here
        lmp.commands_string(f"read_restart {restart}\npair_style zero 1.0\npair_coeff * *\n"
                            f"write_data {data} nocoeff")
    finally:
        lmp.close()
    return folder


CHAPTER = Material()
"""Table 12.1's contact model, as the peer decks of ``inputs/peers`` set it."""
PEER_MODEL = (f"pair_style granular\npair_coeff * * hooke {CHAPTER.kn:g} {CHAPTER.gamma_n:g} "
              f"tangential linear_history {CHAPTER.kt:g} {CHAPTER.gammat_over_gamman:g} "
              f"{CHAPTER.mu:g} damping velocity")


def plugin_model(images: bool = False) -> str:
    """The peer deck's model with the lmpflow/hooke plugin (same coefficients); ``images``: its
    images mode (with :func:`peer_deck`'s ``images``)."""
    m = CHAPTER
    style = "lmpflow/hooke images" if images else "lmpflow/hooke"
    return (f"plugin load {plugin.path()}\npair_style {style}\n"
            f"pair_coeff * * {m.kn:g} {m.gamma_n:g} {m.kt:g} {m.gammat_over_gamman:g} {m.mu:g}")


def peer_deck(newton: bool = False, skin: float = 0.3, omp: int = 0,
              model: str = PEER_MODEL, fused: bool = False, images: bool = False,
              ghost_velocity: bool = True, processors: tuple[int, int, int] | None = None
              ) -> str:
    """The LAMMPS side of ``inputs/peers/lmp_granular.in``, with one setting varied; ``fused``:
    the plugin's ``lmpflow/nve/sphere`` in place of ``nve/sphere`` + ``viscous``, with the same
    damping (gamma_b only, as in the peer decks: lmpflow's own runs add gamma_br); ``images``:
    the plugin's images mode (newton off for pairs; ``newton`` is then ignored);
    ``ghost_velocity``: comm_modify vel yes (no: LAMMPS sends positions only, the images mode
    the velocities of spheres owned elsewhere); ``processors``: LAMMPS's processor grid."""
    pkg = f"package omp {omp}\nsuffix omp\n" if omp else ""
    grid = "processors {} {} {}\n".format(*processors) if processors else ""
    a = 1e-6 / 3
    fixes = (f"fix 1 all lmpflow/nve/sphere {CHAPTER.gamma_b:g} 0\n" if fused else
             f"fix 1 all nve/sphere\nfix 2 all viscous {CHAPTER.gamma_b:g}\n")
    return f"""{pkg}units lj
atom_style sphere
atom_modify map array
boundary p p p
comm_modify vel {'yes' if ghost_velocity else 'no'}
newton {'on' if newton and not images else 'off'} off
{grid}read_data packing.data
{model}
neighbor {skin!r} bin
neigh_modify delay 0 every 1 check yes
timestep {CHAPTER_DT!r}
{fixes}fix 3 all deform 1 x trate {-a!r} y trate {-a!r} z trate {-a!r} remap x
thermo_modify norm no
thermo ${{NRUN}}
run ${{NWARM}}
run ${{NRUN}}
"""


def lmpflow_deck(ranks: int = 1) -> str:
    """The peer deck with lmpflow's settings for ``ranks`` processes (what ``lmpflow run``
    renders): the plugin pair in its images mode with no ghost velocities from LAMMPS,
    ``lmpflow/nve/sphere``, skin 0.1, and lmpflow's processor grid."""
    return peer_deck(skin=0.1, model=plugin_model(images=True), fused=True, images=True,
                     ghost_velocity=False, processors=processor_grid(ranks))


def kernel_deck(mu: float = CHAPTER.mu) -> str:
    """The contact kernel alone on a frozen neighbour list: the packing's atoms stay put (no
    integrator, no deformation, so the list is never rebuilt) while the pair style, lmpflow's
    plugin with the chapter's coefficients and friction ``mu``, is evaluated every step (the
    springs still advance with the recorded velocities). Prints the number of touching pairs
    (``contacts``) before the timed run, whose Pair time is the kernel's."""
    m = CHAPTER
    return f"""units lj
atom_style sphere
atom_modify map array
boundary p p p
comm_modify vel yes
newton on off
read_data packing.data
plugin load {plugin.path()}
pair_style lmpflow/hooke
pair_coeff * * {m.kn:g} {m.gamma_n:g} {m.kt:g} {m.gammat_over_gamman:g} {mu:g}
neighbor 0.1 bin
neigh_modify delay 0 every 1 check yes
timestep {CHAPTER_DT!r}
compute lf_c all contact/atom
compute lf_cs all reduce sum c_lf_c
variable lf_contacts equal c_lf_cs/2
run 0
print "contacts ${{lf_contacts}}"
run ${{NRUN}}
"""


_CONTACTS = re.compile(r"^contacts ([0-9.]+)$", re.M)
_NEIGHS = re.compile(r"Total # of neighbors = (\d+)")


def neighbor_entries(text: str) -> int:
    """The neighbour list's entries at the end of the last run in LAMMPS's output
    ('Total # of neighbors'); RuntimeError if there is none."""
    hits = _NEIGHS.findall(text)
    if not hits:
        raise RuntimeError(f"no 'Total # of neighbors' line in output:\n{text[-2000:]}")
    return int(hits[-1])


def loop_seconds(text: str) -> float:
    """The summed 'Loop time' of every run in LAMMPS's output (0 if none ran)."""
    return sum(float(t) for t, _, _ in _LOOP.findall(text))


def loop_steps(text: str) -> int:
    """The summed steps of every run in LAMMPS's output (0 if none ran)."""
    return sum(int(n) for _, _, n in _LOOP.findall(text))


def kernel_time(text: str) -> dict[str, float]:
    """From the output of :func:`kernel_deck`: the timed run's steps, Pair seconds, neighbour
    entries and touching pairs; ns per entry and per contact per step."""
    loops = _LOOP.findall(text)
    contacts = _CONTACTS.findall(text)
    if not loops or not contacts or not _NEIGHS.search(text):
        raise RuntimeError(f"not the output of a kernel deck:\n{text[-2000:]}")
    steps = int(loops[-1][2])
    pair = float(text[text.rfind("Pair    |"):].split("|")[2])
    entries, touching = neighbor_entries(text), float(contacts[0])
    per_step = 1e9 * pair / steps
    return {"steps": steps, "pair_s": pair, "entries": entries, "contacts": touching,
            "ns_per_entry": per_step / entries, "ns_per_contact": per_step / touching}


def loop_rate(text: str, steps: int | None = None) -> float:
    """steps/s of the last run in LAMMPS's output (its ``Loop time`` line: the timed run,
    after the warm-up); RuntimeError if there is none, or if it ran other than ``steps``."""
    hits = _LOOP.findall(text)
    if not hits:
        raise RuntimeError(f"no 'Loop time' line in output:\n{text[-2000:]}")
    t, _, n = hits[-1]
    if steps is not None and int(n) != steps:
        raise RuntimeError(f"the timed run ran {n} steps, not {steps}:\n{text[-2000:]}")
    return int(n) / float(t)


TIMER_SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")
"""The sections of LAMMPS's 'MPI task timing breakdown' table."""


def timer_breakdown(text: str) -> dict[str, float]:
    """%total of each section of the last 'MPI task timing breakdown' in LAMMPS's output (the
    timed run); RuntimeError if there is none or a section is missing."""
    at = text.rfind("MPI task timing breakdown")
    if at < 0:
        raise RuntimeError(f"no timing breakdown in output:\n{text[-2000:]}")
    out = {}
    for line in text[at:].splitlines()[3:3 + len(TIMER_SECTIONS)]:
        cells = [c.strip() for c in line.split("|")]
        if cells and cells[0] in TIMER_SECTIONS:
            out[cells[0]] = float(cells[-1])
    if set(out) != set(TIMER_SECTIONS):
        raise RuntimeError(f"timing breakdown lacks {sorted(set(TIMER_SECTIONS) - set(out))}")
    return out


def run_lmp(folder: Path, deck: str, warm: int, steps: int, ranks: int = 1,
            omp: int = 0, timeout: float | None = None) -> str:
    """The plain ``lmp`` executable's output on ``deck`` in ``folder`` (under ``mpiexec -n
    ranks`` for more than one rank; ``omp`` OpenMP threads; ``timeout`` s at most)."""
    (folder / "bench.in").write_text(deck)
    exe = str(Path(sys.executable).parent / "lmp")
    cmd = [exe, "-in", "bench.in", "-log", "none", "-var", "NWARM", str(warm), "-var", "NRUN",
           str(steps)]
    if ranks > 1:
        cmd = session.mpiexec(ranks) + cmd
    env = {**os.environ, "OMP_NUM_THREADS": str(max(omp, 1))}
    return subprocess.run(cmd, cwd=folder, capture_output=True, text=True, env=env,
                          check=True, timeout=timeout).stdout


def time_lmp(folder: Path, deck: str, warm: int, steps: int, ranks: int = 1,
             omp: int = 0) -> float:
    """steps/s of the plain ``lmp`` executable on ``deck`` in ``folder``."""
    return loop_rate(run_lmp(folder, deck, warm, steps, ranks, omp), steps)


def lmp_binary() -> tuple[Path, dict[str, str]]:
    """The wheel's ``lmp`` executable itself and the environment to run it in (the mpich
    wheel's ``libmpi.so.12``, in the environment's ``lib/``, on the loader path). The
    environment's ``bin/lmp`` is a Python wrapper that sets that path and starts it: its
    start-up (~0.2 s here) would count against plain LAMMPS in a comparison of walls."""
    exe = Path(session.lammps_module().__file__).parent / "lmp"
    lib = str(Path(sys.prefix) / "lib")
    path = os.environ.get("LD_LIBRARY_PATH")
    return exe, {**os.environ, "LD_LIBRARY_PATH": f"{path}:{lib}" if path else lib}


def liggghts_available() -> str | None:
    """Path of the ``liggghts`` executable, or None."""
    return shutil.which("liggghts")


def time_liggghts(folder: Path, deck_file: Path, warm: int, steps: int, ranks: int = 1) -> float:
    """steps/s of LIGGGHTS on the peer deck (under mpirun.openmpi for 2 ranks)."""
    shutil.copy(deck_file, folder / "lig.in")
    cmd = ["liggghts", "-in", "lig.in", "-log", "none", "-var", "NWARM", str(warm), "-var",
           "NRUN", str(steps)]
    if ranks > 1:
        cmd = ["mpirun.openmpi", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=True)
    return loop_rate(out.stdout)


def lmpflow_wall(folder: Path, steps: int, ranks: int, newton: bool = True
                 ) -> tuple[int, float]:
    restart = (folder / "run" / checkpoint("jammed")).resolve()
    phi0 = float(json.loads(sidecar(restart).read_text())["phi"])
    target = phi0 * math.exp(RATE * CHAPTER_DT * (steps + 0.5))
    raw = {"name": "speed", "output": {"sample_every": 1000, "checkpoint_every": 0},
           "integration": {"newton": newton},
           "stages": [{"type": "restart", "name": "start", "path": str(restart)},
                      {"type": "compress", "name": "timed", "strain_rate": RATE,
                       "until_phi": target}]}
    scene_file = folder / "speed.json"
    scene_file.write_text(json.dumps(raw))
    out = folder / "speed-run"
    RunFolder(out).clear()  # the previous timing's run (refused if it holds anything else)
    cmd = [sys.executable, "-m", "lmpflow", "run", str(scene_file), "--out", str(out),
           "--no-progress"]
    if ranks > 1:
        cmd = session.mpiexec(ranks) + cmd
    done = subprocess.run(cmd, capture_output=True, text=True, check=True)
    state = RunFolder(out).read_state() or {}  # the run's own record, not its message
    ran, wall = int(state.get("steps_run", -1)), float(state.get("wall_seconds", math.nan))
    if abs(ran - steps) > 1 or not wall > 0:
        raise RuntimeError(f"lmpflow ran {ran} steps in {wall} s, not {steps}: "
                           f"{done.stdout[-500:]}{done.stderr[-500:]}")
    return ran, wall


def time_lmpflow(folder: Path, warm: int, steps: int, ranks: int = 1,
                 newton: bool = True) -> float:
    """steps/s of lmpflow's whole driver (sampling, HDF5, Python between chunks) compressing
    the packing at 1e-6: (T(warm + steps) - T(warm)) over ``steps``, so start-up cancels;
    ``newton``: ``integration.newton``."""
    n_short, t_short = lmpflow_wall(folder, warm, ranks, newton)
    n_long, t_long = lmpflow_wall(folder, warm + steps, ranks, newton)
    return (n_long - n_short) / (t_long - t_short)


PEERS = Path(os.environ.get("LMPFLOW_PEERS", inputs_dir() / "peers"))
"""The peer decks (``lig.in``, ``lmp_granular.in``, ``yade_bench.py``), shipped in the
package's ``inputs/peers``; override with the environment variable LMPFLOW_PEERS."""


SERIAL_SETTINGS = "lmp, plugin images mode and integration fix, skin 0.1 (lmpflow's settings)"
LMPFLOW = "lmpflow (default run: plugin, sampling)"
LMPFLOW_2 = "lmpflow, 2 MPI ranks"
LIGGGHTS = "LIGGGHTS 3.8"
LIGGGHTS_2 = "LIGGGHTS 3.8, 2 MPI ranks"


def _variants(folder: Path, warm: int, steps: int) -> dict[str, Any]:
    """name -> zero-argument timer returning steps/s."""
    plug = plugin_model()
    v: dict[str, Any] = {
        "lmp, newton off (peer deck)": lambda: time_lmp(folder, peer_deck(), warm, steps),
        "lmp, pair newton on": lambda: time_lmp(folder, peer_deck(newton=True), warm, steps),
        "lmp, skin 0.1": lambda: time_lmp(folder, peer_deck(skin=0.1), warm, steps),
        "lmp, skin 0.6": lambda: time_lmp(folder, peer_deck(skin=0.6), warm, steps),
        "lmp, pair newton on, skin 0.1": lambda: time_lmp(
            folder, peer_deck(newton=True, skin=0.1), warm, steps),
        "lmp, 2 OpenMP threads": lambda: time_lmp(folder, peer_deck(omp=2), warm, steps, omp=2),
        "lmp, 2 MPI ranks": lambda: time_lmp(folder, peer_deck(), warm, steps, ranks=2),
        "lmp, 2 MPI ranks, pair newton on, skin 0.1": lambda: time_lmp(
            folder, peer_deck(newton=True, skin=0.1), warm, steps, ranks=2),
        "lmp, lmpflow/hooke plugin, pair newton on, skin 0.1": lambda: time_lmp(
            folder, peer_deck(newton=True, skin=0.1, model=plug), warm, steps),
        "lmp, plugin pair and integration fix, pair newton on, skin 0.1":
            lambda: time_lmp(folder, peer_deck(newton=True, skin=0.1, model=plug, fused=True),
                             warm, steps),
        SERIAL_SETTINGS: lambda: time_lmp(folder, lmpflow_deck(1), warm, steps),
        "lmp, plugin pair and integration fix, 2 MPI ranks, pair newton on":
            lambda: time_lmp(folder, peer_deck(newton=True, skin=0.1, model=plug, fused=True),
                             warm, steps, ranks=2),
        "lmp, plugin images mode and integration fix, 2 MPI ranks (lmpflow's settings)":
            lambda: time_lmp(folder, lmpflow_deck(2), warm, steps, ranks=2),
        "lmp, the same with ghost velocities from LAMMPS (vel yes) and LAMMPS's grid":
            lambda: time_lmp(folder, peer_deck(skin=0.1, model=plugin_model(images=True),
                                               fused=True, images=True), warm, steps, ranks=2),
        "lmp, plugin pair and integration fix, 2 MPI ranks, pair newton off":
            lambda: time_lmp(folder, peer_deck(newton=False, skin=0.1, model=plug, fused=True),
                             warm, steps, ranks=2),
        LMPFLOW: lambda: time_lmpflow(folder, warm, steps),
        LMPFLOW_2: lambda: time_lmpflow(folder, warm, steps, ranks=2),
        "lmpflow, 2 MPI ranks, integration.newton = false":
            lambda: time_lmpflow(folder, warm, steps, ranks=2, newton=False),
    }
    lig = PEERS / "lig.in"
    if liggghts_available() and lig.exists():
        v[LIGGGHTS] = lambda: time_liggghts(folder, lig, warm, steps)
        v[LIGGGHTS_2] = lambda: time_liggghts(folder, lig, warm, steps, 2)
    return v


LARGEST = 4096
"""The size whose step count ``benchmark`` is given; smaller sizes run proportionally more."""


def steps_at(n: int, steps: int) -> int:
    """Timed steps at N = ``n``: ``steps`` at N = LARGEST, the same atom-steps below (the
    shortest timings here vary most)."""
    return steps * max(1, round(LARGEST / n))


def benchmark(folder: Path, sizes: list[int], steps: int = 4000, rounds: int = 3,
              say: Any = print) -> str:
    """Interleaved rounds of every variant for each N; Markdown with medians and ratios."""
    import statistics

    folder.mkdir(parents=True, exist_ok=True)
    lines = ["## Speed on jammed packings", "",
             f"Produced by `lmpflow bench speed`: {rounds} interleaved rounds, medians, "
             f"{steps} timed steps at N = {LARGEST} after {steps // 4} warm-up steps (more "
             "at smaller N, the same atom-steps: a timed part of a second or more), "
             "compression at 1e-6 of a packing at phi = 0.672 with the chapter's contact "
             "model (the peer decks of `inputs/peers`). Ratios are to the serial LAMMPS peer "
             "deck of the same N.", ""]
    if not liggghts_available():
        lines += ["LIGGGHTS is not installed (Debian package `liggghts`): its rows are "
                  "skipped.", ""]
    medians: dict[str, dict[str, float]] = {}
    for n in sizes:
        pack = make_packing(folder / f"n{n}", n)
        n_steps = steps_at(n, steps)
        timers = _variants(pack, n_steps // 4, n_steps)
        got: dict[str, list[float]] = {k: [] for k in timers}
        for r in range(rounds):
            for name, fn in timers.items():
                try:
                    got[name].append(fn())
                except (subprocess.CalledProcessError, RuntimeError) as err:
                    say(f"N={n} {name}: failed: {str(err)[:200]}")
                    continue
                say(f"N={n} round {r + 1} {name}: {got[name][-1]:.0f} steps/s")
        medians[str(n)] = {k: statistics.median(v) for k, v in got.items() if v}
        base = statistics.median(got["lmp, newton off (peer deck)"])
        lines += [f"N = {n}:", "", "| variant | median steps/s | atom-steps/s | all rounds | "
                  "ratio |", "|---|---|---|---|---|"]
        for name, vals in got.items():
            if not vals:
                lines.append(f"| {name} | failed | | | |")
                continue
            med = statistics.median(vals)
            lines.append(f"| {name} | {med:.0f} | {med * n:.3g} | "
                         f"{', '.join(f'{x:.0f}' for x in vals)} | {med / base:.2f} |")
        lines.append("")
        for mine, peer in ((LMPFLOW, LIGGGHTS), (LMPFLOW_2, LIGGGHTS_2)):
            if got.get(mine) and got.get(peer):
                ratio = statistics.median(got[mine]) / statistics.median(got[peer])
                lines.append(f"- {mine} / {peer}: {ratio:.2f}")
        lines.append("")
    (folder / MEDIANS).write_text(json.dumps(medians, indent=1))
    return "\n".join(lines)


MEDIANS = "medians.json"
"""Median steps/s per N and variant of the last ``benchmark`` (read by the accuracy bench)."""


def measured(folder: Path, n: int, variant: str = LMPFLOW) -> float | None:
    """The median steps/s ``benchmark`` measured for ``variant`` at ``n``, if it ran."""
    path = folder / MEDIANS
    if not path.exists():
        return None
    return json.loads(path.read_text()).get(str(n), {}).get(variant)
