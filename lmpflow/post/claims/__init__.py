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
* a **ratio of event counts** per window, :math:`\rho = (t_1/k_1)/(t_2/k_2)`, has the exact
  conditional interval (Clopper-Pearson on :math:`t_1 \\sim \\mathrm{Bin}(t_1+t_2,\\pi)`,
  :math:`\rho = \\pi k_2 / ((1-\\pi) k_1)`, 95 %): a difference when it excludes 1, "the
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

The package, one concept a module: :mod:`~lmpflow.post.claims.claim` (the row and the
statements), :mod:`~lmpflow.post.claims.rules` (the decision rules),
:mod:`~lmpflow.post.claims.windows` (which windows and events count),
:mod:`~lmpflow.post.claims.packing` (C1, C9), :mod:`~lmpflow.post.claims.events` (C2-C5),
:mod:`~lmpflow.post.claims.rates` (C6), :mod:`~lmpflow.post.claims.parameters` (C7, C8),
:mod:`~lmpflow.post.claims.load` (the committed tables) and
:mod:`~lmpflow.post.claims.table` (evaluate, the table and its Markdown). Their public names
are this package's.
"""

from __future__ import annotations

from lmpflow.post.claims.claim import (
    CONTRADICTED,
    HOLDS,
    MUS,
    NOT_RESOLVED,
    STATEMENTS,
    VERDICTS,
    Claim,
    no_data,
)
from lmpflow.post.claims.events import (
    SLOW_RATE,
    c2_baseline,
    c2_events,
    c3_contact_loss,
    c4_mu1,
    c4_rate,
    c5_count,
    c5_peak,
)
from lmpflow.post.claims.load import FILES, VISCOSITY_SETUP, Data, LadderProtocol, ladder_cost, load
from lmpflow.post.claims.packing import (
    C_J_ORDER,
    GAP,
    PHI_J_ORDER,
    c1_coordination,
    c1_looser,
    c1_overlap,
    c9_gap,
)
from lmpflow.post.claims.parameters import c7_kt, c8_gamma, c8_gamma_t, c8_mu
from lmpflow.post.claims.rates import beta_from_windows, c6_beta, c6_decay
from lmpflow.post.claims.rules import (
    ALPHA,
    BETA_TOLERANCE,
    EQUIVALENCE_FACTOR,
    K_SIGMA,
    MIN_TREND_EVENTS,
    count_ratio_ci,
    counts_decidable,
    equivalence,
    ordered_trend,
    share_greater,
    share_se,
    sign_at,
    slope,
)
from lmpflow.post.claims.table import evaluate, markdown, report, table
from lmpflow.post.claims.windows import (
    MAX_FAST_FACTOR,
    WINDOW_KEY,
    counted_windows,
    usable_windows,
    window_events,
)

__all__ = [
    "CONTRADICTED", "Claim", "HOLDS", "MUS", "NOT_RESOLVED", "STATEMENTS", "VERDICTS",
    "no_data", "ALPHA", "BETA_TOLERANCE", "EQUIVALENCE_FACTOR", "K_SIGMA", "MIN_TREND_EVENTS",
    "count_ratio_ci", "counts_decidable", "equivalence", "ordered_trend", "share_greater",
    "share_se", "sign_at", "slope", "MAX_FAST_FACTOR", "WINDOW_KEY", "counted_windows",
    "usable_windows", "window_events", "C_J_ORDER", "GAP", "PHI_J_ORDER", "c1_coordination",
    "c1_looser", "c1_overlap", "c9_gap", "SLOW_RATE", "c2_baseline", "c2_events",
    "c3_contact_loss", "c4_mu1", "c4_rate", "c5_count", "c5_peak", "beta_from_windows",
    "c6_beta", "c6_decay", "c7_kt", "c8_gamma", "c8_gamma_t", "c8_mu", "Data", "FILES",
    "LadderProtocol", "VISCOSITY_SETUP", "ladder_cost", "load", "evaluate", "markdown",
    "report", "table"
]
