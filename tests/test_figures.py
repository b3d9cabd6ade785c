"""Figures fit to publish (issue 31 item 3): every chapter figure and a run's overview, drawn
from synthetic studies shaped like the shipped ones (their axes read from inputs/sweeps) and
from a real tiny LAMMPS run, pass :func:`lmpflow.figures.check.problems`; each check is shown
to fail on a deliberately broken figure; numbers follow their uncertainty.

The synthetic runs go through the real transition detector (their baseline and events are
detected, not drawn by hand); Figure 12.2 (c, d) and the overview read a real run's HDF5
file (gas, load to p = 2e-3, a branch from its checkpoint, window to 6e-3: ~8 s).
"""

from __future__ import annotations

import itertools
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure
from matplotlib.ticker import MultipleLocator, ScalarFormatter

from lmpflow.figures import chapter, check, style
from lmpflow.figures.format import (
    plain_number,
    run_name,
    run_names,
    tex_number,
    value_error,
)
from lmpflow.figures.overview import plot_run
from lmpflow.io.tables import plus_minus
from lmpflow.model import config
from lmpflow.post.analysis import RunAnalysis, analyse_run
from lmpflow.post.transitions import Detector, detect
from lmpflow.simulate import runner
from lmpflow.studies import sweep

PARAM_OF = {"material.mu": "mu", "stages.window.strain_rate": "strain_rate",
            "material.kt_over_kn": "kt_over_kn", "material.gamma_n": "gamma_n",
            "material.gammat_over_gamman": "gammat_over_gamman"}
DEFAULTS = {"mu": 0.1, "strain_rate": 1e-5, "kt_over_kn": 0.2857, "gamma_n": 1000.0,
            "gammat_over_gamman": 0.2, "n": 500}


# -- runs -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def real_run(tmp_path_factory) -> Path:
    """N = 200: gas, load to p = 2e-3, checkpoint, restart branch, window to 6e-3, relax."""
    out = tmp_path_factory.mktemp("figures") / "run"
    raw = {"name": "small", "particles": {"n": 200, "seed": 5},
           "output": {"sample_every": 250, "contacts_every": 500, "dump_every": 500},
           "stages": [{"type": "generate", "phi": 0.3, "velocity": 0.01},
                      {"type": "compress", "name": "gas", "strain_rate": 1e-2,
                       "until_phi": 0.55},
                      {"type": "compress", "name": "load", "strain_rate": 2e-3,
                       "until_p": 2e-3},
                      {"type": "checkpoint", "name": "pz"},
                      {"type": "restart", "name": "branch", "checkpoint": "pz"},
                      {"type": "compress", "name": "window", "strain_rate": 2e-4,
                       "until_p": 6e-3},
                      {"type": "relax", "name": "rest", "max_steps": 2000}]}
    runner.run(config.from_dict(raw), out, progress=False)
    return out


@pytest.fixture(scope="module")
def real(real_run) -> RunAnalysis:
    return analyse_run(real_run)


@pytest.fixture(scope="module")
def scene():
    return config.load("default")


def synthetic(scene, p_z: float = 0.022, width: float = 0.004, n: int = 400,
              **params: float) -> RunAnalysis:
    """A run's analysis from a made-up loading branch and window: p ~ (phi - phi_J) above a
    gas pressure, E_k/E_p a rate^2 baseline with lognormal noise and events (a jump by 100
    decaying over 5e-5 in p, undershooting for small mu), fewer events for larger mu; the
    baseline and events are the real detector's."""
    par = {**DEFAULTS, **params}
    mu, rate = par["mu"], par["strain_rate"]
    seed = int(1e6 * mu + 1e3 * math.log10(rate) + par["kt_over_kn"] * 97 + par["gamma_n"]
               + 13 * par["gammat_over_gamman"]) % 2**31
    rng = np.random.default_rng(seed)
    phi_j = 0.64 - 0.045 * math.log10(1 + 10 * mu)
    phi = np.linspace(0.3, 0.72, 300)
    p = np.where(phi > phi_j, 0.55 * (phi - phi_j), 0.0) + 1e-7 * np.exp(8 * (phi - 0.3))
    z = np.where(phi > phi_j, 6 - 2 * min(mu, 1) + 9 * np.sqrt(np.clip(phi - phi_j, 0, None)),
                 0.0)
    ek = 1e2 * np.exp(-(phi - 0.3) / 0.03) + 1e-6 * rng.lognormal(0, 0.3, len(phi))
    loading = pd.DataFrame({"phi": phi, "p": p, "ek_ep": ek, "z_star": z, "z": z})
    pw = np.linspace(p_z, p_z + width, n)
    base = 1e4 * rate**2 * (1 + 20 * (pw - p_z)) * rng.lognormal(0, 0.08, n)
    ek_w = base.copy()
    onsets = rng.uniform(p_z + 0.1 * width, p_z + 0.9 * width, max(1, int(4 / (1 + 5 * mu))))
    for p0 in onsets:
        after = pw >= p0
        decay = np.exp(-(pw - p0) / (0.012 * width))
        ek_w[after] *= 1 + 100 * decay[after]
        if mu < 0.5:  # an undershoot after the decay
            dip = np.exp(-(((pw - p0) / width - 0.08) / 0.02) ** 2)
            ek_w *= 1 - 0.9 * dip
    time = (pw - p_z) / (rate * 10)
    step = np.arange(n) * 100
    window = pd.DataFrame({"p": pw, "ek_ep": ek_w, "z_star": 6 - mu + 30 * (pw - p_z),
                           "branch": 1, "time": time, "step": step, "stage": 7})
    tr = detect(window["ek_ep"].to_numpy(), time, pw, Detector(), step=step)
    snaps = window.iloc[::10]
    net = pd.DataFrame({"step": snaps["step"].to_numpy(), "p": snaps["p"].to_numpy(),
                        "branch": 1, "gained": rng.poisson(3, len(snaps)),
                        "lost": rng.poisson(3, len(snaps)),
                        "z_star": snaps["z_star"].to_numpy()})
    label = "syn-" + "-".join(f"{k}{v:g}" for k, v in par.items())
    summary = {"p_z": p_z, "phi_J": phi_j, "phi_J_err": 4e-4,
               "events_window": tr.n_events}
    return RunAnalysis(Path(label), scene, {k: float(v) for k, v in par.items()}, loading,
                       window, tr, net, summary, tr.events)


def study(scene, name: str, **kw: float) -> list[RunAnalysis]:
    """Synthetic runs on the grid of the shipped study behind figure ``name``."""
    axes = {PARAM_OF[k]: v for k, v in sweep.load_spec(chapter.STUDY[name]).axes.items()
            if k in PARAM_OF}
    return [synthetic(scene, **kw, **dict(zip(axes, vals)))
            for vals in itertools.product(*axes.values())]


def _spy(mp: pytest.MonkeyPatch) -> dict[str, Figure]:
    """Record the figures drawn, by file name (Figure.savefig still writes them)."""
    figs: dict[str, Figure] = {}
    save = Figure.savefig

    def spy(fig, path, *args, **kwargs):
        figs[Path(str(path)).name.split(".")[0]] = fig
        return save(fig, path, *args, **kwargs)

    mp.setattr(Figure, "savefig", spy)
    return figs


@pytest.fixture
def drawn(monkeypatch) -> dict[str, Figure]:
    return _spy(monkeypatch)


def draw(name: str, analyses, tmp_path: Path, drawn: dict[str, Figure]) -> Figure:
    chapter.draw(name, analyses, tmp_path / f"{name}.png")
    assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    return drawn[name]


@pytest.fixture(scope="module")
def study_figures(scene, tmp_path_factory) -> dict[str, Figure]:
    """Each chapter figure but 12.2 of a synthetic study on its shipped grid, drawn once."""
    out = tmp_path_factory.mktemp("study")
    with pytest.MonkeyPatch.context() as mp:
        figs = _spy(mp)
        for name in ("fig12_1", "fig12_3", "fig12_4", "fig12_5", "fig12_6"):
            draw(name, study(scene, name), out, figs)
    return figs


def copy(fig: Figure) -> Figure:
    """A copy of a drawn figure to break (pickled and back: no redraw from the data)."""
    return pickle.loads(pickle.dumps(fig))


def letters(fig: Figure) -> list[str]:
    return sorted(m.group(1) for ax in fig.axes if not check.is_twin(ax)
                  if (m := check.LETTER.match(ax.get_title())))


# -- every figure passes every check ---------------------------------------------------------

@pytest.mark.parametrize("name", ["fig12_1", "fig12_3", "fig12_4", "fig12_5", "fig12_6"])
def test_each_chapter_figure_of_a_study_sized_set_passes_the_checks(study_figures, name):
    fig = study_figures[name]
    assert check.problems(fig) == []
    mus = set(sweep.load_spec(chapter.STUDY[name]).axes["material.mu"])
    panels = [ax for ax in fig.axes if not check.is_twin(ax)]
    assert len(panels) == (4 if name == "fig12_1" else len(mus) * (2 if name == "fig12_5" else 1))
    assert letters(fig) == [chr(ord("a") + k) for k in range(len(panels))]


@pytest.mark.parametrize("p_z, width", [(0.022, 0.004), (2e-3, 1.5e-3)],
                         ids=["chapter window", "scaled window"])
def test_window_panels_span_the_windows_reached(scene, p_z, width, tmp_path, drawn):
    """Before: the x axis was p_z ... p_z + 0.004 whatever the runs reached, so a scaled
    window filled part of it."""
    runs = [synthetic(scene, p_z, width, mu=mu, strain_rate=r)
            for mu in (1e-4, 1.0) for r in (1e-4, 1e-6)]
    fig = draw("fig12_3", runs, tmp_path, drawn)
    assert check.problems(fig) == []
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        assert lo <= p_z and hi >= p_z + width and (hi - lo) < 1.05 * width


def test_figure_12_2_with_a_real_run_passes_the_checks(scene, real, tmp_path, drawn):
    """(a, b) two synthetic frictions and the real run (mu = 0.1, the event run of (c, d):
    its contact snapshots and positions from its HDF5 file)."""
    top = float(real.window["p"].max())
    p_z = float(real.summary["p_z"])
    runs = [synthetic(scene, p_z, top - p_z, mu=1e-4), real, synthetic(scene, p_z, top - p_z,
                                                                       mu=1.0)]
    fig = draw("fig12_2", runs, tmp_path, drawn)
    assert check.problems(fig) == []
    ax_c = fig.axes[2]
    assert ax_c.get_title().startswith("(c)") and "0.1" in ax_c.get_title()
    legend_text = {t.get_text() for t in ax_c.get_legend().get_texts()}
    assert {"gained (GC)", "lost (LC)", "$C$ (right axis)", "frames A, B"} <= legend_text
    d = fig.axes[3]
    assert check.is_3d(d) and len(check.data_collections(d)) >= 2


def test_the_overview_of_a_real_run_passes_the_checks(real_run, tmp_path, drawn):
    out = plot_run(real_run, tmp_path / "overview.png")
    assert out.exists()
    fig = drawn["overview"]
    assert check.problems(fig) == []
    assert letters(fig) == ["a", "b", "c", "d"]
    title = fig.get_suptitle()
    assert title.startswith("μ = 0.1, ε̇ = 2×10⁻⁴, N = 200: run run")  # parameters first
    assert not re.match(r"^\d+\.\d+\.\d+ scene", title)  # before: "0.2.0 scene: default"


def test_legends_write_powers_of_ten(study_figures):
    """Before: "ε̇ = 1e-03"; now 10^{-3} in TeX."""
    fig = study_figures["fig12_3"]
    texts = [t.get_text() for leg in check.legends(fig) for t in leg.get_texts()]
    rates = [t for t in texts if "varepsilon" in t]
    assert sorted(rates) == sorted(rf"$\dot\varepsilon_v = 10^{{{k}}}$" for k in (-3, -4, -5, -6))
    assert not [t for t in texts if re.search(r"\de[-+]?\d", t)]
    assert {"detected baseline", "counted event (peak)", "undershoot below baseline"} <= set(texts)


def test_the_report_names_runs_by_their_parameters(real, tmp_path):
    paths = chapter.write_report([real], tmp_path / "rep")
    assert {p.name for p in paths} >= {f"fig12_{k}.png" for k in range(1, 7)}
    counts = pd.read_csv(tmp_path / "rep" / "events_per_window.csv")
    assert list(counts.columns) == ["p_lo", "p_hi", "μ = 0.1"]
    md = (tmp_path / "rep" / "table12_2.md").read_text()
    assert "± 0.0000" not in md and "0.00 ± 0.00" not in md


# -- each check fails on a broken figure ----------------------------------------------------

@pytest.fixture(scope="module")
def clean(study_figures) -> dict[str, bytes]:
    """Figures 12.1 and 12.3 pickled once, each copy checked clean once: the mutations
    below start from a copy that passes (copies of one pickle are identical)."""
    out = {}
    for name in ("fig12_1", "fig12_3"):
        out[name] = pickle.dumps(study_figures[name])
        assert check.problems(pickle.loads(out[name])) == []
    return out


@pytest.fixture
def fig12_1(clean) -> Figure:
    return pickle.loads(clean["fig12_1"])


@pytest.fixture
def fig12_3(clean) -> Figure:
    return pickle.loads(clean["fig12_3"])


def _found(fig: Figure, pattern: str) -> list[str]:
    return [p for p in check.problems(fig) if re.search(pattern, p)]


def test_an_empty_panel_fails(fig12_1):
    """Before: Fig. 12.1(c) drew nothing (no phi_J) but its legend."""
    ax = fig12_1.axes[2]
    for line in list(ax.get_lines()):
        line.remove()
    assert _found(fig12_1, r"panel '\(c\) scaled pressure': empty")


def test_a_missing_axis_label_fails(fig12_1):
    fig12_1.axes[3].set_ylabel("")
    assert _found(fig12_1, r"'\(d\) coordination number': the y axis has no label")


def test_a_labelled_line_missing_from_the_legends_fails(fig12_1):
    fig12_1.axes[1].get_legend().remove()
    found = _found(fig12_1, r"'\(b\) energy ratio': Line2D '.*' is in no legend")
    assert any("criterion" in p for p in found)


def test_an_invisible_legend_explains_nothing(fig12_1):
    """Before: entries were matched by label text whether their legend was shown or not."""
    fig12_1.axes[1].get_legend().set_visible(False)
    found = _found(fig12_1, r"'\(b\) energy ratio': Line2D '.*' is in no legend")
    assert any("criterion" in p for p in found)


@pytest.mark.filterwarnings("ignore:constrained_layout not applied")  # cannot fit: meant
def test_a_legend_off_the_figure_explains_nothing(fig12_1):
    """Before: a legend five axes-widths right of its panel (not in the image) passed."""
    leg = fig12_1.axes[1].get_legend()
    leg.set_bbox_to_anchor((5.0, 0.5), transform=fig12_1.axes[1].transAxes)
    assert _found(fig12_1, r"'\(b\) energy ratio': Line2D '.*criterion.*' is in no legend")
    assert _found(fig12_1, r"a legend entry '.*' runs off the figure")


def test_a_label_running_off_the_figure_fails(fig12_1):
    """Before: a y label longer than the figure is tall passed (cut off in the image)."""
    fig12_1.axes[3].set_ylabel("coordination number " * 12)
    assert _found(fig12_1, r"'\(d\) coordination number': the y label 'coordination .*' "
                           r"runs off the figure")


@pytest.mark.filterwarnings("ignore:constrained_layout not applied")  # cannot fit: meant
def test_a_title_pushed_off_the_figure_fails(fig12_3):
    ax = fig12_3.axes[0]
    ax.set_title(ax.get_title(), y=3.0)
    assert _found(fig12_3, r"'\(a\) .*': the title '\(a\) .*' runs off the figure")


def test_a_line_that_no_longer_looks_like_its_entry_fails(fig12_3):
    """Before: a line recoloured after legend() still matched its entry by label."""
    line = next(ln for ln in check.data_lines(fig12_3.axes[0])
                if not str(ln.get_label()).startswith("_"))
    line.set_color("#123456")
    found = _found(fig12_3, r"'\(a\) .*': Line2D '.*' \(\('line', '.*', '#123456'.*\) does "
                            r"not look like its legend entry")
    assert len(found) == 1


@pytest.mark.filterwarnings("ignore:constrained_layout not applied")  # cannot fit: meant
def test_the_text_and_legend_checks_on_a_figure_of_their_own():
    """Independent of the chapter code: one panel with a legend passes; hiding or moving
    the legend, a long label, a recoloured line or marker each fail."""
    def base() -> tuple[Figure, object]:
        fig = style.new_figure(4.0, 3.0)
        ax = fig.subplots()
        x = np.linspace(1, 10, 50)
        ax.plot(x, x**2, "-o", color="C0", label="data")
        ax.set(xlabel="x", ylabel="y", title="(a) panel")
        ax.legend()
        return fig, ax

    fig, _ = base()
    assert check.problems(fig) == []
    broken = {"hidden": lambda ax: ax.get_legend().set_visible(False),
              "moved": lambda ax: ax.get_legend().set_bbox_to_anchor(
                  (5.0, 0.5), transform=ax.transAxes),
              "label": lambda ax: ax.set_ylabel("y " * 200),
              "colour": lambda ax: ax.lines[0].set_color("C3"),
              "style": lambda ax: ax.lines[0].set_linestyle("--"),
              "marker": lambda ax: ax.lines[0].set_marker("s")}
    want = {"hidden": "is in no legend", "moved": "is in no legend",
            "label": "the y label 'y y y .*' runs off", "colour": "#d62728.* does not look",
            "style": "'--'.* does not look", "marker": "'s'.* does not look"}
    for name, breaks in broken.items():
        fig, ax = base()
        breaks(ax)
        assert _found(fig, want[name]), (name, check.problems(fig))


def test_an_unlabelled_baseline_without_a_legend_entry_fails(fig12_3):
    """Before: the dashed baseline had no legend entry."""
    fig12_3.legends[0].remove()
    assert _found(fig12_3, r"an unlabelled Line2D \(\('line', '--', '#000000'")
    assert _found(fig12_3, r"Line2D '.*varepsilon_v = 10\^\{-6\}\$' is in no legend")


def test_overlapping_tick_labels_fail(fig12_3):
    """Before (docs/fig12_3.png): ticks every 0.00025 on a 4.6-inch panel, "0.00200.0025"."""
    ax = fig12_3.axes[0]
    ax.xaxis.set_major_locator(MultipleLocator(0.00025))
    ax.xaxis.set_major_formatter(ScalarFormatter(useOffset=False))
    found = _found(fig12_3, r"x tick labels '0\.02\d+' and '0\.02\d+' overlap")
    assert found and all("(a)" in p for p in found)


def test_a_missing_panel_letter_fails(fig12_1):
    fig12_1.axes[1].set_title("energy ratio")
    assert _found(fig12_1, r"'energy ratio': no panel letter")
    assert _found(fig12_1, r"panel letters \['a', 'c', 'd'\]: want \['a', 'b', 'c'\]")


def test_a_repeated_panel_letter_fails(fig12_1):
    fig12_1.axes[1].set_title("(a) energy ratio")
    assert _found(fig12_1, r"panel letters \['a', 'a', 'c', 'd'\]")


def test_an_axis_not_fitted_to_the_data_fails(fig12_3):
    """Before: a scaled window on the fixed p_z ... p_z + 0.004 axis."""
    ax = fig12_3.axes[1]
    lo, hi = ax.get_xlim()
    ax.set_xlim(lo, lo + 2.5 * (hi - lo))
    assert _found(fig12_3, r"'\(b\) .*': its data cover \d+% of the x axis")


def test_decades_on_a_linear_axis_fail(fig12_1):
    """Before: Fig. 12.1(a) had a linear p axis; below jamming everything sat at zero."""
    fig12_1.axes[0].set_yscale("linear")
    fig12_1.axes[0].autoscale(axis="y")
    assert _found(fig12_1, r"'\(a\) pressure': most points sit at the bottom of a linear y axis")


def test_the_tick_check_measures_drawn_text():
    """Independent of the figure code: five long labels on a one-inch axis overlap, two do
    not; fit_ticks thins the first until none does."""
    fig = style.new_figure(1.5, 1.5)
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_xticks([0, 0.25, 0.5, 0.75, 1.0], ["0.00000"] * 5)
    r = check.renderer_of(fig)
    assert len(check.overlapping_ticks(ax.xaxis, r)) >= 4
    ax.set_xticks([0, 1.0], ["0.00000"] * 2)
    assert check.overlapping_ticks(ax.xaxis, check.renderer_of(fig)) == []
    ax.set_xlim(0.0220, 0.0260)
    ax.xaxis.set_major_locator(MultipleLocator(0.00025))
    ax.xaxis.set_major_formatter(ScalarFormatter(useOffset=False))
    assert check.overlapping_ticks(ax.xaxis, check.renderer_of(fig))
    style.fit_ticks(fig)
    assert check.overlapping_ticks(ax.xaxis, check.renderer_of(fig)) == []
    assert len(ax.get_xticks()) >= 2


# -- numbers and names ----------------------------------------------------------------------

@pytest.mark.parametrize("value, err, flag, shown, tex", [
    (0.6602, 0.0004, "", "0.6602 ± 0.0004", r"$0.6602 \pm 0.0004$"),
    (5.55, 0.21, "", "5.55 ± 0.21", r"$5.55 \pm 0.21$"),
    (1.2e-13, 3e-15, "", "(1.20 ± 0.03)e-13", r"$(1.20 \pm 0.03)\times10^{-13}$"),
    (1.234e-13, 1.1e-14, "", "(1.23 ± 0.11)e-13", r"$(1.23 \pm 0.11)\times10^{-13}$"),
    (2e-13, 3e-12, "", "(0 ± 3)e-12", r"$(0 \pm 3)\times10^{-12}$"),
    (1.5e7, 2.3e5, "", "(1.500 ± 0.023)e7", r"$(1.500 \pm 0.023)\times10^{7}$"),
    (0.7051, 3e-6, "", "0.705100 ± 0.000003", r"$0.705100 \pm 0.000003$"),
    (5.31e-7, None, "", "5.310e-7", r"$5.310\times10^{-7}$"),
    (0.0, 0.0, "failed: fewer than 2 windows", "– (failed: fewer than 2 windows)",
     "– (failed: fewer than 2 windows)"),
    (3e-9, 0.0, "failed: no fit", "– (failed: no fit)", "– (failed: no fit)"),
    (None, None, "", "–", "–"),
])
def test_numbers_follow_their_uncertainty(value, err, flag, shown, tex):
    assert value_error(value, err, 4, flag) == shown
    assert value_error(value, err, 4, flag, tex=True) == tex


@pytest.mark.parametrize("value, err", [(0.6613, 0.0003), (4.59, 1.09), (0.6314, 0.00046),
                                        (3.58, 0.26), (0.7051, 3e-6), (1234.5, 250.0),
                                        (12.3, 1e-12), (0.6613, 0.00096)])
def test_inside_the_fixed_range_it_is_the_tables_rule(value, err):
    assert value_error(value, err, 4) == plus_minus(value, err, 4)


def _parse(text: str) -> tuple[float, float]:
    """(value, error) of a value_error text: "v ± e" or "(m ± e)eP"."""
    m = re.fullmatch(r"\((-?[\d.]+) ± ([\d.]+)\)e(-?\d+)", text)
    if m:
        power = 10.0 ** int(m.group(3))
        return float(m.group(1)) * power, float(m.group(2)) * power
    v, e = text.split(" ± ")
    return float(v), float(e)


@settings(max_examples=300, deadline=None)
@given(st.floats(-6, 7), st.floats(-3, 0.5), st.booleans())
def test_a_shown_value_is_its_value_to_its_errors_precision(log_value, rel_log_err, negative):
    """Any value and error: the error keeps one significant digit (two when it starts with 1
    or 2), never shown as zero; the value is rounded to the same decimal (decided here from
    the error alone, not by the formatter's code)."""
    value = (-1 if negative else 1) * 10.0**log_value
    err = abs(value) * 10.0**rel_log_err
    v, e = _parse(value_error(value, err))
    two = float(f"{err:.1e}")  # the error to two significant digits decides the first one
    lead = f"{two:.1e}"[0]
    decimals = -math.floor(math.log10(two)) + (1 if lead in "12" else 0)
    unit = 10.0**-decimals
    assert e > 0
    assert abs(e - err) <= 0.5 * unit * (1 + 1e-6)
    assert abs(v - value) <= 0.5 * unit * (1 + 1e-6)
    assert round(e / unit) in (range(10, 30) if lead in "12" else range(1, 11))  # 9.6: 10


@pytest.mark.parametrize("x, power, tex, plain", [
    (1e-3, True, "10^{-3}", "10⁻³"), (1e-6, False, "10^{-6}", "10⁻⁶"),
    (2e-4, True, r"2\times10^{-4}", "2×10⁻⁴"), (0.1, False, "0.1", "0.1"),
    (0.0001, False, "0.0001", "0.0001"), (10000.0, False, "10000", "10000"),
    (0.0, True, "0", "0")])
def test_legend_numbers(x, power, tex, plain):
    assert tex_number(x, power) == tex
    assert plain_number(x, power) == plain


def test_runs_are_named_by_the_parameters_that_differ():
    runs = [{"mu": 0.1, "strain_rate": r, "n": 500} for r in (1e-3, 1e-6)]
    assert run_names(runs) == ["ε̇ = 10⁻³", "ε̇ = 10⁻⁶"]
    assert run_name(runs[1]) == "μ = 0.1, ε̇ = 10⁻⁶"
    assert run_name(runs[1], tex=True) == r"$\mu = 0.1$, $\dot\varepsilon_v = 10^{-6}$"
    same = [{"mu": 0.1}, {"mu": 0.1}]
    assert run_names(same, ["ab12", "cd34"]) == ["μ = 0.1 (ab12)", "μ = 0.1 (cd34)"]
    with pytest.raises(KeyError, match="run parameter 'gamma': unknown; allowed"):
        run_name(runs[0], ("gamma",))


def test_a_flagged_value_without_an_error_is_a_dash_with_the_runs_reason():
    """Before: the friction study's mu = 0 row printed C_J as "0.00" (its estimator had no
    flag of its own; the run's flag said why)."""
    row = pd.Series({"C_J": 0.0, "C_J_err": 0.0, "C_J_estimator": "C_J_at_phi",
                     "C_J_at_phi_flag": "", "flags": "impossible: phi_J = 0.7; "
                     "C_J = 0.00 below the frictionless isostatic 6"})
    flag = chapter.cell_flag(row, "C_J")
    assert flag == "C_J = 0.00 below the frictionless isostatic 6"
    assert value_error(row["C_J"], row["C_J_err"], 2, flag) == f"– ({flag})"


def test_a_parameter_figure_of_runs_that_do_not_vary_it_says_so(scene, tmp_path, drawn):
    """Figure 12.4 of runs that all have k_t/k_n = 0.2 and differ in the window's rate (the
    tiny sweep): each curve names its rate, the figure says that k_t does not vary, and it
    passes the checks (a new user's trial found two curves labelled alike)."""
    runs = [synthetic(scene, mu=mu, strain_rate=r) for mu in (0.1, 1.0) for r in (1e-3, 3e-4)]
    fig = draw("fig12_4", runs, tmp_path, drawn)
    labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert sum("varepsilon" in lab and "k_t/k_n = 0.2" in lab for lab in labels) == 2
    assert "is the same in every run: these runs vary" in fig.get_suptitle()
    assert check.problems(fig) == []


def test_save_replaces_a_figure_whole_or_not_at_all(tmp_path, monkeypatch):
    """style.save renders into a temporary folder and renames the file into place: no
    temporary is left, and a save that fails midway leaves the earlier figure as it was."""
    from lmpflow.figures import style

    path = tmp_path / "f.png"
    style.save(style.new_figure(3, 2), path)
    first = path.read_bytes()
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and [p.name for p in tmp_path.iterdir()] == ["f.png"]

    def broken(fig, target, *args, **kwargs):
        Path(target).write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        style.save(style.new_figure(3, 2), path)
    assert path.read_bytes() == first and [p.name for p in tmp_path.iterdir()] == ["f.png"]
