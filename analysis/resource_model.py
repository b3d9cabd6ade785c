"""Measure what lmpflow.model.estimate assumes: resident memory, restart and snapshot bytes per
atom, and atom-steps per second, from serial runs compressed to phi = 0.66.

    .venv/bin/python analysis/resource_model.py            # ~3 min; writes benchmarks/resources/
    .venv/bin/python analysis/resource_model.py --from-csv # the table again from its CSV

Each size runs in its own process (``os.wait4`` gives that process's peak resident memory);
the memory model is the least-squares line through (N, peak RSS).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.io import store
from lmpflow.model import estimate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "resources"


def scene(n: int) -> dict:
    return {"name": f"res{n}", "particles": {"n": n, "seed": 1},
            "output": {"sample_every": 1000, "contacts_every": 5000, "checkpoint_every": 0},
            "stages": [{"type": "generate", "phi": 0.3},
                       {"type": "compress", "name": "c", "strain_rate": 1e-2,
                        "until_phi": 0.66},
                       {"type": "checkpoint", "name": "dense"}]}


def measure(n: int, folder: Path) -> dict:
    cfg, out = folder / f"s{n}.json", folder / f"r{n}"
    cfg.write_text(json.dumps(scene(n)))
    proc = subprocess.Popen([sys.executable, "-m", "lmpflow", "run", str(cfg), "--out",
                             str(out), "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    if status != 0:
        raise RuntimeError(f"N = {n}: the run failed ({proc.stderr.read().decode()[-500:]})")
    state = json.loads((out / "state.json").read_text())
    snaps = store.read_snapshots(out, ("id1",))
    contacts = sum(len(s["id1"]) for s in snaps)
    return {"n": n, "peak_rss_bytes": usage.ru_maxrss * 1024,
            "restart_bytes_per_atom": (out / "checkpoints" / "dense.restart").stat().st_size / n,
            "snapshots": len(snaps), "contacts_per_atom_last": len(snaps[-1]["id1"]) / n,
            "h5_bytes": (out / "observables.h5").stat().st_size,
            "snapshot_bytes_per_atom": None if not contacts else
            (out / "observables.h5").stat().st_size / (len(snaps) * n),
            "atom_steps_per_second": state["steps_run"] * n / state["wall_seconds"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000, 27000])
    ap.add_argument("--from-csv", action="store_true",
                    help="rewrite resources.md from the committed resources.csv (no runs)")
    args = ap.parse_args()
    if args.from_csv:
        rows = pd.read_csv(OUT / "resources.csv")
    else:
        with tempfile.TemporaryDirectory() as tmp:
            rows = pd.DataFrame([measure(n, Path(tmp)) for n in args.sizes])
        OUT.mkdir(parents=True, exist_ok=True)
        rows.to_csv(OUT / "resources.csv", index=False)
    slope, base = np.polyfit(rows["n"], rows["peak_rss_bytes"], 1)
    lines = ["## Resources per atom (what `lmpflow info` and `lmpflow run` estimate from)", "",
             "`.venv/bin/python analysis/resource_model.py`: serial runs compressed at 1e-2 "
             "from phi = 0.3 to 0.66, one process each (peak RSS from `wait4`).", "",
             "| N | peak RSS (MB) | restart B/atom | h5 B/atom/snapshot (upper bound: all of "
             "the file) | contacts/atom | atom-steps/s |", "|---|---|---|---|---|---|"]
    for r in rows.itertuples():
        lines.append(f"| {r.n} | {r.peak_rss_bytes / 1e6:.0f} | {r.restart_bytes_per_atom:.0f}"
                     f" | {r.snapshot_bytes_per_atom:.0f} | {r.contacts_per_atom_last:.2f} | "
                     f"{r.atom_steps_per_second:.3g} |")
    lines += ["", f"Least-squares memory line: {base / 1e6:.0f} MB + {slope:.0f} B x N "
              f"(the estimate uses {estimate.MEMORY_BASE / 1e6:.0f} MB + "
              f"{estimate.MEMORY_PER_ATOM:.0f} B x N); restart {estimate.RESTART_PER_ATOM:.0f} "
              f"B/atom, snapshot {estimate.SNAPSHOT_PER_ATOM:.0f} B/atom, "
              f"{estimate.ATOM_STEPS_PER_SECOND:.2g} atom-steps/s.", ""]
    (OUT / "resources.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
