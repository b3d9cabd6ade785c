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
        if not any(x.mu == mu and math.isclose(x.rate, 1e-6) for x in out):
            o7 = va.target_options(1e-7)  # the 1e-7 studies' fast pass: a full 1e-6 window
            c7 = va.Case(work, 1000, mu, seed, 1e-7, o7["lead_time"], va.case_extra(1e-7))
            if va.finished(c7.study_dir(10) / mr.FAST):
                w = mr.fast_window(mr.resolve(c7.spec(10)), c7.study_dir(10) / mr.FAST)
                out.append(fs.series_full(w, mu, 1e-6))
                notes.append(f"mu = {mu:g}, 1e-6: full window ({len(w)} samples; the fast "
                             "pass of the 1e-7 multi-rate window)")
        for target in SLOW:
            got = slow_window(work, mu, seed, target)
            if got is not None:
                out.append(got[0])
                notes.append(f"mu = {mu:g}, {target:g}: {got[1]}")
    return out, notes


SLOW = (1e-7, 1e-8)
"""The targets below 1e-6 whose windows are drawn where run."""


def slow_window(work: Path, mu: float, seed: int, target: float
                ) -> tuple[fs.RateSeries, str] | None:
    """The window at ``target`` (below 1e-6): the multi-rate one of the lowest fast factor
    that has run (validate.py's :data:`~validate.TARGETS` keys), else the full reference where
    finished; with a line on where it came from and what it cost. None where neither."""
    o = va.target_options(target)
    c = va.Case(work, 1000, mu, seed, target, o["lead_time"], va.case_extra(target))
    for f in sorted(o["factors"]):
        if not va.Job("study", c, f).done():
            continue
        out = c.study_dir(f)
        s = pd.read_csv(out / "spliced.csv")
        rec = json.loads((out / mr.RECORD).read_text())
        fast = float(f"{f * target:.12g}")
        share = float((s["provenance"] == "target").mean())
        cost = rec["cost"]
        flagged = "flagged: " + "; ".join(x["kind"] for x in rec["flags"]) if rec[
            "flagged"] else "not flagged"
        return fs.series_spliced(s, mu, target, fast), (
            f"multi-rate window from the {fast:g} fast pass ({f}x; {len(s)} samples, "
            f"{100 * share:.0f} % at {target:g}; {cost['multirate_steps']:.3g} steps against "
            f"{cost['full_window_steps']:.3g} for the full window; {flagged}; "
            + ("the full window at this rate is compared with it in front.md)"
               if va.started_reference(c) is not None else
               "no full window at this rate to validate it)"))
    if va.finished(c.reference):
        w = c.reference_window()
        return fs.series_full(w, mu, target), f"full window ({len(w)} samples)"
    return None


SERIES = HERE / "series"
"""The drawn windows as CSV (p, ek_ep, at_target; ``index.csv`` names each one's mu, rate,
method, fast rate and where it came from): the figure is redrawn from them where the run
folders are not on this machine."""


def save_series(series: list[fs.RateSeries], notes: list[str], folder: Path = SERIES) -> None:
    """Write each series (thinned to at most 4000 samples, the target ones kept in order)
    and ``index.csv``; series of other (mu, rate) already there stay."""
    folder.mkdir(parents=True, exist_ok=True)
    index = load_index(folder)
    for s, note in zip(series, notes):
        name = f"mu{s.mu:g}_rate{s.rate:g}.csv"
        step = max(1, math.ceil(len(s.p) / 4000))
        pd.DataFrame({"p": s.p[::step], "ek_ep": s.ek_ep[::step],
                      "at_target": s.at_target[::step]}).to_csv(folder / name, index=False)
        index = index[index["file"] != name]
        index = pd.concat([index, pd.DataFrame([{
            "mu": s.mu, "rate": s.rate, "method": s.method, "fast_rate": s.fast_rate,
            "file": name, "note": note.split(": ", 1)[-1]}])], ignore_index=True)
    index.sort_values(["mu", "rate"]).to_csv(folder / "index.csv", index=False)


def load_index(folder: Path = SERIES) -> pd.DataFrame:
    path = folder / "index.csv"
    return pd.read_csv(path) if path.exists() else pd.DataFrame(
        columns=["mu", "rate", "method", "fast_rate", "file", "note"])


def committed(have: list[fs.RateSeries], folder: Path = SERIES
              ) -> tuple[list[fs.RateSeries], list[str]]:
    """The saved series of the (mu, rate) not in ``have``, with their notes."""
    out, notes = [], []
    for r in load_index(folder).itertuples():
        if any(math.isclose(x.mu, r.mu) and math.isclose(x.rate, r.rate) for x in have):
            continue
        d = pd.read_csv(folder / r.file)
        out.append(fs.RateSeries(float(r.mu), float(r.rate), d["p"].to_numpy(float),
                                 d["ek_ep"].to_numpy(float), d["at_target"].to_numpy(bool),
                                 str(r.method), float(r.fast_rate)))
        notes.append(f"mu = {r.mu:g}, {r.rate:g}: {r.note} (saved series, "
                     f"`benchmarks/multirate/series/{r.file}`)")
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
        o7 = va.target_options(1e-7)  # else the 1e-7 studies' fast passes (full 1e-6 windows)
        c7 = va.Case(work, 1000, mu, seed, 1e-7, o7["lead_time"], va.case_extra(1e-7))
        st = RunFolder(c7.study_dir(10) / mr.FAST).read_state() or {}
        if not cps and st.get("status") == "finished":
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
    save_series(series, notes)  # what was run here, for a machine without the runs
    more, more_notes = committed(series)
    series, notes = series + more, notes + more_notes
    if not series:
        sys.exit("fig12_3_chapter_rates: no finished window under " + str(WORK)
                 + " and no saved series in " + str(SERIES))
    missing = costs()
    for rate in SLOW:
        have = sorted(s.mu for s in series if math.isclose(s.rate, rate))
        lack = [mu for mu in va.MUS if mu not in have]
        if not lack:
            missing.pop(rate, None)
        elif have:
            missing[rate] = (f"mu = {', '.join(f'{m:g}' for m in lack)} not run; "
                             + missing.get(rate, "validate.py --target " + f"{rate:g}"))
        elif rate not in missing:
            missing[rate] = f"not run yet (validate.py --target {rate:g})"
    png = DOCS / "fig12_3_chapter_rates.png"
    fs.figure(series, png, {r: w.split(";")[0] for r, w in missing.items()})
    lines = ["## Figure 12.3 at the chapter's rates (as far as reached)", "",
             "`docs/fig12_3_chapter_rates.png`.", "",
             f"Regenerate: `{COMMAND}` (from the run folders of "
             "`benchmarks/multirate/validate.py` where they are on the machine, else from "
             "the series they left in `benchmarks/multirate/series/`)", "",
             "![Figure 12.3 at the chapter's rates](docs/fig12_3_chapter_rates.png) (path from the "
             "repository root, where BENCHMARKS.md is)", "",
             "N = 1000, seed 1; E_k/E_p against p in the window, one panel per mu, the "
             "caption's colours (1e-6 red, 1e-7 grey, 1e-8 blue; 1e-5, not a chapter "
             "rate, brown). A "
             "multi-rate window is solid where simulated at its rate and faded over a grey "
             "span where not (its fast pass at 10x or 100x the rate, or a segment's "
             "rate-drop transient). The windows below 1e-6 are multi-rate windows whose "
             "method was validated against full windows at target 1e-6 (`front.md`); at "
             "1e-7 only against the full window of mu = 0.1, which has an event the "
             "multi-rate window missed (too small to stand out at the fast rate: "
             "`front_notes_1e-07.md`); at 1e-8 against none (`front_notes_1e-08.md`).", "",
             "Drawn:", ""]
    lines += [f"- {n}" for n in notes]
    lines += ["", "Not reached (cost at N = 1000, CPU s per step of the 1e-6 references on "
              "this shared machine; the events per window are 0-6 at 1e-6):", ""]
    lines += [f"- {r:g}: {w}" for r, w in sorted(missing.items(), reverse=True)]
    (HERE / "fig12_3_chapter_rates.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
