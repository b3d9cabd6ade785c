"""The contact kernel against this core's limits (issue 14, item 2).

1. The kernel alone: lmpflow's plugin on the speed bench's jammed packings with the neighbour
   list frozen (``lmpflow.bench.speed.kernel_deck``: no integrator, so no rebuild), serial; ns
   per neighbour entry and per touching pair, with friction (springs) and without (mu = 0).
2. This core's limits, measured by ``analysis/kernel_bound.cpp`` compiled with the plugin's
   own code generation (``lmpflow.simulate.plugin.CODEGEN``): vector sqrt and division
   throughput, gathered doubles, bytes streamed from L2 and from memory.
3. The kernel's demand per neighbour entry, counted from ``lmpflow_contact.h`` and
   ``pair_lmpflow_hooke.h`` (DEMAND), and its lower bound: the largest of the divider time (sqrt +
   div, one unit), the gather time and the L2 traffic time (optimistic: they are taken to overlap
   perfectly). It is the floor of this design (two passes, their traffic between them, every entry
   evaluated), not of every possible kernel.
4. The whole step of lmpflow's deck (plugin, nve/sphere with damping, deform) per entry, and
   its ratio to that bound.

Run: ``.venv/bin/python analysis/kernel_bound.py [--append BENCHMARKS.md]`` (about a minute;
packings cached in ``runs/speed``).
"""

from __future__ import annotations

import statistics
import subprocess
import tempfile
from pathlib import Path

from lmpflow.bench import speed
from lmpflow.io.tables import section_cli
from lmpflow.simulate import plugin

SIZES = (1000, 4096)
ROUNDS, STEPS = 3, 2000
HERE = Path(__file__).parent

DEMAND = {
    # per neighbour entry of pass 1 and pass 2 (lmpflow_contact.h: contact_law, contacts,
    # sum_onto_atoms); every entry is evaluated, touching or not (the loop is branch-free)
    "friction": {"sqrt": 3,   # |x_ij|; the rotation's length ratio |xi| / |xi_t|; |F_t|
                 "div": 3,    # 1/|x_ij|; the rotation's length ratio; the Coulomb scale
                 "gathered": 20,   # x, v, omega of i and j (18), radii (2)
                 # i, j (8) + spring read and write (48) + 10 outputs (80); pass 2: i, j (8)
                 # + 9 outputs (72) + force and torque of i and j read and written (192)
                 "bytes": 408},
    "frictionless": {"sqrt": 1, "div": 1, "gathered": 14,   # x, v of i and j, radii
                     # 8 + 4 outputs (32); pass 2: 8 + 3 outputs (24) + forces of i, j (96)
                     "bytes": 168},
}


def limits(natoms: int) -> dict[str, float]:
    """ns per double (sqrt, div, gather) and per byte (l2, stream) on this core."""
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "kernel_bound"
        subprocess.run([plugin._compiler(), *plugin.CODEGEN, str(HERE / "kernel_bound.cpp"),
                        "-o", str(exe)], check=True)
        out = subprocess.run([str(exe), str(natoms)], capture_output=True, text=True,
                             check=True).stdout
    return {k: float(v) for k, v in (ln.split() for ln in out.splitlines())}


def bound(demand: dict[str, float], lim: dict[str, float]) -> tuple[float, str]:
    """The kernel's lower bound per entry (ns) and which limit sets it."""
    parts = {"divider": demand["sqrt"] * lim["sqrt"] + demand["div"] * lim["div"],
             "gathers": demand["gathered"] * lim["gather"],
             "L2 traffic": demand["bytes"] * lim["l2"]}
    name = max(parts, key=parts.get)
    return parts[name], name


def step_ns(folder: Path) -> float:
    """ns per step of lmpflow's serial settings (the plugin's images mode) under plain lmp."""
    text = speed.run_lmp(folder, speed.lmpflow_deck(1), 500, STEPS)
    return 1e9 / speed.loop_rate(text, STEPS)


def measure(folder: Path) -> list[dict]:
    rows = []
    for n in SIZES:
        pack = speed.make_packing(folder / f"n{n}", n)
        lim = limits(natoms=2 * n)   # owned atoms and their ghosts, about
        step = statistics.median(step_ns(pack) for _ in range(ROUNDS))
        for case, mu in (("friction", speed.CHAPTER.mu), ("frictionless", 0.0)):
            runs = [speed.kernel_time(speed.run_lmp(pack, speed.kernel_deck(mu), 0, STEPS))
                    for _ in range(ROUNDS)]
            k = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
            b, which = bound(DEMAND[case], lim)
            rows.append({"n": n, "case": case, **k, "bound": b, "limit": which,
                         "step": step / k["entries"] if case == "friction" else float("nan"),
                         "lim": lim})
    return rows


def markdown(rows: list[dict]) -> str:
    lim = rows[-1]["lim"]
    lines = ["## The contact kernel against this core's limits (issue 14, item 2)", "",
             "Produced by `.venv/bin/python analysis/kernel_bound.py`: the plugin's kernel "
             f"alone on a frozen neighbour list of the speed bench's packings (serial, {STEPS} "
             f"steps, median of {ROUNDS}), this core's limits measured by "
             "`analysis/kernel_bound.cpp` with the plugin's code generation, and the "
             "kernel's demand per neighbour entry counted from its source "
             "(`analysis/kernel_bound.py: DEMAND`). The bound is the largest of the divider, "
             "gather and L2 times, as if they overlapped perfectly: the floor of this kernel's "
             "design (its two passes' traffic included, every entry evaluated), which its code "
             "cannot beat; another design (one pass, fewer square roots) has another floor.",
             "",
             "This core (N = 4096's working set): vector sqrt "
             f"{lim['sqrt']:.2f} ns and division {lim['div']:.2f} ns per double, a gathered "
             f"double {lim['gather']:.2f} ns, L2 {1 / lim['l2']:.0f} GB/s, memory "
             f"{1 / lim['stream']:.0f} GB/s (triad).", "",
             "| N | model | entries | touching | kernel ns/entry | ns/contact | bound ns/entry "
             "(set by) | kernel / bound | whole step ns/entry | step / bound |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        step = "" if r["step"] != r["step"] else f"{r['step']:.1f}"
        ratio = "" if r["step"] != r["step"] else f"{r['step'] / r['bound']:.1f}"
        lines.append(f"| {r['n']} | {r['case']} | {r['entries']:.0f} | {r['contacts']:.0f} | "
                     f"{r['ns_per_entry']:.1f} | {r['ns_per_contact']:.1f} | "
                     f"{r['bound']:.1f} ({r['limit']}) | {r['ns_per_entry'] / r['bound']:.1f} | "
                     f"{step} | {ratio} |")
    lines += ["", "The whole step is lmpflow's serial settings under plain `lmp` (the plugin "
              "pair in its images mode, `lmpflow/nve/sphere`, `fix deform`, skin 0.1), per "
              "neighbour entry the kernel evaluates (each pair once, as newton on lists it).",
              ""]
    return "\n".join(lines)


def main() -> None:
    section_cli(__doc__, lambda out: markdown(measure(out)))


if __name__ == "__main__":
    main()
