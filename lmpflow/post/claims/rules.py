"""The statistical decision rules every claim shares (the package's doc lists them): a
difference at :data:`K_SIGMA` standard errors, the trend over ordered values, the exact ratio
of event counts, Fisher's test of two shares, the equivalence against a margin, and the
weighted slope.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.post.claims.claim import CONTRADICTED, HOLDS, NOT_RESOLVED

K_SIGMA = 2.0
"""A difference, slope or mismatch is decided at this many standard errors."""
ALPHA = 0.05
"""Level of the exact tests (counts, shares) and of the 95 % intervals."""
EQUIVALENCE_FACTOR = 2.0
"""Two per-window event counts or two decay rates are "the same" when their ratio's 95 %
interval lies within [1/f, f]."""
BETA_TOLERANCE = 0.25
"""C6a: an exponent within 2 +- 0.25 is "rate^2" (over Figure 12.3's three decades of rate,
a factor 10^0.75 = 5.6 at the ends, visible on its log axis)."""
MIN_TREND_EVENTS = 5
"""A slope over events needs at least this many (three residual degrees of freedom)."""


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


def count_compare(t1: int, k1: int, t2: int, k2: int) -> tuple[int, int, str]:
    """(differs, same, text): differs = +1/-1 if the per-window count ratio's 95 % interval
    lies above/below 1, same = 1 if it lies within [1/f, f] (:data:`EQUIVALENCE_FACTOR`)."""
    ci = count_ratio_ci(t1, k1, t2, k2)
    if ci is None:
        return 0, 0, "no events"
    r, lo, hi = ci
    differs = 1 if lo > 1 else (-1 if hi < 1 else 0)
    same = int(lo >= 1 / EQUIVALENCE_FACTOR and hi <= EQUIVALENCE_FACTOR)
    return differs, same, f"ratio {r:.3g} [{lo:.3g}, {hi:.3g}]"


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

