"""The viscosity claim of Figure 12.5, measured in both readings of "keeping all inputs as shown
in Table 12.1" (issue 10, item 5).

The chapter: "higher [gamma_n] values leading to a slower decay rate of E_k/E_p". The sweep
``inputs/sweeps/viscosity_claim.toml`` varies gamma_n in the window (mu = 0.1, N = 500, one
p_z packing prepared with Table 12.1) with

* ``scaled``: gamma_b/gamma_n = 0.1 and gamma_br/gamma_n = 0.02 kept (the shipped ``gamma_n``
  study), so the background damping grows with gamma_n;
* ``fixed``: gamma_b = 100, gamma_br = 20 held at Table 12.1's absolute values.

Every counted event of every window (``lmpflow.post.transitions.detect``, the report's detector)
gives a decay rate lambda_t (E_k/E_p = b [1 + A exp(-lambda_t t)] after the peak); the trend
ln lambda = a + b ln gamma_n is fitted per reading over events, with a bootstrap error
(:func:`lmpflow.post.transitions.decay_trend`). For scale, the damping rates of one contact of the
mean pair (energy, underdamped: gamma_n/m_r) and of the background on a mean sphere
(2 gamma_b/m) are listed.

Run: ``.venv/bin/python analysis/viscosity_claim.py [--append BENCHMARKS.md]`` (runs or reuses
the 14 runs, about 20 min of CPU); ``--from-csv`` redraws from ``benchmarks/viscosity/``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

import lmpflow
from lmpflow.io.tables import emit
from lmpflow.model.physics import reduced_mass
from lmpflow.post.transitions import counted, decay_trend

OUT = Path(__file__).resolve().parents[1] / "benchmarks" / "viscosity"
TABLE_12_1 = {"gamma_b": 100.0, "gamma_br": 20.0, "density": 2000.0}


def reading(gamma_n: float, ratio_b: float) -> list[str]:
    """The readings a run belongs to (gamma_n = 1000 is in both)."""
    out = []
    if math.isclose(ratio_b, 0.1):
        out.append("scaled")
    if math.isclose(ratio_b * gamma_n, TABLE_12_1["gamma_b"]):
        out.append("fixed")
    return out


def collect(analyses: list) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(events, runs): one row per counted event and per run, with its readings."""
    events, runs = [], []
    for a in analyses:
        mat = a.scene.material
        g, rb = float(mat.gamma_n), float(mat.gammab_over_gamman)
        ev = counted(a.events)
        base = a.transitions.baseline
        for r in reading(g, rb):
            runs.append({"reading": r, "gamma_n": g, "gamma_b": rb * g,
                         "events": len(ev), "baseline_median": float(np.nanmedian(base))
                         if len(base) else np.nan, "run": a.run_dir.name})
            for e in ev.itertuples():
                events.append({"reading": r, "gamma_n": g, "gamma_b": rb * g,
                               "decay_rate_t": float(e.decay_rate_t),
                               "peak_ratio": float(e.peak_ratio), "p_peak": float(e.p_peak),
                               "run": a.run_dir.name})
    return pd.DataFrame(events), pd.DataFrame(runs)


def per_value(events: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Median decay rate per (reading, gamma_n), with the 16-84% range of the events, next to
    the contact and background damping rates of a mean sphere."""
    m = 4.0 / 3.0 * math.pi * TABLE_12_1["density"]  # mean sphere, r = 1
    m_r = reduced_mass(m, m)
    rows = []
    for (r, g), grp in runs.groupby(["reading", "gamma_n"]):
        lam = events[(events["reading"] == r) & (events["gamma_n"] == g)]["decay_rate_t"]
        lam = lam[np.isfinite(lam) & (lam > 0)]
        gb = float(grp["gamma_b"].iloc[0])
        rows.append({"reading": r, "gamma_n": g, "gamma_b": gb,
                     "events": int(grp["events"].sum()),
                     "decay_median": float(np.median(lam)) if len(lam) else np.nan,
                     "decay_p16": float(np.percentile(lam, 16)) if len(lam) else np.nan,
                     "decay_p84": float(np.percentile(lam, 84)) if len(lam) else np.nan,
                     "contact_rate": g / m_r, "background_rate": 2 * gb / m,
                     "baseline_median": float(grp["baseline_median"].median())})
    return pd.DataFrame(rows)


def trends(events: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame([{"reading": r, **decay_trend(g["gamma_n"], g["decay_rate_t"])}
                         for r, g in events.groupby("reading")])


def figure(events: pd.DataFrame, table: pd.DataFrame, path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.2))
    ax = fig.subplots()
    for (r, colour, dx) in (("scaled", "tab:blue", 0.96), ("fixed", "tab:red", 1.04)):
        ev = events[events["reading"] == r]
        ax.scatter(ev["gamma_n"] * dx, ev["decay_rate_t"], s=10, alpha=0.35, color=colour)
        t = table[table["reading"] == r].sort_values("gamma_n")
        ax.errorbar(t["gamma_n"] * dx, t["decay_median"],
                    yerr=[t["decay_median"] - t["decay_p16"], t["decay_p84"] - t["decay_median"]],
                    color=colour, marker="o", capsize=3,
                    label=f"{r}: gamma_b = {'0.1 gamma_n' if r == 'scaled' else '100'}")
    t = table[table["reading"] == "scaled"].sort_values("gamma_n")
    ax.plot(t["gamma_n"], t["contact_rate"], "k--", lw=1, label="gamma_n/m_r (one contact)")
    ax.set(xscale="log", yscale="log", xlabel="gamma_n", ylabel="decay rate lambda_t of E_k/E_p",
           title="Decay after events against gamma_n (mu = 0.1, N = 500)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def markdown(table: pd.DataFrame, tr: pd.DataFrame, fig: str) -> str:
    lines = ["## The viscosity claim (Figure 12.5, issue 10 item 5)", "",
             "Produced by `.venv/bin/python analysis/viscosity_claim.py` (sweep "
             "`inputs/sweeps/viscosity_claim.toml`: mu = 0.1, N = 500, gamma_n varied in the "
             "window from one p_z packing of Table 12.1; CSVs in `benchmarks/viscosity/`). "
             "Decay rate lambda_t of every counted event (E_k/E_p = b [1 + A exp(-lambda_t t)] "
             "after its peak); median and 16-84% range of the events; trend ln lambda = a + b "
             "ln gamma_n over events, bootstrap error. For scale: the energy damping rate of "
             "one contact of the mean pair, gamma_n/m_r, and of the background on a mean "
             "sphere, 2 gamma_b/m.", "",
             "| reading | gamma_n | gamma_b | events | lambda_t median [16-84%] | "
             "gamma_n/m_r | 2 gamma_b/m |", "|---|---|---|---|---|---|---|"]
    for r in table.sort_values(["reading", "gamma_n"]).itertuples():
        lines.append(f"| {r.reading} | {r.gamma_n:g} | {r.gamma_b:g} | {r.events} | "
                     f"{r.decay_median:.3g} [{r.decay_p16:.3g}, {r.decay_p84:.3g}] | "
                     f"{r.contact_rate:.3g} | {r.background_rate:.3g} |")
    lines += ["", "| reading | trend b (lambda ~ gamma_n^b) | events | bootstrap share of the "
              "other sign |", "|---|---|---|---|"]
    for r in tr.itertuples():
        lines.append(f"| {r.reading} | {r.b:.2f} ± {r.b_err:.2f} | {r.n_events} | "
                     f"{r.p_other_sign:.3f} |")
    lines += ["", f"![decay against gamma_n]({fig})", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from-csv", action="store_true")
    ap.add_argument("--append", type=Path, default=None)
    ap.add_argument("--out", default="runs/viscosity_claim")
    args = ap.parse_args()
    if args.from_csv:
        events = pd.read_csv(OUT / "events.csv")
        table = pd.read_csv(OUT / "per_gamma_n.csv")
    else:
        events, runs = collect(lmpflow.study("viscosity_claim", args.out))
        table = per_value(events, runs)
        OUT.mkdir(parents=True, exist_ok=True)
        events.to_csv(OUT / "events.csv", index=False)
        table.to_csv(OUT / "per_gamma_n.csv", index=False)
    tr = trends(events)
    tr.to_csv(OUT / "trend.csv", index=False)
    fig = figure(events, table, OUT / "decay.png")
    text = markdown(table, tr, str(fig.relative_to(OUT.parents[1])))
    emit(text, args.append)


if __name__ == "__main__":
    main()
