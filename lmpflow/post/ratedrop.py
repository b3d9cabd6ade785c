"""E_k/E_p after a rate drop: when the faster rate is forgotten, and the level at the new rate.

A packing compressed at a fast rate and then at a slower target rate carries the fast rate's
non-affine motion for a while: E_k/E_p relaxes from the fast rate's level onto the target
rate's. :func:`estimate` works on the series recorded from the drop on (pure: arrays in, a
:class:`RateDropEstimate` out). With :math:`r = E_k/E_p` and :math:`y = \\ln r`:

Reference level and noise
    :math:`b` = median of r over the last ``tail`` of the series (taken as settled; the flags
    say when it is not); :math:`\\sigma` = 1.4826 x the median absolute deviation of
    :math:`y - \\tilde y` over that tail, :math:`\\tilde y` the running median of y over
    ``window`` samples (the sample-to-sample noise, free of slow drift).
Relaxation time tau
    Least-squares slope of :math:`\\ln(r/b - 1)` against time over the transient: from the
    first sample with :math:`r/b - 1 \\le` ``late`` (the start where it is lower) until the
    excess first falls below :math:`\\max(1/2, 3\\sigma)` (the late, slowest part of the decay,
    which decides when the transient is over); :math:`\\tau = -1/\\text{slope}`. NaN where
    fewer than 3 samples qualify (no resolved transient: the drop was forgotten within a few
    samples, or the series starts settled) or the excess does not decay.
Forgetting point
    The first sample from which the running median :math:`\\tilde y` stays within
    :math:`\\delta = \\max(3\\sigma_m, \\ln(1 + \\text{tol}))` of :math:`\\ln b` to the end,
    :math:`\\sigma_m = 1.2533\\,\\sigma/\\sqrt{\\text{window}}` the running median's own noise:
    after it the running level is stationary within its noise (or within ``tol``, whichever is
    wider). ``forget_time`` and ``forget_strain`` are measured from the series' first sample.
Settled part and the estimate
    The samples from the forgetting point on (where there is none, ``never_settled``, the
    last ``tail`` of the series: the late level, a bound rather than a settled value); with
    ``p_at`` only those with
    :math:`|p - p_{at}| \\le` ``half_width`` (E_k/E_p *at* p_at). The estimate is the median of
    r over them with the 16 and 84 % quantiles (the spread of the samples, not an error of the
    median), and the same for :math:`E_{k,rot}/E_p`.
Flags
    ``short`` (fewer than ``min_settled`` settled samples), ``no_window`` (no settled sample
    in the p window), ``never_settled`` (no forgetting point before the last ``min_settled``
    samples, or the settled part still drifts: its least-squares change in y across it exceeds
    :math:`\\ln(1 + \\text{tol})` and 3 of its standard errors), ``event`` (an event of
    :func:`lmpflow.post.transitions.detect` ends after the start of the settled part),
    ``no_tau``, ``no_rot`` (E_k,rot not finite in the settled part: its quantiles are NaN).
    Forgetting time and strain count from the series' first sample, given or not finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from lmpflow.post import transitions as tr


@dataclass(frozen=True)
class RateDropEstimate:
    """Result of :func:`estimate` (see the module doc for each quantity)."""

    ek_ep: float
    """Median of E_k/E_p (translational) over the settled part."""
    ek_ep_q16: float
    ek_ep_q84: float
    ekrot_ep: float
    """Median of E_k,rot/E_p over the same samples."""
    ekrot_ep_q16: float
    ekrot_ep_q84: float
    tau: float
    """Relaxation time of the drop transient (time units); NaN if not resolved."""
    forget_index: int
    """Index of the forgetting point in the input (-1 if none)."""
    forget_time: float
    forget_strain: float
    level: float
    """b, the reference level (median of the tail)."""
    sigma: float
    """Noise of ln(E_k/E_p) per sample."""
    n_settled: int
    """Samples the median is taken over."""
    drift: float
    """Least-squares change of ln(E_k/E_p) across the settled samples."""
    flags: tuple[str, ...] = field(default_factory=tuple)

    @property
    def ok(self) -> bool:
        return not self.flags or self.flags == ("no_tau",)


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if not (lo < value <= hi) or math.isnan(value):
        raise ValueError(f"ratedrop.{name} = {value!r}: allowed range ({lo:g}, {hi:g}]")


def _running_median(y: np.ndarray, window: int) -> np.ndarray:
    return pd.Series(y).rolling(window, center=True, min_periods=1).median().to_numpy()


def relaxation_time(t: np.ndarray, r: np.ndarray, level: float, sigma: float,
                    late: float = 10.0) -> float:
    """tau of the transient of r onto ``level`` (module doc); NaN if not resolved."""
    x = r / level - 1.0
    below = np.flatnonzero(x < max(0.5, 3.0 * sigma))
    stop = int(below[0]) if len(below) else len(x)
    low = np.flatnonzero(x[:stop] <= late)
    start = int(low[0]) if len(low) else 0
    if stop - start < 3:
        return math.nan
    s = np.polyfit(t[start:stop] - t[start], np.log(x[start:stop]), 1)[0]
    return float(-1.0 / s) if s < 0 else math.nan


def estimate(time: np.ndarray, strain: np.ndarray, ek: np.ndarray, ek_rot: np.ndarray,
             ep: np.ndarray, p: np.ndarray, *, p_at: float | None = None,
             half_width: float | None = None, tail: float = 1 / 3, window: int = 25,
             tol: float = 0.2, min_settled: int = 20, late: float = 10.0,
             detector: tr.Detector | None = None) -> RateDropEstimate:
    """E_k/E_p of a series recorded after a rate drop, read where it has forgotten the
    faster rate (module doc).

    Parameters
    ----------
    time, strain, ek, ek_rot, ep, p
        The series from the drop on (same length, time increasing): time, volumetric strain,
        translational and rotational kinetic energy, elastic energy, pressure.
    p_at, half_width
        Read E_k/E_p at this pressure: only settled samples within ``half_width`` of it
        (both or neither).
    tail
        Fraction of the series at its end taken as the reference level, (0, 1].
    window
        Samples of the running median, >= 1 (made odd).
    tol
        Relative level tolerance of "stationary", > 0.
    min_settled
        Fewest settled samples for an unflagged estimate, >= 3.
    late
        The tau fit starts where the excess r/b - 1 has fallen to this, > 0.
    detector
        Event detection in the settled part (default :class:`~lmpflow.post.transitions.Detector`).

    Returns
    -------
    RateDropEstimate

    Raises
    ------
    ValueError
        Arrays of unequal length or fewer than 6 finite samples; a parameter out of range
        (the message names it, its value and the allowed range).
    """
    arrs = [np.asarray(a, dtype=float) for a in (time, strain, ek, ek_rot, ep, p)]
    if len({len(a) for a in arrs}) != 1:
        raise ValueError("ratedrop.estimate: time, strain, ek, ek_rot, ep and p must have "
                         f"one length; got {[len(a) for a in arrs]}")
    _check("tail", tail, 0.0, 1.0)
    _check("tol", tol, 0.0, math.inf)
    _check("late", late, 0.0, math.inf)
    if int(window) < 1:
        raise ValueError(f"ratedrop.window = {window!r}: allowed range >= 1")
    if int(min_settled) < 3:
        raise ValueError(f"ratedrop.min_settled = {min_settled!r}: allowed range >= 3")
    if (p_at is None) != (half_width is None):
        raise ValueError("ratedrop.p_at and ratedrop.half_width: give both or neither; got "
                         f"p_at = {p_at!r}, half_width = {half_width!r}")
    if half_width is not None:
        _check("half_width", half_width, 0.0, math.inf)
    t, e, k, kr, u, pp = arrs
    t_first, e_first = t[0], e[0]   # forgetting is counted from the series' first sample
    r_all = k / u
    ok = np.isfinite(r_all) & (r_all > 0) & np.isfinite(t)
    idx = np.flatnonzero(ok)
    if len(idx) < 6:
        raise ValueError(f"ratedrop.estimate: {len(idx)} finite samples of E_k/E_p > 0; "
                         "allowed: at least 6")
    t, e, k, kr, u, pp, r = t[idx], e[idx], k[idx], kr[idx], u[idx], pp[idx], r_all[idx]
    if np.any(np.diff(t) <= 0):
        raise ValueError("ratedrop.estimate: time must increase strictly")
    n = len(r)
    w = min(int(window), n) | 1
    y = np.log(r)
    ny = max(3, int(round(n * tail)))
    level = float(np.median(r[-ny:]))
    # events of the detector (not the drop transient itself, which it reports as initial):
    # their samples, and as long again after each for its decay, are left out of the
    # running level, so that an event flags the settled part instead of moving its start
    ev = tr.counted(tr.detect(r, t, pp, detector or tr.Detector()).events)
    masked = np.zeros(n, dtype=bool)
    for a, z in zip(ev["onset"].astype(int), ev["end"].astype(int)):
        masked[a:min(n, z + (z - a))] = True
    ym = _running_median(np.where(masked, np.nan, y), w)
    ym = pd.Series(ym).interpolate(limit_direction="both").to_numpy()
    res = (y - ym)[-ny:][~masked[-ny:]]
    sigma = (float(1.4826 * np.median(np.abs(res - np.median(res)))) if len(res)
             else math.nan)   # a tail masked whole by events has no noise of its own
    sigma_m = 1.2533 * sigma / math.sqrt(w) if math.isfinite(sigma) else 0.0
    delta = max(3.0 * sigma_m, math.log1p(tol))
    outside = np.flatnonzero((np.abs(ym - math.log(level)) > delta) & ~masked)
    kf = int(outside[-1]) + 1 if len(outside) else 0
    flags: list[str] = []
    tau = relaxation_time(t, r, level, sigma, late)
    if not math.isfinite(tau):
        flags.append("no_tau")
    def window_of(idx: np.ndarray) -> np.ndarray:
        if p_at is None or half_width is None:
            return idx
        return idx[np.abs(pp[idx] - p_at) <= half_width]

    def trend(idx: np.ndarray) -> tuple[float, float]:
        """Least-squares change of y across idx, and its standard error."""
        if len(idx) < 3 or t[idx[-1]] <= t[idx[0]]:
            return math.nan, math.inf
        ts = t[idx]
        a = np.vstack([ts - ts.mean(), np.ones_like(ts)]).T
        coef, *_ = np.linalg.lstsq(a, y[idx], rcond=None)
        span = float(ts[-1] - ts[0])
        resid = y[idx] - a @ coef
        se = math.sqrt(float(resid @ resid) / max(1, len(idx) - 2)
                       / float(((ts - ts.mean()) ** 2).sum())) * span
        return float(coef[0] * span), se

    settled = kf <= n - min_settled
    sel = window_of(np.arange(kf, n)) if settled else np.arange(0)
    drift, se = trend(sel)
    if settled and abs(drift) > math.log1p(tol) and abs(drift) > 3 * se:
        settled = False          # the "settled" part still drifts
    if not settled:
        flags.append("never_settled")
        kf = n
        sel = window_of(np.arange(n - ny, n))   # the late level: a bound, not settled
        drift, _ = trend(sel)
    if not len(sel):
        flags.append("no_window")
    elif len(sel) < min_settled:
        flags.append("short")
    if len(ev) and (ev["end"].astype(int) > min(kf, n - ny)).any():
        flags.append("event")

    def q(a: np.ndarray, f: float) -> float:
        return float(np.quantile(a, f)) if len(a) else math.nan

    rr, rk = r[sel], (kr / u)[sel]
    if len(rk) and not np.isfinite(rk).all():
        flags.append("no_rot")   # E_k,rot missing: its quantiles are NaN, not a value
    t0 = t_first if math.isfinite(t_first) else t[0]
    e0 = e_first if math.isfinite(e_first) else e[0]
    return RateDropEstimate(
        ek_ep=q(rr, 0.5), ek_ep_q16=q(rr, 0.16), ek_ep_q84=q(rr, 0.84),
        ekrot_ep=q(rk, 0.5), ekrot_ep_q16=q(rk, 0.16), ekrot_ep_q84=q(rk, 0.84),
        tau=tau, forget_index=int(idx[kf]) if kf < n else -1,
        forget_time=float(t[kf] - t0) if kf < n else math.nan,
        forget_strain=float(e[kf] - e0) if kf < n else math.nan,
        level=level, sigma=sigma, n_settled=int(len(sel)), drift=drift, flags=tuple(flags))
