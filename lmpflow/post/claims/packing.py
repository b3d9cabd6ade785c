"""Claims on Table 12.2's estimates: C1 (p(phi) and C(phi) against mu) and C9
(phi_z - phi_J).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
)
from lmpflow.post.claims.rules import ALPHA, K_SIGMA, ordered_trend, sign_at

PHI_J_ORDER = ("phi_J_unload", "phi_J_p0", "phi_J_energy")
"""phi_J estimators in order of preference (Table 12.2's first)."""
C_J_ORDER = ("C_J_p0_unload_low", "C_J_p0_unload", "C_J_p0", "C_J_at_phi")
"""C_J estimators in order of preference (Table 12.2's first); a comparison uses the first one
available at every mu it compares."""
GAP = (0.056, 0.002)
"""C9's claimed phi_z - phi_J and its tolerance."""


def _best(est: pd.DataFrame, mus: Sequence[float], order: Sequence[str]
          ) -> tuple[str, list[float], list[float]] | None:
    """The first estimator of ``order`` with a value and error at every mu of ``mus``."""
    sub = est.set_index("mu")
    for c in order:
        if c not in sub or f"{c}_err" not in sub or not all(m in sub.index for m in mus):
            continue
        v = [float(sub.loc[m, c]) for m in mus]
        e = [float(sub.loc[m, f"{c}_err"]) for m in mus]
        if np.isfinite(v).all() and np.isfinite(e).all():
            return c, v, e
    return None


def _est_meta(est: pd.DataFrame, n: int, cpu: float | None, rates: str) -> dict[str, Any]:
    return {"n": len(est), "n_unit": "mu (ladder seed means)", "rates": rates, "N": str(n),
            "cpu_s": math.nan if cpu is None else cpu}


def c1_overlap(est: pd.DataFrame, n: int = 1000, cpu_s: float | None = None,
               rates: str = "") -> Claim:
    """C1a: the packings of mu = 0 and 1e-4 overlap (Figure 12.1: "essentially overlapping").

    For each of phi_J, phi_z (the point p = p_z of p(phi)) and C_J, with the first estimator
    of :data:`PHI_J_ORDER` / :data:`C_J_ORDER` available at mu = 0, 1e-4 and 0.1:
    :math:`d = v(0) - v(10^{-4})`, :math:`\\sigma_d = \\sqrt{\\sigma_0^2 + \\sigma_1^2}`.
    Contradicted if any :math:`|d| > 2\\sigma_d`. Holds if every :math:`|d| \\le 2\\sigma_d`
    and every test has power: :math:`2\\sigma_d < |v(0) - v(0.1)|/2` (the band is narrower
    than half the effect of mu = 0.1). Otherwise not resolved. Value: the largest
    :math:`|d|/\\sigma_d` (a z-score, standard error 1).
    """
    cid, q = "C1a", "|v(0) - v(1e-4)| / sigma over phi_J, phi_z, C_J"
    if est is None or est.empty:
        return no_data(cid, q, "chapter_estimates")
    parts, zs, bad, weak = [], [], [], []
    for name, order in (("phi_J", PHI_J_ORDER), ("phi_z", ("phi_z",)), ("C_J", C_J_ORDER)):
        got = _best(est, (0.0, 1e-4, 0.1), order)
        if got is None:
            weak.append(f"{name}: no estimator at mu = 0, 1e-4 and 0.1")
            continue
        c, v, e = got
        d, s = v[0] - v[1], math.hypot(e[0], e[1])
        if not (math.isfinite(d) and math.isfinite(s) and s > 0):
            weak.append(f"{name}: no finite error at mu = 0 and 1e-4")
            continue
        z = abs(d) / s
        zs.append(z)
        parts.append(f"{name} ({c}): {fmt_value(v[0], e[0], 4)} vs {fmt_value(v[1], e[1], 4)}, "
                     f"z = {z:.2f}")
        if z > K_SIGMA:
            bad.append(name)
        elif K_SIGMA * s >= abs(v[0] - v[2]) / 2:
            weak.append(f"{name}: 2 sigma = {K_SIGMA * s:.2g} not below half the mu = 0.1 "
                        f"effect ({abs(v[0] - v[2]) / 2:.2g})")
    meta = _est_meta(est, n, cpu_s, rates)
    zmax = max(zs) if zs else math.nan
    if bad:
        verdict, reason = CONTRADICTED, f"{', '.join(bad)} differ at > {K_SIGMA:g} sigma"
    elif weak:
        verdict, reason = NOT_RESOLVED, "; ".join(weak)
    else:
        verdict, reason = HOLDS, f"all within {K_SIGMA:g} sigma, each test with power"
    return new_claim(cid, q, verdict, reason, value=zmax, uncertainty=1.0,
                  detail="; ".join(parts), **meta)


def c1_looser(est: pd.DataFrame, n: int = 1000, cpu_s: float | None = None,
              rates: str = "") -> Claim:
    """C1b: larger mu jams looser. phi_J (first of :data:`PHI_J_ORDER` available at every mu of
    :data:`MUS`) against mu, :func:`ordered_trend` with direction -1 (falls). Value:
    :math:`\\phi_J(1) - \\phi_J(10^{-4})`."""
    cid, q = "C1b", "phi_J(mu = 1) - phi_J(mu = 1e-4)"
    if est is None or est.empty:
        return no_data(cid, q, "chapter_estimates")
    got = _best(est, MUS, PHI_J_ORDER)
    if got is None:
        return new_claim(cid, q, NOT_RESOLVED, "no phi_J estimator at every mu",
                      **_est_meta(est, n, cpu_s, rates))
    c, v, e = got
    verdict, reason = ordered_trend(v, e, -1)
    return new_claim(cid, f"{q} ({c})", verdict, reason, value=v[-1] - v[0],
                  uncertainty=math.hypot(e[0], e[-1]),
                  detail=", ".join(f"mu {m:g}: {fmt_value(a, b, 4)}" for m, a, b in zip(MUS, v, e)),
                  **_est_meta(est, n, cpu_s, rates))


def c1_coordination(est: pd.DataFrame, n: int = 1000, cpu_s: float | None = None,
                    rates: str = "") -> Claim:
    """C1c: C_J falls as mu rises, towards 4.

    Each step mu_i -> mu_{i+1} of :data:`MUS` uses the first estimator of :data:`C_J_ORDER`
    available at both ends; :math:`d_i = C(\\mu_{i+1}) - C(\\mu_i)`. With
    :math:`C_{max} = C(\\mu = 1)` (first estimator available there):
    contradicted if a step rises at :math:`2\\sigma` or :math:`|C_{max} - 4| > 2\\sigma`;
    holds if every step falls or is within noise, at least one falls at :math:`2\\sigma`,
    and :math:`|C_{max} - 4| \\le 2\\sigma` with power,
    :math:`2\\sigma < (C(10^{-4}) - 4)/2`; otherwise not resolved. Value: :math:`C_{max}`.
    """
    cid, q = "C1c", "C_J at mu = 1 (and steps of C_J against mu)"
    if est is None or est.empty:
        return no_data(cid, q, "chapter_estimates")
    meta = _est_meta(est, n, cpu_s, rates)
    signs, parts = [], []
    for a, b in zip(MUS[:-1], MUS[1:]):
        got = _best(est, (a, b), C_J_ORDER)
        if got is None:
            return new_claim(cid, q, NOT_RESOLVED, f"no C_J estimator at both mu = {a:g} and "
                          f"{b:g}", **meta)
        c, v, e = got
        signs.append(sign_at(v[1] - v[0], math.hypot(*e)))
        parts.append(f"{a:g} -> {b:g} ({c}): {fmt_value(v[0], e[0])} -> {fmt_value(v[1], e[1])}")
    top, low = _best(est, (MUS[-1],), C_J_ORDER), _best(est, (MUS[0],), C_J_ORDER)
    if top is None or low is None:
        return new_claim(cid, q, NOT_RESOLVED, "no C_J at mu = 1 or 1e-4", **meta)
    cmax, smax = top[1][0], top[2][0]
    off = sign_at(cmax - 4.0, smax)
    power = K_SIGMA * smax < (low[1][0] - 4.0) / 2
    detail = "; ".join(parts) + f"; C_J(1) = {fmt_value(cmax, smax)} ({top[0]})"
    if 1 in signs or off != 0:
        why = ("a step rises at 2 sigma" if 1 in signs
               else f"C_J(1) = {cmax:.2f} differs from 4 at > {K_SIGMA:g} sigma")
        return new_claim(cid, q, CONTRADICTED, why, value=cmax, uncertainty=smax,
                      detail=detail, **meta)
    if -1 in signs and power:
        return new_claim(cid, q, HOLDS, f"{signs.count(-1)} of {len(signs)} steps fall at "
                      f"{K_SIGMA:g} sigma, none rises; C_J(1) within {K_SIGMA:g} sigma of 4",
                      value=cmax, uncertainty=smax, detail=detail, **meta)
    why = ("no step falls at 2 sigma" if -1 not in signs else
           f"C_J(1)'s 2 sigma = {K_SIGMA * smax:.2g} too wide to tell 4 from C_J(1e-4)")
    return new_claim(cid, q, NOT_RESOLVED, why, value=cmax, uncertainty=smax, detail=detail,
                  **meta)


def c9_gap(est: pd.DataFrame, n: int = 1000, phi_j: str = "phi_J_unload",
           cpu_s: float | None = None, rates: str = "") -> Claim:
    """C9: :math:`g_\\mu = \\phi_z - \\phi_J = 0.056 \\pm 0.002` for every mu (:data:`GAP`).

    Per mu, :math:`\\sigma_g = \\sqrt{\\sigma_z^2 + \\sigma_J^2}` (errors taken as
    independent). Contradicted if some mu has :math:`|g_\\mu - 0.056| > 0.002 + 2\\sigma_g`
    (outside the claimed band at 2 sigma), or the gaps differ among themselves:
    :math:`\\chi^2 = \\sum (g_\\mu - \\bar g)^2/\\sigma_g^2` above its 95 % quantile with
    m - 1 degrees of freedom (:math:`\\bar g` the weighted mean). Holds if neither, and every
    :math:`\\sigma_g \\le 0.002` (the measurement resolves the band); else not resolved.
    Value: :math:`\\bar g` and its standard error.
    """
    from scipy.stats import chi2

    cid = f"C9 [{phi_j}]"
    q = f"phi_z - phi_J, phi_J = {phi_j}, weighted mean over mu"
    if est is None or est.empty:
        return no_data(cid, q, "chapter_estimates")
    meta = _est_meta(est, n, cpu_s, rates)
    mus = [m for m in (0.0,) + MUS if m in set(est["mu"])]
    sub = est.set_index("mu")
    need = ("phi_z", "phi_z_err", phi_j, f"{phi_j}_err")
    if any(c not in sub for c in need):
        return new_claim(cid, q, NOT_RESOLVED, f"no {phi_j} column", **meta)
    g = np.array([float(sub.loc[m, "phi_z"]) - float(sub.loc[m, phi_j]) for m in mus])
    s = np.array([math.hypot(float(sub.loc[m, "phi_z_err"]), float(sub.loc[m, f"{phi_j}_err"]))
                  for m in mus])
    ok = np.isfinite(g) & np.isfinite(s) & (s > 0)
    missing = [f"{m:g}" for m, k in zip(mus, ok) if not k]
    g, s, mus = g[ok], s[ok], [m for m, k in zip(mus, ok) if k]
    if len(g) == 0:
        return new_claim(cid, q, NOT_RESOLVED, f"no {phi_j} at any mu", **meta)
    w = 1 / s**2
    mean, se = float(np.sum(w * g) / np.sum(w)), float(1 / math.sqrt(np.sum(w)))
    x2 = float(np.sum((g - mean) ** 2 * w))
    crit = float(chi2.ppf(1 - ALPHA, len(g) - 1)) if len(g) > 1 else math.inf
    detail = ", ".join(f"mu {m:g}: {fmt_value(a, b)}" for m, a, b in zip(mus, g, s))
    detail += f"; chi2 = {x2:.1f} on {len(g) - 1} dof (95 % {crit:.1f})"
    outside = [f"{m:g}" for m, a, b in zip(mus, g, s)
               if abs(a - GAP[0]) > GAP[1] + K_SIGMA * b]
    meta["n"] = len(g)
    if outside or x2 > crit:
        whys = []
        if outside:
            whys.append(f"mu = {', '.join(outside)} outside {GAP[0]} +- {GAP[1]} at "
                       f"{K_SIGMA:g} sigma")
        if x2 > crit:
            whys.append("the gaps differ among mu (chi2 above its 95 % quantile)")
        return new_claim(cid, q, CONTRADICTED, "; ".join(whys), value=mean, uncertainty=se,
                      detail=detail, **meta)
    if missing or (s > GAP[1]).any():
        why = (f"no {phi_j} at mu = {', '.join(missing)}" if missing else
               f"sigma_g up to {s.max():.2g} > {GAP[1]}: the band is not resolved")
        return new_claim(cid, q, NOT_RESOLVED, why, value=mean, uncertainty=se, detail=detail,
                      **meta)
    return new_claim(cid, q, HOLDS, f"every mu within the band at {K_SIGMA:g} sigma; no "
                  "difference among mu", value=mean, uncertainty=se, detail=detail, **meta)

