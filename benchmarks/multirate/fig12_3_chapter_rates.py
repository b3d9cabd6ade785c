"""Figure 12.3 at the chapter's rates, as far as reached (issue 28, item 4):
``docs/fig12_3_chapter_rates.png`` and its caption ``fig12_3_chapter_rates.md`` (here).

N = 1000, seed 1, mu = 1e-4, 0.1, 1 (the validation front's packings,
``benchmarks/multirate/validate.py``, work folder ``runs/multirate_validate``): the full
windows at 1e-5 (not a chapter rate: the 1e-6 front's fast passes) and 1e-6 (its
references), the multi-rate window at 1e-7 from a 10x fast pass where it has run (its parts
not simulated at 1e-7 marked), else the full 1e-7 reference where finished. The rates the
chapter shows and no window reached are named with what they would cost
(:func:`costs`: steps from the window's strain and dt, CPU s per step measured on the 1e-6
references).

    .venv/bin/python benchmarks/multirate/fig12_3_chapter_rates.py
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import validate as va  # noqa: E402

from lmpflow.figures import spliced as fs  # noqa: E402
from lmpflow.io.folder import RunFolder  # noqa: E402
from lmpflow.studies import multirate as mr  # noqa: E402

COMMAND = ".venv/bin/python benchmarks/multirate/fig12_3_chapter_rates.py"
WORK = (va.ROOT / "runs" / "multirate_validate").resolve()
DOCS = va.ROOT / "docs"
SEED = 1


def gather(work: Path = WORK, seed: int = SEED) -> tuple[list[fs.RateSeries], list[str]]:
    """The series drawn and one line per (mu, rate) on where it came from."""
    out: list[fs.RateSeries] = []
    notes: list[str] = []
    for mu in va.MUS:
        c6 = va.Case(work, 1000, mu, seed, 1e-6)
        if va.finished(c6.study_dir(10) / mr.FAST):
            w = mr.fast_window(mr.resolve(c6.spec(10)), c6.study_dir(10) / mr.FAST)
            out.append(fs.series_full(w, mu, 1e-5))
            notes.append(f"mu = {mu:g}, 1e-5: full window ({len(w)} samples)")
        if va.finished(c6.reference):
            w = c6.reference_window()
            out.append(fs.series_full(w, mu, 1e-6))
            notes.append(f"mu = {mu:g}, 1e-6: full window ({len(w)} samples)")
        o7 = va.target_options(1e-7)
        c7 = va.Case(work, 1000, mu, seed, 1e-7, o7["lead_time"], o7["extra"])
        rec = c7.study_dir(10) / mr.RECORD
        if va.Job("study", c7, 10).done():
            s = pd.read_csv(c7.study_dir(10) / "spliced.csv")
            out.append(fs.series_spliced(s, mu, 1e-7, 1e-6))
            share = float((s["provenance"] == "target").mean())
            notes.append(f"mu = {mu:g}, 1e-7: multi-rate window from the 1e-6 fast pass "
                         f"({len(s)} samples, {100 * share:.0f} % at 1e-7; flagged: "
                         f"{json.loads(rec.read_text())['flagged']})")
        elif va.finished(c7.reference):
            w = c7.reference_window()
            out.append(fs.series_full(w, mu, 1e-7))
            notes.append(f"mu = {mu:g}, 1e-7: full window ({len(w)} samples)")
    return out, notes


def costs(work: Path = WORK, seed: int = SEED) -> dict[float, str]:
    """What the chapter's rates not reached would cost at N = 1000, per mu-window: a full
    window (steps = window strain / (rate dt)) and a multi-rate window from a 10x fast pass
    (the fast pass's steps plus, per event, the lead, forgetting span and ``after`` at the
    prior tau, and a probe and two baseline segments; the decay through the fast event,
    ``cover_fast``, adds to each event). CPU s per step: the 1e-6 references'."""
    cps = []
    for mu in va.MUS:
        c6 = va.Case(work, 1000, mu, seed, 1e-6)
        st = RunFolder(c6.reference).read_state() or {}
        if st.get("status") == "finished":
            cps.append(float(st["cpu_seconds"]) / float(st["steps_run"]))
    per_step = float(np.median(cps)) if cps else math.nan
    c6 = va.Case(work, 1000, 1.0, seed, 1e-6)
    strain = mr.resolve(c6.spec(10)).window_strain_estimate()
    out = {}
    for rate in (1e-8, 1e-9):
        spec = mr.parse({"base": str(c6.scene_file), "window": "window", "target_rate": rate,
                         "fast_factor": 10.0, "lead_time": mr.LEAD_TIME_MEASURED})
        study = mr.resolve(spec)
        tau = study.tau_prior()
        full = study.steps(strain, rate)
        fast = study.steps(strain, 10 * rate)
        per_event = study.steps(mr.LEAD_TIME_MEASURED * 10 * rate + study.forget(tau)
                                + study.after(tau), rate)
        base = 3 * study.steps(study.forget(tau) + spec.baseline.strain, rate)
        h = per_step / 3600
        out[rate] = (f"full window {full:.2g} steps = {full * h:.0f} CPU h; multi-rate from "
                     f"{10 * rate:g} {fast * h:.1f} h (its fast pass) + {base * h:.1f} h "
                     f"(probe, baselines) + {per_event * h:.1f} h per event")
    return out


def main() -> None:
    series, notes = gather()
    if not series:
        sys.exit("fig12_3_chapter_rates: no finished window under " + str(WORK))
    missing = costs()
    got = {s.rate for s in series}
    if not any(math.isclose(r, 1e-7) for r in got):
        missing = {1e-7: "not finished yet (validate.py --target 1e-7)", **missing}
    png = DOCS / "fig12_3_chapter_rates.png"
    fs.figure(series, png, {r: w.split(";")[0] for r, w in missing.items()})
    lines = ["## Figure 12.3 at the chapter's rates (as far as reached)", "",
             "`docs/fig12_3_chapter_rates.png`.", "",
             f"Regenerate: `{COMMAND}` (from the run folders of "
             "`benchmarks/multirate/validate.py`)", "",
             "![Figure 12.3 at the chapter's rates](docs/fig12_3_chapter_rates.png) (path from the "
             "repository root, where BENCHMARKS.md is)", "",
             "N = 1000, seed 1; E_k/E_p against p in the window, one panel per mu, the "
             "caption's colours (1e-6 red, 1e-7 grey; 1e-5, not a chapter rate, brown). A "
             "multi-rate window is solid where simulated at its rate and faded over a grey "
             "span where not (its fast pass at 10x the rate, or a segment's rate-drop "
             "transient).", "", "Drawn:", ""]
    lines += [f"- {n}" for n in notes]
    lines += ["", "Not reached (cost at N = 1000, CPU s per step of the 1e-6 references on "
              "this shared machine; the events per window are 0-6 at 1e-6):", ""]
    lines += [f"- {r:g}: {w}" for r, w in sorted(missing.items(), reverse=True)]
    (HERE / "fig12_3_chapter_rates.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
