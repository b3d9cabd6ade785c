"""Where a step's time goes (issue 14, item 1): LAMMPS's timer sections for lmpflow's contact
model and settings (the lmpflow/hooke plugin, pair newton on, skin 0.1; the chapter's fixes:
nve/sphere, viscous, deform) on the speed bench's jammed packings, N = 1000 and 4096, serial.

Each size: ``ROUNDS`` runs of ``STEPS`` timed steps after a warm-up, the median %total of
each section and of steps/s. This is the deck alone under the plain ``lmp``; what lmpflow's
driver adds around it (sampling, HDF5, Python between chunks) is the overhead measured by
``analysis/bench_core.py``.

Run: ``.venv/bin/python analysis/timer_breakdown.py [--append BENCHMARKS.md]`` (about a
minute, packings cached in ``runs/speed``).
"""

from __future__ import annotations

import argparse
import re
import statistics
from pathlib import Path

from lmpflow.bench import speed
from lmpflow.io.tables import emit

SIZES = (1000, 4096)
ROUNDS, WARM, STEPS = 3, 1000, 4000
_RATE = re.compile(r"([0-9.]+) timesteps/s")


def measure(folder: Path) -> dict[int, dict[str, float]]:
    """Median %total per section (and steps/s) per size."""
    deck = speed.peer_deck(newton=True, skin=0.1, model=speed.plugin_model())
    out = {}
    for n in SIZES:
        pack = speed.make_packing(folder / f"n{n}", n)
        runs = []
        for _ in range(ROUNDS):
            text = speed.run_lmp(pack, deck, WARM, STEPS)
            row = speed.timer_breakdown(text)
            row["steps/s"] = float(_RATE.findall(text)[-1])
            runs.append(row)
        out[n] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    return out


def markdown(res: dict[int, dict[str, float]]) -> str:
    lines = ["## Where the time goes (issue 14, item 1)", "",
             "Produced by `.venv/bin/python analysis/timer_breakdown.py`: LAMMPS's timer "
             "sections (% of the loop time) for lmpflow's contact model and settings (the "
             "lmpflow/hooke plugin, pair newton on, skin 0.1, nve/sphere + viscous + deform) "
             f"on the speed bench's jammed packings (φ = 0.672), serial, {STEPS} timed steps "
             f"after {WARM}, median of {ROUNDS} rounds. The deck alone under the plain `lmp`: "
             "the driver's own overhead is the 'ratio to plain lmp' above.", "",
             "| N | steps/s | " + " | ".join(speed.TIMER_SECTIONS) + " |",
             "|---|---|" + "---|" * len(speed.TIMER_SECTIONS)]
    for n, r in res.items():
        lines.append(f"| {n} | {r['steps/s']:.0f} | " +
                     " | ".join(f"{r[k]:.1f}" for k in speed.TIMER_SECTIONS) + " |")
    lines += ["", "Modify is the three fixes together (LAMMPS does not time fixes one by one); "
              "Comm in a serial run is the periodic images' ghost update.", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/speed"))
    ap.add_argument("--append", type=Path, default=None)
    args = ap.parse_args()
    text = markdown(measure(args.out))
    emit(text, args.append)


if __name__ == "__main__":
    main()
