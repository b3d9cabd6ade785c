"""The batched bootstrap refits (lmpflow.post.lsq) against scipy's curve_fit, row by row, and
the estimators' fast path against their reference path (every refit a curve_fit)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import curve_fit

from lmpflow.post import jamming, lsq

CASES = [  # model, jacobian, x, true parameters, p0, bounds, noise
    (lsq.power, lsq.power_jac, np.linspace(0.645, 0.70, 60), (0.64, 0.5, 1.2),
     (0.639, 0.45, 1.1), ([0.55, 0, 0.5], [0.645, np.inf, 3.0]), 2e-4),
    (lsq.linear, lsq.linear_jac, np.linspace(0.645, 0.70, 60), (0.64, 0.45),
     (0.641, 0.4), ([0.55, 0], [0.645, np.inf]), 2e-4),
    (lsq.free, lsq.free_jac, np.geomspace(1e-4, 1e-2, 60), (4.2, 10.0, 0.5),
     (4.1, 9.0, 0.45), ([0, 0, 0.2], [12, np.inf, 1.0]), 0.02),
]


@pytest.mark.parametrize("fn, jac, x, true, p0, bounds, noise", CASES,
                         ids=["power", "linear", "free"])
def test_refit_rows_agrees_with_curve_fit_where_it_answers(fn, jac, x, true, p0, bounds, noise):
    rng = np.random.default_rng(3)
    ys = fn(x, *true) + noise * rng.standard_normal((40, len(x)))
    got = lsq.refit_rows(fn, jac, x, ys, np.asarray(p0), bounds)
    answered = np.all(np.isfinite(got), axis=1)
    assert answered.mean() > 0.9  # it answers nearly every row, or it saves nothing
    for row, par in zip(ys[answered], got[answered]):
        ref = curve_fit(fn, x, row, p0=p0, bounds=bounds, maxfev=5000, xtol=1e-14,
                        ftol=1e-14, gtol=1e-14)[0]
        assert par == pytest.approx(ref, rel=1e-6, abs=1e-9)


def test_refit_rows_leaves_a_minimum_on_a_bound_to_curve_fit():
    """Data whose least-squares x0 lies past the upper bound: no interior minimum, so every
    row is NaN (the caller's curve_fit then finds the bounded one)."""
    x = np.linspace(0.645, 0.70, 60)
    ys = np.tile(lsq.linear(x, 0.65, 0.45), (5, 1))  # x0 = 0.65 > the bound 0.645
    got = lsq.refit_rows(lsq.linear, lsq.linear_jac, x, ys, np.array([0.64, 0.45]),
                         ([0.55, 0], [0.645, np.inf]))
    assert np.isnan(got).all()


def test_estimators_fast_path_gives_the_reference_values_and_errors():
    rng = np.random.default_rng(1)
    phi = np.sort(rng.uniform(0.62, 0.70, 4000))
    p = 0.45 * np.clip(phi - 0.64, 0, None) ** 1.1 * (1 + 0.02 * rng.standard_normal(len(phi)))
    z = np.where(p > 0, 4.2 + 10 * np.sqrt(np.clip(p, 0, None))
                 + 0.05 * rng.standard_normal(len(phi)), 0)
    for f in (jamming.phi_j_from_pressure, lambda a, b, **k: jamming.coordination_at_jamming(
            b, z, **k)):
        fast, ref = f(phi, p, fast=True), f(phi, p, fast=False)
        assert fast.value == pytest.approx(ref.value, rel=1e-9)
        assert fast.err == pytest.approx(ref.err, rel=0.02)  # the solvers' tolerance
        assert fast.flag == ref.flag
