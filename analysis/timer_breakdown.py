"""Where a step's time goes (issue 14, item 1): LAMMPS's timer sections for lmpflow's contact
model and serial settings (the lmpflow/hooke pair in its images mode and the lmpflow/nve/sphere
fix of the plugin, skin 0.1, fix deform) on the speed bench's jammed packings, N = 1000 and 4096,
serial, and the same with LAMMPS's ghost communication (pair newton on, ghost velocities);
Modify split by fix; and the whole lmpflow run split into LAMMPS's loop and the driver around
it.

* Sections: ``ROUNDS`` runs of ``STEPS`` timed steps after a warm-up under plain ``lmp``, the
  median %total of each section and of steps/s.
* Modify by fix (LAMMPS times the fixes together): by ablation, the same deck without
  ``fix deform`` (its share is the difference) and with mu = 0 (no contact-history fix, whose
  work is done at re-neighbouring); the rest is the integration fix. µs per step, medians.
* The whole lmpflow run (``lmpflow run`` of the speed bench's scene, sampling every 1000
  steps): its wall time against the sum of its chunks' LAMMPS loop times (log.lammps); the
  difference is the driver (Python between chunks, sampling, HDF5). Both are differences
  between runs of WARM + STEPS and WARM steps, so that start-up cancels.

Run: ``.venv/bin/python analysis/timer_breakdown.py [--append BENCHMARKS.md]`` (about two
minutes, packings cached in ``runs/speed``).
"""

from __future__ import annotations

import statistics
from pathlib import Path

from lmpflow.bench import speed
from lmpflow.io.tables import section_cli

SIZES = (1000, 4096)
ROUNDS, WARM, STEPS = 5, 1000, 4000


def _modify_us(text: str) -> float:
    """µs per step in Modify of the timed run."""
    row = text[text.rfind("Modify  |"):].split("|")
    return 1e6 * float(row[2]) / STEPS


def _lmpflow_run(pack: Path, steps: int) -> tuple[float, float]:
    """Wall seconds of an lmpflow run of ``steps`` (its own record) and the sum of its chunks'
    LAMMPS loop times."""
    _, wall = speed.lmpflow_wall(pack, steps, 1)
    return wall, speed.loop_seconds((pack / "speed-run" / "log.lammps").read_text())


def measure(folder: Path) -> dict[int, dict[str, float]]:
    """Median %total per section, steps/s, Modify by fix and the whole run's split, per N."""
    full = speed.lmpflow_deck(1)
    ghosts = speed.peer_deck(newton=True, skin=0.1, model=speed.plugin_model(), fused=True)
    no_deform = "\n".join(ln for ln in full.splitlines() if not ln.startswith("fix 3 "))
    frictionless = full.replace(f" {speed.CHAPTER.mu:g}\nneighbor", " 0\nneighbor")
    assert frictionless != full
    out = {}
    for n in SIZES:
        pack = speed.make_packing(folder / f"n{n}", n)
        runs = []
        for _ in range(ROUNDS):
            text = speed.run_lmp(pack, full, WARM, STEPS)
            row = speed.timer_breakdown(text)
            row["steps/s"] = speed.loop_rate(text, STEPS)
            text = speed.run_lmp(pack, ghosts, WARM, STEPS)
            row |= {f"ghosts {k}": v for k, v in speed.timer_breakdown(text).items()}
            row["ghosts steps/s"] = speed.loop_rate(text, STEPS)
            row["modify_us"] = _modify_us(text)
            row["no_deform_us"] = _modify_us(speed.run_lmp(pack, no_deform, WARM, STEPS))
            row["no_history_us"] = _modify_us(speed.run_lmp(pack, frictionless, WARM, STEPS))
            (w0, l0), (w1, l1) = (_lmpflow_run(pack, k) for k in (WARM, WARM + STEPS))
            row["run_wall_s"], row["run_loop_s"] = w1 - w0, l1 - l0
            runs.append(row)
        out[n] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    return out


def markdown(res: dict[int, dict[str, float]]) -> str:
    lines = ["## Where the time goes (issue 14, item 1)", "",
             "Produced by `.venv/bin/python analysis/timer_breakdown.py`: LAMMPS's timer "
             "sections (% of the loop time) for lmpflow's contact model and serial settings "
             "(the plugin's lmpflow/hooke pair in its images mode and lmpflow/nve/sphere fix "
             "with γ_b only, as the peer decks, skin 0.1, fix deform) on the speed bench's "
             f"jammed packings (φ = 0.672), serial, {STEPS} timed steps after {WARM}, median "
             f"of {ROUNDS} rounds, under the plain `lmp`; and the same with LAMMPS's ghost "
             "communication (pair newton on, ghost velocities sent, forces summed back, as "
             "with pair granular).", "",
             "| N | ghosts | steps/s | " + " | ".join(speed.TIMER_SECTIONS) + " |",
             "|---|---|---|" + "---|" * len(speed.TIMER_SECTIONS)]
    for n, r in res.items():
        for mode, pre in (("images mode: positions only", ""),
                          ("newton on, velocities sent, forces summed back", "ghosts ")):
            lines.append(f"| {n} | {mode} | {r[pre + 'steps/s']:.0f} | " +
                         " | ".join(f"{r[pre + k]:.1f}" for k in speed.TIMER_SECTIONS) + " |")
    lines += ["", "Comm in a serial run is the periodic images' ghost update.", "",
              "Modify by fix, µs per step (by ablation: the deck without `fix deform`, and at "
              "μ = 0, which has no contact-history fix; the integration fix is the rest; the "
              "μ = 0 deck's dynamics and its number of rebuilds differ too, so the history "
              "column is an estimate):", "",
              "| N | Modify | fix deform | contact history | lmpflow/nve/sphere |",
              "|---|---|---|---|---|"]
    for n, r in res.items():
        deform = r["modify_us"] - r["no_deform_us"]
        history = r["modify_us"] - r["no_history_us"]
        lines.append(f"| {n} | {r['modify_us']:.1f} | {deform:.1f} | {history:.1f} | "
                     f"{r['modify_us'] - deform - history:.1f} |")
    lines += ["", f"The whole lmpflow run, {STEPS} steps (`lmpflow run` on the speed bench's "
              "scene: restart, compression at 1e-6, sampling every 1000 steps, no "
              f"checkpoints; a run of {WARM + STEPS} steps less one of {WARM}, so that "
              "start-up cancels), medians:", "",
              "| N | wall s | LAMMPS loop s | driver s | driver share |", "|---|---|---|---|---|"]
    for n, r in res.items():
        driver = r["run_wall_s"] - r["run_loop_s"]
        lines.append(f"| {n} | {r['run_wall_s']:.2f} | {r['run_loop_s']:.2f} | {driver:.2f} | "
                     f"{driver / r['run_wall_s']:.1%} |")
    lines += ["", "The driver's wall time includes LAMMPS's set-up of each chunk (`run N pre "
              "no`), the samples and their HDF5 writes.", ""]
    return "\n".join(lines)


def main() -> None:
    section_cli(__doc__, lambda out: markdown(measure(out)))


if __name__ == "__main__":
    main()
