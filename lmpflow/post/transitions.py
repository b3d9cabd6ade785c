"""Transitions: jumps of E_k/E_p above its smooth baseline, their decay and undershoots.

Work in :math:`y = \\log_{10}(E_k/E_p)` sampled at times :math:`t_k` and pressures :math:`p_k`.

Baseline
    :math:`b_k`: a running median of :math:`y` over ``window`` samples, recomputed with the
    samples of events and undershoots masked out (``iterations`` passes), then interpolated
    across the masked stretches. The residual :math:`\\rho_k = y_k - b_k` is
    :math:`\\log_{10}` of the ratio to the baseline; its noise :math:`\\sigma` is
    1.4826 x the median absolute deviation of the unmasked residuals.
Event
    A maximal run of samples with :math:`\\rho > \\rho_{end}` whose peak exceeds
    :math:`\\rho_{on} = \\max(\\log_{10} f, k_\\sigma \\sigma)` (``factor`` f = 10,
    ``noise_sigmas`` k = 6 by default). ``rho_end = max(log10 end_factor, 2 sigma)``.
    Onset: the run's first sample; peak: its maximum; end: the first sample after it;
    ``step_settled``: the first sample after the peak back below the onset level (the end of
    the rearrangement, used to pick the snapshot "after" the event).
    A run that starts with the series (a transient left by the previous stage) is reported
    with ``initial = True`` and not counted as an event.
Decay
    Least-squares slope of the log excess over the baseline, :math:`\\ln(E_k/E_p/b - 1)`,
    against t (and against p) from the peak to the end:
    :math:`E_k/E_p = b\\,[1 + A e^{-\\lambda_t (t-t_{peak})}]`;
    ``decay_rate_t`` = :math:`\\lambda_t`, ``decay_rate_p`` = :math:`\\lambda_p`.
Undershoot
    After the end, from the first sample where the residual (smoothed over ``smooth``
    samples) is below 0 until it is back at 0 or the next event starts: minimum smoothed
    ratio :math:`r_{min} = 10^{\\min\\rho}`, present when
    :math:`\\min\\rho < -\\max(\\log_{10} u, 3\\sigma)` (``undershoot_factor`` u = 1.5);
    ``undershoot_depth`` = :math:`1 - r_{min}`; ``undershoot_duration`` = time below the
    baseline; ``return_time`` = time from the peak to the return. "Back at 0" is the first
    sample from which the smoothed residual stays :math:`\\ge 0` for ``return_hold``
    samples (default 1, the rule every committed result used: a single sample at 0 ends the
    undershoot, so a noise crossing just after the decay can cut a dip in two and leave the
    deep part uncounted; ``benchmarks/multirate/undershoot_miss.md``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

EVENT_COLUMNS = ("onset", "peak", "end", "return_index", "initial", "t_onset", "p_onset",
                 "t_peak", "p_peak", "peak_ratio", "decay_rate_t", "decay_rate_p",
                 "undershoot", "undershoot_ratio", "undershoot_depth", "undershoot_duration",
                 "return_time", "step_onset", "step_settled", "step_end")


@dataclass(frozen=True)
class Detector:
    """Parameters of baseline and event detection (defaults documented in the module)."""

    factor: float = 10.0
    noise_sigmas: float = 6.0
    end_factor: float = 2.0
    undershoot_factor: float = 1.5
    window: int = 101
    iterations: int = 3
    smooth: int = 5
    return_hold: int = 1

    def __post_init__(self) -> None:
        for key, lo in (("factor", 1.0), ("end_factor", 1.0), ("undershoot_factor", 1.0)):
            if not getattr(self, key) > lo:
                raise ValueError(f"transitions.{key} = {getattr(self, key)!r}: must be > {lo:g}")
        if self.end_factor > self.factor:
            raise ValueError(f"transitions.end_factor = {self.end_factor!r}: must be <= "
                             f"factor = {self.factor!r}")
        for key in ("window", "iterations", "smooth", "return_hold"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"transitions.{key} = {getattr(self, key)!r}: must be >= 1")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Transitions:
    """Result of :func:`detect`: the baseline (same length as the input) and the events."""

    baseline: np.ndarray
    """Baseline of E_k/E_p (not log)."""
    sigma: float
    """Noise of log10(E_k/E_p) around the baseline."""
    threshold: float
    """Onset ratio to the baseline actually used: max(factor, 10^(k sigma))."""
    events: pd.DataFrame
    """One row per run above the baseline (``initial`` rows are not events)."""

    @property
    def n_events(self) -> int:
        return len(counted(self.events))


def _running_median(y: np.ndarray, mask: np.ndarray, window: int) -> np.ndarray:
    s = pd.Series(np.where(mask, y, np.nan))
    med = s.rolling(window, center=True, min_periods=max(3, window // 5)).median()
    if med.isna().all():  # too few unmasked samples for any window: one flat level
        kept = y[mask] if mask.any() else y
        return np.full(len(y), float(np.nanmedian(kept)))
    return med.interpolate(limit_direction="both").to_numpy()


def _levels(res: np.ndarray, mask: np.ndarray, d: Detector) -> tuple[float, float, float]:
    """(sigma, end level, undershoot level) in log10 from the unmasked residuals."""
    sigma = float(1.4826 * np.median(np.abs(res[mask]))) if mask.any() else 0.0
    return (sigma, max(np.log10(d.end_factor), 2 * sigma),
            max(np.log10(d.undershoot_factor), 3 * sigma))


def _smooth(res: np.ndarray, d: Detector) -> np.ndarray:
    return pd.Series(res).rolling(d.smooth, center=True, min_periods=1).mean().to_numpy()


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of maximal runs of True."""
    d = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _return_index(smooth: np.ndarray, start: int, stop: int, hold: int) -> int:
    """First index in [start, stop) from which ``smooth`` stays >= 0 for ``hold`` samples
    (or up to ``stop``); ``stop`` where there is none."""
    up = smooth[start:stop] >= 0
    for a, z in _runs(up):
        if z - a >= hold or start + z == stop:
            return start + int(a)
    return stop


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    if len(x) < 2 or np.ptp(x) == 0:
        return np.nan
    return float(np.polyfit(x, y, 1)[0])


def detect(ek_ep: np.ndarray, time: np.ndarray, p: np.ndarray,
           detector: Detector = Detector(), step: np.ndarray | None = None) -> Transitions:
    """Baseline and events of one E_k/E_p series (see module doc for the definitions)."""
    r = np.asarray(ek_ep, dtype=float)
    t, p = np.asarray(time, dtype=float), np.asarray(p, dtype=float)
    step = np.arange(len(r)) if step is None else np.asarray(step)
    ok = np.isfinite(r) & (r > 0)
    y = np.log10(np.where(ok, r, np.nan))
    y = pd.Series(y).interpolate(limit_direction="both").to_numpy() if ok.any() else y
    n = len(y)
    empty = pd.DataFrame(columns=list(EVENT_COLUMNS))
    if n < 3 or not ok.any():
        return Transitions(np.full(n, np.nan), np.nan, detector.factor, empty)
    window = min(detector.window, n) | 1
    mask = ok.copy()
    sigma = 0.0
    for _ in range(detector.iterations):
        res = y - _running_median(y, mask, window)
        _, hi, under = _levels(res, mask, detector)
        new = ok & (res < hi) & (res > -under)
        for a, z in _runs(res >= hi):  # mask the decay tail of each event too
            new[a:min(n, z + (z - a))] = False
        sm = _smooth(res, detector)
        for a, z in _runs(sm < 0):  # and whole undershoots, edges included
            if sm[a:z].min() < -under:
                new[a:z] = False
        if new.sum() < 3 or np.array_equal(new, mask):
            break
        mask = new
    b = _running_median(y, mask, window)
    res = y - b
    sigma, end, under = _levels(res, mask, detector)
    on = max(np.log10(detector.factor), detector.noise_sigmas * sigma)
    smooth = _smooth(res, detector)
    runs = [(a, z) for a, z in _runs(res > end) if res[a:z].max() >= on]
    rows = []
    for k, (a, z) in enumerate(runs):
        ip = a + int(np.argmax(res[a:z]))
        seg = slice(ip, z)
        ln = np.log(np.clip(10 ** res[seg] - 1, 1e-300, None))  # excess over the baseline
        nxt = runs[k + 1][0] if k + 1 < len(runs) else n
        dips = np.flatnonzero(smooth[z:nxt] < 0)
        if len(dips):  # below the baseline after the decay: look for the return
            first_below = z + int(dips[0])
            ret = _return_index(smooth, first_below, nxt, detector.return_hold)
            m = float(smooth[first_below:ret].min())
        else:
            first_below = ret = z
            m = 0.0
        has_under = bool(m < -under)
        t_ret = t[ret] if ret < n else np.nan
        fall = np.flatnonzero(res[ip:z] < on)
        settled = ip + int(fall[0]) if len(fall) else z
        rows.append({
            "onset": a, "peak": ip, "end": z, "return_index": ret, "initial": a == 0,
            "t_onset": t[a], "p_onset": p[a], "t_peak": t[ip], "p_peak": p[ip],
            "peak_ratio": float(10 ** res[ip]),
            "decay_rate_t": -_slope(t[seg], ln), "decay_rate_p": -_slope(p[seg], ln),
            "undershoot": has_under,
            "undershoot_ratio": float(10**m) if has_under else np.nan,
            "undershoot_depth": float(1 - 10**m) if has_under else np.nan,
            "undershoot_duration": float(t_ret - t[first_below]) if has_under else np.nan,
            "return_time": float(t_ret - t[ip]),
            "step_onset": int(step[max(a - 1, 0)]), "step_settled": int(step[min(settled, n - 1)]),
            "step_end": int(step[min(ret, n - 1)]),
        })
    events = pd.DataFrame(rows, columns=list(EVENT_COLUMNS)) if rows else empty
    return Transitions(10**b, sigma, float(10**on), events)


def counted(events: pd.DataFrame) -> pd.DataFrame:
    """The events that count: all but a transient at the start (``initial``)."""
    return events[~events["initial"].astype(bool)] if len(events) else events


def largest(events: pd.DataFrame) -> pd.Series | None:
    """The counted event with the highest peak/baseline, or None."""
    ev = counted(events)
    return ev.loc[ev["peak_ratio"].idxmax()] if len(ev) else None


def counts_per_window(events: pd.DataFrame, edges: np.ndarray) -> np.ndarray:
    """Number of counted events with onset pressure in each [edges[i], edges[i+1])."""
    return np.histogram(counted(events)["p_onset"].to_numpy(dtype=float), bins=edges)[0]


def decay_trend(x: np.ndarray, rate: np.ndarray, n_boot: int = 2000, seed: int = 0
                ) -> dict[str, float]:
    """Power-law trend of event decay rates with a parameter: ln lambda = a + b ln x by least
    squares over events, with b's standard error from a bootstrap over events (events, not
    runs, are the sampling unit: several events of one run are independent rearrangements).

    ``b`` > 0: a larger x gives a faster decay. Returns b, b_err, the number of events, and
    the two-sided bootstrap p-value of b having the other sign (0 when no resample does).
    """
    x, lam = np.asarray(x, dtype=float), np.asarray(rate, dtype=float)
    ok = np.isfinite(x) & np.isfinite(lam) & (x > 0) & (lam > 0)
    lx, ly = np.log(x[ok]), np.log(lam[ok])
    n = int(ok.sum())
    if n < 3 or np.ptp(lx) == 0:
        return {"b": np.nan, "b_err": np.nan, "n_events": n, "p_other_sign": np.nan}
    b = float(np.polyfit(lx, ly, 1)[0])
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(n_boot):
        i = rng.integers(0, n, n)
        if np.ptp(lx[i]) > 0:
            boots.append(np.polyfit(lx[i], ly[i], 1)[0])
    slopes = np.array(boots)
    other = float(np.mean(np.sign(slopes) != np.sign(b))) if len(slopes) else np.nan
    return {"b": b, "b_err": float(np.std(slopes)), "n_events": n, "p_other_sign": other}
