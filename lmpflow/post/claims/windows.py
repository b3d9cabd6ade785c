"""Which windows and events of the validation front's tables a claim counts: one window per
(mu, seed, n, rate), a multi-rate one only up to :data:`MAX_FAST_FACTOR`, and the events
simulated at the window's rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from lmpflow.post.claims.claim import rates_text
from lmpflow.post.claims.rules import MIN_TREND_EVENTS, slope

MAX_FAST_FACTOR = 10.0
"""The largest fast factor of a multi-rate window the claims take in place of a full one."""


WINDOW_KEY = ["mu", "seed", "n", "rate"]


def truthy(x: Any) -> bool:
    if isinstance(x, str):
        return x.strip().lower() in ("true", "1", "yes")
    return bool(x) and not (isinstance(x, float) and math.isnan(x))


def usable_windows(windows: pd.DataFrame) -> pd.DataFrame:
    """One window per (mu, seed, n, rate): the full window if there is one, else the
    multi-rate window with the smallest fast_factor whose own check passed (``check_ok``)
    and which is at most :data:`MAX_FAST_FACTOR` (the factor the validation front found
    every event at; at 100x the check passed on a window that missed both events of
    mu = 1e-4, benchmarks/multirate/front.md); other multi-rate windows are never used.

    With a ``target`` column (the front a window belongs to: a 1e-7 front's fast pass is a
    full 1e-6 window of the same packing as the 1e-6 front's reference), a full window is
    taken from the front whose target is its rate first. A window that did not reach its
    end (``partial`` true: a reference still running) is never used."""
    if windows is None or windows.empty:
        return pd.DataFrame(columns=[*WINDOW_KEY, "method", "fast_factor", "n_events"])
    w = windows.reset_index(drop=True)
    w["fast_factor"] = pd.to_numeric(w.get("fast_factor"), errors="coerce").fillna(1.0)
    full = w["method"].astype(str) == "full"
    ok = w["check_ok"].map(truthy) if "check_ok" in w else pd.Series(False, index=w.index)
    own = (~np.isclose(pd.to_numeric(w["target"], errors="coerce"), w["rate"].astype(float))
           if "target" in w else pd.Series(False, index=w.index))
    w = w.assign(_rank=(~full).astype(int), _own=own.astype(int))
    done = ~w["partial"].map(truthy) if "partial" in w else pd.Series(True, index=w.index)
    w = w[(full | (ok & (w["fast_factor"] <= MAX_FAST_FACTOR))) & done]
    w = w.sort_values(["_rank", "fast_factor", "_own"], kind="stable")
    w = w.drop_duplicates(WINDOW_KEY, keep="first")
    return w.drop(columns=["_rank", "_own"]).reset_index(drop=True)


def _key(windows: pd.DataFrame, events: pd.DataFrame | None) -> list[str]:
    """The columns that name one window in both tables (``target`` where both have it)."""
    key = [*WINDOW_KEY, "method", "fast_factor"]
    both = events is not None and "target" in windows and "target" in events
    return [*key, "target"] if both else key


def window_events(windows: pd.DataFrame, events: pd.DataFrame) -> pd.DataFrame:
    """The events of the :func:`usable_windows` (no physical event counted twice) that were
    simulated at the window's rate (``at_target``; an event of a multi-rate window's fast
    part is not an event at its rate)."""
    w = usable_windows(windows)
    if events is None or events.empty or w.empty:
        return pd.DataFrame(columns=[*WINDOW_KEY, "method", "fast_factor"])
    ev = events.reset_index(drop=True)
    if "at_target" in ev:
        ev = ev[ev["at_target"].map(truthy)].reset_index(drop=True)
    ev["fast_factor"] = pd.to_numeric(ev.get("fast_factor"), errors="coerce").fillna(1.0)
    key = _key(w, ev)
    return ev.merge(w[key], on=key, how="inner")


def counted_windows(windows: pd.DataFrame, events: pd.DataFrame | None) -> pd.DataFrame:
    """The :func:`usable_windows` with ``n_events`` recounted from ``events`` (those
    :func:`window_events` keeps, simulated at the window's rate) when an events table is
    given; the windows' own count otherwise."""
    w = usable_windows(windows)
    if events is None or w.empty:
        return w
    ev = window_events(windows, events)
    key = _key(w, events)
    n = ev.groupby(key).size().rename("_n").reset_index() if len(ev) else \
        pd.DataFrame(columns=[*key, "_n"])
    w = w.merge(n, on=key, how="left")
    return w.assign(n_events=w["_n"].fillna(0).astype(int)).drop(columns="_n")


def one_size(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the size with the most rows (ties: the smaller N)."""
    if df.empty:
        return df
    counts = df["n"].value_counts()
    best = min(counts.index[counts == counts.max()])
    return df[df["n"] == best]


def cpu_sum(df: pd.DataFrame) -> float:
    return float(pd.to_numeric(df["cpu_s"], errors="coerce").sum()) if "cpu_s" in df else \
        math.nan


def windows_meta(w: pd.DataFrame) -> dict[str, Any]:
    methods = sorted(set(w["method"].astype(str))) if "method" in w and len(w) else []
    return {"rates": rates_text(w["rate"]) if len(w) else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(w["n"]))) if len(w) else "",
            "cpu_s": cpu_sum(w), "n_unit": "windows (" + "/".join(methods) + ")"}


def pick_rate(w: pd.DataFrame, mus: Sequence[float], min_windows: int) -> float | None:
    """The slowest rate at which at least two mus of ``mus`` have ``min_windows`` windows."""
    for r in sorted(set(w["rate"])):
        at = w[w["rate"] == r]
        if sum(int((at["mu"] == m).sum() >= min_windows) for m in mus) >= 2:
            return float(r)
    return None


def event_slope(ev: pd.DataFrame, column: str, xcol: str, group: str
                 ) -> tuple[float, float, int] | None:
    y = np.log10(pd.to_numeric(ev[column], errors="coerce").to_numpy(float))
    x = np.log10(pd.to_numeric(ev[xcol], errors="coerce").to_numpy(float))
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < MIN_TREND_EVENTS:
        return None
    return slope(x[ok], y[ok], ev[group].to_numpy()[ok])


def events_meta(windows: pd.DataFrame, ev: pd.DataFrame) -> dict[str, Any]:
    used = usable_windows(windows).merge(ev[WINDOW_KEY].drop_duplicates(), on=WINDOW_KEY)
    return {"rates": rates_text(ev["rate"]) if len(ev) else "",
            "N": ", ".join(str(int(x)) for x in sorted(set(ev["n"]))) if len(ev) else "",
            "cpu_s": cpu_sum(used), "n_unit": "events", "n": len(ev)}

