"""Scaling beyond this machine (issue 14, item 4): a per-rank cost model of lmpflow's step,
calibrated on this machine's 1-2 ranks, its decomposition checked against LAMMPS's own up to 64
ranks, and extrapolated to 64 ranks of a cluster.

lmpflow's parallel deck is the plugin's images mode (newton off for pairs, no forces summed
back): LAMMPS sends every ghost its position, the plugin sends the velocities and spins of the
ghosts of spheres owned elsewhere, in the exchanges between processes. The model, per rank and
step (the fullest rank sets the pace):

    t(P) = a(n) n + b g_r + d g_r + m alpha + bytes / beta + alpha ceil(log2 P)

* n = N / P owned atoms; g ghost atoms, from the subdomain geometry: g = rho [(l_x + 2 r_c)
  (l_y + 2 r_c)(l_z + 2 r_c) - l_x l_y l_z], rho = N / V, l = box / processor grid (that of
  lmpflow's decks, ``render.processor_grid``), r_c = 2 r_max + skin (LAMMPS's ghost cutoff);
  checked against the Nghost LAMMPS reports for P = 1 ... 64 (oversubscribed ``run 0``: the
  decomposition, not the time);
  g_r of them image spheres owned elsewhere (outside the subdomain in a split dimension);
* a(n): the step per owned atom of lmpflow's serial deck (images mode, no ghost velocities),
  measured at N = 1000 and 4096 (interpolated in log n, held at N = 1000's value below:
  smaller subdomains fit the caches better, but LAMMPS's fixed costs per step weigh more);
* b: the cost per ghost of sending it velocities and spins (the serial deck with LAMMPS
  sending them, ``comm_modify vel yes``, less the serial deck, over Nghost), paid by the
  ghosts of spheres owned elsewhere (all of them: an upper bound, as the plugin sends only
  those its entries read, ~60 % at N = 1000 on 2 ranks);
* d: the pair work per ghost of a sphere owned elsewhere, whose contacts both processes
  evaluate: pair time with every ghost's contacts evaluated twice (plugin, newton off, one
  process) less once (newton on), over Nghost;
* m = 4 messages per split dimension (x from LAMMPS, v and omega from the plugin, to both
  neighbours; 72 bytes per ghost of that exchange), and the neighbour check's allreduce every
  step (log2 P latencies);
* alpha: this machine's, the 2-rank step's residual per message at each size (it includes
  the ranks' waiting for each other); a cluster's are assumed: alpha = 2 us, beta = 10 GB/s
  (InfiniBand HDR-class, a rank per core, no other jobs' traffic).

Run: ``.venv/bin/python analysis/scaling_model.py [--append BENCHMARKS.md]`` (about four
minutes; packings cached in ``runs/speed``).
"""

from __future__ import annotations

import math
import re
import statistics
from pathlib import Path

from lmpflow.bench import speed
from lmpflow.deck.render import processor_grid
from lmpflow.io.tables import section_cli
from lmpflow.model.config import Particles

SIZES = (1000, 4096)
ROUNDS, WARM, STEPS = 3, 1000, 4000
GRID_RANKS = (1, 2, 4, 8, 16, 32, 64)
TIMEOUT = 1800.0
"""Seconds one lmp run may take (64 oversubscribed ranks start slowly)."""
CLUSTER = {"alpha": 2e-6, "beta": 10e9}
"""Assumed interconnect of a cluster: latency per message (s) and bandwidth (B/s)."""
BYTES_FORWARD = 72
"""Per ghost of an exchange between processes and step: x, v, omega (9 doubles); the images
mode sums no forces back."""
MESSAGES = 4
"""Per split dimension and step: x (LAMMPS) and v, omega (the plugin) to both neighbours."""

_HIST = r"^{}:\s+([0-9.e+]+) ave\s+([0-9.e+]+) max"
_GRID = re.compile(r"(\d+) by (\d+) by (\d+) MPI processor grid")
_BOX = re.compile(r"orthogonal box = \(([-0-9.e+]+) ([-0-9.e+]+) ([-0-9.e+]+)\) to "
                  r"\(([-0-9.e+]+) ([-0-9.e+]+) ([-0-9.e+]+)\)")


def histogram(text: str, name: str) -> tuple[float, float]:
    """(ave, max) of a per-rank count LAMMPS reports after a run (Nlocal, Nghost, Neighs)."""
    found = re.findall(_HIST.format(name), text, re.M)
    if not found:
        raise ValueError(f"no '{name}:' line in LAMMPS's output")
    ave, top = found[-1]
    return float(ave), float(top)


def grid(text: str) -> tuple[int, int, int]:
    """LAMMPS's processor grid (px, py, pz)."""
    found = _GRID.findall(text)
    if not found:
        raise ValueError("no 'MPI processor grid' line in LAMMPS's output")
    return tuple(int(v) for v in found[-1])


def box(text: str) -> tuple[float, float, float]:
    """The box lengths LAMMPS read."""
    lo_hi = [float(v) for v in _BOX.findall(text)[-1]]
    return lo_hi[3] - lo_hi[0], lo_hi[4] - lo_hi[1], lo_hi[5] - lo_hi[2]


def ghosts(n: int, lengths: tuple[float, ...], procs: tuple[int, ...], rc: float) -> float:
    """Ghost atoms of one subdomain: rho [prod(l_d + 2 r_c) - prod(l_d)], l_d = L_d / p_d
    (a periodic dimension of one processor images itself the same way)."""
    rho = n / math.prod(lengths)
    sub = [length / p for length, p in zip(lengths, procs)]
    return rho * (math.prod(s + 2 * rc for s in sub) - math.prod(sub))


def remote_ghosts(n: int, lengths: tuple[float, ...], procs: tuple[int, ...], rc: float
                  ) -> float:
    """Ghosts of spheres owned elsewhere: those outside the subdomain in a split dimension
    (in an unsplit one a ghost is a periodic image of this process's own sphere)."""
    rho = n / math.prod(lengths)
    sub = [length / p for length, p in zip(lengths, procs)]
    local = math.prod(s if p > 1 else s + 2 * rc for s, p in zip(sub, procs)) - math.prod(sub)
    return ghosts(n, lengths, procs, rc) - rho * local


def exchange(n: int, lengths: tuple[float, ...], procs: tuple[int, ...], rc: float
             ) -> tuple[int, float]:
    """MPI messages per step and their bytes: per split dimension, MESSAGES messages carrying
    the ghosts of that exchange (a slab r_c thick over the subdomain's face, grown by the
    exchanges before it, as LAMMPS's brick communication does)."""
    rho = n / math.prod(lengths)
    sub = [length / p for length, p in zip(lengths, procs)]
    messages, nbytes, grown = 0, 0.0, list(sub)
    for d, p in enumerate(procs):
        face = math.prod(grown[k] for k in range(3) if k != d)
        if p > 1:
            messages += MESSAGES
            nbytes += 2 * rho * rc * face * BYTES_FORWARD
        grown[d] += 2 * rc
    return messages, nbytes


def step_seconds(n_rank: float, g_r: float, msgs: int, nbytes: float, ranks: int,
                 a: float, b: float, d: float, alpha: float, beta: float) -> float:
    """The model's step: a n + (b + d) g_r + m alpha + bytes / beta + alpha ceil(log2 P) (the
    ghosts' positions are in a, as the serial step's cost per ghost)."""
    net = 0.0 if ranks == 1 else msgs * alpha + nbytes / beta + alpha * math.ceil(
        math.log2(ranks))
    return a * n_rank + (b + d) * g_r + net


def measure(folder: Path) -> dict:
    """Timings (1 and 2 ranks, medians) and LAMMPS's decompositions (1 ... 64 ranks)."""
    rc = 2 * Particles().r_max + 0.1    # the speed packings' radii, skin 0.1
    out: dict = {"rc": rc, "sizes": {}}
    for n in SIZES:
        pack = speed.make_packing(folder / f"n{n}", n)
        plug = speed.plugin_model()
        decks = {"serial": speed.lmpflow_deck(1),
                 "velocities": speed.peer_deck(skin=0.1, model=speed.plugin_model(True),
                                               fused=True, images=True),    # vel yes
                 "twice": speed.peer_deck(skin=0.1, model=plug, fused=True),
                 "once": speed.peer_deck(newton=True, skin=0.1, model=plug, fused=True)}
        rounds = []
        for _ in range(ROUNDS):
            logs = {k: speed.run_lmp(pack, deck, WARM, STEPS, timeout=TIMEOUT)
                    for k, deck in decks.items()}
            two = speed.run_lmp(pack, speed.lmpflow_deck(2), WARM, STEPS, ranks=2,
                                timeout=TIMEOUT)
            pair = {k: speed.timer_breakdown(logs[k])["Pair"] / 100 / speed.loop_rate(
                logs[k], STEPS) for k in ("twice", "once")}
            rounds.append({"t1": 1 / speed.loop_rate(logs["serial"], STEPS),
                           "t1_velocities": 1 / speed.loop_rate(logs["velocities"], STEPS),
                           "pair_twice": pair["twice"], "pair_once": pair["once"],
                           "t2": 1 / speed.loop_rate(two, STEPS),
                           "g1": histogram(logs["serial"], "Nghost")[0]})
        serial = logs["serial"]
        row = {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}
        row["box"] = box(serial)
        decomp = {}
        for p in (GRID_RANKS if n == max(SIZES) else GRID_RANKS[:2]):
            text = speed.run_lmp(pack, speed.lmpflow_deck(p), 0, 0, ranks=p, timeout=TIMEOUT)
            decomp[p] = {"grid": grid(text), "nlocal": histogram(text, "Nlocal"),
                         "nghost": histogram(text, "Nghost")}
        row["decomp"] = decomp
        out["sizes"][n] = row
    return out


def calibrate(res: dict) -> dict:
    """a(N) per owned atom, b and d per ghost (medians over the sizes), and this machine's
    alpha per message: the 2-rank step's residual after the rest, per message (2 and the
    allreduce), at each size; alpha here is their mean."""
    rc, sizes = res["rc"], res["sizes"]
    a = {n: r["t1"] / n for n, r in sizes.items()}
    b = statistics.median((r["t1_velocities"] - r["t1"]) / r["g1"] for r in sizes.values())
    d = statistics.median((r["pair_twice"] - r["pair_once"]) / r["g1"] for r in sizes.values())
    cal = {"a": a, "b": b, "d": d}
    per_size = {}
    for n, r in sizes.items():
        procs = r["decomp"][2]["grid"]
        msgs, _ = exchange(n, r["box"], procs, rc)
        rest = predict(n, r["box"], procs, rc, cal, 0.0, math.inf)
        per_size[n] = (r["t2"] - rest) / (msgs + 1)
    return {**cal, "alpha_sizes": per_size, "alpha_here": statistics.mean(per_size.values())}


def a_of(n_rank: float, a: dict[int, float]) -> float:
    """a at n owned atoms per rank: interpolated in log n between the measured sizes, held at
    the end values outside."""
    (n0, a0), (n1, a1) = sorted(a.items())
    if n_rank <= n0:
        return a0
    if n_rank >= n1:
        return a1
    w = math.log(n_rank / n0) / math.log(n1 / n0)
    return a0 + w * (a1 - a0)


def predict(n: int, lengths: tuple[float, ...], procs: tuple[int, ...], rc: float, cal: dict,
            alpha: float, beta: float) -> float:
    ranks = math.prod(procs)
    if ranks == 1:
        return a_of(n, cal["a"]) * n
    g_r = remote_ghosts(n, lengths, procs, rc)
    msgs, nbytes = exchange(n, lengths, procs, rc)
    return step_seconds(n / ranks, g_r, msgs, nbytes, ranks, a_of(n / ranks, cal["a"]),
                        cal["b"], cal["d"], alpha, beta)


def markdown(res: dict) -> str:
    cal = calibrate(res)
    rc, sizes = res["rc"], res["sizes"]
    lines = ["## Scaling beyond this machine (issue 14, item 4)", "",
             "Produced by `.venv/bin/python analysis/scaling_model.py`: a per-rank cost model "
             "of lmpflow's step in the plugin's images mode, t = a(n) n + (b + d) g_r + m α + "
             "bytes/β + α log2 P (n owned atoms, g_r ghosts of spheres owned elsewhere, "
             "m MPI messages; the script's docstring has the terms), "
             "calibrated on this machine's 1-2 ranks (lmpflow's decks under plain `lmp` on "
             f"the speed bench's packings, {STEPS} steps, median of {ROUNDS}), its "
             "decomposition checked against LAMMPS's.", "",
             "Calibration: a = " + ", ".join(f"{v * 1e9:.0f} ns per owned atom at N = {n}"
                                             for n, v in sorted(cal["a"].items()))
             + f" (one process); b = {cal['b'] * 1e9:.1f} ns per ghost of a sphere owned "
             f"elsewhere (sending it velocities); d = {cal['d'] * 1e9:.1f} ns per such ghost "
             "(its contacts evaluated on both sides); α on this machine, the 2-rank step's "
             "residual per message (it includes the ranks' waiting for each other): "
             + ", ".join(f"{v * 1e6:.1f} µs at N = {n}"
                         for n, v in sorted(cal["alpha_sizes"].items()))
             + f", mean {cal['alpha_here'] * 1e6:.1f} µs.", "",
             "Ghosts per rank, model against LAMMPS (`run 0` under `mpiexec -n P`, "
             "oversubscribed: the decomposition, not the time), N = 4096:", "",
             "| P | grid | owned per rank | ghosts (LAMMPS, ave / max) | ghosts (model) |",
             "|---|---|---|---|---|"]
    big = max(sizes)
    r = sizes[big]
    for p, d in r["decomp"].items():
        g = ghosts(big, r["box"], d["grid"], rc)
        lines.append(f"| {p} | {'x'.join(map(str, d['grid']))} | {d['nlocal'][0]:.0f} | "
                     f"{d['nghost'][0]:.0f} / {d['nghost'][1]:.0f} | {g:.0f} |")
    lines += ["", "The model against this machine's 2-rank runs (α: the mean of both sizes):",
              "",
              "| N | 1 rank measured | 2 ranks measured | 2 ranks model | model / measured |",
              "|---|---|---|---|---|"]
    for n, r in sorted(sizes.items()):
        t2 = predict(n, r["box"], r["decomp"][2]["grid"], rc, cal, cal["alpha_here"],
                     math.inf)
        lines.append(f"| {n} | {1 / r['t1']:.0f} steps/s | {1 / r['t2']:.0f} steps/s | "
                     f"{1 / t2:.0f} steps/s | {r['t2'] / t2:.2f} |")
    lines += ["", f"Extrapolated to a cluster (α = {CLUSTER['alpha'] * 1e6:.0f} µs, β = "
              f"{CLUSTER['beta'] / 1e9:.0f} GB/s), strong scaling; parallel efficiency "
              "E = t(1) / (P t(P)), the share of P side-by-side runs' throughput that one run "
              "on P ranks keeps:", "",
              "| N | P | atoms per rank | ghosts per rank | steps/s | atom-steps/s per rank "
              "| E |", "|---|---|---|---|---|---|---|"]
    for n in (1000, 4096, 32768, 262144):
        ref = sizes[big]
        lengths = tuple(x * (n / big) ** (1 / 3) for x in ref["box"])
        t1 = predict(n, lengths, (1, 1, 1), rc, cal, CLUSTER["alpha"], CLUSTER["beta"])
        for p in (1, 2, 8, 16, 64):
            procs = grid_of(p)
            t = predict(n, lengths, procs, rc, cal, CLUSTER["alpha"], CLUSTER["beta"])
            g = ghosts(n, lengths, procs, rc) if p > 1 else 0.0
            lines.append(f"| {n} | {p} | {n / p:.0f} | {g:.0f} | {1 / t:.0f} | "
                         f"{n / p / t:.2e} | {t1 / (p * t):.2f} |")
    half = {p: _break_even(p, sizes[big]["box"], big, rc, cal) for p in (2, 8, 16, 64)}
    lines += ["", "Limits of the model: a(n) is the serial step per owned atom, so it holds "
              "the serial run's own cost per ghost (positions sent, binning, list building) "
              "at that run's ghosts per atom (1.3 at N = 1000, 0.7 at N = 4096); a subdomain "
              "of 64 atoms has 4.7, so there the model underestimates the step and the "
              "efficiencies are upper bounds. The 2-rank check is not independent: α is fitted "
              "to the same runs (its spread between the sizes is the check). On a cluster α "
              "also absorbs re-neighbouring messages and waiting for the slowest rank, which "
              "2 µs leaves out.", ""]
    lines += ["Break-even: one run on P ranks keeps half of P side-by-side runs' "
              "throughput (E = 0.5) from N = " + ", ".join(
                  f"{v:,.0f} (P = {p})" for p, v in half.items()) + ". Below that, a study's "
              "runs side by side, a rank each, finish the study sooner; one run on P ranks "
              "only shortens the wait for that one run.", ""]
    return "\n".join(lines)


def grid_of(p: int) -> tuple[int, int, int]:
    """The processor grid of lmpflow's decks on p ranks (one on one rank)."""
    return processor_grid(p) or (1, 1, 1)


def _break_even(p: int, lengths0: tuple[float, ...], n0: int, rc: float, cal: dict) -> float:
    """The N at which one run on p cluster ranks reaches E = 0.5 (bisection in log N)."""
    def eff(n: float) -> float:
        lengths = tuple(x * (n / n0) ** (1 / 3) for x in lengths0)
        t1 = predict(int(n), lengths, (1, 1, 1), rc, cal, CLUSTER["alpha"], CLUSTER["beta"])
        t = predict(int(n), lengths, grid_of(p), rc, cal, CLUSTER["alpha"],
                    CLUSTER["beta"])
        return t1 / (p * t)
    lo, hi = 100.0, 1e9
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if eff(mid) >= 0.5 else (mid, hi)
    return hi


def main() -> None:
    section_cli(__doc__, lambda out: markdown(measure(out)))


if __name__ == "__main__":
    main()
