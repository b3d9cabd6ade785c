"""The transition detector on synthetic signals with known events: recall and precision.

:func:`synthetic` draws a baseline ~ p^2 with lognormal noise and events of known onset;
:func:`match` counts the detected onsets within ``tol`` samples of a true one (precision) and
the true onsets with a detection within ``tol`` (recall). ``tests/test_analysis.py`` holds
:func:`lmpflow.post.transitions.detect` to them, and ``analysis/bench_analysis.py`` reports them
for BENCHMARKS.md (:func:`recall_precision`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pandas as pd

from lmpflow.post.transitions import detect


def synthetic(seed: int, n: int = 4000, sigma: float = 0.08, n_events: int = 8,
              undershoot: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, pd.DataFrame]:
    """A baseline ~ p^2 with lognormal noise (sigma in log10) and known events.

    Event k: ratio 1 + A exp(-lam (t - t0)) for t >= t0, A = 10^U(1.5, 5); with an undershoot
    factor 1 - D s exp(1 - s), s = (t - t0 - t_u)/tau_u for t > t0 + t_u (depth D).

    Returns
    -------
    (t, p, signal, baseline, truth): ``truth`` has one row per event (onset index, amp, lam,
    depth).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 2.0
    p = np.linspace(0.022, 0.026, n)
    base = 1e-9 * (p / 0.022) ** 2
    onsets = np.sort(rng.choice(np.arange(200, n - 400, 350), size=n_events, replace=False))
    onsets = onsets + rng.integers(0, 50, size=n_events)
    factor = np.ones(n)
    truth = []
    for k0 in onsets:
        amp, lam = 10 ** rng.uniform(1.5, 5), rng.uniform(0.03, 0.1)
        tau = t - t[k0]
        on = tau >= 0
        factor[on] *= 1 + amp * np.exp(-lam * tau[on])
        depth = rng.uniform(0.5, 0.8) if undershoot and rng.random() < 0.5 else 0.0
        if depth:
            t_u = math.log(amp * 5) / lam  # the peak has decayed to 20% above baseline
            s = (tau - t_u) / 40.0
            dip = s > 0
            factor[dip] *= 1 - depth * s[dip] * np.exp(1 - s[dip])
        truth.append({"onset": k0, "amp": amp, "lam": lam, "depth": depth})
    noise = 10 ** (sigma * rng.standard_normal(n))
    return t, p, base * factor * noise, base, pd.DataFrame(truth)


def match(events: pd.DataFrame, truth: pd.DataFrame, tol: int = 3) -> tuple[float, float]:
    """(recall, precision) of the detected ``events`` (initial ones aside) against ``truth``:
    an onset within ``tol`` samples of one of the other set counts as found."""
    ev = events[~events["initial"].astype(bool)]
    hits = [int(np.abs(truth["onset"].to_numpy() - o).min() <= tol) for o in ev["onset"]]
    found = [int(np.abs(ev["onset"].to_numpy() - o).min() <= tol) if len(ev) else 0
             for o in truth["onset"]]
    return sum(found) / len(truth), (sum(hits) / len(hits) if hits else 1.0)


def recall_precision(sigmas: Iterable[float] = (0.02, 0.08, 0.15, 0.25), seeds: int = 30
                     ) -> list[tuple[float, float, float]]:
    """(sigma, recall, precision) of the default detector, pooled over ``seeds`` signals of
    8 events at each noise level ``sigma``."""
    out = []
    for sigma in sigmas:
        found = hit = n_true = n_det = 0.0
        for seed in range(seeds):
            t, p, r, _, truth = synthetic(seed, sigma=sigma)
            tr = detect(r, t, p)
            rec, prec = match(tr.events, truth)
            found += rec * len(truth)
            hit += prec * tr.n_events
            n_true += len(truth)
            n_det += tr.n_events
        out.append((sigma, found / n_true, hit / max(n_det, 1)))
    return out
