"""The multi-rate window's lead from the validation front's measured onset shifts (issue 28).

A segment at the target rate restarts early enough to see an event the fast pass sees
late. For every event of a full window at the target rate that a full window at the fast
rate (10x or 100x: the multi-rate studies' fast passes) found again (``front_compare.csv``),
the fast pass's onset minus the reference's, in p, in strain (each window's own p(strain))
and in time at the fast rate (strain / fast rate). The lead is ``MARGIN`` x the largest late
shift in the unit where the shifts of both fast factors agree, and the table checks that the
lead covers every found event (reference onset at or after the fast onset minus the lead).

    .venv/bin/python benchmarks/multirate/lead.py     # writes lead.md and lead.csv here
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import validate as va  # noqa: E402

from lmpflow.studies import multirate as mr  # noqa: E402

MARGIN = 2.8
"""The lead over the largest late shift measured (rounded to lmpflow's LEAD_TIME_MEASURED)."""

COMMAND = ".venv/bin/python benchmarks/multirate/lead.py"


def strain_at(series: pd.DataFrame, p: float) -> float:
    """The strain where a window's p (made monotone) first reaches ``p``."""
    pm = np.maximum.accumulate(series["p"].to_numpy(dtype=float))
    return float(np.interp(p, pm, series["strain_v"].to_numpy(dtype=float)))


def shifts(cmp: pd.DataFrame, work: Path, n: int = 1000, target: float = 1e-6
           ) -> pd.DataFrame:
    """One row per reference event found by a full fast window: the shift of its onset (fast
    minus reference) in p, strain and time at the fast rate."""
    rows = []
    found = cmp[(cmp["method"] == "full") & cmp["found"].astype(bool)
                & (cmp["ref_event"] >= 0)]
    for _, r in found.iterrows():
        case = va.Case(work, n, float(r["mu"]), int(r["seed"]), target)
        f = int(r["factor"])
        study = mr.resolve(case.spec(f))
        fast = mr.fast_window(study, case.study_dir(f) / mr.FAST)
        ref = case.reference_window()
        p_fast = float(r["ref_p_onset"] + r["dp_signed"])
        d_strain = strain_at(fast, p_fast) - strain_at(ref, float(r["ref_p_onset"]))
        rows.append({"mu": r["mu"], "seed": int(r["seed"]), "factor": f,
                     "fast_rate": study.spec.fast_rate, "ref_event": int(r["ref_event"]),
                     "ref_p_onset": float(r["ref_p_onset"]), "dp": float(r["dp_signed"]),
                     "dstrain": d_strain, "dtime_fast": d_strain / study.spec.fast_rate})
    return pd.DataFrame(rows)


def coverage(sh: pd.DataFrame, lead_time: float) -> pd.DataFrame:
    """``sh`` with the slack of the lead in time: lead - late shift (>= 0: covered)."""
    out = sh.copy()
    out["slack_time"] = lead_time - out["dtime_fast"]
    out["covered"] = out["slack_time"] >= 0
    return out


def markdown(cov: pd.DataFrame, lead_time: float) -> str:
    late = cov[cov["dtime_fast"] > 0]
    lines = ["## Multi-rate window: the lead from the measured onset shifts", "",
             f"Regenerate: `{COMMAND}` (from `front_compare.csv` and the run folders of "
             "`validate.py`)", "",
             "Each event of a full window at 1e-6 (N = 1000, mu = 1e-4, 0.1, 1, seeds 1, 2) "
             "that a full window at 10x or 100x the rate (the multi-rate studies' fast passes) "
             "found again: its onset there minus the reference's, in p, strain and time at "
             "the fast rate. Positive: the fast pass sees it late, and a segment at the "
             "target rate must restart at least that much earlier.", "",
             "| factor | events found | late | max late dp | max late dstrain | "
             "late dtime: median, max | early dtime: min |", "|---|---|---|---|---|---|---|"]
    for f, g in cov.groupby("factor"):
        lt = g[g["dtime_fast"] > 0]
        ea = g[g["dtime_fast"] <= 0]
        lines.append(f"| {f}x | {len(g)} | {len(lt)} | {lt['dp'].max():.2g} | "
                     f"{lt['dstrain'].max():.2g} | {lt['dtime_fast'].median():.1f}, "
                     f"{lt['dtime_fast'].max():.1f} | "
                     + (f"{ea['dtime_fast'].min():.1f}" if len(ea) else "-") + " |")
    mx = float(late["dtime_fast"].max())
    lines += ["", f"The late shift is about the same in time at both factors and 10x apart in "
              "p and strain (as far as the 2 events found at 100x show): the fast pass lags "
              "by a time, not by a strain (why is not measured here). Events the fast pass "
              "does not see at all (hidden in another's decay) are not the lead's business: "
              "`after_event.cover_fast` runs the target rate through the fast decay. "
              f"Lead: `lead_time = {lead_time:g}` time units at the fast rate, "
              f"{lead_time / mx:.1f}x the largest late shift ({mx:.1f}, of {len(late)} late "
              f"events); the largest early shift needs no lead. At a 10x pass from 1e-6 "
              f"(target 1e-7) it is {lead_time * 1e-6:.2g} in strain, against the "
              "default lead_p = match_p = 5e-4 in p (1.6e-3 in strain).", "",
              f"Covered (reference onset after the fast onset minus the lead): "
              f"{int(cov['covered'].sum())} of {len(cov)}; the least slack "
              f"{cov['slack_time'].min():.1f} time units.", "",
              "| mu | seed | factor | event | p onset (ref) | dp | dstrain | dtime | slack |",
              "|---|---|---|---|---|---|---|---|---|"]
    for _, r in cov.sort_values(["factor", "mu", "seed", "ref_event"]).iterrows():
        lines.append(f"| {r['mu']:g} | {r['seed']} | {r['factor']}x | {r['ref_event']} | "
                     f"{r['ref_p_onset']:.5f} | {r['dp']:+.2e} | {r['dstrain']:+.2e} | "
                     f"{r['dtime_fast']:+.1f} | {r['slack_time']:.1f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    work = (va.ROOT / "runs" / "multirate_validate").resolve()
    cmp = pd.read_csv(HERE / "front_compare.csv")
    cmp = cmp[np.isclose(cmp["rate"] / cmp["factor"], 1e-6) | (cmp["method"] == "multirate")]
    sh = shifts(cmp, work)
    cov = coverage(sh, mr.LEAD_TIME_MEASURED)
    cov.to_csv(HERE / "lead.csv", index=False)
    (HERE / "lead.md").write_text(markdown(cov, mr.LEAD_TIME_MEASURED))
    print(f"wrote {HERE / 'lead.md'}: {int(cov['covered'].sum())}/{len(cov)} covered")


if __name__ == "__main__":
    main()
