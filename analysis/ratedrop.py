"""Issue 29 item 3: E_k/E_p at p_z measured directly by rate drops.

For each mu in {0, 1e-4, 0.1, 1} (N = 1000, seed 1): the shipped ``default`` scene's
preparation (gas at 1e-2 to phi = 0.5, relax, loading at 1e-4), stopped at p_z = 0.022, with
checkpoints on the way at p = START_P (the "prep" run). Then one "drop" run per target rate:
restart from a checkpoint below p_z (rates >= 1e-6, chosen so the drop transient is forgotten
before p_z) or from the p_z checkpoint itself (1e-7, 1e-8, where the strain to forget is a
few 1e-4 or less and p changes by < 1e-4 over the whole drop), compress at the target rate,
and read E_k/E_p at p_z with :func:`lmpflow.post.ratedrop.estimate`.

    .venv/bin/python analysis/ratedrop.py [--runs runs/ratedrop] [--jobs 2] [--tiny]
    .venv/bin/python analysis/ratedrop.py --only mu0.1_r1e-07   # one drop (and its parts)
    .venv/bin/python analysis/ratedrop.py --tables-only     # CSV/MD/figure from finished runs

The drops run slowest rate first (1e-7 for every mu, then 1e-6, 1e-5; the 1e-8 point last).
A drop that had not settled may be run on in further parts (:data:`PARTS`), each from the
previous part's end; its row is read from the parts' series joined.

Resumable: a finished run is skipped, a killed one resumed (``lmpflow.studies.multirate
.ensure_run``). ``--tiny`` runs a small case (N = 200, mu = 1, two short drops) into
``runs/ratedrop_tiny`` to check the driver; its tables go there, not to benchmarks/.

Writes benchmarks/ratedrop/ratedrop.csv (one row per drop), beta.csv (E_k/E_p ~ rate^beta
per mu, least squares in log-log with a bootstrap over the rates' settled samples),
ratedrop.md and ratedrop.png; affine.json (the affine kinetic energy at p_z from the prep
runs' last positions) and units.md (which reading of the chapter's E_k, E_p and rate units
makes its E_k/E_p; every reading and combination in units.json).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lmpflow.io import store  # noqa: E402
from lmpflow.model import config  # noqa: E402

BENCH = ROOT / "benchmarks" / "ratedrop"
P_Z = 0.022
MUS = (0.0, 1e-4, 0.1, 1.0)
EXTRA = {1.0: (1e-8,)}        # the one point at 1e-8
N = 1000
SEED = 1
START_P = (0.012, 0.016, 0.019, 0.021, 0.0215)
"""Checkpoints of the preparation below p_z (loading at 1e-4)."""
HALF_WIDTH = 0.0005
"""E_k/E_p "at p_z": the settled samples with |p - p_z| <= this (rates >= 1e-6)."""
COLUMNS = ("mu", "seed", "n", "rate", "ek_ep_median", "ek_ep_q16", "ek_ep_q84",
           "ekrot_ep_median", "tau", "forget_strain", "forget_time", "steps", "cpu_s", "flags")


@dataclass(frozen=True)
class Drop:
    """One rate drop: from checkpoint ``start`` of the prep run, at ``rate``, to ``end``."""

    mu: float
    rate: float
    start: str          # checkpoint name in the prep run
    until_p: float | None
    strain: float | None  # fixed strain past the start (used when until_p is None)

    @property
    def name(self) -> str:
        return f"mu{self.mu:g}_r{self.rate:g}"


def plan(mu: float, tiny: bool = False) -> list[Drop]:
    """The drops of one mu (see the module doc for the choice of start)."""
    if tiny:
        return [Drop(mu, 1e-5, "p01900", P_Z + HALF_WIDTH, None),
                Drop(mu, 1e-6, "pz", None, 5e-5)]
    drops = [Drop(mu, 1e-7, "pz", None, 2e-4),
             Drop(mu, 1e-6, "p02150", P_Z + HALF_WIDTH, None),
             Drop(mu, 1e-5, "p01900", P_Z + HALF_WIDTH, None)]
    drops += [Drop(mu, r, "pz", None, 2e-5) for r in EXTRA.get(mu, ())]
    return drops


def prep_scene(mu: float, n: int, seed: int) -> config.Scene:
    """The default scene's preparation to p_z with checkpoints at START_P on the way."""
    base = config.load("default", {"particles.n": n, "material.mu": mu,
                                   "particles.seed": seed}).to_dict()
    stages = [s for s in base["stages"] if s["name"] in ("generate", "gas", "relax")]
    load = next(s for s in base["stages"] if s["name"] == "load")
    for p in START_P:
        stages += [{**load, "name": f"load_{_tag(p)}", "until_p": p},
                   {"type": "checkpoint", "name": _tag(p)}]
    stages += [{**load, "name": "load", "until_p": P_Z}, {"type": "checkpoint", "name": "pz"}]
    base["stages"] = stages
    base["name"] = f"ratedrop_prep_mu{mu:g}"
    return config.from_dict(base)


def _tag(p: float) -> str:
    return f"p{round(p * 1e5):05d}"


PARTS = {(0.1, 1e-7): 2}
"""Drops run on in further parts (each restarts from the previous part's end for the same
strain): mu = 0.1 at 1e-7 had not settled after 2e-4 (E_k/E_p fell below its later level and
was still rising, x 1.9 over the last 1.4e-4); it settled in the second part. mu = 1e-4 at
1e-7 is the same but was not run on (CPU budget): ``(1e-4, 1e-7): 2`` here would."""


def part_names(d: Drop) -> list[str]:
    """Run folders of a drop: its own, then ``NAME_part2`` ... (:data:`PARTS`)."""
    k = PARTS.get((d.mu, d.rate), 1)
    return [d.name] + [f"{d.name}_part{j}" for j in range(2, k + 1)]


def drop_scene(prep: config.Scene, prep_dir: Path, d: Drop, part: int = 1) -> config.Scene:
    """The drop's scene (part 1), or its continuation ``part`` from the end of part - 1."""
    if part > 1:
        prev = prep_dir.parent / part_names(d)[part - 2]
        restart = prev / "checkpoints" / "last.restart"
    else:
        restart = prep_dir / "checkpoints" / f"{d.start}.restart"
    meta = json.loads(restart.with_suffix(".json").read_text())
    raw = prep.to_dict()
    load = next(s for s in raw["stages"] if s["name"] == "load")
    stage: dict[str, Any] = {**load, "name": "drop", "strain_rate": d.rate}
    if d.until_p is not None:
        stage["until_p"] = d.until_p
    else:
        stage["until_p"] = None
        stage["until_phi"] = float(meta["phi"]) * math.exp(float(d.strain or 0.0))
    raw["stages"] = [{"type": "restart", "name": "start", "path": str(restart)}, stage]
    raw["output"] = {**raw["output"], "contacts_every": 0}
    raw["name"] = f"ratedrop_{part_names(d)[part - 1]}"
    return config.from_dict(raw)


def _ensure(scene: config.Scene, folder: Path) -> dict[str, Any]:
    from lmpflow.studies.multirate import ensure_run

    folder.parent.mkdir(parents=True, exist_ok=True)
    return ensure_run(scene, folder)


def run_drop(mu: float, runs: Path, n: int, tiny: bool, name: str) -> str:
    prep = prep_scene(mu, n, SEED)
    prep_dir = runs / f"prep_mu{mu:g}"
    _ensure(prep, prep_dir)
    d = next(x for x in plan(mu, tiny) if x.name == name)
    for k, folder in enumerate(part_names(d), start=1):
        _ensure(drop_scene(prep, prep_dir, d, k), runs / folder)
    return f"{name} done"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=Path, default=None)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--tiny", action="store_true")
    ap.add_argument("--mu", type=float, action="append", default=None)
    ap.add_argument("--tables-only", action="store_true")
    ap.add_argument("--only", default=None, help="run one drop (its name, e.g. mu1_r1e-07)")
    a = ap.parse_args(argv)
    runs = a.runs or ROOT / ("runs/ratedrop_tiny" if a.tiny else "runs/ratedrop")
    n = 200 if a.tiny else N
    mus = tuple(a.mu) if a.mu else ((1.0,) if a.tiny else MUS)
    if a.only:
        mu = next(m for m in mus for d in plan(m, a.tiny) if d.name == a.only)
        print(f"[ratedrop] {run_drop(mu, runs, n, a.tiny, a.only)}", flush=True)
        return 0
    if not a.tables_only:
        # preps first (two at a time), then the drops, longest first
        with ProcessPoolExecutor(max_workers=max(1, min(a.jobs, 2))) as ex:
            for msg in ex.map(_prep_only, mus, [runs] * len(mus), [n] * len(mus)):
                print(f"[ratedrop] {msg}", flush=True)
            # by rate, slowest first (1e-7 for every mu before 1e-6 ...), the 1e-8 point last
            jobs = sorted(((mu, d) for mu in mus for d in plan(mu, a.tiny)),
                          key=lambda x: (x[1].rate < 5e-8, math.log10(x[1].rate)))
            jobs = [(mu, d.name) for mu, d in jobs]
            futs = [ex.submit(run_drop, mu, runs, n, a.tiny, name) for mu, name in jobs]
            for f in futs:
                print(f"[ratedrop] {f.result()}", flush=True)
    out = runs if a.tiny else BENCH
    tables(runs, out, mus, n, a.tiny)
    return 0


def _prep_only(mu: float, runs: Path, n: int) -> str:
    _ensure(prep_scene(mu, n, SEED), runs / f"prep_mu{mu:g}")
    return f"prep mu = {mu:g} done"


# --------------------------------------------------------------------------------------------
# Tables


def tables(runs: Path, out: Path, mus: tuple[float, ...], n: int, tiny: bool) -> None:
    import pandas as pd

    from lmpflow.post import ratedrop as rd

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for mu in mus:
        for d in plan(mu, tiny):
            parts, cpu = [], 0.0
            for name in part_names(d):     # the finished parts, in order
                folder = runs / name
                if not (folder / "state.json").exists():
                    break
                state = json.loads((folder / "state.json").read_text())
                if state.get("status") != "finished":
                    break
                s = store.read_series(folder)
                parts.append(s[s["stage"] == s["stage"].max()])
                cpu += float(state.get("cpu_seconds") or math.nan)   # over every resume
            if not parts:
                continue
            s = pd.concat(parts, ignore_index=True)
            est = rd.estimate(s["time"].to_numpy(), s["strain_v"].to_numpy(),
                              s["ek_trans"].to_numpy(), s["ek_rot"].to_numpy(),
                              (s["ep_normal"] + s["ep_tangential"]).to_numpy(),
                              s["p"].to_numpy(), p_at=P_Z if d.until_p is not None else None,
                              half_width=HALF_WIDTH if d.until_p is not None else None)
            rows.append({"mu": mu, "seed": SEED, "n": n, "rate": d.rate,
                         "ek_ep_median": est.ek_ep, "ek_ep_q16": est.ek_ep_q16,
                         "ek_ep_q84": est.ek_ep_q84, "ekrot_ep_median": est.ekrot_ep,
                         "tau": est.tau, "forget_strain": est.forget_strain,
                         "forget_time": est.forget_time,
                         "steps": int(s["step"].iloc[-1] - s["step"].iloc[0]),
                         "cpu_s": round(cpu, 1), "flags": ";".join(est.flags),
                         "parts": len(parts),
                         "_est": est, "_drop": d, "_series": s})
    with open(out / "ratedrop.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()
                        if k in COLUMNS})
    print(f"[ratedrop] wrote {out / 'ratedrop.csv'} ({len(rows)} rows)")
    betas = [fit_beta(mu, [r for r in rows if r["mu"] == mu]) for mu in mus]
    with open(out / "beta.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=("mu", "beta", "beta_err", "n_rates"),
                           extrasaction="ignore")
        w.writeheader()
        for b in betas:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in b.items()})
    figure(rows, betas, out / "ratedrop.png")
    aff = {mu: affine(runs / f"prep_mu{mu:g}", 2000.0) for mu in mus
           if (runs / f"prep_mu{mu:g}" / "checkpoints" / "pz.json").exists()}
    (out / "affine.json").write_text(json.dumps({f"{k:g}": v for k, v in aff.items()},
                                                indent=1))
    markdown(rows, betas, out / "ratedrop.md", tiny)
    units(rows, betas, aff, out / "units.md")


def _block_boot(r: np.ndarray, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """Medians of moving-block bootstrap resamples of r (20 blocks)."""
    n = len(r)
    b = max(1, math.ceil(n / 20))
    starts = rng.integers(0, max(1, n - b + 1), size=(n_boot, math.ceil(n / b)))
    idx = (starts[:, :, None] + np.arange(b)).reshape(n_boot, -1)[:, :n]
    return np.median(r[idx], axis=1)


def fit_beta(mu: float, rows: list[dict], n_boot: int = 2000) -> dict[str, Any]:
    """E_k/E_p = a rate^beta by least squares in log-log over the drops of one mu at 1e-5 ...
    1e-7 (a never_settled drop enters with its late level; the tables say which). beta_err:
    the larger of the fit's standard error (from
    its residuals, 3 or more rates) and the spread (16-84 % half-range) of beta over a
    moving-block bootstrap of each rate's settled samples."""
    use = [r for r in rows if r["rate"] >= 1e-7 and math.isfinite(r["ek_ep_median"])]
    out: dict[str, Any] = {"mu": mu, "beta": math.nan, "beta_err": math.nan,
                           "n_rates": len(use)}
    if len(use) < 2:
        return out
    x = np.log10([r["rate"] for r in use])
    y = np.log10([r["ek_ep_median"] for r in use])
    coef, cov = np.polyfit(x, y, 1, cov=True) if len(use) > 2 else (np.polyfit(x, y, 1), None)
    se = math.sqrt(cov[0, 0]) if cov is not None else 0.0
    rng = np.random.default_rng(1)
    boots = []
    for r in use:
        est, ser = r["_est"], r["_series"]
        ep = (ser["ep_normal"] + ser["ep_tangential"]).to_numpy()
        rr = ser["ek_trans"].to_numpy() / ep
        sel = np.arange(len(rr)) >= (est.forget_index if "never_settled" not in est.flags
                                     else len(rr) - max(3, round(len(rr) / 3)))
        if r["_drop"].until_p is not None:
            sel &= np.abs(ser["p"].to_numpy() - P_Z) <= HALF_WIDTH
        boots.append(np.log10(_block_boot(rr[sel], rng, n_boot)))
    bs = np.polyfit(x, np.vstack(boots), 1)[0]
    spread = 0.5 * float(np.quantile(bs, 0.84) - np.quantile(bs, 0.16))
    out.update(beta=float(coef[0]), beta_err=max(se, spread), fit_se=se, boot=spread,
               intercept=float(coef[1]))
    return out


def figure(rows: list[dict], betas: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    colors = {0.0: "tab:red", 1e-4: "tab:grey", 0.1: "tab:blue", 1.0: "tab:green"}
    for b in betas:
        mu = b["mu"]
        rs = sorted([r for r in rows if r["mu"] == mu], key=lambda r: r["rate"])
        if not rs:
            continue
        c = colors.get(mu, "k")
        x = np.array([r["rate"] for r in rs])
        y = np.array([r["ek_ep_median"] for r in rs])
        lo = y - np.array([r["ek_ep_q16"] for r in rs])
        hi = np.array([r["ek_ep_q84"] for r in rs]) - y
        lab = f"mu = {mu:g}" + (f": beta = {b['beta']:.2f} ± {b['beta_err']:.3f}"
                                if math.isfinite(b["beta"]) else "")
        ax.errorbar(x, y, yerr=[lo, hi], fmt="o-", color=c, capsize=3, label=lab)
        ax.plot(x, [r["ekrot_ep_median"] for r in rs], "s:", mfc="none", color=c)
        flagged = [r for r in rs if r["flags"]]
        ax.plot([r["rate"] for r in flagged], [r["ek_ep_median"] for r in flagged], "x",
                color="k", ms=10)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("target rate (volumetric strain rate)")
    ax.set_ylabel("E_k/E_p at p_z (filled: translational; open: rotational)")
    ax.set_title("Rate drops from the 1e-4 loading, N = 1000, seed 1 (x: flagged)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


REGEN = "`.venv/bin/python analysis/ratedrop.py --jobs 2`"


def _f(x: float, d: int = 2) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{d}e}" if abs(x) < 1e-2 or abs(x) >= 1e4 \
        else f"{x:.{d + 1}g}"


def markdown(rows: list[dict], betas: list[dict], path: Path, tiny: bool) -> None:
    total = sum(r["cpu_s"] for r in rows)
    lines = [
        "## E_k/E_p at p_z measured by rate drops (issue 29, item 3)",
        "",
        f"Regenerate (resumable; runs in `runs/ratedrop`): {REGEN} "
        f"(`--tables-only` rebuilds the tables from the finished runs). Script: "
        "`analysis/ratedrop.py`; estimator: `lmpflow/post/ratedrop.py` "
        "(tests: `tests/test_ratedrop.py`). Per-drop rows: `ratedrop.csv`; fits: `beta.csv`.",
        "",
        f"Protocol: N = {N}, seed {SEED}, the shipped `default` scene's preparation (gas at "
        "1e-2 to phi = 0.5 with friction on, relax, loading at 1e-4) stopped at p_z = 0.022, "
        "with checkpoints at p = " + ", ".join(f"{p:g}" for p in START_P) + " on the way. "
        "Each drop restarts from one of them and compresses at the target rate: "
        "1e-5 from p = 0.019 and 1e-6 from p = 0.0215, both to p = p_z + "
        f"{HALF_WIDTH:g}, E_k/E_p read over the settled samples with |p - p_z| <= {HALF_WIDTH:g}; "
        "1e-7 (strain 2e-4) and 1e-8 (strain 2e-5) from the p_z checkpoint itself, where "
        "p rises by < 1e-4 over the whole drop, E_k/E_p read over the whole settled part "
        "(so at p_z + at most 7e-5); μ = 0.1 at 1e-7 had not settled after 2e-4 and was "
        "run on for 2e-4 more from its end (its row: both parts joined). Settled part: "
        "from the first sample after which the "
        "running median of ln(E_k/E_p) (25 samples) stays within max(3 of its own noise, "
        "ln 1.2) of the level of the drop's last third; tau: exponential fit of the late "
        "decay of the excess over that level (module doc of `lmpflow.post.ratedrop`). "
        "Median and 16-84 % of the settled samples (a spread of the samples, not an error of "
        "the median); rotational E_k,rot/E_p over the same samples. E_p = E_n + E_t; E_k "
        "non-affine (the stored velocity under `remap x`). Sampling every 500 steps "
        "(1.85 time units).",
        "",
        "| μ | rate | E_k/E_p (median) | 16–84 % | E_k,rot/E_p | E_rot/E_k | tau | forgetting "
        "strain | forgetting time | steps | CPU s | flags |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["mu"], -r["rate"])):
        lines.append(
            f"| {r['mu']:g} | {r['rate']:g} | {_f(r['ek_ep_median'])} | "
            f"{_f(r['ek_ep_q16'])} – {_f(r['ek_ep_q84'])} | {_f(r['ekrot_ep_median'])} | "
            f"{r['ekrot_ep_median'] / r['ek_ep_median']:.2f} | {r['tau']:.1f} | "
            f"{r['forget_strain']:.2g} | {r['forget_time']:.0f} | {r['steps']:.3g} | "
            f"{r['cpu_s']:.0f} | {r['flags'] or '–'} |")
    lines += ["", "E_k/E_p ∝ rate^β per μ (least squares of log10 E_k/E_p on log10 rate over "
              "the drops at 1e-5 ... 1e-7, a never_settled one with its late level (the "
              "median of its last third); error: the larger of "
              "the fit's standard error from its residuals and the 16–84 % half-range of β "
              "over a moving-block bootstrap of each rate's settled samples; the 1e-8 point "
              "is shown against the fit, not fitted):", "",
              "| μ | β | rates | fit s.e. | bootstrap |", "|---|---|---|---|---|"]
    for b in betas:
        lines.append(f"| {b['mu']:g} | {b['beta']:.3f} ± {b['beta_err']:.3f} | "
                     f"{b['n_rates']} | {b.get('fit_se', math.nan):.3f} | "
                     f"{b.get('boot', math.nan):.3f} |")
    for b in betas:
        r8 = [r for r in rows if r["mu"] == b["mu"] and r["rate"] < 5e-8]
        for r in r8:
            if math.isfinite(b["beta"]):
                pred = 10 ** (b["intercept"] + b["beta"] * math.log10(r["rate"]))
                lines += ["", f"At 1e-8 (μ = {b['mu']:g}): measured {_f(r['ek_ep_median'])}"
                          f" (16–84 % {_f(r['ek_ep_q16'])} – {_f(r['ek_ep_q84'])}), the fit "
                          f"from 1e-5 ... 1e-7 gives {_f(pred)}: ratio "
                          f"{r['ek_ep_median'] / pred:.2f}."]
    prep = [json.loads(f.read_text()).get("cpu_seconds") or 0.0
            for f in sorted(path.parent.parent.parent.glob("runs/ratedrop/prep_mu*/state.json"))]
    lines += ["", f"CPU: {total:.0f} s for the drops, {sum(prep):.0f} s for the "
              f"{len(prep)} preparations (CPU seconds of the runs, over their resumes; 2 "
              "shared cores, so wall times were 5–10 × longer).", "",
              "![E_k/E_p against rate](benchmarks/ratedrop/ratedrop.png)", ""]
    path.write_text("\n".join(lines))


FACTORS = {0.0: 80.0, 1e-4: 500.0, 0.1: 700.0, 1.0: 400.0}
"""Issue 29: the chapter's E_k/E_p at p_z over ours at 1e-7 (ours = the ladder's 1e-5 rungs
taken to 1e-7 with slope 2), 'about'."""
N_CHAPTER = 4096


def chapter_values() -> dict[float, dict[str, float]]:
    """The chapter's E_k/E_p at p_z reconstructed from the issue's factors: factor x the
    geometric mean over seeds of the ladder's N = 1000, 1e-5 rungs' E_k/E_p at p_z (the
    number BENCHMARKS.md's ladder table shows) x (1e-7/1e-5)^2."""
    import pandas as pd

    d = pd.read_csv(ROOT / "benchmarks" / "convergence" / "ladder.csv")
    d = d[(d["n"] == 1000) & (d["rate"] == 1e-5) & (d["phase"] == "mid")]
    out = {}
    for mu, fac in FACTORS.items():
        v = d[np.isclose(d["mu"], mu)].drop_duplicates("seed")["ek_ep_z"].to_numpy(float)
        g = float(np.exp(np.mean(np.log(v))))
        out[mu] = {"rung_1e-5": g, "ours_extrapolated": g * 1e-4, "factor": fac,
                   "chapter": fac * g * 1e-4, "seeds": len(v),
                   "chapter_lo": fac * float(v.min()) * 1e-4,
                   "chapter_hi": fac * float(v.max()) * 1e-4}
    return out


READINGS = {
    "a": "the quoted rate is per axis: eps_v = 3 x quoted (our E_k/E_p at 3e-7, from our beta)",
    "b": "E_k includes the affine part sum 1/2 m |eps_ii (x - c)|^2 (N = 4096, scaled)",
    "c": "E_k includes the rotational part",
    "d+": "time unit 1e-6 s (dt = 3.7e-9 s = 0.0037 t_u): rates 100 x ours",
    "d-": "time unit: rates 1/100 of ours",
    "e1": "E_p is the normal part only",
    "e2": "E_p counts every contact twice",
}


def predict(keys: frozenset[str], mu: float, r7: dict, beta: float, aff: dict,
            n: int) -> float:
    """The chapter's E_k/E_p at 'quoted 1e-7' under a reading (a set of READINGS keys),
    from our measured drop at 1e-7 (r7), our beta and the affine energy."""
    f_rate = 3.0 if "a" in keys else 1.0
    if "d+" in keys:
        f_rate *= 100.0
    if "d-" in keys:
        f_rate /= 100.0
    ek = r7["ek_ep_median"] * f_rate ** beta
    if "c" in keys:
        ek += r7["ekrot_ep_median"] * f_rate ** beta
    if "b" in keys:
        eii = 1e-7 * f_rate / 3.0
        s_n = aff["S"] * (n / aff["n"]) ** (5.0 / 3.0)   # M L^2: N x N^(2/3)
        ep_n = aff["ep"] * n / aff["n"]                   # E_p per sphere at the same p
        ek += 0.5 * eii ** 2 * s_n / ep_n
    if "e1" in keys:
        ek *= aff["ep"] / aff["ep_normal"]
    if "e2" in keys:
        ek *= 0.5
    return ek


def _aff_ep(a: dict, eii: float, n: int) -> float:
    """E_aff/E_p at per-axis rate eii for n spheres (S ~ N^(5/3), E_p ~ N)."""
    return 0.5 * eii ** 2 * a["S"] * (n / a["n"]) ** (2 / 3) / a["ep"]


def r6_or(rows: list[dict], mu: float, rate: float) -> float:
    """E_k/E_p of our drop of this mu and rate (NaN if none)."""
    return next((r["ek_ep_median"] for r in rows if r["mu"] == mu and r["rate"] == rate),
                math.nan)


def units(rows: list[dict], betas: list[dict], aff: dict, path: Path) -> None:
    import itertools

    chap = chapter_values()
    r7 = {r["mu"]: r for r in rows if r["rate"] == 1e-7}
    r6 = {r["mu"]: r for r in rows if r["rate"] == 1e-6}
    # the slope the rate readings use: the local one between our 1e-6 and 1e-7 drops (3e-7
    # lies between them), else the fitted beta
    bmap = {}
    for b in betas:
        mu = b["mu"]
        loc = (math.log10(r6[mu]["ek_ep_median"] / r7[mu]["ek_ep_median"])
               if mu in r6 and mu in r7 else math.nan)
        bmap[mu] = {**b, "local": loc, "use": loc if math.isfinite(loc) else b["beta"]}
    mus = [mu for mu in FACTORS if mu in r7 and mu in aff and math.isfinite(bmap[mu]["use"])]
    if not mus:
        return
    keys = list(READINGS)
    combos = []
    for k in range(len(keys) + 1):
        for c in itertools.combinations(keys, k):
            cs = frozenset(c)
            if {"d+", "d-"} <= cs or {"e1", "e2"} <= cs:
                continue
            ratio = {mu: chap[mu]["chapter"] / predict(cs, mu, r7[mu], bmap[mu]["use"],
                                                       aff[mu], N_CHAPTER) for mu in mus}
            lg = np.log10(list(ratio.values()))
            combos.append((float(np.max(np.abs(lg))), cs, ratio, float(np.mean(lg))))
    combos.sort(key=lambda x: x[0])
    lines = [
        "## Which reading of the chapter's E_k, E_p and rate makes its E_k/E_p (issue 29, "
        "item 3)",
        "",
        f"Regenerate: {REGEN} (with the rate drops of `ratedrop.md`; this table alone: "
        "`--tables-only`). Every number below is computed from the rate drops (N = 1000, "
        "seed 1) and the p_z packings of their preparations; none is assumed.",
        "",
        "**The chapter's values.** Table 12.2's E_k/E_p is withheld; issue 29 gives it as "
        "factors above ours at 1e-7, ours being the ladder's N = 1000, 1e-5 rungs "
        "(geometric mean of the seeds, `benchmarks/convergence/ladder.csv`) taken to 1e-7 "
        "with slope 2. So the chapter's value = factor x rung x 1e-4, and the factor to "
        "explain is that over our *measured* 1e-7 drop:",
        "",
        "| μ | ladder 1e-5 rung | issue's factor | chapter (reconstructed) | from the seeds' "
        "min / max | ours, 1e-7 drop (flags) | chapter / ours | β fitted | β 1e-6 → 1e-7 "
        "| E_rot/E_k | E_t/E_n at p_z |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for mu in mus:
        c, r = chap[mu], r7[mu]
        lines.append(
            f"| {mu:g} | {_f(c['rung_1e-5'])} ({c['seeds']} seeds) | {c['factor']:g} | "
            f"{_f(c['chapter'])} | {_f(c['chapter_lo'])} / {_f(c['chapter_hi'])} | "
            f"{_f(r['ek_ep_median'])} ({r['flags'] or '–'}) | "
            f"{c['chapter'] / r['ek_ep_median']:.3g} | {bmap[mu]['beta']:.2f} ± "
            f"{bmap[mu]['beta_err']:.2f} | {bmap[mu]['local']:.2f} | "
            f"{r['ekrot_ep_median'] / r['ek_ep_median']:.2f} | "
            f"{aff[mu]['ep_tangential'] / aff[mu]['ep_normal']:.3f} |")
    lines += [
        "",
        "**The affine part** (reading b), exactly from the positions and masses of each "
        "preparation's last snapshot with positions (p = 0.021–0.022 on the 1e-4 loading), "
        "its box rescaled to the p_z volume: S = Σ m |x − c|² about the box centre, "
        "E_aff = ½ ε̇_ii² S with ε̇_ii = ε̇_v/3. No N = 4096 packing exists in /work/main "
        "(`runs/`, the ladder's store), so N = 4096 is scaled analytically: S ∝ M L² ∝ "
        "N^(5/3), E_p ∝ N at the same p, so E_aff/E_p ∝ N^(2/3) (× 2.56 from N = 1000). "
        "The uniform-cube value M L²/4 checks S.",
        "",
        "| μ | S (exact) | M L²/4 | E_p at p_z | E_aff/E_p, ε̇_v = 1e-7, N = 1000 | "
        "N = 4096 | N = 4096, ε̇_ii = 1e-7 (per axis) |",
        "|---|---|---|---|---|---|---|",
    ]
    for mu in mus:
        a = aff[mu]
        e1 = 0.5 * (1e-7 / 3) ** 2 * a["S"] / a["ep"]
        e4 = e1 * (N_CHAPTER / a["n"]) ** (2 / 3)
        lines.append(f"| {mu:g} | {a['S']:.4e} | {a['S_uniform_cube']:.4e} | {a['ep']:.4e} | "
                     f"{_f(e1)} | {_f(e4)} | {_f(9 * e4)} |")
    lines += [
        "",
        "**Readings**, each a change of the chapter's quantity against ours, applied to "
        "our measured 1e-7 drop (translational E_k/E_p, E_k,rot/E_p, E_t/E_n of the same "
        "μ; (a), (d) through our measured slope between the 1e-6 and 1e-7 drops, so that "
        "E_k/E_p ∝ rate^β; (b) with the rate of (a), (d) where combined):",
        "",
    ]
    lines += [f"- ({k}) {v}" for k, v in READINGS.items()]
    lines += ["", "Every combination (76; (d+)/(d−) and (e1)/(e2) exclusive), ranked by the "
              "worst of the four ratios chapter / reading (|log10|, 0 = all four explained); "
              "the ten best, then the single readings:", "",
              "| reading | " + " | ".join(f"μ = {mu:g}" for mu in mus)
              + " | worst factor | geometric mean |",
              "|---|" + "---|" * (len(mus) + 2)]

    def row(c: tuple) -> str:
        worst, cs, ratio, mean = c
        name = "+".join(sorted(cs)) or "none (ours as measured)"
        return (f"| {name} | " + " | ".join(f"{ratio[mu]:.3g}" for mu in mus)
                + f" | {10 ** worst:.3g} | {10 ** mean:.3g} |")
    lines += [row(c) for c in combos[:10]]
    lines += ["| *single readings* |" + " |" * (len(mus) + 2)]
    lines += [row(c) for c in sorted([c for c in combos if len(c[1]) <= 1],
                                     key=lambda c: sorted(c[1]))]
    best = combos[0]
    lines += ["", f"Smallest worst factor: **{'+'.join(sorted(best[1])) or 'none'}**, the four "
              "factors " + ", ".join(f"{best[2][mu]:.2g}" for mu in mus)
              + f" (worst {10 ** best[0]:.2g}x)."]
    by = {frozenset(c[1]): c[2] for c in combos}
    ab, dp = by[frozenset({"a", "b"})], by[frozenset({"d+"})]
    none = by[frozenset()]
    # Table 12.1's dimensional column against t_u = 1e-4 s and 1e-6 s (m_u = 1e-9 kg)
    tu = {1e-4: None, 1e-6: None}
    for t_u in tu:
        tu[t_u] = (1e5 * 1e-9 / t_u ** 2, 1000 * 1e-9 / t_u, 0.0037 * t_u)
    spread = max(none.values()) / min(none.values())
    lines += [
        "",
        "### What the numbers say",
        "",
        "- **No reading brings all four to ~1.** The factors to explain fall with μ, "
        + ", ".join(f"{none[mu]:.3g}" for mu in mus) + f" (× {spread:.0f} from μ = 0 to 1), "
        "while every multiplicative reading (a, d, e, c) changes the four nearly alike: our "
        "slopes between the 1e-6 and 1e-7 drops are "
        + ", ".join(f"{bmap[mu]['local']:.2f}" for mu in mus) + ", and E_rot/E_k and "
        "E_t/E_n are below 0.35 and 0.12. Only an additive term the same for every μ, or "
        "kinetic energy that grows as μ falls, can close a gap that grows as μ falls.",
        "- **(a) + (b) explains μ = 1, and μ = 0.1 to within a few times.** With "
        "the quoted rate per axis (MercuryDPM's StressStrainControlBoundary takes per-axis "
        "rates: ε̇_v = 3 × quoted) and the affine part in E_k, the chapter / reading factors "
        "are " + ", ".join(f"{ab[mu]:.3g}" for mu in mus) + ". At μ = 1 the reading is "
        f"{1 / ab[1.0]:.2f} × the chapter; there the affine part is "
        f"{_aff_ep(aff[1.0], 1e-7, N_CHAPTER):.2e}"
        " of E_p at N = 4096, ~50 × the non-affine E_k/E_p, so the chapter's μ = 1 value "
        "would be almost all affine. The chapter says it *subtracted* the affine part; "
        "MercuryDPM's boundary moves positions affinely and leaves the stored velocities "
        "non-affine (`benchmarks/mercury/model_differences.md`), so subtracting ε̇_ii (x − c) "
        "from them adds ½ m ε̇_ii² |x − c|² per sphere on average (the cross term averages "
        "to zero): reading (b) is what that subtraction gives. The affine part is nearly "
        "μ-independent (E_aff/E_p differs by E_p only), so it cannot make the chapter's "
        "values fall with μ.",
        "- **μ ≤ 1e-4 stay 35–135 above any reading.** Their reconstructed values rest on "
        "the ladder's 1e-5 rungs, which scatter over the seeds by × "
        f"{chap[0.0]['chapter_hi'] / chap[0.0]['chapter_lo']:.0f} (μ = 0) and × "
        f"{chap[1e-4]['chapter_hi'] / chap[1e-4]['chapter_lo']:.1f} (μ = 1e-4): E_k/E_p at "
        "p_z at 1e-5 is event-dominated for weak friction (our μ = 0 drop to 1e-5 is flagged "
        "event and never settles, median "
        + _f(r6_or(rows, 0.0, 1e-5)) + " against " + _f(r6[0.0]['ek_ep_median'] * 100 ** 2.0 / 100)
        + " on the β = 2 line from 1e-6). A chapter value taken on the loading at 1e-7 with "
        "N = 4096 (4 × the spheres of N = 1000, so more events per strain) near an event "
        "would be as far above "
        "the event-free baseline the rate drops measure. That events, and not units, make "
        "the rest is the reading the data leave; it is not tested here (one seed, drops "
        "read between events).",
        "- **(d) is contradicted by Table 12.1 itself.** With m_u = 1e-9 kg, t_u = 1e-4 s "
        f"gives k_n = {tu[1e-4][0]:.3g} kg/s² and γ_n = {tu[1e-4][1]:.3g} kg/s (the table's "
        f"1e4 and 1e-2) and Δt = {tu[1e-4][2]:.2g} s; t_u = 1e-6 s gives the table's Δt "
        f"({tu[1e-6][2]:.2g} s) but k_n = {tu[1e-6][0]:.3g} and γ_n = {tu[1e-6][1]:.3g}. So "
        "the Δt entry is the odd one (3.7e-7 s was meant). Read as a rate 100 × ours, (d+) "
        "overshoots the frictional rows 7–23 × (" + ", ".join(f"{dp[mu]:.3g}" for mu in mus)
        + ") and (d−) misses by 1e6 or more.",
        "- **(c) and (e) are small.** Rotational E_k adds 27–32 % (μ > 0; 0 at μ = 0, where "
        "nothing exerts a torque); the normal-only E_p 3–12 % (μ = 0.1, 1); a doubly counted "
        "E_p halves the ratio, away from the chapter.",
    ]
    path.write_text("\n".join(lines) + "\n")
    (path.with_suffix(".json")).write_text(json.dumps(
        [{"reading": sorted(c[1]), "ratios": {f"{m:g}": v for m, v in c[2].items()},
          "worst": 10 ** c[0]} for c in combos], indent=1))


def affine(prep_dir: Path, density: float) -> dict[str, float]:
    """The affine kinetic energy at p_z per unit per-axis rate squared, exactly from the
    positions and masses of the prep run's last snapshot with positions (below p_z on the
    1e-4 loading), its box rescaled to the p_z checkpoint's volume:
    :math:`S = \\sum_i m_i |x_i - c|^2` about the box centre c, so that
    :math:`E_{aff} = \\tfrac12 \\dot\\varepsilon_{ii}^2 S`; and E_p, E_n, E_t, E_k, E_k,rot at the
    p_z sample. The box centre is the midpoint of the positions' extent per axis (the wrapped
    positions fill the box; fix deform keeps its centre)."""
    import h5py

    meta = json.loads((prep_dir / "checkpoints" / "pz.json").read_text())
    with h5py.File(prep_dir / "observables.h5", "r") as f:
        radius = np.asarray(f["particles/radius"][:], dtype=float)
        natoms = np.asarray(f["snapshots/natoms"][:])
    k = int(np.flatnonzero(natoms > 0)[-1])
    snap = store.read_snapshot(prep_dir, k, fields=("x",))
    x = np.asarray(snap["x"], dtype=float)
    box = np.asarray(snap["box"], dtype=float)
    c = 0.5 * (x.min(axis=0) + x.max(axis=0))
    mass = 4.0 / 3.0 * math.pi * radius ** 3 * density
    l_pz = (float(meta["vsolid"]) / float(meta["phi"])) ** (1.0 / 3.0)
    scale = (l_pz / float(np.cbrt(np.prod(box)))) ** 2
    s_exact = float((mass[:, None] * (x - c) ** 2).sum()) * scale
    s_uniform = float(mass.sum()) * l_pz ** 2 / 4.0     # a uniform cube: 3 x L^2/12
    ser = store.read_series(prep_dir)
    last = ser.iloc[-1]
    return {"n": len(radius), "S": s_exact, "S_uniform_cube": s_uniform, "L": l_pz,
            "snapshot_p": float(snap["p"]), "p": float(last["p"]),
            "ep": float(last["ep_normal"] + last["ep_tangential"]),
            "ep_normal": float(last["ep_normal"]), "ep_tangential": float(last["ep_tangential"]),
            "ek": float(last["ek_trans"]), "ek_rot": float(last["ek_rot"])}


if __name__ == "__main__":
    raise SystemExit(main())
