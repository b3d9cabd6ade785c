"""Figure 12.3 at the chapter's rates (lmpflow/figures/spliced.py, issue 28 item 4): the
stretches of a spliced series not simulated at its rate are the ones the figure marks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.patches import Rectangle

from lmpflow.figures import spliced as fs


def spliced_rows() -> pd.DataFrame:
    """100 samples over the window; fast pass at 20..39, a rate-drop transient at 60..64 and
    the fast pass again at the end (95..99): the rest at the target rate."""
    p = np.linspace(0.022, 0.026, 100)
    prov = np.array(["target"] * 100, dtype=object)
    prov[20:40] = "fast"
    prov[60:65] = "transient"
    prov[95:] = "fast"
    return pd.DataFrame({"p": p, "ek_ep": 1e-10 * (1 + p), "provenance": prov})


def marks(fig):
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == fs.NOT_TARGET]
    spans = [pt for ax in fig.axes for pt in ax.patches if pt.get_gid() == fs.NOT_TARGET]
    return lines, spans


def test_marked_stretches_are_the_provenance(tmp_path):
    rows = spliced_rows()
    p = rows["p"].to_numpy()
    mr = fs.series_spliced(rows, 1e-4, 1e-7, 1e-6)
    full = fs.series_full(rows, 1e-4, 1e-6)
    fig = fs.draw([full, mr], missing={1e-8: "11 h", 1e-9: "113 h"})
    lines, spans = marks(fig)
    # by construction: [20, 40), [60, 65), [95, 100): each from its first sample to the next
    # target sample (the last sample at the end)
    want = np.array([(p[20], p[40]), (p[60], p[65]), (p[95], p[99])])
    assert np.allclose(fs.not_target_spans(mr), want, rtol=0, atol=1e-15)
    got_lines = sorted((float(ln.get_xdata().min()), float(ln.get_xdata().max()))
                       for ln in lines)
    assert np.allclose(got_lines, want, rtol=0, atol=1e-15)
    got_spans = []
    for sp in spans:
        x = sp.get_x() if isinstance(sp, Rectangle) else sp.get_xy()[:, 0].min()
        w = sp.get_width() if isinstance(sp, Rectangle) else np.ptp(sp.get_xy()[:, 0])
        got_spans.append((float(x), float(x + w)))
    assert np.allclose(sorted(got_spans), want, rtol=0, atol=1e-15)
    # the target samples are drawn solid, each once, in the target's colour
    solid = [ln for ln in fig.axes[0].get_lines()
             if ln.get_gid() != fs.NOT_TARGET and ln.get_color() == fs.colour(1e-7, [1e-6])]
    n_solid = sum(len(ln.get_xdata()) for ln in solid)
    assert n_solid == int((rows["provenance"] == "target").sum())
    # the legend names the marks, the note the rates not reached
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any("not simulated at the curve's rate" in t for t in texts)
    assert "113 h" in fig.get_suptitle() and "10^{-9}" in fig.get_suptitle()
    assert fs.figure([full, mr], tmp_path / "f.png").stat().st_size > 10_000


def test_a_full_window_has_no_marks_and_caption_colours():
    rows = spliced_rows().assign(provenance="target")
    fig = fs.draw([fs.series_full(rows, 0.1, r) for r in (1e-5, 1e-6)])
    assert marks(fig) == ([], [])
    assert fs.colour(1e-6, [1e-5, 1e-6]) == "tab:red"
    assert fs.colour(1e-7, [1e-7]) == "tab:grey"
    assert fs.colour(1e-5, [1e-5, 1e-6]) == "tab:brown"  # after the chapter's four
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert not any("not simulated" in t for t in texts)


def test_bad_series_are_refused():
    with pytest.raises(ValueError, match="provenance"):
        fs.series_spliced(pd.DataFrame({"p": [0.1], "ek_ep": [1.0]}), 1.0, 1e-7, 1e-6)
    with pytest.raises(ValueError, match="differ in length"):
        fs.RateSeries(1.0, 1e-6, np.zeros(3), np.zeros(2), np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="no series"):
        fs.draw([])
