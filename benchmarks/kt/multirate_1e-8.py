"""Figure 12.4(b) at the chapter's window rate: the events of the multi-rate windows of
``inputs/multirate/fig12_4b_1e-8_f100.toml`` (N = 1000, mu = 0.1, k_t/k_n = 0.001 ... 0.8,
target 1e-8 from 1e-6 fast passes), for the claims table (C7) and the figure.

For each finished point (``runs/multirate/fig12_4b_1e-8_f100/points/*``):

* its events at the target rate: the counted events of the segments' target parts
  (``segment_events.csv``, the study's own detector: ``return_hold = 5``) whose onset the
  splice takes from that segment, at the target rate (an event in two overlapping segments
  counts once);
* the fast pass's events found again nowhere (``events.csv``, ``found`` false): the window
  has no target-rate sample of them, so they have no undershoot verdict and are counted
  apart (``not_found``);
* its cost: the fast pass's and every segment's CPU s, from their ``state.json``.

Writes ``events_1e-8.csv`` (one row per event, the columns of ``events.csv`` plus
``fast_factor``), ``runs_1e-8.csv`` (one row per point), ``multirate_1e-8.md`` beside this
file, the spliced series under ``series_1e-8/`` (p, ek_ep, at_target, time; every 2nd sample at
the target rate and every 10th elsewhere: the figure is redrawn
from them on a machine without the run folders), and ``docs/fig12_4b_1e-8.png``.

    .venv/bin/python benchmarks/kt/multirate_1e-8.py
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.figures import spliced as fs
from lmpflow.io.folder import RunFolder
from lmpflow.studies import multirate as mr
from lmpflow.studies import multirate_points as mp

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SPEC = "fig12_4b_1e-8_f100"
SERIES = HERE / "series_1e-8"
FIGURE = ROOT / "docs" / "fig12_4b_1e-8.png"
EVENT_COLUMNS = ["mu", "kt_over_kn", "rate", "n", "fast_factor", "event", "p_onset", "p_peak",
                 "peak_ratio", "decay_rate_t", "undershoot", "undershoot_depth",
                 "undershoot_duration", "run"]


def cpu_seconds(folder: Path, rec: dict) -> float:
    """The fast pass's and every segment's CPU s."""
    total = float((RunFolder(folder / mr.FAST).read_state() or {}).get("cpu_seconds") or 0)
    return total + sum(float(s.get("cpu_seconds") or 0) for s in rec["segments"])


def target_events(res: mr.Result) -> pd.DataFrame:
    """The segments' counted events whose onset the splice takes from their segment at the
    target rate."""
    ev = res.segment_events
    if ev.empty:
        return ev
    sp = res.spliced
    sv = sp["strain_v"].to_numpy()
    j = np.clip(np.searchsorted(sv, ev["strain_onset"].to_numpy()), 0, len(sp) - 1)
    own = ((sp["segment"].to_numpy()[j] == ev["segment"].to_numpy())
           & (sp["provenance"].to_numpy()[j] == "target"))
    return ev[own].sort_values("p_onset").reset_index(drop=True)


def gather(spec: mr.MultirateSpec, out: Path) -> tuple[pd.DataFrame, pd.DataFrame, list]:
    events, runs, series = [], [], []
    for pt, res in mp.finished(spec, out):
        scene = mr.base_scene(pt.spec)
        m, kt = scene.material.mu, scene.material.kt_over_kn
        ev = target_events(res)
        for k, (_, e) in enumerate(ev.iterrows()):
            events.append({"mu": m, "kt_over_kn": kt, "rate": spec.target_rate,
                           "n": scene.particles.n, "fast_factor": spec.fast_factor, "event": k,
                           **{c: e[c] for c in EVENT_COLUMNS[6:-1]}, "run": pt.label})
        not_found = int((~res.events["found"].astype(bool)).sum()) if len(res.events) else 0
        runs.append({"mu": m, "kt_over_kn": kt, "rate": spec.target_rate,
                     "n": scene.particles.n, "fast_factor": spec.fast_factor,
                     "events": len(ev), "undershoots": int(ev["undershoot"].astype(bool).sum())
                     if len(ev) else 0, "not_found": not_found,
                     "fast_events": len(res.events),
                     "at_target_share": float((res.spliced["provenance"] == "target").mean()),
                     "steps": res.record["cost"]["multirate_steps"],
                     "full_window_steps": res.record["cost"]["full_window_steps"],
                     "cpu_s": cpu_seconds(pt.folder(out), res.record),
                     "flags": "; ".join(f["kind"] for f in res.record["flags"]),
                     "run": pt.label})
        series.append((kt, fs.series_spliced(res.spliced, m, spec.target_rate, spec.fast_rate),
                       bool(res.record["flags"])))
    return (pd.DataFrame(events, columns=EVENT_COLUMNS), pd.DataFrame(runs), series)


def save_series(series: list, folder: Path = SERIES) -> None:
    folder.mkdir(exist_ok=True)
    rows = []
    for kt, s, flagged in series:
        name = f"kt_over_kn{kt:g}.csv"
        i = np.arange(len(s.p))  # every 2nd sample at the target rate, every 10th elsewhere
        keep = (s.at_target & (i % 2 == 0)) | (i % 10 == 0)
        pd.DataFrame({"p": s.p[keep], "ek_ep": s.ek_ep[keep], "at_target": s.at_target[keep],
                      "time": None if s.time is None else s.time[keep]}).to_csv(
            folder / name, index=False, float_format="%.8g")
        rows.append({"kt_over_kn": kt, "mu": s.mu, "rate": s.rate, "fast_rate": s.fast_rate,
                     "flagged": flagged, "file": name})
    pd.DataFrame(rows).to_csv(folder / "index.csv", index=False)


def load_series(folder: Path = SERIES) -> list:
    idx = pd.read_csv(folder / "index.csv")
    out = []
    for _, r in idx.iterrows():
        d = pd.read_csv(folder / r["file"])
        out.append((float(r["kt_over_kn"]), fs.RateSeries(
            float(r["mu"]), float(r["rate"]), d["p"].to_numpy(), d["ek_ep"].to_numpy(),
            d["at_target"].to_numpy(dtype=bool), "multirate", float(r["fast_rate"]),
            d["time"].to_numpy() if "time" in d else None),
            bool(r["flagged"])))
    return out


def markdown(runs: pd.DataFrame, events: pd.DataFrame, spec: mr.MultirateSpec,
             missing: list[str]) -> str:
    lines = ["## Figure 12.4(b) at the chapter's window rate (1e-8, multi-rate)", "",
             f"Regenerate: `.venv/bin/python {Path(__file__).relative_to(ROOT)}` after "
             f"`lmpflow multirate {SPEC} --out runs/multirate/{SPEC}` (one point: "
             "`--point LABEL`; `--list-points`).", "",
             f"N = {int(runs['n'].iloc[0]) if len(runs) else '-'}, mu = 0.1, one packing "
             f"per k_t/k_n (each prepared with its k_t, as the chapter does), the window at "
             f"{spec.target_rate:g} from a fast pass {spec.fast_factor:g}x faster with "
             f"{spec.checkpoints.count} checkpoints. Events at the target rate: the "
             "segments' counted events (detector `return_hold = 5`); `not found`: fast-pass "
             "events no segment saw again (no undershoot verdict). CPU s: the fast pass and "
             "every segment, from their state.json.", "",
             "![Figure 12.4(b) at 1e-8](docs/fig12_4b_1e-8.png) (path from the repository "
             "root)", "",
             "| k_t/k_n | events at 1e-8 | with an undershoot | fast events (not found) | "
             "% of samples at 1e-8 | steps (full window) | CPU s | flags |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in runs.sort_values("kt_over_kn").iterrows():
        lines.append(f"| {r['kt_over_kn']:g} | {int(r['events'])} | {int(r['undershoots'])} |"
                     f" {int(r['fast_events'])} ({int(r['not_found'])}) | "
                     f"{100 * r['at_target_share']:.0f} | {r['steps']:.3g} "
                     f"({r['full_window_steps']:.3g}) | {r['cpu_s']:.0f} | "
                     f"{r['flags'] or '-'} |")
    if len(events):
        lines += ["", "Events:", ""]
        for _, e in events.iterrows():
            u = (f"undershoot depth {e['undershoot_depth']:.2f}, "
                 f"{e['undershoot_duration']:.0f} time units" if bool(e["undershoot"])
                 else "no undershoot")
            lines.append(f"- k_t/k_n = {e['kt_over_kn']:g}: p = {e['p_onset']:.5f}, peak "
                         f"{e['peak_ratio']:.3g} x baseline, decay {e['decay_rate_t']:.3g} "
                         f"per time unit, {u}")
    if missing:
        lines += ["", "Not finished (the command above runs or resumes them): "
                  + ", ".join(missing) + "."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "multirate" / SPEC)
    a = ap.parse_args()
    spec = mr.load_spec(SPEC)
    events, runs, series = gather(spec, a.out)
    if not len(runs):
        print(f"no finished point under {a.out}: the committed files stay")
        if (SERIES / "index.csv").exists():
            series = load_series()
            fs.figure_parameter(series, "kt_over_kn", FIGURE)
        return
    events.to_csv(HERE / "events_1e-8.csv", index=False)
    runs.to_csv(HERE / "runs_1e-8.csv", index=False)
    save_series(series)
    done = set(runs["run"])
    missing = [p.label for p in mp.points(spec) if p.label not in done]
    fs.figure_parameter(series, "kt_over_kn", FIGURE, missing=missing)
    (HERE / "multirate_1e-8.md").write_text(markdown(runs, events, spec, missing))
    print((HERE / "multirate_1e-8.md").read_text())
    print(json.dumps({"points": len(runs), "events": len(events)}))


if __name__ == "__main__":
    main()
