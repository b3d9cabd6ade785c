"""Why the 1e-7 multi-rate window of mu = 1e-4 (seed 1) misses the undershoot of its second
event while the full window has one (``front_notes_1e-07.md``).

For each event of that window, the full 1e-7 window (``reference``) and the multi-rate
window's event segment are put on one clock, the time since the event's onset at the target
rate, and compared where the detector decides the undershoot:

* the detector's verdict (:func:`lmpflow.post.transitions.detect`) on each series, and on
  the full window cut to the segment's extent (is it the segment's length?);
* detector-free levels: the pre-event level :math:`L_0` (median of E_k/E_p from -400 to -50
  time units), the dip :math:`m` (minimum of the 5-sample running mean from +200 to the
  segment's end), the post-event level :math:`L_1` (median over the segment's last 300 time
  units), as ratios :math:`m/L_0` and :math:`L_1/L_0`;
* the pointwise agreement of the two series from +300 to the segment's end (median and
  maximum :math:`|\\log_{10}|` of their ratio, the full window interpolated to the segment's
  times);
* the smoothed residual's minimum against the detector's undershoot level
  :math:`-\\max(\\log_{10}u, 3\\sigma)`;
* all of it with the detector's ``return_hold`` at 1 (the default) and 5 (the return to the
  baseline must hold for ``smooth`` samples).

Needs the run folders of ``validate.py --target 1e-7`` (this machine's); writes
``undershoot_miss.md`` beside this file.

    .venv/bin/python benchmarks/multirate/undershoot_miss.py
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import validate as v  # noqa: E402

from lmpflow.io import store  # noqa: E402
from lmpflow.post import transitions as tr  # noqa: E402

TARGET = 1e-7
MU = 1e-4
SEED = 1
HOLDS = (1, 5)
"""The detector's ``return_hold``: 1, the rule of every committed result; 5 = ``smooth``."""


def levels(t: np.ndarray, r: np.ndarray, t_end: float) -> dict[str, float]:
    """Pre-event level, dip and post-event level of one series on the event's clock."""
    pre = np.median(r[(t > -400) & (t < -50)])
    sm = pd.Series(r).rolling(5, center=True, min_periods=1).mean().to_numpy()
    late = (t > 200) & (t <= t_end)
    post = np.median(r[(t > t_end - 300) & (t <= t_end)])
    return {"pre": float(pre), "dip": float(sm[late].min()), "post": float(post)}


def verdict(s: pd.DataFrame, p_lo: float, p_hi: float, det: tr.Detector
            ) -> dict[str, float]:
    """The detector's event in [p_lo, p_hi] of ``s``, with the smoothed residual's minimum
    after its end and the undershoot level it is held against."""
    res = tr.detect(s["ek_ep"].to_numpy(), s["time"].to_numpy(), s["p"].to_numpy(), det)
    ev = tr.counted(res.events)
    ev = ev[(ev["p_onset"] > p_lo) & (ev["p_onset"] < p_hi)]
    if not len(ev):
        return {"found": 0}
    e = ev.iloc[0]
    rho = np.log10(s["ek_ep"].to_numpy()) - np.log10(res.baseline)
    sm = pd.Series(rho).rolling(det.smooth, center=True, min_periods=1).mean().to_numpy()
    end = int(e["end"])
    under = max(math.log10(det.undershoot_factor), 3 * res.sigma)
    return {"found": 1, "undershoot": bool(e["undershoot"]),
            "depth": float(e["undershoot_depth"]), "min_rho": float(sm[end:].min()),
            "under": -under, "return_time": float(e["return_time"])}


def main() -> None:
    work = (ROOT / "runs" / "multirate_validate").resolve()
    case = v.Case(work, 1000, MU, SEED, TARGET, v.target_options(TARGET)["lead_time"],
                  v.case_extra(TARGET))
    ref = case.reference_window()
    study = case.study_dir(10)
    events = pd.read_csv(study / "events.csv")
    rows = []
    for _, e in events.iterrows():
        seg = store.read_series(study / "segments" / e["segment"])
        seg = seg[seg["stage"] == seg["stage"].max()].reset_index(drop=True)
        on = float(e["strain_onset"])
        lo, hi = seg["strain_v"].min(), seg["strain_v"].max()
        cut = ref[(ref["strain_v"] >= lo) & (ref["strain_v"] <= hi)].reset_index(drop=True)
        t_seg = (seg["strain_v"].to_numpy() - on) / TARGET
        t_ref = (ref["strain_v"].to_numpy() - on) / TARGET
        t_end = float(t_seg.max())
        ls, lr = levels(t_seg, seg["ek_ep"].to_numpy(), t_end), \
            levels(t_ref, ref["ek_ep"].to_numpy(), t_end)
        late = t_seg > 300
        interp = np.interp(t_seg[late], t_ref, ref["ek_ep"].to_numpy())
        dev = np.abs(np.log10(seg["ek_ep"].to_numpy()[late] / interp))
        p_lo, p_hi = e["p_onset"] - v.MATCH_P, e["p_onset"] + v.MATCH_P
        for (lab, s, lv), hold in itertools.product(
                (("full window", ref, lr), ("full window, cut to the segment", cut, lr),
                 ("multi-rate segment", seg, ls)), HOLDS):
            d = verdict(s, p_lo, p_hi, tr.Detector(return_hold=hold))
            rows.append({"event": int(e["index"]), "p_onset": e["p_onset"], "series": lab,
                         "return_hold": hold,
                         "segment end (time units after onset)": t_end,
                         "undershoot (detector)": d.get("undershoot"),
                         "depth": d.get("depth"), "min smoothed rho": d.get("min_rho"),
                         "undershoot level": d.get("under"),
                         "return time": d.get("return_time"),
                         "dip / pre-event level": lv["dip"] / lv["pre"],
                         "post / pre-event level": lv["post"] / lv["pre"],
                         "segment vs full after +300: median, max |log10|":
                             f"{np.median(dev):.3f}, {dev.max():.3f}"})
    df = pd.DataFrame(rows)
    lines = ["## Why the 1e-7 multi-rate window of mu = 1e-4 misses an undershoot", "",
             f"Regenerate: `.venv/bin/python {Path(__file__).relative_to(ROOT)}` (needs the "
             "run folders of `validate.py --target 1e-7`).", "",
             (__doc__ or "").split("\n\n")[1].replace("\n", " "), "",
             df.to_markdown(index=False, floatfmt=".3g"), ""]
    (HERE / "undershoot_miss.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
