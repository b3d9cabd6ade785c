"""Statistics of the ladder's rows (pure: no I/O): seed means, the extrapolation to the
chapter's rate (the chapter-protocol estimates), the finite-size shift and the accuracy front.

:func:`seed_means` averages a rung's seeds; :func:`chapter_estimates` extrapolates each Table
12.2 quantity to the chapter's rate 1e-7 (:func:`extrapolate`); :func:`chapter_estimates_at`
moves that estimate to another size by the measured finite-size shift; :func:`headline`
ranks every protocol measured by cost against the estimates, within :data:`TOL_PHI` and
:data:`TOL_C`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from lmpflow.bench.ladder_protocol import (
    CHAPTER_RATE,
    FIT_MAX_RATE,
    FRONT_SETTING,
    HYBRID_SETTING,
    MUS,
    SEEDS,
    SLOW_SETTING,
    with_defaults,
)
from lmpflow.bench.ladder_rows import ESTIMATORS, TABLE_C


def seed_means(rows: "Any", columns: tuple[str, ...] = ESTIMATORS + ("phi_z",)) -> "Any":
    """Mean over seeds per (mu, rate, n) and column; ``_err`` combines the standard error of
    the seed mean with the runs' own errors: sqrt(sd^2/k + mean(err_i^2)/k). A single seed
    takes the largest seed spread measured at the same mu (same n first, else any n) at
    other rates (the statistical floor) as its sd; NaN when there is none.
    ``log10_ek_ep_z_err`` is the seed part alone (sd/sqrt(k)) of log10 E_k/E_p at p_z."""
    out = []
    for (mu, rate, n, label), g in with_defaults(rows).groupby(["mu", "rate", "n", "setting"]):
        rec: dict[str, Any] = {"mu": mu, "rate": rate, "n": n, "setting": label,
                               "seeds": len(g)}
        for c in columns:
            v = g[c].astype(float).dropna()
            e = g.loc[v.index, f"{c}_err"].astype(float).fillna(0.0)
            k = len(v)
            if k == 0:
                rec[c], rec[f"{c}_err"] = np.nan, np.nan
                continue
            sd = float(v.std(ddof=1)) if k > 1 else _floor(rows, mu, n, c)
            rec[c] = float(v.mean())
            rec[f"{c}_err"] = float(np.sqrt(sd**2 / k + np.mean(e**2) / k))
            rec[f"{c}_sd"] = sd
        if "ek_ep_z" in g:
            lr = np.log10(g["ek_ep_z"].astype(float).dropna())
            sd = float(lr.std(ddof=1)) if len(lr) > 1 else _floor(
                rows.assign(log10_ek=np.log10(rows["ek_ep_z"].astype(float))), mu, n, "log10_ek")
            rec["log10_ek_ep_z"] = float(lr.mean()) if len(lr) else np.nan
            rec["log10_ek_ep_z_err"] = sd / np.sqrt(len(lr)) if len(lr) else np.nan
            rec["load_rate"] = float(g["load_rate"].iloc[0])
        rec["cpu_seconds"] = float(g["cpu_seconds"].mean())
        if "unload_cpu_seconds" in g:
            rec["unload_cpu_seconds"] = float(g["unload_cpu_seconds"].mean())
        out.append(rec)
    return pd.DataFrame(out)


def _floor(rows: "Any", mu: float, n: int, c: str) -> float:
    for same_n in (True, False):  # N = 4096 has one seed: borrow N = 1000's spread
        sel = with_defaults(rows)
        sel = sel[(sel["mu"] == mu) & ((sel["n"] == n) if same_n else True)]
        sds = [g[c].astype(float).dropna().std(ddof=1)  # one protocol's seeds: one group
               for _, g in sel.groupby(["rate", "n", "setting"]) if g[c].notna().sum() > 1]
        if sds:
            return float(np.nanmax(sds))
    return float("nan")


def extrapolate(rate: "Any", value: "Any", err: "Any", to: float = CHAPTER_RATE,
                kappas: tuple[float, ...] = (0.5, 1.0)) -> dict[str, Any]:
    """v(rate) = v_inf + c rate^kappa, weighted least squares for each kappa, evaluated at
    ``to``: the value is the mean over kappas, the error the fit's (covariance scaled by
    max(1, chi^2/dof)) combined with half the spread over kappas. Needs >= 2 rates."""
    r, v, e = (np.asarray(a, dtype=float) for a in (rate, value, err))
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
    r, v, e = r[ok], v[ok], e[ok]
    if len(np.unique(r)) < 2:
        return {"value": None, "err": None, "note": "fewer than 2 rates"}
    preds, sigs, fits = [], [], []
    for kap in kappas:
        a = np.column_stack([np.ones_like(r), r**kap]) / e[:, None]
        coef, *_ = np.linalg.lstsq(a, v / e, rcond=None)
        cov = np.linalg.inv(a.T @ a)
        dof = len(r) - 2
        chi2 = float(np.sum((a @ coef - v / e) ** 2))
        cov = cov * max(1.0, chi2 / dof) if dof > 0 else cov
        g = np.array([1.0, to**kap])
        preds.append(float(g @ coef))
        sigs.append(float(np.sqrt(g @ cov @ g)))
        fits.append({"kappa": kap, "v_inf": float(coef[0]), "c": float(coef[1]),
                     "chi2_dof": chi2 / dof if dof > 0 else None})
    spread = max(preds) - min(preds)
    return {"value": float(np.mean(preds)), "err": float(np.hypot(max(sigs), spread / 2)),
            "fits": fits, "rates": sorted(set(r.tolist())),
            "note": "two rates only: no check of the form" if len(np.unique(r)) == 2 else ""}


def extrapolate_ek_ep(load_rate: "Any", log10_value: "Any", log10_err: "Any",
                      to: float = CHAPTER_RATE) -> dict[str, Any]:
    """log10(E_k/E_p at p_z) = a + beta log10(rate), weighted fit; beta measured, the value
    at ``to`` with the fit's error (covariance scaled by max(1, chi^2/dof))."""
    x, y, e = (np.asarray(a, dtype=float) for a in (load_rate, log10_value, log10_err))
    ok = np.isfinite(y) & np.isfinite(e) & (e > 0)
    x, y, e = np.log10(x[ok]), y[ok], e[ok]
    if len(np.unique(x)) < 2:
        return {"value": None, "err_log10": None, "beta": None}
    a = np.column_stack([np.ones_like(x), x]) / e[:, None]
    coef, *_ = np.linalg.lstsq(a, y / e, rcond=None)
    cov = np.linalg.inv(a.T @ a)
    dof = len(x) - 2
    chi2 = float(np.sum((a @ coef - y / e) ** 2))
    cov = cov * max(1.0, chi2 / dof) if dof > 0 else cov
    g = np.array([1.0, np.log10(to)])
    return {"value": float(10 ** (g @ coef)), "err_log10": float(np.sqrt(g @ cov @ g)),
            "beta": float(coef[1]), "beta_err": float(np.sqrt(cov[1, 1]))}


SLOW_QUANTITIES = (TABLE_C, f"{TABLE_C}_rule2", f"{TABLE_C}_rule4")
"""Quantities whose chapter-protocol estimate comes from the slowly unloaded rungs
(:data:`SLOW_SETTING`): the ladder's own unloading is dynamic next to p = 0."""
TABLE_QUANTITIES = ("phi_J_unload", "phi_J_p0", "phi_J_energy", "C_J_p0_unload",
                    "C_J_p0_unload_rule4", "C_J_p0_unload_rule2", "C_J_p0", "C_J_at_phi",
                    "phi_z") + SLOW_QUANTITIES


def chapter_estimates(means: "Any", n: int = 1000) -> "Any":
    """The chapter-protocol estimate (at 1e-7) of each Table 12.2 quantity and mu: the ladder
    extrapolated over its rates, the :data:`SLOW_QUANTITIES` over the rates of the slowly
    unloaded rungs."""
    rows = []
    slow = means[(means["setting"] == SLOW_SETTING) & (means["n"] == n)]
    means = means[means["setting"] == "ladder"]
    for mu, g in means[(means["n"] == n) & (means["rate"] <= FIT_MAX_RATE)].groupby("mu"):
        rec: dict[str, Any] = {"mu": mu}
        for c in TABLE_QUANTITIES:
            src = slow[slow["mu"] == mu] if c in SLOW_QUANTITIES else g
            if c not in src:
                rec[c], rec[f"{c}_err"], rec[f"{c}_rates"] = np.nan, np.nan, 0
                continue
            x = extrapolate(src["rate"], src[c], src[f"{c}_err"])
            rec[c], rec[f"{c}_err"] = x["value"], x["err"]
            rec[f"{c}_rates"] = len(x.get("rates", []))
        every = means[(means["n"] == n) & (means["mu"] == mu)]  # the scaling: every rate
        ek = extrapolate_ek_ep(every["load_rate"], every["log10_ek_ep_z"],
                               every["log10_ek_ep_z_err"])
        rec["ek_ep_z"], rec["ek_ep_z_err_log10"] = ek["value"], ek["err_log10"]
        rec["ek_ep_beta"], rec["ek_ep_beta_err"] = ek.get("beta"), ek.get("beta_err")
        rows.append(rec)
    return pd.DataFrame(rows)


SHIFT_RATE = 1e-4
"""The rate at which the finite-size shift is measured (both sizes at the chapter's dt)."""
BASE_N = 1000


def finite_size_shift(means: "Any", n: int, rate: float = SHIFT_RATE,
                      setting: str = "ladder") -> "Any":
    """Per mu and Table 12.2 quantity, the shift from N = 1000 to ``n`` of the seed means at
    one protocol (``setting`` at ``rate``): d = m_n - m_1000, error in quadrature."""
    rows = []
    for mu in MUS:
        a = means[(means["mu"] == mu) & (means["n"] == BASE_N) & (means["rate"] == rate) &
                  (means["setting"] == setting)]
        b = means[(means["mu"] == mu) & (means["n"] == n) & (means["rate"] == rate) &
                  (means["setting"] == setting)]
        if a.empty or b.empty:
            continue
        rec: dict[str, Any] = {"mu": mu, "rate": rate, "setting": setting,
                               "seeds": int(b.iloc[0]["seeds"]),
                               "seeds_base": int(a.iloc[0]["seeds"])}
        for c in TABLE_QUANTITIES:
            rec[c] = float(b.iloc[0][c]) - float(a.iloc[0][c])
            rec[f"{c}_err"] = float(np.hypot(b.iloc[0][f"{c}_err"], a.iloc[0][f"{c}_err"]))
        rows.append(rec)
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=["mu"])


def chapter_estimates_at(means: "Any", n: int) -> "Any":
    """The chapter-protocol estimate at size ``n``: the N = 1000 estimate (the ladder's
    extrapolation to 1e-7) plus the finite-size shift measured at :data:`SHIFT_RATE` with the
    chapter's dt, errors in quadrature; where the ladder's shift is missing (a quantity whose
    N = ``n`` ladder rows predate its estimator), the shift measured under
    :data:`FRONT_SETTING` (column ``<q>_shift``: which). Assumes the shift does not depend on
    the rate below 1e-4 (the shift at 1e-3 is reported beside it as a check); E_k/E_p at p_z
    from the size's own rates."""
    if not (means["n"] == n).any():
        return pd.DataFrame(columns=["mu"])
    base = chapter_estimates(means, BASE_N).set_index("mu")
    base = base.apply(pd.to_numeric, errors="coerce")  # an estimate that failed is None
    shifts = [("ladder", finite_size_shift(means, n).set_index("mu")),
              ("hybrid", finite_size_shift(means, n, setting=HYBRID_SETTING).set_index("mu")),
              ("front", finite_size_shift(means, n, setting=FRONT_SETTING).set_index("mu"))]
    own = chapter_estimates(means, n).set_index("mu") if (means["n"] == n).any() else None
    rows = []
    for mu in base.index:
        if not any(mu in sh.index for _, sh in shifts):
            continue
        rec: dict[str, Any] = {"mu": mu}
        for c in TABLE_QUANTITIES:
            rec[c], rec[f"{c}_err"], rec[f"{c}_shift"] = np.nan, np.nan, ""
            for name, sh in shifts:
                if mu in sh.index and np.isfinite(sh.loc[mu, c]):
                    rec[c] = base.loc[mu, c] + sh.loc[mu, c]
                    rec[f"{c}_err"] = float(np.hypot(base.loc[mu, f"{c}_err"],
                                                     sh.loc[mu, f"{c}_err"]))
                    rec[f"{c}_shift"] = name
                    break
            rec[f"{c}_rates"] = base.loc[mu, f"{c}_rates"]
        for c in ("ek_ep_z", "ek_ep_z_err_log10", "ek_ep_beta", "ek_ep_beta_err"):
            rec[c] = own.loc[mu, c] if own is not None and mu in own.index else np.nan
        rows.append(rec)
    return pd.DataFrame(rows)


TOL_PHI, TOL_C = 0.005, 0.1
"""The headline's tolerances against the chapter-protocol estimate."""


def headline(rows: "Any", means: "Any", est: "Any", n: int = 1000) -> dict[str, Any]:
    """The accuracy front at size ``n``: for every protocol (setting and rate), the worst
    distance over mu of its seed means of phi_J (the table's estimator), C_J (TABLE_C) and
    phi_z from the chapter-protocol estimate, with that distance's error (the seed mean's and
    the estimate's, in quadrature), whether every distance is within TOL_PHI / TOL_C, and the
    CPU time of its Table 12.2 (every mu and seed: loading plus unloading). ``best`` is the
    cheapest protocol within the tolerances."""
    phi_key = "phi_J_unload" if est["phi_J_unload"].notna().all() else "phi_J_p0"
    verdicts = []
    rows = with_defaults(rows)
    for (label, rate), g in means[means["n"] == n].groupby(["setting", "rate"]):
        ok = True
        worst: dict[Any, Any] = {}
        sigma: dict[Any, Any] = {}
        for _, e in est.iterrows():
            m = g[g["mu"] == e["mu"]]
            for key, tol in ((phi_key, TOL_PHI), (TABLE_C, TOL_C), ("phi_z", TOL_PHI)):
                if key == TABLE_C and not _finite(e[key]):
                    continue  # no estimate to compare with (the frictional collapse: mu = 1)
                have = not m.empty and np.isfinite(m.iloc[0][key]) and _finite(e[key])
                d = abs(float(m.iloc[0][key]) - float(e[key])) if have else np.inf
                if d >= worst.get(key, -1.0):
                    worst[key] = d
                    sigma[key] = float(np.hypot(m.iloc[0][f"{key}_err"], e[f"{key}_err"])
                                       ) if have else np.nan
                ok &= d <= tol
        if TABLE_C not in worst:  # no mu to compare C_J at: not certified in C
            ok, worst[TABLE_C], sigma[TABLE_C] = False, np.inf, np.nan
        sel = rows[(rows["rate"] == rate) & (rows["n"] == n) & (rows["setting"] == label)]
        unload_cpu = (float(sel["unload_cpu_seconds"].fillna(0).sum())
                      if "unload_cpu_seconds" in sel else 0.0)
        cpu = float(sel["cpu_seconds"].sum()) + unload_cpu
        complete = len(sel) >= len(MUS) * len(SEEDS)
        imaxes = sel["unload_imax"].dropna()
        verdicts.append({"setting": label, "rate": rate, "within": bool(ok),
                         "dt_factor": float(sel["dt_factor"].iloc[0]) if len(sel) else 1.0,
                         "unload_imax": float(imaxes.iloc[0]) if len(imaxes) else None,
                         "complete": complete, "runs": len(sel), "cpu_hours": cpu / 3600,
                         **{f"max_err_{k}": v for k, v in worst.items()},
                         **{f"sigma_{k}": v for k, v in sigma.items()}})
    good = [v for v in verdicts if v["within"] and v["complete"]]
    best = min(good, key=lambda v: v["cpu_hours"]) if good else None
    errs = {key: est[f"{key}_err"].astype(float).dropna() for key in (phi_key, TABLE_C, "phi_z")}
    own = {key: float(e.max()) if len(e) else np.nan for key, e in errs.items()}
    return {"phi_key": phi_key, "rates": sorted(verdicts, key=lambda v: v["cpu_hours"]),
            "best": best, "estimate_errors": own}


def _finite(v: Any) -> bool:
    return v is not None and bool(np.isfinite(float(v)))


def c_compared(est: "Any") -> list[float]:
    """The mu whose chapter-protocol estimate has a C_J (the front compares C_J there)."""
    return [float(m) for m, v in zip(est["mu"], est[TABLE_C]) if _finite(v)]


def other_rule(mu: float, column: str = TABLE_C) -> str:
    """The ``column`` of the rattler rule the scene does not use (2 if mu = 0, else 4)."""
    return f"{column}_rule2" if mu == 0 else f"{column}_rule4"
