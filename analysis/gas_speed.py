"""Time the initial gas (lmpflow.model.generate.gas): the sequential insertion and the batched
cell-list insertion, N = 1e4 ... 5e6, on the ``default`` scene's particles (width 3).

    .venv/bin/python analysis/gas_speed.py              # ~10 min; writes benchmarks/gas/
    .venv/bin/python analysis/gas_speed.py --from-csv   # the table again from its CSV

Wall seconds of ``generate.gas`` in this process (radii drawn once before). Each (N, phi,
path) runs ``--repeats`` times and the median is reported, or once where a run takes longer
than ``--cheap`` seconds. The sequential path runs only where its time predicted from the
size before it, t ~ N^2 (it grows as N^1.3-1.8, more under load), stays under
``--old-limit`` seconds (2 min). The machine may be shared: the 1-minute load average at each
row is recorded.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import pandas as pd

from lmpflow.model import config, generate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "gas"
COMMAND = ".venv/bin/python analysis/gas_speed.py"


def once(n: int, phi: float, batched: bool) -> float:
    s = config.load("default", [f"particles.n={n}", f"stages.generate.phi={phi}"])
    generate.radii(s.particles)  # drawn once per Particles; not the insertion's time
    t0 = time.perf_counter()
    generate.gas(s.particles, s.stages[0], sequential_max=0 if batched else 10**9)
    return time.perf_counter() - t0


def measure(n: int, phi: float, batched: bool, repeats: int, cheap: float) -> dict:
    times = [once(n, phi, batched)]
    while len(times) < repeats and times[0] < cheap:
        times.append(once(n, phi, batched))
    row = {"n": n, "phi": phi, "path": "batched" if batched else "sequential",
           "runs": len(times), "median_s": statistics.median(times), "min_s": min(times),
           "max_s": max(times), "load_1min": round(os.getloadavg()[0], 2)}
    print(row, flush=True)
    return row


def _n(n: float) -> str:
    return f"{n:.0e}".replace("e+0", "e")


def skipped(rows: pd.DataFrame) -> str:
    seq = set(zip(rows.n[rows.path == "sequential"], rows.phi[rows.path == "sequential"]))
    return ", ".join(f"N = {_n(n)} at phi = {phi}" for n, phi in
                     zip(rows.n[rows.path == "batched"], rows.phi[rows.path == "batched"])
                     if (n, phi) not in seq)


def table(rows: pd.DataFrame) -> str:
    lines = ["## Initial gas: generation time", "",
             f"Produced by `{COMMAND}` on {os.cpu_count()} cores (shared with other work: "
             "the load average is recorded per row), lmpflow's `default` particles (radii "
             "uniform in [0.5, 1.5]<r>), wall seconds of `generate.gas`, medians of `runs`. "
             f"`generate.gas` uses the sequential path for N <= {generate.SEQUENTIAL_MAX} "
             "and the batched one above; here each path is forced. The sequential path "
             "is run only where predicted under 2 min (t ~ N^2 from the size before); "
             f"not run: {skipped(rows) or 'none'}.", "",
             "| N | phi | path | runs | median s | min s | max s | load (1 min) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows.itertuples():
        lines.append(f"| {_n(r.n)} | {r.phi} | {r.path} | {r.runs} | {r.median_s:.2f} | "
                     f"{r.min_s:.2f} | {r.max_s:.2f} | {r.load_1min} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e4, 1e5, 1e6, 5e6])
    ap.add_argument("--phi", type=float, nargs="+", default=[0.1, 0.3])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cheap", type=float, default=60.0,
                    help="repeat only runs shorter than this (seconds)")
    ap.add_argument("--old-limit", type=float, default=120.0)
    ap.add_argument("--from-csv", action="store_true",
                    help="rewrite gas_speed.md from the committed gas_speed.csv (no runs)")
    args = ap.parse_args()
    if args.from_csv:
        rows = pd.read_csv(OUT / "gas_speed.csv")
    else:
        out = []
        for phi in args.phi:
            last: tuple[int, float] | None = None
            for n in sorted(int(s) for s in args.sizes):
                if last is None or last[1] * (n / last[0]) ** 2 < args.old_limit:
                    row = measure(n, phi, False, args.repeats, args.cheap)
                    out.append(row)
                    last = (n, row["median_s"])
                else:
                    last = (n, float("inf"))
                out.append(measure(n, phi, True, args.repeats, args.cheap))
        rows = pd.DataFrame(out)
        OUT.mkdir(parents=True, exist_ok=True)
        rows.to_csv(OUT / "gas_speed.csv", index=False)
    (OUT / "gas_speed.md").write_text(table(rows))


if __name__ == "__main__":
    main()
