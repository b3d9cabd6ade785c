"""C_J against the unloading's own rate (issue 10): the ladder's unloading (I_v <= 3e-4, rate
at least 1e-6) against a ten times slower one (I_v <= 3e-5, rate at least the chapter's 1e-7),
both from the same p_z packings: the seed-1 rungs loaded at 1e-4 (N = 1000), every mu.

Near p -> 0 the ladder's unloading is dynamic (E_k/E_p ~ 1e-2 at p ~ 1e-4 for mu = 0): it
opens contacts that a quasi-static unloading keeps, and C_J, which is z* extrapolated to p = 0
on the unloading branch (:func:`lmpflow.post.jamming.coordination_at_jamming`), inherits that
bias, whatever the loading rate. phi_J is read from the same branches (it barely moves).

Run: ``.venv/bin/python analysis/unload_cj.py --out runs/convergence [--append FILE]`` runs
(or reuses) the slow unloadings, about 6-20 min of CPU each, and writes
``benchmarks/convergence/unload_cj.csv``; ``--from-csv`` rebuilds the section from it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from lmpflow.bench import convergence as cv

CSV = Path(__file__).resolve().parents[1] / "benchmarks" / "convergence"
RATES = (cv.UNLOAD_MAX_INERTIAL, cv.UNLOAD_SLOW_IMAX)


def rungs(ladder: pd.DataFrame) -> pd.DataFrame:
    """The rungs the check unloads: seed 1, loaded at 1e-4, N = 1000, the chapter's dt."""
    sel = ((ladder["setting"] == "ladder") & (ladder["rate"] == 1e-4) & (ladder["seed"] == 1) &
           (ladder["n"] == 1000))
    return ladder[sel][["mu", "run"]].sort_values("mu").reset_index(drop=True)


def measure(out: Path, ladder: pd.DataFrame, workers: int) -> pd.DataFrame:
    """Run (or reuse) every unloading of the check; one row per (rung, I_max) finished, as
    the ladder's own unloading-rate check reads it (:func:`convergence.unload_rate_check`)."""
    store = out.parent / "store"
    todo = rungs(ladder)
    cv.run_unloads(out, [(store / r, imax) for r in todo["run"] for imax in RATES], workers)
    rows = cv.unload_rate_check(out)
    if rows.empty:
        return rows
    mine = rows["rung"].isin(todo["run"]) & rows["max_inertial"].isin(RATES)
    return rows[mine].reset_index(drop=True)


def _pm(v: float, e: float, digits: int = 2) -> str:
    if not np.isfinite(v):
        return "–"
    return f"{v:.{digits}f} ± {e:.{digits}f}" if np.isfinite(e) else f"{v:.{digits}f}"


def markdown(df: pd.DataFrame, command: str) -> str:
    lines = ["### C_J against the unloading rate", "",
             f"Produced by `{command}` (`analysis/unload_cj.py`, rows in "
             "`benchmarks/convergence/unload_cj.csv`). The same p_z packings (seed 1, loaded "
             "at 1e-4, N = 1000) unloaded at the ladder's I_v <= 3e-4 (rate >= 1e-6) and ten "
             "times slower, I_v <= 3e-5 (rate >= 1e-7). C_J: z* -> p = 0 on the unloading "
             "branch (median over the near-jamming pressure windows, error from bootstrap and "
             "window spread; failed above 0.3); z*(p ~ 2e-5): z* read directly at "
             "1e-5 <= p <= 3e-5 (median, 16-84 % half-range) with E_k/E_p there. Cost: CPU "
             "seconds of the unloading.", "",
             "| μ | I_max | C_J | z*(p ≈ 2e-5) | E_k/E_p there | φ_J unload | CPU s |",
             "|---|---|---|---|---|---|---|"]
    for r in df.sort_values(["mu", "max_inertial"], ascending=[True, False]).itertuples():
        flag = r.C_J_p0_unload_flag if isinstance(r.C_J_p0_unload_flag, str) else ""
        cj = _pm(r.C_J_p0_unload, r.C_J_p0_unload_err) if np.isfinite(r.C_J_p0_unload) else \
            (f"failed ({flag.removeprefix('failed: ').split(' (')[0]})" if flag else "–")
        low = np.isfinite(r.z_star_low_p)  # else fewer than 5 samples there: it collapsed
        lines.append(f"| {r.mu:g} | {r.max_inertial:g} | {cj} | "
                     f"{_pm(r.z_star_low_p, r.z_star_low_p_err)} | "
                     f"{f'{r.ek_ep_low_p:.1e}' if low else '–'} | "
                     f"{_pm(r.phi_J_unload, r.phi_J_unload_err, 4)} | {r.cpu_seconds:.0f} |")
    slow = df[df["max_inertial"] == cv.UNLOAD_SLOW_IMAX].set_index("mu")
    fast = df[df["max_inertial"] == cv.UNLOAD_MAX_INERTIAL].set_index("mu")
    both = slow.index.intersection(fast.index)

    def shifts(col: str) -> str:
        d = [(m, slow.loc[m, col] - fast.loc[m, col]) for m in both]
        return "; ".join(f"μ = {m:g}: {v:+.2f}" for m, v in d if np.isfinite(v)) or "–"

    lines += ["", "From the ladder's unloading to the slow one, z*(p ≈ 2e-5) moves by " +
              shifts("z_star_low_p") + ", C_J by " + shifts("C_J_p0_unload") + ". The "
              "ladder's C_J (the rate ladder above) inherits the ladder's unloading; where the "
              "two rows differ beyond their errors, the slow row is the better estimate of the "
              "chapter's quasi-static C_J. '–' for z*(p ≈ 2e-5): fewer than 5 samples there "
              "(the frictional packing collapses from p ~ 1e-4 to 0 within a few samples).", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/convergence"),
                    help="the ladder's folder (its store: OUT/../store)")
    ap.add_argument("--csv-dir", type=Path, default=CSV)
    ap.add_argument("--from-csv", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--append", type=Path, default=None)
    args = ap.parse_args()
    path = args.csv_dir / "unload_cj.csv"
    if args.from_csv:
        df = pd.read_csv(path)
    else:
        df = measure(args.out, pd.read_csv(args.csv_dir / "ladder.csv"), args.workers)
        if df.empty:
            raise SystemExit(f"unload_cj: no finished rung in {args.out}: run the ladder's "
                             "fast phase first")
        df.to_csv(path, index=False)
    text = markdown(df, "python analysis/unload_cj.py --out runs/convergence")
    if args.append:
        with open(args.append, "a") as f:
            f.write(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    main()
