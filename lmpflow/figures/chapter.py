"""Figures and tables in the chapter's layouts, from one or more analysed runs.

* ``fig12_1.png``: (a) p, (b) E_k/E_p, (d) C against phi on the loading branch, one curve per
  mu; (c) the scaled pressure p phi_J/(C phi) against -eps_v = ln(phi/phi_J), with phi_J by
  the energy criterion, or extrapolated (p -> 0) where the run never met it.
* ``fig12_2.png``: (a) E_k/E_p and (b) C against p in the window, one curve per mu;
  (c) contacts gained (GC, red) and lost (LC, blue) between snapshots on top of C (violet),
  frames A and B around the largest event; (d) the particles that gained (red) and lost
  (blue) contacts between A and B, in 3-D.
* ``fig12_3.png`` … ``fig12_6.png``: E_k/E_p against p in the window, one panel per mu, one
  curve per value of strain rate, k_t/k_n, gamma_n (with zoom-ins on the largest event) and
  gamma_t/gamma_n, coloured in the captions' order: red, grey, blue, green, brown, orange.
* ``table12_2.csv`` / ``.md``: mu, phi_J, C_J, phi_z, E_k/E_p at p_z, events in the window.
* ``events.csv`` (every event of every run: its folder ``run`` and its ``name`` by its
  parameters) and ``events_per_window.csv`` (event counts in 8 pressure bins of the window,
  one column per run, named by the parameters that differ between the runs).

The tables are ``.parquet`` instead of ``.csv`` with ``fmt="parquet"`` (the Markdown stays).

In every E_k/E_p panel the detected baseline is drawn dashed, event peaks are marked with a
triangle and undershoots are shaded, so that a reader sees what the detector counted; the
legend has an entry for each. Window panels span the pressures the windows reached (from
p_z), with their E_k/E_p range fitted to that span; every panel has its letter, the ticks of
an axis never collide (:func:`lmpflow.figures.style.fit_ticks`), numbers in labels follow
their uncertainty (:mod:`lmpflow.figures.format`), and :mod:`lmpflow.figures.check` lists what
a drawn figure still lacks (logged when it is saved).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from lmpflow.figures import style
from lmpflow.figures.format import (
    PARAMETER_SYMBOLS,
    POWER_KEYS,
    run_name,
    run_names,
    tex_number,
    value_error,
    varying_keys,
)
from lmpflow.io.export import changed_positions
from lmpflow.io.folder import RunFolder
from lmpflow.io.output import cached_file, code_version, fingerprint, staged_folder, stamps
from lmpflow.io.tables import write_table as write_tables
from lmpflow.post.analysis import WINDOW_WIDTH, RunAnalysis, prepared_from, table
from lmpflow.post.jamming import scaled_pressure, strain
from lmpflow.post.transitions import counted, counts_per_window, largest

CAPTION_COLOURS = ("tab:red", "tab:grey", "tab:blue", "tab:green", "tab:brown", "tab:orange",
                   "tab:purple", "tab:olive")
"""The chapter's captions list their curves in this order of colours."""
MU_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")
VIOLET = "darkviolet"

#: figure -> (parameter key, legend label format: ``fmt.format(tex_number(value))``)
PARAMETER_FIGURES = {
    "fig12_3": ("strain_rate", r"$\dot\varepsilon_v = {}$"),
    "fig12_4": ("kt_over_kn", r"$k_t/k_n = {}$"),
    "fig12_5": ("gamma_n", r"$\gamma_n = {}$"),
    "fig12_6": ("gammat_over_gamman", r"$\gamma_t/\gamma_n = {}$"),
}


FIGURE_NAMES = ("fig12_1", "fig12_2", "fig12_3", "fig12_4", "fig12_5", "fig12_6")
#: The shipped study (``inputs/sweeps``) behind each chapter figure and table.
STUDY = {"fig12_1": "friction", "fig12_2": "friction", "fig12_3": "strain_rate",
         "fig12_4": "kt", "fig12_5": "gamma_n", "fig12_6": "gamma_t", "table12_2": "friction"}


def _mus(analyses: Sequence[RunAnalysis]) -> list[float]:
    return sorted({a.params["mu"] for a in analyses})


def _mu_colour(mus: list[float], mu: float) -> str:
    return MU_COLOURS[mus.index(mu) % len(MU_COLOURS)]


def _mu_label(mu: float) -> str:
    return rf"$\mu = {tex_number(mu)}$"


def _value_label(key: str, fmt: str, value: float) -> str:
    return fmt.format(tex_number(value, key in POWER_KEYS))


def draw_ek_ep(ax: Axes, a: RunAnalysis, colour: str, label: str,
               x: str = "p", annotate: bool = True, ls: Any = "-") -> None:
    """E_k/E_p of the window against ``x`` with baseline, event peaks and undershoots (their
    artists carry the gid "baseline", "event", "undershoot": :func:`style.proxies` gives
    their legend entries)."""
    w = a.window
    if w.empty:
        return
    xs = w[x].to_numpy()
    ax.plot(xs, w["ek_ep"], ls=ls, lw=0.9, color=colour, label=label)
    if not annotate:
        return
    ax.plot(xs, a.transitions.baseline, gid="baseline", **style.BASELINE)
    peaks = [int(e["peak"]) for _, e in counted(a.events).iterrows()]
    if peaks:
        ax.plot(xs[peaks], w["ek_ep"].iloc[peaks], mfc=colour, gid="event", **style.EVENT)
    for _, e in counted(a.events).iterrows():
        if bool(e["undershoot"]):
            lo, hi = int(e["end"]), min(int(e["return_index"]), len(xs) - 1)
            ax.fill_between(xs[lo:hi + 1], w["ek_ep"].iloc[lo:hi + 1],
                            a.transitions.baseline[lo:hi + 1], color=colour, alpha=0.25, lw=0,
                            gid="undershoot")


def window_range(analyses: Sequence[RunAnalysis], p_z: float) -> tuple[float, float]:
    """The pressures the windows cover: from p_z (a branch's first samples may dip below it)
    to the highest pressure reached; p_z to p_z + 0.004 for runs without a window."""
    got = style.data_range([a.window["p"].to_numpy() for a in analyses if len(a.window)])
    if got is None or got[1] <= p_z:
        return p_z, p_z + WINDOW_WIDTH
    return max(p_z, got[0]), got[1]


def _window_axes(ax: Axes, p_range: tuple[float, float]) -> None:
    ax.set(xlabel="$p$", ylabel="$E_k/E_p$", yscale="log")
    style.set_range(ax, "x", *p_range, margin=0.01)
    style.fit_y_to_view(ax)


def _p_z(analyses: Sequence[RunAnalysis]) -> float:
    return float(analyses[0].summary["p_z"])


def _no_data(ax: Axes, why: str) -> None:
    """Say in an empty panel why it is empty (the figure checks still count it empty)."""
    text = getattr(ax, "text2D", ax.text)  # a 3-D panel's text() takes x, y, z
    text(0.5, 0.5, why, transform=ax.transAxes, ha="center", va="center", fontsize=9,
         wrap=True, gid="no-data")


def distinct_loadings(analyses: Sequence[RunAnalysis]) -> list[RunAnalysis]:
    """One run per loading branch: the branches of one prepared packing share its loading
    (:func:`lmpflow.post.analysis.prepared_from`), drawn once (the first run's phi_J)."""
    seen: dict[str, RunAnalysis] = {}
    for a in analyses:
        seen.setdefault(str(prepared_from(a.scene) or a.run_dir), a)
    return list(seen.values())


def loading_labels(loads: Sequence[RunAnalysis]) -> list[str]:
    """Each loading named by the parameters that differ between the loadings, the window's
    rate left out (a loading has none); by mu where nothing differs."""
    params = [{k: v for k, v in a.params.items() if k != "strain_rate"} for a in loads]
    keys = [k for k in ("mu", "kt_over_kn", "gamma_n", "gammat_over_gamman", "n")
            if len({p.get(k) for p in params}) > 1] or ["mu"]
    return [run_name(p, keys, tex=True) for p in params]


def figure_12_1(analyses: Sequence[RunAnalysis], path: Path) -> Path:
    """Figure 12.1 (a-d) from the loading branches (see module doc)."""
    mus = _mus(analyses)
    p_z = _p_z(analyses)
    fig = style.new_figure(10, 8)
    ax = fig.subplots(2, 2)
    drawn_c = False
    loads = distinct_loadings(analyses)
    labels = loading_labels(loads)
    for a, lab in zip(loads, labels):
        c = _mu_colour(mus, a.params["mu"])
        ld = a.loading
        ax[0, 0].plot(ld["phi"], ld["p"].where(ld["p"] > 0), "-", lw=1, color=c, label=lab)
        ax[0, 1].plot(ld["phi"], ld["ek_ep"], "-", lw=0.8, color=c, label=lab)
        ax[1, 1].plot(ld["phi"], ld["z_star"], "-", lw=1, color=c, label=lab)
        s = a.summary
        phi_j = s.get("phi_J")  # (c): the chosen estimator, where p -> 0
        if phi_j and 0 < phi_j < 1:
            above = ld[(ld["phi"] > phi_j) & (ld["z_star"] > 0) & (ld["p"] > 0)]
            if len(above) < 2:
                continue
            x = np.concatenate([[0.0], strain(above["phi"], phi_j)])
            y = np.concatenate([[0.0], scaled_pressure(above["p"], above["phi"],
                                                       above["z_star"], phi_j)])
            jam = value_error(phi_j, s.get("phi_J_err"), tex=True)
            ax[1, 0].plot(x, y, "-", lw=1, color=c, label=rf"{lab}, $\phi_J$ = {jam}")
            drawn_c = True
    lo, hi = window_range(analyses, p_z)
    ax[0, 0].axhline(lo, label=rf"window: $p = {tex_number(lo, lo < 1e-3)}$ to "
                     rf"${tex_number(float(f'{hi:.3g}'), hi < 1e-3)}$", **style.LEVEL)
    ax[0, 0].axhline(hi, **style.LEVEL)
    ax[0, 0].set(xlabel=r"$\phi$", ylabel="$p$", yscale="log", title="(a) pressure")
    ax[0, 1].axhline(1e-5, label=r"$E_k/E_p = 10^{-5}$ ($\phi_J$ criterion)",
                     **{**style.LEVEL, "ls": "--", "color": "grey"})
    ax[0, 1].set(xlabel=r"$\phi$", ylabel="$E_k/E_p$", yscale="log",
                 title="(b) energy ratio")
    ax[1, 0].set(xlabel=r"$-\varepsilon_v = \ln(\phi/\phi_J)$",
                 ylabel=r"$p\,\phi_J/(C\phi)$", title="(c) scaled pressure")
    if not drawn_c:
        _no_data(ax[1, 0], "no run has a jamming point $\\phi_J$ with loading data above it")
    ax[1, 1].set(xlabel=r"$\phi$", ylabel="$C$ (no rattlers)",
                 title="(d) coordination number")
    for a_ in ax.flat:
        style.legend(a_, loc="best")
    return style.save(fig, path)


def _event_run(analyses: Sequence[RunAnalysis]) -> RunAnalysis:
    """The run closest to mu = 0.1 (the chapter's Fig. 12.2 c, d)."""
    return min(analyses, key=lambda a: (abs(np.log10(max(a.params["mu"], 1e-6)) + 1), a.label))


def _count_axis(ax: Axes, counts: np.ndarray) -> None:
    """Gained/lost counts: a symmetric-log axis where a few events dwarf the rest."""
    pos = counts[np.isfinite(counts) & (counts > 0)]
    if len(pos) and pos.max() > 30 * max(float(np.median(pos)), 1.0):
        ax.set_yscale("symlog", linthresh=1.0, linscale=0.5)
        ax.set_ylim(0, pos.max() * 1.5)
    else:
        ax.set_ylim(0, max(float(pos.max()) if len(pos) else 1.0, 1.0) * 1.08)


RATE_STYLES: tuple[Any, ...] = ("-", "-.", ":", (0, (6, 2, 1, 2, 1, 2)))
"""Line styles of the window rates in Figure 12.2 (dashed is the detected baseline's)."""


def rate_styles(analyses: Sequence[RunAnalysis]) -> dict[float, Any]:
    """The line style of each window rate of ``analyses`` (:data:`RATE_STYLES` in order)."""
    rates = sorted({a.params["strain_rate"] for a in analyses})
    return {r: RATE_STYLES[k % len(RATE_STYLES)] for k, r in enumerate(rates)}


def figure_12_2(analyses: Sequence[RunAnalysis], path: Path) -> Path:
    """Figure 12.2 (a-d) from the windows and snapshots (see module doc)."""
    mus = _mus(analyses)
    p_range = window_range(analyses, _p_z(analyses))
    fig = style.new_figure(11, 8.5)
    ax_a, ax_b = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2)
    ax_c, ax_d = fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4, projection="3d")
    names = run_names([a.params for a in analyses], [a.label for a in analyses], tex=True)
    style_of = rate_styles(analyses)
    for a, lab in zip(analyses, names):  # colour by mu, line style by the window's rate
        c, ls = _mu_colour(mus, a.params["mu"]), style_of[a.params["strain_rate"]]
        draw_ek_ep(ax_a, a, c, lab, ls=ls)
        ax_b.plot(a.window["p"], a.window["z_star"], ls=ls, lw=1, color=c, label=lab)
    _window_axes(ax_a, p_range)
    ax_a.set_title("(a) energy ratio in the window")
    ax_b.set(xlabel="$p$", ylabel="$C$ (no rattlers)", title="(b) coordination number")
    style.set_range(ax_b, "x", *p_range, margin=0.01)
    style.fit_y_to_view(ax_b)
    style.figure_legend(fig, [ax_a], style.proxies(fig), ncols=7, where="upper")
    a = _event_run(analyses)
    net = a.network
    branch = int(a.window["branch"].iloc[0]) if len(a.window) else 0
    nb = net[(net["branch"] == branch)] if len(net) else net
    if len(nb) and len(a.window):  # the window's snapshots (not a later unloading's),
        steps = a.window["step"]  # inside the span drawn (a restart's first may lie below)
        nb = nb[(nb["step"] >= steps.min()) & (nb["step"] <= steps.max())
                & (nb["p"] >= p_range[0]) & (nb["p"] <= p_range[1])]
    ax_c.set(xlabel="$p$", ylabel="contacts gained / lost between snapshots",
             title=rf"(c) contact changes, $\mu = {tex_number(a.params['mu'])}$")
    ax_d.set_title("(d) particles that gained and lost contacts, A to B")
    if not len(nb):
        _no_data(ax_c, "the run stored no contact snapshots in the window")
        _no_data(ax_d, "no snapshots")
        return style.save(fig, path)
    ax_c.plot(nb["p"], nb["gained"], ".-", color="tab:red", lw=0.8, ms=3, label="gained (GC)")
    ax_c.plot(nb["p"], nb["lost"], ".-", color="tab:blue", lw=0.8, ms=3, label="lost (LC)")
    tw = ax_c.twinx()
    tw.plot(nb["p"], nb["z_star"], "-", color=VIOLET, lw=1, label="$C$ (right axis)")
    tw.set_ylabel("$C$ (no rattlers)", color=VIOLET)
    style.set_range(ax_c, "x", *p_range, margin=0.01)
    _count_axis(ax_c, nb[["gained", "lost"]].to_numpy(dtype=float).ravel())
    style.fit_y_to_view(tw)
    e = largest(a.events.dropna(subset=["snap_a"])) if "snap_a" in a.events else None
    pair = (int(e["snap_a"]), int(e["snap_b"])) if e is not None else _largest_change(nb)
    if e is None and pair is not None:  # said, not hidden: an empty panel looks broken
        ax_d.set_title("(d) no counted event: the largest change between\nsnapshots, A to B",
                       fontsize=10)
    if pair is not None:
        ia, ib = pair
        for k, (i, name) in enumerate(((ia, "A"), (ib, "B"))):
            ax_c.axvline(net.loc[i, "p"], label="frames A, B" if k == 0 else "_",
                         **{**style.LEVEL, "ls": "--", "lw": 0.6})
            ax_c.annotate(f" {name} ", (net.loc[i, "p"], 0.99), fontsize=9, va="top",
                          xycoords=("data", "axes fraction"), ha="right" if k == 0 else "left")
            # inside the axes, below the title (above it, the letters met the title)
        _draw_changes(ax_d, a, ia, ib)
    style.legend(ax_c, axes=[tw], loc="upper left")
    return style.save(fig, path)


def _largest_change(net: pd.DataFrame) -> tuple[int, int] | None:
    """The consecutive snapshots (A, B) of one branch with the most contacts gained plus
    lost from A to B (a row's gained/lost count from the previous snapshot)."""
    if len(net) < 2:
        return None
    change = (net["gained"] + net["lost"]).iloc[1:]
    k = int(change.idxmax())
    return int(net.index[net.index.get_loc(k) - 1]), k


def _draw_changes(ax: Any, a: RunAnalysis, ia: int, ib: int) -> None:
    """Draw, on the 3-D axes ``ax`` (mpl_toolkits.mplot3d), the spheres that lost and gained
    contacts between snapshots ``ia`` and ``ib``."""
    got = changed_positions(a.run_dir, ia, ib)
    if got is None:
        _no_data(ax, "run stored no positions")
        return
    x, r, gc, lc = got
    x = x - x.min(axis=0)
    rest = (gc == 0) & (lc == 0)
    s = 20 * r**2
    ax.scatter(*x[rest].T, s=s[rest] * 0.3, color="lightgrey", alpha=0.15, lw=0,
               label="unchanged")
    ax.scatter(*x[lc > 0].T, s=s[lc > 0], color="tab:blue", alpha=0.8, lw=0,
               label=f"lost ({int(lc.sum() // 2)} contacts)")
    ax.scatter(*x[gc > 0].T, s=s[gc > 0], color="tab:red", alpha=0.8, lw=0,
               label=f"gained ({int(gc.sum() // 2)} contacts)")
    ax.set(xlabel="$x$", ylabel="$y$", zlabel="$z$")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    ax.legend(fontsize=8, loc="upper left")


def figure_parameter(analyses: Sequence[RunAnalysis], key: str, fmt: str, path: Path,
                     zoom: bool = False) -> Path:
    """One panel per mu, one curve per value of ``key`` (caption colour order); ``fmt``
    labels a value, as ``fmt.format(tex_number(value))`` (``{}`` in it)."""
    mus = _mus(analyses)
    p_range = window_range(analyses, _p_z(analyses))
    values = sorted({a.params[key] for a in analyses})
    if key == "strain_rate":
        values = values[::-1]  # the caption lists 1e-6 first
    rows = 2 if zoom else 1
    fig = style.new_figure(max(4.2 * len(mus), 5.0), 3.6 * rows + 0.7)
    ax = fig.subplots(rows, len(mus), squeeze=False)
    letters = "abcdefghijkl"
    # what else differs between the runs (mu is the panel): named beside the value
    others = [k for k in varying_keys([a.params for a in analyses]) if k not in ("mu", key)
              and len({a.params[k] for a in analyses}) > 1]
    if len(values) == 1 and others:
        fig.suptitle(f"${PARAMETER_SYMBOLS[key][1]}$ is the same in every run: these runs vary "
                     + ", ".join(f"${PARAMETER_SYMBOLS[k][1]}$" for k in others)
                     + " (the chapter's figure varies it)", fontsize=10)
    style_of = rate_styles(analyses)
    for col, mu in enumerate(mus):
        runs = sorted((a for a in analyses if a.params["mu"] == mu),
                      key=lambda a: values.index(a.params[key]))
        for a in runs:
            colour = CAPTION_COLOURS[values.index(a.params[key]) % len(CAPTION_COLOURS)]
            label = _value_label(key, fmt, a.params[key]) + (
                ", " + run_name(a.params, others, tex=True) if others else "")
            ls = style_of[a.params["strain_rate"]] if key != "strain_rate" else "-"
            for r in range(rows):
                draw_ek_ep(ax[r, col], a, colour, label, ls=ls)
        for r in range(rows):
            ax[r, col].set_title(f"({letters[r * len(mus) + col]}) " + _mu_label(mu))
            _window_axes(ax[r, col], p_range)
        if zoom:
            _zoom(ax[1, col], runs)
    style.figure_legend(fig, ax.flat, style.proxies(fig), ncols=5)
    return style.save(fig, path)


def _zoom(ax: Axes, runs: list[RunAnalysis]) -> None:
    """Zoom on the largest event of these runs: from its onset over a few decay lengths."""
    best = largest(pd.concat([a.events for a in runs], ignore_index=True))
    if best is None:
        ax.set_title(ax.get_title() + ": no event to zoom on", fontsize=10)
        return
    rate = best["decay_rate_p"]
    lo, hi = ax.get_xlim()  # the window
    span = 12.0 / rate if np.isfinite(rate) and rate > 0 else 0.3 * (hi - lo)
    left = max(lo, best["p_onset"] - 0.1 * span)
    ax.set_xlim(left, min(hi, left + 1.1 * span))
    style.fit_y_to_view(ax)
    ax.set_title(ax.get_title() + " (zoom)")


def draw(name: str, analyses: Sequence[RunAnalysis], path: Path) -> Path:
    """Chapter figure ``name`` (one of :data:`FIGURE_NAMES`) into ``path``."""
    if name == "fig12_1":
        return figure_12_1(analyses, path)
    if name == "fig12_2":
        return figure_12_2(analyses, path)
    key, fmt = PARAMETER_FIGURES[name]
    return figure_parameter(analyses, key, fmt, path, zoom=name == "fig12_5")


def cell_flag(row: pd.Series, name: str) -> str:
    """The flag of the estimator ``row`` reports as ``name`` (its ``NAME_estimator``), else
    the run's own flag on ``name`` (in ``flags``: "C_J = 0.00 below the frictionless
    isostatic 6"), so that a value without an error shows as "– (why)", not "0.00"."""
    est = row.get(f"{name}_estimator")
    flag = row.get(f"{est}_flag") if est else None
    if flag is None or flag == "not run" or (isinstance(flag, float) and not np.isfinite(flag)):
        flag = ""
    if not flag:
        own = [f for f in str(row.get("flags") or "").split("; ") if f.startswith(f"{name} ")]
        flag = own[0] if own else ""
    return str(flag)


def write_table(analyses: Sequence[RunAnalysis], out: Path, fmt: str = "csv"
                ) -> tuple[Path, Path]:
    """Table 12.2 as CSV or Parquet (every estimator, with errors) and Markdown (the chosen
    ones, the estimator named, any flag)."""
    t = table(list(analyses))
    csv, md = write_tables(t, out / "table12_2", fmt), out / "table12_2.md"
    rows = []
    for _, r in t.iterrows():
        rows.append({
            "μ": f"{r['mu']:g}",
            "φ_J": value_error(r["phi_J"], r["phi_J_err"], 4, cell_flag(r, "phi_J")),
            "φ_J from": r["phi_J_estimator"] or "–",
            "C_J": value_error(r["C_J"], r["C_J_err"], 2, cell_flag(r, "C_J")),
            "C_J from": r["C_J_estimator"] or "–",
            "φ_z": value_error(r["phi_z"], r["phi_z_err"], 4),
            "E_k/E_p at p_z": value_error(r["ek_ep_z"], r["ek_ep_z_err"], 3),
            "energy criterion φ_J": value_error(r["phi_J_energy"], r["phi_J_energy_err"], 4) + (
                " (rate-contaminated)" if str(r["phi_J_energy_flag"]).startswith("rate-cont")
                else ""),
            "events in window": r["events_window"], "window rate": f"{r['strain_rate']:g}",
            "flags": r["flags"] or "", "run": r["run"]})
    md.write_text(pd.DataFrame(rows).to_markdown(index=False) + "\n\nEstimators: "
                  "phi_J_unload / phi_J_p0 = p -> 0 fit on unloading / loading "
                  "(median over pressure windows, error = bootstrap and window spread); "
                  "phi_J_energy = first E_k/E_p < 1e-5 on loading; C_J_p0 = z* -> p = 0 "
                  "(scene's rattler rule), C_J_at_phi = z* at phi_J. All estimators: "
                  f"{csv.name}.\n")
    return csv, md


def write_report(analyses: Sequence[RunAnalysis], out: str | Path, fmt: str = "csv"
                 ) -> list[Path]:
    """All figures and tables (as ``fmt``: csv or parquet) into the folder ``out``; returns
    the written paths.

    The report is built whole beside ``out`` and then moved in
    (:func:`lmpflow.io.output.staged_folder`): an existing folder's other files stay, its
    earlier report files are replaced, each atomically; on an error nothing is written.

    Raises
    ------
    ConfigError
        ``out`` is a file, or cannot be written (named).
    DamagedFileError
        A run's snapshots, read for Figure 12.2(d), are damaged.
    """
    out = Path(out)
    with staged_folder(out) as tmp:
        paths = _write_report(analyses, tmp, fmt)
    return [out / p.name for p in paths]


def figure_key(name: str, analyses: Sequence[RunAnalysis]) -> str:
    """What figure ``name`` of ``analyses`` is drawn from, as one digest: every table and
    number of each analysis, its run's files (Figure 12.2(d) reads snapshots), the code and
    matplotlib's version (:func:`lmpflow.io.output.cached_file`)."""
    import matplotlib

    parts: list[Any] = [name, code_version(), matplotlib.__version__]
    for a in analyses:
        tr = a.transitions
        parts += [str(a.run_dir), a.scene.model_dump(mode="json"), a.params, a.loading,
                  a.window, tr.baseline, tr.sigma, tr.threshold, tr.events, a.network,
                  a.summary, a.events,
                  stamps([RunFolder(a.run_dir).h5, RunFolder(a.run_dir).state])]
    return fingerprint(*parts)


def _write_report(analyses: Sequence[RunAnalysis], out: Path, fmt: str) -> list[Path]:
    def drawer(name: str) -> Callable[[Path], Path]:
        return lambda path: draw(name, analyses, path)

    paths = [cached_file("figure", figure_key(name, analyses), out / f"{name}.png",
                         drawer(name)) for name in FIGURE_NAMES]
    paths.extend(write_table(analyses, out, fmt))
    p_z = _p_z(analyses)
    edges = np.linspace(p_z, p_z + WINDOW_WIDTH, 9)
    counts = pd.DataFrame({"p_lo": edges[:-1], "p_hi": edges[1:]})
    names = run_names([a.params for a in analyses], [a.label for a in analyses])
    for a, name in zip(analyses, names):  # a column per run, named by its parameters
        counts[name] = counts_per_window(a.events, edges)
    paths.append(write_tables(counts, out / "events_per_window", fmt))
    events = [a.events.assign(run=a.label, name=name, mu=a.params["mu"])
              for a, name in zip(analyses, names) if len(a.events)]
    cols = next((list(a.events.columns) for a in analyses if len(a.events.columns)), [])
    every = (pd.concat(events, ignore_index=True) if events  # none: the header alone
             else pd.DataFrame(columns=[*cols, "run", "name", "mu"]))
    paths.append(write_tables(every, out / "events", fmt))
    return paths
