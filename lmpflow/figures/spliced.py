"""Figure 12.3 at the chapter's rates from full and multi-rate (spliced) windows.

One panel per mu, E_k/E_p against p in the window (the chapter's axes: p linear, E_k/E_p
logarithmic), one curve per strain rate in the caption's colours (1e-6 red, 1e-7 grey, 1e-8
blue, 1e-9 green; a rate outside the chapter's takes the next caption colour). A full window
is drawn solid. A multi-rate window (:mod:`lmpflow.studies.multirate`) is drawn solid where
its samples were simulated at its rate (provenance ``target``) and faded where they were not
(``transient``: a segment's rate-drop transient; ``fast``: the fast pass), with a grey span
behind each such stretch; both carry the gid :data:`NOT_TARGET` and have a legend entry, so
that no reader takes a fast-pass stretch for the target rate. Rates the chapter shows but no
window reached are named, with what a full window would cost, in a note under the panels.

:func:`series_full` and :func:`series_spliced` build a :class:`RateSeries` from a window's
rows; :func:`draw` draws, :func:`figure` saves; :func:`not_target_spans` gives the stretches
the figure marks.
"""

from __future__ import annotations

import math
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lmpflow.figures import style
from lmpflow.figures.chapter import CAPTION_COLOURS, PARAMETER_FIGURES
from lmpflow.figures.format import tex_number

CHAPTER_RATES = (1e-6, 1e-7, 1e-8, 1e-9)
"""Figure 12.3's rates, in its caption's order (red, grey, blue, green)."""
NOT_TARGET = "not-target"
"""gid of every mark of a stretch not simulated at the curve's rate."""
FADED_ALPHA = 0.35
SPAN_COLOUR = "0.88"


@dataclass(frozen=True)
class RateSeries:
    """One window at one rate: p, E_k/E_p and, per sample, whether it was simulated at
    ``rate`` (all True for a full window); ``method`` is "full" or "multirate"."""

    mu: float
    rate: float
    p: np.ndarray
    ek_ep: np.ndarray
    at_target: np.ndarray
    method: str = "full"
    fast_rate: float = math.nan
    time: np.ndarray | None = None
    """Simulation time per sample (a multi-rate window's: each segment's own clock), for the
    events row of :func:`draw_parameter`; None where not known."""

    def __post_init__(self) -> None:
        if self.time is not None and len(self.time) != len(self.p):
            raise ValueError(f"RateSeries mu = {self.mu:g}, rate = {self.rate:g}: time has "
                             f"{len(self.time)} samples, p {len(self.p)}")
        if not (len(self.p) == len(self.ek_ep) == len(self.at_target)):
            raise ValueError(f"RateSeries mu = {self.mu:g}, rate = {self.rate:g}: p, ek_ep "
                             f"and at_target differ in length ({len(self.p)}, "
                             f"{len(self.ek_ep)}, {len(self.at_target)})")
        if self.method not in ("full", "multirate"):
            raise ValueError(f"RateSeries method = {self.method!r}: allowed full, multirate")


def series_full(rows: pd.DataFrame, mu: float, rate: float) -> RateSeries:
    """A full window's rows (columns ``p``, ``ek_ep``): every sample at ``rate``."""
    return RateSeries(mu, rate, rows["p"].to_numpy(dtype=float),
                      rows["ek_ep"].to_numpy(dtype=float), np.ones(len(rows), dtype=bool))


def series_spliced(spliced: pd.DataFrame, mu: float, rate: float, fast_rate: float
                   ) -> RateSeries:
    """A multi-rate window's ``spliced.csv`` rows: at ``rate`` where ``provenance`` is
    ``target``. Raises ValueError when the column is missing."""
    if "provenance" not in spliced:
        raise ValueError("series_spliced: the rows have no 'provenance' column (a spliced "
                         "series of lmpflow.studies.multirate has it)")
    return RateSeries(mu, rate, spliced["p"].to_numpy(dtype=float),
                      spliced["ek_ep"].to_numpy(dtype=float),
                      (spliced["provenance"] == "target").to_numpy(), "multirate", fast_rate,
                      spliced["time"].to_numpy(dtype=float) if "time" in spliced else None)


def runs_of(flag: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the runs of True in ``flag``."""
    d = np.diff(np.concatenate([[0], np.asarray(flag, dtype=np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def not_target_spans(s: RateSeries) -> list[tuple[float, float]]:
    """The p ranges of the stretches not simulated at ``s.rate`` (each from its first sample
    to the next sample at the target rate, or its last sample at the end)."""
    out = []
    for a, z in runs_of(~s.at_target):
        out.append((float(s.p[a]), float(s.p[min(z, len(s.p) - 1)])))
    return out


def colour(rate: float, rates: Sequence[float]) -> str:
    """The caption colour of ``rate``: its place among :data:`CHAPTER_RATES`, else the next
    colours after them in the order of ``rates``."""
    for k, r in enumerate(CHAPTER_RATES):
        if math.isclose(rate, r, rel_tol=1e-6):
            return CAPTION_COLOURS[k]
    others = sorted(r for r in rates if not any(math.isclose(r, c, rel_tol=1e-6)
                                                 for c in CHAPTER_RATES))
    return CAPTION_COLOURS[(len(CHAPTER_RATES) + others.index(rate)) % len(CAPTION_COLOURS)]


def rate_label(s: RateSeries) -> str:
    label = PARAMETER_FIGURES["fig12_3"][1].format(tex_number(s.rate, True))
    if s.method == "multirate":
        label += f" (multi-rate, fast pass ${tex_number(s.fast_rate, True)}$)"
    elif not any(math.isclose(s.rate, c, rel_tol=1e-6) for c in CHAPTER_RATES):
        label += " (not a chapter rate)"
    return label


def _draw(ax: Axes, s: RateSeries, col: str, label: str) -> None:
    """The target stretches solid (the first labelled), the others faded over a grey span
    (each joined to the next target sample, so the curve has no gap)."""
    for k, (a, z) in enumerate(runs_of(s.at_target)):
        ax.plot(s.p[a:z], s.ek_ep[a:z], "-", lw=0.9, color=col, label=label if k == 0 else None)
    for a, z in runs_of(~s.at_target):
        hi = min(z + 1, len(s.p))
        ax.plot(s.p[a:hi], s.ek_ep[a:hi], "-", lw=0.7, color=col, alpha=FADED_ALPHA,
                gid=NOT_TARGET)
        ax.axvspan(s.p[a], s.p[min(z, len(s.p) - 1)], color=SPAN_COLOUR, lw=0, zorder=0,
                   gid=NOT_TARGET)


def draw(series: Sequence[RateSeries], missing: Mapping[float, str] | None = None,
         p_range: tuple[float, float] = (0.022, 0.026)) -> Figure:
    """Figure 12.3 from ``series`` (any mus and rates); ``missing``: the chapter's rates not
    drawn, each with what it would cost (written above the panels)."""
    if not series:
        raise ValueError("spliced.draw: no series to draw")
    mus = sorted({s.mu for s in series})
    rates = sorted({s.rate for s in series}, reverse=True)
    fig = style.new_figure(max(4.2 * len(mus), 5.0), 4.6)
    axes = fig.subplots(1, len(mus), squeeze=False)[0]
    for k, (ax, mu) in enumerate(zip(axes, mus)):
        for s in sorted((x for x in series if x.mu == mu), key=lambda x: -x.rate):
            _draw(ax, s, colour(s.rate, rates), rate_label(s))
        ax.set(xlabel="$p$", ylabel="$E_k/E_p$", yscale="log",
               title=f"({'abcdef'[k]}) " + rf"$\mu = {tex_number(mu)}$")
        style.set_range(ax, "x", *p_range, margin=0.01)
        style.fit_y_to_view(ax)
    style.figure_legend(fig, axes, _not_target_legend(series), ncols=3)
    if missing:
        text = "Not reached: " + "; ".join(
            f"${tex_number(r, True)}$: {why}" for r, why in sorted(missing.items(), reverse=True))
        fig.suptitle(text, fontsize=8)
    return fig


def _not_target_legend(series: Sequence[RateSeries]) -> list[tuple[Any, str]]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if all(s.at_target.all() for s in series):
        return []
    return [(Line2D([], [], color="0.4", alpha=FADED_ALPHA), "not simulated at the "
             "curve's rate (fast pass or rate-drop transient)"),
            (Patch(color=SPAN_COLOUR, lw=0), "stretch not at the target rate")]


def value_label(param: str, value: float) -> str:
    """The legend label of a parameter value: the chapter's caption wording where the
    parameter is one of its figures' (:data:`PARAMETER_FIGURES`), else ``param = value``."""
    for key, fmt in PARAMETER_FIGURES.values():
        if key == param:
            return fmt.format(tex_number(value))
    return f"{param} = ${tex_number(value)}$"


EVENT_FACTOR = 100.0
"""A target-rate stretch is an event's (drawn in the events row) when its peak is this many
times its median."""


def event_stretches(s: RateSeries, factor: float = EVENT_FACTOR, use_time: bool = True
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The target-rate stretches of ``s`` that hold an event (peak over median above
    ``factor``), each as (time from its peak, E_k/E_p); p from its peak where ``s`` has no
    time or ``use_time`` is false (p folds back in an event: the pressure drops). A stretch
    is cut where the time runs back (two segments spliced end to end, each on its clock)."""
    timed = use_time and s.time is not None
    x = s.time if timed and s.time is not None else s.p
    out = []
    for a, z in runs_of(s.at_target):
        cuts = [a, *(a + 1 + np.flatnonzero(np.diff(x[a:z]) < 0)).tolist(), z] if timed \
            else [a, z]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            y = s.ek_ep[lo:hi]
            if hi - lo < 3 or not np.all(np.isfinite(y)) or y.max() < factor * np.median(y):
                continue
            k = int(np.argmax(y))
            out.append((x[lo:hi] - x[lo + k], y))
    return out


def draw_parameter(series: Sequence[tuple[float, RateSeries, bool]], param: str,
                   missing: Sequence[str] = (), p_range: tuple[float, float] = (0.022, 0.026)
                   ) -> Figure:
    """Figures 12.4-12.6 from multi-rate (or full) windows: a panel per mu, a curve per
    value of ``param`` in the caption's colour order (its values sorted), each faded where
    not simulated at its rate; ``series`` items are (value, series, flagged), a flagged
    window's label says so; ``missing``: points not drawn (named under the title). Where a
    multi-rate window has events, a second row draws each event's target-rate stretch
    against time from its peak (p where a series of the panel has no time;
    :func:`event_stretches`): at a slow target its segments are too short in p to be seen
    in the window."""
    if not series:
        raise ValueError("spliced.draw_parameter: no series to draw")
    mus = sorted({s.mu for _, s, _ in series})
    values = sorted({v for v, _, _ in series})
    zoom = any(event_stretches(s) for _, s, _ in series if s.method == "multirate")
    fig = style.new_figure(max(4.2 * len(mus), 5.0), 8.2 if zoom else 4.6)
    grid = fig.subplots(2 if zoom else 1, len(mus), squeeze=False)
    axes = grid[0]
    for k, (ax, mu) in enumerate(zip(axes, mus)):
        for v, s, flagged in sorted((x for x in series if x[1].mu == mu), key=lambda x: x[0]):
            label = value_label(param, v) + (" (flagged)" if flagged else "")
            _draw(ax, s, CAPTION_COLOURS[values.index(v) % len(CAPTION_COLOURS)], label)
        rate = {s.rate for _, s, _ in series if s.mu == mu}
        fast = {s.fast_rate for _, s, _ in series if s.mu == mu and s.method == "multirate"}
        sub = ", ".join(f"${tex_number(r, True)}$" for r in sorted(rate))
        if fast:
            sub += " (fast pass " + ", ".join(f"${tex_number(r, True)}$" for r in sorted(fast))
            sub += ")"
        ax.set(xlabel="$p$", ylabel="$E_k/E_p$", yscale="log",
               title=f"({string.ascii_lowercase[k % 26]}) " + rf"$\mu = {tex_number(mu)}$, "
               + sub)
        style.set_range(ax, "x", *p_range, margin=0.01)
        style.fit_y_to_view(ax)
        if zoom:
            z = grid[1][k]
            timed = all(s.time is not None for _, s, _ in series if s.mu == mu)
            for v, s, _ in sorted((x for x in series if x[1].mu == mu), key=lambda x: x[0]):
                col = CAPTION_COLOURS[values.index(v) % len(CAPTION_COLOURS)]
                for dp, y in event_stretches(s, use_time=timed):
                    z.plot(dp, y, "-", lw=0.9, color=col)
            z.set(xlabel=("$t - t_{peak}$" if timed else "$p - p_{peak}$")
                  + " (each event's stretch at the target rate)",
                  ylabel="$E_k/E_p$", yscale="log",
                  title=f"({string.ascii_lowercase[(len(mus) + k) % 26]}) "
                  + rf"$\mu = {tex_number(mu)}$: the events at the target rate")
            if not z.lines:
                z.text(0.5, 0.5, "no event at the target rate", ha="center",
                       transform=z.transAxes)
            else:  # the decay and any undershoot, with a quarter as much before the peak
                after = max(float(np.max(ln.get_xdata())) for ln in z.lines)
                style.set_range(z, "x", -0.25 * after, after, margin=0.02)
                style.fit_y_to_view(z)
    style.figure_legend(fig, axes, _not_target_legend([s for _, s, _ in series]), ncols=4)
    if missing:
        fig.suptitle("Not run: " + ", ".join(missing), fontsize=8)
    return fig


def figure_parameter(series: Sequence[tuple[float, RateSeries, bool]], param: str,
                     path: str | Path, missing: Sequence[str] = (),
                     p_range: tuple[float, float] = (0.022, 0.026)) -> Path:
    """:func:`draw_parameter` saved to ``path``."""
    return style.save(draw_parameter(series, param, missing, p_range), Path(path))


def figure(series: Sequence[RateSeries], path: str | Path,
           missing: Mapping[float, str] | None = None,
           p_range: tuple[float, float] = (0.022, 0.026)) -> Path:
    """:func:`draw` saved to ``path``."""
    return style.save(draw(series, missing, p_range), Path(path))
