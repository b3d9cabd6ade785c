"""First measured case of the multi-rate window (issue 28, item 1): cost and events against
the full window at the target rate.

One packing (the default scene at N, mu = 0.1) prepared once to p_z = 0.022; from it
* the full window at the target rate (p 0.022 -> 0.026), the reference;
* the multi-rate window from a fast pass ``fast_factor`` x faster, for each factor given.
Events: :func:`lmpflow.post.transitions.detect` on the reference, and on each segment's target
part (the multi-rate study's own check). Cost: CPU seconds and steps from each run's
``state.json`` (the shared preparation not counted). Writes ``first_case.json`` and
``first_case.md`` beside this file.

    .venv/bin/python benchmarks/multirate/first_case.py --work /tmp/mr/bench --n 1000 \\
        --target 1e-6 --factors 10,100
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.io import store
from lmpflow.io.folder import RunFolder
from lmpflow.model import config
from lmpflow.post import transitions as tr
from lmpflow.studies import multirate as mr

HERE = Path(__file__).resolve().parent


def prep_scene(n: int, mu: float, seed: int) -> config.Scene:
    raw = config.read_raw("default")
    raw["particles"].update(n=n, seed=seed)
    raw["material"]["mu"] = mu
    keep = ("generate", "gas", "relax", "load", "pz")
    raw["stages"] = [s for s in raw["stages"] if s.get("name", s.get("type")) in keep]
    raw["name"] = f"prep_n{n}_mu{mu}_s{seed}"
    return config.from_dict(raw)


def window_toml(prep: Path, n: int, mu: float, seed: int, rate: float) -> str:
    """A scene file: restart from the prepared p_z checkpoint, the window at ``rate``."""
    base = prep_scene(n, mu, seed).to_dict()
    lines = [f'name = "window_n{n}_mu{mu}_s{seed}"']
    for table in ("material", "particles", "integration", "output"):
        lines.append(f"[{table}]")
        for k, v in base[table].items():
            if v is None:
                continue
            lines.append(f"{k} = {json.dumps(v)}")
    lines += ["[[stages]]", 'type = "restart"', 'name = "from_pz"',
              f'path = "{(prep / "checkpoints" / "pz.restart").resolve()}"',
              "[[stages]]", 'type = "compress"', 'name = "window"', f"strain_rate = {rate!r}",
              "until_p = 0.026"]
    return "\n".join(lines) + "\n"


def state(folder: Path) -> dict:
    return RunFolder(folder).read_state() or {}


def run_or_reuse(scene: config.Scene, folder: Path) -> dict:
    return mr.ensure_run(scene, folder)


def events_of(series: pd.DataFrame, det: tr.Detector) -> pd.DataFrame:
    res = tr.detect(series["ek_ep"].to_numpy(), series["time"].to_numpy(),
                    series["p"].to_numpy(), det, series["step"].to_numpy())
    return tr.counted(res.events)


NOTES = """### Notes

- Measured at commit 3c33301 (cover_fast rows; `first_case.json`), df9b068 (cover_fast =
  false rows, the rule before cover_fast existed; `first_case_nocover.json`) and the
  reference (`first_case_reference.json`); figures `first_case_f10.png`,
  `first_case_f100.png` (`window.png` of each study: grey = not at the target rate).
- cover_fast (the default): the full window's second event (p 0.02552) is not an event of
  either fast pass: it lies in the first event's decay, which at the fast rate spans 10x
  (100x) the strain. With `after_event.cover_fast = false` it falls outside every segment
  and nothing flags it (the check can only test the events the fast pass sees): 2.3-2.6x
  cheaper than the full window, but one event of two missed. With it, the event segment runs
  through the fast decay and both events are found: 1.4-1.5x cheaper here. That segment's
  steps, fast_factor x the event's duration in time / dt, do not grow as the target rate
  falls, so the ratio improves at slower targets.
- Peak over baseline of the first event at the target rate: 1.4e7 (10x) and 2.0e7 (100x)
  in the segments against 7.4e6 in the full window: the detector's running-median baseline
  of a short target part differs from the full window's. Item 2 should measure heights
  against the baseline segments' level (`target_level` in multirate.json).
- Before `lead_p` (commit 1f8e7bd) the 100x study restarted its event segment from a
  checkpoint only the forgetting span before the fast pass's onset (p 0.02473); the event
  happens at p 0.02450 at 1e-6, before that checkpoint, and the study's own check flagged
  the window: `event 0 of the fast pass (p_onset = 0.02473) not found again at the target
  rate`, and two segments `unsettled`. `lead_p` (default `match_p` = 5e-4) restarts early
  enough for an onset up to 5e-4 earlier in p.
- Before the start-transient rule (commit 8f1472e) the tau probe restarted from a
  checkpoint at p 0.0222, still in the fast pass's own transient from the preparation's rate
  (1e-4): tau came out 34 against 12 from a checkpoint past it.
- Where the cost goes at slower targets: the fast window costs 1/fast_factor of the full
  one; in a segment, the forgetting span (10 tau), the event's duration and the run after
  it (20 tau) are times, so their strain falls with the target rate (to the floors
  `forget.min_strain` 1e-5 and `after_event.min_strain` 2e-4), but the lead (`lead_p` =
  5e-4 in p, ~1.3e-3 in strain here) does not: at 1e-8 an event segment would still be
  ~1.5e-3 of the window's 0.0109. The fast pass's late onset measured here is 2.7e-5 in p
  at 10x and 2.3e-4 at 100x: a lead set from that shift (item 2) rather than from
  match_p would cut the 10x segments several-fold.
"""


def markdown(res: dict, command: str) -> str:
    """first_case.md from first_case.json."""
    n, mu, rate = res["n"], res["mu"], res["target_rate"]
    ref = res.get("reference")
    out = [f"## Multi-rate window, first case: N = {n}, mu = {mu}, target rate {rate:g}", "",
           "The default scene's packing prepared once to p_z = 0.022 (not counted below), "
           "then the window p 0.022 -> 0.026 at the target rate in full (the reference), "
           "and as a multi-rate window (`lmpflow multirate`) from a fast pass "
           "10x and 100x faster. CPU seconds from each run's state.json on a 2-core machine "
           "shared with other work (wall times are not comparable); steps are exact.", "",
           f"Regenerate: `{command}`", "",
           "| window | steps | CPU s | speed-up (steps) | speed-up (CPU) | events |",
           "|---|---|---|---|---|---|"]
    if ref:
        out.append(f"| full at {rate:g} | {ref['steps']:.3g} | {ref['cpu_seconds']:.0f} | 1 | 1 | "
                   f"{len(ref['events'])} at p_onset "
                   f"{[round(e['p_onset'], 5) for e in ref['events']]} |")
    def label(f: str) -> str:
        return f if "x" in f else f"{f}x"

    for f, st in res["studies"].items():
        c = st["cost"]
        cpu_ref = ref["cpu_seconds"] if ref else float("nan")
        tgt = [round(e["p_onset"], 5) for evs in st["target_events"].values() for e in evs]
        out.append(f"| multi-rate, fast {label(f)} | {c['multirate_steps']:.3g} | "
                   f"{st['cpu_seconds']:.0f} | {c['full_window_steps'] / c['multirate_steps']:.2f}"
                   f" | {cpu_ref / st['cpu_seconds']:.2f} | fast pass: "
                   f"{[round(e['p_onset'], 5) for e in st['fast_events']]}; at the target "
                   f"rate: {tgt} |")
    out += ["", "Per study: tau (the rate-drop transient's relaxation time, from the probe), "
            "the forgetting strain, the segments and the check's flags.", ""]
    for f, st in res["studies"].items():
        out.append(f"- fast {label(f)}: tau = {st['tau']:.3g}, forgetting strain "
                   f"{st['forget_strain']:.3g}; segments: " + "; ".join(
                       f"{s['kind']} {s['name']} ({s['steps_run']:.3g} steps, events "
                       f"{s['events']})" for s in st["segments"]))
        for fl in st["flags"]:
            out.append(f"  - flagged: {fl['message']}")
    if ref and "events_strain" in ref:
        out += ["", "### Do the events agree?", ""]
        for f, st in res["studies"].items():
            spans = [(g["strain_start"] + (0.0 if g["fresh"] else st["forget_strain"]),
                      g["strain_stop"], g["name"]) for g in st["segments"]]
            for e in ref["events_strain"]:
                inside = [nm for a, z, nm in spans if a <= e["strain_onset"] <= z]
                got = [x for nm in inside for x in st["target_events"].get(nm, [])]
                d = min((abs(x["p_onset"] - e["p_onset"]) for x in got), default=None)
                verdict = ("outside every segment's target part (the method cannot see it)"
                           if not inside else f"found again, |dp| = {d:.2g}" if d is not None
                           and d <= 5e-4 else "in a segment but not found")
                out.append(f"- fast {label(f)}: reference event at p_onset {e['p_onset']:.5f} "
                           f"(peak/baseline {e['peak_ratio']:.3g}): {verdict}")
    if ref:
        out += ["", "Reference events (full window): " + "; ".join(
            f"p_onset {e['p_onset']:.5f}, peak/baseline {e['peak_ratio']:.3g}, decay "
            f"{e['decay_rate_t']:.3g}/time, undershoot {e['undershoot']}"
            for e in ref["events"])]
    return "\n".join(out) + "\n\n" + NOTES


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", type=Path, default=Path("/tmp/mr/bench"))
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--mu", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--target", type=float, default=1e-6)
    ap.add_argument("--factors", default="10,100")
    ap.add_argument("--skip-reference", action="store_true")
    ap.add_argument("--no-cover-fast", action="store_true", help="after_event.cover_fast = "
                    "false in the studies")
    ap.add_argument("--json", default="first_case.json", help="results file (beside this "
                    "script); the reference alone (--factors '') goes to its own")
    ap.add_argument("--report", action="store_true", help="only write first_case.md from "
                    "first_case.json and first_case_reference.json")
    a = ap.parse_args()
    if a.report:
        res = json.loads((HERE / "first_case.json").read_text())
        if (HERE / "first_case_reference.json").exists():
            res["reference"] = json.loads((HERE / "first_case_reference.json").read_text()
                                          )["reference"]
        if (HERE / "first_case_nocover.json").exists():  # after_event.cover_fast = false
            other = json.loads((HERE / "first_case_nocover.json").read_text())["studies"]
            res["studies"].update({f"{k}x, cover_fast = false": v for k, v in other.items()})
        if "reference" in res and (a.work / "reference").exists():
            s = store.read_series(a.work / "reference")
            s = s[s["stage"] == 1].reset_index(drop=True)
            ev = events_of(s, tr.Detector())
            res["reference"]["events_strain"] = [
                {"p_onset": float(e["p_onset"]), "peak_ratio": float(e["peak_ratio"]),
                 "strain_onset": float(s["strain_v"].iloc[int(e["onset"])])}
                for _, e in ev.iterrows()]
        (HERE / "first_case.md").write_text(markdown(res, COMMAND))
        return
    results = HERE / a.json
    work = a.work
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    prep = work / "prep"
    run_or_reuse(prep_scene(a.n, a.mu, a.seed), prep)
    print(f"prep done {time.time() - t0:.0f} s", flush=True)
    scene_file = work / "window_scene.toml"
    scene_file.write_text(window_toml(prep, a.n, a.mu, a.seed, a.target))
    det = tr.Detector()
    result: dict = {"n": a.n, "mu": a.mu, "seed": a.seed, "target_rate": a.target,
                    "studies": {}}
    for f in [float(x) for x in a.factors.split(",") if x.strip()]:
        spec_file = work / f"study_f{f:g}.toml"
        spec_file.write_text(f'name = "first_case_f{f:g}"\nbase = "window_scene.toml"\n'
                             f'window = "window"\ntarget_rate = {a.target!r}\n'
                             f"fast_factor = {f!r}\n[after_event]\ncover_fast = "
                             f"{'false' if a.no_cover_fast else 'true'}\n")
        t1 = time.time()
        out = mr.run_study(mr.load_spec(spec_file), work / f"study_f{f:g}",
                           say=lambda m: print(m, flush=True))
        rec = out.record
        fast_state = state(work / f"study_f{f:g}" / mr.FAST)
        w = mr.fast_window(mr.resolve(mr.load_spec(spec_file)), work / f"study_f{f:g}" /
                           mr.FAST)
        frac = (w["step"].iloc[-1] - w["step"].iloc[0]) / max(fast_state.get("steps_run", 1), 1)
        fast_cpu = fast_state.get("cpu_seconds", np.nan) * frac  # the fast pass's window
        seg_cpu = sum(s["cpu_seconds"] for s in rec["segments"])
        result["studies"][f"{f:g}"] = {
            "wall_seconds": time.time() - t1, "fast_window_cpu": fast_cpu,
            "segments_cpu": seg_cpu, "cpu_seconds": fast_cpu + seg_cpu,
            "cost": rec["cost"], "tau": rec["tau"], "forget_strain": rec["forget_strain"],
            "fast_events": rec["events"], "target_events": rec["target_events"],
            "found": rec["found"], "flags": rec["flags"],
            "segments": [{k: s[k] for k in ("name", "kind", "strain_start", "strain_stop",
                                            "events", "fresh", "steps_run", "cpu_seconds")}
                         for s in rec["segments"]],
            "provenance_counts": rec["provenance_counts"]}
        results.write_text(json.dumps(mr.jsonable(result), indent=1))
        print(f"study f={f:g} done {time.time() - t1:.0f} s", flush=True)
    if not a.skip_reference:
        ref = work / "reference"
        t1 = time.time()
        st = run_or_reuse(config.load(scene_file), ref)
        s = store.read_series(ref)
        s = s[s["stage"] == 1]
        ev = events_of(s, det)
        result["reference"] = {
            "wall_seconds": time.time() - t1, "cpu_seconds": st.get("cpu_seconds"),
            "steps": st.get("steps_run"),
            "strain": float(s["strain_v"].iloc[-1] - s["strain_v"].iloc[0]),
            "events": ev[["p_onset", "p_peak", "peak_ratio", "decay_rate_t", "undershoot",
                          "undershoot_depth"]].to_dict("records")}
    results.write_text(json.dumps(mr.jsonable(result), indent=1))
    if "reference" in result and result["studies"]:
        (HERE / "first_case.md").write_text(markdown(result, COMMAND))
    print(f"all done {time.time() - t0:.0f} s", flush=True)


COMMAND = (".venv/bin/python benchmarks/multirate/first_case.py --work /tmp/mr/bench --n 1000 "
           "--target 1e-6 --factors 10,100 --skip-reference & .venv/bin/python "
           "benchmarks/multirate/first_case.py --work /tmp/mr/bench --n 1000 --target 1e-6 "
           "--factors '' --json first_case_reference.json; wait; .venv/bin/python "
           "benchmarks/multirate/first_case.py --report")


if __name__ == "__main__":
    main()
