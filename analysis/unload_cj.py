"""C_J against the unloading's own rate (issue 10), packing by packing: the ladder's
unloading (I_v <= 3e-4, rate at least 1e-6) against the slow one (I_v <= 3e-5, rate at least
the chapter's 1e-7), both from the same p_z packings: the rungs loaded at 1e-4 (N = 1000,
the chapter's dt) that have both.

Near p -> 0 the ladder's unloading is dynamic (E_k/E_p ~ 0.1 at p ~ 1e-5 for mu = 0): it
opens contacts that a quasi-static unloading keeps. The quasi-static C_J
(:func:`lmpflow.post.jamming.coordination_quasistatic`, Table 12.2's) then fails on it and
reads the slow one; C_J from the windows above 1e-4 (:func:`coordination_at_jamming`) is
shown beside it, with z* read directly at 1e-5 <= p <= 3e-5.

Both unloadings are runs of the rate ladder (``lmpflow bench convergence ... --phase
unload``, rows in ``benchmarks/convergence/unload_rate.csv``); this script only tabulates:
``.venv/bin/python analysis/unload_cj.py [--append FILE]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.bench import convergence as cv
from lmpflow.io.tables import emit

CSV = Path(__file__).resolve().parents[1] / "benchmarks" / "convergence"
RATES = (cv.UNLOAD_MAX_INERTIAL, cv.UNLOAD_SLOW_IMAX)
C = cv.TABLE_C


def pairs(rows: pd.DataFrame) -> pd.DataFrame:
    """The unloadings of the rungs loaded at 1e-4 (chapter's dt) unloaded at both RATES."""
    r = cv.unload_rate_defaults(rows)
    r = r[(r["rate"] == 1e-4) & (r["dt_factor"] == 1.0) & r["max_inertial"].isin(RATES)]
    both = r.groupby("rung")["max_inertial"].transform("nunique") == len(RATES)
    return r[both].sort_values(["mu", "rung", "max_inertial"],
                               ascending=[True, True, False]).reset_index(drop=True)


def _pm(v: float, e: float, digits: int = 2) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.{digits}f} ± {e:.{digits}f}" if np.isfinite(e) else f"{v:.{digits}f}"


def _estimate(r: pd.Series, col: str) -> str:
    flag = r.get(f"{col}_flag")
    flag = flag if isinstance(flag, str) else ""
    if np.isfinite(r.get(col, np.nan)):
        return _pm(r[col], r[f"{col}_err"])
    return f"failed ({flag.removeprefix('failed: ').split(' (')[0]})" if flag else "–"


def shifts(df: pd.DataFrame, col: str) -> str:
    """Per mu, slow minus ladder over the packings that have both values: mean ± sd/sqrt(k)."""
    out = []
    for mu, g in df.groupby("mu"):
        w = g.pivot(index="rung", columns="max_inertial", values=col).dropna()
        if w.empty:
            continue
        d = w[cv.UNLOAD_SLOW_IMAX] - w[cv.UNLOAD_MAX_INERTIAL]
        sd = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else np.nan
        out.append(f"μ = {mu:g}: {_pm(d.mean(), sd)} ({len(d)} packings)")
    return "; ".join(out) or "–"


def markdown(df: pd.DataFrame, command: str) -> str:
    lines = ["### C_J against the unloading rate", "",
             f"Produced by `{command}` (`analysis/unload_cj.py`, from the rows of "
             "`benchmarks/convergence/unload_rate.csv`). The same p_z packings (loaded at "
             "1e-4, N = 1000, the chapter's dt; 'rung': its run) unloaded at the ladder's "
             f"I_v <= {cv.UNLOAD_MAX_INERTIAL:g} (rate >= 1e-6) and ten times slower, I_v <= "
             f"{cv.UNLOAD_SLOW_IMAX:g} (rate >= 1e-7). C_J quasi-static: z* -> p = 0 from the "
             "windows 1e-6 to 3e-4, failed where the unloading is dynamic there (Table 12.2's "
             "C_J); C_J from 1e-4: the same fit on the windows 1e-4 or 3e-4 to 2e-3 ... 1e-2; "
             "z*(p ~ 2e-5): z* read directly at 1e-5 <= p <= 3e-5 (median, 16-84 % "
             "half-range) with E_k/E_p there. Cost: CPU seconds of the unloading.", "",
             "| μ | rung | I_max | C_J quasi-static | C_J from 1e-4 | z*(p ≈ 2e-5) | E_k/E_p "
             "there | φ_J unload | CPU s |", "|---|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        low = np.isfinite(r["z_star_low_p"])  # else fewer than 5 samples there: it collapsed
        lines.append(f"| {r['mu']:g} | {str(r['rung'])[:8]} | {r['max_inertial']:g} | "
                     f"{_estimate(r, C)} | {_estimate(r, 'C_J_p0_unload')} | "
                     f"{_pm(r['z_star_low_p'], r['z_star_low_p_err'])} | "
                     f"{f'{r.ek_ep_low_p:.1e}' if low else '–'} | "
                     f"{_pm(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
                     f"{float(r['cpu_seconds']):.0f} |")
    lines += ["", "From the ladder's unloading to the slow one (slow minus ladder, mean over "
              "packings ± its standard error): z*(p ≈ 2e-5) moves by " +
              shifts(df, "z_star_low_p") + "; C_J from 1e-4 by " +
              shifts(df, "C_J_p0_unload") + ". The ladder's unloading opens contacts near p "
              "-> 0 that the slow one keeps; the quasi-static C_J fails on it (dynamic) and "
              "is read from the slow one. '–' for z*(p ≈ 2e-5): fewer than 5 samples there "
              "(the frictional packing collapses from p ~ 1e-4 to 0 within a few samples).",
              ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv-dir", type=Path, default=CSV)
    ap.add_argument("--append", type=Path, default=None)
    args = ap.parse_args()
    df = pairs(pd.read_csv(args.csv_dir / "unload_rate.csv"))
    if df.empty:
        raise SystemExit(f"unload_cj: no rung unloaded at both {RATES} in "
                         f"{args.csv_dir / 'unload_rate.csv'}: run the ladder's unload phase")
    text = markdown(df, "python analysis/unload_cj.py")
    emit(text, args.append)


if __name__ == "__main__":
    main()
