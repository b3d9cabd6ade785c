"""The rate ladder's report: its section of BENCHMARKS.md (:func:`markdown`, with the prose
that says what each number is) and its figure (:func:`figure`, ``ladder.png``), from the rows,
their seed means and the chapter-protocol estimates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lmpflow.bench.ladder_protocol import (
    CHAPTER_RATE,
    FIT_MAX_RATE,
    FRONT_SETTING,
    HYBRID_SETTING,
    MUS,
    PHASES,
    SEEDS,
    SLOW_SETTING,
    SLOW_UNLOAD_MUS,
    UNLOAD_MAX_INERTIAL,
    UNLOAD_SLOW_IMAX,
)
from lmpflow.bench.ladder_rows import TABLE_C
from lmpflow.bench.ladder_stats import (
    SHIFT_RATE,
    TOL_C,
    TOL_PHI,
    c_compared,
    chapter_estimates_at,
    finite_size_shift,
    headline,
    other_rule,
)
from lmpflow.bench.ladder_unload import unload_rate_defaults


def markdown(rows: "Any", means: "Any", est: "Any", figure_path: str, command: str,
             imax: "Any" = None) -> str:
    """The BENCHMARKS.md section of the rate ladder."""
    lines = ["## Rate ladder: convergence to the chapter's protocol", "",
             f"Produced by `{command}` (lmpflow/bench/convergence.py; runs are a sweep in the "
             "shared store, so a rerun reuses and resumes them; per-run rows in "
             "`benchmarks/convergence/ladder.csv`). Protocol: one frictionless packing "
             "relaxed at phi = 0.5 per seed (shared by every mu, as in the chapter), friction "
             "switched on there, approach at max(rate, 1e-4) to phi_a (below jamming: the phi "
             "where the 1e-4 rung of the same mu and seed first reaches p = 1e-4, less 0.015), "
             "the passage through jamming at the rung's rate until p = 2e-3, the load to p_z at "
             "max(rate, 1e-5); then a decompression of the p_z packing at an adaptive rate "
             f"(I_v <= {UNLOAD_MAX_INERTIAL:g}, 1e-6 to 1e-4) until p <= 1e-7. N = 1000 unless "
             "stated, the chapter's dt and Table 12.1. Every number is measured against the "
             "chapter's protocol: its rate taken to 1e-7. Cost: CPU seconds of the run (for runs "
             "made before CPU timing, wall seconds; a rerun of the same run keeps the least "
             "measured, since the machine is shared and a wall time includes its waits).", "",
             "Estimators (mean over seeds; error = sqrt(sd^2/k + mean(err_i^2)/k), one seed "
             "takes the seed spread of the other rates): phi_J unload / loading = p -> 0 fit "
             "(median over pressure windows, bootstrap + window spread); phi_J energy = first "
             "E_k/E_p < 1e-5 on loading (the chapter's criterion); C_J unload = z* on the "
             "unloading branch taken to p = 0 (z* = C_J + B p^beta, beta = 1/2 unless BIC "
             "prefers it free, median over the pressure windows 1e-4 or 3e-4 to "
             "2e-3, 5e-3 or 1e-2) under the scene's rattler rule "
             "(iterated removal of particles with fewer than 4 contacts if mu = 0, else 2), and "
             "under the other rule (2 if mu = 0, else 4); C_J quasi-static = the same fit on "
             "the windows next to p = 0 (1e-6 to 3e-5 ... 1e-5 to 3e-4), failed where the "
             "unloading is dynamic there (median E_k/E_p > 1e-2): Table 12.2's C_J, from the "
             f"slow unloadings (I_v <= {UNLOAD_SLOW_IMAX:g}, rate >= 1e-7) of the rungs below; "
             "C_J at φ_J = z* of the loading at "
             "the loading's own φ_J. '–': the estimator failed on every seed (its reason is in "
             "the CSV). C_J columns use only rows made by the current estimator code (column "
             "`estimators` of the CSV; see `convergence.CHANGED`). The ladder's unloading "
             f"(I_v <= {UNLOAD_MAX_INERTIAL:g}) is dynamic next to p = 0 (E_k/E_p ~ 0.1 for "
             "mu = 0): its C_J unload carries that, and its C_J quasi-static fails.", "",
             "| μ | rate | N | seeds | φ_J unload | φ_J loading (p→0) | φ_J energy | C_J unload "
             "| C_J unload, other rule | C_J at φ_J | φ_z | E_k/E_p at p_z | CPU s/run |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    ladder = means[means["setting"] == "ladder"]
    for _, r in ladder.sort_values(["mu", "n", "rate"], ascending=[True, True, False]).iterrows():
        ek = 10 ** r["log10_ek_ep_z"] if np.isfinite(r.get("log10_ek_ep_z", np.nan)) else None
        other = other_rule(r["mu"], "C_J_p0_unload")
        lines.append(
            f"| {r['mu']:g} | {r['rate']:g} | {int(r['n'])} | {int(r['seeds'])} | "
            f"{_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
            f"{_fmt(r['phi_J_p0'], r['phi_J_p0_err'], 4)} | "
            f"{_fmt(r['phi_J_energy'], r['phi_J_energy_err'], 4)} | "
            f"{_fmt(r['C_J_p0_unload'], r['C_J_p0_unload_err'], 2)} | "
            f"{_fmt(r[other], r[f'{other}_err'], 2)} | "
            f"{_fmt(r['C_J_at_phi'], r['C_J_at_phi_err'], 2)} | "
            f"{_fmt(r['phi_z'], r['phi_z_err'], 4)} | "
            f"{'–' if ek is None else f'{ek:.2g}'} | {r['cpu_seconds']:.0f} |")
    lines += slow_lines(means)
    lines += ["", f"![rate ladder]({figure_path})", "",
              "**Chapter-protocol estimates** (rate 1e-7, N = 1000): each quantity fitted as "
              "v = v_inf + c rate^kappa (kappa = 1/2 and 1, weighted by the errors, over the "
              f"rungs at or below {FIT_MAX_RATE:g}), evaluated at 1e-7; error = fit error "
              "(scaled by chi^2/dof when above 1) and half the spread between the two forms. "
              "E_k/E_p at p_z: log10 fitted linearly in log10(load rate), slope beta measured.",
              "C_J quasi-static from the slowly unloaded rungs' rates ('rates fitted'; with "
              "two the form is not checked). C_J loading: z* of the loading extrapolated to "
              "p = 0 (the only C_J at μ = 1, whose unloading collapses; not quasi-static, so "
              "not the table's C_J elsewhere).",
              "", "| μ | φ_J unload | φ_J loading | φ_J energy | C_J quasi-static | C_J "
              "quasi-static, other rule | C_J unload (ladder) | C_J loading | C_J at φ_J | φ_z "
              "| E_k/E_p at p_z | β | rates fitted (φ_J unload, C_J) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, e in est.iterrows():
        ek, dex = e["ek_ep_z"], e["ek_ep_z_err_log10"]
        eks = "–" if ek is None or not np.isfinite(ek) else f"{ek:.2g} (±{dex:.2f} dex)"
        other = other_rule(e["mu"])
        lines.append(
            f"| {e['mu']:g} | {_fmt(e['phi_J_unload'], e['phi_J_unload_err'], 4)} | "
            f"{_fmt(e['phi_J_p0'], e['phi_J_p0_err'], 4)} | "
            f"{_fmt(e['phi_J_energy'], e['phi_J_energy_err'], 4)} | "
            f"{_fmt(e[TABLE_C], e[f'{TABLE_C}_err'], 2)} | "
            f"{_fmt(e[other], e[f'{other}_err'], 2)} | "
            f"{_fmt(e['C_J_p0_unload'], e['C_J_p0_unload_err'], 2)} | "
            f"{_fmt(e['C_J_p0'], e['C_J_p0_err'], 2)} | "
            f"{_fmt(e['C_J_at_phi'], e['C_J_at_phi_err'], 2)} | "
            f"{_fmt(e['phi_z'], e['phi_z_err'], 4)} | "
            f"{eks} | "
            f"{_fmt(e['ek_ep_beta'], e['ek_ep_beta_err'], 2)} | {int(e['phi_J_unload_rates'])}, "
            f"{int(e[f'{TABLE_C}_rates'])} |")
    h = headline(rows, means, est)
    own = h["estimate_errors"]
    compared = ", ".join(f"{m:g}" for m in c_compared(est)) or "none"
    lines += ["", f"Tolerances {TOL_PHI:g} in φ and {TOL_C:g} in C against the estimates "
              f"above (φ_J = {h['phi_key']}, C_J = {TABLE_C}, compared at μ = {compared}: "
              "where the estimate has one); the estimates' own largest "
              f"errors are {own[h['phi_key']]:.3g} (φ_J), {own[TABLE_C]:.3g} (C_J) and "
              f"{own['phi_z']:.3g} (φ_z): a distance smaller than them is not resolved.", ""]
    lines += ["**Accuracy front** (N = 1000): every protocol measured, cheapest first; the "
              "worst distance over μ of its seed means from the chapter-protocol estimates, ± "
              "that distance's error (the seed mean's and the estimate's in quadrature); CPU "
              "time of its Table 12.2 (4 μ × 3 seeds, loading plus unloading; 'runs' says how "
              "many of the 12 it has).", ""]
    lines += _front_table(h)
    b = h["best"]
    lines += ["", "Headline: " + ("no complete protocol is within the tolerances of every "
                                  "estimate yet." if b is None else
                                  f"the cheapest protocol within the tolerances is "
                                  f"{b['setting']} at rate {b['rate']:g}: Table 12.2 at "
                                  f"N = 1000 in {b['cpu_hours']:.2f} CPU-h.")]
    lines += finite_size_lines(rows, means)
    if imax is not None and len(imax):
        imax = unload_rate_defaults(imax)
        imax = imax[imax["dt_factor"] == 1.0]
        lines += ["", "Unloading rate: the same p_z packings (N = 1000, the chapter's dt; "
                  "'rung': its run) decompressed with the inertial number bounded at "
                  "different I_max:", "",
                  "| μ | rung | loaded at | I_max | φ_J unload (p→0) | φ_J (p < 1e-6) | steps "
                  "| CPU s |", "|---|---|---|---|---|---|---|---|"]
        for _, r in imax.iterrows():
            lines.append(f"| {r['mu']:g} | {str(r['rung'])[:8]} | {r['rate']:g} | "
                         f"{r['max_inertial']:g} | "
                         f"{_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 5)} | "
                         f"{_fmt(r['phi_J_unload_cross'], None, 5)} | {int(r['steps'])} | "
                         f"{float(r['cpu_seconds']):.0f} |")
    missing = [f"{p}" for p in PHASES if p not in set(rows.get("phase", []))]
    if missing:
        lines += ["", f"Phases with no finished rung yet: {', '.join(missing)}."]
    return "\n".join(lines) + "\n"


def slow_lines(means: "Any") -> list[str]:
    """The table of the slowly unloaded rungs (:data:`SLOW_SETTING`): C_J's reference."""
    slow = means[means["setting"] == SLOW_SETTING]
    if slow.empty:
        return []
    lines = ["", f"Slow unloadings (C_J's reference): the p_z packings of the rungs above "
             "(N = 1000, loaded at 1e-4, 1e-5 and 1e-6; 'seeds': how many were unloaded) "
             f"decompressed at I_v <= "
             f"{UNLOAD_SLOW_IMAX:g} (rate >= 1e-7), μ = "
             f"{', '.join(f'{m:g}' for m in SLOW_UNLOAD_MUS)} (at μ = 1 the packing collapses "
             "from p ~ 1e-4 to 0 within a few samples: no C_J). CPU s: the unloading's.", "",
             "| μ | rate | seeds | φ_J unload | C_J quasi-static | C_J quasi-static, other "
             "rule | C_J unload (windows from 1e-4) | CPU s/unloading |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in slow.sort_values(["mu", "rate"], ascending=[True, False]).iterrows():
        other = other_rule(r["mu"])
        lines.append(
            f"| {r['mu']:g} | {r['rate']:g} | {int(r['seeds'])} | "
            f"{_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
            f"{_fmt(r[TABLE_C], r[f'{TABLE_C}_err'], 2)} | "
            f"{_fmt(r[other], r[f'{other}_err'], 2)} | "
            f"{_fmt(r['C_J_p0_unload'], r['C_J_p0_unload_err'], 2)} | "
            f"{r.get('unload_cpu_seconds', np.nan):.0f} |")
    return lines


def finite_size_lines(rows: "Any", means: "Any", n: int = 4096) -> list[str]:
    """The section of Table 12.2 at size ``n``: the finite-size shift, the chapter-protocol
    estimate at ``n`` and the accuracy front there (empty if ``n`` was not run)."""
    shift = finite_size_shift(means, n)
    est = chapter_estimates_at(means, n)
    if shift.empty or est.empty:
        return []
    check = finite_size_shift(means, n, rate=1e-3)
    fast = finite_size_shift(means, n, setting=FRONT_SETTING)
    hyb = finite_size_shift(means, n, setting=HYBRID_SETTING)
    lines = ["", f"**Table 12.2 at N = {n}.** The chapter-protocol estimate at N = {n} is the "
             f"N = 1000 estimate plus the finite-size shift m({n}) - m(1000) measured at "
             f"rate {SHIFT_RATE:g} with the chapter's dt (errors in quadrature). That assumes "
             "the shift does not change with the rate below 1e-4; the same shift at 1e-3 and "
             "under the fast protocol (dt x 2, unload I_v <= 1e-3; 3 seeds at each size) is "
             "shown as the check. C_J (quasi-static) needs a slow unloading, which the "
             f"N = {n} ladder rungs did not get: its shift is the hybrid protocol's (dt x 2, "
             "unload I_v <= 1e-3, 3e-5 below p = 2e-3; marked †), measured on the seeds "
             "shown.", "",
             f"| μ | protocol | seeds (N = 1000 / N = {n}) | Δφ_J unload | ΔC_J unload "
             "| Δφ_z |",
             "|---|---|---|---|---|---|"]
    for name, tab in ((f"ladder, {SHIFT_RATE:g}", shift), ("ladder, 0.001", check),
                      ("fast (dt x2, 1e-4)", fast), ("hybrid (dt x2, 1e-4)", hyb)):
        for _, r in tab.iterrows():
            lines.append(f"| {r['mu']:g} | {name} | {int(r['seeds_base'])} / {int(r['seeds'])} "
                         f"| {_fmt(r['phi_J_unload'], r['phi_J_unload_err'], 4)} | "
                         f"{_fmt(r[TABLE_C], r[f'{TABLE_C}_err'], 2)} | "
                         f"{_fmt(r['phi_z'], r['phi_z_err'], 4)} |")
    lines += ["", f"| μ | φ_J unload | C_J unload | φ_z (chapter-protocol estimate, N = {n}) |",
              "|---|---|---|---|"]
    for _, e in est.iterrows():
        star = {c: {"front": "*", "hybrid": "†"}.get(e[f"{c}_shift"], "") if np.isfinite(e[c])
                else "" for c in ("phi_J_unload", TABLE_C, "phi_z")}
        lines.append(f"| {e['mu']:g} | {_fmt(e['phi_J_unload'], e['phi_J_unload_err'], 4)}"
                     f"{star['phi_J_unload']} | {_fmt(e[TABLE_C], e[f'{TABLE_C}_err'], 2)}"
                     f"{star[TABLE_C]} | {_fmt(e['phi_z'], e['phi_z_err'], 4)}{star['phi_z']} |")
    h = headline(rows, means, est, n)
    lines += ["", f"Accuracy front at N = {n} (as above, against these estimates):", ""]
    lines += _front_table(h)
    done = [v for v in h["rates"] if v["complete"]]
    best_phi = [v for v in done if all(v.get(f"max_err_{k}", np.inf) <= TOL_PHI
                                       for k in (h["phi_key"], "phi_z"))]
    hybrid_runs = max((v["runs"] for v in h["rates"] if v["setting"] == HYBRID_SETTING),
                      default=0)
    lines += ["", f"Headline at N = {n}: " + (
        "no complete protocol yet." if not done else
        ("; ".join(f"{v['setting']}: Table 12.2 in {v['cpu_hours']:.2f} CPU-h, "
                   f"within {TOL_PHI:g} in φ_J and φ_z" for v in best_phi) or
         "no complete protocol within the φ tolerance") +
        (f"; all of Table 12.2, C_J within {TOL_C:g} included (compared at μ = "
         f"{', '.join(f'{m:g}' for m in c_compared(est))}; the estimate's own C_J error is up "
         f"to {h['estimate_errors'][TABLE_C]:.2f}): {h['best']['setting']}, in "
         f"{h['best']['cpu_hours']:.2f} CPU-h" if h["best"] else
         f"; none is certified within {TOL_C:g} in C_J (the estimate's "
         f"own C_J error is up to {h['estimate_errors'][TABLE_C]:.2f}; "
         "only a protocol with a quasi-static unloading has a C_J, and "
         f"at this size it has {hybrid_runs} of its "
         f"{len(MUS) * len(SEEDS)} runs)")
        + ".")]
    return lines


def _front_table(h: dict[str, Any]) -> list[str]:
    """The accuracy front of :func:`headline` as a Markdown table, cheapest first."""
    out = ["| protocol | runs | Table 12.2 CPU-h | worst Δφ_J | worst ΔC_J | worst Δφ_z | "
           f"within {TOL_PHI:g} / {TOL_C:g} |", "|---|---|---|---|---|---|---|"]
    for v in h["rates"]:
        cells = []
        for key in (h["phi_key"], TABLE_C, "phi_z"):
            d, sg = v.get(f"max_err_{key}", np.inf), v.get(f"sigma_{key}", np.nan)
            cells.append("–" if not np.isfinite(d) else _fmt(d, sg, 2 if key == TABLE_C
                                                             else 4))
        name = (f"{v['setting']}, rate {v['rate']:g}" if v["setting"] in ("ladder", SLOW_SETTING)
                else v["setting"])
        out.append(f"| {name} | {v['runs']} | {v['cpu_hours']:.2f} | " + " | ".join(cells)
                   + f" | {'yes' if v['within'] else 'no'} |")
    return out


def _fmt(v: Any, e: Any, digits: int) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.{digits}f} ± {e:.{digits}f}" if e is not None and np.isfinite(e) else \
        f"{v:.{digits}f}"


PANELS = (("phi_J_p0", r"$\phi_J$ ($p \to 0$, loading)"),
          ("phi_J_unload", r"$\phi_J$ ($p \to 0$, unloading)"),
          ("phi_J_energy", r"$\phi_J$ ($E_k/E_p < 10^{-5}$)"),
          ("C_J_p0_unload", r"$C_J$ ($z^* \to p = 0$, unloading)"), ("phi_z", r"$\phi_z$"),
          ("log10_ek_ep_z", r"$\log_{10} E_k/E_p$ at $p_z$"))


def figure(means: "Any", est: "Any", path: Path) -> Path:
    """Each estimator against the rate (log axis), error bars, one colour per mu; the
    chapter-protocol estimate at 1e-7 as an open marker; N = 4096 as squares."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 7.5), constrained_layout=True)
    axes = fig.subplots(2, 3)
    colours = dict(zip(MUS, ("C0", "C1", "C2", "C3")))
    for ax, (col, label) in zip(axes.flat, PANELS):
        for (mu, n), g in means[means["setting"] == "ladder"].groupby(["mu", "n"]):
            if col not in g or g[col].isna().all():
                continue
            x = g["load_rate"] if col == "log10_ek_ep_z" else g["rate"]
            shift = 1.0 + 0.06 * MUS.index(mu) if mu in MUS else 1.0
            ax.errorbar(x * shift, g[col], yerr=g[f"{col}_err"], fmt="o-" if n == 1000
                        else "s--", ms=4, lw=0.8, capsize=2, color=colours.get(mu, "k"),
                        label=f"μ = {mu:g}" + ("" if n == 1000 else f", N = {n}"))
        for _, r in est.iterrows():
            key = "ek_ep_z" if col == "log10_ek_ep_z" else col
            v = r.get(key)
            if v is None or not np.isfinite(v):
                continue
            if col == "log10_ek_ep_z":
                v, e = np.log10(v), r["ek_ep_z_err_log10"]
            else:
                e = r[f"{col}_err"]
            ax.errorbar([CHAPTER_RATE], [v], yerr=[e], fmt="o", mfc="white", ms=6,
                        capsize=3, color=colours.get(r["mu"], "k"))
        ax.axvline(CHAPTER_RATE, color="gray", ls=":", lw=0.8)
        ax.set(xscale="log", xlabel=r"rate $\dot\varepsilon_v$ through jamming"
               if col != "log10_ek_ep_z" else r"load rate $\dot\varepsilon_v$", ylabel=label)
    axes.flat[0].legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
