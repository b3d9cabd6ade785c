"""Jamming fraction and the pressure law of eq. (12.7).

.. math::  p = \\lambda \\frac{\\phi C}{\\phi_J} (-\\varepsilon_v)
           \\,[1 - \\gamma_p (-\\varepsilon_v)],
           \\qquad \\varepsilon_v = \\ln(\\phi_J/\\phi),

with C the coordination number (rattlers excluded, ``z_star``). Given :math:`\\phi_J`, the
scaled pressure :math:`y = p\\phi_J/(C\\phi)` is a quadratic in :math:`x = -\\varepsilon_v`
without constant term, :math:`y = \\lambda x - \\lambda\\gamma_p x^2`; :func:`fit_pressure_law`
fits it by least squares (``scipy.optimize.curve_fit``) and returns standard errors from
the covariance.

The estimators of :math:`\\phi_J` and :math:`C_J` (with uncertainties and verdicts) follow
below the pressure law.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import curve_fit

from lmpflow.post import lsq
from lmpflow.post.lsq import free, linear, power


@dataclass(frozen=True)
class PressureLaw:
    """Fit of eq. (12.7): parameters, standard errors, and fit quality."""

    lam: float
    lam_err: float
    gamma_p: float
    gamma_p_err: float
    n_points: int
    r2: float

    def predict(self, phi: np.ndarray, c: np.ndarray, phi_j: float) -> np.ndarray:
        x = np.log(np.asarray(phi) / phi_j)
        return self.lam * np.asarray(phi) * np.asarray(c) / phi_j * x * (1 - self.gamma_p * x)


def strain(phi: np.ndarray, phi_j: float) -> np.ndarray:
    """Compressive volumetric strain -eps_v = ln(phi/phi_J)."""
    return np.log(np.asarray(phi, dtype=float) / phi_j)


def scaled_pressure(p: np.ndarray, phi: np.ndarray, c: np.ndarray, phi_j: float) -> np.ndarray:
    """p phi_J / (C phi), the ordinate of Figure 12.1(c)."""
    return np.asarray(p) * phi_j / (np.asarray(c) * np.asarray(phi))


def fit_pressure_law(phi: np.ndarray, c: np.ndarray, p: np.ndarray, phi_j: float, *,
                     p_max: float | None = None) -> PressureLaw | None:
    """Least-squares lambda and gamma_p of eq. (12.7) over phi > phi_J, C > 0, p > 0 (None
    when fewer than 4 points or the fit fails)."""
    phi, c, p = (np.asarray(a, dtype=float) for a in (phi, c, p))
    sel = (phi > phi_j) & (c > 0) & (p > 0) & np.isfinite(p)
    if p_max is not None:
        sel &= p <= p_max
    if sel.sum() < 4:
        return None
    x, y = strain(phi[sel], phi_j), scaled_pressure(p[sel], phi[sel], c[sel], phi_j)

    def model(x: np.ndarray, lam: float, g: float) -> np.ndarray:
        return lam * x * (1 - g * x)

    lam0 = float(np.sum(x * y) / np.sum(x * x))
    try:
        (lam, g), cov = curve_fit(model, x, y, p0=(lam0, 0.0), maxfev=5000)
    except (RuntimeError, ValueError):
        return None
    err = np.sqrt(np.diag(cov))
    resid = y - model(x, lam, g)
    r2 = 1 - float(np.sum(resid**2) / np.sum((y - y.mean()) ** 2))
    return PressureLaw(float(lam), float(err[0]), float(g), float(err[1]), int(sel.sum()), r2)


def coordination_at(phi: np.ndarray, c: np.ndarray, phi_j: float) -> float:
    """C at phi_J, linearly interpolated in phi along the (increasing) loading branch."""
    phi, c = np.asarray(phi, dtype=float), np.asarray(c, dtype=float)
    k = int(np.searchsorted(phi, phi_j))
    if k == 0 or k >= len(phi):
        return float(c[min(k, len(c) - 1)])
    f = (phi_j - phi[k - 1]) / (phi[k] - phi[k - 1]) if phi[k] > phi[k - 1] else 0.0
    return float(c[k - 1] + f * (c[k] - c[k - 1]))


# --------------------------------------------------------------------------------------------
# Estimators of phi_J and C_J, each with an uncertainty and a verdict.
#
# Windows: a fit is repeated on several pressure windows [p_lo, p_hi]; the estimate is the
# median over the windows whose fit is acceptable, and its uncertainty combines the
# statistical error (moving-block bootstrap of the residuals: consecutive samples are
# correlated) with the systematic one (half the spread of the window results):
# err = sqrt(median(sigma_boot)^2 + (spread/2)^2). Fewer than two acceptable windows, or an
# error above ``max_err``, make the estimate *failed*: it carries no value, only the reason.

P_WINDOWS: tuple[tuple[float, float], ...] = tuple(
    (lo, hi) for lo in (1e-4, 3e-4, 1e-3) for hi in (2e-3, 5e-3, 1e-2) if hi >= 5 * lo)
"""Pressure windows of the p -> 0 fits (p_hi >= 5 p_lo)."""

C_WINDOWS: tuple[tuple[float, float], ...] = tuple(
    (lo, hi) for lo in (1e-4, 3e-4) for hi in (2e-3, 5e-3, 1e-2))
"""Pressure windows of the z* -> C_J fits: the square root is the law near jamming only, and
windows from p = 1e-3 (5 % of p_z) up carried its largest corrections (a slow unloading's
two such windows gave 5.04 and 5.96 where the six nearer gave 5.90-6.06; over the 40 ladder
unloadings they doubled the failed fits)."""


MAX_POINTS = 300
"""Samples per window a fit uses (evenly spaced along the window; bounds the cost)."""


def _thin(order: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    if len(order) <= max_points:
        return order
    return order[np.linspace(0, len(order) - 1, max_points).round().astype(int)]


@dataclass(frozen=True)
class Estimate:
    """One estimator's value, its uncertainty, and what it is.

    ``value`` and ``err`` are ``None`` when the estimator failed; ``flag`` then says why, and
    otherwise names any reason not to trust the value (empty when there is none).
    """

    name: str
    value: float | None
    err: float | None
    method: str
    flag: str = ""
    details: dict | None = None

    @property
    def ok(self) -> bool:
        return self.value is not None and not self.flag

    def as_dict(self) -> dict:
        return {"value": self.value, "err": self.err, "method": self.method,
                "flag": self.flag, **({"details": self.details} if self.details else {})}


def _failed(name: str, method: str, why: str, details: dict | None = None) -> Estimate:
    return Estimate(name, None, None, method, f"failed: {why}", details)


def energy_criterion(phi: np.ndarray, p: np.ndarray, ek_ep: np.ndarray,
                     threshold: float = 1e-5,
                     baseline_p: tuple[float, float] = (5e-4, 2e-3)) -> Estimate:
    """The chapter's phi_J: first phi on loading where E_k/E_p < ``threshold`` (with p > 0),
    interpolated in log(E_k/E_p); err = half the sample spacing there.

    Flagged *rate-contaminated* when the measured elastic baseline of E_k/E_p just above
    jamming (its median over the samples with ``baseline_p[0] <= p <= baseline_p[1]``) lies
    within a factor 10 of the threshold (or above it): the baseline scales as the rate
    squared, so there the crossing is set by the rate rather than by jamming.
    """
    method = f"first phi with E_k/E_p < {threshold:g} on loading"
    phi, p, r = (np.asarray(a, dtype=float) for a in (phi, p, ek_ep))
    ok = np.isfinite(r) & (p > 0)
    hit = np.flatnonzero(ok & (r < threshold))
    if not len(hit):
        return _failed("phi_J_energy", method, f"E_k/E_p never fell below {threshold:g}")
    k = int(hit[0])
    usable = np.flatnonzero(ok[:k])
    if not len(usable):
        return _failed("phi_J_energy", method, "E_k/E_p was below the threshold from the first "
                                               "usable sample")
    j = int(usable[-1])  # the last usable sample before the crossing
    value, err = float(phi[k]), float(abs(phi[k] - phi[j]) / 2)
    if j == k - 1 and r[j] > 0 and r[k] > 0:
        f = (np.log(threshold) - np.log(r[j])) / (np.log(r[k]) - np.log(r[j]))
        value = float(phi[j] + f * (phi[k] - phi[j]))
    sel = ok & (p >= baseline_p[0]) & (p <= baseline_p[1])
    base = float(np.median(r[sel])) if sel.any() else None
    flag = ""
    if base is None:
        flag = (f"rate contamination unknown: no samples with {baseline_p[0]:g} <= p <= "
                f"{baseline_p[1]:g}")
    elif base > threshold / 10:
        flag = (f"rate-contaminated: elastic baseline of E_k/E_p = {base:.2g} at "
                f"{baseline_p[0]:g} <= p <= {baseline_p[1]:g}, within 10x of {threshold:g}")
    return Estimate("phi_J_energy", value, err, method, flag, {"baseline": base})


def _block_bootstrap(resid: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """Residual series resampled in moving blocks of length ~ n^(1/3)."""
    n = len(resid)
    b = max(1, int(round(n ** (1 / 3))))
    starts = rng.integers(0, n - b + 1, size=(n_boot, -(-n // b)))
    idx = (starts[:, :, None] + np.arange(b)).reshape(n_boot, -1)[:, :n]
    return resid[idx]


def _bic(y: np.ndarray, fitted: np.ndarray, k: int) -> float:
    """Bayesian information criterion of a least-squares fit with k parameters."""
    n = len(y)
    return n * np.log(max(float(np.sum((y - fitted) ** 2)), 1e-300) / n) + k * np.log(n)


def _bootstrap_sigma(refit, fitted: np.ndarray, resid: np.ndarray, rng: np.random.Generator,
                     n_boot: int, batch: Callable[[np.ndarray], np.ndarray] | None = None
                     ) -> float | None:
    """Standard deviation of ``refit(fitted + resampled residuals)`` (the parameter of
    interest); None when fewer than half the refits converge.

    ``batch``, when given, refits every resample at once (rows of its argument) and returns
    the parameter of each, NaN where it cannot vouch for the answer; ``refit`` then runs on
    those resamples only. The resamples are the same either way (one draw from ``rng``)."""
    samples = fitted + _block_bootstrap(resid, n_boot, rng)
    got = np.full(n_boot, np.nan) if batch is None else np.asarray(batch(samples), dtype=float)
    vals = [float(v) for v in got if np.isfinite(v)]
    for yb in samples[~np.isfinite(got)]:  # those the batch left, one by one
        with contextlib.suppress(RuntimeError, ValueError):
            vals.append(refit(yb))
    return float(np.std(vals)) if len(vals) >= n_boot // 2 else None


def _fit_zero(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, n_boot: int,
              fast: bool = True) -> tuple[float, float, float, str] | str:
    """Fit y = A (x - x0)^alpha, alpha free in [0.5, 3], or alpha = 1 where the data do not
    tell them apart (BIC). Returns (x0, bootstrap sigma, alpha, form) or a reason.

    ``fast``: the bootstrap refits go through :func:`lmpflow.post.lsq.refit_rows` (analytic
    Jacobian, all resamples at once), and ``curve_fit`` only where it cannot vouch for a
    row; otherwise every refit is a ``curve_fit`` with a numerical Jacobian (the reference)."""

    span = float(x.max() - x.min())
    a0, b0 = np.polyfit(x, y, 1)
    if a0 <= 0:
        return "p does not rise with phi in the window"
    x00 = float(-b0 / a0)
    lo = float(x.min()) - max(0.1, 20 * span)
    fits: dict[str, tuple[Any, Callable[..., Any]]] = {}
    try:
        pl, _ = curve_fit(linear, x, y, p0=(min(x00, float(x.min())), a0),
                          bounds=([lo, 0], [float(x.min()), np.inf]))
        fits["linear"] = (pl, linear)
        pp, _ = curve_fit(power, x, y, p0=(pl[0], pl[1], 1.0),
                          bounds=([lo, 0, 0.5], [float(x.min()), np.inf, 3.0]), maxfev=3000)
        fits["power"] = (pp, power)
    except (RuntimeError, ValueError):
        if not fits:
            return "the fit did not converge"
    bic = {k: _bic(y, fn(x, *par), len(par)) for k, (par, fn) in fits.items()}
    form = "power" if "power" in bic and bic["power"] < bic["linear"] - 2 else "linear"
    par, fn = fits[form]
    fitted = fn(x, *par)
    resid = y - fitted
    ss = float(np.sum((y - y.mean()) ** 2))
    if ss <= 0 or 1 - float(np.sum(resid**2)) / ss < 0.9:
        return "the fit explains less than 90% of the variance"
    bounds = ([lo, 0] + ([0.5] if form == "power" else []),
              [float(x.min()), np.inf] + ([3.0] if form == "power" else []))
    jac = lsq.power_jac if form == "power" else lsq.linear_jac
    batch = (None if not fast else
             lambda ys: lsq.refit_rows(fn, jac, x, ys, np.asarray(par), bounds)[:, 0])
    sigma = _bootstrap_sigma(lambda yb: curve_fit(fn, x, yb, p0=par, bounds=bounds, maxfev=2000,
                                                  jac=jac if fast else None)[0][0],
                             fitted, resid, rng, n_boot, batch)
    if sigma is None:
        return "the bootstrap fits did not converge"
    alpha = float(par[2]) if form == "power" else 1.0
    tol = 1e-6 * max(span, 1e-12)
    if par[0] > float(x.min()) - tol or par[0] < lo + tol or (
            form == "power" and not 0.5 + 1e-6 < alpha < 3.0 - 1e-6):
        return "the fit ended on a bound (root at the window's edge or alpha at a limit)"
    return float(par[0]), sigma, alpha, form


def exceeds(err: float, limit: float) -> str:
    """"uncertainty 0.3004 exceeds 0.3": digits enough to tell the error from its limit."""
    d = next(k for k in range(2, 7) if k == 6 or float(f"{err:.{k}g}") > limit)
    return f"uncertainty {err:.{d}g} exceeds {limit:g}"


def _combine(name: str, method: str, results: list[dict], max_err: float) -> Estimate:
    good = [r for r in results if "value" in r]
    details: dict[str, Any] = {"windows": results}
    if len(good) < 2:
        why = "; ".join(sorted({r["reason"] for r in results if "reason" in r})) or "no data"
        return _failed(name, method, f"fewer than 2 acceptable fit windows ({why})", details)
    vals = np.array([r["value"] for r in good])
    sig = float(np.median([r["sigma"] for r in good]))
    spread = float(vals.max() - vals.min())
    value, err = float(np.median(vals)), float(np.hypot(sig, spread / 2))
    details.update(stat_err=sig, window_spread=spread)
    if err > max_err:
        return Estimate(name, None, None, method, f"failed: {exceeds(err, max_err)} (value "
                        f"would be {value:.4f})", details)
    return Estimate(name, value, err, method, "", details)


def phi_j_from_pressure(phi: np.ndarray, p: np.ndarray, *, name: str = "phi_J_p0",
                        windows: tuple[tuple[float, float], ...] = P_WINDOWS,
                        min_points: int = 8, max_err: float = 0.01, n_boot: int = 40,
                        seed: int = 0, fast: bool = True) -> Estimate:
    """phi_J where p extrapolates to zero: p = A (phi - phi_J)^alpha fitted on each pressure
    window (alpha = 1, the Hookean scaling, unless the data prefer a free alpha by BIC).

    Works on a loading or an unloading branch alike (the root lies below the window's phi).
    ``fast=False`` refits every bootstrap resample with ``curve_fit`` (the reference
    computation; the default agrees with it to the solvers' tolerance, see :func:`_fit_zero`).
    """
    method = "p = A (phi - phi_J)^alpha -> 0, median over pressure windows"
    phi, p = np.asarray(phi, dtype=float), np.asarray(p, dtype=float)
    rng = np.random.default_rng(seed)
    results = []
    for lo, hi in windows:
        # only past the last sample below the window: stray pre-jamming pressure bursts
        # that enter it would otherwise pin the root to their phi
        below = np.isfinite(p) & (p < lo)
        floor = phi[below].max() if below.any() else -np.inf
        sel = np.isfinite(p) & (p >= lo) & (p <= hi) & (phi > floor)
        row: dict = {"p_lo": lo, "p_hi": hi, "n": int(sel.sum())}
        if sel.sum() < min_points:
            row["reason"] = f"fewer than {min_points} samples"
        else:
            order = _thin(np.argsort(phi[sel]))
            fit = _fit_zero(phi[sel][order], p[sel][order], rng, n_boot, fast)
            if isinstance(fit, str):
                row["reason"] = fit
            else:
                row.update(value=fit[0], sigma=fit[1], alpha=fit[2], form=fit[3])
        results.append(row)
    return _combine(name, method, results, max_err)


def coordination_at_jamming(p: np.ndarray, zstar: np.ndarray, *, name: str = "C_J_p0",
                            windows: tuple[tuple[float, float], ...] = C_WINDOWS,
                            min_points: int = 8, max_err: float = 0.3, n_boot: int = 40,
                            seed: int = 0, fast: bool = True) -> Estimate:
    """C_J = z* extrapolated to p -> 0: z* = C_J + B p^beta on each window, with beta = 1/2
    (z* - C_J ~ (phi - phi_J)^(1/2) ~ p^(1/2) near jamming for Hookean contacts) unless the
    data prefer a free beta inside (0.2, 1) (BIC, as :func:`phi_j_from_pressure`; a free fit
    whose beta or C_J ends on a bound is no evidence for it, and the square root stands).
    ``fast`` as in :func:`phi_j_from_pressure`.
    """
    method = "z* = C_J + B p^beta -> p = 0 (beta = 1/2 unless BIC prefers it free), median over " \
             "pressure windows"
    p, c = np.asarray(p, dtype=float), np.asarray(zstar, dtype=float)
    rng = np.random.default_rng(seed)

    def sqrt_fit(x, y):
        a = np.column_stack([np.ones_like(x), np.sqrt(x)])
        return np.linalg.lstsq(a, y, rcond=None)[0]

    bounds = ([0.0, 0.0, 0.2], [12.0, np.inf, 1.0])
    results = []
    for lo, hi in windows:
        sel = np.isfinite(p) & np.isfinite(c) & (p >= lo) & (p <= hi) & (c > 0)
        row: dict = {"p_lo": lo, "p_hi": hi, "n": int(sel.sum())}
        if sel.sum() < min_points:
            row["reason"] = f"fewer than {min_points} samples"
            results.append(row)
            continue
        order = _thin(np.argsort(p[sel]))
        x, y = p[sel][order], c[sel][order]
        if x.max() <= x.min() * (1 + 1e-9):
            row["reason"] = "p does not vary in the window"
            results.append(row)
            continue
        par_s = sqrt_fit(x, y)
        fit_s = par_s[0] + par_s[1] * np.sqrt(x)
        form, fitted = "sqrt", fit_s
        try:
            par_f, _ = curve_fit(free, x, y, p0=(max(y.min() - 0.1, 0.0), 10.0, 0.5),
                                 bounds=bounds, maxfev=3000)
            fit_f = free(x, *par_f)
            inside = all(bounds[0][k] + 1e-3 < par_f[k] < bounds[1][k] - 1e-3
                         for k in (0, 2))  # C_J and beta off their bounds
            if inside and _bic(y, fit_f, 3) < _bic(y, fit_s, 2) - 2:
                form, fitted = "free", fit_f
        except (RuntimeError, ValueError):
            pass
        batch: Callable[[np.ndarray], np.ndarray] | None = None
        if form == "sqrt":
            def refit(yb):
                return sqrt_fit(x, yb)[0]
            if fast:  # every resample's least squares at once (the same normal equations)
                def batch(ys, x=x):
                    a = np.column_stack([np.ones_like(x), np.sqrt(x)])
                    return np.linalg.lstsq(a, ys.T, rcond=None)[0][0]
        else:
            def refit(yb):
                return curve_fit(free, x, yb, p0=par_f, bounds=bounds, maxfev=2000,
                                 jac=lsq.free_jac if fast else None)[0][0]
            if fast:
                def batch(ys, x=x, par_f=par_f):
                    return lsq.refit_rows(free, lsq.free_jac, x, ys, par_f, bounds)[:, 0]
        sigma = _bootstrap_sigma(refit, fitted, y - fitted, rng, n_boot, batch)
        if sigma is None:
            row["reason"] = "the bootstrap fits did not converge"
        else:
            value = float(par_s[0] if form == "sqrt" else par_f[0])
            row.update(value=value, sigma=sigma, form=form,
                       beta=0.5 if form == "sqrt" else float(par_f[2]))
        results.append(row)
    return _combine(name, method, results, max_err)


C_WINDOWS_LOW: tuple[tuple[float, float], ...] = (
    (1e-6, 3e-5), (1e-6, 1e-4), (3e-6, 3e-4), (1e-5, 3e-4))
"""Pressure windows of C_J from a quasi-static unloading: next to p = 0, where the z* of a
slow unloading is the jammed state's. On the seed-1 and seed-2 packings of the rate ladder
unloaded at I_v <= 3e-5, they gave 5.87-5.97 (errors 0.02-0.07) for mu = 0 where the
windows from 1e-4 up (:data:`C_WINDOWS`) gave 5.96-6.01 with errors up to 0.17, and 5.14 +-
0.01 for mu = 0.1 where those gave 5.01 +- 0.26; the higher windows also carry the memory of
a faster unloading above them."""

DYNAMIC_EK_EP = 1e-2
"""Median E_k/E_p in the low windows above which an unloading is not quasi-static there (the
ladder's unloading at I_v <= 3e-4: 0.03-0.2 for mu = 0; at I_v <= 3e-5: 4e-3)."""


def coordination_quasistatic(p: np.ndarray, zstar: np.ndarray, ek_ep: np.ndarray, *,
                             name: str = "C_J_p0_unload_low",
                             windows: tuple[tuple[float, float], ...] = C_WINDOWS_LOW,
                             dynamic: float = DYNAMIC_EK_EP, **kw: Any) -> Estimate:
    """C_J of a quasi-static unloading: :func:`coordination_at_jamming` (z* = C_J + B p^beta
    -> p = 0) on the windows next to p = 0 (:data:`C_WINDOWS_LOW`), failed where the unloading
    is dynamic there (median E_k/E_p over p_lo <= p <= p_hi of all windows above
    ``dynamic``): its z* is then of a flowing packing, not the jammed state's."""
    p, r = np.asarray(p, dtype=float), np.asarray(ek_ep, dtype=float)
    lo, hi = min(w[0] for w in windows), max(w[1] for w in windows)
    method = (f"z* = C_J + B p^beta -> p = 0 on {lo:g} <= p <= {hi:g}, quasi-static (median "
              f"E_k/E_p <= {dynamic:g})")
    if not (p.shape == r.shape == np.shape(zstar)):
        return _failed(name, method, f"p, z* and E_k/E_p differ in length ({p.shape}, "
                       f"{np.shape(zstar)}, {r.shape})")
    near = r[(p >= lo) & (p <= hi) & np.isfinite(r)]
    if not len(near):
        return _failed(name, method, f"no E_k/E_p sample at {lo:g} <= p <= {hi:g}: "
                       "quasi-static unloading not shown")
    if float(np.median(near)) > dynamic:
        return _failed(name, method, f"dynamic unloading: median E_k/E_p = "
                       f"{float(np.median(near)):.2g} at {lo:g} <= p <= {hi:g} (> {dynamic:g})")
    est = coordination_at_jamming(p, zstar, name=name, windows=windows, **kw)
    return Estimate(name, est.value, est.err, method, est.flag, est.details)


def coordination_at_phi(phi: np.ndarray, zstar: np.ndarray, phi_j: Estimate,
                        name: str = "C_J_at_phi") -> Estimate:
    """z* interpolated at phi_J on loading; err from phi_J's own (z* at phi_J -/+ err)."""
    method = f"z* interpolated at {phi_j.name}"
    if phi_j.value is None:
        return _failed(name, method, f"{phi_j.name} failed")
    phi, c = np.asarray(phi, dtype=float), np.asarray(zstar, dtype=float)
    ok = np.isfinite(phi) & np.isfinite(c)
    if ok.sum() < 2:
        return _failed(name, method, "no finite z* samples")
    phi, c = phi[ok], c[ok]
    order = np.argsort(phi, kind="stable")
    phi, c = phi[order], c[order]
    at = [coordination_at(phi, c, phi_j.value + s * (phi_j.err or 0.0)) for s in (0, -1, 1)]
    k = int(np.clip(np.searchsorted(phi, phi_j.value), 1, len(phi) - 1))
    local = abs(c[k] - c[k - 1]) / 2  # z* is steepest at phi_J: at least half the step there
    err = float(max(abs(at[1] - at[0]), abs(at[2] - at[0]), local))
    flag = f"from {phi_j.name}: {phi_j.flag}" if phi_j.flag else ""
    return Estimate(name, at[0], err, method, flag)


def unloading_crossing(phi: np.ndarray, p: np.ndarray, p_floor: float = 1e-6) -> Estimate:
    """phi where p first falls below ``p_floor`` on unloading (the chapter's 'pressure
    becomes zero'), interpolated in phi; err = half the sample spacing."""
    method = f"first phi with p < {p_floor:g} on unloading"
    phi, p = np.asarray(phi, dtype=float), np.asarray(p, dtype=float)
    hit = np.flatnonzero(p < p_floor)
    if not len(hit):
        return _failed("phi_J_unload_cross", method, f"p never fell below {p_floor:g}")
    k = int(hit[0])
    if k == 0:
        return _failed("phi_J_unload_cross", method, "p was below the floor from the start")
    f = (p[k - 1] - p_floor) / (p[k - 1] - p[k]) if p[k - 1] > p[k] else 1.0
    value = float(phi[k - 1] + f * (phi[k] - phi[k - 1]))
    return Estimate("phi_J_unload_cross", value, float(abs(phi[k] - phi[k - 1]) / 2), method)


def implausible_c(c: Estimate, mu: float, max_err: float = 0.3) -> str:
    """A flag when C_J lies outside [4, 6] (the isostatic bounds for mu -> inf and mu = 0;
    6 itself for mu = 0) by more than three of its errors (plus 0.2 for finite size), or when
    its error exceeds ``max_err``."""
    if c.value is None:
        return ""
    e = 3 * (c.err or 0.0) + 0.2
    if c.value - e > 6.0:
        return f"C_J = {c.value:.2f} above the frictionless isostatic 6"
    if mu == 0 and c.value + e < 6.0:
        return f"C_J = {c.value:.2f} below the frictionless isostatic 6"
    if c.value + e < 4.0:
        return f"C_J = {c.value:.2f} below the frictional isostatic 4"
    if (c.err or 0.0) > max_err:
        return f"C_J = {c.value:.2f} ± {c.err:.2f}: uncertainty above {max_err:g}"
    return ""
