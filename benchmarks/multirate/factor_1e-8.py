"""At 1e-8 no full window was run (~14 CPU h each at N = 1000): the multi-rate window from a
fast pass 100x faster (1e-6) against the one from a pass 10x faster (1e-7, the factor the
fronts at 1e-6 and 1e-7 validated), on the same packings.

Reads the committed ``front_windows.csv`` and ``front_events.csv`` (target 1e-8, written by
``validate.py --report``). Each event of the 10x window is looked for in the 100x window
(onsets within ``validate.MATCH_P`` in p, nearest first, one to one), and compared: onset
p, peak over the baseline (each over its own window's baseline), decay rate in time,
undershoot, its depth and duration; then the baselines and the costs. Writes
``factor_1e-8.md`` beside this file.

    .venv/bin/python benchmarks/multirate/factor_1e-8.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import validate as va  # noqa: E402

TARGET = 1e-8


def pairs(ref: pd.DataFrame, other: pd.DataFrame) -> list[tuple[pd.Series, pd.Series | None]]:
    """Each ``ref`` event with its match in ``other`` (None: not found)."""
    got = va.match_onsets(ref, other)
    return [(a, other.loc[got[i]] if i in got else None) for i, a in ref.iterrows()]


def truthy(x: object) -> bool:
    return str(x).strip().lower() in ("true", "1", "1.0")


def main() -> None:
    wins = pd.read_csv(HERE / "front_windows.csv")
    evs = pd.read_csv(HERE / "front_events.csv")
    wins = wins[np.isclose(wins["target"], TARGET) & (wins["method"] == "multirate")]
    evs = evs[np.isclose(evs["target"], TARGET) & (evs["method"] == "multirate")]
    lines = ["## At 1e-8: the 100x fast pass against the 10x one", "",
             f"Regenerate: `.venv/bin/python {Path(__file__).relative_to(ROOT)}` (from the "
             "committed front CSVs).", "", (__doc__ or "").split("\n\n")[0].replace("\n", " "),
             "", "| mu | seed | event (10x) | p onset 10x | dp (100x - 10x) | peak 10x | peak "
             "100x / 10x | decay 10x | decay 100x / 10x | undershoot 10x, 100x (depth) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    summary = []
    for (mu, seed), w in wins.groupby(["mu", "seed"]):
        if set(w["fast_factor"]) != {10, 100}:
            continue
        e10 = evs[(evs["mu"] == mu) & (evs["seed"] == seed) & (evs["fast_factor"] == 10)]
        e100 = evs[(evs["mu"] == mu) & (evs["seed"] == seed) & (evs["fast_factor"] == 100)]
        found = 0
        for a, b in pairs(e10.reset_index(drop=True), e100.reset_index(drop=True)):
            def us(e: pd.Series) -> str:
                return (f"yes ({e['undershoot_depth']:.2f}, {e['undershoot_duration']:.0f})"
                        if truthy(e["undershoot"]) else "no")
            if b is None:
                lines.append(f"| {mu:g} | {seed} | {int(a['event'])} | {a['p_onset']:.5f} | "
                             f"not found | {a['peak_over_baseline']:.3g} | - | "
                             f"{a['decay_rate']:.3g} | - | {us(a)}, - |")
                continue
            found += 1
            lines.append(
                f"| {mu:g} | {seed} | {int(a['event'])} | {a['p_onset']:.5f} | "
                f"{b['p_onset'] - a['p_onset']:+.1e} | {a['peak_over_baseline']:.3g} | "
                f"{b['peak_over_baseline'] / a['peak_over_baseline']:.2f} | "
                f"{a['decay_rate']:.3g} | {b['decay_rate'] / a['decay_rate']:.2f} | "
                f"{us(a)}, {us(b)} |")
        w10 = w[w["fast_factor"] == 10].iloc[0]
        w100 = w[w["fast_factor"] == 100].iloc[0]
        summary.append({"mu": mu, "seed": seed, "events_10x": len(e10),
                        "found_100x": found, "extra_100x": len(e100) - found,
                        "baseline_ratio": w100["baseline_median"] / w10["baseline_median"],
                        "cpu_10x": w10["cpu_s"], "cpu_100x": w100["cpu_s"],
                        "flags_10x": w10["flags"], "flags_100x": w100["flags"]})
    if not summary:
        lines += ["", "No packing has both windows yet."]
    else:
        s = pd.DataFrame(summary)
        lines += ["", "| mu | seed | events (10x) | found at 100x | extra at 100x | baseline "
                  "100x / 10x | CPU s 10x (its pass a full 1e-7 window) | CPU s 100x | "
                  "flags 10x; 100x |", "|---|---|---|---|---|---|---|---|---|"]
        for _, r in s.iterrows():
            fl = "; ".join(str(x) if isinstance(x, str) else "-"
                           for x in (r["flags_10x"], r["flags_100x"]))
            lines.append(f"| {r['mu']:g} | {int(r['seed'])} | {int(r['events_10x'])} | "
                         f"{int(r['found_100x'])} | {int(r['extra_100x'])} | "
                         f"{r['baseline_ratio']:.3g} | {r['cpu_10x']:.0f} | "
                         f"{r['cpu_100x']:.0f} | {fl} |")
        tot, hit = int(s["events_10x"].sum()), int(s["found_100x"].sum())
        lines += ["", f"Over {len(s)} packing(s): the 100x window finds {hit} of the 10x "
                  f"window's {tot} events, with {int(s['extra_100x'].sum())} extra; CPU "
                  f"{s['cpu_100x'].sum():.0f} s against {s['cpu_10x'].sum():.0f} s "
                  f"({s['cpu_10x'].sum() / max(s['cpu_100x'].sum(), 1):.1f}x). "
                  + ("At the 1e-6 front the 100x windows (passes at 1e-4) found 4 of 16 "
                     "events; here the passes are at 1e-6. "
                     + (f"Every event agrees in p, but {len(s)} packing(s) and {tot} events do "
                        "not validate the factor" if hit == tot else
                        f"{tot - hit} of {tot} events are missed")
                     + f": `lmpflow claims` keeps {va.FACTORS[0]}x as the validated factor.")]
    (HERE / "factor_1e-8.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
