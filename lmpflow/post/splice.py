"""The event-located multi-rate window, pure part: plan the slow segments, splice, check.

A window (a compression from :math:`p_0` to :math:`p_1`) is first run at a fast rate
:math:`f\\dot\\varepsilon` with checkpoints close together; its events are found with
:func:`lmpflow.post.transitions.detect`. Each event is then run again at the target rate
:math:`\\dot\\varepsilon` from a checkpoint before it; a few baseline segments between events
measure the smooth loading. Everything here works in the volumetric strain
:math:`\\varepsilon_v = \\ln(V_0/V)` of the series (``strain_v``), the coordinate that is the same
at every rate (time is not: :math:`\\Delta t = \\Delta\\varepsilon_v/\\dot\\varepsilon`).

Forgetting
    After a restart from a fast checkpoint, E_k/E_p falls from the fast baseline
    (:math:`\\propto f^2\\dot\\varepsilon^2`) to the target one. The transient is fitted as
    :math:`E_k/E_p = b\\,[1 + A e^{-(t - t_0)/\\tau}]` (:func:`rate_drop_tau`), :math:`b` the
    level the segment settles to. A segment's samples count as at the target rate once
    :math:`\\varepsilon_v - \\varepsilon_{start} \\ge \\varepsilon_f`, with

    .. math:: \\varepsilon_f = \\max(n_\\tau\\,\\tau\\,\\dot\\varepsilon,\\ \\varepsilon_{f,min})

    (:func:`forget_strain`). A segment that starts at the window's own start (checkpoint 0: the
    state the full slow window starts from) has no forgetting span: its samples are what the
    full slow window computes.
Plan (:func:`plan`)
    Event :math:`e` with onset :math:`\\varepsilon_a` (the earliest the target rate may see it:
    ``lead_p`` before the fast pass's onset in p) and end :math:`\\varepsilon_z` (after its
    return from any undershoot) is run from the latest checkpoint with
    :math:`\\varepsilon_c \\le \\varepsilon_a - \\varepsilon_f` (checkpoint 0 when there is none)
    until :math:`\\varepsilon_z + \\max(\\varepsilon_{after},
    n_{after}\\,\\tau\\,\\dot\\varepsilon)`
    (at most the window's end). Segments whose strain ranges overlap are merged into one run from
    the earlier checkpoint. Baseline segments of :math:`\\varepsilon_f + \\varepsilon_b` are put
    in the largest gaps free of event segments and of the fast events' own spans (to their
    end at the fast rate: a checkpoint there still carries the decay), from the latest
    checkpoint that lets them end in the gap at its middle or before.
Splice (:func:`splice`)
    Every stretch of strain is taken from the segment that is at the target rate there (past its
    forgetting span) and started earliest; else from a segment within its forgetting span
    (``transient``); else from the fast pass (``fast``). Each sample keeps its columns and gains
    ``provenance``, ``segment``, ``rate`` (the rate it was simulated at) and ``t_target``: the
    time it would have in the full window at the target rate,
    :math:`t_0 + (\\varepsilon_v - \\varepsilon_0)/\\dot\\varepsilon` (time differences within a
    segment are its own).
Check (:func:`check`)
    Each fast event must be found again, among the counted events of its segment's target part,
    with :math:`|p_{onset} - p_{onset}^{fast}| \\le` ``match_p``; its segment's transient must
    have settled (smoothed E_k/E_p within ``end_factor`` of its level, the detector's end level)
    before the forgetting span ended and the span before the event's onset; the event found
    again must end (return from any undershoot) before its segment does. Each failure is a
    flag (``not_found``, ``unsettled``, ``truncated``, ``tau``) naming the event and the
    reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from lmpflow.post import transitions as tr

PROVENANCES = ("target", "transient", "fast")
"""``target``: simulated at the target rate past the forgetting span; ``transient``: at the
target rate within it; ``fast``: from the fast pass only."""


@dataclass(frozen=True)
class Point:
    """A checkpoint of the fast pass: its name, strain_v, pressure and time."""

    name: str
    strain: float
    p: float
    time: float = math.nan


@dataclass(frozen=True)
class Event:
    """An event of the fast pass, in strain: onset, peak, end (after any undershoot)."""

    index: int
    strain_onset: float
    strain_end: float
    p_onset: float
    p_peak: float = math.nan
    peak_ratio: float = math.nan
    strain_end_fast: float = math.nan
    """Its end at the fast rate (NaN: ``strain_end``): a checkpoint before it still carries
    the event's decay, so no baseline segment starts there."""
    strain_lead: float = math.nan
    """The earliest onset expected at the target rate (NaN: ``strain_onset``): the fast pass
    may see an event late (measured: +2.3e-4 in p at 100x)."""

    @property
    def earliest(self) -> float:
        return self.strain_onset if math.isnan(self.strain_lead) else min(
            self.strain_onset, self.strain_lead)


@dataclass(frozen=True)
class Segment:
    """A run at the target rate from checkpoint ``start`` (strain ``strain_start``) to
    ``strain_stop``; ``fresh``: it starts at the window's start (no forgetting span)."""

    kind: str  # "event" | "baseline"
    start: str
    strain_start: float
    strain_stop: float
    events: tuple[int, ...] = ()
    fresh: bool = False

    def name(self, rate: float) -> str:
        """A file-safe name from the checkpoint, the rate and the end: a rerun of the same plan
        finds the same folders (resumed or skipped)."""
        return f"{self.start}_r{rate:.3g}_to{self.strain_stop:.7f}".replace("+", "")

    @property
    def strain(self) -> float:
        return self.strain_stop - self.strain_start

    def to_dict(self) -> dict:
        return {**asdict(self), "events": list(self.events)}


@dataclass(frozen=True)
class Flag:
    """A failed check: what (``not_found``, ``unsettled``, ``truncated``, ``tau``), where,
    and why."""

    kind: str
    event: int | None
    segment: str | None
    message: str


def forget_strain(tau: float, rate: float, n_tau: float, min_strain: float) -> float:
    """:math:`\\varepsilon_f = \\max(n_\\tau\\tau\\dot\\varepsilon, \\varepsilon_{f,min})`."""
    return max(n_tau * tau * rate, min_strain)


def _latest(points: Sequence[Point], before: float) -> Point:
    """The latest checkpoint at strain <= ``before``, else the first (the window's start)."""
    ok = [c for c in points if c.strain <= before + 1e-15]
    return max(ok, key=lambda c: c.strain) if ok else min(points, key=lambda c: c.strain)


def gaps_between(spans: Sequence[tuple[float, float]], lo: float, hi: float
                 ) -> list[tuple[float, float]]:
    """The stretches of [lo, hi] outside every span, largest first."""
    out, at = [], lo
    for a, z in sorted(spans):
        if a > at:
            out.append((at, min(a, hi)))
        at = max(at, z)
    if hi > at:
        out.append((at, hi))
    return sorted((g for g in out if g[1] > g[0]), key=lambda g: g[0] - g[1])


def plan(points: Sequence[Point], events: Sequence[Event], window: tuple[float, float],
         forget: float, after: float, baseline_count: int = 0, baseline_strain: float = 0.0,
         given: Sequence[Segment] = ()) -> list[Segment]:
    """The segments to run at the target rate (see the module doc).

    Parameters
    ----------
    points
        The fast pass's checkpoints; the one at the lowest strain is the window's start.
    events
        The fast pass's counted events.
    window
        Strain at the window's start and end.
    forget, after
        :math:`\\varepsilon_f` and the strain run past each event's end.
    baseline_count, baseline_strain
        How many baseline segments, and the strain each measures past its forgetting span.
    given
        Baseline segments run already (the probe): they count towards ``baseline_count``,
        the others go in the largest gaps left; not returned.
    """
    if not points:
        raise ValueError("plan: no checkpoint")
    first = min(points, key=lambda c: c.strain)
    lo, hi = window
    segs: list[Segment] = []
    for e in sorted(events, key=lambda e: e.strain_onset):
        c = _latest(points, e.earliest - forget)
        segs.append(Segment("event", c.name, c.strain, min(hi, e.strain_end + after),
                            (e.index,), c.name == first.name))
    merged: list[Segment] = []
    for s in sorted(segs, key=lambda s: s.strain_start):
        if merged and s.strain_start < merged[-1].strain_stop:
            m = merged[-1]
            merged[-1] = Segment("event", m.start, m.strain_start,
                                 max(m.strain_stop, s.strain_stop), m.events + s.events, m.fresh)
        else:
            merged.append(s)
    # baseline segments in the largest gaps between event segments (and those given)
    busy = [(e.earliest, e.strain_end if math.isnan(e.strain_end_fast)
             else max(e.strain_end, e.strain_end_fast)) for e in events]
    gaps = gaps_between([(s.strain_start, s.strain_stop) for s in (*merged, *given)] + busy,
                        lo, hi)
    need = forget + baseline_strain
    base: list[Segment] = []
    for a, z in gaps:
        if len(base) + len(given) >= baseline_count:
            break
        mid = 0.5 * (a + z)
        inside = [c for c in points if a - 1e-15 <= c.strain <= z - need]
        if not inside:
            continue
        # end at the gap's middle + half the measured part if a checkpoint allows it
        want = max(a, mid - 0.5 * baseline_strain - forget)
        c = max((c for c in inside if c.strain <= want + 1e-15), key=lambda c: c.strain,
                default=min(inside, key=lambda c: c.strain))
        fresh = c.name == first.name
        stop = c.strain + (baseline_strain if fresh else need)
        base.append(Segment("baseline", c.name, c.strain, min(stop, z), (), fresh))
    return sorted(merged + base, key=lambda s: s.strain_start)


def rate_drop_tau(time: np.ndarray, ek_ep: np.ndarray, tail: float = 1 / 3,
                  late: float = 10.0) -> tuple[float, float]:
    """Relaxation time :math:`\\tau` of the rate-drop transient of one segment, and its level b.

    b is the median of E_k/E_p over the last ``tail`` of the segment; the excess is
    :math:`x = E_k/E_p/b - 1`; :math:`\\tau = -1/s`, s the least-squares slope of
    :math:`\\ln x` against :math:`t - t_0` over the samples from the first with
    :math:`x \\le` ``late`` (the start where it is lower) until x first falls below 1/2: the
    late, slowest part of the decay, which decides when the transient is over (measured at
    N = 1000, 1e-5 -> 1e-6: the first tenth of the drop goes 2x faster than the rest). NaN
    where the transient is too short (fewer than 3 such samples) or does not decay.
    """
    t, r = np.asarray(time, dtype=float), np.asarray(ek_ep, dtype=float)
    ok = np.isfinite(r) & (r > 0)
    t, r = t[ok], r[ok]
    if len(r) < 6:
        return math.nan, math.nan
    b = float(np.median(r[-max(3, int(len(r) * tail)):]))
    x = r / b - 1.0
    below = np.flatnonzero(x < 0.5)
    stop = int(below[0]) if len(below) else len(x)
    low = np.flatnonzero(x[:stop] <= late)
    start = int(low[0]) if len(low) else 0
    if stop - start < 3:
        return math.nan, b
    s = np.polyfit(t[start:stop] - t[0], np.log(x[start:stop]), 1)[0]
    return (float(-1.0 / s) if s < 0 else math.nan), b


def settle_strain(strain: np.ndarray, ek_ep: np.ndarray, level: float, end_factor: float,
                  smooth: int = 5) -> float:
    """Strain from a segment's start to the first sample from which the smoothed E_k/E_p is
    within ``end_factor`` of ``level`` (the detector's end level); inf if never."""
    s, r = np.asarray(strain, dtype=float), np.asarray(ek_ep, dtype=float)
    if not len(r) or not np.isfinite(level):
        return math.inf
    sm = pd.Series(np.log10(np.clip(r, 1e-300, None))).rolling(
        smooth, center=True, min_periods=1).mean().to_numpy()
    ok = np.flatnonzero(sm < math.log10(level * end_factor))
    return float(s[ok[0]] - s[0]) if len(ok) else math.inf


@dataclass
class Run:
    """One segment's series (its compress rows) with what the splice needs."""

    segment: Segment
    name: str
    series: pd.DataFrame
    forget: float
    """The strain of its forgetting span (0 for a fresh segment)."""

    @property
    def target_from(self) -> float:
        return self.segment.strain_start + (0.0 if self.segment.fresh else self.forget)

    @property
    def last(self) -> float:
        return float(self.series["strain_v"].iloc[-1]) if len(self.series) else -math.inf


def splice(fast: pd.DataFrame, runs: Sequence[Run], target_rate: float, fast_rate: float
           ) -> pd.DataFrame:
    """One series over the window from the fast pass and the segments (see the module doc).

    ``fast``: the fast pass's window rows; each run's series: its target-rate rows. Returns
    the rows in order of strain with ``provenance``, ``segment``, ``rate``, ``t_target``.
    """
    fast = fast.sort_values("strain_v", kind="stable")
    e0 = float(fast["strain_v"].iloc[0]) if len(fast) else 0.0
    t0 = float(fast["time"].iloc[0]) if len(fast) else 0.0
    # elementary intervals between every segment boundary
    cuts = sorted({x for r in runs if len(r.series)
                   for x in (r.segment.strain_start, min(r.target_from, r.last), r.last)})
    pieces = []

    def owner(x: float) -> tuple[Run | None, str]:
        on = [r for r in runs if len(r.series) and r.segment.strain_start <= x < r.last]
        tgt = [r for r in on if x >= r.target_from]
        if tgt:
            return min(tgt, key=lambda r: r.segment.strain_start), "target"
        if on:
            return min(on, key=lambda r: r.segment.strain_start), "transient"
        return None, "fast"

    bounds = [-math.inf] + cuts + [math.inf]
    for a, z in zip(bounds[:-1], bounds[1:]):
        if z <= a:
            continue
        probe = a if math.isfinite(a) else z - 1.0
        run, prov = owner(probe)
        src = fast if run is None else run.series
        sv = src["strain_v"].to_numpy()
        # a run's last sample belongs to its last interval (the interval [a, z) is half open)
        last = run is not None and z == run.last
        sel = (sv >= a) & ((sv < z) | (last & (sv <= z)))
        part = src[sel].copy()
        if not len(part):
            continue
        part["provenance"] = prov
        part["segment"] = "fast" if run is None else run.name
        part["rate"] = fast_rate if run is None else target_rate
        pieces.append(part)
    cols = list(fast.columns) + ["provenance", "segment", "rate"]
    out = (pd.concat(pieces, ignore_index=True) if pieces else pd.DataFrame(columns=cols))
    out = out.sort_values("strain_v", kind="stable").reset_index(drop=True)
    out["t_target"] = t0 + (out["strain_v"].astype(float) - e0) / target_rate
    return out


def target_only(spliced: pd.DataFrame) -> pd.DataFrame:
    """The samples simulated at the target rate past their forgetting span."""
    return spliced[spliced["provenance"] == "target"]


@dataclass
class SegmentCheck:
    """What :func:`check` found in one segment."""

    name: str
    events: pd.DataFrame
    """Counted events of its target part (columns of :mod:`lmpflow.post.transitions`)."""
    settle: float
    """Strain the transient took to settle (0 for a fresh segment)."""
    level: float
    found: dict[int, int | None] = field(default_factory=dict)
    """Fast event index -> row of ``events`` that matches it (None: not found)."""


def detect_segment(run: Run, detector: tr.Detector) -> pd.DataFrame:
    """Counted events in a segment's target part (all of it for a fresh segment: the detector
    itself sets the start transient aside as ``initial``)."""
    s = run.series
    part = s[s["strain_v"] >= run.target_from] if not run.segment.fresh else s
    if len(part) < 3:
        return pd.DataFrame(columns=list(tr.EVENT_COLUMNS))
    res = tr.detect(part["ek_ep"].to_numpy(), part["time"].to_numpy(), part["p"].to_numpy(),
                    detector, part["step"].to_numpy())
    ev = tr.counted(res.events).copy()
    if len(ev):
        sv = part["strain_v"].to_numpy()
        ev["strain_onset"] = sv[ev["onset"].astype(int).to_numpy()]
        ev["part_rows"] = len(part)
    return ev


def check(events: Sequence[Event], runs: Sequence[Run], detector: tr.Detector,
          match_p: float, level: float) -> tuple[list[SegmentCheck], list[Flag]]:
    """Each fast event found again in its segment, each segment settled before its events.

    ``level``: the target baseline of E_k/E_p the transients settle to (the median of the
    baseline segments' target parts, else each segment's own tail).
    """
    flags: list[Flag] = []
    checks: list[SegmentCheck] = []
    by_index = {e.index: e for e in events}
    for run in runs:
        s = run.series
        own = float(np.median(s["ek_ep"].to_numpy()[-max(3, len(s) // 3):])) if len(s) else \
            math.nan
        lvl = level if np.isfinite(level) else own
        settle = 0.0 if run.segment.fresh else settle_strain(
            s["strain_v"].to_numpy(), s["ek_ep"].to_numpy(), lvl, detector.end_factor)
        ev = detect_segment(run, detector)
        sc = SegmentCheck(run.name, ev, settle, lvl)
        if not run.segment.fresh and settle > run.forget:
            flags.append(Flag("unsettled", None, run.name,
                              f"segment {run.name}: the rate-drop transient took strain "
                              f"{settle:.3g} to settle, more than its forgetting span "
                              f"{run.forget:.3g}"))
        for k in run.segment.events:
            e = by_index[k]
            if not run.segment.fresh and e.strain_onset < run.target_from:
                flags.append(Flag("unsettled", k, run.name,
                                  f"event {k} (p = {e.p_onset:.5f}): its onset is within the "
                                  f"forgetting span of segment {run.name}"))
            hit = None
            if len(ev):
                d = np.abs(ev["p_onset"].to_numpy(dtype=float) - e.p_onset)
                j = int(np.argmin(d))
                hit = j if d[j] <= match_p else None
            sc.found[k] = hit
            if hit is not None:
                row = ev.iloc[hit]
                if max(int(row["end"]), int(row["return_index"])) >= int(row["part_rows"]) - 1:
                    flags.append(Flag("truncated", k, run.name,
                                      f"event {k} (p = {e.p_onset:.5f}): its decay or "
                                      f"undershoot reaches the end of segment {run.name}; "
                                      "raise after_event (duration_factor, tau, min_strain)"))
            if hit is None:
                flags.append(Flag("not_found", k, run.name,
                                  f"event {k} of the fast pass (p_onset = {e.p_onset:.5f}) "
                                  f"not found again at the target rate in {run.name} "
                                  f"(within {match_p:g} in p)"))
        checks.append(sc)
    return checks, flags
