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
from lmpflow.post.claims.rules import (
    ALPHA,
    K_SIGMA,
    MIN_TREND_EVENTS,
    share_greater,
    share_se,
    sign_at,
)
from lmpflow.post.claims.windows import MAX_FAST_FACTOR, cpu_sum, events_meta, window_events

C7_LARGE = 0.5
"""C7: k_t/k_n at or above this is "large" (Figure 12.4's 0.5 and 0.8, against 0.001-0.1)."""
C7_MU = 0.1
"""C7: the mu of Figure 12.4(b), the panel the chapter reads the claim from."""


def c7_kt(events: pd.DataFrame | None, large: float = C7_LARGE, mu: float | None = None,
          runs: pd.DataFrame | None = None, tag: str = "") -> Claim:
    """C7: undershoots need a large k_t/k_n.

    ``events``: one row per counted event with columns kt_over_kn, undershoot (and mu, rate,
    n); ``mu``: only that mu's events (None: every mu). Of the events at k_t/k_n >=
    ``large`` a/n_a have an undershoot, of those below it b/n_b; Fisher's exact one-sided
    test (:func:`share_greater`): holds if a/n_a > b/n_b at p < :data:`ALPHA`, contradicted
    if b/n_b > a/n_a at p < ALPHA; not resolved otherwise, when one side has no event, or
    when even the most extreme outcome of these counts could not reach ALPHA ("too few to
    decide"). ``runs`` (one row per run: mu, kt_over_kn, events, cpu_s) gives the CPU time
    and the runs without events. Value: a/n_a - b/n_b ± the standard error of a difference
    of shares (:func:`share_se`). ``tag`` names the rows' source in the id (e.g. the
    multi-rate windows at 1e-8); events from multi-rate windows whose fast pass was more
    than :data:`MAX_FAST_FACTOR` faster (a ``fast_factor`` column) are measured but not
    resolved: that factor is not the validated one.
    """
    parts = ([f"mu = {mu:g}"] if mu is not None else []) + ([tag] if tag else [])
    cid = "C7" + (f" [{', '.join(parts)}]" if parts else "")
    q = f"share of events with an undershoot, k_t/k_n >= {large:g} minus below"
    if events is None or (events.empty and (runs is None or runs.empty)):
        return no_data(cid, q, "no committed k_t study results (benchmarks/kt/events.csv)")
    if mu is not None:
        events = events[events["mu"] == mu] if "mu" in events else events.iloc[:0]
        runs = runs[runs["mu"] == mu] if runs is not None and "mu" in runs else runs
    big = events[events["kt_over_kn"] >= large]
    small = events[events["kt_over_kn"] < large]
    a, na = undershoot_counts(big)
    b, nb = undershoot_counts(small)
    src = runs if runs is not None and not runs.empty else events
    meta: dict[str, Any] = {"rates": rates_text(src["rate"]) if "rate" in src else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(src["n"]))) if "n" in src
            else "", "cpu_s": cpu_sum(runs) if runs is not None else math.nan,
            "n_unit": "events", "n": na + nb}
    detail = f"k_t/k_n >= {large:g}: {a} of {na} with an undershoot; below: {b} of {nb}"
    if runs is not None and not runs.empty and "events" in runs:
        per = ", ".join(f"{kt:g}: {int(g['events'].sum())} in {len(g)} run(s)"
                        for kt, g in runs.groupby("kt_over_kn"))
        detail += f"; events per k_t/k_n: {per}"
    if na == 0 or nb == 0:
        return new_claim(cid, q, NOT_RESOLVED, f"{na} + {nb} events: "
                         + ("none" if na + nb == 0 else "events on one side of the split only")
                         + ", too few to decide", detail=detail, **meta)
    diff = a / na - b / nb
    se = math.hypot(share_se(a, na), share_se(b, nb))
    p_up, pmin = share_greater(a, na, b, nb)
    p_down, _ = share_greater(b, nb, a, na)
    factors = sorted(set(src["fast_factor"])) if "fast_factor" in src else []
    if factors and max(factors) > MAX_FAST_FACTOR:
        return new_claim(cid, q, NOT_RESOLVED, f"Fisher p = {min(p_up, p_down):.2g} "
                         f"({na} + {nb} events), from windows whose fast pass was "
                         f"{', '.join(f'{f:g}' for f in factors)}x faster, beyond the "
                         f"validated {MAX_FAST_FACTOR:g}x", value=diff, uncertainty=se,
                         detail=detail, **meta)
    if p_up < ALPHA:
        verdict, reason = HOLDS, f"Fisher p = {p_up:.2g} ({na} + {nb} events)"
    elif p_down < ALPHA:
        verdict, reason = CONTRADICTED, (f"Fisher p = {p_down:.2g} (more at small k_t; "
                                         f"{na} + {nb} events)")
    else:
        verdict, reason = NOT_RESOLVED, (f"{na} + {nb} events: too few to decide"
                                         if pmin >= ALPHA else
                                         f"Fisher p = {p_up:.2g} ({na} + {nb} events)")
    return new_claim(cid, q, verdict, reason, value=diff, uncertainty=se, detail=detail,
                     **meta)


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


C8B_MU = 0.1
"""C8b: the gamma_t trend compared is this mu's (the mu of the gamma_n study)."""


def c8_gamma_t(trend_t: pd.DataFrame | None, trend_n: pd.DataFrame | None,
               reading: str = "fixed", mu: float = C8B_MU) -> Claim:
    """C8b: gamma_t slows the decay too, less than gamma_n.

    ``trend_t``, ``trend_n``: rows of b, b_err, n_events per reading (as in
    :func:`c8_gamma`; ``trend_t`` may have one row per mu, then that of ``mu`` is used, and
    rate, n, cpu_s columns). With the trends b_t and b_n: holds if :math:`b_t + 2\\sigma_t
    < 0` and :math:`b_t - b_n > 2\\sqrt{\\sigma_t^2 + \\sigma_n^2}`; contradicted if
    :math:`b_t - 2\\sigma_t > 0` or :math:`b_t - b_n < -2\\sqrt{\\ldots}`; else not
    resolved, or with fewer than :data:`MIN_TREND_EVENTS` gamma_t events. Value: b_t."""
    cid, q = "C8b", "trend b_t of decay rate ~ gamma_t^b against b_n"
    if trend_t is not None and "mu" in trend_t and not trend_t.empty:
        others = trend_t[~np.isclose(trend_t["mu"], mu)]
        trend_t = trend_t[np.isclose(trend_t["mu"], mu)]
        cid = f"C8b [mu = {mu:g}]"
    else:
        others = None
    if trend_t is None or trend_t.empty or reading not in set(trend_t["reading"]):
        return no_data(cid, q, "no committed gamma_t study results "
                       "(benchmarks/viscosity/trend_gamma_t.csv)")
    if trend_n is None or trend_n.empty or reading not in set(trend_n["reading"]):
        return no_data(cid, q, "no gamma_n trend to compare with")
    rt = trend_t[trend_t["reading"] == reading].iloc[0]
    rn = trend_n[trend_n["reading"] == reading].iloc[0]
    bt, et, bn, en = (float(rt["b"]), float(rt["b_err"]), float(rn["b"]), float(rn["b_err"]))
    n = int(rt["n_events"])
    meta: dict[str, Any] = {"n": n, "n_unit": "events",
                            "rates": f"{float(rt['rate']):g}" if "rate" in rt else "",
                            "N": str(int(rt["n"])) if "n" in rt else "",
                            "cpu_s": float(rt["cpu_s"]) if "cpu_s" in rt else math.nan}
    detail = (f"b_n = {fmt_value(bn, en)} ({reading}, {int(rn['n_events'])} events); "
              f"b_t - b_n = {fmt_value(bt - bn, math.hypot(et, en))}")
    if others is not None and len(others):
        detail += "; other mus: " + ", ".join(
            f"mu {float(r['mu']):g}: b_t = {fmt_value(float(r['b']), float(r['b_err']))} "
            f"({int(r['n_events'])} events)" for _, r in others.iterrows())
    if n < MIN_TREND_EVENTS:
        return new_claim(cid, q, NOT_RESOLVED, f"{n} events: too few to decide", value=bt,
                         uncertainty=et, detail=detail, **meta)
    s_t, s_d = sign_at(bt, et), sign_at(bt - bn, math.hypot(et, en))
    if s_t == 1 or s_d == -1:
        verdict, reason = CONTRADICTED, ("gamma_t speeds the decay" if s_t == 1
                                         else "gamma_t slows it more than gamma_n")
    elif s_t == -1 and s_d == 1:
        verdict, reason = HOLDS, "slows the decay, less than gamma_n"
    elif s_t == 0:
        verdict, reason = NOT_RESOLVED, (f"b_t within {K_SIGMA:g} sigma of 0 "
                                         f"({abs(bt) / et:.1f} sigma)" if et > 0
                                         else "no finite trend error: nothing decided")
    else:
        verdict, reason = NOT_RESOLVED, f"b_t - b_n within {K_SIGMA:g} sigma of 0"
    reason += f", {n} events"
    return new_claim(cid, q, verdict, reason, value=bt, uncertainty=et, detail=detail, **meta)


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

