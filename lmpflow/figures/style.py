"""The layout the figures share: a figure on an Agg canvas, axes fitted to what they show,
tick labels that do not collide, legends that name every line (with entries for the
baseline, event and undershoot marks the E_k/E_p panels draw); what
:mod:`lmpflow.figures.check` finds on the result is the tests' to see.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import matplotlib.ticker as mticker
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from lmpflow.figures import check

BASELINE: dict[str, Any] = {"ls": "--", "lw": 0.9, "color": "k", "alpha": 0.6}
"""The detected baseline of E_k/E_p, in every panel."""
EVENT: dict[str, Any] = {"ls": "none", "marker": "v", "ms": 6, "mec": "k", "mew": 0.5}
"""A counted event's peak (face: the run's colour)."""
LEVEL: dict[str, Any] = {"ls": ":", "color": "k", "lw": 0.8}
"""A reference level (the window's pressures, the phi_J criterion)."""
MAX_TICKS = 6


def new_figure(width: float, height: float) -> Figure:
    """A figure with constrained layout on an Agg canvas (so that it can be measured)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def proxies(fig: Figure) -> list[tuple[Any, str]]:
    """Legend entries for the marks drawn by :func:`lmpflow.figures.chapter.draw_ek_ep`
    somewhere in ``fig`` (found by their ``gid``): baseline, event peak, undershoot."""
    gids = {a.get_gid() for ax in fig.axes for a in [*ax.get_lines(), *ax.collections]}
    out: list[tuple[Any, str]] = []
    if "baseline" in gids:
        out.append((Line2D([], [], **BASELINE), "detected baseline"))
    if "event" in gids:
        out.append((Line2D([], [], **{**EVENT, "mfc": "w"}), "counted event (peak)"))
    if "undershoot" in gids:
        out.append((Patch(color="grey", alpha=0.35, lw=0), "undershoot below baseline"))
    return out


def legend(ax: Axes, extra: Sequence[tuple[Any, str]] = (), axes: Iterable[Axes] = (),
           **kw: Any) -> None:
    """A legend of ``ax``'s labelled artists, those of ``axes`` (a twin) and ``extra``."""
    handles: list[Any] = []
    labels: list[str] = []
    for one in (ax, *axes):
        h, lab = one.get_legend_handles_labels()
        handles += h
        labels += lab
    for h, text in extra:
        handles.append(h)
        labels.append(text)
    if handles:
        ax.legend(handles, labels, fontsize=kw.pop("fontsize", 7.5), **kw)


def figure_legend(fig: Figure, axes: Iterable[Axes], extra: Sequence[tuple[Any, str]] = (),
                  ncols: int = 4, where: str = "lower") -> None:
    """One legend below (``where`` "lower") or above ("upper") the panels, for curves whose
    colours mean the same in each."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    items = list(seen.items()) + [(lab, h) for h, lab in extra]
    if items:
        loc: Any = "outside upper center" if where == "upper" else "outside lower center"
        fits = int(0.95 * fig.get_figwidth() * 72 / max(_entry_points(lab) for lab, _ in items))
        fig.legend([h for _, h in items], [lab for lab, _ in items], loc=loc,
                   ncols=max(1, min(ncols, len(items), fits)), fontsize=8, frameon=False)


def _entry_points(label: str, size: float = 8.0) -> float:
    """A legend entry's width in points, estimated from its visible characters (TeX commands
    and markup not counted; ~0.65 em a character, math included) plus the handle and gaps."""
    visible = re.sub(r"\\[A-Za-z]+|[${}^_\\]", "", label)
    return 0.65 * size * len(visible) + 3.5 * size


def data_range(values: Iterable[np.ndarray], log: bool = False) -> tuple[float, float] | None:
    """(min, max) of the finite values (positive ones for a log axis), None if none."""
    arrays = [np.asarray(v, dtype=float).ravel() for v in values]
    v = np.concatenate(arrays) if arrays else np.empty(0)
    v = v[np.isfinite(v) & ((v > 0) if log else True)]
    return (float(v.min()), float(v.max())) if len(v) else None


def set_range(ax: Axes, which: str, lo: float, hi: float, margin: float = 0.04) -> None:
    """Limits ``lo``..``hi`` plus a margin (in log space on a log axis)."""
    log = (ax.get_xscale() if which == "x" else ax.get_yscale()) == "log"
    if log:
        a, b = np.log10(lo), np.log10(hi)
        pad = max(b - a, 0.2) * margin
        lim = (10 ** (a - pad), 10 ** (b + pad))
    else:
        pad = (hi - lo) * margin if hi > lo else max(abs(hi), 1e-12) * 0.05
        lim = (lo - pad, hi + pad)
    (ax.set_xlim if which == "x" else ax.set_ylim)(*lim)


def fit_y_to_view(ax: Axes, margin: float = 0.06) -> None:
    """The y limits of ``ax`` fitted to its data lines' points inside its x limits (a window
    or a zoom), not to all of its data."""
    lo, hi = sorted(ax.get_xlim())
    log = ax.get_yscale() == "log"
    ys = []
    for ln in check.data_lines(ax):
        x, y = (np.asarray(v, dtype=float) for v in ln.get_data())
        ys.append(y[(x >= lo) & (x <= hi)])
    got = data_range(ys, log)
    if got is not None:
        set_range(ax, "y", *got, margin=margin)


def _locator(ax: Axes, which: str, n: int) -> mticker.Locator:
    scale = ax.get_xscale() if which == "x" else ax.get_yscale()
    if scale == "log":
        return mticker.LogLocator(numticks=n)
    return mticker.MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10])


def fit_ticks(fig: Figure, max_ticks: int = MAX_TICKS) -> None:
    """At most ``max_ticks`` major ticks per 2-D axis, fewer until no two tick labels of an
    axis overlap once drawn (linear: :class:`~matplotlib.ticker.MaxNLocator`; log: decades
    only, labelled ``10^k``); a linear axis shows no offset or scientific multiplier."""
    axes = [ax for ax in fig.axes if not check.is_3d(ax)]
    for ax in axes:
        for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            scale = ax.get_xscale() if which == "x" else ax.get_yscale()
            axis.set_major_locator(_locator(ax, which, max_ticks))
            if scale == "log":
                axis.set_minor_formatter(mticker.NullFormatter())
                axis.set_major_formatter(mticker.LogFormatterSciNotation())
            elif scale == "linear":
                fmt = mticker.ScalarFormatter(useOffset=False)
                fmt.set_scientific(False)
                axis.set_major_formatter(fmt)
    n = {(id(ax), w): max_ticks for ax in axes for w in "xy"}
    for _ in range(max_ticks):
        renderer = check.renderer_of(fig)
        crowded = [(ax, w, axis) for ax in axes for w, axis in (("x", ax.xaxis), ("y", ax.yaxis))
                   if axis.get_visible() and check.overlapping_ticks(axis, renderer)
                   and n[(id(ax), w)] > 2]
        if not crowded:
            return
        for ax, w, axis in crowded:
            n[(id(ax), w)] -= 1
            axis.set_major_locator(_locator(ax, w, n[(id(ax), w)]))


def save(fig: Figure, path: str | Path, dpi: int = 130, **kw: Any) -> Path:
    """Fit the ticks (:func:`fit_ticks`) and save, through a temporary file renamed into
    place (two writers of one figure, e.g. two Slurm tasks, leave one whole file).
    :func:`lmpflow.figures.check.problems` is not run here (it lays the figure out once
    more): the tests run it on every figure."""
    fit_ticks(fig)
    path = Path(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp" / path.name  # the same file name
    tmp.parent.mkdir(exist_ok=True)
    try:
        fig.savefig(tmp, dpi=dpi, **kw)
        os.replace(tmp, path)  # readers never see half a file
    finally:
        tmp.unlink(missing_ok=True)
        tmp.parent.rmdir()
    return path
