"""Issue 29 item 2: the rattler rule behind C_J at mu = 1, re-applied to saved series.

No run: every finished run of ``causes.py`` (``runs/mercury_causes``: the shipped ``default``
scene at N = 1000, mu = 1; baseline seeds 1-5, prep_frictionless and gas_slow seeds 1-3) and
the rate ladder's committed mu = 1 series (``benchmarks/convergence/series``: N = 1000 loaded
at 1e-5 with its unloading, seeds 1-3; N = 4096 at 1e-4, dt x 2, unloading at I <= 3e-5,
seeds 1-3) already store z (every sphere), z* under the iterated < 2 rule (``z_star_2``), the
iterated < 4 = d+1 rule (``z_star_4``) and one < 4 pass (``z_star_4_once``) at every sample.
Each rule is one change of the C that C_J is read from; the packing is the same, so
**Delta phi_z = 0 exactly** (the rule is post-processing, it does not act on the dynamics).

For each rule and estimator (lmpflow.post.jamming's own): C_J_p0 (z* -> p = 0 on loading),
C_J_at_phi_p0 (z* at phi_J_p0 on loading), C_J_at_phi_energy (z* at the chapter's energy
phi_J on loading: the chapter's "coordination number at jamming" read at its own phi_J),
C_J_p0_unload and C_J_p0_unload_low (unloading; quasi-static windows next to p = 0).
A failed fit is kept at the value it would have had and counted as failed.

    .venv/bin/python analysis/mercury/rattler.py

writes benchmarks/mercury/rattler.csv (one row per series, rule and estimator) and
benchmarks/mercury/rattler.md. Cost: ~1 CPU minute (fits only).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.io.store import read_run
from lmpflow.post import jamming
from lmpflow.post import summary as summ

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks" / "mercury"
CAUSES = ROOT / "runs" / "mercury_causes"
SERIES = ROOT / "benchmarks" / "convergence" / "series"
COMMAND = ".venv/bin/python analysis/mercury/rattler.py"

RULES = {"none": "z", "rule2": "z_star_2", "rule4": "z_star_4", "rule4_once": "z_star_4_once"}
"""The rattler rules: column of the series each reads C from."""
RULE_TEXT = {"none": "no exclusion (z = 2 N_c / N, every sphere)",
             "rule2": "iterated removal of spheres with < 2 contacts (lmpflow's frictional "
                      "default, rattler_rule(mu > 0))",
             "rule4": "iterated removal of spheres with < d+1 = 4 contacts (lmpflow's "
                      "frictionless default)",
             "rule4_once": "one pass: spheres with < 4 contacts removed once, not iterated"}
ESTIMATORS = ("C_J_p0", "C_J_at_phi_p0", "C_J_at_phi_energy", "C_J_p0_unload",
              "C_J_p0_unload_low")

SOURCES: list[tuple[str, str, tuple[int, ...]]] = [
    ("default (baseline)", "baseline", (1, 2, 3, 4, 5)),
    ("default, frictionless prep", "prep_frictionless", (1, 2, 3)),
    ("default, gas at 1e-3", "gas_slow", (1, 2, 3)),
    ("ladder N=1000, 1e-5", "mu1_rate1e-05_seed{s}_n1000.npz", (1, 2, 3)),
    ("ladder N=4096, 1e-4", "mu1_rate0.0001_seed{s}_n4096_dt2_I3e-05.npz", (1, 2, 3)),
    ("ladder N=1000, 1e-4, dt x1", "mu1_rate0.0001_seed{s}_n1000.npz", (1, 2, 3)),
    ("ladder N=1000, 1e-4, dt x2", "mu1_rate0.0001_seed{s}_n1000_dt2_I0.001.npz", (1, 2, 3)),
]
DT_PAIR = ("ladder N=1000, 1e-4, dt x1", "ladder N=1000, 1e-4, dt x2")
"""The time step as one change: the ladder's 1e-4 rung at dt = 0.0037 (the chapter's) and the
accuracy front's at dt x 2, same seeds, the whole run (preparation included) at its dt; the
unloading bounds differ (I_v <= 3e-4 and 1e-3), so only the loading side is compared."""


def _branches(source: str, seed: int) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """(loading, unloading) series of one run, or None where it is not there."""
    if source.endswith(".npz"):
        path = SERIES / source.format(s=seed)
        if not path.exists():
            return None
        z = np.load(path)
        return tuple(pd.DataFrame({k.split("/", 1)[1]: z[k] for k in z.files
                                   if k.startswith(part + "/")})
                     for part in ("load", "unload"))  # type: ignore[return-value]
    out = CAUSES / f"{source}_s{seed}"
    if not (out / "observables.h5").exists():
        return None
    data = read_run(out, snapshots=False)
    types = summ.stage_types(data.scene)
    df = data.series.copy()
    if data.scene.stages[0].type == "restart":  # causes_from_prep: its loading is branch 1
        df["branch"] = df["branch"] - 1
    return summ.loading_branch(df, types), summ.unloading_branch(df, types)


def _value(e: jamming.Estimate) -> tuple[float, float, bool]:
    """(value, err, failed): a failed fit's 'value would be' kept, marked failed."""
    if e.value is not None:
        return float(e.value), float(e.err or math.nan), bool(e.flag)
    m = e.flag.rsplit("value would be ", 1)
    v = float(m[1].rstrip(")")) if len(m) == 2 else math.nan
    return v, math.nan, True


def rows_of(label: str, source: str, seed: int) -> list[dict]:
    got = _branches(source, seed)
    if got is None:
        return []
    load, unload = got
    phi, p, r = (load[k].to_numpy() for k in ("phi", "p", "ek_ep"))
    pj = {"p0": jamming.phi_j_from_pressure(phi, p),
          "energy": jamming.energy_criterion(phi, p, r, 1e-5)}
    kz = int(np.flatnonzero(p >= 0.022)[0]) if (p >= 0.022).any() else None
    base = {"source": label, "seed": seed,
            "phi_z": float(phi[kz]) if kz is not None else math.nan,
            "phi_J_p0": pj["p0"].value, "phi_J_energy": pj["energy"].value}
    out = []
    for rule, col in RULES.items():
        if col not in load:
            continue
        c = load[col].to_numpy()
        ests = {"C_J_p0": jamming.coordination_at_jamming(p, c),
                "C_J_at_phi_p0": jamming.coordination_at_phi(phi, c, pj["p0"]),
                "C_J_at_phi_energy": jamming.coordination_at_phi(phi, c, pj["energy"])}
        if len(unload):
            up, uc = unload["p"].to_numpy(), unload[col].to_numpy()
            ests["C_J_p0_unload"] = jamming.coordination_at_jamming(up, uc)
            ests["C_J_p0_unload_low"] = jamming.coordination_quasistatic(
                up, uc, unload["ek_ep"].to_numpy())
        for name, e in ests.items():
            v, err, failed = _value(e)
            flag = e.flag
            if v == 0.0:  # every sphere removed: no C to read
                v, err, failed, flag = math.nan, math.nan, True, "emptied: every sphere a rattler"
            out.append({**base, "rule": rule, "estimator": name, "value": v, "err": err,
                        "failed": failed, "flag": flag})
    return out


def _paired(df: pd.DataFrame, rule: str, ref: str = "rule2") -> tuple[float, float, int]:
    """Mean and standard error over seeds of (value under ``rule`` - under ``ref``)."""
    a = df[df["rule"] == rule].set_index("seed")["value"]
    b = df[df["rule"] == ref].set_index("seed")["value"]
    d = (a - b).dropna()
    if not len(d):
        return math.nan, math.nan, 0
    se = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan
    return float(d.mean()), se, len(d)


def _ms(d: pd.Series, sd: bool = False) -> tuple[float, float, int]:
    """Mean and standard error (``sd``: standard deviation) of the finite values."""
    d = d.dropna()
    if not len(d):
        return math.nan, math.nan, 0
    s = float(d.std(ddof=1)) if len(d) > 1 else math.nan
    return float(d.mean()), s if sd else s / math.sqrt(len(d)), len(d)


def _pm(m: float, s: float, n: int, nd: int = 2) -> str:
    if not math.isfinite(m):
        return "–"
    return f"{m:+.{nd}f} ± {s:.{nd}f} (n={n})" if math.isfinite(s) else f"{m:+.{nd}f} (n={n})"


def write(df: pd.DataFrame) -> None:
    df.to_csv(BENCH / "rattler.csv", index=False)
    lines = ["## The rattler rule behind C_J at mu = 1 (issue 29 item 2)", "",
             f"Regenerate: `{COMMAND}` (no runs: re-applies each rule to the saved series; "
             "~1 CPU minute). Per series, rule and estimator: `rattler.csv`. Sources: "
             + "; ".join(f"{lab} (seeds {', '.join(map(str, s))})" for lab, _, s in SOURCES)
             + ". The rule is post-processing: **Delta phi_z = 0 exactly** for every rule "
             "(the same packings).", "",
             "Rules: " + "; ".join(f"`{k}` = {v}" for k, v in RULE_TEXT.items()) + ".", "",
             "### C_J by rule (mean ± sd over seeds; failed fits kept at their would-be "
             "value, counted in 'failed')", "",
             "| source | estimator | " + " | ".join(RULES) + " | failed (of runs) |",
             "|---|---|" + "---|" * len(RULES) + "---|"]
    for lab, _, _ in SOURCES:
        sub = df[df["source"] == lab]
        for est in ESTIMATORS:
            e = sub[sub["estimator"] == est]
            if not len(e):
                continue
            cells = []
            for rule in RULES:
                v = e[e["rule"] == rule]["value"].dropna()
                cells.append("–" if not len(v) else
                             f"{v.mean():.2f} ± {v.std(ddof=1):.2f}" if len(v) > 1
                             else f"{v.mean():.2f}")
            fails = " / ".join(f"{int(e[e['rule'] == r]['failed'].sum())}"
                               for r in RULES)
            lines.append(f"| {lab} | {est} | " + " | ".join(cells) +
                         f" | {fails} of {e['seed'].nunique()} |")
    lines += ["", "### Paired effect of the rule against lmpflow's frictional default (rule2): "
              "Delta C_J, mean ± s.e. over seeds; Delta phi_z = 0", "",
              "| source | estimator | Δ none | Δ rule4 | Δ rule4_once |", "|---|---|---|---|---|"]
    for lab, _, _ in SOURCES:
        sub = df[df["source"] == lab]
        for est in ESTIMATORS:
            e = sub[sub["estimator"] == est]
            if len(e):
                lines.append(f"| {lab} | {est} | " + " | ".join(
                    _pm(*_paired(e, r)) for r in ("none", "rule4", "rule4_once")) + " |")
    lines += ["", "### The estimator instead of the rule: C_J read at the energy-criterion phi_J "
              "(rule2), paired per seed", "",
              "| source | phi_J_energy - phi_J_p0 | C_J_at_phi_energy - C_J_p0 | "
              "C_J_at_phi_energy - C_J_at_phi_p0 | C_J_at_phi_energy |", "|---|---|---|---|---|"]
    for lab, _, _ in SOURCES:
        e = df[(df["source"] == lab) & (df["rule"] == "rule2")]
        v = e.pivot(index="seed", columns="estimator", values="value")
        g = e.groupby("seed")[["phi_J_energy", "phi_J_p0"]].first()
        cells = [_pm(*_ms(g["phi_J_energy"] - g["phi_J_p0"]), nd=4)]
        cells += [_pm(*_ms(v["C_J_at_phi_energy"] - v[k])) for k in ("C_J_p0", "C_J_at_phi_p0")]
        m, s, n = _ms(v["C_J_at_phi_energy"], sd=True)
        cells.append(f"{m:.2f} ± {s:.2f} sd (n={n})")
        lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    a, b = DT_PAIR
    lines += ["", "### The time step: dt x 2 against dt x 1 (ladder, mu = 1, N = 1000, loading "
              "at 1e-4, seeds 1-3, paired; rule2)", "",
              "| quantity | dt x 1 (mean ± sd) | Δ (dt x 2 - dt x 1), mean ± s.e. |",
              "|---|---|---|"]
    for q, est in (("phi_z", None), ("phi_J_p0", None), ("phi_J_energy", None),
                   ("C_J_p0", "C_J_p0"), ("C_J_at_phi_p0", "C_J_at_phi_p0"),
                   ("C_J_at_phi_energy", "C_J_at_phi_energy")):
        sel = df[df["rule"] == "rule2"]
        sel = sel[sel["estimator"] == (est or "C_J_p0")]
        col = "value" if est else q
        x = sel[sel["source"] == a].set_index("seed")[col]
        y = sel[sel["source"] == b].set_index("seed")[col]
        m0, s0, n0 = _ms(x, sd=True)
        nd = 2 if est else 4
        lines.append(f"| {q} | {m0:.{nd}f} ± {s0:.{nd}f} (n={n0}) | {_pm(*_ms(y - x), nd=nd)} |")
    lines += ["", NOTES.strip(), ""]
    (BENCH / "rattler.md").write_text("\n".join(lines))


NOTES = """
### Reading (measured 2026-12-22)

- **The chapter's definition.** 12.3.1 calls C "the average number of contacts of a particle"
  and says that with friction "C decreases, approaching the value of four"; it names no
  rattler rule and no estimator of C_J beyond "coordination number at jamming", where phi_J is
  its energy criterion (first phi on loading with E_k/E_p < 1e-5).
- **No rattler rule is the cause: every alternative lowers C_J, away from the chapter.**
  Against rule2 (lmpflow's frictional default), paired per seed, on the ladder at 1e-5
  (N = 1000, 3 seeds) and the default scene (N = 1000, 5 seeds): `none` (the chapter's words
  read literally) moves C_J_p0 by -1.24 ± 0.22 and -1.76 ± 0.19 (it lands at 1.8-2.8, not
  "approaching four"); `rule4_once` by -0.35 ± 0.13 and -0.64 ± 0.03; `rule4` iterated by
  -0.77 ± 0.72 and -0.40 ± 0.29 on the p -> 0 fits, and at phi_J itself it removes every
  sphere ("emptied": a frictional packing at jamming is below the d+1 = 4 it demands). The
  gap is +0.5. The same holds at N = 4096 (3 seeds): -1.64 ± 0.01, -0.44 ± 0.07, -0.45 ± 0.21.
- **The estimator is: z* read at the energy-criterion phi_J.** z* rises steeply above
  jamming (on the ladder at 1e-5, by 0.74 ± 0.05 over the 0.0028 ± 0.0001 between phi_J_p0
  and phi_J_energy: dz*/dphi ~ 260), so the C_J a reader gets depends on which phi_J it is
  read at. On the ladder at 1e-5 (N = 1000, 3 seeds), C_J_at_phi_energy = **4.54 ± 0.02**
  (sd), +0.55 ± 0.06 above C_J_p0 (3.99): the size of issue 29's gap (its 4.05 "about 0.5
  below" the chapter). It is a rate-dependent reading, not a jamming-point property: at 1e-4
  the energy phi_J is 0.018-0.022 past phi_J_p0 and z* there is 5.0-5.1 (+1.3 to +1.6), and at
  1e-6 (the ladder's slow rung, seed 1) the two phi_J agree within 0.0005, so it tends to
  C_J_p0 as the rate falls. The chapter's C_J at mu = 1 is thus consistent with z* at its
  energy-criterion phi_J at an effective rate near 1e-5 (its E_k/E_p, 400x ours, also points
  to a loading faster than its stated 1e-7: issue 29, benchmarks/ratedrop), not with a
  different rattler rule. Not a measured cause of the chapter's value (its table is withheld
  here and its rate not known), but the one reading found that reproduces it.
- **Choices.** The rule stays a config key, `output.rattler_min_contacts` (None = 4 if mu = 0
  else 2: `lmpflow.model.config.rattler_rule`); every summary also reports C_J under rule2,
  rule4 and rule4_once (`C_J_p0_rule2`, ...) and now `C_J_at_phi_energy` (z* at the energy
  phi_J, flagged with that phi_J's rate contamination). The default rule is unchanged: rule2
  is the only rule whose frictional C_J -> p = 0 is defined at N = 1000 (rule4 empties the
  packing, `none` counts spheres that carry no load), and identities and stores stay as they
  are. Table 12.2 reports C_J -> p = 0 (the jamming point's own) and z* at the energy phi_J
  beside it.
- **The time step is not the cause.** Doubling dt (ladder, 1e-4, seeds 1-3, paired) moves
  phi_z and the C_J estimators by far less than the gaps (table above); lmpflow's dt is the
  chapter's 0.0037 already. A halved dt on the `default` scene is `dt_half` in causes.md.
- **Not tried: the size distribution** (uniform in r, lmpflow's and the chapter's "uniform
  size distribution", against uniform in volume or by number of a given volume): it needs a
  generate option in lmpflow.model.config (owned elsewhere this session) and new runs.
"""


def main() -> None:
    rows = [r for lab, src, seeds in SOURCES for s in seeds for r in rows_of(lab, src, s)]
    write(pd.DataFrame(rows))
    print((BENCH / "rattler.md").read_text())


if __name__ == "__main__":
    main()
