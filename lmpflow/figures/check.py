"""What makes a figure unfit to publish, found on the drawn figure (not on the code that drew
it): :func:`problems` lists them, one sentence each naming the panel.

* **empty**: a panel (or a twin axis) that draws no data: no line with a finite point, no
  scatter, fill or image.
* **label**: an axis without a label (x and y; z in 3-D; a twin's own y).
* **legend**: a labelled line, scatter or fill whose label is in no shown legend of the
  figure (a legend counts if visible and drawn, at least partly, on the figure), or whose
  style (below) is not that of any entry with its label (a line recoloured after the legend
  was made), or an unlabelled one that no legend entry explains by its style: the same line
  style, colour and marker; for a marker-only line the same marker and edge colour (its
  face is its run's colour, which the run's curve explains); for a fill any legend patch.
  Reference lines (``axhline``) count: a dashed baseline or a dotted level needs its entry.
* **off the figure**: a text (axis label, title, text, legend entry or title, figure text)
  whose drawn box leaves the figure's box, so the saved image cuts it.
* **ticks**: two tick labels of one axis whose boxes overlap once drawn ("0.00200.0025").
* **letter**: a panel without its letter, "(a)" at the start of a title or a text, or
  letters that repeat or skip ("(a)", "(c)").
* **fit**: an axis whose data (points inside the other axis' limits) cover under
  :data:`MIN_COVER` of its range, e.g. half a window left empty.
* **decades**: a linear axis on which most points sit in the bottom 10 % of its range and
  span over two decades there (the gas pressure below jamming on a linear p axis): the
  quantity wants a log axis.

Limits: only figures handed to :func:`problems` are checked; the committed images
(``docs/fig12_*.png``) are drawn from studies' stored results and are not redrawn by the
tests, so a figure committed before a check existed is checked only when it is regenerated.
A fill's style is "a fill" (its colour is not compared with its entry's).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection, PathCollection, PolyCollection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.text import Text
from matplotlib.transforms import Bbox

MIN_COVER = 0.6
"""Fraction of an axis' range (log range on a log axis) its data must cover."""
LETTER = re.compile(r"^\s*\(([a-z])\)")
_NO_LINE = ("None", "none", "", " ")


def is_twin(ax: Axes) -> bool:
    """A ``twinx``/``twiny`` axes: its shared axis is hidden (its host shows it)."""
    return not (ax.xaxis.get_visible() and ax.yaxis.get_visible())


def is_3d(ax: Axes) -> bool:
    return getattr(ax, "name", "") == "3d"


def panel_name(ax: Axes) -> str:
    """How a problem names a panel: its title, else its position in the figure."""
    for loc in ("left", "center", "right"):
        if t := ax.get_title(loc):
            return repr(t)
    fig = ax.get_figure()
    k = fig.axes.index(ax) if fig is not None else -1
    return f"axes {k}" + (" (twin)" if is_twin(ax) else "")


def _finite_points(line: Line2D) -> np.ndarray:
    x, y = (np.asarray(v, dtype=float).ravel() for v in line.get_data(orig=False))
    n = min(len(x), len(y))
    xy = np.column_stack([x[:n], y[:n]]) if n else np.empty((0, 2))
    return xy[np.isfinite(xy).all(axis=1)]


def data_lines(ax: Axes) -> list[Line2D]:
    """Visible lines in data coordinates with a finite point (``axhline`` and the like,
    drawn in axes coordinates on one side, are reference lines, not data)."""
    return [ln for ln in ax.get_lines() if ln.get_visible() and len(_finite_points(ln))
            and (is_3d(ax) or ln.get_transform() == ax.transData)]


def reference_lines(ax: Axes) -> list[Line2D]:
    return [ln for ln in ax.get_lines() if ln.get_visible() and ln not in data_lines(ax)]


def data_collections(ax: Axes) -> list[Collection]:
    out = []
    for c in ax.collections:
        if not c.get_visible():
            continue
        offs = np.asarray(c.get_offsets()) if isinstance(c, PathCollection) else np.empty(0)
        if len(offs) or (not isinstance(c, PathCollection) and len(c.get_paths())):
            out.append(c)
    return out


def _style(artist: Any) -> tuple[Any, ...] | None:
    """What a reader matches a legend entry to (see module doc)."""
    if isinstance(artist, Line2D):
        if artist.get_linestyle() in _NO_LINE:
            return ("marker", artist.get_marker(), to_hex(artist.get_markeredgecolor()))
        marker = artist.get_marker()
        return ("line", artist.get_linestyle(), to_hex(artist.get_color()),
                marker if marker not in _NO_LINE else "None")
    if isinstance(artist, PolyCollection | Patch):
        return ("fill",)
    if isinstance(artist, PathCollection):
        fc = np.asarray(artist.get_facecolor())
        return ("scatter", to_hex(tuple(fc[0])) if len(fc) else None)
    return None


def legends(fig: Figure) -> list[Legend]:
    """Every legend of ``fig``: the figure's, then each axes' (shown or not)."""
    out = list(fig.legends)
    out += [leg for ax in fig.axes if (leg := ax.get_legend()) is not None]
    return out


def _inside(box: Bbox, fig: Figure, pad: float = 1.0) -> bool:
    """Whether a drawn box lies within the figure's box (``pad`` pixels of slack)."""
    return bool(box.x0 >= -pad and box.y0 >= -pad and box.x1 <= fig.bbox.width + pad
                and box.y1 <= fig.bbox.height + pad)


def shown_legends(fig: Figure, renderer: Any) -> list[Legend]:
    """The legends a reader sees: visible, and drawn (at least partly) on the figure; the
    figure must have been laid out with ``renderer``."""
    out = []
    for leg in legends(fig):
        if not leg.get_visible():
            continue
        box = leg.get_window_extent(renderer)
        if box.overlaps(fig.bbox) and box.width > 0 and box.height > 0:
            out.append(leg)
    return out


def _legend_entries(legs: list[Legend]) -> tuple[dict[str, set[Any]], set[tuple[Any, ...]]]:
    """The entries of ``legs``: each label's handle styles, and every handle's style."""
    labels: dict[str, set[Any]] = {}
    styles: set[tuple[Any, ...]] = set()
    for leg in legs:
        for text, handle in zip(leg.get_texts(), leg.legend_handles):
            s = _style(handle) if handle is not None else None
            labels.setdefault(text.get_text(), set()).add(s)
            if s is not None:
                styles.add(s)
    return labels, styles


def _texts(fig: Figure) -> Iterator[tuple[str, Text]]:
    """Every text a reader reads, with where it is: axis labels, titles, texts, legends'
    entries and titles, the figure's own texts."""
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        where = f"panel {panel_name(ax)}"
        for name, axis in axes_axes(ax):
            if axis.get_visible():
                yield f"{where}: the {name} label", axis.label
        for loc in ("left", "center", "right"):
            yield f"{where}: the title", getattr(ax, {"center": "title"}.get(loc, f"_{loc}_title"))
        for t in ax.texts:
            yield f"{where}: a text", t
    for t in fig.texts:
        yield "the figure: a text", t
    for leg in legends(fig):
        if leg.get_visible():
            for t in [leg.get_title(), *leg.get_texts()]:
                yield "a legend entry", t


def offfigure_texts(fig: Figure, renderer: Any) -> list[str]:
    """A sentence for each visible, non-empty text of ``fig`` whose drawn box leaves the
    figure's box (it is cut off in the saved image); ``fig`` laid out with ``renderer``."""
    out = []
    for where, t in _texts(fig):
        text = t.get_text()
        if not t.get_visible() or not text.strip():
            continue
        box = t.get_window_extent(renderer)
        if not _inside(box, fig):
            short = text if len(text) <= 40 else text[:37] + "..."
            out.append(f"{where} {short!r} runs off the figure (its box "
                       f"{box.x0:.0f}..{box.x1:.0f} x {box.y0:.0f}..{box.y1:.0f} px, the "
                       f"figure's {fig.bbox.width:.0f} x {fig.bbox.height:.0f})")
    return out


def _ticklabels(axis: Axis) -> list[Text]:
    """The drawn tick labels of ``axis`` (ticks inside its view interval, with text)."""
    lo, hi = sorted(axis.get_view_interval())
    span = (hi - lo) * 1e-9
    out = []
    for ticks, locs in ((axis.get_major_ticks(), axis.get_majorticklocs()),
                        (axis.get_minor_ticks(), axis.get_minorticklocs())):
        for tick, loc in zip(ticks, locs):
            if not lo - span <= loc <= hi + span:
                continue
            for lab in (tick.label1, tick.label2):
                if lab.get_visible() and lab.get_text().strip():
                    out.append(lab)
    return out


def axes_axes(ax: Axes) -> Iterator[tuple[str, Axis]]:
    yield "x", ax.xaxis
    yield "y", ax.yaxis
    if is_3d(ax):
        yield "z", ax.zaxis  # type: ignore[attr-defined]


def overlapping_ticks(axis: Axis, renderer: Any, pad: float = 1.0) -> list[tuple[str, str]]:
    """Pairs of tick labels of ``axis`` whose drawn boxes overlap (by more than ``pad``
    pixels each way); the figure must have been drawn with ``renderer``."""
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in _ticklabels(axis)]
    shrunk = [(s, Bbox.from_extents(b.x0 + pad, b.y0 + pad, b.x1 - pad, b.y1 - pad))
              for s, b in boxes if b.width > 2 * pad and b.height > 2 * pad]
    out = []
    for i in range(len(shrunk)):
        for j in range(i + 1, len(shrunk)):
            if shrunk[i][1].overlaps(shrunk[j][1]):
                out.append((shrunk[i][0], shrunk[j][0]))
    return out


def renderer_of(fig: Figure) -> Any:
    """Lay ``fig`` out as a draw would (ticks, labels, constrained layout; no pixels) and
    return the Agg renderer that measures its text (boxes are known only once laid out)."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    return fig.canvas.get_renderer()  # type: ignore[attr-defined]


def _cover(values: np.ndarray, lo: float, hi: float, log: bool) -> float:
    v = values[np.isfinite(values) & (values >= lo) & (values <= hi)]
    if log:
        v, lo, hi = np.log10(v[v > 0]), np.log10(lo), np.log10(hi)
    if len(v) == 0 or hi <= lo:
        return 0.0
    return float((v.max() - v.min()) / (hi - lo))


def _points(ax: Axes) -> np.ndarray:
    """Every data point of ``ax`` (lines and scatters, data coordinates), reference lines'
    levels included (a drawn level is meant to be in view)."""
    pts = [_finite_points(ln) for ln in data_lines(ax)]
    for ln in reference_lines(ax):
        x, y = (np.asarray(v, dtype=float) for v in ln.get_data())
        tr = ln.get_transform()
        if tr == ax.get_yaxis_transform():  # axhline: y in data
            pts.append(np.column_stack([np.full(len(y), np.nan), y]))
        elif tr == ax.get_xaxis_transform():  # axvline: x in data
            pts.append(np.column_stack([x, np.full(len(x), np.nan)]))
    for c in data_collections(ax):
        if isinstance(c, PathCollection):
            pts.append(np.asarray(c.get_offsets(), dtype=float))
    return np.concatenate(pts) if pts else np.empty((0, 2))


def _fit_problems(ax: Axes, where: str) -> list[str]:
    pts = _points(ax)
    if not len(pts):
        return []
    out = []
    xlo, xhi = sorted(ax.get_xlim())
    ylo, yhi = sorted(ax.get_ylim())
    for k, (name, lo, hi, olo, ohi, log) in enumerate((
            ("x", xlo, xhi, ylo, yhi, ax.get_xscale() == "log"),
            ("y", ylo, yhi, xlo, xhi, ax.get_yscale() == "log"))):
        if (not ax.xaxis.get_visible() and name == "x") or (
                not ax.yaxis.get_visible() and name == "y"):
            continue
        v, other = pts[:, k], pts[:, 1 - k]
        inside = v[np.isnan(other) | ((other >= olo) & (other <= ohi))]
        cover = _cover(inside, lo, hi, log)
        if cover < MIN_COVER:
            out.append(f"{where}: its data cover {cover:.0%} of the {name} axis "
                       f"({lo:.3g} to {hi:.3g}): fit the axis to the data")
        fin = inside[np.isfinite(inside)]
        low = fin[fin - lo < 0.1 * (hi - lo)]
        pos = low[low > 0]
        if (not log and len(fin) and len(low) > 0.5 * len(fin) and len(pos) >= 5
                and pos.max() / pos.min() > 100):
            out.append(f"{where}: most points sit at the bottom of a linear {name} axis, "
                       f"spanning {np.log10(pos.max() / pos.min()):.1f} decades there: use a "
                       "log axis")
    return out


def problems(fig: Figure) -> list[str]:
    """Every problem of the module doc in ``fig``, as sentences naming the panel; an empty
    list for a figure fit to publish. Draws the figure (on Agg) to measure its text."""
    renderer = renderer_of(fig)
    labels, styles = _legend_entries(shown_legends(fig, renderer))
    out: list[str] = offfigure_texts(fig, renderer)
    letters: list[str] = []
    for ax in fig.axes:
        if not ax.get_visible() or ax.get_label() == "<colorbar>":
            continue
        where = f"panel {panel_name(ax)}"
        lines, colls = data_lines(ax), data_collections(ax)
        if not lines and not colls and not ax.images:
            out.append(f"{where}: empty (no data drawn)")
        for name, axis in axes_axes(ax):
            if axis.get_visible() and not axis.get_label_text().strip():
                out.append(f"{where}: the {name} axis has no label")
            for a, b in overlapping_ticks(axis, renderer) if axis.get_visible() else []:
                out.append(f"{where}: {name} tick labels {a!r} and {b!r} overlap")
        for art in [*lines, *reference_lines(ax), *colls]:
            lab = str(art.get_label() or "")
            if lab and not lab.startswith("_"):
                if lab not in labels:
                    out.append(f"{where}: {type(art).__name__} {lab!r} is in no legend")
                elif _style(art) not in labels[lab]:
                    out.append(f"{where}: {type(art).__name__} {lab!r} ({_style(art)}) does "
                               f"not look like its legend entry ({sorted(map(str, labels[lab]))})")
            elif _style(art) not in styles:
                out.append(f"{where}: an unlabelled {type(art).__name__} ({_style(art)}) "
                           "has no legend entry")
        if not is_3d(ax):
            out.extend(_fit_problems(ax, where))
        if is_twin(ax):
            continue
        texts = [ax.get_title(loc) for loc in ("left", "center", "right")]
        texts += [t.get_text() for t in ax.texts]
        found = [m.group(1) for t in texts if (m := LETTER.match(t))]
        if not found:
            out.append(f"{where}: no panel letter")
        letters.extend(found[:1])
    want = [chr(ord("a") + k) for k in range(len(letters))]
    if sorted(letters) != want:
        out.append(f"panel letters {sorted(letters)}: want {want} (each once, none skipped)")
    return out
