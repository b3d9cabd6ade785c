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

The same for gamma_t (claim C8b, "a larger gamma_t slows the decay, less than gamma_n";
Figure 12.6): ``--study gamma_t`` reads the shipped ``gamma_t`` study
(``inputs/sweeps/gamma_t.toml``: gamma_t/gamma_n = 0.01 ... 2 in the window from the p_z
packings of mu = 1e-4, 0.1 and 1, gamma_n = 1000, gamma_b = 100 and gamma_br = 20 held, so
the "fixed" reading of the background), and fits ln lambda = a + b ln gamma_t over the events
of each mu. C8b compares the mu = 0.1 trend (the gamma_n study's mu) with the gamma_n one.
Writes ``events_gamma_t.csv``, ``per_gamma_t.csv``, ``trend_gamma_t.csv``,
``decay_gamma_t.png`` and the section ``gamma_t.md``.

Run: ``.venv/bin/python analysis/viscosity_claim.py [--append BENCHMARKS.md]`` (runs or reuses
the 14 runs, about 20 min of CPU); ``--from-csv`` redraws from ``benchmarks/viscosity/``.
``.venv/bin/python analysis/viscosity_claim.py --study gamma_t`` (runs or reuses the 15
branches of ``runs/gamma_t``, seconds when they are done; ``--from-csv`` as above).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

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
        _median_bars(ax, t["gamma_n"] * dx, t, color=colour,
                     label=f"{r}: gamma_b = {'0.1 gamma_n' if r == 'scaled' else '100'}")
    t = table[table["reading"] == "scaled"].sort_values("gamma_n")
    ax.plot(t["gamma_n"], t["contact_rate"], "k--", lw=1, label="gamma_n/m_r (one contact)")
    return _save_decay(fig, ax, "gamma_n",
                       "Decay after events against gamma_n (mu = 0.1, N = 500)", path)


def _median_bars(ax: Any, x: pd.Series, t: pd.DataFrame, **kw: Any) -> None:
    """The median decay rate per value with its 16-84 % range of events."""
    ax.errorbar(x, t["decay_median"], yerr=[t["decay_median"] - t["decay_p16"],
                                            t["decay_p84"] - t["decay_median"]],
                marker="o", capsize=3, **kw)


def _save_decay(fig: Any, ax: Any, xlabel: str, title: str, path: Path) -> Path:
    """Log axes, labels and legend of a decay-rate figure, saved to ``path``."""
    ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel="decay rate lambda_t of E_k/E_p",
           title=title)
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


# -- gamma_t (claim C8b) ------------------------------------------------------------------
GAMMA_T_MU = 0.1
"""The mu of the gamma_n study: the gamma_t trend C8b compares with it is this mu's."""


def branch_cpu(run_dir: Path) -> float:
    """CPU seconds a finished run recorded in its state file (nan if none)."""
    import json

    try:
        return float(json.loads((run_dir / "state.json").read_text())["cpu_seconds"])
    except (OSError, KeyError, TypeError, ValueError):
        return math.nan


def collect_gamma_t(analyses: list) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(events, runs) of the gamma_t study: one row per counted event and per run, reading
    "fixed" (gamma_n and the background held)."""
    events, runs = [], []
    for a in analyses:
        mat = a.scene.material
        g, ratio, mu = float(mat.gamma_n), float(mat.gammat_over_gamman), float(mat.mu)
        ev = counted(a.events)
        base = a.transitions.baseline
        common = {"reading": "fixed", "mu": mu, "gamma_n": g, "gamma_t": ratio * g,
                  "gammat_over_gamman": ratio, "gamma_b": float(mat.gammab_over_gamman) * g,
                  "rate": float(a.params["strain_rate"]), "n": int(a.params["n"])}
        runs.append({**common, "events": len(ev), "baseline_median":
                     float(np.nanmedian(base)) if len(base) else np.nan,
                     "cpu_s": branch_cpu(Path(a.run_dir)), "run": a.run_dir.name})
        for e in ev.itertuples():
            events.append({**common, "decay_rate_t": float(e.decay_rate_t),
                           "peak_ratio": float(e.peak_ratio), "p_peak": float(e.p_peak),
                           "undershoot": bool(e.undershoot), "run": a.run_dir.name})
    return pd.DataFrame(events), pd.DataFrame(runs)


def per_value_t(events: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Median decay rate per (mu, gamma_t) with the 16-84% range of the events, beside the
    tangential damping rate of one contact of the mean pair (gamma_t/m_r, sliding without
    rolling) and of the background on a mean sphere (2 gamma_b/m)."""
    m = 4.0 / 3.0 * math.pi * TABLE_12_1["density"]
    m_r = reduced_mass(m, m)
    rows = []
    for (mu, gt), grp in runs.groupby(["mu", "gamma_t"]):
        sel = (events["mu"] == mu) & (events["gamma_t"] == gt) if len(events) else []
        lam = events[sel]["decay_rate_t"] if len(events) else pd.Series(dtype=float)
        lam = lam[np.isfinite(lam) & (lam > 0)]
        gb = float(grp["gamma_b"].iloc[0])
        rows.append({"reading": "fixed", "mu": mu, "gamma_t": gt,
                     "gammat_over_gamman": float(grp["gammat_over_gamman"].iloc[0]),
                     "events": int(grp["events"].sum()),
                     "decay_median": float(np.median(lam)) if len(lam) else np.nan,
                     "decay_p16": float(np.percentile(lam, 16)) if len(lam) else np.nan,
                     "decay_p84": float(np.percentile(lam, 84)) if len(lam) else np.nan,
                     "contact_rate_t": gt / m_r, "background_rate": 2 * gb / m,
                     "baseline_median": float(grp["baseline_median"].median()),
                     "cpu_s": float(grp["cpu_s"].sum())})
    return pd.DataFrame(rows)


def trends_t(events: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """ln lambda = a + b ln gamma_t over the events of each mu (bootstrap error), with the
    runs' rate, N and branch CPU seconds."""
    rows = []
    for mu, r in runs.groupby("mu"):
        ev = events[events["mu"] == mu] if len(events) else events
        tr = (decay_trend(ev["gamma_t"], ev["decay_rate_t"]) if len(ev) else
              {"b": np.nan, "b_err": np.nan, "n_events": 0, "p_other_sign": np.nan})
        rows.append({"reading": "fixed", "mu": mu, **tr,
                     "rate": float(r["rate"].iloc[0]), "n": int(r["n"].iloc[0]),
                     "runs": len(r), "cpu_s": float(r["cpu_s"].sum())})
    return pd.DataFrame(rows)


def figure_t(events: pd.DataFrame, table: pd.DataFrame, path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.2))
    ax = fig.subplots()
    for mu, colour, dx in ((1e-4, "tab:green", 0.96), (0.1, "tab:blue", 1.0),
                           (1.0, "tab:red", 1.04)):
        ev = events[events["mu"] == mu]
        t = table[(table["mu"] == mu) & np.isfinite(table["decay_median"])]
        if not len(t):
            continue
        ax.scatter(ev["gamma_t"] * dx, ev["decay_rate_t"], s=10, alpha=0.35, color=colour)
        t = t.sort_values("gamma_t")
        _median_bars(ax, t["gamma_t"] * dx, t, color=colour, label=f"mu = {mu:g}")
    return _save_decay(fig, ax, "gamma_t",
                       "Decay after events against gamma_t (gamma_n = 1000, N = 500)", path)


def markdown_t(table: pd.DataFrame, tr: pd.DataFrame, fig: str) -> str:
    lines = ["## The gamma_t claim (Figure 12.6, claim C8b)", "",
             "Produced by `.venv/bin/python analysis/viscosity_claim.py --study gamma_t` (sweep "
             "`inputs/sweeps/gamma_t.toml`: N = 500, gamma_t/gamma_n varied in the window from "
             "the p_z packing of each mu, gamma_n = 1000 and the background gamma_b = 100, "
             "gamma_br = 20 held; CSVs `benchmarks/viscosity/*gamma_t*`). Decay rate lambda_t "
             "of every counted event as for gamma_n above; median and 16-84% range of the "
             "events; trend ln lambda = a + b ln gamma_t over the events of each mu, bootstrap "
             "error (the events of one mu are the same packing's rearrangements at each "
             "gamma_t, so they are not independent across gamma_t: the error is a lower "
             "bound). C8b compares the mu = 0.1 trend with the gamma_n one.", "",
             "| mu | gamma_t/gamma_n | events | lambda_t median [16-84%] | gamma_t/m_r |",
             "|---|---|---|---|---|"]
    for r in table.sort_values(["mu", "gamma_t"]).itertuples():
        lam = (f"{r.decay_median:.3g} [{r.decay_p16:.3g}, {r.decay_p84:.3g}]"
               if np.isfinite(r.decay_median) else "–")
        lines.append(f"| {r.mu:g} | {r.gammat_over_gamman:g} | {r.events} | {lam} | "
                     f"{r.contact_rate_t:.3g} |")
    lines += ["", "| mu | trend b (lambda ~ gamma_t^b) | events | bootstrap share of the other "
              "sign |", "|---|---|---|---|"]
    for r in tr.itertuples():
        b = f"{r.b:.2f} ± {r.b_err:.2f}" if np.isfinite(r.b) else "– (too few events)"
        other = f"{r.p_other_sign:.3f}" if np.isfinite(r.p_other_sign) else "–"
        lines.append(f"| {r.mu:g} | {b} | {r.n_events} | {other} |")
    lines += ["", f"![decay against gamma_t]({fig})", ""]
    return "\n".join(lines)


def main_gamma_t(from_csv: bool, out: str, append: Path | None) -> None:
    """``--study gamma_t``: the CSVs, figure and section ``gamma_t.md`` of the gamma_t study."""
    if from_csv:
        events = pd.read_csv(OUT / "events_gamma_t.csv")
        runs = pd.read_csv(OUT / "runs_gamma_t.csv")
    else:
        events, runs = collect_gamma_t(lmpflow.study("gamma_t", out))
        OUT.mkdir(parents=True, exist_ok=True)
        events.to_csv(OUT / "events_gamma_t.csv", index=False)
        runs.to_csv(OUT / "runs_gamma_t.csv", index=False)
    table = per_value_t(events, runs)
    table.to_csv(OUT / "per_gamma_t.csv", index=False)
    tr = trends_t(events, runs)
    tr.to_csv(OUT / "trend_gamma_t.csv", index=False)
    fig = figure_t(events, table, OUT / "decay_gamma_t.png")
    text = markdown_t(table, tr, str(fig.relative_to(OUT.parents[1])))
    (OUT / "gamma_t.md").write_text(text)
    emit(text, append)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from-csv", action="store_true")
    ap.add_argument("--append", type=Path, default=None)
    ap.add_argument("--study", choices=("gamma_n", "gamma_t"), default="gamma_n",
                    help="gamma_n: the viscosity_claim sweep (C8a); gamma_t: the gamma_t "
                    "study (C8b)")
    ap.add_argument("--out", default=None,
                    help="the sweep folder (default runs/viscosity_claim or runs/gamma_t)")
    args = ap.parse_args()
    if args.study == "gamma_t":
        main_gamma_t(args.from_csv, args.out or "runs/gamma_t", args.append)
        return
    args.out = args.out or "runs/viscosity_claim"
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
