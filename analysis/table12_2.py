"""Chapter Table 12.2 rebuilt from committed results (issue 29 item 5, issue 31 item 4): every cell
with its estimator, its uncertainty (the estimate's and one packing's realisation noise) and the
CPU it cost. No run.

    .venv/bin/python analysis/table12_2.py

reads benchmarks/convergence/chapter_estimates.csv and chapter_estimates_n4096.csv (the rate
ladder's chapter-protocol estimates: 3 seeds per rung extrapolated to 1e-7; N = 4096 = N = 1000
plus the finite-size shift), benchmarks/convergence/ladder.csv (seeds, flags, CPU),
inputs/presets/seed_spread.csv (seed-to-seed sd per estimator, mu and N:
benchmarks/noise/seed_spread.py), benchmarks/ratedrop/ratedrop.csv (E_k/E_p at p_z measured by
rate drops at 1e-7, translational and rotational) and the ladder's committed 1e-5 series
(benchmarks/convergence/series: z* at the energy phi_J); writes docs/table12_2.md and
docs/table12_2.csv. Cost: ~10 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.bench.ladder_series import read_archive
from lmpflow.io.tables import plus_minus
from lmpflow.post import jamming
from lmpflow.post.noise import noise_table, realisation_noise

ROOT = Path(__file__).resolve().parents[1]
CONV = ROOT / "benchmarks" / "convergence"
DOCS = ROOT / "docs"
COMMAND = ".venv/bin/python analysis/table12_2.py"
MUS = (0.0, 1e-4, 0.1, 1.0)
TABLE_C = "C_J_p0_unload_low"      # quasi-static unloading's z* -> p = 0 (the ladder's)
SLOW_SETTING = "ladder, unload I_v <= 3e-05"
HYBRID = "rate 0.0001, dt x2, unload I_v <= 0.001, 3e-05 below p = 0.002"


def _num(x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v


def cell(value: float, err: float, estimator: str, mu: float, n: int, noise: pd.DataFrame,
         digits: int, missing: str = "") -> dict:
    """One cell: the estimate, its own error, the seed sd of one packing at N, the total
    (``missing``: why there is no value)."""
    sd, note = realisation_noise(estimator, mu, n, noise)
    ok = math.isfinite(value)
    total = math.hypot(err, sd) if ok and math.isfinite(err) and sd is not None else math.nan
    if not ok:
        text = f"– ({missing})" if missing else "–"
    elif sd is None:
        text = f"{plus_minus(value, err, digits)} (estimate only: {note})"
    elif not math.isfinite(err):
        text = f"{plus_minus(value, None, digits)} (no total: the estimate's error is missing)"
    else:
        text = (f"{plus_minus(value, total, digits)} (est. "
                f"{plus_minus(0.0, err, digits).split(' ± ')[-1]}, seeds "
                f"{plus_minus(0.0, sd, digits).split(' ± ')[-1] if sd > 0 else '0'})")
    return {"value": value, "err": err, "seed_sd": sd if sd is not None else math.nan,
            "total": total, "estimator": estimator, "text": text, "noise_note": note}


def _span(t: pd.DataFrame, q: str, n: int, col: str) -> str:
    v = t.loc[(t["quantity"] == q) & (t["n"] == n), col].astype(float)
    v = v[np.isfinite(v)]
    return f"{v.min():.2g}-{v.max():.2g}" if len(v) else "not measured"


def noise_bullet(t: pd.DataFrame) -> str:
    """The seed-spread line of "Seeds and cost", from the noise table (no number typed in)."""
    x = t.loc[t["n"] == 1000].set_index("quantity")["sd_over_fit_err"]
    ratio = {q: x.loc[[q]].astype(float) for q in ("phi_J_unload", "phi_z") if q in x.index}
    r = {q: f"{v.min():.0f}-{v.max():.0f}x" if q == "phi_z" else f"{v.min():.1f}-{v.max():.1f}x"
         for q, v in ratio.items()}
    return ("- Realisation sd at N = 1000 against 4096 (same estimator, protocol groups "
            "pooled, fit scatter taken out): phi_J unloading "
            f"{_span(t, 'phi_J_unload', 1000, 'sd')} against "
            f"{_span(t, 'phi_J_unload', 4096, 'sd')}, phi_z "
            f"{_span(t, 'phi_z', 1000, 'sd')} against {_span(t, 'phi_z', 4096, 'sd')} "
            "(benchmarks/noise/seed_spread.md; N = 4096 from 3 packings, dof 2): the error a "
            f"single run prints is {r.get('phi_J_unload', '?')} (unloading phi_J) to "
            f"{r.get('phi_z', '?')} (phi_z, half a sample spacing) below it at N = 1000.")


ZCSV = CONV / "z_at_energy_phi.csv"
"""z* at the energy phi_J per mu and seed, recorded from the archives (which git does not
track: benchmarks/convergence/series/SHA256SUMS), so a clone without them builds the same
table."""


def z_at_energy_phi(mu: float) -> tuple[float, float, int]:
    """Mean and sd over seeds of z* (the scene's rule) at the energy-criterion phi_J on the
    ladder's N = 1000 loading at 1e-5: from the verified archives where any is present (the
    values recorded in ZCSV), else from ZCSV."""
    paths = [CONV / "series" / f"mu{mu:g}_rate1e-05_seed{s}_n1000.npz" for s in (1, 2, 3)]
    if any(p.exists() for p in paths):
        vals = []
        for s, path in zip((1, 2, 3), paths):
            if not path.exists():
                continue
            load = read_archive(path).load
            phi, p, r, c = (load[k].to_numpy() for k in ("phi", "p", "ek_ep", "z_star"))
            pj = jamming.energy_criterion(phi, p, r)
            e = jamming.coordination_at_phi(phi, c, pj, name="C_J_at_phi_energy")
            if e.value is not None:
                vals.append((s, e.value))
        rec = pd.read_csv(ZCSV) if ZCSV.exists() else pd.DataFrame(columns=["mu", "seed", "z"])
        rec = rec[~np.isclose(rec["mu"].astype(float), mu)]
        new = pd.DataFrame([{"mu": mu, "seed": s, "z": v} for s, v in vals])
        pd.concat([rec, new] if len(rec) else [new]).sort_values(["mu", "seed"]).to_csv(
            ZCSV, index=False, float_format="%.10g")
        values = [v for _, v in vals]
    elif ZCSV.exists():
        rec = pd.read_csv(ZCSV)
        values = list(rec.loc[np.isclose(rec["mu"], mu), "z"].astype(float))
    else:
        values = []
    if not values:
        return math.nan, math.nan, 0
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 \
        else math.nan, len(values)


def cost_hours(ladder: pd.DataFrame, mu: float, n: int) -> tuple[float, int]:
    """CPU-h of the ladder runs whose rows enter the N = ``n`` estimates of ``mu`` (N = 4096:
    its own rows plus N = 1000's, which it is shifted from), and their number."""
    sel = ladder[np.isclose(ladder["mu"], mu)]
    base = sel[(sel["n"] == 1000) & (sel["rate"] <= 1e-4) &
               sel["setting"].isin(["ladder", SLOW_SETTING])]
    rows = base if n == 1000 else pd.concat([base, sel[sel["n"] == n]])
    cpu = rows["cpu_seconds"].astype(float).fillna(0) + \
        rows.get("unload_cpu_seconds", 0).astype(float).fillna(0)
    return float(cpu.sum()) / 3600, len(rows)


def ek_ep_drop(mu: float) -> dict:
    """E_k/E_p at p_z measured by the 1e-7 rate drop (N = 1000, seed 1): translational and
    rotational medians with the 16-84 % of the settled samples."""
    d = pd.read_csv(ROOT / "benchmarks" / "ratedrop" / "ratedrop.csv")
    r = d[np.isclose(d["mu"], mu) & np.isclose(d["rate"], 1e-7)]
    return {} if r.empty else r.iloc[0].to_dict()


def build() -> tuple[pd.DataFrame, str]:
    ladder = pd.read_csv(CONV / "ladder.csv")
    noise = noise_table()
    rows: list[dict] = []
    for n, path in ((1000, CONV / "chapter_estimates.csv"),
                    (4096, CONV / "chapter_estimates_n4096.csv")):
        est = pd.read_csv(path).set_index("mu")
        for mu in MUS:
            if mu not in est.index:
                continue
            e = est.loc[mu]
            rec: dict = {"n": n, "mu": mu}
            for key, col, digits in (("phi_J", "phi_J_energy", 4),
                                     ("phi_J_unload", "phi_J_unload", 4),
                                     ("phi_J_p0", "phi_J_p0", 4), ("phi_z", "phi_z", 4)):
                c = cell(_num(e.get(col)), _num(e.get(f"{col}_err")), col, mu, n, noise, digits,
                         missing(e, col, n))
                rec.update({f"{key}_{k}": v for k, v in c.items()})
            # C_J: the quasi-static unloading's where it exists, else the loading side
            qs = _num(e.get(TABLE_C))
            if math.isfinite(qs):
                c = cell(qs, _num(e.get(f"{TABLE_C}_err")), TABLE_C, mu, n, noise, 2)
                why = ""
            else:
                c = cell(_num(e.get("C_J_p0")), _num(e.get("C_J_p0_err")), "C_J_p0", mu, n,
                         noise, 2, missing(e, "C_J_p0", n))
                why = c_why(ladder, mu, n)
            rec.update({f"C_J_{k}": v for k, v in c.items()})
            rec["C_J_why"] = why
            if n == 1000:
                m, s, k = z_at_energy_phi(mu)
                rec.update(z_energy=m, z_energy_sd=s, z_energy_seeds=k)
                drop = ek_ep_drop(mu)
                for k, col in (("median", "ek_ep_median"), ("p16", "ek_ep_q16"),
                               ("p84", "ek_ep_q84"), ("rot_median", "ekrot_ep_median")):
                    rec[f"ek_ep_{k}"] = _num(drop.get(col))
                flags = drop.get("flags")
                rec["ek_ep_drop_flags"] = flags if isinstance(flags, str) else ""
            rec["ek_ep_ladder"] = _num(e.get("ek_ep_z"))
            rec["ek_ep_ladder_err_log10"] = _num(e.get("ek_ep_z_err_log10"))
            rec["ek_ep_beta"] = _num(e.get("ek_ep_beta"))
            rec["cpu_hours"], rec["runs"] = cost_hours(ladder, mu, n)
            rows.append(rec)
    df = pd.DataFrame(rows)
    return df, markdown(df, ladder)


def missing(e: pd.Series, col: str, n: int) -> str:
    """Why a chapter-protocol estimate is missing: too few rates, or no N = ``n`` shift."""
    rates = _num(e.get(f"{col}_rates"))
    if n != 1000 and not isinstance(e.get(f"{col}_shift"), str) or \
            (n != 1000 and math.isfinite(rates) and rates >= 2):
        return (f"no finite-size shift of {col} measured at N = {n}: its N = {n} rows have "
                "no value of it")
    if not math.isfinite(rates) or rates < 2:
        return f"{col} has a value at fewer than 2 rates: no extrapolation to 1e-7"
    return f"{col}: the extrapolation failed"


def c_why(ladder: pd.DataFrame, mu: float, n: int) -> str:
    """Why there is no quasi-static C_J at ``mu``: the slow or hybrid unloadings' verdicts."""
    sel = ladder[np.isclose(ladder["mu"], mu) & (ladder["n"] == n) &
                 ladder["setting"].isin([SLOW_SETTING, HYBRID])]
    if sel.empty:
        return f"no quasi-static unloading (I_v <= 3e-5 next to p = 0) was run at N = {n}"
    ok = sel[TABLE_C].astype(float)
    parts = []
    good = ok.dropna()
    if len(good):
        parts.append(f"{len(good)} of {len(sel)} give {', '.join(f'{v:.2f}' for v in good)}, "
                     "below the frictional isostatic 4")
    flags = sel.loc[ok.isna(), f"{TABLE_C}_flag"].dropna().astype(str)
    if len(flags):
        kinds: dict[str, int] = {}
        for f in flags:
            k = f.split(": median")[0].split(" (value")[0].split(" exceeds")[0]
            kinds[k] = kinds.get(k, 0) + 1
        parts.append(f"{len(flags)} of {len(sel)} failed ("
                     + "; ".join(f"{k} x{v}" for k, v in kinds.items()) + ")")
    return ("the quasi-static unloading's z* -> p = 0 is no jamming C_J here: "
            + "; ".join(parts) + " (z* falls on as contacts open one by one next to p = 0; "
            "no plateau to extrapolate)")


def _seeds(ladder: pd.DataFrame, n: int) -> str:
    sel = ladder[ladder["n"] == n]
    g = sel.groupby(["setting", "rate"])["seed"].nunique()
    return "; ".join(f"{s} at {r:g}: {k}" for (s, r), k in g.items())


def markdown(df: pd.DataFrame, ladder: pd.DataFrame) -> str:
    lines = [
        "# Table 12.2, rebuilt: packings at jamming and at p_z = 0.022", "",
        f"Regenerate: `{COMMAND}` (no runs; ~10 s). All estimators and parts: "
        "`docs/table12_2.csv`.", "",
        "**What each cell is.** Chapter-protocol estimates: the rate ladder's seed means "
        "(N = 1000) extrapolated over its rates to the chapter's 1e-7 "
        "(`benchmarks/convergence/chapter_estimates.csv`; N = 4096 adds the measured "
        "finite-size shift). The ± is the uncertainty of comparing the cell with **one** "
        "packing of that size (as the chapter's table is): the quadrature sqrt(est.^2 + "
        "seeds^2) of the estimate's own error (*est.*: the extrapolation's, which includes the "
        "standard error of the 3-seed means) and the seed-to-seed standard deviation of one "
        "packing at that N (*seeds*: the realisation sd sqrt(max(s^2 - mean(e^2), 0)) of the "
        "seed spread s pooled over the ladder's protocol groups, the runs' mean squared fit "
        "error e^2 taken out, `benchmarks/noise/seed_spread.md`). Where the seed spread of an "
        "estimator was not measured at that N (or from too few packings) the cell says so "
        "and carries the estimate's error only. "
        "A failed value is \"–\" with its reason.", "",
        "**Which phi_J.** The table's phi_J is the chapter's: the energy criterion (first phi "
        "on loading with E_k/E_p < 1e-5), at its chapter-protocol estimate (not its value at "
        "a fast rate, where it is rate-contaminated). The unloading phi_J (p -> 0 on a slow "
        "decompression, the chapter's other definition, which lmpflow summary reports as "
        "phi_J) and the loading p -> 0 one are beside it.", "",
        "**C_J.** z* (rattlers: iterated < 2 contacts with friction, < 4 without) taken to "
        "p -> 0 on a quasi-static unloading (I_v <= 3e-5 next to p = 0; "
        "`C_J_p0_unload_low`), where one exists; else the loading branch's z* -> p = 0 "
        "(`C_J_p0`, loading at <= 1e-4 into jamming, extrapolated over rates), with the "
        "reason. 'z* at energy phi_J' is z* read at the energy criterion's phi_J on the "
        "ladder's 1e-5 loading (3 seeds; not extrapolated: it falls toward C_J as the rate "
        "does, benchmarks/mercury/rattler.md); at mu = 1 it is 0.5 above C_J_p0, as issue 29 "
        "puts the chapter's C_J (its table is withheld here).", "",
        "**E_k/E_p at p_z** (translational, non-affine; E_p = E_n + E_t): measured by a rate "
        "drop to 1e-7 from the p_z packing (`benchmarks/ratedrop/ratedrop.md`: N = 1000, "
        "seed 1, the `default` scene's preparation; median and 16-84 % of the settled "
        "samples), its rotational part E_k,rot/E_p beside it, and the ladder's extrapolation "
        "(E_k/E_p ∝ rate^β from its rungs, × 10^±err as a factor).", "",
    ]
    for n in (1000, 4096):
        g = df[df["n"] == n]
        if g.empty:
            continue
        lines += [f"## N = {n}", "",
                  "| μ | φ_J (energy criterion: the table's) | φ_J unloading p → 0 | "
                  "φ_J loading p → 0 | C_J (estimator) | z* at energy φ_J, 1e-5 | φ_z | "
                  "E_k/E_p at p_z (drop at 1e-7) | E_k,rot/E_p | E_k/E_p (ladder extrap.) | "
                  "CPU-h (runs) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for _, r in g.iterrows():
            cj = f"{r['C_J_text']} ({r['C_J_estimator']}" + (
                ": loading z* -> p = 0 extrapolated over rates to 1e-7, the loading branch's "
                "quasi-static limit)" if r["C_J_estimator"] == "C_J_p0" else ")")
            if r["C_J_why"]:
                cj += f" — no quasi-static C_J: {r['C_J_why']}"
            ze = ("–" if n != 1000 or not math.isfinite(r.get("z_energy", math.nan)) else
                  f"{r['z_energy']:.2f} ± {r['z_energy_sd']:.2f} sd ({int(r['z_energy_seeds'])}"
                  " seeds; flagged rate-contaminated)")
            if n == 1000 and math.isfinite(_num(r.get("ek_ep_median"))):
                fl = r["ek_ep_drop_flags"] if isinstance(r["ek_ep_drop_flags"], str) else ""
                ek = (f"{r['ek_ep_median']:.2e} ({r['ek_ep_p16']:.2e} – {r['ek_ep_p84']:.2e}; "
                      f"1 seed{'; ' + fl if fl else ''})")
                rot = (f"{r['ek_ep_rot_median']:.2e}" if r["ek_ep_rot_median"] > 0 else
                       "0 (μ = 0: no torque)")
            else:
                ek = rot = "– (no rate drop at this N)"
            lad = ("–" if not math.isfinite(r["ek_ep_ladder"]) else
                   f"{r['ek_ep_ladder']:.2g} (× 10^±{r['ek_ep_ladder_err_log10']:.2f})")
            lines.append(f"| {r['mu']:g} | {r['phi_J_text']} | {r['phi_J_unload_text']} | "
                         f"{r['phi_J_p0_text']} | {cj} | {ze} | {r['phi_z_text']} | {ek} | "
                         f"{rot} | {lad} | {r['cpu_hours']:.2f} ({int(r['runs'])}) |")
        lines.append("")
    tot = df.groupby("n")["cpu_hours"].sum()
    lines += [
        "## Seeds and cost", "",
        f"- N = 1000: {_seeds(ladder, 1000)}.",
        f"- N = 4096: {_seeds(ladder, 4096)}.",
        "- E_k/E_p drops: 1 seed per μ and rate (benchmarks/ratedrop); z* at energy φ_J: "
        "seeds 1-3 (μ = 0: 2-3) of the 1e-5 rungs.",
        f"- CPU: the ladder runs whose rows enter each N's estimates (cpu + unloading "
        f"seconds in ladder.csv): {tot.get(1000, math.nan):.1f} CPU-h for N = 1000, "
        f"{tot.get(4096, math.nan):.1f} CPU-h for N = 4096 (which includes N = 1000's; "
        "per μ in the last column). A single `accurate`-preset run per μ and seed costs "
        "0.58/12 CPU-h at N = 1000 (BENCHMARKS.md); its cell carries the seed spread above.",
        noise_bullet(noise_table()), ""]
    return "\n".join(lines)


def main() -> None:
    df, md = build()
    DOCS.mkdir(exist_ok=True)
    df.to_csv(DOCS / "table12_2.csv", index=False, float_format="%.6g")
    (DOCS / "table12_2.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
