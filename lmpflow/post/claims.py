"""The chapter's claims (issue 28, item 3): one row per claim, its number and a verdict.

Each claim of Section 12.3 is a small pure function of the committed study tables (pandas
DataFrames) that returns a :class:`Claim`: the quantity measured, its value with one standard
error, the number of events or runs behind it, the rates and N, the CPU time of those runs and
a verdict, ``holds``, ``contradicted`` or ``not resolved`` with the reason. Reading the CSV
files is at the edge (:func:`load`); :func:`evaluate` runs every claim on what was read.

Decision rules (the equation of each is in its function's docstring) share five tests:

* a **difference** or a **slope** is decided at two standard errors,
  :math:`|d| > 2\\sigma_d`; an **overlap** is :math:`|d| \\le 2\\sigma_d`, and counts only
  when the test has power (its :math:`2\\sigma_d` below half the effect it is compared with);
* a **trend over ordered values** (against mu) holds when the end points differ at
  :math:`2\\sigma` in the claimed direction and no consecutive step goes the other way at
  :math:`2\\sigma`; it is contradicted when a step or the end points go the other way at
  :math:`2\\sigma`;
* a **ratio of event counts** per window, :math:`\\rho = (t_1/k_1)/(t_2/k_2)`, has the exact
  conditional interval (Clopper-Pearson on :math:`t_1 \\sim \\mathrm{Bin}(t_1+t_2,\\pi)`,
  :math:`\\rho = \\pi k_2 / ((1-\\pi) k_1)`, 95 %): a difference when it excludes 1, "the
  same" when it lies inside :math:`[1/f, f]` with :data:`EQUIVALENCE_FACTOR` f = 2;
* an **equivalence** ("the same", "scales as rate^2") holds when the 2 sigma band lies
  inside a stated margin (a factor 2 for counts and decay rates, 2 +- 0.25 for an exponent)
  and is contradicted when the band misses the margin;
* a **share of events** (undershoots) compared between two sets by Fisher's exact test,
  one-sided, at :data:`ALPHA` = 0.05; a comparison whose most extreme outcome could not reach
  that level says "too few to decide".

A claim whose data are missing says "not resolved: no data"; one that cannot be decided says
why. No verdict comes from a fit that failed: a slope needs two distinct x and a residual
degree of freedom, or the claim is not resolved.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

HOLDS, CONTRADICTED, NOT_RESOLVED = "holds", "contradicted", "not resolved"
VERDICTS = (HOLDS, CONTRADICTED, NOT_RESOLVED)
K_SIGMA = 2.0
"""A difference, slope or mismatch is decided at this many standard errors."""
ALPHA = 0.05
"""Level of the exact tests (counts, shares) and of the 95 % intervals."""
EQUIVALENCE_FACTOR = 2.0
MAX_FAST_FACTOR = 10.0
"""The largest fast factor of a multi-rate window the claims take in place of a full one."""
"""Two per-window event counts or two decay rates are "the same" when their ratio's 95 %
interval lies within [1/f, f]."""
BETA_TOLERANCE = 0.25
"""C6a: an exponent within 2 +- 0.25 is "rate^2" (over Figure 12.3's three decades of rate,
a factor 10^0.75 = 5.6 at the ends, visible on its log axis)."""
MIN_TREND_EVENTS = 5
"""A slope over events needs at least this many (three residual degrees of freedom)."""
SLOW_RATE = 1e-8
"""C4: the chapter's undershoots appear at 1e-8 and 1e-9 only: "slow" is at or below this."""
MUS = (1e-4, 0.1, 1.0)
"""The frictional mus of the chapter's window (Section 12.3.2)."""
PHI_J_ORDER = ("phi_J_unload", "phi_J_p0", "phi_J_energy")
"""phi_J estimators in order of preference (Table 12.2's first)."""
C_J_ORDER = ("C_J_p0_unload_low", "C_J_p0_unload", "C_J_p0", "C_J_at_phi")
"""C_J estimators in order of preference (Table 12.2's first); a comparison uses the first one
available at every mu it compares."""
GAP = (0.056, 0.002)
"""C9's claimed phi_z - phi_J and its tolerance."""
WINDOW_KEY = ["mu", "seed", "n", "rate"]


@dataclass(frozen=True)
class Claim:
    """One row of the claims table.

    Attributes
    ----------
    id, statement : the claim's label (C1a...) and what the chapter says.
    quantity : what was measured, and by which estimator.
    value, uncertainty : the deciding number and its one standard error (nan if none).
    detail : the per-group numbers behind ``value``.
    n, n_unit : how many events, runs or windows it rests on.
    rates, N : strain rates and system sizes of those runs.
    cpu_s : CPU seconds of those runs (nan where the tables do not record it).
    verdict : one of :data:`VERDICTS`.
    reason : why (the test and its outcome; for "not resolved", what is missing).
    """

    id: str
    statement: str
    quantity: str
    value: float
    uncertainty: float
    detail: str
    n: int
    n_unit: str
    rates: str
    N: str
    cpu_s: float
    verdict: str
    reason: str

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict = {self.verdict!r}: allowed {', '.join(VERDICTS)}")


STATEMENTS = {
    "C1a": "p(phi) and C(phi) of mu = 0 and mu = 1e-4 overlap",
    "C1b": "larger mu jams looser (phi_J falls as mu rises)",
    "C1c": "C falls as mu rises, towards 4",
    "C2a": "in the window the E_k/E_p baseline falls as mu rises",
    "C2b": "in the window the number of events falls as mu rises",
    "C3": "events coincide with contact loss (chapter, mu = 0.1: ~150 lost, ~25 gained)",
    "C4a": "undershoots appear only at slow rates (1e-8, 1e-9), mu = 1e-4 and 0.1",
    "C4b": "no undershoots at mu = 1",
    "C5a": "the number of events does not depend on the rate for mu = 0.1 and 1, "
           "and does for mu = 1e-4",
    "C5b": "the peak over the baseline is smaller at larger rates (mu = 0.1, 1)",
    "C6a": "the E_k/E_p baseline scales as rate^2",
    "C6b": "the decay after an event is the same in time for every rate",
    "C7": "undershoots need a large k_t/k_n",
    "C8a": "a larger gamma_n slows the decay",
    "C8b": "a larger gamma_t slows the decay, less than gamma_n",
    "C8c": "mu does not change the decay rate",
    "C9": "phi_z - phi_J = 0.056 +- 0.002 for every mu",
}


def _claim(cid: str, quantity: str, verdict: str, reason: str, *, value: float = math.nan,
           uncertainty: float = math.nan, detail: str = "", n: int = 0, n_unit: str = "runs",
           rates: str = "", N: str = "", cpu_s: float = math.nan,
           statement: str | None = None) -> Claim:
    return Claim(id=cid, statement=statement or STATEMENTS[cid.split(" ")[0]],
                 quantity=quantity, value=float(value), uncertainty=float(uncertainty),
                 detail=detail, n=int(n), n_unit=n_unit, rates=rates, N=N,
                 cpu_s=float(cpu_s), verdict=verdict, reason=reason)


def no_data(cid: str, quantity: str, what: str) -> Claim:
    """The row of a claim whose table is missing: "not resolved: no data (<what>)"."""
    return _claim(cid, quantity, NOT_RESOLVED, f"no data: {what}", n_unit="")


# --------------------------------------------------------------------------- tests


def sign_at(d: float, s: float, k: float = K_SIGMA) -> int:
    """+1 if :math:`d - k s > 0`, -1 if :math:`d + k s < 0`, else 0 (undecided); 0 also
    when d or s is not finite or s is not positive (no error: nothing decided)."""
    if not (np.isfinite(d) and np.isfinite(s) and s > 0):
        return 0
    return 1 if d - k * s > 0 else (-1 if d + k * s < 0 else 0)


def ordered_trend(values: Sequence[float], errs: Sequence[float], direction: int
                  ) -> tuple[str, str]:
    """The trend rule over values ordered by the control variable.

    With :math:`d_i = v_{i+1} - v_i` and :math:`\\sigma_{d_i} = \\sqrt{\\sigma_i^2 +
    \\sigma_{i+1}^2}`, and the end points :math:`D = v_{last} - v_{first}`: holds if
    ``direction`` x D > 2 sigma_D and no step has -direction x d_i > 2 sigma_{d_i};
    contradicted if some step (or D) goes against ``direction`` at 2 sigma; else not resolved.
    Returns (verdict, reason).
    """
    v, e = np.asarray(values, float), np.asarray(errs, float)
    if len(v) < 2:
        return NOT_RESOLVED, f"{len(v)} value(s): a trend needs two"
    if not (np.isfinite(v).all() and np.isfinite(e).all()):
        return NOT_RESOLVED, "a value or its error is missing"
    steps = [sign_at(v[i + 1] - v[i], math.hypot(e[i], e[i + 1])) for i in range(len(v) - 1)]
    ends = sign_at(v[-1] - v[0], math.hypot(e[0], e[-1]))
    word = "falls" if direction < 0 else "rises"
    if ends == -direction or -direction in steps:
        bad = [i for i, s in enumerate(steps) if s == -direction]
        return CONTRADICTED, (f"step {bad[0] + 1} goes the other way at {K_SIGMA:g} sigma"
                              if bad else f"the end points go the other way at {K_SIGMA:g} "
                              "sigma")
    if ends == direction:
        undecided = sum(1 for s in steps if s == 0)
        return HOLDS, (f"{word} end to end at {K_SIGMA:g} sigma; no step against it"
                       + (f" ({undecided} step(s) within noise)" if undecided else ""))
    return NOT_RESOLVED, f"end points within {K_SIGMA:g} sigma of each other"


def count_ratio_ci(t1: int, k1: int, t2: int, k2: int, alpha: float = ALPHA
                   ) -> tuple[float, float, float] | None:
    """(ratio, lo, hi) of the per-window event counts :math:`\\rho = (t_1/k_1)/(t_2/k_2)`.

    Exact conditional interval: given :math:`T = t_1 + t_2`, :math:`t_1 \\sim
    \\mathrm{Bin}(T, \\pi)` with :math:`\\pi = k_1\\rho/(k_1\\rho + k_2)`; the
    Clopper-Pearson interval :math:`[\\pi_{lo}, \\pi_{hi}]` of :math:`\\pi` maps to
    :math:`\\rho = \\pi k_2/((1-\\pi) k_1)`. None when T = 0 (no event: nothing to compare).
    """
    from scipy.stats import beta

    if k1 <= 0 or k2 <= 0:
        raise ValueError(f"windows k1 = {k1}, k2 = {k2}: allowed >= 1")
    tot = t1 + t2
    if tot == 0:
        return None
    lo = 0.0 if t1 == 0 else float(beta.ppf(alpha / 2, t1, tot - t1 + 1))
    hi = 1.0 if t1 == tot else float(beta.ppf(1 - alpha / 2, t1 + 1, tot - t1))

    def rho(p: float) -> float:
        return math.inf if p >= 1 else p * k2 / ((1 - p) * k1)

    ratio = math.inf if t2 == 0 else (t1 / k1) / (t2 / k2)
    return ratio, rho(lo), rho(hi)


def share_greater(a: int, na: int, b: int, nb: int) -> tuple[float, float]:
    """(p, p_min): Fisher's exact one-sided p that the share a/na exceeds b/nb, and the
    smallest p these sample sizes allow, :math:`1/\\binom{n_a+n_b}{n_a}` (all of set a, none
    of set b); p_min >= :data:`ALPHA` means too few to decide."""
    from scipy.stats import fisher_exact

    if na <= 0 or nb <= 0:
        return 1.0, 1.0
    p = float(fisher_exact([[a, na - a], [b, nb - b]], alternative="greater")[1])
    return p, 1.0 / math.comb(na + nb, na)


def share_se(k: int, n: int) -> float:
    """Standard error of a share k/n, from the Laplace estimate :math:`\\tilde s =
    (k+1)/(n+2)`: :math:`\\sqrt{\\tilde s(1-\\tilde s)/(n+2)}` (not zero at k = 0 or n)."""
    t = (k + 1) / (n + 2)
    return math.sqrt(t * (1 - t) / (n + 2))


def slope(x: Any, y: Any, groups: Any = None) -> tuple[float, float, int] | None:
    """(b, se, dof) of the least-squares slope of y on x, with one intercept per group.

    :math:`y_{ij} = a_j + b x_{ij} + e`: x and y are centred within each group, then
    :math:`b = \\sum x y / \\sum x^2`, :math:`se^2 = s^2/\\sum x^2`,
    :math:`s^2 = \\sum r^2/(n - g - 1)`. None when fewer than two distinct x within some
    group or no residual degree of freedom: no verdict comes from such a fit.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    g = np.zeros(len(x)) if groups is None else np.asarray(pd.factorize(np.asarray(groups))[0])
    ok = np.isfinite(x) & np.isfinite(y)
    x, y, g = x[ok], y[ok], g[ok]
    xc, yc = x.copy(), y.copy()
    for j in np.unique(g):
        m = g == j
        xc[m] -= x[m].mean()
        yc[m] -= y[m].mean()
    sxx = float(np.sum(xc**2))
    dof = len(x) - len(np.unique(g)) - 1
    if sxx <= 0 or dof < 1:
        return None
    b = float(np.sum(xc * yc) / sxx)
    s2 = float(np.sum((yc - b * xc) ** 2)) / dof
    return b, math.sqrt(s2 / sxx), dof


def _fmt(v: float, e: float | None = None, digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    s = f"{v:.{digits}g}"
    return s if e is None or not np.isfinite(e) else f"{s} ± {e:.2g}"


def _rates(values: Any) -> str:
    r = sorted({float(v) for v in values if np.isfinite(float(v))})
    return ", ".join(f"{v:g}" for v in r)


# ------------------------------------------------------------ Table 12.2 estimates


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
        parts.append(f"{name} ({c}): {_fmt(v[0], e[0], 4)} vs {_fmt(v[1], e[1], 4)}, "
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
    return _claim(cid, q, verdict, reason, value=zmax, uncertainty=1.0,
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
        return _claim(cid, q, NOT_RESOLVED, "no phi_J estimator at every mu",
                      **_est_meta(est, n, cpu_s, rates))
    c, v, e = got
    verdict, reason = ordered_trend(v, e, -1)
    return _claim(cid, f"{q} ({c})", verdict, reason, value=v[-1] - v[0],
                  uncertainty=math.hypot(e[0], e[-1]),
                  detail=", ".join(f"mu {m:g}: {_fmt(a, b, 4)}" for m, a, b in zip(MUS, v, e)),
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
            return _claim(cid, q, NOT_RESOLVED, f"no C_J estimator at both mu = {a:g} and "
                          f"{b:g}", **meta)
        c, v, e = got
        signs.append(sign_at(v[1] - v[0], math.hypot(*e)))
        parts.append(f"{a:g} -> {b:g} ({c}): {_fmt(v[0], e[0])} -> {_fmt(v[1], e[1])}")
    top, low = _best(est, (MUS[-1],), C_J_ORDER), _best(est, (MUS[0],), C_J_ORDER)
    if top is None or low is None:
        return _claim(cid, q, NOT_RESOLVED, "no C_J at mu = 1 or 1e-4", **meta)
    cmax, smax = top[1][0], top[2][0]
    off = sign_at(cmax - 4.0, smax)
    power = K_SIGMA * smax < (low[1][0] - 4.0) / 2
    detail = "; ".join(parts) + f"; C_J(1) = {_fmt(cmax, smax)} ({top[0]})"
    if 1 in signs or off != 0:
        why = ("a step rises at 2 sigma" if 1 in signs
               else f"C_J(1) = {cmax:.2f} differs from 4 at > {K_SIGMA:g} sigma")
        return _claim(cid, q, CONTRADICTED, why, value=cmax, uncertainty=smax,
                      detail=detail, **meta)
    if -1 in signs and power:
        return _claim(cid, q, HOLDS, f"{signs.count(-1)} of {len(signs)} steps fall at "
                      f"{K_SIGMA:g} sigma, none rises; C_J(1) within {K_SIGMA:g} sigma of 4",
                      value=cmax, uncertainty=smax, detail=detail, **meta)
    why = ("no step falls at 2 sigma" if -1 not in signs else
           f"C_J(1)'s 2 sigma = {K_SIGMA * smax:.2g} too wide to tell 4 from C_J(1e-4)")
    return _claim(cid, q, NOT_RESOLVED, why, value=cmax, uncertainty=smax, detail=detail,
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
        return _claim(cid, q, NOT_RESOLVED, f"no {phi_j} column", **meta)
    g = np.array([float(sub.loc[m, "phi_z"]) - float(sub.loc[m, phi_j]) for m in mus])
    s = np.array([math.hypot(float(sub.loc[m, "phi_z_err"]), float(sub.loc[m, f"{phi_j}_err"]))
                  for m in mus])
    ok = np.isfinite(g) & np.isfinite(s) & (s > 0)
    missing = [f"{m:g}" for m, k in zip(mus, ok) if not k]
    g, s, mus = g[ok], s[ok], [m for m, k in zip(mus, ok) if k]
    if len(g) == 0:
        return _claim(cid, q, NOT_RESOLVED, f"no {phi_j} at any mu", **meta)
    w = 1 / s**2
    mean, se = float(np.sum(w * g) / np.sum(w)), float(1 / math.sqrt(np.sum(w)))
    x2 = float(np.sum((g - mean) ** 2 * w))
    crit = float(chi2.ppf(1 - ALPHA, len(g) - 1)) if len(g) > 1 else math.inf
    detail = ", ".join(f"mu {m:g}: {_fmt(a, b)}" for m, a, b in zip(mus, g, s))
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
        return _claim(cid, q, CONTRADICTED, "; ".join(whys), value=mean, uncertainty=se,
                      detail=detail, **meta)
    if missing or (s > GAP[1]).any():
        why = (f"no {phi_j} at mu = {', '.join(missing)}" if missing else
               f"sigma_g up to {s.max():.2g} > {GAP[1]}: the band is not resolved")
        return _claim(cid, q, NOT_RESOLVED, why, value=mean, uncertainty=se, detail=detail,
                      **meta)
    return _claim(cid, q, HOLDS, f"every mu within the band at {K_SIGMA:g} sigma; no "
                  "difference among mu", value=mean, uncertainty=se, detail=detail, **meta)


# -------------------------------------------------------------- window tables


def _truthy(x: Any) -> bool:
    if isinstance(x, str):
        return x.strip().lower() in ("true", "1", "yes")
    return bool(x) and not (isinstance(x, float) and math.isnan(x))


def usable_windows(windows: pd.DataFrame) -> pd.DataFrame:
    """One window per (mu, seed, n, rate): the full window if there is one, else the
    multi-rate window with the smallest fast_factor whose own check passed (``check_ok``)
    and which is at most :data:`MAX_FAST_FACTOR` (the factor the validation front found
    every event at; at 100x the check passed on a window that missed both events of
    mu = 1e-4, benchmarks/multirate/front.md); other multi-rate windows are never used."""
    if windows is None or windows.empty:
        return pd.DataFrame(columns=[*WINDOW_KEY, "method", "fast_factor", "n_events"])
    w = windows.reset_index(drop=True)
    w["fast_factor"] = pd.to_numeric(w.get("fast_factor"), errors="coerce").fillna(1.0)
    full = w["method"].astype(str) == "full"
    ok = w["check_ok"].map(_truthy) if "check_ok" in w else pd.Series(False, index=w.index)
    w = w.assign(_rank=(~full).astype(int))[full | (ok & (w["fast_factor"] <= MAX_FAST_FACTOR))]
    w = w.sort_values(["_rank", "fast_factor"]).drop_duplicates(WINDOW_KEY, keep="first")
    return w.drop(columns="_rank").reset_index(drop=True)


def window_events(windows: pd.DataFrame, events: pd.DataFrame) -> pd.DataFrame:
    """The events of the :func:`usable_windows` (no physical event counted twice) that were
    simulated at the window's rate (``at_target``; an event of a multi-rate window's fast
    part is not an event at its rate)."""
    w = usable_windows(windows)
    if events is None or events.empty or w.empty:
        return pd.DataFrame(columns=[*WINDOW_KEY, "method", "fast_factor"])
    ev = events.reset_index(drop=True)
    if "at_target" in ev:
        ev = ev[ev["at_target"].map(_truthy)].reset_index(drop=True)
    ev["fast_factor"] = pd.to_numeric(ev.get("fast_factor"), errors="coerce").fillna(1.0)
    key = [*WINDOW_KEY, "method", "fast_factor"]
    return ev.merge(w[key], on=key, how="inner")


def counted_windows(windows: pd.DataFrame, events: pd.DataFrame | None) -> pd.DataFrame:
    """The :func:`usable_windows` with ``n_events`` recounted from ``events`` (those
    :func:`window_events` keeps, simulated at the window's rate) when an events table is
    given; the windows' own count otherwise."""
    w = usable_windows(windows)
    if events is None or w.empty:
        return w
    ev = window_events(windows, events)
    key = [*WINDOW_KEY, "method", "fast_factor"]
    n = ev.groupby(key).size().rename("_n").reset_index() if len(ev) else \
        pd.DataFrame(columns=[*key, "_n"])
    w = w.merge(n, on=key, how="left")
    return w.assign(n_events=w["_n"].fillna(0).astype(int)).drop(columns="_n")


def _one_size(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the size with the most rows (ties: the smaller N)."""
    if df.empty:
        return df
    counts = df["n"].value_counts()
    best = min(counts.index[counts == counts.max()])
    return df[df["n"] == best]


def _cpu(df: pd.DataFrame) -> float:
    return float(pd.to_numeric(df["cpu_s"], errors="coerce").sum()) if "cpu_s" in df else \
        math.nan


def _windows_meta(w: pd.DataFrame) -> dict[str, Any]:
    methods = sorted(set(w["method"].astype(str))) if "method" in w and len(w) else []
    return {"rates": _rates(w["rate"]) if len(w) else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(w["n"]))) if len(w) else "",
            "cpu_s": _cpu(w), "n_unit": "windows (" + "/".join(methods) + ")"}


def _pick_rate(w: pd.DataFrame, mus: Sequence[float], min_windows: int) -> float | None:
    """The slowest rate at which at least two mus of ``mus`` have ``min_windows`` windows."""
    for r in sorted(set(w["rate"])):
        at = w[w["rate"] == r]
        if sum(int((at["mu"] == m).sum() >= min_windows) for m in mus) >= 2:
            return float(r)
    return None


def c2_baseline(windows: pd.DataFrame) -> Claim:
    """C2a: the window's E_k/E_p baseline falls as mu rises.

    At the slowest rate (and the most common N) where at least two mus of :data:`MUS` have two
    usable windows (:func:`usable_windows`): per mu, the mean over seeds of
    :math:`y = \\log_{10}` (baseline median) and its standard error :math:`sd/\\sqrt{k}`;
    :func:`ordered_trend` with direction -1. Value: :math:`y(\\mu_{max}) - y(\\mu_{min})`
    (decades).
    """
    cid, q = "C2a", "log10 baseline(mu_max) - log10 baseline(mu_min), seed means"
    w = _one_size(usable_windows(windows))
    if w.empty:
        return no_data(cid, q, "benchmarks/multirate/front_windows.csv")
    rate = _pick_rate(w, MUS, 2)
    if rate is None:
        return _claim(cid, q, NOT_RESOLVED, "fewer than two mus with two windows at one "
                      "rate", n=len(w), **_windows_meta(w))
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
    return _claim(cid, q, verdict, reason, value=v[-1] - v[0] if v else math.nan,
                  uncertainty=math.hypot(e[0], e[-1]) if e else math.nan,
                  detail=", ".join(f"mu {m:g}: {_fmt(a, b)}" for m, a, b in zip(mus, v, e)),
                  n=len(at), **_windows_meta(at))


def counts_decidable(total: int, k1: int, k2: int, equivalence: bool = False) -> bool:
    """Whether ``total`` events over k1 and k2 windows could decide at all: some split
    :math:`t_1 + t_2 = T` gives a ratio interval (:func:`count_ratio_ci`) that excludes 1
    (the extreme splits are the most decisive) or, with ``equivalence``, the split in
    proportion to the windows gives one within [1/f, f]. False means "too few to decide"."""
    for t1 in (0, total):
        ci = count_ratio_ci(t1, k1, total - t1, k2)
        if ci is not None and (ci[1] > 1 or ci[2] < 1):
            return True
    if equivalence and total > 0:
        t1 = round(total * k1 / (k1 + k2))
        ci = count_ratio_ci(t1, k1, total - t1, k2)
        return ci is not None and ci[1] >= 1 / EQUIVALENCE_FACTOR and \
            ci[2] <= EQUIVALENCE_FACTOR
    return False


def _count_compare(t1: int, k1: int, t2: int, k2: int) -> tuple[int, int, str]:
    """(differs, same, text): differs = +1/-1 if the per-window count ratio's 95 % interval
    lies above/below 1, same = 1 if it lies within [1/f, f] (:data:`EQUIVALENCE_FACTOR`)."""
    ci = count_ratio_ci(t1, k1, t2, k2)
    if ci is None:
        return 0, 0, "no events"
    r, lo, hi = ci
    differs = 1 if lo > 1 else (-1 if hi < 1 else 0)
    same = int(lo >= 1 / EQUIVALENCE_FACTOR and hi <= EQUIVALENCE_FACTOR)
    return differs, same, f"ratio {r:.3g} [{lo:.3g}, {hi:.3g}]"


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
    w = _one_size(counted_windows(windows, events))
    if w.empty:
        return no_data(cid, q, "benchmarks/multirate/front_windows.csv")
    rate = _pick_rate(w, MUS, 2)
    if rate is None:
        return _claim(cid, q, NOT_RESOLVED, "fewer than two mus with two windows at one "
                      "rate", n=len(w), **_windows_meta(w))
    at = w[(w["rate"] == rate) & w["mu"].isin(MUS)]
    cnt = {m: (int(pd.to_numeric(g["n_events"]).sum()), len(g)) for m, g in at.groupby("mu")
           if len(g) >= 2}
    mus = sorted(cnt)
    steps = [_count_compare(*cnt[b], *cnt[a]) for a, b in zip(mus[:-1], mus[1:])]
    d_end, _, end_txt = _count_compare(*cnt[mus[-1]], *cnt[mus[0]])
    total = sum(t for t, _ in cnt.values())
    ci = count_ratio_ci(*cnt[mus[-1]], *cnt[mus[0]])
    detail = ", ".join(f"mu {m:g}: {cnt[m][0]} in {cnt[m][1]}" for m in mus)
    detail += f"; end points {end_txt}"
    meta = _windows_meta(at)
    if d_end == 1 or any(s[0] == 1 for s in steps):
        verdict, reason = CONTRADICTED, "more events at larger mu (95 % interval above 1)"
    elif d_end == -1:
        verdict, reason = HOLDS, "fewer events at larger mu (end-point interval below 1)"
    else:
        few = not counts_decidable(cnt[mus[-1]][0] + cnt[mus[0]][0], cnt[mus[-1]][1],
                                   cnt[mus[0]][1])
        verdict, reason = NOT_RESOLVED, (f"{total} events: too few to decide" if few
                                         else "end-point interval contains 1")
    return _claim(cid, q, verdict, reason, value=ci[0] if ci else math.nan, detail=detail,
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
    meta: dict[str, Any] = {**_windows_meta(used), "n_unit": "events"}
    big = ev[ev["mu"] == 0.1]
    detail = f"{k} of {m} events lose more than they gain"
    if len(big) and "peak_over_baseline" in big:
        top = big.loc[pd.to_numeric(big["peak_over_baseline"], errors="coerce").idxmax()]
        detail += (f"; largest mu = 0.1 event (rate {float(top['rate']):g}, N "
                   f"{int(top['n'])}): {int(top['lost'])} lost, {int(top['gained'])} gained")
    if m == 0:
        return _claim(cid, q, NOT_RESOLVED, "no event with lost != gained", detail=detail,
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
    return _claim(cid, q, verdict, reason, value=share, uncertainty=se, detail=detail, n=m,
                  **meta)


def _undershoots(ev: pd.DataFrame) -> tuple[int, int]:
    u = ev["undershoot"].map(_truthy)
    return int(u.sum()), len(u)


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
    a, na = _undershoots(slow)
    b, nb = _undershoots(fast)
    meta = _events_meta(windows, ev)
    del meta["n"]
    detail = f"slow: {a} of {na}; fast: {b} of {nb}"
    if na == 0:
        return _claim(cid, q, NOT_RESOLVED, f"no run at {SLOW_RATE:g} or slower",
                      detail=detail, n=na + nb, **meta)
    if nb == 0:
        return _claim(cid, q, NOT_RESOLVED, "no event at a fast rate", detail=detail,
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
    return _claim(cid, q, verdict, reason, value=diff, uncertainty=se, detail=detail,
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
    a, na = _undershoots(one)
    b, nb = _undershoots(low)
    meta = _events_meta(windows, ev)
    del meta["n"]
    detail = f"mu = 1: {a} of {na}; mu < 1: {b} of {nb}"
    if na == 0 or nb == 0:
        return _claim(cid, q, NOT_RESOLVED, f"no event at {SLOW_RATE:g} or slower at "
                      + ("mu = 1" if na == 0 else "mu < 1"), detail=detail, n=na + nb, **meta)
    return _shares_claim(cid, q, (a, na), (b, nb), -1,
                         ("fewer at mu = 1", "more at mu = 1"), detail, meta)


def c5_count(windows: pd.DataFrame, mu: float, events: pd.DataFrame | None = None
             ) -> Claim:
    """C5a at one mu: the number of events against the rate (independent for mu = 0.1 and 1,
    dependent for mu = 1e-4).

    Usable windows of this mu (most common N; counts as in :func:`counted_windows`);
    per-window count ratio between the slowest and
    the fastest rate, :math:`\\rho = (t_s/k_s)/(t_f/k_f)` with its exact 95 % interval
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
    w = _one_size(counted_windows(windows, events))
    w = w[w["mu"] == mu] if not w.empty else w
    if w.empty:
        return no_data(cid, q, f"no usable window at mu = {mu:g}")
    rates = sorted(set(w["rate"]))
    meta: dict[str, Any] = {**_windows_meta(w), "n": len(w)}
    if len(rates) < 2:
        return _claim(cid, q, NOT_RESOLVED, f"one rate only ({rates[0]:g})", **meta)
    s, f = w[w["rate"] == rates[0]], w[w["rate"] == rates[-1]]
    ts, tf = int(pd.to_numeric(s["n_events"]).sum()), int(pd.to_numeric(f["n_events"]).sum())
    differs, same, txt = _count_compare(ts, len(s), tf, len(f))
    ci = count_ratio_ci(ts, len(s), tf, len(f))
    detail = (f"rate {rates[0]:g}: {ts} in {len(s)}; rate {rates[-1]:g}: {tf} in {len(f)}; "
              f"{txt}")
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
    return _claim(cid, q, verdict, reason, value=ci[0] if ci else math.nan, detail=detail,
                  statement=STATEMENTS["C5a"], **meta)


def _event_slope(ev: pd.DataFrame, column: str, xcol: str, group: str
                 ) -> tuple[float, float, int] | None:
    y = np.log10(pd.to_numeric(ev[column], errors="coerce").to_numpy(float))
    x = np.log10(pd.to_numeric(ev[xcol], errors="coerce").to_numpy(float))
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < MIN_TREND_EVENTS:
        return None
    return slope(x[ok], y[ok], ev[group].to_numpy()[ok])


def _events_meta(windows: pd.DataFrame, ev: pd.DataFrame) -> dict[str, Any]:
    used = usable_windows(windows).merge(ev[WINDOW_KEY].drop_duplicates(), on=WINDOW_KEY)
    return {"rates": _rates(ev["rate"]) if len(ev) else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(ev["n"]))) if len(ev) else "",
            "cpu_s": _cpu(used), "n_unit": "events", "n": len(ev)}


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
    meta = _events_meta(windows, ev)
    fit = _event_slope(ev, "peak_over_baseline", "rate", "mu") if len(ev) else None
    if fit is None:
        return _claim(cid, q, NOT_RESOLVED, f"{len(ev)} events over {ev['rate'].nunique()} "
                      "rate(s): too few for a slope", **meta)
    b, se, dof = fit
    sgn = sign_at(b, se)
    verdict = {-1: HOLDS, 1: CONTRADICTED, 0: NOT_RESOLVED}[sgn]
    reason = (f"slope {'below' if sgn < 0 else 'above'} 0 at {K_SIGMA:g} se" if sgn
              else f"slope within {K_SIGMA:g} se of 0")
    return _claim(cid, q, verdict, reason, value=b, uncertainty=se, detail=f"{dof} dof",
                  **meta)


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
        return _claim(cid, q, NOT_RESOLVED, "no beta with an error", **meta)
    b, e, mus = b[ok], e[ok], mus[ok]
    w = 1 / e**2
    mean, se = float(np.sum(w * b) / np.sum(w)), float(1 / math.sqrt(np.sum(w)))
    detail = ", ".join(f"mu {m:g}: {_fmt(x, s)}" for m, x, s in zip(mus, b, e))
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
    return _claim(cid, q, verdict, reason, value=mean, uncertainty=se, detail=detail, **meta)


def beta_from_windows(windows: pd.DataFrame) -> pd.DataFrame:
    """Per mu, the slope of :math:`\\log_{10}` (baseline median) on
    :math:`\\log_{10}` rate over the usable windows (most common N), :func:`slope`; mus
    whose fit is impossible are left out."""
    w = _one_size(usable_windows(windows))
    rows = []
    for m, g in w.groupby("mu"):
        fit = slope(np.log10(g["rate"].astype(float)),
                    np.log10(pd.to_numeric(g["baseline_median"], errors="coerce")))
        if fit is not None:
            rows.append({"mu": m, "beta": fit[0], "beta_err": fit[1], "n_rates":
                         g["rate"].nunique()})
    return pd.DataFrame(rows, columns=["mu", "beta", "beta_err", "n_rates"])


def equivalence(change: float, se: float, margin: float) -> tuple[str, str]:
    """Verdict of "the same": a change ``change`` ± ``se`` (log10 units) against the margin
    ``margin``: holds if :math:`|c| + 2se < m` (the band inside the margin), contradicted if
    :math:`|c| - 2se > m` (the band outside it), else not resolved. A non-finite change or
    an error that is not positive decides nothing."""
    if not (math.isfinite(change) and math.isfinite(se) and se > 0):
        return NOT_RESOLVED, "no finite error: nothing decided"
    if abs(change) + K_SIGMA * se < margin:
        return HOLDS, f"change within a factor {10 ** margin:g} at {K_SIGMA:g} se"
    if abs(change) - K_SIGMA * se > margin:
        return CONTRADICTED, f"change beyond a factor {10 ** margin:g} at {K_SIGMA:g} se"
    return NOT_RESOLVED, f"the {K_SIGMA:g} se band straddles a factor {10 ** margin:g}"


def _decay_equivalence(ev: pd.DataFrame, xcol: str, group: str
                       ) -> tuple[float, float, int, float, str, str] | str:
    """The decay rate "the same" against ``xcol`` (one intercept per ``group``): the slope
    b ± se of log10 decay rate on log10 x, its dof, the span S of x in decades and the
    :func:`equivalence` verdict of the change bS ± seS within a factor
    :data:`EQUIVALENCE_FACTOR`; or the reason no slope can be fitted."""
    fit = _event_slope(ev, "decay_rate", xcol, group) if len(ev) else None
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
    meta = _events_meta(windows, ev)
    got = _decay_equivalence(ev, "rate", "mu")
    if isinstance(got, str):
        return _claim(cid, q, NOT_RESOLVED, got, **meta)
    b, se, dof, span, verdict, reason = got
    return _claim(cid, q, verdict, f"{reason} over {span:g} decades of rate", value=b,
                  uncertainty=se, detail=f"{dof} dof; change {_fmt(b * span, se * span)} "
                  "decades", **meta)


def c7_kt(events: pd.DataFrame | None, large: float = 0.5) -> Claim:
    """C7: undershoots need a large k_t/k_n. Events with columns kt_over_kn, undershoot:
    the share with an undershoot at k_t/k_n >= ``large`` against below it, Fisher's exact
    one-sided test as in :func:`c4_rate`. Value: large share minus small share."""
    cid, q = "C7", f"share of events with an undershoot, k_t/k_n >= {large:g} minus below"
    if events is None or events.empty:
        return no_data(cid, q, "no committed k_t study results")
    big = events[events["kt_over_kn"] >= large]
    small = events[events["kt_over_kn"] < large]
    a, na = _undershoots(big)
    b, nb = _undershoots(small)
    meta: dict[str, Any] = {"rates": _rates(events["rate"]) if "rate" in events else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(events["n"]))) if "n" in events
            else "", "cpu_s": _cpu(events), "n_unit": "events", "n": na + nb}
    detail = f"large: {a} of {na}; small: {b} of {nb}"
    if na == 0 or nb == 0:
        return _claim(cid, q, NOT_RESOLVED, "events on one side of the split only",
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
    return _claim(cid, q, verdict, reason, value=diff, detail=detail, **meta)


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
        return _claim(cid, q, NOT_RESOLVED, f"{n} events: too few to decide", value=b,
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
    return _claim(cid, q, verdict, reason, value=b, uncertainty=e, detail=detail, **meta)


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
        return _claim(cid, q, NOT_RESOLVED, f"{n} events: too few to decide", value=bt,
                      uncertainty=et, **meta)
    s_t, s_d = sign_at(bt, et), sign_at(bt - bn, math.hypot(et, en))
    if s_t == 1 or s_d == -1:
        verdict, reason = CONTRADICTED, ("gamma_t speeds the decay" if s_t == 1
                                         else "gamma_t slows it more than gamma_n")
    elif s_t == -1 and s_d == 1:
        verdict, reason = HOLDS, "slows the decay, less than gamma_n"
    else:
        verdict, reason = NOT_RESOLVED, "b_t or b_t - b_n within 2 sigma of 0"
    return _claim(cid, q, verdict, reason, value=bt, uncertainty=et,
                  detail=f"b_n = {_fmt(bn, en)}", **meta)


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
    meta = _events_meta(windows, ev)
    got = _decay_equivalence(ev, "mu", "rate")
    if isinstance(got, str):
        return _claim(cid, q, NOT_RESOLVED, got, **meta)
    b, se, dof, span, verdict, reason = got
    return _claim(cid, q, verdict, reason, value=b * span, uncertainty=se * span,
                  detail=f"b = {_fmt(b, se)} per decade of mu, {dof} dof", **meta)


# ------------------------------------------------------------------- the table


@dataclass
class Data:
    """The tables the claims read; None where the file is absent."""

    estimates: pd.DataFrame | None = None
    estimates_n4096: pd.DataFrame | None = None
    ladder_means: pd.DataFrame | None = None
    viscosity_trend: pd.DataFrame | None = None
    viscosity_events: pd.DataFrame | None = None
    gamma_t_trend: pd.DataFrame | None = None
    windows: pd.DataFrame | None = None
    events: pd.DataFrame | None = None
    ratedrop: pd.DataFrame | None = None
    beta: pd.DataFrame | None = None
    kt_events: pd.DataFrame | None = None


FILES = {
    "estimates": "convergence/chapter_estimates.csv",
    "estimates_n4096": "convergence/chapter_estimates_n4096.csv",
    "ladder_means": "convergence/ladder_means.csv",
    "viscosity_trend": "viscosity/trend.csv",
    "viscosity_events": "viscosity/events.csv",
    "gamma_t_trend": "viscosity/trend_gamma_t.csv",
    "windows": "multirate/front_windows.csv",
    "events": "multirate/front_events.csv",
    "ratedrop": "ratedrop/ratedrop.csv",
    "beta": "ratedrop/beta.csv",
    "kt_events": "kt/events.csv",
}
"""Where each table is, relative to the data folder (``benchmarks/``)."""
VISCOSITY_SETUP = ("500", "1e-05")
"""The viscosity sweep's (N, window rate) (inputs/sweeps/viscosity_claim.toml on the default
scene); its CSVs do not record them."""


def load(folder: str | Path) -> Data:
    """Read every table of :data:`FILES` under ``folder`` that exists (the edge)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"data folder {folder} does not exist (expected the "
                                "benchmarks/ folder holding convergence/, viscosity/, ...)")
    got: dict[str, pd.DataFrame] = {}
    for key, rel in FILES.items():
        p = folder / rel
        if p.is_file():
            got[key] = pd.read_csv(p)
    return Data(**got)


@dataclass(frozen=True)
class LadderProtocol:
    """Which ladder rows the chapter estimate is extrapolated from (the caller passes
    :data:`lmpflow.bench.convergence.FIT_MAX_RATE` and ``SLOW_SETTING``: post sits below
    bench and does not import it)."""

    max_rate: float
    slow_setting: str


def ladder_cost(means: pd.DataFrame | None, n: int, ladder: LadderProtocol | None
                ) -> tuple[float | None, str]:
    """(CPU seconds, rates) of the ladder runs behind the chapter estimate at size ``n``:
    loading and unloading of the ``ladder`` rows at rate <= ``ladder.max_rate`` plus the
    unloading of the slowly unloaded rows, each the per-seed mean times the seeds. (None, "")
    without the table or the protocol."""
    if means is None or means.empty or ladder is None:
        return None, ""
    m = means[(means["n"] == n) & (means["rate"] <= ladder.max_rate)]
    lad, slow = m[m["setting"] == "ladder"], m[m["setting"] == ladder.slow_setting]
    cpu = float((lad["cpu_seconds"] * lad["seeds"]).sum()
                + (lad["unload_cpu_seconds"].fillna(0) * lad["seeds"]).sum()
                + (slow["unload_cpu_seconds"].fillna(0) * slow["seeds"]).sum())
    return cpu, _rates(lad["rate"])


def _size_cost(data: Data, n: int, ladder: LadderProtocol | None
               ) -> tuple[float | None, str]:
    """CPU and rates behind the chapter estimate at size n (N = 4096's adds the N = 1000
    ladder it is shifted from, :func:`lmpflow.bench.convergence.chapter_estimates_at`)."""
    cpu, rates = ladder_cost(data.ladder_means, n, ladder)
    if n != 1000 and cpu is not None:
        cpu1, rates1 = ladder_cost(data.ladder_means, 1000, ladder)
        cpu = None if cpu is None or cpu1 is None else cpu + cpu1
        rates = f"{rates} (+ N = 1000 at {rates1})"
    return cpu, rates


def _sized(c: Claim, n: int) -> Claim:
    return c if n == 1000 else replace(c, id=f"{c.id} (N = {n})")


def evaluate(data: Data, ladder: LadderProtocol | None = None) -> list[Claim]:
    """Every claim on ``data``, in the order of :data:`STATEMENTS`; ``ladder`` says which
    ladder rows the chapter estimates' CPU time sums (without it: not given)."""
    out: list[Claim] = []
    sizes = ((1000, data.estimates, "estimates"), (4096, data.estimates_n4096,
                                                   "estimates_n4096"))
    for fn in (c1_overlap, c1_looser, c1_coordination):
        for n, est, key in sizes:
            cpu, rates = _size_cost(data, n, ladder)
            c = fn(est if est is not None else pd.DataFrame(), n, cpu_s=cpu, rates=rates)
            out.append(_sized(c if est is not None else no_data(c.id, c.quantity, FILES[key]),
                              n))
    w, ev = data.windows, data.events
    empty = pd.DataFrame()
    out += [c2_baseline(w if w is not None else empty),
            c2_events(w if w is not None else empty, ev)]
    evs = ev if ev is not None else empty
    ws = w if w is not None else empty
    out += [c3_contact_loss(ws, evs), c4_rate(ws, evs), c4_mu1(ws, evs)]
    out += [c5_count(ws, m, ev) for m in MUS]
    out.append(c5_peak(ws, evs))
    rd = data.ratedrop
    rd_cpu = _cpu(rd) if rd is not None else None
    rd_meta = {"rates": _rates(rd["rate"]) if rd is not None else "",
               "N": ", ".join(str(int(x)) for x in sorted(set(rd["n"]))) if rd is not None
               else ""}
    if data.beta is not None:
        out.append(c6_beta(data.beta, "ratedrop/beta.csv", cpu_s=rd_cpu, **rd_meta))
    elif w is not None and not usable_windows(w).empty:
        bw = _one_size(usable_windows(w))
        out.append(c6_beta(beta_from_windows(w), "front_windows.csv", cpu_s=_cpu(bw),
                           rates=_rates(bw["rate"]), N=str(int(bw["n"].iloc[0]))))
    else:
        out.append(no_data("C6a [ratedrop/beta.csv]", "exponent beta of baseline ~ rate^beta",
                           "benchmarks/ratedrop/beta.csv"))
    if data.estimates is not None and "ek_ep_beta" in data.estimates:
        est = data.estimates.rename(columns={"ek_ep_beta": "beta",
                                             "ek_ep_beta_err": "beta_err"})
        lm = data.ladder_means  # the loadings of every ladder rung (its E_k/E_p fit)
        lad = None if lm is None else lm[(lm["n"] == 1000) & (lm["setting"] == "ladder")]
        cpu = None if lad is None else float((lad["cpu_seconds"] * lad["seeds"]).sum())
        rates = "" if lad is None else _rates(lad["load_rate"])
        out.append(c6_beta(est, "E_k/E_p at p_z after loading, ladder", cpu_s=cpu,
                           rates=rates, N="1000"))
    out.append(c6_decay(ws, evs))
    out.append(c7_kt(data.kt_events))
    for reading in ("fixed", "scaled"):  # the viscosity CSVs record no CPU time
        out.append(c8_gamma(data.viscosity_trend, reading, N=VISCOSITY_SETUP[0],
                            rates=VISCOSITY_SETUP[1]))
    out.append(c8_gamma_t(data.gamma_t_trend, data.viscosity_trend))
    out.append(c8_mu(ws, evs))
    for n, est, key in sizes:
        cpu, rates = _size_cost(data, n, ladder)
        for phi_j in (("phi_J_unload", "phi_J_energy") if n == 1000 else ("phi_J_unload",)):
            if est is None:
                c = no_data(f"C9 [{phi_j}]", "phi_z - phi_J", FILES[key])
            else:
                c = c9_gap(est, n, phi_j, cpu_s=cpu, rates=rates)
            out.append(_sized(c, n))
    return out


def table(claims: Sequence[Claim]) -> pd.DataFrame:
    """The claims as a DataFrame (one row each, the :class:`Claim` fields as columns)."""
    return pd.DataFrame([asdict(c) for c in claims], columns=list(Claim.__dataclass_fields__))


def markdown(claims: Sequence[Claim], cpu_s: float, command: str) -> str:
    """The claims table as Markdown: the regenerating command, one row per claim, the
    decision rules, the per-claim detail, and the report's own CPU time."""
    def cell(s: str) -> str:
        return str(s).replace("|", "\\|")

    lines = ["## The chapter's claims (issue 28, item 3)", "",
             f"Generated by `{command}` from the committed CSVs under `benchmarks/` "
             "(lmpflow/post/claims.py; each verdict's rule is in its function's docstring). "
             f"Differences and slopes are decided at {K_SIGMA:g} standard errors, event counts "
             "by the exact Poisson ratio interval, shares by Fisher's exact test at "
             f"p < {ALPHA:g}; a claim without data or with too few says *not resolved* and "
             "why. Value ± one standard error.", "",
             "| id | claim | quantity | value | n | rates | N | CPU s | verdict | reason |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in claims:
        cpu = "–" if not np.isfinite(c.cpu_s) else f"{c.cpu_s:.0f}"
        lines.append(f"| {c.id} | {cell(c.statement)} | {cell(c.quantity)} | "
                     f"{_fmt(c.value, c.uncertainty)} | {f'{c.n} {c.n_unit}' if c.n else '–'} | "
                     f"{c.rates or '–'} | "
                     f"{c.N or '–'} | {cpu} | **{c.verdict}** | {cell(c.reason)} |")
    counts = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    lines += ["", "Verdicts: " + ", ".join(f"{k} {v}" for k, v in counts.items()) + ".", "",
              "Detail:", ""]
    lines += [f"- {c.id}: {c.detail}" for c in claims if c.detail]
    lines += ["", f"CPU time of this report: {cpu_s:.2f} s (the table only; the runs behind "
              "it are in the CPU column).", ""]
    return "\n".join(lines)


def report(folder: str | Path, ladder: LadderProtocol | None = None,
           clock: Callable[[], float] | None = None) -> tuple[list[Claim], float]:
    """(claims, CPU seconds of reading and evaluating them) for the data folder ``folder``."""
    import time

    clock = clock or time.process_time
    t0 = clock()
    claims = evaluate(load(folder), ladder)
    return claims, clock() - t0
