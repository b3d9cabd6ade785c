"""Realisation noise (issue 31 item 4): the seed-to-seed spread of each estimator, per mu and N,
from the rate ladder's committed runs (benchmarks/convergence/ladder.csv; no new run).

A packing is chaotic: two seeds of one protocol give estimates that differ by far more than
either run's fit error. For each estimator, mu and N the seed spread is the pooled standard
deviation over the ladder's protocol groups that ran at least two seeds with a finite value,

    s_seeds^2 = sum_g (k_g - 1) s_g^2 / sum_g (k_g - 1),

and, since each fitted value already scatters by its own fit error e as well as by its packing,
the realisation sd takes the runs' mean fit variance out once:

    sigma_real = sqrt(max(s_seeds^2 - mean(e^2), 0)),

so that a run's total ``<key>_err_total = hypot(e, sigma_real)`` counts its fit error once.
Loading-side quantities (:data:`LOADING`) are grouped by loading protocol (phase, rate, dt) and
counted once per (seed, loading protocol): the ladder's rows for two unloading bounds repeat one
loading run. Unloading quantities are grouped by (phase, rate, dt, setting, unloading bound).
The effective dof is distinct packings minus protocols pooled; below :data:`MIN_DOF` no sd is
given (the CSV's ``note`` says why). Pooling assumes the spread does not depend on the protocol
within the ladder (rates 1e-6..1e-3, dt x 1 and x 2); the per-group spreads are in the CSV's
``group_sds``. Details: :func:`spread`.

    .venv/bin/python benchmarks/noise/seed_spread.py

writes inputs/presets/seed_spread.csv (shipped: ``lmpflow summary`` reads it to give a single
run's estimate its realisation noise, :func:`lmpflow.post.noise.realisation_noise`) and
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
LOADING = ("phi_J_energy", "phi_J_p0", "phi_z", "C_J_p0", "C_J_at_phi", "log10_ek_ep_z")
"""Quantities of the loading branch: the unloading variants of one loading run (rows that differ
only in ``setting`` / ``unload_imax``) repeat them, so they are grouped by :data:`LOAD_GROUP`
and counted once per (seed, loading protocol)."""
LOAD_GROUP = ["phase", "rate", "dt_factor"]
"""One loading protocol of the ladder."""
GROUP = LOAD_GROUP + ["setting", "unload_imax"]
"""One unloading protocol: its loading protocol and the unloading bound."""
MIN_DOF = 2
"""Fewer effective degrees of freedom give no number (an sd from two packings is a guess)."""


def _packings(h: pd.DataFrame, q: str, loading: bool) -> pd.DataFrame:
    """The finite values of ``q`` in one protocol group, one row per packing for a loading
    quantity (its unloading variants repeat it; they must agree)."""
    v = h.loc[h[q].notna(), ["seed", q, f"{q}_err"]]
    if not loading:
        return v
    for seed, s in v.groupby("seed"):
        if s[q].nunique() > 1:
            raise ValueError(f"ladder: loading quantity {q} differs between the unloading "
                             f"variants of seed {seed} ({s[q].tolist()}); expected one value "
                             "per (seed, loading protocol)")
    return v.drop_duplicates("seed")


def spread(ladder: pd.DataFrame) -> pd.DataFrame:
    r"""One row per (quantity, mu, n): the pooled seed sd, the mean fit variance, the
    realisation sd and its effective dof.

    For a cell with protocol groups :math:`g` of :math:`k_g \ge 2` finite values
    :math:`x_{gi}` with fit errors :math:`e_{gi}`,

    .. math::

        s_\mathrm{seeds}^2 = \frac{\sum_g (k_g - 1) s_g^2}{\sum_g (k_g - 1)}, \qquad
        \overline{e^2} = \frac{1}{\sum_g k_g} \sum_{g,i} e_{gi}^2, \qquad
        \sigma_\mathrm{real} = \sqrt{\max(s_\mathrm{seeds}^2 - \overline{e^2},\, 0)},

    since each :math:`x_{gi}` scatters by its packing and by its fit, the two independent:
    :math:`s_\mathrm{seeds}^2` estimates :math:`\sigma_\mathrm{real}^2 + \overline{e^2}`.
    A loading quantity (:data:`LOADING`) is grouped by its loading protocol
    (:data:`LOAD_GROUP`), each packing once; an unloading one by :data:`GROUP`. The effective
    dof is the number of distinct packings minus the number of loading protocols pooled
    (for one protocol: packings - 1), for unloading quantities too: two unloading bounds
    from one packing are not two realisations. ``dof < MIN_DOF`` gives ``sd`` NaN and a
    ``note`` saying why. Fit errors that are missing (NaN) count as 0; a quantity without
    any (``log10_ek_ep_z``, a spread) has ``mean_fit_var`` NaN and ``sd = sd_seeds``.

    Columns: quantity, mu, n, sd (:math:`\sigma_\mathrm{real}`), sd_seeds, mean_fit_var, dof
    (effective), dof_pooled (:math:`\sum_g (k_g - 1)`), groups, packings, runs,
    median_fit_err, sd_over_fit_err (sd over median_fit_err), group_sds, note.
    """
    d = ladder.copy()
    d["log10_ek_ep_z"] = np.log10(d["ek_ep_z"].astype(float))
    d["log10_ek_ep_z_err"] = np.nan  # a spread, not a fit: the run's own is a 16-84 % range
    d[GROUP] = d[GROUP].fillna(-1)
    rows = []
    for q in QUANTITIES:
        loading = q in LOADING
        for (mu, n), g in d.groupby(["mu", "n"]):
            ss, dof_pooled, sds, runs, errs = 0.0, 0, [], 0, []
            packs: set[tuple] = set()
            for key, h in g.groupby(LOAD_GROUP if loading else GROUP):
                v = _packings(h, q, loading)
                if len(v) >= 2:
                    s = float(v[q].astype(float).std(ddof=1))
                    ss += (len(v) - 1) * s**2
                    dof_pooled += len(v) - 1
                    sds.append(s)
                    runs += len(v)
                    errs += v[f"{q}_err"].astype(float).tolist()
                    packs |= {(*key[:len(LOAD_GROUP)], seed) for seed in v["seed"]}
            if not dof_pooled:
                continue
            protocols = len({p[:-1] for p in packs})
            dof = len(packs) - protocols
            e = np.asarray(errs, float)
            sd_seeds = math.sqrt(ss / dof_pooled)
            fit_var = float(np.mean(np.nan_to_num(e) ** 2)) if np.isfinite(e).any() else math.nan
            real = math.sqrt(max(sd_seeds**2 - (0.0 if math.isnan(fit_var) else fit_var), 0.0))
            note = ""
            if dof < MIN_DOF:
                note = (f"{len(packs)} distinct packing(s) in {protocols} protocol(s): dof "
                        f"{dof} < {MIN_DOF}, no sd")
                real = math.nan
            fe = g.loc[g[q].notna(), f"{q}_err"].astype(float).dropna()
            med = float(fe.median()) if len(fe) else math.nan
            rows.append({"quantity": q, "mu": float(mu), "n": int(n), "sd": real,
                         "sd_seeds": sd_seeds, "mean_fit_var": fit_var, "dof": dof,
                         "dof_pooled": dof_pooled, "groups": len(sds), "packings": len(packs),
                         "runs": runs, "median_fit_err": med,
                         "sd_over_fit_err": real / med if med and math.isfinite(med)
                         else math.nan,
                         "group_sds": " ".join(f"{s:.3g}" for s in sds), "note": note})
    return pd.DataFrame(rows)


def cell(r: pd.Series) -> str:
    """One markdown cell: the realisation sd, the raw seed sd, the effective dof and the ratio to
    the runs' median fit error; where dof < :data:`MIN_DOF` no number, saying why."""
    if not math.isfinite(r["sd"]):
        return f"no sd: dof {int(r['dof'])} < {MIN_DOF} ({int(r['packings'])} packings)"
    x = f", {r['sd_over_fit_err']:.1f}x fit" if math.isfinite(r["sd_over_fit_err"]) else ""
    if r["sd"] == 0:
        x = ", within the fit errors" if r["sd_seeds"] > 0 else ""
    return f"{r['sd']:.2g} (seeds {r['sd_seeds']:.2g}, dof {int(r['dof'])}{x})"


def markdown(t: pd.DataFrame) -> str:
    """The section for BENCHMARKS.md: one table per N of :func:`spread`'s realisation sd."""
    lines = ["## Realisation noise: the seed-to-seed spread per N (issue 31 item 4)", "",
             f"Regenerate: `{COMMAND}` (reads `benchmarks/convergence/ladder.csv`, no runs; "
             "writes the shipped `inputs/presets/seed_spread.csv` that `lmpflow summary` "
             "reads). Each cell: the realisation sd sigma_real = sqrt(max(s_seeds^2 - "
             "mean(e^2), 0)), where s_seeds (in brackets, 'seeds') is the pooled sd of the "
             "fitted values over the ladder's protocol groups with >= 2 seeds and mean(e^2) "
             "the mean of those runs' squared fit errors (each fitted value scatters by its "
             "packing and by its fit, so the fit part is taken out once, not counted again "
             "in a run's total); dof = distinct packings minus protocols pooled (the loading "
             "quantities phi_J_energy, phi_J_p0, phi_z, C_J_p0, C_J_at_phi, E_k/E_p are "
             "counted once per (seed, loading protocol), not once per unloading bound; the "
             "unloading quantities' dof counts packings too); 'x fit' = sigma_real over the "
             "runs' median fit error. 0 = the seed spread is within the fit errors. "
             f"dof < {MIN_DOF}: no number. N = 1000: seeds 1-3 of each group; N = 4096: the "
             "front's 3 seeds (dof 2; the ladder's N = 4096 rungs ran one seed).", ""]
    for n, g in t.groupby("n"):
        lines += [f"### N = {n}", "", "| estimator | " + " | ".join(
            f"μ = {m:g}" for m in sorted(g["mu"].unique())) + " |",
            "|---|" + "---|" * g["mu"].nunique()]
        for q in QUANTITIES:
            h = g[g["quantity"] == q].set_index("mu")
            if h.empty:
                continue
            cells = [cell(h.loc[m]) if m in h.index else "–" for m in sorted(g["mu"].unique())]
            lines.append(f"| {q} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["- A single run's estimate carries this spread where its (estimator, mu, N) is "
              "in the table: `lmpflow summary` reports `<key>_noise` (sigma_real), "
              "`<key>_noise_note` (the N, mu and dof it was measured at, or why there is "
              "none) and `<key>_err_total` = sqrt(e^2 + sigma_real^2) with e the run's own "
              "fit error, the uncertainty of that one packing as a sample of the protocol's "
              "ensemble (None, with the reason in the note, when the run has no fit error). "
              "N outside the measured sizes gets no number, and says so (with the N^-1/2 "
              "guess from the nearest measured N, which the two sizes here test only "
              "roughly: dof 2 at N = 4096).",
              "- mu = 1, N = 4096, phi_J_energy: sd 0.00032 from the front's 3 packings "
              "(0.61777, 0.61715, 0.61756; dof 2, not the 4 the duplicated unloading rows "
              "gave) against 0.0044 at N = 1000 (dof 6): 14x where N^-1/2 predicts 2x. With "
              "dof 2 an sd alone is uncertain by a factor 0.16-1.9 (95 %, chi-squared); the "
              "ratio against the N^-1/2 prediction has F(6, 2) tail probability 0.02: an "
              "outlier of three packings, or an energy estimator whose spread does not scale "
              "as N^-1/2 (more seeds at N = 4096 would tell).",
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
