r"""Least squares of one model on many data sets at once: the bootstrap refits of
:mod:`lmpflow.post.jamming` (40 resamples of one fit) in a few array operations instead of
40 ``scipy.optimize.curve_fit`` calls.

Levenberg-Marquardt on every row together, with the model's analytic Jacobian,

.. math::  (J^T J + \lambda\,\mathrm{diag}(J^T J))\,\delta = J^T r,

and a row's answer is returned only where an undamped Gauss-Newton step certifies it as an
interior stationary point; elsewhere NaN, and the caller refits that row with ``curve_fit``.
The models (``power``, ``linear``, ``free``) and their Jacobians are those of the estimators.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def refit_rows(fn: Callable[..., np.ndarray], jac: Callable[..., np.ndarray], x: np.ndarray,
                 ys: np.ndarray, p0: np.ndarray, bounds: tuple[list[float], list[float]], *,
                 max_iter: int = 300, rtol: float = 1e-10) -> np.ndarray:
    """Least-squares parameters of ``fn(x, *par)`` for each row of ``ys`` at once, started
    from ``p0`` (the point fit the rows are resampled around): Levenberg-Marquardt with the
    analytic Jacobian ``jac(x, *par)`` (shape ``(..., n, k)``), every row in one array.

    Returns the parameters, shape ``(rows, k)``, and NaN in the rows it cannot vouch for: a
    row counts only when its last Gauss-Newton step is below ``rtol`` of each parameter
    (a stationary point) and that step stays strictly inside ``bounds`` (an interior
    minimum, which is then the one ``scipy.optimize.curve_fit`` finds from ``p0``). The
    caller refits those rows with ``curve_fit``; on interior minima the two agree to the
    solvers' tolerances (tests/test_lsq.py compares them).
    """
    ys = np.atleast_2d(np.asarray(ys, dtype=float))
    lo, hi = (np.asarray(b, dtype=float) for b in bounds)
    m, k = len(ys), len(p0)
    par = np.tile(np.asarray(p0, dtype=float), (m, 1))

    def resid(par: np.ndarray, rows: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return ys[rows] - fn(x, *(par[:, j:j + 1] for j in range(k)))

    def gauss_newton(par: np.ndarray, r: np.ndarray, damp: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(all="ignore"):
            jm = jac(x, *(par[:, j:j + 1] for j in range(k)))
            a = np.einsum("mnk,mnl->mkl", jm, jm)
            g = np.einsum("mnk,mn->mk", jm, r)
            d = np.einsum("mkk->mk", a)
            a = a + (damp[:, None] * np.maximum(d, 1e-300))[:, :, None] * np.eye(k)
            ok = np.all(np.isfinite(a), axis=(1, 2)) & np.all(np.isfinite(g), axis=1)
            step = np.full((len(par), k), np.nan)
            if ok.any():
                try:
                    step[ok] = np.linalg.solve(a[ok], g[ok][:, :, None])[:, :, 0]
                except np.linalg.LinAlgError:
                    pass
        return step, ok

    r = resid(par, np.arange(m))
    cost = np.sum(r**2, axis=1)
    damp = np.full(m, 1e-3)
    done = np.zeros(m, dtype=bool)
    scale = np.maximum(np.abs(par), 1e-12)
    for _ in range(max_iter):
        live = ~done & np.isfinite(cost)
        if not live.any():
            break
        idx = np.flatnonzero(live)
        step, _ = gauss_newton(par[idx], r[idx], damp[idx])
        trial = par[idx] + step
        inside = np.all(np.isfinite(trial) & (trial > lo) & (trial < hi), axis=1)
        r_t = resid(trial, idx)
        c_t = np.sum(r_t**2, axis=1)
        better = inside & np.isfinite(c_t) & (c_t <= cost[idx])
        acc = idx[better]
        par[acc], r[acc], cost[acc] = trial[better], r_t[better], c_t[better]
        damp[idx] = np.where(better, np.maximum(damp[idx] / 10, 1e-12), damp[idx] * 10)
        small = np.all(np.abs(step) <= rtol * scale[idx], axis=1) & better
        done[idx[small]] = True
        done[idx[damp[idx] > 1e12]] = True  # stuck (a bound or no descent): left to curve_fit
    # the certificate: an undamped Gauss-Newton step that is negligible and stays inside
    step, ok = gauss_newton(par, r, np.zeros(m))
    trial = par + step
    good = (ok & np.all(np.isfinite(step), axis=1)
            & np.all(np.abs(step) <= 100 * rtol * scale, axis=1)
            & np.all((trial > lo) & (trial < hi) & (par > lo) & (par < hi), axis=1))
    return np.where(good[:, None], par, np.nan)


def power(f: np.ndarray, x0: float, a: float, al: float) -> np.ndarray:
    r""":math:`A\,\max(f - x_0, 0)^\alpha` (p against phi above phi_J)."""
    return a * np.clip(f - x0, 0, None) ** al


def power_jac(f: np.ndarray, x0: float, a: float, al: float) -> np.ndarray:
    """d power / d (x0, A, alpha), stacked on the last axis."""
    d = np.clip(f - x0, 0, None)
    u = d**al
    return np.stack(np.broadcast_arrays(-a * al * d ** (al - 1), u, a * u * np.log(d)), axis=-1)


def linear(f: np.ndarray, x0: float, a: float) -> np.ndarray:
    r""":math:`A\,(f - x_0)`."""
    return a * (f - x0)


def linear_jac(f: np.ndarray, x0: float, a: float) -> np.ndarray:
    """d linear / d (x0, A)."""
    return np.stack(np.broadcast_arrays(-a + 0 * f, f - x0), axis=-1)


def free(x: np.ndarray, cj: float, b: float, beta: float) -> np.ndarray:
    r""":math:`C_J + B\,x^\beta` (z* against p)."""
    return cj + b * x**beta


def free_jac(x: np.ndarray, cj: float, b: float, beta: float) -> np.ndarray:
    """d free / d (C_J, B, beta)."""
    u = x**beta
    return np.stack(np.broadcast_arrays(1 + 0 * u, u, b * u * np.log(x)), axis=-1)
