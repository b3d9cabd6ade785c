"""Claims on the events of the window: C2 (baseline and events against mu), C3 (contact
loss), C4 (undershoots against rate and at mu = 1) and C5 (event counts and peaks against
the rate).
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
    STATEMENTS,
    Claim,
    fmt_value,
    new_claim,
    no_data,
)
from lmpflow.post.claims.rules import (
    ALPHA,
    EQUIVALENCE_FACTOR,
    K_SIGMA,
    count_compare,
    count_ratio_ci,
    counts_decidable,
    ordered_trend,
    share_greater,
    share_se,
    sign_at,
)
from lmpflow.post.claims.windows import (
    MAX_FAST_FACTOR,
    WINDOW_KEY,
    counted_windows,
    event_slope,
    events_meta,
    one_size,
    pick_rate,
    truthy,
    usable_windows,
    window_events,
    windows_meta,
)

C5_MIN_WINDOWS = 2
"""C5a compares the slowest and fastest rates with this many windows (as C2 does): one
window at a new, slower rate (a 1e-7 multi-rate window) does not replace two."""
SLOW_RATE = 1e-8
"""C4: the chapter's undershoots appear at 1e-8 and 1e-9 only: "slow" is at or below this."""


def c2_baseline(windows: pd.DataFrame) -> Claim:
    """C2a: the window's E_k/E_p baseline falls as mu rises.

    At the slowest rate (and the most common N) where at least two mus of :data:`MUS` have two
    usable windows (:func:`usable_windows`): per mu, the mean over seeds of
    :math:`y = \\log_{10}` (baseline median) and its standard error :math:`sd/\\sqrt{k}`;
    :func:`ordered_trend` with direction -1. Value: :math:`y(\\mu_{max}) - y(\\mu_{min})`
    (decades).
    """
    cid, q = "C2a", "log10 baseline(mu_max) - log10 baseline(mu_min), seed means"
    w = one_size(usable_windows(windows))
    if w.empty:
        return no_data(cid, q, "benchmarks/multirate/front_windows.csv")
    rate = pick_rate(w, MUS, 2)
    if rate is None:
        return new_claim(cid, q, NOT_RESOLVED, "fewer than two mus with two windows at one "
                      "rate", n=len(w), **windows_meta(w))
    at = w[(w["rate"] == rate) & w["mu"].isin(MUS)]
    mus, v, e = [], [], []
    for m, g in at.groupby("mu"):
        y = np.log10(pd.to_numeric(g["baseline_median"], errors="coerce").to_numpy(float))
        y = y[np.isfinite(y)]
        if len(y) >= 2:
            mus.append(m)
            v.append(float(y.mean()))
            e.append(float(y.std(ddof=1) / math.sqrt(len(y))))
    verdict, reason = ordered_trend(v, e, -1)
    if len(mus) < len(MUS):
        reason += f" (mu = {', '.join(f'{m:g}' for m in mus)} only)"
    return new_claim(cid, q, verdict, reason, value=v[-1] - v[0] if v else math.nan,
                  uncertainty=math.hypot(e[0], e[-1]) if e else math.nan,
                  detail=", ".join(f"mu {m:g}: {fmt_value(a, b)}" for m, a, b in zip(mus, v, e)),
                  n=len(at), **windows_meta(at))


def c2_events(windows: pd.DataFrame, events: pd.DataFrame | None = None) -> Claim:
    """C2b: the number of events in the window falls as mu rises.

    At the rate chosen as in :func:`c2_baseline` (two windows per mu): per mu, t events in k
    windows (:func:`counted_windows`: counted from ``events`` when given); each step
    mu_i -> mu_{i+1} and the end points compared by the per-window count ratio
    :math:`\\rho = (t_{i+1}/k_{i+1})/(t_i/k_i)` and its exact 95 % interval
    (:func:`count_ratio_ci`). Holds if the end-point interval lies below 1 and no step's lies
    above 1; contradicted if a step's or the end points' lies above 1; else not resolved
    ("too few to decide" when no split of the end points' events could decide,
    :func:`counts_decidable`). Value: the end-point ratio.
    """
    cid, q = "C2b", "events per window, mu_max over mu_min"
    w = one_size(counted_windows(windows, events))
    if w.empty:
        return no_data(cid, q, "benchmarks/multirate/front_windows.csv")
    rate = pick_rate(w, MUS, 2)
    if rate is None:
        return new_claim(cid, q, NOT_RESOLVED, "fewer than two mus with two windows at one "
                      "rate", n=len(w), **windows_meta(w))
    at = w[(w["rate"] == rate) & w["mu"].isin(MUS)]
    cnt = {m: (int(pd.to_numeric(g["n_events"]).sum()), len(g)) for m, g in at.groupby("mu")
           if len(g) >= 2}
    mus = sorted(cnt)
    steps = [count_compare(*cnt[b], *cnt[a]) for a, b in zip(mus[:-1], mus[1:])]
    d_end, _, end_txt = count_compare(*cnt[mus[-1]], *cnt[mus[0]])
    total = sum(t for t, _ in cnt.values())
    ci = count_ratio_ci(*cnt[mus[-1]], *cnt[mus[0]])
    detail = ", ".join(f"mu {m:g}: {cnt[m][0]} in {cnt[m][1]}" for m in mus)
    detail += f"; end points {end_txt}"
    meta = windows_meta(at)
    if d_end == 1 or any(s[0] == 1 for s in steps):
        verdict, reason = CONTRADICTED, "more events at larger mu (95 % interval above 1)"
    elif d_end == -1:
        verdict, reason = HOLDS, "fewer events at larger mu (end-point interval below 1)"
    else:
        few = not counts_decidable(cnt[mus[-1]][0] + cnt[mus[0]][0], cnt[mus[-1]][1],
                                   cnt[mus[0]][1])
        verdict, reason = NOT_RESOLVED, (f"{total} events: too few to decide" if few
                                         else "end-point interval contains 1")
    return new_claim(cid, q, verdict, reason, value=ci[0] if ci else math.nan, detail=detail,
                  n=total, **{**meta, "n_unit": "events in " + str(len(at)) + " " +
                              meta["n_unit"]})


def c3_contact_loss(windows: pd.DataFrame, events: pd.DataFrame) -> Claim:
    """C3: events coincide with contact loss: more contacts lost than gained per event.

    Over the events of the usable windows (every mu and rate) with lost != gained: k of m lose
    more than they gain; exact two-sided sign test, :math:`p = 2 \\min(P(K \\le k),
    P(K \\ge k))`, :math:`K \\sim \\mathrm{Bin}(m, 1/2)`. Holds if p < :data:`ALPHA` and
    k > m/2; contradicted if p < ALPHA and k < m/2; not resolved otherwise ("too few" when even
    k = m could not reach ALPHA: :math:`2^{1-m} \\ge \\alpha`). Value: the share k/m and its
    standard error (:func:`share_se`); the detail gives the largest event at mu = 0.1
    (the chapter's ~150 lost, ~25 gained).
    """
    from scipy.stats import binomtest

    cid, q = "C3", "share of events losing more contacts than they gain"
    ev = window_events(windows, events)
    if ev.empty:
        return no_data(cid, q, "benchmarks/multirate/front_events.csv")
    lost = pd.to_numeric(ev["lost"], errors="coerce")
    gained = pd.to_numeric(ev["gained"], errors="coerce")
    keep = lost.notna() & gained.notna() & (lost != gained)
    m, k = int(keep.sum()), int((lost[keep] > gained[keep]).sum())
    w = usable_windows(windows)
    used = w.merge(ev[WINDOW_KEY].drop_duplicates(), on=WINDOW_KEY)
    meta: dict[str, Any] = {**windows_meta(used), "n_unit": "events"}
    big = ev[ev["mu"] == 0.1]
    detail = f"{k} of {m} events lose more than they gain"
    if len(big) and "peak_over_baseline" in big:
        top = big.loc[pd.to_numeric(big["peak_over_baseline"], errors="coerce").idxmax()]
        detail += (f"; largest mu = 0.1 event (rate {float(top['rate']):g}, N "
                   f"{int(top['n'])}): {int(top['lost'])} lost, {int(top['gained'])} gained")
    if m == 0:
        return new_claim(cid, q, NOT_RESOLVED, "no event with lost != gained", detail=detail,
                      **meta)
    share = k / m
    se = share_se(k, m)
    p = float(binomtest(k, m, 0.5).pvalue)
    if p < ALPHA:
        verdict = HOLDS if k > m / 2 else CONTRADICTED
        reason = f"sign test p = {p:.2g}"
    else:
        verdict = NOT_RESOLVED
        reason = (f"{m} events: too few to decide" if 2.0 ** (1 - m) >= ALPHA
                  else f"sign test p = {p:.2g}")
    return new_claim(cid, q, verdict, reason, value=share, uncertainty=se, detail=detail, n=m,
                  **meta)


def undershoot_counts(ev: pd.DataFrame) -> tuple[int, int]:
    u = ev["undershoot"].map(truthy)
    return int(u.sum()), len(u)


def unused_slow(events: pd.DataFrame) -> str:
    """What the events at <= :data:`SLOW_RATE` of mu < 1 that the claims do not use (multi-rate
    windows from a fast pass more than :data:`MAX_FAST_FACTOR` faster) show: '' if none."""
    need = {"rate", "mu", "method", "fast_factor", "undershoot"}
    if events is None or events.empty or not need <= set(events.columns):
        return ""
    ev = events[(events["rate"] <= SLOW_RATE) & (events["mu"] < 1.0)
                & (events["method"] == "multirate") & (events["fast_factor"] > MAX_FAST_FACTOR)]
    if ev.empty:
        return ""
    k, m = undershoot_counts(ev)
    return (f" that it uses (only multi-rate windows from a pass "
            f"{', '.join(f'{f:g}' for f in sorted(set(ev['fast_factor'])))}x faster, beyond "
            f"its {MAX_FAST_FACTOR:g}x: {k} of {m} of their events with an undershoot, "
            f"mu = {', '.join(f'{x:g}' for x in sorted(set(ev['mu'])))})")


def c4_rate(windows: pd.DataFrame, events: pd.DataFrame) -> Claim:
    """C4a: for mu = 1e-4 and 0.1 undershoots appear only at slow rates.

    Events of the usable windows at mu < 1, split into slow (rate <= :data:`SLOW_RATE`) and
    fast; a/n_a and b/n_b of them have an undershoot. Fisher's exact one-sided test
    (:func:`share_greater`): holds if the slow share exceeds the fast one at p < ALPHA;
    contradicted if the fast share is the larger at p < ALPHA; not resolved otherwise, or when
    no event was simulated at a slow rate ("no run at 1e-8"), or when the sample sizes cannot
    reach ALPHA ("too few to decide"). Value: slow share minus fast share.
    """
    cid, q = "C4a", "share of events with an undershoot, slow (<= 1e-8) minus fast"
    ev = window_events(windows, events)
    if ev.empty:
        return no_data(cid, q, "benchmarks/multirate/front_events.csv")
    ev = ev[ev["mu"] < 1.0]
    slow, fast = ev[ev["rate"] <= SLOW_RATE], ev[ev["rate"] > SLOW_RATE]
    a, na = undershoot_counts(slow)
    b, nb = undershoot_counts(fast)
    meta = events_meta(windows, ev)
    del meta["n"]
    detail = f"slow: {a} of {na}; fast: {b} of {nb}"
    if na == 0:
        return new_claim(cid, q, NOT_RESOLVED, f"no run at {SLOW_RATE:g} or slower"
                         + unused_slow(events), detail=detail, n=na + nb, **meta)
    if nb == 0:
        return new_claim(cid, q, NOT_RESOLVED, "no event at a fast rate", detail=detail,
                      n=na + nb, **meta)
    return _shares_claim(cid, q, (a, na), (b, nb), +1, ("slow > fast", "fast > slow"),
                         detail, meta)


def _shares_claim(cid: str, q: str, first: tuple[int, int], second: tuple[int, int],
                  sign: int, says: tuple[str, str], detail: str, meta: dict[str, Any]
                  ) -> Claim:
    """A claim that the share a/na of ``first`` is above (``sign`` = +1) or below (-1) the
    share b/nb of ``second``: Fisher's exact one-sided test, holds at p < ALPHA in the
    claimed direction, contradicted at p < ALPHA in the other, else not resolved ("too few
    to decide" when even the most extreme outcome could not reach ALPHA). Value:
    a/na - b/nb with the standard error of a difference of two shares. ``says`` names the
    claimed and the other direction in the reason."""
    (a, na), (b, nb) = first, second
    diff = a / na - b / nb
    se = math.hypot(share_se(a, na), share_se(b, nb))
    hi, lo = (first, second) if sign > 0 else (second, first)
    p_claim, pmin = share_greater(*hi, *lo)
    p_other, _ = share_greater(*lo, *hi)
    if p_claim < ALPHA:
        verdict, reason = HOLDS, f"Fisher p = {p_claim:.2g} ({says[0]})"
    elif p_other < ALPHA:
        verdict, reason = CONTRADICTED, f"Fisher p = {p_other:.2g} ({says[1]})"
    elif pmin >= ALPHA:
        verdict, reason = NOT_RESOLVED, f"{na} + {nb} events: too few to decide"
    else:
        verdict, reason = NOT_RESOLVED, f"Fisher p = {p_claim:.2g}"
    return new_claim(cid, q, verdict, reason, value=diff, uncertainty=se, detail=detail,
                  n=na + nb, **meta)


def c4_mu1(windows: pd.DataFrame, events: pd.DataFrame) -> Claim:
    """C4b: no undershoots at mu = 1 ("not observed"), read as: at the slow rates
    (<= :data:`SLOW_RATE`) the share of events with an undershoot is lower at mu = 1 than at
    mu < 1. Fisher's exact one-sided test: holds if lower at p < ALPHA; contradicted if higher
    at p < ALPHA; not resolved otherwise (or without slow events at both). Value: share at
    mu = 1 minus share at mu < 1."""
    cid, q = "C4b", "share of slow-rate events with an undershoot, mu = 1 minus mu < 1"
    ev = window_events(windows, events)
    if ev.empty:
        return no_data(cid, q, "benchmarks/multirate/front_events.csv")
    ev = ev[ev["rate"] <= SLOW_RATE]
    one, low = ev[ev["mu"] == 1.0], ev[ev["mu"] < 1.0]
    a, na = undershoot_counts(one)
    b, nb = undershoot_counts(low)
    meta = events_meta(windows, ev)
    del meta["n"]
    detail = f"mu = 1: {a} of {na}; mu < 1: {b} of {nb}"
    if na == 0 or nb == 0:
        return new_claim(cid, q, NOT_RESOLVED, f"no event at {SLOW_RATE:g} or slower at "
                      + ("mu = 1" if na == 0 else "mu < 1"), detail=detail, n=na + nb, **meta)
    return _shares_claim(cid, q, (a, na), (b, nb), -1,
                         ("fewer at mu = 1", "more at mu = 1"), detail, meta)


def c5_count(windows: pd.DataFrame, mu: float, events: pd.DataFrame | None = None
             ) -> Claim:
    """C5a at one mu: the number of events against the rate (independent for mu = 0.1 and 1,
    dependent for mu = 1e-4).

    Usable windows of this mu (most common N; counts as in :func:`counted_windows`);
    per-window count ratio between the slowest and the fastest rate (of those with
    :data:`C5_MIN_WINDOWS` windows, where two rates have them; the others are named in the
    detail), :math:`\\rho = (t_s/k_s)/(t_f/k_f)` with its exact 95 % interval
    (:func:`count_ratio_ci`). "Depends" if the interval excludes 1; "independent" if it lies
    within [1/f, f] (f = :data:`EQUIVALENCE_FACTOR`). For mu = 1e-4 the claim holds on
    "depends" and is contradicted on "independent"; for the other mus it holds on
    "independent" and is contradicted only when the interval lies wholly outside [1/f, f]
    (an equivalence is contradicted when its band misses the margin); else not
    resolved ("too few to decide" when no outcome of that many events could decide,
    :func:`counts_decidable`). Value: rho.
    """
    depends = mu < 0.01
    cid = f"C5a [mu = {mu:g}]"
    q = "events per window, slowest rate over fastest"
    w = one_size(counted_windows(windows, events))
    w = w[w["mu"] == mu] if not w.empty else w
    if w.empty:
        return no_data(cid, q, f"no usable window at mu = {mu:g}")
    rates = sorted(set(w["rate"]))
    meta: dict[str, Any] = {**windows_meta(w), "n": len(w)}
    if len(rates) < 2:
        return new_claim(cid, q, NOT_RESOLVED, f"one rate only ({rates[0]:g})", **meta)
    per = w.groupby("rate").size()
    paired = [r for r in rates if per[r] >= C5_MIN_WINDOWS]
    aside = ""
    if len(paired) >= 2 and len(paired) < len(rates):  # the ends with two windows each
        left = [r for r in rates if r not in paired]
        aside = "; not compared (fewer than two windows): " + ", ".join(
            f"rate {r:g}: {int(pd.to_numeric(w.loc[w['rate'] == r, 'n_events']).sum())} in "
            f"{per[r]}" for r in left)
        rates = paired
    s, f = w[w["rate"] == rates[0]], w[w["rate"] == rates[-1]]
    ts, tf = int(pd.to_numeric(s["n_events"]).sum()), int(pd.to_numeric(f["n_events"]).sum())
    differs, same, txt = count_compare(ts, len(s), tf, len(f))
    ci = count_ratio_ci(ts, len(s), tf, len(f))
    detail = (f"rate {rates[0]:g}: {ts} in {len(s)}; rate {rates[-1]:g}: {tf} in {len(f)}; "
              f"{txt}{aside}")
    outside = ci is not None and (ci[2] < 1 / EQUIVALENCE_FACTOR or ci[1] > EQUIVALENCE_FACTOR)
    if depends and differs:
        verdict, reason = HOLDS, "the count depends on the rate (95 % interval excludes 1)"
    elif depends and same:
        verdict = CONTRADICTED
        reason = f"the same within a factor {EQUIVALENCE_FACTOR:g} (95 % interval)"
    elif not depends and same:
        verdict = HOLDS
        reason = f"the same within a factor {EQUIVALENCE_FACTOR:g} (95 % interval)"
    elif not depends and outside:
        verdict = CONTRADICTED
        reason = f"differs by more than a factor {EQUIVALENCE_FACTOR:g} (95 % interval)"
    elif not depends and differs:
        verdict = NOT_RESOLVED
        reason = (f"the count differs (95 % interval excludes 1) but not beyond a factor "
                  f"{EQUIVALENCE_FACTOR:g}: the equivalence margin is not decided")
    else:
        verdict = NOT_RESOLVED
        few = not counts_decidable(ts + tf, len(s), len(f), equivalence=True)
        reason = (f"{ts + tf} events: too few to decide" if few
                  else "interval neither excludes 1 nor lies within the factor")
    return new_claim(cid, q, verdict, reason, value=ci[0] if ci else math.nan, detail=detail,
                  statement=STATEMENTS["C5a"], **meta)


def c5_peak(windows: pd.DataFrame, events: pd.DataFrame) -> Claim:
    """C5b: the peak over the baseline is smaller at larger rates (mu = 0.1 and 1).

    Events of the usable windows at mu = 0.1 and 1: :math:`\\log_{10}(peak/baseline) = a_\\mu
    + b \\log_{10}\\dot\\varepsilon` (one intercept per mu, :func:`slope`). Holds if
    :math:`b + 2 se < 0`; contradicted if :math:`b - 2 se > 0`; not resolved otherwise or
    with fewer than :data:`MIN_TREND_EVENTS` events or a single rate. Value: b.
    """
    cid, q = "C5b", "slope d log10(peak/baseline) / d log10(rate)"
    ev = window_events(windows, events)
    if ev.empty:
        return no_data(cid, q, "benchmarks/multirate/front_events.csv")
    ev = ev[ev["mu"].isin([0.1, 1.0])]
    meta = events_meta(windows, ev)
    fit = event_slope(ev, "peak_over_baseline", "rate", "mu") if len(ev) else None
    if fit is None:
        return new_claim(cid, q, NOT_RESOLVED, f"{len(ev)} events over {ev['rate'].nunique()} "
                      "rate(s): too few for a slope", **meta)
    b, se, dof = fit
    sgn = sign_at(b, se)
    verdict = {-1: HOLDS, 1: CONTRADICTED, 0: NOT_RESOLVED}[sgn]
    reason = (f"slope {'below' if sgn < 0 else 'above'} 0 at {K_SIGMA:g} se" if sgn
              else f"slope within {K_SIGMA:g} se of 0")
    return new_claim(cid, q, verdict, reason, value=b, uncertainty=se, detail=f"{dof} dof",
                  **meta)

