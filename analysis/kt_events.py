"""The events of the k_t study (Figure 12.4; claim C7, "undershoots need a large k_t/k_n") into
``benchmarks/kt/``.

The shipped sweep ``inputs/sweeps/kt.toml`` (N = 500, mu = 1e-4, 0.1, 1 and k_t/k_n = 0.001,
0.01, 0.1, 0.5, 0.8, every k_t with its own prepared packing, window at the default rate
1e-5) is read, not run: every finished branch is analysed with the report's detector
(:func:`lmpflow.post.analysis.analyse_run`, default :class:`lmpflow.post.transitions.Detector`:
an event is a jump of E_k/E_p by a factor 10 (or 6 sigma) over the running-median baseline;
its undershoot is a dip of the smoothed ratio below 1/1.5 of the baseline (or 3 sigma) before
the next event), and each counted event (not the start transient) gives one row of
``events.csv``: mu, k_t/k_n, whether it has an undershoot, its depth 1 - r_min and duration.
``runs.csv`` has one row per finished run (zero-event runs included) with its events,
undershoots and CPU seconds (branch plus its own prepare, from their state files).
``kt.md`` is the Markdown section (undershoots per mu and k_t/k_n).

Run: ``.venv/bin/python analysis/kt_events.py`` (seconds; reads ``runs/kt`` and its stages in
``runs/store``). The runs themselves: ``nice -n 10 .venv/bin/lmpflow sweep
inputs/sweeps/kt.toml --out runs/kt --workers 1`` (about 42 CPU minutes by its own estimate,
resumable); unfinished branches are left out and named in ``kt.md``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.post.analysis import analyse_run
from lmpflow.post.transitions import counted
from lmpflow.studies import sweep

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "kt"
SPEC = ROOT / "inputs" / "sweeps" / "kt.toml"
COMMAND = ".venv/bin/python analysis/kt_events.py"


def cpu_seconds(folder: Path) -> float:
    """CPU seconds a finished run recorded in its state file (nan if none)."""
    try:
        return float(json.loads((folder / "state.json").read_text())["cpu_seconds"])
    except (OSError, KeyError, TypeError, ValueError):
        return float("nan")


def collect(out: Path, store: Path | None = None) -> tuple[pd.DataFrame, pd.DataFrame,
                                                           list[str]]:
    """(events, runs, unfinished): one row per counted event and per finished branch of the
    k_t sweep laid out at ``out``; the parameters of branches not finished."""
    sw = sweep.expand(sweep.load_spec(SPEC), out, store)
    events: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    unfinished = []
    for jid in sw.leaves:
        job = sw.jobs[jid]
        if job.status != "cached":
            unfinished.append(", ".join(f"{k.split('.')[-1]} = {v:g}"
                                        for k, v in job.params.items()))
            continue
        a = analyse_run(job.folder)
        m = a.scene.material
        mu, kt = float(m.mu), float(m.kt_over_kn)
        rate, n = float(a.params["strain_rate"]), int(a.params["n"])
        ev = counted(a.events)
        base = a.transitions.baseline
        prep = sw.jobs[job.parent].folder if job.parent else None
        cpu = cpu_seconds(job.folder) + (cpu_seconds(prep) if prep is not None else 0.0)
        runs.append({"mu": mu, "kt_over_kn": kt, "rate": rate, "n": n, "events": len(ev),
                     "undershoots": int(ev["undershoot"].astype(bool).sum()) if len(ev) else 0,
                     "baseline_median": float(np.nanmedian(base)) if len(base) else np.nan,
                     "cpu_s": cpu, "run": job.folder.name})
        for k, e in enumerate(ev.itertuples()):
            events.append({"mu": mu, "kt_over_kn": kt, "rate": rate, "n": n, "event": k,
                           "p_onset": float(e.p_onset), "p_peak": float(e.p_peak),
                           "peak_ratio": float(e.peak_ratio),
                           "decay_rate_t": float(e.decay_rate_t),
                           "undershoot": bool(e.undershoot),
                           "undershoot_depth": float(e.undershoot_depth),
                           "undershoot_duration": float(e.undershoot_duration),
                           "run": job.folder.name})
    ev_cols = ["mu", "kt_over_kn", "rate", "n", "event", "p_onset", "p_peak", "peak_ratio",
               "decay_rate_t", "undershoot", "undershoot_depth", "undershoot_duration", "run"]
    run_cols = ["mu", "kt_over_kn", "rate", "n", "events", "undershoots", "baseline_median",
                "cpu_s", "run"]
    return (pd.DataFrame(events, columns=ev_cols).sort_values(["mu", "kt_over_kn", "event"]),
            pd.DataFrame(runs, columns=run_cols).sort_values(["mu", "kt_over_kn"]), unfinished)


def markdown(events: pd.DataFrame, runs: pd.DataFrame, unfinished: list[str]) -> str:
    """The section: per (mu, k_t/k_n) the events, those with an undershoot and their depth."""
    lines = ["## Undershoots against k_t/k_n (Figure 12.4, claim C7)", "",
             f"Produced by `{COMMAND}` from the runs of `inputs/sweeps/kt.toml` (N = 500, "
             "window at the default rate, one packing prepared per k_t/k_n; CSVs in "
             "`benchmarks/kt/`). Events and undershoots from the report's detector "
             "(`lmpflow.post.transitions.detect`, defaults); depth = 1 - (lowest smoothed "
             "E_k/E_p over the baseline), median over the undershoots of that run. "
             "One run (one packing) per row: the counts, not a spread over seeds.", "",
             "| mu | k_t/k_n | events | with undershoot | depth (median) | baseline median | "
             "CPU s |", "|---|---|---|---|---|---|---|"]
    for r in runs.itertuples():
        d = events[(events["run"] == r.run) & events["undershoot"].astype(bool)]
        depth = f"{float(np.median(d['undershoot_depth'])):.2f}" if len(d) else "–"
        lines.append(f"| {r.mu:g} | {r.kt_over_kn:g} | {r.events} | {r.undershoots} | "
                     f"{depth} | {r.baseline_median:.3g} | {r.cpu_s:.0f} |")
    lines.append("")
    if unfinished:
        lines += ["Not finished (left out): " + "; ".join(unfinished) + ".", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "kt",
                    help="the sweep folder (default runs/kt)")
    ap.add_argument("--store", type=Path, default=None,
                    help="its stage store (default: store/ beside --out)")
    args = ap.parse_args()
    events, runs, unfinished = collect(args.out, args.store)
    OUT.mkdir(parents=True, exist_ok=True)
    events.to_csv(OUT / "events.csv", index=False)
    runs.to_csv(OUT / "runs.csv", index=False)
    (OUT / "kt.md").write_text(markdown(events, runs, unfinished))
    print(f"{len(runs)} runs, {len(events)} events, {len(unfinished)} unfinished -> {OUT}")


if __name__ == "__main__":
    main()
