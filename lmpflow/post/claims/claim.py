"""One row of the claims table: the verdicts, :class:`Claim`, the chapter's statements
(:data:`STATEMENTS`) and how a value is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

HOLDS, CONTRADICTED, NOT_RESOLVED = "holds", "contradicted", "not resolved"
VERDICTS = (HOLDS, CONTRADICTED, NOT_RESOLVED)
MUS = (1e-4, 0.1, 1.0)
"""The frictional mus of the chapter's window (Section 12.3.2)."""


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


def new_claim(cid: str, quantity: str, verdict: str, reason: str, *, value: float = math.nan,
           uncertainty: float = math.nan, detail: str = "", n: int = 0, n_unit: str = "runs",
           rates: str = "", N: str = "", cpu_s: float = math.nan,
           statement: str | None = None) -> Claim:
    return Claim(id=cid, statement=statement or STATEMENTS[cid.split(" ")[0]],
                 quantity=quantity, value=float(value), uncertainty=float(uncertainty),
                 detail=detail, n=int(n), n_unit=n_unit, rates=rates, N=N,
                 cpu_s=float(cpu_s), verdict=verdict, reason=reason)


def no_data(cid: str, quantity: str, what: str) -> Claim:
    """The row of a claim whose table is missing: "not resolved: no data (<what>)"."""
    return new_claim(cid, quantity, NOT_RESOLVED, f"no data: {what}", n_unit="")


def fmt_value(v: float, e: float | None = None, digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    s = f"{v:.{digits}g}"
    return s if e is None or not np.isfinite(e) else f"{s} ± {e:.2g}"


def rates_text(values: Any) -> str:
    r = sorted({float(v) for v in values if np.isfinite(float(v))})
    return ", ".join(f"{v:g}" for v in r)

