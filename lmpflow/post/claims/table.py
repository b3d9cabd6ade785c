"""The claims table: every claim evaluated on the loaded tables (:func:`evaluate`), as a
DataFrame (:func:`table`) or Markdown (:func:`markdown`), and its CPU time (:func:`report`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.post.claims.claim import MUS, VERDICTS, Claim, fmt_value, no_data, rates_text
from lmpflow.post.claims.events import (
    c2_baseline,
    c2_events,
    c3_contact_loss,
    c4_mu1,
    c4_rate,
    c5_count,
    c5_peak,
)
from lmpflow.post.claims.load import FILES, VISCOSITY_SETUP, Data, LadderProtocol, ladder_cost, load
from lmpflow.post.claims.packing import c1_coordination, c1_looser, c1_overlap, c9_gap
from lmpflow.post.claims.parameters import C7_MU, c7_kt, c8_gamma, c8_gamma_t, c8_mu
from lmpflow.post.claims.rates import beta_from_windows, c6_beta, c6_decay
from lmpflow.post.claims.rules import ALPHA, K_SIGMA
from lmpflow.post.claims.windows import cpu_sum, one_size, usable_windows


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
    rd_cpu = cpu_sum(rd) if rd is not None else None
    rd_meta = {"rates": rates_text(rd["rate"]) if rd is not None else "",
               "N": ", ".join(str(int(x)) for x in sorted(set(rd["n"]))) if rd is not None
               else ""}
    if data.beta is not None:
        out.append(c6_beta(data.beta, "ratedrop/beta.csv", cpu_s=rd_cpu, **rd_meta))
    elif w is not None and not usable_windows(w).empty:
        bw = one_size(usable_windows(w))
        out.append(c6_beta(beta_from_windows(w), "front_windows.csv", cpu_s=cpu_sum(bw),
                           rates=rates_text(bw["rate"]), N=str(int(bw["n"].iloc[0]))))
    else:
        out.append(no_data("C6a [ratedrop/beta.csv]", "exponent beta of baseline ~ rate^beta",
                           "benchmarks/ratedrop/beta.csv"))
    if data.estimates is not None and "ek_ep_beta" in data.estimates:
        est = data.estimates.rename(columns={"ek_ep_beta": "beta",
                                             "ek_ep_beta_err": "beta_err"})
        lm = data.ladder_means  # the loadings of every ladder rung (its E_k/E_p fit)
        lad = None if lm is None else lm[(lm["n"] == 1000) & (lm["setting"] == "ladder")]
        cpu = None if lad is None else float((lad["cpu_seconds"] * lad["seeds"]).sum())
        rates = "" if lad is None else rates_text(lad["load_rate"])
        out.append(c6_beta(est, "E_k/E_p at p_z after loading, ladder", cpu_s=cpu,
                           rates=rates, N="1000"))
    out.append(c6_decay(ws, evs))
    out.append(c7_kt(data.kt_events, runs=data.kt_runs))  # every mu, pooled
    out.append(c7_kt(data.kt_events, mu=C7_MU, runs=data.kt_runs))  # Figure 12.4(b)
    if data.kt_runs_slow is not None:  # Figure 12.4(b) at 1e-8, multi-rate windows
        out.append(c7_kt(data.kt_events_slow, mu=C7_MU, runs=data.kt_runs_slow,
                         tag=rates_text(data.kt_runs_slow["rate"]) + " multi-rate"))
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
             "(lmpflow/post/claims/; each verdict's rule is in its function's docstring). "
             f"Differences and slopes are decided at {K_SIGMA:g} standard errors, event counts "
             "by the exact Poisson ratio interval, shares by Fisher's exact test at "
             f"p < {ALPHA:g}; a claim without data or with too few says *not resolved* and "
             "why. Value ± one standard error.", "",
             "| id | claim | quantity | value | n | rates | N | CPU s | verdict | reason |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in claims:
        cpu = "–" if not np.isfinite(c.cpu_s) else f"{c.cpu_s:.0f}"
        lines.append(f"| {c.id} | {cell(c.statement)} | {cell(c.quantity)} | "
                     f"{fmt_value(c.value, c.uncertainty)} | "
                     f"{f'{c.n} {c.n_unit}' if c.n else '–'} | "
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

