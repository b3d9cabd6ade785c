"""Realisation noise (issue 31 item 4): the seed-to-seed spread of each estimator, per mu and N,
from the rate ladder's committed runs (benchmarks/convergence/ladder.csv; no new run).

A packing is chaotic: two seeds of one protocol give estimates that differ by far more than
either run's fit error. For each estimator, mu and N the spread is the pooled standard
deviation over the ladder's protocol groups (phase, setting, rate, dt, unloading bound) that
ran at least two seeds with a finite value: sd = sqrt(sum_g (k_g - 1) s_g^2 / sum_g (k_g - 1)),
with its degrees of freedom sum_g (k_g - 1); beside it the median of the runs' own fit errors
and the ratio. Pooling assumes the spread does not depend on the protocol within the ladder
(rates 1e-6..1e-3, dt x 1 and x 2); the per-group spreads are in the CSV's ``group_sds``.

    .venv/bin/python benchmarks/noise/seed_spread.py

writes inputs/presets/seed_spread.csv (shipped: ``lmpflow summary`` reads it to give a single
run's estimate its realisation noise, :func:`lmpflow.post.summary.realisation_noise`) and
benchmarks/noise/seed_spread.md. Cost: a second (reads one CSV).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
LADDER = ROOT / "benchmarks" / "convergence" / "ladder.csv"
OUT_CSV = ROOT / "inputs" / "presets" / "seed_spread.csv"
OUT_MD = ROOT / "benchmarks" / "noise" / "seed_spread.md"
COMMAND = ".venv/bin/python benchmarks/noise/seed_spread.py"
QUANTITIES = ("phi_J_energy", "phi_J_p0", "phi_J_unload", "phi_J_unload_cross", "phi_z",
              "C_J_p0", "C_J_p0_unload", "C_J_p0_unload_low", "C_J_at_phi", "log10_ek_ep_z")
GROUP = ["phase", "setting", "rate", "dt_factor", "unload_imax"]


def spread(ladder: pd.DataFrame) -> pd.DataFrame:
    """One row per (quantity, mu, n): pooled seed sd, its dof, groups, runs, median fit err."""
    d = ladder.copy()
    d["log10_ek_ep_z"] = np.log10(d["ek_ep_z"].astype(float))
    d["log10_ek_ep_z_err"] = np.nan  # a spread, not a fit: the run's own is a 16-84 % range
    d[GROUP] = d[GROUP].fillna(-1)
    rows = []
    for q in QUANTITIES:
        for (mu, n), g in d.groupby(["mu", "n"]):
            ss, dof, sds, runs = 0.0, 0, [], 0
            for _, h in g.groupby(GROUP):
                v = h[q].astype(float).dropna()
                if len(v) >= 2:
                    s = float(v.std(ddof=1))
                    ss += (len(v) - 1) * s**2
                    dof += len(v) - 1
                    sds.append(s)
                    runs += len(v)
            if not dof:
                continue
            fe = g.loc[g[q].notna(), f"{q}_err"].astype(float).dropna()
            sd = math.sqrt(ss / dof)
            med = float(fe.median()) if len(fe) else math.nan
            rows.append({"quantity": q, "mu": float(mu), "n": int(n), "sd": sd, "dof": dof,
                         "groups": len(sds), "runs": runs, "median_fit_err": med,
                         "sd_over_fit_err": sd / med if med and math.isfinite(med) else math.nan,
                         "group_sds": " ".join(f"{s:.3g}" for s in sds)})
    return pd.DataFrame(rows)


def markdown(t: pd.DataFrame) -> str:
    lines = ["## Realisation noise: the seed-to-seed spread per N (issue 31 item 4)", "",
             f"Regenerate: `{COMMAND}` (reads `benchmarks/convergence/ladder.csv`, no runs; "
             "writes the shipped `inputs/presets/seed_spread.csv` that `lmpflow summary` "
             "reads). Pooled sd over the rate ladder's protocol groups with >= 2 seeds (dof = "
             "sum of k - 1); 'x fit' = sd over the median of the runs' own fit errors: how "
             "much larger one packing's realisation noise is than the error bar its run "
             "prints. N = 1000: seeds 1-3 of each group; N = 4096: the front's 3 seeds "
             "(its two unloading settings; the ladder's N = 4096 rungs ran one seed).", ""]
    for n, g in t.groupby("n"):
        lines += [f"### N = {n}", "", "| estimator | " + " | ".join(
            f"μ = {m:g}" for m in sorted(g["mu"].unique())) + " |",
            "|---|" + "---|" * g["mu"].nunique()]
        for q in QUANTITIES:
            h = g[g["quantity"] == q].set_index("mu")
            if h.empty:
                continue
            cells = []
            for m in sorted(g["mu"].unique()):
                if m not in h.index:
                    cells.append("–")
                    continue
                r = h.loc[m]
                x = (f", {r['sd_over_fit_err']:.1f}x fit" if math.isfinite(r["sd_over_fit_err"])
                     else "")
                cells.append(f"{r['sd']:.2g} (dof {int(r['dof'])}{x})")
            lines.append(f"| {q} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["- A single run's estimate carries this spread where its (estimator, mu, N) is "
              "in the table: `lmpflow summary` reports `<key>_noise` (the sd), `<key>_noise_n` "
              "(the N it was measured at) and `<key>_err_total` = sqrt(err^2 + sd^2), the "
              "uncertainty of that one packing as a sample of the protocol's ensemble. N "
              "outside the measured sizes gets no number, and says so (with the N^-1/2 "
              "guess from the nearest measured N, which the two sizes here test only "
              "roughly: dof 2-6 per cell).",
              "- The spread is of the ladder's protocols; other protocols (the `default` "
              "scene's friction-on gas) may differ: at mu = 1, N = 1000 its five seeds give "
              "phi_z sd 0.0028 (benchmarks/mercury/causes.md) against the ladder's value "
              "above.", ""]
    return "\n".join(lines)


def main() -> None:
    t = spread(pd.read_csv(LADDER))
    t.to_csv(OUT_CSV, index=False, float_format="%.6g")
    OUT_MD.write_text(markdown(t))
    print(OUT_MD.read_text())


if __name__ == "__main__":
    main()
