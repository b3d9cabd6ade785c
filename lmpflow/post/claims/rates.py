"""C6: the E_k/E_p baseline against the rate (rate^2) and the decay in time at every rate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.post.claims.claim import (
    CONTRADICTED,
    HOLDS,
    NOT_RESOLVED,
    Claim,
    fmt_value,
    new_claim,
    no_data,
)
from lmpflow.post.claims.rules import (
    BETA_TOLERANCE,
    EQUIVALENCE_FACTOR,
    K_SIGMA,
    equivalence,
    slope,
)
from lmpflow.post.claims.windows import (
    event_slope,
    events_meta,
    one_size,
    usable_windows,
    window_events,
)


def c6_beta(beta: pd.DataFrame, source: str, cpu_s: float | None = None, rates: str = "",
            N: str = "") -> Claim:
    """C6a: the baseline scales as :math:`\\dot\\varepsilon^2`, read as an equivalence:
    per mu the measured exponent :math:`\\beta_\\mu \\pm \\sigma_\\mu` and its band
    :math:`[\\beta_\\mu - 2\\sigma_\\mu, \\beta_\\mu + 2\\sigma_\\mu]`, against
    :math:`2 \\pm \\tau` (:data:`BETA_TOLERANCE` tau = 0.25). A mu is "rate^2" when its band
    lies inside :math:`[2-\\tau, 2+\\tau]`, "not rate^2" when the band misses it. Holds if
    every mu is rate^2; contradicted if some mu is not; else not resolved. Value: the weighted
    mean of beta and its standard error. ``beta`` has columns mu, beta, beta_err."""
    cid, q = f"C6a [{source}]", f"exponent beta of baseline ~ rate^beta ({source})"
    if beta is None or beta.empty:
        return no_data(cid, q, source)
    b = pd.to_numeric(beta["beta"], errors="coerce").to_numpy(float)
    e = pd.to_numeric(beta["beta_err"], errors="coerce").to_numpy(float)
    mus = beta["mu"].to_numpy(float)
    ok = np.isfinite(b) & np.isfinite(e) & (e > 0)
    meta: dict[str, Any] = {"rates": rates, "N": N,
                            "cpu_s": math.nan if cpu_s is None else cpu_s,
                            "n_unit": "mu", "n": int(ok.sum())}
    if not ok.any():
        return new_claim(cid, q, NOT_RESOLVED, "no beta with an error", **meta)
    b, e, mus = b[ok], e[ok], mus[ok]
    w = 1 / e**2
    mean, se = float(np.sum(w * b) / np.sum(w)), float(1 / math.sqrt(np.sum(w)))
    detail = ", ".join(f"mu {m:g}: {fmt_value(x, s)}" for m, x, s in zip(mus, b, e))
    tau = BETA_TOLERANCE
    off = [f"{m:g}" for m, x, s in zip(mus, b, e) if abs(x - 2.0) - K_SIGMA * s > tau]
    inside = [abs(x - 2.0) + K_SIGMA * s <= tau for x, s in zip(b, e)]
    if off:
        verdict, reason = CONTRADICTED, (f"beta outside 2 +- {tau:g} at {K_SIGMA:g} sigma at "
                                         f"mu = {', '.join(off)}")
    elif all(inside):
        verdict, reason = HOLDS, f"every mu within 2 +- {tau:g} at {K_SIGMA:g} sigma"
    else:
        wide = [f"{m:g}" for m, k in zip(mus, inside) if not k]
        verdict, reason = NOT_RESOLVED, (f"the {K_SIGMA:g} sigma band of beta straddles "
                                         f"2 +- {tau:g} at mu = {', '.join(wide)}")
    return new_claim(cid, q, verdict, reason, value=mean, uncertainty=se, detail=detail, **meta)


def beta_from_windows(windows: pd.DataFrame) -> pd.DataFrame:
    """Per mu, the slope of :math:`\\log_{10}` (baseline median) on
    :math:`\\log_{10}` rate over the usable windows (most common N), :func:`slope`; mus
    whose fit is impossible are left out."""
    w = one_size(usable_windows(windows))
    rows = []
    for m, g in w.groupby("mu"):
        fit = slope(np.log10(g["rate"].astype(float)),
                    np.log10(pd.to_numeric(g["baseline_median"], errors="coerce")))
        if fit is not None:
            rows.append({"mu": m, "beta": fit[0], "beta_err": fit[1], "n_rates":
                         g["rate"].nunique()})
    return pd.DataFrame(rows, columns=["mu", "beta", "beta_err", "n_rates"])


def decay_equivalence(ev: pd.DataFrame, xcol: str, group: str
                       ) -> tuple[float, float, int, float, str, str] | str:
    """The decay rate "the same" against ``xcol`` (one intercept per ``group``): the slope
    b ± se of log10 decay rate on log10 x, its dof, the span S of x in decades and the
    :func:`equivalence` verdict of the change bS ± seS within a factor
    :data:`EQUIVALENCE_FACTOR`; or the reason no slope can be fitted."""
    fit = event_slope(ev, "decay_rate", xcol, group) if len(ev) else None
    if fit is None:
        return (f"{len(ev)} events over {ev[xcol].nunique()} {xcol}(s): too few for a "
                "slope")
    b, se, dof = fit
    span = math.log10(ev[xcol].max() / ev[xcol].min())
    verdict, reason = equivalence(b * span, se * span, math.log10(EQUIVALENCE_FACTOR))
    return b, se, dof, span, verdict, reason


def c6_decay(windows: pd.DataFrame, events: pd.DataFrame) -> Claim:
    """C6b: the decay after an event is the same in time for every rate.

    Events of the usable windows: :math:`\\log_{10}\\lambda_t = a_\\mu + b
    \\log_{10}\\dot\\varepsilon` (:func:`slope`, one intercept per mu). Same in time is
    b = 0 (the same against pressure would be b = 1). Over the span :math:`S` decades of
    rate the decay rate changes by :math:`bS \\pm seS` decades: an equivalence within a
    factor f (:func:`equivalence`, f = :data:`EQUIVALENCE_FACTOR`). Value: b.
    """
    cid, q = "C6b", "slope d log10(decay rate in time) / d log10(rate)"
    ev = window_events(windows, events)
    if ev.empty:
        return no_data(cid, q, "benchmarks/multirate/front_events.csv")
    ev = ev[pd.to_numeric(ev["decay_rate"], errors="coerce") > 0]
    meta = events_meta(windows, ev)
    got = decay_equivalence(ev, "rate", "mu")
    if isinstance(got, str):
        return new_claim(cid, q, NOT_RESOLVED, got, **meta)
    b, se, dof, span, verdict, reason = got
    return new_claim(cid, q, verdict, f"{reason} over {span:g} decades of rate", value=b,
                  uncertainty=se, detail=f"{dof} dof; change {fmt_value(b * span, se * span)} "
                  "decades", **meta)

