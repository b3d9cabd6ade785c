"""Jamming fraction and the pressure law of eq. (12.7).

.. math::  p = \\lambda \\frac{\\phi C}{\\phi_J} (-\\varepsilon_v)\\,[1 - \\gamma_p (-\\varepsilon_v)],
           \\qquad \\varepsilon_v = \\ln(\\phi_J/\\phi),

with C the coordination number (rattlers excluded, ``z_star``). Given :math:`\\phi_J`, the
scaled pressure :math:`y = p\\phi_J/(C\\phi)` is a quadratic in :math:`x = -\\varepsilon_v`
without constant term, :math:`y = \\lambda x - \\lambda\\gamma_p x^2`; :func:`fit_pressure_law`
fits it by least squares (``scipy.optimize.curve_fit``) and returns standard errors from
the covariance.

:func:`extrapolate_phi_j` gives :math:`\\phi_J` as the root of a quadratic
:math:`p = a(\\phi-\\phi_0) + b(\\phi-\\phi_0)^2` fitted to the loading branch for
``p_lo <= p <= p_hi`` (the pressure extrapolated to zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit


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
    """Least-squares lambda and gamma_p of eq. (12.7) over phi > phi_J, C > 0, p > 0."""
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
    (lam, g), cov = curve_fit(model, x, y, p0=(lam0, 0.0))
    err = np.sqrt(np.diag(cov))
    resid = y - model(x, lam, g)
    r2 = 1 - float(np.sum(resid**2) / np.sum((y - y.mean()) ** 2))
    return PressureLaw(float(lam), float(err[0]), float(g), float(err[1]), int(sel.sum()), r2)


def extrapolate_phi_j(phi: np.ndarray, p: np.ndarray, p_lo: float = 1e-3,
                      p_hi: float = 1e-2) -> tuple[float, float] | None:
    """(phi_0, standard error) where a quadratic fit of p(phi) on [p_lo, p_hi] reaches 0."""
    phi, p = np.asarray(phi, dtype=float), np.asarray(p, dtype=float)
    sel = (p >= p_lo) & (p <= p_hi) & np.isfinite(p)
    if sel.sum() < 4:
        return None
    x, y = phi[sel], p[sel]
    a0, b0 = np.polyfit(x, y, 1)

    def model(f: np.ndarray, phi0: float, a: float, b: float) -> np.ndarray:
        return a * (f - phi0) + b * (f - phi0) ** 2

    try:
        (phi0, _, _), cov = curve_fit(model, x, y, p0=(-b0 / a0, a0, 0.0))
    except (RuntimeError, ValueError):
        return None
    return float(phi0), float(np.sqrt(cov[0, 0]))


def coordination_at(phi: np.ndarray, c: np.ndarray, phi_j: float) -> float:
    """C at phi_J, linearly interpolated in phi along the (increasing) loading branch."""
    phi, c = np.asarray(phi, dtype=float), np.asarray(c, dtype=float)
    k = int(np.searchsorted(phi, phi_j))
    if k == 0 or k >= len(phi):
        return float(c[min(k, len(c) - 1)])
    f = (phi_j - phi[k - 1]) / (phi[k] - phi[k - 1]) if phi[k] > phi[k - 1] else 0.0
    return float(c[k - 1] + f * (c[k] - c[k - 1]))
