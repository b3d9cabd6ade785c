"""The committed result tables the claims read (the edge: :func:`load`) and the cost of
the convergence ladder behind the chapter estimates.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from lmpflow.post.claims.claim import rates_text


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
    kt_runs: pd.DataFrame | None = None
    kt_events_slow: pd.DataFrame | None = None
    kt_runs_slow: pd.DataFrame | None = None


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
    "kt_runs": "kt/runs.csv",
    "kt_events_slow": "kt/events_1e-8.csv",
    "kt_runs_slow": "kt/runs_1e-8.csv",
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
    return cpu, rates_text(lad["rate"])

