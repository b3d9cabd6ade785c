"""Claims on the contact parameters: C7 (k_t/k_n and undershoots) and C8 (gamma_n, gamma_t
and mu against the decay rate).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.post.claims.claim import (
    CONTRADICTED,
    HOLDS,
    MUS,
    NOT_RESOLVED,
    Claim,
    fmt_value,
    new_claim,
    no_data,
    rates_text,
)
from lmpflow.post.claims.events import undershoot_counts
from lmpflow.post.claims.rates import decay_equivalence
from lmpflow.post.claims.rules import ALPHA, K_SIGMA, MIN_TREND_EVENTS, share_greater, sign_at
from lmpflow.post.claims.windows import cpu_sum, events_meta, window_events


def c7_kt(events: pd.DataFrame | None, large: float = 0.5) -> Claim:
    """C7: undershoots need a large k_t/k_n. Events with columns kt_over_kn, undershoot:
    the share with an undershoot at k_t/k_n >= ``large`` against below it, Fisher's exact
    one-sided test as in :func:`c4_rate`. Value: large share minus small share."""
    cid, q = "C7", f"share of events with an undershoot, k_t/k_n >= {large:g} minus below"
    if events is None or events.empty:
        return no_data(cid, q, "no committed k_t study results")
    big = events[events["kt_over_kn"] >= large]
    small = events[events["kt_over_kn"] < large]
    a, na = undershoot_counts(big)
    b, nb = undershoot_counts(small)
    meta: dict[str, Any] = {"rates": rates_text(events["rate"]) if "rate" in events else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(events["n"]))) if "n" in events
            else "", "cpu_s": cpu_sum(events), "n_unit": "events", "n": na + nb}
    detail = f"large: {a} of {na}; small: {b} of {nb}"
    if na == 0 or nb == 0:
        return new_claim(cid, q, NOT_RESOLVED, "events on one side of the split only",
                      detail=detail, **meta)
    diff = a / na - b / nb
    p_up, pmin = share_greater(a, na, b, nb)
    p_down, _ = share_greater(b, nb, a, na)
    if p_up < ALPHA:
        verdict, reason = HOLDS, f"Fisher p = {p_up:.2g}"
    elif p_down < ALPHA:
        verdict, reason = CONTRADICTED, f"Fisher p = {p_down:.2g} (more at small k_t)"
    else:
        verdict, reason = NOT_RESOLVED, (f"{na} + {nb} events: too few to decide"
                                         if pmin >= ALPHA else f"Fisher p = {p_up:.2g}")
    return new_claim(cid, q, verdict, reason, value=diff, detail=detail, **meta)


def c8_gamma(trend: pd.DataFrame | None, reading: str, rates: str = "", N: str = "",
             cpu_s: float | None = None, parameter: str = "gamma_n") -> Claim:
    """C8a: a larger gamma_n slows the decay. ``trend`` has one row per reading with b,
    b_err, n_events of :math:`\\ln\\lambda_t = a + b \\ln\\gamma_n` over events
    (:func:`lmpflow.post.transitions.decay_trend`). Slower decay is b < 0: holds if
    :math:`b + 2\\sigma_b < 0`, contradicted if :math:`b - 2\\sigma_b > 0`, not resolved
    otherwise or with fewer than :data:`MIN_TREND_EVENTS` events. Value: b."""
    cid = f"C8a [{reading}]"
    q = f"trend b of decay rate ~ {parameter}^b, reading {reading!r}"
    if trend is None or trend.empty or reading not in set(trend["reading"]):
        return no_data(cid, q, f"{parameter} trend, reading {reading}")
    r = trend[trend["reading"] == reading].iloc[0]
    b, e, n = float(r["b"]), float(r["b_err"]), int(r["n_events"])
    meta: dict[str, Any] = {"rates": rates, "N": N, "cpu_s": math.nan if cpu_s is None else cpu_s,
            "n_unit": "events", "n": n}
    if n < MIN_TREND_EVENTS:
        return new_claim(cid, q, NOT_RESOLVED, f"{n} events: too few to decide", value=b,
                      uncertainty=e, **meta)
    sgn = sign_at(b, e)
    verdict = {-1: HOLDS, 1: CONTRADICTED, 0: NOT_RESOLVED}[sgn]
    if not (math.isfinite(b) and math.isfinite(e) and e > 0):
        reason = "no finite trend or error: nothing decided"
    elif sgn:
        reason = f"b {'<' if sgn < 0 else '>'} 0 at {K_SIGMA:g} sigma ({abs(b) / e:.1f} sigma)"
    else:
        reason = f"b within {K_SIGMA:g} sigma of 0 ({abs(b) / e:.1f} sigma)"
    other = float(r["p_other_sign"]) if "p_other_sign" in r else math.nan
    detail = f"bootstrap share of the other sign {other:.3g}" if np.isfinite(other) else ""
    return new_claim(cid, q, verdict, reason, value=b, uncertainty=e, detail=detail, **meta)


def c8_gamma_t(trend_t: pd.DataFrame | None, trend_n: pd.DataFrame | None,
               reading: str = "fixed") -> Claim:
    """C8b: gamma_t slows the decay too, less than gamma_n: with the trends b_t and b_n
    (as in :func:`c8_gamma`), holds if :math:`b_t + 2\\sigma_t < 0` and
    :math:`b_t - b_n > 2\\sqrt{\\sigma_t^2 + \\sigma_n^2}`; contradicted if
    :math:`b_t - 2\\sigma_t > 0` or :math:`b_t - b_n < -2\\sqrt{\\ldots}`; else not
    resolved. Value: b_t."""
    cid, q = "C8b", "trend b_t of decay rate ~ gamma_t^b against b_n"
    if trend_t is None or trend_t.empty or reading not in set(trend_t["reading"]):
        return no_data(cid, q, "no committed gamma_t study results")
    if trend_n is None or trend_n.empty or reading not in set(trend_n["reading"]):
        return no_data(cid, q, "no gamma_n trend to compare with")
    rt = trend_t[trend_t["reading"] == reading].iloc[0]
    rn = trend_n[trend_n["reading"] == reading].iloc[0]
    bt, et, bn, en = (float(rt["b"]), float(rt["b_err"]), float(rn["b"]), float(rn["b_err"]))
    n = int(rt["n_events"])
    meta: dict[str, Any] = {"n": n, "n_unit": "events"}
    if n < MIN_TREND_EVENTS:
        return new_claim(cid, q, NOT_RESOLVED, f"{n} events: too few to decide", value=bt,
                      uncertainty=et, **meta)
    s_t, s_d = sign_at(bt, et), sign_at(bt - bn, math.hypot(et, en))
    if s_t == 1 or s_d == -1:
        verdict, reason = CONTRADICTED, ("gamma_t speeds the decay" if s_t == 1
                                         else "gamma_t slows it more than gamma_n")
    elif s_t == -1 and s_d == 1:
        verdict, reason = HOLDS, "slows the decay, less than gamma_n"
    else:
        verdict, reason = NOT_RESOLVED, "b_t or b_t - b_n within 2 sigma of 0"
    return new_claim(cid, q, verdict, reason, value=bt, uncertainty=et,
                  detail=f"b_n = {fmt_value(bn, en)}", **meta)


def c8_mu(windows: pd.DataFrame, events: pd.DataFrame) -> Claim:
    """C8c: mu does not change the decay rate.

    Events of the usable windows at the mus of :data:`MUS`: :math:`\\log_{10}\\lambda_t =
    a_{rate} + b \\log_{10}\\mu` (one intercept per rate, :func:`slope`); over the span
    :math:`S = \\log_{10}(\\mu_{max}/\\mu_{min})` decades the change is :math:`bS \\pm seS`.
    An equivalence within a factor f over the range (:func:`equivalence`,
    f = :data:`EQUIVALENCE_FACTOR`).
    Value: b S (decades of decay rate over the mu range).
    """
    cid, q = "C8c", "change of log10 decay rate over the mu range (b x decades of mu)"
    ev = window_events(windows, events)
    if ev.empty:
        return no_data(cid, q, "benchmarks/multirate/front_events.csv")
    ev = ev[ev["mu"].isin(MUS) & (pd.to_numeric(ev["decay_rate"], errors="coerce") > 0)]
    meta = events_meta(windows, ev)
    got = decay_equivalence(ev, "mu", "rate")
    if isinstance(got, str):
        return new_claim(cid, q, NOT_RESOLVED, got, **meta)
    b, se, dof, span, verdict, reason = got
    return new_claim(cid, q, verdict, reason, value=b * span, uncertainty=se * span,
                  detail=f"b = {fmt_value(b, se)} per decade of mu, {dof} dof", **meta)

